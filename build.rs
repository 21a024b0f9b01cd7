//! Embeds the example pipelines of `pipelines/` into the binary as presets, so an installed
//! `solidtex` works anywhere: `solidtex run place_on_bed in.stl -o out.stl`.

use std::fs;
use std::path::Path;

fn main() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("pipelines");
    println!("cargo:rerun-if-changed={}", dir.display());
    let mut presets: Vec<(String, String)> = fs::read_dir(&dir)
        .map(|entries| {
            entries
                .filter_map(Result::ok)
                .map(|e| e.path())
                .filter(|p| p.extension().is_some_and(|x| x == "json"))
                .filter_map(|p| {
                    Some((p.file_stem()?.to_str()?.to_owned(), p.display().to_string()))
                })
                .collect()
        })
        .unwrap_or_default();
    presets.sort();
    let mut code =
        String::from("/// `(name, JSON text)` of every file in `pipelines/`, sorted by name.\n");
    code.push_str("pub static PRESETS: &[(&str, &str)] = &[\n");
    for (name, path) in &presets {
        code.push_str(&format!("    ({name:?}, include_str!({path:?})),\n"));
    }
    code.push_str("];\n");
    let out = Path::new(&std::env::var("OUT_DIR").expect("cargo sets OUT_DIR")).join("presets.rs");
    fs::write(out, code).expect("write presets.rs");
}

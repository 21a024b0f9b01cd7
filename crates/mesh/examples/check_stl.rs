//! Prints the `check` verdict of STL files as one JSON line each, for side-by-side comparison
//! with `../shared/tools/validate.py`. Reads with `stl_io` and welds exactly (−0.0 = +0.0), like
//! the validator.
//!
//! `cargo run --release -p solidtex-mesh --example check_stl -- FILE.stl...`
#![allow(clippy::print_stdout)]

use std::collections::HashMap;

use solidtex_mesh::{CheckParams, Mesh, Vec3, check};

fn read(path: &str) -> std::io::Result<Mesh> {
    let mut f = std::fs::File::open(path)?;
    let stl = stl_io::read_stl(&mut f)?;
    let mut ids: HashMap<[u32; 3], u32> = HashMap::new();
    let mut m = Mesh::default();
    let remap: Vec<u32> = stl
        .vertices
        .iter()
        .map(|v| {
            let p = Vec3::new(v[0] + 0.0, v[1] + 0.0, v[2] + 0.0);
            *ids.entry(p.to_array().map(f32::to_bits))
                .or_insert_with(|| {
                    m.positions.push(p);
                    m.positions.len() as u32 - 1
                })
        })
        .collect();
    m.triangles = stl
        .faces
        .iter()
        .map(|f| f.vertices.map(|v| remap[v]))
        .collect();
    Ok(m)
}

fn main() {
    for path in std::env::args().skip(1) {
        match read(&path) {
            Ok(m) => {
                let t = std::time::Instant::now();
                let r = check(&m, &CheckParams::default());
                let mut v = serde_json::to_value(&r).unwrap_or_default();
                v["file"] = path.clone().into();
                v["seconds"] = t.elapsed().as_secs_f64().into();
                println!("{v}");
            }
            Err(e) => println!("{{\"file\": {path:?}, \"error\": {:?}}}", e.to_string()),
        }
    }
}

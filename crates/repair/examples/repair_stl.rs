//! Repairs STL files and writes the results, for measuring and for cross-checking with
//! `shared/tools/validate.py`:
//!
//! `cargo run --release -p solidtex-repair --example repair_stl -- OUT_DIR [PARAMS_JSON] IN.stl...`
//!
//! Prints one JSON line per file: the report (or the refusal) and the seconds of the repair call.
#![allow(clippy::print_stdout)]

#[path = "../tests/common/mod.rs"]
mod common;

use std::path::Path;
use std::time::Instant;

use solidtex_mesh::Mesh;
use solidtex_mesh::bench::PhaseTimer;
use solidtex_repair::{RepairParams, repair};

fn write(path: &Path, m: &Mesh) {
    let tris: Vec<stl_io::Triangle> = (0..m.triangle_count())
        .map(|t| {
            let n = m.triangle_normal_f64(t).normalize_or_zero().as_vec3();
            stl_io::Triangle {
                normal: stl_io::Normal::new(n.to_array()),
                vertices: m.corners(t).map(|p| stl_io::Vertex::new(p.to_array())),
            }
        })
        .collect();
    let mut f = std::io::BufWriter::new(std::fs::File::create(path).expect("create output"));
    stl_io::write_stl(&mut f, tris.iter()).expect("write STL");
}

/// Seconds per repair phase as a JSON object.
fn phases_json(timer: &PhaseTimer, end: Instant) -> String {
    let parts: Vec<String> = timer
        .phases(end)
        .iter()
        .map(|(name, secs)| format!("\"{}\":{secs:.4}", name.trim_start_matches("repair: ")))
        .collect();
    format!("{{{}}}", parts.join(","))
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let out_dir = Path::new(&args[0]);
    let (params, files) = match args.get(1) {
        Some(a) if a.trim_start().starts_with('{') => (
            serde_json::from_str::<RepairParams>(a).expect("params JSON"),
            &args[2..],
        ),
        _ => (RepairParams::default(), &args[1..]),
    };
    std::fs::create_dir_all(out_dir).expect("output dir");
    for file in files {
        let path = Path::new(file);
        let mesh = common::read_stl(path);
        let timer = PhaseTimer::default();
        let start = Instant::now();
        let result = repair(&mesh, &params, &timer);
        let end = Instant::now();
        let seconds = (end - start).as_secs_f64();
        let phases = phases_json(&timer, end);
        let name = path.file_name().unwrap().to_string_lossy();
        match result {
            Ok((out, report)) => {
                write(&out_dir.join(&*name), &out);
                let r = serde_json::to_string(&report).unwrap();
                println!(
                    "{{\"file\":\"{name}\",\"seconds\":{seconds:.4},\"phases\":{phases},\"report\":{r}}}"
                );
            }
            Err(e) => println!(
                "{{\"file\":\"{name}\",\"seconds\":{seconds:.4},\"refused\":{:?}}}",
                e.to_string()
            ),
        }
    }
}

//! Decimates every STL in a folder (default `/work/shared/models`) at a tolerance (default
//! 0.01 mm) and prints the guarantees side by side: print-readiness in and out (the mesh core's
//! `check`), reduction, measured Hausdorff distance and an independent re-measure.
//!
//! ```text
//! cargo run --release -p solidtex-decimate --example decimate_models -- [DIR] [TOL]
//! ```
#![allow(clippy::print_stdout)]

use std::time::Instant;

use solidtex_decimate::{DecimateParams, decimate, hausdorff};
use solidtex_mesh::NoProgress;
use solidtex_mesh::check::{CheckParams, check};

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let dir = args.first().map_or("/work/shared/models", String::as_str);
    let tol: f32 = args.get(1).and_then(|s| s.parse().ok()).unwrap_or(0.01);
    let mut files: Vec<_> = std::fs::read_dir(dir)
        .expect("models folder")
        .flatten()
        .map(|e| e.path())
        .collect();
    files.retain(|p| p.extension().is_some_and(|e| e == "stl"));
    files.sort();
    for path in files {
        let name = path.file_name().unwrap().to_string_lossy();
        let Ok(m) = solidtex_stl::read_stl(&path) else {
            println!("{name}: unreadable");
            continue;
        };
        let ready_in = check(&m, &CheckParams::default()).print_ready;
        let t = Instant::now();
        match decimate(&m, &DecimateParams::with_tolerance(tol), &NoProgress) {
            Ok((out, r)) => {
                let secs = t.elapsed().as_secs_f64();
                let ready_out = check(&out, &CheckParams::default()).print_ready;
                let again = hausdorff(&out, &m, 0.25 * tol.max(0.01)).max;
                println!(
                    "{name}: {} -> {} tris ({:.1} %), Hausdorff {:.5} (re-measured {again:.5}), RMS {:.5}, print-ready {ready_in} -> {ready_out}, passes {}, {secs:.2} s",
                    r.triangles_in,
                    r.triangles_out,
                    100.0 * r.reduction,
                    r.max_deviation,
                    r.rms_deviation,
                    r.attempts
                );
            }
            Err(e) => println!("{name}: {e}"),
        }
    }
}

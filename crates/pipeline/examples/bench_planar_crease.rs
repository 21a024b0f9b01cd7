//! CPU time of the plan's piecewise-planar test (`estimate::planar::planar_crease_deg`) on an
//! STL file, and its answer.
//!
//! ```text
//! cargo run --release -p solidtex-pipeline --example bench_planar_crease -- FILE.stl [RUNS]
//! ```
//! One JSON line per run: process CPU seconds (user + system of all threads, from
//! /proc/self/stat), wall seconds and the answer (degrees, or null when not planar).
#![allow(clippy::print_stdout)]

use std::path::Path;
use std::time::Instant;

use solidtex_mesh::bench::cpu_seconds;
use solidtex_pipeline::estimate::planar::planar_crease_deg;

fn main() {
    let mut args = std::env::args().skip(1);
    let path = args
        .next()
        .expect("usage: bench_planar_crease FILE.stl [RUNS]");
    let runs: usize = args.next().map_or(3, |r| r.parse().expect("runs"));
    let mesh = solidtex_stl::read_stl(Path::new(&path)).expect("read STL");
    for _ in 0..runs {
        let (cpu, wall) = (cpu_seconds(), Instant::now());
        let crease = planar_crease_deg(&mesh);
        println!(
            "{{\"file\": {path:?}, \"triangles\": {}, \"cpu_s\": {:.3}, \"wall_s\": {:.3}, \"crease_deg\": {}}}",
            mesh.triangle_count(),
            cpu_seconds() - cpu,
            wall.elapsed().as_secs_f64(),
            crease.map_or("null".to_owned(), |c| format!("{c:?}"))
        );
    }
}

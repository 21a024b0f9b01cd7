//! Throughput of `vertex_normals` and `displacement_directions` on cubes of 0.5 M, 2 M and 8 M
//! vertices, to show linear time (the study's setup grew with the square of the size).
//!
//! `cargo run --release -p solidtex-setup --example bench_normals [-- REPEATS]`
#![allow(clippy::print_stdout)]

use std::time::Instant;

use solidtex_mesh::{NoProgress, Vec3, primitives};
use solidtex_setup::{SetupParams, displacement_directions, vertex_normals};

/// CPU time (user + system) of this process so far, in seconds (Linux `/proc/self/stat`,
/// 10 ms ticks). The machine is shared: wall time alone mixes in other processes' load.
fn cpu_seconds() -> f64 {
    let stat = std::fs::read_to_string("/proc/self/stat").unwrap_or_default();
    let after = stat.rsplit(')').next().unwrap_or("");
    let f: Vec<f64> = after
        .split_whitespace()
        .filter_map(|x| x.parse().ok())
        .collect();
    // After the command: state (not numeric, skipped), ppid, ..., utime (10th number), stime.
    f.get(10)
        .zip(f.get(11))
        .map_or(0.0, |(u, s)| (u + s) / 100.0)
}

/// Best wall time of `repeats` runs, and the mean CPU seconds per run.
fn best_of<T>(repeats: usize, mut f: impl FnMut() -> T) -> (f64, f64) {
    let cpu0 = cpu_seconds();
    let wall = (0..repeats)
        .map(|_| {
            let t = Instant::now();
            std::hint::black_box(f());
            t.elapsed().as_secs_f64()
        })
        .fold(f64::INFINITY, f64::min);
    (wall, (cpu_seconds() - cpu0) / repeats as f64)
}

fn main() {
    let repeats: usize = std::env::args().nth(1).map_or(5, |s| s.parse().unwrap());
    println!("threads: {}", rayon::current_num_threads());
    println!("wall: best of {repeats}; cpu: mean CPU-seconds per run (user+sys, all threads);");
    println!("M v/s = vertices per wall second; M v/cpu-s·2 = 2-core rate without other load");
    println!(
        "{:>9} {:>9} {:>7} {:>7} {:>7} {:>11} {:>8} {:>7} {:>7} {:>11} {:>8}",
        "vertices",
        "triangles",
        "normals",
        "cpu s",
        "M v/s",
        "M v/cpu-s·2",
        "dirs s",
        "cpu s",
        "M v/s",
        "M v/cpu-s·2",
        "smoothed"
    );
    for target in [500_000u32, 2_000_000, 8_000_000] {
        // 6·n² + 2 vertices for an n-cell box.
        let n = ((target as f64 / 6.0).sqrt()).round() as u32;
        let mesh = primitives::box_mesh(Vec3::ZERO, Vec3::splat(0.1 * n as f32), n); // 0.1 mm cells
        let nv = mesh.positions.len();
        let (t_normals, c_normals) = best_of(repeats, || vertex_normals(&mesh));
        // Smoothing radius 0.5 mm (a 0.25 mm texture): the band along the 12 edges.
        let params = SetupParams {
            smoothing_radius: Some(0.5),
            ..SetupParams::default()
        };
        let (t_dirs, c_dirs) = best_of(repeats, || {
            displacement_directions(&mesh, &params, &NoProgress)
        });
        let smoothed = displacement_directions(&mesh, &params, &NoProgress)
            .1
            .smoothed_vertices;
        let m = nv as f64 / 1e6;
        println!(
            "{nv:>9} {:>9} {t_normals:>7.3} {c_normals:>7.3} {:>7.1} {:>11.1} {t_dirs:>8.3} {c_dirs:>7.3} {:>7.1} {:>11.1} {smoothed:>8}",
            mesh.triangles.len(),
            m / t_normals,
            2.0 * m / c_normals,
            m / t_dirs,
            2.0 * m / c_dirs,
        );
    }
}

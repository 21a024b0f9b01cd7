//! Throughput of `vertex_normals` and `displacement_directions` on cubes of 0.5 M, 2 M and 8 M
//! vertices, to show linear time (the study's setup grew with the square of the size).
//!
//! `cargo run --release -p solidtex-setup --example bench_normals [-- REPEATS [normals|interleaved]]`
//!
//! With `normals`, only `vertex_normals` on the 2 M-vertex cube, `REPEATS` times (for profilers
//! and A/B runs of the normal pass). `interleaved` does the same with the vertices renumbered
//! `v → v/2` (even) and `n − 1 − v/2` (odd), so that every run of triangles uses both ends of the
//! vertex array: the worst case of the pass's vertex windows (see `reduce.rs`).
#![allow(clippy::print_stdout)]

use solidtex_mesh::bench::{self, fitted_exponent};
use solidtex_mesh::{Mesh, NoProgress, Vec3, primitives};
use solidtex_setup::{SetupParams, displacement_directions, vertex_normals};

/// Best wall time and mean CPU seconds of `repeats` runs.
fn best_of<T>(repeats: usize, f: impl FnMut() -> T) -> (f64, f64) {
    let t = bench::best_of(repeats, f);
    (t.wall, t.cpu)
}

/// Mean CPU seconds per phase of `displacement_directions` over `repeats` runs.
fn phases(mesh: &Mesh, params: &SetupParams, repeats: usize) -> Vec<(String, f64)> {
    bench::mean_cpu_phases(repeats, |p| {
        std::hint::black_box(displacement_directions(mesh, params, p));
    })
}

/// `mesh` with vertex `v` renumbered `v/2` (even `v`) or `n − 1 − v/2` (odd `v`).
fn interleaved(mesh: &Mesh) -> Mesh {
    let n = mesh.positions.len() as u32;
    let id = |v: u32| {
        if v.is_multiple_of(2) {
            v / 2
        } else {
            n - 1 - v / 2
        }
    };
    let mut positions = vec![Vec3::ZERO; n as usize];
    for (v, &p) in mesh.positions.iter().enumerate() {
        positions[id(v as u32) as usize] = p;
    }
    let triangles = mesh.triangles.iter().map(|t| t.map(id)).collect();
    Mesh::new(positions, triangles)
}

fn main() {
    let repeats: usize = std::env::args().nth(1).map_or(5, |s| s.parse().unwrap());
    if let Some(mode @ ("normals" | "interleaved")) = std::env::args().nth(2).as_deref() {
        let n = ((2e6 / 6.0f64).sqrt()).round() as u32;
        let mut mesh = primitives::box_mesh(Vec3::ZERO, Vec3::splat(0.1 * n as f32), n);
        if mode == "interleaved" {
            mesh = interleaved(&mesh);
        }
        let (wall, cpu) = best_of(repeats, || vertex_normals(&mesh));
        println!("{mode} 2 M: wall {wall:.4} s (best), cpu {cpu:.4} s (mean of {repeats})");
        return;
    }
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
    let (mut fit_normals, mut fit_dirs) = (Vec::new(), Vec::new());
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
        fit_normals.push((nv as f64, c_normals));
        fit_dirs.push((nv as f64, c_dirs));
        println!(
            "{nv:>9} {:>9} {t_normals:>7.3} {c_normals:>7.3} {:>7.1} {:>11.1} {t_dirs:>8.3} {c_dirs:>7.3} {:>7.1} {:>11.1} {smoothed:>8}",
            mesh.triangles.len(),
            m / t_normals,
            2.0 * m / c_normals,
            m / t_dirs,
            2.0 * m / c_dirs,
        );
        for (phase, cpu) in phases(&mesh, &params, repeats) {
            println!("{:>9}   {phase:<40} cpu {cpu:>7.3} s", "");
        }
    }
    println!(
        "fitted exponent cpu ∝ vertices^k: normals k = {:.3}, directions k = {:.3} (1 = linear)",
        fitted_exponent(&fit_normals),
        fitted_exponent(&fit_dirs)
    );
}

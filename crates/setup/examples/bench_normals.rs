//! Throughput of `vertex_normals` and `displacement_directions` on cubes of 0.5 M, 2 M and 8 M
//! vertices, to show linear time (the study's setup grew with the square of the size).
//!
//! `cargo run --release -p solidtex-setup --example bench_normals [-- REPEATS]`
#![allow(clippy::print_stdout)]

use std::sync::Mutex;
use std::time::Instant;

use solidtex_mesh::{Mesh, NoProgress, Progress, Vec3, primitives};
use solidtex_setup::{SetupParams, displacement_directions, vertex_normals};

/// CPU seconds (user + system) of all live threads of this process, from the per-thread run
/// times in `/proc/self/task/*/schedstat` (nanoseconds; the rayon workers live for the whole
/// process). The machine is shared: wall time alone mixes in other processes' load.
fn cpu_seconds() -> f64 {
    let Ok(tasks) = std::fs::read_dir("/proc/self/task") else {
        return 0.0;
    };
    tasks
        .filter_map(|t| std::fs::read_to_string(t.ok()?.path().join("schedstat")).ok())
        .filter_map(|s| s.split_whitespace().next()?.parse::<f64>().ok())
        .sum::<f64>()
        * 1e-9
}

/// Records the CPU time at each phase start: CPU seconds per pass.
#[derive(Default)]
struct CpuPhases(Mutex<Vec<(String, f64)>>);

impl Progress for CpuPhases {
    fn phase(&self, name: &str, _total: Option<u64>) {
        let now = cpu_seconds();
        self.0.lock().unwrap().push((name.to_owned(), now));
    }
}

/// Mean CPU seconds per phase of `displacement_directions` over `repeats` runs.
fn phases(mesh: &Mesh, params: &SetupParams, repeats: usize) -> Vec<(String, f64)> {
    let mut total: Vec<(String, f64)> = Vec::new();
    for _ in 0..repeats {
        let p = CpuPhases::default();
        std::hint::black_box(displacement_directions(mesh, params, &p));
        let end = cpu_seconds();
        let v = p.0.into_inner().unwrap();
        for i in 0..v.len() {
            let cpu = v.get(i + 1).map_or(end, |n| n.1) - v[i].1;
            match total.get_mut(i) {
                Some(t) => t.1 += cpu,
                None => total.push((v[i].0.clone(), cpu)),
            }
        }
    }
    total.iter_mut().for_each(|t| t.1 /= repeats as f64);
    total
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

/// Exponent `k` of the least-squares fit `y = c·x^k` (log–log).
fn fitted_exponent(points: &[(f64, f64)]) -> f64 {
    let n = points.len() as f64;
    let (lx, ly): (Vec<f64>, Vec<f64>) = points.iter().map(|&(x, y)| (x.ln(), y.ln())).unzip();
    let (mx, my) = (lx.iter().sum::<f64>() / n, ly.iter().sum::<f64>() / n);
    let sxy: f64 = lx.iter().zip(&ly).map(|(x, y)| (x - mx) * (y - my)).sum();
    let sxx: f64 = lx.iter().map(|x| (x - mx) * (x - mx)).sum();
    sxy / sxx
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

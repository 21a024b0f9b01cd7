//! Texture stage throughput on a 2 M-vertex cube (0.1 mm grid) for `scales`, `wood` with
//! turbulence and `noise`: the whole stage without and with the print-ready guard, the CPU
//! seconds of each pass, and the evaluation of `f` alone. Then the scaling table: the whole
//! stage (guard off) on cubes of 0.5 M, 2 M and 8 M vertices, with the exponent `k` of the
//! least-squares fit `cpu ∝ vertices^k` (1 = linear; issue 4).
//!
//! `cargo run --release -p solidtex-texture --example bench_texture [-- REPEATS [PATTERN [scaling|noscaling|profile|profile_owned|phases|phases_owned|heights]]]`
//!
//! `stage owned` is [`texture_owned`] (the triangle list moved, not copied).
//!
//! `profile` runs only the unguarded stage `REPEATS` times (for `perf record`); `phases` prints
//! wall and CPU seconds per pass of [`texture_owned`] (guard off), cloning the mesh before each
//! run (fresh memory, so more page faults); `phases_owned` makes the copies up front, as
//! `profile_owned` does. `heights` times `f` alone over all vertices, in the displacement
//! pass's batches of 256.
//!
//! The machine is shared: rates are given per CPU-second (`M v/cpu-s·2` is the 2-core rate the
//! CPU time implies), next to wall time. Per-pass CPU comes from the per-thread run times in
//! `/proc/self/task/*/schedstat` (nanoseconds; the rayon workers live for the whole process).
#![allow(clippy::print_stdout)]

use rayon::prelude::*;
use solidtex_mesh::bench::{self, fitted_exponent};
use solidtex_mesh::{Mesh, NoProgress, Progress, Vec3, primitives};
use solidtex_texture::{TextureParams, texture, texture_owned};

/// Best wall time and mean CPU seconds of `repeats` runs.
fn best_of<T>(repeats: usize, f: impl FnMut() -> T) -> (f64, f64) {
    let t = bench::best_of(repeats, f);
    (t.wall, t.cpu)
}

/// Mean CPU seconds per phase over `repeats` runs of the stage.
fn phases(mesh: &Mesh, params: &TextureParams, repeats: usize) -> Vec<(String, f64)> {
    bench::mean_cpu_phases(repeats, |p| {
        std::hint::black_box(texture(mesh, params, p).unwrap());
    })
}

const PATTERNS: [(&str, &str); 3] = [
    (
        "scales",
        r#"{"kind": "scales", "size": 1.0, "height": 0.5}"#,
    ),
    (
        "wood",
        r#"{"kind": "wood", "width": 0.8, "depth": 0.3, "spacing": 2.0, "rotation": [10, 20, 0], "turbulence": 0.5, "seed": 2}"#,
    ),
    (
        "noise",
        r#"{"kind": "noise", "amplitude": 0.3, "feature_size": 2.0, "octaves": 4, "seed": 4}"#,
    ),
];

/// A closed cube of about `target` vertices on a 0.1 mm grid (`6·n² + 2` vertices).
fn cube(target: f64) -> Mesh {
    let n = (target / 6.0).sqrt().round() as u32;
    primitives::box_mesh(Vec3::ZERO, Vec3::splat(0.1 * n as f32), n)
}

/// The whole stage (guard off) on 0.5 M, 2 M and 8 M vertices: CPU seconds, 2-core rate and the
/// fitted exponent per pattern.
fn scaling(repeats: usize, only: Option<&str>) {
    let sizes = [0.5e6, 2e6, 8e6];
    println!();
    println!("scaling, whole stage without guard (cpu = mean of {repeats}):");
    println!(
        "{:<7} {:>10} {:>8} {:>11}",
        "pattern", "vertices", "cpu s", "M v/cpu-s·2"
    );
    let mut points: Vec<Vec<(f64, f64)>> = vec![Vec::new(); PATTERNS.len()];
    for target in sizes {
        let mesh = cube(target);
        let nv = mesh.positions.len() as f64;
        for (i, (name, json)) in PATTERNS.iter().enumerate() {
            if only.is_some_and(|o| o != *name) {
                continue;
            }
            let params = unguarded(json);
            let (_, cpu) = best_of(repeats, || texture(&mesh, &params, &NoProgress).unwrap());
            println!(
                "{name:<7} {nv:>10} {cpu:>8.3} {:>11.1}",
                2.0 * nv / 1e6 / cpu
            );
            points[i].push((nv, cpu));
        }
    }
    for ((name, _), p) in PATTERNS.iter().zip(&points) {
        if p.len() > 1 {
            println!(
                "{name:<7} fitted exponent cpu ∝ vertices^k: k = {:.3}",
                fitted_exponent(p)
            );
        }
    }
}

/// The stage's parameters for the pattern `json` with the print-ready guard off.
fn unguarded(json: &str) -> TextureParams {
    let mut params: TextureParams =
        serde_json::from_str(&format!(r#"{{"pattern": {json}}}"#)).unwrap();
    params.guard.enabled = false;
    params
}

/// [`unguarded`] for the catalogue entry `name` of [`PATTERNS`].
fn unguarded_named(name: &str) -> TextureParams {
    let (_, json) = PATTERNS
        .iter()
        .find(|(n, _)| *n == name)
        .unwrap_or_else(|| panic!("unknown pattern {name}"));
    unguarded(json)
}

/// Wall and CPU seconds per phase of [`texture_owned`] (guard off), mean of `repeats` runs; the
/// wall column shows which passes leave a core idle. `(start)` is the time before the first
/// phase (validation, input scan), `(end)` the report after the last. With `up_front`, all
/// copies of the mesh are made before the first run instead of one before each.
fn owned_phases(mesh: &Mesh, name: &str, repeats: usize, up_front: bool) {
    let params = unguarded_named(name);
    let repeats = repeats.max(1);
    let mut total: Vec<(String, f64, f64)> = Vec::new();
    let mut copies: Vec<Mesh> = (0..if up_front { repeats } else { 0 })
        .map(|_| mesh.clone())
        .collect();
    for _ in 0..repeats {
        let copy = copies.pop().unwrap_or_else(|| mesh.clone());
        let timer = bench::PhaseTimer::default();
        timer.phase("(start)", None);
        let out = texture_owned(copy, &params, &timer).unwrap();
        timer.phase("(end)", None);
        let end = std::time::Instant::now();
        let walls = timer.phases(end);
        let cpus = timer.cpu_phases();
        drop(out);
        let rows: Vec<(String, f64, f64)> = walls
            .into_iter()
            .zip(cpus)
            .map(|((n, w), (_, c))| (n, w, c))
            .collect();
        if total.is_empty() {
            total = rows;
        } else {
            for (t, r) in total.iter_mut().zip(rows) {
                t.1 += r.1;
                t.2 += r.2;
            }
        }
    }
    let r = repeats as f64;
    let copies = if up_front {
        "copies up front"
    } else {
        "a copy per run"
    };
    println!("{name} texture_owned phases ({copies}), mean of {repeats}: wall s, cpu s");
    let (mut w, mut c) = (0.0, 0.0);
    for (n, tw, tc) in &total {
        println!("  {n:<24} {:>7.4} {:>7.4}", tw / r, tc / r);
        w += tw / r;
        c += tc / r;
    }
    println!("  {:<24} {w:>7.4} {c:>7.4}", "total");
}

fn main() {
    let mut args = std::env::args().skip(1);
    let repeats: usize = args.next().map_or(3, |s| s.parse().unwrap());
    let only = args.next().filter(|s| s != "all");
    let mode = args.next();
    let with_scaling = mode.as_deref().is_none_or(|s| s != "noscaling");
    let mesh = cube(2e6);
    if let Some(m @ ("phases" | "phases_owned")) = mode.as_deref() {
        let name = only.as_deref().unwrap_or("scales");
        owned_phases(&mesh, name, repeats, m == "phases_owned");
        return;
    }
    if mode.as_deref() == Some("heights") {
        // `f` alone over all vertices, in the displacement pass's batches of 256.
        let name = only.as_deref().unwrap_or("scales");
        let field = unguarded_named(name).pattern.height_field();
        let mut out = vec![0.0f32; mesh.positions.len()];
        let (wall, cpu) = best_of(repeats, || {
            out.par_chunks_mut(1 << 13)
                .zip(mesh.positions.par_chunks(1 << 13))
                .for_each(|(o, ps)| {
                    for (o, ps) in o.chunks_mut(256).zip(ps.chunks(256)) {
                        field.heights(ps, o);
                    }
                });
            std::hint::black_box(&out);
        });
        println!("{name} f alone: wall {wall:.4} s, cpu {cpu:.4} s (mean of {repeats})");
        return;
    }
    if mode.as_deref() == Some("profile_owned") {
        // As `profile`, through `texture_owned` (copies made before the clock starts).
        let name = only.as_deref().unwrap_or("scales");
        let params = unguarded_named(name);
        let mut copies: Vec<Mesh> = (0..repeats.max(1)).map(|_| mesh.clone()).collect();
        let (wall, cpu) = best_of(repeats, || {
            texture_owned(copies.pop().unwrap(), &params, &NoProgress).unwrap()
        });
        println!("{name} stage owned: wall {wall:.3} s, cpu {cpu:.3} s (mean of {repeats})");
        return;
    }
    if mode.as_deref() == Some("profile") {
        // Only the unguarded stage, `repeats` times: for `perf record` / callgrind.
        let name = only.as_deref().unwrap_or("scales");
        let params = unguarded_named(name);
        let (wall, cpu) = best_of(repeats, || texture(&mesh, &params, &NoProgress).unwrap());
        println!("{name} stage: wall {wall:.3} s, cpu {cpu:.3} s (mean of {repeats})");
        return;
    }
    let m = mesh.positions.len() as f64 / 1e6;
    println!(
        "cube 57.7 mm at 0.1 mm: {:.2} M vertices, {} threads; wall = best of {repeats}, cpu = mean",
        m,
        rayon::current_num_threads()
    );
    println!("M v/cpu-s·2 = 2-core rate from CPU time (the machine is shared)");
    println!(
        "{:<7} {:<12} {:>8} {:>8} {:>7} {:>11}",
        "pattern", "what", "wall s", "cpu s", "M v/s", "M v/cpu-s·2"
    );
    let row = |name: &str, what: &str, wall: f64, cpu: f64| {
        println!(
            "{name:<7} {what:<12} {wall:>8.3} {cpu:>8.3} {:>7.1} {:>11.1}",
            m / wall,
            2.0 * m / cpu
        );
    };
    for (name, json) in PATTERNS {
        if only.as_deref().is_some_and(|o| o != name) {
            continue;
        }
        let guarded: TextureParams =
            serde_json::from_str(&format!(r#"{{"pattern": {json}}}"#)).unwrap();
        let mut unguarded = guarded.clone();
        unguarded.guard.enabled = false;
        let (wall, cpu) = best_of(repeats, || texture(&mesh, &unguarded, &NoProgress).unwrap());
        row(name, "stage", wall, cpu);
        // The owned entry point (the pipeline's case): copies made before the clock starts.
        let mut copies: Vec<Mesh> = (0..repeats.max(1)).map(|_| mesh.clone()).collect();
        let (wall, cpu) = best_of(repeats, || {
            texture_owned(copies.pop().unwrap(), &unguarded, &NoProgress).unwrap()
        });
        row(name, "stage owned", wall, cpu);
        for (phase, cpu) in phases(&mesh, &unguarded, repeats) {
            println!("{:<7}   {phase:<38} {cpu:>8.3}", "");
        }
        let field = guarded.pattern.height_field();
        let (wall, cpu) = best_of(repeats, || {
            mesh.positions
                .par_iter()
                .with_min_len(4096)
                .map(|&p| field.height(p))
                .collect::<Vec<f32>>()
        });
        row(name, "f only", wall, cpu);
        // The same through the batch method the stage uses (`HeightField::heights`).
        let (wall, cpu) = best_of(repeats, || {
            let mut out = vec![0.0f32; mesh.positions.len()];
            out.par_chunks_mut(4096)
                .zip(mesh.positions.par_chunks(4096))
                .for_each(|(o, ps)| field.heights(ps, o));
            out
        });
        row(name, "f batch", wall, cpu);
        let (wall, cpu) = best_of(1, || texture(&mesh, &guarded, &NoProgress).unwrap());
        row(name, "stage+guard", wall, cpu);
    }
    drop(mesh);
    if with_scaling {
        scaling(repeats, only.as_deref());
    }
}

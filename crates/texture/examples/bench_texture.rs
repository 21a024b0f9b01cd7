//! Texture stage throughput on a 2 M-vertex cube (0.1 mm grid) for `scales`, `wood` with
//! turbulence and `noise`: the whole stage (`texture`: setup with edge smoothing, evaluation,
//! masks, displacement) and the evaluation of `f` alone.
//!
//! `cargo run --release -p solidtex-texture --example bench_texture [-- REPEATS]`
#![allow(clippy::print_stdout)]

use std::time::Instant;

use rayon::prelude::*;
use solidtex_mesh::{NoProgress, Vec3, primitives};
use solidtex_texture::{TextureParams, texture};

/// CPU seconds (user + system) of this process so far (`/proc/self/stat`, 10 ms ticks).
fn cpu_seconds() -> f64 {
    let stat = std::fs::read_to_string("/proc/self/stat").unwrap_or_default();
    let after = stat.rsplit(')').next().unwrap_or("");
    let f: Vec<f64> = after
        .split_whitespace()
        .filter_map(|x| x.parse().ok())
        .collect();
    f.get(10)
        .zip(f.get(11))
        .map_or(0.0, |(u, s)| (u + s) / 100.0)
}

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
    let repeats: usize = std::env::args().nth(1).map_or(3, |s| s.parse().unwrap());
    let mesh = primitives::box_mesh(Vec3::ZERO, Vec3::splat(57.7), 577);
    let m = mesh.positions.len() as f64 / 1e6;
    println!(
        "cube 57.7 mm at 0.1 mm: {:.2} M vertices, {} threads",
        m,
        rayon::current_num_threads()
    );
    println!(
        "wall = best of {repeats}; M v/cpu-s·2 = 2-core rate from CPU time (machine is shared)"
    );
    println!(
        "{:<7} {:>9} {:>8} {:>7} {:>11} {:>9} {:>8} {:>7} {:>11}",
        "pattern",
        "stage s",
        "cpu s",
        "M v/s",
        "M v/cpu-s·2",
        "f only s",
        "cpu s",
        "M v/s",
        "M v/cpu-s·2"
    );
    for (name, json) in [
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
    ] {
        let params: TextureParams =
            serde_json::from_str(&format!(r#"{{"pattern": {json}}}"#)).unwrap();
        let (stage, stage_cpu) = best_of(repeats, || texture(&mesh, &params, &NoProgress).unwrap());
        let field = params.pattern.height_field();
        let (eval, eval_cpu) = best_of(repeats, || {
            mesh.positions
                .par_iter()
                .with_min_len(4096)
                .map(|&p| field.height(p))
                .collect::<Vec<f32>>()
        });
        println!(
            "{name:<7} {stage:>9.3} {stage_cpu:>8.3} {:>7.1} {:>11.1} {eval:>9.3} {eval_cpu:>8.3} {:>7.1} {:>11.1}",
            m / stage,
            2.0 * m / stage_cpu,
            m / eval,
            2.0 * m / eval_cpu
        );
    }
}

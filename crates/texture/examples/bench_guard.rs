//! Extra cost of the print-ready guard on a 2 M-triangle cube with no conflicts
//! (`box_mesh(.., 410)`, 40 mm, ≈ 0.1 mm cells): the texture stage with the guard off and on,
//! same run, best wall time of REPEATS, and CPU seconds per run (the machine is shared).
//!
//! `cargo run --release -p solidtex-texture --example bench_guard [-- REPEATS [CASE [cert]]]`,
//! CASE one of `scales`, `noise`, `plain` (scales along plain normals: many conflicts); default
//! all. A third argument `cert` skips the `certificate: false` runs. CPU figures are the best
//! of REPEATS runs; the phase table is each phase's best CPU over REPEATS more runs (per-thread
//! run times, nanosecond resolution: `solidtex_mesh::bench::PhaseTimer`). A fourth argument
//! `off` also prints the phase table of the unguarded stage (which phases the two share).
#![allow(clippy::print_stdout)]

use std::time::Instant;

use solidtex_mesh::bench::{PhaseTimer, cpu_seconds};
use solidtex_mesh::{NoProgress, Vec3, primitives};
use solidtex_texture::{TextureParams, texture};

/// Best wall and best CPU seconds over `repeats` runs, and the last result.
fn best_of<T>(repeats: usize, mut f: impl FnMut() -> T) -> (f64, f64, T) {
    let (mut best, mut best_cpu) = (f64::INFINITY, f64::INFINITY);
    let mut last = None;
    for _ in 0..repeats {
        let (t, cpu0) = (Instant::now(), cpu_seconds());
        let r = f();
        best = best.min(t.elapsed().as_secs_f64());
        best_cpu = best_cpu.min(cpu_seconds() - cpu0);
        last = Some(r);
    }
    let r = last.expect("repeats ≥ 1");
    (best, best_cpu, r)
}

/// Per phase, the best CPU (and its wall) over `repeats` runs of `run` (which returns the
/// run's timer), and the sum of the guard's phases: phases are short, so single runs are
/// dominated by the other users' load.
fn phase_table(repeats: usize, mut run: impl FnMut() -> PhaseTimer) {
    let mut best: Vec<(String, f64, f64)> = Vec::new();
    for _ in 0..repeats {
        let timer = run();
        let end = Instant::now();
        let times: Vec<(String, f64, f64)> = timer
            .phases(end)
            .into_iter()
            .zip(timer.cpu_phases())
            .map(|((name, wall), (_, cpu))| (name, wall, cpu))
            .collect();
        if best.is_empty() {
            best = times;
        } else {
            for (b, t) in best.iter_mut().zip(times) {
                if t.2 < b.2 {
                    *b = t;
                }
            }
        }
    }
    let guard: f64 = best
        .iter()
        .filter(|b| b.0.starts_with("guard"))
        .map(|b| b.2)
        .sum();
    for (name, wall, cpu) in &best {
        println!("    {name:<36} {wall:>5.2} s wall {cpu:>5.3} s CPU");
    }
    println!("    sum of the guard phases (best each)  {guard:>5.3} s CPU");
}

fn main() {
    let repeats: usize = std::env::args().nth(1).map_or(2, |s| s.parse().unwrap());
    let only = std::env::args().nth(2).filter(|s| s != "all");
    let cert_only = std::env::args().nth(3).is_some_and(|s| s == "cert");
    let off_phases = std::env::args().nth(4).is_some_and(|s| s == "off");
    let mesh = primitives::box_mesh(Vec3::ZERO, Vec3::splat(40.0), 410);
    println!(
        "cube 40 mm, {} triangles, {} vertices, {} threads",
        mesh.triangles.len(),
        mesh.positions.len(),
        rayon::current_num_threads()
    );
    // The last case has many conflicts: plain normals fold all 12 edges of the cube.
    let scales = r#"{"kind": "scales", "size": 1.0, "height": 0.5}"#;
    let noise =
        r#"{"kind": "noise", "amplitude": 0.3, "feature_size": 2.0, "octaves": 3, "seed": 4}"#;
    let plain = r#", "direction_smoothing": {"radius": 0}"#;
    let cases = [
        ("scales", scales, ""),
        ("noise", noise, ""),
        ("plain", scales, plain),
    ];
    for (name, pattern, extra) in cases {
        if only.as_deref().is_some_and(|o| o != name) {
            continue;
        }
        let p = |on: bool, cert: bool| -> TextureParams {
            serde_json::from_str(&format!(
                r#"{{"pattern": {pattern}, "guard": {{"enabled": {on}, "certificate": {cert}}}{extra}}}"#
            ))
            .unwrap()
        };
        let (off_wall, off_cpu, (a, _)) = best_of(repeats, || {
            texture(&mesh, &p(false, true), &NoProgress).unwrap()
        });
        println!("{pattern}{extra}");
        println!("  guard off: {off_wall:.2} s wall, {off_cpu:.2} s CPU");
        for cert in [true, false] {
            if cert_only && !cert {
                continue;
            }
            let (on_wall, on_cpu, (b, rep)) = best_of(repeats, || {
                texture(&mesh, &p(true, cert), &NoProgress).unwrap()
            });
            let g = &rep.guard;
            println!(
                "  guard on, certificate {cert}: {on_wall:.2} s wall, {on_cpu:.2} s CPU | guard/texture \
                 CPU {:.2} (extra {:+.0} % CPU, {:+.0} % wall) | identical output: {} | rays {}, \
                 scanned triangles {} | attenuated {}, pairs before {}, after {}, rounds {}",
                on_cpu / off_cpu,
                100.0 * (on_cpu / off_cpu - 1.0),
                100.0 * (on_wall / off_wall - 1.0),
                a.positions == b.positions,
                g.rays_cast,
                g.triangles_scanned,
                g.vertices_attenuated,
                g.intersecting_pairs_before,
                g.intersecting_pairs_after,
                g.rounds
            );
        }
        if off_phases {
            println!("  phases, guard off:");
            phase_table(repeats, || {
                let timer = PhaseTimer::default();
                texture(&mesh, &p(false, true), &timer).unwrap();
                timer
            });
            println!("  phases, guard on:");
        }
        phase_table(repeats, || {
            let timer = PhaseTimer::default();
            texture(&mesh, &p(true, true), &timer).unwrap();
            timer
        });
    }
}

//! The planar fast path against the iterative path, same input, same process, CPU time each.
//!
//! ```text
//! cargo run --release -p solidtex-remesh --example bench_planar -- [--iterative] [--check] \
//!     [--mixed] [--band B] [--rounds R] [--stl FILE] [--out DIR] L...
//! ```
//! One JSON line per run: process CPU seconds (user + system, from /proc/self/stat, so both
//! threads count), wall seconds, the report, and with `--check` the print-ready check of the
//! output. `--iterative` adds a run with `planar: "off"`, `--mixed` one with `"mixed"` (a mixed
//! run that fell back reports exactly what the `"off"` run does). `--band`/`--rounds` override the fast path's band (lattice spacings) and seam
//! relaxation rounds for parameter sweeps. Without `--stl`, the study cube
//! `box_mesh(0, 20³, 11)` (1 452 triangles).
#![allow(clippy::print_stdout)]

use std::path::Path;
use std::time::Instant;

use solidtex_mesh::bench::cpu_seconds;
use solidtex_mesh::{Mesh, NoProgress, Vec3, primitives};
use solidtex_remesh::{PlanarMode, RemeshParams, RemeshReport, remesh, remesh_planar_experiment};
use solidtex_stl::StlFormat;

fn check_line(m: &Mesh) -> String {
    let r = solidtex_mesh::check::check(m, &solidtex_mesh::check::CheckParams::default());
    format!(
        "{{\"print_ready\": {}, \"watertight\": {}, \"vertex_manifold\": {}, \"self_intersecting_pairs\": {:?}}}",
        r.print_ready, r.watertight, r.vertex_manifold, r.self_intersecting_pairs
    )
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let (mut iterative, mut check, mut mixed) = (false, false, false);
    let (mut band, mut rounds): (Option<f64>, Option<u32>) = (None, None);
    let (mut stl, mut out_dir): (Option<String>, Option<String>) = (None, None);
    let mut lengths = Vec::new();
    let mut it = args.iter();
    while let Some(a) = it.next() {
        match a.as_str() {
            "--iterative" => iterative = true,
            "--check" => check = true,
            "--mixed" => mixed = true,
            "--band" => band = it.next().and_then(|s| s.parse().ok()),
            "--rounds" => rounds = it.next().and_then(|s| s.parse().ok()),
            "--stl" => stl = it.next().cloned(),
            "--out" => out_dir = it.next().cloned(),
            l => lengths.push(l.parse::<f32>().expect("edge length")),
        }
    }
    let (name, input) = match &stl {
        Some(p) => (
            p.clone(),
            solidtex_stl::read_stl(Path::new(p)).expect("read STL"),
        ),
        None => (
            "cube20_grid".to_owned(),
            primitives::box_mesh(Vec3::ZERO, Vec3::splat(20.0), 11),
        ),
    };
    for &l in &lengths {
        let mut runs: Vec<(&str, RemeshParams)> = vec![("auto", RemeshParams::new(l))];
        if mixed {
            runs.push((
                "mixed",
                RemeshParams {
                    planar: PlanarMode::Mixed,
                    ..RemeshParams::new(l)
                },
            ));
        }
        if iterative {
            runs.push((
                "off",
                RemeshParams {
                    planar: PlanarMode::Off,
                    ..RemeshParams::new(l)
                },
            ));
        }
        for (mode, params) in runs {
            let (c0, t0) = (cpu_seconds(), Instant::now());
            let result: Option<(Mesh, RemeshReport)> = match (mode, band, rounds) {
                ("auto" | "mixed", Some(_), _) | ("auto" | "mixed", _, Some(_)) => {
                    remesh_planar_experiment(
                        &input,
                        &params,
                        band.unwrap_or(0.6),
                        rounds.unwrap_or(1),
                    )
                    .expect("remesh")
                }
                _ => Some(remesh(&input, &params, &NoProgress).expect("remesh")),
            };
            let (cpu, wall) = (cpu_seconds() - c0, t0.elapsed().as_secs_f64());
            let Some((out, report)) = result else {
                println!(
                    "{{\"input\": \"{name}\", \"L\": {l}, \"planar\": \"{mode}\", \"applies\": false}}"
                );
                continue;
            };
            println!(
                "{{\"input\": \"{name}\", \"L\": {l}, \"planar\": \"{mode}\", \"path\": \"{}\", \"cpu_s\": {cpu:.2}, \"wall_s\": {wall:.2}, \"report\": {}}}",
                if report.iterations == 0 {
                    "planar"
                } else {
                    "iterative"
                },
                serde_json::to_string(&report).expect("json")
            );
            if check {
                println!(
                    "{{\"L\": {l}, \"planar\": \"{mode}\", \"output_check\": {}}}",
                    check_line(&out)
                );
            }
            if let Some(dir) = &out_dir {
                solidtex_stl::write_stl(
                    Path::new(&format!("{dir}/{mode}_{l}.stl")),
                    &out,
                    StlFormat::Binary,
                )
                .expect("write STL");
            }
        }
    }
}

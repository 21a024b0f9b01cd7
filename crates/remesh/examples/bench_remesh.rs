//! Remeshing benchmark on the study cube (and any STL), optionally side by side with PyMeshLab.
//!
//! ```text
//! cargo run --release -p solidtex-remesh --example bench_remesh -- [--peer] [--check] [--planar auto|mixed|off] [--iterations N] L... [--stl FILE]
//! ```
//! Prints one JSON line per run: wall time, output size and the report; with `--peer`, runs
//! `../shared/tools/peer_remesh.py` on the same input and L right after and prints its line and
//! the time ratio. With `--check`, also runs `solidtex_mesh::check` on the input and each output
//! (print-readiness, self-intersecting pairs; not timed). For peak memory, run one L under `/usr/bin/time -v`.
//! `--planar` sets `RemeshParams::planar` (default `auto`: the study cube takes the planar fast
//! path; `off` measures the iterations).
#![allow(clippy::print_stdout)]

use std::path::Path;
use std::time::Instant;

use solidtex_mesh::bench::cpu_seconds;
use solidtex_mesh::{Mesh, Vec3, primitives};
use solidtex_remesh::{PlanarMode, RemeshParams, remesh};
use solidtex_stl::StlFormat;

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let mut peer = false;
    let mut check = false;
    let mut iterations = 10;
    let mut planar = PlanarMode::Auto;
    let mut stl: Option<String> = None;
    let mut out_dir: Option<String> = None;
    let mut lengths = Vec::new();
    let mut it = args.iter();
    while let Some(a) = it.next() {
        match a.as_str() {
            "--peer" => peer = true,
            "--check" => check = true,
            // The iterative remesher alone, without the planar fast path.
            "--no-planar" => planar = PlanarMode::Off,
            "--iterations" => iterations = it.next().expect("N").parse().expect("N"),
            "--stl" => stl = it.next().cloned(),
            "--planar" => {
                planar = match it.next().map(String::as_str) {
                    Some("off") => PlanarMode::Off,
                    Some("mixed") => PlanarMode::Mixed,
                    _ => PlanarMode::Auto,
                }
            }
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
    let input_path = format!("/tmp/bench_remesh_input_{}.stl", std::process::id());
    if peer {
        solidtex_stl::write_stl(Path::new(&input_path), &input, StlFormat::Binary)
            .expect("write STL");
    }
    let summary = |m: &Mesh| {
        let r = solidtex_mesh::check::check(m, &solidtex_mesh::check::CheckParams::default());
        format!(
            "{{\"print_ready\": {}, \"watertight\": {}, \"vertex_manifold\": {}, \"self_intersecting_pairs\": {:?}, \"reasons\": {:?}}}",
            r.print_ready, r.watertight, r.vertex_manifold, r.self_intersecting_pairs, r.reasons
        )
    };
    if check {
        println!("{{\"input_check\": {}}}", summary(&input));
    }
    let mut times = Vec::new();
    for &l in &lengths {
        let params = RemeshParams {
            iterations,
            planar,
            ..RemeshParams::new(l)
        };
        let (t0, c0) = (Instant::now(), cpu_seconds());
        let phases = solidtex_mesh::bench::PhaseTimer::default();
        let (out, report) = remesh(&input, &params, &phases).expect("remesh");
        let secs = t0.elapsed().as_secs_f64();
        let cpu = cpu_seconds() - c0;
        times.push((out.triangle_count() as f64, cpu));
        println!(
            "{{\"tool\": \"solidtex\", \"input\": \"{name}\", \"L\": {l}, \"seconds\": {secs:.3}, \"cpu_s\": {cpu:.2}, \"cpu_phases\": \"{}\", \"threads\": {}, \"report\": {}}}",
            phases.cpu_summary("remesh: ").trim(),
            rayon::current_num_threads(),
            serde_json::to_string(&report).expect("json")
        );
        if check {
            println!("{{\"L\": {l}, \"output_check\": {}}}", summary(&out));
        }
        if let Some(dir) = &out_dir {
            solidtex_stl::write_stl(
                Path::new(&format!("{dir}/solidtex_{l}.stl")),
                &out,
                StlFormat::Binary,
            )
            .expect("write STL");
        }
        if peer {
            let peer_out = format!("/tmp/bench_remesh_peer_{}.stl", std::process::id());
            let o = std::process::Command::new("python3")
                .args([
                    "/work/shared/tools/peer_remesh.py",
                    &input_path,
                    &l.to_string(),
                    &iterations.to_string(),
                    &peer_out,
                ])
                .output()
                .expect("run peer_remesh.py");
            let line = String::from_utf8_lossy(&o.stdout).trim().to_owned();
            println!("{line}");
            let peer_cpu = line
                .split("\"cpu_s\": ")
                .nth(1)
                .and_then(|s| s.split(',').next())
                .and_then(|s| s.parse::<f64>().ok());
            let peer_wall = line
                .split("\"seconds\": ")
                .nth(1)
                .and_then(|s| s.split(',').next())
                .and_then(|s| s.parse::<f64>().ok());
            if let (Some(c), Some(w)) = (peer_cpu, peer_wall) {
                println!(
                    "{{\"L\": {l}, \"ratio_wall\": {:.2}, \"ratio_peer_cpu_over_our_wall\": {:.2}, \"ratio_cpu\": {:.2}}}",
                    w / secs,
                    c / secs,
                    c / cpu.max(1e-9)
                );
            }
            let _ = std::fs::remove_file(&peer_out);
        }
    }
    if times.len() >= 2 {
        // Least-squares slope of log(time) against log(triangles).
        let pts: Vec<(f64, f64)> = times.iter().map(|&(n, t)| (n.ln(), t.ln())).collect();
        let mx = pts.iter().map(|p| p.0).sum::<f64>() / pts.len() as f64;
        let my = pts.iter().map(|p| p.1).sum::<f64>() / pts.len() as f64;
        let slope = pts.iter().map(|p| (p.0 - mx) * (p.1 - my)).sum::<f64>()
            / pts.iter().map(|p| (p.0 - mx).powi(2)).sum::<f64>();
        println!(
            "{{\"fitted_exponent_cpu\": {slope:.3}, \"points_triangles_cpu_s\": {:?}}}",
            times
        );
    }
    if peer {
        let _ = std::fs::remove_file(&input_path);
    }
}

//! Decimation benchmark, side by side in one run: this crate's certified quadric decimator,
//! meshoptimizer (verified by the same measure) and PyMeshLab's quadric edge collapse (searched
//! for the fraction that gives the same measured Hausdorff distance).
//!
//! Input: the 20 mm cube remeshed at `L` (grid cells of `L` mm) and textured with 0.5 mm high
//! bumps (wavelength 2.5 mm, faded out within 1 mm of the cube's edges); tolerance 0.01 mm.
//!
//! ```text
//! cargo run --release -p solidtex-decimate --example bench_decimate -- [L ...] [--stl IN.stl] [--no-pml] [--pml-iters N] [--save-inputs DIR]
//! ```
//! `--save-inputs DIR` writes each procedural cube to `DIR/cube_L.stl` (binary) first, e.g. to
//! time the reference job alone with `decimate_stl DIR/cube_0.05.stl 0.01 --ratio 0.35`.
//! With `--stl`, the input is that (binary) STL instead of the procedural cubes, e.g. the
//! pipeline's own pre-decimate mesh saved by `solidtex run` with a pipeline without `decimate`.
//! Times are CPU seconds of the process (both cores count) and wall seconds; the machine is
//! shared, so compare the ratios measured in the same run. The last lines of each input give
//! issue 6's two time ratios: ours against meshopt's fastest simplify call (target ≤ 2) and
//! against PyMeshLab reducing the same input to 35 % (target ≤ 1/5), first for our full
//! tolerance-driven job, then for the issue's reference job, all three down to 35 % of the
//! input's triangles.
#![allow(clippy::print_stdout)]

#[path = "../tests/common/mod.rs"]
mod common;

use std::path::Path;
use std::process::Command;
use std::time::Instant;

use meshopt::{SimplifyOptions, VertexDataAdapter, simplify, typed_to_bytes};
use solidtex_decimate::{DecimateParams, decimate, hausdorff_with};
use solidtex_mesh::Mesh;
use solidtex_mesh::bench::{PhaseTimer, cpu_seconds};
use solidtex_mesh::bvh::TriangleBvh;
use solidtex_mesh::check::{CheckParams, check};
use solidtex_mesh::intersect::count_self_intersections;
use solidtex_mesh::topology::analyze;

const TOL: f32 = 0.01;

fn timed<T>(f: impl FnOnce() -> T) -> (T, f64, f64) {
    let (c0, t0) = (cpu_seconds(), Instant::now());
    let r = f();
    (r, cpu_seconds() - c0, t0.elapsed().as_secs_f64())
}

/// Our measure of `out` against `input` (the same one the stage reports).
fn measure(out: &Mesh, input: &Mesh, input_bvh: &TriangleBvh, spacing: f32) -> f64 {
    let bvh = TriangleBvh::build(out);
    // Same sampling as the stage's own measure: output every `spacing`, input at vertices,
    // edge midpoints and centroids.
    hausdorff_with(out, &bvh, spacing, input, input_bvh, f32::INFINITY, TOL).max
}

fn sound(out: &Mesh) -> bool {
    let t = analyze(out);
    t.watertight && t.edge_manifold && t.vertex_manifold && {
        let bvh = TriangleBvh::build(out);
        count_self_intersections(out, &bvh, Some(1)) == 0
    }
}

fn meshopt_simplify(m: &Mesh, err: f32) -> Mesh {
    meshopt_simplify_to(m, 0, err)
}

/// meshopt down to `target` triangles (0: no count target) or until its error estimate reaches
/// `err` (mm), whichever comes first.
fn meshopt_simplify_to(m: &Mesh, target: usize, err: f32) -> Mesh {
    let idx: Vec<u32> = m.triangles.iter().flatten().copied().collect();
    let adapter = VertexDataAdapter::new(typed_to_bytes(&m.positions), 12, 0).expect("positions");
    let out = simplify(
        &idx,
        &adapter,
        3 * target,
        err,
        SimplifyOptions::LockBorder | SimplifyOptions::ErrorAbsolute,
        None,
    );
    let mut remap = vec![u32::MAX; m.positions.len()];
    let mut mesh = Mesh::default();
    for t in out.chunks_exact(3) {
        mesh.triangles.push([0, 1, 2].map(|k| {
            let v = t[k] as usize;
            if remap[v] == u32::MAX {
                remap[v] = mesh.positions.len() as u32;
                mesh.positions.push(m.positions[v]);
            }
            remap[v]
        }));
    }
    mesh
}

#[derive(Debug, Default, Clone, Copy)]
struct PmlRun {
    fraction: f64,
    tris: usize,
    ours: f64,
    theirs: f64,
    cpu: f64,
    wall: f64,
}

fn pymeshlab(
    stl: &Path,
    fraction: f64,
    input: &Mesh,
    input_bvh: &TriangleBvh,
    spacing: f32,
) -> Option<PmlRun> {
    let dir = stl.parent()?;
    let out = Command::new("python3")
        .args([
            "/work/shared/tools/peer_decimate.py",
            stl.to_str()?,
            "--fraction",
            &format!("{fraction:.5}"),
        ])
        .args(["--tools", "pymeshlab", "--outdir", dir.to_str()?])
        .output()
        .ok()?;
    let text = String::from_utf8_lossy(&out.stdout);
    let line = text.lines().find(|l| l.contains("pymeshlab"))?;
    let v: serde_json::Value = serde_json::from_str(line).ok()?;
    let path = v["out"].as_str()?;
    let dec = solidtex_stl::read_stl(Path::new(path)).ok()?;
    Some(PmlRun {
        fraction,
        tris: dec.triangles.len(),
        ours: measure(&dec, input, input_bvh, spacing),
        theirs: v["hausdorff_max"].as_f64()?,
        cpu: v["cpu_s"].as_f64()?,
        wall: v["seconds"].as_f64()?,
    })
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let no_pml = args.iter().any(|a| a == "--no-pml");
    let pml_iters: usize = args
        .iter()
        .position(|a| a == "--pml-iters")
        .and_then(|i| args.get(i + 1)?.parse().ok())
        .unwrap_or(5);
    let mut sizes: Vec<f32> = args
        .iter()
        .filter_map(|a| a.parse().ok())
        // Edge lengths in (0, 1) mm: `--pml-iters 0` is a count, not a cube of infinite size.
        .filter(|&l: &f32| l > 0.0 && l < 1.0)
        .collect();
    let stl_in = args
        .iter()
        .position(|a| a == "--stl")
        .and_then(|i| args.get(i + 1))
        .map(std::path::PathBuf::from);
    if sizes.is_empty() && stl_in.is_none() {
        sizes = vec![0.1, 0.05];
    }
    // Inputs: the procedural cubes, then the STL if given (L = 0 marks it).
    let mut inputs: Vec<(String, f32, Mesh)> = sizes
        .iter()
        .map(|&l| {
            let n = (20.0 / l).round() as u32;
            let m = common::textured_cube(20.0, n, 0.5, 2.5, 1.0);
            (format!("20 mm cube at {l} mm, textured 0.5 mm"), l, m)
        })
        .collect();
    let save = args
        .iter()
        .position(|a| a == "--save-inputs")
        .and_then(|i| args.get(i + 1));
    if let Some(dir) = save {
        for (_, l, m) in &inputs {
            let path = Path::new(dir).join(format!("cube_{l}.stl"));
            solidtex_stl::write_stl(&path, m, solidtex_stl::StlFormat::Binary).expect("written");
        }
    }
    if let Some(p) = &stl_in {
        let m = solidtex_stl::read_stl(p).expect("readable STL");
        inputs.push((p.display().to_string(), 0.0, m));
    }
    let tmp = std::env::temp_dir().join("solidtex_bench_decimate");
    std::fs::create_dir_all(&tmp).expect("temp dir");
    println!("tolerance {TOL} mm; times: CPU s / wall s");
    for (name, l, input) in inputs {
        let spacing = 0.7 * (0.5 * l).max(5.0 * TOL);
        println!("\n== {name}: {} triangles", input.triangles.len());
        let input_bvh = TriangleBvh::build(&input);

        // This crate.
        let params = DecimateParams::with_tolerance(TOL);
        let phases = PhaseTimer::default();
        let ((out, rep), cpu, wall) =
            timed(|| decimate(&input, &params, &phases).expect("decimate"));
        let phase_cpu = phases.cpu_summary("decimate: ");
        let ready = check(&out, &CheckParams::default()).print_ready;
        println!(
            "solidtex-decimate: {} tris, reduction {:.1} %, Hausdorff {:.5} mm (bound {:.5}), print-ready {ready}, {cpu:.2} / {wall:.2} s, passes {}",
            rep.triangles_out,
            100.0 * rep.reduction,
            rep.max_deviation,
            rep.bound,
            rep.attempts
        );
        println!("  rejected {:?}", rep.rejected);
        println!("  phases (CPU s, both threads):{phase_cpu}");

        // meshopt: strongest verified result over a sweep of its (under-reported) error target.
        let mut best: Option<(f32, usize, f64, f64, f64)> = None;
        let (mut sweep_cpu, mut sweep_wall) = (0.0, 0.0);
        let (mut fastest_cpu, mut fastest_wall) = (f64::INFINITY, f64::INFINITY);
        for f in [1.0f32, 0.5, 0.25, 0.125, 0.0625] {
            let ((m, c, w), vc, vw) = timed(|| timed(|| meshopt_simplify(&input, f * TOL)));
            let (ok, h) = {
                let h = measure(&m, &input, &input_bvh, spacing);
                (h <= TOL as f64 && sound(&m), h)
            };
            sweep_cpu += vc;
            sweep_wall += vw;
            (fastest_cpu, fastest_wall) = (fastest_cpu.min(c), fastest_wall.min(w));
            println!(
                "  meshopt error {:.4}: {} tris, Hausdorff {h:.5}, verified {ok}, simplify {c:.2} / {w:.2} s",
                f * TOL,
                m.triangles.len()
            );
            if ok && best.is_none_or(|b| m.triangles.len() < b.1) {
                // Cost of one verified call: simplify, measure and checks.
                best = Some((f * TOL, m.triangles.len(), h, vc, vw));
            }
        }
        match best {
            Some((e, tris, h, c, w)) => println!(
                "meshopt verified: error {e:.4}: {tris} tris, Hausdorff {h:.5}, simplify+verify {c:.2} / {w:.2} s (sweep {sweep_cpu:.2} / {sweep_wall:.2} s); ours/meshopt tris {:.3}, time ratio (CPU) {:.2}",
                rep.triangles_out as f64 / tris as f64,
                cpu / c
            ),
            None => println!("meshopt verified: none of the sweep passed"),
        }
        // Issue 6's second time target: within 2× of meshopt (its fastest simplify call).
        println!(
            "ours/meshopt fastest call: CPU {:.2}, wall {:.2} (target ≤ 2)",
            cpu / fastest_cpu,
            wall / fastest_wall
        );

        // The issue's reference job, the same for all three: the input down to 35 % of its
        // triangles (ours also within the tolerance, meshopt with no error bound, unverified).
        let ref_tris = (0.35 * input.triangles.len() as f64).round() as usize;
        let ref_params = DecimateParams {
            target_ratio: Some(0.35),
            ..DecimateParams::with_tolerance(TOL)
        };
        let ((ref_out, ref_rep), ref_cpu, ref_wall) =
            timed(|| decimate(&input, &ref_params, &phases).expect("decimate to 35 %"));
        let ((mo, mo_cpu, mo_wall), _, _) =
            timed(|| timed(|| meshopt_simplify_to(&input, ref_tris, f32::MAX)));
        let mo_h = measure(&mo, &input, &input_bvh, spacing);
        println!(
            "reference job, 35 %: ours {} tris, Hausdorff {:.5}, {ref_cpu:.2} / {ref_wall:.2} s; meshopt {} tris, Hausdorff {mo_h:.5} (unverified), {mo_cpu:.2} / {mo_wall:.2} s; ours/meshopt CPU {:.2}, wall {:.2} (target ≤ 2)",
            ref_out.triangles.len(),
            ref_rep.max_deviation,
            mo.triangles.len(),
            ref_cpu / mo_cpu,
            ref_wall / mo_wall
        );
        if no_pml {
            continue;
        }
        // PyMeshLab: bisection on the fraction for the same measured Hausdorff distance.
        let stl = match (&stl_in, l == 0.0) {
            (Some(p), true) => p.clone(),
            _ => {
                let p = tmp.join(format!("cube_tex_{l}.stl"));
                solidtex_stl::write_stl(&p, &input, solidtex_stl::StlFormat::Binary)
                    .expect("write stl");
                p
            }
        };
        let target = rep.max_deviation;
        let (mut lo, mut hi) = (0.02f64, 0.9f64);
        let mut f = (1.0 - rep.reduction).clamp(lo, hi);
        let mut runs = Vec::new();
        for _ in 0..pml_iters {
            let Some(r) = pymeshlab(&stl, f, &input, &input_bvh, spacing) else {
                println!("PyMeshLab: run failed (is pymeshlab installed?)");
                break;
            };
            println!(
                "  PyMeshLab fraction {:.4}: {} tris, Hausdorff ours {:.5} / theirs {:.5}, {:.2} / {:.2} s",
                r.fraction, r.tris, r.ours, r.theirs, r.cpu, r.wall
            );
            runs.push(r);
            if r.ours > target {
                lo = f;
            } else {
                hi = f;
            }
            f = 0.5 * (lo + hi);
        }
        // The fewest triangles PyMeshLab needed to be at or under our measured distance.
        if let Some(r) = runs
            .iter()
            .filter(|r| r.ours <= target)
            .min_by_key(|r| r.tris)
        {
            println!(
                "PyMeshLab at equal Hausdorff: fraction {:.4}, {} tris (ours/PyMeshLab {:.3}), {:.2} / {:.2} s; time ratio ours/PyMeshLab (CPU) {:.3}",
                r.fraction,
                r.tris,
                rep.triangles_out as f64 / r.tris as f64,
                r.cpu,
                r.wall,
                cpu / r.cpu
            );
        } else if let Some(r) = runs.last() {
            println!(
                "PyMeshLab: no run reached our Hausdorff {target:.5}; last {} tris at {:.5}",
                r.tris, r.ours
            );
        }
        // Issue 6's time reference: PyMeshLab to 35 % of the input (target: ours ≤ 1/5 of it).
        if let Some(r) = pymeshlab(&stl, 0.35, &input, &input_bvh, spacing) {
            println!(
                "PyMeshLab reference, fraction 0.35: {} tris, {:.2} / {:.2} s; ours/reference (CPU) {:.3} (target ≤ 0.2)",
                r.tris,
                r.cpu,
                r.wall,
                cpu / r.cpu
            );
            println!(
                "reference job, 35 %: ours/PyMeshLab CPU {:.3}, wall {:.3} (target ≤ 0.2)",
                ref_cpu / r.cpu,
                ref_wall / r.wall
            );
        }
    }
}

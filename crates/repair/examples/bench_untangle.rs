//! Cost of `remove_self_intersections` on a large mesh with a few local folds:
//!
//! `cargo run --release -p solidtex-repair --example bench_untangle -- [SEGMENTS] [FOLDS]`
//!
//! Builds a UV sphere of radius 50 mm with `SEGMENTS` × `SEGMENTS/2` quads (`SEGMENTS²`
//! triangles; 1024 gives 1.0 M), pushes `FOLDS` equator vertices along the equator past their
//! neighbour (each fan folds over and crosses the neighbour's triangles), and measures the CPU
//! seconds of `repair` on it against the same call on the clean sphere (the baseline: what the
//! intersection scan alone costs). Prints one JSON line with the ratio and the removal report.
#![allow(clippy::print_stdout)]

use solidtex_mesh::bench::timed;
use solidtex_mesh::{Mesh, NoProgress, Vec3, primitives};
use solidtex_repair::{RepairParams, repair};

fn with_folds(clean: &Mesh, segments: u32, folds: usize) -> Mesh {
    let mut m = clean.clone();
    let step = std::f32::consts::TAU / segments as f32;
    for f in 0..folds {
        let a = f as f32 * std::f32::consts::TAU / folds as f32;
        let q = Vec3::new(50.0 * a.cos(), 50.0 * a.sin(), 0.0);
        let v = (0..m.vertex_count())
            .min_by(|&i, &j| {
                m.positions[i]
                    .distance(q)
                    .total_cmp(&m.positions[j].distance(q))
            })
            .unwrap();
        let p = m.positions[v];
        let b = a + 1.5 * step;
        m.positions[v] = Vec3::new(50.0 * b.cos(), 50.0 * b.sin(), p.z);
    }
    m
}

fn main() {
    let args: Vec<usize> = std::env::args()
        .skip(1)
        .map(|a| a.parse().expect("number"))
        .collect();
    let segments = args.first().copied().unwrap_or(1024) as u32;
    let folds = args.get(1).copied().unwrap_or(8);
    let clean = primitives::uv_sphere(Vec3::ZERO, 50.0, segments, segments / 2);
    let folded = with_folds(&clean, segments, folds);
    let params = RepairParams {
        max_self_intersection_deviation: 1.0,
        ..RepairParams::default()
    };
    let (_, base) = timed(|| repair(&clean, &params, &NoProgress).expect("clean sphere"));
    let (result, fixed) = timed(|| repair(&folded, &params, &NoProgress));
    let (out, report) = result.expect("folded sphere");
    let removal = report.self_intersections_removed.expect("removal");
    println!(
        "{{\"triangles\":{},\"folds\":{folds},\"clean_cpu_s\":{:.3},\"folded_cpu_s\":{:.3},\"ratio\":{:.2},\
         \"pairs_in\":{},\"rounds\":{},\"triangles_removed\":{},\"triangles_added\":{},\"max_deviation\":{},\
         \"triangles_out\":{}}}",
        folded.triangle_count(),
        base.cpu,
        fixed.cpu,
        fixed.cpu / base.cpu,
        removal.pairs_in,
        removal.rounds,
        removal.triangles_removed,
        removal.triangles_added,
        removal.max_deviation,
        out.triangle_count()
    );
}

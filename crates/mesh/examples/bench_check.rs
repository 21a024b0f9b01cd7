//! Benchmark of the mesh core on ~2 M-triangle meshes: topology, BVH build, self-intersections,
//! the whole `check`, and closest-point / ray queries.
//!
//! `cargo run --release -p solidtex-mesh --example bench_check [-- CELLS]` (default 410: a box of
//! 12·410² ≈ 2.02 M triangles, and a UV sphere of similar size).
#![allow(clippy::print_stdout)]

use std::time::Instant;

use rayon::prelude::*;
use solidtex_mesh::adjacency::EdgeTable;
use solidtex_mesh::bench::cpu_seconds;
use solidtex_mesh::intersect::self_intersections_with;
use solidtex_mesh::topology::analyze;
use solidtex_mesh::{CheckParams, Mesh, TriangleBvh, Vec3, check, primitives};

fn time<T>(label: &str, f: impl FnOnce() -> T) -> T {
    let (t, c) = (Instant::now(), cpu_seconds());
    let r = f();
    println!(
        "  {label:<36} {:>7.3} s wall {:>7.2} s cpu",
        t.elapsed().as_secs_f64(),
        cpu_seconds() - c
    );
    r
}

/// A BVH builder under test.
type Builder = fn(&Mesh) -> TriangleBvh;

fn bench(name: &str, m: &Mesh) {
    println!(
        "{name}: {} triangles, {} vertices, {} threads",
        m.triangles.len(),
        m.positions.len(),
        rayon::current_num_threads()
    );
    time("edge table", || EdgeTable::build(m));
    let topo = time("topology analyze (incl. edge table)", || analyze(m));
    let report = time("check (topology + BVH + self-int.)", || {
        check(m, &CheckParams::default())
    });
    println!(
        "  -> print_ready {}, watertight {}, genus {:?}",
        report.print_ready,
        topo.watertight,
        topo.component_info.first().and_then(|c| c.genus)
    );
    let builders: [(&str, Builder); 2] = [
        ("PLOC (build)", TriangleBvh::build),
        ("Morton (build_morton)", TriangleBvh::build_morton),
    ];
    for (name, build) in builders {
        println!("  {name}:");
        let bvh = time("BVH build", || build(m));
        let pairs = time("self-intersections (BVH given)", || {
            self_intersections_with(m, &bvh)
        });
        println!("  -> pairs {}", pairs.len());
        queries(m, &bvh);
    }
}

/// Closest-point and ray queries on `bvh` (over `m`).
fn queries(m: &Mesh, bvh: &TriangleBvh) {
    // Query points: a subsample of the vertices, pushed off the surface by a pseudo-random
    // offset of up to ±0.5 mean edge lengths per axis (like remesh projection after relaxation).
    let size = 100.0 * solidtex_mesh::stats::edge_length_stats(m).mean as f32;
    let n = 1_000_000.min(m.positions.len());
    let step = (m.positions.len() / n).max(1);
    let pts: Vec<Vec3> = (0..n)
        .map(|i| {
            let h = (i as u32).wrapping_mul(2654435761);
            let j = Vec3::new(
                (h & 1023) as f32,
                ((h >> 10) & 1023) as f32,
                ((h >> 20) & 1023) as f32,
            ) / 1023.0
                - 0.5;
            m.positions[i * step] + j * (0.02 * size)
        })
        .collect();
    let t = Instant::now();
    let s: f64 = pts
        .par_iter()
        .map(|&p| bvh.closest_point(p).map_or(0.0, |c| c.distance as f64))
        .sum();
    let dt = t.elapsed().as_secs_f64();
    println!(
        "  closest_point x{n} (parallel)       {dt:>8.3} s  = {:.2} µs/query/thread  (sum {s:.1})",
        dt * 1e6 * rayon::current_num_threads() as f64 / n as f64
    );
    let t = Instant::now();
    let k = n / 4;
    let s: f64 = pts[..k]
        .iter()
        .map(|&p| {
            bvh.closest_point_within(p, 0.01 * size)
                .map_or(0.0, |c| c.distance as f64)
        })
        .sum();
    let dt = t.elapsed().as_secs_f64();
    println!(
        "  closest_point_within x{k} (1 thread) {dt:>7.3} s  = {:.2} µs/query  (sum {s:.1})",
        dt * 1e6 / k as f64
    );
    let c = m.bounding_box().center();
    let t = Instant::now();
    let hits = pts
        .par_iter()
        .filter(|&&p| bvh.ray_cast(c, p - c, 0.0, 10.0).is_some())
        .count();
    let dt = t.elapsed().as_secs_f64();
    println!(
        "  ray_cast x{n} (parallel)            {dt:>8.3} s  = {:.2} µs/ray/thread  ({hits} hits)",
        dt * 1e6 * rayon::current_num_threads() as f64 / n as f64
    );
}

fn main() {
    let cells: u32 = std::env::args()
        .nth(1)
        .and_then(|s| s.parse().ok())
        .unwrap_or(410);
    let m = time("build box mesh", || {
        primitives::box_mesh(Vec3::ZERO, Vec3::splat(20.0), cells)
    });
    bench("box", &m);
    let seg = ((m.triangles.len() / 2) as f64).sqrt() as u32;
    let s = time("build sphere mesh", || {
        primitives::uv_sphere(Vec3::ZERO, 15.0, seg, seg)
    });
    bench("sphere", &s);
}

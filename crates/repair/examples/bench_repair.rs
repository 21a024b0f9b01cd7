//! Repair throughput on a large procedural mesh with scattered defects:
//!
//! `cargo run --release -p solidtex-repair --example bench_repair -- [CELLS] [DEFECTS]`
//!
//! Builds a 100 mm box with `CELLS`² quads per face (`12·CELLS²` triangles; 410 gives 2.0 M),
//! then removes `DEFECTS` scattered triangles (one-triangle holes), reverses as many, duplicates
//! as many, and adds as many zero-area caps; times `repair` on it and on the clean box (the
//! baseline of what the checks alone cost). Prints one JSON line.
#![allow(clippy::print_stdout)]

use std::time::Instant;

use solidtex_mesh::bench::PhaseTimer;
use solidtex_mesh::{Mesh, NoProgress, Vec3, primitives};
use solidtex_repair::{RepairParams, repair};

fn with_defects(clean: &Mesh, defects: usize) -> Mesh {
    let mut m = clean.clone();
    let n = m.triangles.len();
    let stride = n / (4 * defects + 1);
    // Caps first (they append), then reversals and duplicates, then the holes (removals).
    for d in 0..defects {
        let t = (4 * d) * stride;
        let [a, b, c] = m.triangles[t];
        let mid = m.positions.len() as u32;
        let (pa, pb) = (m.positions[a as usize], m.positions[b as usize]);
        m.positions.push((pa + pb) * 0.5);
        m.triangles[t] = [a, mid, c];
        m.triangles.extend([[mid, b, c], [mid, a, b]]);
    }
    for d in 0..defects {
        m.triangles[(4 * d + 1) * stride].swap(1, 2);
        let dup = m.triangles[(4 * d + 2) * stride];
        m.triangles.push(dup);
    }
    let holes: Vec<usize> = (0..defects).map(|d| (4 * d + 3) * stride).collect();
    let mut i = 0;
    let mut k = 0;
    m.triangles.retain(|_| {
        let drop = holes.get(k) == Some(&i);
        k += usize::from(drop);
        i += 1;
        !drop
    });
    m
}

/// Seconds per repair phase as a JSON object.
fn phases_json(timer: &PhaseTimer, end: Instant) -> String {
    let parts: Vec<String> = timer
        .phases(end)
        .iter()
        .map(|(name, secs)| format!("\"{}\":{secs:.4}", name.trim_start_matches("repair: ")))
        .collect();
    format!("{{{}}}", parts.join(","))
}

fn main() {
    let args: Vec<usize> = std::env::args()
        .skip(1)
        .map(|a| a.parse().expect("number"))
        .collect();
    let cells = args.first().copied().unwrap_or(410) as u32;
    let defects = args.get(1).copied().unwrap_or(1000);
    let clean = primitives::box_mesh(Vec3::ZERO, Vec3::splat(100.0), cells);
    let broken = with_defects(&clean, defects);
    let params = RepairParams::default();
    let t0 = Instant::now();
    let (_, clean_report) = repair(&clean, &params, &NoProgress).expect("clean box");
    let t_clean = t0.elapsed().as_secs_f64();
    let t1 = Instant::now();
    let (out, r) = repair(&broken, &params, &NoProgress).expect("broken box");
    let t_broken = t1.elapsed().as_secs_f64();
    let fast = RepairParams {
        refuse_self_intersections: false,
        ..params
    };
    let timer = PhaseTimer::default();
    let t2 = Instant::now();
    repair(&broken, &fast, &timer).expect("broken box");
    let t_no_si = t2.elapsed().as_secs_f64();
    println!("{}", phases_json(&timer, Instant::now()));
    println!(
        "{{\"triangles\":{},\"defects_each\":{defects},\"clean_s\":{t_clean:.3},\"broken_s\":{t_broken:.3},\
         \"broken_without_selfint_s\":{t_no_si:.3},\"holes_filled\":{},\"flipped_faces\":{},\"duplicates_removed\":{},\
         \"edges_flipped\":{},\"edges_collapsed\":{},\"triangles_out\":{},\"volume_out\":{:.6},\"clean_self_pairs\":{:?}}}",
        broken.triangle_count(),
        r.holes_filled.len(),
        r.flipped_faces,
        r.duplicates_removed,
        r.edges_flipped,
        r.edges_collapsed,
        out.triangle_count(),
        out.signed_volume(),
        clean_report.self_intersecting_pairs,
    );
}

//! Two-sided Hausdorff distance between two STL files, for comparing repairs (ours, pymeshfix)
//! with the same measure as `remove_self_intersections` reports:
//!
//! `cargo run --release -p solidtex-repair --example hausdorff_stl -- SPACING_MM A.stl B.stl`
//!
//! Triangles present in both files (same three corner coordinates) are skipped; the others are
//! sampled on a barycentric grid at most `SPACING_MM` apart (at most 64 per edge) and measured to
//! the other whole surface. Prints one JSON line.
#![allow(clippy::print_stdout)]

#[path = "../tests/common/mod.rs"]
mod common;

use std::collections::HashSet;
use std::path::Path;

use rayon::prelude::*;
use solidtex_mesh::{Mesh, TriangleBvh, Vec3};

fn key(m: &Mesh, t: usize) -> [[u32; 3]; 3] {
    let mut k = m.corners(t).map(|p| p.to_array().map(f32::to_bits));
    k.sort_unstable();
    k
}

/// Largest distance from the triangles of `a` missing from `b` to the surface of `b`, and where.
fn one_side(a: &Mesh, b: &Mesh, spacing: f32) -> (f32, Vec3, usize) {
    let keys: HashSet<[[u32; 3]; 3]> = (0..b.triangle_count()).map(|t| key(b, t)).collect();
    let changed: Vec<usize> = (0..a.triangle_count())
        .filter(|&t| !keys.contains(&key(a, t)))
        .collect();
    let bvh = TriangleBvh::build(b);
    let best = changed
        .par_iter()
        .map(|&t| {
            let c = a.corners(t);
            let longest = (0..3)
                .map(|k| c[k].distance(c[(k + 1) % 3]))
                .fold(0.0, f32::max);
            let n = ((longest / spacing).ceil() as usize).clamp(1, 64);
            let mut best = (0.0f32, c[0]);
            for i in 0..=n {
                for j in 0..=n - i {
                    let (u, v) = (i as f32 / n as f32, j as f32 / n as f32);
                    let p = c[0] * (1.0 - u - v) + c[1] * u + c[2] * v;
                    let d = bvh.closest_point(p).map_or(f32::INFINITY, |q| q.distance);
                    if d > best.0 {
                        best = (d, p);
                    }
                }
            }
            best
        })
        .reduce(|| (0.0, Vec3::ZERO), |x, y| if y.0 > x.0 { y } else { x });
    (best.0, best.1, changed.len())
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let spacing: f32 = args[0].parse().expect("spacing");
    let (a, b) = (
        common::read_stl(Path::new(&args[1])),
        common::read_stl(Path::new(&args[2])),
    );
    let (ab, at_ab, na) = one_side(&a, &b, spacing);
    let (ba, at_ba, nb) = one_side(&b, &a, spacing);
    println!(
        "{{\"a\":{:?},\"b\":{:?},\"spacing\":{spacing},\"a_changed\":{na},\"b_changed\":{nb},\
         \"a_to_b\":{ab},\"a_to_b_at\":{:?},\"b_to_a\":{ba},\"b_to_a_at\":{:?},\"hausdorff\":{}}}",
        args[1],
        args[2],
        at_ab.to_array(),
        at_ba.to_array(),
        ab.max(ba)
    );
}

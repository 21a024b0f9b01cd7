//! The guard's full self-intersection scan, skipping pairs inside planar patches that provably
//! cannot intersect (see [`full_scan`]).

use rayon::prelude::*;
use solidtex_mesh::intersect::{self_intersections_among, self_intersections_with};
use solidtex_mesh::{Aabb, Mesh, TriangleBvh, Vec3};

use crate::stage::{Field, displaced_position};

/// Smallest planar patch worth certifying (smaller ones are simply scanned).
const MIN_PATCH: usize = 64;
/// At most this many patches are compared pairwise; the smaller rest is scanned.
const MAX_PATCHES: usize = 512;

/// All intersecting pairs of the displaced mesh `out` (`bvh` refitted to it), skipping the pairs
/// that provably cannot intersect: both triangles in one *planar patch*. A patch is a set of
/// triangles whose undisplaced corners lie exactly in one plane `n·p = c` (equal in `f64`) and
/// whose corners all move along the same direction `n` (bitwise; `|n·normal| > 0.5`, no bed
/// clamp). Moving along `n` keeps each point's projection onto the plane `⊥ n`, so the displaced
/// patch is the graph of a function over that plane's (injective) triangulation: it cannot
/// intersect itself. Patches whose displaced boxes overlap another patch's box are scanned like
/// any other triangle. On a box-like part this skips all but the bands along the edges.
pub(crate) fn full_scan(
    mesh: &Mesh,
    out: &Mesh,
    field: &Field,
    bvh: &TriangleBvh,
) -> Vec<[u32; 2]> {
    let clamped: Vec<bool> = (0..mesh.positions.len())
        .into_par_iter()
        .map(|v| field.bed_z.is_some() && displaced_position(mesh, field, v).1)
        .collect();
    // Patch key per triangle: direction bits and plane offset bits.
    let key = |t: usize| -> Option<[u32; 5]> {
        let [a, b, c] = mesh.triangles[t].map(|v| v as usize);
        let n = field.directions[a];
        if n == Vec3::ZERO || field.directions[b] != n || field.directions[c] != n {
            return None;
        }
        if clamped[a] || clamped[b] || clamped[c] {
            return None;
        }
        let nd = n.as_dvec3();
        let off = mesh.positions[a].as_dvec3().dot(nd);
        if mesh.positions[b].as_dvec3().dot(nd) != off
            || mesh.positions[c].as_dvec3().dot(nd) != off
        {
            return None;
        }
        let normal = mesh.triangle_normal_f64(t);
        let len = normal.length();
        // Also rejects zero-area (and NaN) triangles: the comparison is false for them.
        if normal.dot(nd).abs().partial_cmp(&(0.5 * len)) != Some(std::cmp::Ordering::Greater)
            || len == 0.0
        {
            return None;
        }
        let o = off.to_bits();
        Some([
            n.x.to_bits(),
            n.y.to_bits(),
            n.z.to_bits(),
            (o >> 32) as u32,
            o as u32,
        ])
    };
    let mut keyed: Vec<([u32; 5], u32)> = (0..mesh.triangles.len())
        .into_par_iter()
        .filter_map(|t| key(t).map(|k| (k, t as u32)))
        .collect();
    keyed.par_sort_unstable();
    // Patches as runs of equal keys, with their displaced boxes; largest first.
    let mut patches: Vec<(usize, usize, Aabb)> = Vec::new();
    let mut start = 0;
    while start < keyed.len() {
        let mut end = start;
        while end < keyed.len() && keyed[end].0 == keyed[start].0 {
            end += 1;
        }
        if end - start >= MIN_PATCH {
            let aabb = keyed[start..end]
                .par_iter()
                .fold(
                    || Aabb::EMPTY,
                    |mut b, &(_, t)| {
                        out.corners(t as usize).iter().for_each(|&p| b.grow(p));
                        b
                    },
                )
                .reduce(
                    || Aabb::EMPTY,
                    |a, b| Aabb {
                        min: a.min.min(b.min),
                        max: a.max.max(b.max),
                    },
                );
            patches.push((start, end, aabb));
        }
        start = end;
    }
    patches.sort_by_key(|p| std::cmp::Reverse(p.1 - p.0));
    patches.truncate(MAX_PATCHES);
    let overlap = |a: &Aabb, b: &Aabb| a.min.cmple(b.max).all() && a.max.cmpge(b.min).all();
    let isolated: Vec<&(usize, usize, Aabb)> = patches
        .iter()
        .enumerate()
        .filter(|(i, p)| {
            patches
                .iter()
                .enumerate()
                .all(|(j, q)| *i == j || !overlap(&p.2, &q.2))
        })
        .map(|(_, p)| p)
        .collect();
    let mut skip = vec![false; mesh.triangles.len()];
    for &&(s, e, _) in &isolated {
        keyed[s..e]
            .iter()
            .for_each(|&(_, t)| skip[t as usize] = true);
    }
    let rest: Vec<u32> = (0..mesh.triangles.len() as u32)
        .into_par_iter()
        .filter(|&t| !skip[t as usize])
        .collect();
    if rest.len() * 2 > mesh.triangles.len() {
        return self_intersections_with(out, bvh);
    }
    // Every possibly intersecting pair has a triangle outside the isolated patches.
    self_intersections_among(out, bvh, &rest)
}

//! Pass 3b: the tolerance weld of boundary vertices.
//!
//! Exporters that print rounded decimal digits, and merges of meshes, leave copies of a vertex
//! one float step or so apart (audit19 F4: 1 ulp ≈ 2e-6 mm at 20 mm). The exact weld of pass 1
//! keeps them apart, so the triangles on either side do not share their edges and the surface
//! has a slit, a boundary loop as long as the facet's edges but of no width. Only vertices on
//! open edges are considered, so nothing closed is changed, and a merge is kept only when it
//! pairs open edges and leaves every edge with at most two triangles, no triangle repeating a
//! vertex, turned over or made degenerate (checked per merge, before it is applied).

use glam::{DVec3, Vec3};
use rayon::prelude::*;
use rustc_hash::FxHashMap;

/// What the weld did.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub(crate) struct Welded {
    /// Vertices merged into a near one.
    pub merged: usize,
    /// Largest distance between two merged vertices (mm).
    pub max_distance: f32,
}

#[inline]
fn edge_key(a: u32, b: u32) -> u64 {
    ((a.min(b) as u64) << 32) | a.max(b) as u64
}

fn cross(positions: &[Vec3], t: [u32; 3]) -> DVec3 {
    let [a, b, c] = t.map(|v| positions[v as usize].as_dvec3());
    (b - a).cross(c - a)
}

/// Merges vertices on open edges of `tris` that lie within `tolerance` (mm) of each other,
/// nearest pairs first, by redirecting triangle corners (positions are left as they are, so
/// vertex indices in messages stay those of the input). `area2_eps` is the degeneracy rule of
/// pass 6 (twice the area): a merge that would make a triangle degenerate is not done.
pub(crate) fn weld_boundary(
    positions: &[Vec3],
    tris: &mut [[u32; 3]],
    tolerance: f64,
    area2_eps: f64,
) -> Welded {
    let mut done = Welded::default();
    if tolerance <= 0.0 || !tolerance.is_finite() {
        return done;
    }
    // Open edges: undirected keys that occur once (one parallel sort, as the edge table does).
    let mut keys: Vec<u64> = tris
        .par_iter()
        .flat_map_iter(|t| (0..3).map(move |k| edge_key(t[k], t[(k + 1) % 3])))
        .collect();
    keys.par_sort_unstable();
    let mut on_boundary = vec![false; positions.len()];
    let mut i = 0;
    while i < keys.len() {
        let mut j = i + 1;
        while j < keys.len() && keys[j] == keys[i] {
            j += 1;
        }
        if j - i == 1 {
            on_boundary[(keys[i] >> 32) as usize] = true;
            on_boundary[keys[i] as u32 as usize] = true;
        }
        i = j;
    }
    drop(keys);
    let boundary: Vec<u32> = (0..positions.len() as u32)
        .filter(|&v| on_boundary[v as usize])
        .collect();
    if boundary.len() < 2 {
        return done;
    }
    // Candidate pairs by a grid of cells one tolerance wide.
    let cell = |p: Vec3| (p.as_dvec3() / tolerance).floor().as_i64vec3().to_array();
    let mut grid: FxHashMap<[i64; 3], Vec<u32>> = FxHashMap::default();
    for &v in &boundary {
        grid.entry(cell(positions[v as usize])).or_default().push(v);
    }
    let mut pairs: Vec<(f64, u32, u32)> = Vec::new();
    for &v in &boundary {
        let p = positions[v as usize].as_dvec3();
        let c = cell(positions[v as usize]);
        for dx in -1..=1 {
            for dy in -1..=1 {
                for dz in -1..=1 {
                    let Some(list) = grid.get(&[c[0] + dx, c[1] + dy, c[2] + dz]) else {
                        continue;
                    };
                    for &w in list.iter().filter(|&&w| w > v) {
                        let d = p.distance(positions[w as usize].as_dvec3());
                        if d <= tolerance {
                            pairs.push((d, v, w));
                        }
                    }
                }
            }
        }
    }
    if pairs.is_empty() {
        return done;
    }
    pairs.sort_by(|a, b| a.0.total_cmp(&b.0).then((a.1, a.2).cmp(&(b.1, b.2))));
    // Triangles at each boundary vertex (the only ones a merge changes).
    let mut at: FxHashMap<u32, Vec<u32>> = FxHashMap::default();
    for (t, tri) in tris.iter().enumerate() {
        for &v in tri.iter().filter(|&&v| on_boundary[v as usize]) {
            at.entry(v).or_default().push(t as u32);
        }
    }
    let mut rep: Vec<u32> = (0..positions.len() as u32).collect();
    fn find(rep: &mut [u32], mut v: u32) -> u32 {
        while rep[v as usize] != v {
            rep[v as usize] = rep[rep[v as usize] as usize];
            v = rep[v as usize];
        }
        v
    }
    for (_, v, w) in pairs {
        let (a, b) = (find(&mut rep, v), find(&mut rep, w));
        if a == b {
            continue;
        }
        // The survivor keeps its position: the vertex with more triangles (the copy is usually
        // one corner of one triangle), so the output is the surface as it was meant. Measured
        // again so that merges do not chain.
        let len = |v: u32| at.get(&v).map_or(0, Vec::len);
        let (a, b) = if (len(b), a) > (len(a), b) {
            (b, a)
        } else {
            (a, b)
        };
        let d = positions[a as usize].distance(positions[b as usize]);
        if d as f64 > tolerance {
            continue;
        }
        let ta = at.get(&a).cloned().unwrap_or_default();
        let tb = at.get(&b).cloned().unwrap_or_default();
        if let Some(moved) = merge_if_safe(positions, tris, &ta, &tb, a, b, area2_eps) {
            for (t, tri) in moved {
                tris[t as usize] = tri;
            }
            rep[b as usize] = a;
            let mut all = ta;
            all.extend(tb);
            at.insert(a, all);
            at.remove(&b);
            done.merged += 1;
            done.max_distance = done.max_distance.max(d);
        }
    }
    done
}

/// The triangles of `b` with `b` replaced by `a`, if that merge pairs open edges and is safe
/// (see the module documentation); `None` otherwise.
fn merge_if_safe(
    positions: &[Vec3],
    tris: &[[u32; 3]],
    ta: &[u32],
    tb: &[u32],
    a: u32,
    b: u32,
    area2_eps: f64,
) -> Option<Vec<(u32, [u32; 3])>> {
    let mut moved = Vec::with_capacity(tb.len());
    for &t in tb {
        let old = tris[t as usize];
        if old.contains(&a) {
            // `a` and `b` are joined by an edge: the merge would collapse it.
            return None;
        }
        let new = old.map(|v| if v == b { a } else { v });
        let (n_old, n_new) = (cross(positions, old), cross(positions, new));
        let was_degenerate = n_old.length() <= area2_eps;
        if !was_degenerate && (n_new.dot(n_old) <= 0.0 || n_new.length() <= area2_eps) {
            return None;
        }
        moved.push((t, new));
    }
    // Edge counts at the two vertices before, and at `a` after.
    let edges_at = |v: u32, list: &mut dyn Iterator<Item = [u32; 3]>| {
        let mut c: FxHashMap<u32, u32> = FxHashMap::default();
        for tri in list {
            for &x in tri.iter().filter(|&&x| x != v) {
                *c.entry(x).or_insert(0) += 1;
            }
        }
        c
    };
    let open_before = edges_at(a, &mut ta.iter().map(|&t| tris[t as usize]))
        .values()
        .chain(edges_at(b, &mut tb.iter().map(|&t| tris[t as usize])).values())
        .filter(|&&c| c == 1)
        .count();
    let after = edges_at(
        a,
        &mut ta
            .iter()
            .map(|&t| tris[t as usize])
            .chain(moved.iter().map(|m| m.1)),
    );
    if after.values().any(|&c| c > 2) {
        return None;
    }
    let open_after = after.values().filter(|&&c| c == 1).count();
    (open_after < open_before).then_some(moved)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Two triangles of a square whose shared diagonal has a copy of one end 1e-6 off.
    #[test]
    fn a_slit_is_zipped_and_a_far_copy_is_not() {
        let p = vec![
            Vec3::new(0.0, 0.0, 0.0),
            Vec3::new(1.0, 0.0, 0.0),
            Vec3::new(1.0, 1.0, 0.0),
            Vec3::new(0.0, 1.0, 0.0),
            Vec3::new(1.0, 1.000_001, 0.0),
        ];
        let mut t = vec![[0, 1, 2], [0, 4, 3]];
        let w = weld_boundary(&p, &mut t, 1e-5, 0.0);
        assert_eq!(w.merged, 1);
        assert_eq!(t, vec![[0, 1, 2], [0, 2, 3]]);
        let mut t = vec![[0, 1, 2], [0, 4, 3]];
        assert_eq!(weld_boundary(&p, &mut t, 1e-7, 0.0).merged, 0);
        assert_eq!(t, vec![[0, 1, 2], [0, 4, 3]]);
    }

    /// Merging `b` into `a` would pair every open edge (the two triangles become a reversed
    /// pair) but turn `b`'s triangle over: not done.
    #[test]
    fn a_merge_that_turns_a_triangle_over_is_not_made() {
        let p = vec![
            Vec3::new(0.0, 0.0, 0.0),
            Vec3::new(2e-6, 0.0, 0.0),
            Vec3::new(1e-6, -1.0, 0.0),
            Vec3::new(1e-6, 1.0, 0.0),
        ];
        let mut t = vec![[0, 3, 2], [1, 2, 3]];
        assert_eq!(weld_boundary(&p, &mut t, 1e-5, 0.0).merged, 0);
        assert_eq!(t, vec![[0, 3, 2], [1, 2, 3]]);
    }

    /// Merging `b` into `a` would pair open edges but give the edge `a`–`x` three triangles.
    #[test]
    fn a_merge_that_makes_an_edge_non_manifold_is_not_made() {
        let p = vec![
            Vec3::new(0.0, 0.0, 0.0),
            Vec3::new(1e-6, 0.0, 0.0),
            Vec3::new(1.0, 0.0, 0.0),
            Vec3::new(0.5, 1.0, 0.0),
            Vec3::new(0.5, -1.0, 0.0),
            Vec3::new(0.5, 0.0, 1.0),
        ];
        let mut t = vec![[0, 2, 3], [2, 0, 4], [1, 2, 5]];
        let before = t.clone();
        assert_eq!(weld_boundary(&p, &mut t, 1e-5, 0.0).merged, 0);
        assert_eq!(t, before);
    }

    /// Two ends of one short edge are never merged (that would repeat a vertex).
    #[test]
    fn the_ends_of_an_edge_are_not_merged() {
        let p = vec![
            Vec3::new(0.0, 0.0, 0.0),
            Vec3::new(1e-6, 0.0, 0.0),
            Vec3::new(0.0, 1.0, 0.0),
        ];
        let mut t = vec![[0, 1, 2]];
        assert_eq!(weld_boundary(&p, &mut t, 1e-5, 0.0).merged, 0);
        assert_eq!(t, vec![[0, 1, 2]]);
    }
}

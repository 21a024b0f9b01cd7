//! Index-level cleaning passes: exact weld, repeated-vertex and duplicate triangles, and the
//! final compaction that drops unreferenced vertices.

use glam::Vec3;
use rustc_hash::FxHashMap;
use solidtex_mesh::Mesh;

/// Bit pattern of a position with `-0.0` folded onto `+0.0`, so the two weld together.
fn position_key(p: Vec3) -> [u32; 3] {
    p.to_array().map(|c| if c == 0.0 { 0 } else { c.to_bits() })
}

/// Redirects every triangle corner to the first vertex with bit-identical coordinates. The
/// positions array is left as it is (the merged vertices become unreferenced), so vertex
/// indices in later error messages are still those of the input. Returns the number of
/// vertices merged away.
pub(crate) fn weld_identical(positions: &[Vec3], tris: &mut [[u32; 3]]) -> usize {
    let mut first: FxHashMap<[u32; 3], u32> = FxHashMap::default();
    first.reserve(positions.len());
    let mut rep = Vec::with_capacity(positions.len());
    let mut merged = 0;
    for (i, &p) in positions.iter().enumerate() {
        let r = *first.entry(position_key(p)).or_insert(i as u32);
        merged += usize::from(r != i as u32);
        rep.push(r);
    }
    if merged > 0 {
        for t in tris.iter_mut() {
            *t = t.map(|v| rep[v as usize]);
        }
    }
    merged
}

/// Whether a triangle uses one vertex twice.
#[inline]
pub(crate) fn repeats_vertex(t: &[u32; 3]) -> bool {
    t[0] == t[1] || t[1] == t[2] || t[0] == t[2]
}

/// Deletes triangles that repeat a vertex. Such a triangle covers no area, and its two real
/// directed edges `a→b`, `b→a` cancel, so deleting it leaves every other edge's pairing as it
/// was. Returns the number deleted.
pub(crate) fn drop_repeated_vertex(tris: &mut Vec<[u32; 3]>) -> usize {
    let before = tris.len();
    tris.retain(|t| !repeats_vertex(t));
    before - tris.len()
}

/// Removes triangles with the same vertex set. Per set with `p` copies in one orientation and
/// `q` in the other, the directed edges they add are `p − q` times one way round, so keeping
/// one copy of the majority orientation (none when `p = q`) is what the surrounding surface
/// pairs with. Returns the number removed.
pub(crate) fn drop_duplicates(tris: &mut Vec<[u32; 3]>) -> usize {
    // Sort key: the sorted vertex triple; parity tells the orientation relative to it.
    let mut order: Vec<(u32, u32, u32, u32)> = tris
        .iter()
        .enumerate()
        .map(|(i, t)| {
            let mut s = *t;
            s.sort_unstable();
            (s[0], s[1], s[2], i as u32)
        })
        .collect();
    order.sort_unstable();
    let mut keep = vec![true; tris.len()];
    let mut removed = 0;
    let mut i = 0;
    while i < order.len() {
        let key = (order[i].0, order[i].1, order[i].2);
        let mut j = i + 1;
        while j < order.len() && (order[j].0, order[j].1, order[j].2) == key {
            j += 1;
        }
        if j - i > 1 {
            // Even permutation of the sorted triple = "positive" orientation.
            let positive = |t: &[u32; 3]| {
                let r = t.iter().position(|&v| v == key.0).unwrap_or(0);
                t[(r + 1) % 3] == key.1
            };
            let (mut pos, mut neg) = (Vec::new(), Vec::new());
            for o in &order[i..j] {
                if positive(&tris[o.3 as usize]) {
                    pos.push(o.3)
                } else {
                    neg.push(o.3)
                }
            }
            let kept = match pos.len().cmp(&neg.len()) {
                std::cmp::Ordering::Greater => Some(pos[0]),
                std::cmp::Ordering::Less => Some(neg[0]),
                std::cmp::Ordering::Equal => None,
            };
            for o in &order[i..j] {
                if Some(o.3) != kept {
                    keep[o.3 as usize] = false;
                    removed += 1;
                }
            }
        }
        i = j;
    }
    if removed > 0 {
        let mut k = keep.iter();
        tris.retain(|_| *k.next().unwrap_or(&true));
    }
    removed
}

/// Builds the output mesh with only the referenced vertices, in first-use order of the
/// original numbering. Returns the mesh and the number of vertices dropped.
pub(crate) fn compact(positions: &[Vec3], tris: &[[u32; 3]]) -> (Mesh, usize) {
    let mut new_id = vec![u32::MAX; positions.len()];
    let mut used: Vec<u32> = Vec::new();
    for t in tris {
        for &v in t {
            if new_id[v as usize] == u32::MAX {
                new_id[v as usize] = 0;
                used.push(v);
            }
        }
    }
    used.sort_unstable();
    let mut out_pos = Vec::with_capacity(used.len());
    for (i, &v) in used.iter().enumerate() {
        new_id[v as usize] = i as u32;
        out_pos.push(positions[v as usize]);
    }
    let out_tris = tris.iter().map(|t| t.map(|v| new_id[v as usize])).collect();
    (Mesh::new(out_pos, out_tris), positions.len() - used.len())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn weld_merges_signed_zero_and_identical_bits_only() {
        let p = vec![
            Vec3::new(0.0, 1.0, 2.0),
            Vec3::new(-0.0, 1.0, 2.0),
            Vec3::new(0.0, 1.0, 2.000_000_2),
            Vec3::new(0.0, 1.0, 2.0),
        ];
        let mut t = vec![[0, 1, 2], [3, 2, 1]];
        assert_eq!(weld_identical(&p, &mut t), 2);
        assert_eq!(t, vec![[0, 0, 2], [0, 2, 0]]);
        assert_eq!(drop_repeated_vertex(&mut t), 2);
    }

    #[test]
    fn duplicates_keep_majority_orientation() {
        let mut t = vec![
            [0, 1, 2],
            [1, 2, 0],
            [2, 1, 0],
            [0, 1, 2],
            [3, 4, 5],
            [5, 4, 3],
        ];
        // Set {0,1,2}: three positive, one negative -> one positive kept. Set {3,4,5}: 1 vs 1 -> none.
        assert_eq!(drop_duplicates(&mut t), 5);
        assert_eq!(t, vec![[0, 1, 2]]);
    }

    #[test]
    fn compact_drops_unreferenced_keeping_order() {
        let p: Vec<Vec3> = (0..5).map(|i| Vec3::splat(i as f32)).collect();
        let (m, dropped) = compact(&p, &[[4, 1, 3]]);
        assert_eq!(dropped, 2);
        assert_eq!(
            m.positions,
            vec![Vec3::splat(1.0), Vec3::splat(3.0), Vec3::splat(4.0)]
        );
        assert_eq!(m.triangles, vec![[2, 0, 1]]);
    }
}

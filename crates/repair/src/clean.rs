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

/// Undirected edge key.
#[inline]
fn edge_key(a: u32, b: u32) -> u64 {
    ((a.min(b) as u64) << 32) | a.max(b) as u64
}

/// What [`drop_duplicates`] did.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub(crate) struct Duplicates {
    /// Triangles removed.
    pub removed: usize,
    /// Vertex sets with as many copies one way round as the other of which one copy was kept,
    /// because the surrounding surface needs it (a facet with a reversed copy).
    pub opposite_kept: usize,
}

/// A vertex set with as many copies in each orientation: the indices of the copies, and its
/// sorted vertices.
struct Balanced {
    key: [u32; 3],
    copies: Vec<u32>,
}

/// Removes triangles with the same vertex set. Per set with `p` copies in one orientation and
/// `q` in the other, the directed edges they add are `p − q` times one way round, so keeping
/// one copy of the majority orientation is what the surrounding surface pairs with.
///
/// When `p = q` the copies cancel, which is right for a zero-thickness fin or sheet and for the
/// wall between two solids that share a face, but wrong for a facet of a closed surface that
/// also comes reversed (an export or merge artefact): deleting both opens a hole there, and two
/// such facets side by side open a hole larger than a facet (audit19 F1). The sets with `p = q`
/// are therefore grouped into connected pieces (through edges no other triangle uses), and a
/// piece gets one copy of each set back when, with those copies, every edge of the piece has
/// exactly two triangles: then the copies are what closes the surrounding surface. A fin or a
/// lone sheet has an edge with one triangle (its rim) or three (where it meets the surface),
/// an internal wall has three at its rim, so those are deleted as before. The copy kept is the
/// one whose edges run against those of its neighbours (the orientation pass fixes the rest).
/// Returns the counts.
pub(crate) fn drop_duplicates(tris: &mut Vec<[u32; 3]>) -> Duplicates {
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
    let mut balanced: Vec<Balanced> = Vec::new();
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
                }
            }
            if kept.is_none() {
                balanced.push(Balanced {
                    key: [key.0, key.1, key.2],
                    copies: order[i..j].iter().map(|o| o.3).collect(),
                });
            }
        }
        i = j;
    }
    let opposite_kept = restore_balanced(tris, &mut keep, &balanced);
    let removed = keep.iter().filter(|&&k| !k).count();
    if removed > 0 {
        let mut k = keep.iter();
        tris.retain(|_| *k.next().unwrap_or(&true));
    }
    Duplicates {
        removed,
        opposite_kept,
    }
}

/// Per edge of a balanced set: triangles kept so far on it, balanced sets on it, and the
/// directed edge of one kept triangle on it (to orient the copy that is put back).
#[derive(Clone, Copy)]
struct EdgeUse {
    kept: u32,
    sets: u32,
    kept_dir: (u32, u32),
}

/// Puts one copy of each balanced set back where that closes the surface (see
/// [`drop_duplicates`]); returns the number of sets that got a copy back.
fn restore_balanced(tris: &[[u32; 3]], keep: &mut [bool], balanced: &[Balanced]) -> usize {
    if balanced.is_empty() {
        return 0;
    }
    let edges_of = |k: [u32; 3]| [(k[0], k[1]), (k[1], k[2]), (k[0], k[2])];
    let mut uses: FxHashMap<u64, EdgeUse> = FxHashMap::default();
    for b in balanced {
        for (x, y) in edges_of(b.key) {
            uses.entry(edge_key(x, y))
                .or_insert(EdgeUse {
                    kept: 0,
                    sets: 0,
                    kept_dir: (0, 0),
                })
                .sets += 1;
        }
    }
    for (tri, _) in tris.iter().zip(keep.iter()).filter(|&(_, &k)| k) {
        for k in 0..3 {
            let (x, y) = (tri[k], tri[(k + 1) % 3]);
            if let Some(u) = uses.get_mut(&edge_key(x, y)) {
                u.kept += 1;
                u.kept_dir = (x, y);
            }
        }
    }
    // Pieces: balanced sets joined through edges that only balanced sets use.
    let mut parent: Vec<usize> = (0..balanced.len()).collect();
    fn find(parent: &mut [usize], mut i: usize) -> usize {
        while parent[i] != i {
            parent[i] = parent[parent[i]];
            i = parent[i];
        }
        i
    }
    let mut first_on_edge: FxHashMap<u64, usize> = FxHashMap::default();
    for (s, b) in balanced.iter().enumerate() {
        for (x, y) in edges_of(b.key) {
            let e = edge_key(x, y);
            if uses[&e].kept == 0 {
                let other = *first_on_edge.entry(e).or_insert(s);
                let (ra, rb) = (find(&mut parent, s), find(&mut parent, other));
                parent[ra] = rb;
            }
        }
    }
    // A piece closes the surface when each of its edges ends up with exactly two triangles.
    let mut closes = vec![true; balanced.len()];
    for (s, b) in balanced.iter().enumerate() {
        let ok = edges_of(b.key).iter().all(|&(x, y)| {
            let u = uses[&edge_key(x, y)];
            u.kept + u.sets == 2
        });
        if !ok {
            let r = find(&mut parent, s);
            closes[r] = false;
        }
    }
    let mut restored = 0;
    for (s, b) in balanced.iter().enumerate() {
        if !closes[find(&mut parent, s)] {
            continue;
        }
        // Votes of the kept neighbours: a copy agrees when it runs the shared edge the other
        // way round.
        let score = |t: &[u32; 3]| -> i32 {
            (0..3)
                .filter_map(|k| uses.get(&edge_key(t[k], t[(k + 1) % 3])).map(|u| (k, u)))
                .filter(|(_, u)| u.kept == 1)
                .map(|(k, u)| {
                    if u.kept_dir == (t[(k + 1) % 3], t[k]) {
                        1
                    } else {
                        -1
                    }
                })
                .sum()
        };
        let best = b
            .copies
            .iter()
            .copied()
            .max_by_key(|&c| (score(&tris[c as usize]), std::cmp::Reverse(c)))
            .unwrap_or(b.copies[0]);
        keep[best as usize] = true;
        restored += 1;
    }
    restored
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
        assert_eq!(drop_duplicates(&mut t).removed, 5);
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

//! Private corner table for edge collapses: flat arrays, `u32` ids, no per-element allocation.
//!
//! Corner `h = 3t + k` of triangle `t` holds vertex `vert[h]`; it is also the half-edge from
//! `vert[h]` to `vert[next(h)]`, whose twin in the neighbouring triangle is `opp[h]` (or [`NONE`]
//! on a boundary or a non-manifold edge). Dead triangles have `vert[3t] == NONE`.

use rayon::prelude::*;
use solidtex_mesh::Mesh;

/// The absent id.
pub const NONE: u32 = u32::MAX;

/// Next corner in the same triangle.
#[inline]
pub fn next(h: u32) -> u32 {
    if h % 3 == 2 { h - 2 } else { h + 1 }
}

/// Previous corner in the same triangle.
#[inline]
pub fn prev(h: u32) -> u32 {
    if h.is_multiple_of(3) { h + 2 } else { h - 1 }
}

/// The corner table.
#[derive(Debug, Clone)]
pub struct Table {
    /// Vertex of each corner.
    pub vert: Vec<u32>,
    /// Twin half-edge of each corner, or [`NONE`].
    pub opp: Vec<u32>,
    /// One outgoing half-edge per vertex (`NONE` for unreferenced or removed vertices).
    pub out: Vec<u32>,
    /// Whether the edge of each half-edge is a feature (sharp, boundary or non-manifold) edge;
    /// kept equal on both twins.
    pub feature: Vec<bool>,
    /// Vertices whose fan is not a single disc or half-disc (non-manifold input): no collapse
    /// removes them, merges into them or has them as an apex (the fan walk sees one fan only).
    pub pinned: Vec<bool>,
    /// Vertices on an edge without a twin (boundary or non-manifold), whose fans may be open:
    /// the others' `out` never needs rewinding. A collapse passes it from the removed vertex to
    /// the survivor (an apex keeps its own: the link condition leaves no ear).
    pub open: Vec<bool>,
}

impl Table {
    /// Builds the table of `mesh`. Edges used by other than exactly one pair of opposite
    /// half-edges get no twin and are flagged as features; vertices whose corners do not form one
    /// fan are pinned.
    pub fn build(mesh: &Mesh) -> Table {
        let nv = mesh.positions.len();
        let vert: Vec<u32> = mesh.triangles.iter().flatten().copied().collect();
        let outs = BySource::new(&mesh.triangles, nv);
        let opp = twins(&vert, &outs);
        let feature = opp.par_iter().map(|&o| o == NONE).collect();
        // Per vertex, from its own outgoing half-edges: the `out` half-edge (the first one, or
        // the last one without a twin, which starts a boundary fan so walks need one
        // direction) and whether an edge at it has no twin (the one into the vertex in a
        // triangle is the previous corner of the one out of it; that test is implied by the
        // outgoing one, since a vertex has as many incoming as outgoing half-edges and twins
        // pair them, but it states the definition and costs nothing measurable).
        let (out, open): (Vec<u32>, Vec<bool>) = (0..nv)
            .into_par_iter()
            .map(|v| {
                let mut out = NONE;
                let mut open = false;
                for &h in outs.of(v) {
                    let bare = opp[h as usize] == NONE;
                    if out == NONE || bare {
                        out = h;
                    }
                    open |= bare || opp[prev(h) as usize] == NONE;
                }
                (out, open)
            })
            .unzip();
        Table::with_pinned(vert, opp, out, feature, open, |v| outs.of(v).len())
    }

    /// The table of these arrays, with `pinned` from each vertex's fan walk against its
    /// `corners(v)` corners.
    fn with_pinned(
        vert: Vec<u32>,
        opp: Vec<u32>,
        out: Vec<u32>,
        feature: Vec<bool>,
        open: Vec<bool>,
        corners: impl Fn(usize) -> usize + Sync,
    ) -> Table {
        let nv = out.len();
        let mut t = Table {
            vert,
            opp,
            out,
            feature,
            pinned: Vec::new(),
            open,
        };
        t.pinned = t.pinned_vertices(nv, corners);
        t
    }

    /// Per vertex, whether its corners (`corners(v)` of them) do not all lie on the one fan the
    /// walk from its `out` finds: pinned (several fans, a non-manifold vertex).
    fn pinned_vertices(&self, nv: usize, corners: impl Fn(usize) -> usize + Sync) -> Vec<bool> {
        (0..nv)
            .into_par_iter()
            .map_init(Vec::new, |fan, v| {
                if self.out[v] == NONE {
                    return false;
                }
                self.fan(v as u32, fan);
                fan.len() != corners(v)
            })
            .collect()
    }

    /// The table [`Table::build`] gives for the triangles `range` of the closed mesh whose table
    /// this is, with their vertices renumbered by `local` (`NONE` for a vertex they do not use)
    /// among `nv`, without its twin search (the chunks of the first pass: about half of their
    /// set-up's table cost). In a closed mesh every edge has exactly one half-edge each way, so
    /// the sub-mesh's twins are this table's inside the range and the others are cut (no twin,
    /// a feature). `out` and `open` come from each vertex's outgoing half-edges in increasing
    /// order, as `build` takes them, and `pinned` from the same fan walks.
    pub fn restricted(&self, range: std::ops::Range<u32>, local: &[u32], nv: usize) -> Table {
        debug_assert!(self.is_closed(), "restricted needs a closed table");
        let (h0, h1) = (3 * range.start, 3 * range.end);
        let corners = h0 as usize..h1 as usize;
        let vert: Vec<u32> = self.vert[corners.clone()]
            .iter()
            .map(|&v| local[v as usize])
            .collect();
        let opp: Vec<u32> = self.opp[corners]
            .iter()
            .map(|&o| if (h0..h1).contains(&o) { o - h0 } else { NONE })
            .collect();
        let feature = opp.iter().map(|&o| o == NONE).collect();
        let (mut out, mut open, mut count) = (vec![NONE; nv], vec![false; nv], vec![0u32; nv]);
        for (h, &v) in vert.iter().enumerate() {
            let v = v as usize;
            let bare = opp[h] == NONE;
            if out[v] == NONE || bare {
                out[v] = h as u32;
            }
            open[v] |= bare || opp[prev(h as u32) as usize] == NONE;
            count[v] += 1;
        }
        Table::with_pinned(vert, opp, out, feature, open, |v| count[v] as usize)
    }

    /// Whether every edge has a twin: each is shared by exactly two triangles in opposite
    /// directions (closed, edge-manifold and consistently oriented).
    pub fn is_closed(&self) -> bool {
        self.opp.par_iter().all(|&o| o != NONE)
    }

    /// Whether triangle `t` is alive.
    #[inline]
    pub fn alive(&self, t: u32) -> bool {
        self.vert[3 * t as usize] != NONE
    }

    /// Target vertex of half-edge `h`.
    #[inline]
    pub fn target(&self, h: u32) -> u32 {
        self.vert[next(h) as usize]
    }

    /// Whether the fan of `v` is closed and has at most `k` triangles (walks at most `k` steps
    /// instead of the whole fan).
    pub fn closed_fan_at_most(&self, v: u32, k: usize) -> bool {
        let h0 = self.out[v as usize];
        if h0 == NONE {
            return false;
        }
        let mut h = h0;
        for _ in 0..k {
            let o = self.opp[prev(h) as usize];
            if o == NONE {
                return false;
            }
            h = o;
            if h == h0 {
                return true;
            }
        }
        false
    }

    /// The outgoing half-edges (one per incident triangle) of vertex `v`, into `fan`.
    ///
    /// Walks counter-clockwise from `out[v]`; if it meets a boundary it walks clockwise from the
    /// start as well, so any starting half-edge gives the whole fan.
    pub fn fan(&self, v: u32, fan: &mut Vec<u32>) {
        fan.clear();
        let h0 = self.out[v as usize];
        if h0 == NONE {
            return;
        }
        let mut h = h0;
        loop {
            fan.push(h);
            let o = self.opp[prev(h) as usize];
            if o == NONE {
                break;
            }
            h = o;
            if h == h0 || fan.len() > 4096 {
                return;
            }
        }
        // Boundary reached: walk the other way from the start.
        let mut h = h0;
        loop {
            let o = self.opp[h as usize];
            if o == NONE {
                break;
            }
            h = next(o);
            if h == h0 || fan.len() > 4096 {
                break;
            }
            fan.push(h);
        }
    }

    /// Collapses half-edge `h` (from `u` to `v`): `u` disappears, its triangles take `v`, the one
    /// or two triangles of the edge die. `u_fan` is `u`'s fan. Positions are the caller's.
    pub fn collapse(&mut self, h: u32, u_fan: &[u32]) {
        let u = self.vert[h as usize];
        let v = self.target(h);
        let ho = self.opp[h as usize];
        for &g in u_fan {
            self.vert[g as usize] = v;
        }
        let (a_out, va) = self.unlink_triangle(h);
        self.out[u as usize] = NONE;
        let mut v_out = va;
        let mut b_out = NONE;
        if ho != NONE {
            let (bo, vb) = self.unlink_triangle(ho);
            b_out = bo;
            if v_out == NONE {
                v_out = vb;
            }
        }
        let a = self.vert[prev(h) as usize];
        self.kill(h / 3);
        if ho != NONE {
            let b = self.vert[prev(ho) as usize];
            self.kill(ho / 3);
            self.out[b as usize] = b_out;
            self.rewind(b);
        }
        self.out[a as usize] = a_out;
        self.out[v as usize] = v_out;
        self.open[v as usize] |= self.open[u as usize];
        // Boundary vertices keep `out` at the start of their fan so walks stay one-sided.
        self.rewind(a);
        self.rewind(v);
    }

    /// Joins the two outer edges of the triangle of `h` (whose edge `h` is collapsing). Returns an
    /// outgoing half-edge of the apex and one of the edge's target vertex that survive.
    fn unlink_triangle(&mut self, h: u32) -> (u32, u32) {
        let h1 = next(h); // v → apex
        let h2 = prev(h); // apex → u (now apex → v)
        let o1 = self.opp[h1 as usize]; // apex → v
        let o2 = self.opp[h2 as usize]; // v → apex (was u → apex)
        let feat = self.feature[h1 as usize] || self.feature[h2 as usize];
        if o1 != NONE {
            self.opp[o1 as usize] = o2;
            self.feature[o1 as usize] = feat;
        }
        if o2 != NONE {
            self.opp[o2 as usize] = o1;
            self.feature[o2 as usize] = feat;
        }
        let apex_out = if o1 != NONE {
            o1
        } else if o2 != NONE {
            next(o2)
        } else {
            NONE
        };
        let v_out = if o2 != NONE {
            o2
        } else if o1 != NONE {
            next(o1)
        } else {
            NONE
        };
        (apex_out, v_out)
    }

    fn kill(&mut self, t: u32) {
        for k in 0..3 {
            let h = 3 * t as usize + k;
            self.vert[h] = NONE;
            self.opp[h] = NONE;
        }
    }

    /// Moves `out[w]` to the first half-edge of `w`'s fan if the fan is open.
    fn rewind(&mut self, w: u32) {
        let h0 = self.out[w as usize];
        if h0 == NONE || !self.open[w as usize] {
            return;
        }
        let mut h = h0;
        loop {
            let o = self.opp[h as usize];
            if o == NONE {
                self.out[w as usize] = h;
                return;
            }
            h = next(o);
            if h == h0 {
                return;
            }
        }
    }
}

/// Outgoing half-edges grouped by source vertex (a counting sort, no hashing; increasing
/// half-edge within a vertex), each with its target beside it: the twin search then scans a
/// few contiguous targets instead of looking each candidate's target up in the corner array.
struct BySource {
    /// Slots of vertex `v`: `start[v]..start[v + 1]`.
    start: Vec<u32>,
    /// Target vertex of each slot's half-edge.
    target: Vec<u32>,
    /// Half-edge of each slot.
    half: Vec<u32>,
}

impl BySource {
    fn new(triangles: &[[u32; 3]], nv: usize) -> BySource {
        let mut start = vec![0u32; nv + 1];
        for &v in triangles.iter().flatten() {
            start[v as usize + 1] += 1;
        }
        for i in 0..nv {
            start[i + 1] += start[i];
        }
        let nh = 3 * triangles.len();
        let (mut target, mut half) = (vec![0u32; nh], vec![0u32; nh]);
        let mut fill = start.clone();
        for (t, tri) in triangles.iter().enumerate() {
            for k in 0..3 {
                let (a, b) = (tri[k], tri[(k + 1) % 3]);
                let slot = fill[a as usize] as usize;
                target[slot] = b;
                half[slot] = (3 * t + k) as u32;
                fill[a as usize] += 1;
            }
        }
        BySource {
            start,
            target,
            half,
        }
    }

    /// Slots of vertex `v`.
    #[inline]
    fn slots(&self, v: usize) -> std::ops::Range<usize> {
        self.start[v] as usize..self.start[v + 1] as usize
    }

    /// Outgoing half-edges of vertex `v`.
    #[inline]
    fn of(&self, v: usize) -> &[u32] {
        &self.half[self.slots(v)]
    }

    /// The only half-edge from `a` to `b`, or `NONE` if there is none or more than one.
    #[inline]
    fn only(&self, a: u32, b: u32) -> u32 {
        let r = self.slots(a as usize);
        let mut found = NONE;
        for (i, &t) in self.target[r.clone()].iter().enumerate() {
            if t == b {
                if found != NONE {
                    return NONE;
                }
                found = self.half[r.start + i];
            }
        }
        found
    }
}

/// Twins of every half-edge: `h` from `a` to `b` and `g` are twins if `g` is the only
/// half-edge from `b` to `a` and `h` the only one from `a` to `b`. Each half-edge searches
/// only the reverse direction; the uniqueness of its own direction is the result of its
/// candidate's search.
fn twins(vert: &[u32], outs: &BySource) -> Vec<u32> {
    let reverse: Vec<u32> = (0..vert.len() as u32)
        .into_par_iter()
        .map(|h| {
            let (a, b) = (vert[h as usize], vert[next(h) as usize]);
            if a == b { NONE } else { outs.only(b, a) }
        })
        .collect();
    reverse
        .par_iter()
        .enumerate()
        .map(|(h, &g)| {
            if g != NONE && reverse[g as usize] == h as u32 {
                g
            } else {
                NONE
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use solidtex_mesh::primitives::{box_mesh, grid_plate};

    /// The table by the definitions, by brute force: twins by scanning every half-edge, `out`
    /// the first half-edge of a vertex or its last one without a twin, `open` for both ends of
    /// a half-edge without one, pinned where the fan misses some of the vertex's corners.
    fn brute_force(mesh: &Mesh) -> Table {
        let nv = mesh.positions.len();
        let vert: Vec<u32> = mesh.triangles.iter().flatten().copied().collect();
        let nh = vert.len() as u32;
        let target = |h: u32| vert[next(h) as usize];
        let count = |a: u32, b: u32| {
            (0..nh)
                .filter(|&g| vert[g as usize] == a && target(g) == b)
                .count()
        };
        let opp: Vec<u32> = (0..nh)
            .map(|h| {
                let (a, b) = (vert[h as usize], target(h));
                match (0..nh).find(|&g| vert[g as usize] == b && target(g) == a) {
                    Some(g) if a != b && count(a, b) == 1 && count(b, a) == 1 => g,
                    _ => NONE,
                }
            })
            .collect();
        let mut out = vec![NONE; nv];
        let mut open = vec![false; nv];
        for h in 0..nh {
            let v = vert[h as usize] as usize;
            if out[v] == NONE || opp[h as usize] == NONE {
                out[v] = h;
            }
            if opp[h as usize] == NONE {
                open[v] = true;
                open[target(h) as usize] = true;
            }
        }
        let feature = opp.iter().map(|&o| o == NONE).collect();
        let mut t = Table {
            vert,
            opp,
            out,
            feature,
            pinned: vec![false; nv],
            open,
        };
        let mut fan = Vec::new();
        t.pinned = (0..nv)
            .map(|v| {
                t.fan(v as u32, &mut fan);
                let corners = t.vert.iter().filter(|&&w| w as usize == v).count();
                t.out[v] != NONE && fan.len() != corners
            })
            .collect();
        t
    }

    /// A small pseudo-random generator (xorshift), so the test needs no dependency.
    struct Rng(u64);

    impl Rng {
        fn below(&mut self, n: u32) -> u32 {
            self.0 ^= self.0 << 13;
            self.0 ^= self.0 >> 7;
            self.0 ^= self.0 << 17;
            (self.0 % n as u64) as u32
        }
    }

    fn assert_same(a: &Table, b: &Table, what: &str) {
        assert_eq!(a.vert, b.vert, "{what}: vert");
        assert_eq!(a.opp, b.opp, "{what}: opp");
        assert_eq!(a.out, b.out, "{what}: out");
        assert_eq!(a.feature, b.feature, "{what}: feature");
        assert_eq!(a.open, b.open, "{what}: open");
        assert_eq!(a.pinned, b.pinned, "{what}: pinned");
        assert_eq!(a.is_closed(), b.is_closed(), "{what}: closed");
    }

    /// The table equals the brute-force one on closed, open, non-manifold, inconsistently
    /// wound and degenerate meshes: a box and a plate with triangles flipped, removed,
    /// duplicated and pinched, and triangles on random vertices (repeated corners included).
    #[test]
    fn build_matches_brute_force() {
        let mut rng = Rng(0x9e37_79b9_7f4a_7c15);
        let (mut open, mut pinned, mut closed) = (0, 0, 0);
        for case in 0..60 {
            let mut m = if case % 2 == 0 {
                box_mesh(glam::Vec3::ZERO, glam::Vec3::ONE, 3)
            } else {
                grid_plate(1.0, 4)
            };
            let nv = m.positions.len() as u32;
            let edits = case / 4;
            for _ in 0..edits {
                let t = rng.below(m.triangles.len() as u32) as usize;
                match rng.below(5) {
                    0 => m.triangles[t].swap(1, 2),
                    1 => {
                        m.triangles.swap_remove(t);
                    }
                    2 => {
                        let tri = m.triangles[t];
                        m.triangles.push(tri);
                    }
                    3 => m.triangles[t][rng.below(3) as usize] = rng.below(nv),
                    _ => {
                        let tri = [rng.below(nv), rng.below(nv), rng.below(nv)];
                        m.triangles.push(tri);
                    }
                }
            }
            let (fast, slow) = (Table::build(&m), brute_force(&m));
            assert_same(&fast, &slow, &format!("case {case}"));
            open += fast.open.iter().filter(|&&o| o).count();
            pinned += fast.pinned.iter().filter(|&&p| p).count();
            closed += usize::from(fast.is_closed());
        }
        for case in 0..40 {
            let nv = 4 + rng.below(12);
            let positions = (0..nv)
                .map(|i| glam::Vec3::new(i as f32, 0.0, 0.0))
                .collect();
            let triangles = (0..1 + rng.below(24))
                .map(|_| [rng.below(nv), rng.below(nv), rng.below(nv)])
                .collect();
            let m = Mesh::new(positions, triangles);
            assert_same(
                &Table::build(&m),
                &brute_force(&m),
                &format!("random {case}"),
            );
        }
        // The cases cover what they claim: closed ones, open edges and pinched fans.
        assert!(
            closed >= 2 && open > 100 && pinned > 5,
            "{closed} {open} {pinned}"
        );
    }

    /// A range of a closed mesh's triangles gets the table `build` gives its sub-mesh (every
    /// field): ranges cut through a sphere's fans and across its poles, one triangle, the whole
    /// mesh, and a range whose vertices pinch (two of its triangles meet at one vertex only).
    #[test]
    fn restricted_matches_the_sub_mesh_table() {
        let m = solidtex_mesh::primitives::uv_sphere(glam::Vec3::ZERO, 1.0, 12, 8);
        let full = Table::build(&m);
        assert!(full.is_closed());
        let n = m.triangles.len() as u32;
        let (mut pinned, mut open) = (0, 0);
        let mut ranges = vec![0..n, 0..1, 5..6, 0..n / 2, n / 3..n, 7..n - 9];
        ranges.extend((0..n).step_by(17).map(|a| a..(a + 29).min(n)));
        // Two triangles sharing only a vertex: the first and one across its corner's fan.
        let v = m.triangles[0][0];
        let apart = (2..n)
            .find(|&t| {
                let tri = m.triangles[t as usize];
                tri.contains(&v)
                    && tri.iter().filter(|&&w| m.triangles[0].contains(&w)).count() == 1
            })
            .expect("a triangle meeting the first at one vertex");
        let mut pinch = m.clone();
        pinch.triangles.swap(1, apart as usize);
        let pinch_full = Table::build(&pinch);
        for (mesh, table, range) in
            ranges
                .into_iter()
                .map(|r| (&m, &full, r))
                .chain([(&pinch, &pinch_full, 0..2)])
        {
            let mut local = vec![NONE; mesh.positions.len()];
            let mut nv = 0;
            let triangles: Vec<[u32; 3]> = mesh.triangles[range.start as usize..range.end as usize]
                .iter()
                .map(|tri| {
                    tri.map(|v| {
                        if local[v as usize] == NONE {
                            local[v as usize] = nv;
                            nv += 1;
                        }
                        local[v as usize]
                    })
                })
                .collect();
            let sub = Mesh::new(
                (0..nv as usize)
                    .map(|i| {
                        let v = local.iter().position(|&l| l == i as u32).unwrap();
                        mesh.positions[v]
                    })
                    .collect(),
                triangles,
            );
            let derived = table.restricted(range.clone(), &local, nv as usize);
            assert_same(&derived, &Table::build(&sub), &format!("range {range:?}"));
            pinned += derived.pinned.iter().filter(|&&p| p).count();
            open += derived.open.iter().filter(|&&o| o).count();
        }
        assert!(pinned >= 1 && open > 50, "{pinned} {open}");
    }

    /// Closed means every edge has exactly one twin: a box is, an open plate is not, and
    /// neither is a box with one triangle turned the wrong way (its edges have no opposite
    /// half-edges, although every edge still has two triangles).
    #[test]
    fn closed_needs_a_twin_for_every_edge() {
        let cube = box_mesh(glam::Vec3::ZERO, glam::Vec3::ONE, 3);
        assert!(Table::build(&cube).is_closed());
        assert!(!Table::build(&grid_plate(1.0, 3)).is_closed());
        let mut flipped = cube.clone();
        flipped.triangles[5].swap(1, 2);
        assert!(!Table::build(&flipped).is_closed());
    }
}

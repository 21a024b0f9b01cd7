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
    /// Vertices whose fan is not a single disc or half-disc (non-manifold input): never moved.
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
        let nh = mesh.triangles.len() * 3;
        let vert: Vec<u32> = mesh.triangles.iter().flatten().copied().collect();
        // Outgoing half-edges grouped by source vertex (counting sort, no hashing).
        let mut start = vec![0u32; nv + 1];
        for &v in &vert {
            start[v as usize + 1] += 1;
        }
        for i in 0..nv {
            start[i + 1] += start[i];
        }
        let mut fill = start.clone();
        let mut by_src = vec![0u32; nh];
        for (h, &v) in vert.iter().enumerate() {
            by_src[fill[v as usize] as usize] = h as u32;
            fill[v as usize] += 1;
        }
        let target = |h: u32| vert[next(h) as usize];
        // Twins by scanning the target's outgoing half-edges: independent per half-edge, so in
        // parallel (both cores; this is the largest serial part of the preparation otherwise).
        let (opp, feature): (Vec<u32>, Vec<bool>) = (0..nh as u32)
            .into_par_iter()
            .map(|h| {
                let (a, b) = (vert[h as usize], target(h));
                let outs_b = &by_src[start[b as usize] as usize..start[b as usize + 1] as usize];
                let outs_a = &by_src[start[a as usize] as usize..start[a as usize + 1] as usize];
                let mut twin = NONE;
                let mut twins = 0;
                for &g in outs_b {
                    if target(g) == a {
                        twin = g;
                        twins += 1;
                    }
                }
                let same = outs_a.iter().filter(|&&g| target(g) == b).count();
                if twins == 1 && same == 1 && a != b {
                    (twin, false)
                } else {
                    (NONE, true)
                }
            })
            .unzip();
        let mut open = vec![false; nv];
        for (h, &o) in opp.iter().enumerate() {
            if o == NONE {
                open[vert[h] as usize] = true;
                open[target(h as u32) as usize] = true;
            }
        }
        let mut t = Table {
            vert,
            opp,
            out: vec![NONE; nv],
            feature,
            pinned: vec![false; nv],
            open,
        };
        for h in 0..nh as u32 {
            let v = t.vert[h as usize] as usize;
            // Prefer a half-edge that starts a boundary fan, so walks need one direction.
            if t.out[v] == NONE || t.opp[h as usize] == NONE {
                t.out[v] = h;
            }
        }
        let pinned: Vec<bool> = (0..nv)
            .into_par_iter()
            .map_init(Vec::new, |fan, v| {
                if t.out[v] == NONE {
                    return false;
                }
                t.fan(v as u32, fan);
                fan.len() != (start[v + 1] - start[v]) as usize
            })
            .collect();
        t.pinned = pinned;
        t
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

#[cfg(test)]
mod tests {
    use super::*;
    use solidtex_mesh::primitives::{box_mesh, grid_plate};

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

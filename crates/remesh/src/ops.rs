//! The three local operators on the corner table: edge split, half-edge collapse, edge flip.
//!
//! Each `try_*` checks topology (link condition, valences), features (a feature vertex only
//! slides along its own line; corners never move; feature edges are never flipped away) and
//! geometry (no flipped or degenerate triangle, no edge longer than the split threshold created)
//! before it changes anything.

use glam::DVec3;

use crate::surface::{Kind, NONE, Surface};
use crate::table::{Table, next, prev};

/// Normals of the new triangles must stay within this cosine of the old ones (about 60°).
const MIN_NORMAL_COS: f64 = 0.5;

impl Table {
    /// Splits the edge of half-edge `h` at its midpoint. Returns the new vertex.
    pub fn split(&mut self, h: u32, s: &Surface) -> u32 {
        let m = self.split_at_midpoint(h, s);
        self.project_new(m, s);
        m
    }

    /// Moves the new vertex `m` onto the surface at once, unless a triangle around it would
    /// turn over: the midpoint of a long edge across a fillet or a concave outline can be far
    /// off (0.27 mm on the spur gear at L = 0.4), and relaxation may refuse the projection later.
    fn project_new(&mut self, m: u32, s: &Surface) {
        let mi = m as usize;
        let mid = self.pos[mi];
        let patch = self.fpatch[(self.vout[mi] / 3) as usize];
        let (q, home) = if self.kind[mi] == Kind::Line {
            crate::project::onto_line(s, self.tag[mi], mid, self.home[mi])
        } else {
            crate::project::onto_patch(s, patch, mid, self.home[mi])
        };
        let mut ok = true;
        self.for_each_out(m, |g| {
            let (x, y) = (self.p(self.to(g)), self.p(self.vert[prev(g) as usize]));
            ok &= normals_agree((x - mid).cross(y - mid), (x - q).cross(y - q))
                && quality(q, x, y) >= quality(mid, x, y).min(MIN_QUALITY);
        });
        if ok {
            self.pos[mi] = q;
            self.home[mi] = home;
        }
    }

    fn split_at_midpoint(&mut self, h: u32, s: &Surface) -> u32 {
        let (h0, h1, h2) = (h, next(h), prev(h));
        let g0 = self.opp[h0 as usize];
        let (a, b, c) = (
            self.vert[h0 as usize],
            self.vert[h1 as usize],
            self.vert[h2 as usize],
        );
        let line = self.eline[h0 as usize];
        let mid = 0.5 * (self.p(a) + self.p(b));
        let m = self.new_vertex(
            mid,
            if line == NONE {
                Kind::Smooth
            } else {
                Kind::Line
            },
        );
        let patch = self.fpatch[(h0 / 3) as usize];
        self.assign_home(m, a, b, c, line, patch, s);

        // f0 = (a, m, c) keeps slots h0, h1, h2; f2 = (m, b, c) is new.
        let f2 = self.new_face();
        let (e0, e1, e2) = (3 * f2, 3 * f2 + 1, 3 * f2 + 2);
        let x = self.opp[h1 as usize];
        self.set_face(f2, [m, b, c], patch);
        self.vert[h1 as usize] = m;
        self.link(e1, x);
        self.eline[e1 as usize] = self.eline[h1 as usize];
        self.eline[h1 as usize] = NONE;
        self.link(h1, e2);
        self.eline[e0 as usize] = line;
        if self.vout[b as usize] == h1 {
            self.vout[b as usize] = e1;
        }
        self.val[c as usize] += 1;

        if g0 == NONE {
            self.vout[m as usize] = e0;
            self.onb[m as usize] = true;
            self.val[m as usize] = 3;
            self.target[m as usize] = 4;
            return m;
        }
        // f1 = (b, a, d) becomes (m, a, d) in slots g0, g1, g2; f3 = (b, m, d) is new.
        let g2 = prev(g0);
        let d = self.vert[g2 as usize];
        let patch1 = self.fpatch[(g0 / 3) as usize];
        let f3 = self.new_face();
        let (e3, e4, e5) = (3 * f3, 3 * f3 + 1, 3 * f3 + 2);
        let y = self.opp[g2 as usize];
        self.set_face(f3, [b, m, d], patch1);
        self.vert[g0 as usize] = m;
        self.link(e5, y);
        self.eline[e5 as usize] = self.eline[g2 as usize];
        self.eline[g2 as usize] = NONE;
        self.link(g2, e4);
        self.link(e0, e3);
        self.eline[e3 as usize] = line;
        if self.vout[b as usize] == g0 {
            self.vout[b as usize] = e3;
        }
        // d → b moved to e5; on a boundary it may have been d's boundary half-edge.
        if self.vout[d as usize] == g2 {
            self.vout[d as usize] = e5;
        }
        self.vout[m as usize] = h1;
        self.val[m as usize] = 4;
        self.val[d as usize] += 1;
        m
    }

    fn set_face(&mut self, f: u32, v: [u32; 3], patch: u32) {
        for k in 0..3 {
            self.vert[(3 * f + k) as usize] = v[k as usize];
            self.eline[(3 * f + k) as usize] = NONE;
            self.opp[(3 * f + k) as usize] = NONE;
        }
        self.fpatch[f as usize] = patch;
    }

    #[inline]
    fn link(&mut self, h: u32, g: u32) {
        self.opp[h as usize] = g;
        if g != NONE {
            self.opp[g as usize] = h;
        }
    }

    /// Projection hint and line of a new vertex `m` on edge (a, b) of a face with apex `c`.
    #[allow(clippy::too_many_arguments)]
    fn assign_home(&mut self, m: u32, a: u32, b: u32, c: u32, line: u32, patch: u32, s: &Surface) {
        let mi = m as usize;
        if line != NONE {
            self.tag[mi] = line;
            self.home[mi] = [a, b]
                .into_iter()
                .find(|&v| self.kind[v as usize] == Kind::Line && self.tag[v as usize] == line)
                .map(|v| self.home[v as usize])
                .unwrap_or_else(|| crate::project::segment_near(s, line, self.p(m)));
            return;
        }
        self.tag[mi] = NONE;
        self.home[mi] = [a, b, c]
            .into_iter()
            .find(|&v| self.kind[v as usize] == Kind::Smooth)
            .map(|v| self.home[v as usize])
            .unwrap_or_else(|| self.home_triangle(a, patch, s));
    }

    /// An input triangle of `patch` near feature vertex `v`.
    pub fn home_triangle(&self, v: u32, patch: u32, s: &Surface) -> u32 {
        let vi = v as usize;
        let found = match self.kind[vi] {
            Kind::Smooth => Some(self.home[vi]),
            Kind::Line => crate::project::segment_triangle(s, self.tag[vi], self.home[vi], patch),
            Kind::Corner => s.patch_tri_at_vertex(self.home[vi], patch),
            Kind::Dead => None,
        };
        found.unwrap_or_else(|| s.tri_patch.iter().position(|&p| p == patch).unwrap_or(0) as u32)
    }

    /// Collapses the edge of `h` = (a → b), removing `b` into `a` if `keep_origin`, else `a`
    /// into `b`, when every check passes. `hi2` is the squared split threshold.
    pub fn try_collapse(&mut self, h: u32, keep_origin: bool, hi2: f64) -> bool {
        self.try_collapse_to(h, keep_origin, hi2, true)
    }

    /// [`Table::try_collapse`]; with `midpoint = false` the kept vertex never moves (for removing a
    /// vertex that is off the surface into a neighbour that is on it).
    pub fn try_collapse_to(&mut self, h: u32, keep_origin: bool, hi2: f64, midpoint: bool) -> bool {
        match self.collapse_plan(h, keep_origin, hi2, midpoint) {
            Some(plan) => {
                self.apply_collapse(plan);
                true
            }
            None => false,
        }
    }

    /// Every check of [`Table::try_collapse_to`], without changing anything: the collapse to
    /// make, or `None` if it is not allowed.
    pub fn collapse_plan(
        &mut self,
        h: u32,
        keep_origin: bool,
        hi2: f64,
        midpoint: bool,
    ) -> Option<CollapsePlan> {
        let (a, b) = (self.vert[h as usize], self.to(h));
        let (rm, keep) = if keep_origin { (b, a) } else { (a, b) };
        let ho = self.opp[h as usize];
        let (h1, h2) = (next(h), prev(h));
        let c = self.vert[h2 as usize];
        let (g1, g2) = if ho == NONE {
            (NONE, NONE)
        } else {
            (next(ho), prev(ho))
        };
        let d = if ho == NONE {
            NONE
        } else {
            self.vert[g2 as usize]
        };
        let line = self.eline[h as usize];
        // Features: corners never move; a line vertex only along its own line.
        match self.kind[rm as usize] {
            Kind::Corner | Kind::Dead => return None,
            Kind::Line if line == NONE || line != self.tag[rm as usize] => return None,
            Kind::Line => {
                // Two feature edges of one triangle would fold into one: never.
                if self.eline[h1 as usize] != NONE && self.eline[h2 as usize] != NONE {
                    return None;
                }
                if ho != NONE && self.eline[g1 as usize] != NONE && self.eline[g2 as usize] != NONE
                {
                    return None;
                }
            }
            Kind::Smooth => {}
        }
        if self.onb[a as usize] && self.onb[b as usize] && ho != NONE {
            return None;
        }
        if self.val[c as usize] <= 3 || (d != NONE && self.val[d as usize] <= 3) {
            return None;
        }
        // Two smooth vertices meet half way (Botsch & Kobbelt); otherwise the constrained end stays.
        let both_smooth =
            self.kind[rm as usize] == Kind::Smooth && self.kind[keep as usize] == Kind::Smooth;
        let target = if both_smooth && midpoint {
            0.5 * (self.p(a) + self.p(b))
        } else {
            self.p(keep)
        };
        let f1 = if ho == NONE { NONE } else { ho / 3 };
        if !self.collapse_geometry_ok(rm, keep, target, h / 3, f1, hi2) {
            return None;
        }
        if !self.link_condition(a, b, if ho == NONE { 1 } else { 2 }) {
            return None;
        }
        if self.makes_chord(rm, keep) {
            return None;
        }
        Some(CollapsePlan {
            h,
            rm,
            keep,
            c,
            d,
            target,
        })
    }

    /// Makes a collapse that [`Table::collapse_plan`] allowed (nothing changed since).
    pub fn apply_collapse(&mut self, plan: CollapsePlan) {
        let CollapsePlan {
            h,
            rm,
            keep,
            c,
            d,
            target,
        } = plan;
        self.collapse(h, rm, keep, c, d);
        self.pos[keep as usize] = target;
    }

    /// Largest angle cosine (the smallest angle) of the triangles around `plan.rm` and
    /// `plan.keep` after the collapse.
    pub fn collapse_max_cos(&self, plan: &CollapsePlan) -> f64 {
        let (f0, f1) = (plan.h / 3, self.opp[plan.h as usize]);
        let f1 = if f1 == NONE { NONE } else { f1 / 3 };
        let mut after = -1.0f64;
        let at = |v: u32| {
            if v == plan.rm || v == plan.keep {
                plan.target
            } else {
                self.p(v)
            }
        };
        for v in [plan.rm, plan.keep] {
            self.for_each_out(v, |g| {
                let f = g / 3;
                if f != f0 && f != f1 {
                    let (x, y) = (self.to(g), self.vert[prev(g) as usize]);
                    after = after.max(max_cos(plan.target, at(x), at(y)));
                }
            });
        }
        after
    }

    /// `a` and `b` are vertices of one feature line: an edge between them that is not a line
    /// edge is a *chord*, and the triangle between a chord and the line flattens as the line
    /// vertices slide (the spur gear's flanks: thousands of 0° triangles).
    #[inline]
    pub fn same_line(&self, a: u32, b: u32) -> bool {
        self.kind[a as usize] == Kind::Line
            && self.kind[b as usize] == Kind::Line
            && self.tag[a as usize] == self.tag[b as usize]
    }

    /// Merging `rm` into `keep` would join `keep` to a vertex of its own line by a chord.
    fn makes_chord(&self, rm: u32, keep: u32) -> bool {
        if self.kind[keep as usize] != Kind::Line {
            return false;
        }
        let mut chord = false;
        self.for_each_neighbor(rm, |x, h| {
            if x != keep && self.same_line(keep, x) && (h == NONE || self.eline[h as usize] == NONE)
            {
                // Unless `keep` and `x` are already line neighbours (then the edges merge).
                let mut joined = false;
                self.for_each_neighbor(keep, |y, _| joined |= y == x);
                chord |= !joined;
            }
        });
        chord
    }

    /// Area-weighted normal of the triangles around `v` (not normalised).
    pub fn ring_normal(&self, v: u32) -> DVec3 {
        let p = self.p(v);
        let mut n = DVec3::ZERO;
        self.for_each_out(v, |h| {
            n += (self.p(self.to(h)) - p).cross(self.p(self.vert[prev(h) as usize]) - p);
        });
        n
    }

    /// The common neighbours of `a` and `b` are exactly the `expected` apexes of the edge.
    fn link_condition(&mut self, a: u32, b: u32, expected: u32) -> bool {
        self.stamp = self.stamp.wrapping_add(1);
        if self.stamp == 0 {
            self.mark.iter_mut().for_each(|m| *m = 0);
            self.stamp = 1;
        }
        let stamp = self.stamp;
        let mut mark = std::mem::take(&mut self.mark);
        self.for_each_neighbor(a, |x, _| mark[x as usize] = stamp);
        let mut common = 0;
        self.for_each_neighbor(b, |x, _| common += (mark[x as usize] == stamp) as u32);
        self.mark = mark;
        common == expected
    }

    /// Moving `rm` and `keep` to `target` leaves no long edge and no flipped or degenerate
    /// triangle.
    fn collapse_geometry_ok(
        &self,
        rm: u32,
        keep: u32,
        target: DVec3,
        f0: u32,
        f1: u32,
        hi2: f64,
    ) -> bool {
        let mut ok = true;
        for (v, other) in [(rm, keep), (keep, rm)] {
            let pv = self.p(v);
            if v == keep && pv == target {
                break;
            }
            self.for_each_neighbor(v, |x, _| {
                if x != other && (self.p(x) - target).length_squared() >= hi2 {
                    ok = false;
                }
            });
            if !ok {
                return false;
            }
            // Computed once, when the first sliver needs it: per triangle it was quadratic
            // in the valence (the 1 000-triangle fan at a CAD cylinder's cap centre).
            let cached = std::cell::Cell::new(None);
            let reference = || {
                cached.get().unwrap_or_else(|| {
                    let n = self.ring_normal(rm) + self.ring_normal(keep);
                    cached.set(Some(n));
                    n
                })
            };
            self.for_each_out(v, |g| {
                let f = g / 3;
                if !ok || f == f0 || f == f1 {
                    return;
                }
                let (px, py) = (self.p(self.to(g)), self.p(self.vert[prev(g) as usize]));
                ok = move_ok([pv, px, py], [target, px, py], reference);
            });
            if !ok {
                return false;
            }
        }
        ok
    }

    fn collapse(&mut self, h: u32, rm: u32, keep: u32, c: u32, d: u32) {
        let ho = self.opp[h as usize];
        // Rename first: every half-edge leaving `rm` now leaves `keep`.
        let mut out = self.vout[rm as usize];
        loop {
            self.vert[out as usize] = keep;
            let o = self.opp[prev(out) as usize];
            if o == NONE || o == self.vout[rm as usize] {
                break;
            }
            out = o;
        }
        let (h1, h2) = (next(h), prev(h));
        let (x1, x2) = (self.opp[h1 as usize], self.opp[h2 as usize]);
        self.merge_twins(x1, x2, h1, h2);
        let mut vout_keep = if x2 != NONE { x2 } else { next(x1) };
        if self.vout[c as usize] == h2 || self.vout[c as usize] == h1 {
            self.vout[c as usize] = if x1 != NONE { x1 } else { next(x2) };
        }
        let removed = if ho == NONE { 3 } else { 4 };
        if ho != NONE {
            let (g1, g2) = (next(ho), prev(ho));
            let (y1, y2) = (self.opp[g1 as usize], self.opp[g2 as usize]);
            self.merge_twins(y1, y2, g1, g2);
            if x2 == NONE && y2 != NONE {
                vout_keep = y2;
            }
            if self.vout[d as usize] == g2 || self.vout[d as usize] == g1 {
                self.vout[d as usize] = if y1 != NONE { y1 } else { next(y2) };
            }
            self.val[d as usize] -= 1;
            self.delete_face(ho / 3);
        }
        self.delete_face(h / 3);
        self.vout[keep as usize] = vout_keep;
        self.val[keep as usize] = self.val[keep as usize] + self.val[rm as usize] - removed;
        self.val[c as usize] -= 1;
        self.onb[keep as usize] |= self.onb[rm as usize];
        self.delete_vertex(rm);
        for v in [keep, c, d] {
            if v != NONE {
                self.fix_vout(v);
            }
        }
    }

    /// Makes `x1` and `x2` twins (the two outer edges of a collapsed triangle merge); the merged
    /// edge is a feature if either was.
    fn merge_twins(&mut self, x1: u32, x2: u32, h1: u32, h2: u32) {
        let e = if self.eline[h1 as usize] != NONE {
            self.eline[h1 as usize]
        } else {
            self.eline[h2 as usize]
        };
        if x1 != NONE {
            self.opp[x1 as usize] = x2;
            self.eline[x1 as usize] = e;
        }
        if x2 != NONE {
            self.opp[x2 as usize] = x1;
            self.eline[x2 as usize] = e;
        }
    }

    /// The quad `[a, b, c, d]` around the edge `h` = (a, b) with opposite corners `c` and `d`,
    /// if its flip is allowed by topology alone: an interior non-feature edge, distinct opposite
    /// corners, both ends of valence above 3 (a flip lowers them), and `c`, `d` not on one
    /// feature line (the new edge would run along it).
    fn flip_quad(&self, h: u32) -> Option<[u32; 4]> {
        let ho = self.opp[h as usize];
        if ho == NONE || self.eline[h as usize] != NONE {
            return None;
        }
        let (a, b) = (self.vert[h as usize], self.to(h));
        let (c, d) = (self.vert[prev(h) as usize], self.vert[prev(ho) as usize]);
        if c == d || self.val[a as usize] <= 3 || self.val[b as usize] <= 3 || self.same_line(c, d)
        {
            return None;
        }
        Some([a, b, c, d])
    }

    /// Whether `c` and `d` already share an edge (a flip to (c, d) would duplicate it).
    fn adjacent(&self, c: u32, d: u32) -> bool {
        let mut adjacent = false;
        self.for_each_neighbor(c, |x, _| adjacent |= x == d);
        adjacent
    }

    /// Flips the interior non-feature edge of `h` if that lowers the valence deviation.
    pub fn try_flip(&mut self, h: u32) -> bool {
        let Some([a, b, c, d]) = self.flip_quad(h) else {
            return false;
        };
        let dev = |v: u32, delta: i32| {
            let e = self.val[v as usize] as i32 + delta - self.target[v as usize] as i32;
            e * e
        };
        let before = dev(a, 0) + dev(b, 0) + dev(c, 0) + dev(d, 0);
        let after = dev(a, -1) + dev(b, -1) + dev(c, 1) + dev(d, 1);
        if after >= before {
            return false;
        }
        if !self.flip_geometry_ok(a, b, c, d) {
            return false;
        }
        if self.adjacent(c, d) {
            return false;
        }
        self.flip(h);
        true
    }

    /// Flips the interior non-feature edge of `h` if that raises the worse shape quality of its
    /// two triangles (used only around badly shaped triangles).
    pub fn try_flip_for_quality(&mut self, h: u32) -> bool {
        let Some([a, b, c, d]) = self.flip_quad(h) else {
            return false;
        };
        let (pa, pb, pc, pd) = (self.p(a), self.p(b), self.p(c), self.p(d));
        let before = quality(pa, pb, pc).min(quality(pb, pa, pd));
        let after = quality(pd, pb, pc).min(quality(pc, pa, pd));
        if after <= before * 1.05 || !self.flip_geometry_ok(a, b, c, d) {
            return false;
        }
        if self.adjacent(c, d) {
            return false;
        }
        self.flip(h);
        true
    }

    /// If the interior non-feature edge of `h` may be flipped (the checks of
    /// [`Table::try_flip_for_quality`] but its improvement rule): the largest angle cosine of
    /// its two triangles after the flip.
    pub fn flip_max_cos(&self, h: u32) -> Option<f64> {
        let [a, b, c, d] = self.flip_quad(h)?;
        if !self.flip_geometry_ok(a, b, c, d) {
            return None;
        }
        if self.adjacent(c, d) {
            return None;
        }
        let (pa, pb, pc, pd) = (self.p(a), self.p(b), self.p(c), self.p(d));
        Some(max_cos(pd, pb, pc).max(max_cos(pc, pa, pd)))
    }

    /// The new diagonal (c, d) gives two well-oriented triangles on a nearly flat quad.
    pub fn flip_geometry_ok(&self, a: u32, b: u32, c: u32, d: u32) -> bool {
        let (pa, pb, pc, pd) = (self.p(a), self.p(b), self.p(c), self.p(d));
        if self.flip_tol.is_finite() {
            let x = (pb - pa).cross(pd - pc);
            let gap = (pc - pa).dot(x).abs();
            if gap > self.flip_tol * x.length() {
                return false;
            }
        }
        let n1 = (pb - pa).cross(pc - pa);
        let n2 = (pa - pb).cross(pd - pb);
        let m1 = (pb - pd).cross(pc - pd);
        let m2 = (pa - pc).cross(pd - pc);
        let old = n1.normalize_or_zero() + n2.normalize_or_zero();
        if !(normals_agree(old, m1) && normals_agree(old, m2)) {
            return false;
        }
        let q_old = quality(pa, pb, pc).min(quality(pb, pa, pd));
        if quality(pd, pb, pc).min(quality(pc, pa, pd)) < q_old.min(MIN_QUALITY) {
            return false;
        }
        let cos_old = n1.normalize_or_zero().dot(n2.normalize_or_zero());
        let cos_new = m1.normalize_or_zero().dot(m2.normalize_or_zero());
        cos_new >= cos_old.min(0.9)
    }

    /// Replaces edge (a, b) of faces (a, b, c), (b, a, d) by (c, d).
    pub fn flip(&mut self, h: u32) {
        let g = self.opp[h as usize];
        let (h1, h2) = (next(h), prev(h));
        let (g1, g2) = (next(g), prev(g));
        let (a, b) = (self.vert[h as usize], self.vert[h1 as usize]);
        let (c, d) = (self.vert[h2 as usize], self.vert[g2 as usize]);
        let (xh2, xg2) = (self.opp[h2 as usize], self.opp[g2 as usize]);
        let (lh2, lg2) = (self.eline[h2 as usize], self.eline[g2 as usize]);
        // (a, b, c) → (d, b, c) in slots h, h1, h2; (b, a, d) → (c, a, d) in slots g, g1, g2.
        self.vert[h as usize] = d;
        self.vert[g as usize] = c;
        self.link(h, xg2);
        self.eline[h as usize] = lg2;
        self.link(g, xh2);
        self.eline[g as usize] = lh2;
        self.link(h2, g2);
        self.eline[h2 as usize] = NONE;
        self.eline[g2 as usize] = NONE;
        let fix = |vout: &mut u32, old: u32, new: u32| {
            if *vout == old {
                *vout = new;
            }
        };
        fix(&mut self.vout[a as usize], h, g1);
        fix(&mut self.vout[b as usize], g, h1);
        fix(&mut self.vout[c as usize], h2, g);
        fix(&mut self.vout[d as usize], g2, h);
        self.val[a as usize] -= 1;
        self.val[b as usize] -= 1;
        self.val[c as usize] += 1;
        self.val[d as usize] += 1;
    }
}

/// A collapse that every check allowed (see [`Table::collapse_plan`]).
#[derive(Debug, Clone, Copy)]
pub(crate) struct CollapsePlan {
    /// The collapsed half-edge.
    pub h: u32,
    /// The removed vertex.
    pub rm: u32,
    /// The kept vertex.
    pub keep: u32,
    /// Apexes of the two removed triangles (`d` is [`NONE`] on a boundary).
    c: u32,
    d: u32,
    /// Where the kept vertex ends up.
    pub target: DVec3,
}

/// The largest cosine of the three angles of triangle (a, b, c): larger means a smaller
/// minimum angle.
#[inline]
pub(crate) fn max_cos(a: DVec3, b: DVec3, c: DVec3) -> f64 {
    let cos = |p: DVec3, q: DVec3, r: DVec3| {
        let (x, y) = (q - p, r - p);
        x.dot(y) / (x.length() * y.length()).max(1e-300)
    };
    cos(a, b, c).max(cos(b, c, a)).max(cos(c, a, b))
}

/// Below this shape quality a triangle may not be made (unless it was already worse): about a
/// 6° smallest angle.
const MIN_QUALITY: f64 = 0.12;

/// Shape quality 4√3·area / Σ edge², 1 for an equilateral triangle, 0 for a degenerate one.
#[inline]
pub(crate) fn quality(a: DVec3, b: DVec3, c: DVec3) -> f64 {
    let s = (b - a).length_squared() + (c - b).length_squared() + (a - c).length_squared();
    if s == 0.0 {
        0.0
    } else {
        2.0 * 3f64.sqrt() * (b - a).cross(c - a).length() / s
    }
}

/// Moving triangle `old` to `new` keeps its orientation and does not make it badly shaped.
#[inline]
pub(crate) fn move_ok(old: [DVec3; 3], new: [DVec3; 3], reference: impl FnOnce() -> DVec3) -> bool {
    let n_old = (old[1] - old[0]).cross(old[2] - old[0]);
    let n_new = (new[1] - new[0]).cross(new[2] - new[0]);
    let q_old = quality(old[0], old[1], old[2]);
    // A sliver's own normal is noise: judge it against the one-ring's normal instead, so that
    // slivers do not lock each other in place (the teapot's 0° triangles).
    let oriented =
        normals_agree(n_old, n_new) || (q_old < MIN_QUALITY && normals_agree(reference(), n_new));
    oriented && quality(new[0], new[1], new[2]) >= q_old.min(MIN_QUALITY)
}

/// The triangle stays oriented when `old` moves to `new`: its normal stays within 60° of the
/// old one or of `reference` (the input surface's normal where the vertex lands).
pub(crate) fn orientation_ok(old: [DVec3; 3], new: [DVec3; 3], reference: DVec3) -> bool {
    let n_old = (old[1] - old[0]).cross(old[2] - old[0]);
    let n_new = (new[1] - new[0]).cross(new[2] - new[0]);
    normals_agree(n_old, n_new) || normals_agree(reference, n_new)
}

/// `new` is a non-degenerate normal within about 60° of `old`.
#[inline]
pub(crate) fn normals_agree(old: DVec3, new: DVec3) -> bool {
    let (lo, ln) = (old.length_squared(), new.length_squared());
    if ln <= 1e-24 * lo.max(1e-300) {
        return false;
    }
    let d = old.dot(new);
    d > 0.0 && d * d >= MIN_NORMAL_COS * MIN_NORMAL_COS * lo * ln
}

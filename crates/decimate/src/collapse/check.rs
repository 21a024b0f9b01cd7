//! Checking and applying one collapse.

use glam::{DVec3, Vec3};

use super::{Decimator, FOLD_COS, MAX_LATTICE, MAX_WALK, NewFace, Reject};
use crate::geom::{point_triangle_dist2, triangle_quality};
use crate::table::{NONE, next, prev};

impl Decimator<'_> {
    /// Checks the collapse of half-edge `h` to position `p` and applies it if every rule
    /// passes; returns the surviving vertex.
    pub(super) fn try_collapse(&mut self, h: u32, p: Vec3) -> Result<u32, Reject> {
        let mut fan_u = std::mem::take(&mut self.fan_u);
        let mut fan_v = std::mem::take(&mut self.fan_v);
        let (u, v) = (self.t.vert[h as usize], self.t.target(h));
        self.t.fan(u, &mut fan_u);
        self.t.fan(v, &mut fan_v);
        let result = self
            .check_link(h, &fan_u, &fan_v)
            .and_then(|()| self.check_shape(h, p, &fan_u, &fan_v))
            .and_then(|()| self.check_input_samples(h, &fan_u, &fan_v))
            .and_then(|()| self.check_output_samples(u, v, p));
        if let Ok(anchor) = result {
            self.apply(h, p, &fan_u, &fan_v, anchor);
        }
        self.fan_u = fan_u;
        self.fan_v = fan_v;
        result.map(|_| v)
    }

    fn is_boundary(&self, fan: &[u32]) -> bool {
        fan.iter()
            .any(|&g| self.t.opp[g as usize] == NONE || self.t.opp[prev(g) as usize] == NONE)
    }

    /// Link condition (Dey et al.): the common neighbours of `u` and `v` are exactly the apexes
    /// of the edge's triangles; no ears, no boundary pinches, no valence-3 apex.
    fn check_link(&mut self, h: u32, fan_u: &[u32], fan_v: &[u32]) -> Result<(), Reject> {
        let t = &self.t;
        let ho = t.opp[h as usize];
        let ear = |g: u32| t.opp[next(g) as usize] == NONE && t.opp[prev(g) as usize] == NONE;
        if ear(h) || (ho != NONE && ear(ho)) {
            return Err(Reject::Link);
        }
        if ho != NONE && self.is_boundary(fan_u) && self.is_boundary(fan_v) {
            return Err(Reject::Link);
        }
        let u = t.vert[h as usize];
        let a = t.vert[prev(h) as usize];
        let b = if ho != NONE {
            t.vert[prev(ho) as usize]
        } else {
            NONE
        };
        self.stamp = self.stamp.wrapping_add(2);
        let (seen, counted) = (self.stamp, self.stamp.wrapping_add(1));
        for &g in fan_u {
            self.mark[self.t.target(g) as usize] = seen;
            self.mark[self.t.vert[prev(g) as usize] as usize] = seen;
        }
        let mut common = 0;
        for &g in fan_v {
            for w in [self.t.target(g), self.t.vert[prev(g) as usize]] {
                if w != u && self.mark[w as usize] == seen {
                    if w != a && w != b {
                        return Err(Reject::Link);
                    }
                    self.mark[w as usize] = counted;
                    common += 1;
                }
            }
        }
        if common != if ho != NONE { 2 } else { 1 } {
            return Err(Reject::Link);
        }
        // A closed apex of valence 3 would be left with two triangles back to back.
        let mut fan_w = std::mem::take(&mut self.fan_w);
        let mut bad = false;
        for apex in [a, b] {
            if apex != NONE {
                self.t.fan(apex, &mut fan_w);
                bad |= fan_w.len() <= 3 && !self.is_boundary(&fan_w);
            }
        }
        self.fan_w = fan_w;
        if bad { Err(Reject::Link) } else { Ok(()) }
    }

    /// Builds the new triangles into `self.faces` and checks normal rotation, folds and quality.
    fn check_shape(&mut self, h: u32, p: Vec3, fan_u: &[u32], fan_v: &[u32]) -> Result<(), Reject> {
        let (t0, t1) = self.edge_faces(h);
        let p = p.as_dvec3();
        let mut faces = std::mem::take(&mut self.faces);
        faces.clear();
        let (mut min_new, mut min_old) = (f64::INFINITY, f64::INFINITY);
        let mut result = Ok(());
        for &g in fan_u.iter().chain(fan_v) {
            let f = g / 3;
            if f == t0 || f == t1 {
                continue;
            }
            let [a, b, c] = [g, next(g), prev(g)].map(|k| self.pos_of(self.t.vert[k as usize]));
            let n_old = (b - a).cross(c - a);
            let n_new = (b - p).cross(c - p);
            let (lo, ln) = (n_old.length(), n_new.length());
            if ln <= 0.0 || lo <= 0.0 {
                result = Err(Reject::Quality);
                break;
            }
            if n_old.dot(n_new) < self.s.cos_rotation * lo * ln {
                result = Err(Reject::NormalFlip);
                break;
            }
            let o = self.t.opp[next(g) as usize];
            if o != NONE && o / 3 != t0 && o / 3 != t1 {
                let [x, y, z] = [o, next(o), prev(o)].map(|k| self.pos_of(self.t.vert[k as usize]));
                let n_nb = (y - x).cross(z - x);
                if n_nb.dot(n_new) < FOLD_COS * n_nb.length() * ln {
                    result = Err(Reject::Fold);
                    break;
                }
            }
            min_new = min_new.min(triangle_quality(p, b, c));
            min_old = min_old.min(triangle_quality(a, b, c));
            faces.push(NewFace {
                t: f,
                p: [p, b, c],
                n: n_new / ln,
            });
        }
        if result.is_ok() && min_new < self.s.min_quality && min_new < min_old {
            result = Err(Reject::Quality);
        }
        self.faces = faces;
        result
    }

    /// Reassigns the input vertices of the replaced triangles to the nearest new triangle; every
    /// one must stay within the tolerance.
    fn check_input_samples(&mut self, h: u32, fan_u: &[u32], fan_v: &[u32]) -> Result<(), Reject> {
        let (t0, t1) = self.edge_faces(h);
        let mut pts = std::mem::take(&mut self.pts);
        pts.clear();
        let mut result = Ok(());
        'faces: for (i, &g) in fan_u.iter().chain(fan_v).enumerate() {
            let f = g / 3;
            if i >= fan_u.len() && (f == t0 || f == t1) {
                continue; // already visited from u's side
            }
            let own = self.faces.iter().position(|nf| nf.t == f);
            let mut pt = self.head[f as usize];
            while pt != NONE {
                let q = self.sample[pt as usize].as_dvec3();
                // Staying on its own (moved) triangle is good enough if that is well within the
                // budget or no worse than before; otherwise the nearest new triangle takes it.
                let mut best = (f64::INFINITY, 0u32);
                if let Some(k) = own {
                    let nf = &self.faces[k];
                    best = (point_triangle_dist2(q, nf.p[0], nf.p[1], nf.p[2]), k as u32);
                }
                if best.0 > 0.25 * self.s.tol_in2 && best.0 > self.pt_d2[pt as usize] as f64 {
                    for (k, nf) in self.faces.iter().enumerate() {
                        // The plane distance bounds the triangle distance from below: a face
                        // whose plane is already farther than the best cannot win.
                        let dp = nf.n.dot(q - nf.p[0]);
                        if dp * dp >= best.0 {
                            continue;
                        }
                        let d2 = point_triangle_dist2(q, nf.p[0], nf.p[1], nf.p[2]);
                        if d2 < best.0 {
                            best = (d2, k as u32);
                        }
                    }
                }
                if best.0 > self.s.tol_in2 {
                    result = Err(Reject::TolIn);
                    break 'faces;
                }
                pts.push((pt, best.1, best.0 as f32));
                pt = self.next_pt[pt as usize];
            }
        }
        self.pts = pts;
        result
    }

    /// Locates the new vertex and a barycentric lattice of samples (spacing
    /// `Settings::sample_spacing`) on every new triangle on the input; returns the input triangle
    /// near the new vertex.
    fn check_output_samples(&mut self, u: u32, v: u32, p: Vec3) -> Result<u32, Reject> {
        let p = p.as_dvec3();
        let tol2 = self.s.tol_out2;
        let (anchor, d2p) = self
            .walk(self.anchor[v as usize], p, tol2)
            .or_else(|| self.walk(self.anchor[u as usize], p, tol2))
            .ok_or(Reject::TolOut)?;
        let mut worst = d2p;
        let spacing = self.s.sample_spacing;
        for nf in &self.faces {
            let [_, b, c] = nf.p;
            let longest = (b - p).length().max((c - p).length()).max((c - b).length());
            let k = ((longest / spacing).ceil() as u32).clamp(2, MAX_LATTICE);
            // Lattice points i·(b−p)/k + j·(c−p)/k, corners excluded; the link edge (i + j = k)
            // belongs to an older triangle and was sampled when that one was made. Each walk
            // starts where the previous sample's ended, a row's first where the previous row's
            // first ended: a lattice step away, so walks are short.
            let mut row = anchor;
            for i in 0..k {
                let mut at = row;
                for j in 0..(k - i) {
                    if i == 0 && j == 0 {
                        continue;
                    }
                    let s = p + (b - p) * (i as f64 / k as f64) + (c - p) * (j as f64 / k as f64);
                    let (t, d2) = self.walk(at, s, tol2).ok_or(Reject::TolOut)?;
                    at = t;
                    if j == 0 {
                        row = t;
                    }
                    worst = worst.max(d2);
                }
            }
        }
        self.bound_out2 = self.bound_out2.max(worst);
        Ok(anchor)
    }

    /// Greedy descent over input triangles from `t` towards `s`, stopping at the first triangle
    /// within `sqrt(tol2)` of `s`: an upper bound of the distance from `s` to the input. Steps go
    /// to the nearest edge neighbour, or, where the nearest point is a shared vertex and every
    /// edge neighbour ties, to the nearest triangle around the triangle's corners.
    fn walk(&self, mut t: u32, s: DVec3, tol2: f64) -> Option<(u32, f64)> {
        let mut d2 = self.input_dist2(t, s);
        for _ in 0..MAX_WALK {
            if d2 <= tol2 {
                return Some((t, d2));
            }
            let mut best = (NONE, d2);
            for k in 0..3 {
                let o = self.in_opp[3 * t as usize + k];
                if o != NONE {
                    let dn = self.input_dist2(o / 3, s);
                    if dn < best.1 {
                        best = (o / 3, dn);
                    }
                }
            }
            if best.0 == NONE {
                for k in 0..3 {
                    self.input_fan_best(3 * t + k, s, &mut best);
                }
            }
            if best.0 == NONE {
                return None;
            }
            (t, d2) = best;
        }
        None
    }

    /// Improves `best` with the input triangles around the vertex of input corner `c`.
    fn input_fan_best(&self, c: u32, s: DVec3, best: &mut (u32, f64)) {
        let mut consider = |h: u32| {
            let d = self.input_dist2(h / 3, s);
            if d < best.1 {
                *best = (h / 3, d);
            }
        };
        let mut h = c;
        for _ in 0..64 {
            let o = self.in_opp[prev(h) as usize];
            if o == NONE || o == c {
                break;
            }
            h = o;
            consider(h);
        }
        let mut h = c;
        for _ in 0..64 {
            let o = self.in_opp[h as usize];
            if o == NONE || next(o) == c {
                break;
            }
            h = next(o);
            consider(h);
        }
    }

    fn input_dist2(&self, t: u32, s: DVec3) -> f64 {
        let [a, b, c] = self.input.corners_f64(t as usize);
        point_triangle_dist2(s, a, b, c)
    }

    fn pos_of(&self, v: u32) -> DVec3 {
        self.pos[v as usize].as_dvec3()
    }

    /// The one or two triangles of the edge of `h` (`NONE` for the missing one).
    fn edge_faces(&self, h: u32) -> (u32, u32) {
        let ho = self.t.opp[h as usize];
        (h / 3, if ho != NONE { ho / 3 } else { NONE })
    }

    fn apply(&mut self, h: u32, p: Vec3, fan_u: &[u32], fan_v: &[u32], anchor: u32) {
        for &g in fan_u.iter().chain(fan_v) {
            self.head[(g / 3) as usize] = NONE;
        }
        for &(pt, k, d2) in &self.pts {
            let f = self.faces[k as usize].t as usize;
            self.next_pt[pt as usize] = self.head[f];
            self.head[f] = pt;
            self.pt_d2[pt as usize] = d2;
        }
        let (u, v) = (self.t.vert[h as usize], self.t.target(h));
        let ho = self.t.opp[h as usize];
        let a = self.t.vert[prev(h) as usize];
        let b = if ho != NONE {
            self.t.vert[prev(ho) as usize]
        } else {
            NONE
        };
        self.live -= if ho != NONE { 2 } else { 1 };
        self.t.collapse(h, fan_u);
        // Merged edges may change the feature class of the survivor and the apexes.
        let mut fan = std::mem::take(&mut self.fan_w);
        for w in [v, a, b] {
            if w != NONE {
                self.class[w as usize] = self.classify(w, &mut fan);
            }
        }
        self.fan_w = fan;
        self.pos[v as usize] = p;
        self.quad[v as usize] = self.quad[u as usize] + self.quad[v as usize];
        self.ver[u as usize] += 1;
        self.ver[v as usize] += 1;
        self.anchor[v as usize] = anchor;
    }
}

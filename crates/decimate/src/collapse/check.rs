//! Checking and applying one collapse.

use glam::{DVec3, Vec3};

use super::{Decimator, FOLD_COS, MAX_LATTICE, MAX_SPOKE, NewFace, Reject, SPLITS, SPOKE_STEP};
use crate::geom::{point_triangle_dist2_rel, triangle_quality};
use crate::prefetch::prefetch;
use crate::table::{NONE, next, prev};

impl Decimator<'_> {
    /// Checks the collapse of half-edge `h` to position `p` against every rule without changing
    /// anything; on success `sc` holds what [`Decimator::apply`] needs. `sc.fan_u` and
    /// `sc.fan_v` must hold the current fans of the edge's ends (the batch's claim made them).
    pub(super) fn check(&self, h: u32, p: Vec3, sc: &mut Scratch) -> Result<(), Reject> {
        let (u, v) = (self.t.vert[h as usize], self.t.target(h));
        debug_assert!(
            sc.fan_u
                .first()
                .is_some_and(|&g| self.t.vert[g as usize] == u)
        );
        // What the shape and sample checks read of the fans, asked for before the link check
        // so that the misses overlap with it and with each other.
        for &g in sc.fan_u.iter().chain(&sc.fan_v) {
            prefetch(&self.head, (g / 3) as usize);
            prefetch(&self.t.opp, next(g) as usize);
            prefetch(&self.pos, self.t.target(g) as usize);
        }
        prefetch(&self.anchor, u as usize);
        prefetch(&self.anchor, v as usize);
        self.check_link(h, sc)?;
        self.check_shape(h, p, sc)?;
        self.check_input_samples(h, sc)?;
        self.check_output_samples(u, v, p, sc)
    }

    fn is_boundary(&self, fan: &[u32]) -> bool {
        fan.iter()
            .any(|&g| self.t.opp[g as usize] == NONE || self.t.opp[prev(g) as usize] == NONE)
    }

    /// Link condition (Dey et al.): the common neighbours of `u` and `v` are exactly the apexes
    /// of the edge's triangles; no ears, no boundary pinches, no valence-3 apex.
    fn check_link(&self, h: u32, sc: &mut Scratch) -> Result<(), Reject> {
        let t = &self.t;
        let ho = t.opp[h as usize];
        let ear = |g: u32| t.opp[next(g) as usize] == NONE && t.opp[prev(g) as usize] == NONE;
        if ear(h) || (ho != NONE && ear(ho)) {
            return Err(Reject::Link);
        }
        let (u, v) = (t.vert[h as usize], t.target(h));
        // Only a vertex flagged open can have a fan with a boundary (see `Table::open`).
        let (open_u, open_v) = (t.open[u as usize], t.open[v as usize]);
        debug_assert!(
            open_u || !self.is_boundary(&sc.fan_u),
            "a boundary at a closed vertex"
        );
        debug_assert!(
            open_v || !self.is_boundary(&sc.fan_v),
            "a boundary at a closed vertex"
        );
        if ho != NONE
            && open_u
            && open_v
            && self.is_boundary(&sc.fan_u)
            && self.is_boundary(&sc.fan_v)
        {
            return Err(Reject::Link);
        }
        let a = t.vert[prev(h) as usize];
        let b = if ho != NONE {
            t.vert[prev(ho) as usize]
        } else {
            NONE
        };
        let expected = if ho != NONE { 2 } else { 1 };
        // Both fans closed (the usual case): each neighbour is the target of exactly one
        // half-edge of the fan (a second u → w half-edge would leave the edge without a twin),
        // so the two lists of targets need no sorting, and a fan is a few entries long.
        let common = if !open_u && !open_v {
            self.common_neighbours_closed(u, a, b, sc)
        } else {
            self.common_neighbours(u, a, b, sc)
        };
        debug_assert_eq!(
            common.is_ok_and(|n| n == expected),
            self.common_neighbours(u, a, b, sc)
                .is_ok_and(|n| n == expected),
            "the closed fans' link test differs from the general one"
        );
        if common? != expected {
            return Err(Reject::Link);
        }
        // A closed apex of valence 3 would be left with two triangles back to back. A pinned
        // apex has several fans, and the walk from its `out` may be in another one: refused.
        for apex in [a, b] {
            if apex != NONE && (self.vs[apex as usize].pinned || t.closed_fan_at_most(apex, 3)) {
                return Err(Reject::Link);
            }
        }
        Ok(())
    }

    /// The number of common neighbours of `u` and the other end of the edge (fans in `sc`),
    /// an error if one is neither apex `a` nor `b`; for fans with every twin (see
    /// [`Decimator::common_neighbours`] for any fans).
    fn common_neighbours_closed(
        &self,
        u: u32,
        a: u32,
        b: u32,
        sc: &mut Scratch,
    ) -> Result<usize, Reject> {
        let t = &self.t;
        let ring = &mut sc.ring;
        ring.clear();
        ring.extend(sc.fan_u.iter().map(|&g| t.target(g)));
        let mut common = 0;
        for &g in &sc.fan_v {
            let w = t.target(g);
            if w != u && ring.contains(&w) {
                if w != a && w != b {
                    return Err(Reject::Link);
                }
                common += 1;
            }
        }
        Ok(common)
    }

    /// [`Decimator::common_neighbours_closed`] for any fans: a neighbour may be a half-edge's
    /// target, the previous corner's vertex, or both.
    fn common_neighbours(&self, u: u32, a: u32, b: u32, sc: &mut Scratch) -> Result<usize, Reject> {
        let t = &self.t;
        // Neighbours of u (fans are a dozen long: a sorted list beats a vertex-sized mark array
        // and keeps the check free of shared state).
        let ring = &mut sc.ring;
        ring.clear();
        for &g in &sc.fan_u {
            ring.push(t.target(g));
            ring.push(t.vert[prev(g) as usize]);
        }
        ring.sort_unstable();
        ring.dedup();
        let mut common = 0;
        for &g in &sc.fan_v {
            for w in [t.target(g), t.vert[prev(g) as usize]] {
                if w != u
                    && let Ok(i) = ring.binary_search(&w)
                {
                    if w != a && w != b {
                        return Err(Reject::Link);
                    }
                    ring.remove(i);
                    common += 1;
                }
            }
        }
        Ok(common)
    }

    /// Builds the new triangles into `self.faces` and checks normal rotation, folds and quality.
    fn check_shape(&self, h: u32, p: Vec3, sc: &mut Scratch) -> Result<(), Reject> {
        let (t0, t1) = self.edge_faces(h);
        let p = p.as_dvec3();
        let Scratch {
            fan_u,
            fan_v,
            faces,
            ..
        } = sc;
        faces.clear();
        let mut min_new = f64::INFINITY;
        let mut result = Ok(());
        // A placement at an end's position (a fixed end, a crease, the bed, an endpoint chosen
        // over the optimum: 47 % of the checks on the 0.05 mm scales cube) leaves that end's
        // triangles as they are.
        let still_u = p.as_vec3() == self.pos[self.t.vert[h as usize] as usize];
        let still_v = p.as_vec3() == self.pos[self.t.target(h) as usize];
        let n_u = fan_u.len();
        for (i, &g) in fan_u.iter().chain(fan_v.iter()).enumerate() {
            let f = g / 3;
            if f == t0 || f == t1 {
                continue;
            }
            let moved = if i < n_u { !still_u } else { !still_v };
            let ids = [self.t.vert[next(g) as usize], self.t.vert[prev(g) as usize]];
            let [a, b, c] = self.corners_from(g);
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
                let [x, y, z] = self.corners_from(o);
                let n_nb = (y - x).cross(z - x);
                if n_nb.dot(n_new) < FOLD_COS * n_nb.length() * ln {
                    result = Err(Reject::Fold);
                    break;
                }
            }
            min_new = min_new.min(triangle_quality(p, b, c));
            faces.push(NewFace {
                t: f,
                p: [p, b, c],
                edges: [(b - p).as_vec3a(), (c - p).as_vec3a()],
                n: n_new / ln,
                moved,
                ids,
            });
        }
        // Two new faces across a spoke (the new vertex and a neighbour) must not fold onto each
        // other either: the test above sees only each face's outer edge. Without it a collapse
        // could close a textured ridge into a knife-edge fin (3 on the drive frame with `wood`,
        // session 14). Fans are a dozen faces: the pairs are found by their vertex ids.
        if result.is_ok() {
            'spokes: for f in faces.iter() {
                for g in faces.iter() {
                    if g.ids[0] == f.ids[1] && (f.moved || g.moved) && f.n.dot(g.n) < FOLD_COS {
                        result = Err(Reject::Fold);
                        break 'spokes;
                    }
                }
            }
        }
        // The old triangles' quality matters only for a poor new one (rarely): computed then.
        if result.is_ok()
            && min_new < self.s.min_quality
            && min_new < self.old_quality(fan_u.iter().chain(fan_v.iter()), t0, t1)
        {
            result = Err(Reject::Quality);
        }
        result
    }

    /// Lowest quality of the fan triangles `fan` other than `t0` and `t1`.
    fn old_quality<'f>(&self, fan: impl Iterator<Item = &'f u32>, t0: u32, t1: u32) -> f64 {
        fan.filter(|&&g| g / 3 != t0 && g / 3 != t1)
            .map(|&g| {
                let [a, b, c] = self.corners_from(g);
                triangle_quality(a, b, c)
            })
            .fold(f64::INFINITY, f64::min)
    }

    /// Reassigns the input samples of the replaced triangles to new triangles (a moved triangle
    /// keeps its own if they stay within the budget); every one must stay within the budget.
    fn check_input_samples(&self, h: u32, sc: &mut Scratch) -> Result<(), Reject> {
        let (t0, t1) = self.edge_faces(h);
        let Scratch {
            fan_u,
            fan_v,
            faces,
            pts,
            ..
        } = sc;
        pts.clear();
        let mut result = Ok(());
        'faces: for (i, &g) in fan_u.iter().chain(fan_v.iter()).enumerate() {
            let f = g / 3;
            if i >= fan_u.len() && (f == t0 || f == t1) {
                continue; // already visited from u's side
            }
            let own = faces.iter().position(|nf| nf.t == f);
            if own.is_some_and(|k| !faces[k].moved) {
                continue; // the triangle keeps its corners, its samples their bounds
            }
            let mut pt = self.head[f as usize];
            while pt != NONE {
                let sp = self.sample[pt as usize];
                let q = sp.p.as_dvec3();
                // Its own (moved) triangle keeps it if that is within the budget; otherwise the
                // first new triangle within the budget takes it (this collapse's answer is the
                // same as with the nearest, and looking no further saves the other distances;
                // a sample may so rest on a farther triangle, which later checks see).
                let mut best = (f64::INFINITY, 0u32);
                if let Some(k) = own {
                    let nf = &faces[k];
                    best = (nf.dist2(q), k as u32);
                }
                if best.0 > self.s.tol_in2 {
                    for (k, nf) in faces.iter().enumerate() {
                        // The plane distance bounds the triangle distance from below: a face
                        // whose plane is already farther than the best cannot win.
                        let dp = nf.n.dot(q - nf.p[0]);
                        if dp * dp >= best.0 {
                            continue;
                        }
                        let d2 = nf.dist2(q);
                        if d2 < best.0 {
                            best = (d2, k as u32);
                            if d2 <= self.s.tol_in2 {
                                break;
                            }
                        }
                    }
                }
                if best.0 > self.s.tol_in2 {
                    result = Err(Reject::TolIn);
                    break 'faces;
                }
                pts.push((pt, best.1, best.0 as f32));
                pt = sp.next;
            }
        }
        result
    }

    /// Locates the new vertex, every edge from it and samples inside every new triangle on the
    /// input; stores the input triangle near the new vertex in `sc.anchor`.
    ///
    /// Each edge from the new vertex is certified along its whole length, not only at its
    /// samples: the distance to one input triangle is convex along a segment, so a piece whose
    /// two ends are within the budget of the same input triangle is within it everywhere.
    /// Consecutive samples (spacing `Settings::sample_spacing`) that share no such triangle are
    /// split in halves, a few times at most; output edges bridging an input crease are where
    /// sampling alone misses the largest distances. Inside the triangles: the centroid, or on a
    /// careful pass a barycentric lattice.
    fn check_output_samples(
        &self,
        u: u32,
        v: u32,
        p: Vec3,
        sc: &mut Scratch,
    ) -> Result<(), Reject> {
        let p = p.as_dvec3();
        let tol2 = self.s.tol_out2;
        let (anchor, d2p) = self
            .surf
            .walk(self.anchor[v as usize], p, tol2)
            .or_else(|| self.surf.walk(self.anchor[u as usize], p, tol2))
            .ok_or(Reject::TolOut)?;
        let mut worst = d2p;
        let spacing = self.s.sample_spacing;
        // Each edge from the new vertex once (it borders two new triangles), with the input
        // triangle under its midpoint (where the walks to the centroids beside it start).
        // An edge of a triangle that keeps its corners is an edge of the output already,
        // certified by the collapse that made it (or an edge of the input).
        sc.spokes.clear();
        for nf in &sc.faces {
            for w in [nf.p[1], nf.p[2]] {
                match sc.spokes.iter_mut().find(|s| s.0 == w) {
                    Some(s) => s.2 &= nf.moved,
                    None => sc.spokes.push((w, anchor, nf.moved)),
                }
            }
        }
        for (w, mid, new) in sc.spokes.iter_mut() {
            if !*new {
                continue;
            }
            let w = *w;
            // The march certifies most edges at once; where it cannot, samples along the edge
            // with descents and splits may still find a certificate.
            if let Some((d2, t)) = self.surf.march_noting(anchor, d2p, p, w, tol2, 0.5) {
                worst = worst.max(d2);
                *mid = t;
                continue;
            }
            let k = (((w - p).length() / (SPOKE_STEP * spacing)).ceil() as u32).clamp(1, MAX_SPOKE);
            let mut at_a = Located {
                x: p,
                t: anchor,
                d2: d2p,
                nearest: false,
            };
            for j in 1..=k {
                let b = if j == k {
                    w
                } else {
                    p + (w - p) * (j as f64 / k as f64)
                };
                // The walk's first distance is also the certificate's first test.
                let ab2 = self.surf.dist2(at_a.t, b);
                let (tb, d2) = self
                    .surf
                    .walk_from(at_a.t, ab2, b, tol2)
                    .ok_or(Reject::TolOut)?;
                worst = worst.max(d2);
                let at_b = Located {
                    x: b,
                    t: tb,
                    d2,
                    nearest: false,
                };
                self.certify_segment(at_a, at_b, Some(ab2), tol2, SPLITS, &mut worst)?;
                at_a = at_b;
            }
        }
        for nf in sc.faces.iter().filter(|nf| nf.moved) {
            let [_, b, c] = nf.p;
            if !self.s.careful {
                // The centroid is nearer the middle of an edge from the new vertex than the
                // new vertex itself (0.29 against 0.58 edge lengths in an equilateral triangle).
                let start = sc
                    .spokes
                    .iter()
                    .find(|s| s.0 == b && s.2)
                    .or_else(|| sc.spokes.iter().find(|s| s.0 == c))
                    .map_or(anchor, |s| s.1);
                let (_, d2) = self
                    .surf
                    .walk(start, (p + b + c) / 3.0, tol2)
                    .ok_or(Reject::TolOut)?;
                worst = worst.max(d2);
                continue;
            }
            let longest = (b - p).length().max((c - p).length()).max((c - b).length());
            let k = ((longest / spacing).ceil() as u32).clamp(3, MAX_LATTICE);
            // Interior lattice points i·(b−p)/k + j·(c−p)/k, i, j ≥ 1, i + j < k. Each walk
            // starts where the previous sample's ended, a row's first where the previous row's
            // first ended: a lattice step away, so walks are short.
            let mut row = anchor;
            for i in 1..k {
                let mut at = row;
                for j in 1..(k - i) {
                    let s = p + (b - p) * (i as f64 / k as f64) + (c - p) * (j as f64 / k as f64);
                    let (t, d2) = self.surf.walk(at, s, tol2).ok_or(Reject::TolOut)?;
                    at = t;
                    if j == 1 {
                        row = t;
                    }
                    worst = worst.max(d2);
                }
            }
        }
        sc.anchor = anchor;
        sc.worst_out2 = worst;
        Ok(())
    }

    /// Certifies that the segment between two located points is within `sqrt(tol2)` of the
    /// input, splitting it in halves at most `splits` more times.
    ///
    /// The distance to one input triangle is convex along a segment, so on the segment it is
    /// at most the linear interpolation of its values at the ends; the distance to the input is
    /// at most the smaller of those two lines (one per end's triangle), whose largest value is
    /// at an end or where the lines cross (`two_line_bound`). When that fails with the
    /// triangles the walks stopped at (the first within the budget, often not the nearest),
    /// both ends descend to their nearest triangle and the test is repeated before splitting.
    fn certify_segment(
        &self,
        a: Located,
        b: Located,
        ab2: Option<f64>,
        tol2: f64,
        splits: u32,
        worst: &mut f64,
    ) -> Result<(), Reject> {
        if a.t == b.t || self.pair_covers(a, b, ab2, tol2) {
            return Ok(());
        }
        // An end already descended (by a split of the same piece) is at its local minimum.
        let (a2, b2) = (self.descended(a), self.descended(b));
        let ab2 = ab2.filter(|_| a2.t == a.t);
        let (a, b) = (a2, b2);
        if a.t == b.t || self.pair_covers(a, b, ab2, tol2) {
            return Ok(());
        }
        if splits == 0 {
            return Err(Reject::TolOut);
        }
        let m = (a.x + b.x) * 0.5;
        let am2 = self.surf.dist2(a.t, m);
        let (tm, d2) = self
            .surf
            .walk_from(a.t, am2, m, tol2)
            .ok_or(Reject::TolOut)?;
        *worst = worst.max(d2);
        let m = Located {
            x: m,
            t: tm,
            d2,
            nearest: false,
        };
        self.certify_segment(a, m, Some(am2), tol2, splits - 1, worst)?;
        self.certify_segment(m, b, None, tol2, splits - 1, worst)
    }

    /// `l` moved to its locally nearest input triangle.
    fn descended(&self, l: Located) -> Located {
        if l.nearest {
            return l;
        }
        let (t, d2) = self.surf.descend(l.t, l.x);
        Located {
            x: l.x,
            t,
            d2,
            nearest: true,
        }
    }

    /// Whether the triangles of the two ends together cover the segment between them (see
    /// [`Decimator::certify_segment`]).
    /// `ab2` is the squared distance from `b` to `a`'s triangle if already known.
    fn pair_covers(&self, a: Located, b: Located, ab2: Option<f64>, tol2: f64) -> bool {
        let ab2 = ab2.unwrap_or_else(|| self.surf.dist2(a.t, b.x));
        if ab2 <= tol2 {
            return true; // a's triangle alone covers the segment
        }
        let ba2 = self.surf.dist2(b.t, a.x);
        if ba2 <= tol2 {
            return true;
        }
        two_line_bound([a.d2.sqrt(), ab2.sqrt()], [ba2.sqrt(), b.d2.sqrt()]) <= tol2.sqrt()
    }

    fn pos_of(&self, v: u32) -> DVec3 {
        self.pos[v as usize].as_dvec3()
    }

    /// The corners of the triangle of half-edge `g`, from `g`'s own (`g`, `next(g)`,
    /// `prev(g)`). Written out rather than as an array `map`, which the code generator once
    /// left out of line in `check` after an unrelated change elsewhere in the crate (about
    /// 100 M more instructions on the 0.1 mm bench cube; docs/decimate.md, session 19).
    #[inline(always)]
    fn corners_from(&self, g: u32) -> [DVec3; 3] {
        let corner = |h: u32| self.pos_of(self.t.vert[h as usize]);
        [corner(g), corner(next(g)), corner(prev(g))]
    }

    /// The one or two triangles of the edge of `h` (`NONE` for the missing one).
    fn edge_faces(&self, h: u32) -> (u32, u32) {
        let ho = self.t.opp[h as usize];
        (h / 3, if ho != NONE { ho / 3 } else { NONE })
    }

    /// Applies the collapse of `h` to `p` checked into `sc` by [`Decimator::check`] (nothing
    /// in its region may have changed since); adds to `changed` the surviving vertex and every
    /// vertex whose feature class changed, whose edges must be ranked again.
    pub(super) fn apply(&mut self, h: u32, p: Vec3, sc: &Scratch, changed: &mut Vec<u32>) {
        // The samples of the removed and moved triangles were reassigned (into `sc.pts`); a
        // triangle that keeps its corners keeps its own.
        let (t0, t1) = self.edge_faces(h);
        for f in [t0, t1]
            .into_iter()
            .filter(|&f| f != NONE)
            .chain(sc.faces.iter().filter(|nf| nf.moved).map(|nf| nf.t))
        {
            self.head[f as usize] = NONE;
        }
        for &(pt, k, d2) in &sc.pts {
            let f = sc.faces[k as usize].t as usize;
            self.sample[pt as usize].next = self.head[f];
            self.head[f] = pt;
            self.sample[pt as usize].d2 = d2;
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
        // Without feature edges at either end (and closed fans) no class changes: the survivor
        // stays free and the apexes keep their feature edges and lines.
        let featureless = !self.t.open[u as usize]
            && !self.t.open[v as usize]
            && sc
                .fan_u
                .iter()
                .chain(&sc.fan_v)
                .all(|&g| !self.t.feature[g as usize]);
        self.t.collapse(h, &sc.fan_u);
        self.pos[v as usize] = p;
        if !featureless {
            // Merged edges may change the feature class of the survivor and the apexes, and the
            // survivor's move changes the turn of the feature lines at its feature neighbours.
            let mut fan = std::mem::take(&mut self.fan_w);
            let mut far = std::mem::take(&mut self.far_w);
            far.clear();
            self.t.fan(v, &mut fan);
            for &g in &fan {
                if self.t.feature[g as usize] {
                    far.push(self.t.target(g));
                }
                let inc = prev(g) as usize;
                if self.t.opp[inc] == NONE && self.t.feature[inc] {
                    far.push(self.t.vert[inc]);
                }
            }
            for w in [v, a, b].into_iter().chain(far.iter().copied()) {
                if w != NONE {
                    let class = self.classify(w, &mut fan);
                    // The placements planned for w's edges follow its class: a new class makes
                    // them stale (the survivor is stamped below anyway).
                    let sw = &mut self.vs[w as usize];
                    if class != sw.class && w != v {
                        self.stamp += 1;
                        sw.ver = self.stamp;
                        changed.push(w);
                    }
                    sw.class = class;
                }
            }
            self.fan_w = fan;
            self.far_w = far;
        }
        debug_assert!(
            !featureless
                || self.vs[v as usize].class == super::Class::Free
                || self.vs[v as usize].pinned
        );
        self.quad[v as usize] = self.quad[u as usize] + self.quad[v as usize];
        self.stamp += 1;
        self.vs[u as usize].ver = self.stamp;
        self.vs[v as usize].ver = self.stamp;
        self.anchor[v as usize] = sc.anchor;
        self.bound_out2 = self.bound_out2.max(sc.worst_out2);
        changed.push(v);
    }
}

impl NewFace {
    /// Squared distance from `q` to this triangle (relative `f32` kernel, as the walks use).
    #[inline]
    fn dist2(&self, q: DVec3) -> f64 {
        let [ab, ac] = self.edges;
        point_triangle_dist2_rel((q - self.p[0]).as_vec3a(), ab, ac) as f64
    }
}

/// A point located on the input: the input triangle found for it and the squared distance to
/// that triangle (an upper bound of the squared distance to the input).
#[derive(Clone, Copy)]
struct Located {
    x: DVec3,
    t: u32,
    d2: f64,
    /// Whether `t` is a local minimum of the distance (a greedy descent ended there).
    nearest: bool,
}

/// Largest value over `s ∈ [0, 1]` of the smaller of two lines, the first from `l0[0]` to
/// `l0[1]`, the second from `l1[0]` to `l1[1]`: at an end, or where they cross.
fn two_line_bound(l0: [f64; 2], l1: [f64; 2]) -> f64 {
    let at = |s: f64| {
        let a = l0[0] + (l0[1] - l0[0]) * s;
        let b = l1[0] + (l1[1] - l1[0]) * s;
        a.min(b)
    };
    let mut best = at(0.0).max(at(1.0));
    // Difference of the lines: (l0 − l1)(s) = d0 + (d1 − d0)·s.
    let (d0, d1) = (l0[0] - l1[0], l0[1] - l1[1]);
    if d0 * d1 < 0.0 {
        let s = d0 / (d0 - d1);
        // Guard the rounding of the crossing: evaluate both lines there and take the larger.
        let a = l0[0] + (l0[1] - l0[0]) * s;
        let b = l1[0] + (l1[1] - l1[0]) * s;
        best = best.max(a.max(b));
    }
    best
}

/// Per-thread working memory of one collapse check, and what its application needs.
#[derive(Default)]
pub(super) struct Scratch {
    pub fan_u: Vec<u32>,
    pub fan_v: Vec<u32>,
    ring: Vec<u32>,
    /// Far ends of the edges from the new vertex, each with the input triangle under its
    /// midpoint (the new vertex's where no march found one) and whether the edge is new (not
    /// an edge of a triangle that keeps its corners).
    spokes: Vec<(DVec3, u32, bool)>,
    /// The triangles the collapse would create.
    faces: Vec<NewFace>,
    /// Input samples of the replaced triangles: sample, index into `faces`, squared bound.
    pts: Vec<(u32, u32, f32)>,
    /// Input triangle near the new vertex.
    anchor: u32,
    /// Largest squared output → input bound of the check.
    worst_out2: f64,
}

#[cfg(test)]
mod tests {
    use super::two_line_bound;

    /// The closed form against a dense scan of `min` of the two lines.
    #[test]
    fn two_line_bound_matches_a_scan() {
        let cases = [
            ([0.0, 2.0], [2.0, 0.0], 1.0),
            ([0.1, 0.3], [0.5, 0.2], 0.26),
            ([0.4, 0.4], [0.1, 0.9], 0.4),
            ([0.0, 1.0], [0.5, 0.5], 0.5),
            ([0.2, 0.9], [0.9, 0.8], 0.8125),
        ];
        for (l0, l1, expected) in cases {
            let scan = (0..=10_000)
                .map(|i| i as f64 / 10_000.0)
                .map(|s| (l0[0] + (l0[1] - l0[0]) * s).min(l1[0] + (l1[1] - l1[0]) * s))
                .fold(f64::NEG_INFINITY, f64::max);
            let got = two_line_bound(l0, l1);
            assert!((got - expected).abs() < 1e-12, "{l0:?} {l1:?}: {got}");
            assert!(
                got >= scan - 1e-12 && got <= scan + 1e-3,
                "{got} vs scan {scan}"
            );
        }
    }
}

//! Point and ray queries on a single triangle, in `f64`.

use glam::DVec3;

/// Ray parameter of the intersection of `o + t·d` with triangle `abc` (Möller–Trumbore), if the
/// ray's line crosses the closed triangle and is not parallel to its plane.
#[inline]
pub(crate) fn ray_triangle(o: DVec3, d: DVec3, a: DVec3, b: DVec3, c: DVec3) -> Option<f64> {
    let (e1, e2) = (b - a, c - a);
    let pv = d.cross(e2);
    let det = e1.dot(pv);
    if det == 0.0 || !det.is_finite() {
        return None;
    }
    let inv = 1.0 / det;
    let tv = o - a;
    let u = tv.dot(pv) * inv;
    if !(0.0..=1.0).contains(&u) {
        return None;
    }
    let qv = tv.cross(e1);
    let v = d.dot(qv) * inv;
    if v < 0.0 || u + v > 1.0 {
        return None;
    }
    Some(e2.dot(qv) * inv)
}

/// Closest point to `p` on the closed segment `ab` and its parameter in `[0, 1]`.
#[inline]
fn closest_on_segment(p: DVec3, a: DVec3, b: DVec3) -> (DVec3, f64) {
    let ab = b - a;
    let l2 = ab.length_squared();
    if l2 == 0.0 {
        return (a, 0.0);
    }
    let t = ((p - a).dot(ab) / l2).clamp(0.0, 1.0);
    (a + ab * t, t)
}

/// Closest point to `p` on the closed triangle `abc`, with its barycentric coordinates
/// `[u, v, w]` (`point = u·a + v·b + w·c`). Ericson's Voronoi-region method ("Real-Time Collision
/// Detection", 5.1.5), in `f64`; a triangle whose smallest angle is under 0.57° ([`THIN_SIN2`])
/// takes the perpendicular's foot or its edges instead, degenerate (collinear) ones their edges.
pub fn closest_point_on_triangle(p: DVec3, a: DVec3, b: DVec3, c: DVec3) -> (DVec3, [f64; 3]) {
    let (ab, ac, ap) = (b - a, c - a, p - a);
    let n = ab.cross(ac);
    // `|n|²` over the squared lengths of the two longest edges: the squared sine of the
    // smallest angle, wherever it is (a needle is thin at the corner across its short edge,
    // not at `a`: the review of session 26 found 7.6 % errors on those).
    let [e0, e1, e2] = [
        ab.length_squared(),
        ac.length_squared(),
        (c - b).length_squared(),
    ];
    let longest_two = e0 * e1 * e2 / e0.min(e1).min(e2);
    if n.length_squared() < THIN_SIN2 * longest_two || !longest_two.is_finite() {
        return thin_closest(p, a, b, c);
    }
    let (d1, d2) = (ab.dot(ap), ac.dot(ap));
    if d1 <= 0.0 && d2 <= 0.0 {
        return (a, [1.0, 0.0, 0.0]);
    }
    let bp = p - b;
    let (d3, d4) = (ab.dot(bp), ac.dot(bp));
    if d3 >= 0.0 && d4 <= d3 {
        return (b, [0.0, 1.0, 0.0]);
    }
    let vc = d1 * d4 - d3 * d2;
    if vc <= 0.0 && d1 >= 0.0 && d3 <= 0.0 {
        let v = d1 / (d1 - d3);
        if v.is_finite() {
            return (a + ab * v, [1.0 - v, v, 0.0]);
        }
    }
    let cp = p - c;
    let (d5, d6) = (ab.dot(cp), ac.dot(cp));
    if d6 >= 0.0 && d5 <= d6 {
        return (c, [0.0, 0.0, 1.0]);
    }
    let vb = d5 * d2 - d1 * d6;
    if vb <= 0.0 && d2 >= 0.0 && d6 <= 0.0 {
        let w = d2 / (d2 - d6);
        if w.is_finite() {
            return (a + ac * w, [1.0 - w, 0.0, w]);
        }
    }
    let va = d3 * d6 - d5 * d4;
    if va <= 0.0 && (d4 - d3) >= 0.0 && (d5 - d6) >= 0.0 {
        let w = (d4 - d3) / ((d4 - d3) + (d5 - d6));
        if w.is_finite() {
            return (b + (c - b) * w, [0.0, 1.0 - w, w]);
        }
    }
    let denom = va + vb + vc;
    let (v, w) = (vb / denom, vc / denom);
    if denom > 0.0 && v.is_finite() && w.is_finite() {
        return (a + ab * v + ac * w, [1.0 - v - w, v, w]);
    }
    degenerate_closest(p, a, b, c)
}

/// Below this squared sine of its smallest angle, a triangle is thin enough for the Voronoi
/// regions' tests to fail: their terms (`d1·d4 − d3·d2` and the like) cancel to about
/// `sin²` of their size, and at `sin ≈ 1e-7` (a sliver 1e-5 of its length wide, rounded to
/// `f32` 60 mm off the origin) the method picked a corner 2.4e-4 mm away for a point 1e-7 mm
/// above the triangle (session 26, found by the decimate kernels' error test). The method's
/// errors grow as `ε / sin²` (its interior point slides along a needle): at `sin² = 1e-6` they
/// reached 126 ε of the triangle's size on needles; from `1e-4` (an angle of 0.57°) on, the
/// tests `distances_are_right_on_slivers` and `…_on_needles` see at most 13.6 and 2.4 ε. A
/// remeshed or decimated mesh has no such angle; CAD slivers do.
const THIN_SIN2: f64 = 1e-4;

/// [`closest_point_on_triangle`] of a thin triangle: the foot of the perpendicular when its
/// barycentric coordinates are all non-negative, else the nearest point of the three edges,
/// which is then the nearest point of the triangle. The normal is the cross product at the
/// corner across the longest edge, whose two edges are the shortest pair: `ab × ac` of two
/// nearly parallel long edges (a needle thin at `a`) cancels to `ε / sin` of its length and
/// tilts the plane (2.3 % too far for a point 1e-5 mm above a needle 1.9e-10 mm wide). Each
/// coordinate is the triple product of one edge with the point relative to its start.
fn thin_closest(p: DVec3, a: DVec3, b: DVec3, c: DVec3) -> (DVec3, [f64; 3]) {
    let (bc, ca, ab) = (c - b, a - c, b - a);
    let [lbc, lca, lab] = [bc, ca, ab].map(DVec3::length_squared);
    let (corner, n) = if lbc >= lca && lbc >= lab {
        (a, ab.cross(-ca))
    } else if lca >= lab {
        (b, bc.cross(-ab))
    } else {
        (c, ca.cross(-bc))
    };
    let nn = n.length_squared();
    if nn == 0.0 || !nn.is_finite() {
        return degenerate_closest(p, a, b, c);
    }
    let weights = [
        bc.cross(p - b).dot(n),
        ca.cross(p - c).dot(n),
        ab.cross(p - a).dot(n),
    ];
    if weights.iter().all(|&w| w >= 0.0) {
        let sum: f64 = weights.iter().sum();
        let foot = p - n * ((p - corner).dot(n) / nn);
        let bary = if sum > 0.0 {
            weights.map(|w| w / sum)
        } else {
            [1.0 / 3.0; 3]
        };
        return (foot, bary);
    }
    degenerate_closest(p, a, b, c)
}

/// Closest point on a zero-area triangle, or outside a thin one's interior: the best of its
/// three edges.
fn degenerate_closest(p: DVec3, a: DVec3, b: DVec3, c: DVec3) -> (DVec3, [f64; 3]) {
    let (qab, t) = closest_on_segment(p, a, b);
    let mut best = (qab, [1.0 - t, t, 0.0]);
    let (qbc, t) = closest_on_segment(p, b, c);
    if (qbc - p).length_squared() < (best.0 - p).length_squared() {
        best = (qbc, [0.0, 1.0 - t, t]);
    }
    let (qca, t) = closest_on_segment(p, c, a);
    if (qca - p).length_squared() < (best.0 - p).length_squared() {
        best = (qca, [t, 0.0, 1.0 - t]);
    }
    best
}

#[cfg(test)]
mod tests {
    use super::*;

    /// xorshift64: uniform `f64` in `[0, 1)` and vectors in the unit cube around 0.
    struct Rng(u64);

    impl Rng {
        fn f(&mut self) -> f64 {
            self.0 ^= self.0 << 13;
            self.0 ^= self.0 >> 7;
            self.0 ^= self.0 << 17;
            (self.0 >> 11) as f64 / (1u64 << 53) as f64
        }

        fn v(&mut self) -> DVec3 {
            DVec3::new(self.f() - 0.5, self.f() - 0.5, self.f() - 0.5)
        }

        /// A point of triangle `abc` with every barycentric coordinate at least 0.1.
        fn interior(&mut self, a: DVec3, b: DVec3, c: DVec3) -> DVec3 {
            let (x, y) = (0.1 + 0.8 * self.f(), 0.1 + 0.8 * self.f());
            let (x, y) = if x + y > 0.9 {
                (0.9 - y, 0.9 - x)
            } else {
                (x, y)
            };
            a + (b - a) * x + (c - a) * y
        }
    }

    /// Triangle `o, o + v, c(o, v)` rounded to `f32` as meshes store it, with its unit normal;
    /// `None` when the rounding collapsed it.
    fn rounded(a: DVec3, b: DVec3, c: DVec3) -> Option<([DVec3; 3], DVec3)> {
        let [a, b, c] = [a, b, c].map(|x| x.as_vec3().as_dvec3());
        let n = (b - a).cross(c - a);
        (n.length_squared() > 0.0).then(|| ([a, b, c], n.normalize()))
    }

    /// `|d − truth|` in units of `ε` of `scale`.
    fn error(d: f64, truth: f64, scale: f64) -> f64 {
        (d - truth).abs() / (f64::EPSILON * scale)
    }

    /// Distances to triangles of every shape, from wide to slivers whose width is 1e-9 of
    /// their length, 60 mm off the origin or at it, rounded to `f32` as meshes store them,
    /// against answers known by construction: a point `h` above an interior point (its
    /// distance is `h`), and a point `s` beyond an edge's interior in the plane and `h` above
    /// it (its distance is `√(s² + h²)`). Ericson's regions alone fail the slivers.
    #[test]
    fn distances_are_right_on_slivers() {
        let mut r = Rng(0x2545_f491_4f6c_dd1d);
        let mut worst = 0.0f64;
        for i in 0..60_000 {
            let aspect = 10f64.powi(-((i % 10) as i32));
            let o = r.v() * 2.0 * [0.0, 60.0][(i / 10) % 2];
            let (a, b) = (o, o + r.v());
            let c = a + (b - a) * (0.1 + 0.8 * r.f()) + r.v() * (b - a).length() * aspect;
            let Some(([a, b, c], n)) = rounded(a, b, c) else {
                continue;
            };
            let h = 10f64.powi(-((i / 20 % 7) as i32)) * if r.f() < 0.5 { -1.0 } else { 1.0 };
            let p = r.interior(a, b, c) + n * h;
            let d = (closest_point_on_triangle(p, a, b, c).0 - p).length();
            let scale = (b - a).length() + p.abs().max_element();
            worst = worst.max(error(d, h.abs(), scale));
            // Beyond the middle of edge ab, in the plane (away from c), then above.
            let mut out = n.cross((b - a).normalize());
            if out.dot(c - a) > 0.0 {
                out = -out;
            }
            let s = 10f64.powi(-((i / 7 % 6) as i32));
            let p = a + (b - a) * (0.3 + 0.4 * r.f()) + out * s + n * h;
            let d = (closest_point_on_triangle(p, a, b, c).0 - p).length();
            worst = worst.max(error(d, (s * s + h * h).sqrt(), scale));
        }
        // 13.6 with the thin path; Ericson's regions alone: 1.4e15 (a corner for a point on
        // the triangle).
        assert!(worst < 100.0, "off by {worst} ε of the size");
    }

    /// Needles: one edge 1 to 1e-9 of the others, so the triangle is thin at the corner across
    /// it only, with every rotation of the corners (the thin angle at `a`, `b` or `c`), a point
    /// `h` above an interior point (review of session 26: a criterion on the angle at `a`
    /// alone left the needles thin at `b` to the regions, 7.6 % off at 53 mm from the origin).
    #[test]
    fn distances_are_right_on_needles() {
        let mut r = Rng(0x9e37_79b9_7f4a_7c15);
        let mut worst = 0.0f64;
        for i in 0..60_000 {
            let aspect = 10f64.powi(-((i % 10) as i32));
            let o = r.v() * 2.0 * [0.0, 60.0][(i / 10) % 2];
            let (a, b) = (o, o + r.v());
            let c = a + r.v() * (b - a).length() * aspect;
            let Some(([a, b, c], n)) = rounded(a, b, c) else {
                continue;
            };
            let h = 10f64.powi(-((i / 20 % 10) as i32));
            let p = r.interior(a, b, c) + n * h;
            let scale = (b - a).length() + p.abs().max_element();
            for (x, y, z) in [(a, b, c), (b, c, a), (c, a, b)] {
                let d = (closest_point_on_triangle(p, x, y, z).0 - p).length();
                worst = worst.max(error(d, h, scale));
            }
        }
        // 2.4; with the angle at `a` alone 2e9, with a threshold of 1e-6 126.
        assert!(worst < 100.0, "off by {worst} ε of the size");
    }
}

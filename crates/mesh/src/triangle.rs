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
/// Detection", 5.1.5), in `f64`; degenerate (collinear) triangles fall back to their edges.
pub fn closest_point_on_triangle(p: DVec3, a: DVec3, b: DVec3, c: DVec3) -> (DVec3, [f64; 3]) {
    let (ab, ac, ap) = (b - a, c - a, p - a);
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

/// Closest point on a zero-area triangle: the best of its three edges.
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

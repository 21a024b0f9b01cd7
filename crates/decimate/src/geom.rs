//! Small geometric kernels: point–triangle distance and triangle quality.

use glam::{DVec3, Vec3A};

/// Squared distance from the point at `ap` (relative to the triangle's first corner) to the
/// triangle with edges `ab` and `ac` from that corner, in `f32` lanes: the Voronoi-region walk
/// of Ericson, *Real-Time Collision Detection* §5.1.5 (the closest point is a vertex, a point on
/// an edge or the projection into the interior; degenerate triangles fall into the vertex and
/// edge regions, so the result is always finite). Relative to the corner, the operands are a few
/// edge lengths long, so `f32` keeps about 1e-7 of the distance: far below any tolerance.
#[inline(always)]
pub fn point_triangle_dist2_rel(ap: Vec3A, ab: Vec3A, ac: Vec3A) -> f32 {
    let d1 = ab.dot(ap);
    let d2 = ac.dot(ap);
    if d1 <= 0.0 && d2 <= 0.0 {
        return ap.length_squared();
    }
    let bp = ap - ab;
    let d3 = ab.dot(bp);
    let d4 = ac.dot(bp);
    if d3 >= 0.0 && d4 <= d3 {
        return bp.length_squared();
    }
    let vc = d1 * d4 - d3 * d2;
    if vc <= 0.0 && d1 >= 0.0 && d3 <= 0.0 {
        let v = d1 / (d1 - d3);
        return (ap - ab * v).length_squared();
    }
    let cp = ap - ac;
    let d5 = ab.dot(cp);
    let d6 = ac.dot(cp);
    if d6 >= 0.0 && d5 <= d6 {
        return cp.length_squared();
    }
    let vb = d5 * d2 - d1 * d6;
    if vb <= 0.0 && d2 >= 0.0 && d6 <= 0.0 {
        let w = d2 / (d2 - d6);
        return (ap - ac * w).length_squared();
    }
    let va = d3 * d6 - d5 * d4;
    if va <= 0.0 && (d4 - d3) >= 0.0 && (d5 - d6) >= 0.0 {
        let w = (d4 - d3) / ((d4 - d3) + (d5 - d6));
        return (bp - (ac - ab) * w).length_squared();
    }
    let denom = 1.0 / (va + vb + vc);
    let v = vb * denom;
    let w = vc * denom;
    (ap - ab * v - ac * w).length_squared()
}

/// Shape quality `4√3·area / Σ edge²`: 1 for an equilateral triangle, 0 for a degenerate one.
#[inline]
pub fn triangle_quality(a: DVec3, b: DVec3, c: DVec3) -> f64 {
    let n = (b - a).cross(c - a);
    let s = (b - a).length_squared() + (c - b).length_squared() + (a - c).length_squared();
    if s <= 0.0 {
        return 0.0;
    }
    2.0 * 3f64.sqrt() * n.length() / s
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Reference in `f64` by another route: the plane distance when the projection falls inside
    /// (barycentric signs), else the nearest of the three edges as segments.
    fn point_triangle_dist2(p: DVec3, a: DVec3, b: DVec3, c: DVec3) -> f64 {
        let n = (b - a).cross(c - a);
        let inside = [(a, b), (b, c), (c, a)]
            .iter()
            .all(|&(x, y)| (y - x).cross(p - x).dot(n) >= 0.0);
        if inside && n.length_squared() > 0.0 {
            let h = (p - a).dot(n);
            return h * h / n.length_squared();
        }
        [(a, b), (b, c), (c, a)]
            .iter()
            .map(|&(x, y)| {
                let d = y - x;
                let t = if d.length_squared() > 0.0 {
                    ((p - x).dot(d) / d.length_squared()).clamp(0.0, 1.0)
                } else {
                    0.0
                };
                (p - (x + d * t)).length_squared()
            })
            .fold(f64::INFINITY, f64::min)
    }

    /// Brute force: minimum over a dense barycentric grid.
    fn brute(p: DVec3, a: DVec3, b: DVec3, c: DVec3) -> f64 {
        let n = 200;
        let mut best = f64::INFINITY;
        for i in 0..=n {
            for j in 0..=(n - i) {
                let (u, v) = (i as f64 / n as f64, j as f64 / n as f64);
                let q = a + (b - a) * u + (c - a) * v;
                best = best.min((p - q).length_squared());
            }
        }
        best
    }

    #[test]
    fn matches_brute_force_in_every_region() {
        let (a, b, c) = (
            DVec3::ZERO,
            DVec3::new(2.0, 0.0, 0.0),
            DVec3::new(0.5, 1.5, 0.0),
        );
        let mut seed = 12345u64;
        let mut rnd = || {
            seed = seed
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((seed >> 11) as f64 / (1u64 << 53) as f64) * 6.0 - 3.0
        };
        for _ in 0..300 {
            let p = DVec3::new(rnd(), rnd(), rnd() * 0.5);
            let exact = point_triangle_dist2(p, a, b, c).sqrt();
            let approx = brute(p, a, b, c).sqrt();
            // The grid overestimates by at most half its spacing times the edge length.
            assert!(
                exact <= approx + 1e-12 && approx - exact < 0.02,
                "{p}: {exact} vs {approx}"
            );
        }
    }

    /// The relative `f32` form agrees with the `f64` one to `f32` precision, here on a small
    /// triangle far from the origin (as on a part 100 mm across).
    #[test]
    fn relative_f32_form_matches_f64() {
        let o = DVec3::new(100.0, -80.0, 40.0);
        let (a, b, c) = (
            o,
            o + DVec3::new(0.2, 0.0, 0.01),
            o + DVec3::new(0.05, 0.15, -0.02),
        );
        let mut seed = 777u64;
        let mut rnd = || {
            seed = seed
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((seed >> 11) as f64 / (1u64 << 53) as f64) * 0.6 - 0.3
        };
        for _ in 0..1000 {
            let p = o + DVec3::new(rnd(), rnd(), rnd() * 0.1);
            let exact = point_triangle_dist2(p, a, b, c).sqrt();
            let rel = point_triangle_dist2_rel(
                (p - a).as_vec3a(),
                (b - a).as_vec3a(),
                (c - a).as_vec3a(),
            ) as f64;
            assert!(
                (rel.sqrt() - exact).abs() <= 1e-7 * (1.0 + exact),
                "{p}: {rel} vs {exact}"
            );
        }
    }

    #[test]
    fn quality_of_equilateral_and_needle() {
        let q = triangle_quality(
            DVec3::ZERO,
            DVec3::X,
            DVec3::new(0.5, 3f64.sqrt() / 2.0, 0.0),
        );
        assert!((q - 1.0).abs() < 1e-12);
        assert!(triangle_quality(DVec3::ZERO, DVec3::X, DVec3::new(0.5, 1e-4, 0.0)) < 1e-3);
        assert_eq!(triangle_quality(DVec3::ZERO, DVec3::ZERO, DVec3::ZERO), 0.0);
    }
}

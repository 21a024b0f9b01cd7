//! Exact geometric predicates on `f32` positions.
//!
//! Every `f32` is exactly representable as an `f64`, and the adaptive predicates of the `robust`
//! crate (Shewchuk's) are exact for `f64` inputs, so the signs returned here are the true signs
//! for the stored mesh coordinates: no tolerance, no misclassification of tiny-but-valid
//! triangles, no false "coplanar".

use glam::Vec3;
use robust::{Coord, Coord3D};

#[inline(always)]
fn c3(p: Vec3) -> Coord3D<f64> {
    Coord3D {
        x: p.x as f64,
        y: p.y as f64,
        z: p.z as f64,
    }
}

/// Sign (-1, 0, +1) of the orientation of `d` relative to the plane through `a`, `b`, `c`:
/// `+1` when `d` is on the side the right-hand normal `(b - a) × (c - a)` points to, `0` when
/// the four points are coplanar (exact).
///
/// Three stages: a floating-point filter with Shewchuk's error bound (almost every call), an
/// exact integer evaluation when the coordinate differences fit (the common exactly-coplanar
/// case of flat regions), and `robust`'s adaptive exact predicate otherwise.
#[inline]
pub fn orient3d(a: Vec3, b: Vec3, c: Vec3, d: Vec3) -> i8 {
    let [ad, bd, cd] = [a, b, c].map(|p| {
        [
            p.x as f64 - d.x as f64,
            p.y as f64 - d.y as f64,
            p.z as f64 - d.z as f64,
        ]
    });
    let bc = bd[0] * cd[1] - cd[0] * bd[1];
    let ca = cd[0] * ad[1] - ad[0] * cd[1];
    let ab = ad[0] * bd[1] - bd[0] * ad[1];
    let det = ad[2] * bc + bd[2] * ca + cd[2] * ab;
    let permanent = ((bd[0] * cd[1]).abs() + (cd[0] * bd[1]).abs()) * ad[2].abs()
        + ((cd[0] * ad[1]).abs() + (ad[0] * cd[1]).abs()) * bd[2].abs()
        + ((ad[0] * bd[1]).abs() + (bd[0] * ad[1]).abs()) * cd[2].abs();
    // Shewchuk's O3DERRBOUND_A, slightly rounded up.
    let bound = 7.000_000_000_000_01e0 * f64::EPSILON / 2.0 * permanent;
    // `det` follows robust's (left-handed) sign convention: positive = below.
    let s = if det > bound {
        1
    } else if -det > bound {
        -1
    } else {
        exact_orient3d(a, b, c, d)
    };
    -s
}

/// Exact sign in robust's convention, integer path first.
#[cold]
fn exact_orient3d(a: Vec3, b: Vec3, c: Vec3, d: Vec3) -> i8 {
    // Differences of f32 values are exact in f64 unless their exponents are far apart.
    let mut diffs = [0f64; 9];
    let mut exact = true;
    for (k, p) in [a, b, c].iter().enumerate() {
        for ax in 0..3 {
            let (x, y) = (p[ax] as f64, d[ax] as f64);
            let v = x - y;
            exact &= two_diff_tail(x, y, v) == 0.0;
            diffs[3 * k + ax] = v;
        }
    }
    if exact && let Some(k) = to_integers::<9>(&diffs, 41) {
        let [ax, ay, az, bx, by, bz, cx, cy, cz] = k.map(|v| v as i128);
        let det = az * (bx * cy - cx * by) + bz * (cx * ay - ax * cy) + cz * (ax * by - bx * ay);
        return det.signum() as i8;
    }
    sign(robust::orient3d(c3(a), c3(b), c3(c), c3(d)))
}

/// The rounding error of `x - y` given `v = fl(x - y)` (Knuth's two-difference tail).
#[inline(always)]
fn two_diff_tail(x: f64, y: f64, v: f64) -> f64 {
    let bvirt = x - v;
    let avirt = v + bvirt;
    let bround = bvirt - y;
    let around = x - avirt;
    around + bround
}

/// Scales exact `f64` values by a common power of two into integers of at most `bits` bits, or
/// `None` if their span of significant bits is wider.
#[inline]
fn to_integers<const N: usize>(v: &[f64; N], bits: i32) -> Option<[i64; N]> {
    let (mut lo, mut hi) = (i32::MAX, i32::MIN);
    for &x in v {
        if x == 0.0 {
            continue;
        }
        let b = x.to_bits();
        let e = ((b >> 52) & 0x7ff) as i32;
        if e == 0 {
            return None; // subnormal: cannot come from f32 differences, be safe
        }
        let m = (b & ((1u64 << 52) - 1)) | (1u64 << 52);
        lo = lo.min(e - 1075 + m.trailing_zeros() as i32);
        hi = hi.max(e - 1075 + 52);
    }
    if lo == i32::MAX {
        return Some([0; N]);
    }
    if hi - lo + 1 > bits {
        return None;
    }
    // Multiplying by 2^-lo is exact (a power of two, result below 2^bits).
    let biased = 1023 - lo;
    if !(1..=2046).contains(&biased) {
        return None;
    }
    let scale = f64::from_bits((biased as u64) << 52);
    Some(v.map(|x| (x * scale) as i64))
}

/// A coordinate plane to project coplanar geometry onto: the two kept axes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Projection {
    /// The first kept axis (0 = x, 1 = y, 2 = z).
    pub u: usize,
    /// The second kept axis.
    pub v: usize,
}

impl Projection {
    /// The three coordinate planes, dropping z, x and y in turn.
    pub const ALL: [Projection; 3] = [
        Projection { u: 0, v: 1 },
        Projection { u: 1, v: 2 },
        Projection { u: 2, v: 0 },
    ];

    /// Index of this projection in [`Projection::ALL`] (for compact storage).
    pub fn index(self) -> u8 {
        match self.u {
            0 => 0,
            1 => 1,
            _ => 2,
        }
    }

    #[inline(always)]
    fn project(self, p: Vec3) -> Coord<f64> {
        Coord {
            x: p[self.u] as f64,
            y: p[self.v] as f64,
        }
    }

    /// Exact sign of the 2D orientation of the projected points (+1 counter-clockwise).
    #[inline]
    pub fn orient2d(self, a: Vec3, b: Vec3, c: Vec3) -> i8 {
        let (u, v) = (self.u, self.v);
        let (acx, bcx) = (a[u] as f64 - c[u] as f64, b[u] as f64 - c[u] as f64);
        let (acy, bcy) = (a[v] as f64 - c[v] as f64, b[v] as f64 - c[v] as f64);
        let (l, r) = (acx * bcy, acy * bcx);
        let det = l - r;
        // Shewchuk's CCWERRBOUND_A, slightly rounded up.
        let bound = 3.000_000_000_000_01e0 * f64::EPSILON / 2.0 * (l.abs() + r.abs());
        if det > bound {
            1
        } else if -det > bound {
            -1
        } else {
            self.exact_orient2d(a, b, c)
        }
    }

    #[cold]
    fn exact_orient2d(self, a: Vec3, b: Vec3, c: Vec3) -> i8 {
        let (u, v) = (self.u, self.v);
        let pairs = [(a[u], c[u]), (b[u], c[u]), (a[v], c[v]), (b[v], c[v])];
        let d = pairs.map(|(x, y)| x as f64 - y as f64);
        let exact = pairs
            .iter()
            .zip(&d)
            .all(|(&(x, y), &r)| two_diff_tail(x as f64, y as f64, r) == 0.0);
        if exact && let Some([acx, bcx, acy, bcy]) = to_integers::<4>(&d, 62) {
            let det = acx as i128 * bcy as i128 - acy as i128 * bcx as i128;
            return det.signum() as i8;
        }
        sign(robust::orient2d(
            self.project(a),
            self.project(b),
            self.project(c),
        ))
    }
}

#[inline(always)]
fn sign(v: f64) -> i8 {
    if v > 0.0 {
        1
    } else if v < 0.0 {
        -1
    } else {
        0
    }
}

/// The coordinate plane on which triangle `abc` projects with the largest (approximate) area;
/// `None` exactly when the corners are collinear (or coincide), i.e. the triangle has zero area.
///
/// The projection of a plane onto a coordinate plane it is not perpendicular to is an affine
/// bijection, so 2D orientation signs there equal the in-plane signs (up to one global sign).
pub fn projection_of(a: Vec3, b: Vec3, c: Vec3) -> Option<Projection> {
    // Fast path: the dominant component of the float normal, if it is certainly non-zero.
    if let Some(p) = dominant_projection(a, b, c) {
        return Some(p);
    }
    let mut best: Option<(f64, Projection)> = None;
    for (u, v) in [(0, 1), (1, 2), (2, 0)] {
        let p = Projection { u, v };
        let d = robust::orient2d(p.project(a), p.project(b), p.project(c));
        if d != 0.0 && best.is_none_or(|(m, _)| d.abs() > m) {
            best = Some((d.abs(), p));
        }
    }
    best.map(|(_, p)| p)
}

/// Whether the three points are collinear (including coincident), exactly: the triangle they
/// span has zero area in exact arithmetic.
#[inline]
pub fn collinear(a: Vec3, b: Vec3, c: Vec3) -> bool {
    // Collinear in 3D iff all three coordinate projections are collinear. The fast path (the
    // first projection with a clearly non-zero determinant) settles almost every triangle.
    dominant_projection(a, b, c).is_none()
        && [(0, 1), (1, 2), (2, 0)]
            .into_iter()
            .all(|(u, v)| Projection { u, v }.orient2d(a, b, c) == 0)
}

/// The projection dropping the largest component of the float normal, when the filter proves
/// that component non-zero.
#[inline]
fn dominant_projection(a: Vec3, b: Vec3, c: Vec3) -> Option<Projection> {
    let (ab, ac) = (b.as_dvec3() - a.as_dvec3(), c.as_dvec3() - a.as_dvec3());
    // Normal components are the 2D determinants of the projections onto yz, zx, xy.
    let terms = [
        (ab.y * ac.z, ab.z * ac.y),
        (ab.z * ac.x, ab.x * ac.z),
        (ab.x * ac.y, ab.y * ac.x),
    ];
    let mut best: Option<(f64, usize)> = None;
    for (k, (l, r)) in terms.into_iter().enumerate() {
        let det = (l - r).abs();
        // The differences ab, ac are rounded too: a generous bound (8 ulps of the permanent).
        if det > 8.0 * f64::EPSILON * (l.abs() + r.abs()) && best.is_none_or(|(m, _)| det > m) {
            best = Some((det, k));
        }
    }
    best.map(|(_, k)| match k {
        0 => Projection { u: 1, v: 2 },
        1 => Projection { u: 2, v: 0 },
        _ => Projection { u: 0, v: 1 },
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn orientation_follows_right_hand_normal() {
        let (a, b, c) = (Vec3::ZERO, Vec3::X, Vec3::Y);
        assert_eq!(orient3d(a, b, c, Vec3::Z), 1);
        assert_eq!(orient3d(a, b, c, -Vec3::Z), -1);
        assert_eq!(orient3d(a, b, c, Vec3::new(3.0, 7.0, 0.0)), 0);
    }

    #[test]
    fn integer_path_agrees_with_robust() {
        // Exactly coplanar and nearly coplanar configurations with awkward coordinates, compared
        // with robust's adaptive predicate directly.
        let mut x = 0x1234_5678u32;
        let mut rnd = || {
            x ^= x << 13;
            x ^= x >> 17;
            x ^= x << 5;
            (x % 2001) as f32 / 100.0 - 10.0
        };
        for i in 0..20000u32 {
            let (a, b) = (Vec3::new(rnd(), rnd(), 0.0), Vec3::new(rnd(), rnd(), 0.0));
            let c = Vec3::new(rnd(), rnd(), 0.0);
            // d in the plane z = 0, or nudged by one ulp, or collinear-ish in 2D.
            let d = match i % 3 {
                0 => Vec3::new(rnd(), rnd(), 0.0),
                1 => Vec3::new(rnd(), rnd(), f32::from_bits(1 + i % 5)),
                _ => (a + b) * 0.5,
            };
            let r = robust::orient3d(c3(a), c3(b), c3(c), c3(d));
            assert_eq!(orient3d(a, b, c, d), -sign(r), "{a} {b} {c} {d}");
            let p = Projection { u: 0, v: 1 };
            let r2 = robust::orient2d(p.project(a), p.project(b), p.project(d));
            assert_eq!(p.orient2d(a, b, d), sign(r2));
            // Rotated into a general plane, the predicates still agree with robust.
            let rot = |v: Vec3| Vec3::new(v.x + v.y * 0.5, v.y - v.z, v.z + v.x * 0.25);
            let r = robust::orient3d(c3(rot(a)), c3(rot(b)), c3(rot(c)), c3(rot(d)));
            assert_eq!(orient3d(rot(a), rot(b), rot(c), rot(d)), -sign(r));
        }
    }

    #[test]
    fn tiny_triangles_are_not_collinear() {
        // A valid triangle of 1e-6 mm size far from the origin: float area tests call it zero.
        let a = Vec3::new(1000.0, 1000.0, 1000.0);
        let e = f32::EPSILON * 1024.0; // one ulp at 1000
        let b = a + Vec3::new(e, 0.0, 0.0);
        let c = a + Vec3::new(0.0, e, 0.0);
        assert!(!collinear(a, b, c));
        assert!(projection_of(a, b, c).is_some());
        // Exactly collinear points with awkward coordinates.
        let d = Vec3::new(0.1, 0.2, 0.3);
        assert!(collinear(d, d * 2.0, d * 4.0));
        assert!(collinear(d, d, a));
        assert!(projection_of(d, d * 2.0, d * 4.0).is_none());
    }
}

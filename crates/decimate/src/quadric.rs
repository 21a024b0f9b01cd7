//! Garland–Heckbert error quadrics in `f64`.
//!
//! A quadric is the symmetric 4×4 matrix `Q = Σ w·[n; d][n; d]ᵀ` of weighted planes `n·x + d = 0`;
//! `Q(x) = [x; 1]ᵀ Q [x; 1]` is the weighted sum of squared distances of `x` to those planes.
//! Garland & Heckbert, "Surface simplification using quadric error metrics", SIGGRAPH 1997.

use glam::{DMat3, DVec3};

/// The ten distinct coefficients of a symmetric 4×4 quadric.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Quadric {
    // Upper triangle of A (3×3), b (3), c: Q(x) = xᵀAx + 2bᵀx + c.
    a00: f64,
    a01: f64,
    a02: f64,
    a11: f64,
    a12: f64,
    a22: f64,
    b0: f64,
    b1: f64,
    b2: f64,
    c: f64,
    /// Sum of the weights of the face planes (the area they stand for), not of constraints.
    area: f64,
}

impl Quadric {
    /// The quadric of the plane through `p` with unit normal `n`, weighted by `w`.
    pub fn plane(n: DVec3, p: DVec3, w: f64) -> Quadric {
        let d = -n.dot(p);
        Quadric {
            a00: w * n.x * n.x,
            a01: w * n.x * n.y,
            a02: w * n.x * n.z,
            a11: w * n.y * n.y,
            a12: w * n.y * n.z,
            a22: w * n.z * n.z,
            b0: w * n.x * d,
            b1: w * n.y * d,
            b2: w * n.z * d,
            c: w * d * d,
            area: 0.0,
        }
    }

    /// [`Quadric::plane`] of a face of `area` mm², which also counts towards [`Quadric::area`].
    pub fn face(n: DVec3, p: DVec3, area: f64) -> Quadric {
        Quadric {
            area,
            ..Quadric::plane(n, p, area)
        }
    }

    /// Area of the faces summed into the quadric (mm²).
    pub fn area(&self) -> f64 {
        self.area
    }

    /// Weighted squared distance sum at `x` (clamped at 0 against rounding).
    #[inline]
    pub fn eval(&self, x: DVec3) -> f64 {
        let ax = DVec3::new(
            self.a00 * x.x + self.a01 * x.y + self.a02 * x.z,
            self.a01 * x.x + self.a11 * x.y + self.a12 * x.z,
            self.a02 * x.x + self.a12 * x.y + self.a22 * x.z,
        );
        (x.dot(ax) + 2.0 * (self.b0 * x.x + self.b1 * x.y + self.b2 * x.z) + self.c).max(0.0)
    }

    /// The minimiser of the quadric, if `A` is well conditioned.
    ///
    /// `A` is a sum of plane normal outer products: on a flat or cylindrical patch it is (near)
    /// singular, and its minimiser runs off along the flat directions. The pivot test on the
    /// smallest relative eigen-direction is approximated by `det(A) / trace(A)³`, which is scale
    /// free; below `1e-6` the caller falls back to endpoints or the midpoint.
    pub fn optimum(&self) -> Option<DVec3> {
        let a = DMat3::from_cols(
            DVec3::new(self.a00, self.a01, self.a02),
            DVec3::new(self.a01, self.a11, self.a12),
            DVec3::new(self.a02, self.a12, self.a22),
        );
        let tr = self.a00 + self.a11 + self.a22;
        if tr <= 0.0 {
            return None;
        }
        let det = a.determinant();
        if det <= 1e-6 * tr * tr * tr {
            return None;
        }
        let x = a.inverse() * -DVec3::new(self.b0, self.b1, self.b2);
        x.is_finite().then_some(x)
    }
}

impl std::ops::Add for Quadric {
    type Output = Quadric;
    #[inline]
    fn add(self, o: Quadric) -> Quadric {
        Quadric {
            a00: self.a00 + o.a00,
            a01: self.a01 + o.a01,
            a02: self.a02 + o.a02,
            a11: self.a11 + o.a11,
            a12: self.a12 + o.a12,
            a22: self.a22 + o.a22,
            b0: self.b0 + o.b0,
            b1: self.b1 + o.b1,
            b2: self.b2 + o.b2,
            c: self.c + o.c,
            area: self.area + o.area,
        }
    }
}

impl std::ops::AddAssign for Quadric {
    #[inline]
    fn add_assign(&mut self, o: Quadric) {
        *self = *self + o;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn plane_quadric_is_squared_distance() {
        let n = DVec3::new(1.0, 2.0, 2.0) / 3.0;
        let q = Quadric::plane(n, DVec3::new(1.0, 0.0, 0.0), 2.0);
        let x = DVec3::new(3.0, -1.0, 4.0);
        let d = n.dot(x - DVec3::X);
        assert!((q.eval(x) - 2.0 * d * d).abs() < 1e-12);
    }

    #[test]
    fn corner_of_three_planes_is_the_optimum_and_a_flat_patch_has_none() {
        let p = DVec3::new(1.0, 2.0, 3.0);
        let q = Quadric::plane(DVec3::X, p, 1.0)
            + Quadric::plane(DVec3::Y, p, 1.0)
            + Quadric::plane(DVec3::Z, p, 1.0);
        assert!((q.optimum().unwrap() - p).length() < 1e-12);
        let flat = Quadric::plane(DVec3::Z, p, 1.0) + Quadric::plane(DVec3::Z, p + DVec3::X, 3.0);
        assert!(flat.optimum().is_none());
    }
}

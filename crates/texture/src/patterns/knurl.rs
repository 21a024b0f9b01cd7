//! `knurl`: diamond knurling from two crossed families of V-grooves.
//!
//! **Interpretation**: two families of parallel planar grooves; family `±` has plane normal
//! `n± = (−sin(±θ), cos(±θ), 0)` in the texture frame, i.e. the grooves run at `±θ` (`angle`) to
//! the frame's X axis and are parallel to its Z axis. With `g(u) = max(0, 1 − 2·|u/P − round(u/P)|)`
//! (a triangle wave of period `P` = `pitch`, 1 on a groove's centre line, 0 half-way between),
//! `d = −h·max(g(q·n₊), g(q·n₋))`: the deeper groove wins, leaving pyramids (diamonds) between the
//! crossings. Faces perpendicular to the frame's Z show diamonds; faces parallel to it show the
//! grooves as lines, so align the frame with the knurled face.

use glam::{DVec3, Vec3};
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};
use solidtex_mesh::params::{InvalidParam, Validate, check_positive, check_range};

use crate::HeightField;
use crate::frame::{Frame, FrameXform};

/// Parameters of `knurl`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct KnurlParams {
    /// Groove pitch `P` (mm): distance between neighbouring grooves of one family. Required.
    #[schemars(extend("exclusiveMinimum" = 0), range(max = 1000))]
    pub pitch: f64,
    /// Groove depth `h` (mm), positive. Required.
    #[schemars(extend("exclusiveMinimum" = 0), range(max = 100))]
    pub depth: f64,
    /// Angle `θ` (degrees, 1–89) of each family to the frame's X axis. Default 30 (the
    /// common 30° diamond knurl).
    #[serde(default = "default_angle")]
    #[schemars(range(min = 1, max = 89))]
    pub angle: f64,
    /// Texture frame. Default: world axes.
    #[serde(default)]
    pub frame: Option<Frame>,
}

fn default_angle() -> f64 {
    30.0
}

impl Validate for KnurlParams {
    fn validate(&self) -> Result<(), InvalidParam> {
        check_positive("pitch", self.pitch, 1000.0, "mm")?;
        check_positive("depth", self.depth, 100.0, "mm")?;
        check_range("angle", self.angle, 1.0, 89.0, "degrees")
    }
}

impl KnurlParams {
    /// Compiles the evaluator.
    pub fn build(&self) -> Knurl {
        let t = self.angle.to_radians();
        Knurl {
            p: self.pitch,
            h: self.depth,
            normals: [
                DVec3::new(-t.sin(), t.cos(), 0.0),
                DVec3::new(t.sin(), t.cos(), 0.0),
            ],
            frame: FrameXform::new(self.frame.as_ref()),
        }
    }
}

/// Compiled `knurl` evaluator.
#[derive(Debug, Clone)]
pub struct Knurl {
    p: f64,
    h: f64,
    normals: [DVec3; 2],
    frame: FrameXform,
}

impl Knurl {
    #[inline]
    fn groove(&self, u: f64) -> f64 {
        let t = u / self.p;
        (1.0 - 2.0 * (t - t.round()).abs()).max(0.0)
    }

    /// `d` at a point in frame coordinates.
    #[inline]
    pub fn height_local(&self, q: DVec3) -> f64 {
        let g = self
            .groove(q.dot(self.normals[0]))
            .max(self.groove(q.dot(self.normals[1])));
        -self.h * g
    }
}

impl HeightField for Knurl {
    fn height(&self, p: Vec3) -> f32 {
        self.height_local(self.frame.apply(p.as_dvec3())) as f32
    }
    fn max_abs_height(&self) -> f32 {
        self.h as f32
    }
    fn smallest_feature(&self) -> f32 {
        (0.5 * self.p) as f32
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hand_computed() {
        let f = KnurlParams {
            pitch: 1.0,
            depth: 0.2,
            angle: 45.0,
            frame: None,
        }
        .build();
        // The origin lies on a groove of both families.
        assert_eq!(f.height_local(DVec3::ZERO), -0.2);
        // With θ = 45°, n± = (∓1, 1, 0)/√2. Point (0, √2/2, 0): u± = 0.5 → half-way between
        // grooves of both families: a diamond's apex, d = 0.
        let apex = DVec3::new(0.0, 0.5 * 2f64.sqrt(), 0.0);
        assert!(f.height_local(apex).abs() < 1e-12);
        // Along family +'s groove line (direction (1, 1, 0)/√2) d stays −h.
        for k in 0..20 {
            let q = DVec3::new(1.0, 1.0, 0.0) * (k as f64 * 0.37) + DVec3::Z * 3.0;
            assert!((f.height_local(q) + 0.2).abs() < 1e-12);
        }
        // Quarter pitch from a groove of family − only (u₋ = 0.25, u₊ = 0.5 − …): compute both.
        let q = DVec3::new(0.25, 0.25, 0.0) * 2f64.sqrt() * 0.5;
        let um = q.dot(DVec3::new(1.0, 1.0, 0.0) / 2f64.sqrt());
        let up = q.dot(DVec3::new(-1.0, 1.0, 0.0) / 2f64.sqrt());
        let g = |u: f64| (1.0 - 2.0 * (u - u.round()).abs()).max(0.0);
        assert!((f.height_local(q) + 0.2 * g(um).max(g(up))).abs() < 1e-12);
    }

    #[test]
    fn periodic_along_both_families() {
        let f = KnurlParams {
            pitch: 0.8,
            depth: 0.2,
            angle: 30.0,
            frame: None,
        }
        .build();
        // Translating by P along n₊ and by P along n₋ shifts each u by a multiple of P only if
        // the other family is unchanged: use the lattice vectors P/sin(2θ)·(cos θ, ±sin θ, 0).
        let t = 30f64.to_radians();
        let l = 0.8 / (2.0 * t).sin();
        let a = DVec3::new(t.cos(), t.sin(), 0.0) * l;
        let b = DVec3::new(t.cos(), -t.sin(), 0.0) * l;
        for k in 0..500 {
            let q = DVec3::new(k as f64 * 0.0191, (k as f64).sin(), 0.1);
            assert!((f.height_local(q) - f.height_local(q + a)).abs() < 1e-9);
            assert!((f.height_local(q) - f.height_local(q + b * 2.0)).abs() < 1e-9);
        }
    }
}

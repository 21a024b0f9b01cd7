//! `marble`: marble veins (study: 4 mm spacing, 0.5 mm deep, moderate turbulence).
//!
//! **Interpretation**: parallel planar veins, a wave in one rotated coordinate whose phase is
//! perturbed by turbulence. With the vein normal `n = (cos p·cos y, cos p·sin y, sin p)` (pitch
//! `p`, yaw `y`), `u = q·n + τ·S·T_k(q/S)`; the distance to the nearest vein centre is
//! `e = |u − S·round(u/S)|` and `d = −h·(1 + cos(2πe/w))/2` for `e < w/2`, else 0: smooth veins
//! of full width `w`.

use glam::{DVec3, Vec3};
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};
use solidtex_mesh::params::{InvalidParam, Validate, check_positive, check_range};

use crate::HeightField;
use crate::frame::{Frame, FrameXform};
use crate::noise::turbulence;

/// Parameters of `marble`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct MarbleParams {
    /// Vein spacing `S` (mm). Required.
    #[schemars(extend("exclusiveMinimum" = 0), range(max = 1000))]
    pub spacing: f64,
    /// Vein depth `h` (mm), positive. Required.
    #[schemars(extend("exclusiveMinimum" = 0), range(max = 100))]
    pub depth: f64,
    /// Vein width `w` (mm), at most `spacing`. Default `spacing / 4`.
    #[serde(default)]
    #[schemars(extend("exclusiveMinimum" = 0), range(max = 1000))]
    pub width: Option<f64>,
    /// Turbulence `τ ∈ [0, 2]`: phase perturbation of amplitude `τ·S`. Default 0.5.
    #[serde(default = "default_turbulence")]
    #[schemars(range(min = 0, max = 2))]
    pub turbulence: f64,
    /// Octaves `k` of the turbulence `T_k`, 1–8. Default 4.
    #[serde(default = "default_octaves")]
    #[schemars(range(min = 1, max = 8))]
    pub octaves: u32,
    /// Pitch (degrees): tilt of the vein normal out of the XY plane. Default 0.
    #[serde(default)]
    #[schemars(range(min = -360, max = 360))]
    pub pitch: f64,
    /// Yaw (degrees): turn of the vein normal about Z from X. Default 0.
    #[serde(default)]
    #[schemars(range(min = -360, max = 360))]
    pub yaw: f64,
    /// Seed of the turbulence. Default 0.
    #[serde(default)]
    pub seed: u64,
    /// Texture frame. Default: world axes.
    #[serde(default)]
    pub frame: Option<Frame>,
}

fn default_turbulence() -> f64 {
    0.5
}
/// The turbulence's octaves when none are given.
pub const DEFAULT_OCTAVES: u32 = 4;

fn default_octaves() -> u32 {
    DEFAULT_OCTAVES
}

impl Validate for MarbleParams {
    fn validate(&self) -> Result<(), InvalidParam> {
        check_positive("spacing", self.spacing, 1000.0, "mm")?;
        check_positive("depth", self.depth, 100.0, "mm")?;
        if let Some(w) = self.width {
            check_positive("width", w, self.spacing, "mm (at most the spacing)")?;
        }
        check_range("turbulence", self.turbulence, 0.0, 2.0, "")?;
        check_range("octaves", self.octaves as f64, 1.0, 8.0, "")?;
        check_range("pitch", self.pitch, -360.0, 360.0, "degrees")?;
        check_range("yaw", self.yaw, -360.0, 360.0, "degrees")
    }
}

impl MarbleParams {
    /// Compiles the evaluator.
    pub fn build(&self) -> Marble {
        let (p, y) = (self.pitch.to_radians(), self.yaw.to_radians());
        Marble {
            s: self.spacing,
            h: self.depth,
            w: self.width.unwrap_or(0.25 * self.spacing),
            tau: self.turbulence,
            octaves: self.octaves,
            normal: DVec3::new(p.cos() * y.cos(), p.cos() * y.sin(), p.sin()),
            seed: self.seed,
            frame: FrameXform::new(self.frame.as_ref()),
        }
    }
}

/// Compiled `marble` evaluator.
#[derive(Debug, Clone)]
pub struct Marble {
    s: f64,
    h: f64,
    w: f64,
    tau: f64,
    octaves: u32,
    normal: DVec3,
    seed: u64,
    frame: FrameXform,
}

impl Marble {
    /// `d` at a point in frame coordinates.
    #[inline]
    pub fn height_local(&self, q: DVec3) -> f64 {
        let mut u = q.dot(self.normal);
        if self.tau > 0.0 {
            let n = q / self.s;
            u += self.tau * self.s * turbulence([n.x, n.y, n.z], self.octaves, self.seed);
        }
        let e = (u - self.s * (u / self.s).round()).abs();
        if e >= 0.5 * self.w {
            return 0.0;
        }
        -self.h * 0.5 * (1.0 + (std::f64::consts::TAU * e / self.w).cos())
    }
}

impl HeightField for Marble {
    fn height(&self, p: Vec3) -> f32 {
        self.height_local(self.frame.apply(p.as_dvec3())) as f32
    }
    fn max_abs_height(&self) -> f32 {
        self.h as f32
    }
    fn smallest_feature(&self) -> f32 {
        self.w.min(self.s - self.w).max(0.5 * self.w) as f32
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn marble(tau: f64, pitch: f64, yaw: f64) -> Marble {
        MarbleParams {
            spacing: 4.0,
            depth: 0.5,
            width: None,
            turbulence: tau,
            octaves: 4,
            pitch,
            yaw,
            seed: 1,
            frame: None,
        }
        .build()
    }

    #[test]
    fn hand_computed_without_turbulence() {
        let f = marble(0.0, 0.0, 0.0); // veins at x = 4k, width 1
        assert_eq!(f.height_local(DVec3::new(8.0, 3.0, -2.0)), -0.5);
        assert!((f.height_local(DVec3::new(4.25, 0.0, 0.0)) + 0.25).abs() < 1e-12);
        assert_eq!(f.height_local(DVec3::new(2.0, 5.0, 1.0)), 0.0);
        // Yaw 90°: veins at y = 4k.
        let g = marble(0.0, 0.0, 90.0);
        assert!((g.height_local(DVec3::new(1.3, 4.0, 0.0)) + 0.5).abs() < 1e-12);
        // Pitch 90°: veins at z = 4k.
        let g = marble(0.0, 90.0, 0.0);
        assert!((g.height_local(DVec3::new(1.3, 2.2, -4.0)) + 0.5).abs() < 1e-12);
    }

    #[test]
    fn periodic_without_turbulence_and_bounded_with() {
        let f = marble(0.0, 20.0, 30.0);
        let per = f.normal * 4.0;
        let t = marble(0.8, 20.0, 30.0);
        for k in 0..1000 {
            let q = DVec3::new(k as f64 * 0.021, (k as f64).cos(), 0.3);
            assert!((f.height_local(q) - f.height_local(q + per * 3.0)).abs() < 1e-9);
            let d = t.height_local(q);
            assert!((-0.5..=0.0).contains(&d));
        }
    }
}

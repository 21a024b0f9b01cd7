//! `wood`: wood grain, concentric trapezoidal grooves around the texture frame's Z axis.
//!
//! `d = −h·f(r, w, s)`, `r = √(x² + y²)`, where `f` is a trapezoidal wave of period `s`: with
//! `t = r mod s`, `f = 1` for `|t − s/2| ≤ w/2 − φ`, falling linearly to 0 at `|t − s/2| = w/2`
//! (**Interpretation**: the grooves are centred half a period out, non-zero on intervals of length
//! `w`, with flanks of width `φ` = `flank`, default `w/4`). Before evaluation the point goes
//! through, in this order (the method's):
//! 1. rotation `rot(X, α)·rot(Y, β)·rot(Z, γ)`, then translation by `(δ, δ, δ)`;
//! 2. scaling of X by `1 + ρ/2`;
//! 3. translation by `τ·s·(T₁(q/s + πx), T₁(q/s + πy), T₁(q/s + πz))` (**Interpretation**: `T₁`
//!    is value noise on a lattice of one groove spacing; `πx, πy, πz` are three fixed offsets).

use glam::{DMat3, DVec3, Vec3};
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};
use solidtex_mesh::params::{InvalidParam, Validate, check_positive, check_range};

use crate::HeightField;
use crate::frame::{Frame, FrameXform, rotation_xyz};
use crate::noise::value_noise;

/// The three offset vectors of the turbulence, in noise-lattice units (far apart so the three
/// components are uncorrelated).
const OFFSETS: [[f64; 3]; 3] = [[31.416, 0.0, 0.0], [0.0, 27.183, 0.0], [0.0, 0.0, 14.142]];

/// Parameters of `wood`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct WoodParams {
    /// Groove width `w` (mm), at most `spacing`. Required.
    #[schemars(extend("exclusiveMinimum" = 0), range(max = 1000))]
    pub width: f64,
    /// Groove depth `h` (mm), positive. Required.
    #[schemars(extend("exclusiveMinimum" = 0), range(max = 100))]
    pub depth: f64,
    /// Ring spacing `s` (mm): period of the wave in `r`. Required.
    #[schemars(extend("exclusiveMinimum" = 0), range(max = 1000))]
    pub spacing: f64,
    /// Rotation `[α, β, γ]` (degrees), `rot(X, α)·rot(Y, β)·rot(Z, γ)`; the study uses
    /// `[0°, 90°]`. Default `[0, 0, 0]`.
    #[serde(default)]
    #[schemars(inner(range(min = -360, max = 360)))]
    pub rotation: [f64; 3],
    /// Translation `δ` (mm) along each axis after the rotation; study range `[0, 5s]`. Default 0.
    #[serde(default)]
    #[schemars(range(min = -100000, max = 100000))]
    pub offset: f64,
    /// Anisotropy `ρ ∈ [0, 1]`: X is scaled by `1 + ρ/2`. Default 0.
    #[serde(default)]
    #[schemars(range(min = 0, max = 1))]
    pub anisotropy: f64,
    /// Turbulence `τ ∈ [0, 1]`: noise translation of amplitude `τ·s`. Default 0.
    #[serde(default)]
    #[schemars(range(min = 0, max = 1))]
    pub turbulence: f64,
    /// Flank width `φ` (mm) of the trapezoid, `0 < φ ≤ w/2`. Default `w/4`.
    #[serde(default)]
    #[schemars(extend("exclusiveMinimum" = 0), range(max = 500))]
    pub flank: Option<f64>,
    /// Seed of the turbulence. Default 0.
    #[serde(default)]
    pub seed: u64,
    /// Texture frame, applied before everything else. Default: world axes.
    #[serde(default)]
    pub frame: Option<Frame>,
}

impl Validate for WoodParams {
    fn validate(&self) -> Result<(), InvalidParam> {
        check_positive("spacing", self.spacing, 1000.0, "mm")?;
        check_positive(
            "width",
            self.width,
            self.spacing,
            "mm (at most the spacing)",
        )?;
        check_positive("depth", self.depth, 100.0, "mm")?;
        for a in 0..3 {
            check_range(
                &format!("rotation[{a}]"),
                self.rotation[a],
                -360.0,
                360.0,
                "degrees",
            )?;
        }
        check_range("offset", self.offset, -1e5, 1e5, "mm")?;
        check_range("anisotropy", self.anisotropy, 0.0, 1.0, "")?;
        check_range("turbulence", self.turbulence, 0.0, 1.0, "")?;
        if let Some(f) = self.flank {
            check_positive("flank", f, 0.5 * self.width, "mm (at most half the width)")?;
        }
        Ok(())
    }
}

impl WoodParams {
    /// Compiles the evaluator.
    pub fn build(&self) -> Wood {
        Wood {
            w: self.width,
            h: self.depth,
            s: self.spacing,
            rot: rotation_xyz(self.rotation),
            delta: self.offset,
            stretch: 1.0 + 0.5 * self.anisotropy,
            tau: self.turbulence,
            flank: self.flank.unwrap_or(0.25 * self.width),
            seed: self.seed,
            frame: FrameXform::new(self.frame.as_ref()),
        }
    }
}

/// Compiled `wood` evaluator.
#[derive(Debug, Clone)]
pub struct Wood {
    w: f64,
    h: f64,
    s: f64,
    rot: DMat3,
    delta: f64,
    stretch: f64,
    tau: f64,
    flank: f64,
    seed: u64,
    frame: FrameXform,
}

impl Wood {
    /// The trapezoidal wave `f(r, w, s) ∈ [0, 1]`.
    #[inline]
    pub fn wave(&self, r: f64) -> f64 {
        let t = r.rem_euclid(self.s);
        let u = (t - 0.5 * self.s).abs();
        ((0.5 * self.w - u) / self.flank).clamp(0.0, 1.0)
    }

    /// The method's point transform (steps 1–3) in frame coordinates.
    #[inline]
    pub fn transform(&self, q: DVec3) -> DVec3 {
        let mut q = self.rot * q + DVec3::splat(self.delta);
        q.x *= self.stretch;
        if self.tau > 0.0 {
            let n = q / self.s;
            let t = |o: [f64; 3]| value_noise([n.x + o[0], n.y + o[1], n.z + o[2]], self.seed);
            q += DVec3::new(t(OFFSETS[0]), t(OFFSETS[1]), t(OFFSETS[2])) * (self.tau * self.s);
        }
        q
    }

    /// `d` at a point in frame coordinates.
    #[inline]
    pub fn height_local(&self, q: DVec3) -> f64 {
        let q = self.transform(q);
        -self.h * self.wave((q.x * q.x + q.y * q.y).sqrt())
    }
}

impl HeightField for Wood {
    fn height(&self, p: Vec3) -> f32 {
        self.height_local(self.frame.apply(p.as_dvec3())) as f32
    }
    fn max_abs_height(&self) -> f32 {
        self.h as f32
    }
    fn smallest_feature(&self) -> f32 {
        let ridge = self.s - self.w;
        let mut s = if ridge > 0.0 {
            self.w.min(ridge)
        } else {
            self.w
        };
        // A flank narrower than its default (a quarter of the width) counts as a quarter of a
        // feature: edges longer than it are warned about (the flanks print as vertex steps),
        // over 16× it refused, as a narrow rim of `dots` is (audit20 F5: a 0.0001 mm flank, a
        // cliff, passed in silence). The default and wider flanks change nothing.
        s = s.min(4.0 * self.flank);
        (s / self.stretch) as f32
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_narrow_flank_counts_as_a_quarter_of_a_feature() {
        let with_flank = |flank: Option<f64>| {
            WoodParams {
                flank,
                ..plain(1.5, 4.0)
            }
            .build()
            .smallest_feature()
        };
        // The default flank (w/4) and wider ones leave the groove width.
        assert_eq!(with_flank(None), 1.5);
        assert_eq!(with_flank(Some(0.5)), 1.5);
        // A cliff of a flank is a feature the mesh must resolve.
        assert_eq!(with_flank(Some(0.1)), 0.4);
        assert_eq!(with_flank(Some(0.0001)), 0.0004);
    }

    fn plain(w: f64, s: f64) -> WoodParams {
        WoodParams {
            width: w,
            depth: 0.3,
            spacing: s,
            rotation: [0.0; 3],
            offset: 0.0,
            anisotropy: 0.0,
            turbulence: 0.0,
            flank: None,
            seed: 0,
            frame: None,
        }
    }

    #[test]
    fn without_rotation_depends_only_on_r_and_takes_0_and_minus_h() {
        let f = plain(1.0, 2.0).build(); // groove centred at r = 1 (mod 2), flank 0.25
        for (r, e) in [
            (0.0, 0.0),
            (1.0, -0.3),
            (3.0, -0.3),
            (0.4, 0.0),
            (0.75, -0.3),
            (0.625, -0.15),
            (1.4, -0.12),
        ] {
            for k in 0..16 {
                let phi = k as f64 * 0.4;
                for z in [-3.0, 0.0, 7.5] {
                    let q = DVec3::new(r * phi.cos(), r * phi.sin(), z);
                    assert!(
                        (f.height_local(q) - e).abs() < 1e-12,
                        "r {r} phi {phi} z {z}"
                    );
                }
            }
        }
        // Plateaus: a large share of samples take exactly 0 or exactly −h.
        let (mut zero, mut full, n) = (0, 0, 10000);
        for k in 0..n {
            let d = f.height_local(DVec3::new(k as f64 * 0.001, 0.0, 0.0));
            zero += (d == 0.0) as usize;
            full += (d == -0.3) as usize;
        }
        assert!(zero > n / 3 && full > n / 5, "{zero} {full}");
    }

    #[test]
    fn transform_order_is_rotate_translate_stretch() {
        let mut p = plain(1.0, 2.0);
        p.rotation = [0.0, 0.0, 90.0];
        p.offset = 1.0;
        p.anisotropy = 1.0;
        let f = p.build();
        // rot(Z, 90°)·(1, 0, 0) = (0, 1, 0); + (1, 1, 1) = (1, 2, 1); x · 1.5 = (1.5, 2, 1).
        let q = f.transform(DVec3::X);
        assert!((q - DVec3::new(1.5, 2.0, 1.0)).length() < 1e-12, "{q}");
    }

    #[test]
    fn turbulence_moves_points_by_at_most_tau_s() {
        let mut p = plain(1.0, 2.0);
        p.turbulence = 0.5;
        let f = p.build();
        let g = plain(1.0, 2.0).build();
        let mut moved = 0.0f64;
        for k in 0..2000 {
            let q = DVec3::new(k as f64 * 0.01, 1.0, -2.0);
            let m = (f.transform(q) - g.transform(q)).abs().max_element();
            assert!(m <= 0.5 * 2.0 + 1e-12);
            moved = moved.max(m);
        }
        assert!(moved > 0.2);
    }

    #[test]
    fn periodic_in_r() {
        let f = plain(0.8, 1.5).build();
        for k in 0..500 {
            let r = k as f64 * 0.0137;
            assert!((f.wave(r) - f.wave(r + 4.5)).abs() < 1e-9);
        }
    }
}

//! `dots`: regular raised (or sunk) round dots on a close-packed lattice (study: Ø 4 mm, 0.5 mm).
//!
//! Sites on the close-packed lattice of nearest-neighbour distance `spacing` (see
//! [`crate::lattice`]); each dot is a solid of revolution of radius `a = diameter/2` around its
//! site, evaluated at the 3-D distance `r` to the nearest site:
//! - `cap`: for `|H| ≤ a` a spherical cap of base radius `a` and height `|H|`:
//!   `d = sign(H)·(√(R² − r²) − (R − |H|))`, `R = (a² + H²)/(2|H|)`, for `r < a`; for `|H| > a`
//!   the half-spheroid `d = H·√(1 − r²/a²)` (semi-axes `a`, `a`, `|H|`). A spherical cap taller
//!   than its base radius is more than half a ball: it overhangs its base circle, so no height
//!   over the surface describes it, and its upper half alone would end in a step of
//!   `2(|H| − R)` at the rim. The spheroid is the hemisphere at `|H| = a`, so the profile is
//!   continuous in `r` and in `H`, and the caps of `|H| ≤ a` are as before;
//! - `flat`: `d = H` for `r ≤ a − rim`, a half-cosine rim down to 0 at `r = a`;
//! - `d = 0` outside.
//!
//! **Interpretation**: as a solid texture the dots are balls, so a surface through a layer of
//! sites shows full-size dots and a surface between layers smaller ones; `frame.origin` puts a
//! layer on the face that matters (layers are `√3/2 · spacing` apart in frame Z and Y).

use glam::{DVec3, Vec3};
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};
use solidtex_mesh::params::{InvalidParam, Validate, check_positive, check_range};

use crate::HeightField;
use crate::frame::{Frame, FrameXform};
use crate::lattice::nearest_close_packed;

/// Dot profile.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum DotProfile {
    /// Spherical cap (default).
    #[default]
    Cap,
    /// Flat top with a rounded (half-cosine) rim.
    Flat,
}

/// Parameters of `dots`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct DotsParams {
    /// Dot diameter (mm). Required.
    #[schemars(extend("exclusiveMinimum" = 0), range(max = 1000))]
    pub diameter: f64,
    /// Dot height (mm); negative sinks the dots. Required, non-zero.
    #[schemars(range(min = -100, max = 100), extend("not" = {"const": 0}))]
    pub height: f64,
    /// Centre distance of neighbouring dots (mm), close-packed; at least `diameter`. Required.
    #[schemars(extend("exclusiveMinimum" = 0), range(max = 2000))]
    pub spacing: f64,
    /// `"cap"` (default) or `"flat"`.
    #[serde(default)]
    pub profile: DotProfile,
    /// Rim width of the `flat` profile (mm). Default `min(|height|, diameter/4)`.
    #[serde(default)]
    #[schemars(extend("exclusiveMinimum" = 0), range(max = 500))]
    pub rim: Option<f64>,
    /// Texture frame. Default: world axes.
    #[serde(default)]
    pub frame: Option<Frame>,
}

impl Validate for DotsParams {
    fn validate(&self) -> Result<(), InvalidParam> {
        check_positive("diameter", self.diameter, 1000.0, "mm")?;
        check_range("height", self.height, -100.0, 100.0, "mm")?;
        if self.height == 0.0 {
            return Err(InvalidParam::new("height", "must not be 0"));
        }
        check_range(
            "spacing",
            self.spacing,
            self.diameter,
            2000.0,
            "mm (at least the diameter)",
        )?;
        if let Some(rim) = self.rim {
            check_positive("rim", rim, 0.5 * self.diameter, "mm (at most the radius)")?;
        }
        Ok(())
    }
}

impl DotsParams {
    /// Compiles the evaluator.
    pub fn build(&self) -> Dots {
        let a = 0.5 * self.diameter;
        let hh = self.height.abs();
        Dots {
            a,
            h: self.height,
            spacing: self.spacing,
            profile: self.profile,
            rim: self.rim.unwrap_or(hh.min(0.5 * a)),
            sphere: (a * a + hh * hh) / (2.0 * hh),
            spheroid: hh > a,
            frame: FrameXform::new(self.frame.as_ref()),
        }
    }
}

/// Compiled `dots` evaluator.
#[derive(Debug, Clone)]
pub struct Dots {
    a: f64,
    h: f64,
    spacing: f64,
    profile: DotProfile,
    rim: f64,
    /// Radius of the cap's sphere.
    sphere: f64,
    /// `|H| > a`: the `cap` profile is the half-spheroid (see the module documentation).
    spheroid: bool,
    frame: FrameXform,
}

impl Dots {
    /// `d` at a point in frame coordinates.
    #[inline]
    pub fn height_local(&self, q: DVec3) -> f64 {
        let (r2, _) = nearest_close_packed(q, self.spacing);
        if r2 >= self.a * self.a {
            return 0.0;
        }
        let hh = self.h.abs();
        let unsigned = match self.profile {
            DotProfile::Cap if self.spheroid => hh * (1.0 - r2 / (self.a * self.a)).max(0.0).sqrt(),
            DotProfile::Cap => {
                ((self.sphere * self.sphere - r2).sqrt() - (self.sphere - hh)).max(0.0)
            }
            DotProfile::Flat => {
                let r = r2.sqrt();
                let inner = self.a - self.rim;
                if r <= inner {
                    hh
                } else {
                    0.5 * hh * (1.0 + (std::f64::consts::PI * (r - inner) / self.rim).cos())
                }
            }
        };
        unsigned.copysign(self.h)
    }
}

impl HeightField for Dots {
    fn height(&self, p: Vec3) -> f32 {
        self.height_local(self.frame.apply(p.as_dvec3())) as f32
    }
    fn max_abs_height(&self) -> f32 {
        self.h.abs() as f32
    }
    fn smallest_feature(&self) -> f32 {
        let gap = self.spacing - 2.0 * self.a;
        let mut s = self.a;
        if gap > 0.0 {
            s = s.min(gap);
        }
        if self.profile == DotProfile::Flat {
            s = s.min(self.rim);
        }
        s as f32
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn dots(profile: DotProfile, h: f64) -> Dots {
        DotsParams {
            diameter: 4.0,
            height: h,
            spacing: 5.0,
            profile,
            rim: None,
            frame: None,
        }
        .build()
    }

    #[test]
    fn cap_hand_computed() {
        let f = dots(DotProfile::Cap, 0.5);
        assert!((f.height_local(DVec3::ZERO) - 0.5).abs() < 1e-12);
        // Sphere radius R = (4 + 0.25)/1 = 4.25; at r = 1: √(4.25² − 1) − 3.75.
        let e = (4.25f64 * 4.25 - 1.0).sqrt() - 3.75;
        assert!((f.height_local(DVec3::new(1.0, 0.0, 0.0)) - e).abs() < 1e-12);
        assert!(f.height_local(DVec3::new(1.999_999, 0.0, 0.0)).abs() < 1e-5);
        assert_eq!(f.height_local(DVec3::new(2.5, 0.0, 0.0)), 0.0);
        // Neighbour site in the next row: (2.5, 5·√3/2, 0).
        let n = DVec3::new(2.5, 2.5 * 3f64.sqrt(), 0.0);
        assert!((f.height_local(n) - 0.5).abs() < 1e-12);
        // Negative height sinks.
        assert!(
            (dots(DotProfile::Cap, -0.5).height_local(DVec3::new(1.0, 0.0, 0.0)) + e).abs() < 1e-12
        );
    }

    /// audit17 E6: the `cap` profile reaches 0 at the rim for heights below, at and above the
    /// radius `a` = 2 (the old formula stepped by `2(|H| − R)` there for `|H| > a`: 0.9 mm at
    /// 2.5), and falls monotonically from the centre. Along a radius, sampled every `δ`, no
    /// step exceeds the hemisphere's last one, `max(|H|, a)·√(2δ/a)`: the profile is concave
    /// in `r`, so its largest step is the one onto the rim.
    #[test]
    fn cap_is_continuous_and_monotone() {
        let a = 2.0;
        for h in [0.5, 1.9, 2.0, 2.001, 2.5, 3.0, 40.0, -2.5, -0.5] {
            let f = dots(DotProfile::Cap, h);
            let d = |r: f64| f.height_local(DVec3::new(r, 0.0, 0.0));
            assert!((d(0.0) - h).abs() < 1e-12, "{h}");
            // Towards the rim: |d(a − ε)| → 0, at least as fast as the hemisphere's.
            // (Below ε = 1e-9 the rounding of `a − ε` and `R² − r²` shows in the 4th digit.)
            for eps in [1e-3, 1e-6, 1e-9] {
                let bound = h.abs().max(a) * (2.0 * eps / a).sqrt() * (1.0 + 1e-4);
                assert!(
                    d(a - eps).abs() <= bound,
                    "{h}: d({}) = {}",
                    a - eps,
                    d(a - eps)
                );
            }
            let delta = 1e-4;
            let step_bound = h.abs().max(a) * (2.0 * delta / a).sqrt() * (1.0 + 1e-6);
            let mut last = d(0.0);
            for i in 1..=(1.2 * a / delta) as usize {
                let r = i as f64 * delta;
                let v = d(r);
                assert!(
                    v.abs() <= last.abs() && v * h >= 0.0,
                    "{h}: not monotone at {r}"
                );
                assert!(
                    (v - last).abs() <= step_bound,
                    "{h}: step {} at {r}",
                    v - last
                );
                if r >= a {
                    assert_eq!(v, 0.0, "{h}: {r}");
                }
                last = v;
            }
        }
        // Up to |H| = a the spherical cap as before: at H = a it is the hemisphere, and so is
        // the spheroid (continuous in H).
        let hemi = |r: f64| (a * a - r * r).sqrt();
        for r in [0.3, 1.0, 1.7, 1.99] {
            let q = DVec3::new(r, 0.0, 0.0);
            assert!((dots(DotProfile::Cap, 2.0).height_local(q) - hemi(r)).abs() < 1e-12);
            assert!((dots(DotProfile::Cap, 2.0 + 1e-9).height_local(q) - hemi(r)).abs() < 1e-8);
            // Above the radius: the spheroid of semi-axes a and H.
            let e = 2.5 * (1.0 - r * r / (a * a)).sqrt();
            assert!((dots(DotProfile::Cap, 2.5).height_local(q) - e).abs() < 1e-12);
        }
    }

    #[test]
    fn flat_hand_computed() {
        let f = dots(DotProfile::Flat, 0.5); // rim = min(0.5, 1.0) = 0.5
        assert_eq!(f.height_local(DVec3::new(1.4, 0.0, 0.0)), 0.5);
        assert!((f.height_local(DVec3::new(1.75, 0.0, 0.0)) - 0.25).abs() < 1e-12);
        assert!(f.height_local(DVec3::new(0.0, 0.0, 1.9999)).abs() < 1e-6);
        assert_eq!(f.height_local(DVec3::new(0.0, 0.0, 2.1)), 0.0);
    }

    #[test]
    fn periodic() {
        let f = dots(DotProfile::Cap, 0.5);
        let per = DVec3::new(2.5, 2.5 * 3f64.sqrt(), 0.0);
        for n in 0..300 {
            let q = DVec3::new(n as f64 * 0.031, (n as f64).sin(), 0.2);
            assert!((f.height_local(q) - f.height_local(q + per * 2.0)).abs() < 1e-9);
            assert!((f.height_local(q) - f.height_local(q + DVec3::X * 15.0)).abs() < 1e-9);
        }
    }
}

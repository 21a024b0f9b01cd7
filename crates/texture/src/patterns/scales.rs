//! `scales`: fish/reptile scales (the study's point-location texture).
//!
//! Sites on the close-packed lattice of cell `2s × √3s × √3s` (see [`crate::lattice`]), sphere
//! radius `a = s`. With `r` the distance to the nearest site:
//! `d = h·(√(1 − r²/a²) − 1/2)` for `r ≤ a`, `−h/2` outside (**Interpretation**: the value at
//! `r = a`, keeping `f` continuous). Concave scales negate `d`. Waviness perturbs the point
//! before location by `w·s·(sin(z/s), sin(1.5·z/s), sin(2·y/s))` (**Interpretation** of the
//! study's `w·s·(z/s, 1.5·z/s, 2·y/s) mod 2π`).

use glam::{DVec3, Vec3};
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};
use solidtex_mesh::params::{InvalidParam, Validate, check_positive, check_range};

use crate::HeightField;
use crate::frame::{Frame, FrameXform};
use crate::lattice::nearest_close_packed;
#[cfg(target_arch = "x86_64")]
use crate::lattice::{nearest_close_packed_lanes, nearest_close_packed_x4};

/// Parameters of `scales`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct ScalesParams {
    /// Feature size `s` (mm): sphere radius; the lattice cell is `2s × √3s × √3s`. Required.
    #[schemars(extend("exclusiveMinimum" = 0), range(max = 1000))]
    pub size: f64,
    /// Height `h` (mm): peak-to-valley height of a scale. Required.
    #[schemars(extend("exclusiveMinimum" = 0), range(max = 100))]
    pub height: f64,
    /// Concave scales (negated relief). Default false.
    #[serde(default)]
    pub concave: bool,
    /// Waviness `w ∈ [0, 1]`: strength of the smooth perturbation before point location.
    /// Default 0.
    #[serde(default)]
    #[schemars(range(min = 0, max = 1))]
    pub waviness: f64,
    /// Texture frame. Default: world axes.
    #[serde(default)]
    pub frame: Option<Frame>,
}

impl Validate for ScalesParams {
    fn validate(&self) -> Result<(), InvalidParam> {
        check_positive("size", self.size, 1000.0, "mm")?;
        check_positive("height", self.height, 100.0, "mm")?;
        check_range("waviness", self.waviness, 0.0, 1.0, "")
    }
}

impl ScalesParams {
    /// Compiles the evaluator.
    pub fn build(&self) -> Scales {
        Scales {
            s: self.size,
            h: if self.concave {
                -self.height
            } else {
                self.height
            },
            w: self.waviness,
            frame: FrameXform::new(self.frame.as_ref()),
            // The conditions under which `FrameXform::apply` and `Scales::wavy` return the
            // point unchanged.
            plain: self
                .frame
                .as_ref()
                .is_none_or(|f| f.origin == [0.0; 3] && f.rotation == [0.0; 3])
                && (self.waviness <= 0.0 || self.waviness.is_nan()),
        }
    }
}

/// Compiled `scales` evaluator.
#[derive(Debug, Clone)]
pub struct Scales {
    s: f64,
    /// Signed height (negative for concave).
    h: f64,
    w: f64,
    frame: FrameXform,
    /// No frame and no waviness: the site search takes the points as they are.
    plain: bool,
}

impl Scales {
    /// `d` at a point given in frame coordinates.
    #[inline]
    pub fn height_local(&self, q: DVec3) -> f64 {
        let (r2, _) = nearest_close_packed(self.wavy(q), 2.0 * self.s);
        self.profile(r2)
    }

    /// The point after the waviness perturbation (unchanged without waviness).
    #[inline(always)]
    fn wavy(&self, mut q: DVec3) -> DVec3 {
        let s = self.s;
        if self.w > 0.0 {
            let ws = self.w * s;
            q += DVec3::new(
                (q.z / s).sin(),
                (1.5 * q.z / s).sin(),
                (2.0 * q.y / s).sin(),
            ) * ws;
        }
        q
    }

    /// `d` for the squared distance `r2` to the nearest site.
    #[inline(always)]
    fn profile(&self, r2: f64) -> f64 {
        let s = self.s;
        let t = 1.0 - r2 / (s * s);
        let profile = if t > 0.0 { t.sqrt() - 0.5 } else { -0.5 };
        self.h * profile
    }

    /// [`HeightField::heights`] four points at a time: frame and waviness per point, the site
    /// search in AVX lanes ([`nearest_close_packed_x4`]), the profile per point (the same code
    /// as [`Scales::height_local`], so the same bits).
    ///
    /// # Safety
    /// The CPU must support AVX.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx")]
    unsafe fn heights_avx(&self, ps: &[Vec3], out: &mut [f32]) {
        use std::arch::x86_64::*;
        let a = 2.0 * self.s;
        let mut blocks = ps.chunks_exact(4);
        let mut outs = out.chunks_exact_mut(4);
        for (p4, o4) in (&mut blocks).zip(&mut outs) {
            let r2 = if self.plain {
                // The lanes built in registers: `f32 → f64` is exact, as `as_dvec3`.
                let lanes = |c: fn(&Vec3) -> f32| {
                    _mm256_cvtps_pd(_mm_set_ps(c(&p4[3]), c(&p4[2]), c(&p4[1]), c(&p4[0])))
                };
                let (x, y, z) = (lanes(|p| p.x), lanes(|p| p.y), lanes(|p| p.z));
                nearest_close_packed_lanes(x, y, z, a).map(|r2| {
                    let mut out = [0.0; 4];
                    // SAFETY: `out` holds four `f64` (unaligned store).
                    unsafe { _mm256_storeu_pd(out.as_mut_ptr(), r2) };
                    out
                })
            } else {
                let mut q = [[0.0; 4]; 3];
                for (l, p) in p4.iter().enumerate() {
                    let v = self.wavy(self.frame.apply(p.as_dvec3()));
                    (q[0][l], q[1][l], q[2][l]) = (v.x, v.y, v.z);
                }
                // SAFETY: the caller guarantees AVX.
                unsafe { nearest_close_packed_x4(q, a) }
            };
            match r2 {
                Some(r2) => {
                    for (o, r2) in o4.iter_mut().zip(r2) {
                        *o = self.profile(r2) as f32;
                    }
                }
                None => {
                    for (o, p) in o4.iter_mut().zip(p4) {
                        *o = self.height(*p);
                    }
                }
            }
        }
        for (o, p) in outs.into_remainder().iter_mut().zip(blocks.remainder()) {
            *o = self.height(*p);
        }
    }
}

impl HeightField for Scales {
    fn height(&self, p: Vec3) -> f32 {
        self.height_local(self.frame.apply(p.as_dvec3())) as f32
    }
    fn heights(&self, ps: &[Vec3], out: &mut [f32]) {
        assert_eq!(ps.len(), out.len());
        #[cfg(target_arch = "x86_64")]
        if std::is_x86_feature_detected!("avx") {
            // SAFETY: the CPU supports AVX (checked just above).
            unsafe { self.heights_avx(ps, out) };
            return;
        }
        for (o, p) in out.iter_mut().zip(ps) {
            *o = self.height(*p);
        }
    }
    fn max_abs_height(&self) -> f32 {
        (0.5 * self.h.abs()) as f32
    }
    fn smallest_feature(&self) -> f32 {
        self.s as f32
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scales(s: f64, h: f64, concave: bool) -> Scales {
        ScalesParams {
            size: s,
            height: h,
            concave,
            waviness: 0.0,
            frame: None,
        }
        .build()
    }

    #[test]
    fn hand_computed_points() {
        let (s, h) = (1.5, 0.6);
        let f = scales(s, h, false);
        let r3 = 3f64.sqrt();
        // Lattice sites: +h/2.
        for site in [
            DVec3::ZERO,
            DVec3::new(2.0 * s, 0.0, 0.0),
            DVec3::new(s, r3 * s, 0.0),
            DVec3::new(s, 0.0, r3 * s),
            DVec3::new(0.0, r3 * s, r3 * s),
        ] {
            assert!((f.height_local(site) - h / 2.0).abs() < 1e-12, "{site}");
        }
        // r = s/2 from a site: h(√(3/4) − 1/2).
        let e = h * (0.75f64.sqrt() - 0.5);
        assert!((f.height_local(DVec3::new(0.5 * s, 0.0, 0.0)) - e).abs() < 1e-12);
        // Nearest site in the neighbouring row, not the cell origin: 0.1·√3·s from (s, √3s, 0).
        let q = DVec3::new(s, 0.9 * r3 * s, 0.0);
        let e = h * ((1.0 - 0.03f64).sqrt() - 0.5);
        assert!((f.height_local(q) - e).abs() < 1e-12);
        // A hole between spheres (nearest site 1.22·s away): −h/2.
        let q = DVec3::new(s, 0.5 * r3 * s, 0.5 * r3 * s);
        assert_eq!(f.height_local(q), -h / 2.0);
        // Concave negates.
        let c = scales(s, h, true);
        assert!((c.height_local(DVec3::ZERO) + h / 2.0).abs() < 1e-12);
        assert_eq!(c.height_local(q), h / 2.0);
    }

    /// The batch method gives exactly `height` at every point: with and without frame and
    /// waviness, concave, for far points (the scalar fallback) and NaN, in full and partial
    /// blocks.
    #[test]
    fn batch_heights_are_bit_identical() {
        let frame = Frame {
            origin: [1.5, -2.0, 0.25],
            rotation: [10.0, 20.0, -35.0],
        };
        for (waviness, frame, concave) in [
            (0.0, None, false),
            (0.6, None, true),
            (0.3, Some(frame), false),
        ] {
            let f = ScalesParams {
                size: 0.9,
                height: 0.4,
                concave,
                waviness,
                frame,
            }
            .build();
            let mut ps: Vec<Vec3> = (0..1001)
                .map(|n| {
                    let t = n as f32;
                    Vec3::new(
                        (t * 0.37).sin() * 6.0,
                        (t * 0.91).cos() * 6.0,
                        t * 0.013 - 5.0,
                    )
                })
                .collect();
            ps[9] = Vec3::new(3e17, 1.0, 2.0);
            ps[10] = Vec3::new(1.0, f32::MAX, -2.0);
            ps[11] = Vec3::new(1.0, 2.0, f32::NAN);
            ps[12] = Vec3::new(0.0, -0.0, 0.0);
            let mut out = vec![0.0; ps.len()];
            f.heights(&ps, &mut out);
            for (p, o) in ps.iter().zip(&out) {
                assert_eq!(o.to_bits(), f.height(*p).to_bits(), "{p}");
            }
        }
    }

    #[test]
    fn periodic_over_the_lattice() {
        let (s, h) = (0.8, 0.4);
        let f = scales(s, h, false);
        let r3 = 3f64.sqrt();
        let periods = [
            DVec3::new(2.0 * s, 0.0, 0.0),
            DVec3::new(s, r3 * s, 0.0),
            DVec3::new(s, 0.0, r3 * s),
        ];
        for n in 0..500 {
            let t = n as f64;
            let q = DVec3::new((t * 0.37).sin() * 3.0, (t * 0.91).cos() * 3.0, t * 0.013);
            for per in periods {
                assert!((f.height_local(q) - f.height_local(q + per * 3.0)).abs() < 1e-9);
            }
        }
    }

    #[test]
    fn continuous_and_bounded_with_waviness() {
        let f = ScalesParams {
            size: 1.0,
            height: 0.5,
            concave: false,
            waviness: 0.7,
            frame: None,
        }
        .build();
        let mut prev = f.height_local(DVec3::new(-3.0, 0.3, 0.7));
        for n in 1..60000 {
            let q = DVec3::new(-3.0 + n as f64 * 1e-4, 0.3, 0.7);
            let d = f.height_local(q);
            assert!((-0.25..=0.25).contains(&d));
            // The cap profile has unbounded slope at its rim: √ behaviour, |Δd| ≤ h·√(2Δr/a).
            assert!(
                (d - prev).abs() <= 0.5 * (2.0f64 * 1e-4).sqrt() + 1e-9,
                "jump at {q}"
            );
            prev = d;
        }
    }
}

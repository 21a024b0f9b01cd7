//! `noise`: fractal turbulence `T_k` as a relief, `d = A·T_k(q / F)`.
//!
//! `T_k` is the sum of `k` octaves of seeded value noise, octave `i` at frequency `2^i / F` and
//! amplitude `2^-i`, normalised by the sum of the amplitudes (see [`crate::noise::turbulence`]),
//! so `|d| ≤ A`.

use glam::{DVec3, Vec3};
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};
use solidtex_mesh::params::{InvalidParam, Validate, check_positive, check_range};

use crate::HeightField;
use crate::frame::{Frame, FrameXform};
use crate::noise::turbulence;

/// Parameters of `noise`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct NoiseParams {
    /// Amplitude `A` (mm): `|d| ≤ A`. Required.
    #[schemars(extend("exclusiveMinimum" = 0), range(max = 100))]
    pub amplitude: f64,
    /// Feature size `F` (mm): lattice spacing of the first octave. Required.
    #[schemars(extend("exclusiveMinimum" = 0), range(max = 1000))]
    pub feature_size: f64,
    /// Octaves `k`, 1–8. Default 4.
    #[serde(default = "default_octaves")]
    #[schemars(range(min = 1, max = 8))]
    pub octaves: u32,
    /// Seed. Default 0.
    #[serde(default)]
    pub seed: u64,
    /// Texture frame. Default: world axes.
    #[serde(default)]
    pub frame: Option<Frame>,
}

fn default_octaves() -> u32 {
    4
}

impl Validate for NoiseParams {
    fn validate(&self) -> Result<(), InvalidParam> {
        check_positive("amplitude", self.amplitude, 100.0, "mm")?;
        check_positive("feature_size", self.feature_size, 1000.0, "mm")?;
        check_range("octaves", self.octaves as f64, 1.0, 8.0, "")
    }
}

impl NoiseParams {
    /// Compiles the evaluator.
    pub fn build(&self) -> Noise {
        Noise {
            a: self.amplitude,
            inv_f: 1.0 / self.feature_size,
            f: self.feature_size,
            octaves: self.octaves,
            seed: self.seed,
            frame: FrameXform::new(self.frame.as_ref()),
        }
    }
}

/// Compiled `noise` evaluator.
#[derive(Debug, Clone)]
pub struct Noise {
    a: f64,
    inv_f: f64,
    f: f64,
    octaves: u32,
    seed: u64,
    frame: FrameXform,
}

impl Noise {
    /// `d` at a point in frame coordinates.
    #[inline]
    pub fn height_local(&self, q: DVec3) -> f64 {
        let n = q * self.inv_f;
        self.a * turbulence([n.x, n.y, n.z], self.octaves, self.seed)
    }
}

impl HeightField for Noise {
    fn height(&self, p: Vec3) -> f32 {
        self.height_local(self.frame.apply(p.as_dvec3())) as f32
    }
    fn max_abs_height(&self) -> f32 {
        self.a as f32
    }
    fn smallest_feature(&self) -> f32 {
        (self.f / (1u64 << (visible_octaves(self.octaves) - 1)) as f64) as f32
    }
}

/// Octaves that carry at least [`VISIBLE_SHARE`] of the amplitude: octave `i`'s share is
/// `2^-i / Σ_{j<k} 2^-j`, so at most the first three whatever `k`. Finer octaves add a relief
/// under a tenth of `A` (±0.03 mm for the CLI's default noise), which no resolution or process
/// warning should be driven by.
fn visible_octaves(octaves: u32) -> u32 {
    let total: f64 = (0..octaves).map(|i| 0.5f64.powi(i as i32)).sum();
    (0..octaves)
        .filter(|&i| 0.5f64.powi(i as i32) / total >= VISIBLE_SHARE)
        .count()
        .max(1) as u32
}

/// The share of the amplitude an octave needs to count for the smallest feature.
const VISIBLE_SHARE: f64 = 0.1;

#[cfg(test)]
mod tests {
    use super::*;
    use crate::noise::{hash, signed};

    #[test]
    fn the_smallest_feature_is_the_finest_visible_octave() {
        assert_eq!(visible_octaves(1), 1);
        assert_eq!(visible_octaves(2), 2);
        // Shares 4/7, 2/7, 1/7: all three carry more than a tenth.
        assert_eq!(visible_octaves(3), 3);
        // The fourth octave's share is 1/15 < 0.1, the eighth's 1/255.
        assert_eq!(visible_octaves(4), 3);
        assert_eq!(visible_octaves(8), 3);
        let f = |octaves| {
            NoiseParams {
                amplitude: 0.4,
                feature_size: 4.0,
                octaves,
                seed: 0,
                frame: None,
            }
            .build()
            .smallest_feature()
        };
        assert_eq!(f(1), 4.0);
        assert_eq!(f(2), 2.0);
        assert_eq!(f(4), 1.0);
        assert_eq!(f(8), 1.0);
    }

    #[test]
    fn one_octave_hits_lattice_values() {
        let f = NoiseParams {
            amplitude: 0.3,
            feature_size: 2.0,
            octaves: 1,
            seed: 5,
            frame: None,
        }
        .build();
        for (i, j, k) in [(0, 0, 0), (1, -2, 3), (-4, 5, 0)] {
            let q = DVec3::new(i as f64, j as f64, k as f64) * 2.0;
            let e = 0.3 * signed(hash([i, j, k], 5, 0));
            assert!((f.height_local(q) - e).abs() < 1e-12);
        }
    }

    #[test]
    fn bounded_by_amplitude() {
        let f = NoiseParams {
            amplitude: 0.3,
            feature_size: 1.0,
            octaves: 6,
            seed: 2,
            frame: None,
        }
        .build();
        for k in 0..10000 {
            let q = DVec3::new(k as f64 * 0.0173, (k as f64 * 0.03).sin(), -0.4);
            assert!(f.height_local(q).abs() <= 0.3);
        }
        // Six octaves, of which the first three carry a tenth of the amplitude or more.
        assert_eq!(f.smallest_feature(), 1.0 / 4.0);
    }
}

//! Parameters of the decimation stage.

use schemars::JsonSchema;
use serde::{Deserialize, Serialize};
use solidtex_mesh::params::{InvalidParam, Validate, check_positive, check_range};

/// Parameters of [`decimate`](crate::decimate), also the JSON form of the `decimate` stage:
/// `{"stage": "decimate", "tolerance": 0.01}`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct DecimateParams {
    /// Geometric tolerance in mm: the output stays within this distance of the input and the
    /// input within it of the output, bounded during the collapses and checked by the final
    /// measure (exact distances at dense samples of both surfaces, see docs/decimate.md;
    /// reported as `max_deviation`). Required; `(0, 100]`.
    #[schemars(extend("exclusiveMinimum" = 0), range(max = 100))]
    pub tolerance: f32,
    /// Optional additional stop: keep at least this fraction of the input triangles, `(0, 1]`.
    /// The tolerance always applies; default none (reduce as far as the tolerance allows).
    #[serde(default)]
    #[schemars(extend("exclusiveMinimum" = 0), range(max = 1))]
    pub target_ratio: Option<f32>,
    /// Optional additional stop: keep at least this many triangles. Default none.
    #[serde(default)]
    pub target_triangles: Option<u64>,
    /// Dihedral angle in degrees above which an edge is a sharp feature: feature vertices only
    /// move along their feature lines, feature corners never move, and feature edges add
    /// constraint planes to the quadrics. Default 45°, `[1, 180]` (180 disables detection).
    #[serde(default = "default_feature_angle")]
    #[schemars(range(min = 1, max = 180))]
    pub feature_angle: f32,
    /// Minimum triangle quality `4√3·area / Σ edge²` (1 = equilateral) that a collapse may create
    /// (a collapse may also keep quality at least as good as the worst triangle it replaces).
    /// Default 0.1, `[0, 0.9]`.
    #[serde(default = "default_min_quality")]
    #[schemars(range(min = 0, max = 0.9))]
    pub min_quality: f32,
    /// Largest rotation in degrees of any triangle's normal in one collapse (no flips or folds).
    /// Default 60°, `[1, 90]`.
    #[serde(default = "default_max_normal_rotation")]
    #[schemars(range(min = 1, max = 90))]
    pub max_normal_rotation: f32,
    /// Fast mode: meshoptimizer's simplifier, accepted only if the measured two-sided distance,
    /// topology and self-intersection checks pass (the tolerance is then tightened and retried);
    /// falls back to the quadric decimator otherwise. Default false.
    #[serde(default)]
    pub fast: bool,
    /// Bed plane lock: no vertex goes below the input's lowest `z` (the face printed on the
    /// bed), and vertices lying exactly on that plane stay exactly on it. Default true.
    #[serde(default = "default_bed_lock")]
    pub bed_lock: bool,
}

fn default_bed_lock() -> bool {
    true
}

fn default_feature_angle() -> f32 {
    45.0
}

fn default_min_quality() -> f32 {
    0.1
}

fn default_max_normal_rotation() -> f32 {
    60.0
}

impl DecimateParams {
    /// Parameters with the given tolerance (mm) and every other field at its default.
    pub fn with_tolerance(tolerance: f32) -> Self {
        DecimateParams {
            tolerance,
            target_ratio: None,
            target_triangles: None,
            feature_angle: default_feature_angle(),
            min_quality: default_min_quality(),
            max_normal_rotation: default_max_normal_rotation(),
            fast: false,
            bed_lock: default_bed_lock(),
        }
    }
}

impl Validate for DecimateParams {
    fn validate(&self) -> Result<(), InvalidParam> {
        check_positive("tolerance", self.tolerance as f64, 100.0, "mm")?;
        if let Some(r) = self.target_ratio {
            check_positive("target_ratio", r as f64, 1.0, "")?;
        }
        check_range(
            "feature_angle",
            self.feature_angle as f64,
            1.0,
            180.0,
            "degrees",
        )?;
        check_range("min_quality", self.min_quality as f64, 0.0, 0.9, "")?;
        check_range(
            "max_normal_rotation",
            self.max_normal_rotation as f64,
            1.0,
            90.0,
            "degrees",
        )?;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_and_validation() {
        let p: DecimateParams = serde_json::from_str(r#"{"tolerance": 0.01}"#).unwrap();
        assert_eq!(p, DecimateParams::with_tolerance(0.01));
        assert!(p.validate().is_ok());
        assert!(
            serde_json::from_str::<DecimateParams>(r#"{"tolerance": 0.01, "tol": 1}"#).is_err()
        );
        assert!(serde_json::from_str::<DecimateParams>(r#"{}"#).is_err());
        let bad = DecimateParams {
            target_ratio: Some(1.5),
            ..p.clone()
        };
        assert_eq!(bad.validate().unwrap_err().field, "target_ratio");
        let bad = DecimateParams {
            tolerance: 0.0,
            ..p
        };
        assert_eq!(bad.validate().unwrap_err().field, "tolerance");
    }
}

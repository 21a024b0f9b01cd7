//! Parameters of the remesh stage.

use schemars::JsonSchema;
use serde::{Deserialize, Serialize};
use solidtex_mesh::params::{InvalidParam, Validate, check_positive, check_range};

/// Isotropic remeshing parameters (the `remesh` pipeline stage).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct RemeshParams {
    /// Target edge length L, mm. Required; (0, 1000].
    #[schemars(extend("exclusiveMinimum" = 0), range(max = 1000))]
    pub edge_length: f32,
    /// Number of split / collapse / flip / relax iterations. Default 10; at most 100.
    #[serde(default = "default_iterations")]
    #[schemars(range(max = 100))]
    pub iterations: u32,
    /// Edges whose dihedral angle (between face normals) exceeds this are sharp features,
    /// degrees. Default 45; [0, 180] (180 detects only boundaries).
    #[serde(default = "default_feature_angle")]
    #[schemars(range(min = 0, max = 180))]
    pub feature_angle: f32,
    /// Refuse to start when the estimated output exceeds this many triangles. Default: no limit
    /// (the pipeline applies its own budget).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    #[schemars(range(min = 1))]
    pub max_triangles: Option<u64>,
    /// The planar fast path: `"auto"` (default) meshes inputs whose every patch (region bounded
    /// by feature edges) is planar directly, with a hexagonal lattice and a constrained Delaunay
    /// triangulation per patch, and iterates otherwise; `"mixed"` (experimental) also splits
    /// closed inputs with planar and curved patches: the curved part is iterated, the planar
    /// patches are meshed around its boundary; `"off"` always iterates. Whatever does not check
    /// out falls back to the iterations. See `docs/remesh.md` for the measured reasons.
    #[serde(default)]
    pub planar: PlanarMode,
}

/// Whether the planar fast path (`planar`) may replace the iterations.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "lowercase")]
pub enum PlanarMode {
    /// Use the planar fast path when every patch is planar (and the result checks out).
    #[default]
    Auto,
    /// Also split inputs with planar and curved patches (experimental).
    Mixed,
    /// Always run the incremental iterations.
    Off,
}

fn default_iterations() -> u32 {
    10
}

fn default_feature_angle() -> f32 {
    45.0
}

impl RemeshParams {
    /// Parameters with the given edge length (mm) and every other field at its default.
    pub fn new(edge_length: f32) -> Self {
        RemeshParams {
            edge_length,
            iterations: default_iterations(),
            feature_angle: default_feature_angle(),
            max_triangles: None,
            planar: PlanarMode::default(),
        }
    }
}

impl Validate for RemeshParams {
    fn validate(&self) -> Result<(), InvalidParam> {
        check_positive("edge_length", self.edge_length as f64, 1000.0, "mm")?;
        check_range("iterations", self.iterations as f64, 0.0, 100.0, "")?;
        check_range(
            "feature_angle",
            self.feature_angle as f64,
            0.0,
            180.0,
            "degrees",
        )?;
        if self.max_triangles == Some(0) {
            // A limit of 0 refuses every input: certainly not what was meant.
            return Err(InvalidParam::new(
                "max_triangles",
                "must be at least 1 (leave it out for no limit), got 0",
            ));
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_and_ranges() {
        let p: RemeshParams = serde_json::from_str(r#"{"edge_length": 0.1}"#).unwrap();
        assert_eq!(p, RemeshParams::new(0.1));
        assert!(p.validate().is_ok());
        assert!(serde_json::from_str::<RemeshParams>(r#"{"edge_length": 0.1, "foo": 1}"#).is_err());
        assert!(serde_json::from_str::<RemeshParams>(r#"{"iterations": 3}"#).is_err());
        let e = RemeshParams::new(0.0).validate().unwrap_err();
        assert_eq!(e.field, "edge_length");
        let mut p = RemeshParams::new(0.1);
        p.feature_angle = 200.0;
        assert_eq!(p.validate().unwrap_err().field, "feature_angle");
        let p: RemeshParams =
            serde_json::from_str(r#"{"edge_length": 0.1, "planar": "off"}"#).unwrap();
        assert_eq!(p.planar, PlanarMode::Off);
        assert!(
            serde_json::from_str::<RemeshParams>(r#"{"edge_length": 0.1, "planar": "on"}"#)
                .is_err()
        );
    }
}

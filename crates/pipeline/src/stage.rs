//! The contract between the runner and one stage: [`StageOp`].
//!
//! A stage is a `Params` struct (serde + schemars + `Validate`, usually from the stage's own
//! library crate) that implements [`StageOp`]: what it does to the size of the mesh (for the
//! plan's estimate), what kind of operation it is (for the order rules) and how it runs.

use serde::Serialize;
use serde_json::{Map, Value};
use solidtex_mesh::params::Validate;
use solidtex_mesh::{Mesh, Progress};

use crate::estimate::MeshEstimate;

/// What kind of operation a stage is; the plan's order rules are written in these terms.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StageRole {
    /// Verifies print-readiness, changes nothing.
    Check,
    /// Moves, turns or scales the part rigidly (or by an affine map); topology unchanged.
    Placement,
    /// Re-samples the surface at a target edge length.
    Remesh,
    /// Displaces vertices by a texture; topology unchanged.
    Texture,
    /// Removes triangles within a tolerance.
    Decimate,
    /// Fixes topology defects.
    Repair,
}

impl StageRole {
    /// Whether the stage can change the geometry (so a check before it does not cover it).
    pub fn changes_geometry(self) -> bool {
        !matches!(self, StageRole::Check)
    }
}

/// One stage as the runner sees it.
pub trait StageOp: Validate {
    /// What kind of operation this is.
    fn role(&self) -> StageRole;

    /// The mesh after this stage, estimated from the mesh before it (before any work is done).
    fn estimate(&self, before: &MeshEstimate) -> MeshEstimate;

    /// The stage's own limit on its output's triangles, if it has one (remesh's
    /// `max_triangles`): the plan compares it with [`StageOp::estimate`] before any work, so a
    /// dry run refuses what the run would.
    fn triangle_limit(&self) -> Option<u64> {
        None
    }

    /// Runs the stage. The mesh is moved in, so stages that work in place need not copy it.
    fn run(&self, mesh: Mesh, progress: &dyn Progress) -> Result<StageOutput, StageError>;
}

/// A stage's result: the new mesh and what the stage achieved.
#[derive(Debug)]
pub struct StageOutput {
    /// The mesh after the stage.
    pub mesh: Mesh,
    /// Achieved metrics (e.g. `max_deviation`), flattened into the stage's report entry.
    pub metrics: Map<String, Value>,
}

impl StageOutput {
    /// Builds an output from a mesh and a serialisable report (a struct, serialised as an
    /// object whose fields become the metrics).
    pub fn new(mesh: Mesh, report: &impl Serialize) -> Self {
        StageOutput {
            mesh,
            metrics: metrics_of(report),
        }
    }
}

/// Serialises a report struct into a flat metric map (a non-object report becomes `{"value": …}`).
/// Numbers that are exactly `f32` values are written as the `f32`'s shortest decimal (see
/// [`tidy_f32`]).
pub fn metrics_of(report: &impl Serialize) -> Map<String, Value> {
    let mut value = match serde_json::to_value(report) {
        Ok(v) => v,
        Err(e) => {
            return Map::from_iter([("report_error".to_owned(), Value::String(e.to_string()))]);
        }
    };
    tidy_f32(&mut value);
    match value {
        Value::Object(map) => map,
        Value::Null => Map::new(),
        other => Map::from_iter([("value".to_owned(), other)]),
    }
}

/// Replaces every number in `value` that is exactly an `f32` (a parameter or result the
/// libraries keep in `f32` and report as `f64`, `0.019999999552965164` for a tolerance of
/// 0.02) by the `f32`'s shortest decimal (`0.02`): the digits past it are the cast's noise,
/// not precision the value ever had. The change is below half an `f32` ulp; numbers computed
/// in `f64` are practically never exact `f32`s and keep all their digits, and integers stay.
pub fn tidy_f32(value: &mut Value) {
    match value {
        Value::Number(n) if n.is_f64() => {
            let Some(x) = n.as_f64() else { return };
            let narrow = x as f32;
            if !x.is_finite() || f64::from(narrow) != x {
                return;
            }
            if let Some(short) = narrow
                .to_string()
                .parse::<f64>()
                .ok()
                .and_then(serde_json::Number::from_f64)
            {
                *n = short;
            }
        }
        Value::Array(items) => items.iter_mut().for_each(tidy_f32),
        Value::Object(map) => map.values_mut().for_each(tidy_f32),
        _ => {}
    }
}

/// Why a stage did not produce a mesh.
#[derive(Debug, thiserror::Error)]
pub enum StageError {
    /// A check stage found the mesh not print-ready: the pipeline stops, nothing is written.
    #[error("the mesh is not print-ready: {}", reasons.join("; "))]
    CheckFailed {
        /// Why, one reason per failed criterion.
        reasons: Vec<String>,
        /// The check's metrics (counts of defects), for the report.
        metrics: Map<String, Value>,
    },
    /// The stage's algorithm could not process this mesh.
    #[error("{0}")]
    Failed(Box<dyn std::error::Error + Send + Sync>),
    /// The stage produced its mesh, but that mesh crosses itself and a later check, with no
    /// repair stage before it, would refuse it: the run stops here rather than after the work
    /// in between (audit21 F15: a minute of texture and decimation for a known refusal).
    #[error("{0}")]
    Doomed(String),
}

#[cfg(test)]
mod tests {
    use super::*;

    #[derive(Serialize)]
    struct Report {
        tolerance: f64,
        nested: Inner,
        list: Vec<f64>,
        count: u64,
        computed: f64,
    }

    #[derive(Serialize)]
    struct Inner {
        min_wall: f64,
        label: &'static str,
    }

    /// f32 values cast to f64 come out as the f32's shortest decimal, at any depth; an f64
    /// computation, integers and strings keep theirs.
    #[test]
    fn metrics_write_f32_values_with_their_own_digits() {
        let m = metrics_of(&Report {
            tolerance: f64::from(0.02f32),
            nested: Inner {
                min_wall: f64::from(0.8f32),
                label: "0.800000011920929",
            },
            list: vec![f64::from(0.03f32), 0.5, f64::from(-125.0f32)],
            count: 3,
            computed: 1.0 / 3.0,
        });
        let text = serde_json::to_string(&m).unwrap();
        assert_eq!(
            text,
            r#"{"computed":0.3333333333333333,"count":3,"list":[0.03,0.5,-125.0],"nested":{"label":"0.800000011920929","min_wall":0.8},"tolerance":0.02}"#
        );
        // The tidied value reads back to the same f32.
        assert_eq!(m["tolerance"].as_f64().unwrap() as f32, 0.02f32);
    }
}

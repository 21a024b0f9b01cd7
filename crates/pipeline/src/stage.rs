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
pub fn metrics_of(report: &impl Serialize) -> Map<String, Value> {
    match serde_json::to_value(report) {
        Ok(Value::Object(map)) => map,
        Ok(Value::Null) => Map::new(),
        Ok(other) => Map::from_iter([("value".to_owned(), other)]),
        Err(e) => Map::from_iter([("report_error".to_owned(), Value::String(e.to_string()))]),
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
}

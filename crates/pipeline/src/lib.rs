//! solidtex JSON pipelines: parse, validate into a plan, run stages in order.
//!
//! A pipeline file is one JSON object, `{"description": …, "stages": [{"stage": "name", …}, …]}`;
//! each stage's parameters are the `Params` struct of that stage (serde, `deny_unknown_fields`),
//! so the JSON and the Rust API cannot drift apart.
//!
//! The flow, each step with its own type:
//! 1. [`Pipeline::from_json_str`] / [`Pipeline::from_value`]: parse. Syntax errors carry line and
//!    column; everything else names its JSON path (`stages[1].pattern.height`), see
//!    [`parse`](mod@parse) for why parsing is two-step. [`apply_override`] edits the document
//!    first (`--set PATH=VALUE`).
//! 2. [`Plan::new`]: semantic validation (ranges through
//!    [`Validate`](solidtex_mesh::params::Validate), stage order through [`order_rules`]).
//! 3. [`Plan::check_budget`]: estimated triangles and memory after each stage from the input's
//!    size ([`estimate`](mod@estimate)), refused beyond a [`Budget`].
//! 4. [`Plan::run`]: stages in order, timed, each reporting progress through a
//!    [`RunObserver`]; returns the mesh and a [`RunReport`], or a [`RunFailure`] (a failed check
//!    or a stage error) with the report so far.
//!
//! # Stages
//! A stage is a `Params` type implementing [`StageOp`]: its [`role`](StageOp::role) (for the
//! order rules), its size [`estimate`](StageOp::estimate) and [`run`](StageOp::run). The list of
//! stages is the table in `model.rs`, which generates [`Stage`]. This crate provides `check`
//! ([`CheckParams`], from `solidtex-mesh`) and the placement stages in [`stages`], and glue for
//! `repair`, `remesh`, `texture` and `decimate` (their crates' `Params`).
//!
//! Adding a stage (say `remesh`) takes three things:
//! 1. the `RemeshParams` struct and `remesh` function in the stage's own crate;
//! 2. `impl StageOp for RemeshParams` in `stages/remesh.rs` (glue: role, estimate, and `run`
//!    calling `remesh` and wrapping its report with [`StageOutput::new`]);
//! 3. one line in the stage table: `Remesh(RemeshParams) = "remesh",`.

pub mod auto;
mod duplicates;
pub mod error;
pub mod estimate;
mod model;
pub mod parse;
pub mod plan;
pub mod run;
pub mod stage;
pub mod stages;
pub mod summary;
pub mod unrepaired;

pub use error::{MAX_RUNNABLE_TRIANGLES, PipelineError, beyond_machine, megabytes};
pub use estimate::{DEFAULT_MAX_TRIANGLES, MeshEstimate};
pub use model::{Pipeline, Stage};
pub use parse::{apply_override, closest_name, parse_json};
pub use plan::{Budget, Plan, PlanWarning, StageEstimate, order_rules};
pub use run::{Head, Quiet, RunFailure, RunObserver, RunReport, StageRecord, StageStatus};
pub use stage::{StageError, StageOp, StageOutput, StageRole, metrics_of};
pub use stages::Pivot;
pub use stages::check::CheckParams;
pub use stages::decimate::DecimateParams;
pub use stages::place_on_bed::PlaceOnBedParams;
pub use stages::remesh::RemeshParams;
pub use stages::repair::RepairParams;
pub use stages::rotate::RotateParams;
pub use stages::scale::ScaleParams;
pub use stages::texture::TextureParams;
pub use stages::translate::TranslateParams;
pub use summary::MeshSummary;

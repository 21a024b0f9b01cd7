//! solidtex vertex setup: one displacement direction per vertex, smooth near sharp edges.
//!
//! - [`vertex_normals`]: angle-weighted vertex normals, parallel, linear time, bit-identical for
//!   any thread count.
//! - [`displacement_directions`]: the direction field the texture stage displaces along: the
//!   vertex normal, except within about twice [`SetupParams::smoothing_radius`] of a sharp edge,
//!   where it is the ball-averaged face normal so that displacements up to that radius do not
//!   fold the surface (see the `smoothing` module docs).
//! - [`mean_edge_length`]: the mesh resolution figure used for defaults and warnings.
//! - [`TriangleBlocks`]: bounding boxes of runs of consecutive triangles, so that passes over
//!   the faces of one region skip the rest a block at a time.

mod band;
mod blocks;
pub mod grid;
mod lanes;
mod normals;
mod radix;
mod reduce;
mod smoothing;

use schemars::JsonSchema;
use serde::{Deserialize, Serialize};
use solidtex_mesh::params::{InvalidParam, Validate, check_range};
use solidtex_mesh::{Mesh, Progress, Vec3};

pub use blocks::TriangleBlocks;
pub use normals::vertex_normals;

/// Parameters of the displacement-direction setup.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct SetupParams {
    /// Radius (mm) of the ball over which face normals are averaged near sharp edges. It must
    /// exceed the largest displacement `max |d|` for the displaced surface not to fold at convex
    /// edges; the texture stage passes `2 · max |d|` (see `solidtex-texture`). `0` disables
    /// the smoothing (plain vertex normals everywhere). Default when absent: `3 ×` the mean edge
    /// length of the mesh.
    #[serde(default)]
    pub smoothing_radius: Option<f32>,
    /// Dihedral angle (degrees) above which an edge counts as sharp and its neighbourhood gets
    /// smoothed directions. Default 30°.
    #[serde(default = "default_feature_angle")]
    pub feature_angle_deg: f32,
}

fn default_feature_angle() -> f32 {
    30.0
}

impl Default for SetupParams {
    fn default() -> Self {
        SetupParams {
            smoothing_radius: None,
            feature_angle_deg: default_feature_angle(),
        }
    }
}

impl Validate for SetupParams {
    fn validate(&self) -> Result<(), InvalidParam> {
        if let Some(r) = self.smoothing_radius {
            check_range("smoothing_radius", r as f64, 0.0, 100.0, "mm")?;
        }
        check_range(
            "feature_angle_deg",
            self.feature_angle_deg as f64,
            1.0,
            179.0,
            "degrees",
        )
    }
}

/// What the setup produced.
#[derive(Debug, Clone, PartialEq, Serialize, JsonSchema)]
pub struct SetupReport {
    /// Number of vertices.
    pub vertices: usize,
    /// Vertices on a sharp feature (an incident face deviates from the vertex normal by more
    /// than half the feature angle).
    pub feature_vertices: usize,
    /// Vertices whose direction was replaced or blended by the ball average.
    pub smoothed_vertices: usize,
    /// Vertices with no defined normal (isolated or only zero-area faces): direction zero, so
    /// they do not move.
    pub zero_direction_vertices: usize,
    /// Smoothing radius used (mm); 0 when smoothing was off.
    pub smoothing_radius: f32,
    /// Mean edge length of the mesh (mm).
    pub mean_edge_length: f32,
}

/// One displacement direction per vertex: the angle-weighted vertex normal, smoothed near sharp
/// edges on the scale of `params.smoothing_radius`. Unit length, or zero for vertices without a
/// defined normal; never NaN. Deterministic: identical for any thread count.
pub fn displacement_directions(
    mesh: &Mesh,
    params: &SetupParams,
    progress: &dyn Progress,
) -> (Vec<Vec3>, SetupReport) {
    let (dirs, report, _) = displacement_directions_and_blocks(mesh, params, progress);
    (dirs, report)
}

/// [`displacement_directions`], plus the bounding boxes of the triangle blocks that the normal
/// pass computes on the way (for later passes that need only some of the faces).
pub fn displacement_directions_and_blocks(
    mesh: &Mesh,
    params: &SetupParams,
    progress: &dyn Progress,
) -> (Vec<Vec3>, SetupReport, TriangleBlocks) {
    progress.phase("vertex normals", Some(mesh.triangles.len() as u64));
    let cos_half = (0.5 * params.feature_angle_deg as f64).to_radians().cos();
    let pass = normals::vertex_pass(mesh, Some(cos_half));
    progress.advance(mesh.triangles.len() as u64);
    let mut dirs = pass.normals;
    let radius = params
        .smoothing_radius
        .unwrap_or(3.0 * pass.mean_edge as f32);
    // The smoothing only writes non-zero directions; it reports how many were zero before.
    let (smoothed_vertices, zeros_replaced) = smoothing::smooth_near_features(
        mesh,
        &mut dirs,
        &pass.features,
        &pass.blocks,
        radius,
        pass.max_edge,
        progress,
    );
    let report = SetupReport {
        vertices: mesh.positions.len(),
        feature_vertices: pass.features.len(),
        smoothed_vertices,
        zero_direction_vertices: pass.zero_normals - zeros_replaced,
        smoothing_radius: radius,
        mean_edge_length: pass.mean_edge as f32,
    };
    (dirs, report, pass.blocks)
}

/// Mean length (mm) of the triangle edges (each interior edge counted from both sides, which
/// does not change the mean on a closed mesh). Deterministic: summed in fixed point.
pub fn mean_edge_length(mesh: &Mesh) -> f64 {
    normals::vertex_pass(mesh, None).mean_edge
}

#[cfg(test)]
mod tests;
#[cfg(test)]
mod tests_walls;

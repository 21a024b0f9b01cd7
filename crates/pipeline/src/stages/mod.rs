//! The stages this crate provides itself: `check` and the placement stages. Stages with their own
//! library crate (remesh, texture, decimate) implement [`StageOp`](crate::StageOp) in a glue
//! module here that calls that crate's public function.

pub mod check;
pub mod decimate;
pub mod place_on_bed;
pub mod remesh;
pub mod repair;
pub mod rotate;
pub mod scale;
pub mod texture;
pub mod translate;

use glam::DVec3;
use rayon::prelude::*;
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};
use solidtex_mesh::Mesh;

/// The fixed point of a scaling or rotation.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum Pivot {
    /// The coordinate origin (0, 0, 0).
    #[default]
    Origin,
    /// The centre of the mesh's bounding box, so the part stays where it is.
    Center,
}

impl Pivot {
    /// The pivot point for `mesh`.
    pub fn point(self, mesh: &Mesh) -> DVec3 {
        match self {
            Pivot::Origin => DVec3::ZERO,
            Pivot::Center if mesh.positions.is_empty() => DVec3::ZERO,
            Pivot::Center => mesh.bounding_box().center().as_dvec3(),
        }
    }
}

/// Schema transform for an array field whose items must be greater than 0 (`range` can only say
/// "at least"): `exclusiveMinimum: 0` on the items, as `Validate` checks them.
pub(crate) fn positive_items(schema: &mut schemars::Schema) {
    if let Some(items) = schema.get_mut("items").and_then(|v| v.as_object_mut()) {
        items.insert("exclusiveMinimum".into(), 0.into());
    }
}

/// Maps every position through `f` in `f64`, rounding once to `f32`, in parallel.
pub(crate) fn map_positions(mesh: &mut Mesh, f: impl Fn(DVec3) -> DVec3 + Sync) {
    mesh.positions
        .par_iter_mut()
        .with_min_len(4096)
        .for_each(|p| {
            *p = f(p.as_dvec3()).as_vec3();
        });
}

/// Size of the bounding box per axis, mm (zeros for an empty mesh).
pub(crate) fn bbox_size(mesh: &Mesh) -> [f64; 3] {
    let bb = mesh.bounding_box();
    // In f64: the f32 difference would round differently from a report computed in f64.
    if bb.is_empty() {
        [0.0; 3]
    } else {
        (bb.max.as_dvec3() - bb.min.as_dvec3()).to_array()
    }
}

/// The axis-aligned box of the 8 corners of `[min, max]` mapped by `f`: a conservative bound of
/// the mapped mesh's box.
pub(crate) fn map_box(
    min: [f64; 3],
    max: [f64; 3],
    f: impl Fn(DVec3) -> DVec3,
) -> ([f64; 3], [f64; 3]) {
    let (mut lo, mut hi) = (DVec3::INFINITY, DVec3::NEG_INFINITY);
    for k in 0..8 {
        let c = DVec3::new(
            if k & 1 == 0 { min[0] } else { max[0] },
            if k & 2 == 0 { min[1] } else { max[1] },
            if k & 4 == 0 { min[2] } else { max[2] },
        );
        let q = f(c);
        lo = lo.min(q);
        hi = hi.max(q);
    }
    (lo.to_array(), hi.to_array())
}

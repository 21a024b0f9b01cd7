//! Size estimates: triangles, memory and file size after each stage, before any work is done.
//!
//! The one formula that matters is the remesh estimate. A surface of area `A` (mm²) tiled by
//! equilateral triangles of edge `L` (mm) has
//!
//! ```text
//! T ≈ A / (√3/4 · L²) = 4·A / (√3·L²) ≈ 2.31 · A / L²      triangles,
//! ```
//!
//! and a binary STL stores 50 bytes per triangle, so `1 cm²` (100 mm²) at edge `L` takes
//! `2.31·100/L² · 50 B ≈ 0.0115 / L²` MB: the project's rule of thumb "about `0.01 / l²` MB per
//! cm²". Check: the 20 mm cube (2 400 mm²) at 0.1 mm gives 554 k triangles (isotropic remeshers
//! measured here give 517–532 k, their mean edge being a few percent above `L`), at 0.025 mm
//! 8.9 M. The estimate errs on the high side, which is the safe side for a budget.
//!
//! Memory: a [`Mesh`](solidtex_mesh::Mesh) costs about [`MESH_BYTES_PER_TRIANGLE`] (12 B of
//! indices plus half a vertex of 12 B per triangle on a closed surface); each stage declares
//! its own working memory per triangle on top of input and output meshes.

pub mod planar;

use serde::Serialize;
use solidtex_mesh::Mesh;
use solidtex_texture::scale::{principal_sizes, sampled_mean_edge};

/// Bytes of one binary STL triangle record.
pub const STL_BYTES_PER_TRIANGLE: f64 = 50.0;

/// Bytes per triangle of a [`Mesh`](solidtex_mesh::Mesh) in memory (closed surface: `V ≈ T/2`).
pub const MESH_BYTES_PER_TRIANGLE: f64 = 12.0 + 0.5 * 12.0;

/// The triangle budget used when none is given: 50 M triangles (2.5 GB of binary STL).
pub const DEFAULT_MAX_TRIANGLES: u64 = 50_000_000;

/// The estimated state of the mesh between two stages.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct MeshEstimate {
    /// Triangles.
    pub triangles: f64,
    /// Surface area, mm².
    pub area_mm2: f64,
    /// Bounding box minimum corner, mm (a conservative box after rotations).
    pub bbox_min: [f64; 3],
    /// Bounding box maximum corner, mm.
    pub bbox_max: [f64; 3],
    /// Typical edge length, mm: the target after a remesh; else the input's mean edge as the
    /// texture stage measures it ([`sampled_mean_edge`]), carried through the stages that keep
    /// the triangles (repair, placement: the same edges to first order; `scale` multiplies it by
    /// its largest factor). Not the equilateral edge of the area per triangle: on CAD meshes
    /// (long slivers) that is several times shorter (a 256-triangle cylinder: 4.76 mm against a
    /// mean of 13.66 mm), and the plan would pass a texture the stage then refuses.
    pub edge_length: f64,
    /// Peak memory while the stage that produced this state ran, bytes.
    pub peak_bytes: f64,
    /// When the surface is piecewise planar (flat faces meeting at creases, a polyhedral CAD
    /// part), its smallest crease angle in degrees ([`planar::planar_crease_deg`]); `None` when
    /// it is not, or not known (after a texture or decimation). A remesh whose feature angle is
    /// below it takes the remesher's planar fast path, which needs far less memory. Kept by the
    /// stages that keep the faces' planes and angles (placement but a non-uniform scale,
    /// repair, check, remesh).
    pub planar_crease_deg: Option<f64>,
    /// The part's sizes whichever way it lies, ascending (mm;
    /// [`solidtex_texture::scale::principal_sizes`]), when known: measured on the input, kept by
    /// the stages that move or turn the part or keep its shape to within a tolerance, scaled by
    /// a uniform `scale`; `None` after a non-uniform one (the box's sides are used then). The
    /// scale checks of the plan use them, so that a part turned off the axes is judged before
    /// any work as the stage judges it (audit21 F13).
    pub sizes: Option<[f64; 3]>,
}

pub use solidtex_mesh::extent::f32_spacing;

impl MeshEstimate {
    /// The measured state of an input mesh.
    pub fn of_mesh(mesh: &Mesh) -> Self {
        Self::of_mesh_for(mesh, true)
    }

    /// [`MeshEstimate::of_mesh`], with the planarity test ([`planar::planar_crease_deg`], a pass
    /// over every edge) only when `planarity` asks for it; without it `planar_crease_deg` is
    /// `None` ("not known"), which only a remesh stage reads.
    pub fn of_mesh_for(mesh: &Mesh, planarity: bool) -> Self {
        let bb = mesh.bounding_box();
        let (bbox_min, bbox_max) = if bb.is_empty() {
            ([0.0; 3], [0.0; 3])
        } else {
            (bb.min.as_dvec3().to_array(), bb.max.as_dvec3().to_array())
        };
        let triangles = mesh.triangle_count() as f64;
        let area_mm2 = mesh.area();
        MeshEstimate {
            triangles,
            area_mm2,
            bbox_min,
            bbox_max,
            edge_length: sampled_mean_edge(mesh),
            peak_bytes: mesh_bytes(triangles),
            planar_crease_deg: if planarity {
                planar::planar_crease_deg(mesh)
            } else {
                None
            },
            sizes: (!bb.is_empty()).then(|| principal_sizes(mesh, bbox_min, bbox_max)),
        }
    }

    /// Bounding box size per axis, mm.
    pub fn size(&self) -> [f64; 3] {
        std::array::from_fn(|a| self.bbox_max[a] - self.bbox_min[a])
    }

    /// The same surface, with a new triangle count and peak memory `working_bytes_per_triangle ×
    /// max(before, after)` on top of the input and output meshes. The edge length is kept when
    /// the count is (the same triangles), else the equilateral edge of the new count.
    pub fn with_triangles(&self, triangles: f64, working_bytes_per_triangle: f64) -> Self {
        let peak = mesh_bytes(self.triangles)
            + mesh_bytes(triangles)
            + working_bytes_per_triangle * self.triangles.max(triangles);
        let edge_length = if triangles == self.triangles {
            self.edge_length
        } else {
            equilateral_edge(self.area_mm2, triangles)
        };
        MeshEstimate {
            triangles,
            edge_length,
            peak_bytes: peak,
            ..*self
        }
    }

    /// Binary STL size of this mesh, bytes.
    pub fn stl_bytes(&self) -> f64 {
        84.0 + STL_BYTES_PER_TRIANGLE * self.triangles
    }
}

/// Triangles of an equilateral tiling of `area_mm2` with edge `edge_length` (see module docs).
pub fn triangles_for_edge_length(area_mm2: f64, edge_length: f64) -> f64 {
    4.0 * area_mm2 / (3f64.sqrt() * edge_length * edge_length)
}

/// The edge of an equilateral tiling of `area_mm2` by `triangles` triangles (inverse of
/// [`triangles_for_edge_length`]); 0 for an empty mesh.
pub fn equilateral_edge(area_mm2: f64, triangles: f64) -> f64 {
    if triangles > 0.0 {
        (4.0 * area_mm2 / (3f64.sqrt() * triangles)).sqrt()
    } else {
        0.0
    }
}

/// Memory of a mesh of `triangles` triangles, bytes.
pub fn mesh_bytes(triangles: f64) -> f64 {
    MESH_BYTES_PER_TRIANGLE * triangles
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn remesh_estimate_matches_the_stl_rule_of_thumb() {
        // 1 cm² at l = 0.1 mm: 0.01 / 0.01 = 1 MB by the rule of thumb; the formula gives 1.15.
        let t = triangles_for_edge_length(100.0, 0.1);
        let mb = t * STL_BYTES_PER_TRIANGLE / 1e6;
        assert!((mb - 1.1547).abs() < 1e-3, "{mb}");
        // The study's cube: 2 400 mm² at 0.025 mm is "~8.9 M triangles".
        let t = triangles_for_edge_length(2400.0, 0.025);
        assert!((t / 1e6 - 8.87).abs() < 0.01, "{t}");
        assert!((equilateral_edge(2400.0, t) - 0.025).abs() < 1e-12);
    }

    #[test]
    fn estimate_of_a_cube() {
        let m = solidtex_mesh::primitives::box_mesh(
            solidtex_mesh::Vec3::ZERO,
            solidtex_mesh::Vec3::splat(20.0),
            11,
        );
        let e = MeshEstimate::of_mesh(&m);
        assert_eq!(e.triangles, 1452.0);
        assert!((e.area_mm2 - 2400.0).abs() < 1e-6);
        assert_eq!(e.size(), [20.0; 3]);
        assert_eq!(e.stl_bytes(), 84.0 + 50.0 * 1452.0);
        let after = e.with_triangles(2904.0, 100.0);
        assert_eq!(
            after.peak_bytes,
            18.0 * 1452.0 + 18.0 * 2904.0 + 100.0 * 2904.0
        );
    }
}

//! A short, cheap description of a mesh for reports: counts, box, area, volume.

use serde::Serialize;
use solidtex_mesh::Mesh;

/// Summary of a mesh (input or output of a run).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct MeshSummary {
    /// The file, when the mesh came from or went to one.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub file: Option<String>,
    /// Triangles.
    pub triangles: usize,
    /// Vertices.
    pub vertices: usize,
    /// Bounding box, mm.
    pub bbox: BoxSummary,
    /// Surface area, mm².
    pub area_mm2: f64,
    /// Signed enclosed volume, mm³ (meaningful for closed meshes).
    pub volume_mm3: f64,
}

/// An axis-aligned box, mm.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct BoxSummary {
    /// Minimum corner.
    pub min: [f64; 3],
    /// Maximum corner.
    pub max: [f64; 3],
    /// Size per axis.
    pub size: [f64; 3],
}

impl MeshSummary {
    /// Summarises `mesh` (linear time).
    pub fn of(mesh: &Mesh) -> Self {
        let bb = mesh.bounding_box();
        let (min, max) = if bb.is_empty() {
            ([0.0; 3], [0.0; 3])
        } else {
            // `+ 0.0`: no `-0.0` in the report (audit26b F3).
            (
                (bb.min.as_dvec3() + 0.0).to_array(),
                (bb.max.as_dvec3() + 0.0).to_array(),
            )
        };
        MeshSummary {
            file: None,
            triangles: mesh.triangle_count(),
            vertices: mesh.vertex_count(),
            bbox: BoxSummary {
                min,
                max,
                size: std::array::from_fn(|a| max[a] - min[a]),
            },
            area_mm2: mesh.area(),
            volume_mm3: mesh.signed_volume(),
        }
    }

    /// The same summary naming its file.
    pub fn with_file(mut self, file: impl Into<String>) -> Self {
        self.file = Some(file.into());
        self
    }
}

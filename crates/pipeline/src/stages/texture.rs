//! `texture`: glue to [`solidtex_texture::texture`].

use solidtex_mesh::{Mesh, Progress};

use crate::estimate::MeshEstimate;
use crate::stage::{StageError, StageOp, StageOutput, StageRole};

pub use solidtex_texture::TextureParams;

/// Working memory per triangle: direction, height and weight per vertex (half a vertex per
/// triangle), the smoothing query structure, and the displaced copy (a generous figure).
const TEXTURE_BYTES_PER_TRIANGLE: f64 = 100.0;

impl StageOp for TextureParams {
    fn role(&self) -> StageRole {
        StageRole::Texture
    }

    /// Displacement moves vertices and keeps triangles; the area grows with the relief, but by a
    /// factor the plan cannot know (it is bounded by the slopes of the pattern): kept as is.
    fn estimate(&self, before: &MeshEstimate) -> MeshEstimate {
        before.with_triangles(before.triangles, TEXTURE_BYTES_PER_TRIANGLE)
    }

    fn run(&self, mesh: Mesh, progress: &dyn Progress) -> Result<StageOutput, StageError> {
        let (out, report) = solidtex_texture::texture_owned(mesh, self, progress)
            .map_err(|e| StageError::Failed(e.into()))?;
        Ok(StageOutput::new(out, &report))
    }
}

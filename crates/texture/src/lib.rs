//! solidtex solid textures: procedural height fields `f(p)`, masks, and the texture stage.
//!
//! Each vertex moves to `p' = p + m(p)·f(p)·n(p)` (the study's direct solid texturing):
//! - `f` is a [`HeightField`]: a pure function of the position, one module per pattern under
//!   [`patterns`], chosen by [`Pattern`] (JSON `{"kind": "scales", ...}`);
//! - `n` is the displacement direction from `solidtex-setup`, smoothed near sharp edges on the
//!   scale of `max |f|` ([`DirectionSmoothing`]);
//! - `m ∈ [0, 1]` is the mask weight ([`masks::MaskParams`]; by default the bed face stays flat).
//!
//! [`texture`] is the stage. For later passes that reduce the displacement locally, the three
//! per-vertex arrays are exposed as a [`Field`] ([`displacement_field`]) and applied by [`apply`].
//!
//! Randomness: every random value is a seeded hash of a lattice cell ([`noise`]), never a
//! sequential generator, so the output is bit-identical for any thread count and vertex order.

mod displace;
pub mod frame;
pub mod guard;
mod guard_cert;
mod guard_crease;
mod guard_fold;
mod guard_join;
mod guard_runs;
mod guard_scan;
mod guard_sep;
mod guard_wall;
pub mod lattice;
pub mod masks;
pub mod noise;
pub mod patterns;
pub mod scale;
mod stage;

pub use frame::Frame;
pub use guard::{GuardParams, GuardReport};
pub use masks::MaskParams;
pub use patterns::Pattern;
pub use stage::{
    DirectionSmoothing, Field, TextureError, TextureParams, TextureReport, apply,
    displacement_field, texture, texture_owned,
};

use solidtex_mesh::Vec3;

/// A solid texture: the displacement `d = f(p)` in mm as a pure function of the position.
pub trait HeightField: Sync + Send {
    /// `f(p)` (mm; positive moves outwards along the normal).
    fn height(&self, p: Vec3) -> f32;
    /// `f` at each of `ps` into `out` (same length): exactly the values of
    /// [`height`](Self::height), bit for bit. Patterns override it to evaluate several points
    /// at once (SIMD lanes); the passes over all vertices call it on blocks.
    fn heights(&self, ps: &[Vec3], out: &mut [f32]) {
        assert_eq!(ps.len(), out.len());
        for (o, p) in out.iter_mut().zip(ps) {
            *o = self.height(*p);
        }
    }
    /// An upper bound of `|f|` over all of space (mm).
    fn max_abs_height(&self) -> f32;
    /// The smallest lateral feature the mesh must resolve (mm); the stage warns when the mean
    /// edge length exceeds a quarter of it.
    fn smallest_feature(&self) -> f32;
}

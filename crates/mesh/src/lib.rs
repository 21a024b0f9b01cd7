//! solidtex mesh core.
//!
//! The main type is [`Mesh`]: a flat indexed triangle mesh (`positions` + `triangles`), the one
//! shared currency between every solidtex stage. Algorithms that need adjacency build their own
//! private half-edge or corner table from it and flatten back into a [`Mesh`].
//!
//! Other modules:
//! - [`primitives`]: small procedural meshes (grid cube, sphere, cylinder, plate) for tests,
//!   fixtures and benchmarks.
//! - [`progress`]: the [`Progress`](progress::Progress) trait through which libraries report
//!   long-running work (they never print).
//! - [`params`]: the [`Validate`](params::Validate) convention shared by every stage's `Params`.

pub mod mesh;
pub mod params;
pub mod primitives;
pub mod progress;

pub use mesh::{Aabb, Mesh};
pub use progress::{NoProgress, Progress};

/// Re-export of the vector type used for positions, so downstream crates agree on one glam.
pub use glam::{DVec3, Vec3};

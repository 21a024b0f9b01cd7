//! solidtex mesh core.
//!
//! The main type is [`Mesh`]: a flat indexed triangle mesh (`positions` + `triangles`), the one
//! shared currency between every solidtex stage. Algorithms that need adjacency build their own
//! private half-edge or corner table from it and flatten back into a [`Mesh`].
//!
//! Other modules:
//! - [`primitives`]: small procedural meshes (grid cube, sphere, cylinder, plate) for tests,
//!   fixtures and benchmarks.
//! - [`progress`]: the [`Progress`] trait through which libraries report
//!   long-running work (they never print).
//! - [`params`]: the [`Validate`](params::Validate) convention shared by every stage's `Params`.
//! - [`predicates`]: exact orientation predicates on the stored `f32` coordinates.
//! - [`adjacency`]: linear-time edge table (faces per edge), vertex fans, components,
//!   degenerate-triangle classification — the pieces other stages reuse.
//! - [`topology`]: the [`Topology`](topology::Topology) report (`analyze`): open / non-manifold
//!   edges and vertices, winding, components with Euler characteristic and genus, degenerate and
//!   duplicate triangles.
//! - [`stats`]: edge-length and angle statistics.
//! - [`bvh`]: [`TriangleBvh`] on `obvhs` — closest point (optionally bounded or
//!   filtered), ray cast, box overlap.
//! - [`triangle`]: closest point on / ray hit of one triangle (`f64`).
//! - [`intersect`]: exact triangle–triangle intersection and the parallel mesh
//!   self-intersection query.
//! - [`check`](mod@check): the print-readiness verdict with reasons (`solidtex check`).
//! - [`extent`]: coordinates no printer can mean (a corrupt vertex, wrong units), named the
//!   same way by `check`, `repair` and `info`.
//! - [`bench`]: CPU-time and per-phase timing helpers for the benchmark binaries.
//! - [`order`]: spatially coherent triangle and vertex order (Morton curve), for output
//!   formats that compress.
//! - [`atomic_file`]: atomic replacement of an output file, shared by the STL, 3MF and PNG
//!   writers.
//!
//! Geometric decisions (degenerate, coplanar, intersecting) are exact: they use orientation
//! predicates on the stored `f32` coordinates, never a tolerance. Measurements (distances, areas,
//! volumes, angles) are computed in `f64`.
//!
//! ```
//! use solidtex_mesh::{CheckParams, TriangleBvh, Vec3, check, primitives};
//!
//! let cube = primitives::box_mesh(Vec3::ZERO, Vec3::splat(20.0), 11);
//! let report = check(&cube, &CheckParams::default());
//! assert!(report.print_ready, "{:?}", report.reasons);
//!
//! let bvh = TriangleBvh::build(&cube);
//! let hit = bvh.closest_point(Vec3::new(10.0, 10.0, 25.0)).unwrap();
//! assert!((hit.distance - 5.0).abs() < 1e-5 && hit.point.z == 20.0);
//! ```

pub mod adjacency;
pub mod atomic_file;
pub mod bench;
pub mod bvh;
pub mod check;
pub mod extent;
pub mod hausdorff;
pub mod intersect;
pub mod mesh;
pub mod nesting;
pub mod order;
pub mod params;
pub mod predicates;
pub mod primitives;
pub mod progress;
pub mod stats;
pub mod topology;
pub mod triangle;

pub use bvh::TriangleBvh;
pub use check::{CheckParams, CheckReport, check};
pub use mesh::{Aabb, Mesh, SignedVolume};
pub use progress::{NoProgress, Progress};

/// Re-export of the vector type used for positions, so downstream crates agree on one glam.
pub use glam::{DVec3, Vec3};

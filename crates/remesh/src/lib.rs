//! solidtex isotropic remeshing to a target edge length, feature-preserving, on the input surface.
//!
//! [`remesh`] turns any manifold triangle mesh (closed or open, from CAD exports or scans) into
//! one whose edges are all close to [`RemeshParams::edge_length`], with well-shaped triangles,
//! every vertex on the input surface, and sharp features (edges whose dihedral angle exceeds
//! [`RemeshParams::feature_angle`], and boundaries) kept exactly. It returns a [`RemeshReport`] of
//! what was achieved.
//!
//! The algorithm is the incremental scheme of
//! M. Botsch and L. Kobbelt, *A remeshing approach to multiresolution modeling*, Symposium on
//! Geometry Processing 2004: per iteration, split edges longer than 4/3·L, collapse edges shorter
//! than 4/5·L unless that creates an edge longer than 4/3·L, flip edges to equalise valences
//! (6 inside, 4 on a boundary), relax vertices tangentially and project them back onto the input.
//! Before the iterations a cheap refinement bisects the longest edge of every triangle
//! (M.-C. Rivara, *Mesh refinement processes based on the generalized bisection of simplices*,
//! SIAM J. Numer. Anal. 1984) in sweeps of decreasing threshold, so a 12-triangle cube starts the
//! iterations with edges within a factor √2 of L and bounded valences. Feature handling follows
//! the constrained variant of the scheme (feature vertices slide along their feature polylines,
//! corners are fixed) as in pmp-library's and CGAL's implementations.
//!
//! Modules, one concern each: `clean` (input clean-up: weld, tiny edges, caps), `surface` (input
//! analysis: adjacency, features, patches),
//! `table` (the private corner table), `ops` (split / collapse / flip with their checks),
//! `project` (patch- and line-restricted projection), `relax` (parallel tangential
//! relaxation), `passes` (the sweeps and the driver), `untangle` (the final self-intersection repair), `stats` (the report's measurements), `planar` (the
//! lattice + constrained Delaunay fast path for all-planar inputs).

mod clean;
mod lines;
mod ops;
mod params;
mod passes;
mod planar;
mod project;
mod relax;
mod reorder;
mod stats;
mod surface;
mod table;
mod untangle;
mod untangle_topo;

pub use params::{PlanarMode, RemeshParams};
pub use stats::{EdgeLengthStats, RemeshReport};

use solidtex_mesh::params::{InvalidParam, Validate};
use solidtex_mesh::{Mesh, Progress};

/// Remeshes `mesh` isotropically to `params.edge_length`, keeping sharp features, with every
/// vertex on the input surface. The input must be an oriented manifold (closed or open); exactly
/// coincident vertices are welded and triangles with a repeated corner dropped first.
///
/// With [`PlanarMode::Auto`], an input whose every patch is planar (a polyhedral CAD part) is
/// meshed directly by the `planar` module (its report then says `iterations: 0`); with
/// [`PlanarMode::Mixed`], closed inputs with planar and curved patches are split (curved part
/// iterated, planar patches meshed around it), and with `Auto` too when a planar patch is fanned
/// from an inner vertex of more than 64 triangles (a finely segmented CAD cylinder's cap);
/// anything else, or a result that fails its own checks, goes through the incremental iterations.
pub fn remesh(
    mesh: &Mesh,
    params: &RemeshParams,
    progress: &dyn Progress,
) -> Result<(Mesh, RemeshReport), RemeshError> {
    params.validate()?;
    if let Some(limit) = params.max_triangles {
        let estimate = estimate_triangles(mesh.area(), params.edge_length);
        if estimate > limit {
            return Err(RemeshError::TooManyTriangles {
                estimate,
                limit,
                edge_length: params.edge_length,
            });
        }
    }
    let mut analysed = None;
    if params.planar != PlanarMode::Off {
        match planar::remesh_planar(mesh, params, progress)? {
            planar::Planar::Meshed(out, report) => return Ok((out, report)),
            planar::Planar::Declined(surface) => analysed = Some(surface),
        }
    }
    passes::remesh_reusing(mesh, params, progress, analysed)
}

/// The planar fast path with its band (in lattice spacings) and relaxation rounds given, for
/// the benchmark's parameter sweeps only; `Ok(None)` when it does not apply.
#[doc(hidden)]
pub fn remesh_planar_experiment(
    mesh: &Mesh,
    params: &RemeshParams,
    band: f64,
    relax_rounds: u32,
) -> Result<Option<(Mesh, RemeshReport)>, RemeshError> {
    params.validate()?;
    planar::remesh_planar_with(mesh, params, &solidtex_mesh::NoProgress, band, relax_rounds)
}

/// Estimated number of output triangles for a surface of `area_mm2` remeshed to edge length
/// `edge_length` (mm): the area divided by that of an equilateral triangle of side L
/// (√3/4·L²). Used by the pipeline's budget guard before any work is done.
pub fn estimate_triangles(area_mm2: f64, edge_length: f32) -> u64 {
    let l = edge_length as f64;
    if !l.is_finite() || l <= 0.0 || !area_mm2.is_finite() || area_mm2 <= 0.0 {
        return 0;
    }
    (area_mm2 / (3f64.sqrt() / 4.0 * l * l)).ceil() as u64
}

/// Why remeshing failed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum RemeshError {
    /// A parameter is out of range.
    #[error("invalid remesh parameter: {0}")]
    Invalid(#[from] InvalidParam),
    /// The mesh has no triangle with three distinct corners.
    #[error("the mesh has no non-degenerate triangle")]
    EmptyMesh,
    /// The input is not an oriented 2-manifold (with or without boundary).
    #[error(
        "the mesh is not an oriented manifold: {what}, the first at ({:.4}, {:.4}, {:.4}) mm \
         ({count} found); the repair stage fixes most such defects",
        .at[0], .at[1], .at[2]
    )]
    NonManifold {
        /// How many offending elements were found (at least this many).
        count: usize,
        /// What kind of defect.
        what: &'static str,
        /// Position (mm) of the first offending vertex (an end of the edge, or the bow-tie).
        at: [f32; 3],
    },
    /// The estimated output exceeds `max_triangles`.
    #[error(
        "remeshing to {edge_length} mm would give about {estimate} triangles, over the limit of {limit}"
    )]
    TooManyTriangles {
        /// Estimated output triangle count ([`estimate_triangles`]).
        estimate: u64,
        /// The configured limit.
        limit: u64,
        /// The requested edge length, mm.
        edge_length: f32,
    },
}

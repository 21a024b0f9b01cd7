//! The planar fast path: inputs whose every patch (region bounded by feature edges) is planar,
//! that is polyhedral CAD parts, are meshed directly instead of iterated.
//!
//! Passes: analyse the input (`layout`: planar patches, feature polylines cut into straight runs,
//! each run subdivided once into `round(length / L)` equal segments whose points both
//! neighbouring patches share, so the result is conforming and watertight by construction);
//! mesh every patch in parallel in its own 2-D frame (`patch`: a hexagonal lattice of spacing ≈ L,
//! `lattice`, minus the points within a band of the boundary, then spade's constrained Delaunay
//! triangulation, keeping the triangles inside the patch by parity across constraint edges;
//! `relax`: a few rounds of tangential relaxation of the seam band, each followed by a fresh
//! triangulation); lift back onto the exact plane; check the result's topology against the
//! input's; measure the report like the iterative path.
//!
//! Constrained Delaunay triangulation: L. P. Chew, *Constrained Delaunay triangulations*,
//! Algorithmica 4, 1989; the implementation is the `spade` crate's bulk loader.

mod lattice;
mod layout;
mod mixed;
mod patch;
mod relax;

use rayon::prelude::*;
use solidtex_mesh::{Mesh, Progress, Vec3};

use crate::stats::{EdgeLengthStats, RemeshReport, angle_stats};
use crate::surface::Surface;
use crate::{PlanarMode, RemeshError, RemeshParams};
use layout::Layout;
use patch::{EdgeSums, PatchMesh, mesh_patch};

/// Lattice points closer than this to the boundary (in units of the lattice spacing) are
/// dropped: the boundary rows then form triangles close to equilateral. Measured on the study
/// cube (docs/remesh.md).
const BAND: f64 = 0.6;

/// Rounds of seam-band relaxation (each followed by a re-triangulation).
const RELAX_ROUNDS: u32 = 1;

/// Meshes `mesh` by the planar fast path, or `Ok(None)` when it does not apply (some patch is
/// not planar) or its result fails the topology check; errors are those of the input analysis.
pub(crate) fn remesh_planar(
    mesh: &Mesh,
    params: &RemeshParams,
    progress: &dyn Progress,
) -> Result<Option<(Mesh, RemeshReport)>, RemeshError> {
    remesh_planar_with(mesh, params, progress, BAND, RELAX_ROUNDS)
}

/// [`remesh_planar`] with the band and relaxation rounds given (for measurements).
pub(crate) fn remesh_planar_with(
    mesh: &Mesh,
    params: &RemeshParams,
    progress: &dyn Progress,
    band: f64,
    relax_rounds: u32,
) -> Result<Option<(Mesh, RemeshReport)>, RemeshError> {
    let l = params.edge_length as f64;
    progress.phase("remesh: analyse input (planar)", None);
    // The same input clean-up (tolerance 1e-3·L) as the iterative path, so both see one surface.
    let surface = Surface::build(mesh, params.feature_angle, 1e-3 * l)?;
    let Some(layout) = Layout::analyse(&surface, params.feature_angle, l) else {
        return Ok(None);
    };
    if layout.patches.iter().any(|p| !p.planar) {
        if params.planar != PlanarMode::Mixed {
            return Ok(None);
        }
        return mixed::remesh_mixed(mesh, &surface, layout, params, progress, band, relax_rounds);
    }
    progress.phase(
        "remesh: mesh planar patches",
        Some(layout.patches.len() as u64),
    );
    let patches: Option<Vec<PatchMesh>> = layout
        .patches
        .par_iter()
        .map(|p| {
            let m = mesh_patch(&layout, p, l, band, relax_rounds);
            progress.advance(1);
            m
        })
        .collect();
    let Some(patches) = patches else {
        return Ok(None);
    };
    let (out, run_edges) = assemble(&layout, &patches);
    if !topology_matches(&surface, &out, &layout) || !area_matches(mesh, &out) {
        return Ok(None);
    }
    progress.phase("remesh: measure", None);
    let edges = patches
        .iter()
        .fold(run_edges, |acc, p| acc.merge(p.inner_edges));
    let mean = edges.sum / edges.n.max(1) as f64;
    let std = (edges.sum2 / edges.n.max(1) as f64 - mean * mean)
        .max(0.0)
        .sqrt();
    let (min_angle_deg, angle_p01_deg) = angle_stats(&out);
    let report = RemeshReport {
        triangles_in: mesh.triangle_count(),
        triangles_out: out.triangle_count(),
        edge_length: EdgeLengthStats {
            mean,
            std,
            min: edges.min,
            max: edges.max,
        },
        min_angle_deg,
        angle_p01_deg,
        max_deviation: max_deviation(&out, &surface, 0.1 * params.edge_length),
        iterations: 0,
        feature_edges: run_edges.n,
        feature_corners: layout.corners,
        degenerate_dropped: surface.dropped_degenerate,
        input_self_intersecting_pairs: None,
        untangle_pairs_before: None,
        self_intersecting_pairs: None,
        untangled_vertices: None,
        untangle_splits: None,
    };
    Ok(Some((out, report)))
}

/// The patches tile the input's faces exactly, so the areas agree to rounding. The topology check
/// alone would accept a patch whose inside/outside flood went wrong in a way that keeps the
/// Euler characteristic (a region covered twice, or a hole filled while another face is left
/// out); this costs one pass over the triangles.
fn area_matches(input: &Mesh, out: &Mesh) -> bool {
    let (a, b) = (input.area(), out.area());
    (a - b).abs() <= 1e-5 * a.max(f64::MIN_POSITIVE)
}

/// Global points (input vertices that are used, run points) then every patch's interior points;
/// returns the mesh and the statistics of the run edges (each counted once).
fn assemble(layout: &Layout, patches: &[PatchMesh]) -> (Mesh, EdgeSums) {
    // Only fixed points on runs survive: input vertices inside patches are not output.
    let mut remap = vec![u32::MAX; layout.pos.len()];
    let mut positions: Vec<Vec3> = Vec::new();
    let mut run_edges = EdgeSums::default();
    for r in 0..layout.runs.len() as u32 {
        let pts = layout.run_points(r);
        for &g in pts {
            if remap[g as usize] == u32::MAX {
                remap[g as usize] = positions.len() as u32;
                positions.push(layout.pos[g as usize].as_vec3());
            }
        }
        for w in pts.windows(2) {
            run_edges.add((layout.pos[w[0] as usize] - layout.pos[w[1] as usize]).length());
        }
    }
    let total: usize = patches.iter().map(|p| p.interior.len()).sum();
    positions.reserve(total);
    let mut triangles = Vec::with_capacity(patches.iter().map(|p| p.tris.len()).sum());
    for p in patches {
        let base = positions.len() as u32;
        let nb = p.boundary.len() as u32;
        positions.extend(p.interior.iter().map(|q| q.as_vec3()));
        triangles.extend(p.tris.iter().map(|t| {
            t.map(|i| {
                if i < nb {
                    remap[p.boundary[i as usize] as usize]
                } else {
                    base + i - nb
                }
            })
        }));
    }
    (Mesh::new(positions, triangles), run_edges)
}

/// The output must be an oriented manifold with the input's boundary runs as its only boundary
/// and the input's Euler characteristic: a cheap check (CSR of outgoing half-edges) that the
/// per-patch triangulations fit together.
pub(crate) fn topology_matches(s: &Surface, out: &Mesh, layout: &Layout) -> bool {
    let nv = out.positions.len();
    let mut off = vec![0u32; nv + 1];
    for t in &out.triangles {
        for &v in t {
            off[v as usize + 1] += 1;
        }
    }
    for v in 0..nv {
        off[v + 1] += off[v];
    }
    if off.windows(2).any(|w| w[0] == w[1]) {
        return false; // an unreferenced vertex
    }
    let mut fill = off.clone();
    let mut heads = vec![0u32; off[nv] as usize];
    for t in &out.triangles {
        for k in 0..3 {
            let a = t[k] as usize;
            heads[fill[a] as usize] = t[(k + 1) % 3];
            fill[a] += 1;
        }
    }
    let out_of = |a: u32| &heads[off[a as usize] as usize..off[a as usize + 1] as usize];
    let counts = (0..nv as u32)
        .into_par_iter()
        .map(|a| {
            let mine = out_of(a);
            let mut boundary = 0usize;
            for (i, &b) in mine.iter().enumerate() {
                if mine[..i].contains(&b) {
                    return None; // the same directed edge twice
                }
                if !out_of(b).contains(&a) {
                    boundary += 1;
                }
            }
            Some(boundary)
        })
        .try_reduce(|| 0, |x, y| Some(x + y));
    let Some(boundary) = counts else {
        return false;
    };
    let expected: usize = layout
        .runs
        .iter()
        .filter(|r| r.boundary)
        .map(|r| r.count as usize - 1)
        .sum();
    let euler = |v: usize, f: usize, b: usize| v as i64 - ((3 * f + b) / 2) as i64 + f as i64;
    let used_in = {
        let mut used = vec![false; s.pos.len()];
        for t in &s.tris {
            for &v in t {
                used[v as usize] = true;
            }
        }
        used.iter().filter(|u| **u).count()
    };
    let boundary_in = s.opp.iter().filter(|&&o| o == crate::surface::NONE).count();
    boundary == expected
        && euler(nv, out.triangles.len(), boundary) == euler(used_in, s.tris.len(), boundary_in)
}

/// Largest distance of an output vertex (as stored, f32) from the whole input surface, by the
/// BVH: the same measurement as the iterative path's report.
pub(crate) fn max_deviation(out: &Mesh, s: &Surface, near: f32) -> f64 {
    out.positions
        .par_iter()
        .map(|&p| {
            let hit = s
                .bvh
                .closest_point_within(p, near)
                .or_else(|| s.bvh.closest_point(p));
            hit.map_or(0.0, |c| c.distance as f64)
        })
        .reduce(|| 0.0, f64::max)
}

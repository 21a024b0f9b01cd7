//! The planar fast path: inputs whose every patch (region bounded by feature edges) is planar,
//! that is polyhedral CAD parts, are meshed directly instead of iterated.
//!
//! Passes: analyse the input (`layout`: planar patches, feature polylines cut into straight runs,
//! each run subdivided once into `round(length / L)` equal segments whose points both
//! neighbouring patches share, so the result is conforming and watertight by construction);
//! mesh every patch in parallel in its own 2-D frame (`patch`: a hexagonal lattice of spacing ≈ L,
//! `lattice`, minus the points within a band of the boundary; `interior`: the lattice triangles
//! far from the boundary written down directly, they are the triangulation's own; spade's
//! constrained Delaunay triangulation of the rest, the band along the boundary, keeping the
//! triangles inside the patch by parity across constraint edges; `relax`: a few rounds of
//! tangential relaxation of the seam band, each followed by a fresh triangulation of the band);
//! lift back onto the exact plane; check the result's topology against the input's; measure the
//! report like the iterative path.
//!
//! Constrained Delaunay triangulation: L. P. Chew, *Constrained Delaunay triangulations*,
//! Algorithmica 4, 1989; the implementation is the `spade` crate's bulk loader.

mod interior;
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

/// What the planar fast path did with an input. One value per remesh, moved once: the size of
/// the surface variant does not matter.
#[allow(clippy::large_enum_variant)]
pub(crate) enum Planar {
    /// The output and its report.
    Meshed(Mesh, RemeshReport),
    /// The path does not apply (some patch is not planar) or its result failed the topology
    /// check; the surface it analysed, from which the iterative path makes its own
    /// ([`Surface::rebuild_at`]).
    Declined(Surface),
}

/// Meshes `mesh` by the planar fast path, or declines (see [`Planar`]); errors are those of the
/// input analysis.
pub(crate) fn remesh_planar(
    mesh: &Mesh,
    params: &RemeshParams,
    progress: &dyn Progress,
) -> Result<Planar, RemeshError> {
    remesh_planar_in(mesh, params, progress, BAND, RELAX_ROUNDS)
}

/// [`remesh_planar`] with the band and relaxation rounds given (for measurements); `Ok(None)`
/// when it declines.
pub(crate) fn remesh_planar_with(
    mesh: &Mesh,
    params: &RemeshParams,
    progress: &dyn Progress,
    band: f64,
    relax_rounds: u32,
) -> Result<Option<(Mesh, RemeshReport)>, RemeshError> {
    Ok(
        match remesh_planar_in(mesh, params, progress, band, relax_rounds)? {
            Planar::Meshed(out, report) => Some((out, report)),
            Planar::Declined(_) => None,
        },
    )
}

fn remesh_planar_in(
    mesh: &Mesh,
    params: &RemeshParams,
    progress: &dyn Progress,
    band: f64,
    relax_rounds: u32,
) -> Result<Planar, RemeshError> {
    let l = params.edge_length as f64;
    progress.phase("remesh: analyse input (planar)", None);
    // A tighter clean-up (1e-3·L) than the iterative path's L/50
    // (`passes::clean_up_tolerance`): the two surfaces are the same only when neither clean-up
    // merges or flips anything (`Surface::rebuild_at`, when this path declines).
    let surface = Surface::build(mesh, params.feature_angle, 1e-3 * l)?;
    // A curved patch is meshed here only by the mixed split: with `Auto`, only around a fanned
    // planar patch ([`has_centre_fan`]).
    let curved_ok = || params.planar == PlanarMode::Mixed || has_centre_fan(&surface);
    let Some(layout) = Layout::analyse(&surface, params.feature_angle, l, curved_ok) else {
        return Ok(Planar::Declined(surface));
    };
    if layout.patches.iter().any(|p| !p.planar) {
        return Ok(
            match mixed::remesh_mixed(mesh, &surface, layout, params, progress, band, relax_rounds)?
            {
                Some((out, report)) => Planar::Meshed(out, report),
                None => Planar::Declined(surface),
            },
        );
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
        return Ok(Planar::Declined(surface));
    };
    let (out, run_edges) = assemble(&layout, &patches);
    if !topology_matches(&surface, &out, &layout) || !area_matches(mesh, &out) {
        return Ok(Planar::Declined(surface));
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
        folded_edges: crate::stats::folded_edges_mesh(&out),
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
        untangle_changes: None,
        warnings: Vec::new(),
    };
    Ok(Planar::Meshed(out, report))
}

/// A planar patch has an inner vertex of more than this many triangles: the centre of a CAD
/// fan (a cylinder's cap exported at 1 000 segments). The iterations never recover from it
/// (audit15 C12: 0.04° slivers around the centre, and a cap 12 times over-refined at r 3 with
/// 600 segments); ordinary meshes have 4–12 triangles per vertex.
const CENTRE_FAN: usize = 64;

/// Whether `s` has a planar patch fanned from an inner vertex (see [`CENTRE_FAN`]): with
/// [`PlanarMode::Auto`] such a mixed input takes the mixed split, whose planar patches are
/// meshed from their outline alone, and iterates everything only if that does not check out.
fn has_centre_fan(s: &Surface) -> bool {
    (0..s.pos.len() as u32).any(|v| {
        let fan = s.tris_around(v);
        fan.len() > CENTRE_FAN
            && s.vkind[v as usize] == crate::surface::Kind::Smooth
            && s.patch_plane[s.tri_patch[fan[0] as usize] as usize].is_some()
    })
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
    // Every patch fills its own slices of the output, in parallel (this was serial, ~8 % of the
    // wall time at 7 M triangles); the layout is the same as appending patch by patch.
    let fixed = positions.len();
    positions.resize(
        fixed + patches.iter().map(|p| p.interior.len()).sum::<usize>(),
        Vec3::ZERO,
    );
    let mut triangles = vec![[0u32; 3]; patches.iter().map(|p| p.tris.len()).sum()];
    let mut jobs = Vec::with_capacity(patches.len());
    let (mut pos_rest, mut tri_rest) = (&mut positions[fixed..], &mut triangles[..]);
    let mut base = fixed as u32;
    for p in patches {
        let (pos_p, pos_next) = std::mem::take(&mut pos_rest).split_at_mut(p.interior.len());
        let (tri_p, tri_next) = std::mem::take(&mut tri_rest).split_at_mut(p.tris.len());
        jobs.push((p, base, pos_p, tri_p));
        base += p.interior.len() as u32;
        (pos_rest, tri_rest) = (pos_next, tri_next);
    }
    jobs.into_par_iter().for_each(|(p, base, pos_p, tri_p)| {
        for (o, q) in pos_p.iter_mut().zip(&p.interior) {
            *o = q.as_vec3();
        }
        let nb = p.boundary.len() as u32;
        for (o, t) in tri_p.iter_mut().zip(&p.tris) {
            *o = t.map(|i| {
                if i < nb {
                    remap[p.boundary[i as usize] as usize]
                } else {
                    base + i - nb
                }
            });
        }
    });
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

/// Vertices per chunk of [`max_deviation`]'s passes: fixed, so which vertex bounds which does
/// not depend on the thread count.
const DEVIATION_CHUNK: usize = 4096;

/// Largest distance of an output vertex (as stored, f32) from the whole input surface: exactly
/// the maximum of one BVH closest-point query per vertex (the iterative path's measurement),
/// with far fewer queries. Consecutive output vertices are neighbours (runs, then lattice rows),
/// so the triangle the last query found usually holds the next vertex's closest point too: the
/// distance to it (`bound`, computed as the BVH computes it) is never below the BVH's answer,
/// and equal to it when that triangle is the nearest. Pass 1 queries the BVH only where that
/// closest point is on the triangle's outline (or no query was made yet in the chunk) and keeps
/// the largest exact distance `m` and the largest bound; if some bound exceeds `m`, pass 2
/// queries those vertices, largest bound first, until the next bound is at most the running
/// maximum (session 5: the per-vertex query was ~30 % of the 350 MB case's remesh).
pub(crate) fn max_deviation(out: &Mesh, s: &Surface, near: f32) -> f64 {
    let exact = |p: Vec3| {
        s.bvh
            .closest_point_within(p, near)
            .or_else(|| s.bvh.closest_point(p))
    };
    let corner = |v: u32| s.pos[v as usize].as_vec3().as_dvec3();
    let bound = |p: Vec3, t: u32| {
        let [a, b, c] = s.tris[t as usize].map(corner);
        let pd = p.as_dvec3();
        let (q, bary) = solidtex_mesh::triangle::closest_point_on_triangle(pd, a, b, c);
        bary.iter()
            .all(|&x| x > 0.0)
            .then(|| (q - pd).length() as f32 as f64)
    };
    // One chunk: `on_bound(vertex, bound)` for every vertex that got only a bound; returns the
    // largest exact distance.
    let scan = |first: usize, chunk: &[Vec3], on_bound: &mut dyn FnMut(usize, f64)| {
        let (mut m, mut hint) = (0.0f64, None);
        for (k, &p) in chunk.iter().enumerate() {
            if let Some(u) = hint.and_then(|t| bound(p, t)) {
                on_bound(first + k, u);
            } else if let Some(hit) = exact(p) {
                m = m.max(hit.distance as f64);
                hint = Some(hit.triangle);
            }
        }
        m
    };
    let (m, largest_bound) = out
        .positions
        .par_chunks(DEVIATION_CHUNK)
        .enumerate()
        .map(|(c, chunk)| {
            let mut b = 0.0f64;
            let m = scan(c * DEVIATION_CHUNK, chunk, &mut |_, u| b = b.max(u));
            (m, b)
        })
        .reduce(|| (0.0, 0.0), |x, y| (x.0.max(y.0), x.1.max(y.1)));
    if largest_bound <= m {
        return m;
    }
    let mut pending: Vec<(f64, usize)> = out
        .positions
        .par_chunks(DEVIATION_CHUNK)
        .enumerate()
        .flat_map_iter(|(c, chunk)| {
            let mut over = Vec::new();
            scan(c * DEVIATION_CHUNK, chunk, &mut |v, u| {
                if u > m {
                    over.push((u, v));
                }
            });
            over
        })
        .collect();
    pending.par_sort_unstable_by(|x, y| y.0.total_cmp(&x.0).then(x.1.cmp(&y.1)));
    let mut m = m;
    for batch in pending.chunks(DEVIATION_CHUNK) {
        if batch[0].0 <= m {
            break;
        }
        let got = batch
            .par_iter()
            .filter(|&&(u, _)| u > m)
            .map(|&(_, v)| exact(out.positions[v]).map_or(0.0, |c| c.distance as f64))
            .reduce(|| 0.0, f64::max);
        m = m.max(got);
    }
    m
}

#[cfg(test)]
mod tests {
    use super::*;
    use solidtex_mesh::primitives;

    /// The hinted maximum is exactly the maximum of one BVH query per vertex: points over a
    /// tilted box's faces in runs of neighbours (as the output is ordered), off the surface by
    /// pseudo-random amounts, a few far off.
    #[test]
    fn max_deviation_equals_one_query_per_vertex() {
        let rot = glam::Quat::from_euler(glam::EulerRot::XYZ, 0.3, 0.5, 0.7);
        let mut input = primitives::box_mesh(Vec3::ZERO, Vec3::splat(10.0), 3);
        for p in &mut input.positions {
            *p = rot * *p;
        }
        let s = Surface::build(&input, 45.0, 1e-4).expect("surface");
        let mut state = 0x9E37_79B9_7F4A_7C15u64;
        let mut rnd = move || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            (state >> 11) as f64 / (1u64 << 53) as f64
        };
        let mut pts = Vec::new();
        for t in 0..input.triangle_count() {
            let [a, b, c] = input.corners_f64(t);
            let n = (b - a).cross(c - a).normalize();
            for i in 0..40 {
                for j in 0..40 - i {
                    let (u, v) = ((i as f64 + 0.3) / 41.0, (j as f64 + 0.3) / 41.0);
                    let off = if rnd() < 0.001 { 0.7 } else { 1e-3 * rnd() };
                    let sign = if rnd() < 0.5 { -1.0 } else { 1.0 };
                    pts.push((a + (b - a) * u + (c - a) * v + n * (sign * off)).as_vec3());
                }
            }
        }
        assert!(pts.len() > 10 * DEVIATION_CHUNK);
        let out = Mesh::new(pts, Vec::new());
        let near = 0.01;
        let brute = out
            .positions
            .iter()
            .map(|&p| {
                let hit = s
                    .bvh
                    .closest_point_within(p, near)
                    .or_else(|| s.bvh.closest_point(p));
                hit.map_or(0.0, |c| c.distance as f64)
            })
            .fold(0.0, f64::max);
        assert!(brute > 0.5);
        assert_eq!(max_deviation(&out, &s, near), brute);
        // Without the far points the maximum is one of the small offsets.
        let near_only = Mesh::new(
            out.positions
                .iter()
                .copied()
                .filter(|&p| s.bvh.closest_point(p).is_some_and(|c| c.distance < 0.01))
                .collect(),
            Vec::new(),
        );
        let brute = near_only
            .positions
            .iter()
            .map(|&p| s.bvh.closest_point(p).map_or(0.0, |c| c.distance as f64))
            .fold(0.0, f64::max);
        assert_eq!(max_deviation(&near_only, &s, near), brute);
    }
}

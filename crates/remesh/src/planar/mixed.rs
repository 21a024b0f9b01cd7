//! Mixed inputs (planar and curved patches): the curved part goes through the iterations on
//! its own (a submesh whose boundary is the planar/curved interface), then every planar patch
//! is meshed by the lattice + constrained Delaunay path with the curved part's boundary points
//! as its points on the interface, so the two parts share those vertices exactly.
//!
//! Everything that could go wrong is checked and answered by `None` (the caller then iterates
//! over the whole input): an interface run whose ends are not both kept by the iterations or
//! whose points do not chain along it, a patch triangulation that disagrees with its boundary,
//! a result whose topology differs from the input's.

use glam::DVec3;
use rayon::prelude::*;
use solidtex_mesh::{Mesh, Progress, Vec3};

use super::layout::{Layout, Run};
use super::patch::{PatchMesh, mesh_patch};
use super::{max_deviation, topology_matches};
use crate::stats::{EdgeLengthStats, RemeshReport, angle_stats};
use crate::surface::{NONE, Surface};
use crate::{PlanarMode, RemeshError, RemeshParams};

/// Below this share of planar area the split costs more than it saves (measured,
/// docs/remesh.md): iterate over everything.
pub(crate) const MIN_PLANAR_SHARE: f64 = 0.2;

/// More junctions missing from the curved part's boundary than this: fall back.
const MAX_MISSING_JUNCTIONS: usize = 16;

/// Remeshes a closed input with both planar and curved patches; `Ok(None)` if the split does
/// not apply or does not check out.
pub(crate) fn remesh_mixed(
    mesh: &Mesh,
    s: &Surface,
    mut layout: Layout,
    params: &RemeshParams,
    progress: &dyn Progress,
    band: f64,
    relax_rounds: u32,
) -> Result<Option<(Mesh, RemeshReport)>, RemeshError> {
    let l = params.edge_length as f64;
    let total: f64 = layout.patches.iter().map(|p| p.area).sum();
    let planar: f64 = layout
        .patches
        .iter()
        .filter(|p| p.planar)
        .map(|p| p.area)
        .sum();
    if s.opp.contains(&NONE) || planar < MIN_PLANAR_SHARE * total {
        return Ok(None);
    }
    let sub = curved_submesh(s, &layout);
    let iterate = RemeshParams {
        planar: PlanarMode::Off,
        max_triangles: None,
        ..params.clone()
    };
    let Ok((mut curved, curved_report)) = crate::passes::remesh(&sub, &iterate, progress) else {
        return Ok(None);
    };
    let Some(curved_global) = adopt_interface(s, &mut layout, &mut curved, l) else {
        return Ok(None);
    };
    progress.phase("remesh: mesh planar patches", None);
    let patches: Option<Vec<(usize, PatchMesh)>> = layout
        .patches
        .par_iter()
        .enumerate()
        .filter(|(_, p)| p.planar)
        .map(|(i, p)| mesh_patch(&layout, p, l, band, relax_rounds).map(|m| (i, m)))
        .collect();
    let Some(patches) = patches else {
        return Ok(None);
    };
    let (out, seam) = assemble(&layout, &patches, &curved, &curved_global);
    if !topology_matches(s, &out, &layout) || seam_intersects(&out, &seam) {
        return Ok(None);
    }
    progress.phase("remesh: measure", None);
    let e = solidtex_mesh::stats::edge_length_stats(&out);
    let (min_angle_deg, angle_p01_deg) = angle_stats(&out);
    let own_run_edges: usize = used_runs(&layout, &patches)
        .iter()
        .filter(|&&r| !layout.runs[r as usize].interface)
        .map(|&r| layout.runs[r as usize].count as usize - 1)
        .sum();
    let report = RemeshReport {
        triangles_in: mesh.triangle_count(),
        triangles_out: out.triangle_count(),
        edge_length: EdgeLengthStats {
            mean: e.mean,
            std: e.std,
            min: e.min,
            max: e.max,
        },
        min_angle_deg,
        angle_p01_deg,
        folded_edges: crate::stats::folded_edges_mesh(&out),
        // The planar part's triangles lie in their faces (its vertices measure it); the curved
        // part's surface measure is against its share of the input, an upper bound.
        max_deviation: max_deviation(&out, s, 0.1 * params.edge_length)
            .max(curved_report.max_deviation),
        iterations: curved_report.iterations,
        feature_edges: own_run_edges + curved_report.feature_edges,
        feature_corners: layout.corners,
        degenerate_dropped: s.dropped_degenerate,
        input_self_intersecting_pairs: None,
        untangle_pairs_before: None,
        self_intersecting_pairs: None,
        untangled_vertices: None,
        untangle_splits: None,
        untangle_changes: None,
        warnings: Vec::new(),
    };
    Ok(Some((out, report)))
}

/// The triangles of the curved patches, with their own vertex numbering.
fn curved_submesh(s: &Surface, layout: &Layout) -> Mesh {
    let mut remap = vec![NONE; s.pos.len()];
    let mut positions = Vec::new();
    let mut triangles = Vec::new();
    for (t, tri) in s.tris.iter().enumerate() {
        if layout.patches[layout.tri_patch[t] as usize].planar {
            continue;
        }
        triangles.push(tri.map(|v| {
            if remap[v as usize] == NONE {
                remap[v as usize] = positions.len() as u32;
                positions.push(s.pos[v as usize].as_vec3());
            }
            remap[v as usize]
        }));
    }
    Mesh::new(positions, triangles)
}

fn key(p: Vec3) -> [u32; 3] {
    [p.x + 0.0, p.y + 0.0, p.z + 0.0].map(f32::to_bits)
}

/// Directed boundary edges (a → b without b → a) of `m`.
fn boundary_edges(m: &Mesh) -> Vec<[u32; 2]> {
    let nv = m.positions.len();
    let mut off = vec![0u32; nv + 1];
    for t in &m.triangles {
        for &v in t {
            off[v as usize + 1] += 1;
        }
    }
    for v in 0..nv {
        off[v + 1] += off[v];
    }
    let mut fill = off.clone();
    let mut heads = vec![0u32; off[nv] as usize];
    for t in &m.triangles {
        for k in 0..3 {
            heads[fill[t[k] as usize] as usize] = t[(k + 1) % 3];
            fill[t[k] as usize] += 1;
        }
    }
    let out_of = |a: usize| &heads[off[a] as usize..off[a + 1] as usize];
    (0..nv)
        .flat_map(|a| out_of(a).iter().map(move |&b| [a as u32, b]))
        .filter(|&[a, b]| !out_of(b as usize).contains(&a))
        .collect()
}

/// Puts input vertex `j` (a junction: the end of a planar/planar crease on the interface)
/// into the curved part's boundary when the iterations did not keep it: the nearest boundary
/// edge is split there, or its nearer end moved there when that is within a quarter of the
/// edge. Returns the curved vertex now at `j`.
fn insert_junction(curved: &mut Mesh, boundary: &[[u32; 2]], j: DVec3, near: f64) -> Option<u32> {
    let seg_dist = |e: &[u32; 2]| {
        let (a, b) = (
            curved.positions[e[0] as usize].as_dvec3(),
            curved.positions[e[1] as usize].as_dvec3(),
        );
        let ab = b - a;
        let t = ((j - a).dot(ab) / ab.length_squared()).clamp(0.0, 1.0);
        ((a + ab * t - j).length(), t)
    };
    let (e, (d, t)) = boundary
        .iter()
        .map(|e| (*e, seg_dist(e)))
        .min_by(|x, y| x.1.0.total_cmp(&y.1.0))?;
    if d > near {
        return None;
    }
    let [a, b] = e;
    let face = curved
        .triangles
        .iter()
        .position(|tri| (0..3).any(|k| tri[k] == a && tri[(k + 1) % 3] == b))?;
    if !(0.25..=0.75).contains(&t) {
        let v = if t < 0.25 { a } else { b };
        let old = curved.positions[v as usize];
        let around: Vec<usize> = (0..curved.triangles.len())
            .filter(|&f| curved.triangles[f].contains(&v))
            .collect();
        let normals: Vec<DVec3> = around
            .iter()
            .map(|&f| curved.triangle_normal_f64(f))
            .collect();
        curved.positions[v as usize] = j.as_vec3();
        let folds = around.iter().zip(&normals).any(|(&f, n0)| {
            let n1 = curved.triangle_normal_f64(f);
            n1.normalize_or_zero().dot(n0.normalize_or_zero()) < 0.5
        });
        if folds {
            curved.positions[v as usize] = old;
            return None;
        }
        return Some(v);
    }
    let k = (0..3).find(|&k| curved.triangles[face][k] == a)?;
    let c = curved.triangles[face][(k + 2) % 3];
    let w = curved.positions.len() as u32;
    curved.positions.push(j.as_vec3());
    curved.triangles[face] = [a, w, c];
    curved.triangles.push([w, b, c]);
    Some(w)
}

/// Replaces every planar patch's interface runs by the curved part's boundary edges along it
/// (each a two-point run), after putting the junctions into that boundary; returns the global
/// point id of every curved vertex on its boundary (others: [`NONE`]). Boundary vertices
/// exactly at an input vertex become that input vertex (the weld).
fn adopt_interface(
    s: &Surface,
    layout: &mut Layout,
    curved: &mut Mesh,
    l: f64,
) -> Option<Vec<u32>> {
    // Junctions: ends of the planar patches' own runs that touch the interface.
    let mut on_interface = vec![false; s.pos.len()];
    for h in 0..s.opp.len() {
        let t = h / 3;
        let o = s.opp[h];
        if o == NONE {
            continue;
        }
        let (p, q) = (layout.tri_patch[t], layout.tri_patch[o as usize / 3]);
        if layout.patches[p as usize].planar != layout.patches[q as usize].planar {
            let (a, b) = s.edge(h as u32);
            on_interface[a as usize] = true;
            on_interface[b as usize] = true;
        }
    }
    let mut junctions: Vec<u32> = Vec::new();
    for p in layout.patches.iter().filter(|p| p.planar) {
        for &r in &p.runs {
            if !layout.runs[r as usize].interface {
                let pts = layout.run_points(r);
                for g in [pts[0], pts[pts.len() - 1]] {
                    if on_interface[g as usize] {
                        junctions.push(g);
                    }
                }
            }
        }
    }
    junctions.sort_unstable();
    junctions.dedup();
    let exact: std::collections::HashSet<[u32; 3]> = {
        let b = boundary_edges(curved);
        b.iter()
            .map(|e| key(curved.positions[e[0] as usize]))
            .collect()
    };
    let missing: Vec<DVec3> = junctions
        .iter()
        .map(|&j| layout.pos[j as usize])
        .filter(|p| !exact.contains(&key(p.as_vec3())))
        .collect();
    // Each insertion scans the curved part; many missing junctions mean the interface does
    // not match anyway (Voron cube, L = 0.2: 45 CPU s spent before falling back without this).
    if missing.len() > MAX_MISSING_JUNCTIONS {
        return None;
    }
    for p in missing {
        let b = boundary_edges(curved);
        insert_junction(curved, &b, p, 0.1 * l)?;
    }
    let boundary = boundary_edges(curved);
    // Weld to input vertices by exact position.
    let mut input_keys: Vec<([u32; 3], u32)> = (0..s.pos.len() as u32)
        .map(|v| (key(s.pos[v as usize].as_vec3()), v))
        .collect();
    input_keys.sort_unstable();
    let mut global = vec![NONE; curved.positions.len()];
    for &[a, _] in &boundary {
        let v = a as usize;
        let k = key(curved.positions[v]);
        global[v] = match input_keys.binary_search_by(|e| e.0.cmp(&k)) {
            Ok(i) => input_keys[i].1,
            Err(_) => {
                layout.pos.push(curved.positions[v].as_dvec3());
                layout.pos.len() as u32 - 1
            }
        };
    }
    for p in layout.patches.iter_mut().filter(|p| p.planar) {
        let runs = &layout.runs;
        p.runs.retain(|&r| !runs[r as usize].interface);
    }
    for &[a, b] in &boundary {
        let m = (curved.positions[a as usize] + curved.positions[b as usize]) * 0.5;
        let hit = s.bvh.closest_point_filtered(m, (0.25 * l) as f32, |t| {
            layout.patches[layout.tri_patch[t as usize] as usize].planar
        })?;
        let pid = layout.tri_patch[hit.triangle as usize] as usize;
        let patch = &layout.patches[pid];
        let on_plane = |v: u32| {
            (patch.normal.dot(curved.positions[v as usize].as_dvec3()) - patch.offset).abs()
                <= layout.tol
        };
        if !on_plane(a) || !on_plane(b) {
            return None;
        }
        let start = layout.run_pts.len() as u32;
        layout.run_pts.push(global[a as usize]);
        layout.run_pts.push(global[b as usize]);
        let r = layout.runs.len() as u32;
        layout.runs.push(Run {
            start,
            count: 2,
            boundary: false,
            interface: true,
        });
        layout.patches[pid].runs.push(r);
    }
    Some(global)
}

fn used_runs(layout: &Layout, patches: &[(usize, PatchMesh)]) -> Vec<u32> {
    let mut runs: Vec<u32> = patches
        .iter()
        .flat_map(|(i, _)| layout.patches[*i].runs.iter().copied())
        .collect();
    runs.sort_unstable();
    runs.dedup();
    runs
}

/// Whether any triangle within three rings of a seam vertex intersects another triangle (exact
/// test). The
/// two parts are each as good as their own method; the seam is where the split can add
/// intersections (measured on the pulley before this check: 126 pairs at L = 0.5).
fn seam_intersects(out: &Mesh, seam: &[u32]) -> bool {
    let mut on_seam = vec![false; out.positions.len()];
    for &v in seam {
        on_seam[v as usize] = true;
    }
    // Two more rings: a lattice triangle next to the seam can cross a curved triangle that
    // folds over the cap without touching a seam vertex (pulley, L = 0.5: 2 pairs left with
    // one ring).
    for _ in 0..2 {
        let touched: Vec<u32> = out
            .triangles
            .iter()
            .filter(|t| t.iter().any(|&v| on_seam[v as usize]))
            .flatten()
            .copied()
            .collect();
        for v in touched {
            on_seam[v as usize] = true;
        }
    }
    let tris: Vec<u32> = (0..out.triangle_count() as u32)
        .filter(|&t| {
            out.triangles[t as usize]
                .iter()
                .any(|&v| on_seam[v as usize])
        })
        .collect();
    let bvh = solidtex_mesh::bvh::TriangleBvh::build(out);
    !solidtex_mesh::intersect::self_intersections_among(out, &bvh, &tris).is_empty()
}

/// Points of the planar patches' runs, their interiors, then the curved part (its boundary
/// vertices that are run points or input vertices shared with them). Also returns the output
/// ids of the seam vertices (the curved part's boundary).
fn assemble(
    layout: &Layout,
    patches: &[(usize, PatchMesh)],
    curved: &Mesh,
    curved_global: &[u32],
) -> (Mesh, Vec<u32>) {
    let mut remap = vec![NONE; layout.pos.len()];
    let mut positions: Vec<Vec3> = Vec::new();
    let take = |g: u32, positions: &mut Vec<Vec3>, remap: &mut Vec<u32>| {
        if remap[g as usize] == NONE {
            remap[g as usize] = positions.len() as u32;
            positions.push(layout.pos[g as usize].as_vec3());
        }
        remap[g as usize]
    };
    for r in used_runs(layout, patches) {
        for &g in layout.run_points(r) {
            take(g, &mut positions, &mut remap);
        }
    }
    let mut triangles = Vec::new();
    for (_, p) in patches {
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
    let mut seam = Vec::new();
    let cmap: Vec<u32> = (0..curved.positions.len())
        .map(|v| {
            let g = curved_global[v];
            if g != NONE {
                let id = take(g, &mut positions, &mut remap);
                seam.push(id);
                id
            } else {
                positions.push(curved.positions[v]);
                positions.len() as u32 - 1
            }
        })
        .collect();
    triangles.extend(curved.triangles.iter().map(|t| t.map(|v| cmap[v as usize])));
    (Mesh::new(positions, triangles), seam)
}

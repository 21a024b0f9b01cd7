//! Removal of a shell's own self-intersections by local re-meshing, after MeshFix (M. Attene,
//! "A lightweight approach to repairing digitized polygon meshes", The Visual Computer 26, 2010):
//! the intersecting triangles and a ring of their neighbours are deleted and the holes are
//! filled again, repeated with a wider ring while the new patches still intersect anything.
//!
//! It fits what the shared models carry: local folds of one shell (flat fans folded over onto
//! their neighbours, slivers crossing the surface a few triangles away). It does not fit
//! overlapping *separate* shells, which need a union: those are refused before anything is
//! deleted. The change of shape is measured as the (sampled, two-sided) Hausdorff distance
//! between the surface before and after, and refused beyond a limit.
//!
//! The passes of each round:
//! 1. select the triangles of the intersecting pairs (and of the flat folds, `flat::folds`),
//!    grown by `round` vertex rings, and the flat patches they touch (a folded planar
//!    triangulation is re-triangulated as a whole);
//! 2. widen the selection until the kept triangles are manifold around every vertex (no two
//!    holes meeting at a vertex) and every shell keeps one piece (no islands inside a hole);
//! 3. fill the boundary loops ([`holes::fill`]) and remove degenerate patch triangles;
//! 4. measure the deviation from the surface before the first round, refusing beyond the limit;
//! 5. test the patch triangles against the whole mesh; done when nothing intersects.

use glam::Vec3;
use rayon::prelude::*;
use rustc_hash::{FxHashMap, FxHashSet};
use solidtex_mesh::adjacency::{EdgeTable, components};
use solidtex_mesh::intersect::{self_intersections, self_intersections_among};
use solidtex_mesh::{Mesh, TriangleBvh};

use crate::degenerate::{self, Rule};
use crate::flat;
use crate::holes;
use crate::orient;
use crate::report::RepairError;
use crate::table::{NONE, Table};

/// Rounds (ring widths) tried before giving up; each round widens the ring by one.
const MAX_ROUNDS: usize = 8;

/// Largest number of samples per triangle edge in the deviation measurement.
const MAX_SAMPLES_PER_EDGE: usize = 64;

/// What the removal achieved (see `report::SelfIntersectionRemoval` for the meaning).
#[derive(Debug, Clone)]
pub(crate) struct Untangled {
    pub tris: Vec<[u32; 3]>,
    pub rounds: usize,
    pub triangles_removed: usize,
    pub triangles_added: usize,
    pub holes_filled: usize,
    pub max_deviation: f32,
    pub deviation_at: Vec3,
    pub sample_spacing: f32,
}

/// Removes every intersecting pair of `pairs` (pairs of `tris`, which must be closed, manifold
/// and consistently oriented). New vertices are appended to `positions`. With `folds`, a result
/// with a flat fold left ([`flat::folds`], which the exact test does not see on a turned part)
/// is not done: the folds seed another round, as pairs would.
///
/// Two selection strategies are run and the one that moves the surface least is kept: MeshFix's
/// (both triangles of every pair), and one that first deletes only the worse-shaped triangle of
/// each pair (a sliver crossing a well-shaped facet: deleting the facet too would cut a larger
/// hole into a curved surface).
pub(crate) fn untangle(
    positions: &mut Vec<Vec3>,
    tris: Vec<[u32; 3]>,
    pairs: Vec<[u32; 2]>,
    rule: Rule,
    refine: bool,
    max_deviation: f32,
    folds: bool,
) -> Result<Untangled, RepairError> {
    let original = Mesh::new(positions.clone(), tris);
    let original_bvh = TriangleBvh::build(&original);
    let before = Before {
        mesh: &original,
        bvh: &original_bvh,
    };
    let mut other = positions.clone();
    let options = Options {
        rule,
        refine,
        max_deviation,
        folds,
    };
    let both = untangle_with(positions, &before, pairs.clone(), options, false);
    let worse = untangle_with(&mut other, &before, pairs, options, true);
    match (both, worse) {
        (Ok(b), Ok(w)) if w.max_deviation < b.max_deviation => {
            *positions = other;
            Ok(w)
        }
        (Err(_), Ok(w)) => {
            *positions = other;
            Ok(w)
        }
        (Ok(b), _) => Ok(b),
        // Both refused: the smaller change of shape is the more useful number to report.
        (Err(b), Err(w)) => Err(match (&b, &w) {
            (
                RepairError::SelfIntersectionFixTooLarge { deviation: db, .. },
                RepairError::SelfIntersectionFixTooLarge { deviation: dw, .. },
            ) if dw < db => w,
            _ => b,
        }),
    }
}

/// The surface before the removal, and its BVH (shared by both strategies).
struct Before<'a> {
    mesh: &'a Mesh,
    bvh: &'a TriangleBvh,
}

/// What a strategy is given besides the pairs: `untangle`'s own parameters.
#[derive(Clone, Copy)]
struct Options {
    rule: Rule,
    refine: bool,
    max_deviation: f32,
    folds: bool,
}

fn untangle_with(
    positions: &mut Vec<Vec3>,
    before: &Before,
    pairs: Vec<[u32; 2]>,
    options: Options,
    worse_first: bool,
) -> Result<Untangled, RepairError> {
    let Options {
        rule,
        refine,
        max_deviation,
        folds,
    } = options;
    let pairs_in = pairs.len();
    let original = before.mesh;
    // Samples half the limit apart: the distance to a surface is 1-Lipschitz, so between samples
    // it cannot exceed the sampled maximum by more than about the spacing.
    let spacing = 0.5 * max_deviation;
    let mut cur = original.triangles.clone();
    // Which triangle of the surface before each triangle of `cur` is, or `NONE` for a new one:
    // what changed is tracked instead of found by comparing triangle sets.
    let mut cur_origin: Vec<u32> = (0..cur.len() as u32).collect();
    let mut pairs = pairs;
    let mut holes_filled = 0;
    for round in 0..MAX_ROUNDS {
        let mesh = Mesh::new(positions.clone(), cur.clone());
        refuse_between_shells(&mesh, &pairs, pairs_in)?;
        // Passes 1–2.
        let remove = select(&mesh, &pairs, round, worse_first);
        let kept_ids: Vec<usize> = (0..cur.len()).filter(|&t| !remove[t]).collect();
        let kept: Vec<[u32; 3]> = kept_ids.iter().map(|&t| cur[t]).collect();
        if kept.is_empty() {
            return Err(unresolved(
                &mesh,
                &pairs,
                pairs_in,
                round + 1,
                "it would delete a whole shell",
            ));
        }
        // Pass 3.
        let mut table = Table::build(kept, positions.len()).map_err(|_| {
            unresolved(
                &mesh,
                &pairs,
                pairs_in,
                round + 1,
                "the cut left a non-manifold edge",
            )
        })?;
        let loops = holes::boundary_loops(&table);
        let mut patches = Vec::new();
        holes_filled += holes::fill(&table, &loops, positions, &mut patches, refine)
            .map_err(|_| {
                unresolved(
                    &mesh,
                    &pairs,
                    pairs_in,
                    round + 1,
                    "a hole could not be filled",
                )
            })?
            .len();
        table.append(&patches, positions.len()).map_err(|_| {
            unresolved(
                &mesh,
                &pairs,
                pairs_in,
                round + 1,
                "a patch would make an edge non-manifold",
            )
        })?;
        let appended = table.tris.clone();
        let (_, left) = degenerate::remove_zero_area(&mut table, positions, rule);
        if !left.is_empty() {
            return Err(unresolved(
                &mesh,
                &pairs,
                pairs_in,
                round + 1,
                "a patch has a degenerate triangle",
            ));
        }
        if (0..table.twin.len()).any(|h| table.alive[h / 3] && table.twin[h] == NONE) {
            return Err(unresolved(
                &mesh,
                &pairs,
                pairs_in,
                round + 1,
                "a patch left the surface open",
            ));
        }
        // The triangles this round created: the patches, and kept ones the degenerate pass
        // edited in place (flips, collapses). Everything else was free of intersections among
        // itself.
        let (mut next, mut next_origin, mut new_ids) = (Vec::new(), Vec::new(), Vec::new());
        for (slot, tri) in table.tris.iter().enumerate() {
            if !table.alive[slot] {
                continue;
            }
            let unchanged = slot < kept_ids.len() && appended[slot] == *tri;
            if !unchanged {
                new_ids.push(next.len() as u32);
            }
            next.push(*tri);
            next_origin.push(if unchanged {
                cur_origin[kept_ids[slot]]
            } else {
                NONE
            });
        }
        cur = next;
        cur_origin = next_origin;
        // Pass 4.
        let mesh = Mesh::new(positions.clone(), cur.clone());
        let bvh = TriangleBvh::build(&mesh);
        let (added, removed) = changes(original, &cur, &cur_origin);
        let (deviation, at) = deviation(
            before,
            (&mesh, &bvh),
            (&added, &removed),
            spacing,
            max_deviation,
        );
        if deviation > max_deviation {
            return Err(RepairError::SelfIntersectionFixTooLarge {
                pairs: pairs_in,
                folds: 0,
                deviation,
                limit: max_deviation,
                position: at,
                rounds: round + 1,
            });
        }
        // Pass 5.
        pairs = self_intersections_among(&mesh, &bvh, &new_ids);
        if pairs.is_empty() && folds {
            // A fold the exact test cannot see (a turned part) may still be there: a lone
            // folded triangle cut out leaves a three-edge hole, whose one filling is that
            // triangle again (session 24's review; test: the turned tube).
            pairs = flat::folds_of(&mesh);
        }
        if pairs.is_empty() {
            // Belt and braces: the patches were tested against everything, the rest was clean.
            debug_assert!(self_intersections(&mesh).is_empty());
            // The loops were disjoint (pinches were cut out) and patches avoid existing edges,
            // so every vertex keeps one fan; verified, since the later passes rely on it.
            if Table::build(cur.clone(), positions.len())
                .map_or(true, |t| t.non_manifold_vertex().is_some())
            {
                return Err(unresolved(
                    &mesh,
                    &pairs,
                    pairs_in,
                    round + 1,
                    "the patches left a non-manifold vertex",
                ));
            }
            return Ok(Untangled {
                tris: cur,
                rounds: round + 1,
                triangles_removed: removed.len(),
                triangles_added: added.len(),
                holes_filled,
                max_deviation: deviation,
                deviation_at: at,
                sample_spacing: spacing,
            });
        }
    }
    let mesh = Mesh::new(positions.clone(), cur);
    Err(unresolved(
        &mesh,
        &pairs,
        pairs_in,
        MAX_ROUNDS,
        "patches still intersect (or fold) after the widest ring",
    ))
}

/// Pairs between two different shells are an overlap of solids: deleting and re-filling cannot
/// separate them (a union would), so they are refused before anything changes.
fn refuse_between_shells(
    mesh: &Mesh,
    pairs: &[[u32; 2]],
    pairs_in: usize,
) -> Result<(), RepairError> {
    let labels = components(mesh).triangle_label;
    match pairs
        .iter()
        .find(|[i, j]| labels[*i as usize] != labels[*j as usize])
    {
        None => Ok(()),
        Some(&[i, _]) => Err(RepairError::SelfIntersectingShells {
            pairs: pairs_in,
            between_shells: pairs
                .iter()
                .filter(|[i, j]| labels[*i as usize] != labels[*j as usize])
                .count(),
            position: centroid(mesh, i),
        }),
    }
}

pub(crate) fn centroid(mesh: &Mesh, t: u32) -> Vec3 {
    mesh.corners(t as usize).iter().sum::<Vec3>() / 3.0
}

fn unresolved(
    mesh: &Mesh,
    pairs: &[[u32; 2]],
    pairs_in: usize,
    rounds: usize,
    reason: &'static str,
) -> RepairError {
    RepairError::SelfIntersectionUnresolved {
        pairs: pairs_in,
        folds: 0,
        left: pairs.len(),
        rounds,
        position: pairs.first().map_or(Vec3::ZERO, |p| centroid(mesh, p[0])),
        reason,
    }
}

/// Passes 1–2: the triangles to delete: those of the pairs, grown by `round` vertex rings, and
/// every flat patch (edge-connected, coplanar up to the coordinates' rounding: `flat.rs`) they
/// touch that is a topological disk: its outline is a planar loop, re-triangulated in its
/// plane, so a folded planar triangulation (a fan over a non-convex outline) is replaced
/// without moving the surface, whichever way the part is turned.
/// With `worse_first`, round 0 takes only the triangle of each pair with the smaller minimum
/// angle and round `k ≥ 1` is round `k − 1` of the other strategy.
fn select(mesh: &Mesh, pairs: &[[u32; 2]], round: usize, worse_first: bool) -> Vec<bool> {
    let rings = if worse_first {
        round.saturating_sub(1)
    } else {
        round
    };
    let n = mesh.triangle_count();
    let mut vertex_tris: Vec<Vec<u32>> = vec![Vec::new(); mesh.vertex_count()];
    for (t, tri) in mesh.triangles.iter().enumerate() {
        for &v in tri {
            vertex_tris[v as usize].push(t as u32);
        }
    }
    let mut remove = vec![false; n];
    let mut front: Vec<u32> = if worse_first && round == 0 {
        pairs
            .iter()
            .map(|&[i, j]| {
                if min_sine(mesh, j) < min_sine(mesh, i) {
                    j
                } else {
                    i
                }
            })
            .collect()
    } else {
        pairs.iter().flatten().copied().collect()
    };
    for &t in &front {
        remove[t as usize] = true;
    }
    let grow = |front: &[u32], remove: &mut Vec<bool>| {
        let mut added = Vec::new();
        for &t in front {
            for &v in &mesh.triangles[t as usize] {
                for &u in &vertex_tris[v as usize] {
                    if !remove[u as usize] {
                        remove[u as usize] = true;
                        added.push(u);
                    }
                }
            }
        }
        added
    };
    for _ in 0..rings {
        front = grow(&front, &mut remove);
    }
    add_flat_disks(mesh, &mut remove);
    // A vertex where two holes meet would make the loops ill-defined (two boundary edges leave
    // it): delete its whole fan. Repeat, since that may pinch a neighbour.
    loop {
        let pinched = pinched_vertices(mesh, &remove, &vertex_tris);
        if pinched.is_empty() {
            break;
        }
        for v in pinched {
            for &u in &vertex_tris[v as usize] {
                remove[u as usize] = true;
            }
        }
    }
    drop_islands(mesh, &mut remove);
    remove
}

/// Adds to the selection every flat patch of more than one triangle that it touches and that is
/// a topological disk (`V − E + F = 1`; an annulus would need its loops triangulated together).
/// Of a touched flat patch that is not a disk, it adds the triangles that share a vertex with
/// the selected ones (a ring within the plane): a fold's triangles alone leave a hole whose
/// loop overlaps itself in the plane (session 24: the turned tube's folded fan), while the
/// ring's outline is a simple loop in the plane that the hole filler re-triangulates there.
fn add_flat_disks(mesh: &Mesh, remove: &mut [bool]) {
    let patch = flat::near_flat_patches(mesh, &EdgeTable::build(mesh), flat::tolerance(mesh));
    let members = flat::members(&patch);
    let touched: FxHashSet<u32> = (0..remove.len())
        .filter(|&t| remove[t] && patch[t] != NONE)
        .map(|t| patch[t])
        .collect();
    let mut touched: Vec<u32> = touched.into_iter().collect();
    touched.sort_unstable();
    for p in touched {
        let tris = &members[&p];
        if tris.len() < 2 {
            continue;
        }
        let mut vertices = FxHashSet::default();
        let mut edges = FxHashSet::default();
        for &t in tris {
            let tri = mesh.triangles[t as usize];
            for k in 0..3 {
                let (a, b) = (tri[k], tri[(k + 1) % 3]);
                vertices.insert(a);
                edges.insert((a.min(b), a.max(b)));
            }
        }
        if vertices.len() + tris.len() == edges.len() + 1 {
            for &t in tris {
                remove[t as usize] = true;
            }
        } else {
            let selected: FxHashSet<u32> = tris
                .iter()
                .filter(|&&t| remove[t as usize])
                .flat_map(|&t| mesh.triangles[t as usize])
                .collect();
            for &t in tris {
                if mesh.triangles[t as usize]
                    .iter()
                    .any(|v| selected.contains(v))
                {
                    remove[t as usize] = true;
                }
            }
        }
    }
}

/// Sine of the smallest angle of triangle `t` (a shape measure: 0 for a sliver).
fn min_sine(mesh: &Mesh, t: u32) -> f64 {
    let c = mesh.corners_f64(t as usize);
    let area2 = (c[1] - c[0]).cross(c[2] - c[0]).length();
    (0..3)
        .map(|k| {
            let (a, b) = (c[(k + 1) % 3] - c[k], c[(k + 2) % 3] - c[k]);
            area2 / (a.length() * b.length()).max(f64::MIN_POSITIVE)
        })
        .fold(1.0, f64::min)
}

/// Vertices whose kept triangles form more than one fan.
fn pinched_vertices(mesh: &Mesh, remove: &[bool], vertex_tris: &[Vec<u32>]) -> Vec<u32> {
    let kept: Vec<[u32; 3]> = mesh
        .triangles
        .iter()
        .zip(remove)
        .filter(|(_, r)| !**r)
        .map(|(t, _)| *t)
        .collect();
    let Ok(table) = Table::build(kept, mesh.vertex_count()) else {
        return Vec::new();
    };
    let mut corners = vec![0usize; mesh.vertex_count()];
    for t in &table.tris {
        for &v in t {
            corners[v as usize] += 1;
        }
    }
    let mut fan = Vec::new();
    (0..mesh.vertex_count() as u32)
        .filter(|&v| {
            corners[v as usize] > 0 && corners[v as usize] < vertex_tris[v as usize].len() && {
                table.fan(v, &mut fan);
                fan.len() < corners[v as usize]
            }
        })
        .collect()
}

/// Keeps, of each shell, only its largest edge-connected piece of kept triangles: a piece cut
/// off inside a hole would be filled into a separate, flat shell.
fn drop_islands(mesh: &Mesh, remove: &mut [bool]) {
    let kept_ids: Vec<u32> = (0..mesh.triangle_count() as u32)
        .filter(|&t| !remove[t as usize])
        .collect();
    let kept: Vec<[u32; 3]> = kept_ids
        .iter()
        .map(|&t| mesh.triangles[t as usize])
        .collect();
    let Ok(table) = Table::build(kept, mesh.vertex_count()) else {
        return;
    };
    let shell_of = components(mesh).triangle_label;
    let pieces = orient::shells(&table, &mesh.positions);
    let mut largest: FxHashMap<u32, usize> = FxHashMap::default();
    for (p, piece) in pieces.iter().enumerate() {
        let shell = shell_of[kept_ids[piece.triangles[0] as usize] as usize];
        let best = largest.entry(shell).or_insert(p);
        if pieces[*best].triangles.len() < piece.triangles.len() {
            *best = p;
        }
    }
    for (p, piece) in pieces.iter().enumerate() {
        let shell = shell_of[kept_ids[piece.triangles[0] as usize] as usize];
        if largest[&shell] != p {
            for &t in &piece.triangles {
                remove[kept_ids[t as usize] as usize] = true;
            }
        }
    }
}

/// The triangles of `cur` that are new, and those of `original` that are gone.
fn changes(original: &Mesh, cur: &[[u32; 3]], origin: &[u32]) -> (Vec<[u32; 3]>, Vec<[u32; 3]>) {
    let mut kept = vec![false; original.triangle_count()];
    let mut added = Vec::new();
    for (t, &o) in cur.iter().zip(origin) {
        if o == NONE {
            added.push(*t);
        } else {
            kept[o as usize] = true;
        }
    }
    let removed = (0..original.triangle_count())
        .filter(|&t| !kept[t])
        .map(|t| original.triangles[t])
        .collect();
    (added, removed)
}

/// Two-sided Hausdorff distance between the surface before and `after`, evaluated where they
/// differ: points on the `added` triangles measured to the surface before, points on the
/// `removed` ones to the surface after, sampled on a barycentric grid at most `spacing` apart
/// (at most [`MAX_SAMPLES_PER_EDGE`] per edge). Returns the distance and the sample where it is
/// reached.
fn deviation(
    before: &Before,
    after: (&Mesh, &TriangleBvh),
    (added, removed): (&[[u32; 3]], &[[u32; 3]]),
    spacing: f32,
    limit: f32,
) -> (f32, Vec3) {
    let one_side = |tris: &[[u32; 3]], pos: &[Vec3], other: &TriangleBvh| {
        tris.par_iter()
            .map(|t| {
                let c = t.map(|v| pos[v as usize]);
                let longest = (0..3)
                    .map(|k| c[k].distance(c[(k + 1) % 3]))
                    .fold(0.0, f32::max);
                let n = ((longest / spacing).ceil() as usize).clamp(1, MAX_SAMPLES_PER_EDGE);
                let mut best = (0.0f32, c[0]);
                'samples: for i in 0..=n {
                    for j in 0..=n - i {
                        let (u, v) = (i as f32 / n as f32, j as f32 / n as f32);
                        let p = c[0] * (1.0 - u - v) + c[1] * u + c[2] * v;
                        // Bounded by the limit (much faster); beyond it, the exact value for the
                        // refusal message.
                        let d = other
                            .closest_point_within(p, limit)
                            .or_else(|| other.closest_point(p))
                            .map_or(f32::INFINITY, |q| q.distance);
                        if d > best.0 {
                            best = (d, p);
                        }
                        if d > limit {
                            // Refused anyway: one sample beyond the limit is enough to say so.
                            break 'samples;
                        }
                    }
                }
                best
            })
            .reduce(|| (0.0, Vec3::ZERO), farther)
    };
    let forward = one_side(added, &after.0.positions, before.bvh);
    let backward = one_side(removed, &before.mesh.positions, after.1);
    farther(forward, backward)
}

/// The farther of two samples; ties broken by position, so the result does not depend on how
/// rayon splits the work.
fn farther(x: (f32, Vec3), y: (f32, Vec3)) -> (f32, Vec3) {
    let (kx, ky) = ((x.0, x.1.to_array()), (y.0, y.1.to_array()));
    if ky.partial_cmp(&kx) == Some(std::cmp::Ordering::Greater) {
        y
    } else {
        x
    }
}

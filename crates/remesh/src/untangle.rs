//! Final pass `untangle`: removes self-intersections the iterations created.
//!
//! The sweeps check every operation against its own one-ring only (orientation, quality), never
//! against the rest of the surface, so on curved models two sheets closer than about L (a pulley's
//! tooth flanks, a frame's thin ribs) can end up crossing (session 3: pulley 5 pairs, drive frame
//! 94, from inputs with none). This pass finds the intersecting pairs with the mesh core's exact
//! query, then moves vertices back, one at a time (Gauss–Seidel), over the corners of the
//! offending triangles and their one-rings. Candidate positions are the vertex's projection onto
//! its own patch or line and steps towards its ring centroid (area-weighted and plain),
//! projected. A move is taken only if it lowers the number of intersecting pairs and turned-over
//! triangles around the vertex (exact test against the triangles near them, found by the BVH)
//! and makes no triangle nearly degenerate; among those, moves that make no sliver win.
//! Most offending vertices on the shared models were vertices left off the surface by refused
//! projections (the drive frame's bottom face: vertices 0.3–0.6 mm above it) or turned-over
//! triangles in a plane (the pulley's top).
//!
//! After each round the BVH is refitted and only the triangles touched so far are re-checked
//! (exact: every other triangle is unchanged since the global count). Rounds stop at 0 pairs,
//! when a round removes less than a tenth of the pairs, or after `max_rounds`.
//!
//! Pairs that moves cannot separate are chord problems (flat triangles cutting through a sheet
//! bent more than they can follow: a thin tube's creases at L = 7 × wall). Then both triangles
//! of each pair split their longest edge at the projected midpoint, which cuts the chord error
//! there by four, and the move rounds run again; a split round is kept only if the global count
//! went down, otherwise the table is restored from a copy. Splitting without that guard (and
//! before moves judged orientation against the input) raised the pulley's 5 pairs to 13.
//!
//! Pairs left after that are tried with collapses and flips (`untangle_topo`, session 14: the
//! teapot's spout tip, where an edge of one side of a thin wall had both ends on the other side),
//! with the same keep-only-if-the-global-count-drops guard.

use glam::{DVec3, Vec3};
use solidtex_mesh::intersect::{
    self_intersections_among, self_intersections_with, triangles_intersect,
};
use solidtex_mesh::{Aabb, Mesh, TriangleBvh};

use crate::ops::quality;
use crate::project::{onto_line, onto_patch, segment_triangle};
use crate::relax::{line_target, ring_max_cos, smooth_target};
use crate::surface::{Kind, NONE, Surface};
use crate::table::{Table, prev};

/// What the pass did.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub(crate) struct Untangled {
    /// Intersecting pairs found before the pass.
    pub pairs_before: usize,
    /// Intersecting pairs left after it (exact, global count).
    pub pairs_after: usize,
    /// Distinct vertices moved.
    pub vertices_moved: usize,
    /// Edges split (in split rounds that were kept).
    pub splits: usize,
    /// Collapses and flips made (in rounds that were kept).
    pub topo_changes: usize,
    /// Centroid (mm) of a triangle of the first pair left, if any.
    pub first_left_at: Option<[f32; 3]>,
}

/// The table faces of the snapshot's triangles in `pairs`, ascending, each once.
fn pair_faces(pairs: &[[u32; 2]], snap: &Snapshot) -> Vec<u32> {
    let mut faces: Vec<u32> = pairs
        .iter()
        .flatten()
        .map(|&j| snap.face[j as usize])
        .collect();
    faces.sort_unstable();
    faces.dedup();
    faces
}

/// A triangle may not get worse than this quality (or its old one) by an untangling move.
const MIN_QUALITY: f64 = 1e-3;

/// Moves that keep every triangle above this quality (about 6°, the operators' own limit) or
/// its old one are preferred.
const GOOD_QUALITY: f64 = 0.12;

/// The table's live faces as a [`Mesh`] sharing the table's vertex ids (dead vertices stay as
/// unused points), with the face of each mesh triangle.
struct Snapshot {
    mesh: Mesh,
    face: Vec<u32>,
    bvh: TriangleBvh,
}

impl Snapshot {
    fn of(t: &Table) -> Snapshot {
        let positions: Vec<Vec3> = t.pos.iter().map(|p| p.as_vec3()).collect();
        let mut triangles = Vec::with_capacity(t.live_faces());
        let mut face = Vec::with_capacity(t.live_faces());
        for f in 0..t.face_count() {
            if t.face_alive(f) {
                triangles.push([0, 1, 2].map(|k| t.vert[(3 * f + k) as usize]));
                face.push(f);
            }
        }
        let mesh = Mesh::new(positions, triangles);
        let bvh = TriangleBvh::build(&mesh);
        Snapshot { mesh, face, bvh }
    }

    /// Intersecting pairs that the triangles around `v` take part in when `v` is at `p`, counted
    /// against every triangle near them. `slack` (mm) covers vertices moved since the BVH was
    /// built (its boxes are stale by at most that much).
    fn hits_around(&self, t: &Table, v: u32, p: Vec3, slack: f32) -> usize {
        let at = |id: u32| {
            if id == v {
                p
            } else {
                self.mesh.positions[id as usize]
            }
        };
        let mut hits = 0;
        t.for_each_out(v, |h| {
            let ids = [v, t.to(h), t.vert[prev(h) as usize]];
            let tri = ids.map(at);
            let mut b = Aabb::EMPTY;
            tri.iter().for_each(|&c| b.grow(c));
            b.min -= Vec3::splat(slack);
            b.max += Vec3::splat(slack);
            self.bvh.for_each_in_aabb(&b, |j| {
                let other = self.mesh.triangles[j as usize];
                if self.face[j as usize] == h / 3 {
                    return;
                }
                if triangles_intersect(tri, ids, other.map(at), other) {
                    hits += 1;
                }
            });
        });
        hits
    }
}

/// Rounds of splits (each followed by move rounds) tried when moves alone leave pairs.
const SPLIT_ROUNDS: usize = 3;

/// Runs the pass (see the [module docs](self)) for at most `max_rounds` rounds of moves, then
/// up to [`SPLIT_ROUNDS`] rounds of splits where moves did not suffice, then up to
/// [`TOPO_ROUNDS`] rounds of collapses and flips.
pub(crate) fn untangle(t: &mut Table, s: &Surface, l: f64, max_rounds: usize) -> Untangled {
    let mut out = Untangled::default();
    let mut moved = Vec::new();
    let mut snap = Snapshot::of(t);
    let pairs = self_intersections_with(&snap.mesh, &snap.bvh);
    out.pairs_before = pairs.len();
    let mut pairs = move_rounds(t, s, &mut snap, pairs, max_rounds, &mut moved, &mut out);
    for _ in 0..SPLIT_ROUNDS {
        if pairs.is_empty() {
            break;
        }
        // Kept only if the global count goes down; otherwise the table is restored.
        let backup = (t.clone(), out);
        let mut split = 0;
        let faces = pair_faces(&pairs, &snap);
        for f in faces {
            if t.face_alive(f) && split_longest(t, s, f, l) {
                split += 1;
            }
        }
        if split == 0 {
            break;
        }
        snap = Snapshot::of(t);
        let again = self_intersections_with(&snap.mesh, &snap.bvh);
        let again = move_rounds(t, s, &mut snap, again, max_rounds, &mut moved, &mut out);
        if again.len() < pairs.len() {
            let before = pairs.len();
            pairs = again;
            out.splits += split;
            if slow_progress(before, pairs.len()) {
                break;
            }
        } else {
            (*t, out) = backup;
            // `pairs` index the snapshot of the restored table (same faces, same order).
            snap = Snapshot::of(t);
            break;
        }
    }
    for _ in 0..TOPO_ROUNDS {
        if pairs.is_empty() {
            break;
        }
        // As the split rounds: kept only if the global count goes down.
        let backup = (t.clone(), out);
        let faces = pair_faces(&pairs, &snap);
        let hi2 = (4.0 / 3.0 * l).powi(2);
        let made =
            crate::untangle_topo::collapse_or_flip(t, &snap.bvh, &snap.face, &faces, hi2, 0.0);
        if made == 0 {
            break;
        }
        snap = Snapshot::of(t);
        let again = self_intersections_with(&snap.mesh, &snap.bvh);
        let again = move_rounds(t, s, &mut snap, again, max_rounds, &mut moved, &mut out);
        if again.len() < pairs.len() {
            pairs = again;
            out.topo_changes += made;
        } else {
            (*t, out) = backup;
            break;
        }
    }
    out.pairs_after = pairs.len();
    if !pairs.is_empty() {
        // A restored round leaves `snap` behind the table: find the pair anew (rare).
        let snap = Snapshot::of(t);
        if let Some(&[i, _]) = self_intersections_with(&snap.mesh, &snap.bvh).first() {
            let c = snap.mesh.triangles[i as usize]
                .map(|v| snap.mesh.positions[v as usize])
                .iter()
                .sum::<Vec3>()
                / 3.0;
            out.first_left_at = Some(c.to_array());
        }
    }
    out
}

/// Rounds of collapses and flips (`untangle_topo`) tried when moves and splits leave pairs.
const TOPO_ROUNDS: usize = 3;

/// A round that removed less than a tenth of the pairs ends the rounds: on inputs whose
/// tangles moves cannot undo (the vase's honeycomb relief: 4 290 pairs, 5 % removed per round)
/// further rounds cost more than the iterations and gain little.
fn slow_progress(before: usize, after: usize) -> bool {
    after * 10 > before * 9
}

/// Rounds of vertex moves over the vertices of `pairs` (the snapshot's intersecting pairs);
/// returns the pairs left (exact).
fn move_rounds(
    t: &mut Table,
    s: &Surface,
    snap: &mut Snapshot,
    mut pairs: Vec<[u32; 2]>,
    max_rounds: usize,
    moved: &mut Vec<bool>,
    out: &mut Untangled,
) -> Vec<[u32; 2]> {
    moved.resize(t.pos.len(), false);
    // Mesh triangle of each table face (the snapshot's inverse map).
    let mut tri_of = vec![NONE; t.face_count() as usize];
    for (i, &f) in snap.face.iter().enumerate() {
        tri_of[f as usize] = i as u32;
    }
    let mut disp = vec![0.0f32; t.pos.len()];
    // Triangles that were in a pair or around a moved vertex: any pair of the current mesh
    // involves one of them (all others are as they were when the global count found no pair
    // among them), so re-checking these gives the exact global count.
    let mut affected: Vec<u32> = pairs.iter().flatten().copied().collect();
    for _ in 0..max_rounds {
        if pairs.is_empty() {
            break;
        }
        // The corners of the offending triangles, then their neighbours.
        let mut verts: Vec<u32> = pairs
            .iter()
            .flatten()
            .flat_map(|&j| snap.mesh.triangles[j as usize])
            .collect();
        let corners = verts.len();
        for i in 0..corners {
            t.for_each_neighbor(verts[i], |x, _| verts.push(x));
        }
        verts.sort_unstable();
        verts.dedup();
        // Worst first: the vertex whose triangles cross most is usually the one out of place;
        // moving its neighbours first would untangle too, by spreading the damage.
        let mut keyed: Vec<(usize, u32)> = verts
            .iter()
            .map(|&v| {
                (
                    snap.hits_around(t, v, snap.mesh.positions[v as usize], 0.0),
                    v,
                )
            })
            .collect();
        keyed.sort_unstable_by(|a, b| b.cmp(a));
        let verts: Vec<u32> = keyed.into_iter().map(|(_, v)| v).collect();

        // The BVH's boxes are stale by at most the largest distance a vertex has moved since
        // the refit (the sum of its own moves): the query boxes grow by that.
        let mut slack = 0.0f32;
        let mut any = false;
        for _ in 0..3 {
            let mut this_sweep = false;
            for &v in &verts {
                if let Some(d) = try_move(t, s, snap, v, slack) {
                    snap.mesh.positions[v as usize] = t.pos[v as usize].as_vec3();
                    disp[v as usize] += d;
                    slack = slack.max(disp[v as usize]);
                    this_sweep = true;
                    if !moved[v as usize] {
                        moved[v as usize] = true;
                        out.vertices_moved += 1;
                    }
                    t.for_each_out(v, |h| affected.push(tri_of[(h / 3) as usize]));
                }
            }
            any |= this_sweep;
            if !this_sweep {
                break;
            }
        }
        if !any {
            break;
        }
        affected.sort_unstable();
        affected.dedup();
        snap.bvh.refit(&snap.mesh);
        verts.iter().for_each(|&v| disp[v as usize] = 0.0);
        let before = pairs.len();
        pairs = self_intersections_among(&snap.mesh, &snap.bvh, &affected);
        if slow_progress(before, pairs.len()) {
            break;
        }
    }
    pairs
}

/// Moves `v` to the candidate position that most lowers the intersections and inverted
/// triangles around it, if any does; returns the distance moved.
///
/// Orientation is judged against the input surface, not against the triangle's current normal:
/// the folds found on the pulley's flat top were triangles already turned over in the plane
/// (a valence-3 vertex pushed across its opposite edge), which an old-vs-new rule can never undo.
fn try_move(t: &mut Table, s: &Surface, snap: &Snapshot, v: u32, slack: f32) -> Option<f32> {
    let vi = v as usize;
    if !matches!(t.kind[vi], Kind::Smooth | Kind::Line) || t.vout[vi] == NONE {
        return None;
    }
    let p = t.p(v);
    let now = snap.hits_around(t, v, p.as_vec3(), slack) + inverted_around(t, s, v, p, t.home[vi]);
    if now == 0 {
        return None;
    }
    let goals = match t.kind[vi] {
        Kind::Smooth => [smooth_target(t, v), neighbour_mean(t, v)],
        _ => [line_target(t, v); 2],
    };
    let (mut best, mut choice) = ((now, true, f64::INFINITY), None);
    for goal in goals {
        for f in [0.0, 0.25, 0.5, 1.0] {
            let q = p + (goal - p) * f;
            let (q, home) = if t.kind[vi] == Kind::Smooth {
                onto_patch(s, t.fpatch[(t.vout[vi] / 3) as usize], q, t.home[vi])
            } else {
                onto_line(s, t.tag[vi], q, t.home[vi])
            };
            if !ring_quality_ok(t, v, q, MIN_QUALITY) {
                continue;
            }
            let bad = inverted_around(t, s, v, q, home)
                + snap.hits_around(t, v, q.as_vec3(), slack + (q - p).length() as f32);
            // Untangling first, then shape: among moves that reach the same count, one that
            // makes no sliver (below GOOD_QUALITY) wins. Preferring non-sliver moves over
            // better-untangling ones was measured worse (drive frame min angle 0.42° → 0.22°).
            let sliver = !ring_quality_ok(t, v, q, GOOD_QUALITY);
            let (worst_cos, _) = ring_max_cos(t, v, q);
            if (bad, sliver, worst_cos) < best {
                best = (bad, sliver, worst_cos);
                choice = Some((q, home));
            }
        }
    }
    let (q, home) = choice?;
    if best.0 >= now {
        return None;
    }
    t.pos[vi] = q;
    t.home[vi] = home;
    Some((q - p).length() as f32)
}

/// Triangles around `v` (at `q`, projected onto input triangle or line segment `home`) whose
/// normal does not point the way of the input surface under them (or that have no area).
fn inverted_around(t: &Table, s: &Surface, v: u32, q: DVec3, home: u32) -> usize {
    let vi = v as usize;
    let mut bad = 0;
    t.for_each_out(v, |h| {
        let reference = match t.kind[vi] {
            Kind::Smooth => Some(home),
            _ => segment_triangle(s, t.tag[vi], home, t.fpatch[(h / 3) as usize]),
        };
        let Some(tri) = reference else {
            return;
        };
        let [a, b, c] = s.tri_pos(tri);
        let (x, y) = (t.p(t.to(h)), t.p(t.vert[prev(h) as usize]));
        if (x - q).cross(y - q).dot((b - a).cross(c - a)) <= 0.0 {
            bad += 1;
        }
    });
    bad
}

/// Plain average of the neighbours: unlike the area-weighted centroid it is not thrown off by
/// triangles that are turned over.
fn neighbour_mean(t: &Table, v: u32) -> DVec3 {
    let (mut sum, mut n) = (DVec3::ZERO, 0.0);
    t.for_each_neighbor(v, |x, _| {
        sum += t.p(x);
        n += 1.0;
    });
    if n == 0.0 { t.p(v) } else { sum / n }
}

/// No triangle around `v` falls below quality `min` (and its old quality) with `v` at `q`.
fn ring_quality_ok(t: &Table, v: u32, q: DVec3, min: f64) -> bool {
    let p = t.p(v);
    let mut ok = true;
    t.for_each_out(v, |h| {
        let (x, y) = (t.p(t.to(h)), t.p(t.vert[prev(h) as usize]));
        ok &= quality(q, x, y) >= quality(p, x, y).min(min);
    });
    ok
}

/// Splits the longest edge of face `f` if it is longer than L/4 and splittable (no degenerate
/// triangle beside it). The new vertex is projected (`Table::split`).
fn split_longest(t: &mut Table, s: &Surface, f: u32, l: f64) -> bool {
    let h = (0..3)
        .map(|k| 3 * f + k)
        .max_by(|&x, &y| t.len2(x).total_cmp(&t.len2(y)))
        .unwrap_or(3 * f);
    if t.len2(h) < (0.25 * l).powi(2) || !crate::passes::splittable(t, h) {
        return false;
    }
    t.split(h, s);
    true
}

#[cfg(test)]
mod tests {
    use glam::Vec3;
    use solidtex_mesh::intersect::mesh_triangles_intersect;
    use solidtex_mesh::primitives::box_mesh_cells;

    use super::*;

    /// A 4 × 4 × 0.25 mm slab, 0.5 mm grid on the big faces: two parallel sheets 0.25 mm apart
    /// (all coordinates exact in f32).
    const TOP: f64 = 0.25;

    fn slab() -> (Surface, Table) {
        let m = box_mesh_cells(Vec3::ZERO, Vec3::new(4.0, 4.0, TOP as f32), [8, 8, 1]);
        let s = Surface::build(&m, 45.0, 1e-3).expect("surface");
        let t = Table::from_surface(&s);
        (s, t)
    }

    /// All intersecting pairs by brute force over every triangle pair (no BVH).
    fn brute_pairs(t: &Table) -> usize {
        let m = t.to_mesh();
        let n = m.triangle_count() as u32;
        (0..n)
            .flat_map(|i| (i + 1..n).map(move |j| (i, j)))
            .filter(|&(i, j)| mesh_triangles_intersect(&m, i, j))
            .count()
    }

    /// The smooth vertex of the top face at (x, y).
    fn top_vertex(t: &Table, x: f64, y: f64) -> u32 {
        (0..t.pos.len() as u32)
            .find(|&v| {
                t.kind[v as usize] == Kind::Smooth && t.p(v).distance(DVec3::new(x, y, TOP)) < 1e-9
            })
            .expect("top vertex")
    }

    /// Distance from the slab's surface (inside or out).
    fn slab_distance(p: DVec3) -> f64 {
        let hi = DVec3::new(4.0, 4.0, TOP);
        let outside = (DVec3::ZERO - p).max(p - hi).max(DVec3::ZERO).length();
        let inside = p.min_element().min((hi - p).min_element());
        if outside > 0.0 { outside } else { inside }
    }

    /// Every live face's normal points out of the slab on the big faces (z component sign).
    fn big_faces_outward(t: &Table) -> bool {
        (0..t.face_count()).filter(|&f| t.face_alive(f)).all(|f| {
            let [a, b, c] = [0, 1, 2].map(|k| t.p(t.vert[(3 * f + k) as usize]));
            let n = (b - a).cross(c - a);
            let z = (a.z + b.z + c.z) / 3.0;
            if (z - TOP).abs() < 1e-9 {
                n.z > 0.0
            } else if z.abs() < 1e-9 {
                n.z < 0.0
            } else {
                true
            }
        })
    }

    #[test]
    fn vertex_pushed_through_the_other_sheet_is_brought_back() {
        let (s, mut t) = slab();
        let v = top_vertex(&t, 2.0, 2.0);
        t.pos[v as usize].z = -0.2;
        let before = brute_pairs(&t);
        assert!(before > 0, "the setup must self-intersect");
        let r = untangle(&mut t, &s, 0.5, 6);
        assert_eq!(r.pairs_before, before);
        assert_eq!((r.pairs_after, brute_pairs(&t)), (0, 0));
        assert_eq!(r.vertices_moved, 1);
        assert!(slab_distance(t.p(v)) < 1e-9, "{}", t.p(v));
        assert!(big_faces_outward(&t));
    }

    #[test]
    fn fold_in_the_plane_is_undone() {
        let (s, mut t) = slab();
        // Two vertices pushed across their neighbours within the top face: triangles turn over
        // onto their neighbours (coplanar overlaps, the pulley's case).
        for (x, y, dx) in [(1.5, 1.5, 0.8), (2.5, 2.5, -0.7)] {
            let v = top_vertex(&t, x, y);
            t.pos[v as usize].x += dx;
        }
        let before = brute_pairs(&t);
        assert!(before > 0, "the setup must self-intersect");
        assert!(!big_faces_outward(&t));
        let r = untangle(&mut t, &s, 0.5, 6);
        assert_eq!(r.pairs_before, before);
        assert_eq!((r.pairs_after, brute_pairs(&t)), (0, 0));
        assert!(big_faces_outward(&t));
        let worst = (0..t.pos.len() as u32)
            .filter(|&v| t.kind[v as usize] != Kind::Dead)
            .map(|v| slab_distance(t.p(v)))
            .fold(0.0, f64::max);
        assert!(worst < 1e-9, "{worst}");
    }

    #[test]
    fn clean_mesh_is_left_alone() {
        let (s, mut t) = slab();
        let pos = t.pos.clone();
        let r = untangle(&mut t, &s, 0.5, 6);
        assert_eq!((r.pairs_before, r.pairs_after, r.vertices_moved), (0, 0, 0));
        assert_eq!(t.pos, pos);
    }
}

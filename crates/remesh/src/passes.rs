//! The remeshing driver and its sweeps over the corner table.

use solidtex_mesh::intersect::count_self_intersections;
use solidtex_mesh::{Mesh, Progress, TriangleBvh};

use crate::lines::{LineBuffers, resample_lines};
use crate::relax::{RelaxBuffers, relax_and_project};
use crate::stats::{RemeshReport, angle_stats, edge_stats, surface_deviation};
use crate::surface::{Kind, Surface};
use crate::table::{Table, next};
use crate::{RemeshError, RemeshParams};

/// Remeshes `mesh` isotropically to `params.edge_length` by the incremental iterations, keeping
/// sharp features, with every vertex on the input surface. The input must be an oriented
/// manifold (closed or open); exactly coincident vertices are welded and triangles with a
/// repeated corner dropped first. `params` were validated and the budget checked by the caller
/// ([`crate::remesh`]; the mixed path's curved part is a subset of that input).
pub fn remesh(
    mesh: &Mesh,
    params: &RemeshParams,
    progress: &dyn Progress,
) -> Result<(Mesh, RemeshReport), RemeshError> {
    remesh_reusing(mesh, params, progress, None)
}

/// The iterative path's clean-up tolerance at edge length `l` (mm): input edges under L/50 and
/// caps under L/500 are invisible at edge length L but spoil normals and features (see `clean`);
/// L/5 merged too much (the Voron cube's engraving).
pub(crate) fn clean_up_tolerance(l: f64) -> f64 {
    0.02 * l
}

/// [`remesh`], given the surface the planar fast path analysed from the same `mesh` and feature
/// angle with its own clean-up tolerance: this path's surface is made from it where they agree
/// ([`Surface::rebuild_at`]), the same surface [`Surface::build`] makes.
pub(crate) fn remesh_reusing(
    mesh: &Mesh,
    params: &RemeshParams,
    progress: &dyn Progress,
    analysed: Option<Surface>,
) -> Result<(Mesh, RemeshReport), RemeshError> {
    let l = params.edge_length as f64;
    progress.phase("remesh: analyse input", None);
    let tol = clean_up_tolerance(l);
    let surface = match analysed {
        Some(s) => s.rebuild_at(mesh, params.feature_angle, tol)?,
        None => Surface::build(mesh, params.feature_angle, tol)?,
    };
    let mut table = Table::from_surface(&surface);
    let (lo2, hi2) = ((0.8 * l).powi(2), (4.0 / 3.0 * l).powi(2));
    let mut buffers = RelaxBuffers::default();
    let mut line_buffers = LineBuffers::default();

    progress.phase("remesh: refine", None);
    debug_check(&table, "build");
    // The input's triangles are long (a CAD face fan: 15 mm on the drive frame), and a quality
    // flip across a crease just under the feature angle (its 45° chamfer) puts the new
    // diagonal inside the solid; the refinement's midpoints on it were up to 0.7 mm off and
    // some were never projected back (a 0.625 mm stray, 94 self-intersecting pairs). At this
    // stage a flip may move the surface by at most L/50, the clean-up's tolerance.
    table.flip_tol = PRE_FLIP_TOL * l;
    flip_bad_triangles(&mut table);
    table.flip_tol = f64::INFINITY;
    prerefine(&mut table, &surface, hi2);
    table.reorder();
    debug_check(&table, "prerefine");
    relax_and_project(&mut table, &surface, &mut buffers, false);

    progress.phase("remesh: iterate", Some(params.iterations as u64));
    for _ in 0..params.iterations {
        let (lo2_now, hi2_now) = density_thresholds(&table, l, lo2, hi2);
        resample_lines(&mut table, &surface, l, hi2, &mut line_buffers);
        debug_check(&table, "lines");
        split_long_edges(&mut table, &surface, hi2_now, hi2);
        debug_check(&table, "split");
        collapse_short_edges(&mut table, lo2_now, lo2, hi2);
        collapse_needles(&mut table, hi2);
        debug_check(&table, "collapse");
        flip_for_valence(&mut table);
        flip_bad_triangles(&mut table);
        debug_check(&table, "flip");
        relax_and_project(&mut table, &surface, &mut buffers, true);
        debug_check(&table, "relax");
        progress.advance(1);
    }

    // Clean-up: the last relaxation may have left needles next to feature lines and moves it
    // refused; remove the needles, then project every vertex once more (projection only).
    collapse_needles(&mut table, hi2);
    flip_bad_triangles(&mut table);
    debug_check(&table, "final clean-up");
    for _ in 0..2 {
        relax_and_project(&mut table, &surface, &mut buffers, false);
    }
    collapse_strays(&mut table, &surface, 0.05 * l, hi2);
    repair_small_angles(&mut table, hi2, REPAIR_DEG);
    crate::relax::polish(&mut table, &surface, 32.0, 3);
    debug_check(&table, "polish");
    progress.phase("remesh: untangle", None);
    let untangled = crate::untangle::untangle(&mut table, &surface, l, UNTANGLE_ROUNDS);
    debug_check(&table, "untangle");
    progress.phase("remesh: measure", None);
    let out = table.to_mesh();
    let input_pairs = count_self_intersections(mesh, &TriangleBvh::build(mesh), None);
    let (edge_length, feature_edges) = edge_stats(&table);
    let (min_angle_deg, angle_p01_deg) = angle_stats(&out);
    let report = RemeshReport {
        triangles_in: mesh.triangle_count(),
        triangles_out: out.triangle_count(),
        edge_length,
        min_angle_deg,
        angle_p01_deg,
        folded_edges: crate::stats::folded_edges_mesh(&out),
        max_deviation: surface_deviation(
            &out,
            mesh,
            surface.input_bvh.as_ref().unwrap_or(&surface.bvh),
            params.edge_length,
            0.1 * params.edge_length,
        ),
        iterations: params.iterations,
        feature_edges,
        feature_corners: table.kind.iter().filter(|k| **k == Kind::Corner).count(),
        degenerate_dropped: surface.dropped_degenerate,
        input_self_intersecting_pairs: Some(input_pairs),
        untangle_pairs_before: Some(untangled.pairs_before),
        self_intersecting_pairs: Some(untangled.pairs_after),
        untangled_vertices: Some(untangled.vertices_moved),
        untangle_splits: Some(untangled.splits),
        untangle_changes: Some(untangled.topo_changes),
        warnings: untangle_warning(&untangled, input_pairs, l)
            .into_iter()
            .collect(),
    };
    Ok((out, report))
}

/// The warning for self-intersecting pairs the untangle pass left (`input_pairs`: the input's
/// own), if any: the sweeps check each change against its one-ring only, so where two sheets
/// are closer than the edge length their triangles can cross, and another edge length usually
/// meshes that spot differently (teapot at L = 0.26 before session 14; see docs/remesh.md).
pub(crate) fn untangle_warning(
    u: &crate::untangle::Untangled,
    input_pairs: usize,
    l: f64,
) -> Option<String> {
    if u.pairs_after == 0 {
        return None;
    }
    let at = u
        .first_left_at
        .map(|[x, y, z]| format!(", the first near ({x:.3}, {y:.3}, {z:.3}) mm"))
        .unwrap_or_default();
    let input = match input_pairs {
        0 => "the input had none".to_owned(),
        n => format!("the input had {n}"),
    };
    Some(format!(
        "the remeshed surface has {} self-intersecting triangle pairs{at} ({input}): two sheets \
         closer than the edge length {l:.3} mm cross there and the untangle pass could not \
         separate them; a slightly different edge_length (e.g. {:.3} or {:.3} mm) usually \
         meshes that spot without them, a smaller one follows thin walls better",
        u.pairs_after,
        0.97 * l,
        1.03 * l
    ))
}

/// Largest distance between old and new diagonal of the flips before the refinement, in L.
const PRE_FLIP_TOL: f64 = 0.02;

/// Rounds of the final `untangle` pass (each: up to 3 sweeps of local moves, then a re-count).
const UNTANGLE_ROUNDS: usize = 6;

/// Botsch & Kobbelt's band [4/5·L, 4/3·L] has a whole range of stable densities; the
/// refinement lands anywhere in a factor of 2 of the target. While the mean edge is off by more
/// than 3 %, the band is shifted towards the side that corrects it (collapse more when too fine,
/// split more when too coarse), by the measured ratio, within [L·0.8, L] and [L·1.15, L·4/3].
fn density_thresholds(t: &Table, l: f64, lo2: f64, hi2: f64) -> (f64, f64) {
    let mean = edge_stats(t).0.mean;
    let ratio = l / mean;
    if (ratio - 1.0).abs() < 0.03 {
        return (lo2, hi2);
    }
    let lo = (0.8 * l * ratio.max(1.0)).min(l);
    let hi = (4.0 / 3.0 * l * ratio.min(1.0)).max(1.15 * l);
    (lo * lo, hi * hi)
}

/// Longest-edge bisection in sweeps of decreasing threshold (each sweep splits edges longer than
/// 1/√2 of the current longest), down to the split threshold.
fn prerefine(t: &mut Table, s: &Surface, hi2: f64) {
    loop {
        let longest2 = (0..t.face_count())
            .filter(|&f| t.face_alive(f))
            .map(|f| t.len2(3 * f).max(t.len2(3 * f + 1)).max(t.len2(3 * f + 2)))
            .fold(0.0, f64::max);
        if longest2 <= hi2 {
            return;
        }
        let thr2 = hi2.max(0.5 * longest2 * 1.0001);
        let mut splits = 0;
        let mut f = 0;
        while f < t.face_count() {
            if t.face_alive(f) {
                let h = (0..3)
                    .map(|k| 3 * f + k)
                    .max_by(|&x, &y| t.len2(x).total_cmp(&t.len2(y)))
                    .unwrap_or(3 * f);
                if t.len2(h) > thr2 && splittable(t, h) {
                    t.split(h, s);
                    splits += 1;
                }
            }
            f += 1;
        }
        debug_check(t, "prerefine sweep");
        if splits == 0 {
            return;
        }
    }
}

/// Degenerate (collinear) triangles are never split: that only makes more of them. They come
/// only from the input and are flipped away by [`flip_bad_triangles`] first.
pub(crate) fn splittable(t: &Table, h: u32) -> bool {
    let ok = |g: u32| {
        let f = 3 * (g / 3);
        let [a, b, c] = [f, f + 1, f + 2].map(|k| t.p(t.vert[k as usize]));
        crate::ops::quality(a, b, c) > 1e-6
    };
    let o = t.opp[h as usize];
    ok(h) && (o == crate::surface::NONE || ok(o))
}

/// Botsch & Kobbelt step 1: split every edge longer than 4/3·L at its midpoint.
/// Feature edges keep the fixed 4/3·L (`hi2_line`), like collapses: the line resampling sets
/// their count.
///
/// Each face splits only its longest edge over the limit, and only when no longer such edge is in
/// the face across it (that one goes first; the face is visited again after each split).
/// Splitting a shorter edge of a thin triangle cuts off a thinner one: on a rounded block's
/// walls a chain of such splits beside one long edge halved the quality each time until the
/// triangles were collinear (a debug-build invariant failure, "degenerate face").
fn split_long_edges(t: &mut Table, s: &Surface, hi2: f64, hi2_line: f64) {
    let limit = |t: &Table, h: u32| {
        if t.eline[h as usize] == crate::surface::NONE {
            hi2
        } else {
            hi2_line.max(hi2)
        }
    };
    // The longest half-edge of face f over its limit, with its squared length.
    let candidate = |t: &Table, f: u32| {
        (0..3)
            .map(|k| 3 * f + k)
            .filter(|&h| t.len2(h) > limit(t, h))
            .map(|h| (h, t.len2(h)))
            .max_by(|x, y| x.1.total_cmp(&y.1))
    };
    let mut f = 0;
    while f < t.face_count() {
        if t.face_alive(f)
            && let Some((h, l2)) = candidate(t, f)
        {
            let o = t.opp[h as usize];
            let first = o == crate::surface::NONE
                || candidate(t, o / 3).is_none_or(|(g, m2)| g == o || m2 <= l2);
            if first && splittable(t, h) {
                t.split(h, s);
                continue;
            }
        }
        f += 1;
    }
}

/// Step 2: collapse edges shorter than 4/5·L, removing the less constrained end first.
/// Feature edges keep the fixed 4/5·L (`lo2_line`): their count is set by the line resampling.
fn collapse_short_edges(t: &mut Table, lo2: f64, lo2_line: f64, hi2: f64) {
    for f in 0..t.face_count() {
        for k in 0..3 {
            let h = 3 * f + k;
            if !t.face_alive(f) {
                continue;
            }
            let limit = if t.eline[h as usize] == crate::surface::NONE {
                lo2
            } else {
                lo2_line.min(lo2)
            };
            if t.len2(h) >= limit {
                continue;
            }
            // Each edge once per sweep, from the half-edge seen first: the twin's visit would
            // repeat the same tests (perf: a quarter of this pass on the study cube).
            let o = t.opp[h as usize];
            if o != crate::surface::NONE && o < h {
                continue;
            }
            let _ = try_collapse_either(t, h, hi2);
        }
    }
}

/// Collapses the edge of `h`, removing the less constrained end first, else the other. Between
/// two smooth vertices the second try would be the first again (both meet at the midpoint:
/// the same target, rings and checks), so it is not made.
fn try_collapse_either(t: &mut Table, h: u32, hi2: f64) -> bool {
    let (a, b) = (t.vert[h as usize], t.vert[next(h) as usize]);
    let (ka, kb) = (t.kind[a as usize], t.kind[b as usize]);
    let remove_a_first = ka <= kb;
    t.try_collapse(h, !remove_a_first, hi2)
        || (!(ka == Kind::Smooth && kb == Kind::Smooth) && t.try_collapse(h, remove_a_first, hi2))
}

/// Step 3: flip edges that bring the four vertices' valences closer to their targets.
fn flip_for_valence(t: &mut Table) {
    for h in 0..t.vert.len() as u32 {
        let o = t.opp[h as usize];
        if o != crate::surface::NONE && o > h && t.face_alive(h / 3) {
            t.try_flip(h);
        }
    }
}

fn debug_check(t: &Table, what: &str) {
    #[cfg(debug_assertions)]
    if let Err(e) = t.validate() {
        panic!("after {what}: {e}");
    }
    let _ = (t, what);
}

/// Below this shape quality (1 is equilateral; a right isosceles triangle is 0.87) a triangle's
/// edges are flipped if that improves it.
const BAD_QUALITY: f64 = 0.85;

/// Step 3b: flips around badly shaped triangles, whatever the valences say.
fn flip_bad_triangles(t: &mut Table) {
    for f in 0..t.face_count() {
        if !t.face_alive(f) {
            continue;
        }
        let [a, b, c] = [0, 1, 2].map(|k| t.p(t.vert[(3 * f + k) as usize]));
        if crate::ops::quality(a, b, c) >= BAD_QUALITY {
            continue;
        }
        for k in 0..3 {
            if t.try_flip_for_quality(3 * f + k) {
                break;
            }
        }
    }
}

/// Below this shape quality (about 8° minimum angle) a triangle with a short edge is a needle.
const NEEDLE_QUALITY: f64 = 0.15;

/// Collapses the shortest edge of every needle (a triangle of quality < [`NEEDLE_QUALITY`] whose
/// shortest edge is under half its longest), whatever its length against L: needles come from
/// short input feature lines, collinear input triangles and projections, and the band test
/// alone never removes an edge of, say, 0.6·L next to a 1.2·L one. Other bad triangles are
/// caps (an apex near its opposite edge); see [`collapse_cap_apex`].
fn collapse_needles(t: &mut Table, hi2: f64) {
    for f in 0..t.face_count() {
        if !t.face_alive(f) {
            continue;
        }
        let [a, b, c] = [0, 1, 2].map(|k| t.p(t.vert[(3 * f + k) as usize]));
        if crate::ops::quality(a, b, c) >= NEEDLE_QUALITY {
            continue;
        }
        let mut hs = [3 * f, 3 * f + 1, 3 * f + 2];
        hs.sort_by(|&x, &y| t.len2(x).total_cmp(&t.len2(y)));
        if t.len2(hs[0]) > 0.25 * t.len2(hs[2]) {
            collapse_cap_apex(t, hs[2], hi2);
            continue;
        }
        for h in hs {
            if try_collapse_either(t, h, hi2) {
                break;
            }
            // Only the short edges are candidates; the longest stays.
            if h == hs[1] {
                break;
            }
        }
    }
}

/// A cap whose long edge cannot be flipped (a feature edge, or the flip is refused) keeps its
/// apex on that edge: smooth vertices of a patch narrower than L are projected onto the patch's
/// border, i.e. onto the feature line, and flatten their triangles (spur gear: 0° triangles on
/// every flank). The apex is merged into the nearer end of the long edge instead.
fn collapse_cap_apex(t: &mut Table, long: u32, hi2: f64) {
    if t.try_flip_for_quality(long) {
        return;
    }
    // Half-edges apex → a and b → apex of the cap's face.
    let (to_a, from_b) = (crate::table::prev(long), next(long));
    let apex = t.vert[to_a as usize];
    if t.kind[apex as usize] == Kind::Corner {
        return;
    }
    let mut order = [(to_a, true), (from_b, false)];
    if t.len2(from_b) < t.len2(to_a) {
        order.swap(0, 1);
    }
    for (h, apex_is_origin) in order {
        // Remove the apex: keep the other end.
        if t.try_collapse(h, !apex_is_origin, hi2) {
            return;
        }
    }
}

/// Removes smooth vertices still farther than `tol` from their patch after the final
/// projections (their projection was refused because a triangle around them would fold: a
/// split midpoint across a concave outline), each by a collapse into a neighbour, which stays
/// where it is (on the surface).
fn collapse_strays(t: &mut Table, s: &Surface, tol: f64, hi2: f64) {
    let tol2 = tol * tol;
    for v in 0..t.pos.len() as u32 {
        let vi = v as usize;
        if t.kind[vi] != Kind::Smooth {
            continue;
        }
        let patch = t.fpatch[(t.vout[vi] / 3) as usize];
        let (q, _) = crate::project::onto_patch(s, patch, t.pos[vi], t.home[vi]);
        if (q - t.pos[vi]).length_squared() <= tol2 {
            continue;
        }
        let mut outs = Vec::new();
        t.for_each_out(v, |h| outs.push(h));
        for h in outs {
            // h leaves v: keep its head.
            if t.try_collapse_to(h, false, hi2, false) {
                break;
            }
        }
    }
}

/// Triangles under this smallest angle (degrees) get [`repair_small_angles`].
const REPAIR_DEG: f64 = 30.0;

/// Topological repair of the few triangles that are still badly shaped after the iterations
/// (the study cube read from its STL: one 24.7° triangle beside an edge; needles beside
/// valence-3 vertices on the models). For each triangle whose smallest angle is under
/// `min_deg`, every legal flip of its edges and every legal collapse that removes one of its
/// non-corner vertices into a neighbour (which stays where it is, on the surface) is evaluated
/// by the smallest angle of the triangles it leaves; the best one is made if that raises the
/// smallest angle of the region it changes. Removing a valence-3 vertex is such a collapse, and
/// a needle whose own edges cannot collapse (valence-3 apex, link condition) usually has a
/// vertex that can. Each change strictly raises the local minimum, so this ends.
fn repair_small_angles(t: &mut Table, hi2: f64, min_deg: f64) {
    let cos_limit = min_deg.to_radians().cos();
    for _ in 0..3 {
        let mut changed = 0;
        for f in 0..t.face_count() {
            if !t.face_alive(f) {
                continue;
            }
            let vs = [0, 1, 2].map(|k| t.vert[(3 * f + k) as usize]);
            let [a, b, c] = vs.map(|v| t.p(v));
            let worst = crate::ops::max_cos(a, b, c);
            if worst <= cos_limit {
                continue;
            }
            // (new worst cosine, what to do): only changes whose new triangles all beat this
            // face (which is in the changed region, so the region's minimum rises).
            let mut best: Option<(f64, Repair)> = None;
            let mut consider = |after: f64, op: Repair| {
                if after < worst - 1e-9 && best.as_ref().is_none_or(|b| after < b.0) {
                    best = Some((after, op));
                }
            };
            for k in 0..3 {
                if let Some(after) = t.flip_max_cos(3 * f + k) {
                    consider(after, Repair::Flip(3 * f + k));
                }
            }
            for v in vs {
                if t.kind[v as usize] == Kind::Corner {
                    continue;
                }
                let mut outs = Vec::new();
                t.for_each_out(v, |h| outs.push(h));
                for h in outs {
                    if let Some(plan) = t.collapse_plan(h, false, hi2, false) {
                        consider(t.collapse_max_cos(&plan), Repair::Collapse(plan));
                    }
                }
            }
            match best {
                Some((_, Repair::Flip(h))) => t.flip(h),
                Some((_, Repair::Collapse(plan))) => t.apply_collapse(plan),
                None => continue,
            }
            changed += 1;
        }
        debug_check(t, "repair small angles");
        if changed == 0 {
            break;
        }
    }
}

/// A change chosen by [`repair_small_angles`].
enum Repair {
    Flip(u32),
    Collapse(crate::ops::CollapsePlan),
}

#[cfg(test)]
mod tests {
    use glam::Vec3;
    use solidtex_mesh::Mesh;

    use super::*;

    /// A flat 4 × 4 mm plate (open, z = 0) of right isosceles triangles, 0.5 mm grid, with one
    /// triangle replaced by three around an extra point `p` (a valence-3 vertex).
    fn plate_with_point(p: [f32; 2]) -> (Surface, Table) {
        let n = 8u32;
        let mut positions = Vec::new();
        for j in 0..=n {
            for i in 0..=n {
                positions.push(Vec3::new(0.5 * i as f32, 0.5 * j as f32, 0.0));
            }
        }
        let id = |i: u32, j: u32| j * (n + 1) + i;
        let mut triangles = Vec::new();
        for j in 0..n {
            for i in 0..n {
                triangles.push([id(i, j), id(i + 1, j), id(i + 1, j + 1)]);
                triangles.push([id(i, j), id(i + 1, j + 1), id(i, j + 1)]);
            }
        }
        // Cell (3, 3)'s lower triangle (1.5, 1.5), (2, 1.5), (2, 2) gets the extra point.
        let k = (2 * (3 * n + 3)) as usize;
        let [a, b, c] = triangles[k];
        let q = positions.len() as u32;
        positions.push(Vec3::new(p[0], p[1], 0.0));
        triangles[k] = [a, b, q];
        triangles.push([b, c, q]);
        triangles.push([c, a, q]);
        let s = Surface::build(&Mesh::new(positions, triangles), 45.0, 1e-4).expect("surface");
        let t = Table::from_surface(&s);
        (s, t)
    }

    fn min_angle_deg(t: &Table) -> f64 {
        (0..t.face_count())
            .filter(|&f| t.face_alive(f))
            .map(|f| {
                let [a, b, c] = [0, 1, 2].map(|k| t.p(t.vert[(3 * f + k) as usize]));
                crate::ops::max_cos(a, b, c).acos().to_degrees()
            })
            .fold(180.0, f64::min)
    }

    fn live_faces_on_plane(t: &Table) -> bool {
        (0..t.pos.len())
            .filter(|&v| t.kind[v] != Kind::Dead)
            .all(|v| t.pos[v].z == 0.0)
    }

    #[test]
    fn needles_at_a_valence_three_vertex_are_removed() {
        // The extra point 0.03 mm from corner (1.5, 1.5): two needles of about 2°.
        let (_, mut t) = plate_with_point([1.53, 1.51]);
        assert!(min_angle_deg(&t) < 5.0);
        let faces = t.live_faces();
        repair_small_angles(&mut t, (4.0f64 / 3.0 * 0.5).powi(2), 30.0);
        t.validate().expect("valid table");
        assert_eq!(t.live_faces(), faces - 2, "the valence-3 vertex is removed");
        assert!(min_angle_deg(&t) >= 44.9, "{}", min_angle_deg(&t));
        assert!(live_faces_on_plane(&t));
    }

    #[test]
    fn cap_beside_a_long_edge_is_repaired() {
        // The extra point just inside the diagonal of the cell: a cap (apex near its long edge).
        let (_, mut t) = plate_with_point([1.76, 1.74]);
        let before = min_angle_deg(&t);
        assert!(before < 5.0, "{before}");
        repair_small_angles(&mut t, (4.0f64 / 3.0 * 0.5).powi(2), 30.0);
        t.validate().expect("valid table");
        let after = min_angle_deg(&t);
        assert!(after >= 25.0, "{before} -> {after}");
        assert!(live_faces_on_plane(&t));
    }

    #[test]
    fn well_shaped_mesh_is_left_alone() {
        let (_, mut t) = plate_with_point([1.85, 1.65]);
        let before = (t.vert.clone(), t.pos.clone());
        let angle = min_angle_deg(&t);
        repair_small_angles(&mut t, (4.0f64 / 3.0 * 0.5).powi(2), angle - 1.0);
        assert_eq!((t.vert.clone(), t.pos.clone()), before);
    }

    #[test]
    fn pairs_left_by_the_untangle_pass_are_warned() {
        let clean = crate::untangle::Untangled::default();
        assert_eq!(untangle_warning(&clean, 0, 0.26), None);
        let left = crate::untangle::Untangled {
            pairs_before: 4,
            pairs_after: 3,
            first_left_at: Some([9.17, 0.04, 6.69]),
            ..Default::default()
        };
        let w = untangle_warning(&left, 0, 0.26).expect("warned");
        for part in [
            "3 self-intersecting triangle pairs",
            "near (9.170, 0.040, 6.690) mm",
            "the input had none",
            "edge length 0.260 mm",
            "edge_length (e.g. 0.252 or 0.268 mm)",
        ] {
            assert!(w.contains(part), "{part:?} not in {w:?}");
        }
        let w = untangle_warning(&left, 35, 0.26).expect("warned");
        assert!(w.contains("the input had 35"), "{w}");
    }
}

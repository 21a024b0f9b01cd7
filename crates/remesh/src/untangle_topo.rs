//! Topological fallback of the `untangle` pass: collapses and flips at the pairs that vertex
//! moves and splits left.
//!
//! Where a wall is thinner than about L/2 (the teapot's spout near its tip: 0.07–0.12 mm at
//! L = 0.26 mm), the sweeps can leave an edge of one side of the wall whose two ends are also
//! vertices of the other side: both its triangles dip to their own side, and that ridge crosses
//! the other side's triangles between the same two vertices. No position of one vertex separates
//! them (both sides hang on the same vertices) and a split only adds a vertex to the ridge; the
//! connectivity is what is wrong. For every triangle of a remaining pair, each legal collapse of
//! one of its edges (either direction; the kept vertex stays where it is, on the surface; every
//! check of `collapse_plan`) and each flip of its edges is evaluated by the exact number of
//! intersecting pairs its new triangles take part in, against the triangles it replaces; the
//! best one that lowers that count is made. Flips keep the topological checks (interior, not a
//! feature edge, valences, no edge made twice) but not the sweeps' orientation test: the
//! triangles to undo are the turned ones, which that test protects. A quality floor applies.

use glam::Vec3;
use solidtex_mesh::intersect::triangles_intersect;
use solidtex_mesh::{Aabb, TriangleBvh};

use crate::ops::{CollapsePlan, quality};
use crate::surface::NONE;
use crate::table::{Table, next, prev};

/// A triangle as vertex ids and positions.
type Tri = ([u32; 3], [Vec3; 3]);

/// No new triangle may be worse than this shape quality (the untangling moves' own limit).
const MIN_QUALITY: f64 = 1e-3;

/// One change considered at a pair.
enum Change {
    Collapse(CollapsePlan),
    Flip(u32),
}

/// Collapses or flips at the table faces `faces` (those of the remaining pairs), each only if it
/// lowers the local count of intersecting pairs. `bvh` is over the triangles of a snapshot taken
/// before, `face_of` maps its triangles to table faces, `slack` (mm) is how far its boxes may be
/// stale already. Returns the number of changes made.
pub(crate) fn collapse_or_flip(
    t: &mut Table,
    bvh: &TriangleBvh,
    face_of: &[u32],
    faces: &[u32],
    hi2: f64,
    mut slack: f32,
) -> usize {
    let mut made = 0;
    for &f in faces {
        if !t.face_alive(f) {
            continue;
        }
        // (hits after, -quality after, change, how far the snapshot's boxes go stale).
        let mut best: Option<(usize, f64, Change, f32)> = None;
        let mut consider = |after: usize, q: f64, change: Change, stale: f32, before: usize| {
            if after < before && best.as_ref().is_none_or(|b| (after, -q) < (b.0, b.1)) {
                best = Some((after, -q, change, stale));
            }
        };
        for k in 0..3 {
            let h = 3 * f + k;
            for keep_origin in [false, true] {
                let Some(plan) = t.collapse_plan(h, keep_origin, hi2, false) else {
                    continue;
                };
                let (old, new, skip) = collapse_triangles(t, &plan);
                let Some(q) = min_quality(&new) else {
                    continue;
                };
                let stale = (t.p(plan.rm) - plan.target).length() as f32;
                let before = hits(t, bvh, face_of, &old, &skip, slack);
                let after = hits(t, bvh, face_of, &new, &skip, slack + stale);
                consider(after, q, Change::Collapse(plan), stale, before);
            }
            if flippable(t, h) {
                let (old, new, skip) = flip_triangles(t, h);
                let Some(q) = min_quality(&new) else {
                    continue;
                };
                // The flipped faces' boxes cover the old quad: stale by at most its diameter.
                let stale = old
                    .iter()
                    .flat_map(|(_, p)| {
                        p.iter()
                            .flat_map(|&x| p.iter().map(move |&y| x.distance(y)))
                    })
                    .fold(0.0, f32::max);
                let before = hits(t, bvh, face_of, &old, &skip, slack);
                let after = hits(t, bvh, face_of, &new, &skip, slack + stale);
                consider(after, q, Change::Flip(h), stale, before);
            }
        }
        if let Some((_, _, change, stale)) = best {
            match change {
                Change::Collapse(plan) => t.apply_collapse(plan),
                Change::Flip(h) => t.flip(h),
            }
            slack += stale;
            made += 1;
        }
    }
    made
}

/// The triangles around both ends of a planned collapse, before and after it, and the faces
/// they are (all of them change or go).
fn collapse_triangles(t: &Table, plan: &CollapsePlan) -> (Vec<Tri>, Vec<Tri>, Vec<u32>) {
    let ho = t.opp[plan.h as usize];
    let (f0, f1) = (plan.h / 3, if ho == NONE { NONE } else { ho / 3 });
    let (mut old, mut new, mut skip) = (Vec::new(), Vec::new(), Vec::new());
    for v in [plan.rm, plan.keep] {
        t.for_each_out(v, |g| {
            let f = g / 3;
            if skip.contains(&f) {
                return;
            }
            skip.push(f);
            let ids = [v, t.to(g), t.vert[prev(g) as usize]];
            old.push((ids, ids.map(|x| t.pos[x as usize].as_vec3())));
            if f == f0 || f == f1 {
                return;
            }
            let ids = ids.map(|x| if x == plan.rm { plan.keep } else { x });
            let pos = ids.map(|x| {
                if x == plan.keep {
                    plan.target.as_vec3()
                } else {
                    t.pos[x as usize].as_vec3()
                }
            });
            new.push((ids, pos));
        });
    }
    (old, new, skip)
}

/// The edge of `h` may be flipped: interior, not a feature edge, no valence below 3 and no
/// edge or chord made twice. Unlike the sweeps' flips, the new triangles' orientation is not
/// judged against the old ones (those may be the turned-over ones); the count of crossings and
/// the quality floor decide.
fn flippable(t: &Table, h: u32) -> bool {
    let ho = t.opp[h as usize];
    if ho == NONE || t.eline[h as usize] != NONE {
        return false;
    }
    let (a, b) = (t.vert[h as usize], t.to(h));
    let (c, d) = (t.vert[prev(h) as usize], t.vert[prev(ho) as usize]);
    if c == d || t.val[a as usize] <= 3 || t.val[b as usize] <= 3 || t.same_line(c, d) {
        return false;
    }
    let mut adjacent = false;
    t.for_each_neighbor(c, |x, _| adjacent |= x == d);
    !adjacent
}

/// The two triangles of the edge of `h` before and after flipping it, and their faces.
fn flip_triangles(t: &Table, h: u32) -> (Vec<Tri>, Vec<Tri>, Vec<u32>) {
    let ho = t.opp[h as usize];
    let (a, b) = (t.vert[h as usize], t.to(h));
    let (c, d) = (t.vert[prev(h) as usize], t.vert[prev(ho) as usize]);
    let tri = |ids: [u32; 3]| (ids, ids.map(|x| t.pos[x as usize].as_vec3()));
    let old = vec![tri([a, b, c]), tri([b, a, d])];
    let new = vec![tri([d, b, c]), tri([c, a, d])];
    debug_assert_eq!(t.to(next(h)), c);
    (old, new, vec![h / 3, ho / 3])
}

/// The worst shape quality of `tris`, or `None` if one is below [`MIN_QUALITY`].
fn min_quality(tris: &[Tri]) -> Option<f64> {
    let q = tris
        .iter()
        .map(|(_, p)| {
            let [a, b, c] = p.map(|x| x.as_dvec3());
            quality(a, b, c)
        })
        .fold(f64::INFINITY, f64::min);
    (q >= MIN_QUALITY).then_some(q)
}

/// Intersecting pairs that `tris` take part in: among themselves, and against the live table
/// faces near them (found with `bvh`, whose boxes are stale by at most `slack` mm) other than
/// `skip` (the faces `tris` stand for).
fn hits(
    t: &Table,
    bvh: &TriangleBvh,
    face_of: &[u32],
    tris: &[Tri],
    skip: &[u32],
    slack: f32,
) -> usize {
    let mut n = 0;
    for (i, &(ids, p)) in tris.iter().enumerate() {
        for &(ids2, p2) in &tris[i + 1..] {
            n += triangles_intersect(p, ids, p2, ids2) as usize;
        }
        let mut b = Aabb::EMPTY;
        p.iter().for_each(|&c| b.grow(c));
        b.min -= Vec3::splat(slack);
        b.max += Vec3::splat(slack);
        bvh.for_each_in_aabb(&b, |j| {
            let g = face_of[j as usize];
            if !t.face_alive(g) || skip.contains(&g) {
                return;
            }
            let ids2 = [0, 1, 2].map(|k| t.vert[(3 * g + k) as usize]);
            let p2 = ids2.map(|x| t.pos[x as usize].as_vec3());
            n += triangles_intersect(p, ids, p2, ids2) as usize;
        });
    }
    n
}

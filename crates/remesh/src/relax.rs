//! Tangential relaxation and projection, in parallel (Jacobi style: new positions are computed
//! from the old ones, checked, then written).
//!
//! Smooth vertices move to the area-weighted centroid of their one-ring triangles, restricted to
//! the tangent plane (Botsch & Kobbelt 2004, §4; the area weighting follows CGAL's isotropic
//! remeshing), then onto their patch. Line vertices move to the midpoint of their two feature
//! neighbours along the line's tangent, then onto their line. Corners stay.

use glam::DVec3;
use rayon::prelude::*;

use crate::ops::{max_cos, move_ok, orientation_ok};
use crate::project::{onto_line, onto_patch};
use crate::surface::{Kind, NONE, Surface};
use crate::table::{Table, prev};

/// Scratch buffers reused across iterations.
#[derive(Debug, Default)]
pub(crate) struct RelaxBuffers {
    target: Vec<(DVec3, u32)>,
    keep: Vec<bool>,
    /// Per face: [`FACE_OK`], [`FACE_BAD`] or [`FACE_ASK_VERTEX`].
    face: Vec<u8>,
}

const FACE_OK: u8 = 0;
const FACE_BAD: u8 = 1;
/// A sliver that turned: acceptable if it agrees with the moving vertex's one-ring normal.
const FACE_ASK_VERTEX: u8 = 2;
/// As in `ops`: below this a triangle may not be made unless it was already worse.
const MIN_QUALITY: f64 = 0.12;

/// One relaxation + projection pass; `relax = false` only projects.
pub(crate) fn relax_and_project(t: &mut Table, s: &Surface, buf: &mut RelaxBuffers, relax: bool) {
    let nv = t.pos.len();
    (0..nv as u32)
        .into_par_iter()
        .map(|v| {
            let vi = v as usize;
            let p = t.pos[vi];
            match t.kind[vi] {
                Kind::Smooth => {
                    let q = if relax { smooth_target(t, v) } else { p };
                    onto_patch(s, t.fpatch[(t.vout[vi] / 3) as usize], q, t.home[vi])
                }
                Kind::Line => {
                    let q = if relax { line_target(t, v) } else { p };
                    onto_line(s, t.tag[vi], q, t.home[vi])
                }
                Kind::Corner | Kind::Dead => (p, t.home[vi]),
            }
        })
        .collect_into_vec(&mut buf.target);
    let target = &buf.target;
    // Each triangle is judged once with all three corners moved (the same test for all three);
    // only slivers need their vertex's one-ring as the reference (see `move_ok`). This was a
    // quarter of the whole run when every vertex re-tested its six triangles.
    if relax {
        (0..t.face_count())
            .into_par_iter()
            .map(|f| {
                if !t.face_alive(f) {
                    return FACE_OK;
                }
                let [a, b, c] = [0, 1, 2].map(|k| t.vert[(3 * f + k) as usize] as usize);
                let old = [t.pos[a], t.pos[b], t.pos[c]];
                let new = [target[a].0, target[b].0, target[c].0];
                let n_old = (old[1] - old[0]).cross(old[2] - old[0]);
                let n_new = (new[1] - new[0]).cross(new[2] - new[0]);
                let q_old = crate::ops::quality(old[0], old[1], old[2]);
                let shape_ok =
                    crate::ops::quality(new[0], new[1], new[2]) >= q_old.min(MIN_QUALITY);
                if crate::ops::normals_agree(n_old, n_new) && shape_ok {
                    FACE_OK
                } else if q_old < MIN_QUALITY && shape_ok {
                    FACE_ASK_VERTEX
                } else {
                    FACE_BAD
                }
            })
            .collect_into_vec(&mut buf.face);
    }
    let face = &buf.face;
    // A move is kept only if no triangle around the vertex flips with every neighbour moved too.
    (0..nv as u32)
        .into_par_iter()
        .map(|v| {
            let vi = v as usize;
            if matches!(t.kind[vi], Kind::Corner | Kind::Dead) {
                return false;
            }
            let mut ok = true;
            if relax {
                // The ring normal once per vertex, not once per sliver around it (quadratic in
                // the valence at a 1 000-triangle cap fan).
                let ring = std::cell::Cell::new(None);
                let ring_normal = || {
                    ring.get().unwrap_or_else(|| {
                        let n = t.ring_normal(v);
                        ring.set(Some(n));
                        n
                    })
                };
                t.for_each_out(v, |h| {
                    ok &= match face[(h / 3) as usize] {
                        FACE_OK => true,
                        FACE_BAD => false,
                        _ => {
                            let (x, y) = (t.to(h) as usize, t.vert[prev(h) as usize] as usize);
                            let old = [t.pos[vi], t.pos[x], t.pos[y]];
                            let new = [target[vi].0, target[x].0, target[y].0];
                            move_ok(old, new, ring_normal)
                        }
                    };
                });
                return ok;
            }
            // Projection-only: judge against the input's normal where the vertex lands, so a
            // fold left by refused moves is undone rather than kept.
            let reference = if !relax && t.kind[vi] == Kind::Smooth {
                let [a, b, c] = s.tri_pos(target[vi].1);
                (b - a).cross(c - a)
            } else {
                DVec3::ZERO
            };
            t.for_each_out(v, |h| {
                let (x, y) = (t.to(h) as usize, t.vert[prev(h) as usize] as usize);
                let (old, new) = (
                    [t.pos[vi], t.pos[x], t.pos[y]],
                    [target[vi].0, target[x].0, target[y].0],
                );
                // Projection-only moves are tiny and restore the surface: only orientation counts.
                ok &= orientation_ok(old, new, reference);
            });
            ok
        })
        .collect_into_vec(&mut buf.keep);
    settle(t, &buf.target, &mut buf.keep, relax);
    t.pos
        .par_iter_mut()
        .zip(t.home.par_iter_mut())
        .zip(buf.target.par_iter().zip(buf.keep.par_iter()))
        .for_each(|((p, home), (&(q, h), &keep))| {
            if keep {
                *p = q;
                *home = h;
            }
        });
}

/// The tests above judge each triangle with all three corners moved; when one corner's move is
/// refused (by another of its triangles) and the others go ahead, the triangle ends up in a
/// state nobody checked. Two neighbours moving onto one point of a zig-zag cap's sliver
/// (rounded block, L = 0.25) made a zero-area triangle that way (a debug-build invariant
/// failure). Every triangle is checked as it will really be, and one made nearly degenerate
/// refuses the moves of all its corners, until nothing changes (refusals only grow, and the
/// unmoved mesh is valid, so this ends; in practice one or two rounds on a few triangles).
///
/// Only degeneracy is refused here, which no later pass repairs. Also refusing mixed triangles
/// that turn over, or applying the relaxation's whole shape rule, froze vertices that the next
/// passes needed to move: 3 self-intersecting pairs on the Voron cube at L = 1, a 0.92° needle
/// between feature lines L/10 apart (tests `voron_design_cube_…`, `feature_lines_closer_…`).
/// Quality under which [`settle`] refuses to make a triangle (about a 0.06° smallest angle).
const SETTLE_QUALITY: f64 = 1e-3;

fn settle(t: &Table, target: &[(DVec3, u32)], keep: &mut [bool], relax: bool) {
    let bad = |f: u32, keep: &[bool]| -> bool {
        if !t.face_alive(f) {
            return false;
        }
        let vs = [0, 1, 2].map(|k| t.vert[(3 * f + k) as usize] as usize);
        // Cheap exits (perf: this pass was 6 % of the study cube's iterations without them):
        // nothing moves, or a relaxation triangle with all three moved, which the per-face
        // test above already held to a stricter shape rule.
        // The all-moved test first: it reads only `keep`, and holds for most triangles.
        if (relax && vs.iter().all(|&v| keep[v]))
            || !vs.iter().any(|&v| keep[v] && target[v].0 != t.pos[v])
        {
            return false;
        }
        let old = vs.map(|v| t.pos[v]);
        let new = vs.map(|v| if keep[v] { target[v].0 } else { t.pos[v] });
        let q_old = crate::ops::quality(old[0], old[1], old[2]);
        crate::ops::quality(new[0], new[1], new[2]) < q_old.min(SETTLE_QUALITY)
    };
    let mut faces: Vec<u32> = (0..t.face_count())
        .into_par_iter()
        .filter(|&f| bad(f, keep))
        .collect();
    while !faces.is_empty() {
        let mut touched = Vec::new();
        for &f in &faces {
            for k in 0..3 {
                let v = t.vert[(3 * f + k) as usize];
                if std::mem::replace(&mut keep[v as usize], false) {
                    t.for_each_out(v, |h| touched.push(h / 3));
                }
            }
        }
        touched.sort_unstable();
        touched.dedup();
        faces = touched.into_iter().filter(|&f| bad(f, keep)).collect();
    }
}

/// Area-weighted centroid of the one-ring triangles, moved back into the tangent plane.
pub(crate) fn smooth_target(t: &Table, v: u32) -> DVec3 {
    let p = t.p(v);
    let (mut centroid, mut area, mut normal) = (DVec3::ZERO, 0.0, DVec3::ZERO);
    t.for_each_out(v, |h| {
        let (x, y) = (t.p(t.to(h)), t.p(t.vert[prev(h) as usize]));
        let n = (x - p).cross(y - p);
        let a = n.length();
        centroid += a * (p + x + y);
        area += a;
        normal += n;
    });
    if area <= 0.0 {
        return p;
    }
    let c = centroid / (3.0 * area);
    let n = normal.normalize_or_zero();
    c - n * n.dot(c - p)
}

/// Midpoint of the two feature neighbours, along the line's tangent.
pub(crate) fn line_target(t: &Table, v: u32) -> DVec3 {
    let line = t.tag[v as usize];
    let mut ends = [NONE; 2];
    let mut k = 0;
    t.for_each_neighbor(v, |x, h| {
        // The closing neighbour of a boundary fan is a boundary (feature) edge by definition.
        let feature = if h == NONE {
            true
        } else {
            t.eline[h as usize] == line
        };
        if feature {
            if k < 2 {
                ends[k] = x;
            }
            k += 1;
        }
    });
    if k != 2 {
        return t.p(v);
    }
    let (a, b) = (t.p(ends[0]), t.p(ends[1]));
    let p = t.p(v);
    let dir = (b - a).normalize_or_zero();
    p + dir * dir.dot(0.5 * (a + b) - p)
}

/// Largest cosine of any angle around `v` if it were at `p`, and whether all its triangles keep
/// their orientation.
pub(crate) fn ring_max_cos(t: &Table, v: u32, p: DVec3) -> (f64, bool) {
    let old = t.p(v);
    let (mut worst, mut oriented) = (-1.0f64, true);
    t.for_each_out(v, |h| {
        let (x, y) = (t.p(t.to(h)), t.p(t.vert[prev(h) as usize]));
        worst = worst.max(max_cos(p, x, y));
        oriented &= crate::ops::normals_agree((x - old).cross(y - old), (x - p).cross(y - p));
    });
    (worst, oriented)
}

/// Local polish after the iterations, one vertex at a time (Gauss–Seidel): every non-corner
/// vertex of a triangle whose smallest angle is under `min_deg` moves to its relaxation target,
/// projected, if that raises the smallest angle of its one-ring. The global Jacobi relaxation
/// leaves a few such triangles beside feature lines (the study cube read from its STL file:
/// one triangle of 24.7° among 530 k); this touches only them.
pub(crate) fn polish(t: &mut Table, s: &Surface, min_deg: f64, rounds: usize) {
    let cos_limit = min_deg.to_radians().cos();
    for _ in 0..rounds {
        let mut moved = 0;
        for f in 0..t.face_count() {
            if !t.face_alive(f) {
                continue;
            }
            let vs = [0, 1, 2].map(|k| t.vert[(3 * f + k) as usize]);
            let [a, b, c] = vs.map(|v| t.p(v));
            if max_cos(a, b, c) <= cos_limit {
                continue;
            }
            for v in vs {
                let vi = v as usize;
                let p = t.p(v);
                let goal = match t.kind[vi] {
                    Kind::Smooth => smooth_target(t, v),
                    Kind::Line => line_target(t, v),
                    Kind::Corner | Kind::Dead => continue,
                };
                let (mut best, _) = ring_max_cos(t, v, p);
                let mut choice = None;
                // The full step and shorter or longer ones: the relaxation target is the
                // centroid, not the best position for the worst angle.
                for f in [1.0, 0.5, 1.5, 2.0] {
                    let q = p + (goal - p) * f;
                    let (q, home) = if t.kind[vi] == Kind::Smooth {
                        onto_patch(s, t.fpatch[(t.vout[vi] / 3) as usize], q, t.home[vi])
                    } else {
                        onto_line(s, t.tag[vi], q, t.home[vi])
                    };
                    let (after, oriented) = ring_max_cos(t, v, q);
                    if oriented && after < best {
                        (best, choice) = (after, Some((q, home)));
                    }
                }
                if let Some((q, home)) = choice {
                    t.pos[vi] = q;
                    t.home[vi] = home;
                    moved += 1;
                }
            }
        }
        if moved == 0 {
            break;
        }
    }
}

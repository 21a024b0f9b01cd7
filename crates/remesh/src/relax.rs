//! Tangential relaxation and projection, in parallel (Jacobi style: new positions are computed
//! from the old ones, checked, then written).
//!
//! Smooth vertices move to the area-weighted centroid of their one-ring triangles, restricted to
//! the tangent plane (Botsch & Kobbelt 2004, §4; the area weighting follows CGAL's isotropic
//! remeshing), then onto their patch. Line vertices move to the midpoint of their two feature
//! neighbours along the line's tangent, then onto their line. Corners stay.

use glam::DVec3;
use rayon::prelude::*;

use crate::ops::{move_ok, orientation_ok};
use crate::project::{onto_line, onto_patch};
use crate::surface::{Kind, NONE, Surface};
use crate::table::{Table, prev};

/// Scratch buffers reused across iterations.
#[derive(Debug, Default)]
pub(crate) struct RelaxBuffers {
    target: Vec<(DVec3, u32)>,
    keep: Vec<bool>,
}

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
    // A move is kept only if no triangle around the vertex flips with every neighbour moved too.
    (0..nv as u32)
        .into_par_iter()
        .map(|v| {
            let vi = v as usize;
            if matches!(t.kind[vi], Kind::Corner | Kind::Dead) {
                return false;
            }
            let mut ok = true;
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
                ok &= if relax {
                    move_ok(old, new, || t.ring_normal(v))
                } else {
                    orientation_ok(old, new, reference)
                };
            });
            ok
        })
        .collect_into_vec(&mut buf.keep);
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

/// Area-weighted centroid of the one-ring triangles, moved back into the tangent plane.
fn smooth_target(t: &Table, v: u32) -> DVec3 {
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
fn line_target(t: &Table, v: u32) -> DVec3 {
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

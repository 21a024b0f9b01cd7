//! Projection onto the input surface, restricted to a vertex's own patch or feature line.
//!
//! Vertices move by less than an edge length per pass, so projection first walks from the
//! vertex's previous input triangle (its *home*) to neighbouring triangles of the same patch
//! while that brings the closest point nearer. The walk only finds a local minimum (on the Voron
//! cube it ended up to 3.8 mm off), so a patch-filtered BVH query bounded by the walk's distance
//! then confirms or corrects it. Planar patches and straight lines project in closed form (exactly, which keeps a CAD cube's faces and edges exact).

use glam::DVec3;

use crate::surface::{NONE, Surface};

/// Where on a triangle the closest point lies.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Region {
    Inside,
    /// On the boundary (edge or vertex).
    Border,
}

/// Closest point on triangle (a, b, c) to p (Ericson, *Real-Time Collision Detection*, 5.1.5).
pub(crate) fn closest_on_triangle(p: DVec3, a: DVec3, b: DVec3, c: DVec3) -> (DVec3, Region) {
    let (ab, ac, ap) = (b - a, c - a, p - a);
    let (d1, d2) = (ab.dot(ap), ac.dot(ap));
    if d1 <= 0.0 && d2 <= 0.0 {
        return (a, Region::Border);
    }
    let bp = p - b;
    let (d3, d4) = (ab.dot(bp), ac.dot(bp));
    if d3 >= 0.0 && d4 <= d3 {
        return (b, Region::Border);
    }
    let vc = d1 * d4 - d3 * d2;
    if vc <= 0.0 && d1 >= 0.0 && d3 <= 0.0 {
        let v = d1 / (d1 - d3);
        return (a + ab * v, Region::Border);
    }
    let cp = p - c;
    let (d5, d6) = (ab.dot(cp), ac.dot(cp));
    if d6 >= 0.0 && d5 <= d6 {
        return (c, Region::Border);
    }
    let vb = d5 * d2 - d1 * d6;
    if vb <= 0.0 && d2 >= 0.0 && d6 <= 0.0 {
        let w = d2 / (d2 - d6);
        return (a + ac * w, Region::Border);
    }
    let va = d3 * d6 - d5 * d4;
    if va <= 0.0 && (d4 - d3) >= 0.0 && (d5 - d6) >= 0.0 {
        let w = (d4 - d3) / ((d4 - d3) + (d5 - d6));
        return (b + (c - b) * w, Region::Border);
    }
    let denom = 1.0 / (va + vb + vc);
    let (v, w) = (vb * denom, vc * denom);
    if !denom.is_finite() {
        // Degenerate triangle: fall back to its first corner.
        return (a, Region::Border);
    }
    (a + ab * v + ac * w, Region::Inside)
}

/// Closest point to `p` on the surface of `patch`, walking from input triangle `home`.
pub(crate) fn onto_patch(s: &Surface, patch: u32, p: DVec3, home: u32) -> (DVec3, u32) {
    if let Some((n, d)) = s.patch_plane[patch as usize] {
        // In closed form onto the plane (exact on a CAD face), but clamped to the face: a
        // relaxed vertex can leave a non-convex face across its outline (spur gear at L = 0.4:
        // a bottom-face vertex 0.27 mm out in a tooth gap). The face's own triangle holds it in
        // the common case, one closest-point test.
        let q = p - n * (n.dot(p) - d);
        let [a, b, c] = s.tri_pos(home);
        if closest_on_triangle(q, a, b, c).1 == Region::Inside {
            return (q, home);
        }
        let (r, t) = walk_patch(s, patch, q, home);
        return if (r - q).length_squared() <= 1e-20 * (1.0 + q.length_squared()) {
            (q, t)
        } else {
            (r, t)
        };
    }
    walk_patch(s, patch, p, home)
}

/// Largest vertex fan a projection walk step scans whole: ordinary meshes have 4–12, CAD fans
/// up to a 64-segment cylinder's cap centre (outputs unchanged up to there); larger ones are
/// crossed by edge neighbours instead.
const FAN_SCAN: usize = 64;

/// Closest point to `p` on `patch`: a walk from `home`, confirmed by the BVH.
fn walk_patch(s: &Surface, patch: u32, p: DVec3, home: u32) -> (DVec3, u32) {
    let [a, b, c] = s.tri_pos(home);
    let (mut best, mut region) = closest_on_triangle(p, a, b, c);
    let mut best_d = (best - p).length_squared();
    let mut best_t = home;
    let visit = |t: u32, best_t_now: u32, state: &mut (DVec3, Region, f64, u32)| {
        if t == best_t_now || s.tri_patch[t as usize] != patch {
            return;
        }
        let [a, b, c] = s.tri_pos(t);
        let (q, r) = closest_on_triangle(p, a, b, c);
        let d = (q - p).length_squared();
        let (_, region, best_d, _) = *state;
        if d < best_d * (1.0 - 1e-12)
            || (d <= best_d && r == Region::Inside && region != Region::Inside)
        {
            *state = (q, r, d, t);
        }
    };
    for _ in 0..16 {
        if region == Region::Inside {
            break;
        }
        let from = best_t;
        let mut state = (best, region, best_d, best_t);
        // Each step looks at the fans of the triangle's corners, except a large fan (a CAD
        // cap's centre of valence 1 000, scanned for every corner of every step and vertex:
        // 16 % of the run, plus the closest-point tests): there only the edge neighbours, and
        // the BVH below finishes what the walk does not.
        let mut edges = false;
        for v in s.tris[from as usize] {
            let fan = s.tris_around(v);
            if fan.len() > FAN_SCAN {
                edges = true;
                continue;
            }
            for &t in fan {
                visit(t, from, &mut state);
            }
        }
        if edges {
            for k in 0..3 {
                let o = s.opp[3 * from as usize + k];
                if o != NONE {
                    visit(o / 3, from, &mut state);
                }
            }
        }
        (best, region, best_d, best_t) = state;
        if best_t == from {
            break;
        }
    }
    // The walk finds a local minimum; on curved patches of many small triangles it can stop
    // at the wrong one. The BVH, bounded by the walk's distance (cheap when the walk was right),
    // finds the true closest point of the patch, unless the walk already ended on the surface
    // (within `confirm_beyond`: the relaxation's small late steps on smooth patches).
    if best_d <= s.confirm_beyond * s.confirm_beyond {
        return (best, best_t);
    }
    let bound = best_d.sqrt() as f32 * (1.0 + 1e-5) + 1e-6;
    let hit = s
        .bvh
        .closest_point_filtered(p.as_vec3(), bound, |t| s.tri_patch[t as usize] == patch);
    if let Some(hit) = hit.filter(|h| h.triangle != best_t) {
        let [a, b, c] = s.tri_pos(hit.triangle);
        let (q, _) = closest_on_triangle(p, a, b, c);
        if (q - p).length_squared() < best_d {
            return (q, hit.triangle);
        }
    }
    (best, best_t)
}

/// Closest point to `p` on line `l`, walking from segment `seg`.
pub(crate) fn onto_line(s: &Surface, l: u32, p: DVec3, seg: u32) -> (DVec3, u32) {
    let line = s.lines[l as usize];
    let pts = s.line_points(l);
    if line.straight {
        let (a, b) = (pts[0], pts[pts.len() - 1]);
        return (closest_on_segment(p, a, b).0, seg);
    }
    let nseg = line.segments();
    let seg_pts = |i: u32| (pts[i as usize], pts[((i + 1) % line.len) as usize]);
    let (a, b) = seg_pts(seg);
    let (mut best, mut t) = closest_on_segment(p, a, b);
    let mut best_d = (best - p).length_squared();
    let mut best_s = seg;
    for _ in 0..nseg {
        // Step towards the end the closest point sits on.
        let cand = if t <= 0.0 {
            if best_s > 0 {
                best_s - 1
            } else if line.closed {
                nseg - 1
            } else {
                NONE
            }
        } else if t >= 1.0 {
            if best_s + 1 < nseg {
                best_s + 1
            } else if line.closed {
                0
            } else {
                NONE
            }
        } else {
            NONE
        };
        if cand == NONE {
            break;
        }
        let (a, b) = seg_pts(cand);
        let (q, tq) = closest_on_segment(p, a, b);
        let d = (q - p).length_squared();
        if d >= best_d {
            break;
        }
        (best, t, best_d, best_s) = (q, tq, d, cand);
    }
    (best, best_s)
}

fn closest_on_segment(p: DVec3, a: DVec3, b: DVec3) -> (DVec3, f64) {
    let ab = b - a;
    let l2 = ab.length_squared();
    if l2 == 0.0 {
        return (a, 0.5);
    }
    let t = ((p - a).dot(ab) / l2).clamp(0.0, 1.0);
    // Exact endpoints at the ends keep corners bit-exact.
    let q = if t == 0.0 {
        a
    } else if t == 1.0 {
        b
    } else {
        a + ab * t
    };
    (q, t)
}

/// The segment of line `l` nearest to `p` (linear scan; used only for new vertices on edges
/// between two corners, i.e. rarely and on short lines).
pub(crate) fn segment_near(s: &Surface, l: u32, p: DVec3) -> u32 {
    let line = s.lines[l as usize];
    if line.straight {
        return 0;
    }
    let pts = s.line_points(l);
    (0..line.segments())
        .map(|i| {
            let (a, b) = (pts[i as usize], pts[((i + 1) % line.len) as usize]);
            (i, (closest_on_segment(p, a, b).0 - p).length_squared())
        })
        .min_by(|x, y| x.1.total_cmp(&y.1))
        .map_or(0, |x| x.0)
}

/// An input triangle of `patch` next to segment `seg` of line `l`.
pub(crate) fn segment_triangle(s: &Surface, l: u32, seg: u32, patch: u32) -> Option<u32> {
    let line = s.lines[l as usize];
    let ends = [seg, (seg + 1) % line.len].map(|i| s.line_vid[(line.start + i) as usize]);
    ends.into_iter()
        .find_map(|v| s.patch_tri_at_vertex(v, patch))
}

#[cfg(test)]
mod tests {
    use glam::Vec3;
    use solidtex_mesh::Mesh;

    use super::*;

    /// A low cone fanned from its apex (valence 300, over `FAN_SCAN`), open at the rim.
    fn cone() -> Surface {
        let n = 300u32;
        let mut positions = vec![Vec3::new(0.0, 0.0, 0.5)];
        for i in 0..n {
            let a = std::f32::consts::TAU * i as f32 / n as f32;
            positions.push(Vec3::new(5.0 * a.cos(), 5.0 * a.sin(), 0.0));
        }
        let triangles = (0..n).map(|i| [0, 1 + i, 1 + (i + 1) % n]).collect();
        Surface::build(&Mesh::new(positions, triangles), 45.0, 1e-4).expect("surface")
    }

    #[test]
    fn walk_across_a_large_fan_finds_the_closest_point() {
        let s = cone();
        assert!(s.tris_around(0).len() > FAN_SCAN);
        let patch = s.tri_patch[0];
        let brute = |p: DVec3| {
            (0..s.tris.len() as u32)
                .map(|t| {
                    let [a, b, c] = s.tri_pos(t);
                    (closest_on_triangle(p, a, b, c).0 - p).length()
                })
                .fold(f64::INFINITY, f64::min)
        };
        // Points above the cone all round it and near its apex, each walked from triangle 0
        // (up to half the fan away).
        let mut worst: f64 = 0.0;
        for k in 0..200 {
            let a = 0.37 * k as f64;
            let r = 0.02 + 4.5 * ((k * 7919) % 200) as f64 / 200.0;
            let p = DVec3::new(r * a.cos(), r * a.sin(), 0.6 - 0.1 * r);
            let (q, t) = walk_patch(&s, patch, p, 0);
            let [a3, b3, c3] = s.tri_pos(t);
            // The point returned lies on the triangle returned.
            assert!((closest_on_triangle(q, a3, b3, c3).0 - q).length() < 1e-9);
            worst = worst.max((q - p).length() - brute(p));
        }
        assert!(
            worst < 1e-9,
            "walk farther than the closest point by {worst} mm"
        );
    }
}

//! Refinement of a 3D hole patch towards a target edge length (Liepa 2003, "Filling holes in
//! meshes", §3: centroid splits, then Delaunay-like edge flips, then smoothing of the interior
//! vertices). Used for patches that could not be triangulated on a plane, where spade's 2D
//! refinement does not apply. The loop edges are never split or flipped.

use glam::DVec3;

use crate::table::{NONE, Table, prev};

/// Rounds of split + relax; each round at most triples the triangle count.
const ROUNDS: usize = 8;

fn area(p: &[DVec3], t: [u32; 3]) -> f64 {
    let [a, b, c] = t.map(|i| p[i as usize]);
    0.5 * (b - a).cross(c - a).length()
}

fn normal(p: &[DVec3], t: [u32; 3]) -> DVec3 {
    let [a, b, c] = t.map(|i| p[i as usize]);
    (b - a).cross(c - a)
}

/// Interior angle of triangle `t` at its corner `k`.
fn angle(p: &[DVec3], t: [u32; 3], k: usize) -> f64 {
    let [a, b, c] = [t[k], t[(k + 1) % 3], t[(k + 2) % 3]].map(|i| p[i as usize]);
    (b - a).angle_between(c - a)
}

/// Refines `tris` (over `pts`, whose first `n` entries are the loop) until no triangle is
/// larger than the equilateral triangle of edge `target`. Returns the new triangles; new points
/// are appended to `pts`. `forbidden(i, j)`: loop vertices `i`, `j` are joined outside the patch.
pub(crate) fn refine_patch(
    pts: &mut Vec<DVec3>,
    mut tris: Vec<[u32; 3]>,
    n: usize,
    target: f64,
    forbidden: &dyn Fn(usize, usize) -> bool,
) -> Vec<[u32; 3]> {
    let max_area = 3f64.sqrt() / 4.0 * target * target;
    let limit = 16 * n + 64; // vertices: a patch never needs more than a few per loop edge
    for _ in 0..ROUNDS {
        let before = tris.len();
        tris = split_large(pts, tris, max_area, limit);
        if tris.len() == before {
            break;
        }
        tris = relax(pts, tris, n, forbidden);
        smooth(pts, &tris, n);
    }
    tris
}

/// Splits every triangle larger than `max_area` at its centroid into three.
fn split_large(
    pts: &mut Vec<DVec3>,
    tris: Vec<[u32; 3]>,
    max_area: f64,
    limit: usize,
) -> Vec<[u32; 3]> {
    let mut out = Vec::with_capacity(tris.len() * 2);
    for t in tris {
        if area(pts, t) <= max_area || pts.len() >= limit {
            out.push(t);
            continue;
        }
        let m = pts.len() as u32;
        pts.push(t.iter().map(|&i| pts[i as usize]).sum::<DVec3>() / 3.0);
        let [a, b, c] = t;
        out.extend([[a, b, m], [b, c, m], [c, a, m]]);
    }
    out
}

/// Flips interior edges whose two opposite angles sum to more than π (the Delaunay criterion
/// on the surface), when the flip keeps both triangles facing the same way.
fn relax(
    pts: &[DVec3],
    tris: Vec<[u32; 3]>,
    n: usize,
    forbidden: &dyn Fn(usize, usize) -> bool,
) -> Vec<[u32; 3]> {
    let Ok(mut table) = Table::build(tris.clone(), pts.len()) else {
        return tris;
    };
    let (mut fan, mut ring) = (Vec::new(), Vec::new());
    for _ in 0..4 {
        let mut flipped = false;
        for h in 0..table.twin.len() as u32 {
            let g = table.twin(h);
            if g == NONE || g < h {
                continue;
            }
            // Loop edges are boundary edges of the patch, so `h` is interior here.
            let (a, b) = (table.origin(h), table.dest(h));
            let (t, t2) = (table.tris[(h / 3) as usize], table.tris[(g / 3) as usize]);
            let (c, d) = (table.origin(prev(h)), table.origin(prev(g)));
            if (c as usize) < n && (d as usize) < n && forbidden(c as usize, d as usize) {
                continue; // c–d is an edge of the mesh outside the patch
            }
            let kc = t.iter().position(|&x| x == c).unwrap_or(0);
            let kd = t2.iter().position(|&x| x == d).unwrap_or(0);
            if angle(pts, t, kc) + angle(pts, t2, kd) <= std::f64::consts::PI + 1e-9 || c == d {
                continue;
            }
            table.ring(c, &mut fan, &mut ring);
            if ring.contains(&d) {
                continue;
            }
            let (n1, n2) = (normal(pts, [c, a, d]), normal(pts, [c, d, b]));
            let reference = normal(pts, t) + normal(pts, t2);
            if n1.dot(reference) <= 0.0 || n2.dot(reference) <= 0.0 || n1.dot(n2) <= 0.0 {
                continue;
            }
            table.flip_edge(h);
            flipped = true;
        }
        if !flipped {
            break;
        }
    }
    table.live_triangles()
}

/// A few Gauss–Seidel sweeps of uniform Laplacian smoothing of the interior vertices: the patch
/// relaxes towards a membrane spanning the loop, which is fixed.
fn smooth(pts: &mut [DVec3], tris: &[[u32; 3]], n: usize) {
    let m = pts.len() - n;
    let mut nbrs: Vec<Vec<u32>> = vec![Vec::new(); m];
    for t in tris {
        for k in 0..3 {
            let (a, b) = (t[k] as usize, t[(k + 1) % 3] as usize);
            if a >= n && !nbrs[a - n].contains(&(b as u32)) {
                nbrs[a - n].push(b as u32);
            }
            if b >= n && !nbrs[b - n].contains(&(a as u32)) {
                nbrs[b - n].push(a as u32);
            }
        }
    }
    for _ in 0..10 {
        for (i, nb) in nbrs.iter().enumerate() {
            if !nb.is_empty() {
                pts[n + i] = nb.iter().map(|&j| pts[j as usize]).sum::<DVec3>() / nb.len() as f64;
            }
        }
    }
}

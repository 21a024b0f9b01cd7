//! Input clean-up before the analysis: exact weld, merge of vertices joined by input edges
//! shorter than a tolerance, and flips that remove *caps* (a corner within the tolerance of its
//! opposite edge).
//!
//! CAD exports carry clusters of vertices a few f32 ulps apart (the spur gear: 184 collinear
//! triangles with edges of 1.5e-5 mm, 1 184 triangles less than 1e-5 mm high). Such triangles
//! have no usable normal, so feature edges through them were lost, feature lines broke into
//! fragments of corners, and the output kept zero-area triangles and folds there. Merging the
//! tiny edges and flipping the caps moves the surface by less than the tolerance (the flip of a
//! cap's longest edge re-splits the neighbour at the cap's apex: the same surface when the apex
//! is exactly on the edge). Anything that would make the input non-manifold is not done: the
//! merge falls back to the exact weld, a flip is skipped. Needles folded back onto a neighbour
//! (a µm zig-zag of the export) are merged up to 5× the tolerance: kept, each became a strip
//! between two feature lines that the refinement multiplied into thousands of folds.

use glam::DVec3;
use solidtex_mesh::Mesh;

use crate::surface::NONE;

/// The cleaned input.
#[derive(Debug)]
pub(crate) struct Cleaned {
    pub pos: Vec<DVec3>,
    pub tris: Vec<[u32; 3]>,
    /// Triangles dropped because two corners were the same vertex after the exact weld.
    pub dropped: usize,
    /// Vertices merged into a neighbour closer than the tolerance.
    pub merged: usize,
    /// Cap triangles flipped away.
    pub flipped: usize,
    /// The triangles are the exact weld's: no merge and no flip changed them.
    pub weld_only: bool,
    /// The adjacency of `tris` when a pass already built it (and nothing changed them since):
    /// `Surface::build` takes it instead of building it once more (each build matches every
    /// half-edge's twin; four to six of them were ~10 % of a remesh of a 2 M-triangle vase).
    pub adjacency: Option<Adjacency>,
}

/// Vertex → triangle lists (CSR, `solidtex_mesh::adjacency::vertex_triangles`) and the twin of
/// every half-edge (`match_twins`) of a triangle list, as `Surface::build` makes them.
#[derive(Debug)]
pub(crate) struct Adjacency {
    pub off: Vec<u32>,
    pub list: Vec<u32>,
    pub opp: Vec<u32>,
}

impl Adjacency {
    /// The adjacency of `tris` over `nv` vertices; the defect when some edge has more than two
    /// triangles or is oriented inconsistently.
    pub fn build(nv: usize, tris: &[[u32; 3]]) -> Result<Adjacency, crate::surface::Defect> {
        let (off, list) = solidtex_mesh::adjacency::vertex_triangles(nv, tris);
        let opp = crate::surface::match_twins(tris, &off, &list)?;
        Ok(Adjacency { off, list, opp })
    }
}

/// The exact weld of an input: positions, triangles, triangles dropped for a repeated corner.
pub(crate) type Welded = (Vec<DVec3>, Vec<[u32; 3]>, usize);

/// Cleans `mesh` with tolerance `tol` (mm).
pub(crate) fn clean(mesh: &Mesh, tol: f64) -> Cleaned {
    clean_welded(weld(mesh), tol)
}

/// [`clean`] of an input already welded (`weld`'s output, which does not depend on `tol`).
pub(crate) fn clean_welded((pos, tris, dropped): Welded, tol: f64) -> Cleaned {
    // The largest tolerance that keeps the input an oriented manifold wins.
    let first = [1.0, 0.25, 0.025]
        .iter()
        .find_map(|f| merge_edges(&pos, &tris, short_edges(&pos, &tris, f * tol), f * tol));
    let weld_only = first.is_none();
    // The adjacency of the current `tris`, once some pass has built it.
    let (mut tris, mut merged, mut adjacency) = match first {
        Some((t, n, a)) => (t, n, Some(a)),
        None => (tris, 0, None),
    };
    // A cluster stops growing at the box limit, so edges under `tol` can remain (the gear at
    // L = 0.1: 48 after the first pass, strips 1.6 µm wide that folded). One more pass at
    // most: a vertex then moves by at most 2·tol.
    if merged > 0
        && let Some((again, n, a)) = merge_edges(&pos, &tris, short_edges(&pos, &tris, tol), tol)
    {
        tris = again;
        merged += n;
        adjacency = Some(a);
    }
    // Folded needles wider than `tol` (the gear at L = 0.1: 2.4 µm against L/50 = 2 µm) would
    // be kept as strips between two feature lines and refined into thousands of folds. Without
    // an oriented manifold adjacency there is no fold to find.
    let fold_tol = FOLD_TOL_FACTOR * tol;
    let adjacency = adjacency.or_else(|| Adjacency::build(pos.len(), &tris).ok());
    let fold = adjacency.as_ref().and_then(|a| {
        [1.0, 0.25].iter().find_map(|f| {
            let edges = folded_needle_edges(&pos, &tris, &a.opp, f * fold_tol);
            merge_edges(&pos, &tris, edges, f * fold_tol)
        })
    });
    let weld_only = weld_only && fold.is_none();
    let (mut tris, fold_merged, mut adjacency) = match fold {
        Some((t, n, a)) => (t, n, Some(a)),
        None => (tris, 0, adjacency),
    };
    // With no adjacency the twins cannot be matched and no cap is flipped.
    let flipped = adjacency
        .as_mut()
        .map_or(0, |a| flip_caps(&pos, &mut tris, &mut a.opp, 0.1 * tol));
    if flipped > 0 {
        // The flips kept the twins but not the vertex → triangle lists.
        adjacency = None;
    }
    Cleaned {
        pos,
        tris,
        dropped,
        merged: merged + fold_merged,
        flipped,
        weld_only: weld_only && flipped == 0,
        adjacency,
    }
}

/// Whether [`clean`] at tolerance `tol` would leave the exact weld's `pos` and `tris` (with
/// twins `opp`) as they are: no edge to merge, no folded needle, no cap. Every candidate set
/// only grows with the tolerance (each is "shorter / lower than a multiple of `tol`"), so with
/// none at `tol` there is none at the smaller factors `clean` tries either. Built from the same
/// functions as `clean`, so the two cannot drift apart.
pub(crate) fn untouched(pos: &[DVec3], tris: &[[u32; 3]], opp: &[u32], tol: f64) -> bool {
    short_edges(pos, tris, tol).is_empty()
        && folded_needle_edges(pos, tris, opp, FOLD_TOL_FACTOR * tol).is_empty()
        && !tris.iter().any(|t| {
            // As `flip_caps` reads it: a height that is not at least the limit is a cap.
            let height = cap_edge(pos, t).1;
            height.is_nan() || height < 0.1 * tol
        })
}

/// Exact weld by sorting positions; drops triangles with repeated corners.
fn weld(mesh: &Mesh) -> Welded {
    let n = mesh.positions.len();
    let key = |i: u32| {
        let p = mesh.positions[i as usize];
        // -0.0 and 0.0 are the same point.
        [p.x + 0.0, p.y + 0.0, p.z + 0.0].map(f32::to_bits)
    };
    let mut order: Vec<u32> = (0..n as u32).collect();
    order.sort_unstable_by_key(|&i| key(i));
    let mut remap = vec![0u32; n];
    let mut pos = Vec::with_capacity(n);
    for (j, &i) in order.iter().enumerate() {
        if j == 0 || key(i) != key(order[j - 1]) {
            pos.push(mesh.positions[i as usize].as_dvec3());
        }
        remap[i as usize] = pos.len() as u32 - 1;
    }
    let mut tris = Vec::with_capacity(mesh.triangles.len());
    let mut dropped = 0;
    for t in &mesh.triangles {
        let t = t.map(|v| remap[v as usize]);
        if t[0] == t[1] || t[1] == t[2] || t[2] == t[0] {
            dropped += 1;
        } else {
            tris.push(t);
        }
    }
    (pos, tris, dropped)
}

fn find(parent: &mut [u32], mut x: u32) -> u32 {
    while parent[x as usize] != x {
        parent[x as usize] = parent[parent[x as usize] as usize];
        x = parent[x as usize];
    }
    x
}

/// The short edges of *folded needles* merge up to this many times the clean-up tolerance
/// (L/10 with the driver's L/50): the remesh's deviation budget. A needle's short edge is its
/// width, so the merge moves the surface by less than that.
const FOLD_TOL_FACTOR: f64 = 5.0;

/// Input edges shorter than `tol`, each once, as (squared length, smaller end, larger end).
fn short_edges(pos: &[DVec3], tris: &[[u32; 3]], tol: f64) -> Vec<(f64, u32, u32)> {
    let tol2 = tol * tol;
    let mut edges: Vec<(f64, u32, u32)> = Vec::new();
    for t in tris {
        for k in 0..3 {
            let (a, b) = (t[k], t[(k + 1) % 3]);
            let d2 = (pos[a as usize] - pos[b as usize]).length_squared();
            if a < b && d2 < tol2 {
                edges.push((d2, a, b));
            }
        }
    }
    edges
}

/// The shortest edge, when shorter than `tol`, of every triangle folded onto a neighbour (unit
/// normals' dot below [`FOLD_DOT`](crate::stats::FOLD_DOT)) across the twins `opp`: such a
/// needle is a zig-zag in the surface a few µm wide (CAD exports, at tooth roots of the spur
/// gear), not a feature.
fn folded_needle_edges(
    pos: &[DVec3],
    tris: &[[u32; 3]],
    opp: &[u32],
    tol: f64,
) -> Vec<(f64, u32, u32)> {
    let normals: Vec<Option<DVec3>> = tris
        .iter()
        .map(|t| {
            let [a, b, c] = t.map(|v| pos[v as usize]);
            (b - a).cross(c - a).try_normalize()
        })
        .collect();
    let mut edges = Vec::new();
    for (f, t) in tris.iter().enumerate() {
        let Some(n) = normals[f] else {
            continue;
        };
        let folded = (0..3).any(|k| {
            let g = opp[3 * f + k];
            g != NONE && normals[g as usize / 3].is_some_and(|m| m.dot(n) < crate::stats::FOLD_DOT)
        });
        if !folded {
            continue;
        }
        let (d2, k) = (0..3)
            .map(|k| {
                (
                    (pos[t[(k + 1) % 3] as usize] - pos[t[k] as usize]).length_squared(),
                    k,
                )
            })
            .min_by(|x, y| x.0.total_cmp(&y.0))
            .unwrap_or((f64::INFINITY, 0));
        if d2 < tol * tol {
            let (a, b) = (t[k], t[(k + 1) % 3]);
            edges.push((d2, a.min(b), a.max(b)));
        }
    }
    edges.sort_unstable_by(|x, y| x.0.total_cmp(&y.0).then((x.1, x.2).cmp(&(y.1, y.2))));
    edges.dedup_by(|x, y| (x.1, x.2) == (y.1, y.2));
    edges
}

/// Merges the ends of the given input `edges` (see [`short_edges`]), shortest first, as long as
/// every merged cluster fits in a box of diagonal `tol` (union-find along edges only, so
/// distinct sheets that merely come close never merge). Each cluster takes the position of one
/// of its own vertices, so every vertex stays exactly on the input. Triangles that lose a corner are dropped, and
/// pairs of opposite triangles on the same three vertices (a collapsed pillow) cancel. `None`
/// when nothing is short, or when the result would not be an oriented manifold or would turn a
/// triangle over.
fn merge_edges(
    pos: &[DVec3],
    tris: &[[u32; 3]],
    mut edges: Vec<(f64, u32, u32)>,
    tol: f64,
) -> Option<(Vec<[u32; 3]>, usize, Adjacency)> {
    let tol2 = tol * tol;
    if edges.is_empty() {
        return None;
    }
    edges.sort_unstable_by(|x, y| x.0.total_cmp(&y.0));
    let mut parent: Vec<u32> = (0..pos.len() as u32).collect();
    let mut boxes: Vec<(DVec3, DVec3)> = pos.iter().map(|&p| (p, p)).collect();
    let mut merged = 0;
    for &(_, a, b) in &edges {
        let (ra, rb) = (find(&mut parent, a), find(&mut parent, b));
        if ra == rb {
            continue;
        }
        let (la, ha) = boxes[ra as usize];
        let (lb, hb) = boxes[rb as usize];
        let (lo, hi) = (la.min(lb), ha.max(hb));
        if (hi - lo).length_squared() > tol2 {
            continue;
        }
        // The smaller id stays: deterministic.
        let (keep, rm) = (ra.min(rb), ra.max(rb));
        parent[rm as usize] = keep;
        boxes[keep as usize] = (lo, hi);
        merged += 1;
    }
    let mut out: Vec<[u32; 3]> = Vec::with_capacity(tris.len());
    for t in tris {
        let m = t.map(|v| find(&mut parent, v));
        if m[0] == m[1] || m[1] == m[2] || m[2] == m[0] {
            continue;
        }
        if m != *t {
            let normal = |t: [u32; 3]| {
                let [a, b, c] = t.map(|v| pos[v as usize]);
                (b - a).cross(c - a)
            };
            if normal(m).dot(normal(*t)) < 0.0 {
                return None;
            }
        }
        out.push(m);
    }
    // Cancel opposite duplicates; refuse same-orientation duplicates.
    let canon = |t: &[u32; 3]| {
        let mut s = *t;
        s.sort_unstable();
        s
    };
    let parity = |t: &[u32; 3]| {
        // Even rotation of the sorted triple or not.
        let s = canon(t);
        let r = t.iter().position(|&v| v == s[0]).unwrap_or(0);
        t[(r + 1) % 3] == s[1]
    };
    let mut order: Vec<u32> = (0..out.len() as u32).collect();
    order.sort_unstable_by_key(|&i| canon(&out[i as usize]));
    let mut remove = vec![false; out.len()];
    let mut i = 0;
    while i < order.len() {
        let mut j = i + 1;
        while j < order.len() && canon(&out[order[j] as usize]) == canon(&out[order[i] as usize]) {
            j += 1;
        }
        match j - i {
            1 => {}
            2 if parity(&out[order[i] as usize]) != parity(&out[order[i + 1] as usize]) => {
                remove[order[i] as usize] = true;
                remove[order[i + 1] as usize] = true;
            }
            _ => return None,
        }
        i = j;
    }
    let mut k = 0;
    out.retain(|_| {
        k += 1;
        !remove[k - 1]
    });
    let adjacency = manifold(pos.len(), &out)?;
    Some((out, merged, adjacency))
}

/// The adjacency of `tris` when every edge has at most one twin, consistently oriented, and
/// every vertex one fan.
fn manifold(nv: usize, tris: &[[u32; 3]]) -> Option<Adjacency> {
    let a = Adjacency::build(nv, tris).ok()?;
    crate::surface::check_vertex_manifold(tris, &a.opp, &a.off)
        .is_ok()
        .then_some(a)
}

#[inline]
fn nxt(h: u32) -> u32 {
    if h % 3 == 2 { h - 2 } else { h + 1 }
}

#[inline]
fn prv(h: u32) -> u32 {
    if h.is_multiple_of(3) { h + 2 } else { h - 1 }
}

/// Flips the longest edge of every cap (the opposite corner within `tol` of it) with its
/// neighbour, when the new diagonal does not exist yet; a few sweeps, as a flip can make the
/// neighbour a cap in turn. `opp` (the twins of `tris`) is kept up to date. Returns the number
/// of flips.
fn flip_caps(pos: &[DVec3], tris: &mut [[u32; 3]], opp: &mut [u32], tol: f64) -> usize {
    let vert = |tris: &[[u32; 3]], h: u32| tris[h as usize / 3][h as usize % 3];
    let mut flips = 0;
    for _ in 0..8 {
        let mut changed = false;
        for f in 0..tris.len() as u32 {
            let (k, height) = cap_edge(pos, &tris[f as usize]);
            if height >= tol {
                continue;
            }
            let h = 3 * f + k as u32;
            let g = opp[h as usize];
            if g == NONE {
                continue;
            }
            let (vc, vd) = (vert(tris, prv(h)), vert(tris, prv(g)));
            if vc == vd || fan_contains(tris, opp, prv(h), vd) {
                continue;
            }
            // (a, b, c) + (b, a, d) → (d, b, c) + (c, a, d), as in the corner-table flip.
            let (h2, g2) = (prv(h), prv(g));
            let (xh2, xg2) = (opp[h2 as usize], opp[g2 as usize]);
            tris[h as usize / 3][h as usize % 3] = vd;
            tris[g as usize / 3][g as usize % 3] = vc;
            let mut link = |x: u32, y: u32| {
                opp[x as usize] = y;
                if y != NONE {
                    opp[y as usize] = x;
                }
            };
            link(h, xg2);
            link(g, xh2);
            link(h2, g2);
            flips += 1;
            changed = true;
        }
        if !changed {
            break;
        }
    }
    flips
}

/// The longest edge `k` (from corner `k` to `k + 1`) of triangle `t` and the height of the
/// opposite corner over it: a cap when the height is under the tolerance.
fn cap_edge(pos: &[DVec3], t: &[u32; 3]) -> (usize, f64) {
    let p = t.map(|v| pos[v as usize]);
    let len2 = [0, 1, 2].map(|k| (p[(k + 1) % 3] - p[k]).length_squared());
    let k = (0..3)
        .max_by(|&x, &y| len2[x].total_cmp(&len2[y]))
        .unwrap_or(0);
    let (a, b, c) = (p[k], p[(k + 1) % 3], p[(k + 2) % 3]);
    (
        k,
        (b - a).cross(c - a).length() / len2[k].sqrt().max(1e-300),
    )
}

/// `d` is a neighbour of `c`; `e` is a half-edge leaving `c`. Rotates both ways around `c`
/// through the twins (the input is manifold here).
fn fan_contains(tris: &[[u32; 3]], opp: &[u32], e: u32, d: u32) -> bool {
    let vert = |h: u32| tris[h as usize / 3][h as usize % 3];
    let mut h = e;
    loop {
        if vert(nxt(h)) == d || vert(prv(h)) == d {
            return true;
        }
        let o = opp[prv(h) as usize];
        if o == NONE {
            break;
        }
        if o == e {
            return false;
        }
        h = o;
    }
    // Open fan: the other way from the start.
    let mut h = e;
    loop {
        let o = opp[h as usize];
        if o == NONE {
            return false;
        }
        h = nxt(o);
        if vert(nxt(h)) == d || vert(prv(h)) == d {
            return true;
        }
        if h == e {
            return false;
        }
    }
}

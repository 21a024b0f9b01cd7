//! Meshing one planar patch in its own 2-D frame: a hexagonal lattice of spacing ≈ L inside,
//! the shared run points on the boundary, a constrained Delaunay triangulation (spade) of both,
//! and the triangles inside the patch selected by parity across the constraint edges.

use glam::{DVec2, DVec3};
use spade::{ConstrainedDelaunayTriangulation, Point2, Triangulation};

use super::interior::Core;
use super::layout::{Layout, Patch};
use super::relax::relax_band;

/// Length statistics of a set of edges: (count, sum, sum of squares, min, max), mm.
#[derive(Debug, Clone, Copy)]
pub(crate) struct EdgeSums {
    pub n: usize,
    pub sum: f64,
    pub sum2: f64,
    pub min: f64,
    pub max: f64,
}

impl Default for EdgeSums {
    fn default() -> Self {
        EdgeSums {
            n: 0,
            sum: 0.0,
            sum2: 0.0,
            min: f64::INFINITY,
            max: 0.0,
        }
    }
}

impl EdgeSums {
    pub fn add(&mut self, l: f64) {
        self.n += 1;
        self.sum += l;
        self.sum2 += l * l;
        self.min = self.min.min(l);
        self.max = self.max.max(l);
    }

    pub fn merge(self, o: EdgeSums) -> EdgeSums {
        EdgeSums {
            n: self.n + o.n,
            sum: self.sum + o.sum,
            sum2: self.sum2 + o.sum2,
            min: self.min.min(o.min),
            max: self.max.max(o.max),
        }
    }
}

/// One meshed patch. Local vertex `i < boundary.len()` is global point `boundary[i]`; the
/// others are `interior[i - boundary.len()]`.
#[derive(Debug, Default)]
pub(crate) struct PatchMesh {
    pub boundary: Vec<u32>,
    pub interior: Vec<DVec3>,
    pub tris: Vec<[u32; 3]>,
    /// Edges not on a run (run edges are counted once, globally).
    pub inner_edges: EdgeSums,
}

/// The patch's orthonormal frame: origin on its longest run, first axis along it.
struct Frame {
    o: DVec3,
    e1: DVec3,
    e2: DVec3,
    n: DVec3,
    d: f64,
}

impl Frame {
    fn to_2d(&self, p: DVec3) -> DVec2 {
        let q = p - self.o;
        DVec2::new(q.dot(self.e1), q.dot(self.e2))
    }

    /// Back to 3-D, then the dominant coordinate solved from the plane equation, so points of
    /// an axis-aligned plane land on it exactly.
    fn to_3d(&self, q: DVec2) -> DVec3 {
        let mut p = self.o + self.e1 * q.x + self.e2 * q.y;
        let k = (0..3)
            .max_by(|&a, &b| self.n[a].abs().total_cmp(&self.n[b].abs()))
            .unwrap_or(2);
        let rest: f64 = (0..3).filter(|&j| j != k).map(|j| self.n[j] * p[j]).sum();
        p[k] = (self.d - rest) / self.n[k];
        p
    }
}

/// Meshes patch `p`; `None` if the triangulation disagrees with the patch (conflicting
/// constraints, duplicate points, a constraint edge without the patch on exactly one side).
/// `band` (in units of L) is how close to the boundary lattice points are dropped;
/// `relax_rounds` the smoothing rounds of the vertices near the boundary.
pub(crate) fn mesh_patch(
    layout: &Layout,
    p: &Patch,
    l: f64,
    band: f64,
    relax_rounds: u32,
) -> Option<PatchMesh> {
    let mut boundary: Vec<u32> = p
        .runs
        .iter()
        .flat_map(|&r| layout.run_points(r).iter().copied())
        .collect();
    boundary.sort_unstable();
    boundary.dedup();
    let local = |g: u32| boundary.binary_search(&g).ok();
    let mut constraints = Vec::new();
    for &r in &p.runs {
        for w in layout.run_points(r).windows(2) {
            constraints.push([local(w[0])?, local(w[1])?]);
        }
    }
    let (frame, spacing) = frame_of(layout, p, l)?;
    let bpts: Vec<DVec2> = boundary
        .iter()
        .map(|&g| frame.to_2d(layout.pos[g as usize]))
        .collect();
    let segs: Vec<[DVec2; 2]> = constraints
        .iter()
        .map(|c| [bpts[c[0]], bpts[c[1]]])
        .collect();
    let lattice = super::lattice::points_inside(&segs, spacing, band * spacing);
    let nb = bpts.len();
    let rounds = if lattice.points.is_empty() {
        0
    } else {
        relax_rounds
    };
    let core = super::interior::split(&lattice, &segs, CORE_GAP * spacing, nb);
    let mut pts2: Vec<DVec2> = bpts;
    pts2.extend_from_slice(&lattice.points);
    drop(lattice);

    let tris = if core.tris.is_empty() {
        mesh_whole(&mut pts2, nb, &constraints, rounds)?
    } else {
        match mesh_band(&mut pts2, nb, &constraints, core, rounds) {
            Some(t) => t,
            // The relaxation reached the core (or the band failed): do it the plain way.
            None => mesh_whole(&mut pts2, nb, &constraints, rounds)?,
        }
    };

    let interior: Vec<DVec3> = pts2[nb..].iter().map(|&q| frame.to_3d(q)).collect();
    let pos3 = |i: u32| {
        if (i as usize) < nb {
            layout.pos[boundary[i as usize] as usize]
        } else {
            interior[i as usize - nb]
        }
    };
    let mut keys: Vec<(u32, u32)> = constraints
        .iter()
        .map(|c| (c[0].min(c[1]) as u32, c[0].max(c[1]) as u32))
        .collect();
    keys.sort_unstable();
    let mut inner_edges = EdgeSums::default();
    for t in &tris {
        for k in 0..3 {
            let (a, b) = (t[k], t[(k + 1) % 3]);
            // Each inner edge has two half-edges here; count it from its smaller end. Edges with
            // both ends on the boundary may be run edges: those are counted globally.
            if a < b && !(a < nb as u32 && b < nb as u32 && keys.binary_search(&(a, b)).is_ok()) {
                inner_edges.add((pos3(a) - pos3(b)).length());
            }
        }
    }
    Some(PatchMesh {
        boundary,
        interior,
        tris,
        inner_edges,
    })
}

/// Lattice points at least this far from the boundary (in lattice spacings) may be corners of
/// core triangles (`interior.rs`). The relaxation moves the vertices of the two rings next to the
/// boundary (points from 0.6 spacings, rows √3/2 apart: within about 3.6 spacings, each inside
/// its one-ring), and a core triangle's circumcircle reaches 1.16 spacings from its corners, so
/// at 6 the moved points stay clear of every core circumcircle and the band's triangulation is
/// the whole patch's. A relaxation that reaches the outline anyway falls back to the whole.
const CORE_GAP: f64 = 6.0;

/// The whole patch triangulated (and relaxed) at once: boundary points `0..nb`, lattice after.
fn mesh_whole(
    pts: &mut [DVec2],
    nb: usize,
    constraints: &[[usize; 2]],
    rounds: u32,
) -> Option<Vec<[u32; 3]>> {
    let mut tris = triangulate(pts, nb, &[], constraints)?;
    if rounds > 0 {
        relax_band(pts, &mut tris, nb, rounds, constraints, &[])?;
    }
    order_spatially(pts, &mut tris);
    Some(tris)
}

/// Puts `tris` (corners indexing `pts`) in the Z-order of their centroids over the triangles'
/// box. Spade lists its triangles in the order its flips made them, scattered along the
/// boundary; the texture guard's certificate works on *runs* of consecutive triangles, whose
/// boxes a scattered order blows up, and on the 20 mm cube at 0.05 mm the texture stage took
/// 2.6× longer on spade's order
/// (session 25). Ties keep spade's order, so the result is deterministic.
fn order_spatially(pts: &[DVec2], tris: &mut [[u32; 3]]) {
    let centre = |t: &[u32; 3]| t.iter().map(|&v| pts[v as usize]).sum::<DVec2>() / 3.0;
    let (lo, hi) = tris.iter().fold(
        (DVec2::splat(f64::INFINITY), DVec2::splat(f64::NEG_INFINITY)),
        |(lo, hi), t| {
            let c = centre(t);
            (lo.min(c), hi.max(c))
        },
    );
    // 31 bits per axis; a NaN centroid (none on a patch that triangulated) maps to 0.
    let scale = f64::from(u32::MAX >> 1) / (hi - lo).max_element().max(f64::MIN_POSITIVE);
    let spread = |x: u64| {
        let mut x = x & 0x7fff_ffff;
        x = (x | x << 16) & 0x0000_ffff_0000_ffff;
        x = (x | x << 8) & 0x00ff_00ff_00ff_00ff;
        x = (x | x << 4) & 0x0f0f_0f0f_0f0f_0f0f;
        x = (x | x << 2) & 0x3333_3333_3333_3333;
        (x | x << 1) & 0x5555_5555_5555_5555
    };
    tris.sort_by_cached_key(|t| {
        let q = (centre(t) - lo) * scale;
        spread(q.x as u64) | spread(q.y as u64) << 1
    });
}

/// Only the band triangulated (and relaxed), with the core's outline as constraints: the core's
/// own triangles, then the band's; `pts` is only written on success.
fn mesh_band(
    pts: &mut [DVec2],
    nb: usize,
    constraints: &[[usize; 2]],
    core: Core,
    rounds: u32,
) -> Option<Vec<[u32; 3]>> {
    // Band ids: the boundary keeps its ids (`band` starts with `0..nb`), so do its constraints.
    let index = |v: u32| core.band.binary_search(&v).ok();
    let mut band_constraints = constraints.to_vec();
    for e in &core.outline {
        band_constraints.push([index(e[0])?, index(e[1])?]);
    }
    let mut band_pts: Vec<DVec2> = core.band.iter().map(|&v| pts[v as usize]).collect();
    let mut tris = triangulate(&band_pts, nb, &core.on_outline, &band_constraints)?;
    if rounds > 0 {
        relax_band(
            &mut band_pts,
            &mut tris,
            nb,
            rounds,
            &band_constraints,
            &core.on_outline,
        )?;
    }
    order_spatially(&band_pts, &mut tris);
    for (&v, &q) in core.band.iter().zip(&band_pts) {
        pts[v as usize] = q;
    }
    let mut out = core.tris;
    out.extend(tris.iter().map(|t| t.map(|k| core.band[k as usize])));
    Some(out)
}

/// The frame along the patch's longest run; lattice spacing is that run's own spacing (so the
/// lattice rows line up with it) when the run is long enough to say, else L.
fn frame_of(layout: &Layout, p: &Patch, l: f64) -> Option<(Frame, f64)> {
    let (r, len) = p
        .runs
        .iter()
        .map(|&r| {
            let pts = layout.run_points(r);
            let (a, b) = (pts[0], pts[pts.len() - 1]);
            (
                r,
                (layout.pos[b as usize] - layout.pos[a as usize]).length(),
            )
        })
        .max_by(|x, y| x.1.total_cmp(&y.1))?;
    let pts = layout.run_points(r);
    let (a, b) = (
        layout.pos[pts[0] as usize],
        layout.pos[pts[pts.len() - 1] as usize],
    );
    let n = p.normal;
    let e1 = ((b - a) - n * n.dot(b - a)).try_normalize()?;
    let e2 = n.cross(e1);
    let segments = (pts.len() - 1) as f64;
    // Use the run's own spacing only when it is the target's within 2 %, so the mean edge
    // stays at L.
    let own = len / segments;
    let spacing = if (own / l - 1.0).abs() <= 0.02 {
        own
    } else {
        l
    };
    Some((
        Frame {
            o: a,
            e1,
            e2,
            n,
            d: p.offset,
        },
        spacing,
    ))
}

/// Constrained Delaunay triangulation of `pts` with `constraints`, keeping the triangles on the
/// inner side of the constraints (parity from the convex hull). Triangles are counter-clockwise
/// in the frame, that is, oriented like the input around the patch normal. Points `0..nb` are
/// on the boundary, the others strictly inside the patch, except those marked in `on_outline`
/// (empty: none), which are on the boundary of a hole left for the core (`interior.rs`).
pub(crate) fn triangulate(
    pts: &[DVec2],
    nb: usize,
    on_outline: &[bool],
    constraints: &[[usize; 2]],
) -> Option<Vec<[u32; 3]>> {
    // spade refuses magnitudes below ~1.8e-43; such values are rounding noise of a zero.
    let flush = |x: f64| if x.abs() < 1e-30 { 0.0 } else { x };
    let vertices: Vec<Point2<f64>> = pts
        .iter()
        .map(|p| Point2::new(flush(p.x), flush(p.y)))
        .collect();
    let mut conflict = false;
    let cdt: ConstrainedDelaunayTriangulation<Point2<f64>> =
        ConstrainedDelaunayTriangulation::try_bulk_load_cdt(vertices, constraints.to_vec(), |_| {
            conflict = true
        })
        .ok()?;
    if conflict || cdt.num_vertices() != pts.len() || cdt.num_constraints() != constraints.len() {
        return None;
    }
    // 0 = unknown, 1 = outside, 2 = inside; index 0 is the outer face. A triangle with a
    // lattice vertex (id >= `nb`, strictly inside the patch, not on the core's outline) is
    // inside: no triangle crosses a constraint, and none can contain a hole (its vertices would
    // be inside the triangle). Only the triangles between boundary and outline points need the
    // parity flood (crossing the outline, like the boundary, changes side), which starts from
    // known neighbours and so touches only them.
    let mut state = vec![0u8; cdt.num_all_faces()];
    state[0] = 1;
    let inside = |v: usize| v >= nb && !on_outline.get(v).copied().unwrap_or(false);
    for f in cdt.inner_faces() {
        if f.vertices().iter().any(|v| inside(v.fix().index())) {
            state[f.fix().index()] = 2;
        }
    }
    let mut stack = Vec::new();
    for f in cdt.inner_faces() {
        if state[f.fix().index()] != 0 {
            continue;
        }
        for e in f.adjacent_edges() {
            let s = state[e.rev().face().fix().index()];
            if s != 0 {
                state[f.fix().index()] = if e.is_constraint_edge() { 3 - s } else { s };
                stack.push(f);
                break;
            }
        }
        while let Some(f) = stack.pop() {
            let s = state[f.fix().index()];
            for e in f.adjacent_edges() {
                let Some(g) = e.rev().face().as_inner() else {
                    continue;
                };
                let want = if e.is_constraint_edge() { 3 - s } else { s };
                let i = g.fix().index();
                if state[i] == 0 {
                    state[i] = want;
                    stack.push(g);
                } else if state[i] != want {
                    return None;
                }
            }
        }
    }
    // Every constraint edge must have the patch on exactly one side.
    for e in cdt.undirected_edges().filter(|e| e.is_constraint_edge()) {
        let d0 = e.as_directed();
        let d1 = d0.rev();
        let side = |f: spade::handles::FaceHandle<'_, _, _, _, _, _>| {
            f.as_inner().is_some_and(|g| state[g.fix().index()] == 2)
        };
        if side(d0.face()) == side(d1.face()) {
            return None;
        }
    }
    let tris: Vec<[u32; 3]> = cdt
        .inner_faces()
        .filter(|f| state[f.fix().index()] == 2)
        .map(|f| f.vertices().map(|v| v.fix().index() as u32))
        .collect();
    (!tris.is_empty()).then_some(tris)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Boundary points of closed polygons, each edge subdivided at about `h`, with their
    /// constraint edges.
    fn outline(polys: &[&[(f64, f64)]], h: f64) -> (Vec<DVec2>, Vec<[usize; 2]>) {
        let (mut pts, mut cons) = (Vec::new(), Vec::new());
        for poly in polys {
            let first = pts.len();
            for k in 0..poly.len() {
                let (a, b) = (
                    DVec2::from(poly[k]),
                    DVec2::from(poly[(k + 1) % poly.len()]),
                );
                let n = ((b - a).length() / h).round().max(1.0) as usize;
                for s in 0..n {
                    pts.push(a + (b - a) * (s as f64 / n as f64));
                }
            }
            let m = pts.len() - first;
            cons.extend((0..m).map(|k| [first + k, first + (k + 1) % m]));
        }
        (pts, cons)
    }

    fn canonical(tris: &[[u32; 3]]) -> Vec<[u32; 3]> {
        let mut v: Vec<[u32; 3]> = tris
            .iter()
            .map(|t| {
                let k = (0..3).min_by_key(|&k| t[k]).unwrap_or(0);
                [t[k], t[(k + 1) % 3], t[(k + 2) % 3]]
            })
            .collect();
        v.sort_unstable();
        v
    }

    /// The core's closed-form triangles plus the band's triangulation are the whole patch's
    /// constrained Delaunay triangulation, after the seam relaxation too: an L-shaped patch
    /// (reflex corner) with a square hole and a slanted edge.
    #[test]
    fn band_and_core_triangulate_like_the_whole_patch() {
        let h = 0.25;
        let outer: &[(f64, f64)] = &[
            (0.0, 0.0),
            (12.0, 0.0),
            (12.0, 5.0),
            (6.0, 6.5),
            (5.0, 12.0),
            (0.0, 12.0),
        ];
        let hole: &[(f64, f64)] = &[(2.0, 2.0), (2.0, 4.0), (4.0, 4.0), (4.0, 2.0)];
        let (bpts, constraints) = outline(&[outer, hole], h);
        let segs: Vec<[DVec2; 2]> = constraints
            .iter()
            .map(|c| [bpts[c[0]], bpts[c[1]]])
            .collect();
        let lattice = crate::planar::lattice::points_inside(&segs, h, 0.6 * h);
        let nb = bpts.len();
        let mut whole: Vec<DVec2> = bpts;
        whole.extend_from_slice(&lattice.points);
        let mut banded = whole.clone();
        let core = crate::planar::interior::split(&lattice, &segs, CORE_GAP * h, nb);
        assert!(core.tris.len() > 500 && !core.outline.is_empty());
        let core_tris = core.tris.len();
        let a = mesh_whole(&mut whole, nb, &constraints, 1).expect("whole");
        let b = mesh_band(&mut banded, nb, &constraints, core, 1).expect("band");
        assert!(b.len() > core_tris);
        assert_eq!(canonical(&a), canonical(&b));
        // The same points moved the same way, up to the order of the centroid sums.
        let worst = whole
            .iter()
            .zip(&banded)
            .map(|(p, q)| (*p - *q).length())
            .fold(0.0, f64::max);
        assert!(worst <= 1e-12, "relaxed positions differ by {worst}");
    }
}

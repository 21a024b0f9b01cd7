//! The quadric edge-collapse loop with a tracked, conservative tolerance bound.
//!
//! Passes: build the corner table and classify feature edges, fill the quadrics, rank every
//! edge, then pop collapses in order of quadric cost; each is checked (feature rules, link
//! condition, normal rotation and folds, triangle quality, tolerance both ways) and applied, and
//! the edges around the surviving vertex are ranked again (lazy deletion: entries carry version
//! stamps of their endpoints).
//!
//! The tolerance bound is tracked on two sets of sample points, each with an upper bound on its
//! distance, so a collapse is accepted only when every sample stays within the tolerance:
//! - input → output: every input vertex, edge midpoint and triangle centroid belongs to one
//!   output triangle, with its distance to it (an upper bound of its distance to the output). A
//!   collapse reassigns the samples of the triangles it replaces to a near new triangle.
//! - output → input: the new vertex and a lattice of points on every new triangle are located on
//!   the input by a greedy walk over input triangles from the anchor triangle of the new vertex;
//!   the distance to the triangle reached bounds the distance to the input.
//!
//! Between the samples the margin kept below the tolerance covers the interpolation; the stage
//! measures the result afterwards with [`hausdorff`](crate::hausdorff).

use glam::{DVec3, Vec3};
use rayon::prelude::*;
use serde::Serialize;
use solidtex_mesh::{Mesh, Progress};

use crate::quadric::Quadric;
use crate::queue::BucketQueue;
use crate::table::{NONE, Table, next, prev};

/// Collapses rejected by each rule.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize)]
pub struct Rejected {
    /// Link condition (would make the surface non-manifold or change its genus), boundary pinch.
    pub link: u64,
    /// Sharp feature or boundary rules (corners fixed, feature vertices move only along lines).
    pub feature: u64,
    /// A triangle's normal would rotate more than `max_normal_rotation`.
    pub normal_flip: u64,
    /// A new triangle would fold onto its neighbour across an edge.
    pub fold: u64,
    /// A new triangle would be a needle or degenerate (`min_quality`).
    pub quality: u64,
    /// An input sample would be farther than the tolerance from the output.
    pub tolerance_input: u64,
    /// A sample of a new triangle would be farther than the tolerance from the input.
    pub tolerance_output: u64,
}

/// Internal settings derived from the parameters.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Settings {
    /// Squared distance budget for input samples to the output (mm²).
    pub tol_in2: f64,
    /// Squared distance budget for output samples to the input (mm²).
    pub tol_out2: f64,
    /// Cosine of the feature angle.
    pub cos_feature: f64,
    /// Cosine of the largest normal rotation of one collapse.
    pub cos_rotation: f64,
    /// Minimum quality of a new triangle.
    pub min_quality: f64,
    /// Spacing of the output → input samples on new triangles, mm.
    pub sample_spacing: f64,
    /// Stop when this many triangles are left.
    pub target_triangles: usize,
}

/// What the loop achieved.
#[derive(Debug, Clone)]
pub(crate) struct Outcome {
    pub mesh: Mesh,
    pub collapses: u64,
    pub rejected: Rejected,
    /// Largest tracked upper bound over all samples, mm.
    pub bound: f64,
}

/// Cosine below which two adjacent triangles count as folded onto each other (about 140°).
const FOLD_COS: f64 = -0.766;
/// Pre-filter: mean squared plane distance above this share of the squared budget rejects.
const PREFILTER: f64 = 1.0;
/// Most lattice divisions per edge of a new triangle's output → input samples.
const MAX_LATTICE: u32 = 12;
/// Greedy walks give up after this many steps (the collapse is then rejected).
const MAX_WALK: usize = 512;
/// Weight of feature constraint planes relative to face planes (per mm² of edge length²).
const FEATURE_WEIGHT: f64 = 10.0;

/// A ranked edge: half-edge and the versions of its endpoints when it was ranked.
#[derive(Clone, Copy, PartialEq, Eq)]
struct Entry {
    h: u32,
    vu: u32,
    vv: u32,
}

#[derive(Clone, Copy, PartialEq, Eq)]
enum Class {
    Free,
    Crease,
    Fixed,
}

#[derive(Clone, Copy)]
struct NewFace {
    t: u32,
    p: [DVec3; 3],
    /// Unit normal: the distance to the plane bounds the distance to the triangle from below.
    n: DVec3,
}

/// Why a collapse was refused.
#[derive(Clone, Copy)]
enum Reject {
    Link,
    Feature,
    NormalFlip,
    Fold,
    Quality,
    TolIn,
    TolOut,
}

struct Decimator<'a> {
    input: &'a Mesh,
    /// Vertices no collapse may touch (regions a previous pass could not keep intersection-free).
    frozen: &'a [bool],
    in_opp: Vec<u32>,
    s: Settings,
    pos: Vec<Vec3>,
    t: Table,
    quad: Vec<Quadric>,
    ver: Vec<u32>,
    /// Feature class of each vertex, kept current by the collapses.
    class: Vec<Class>,
    /// Input samples (vertices, then edge midpoints): position, first sample of each output
    /// triangle, next sample of the same triangle, squared distance bound.
    sample: Vec<Vec3>,
    head: Vec<u32>,
    next_pt: Vec<u32>,
    pt_d2: Vec<f32>,
    /// Input triangle near each vertex, where output → input walks start.
    anchor: Vec<u32>,
    mark: Vec<u32>,
    stamp: u32,
    live: usize,
    rejected: Rejected,
    bound_out2: f64,
    // Scratch, reused by every collapse.
    fan_u: Vec<u32>,
    fan_v: Vec<u32>,
    fan_w: Vec<u32>,
    faces: Vec<NewFace>,
    pts: Vec<(u32, u32, f32)>,
}

/// Runs the collapse loop on `mesh`.
pub(crate) fn run(mesh: &Mesh, s: Settings, frozen: &[bool], progress: &dyn Progress) -> Outcome {
    progress.phase("decimate: prepare", None);
    let mut d = Decimator::new(mesh, s, frozen);
    let mut heap = d.rank_all();
    progress.phase("decimate: collapse", Some(mesh.triangles.len() as u64));
    let mut collapses = 0u64;
    let mut fan = Vec::new();
    while let Some(e) = heap.pop() {
        // A collapse removes up to two triangles: stop while at least the target is left.
        if d.live < s.target_triangles + 2 {
            break;
        }
        if !d.current(&e) {
            continue;
        }
        let Ok((p, cost)) = d.plan(e.h, &mut fan) else {
            continue;
        };
        // Cheap pre-filter: when the new vertex's mean squared distance to the planes of the
        // faces it stands for exceeds the budget, the sample check would almost surely fail.
        let (u, v) = (d.t.vert[e.h as usize] as usize, d.t.target(e.h) as usize);
        if cost > PREFILTER * s.tol_in2 * (d.quad[u].area() + d.quad[v].area()) {
            d.count(Reject::TolIn);
            continue;
        }
        match d.try_collapse(e.h, p) {
            Ok(v) => {
                collapses += 1;
                if collapses.is_multiple_of(4096) {
                    progress.advance(8192);
                }
                d.rank_around(v, &mut heap, &mut fan);
            }
            Err(r) => d.count(r),
        }
    }
    let bound_in2 = d.pt_d2.iter().fold(0f32, |m, &x| m.max(x)) as f64;
    Outcome {
        mesh: d.t.to_mesh(&d.pos),
        collapses,
        rejected: d.rejected,
        bound: bound_in2.max(d.bound_out2).sqrt(),
    }
}

impl<'a> Decimator<'a> {
    fn new(mesh: &'a Mesh, s: Settings, frozen: &'a [bool]) -> Self {
        let mut t = Table::build(mesh);
        mark_sharp_edges(&mut t, mesh, s.cos_feature);
        let nv = mesh.positions.len();
        let nt = mesh.triangles.len();
        let quad = vertex_quadrics(&t, mesh);
        let mut sample = mesh.positions.clone();
        let mut head = vec![NONE; nt];
        let mut next_pt = vec![NONE; sample.len()];
        let mut anchor = vec![NONE; nv];
        for v in 0..nv {
            let h = t.out[v];
            if h != NONE {
                let f = h / 3;
                next_pt[v] = head[f as usize];
                head[f as usize] = v as u32;
                anchor[v] = f;
            }
        }
        // Edge midpoints: where the output bends, the input points under an output ridge are
        // farther from it than the input's vertices and centroids.
        for h in 0..3 * nt as u32 {
            let o = t.opp[h as usize];
            if o == NONE || h < o {
                let (a, b) = (
                    mesh.positions[t.vert[h as usize] as usize],
                    mesh.positions[t.target(h) as usize],
                );
                let f = (h / 3) as usize;
                next_pt.push(head[f]);
                head[f] = sample.len() as u32;
                sample.push(((a.as_dvec3() + b.as_dvec3()) * 0.5).as_vec3());
            }
        }
        let mut d = Decimator {
            class: Vec::new(),
            input: mesh,
            frozen,
            in_opp: t.opp.clone(),
            s,
            pos: mesh.positions.clone(),
            quad,
            ver: vec![0; nv],
            head,
            pt_d2: vec![0.0; next_pt.len()],
            next_pt,
            sample,
            anchor,
            mark: vec![0; nv],
            stamp: 0,
            live: nt,
            rejected: Rejected::default(),
            bound_out2: 0.0,
            t,
            fan_u: Vec::new(),
            fan_v: Vec::new(),
            fan_w: Vec::new(),
            faces: Vec::new(),
            pts: Vec::new(),
        };
        d.class = (0..nv as u32)
            .into_par_iter()
            .map_init(Vec::new, |fan, v| d.classify(v, fan))
            .collect();
        d
    }

    /// Ranks every edge once (in parallel) into the queue.
    fn rank_all(&self) -> BucketQueue<Entry> {
        let nh = self.t.vert.len() as u32;
        let entries: Vec<(f32, Entry)> = (0..nh)
            .into_par_iter()
            .filter(|&h| {
                let o = self.t.opp[h as usize];
                self.t.vert[h as usize] != NONE && (o == NONE || h < o)
            })
            .map_init(Vec::new, |fan, h| self.entry(h, fan))
            .flatten_iter()
            .collect();
        let mut q = BucketQueue::new();
        for (cost, e) in entries.into_iter().rev() {
            q.push(cost, e);
        }
        q
    }

    /// The queue entry of `h` with its cost: the quadric error, plus a tie-break by squared
    /// length far below any error that matters (flat regions, where the quadric is zero,
    /// collapse short edges first and stay well shaped).
    fn entry(&self, h: u32, fan: &mut Vec<u32>) -> Option<(f32, Entry)> {
        let (_, cost) = self.plan(h, fan).ok()?;
        let (u, v) = (self.t.vert[h as usize], self.t.target(h));
        let len2 = self.pos[u as usize].distance_squared(self.pos[v as usize]) as f64;
        let key = cost + 1e-3 * self.s.tol_in2 * len2;
        Some((
            key as f32,
            Entry {
                h,
                vu: self.ver[u as usize],
                vv: self.ver[v as usize],
            },
        ))
    }

    fn current(&self, e: &Entry) -> bool {
        let u = self.t.vert[e.h as usize];
        u != NONE && self.ver[u as usize] == e.vu && self.ver[self.t.target(e.h) as usize] == e.vv
    }

    /// Re-ranks every edge of `v` after a collapse.
    fn rank_around(&self, v: u32, heap: &mut BucketQueue<Entry>, fan: &mut Vec<u32>) {
        let mut own = Vec::new();
        self.t.fan(v, &mut own);
        for &g in &own {
            if let Some((c, e)) = self.entry(g, fan) {
                heap.push(c, e);
            }
            let inc = prev(g);
            if self.t.opp[inc as usize] == NONE
                && let Some((c, e)) = self.entry(inc, fan)
            {
                heap.push(c, e);
            }
        }
    }

    /// Feature class of `v` from its incident edges (cached in `self.class`).
    fn classify(&self, v: u32, fan: &mut Vec<u32>) -> Class {
        if self.t.pinned[v as usize] {
            return Class::Fixed;
        }
        self.t.fan(v, fan);
        let mut n = 0;
        let mut ends = [NONE; 2];
        let mut note = |w: u32, n: &mut usize| {
            if *n < 2 {
                ends[*n] = w;
            }
            *n += 1;
        };
        for &g in fan.iter() {
            if self.t.feature[g as usize] {
                note(self.t.target(g), &mut n);
            }
            let inc = prev(g) as usize;
            if self.t.opp[inc] == NONE && self.t.feature[inc] {
                note(self.t.vert[inc], &mut n);
            }
        }
        match n {
            0 => Class::Free,
            2 => {
                // A feature line that turns by more than the feature angle has a corner here.
                let p = self.pos[v as usize].as_dvec3();
                let [a, b] = ends.map(|w| self.pos[w as usize].as_dvec3());
                let (da, db) = ((p - a).normalize_or_zero(), (b - p).normalize_or_zero());
                if da.dot(db) < self.s.cos_feature {
                    Class::Fixed
                } else {
                    Class::Crease
                }
            }
            _ => Class::Fixed,
        }
    }

    /// Placement of the collapse of `h` under the feature rules, with its quadric cost.
    fn plan(&self, h: u32, fan: &mut Vec<u32>) -> Result<(Vec3, f64), Reject> {
        let (u, v) = (self.t.vert[h as usize], self.t.target(h));
        if self.frozen[u as usize] || self.frozen[v as usize] {
            return Err(Reject::Feature);
        }
        let _ = fan;
        let (cu, cv) = (self.class[u as usize], self.class[v as usize]);
        let (pu, pv) = (self.pos[u as usize], self.pos[v as usize]);
        let q = self.quad[u as usize] + self.quad[v as usize];
        let on_feature = self.t.feature[h as usize];
        let fixed = |p: Vec3| Ok((p, q.eval(p.as_dvec3())));
        match (cu, cv) {
            (Class::Fixed, Class::Fixed) => Err(Reject::Feature),
            _ if !on_feature && cu != Class::Free && cv != Class::Free => Err(Reject::Feature),
            (Class::Fixed, _) => fixed(pu),
            (_, Class::Fixed) => fixed(pv),
            (Class::Crease, Class::Free) => fixed(pu),
            (Class::Free, Class::Crease) => fixed(pv),
            (Class::Crease, Class::Crease) => Ok(best_of(&q, pu, pv)),
            (Class::Free, Class::Free) => {
                let (a, b) = (pu.as_dvec3(), pv.as_dvec3());
                let len = (a - b).length();
                match q.optimum() {
                    // The optimum of a nearly flat patch wanders off: keep it near the edge.
                    Some(o) if (o - 0.5 * (a + b)).length() <= len => {
                        let o = o.as_vec3();
                        let c = q.eval(o.as_dvec3());
                        Ok((o, c))
                    }
                    _ => Ok(best_of(&q, pu, pv)),
                }
            }
        }
    }

    fn count(&mut self, r: Reject) {
        let c = &mut self.rejected;
        match r {
            Reject::Link => c.link += 1,
            Reject::Feature => c.feature += 1,
            Reject::NormalFlip => c.normal_flip += 1,
            Reject::Fold => c.fold += 1,
            Reject::Quality => c.quality += 1,
            Reject::TolIn => c.tolerance_input += 1,
            Reject::TolOut => c.tolerance_output += 1,
        }
    }
}

fn best_of(q: &Quadric, a: Vec3, b: Vec3) -> (Vec3, f64) {
    let m = ((a.as_dvec3() + b.as_dvec3()) * 0.5).as_vec3();
    [a, b, m]
        .into_iter()
        .map(|p| (p, q.eval(p.as_dvec3())))
        .fold(
            (a, f64::INFINITY),
            |best, c| if c.1 < best.1 { c } else { best },
        )
}

/// Flags edges whose dihedral angle exceeds the feature angle (boundaries are flagged already).
fn mark_sharp_edges(t: &mut Table, mesh: &Mesh, cos_feature: f64) {
    let normal = |h: u32| {
        mesh.triangle_normal_f64((h / 3) as usize)
            .normalize_or_zero()
    };
    for h in 0..t.vert.len() as u32 {
        let o = t.opp[h as usize];
        if o != NONE && h < o && normal(h).dot(normal(o)) < cos_feature {
            t.feature[h as usize] = true;
            t.feature[o as usize] = true;
        }
    }
}

/// Area-weighted face plane quadrics plus constraint planes along feature edges, per vertex.
fn vertex_quadrics(t: &Table, mesh: &Mesh) -> Vec<Quadric> {
    let pos = |v: u32| mesh.positions[v as usize].as_dvec3();
    (0..mesh.positions.len() as u32)
        .into_par_iter()
        .map_init(Vec::new, |fan, v| {
            let mut q = Quadric::default();
            t.fan(v, fan);
            for &g in fan.iter() {
                let [a, b, c] = [g, next(g), prev(g)].map(|k| pos(t.vert[k as usize]));
                let n = (b - a).cross(c - a);
                let area = 0.5 * n.length();
                let n = n.normalize_or_zero();
                q += Quadric::face(n, a, area);
                // Constraint planes through the feature edges at v, perpendicular to each face
                // beside them.
                for (e, p0, p1) in [(g, a, b), (prev(g), c, a)] {
                    if t.feature[e as usize] {
                        let d = p1 - p0;
                        let m = d.cross(n).normalize_or_zero();
                        q += Quadric::plane(m, p0, FEATURE_WEIGHT * d.length_squared());
                    }
                }
            }
            q
        })
        .collect()
}

mod check;

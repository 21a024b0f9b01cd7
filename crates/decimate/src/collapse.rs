//! The quadric edge-collapse loop with a tracked, conservative tolerance bound.
//!
//! Passes: build the corner table and classify feature edges, fill the quadrics, rank every
//! edge, then take collapses in order of quadric cost, in batches whose regions are disjoint
//! (`batch`): each is checked in parallel (feature rules and bed plane lock, link condition,
//! normal rotation and folds, triangle quality, tolerance both ways; `check`), the ones that pass
//! are applied in order, and the edges around each surviving vertex are ranked again (lazy
//! deletion: entries carry version stamps of their endpoints).
//!
//! The tolerance bound is tracked on sample points, each with an upper bound on its distance,
//! so a collapse is accepted only when every sample stays within the budget:
//! - input → output: every input vertex (and, on a careful pass, edge midpoint) belongs to one
//!   output triangle, with its distance to it (an upper bound of its distance to the output). A
//!   collapse reassigns the samples of the triangles it replaces to a near new triangle.
//! - output → input: the new vertex, every edge from it (certified along its whole length by the
//!   convexity of the distance to one input triangle) and the centroids (on a careful pass a
//!   lattice) of the new triangles are located on the input by greedy walks over input
//!   triangles; the distance to the triangle reached bounds the distance to the input.
//!
//! Inside the triangles the margin kept below the tolerance covers the interpolation; the stage
//! measures the result afterwards with [`hausdorff`](crate::hausdorff).

use glam::{DVec3, Vec3};
use rayon::prelude::*;
use serde::Serialize;
use solidtex_mesh::{Mesh, Progress};

use crate::measure::Seeds;
use crate::quadric::Quadric;
use crate::queue::BucketQueue;
use crate::surface::Surface;
use crate::table::{NONE, Table, next, prev};
use batch::{Claims, Prep};
use check::Scratch;

/// Collapses rejected by each rule.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize)]
pub struct Rejected {
    /// Link condition (would make the surface non-manifold or change its genus), boundary pinch.
    pub link: u64,
    /// Sharp feature or boundary rules (corners fixed, feature vertices move only along lines).
    pub feature: u64,
    /// Bed plane lock: the collapse would move a vertex off the lowest plane.
    pub bed: u64,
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

/// What every pass reads of the input: its corner table and its surface for walks.
pub(crate) struct Input {
    pub table: Table,
    pub surface: Surface,
}

impl Input {
    pub(crate) fn new(mesh: &Mesh) -> Input {
        Input::with_table(mesh, Table::build(mesh))
    }

    /// The input with its corner table built already.
    pub(crate) fn with_table(mesh: &Mesh, table: Table) -> Input {
        let surface = Surface::new(mesh, &table.opp);
        Input { table, surface }
    }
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
    /// Bed plane lock: no vertex goes below the input's lowest `z`, and vertices on it stay on it.
    pub bed_lock: bool,
    /// Careful sampling: input edge midpoints are tracked besides the input vertices, and the
    /// whole lattice of every new triangle is located on the input, not only the edges from the
    /// new vertex and the centroid.
    pub careful: bool,
}

/// What the loop achieved.
#[derive(Debug, Clone)]
pub(crate) struct Outcome {
    pub mesh: Mesh,
    /// Where the final measure starts its searches.
    pub seeds: Seeds,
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
/// Most divisions of an edge from the new vertex.
const MAX_SPOKE: u32 = 64;
/// Step of the samples on an edge from the new vertex, as a share of `sample_spacing`. The
/// certificate covers the whole edge at any step, so this only trades walks for failed
/// certificates (descents and splits): on the scales-textured 0.05 mm cube 0.5 took 8–10 % less
/// CPU than 1 (and 0.25 or 2 more).
const SPOKE_STEP: f64 = 0.5;
/// Halvings of a piece of an edge that no single input triangle certifies.
const SPLITS: u32 = 8;
/// Weight of feature constraint planes relative to face planes (per mm² of edge length²).
const FEATURE_WEIGHT: f64 = 10.0;

/// A ranked edge: half-edge, the versions of its endpoints when it was ranked, its queue key
/// (to put it back when a batch defers it) and its planned placement with the quadric cost.
///
/// Versions are stamps from one counter, unique per change of a vertex (position, quadric,
/// feature class, the corners it owns), so an entry whose two stamps are still its ends'
/// stands for the same edge between the same, unchanged vertices, and its placement is the one
/// planning it again would give.
#[derive(Clone, Copy)]
struct Entry {
    h: u32,
    vu: u32,
    vv: u32,
    key: f32,
    p: Vec3,
    cost: f32,
}

/// Collapses checked together: the cheapest current entries whose regions (both ends and their
/// neighbours) are disjoint, so their checks read nothing another one writes and run in
/// parallel; they are then applied one after the other.
const BATCH: usize = 64;

/// What planning and the queue read of a vertex besides its position and quadric.
#[derive(Clone, Copy)]
struct VertexState {
    /// Version stamp (see [`Entry`]).
    ver: u32,
    /// Feature class, kept current by the collapses.
    class: Class,
    /// Its corners form more than one fan (see `Table::pinned`).
    pinned: bool,
    /// No collapse may touch it (a region a previous pass could not keep intersection-free).
    frozen: bool,
}

#[derive(Clone, Copy, PartialEq, Eq)]
enum Class {
    Free,
    Crease,
    Fixed,
}

/// An input sample tracked on an output triangle: position, squared distance bound to that
/// triangle, next sample of the same triangle. Kept together: the checks read all three.
#[derive(Clone, Copy)]
struct Sample {
    p: Vec3,
    d2: f32,
    next: u32,
}

#[derive(Clone, Copy)]
struct NewFace {
    t: u32,
    p: [DVec3; 3],
    /// Edges `p[1] − p[0]` and `p[2] − p[0]` in `f32` lanes, for the relative distance kernel.
    edges: [glam::Vec3A; 2],
    /// Unit normal: the distance to the plane bounds the distance to the triangle from below.
    n: DVec3,
    /// The vertices of `p[1]` and `p[2]` (`p[0]` is the new vertex): two new faces that share
    /// a spoke meet across it, which the fold check compares.
    ids: [u32; 2],
    /// Whether the collapse changes the triangle's geometry: `false` on the side of the end
    /// whose position the new vertex takes, where the triangle keeps its three corners (its
    /// samples keep their bounds and its edges and interior their certificates).
    moved: bool,
}

/// Why a collapse was refused.
#[derive(Clone, Copy)]
enum Reject {
    Link,
    Feature,
    Bed,
    NormalFlip,
    Fold,
    Quality,
    TolIn,
    TolOut,
}

struct Decimator<'a> {
    input: &'a Mesh,
    /// The input, for the output → input walks.
    surf: &'a Surface,
    /// One outgoing half-edge of each input vertex in the input's table.
    in_table_out: &'a [u32],
    s: Settings,
    pos: Vec<Vec3>,
    t: Table,
    quad: Vec<Quadric>,
    /// Version stamp, feature class and flags of each vertex, together: planning and the
    /// queue's currency test read them all, and apart they cost a cache miss each.
    vs: Vec<VertexState>,
    /// The last version stamp issued (see [`Entry`]).
    stamp: u32,
    /// Input samples (vertices, then edge midpoints), and the first sample of each output
    /// triangle.
    sample: Vec<Sample>,
    head: Vec<u32>,
    /// Input triangle near each vertex, where output → input walks start.
    anchor: Vec<u32>,
    /// The input's lowest `z` when the bed plane is locked.
    bed_z: Option<f32>,
    live: usize,
    rejected: Rejected,
    bound_out2: f64,
    /// Scratch of `apply`.
    fan_w: Vec<u32>,
    far_w: Vec<u32>,
}

/// What the loop changes as it goes, apart from the per-vertex state: the output's corner
/// table, positions and quadrics, the input samples and the first of each triangle, the anchors
/// of the walks, and the counts.
struct LoopState {
    t: Table,
    pos: Vec<Vec3>,
    quad: Vec<Quadric>,
    sample: Vec<Sample>,
    head: Vec<u32>,
    anchor: Vec<u32>,
    live: usize,
    rejected: Rejected,
    bound_out2: f64,
}

/// Runs the collapse loop on `mesh`.
pub(crate) fn run(
    mesh: &Mesh,
    input: &Input,
    s: Settings,
    frozen: &[bool],
    progress: &dyn Progress,
) -> Outcome {
    progress.phase("decimate: prepare", None);
    let mut d = Decimator::new(mesh, input, s, frozen, bed_plane(mesh, s));
    let heap = d.rank_edges(|_, _| true);
    let bar = CollapseBar::start(progress, mesh.triangles.len() as u64);
    let collapses = d.collapse_all(heap, &bar);
    bar.finish();
    d.finish(collapses)
}

/// The collapse phase's progress, counted in input triangles: a collapse removes two, so the
/// loop's advances reach only the share of the triangles it removes (about 36 % when the
/// tolerance stops it on the scales cube, audit19 F5). Advances beyond the total are dropped
/// and [`CollapseBar::finish`] adds what is left, so the bar ends full and never goes back.
pub(crate) struct CollapseBar<'a> {
    inner: &'a dyn Progress,
    total: u64,
    done: std::sync::atomic::AtomicU64,
}

impl<'a> CollapseBar<'a> {
    /// Starts the phase `decimate: collapse` of `total` units on `inner`.
    pub(crate) fn start(inner: &'a dyn Progress, total: u64) -> Self {
        inner.phase("decimate: collapse", Some(total));
        CollapseBar {
            inner,
            total,
            done: Default::default(),
        }
    }

    /// The phase is over: the rest of its total.
    pub(crate) fn finish(&self) {
        let done = self
            .done
            .swap(self.total, std::sync::atomic::Ordering::Relaxed);
        if done < self.total {
            self.inner.advance(self.total - done);
        }
    }
}

impl Progress for CollapseBar<'_> {
    fn phase(&self, name: &str, total: Option<u64>) {
        self.inner.phase(name, total);
    }

    fn advance(&self, n: u64) {
        let done = self.done.fetch_add(n, std::sync::atomic::Ordering::Relaxed);
        let n = n.min(self.total.saturating_sub(done));
        if n > 0 {
            self.inner.advance(n);
        }
    }
}

/// The bed plane's `z` when the lock is on: the lowest `z` of the input.
fn bed_plane(mesh: &Mesh, s: Settings) -> Option<f32> {
    s.bed_lock.then(|| lowest_z(mesh))
}

impl<'a> Decimator<'a> {
    /// Takes collapses from `heap` in batches until the target is reached or nothing is left;
    /// returns how many were applied.
    fn collapse_all(&mut self, mut heap: BucketQueue<Entry>, progress: &dyn Progress) -> u64 {
        let target = self.s.target_triangles;
        let mut collapses = 0u64;
        let mut scratch: Vec<Scratch> = (0..BATCH).map(|_| Scratch::default()).collect();
        let mut batch: Vec<(u32, Vec3)> = Vec::with_capacity(BATCH);
        let mut deferred = Vec::new();
        let mut claimed = Claims::new(self.pos.len());
        let mut preps: Vec<Prep> = (0..BATCH).map(|_| Prep::default()).collect();
        let mut survivors = Vec::with_capacity(BATCH);
        // A collapse removes up to two triangles: stop while at least the target is left.
        while self.live >= target + 2 {
            self.gather(
                &mut heap,
                &mut batch,
                &mut deferred,
                &mut claimed,
                &mut scratch,
                &mut preps,
            );
            if batch.is_empty() {
                break;
            }
            let this = &*self;
            let results: Vec<Result<(), Reject>> = batch
                .par_iter()
                .zip(scratch.par_iter_mut())
                .with_min_len(4)
                .map(|(&(h, p), sc)| this.check(h, p, sc))
                .collect();
            survivors.clear();
            for ((&(h, p), r), sc) in batch.iter().zip(results).zip(&scratch) {
                match r {
                    Ok(()) if self.live >= target + 2 => {
                        self.apply(h, p, sc, &mut survivors);
                        collapses += 1;
                        if collapses.is_multiple_of(4096) {
                            progress.advance(8192);
                        }
                    }
                    Ok(()) => {}
                    Err(r) => self.count(r),
                }
            }
            self.rank_around(&survivors, &mut heap);
        }
        collapses
    }

    /// The loop's result, after the debug checks of its bookkeeping.
    fn finish(self, collapses: u64) -> Outcome {
        debug_assert!(self.classes_are_current(), "a stale feature class");
        debug_assert!(
            self.samples_are_consistent(),
            "an input sample lost or out of bounds"
        );
        let bound_in2 = self.sample.iter().fold(0f32, |m, x| m.max(x.d2)) as f64;
        let (mesh, seeds) = self.output();
        Outcome {
            mesh,
            seeds,
            collapses,
            rejected: self.rejected,
            bound: bound_in2.max(self.bound_out2).sqrt(),
        }
    }

    fn new(
        mesh: &'a Mesh,
        input: &'a Input,
        s: Settings,
        frozen: &[bool],
        bed_z: Option<f32>,
    ) -> Self {
        let mut t = input.table.clone();
        let faces = face_planes(mesh);
        mark_sharp_edges(&mut t, &faces, s.cos_feature);
        let nv = mesh.positions.len();
        let nt = mesh.triangles.len();
        let quad = vertex_quadrics(&t, mesh, &faces);
        drop(faces);
        let mut sample: Vec<Sample> = mesh
            .positions
            .iter()
            .map(|&p| Sample {
                p,
                d2: 0.0,
                next: NONE,
            })
            .collect();
        let mut head = vec![NONE; nt];
        let mut anchor = vec![NONE; nv];
        for v in 0..nv {
            let h = t.out[v];
            if h != NONE {
                let f = h / 3;
                sample[v].next = head[f as usize];
                head[f as usize] = v as u32;
                anchor[v] = f;
            }
        }
        // Edge midpoints: where the output bends, the input points under an output ridge are
        // farther from it than the input's vertices and centroids.
        for h in 0..if s.careful { 3 * nt as u32 } else { 0 } {
            let o = t.opp[h as usize];
            if o == NONE || h < o {
                let (a, b) = (
                    mesh.positions[t.vert[h as usize] as usize],
                    mesh.positions[t.target(h) as usize],
                );
                let f = (h / 3) as usize;
                let p = ((a.as_dvec3() + b.as_dvec3()) * 0.5).as_vec3();
                sample.push(Sample {
                    p,
                    d2: 0.0,
                    next: head[f],
                });
                head[f] = sample.len() as u32 - 1;
            }
        }
        let state = LoopState {
            t,
            pos: mesh.positions.clone(),
            quad,
            sample,
            head,
            anchor,
            live: nt,
            rejected: Rejected::default(),
            bound_out2: 0.0,
        };
        Decimator::assemble(mesh, input, s, frozen, bed_z, state)
    }

    /// The decimator over `mesh` with the loop state `state` (built from the input by `new`,
    /// or joined from the chunks' by `chunks`), its vertices classified.
    fn assemble(
        mesh: &'a Mesh,
        input: &'a Input,
        s: Settings,
        frozen: &[bool],
        bed_z: Option<f32>,
        state: LoopState,
    ) -> Self {
        let LoopState {
            t,
            pos,
            quad,
            sample,
            head,
            anchor,
            live,
            rejected,
            bound_out2,
        } = state;
        let vs = (0..pos.len())
            .map(|v| VertexState {
                ver: 0,
                class: Class::Free,
                pinned: t.pinned[v],
                frozen: frozen[v],
            })
            .collect();
        let mut d = Decimator {
            vs,
            input: mesh,
            surf: &input.surface,
            in_table_out: &input.table.out,
            s,
            pos,
            quad,
            stamp: 0,
            head,
            sample,
            anchor,
            bed_z,
            live,
            rejected,
            bound_out2,
            t,
            fan_w: Vec::new(),
            far_w: Vec::new(),
        };
        d.classify_all();
        d
    }

    /// Sets every vertex's feature class from its edges (in parallel).
    fn classify_all(&mut self) {
        let this = &*self;
        let class: Vec<Class> = (0..self.vs.len() as u32)
            .into_par_iter()
            .map_init(Vec::new, |fan, v| this.classify(v, fan))
            .collect();
        for (x, c) in self.vs.iter_mut().zip(class) {
            x.class = c;
        }
    }

    /// Ranks once (in parallel) into a new queue every edge whose ends `u`, `v` pass `keep`.
    fn rank_edges(&self, keep: impl Fn(u32, u32) -> bool + Sync) -> BucketQueue<Entry> {
        let nh = self.t.vert.len() as u32;
        let entries: Vec<Entry> = (0..nh)
            .into_par_iter()
            .filter(|&h| {
                let o = self.t.opp[h as usize];
                let u = self.t.vert[h as usize];
                u != NONE && (o == NONE || h < o) && keep(u, self.t.target(h))
            })
            .filter_map(|h| self.entry(h))
            .collect();
        let mut q = BucketQueue::new();
        for e in entries.into_iter().rev() {
            q.push(e.key, e);
        }
        q
    }

    /// [`Decimator::rank_edges`] of every edge on this thread, each entry pushed as it is made:
    /// the same queue (pushed in the same order), for a chunk, which has its core to itself.
    /// The parallel ranking's collection (per-task vectors, joined, then copied into the
    /// buckets) cost about a quarter of a chunk's ranking (docs/decimate.md, session 17).
    /// `q` must be empty: a cleared queue of an earlier chunk keeps its buckets' memory.
    fn rank_edges_here(&self, q: &mut BucketQueue<Entry>) {
        for h in (0..self.t.vert.len() as u32).rev() {
            let o = self.t.opp[h as usize];
            if self.t.vert[h as usize] != NONE
                && (o == NONE || h < o)
                && let Some(e) = self.entry(h)
            {
                q.push(e.key, e);
            }
        }
    }

    /// The queue entry of `h` with its cost: the quadric error, plus a tie-break by squared
    /// length far below any error that matters (flat regions, where the quadric is zero,
    /// collapse short edges first and stay well shaped).
    fn entry(&self, h: u32) -> Option<Entry> {
        let (p, cost) = self.plan(h).ok()?;
        let (u, v) = (self.t.vert[h as usize], self.t.target(h));
        let len2 = self.pos[u as usize].distance_squared(self.pos[v as usize]) as f64;
        let key = cost + 1e-3 * self.s.tol_in2 * len2;
        Some(Entry {
            h,
            vu: self.vs[u as usize].ver,
            vv: self.vs[v as usize].ver,
            key: key as f32,
            p,
            cost: cost as f32,
        })
    }

    fn current(&self, e: &Entry) -> bool {
        let u = self.t.vert[e.h as usize];
        u != NONE
            && self.vs[u as usize].ver == e.vu
            && self.vs[self.t.target(e.h) as usize].ver == e.vv
    }

    /// Whether every live vertex's cached class is the one its edges give now (debug check).
    fn classes_are_current(&self) -> bool {
        let mut fan = Vec::new();
        (0..self.vs.len() as u32)
            .filter(|&v| self.t.out[v as usize] != NONE)
            .all(|v| self.classify(v, &mut fan) == self.vs[v as usize].class)
    }

    /// Whether every tracked input sample is on exactly one live output triangle, within its
    /// stored bound of it (debug check of the bookkeeping of `check` and `apply`).
    fn samples_are_consistent(&self) -> bool {
        let mut seen = vec![false; self.sample.len()];
        let nt = self.head.len() as u32;
        for t in (0..nt).filter(|&t| self.t.alive(t)) {
            let corners = [0, 1, 2].map(|k| self.pos[self.t.vert[3 * t as usize + k] as usize]);
            let mut pt = self.head[t as usize];
            while pt != NONE {
                let sp = self.sample[pt as usize];
                if std::mem::replace(&mut seen[pt as usize], true)
                    || !bound_holds(sp.d2, sp.p, corners)
                {
                    return false;
                }
                pt = sp.next;
            }
        }
        // Every referenced vertex (and each tracked edge midpoint) is a sample on a triangle.
        let referenced = (0..self.input.positions.len())
            .filter(|&v| self.in_table_out[v] != NONE)
            .count();
        let midpoints = self.sample.len() - self.input.positions.len();
        seen.iter().filter(|&&s| s).count() == referenced + midpoints
    }

    /// Feature class of `v` from its incident edges (cached in `self.class`).
    fn classify(&self, v: u32, fan: &mut Vec<u32>) -> Class {
        if self.vs[v as usize].pinned {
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
    fn plan(&self, h: u32) -> Result<(Vec3, f64), Reject> {
        let (u, v) = (self.t.vert[h as usize], self.t.target(h));
        let (su, sv) = (self.vs[u as usize], self.vs[v as usize]);
        if su.frozen || sv.frozen {
            return Err(Reject::Feature);
        }
        // A pinned vertex (its corners form more than one fan: surfaces touching there) is no
        // end of a collapse: `Table::collapse` would relabel only the fan it walks, leaving the
        // others on a removed vertex, and the link condition sees only that fan's neighbours.
        if su.pinned || sv.pinned {
            return Err(Reject::Link);
        }
        // One sum for both rules: `plan` runs for every edge re-ranked.
        let q = self.quad[u as usize] + self.quad[v as usize];
        let placed = self.plan_features(u, v, &q, self.t.feature[h as usize])?;
        match self.bed_z {
            Some(z0) => self.keep_bed(u, v, z0, &q, placed),
            None => Ok(placed),
        }
    }

    /// Placement under the feature rules alone; `q` is the sum of the ends' quadrics.
    fn plan_features(
        &self,
        u: u32,
        v: u32,
        q: &Quadric,
        on_feature: bool,
    ) -> Result<(Vec3, f64), Reject> {
        let (cu, cv) = (self.vs[u as usize].class, self.vs[v as usize].class);
        let (pu, pv) = (self.pos[u as usize], self.pos[v as usize]);
        let fixed = |p: Vec3| Ok((p, q.eval(p.as_dvec3())));
        match (cu, cv) {
            (Class::Fixed, Class::Fixed) => Err(Reject::Feature),
            _ if !on_feature && cu != Class::Free && cv != Class::Free => Err(Reject::Feature),
            (Class::Fixed, _) => fixed(pu),
            (_, Class::Fixed) => fixed(pv),
            (Class::Crease, Class::Free) => fixed(pu),
            (Class::Free, Class::Crease) => fixed(pv),
            (Class::Crease, Class::Crease) => Ok(best_of(q, pu, pv)),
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
                    _ => Ok(best_of(q, pu, pv)),
                }
            }
        }
    }

    /// Bed plane lock on a planned placement: a vertex on the plane `z = z0` (the input's
    /// lowest, the print bed) only merges into a position on it, and no placement goes below it.
    /// Positions on the plane hold exactly `z0`, so membership is a comparison, kept by every
    /// collapse (endpoints and midpoints of two bed vertices have `z = z0` exactly).
    fn keep_bed(
        &self,
        u: u32,
        v: u32,
        z0: f32,
        q: &Quadric,
        (p, c): (Vec3, f64),
    ) -> Result<(Vec3, f64), Reject> {
        let (pu, pv) = (self.pos[u as usize], self.pos[v as usize]);
        let (bu, bv) = (pu.z == z0, pv.z == z0);
        if !bu && !bv {
            if p.z >= z0 {
                return Ok((p, c));
            }
            // Only a free optimum can dip below the bed (endpoints and midpoints cannot).
            let p = Vec3::new(p.x, p.y, z0);
            return Ok((p, q.eval(p.as_dvec3())));
        }
        if p.z == z0 {
            return Ok((p, c));
        }
        // The placement leaves the bed: only a choice between the ends (and their midpoint)
        // can fall back to the ends on the bed.
        let (cu, cv) = (self.vs[u as usize].class, self.vs[v as usize].class);
        let choice = matches!(
            (cu, cv),
            (Class::Free, Class::Free) | (Class::Crease, Class::Crease)
        );
        if !choice {
            return Err(Reject::Bed);
        }
        let m = ((pu.as_dvec3() + pv.as_dvec3()) * 0.5).as_vec3();
        [(pu, bu), (pv, bv), (m, bu && bv)]
            .into_iter()
            .filter(|&(x, on)| on && x.z == z0)
            .map(|(x, _)| (x, q.eval(x.as_dvec3())))
            .min_by(|a, b| a.1.total_cmp(&b.1))
            .ok_or(Reject::Bed)
    }

    fn count(&mut self, r: Reject) {
        let c = &mut self.rejected;
        match r {
            Reject::Link => c.link += 1,
            Reject::Feature => c.feature += 1,
            Reject::Bed => c.bed += 1,
            Reject::NormalFlip => c.normal_flip += 1,
            Reject::Fold => c.fold += 1,
            Reject::Quality => c.quality += 1,
            Reject::TolIn => c.tolerance_input += 1,
            Reject::TolOut => c.tolerance_output += 1,
        }
    }
}

/// Whether the squared bound `d2` covers the distance from `q` to the triangle `corners`
/// (debug check): against the exact distance in `f64`, with a few ulps of the coordinates'
/// magnitude for the rounding of the `f32` kernel that computed the bound.
///
/// Not against that kernel evaluated again: its barycentric weights lose most of their digits
/// relative to a corner with a small angle (on slivers: up to 2.7e-3 mm too high on the GT2
/// pulley at 0.01 mm, where the bound, computed from the new vertex, was within 1e-7 mm of the
/// exact distance), and the check, relative to the first corner, then flagged correct bounds.
fn bound_holds(d2: f32, q: Vec3, corners: [Vec3; 3]) -> bool {
    let [a, b, c] = corners.map(Vec3::as_dvec3);
    let q = q.as_dvec3();
    let (near, _) = solidtex_mesh::triangle::closest_point_on_triangle(q, a, b, c);
    let magnitude = corners
        .iter()
        .fold(0f32, |m, p| m.max(p.abs().max_element()));
    let slack = 8.0 * f32::EPSILON * magnitude;
    q.distance(near) <= (d2 as f64).sqrt() + slack as f64
}

/// Lowest `z` of the referenced vertices (`+∞` for an empty mesh).
fn lowest_z(mesh: &Mesh) -> f32 {
    mesh.triangles
        .par_iter()
        .flat_map_iter(|t| t.iter().map(|&v| mesh.positions[v as usize].z))
        .reduce(|| f32::INFINITY, f32::min)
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

/// Unit normal and area of each triangle, in parallel: the feature test of each of its edges
/// and the quadric of each of its corners read them (computed per corner, the quadrics took
/// 1 560 instructions per vertex).
fn face_planes(mesh: &Mesh) -> Vec<(DVec3, f64)> {
    (0..mesh.triangles.len())
        .into_par_iter()
        .map(|f| face_plane(mesh.corners_f64(f)))
        .collect()
}

/// Unit normal and area of the triangle with corners `[a, b, c]` (in this order: the same
/// bits wherever the same triangle is met).
fn face_plane([a, b, c]: [DVec3; 3]) -> (DVec3, f64) {
    let n = (b - a).cross(c - a);
    (n.normalize_or_zero(), 0.5 * n.length())
}

/// Flags edges whose dihedral angle exceeds the feature angle (boundaries are flagged already).
fn mark_sharp_edges(t: &mut Table, faces: &[(DVec3, f64)], cos_feature: f64) {
    let normal = |h: u32| faces[(h / 3) as usize].0;
    let sharp: Vec<bool> = (0..t.vert.len() as u32)
        .into_par_iter()
        .map(|h| {
            let o = t.opp[h as usize];
            o != NONE && normal(h).dot(normal(o)) < cos_feature
        })
        .collect();
    // Both twins see the same pair of normals, so `sharp` is symmetric.
    for (f, s) in t.feature.iter_mut().zip(sharp) {
        *f |= s;
    }
}

/// Area-weighted face plane quadrics plus constraint planes along feature edges, per vertex,
/// from the faces' planes (`face_planes`).
fn vertex_quadrics(t: &Table, mesh: &Mesh, faces: &[(DVec3, f64)]) -> Vec<Quadric> {
    (0..mesh.positions.len() as u32)
        .into_par_iter()
        .map_init(Vec::new, |fan, v| {
            let plane = |g: u32| faces[(g / 3) as usize];
            vertex_quadric(t, &mesh.positions, v, fan, plane)
        })
        .collect()
}

/// The quadric of vertex `v` from its fan in `t` (see [`vertex_quadrics`]), with the unit
/// normal and area of the triangle of each corner from `plane`.
fn vertex_quadric(
    t: &Table,
    positions: &[Vec3],
    v: u32,
    fan: &mut Vec<u32>,
    plane: impl Fn(u32) -> (DVec3, f64),
) -> Quadric {
    let pos = |v: u32| positions[v as usize].as_dvec3();
    let mut q = Quadric::default();
    t.fan(v, fan);
    // The fan's half-edges all start at v.
    let pv = pos(v);
    for &g in fan.iter() {
        let (n, area) = plane(g);
        q += Quadric::face(n, pv, area);
        // Constraint planes through the feature edges at v, perpendicular to each face beside
        // them: the edge from v and the edge into v (the other corners are read only then).
        for (e, k0, k1) in [(g, g, next(g)), (prev(g), prev(g), g)] {
            if t.feature[e as usize] {
                let (p0, p1) = (pos(t.vert[k0 as usize]), pos(t.vert[k1 as usize]));
                let d = p1 - p0;
                let m = d.cross(n).normalize_or_zero();
                q += Quadric::plane(m, p0, FEATURE_WEIGHT * d.length_squared());
            }
        }
    }
    q
}

mod batch;
mod check;
pub(crate) mod chunks;
mod greedy;
mod output;

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use solidtex_mesh::NoProgress;
    use solidtex_mesh::primitives::uv_sphere;
    use solidtex_mesh::triangle::closest_point_on_triangle;

    /// One collapse loop over `input` with nothing frozen, for tests.
    pub(crate) fn run_for_test(input: &Mesh, side: &Input, s: Settings) -> Outcome {
        run(
            input,
            side,
            s,
            &vec![false; input.positions.len()],
            &NoProgress,
        )
    }

    /// A bumpy sphere (radius 2 mm, `segments` × `rings`) in Morton order, as the stage gives
    /// it to the loop: the chunk and greedy tests' input.
    pub(crate) fn bumpy_sphere(segments: u32, rings: u32) -> Mesh {
        let mut m = uv_sphere(glam::Vec3::ZERO, 2.0, segments, rings);
        m.transform_positions(|p| p * (1.0 + 0.004 * (7.0 * p.x).sin() * (5.0 * p.y).cos()));
        solidtex_mesh::order::spatially_ordered(&m)
    }

    /// Settings for tests: budgets `tol_in` and `tol_out` (mm), samples every `spacing`.
    pub(crate) fn settings_for_test(
        tol_in: f64,
        tol_out: f64,
        spacing: f64,
        careful: bool,
    ) -> Settings {
        Settings {
            tol_in2: tol_in * tol_in,
            tol_out2: tol_out * tol_out,
            cos_feature: 45f64.to_radians().cos(),
            cos_rotation: 60f64.to_radians().cos(),
            min_quality: 0.1,
            sample_spacing: spacing,
            target_triangles: 0,
            bed_lock: true,
            careful,
        }
    }

    /// Every input vertex is within the tracked bound of the output triangle it ends on
    /// (distances by brute force in `f64`), and that bound within the budget, in both sampling
    /// modes. The surface is bumpy enough that many vertices end beyond half the budget from
    /// their triangle, where a sample stays on its own triangle without a search for the
    /// nearest: fails if a sample ends farther from its triangle than the tracked maximum (a
    /// stored bound smaller than its own distance but within that maximum is caught only by the
    /// loop's consistency check, in a debug build).
    #[test]
    fn input_vertices_stay_within_the_bound_of_their_triangle() {
        let mut input = uv_sphere(glam::Vec3::ZERO, 2.0, 96, 48);
        input.transform_positions(|p| p * (1.0 + 0.004 * (7.0 * p.x).sin() * (5.0 * p.y).cos()));
        let tol_in = 0.004;
        for careful in [false, true] {
            let s = settings_for_test(tol_in, 0.003, 0.025, careful);
            let out = run_for_test(&input, &Input::new(&input), s);
            assert!(
                out.mesh.triangles.len() < input.triangles.len() / 2,
                "{careful}: {} triangles left",
                out.mesh.triangles.len()
            );
            assert!(
                out.bound <= tol_in * (1.0 + 1e-6),
                "{careful}: {}",
                out.bound
            );
            let mut beyond_half = 0;
            for (v, &f) in out.seeds.vertex_face.iter().enumerate() {
                if f == NONE {
                    continue; // an unreferenced vertex
                }
                let [a, b, c] = out.mesh.corners(f as usize).map(|x| x.as_dvec3());
                // An `f64` reference independent of the loop's `f32` kernel.
                let q = input.positions[v].as_dvec3();
                let d = q.distance(closest_point_on_triangle(q, a, b, c).0);
                assert!(
                    d <= out.bound + 1e-6,
                    "{careful}: vertex {v} at {d} > {}",
                    out.bound
                );
                beyond_half += usize::from(d > 0.5 * tol_in);
            }
            assert!(beyond_half > 200, "{careful}: only {beyond_half}");
        }
    }

    /// Finely faceted cylinders (facets 0.025 mm wide, as on the flanks of the shared GT2
    /// pulley) decimate, without the quality floor, into slivers with input vertices on their
    /// long edges: every vertex stays within the tracked bound of its triangle. Fails in a debug
    /// build if the loop's consistency check re-evaluates the bounds with its `f32` kernel
    /// (up to 5e-3 mm off on these slivers) instead of the exact distance.
    #[test]
    fn samples_on_slivers_stay_within_their_bound() {
        let tol = 0.0085;
        for (radius, height, segments, stacks) in [(0.2, 3.5, 50, 7), (0.4, 7.0, 100, 13)] {
            let input = solidtex_mesh::primitives::cylinder(radius, height, segments, stacks);
            let s = Settings {
                min_quality: 0.0,
                ..settings_for_test(tol, tol, 0.05, false)
            };
            let out = run_for_test(&input, &Input::new(&input), s);
            assert!(
                out.mesh.triangles.len() < input.triangles.len() / 2,
                "{radius}: {} triangles left",
                out.mesh.triangles.len()
            );
            assert!(out.bound <= tol * (1.0 + 1e-6), "{radius}: {}", out.bound);
            for (v, &f) in out.seeds.vertex_face.iter().enumerate() {
                assert_ne!(f, NONE, "{radius}: vertex {v} on no triangle");
                let [a, b, c] = out.mesh.corners(f as usize).map(|x| x.as_dvec3());
                let q = input.positions[v].as_dvec3();
                let d = q.distance(closest_point_on_triangle(q, a, b, c).0);
                assert!(d <= out.bound + 1e-6, "{radius}: vertex {v} at {d}");
            }
        }
    }

    /// The consistency check's test accepts a correct bound of a point on a sliver's long edge
    /// (the case the `f32` kernel relative to the sliver's first corner put 3.8e-5 mm away, on
    /// the GT2 pulley) and rejects a bound below the exact distance.
    #[test]
    fn bound_holds_against_the_exact_distance() {
        let corners = [
            Vec3::new(-5.3439417, -2.9623232, 4.6153846),
            Vec3::new(-5.326376, -2.980884, 5.6923075),
            Vec3::new(-5.3439417, -2.9623232, 6.230769),
        ];
        let on_edge = Vec3::new(-5.3439417, -2.9623232, 5.1538463);
        assert!(bound_holds(0.0, on_edge, corners));
        // 1e-4 mm off the triangle in its plane, beyond the long edge (vertical, from the first
        // corner to the third), on the side away from the second corner.
        let [a, b, _] = corners;
        let away = Vec3::new(a.x - b.x, a.y - b.y, 0.0).normalize();
        let d = 1e-4f32;
        let off = on_edge + away * d;
        assert!(!bound_holds((0.5 * d).powi(2), off, corners));
        assert!(bound_holds((1.01 * d).powi(2), off, corners));
    }

    /// Frozen vertices (a region an earlier pass could not keep free of intersections) are
    /// neither removed nor moved, while the rest of the mesh is reduced: fails if the loop's
    /// per-vertex state loses the mask.
    #[test]
    fn frozen_vertices_stay_where_they_are() {
        let input = uv_sphere(glam::Vec3::ZERO, 2.0, 64, 32);
        let frozen: Vec<bool> = input.positions.iter().map(|p| p.z > 0.5).collect();
        let s = settings_for_test(0.004, 0.003, 0.025, false);
        let out = run(&input, &Input::new(&input), s, &frozen, &NoProgress);
        let kept: std::collections::HashSet<[u32; 3]> = out
            .mesh
            .positions
            .iter()
            .map(|p| p.to_array().map(f32::to_bits))
            .collect();
        let mut n = 0;
        for (p, _) in input.positions.iter().zip(&frozen).filter(|x| *x.1) {
            assert!(kept.contains(&p.to_array().map(f32::to_bits)), "{p} moved");
            n += 1;
        }
        assert!(n > 100, "{n} frozen");
        let below = |m: &Mesh| m.positions.iter().filter(|p| p.z < 0.0).count();
        assert!(
            4 * below(&out.mesh) < 3 * below(&input),
            "{} of {} vertices below the frozen cap left",
            below(&out.mesh),
            below(&input)
        );
    }

    /// Both sampling modes keep their tracked bound within the budgets, and the exact measure
    /// of the result stays near them.
    #[test]
    fn tracked_bound_holds_in_both_modes() {
        let input = uv_sphere(glam::Vec3::ZERO, 2.0, 64, 32);
        for careful in [false, true] {
            let s = settings_for_test(0.004, 0.003, 0.025, careful);
            let side = Input::new(&input);
            let out = run_for_test(&input, &side, s);
            assert!(out.collapses > 0);
            let h = crate::hausdorff(&out.mesh, &input, 0.01);
            assert!(h.b_to_a <= 0.005 && h.a_to_b <= 0.005, "{careful}: {h:?}");
        }
    }
}

//! The stage's final measure, seeded by the collapse loop.
//!
//! Same samples as [`hausdorff_with`](crate::hausdorff_with) (output: vertices plus a lattice
//! every `spacing`; input: vertices, edge midpoints, centroids), but each sample's distance is
//! first bounded by a greedy descent over the other mesh's triangles, starting where the
//! collapse loop tracked it (an input vertex's output triangle, an output vertex's input anchor)
//! or where a neighbouring sample of the same triangle ended (the previous one in a lattice row,
//! the previous row's first for a row's first). A descent returns the distance to one triangle:
//! an upper bound of the distance to the surface, and almost always the distance itself. The
//! largest distance is then made exact: the samples whose bound is above [`EXACT_ABOVE`] of the
//! tolerance are taken in decreasing order of their bounds and measured by an exact BVH search
//! until the next bound is no larger than the largest exact distance found (no remaining sample
//! can exceed it). The maximum is the largest exact distance found, never a bound: when a bound
//! left unsearched is above it (every exact distance below that share of the tolerance, and
//! descents stopped early above them), the direction's RMS samples are bounded again by
//! descents to a local minimum, in `f64`, and the largest of those searched ([`Target::refine`]).
//! So each direction's maximum is the exact maximum over the samples, up to [`SLACK`] and
//! `f32` roundings (before session 20 it was an upper bound below that share: 0.00417 mm for
//! a true 5e-15 on the 12-triangle cube over its 1 mm remesh, docs/decimate.md). The input's BVH is built
//! for those searches only when they are many: a few are answered by a BVH of just the input
//! triangles within their reach ([`near_balls`]), which gives the same distances.
//!
//! The RMS is that of the bounds of the *RMS samples*: the vertices of both meshes and the
//! output's centroids. Their descents
//! stop at the first triangle within [`STOP_WITHIN`] of the tolerance or at a local minimum of
//! the distance (almost always the nearest triangle), so the RMS is never below theirs. The
//! interior lattice (about three quarters of the samples) enters only the maximum. It is measured
//! after the vertices and centroids of its direction, whose exact maximum `M` is then known:
//! each row (its points lie evenly on one segment) is first marched across the target from its
//! first point ([`Surface::march_noting`]), and a row certified within `M` needs
//! none of its other points measured; otherwise its descents stop at the first triangle within
//! that distance, since no nearer triangle could change the maximum, and one that ends in a
//! local minimum above it goes on around corners ([`Target::escape`]). A candidate never stopped
//! early, so it is a descent's local minimum either way. The input's centroids and edge
//! midpoints likewise enter only the maximum, after the input vertices' exact maximum `M`: an
//! input triangle whose three corners were bounded by one output triangle is within the
//! largest of their distances to it (convexity), and needs no search when that is within
//! `M`; so is an edge midpoint whose two ends were bounded by one output triangle.
//!
//! The tracking only decides where the searches start: a wrong seed makes a descent longer or
//! its bound larger, never smaller than the truth.

use glam::DVec3;
use rayon::prelude::*;
use solidtex_mesh::Mesh;
use solidtex_mesh::bvh::TriangleBvh;

use crate::Verifier;
use crate::collapse::Input;
use crate::lazy_bvh::LazyBvh;
use crate::surface::{KERNEL_ERROR, Surface};
use crate::table::NONE;
use solidtex_mesh::hausdorff::{HausdorffReport, Partial, for_each_placed_lattice_row, report};
use solidtex_mesh::triangle::closest_point_on_triangle;

/// Share of the tolerance above which a descent's distance is replaced by the exact one.
pub(crate) const EXACT_ABOVE: f64 = 0.5;
/// Share of the tolerance within which a descent stops at the first triangle that near.
const STOP_WITHIN: f64 = 0.1;
/// Share of the tolerance within which a bound counts as no larger than an exact distance:
/// the reported maxima are exact up to this (and the `f32` roundings of the sample points and
/// of the exact searches' distances), far below any tolerance, and bounds that differ from
/// the exact distance by `f64` rounding alone (1e-15 mm on a flat output) need no search.
const SLACK: f64 = 1e-9;
/// A refined direction searches first among this many of its largest bounds.
const REFINE_TOP: usize = 256;

/// Where the searches of the measure start, from the collapse loop's tracking.
#[derive(Debug, Clone)]
pub(crate) struct Seeds {
    /// Output triangle each input vertex was tracked on (`NONE` for unreferenced vertices).
    pub vertex_face: Vec<u32>,
    /// An input triangle near each output vertex.
    pub vertex_anchor: Vec<u32>,
    /// An input triangle near each output triangle.
    pub face_anchor: Vec<u32>,
    /// Edge twins of the output (`3·t + k`, `NONE` on boundaries).
    pub opp: Vec<u32>,
}

/// A target's BVH for the exact searches: built already (the output's), or built on first use
/// (the input's: most runs search nothing exactly in that direction).
#[derive(Clone, Copy)]
enum Exact<'a> {
    Built(&'a TriangleBvh),
    Lazy(&'a LazyBvh<'a>),
}

impl Exact<'_> {
    fn get(&self) -> &TriangleBvh {
        match *self {
            Exact::Built(b) => b,
            Exact::Lazy(l) => l.get(),
        }
    }
}

/// One side of the measure: a surface to descend on and its BVH for the exact searches.
struct Target<'a> {
    /// The target mesh (of `surface`).
    mesh: &'a Mesh,
    surface: &'a Surface,
    bvh: Exact<'a>,
    exact_above: f64,
    /// A descent of an RMS sample stops at the first triangle this near (squared), or else at
    /// a local minimum of the distance.
    stop2: f64,
    /// A descent stuck farther than this (squared; the tolerance) goes on around corners.
    far2: f64,
    /// Bounds within this of the largest exact distance need no search ([`SLACK`] of the
    /// tolerance).
    slack: f64,
    /// How far the `f32` kernels may fall below the truth on the surface's longest edge `S`:
    /// `KERNEL_ERROR · ε · S` ([`kernel_slack`]; the share of the distance itself is added per
    /// march, [`Target::march_margin`]).
    kernel: f64,
}

/// [`Target::kernel`] for `surface`.
fn kernel_slack(surface: &Surface) -> f64 {
    KERNEL_ERROR * f32::EPSILON as f64 * surface.max_edge()
}

/// A sample whose bound may be the largest distance: bound, position, whether it enters the
/// RMS (then it does so in [`Target::maximum`], at its exact distance if it is searched).
type Candidate = (f32, glam::Vec3, bool);

/// How the samples of one pass are bounded.
#[derive(Clone, Copy)]
struct Pass {
    /// The samples enter the RMS.
    rms: bool,
    /// The largest bounds below `above` are kept for the maximum ([`Bounds::near`]).
    near: bool,
    /// A descent stops at the first triangle this near (squared).
    stop2: f64,
    /// Samples whose bound is above this are candidates for the maximum.
    above: f64,
}

/// Bounds of one direction's samples: their statistics and the candidates for the maximum.
#[derive(Default)]
struct Bounds {
    partial: Partial,
    /// Largest bound of the samples that are neither candidates nor kept in `near`.
    below: f64,
    candidates: Vec<Candidate>,
    /// A pass that keeps them ([`Pass::near`]): the largest bounds of its other samples (at
    /// most `2 × REFINE_TOP`, the largest `REFINE_TOP` after each compaction, the rest going
    /// to `below`). Searched with the candidates, they settle a maximum below the candidates'
    /// limit but above the descents' early stops without measuring the samples again (the
    /// reference job at 35 %: 0.003 mm at a tolerance of 0.01 mm).
    near: Vec<(f64, glam::Vec3)>,
    /// Bounds up to this go straight to `below` (the smallest of `near` at its last
    /// compaction).
    near_floor: f64,
}

impl Bounds {
    fn merge(mut self, mut o: Bounds) -> Bounds {
        self.partial = self.partial.merge(o.partial);
        self.below = self.below.max(o.below);
        self.candidates.append(&mut o.candidates);
        self.near.append(&mut o.near);
        self.near_floor = self.near_floor.max(o.near_floor);
        if self.near.len() >= 2 * REFINE_TOP {
            self.compact_near();
        }
        self
    }

    /// Keeps the bound `d` of the sample at `p` in `near`, or in `below` if it is no larger
    /// than the kept ones (as `raised`, `d` plus the kernels' error when `d` is theirs).
    fn keep_near(&mut self, d: f64, raised: f64, p: DVec3) {
        if d <= self.near_floor {
            self.below = self.below.max(raised);
            return;
        }
        self.near.push((d, p.as_vec3()));
        if self.near.len() >= 2 * REFINE_TOP {
            self.compact_near();
        }
    }

    /// Keeps the `REFINE_TOP` largest of `near`, the others' largest in `below`.
    fn compact_near(&mut self) {
        if self.near.len() <= REFINE_TOP {
            return;
        }
        self.near
            .select_nth_unstable_by(REFINE_TOP - 1, |x, y| y.0.total_cmp(&x.0));
        self.near_floor = self.near[REFINE_TOP - 1].0;
        let dropped = self.near[REFINE_TOP..]
            .iter()
            .map(|x| x.0)
            .fold(0.0, f64::max);
        self.below = self.below.max(dropped);
        self.near.truncate(REFINE_TOP);
    }
}

impl Target<'_> {
    /// How far below the truth a march's bound may be, for a segment between `f32` points of
    /// coordinates at most `x` in magnitude marched within `limit`: the lattice points on it
    /// are the `f64` points rounded to `f32` (the segment's ends too), under `2·ε·x` off it, and each
    /// distance the march takes is the `f32` kernels' ([`KERNEL_ERROR`]`·ε·(S + d)`, `d` within
    /// `limit`). A march within `limit − margin` whose bound is raised by the margin is a
    /// certificate of every lattice point on the segment, whatever the rounding (until session
    /// 25 the marches were trusted to the kernel's ~1e-7 of a triangle's size).
    fn march_margin(&self, limit: f64, x: f64) -> f64 {
        let eps = f32::EPSILON as f64;
        2.0 * eps * x + KERNEL_ERROR * eps * limit + self.kernel
    }

    /// The pass of the RMS samples: descents stop within `STOP_WITHIN` of the tolerance.
    fn fine(&self) -> Pass {
        Pass {
            rms: true,
            near: true,
            stop2: self.stop2,
            above: self.exact_above,
        }
    }

    /// The pass of samples that enter only the maximum, once `known` (the exact largest
    /// distance of the direction's other samples) is known: a descent stops at the first
    /// triangle within `known`, since no nearer triangle could change the maximum, and only
    /// bounds above it are candidates. Not the larger of `known` and `EXACT_ABOVE` of the
    /// tolerance, as before session 20: a bound between the two then entered the maximum, which
    /// was no longer exact (the 12-triangle cube over its 1 mm remesh reported 0.00417 mm out →
    /// in at a tolerance of 0.01 mm for a true 5e-15).
    fn coarse(&self, known: f64) -> Pass {
        Pass {
            rms: false,
            near: false,
            stop2: known * known,
            above: known,
        }
    }

    /// Upper bound of the distance from `p` to the target, searched from triangle `seed`, and
    /// the triangle where the next nearby sample should start; recorded in `acc`.
    fn bound(&self, seed: u32, p: DVec3, pass: Pass, acc: &mut Bounds) -> u32 {
        let (d, t) = self.distance(seed, p, pass);
        self.record(d, t, p, pass, acc);
        t
    }

    /// Bounds the samples of a lattice `row` (evenly spaced points on one segment) in `acc`,
    /// starting from triangle `seed`; returns the triangle of the row's first point.
    ///
    /// Past the first point, a row of at least [`MARCH_FROM`] more points is first marched
    /// across the target ([`Surface::march_noting`]): a certificate that the segment, and so
    /// every point of the row, is within the pass's `above`, which leaves the maximum
    /// unchanged. A shorter row, or one the march cannot certify, is sampled point by point,
    /// each descent starting where the previous one ended.
    fn bound_row(&self, seed: u32, row: &[glam::Vec3], pass: Pass, acc: &mut Bounds) -> u32 {
        let Some((&first, rest)) = row.split_first() else {
            return seed;
        };
        let p = first.as_dvec3();
        let (d, t) = self.distance(seed, p, pass);
        self.record(d, t, p, pass, acc);
        if let (Some(&last), false) = (rest.last(), pass.rms)
            && rest.len() >= MARCH_FROM
            && t != NONE
        {
            let limit = pass.stop2.sqrt();
            let x = first.abs().max(last.abs()).max_element() as f64;
            let margin = self.march_margin(limit, x);
            let lim = limit - margin;
            if lim > 0.0
                && d <= lim
                && let Some((w2, _)) =
                    self.surface
                        .march_noting(t, d * d, p, last.as_dvec3(), lim * lim, 0.0)
            {
                let w = w2.sqrt() + margin;
                acc.partial = acc.partial.add_many_to_max(rest.len() as u64, w);
                acc.below = acc.below.max(w);
                return t;
            }
        }
        let mut at = t;
        for &q in rest {
            at = self.bound(at, q.as_dvec3(), pass, acc);
        }
        t
    }

    /// Upper bound of the distance from `p` to the target, searched from triangle `seed` (an
    /// exact search without one), and the triangle it ends on.
    fn distance(&self, seed: u32, p: DVec3, pass: Pass) -> (f64, u32) {
        if seed == NONE {
            return self.exact(p, f32::INFINITY);
        }
        let (t, d2) = self.surface.locate(seed, p, pass.stop2, self.far2);
        (d2.sqrt(), t)
    }

    /// Records the bound `d` of the sample at `p`, its distance to triangle `t`, in `acc`.
    ///
    /// A bound above the pass's limit (or kept in [`Bounds::near`]) is first recomputed in
    /// `f64` ([`Target::dist64`]): the
    /// descents' `f32` kernel strays by about 1e-7 of a triangle's size, far more than the
    /// [`SLACK`] within which the maximum is exact, and a sample only that far above the
    /// limit would otherwise be searched exactly for nothing (every lattice point of a flat
    /// output whose exact maximum is 0). A bound of a sample of a coarse pass still above the
    /// limit then goes on around corners ([`Target::escape`]) before it becomes a candidate.
    fn record(&self, mut d: f64, t: u32, p: DVec3, pass: Pass, acc: &mut Bounds) {
        // A bound from the `f32` kernels may lie below the truth by `f32_error`: within that of
        // the limit it is recomputed in `f64` too, and one left as it is enters `below` raised
        // by it, so the maximum stays exact (until session 26 a sample up to `f32_error` above
        // the limit could be taken as within it).
        let mut raised = d;
        if t != NONE {
            let error = self.rigour(d, self.f32_error(d));
            if d + error > pass.above || pass.near && d > acc.near_floor {
                // The `f64` distance alone: the kernel's may be the smaller by its error.
                d = self.dist64(t, p);
                raised = d;
            } else {
                raised = d + error;
            }
        }
        if !pass.rms && d > pass.above + self.slack && t != NONE {
            d = d.min(self.escape(t, p, pass));
            raised = d;
        }
        if d > pass.above + self.slack {
            acc.partial = acc.partial.add_to_max(d);
            acc.candidates.push((d as f32, p.as_vec3(), pass.rms));
        } else {
            acc.partial = if pass.rms {
                acc.partial.add_sample(d)
            } else {
                acc.partial.add_to_max(d)
            };
            if pass.near {
                acc.keep_near(d, raised, p);
            } else {
                acc.below = acc.below.max(raised);
            }
        }
    }

    /// Bound of the distance from `p` to the target by a descent from triangle `t` (where a
    /// descent of a sample of the coarse `pass` ended above the pass's limit) that goes on
    /// around corners while it stays above that limit: [`Surface::locate`] steps around
    /// corners only beyond the tolerance, and below it a descent seeded across a crease or
    /// beside a vertex may end in a local minimum. Such a sample would be searched exactly
    /// with the BVH; a triangle within the limit certifies it instead, since it cannot raise
    /// the maximum. On the bench's 0.05 mm cube to 35 % (session 21) 3 279 of the output
    /// lattice's 6 958 candidates were such, bounded above half the tolerance for true
    /// distances of at most 0.00304 mm, and every one was searched: they took the input's
    /// whole BVH (1.08 G instructions to build) and 0.93 G of searches. The distance to one
    /// triangle (infinite if the descent found none nearer): an upper bound, like every bound
    /// here.
    fn escape(&self, t: u32, p: DVec3, pass: Pass) -> f64 {
        let (u, _) = self.surface.locate(t, p, pass.stop2, pass.stop2);
        if u == t {
            f64::INFINITY
        } else {
            self.dist64(u, p)
        }
    }

    /// A BVH over just the target triangles that may lie within [`search_limit`] of a
    /// candidate (a superset: [`near_balls`]), when that is a small share of the target: it
    /// answers those searches as the whole target's would (every triangle within the limit is
    /// in it), and costs a scan of the triangles' boxes instead of a BVH of them all (on the
    /// bench's 0.05 mm cube to 35 %, a few thousand candidates against 1.92 M input triangles).
    /// `None` when most of the target would be in it: the whole BVH then.
    fn local_bvh(&self, candidates: &[Candidate]) -> Option<TriangleBvh> {
        if candidates.len() > self.mesh.triangles.len() / LOCAL_SHARE {
            return None;
        }
        let balls: Vec<(glam::Vec3, f32)> = candidates
            .iter()
            .map(|c| (c.1, search_limit(c.0)))
            .collect();
        let near = near_balls(self.mesh, &balls)?;
        (near.len() <= self.mesh.triangles.len() / LOCAL_SHARE)
            .then(|| TriangleBvh::build_subset(self.mesh, &near))
    }

    /// Distance from `p` to the nearest of triangle `t` of the target and its edge
    /// neighbours, in `f64` from the mesh's corners. The neighbours too: the `f32` kernel
    /// cannot tell apart the triangles on either side of an edge that `p` lies on (within
    /// about 1e-7 of their size), and the one a descent ended on may have `p` 1e-8 mm outside
    /// it in `f64` (every lattice point of an output lying on its input, measured).
    fn dist64(&self, t: u32, p: DVec3) -> f64 {
        self.nearest64(t, p).0
    }

    /// [`Target::dist64`] and the triangle it is the distance to: the distance *to that
    /// triangle*, which the convexity shortcuts of [`input_to_output`] and the edges' marches
    /// (started from it) need. Until session 26 a refined sample kept the triangle its descent
    /// ended on with the smaller distance of a neighbour.
    fn nearest64(&self, t: u32, p: DVec3) -> (f64, u32) {
        let d = |t: u32| {
            let [a, b, c] = self.mesh.corners(t as usize).map(|x| x.as_dvec3());
            (closest_point_on_triangle(p, a, b, c).0 - p).length()
        };
        self.surface
            .neighbours(t)
            .into_iter()
            .filter(|&n| n != NONE)
            .fold((d(t), t), |m, n| {
                let dn = d(n);
                if dn < m.0 { (dn, n) } else { m }
            })
    }

    /// How far below the true distance to its triangle a distance `d` from the `f32` kernels
    /// (a descent's, a march's start, a BVH search's) may be: [`KERNEL_ERROR`]`·ε·(S + d)`.
    fn f32_error(&self, d: f64) -> f64 {
        KERNEL_ERROR * f32::EPSILON as f64 * d + self.kernel
    }

    /// The `error` of a bound `d` where it is taken into account: from [`EXACT_ABOVE`] of the
    /// tolerance up (within `error` of it), where the maximum is certified, so that no sample
    /// there can lie above the reported maximum or the tolerance unseen. Below it the maximum
    /// is exact up to the kernels' error (1e-7 mm at 0.1 mm edges), as before session 26: with
    /// the error everywhere an output lying on its input (maximum ≈ 0, every bound within
    /// 1e-7 of it) had every sample recomputed and refined, its measure 5× slower (review26).
    fn rigour(&self, d: f64, error: f64) -> f64 {
        if d + error > self.exact_above {
            error
        } else {
            0.0
        }
    }

    /// A descent from `seed` to a locally nearest triangle (never stopping early), and the
    /// distance to it in `f64`: an upper bound of the distance to the target, almost always
    /// the distance itself (an exact search without a seed).
    fn local(&self, seed: u32, p: DVec3) -> (f64, u32) {
        if seed == NONE {
            return self.exact(p, f32::INFINITY);
        }
        let (t, _) = self.surface.locate(seed, p, 0.0, self.far2);
        self.nearest64(t, p)
    }

    /// The RMS samples of one direction again, when their maximum from the fine pass is not
    /// exact (a bound stopped early, within `STOP_WITHIN` of the tolerance, lies above every
    /// exact distance found): each sample's distance from a descent to a local minimum
    /// ([`Target::local`]), then exact searches of the largest, first among the
    /// [`REFINE_TOP`] largest bounds and, should those not settle it (a descent stuck far
    /// above the truth), among every bound above the largest exact distance found. `samples`
    /// gives each sample's seed and point. Returns their statistics (the maximum exact, the
    /// RMS of these tighter bounds) and each sample's bound and triangle.
    fn refine(&self, samples: &[(u32, DVec3)]) -> (Partial, Vec<(f64, u32)>) {
        let located: Vec<(f64, u32)> = samples
            .par_iter()
            .map(|&(seed, p)| self.local(seed, p))
            .collect();
        let mut ds: Vec<f64> = located.iter().map(|l| l.0).collect();
        let k = REFINE_TOP.min(ds.len());
        let mut above = 0.0;
        if k > 0 && k < ds.len() {
            let (_, kth, _) = ds.select_nth_unstable_by(k, |x, y| y.total_cmp(x));
            above = *kth;
        }
        let mut known = 0.0;
        loop {
            let pass = Pass {
                rms: true,
                near: false,
                stop2: 0.0,
                above: above.max(known),
            };
            let b = located
                .par_iter()
                .zip(samples)
                .fold(Bounds::default, |mut acc, (&(d, _), &(_, p))| {
                    self.record(d, NONE, p, pass, &mut acc);
                    acc
                })
                .reduce(Bounds::default, Bounds::merge);
            let (partial, unsearched) = self.maximum(b, known);
            if unsearched <= partial.max() + self.slack || pass.above <= known {
                return (partial, located);
            }
            // Every bound above the largest exact distance is a candidate now: this ends.
            known = partial.max();
            above = 0.0;
        }
    }

    /// Exact distance from `p` to the target by a BVH search within `limit` (or unbounded if
    /// nothing is that near), and the triangle it lies on. The search's `f32` distance picks
    /// the triangle; the distance is [`Target::nearest64`]'s from it, an upper bound of the
    /// truth within [`Target::f32_error`] of it (the search's own distance may be below the
    /// truth by as much, and a maximum of such distances below the true maximum).
    fn exact(&self, p: DVec3, limit: f32) -> (f64, u32) {
        let q = p.as_vec3();
        let bvh = self.bvh.get();
        bvh.closest_point_within(q, limit)
            .or_else(|| bvh.closest_point(q))
            .map_or((f64::INFINITY, NONE), |c| self.nearest64(c.triangle, p))
    }

    /// The largest distance of a direction: exact searches of the candidates in decreasing
    /// order of their bounds, until the next bound cannot exceed the largest distance found.
    /// The candidates that enter the RMS do so with their exact distance where searched, and
    /// with their bound otherwise (then at most the maximum): a descent stuck in a far local
    /// minimum (thin walls, gear teeth) would otherwise put a bound far above every real
    /// distance into the RMS (0.17 mm against a maximum of 0.0084 mm on the shared vase).
    ///
    /// `known` is an exact distance of a sample of the direction (or 0). Returns the statistics
    /// with the largest exact distance found (at least `known`) as their maximum, and the
    /// largest bound of the samples not searched: when that is within [`SLACK`] of the
    /// maximum, the maximum is the exact one over all the samples (up to that and the `f32`
    /// roundings). Before session 20 the maximum started at the largest bound of the
    /// non-candidates, which made it an upper bound whenever those were above every exact
    /// distance.
    fn maximum(&self, mut b: Bounds, known: f64) -> (Partial, f64) {
        b.compact_near();
        let near = std::mem::take(&mut b.near);
        // The candidates first, as before session 20: those whose bounds are below the largest
        // bounds kept (almost always exact distances) wait, so that a local BVH is sized for
        // the others only.
        let guess = near.iter().map(|x| x.0).fold(b.below, f64::max);
        let mut max = known;
        let mut rest = self.search(&mut b.candidates, &mut max, guess, &mut b.partial);
        // Then whatever may still exceed the largest exact distance, the kept bounds (already
        // in the RMS) included.
        rest.extend(near.into_iter().map(|(d, p)| (d as f32, p, false)));
        let left = self.search(&mut rest, &mut max, 0.0, &mut b.partial);
        for &(d, _, _) in left.iter().filter(|c| c.2) {
            b.partial = b.partial.add_to_rms(d as f64);
        }
        let unsearched = left.iter().map(|c| c.0 as f64).fold(b.below, f64::max);
        (b.partial.with_max(max), unsearched)
    }

    /// Exact searches of the `candidates` whose bound may exceed the larger of `max` and
    /// `floor`, in decreasing order of their bounds, raising `max` to each distance found (and
    /// entering it in the RMS for the RMS samples); returns the candidates not searched, whose
    /// RMS is not yet counted.
    fn search(
        &self,
        candidates: &mut Vec<Candidate>,
        max: &mut f64,
        floor: f64,
        partial: &mut Partial,
    ) -> Vec<Candidate> {
        candidates.par_sort_unstable_by(|x, y| y.0.total_cmp(&x.0).then(x.1.x.total_cmp(&y.1.x)));
        // `d` is the f64 bound rounded to f32: allow for the rounding.
        let slack = self.slack;
        let may_search = |d: f32, max: f64| d as f64 * (1.0 + 1e-6) > max.max(floor) + slack;
        let n = candidates.partition_point(|c| may_search(c.0, *max));
        let local = match self.bvh {
            Exact::Lazy(_) if n > 0 => self.local_bvh(&candidates[..n]),
            _ => None,
        };
        let mut searched = 0;
        for &(d, p, rms) in candidates.iter() {
            if !may_search(d, *max) {
                break;
            }
            let limit = search_limit(d);
            let exact = match &local {
                Some(bvh) => bvh.closest_point_within(p, limit).map_or_else(
                    || self.exact(p.as_dvec3(), limit).0,
                    |c| self.nearest64(c.triangle, p.as_dvec3()).0,
                ),
                None => self.exact(p.as_dvec3(), limit).0,
            };
            *max = max.max(exact);
            if rms {
                *partial = partial.add_to_rms(exact);
            }
            searched += 1;
        }
        candidates.split_off(searched)
    }
}

/// A lattice row is marched only when at least this many points follow its first. A single
/// one is bounded by its own descent from the first point's triangle: mostly one distance,
/// which costs less than the march's exit test and end distance. A third of the rows past
/// their first point are such on the bench cube at 0.05 mm to 35 % (three or four lattice
/// steps a side on 77 % of its output triangles).
const MARCH_FROM: usize = 2;

/// A local BVH for the exact searches serves at most this share (`1 / LOCAL_SHARE`) of the
/// target's triangles, from as many candidates at most.
const LOCAL_SHARE: usize = 16;

/// Radius of a candidate's exact search from its bound `d` (rounded to `f32`): a little above
/// it, so that the triangle of the bound is always found.
fn search_limit(d: f32) -> f32 {
    d * (1.0 + 1e-5) + 1e-6
}

/// The triangles of `mesh` that may lie within some ball `(centre, radius)`: a superset of
/// those within a ball's radius of its centre, by one scan of the triangles against a bitmap
/// of the cells of a uniform grid that the balls' boxes meet, each box grown by one cell
/// downwards on every axis (for the one-cell test below). A triangle with a point in a
/// ball meets that ball's box there, in a cell both boxes meet. Cells are about a triangle
/// across, so that a triangle's box meets few of them. `None` for no balls, or balls so large
/// that marking their cells would cost more than the whole BVH.
fn near_balls(mesh: &Mesh, balls: &[(glam::Vec3, f32)]) -> Option<Vec<u32>> {
    use glam::{IVec3, Vec3};
    let (lo, hi) = balls
        .iter()
        .fold((Vec3::INFINITY, Vec3::NEG_INFINITY), |(lo, hi), &(p, r)| {
            (lo.min(p - r), hi.max(p + r))
        });
    if !(lo.is_finite() && hi.is_finite()) {
        return None;
    }
    let step = (mesh.triangles.len() / 1024).max(1);
    let (sum, n) = (0..mesh.triangles.len())
        .step_by(step)
        .map(|t| {
            let [a, b, c] = mesh.corners(t);
            (a.max(b).max(c) - a.min(b).min(c)).max_element()
        })
        .fold((0.0f32, 0u32), |(s, n), e| (s + e, n + 1));
    let mut h = (sum / n.max(1) as f32).max(1e-6);
    let dims = loop {
        let d = ((hi - lo) / h).as_ivec3() + IVec3::ONE;
        if (d.x as u64) * (d.y as u64) * (d.z as u64) <= 1 << 24 {
            break d;
        }
        h *= 2.0;
    };
    // Monotonic in each coordinate (truncation, then clamping): a point of a box lies in a
    // cell between those of the box's corners.
    let inv = 1.0 / h;
    let cell = |p: Vec3| ((p - lo) * inv).as_ivec3().clamp(IVec3::ZERO, dims - 1);
    let (dy, dz) = (dims.y as usize, dims.z as usize);
    let index = |x: i32, y: i32, z: i32| (x as usize * dy + y as usize) * dz + z as usize;
    let mut marked = vec![0u64; (dims.x * dims.y * dims.z) as usize / 64 + 1];
    let mut budget = mesh.triangles.len() as i64;
    // Each ball's box is marked with one more cell below it on every axis: a triangle whose
    // box spans at most two cells a side (nearly all, cells being about a triangle across)
    // and meets a ball's box there has its lowest cell among these, so that one cell decides
    // it (the scan cost about 370 instructions a triangle with every cell of its box tested).
    for &(p, r) in balls {
        let (a, b) = ((cell(p - r) - IVec3::ONE).max(IVec3::ZERO), cell(p + r));
        let d = b - a + IVec3::ONE;
        budget -= d.x as i64 * d.y as i64 * d.z as i64;
        if budget < 0 {
            return None;
        }
        for x in a.x..=b.x {
            for y in a.y..=b.y {
                for z in a.z..=b.z {
                    let i = index(x, y, z);
                    marked[i / 64] |= 1 << (i % 64);
                }
            }
        }
    }
    let near = (0..mesh.triangles.len() as u32)
        .into_par_iter()
        .filter(|&t| {
            let [a, b, c] = mesh.corners(t as usize);
            let (min, max) = (a.min(b).min(c), a.max(b).max(c));
            if min.cmpgt(hi).any() || max.cmplt(lo).any() {
                return false;
            }
            let (c0, c1) = (cell(min), cell(max));
            // A point of both boxes lies in a cell `m` with `c0 ≤ m ≤ c1` and `a ≤ m ≤ b` (the
            // ball's cells): with `c1 ≤ c0 + 1`, `a − 1 ≤ c0 ≤ b`, a marked cell.
            if (c1 - c0).cmple(IVec3::ONE).all() {
                let i = index(c0.x, c0.y, c0.z);
                return marked[i / 64] >> (i % 64) & 1 != 0;
            }
            for x in c0.x..=c1.x {
                for y in c0.y..=c1.y {
                    for z in c0.z..=c1.z {
                        let i = index(x, y, z);
                        if marked[i / 64] >> (i % 64) & 1 != 0 {
                            return true;
                        }
                    }
                }
            }
            false
        })
        .collect();
    Some(near)
}

/// Measures `out` (with its BVH and seeds) against the input, both directions.
pub(crate) fn measure_seeded(
    out: &Mesh,
    out_bvh: &TriangleBvh,
    seeds: &Seeds,
    verifier: &Verifier,
    input_side: &Input,
) -> HausdorffReport {
    let Verifier {
        input,
        input_bvh,
        spacing,
        tol,
    } = *verifier;
    let out_surface = Surface::new(out, &seeds.opp);
    let exact_above = EXACT_ABOVE * tol;
    // An unseeded output sample starts with an exact search, inside the parallel passes: the
    // input's BVH is then built before them, never first from a task (`lazy_bvh`).
    if seeds.vertex_anchor.contains(&NONE) || seeds.face_anchor.contains(&NONE) {
        input_bvh.get();
    }
    // Both sides' kernel errors: the output → input direction's marches and every bound of
    // either direction left without an `f64` recomputation are raised by them.
    let kernel_in = kernel_slack(&input_side.surface);
    let kernel_out = kernel_slack(&out_surface);
    let to_input = Target {
        mesh: input,
        surface: &input_side.surface,
        bvh: Exact::Lazy(input_bvh),
        exact_above,
        stop2: (STOP_WITHIN * tol).powi(2),
        far2: tol * tol,
        slack: SLACK * tol,
        kernel: kernel_in,
    };
    let to_output = Target {
        mesh: out,
        surface: &out_surface,
        bvh: Exact::Built(out_bvh),
        exact_above,
        stop2: (STOP_WITHIN * tol).powi(2),
        far2: tol * tol,
        slack: SLACK * tol,
        kernel: kernel_out,
    };
    let (ab, ba) = rayon::join(
        || output_to_input(out, seeds, spacing, &to_input),
        || input_to_output(input, input_side, seeds, &to_output),
    );
    let mut r = report(ab, ba);
    // The RMS of bounds may exceed the exact maximum when both are far below the tolerance
    // (descents stopped early within 0.1 × tol on a flat output whose maximum is 1e-15): the
    // maximum bounds the exact RMS as well, and is then the tighter bound.
    r.rms = r.rms.min(r.max);
    r
}

/// Output vertices and a lattice on every output triangle, against the input: first the
/// vertices and centroids (the RMS samples), whose exact maximum then lets the lattice's
/// descents stop early.
fn output_to_input(out: &Mesh, seeds: &Seeds, spacing: f32, to: &Target) -> Partial {
    let fine = to.fine();
    let point = |v: usize| out.positions[v].as_dvec3();
    // Each vertex's bound and the input triangle it is the distance to (where the marches of
    // the edges from it start).
    let mut at_vertex: Vec<(f64, u32)> = (0..out.positions.len())
        .into_par_iter()
        .map(|v| to.distance(seeds.vertex_anchor[v], point(v), fine))
        .collect();
    let verts = at_vertex
        .par_iter()
        .enumerate()
        .fold(Bounds::default, |mut acc, (v, &(d, t))| {
            to.record(d, t, point(v), fine, &mut acc);
            acc
        })
        .reduce(Bounds::default, Bounds::merge);
    let centre = |t: usize| {
        let [a, b, c] = out.corners(t).map(|p| p.as_dvec3());
        // The sample is the centroid rounded to `f32`, as `hausdorff_with` samples it (and
        // as the exact searches take it): the maximum is over the same points.
        ((a + b + c) / 3.0).as_vec3().as_dvec3()
    };
    let mut located: Vec<(f64, u32)> = (0..out.triangles.len())
        .into_par_iter()
        .map(|t| to.distance(seeds.face_anchor[t], centre(t), fine))
        .collect();
    let centroids = located
        .par_iter()
        .enumerate()
        .fold(Bounds::default, |mut acc, (t, &(d, c))| {
            to.record(d, c, centre(t), fine, &mut acc);
            acc
        })
        .reduce(Bounds::default, Bounds::merge);
    let (mut first, unsearched) = to.maximum(verts.merge(centroids), 0.0);
    if unsearched > first.max() + to.slack {
        let samples: Vec<(u32, DVec3)> = (0..out.positions.len())
            .map(|v| (seeds.vertex_anchor[v], out.positions[v].as_dvec3()))
            .chain((0..out.triangles.len()).map(|t| (located[t].1, centre(t))))
            .collect();
        let (refined, mut l) = to.refine(&samples);
        first = refined;
        located = l.split_off(out.positions.len());
        at_vertex = l;
    }
    let coarse = to.coarse(first.max());
    let edges = EdgeCertificates::new(out, seeds, &at_vertex, to, first.max());
    let lattice = (0..out.triangles.len())
        .into_par_iter()
        .fold(Bounds::default, |mut acc, t| {
            // Each row starts where the previous row's first sample ended, every other sample
            // where the previous one did: one lattice step away, so the descents are short.
            let mut row_seed = located[t].1;
            let h = 3 * t as u32;
            for_each_placed_lattice_row(out.corners(t), spacing, |r, i, row| {
                // Whether the edge from corner `r + k` to corner `r + k + 1` is certified.
                let on = |k: usize| edges.within(h + ((r + k) % 3) as u32);
                // Points on a certified edge are within the limit: only the others are bounded.
                // Row 0 lies on the edge from corner `r + 1`; a later row (two points at least)
                // starts on the edge from corner `r + 2` and ends on the one from corner `r`.
                let inner = if i == 0 {
                    if on(1) { &row[..0] } else { row }
                } else {
                    let start = usize::from(on(2));
                    let end = row.len() - usize::from(on(0));
                    &row[start..end.max(start)]
                };
                let skipped = row.len() - inner.len();
                if skipped > 0 {
                    acc.partial = acc.partial.add_many_to_max(skipped as u64, 0.0);
                }
                if !inner.is_empty() {
                    row_seed = to.bound_row(row_seed, inner, coarse, &mut acc);
                }
            });
            acc
        })
        .reduce(Bounds::default, Bounds::merge);
    first.merge(rest_maximum(to, lattice, first.max()))
}

/// Which edges of the output are within a distance limit of the input along their whole
/// length (up to the `f32` rounding of the lattice points on them), each edge marched once
/// ([`Surface::march_noting`]) from the input triangle its first end's descent ended on. The
/// lattice of [`for_each_placed_lattice_row`] puts about three quarters of its points on the
/// triangles' edges, and each edge's points twice, once from each triangle beside it: where the
/// edge is certified within the exact maximum `M` of the direction's vertices and centroids,
/// none of them can raise the maximum, and the rows' other points are bounded alone.
struct EdgeCertificates<'o> {
    /// Whether each half-edge's edge is certified, at the edge's representative (the half-edge
    /// itself when it has no twin, else the lower of the two).
    within: Vec<bool>,
    opp: &'o [u32],
}

impl<'o> EdgeCertificates<'o> {
    /// Marches the edges of `out` (twins in `seeds.opp`) on `to` from their first ends (each
    /// vertex's bound and triangle in `at_vertex`), certifying those within `limit`.
    fn new(
        out: &Mesh,
        seeds: &'o Seeds,
        at_vertex: &[(f64, u32)],
        to: &Target,
        limit: f64,
    ) -> Self {
        let opp = &seeds.opp[..];
        let within = (0..3 * out.triangles.len() as u32)
            .into_par_iter()
            .map(|h| {
                let o = opp[h as usize];
                if o != NONE && o < h {
                    return false; // the twin stands for the edge
                }
                let (t, k) = ((h / 3) as usize, (h % 3) as usize);
                let tri = out.triangles[t];
                let (a, b) = (
                    out.positions[tri[k] as usize],
                    out.positions[tri[(k + 1) % 3] as usize],
                );
                // The lattice points' rounding and the kernels' (`Target::march_margin`) are
                // kept free below the limit.
                let x = a.abs().max(b.abs()).max_element() as f64;
                let lim = limit - to.march_margin(limit, x);
                let (d, s) = at_vertex[tri[k] as usize];
                lim > 0.0
                    && s != NONE
                    && to
                        .surface
                        .march_noting(s, d * d, a.as_dvec3(), b.as_dvec3(), lim * lim, 0.0)
                        .is_some()
            })
            .collect();
        EdgeCertificates { within, opp }
    }

    /// Whether the edge of half-edge `h` is certified.
    fn within(&self, h: u32) -> bool {
        let o = self.opp[h as usize];
        self.within[if o != NONE && o < h { o } else { h } as usize]
    }
}

/// The exact maximum of the samples of a direction's coarse pass, given the exact maximum
/// `known` of its other samples (the pass's limit: every sample left out of the candidates,
/// certified by a march or a shortcut, is within it, which makes the result exact).
fn rest_maximum(to: &Target, b: Bounds, known: f64) -> Partial {
    let (partial, unsearched) = to.maximum(b, known);
    debug_assert!(
        unsearched <= partial.max() + to.slack,
        "a bound {unsearched} above the maximum {}",
        partial.max()
    );
    partial
}

/// Input vertices, edge midpoints (each edge once) and centroids, against the output.
fn input_to_output(input: &Mesh, side: &Input, seeds: &Seeds, to: &Target) -> Partial {
    let fine = to.fine();
    let point = |v: u32| input.positions[v as usize].as_dvec3();
    // Each referenced vertex's bound and the output triangle it is the distance to.
    let mut located: Vec<(f64, u32)> = (0..input.positions.len() as u32)
        .into_par_iter()
        .map(|v| match side.table.out[v as usize] {
            NONE => (f64::INFINITY, NONE),
            _ => to.distance(seeds.vertex_face[v as usize], point(v), fine),
        })
        .collect();
    let verts = located
        .par_iter()
        .enumerate()
        .filter(|(_, l)| l.1 != NONE)
        .fold(Bounds::default, |mut acc, (v, &(d, t))| {
            to.record(d, t, point(v as u32), fine, &mut acc);
            acc
        })
        .reduce(Bounds::default, Bounds::merge);
    let (mut first, unsearched) = to.maximum(verts, 0.0);
    if unsearched > first.max() + to.slack {
        let ids: Vec<u32> = (0..input.positions.len() as u32)
            .filter(|&v| located[v as usize].1 != NONE)
            .collect();
        let samples: Vec<(u32, DVec3)> = ids
            .iter()
            .map(|&v| (located[v as usize].1, point(v)))
            .collect();
        let (refined, l) = to.refine(&samples);
        first = refined;
        for (&v, &x) in ids.iter().zip(&l) {
            located[v as usize] = x;
        }
    }
    let coarse = to.coarse(first.max());
    // Where a triangle's three corners were bounded by the same output triangle, the distance
    // to that triangle is convex over it, so its centroid and edge midpoints are within the
    // largest of the three: no search needed when that is within the pass's limit.
    let faces = (0..input.triangles.len())
        .into_par_iter()
        .fold(Bounds::default, |mut acc, t| {
            let tri = input.triangles[t];
            let representative =
                |k: usize| side.surface.is_edge_representative(3 * t as u32 + k as u32);
            let [la, lb, lc] = tri.map(|v| located[v as usize]);
            // The corners' distances may be the `f32` kernels' (below the truth by their
            // error), and the samples are the centroid and midpoints rounded to `f32` (off the
            // triangle by `2·ε·x`): `march_margin` is both.
            let x = input
                .corners(t)
                .map(|p| p.abs().max_element())
                .into_iter()
                .fold(0.0, f32::max);
            let bound = la.0.max(lb.0).max(lc.0);
            let rounding = to.march_margin(coarse.above, x as f64);
            let margin = to.rigour(bound, rounding);
            if la.1 != NONE && lb.1 == la.1 && lc.1 == la.1 && bound + margin <= coarse.above {
                let count = 1 + (0..3).filter(|&k| representative(k)).count() as u64;
                acc.partial = acc.partial.add_many_to_max(count, bound);
                acc.below = acc.below.max(bound + margin);
                return acc;
            }
            let [a, b, c] = input.corners(t).map(|p| p.as_dvec3());
            // The centroid's search starts where a midpoint's ended (half as far from the
            // centroid as a corner), or else on a corner's triangle.
            let mut centre_seed = la.1;
            for (k, (p, q)) in [(a, b), (b, c), (c, a)].into_iter().enumerate() {
                if !representative(k) {
                    continue;
                }
                // Both ends bounded by one output triangle: the midpoint is within the larger
                // of the two (convexity along the edge).
                let (lp, lq) = (located[tri[k] as usize], located[tri[(k + 1) % 3] as usize]);
                let ends = lp.0.max(lq.0);
                let margin = to.rigour(ends, rounding);
                if lp.1 != NONE && lq.1 == lp.1 && ends + margin <= coarse.above {
                    acc.partial = acc.partial.add_to_max(ends);
                    acc.below = acc.below.max(ends + margin);
                    centre_seed = lp.1;
                } else {
                    let mid = ((p + q) * 0.5).as_vec3().as_dvec3();
                    centre_seed = to.bound(lp.1, mid, coarse, &mut acc);
                }
            }
            let centre = ((a + b + c) / 3.0).as_vec3().as_dvec3();
            to.bound(centre_seed, centre, coarse, &mut acc);
            acc
        })
        .reduce(Bounds::default, Bounds::merge);
    first.merge(rest_maximum(to, faces, first.max()))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::collapse::tests::{run_for_test, settings_for_test};
    use crate::hausdorff_with;
    use solidtex_mesh::primitives::uv_sphere;

    /// The measure's target on `mesh` with its BVH built, at tolerance `tol`.
    fn built_target<'a>(
        mesh: &'a Mesh,
        side: &'a Input,
        bvh: &'a TriangleBvh,
        tol: f64,
    ) -> Target<'a> {
        Target {
            mesh,
            surface: &side.surface,
            bvh: Exact::Built(bvh),
            exact_above: EXACT_ABOVE * tol,
            stop2: (STOP_WITHIN * tol).powi(2),
            far2: tol * tol,
            slack: SLACK * tol,
            kernel: kernel_slack(&side.surface),
        }
    }

    /// `f64` distance from `p` to triangle `t` of `mesh` alone.
    fn dist_to(mesh: &Mesh, t: u32, p: DVec3) -> f64 {
        let [a, b, c] = mesh.corners(t as usize).map(|x| x.as_dvec3());
        (closest_point_on_triangle(p, a, b, c).0 - p).length()
    }

    /// A refined sample's distance is to the triangle it names: the convexity shortcuts and
    /// the edges' marches start from that pair. Points on the edges of a plate 50 mm off the
    /// origin, where `f32` cannot tell the two sides of an edge apart: a version that kept the
    /// descent's triangle with a neighbour's smaller distance fails.
    #[test]
    fn refined_distances_are_to_their_own_triangle() {
        let mut m = solidtex_mesh::primitives::grid_plate(4.0, 40);
        for p in &mut m.positions {
            *p += glam::Vec3::new(50.0, -37.0, 23.0);
            p.z += 0.02 * (3.0 * p.x).sin() * (2.0 * p.y).cos();
        }
        let side = Input::new(&m);
        let bvh = TriangleBvh::build(&m);
        let to = built_target(&m, &side, &bvh, 0.01);
        let mut mismatched_before = 0;
        for t in 0..m.triangles.len() as u32 {
            let [a, b, _] = m.corners(t as usize).map(|x| x.as_dvec3());
            for s in [0.13, 0.5, 0.77] {
                let p = (a + (b - a) * s).as_vec3().as_dvec3() + DVec3::new(0.0, 0.0, 1e-9);
                let (d, u) = to.local(t, p);
                assert_eq!(d, dist_to(&m, u, p), "triangle {t}, {s}");
                let ring = to.dist64(u, p);
                assert_eq!(ring, d, "the named triangle is the ring's nearest");
                let (end, _) = to.surface.locate(t, p, 0.0, to.far2);
                if dist_to(&m, end, p) > d {
                    mismatched_before += 1;
                }
            }
        }
        // The case this guards against occurs here: a descent's end is not the nearest of its
        // ring for some of these points.
        assert!(mismatched_before > 0);
    }

    /// A bound from the `f32` kernels within their error of the limit is recomputed in `f64`
    /// where the maximum is certified (above half the tolerance): a sample whose kernel
    /// distance came out just below the limit (here: handed in lowered by half the error bound)
    /// while its true distance is above becomes a candidate, and one left alone there enters
    /// `below` raised by the error, so the maximum cannot miss it. Below half the tolerance
    /// bounds are taken as they are (exact up to the kernels' error).
    #[test]
    fn kernel_bounds_near_the_limit_are_recomputed() {
        let m = solidtex_mesh::primitives::grid_plate(4.0, 8);
        let side = Input::new(&m);
        let bvh = TriangleBvh::build(&m);
        let to = built_target(&m, &side, &bvh, 0.01);
        let t = 5;
        let centre = m.corners(t).iter().map(|x| x.as_dvec3()).sum::<DVec3>() / 3.0;
        let at = |h: f64| centre + DVec3::new(0.0, 0.0, h);
        let truth = 0.006;
        let pass = to.coarse(truth - 0.25 * to.f32_error(truth));
        let mut acc = Bounds::default();
        to.record(
            truth - 0.5 * to.f32_error(truth),
            t as u32,
            at(truth),
            pass,
            &mut acc,
        );
        assert_eq!(acc.candidates.len(), 1, "{:?}", acc.below);
        assert!((acc.candidates[0].0 as f64 - truth).abs() < 1e-9);
        // In the certified zone, not near the limit: in `below` with the error on top.
        let mut acc = Bounds::default();
        let high = 0.0055;
        to.record(high, t as u32, at(high), to.coarse(0.009), &mut acc);
        assert!(acc.candidates.is_empty());
        assert_eq!(acc.below, high + to.f32_error(high));
        // Below half the tolerance: as it is.
        let mut acc = Bounds::default();
        let low = 0.003;
        to.record(low, t as u32, at(low), to.coarse(0.0031), &mut acc);
        assert!(acc.candidates.is_empty());
        assert_eq!(acc.below, low);
    }

    /// The seeded measure gives the exact measure's maxima, whatever the seeds: the loop's own,
    /// or all pointing at one far triangle (longer descents, more exact searches).
    #[test]
    fn seeded_maxima_equal_the_exact_measure() {
        let input = uv_sphere(glam::Vec3::ZERO, 2.0, 96, 48);
        let tol = 0.004;
        let s = settings_for_test(0.85 * tol, 0.85 * tol, 5.0 * tol, false);
        let side = Input::new(&input);
        let out = run_for_test(&input, &side, s);
        assert!(out.mesh.triangles.len() < input.triangles.len() / 2);
        let (in_bvh, out_bvh) = (TriangleBvh::build(&input), TriangleBvh::build(&out.mesh));
        let (spacing, exact) = exact_measure(&out.mesh, &out_bvh, &input, &in_bvh, tol);
        // The input's BVH built by the measure when it searches (the stage's way).
        let lazy = LazyBvh::new(&input);
        let verifier = Verifier {
            input: &input,
            input_bvh: &lazy,
            spacing,
            tol,
        };
        let mut bad = out.seeds.clone();
        bad.vertex_face
            .iter_mut()
            .filter(|f| **f != NONE)
            .for_each(|f| *f = 0);
        bad.vertex_anchor.fill(0);
        bad.face_anchor.fill(0);
        let rms = exact_rms_of_rms_samples(&out.mesh, &out_bvh, &input, &in_bvh);
        for (seeds, good) in [(&out.seeds, true), (&bad, false)] {
            let m = measure_seeded(&out.mesh, &out_bvh, seeds, &verifier, &side);
            assert!(exact.a_to_b > EXACT_ABOVE * tol && exact.b_to_a > EXACT_ABOVE * tol);
            assert!((m.a_to_b - exact.a_to_b).abs() < 1e-6, "{m:?} vs {exact:?}");
            assert!((m.b_to_a - exact.b_to_a).abs() < 1e-6, "{m:?} vs {exact:?}");
            assert_eq!(m.samples, exact.samples);
            // The RMS of bounds is at least the exact RMS of the same samples, and with the
            // loop's seeds within the descents' stopping distance of it.
            assert!(m.rms >= rms * (1.0 - 1e-6), "{m:?} vs exact RMS {rms}");
            if good {
                assert!(m.rms <= rms + STOP_WITHIN * tol, "{m:?} vs exact RMS {rms}");
            }
        }
    }

    /// The 4 mm plate on `n × n` cells with a narrow Gaussian bump (`height` mm, σ 0.1 mm) at
    /// `(x, y)`.
    fn bumped_plate(n: u32, (x, y): (f32, f32), height: f32) -> Mesh {
        let mut m = solidtex_mesh::primitives::grid_plate(4.0, n);
        for p in &mut m.positions {
            let r2 = (p.x - x).powi(2) + (p.y - y).powi(2);
            p.z = height * (-r2 / (2.0 * 0.1f32.powi(2))).exp();
        }
        m
    }

    /// The seeded measure of `out` against `input` (seeds from exact searches: the input's
    /// vertices unseeded, the output's anchors on the nearest input triangle), the exact one,
    /// and whether the seeded measure built the input's BVH.
    fn seeded_and_exact(
        out: &Mesh,
        input: &Mesh,
        tol: f64,
    ) -> (HausdorffReport, HausdorffReport, bool) {
        let (in_bvh, out_bvh) = (TriangleBvh::build(input), TriangleBvh::build(out));
        let (spacing, exact) = exact_measure(out, &out_bvh, input, &in_bvh, tol);
        let side = Input::new(input);
        let nearest = |p: glam::Vec3| in_bvh.closest_point(p).expect("nonempty").triangle;
        let seeds = Seeds {
            vertex_face: vec![NONE; input.positions.len()],
            vertex_anchor: out.positions.iter().map(|&p| nearest(p)).collect(),
            face_anchor: (0..out.triangles.len())
                .map(|t| nearest(out.corners(t)[0]))
                .collect(),
            opp: crate::table::Table::build(out).opp,
        };
        let lazy = LazyBvh::new(input);
        let verifier = Verifier {
            input,
            input_bvh: &lazy,
            spacing,
            tol,
        };
        let m = measure_seeded(out, &out_bvh, &seeds, &verifier, &side);
        (m, exact, lazy.is_built())
    }

    /// The input's BVH is built only when many bounds call for an exact search: not for an
    /// output lying on the input (no search), nor for one with a bump 0.8 × the tolerance away
    /// (a few searches, answered by a BVH of the triangles near them), and it is for a whole
    /// plate 0.8 × the tolerance above the input (every output sample searched); the exact
    /// maxima either way.
    #[test]
    fn input_bvh_is_built_only_for_many_exact_searches() {
        let tol = 0.006;
        let input = bumped_plate(40, (2.0, 2.0), 0.0);
        let (m, exact, built) = seeded_and_exact(&input, &input, tol);
        assert!(
            !built && m.max <= EXACT_ABOVE * tol && exact.max < 1e-6,
            "{m:?}"
        );
        let bumped = bumped_plate(40, (2.0, 2.0), 0.8 * tol as f32);
        let mut lifted = input.clone();
        lifted
            .positions
            .iter_mut()
            .for_each(|p| p.z += 0.8 * tol as f32);
        for (out, whole) in [(bumped, false), (lifted, true)] {
            let (m, exact, built) = seeded_and_exact(&out, &input, tol);
            assert_eq!(built, whole);
            assert!(exact.a_to_b > EXACT_ABOVE * tol, "{exact:?}");
            assert!((m.a_to_b - exact.a_to_b).abs() < 1e-6, "{m:?} vs {exact:?}");
            assert!((m.b_to_a - exact.b_to_a).abs() < 1e-6, "{m:?} vs {exact:?}");
        }
    }

    /// [`near_balls`] keeps every triangle within a ball's radius of its centre (brute force
    /// over a sphere, balls of several sizes, some off the surface), and not most of the rest.
    #[test]
    fn near_balls_keeps_every_triangle_within_a_ball() {
        let m = uv_sphere(glam::Vec3::ZERO, 2.0, 96, 48);
        let s = Surface::new(&m, &crate::table::Table::build(&m).opp);
        let balls: Vec<(glam::Vec3, f32)> = (0..8)
            .map(|i| {
                let a = i as f32 * 0.77;
                let dir = glam::Vec3::new(a.cos(), a.sin(), (0.4 * a).sin()).normalize();
                (
                    dir * (2.0 + 0.02 * (i % 5) as f32),
                    0.01 + 0.03 * (i % 4) as f32,
                )
            })
            .collect();
        let near = near_balls(&m, &balls).expect("a grid");
        let within = (0..m.triangles.len() as u32)
            .filter(|&t| {
                balls
                    .iter()
                    .any(|&(p, r)| s.dist2(t, p.as_dvec3()) <= (r as f64).powi(2))
            })
            .collect::<Vec<_>>();
        assert!(!within.is_empty());
        for t in &within {
            assert!(near.contains(t), "triangle {t} within a ball left out");
        }
        assert!(
            near.len() < m.triangles.len() / 3,
            "{} of {}",
            near.len(),
            m.triangles.len()
        );
    }

    /// Largest exact distance from the vertices and centroids of `m` to `other`.
    fn vertex_and_centroid_max(m: &Mesh, other: &Mesh) -> f64 {
        let bvh = TriangleBvh::build(other);
        let near = |p: glam::Vec3| bvh.closest_point(p).expect("nonempty").distance as f64;
        m.positions
            .iter()
            .map(|&p| near(p))
            .chain(
                (0..m.triangles.len()).map(|t| near(m.corners(t).iter().sum::<glam::Vec3>() / 3.0)),
            )
            .fold(0.0, f64::max)
    }

    /// A flat coarse plate against a fine one with a narrow bump inside one coarse triangle,
    /// away from its corners, edges and centroid: the largest output → input distance lies in
    /// the interior lattice, and the rows certified by marches and the rows sampled point by
    /// point must still give the exact maximum.
    #[test]
    fn lattice_rows_keep_the_exact_maximum() {
        let input = bumped_plate(160, (1.6, 0.5), 0.005);
        let out = solidtex_mesh::primitives::grid_plate(4.0, 2);
        let tol = 0.006;
        let (m, exact, _) = seeded_and_exact(&out, &input, tol);
        // Vertices and centroids alone stay below the lattice's maximum here.
        let coarse_max = vertex_and_centroid_max(&out, &input);
        assert!(exact.a_to_b > EXACT_ABOVE * tol, "{exact:?}");
        assert!(
            exact.a_to_b > coarse_max * 1.05,
            "{exact:?} vs {coarse_max}"
        );
        assert!((m.a_to_b - exact.a_to_b).abs() < 1e-6, "{m:?} vs {exact:?}");
        assert!((m.b_to_a - exact.b_to_a).abs() < 1e-6, "{m:?} vs {exact:?}");
        assert_eq!(m.samples, exact.samples);
    }

    /// Points on the output's edges are left out where the edge's march certifies it within
    /// the vertices' and centroids' exact maximum `M` ([`EdgeCertificates`]). A coarse plate
    /// 0.001 mm above a fine one, with a dent under its corner vertex (4, 4) that makes `M`
    /// about 0.003 mm (so that the flat edges, 0.001 mm away, are certified; with `M` at
    /// 0.001 mm none would be) and a deeper, narrow dent under a point of one edge, far from
    /// the vertices and centroids: three boundary edges, one for each role an edge has in the
    /// rows of its triangle (the first row at (4, 1), the rows' first points at (0, 1), their
    /// last points at (1, 0)), and inner edges along both axes and diagonals (two roles each,
    /// one in each triangle beside it). The dented edge must not be certified, all but the
    /// three edges at the dented vertex and it must be, and the maximum must still be the
    /// exact one, at the dented edge's point
    /// over the dent's deepest (a point inside the triangle, one lattice step off the edge, is
    /// about 2e-4 mm nearer). Fails if a row leaves out the points of an edge that is not
    /// certified (the wrong edge of a triangle asked for a role: session 22's draft asked the
    /// first row's edge for the rows' last points) or an edge is certified without its march.
    #[test]
    fn edge_points_keep_the_exact_maximum() {
        let tol = 0.006;
        let mut out = solidtex_mesh::primitives::grid_plate(4.0, 2);
        out.positions.iter_mut().for_each(|p| p.z += 0.001);
        let dent = |m: &mut Mesh, (x, y): (f32, f32), depth: f32| {
            for p in &mut m.positions {
                let r2 = (p.x - x).powi(2) + (p.y - y).powi(2);
                p.z += depth * (-r2 / (2.0 * 0.1f32.powi(2))).exp();
            }
        };
        for at in [
            (1.0, 0.0),
            (0.0, 1.0),
            (4.0, 1.0),
            (2.0, 1.0),
            (1.0, 2.0),
            (1.0, 1.0),
            (3.0, 1.0),
        ] {
            let mut input = bumped_plate(160, (4.0, 4.0), -0.002);
            dent(&mut input, at, -0.004);
            let (m, exact, _) = seeded_and_exact(&out, &input, tol);
            let coarse_max = vertex_and_centroid_max(&out, &input);
            assert!(
                exact.a_to_b > 0.0045 && (0.0025..0.0035).contains(&coarse_max),
                "{at:?}: {exact:?} vs {coarse_max}"
            );
            assert!(
                (m.a_to_b - exact.a_to_b).abs() < 1e-7,
                "{at:?}: {m:?} vs {exact:?}"
            );
            assert!((m.b_to_a - exact.b_to_a).abs() < 1e-7, "{m:?} vs {exact:?}");
            assert_eq!(m.samples, exact.samples);
            // The certificates themselves, from the vertices' exact distances.
            let (side, bvh) = (Input::new(&input), TriangleBvh::build(&input));
            let target = built_target(&input, &side, &bvh, tol);
            let at_vertex: Vec<(f64, u32)> = out
                .positions
                .iter()
                .map(|&p| target.exact(p.as_dvec3(), f32::INFINITY))
                .collect();
            let opp = crate::table::Table::build(&out).opp;
            let seeds = Seeds {
                vertex_face: Vec::new(),
                vertex_anchor: Vec::new(),
                face_anchor: Vec::new(),
                opp,
            };
            let edges = EdgeCertificates::new(&out, &seeds, &at_vertex, &target, coarse_max);
            let (mut certified, mut all) = (0, 0);
            for h in 0..3 * out.triangles.len() {
                let o = seeds.opp[h];
                if o != NONE && (o as usize) < h {
                    continue;
                }
                let tri = out.triangles[h / 3];
                let [a, b] = [tri[h % 3], tri[(h + 1) % 3]].map(|v| out.positions[v as usize]);
                let mid = glam::Vec2::new(at.0, at.1);
                let on_edge = (mid - a.truncate()).perp_dot(b.truncate() - a.truncate()) == 0.0
                    && (mid - a.truncate()).dot(mid - b.truncate()) < 0.0;
                let within = edges.within(h as u32);
                assert!(
                    !(on_edge && within),
                    "{at:?}: the dented edge {a} {b} certified"
                );
                certified += usize::from(within);
                all += 1;
            }
            assert_eq!(certified, all - 4, "{at:?}");
        }
    }

    /// Rows of two points (most rows when output triangles span two or three lattice steps)
    /// are not marched: the second point is bounded by its own descent. A bump under the
    /// second point of such a row, its first point far from the bump: the row's bounds must
    /// give the point's exact distance as the maximum (a row whose second point is skipped,
    /// or bounded by the first point's triangle alone, fails), and a row whose both points
    /// are near the plate stays within the pass's limit.
    #[test]
    fn two_point_rows_keep_the_exact_maximum() {
        let (x, y) = (1.6, 0.5);
        let input = bumped_plate(160, (x, y), 0.005);
        let tol = 0.006;
        let (side, bvh) = (Input::new(&input), TriangleBvh::build(&input));
        let target = built_target(&input, &side, &bvh, tol);
        let pass = target.coarse(EXACT_ABOVE * tol);
        let exact = |p: glam::Vec3| bvh.closest_point(p).expect("nonempty");
        let far = glam::Vec3::new(x - 0.2, y, 0.0);
        let (peak, beside) = (
            glam::Vec3::new(x, y, 0.0),
            glam::Vec3::new(x - 0.23, y, 0.0),
        );
        let mut acc = Bounds::default();
        target.bound_row(exact(far).triangle, &[far, peak], pass, &mut acc);
        let max = target.maximum(acc, 0.0).0.max();
        let want = exact(peak).distance as f64;
        assert!(want > pass.above, "{want} vs {}", pass.above);
        assert!((max - want).abs() < 1e-6, "{max} vs {want}");
        let mut acc = Bounds::default();
        target.bound_row(exact(far).triangle, &[far, beside], pass, &mut acc);
        // Both points within the pass's limit: so are the exact maximum and the bounds left
        // unsearched (the second point's descent may end in a local minimum on the bump's
        // flank, above the limit: it is then searched).
        let (partial, unsearched) = target.maximum(acc, 0.0);
        let got = partial.max().max(unsearched);
        assert!(
            got <= pass.above && got >= exact(beside).distance as f64 - 1e-7,
            "{got}"
        );
    }

    /// A coarse pass's descents that end in a local minimum above the pass's limit go on
    /// around corners ([`Target::escape`]) instead of becoming candidates for an exact search,
    /// and their bounds stay upper bounds. Points within 0.001 mm of a sphere's triangles,
    /// each seeded on the triangle nearest to a point 0.3 or 0.5 mm away; of these, the
    /// pairs whose plain descent (no corner steps below the tolerance, 10 mm here) ends above
    /// the pass's limit of 0.004 mm (about one sample in a thousand on the bench cube). With
    /// the corner steps nearly none is left a candidate, and no bound is below the exact
    /// distance.
    #[test]
    fn stuck_coarse_descents_go_around_corners() {
        let m = uv_sphere(glam::Vec3::ZERO, 2.0, 48, 24);
        let (side, bvh) = (Input::new(&m), TriangleBvh::build(&m));
        let tol = 10.0;
        let target = built_target(&m, &side, &bvh, tol);
        let pass = target.coarse(0.004);
        let exact = |p: DVec3| bvh.closest_point(p.as_vec3()).expect("nonempty");
        let mut state = 0x9e37_79b9_7f4a_7c15u64;
        let mut unit = || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            (state >> 11) as f64 / (1u64 << 53) as f64
        };
        let (mut stuck, mut candidates) = (0, 0);
        for _ in 0..6000 {
            let t = (unit() * m.triangles.len() as f64) as usize;
            let [a, b, c] = m.corners(t).map(|x| x.as_dvec3());
            let (u, v) = (unit(), unit());
            let (u, v) = if u + v > 1.0 {
                (1.0 - u, 1.0 - v)
            } else {
                (u, v)
            };
            let normal = (b - a).cross(c - a).normalize();
            let p = a + (b - a) * u + (c - a) * v + normal * (0.002 * (unit() - 0.5));
            let want = exact(p).distance as f64;
            for r in [0.3, 0.5] {
                let dir = DVec3::new(unit() - 0.5, unit() - 0.5, unit() - 0.5);
                let seed = exact(p + dir * r).triangle;
                let (_, d2) = side.surface.locate(seed, p, pass.stop2, target.far2);
                if d2 <= pass.stop2 {
                    continue;
                }
                stuck += 1;
                let mut acc = Bounds::default();
                target.bound(seed, p, pass, &mut acc);
                let got = match acc.candidates.as_slice() {
                    [] => acc.below,
                    [c] => {
                        candidates += 1;
                        c.0 as f64
                    }
                    more => panic!("{} candidates for one sample", more.len()),
                };
                assert!(got >= want - 1e-6, "{p}: bound {got} < {want}");
            }
        }
        assert!(stuck >= 20, "only {stuck} plain descents stuck");
        assert!(
            candidates <= stuck / 10,
            "{candidates} of {stuck} candidates"
        );
    }

    /// A coarse flat input against a fine output with a narrow dent under the centroid of one
    /// input triangle: the largest input → output distance is at that centroid, whose corners
    /// lie on the output (on different output triangles, so the convexity shortcut must not
    /// apply), and it must be found exactly.
    #[test]
    fn input_centroids_keep_the_exact_maximum() {
        let input = solidtex_mesh::primitives::grid_plate(4.0, 2);
        let out = bumped_plate(160, (4.0 / 3.0, 2.0 / 3.0), -0.005);
        let tol = 0.006;
        let (m, exact, _) = seeded_and_exact(&out, &input, tol);
        let vertex_max = input
            .positions
            .iter()
            .map(|&p| {
                TriangleBvh::build(&out)
                    .closest_point(p)
                    .expect("nonempty")
                    .distance
            })
            .fold(0.0f32, f32::max) as f64;
        assert!(exact.b_to_a > EXACT_ABOVE * tol, "{exact:?}");
        assert!(
            exact.b_to_a > vertex_max + 0.5 * tol,
            "{exact:?} vs {vertex_max}"
        );
        assert!((m.b_to_a - exact.b_to_a).abs() < 1e-6, "{m:?} vs {exact:?}");
        assert!((m.a_to_b - exact.a_to_b).abs() < 1e-6, "{m:?} vs {exact:?}");
        assert_eq!(m.samples, exact.samples);
    }

    /// The stage's sample spacing for `tol` and the exact measure (BVH searches for every
    /// sample) of `out` against `input` with it.
    fn exact_measure(
        out: &Mesh,
        out_bvh: &TriangleBvh,
        input: &Mesh,
        in_bvh: &TriangleBvh,
        tol: f64,
    ) -> (f32, HausdorffReport) {
        let spacing = 0.7 * 5.0 * tol as f32;
        let exact = hausdorff_with(
            out,
            out_bvh,
            spacing,
            input,
            in_bvh,
            f32::INFINITY,
            tol as f32,
        );
        (spacing, exact)
    }

    /// Exact RMS (BVH searches) of the RMS samples: output vertices and centroids, input
    /// vertices.
    fn exact_rms_of_rms_samples(
        out: &Mesh,
        out_bvh: &TriangleBvh,
        input: &Mesh,
        in_bvh: &TriangleBvh,
    ) -> f64 {
        let centroid = |m: &Mesh, t: usize| m.corners(t).iter().sum::<glam::Vec3>() / 3.0;
        let mut d2 = Vec::new();
        let mut near = |bvh: &TriangleBvh, p: glam::Vec3| {
            d2.push((bvh.closest_point(p).expect("nonempty").distance as f64).powi(2));
        };
        out.positions.iter().for_each(|&p| near(in_bvh, p));
        (0..out.triangles.len()).for_each(|t| near(in_bvh, centroid(out, t)));
        input.positions.iter().for_each(|&p| near(out_bvh, p));
        (d2.iter().sum::<f64>() / d2.len() as f64).sqrt()
    }
}

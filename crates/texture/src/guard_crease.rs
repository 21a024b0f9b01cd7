//! The crease rule (session 10, docs/textures.md "The crease rule (session 10)"): a flagged
//! triangle of an axis-plane patch near one other plane's triangles needs no pair test when a
//! plane through the crease separates it, displaced, from every displaced triangle of the other
//! plane near it.
//!
//! Let `t` have the axis-plane key `A` (`f_A = x_a − c_A = 0`) and let every triangle of
//! another key (or none) within `2D` of `t` lie in runs whose corners all lie exactly in one
//! other axis plane `P` (`f_P = x_p − c_P = 0`), with `t`'s original corners strictly on one
//! side of `P`.
//! - **Cross pairs** (`t` and a triangle `u` of such a run): with `b₁ = f_A − f_P` and
//!   `b₂ = f_A + f_P` (the two planes through the crease line at 45° to both faces), if for one
//!   of them the displaced corners of `t` and those of the whole run lie in disjoint intervals
//!   (apart by more than the rounding of both `f64` evaluations), a plane `b = const` strictly
//!   separates the two displaced triangles (each is the convex hull of its corners and `b` is
//!   affine): they cannot meet. This argues on the displaced triangles alone.
//! - **Same-patch pairs** (`t` and a triangle of `A`): the graph argument of `guard_cert` needs
//!   the segment `[x, y]` between the two preimages of a common displaced point (`x ∈ t`,
//!   `|x − y| ≤ 2D`) to stay on the patch. Each point where it leaves or re-enters the patch
//!   lies on a triangle of another key (or none) within `2D` of `t`, hence in `P` (exactly: an
//!   axis plane); `x ∉ P`, so the segment is not contained in `P` and meets it at most once: it
//!   cannot leave and come back, so it stays on the patch.
//! - **The lateral reach** (session 20): runs lying in `A`'s own plane (triangles of `A`'s plane
//!   without the key: holes in the patch, where the lateral displacement may fold; or of the
//!   other orientation) need not stop the rule when their box is more than `ℓ_t + D` from
//!   `t`'s on one of `A`'s two axes, `ℓ_t` the largest lateral displacement (the in-plane part
//!   of `p' − p`) of `t`'s corners. Both triangles lie in `A`'s plane, so a common displaced
//!   point `x + v(x) = y + v(y)` (`x ∈ t`, `y` in the other, `v` the displacement, on each
//!   triangle a convex combination of its corners') has `x − y = v_lat(y) − v_lat(x)`:
//!   `|x − y| ≤ ℓ_t + D`, less than the boxes' distance. The same bound holds for the segment
//!   of a same-patch pair (`|x − y| ≤ ℓ_t + ℓ_s ≤ ℓ_t + D`), so every point of it is within
//!   `ℓ_t + D` of `t` and it never meets such a run: it leaves and re-enters only through `P`.
//!
//! A third plane within reach (a corner of the part, the end of a crease, a pocket), unkeyed
//! triangles of `A`'s own plane within the lateral reach, a run in no common axis plane, or a
//! triangle touching `P` keeps `t` flagged, and the exact tests decide as before.
//! Constant-direction patches are not handled (their plane holds only up to rounding).

use solidtex_mesh::{Aabb, Mesh, Vec3};

use std::sync::OnceLock;

use crate::guard_cert::{AXIS_TAG, NO_KEY};
use crate::guard_runs::Run;

/// Tag bits of a key (the two top bits).
const TAG_MASK: u64 = 3 << 62;

/// An axis plane `x_axis = c` a patch (or a run of unkeyed triangles) lies in: every corner
/// has that coordinate exactly.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct Plane {
    pub(crate) axis: usize,
    c: f32,
}

/// Interval `[lo, hi]` of a separating function over a set of corners.
pub(crate) type Span = (f64, f64);

/// Widens `s` to hold `b` (finite: plain comparisons, no NaN handling needed).
#[inline]
fn widen(s: &mut Span, b: f64) {
    if b < s.0 {
        s.0 = b;
    }
    if b > s.1 {
        s.1 = b;
    }
}

/// What the crease rule needs: the displaced corners and the rounding margin of one
/// evaluation of `b₁` or `b₂`.
pub(crate) struct Crease<'a> {
    mesh: &'a Mesh,
    moved: &'a [Vec3],
    margin: f64,
    /// `D`, the largest vertex displacement, with slack for its `f32` rounding: no displaced
    /// point is farther than this from its original (the pair reach is `2D`).
    reach: f64,
}

impl<'a> Crease<'a> {
    /// `largest`: the largest vertex displacement of `moved` (mm), `bb` the box of `mesh`'s
    /// positions. `None` when the coordinates are not finite (then nothing is cleared).
    pub(crate) fn new(
        mesh: &'a Mesh,
        moved: &'a [Vec3],
        largest: f32,
        bb: Aabb,
    ) -> Option<Crease<'a>> {
        // Largest coordinate magnitude of the originals, the displaced corners and the planes,
        // with slack for the f32 rounding of `moved` and of `largest`.
        let x = (bb.min.abs().max(bb.max.abs()).max_element() as f64 + largest as f64) * 1.001;
        // One evaluation of `(x_a − c_a) ± (x_p − c_p)` is three f64 roundings, each at most
        // `ε/2` of a result below `4x`: under `6·ε·x`; 32 leaves a factor of five.
        let margin = 32.0 * f64::EPSILON * x;
        let reach = largest as f64 * 1.001;
        (margin.is_finite() && reach.is_finite()).then_some(Crease {
            mesh,
            moved,
            margin,
            reach,
        })
    }

    /// The plane of axis-plane key `key` (`None` for another kind or no key).
    pub(crate) fn key_plane(key: u64) -> Option<Plane> {
        (key != NO_KEY && key & TAG_MASK == AXIS_TAG).then(|| Plane {
            axis: ((key >> 32) & 3) as usize,
            c: f32::from_bits(key as u32),
        })
    }

    /// The plane all of `run`'s triangles lie in: its key's, or for a run without a key an
    /// axis plane all its corners share exactly.
    pub(crate) fn run_plane(&self, run: &Run) -> Option<Plane> {
        if run.key != NO_KEY {
            return Self::key_plane(run.key);
        }
        let (tris, pos) = (&self.mesh.triangles, &self.mesh.positions);
        let p0 = pos[tris[run.start as usize][0] as usize];
        (0..3)
            .find(|&a| {
                (run.start..run.end).all(|t| {
                    tris[t as usize]
                        .iter()
                        .all(|&v| pos[v as usize][a] == p0[a])
                })
            })
            .map(|axis| Plane { axis, c: p0[axis] })
    }

    /// `f_p(x) = x_axis − c` in `f64`.
    #[inline]
    fn value(p: Plane, x: Vec3) -> f64 {
        x[p.axis] as f64 - p.c as f64
    }

    /// The spans of `b₁ = f_a − f_p` and `b₂ = f_a + f_p` over the displaced corners of
    /// triangle `t`; `None` if a corner is not finite.
    pub(crate) fn spans(&self, a: Plane, p: Plane, t: u32) -> Option<[Span; 2]> {
        let mut s = [(f64::INFINITY, f64::NEG_INFINITY); 2];
        for v in self.mesh.triangles[t as usize] {
            let x = self.moved[v as usize];
            if !x.is_finite() {
                return None;
            }
            let (fa, fp) = (Self::value(a, x), Self::value(p, x));
            widen(&mut s[0], fa - fp);
            widen(&mut s[1], fa + fp);
        }
        Some(s)
    }

    /// Whether one of the two functions puts `t` and `r` in disjoint intervals, apart by more
    /// than both evaluations' rounding.
    #[inline]
    pub(crate) fn separated(&self, t: &[Span; 2], r: &[Span; 2]) -> bool {
        let gap = 2.0 * self.margin;
        t.iter()
            .zip(r)
            .any(|(t, r)| t.0 - r.1 > gap || r.0 - t.1 > gap)
    }

    /// `ℓ_t`: the largest lateral displacement of triangle `t`'s corners (the part of
    /// `moved − p` in the two axes of plane `a`), NaN when a corner is not finite.
    fn lateral(&self, a: Plane, t: u32) -> f64 {
        let (u, w) = ((a.axis + 1) % 3, (a.axis + 2) % 3);
        let mut l2 = 0.0f64;
        for v in self.mesh.triangles[t as usize] {
            let (p, q) = (self.mesh.positions[v as usize], self.moved[v as usize]);
            let (du, dw) = (q[u] as f64 - p[u] as f64, q[w] as f64 - p[w] as f64);
            let s = du * du + dw * dw;
            if s.is_nan() {
                return f64::NAN;
            }
            l2 = l2.max(s);
        }
        l2.sqrt()
    }

    /// The lateral reach (session 20): whether a run of `a`'s own plane (box `o`) is more than
    /// `ℓ_t + D` from triangle `t` (box `tb`, of plane `a` too) on one of `a`'s two axes
    /// (`ℓ_t` from [`Crease::lateral`], found once per triangle in `lat`). Then no displaced
    /// triangle of that run meets the displaced `t`, and no same-patch segment from `t` reaches
    /// it (module docs). Slack: `ℓ_t` for its `f64` rounding, and twice the margin for the box
    /// differences (exact below 2²⁹ ulps apart, else within it). NaN fails.
    pub(crate) fn beyond_lateral_reach(
        &self,
        a: Plane,
        t: u32,
        tb: (Vec3, Vec3),
        o: (Vec3, Vec3),
        lat: &mut Option<f64>,
    ) -> bool {
        let (u, w) = ((a.axis + 1) % 3, (a.axis + 2) % 3);
        let apart = |i: usize, r: f64| {
            o.0[i] as f64 - tb.1[i] as f64 > r || tb.0[i] as f64 - o.1[i] as f64 > r
        };
        // `ℓ_t ≥ 0`: what cannot pass with it 0 is decided without it.
        let r = self.reach + 2.0 * self.margin;
        if !(apart(u, r) || apart(w, r)) {
            return false;
        }
        let r = r + *lat.get_or_insert_with(|| self.lateral(a, t)) * (1.0 + 1e-9);
        apart(u, r) || apart(w, r)
    }

    /// Whether [`Crease::beyond_lateral_reach`] fails for a run of `a`'s plane (box `o`) and
    /// every triangle whose box lies in `u` whatever its `ℓ_t`: on both of `a`'s axes, `o` is
    /// within `D` (and the margin) of `u`'s low side from above and of its high side from
    /// below, so of every box inside `u` (`f64` differences of `f32` values are monotone).
    pub(crate) fn within_lateral_reach_of_all(
        &self,
        a: Plane,
        u: (Vec3, Vec3),
        o: (Vec3, Vec3),
    ) -> bool {
        let r = self.reach + 2.0 * self.margin;
        [(a.axis + 1) % 3, (a.axis + 2) % 3]
            .into_iter()
            .all(|i| o.0[i] as f64 - u.0[i] as f64 <= r && u.1[i] as f64 - o.1[i] as f64 <= r)
    }

    /// The same-patch condition for triangle `t` next to plane `p`: its original corners
    /// strictly on one side of `p` (exact comparisons).
    pub(crate) fn off_plane(&self, t: u32, p: Plane) -> bool {
        let x = self.mesh.triangles[t as usize].map(|v| self.mesh.positions[v as usize][p.axis]);
        x.iter().all(|&x| x > p.c) || x.iter().all(|&x| x < p.c)
    }
}

/// Scratch lists of [`RunTable::flag_one_by_one`] (indices into its foreign runs), kept
/// between runs.
#[derive(Default)]
pub(crate) struct OneByOne {
    tbs: Vec<(Vec3, Vec3)>,
    always: Vec<u32>,
    each: Vec<u32>,
    bad: Vec<u32>,
    good: Vec<u32>,
    same: Vec<u32>,
}

/// A run's entry in the [`RunTable`]: its plane and the spans over its displaced corners.
type RunSpans = (Plane, [Span; 5]);

/// The crease rule's data of the runs it may look at: per run, its plane `x_j = c` and the
/// spans of `x_i − x_j` and `x_i + x_j` (`i = j + 1, j + 2`, mod 3) and of `x_j` over its
/// displaced corners, from which `b₁` and `b₂` against any other axis plane follow by a
/// constant shift.
pub(crate) struct RunTable<'c, 'a> {
    crease: &'c Crease<'a>,
    runs: &'c [Run],
    /// Per run: its entry in `info`, or `u32::MAX`.
    slot: Vec<u32>,
    /// The runs of the entries, and each entry, found when first asked for (session 17: half
    /// of the runs not pure within the pair reach have no foreign run within it, and no run
    /// asks about them).
    asked: Vec<u32>,
    info: Vec<OnceLock<Option<RunSpans>>>,
}

impl<'c, 'a> RunTable<'c, 'a> {
    /// The data of the runs of `open` (`(run, pair_pure)`: the uncertified runs) that are not
    /// pure within the pair reach: a run foreign to another within the pair reach sees that
    /// run's key in its pair window, so these are all the runs the rule asks about.
    pub(crate) fn new(
        crease: &'c Crease<'a>,
        runs: &'c [Run],
        open: &[(u32, bool)],
    ) -> RunTable<'c, 'a> {
        let asked: Vec<u32> = open.iter().filter(|o| !o.1).map(|o| o.0).collect();
        let mut slot = vec![u32::MAX; runs.len()];
        for (k, &r) in asked.iter().enumerate() {
            slot[r as usize] = k as u32;
        }
        let info = (0..asked.len()).map(|_| OnceLock::new()).collect();
        RunTable {
            crease,
            runs,
            slot,
            asked,
            info,
        }
    }

    /// The entry of `asked[k]`: its plane and the spans over its displaced corners.
    fn entry(&self, k: usize) -> Option<RunSpans> {
        let run = &self.runs[self.asked[k] as usize];
        let (mesh, moved) = (self.crease.mesh, self.crease.moved);
        let plane = self.crease.run_plane(run)?;
        let (j, u, w) = (plane.axis, (plane.axis + 1) % 3, (plane.axis + 2) % 3);
        let mut s = [(f64::INFINITY, f64::NEG_INFINITY); 5];
        for t in run.start..run.end {
            for v in mesh.triangles[t as usize] {
                let x = moved[v as usize];
                if !x.is_finite() {
                    return None;
                }
                let (xj, xu, xw) = (x[j] as f64, x[u] as f64, x[w] as f64);
                widen(&mut s[0], xu - xj);
                widen(&mut s[1], xw - xj);
                widen(&mut s[2], xu + xj);
                widen(&mut s[3], xw + xj);
                widen(&mut s[4], xj);
            }
        }
        Some((plane, s))
    }

    /// The spans of `b₁ = f_a − f_p` and `b₂ = f_a + f_p` over the displaced corners of a run
    /// whose entry is `(q, s)` (`q` is `a` or `p`): a constant shift of the stored spans, three
    /// f64 roundings of terms below `4x`, as in a direct evaluation (within the margin).
    fn spans(a: Plane, p: Plane, (q, s): &RunSpans) -> [Span; 2] {
        let shift = |(lo, hi): Span, k: f64| (lo + k, hi + k);
        let neg = |(lo, hi): Span| (-hi, -lo);
        let (ca, cp) = (a.c as f64, p.c as f64);
        if a.axis == p.axis {
            // Parallel planes: b₁ is constant, b₂ = 2·x_a − c_a − c_p.
            let x = s[4];
            return [
                (cp - ca, cp - ca),
                shift((2.0 * x.0, 2.0 * x.1), -(ca + cp)),
            ];
        }
        // The stored axis `q.axis` is `j`; the other plane's axis is `i`.
        let i = if q.axis == a.axis { p.axis } else { a.axis };
        let k = if i == (q.axis + 1) % 3 { 0 } else { 1 };
        // x_i − x_j is x_a − x_p when the run's plane is p, its negation when it is a.
        let d = if q.axis == p.axis { s[k] } else { neg(s[k]) };
        [shift(d, cp - ca), shift(s[2 + k], -(ca + cp))]
    }

    /// The one plane of runs `rel` (`None`: a run without an entry, or two planes).
    fn common_plane(&self, rel: &[u32]) -> Option<Plane> {
        let mut plane = None;
        for &r in rel {
            match (self.info(r).map(|i| i.0), plane) {
                (Some(p), None) => plane = Some(p),
                (Some(p), Some(q)) if p == q => {}
                _ => return None,
            }
        }
        plane
    }

    fn info(&self, r: u32) -> Option<&RunSpans> {
        let k = self.slot[r as usize] as usize;
        self.info.get(k)?.get_or_init(|| self.entry(k)).as_ref()
    }

    /// What the crease rule reads of run `r` for a triangle of plane `a` whose foreign
    /// runs all lie in `r`'s plane: that plane and the spans of `b₁`, `b₂` over `r` (`None`:
    /// `r` has no entry, and the rule clears no triangle with `r` among its runs). Found once
    /// per run and foreign run, for all the run's triangles ([`RunTable::clears_one_by_one`]).
    pub(crate) fn near_spans(&self, a: Plane, r: u32) -> Option<(Plane, [Span; 2])> {
        let i = self.info(r)?;
        Some((i.0, Self::spans(a, i.0, i)))
    }

    /// Whether triangle `t` (box `tb`) of plane `a` needs no pair test: `rel`, its foreign runs
    /// within the pair reach, each given as its box and [`RunTable::near_spans`], is empty, or
    /// the crease rule (module docs) clears `t` against them: every run of `rel` lies either
    /// in `a` beyond the lateral reach ([`Crease::beyond_lateral_reach`]) or in one plane `p`
    /// other than `a` (every triangle of another key, or none, within `2D` of `t` is in one of
    /// them), `t`'s original corners lie strictly on one side of `p`, and each run of `p` has
    /// its spans separated from `t`'s; read in order until the answer is known.
    pub(crate) fn clears_one_by_one(
        &self,
        t: u32,
        a: Plane,
        tb: (Vec3, Vec3),
        rel: impl Iterator<Item = ((Vec3, Vec3), Option<(Plane, [Span; 2])>)>,
    ) -> bool {
        let mut common: Option<(Plane, [Span; 2])> = None;
        let mut lat = None;
        for (o, r) in rel {
            let Some((q, s)) = r else {
                return false;
            };
            if q == a {
                if self.crease.beyond_lateral_reach(a, t, tb, o, &mut lat) {
                    continue;
                }
                return false;
            }
            let ts = match common {
                Some((p, ts)) if p == q => ts,
                Some(_) => return false,
                None => {
                    if !self.crease.off_plane(t, q) {
                        return false;
                    }
                    let Some(ts) = self.crease.spans(a, q, t) else {
                        return false;
                    };
                    common = Some((q, ts));
                    ts
                }
            };
            if !self.crease.separated(&ts, &s) {
                return false;
            }
        }
        true
    }

    /// [`RunTable::clears_one_by_one`] for every triangle of `run` (of plane `a`), each
    /// against the foreign runs of `boxes` (box, key) within `reach` of its box, given with
    /// their [`RunTable::near_spans`] `spans`; pushes the triangles it does not clear to
    /// `flagged`, ascending. The same answer per triangle, with the work that does not depend
    /// on the triangle done once for the run (session 19): a foreign box with
    /// `lo ≤ u.lo + reach` and `u.hi ≤ hi + reach` on every axis, `u` the union of the
    /// triangles' boxes, is within `reach` of every box inside `u`, so of every triangle's
    /// (`f32` addition is monotone; a run with a corner that is not finite takes the
    /// per-triangle path, since `min`/`max` drop a NaN). Such *always* runs
    /// decide for all triangles at once when one has no entry or lies in `a`, or two lie in
    /// different planes (every triangle flagged), and otherwise fix the common plane, so that
    /// a run near the triangle in another plane flags it. The rule's answer does not depend
    /// on the order in which it reads the runs (it clears `t` iff every run within reach has
    /// an entry in one plane `p ≠ a`, `t` lies strictly on one side of `p` and is separated
    /// from each), so each triangle is tested in the order that fails soonest: the common
    /// plane's side and the always runs' separation (no box test), the runs that flag it when
    /// near, then the others one by one.
    #[allow(clippy::too_many_arguments)]
    pub(crate) fn flag_one_by_one(
        &self,
        a: Plane,
        run: &Run,
        boxes: &[(Vec3, Vec3, u64)],
        spans: &[Option<(Plane, [Span; 2])>],
        reach: f32,
        scratch: &mut OneByOne,
        flagged: &mut Vec<u32>,
    ) {
        let (mesh, e) = (self.crease.mesh, Vec3::splat(reach));
        let within = |tb: (Vec3, Vec3), k: u32| {
            let (lo, hi, _) = boxes[k as usize];
            (lo.cmple(tb.1 + e) & tb.0.cmple(hi + e)).all()
        };
        let OneByOne {
            tbs,
            always,
            each,
            bad,
            good,
            same,
        } = scratch;
        // The triangles' boxes and their union, on finite corners only (then `min`/`max` are
        // exact and the union holds every box); otherwise the per-triangle path.
        tbs.clear();
        let mut finite = true;
        let mut union = (Vec3::INFINITY, Vec3::NEG_INFINITY);
        for t in run.start..run.end {
            let [p, q, c] = mesh.triangles[t as usize].map(|v| mesh.positions[v as usize]);
            finite &= p.is_finite() && q.is_finite() && c.is_finite();
            let tb = (p.min(q).min(c), p.max(q).max(c));
            union = (union.0.min(tb.0), union.1.max(tb.1));
            tbs.push(tb);
        }
        if !finite {
            for (t, &tb) in (run.start..run.end).zip(tbs.iter()) {
                let rel = boxes
                    .iter()
                    .zip(spans)
                    .filter(|(o, _)| (o.0.cmple(tb.1 + e) & tb.0.cmple(o.1 + e)).all())
                    .map(|(o, &s)| ((o.0, o.1), s));
                if !self.clears_one_by_one(t, a, tb, rel) {
                    flagged.push(t);
                }
            }
            return;
        }
        always.clear();
        each.clear();
        bad.clear();
        good.clear();
        same.clear();
        // The always runs: their common plane, or every triangle flagged; those in `a`'s own
        // plane are tested per triangle (the lateral reach).
        let mut common = None;
        for (k, (&(lo, hi, _), s)) in boxes.iter().zip(spans).enumerate() {
            if !(lo.cmple(union.0 + e) & union.1.cmple(hi + e)).all() {
                each.push(k as u32);
                continue;
            }
            let Some((q, _)) = *s else {
                flagged.extend(run.start..run.end);
                return;
            };
            if q == a {
                // Within the lateral reach of every triangle: all flagged (most such runs);
                // otherwise per triangle.
                if self.crease.within_lateral_reach_of_all(a, union, (lo, hi)) {
                    flagged.extend(run.start..run.end);
                    return;
                }
                same.push(k as u32);
                continue;
            }
            if common.is_some_and(|p| p != q) {
                flagged.extend(run.start..run.end);
                return;
            }
            common = Some(q);
            always.push(k as u32);
        }
        // The others, split into those that flag every triangle near them, those of `a`'s
        // plane and the rest.
        for &k in each.iter() {
            match spans[k as usize] {
                Some((q, _)) if q == a => same.push(k),
                Some((q, _)) if common.is_none_or(|p| p == q) => good.push(k),
                _ => bad.push(k),
            }
        }
        // Per triangle, the rule's conditions in the order that fails soonest: the common
        // plane's side and the always runs' separation (no box test), the runs that flag,
        // the runs of `a`'s plane (most fail on the boxes alone), then each other run within
        // reach as it is found.
        let separated = |ts: &[Span; 2], k: u32| {
            spans[k as usize].is_some_and(|(_, s)| self.crease.separated(ts, &s))
        };
        let side = |t: u32, p: Plane| {
            if self.crease.off_plane(t, p) {
                self.crease.spans(a, p, t)
            } else {
                None
            }
        };
        'triangles: for (t, &tb) in (run.start..run.end).zip(tbs.iter()) {
            let mut ts = None;
            if let Some(p) = common {
                match side(t, p) {
                    Some(s) if always.iter().all(|&k| separated(&s, k)) => ts = Some((p, s)),
                    _ => {
                        flagged.push(t);
                        continue;
                    }
                }
            }
            if bad.iter().any(|&k| within(tb, k)) {
                flagged.push(t);
                continue;
            }
            let mut lat = None;
            if same.iter().any(|&k| {
                let (lo, hi, _) = boxes[k as usize];
                within(tb, k)
                    && !self
                        .crease
                        .beyond_lateral_reach(a, t, tb, (lo, hi), &mut lat)
            }) {
                flagged.push(t);
                continue;
            }
            for &k in good.iter() {
                if !within(tb, k) {
                    continue;
                }
                let Some((q, _)) = spans[k as usize] else {
                    continue;
                };
                let s = match ts {
                    Some((p, s)) if p == q => s,
                    Some(_) => {
                        flagged.push(t);
                        continue 'triangles;
                    }
                    None => match side(t, q) {
                        Some(s) => {
                            ts = Some((q, s));
                            s
                        }
                        None => {
                            flagged.push(t);
                            continue 'triangles;
                        }
                    },
                };
                if !separated(&s, k) {
                    flagged.push(t);
                    continue 'triangles;
                }
            }
        }
    }

    /// Whether the spans `ts` (of `b₁`, `b₂` for planes `a`, `p`) are separated from those of
    /// every run of `rel` (all with an entry in plane `p`).
    fn apart(&self, a: Plane, p: Plane, ts: &[Span; 2], rel: &[u32]) -> bool {
        rel.iter().all(|&r| {
            self.info(r)
                .is_some_and(|i| self.crease.separated(ts, &Self::spans(a, p, i)))
        })
    }

    /// [`RunTable::clears_one_by_one`] for every triangle of run `r` at once, against all its
    /// foreign runs `near` (a superset of each triangle's), with the run's box and spans:
    /// `true` clears them all, `false` decides nothing.
    pub(crate) fn clears_run(&self, r: u32, run: &Run, near: &[u32]) -> bool {
        let (Some(a), Some(own)) = (Crease::key_plane(run.key), self.info(r)) else {
            return false;
        };
        let Some(p) = self.common_plane(near).filter(|&p| p != a) else {
            return false;
        };
        // The run's box (its corners' exact f32 bounds) strictly on one side of `p`.
        if !(run.lo[p.axis] > p.c || run.hi[p.axis] < p.c) {
            return false;
        }
        self.apart(a, p, &Self::spans(a, p, own), near)
    }
}

#[cfg(test)]
mod tests {
    use solidtex_mesh::intersect::self_intersections;
    use solidtex_mesh::{Mesh, NoProgress, Vec3};

    use crate::guard_cert::certify_with;
    use crate::stage::Field;

    /// The boundary of a union of `h`-mm grid cells (`filled(i, j, k)`): watertight, outward.
    fn voxels(dims: [i32; 3], h: f32, filled: impl Fn(i32, i32, i32) -> bool) -> Mesh {
        solidtex_mesh::primitives::voxel_boundary(dims.map(|d| d.max(0) as u32), h, filled)
    }

    /// Directions: the normalised sum of the normals of the triangles whose centroid is within
    /// `radius` of the vertex (smoothed across the creases); heights between `lo` and `hi`
    /// mm, varying over a few mm.
    fn field(mesh: &Mesh, radius: f32, (lo, hi): (f32, f32)) -> Field {
        let centroids: Vec<(Vec3, Vec3)> = (0..mesh.triangles.len())
            .map(|t| {
                let [a, b, c] = mesh.corners(t);
                ((a + b + c) / 3.0, (b - a).cross(c - a).normalize())
            })
            .collect();
        let directions = mesh
            .positions
            .iter()
            .map(|p| {
                let s: Vec3 = centroids
                    .iter()
                    .filter(|(c, _)| c.distance(*p) < radius)
                    .map(|(_, n)| *n)
                    .sum();
                s.normalize_or_zero()
            })
            .collect();
        let heights = mesh
            .positions
            .iter()
            .map(|p| {
                let s = (1.7 * p.x + 0.3).sin() * (1.3 * p.y).cos() * (1.1 * p.z + 0.7).sin();
                lo + (hi - lo) * (0.5 + 0.5 * s)
            })
            .collect();
        Field {
            directions,
            heights,
            weights: vec![1.0; mesh.positions.len()],
            bed_z: None,
        }
    }

    /// The certificate with and without the crease rule on `mesh` displaced by `field`: every
    /// triangle of an intersecting pair of the displaced mesh (independent exact count) must
    /// be flagged by both, the crease rule flags a subset of the flat-patch rule's, and it
    /// clears at least `min_cleared` triangles. Returns (intersecting pairs, cleared).
    fn check(name: &str, mesh: &Mesh, field: &Field, min_cleared: usize) -> (usize, usize) {
        let d = (0..mesh.positions.len())
            .map(|v| (field.weights[v] * field.heights[v]).abs())
            .fold(0.0f32, f32::max);
        let reach = 2.0 * d + 0.9;
        let cert = certify_with(mesh, field, reach, None, true, &NoProgress);
        let plain = certify_with(mesh, field, reach, None, false, &NoProgress);
        assert!(cert.moved == plain.moved, "{name}");
        let out = Mesh::new(cert.moved.clone(), mesh.triangles.clone());
        let flagged: std::collections::HashSet<u32> = cert.flagged.iter().copied().collect();
        let before: std::collections::HashSet<u32> = plain.flagged.iter().copied().collect();
        assert!(flagged.is_subset(&before), "{name}");
        let pairs = self_intersections(&out);
        for p in &pairs {
            for t in p {
                assert!(
                    flagged.contains(t),
                    "{name}: triangle {t} of intersecting pair {p:?} cleared"
                );
            }
        }
        let cleared = before.len() - flagged.len();
        assert!(
            cleared >= min_cleared,
            "{name}: {cleared} cleared of {}",
            before.len()
        );
        (pairs.len(), cleared)
    }

    /// The hard cases: the inside corner of an L, a step, a T (the plate continues on both
    /// sides of the wall), a slot, a pocket (three planes at its corners), a cube; 0.25 mm
    /// cells.
    fn hard_cases() -> Vec<(&'static str, Mesh)> {
        vec![
            ("L", voxels([40, 40, 8], 0.25, |i, j, _| i < 12 || j < 12)),
            (
                "step",
                voxels([32, 12, 20], 0.25, |i, _, k| k < 8 || i < 16),
            ),
            (
                "tee",
                voxels([36, 12, 20], 0.25, |i, _, k| k < 6 || (16..22).contains(&i)),
            ),
            (
                "slot",
                voxels([32, 12, 20], 0.25, |i, _, k| {
                    !((14..18).contains(&i) && k >= 8)
                }),
            ),
            (
                "pocket",
                voxels([32, 32, 12], 0.25, |i, j, k| {
                    k < 6 || !((8..24).contains(&i) && (10..22).contains(&j))
                }),
            ),
            ("cube", voxels([32, 32, 32], 0.25, |_, _, _| true)),
        ]
    }

    /// Outward and inward (convex edges fold), mixed and shallow heights (mm), with the
    /// smoothing radius of the directions (mm).
    const FIELDS: [((f32, f32), f32); 4] = [
        ((0.05, 0.5), 0.3),
        ((-0.5, -0.05), 0.3),
        ((-0.4, 0.4), 0.5),
        ((0.1, 0.3), 0.2),
    ];

    /// On every hard case and field, crease-adjacent triangles do intersect after the deep
    /// displacements (asserted per case where the mesh folds): every triangle of such a pair
    /// must stay flagged, and the rule must clear triangles on every case.
    #[test]
    fn crease_rule_never_clears_an_intersecting_triangle() {
        for (name, mesh) in hard_cases() {
            let mut folds = 0;
            for (heights, radius) in FIELDS {
                let f = field(&mesh, radius, heights);
                let (pairs, _) = check(&format!("{name} {heights:?}"), &mesh, &f, 100);
                folds += pairs;
            }
            assert!(folds > 0, "{name}");
        }
    }

    /// The same with the triangle order shuffled and the corners rotated (runs of one
    /// triangle, boxes jumping across the mesh), the mesh moved far from the origin, and the
    /// bed clamp (a bed 0.3 mm above the bottom face: its corners are clamped, and they and
    /// their neighbours get no key).
    #[test]
    fn crease_rule_holds_shuffled_far_and_clamped() {
        for (name, mesh) in hard_cases() {
            let mut s = 0x9E37_79B9_7F4A_7C15u64;
            let mut next = || {
                s ^= s << 13;
                s ^= s >> 7;
                s ^= s << 17;
                s
            };
            let mut shuffled = mesh.clone();
            for i in (1..shuffled.triangles.len()).rev() {
                let j = (next() % (i as u64 + 1)) as usize;
                shuffled.triangles.swap(i, j);
                shuffled.triangles[i].rotate_left((next() % 3) as usize);
            }
            let mut far = mesh.clone();
            far.positions
                .iter_mut()
                .for_each(|p| *p += Vec3::new(3000.5, -2000.25, 1000.0));
            for (heights, radius) in FIELDS {
                let f = field(&mesh, radius, heights);
                check(&format!("{name} shuffled {heights:?}"), &shuffled, &f, 0);
                let f = field(&far, radius, heights);
                check(&format!("{name} far {heights:?}"), &far, &f, 100);
                let mut f = field(&mesh, radius, heights);
                f.bed_z = Some(0.3);
                check(&format!("{name} bed {heights:?}"), &mesh, &f, 100);
            }
        }
    }

    /// A run in no common plane keeps the band flagged: a cube (0.25 mm cells) displaced
    /// outward by 0.05 mm, and a small closed tetrahedron (no face in an axis plane) floating
    /// 0.1 mm above its top face, 0.3 mm from the edge with the face x = 8, moving 0.2 mm down
    /// through it. The top-face triangles under it have two foreign neighbours within 2D: the
    /// face x = 8 (one axis plane, separated by the bisector) and the tetrahedron. Ignoring runs
    /// without a plane (in `common_plane` and `apart`) clears a triangle of the intersecting
    /// pairs; checked by mutation (review10).
    #[test]
    fn a_run_in_no_plane_keeps_the_band_flagged() {
        let mut mesh = voxels([32, 32, 32], 0.25, |_, _, _| true);
        let cube_triangles = mesh.triangles.len();
        let n0 = mesh.positions.len() as u32;
        mesh.positions.extend([
            Vec3::new(7.55, 4.02, 8.1),
            Vec3::new(7.7, 4.0, 8.12),
            Vec3::new(7.62, 4.13, 8.14),
            Vec3::new(7.63, 4.05, 8.3),
        ]);
        for [a, b, c] in [[0, 2, 1], [0, 1, 3], [1, 2, 3], [2, 0, 3]] {
            mesh.triangles.push([n0 + a, n0 + b, n0 + c]);
        }
        let cube = Mesh::new(
            mesh.positions[..n0 as usize].to_vec(),
            mesh.triangles[..cube_triangles].to_vec(),
        );
        let mut f = field(&cube, 0.3, (0.05, 0.05));
        f.directions.extend([Vec3::NEG_Z; 4]);
        f.heights.extend([0.2; 4]);
        f.weights.extend([1.0; 4]);
        let cert = certify_with(&mesh, &f, 2.0 * 0.2 + 0.9, None, true, &NoProgress);
        let out = Mesh::new(cert.moved.clone(), mesh.triangles.clone());
        let pairs = self_intersections(&out);
        assert!(!pairs.is_empty(), "the tetrahedron must cross the top face");
        let flagged: std::collections::HashSet<u32> = cert.flagged.iter().copied().collect();
        for p in &pairs {
            for t in p {
                assert!(
                    flagged.contains(t),
                    "triangle {t} of intersecting pair {p:?} cleared"
                );
            }
        }
    }

    /// The lateral reach (session 20) on a fold it must keep: the top face of a block, keyed on
    /// the left (`x < 4.5`: directions tilted 58° towards +x, heights rising to the right), and
    /// unkeyed on the right (directions 72° towards −x, `n_z < ½`, height `D` = 0.6 mm: it
    /// moves 0.57 mm to the left, low; with the mixed triangles at `x ∈ [4.4, 4.5]`). The left
    /// sheet crosses the right one above `x = 3.65`, where its height is 0.355 mm (`ℓ_t` ≈ 0.3
    /// mm), 0.7 mm from the unkeyed triangles: within `ℓ_t + D` (0.9 mm) but beyond `D` and
    /// beyond `ℓ_t` alone. Every triangle of an
    /// intersecting pair must stay flagged, keyed ones more than `D` from the unkeyed part
    /// among them, and the rule must still clear triangles beyond the reach. Fails with the
    /// reach `D` or `ℓ_t` alone, or with the runs of the own plane ignored.
    #[test]
    fn the_lateral_reach_keeps_a_fold_across_unkeyed_triangles() {
        let mesh = solidtex_mesh::primitives::box_mesh_cells(
            Vec3::ZERO,
            Vec3::new(8.0, 6.0, 2.0),
            [80, 60, 20],
        );
        let (x1, d) = (4.5f32, 0.6f32);
        let top = |p: Vec3| p.z == 2.0;
        let left = |p: Vec3| top(p) && p.x < x1;
        let tilt = |s: f32| Vec3::new(s, 0.0, (1.0 - s * s).sqrt());
        let field = Field {
            directions: mesh
                .positions
                .iter()
                .map(|&p| match (top(p), left(p)) {
                    (false, _) => Vec3::Z,
                    (true, true) => tilt(0.85),
                    (true, false) => tilt(-0.95),
                })
                .collect(),
            heights: mesh
                .positions
                .iter()
                .map(|&p| match (top(p), left(p)) {
                    (false, _) => 0.0,
                    (true, true) => (0.355 + 0.3 * (p.x - 3.65)).clamp(0.05, d),
                    (true, false) => d,
                })
                .collect(),
            weights: vec![1.0; mesh.positions.len()],
            bed_z: None,
        };
        let (pairs, cleared) = check("lateral fold", &mesh, &field, 100);
        assert!(pairs > 0 && cleared > 0);
        // Intersecting keyed triangles more than `D` left of the unkeyed part (x ≥ 4.4).
        let out = Mesh::new(
            certify_with(&mesh, &field, 2.0 * d + 0.9, None, true, &NoProgress).moved,
            mesh.triangles.clone(),
        );
        let far = self_intersections(&out)
            .iter()
            .flatten()
            .filter(|&&t| {
                let c = mesh.corners(t as usize);
                c.iter().all(|&p| left(p) && p.x < x1 - 0.15 - d)
            })
            .count();
        assert!(far > 10, "{far} intersecting triangles beyond D");
    }

    /// The flagged triangles do not depend on the thread count.
    #[test]
    fn crease_rule_is_thread_count_independent() {
        let (_, mesh) = hard_cases().swap_remove(4);
        let f = field(&mesh, 0.3, (-0.5, 0.5));
        let run = |threads: usize| {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap();
            pool.install(|| certify_with(&mesh, &f, 2.0, None, true, &NoProgress).flagged)
        };
        let one = run(1);
        assert!(!one.is_empty());
        for threads in [2, 3, 5] {
            assert_eq!(run(threads), one, "{threads} threads");
        }
    }
}

/// `RunTable::flag_one_by_one` against the per-triangle rule (`clears_one_by_one` over the
/// foreign runs within reach of each triangle's box), on random foreign runs around runs of a
/// box's top face: boxes inside, across and outside the run's reach, without an entry, in the
/// run's own plane, in one or two other planes (one through the run's corners, so that some
/// triangles touch it), a plane at NaN, spans from well apart to overlapping, and a run with a
/// NaN corner.
#[cfg(test)]
mod one_by_one_tests {
    use solidtex_mesh::Vec3;

    use super::{Crease, OneByOne, Plane, RunTable, Span};
    use crate::guard_runs::Run;
    use crate::guard_sep::tests::xorshift;

    #[test]
    fn flag_one_by_one_is_the_per_triangle_rule() {
        let mut mesh = solidtex_mesh::primitives::voxel_boundary([12, 12, 2], 0.25, |_, _, _| true);
        let top = 0.5f32;
        let bb = mesh.bounding_box();
        let on_top = |mesh: &solidtex_mesh::Mesh, t: u32| {
            mesh.corners(t as usize).iter().all(|p| p.z == top)
        };
        let tops: Vec<u32> = (0..mesh.triangles.len() as u32)
            .filter(|&t| on_top(&mesh, t))
            .collect();
        // One corner of a top triangle in the middle of the list at NaN (x).
        let odd = tops[tops.len() / 2];
        mesh.positions[mesh.triangles[odd as usize][1] as usize].x = f32::NAN;
        let mut rnd = xorshift(0x2545_f491);
        let mut unit = move || rnd(1 << 20) as f32 / (1 << 20) as f32;
        let moved: Vec<Vec3> = mesh
            .positions
            .iter()
            .map(|p| *p + 0.12 * Vec3::new(unit() - 0.5, unit() - 0.5, unit()))
            .collect();
        // `D` = 0.15 (every displacement above is shorter), the reach `2D`: runs of the top's
        // own plane within the reach can lie beyond the lateral reach `ℓ_t + D` or not.
        let crease = Crease::new(&mesh, &moved, 0.15, bb).unwrap();
        let table = RunTable::new(&crease, &[], &[]);
        let reach = 0.3;
        let e = Vec3::splat(reach);
        let a = Plane { axis: 2, c: top };
        let (mut cleared, mut flagged_n, mut always_seen, mut odd_runs) = (0, 0, 0, 0);
        let (mut beyond, mut near_own) = (0, 0);
        let mut scratch = OneByOne::default();
        for trial in 0..3000 {
            // Up to 12 consecutive top triangles (every 50th trial around the NaN corner).
            let i = if trial % 50 == 0 {
                tops.len() / 2 - (unit() * 6.0) as usize
            } else {
                (unit() * (tops.len() - 12) as f32) as usize
            };
            let first = tops[i];
            let mut end = first + 1 + (unit() * 12.0) as u32;
            while (first..end).any(|t| !tops.contains(&t)) {
                end -= 1;
            }
            let tris: Vec<u32> = (first..end).collect();
            let corners = tris.iter().flat_map(|&t| mesh.corners(t as usize));
            let (lo, hi) = corners.fold((Vec3::INFINITY, Vec3::NEG_INFINITY), |(l, h), p| {
                (l.min(p), h.max(p))
            });
            let run = Run {
                lo,
                hi,
                key: 0,
                start: first,
                end,
            };
            // Planes: through a corner of the run (x), beside the part (y), NaN.
            let x0 = mesh.corners(first as usize)[trial % 3].x;
            let planes = [
                Plane { axis: 0, c: x0 },
                Plane { axis: 1, c: -0.5 },
                Plane {
                    axis: 0,
                    c: f32::NAN,
                },
            ];
            let n = (unit() * 10.0) as usize;
            let mut boxes = Vec::new();
            let mut spans: Vec<Option<(Plane, [Span; 2])>> = Vec::new();
            for _ in 0..n {
                let size = hi - lo + 2.0 * e;
                let o_lo = lo - 2.0 * e + Vec3::new(unit(), unit(), unit()) * (size + e);
                let o_hi = o_lo + Vec3::new(unit(), unit(), unit()) * size;
                boxes.push((o_lo, o_hi, 0u64));
                let p = match (unit() * 21.0) as u32 {
                    0 => None,
                    1 | 2 => Some(a),
                    3 => Some(planes[2]),
                    4..=6 => Some(planes[1]),
                    _ => Some(planes[0]),
                };
                spans.push(p.map(|p| {
                    // Around the run's own spans against `p`, from apart to overlapping.
                    let own = tris
                        .iter()
                        .filter_map(|&t| crease.spans(a, p, t))
                        .fold([(f64::INFINITY, f64::NEG_INFINITY); 2], |s, t| {
                            [0, 1].map(|k| (s[k].0.min(t[k].0), s[k].1.max(t[k].1)))
                        });
                    let s = [0, 1].map(|k| {
                        let (l, h) = own[k];
                        let (l, h) = if l <= h { (l, h) } else { (0.0, 0.0) };
                        let w = h - l + 0.01;
                        let c = l - w + 3.0 * w * unit() as f64;
                        let r = 0.3 * w * unit() as f64;
                        (c - r, c + r)
                    });
                    (p, s)
                }));
            }
            let mut got = Vec::new();
            table.flag_one_by_one(a, &run, &boxes, &spans, reach, &mut scratch, &mut got);
            let want: Vec<u32> = tris
                .iter()
                .copied()
                .filter(|&t| {
                    let [p, q, c] = mesh.corners(t as usize);
                    let tb = (p.min(q).min(c), p.max(q).max(c));
                    let rel = boxes
                        .iter()
                        .zip(&spans)
                        .filter(|(o, _)| (o.0.cmple(tb.1 + e) & tb.0.cmple(o.1 + e)).all())
                        .map(|(o, &s)| ((o.0, o.1), s));
                    !table.clears_one_by_one(t, a, tb, rel)
                })
                .collect();
            for &t in &tris {
                let [p, q, c] = mesh.corners(t as usize);
                let tb = (p.min(q).min(c), p.max(q).max(c));
                for (o, s) in boxes.iter().zip(&spans) {
                    if (o.0.cmple(tb.1 + e) & tb.0.cmple(o.1 + e)).all()
                        && s.is_some_and(|s| s.0 == a)
                    {
                        let far = crease.beyond_lateral_reach(a, t, tb, (o.0, o.1), &mut None);
                        beyond += far as usize;
                        near_own += !far as usize;
                    }
                }
            }
            assert_eq!(got, want, "trial {trial}");
            flagged_n += want.len();
            cleared += tris.len() - want.len();
            always_seen += boxes
                .iter()
                .filter(|o| (o.0.cmple(lo + e) & hi.cmple(o.1 + e)).all())
                .count();
            odd_runs += tris.contains(&odd) as usize;
        }
        // Not vacuous: both answers, runs seen by every triangle, the NaN corner's runs.
        assert!(
            cleared > 300 && flagged_n > 1000,
            "{cleared} cleared, {flagged_n} flagged"
        );
        assert!(
            always_seen > 1000 && odd_runs > 5,
            "{always_seen}, {odd_runs}"
        );
        // Runs of the own plane both beyond and within the lateral reach.
        assert!(beyond > 300 && near_own > 300, "{beyond}, {near_own}");
    }

    /// `Crease::within_lateral_reach_of_all` (a run of the own plane flags a whole run at
    /// once) only where no triangle of the run is beyond the lateral reach of it: runs of up to
    /// 12 consecutive top triangles of a fine grid (1/16 mm, so that triangles are narrower
    /// than `D − ℓ_t`), boxes of the own plane around them. Fails with the high side's test
    /// turned round.
    #[test]
    fn a_whole_run_is_flagged_only_if_each_triangle_is() {
        let mesh = solidtex_mesh::primitives::voxel_boundary([40, 40, 8], 0.0625, |_, _, _| true);
        let bb = mesh.bounding_box();
        let tops: Vec<u32> = (0..mesh.triangles.len() as u32)
            .filter(|&t| mesh.corners(t as usize).iter().all(|p| p.z == 0.5))
            .collect();
        let mut rnd = xorshift(0x5eed_1234);
        let mut unit = move || rnd(1 << 20) as f32 / (1 << 20) as f32;
        let moved: Vec<Vec3> = mesh
            .positions
            .iter()
            .map(|p| *p + 0.12 * Vec3::new(unit() - 0.5, unit() - 0.5, unit()))
            .collect();
        let crease = Crease::new(&mesh, &moved, 0.15, bb).unwrap();
        let a = Plane { axis: 2, c: 0.5 };
        let (mut whole, mut split) = (0, 0);
        for _ in 0..20_000 {
            let i = (unit() * (tops.len() - 12) as f32) as usize;
            let tris = &tops[i..i + 1 + (unit() * 11.0) as usize];
            let tbs: Vec<(Vec3, Vec3)> = tris
                .iter()
                .map(|&t| {
                    let [p, q, c] = mesh.corners(t as usize);
                    (p.min(q).min(c), p.max(q).max(c))
                })
                .collect();
            let u = tbs
                .iter()
                .fold((Vec3::INFINITY, Vec3::NEG_INFINITY), |u, b| {
                    (u.0.min(b.0), u.1.max(b.1))
                });
            let size = u.1 - u.0 + Vec3::splat(0.8);
            let o_lo = u.0 - Vec3::splat(0.4) + Vec3::new(unit(), unit(), 0.0) * size;
            let o = (o_lo, o_lo + Vec3::new(unit(), unit(), 0.0) * size);
            let beyond = tris
                .iter()
                .zip(&tbs)
                .filter(|&(&t, &tb)| crease.beyond_lateral_reach(a, t, tb, o, &mut None))
                .count();
            if crease.within_lateral_reach_of_all(a, u, o) {
                assert_eq!(beyond, 0, "run {tris:?}, box {o:?}");
                whole += 1;
            } else if beyond > 0 && beyond < tris.len() {
                split += 1;
            }
        }
        assert!(whole > 1000 && split > 300, "{whole}, {split}");
    }
}

//! A chunk's loop: one collapse at a time, cheapest first.
//!
//! The chunks of the first pass (`chunks`) run side by side, one on each core, so inside a
//! chunk the batches of `batch` buy nothing: their checks cannot spread over the cores there,
//! and gathering them costs the claims, the regions and the entries deferred because their
//! regions overlap a claimed one (popped, tested and pushed again, once per round they lose).
//! Here each current entry that passes the pre-filter is checked and, if it passes, applied at
//! once, and the edges around its survivor are ranked again before the next pop. That is the
//! serial greedy order the batches approximate (within a batch), and it depends on the chunk
//! alone, so the output still does not depend on the number of threads.

use super::check::Scratch;
use super::{Decimator, Entry, PREFILTER, Reject};
use crate::prefetch::{prefetch, prefetch_span};
use crate::quadric::Quadric;
use crate::queue::BucketQueue;
use crate::table::{NONE, prev};
use solidtex_mesh::Progress;

/// How many pops ahead the loop asks for an entry's corner, and for the stamps and quadrics of
/// its ends (the currency test and the pre-filter read them; the corner was asked for earlier).
const PREFETCH_FAR: usize = 4;
const PREFETCH_NEAR: usize = 2;

impl Decimator<'_> {
    /// Takes collapses from `heap` one at a time until the target is reached or nothing is
    /// left; returns how many were applied. What is left in `heap` is stale or above the
    /// target: the caller clears it (to reuse its memory) or drops it.
    pub(super) fn collapse_greedy(
        &mut self,
        heap: &mut BucketQueue<Entry>,
        progress: &dyn Progress,
    ) -> u64 {
        let target = self.s.target_triangles;
        let mut collapses = 0u64;
        let mut sc = Scratch::default();
        let mut changed = Vec::new();
        let mut fan = Vec::new();
        // A collapse removes up to two triangles: stop while at least the target is left.
        while self.live >= target + 2 {
            self.prefetch_next(heap);
            let Some(e) = heap.pop() else { break };
            if !self.current(&e) {
                continue;
            }
            debug_assert!(
                self.plan(e.h)
                    .is_ok_and(|(p, c)| p == e.p && c as f32 == e.cost),
                "a stale planned placement"
            );
            // The batches' pre-filter (`Decimator::prepare`), before the fans are walked.
            let (u, v) = (self.t.vert[e.h as usize], self.t.target(e.h));
            let area = self.quad[u as usize].area() + self.quad[v as usize].area();
            if e.cost as f64 > PREFILTER * self.s.tol_in2 * area {
                self.count(Reject::TolIn);
                continue;
            }
            self.t.fan(u, &mut sc.fan_u);
            self.t.fan(v, &mut sc.fan_v);
            if let Err(r) = self.check(e.h, e.p, &mut sc) {
                self.count(r);
                continue;
            }
            changed.clear();
            self.apply(e.h, e.p, &sc, &mut changed);
            collapses += 1;
            if collapses.is_multiple_of(4096) {
                progress.advance(8192);
            }
            for &w in &changed {
                self.rank_at(w, &mut fan, heap);
            }
        }
        collapses
    }

    /// Asks for what the pops a few entries ahead read first (entries come out of the queue in
    /// cost order, scattered over the chunk).
    #[inline]
    fn prefetch_next(&self, heap: &BucketQueue<Entry>) {
        if let Some(e) = heap.peek(PREFETCH_FAR) {
            prefetch(&self.t.vert, e.h as usize);
        }
        if let Some(e) = heap.peek(PREFETCH_NEAR) {
            for x in [self.t.vert[e.h as usize], self.t.target(e.h)] {
                let x = x as usize; // `NONE` is out of range: no prefetch
                prefetch(&self.vs, x);
                prefetch_span(&self.quad, x, std::mem::size_of::<Quadric>());
            }
        }
    }

    /// Ranks every edge at `w` again into `heap`, as `Decimator::rank_around` does for a
    /// batch's survivors (in the order of `w`'s fan).
    fn rank_at(&self, w: u32, fan: &mut Vec<u32>, heap: &mut BucketQueue<Entry>) {
        self.t.fan(w, fan);
        // The neighbours' quadrics and stamps are cold (the check read only their positions):
        // asked for together, their misses overlap.
        for &g in fan.iter() {
            let x = self.t.target(g) as usize;
            prefetch_span(&self.quad, x, std::mem::size_of::<Quadric>());
            prefetch(&self.vs, x);
        }
        for &g in fan.iter() {
            if let Some(e) = self.entry(g) {
                heap.push(e.key, e);
            }
            let inc = prev(g);
            if self.t.opp[inc as usize] == NONE
                && let Some(e) = self.entry(inc)
            {
                heap.push(e.key, e);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::super::{Decimator, Input, Outcome, Settings, bed_plane};
    use crate::collapse::tests::{bumpy_sphere, run_for_test, settings_for_test};
    use solidtex_mesh::topology::analyze;
    use solidtex_mesh::{Mesh, NoProgress};

    /// The greedy loop over the whole of `input` (as a chunk runs it over its own part).
    fn greedy(input: &Mesh, side: &Input, s: Settings) -> Outcome {
        let frozen = vec![false; input.positions.len()];
        let mut d = Decimator::new(input, side, s, &frozen, bed_plane(input, s));
        let mut heap = d.rank_edges(|_, _| true);
        let collapses = d.collapse_greedy(&mut heap, &NoProgress);
        d.finish(collapses)
    }

    /// The chunk's ranking on its own thread fills the same queue as the parallel one: the
    /// same entries pop in the same order (with the bed plane locked, so some edges have no
    /// entry). Fails if it skips an edge, ranks one twice or pushes in another order.
    #[test]
    fn ranking_here_fills_the_same_queue() {
        let input = bumpy_sphere(48, 24);
        let side = Input::new(&input);
        let s = settings_for_test(0.004, 0.004, 0.02, false);
        let frozen = vec![false; input.positions.len()];
        let d = Decimator::new(&input, &side, s, &frozen, bed_plane(&input, s));
        let (mut a, mut b) = (d.rank_edges(|_, _| true), crate::queue::BucketQueue::new());
        d.rank_edges_here(&mut b);
        let mut n = 0;
        loop {
            let (x, y) = (a.pop(), b.pop());
            match (x, y) {
                (Some(x), Some(y)) => {
                    assert_eq!((x.h, x.key.to_bits()), (y.h, y.key.to_bits()), "pop {n}");
                    n += 1;
                }
                (None, None) => break,
                _ => panic!("one queue ends at pop {n}"),
            }
        }
        assert!(n > input.triangles.len(), "{n} entries");
    }

    /// One collapse at a time reduces as far as the batches do (the same rules, in the serial
    /// order the batches approximate), inside the budget by an independent measure, closed,
    /// with two triangles gone per collapse. (The debug build's checks of the samples and
    /// classes run at the end of the loop.) Fails if the survivors' edges are not ranked again
    /// (the loop ends with the first ranking's entries, most of them stale by then) or if the
    /// pre-filter refuses what the batches' accepts.
    #[test]
    fn greedy_reduces_like_the_batches() {
        let input = bumpy_sphere(96, 48);
        let side = Input::new(&input);
        let s = settings_for_test(0.004, 0.004, 0.02, false);
        let batches = run_for_test(&input, &side, s);
        let one = greedy(&input, &side, s);
        let n = input.triangles.len();
        let (a, b) = (one.mesh.triangles.len(), batches.mesh.triangles.len());
        assert!(b < n / 3, "batches: {b} of {n} left");
        assert!(50 * a.abs_diff(b) <= b, "greedy {a}, batches {b}");
        assert_eq!(n - a, 2 * one.collapses as usize);
        assert!(one.bound <= 0.004 * (1.0 + 1e-6), "bound {}", one.bound);
        let h = crate::hausdorff(&one.mesh, &input, 0.01);
        assert!(h.a_to_b.max(h.b_to_a) <= 0.0045, "{h:?}");
        assert!(analyze(&one.mesh).watertight);
    }

    /// With a target count the loop stops at it (a collapse removes two triangles): fails if
    /// the loop ignores the count or goes below it.
    #[test]
    fn greedy_stops_at_the_target() {
        let input = bumpy_sphere(96, 48);
        let side = Input::new(&input);
        let target = 40 * input.triangles.len() / 100 + 1;
        let s = Settings {
            target_triangles: target,
            ..settings_for_test(0.004, 0.004, 0.02, false)
        };
        let left = greedy(&input, &side, s).mesh.triangles.len();
        assert!(
            left == target || left == target + 1,
            "{left}, target {target}"
        );
    }
}

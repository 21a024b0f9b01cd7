//! Batches of collapses with disjoint regions: gathered from the queue, checked in parallel,
//! applied in order.

use glam::Vec3;
use rayon::prelude::*;

use super::check::Scratch;
use super::{BATCH, Decimator, Entry, PREFILTER, Reject};
use crate::prefetch::{prefetch, prefetch_span};
use crate::quadric::Quadric;
use crate::queue::BucketQueue;
use crate::table::{NONE, prev};

/// Vertices claimed by the collapses of the current batch (a stamp per vertex), and the ends of
/// the entries popped in the current round of a gather (another stamp).
pub(super) struct Claims {
    stamp: Vec<u32>,
    now: u32,
    pending: Vec<u32>,
    round: u32,
}

impl Claims {
    pub(super) fn new(n: usize) -> Self {
        Claims {
            stamp: vec![0; n],
            now: 0,
            pending: vec![0; n],
            round: 0,
        }
    }

    /// Starts a new batch.
    fn next_batch(&mut self) {
        self.now = self.now.wrapping_add(1);
        if self.now == 0 {
            self.stamp.fill(0);
            self.now = 1;
        }
    }

    /// Starts a new round of pops.
    fn next_round(&mut self) {
        self.round = self.round.wrapping_add(1);
        if self.round == 0 {
            self.pending.fill(0);
            self.round = 1;
        }
    }

    /// Whether the edge `u`–`v` may still join the batch: neither end is claimed by it or is an
    /// end of an entry popped in this round (either way their regions would overlap). If so,
    /// both ends are marked for the round.
    fn admit(&mut self, u: u32, v: u32) -> bool {
        let busy =
            |x: u32| self.stamp[x as usize] == self.now || self.pending[x as usize] == self.round;
        if busy(u) || busy(v) {
            return false;
        }
        self.pending[u as usize] = self.round;
        self.pending[v as usize] = self.round;
        true
    }

    /// Whether a vertex of `region` is claimed by the current batch already.
    fn overlaps(&self, region: &[u32]) -> bool {
        region.iter().any(|&x| self.stamp[x as usize] == self.now)
    }

    /// Claims `region` for the current batch unless part of it is claimed already.
    fn take(&mut self, region: &[u32]) -> bool {
        let now = self.now;
        let free = !self.overlaps(region);
        if free {
            for &x in region {
                self.stamp[x as usize] = now;
            }
        }
        free
    }
}

/// A popped entry prepared for its claim (in parallel): whether the pre-filter passed, the fans
/// of its ends and its region, or whether the region overlaps a claim of an earlier round
/// (then the second fan is not walked).
#[derive(Default)]
pub(super) struct Prep {
    entry: Option<Entry>,
    prefiltered: bool,
    overlaps: bool,
    fan_u: Vec<u32>,
    fan_v: Vec<u32>,
    region: Vec<u32>,
}

impl Decimator<'_> {
    /// Fills `batch` with the cheapest current collapses (placement planned, pre-filter passed)
    /// whose regions do not overlap; entries that overlap one already taken go back into the
    /// queue. The fans of each taken edge's ends are left in its slot of `scratch`.
    ///
    /// Entries are popped as many at a time as the batch has free slots and prepared in
    /// parallel (placement, fans, region: reads only); the claims are then made one after the
    /// other in the order of the queue, so the batch is the one a serial loop would gather.
    pub(super) fn gather(
        &mut self,
        heap: &mut BucketQueue<Entry>,
        batch: &mut Vec<(u32, Vec3)>,
        deferred: &mut Vec<Entry>,
        claimed: &mut Claims,
        scratch: &mut [Scratch],
        preps: &mut [Prep],
    ) {
        batch.clear();
        claimed.next_batch();
        loop {
            let free = BATCH - batch.len();
            let mut n = 0;
            claimed.next_round();
            while n < free {
                self.prefetch_ahead(heap, claimed);
                let Some(e) = heap.pop() else { break };
                if !self.current(&e) {
                    continue;
                }
                // An entry sharing an end with a claimed or popped one would overlap it: defer
                // it before paying for its preparation (edges around one survivor come out of
                // the queue together).
                if claimed.admit(self.t.vert[e.h as usize], self.t.target(e.h)) {
                    preps[n].entry = Some(e);
                    n += 1;
                } else {
                    deferred.push(e);
                }
            }
            if n == 0 {
                break;
            }
            let (this, claims) = (&*self, &*claimed);
            preps[..n]
                .par_iter_mut()
                .with_min_len(8)
                .for_each(|prep| this.prepare(prep, claims));
            for prep in &mut preps[..n] {
                let e = prep.entry.take().expect("prepared entry");
                if !prep.prefiltered {
                    self.count(Reject::TolIn);
                    continue;
                }
                if !prep.overlaps && claimed.take(&prep.region) {
                    let sc = &mut scratch[batch.len()];
                    std::mem::swap(&mut sc.fan_u, &mut prep.fan_u);
                    std::mem::swap(&mut sc.fan_v, &mut prep.fan_v);
                    batch.push((e.h, e.p));
                } else {
                    deferred.push(e);
                }
            }
            if batch.len() == BATCH {
                break;
            }
        }
        for e in deferred.drain(..) {
            heap.push(e.key, e);
        }
    }

    /// Asks for what the pops a few entries ahead will read: the corner of one
    /// `PREFETCH_FAR` pops ahead, and the version stamps and claims of the ends of one
    /// `PREFETCH_NEAR` ahead (its corner was asked for earlier). Entries come out of the queue
    /// in cost order, scattered over the mesh, and each pop's test waits on two dependent
    /// loads otherwise.
    #[inline]
    fn prefetch_ahead(&self, heap: &BucketQueue<Entry>, claims: &Claims) {
        if let Some(e) = heap.peek(PREFETCH_FAR) {
            prefetch(&self.t.vert, e.h as usize);
        }
        if let Some(e) = heap.peek(PREFETCH_NEAR) {
            for x in [self.t.vert[e.h as usize], self.t.target(e.h)] {
                let x = x as usize; // `NONE` is out of range: no prefetch
                prefetch(&self.vs, x);
                prefetch(&claims.stamp, x);
                prefetch(&claims.pending, x);
            }
        }
    }

    /// Runs the pre-filter on the planned placement of the entry of `prep` (current, so its
    /// plan still holds) and collects the fans of its ends and its region (both ends and their
    /// neighbours). Claims only grow within a batch, so a region that overlaps those of the
    /// earlier rounds (`claims`, read-only here) would be deferred by its claim anyway: the
    /// first end's neighbours are tested before the second fan is walked (on the 0.2 mm scales
    /// cube 79 k of 136 k preparations were for entries then deferred).
    fn prepare(&self, prep: &mut Prep, claims: &Claims) {
        let e = prep.entry.expect("entry to prepare");
        debug_assert!(
            self.plan(e.h)
                .is_ok_and(|(p, c)| p == e.p && c as f32 == e.cost),
            "a stale planned placement"
        );
        let (h, cost) = (e.h, e.cost as f64);
        // Cheap pre-filter: when the new vertex's mean squared distance to the planes of the
        // faces it stands for exceeds the budget, the sample check would almost surely fail.
        let (u, v) = (self.t.vert[h as usize], self.t.target(h));
        let area = self.quad[u as usize].area() + self.quad[v as usize].area();
        prep.prefiltered = cost <= PREFILTER * self.s.tol_in2 * area;
        if !prep.prefiltered {
            return;
        }
        // Each triangle of a fan gives its two other corners; the end is a neighbour's.
        prep.region.clear();
        self.t.fan(u, &mut prep.fan_u);
        for &g in prep.fan_u.iter() {
            prep.region
                .extend([self.t.target(g), self.t.vert[prev(g) as usize]]);
        }
        prep.overlaps = claims.overlaps(&prep.region);
        if prep.overlaps {
            return;
        }
        self.t.fan(v, &mut prep.fan_v);
        for &g in prep.fan_v.iter() {
            prep.region
                .extend([self.t.target(g), self.t.vert[prev(g) as usize]]);
        }
    }

    /// Re-ranks every edge of the `survivors` of a batch (in parallel), pushing the entries in
    /// the order of the survivors and their fans (the queue is last in, first out per bucket).
    ///
    /// Survivors go in chunks, each with one fan and one entry list: a list per survivor and a
    /// flattening collect cost more than the planning of a small batch.
    pub(super) fn rank_around(&self, survivors: &[u32], heap: &mut BucketQueue<Entry>) {
        let lists: Vec<Vec<Entry>> = survivors
            .par_chunks(RANK_CHUNK)
            .map(|chunk| {
                let mut own = Vec::new();
                let mut out = Vec::with_capacity(8 * chunk.len());
                for &v in chunk {
                    self.t.fan(v, &mut own);
                    // The neighbours' quadrics and stamps are cold (the check read only their
                    // positions): asked for together, their misses overlap.
                    for &g in own.iter() {
                        let w = self.t.target(g) as usize;
                        prefetch_span(&self.quad, w, std::mem::size_of::<Quadric>());
                        prefetch(&self.vs, w);
                    }
                    for &g in own.iter() {
                        out.extend(self.entry(g));
                        let inc = prev(g);
                        if self.t.opp[inc as usize] == NONE {
                            out.extend(self.entry(inc));
                        }
                    }
                }
                out
            })
            .collect();
        for e in lists.into_iter().flatten() {
            heap.push(e.key, e);
        }
    }
}

/// How far ahead in the queue `Decimator::prefetch_ahead` asks for an entry's corner, and for
/// its ends' stamps.
const PREFETCH_FAR: usize = 8;
const PREFETCH_NEAR: usize = 4;

/// Survivors ranked by one task of [`Decimator::rank_around`].
const RANK_CHUNK: usize = 8;

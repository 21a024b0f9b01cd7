//! Batches of collapses with disjoint regions: gathered from the queue, checked in parallel,
//! applied in order.

use glam::Vec3;
use rayon::prelude::*;

use super::check::Scratch;
use super::{BATCH, Decimator, Entry, PREFILTER, Reject};
use crate::queue::BucketQueue;
use crate::table::{NONE, prev};

/// Vertices claimed by the collapses of the current batch (a stamp per vertex).
pub(super) struct Claims {
    stamp: Vec<u32>,
    now: u32,
    /// Scratch: the region of the collapse being claimed.
    region: Vec<u32>,
}

impl Claims {
    pub(super) fn new(n: usize) -> Self {
        Claims {
            stamp: vec![0; n],
            now: 0,
            region: Vec::new(),
        }
    }
}

impl Decimator<'_> {
    /// Fills `batch` with the cheapest current collapses (placement planned, pre-filter passed)
    /// whose regions do not overlap; entries that overlap one already taken go back into the
    /// queue. The fans of each taken edge's ends are left in its slot of `scratch`.
    pub(super) fn gather(
        &mut self,
        heap: &mut BucketQueue<Entry>,
        batch: &mut Vec<(u32, Vec3)>,
        deferred: &mut Vec<Entry>,
        claimed: &mut Claims,
        scratch: &mut [Scratch],
    ) {
        batch.clear();
        claimed.now = claimed.now.wrapping_add(1);
        if claimed.now == 0 {
            claimed.stamp.fill(0);
            claimed.now = 1;
        }
        while batch.len() < BATCH {
            let Some(e) = heap.pop() else { break };
            if !self.current(&e) {
                continue;
            }
            let Ok((p, cost)) = self.plan(e.h) else {
                continue;
            };
            // Cheap pre-filter: when the new vertex's mean squared distance to the planes of the
            // faces it stands for exceeds the budget, the sample check would almost surely fail.
            let (u, v) = (
                self.t.vert[e.h as usize] as usize,
                self.t.target(e.h) as usize,
            );
            if cost > PREFILTER * self.s.tol_in2 * (self.quad[u].area() + self.quad[v].area()) {
                self.count(Reject::TolIn);
                continue;
            }
            let sc = &mut scratch[batch.len()];
            if self.claim(e.h, claimed, &mut sc.fan_u, &mut sc.fan_v) {
                batch.push((e.h, p));
            } else {
                deferred.push(e);
            }
        }
        for e in deferred.drain(..) {
            heap.push(e.key, e);
        }
    }

    /// Claims the region of the collapse of `h` (both ends and their neighbours) for the
    /// batch, unless a collapse already in the batch claimed part of it; the fans of the ends
    /// go to `fan_u` and `fan_v`.
    fn claim(
        &mut self,
        h: u32,
        claimed: &mut Claims,
        fan_u: &mut Vec<u32>,
        fan_v: &mut Vec<u32>,
    ) -> bool {
        let (u, v) = (self.t.vert[h as usize], self.t.target(h));
        claimed.region.clear();
        self.t.fan(u, fan_u);
        self.t.fan(v, fan_v);
        // Each triangle of a fan gives its two other corners; the end is a neighbour's.
        for &g in fan_u.iter().chain(fan_v.iter()) {
            claimed
                .region
                .extend([self.t.target(g), self.t.vert[prev(g) as usize]]);
        }
        let now = claimed.now;
        let free = claimed
            .region
            .iter()
            .all(|&x| claimed.stamp[x as usize] != now);
        if free {
            for &x in &claimed.region {
                claimed.stamp[x as usize] = now;
            }
        }
        free
    }

    /// Re-ranks every edge of the `survivors` of a batch (in parallel).
    pub(super) fn rank_around(&self, survivors: &[u32], heap: &mut BucketQueue<Entry>) {
        let entries: Vec<Entry> = survivors
            .par_iter()
            .map_init(Vec::new, |own, &v| {
                self.t.fan(v, own);
                let mut out = Vec::with_capacity(own.len() + 1);
                for &g in own.iter() {
                    out.extend(self.entry(g));
                    let inc = prev(g);
                    if self.t.opp[inc as usize] == NONE {
                        out.extend(self.entry(inc));
                    }
                }
                out
            })
            .flatten_iter()
            .collect();
        for e in entries {
            heap.push(e.key, e);
        }
    }
}

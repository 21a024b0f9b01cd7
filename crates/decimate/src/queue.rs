//! A bucketed priority queue over non-negative `f32` costs.
//!
//! Buckets are the top 16 bits of the cost's IEEE bits (sign, exponent and 7 mantissa bits),
//! which order like the costs themselves, so popping the lowest non-empty bucket gives the
//! cheapest entries to within 1 % of relative cost; inside a bucket the order is last in, first
//! out. Pushes and pops are O(1) amortised with sequential memory access, where a binary heap of
//! millions of entries pays a cache miss per level.

/// Bucket count: every finite non-negative `f32` has a bucket.
const BUCKETS: usize = 1 << 15;

/// The queue.
#[derive(Debug)]
pub struct BucketQueue<T> {
    buckets: Vec<Vec<T>>,
    cursor: usize,
}

impl<T> BucketQueue<T> {
    /// An empty queue.
    pub fn new() -> Self {
        BucketQueue {
            buckets: (0..BUCKETS).map(|_| Vec::new()).collect(),
            cursor: BUCKETS,
        }
    }

    /// Empties the queue, keeping every bucket's memory: a queue used again for a similar job
    /// (the next chunk on the same thread) then pushes into pages it has already touched
    /// instead of growing fresh buckets (docs/decimate.md, session 18).
    pub fn clear(&mut self) {
        for b in &mut self.buckets[self.cursor.min(BUCKETS)..] {
            b.clear();
        }
        self.cursor = BUCKETS;
    }

    fn bucket(cost: f32) -> usize {
        // Negative zero, NaN and infinity land in the first or last bucket.
        let bits = if cost > 0.0 { cost.to_bits() } else { 0 };
        ((bits >> 16) as usize).min(BUCKETS - 1)
    }

    /// Adds `item` with `cost`.
    pub fn push(&mut self, cost: f32, item: T) {
        let b = Self::bucket(cost);
        self.buckets[b].push(item);
        self.cursor = self.cursor.min(b);
    }

    /// The entry that `pop` returns `k + 1` calls from now (`peek(0)` is the next one) if no
    /// push comes between, when the current bucket holds it; `None` otherwise. For prefetching
    /// what the next entries point to.
    #[inline]
    pub fn peek(&self, k: usize) -> Option<&T> {
        let b = self.buckets.get(self.cursor)?;
        b.len().checked_sub(k + 1).map(|i| &b[i])
    }

    /// Removes an entry of (nearly) the lowest cost.
    pub fn pop(&mut self) -> Option<T> {
        while self.cursor < BUCKETS {
            if let Some(x) = self.buckets[self.cursor].pop() {
                return Some(x);
            }
            self.cursor += 1;
        }
        None
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pops_in_cost_order_to_one_percent() {
        let mut q = BucketQueue::new();
        let costs = [5.0f32, 0.0, 1e-9, 3.0, 1e6, 2.0, 2.001, 0.5];
        for (i, &c) in costs.iter().enumerate() {
            q.push(c, i);
        }
        let mut last = -1.0f32;
        let mut n = 0;
        while let Some(i) = q.pop() {
            assert!(costs[i] >= last * 0.99, "{} after {last}", costs[i]);
            last = costs[i];
            n += 1;
            if n == 3 {
                q.push(0.1, 99); // a push below the current cost is popped next
                assert_eq!(q.pop(), Some(99));
            }
        }
        assert_eq!(n, costs.len());
    }

    /// A cleared queue pops nothing, and then what it is given as a new queue would: the
    /// entries left behind (above and below the cursor) are gone. Fails if `clear` leaves a
    /// bucket or the cursor behind.
    #[test]
    fn a_cleared_queue_is_a_new_queue() {
        let mut q = BucketQueue::new();
        for i in 0..50 {
            q.push((i % 7) as f32 * 0.25, i);
        }
        for _ in 0..10 {
            q.pop();
        }
        q.clear();
        assert_eq!(q.pop(), None);
        assert_eq!(q.peek(0), None);
        let mut fresh = BucketQueue::new();
        for i in 100..140 {
            let c = ((i * 13) % 11) as f32 * 0.5;
            q.push(c, i);
            fresh.push(c, i);
        }
        assert_eq!(q.peek(0), fresh.peek(0));
        while let Some(x) = fresh.pop() {
            assert_eq!(q.pop(), Some(x));
        }
        assert_eq!(q.pop(), None);
    }

    /// `peek(k)` is what the `k + 1`-th pop returns while the bucket lasts, then `None`.
    #[test]
    fn peek_sees_the_next_pops_of_the_bucket() {
        let mut q = BucketQueue::new();
        for i in 0..5 {
            q.push(1.0, i);
        }
        q.push(2.0, 99);
        assert_eq!(q.pop(), Some(4));
        let ahead: Vec<Option<i32>> = (0..5).map(|k| q.peek(k).copied()).collect();
        assert_eq!(ahead, [Some(3), Some(2), Some(1), Some(0), None]);
        for &next in &ahead[..4] {
            assert_eq!(q.pop(), next);
        }
        assert_eq!(q.pop(), Some(99));
        assert_eq!(q.peek(0), None);
    }
}

//! The BVH self-join: every pair of leaves with overlapping boxes, split into independent
//! node-pair tasks for rayon. Behind the mesh self-intersection scan (`crate::intersect`) and
//! [`TriangleBvh::overlapping_pairs`].

use rayon::prelude::*;

use super::{Stack, TriangleBvh, triangle_aabb};

/// Leaves up to this many triangles have their boxes computed once per leaf pair.
const LEAF_BOXES: usize = 16;
use crate::Vec3;

impl TriangleBvh {
    /// Independent node pairs covering the BVH self-join: every pair of leaves with overlapping
    /// boxes (and every leaf with itself) is reached from exactly one task by [`Self::self_join`].
    /// Expanded breadth-first until there are about `want` tasks, for parallel work.
    pub(crate) fn self_join_tasks(&self, want: usize) -> Vec<(u32, u32)> {
        let nodes = &self.bvh.nodes;
        if nodes.is_empty() {
            return Vec::new();
        }
        let mut tasks = vec![(0u32, 0u32)];
        let mut done = Vec::new(); // leaf–leaf pairs cannot be split further
        while !tasks.is_empty() && tasks.len() + done.len() < want {
            let mut next = Vec::with_capacity(tasks.len() * 3);
            for (a, b) in tasks {
                if !self.split_pair(a, b, |p| next.push(p)) {
                    done.push((a, b));
                }
            }
            tasks = next;
        }
        tasks.extend(done);
        tasks
    }

    /// Pushes the children pairs of node pair `(a, b)` that may hold overlapping leaves; `false`
    /// if the pair is a leaf pair (nothing to split).
    #[inline]
    fn split_pair(&self, a: u32, b: u32, mut push: impl FnMut((u32, u32))) -> bool {
        let nodes = &self.bvh.nodes;
        let (na, nb) = (&nodes[a as usize], &nodes[b as usize]);
        if a == b {
            if na.is_leaf() {
                return false;
            }
            let (l, r) = (na.first_index, na.first_index + 1);
            push((l, l));
            push((r, r));
            if nodes[l as usize]
                .aabb()
                .intersect_aabb(nodes[r as usize].aabb())
            {
                push((l, r));
            }
            return true;
        }
        if na.is_leaf() && nb.is_leaf() {
            return false;
        }
        // Split the node with the larger box (a leaf is never split).
        let split_a =
            nb.is_leaf() || (!na.is_leaf() && na.aabb().half_area() >= nb.aabb().half_area());
        let (keep, split) = if split_a { (nb, na) } else { (na, nb) };
        let keep_i = if split_a { b } else { a };
        for c in [split.first_index, split.first_index + 1] {
            if nodes[c as usize].aabb().intersect_aabb(keep.aabb()) {
                push(if split_a { (c, keep_i) } else { (keep_i, c) });
            }
        }
        true
    }

    /// Runs the self-join below node pair `(a, b)` (from [`Self::self_join_tasks`]): calls
    /// `f(first0, count0, first1, count1)` for every pair of leaves with overlapping boxes, once
    /// per unordered pair; a leaf paired with itself comes as `first0 == first1`. Stops early
    /// when `stop()` turns true.
    pub(crate) fn self_join(
        &self,
        a: u32,
        b: u32,
        stop: impl Fn() -> bool,
        mut f: impl FnMut(u32, u32, u32, u32),
    ) {
        let nodes = &self.bvh.nodes;
        let mut stack: Stack<(u32, u32)> = Stack::new();
        stack.push((a, b));
        let mut steps = 0u32;
        while let Some((a, b)) = stack.pop() {
            if !self.split_pair(a, b, |p| stack.push(p)) {
                let (na, nb) = (&nodes[a as usize], &nodes[b as usize]);
                f(na.first_index, na.prim_count, nb.first_index, nb.prim_count);
                steps += 1;
                if steps.is_multiple_of(1024) && stop() {
                    return;
                }
            }
        }
    }

    /// Every pair of distinct triangles of the BVH whose exact (unpadded) boxes overlap, each
    /// unordered pair once, as `f(i, j, corners_i, corners_j)` with original triangle indices;
    /// collects what `f` returns. A parallel self-join over node pairs: cheaper than one box
    /// query per triangle, which meets every pair twice.
    pub fn overlapping_pairs<T: Send>(
        &self,
        f: impl Fn(u32, u32, &[Vec3; 3], &[Vec3; 3]) -> Option<T> + Sync,
    ) -> Vec<T> {
        let tasks = self.self_join_tasks(4 * 64 * rayon::current_num_threads());
        let ids = &self.bvh.primitive_indices;
        tasks
            .par_iter()
            .fold(Vec::new, |mut out, &(a, b)| {
                self.self_join(
                    a,
                    b,
                    || false,
                    |first0, count0, first1, count1| {
                        // The second leaf's boxes once, not once per triangle of the first.
                        let mut boxes = [(Vec3::ZERO, Vec3::ZERO); LEAF_BOXES];
                        let cached = count1 as usize <= LEAF_BOXES;
                        if cached {
                            for (k, b) in boxes.iter_mut().take(count1 as usize).enumerate() {
                                *b = triangle_aabb(&self.corners[first1 as usize + k]);
                            }
                        }
                        for s0 in first0..first0 + count0 {
                            let c0 = &self.corners[s0 as usize];
                            let (lo0, hi0) = triangle_aabb(c0);
                            let start = if first1 == first0 { s0 + 1 } else { first1 };
                            for s1 in start..first1 + count1 {
                                let c1 = &self.corners[s1 as usize];
                                let (lo1, hi1) = if cached {
                                    boxes[(s1 - first1) as usize]
                                } else {
                                    triangle_aabb(c1)
                                };
                                if lo1.cmple(hi0).all() && hi1.cmpge(lo0).all() {
                                    out.extend(f(ids[s0 as usize], ids[s1 as usize], c0, c1));
                                }
                            }
                        }
                    },
                );
                out
            })
            .reduce(Vec::new, |mut a, mut b| {
                a.append(&mut b);
                a
            })
    }
}

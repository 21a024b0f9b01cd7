//! A linear BVH in Morton order: the cheap builder behind [`TriangleBvh::build_morton`] and
//! [`TriangleBvh::build_subset`].
//!
//! Passes: triangle centroids → Morton codes on the centroids' box (21 bits per axis at most,
//! fewer when the slot index needs the bits: code and index share one `u64` sort key) → one
//! parallel sort → top-down split of the sorted range at the highest differing code bit (the
//! spatial median of the cell, Karras 2012), leaves of at most [`LEAF`] triangles → leaf boxes
//! (padded like `TriangleBvh::build`'s), inner boxes in one reverse sweep.
//!
//! Why: obvhs' PLOC build plus its leaf collapser costs ≈ 0.85 s CPU for 2 M triangles, of which
//! the collapse is about half; one sort and a linear sweep cost ≈ 0.2 s. The tree is what a PLOC
//! with search distance 1 starts from, without the agglomeration: boxes are looser. Measured in
//! `examples/bench_check.rs`: the self-join costs the same, closest-point queries up to ≈ 1.8×
//! more on a sphere. Children are emitted after their
//! parent and next to each other, the layout obvhs' traversal and refit expect.
//!
//! [`TriangleBvh::build_morton`]: super::TriangleBvh::build_morton
//! [`TriangleBvh::build_subset`]: super::TriangleBvh::build_subset

use glam::{Vec3, Vec3A};
use obvhs::{aabb::Aabb as BAabb, bvh2::Bvh2, bvh2::node::Bvh2Node};
use rayon::prelude::*;

use super::padded_aabb;
use crate::order::spread;

/// Most triangles per leaf (as `TriangleBvh::build`'s preset).
const LEAF: u32 = 4;

/// Builds the tree over `corners` (triangle `ids[i]` has corners `corners[i]`); returns it with
/// the corners in slot order.
pub(super) fn build(corners: Vec<[Vec3; 3]>, ids: &[u32]) -> (Bvh2, Vec<[Vec3; 3]>) {
    let n = corners.len();
    if n == 0 {
        return (Bvh2::default(), corners);
    }
    let centroid = |c: &[Vec3; 3]| (c[0] + c[1] + c[2]) / 3.0;
    let (lo, hi) = corners
        .par_iter()
        .map(|c| {
            let m = centroid(c);
            (m, m)
        })
        .reduce(
            || (Vec3::INFINITY, Vec3::NEG_INFINITY),
            |a, b| (a.0.min(b.0), a.1.max(b.1)),
        );
    // The slot index lives in the low bits of the key; the code gets the rest (per axis).
    let index_bits = usize::BITS - (n - 1).max(1).leading_zeros();
    let axis_bits = ((64 - index_bits) / 3).min(21);
    let cells = ((1u64 << axis_bits) - 1) as f32;
    let scale = (hi - lo).max(Vec3::splat(f32::MIN_POSITIVE)).recip() * cells;
    let mut keys: Vec<u64> = corners
        .par_iter()
        .enumerate()
        .map(|(i, c)| {
            let q = ((centroid(c) - lo) * scale).clamp(Vec3::ZERO, Vec3::splat(cells));
            let code = spread(q.x as u64) | spread(q.y as u64) << 1 | spread(q.z as u64) << 2;
            code << index_bits | i as u64
        })
        .collect();
    keys.par_sort_unstable();
    let mask = (1u64 << index_bits) - 1;
    let codes: Vec<u64> = keys.par_iter().map(|k| k >> index_bits).collect();
    let order: Vec<u32> = keys.par_iter().map(|k| (k & mask) as u32).collect();
    drop(keys);
    let (mut nodes, max_depth) = topology(&codes);
    let slot_corners: Vec<[Vec3; 3]> = order.par_iter().map(|&i| corners[i as usize]).collect();
    drop(corners);
    nodes.par_iter_mut().filter(|n| n.is_leaf()).for_each(|n| {
        let mut b = BAabb::INVALID;
        for s in n.first_index..n.first_index + n.prim_count {
            b = b.union(&padded_aabb(&slot_corners[s as usize]));
        }
        n.set_aabb(b);
    });
    let mut bvh = Bvh2 {
        nodes,
        primitive_indices: order.par_iter().map(|&i| ids[i as usize]).collect(),
        children_are_ordered_after_parents: true,
        max_depth: max_depth.max(obvhs::bvh2::DEFAULT_MAX_STACK_DEPTH),
        ..Bvh2::default()
    };
    bvh.refit_all();
    (bvh, slot_corners)
}

/// The tree shape over sorted `codes`: node 0 is the root, an inner node's children sit at
/// `first_index` and `first_index + 1`, after it. Leaf boxes are left empty. Returns the nodes
/// and the depth.
fn topology(codes: &[u64]) -> (Vec<Bvh2Node>, usize) {
    let empty = BAabb::new(Vec3A::ZERO, Vec3A::ZERO);
    let mut nodes = Vec::with_capacity(codes.len() / 2 + 1);
    nodes.push(Bvh2Node::new(empty, 0, 0));
    let mut stack = vec![(0usize, 0u32, codes.len() as u32, 1usize)];
    let mut max_depth = 1;
    while let Some((i, lo, hi, depth)) = stack.pop() {
        max_depth = max_depth.max(depth);
        if hi - lo <= LEAF {
            nodes[i] = Bvh2Node::new(empty, hi - lo, lo);
            continue;
        }
        let (a, b) = (codes[lo as usize], codes[hi as usize - 1]);
        let split = if a == b {
            lo + (hi - lo) / 2
        } else {
            // Sorted: the codes sharing `a`'s prefix down to the highest differing bit come first.
            let bit = 63 - (a ^ b).leading_zeros();
            let run = &codes[lo as usize..hi as usize];
            lo + run.partition_point(|&x| (x ^ a) >> bit == 0) as u32
        };
        let c = nodes.len();
        nodes.push(Bvh2Node::new(empty, 0, 0));
        nodes.push(Bvh2Node::new(empty, 0, 0));
        nodes[i] = Bvh2Node::new(empty, 0, c as u32);
        stack.push((c + 1, split, hi, depth + 1));
        stack.push((c, lo, split, depth + 1));
    }
    (nodes, max_depth)
}

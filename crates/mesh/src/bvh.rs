//! A bounding volume hierarchy over the triangles of a [`Mesh`], with the spatial queries the
//! stages need: closest point (remesh projection, decimation distance bounds), ray cast (wall
//! thickness), box overlap (intersection candidates).
//!
//! Two builders fill obvhs' binary BVH layout: [`TriangleBvh::build`] (obvhs' PLOC with its leaf
//! collapse) and [`TriangleBvh::build_morton`] / [`TriangleBvh::build_subset`] (a Morton-order
//! linear BVH, `bvh/morton.rs`). obvhs has no closest-point query, so that one is a
//! branch-and-bound walk over its public nodes: children are visited nearest box first, and a
//! subtree is skipped when its box is farther than the best triangle found so far.
//!
//! Guarantees:
//! - [`TriangleBvh::closest_point`] returns a point of minimum distance over all triangles (up to
//!   `f64` rounding of the per-triangle closest point, ~1e-15 relative): node boxes are padded
//!   outwards, so pruning never drops a closer triangle.
//! - [`TriangleBvh::for_each_in_aabb`] reports exactly the triangles whose (exact, unpadded)
//!   bounding box overlaps the query box, boundaries included, each once.
//! - [`TriangleBvh::ray_cast`] reports the nearest hit found by a Möller–Trumbore test in `f64`;
//!   a ray through a shared edge or vertex hits at least one of the triangles except in
//!   pathological rounding cases (the test is accurate, not exact).
//!
//! The BVH owns a copy of the triangle corners in BVH order (for locality); it describes the mesh
//! as it was at [`TriangleBvh::build`] (or the last [`TriangleBvh::refit`]). It is `Send + Sync`:
//! queries take `&self` and run from many rayon threads at once.
//!
//! Cost (2 M triangles, release, loaded 2-core machine, `examples/bench_check.rs`, CPU s): PLOC
//! build 0.86 (box) / 0.94 (sphere), of which obvhs' leaf collapse is about half; Morton build
//! 0.32 / 0.32. The self-join costs the same on both trees (1.50 / 1.50 s on the box, 1.10 /
//! 1.21 s on the sphere); closest-point queries were up to ≈ 1.8× slower on the Morton tree on
//! the sphere (wall time, noisy), so the stages that issue millions of them (remesh, decimate)
//! keep [`TriangleBvh::build`], while one-shot self-joins (`check`, the texture guard) use the
//! Morton build. [`TriangleBvh::closest_point_within`] with a bound of a few edge lengths ≈ 1–3 µs
//! per query. Prefer the bounded query when a bound is known (remesh
//! projection: a few target edge lengths): it prunes far more than the unbounded one.

use std::time::Duration;

use glam::{DVec3, Vec3, Vec3A};
use obvhs::{
    BvhBuildParams,
    aabb::Aabb as BAabb,
    bvh2::{Bvh2, builder::build_bvh2, node::Bvh2Node},
    ray::{Ray, RayHit as BRayHit},
};
use rayon::prelude::*;

mod join;
mod morton;

pub use crate::triangle::closest_point_on_triangle;
use crate::triangle::ray_triangle;
use crate::{Aabb, Mesh};

/// The closest point on the mesh surface to a query point.
#[derive(Debug, Clone, Copy)]
pub struct ClosestPoint {
    /// Index of the triangle (into `Mesh::triangles`) the point lies on.
    pub triangle: u32,
    /// The closest point, in mm.
    pub point: Vec3,
    /// Distance from the query point to `point`, in mm.
    pub distance: f32,
    /// Barycentric coordinates of `point` relative to the triangle's corners in their stored
    /// order (`point = b[0]·a + b[1]·b + b[2]·c`, each in `[0, 1]`, summing to 1).
    pub barycentric: [f32; 3],
}

/// The first triangle hit by a ray.
#[derive(Debug, Clone, Copy)]
pub struct RayHit {
    /// Index of the triangle hit.
    pub triangle: u32,
    /// Ray parameter of the hit: the point is `origin + t·dir` (in units of `dir`'s length).
    pub t: f32,
}

/// A BVH over a mesh's triangles. See the [module docs](self) for what each query guarantees.
#[derive(Clone)]
pub struct TriangleBvh {
    bvh: Bvh2,
    /// Triangle corners in BVH slot order: slot `s` holds triangle `bvh.primitive_indices[s]`.
    corners: Vec<[Vec3; 3]>,
    /// Triangles of the mesh the BVH was built for (more than `corners.len()` for a subset).
    source_triangles: usize,
}

impl std::fmt::Debug for TriangleBvh {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("TriangleBvh")
            .field("triangles", &self.corners.len())
            .field("nodes", &self.bvh.nodes.len())
            .finish()
    }
}

/// Stack depth kept on the machine stack; deeper trees spill to the heap.
const INLINE_STACK: usize = 64;

/// A traversal stack that lives on the machine stack unless the tree is unusually deep.
struct Stack<T: Copy + Default> {
    inline: [T; INLINE_STACK],
    len: usize,
    spill: Vec<T>,
}

impl<T: Copy + Default> Stack<T> {
    #[inline(always)]
    fn new() -> Self {
        Stack {
            inline: [T::default(); INLINE_STACK],
            len: 0,
            spill: Vec::new(),
        }
    }
    #[inline(always)]
    fn push(&mut self, v: T) {
        if self.len < INLINE_STACK {
            self.inline[self.len] = v;
            self.len += 1;
        } else {
            self.spill.push(v);
        }
    }
    #[inline(always)]
    fn pop(&mut self) -> Option<T> {
        if let Some(v) = self.spill.pop() {
            return Some(v);
        }
        if self.len == 0 {
            return None;
        }
        self.len -= 1;
        Some(self.inline[self.len])
    }
}

/// Exact bounding box of one triangle's corners.
#[inline(always)]
pub(crate) fn triangle_aabb(c: &[Vec3; 3]) -> (Vec3, Vec3) {
    (c[0].min(c[1]).min(c[2]), c[0].max(c[1]).max(c[2]))
}

/// The triangle box padded outwards by a few ulps of its largest coordinate, so `f32` rounding in
/// box tests never loses a triangle.
pub(crate) fn padded_aabb(c: &[Vec3; 3]) -> BAabb {
    let (lo, hi) = triangle_aabb(c);
    let scale = lo.abs().max(hi.abs()).max_element().max(1e-30);
    let pad = Vec3::splat(scale * 4.0 * f32::EPSILON);
    BAabb::new(Vec3A::from(lo - pad), Vec3A::from(hi + pad))
}

#[inline(always)]
fn box_distance2(b: &BAabb, p: Vec3A) -> f32 {
    let d = (b.min - p).max(p - b.max).max(Vec3A::ZERO);
    d.dot(d)
}

impl TriangleBvh {
    /// Builds the BVH over all triangles of `mesh` (in parallel). Every index must be in range.
    pub fn build(mesh: &Mesh) -> Self {
        let corners: Vec<[Vec3; 3]> = (0..mesh.triangles.len())
            .into_par_iter()
            .map(|t| mesh.corners(t))
            .collect();
        if corners.is_empty() {
            return TriangleBvh {
                bvh: Bvh2::default(),
                corners,
                source_triangles: 0,
            };
        }
        let boxes: Vec<BAabb> = corners.par_iter().map(padded_aabb).collect();
        // very_fast_build with small leaves: cheap reinsertion, and leaves of at most 4
        // triangles keep the closest-point and pair tests per visited leaf low (measured best
        // of obvhs' presets for build + self-intersection + closest-point together).
        let preset = BvhBuildParams {
            max_prims_per_leaf: 4,
            ..BvhBuildParams::very_fast_build()
        };
        let bvh = build_bvh2(&boxes, preset, &mut Duration::default());
        let corners = bvh
            .primitive_indices
            .par_iter()
            .map(|&t| corners[t as usize])
            .collect();
        TriangleBvh {
            bvh,
            corners,
            source_triangles: mesh.triangles.len(),
        }
    }

    /// Builds the BVH over all triangles of `mesh` in Morton order (a linear BVH, see
    /// [`morton`]): about 4× cheaper in CPU than [`Self::build`], with somewhat looser
    /// boxes. Same queries, same guarantees; meant for one-shot work where the build dominates.
    pub fn build_morton(mesh: &Mesh) -> Self {
        let all: Vec<u32> = (0..mesh.triangles.len() as u32).collect();
        Self::build_subset(mesh, &all)
    }

    /// A Morton-order BVH over only `triangles` (indices into `mesh`, each at most once): queries
    /// see just those triangles and report their indices in `mesh`. [`Self::refit`] takes the
    /// whole mesh.
    pub fn build_subset(mesh: &Mesh, triangles: &[u32]) -> Self {
        let corners: Vec<[Vec3; 3]> = triangles
            .par_iter()
            .map(|&t| mesh.corners(t as usize))
            .collect();
        let (bvh, corners) = morton::build(corners, triangles);
        TriangleBvh {
            bvh,
            corners,
            source_triangles: mesh.triangles.len(),
        }
    }

    /// Updates the BVH after the mesh's vertices moved (same triangles, same order): node boxes
    /// are refitted, the tree shape is kept. Queries stay exact; they get slower if vertices moved
    /// far relative to the triangle size (rebuild then). A subset BVH refits its own triangles.
    ///
    /// # Panics
    /// If `mesh` has a different number of triangles than the BVH was built for.
    pub fn refit(&mut self, mesh: &Mesh) {
        assert_eq!(
            mesh.triangles.len(),
            self.source_triangles,
            "refit needs the same triangles"
        );
        let ids = &self.bvh.primitive_indices;
        self.corners
            .par_iter_mut()
            .zip(ids.par_iter())
            .for_each(|(c, &t)| {
                *c = mesh.corners(t as usize);
            });
        let corners = &self.corners;
        self.bvh
            .nodes
            .par_iter_mut()
            .filter(|n| n.is_leaf())
            .for_each(|n| {
                let mut b = BAabb::INVALID;
                for s in n.first_index..n.first_index + n.prim_count {
                    b = b.union(&padded_aabb(&corners[s as usize]));
                }
                n.set_aabb(b);
            });
        self.bvh.refit_all();
    }

    /// Number of triangles in the BVH (the subset's size for [`Self::build_subset`]).
    pub fn triangle_count(&self) -> usize {
        self.corners.len()
    }

    /// Original triangle index of BVH slot `slot`.
    #[inline(always)]
    pub(crate) fn triangle_of_slot(&self, slot: u32) -> u32 {
        self.bvh.primitive_indices[slot as usize]
    }

    /// Corners of BVH slot `slot`.
    #[inline(always)]
    pub(crate) fn slot_corners(&self, slot: u32) -> &[Vec3; 3] {
        &self.corners[slot as usize]
    }

    /// Original triangle indices in slot order.
    pub(crate) fn slot_triangles(&self) -> &[u32] {
        &self.bvh.primitive_indices
    }

    /// Calls `f(first_slot, slot_count)` for every leaf whose box overlaps `query`.
    #[inline]
    pub(crate) fn for_each_leaf_overlapping(&self, query: &BAabb, mut f: impl FnMut(u32, u32)) {
        let nodes = &self.bvh.nodes;
        if nodes.is_empty() {
            return;
        }
        let mut stack: Stack<u32> = Stack::new();
        let visit = |n: &Bvh2Node, stack: &mut Stack<u32>, f: &mut dyn FnMut(u32, u32)| {
            if n.aabb().intersect_aabb(query) {
                if n.is_leaf() {
                    f(n.first_index, n.prim_count);
                } else {
                    stack.push(n.first_index);
                }
            }
        };
        let root = &nodes[0];
        if root.is_leaf() {
            visit(root, &mut stack, &mut f);
            return;
        }
        stack.push(root.first_index);
        while let Some(i) = stack.pop() {
            visit(&nodes[i as usize], &mut stack, &mut f);
            visit(&nodes[i as usize + 1], &mut stack, &mut f);
        }
    }

    /// Closest point on the mesh surface to `p`; `None` only for an empty mesh.
    pub fn closest_point(&self, p: Vec3) -> Option<ClosestPoint> {
        self.closest_impl(p, f32::INFINITY, |_| true)
    }

    /// Closest point on the mesh surface to `p` if one lies within `max_distance` (inclusive);
    /// pruning by the bound makes this faster than [`Self::closest_point`] for near points.
    pub fn closest_point_within(&self, p: Vec3, max_distance: f32) -> Option<ClosestPoint> {
        self.closest_impl(p, max_distance, |_| true)
    }

    /// Closest point within `max_distance` among the triangles `t` for which `filter(t)` holds
    /// (e.g. the triangles of one feature patch). `filter` sees original triangle indices.
    pub fn closest_point_filtered(
        &self,
        p: Vec3,
        max_distance: f32,
        filter: impl Fn(u32) -> bool,
    ) -> Option<ClosestPoint> {
        self.closest_impl(p, max_distance, filter)
    }

    fn closest_impl(
        &self,
        p: Vec3,
        max_distance: f32,
        filter: impl Fn(u32) -> bool,
    ) -> Option<ClosestPoint> {
        let nodes = &self.bvh.nodes;
        if nodes.is_empty() || max_distance.is_nan() || max_distance < 0.0 {
            return None;
        }
        let pa = Vec3A::from(p);
        let pd = p.as_dvec3();
        // Inclusive bound: compare with a tiny margin so a point exactly at max_distance counts.
        let mut best_d2 = if max_distance.is_finite() {
            let m = max_distance as f64;
            m * m * (1.0 + 4.0 * f64::EPSILON)
        } else {
            f64::INFINITY
        };
        let mut best: Option<(u32, DVec3, [f64; 3])> = None;
        let mut test_leaf = |n: &Bvh2Node, best_d2: &mut f64| {
            for s in n.first_index..n.first_index + n.prim_count {
                let tri = self.bvh.primitive_indices[s as usize];
                if !filter(tri) {
                    continue;
                }
                let [a, b, c] = self.corners[s as usize].map(|v| v.as_dvec3());
                let (q, bary) = closest_point_on_triangle(pd, a, b, c);
                let d2 = (q - pd).length_squared();
                if d2 < *best_d2 || (best.is_none() && d2 <= *best_d2) {
                    *best_d2 = d2;
                    best = Some((tri, q, bary));
                }
            }
        };
        let root = &nodes[0];
        if root.is_leaf() {
            test_leaf(root, &mut best_d2);
        } else {
            let mut stack: Stack<(u32, f32)> = Stack::new();
            let mut current = Some(root.first_index);
            loop {
                let i = match current.take() {
                    Some(i) => i,
                    None => match stack.pop() {
                        Some((i, d2)) if (d2 as f64) <= best_d2 => i,
                        Some(_) => continue,
                        None => break,
                    },
                };
                let (l, r) = (&nodes[i as usize], &nodes[i as usize + 1]);
                let (dl, dr) = (box_distance2(l.aabb(), pa), box_distance2(r.aabb(), pa));
                let (near, dn, far, df) = if dl <= dr {
                    (l, dl, r, dr)
                } else {
                    (r, dr, l, dl)
                };
                // Leaves are tested at once (their test is the work); inner nodes are descended
                // nearest first, the farther one waits on the stack with its box distance.
                if (dn as f64) <= best_d2 {
                    if near.is_leaf() {
                        test_leaf(near, &mut best_d2);
                    } else {
                        current = Some(near.first_index);
                    }
                }
                if (df as f64) <= best_d2 {
                    if far.is_leaf() {
                        test_leaf(far, &mut best_d2);
                    } else if current.is_none() {
                        current = Some(far.first_index);
                    } else {
                        stack.push((far.first_index, df));
                    }
                }
            }
        }
        best.map(|(triangle, q, bary)| ClosestPoint {
            triangle,
            point: q.as_vec3(),
            distance: (q - pd).length() as f32,
            barycentric: bary.map(|x| x as f32),
        })
    }

    /// First hit of the ray `origin + t·dir` with `t` in `(t_min, t_max]` (obvhs ray traversal,
    /// Möller–Trumbore in `f64`; both faces count). `dir` need not be normalised.
    pub fn ray_cast(&self, origin: Vec3, dir: Vec3, t_min: f32, t_max: f32) -> Option<RayHit> {
        if self.bvh.nodes.is_empty()
            || t_max.partial_cmp(&t_min) != Some(std::cmp::Ordering::Greater)
            || dir == Vec3::ZERO
        {
            return None;
        }
        let ray = Ray::new(
            Vec3A::from(origin),
            Vec3A::from(dir),
            t_min,
            t_max.next_up(),
        );
        let (o, d) = (origin.as_dvec3(), dir.as_dvec3());
        let mut hit = BRayHit::none();
        let found = self.bvh.ray_traverse(ray, &mut hit, |_, slot| {
            let [a, b, c] = self.corners[slot].map(|v| v.as_dvec3());
            match ray_triangle(o, d, a, b, c) {
                Some(t) if t > t_min as f64 && t as f32 <= t_max && t as f32 > t_min => t as f32,
                _ => f32::INFINITY,
            }
        });
        found.then(|| RayHit {
            triangle: self.bvh.primitive_indices[hit.primitive_id as usize],
            t: hit.t,
        })
    }

    /// Calls `f(t)` once for every triangle `t` whose bounding box overlaps `aabb` (closed boxes:
    /// touching counts).
    pub fn for_each_in_aabb(&self, aabb: &Aabb, mut f: impl FnMut(u32)) {
        if aabb.is_empty() {
            return;
        }
        let q = BAabb::new(Vec3A::from(aabb.min), Vec3A::from(aabb.max));
        self.for_each_leaf_overlapping(&q, |first, count| {
            for s in first..first + count {
                let (lo, hi) = triangle_aabb(&self.corners[s as usize]);
                if lo.cmple(aabb.max).all() && hi.cmpge(aabb.min).all() {
                    f(self.bvh.primitive_indices[s as usize]);
                }
            }
        });
    }
}

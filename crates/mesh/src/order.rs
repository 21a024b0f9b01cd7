//! Spatially coherent ordering of a mesh: triangles along a Morton (Z-order) curve, vertices
//! numbered by first use.
//!
//! Why: text formats such as 3MF compress far better when neighbouring lines name nearby
//! vertices (the leading digits of the indices repeat, and nearby coordinates share prefixes).
//! The reordering is a pure permutation: the same triangles with the same corner order (so the
//! same orientation) on the same `f32` positions, so a mesh that passed `check` still passes it.

use rayon::prelude::*;

use crate::{Mesh, Vec3};

/// Bits per axis of the Morton code (3 × 21 = 63 bits).
const AXIS_BITS: u32 = 21;

/// Spreads the low 21 bits of `x` to every third bit (one axis of a 63-bit Morton code).
pub(crate) fn spread(x: u64) -> u64 {
    let mut x = x & 0x1f_ffff;
    x = (x | x << 32) & 0x1f_0000_0000_ffff;
    x = (x | x << 16) & 0x1f_0000_ff00_00ff;
    x = (x | x << 8) & 0x100f_00f0_0f00_f00f;
    x = (x | x << 4) & 0x10c3_0c30_c30c_30c3;
    x = (x | x << 2) & 0x1249_2492_4924_9249;
    x
}

/// The indices of `points` sorted by the Morton code of each point on the points' bounding box
/// (ties by index, so the order is deterministic).
pub fn morton_order(points: &[Vec3]) -> Vec<u32> {
    let (lo, hi) = points.par_iter().map(|&p| (p, p)).reduce(
        || (Vec3::INFINITY, Vec3::NEG_INFINITY),
        |a, b| (a.0.min(b.0), a.1.max(b.1)),
    );
    let cells = ((1u64 << AXIS_BITS) - 1) as f32;
    let scale = (hi - lo).max(Vec3::splat(f32::MIN_POSITIVE)).recip() * cells;
    let mut keys: Vec<(u64, u32)> = points
        .par_iter()
        .enumerate()
        .map(|(i, &p)| {
            let q = ((p - lo) * scale).clamp(Vec3::ZERO, Vec3::splat(cells));
            let code = spread(q.x as u64) | spread(q.y as u64) << 1 | spread(q.z as u64) << 2;
            (code, i as u32)
        })
        .collect();
    keys.par_sort_unstable();
    keys.into_iter().map(|(_, i)| i).collect()
}

/// `mesh` with its triangles in Morton order of their centroids and its vertices renumbered in
/// order of first use (unreferenced vertices keep their relative order, at the end).
pub fn spatially_ordered(mesh: &Mesh) -> Mesh {
    let centroids: Vec<Vec3> = (0..mesh.triangle_count())
        .into_par_iter()
        .map(|t| {
            let [a, b, c] = mesh.corners(t);
            (a + b + c) / 3.0
        })
        .collect();
    let triangles: Vec<[u32; 3]> = morton_order(&centroids)
        .into_iter()
        .map(|t| mesh.triangles[t as usize])
        .collect();
    const UNSEEN: u32 = u32::MAX;
    let mut new_id = vec![UNSEEN; mesh.vertex_count()];
    let mut positions = Vec::with_capacity(mesh.vertex_count());
    let mut number = |v: u32, positions: &mut Vec<Vec3>| {
        let slot = &mut new_id[v as usize];
        if *slot == UNSEEN {
            *slot = positions.len() as u32;
            positions.push(mesh.positions[v as usize]);
        }
        *slot
    };
    let triangles: Vec<[u32; 3]> = triangles
        .iter()
        .map(|t| t.map(|v| number(v, &mut positions)))
        .collect();
    for v in 0..mesh.vertex_count() as u32 {
        number(v, &mut positions);
    }
    Mesh::new(positions, triangles)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::primitives;

    /// Each triangle as its three corner positions (bit patterns), in corner order.
    fn corner_triples(mesh: &Mesh) -> Vec<[[u32; 3]; 3]> {
        let mut t: Vec<_> = (0..mesh.triangle_count())
            .map(|t| mesh.corners(t).map(|p| p.to_array().map(f32::to_bits)))
            .collect();
        t.sort_unstable();
        t
    }

    #[test]
    fn the_order_is_a_permutation_that_keeps_every_triangle_and_its_orientation() {
        let mut sphere = primitives::uv_sphere(Vec3::ZERO, 5.0, 24, 12);
        sphere.positions.push(Vec3::new(99.0, 0.0, 0.0)); // unreferenced
        let ordered = spatially_ordered(&sphere);
        assert_eq!(ordered.vertex_count(), sphere.vertex_count());
        assert_eq!(corner_triples(&ordered), corner_triples(&sphere));
        assert_eq!(ordered.positions.last(), Some(&Vec3::new(99.0, 0.0, 0.0)));
        // First use: triangle 0 names vertices 0, 1, 2 (a sphere has no repeated corner).
        assert_eq!(ordered.triangles[0], [0, 1, 2]);
    }

    #[test]
    fn consecutive_triangles_are_close_in_space() {
        let cube = primitives::box_mesh(Vec3::ZERO, Vec3::splat(20.0), 40);
        let mean_step = |m: &Mesh| {
            let c = |t: usize| {
                let [a, b, c] = m.corners(t);
                (a + b + c) / 3.0
            };
            (1..m.triangle_count())
                .map(|t| c(t).distance(c(t - 1)))
                .sum::<f32>()
                / (m.triangle_count() - 1) as f32
        };
        let mut shuffled = cube.clone();
        // A fixed, far-from-spatial order: stride through the triangles.
        let n = shuffled.triangles.len();
        shuffled.triangles = (0..n).map(|i| cube.triangles[(i * 7919) % n]).collect();
        let ordered = spatially_ordered(&shuffled);
        // A step is about the edge length (0.5 mm) along a Z-curve, versus ~10 mm when shuffled.
        assert!(mean_step(&ordered) < 1.5, "{}", mean_step(&ordered));
        assert!(mean_step(&shuffled) > 5.0, "{}", mean_step(&shuffled));
    }
}

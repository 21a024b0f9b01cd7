//! Bounding boxes of runs of consecutive triangles, so that later passes that need only the
//! faces in some region (near sharp edges, at the bed) can skip whole runs after one box test
//! instead of reading every triangle and its corners.
//!
//! The normal pass computes them on the way (the corners are already in registers there);
//! [`TriangleBlocks::of`] computes them alone. Meshes whose triangle order follows the surface
//! (grids, remeshed or decimated output) give small boxes; for a shuffled triangle list the
//! boxes are large and the tests simply skip nothing.

use glam::Vec3;
use rayon::prelude::*;
use solidtex_mesh::{Aabb, Mesh};

/// The bounding box of every run of [`TriangleBlocks::SIZE`] consecutive triangles (the last
/// run may be shorter): the componentwise minimum and maximum over the run's corner positions.
/// A run with a non-finite corner coordinate gets [`TriangleBlocks::UNBOUNDED`], so that a
/// test "is anything of this block in that region" never wrongly answers no.
#[derive(Debug, Clone, PartialEq)]
pub struct TriangleBlocks {
    boxes: Vec<Aabb>,
}

impl TriangleBlocks {
    /// Triangles per block.
    pub const SIZE: usize = 64;

    /// The box of a block with a non-finite corner: all of space.
    pub const UNBOUNDED: Aabb = Aabb {
        min: Vec3::NEG_INFINITY,
        max: Vec3::INFINITY,
    };

    /// From the boxes of consecutive blocks (the normal pass's).
    pub(crate) fn from_boxes(boxes: Vec<Aabb>) -> Self {
        TriangleBlocks { boxes }
    }

    /// The blocks of `mesh`, in one pass over its triangles.
    pub fn of(mesh: &Mesh) -> Self {
        let boxes = mesh
            .triangles
            .par_chunks(Self::SIZE)
            .with_min_len(64)
            .map(|tris| {
                let mut b = Aabb::EMPTY;
                let mut finite = true;
                for t in tris {
                    finite &= grow_triangle(&mut b, t.map(|v| mesh.positions[v as usize]));
                }
                if finite { b } else { Self::UNBOUNDED }
            })
            .collect();
        TriangleBlocks { boxes }
    }

    /// The boxes, block `b` holding triangles `b · SIZE ..`.
    pub fn boxes(&self) -> &[Aabb] {
        &self.boxes
    }

    /// The triangle ids of block `b` of a mesh with `triangles` triangles.
    pub fn triangles(&self, b: usize, triangles: usize) -> std::ops::Range<usize> {
        b * Self::SIZE..((b + 1) * Self::SIZE).min(triangles)
    }

    /// The lowest z of any triangle corner, `+0.0` for a zero of either sign; `None` without
    /// triangles, `-inf` when a corner is not finite.
    pub fn min_z(&self) -> Option<f32> {
        let z = self
            .boxes
            .iter()
            .map(|b| b.min.z)
            .fold(f32::INFINITY, f32::min);
        // Which zero `f32::min` keeps is unspecified: `+ 0.0` makes it `+0.0`.
        (z != f32::INFINITY).then_some(z + 0.0)
    }
}

/// Grows the box `b` by the corners of one triangle; whether they are all finite.
#[inline]
pub(crate) fn grow_triangle(b: &mut Aabb, corners: [Vec3; 3]) -> bool {
    for p in corners {
        b.grow(p);
    }
    corners.iter().all(|p| p.is_finite())
}

#[cfg(test)]
mod tests {
    use super::*;
    use solidtex_mesh::primitives;

    #[test]
    fn boxes_hold_exactly_their_blocks_corners() {
        let m = primitives::uv_sphere(Vec3::new(1.0, -2.0, 3.0), 4.0, 40, 23);
        let blocks = TriangleBlocks::of(&m);
        let n = m.triangles.len();
        assert_eq!(blocks.boxes().len(), n.div_ceil(TriangleBlocks::SIZE));
        for (b, bx) in blocks.boxes().iter().enumerate() {
            let mut e = Aabb::EMPTY;
            for t in blocks.triangles(b, n) {
                for p in m.corners(t) {
                    e.grow(p);
                }
            }
            assert_eq!(*bx, e, "block {b}");
        }
        let lowest = m
            .triangles
            .iter()
            .flatten()
            .map(|&v| m.positions[v as usize].z)
            .fold(f32::INFINITY, f32::min);
        assert_eq!(blocks.min_z(), Some(lowest));
        assert_eq!(TriangleBlocks::of(&Mesh::default()).min_z(), None);
    }

    #[test]
    fn non_finite_corners_give_the_unbounded_box() {
        for bad in [
            Vec3::new(f32::NAN, 1.0, 0.0),
            Vec3::new(0.0, f32::INFINITY, 0.0),
        ] {
            let positions = vec![Vec3::ZERO, Vec3::X, bad, Vec3::Y];
            let mut triangles = vec![[0, 1, 3]; TriangleBlocks::SIZE];
            triangles.push([0, 1, 2]);
            let m = Mesh::new(positions, triangles);
            let blocks = TriangleBlocks::of(&m);
            assert_eq!(blocks.boxes()[0].max, Vec3::new(1.0, 1.0, 0.0));
            assert_eq!(blocks.boxes()[1], TriangleBlocks::UNBOUNDED);
            assert_eq!(blocks.min_z(), Some(f32::NEG_INFINITY));
        }
    }
}

//! The flat shared mesh type.

use glam::{DVec3, Vec3};

/// A triangle mesh as flat arrays: vertex positions and triangles of three vertex indices.
///
/// Positions are `f32` (millimetres). STL stores `f32`, so the mesh in memory is bit for bit what
/// is read and written: the print-readiness check of the in-memory mesh is the check of the file.
/// Geometric computations that need more precision (predicates, quadrics, volumes) convert to
/// `f64` locally.
///
/// Triangles are counter-clockwise seen from outside (right-hand rule gives the outward normal).
/// No invariant beyond "every index is `< positions.len()`" is assumed by this type; topology
/// checks live in the analysis modules.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Mesh {
    /// Vertex positions in millimetres.
    pub positions: Vec<Vec3>,
    /// Triangles as indices into `positions`, counter-clockwise seen from outside.
    pub triangles: Vec<[u32; 3]>,
}

/// A signed volume with the scale its sign is judged against ([`Mesh::signed_volume_bounded`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SignedVolume {
    /// Signed volume in mm³, as [`Mesh::signed_volume`].
    pub volume: f64,
    /// Sum of the tetrahedra's absolute volumes (from the same origin), mm³: at least
    /// `|volume|`, and equal to it for a convex part.
    pub absolute: f64,
    /// Bound on the `f64` rounding error of `volume`, mm³: a `volume` within it has no
    /// trustworthy sign (terms of 1e61 cancelling to "-0.000000").
    pub error_bound: f64,
}

impl SignedVolume {
    /// Below this it is zero: two equal shells, one inside-out, sum to ~1e-12 of rounding; the
    /// larger of the rounding bound and 1e-9 of `absolute`.
    pub fn zero_band(&self) -> f64 {
        self.error_bound.max(1e-9 * self.absolute)
    }
}

/// An axis-aligned bounding box.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Aabb {
    /// Minimum corner.
    pub min: Vec3,
    /// Maximum corner.
    pub max: Vec3,
}

impl Aabb {
    /// The empty box (min = +inf, max = -inf); growing it by any point gives that point.
    pub const EMPTY: Aabb = Aabb {
        min: Vec3::INFINITY,
        max: Vec3::NEG_INFINITY,
    };

    /// Grows the box to contain `p`.
    pub fn grow(&mut self, p: Vec3) {
        self.min = self.min.min(p);
        self.max = self.max.max(p);
    }

    /// Size along each axis (zero or negative for an empty box).
    pub fn size(&self) -> Vec3 {
        self.max - self.min
    }

    /// Centre of the box.
    pub fn center(&self) -> Vec3 {
        (self.min + self.max) * 0.5
    }

    /// Whether the box contains no point.
    pub fn is_empty(&self) -> bool {
        self.min.x > self.max.x || self.min.y > self.max.y || self.min.z > self.max.z
    }
}

impl Mesh {
    /// Creates a mesh from its arrays.
    pub fn new(positions: Vec<Vec3>, triangles: Vec<[u32; 3]>) -> Self {
        Mesh {
            positions,
            triangles,
        }
    }

    /// Number of triangles.
    pub fn triangle_count(&self) -> usize {
        self.triangles.len()
    }

    /// Number of vertices.
    pub fn vertex_count(&self) -> usize {
        self.positions.len()
    }

    /// The three corner positions of triangle `t`.
    #[inline]
    pub fn corners(&self, t: usize) -> [Vec3; 3] {
        let [a, b, c] = self.triangles[t];
        [
            self.positions[a as usize],
            self.positions[b as usize],
            self.positions[c as usize],
        ]
    }

    /// The triangles as a sorted list of corner-position triples (`f32` bits), each in its
    /// smallest rotation (which keeps the orientation): equal for two meshes with the same
    /// oriented triangles, whatever their vertex numbering, triangle order and corner rotation,
    /// and different when a triangle is reversed. (The smallest rotation rather than the one
    /// starting at the smallest corner, which is ambiguous for a triangle with a repeated
    /// corner.) Used to check writers that reorder a mesh.
    pub fn oriented_triangle_set(&self) -> Vec<[[u32; 3]; 3]> {
        let mut set: Vec<_> = (0..self.triangles.len())
            .map(|t| {
                let c = self.corners(t).map(|p| p.to_array().map(f32::to_bits));
                [c, [c[1], c[2], c[0]], [c[2], c[0], c[1]]]
                    .into_iter()
                    .min()
                    .expect("three rotations")
            })
            .collect();
        set.sort_unstable();
        set
    }

    /// The three corner positions of triangle `t` in `f64`.
    #[inline]
    pub fn corners_f64(&self, t: usize) -> [DVec3; 3] {
        self.corners(t).map(|p| p.as_dvec3())
    }

    /// Area-weighted (unnormalised) normal of triangle `t`, computed in `f64`: its length is
    /// twice the triangle's area.
    #[inline]
    pub fn triangle_normal_f64(&self, t: usize) -> DVec3 {
        let [a, b, c] = self.corners_f64(t);
        (b - a).cross(c - a)
    }

    /// Bounding box of all vertex positions (including unreferenced ones). In parallel over
    /// chunks (min and max are exact, so the result does not depend on the split): the texture
    /// stage's report takes it on every run.
    pub fn bounding_box(&self) -> Aabb {
        use rayon::prelude::*;
        let of = |ps: &[Vec3]| {
            let mut bb = Aabb::EMPTY;
            for &p in ps {
                bb.grow(p);
            }
            bb
        };
        self.positions.par_chunks(1 << 16).map(of).reduce(
            || Aabb::EMPTY,
            |a, b| Aabb {
                min: a.min.min(b.min),
                max: a.max.max(b.max),
            },
        )
    }

    /// Total surface area in mm², summed in `f64`.
    pub fn area(&self) -> f64 {
        (0..self.triangles.len())
            .map(|t| 0.5 * self.triangle_normal_f64(t).length())
            .sum()
    }

    /// Signed enclosed volume in mm³ (divergence theorem, `f64`), positive for a closed mesh
    /// whose triangles face outwards. Meaningful only for closed meshes.
    pub fn signed_volume(&self) -> f64 {
        self.signed_volume_bounded().volume
    }

    /// The signed volume with what it takes to trust its sign; see [`SignedVolume`].
    pub fn signed_volume_bounded(&self) -> SignedVolume {
        let o = self.volume_origin();
        let (mut volume, mut absolute, mut magnitude) = (0.0, 0.0, 0.0);
        for t in 0..self.triangles.len() {
            let [a, b, c] = self.corners_f64(t).map(|p| p - o);
            let term = a.dot(b.cross(c)) / 6.0;
            volume += term;
            absolute += term.abs();
            // The determinant's terms before they cancel: what its rounding is relative to.
            let (a, b, c) = (a.abs(), b.abs(), c.abs());
            magnitude += a.dot(DVec3::new(
                b.y * c.z + b.z * c.y,
                b.z * c.x + b.x * c.z,
                b.x * c.y + b.y * c.x,
            )) / 6.0;
        }
        // Each term is off by at most ~8 ulp of its unsigned products (the p − o rounding, three
        // products, two sums, the division); the running sum by at most n ulp of the sum of the
        // computed terms' magnitudes (recursive summation), which is `absolute`, not
        // `magnitude`: small triangles far from `o` have magnitude/absolute ≈ n, so `n·magnitude`
        // would grow as n² and call thin-walled parts with millions of triangles "zero".
        let n = self.triangles.len() as f64;
        SignedVolume {
            volume,
            absolute,
            error_bound: 8.0 * f64::EPSILON * magnitude + n * f64::EPSILON * absolute,
        }
    }

    /// The origin of the volume sums (here and in the topology's per-shell volumes): the
    /// bounding-box centre keeps them well-conditioned far from the coordinate origin; for a
    /// box larger than any part ([`crate::extent::MAX_EXTENT_MM`]: a corrupt vertex at 1e30) its
    /// centre is far from every vertex and cancellation would decide the sign, so a median
    /// vertex position is used instead.
    pub fn volume_origin(&self) -> DVec3 {
        let b = self.bounding_box();
        if f64::from(b.size().max_element()) > crate::extent::MAX_EXTENT_MM {
            crate::extent::robust_centre(self).as_dvec3()
        } else {
            b.center().as_dvec3()
        }
    }

    /// Applies `f` to every position.
    pub fn transform_positions(&mut self, f: impl Fn(Vec3) -> Vec3 + Sync) {
        for p in &mut self.positions {
            *p = f(*p);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::primitives;

    #[test]
    fn unit_cube_area_and_volume() {
        let m = primitives::box_mesh(Vec3::ZERO, Vec3::new(1.0, 2.0, 3.0), 1);
        assert!((m.area() - 2.0 * (2.0 + 3.0 + 6.0)).abs() < 1e-9);
        assert!((m.signed_volume() - 6.0).abs() < 1e-9);
        let bb = m.bounding_box();
        assert_eq!(bb.min, Vec3::ZERO);
        assert_eq!(bb.max, Vec3::new(1.0, 2.0, 3.0));
    }

    #[test]
    fn empty_box_is_empty() {
        assert!(Aabb::EMPTY.is_empty());
        let mut b = Aabb::EMPTY;
        b.grow(Vec3::ONE);
        assert!(!b.is_empty());
        assert_eq!(b.size(), Vec3::ZERO);
    }
}

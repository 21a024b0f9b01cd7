//! Angle-weighted vertex normals in linear time.
//!
//! Weighting: each triangle adds its unit normal times its interior angle at the vertex
//! (Thürmer & Wüthrich 1998). Unlike area weighting, the result does not change when a face is
//! split into more triangles, so it depends on the surface, not on how the remesher tiled it.
//!
//! Determinism: the per-corner contributions are accumulated as 32-bit fixed-point integers.
//! Integer addition is associative, so the sum — and therefore every output bit — is the same
//! for any thread count and any chunking of the triangle list.

use glam::{DVec3, Vec3};
use rayon::prelude::*;
use solidtex_mesh::Mesh;

/// Fixed-point scale of the accumulator: 2^22 units per radian·unit-normal component. A vertex
/// would need an angle sum of 512 rad (80 full turns) to overflow the `i32`; the quantisation
/// step (2.4e-7) is at the `f32` precision of the result.
const FIXED_SCALE: f32 = 4_194_304.0;

/// Triangles per accumulation chunk at least, so small meshes stay single-threaded.
const MIN_CHUNK: usize = 1 << 16;

/// The unit normal of triangle `t` (computed in `f64`), or `None` when it has no area.
#[inline]
pub(crate) fn face_unit_normal(mesh: &Mesh, t: usize) -> Option<DVec3> {
    let n = mesh.triangle_normal_f64(t);
    let len = n.length();
    (len > 0.0 && len.is_finite()).then(|| n / len)
}

/// `atan2(y, x)` for `y ≥ 0` (result in `[0, π]`), absolute error below 1e-6 rad: `atan(a)` on
/// `[0, 1]` as `a·P(a²)` with a degree-6 polynomial fitted for minimum maximum error
/// (2.5e-7 rad before `f32` rounding). Several times faster than `f32::atan2`.
#[inline]
pub(crate) fn fast_atan2_upper(y: f32, x: f32) -> f32 {
    let ax = x.abs();
    let (mn, mx) = if y < ax { (y, ax) } else { (ax, y) };
    if mx == 0.0 {
        return 0.0;
    }
    let a = mn / mx;
    let s = a * a;
    let poly = ((((((0.006_811_796 * s - 0.033_604_212) * s + 0.079_623_64) * s - 0.132_333_38)
        * s
        + 0.198_078_14)
        * s
        - 0.333_173_7)
        * s
        + 0.999_996_1)
        * a;
    let mut r = poly;
    if y > ax {
        r = std::f32::consts::FRAC_PI_2 - r;
    }
    if x < 0.0 { std::f32::consts::PI - r } else { r }
}

/// Angle-weighted vertex normals, one unit vector per vertex.
///
/// Zero-area triangles contribute nothing. A vertex with no contributing triangle (isolated,
/// or only degenerate neighbours), or whose contributions cancel, gets `Vec3::ZERO`: a texture
/// applied along it leaves the vertex where it is. The result never contains NaN.
///
/// Linear time and memory (one fixed-point accumulator per vertex and worker thread).
pub fn vertex_normals(mesh: &Mesh) -> Vec<Vec3> {
    let sums = accumulate_fixed(mesh);
    sums.par_iter()
        .map(|s| {
            let v = DVec3::new(s[0] as f64, s[1] as f64, s[2] as f64);
            let len = v.length();
            if len > 0.0 {
                (v / len).as_vec3()
            } else {
                Vec3::ZERO
            }
        })
        .collect()
}

/// Sums `angle · unit normal` per vertex in fixed point, one partial buffer per chunk of
/// triangles, then reduces the partial buffers in parallel over vertex ranges.
fn accumulate_fixed(mesh: &Mesh) -> Vec<[i32; 3]> {
    let n = mesh.positions.len();
    let threads = rayon::current_num_threads().max(1);
    let chunk = mesh.triangles.len().div_ceil(threads).max(MIN_CHUNK);
    let mut partials: Vec<Vec<[i32; 3]>> = mesh
        .triangles
        .par_chunks(chunk)
        .map(|tris| {
            let mut acc = vec![[0i32; 3]; n];
            for tri in tris {
                add_triangle(&mesh.positions, tri, &mut acc);
            }
            acc
        })
        .collect();
    let Some(mut total) = partials.pop() else {
        return vec![[0; 3]; n];
    };
    if !partials.is_empty() {
        total
            .par_chunks_mut(1 << 14)
            .enumerate()
            .for_each(|(c, out)| {
                let (base, len) = (c << 14, out.len());
                for part in &partials {
                    for (o, p) in out.iter_mut().zip(&part[base..base + len]) {
                        for a in 0..3 {
                            o[a] = o[a].wrapping_add(p[a]);
                        }
                    }
                }
            });
    }
    total
}

/// Adds `angle_k · unit normal` of one triangle to its three corners. The corner angle is
/// `atan2(|e₁ × e₂|, e₁ · e₂)`, where `|e₁ × e₂|` is the same for all three corners (twice the
/// area): one square root per triangle. Computed in `f32`: the differences of `f32` positions
/// are exact to one rounding, so the relative error stays ~1e-7 however far from the origin.
#[inline]
fn add_triangle(positions: &[Vec3], tri: &[u32; 3], acc: &mut [[i32; 3]]) {
    let p = tri.map(|v| positions[v as usize]);
    let e = [p[1] - p[0], p[2] - p[1], p[0] - p[2]];
    let n = e[0].cross(-e[2]);
    let twice_area = n.length();
    if !(twice_area > 0.0 && twice_area.is_finite()) {
        return;
    }
    let unit = n * (FIXED_SCALE / twice_area);
    // Corner k lies between edge e[k] (outgoing) and e[k+2] reversed (incoming).
    for k in 0..3 {
        let cos_dot = -e[k].dot(e[(k + 2) % 3]);
        let w = unit * fast_atan2_upper(twice_area, cos_dot);
        let slot = &mut acc[tri[k] as usize];
        slot[0] = slot[0].wrapping_add(w.x as i32);
        slot[1] = slot[1].wrapping_add(w.y as i32);
        slot[2] = slot[2].wrapping_add(w.z as i32);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use solidtex_mesh::primitives;

    #[test]
    fn fast_atan2_matches_std() {
        for i in 0..=2000 {
            let phi = std::f64::consts::PI * i as f64 / 2000.0;
            for r in [1e-3, 1.0, 250.0] {
                let (y, x) = ((r * phi.sin()).max(0.0) as f32, (r * phi.cos()) as f32);
                let e = (y as f64).atan2(x as f64);
                assert!(
                    (fast_atan2_upper(y, x) as f64 - e).abs() < 1e-6,
                    "phi = {phi}"
                );
            }
        }
    }

    #[test]
    fn cube_corner_and_edge_normals_are_symmetric() {
        let m = primitives::box_mesh(Vec3::ZERO, Vec3::splat(2.0), 2);
        let n = vertex_normals(&m);
        for (p, n) in m.positions.iter().zip(&n) {
            assert!((n.length() - 1.0).abs() < 1e-6);
            // Expected: the normalised sum of the outward axes of the faces the vertex lies on
            // (angle weighting is symmetric on a cube whatever the diagonal directions).
            let mut e = Vec3::ZERO;
            for a in 0..3 {
                if p[a] == 0.0 {
                    e[a] = -1.0;
                } else if p[a] == 2.0 {
                    e[a] = 1.0;
                }
            }
            assert!((*n - e.normalize()).length() < 1e-6, "{p} {n}");
        }
    }

    #[test]
    fn angle_weighting_ignores_tessellation() {
        // A vertex on a 90° edge, one side split into 4 fan triangles of unequal area and the
        // other into 2: each side spans 180° around the vertex, so the angle-weighted normal is
        // the exact bisector whatever the split.
        let positions = vec![
            Vec3::new(0.0, 0.0, 0.0), // apex on the edge (x axis)
            Vec3::new(1.0, 0.0, 0.0),
            Vec3::new(-1.0, 0.0, 0.0),
            Vec3::new(0.0, 1.0, 0.0), // top side (z = 0 plane, normal +z)
            Vec3::new(0.7, 0.7, 0.0),
            Vec3::new(-0.7, 0.7, 0.0),
            Vec3::new(0.0, 0.0, -1.0), // front side (y = 0 plane, normal -y)
        ];
        let triangles = vec![
            [0, 1, 4],
            [0, 4, 3],
            [0, 3, 5],
            [0, 5, 2],
            [0, 6, 1],
            [0, 2, 6],
        ];
        let m = Mesh::new(positions, triangles);
        let n = vertex_normals(&m)[0];
        let e = Vec3::new(0.0, -1.0, 1.0).normalize();
        assert!((n - e).length() < 1e-6, "{n}");
    }

    #[test]
    fn degenerate_and_isolated_vertices_are_zero_not_nan() {
        let positions = vec![
            Vec3::ZERO,
            Vec3::X,
            Vec3::Y,
            Vec3::splat(5.0),
            Vec3::new(2.0, 0.0, 0.0),
        ];
        // Triangle 1 is degenerate (collinear); vertex 3 is isolated.
        let m = Mesh::new(positions, vec![[0, 1, 2], [0, 1, 4]]);
        let n = vertex_normals(&m);
        assert_eq!(n[3], Vec3::ZERO);
        assert_eq!(n[4], Vec3::ZERO);
        assert!((n[0] - Vec3::Z).length() < 1e-7);
        assert!(n.iter().all(|v| v.is_finite()));
    }

    #[test]
    fn independent_of_thread_count() {
        let m = primitives::uv_sphere(Vec3::new(3.0, 1.0, 2.0), 7.0, 400, 200);
        let one = rayon::ThreadPoolBuilder::new()
            .num_threads(1)
            .build()
            .unwrap();
        let three = rayon::ThreadPoolBuilder::new()
            .num_threads(3)
            .build()
            .unwrap();
        let a = one.install(|| vertex_normals(&m));
        // 160 k triangles: three accumulation chunks in the 3-thread pool, one in the other.
        let b = three.install(|| vertex_normals(&m));
        assert_eq!(a, b);
        // And against an order-reversed triangle list (same sums, different addition order).
        let mut r = m.clone();
        r.triangles.reverse();
        assert_eq!(a, vertex_normals(&r));
    }
}

//! Procedural "textured" inputs shared by the tests and the benchmark, and independent
//! brute-force measures.
#![allow(dead_code)]

use solidtex_mesh::primitives::box_mesh;
use solidtex_mesh::{DVec3, Mesh, Vec3};

/// A cube of edge `size` (corner at the origin) with `n` cells per edge, displaced outwards along
/// its face normals by a smooth bump field `h = height·(1 + sin·sin)/2` of wavelength `wavelength`,
/// faded to zero within `fade` mm of the cube's edges (so the sharp edges stay straight and no
/// fold appears there).
pub fn textured_cube(size: f32, n: u32, height: f32, wavelength: f32, fade: f32) -> Mesh {
    let mut m = box_mesh(Vec3::ZERO, Vec3::splat(size), n);
    let k = std::f64::consts::TAU / wavelength as f64;
    m.transform_positions(|p| {
        let on = |c: f32| c == 0.0 || c == size;
        let axes: Vec<usize> = (0..3).filter(|&a| on(p[a])).collect();
        if axes.len() != 1 {
            return p; // on a cube edge or corner
        }
        let a = axes[0];
        let (u, v) = ((a + 1) % 3, (a + 2) % 3);
        let d = [p[u], size - p[u], p[v], size - p[v]]
            .into_iter()
            .fold(f32::INFINITY, f32::min) as f64;
        let t = (d / fade as f64).clamp(0.0, 1.0);
        let fade_w = t * t * (3.0 - 2.0 * t);
        let h = height as f64
            * 0.5
            * (1.0 + (k * p[u] as f64).sin() * (k * p[v] as f64).sin())
            * fade_w;
        let mut q = p.as_dvec3();
        q[a] += if p[a] == 0.0 { -h } else { h };
        q.as_vec3()
    });
    m
}

/// Squared distance from `p` to triangle `(a, b, c)` by projecting onto the plane and clamping
/// to the three edges: written independently of the crate's Voronoi-region kernel.
pub fn dist_point_triangle(p: DVec3, a: DVec3, b: DVec3, c: DVec3) -> f64 {
    let n = (b - a).cross(c - a);
    if n.length_squared() > 0.0 {
        let n = n.normalize();
        let q = p - n * n.dot(p - a);
        let inside = [(a, b), (b, c), (c, a)]
            .iter()
            .all(|&(x, y)| (y - x).cross(q - x).dot(n) >= 0.0);
        if inside {
            return (p - q).length();
        }
    }
    [(a, b), (b, c), (c, a)]
        .iter()
        .map(|&(x, y)| {
            let d = y - x;
            let t = if d.length_squared() > 0.0 {
                ((p - x).dot(d) / d.length_squared()).clamp(0.0, 1.0)
            } else {
                0.0
            };
            (p - (x + d * t)).length()
        })
        .fold(f64::INFINITY, f64::min)
}

/// Brute-force one-sided deviation: vertices of `from` plus `k` pseudo-random points per triangle,
/// each against every triangle of `to`.
pub fn brute_one_sided(from: &Mesh, to: &Mesh, k: usize) -> f64 {
    use rayon::prelude::*;
    let tri: Vec<[DVec3; 3]> = (0..to.triangles.len()).map(|t| to.corners_f64(t)).collect();
    let dist = |p: DVec3| {
        tri.iter()
            .map(|&[a, b, c]| dist_point_triangle(p, a, b, c))
            .fold(f64::INFINITY, f64::min)
    };
    let mut samples: Vec<DVec3> = from.positions.iter().map(|p| p.as_dvec3()).collect();
    let mut seed = 0x9e3779b97f4a7c15u64;
    let mut rnd = move || {
        seed ^= seed << 13;
        seed ^= seed >> 7;
        seed ^= seed << 17;
        (seed >> 11) as f64 / (1u64 << 53) as f64
    };
    for t in 0..from.triangles.len() {
        let [a, b, c] = from.corners_f64(t);
        for _ in 0..k {
            let (mut u, mut v) = (rnd(), rnd());
            if u + v > 1.0 {
                (u, v) = (1.0 - u, 1.0 - v);
            }
            samples.push(a + (b - a) * u + (c - a) * v);
        }
    }
    samples
        .par_iter()
        .map(|&p| dist(p))
        .reduce(|| 0.0, f64::max)
}

/// Edge → number of incident triangles and whether every edge has two with opposite directions.
pub fn closed_manifold(m: &Mesh) -> bool {
    let mut e: Vec<(u32, u32)> = m
        .triangles
        .iter()
        .flat_map(|t| [(t[0], t[1]), (t[1], t[2]), (t[2], t[0])])
        .collect();
    e.sort_unstable();
    let dup = e.windows(2).any(|w| w[0] == w[1]);
    !dup && e.iter().all(|&(a, b)| e.binary_search(&(b, a)).is_ok())
}

/// A textured cube standing on a flat bed face: the bumps of the bottom face are cut off at
/// `z = 0`, the other faces keep them, and the side vertices are jittered up and down (as a
/// remesher leaves them), so some lie a hair above the bed.
pub fn cube_on_bed() -> Mesh {
    cube_on_bed_with(30)
}

/// [`cube_on_bed`] with `n` cells per edge.
pub fn cube_on_bed_with(n: u32) -> Mesh {
    let mut m = textured_cube(6.0, n, 0.3, 4.0, 0.1);
    m.transform_positions(|p| {
        // A hash of the position: deterministic jitter in [-0.5, 0.5).
        let mut seed = p.to_array().iter().fold(0x2545f4914f6cdd1du64, |h, c| {
            (h ^ u64::from(c.to_bits())).wrapping_mul(0x9e3779b97f4a7c15)
        });
        seed ^= seed >> 29;
        let r = (seed >> 11) as f32 / (1u64 << 53) as f32 - 0.5;
        let side = p.z > 0.0 && p.z < 6.0 && (p.x <= 0.0 || p.x >= 6.0 || p.y <= 0.0 || p.y >= 6.0);
        let z = if side {
            (p.z + 0.19 * r).max(1e-3)
        } else {
            p.z
        };
        Vec3::new(p.x, p.y, z.max(0.0))
    });
    m
}

/// Area of the triangles lying exactly on the plane `z = 0`.
pub fn bed_area(m: &Mesh) -> f64 {
    (0..m.triangles.len())
        .filter(|&t| m.corners(t).iter().all(|p| p.z == 0.0))
        .map(|t| 0.5 * m.triangle_normal_f64(t).length())
        .sum()
}

/// Exact largest distances (`f64`, every triangle of the other mesh, no BVH and no descents)
/// at the samples of the stage's measure (`hausdorff_with`'s, with the stage's spacing of
/// `3.5 × tol`): output → input from the output's vertices and each triangle's centroid and
/// lattice (`for_each_sample`), input → output from the input's vertices, edge midpoints and
/// centroids. Returns `(output → input, input → output)`.
pub fn brute_at_stage_samples(out: &Mesh, input: &Mesh, tol: f32) -> (f64, f64) {
    let spacing = 0.7 * (5.0 * tol as f64) as f32;
    let mut fwd: Vec<Vec3> = out.positions.clone();
    for t in 0..out.triangles.len() {
        solidtex_mesh::hausdorff::for_each_sample(out.corners(t), spacing, |p| fwd.push(p));
    }
    let mut back: Vec<Vec3> = input.positions.clone();
    for t in 0..input.triangles.len() {
        let [a, b, c] = input.corners_f64(t);
        back.push(((a + b + c) / 3.0).as_vec3());
        for (p, q) in [(a, b), (b, c), (c, a)] {
            back.push(((p + q) * 0.5).as_vec3());
        }
    }
    (brute_max(&fwd, input), brute_max(&back, out))
}

/// Largest over `points` of the exact distance to `to`, scanning every triangle (those whose
/// bounding sphere is farther than the best so far are passed over: the same minimum).
fn brute_max(points: &[Vec3], to: &Mesh) -> f64 {
    use rayon::prelude::*;
    let tri: Vec<([DVec3; 3], DVec3, f64)> = (0..to.triangles.len())
        .map(|t| {
            let c = to.corners_f64(t);
            let centre = (c[0] + c[1] + c[2]) / 3.0;
            let r = c.iter().map(|x| x.distance(centre)).fold(0.0, f64::max);
            (c, centre, r)
        })
        .collect();
    points
        .par_iter()
        .map(|p| {
            let p = p.as_dvec3();
            tri.iter()
                .fold(f64::INFINITY, |best, &([a, b, c], centre, r)| {
                    if p.distance(centre) - r > best {
                        best
                    } else {
                        best.min(dist_point_triangle(p, a, b, c))
                    }
                })
        })
        .reduce(|| 0.0, f64::max)
}

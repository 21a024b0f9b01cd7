//! Two-sided Hausdorff distance between two meshes, measured with the BVH.
//!
//! Each direction samples the first mesh's vertices and a barycentric lattice on each of its
//! triangles (edge points included), fine enough that no sample is farther than `spacing` from
//! its lattice neighbours, and queries the exact closest point of the other mesh for each.
//! Sampling measures the Hausdorff distance from below; with `spacing` at the input's edge length
//! the measure catches every feature the input can represent.

use crate::bvh::TriangleBvh;
use crate::{Mesh, Vec3};
use rayon::prelude::*;
use serde::Serialize;

/// Measured deviation between two meshes, in mm.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize)]
pub struct HausdorffReport {
    /// Two-sided Hausdorff distance: the larger of the two directions.
    pub max: f64,
    /// Largest distance from a sample of the first mesh to the second.
    pub a_to_b: f64,
    /// Largest distance from a sample of the second mesh to the first.
    pub b_to_a: f64,
    /// Root mean square of the sample distances, both directions (the decimate stage's own
    /// measure takes it over the vertices of both meshes and the output's centroids).
    pub rms: f64,
    /// Number of samples measured, both directions.
    pub samples: u64,
}

/// One direction: the maximum and count of all samples, and the sum of squares and count of
/// those that enter the RMS (for measures that sample in their own way, as the decimate
/// stage's seeded measure does).
#[derive(Debug, Clone, Copy, Default)]
pub struct Partial {
    max: f64,
    n: u64,
    /// Sum of squares in fixed point ([`SUM2_SCALE`] units per mm²): integer addition is
    /// associative, so the RMS does not depend on how a parallel fold split the samples
    /// (audit20 F1: an `f64` sum changed in its last digits between runs on two threads).
    sum2: u128,
    n_rms: u64,
}

/// Fixed-point units per mm² of [`Partial`]'s sum of squares: 2⁶⁴, a resolution of 5·10⁻²⁰
/// mm² per sample, with room for 10⁹ samples of 100 mm (2⁶⁴ · 10⁴ · 10⁹ < 2¹²⁸).
const SUM2_SCALE: f64 = 18_446_744_073_709_551_616.0;

/// `d²` in [`SUM2_SCALE`] units, rounded (saturating: `as` clamps, NaN gives 0).
fn fixed_square(d: f64) -> u128 {
    (d * d * SUM2_SCALE).round() as u128
}

impl Partial {
    /// A sample that enters both the maximum and the RMS.
    pub fn add_sample(mut self, d: f64) -> Self {
        self.sum2 = self.sum2.saturating_add(fixed_square(d));
        self.n_rms += 1;
        self.add_to_max(d)
    }

    /// A sample already counted by [`Partial::add_to_max`] that enters the RMS as well.
    pub fn add_to_rms(mut self, d: f64) -> Self {
        self.sum2 = self.sum2.saturating_add(fixed_square(d));
        self.n_rms += 1;
        self
    }

    /// A sample that enters only the maximum (its distance may be an upper bound).
    pub fn add_to_max(self, d: f64) -> Self {
        self.add_many_to_max(1, d)
    }

    /// `count` samples that enter only the maximum, all within `d`.
    pub fn add_many_to_max(mut self, count: u64, d: f64) -> Self {
        self.max = self.max.max(d);
        self.n += count;
        self
    }

    /// The largest distance.
    pub fn max(&self) -> f64 {
        self.max
    }

    /// These statistics with the maximum replaced by `max`.
    pub fn with_max(self, max: f64) -> Partial {
        Partial { max, ..self }
    }

    pub fn merge(self, o: Partial) -> Partial {
        Partial {
            max: self.max.max(o.max),
            n: self.n + o.n,
            sum2: self.sum2.saturating_add(o.sum2),
            n_rms: self.n_rms + o.n_rms,
        }
    }
}

/// Two-sided Hausdorff distance between `a` and `b`, sampling triangles every `spacing` mm
/// (at least the edge midpoints and the centroid of every triangle).
pub fn hausdorff(a: &Mesh, b: &Mesh, spacing: f32) -> HausdorffReport {
    let (bvh_a, bvh_b) = rayon::join(|| TriangleBvh::build(a), || TriangleBvh::build(b));
    hausdorff_with(a, &bvh_a, spacing, b, &bvh_b, spacing, f32::INFINITY)
}

/// [`hausdorff`] with BVHs already built for both meshes and a sample spacing for each.
/// `expected` is a distance most samples
/// are expected to be within (e.g. the tolerance): queries first search within it, which prunes
/// the BVH walk, and only the samples farther away pay for an unbounded search. The result does
/// not depend on `expected`.
pub fn hausdorff_with(
    a: &Mesh,
    bvh_a: &TriangleBvh,
    spacing_a: f32,
    b: &Mesh,
    bvh_b: &TriangleBvh,
    spacing_b: f32,
    expected: f32,
) -> HausdorffReport {
    let (ab, ba) = rayon::join(
        || one_sided(a, bvh_b, spacing_a, expected),
        || one_sided(b, bvh_a, spacing_b, expected),
    );
    report(ab, ba)
}

/// The report of the two directions `a → b` and `b → a`.
pub fn report(ab: Partial, ba: Partial) -> HausdorffReport {
    let all = ab.merge(ba);
    HausdorffReport {
        max: ab.max.max(ba.max),
        a_to_b: ab.max,
        b_to_a: ba.max,
        rms: if all.n_rms > 0 {
            (all.sum2 as f64 / SUM2_SCALE / all.n_rms as f64).sqrt()
        } else {
            0.0
        },
        samples: all.n,
    }
}

/// Largest distance from the samples of `from` to the surface in `to`.
fn one_sided(from: &Mesh, to: &TriangleBvh, spacing: f32, expected: f32) -> Partial {
    // A search bounded by `limit` prunes the BVH; if nothing is that near, search unbounded.
    let dist = |p: Vec3, limit: f32| {
        to.closest_point_within(p, limit)
            .or_else(|| to.closest_point(p))
            .map_or(f64::INFINITY, |c| c.distance as f64)
    };
    let referenced = referenced_vertices(from);
    let verts = (0..from.positions.len())
        .into_par_iter()
        .filter(|&v| referenced[v])
        .fold(Partial::default, |acc, v| {
            acc.add_sample(dist(from.positions[v], expected))
        })
        .reduce(Partial::default, Partial::merge);
    if spacing == f32::INFINITY {
        return verts.merge(centroids_and_midpoints(from, &dist, expected));
    }
    let faces = (0..from.triangles.len())
        .into_par_iter()
        .fold(Partial::default, |mut acc, t| {
            // Consecutive samples are close: the distance is 1-Lipschitz, so the previous
            // sample's distance plus the step bounds the next search. The step can exceed
            // `expected` (samples farther apart than the tolerance), so the smaller of the two
            // bounds prunes; a miss falls back to the unbounded search, the result is exact.
            let mut prev: Option<(Vec3, f64)> = None;
            for_each_sample(from.corners(t), spacing, |p| {
                let limit = match prev {
                    Some((q, d)) => {
                        ((d + p.distance(q) as f64) as f32 * (1.0 + 1e-5) + 1e-6).min(expected)
                    }
                    None => expected,
                };
                let d = dist(p, limit);
                prev = Some((p, d));
                acc = acc.add_sample(d);
            });
            acc
        })
        .reduce(Partial::default, Partial::merge);
    verts.merge(faces)
}

/// The samples of `for_each_sample` with an infinite spacing (centroids and edge midpoints),
/// each shared edge's midpoint measured once instead of once per triangle.
fn centroids_and_midpoints(
    from: &Mesh,
    dist: &(impl Fn(Vec3, f32) -> f64 + Sync),
    expected: f32,
) -> Partial {
    let centroids = (0..from.triangles.len())
        .into_par_iter()
        .fold(Partial::default, |acc, t| {
            let [a, b, c] = from.corners(t).map(|p| p.as_dvec3());
            acc.add_sample(dist(((a + b + c) / 3.0).as_vec3(), expected))
        })
        .reduce(Partial::default, Partial::merge);
    // Undirected edges by sorting (no hashing).
    let mut edges: Vec<u64> = from
        .triangles
        .par_iter()
        .flat_map_iter(|t| {
            (0..3).map(move |k| {
                let (a, b) = (t[k], t[(k + 1) % 3]);
                (u64::from(a.min(b)) << 32) | u64::from(a.max(b))
            })
        })
        .collect();
    edges.par_sort_unstable();
    edges.dedup();
    let midpoints = edges
        .par_iter()
        .fold(Partial::default, |acc, &e| {
            let [a, b] = [e >> 32, e & 0xffff_ffff].map(|v| from.positions[v as usize].as_dvec3());
            acc.add_sample(dist(((a + b) * 0.5).as_vec3(), expected))
        })
        .reduce(Partial::default, Partial::merge);
    centroids.merge(midpoints)
}

fn referenced_vertices(m: &Mesh) -> Vec<bool> {
    let mut r = vec![false; m.positions.len()];
    for &v in m.triangles.iter().flatten() {
        r[v as usize] = true;
    }
    r
}

/// Most lattice divisions per triangle edge (about 2 000 samples): very long CAD triangles are
/// sampled more coarsely than `spacing` rather than with millions of points.
pub const MAX_DIVISIONS: u32 = 64;

/// Calls `f` on the centroid and on the non-corner points of a barycentric lattice of the
/// triangle with `k = clamp(⌈longest edge / spacing⌉, 2, MAX_DIVISIONS)` divisions per edge.
pub fn for_each_sample(c: [Vec3; 3], spacing: f32, mut f: impl FnMut(Vec3)) {
    let [a, b, cc] = c.map(|p| p.as_dvec3());
    f(((a + b + cc) / 3.0).as_vec3());
    for_each_lattice_row(c, spacing, |row| row.iter().for_each(|&p| f(p)));
}

/// The lattice points of [`for_each_sample`] (without the centroid), in the same order, row by
/// row: `f(row)` with the points of one row (points `(i·a + j·b + l·c)/k` of one `i`, with the
/// corners turned so that `b`–`c` is the shortest edge). A row's points lie on one segment,
/// evenly spaced in order, and the first points of consecutive rows are one lattice step apart.
///
/// The lattice is the same set of points whatever the order of the corners (its divisions follow
/// the longest edge); along the shortest edge its rows are as short as they can be, which is
/// what the measure's row marches cost (9 % fewer instructions for the output → input half of
/// the measure on the 0.2 mm scales cube).
pub fn for_each_lattice_row(c: [Vec3; 3], spacing: f32, mut f: impl FnMut(&[Vec3])) {
    for_each_placed_lattice_row(c, spacing, |_, _, row| f(row));
}

/// [`for_each_lattice_row`] that also tells where each row lies: `f(r, i, row)`, with the corners
/// turned to `c[r]`, `c[r + 1]`, `c[r + 2]` (mod 3; the last two joined by the shortest edge) and
/// `i` the row's `i`. Row 0 lies on the edge from corner `r + 1` to corner `r + 2`; any other row
/// runs from a point on the edge from corner `r + 2` to corner `r` to a point on the edge from
/// corner `r` to corner `r + 1`, its other points inside the triangle. (Points on an edge up to
/// their `f32` rounding: each is the barycentric combination in `f64`, rounded.) For a measure
/// that certifies whole edges of a mesh once, each shared by two triangles (the decimate stage's).
pub fn for_each_placed_lattice_row(
    c: [Vec3; 3],
    spacing: f32,
    mut f: impl FnMut(usize, u32, &[Vec3]),
) {
    let r = shortest_turn(c);
    let [a, b, cc] = [c[r], c[(r + 1) % 3], c[(r + 2) % 3]].map(|p| p.as_dvec3());
    let longest = (b - a)
        .length()
        .max((cc - b).length())
        .max((a - cc).length());
    let k = ((longest / spacing.max(1e-6) as f64).ceil() as u32).clamp(2, MAX_DIVISIONS);
    let mut row = [Vec3::ZERO; MAX_DIVISIONS as usize + 1];
    for i in 0..k {
        let mut n = 0;
        for j in 0..=(k - i) {
            let l = k - i - j;
            if j == k || l == k {
                continue; // corners are measured as vertices (the corner `i == k` has no row)
            }
            let (u, v, w) = (
                i as f64 / k as f64,
                j as f64 / k as f64,
                l as f64 / k as f64,
            );
            row[n] = (a * u + b * v + cc * w).as_vec3();
            n += 1;
        }
        f(r, i, &row[..n]);
    }
}

/// The turn `r` of the corners that makes the shortest edge join the last two, `c[r + 1]` and
/// `c[r + 2]` (ties keep the order).
fn shortest_turn(c: [Vec3; 3]) -> usize {
    let [a, b, cc] = c;
    let (ab, bc, ca) = (
        a.distance_squared(b),
        b.distance_squared(cc),
        cc.distance_squared(a),
    );
    if bc <= ab && bc <= ca {
        0
    } else if ca <= ab {
        1
    } else {
        2
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The samples of a triangle with the corners given in `order`.
    fn samples(c: [Vec3; 3], order: [usize; 3], spacing: f32) -> Vec<Vec3> {
        let mut s = Vec::new();
        for_each_sample(order.map(|i| c[i]), spacing, |p| s.push(p));
        s
    }

    /// Whatever the order of its corners, a triangle gives the same samples (up to an `f32`
    /// rounding of each): the lattice rows may run along any edge, the set does not change.
    #[test]
    fn samples_do_not_depend_on_the_corner_order() {
        let mut seed = 0x2545_f491_4f6c_dd1du64;
        let mut next = || {
            seed ^= seed << 13;
            seed ^= seed >> 7;
            seed ^= seed << 17;
            (seed >> 40) as f32 / (1u64 << 24) as f32
        };
        let mut compared = 0;
        for _ in 0..300 {
            let origin = Vec3::new(next(), next(), next()) * 100.0;
            let scale = 0.05 + 5.0 * next();
            let c = [(); 3].map(|_| origin + Vec3::new(next(), next(), next()) * scale);
            let spacing = 0.03 + 0.5 * next();
            let reference = samples(c, [0, 1, 2], spacing);
            for order in [[1, 2, 0], [2, 0, 1], [0, 2, 1], [2, 1, 0]] {
                let other = samples(c, order, spacing);
                assert_eq!(other.len(), reference.len(), "{c:?} spacing {spacing}");
                // Each point within rounding of one of the other order's (equal counts, so the
                // sets match up to 1-ulp moves).
                let ulp = 4.0 * f32::EPSILON * (origin.abs().max_element() + 2.0 * scale);
                for p in &other {
                    let d = reference
                        .iter()
                        .map(|q| q.distance(*p))
                        .fold(f32::INFINITY, f32::min);
                    assert!(d <= ulp, "{p} is {d} from every sample of {c:?}");
                    compared += 1;
                }
            }
        }
        assert!(compared > 10_000, "{compared}");
    }

    /// The RMS is the same bits however the samples are split and merged (audit20 F1), where
    /// an `f64` sum of the same squares is not.
    #[test]
    fn the_rms_does_not_depend_on_the_order_of_the_samples() {
        let mut seed = 0x2545_f491_4f6c_dd1d_u64;
        let d: Vec<f64> = (0..10_000)
            .map(|_| {
                seed ^= seed << 13;
                seed ^= seed >> 7;
                seed ^= seed << 17;
                (seed >> 11) as f64 / (1u64 << 53) as f64 * 0.01
            })
            .collect();
        let forward = d.iter().fold(Partial::default(), |p, &x| p.add_sample(x));
        let backward = d
            .iter()
            .rev()
            .fold(Partial::default(), |p, &x| p.add_sample(x));
        let (head, tail) = d.split_at(3_333);
        let split = |xs: &[f64]| xs.iter().fold(Partial::default(), |p, &x| p.add_sample(x));
        let merged = split(tail).merge(split(head));
        let rms = |p: Partial| report(p, Partial::default()).rms;
        assert_eq!(rms(forward).to_bits(), rms(backward).to_bits());
        assert_eq!(rms(forward).to_bits(), rms(merged).to_bits());
        // The same squares summed in f64 in the two orders differ: the test can tell.
        let f64_sum = |xs: &mut dyn Iterator<Item = &f64>| xs.map(|x| x * x).sum::<f64>();
        assert_ne!(f64_sum(&mut d.iter()), f64_sum(&mut d.iter().rev()));
        // And the fixed point is the RMS: within 1e-12 relative of an exact-enough f64 one.
        let exact = (d.iter().map(|x| x * x).sum::<f64>() / d.len() as f64).sqrt();
        assert!(
            (rms(forward) - exact).abs() <= 1e-12 * exact,
            "{} vs {exact}",
            rms(forward)
        );
    }
}

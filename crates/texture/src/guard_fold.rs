//! The guard's fold rule: the texture must not turn two faces that share an edge back onto each
//! other (a knife-edge fin). A fold across a shared edge is no intersection, so the pair tests
//! do not see it, but a fin a few degrees wide cannot be printed. Audit 12 found them at the
//! rims of grooves, recesses and steps: a rim vertex on a crest of the pattern and its
//! neighbours one edge away in a trough, so each face turns by the pattern's slope (about 45°
//! for `scales` 1 mm / 0.5 mm) and a 90° rim closes to a few degrees.
//!
//! An edge is a **new fold** when the unit normals of its two triangles have a dot product below
//! [`FOLD_DOT`] (an opening under 26°) on the displaced mesh and not on the input. The guard
//! seeds its intersection rounds with the corners of both triangles (`guard`), which lowers the
//! weights there smoothly until no new fold is left.
//!
//! Finding them cheaply. Testing every edge needs the edge adjacency of the whole mesh (a sort
//! of `3T` half-edges), several times the cost of the no-conflict guard's pair tests. Instead
//! one pass over the displaced triangles keeps only those that can take part in a fold
//! ([`fold_candidates`]), by the triangle inequality of angles on the unit sphere: if neither
//! triangle of an edge has its displaced normal more than [`MAX_TURN_DEG`] (75°) from the
//! direction of one of its corners, the two normals are within 150° of each other through the
//! direction of a shared corner (dot ≥ −0.866): no fold. So every fold has a candidate on one
//! side, and only the edges of candidates are tested ([`new_folds`]). On a flat face moved along its
//! normal a candidate is a spot where the pattern itself is steeper than 75° (0.2 % of the
//! bench cube's faces with `scales` 1 mm / 0.5 mm); near a sharp edge, a face the displacement
//! turned far from its corners' smoothed directions. With the certificate the candidates of
//! the guard's first fold test are found in its patch-key sweep instead (`guard_cert`), most of
//! a flat face by [`axis_turned`] from the corners' heights alone (session 14: the rule's cost
//! on the 2 M-triangle bench cube about halved, docs/textures.md "Cost").

use std::cmp::Ordering;

use rayon::prelude::*;
use solidtex_mesh::{Mesh, Vec3};

/// An edge folds when the unit normals of its two triangles have a dot product below this (the
/// faces meet at less than ≈ 26°, a knife edge). The same threshold as the remesh's
/// `folded_edges` count and audit 12's measure.
pub(crate) const FOLD_DOT: f32 = -0.9;
/// Largest angle (degrees) between a triangle's displaced normal and the direction of any of
/// its corners for the triangle not to be a candidate: two such triangles sharing a corner have
/// normals within `2 · 75° = 150°` of each other (via that corner's direction), a dot product
/// above `cos 150° = −0.866 > FOLD_DOT`. The 4° left to `acos(FOLD_DOT) = 154.2°` cover the
/// `f32` rounding many times over.
const MAX_TURN_DEG: f32 = 75.0;
/// A candidate's edge can fold against a non-candidate only if both its corners' directions
/// are more than `acos(FOLD_DOT) − MAX_TURN_DEG = 79.2°` from the candidate's displaced normal
/// (the non-candidate's normal is within 75° of both); 1° less for the rounding.
const MIN_OPEN_DEG: f32 = 78.0;

/// Unit normal of triangle `t` of `mesh` (zero when degenerate).
fn unit_normal(mesh: &Mesh, t: u32) -> Vec3 {
    let [a, b, c] = mesh.triangles[t as usize].map(|v| mesh.positions[v as usize]);
    (b - a).cross(c - a).normalize_or_zero()
}

/// Whether the triangles `a` and `b` (sharing an edge) fold newly into a fin: their unit
/// normals' dot product is below [`FOLD_DOT`] on `out` and not on `mesh` (same triangles), and
/// the edge is convex on `out` (`b`'s third corner below `a`'s plane: the solid between the two
/// faces is the knife). A concave fold is a crack a few degrees wide, which prints as a notch,
/// and the creases between a pattern's features are such cracks: the texture, not a defect.
fn folds_newly(mesh: &Mesh, out: &Mesh, a: u32, b: u32) -> bool {
    let folded = |m: &Mesh| unit_normal(m, a).dot(unit_normal(m, b)) < FOLD_DOT;
    folded(out) && !folded(mesh) && convex(out, a, b)
}

/// Whether the edge shared by triangles `a` and `b` of `m` is convex: the corner of `b` not on
/// `a` lies strictly below `a`'s plane (outward normals, counter-clockwise corners).
fn convex(m: &Mesh, a: u32, b: u32) -> bool {
    let ta = m.triangles[a as usize];
    let Some(&apex) = m.triangles[b as usize].iter().find(|v| !ta.contains(v)) else {
        return false;
    };
    let [p, q, r] = ta.map(|v| m.positions[v as usize]);
    (q - p).cross(r - p).dot(m.positions[apex as usize] - p) < 0.0
}

/// Whether triangle `tri` of a mesh with the displaced `positions` (moved along `directions`,
/// unit or zero, never NaN) may take part in a fold: its displaced normal is more than
/// [`MAX_TURN_DEG`] from a corner's direction (degenerate triangles and zero directions
/// included). The certificate's patch-key sweep calls it too (`guard_cert`), for the same set.
#[inline]
pub(crate) fn is_candidate(positions: &[Vec3], directions: &[Vec3], tri: [u32; 3]) -> bool {
    let [a, b, c] = tri.map(|v| positions[v as usize]);
    let n = (b - a).cross(c - a);
    let [da, db, dc] = tri.map(|v| directions[v as usize]);
    // Not normalised: `d·n > cos·|n|` for unit `d`; a zero `d` or `n`, or a NaN `n`, fails it.
    let least = da.dot(n).min(db.dot(n)).min(dc.dot(n));
    least.partial_cmp(&(COS_TURN * n.length())) != Some(Ordering::Greater)
}

/// [`is_candidate`] for a triangle whose corners all move along the same axis `e_A` (exactly;
/// towards the triangle's outer side) and keep their other two coordinates: `lateral` holds
/// its edges `b − a` and `c − a` in those two coordinates `(u, w)` (cyclic after `A`,
/// `[b_u, b_w, c_u, c_w]`), `dh` the two edges' changes of the `A` coordinate on the displaced
/// triangle, `det` the normal's `A` component (`b_u·c_w − c_u·b_w`, of the direction's sign).
/// The displaced normal is `(b_w·Δh_c − Δh_b·c_w, Δh_b·c_u − b_u·Δh_c, det)` in `(u, w, A)`, so
/// its angle to the axis is above [`MAX_TURN_DEG`] exactly when its lateral part is longer than
/// `tan(75°)·|det|`: no square root and no direction read (the same set as [`is_candidate`]'s
/// up to the rounding of its `f32` test; either set is complete, the margin of
/// [`MAX_TURN_DEG`] covering both). NaN makes it a candidate.
#[inline]
pub(crate) fn axis_turned(lateral: [f64; 4], dh: [f64; 2], det: f64) -> bool {
    let [bu, bw, cu, cw] = lateral;
    let (nu, nw) = (bw * dh[1] - dh[0] * cw, dh[0] * cu - bu * dh[1]);
    (nu * nu + nw * nw).partial_cmp(&(TAN2_TURN * (det * det))) != Some(Ordering::Less)
}

/// `tan²(MAX_TURN_DEG) = 7 + 4√3` (a test checks it).
const TAN2_TURN: f64 = 13.928_203_230_275_509;

/// `cos(MAX_TURN_DEG)` as `f32` (a test checks it against the computed one).
const COS_TURN: f32 = 0.258_819_07;

/// The triangles of `out` (displaced along `directions`, unit or zero, never NaN) that may take
/// part in a fold ([`is_candidate`]). Ascending.
pub(crate) fn fold_candidates(out: &Mesh, directions: &[Vec3]) -> Vec<u32> {
    debug_assert_eq!(COS_TURN, MAX_TURN_DEG.to_radians().cos());
    const CHUNK: usize = 1 << 14;
    let parts: Vec<Vec<u32>> = out
        .triangles
        .par_chunks(CHUNK)
        .enumerate()
        .map(|(k, tris)| {
            let mut found = Vec::new();
            for (i, &tri) in tris.iter().enumerate() {
                if is_candidate(&out.positions, directions, tri) {
                    found.push((k * CHUNK + i) as u32);
                }
            }
            found
        })
        .collect();
    parts.concat()
}

/// Every new fold of `out` (the input `mesh` displaced along `directions`; same triangles):
/// pairs of triangles `[a, b]`, `a < b`, sharing an edge whose unit normals' dot product is
/// below [`FOLD_DOT`] on `out` and not on `mesh`. Ascending. Edges with one triangle (open) or
/// more than two (non-manifold) are not tested.
///
/// Every fold has a candidate ([`fold_candidates`]) on one side. Two candidates are paired by
/// sorting their half-edges; a candidate's edge with no candidate across is tested only when
/// both its corners' directions are more than [`MIN_OPEN_DEG`] from its displaced normal (else
/// it cannot fold against a non-candidate), and then its neighbour is found among the triangles
/// with both corners of such an edge (one pass over the triangles, only when there is one).
pub(crate) fn new_folds(mesh: &Mesh, out: &Mesh, directions: &[Vec3]) -> Vec<[u32; 2]> {
    new_folds_among(mesh, out, directions, &fold_candidates(out, directions))
}

/// [`new_folds`] from the `candidates` of `out`, already found ([`fold_candidates`]'s set,
/// ascending; the certificate finds them in its patch-key sweep).
pub(crate) fn new_folds_among(
    mesh: &Mesh,
    out: &Mesh,
    directions: &[Vec3],
    candidates: &[u32],
) -> Vec<[u32; 2]> {
    if candidates.is_empty() {
        return Vec::new();
    }
    let cos_open = MIN_OPEN_DEG.to_radians().cos();
    // (edge key, triangle, whether a non-candidate across could fold against it).
    let mut half_edges: Vec<(u64, u32, bool)> = candidates
        .par_iter()
        .flat_map_iter(|&t| {
            let tri = out.triangles[t as usize];
            let n = unit_normal(out, t);
            let open = tri.map(|v| {
                let d = directions[v as usize].dot(n);
                !matches!(
                    d.partial_cmp(&cos_open),
                    Some(Ordering::Greater | Ordering::Equal)
                )
            });
            [(0, 1), (1, 2), (2, 0)].map(|(i, j)| {
                let (u, v) = (tri[i], tri[j]);
                (key(u, v), t, open[i] && open[j])
            })
        })
        .collect();
    // By edge, then triangle: the same order on every thread count.
    half_edges.par_sort_unstable();
    let mut folds: Vec<[u32; 2]> = Vec::new();
    let mut lonely: Vec<(u64, u32)> = Vec::new();
    for run in half_edges.chunk_by(|x, y| x.0 == y.0) {
        match *run {
            [(_, a, _), (_, b, _)] if folds_newly(mesh, out, a, b) => folds.push([a, b]),
            [(k, a, true)] => lonely.push((k, a)),
            _ => {}
        }
    }
    if !lonely.is_empty() {
        folds.extend(lonely_folds(mesh, out, &lonely));
    }
    folds.par_sort_unstable();
    folds
}

/// The edge key of `{u, v}`.
fn key(u: u32, v: u32) -> u64 {
    (u.min(v) as u64) << 32 | u.max(v) as u64
}

/// The new folds across the `edges` (key; candidate triangle) whose other triangle is not a
/// candidate: it is found among the triangles with two corners on such edges (one pass over all
/// triangles, a byte test each; a window of nearby indices tried first cost more on the bench
/// cube, whose rows are 820 triangles apart).
fn lonely_folds(mesh: &Mesh, out: &Mesh, edges: &[(u64, u32)]) -> Vec<[u32; 2]> {
    let nt = mesh.triangles.len() as u32;
    let mut far = edges.to_vec();
    far.sort_unstable();
    // Both corners of each edge.
    let mut marked = vec![false; mesh.positions.len()];
    for &(k, _) in &far {
        marked[(k >> 32) as usize] = true;
        marked[k as u32 as usize] = true;
    }
    // A plain filter first (the pass over all triangles), the edges of the few kept after.
    let two_marked: Vec<u32> = (0..nt)
        .into_par_iter()
        .with_min_len(4096)
        .filter(|&t| {
            let [a, b, c] = mesh.triangles[t as usize].map(|v| marked[v as usize] as u8);
            a + b + c >= 2
        })
        .collect();
    let mut across: Vec<(u64, u32)> = two_marked
        .iter()
        .flat_map(|&t| {
            let tri = mesh.triangles[t as usize];
            [(0, 1), (1, 2), (2, 0)].map(|(i, j)| (key(tri[i], tri[j]), t))
        })
        .filter(|e| far.binary_search_by_key(&e.0, |l| l.0).is_ok())
        .collect();
    across.sort_unstable();
    // Each run holds the candidate and, on a manifold edge, exactly one other triangle.
    let mut folds = Vec::new();
    for run in across.chunk_by(|x, y| x.0 == y.0) {
        if let [(_, a), (_, b)] = *run
            && folds_newly(mesh, out, a, b)
        {
            folds.push([a, b]);
        }
    }
    folds
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Counts the new folds of `out` over every edge, by a plain map of the edges.
    fn brute_force(mesh: &Mesh, out: &Mesh) -> Vec<[u32; 2]> {
        let mut edges: std::collections::BTreeMap<(u32, u32), Vec<u32>> = Default::default();
        for (t, tri) in mesh.triangles.iter().enumerate() {
            for k in 0..3 {
                let (u, v) = (tri[k], tri[(k + 1) % 3]);
                edges
                    .entry((u.min(v), u.max(v)))
                    .or_default()
                    .push(t as u32);
            }
        }
        let mut folds: Vec<[u32; 2]> = edges
            .values()
            .filter(|ts| ts.len() == 2)
            .filter(|ts| {
                let d = |m: &Mesh| unit_normal(m, ts[0]).dot(unit_normal(m, ts[1]));
                // Convex, seen from the other side: the centroid of the first triangle below
                // the second's plane.
                let [a, b, c] = out.triangles[ts[0] as usize].map(|v| out.positions[v as usize]);
                let [p, _, _] = out.triangles[ts[1] as usize].map(|v| out.positions[v as usize]);
                let below = unit_normal(out, ts[1]).dot((a + b + c) / 3.0 - p) < 0.0;
                d(out) < FOLD_DOT && d(mesh) >= FOLD_DOT && below
            })
            .map(|ts| [ts[0].min(ts[1]), ts[0].max(ts[1])])
            .collect();
        folds.sort_unstable();
        folds
    }

    #[test]
    fn turn_constants_are_those_of_the_largest_turn() {
        assert_eq!(COS_TURN, MAX_TURN_DEG.to_radians().cos());
        let tan = (MAX_TURN_DEG as f64).to_radians().tan();
        assert!((TAN2_TURN - tan * tan).abs() < 1e-12, "{}", tan * tan);
    }

    /// The axis path of the candidate test agrees with the general one on random triangles of
    /// a plane `x_A = 0.5` displaced along `±e_A`, except within a hair of the 75° boundary
    /// (where either answer is right): both kinds occur.
    #[test]
    fn axis_turned_agrees_with_the_general_test() {
        let mut seed = 12345u32;
        let mut rnd = || {
            seed = seed.wrapping_mul(1_664_525).wrapping_add(1_013_904_223);
            (seed >> 8) as f32 / (1 << 24) as f32 - 0.5
        };
        let (mut turned, mut flat) = (0, 0);
        for i in 0..20_000 {
            let axis = i % 3;
            let (u, w) = ((axis + 1) % 3, (axis + 2) % 3);
            let mut p = [Vec3::ZERO; 3];
            for q in &mut p {
                q[axis] = 0.5;
                q[u] = rnd();
                q[w] = rnd();
            }
            let e = |x: Vec3, k: usize| x[k] as f64 - p[0][k] as f64;
            let det = e(p[1], u) * e(p[2], w) - e(p[2], u) * e(p[1], w);
            if det.abs() < 1e-4 {
                continue;
            }
            // The direction out of the triangle, and heights up to a few times its size.
            let mut d = Vec3::ZERO;
            d[axis] = det.signum() as f32;
            let moved: Vec<Vec3> = p.iter().map(|&q| q + 2.0 * rnd() * d).collect();
            let dh = [
                e(moved[1], axis) - e(moved[0], axis),
                e(moved[2], axis) - e(moved[0], axis),
            ];
            let lateral = [e(p[1], u), e(p[1], w), e(p[2], u), e(p[2], w)];
            let fast = axis_turned(lateral, dh, det);
            let general = is_candidate(&moved, &[d; 3], [0, 1, 2]);
            let n = (moved[1] - moved[0]).cross(moved[2] - moved[0]).normalize();
            let angle = n.dot(d).clamp(-1.0, 1.0).acos().to_degrees();
            if (angle - MAX_TURN_DEG).abs() > 1e-3 {
                assert_eq!(fast, general, "angle {angle}");
                assert_eq!(fast, angle > MAX_TURN_DEG, "angle {angle}");
            }
            if fast {
                turned += 1;
            } else {
                flat += 1;
            }
        }
        assert!(turned > 1000 && flat > 1000, "{turned} {flat}");
    }

    /// A finely tessellated box whose vertices are moved by a steep random-ish field along
    /// plain vertex normals (folds at its edges) or tilted ones: the candidates find exactly
    /// the folds the brute-force count over all edges finds.
    #[test]
    fn candidates_find_every_fold() {
        use solidtex_mesh::primitives;
        let mesh = primitives::box_mesh(Vec3::ZERO, Vec3::new(4.0, 3.0, 2.0), 16);
        let normals = solidtex_setup::vertex_normals(&mesh);
        let (mut total, mut lonely) = (0, 0);
        for (seed, amp) in [(1u32, 0.15f32), (2, 0.3), (3, 0.6)] {
            let dirs: Vec<Vec3> = normals
                .iter()
                .enumerate()
                .map(|(v, n)| {
                    let s = ((v as u32).wrapping_mul(2_654_435_761) ^ seed) as f32;
                    (*n + 0.3 * Vec3::new(s.sin(), (1.3 * s).cos(), (0.7 * s).sin()))
                        .normalize_or_zero()
                })
                .collect();
            let out = Mesh::new(
                mesh.positions
                    .iter()
                    .zip(&dirs)
                    .enumerate()
                    .map(|(v, (p, d))| {
                        let h = amp * (((v as u32).wrapping_mul(40_503) ^ seed) % 7) as f32 / 7.0;
                        *p - h * *d
                    })
                    .collect(),
                mesh.triangles.clone(),
            );
            let expected = brute_force(&mesh, &out);
            assert_eq!(new_folds(&mesh, &out, &dirs), expected, "seed {seed}");
            // Folds against a non-candidate (the pass over all triangles) are among them.
            let candidates = fold_candidates(&out, &dirs);
            lonely += expected
                .iter()
                .filter(|f| f.iter().any(|t| candidates.binary_search(t).is_err()))
                .count();
            total += expected.len();
        }
        assert!(lonely > 0, "the test needs folds with a non-candidate side");
        assert!(total > 0, "the test needs some folds");
    }

    /// Two flat triangles sharing the edge x ∈ [0, 1]; the second's apex folded back over the
    /// first, 0.2 mm below its plane (a fin: the solid between the faces is a 13° knife) or
    /// 0.2 mm above it (a crack of air as narrow): both fold (normals' dot −0.976), only the
    /// fin counts.
    #[test]
    fn a_fin_counts_a_crack_does_not() {
        let flat = Mesh::new(
            vec![
                Vec3::ZERO,
                Vec3::X,
                Vec3::new(0.5, 1.0, 0.0),
                Vec3::new(0.5, -1.0, 0.0),
            ],
            vec![[0, 1, 2], [1, 0, 3]],
        );
        let dirs = vec![Vec3::Z; 4];
        let folded = |z: f32| {
            let mut m = flat.clone();
            m.positions[3] = Vec3::new(0.5, 0.9, z);
            m
        };
        let (fin, crack) = (folded(-0.2), folded(0.2));
        for m in [&fin, &crack] {
            let d = unit_normal(m, 0).dot(unit_normal(m, 1));
            assert!(d < FOLD_DOT, "{d}");
        }
        assert_eq!(new_folds(&flat, &fin, &dirs), vec![[0, 1]]);
        assert_eq!(new_folds(&flat, &crack, &dirs), Vec::<[u32; 2]>::new());
    }
}

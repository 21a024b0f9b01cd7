//! The crease rule (session 10, docs/textures.md "The crease rule (session 10)"): a flagged
//! triangle of an axis-plane patch near one other plane's triangles needs no pair test when a
//! plane through the crease separates it, displaced, from every displaced triangle of the other
//! plane near it.
//!
//! Let `t` have the axis-plane key `A` (`f_A = x_a − c_A = 0`) and let every triangle of
//! another key (or none) within `2D` of `t` lie in runs whose corners all lie exactly in one
//! other axis plane `P` (`f_P = x_p − c_P = 0`), with `t`'s original corners strictly on one
//! side of `P`.
//! - **Cross pairs** (`t` and a triangle `u` of such a run): with `b₁ = f_A − f_P` and
//!   `b₂ = f_A + f_P` (the two planes through the crease line at 45° to both faces), if for one
//!   of them the displaced corners of `t` and those of the whole run lie in disjoint intervals
//!   (apart by more than the rounding of both `f64` evaluations), a plane `b = const` strictly
//!   separates the two displaced triangles (each is the convex hull of its corners and `b` is
//!   affine): they cannot meet. This argues on the displaced triangles alone.
//! - **Same-patch pairs** (`t` and a triangle of `A`): the graph argument of `guard_cert` needs
//!   the segment `[x, y]` between the two preimages of a common displaced point (`x ∈ t`,
//!   `|x − y| ≤ 2D`) to stay on the patch. Each point where it leaves or re-enters the patch
//!   lies on a triangle of another key (or none) within `2D` of `t`, hence in `P` (exactly: an
//!   axis plane); `x ∉ P`, so the segment is not contained in `P` and meets it at most once: it
//!   cannot leave and come back, so it stays on the patch.
//!
//! A third plane within reach (a corner of the part, the end of a crease, a pocket), unkeyed
//! triangles of `A`'s own plane (holes in the patch), a run in no common axis plane, or a
//! triangle touching `P` keeps `t` flagged, and the exact tests decide as before.
//! Constant-direction patches are not handled (their plane holds only up to rounding).

use solidtex_mesh::{Aabb, Mesh, Vec3};

use std::sync::OnceLock;

use crate::guard_cert::{AXIS_TAG, NO_KEY};
use crate::guard_runs::Run;

/// Tag bits of a key (the two top bits).
const TAG_MASK: u64 = 3 << 62;

/// An axis plane `x_axis = c` a patch (or a run of unkeyed triangles) lies in: every corner
/// has that coordinate exactly.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct Plane {
    axis: usize,
    c: f32,
}

/// Interval `[lo, hi]` of a separating function over a set of corners.
pub(crate) type Span = (f64, f64);

/// Widens `s` to hold `b` (finite: plain comparisons, no NaN handling needed).
#[inline]
fn widen(s: &mut Span, b: f64) {
    if b < s.0 {
        s.0 = b;
    }
    if b > s.1 {
        s.1 = b;
    }
}

/// What the crease rule needs: the displaced corners and the rounding margin of one
/// evaluation of `b₁` or `b₂`.
pub(crate) struct Crease<'a> {
    mesh: &'a Mesh,
    moved: &'a [Vec3],
    margin: f64,
}

impl<'a> Crease<'a> {
    /// `largest`: the largest vertex displacement of `moved` (mm), `bb` the box of `mesh`'s
    /// positions. `None` when the coordinates are not finite (then nothing is cleared).
    pub(crate) fn new(
        mesh: &'a Mesh,
        moved: &'a [Vec3],
        largest: f32,
        bb: Aabb,
    ) -> Option<Crease<'a>> {
        // Largest coordinate magnitude of the originals, the displaced corners and the planes,
        // with slack for the f32 rounding of `moved` and of `largest`.
        let x = (bb.min.abs().max(bb.max.abs()).max_element() as f64 + largest as f64) * 1.001;
        // One evaluation of `(x_a − c_a) ± (x_p − c_p)` is three f64 roundings, each at most
        // `ε/2` of a result below `4x`: under `6·ε·x`; 32 leaves a factor of five.
        let margin = 32.0 * f64::EPSILON * x;
        margin.is_finite().then_some(Crease {
            mesh,
            moved,
            margin,
        })
    }

    /// The plane of axis-plane key `key` (`None` for another kind or no key).
    pub(crate) fn key_plane(key: u64) -> Option<Plane> {
        (key != NO_KEY && key & TAG_MASK == AXIS_TAG).then(|| Plane {
            axis: ((key >> 32) & 3) as usize,
            c: f32::from_bits(key as u32),
        })
    }

    /// The plane all of `run`'s triangles lie in: its key's, or for a run without a key an
    /// axis plane all its corners share exactly.
    pub(crate) fn run_plane(&self, run: &Run) -> Option<Plane> {
        if run.key != NO_KEY {
            return Self::key_plane(run.key);
        }
        let (tris, pos) = (&self.mesh.triangles, &self.mesh.positions);
        let p0 = pos[tris[run.start as usize][0] as usize];
        (0..3)
            .find(|&a| {
                (run.start..run.end).all(|t| {
                    tris[t as usize]
                        .iter()
                        .all(|&v| pos[v as usize][a] == p0[a])
                })
            })
            .map(|axis| Plane { axis, c: p0[axis] })
    }

    /// `f_p(x) = x_axis − c` in `f64`.
    #[inline]
    fn value(p: Plane, x: Vec3) -> f64 {
        x[p.axis] as f64 - p.c as f64
    }

    /// The spans of `b₁ = f_a − f_p` and `b₂ = f_a + f_p` over the displaced corners of
    /// triangle `t`; `None` if a corner is not finite.
    pub(crate) fn spans(&self, a: Plane, p: Plane, t: u32) -> Option<[Span; 2]> {
        let mut s = [(f64::INFINITY, f64::NEG_INFINITY); 2];
        for v in self.mesh.triangles[t as usize] {
            let x = self.moved[v as usize];
            if !x.is_finite() {
                return None;
            }
            let (fa, fp) = (Self::value(a, x), Self::value(p, x));
            widen(&mut s[0], fa - fp);
            widen(&mut s[1], fa + fp);
        }
        Some(s)
    }

    /// Whether one of the two functions puts `t` and `r` in disjoint intervals, apart by more
    /// than both evaluations' rounding.
    #[inline]
    pub(crate) fn separated(&self, t: &[Span; 2], r: &[Span; 2]) -> bool {
        let gap = 2.0 * self.margin;
        t.iter()
            .zip(r)
            .any(|(t, r)| t.0 - r.1 > gap || r.0 - t.1 > gap)
    }

    /// The same-patch condition for triangle `t` next to plane `p`: its original corners
    /// strictly on one side of `p` (exact comparisons).
    pub(crate) fn off_plane(&self, t: u32, p: Plane) -> bool {
        let x = self.mesh.triangles[t as usize].map(|v| self.mesh.positions[v as usize][p.axis]);
        x.iter().all(|&x| x > p.c) || x.iter().all(|&x| x < p.c)
    }
}

/// A run's entry in the [`RunTable`]: its plane and the spans over its displaced corners.
type RunSpans = (Plane, [Span; 5]);

/// The crease rule's data of the runs it may look at: per run, its plane `x_j = c` and the
/// spans of `x_i − x_j` and `x_i + x_j` (`i = j + 1, j + 2`, mod 3) and of `x_j` over its
/// displaced corners, from which `b₁` and `b₂` against any other axis plane follow by a
/// constant shift.
pub(crate) struct RunTable<'c, 'a> {
    crease: &'c Crease<'a>,
    runs: &'c [Run],
    /// Per run: its entry in `info`, or `u32::MAX`.
    slot: Vec<u32>,
    /// The runs of the entries, and each entry, found when first asked for (session 17: half
    /// of the runs not pure within the pair reach have no foreign run within it, and no run
    /// asks about them).
    asked: Vec<u32>,
    info: Vec<OnceLock<Option<RunSpans>>>,
}

impl<'c, 'a> RunTable<'c, 'a> {
    /// The data of the runs of `open` (`(run, pair_pure)`: the uncertified runs) that are not
    /// pure within the pair reach: a run foreign to another within the pair reach sees that
    /// run's key in its pair window, so these are all the runs the rule asks about.
    pub(crate) fn new(
        crease: &'c Crease<'a>,
        runs: &'c [Run],
        open: &[(u32, bool)],
    ) -> RunTable<'c, 'a> {
        let asked: Vec<u32> = open.iter().filter(|o| !o.1).map(|o| o.0).collect();
        let mut slot = vec![u32::MAX; runs.len()];
        for (k, &r) in asked.iter().enumerate() {
            slot[r as usize] = k as u32;
        }
        let info = (0..asked.len()).map(|_| OnceLock::new()).collect();
        RunTable {
            crease,
            runs,
            slot,
            asked,
            info,
        }
    }

    /// The entry of `asked[k]`: its plane and the spans over its displaced corners.
    fn entry(&self, k: usize) -> Option<RunSpans> {
        let run = &self.runs[self.asked[k] as usize];
        let (mesh, moved) = (self.crease.mesh, self.crease.moved);
        let plane = self.crease.run_plane(run)?;
        let (j, u, w) = (plane.axis, (plane.axis + 1) % 3, (plane.axis + 2) % 3);
        let mut s = [(f64::INFINITY, f64::NEG_INFINITY); 5];
        for t in run.start..run.end {
            for v in mesh.triangles[t as usize] {
                let x = moved[v as usize];
                if !x.is_finite() {
                    return None;
                }
                let (xj, xu, xw) = (x[j] as f64, x[u] as f64, x[w] as f64);
                widen(&mut s[0], xu - xj);
                widen(&mut s[1], xw - xj);
                widen(&mut s[2], xu + xj);
                widen(&mut s[3], xw + xj);
                widen(&mut s[4], xj);
            }
        }
        Some((plane, s))
    }

    /// The spans of `b₁ = f_a − f_p` and `b₂ = f_a + f_p` over the displaced corners of a run
    /// whose entry is `(q, s)` (`q` is `a` or `p`): a constant shift of the stored spans, three
    /// f64 roundings of terms below `4x`, as in a direct evaluation (within the margin).
    fn spans(a: Plane, p: Plane, (q, s): &RunSpans) -> [Span; 2] {
        let shift = |(lo, hi): Span, k: f64| (lo + k, hi + k);
        let neg = |(lo, hi): Span| (-hi, -lo);
        let (ca, cp) = (a.c as f64, p.c as f64);
        if a.axis == p.axis {
            // Parallel planes: b₁ is constant, b₂ = 2·x_a − c_a − c_p.
            let x = s[4];
            return [
                (cp - ca, cp - ca),
                shift((2.0 * x.0, 2.0 * x.1), -(ca + cp)),
            ];
        }
        // The stored axis `q.axis` is `j`; the other plane's axis is `i`.
        let i = if q.axis == a.axis { p.axis } else { a.axis };
        let k = if i == (q.axis + 1) % 3 { 0 } else { 1 };
        // x_i − x_j is x_a − x_p when the run's plane is p, its negation when it is a.
        let d = if q.axis == p.axis { s[k] } else { neg(s[k]) };
        [shift(d, cp - ca), shift(s[2 + k], -(ca + cp))]
    }

    /// The one plane of runs `rel` (`None`: a run without an entry, or two planes).
    fn common_plane(&self, rel: &[u32]) -> Option<Plane> {
        let mut plane = None;
        for &r in rel {
            match (self.info(r).map(|i| i.0), plane) {
                (Some(p), None) => plane = Some(p),
                (Some(p), Some(q)) if p == q => {}
                _ => return None,
            }
        }
        plane
    }

    fn info(&self, r: u32) -> Option<&RunSpans> {
        let k = self.slot[r as usize] as usize;
        self.info.get(k)?.get_or_init(|| self.entry(k)).as_ref()
    }

    /// What the crease rule reads of run `r` for a triangle of plane `a` whose foreign
    /// runs all lie in `r`'s plane: that plane and the spans of `b₁`, `b₂` over `r` (`None`:
    /// `r` has no entry, and the rule clears no triangle with `r` among its runs). Found once
    /// per run and foreign run, for all the run's triangles ([`RunTable::clears_one_by_one`]).
    pub(crate) fn near_spans(&self, a: Plane, r: u32) -> Option<(Plane, [Span; 2])> {
        let i = self.info(r)?;
        Some((i.0, Self::spans(a, i.0, i)))
    }

    /// Whether triangle `t` of plane `a` needs no pair test: `rel`, its foreign runs within the
    /// pair reach, each given as its [`RunTable::near_spans`], is empty, or the crease rule
    /// (module docs) clears `t` against them: every run of `rel` lies in one plane `p` other
    /// than `a` (every triangle of another key, or none, within `2D` of `t` is in one of
    /// them), `t`'s original corners lie strictly on one side of `p`, and each run's spans are
    /// separated from `t`'s; read in order until the answer is known.
    pub(crate) fn clears_one_by_one(
        &self,
        t: u32,
        a: Plane,
        rel: impl Iterator<Item = Option<(Plane, [Span; 2])>>,
    ) -> bool {
        let mut common: Option<(Plane, [Span; 2])> = None;
        for r in rel {
            let Some((q, s)) = r else {
                return false;
            };
            if q == a {
                return false;
            }
            let ts = match common {
                Some((p, ts)) if p == q => ts,
                Some(_) => return false,
                None => {
                    if !self.crease.off_plane(t, q) {
                        return false;
                    }
                    let Some(ts) = self.crease.spans(a, q, t) else {
                        return false;
                    };
                    common = Some((q, ts));
                    ts
                }
            };
            if !self.crease.separated(&ts, &s) {
                return false;
            }
        }
        true
    }

    /// Whether the spans `ts` (of `b₁`, `b₂` for planes `a`, `p`) are separated from those of
    /// every run of `rel` (all with an entry in plane `p`).
    fn apart(&self, a: Plane, p: Plane, ts: &[Span; 2], rel: &[u32]) -> bool {
        rel.iter().all(|&r| {
            self.info(r)
                .is_some_and(|i| self.crease.separated(ts, &Self::spans(a, p, i)))
        })
    }

    /// [`RunTable::clears_one_by_one`] for every triangle of run `r` at once, against all its
    /// foreign runs `near` (a superset of each triangle's), with the run's box and spans:
    /// `true` clears them all, `false` decides nothing.
    pub(crate) fn clears_run(&self, r: u32, run: &Run, near: &[u32]) -> bool {
        let (Some(a), Some(own)) = (Crease::key_plane(run.key), self.info(r)) else {
            return false;
        };
        let Some(p) = self.common_plane(near).filter(|&p| p != a) else {
            return false;
        };
        // The run's box (its corners' exact f32 bounds) strictly on one side of `p`.
        if !(run.lo[p.axis] > p.c || run.hi[p.axis] < p.c) {
            return false;
        }
        self.apart(a, p, &Self::spans(a, p, own), near)
    }
}

#[cfg(test)]
mod tests {
    use solidtex_mesh::intersect::self_intersections;
    use solidtex_mesh::{Mesh, NoProgress, Vec3};

    use crate::guard_cert::certify_with;
    use crate::stage::Field;

    /// The boundary of a union of `h`-mm grid cells (`filled(i, j, k)`): watertight, outward.
    fn voxels(dims: [i32; 3], h: f32, filled: impl Fn(i32, i32, i32) -> bool) -> Mesh {
        solidtex_mesh::primitives::voxel_boundary(dims.map(|d| d.max(0) as u32), h, filled)
    }

    /// Directions: the normalised sum of the normals of the triangles whose centroid is within
    /// `radius` of the vertex (smoothed across the creases); heights between `lo` and `hi`
    /// mm, varying over a few mm.
    fn field(mesh: &Mesh, radius: f32, (lo, hi): (f32, f32)) -> Field {
        let centroids: Vec<(Vec3, Vec3)> = (0..mesh.triangles.len())
            .map(|t| {
                let [a, b, c] = mesh.corners(t);
                ((a + b + c) / 3.0, (b - a).cross(c - a).normalize())
            })
            .collect();
        let directions = mesh
            .positions
            .iter()
            .map(|p| {
                let s: Vec3 = centroids
                    .iter()
                    .filter(|(c, _)| c.distance(*p) < radius)
                    .map(|(_, n)| *n)
                    .sum();
                s.normalize_or_zero()
            })
            .collect();
        let heights = mesh
            .positions
            .iter()
            .map(|p| {
                let s = (1.7 * p.x + 0.3).sin() * (1.3 * p.y).cos() * (1.1 * p.z + 0.7).sin();
                lo + (hi - lo) * (0.5 + 0.5 * s)
            })
            .collect();
        Field {
            directions,
            heights,
            weights: vec![1.0; mesh.positions.len()],
            bed_z: None,
        }
    }

    /// The certificate with and without the crease rule on `mesh` displaced by `field`: every
    /// triangle of an intersecting pair of the displaced mesh (independent exact count) must
    /// be flagged by both, the crease rule flags a subset of the flat-patch rule's, and it
    /// clears at least `min_cleared` triangles. Returns (intersecting pairs, cleared).
    fn check(name: &str, mesh: &Mesh, field: &Field, min_cleared: usize) -> (usize, usize) {
        let d = (0..mesh.positions.len())
            .map(|v| (field.weights[v] * field.heights[v]).abs())
            .fold(0.0f32, f32::max);
        let reach = 2.0 * d + 0.9;
        let cert = certify_with(mesh, field, reach, None, true, &NoProgress);
        let plain = certify_with(mesh, field, reach, None, false, &NoProgress);
        assert!(cert.moved == plain.moved, "{name}");
        let out = Mesh::new(cert.moved.clone(), mesh.triangles.clone());
        let flagged: std::collections::HashSet<u32> = cert.flagged.iter().copied().collect();
        let before: std::collections::HashSet<u32> = plain.flagged.iter().copied().collect();
        assert!(flagged.is_subset(&before), "{name}");
        let pairs = self_intersections(&out);
        for p in &pairs {
            for t in p {
                assert!(
                    flagged.contains(t),
                    "{name}: triangle {t} of intersecting pair {p:?} cleared"
                );
            }
        }
        let cleared = before.len() - flagged.len();
        assert!(
            cleared >= min_cleared,
            "{name}: {cleared} cleared of {}",
            before.len()
        );
        (pairs.len(), cleared)
    }

    /// The hard cases: the inside corner of an L, a step, a T (the plate continues on both
    /// sides of the wall), a slot, a pocket (three planes at its corners), a cube; 0.25 mm
    /// cells.
    fn hard_cases() -> Vec<(&'static str, Mesh)> {
        vec![
            ("L", voxels([40, 40, 8], 0.25, |i, j, _| i < 12 || j < 12)),
            (
                "step",
                voxels([32, 12, 20], 0.25, |i, _, k| k < 8 || i < 16),
            ),
            (
                "tee",
                voxels([36, 12, 20], 0.25, |i, _, k| k < 6 || (16..22).contains(&i)),
            ),
            (
                "slot",
                voxels([32, 12, 20], 0.25, |i, _, k| {
                    !((14..18).contains(&i) && k >= 8)
                }),
            ),
            (
                "pocket",
                voxels([32, 32, 12], 0.25, |i, j, k| {
                    k < 6 || !((8..24).contains(&i) && (10..22).contains(&j))
                }),
            ),
            ("cube", voxels([32, 32, 32], 0.25, |_, _, _| true)),
        ]
    }

    /// Outward and inward (convex edges fold), mixed and shallow heights (mm), with the
    /// smoothing radius of the directions (mm).
    const FIELDS: [((f32, f32), f32); 4] = [
        ((0.05, 0.5), 0.3),
        ((-0.5, -0.05), 0.3),
        ((-0.4, 0.4), 0.5),
        ((0.1, 0.3), 0.2),
    ];

    /// On every hard case and field, crease-adjacent triangles do intersect after the deep
    /// displacements (asserted per case where the mesh folds): every triangle of such a pair
    /// must stay flagged, and the rule must clear triangles on every case.
    #[test]
    fn crease_rule_never_clears_an_intersecting_triangle() {
        for (name, mesh) in hard_cases() {
            let mut folds = 0;
            for (heights, radius) in FIELDS {
                let f = field(&mesh, radius, heights);
                let (pairs, _) = check(&format!("{name} {heights:?}"), &mesh, &f, 100);
                folds += pairs;
            }
            assert!(folds > 0, "{name}");
        }
    }

    /// The same with the triangle order shuffled and the corners rotated (runs of one
    /// triangle, boxes jumping across the mesh), the mesh moved far from the origin, and the
    /// bed clamp (a bed 0.3 mm above the bottom face: its corners are clamped, and they and
    /// their neighbours get no key).
    #[test]
    fn crease_rule_holds_shuffled_far_and_clamped() {
        for (name, mesh) in hard_cases() {
            let mut s = 0x9E37_79B9_7F4A_7C15u64;
            let mut next = || {
                s ^= s << 13;
                s ^= s >> 7;
                s ^= s << 17;
                s
            };
            let mut shuffled = mesh.clone();
            for i in (1..shuffled.triangles.len()).rev() {
                let j = (next() % (i as u64 + 1)) as usize;
                shuffled.triangles.swap(i, j);
                shuffled.triangles[i].rotate_left((next() % 3) as usize);
            }
            let mut far = mesh.clone();
            far.positions
                .iter_mut()
                .for_each(|p| *p += Vec3::new(3000.5, -2000.25, 1000.0));
            for (heights, radius) in FIELDS {
                let f = field(&mesh, radius, heights);
                check(&format!("{name} shuffled {heights:?}"), &shuffled, &f, 0);
                let f = field(&far, radius, heights);
                check(&format!("{name} far {heights:?}"), &far, &f, 100);
                let mut f = field(&mesh, radius, heights);
                f.bed_z = Some(0.3);
                check(&format!("{name} bed {heights:?}"), &mesh, &f, 100);
            }
        }
    }

    /// A run in no common plane keeps the band flagged: a cube (0.25 mm cells) displaced
    /// outward by 0.05 mm, and a small closed tetrahedron (no face in an axis plane) floating
    /// 0.1 mm above its top face, 0.3 mm from the edge with the face x = 8, moving 0.2 mm down
    /// through it. The top-face triangles under it have two foreign neighbours within 2D: the
    /// face x = 8 (one axis plane, separated by the bisector) and the tetrahedron. Ignoring runs
    /// without a plane (in `common_plane` and `apart`) clears a triangle of the intersecting
    /// pairs; checked by mutation (review10).
    #[test]
    fn a_run_in_no_plane_keeps_the_band_flagged() {
        let mut mesh = voxels([32, 32, 32], 0.25, |_, _, _| true);
        let cube_triangles = mesh.triangles.len();
        let n0 = mesh.positions.len() as u32;
        mesh.positions.extend([
            Vec3::new(7.55, 4.02, 8.1),
            Vec3::new(7.7, 4.0, 8.12),
            Vec3::new(7.62, 4.13, 8.14),
            Vec3::new(7.63, 4.05, 8.3),
        ]);
        for [a, b, c] in [[0, 2, 1], [0, 1, 3], [1, 2, 3], [2, 0, 3]] {
            mesh.triangles.push([n0 + a, n0 + b, n0 + c]);
        }
        let cube = Mesh::new(
            mesh.positions[..n0 as usize].to_vec(),
            mesh.triangles[..cube_triangles].to_vec(),
        );
        let mut f = field(&cube, 0.3, (0.05, 0.05));
        f.directions.extend([Vec3::NEG_Z; 4]);
        f.heights.extend([0.2; 4]);
        f.weights.extend([1.0; 4]);
        let cert = certify_with(&mesh, &f, 2.0 * 0.2 + 0.9, None, true, &NoProgress);
        let out = Mesh::new(cert.moved.clone(), mesh.triangles.clone());
        let pairs = self_intersections(&out);
        assert!(!pairs.is_empty(), "the tetrahedron must cross the top face");
        let flagged: std::collections::HashSet<u32> = cert.flagged.iter().copied().collect();
        for p in &pairs {
            for t in p {
                assert!(
                    flagged.contains(t),
                    "triangle {t} of intersecting pair {p:?} cleared"
                );
            }
        }
    }

    /// The flagged triangles do not depend on the thread count.
    #[test]
    fn crease_rule_is_thread_count_independent() {
        let (_, mesh) = hard_cases().swap_remove(4);
        let f = field(&mesh, 0.3, (-0.5, 0.5));
        let run = |threads: usize| {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap();
            pool.install(|| certify_with(&mesh, &f, 2.0, None, true, &NoProgress).flagged)
        };
        let one = run(1);
        assert!(!one.is_empty());
        for threads in [2, 3, 5] {
            assert_eq!(run(threads), one, "{threads} threads");
        }
    }
}

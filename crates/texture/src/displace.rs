//! The fused displacement pass of the unguarded stage: per vertex the mask weight, `f(p)` (only
//! where the weight is non-zero), the displaced position and the report's tally, in one pass
//! over vertex chunks. Separate passes cost a full-size array each (heights, weights) written
//! once and read once; the stage is memory bound, so fusing them is most of its speed.
//!
//! The arithmetic is exactly that of [`crate::stage::displaced_position`] (`m·f` in `f64`,
//! rounded once, bed clamp), so the output is bit-identical to the field-then-apply path the
//! guard uses.

use rayon::prelude::*;
use solidtex_mesh::Vec3;

use crate::HeightField;
use crate::masks::Marks;
use crate::stage::Tally;

/// Vertices per work item.
const CHUNK: usize = 1 << 13;

/// Vertices per batch of `f` evaluations ([`HeightField::heights`]).
const BATCH: usize = 256;

/// One batch's weights and the heights of its unmasked vertices, on the stack.
struct Batch {
    weights: [f32; BATCH],
    points: [Vec3; BATCH],
    heights: [f32; BATCH],
    unmasked: usize,
}

impl Batch {
    fn new() -> Self {
        Batch {
            weights: [0.0; BATCH],
            points: [Vec3::ZERO; BATCH],
            heights: [0.0; BATCH],
            unmasked: 0,
        }
    }

    /// The weights of vertices `base..base + ps.len()` ([`Marks::weight`]'s values, the kind
    /// of marks decided once per batch) and `f` at the unmasked ones (in vertex order; `f` is
    /// not evaluated where `m = 0`). A batch with no masked vertex, the common case, hands its
    /// points to `f` as they are (no copy).
    fn evaluate(&mut self, ps: &[Vec3], base: usize, field: &dyn HeightField, marks: &Marks) {
        let weights = &mut self.weights[..ps.len()];
        let range = base..base + ps.len();
        match (&marks.blended, &marks.masked) {
            (Some(b), _) => weights.copy_from_slice(&b[range]),
            (None, Some(m)) => {
                for (w, &m) in weights.iter_mut().zip(&m[range]) {
                    *w = if m { 0.0 } else { 1.0 };
                }
            }
            (None, None) => weights.fill(1.0),
        }
        let n = weights.iter().filter(|&&w| w != 0.0).count();
        self.unmasked = n;
        if n == ps.len() {
            field.heights(ps, &mut self.heights[..n]);
            return;
        }
        let mut k = 0;
        for (&w, &p) in weights.iter().zip(ps) {
            self.points[k] = p;
            k += (w != 0.0) as usize;
        }
        field.heights(&self.points[..n], &mut self.heights[..n]);
    }

    fn heights(&self) -> &[f32] {
        &self.heights[..self.unmasked]
    }
}

/// New positions, the tally of `m·f` and the number of clamped vertices.
pub(crate) struct Displaced {
    pub positions: Vec<Vec3>,
    pub tally: Tally,
    pub clamped: usize,
}

/// Moves every vertex by `m·f·n` with `m` from `marks`, `f` from `field` and `n` from `dirs`.
/// `dirs` is consumed: each direction is read once, just before its slot receives the new
/// position, so its buffer is the output (no second 24 MB array to allocate and first-touch).
pub(crate) fn displace(
    positions: &[Vec3],
    mut dirs: Vec<Vec3>,
    field: &dyn HeightField,
    marks: &Marks,
) -> Displaced {
    assert_eq!(dirs.len(), positions.len());
    let bed_z = marks.bed_z;
    #[cfg(target_arch = "x86_64")]
    let avx2 = std::is_x86_feature_detected!("avx2");
    let (tally, clamped) = dirs
        .par_chunks_mut(CHUNK)
        .enumerate()
        .map(|(c, out)| {
            let mut t = Tally::EMPTY;
            let mut clamped = 0;
            let mut batch = Batch::new();
            for (b, block) in out.chunks_mut(BATCH).enumerate() {
                let base = c * CHUNK + b * BATCH;
                let ps = &positions[base..base + block.len()];
                batch.evaluate(ps, base, field, marks);
                let mut done = 0;
                #[cfg(target_arch = "x86_64")]
                if avx2 && batch.unmasked == block.len() {
                    // SAFETY: the CPU supports AVX2 (checked above).
                    let (n, c) = unsafe { move_unmasked_avx2(ps, block, &batch, bed_z, &mut t) };
                    done = n;
                    clamped += c;
                }
                let mut heights = batch.heights()[done..].iter();
                for (i, o) in block.iter_mut().enumerate().skip(done) {
                    let p = ps[i];
                    let w = batch.weights[i];
                    if w == 0.0 {
                        // Masked: exactly unchanged, `m·f = 0` (f is not evaluated).
                        *o = p;
                        t.masked += 1;
                        t.min_d = t.min_d.min(0.0);
                        t.max_d = t.max_d.max(0.0);
                        continue;
                    }
                    let h = *heights.next().expect("one height per unmasked vertex");
                    *o = move_unmasked(p, *o, w, h, bed_z, &mut t, &mut clamped);
                }
            }
            (t, clamped)
        })
        .reduce(
            || (Tally::EMPTY, 0),
            |(a, ca), (b, cb)| (a.merge(b), ca + cb),
        );
    Displaced {
        positions: dirs,
        tally,
        clamped,
    }
}

/// Vertex `p` with direction `n`, weight `w ≠ 0` and height `h` moved (the formula of
/// [`crate::stage::displaced_position`]), counted into `t` and `clamped`.
#[inline(always)]
fn move_unmasked(
    p: Vec3,
    n: Vec3,
    w: f32,
    h: f32,
    bed_z: Option<f32>,
    t: &mut Tally,
    clamped: &mut usize,
) -> Vec3 {
    t.blended += (w < 1.0) as usize;
    let wd = w * h;
    t.min_d = t.min_d.min(wd);
    t.max_d = t.max_d.max(wd);
    let d = w as f64 * h as f64;
    let q = if d == 0.0 || n == Vec3::ZERO {
        p
    } else {
        let mut q = (p.as_dvec3() + n.as_dvec3() * d).as_vec3();
        if let Some(z) = bed_z.filter(|&z| q.z < z) {
            q.z = z;
            *clamped += 1;
        }
        q
    };
    t.displaced += (q != p) as usize;
    q
}

/// The loop of [`displace`] over the first `4·⌊n/4⌋` vertices of a batch without masked
/// vertices (so `heights[i]` belongs to vertex `i`), four at a time in AVX2 lanes; returns that
/// count and the number of clamped vertices, and adds to `t`.
///
/// The same IEEE operations per lane as the scalar loop, so the same bits: `m·f` as
/// `f64(m)·f64(f)`, each coordinate `f32(f64(p) + f64(n)·d)`, no FMA; the point stays where
/// `d = 0` or `n = 0` (compared as `f32`, so `-0.0` counts as zero); the bed clamp on the others.
/// The tally: `m < 1` counts as blended; `m·f` in `f32` into the running minimum and maximum
/// (`min`/`max` keep the running value when `m·f` is NaN, as `f32::min`/`f32::max` do; which
/// zero they keep may differ, and the report turns `-0.0` into `+0.0`); a vertex counts as
/// displaced when any coordinate compares unequal.
///
/// # Safety
/// The CPU must support AVX2.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn move_unmasked_avx2(
    ps: &[Vec3],
    out: &mut [Vec3],
    batch: &Batch,
    bed_z: Option<f32>,
    t: &mut Tally,
) -> (usize, usize) {
    use std::arch::x86_64::*;
    let n = out.len() / 4 * 4;
    assert!(ps.len() == out.len() && batch.unmasked == out.len() && out.len() <= BATCH);
    let one = _mm_set1_ps(1.0);
    let (mut lo, mut hi) = (_mm_set1_ps(f32::INFINITY), _mm_set1_ps(f32::NEG_INFINITY));
    let (mut blended, mut displaced, mut clamped) = (0u32, 0u32, 0u32);
    for i in (0..n).step_by(4) {
        let (p4, o4) = (&ps[i..i + 4], &mut out[i..i + 4]);
        // SAFETY: `i + 4 ≤ n ≤ BATCH` (unaligned loads of four `f32`).
        let (w, h) = unsafe {
            (
                _mm_loadu_ps(batch.weights.as_ptr().add(i)),
                _mm_loadu_ps(batch.heights.as_ptr().add(i)),
            )
        };
        blended += _mm_movemask_ps(_mm_cmplt_ps(w, one)).count_ones();
        let wd = _mm_mul_ps(w, h);
        // `minps(a, b)` gives `b` when `a` is NaN.
        lo = _mm_min_ps(wd, lo);
        hi = _mm_max_ps(wd, hi);
        let (p, dir) = (axis_lanes(p4), axis_lanes(o4));
        let (q, below) = displaced_lanes(&p, &dir, w, h, bed_z);
        clamped += _mm_movemask_ps(below).count_ones();
        displaced += _mm_movemask_ps(differ_lanes(&q, &p)).count_ones();
        o4.copy_from_slice(&points_of_lanes(&q));
    }
    let mut v = [[0.0f32; 4]; 2];
    // SAFETY: `v[k]` holds four `f32` (unaligned stores).
    unsafe {
        _mm_storeu_ps(v[0].as_mut_ptr(), lo);
        _mm_storeu_ps(v[1].as_mut_ptr(), hi);
    }
    // No NaN in the lanes (they start at ±∞ and keep the running value for a NaN).
    t.min_d = v[0].iter().copied().fold(t.min_d, f32::min);
    t.max_d = v[1].iter().copied().fold(t.max_d, f32::max);
    t.blended += blended as usize;
    t.displaced += displaced as usize;
    (n, clamped as usize)
}

/// The coordinates of four points, one register per axis (lane `l` is point `l`).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
#[inline]
pub(crate) fn axis_lanes(v: &[Vec3]) -> [std::arch::x86_64::__m128; 3] {
    use std::arch::x86_64::_mm_set_ps;
    let axis = |c: usize| _mm_set_ps(v[3][c], v[2][c], v[1][c], v[0][c]);
    [axis(0), axis(1), axis(2)]
}

/// The four points whose coordinates `q` holds one register per axis.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
#[inline]
pub(crate) fn points_of_lanes(q: &[std::arch::x86_64::__m128; 3]) -> [Vec3; 4] {
    let mut rows = [[0.0f32; 4]; 3];
    for c in 0..3 {
        // SAFETY: `rows[c]` holds four `f32` (unaligned store).
        unsafe { std::arch::x86_64::_mm_storeu_ps(rows[c].as_mut_ptr(), q[c]) };
    }
    std::array::from_fn(|l| Vec3::new(rows[0][l], rows[1][l], rows[2][l]))
}

/// `stage::displaced_point` for four vertices (positions `p`, directions `dir`, one register
/// per axis; weights `w`, heights `h`), with the scalar step's operations, so the same bits:
/// `d = f64(w)·f64(h)`; a vertex stays where `d = 0` or `n = 0`, else each coordinate is
/// `f32(f64(p) + f64(n)·d)`, then clamped up to `bed_z`. Returns the moved coordinates and the
/// lanes the bed clamp lowered onto the bed (none without a bed).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
#[inline]
pub(crate) fn displaced_lanes(
    p: &[std::arch::x86_64::__m128; 3],
    dir: &[std::arch::x86_64::__m128; 3],
    w: std::arch::x86_64::__m128,
    h: std::arch::x86_64::__m128,
    bed_z: Option<f32>,
) -> ([std::arch::x86_64::__m128; 3], std::arch::x86_64::__m128) {
    use std::arch::x86_64::*;
    let zero = _mm_setzero_ps();
    let d = _mm256_mul_pd(_mm256_cvtps_pd(w), _mm256_cvtps_pd(h));
    let moved = |c: usize| {
        _mm256_cvtpd_ps(_mm256_add_pd(
            _mm256_cvtps_pd(p[c]),
            _mm256_mul_pd(_mm256_cvtps_pd(dir[c]), d),
        ))
    };
    let mut q = [moved(0), moved(1), moved(2)];
    // Lanes that stay: `d = 0` or `n = 0`.
    let stay_d = {
        let m = _mm256_cmp_pd::<_CMP_EQ_OQ>(d, _mm256_setzero_pd());
        // Four 64-bit masks → four 32-bit masks (lane order kept).
        let m = _mm256_castpd_si256(m);
        let packed = _mm256_permutevar8x32_epi32(m, _mm256_setr_epi32(0, 2, 4, 6, 1, 3, 5, 7));
        _mm_castsi128_ps(_mm256_castsi256_si128(packed))
    };
    let n_zero = _mm_and_ps(
        _mm_and_ps(_mm_cmpeq_ps(dir[0], zero), _mm_cmpeq_ps(dir[1], zero)),
        _mm_cmpeq_ps(dir[2], zero),
    );
    let stay = _mm_or_ps(stay_d, n_zero);
    let below = match bed_z {
        Some(z) => {
            let bed = _mm_set1_ps(z);
            let below = _mm_andnot_ps(stay, _mm_cmplt_ps(q[2], bed));
            q[2] = _mm_blendv_ps(q[2], bed, below);
            below
        }
        None => zero,
    };
    for c in 0..3 {
        q[c] = _mm_blendv_ps(q[c], p[c], stay);
    }
    (q, below)
}

/// The lanes where some coordinate of `q` differs from `p` (a NaN differs).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
#[inline]
pub(crate) fn differ_lanes(
    q: &[std::arch::x86_64::__m128; 3],
    p: &[std::arch::x86_64::__m128; 3],
) -> std::arch::x86_64::__m128 {
    use std::arch::x86_64::*;
    _mm_or_ps(
        _mm_or_ps(_mm_cmpneq_ps(q[0], p[0]), _mm_cmpneq_ps(q[1], p[1])),
        _mm_cmpneq_ps(q[2], p[2]),
    )
}

#[cfg(test)]
mod tests {
    use solidtex_mesh::{NoProgress, primitives};

    use super::*;
    use crate::{TextureParams, apply, displacement_field, texture, texture_owned};

    /// `f(p) = x`, to see which points a batch evaluates.
    struct X;

    impl HeightField for X {
        fn height(&self, p: Vec3) -> f32 {
            p.x
        }
        fn max_abs_height(&self) -> f32 {
            f32::INFINITY
        }
        fn smallest_feature(&self) -> f32 {
            1.0
        }
    }

    fn marks(masked: Option<Vec<bool>>, blended: Option<Vec<f32>>) -> Marks {
        Marks {
            gaps: None,
            masked,
            blended,
            bed_z: None,
            bed_faces: 0,
        }
    }

    /// A batch's weights are [`Marks::weight`] for every kind of marks, and `f` is evaluated at
    /// exactly the unmasked points, in vertex order: batches with and without masked vertices,
    /// full and short.
    #[test]
    fn batch_weights_and_heights_follow_the_marks() {
        let n = 300;
        let ps: Vec<Vec3> = (0..n).map(|i| Vec3::new(i as f32, 1.0, 2.0)).collect();
        let some = |v: usize| v % 7 == 3 || v < 3;
        let kinds = [
            marks(None, None),
            marks(Some((0..n).map(some).collect()), None),
            marks(Some(vec![false; n]), None),
            marks(
                Some((0..n).map(some).collect()),
                Some(
                    (0..n)
                        .map(|v| if v % 5 == 0 { 0.0 } else { v as f32 / n as f32 })
                        .collect(),
                ),
            ),
        ];
        for m in &kinds {
            for (base, len) in [(0, BATCH), (BATCH, n - BATCH)] {
                let mut b = Batch::new();
                b.evaluate(&ps[base..base + len], base, &X, m);
                let w: Vec<f32> = (base..base + len).map(|v| m.weight(v)).collect();
                assert_eq!(b.weights[..len], w[..]);
                let unmasked: Vec<f32> = (base..base + len)
                    .filter(|&v| m.weight(v) != 0.0)
                    .map(|v| v as f32)
                    .collect();
                assert_eq!(b.heights(), &unmasked[..]);
            }
        }
    }

    /// The AVX2 loop moves and counts exactly as the scalar step, lane for lane: zero heights
    /// and directions (of either sign), blended weights, the bed clamp, NaN heights, lengths
    /// that leave a scalar tail.
    #[cfg(target_arch = "x86_64")]
    #[test]
    fn avx2_moves_equal_the_scalar_step() {
        if !std::is_x86_feature_detected!("avx2") {
            return; // nothing to compare on this CPU
        }
        let mut state = 0x2545_f491_4f6c_dd1du64;
        let mut next = move || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            (state >> 40) as f32 / (1u64 << 24) as f32 - 0.5
        };
        for (len, bed_z) in [(BATCH, Some(-0.2f32)), (BATCH - 3, None), (7, Some(0.1))] {
            let mut b = Batch::new();
            let ps: Vec<Vec3> = (0..len)
                .map(|_| Vec3::new(next(), next(), next()))
                .collect();
            let mut dirs: Vec<Vec3> = (0..len)
                .map(|i| match i % 9 {
                    0 => Vec3::ZERO,
                    1 => Vec3::new(-0.0, 0.0, -0.0),
                    2 => Vec3::new(0.0, 0.0, -1.0),
                    _ => Vec3::new(next(), next(), next()).normalize(),
                })
                .collect();
            for i in 0..len {
                b.weights[i] = if i % 4 == 1 { 0.25 + next() } else { 1.0 };
                b.heights[i] = match i % 11 {
                    0 => 0.0,
                    1 => -0.0,
                    2 => f32::NAN,
                    _ => next(),
                };
            }
            b.unmasked = len;
            let (mut ts, mut cs) = (Tally::EMPTY, 0);
            let expected: Vec<Vec3> = (0..len)
                .map(|i| {
                    let (w, h) = (b.weights[i], b.heights[i]);
                    move_unmasked(ps[i], dirs[i], w, h, bed_z, &mut ts, &mut cs)
                })
                .collect();
            let mut tv = Tally::EMPTY;
            // SAFETY: AVX2 is available (checked above).
            let (done, mut cv) = unsafe { move_unmasked_avx2(&ps, &mut dirs, &b, bed_z, &mut tv) };
            assert_eq!(done, len / 4 * 4);
            for i in done..len {
                let (w, h) = (b.weights[i], b.heights[i]);
                dirs[i] = move_unmasked(ps[i], dirs[i], w, h, bed_z, &mut tv, &mut cv);
            }
            let bits = |v: &[Vec3]| -> Vec<[u32; 3]> {
                v.iter().map(|p| p.to_array().map(f32::to_bits)).collect()
            };
            assert_eq!(bits(&dirs), bits(&expected));
            assert_eq!(cv, cs);
            assert_eq!(
                (tv.displaced, tv.blended, tv.masked),
                (ts.displaced, ts.blended, ts.masked)
            );
            assert_eq!((tv.min_d, tv.max_d), (ts.min_d, ts.max_d));
            assert!(ts.displaced > 0 && ts.blended > 0 && ts.displaced < len);
            assert!(bed_z.is_none() || cs > 0 || len < 10);
        }
    }

    /// The fused unguarded pass writes exactly the positions of the field-then-apply path (the
    /// guard's), bit for bit, with the bed clamp, a falloff blend and a hard selector.
    #[test]
    fn fused_pass_equals_field_then_apply() {
        let m = primitives::box_mesh(
            solidtex_mesh::Vec3::ZERO,
            solidtex_mesh::Vec3::splat(6.0),
            30,
        );
        for json in [
            r#"{"pattern": {"kind": "scales", "size": 1.0, "height": 0.5}, "guard": {"enabled": false}}"#,
            r#"{"pattern": {"kind": "noise", "amplitude": 0.3, "feature_size": 2.0, "seed": 3}, "mask": {"falloff": 1.0, "z_range": [5, 7]}, "guard": {"enabled": false}}"#,
        ] {
            let params: TextureParams = serde_json::from_str(json).unwrap();
            let (field, _) = displacement_field(&m, &params, &NoProgress).unwrap();
            let expected = apply(&m, &field);
            let (out, report) = texture(&m, &params, &NoProgress).unwrap();
            assert_eq!(out.triangles, expected.triangles);
            let (owned, owned_report) = texture_owned(m.clone(), &params, &NoProgress).unwrap();
            assert_eq!(owned_report, report);
            assert_eq!(owned.triangles, expected.triangles);
            assert!(
                owned
                    .positions
                    .iter()
                    .zip(&out.positions)
                    .all(|(a, b)| a.to_array().map(f32::to_bits) == b.to_array().map(f32::to_bits))
            );
            for (a, b) in out.positions.iter().zip(&expected.positions) {
                assert_eq!(
                    a.to_array().map(f32::to_bits),
                    b.to_array().map(f32::to_bits)
                );
            }
            let moved = m
                .positions
                .iter()
                .zip(&expected.positions)
                .filter(|(p, q)| p != q)
                .count();
            assert_eq!(report.displaced_vertices, moved);
            assert!(report.masked_vertices > 0 && moved > 0);
        }
    }
}

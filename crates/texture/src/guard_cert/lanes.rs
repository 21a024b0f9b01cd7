//! The certificate's displacement pass (`guard_cert::displace_and_code`) four vertices at a
//! time in AVX2 lanes (session 18: the scalar pass, with the tally, the box and the corners'
//! copies it took over, cost about 250 instructions per vertex on the bench cube).
//!
//! Every lane computes exactly what `vertex_step` computes for its vertex, with the same IEEE
//! operations in the same order (no FMA), so the outputs are the same bits: `m·f` as
//! `f64(m)·f64(f)`, each coordinate `f32(f64(p) + f64(n)·d)` (as `displace.rs`); the distance
//! `|q − p|` as `√((dx² + dy²) + dz²)` in `f32` (glam's `distance`); the reach of
//! `guard::Rays::reach` as `((margin + |d|) + max|f|)` against `2·|d|`. The comparisons keep
//! the scalar code's NaN rules: `minps`/`maxps` return their second operand when either is
//! NaN, so a running minimum or maximum kept in the second operand skips a NaN value as
//! `f32::min`/`f32::max` do, and `f32::max` of two values is emulated where either may be NaN.
//! The minima and maxima are reduced across lanes in another order than the scalar loop's:
//! the same values for finite inputs (the box is only used for finite ones), up to the sign of
//! a zero, which no user of them can see (the report turns `-0.0` into `+0.0`; the box only
//! enters through differences and absolute values).

use std::arch::x86_64::*;

use solidtex_mesh::Vec3;

use super::{CLAMPED, Corner, Measures, NEGATIVE, VertexSlices, residue_hash};
use crate::displace::{axis_lanes, differ_lanes, displaced_lanes, points_of_lanes};
use crate::guard::Rays;

/// The first `4·⌊n/4⌋` vertices of the chunk `input` (`n` its length) into `moved`, `code`
/// and `corners` (same offsets), their measures added to `m`; returns that count.
///
/// # Safety
/// The CPU must support AVX2.
#[target_feature(enable = "avx2")]
pub(super) fn vertices_avx2(
    input: &VertexSlices,
    bed_z: Option<f32>,
    measure: Option<&Rays>,
    moved: &mut [Vec3],
    code: &mut [u8],
    corners: &mut [Corner],
    m: &mut Measures,
) -> usize {
    let len = input.p.len();
    assert!(
        input.w.len() == len
            && input.h.len() == len
            && input.n.len() == len
            && moved.len() == len
            && code.len() == len
            && corners.len() == len
    );
    let n = len / 4 * 4;
    let (clamp, bed) = match bed_z {
        Some(z) => (true, _mm_set1_ps(z)),
        None => (false, _mm_setzero_ps()),
    };
    let zero = _mm_setzero_ps();
    let one = _mm_set1_ps(1.0);
    let half = _mm_set1_ps(0.5);
    let inf = _mm_set1_ps(f32::INFINITY);
    let abs = |x: __m128| _mm_andnot_ps(_mm_set1_ps(-0.0), x);
    let (min_wall, min_gap, max_abs) = match measure {
        Some(r) => (
            _mm_set1_ps(r.min_wall),
            _mm_set1_ps(r.min_gap),
            _mm_set1_ps(r.max_abs),
        ),
        None => (zero, zero, zero),
    };
    let mut bb_lo = [inf; 3];
    let mut bb_hi = [_mm_set1_ps(f32::NEG_INFINITY); 3];
    let (mut d_lo, mut d_hi) = (inf, _mm_set1_ps(f32::NEG_INFINITY));
    let (mut largest, mut reach) = (zero, zero);
    let mut finite = _mm_castsi128_ps(_mm_set1_epi32(-1));
    let (mut clamped, mut displaced, mut masked, mut blended) = (0u32, 0u32, 0u32, 0u32);
    for i in (0..n).step_by(4) {
        let (p4, n4) = (&input.p[i..i + 4], &input.n[i..i + 4]);
        // SAFETY: `i + 4 ≤ n ≤ len` (unaligned loads of four `f32`).
        let (w, h) = unsafe {
            (
                _mm_loadu_ps(input.w.as_ptr().add(i)),
                _mm_loadu_ps(input.h.as_ptr().add(i)),
            )
        };
        let (p, dir) = (axis_lanes(p4), axis_lanes(n4));
        let (q, below) = displaced_lanes(&p, &dir, w, h, bed_z);
        let is_zero = [0, 1, 2].map(|c| _mm_cmpeq_ps(dir[c], zero));
        let n_zero = _mm_and_ps(_mm_and_ps(is_zero[0], is_zero[1]), is_zero[2]);
        clamped += _mm_movemask_ps(below).count_ones();
        // The code: CLAMPED where the clamp may move the vertex (`d ≠ 0` in `f32`, NaN
        // included, and below the bed or clamped), the axis the direction is exactly along
        // where `d` is finite.
        let d = _mm_mul_ps(w, h);
        let maybe = if clamp {
            _mm_and_ps(
                _mm_cmpneq_ps(d, zero),
                _mm_or_ps(_mm_cmplt_ps(p[2], bed), below),
            )
        } else {
            zero
        };
        let d_finite = _mm_cmplt_ps(abs(d), inf);
        let along = |c: usize| {
            let (u, v) = ((c + 1) % 3, (c + 2) % 3);
            let only = _mm_and_ps(is_zero[u], is_zero[v]);
            let big = _mm_cmpgt_ps(abs(dir[c]), half);
            _mm_movemask_ps(_mm_and_ps(d_finite, _mm_and_ps(only, big)))
        };
        let axes = [along(0), along(1), along(2)];
        let negative = [0, 1, 2].map(|c| _mm_movemask_ps(_mm_cmplt_ps(dir[c], zero)));
        let maybe = _mm_movemask_ps(maybe);
        // The tally: displaced (a coordinate differs), masked (`w = 0`), blended
        // (`0 < w < 1`), the range of `d` (a NaN `d` keeps the running value).
        displaced += _mm_movemask_ps(differ_lanes(&q, &p)).count_ones();
        masked += _mm_movemask_ps(_mm_cmpeq_ps(w, zero)).count_ones();
        blended +=
            _mm_movemask_ps(_mm_and_ps(_mm_cmpgt_ps(w, zero), _mm_cmplt_ps(w, one))).count_ones();
        d_lo = _mm_min_ps(d, d_lo);
        d_hi = _mm_max_ps(d, d_hi);
        // `|q − p|` in `f32`, `√((dx² + dy²) + dz²)`.
        let delta = [0, 1, 2].map(|c| _mm_sub_ps(q[c], p[c]));
        let sq = |c: usize| _mm_mul_ps(delta[c], delta[c]);
        let dist = _mm_sqrt_ps(_mm_add_ps(_mm_add_ps(sq(0), sq(1)), sq(2)));
        largest = _mm_max_ps(dist, largest);
        if measure.is_some() {
            // `Rays::reach`: 0 where `d = 0` or `n = 0`, else `f32::max` of
            // `(margin + |d|) + max|f|` and `2·|d|`.
            let ad = abs(d);
            let margin = _mm_blendv_ps(min_gap, min_wall, _mm_cmplt_ps(d, zero));
            let r1 = _mm_add_ps(_mm_add_ps(margin, ad), max_abs);
            let r2 = _mm_mul_ps(_mm_set1_ps(2.0), ad);
            // `maxps(r1, r2)` is `r2` where either is NaN; `f32::max` keeps `r1` where only
            // `r2` is.
            let r = _mm_blendv_ps(_mm_max_ps(r1, r2), r1, _mm_cmpunord_ps(r2, r2));
            let none = _mm_or_ps(_mm_cmpeq_ps(d, zero), n_zero);
            reach = _mm_max_ps(_mm_andnot_ps(none, r), reach);
        }
        let sum = _mm_add_ps(_mm_add_ps(p[0], p[1]), p[2]);
        finite = _mm_and_ps(finite, _mm_cmplt_ps(abs(sum), inf));
        for c in 0..3 {
            bb_lo[c] = _mm_min_ps(bb_lo[c], p[c]);
            bb_hi[c] = _mm_max_ps(bb_hi[c], p[c]);
        }
        let points = points_of_lanes(&q);
        for l in 0..4 {
            let bit = |mask: i32| (mask >> l) & 1 != 0;
            let axis = match (bit(axes[0]), bit(axes[1]), bit(axes[2])) {
                (true, _, _) => 1 | (bit(negative[0]) as u8 * NEGATIVE),
                (_, true, _) => 2 | (bit(negative[1]) as u8 * NEGATIVE),
                (_, _, true) => 3 | (bit(negative[2]) as u8 * NEGATIVE),
                _ => 0,
            };
            let c = (bit(maybe) as u8 * CLAMPED) | axis;
            let q = points[l].to_array();
            moved[i + l] = points[l];
            code[i + l] = c;
            corners[i + l] = Corner {
                p: p4[l].to_array(),
                lift: match axis & 3 {
                    0 => 0.0,
                    a => q[(a - 1) as usize],
                },
                hash: residue_hash((input.base + i + l) as u32),
                code: c,
            };
        }
    }
    let lanes_of = |x: __m128| {
        let mut v = [0.0f32; 4];
        // SAFETY: `v` holds four `f32` (unaligned store).
        unsafe { _mm_storeu_ps(v.as_mut_ptr(), x) };
        v
    };
    // No NaN in the lanes (they start at ±∞ or 0 and keep the running value for a NaN).
    m.clamped += clamped as usize;
    let t = &mut m.tally;
    t.displaced += displaced as usize;
    t.masked += masked as usize;
    t.blended += blended as usize;
    t.min_d = lanes_of(d_lo).into_iter().fold(t.min_d, f32::min);
    t.max_d = lanes_of(d_hi).into_iter().fold(t.max_d, f32::max);
    m.largest = lanes_of(largest).into_iter().fold(m.largest, f32::max);
    m.reach = lanes_of(reach).into_iter().fold(m.reach, f32::max);
    m.finite &= _mm_movemask_ps(finite) == 0xF;
    let (lo, hi) = (bb_lo.map(lanes_of), bb_hi.map(lanes_of));
    for l in 0..4 {
        m.bb.min = m.bb.min.min(Vec3::new(lo[0][l], lo[1][l], lo[2][l]));
        m.bb.max = m.bb.max.max(Vec3::new(hi[0][l], hi[1][l], hi[2][l]));
    }
    n
}

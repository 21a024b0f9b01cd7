//! The vertex half of the normal pass: add up the per-thread fixed-point sums of each vertex,
//! normalise in `f64`, apply the feature test.
//!
//! The AVX2 copy does four vertices per step with the very operations of the scalar code (exact
//! `i32 → f64` conversion, `((x² + y²) + z²)`, `√`, one division per component, rounding to
//! `f32`; no FMA), so both give the same bits; the square roots and divisions, the cost of this
//! pass, run four at a time.

use glam::{DVec3, Vec3};

#[cfg(target_arch = "x86_64")]
use crate::lanes;

/// Sums the partial buffers for the vertices from `base` on, normalises into `out` (which holds
/// zeros) and returns the feature vertices among them and the number of zero normals. Feature
/// test: `|Σ θ·n| < cos_half · Σ θ` (see `normals::vertex_pass`).
#[inline(never)] // its own symbol in profiles; called once per chunk
pub(crate) fn reduce_chunk(
    partials: &[Vec<[i32; 4]>],
    base: usize,
    out: &mut [Vec3],
    cos_half: Option<f64>,
) -> (Vec<u32>, usize) {
    let parts: Vec<&[[i32; 4]]> = partials
        .iter()
        .map(|p| &p[base..base + out.len()])
        .collect();
    let mut feats = Vec::new();
    let mut zeros = 0;
    #[cfg(target_arch = "x86_64")]
    let done = if lanes::avx2() {
        // SAFETY: the CPU supports AVX2 (checked at run time just above).
        unsafe { reduce_avx2(&parts, base, out, cos_half, &mut feats, &mut zeros) }
    } else {
        0
    };
    #[cfg(not(target_arch = "x86_64"))]
    let done = 0;
    for i in done..out.len() {
        let mut s = [0i32; 4];
        for part in &parts {
            for a in 0..4 {
                s[a] = s[a].wrapping_add(part[i][a]);
            }
        }
        let d = DVec3::new(s[0] as f64, s[1] as f64, s[2] as f64);
        let len = d.length();
        if len > 0.0 {
            out[i] = (d / len).as_vec3();
            if cos_half.is_some_and(|c| len < c * s[3] as f64) {
                feats.push((base + i) as u32);
            }
        } else {
            zeros += 1;
        }
    }
    (feats, zeros)
}

/// The loop of [`reduce_chunk`] over the first `4·⌊n/4⌋` vertices; returns that count.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn reduce_avx2(
    parts: &[&[[i32; 4]]],
    base: usize,
    out: &mut [Vec3],
    cos_half: Option<f64>,
    feats: &mut Vec<u32>,
    zeros: &mut usize,
) -> usize {
    use std::arch::x86_64::*;
    let n = out.len() / 4 * 4;
    assert!(parts.iter().all(|p| p.len() == out.len()));
    let limit = _mm256_set1_pd(cos_half.unwrap_or(0.0));
    for i in (0..n).step_by(4) {
        let mut v = [_mm_setzero_si128(); 4];
        for part in parts {
            for (k, vk) in v.iter_mut().enumerate() {
                // SAFETY: `i + k < n ≤ part.len()` (asserted above); `[i32; 4]` is 16 bytes.
                let x = unsafe { _mm_loadu_si128(part.as_ptr().add(i + k).cast()) };
                *vk = _mm_add_epi32(*vk, x); // wrapping, as the scalar sum
            }
        }
        // Rows [x, y, z, θ] of the four vertices → one register per component.
        let t0 = _mm_unpacklo_epi32(v[0], v[1]);
        let t1 = _mm_unpacklo_epi32(v[2], v[3]);
        let t2 = _mm_unpackhi_epi32(v[0], v[1]);
        let t3 = _mm_unpackhi_epi32(v[2], v[3]);
        let x = _mm256_cvtepi32_pd(_mm_unpacklo_epi64(t0, t1));
        let y = _mm256_cvtepi32_pd(_mm_unpackhi_epi64(t0, t1));
        let z = _mm256_cvtepi32_pd(_mm_unpacklo_epi64(t2, t3));
        let len = _mm256_sqrt_pd(_mm256_add_pd(
            _mm256_add_pd(_mm256_mul_pd(x, x), _mm256_mul_pd(y, y)),
            _mm256_mul_pd(z, z),
        ));
        let valid = _mm256_cmp_pd::<_CMP_GT_OQ>(len, _mm256_setzero_pd());
        let mask = _mm256_movemask_pd(valid) as u32;
        *zeros += 4 - mask.count_ones() as usize;
        if mask == 0 {
            continue;
        }
        let mut c = [[0.0f32; 4]; 3];
        for (ca, a) in c.iter_mut().zip([x, y, z]) {
            // SAFETY: `ca` holds four `f32`.
            unsafe { _mm_storeu_ps(ca.as_mut_ptr(), _mm256_cvtpd_ps(_mm256_div_pd(a, len))) };
        }
        for k in 0..4 {
            if mask >> k & 1 != 0 {
                out[i + k] = Vec3::new(c[0][k], c[1][k], c[2][k]);
            }
        }
        if cos_half.is_some() {
            let theta = _mm256_cvtepi32_pd(_mm_unpackhi_epi64(t2, t3));
            let below = _mm256_cmp_pd::<_CMP_LT_OQ>(len, _mm256_mul_pd(limit, theta));
            let f = _mm256_movemask_pd(_mm256_and_pd(valid, below)) as u32;
            for k in 0..4 {
                if f >> k & 1 != 0 {
                    feats.push((base + i + k) as u32);
                }
            }
        }
    }
    n
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The AVX2 loop gives the scalar loop's normals, features and zero count, bit for bit,
    /// on sums of every kind: large, tiny, cancelling, wrapping, zero.
    #[test]
    fn avx2_reduction_is_bit_identical() {
        let n = 1003;
        let mut state = 0x9e37_79b9_7f4a_7c15u64;
        let mut next = move || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            state
        };
        let partials: Vec<Vec<[i32; 4]>> = (0..3)
            .map(|_| {
                (0..n)
                    .map(|v| {
                        let r = next();
                        let shift = (r % 31) as u32;
                        let c = |k: u32| ((r >> (16 * k)) as i32) >> shift;
                        match v % 11 {
                            0 => [0, 0, 0, 0],
                            1 => [i32::MAX, i32::MAX, 7, 1 << 24],
                            _ => [c(0), c(1), c(2), c(3).abs()],
                        }
                    })
                    .collect()
            })
            .collect();
        for cos_half in [None, Some(0.9659), Some(0.5)] {
            let scalar = {
                let mut out = vec![Vec3::ZERO; n - 6];
                let mut feats = Vec::new();
                let mut zeros = 0;
                for (i, o) in out.iter_mut().enumerate() {
                    let mut s = [0i32; 4];
                    for p in &partials {
                        for a in 0..4 {
                            s[a] = s[a].wrapping_add(p[i + 6][a]);
                        }
                    }
                    let d = DVec3::new(s[0] as f64, s[1] as f64, s[2] as f64);
                    let len = d.length();
                    if len > 0.0 {
                        *o = (d / len).as_vec3();
                        if cos_half.is_some_and(|c| len < c * s[3] as f64) {
                            feats.push((i + 6) as u32);
                        }
                    } else {
                        zeros += 1;
                    }
                }
                (out, feats, zeros)
            };
            let mut out = vec![Vec3::ZERO; n - 6];
            let (feats, zeros) = reduce_chunk(&partials, 6, &mut out, cos_half);
            let bits = |v: &[Vec3]| -> Vec<[u32; 3]> {
                v.iter().map(|p| p.to_array().map(f32::to_bits)).collect()
            };
            assert_eq!(bits(&out), bits(&scalar.0));
            assert_eq!((feats, zeros), (scalar.1, scalar.2));
            assert!(zeros > 0);
        }
    }
}

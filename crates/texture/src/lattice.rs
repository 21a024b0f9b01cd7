//! Point location in the lattices of the point-location textures.
//!
//! The close-packed lattice of the study (`scales`, `dots`): with nearest-neighbour distance `a`,
//! sites sit at `((2i + ((j + k) mod 2))·a/2, j·(√3/2)·a, k·(√3/2)·a)`: rows along X with spacing
//! `a`, each row and each layer shifted by `a/2` from its neighbours. For `a = 2s` this is the
//! study's cell `2s × √3s × √3s` (**Interpretation**: the printed cell sizes fix row and layer
//! spacing to `√3·s`; this is the packing of touching spheres of radius `s` with those spacings).

use glam::DVec3;

const HALF_SQRT3: f64 = 0.866_025_403_784_438_6;

pub use solidtex_setup::grid::floor;

/// The nearest integer to `x`, ties upwards (`floor(x + ½)`): for the nearest lattice site
/// either neighbour of a tie is equally near.
#[inline(always)]
pub fn round(x: f64) -> f64 {
    floor(x + 0.5)
}

/// Squared distance from `q` to the nearest site of the close-packed lattice of nearest-neighbour
/// distance `a`, and that site.
///
/// Only the rows `j0, j0+1` and layers `k0, k0+1` around `q` can hold the nearest site: the best
/// of those four rows is within `(a/2)² + 2·(√3a/4)² = 0.625a²`, while any other row is at least
/// `(√3a/2)² = 0.75a²` away in Y or Z alone.
#[inline]
pub fn nearest_close_packed(q: DVec3, a: f64) -> (f64, DVec3) {
    let row = HALF_SQRT3 * a;
    // Clamped so that `j0 + 1` and `j + k` cannot overflow for absurdly far (or NaN) points;
    // any part is far inside this range.
    const FAR: i64 = 1 << 60;
    let j0 = (floor(q.y / row) as i64).clamp(-FAR, FAR);
    let k0 = (floor(q.z / row) as i64).clamp(-FAR, FAR);
    let mut best = (f64::INFINITY, DVec3::ZERO);
    for j in j0..=j0 + 1 {
        for k in k0..=k0 + 1 {
            let shift = ((j + k).rem_euclid(2)) as f64 * 0.5;
            // Nearest site along the row: x = (i + shift)·a.
            let i = round(q.x / a - shift);
            let site = DVec3::new((i + shift) * a, j as f64 * row, k as f64 * row);
            let d2 = (q - site).length_squared();
            if d2 < best.0 {
                best = (d2, site);
            }
        }
    }
    best
}

/// Largest `|x/a|`, `|y/row|`, `|z/row|` for which [`nearest_close_packed_x4`] runs: below it the
/// lattice indices are exact integers in `f64`, as they are in the `i64` arithmetic of
/// [`nearest_close_packed`] (which saturates only far beyond).
const X4_LIMIT: f64 = (1u64 << 50) as f64;

/// [`nearest_close_packed`]'s squared distance for four points at once (coordinates by axis), in
/// AVX lanes, bit for bit the scalar result: the same IEEE operations in the same order on each
/// lane (no FMA), with the row and layer indices as exact integer-valued `f64` instead of `i64`
/// and `min` for the strict `<` of the scalar loop (the same value: distances are never NaN
/// here). `None` (the caller falls back to the scalar function) when a coordinate is NaN or
/// so large that the indices would not be exact integers.
///
/// Of the four candidate rows `(j0 + dj, k0 + dk)`, the two with `dj = dk` share the row shift
/// `((j0 + k0) mod 2)/2`, the two others the opposite one, so two nearest-site searches along X
/// serve all four rows.
///
/// # Safety
/// The CPU must support AVX.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx")]
#[inline]
pub unsafe fn nearest_close_packed_x4(q: [[f64; 4]; 3], a: f64) -> Option<[f64; 4]> {
    use std::arch::x86_64::*;
    // SAFETY: each `q[a]` holds four `f64` (unaligned loads).
    let (qx, qy, qz) = unsafe {
        (
            _mm256_loadu_pd(q[0].as_ptr()),
            _mm256_loadu_pd(q[1].as_ptr()),
            _mm256_loadu_pd(q[2].as_ptr()),
        )
    };
    let best = nearest_close_packed_lanes(qx, qy, qz, a)?;
    let mut out = [0.0; 4];
    // SAFETY: `out` holds four `f64` (unaligned store).
    unsafe { _mm256_storeu_pd(out.as_mut_ptr(), best) };
    Some(out)
}

/// [`nearest_close_packed_x4`] on coordinates already in registers (a caller that builds the
/// lanes in registers avoids storing them as scalars and reloading them as vectors, a load the
/// CPU cannot forward from the stores).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx")]
#[inline]
pub(crate) fn nearest_close_packed_lanes(
    qx: std::arch::x86_64::__m256d,
    qy: std::arch::x86_64::__m256d,
    qz: std::arch::x86_64::__m256d,
    a: f64,
) -> Option<std::arch::x86_64::__m256d> {
    use std::arch::x86_64::*;
    let row = HALF_SQRT3 * a;
    let (va, vrow) = (_mm256_set1_pd(a), _mm256_set1_pd(row));
    // The same quotients as the scalar `q.x / a`, `q.y / row`, `q.z / row`.
    let (x, y, z) = (
        _mm256_div_pd(qx, va),
        _mm256_div_pd(qy, vrow),
        _mm256_div_pd(qz, vrow),
    );
    let sign = _mm256_set1_pd(-0.0);
    let lim = _mm256_set1_pd(X4_LIMIT);
    let inside = |v: __m256d| _mm256_cmp_pd::<_CMP_LT_OQ>(_mm256_andnot_pd(sign, v), lim);
    let ok = _mm256_and_pd(_mm256_and_pd(inside(x), inside(y)), inside(z));
    if _mm256_movemask_pd(ok) != 0b1111 {
        return None;
    }
    let (half, one) = (_mm256_set1_pd(0.5), _mm256_set1_pd(1.0));
    let j0 = _mm256_floor_pd(y);
    let k0 = _mm256_floor_pd(z);
    let j1 = _mm256_add_pd(j0, one);
    let k1 = _mm256_add_pd(k0, one);
    // (j0 + k0) mod 2 ∈ {0, 1}, exact for integers below 2^52.
    let jk = _mm256_add_pd(j0, k0);
    let parity = _mm256_sub_pd(
        jk,
        _mm256_mul_pd(
            _mm256_set1_pd(2.0),
            _mm256_floor_pd(_mm256_mul_pd(jk, half)),
        ),
    );
    let shift_even = _mm256_mul_pd(parity, half); // rows (j0, k0) and (j0 + 1, k0 + 1)
    let shift_odd = _mm256_sub_pd(half, shift_even); // rows (j0, k0 + 1) and (j0 + 1, k0)
    // Scalar: i = round(q.x / a − shift) = floor((q.x / a − shift) + ½); site x = (i + shift)·a.
    let dx = |shift: __m256d| {
        let i = _mm256_floor_pd(_mm256_add_pd(_mm256_sub_pd(x, shift), half));
        _mm256_sub_pd(qx, _mm256_mul_pd(_mm256_add_pd(i, shift), va))
    };
    let (dx_even, dx_odd) = (dx(shift_even), dx(shift_odd));
    let d = |j: __m256d, v: __m256d| _mm256_sub_pd(v, _mm256_mul_pd(j, vrow));
    let (dy0, dy1, dz0, dz1) = (d(j0, qy), d(j1, qy), d(k0, qz), d(k1, qz));
    // `length_squared`: (dx² + dy²) + dz².
    let len2 = |dx: __m256d, dy: __m256d, dz: __m256d| {
        _mm256_add_pd(
            _mm256_add_pd(_mm256_mul_pd(dx, dx), _mm256_mul_pd(dy, dy)),
            _mm256_mul_pd(dz, dz),
        )
    };
    Some(_mm256_min_pd(
        _mm256_min_pd(len2(dx_even, dy0, dz0), len2(dx_odd, dy0, dz1)),
        _mm256_min_pd(len2(dx_odd, dy1, dz0), len2(dx_even, dy1, dz1)),
    ))
}

/// Calls `visit` for every integer cell at Chebyshev distance exactly `r` from `c`.
#[inline]
pub fn for_each_cell_in_ring(c: [i64; 3], r: i64, mut visit: impl FnMut([i64; 3])) {
    for dx in -r..=r {
        for dy in -r..=r {
            let edge = dx.abs() == r || dy.abs() == r;
            if edge {
                for dz in -r..=r {
                    visit([c[0] + dx, c[1] + dy, c[2] + dz]);
                }
            } else {
                visit([c[0] + dx, c[1] + dy, c[2] - r]);
                if r > 0 {
                    visit([c[0] + dx, c[1] + dy, c[2] + r]);
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Brute-force nearest site over a block of lattice indices.
    fn brute(q: DVec3, a: f64) -> f64 {
        let row = HALF_SQRT3 * a;
        let mut best = f64::INFINITY;
        for i in -8..8 {
            for j in -8..8 {
                for k in -8..8 {
                    let shift = ((j + k) as i64).rem_euclid(2) as f64 * 0.5;
                    let s = DVec3::new((i as f64 + shift) * a, j as f64 * row, k as f64 * row);
                    best = best.min((q - s).length_squared());
                }
            }
        }
        best
    }

    #[test]
    fn fast_floor_and_round() {
        for x in [
            -3.5,
            -2.0,
            -1e-300,
            -0.0,
            0.0,
            0.3,
            0.5,
            2.5,
            7.0,
            -7.25,
            1e15 + 0.5,
        ] {
            assert_eq!(floor(x), x.floor(), "{x}");
            assert_eq!(round(x), (x + 0.5).floor(), "{x}");
        }
    }

    #[test]
    fn nearest_site_matches_brute_force() {
        for n in 0..3000 {
            let t = n as f64;
            let q = DVec3::new(
                (t * 0.731).sin() * 4.0,
                (t * 0.377).cos() * 4.0,
                (t * 0.173).sin() * 4.0,
            );
            let (d2, _) = nearest_close_packed(q, 1.3);
            assert!((d2 - brute(q, 1.3)).abs() < 1e-12, "{q}");
        }
    }

    #[test]
    fn ring_visits_each_shell_cell_once() {
        for r in 0..4 {
            let mut seen = std::collections::HashSet::new();
            for_each_cell_in_ring([5, -2, 7], r, |c| assert!(seen.insert(c)));
            let side = 2 * r + 1;
            let inner = if r == 0 { 0 } else { (2 * r - 1).pow(3) };
            assert_eq!(seen.len() as i64, side.pow(3) - inner);
            assert!(
                seen.iter()
                    .all(|c| (c[0] - 5).abs().max((c[1] + 2).abs()).max((c[2] - 7).abs()) == r)
            );
        }
    }
}

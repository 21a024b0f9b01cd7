//! Eight `f32` lanes with element-wise operations written as fixed-length loops, which the
//! compiler turns into SIMD instructions on any target (no intrinsics). The arithmetic passes
//! read as plain formulas on `F8` values. The hottest loops (normal accumulation, ball sums)
//! also have a copy compiled with AVX2 enabled, chosen at run time ([`avx2`]): on SSE2 each
//! `F8` operation is two 4-lane instructions, on AVX2 one. Only the lane transposes of the
//! normal pass's AVX2 copy use intrinsics ([`avx2_lanes`]): they move data, never compute.

// Index loops over the lanes are the form the vectoriser reliably turns into SIMD.
#![allow(clippy::needless_range_loop)]

use std::ops::{Add, Div, Mul, Neg, Sub};

/// Number of lanes.
pub(crate) const N: usize = 8;

/// Whether the hot loops may run their AVX2 copies (eight lanes per instruction instead of
/// four). The copies are the same source compiled with AVX2 enabled (FMA stays off and Rust
/// never contracts `a * b + c`), so every lane sees the same IEEE operations in the same order
/// and the results are bit-identical with or without it.
#[inline]
#[cfg_attr(not(target_arch = "x86_64"), allow(dead_code))] // only the x86-64 paths ask
pub(crate) fn avx2() -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        std::is_x86_feature_detected!("avx2")
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        false
    }
}

/// Eight `f32` lanes.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct F8(pub [f32; N]);

macro_rules! binop {
    ($tr:ident, $f:ident, $op:tt) => {
        impl $tr for F8 {
            type Output = F8;
            #[inline(always)]
            fn $f(self, o: F8) -> F8 {
                let mut r = [0.0; N];
                for i in 0..N {
                    r[i] = self.0[i] $op o.0[i];
                }
                F8(r)
            }
        }
        impl $tr<f32> for F8 {
            type Output = F8;
            #[inline(always)]
            fn $f(self, o: f32) -> F8 {
                self.$f(F8::splat(o))
            }
        }
    };
}
binop!(Add, add, +);
binop!(Sub, sub, -);
binop!(Mul, mul, *);
binop!(Div, div, /);

impl Neg for F8 {
    type Output = F8;
    #[inline(always)]
    fn neg(self) -> F8 {
        F8::splat(0.0) - self
    }
}

/// A lane mask (all bits set or clear per lane, as the comparisons produce).
#[derive(Debug, Clone, Copy)]
pub(crate) struct M8([u32; N]);

impl F8 {
    #[inline(always)]
    pub fn splat(x: f32) -> F8 {
        F8([x; N])
    }

    /// Lanes `i .. i + N` of `s`.
    #[inline(always)]
    pub fn load(s: &[f32], i: usize) -> F8 {
        let mut r = [0.0; N];
        r.copy_from_slice(&s[i..i + N]);
        F8(r)
    }

    #[inline(always)]
    fn zip(self, o: F8, f: impl Fn(f32, f32) -> f32) -> F8 {
        let mut r = [0.0; N];
        for i in 0..N {
            r[i] = f(self.0[i], o.0[i]);
        }
        F8(r)
    }

    #[inline(always)]
    fn cmp(self, o: F8, f: impl Fn(f32, f32) -> bool) -> M8 {
        let mut r = [0u32; N];
        for i in 0..N {
            r[i] = if f(self.0[i], o.0[i]) { u32::MAX } else { 0 };
        }
        M8(r)
    }

    /// Minimum per lane (`minps` semantics: the second operand when either is NaN).
    #[inline(always)]
    pub fn min(self, o: F8) -> F8 {
        self.zip(o, |a, b| if a < b { a } else { b })
    }

    /// Maximum per lane (`maxps` semantics).
    #[inline(always)]
    pub fn max(self, o: F8) -> F8 {
        self.zip(o, |a, b| if a > b { a } else { b })
    }

    #[inline(always)]
    pub fn abs(self) -> F8 {
        let mut r = self.0;
        for x in &mut r {
            *x = f32::from_bits(x.to_bits() & 0x7fff_ffff);
        }
        F8(r)
    }

    #[inline(always)]
    pub fn sqrt(self) -> F8 {
        let mut r = self.0;
        for x in &mut r {
            *x = x.sqrt();
        }
        F8(r)
    }

    #[inline(always)]
    pub fn lt(self, o: F8) -> M8 {
        self.cmp(o, |a, b| a < b)
    }

    #[inline(always)]
    pub fn gt(self, o: F8) -> M8 {
        self.cmp(o, |a, b| a > b)
    }

    /// Truncates towards zero, for lanes known to be finite and within `±2^31`: those
    /// become one vector conversion (the saturating `as` does not vectorise on every target).
    /// Other lanes are first mapped into range (NaN → 0, clamped to `±2^30`), so the result
    /// is always defined.
    #[inline(always)]
    pub fn to_i32_in_range(self) -> [i32; N] {
        const LIMIT: f32 = 1_073_741_824.0;
        let mut r = [0i32; N];
        for i in 0..N {
            let x = self.0[i];
            let x = if x.is_nan() { 0.0 } else { x };
            let x = if x > LIMIT { LIMIT } else { x };
            let x = if x < -LIMIT { -LIMIT } else { x };
            // SAFETY: `x` is finite and |x| ≤ 2^30, representable as i32 after truncation.
            r[i] = unsafe { x.to_int_unchecked::<i32>() };
        }
        r
    }

    /// Sum of the lanes in a fixed order.
    #[inline(always)]
    pub fn sum(self) -> f32 {
        self.0.iter().sum()
    }
}

impl M8 {
    /// `a` where the mask is set, else `b`.
    #[inline(always)]
    pub fn select(self, a: F8, b: F8) -> F8 {
        let mut r = [0.0; N];
        for i in 0..N {
            r[i] = f32::from_bits((a.0[i].to_bits() & self.0[i]) | (b.0[i].to_bits() & !self.0[i]));
        }
        F8(r)
    }

    /// Both masks set.
    #[inline(always)]
    pub fn and(self, o: M8) -> M8 {
        let mut r = self.0;
        for i in 0..N {
            r[i] &= o.0[i];
        }
        M8(r)
    }
}

/// [`crate::normals::fast_atan2_upper`] on eight lanes (`y ≥ 0`).
#[inline(always)]
pub(crate) fn atan2_upper(y: F8, x: F8) -> F8 {
    let ax = x.abs();
    let (mn, mx) = (y.min(ax), y.max(ax));
    let a = mn / mx.max(F8::splat(f32::MIN_POSITIVE));
    let s = a * a;
    let poly = ((((((s * 0.006_811_796 - 0.033_604_212) * s + 0.079_623_64) * s - 0.132_333_38)
        * s
        + 0.198_078_14)
        * s
        - 0.333_173_7)
        * s
        + 0.999_996_1)
        * a;
    let r = y
        .gt(ax)
        .select(F8::splat(std::f32::consts::FRAC_PI_2) - poly, poly);
    x.lt(F8::splat(0.0))
        .select(F8::splat(std::f32::consts::PI) - r, r)
}

/// The lane transposes of the normal pass in AVX2 registers: the corner positions of eight
/// triangles into lanes, and a corner's four sums out of lanes into one row per triangle. The
/// portable code moves every value through the stack instead (72 scalar stores a group, read
/// back as vectors, which the CPU cannot forward from the stores). Only data moves here, so the
/// arithmetic, and every bit of the result, is the portable code's.
#[cfg(target_arch = "x86_64")]
pub(crate) mod avx2_lanes {
    use std::arch::x86_64::*;

    use glam::Vec3;

    use super::{F8, N};

    /// `p[corner][axis]` of the `N` triangles `tris`, loading each corner as four floats
    /// (`x, y, z` and the next vertex's `x`, which is dropped).
    ///
    /// # Safety
    /// The CPU supports AVX2, and `v + 1 < positions.len()` for every corner `v` of `tris`.
    #[target_feature(enable = "avx2")]
    #[inline]
    pub(crate) unsafe fn corners(positions: &[Vec3], tris: &[[u32; 3]; N]) -> [[F8; 3]; 3] {
        const { assert!(size_of::<Vec3>() == 12) };
        let row = |v: u32| {
            // SAFETY: `Vec3` is three `f32` (`repr(C)`, 12 bytes); the 16 bytes from vertex `v`
            // end inside vertex `v + 1`, which exists (the caller's guarantee).
            unsafe { _mm_loadu_ps(positions.as_ptr().add(v as usize).cast::<f32>()) }
        };
        let lanes = |mut x: __m256| {
            // An empty `asm` hides where the lanes came from: seeing the shuffles, LLVM splits
            // the arithmetic that follows back into scalar instructions.
            // SAFETY: the template is empty; the value stays in its register.
            unsafe {
                std::arch::asm!("/* {0} */", inout(ymm_reg) x, options(pure, nomem, nostack))
            };
            // SAFETY: `__m256` and `[f32; 8]` have the same size and no invalid values.
            F8(unsafe { std::mem::transmute::<__m256, [f32; N]>(x) })
        };
        let mut p = [[F8::splat(0.0); 3]; 3];
        for (k, pk) in p.iter_mut().enumerate() {
            // Triangles l and l + 4 in the low and high half of register l.
            let a: [__m256; 4] = std::array::from_fn(|l| {
                _mm256_insertf128_ps::<1>(
                    _mm256_castps128_ps256(row(tris[l][k])),
                    row(tris[l + 4][k]),
                )
            });
            // A 4 × 4 transpose in each half.
            let xy01 = _mm256_unpacklo_ps(a[0], a[1]);
            let zw01 = _mm256_unpackhi_ps(a[0], a[1]);
            let xy23 = _mm256_unpacklo_ps(a[2], a[3]);
            let zw23 = _mm256_unpackhi_ps(a[2], a[3]);
            *pk = [
                lanes(_mm256_shuffle_ps::<0x44>(xy01, xy23)),
                lanes(_mm256_shuffle_ps::<0xee>(xy01, xy23)),
                lanes(_mm256_shuffle_ps::<0x44>(zw01, zw23)),
            ];
        }
        p
    }

    /// The rows `[c₀, c₁, c₂, c₃]` of the eight lanes of `c` (a 4 × 8 transpose).
    ///
    /// # Safety
    /// The CPU supports AVX2.
    #[target_feature(enable = "avx2")]
    #[inline]
    pub(crate) unsafe fn rows(c: &[[i32; N]; 4]) -> [[i32; 4]; N] {
        // SAFETY: `[i32; 8]` and `__m256i` have the same size.
        let v = c.map(|x| unsafe { std::mem::transmute::<[i32; N], __m256i>(x) });
        let c01_lo = _mm256_unpacklo_epi32(v[0], v[1]);
        let c01_hi = _mm256_unpackhi_epi32(v[0], v[1]);
        let c23_lo = _mm256_unpacklo_epi32(v[2], v[3]);
        let c23_hi = _mm256_unpackhi_epi32(v[2], v[3]);
        // Lanes (0, 4), (1, 5), (2, 6), (3, 7) in the two halves of each.
        let pairs = [
            _mm256_unpacklo_epi64(c01_lo, c23_lo),
            _mm256_unpackhi_epi64(c01_lo, c23_lo),
            _mm256_unpacklo_epi64(c01_hi, c23_hi),
            _mm256_unpackhi_epi64(c01_hi, c23_hi),
        ];
        let row = |x: __m128i| {
            // SAFETY: `__m128i` and `[i32; 4]` have the same size and no invalid values.
            unsafe { std::mem::transmute::<__m128i, [i32; 4]>(x) }
        };
        std::array::from_fn(|l| {
            let p = pairs[l % 4];
            if l < 4 {
                row(_mm256_castsi256_si128(p))
            } else {
                row(_mm256_extracti128_si256::<1>(p))
            }
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lanes_match_scalar() {
        let y = F8([0.0, 1e-3, 1.0, 2.0, 250.0, 0.5, 3.0, 0.0]);
        let x = F8([0.0, -1.0, 1.0, -2.0, 3.0, -0.0, -7.0, -1.0]);
        let r = atan2_upper(y, x);
        for i in 0..N {
            assert_eq!(
                r.0[i],
                crate::normals::fast_atan2_upper(y.0[i], x.0[i]),
                "lane {i}"
            );
        }
        let m = y.gt(x);
        assert_eq!(m.select(y, x).0, y.max(x).0);
        let v = F8([-1.5, 2.5, -0.0, 7.9, -7.9, 0.0, 1e9, -1e9]);
        let e = [-1, 2, 0, 7, -7, 0, 1_000_000_000, -1_000_000_000];
        assert_eq!(v.to_i32_in_range(), e);
        let odd = F8([
            f32::NAN,
            f32::INFINITY,
            -f32::INFINITY,
            3e9,
            0.0,
            0.0,
            0.0,
            0.0,
        ]);
        assert_eq!(
            odd.to_i32_in_range()[..4],
            [0, 1 << 30, -(1 << 30), 1 << 30]
        );
    }
}

//! The vertex sums of the normal pass and their reduction.
//!
//! Storage: each accumulation chunk adds into a [`Window`], a range `[lo, hi)` of vertex slots
//! that is zeroed lazily as the chunk's corners reach new vertices, plus a list of the few
//! corners far outside it ("spills": on a spatially ordered mesh, the vertices a chunk shares
//! with faces listed long before). A chunk of a grid-like mesh thus zeroes, fills and hands over
//! only its own part of the vertex array, each slot while it is in cache, instead of a full-size
//! array per chunk that is zeroed up front, filled and read back from memory. A mesh in no
//! useful order makes a chunk spill more than [`Window`]'s limit; from then on its window
//! grows to any corner, which is the full-size array again.
//!
//! Reduction: add up the windows covering each vertex and its spills, normalise in `f64`, apply
//! the feature test. The AVX2 copy does four vertices per step with the very operations of the
//! scalar code (exact `i32 → f64` conversion, `((x² + y²) + z²)`, `√`, one division per
//! component, rounding to `f32`; no FMA), so both give the same bits; the square roots and
//! divisions, the cost of this pass, run four at a time. Integer sums are associative, so which
//! chunk held a contribution never changes a bit.

use std::mem::MaybeUninit;

use glam::{DVec3, Vec3};

#[cfg(target_arch = "x86_64")]
use crate::lanes;

/// One fixed-point contribution `[θ·nx, θ·ny, θ·nz, θ]` for a vertex.
pub(crate) type Sum = [i32; 4];

/// A chunk's sums: slots `[lo, hi)` of a vertex array (zeroed as the window grows), plus the
/// corners that were added outside it.
#[derive(Debug)]
pub(crate) struct Window {
    /// One slot per vertex; exactly `[lo, hi)` is initialised.
    slots: Box<[MaybeUninit<Sum>]>,
    lo: usize,
    hi: usize,
    /// Contributions to vertices outside the window, in no order.
    pub spills: Vec<(u32, Sum)>,
    /// Spills allowed before the window stops refusing far vertices.
    spill_limit: usize,
}

/// How far (vertices) a window grows towards a corner outside it rather than spill the corner:
/// 1 MB of slots, well above the vertex distance of the rows of a grid-like mesh.
const REACH: usize = 1 << 16;

/// Slots zeroed beyond the highest new corner, so the window grows once per few blocks.
const AHEAD: usize = 2048;

impl Window {
    /// An empty window over `n` vertices for a chunk of `triangles` triangles.
    ///
    /// Spill limit: one corner in 96, past which the window takes every corner. A cube's
    /// later chunks spill a few corners per thousand (the edges to faces listed long before:
    /// 279 and 781 of the 480 k corners of the second and third chunk of a 480 k-triangle
    /// cube); a mesh in no useful order reaches the limit within its first blocks, and the
    /// spills it leaves to sort cost little (`bench_normals interleaved`: 3–12 % more CPU
    /// than one full-size array per chunk).
    pub fn new(n: usize, triangles: usize) -> Self {
        Window {
            slots: Box::new_uninit_slice(n),
            lo: 0,
            hi: 0,
            spills: Vec::new(),
            spill_limit: triangles / 32,
        }
    }

    /// Grows the window towards `[min, max]` (vertex ids) where that is near enough, or always
    /// once the spill limit is reached; whether all of `[min, max]` is then inside.
    #[inline]
    pub fn cover(&mut self, min: usize, max: usize) -> bool {
        if min >= self.lo && max < self.hi {
            return true;
        }
        let n = self.slots.len();
        assert!(max < n, "vertex {max} of {n}");
        let any = self.spills.len() > self.spill_limit;
        if self.lo == self.hi {
            // The first corners place the window (the first alone when they are far apart).
            let start = if max - min < REACH { min } else { max };
            self.lo = start;
            self.hi = start;
        }
        let (mut lo, mut hi) = (self.lo, self.hi);
        if min < lo && (any || lo - min <= REACH) {
            lo = min;
        }
        if max >= hi && (any || max - hi < REACH) {
            hi = (max + 1 + AHEAD).min(n);
        }
        self.slots[lo..self.lo].fill(MaybeUninit::new([0; 4]));
        self.slots[self.hi..hi].fill(MaybeUninit::new([0; 4]));
        (self.lo, self.hi) = (lo, hi);
        min >= lo && max < hi
    }

    /// The initialised slots, the vertex id of the first, and the spill list.
    #[inline]
    pub fn parts_mut(&mut self) -> (&mut [Sum], usize, &mut Vec<(u32, Sum)>) {
        let s = &mut self.slots[self.lo..self.hi];
        // SAFETY: `[lo, hi)` is initialised (`cover` zeroes every slot it adds to the window),
        // and `MaybeUninit<T>` has the layout of `T`.
        let s = unsafe { &mut *(s as *mut [MaybeUninit<Sum>] as *mut [Sum]) };
        (s, self.lo, &mut self.spills)
    }

    /// The initialised slots and the vertex id of the first.
    pub fn slots(&self) -> (&[Sum], usize) {
        let s = &self.slots[self.lo..self.hi];
        // SAFETY: as in `slots_mut`.
        let s = unsafe { &*(s as *const [MaybeUninit<Sum>] as *const [Sum]) };
        (s, self.lo)
    }

    /// A window over all `n` vertices from the start: the plain full-size array, for tests.
    #[cfg(test)]
    pub fn full(n: usize) -> Self {
        let mut w = Window::new(n, 0);
        w.slots.fill(MaybeUninit::new([0; 4]));
        w.hi = n;
        w
    }

    /// Whether the window has stopped spilling (it takes every corner now).
    #[cfg(test)]
    pub fn takes_all(&self) -> bool {
        self.spills.len() > self.spill_limit
    }

    /// All sums as one array of `n` (spills added in), for tests.
    #[cfg(test)]
    pub fn dense(&self) -> Vec<Sum> {
        let mut d = vec![[0i32; 4]; self.slots.len()];
        let (s, lo) = self.slots();
        d[lo..lo + s.len()].copy_from_slice(s);
        for (v, w) in &self.spills {
            add(&mut d[*v as usize], w);
        }
        d
    }
}

/// `a += b`, wrapping as every sum of the pass.
#[inline(always)]
pub(crate) fn add(a: &mut Sum, b: &Sum) {
    for c in 0..4 {
        a[c] = a[c].wrapping_add(b[c]);
    }
}

/// Reduces the vertices from `base` on into `out`, writing every element: sums the windows that
/// cover each vertex and its `spills` (all chunks', sorted by vertex), normalises (zero where
/// the sum is), and returns the feature vertices among them and the number of zero normals. Feature test:
/// `|Σ θ·n| < cos_half · Σ θ` (see `normals::vertex_pass`).
#[inline(never)] // its own symbol in profiles; called once per chunk
pub(crate) fn reduce_chunk(
    windows: &[(&[Sum], usize)],
    spills: &[(u32, Sum)],
    base: usize,
    out: &mut [MaybeUninit<Vec3>],
    cos_half: Option<f64>,
) -> (Vec<u32>, usize) {
    let end = base + out.len();
    let first = spills.partition_point(|s| (s.0 as usize) < base);
    let last = spills.partition_point(|s| (s.0 as usize) < end);
    let spills = &spills[first..last];
    // Runs between window ends have the same set of windows.
    let mut cuts: Vec<usize> = windows
        .iter()
        .flat_map(|&(s, lo)| [lo, lo + s.len()])
        .filter(|&c| c > base && c < end)
        .chain([end])
        .collect();
    cuts.sort_unstable();
    cuts.dedup();
    let mut feats = Vec::new();
    let mut zeros = 0;
    let mut r = Reducer {
        cos_half,
        feats: &mut feats,
        zeros: &mut zeros,
    };
    let (mut x, mut next) = (base, 0);
    for y in cuts {
        let parts: Vec<(&[Sum], usize)> = windows
            .iter()
            .copied()
            .filter(|&(s, lo)| lo <= x && y <= lo + s.len())
            .collect();
        let slices = |a: usize, b: usize| -> Vec<&[Sum]> {
            parts.iter().map(|&(s, lo)| &s[a - lo..b - lo]).collect()
        };
        while x < y {
            // Up to the next vertex with spills, then that vertex alone.
            let stop = spills.get(next).map_or(y, |s| (s.0 as usize).min(y));
            r.run(&slices(x, stop), x, &mut out[x - base..stop - base]);
            if stop == y {
                x = y;
                break;
            }
            let mut sum = [0i32; 4];
            for p in slices(stop, stop + 1) {
                add(&mut sum, &p[0]);
            }
            while spills.get(next).is_some_and(|s| s.0 as usize == stop) {
                add(&mut sum, &spills[next].1);
                next += 1;
            }
            r.finish(sum, stop, &mut out[stop - base]);
            x = stop + 1;
        }
    }
    (feats, zeros)
}

/// Where the reduction of one chunk puts features and zero counts.
struct Reducer<'a> {
    cos_half: Option<f64>,
    feats: &'a mut Vec<u32>,
    zeros: &'a mut usize,
}

impl Reducer<'_> {
    /// Vertices `base ..` from the sums of `parts` (equal lengths, one per covering window);
    /// writes all of `out`.
    fn run(&mut self, parts: &[&[Sum]], base: usize, out: &mut [MaybeUninit<Vec3>]) {
        #[cfg(target_arch = "x86_64")]
        let done = if lanes::avx2() {
            // SAFETY: the CPU supports AVX2 (checked at run time just above).
            unsafe { reduce_avx2(parts, base, out, self.cos_half, self.feats, self.zeros) }
        } else {
            0
        };
        #[cfg(not(target_arch = "x86_64"))]
        let done = 0;
        for i in done..out.len() {
            let mut s = [0i32; 4];
            for part in parts {
                add(&mut s, &part[i]);
            }
            self.finish(s, base + i, &mut out[i]);
        }
    }

    /// Vertex `v` from its total sum `s`.
    #[inline(always)]
    fn finish(&mut self, s: Sum, v: usize, out: &mut MaybeUninit<Vec3>) {
        let d = DVec3::new(s[0] as f64, s[1] as f64, s[2] as f64);
        let len = d.length();
        if len > 0.0 {
            out.write((d / len).as_vec3());
            if self.cos_half.is_some_and(|c| len < c * s[3] as f64) {
                self.feats.push(v as u32);
            }
        } else {
            out.write(Vec3::ZERO);
            *self.zeros += 1;
        }
    }
}

/// The loop of [`Reducer::run`] over the first `4·⌊n/4⌋` vertices (writing each); returns that
/// count.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn reduce_avx2(
    parts: &[&[[i32; 4]]],
    base: usize,
    out: &mut [MaybeUninit<Vec3>],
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
        let mut c = [[0.0f32; 4]; 3];
        for (ca, a) in c.iter_mut().zip([x, y, z]) {
            // `+0.0` where the sum is zero (its `0 / 0` is masked off), as the scalar code.
            let q = _mm256_and_pd(_mm256_div_pd(a, len), valid);
            // SAFETY: `ca` holds four `f32`.
            unsafe { _mm_storeu_ps(ca.as_mut_ptr(), _mm256_cvtpd_ps(q)) };
        }
        for k in 0..4 {
            out[i + k].write(Vec3::new(c[0][k], c[1][k], c[2][k]));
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

    /// The reduction gives the scalar formula's normals, features and zero count on the dense
    /// sums, bit for bit: AVX2 and scalar loops alike, on sums of every kind (large, tiny,
    /// cancelling, wrapping, zero), with windows that cover parts of the chunk and spills
    /// (several for one vertex, some where no window is).
    #[test]
    fn reduction_of_windows_and_spills_is_bit_identical() {
        let n = 1003;
        let mut state = 0x9e37_79b9_7f4a_7c15u64;
        let mut next = move || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            state
        };
        let mut sum = |v: usize| -> Sum {
            let r = next();
            let shift = (r % 31) as u32;
            let c = |k: u32| ((r >> (16 * k)) as i32) >> shift;
            match v % 11 {
                0 => [0, 0, 0, 0],
                1 => [i32::MAX, i32::MAX, 7, 1 << 24],
                _ => [c(0), c(1), c(2), c(3).abs()],
            }
        };
        // Windows [0, 900), [100, 700), [650, 1003); spills every 37th vertex (twice on every
        // 74th), and on 950..960 where only the last window is.
        let ranges = [(0, 900), (100, 700), (650, n)];
        let windows: Vec<Vec<Sum>> = ranges
            .iter()
            .map(|&(a, b)| (a..b).map(&mut sum).collect())
            .collect();
        let mut spills: Vec<(u32, Sum)> = (0..n)
            .filter(|v| v % 37 == 0 || (950..960).contains(v))
            .flat_map(|v| std::iter::repeat_n(v, 1 + (v % 74 == 0) as usize))
            .map(|v| (v as u32, sum(v)))
            .collect();
        spills.sort_unstable_by_key(|s| s.0);
        let mut dense = vec![[0i32; 4]; n];
        for (w, &(a, _)) in windows.iter().zip(&ranges) {
            for (i, s) in w.iter().enumerate() {
                add(&mut dense[a + i], s);
            }
        }
        for (v, s) in &spills {
            add(&mut dense[*v as usize], s);
        }
        let views: Vec<(&[Sum], usize)> = windows
            .iter()
            .zip(&ranges)
            .map(|(w, &(a, _))| (&w[..], a))
            .collect();
        for cos_half in [None, Some(0.9659), Some(0.5)] {
            let scalar = {
                let mut out = vec![Vec3::ZERO; n - 6];
                let mut feats = Vec::new();
                let mut zeros = 0;
                for (i, o) in out.iter_mut().enumerate() {
                    let s = dense[i + 6];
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
            // Garbage in `out` must be overwritten everywhere.
            let mut out = vec![MaybeUninit::new(Vec3::splat(f32::NAN)); n - 6];
            let (feats, zeros) = reduce_chunk(&views, &spills, 6, &mut out, cos_half);
            // SAFETY: `reduce_chunk` writes every element (and they were initialised anyway).
            let out: Vec<Vec3> = out
                .into_iter()
                .map(|v| unsafe { v.assume_init() })
                .collect();
            let bits = |v: &[Vec3]| -> Vec<[u32; 3]> {
                v.iter().map(|p| p.to_array().map(f32::to_bits)).collect()
            };
            assert_eq!(bits(&out), bits(&scalar.0));
            assert_eq!((feats, zeros), (scalar.1, scalar.2));
            assert!(zeros > 0);
        }
    }
}

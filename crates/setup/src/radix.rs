//! The stable radix sort of the band's candidates and of the surfel entries, split over threads.
//!
//! Both sorts were sequential sections of the stage (about 7 ms of its ~100 ms wall time on the
//! 2 M-vertex cube). Each pass is split over contiguous ranges of digits of about equal counts:
//! a group's output is one contiguous slice, so the groups write disjoint memory with no shared
//! writes, and each reads the whole input in order (stable). Same result as one thread, bit
//! for bit.

use rayon::prelude::*;

/// Largest digit (bits); 14 keeps the counts (128 KiB) in L2.
const MAX_DIGIT_BITS: u32 = 14;

/// Entries per thread below which a pass stays on one thread (its split costs more than it
/// saves).
const MIN_PER_GROUP: usize = 1 << 15;

/// Stable sort of the concatenation of `parts` by the low `bits` bits of each entry's high
/// 32-bit word (the higher bits must be zero): a least-significant-digit radix sort with digits
/// of at most 14 bits (as few passes as that allows: a 28-bit key takes two), linear in the
/// number of entries. Entries that come ascending in their low word end up ascending in the
/// whole `u64`. The first pass reads the parts (they are not concatenated first).
pub(crate) fn sort_parts_by_high_word(parts: &[Vec<u64>], bits: u32) -> Vec<u64> {
    let slices: Vec<&[u64]> = parts.iter().map(Vec::as_slice).collect();
    let n = slices.iter().map(|s| s.len()).sum();
    if bits == 0 {
        return slices.concat();
    }
    sort_in_groups(&slices, bits, groups_for(n))
}

/// Digit groups (threads) for `n` entries.
fn groups_for(n: usize) -> usize {
    rayon::current_num_threads().min(n / MIN_PER_GROUP).max(1)
}

/// The sort of the concatenated `parts` (`bits > 0`) with each scatter split into `groups`
/// digit ranges.
fn sort_in_groups(parts: &[&[u64]], bits: u32, groups: usize) -> Vec<u64> {
    let passes = bits.div_ceil(MAX_DIGIT_BITS);
    let digit_bits = bits.div_ceil(passes);
    let mask = (1u64 << digit_bits) - 1;
    let pass = |parts: &[&[u64]], out: &mut [u64], p: u32| {
        let shift = 32 + p * digit_bits;
        let digit = move |x: u64| ((x >> shift) & mask) as usize;
        let starts = digit_starts(parts, 1 << digit_bits, digit);
        scatter(parts, out, &starts, groups, digit);
    };
    let mut out = zeroed(parts.iter().map(|s| s.len()).sum());
    pass(parts, &mut out, 0);
    if passes == 1 {
        return out;
    }
    let mut tmp = zeroed(out.len());
    for p in 1..passes {
        pass(&chunks(&out, groups), &mut tmp, p);
        std::mem::swap(&mut out, &mut tmp);
    }
    out
}

/// `n` zeros, written by all threads: the allocator hands out reused memory here, which a
/// plain `vec![0; n]` zeroes on the calling thread alone (a sequential section).
fn zeroed(n: usize) -> Vec<u64> {
    let mut v = Vec::with_capacity(n);
    v.par_extend(rayon::iter::repeat_n(0u64, n));
    v
}

/// `v` cut into `groups` parts of about equal length.
fn chunks(v: &[u64], groups: usize) -> Vec<&[u64]> {
    v.chunks(v.len().div_ceil(groups).max(1)).collect()
}

/// Where each digit's entries start in the output (`digits + 1` entries, the last the total).
/// Counted per part in parallel, then summed: integer counts, any split gives the same.
fn digit_starts(
    parts: &[&[u64]],
    digits: usize,
    digit: impl Fn(u64) -> usize + Sync,
) -> Vec<usize> {
    let count = |mut c: Vec<usize>, part: &&[u64]| {
        for &x in *part {
            c[digit(x)] += 1;
        }
        c
    };
    let mut counts = if parts.len() > 1 {
        parts
            .par_iter()
            .fold(|| vec![0usize; digits], count)
            .reduce_with(|mut a, b| {
                a.iter_mut().zip(&b).for_each(|(x, y)| *x += y);
                a
            })
            .expect("more than one part")
    } else {
        parts.iter().fold(vec![0usize; digits], count)
    };
    let mut sum = 0;
    for c in &mut counts {
        (*c, sum) = (sum, sum + *c);
    }
    counts.push(sum);
    counts
}

/// One stable counting-sort pass from the concatenated `parts` into `out`: the digits are cut
/// into `groups` contiguous ranges of about `out.len() / groups` entries each; a group scans
/// all of the input in order and writes only its digits, into its own slice of `out`.
fn scatter(
    parts: &[&[u64]],
    out: &mut [u64],
    starts: &[usize],
    groups: usize,
    digit: impl Fn(u64) -> usize + Sync,
) {
    let (digits, n) = (starts.len() - 1, out.len());
    // Digit `cuts[g]` is the first of group `g`: the first whose start reaches its share.
    let mut cuts: Vec<usize> = (0..groups)
        .map(|g| starts.partition_point(|&s| s < g * n / groups).min(digits))
        .collect();
    cuts[0] = 0;
    cuts.push(digits);
    let mut slices = Vec::with_capacity(groups);
    let mut rest = out;
    for g in 0..groups {
        let len = starts[cuts[g + 1]] - starts[cuts[g]];
        let (head, tail) = rest.split_at_mut(len);
        slices.push((cuts[g], cuts[g + 1], head));
        rest = tail;
    }
    let fill = |(lo, hi, slice): (usize, usize, &mut [u64])| {
        let base = starts[lo];
        let mut next: Vec<usize> = starts[lo..hi].iter().map(|&s| s - base).collect();
        for part in parts {
            if lo == 0 && hi == digits {
                for &x in *part {
                    let d = digit(x);
                    slice[next[d]] = x;
                    next[d] += 1;
                }
                continue;
            }
            for &x in *part {
                // Digits below `lo` wrap to huge values: one test for both ends.
                let d = digit(x).wrapping_sub(lo);
                if d < next.len() {
                    slice[next[d]] = x;
                    next[d] += 1;
                }
            }
        }
    };
    if groups > 1 {
        slices.into_par_iter().for_each(fill);
    } else {
        slices.into_iter().for_each(fill);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every split (1 to 5 groups, more groups than digits, skewed and constant keys) sorts
    /// stably by the high word, as a full sort of entries ascending in their low word does.
    #[test]
    fn radix_sort_is_a_stable_sort_by_the_high_word_for_any_split() {
        // One, two (14-bit digits) and three passes; a key with one value; a skewed key.
        let mut state = 0x2545_f491_4f6c_dd1du64;
        let mut next = move || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            state
        };
        for (modulus, bits) in [
            (1_000u64, 10),
            (300_000, 19),
            (200_000_000, 28),
            (1 << 32, 32),
            (1, 3),
            (5, 3),
        ] {
            let v: Vec<u64> = (0..5000u64)
                .map(|i| {
                    let r = next();
                    // Half the entries on two keys: groups of very different sizes.
                    let key = if r & 1 == 0 {
                        (r >> 1) % 2
                    } else {
                        r % modulus
                    };
                    (key << 32) | i
                })
                .collect();
            let mut expected = v.clone();
            expected.sort_unstable();
            for groups in 1..=5 {
                // Parts of uneven lengths, empty ones included.
                let parts: Vec<&[u64]> = [0, 0, 7, 1000, 1001, 3000, 5000]
                    .windows(2)
                    .map(|w| &v[w[0]..w[1]])
                    .collect();
                let s = sort_in_groups(&parts, bits, groups);
                assert_eq!(s, expected, "{bits} bits, {groups} groups");
            }
            let owned: Vec<Vec<u64>> = v.chunks(999).map(<[u64]>::to_vec).collect();
            assert_eq!(
                sort_parts_by_high_word(&owned, bits),
                expected,
                "{bits} bits"
            );
        }
        assert!(sort_in_groups(&[], 20, 3).is_empty());
        assert!(sort_parts_by_high_word(&[vec![], vec![]], 20).is_empty());
    }
}

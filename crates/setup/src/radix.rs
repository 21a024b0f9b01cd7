//! The stable radix sort of the band's candidates and of the surfel entries, split over threads.
//!
//! Both sorts were sequential sections of the stage (about 7 ms of its ~100 ms wall time on the
//! 2 M-vertex cube). Each pass splits the input into one contiguous range per thread (a
//! **group**): the groups count their digits, and the output is cut, digit by digit and within
//! a digit group by group, into disjoint slices, so each group scatters its own range into its
//! own slices with no shared writes, and the order of equal digits is the input order (stable).
//! Same result as one thread, bit for bit; every entry is read twice per pass whatever the
//! number of threads.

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

/// Input groups (threads) for `n` entries.
fn groups_for(n: usize) -> usize {
    rayon::current_num_threads().min(n / MIN_PER_GROUP).max(1)
}

/// The sort of the concatenated `parts` (`bits > 0`) with each pass split into `groups`
/// contiguous input ranges.
fn sort_in_groups(parts: &[&[u64]], bits: u32, groups: usize) -> Vec<u64> {
    let passes = bits.div_ceil(MAX_DIGIT_BITS);
    let digit_bits = bits.div_ceil(passes);
    let mask = (1u64 << digit_bits) - 1;
    let pass = |input: &[Vec<&[u64]>], out: &mut [u64], p: u32| {
        let shift = 32 + p * digit_bits;
        let digit = move |x: u64| ((x >> shift) & mask) as usize;
        scatter(input, out, 1 << digit_bits, digit);
    };
    let mut out = zeroed(parts.iter().map(|s| s.len()).sum());
    pass(&split_parts(parts, groups), &mut out, 0);
    if passes == 1 {
        return out;
    }
    let mut tmp = zeroed(out.len());
    for p in 1..passes {
        let input: Vec<Vec<&[u64]>> = chunks(&out, groups).into_iter().map(|c| vec![c]).collect();
        pass(&input, &mut tmp, p);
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

/// `parts` (in order) cut into `groups` runs of consecutive parts of about equal entry counts.
fn split_parts<'a>(parts: &[&'a [u64]], groups: usize) -> Vec<Vec<&'a [u64]>> {
    let n: usize = parts.iter().map(|s| s.len()).sum();
    let mut out: Vec<Vec<&[u64]>> = vec![Vec::new(); groups];
    let mut before = 0;
    for part in parts {
        // The group of the part's first entry.
        let g = (before * groups / n.max(1)).min(groups - 1);
        out[g].push(part);
        before += part.len();
    }
    out
}

/// One stable counting-sort pass of the concatenated groups of parts into `out`: each group
/// counts its digits; `out` is cut into one slice per (digit, group), digit-major, so each
/// group scatters its entries, in order, into its own slices.
fn scatter(
    input: &[Vec<&[u64]>],
    out: &mut [u64],
    digits: usize,
    digit: impl Fn(u64) -> usize + Sync,
) {
    let count = |group: &Vec<&[u64]>| {
        let mut c = vec![0usize; digits];
        for part in group {
            for &x in *part {
                c[digit(x)] += 1;
            }
        }
        c
    };
    let counts: Vec<Vec<usize>> = if input.len() > 1 {
        input.par_iter().map(count).collect()
    } else {
        input.iter().map(count).collect()
    };
    if let [group] = input {
        // One group: plain offsets into `out`.
        let mut next = counts[0].clone();
        let mut sum = 0;
        for c in &mut next {
            (*c, sum) = (sum, sum + *c);
        }
        for part in group {
            for &x in *part {
                let d = digit(x);
                out[next[d]] = x;
                next[d] += 1;
            }
        }
        return;
    }
    let mut slices: Vec<Vec<&mut [u64]>> = (0..input.len())
        .map(|_| Vec::with_capacity(digits))
        .collect();
    let mut rest = out;
    for d in 0..digits {
        for (g, c) in counts.iter().enumerate() {
            let (head, tail) = rest.split_at_mut(c[d]);
            slices[g].push(head);
            rest = tail;
        }
    }
    assert!(rest.is_empty(), "the counts cover the output");
    let fill = |(group, mut slices): (&Vec<&[u64]>, Vec<&mut [u64]>)| {
        let mut next = vec![0usize; digits];
        for part in group {
            for &x in *part {
                let d = digit(x);
                slices[d][next[d]] = x;
                next[d] += 1;
            }
        }
    };
    input.par_iter().zip(slices).for_each(fill);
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

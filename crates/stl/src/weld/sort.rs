//! The sort-based weld: a parallel sort of `(key, corner)` pairs, then a parallel prefix-sum
//! numbering of first occurrences.

use std::sync::atomic::{AtomicU32, Ordering};

use glam::Vec3;
use rayon::prelude::*;
use solidtex_mesh::Mesh;

use super::{Corners, Welded, is_finite, position};

/// Corners per chunk of the numbering passes.
const CHUNK: usize = 1 << 16;

/// Welds by sorting; also finds the first non-finite corner.
pub(super) fn weld_by_sort(c: &impl Corners) -> Welded {
    let first_non_finite = (0..c.len())
        .into_par_iter()
        .find_first(|&i| !is_finite(c.key(i)));
    let rep = representatives_by_sort(c);
    Welded {
        mesh: number_vertices(c, |i| rep[i].load(Ordering::Relaxed)),
        first_non_finite,
    }
}

/// For every corner, the index of the first corner with the same key, by sorting
/// `key · 2³² + index` so that equal keys form runs led by their first occurrence.
fn representatives_by_sort(c: &impl Corners) -> Vec<AtomicU32> {
    let n = c.len();
    let mut order: Vec<u128> = (0..n)
        .into_par_iter()
        .map(|i| {
            let k = c.key(i);
            (u128::from(k[0]) << 96)
                | (u128::from(k[1]) << 64)
                | (u128::from(k[2]) << 32)
                | i as u128
        })
        .collect();
    order.par_sort_unstable();
    let rep: Vec<AtomicU32> = (0..n).into_par_iter().map(|_| AtomicU32::new(0)).collect();
    let same_key = |a: u128, b: u128| a >> 32 == b >> 32;
    let index = |e: u128| e as u32;
    order
        .par_chunks(CHUNK)
        .enumerate()
        .for_each(|(chunk, run)| {
            // The run containing the chunk's first element may have started in an earlier chunk.
            let start = chunk * CHUNK;
            let mut run_start = start;
            while run_start > 0 && same_key(order[run_start - 1], order[start]) {
                run_start -= 1;
            }
            let mut leader = index(order[run_start]);
            for (k, &e) in run.iter().enumerate() {
                let p = start + k;
                if p > run_start && !same_key(order[p - 1], e) {
                    leader = index(e);
                }
                rep[index(e) as usize].store(leader, Ordering::Relaxed);
            }
        });
    rep
}

/// Numbers the first occurrences in corner order (parallel prefix sum over chunks) and builds
/// the mesh. `rep(i)` is the first corner with corner `i`'s key, so `rep(i) <= i`.
fn number_vertices(c: &impl Corners, rep: impl Fn(usize) -> u32 + Sync) -> Mesh {
    let n = c.len();
    let chunks = n.div_ceil(CHUNK);
    let chunk_range = |k: usize| k * CHUNK..((k + 1) * CHUNK).min(n);
    let is_first = |i: usize| rep(i) as usize == i;

    // Pass 1: count first occurrences per chunk; exclusive scan gives each chunk's first id.
    let counts: Vec<usize> = (0..chunks)
        .into_par_iter()
        .map(|k| chunk_range(k).filter(|&i| is_first(i)).count())
        .collect();
    let mut offsets = Vec::with_capacity(chunks);
    let mut total = 0usize;
    for &count in &counts {
        offsets.push(total);
        total += count;
    }

    // Pass 2: give each first occurrence its id and write its position.
    let mut ids = vec![0u32; n];
    let mut positions = vec![Vec3::ZERO; total];
    let mut slices = Vec::with_capacity(chunks);
    let mut rest = positions.as_mut_slice();
    for &count in &counts {
        let (head, tail) = rest.split_at_mut(count);
        slices.push(head);
        rest = tail;
    }
    ids.par_chunks_mut(CHUNK)
        .zip(slices)
        .enumerate()
        .for_each(|(k, (ids, out))| {
            let base = k * CHUNK;
            let mut local = 0usize;
            for (j, id) in ids.iter_mut().enumerate() {
                if is_first(base + j) {
                    *id = (offsets[k] + local) as u32;
                    out[local] = position(c.key(base + j));
                    local += 1;
                }
            }
        });

    // Pass 3: every corner takes the id of its first occurrence.
    let triangles: Vec<[u32; 3]> = (0..n / 3)
        .into_par_iter()
        .map(|t| [0, 1, 2].map(|j| ids[rep(3 * t + j) as usize]))
        .collect();
    Mesh::new(positions, triangles)
}

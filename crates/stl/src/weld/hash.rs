//! The hash weld: one chunk of consecutive triangles per thread, welded independently, then
//! merged into the global first-occurrence numbering.

use glam::Vec3;
use rayon::prelude::*;
use solidtex_mesh::Mesh;

use super::table::{FrontCache, PREFETCH_AHEAD, VertexTable, bits, mix};
use super::{Corners, Welded, is_finite};

/// Vertices per work item of the merge lookups.
const LOOKUP_CHUNK: usize = 1 << 14;
/// Marks a vertex that no earlier chunk has.
const NOT_FOUND: u32 = u32::MAX;

/// One chunk of consecutive triangles welded on its own: its vertices in its own
/// first-occurrence order (in `table`), and after the merge their global ids.
struct Chunk {
    table: VertexTable,
    global: Vec<u32>,
    first_non_finite: Option<usize>,
}

/// Welds in `parts` chunks (one per thread; 1 = the sequential weld).
///
/// Pass 1 welds every chunk of consecutive triangles independently (private table and front
/// cache, local ids written straight into the output). Pass 2 looks each later chunk's
/// vertices up in the earlier chunks' tables (read-only, in parallel) and numbers the ones not
/// found next, in the chunk's own order: that is exactly the global first-occurrence order,
/// whatever the number of chunks, so the result does not depend on the thread count. Pass 3
/// rewrites the later chunks' local ids in parallel.
pub(super) fn weld_chunked(c: &impl Corners, parts: usize) -> Welded {
    let n_tris = c.len() / 3;
    let per = n_tris.div_ceil(parts.max(1)).max(1);
    let mut triangles = vec![[0u32; 3]; n_tris];

    // Pass 1: weld every chunk on its own.
    let mut chunks: Vec<Chunk> = triangles
        .par_chunks_mut(per)
        .enumerate()
        .map(|(p, out)| weld_range(c, p * per, out))
        .collect();
    let first_non_finite = chunks.iter().filter_map(|ch| ch.first_non_finite).min();
    if chunks.len() <= 1 {
        let positions = chunks
            .pop()
            .map(|ch| ch.table.positions)
            .unwrap_or_default();
        return Welded {
            mesh: Mesh::new(positions, triangles),
            first_non_finite,
        };
    }

    // Pass 2: global ids. Chunk 0's local ids are global, and its positions start the global
    // list; each later chunk finds its vertices in earlier chunks or appends them.
    let mut positions = std::mem::take(&mut chunks[0].table.positions);
    chunks[0].global = (0..positions.len() as u32).collect();
    for p in 1..chunks.len() {
        let (earlier, rest) = chunks.split_at_mut(p);
        let chunk = &mut rest[0];
        let mut global = find_in_earlier(&chunk.table.positions, earlier, &positions);
        for (g, &pos) in global.iter_mut().zip(&chunk.table.positions) {
            if *g == NOT_FOUND {
                *g = positions.len() as u32;
                positions.push(pos);
            }
        }
        chunk.global = global;
    }

    // Pass 3: local → global ids in the later chunks.
    triangles
        .par_chunks_mut(per)
        .zip(&chunks)
        .skip(1)
        .for_each(|(out, chunk)| {
            for v in out.as_flattened_mut() {
                *v = chunk.global[*v as usize];
            }
        });
    Welded {
        mesh: Mesh::new(positions, triangles),
        first_non_finite,
    }
}

/// Welds the triangles from `first` on into `out` (local ids), prefetching table slots a few
/// corners ahead so that first occurrences do not stall on memory.
fn weld_range(c: &impl Corners, first: usize, out: &mut [[u32; 3]]) -> Chunk {
    let (start, end) = (3 * first, 3 * (first + out.len()));
    // Closed meshes have about one vertex per six corners; the table grows if there are more.
    let mut table = VertexTable::with_expected((end - start) / 6 + 16);
    let mut cache = FrontCache::new();
    let mut first_non_finite = None;
    let keyed = |i: usize| {
        let k = c.key(i);
        (k, mix(k))
    };
    for (i, slot) in (start..end).zip(out.as_flattened_mut()) {
        if i + PREFETCH_AHEAD < end {
            let (k, h) = keyed(i + PREFETCH_AHEAD);
            if !cache.contains(k, h) {
                table.prefetch(h);
            }
        }
        let (k, h) = keyed(i);
        if first_non_finite.is_none() && !is_finite(k) {
            first_non_finite = Some(i);
        }
        *slot = cache.get_or(k, h, || table.get_or_insert(k, h).0);
    }
    Chunk {
        table,
        global: Vec::new(),
        first_non_finite,
    }
}

/// For every position, its global id if an earlier chunk has it, else [`NOT_FOUND`]. Chunk 0's
/// positions have been moved to `chunk0_positions` (the start of the global list).
fn find_in_earlier(positions: &[Vec3], earlier: &[Chunk], chunk0_positions: &[Vec3]) -> Vec<u32> {
    let mut global = vec![NOT_FOUND; positions.len()];
    global
        .par_chunks_mut(LOOKUP_CHUNK)
        .zip(positions.par_chunks(LOOKUP_CHUNK))
        .for_each(|(out, pos)| {
            for (i, (g, &p)) in out.iter_mut().zip(pos).enumerate() {
                if let Some(&ahead) = pos.get(i + PREFETCH_AHEAD) {
                    earlier[0].table.prefetch(mix(bits(ahead)));
                }
                let (k, h) = (bits(p), mix(bits(p)));
                for (e, ch) in earlier.iter().enumerate() {
                    let keys = if e == 0 {
                        chunk0_positions
                    } else {
                        &ch.table.positions
                    };
                    if let Some(local) = ch.table.get(k, h, keys) {
                        *g = ch.global[local as usize];
                        break;
                    }
                }
            }
        });
    global
}

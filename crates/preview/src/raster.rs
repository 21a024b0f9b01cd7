//! Z-buffer rasterisation of triangles into a buffer of (depth, triangle id) samples.
//!
//! Coverage uses exact integer edge functions on a fixed-point grid with a consistent
//! ownership rule for samples on an edge, so the two triangles sharing an edge neither both
//! cover nor both miss a sample: a closed mesh shows no cracks. Shading is deferred (see
//! `shade`): rasterising writes only depth and the id of the nearest triangle.
//!
//! Parallel by triangle chunks, each into its own buffer, merged in chunk order. A sample keeps
//! the first triangle (in index order) of the largest depth both within a chunk (strict `>`)
//! and across the merge (strict `>`, earlier chunk first), which is exactly what a sequential
//! pass would keep: the image does not depend on the number of threads.

use rayon::prelude::*;

use crate::camera::{SUBPIXEL_BITS, ScreenVertex};

/// Id of a sample that no triangle covers.
pub(crate) const NO_TRIANGLE: u32 = u32::MAX;
/// Set in a sample's id when the triangle is seen from behind.
pub(crate) const BACK_FACE_BIT: u32 = 1 << 31;

/// Samples per chunk below which rasterising is not split.
const MIN_TRIANGLES_PER_CHUNK: usize = 20_000;
/// Upper bound on per-thread buffers (memory: 8 bytes per sample each).
const MAX_CHUNKS: usize = 8;

/// Depth (larger is nearer) and triangle id per sample, row-major, y down.
#[derive(Debug)]
pub(crate) struct SampleBuffer {
    pub width: u32,
    pub height: u32,
    pub depth: Vec<f32>,
    pub id: Vec<u32>,
}

impl SampleBuffer {
    fn new(width: u32, height: u32) -> Self {
        let n = width as usize * height as usize;
        SampleBuffer {
            width,
            height,
            depth: vec![f32::NEG_INFINITY; n],
            id: vec![NO_TRIANGLE; n],
        }
    }
}

/// Rasterises all triangles (indices must be in range, count below 2³¹) on a
/// `width × height` sample grid; `cull_back` drops triangles seen from behind.
pub(crate) fn rasterize(
    screen: &[ScreenVertex],
    triangles: &[[u32; 3]],
    width: u32,
    height: u32,
    cull_back: bool,
) -> SampleBuffer {
    let chunks = (triangles.len() / MIN_TRIANGLES_PER_CHUNK)
        .clamp(1, rayon::current_num_threads().min(MAX_CHUNKS));
    let chunk_len = triangles.len().div_ceil(chunks).max(1);
    let mut buffers: Vec<SampleBuffer> = triangles
        .par_chunks(chunk_len)
        .enumerate()
        .map(|(c, tris)| {
            let mut buffer = SampleBuffer::new(width, height);
            rasterize_chunk(&mut buffer, screen, tris, (c * chunk_len) as u32, cull_back);
            buffer
        })
        .collect();
    if buffers.is_empty() {
        return SampleBuffer::new(width, height);
    }
    let mut merged = buffers.remove(0);
    merge_in_order(&mut merged, &buffers);
    merged
}

/// Keeps, per sample, the nearest of `merged` and `later` (earlier buffer wins ties).
fn merge_in_order(merged: &mut SampleBuffer, later: &[SampleBuffer]) {
    const BLOCK: usize = 1 << 14;
    merged
        .depth
        .par_chunks_mut(BLOCK)
        .zip(merged.id.par_chunks_mut(BLOCK))
        .enumerate()
        .for_each(|(b, (depth, id))| {
            let start = b * BLOCK;
            for other in later {
                let od = &other.depth[start..start + depth.len()];
                let oi = &other.id[start..start + depth.len()];
                for k in 0..depth.len() {
                    if od[k] > depth[k] {
                        depth[k] = od[k];
                        id[k] = oi[k];
                    }
                }
            }
        });
}

/// Twice the signed area of `(a, b, p)` in fixed-point units (exact).
#[inline]
pub(crate) fn edge(a: ScreenVertex, b: ScreenVertex, px: i64, py: i64) -> i64 {
    (b.x as i64 - a.x as i64) * (py - a.y as i64) - (b.y as i64 - a.y as i64) * (px - a.x as i64)
}

/// Whether edge `a → b` owns the samples lying exactly on it. Antisymmetric: exactly one of
/// `a → b` and `b → a` does, which is all watertight coverage needs.
#[inline]
fn owns_boundary(a: ScreenVertex, b: ScreenVertex) -> bool {
    let (dx, dy) = (b.x - a.x, b.y - a.y);
    dy < 0 || (dy == 0 && dx > 0)
}

fn rasterize_chunk(
    buf: &mut SampleBuffer,
    screen: &[ScreenVertex],
    triangles: &[[u32; 3]],
    first_id: u32,
    cull_back: bool,
) {
    let (w, h) = (buf.width as i64, buf.height as i64);
    let one = 1i64 << SUBPIXEL_BITS;
    let half = one / 2;
    for (k, t) in triangles.iter().enumerate() {
        let [a, b, c] = t.map(|i| screen[i as usize]);
        if !(a.is_valid() && b.is_valid() && c.is_valid()) {
            continue;
        }
        // Screen y points down, so a triangle facing the viewer (counter-clockwise seen from
        // outside) has negative orientation here.
        let orientation = edge(a, b, c.x as i64, c.y as i64);
        let (v0, v1, v2, back) = match orientation {
            0 => continue,
            o if o < 0 => (a, c, b, false),
            _ if cull_back => continue,
            _ => (a, b, c, true),
        };
        let area = orientation.abs();
        let id = (first_id + k as u32) | if back { BACK_FACE_BIT } else { 0 };

        // Sample (i, j) has its centre at (i·one + half, j·one + half).
        let (min_x, max_x) = (
            v0.x.min(v1.x).min(v2.x) as i64,
            v0.x.max(v1.x).max(v2.x) as i64,
        );
        let (min_y, max_y) = (
            v0.y.min(v1.y).min(v2.y) as i64,
            v0.y.max(v1.y).max(v2.y) as i64,
        );
        let i0 = ((min_x - half + one - 1) >> SUBPIXEL_BITS).max(0);
        let i1 = ((max_x - half) >> SUBPIXEL_BITS).min(w - 1);
        let j0 = ((min_y - half + one - 1) >> SUBPIXEL_BITS).max(0);
        let j1 = ((max_y - half) >> SUBPIXEL_BITS).min(h - 1);
        if i0 > i1 || j0 > j1 {
            continue;
        }

        // Edge functions at the first sample, biased by -1 on edges that do not own their
        // boundary samples, so the inside test is `>= 0` everywhere.
        let (px, py) = (i0 * one + half, j0 * one + half);
        let bias = |a: ScreenVertex, b: ScreenVertex| if owns_boundary(a, b) { 0 } else { -1 };
        let mut row = [
            edge(v1, v2, px, py) + bias(v1, v2),
            edge(v2, v0, px, py) + bias(v2, v0),
            edge(v0, v1, px, py) + bias(v0, v1),
        ];
        let step_x = [
            -(v2.y - v1.y) as i64 * one,
            -(v0.y - v2.y) as i64 * one,
            -(v1.y - v0.y) as i64 * one,
        ];
        let step_y = [
            (v2.x - v1.x) as i64 * one,
            (v0.x - v2.x) as i64 * one,
            (v1.x - v0.x) as i64 * one,
        ];
        // Depth is affine in the barycentric weights e[1] / area (of v1) and e[2] / area (of v2).
        let inv_area = 1.0 / area as f32;
        let (dz1, dz2) = ((v1.z - v0.z) * inv_area, (v2.z - v0.z) * inv_area);

        for j in j0..=j1 {
            let mut e = row;
            let base = (j * w) as usize;
            for i in i0..=i1 {
                if (e[0] | e[1] | e[2]) >= 0 {
                    let z = v0.z + e[1] as f32 * dz1 + e[2] as f32 * dz2;
                    let s = base + i as usize;
                    if z > buf.depth[s] {
                        buf.depth[s] = z;
                        buf.id[s] = id;
                    }
                }
                for m in 0..3 {
                    e[m] += step_x[m];
                }
            }
            for m in 0..3 {
                row[m] += step_y[m];
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::camera::SUBPIXEL;

    fn sv(x: f32, y: f32, z: f32) -> ScreenVertex {
        ScreenVertex {
            x: (x * SUBPIXEL) as i32,
            y: (y * SUBPIXEL) as i32,
            z,
        }
    }

    #[test]
    fn a_square_split_in_two_covers_every_sample_once() {
        // Two front-facing triangles (clockwise on screen with y down) sharing a diagonal that
        // passes exactly through sample centres: each sample must be covered by exactly one.
        let screen = [
            sv(1.0, 1.0, 0.0),
            sv(9.0, 1.0, 0.0),
            sv(9.0, 9.0, 0.0),
            sv(1.0, 9.0, 0.0),
        ];
        // Front-facing pair, then the same pair seen from behind.
        for pair in [[[0, 2, 1], [0, 3, 2]], [[0, 1, 2], [0, 2, 3]]] {
            let mut counts = vec![0u32; 100];
            for tri in pair {
                let b = rasterize(&screen, &[tri], 10, 10, false);
                for (s, &id) in b.id.iter().enumerate() {
                    counts[s] += (id != NO_TRIANGLE) as u32;
                }
            }
            for j in 0..10 {
                for i in 0..10 {
                    // Sample centres (i + 0.5) inside [1, 9] are i in 1..=8.
                    let inside = (1..=8).contains(&i) && (1..=8).contains(&j);
                    assert_eq!(
                        counts[j * 10 + i],
                        inside as u32,
                        "{pair:?}: sample ({i}, {j})"
                    );
                }
            }
        }
    }

    #[test]
    fn nearer_triangle_wins_and_culling_drops_back_faces() {
        let screen = [
            sv(0.0, 0.0, 1.0),
            sv(0.0, 8.0, 1.0),
            sv(8.0, 0.0, 1.0),
            sv(0.0, 0.0, 2.0),
            sv(0.0, 8.0, 2.0),
            sv(8.0, 0.0, 2.0),
        ];
        // (0, 1, 2) is clockwise on screen (y down): front-facing.
        let b = rasterize(&screen, &[[0, 1, 2], [3, 4, 5]], 8, 8, false);
        assert_eq!(b.id[0], 1);
        let b = rasterize(&screen, &[[3, 4, 5], [0, 1, 2]], 8, 8, false);
        assert_eq!(b.id[0], 0);
        let b = rasterize(&screen, &[[0, 2, 1]], 8, 8, false);
        assert_eq!(b.id[0], BACK_FACE_BIT);
        let b = rasterize(&screen, &[[0, 2, 1]], 8, 8, true);
        assert_eq!(b.id[0], NO_TRIANGLE);
    }
}

//! The feature side of the smoothing: feature vertices bucketed for the band cells, and each
//! candidate's distance to the nearest of them.

use glam::Vec3;
use rayon::prelude::*;
use rustc_hash::FxHashMap;
use solidtex_mesh::Mesh;

use super::surfels::FAR;
use super::{LANES, cell_box, prefetch};
use crate::band::{Band, CellGrid};
use crate::lanes::{self, F8};

/// Feature vertices bucketed in cells of twice the band cell (`≥ 2R`): the features within
/// `2R` of a band cell lie in the 27 buckets around it.
pub(super) struct FeatureGrid {
    cells: FxHashMap<[i32; 3], (u32, u32)>,
    points: Vec<Vec3>,
}

impl FeatureGrid {
    pub(super) fn build(mesh: &Mesh, features: &[u32], grid: &CellGrid) -> Self {
        let mut keyed: Vec<([i32; 3], u32)> = features
            .par_iter()
            .map(|&v| {
                (
                    grid.cell(mesh.positions[v as usize])
                        .map(|c| c.div_euclid(2)),
                    v,
                )
            })
            .collect();
        keyed.par_sort_unstable();
        let mut cells = FxHashMap::default();
        let mut start = 0usize;
        for i in 0..keyed.len() {
            if i + 1 == keyed.len() || keyed[i + 1].0 != keyed[i].0 {
                cells.insert(keyed[i].0, (start as u32, i as u32 + 1));
                start = i + 1;
            }
        }
        let points = keyed
            .iter()
            .map(|&(_, v)| mesh.positions[v as usize])
            .collect();
        FeatureGrid { cells, points }
    }
}

/// Per-thread feature gather buffers, reused from cell to cell.
#[derive(Default)]
struct FeatureScratch {
    /// The band cell the features below were gathered for.
    cell: Option<u32>,
    features: [Vec<f32>; 3],
    /// The feature bucket the pool below was gathered around, and the features of its 27
    /// neighbouring buckets in gather order, unfiltered: consecutive band cells mostly share
    /// the bucket, so the hash lookups are done once per bucket.
    feature_bucket: Option<[i32; 3]>,
    feature_pool: Vec<Vec3>,
}

/// The candidates grouped by band cell: `starts[w] .. starts[w + 1]` are the candidates of
/// the `w`-th cell that has any, `cells[w]` its linear index.
pub(super) struct CandidateCells {
    starts: Vec<usize>,
    cells: Vec<u32>,
}

impl CandidateCells {
    pub(super) fn find(band: &Band) -> Self {
        let cand = &band.candidates[..];
        let cell_of = |i: usize| (cand[i] >> 32) as u32;
        let mut starts: Vec<usize> = (0..cand.len())
            .into_par_iter()
            .with_min_len(4096)
            .filter(|&i| i == 0 || cell_of(i) != cell_of(i - 1))
            .collect();
        let cells = starts.iter().map(|&i| cell_of(i)).collect();
        starts.push(cand.len());
        CandidateCells { starts, cells }
    }

    /// Linear index of the `w`-th cell.
    pub(super) fn cell(&self, w: usize) -> u32 {
        self.cells[w]
    }

    /// The candidate index range of the `w`-th cell.
    pub(super) fn range(&self, w: usize) -> std::ops::Range<usize> {
        self.starts[w]..self.starts[w + 1]
    }

    /// The cells (ascending `w`) with a candidate whose squared feature distance is below
    /// `limit2`.
    pub(super) fn active(&self, dist2: &[f32], limit2: f32) -> Vec<usize> {
        (0..self.cells.len())
            .into_par_iter()
            .with_min_len(64)
            .filter(|&w| dist2[self.range(w)].iter().any(|&d2| d2 < limit2))
            .collect()
    }
}

/// Every candidate's squared distance to the nearest feature vertex within `2R` of its band
/// cell (infinity when there is none; `4R²` or more means "none within `2R`"), in candidate
/// order. Only the distances are kept: keeping the positions too (a 4× larger fresh array, so
/// `average` reads them in sequence) measured slower than reading them again there.
pub(super) fn feature_distances2(
    mesh: &Mesh,
    band: &Band,
    feature_grid: &FeatureGrid,
    radius: f32,
) -> Vec<f32> {
    let grid = &band.grid;
    let b = 1.0 / grid.inv;
    // Slack for the rounding of the cell computation.
    let feature_reach2 = (2.0 * radius + 1e-3 * b).powi(2);
    let cand = &band.candidates;
    cand.par_iter()
        .enumerate()
        .with_min_len(1024)
        .map_init(FeatureScratch::default, |s, (i, &e)| {
            let lin = (e >> 32) as u32;
            if s.cell != Some(lin) {
                let (lo, hi) = cell_box(grid, lin);
                let box_dist2 = |p: Vec3| (lo - p).max(p - hi).max(Vec3::ZERO).length_squared();
                gather_features(s, feature_grid, grid.coords(lin), |p| {
                    box_dist2(p) < feature_reach2
                });
                s.cell = Some(lin);
            }
            // Candidates come in cell order, scattered over the vertex array.
            if let Some(&ahead) = cand.get(i + 8) {
                prefetch(&mesh.positions[ahead as u32 as usize]);
            }
            if s.features[0].is_empty() {
                return f32::INFINITY;
            }
            nearest2(&s.features, mesh.positions[e as u32 as usize])
        })
        .collect()
}

fn gather_features(
    s: &mut FeatureScratch,
    g: &FeatureGrid,
    c: [i32; 3],
    keep: impl Fn(Vec3) -> bool,
) {
    let h = c.map(|x| x.div_euclid(2));
    if s.feature_bucket != Some(h) {
        s.feature_pool.clear();
        for dz in -1..=1 {
            for dy in -1..=1 {
                for dx in -1..=1 {
                    if let Some(&(a, b)) = g.cells.get(&[h[0] + dx, h[1] + dy, h[2] + dz]) {
                        s.feature_pool
                            .extend_from_slice(&g.points[a as usize..b as usize]);
                    }
                }
            }
        }
        s.feature_bucket = Some(h);
    }
    s.features.iter_mut().for_each(Vec::clear);
    for &p in &s.feature_pool {
        if keep(p) {
            for k in 0..3 {
                s.features[k].push(p[k]);
            }
        }
    }
    while !s.features[0].len().is_multiple_of(LANES) {
        s.features.iter_mut().for_each(|f| f.push(FAR));
    }
}

/// Squared distance from `p` to the nearest of the (padded) points (the AVX2 copy when the CPU
/// has it: same bits, see [`lanes::avx2`]).
fn nearest2(pts: &[Vec<f32>; 3], p: Vec3) -> f32 {
    #[cfg(target_arch = "x86_64")]
    if lanes::avx2() {
        // SAFETY: the CPU supports AVX2 (checked at run time just above).
        return unsafe { nearest2_avx2(pts, p) };
    }
    nearest2_generic(pts, p)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn nearest2_avx2(pts: &[Vec<f32>; 3], p: Vec3) -> f32 {
    use std::arch::x86_64::*;
    let len = pts[0].len();
    assert!(len.is_multiple_of(LANES) && pts[1].len() == len && pts[2].len() == len);
    let (px, py, pz) = (
        _mm256_set1_ps(p.x),
        _mm256_set1_ps(p.y),
        _mm256_set1_ps(p.z),
    );
    let mut best = _mm256_set1_ps(f32::INFINITY);
    for i in (0..len).step_by(LANES) {
        // SAFETY: `i + 8 ≤ len` for all three arrays (asserted above).
        let (x, y, z) = unsafe {
            (
                _mm256_loadu_ps(pts[0].as_ptr().add(i)),
                _mm256_loadu_ps(pts[1].as_ptr().add(i)),
                _mm256_loadu_ps(pts[2].as_ptr().add(i)),
            )
        };
        let (dx, dy, dz) = (
            _mm256_sub_ps(x, px),
            _mm256_sub_ps(y, py),
            _mm256_sub_ps(z, pz),
        );
        let d2 = _mm256_add_ps(
            _mm256_add_ps(_mm256_mul_ps(dx, dx), _mm256_mul_ps(dy, dy)),
            _mm256_mul_ps(dz, dz),
        );
        // `F8::min(best, d2)`: `best` where `best < d2`, else `d2`, as `minps` does.
        best = _mm256_min_ps(best, d2);
    }
    let mut lanes = [0.0f32; LANES];
    // SAFETY: `lanes` holds eight `f32`.
    unsafe { _mm256_storeu_ps(lanes.as_mut_ptr(), best) };
    lanes.iter().copied().fold(f32::INFINITY, f32::min)
}

#[inline(always)] // into both copies of `nearest2`
fn nearest2_generic(pts: &[Vec<f32>; 3], p: Vec3) -> f32 {
    let mut best = F8::splat(f32::INFINITY);
    for i in (0..pts[0].len()).step_by(LANES) {
        // Spelled out per axis: `[0, 1, 2].map(..)` does not fully inline into SIMD code.
        let (dx, dy, dz) = (
            F8::load(&pts[0], i) - p.x,
            F8::load(&pts[1], i) - p.y,
            F8::load(&pts[2], i) - p.z,
        );
        best = best.min(dx * dx + dy * dy + dz * dz);
    }
    best.0.iter().copied().fold(f32::INFINITY, f32::min)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The AVX2 copy of the nearest-point loop gives exactly the generic copy's result.
    #[cfg(target_arch = "x86_64")]
    #[test]
    fn avx2_nearest_is_bit_identical() {
        if !lanes::avx2() {
            return; // nothing to compare on this CPU
        }
        let mut pts: [Vec<f32>; 3] = Default::default();
        for i in 0..203u32 {
            let t = i as f32;
            let c = Vec3::new((t * 0.37).sin(), (t * 0.11).cos(), (t * 0.05).sin() * 0.4);
            for a in 0..3 {
                pts[a].push(c[a] * 1.7);
            }
        }
        while !pts[0].len().is_multiple_of(LANES) {
            pts.iter_mut().for_each(|f| f.push(FAR));
        }
        for q in [
            Vec3::ZERO,
            Vec3::new(0.3, -0.2, 0.1),
            Vec3::new(-0.7, 0.5, -0.2),
        ] {
            // SAFETY: AVX2 is available (checked above).
            let n = unsafe { nearest2_avx2(&pts, q) };
            assert_eq!(nearest2_generic(&pts, q).to_bits(), n.to_bits());
            assert!(n.is_finite());
        }
    }
}

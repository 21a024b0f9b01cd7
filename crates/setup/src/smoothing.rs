//! Displacement directions that stay smooth near sharp edges.
//!
//! Plain vertex normals turn by up to 90° between neighbouring vertices at a sharp edge; moving
//! the two sides by a displacement `d` along them folds the surface there whenever `|d|` is
//! larger than the edge length. Near sharp edges the direction is therefore replaced by the
//! average of the face normals over a ball of radius `R > max |d|` around the vertex, which
//! turns the direction over a band of width `~2R` instead of one edge:
//!
//! 1. **mark features**: a vertex is on a sharp feature when one of its faces deviates from its
//!    vertex normal by more than half the feature angle;
//! 2. **find candidates**: vertices in grid cells near a feature vertex (one hash probe each);
//! 3. **bucket faces** near features: small faces aggregated into surfels (cells of `R/4`),
//!    stored in a hash grid of cell size `R`;
//! 4. **average** for every vertex within `2R` of a feature vertex: surfel normals (sums of unit
//!    normal × area) weighted by `(1 − (ρ/R)²)²` (ρ: distance to the surfel's centroid; faces
//!    wider than `R/2` count with `min(area, πR²)` at their closest point), blended with
//!    the vertex normal by a smoothstep in the distance to the nearest feature vertex, from full
//!    average within `R` to the plain vertex normal at `2R`. Everywhere else the direction is the
//!    vertex normal unchanged — on a flat face exactly the face normal.

use glam::{DVec3, Vec3};
use rayon::prelude::*;
use solidtex_mesh::bvh::closest_point_on_triangle;
use solidtex_mesh::{Aabb, Mesh, Progress, TriangleBvh};

use crate::grid::{HashGrid, cell_of, dilated_cells, key};
use crate::normals::face_unit_normal;

/// What the smoothing pass did.
#[derive(Debug, Default, Clone, Copy)]
pub(crate) struct SmoothingCounts {
    pub feature_vertices: usize,
    pub smoothed_vertices: usize,
}

/// Replaces `normals` near sharp features by ball-averaged face normals of radius `radius`.
pub(crate) fn smooth_near_features(
    mesh: &Mesh,
    normals: &mut [Vec3],
    radius: f64,
    feature_angle_deg: f64,
    max_edge: f64,
    progress: &dyn Progress,
) -> SmoothingCounts {
    let features = mark_features(mesh, normals, feature_angle_deg);
    let mut counts = SmoothingCounts {
        feature_vertices: features.len(),
        smoothed_vertices: 0,
    };
    if features.is_empty() || radius <= 0.0 {
        return counts;
    }
    progress.phase(
        "smooth directions near sharp edges",
        Some(mesh.positions.len() as u64),
    );
    // Cells of size 2R: candidates (within 2R of a feature) lie in the cells next to a feature
    // cell; faces a candidate's ball reaches have their centroid within 2 cells.
    let inv_feature = 1.0 / (2.0 * radius);
    let feature_cell = |v: u32| cell_of(pos(mesh, v), inv_feature);
    let feature_grid = HashGrid::build(
        inv_feature,
        features
            .iter()
            .map(|&v| (key(feature_cell(v)), v))
            .collect(),
    );
    let mut seed_cells: Vec<_> = features.iter().map(|&v| feature_cell(v)).collect();
    seed_cells.sort_unstable();
    seed_cells.dedup();
    let near = dilated_cells(&seed_cells, 1);
    let reach = dilated_cells(&seed_cells, 2);
    // One hash probe per vertex; faces are then classified only if a corner is in reach (a
    // centroid within 3R of a feature has its corners within 4R when faces are small).
    let in_reach: Vec<u8> = mesh
        .positions
        .par_iter()
        .with_min_len(4096)
        .map(|p| {
            let k = key(cell_of(p.as_dvec3(), inv_feature));
            if near.contains(&k) {
                2
            } else {
                reach.contains(&k) as u8
            }
        })
        .collect();
    let any_large = max_edge > 0.5 * radius;
    let faces = FaceSets::build(mesh, radius, &in_reach, any_large);

    let smoothed: Vec<(u32, Vec3)> = (0..mesh.positions.len() as u32)
        .into_par_iter()
        .with_min_len(1024)
        .filter(|&v| in_reach[v as usize] == 2)
        .filter_map(|v| {
            let p = pos(mesh, v);
            let dist = nearest_distance(mesh, &feature_grid, p, 2.0 * radius)?;
            let avg = faces.ball_average(mesh, p, radius)?;
            let b = 1.0 - smoothstep(radius, 2.0 * radius, dist);
            let n = normals[v as usize].as_dvec3();
            let dir = (n * (1.0 - b) + avg * b).normalize_or_zero();
            (dir != DVec3::ZERO).then(|| (v, dir.as_vec3()))
        })
        .collect();
    counts.smoothed_vertices = smoothed.len();
    for (v, dir) in smoothed {
        normals[v as usize] = dir;
    }
    progress.advance(mesh.positions.len() as u64);
    counts
}

#[inline]
fn pos(mesh: &Mesh, v: u32) -> DVec3 {
    mesh.positions[v as usize].as_dvec3()
}

/// Surfel cells per smoothing radius: small faces are aggregated in cells of `R / 4`.
const SURFELS_PER_RADIUS: f64 = 4.0;

/// Small faces as the ball average sees them: aggregated per cell of size `R/4` into a surfel
/// with the area-weighted centroid and the sum of unit normal × area. A ball of radius `R` then
/// visits ~50 surfels per sheet of surface instead of thousands of faces; the surfels are fixed
/// points, so the kernel-weighted average stays a smooth function of the query point. Stored
/// contiguously per cell of size `R`, so a query streams through memory.
#[derive(Debug, Clone, Copy)]
struct Surfel {
    centroid: Vec3,
    weighted_normal: Vec3,
}

/// The faces near features, split by size: faces whose corners are all within `R/2` of their
/// centroid go into surfels; larger ones (only in meshes far coarser than the smoothing radius)
/// are found with a BVH and measured at their closest point.
struct FaceSets {
    small: HashGrid<Surfel>,
    large: Option<(TriangleBvh, Vec<u32>)>,
}

impl FaceSets {
    /// `in_reach[v] > 0` marks vertices within 2 feature cells; `any_large`: whether the mesh
    /// has edges longer than `R/2` (else no face needs the closest-point path).
    fn build(mesh: &Mesh, radius: f64, in_reach: &[u8], any_large: bool) -> Self {
        let inv = 1.0 / radius;
        let classified: Vec<(u64, u32, bool)> = (0..mesh.triangles.len() as u32)
            .into_par_iter()
            .with_min_len(4096)
            .filter_map(|t| {
                let tri = mesh.triangles[t as usize];
                let reached = tri.iter().any(|&v| in_reach[v as usize] > 0);
                if !reached && !any_large {
                    return None;
                }
                let corners = mesh.corners_f64(t as usize);
                let c = (corners[0] + corners[1] + corners[2]) / 3.0;
                let spread = corners
                    .iter()
                    .map(|&q| (q - c).length_squared())
                    .fold(0.0, f64::max);
                let large = spread > 0.25 * radius * radius;
                // Large faces may reach a ball from a far-away centroid: always keep them.
                (large || reached).then(|| (key(cell_of(c, SURFELS_PER_RADIUS * inv)), t, large))
            })
            .collect();
        let small = surfels(mesh, &classified, radius);
        let large_ids: Vec<u32> = classified.iter().filter(|e| e.2).map(|e| e.1).collect();
        let large = (!large_ids.is_empty()).then(|| {
            let sub = Mesh::new(
                mesh.positions.clone(),
                large_ids
                    .iter()
                    .map(|&t| mesh.triangles[t as usize])
                    .collect(),
            );
            (TriangleBvh::build(&sub), large_ids)
        });
        FaceSets { small, large }
    }

    /// Kernel-weighted average of the unit face normals within `radius` of `p`, normalised, or
    /// `None` if no face is in reach. Weight: `area · (1 − (ρ/R)²)²`.
    fn ball_average(&self, mesh: &Mesh, p: DVec3, radius: f64) -> Option<DVec3> {
        let r2 = radius * radius;
        let inv_r2 = 1.0 / r2;
        let lo = cell_of(p - DVec3::splat(radius), self.small.inv);
        let hi = cell_of(p + DVec3::splat(radius), self.small.inv);
        let mut sum = DVec3::ZERO;
        let pf = p.as_vec3();
        for x in lo[0]..=hi[0] {
            for y in lo[1]..=hi[1] {
                for z in lo[2]..=hi[2] {
                    for f in self.small.get([x, y, z]) {
                        // Surfel weights are areas capped at πR² by construction (≤ cell area).
                        let q = (f.centroid - pf).length_squared() as f64 * inv_r2;
                        if q < 1.0 {
                            sum += f.weighted_normal.as_dvec3() * ((1.0 - q) * (1.0 - q));
                        }
                    }
                }
            }
        }
        if let Some((bvh, ids)) = &self.large {
            let area_cap = std::f64::consts::PI * r2;
            let mut hits = Vec::new();
            let pr = Vec3::splat(radius as f32);
            bvh.for_each_in_aabb(
                &Aabb {
                    min: pf - pr,
                    max: pf + pr,
                },
                |k| hits.push(ids[k as usize]),
            );
            hits.sort_unstable(); // summation order independent of the BVH layout
            for t in hits {
                let [a, b, c] = mesh.corners_f64(t as usize);
                let q = (closest_point_on_triangle(p, a, b, c).0 - p).length_squared() * inv_r2;
                let Some(n) = face_unit_normal(mesh, t as usize) else {
                    continue;
                };
                if q < 1.0 {
                    let area = 0.5 * (b - a).cross(c - a).length();
                    sum += n * (area.min(area_cap) * (1.0 - q) * (1.0 - q));
                }
            }
        }
        let n = sum.normalize_or_zero();
        (n != DVec3::ZERO).then_some(n)
    }
}

/// Groups the small faces of `classified` (`(surfel cell key, face, large)`) into surfels and
/// buckets them in cells of size `radius`. Deterministic: faces are summed in (cell, id) order.
fn surfels(mesh: &Mesh, classified: &[(u64, u32, bool)], radius: f64) -> HashGrid<Surfel> {
    let mut entries: Vec<(u64, u32)> = classified
        .iter()
        .filter(|e| !e.2)
        .map(|e| (e.0, e.1))
        .collect();
    entries.par_sort_unstable();
    let mut starts: Vec<usize> = (0..entries.len())
        .into_par_iter()
        .filter(|&i| i == 0 || entries[i].0 != entries[i - 1].0)
        .collect();
    starts.push(entries.len());
    let surfels: Vec<Surfel> = starts
        .par_windows(2)
        .filter_map(|w| {
            let (mut normal, mut centroid, mut area_sum) = (DVec3::ZERO, DVec3::ZERO, 0.0);
            for &(_, t) in &entries[w[0]..w[1]] {
                let corners = mesh.corners_f64(t as usize);
                let n = mesh.triangle_normal_f64(t as usize);
                let area = 0.5 * n.length();
                if !(area > 0.0 && area.is_finite()) {
                    continue;
                }
                normal += n * 0.5; // unit normal × area
                centroid += (corners[0] + corners[1] + corners[2]) * (area / 3.0);
                area_sum += area;
            }
            (area_sum > 0.0).then(|| Surfel {
                centroid: (centroid / area_sum).as_vec3(),
                weighted_normal: normal.as_vec3(),
            })
        })
        .collect();
    let inv = 1.0 / radius;
    let keyed = surfels
        .iter()
        .enumerate()
        .map(|(i, s)| (key(cell_of(s.centroid.as_dvec3(), inv)), i as u32))
        .collect();
    HashGrid::build_with(inv, keyed, |i| surfels[i as usize])
}

/// Sorted list of vertices where an incident face normal deviates from the vertex normal by
/// more than half of `feature_angle_deg` (on a dihedral edge of exactly that angle the vertex
/// normal bisects the two faces).
fn mark_features(mesh: &Mesh, normals: &[Vec3], feature_angle_deg: f64) -> Vec<u32> {
    let cos_half = (0.5 * feature_angle_deg).to_radians().cos();
    let mut flagged: Vec<u32> = (0..mesh.triangles.len())
        .into_par_iter()
        .flat_map_iter(|t| {
            let n = face_unit_normal(mesh, t);
            let tri = mesh.triangles[t];
            (0..3).filter_map(move |k| {
                let n = n?;
                let v = tri[k];
                let vn = normals[v as usize].as_dvec3();
                (vn != DVec3::ZERO && n.dot(vn) < cos_half).then_some(v)
            })
        })
        .collect();
    flagged.par_sort_unstable();
    flagged.dedup();
    flagged
}

/// Distance from `p` to the nearest feature vertex, if one is closer than `limit` (the grid's
/// cell size, so the 27 cells around `p` contain every such vertex).
fn nearest_distance(mesh: &Mesh, grid: &HashGrid, p: DVec3, limit: f64) -> Option<f64> {
    let c = cell_of(p, grid.inv);
    let mut best = limit * limit;
    let mut found = false;
    for dx in -1..=1 {
        for dy in -1..=1 {
            for dz in -1..=1 {
                for &v in grid.get([c[0] + dx, c[1] + dy, c[2] + dz]) {
                    let d2 = (pos(mesh, v) - p).length_squared();
                    if d2 < best {
                        best = d2;
                        found = true;
                    }
                }
            }
        }
    }
    found.then(|| best.sqrt())
}

fn smoothstep(e0: f64, e1: f64, x: f64) -> f64 {
    let t = ((x - e0) / (e1 - e0)).clamp(0.0, 1.0);
    t * t * (3.0 - 2.0 * t)
}

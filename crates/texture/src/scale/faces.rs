//! Large flat faces that get little of the relief (audit11 G1, audit12 H9).
//!
//! `dots` and `scales` are solid textures on a 3-D lattice of sites: a plane through a layer of
//! sites shows full dots or scales, a plane between two layers only their off-centre slices (the
//! vase's flat top, half-way between two scale layers, got 0.33 of 0.6 mm and sank by 0.3 mm).
//! Their relief is reached on a layer, so on a large plane a shortfall is the frame's placement,
//! not the pattern, and `frame.origin` fixes it. The other patterns do not reach their bound on a
//! typical face (noise, marble), or are 2-D in the face (knurl, wood), so the rule would warn
//! falsely there and is not applied.

use std::collections::{HashMap, HashSet};

use glam::DVec3;
use rayon::prelude::*;
use solidtex_mesh::{Mesh, Vec3};

use crate::Pattern;

/// Faces with more than this share of the part's area count as large.
pub const LARGE_FACE_SHARE: f64 = 0.05;
/// So do faces of more than this many squared lattice spacings (`dots.spacing`, twice the
/// `scales` size), whatever their share: on a large part a face of a few per cent is still many
/// sites wide (audit25 F2: the Voron drive frame's boss tops, one plane of 517 mm² and 3.9 % of
/// its area, 21 squared spacings of 4 mm dots 5 mm apart, got none of the relief without a
/// word).
pub const LARGE_FACE_LAYERS: f64 = 8.0;
/// A large face whose relief (peak to valley over its vertices) is under this fraction of the
/// pattern's is warned about.
pub const MIN_RELIEF_SHARE: f64 = 0.7;

/// Normals within about 0.06° and offsets within 0.01 mm count as one plane.
const NORMAL_STEPS: f64 = 1000.0;
const OFFSET_STEP: f64 = 0.01;

/// One plane of the mesh: the triangles on it and their area.
#[derive(Default)]
struct Plane {
    area: f64,
    /// Area-weighted normal sum (its direction is the plane's normal).
    normal: DVec3,
    /// Area-weighted sum of the triangle centroids.
    centroid: DVec3,
    triangles: Vec<u32>,
}

/// The warnings for the large planes of `mesh` on which `pattern` (validated) gets less than
/// [`MIN_RELIEF_SHARE`] of its relief, over the vertices whose mask weight (`weight`) is not 0;
/// `heights` are `f` at every vertex when the caller has them. Empty for the patterns the rule
/// does not apply to. Judged from about [`MAX_SAMPLED`] of the triangles.
pub fn low_relief_faces(
    mesh: &Mesh,
    pattern: &Pattern,
    weight: &dyn Fn(usize) -> f32,
    heights: Option<&[f32]>,
) -> Vec<String> {
    low_relief_faces_sampled(mesh, pattern, weight, heights, MAX_SAMPLED)
}

/// [`low_relief_faces`] from about `max_sampled` triangles.
pub(crate) fn low_relief_faces_sampled(
    mesh: &Mesh,
    pattern: &Pattern,
    weight: &dyn Fn(usize) -> f32,
    heights: Option<&[f32]>,
    max_sampled: usize,
) -> Vec<String> {
    let layer = match pattern {
        Pattern::Dots(p) => p.spacing,
        Pattern::Scales(p) => 2.0 * p.size,
        _ => return Vec::new(),
    };
    let relief = pattern.relief();
    let (planes, total) = large_planes(mesh, max_sampled, LARGE_FACE_LAYERS * layer * layer);
    let field = pattern.height_field();
    // (share of the area, warning) per plane that lost its relief.
    let mut out: Vec<(f64, String)> = Vec::new();
    for plane in &planes {
        let mut vertices: Vec<u32> = plane
            .triangles
            .iter()
            .flat_map(|&t| mesh.triangles[t as usize])
            .filter(|&v| weight(v as usize) > 0.0)
            .collect();
        vertices.sort_unstable();
        vertices.dedup();
        if vertices.is_empty() {
            continue;
        }
        let f: Vec<f32> = match heights {
            Some(h) => vertices.iter().map(|&v| h[v as usize]).collect(),
            None => {
                let ps: Vec<Vec3> = vertices
                    .iter()
                    .map(|&v| mesh.positions[v as usize])
                    .collect();
                let mut f = vec![0.0; ps.len()];
                field.heights(&ps, &mut f);
                f
            }
        };
        let (lo, hi) = f
            .iter()
            .fold((f32::INFINITY, f32::NEG_INFINITY), |(lo, hi), &x| {
                (lo.min(x), hi.max(x))
            });
        let got = f64::from(hi - lo);
        if got >= MIN_RELIEF_SHARE * relief {
            continue;
        }
        // `+ 0.0`: no "-0.000" in the message.
        let n = plane.normal.normalize() + DVec3::ZERO;
        let centroid = plane.centroid / plane.area;
        let offset = n.dot(centroid);
        let share = plane.area / total;
        out.push((share, format!(
            "the flat face with normal ({:.3}, {:.3}, {:.3}) at offset {offset:.3} mm ({:.0} % of \
             the area) gets {} mm of the {} mm relief of `{}` ({:.0} %): it lies between two \
             layers of the pattern's sites, so it shows their off-centre slices; {} (layers are \
             {} mm apart along frame X, {} mm along Y and Z)",
            n.x,
            n.y,
            n.z,
            100.0 * plane.area / total,
            super::mm(got),
            super::mm(relief),
            pattern.kind(),
            100.0 * got / relief,
            fix(pattern, n, centroid),
            super::mm(0.5 * layer),
            super::mm(0.75f64.sqrt() * layer),
        )));
    }
    summarised(out, relief, pattern.kind())
}

/// At most this many faces are named one by one, the largest first; the others are counted in
/// one more warning. The facets of a faceted round part (a Ø 60 mm cylinder of 24 facets) gave
/// one warning each, every one asking for a frame origin of its own (audit26 F7).
pub const MAX_NAMED_FACES: usize = 3;

/// The warnings of `faces` (share of the area, warning), the [`MAX_NAMED_FACES`] largest in
/// full and the rest summed up.
fn summarised(mut faces: Vec<(f64, String)>, relief: f64, kind: &str) -> Vec<String> {
    faces.sort_by(|a, b| b.0.total_cmp(&a.0));
    let rest: Vec<f64> = faces.iter().skip(MAX_NAMED_FACES).map(|f| f.0).collect();
    let mut out: Vec<String> = faces
        .into_iter()
        .take(MAX_NAMED_FACES)
        .map(|f| f.1)
        .collect();
    if !rest.is_empty() {
        out.push(format!(
            "{} more flat faces ({:.0} % of the area together) get less than {:.0} % of the {} mm \
             relief of `{kind}` for the same reason; many such faces are usually the facets of a \
             curved surface, which no frame origin puts on layers all at once: a finer \
             tessellation of the input, or a pattern such as noise or marble, textures them \
             evenly",
            rest.len(),
            100.0 * rest.iter().sum::<f64>(),
            100.0 * MIN_RELIEF_SHARE,
            super::mm(relief),
        ));
    }
    out
}

/// How to put a layer on the face: in an unrotated frame a face across axis `a` lies on a layer
/// when `frame.origin[a]` is its coordinate (the lattice has a layer of sites through the
/// frame's origin across every axis); otherwise the direction to move the origin in.
fn fix(pattern: &Pattern, n: DVec3, centroid: DVec3) -> String {
    let (origin, rotation) = pattern
        .frame()
        .map_or(([0.0; 3], [0.0; 3]), |f| (f.origin, f.rotation));
    let axis = (0..3).find(|&a| n[a].abs() > 0.9999);
    match axis {
        Some(a) if rotation == [0.0; 3] => {
            let mut origin = origin;
            origin[a] = centroid[a];
            format!(
                "`\"frame\": {{\"origin\": [{}, {}, {}]}}` puts a layer on it (other faces may \
                 then move off theirs)",
                short(origin[0]),
                short(origin[1]),
                short(origin[2])
            )
        }
        _ => "move `frame.origin` along that normal to put a layer on it".to_owned(),
    }
}

/// `x` to 0.001 mm, without trailing zeros.
fn short(x: f64) -> String {
    let s = format!("{x:.3}");
    let s = s.trim_end_matches('0').trim_end_matches('.');
    if s == "-0" {
        "0".to_owned()
    } else {
        s.to_owned()
    }
}

/// A triangle's plane key, area, unit normal and centroid ([`key`]).
type Keyed = ([i64; 4], f64, DVec3, DVec3);

/// The plane key of a triangle (quantised unit normal and offset from `origin`, the mesh's box
/// centre: from the world origin, a turned face 100 mm away had its offsets scattered over two
/// steps by the normals' `f32` noise, audit21 F2) and its area; `None` for a degenerate one.
fn key(mesh: &Mesh, tri: [u32; 3], origin: DVec3) -> Option<Keyed> {
    let [a, b, c] = tri.map(|v| mesh.positions[v as usize].as_dvec3());
    let cross = (b - a).cross(c - a);
    let double_area = cross.length();
    // Also NaN: `partial_cmp` is not `Greater`.
    if double_area.partial_cmp(&0.0) != Some(std::cmp::Ordering::Greater) {
        return None;
    }
    let n = cross / double_area;
    let q = |x: f64| (x * NORMAL_STEPS).round() as i64;
    let key = [
        q(n.x),
        q(n.y),
        q(n.z),
        (n.dot(a - origin) / OFFSET_STEP).round() as i64,
    ];
    Some((key, 0.5 * double_area, n, (a + b + c) / 3.0))
}

/// Triangles looked at, at most (about): a warning needs shares of the area and a peak to
/// valley, not every triangle. On the 2 M-triangle bench cube all of them (a serial hash map
/// over 2 M keys, and `f` again at every vertex of the unguarded stage) cost 0.27–0.32 s CPU,
/// 5× the whole unguarded stage, and 2¹⁷ of them still 0.03 s (session 14); 2¹⁵ leave a 40 mm
/// face of that cube about 0.5 mm between samples, where `scales` 1 mm falls 0.04 mm (7 %)
/// short of its peak, far from the 70 % the warning starts at.
pub(crate) const MAX_SAMPLED: usize = 1 << 15;

/// Every `stride`-th triangle on average, chosen by a hash of its index rather than by its
/// index itself, so that a regular tessellation (rows of a box's faces) is not sampled along
/// columns that miss the pattern's peaks.
pub(crate) fn sampled(t: usize, stride: u64) -> bool {
    stride <= 1 || ((t as u64).wrapping_mul(0x9e37_79b9_7f4a_7c15) >> 32).is_multiple_of(stride)
}

/// The mesh's planes over [`LARGE_FACE_SHARE`] of its area or over `large_area` mm², and the
/// total area, both from a
/// sample of about `max_sampled` triangles (all of a smaller mesh; shares and centroids are
/// unbiased estimates). Three passes: the area per key (a curved surface has about one key per
/// triangle, so no triangle lists there), the keys gathered into planes ([`planes_of_keys`]),
/// then the triangles of the few large planes.
fn large_planes(mesh: &Mesh, max_sampled: usize, large_area: f64) -> (Vec<Plane>, f64) {
    let stride = mesh.triangles.len().div_ceil(max_sampled.max(1)) as u64;
    let bb = mesh.bounding_box();
    let origin = if bb.is_empty() {
        DVec3::ZERO
    } else {
        0.5 * (bb.min.as_dvec3() + bb.max.as_dvec3())
    };
    let sampled_triangles: Vec<(u32, [u32; 3])> = mesh
        .triangles
        .par_iter()
        .enumerate()
        .filter(|&(t, _)| sampled(t, stride))
        .map(|(t, &tri)| (t as u32, tri))
        .collect();
    let keys: Vec<(u32, Keyed)> = sampled_triangles
        .par_iter()
        .filter_map(|&(t, tri)| Some((t, key(mesh, tri, origin)?)))
        .collect();
    let mut area: HashMap<[i64; 4], f64> = HashMap::new();
    let mut total = 0.0;
    for (_, (k, a, _, _)) in &keys {
        *area.entry(*k).or_default() += a;
        total += a;
    }
    // The sampled triangles stand for their share of the part's, in expectation its share
    // of the area too (the sample is uniform over the triangles): the absolute bound scaled
    // alike. Not `total / mesh.area()`: that pass over every triangle was 90 M instructions
    // of the 2 M-triangle bench cube's stage (7 % of the unguarded stage; session 26).
    let sampled_share = sampled_triangles.len() as f64 / mesh.triangles.len().max(1) as f64;
    let large = (LARGE_FACE_SHARE * total).min(large_area * sampled_share);
    let plane_of = planes_of_keys(&area, large);
    let count = plane_of.values().max().map_or(0, |&p| p + 1);
    let mut planes: Vec<Plane> = (0..count).map(|_| Plane::default()).collect();
    for (t, (k, a, n, centroid)) in &keys {
        if let Some(&i) = plane_of.get(k) {
            let plane = &mut planes[i];
            plane.area += a;
            plane.normal += *n * *a;
            plane.centroid += *centroid * *a;
            plane.triangles.push(*t);
        }
    }
    (planes, total)
}

/// The keys of the planes with more than `large` mm² of `area` (per key), each plane numbered
/// from 0. A plane is a seed key and the keys within one step of it on every component: one
/// face's triangles scatter over neighbouring keys when their values lie near a rounding
/// boundary (audit21 F2: one face warned twice, as 11 % and 5 % of the area), while a curved
/// surface, one key per triangle, stays in pieces of 3⁴ keys at most. Seeds are taken by area,
/// largest first (ties by key, so the planes are the same every run); a plane over `large`
/// has a key of at least `large / 81`, so smaller keys are never seeds.
fn planes_of_keys(area: &HashMap<[i64; 4], f64>, large: f64) -> HashMap<[i64; 4], usize> {
    const NEIGHBOURS: usize = 81;
    let mut seeds: Vec<([i64; 4], f64)> = area
        .iter()
        .filter(|&(_, &a)| a * NEIGHBOURS as f64 >= large)
        .map(|(&k, &a)| (k, a))
        .collect();
    seeds.sort_unstable_by(|x, y| y.1.total_cmp(&x.1).then(x.0.cmp(&y.0)));
    // Keys already in a plane, large or not: each key belongs to the first seed that reaches it.
    let mut taken: HashSet<[i64; 4]> = HashSet::new();
    // The large planes by seed, with their keys.
    let mut planes: Vec<([i64; 4], Vec<[i64; 4]>)> = Vec::new();
    for (seed, _) in seeds {
        if taken.contains(&seed) {
            continue;
        }
        let members: Vec<[i64; 4]> = (0..NEIGHBOURS)
            .map(|i| {
                let step = |d: usize| (i / 3usize.pow(d as u32)) as i64 % 3 - 1;
                std::array::from_fn(|d| seed[d] + step(d))
            })
            .filter(|k| area.contains_key(k) && !taken.contains(k))
            .collect();
        taken.extend(&members);
        if members.iter().map(|k| area[k]).sum::<f64>() > large {
            planes.push((seed, members));
        }
    }
    // Numbered in their seeds' key order: the warnings come in the same order every run, and
    // in the order of the faces' normals.
    planes.sort_unstable_by_key(|&(seed, _)| seed);
    planes
        .into_iter()
        .enumerate()
        .flat_map(|(id, (_, keys))| keys.into_iter().map(move |k| (k, id)))
        .collect()
}

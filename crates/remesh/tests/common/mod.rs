//! Independent checks of remesh output: brute force and analytic, sharing no code with the crate.
#![allow(dead_code)]

use std::collections::HashMap;

use glam::DVec3;
use solidtex_mesh::Mesh;

/// Topology summary computed from scratch with hash maps.
#[derive(Debug, PartialEq)]
pub struct Topology {
    pub components: usize,
    pub euler: i64,
    pub boundary_edges: usize,
    /// Directed edges used twice, edges with more than two triangles, bow-tie vertices.
    pub defects: usize,
}

pub fn topology(m: &Mesh) -> Topology {
    let mut directed: HashMap<(u32, u32), u32> = HashMap::new();
    let mut defects = 0;
    for t in &m.triangles {
        for k in 0..3 {
            let e = (t[k], t[(k + 1) % 3]);
            *directed.entry(e).or_default() += 1;
        }
        if t[0] == t[1] || t[1] == t[2] || t[0] == t[2] {
            defects += 1;
        }
    }
    defects += directed.values().filter(|&&c| c > 1).count();
    let boundary_edges = directed
        .keys()
        .filter(|&&(a, b)| !directed.contains_key(&(b, a)))
        .count();
    let edges = directed
        .keys()
        .filter(|&&(a, b)| a < b || !directed.contains_key(&(b, a)))
        .count();
    let used: std::collections::HashSet<u32> = m.triangles.iter().flatten().copied().collect();
    // Every vertex's opposite edges must chain into one fan.
    let mut fans: HashMap<u32, Vec<(u32, u32)>> = HashMap::new();
    for t in &m.triangles {
        for k in 0..3 {
            fans.entry(t[k])
                .or_default()
                .push((t[(k + 1) % 3], t[(k + 2) % 3]));
        }
    }
    for (_, fan) in fans {
        let next: HashMap<u32, u32> = fan.iter().copied().collect();
        let targets: std::collections::HashSet<u32> = fan.iter().map(|e| e.1).collect();
        let start = fan
            .iter()
            .map(|e| e.0)
            .find(|a| !targets.contains(a))
            .unwrap_or(fan[0].0);
        let (mut v, mut n) = (start, 0);
        while let Some(&w) = next.get(&v) {
            n += 1;
            v = w;
            if v == start || n > fan.len() {
                break;
            }
        }
        if n != fan.len() {
            defects += 1;
        }
    }
    // Components by union-find over triangle corners.
    let mut parent: Vec<u32> = (0..m.positions.len() as u32).collect();
    fn find(p: &mut [u32], mut x: u32) -> u32 {
        while p[x as usize] != x {
            p[x as usize] = p[p[x as usize] as usize];
            x = p[x as usize];
        }
        x
    }
    for t in &m.triangles {
        for k in 1..3 {
            let (a, b) = (find(&mut parent, t[0]), find(&mut parent, t[k]));
            parent[a as usize] = b;
        }
    }
    let roots: std::collections::HashSet<u32> =
        used.iter().map(|&v| find(&mut parent, v)).collect();
    Topology {
        components: roots.len(),
        euler: used.len() as i64 - edges as i64 + m.triangles.len() as i64,
        boundary_edges,
        defects,
    }
}

/// (mean, std, min, max) over unique undirected edges.
pub fn edge_lengths(m: &Mesh) -> (f64, f64, f64, f64) {
    let mut seen = std::collections::HashSet::new();
    let mut ls = Vec::new();
    for t in &m.triangles {
        for k in 0..3 {
            let (a, b) = (t[k].min(t[(k + 1) % 3]), t[k].max(t[(k + 1) % 3]));
            if seen.insert((a, b)) {
                ls.push(
                    (m.positions[a as usize].as_dvec3() - m.positions[b as usize].as_dvec3())
                        .length(),
                );
            }
        }
    }
    let n = ls.len() as f64;
    let mean = ls.iter().sum::<f64>() / n;
    let std = (ls.iter().map(|l| (l - mean).powi(2)).sum::<f64>() / n).sqrt();
    (
        mean,
        std,
        ls.iter().copied().fold(f64::INFINITY, f64::min),
        ls.iter().copied().fold(0.0, f64::max),
    )
}

/// Per-triangle smallest angle (degrees), from the law of cosines.
pub fn min_angles(m: &Mesh) -> Vec<f64> {
    m.triangles
        .iter()
        .map(|t| {
            let p = t.map(|v| m.positions[v as usize].as_dvec3());
            let l = [
                (p[1] - p[2]).length(),
                (p[2] - p[0]).length(),
                (p[0] - p[1]).length(),
            ];
            (0..3)
                .map(|k| {
                    let (a, b, c) = (l[k], l[(k + 1) % 3], l[(k + 2) % 3]);
                    ((b * b + c * c - a * a) / (2.0 * b * c))
                        .clamp(-1.0, 1.0)
                        .acos()
                        .to_degrees()
                })
                .fold(180.0, f64::min)
        })
        .collect()
}

pub fn percentile(mut v: Vec<f64>, q: f64) -> f64 {
    v.sort_by(f64::total_cmp);
    v[((v.len() - 1) as f64 * q) as usize]
}

/// Distance from `p` to triangle (a, b, c): plane distance when the foot is inside (barycentric
/// test), otherwise the nearest of the three edges.
pub fn point_triangle_distance(p: DVec3, a: DVec3, b: DVec3, c: DVec3) -> f64 {
    let n = (b - a).cross(c - a);
    let n2 = n.length_squared();
    if n2 > 0.0 {
        let foot = p - n * (n.dot(p - a) / n2);
        let inside = [(a, b), (b, c), (c, a)]
            .iter()
            .all(|&(u, v)| (v - u).cross(foot - u).dot(n) >= 0.0);
        if inside {
            return (p - foot).length();
        }
    }
    let seg = |u: DVec3, v: DVec3| {
        let d = v - u;
        let t = if d.length_squared() > 0.0 {
            ((p - u).dot(d) / d.length_squared()).clamp(0.0, 1.0)
        } else {
            0.0
        };
        (p - (u + d * t)).length()
    };
    seg(a, b).min(seg(b, c)).min(seg(c, a))
}

/// Largest distance of any output vertex to the input surface, brute force.
pub fn max_vertex_deviation(input: &Mesh, out: &Mesh) -> f64 {
    out.positions
        .iter()
        .map(|p| {
            let p = p.as_dvec3();
            (0..input.triangle_count())
                .map(|t| {
                    let [a, b, c] = input.corners_f64(t);
                    point_triangle_distance(p, a, b, c)
                })
                .fold(f64::INFINITY, f64::min)
        })
        .fold(0.0, f64::max)
}

/// Output triangles whose normal disagrees (by more than 60°) with the input triangle nearest to
/// their centroid, or that have zero area.
pub fn flipped_or_degenerate(input: &Mesh, out: &Mesh) -> usize {
    (0..out.triangle_count())
        .filter(|&t| {
            let [a, b, c] = out.corners_f64(t);
            let n = (b - a).cross(c - a);
            if n.length() == 0.0 {
                return true;
            }
            let g = (a + b + c) / 3.0;
            let nearest = (0..input.triangle_count())
                .map(|u| {
                    let [x, y, z] = input.corners_f64(u);
                    (point_triangle_distance(g, x, y, z), u)
                })
                .min_by(|x, y| x.0.total_cmp(&y.0))
                .unwrap()
                .1;
            let ni = input.triangle_normal_f64(nearest);
            n.normalize().dot(ni.normalize()) < 0.5
        })
        .count()
}

/// A closed prism over the counter-clockwise polygon `poly` (xy, mm), from z = 0 to `height`:
/// each side a rectangle of two triangles from bottom to top, each cap a fan from the
/// polygon's first point, the way CAD exporters write planar faces: long thin triangles and
/// chords (edges between two outline vertices that are not outline edges).
pub fn prism(poly: &[[f64; 2]], height: f64) -> Mesh {
    let n = poly.len() as u32;
    let mut positions = Vec::new();
    for z in [0.0, height] {
        for p in poly {
            positions.push(glam::Vec3::new(p[0] as f32, p[1] as f32, z as f32));
        }
    }
    let mut triangles = Vec::new();
    for i in 0..n {
        let j = (i + 1) % n;
        triangles.push([i, j, n + j]);
        triangles.push([i, n + j, n + i]);
    }
    for i in 1..n - 1 {
        triangles.push([0, i + 1, i]);
        triangles.push([n, n + i, n + i + 1]);
    }
    Mesh::new(positions, triangles)
}

/// Smallest angle of any triangle, degrees.
pub fn min_angle(m: &Mesh) -> f64 {
    min_angles(m).into_iter().fold(180.0, f64::min)
}

/// How a prism's flat caps are triangulated (CAD exporters use all three).
#[derive(Clone, Copy, Debug)]
pub enum Caps {
    /// A fan from the polygon's first point (chords from one outline vertex).
    FirstFan,
    /// A fan from an extra vertex at the centroid (valence n at the centre).
    CentreFan,
    /// A zig-zag strip between the two halves of the outline (long thin triangles).
    ZigZag,
}

/// A closed prism over the counter-clockwise polygon `poly` (xy, mm, convex for `CentreFan`
/// and `ZigZag`), from z = 0 to `height`, with caps triangulated as `caps`.
pub fn prism_caps(poly: &[[f64; 2]], height: f64, caps: Caps) -> Mesh {
    let n = poly.len() as u32;
    let mut positions = Vec::new();
    for z in [0.0, height] {
        for p in poly {
            positions.push(glam::Vec3::new(p[0] as f32, p[1] as f32, z as f32));
        }
    }
    let mut triangles = Vec::new();
    for i in 0..n {
        let j = (i + 1) % n;
        triangles.push([i, j, n + j]);
        triangles.push([i, n + j, n + i]);
    }
    // Cap triangles as counter-clockwise (seen from +z) triples of outline indices, or
    // `n` for the centre; the bottom cap gets them reversed.
    let mut cap: Vec<[u32; 3]> = Vec::new();
    match caps {
        Caps::FirstFan => (1..n - 1).for_each(|i| cap.push([0, i, i + 1])),
        Caps::CentreFan => (0..n).for_each(|i| cap.push([n, i, (i + 1) % n])),
        Caps::ZigZag => {
            // Walk inwards from both ends of the outline: 0, 1, n-1, 2, n-2, ...
            let (mut lo, mut hi) = (0u32, n - 1);
            let mut step_lo = true;
            let mut next_lo = 1u32;
            while next_lo < hi {
                if step_lo {
                    cap.push([lo, next_lo, hi]);
                    lo = next_lo;
                    next_lo = lo + 1;
                } else {
                    cap.push([lo, hi - 1, hi]);
                    hi -= 1;
                }
                step_lo = !step_lo;
            }
        }
    }
    if matches!(caps, Caps::CentreFan) {
        let c = poly
            .iter()
            .fold([0.0, 0.0], |s, p| [s[0] + p[0], s[1] + p[1]]);
        let c = [c[0] / n as f64, c[1] / n as f64];
        positions.push(glam::Vec3::new(c[0] as f32, c[1] as f32, 0.0));
        positions.push(glam::Vec3::new(c[0] as f32, c[1] as f32, height as f32));
    }
    let (bottom_c, top_c) = (2 * n, 2 * n + 1);
    for [a, b, c] in cap {
        let lift = |v: u32, top: bool| match (v == n, top) {
            (true, false) => bottom_c,
            (true, true) => top_c,
            (false, false) => v,
            (false, true) => v + n,
        };
        triangles.push([lift(a, true), lift(b, true), lift(c, true)]);
        triangles.push([lift(a, false), lift(c, false), lift(b, false)]);
    }
    Mesh::new(positions, triangles)
}

/// A w × d rectangle (counter-clockwise) whose four corners are rounded with radius `r` in
/// `segments` facets per quarter circle, or chamfered when `segments` is 1.
pub fn rounded_rectangle(w: f64, d: f64, r: f64, segments: usize) -> Vec<[f64; 2]> {
    let centres = [[w - r, r], [w - r, d - r], [r, d - r], [r, r]];
    let mut poly = Vec::new();
    for (q, c) in centres.iter().enumerate() {
        let start = -std::f64::consts::FRAC_PI_2 + q as f64 * std::f64::consts::FRAC_PI_2;
        for s in 0..=segments {
            let a = start + std::f64::consts::FRAC_PI_2 * s as f64 / segments as f64;
            poly.push([c[0] + r * a.cos(), c[1] + r * a.sin()]);
        }
    }
    poly
}

//! Describes the self-intersections of STL files, for diagnosing what kind they are:
//!
//! `cargo run --release -p solidtex-repair --example diagnose_intersections -- IN.stl...`
//!
//! The mesh is first repaired with `refuse_self_intersections: false` (weld, degenerate removal),
//! then each intersecting pair is printed with: shared vertices, the shells of both triangles,
//! the angle between their normals, whether they are coplanar, their areas and smallest angles,
//! and the graph distance (edge hops through the surface) between them. Pairs are grouped into
//! clusters of triangles joined by intersecting pairs.
#![allow(clippy::print_stdout)]

#[path = "../tests/common/mod.rs"]
mod common;

use std::collections::{HashMap, VecDeque};
use std::path::Path;

use solidtex_mesh::adjacency::components;
use solidtex_mesh::predicates::orient3d;
use solidtex_mesh::{NoProgress, Vec3};
use solidtex_repair::{RepairParams, repair};

fn min_angle_deg(c: [Vec3; 3]) -> f64 {
    let c = c.map(|p| p.as_dvec3());
    (0..3)
        .map(|k| {
            let (a, b, o) = (c[(k + 1) % 3], c[(k + 2) % 3], c[k]);
            (a - o).angle_between(b - o).to_degrees()
        })
        .fold(180.0, f64::min)
}

/// Edge hops from triangle `a` to triangle `b` across shared edges (up to `limit`).
fn hops(adj: &[Vec<u32>], a: u32, b: u32, limit: usize) -> Option<usize> {
    let mut dist: HashMap<u32, usize> = HashMap::new();
    let mut q = VecDeque::new();
    dist.insert(a, 0);
    q.push_back(a);
    while let Some(t) = q.pop_front() {
        let d = dist[&t];
        if t == b {
            return Some(d);
        }
        if d >= limit {
            continue;
        }
        for &u in &adj[t as usize] {
            if let std::collections::hash_map::Entry::Vacant(e) = dist.entry(u) {
                e.insert(d + 1);
                q.push_back(u);
            }
        }
    }
    None
}

fn main() {
    for file in std::env::args().skip(1) {
        let input = common::read_stl(Path::new(&file));
        let params = RepairParams {
            refuse_self_intersections: false,
            ..RepairParams::default()
        };
        let (m, _) = repair(&input, &params, &NoProgress).expect("repair");
        let pairs = solidtex_mesh::intersect::self_intersections(&m);
        let comps = components(&m);
        let mut edge_faces: HashMap<(u32, u32), Vec<u32>> = HashMap::new();
        for (t, tri) in m.triangles.iter().enumerate() {
            for k in 0..3 {
                let (a, b) = (tri[k], tri[(k + 1) % 3]);
                edge_faces
                    .entry((a.min(b), a.max(b)))
                    .or_default()
                    .push(t as u32);
            }
        }
        let mut adj = vec![Vec::new(); m.triangle_count()];
        for f in edge_faces.values() {
            for &a in f {
                for &b in f {
                    if a != b {
                        adj[a as usize].push(b);
                    }
                }
            }
        }
        println!(
            "== {file}: {} triangles, {} shells, {} intersecting pairs",
            m.triangle_count(),
            comps.count,
            pairs.len()
        );
        for &[i, j] in &pairs {
            let (ti, tj) = (m.triangles[i as usize], m.triangles[j as usize]);
            let shared = ti.iter().filter(|v| tj.contains(v)).count();
            let (ni, nj) = (
                m.triangle_normal_f64(i as usize),
                m.triangle_normal_f64(j as usize),
            );
            let angle = ni.angle_between(nj).to_degrees();
            let (ci, cj) = (m.corners(i as usize), m.corners(j as usize));
            let coplanar = cj.iter().all(|&p| orient3d(ci[0], ci[1], ci[2], p) == 0);
            let centre = (ci.iter().sum::<Vec3>() + cj.iter().sum::<Vec3>()) / 6.0;
            println!(
                "pair {i:5} {j:5} shared {shared} shells {}/{} normal-angle {angle:6.1} coplanar {coplanar} \
                 areas {:.2e} {:.2e} minangle {:5.1} {:5.1} hops {:?} at {:.3?}",
                comps.triangle_label[i as usize],
                comps.triangle_label[j as usize],
                0.5 * ni.length(),
                0.5 * nj.length(),
                min_angle_deg(ci),
                min_angle_deg(cj),
                hops(&adj, i, j, 12),
                centre
            );
        }
        // Clusters: triangles joined by intersecting pairs.
        let mut parent: HashMap<u32, u32> = HashMap::new();
        fn find(p: &mut HashMap<u32, u32>, x: u32) -> u32 {
            let r = *p.entry(x).or_insert(x);
            if r == x {
                x
            } else {
                let r = find(p, r);
                p.insert(x, r);
                r
            }
        }
        for &[i, j] in &pairs {
            let (a, b) = (find(&mut parent, i), find(&mut parent, j));
            if a != b {
                parent.insert(a, b);
            }
        }
        let keys: Vec<u32> = parent.keys().copied().collect();
        let mut clusters: HashMap<u32, Vec<u32>> = HashMap::new();
        for t in keys {
            let r = find(&mut parent, t);
            clusters.entry(r).or_default().push(t);
        }
        println!("{} clusters (triangles joined by pairs):", clusters.len());
        let mut cl: Vec<_> = clusters.into_values().collect();
        cl.sort();
        for c in cl {
            let mut lo = Vec3::INFINITY;
            let mut hi = Vec3::NEG_INFINITY;
            for &t in &c {
                for p in m.corners(t as usize) {
                    lo = lo.min(p);
                    hi = hi.max(p);
                }
            }
            println!(
                "  {} triangles, box {:.3?} – {:.3?} ({:.3} mm)",
                c.len(),
                lo,
                hi,
                lo.distance(hi)
            );
        }
    }
}

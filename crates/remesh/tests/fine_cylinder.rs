//! A finely tessellated CAD cylinder (audit15 C12): caps fanned from a centre vertex of valence
//! n, sides of one row of slivers as long as the cylinder. At 1 000 segments it remeshed in 40 s
//! with 1 GB and kept 0.04° triangles around the cap centres; the output must not depend on
//! how finely the same shape was exported.

mod common;

use common::*;
use solidtex_mesh::{Mesh, NoProgress};
use solidtex_remesh::{RemeshParams, remesh};

/// A cylinder of radius `r`, height `h`, `n` segments, fan caps (centre vertex of valence n).
fn cylinder(r: f64, h: f64, n: usize) -> Mesh {
    let poly: Vec<[f64; 2]> = (0..n)
        .map(|i| {
            let a = std::f64::consts::TAU * i as f64 / n as f64;
            [r * a.cos(), r * a.sin()]
        })
        .collect();
    prism_caps(&poly, h, Caps::CentreFan)
}

/// The triangles of `m` with all three corners on a cap (z = 0 or z = `h`).
fn cap_triangles(m: &Mesh, h: f32) -> Mesh {
    let on_cap = |t: [u32; 3], z: f32| {
        t.iter()
            .all(|&v| (m.positions[v as usize].z - z).abs() <= 1e-6)
    };
    let triangles = m
        .triangles
        .iter()
        .copied()
        .filter(|&t| on_cap(t, 0.0) || on_cap(t, h))
        .collect();
    Mesh::new(m.positions.clone(), triangles)
}

#[test]
fn finely_segmented_cylinder_meshes_like_a_coarse_one() {
    let l = 0.3;
    let run = |m: &Mesh| remesh(m, &RemeshParams::new(l), &NoProgress).expect("remesh");
    let (coarse, fine) = (cylinder(3.0, 6.0, 64), cylinder(3.0, 6.0, 600));
    let (c, _) = run(&coarse);
    let (f, _) = run(&fine);
    // Print-ready: closed, manifold, no self-intersecting pairs (an independent check).
    let check = solidtex_mesh::check::check(&f, &solidtex_mesh::check::CheckParams::default());
    assert!(check.print_ready, "{:?}", check.reasons);
    assert_eq!(check.self_intersecting_pairs, Some(0));
    // Measured here, not taken from the report. The slivers were on the caps (0.14° at the
    // start of session 15, the 64-segment cylinder's caps are 34.7°); the side of the fine one
    // has one 16.8° triangle at a valence-3 vertex mid-height (left, see docs/remesh.md).
    let (angle_c, angle_f) = (min_angle(&c), min_angle(&f));
    assert!(angle_c >= 20.0, "64 segments: min angle {angle_c:.2}°");
    let caps = cap_triangles(&f, 6.0);
    assert!(caps.triangle_count() > 0);
    let angle_caps = min_angle(&caps);
    assert!(
        angle_caps >= 20.0,
        "600 segments: caps' min angle {angle_caps:.3}°"
    );
    assert!(angle_f >= 15.0, "600 segments: min angle {angle_f:.3}°");
    let (nc, nf) = (c.triangle_count() as f64, f.triangle_count() as f64);
    assert!(
        (nf / nc - 1.0).abs() <= 0.10,
        "triangles: 600 segments {nf}, 64 segments {nc}"
    );
    // Every output vertex on the input surface (the facets of the fine cylinder are within
    // 3·(1 − cos(π/600)) = 4e-5 mm of the circle; the coarse one's within 3.6e-3 mm).
    let dev = max_vertex_deviation(&fine, &f);
    assert!(dev <= 1e-3, "deviation {dev}");
}

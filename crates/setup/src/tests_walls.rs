//! Directions next to a thin wall (audit14 B5): the ball average must not take in the faces on the
//! far side of the material, or "outward" points into the part.
//!
//! The part is audit14's `vwall.stl`, as a prism along x of its (y, z) profile: a 20 × 10 mm
//! block whose front face (y = 0) has a 43.6° V-groove with its apex line at y = 5, and a
//! 3 × 4 mm channel from y = 5.45 behind it, so a 0.45 mm wall separates the groove's apex from
//! the channel. Only the side surface is built (the mesh is open at x = 0 and x = 8); the vertices
//! checked are more than `2R` from those ends. Whether a point lies inside the part is decided
//! from the profile alone (an even-odd test in 2-D and the distance to its edges), independently
//! of the mesh and of the code under test.

use super::*;
use solidtex_mesh::NoProgress;

/// The profile's loops in the (y, z) plane: the outer boundary counter-clockwise, the channel
/// clockwise, so that `(dz, −dy)` of each edge points out of the material.
fn profile() -> [Vec<[f32; 2]>; 2] {
    let outer = vec![
        [0.0, 0.0],
        [20.0, 0.0],
        [20.0, 10.0],
        [0.0, 10.0],
        [0.0, 7.0],
        [5.0, 5.0],
        [0.0, 3.0],
    ];
    let channel = vec![[5.45, 3.0], [5.45, 7.0], [8.45, 7.0], [8.45, 3.0]];
    [outer, channel]
}

/// The profile's edges split into pieces of at most `step`, swept along x over `[0, len]` in
/// steps of `step`.
fn swept(step: f32, len: f32) -> Mesh {
    let mut positions = Vec::new();
    let mut triangles = Vec::new();
    let columns = (len / step).round() as u32;
    for lp in profile() {
        let mut ring = Vec::new();
        for (k, &a) in lp.iter().enumerate() {
            let b = lp[(k + 1) % lp.len()];
            let l = ((b[0] - a[0]).hypot(b[1] - a[1]) / step).ceil() as u32;
            for i in 0..l {
                let t = i as f32 / l as f32;
                ring.push([a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1])]);
            }
        }
        let base = positions.len() as u32;
        let n = ring.len() as u32;
        for j in 0..=columns {
            let x = j as f32 * len / columns as f32;
            positions.extend(ring.iter().map(|&[y, z]| Vec3::new(x, y, z)));
        }
        let id = |j: u32, i: u32| base + j * n + i % n;
        for j in 0..columns {
            for i in 0..n {
                let (a, b, c, d) = (id(j, i), id(j, i + 1), id(j + 1, i + 1), id(j + 1, i));
                triangles.extend([[a, b, c], [a, c, d]]);
            }
        }
    }
    Mesh {
        positions,
        triangles,
    }
}

/// How deep (mm) the point `(y, z)` of the profile plane lies inside the material; 0 outside.
fn depth_inside(y: f32, z: f32) -> f32 {
    let mut inside = false;
    let mut nearest = f32::INFINITY;
    for lp in profile() {
        for (k, &a) in lp.iter().enumerate() {
            let b = lp[(k + 1) % lp.len()];
            if (a[1] > z) != (b[1] > z) && y < a[0] + (z - a[1]) / (b[1] - a[1]) * (b[0] - a[0]) {
                inside = !inside;
            }
            let (e, q) = ([b[0] - a[0], b[1] - a[1]], [y - a[0], z - a[1]]);
            let t = ((q[0] * e[0] + q[1] * e[1]) / (e[0] * e[0] + e[1] * e[1])).clamp(0.0, 1.0);
            nearest = nearest.min((q[0] - t * e[0]).hypot(q[1] - t * e[1]));
        }
    }
    if inside { nearest } else { 0.0 }
}

#[test]
fn the_profile_test_knows_inside_from_outside() {
    assert_eq!(depth_inside(-0.1, 1.0), 0.0); // in front of the block
    assert_eq!(depth_inside(2.0, 5.0), 0.0); // in the groove
    assert_eq!(depth_inside(7.0, 5.0), 0.0); // in the channel
    assert!((depth_inside(5.2, 5.0) - 0.2).abs() < 1e-5); // in the wall, 0.2 mm behind the apex
    assert!((depth_inside(15.0, 5.0) - 5.0).abs() < 1e-5);
}

/// A raised texture of 0.1 mm along the directions (smoothing radius 1 mm, as the texture stage
/// picks for a 0.5 mm relief) leaves every vertex in the air: with the far side of the wall in the
/// ball average the groove's apex line went 0.1 mm into the wall, i.e. along +y.
#[test]
fn directions_next_to_a_thin_wall_do_not_point_into_it() {
    let m = swept(0.2, 8.0);
    let (r, h) = (1.0f32, 0.1f32);
    let params = SetupParams {
        smoothing_radius: Some(r),
        ..SetupParams::default()
    };
    let (dirs, rep) = displacement_directions(&m, &params, &NoProgress);
    assert!(rep.smoothed_vertices > 0);
    let mut checked = 0;
    let mut worst = (0.0f32, Vec3::ZERO);
    for (p, d) in m.positions.iter().zip(&dirs) {
        if !(2.5..=5.5).contains(&p.x) {
            continue; // too near the open ends
        }
        assert!(depth_inside(p.y, p.z) < 1e-5, "{p} starts inside");
        let q = *p + *d * h;
        let depth = depth_inside(q.y, q.z);
        if depth > worst.0 {
            worst = (depth, *p);
        }
        checked += 1;
    }
    assert!(checked > 5_000, "{checked}");
    assert!(worst.0 < 1e-4, "{} mm inside from {}", worst.0, worst.1);
}

//! Watertight inputs whose corner table is not one disc per vertex: triangles with a repeated
//! vertex lying on an edge (as STL exports leave them: the spur gear model has 72), flipped
//! triangles, and two closed surfaces touching at one vertex. Watertight in, watertight out.

mod common;

use common::{closed_manifold, textured_cube};
use solidtex_decimate::{DecimateParams, decimate};
use solidtex_mesh::primitives::{box_mesh, uv_sphere};
use solidtex_mesh::topology::analyze;
use solidtex_mesh::{Mesh, NoProgress, Vec3};

/// `m` with a zero-area triangle on the first edge of every `step`-th triangle: the edge's two
/// ends, one of them twice, in the three corner orders.
fn with_edge_slivers(mut m: Mesh, step: usize) -> Mesh {
    let n = m.triangles.len();
    for (i, t) in (0..n).step_by(step).enumerate() {
        let [a, b, _] = m.triangles[t];
        m.triangles.push(match i % 3 {
            0 => [a, a, b],
            1 => [a, b, a],
            _ => [b, a, a],
        });
    }
    m
}

#[test]
fn repeated_vertex_triangles_on_edges_keep_the_output_watertight() {
    let input = with_edge_slivers(textured_cube(6.0, 24, 0.3, 4.0, 1.0), 11);
    let topo = analyze(&input);
    assert!(
        topo.watertight && topo.repeated_vertex_triangles == 629,
        "{topo:?}"
    );
    let tol = 0.01;
    let (out, r) = decimate(&input, &DecimateParams::with_tolerance(tol), &NoProgress)
        .expect("decimation succeeds");
    assert!(r.watertight && closed_manifold(&out), "{r:?}");
    assert_eq!(r.triangles_in, input.triangles.len());
    let topo = analyze(&out);
    assert_eq!(
        topo.repeated_vertex_triangles, 0,
        "slivers are no part of the surface"
    );
    assert_eq!(topo.euler_characteristic, 2);
    assert!(r.max_deviation <= tol as f64 && r.reduction > 0.5, "{r:?}");
}

#[test]
fn a_vertex_with_two_fans_stays_shared() {
    // An octahedron standing on its tip in the middle of a box's top face: every edge has two
    // triangles, but that vertex has two fans (one on the flat face, one on the tip).
    let tip = Vec3::new(1.0, 1.0, 2.0);
    let cube = box_mesh(Vec3::ZERO, Vec3::splat(2.0), 8);
    let octahedron = uv_sphere(tip + Vec3::Z, 1.0, 4, 2);
    let on_cube = cube.positions.iter().position(|&p| p == tip).unwrap() as u32;
    let south = octahedron.positions.len() as u32 - 1;
    assert_eq!(octahedron.positions[south as usize], tip);
    let base = cube.positions.len() as u32;
    let mut positions = cube.positions.clone();
    positions.extend(&octahedron.positions[..south as usize]);
    let mut triangles = cube.triangles.clone();
    triangles.extend(
        octahedron
            .triangles
            .iter()
            .map(|t| t.map(|v| if v == south { on_cube } else { base + v })),
    );
    let input = Mesh::new(positions, triangles);
    let topo = analyze(&input);
    assert!(
        topo.watertight && topo.non_manifold_vertices == 1,
        "{topo:?}"
    );
    let tol = 0.01;
    let (out, r) = decimate(&input, &DecimateParams::with_tolerance(tol), &NoProgress)
        .expect("decimation succeeds");
    assert!(r.watertight && closed_manifold(&out), "{r:?}");
    assert!(r.max_deviation <= tol as f64 && r.reduction > 0.5, "{r:?}");
    let topo = analyze(&out);
    assert_eq!(topo.non_manifold_vertices, 1, "{topo:?}");
    assert_eq!(out.positions.iter().filter(|&&p| p == tip).count(), 1);
}

#[test]
fn flipped_triangles_keep_the_output_watertight() {
    let mut input = textured_cube(6.0, 24, 0.3, 4.0, 1.0);
    for t in (0..input.triangles.len()).step_by(97) {
        input.triangles[t].swap(1, 2);
    }
    let topo = analyze(&input);
    assert!(topo.watertight && topo.inconsistent_edges > 100, "{topo:?}");
    let tol = 0.01;
    let (out, r) = decimate(&input, &DecimateParams::with_tolerance(tol), &NoProgress)
        .expect("decimation succeeds");
    let topo = analyze(&out);
    assert!(r.watertight && topo.watertight, "{r:?}");
    assert!(r.max_deviation <= tol as f64 && r.reduction > 0.5, "{r:?}");
}

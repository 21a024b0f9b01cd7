//! Folds (adjacent triangles turned back onto each other, unit normals' dot < −0.9): the remesh
//! must not multiply a few-µm zig-zag of the input into a strip of folded slivers (audit12 H10,
//! the spur gear at L = 0.1), and must keep a real knife edge. Folds are counted here from
//! scratch; the report's `folded_edges` must agree.

mod common;

use std::collections::HashMap;

use common::*;
use solidtex_mesh::{Mesh, NoProgress, Vec3};
use solidtex_remesh::{PlanarMode, RemeshParams, remesh};

/// Edges shared by two triangles whose unit normals' dot is below −0.9.
fn folded_edges(m: &Mesh) -> usize {
    let normal = |t: usize| {
        let [a, b, c] = m.triangles[t].map(|v| m.positions[v as usize].as_dvec3());
        (b - a).cross(c - a).try_normalize()
    };
    let mut faces: HashMap<(u32, u32), Vec<usize>> = HashMap::new();
    for (t, tri) in m.triangles.iter().enumerate() {
        for k in 0..3 {
            let (a, b) = (tri[k], tri[(k + 1) % 3]);
            faces.entry((a.min(b), a.max(b))).or_default().push(t);
        }
    }
    faces
        .values()
        .filter(|f| {
            f.len() == 2
                && matches!((normal(f[0]), normal(f[1])), (Some(x), Some(y)) if x.dot(y) < -0.9)
        })
        .count()
}

/// An open sheet extruded along y (0..2 mm, 4 columns) from the cross-section `xz`.
fn extruded_sheet(xz: &[[f64; 2]]) -> Mesh {
    let (n, cols) = (xz.len() as u32, 4u32);
    let mut positions = Vec::new();
    for j in 0..=cols {
        for p in xz {
            positions.push(Vec3::new(p[0] as f32, 0.5 * j as f32, p[1] as f32));
        }
    }
    let id = |i: u32, j: u32| j * n + i;
    let mut triangles = Vec::new();
    for j in 0..cols {
        for i in 0..n - 1 {
            triangles.push([id(i, j), id(i + 1, j), id(i + 1, j + 1)]);
            triangles.push([id(i, j), id(i + 1, j + 1), id(i, j + 1)]);
        }
    }
    Mesh::new(positions, triangles)
}

/// The iterations at `l` (the sheets are planar pieces: `planar: "auto"` would take the fast
/// path, which cleans at L/1000 and keeps the strip; see docs/remesh.md, known limits).
fn run(m: &Mesh, l: f32) -> Mesh {
    let params = RemeshParams {
        planar: PlanarMode::Off,
        ..RemeshParams::new(l)
    };
    let (out, report) = remesh(m, &params, &NoProgress).expect("remesh");
    assert_eq!(report.folded_edges, folded_edges(&out), "report vs count");
    let topo = topology(&out);
    assert_eq!((topo.defects, topo.components), (0, 1), "{topo:?}");
    out
}

#[test]
fn zig_zag_narrower_than_the_edge_length_leaves_no_fold() {
    // The sheet runs along +x, turns back by 170° at x = 1 for 3 µm, then runs on: a Z-shaped
    // strip 3 µm wide, wider than the L/50 = 2 µm clean-up merge at L = 0.1 (the gear's tooth
    // roots: 2.4 µm). Kept, it became two feature lines with folded slivers between them.
    let (d, a) = (0.003, 10f64.to_radians());
    let c = [1.0 - d * a.cos(), d * a.sin()];
    let input = extruded_sheet(&[[0.0, 0.0], [1.0, 0.0], c, [2.0, c[1]]]);
    assert_eq!(folded_edges(&input), 8, "the input's two fold lines");
    let out = run(&input, 0.1);
    assert_eq!(folded_edges(&out), 0);
    // Removing the strip moves the surface by its width at most.
    let dev = max_vertex_deviation(&input, &out);
    assert!(dev <= d + 1e-6, "{dev}");
}

#[test]
fn real_knife_edge_is_kept() {
    // A sheet folded back by 170° with 1 mm faces on both sides: a fold the input has, and a
    // feature the remesh must keep (along the crease, 2 mm at L = 0.1: about 20 edges).
    let a = 10f64.to_radians();
    let input = extruded_sheet(&[[0.0, 0.0], [1.0, 0.0], [1.0 - a.cos(), a.sin()]]);
    assert_eq!(folded_edges(&input), 4);
    let out = run(&input, 0.1);
    let crease = folded_edges(&out);
    assert!((15..=30).contains(&crease), "{crease}");
    assert!(max_vertex_deviation(&input, &out) < 1e-4);
}

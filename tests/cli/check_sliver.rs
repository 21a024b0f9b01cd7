//! audit18 F3: a cube with a 1e-9 mm² sliver passed `solidtex check` and `run check_only` wrote
//! it with exit 0, while validate.py (area ≤ 1e-12 · bounding-box diagonal²) refused it. `check`
//! now applies that rule, the one `repair` removes such triangles by.

use std::path::{Path, PathBuf};

use solidtex_mesh::{Mesh, Vec3, primitives};
use solidtex_stl::{StlFormat, write_stl};

use crate::support::*;

/// The 20 mm cube (12 triangles) with its bottom triangle on the x edge split in three at
/// `(10, height, 0)`: the one along the edge has area `10 · height` mm².
fn split_cube(dir: &Path, name: &str, height: f32) -> PathBuf {
    let mut m: Mesh = primitives::box_mesh(Vec3::ZERO, Vec3::splat(20.0), 1);
    let (o, x) = (Vec3::ZERO, Vec3::new(20.0, 0.0, 0.0));
    let t = (0..m.triangles.len())
        .find(|&t| {
            let c = m.corners(t);
            c.iter().all(|p| p.z == 0.0) && c.contains(&o) && c.contains(&x)
        })
        .expect("a bottom triangle on the x edge");
    let p = m.positions.len() as u32;
    m.positions.push(Vec3::new(10.0, height, 0.0));
    let [a, b, c] = m.triangles[t];
    m.triangles[t] = [a, b, p];
    m.triangles.extend([[b, c, p], [c, a, p]]);
    let path = dir.join(name);
    write_stl(&path, &m, StlFormat::Binary).expect("write the test mesh");
    path
}

#[test]
fn check_and_check_only_refuse_a_near_zero_area_sliver() {
    let dir = tempdir();
    let sliver = split_cube(dir.path(), "sliver.stl", 1e-10);
    let s = sliver.to_str().unwrap();
    let out = solidtex(&["check", s]);
    assert_eq!(out.code, 1, "{}\n{}", out.stdout, out.stderr);
    for f in [
        "NOT print-ready",
        "1 degenerate triangles (0 with a repeated vertex, 1 with zero area; first: triangle",
        "area 1.00e-9 mm²; an area of at most 1.20e-9 mm²",
    ] {
        assert!(out.stdout.contains(f), "lacks {f:?}:\n{}", out.stdout);
    }
    let j = solidtex(&["check", s, "--json"]).json();
    assert_eq!(j["print_ready"], false);
    assert_eq!(j["degenerate"], 1);
    // Nothing is written.
    let written = dir.path().join("o.stl");
    let out = solidtex(&["run", "check_only", s, "-o", written.to_str().unwrap()]);
    out.assert_fails(1, &["degenerate triangles", "area 1.00e-9 mm²"]);
    assert!(!written.exists());
    // `repair` removes it by the same rule (a flip: nothing moves), and the result passes.
    let out = solidtex(&["run", "repair", s, "-o", written.to_str().unwrap()]);
    out.assert_ok();
    solidtex(&["check", written.to_str().unwrap()]).assert_ok();
}

#[test]
fn check_accepts_a_thin_triangle_above_the_threshold() {
    let dir = tempdir();
    // 2e-9 mm², above the 1.2e-9 mm² of this cube.
    let thin = split_cube(dir.path(), "thin.stl", 2e-10);
    let out = solidtex(&["check", thin.to_str().unwrap()]);
    out.assert_ok();
    assert!(!out.stdout.contains("NOT print-ready"), "{}", out.stdout);
}

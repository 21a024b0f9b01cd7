//! Every pattern with sane parameters on a cube gives a print-ready mesh; plain vertex normals
//! (smoothing off) fold the surface at the cube's edges.

use solidtex_mesh::intersect::self_intersections;
use solidtex_mesh::{CheckParams, Vec3, check, primitives};

use crate::common::{PATTERNS, params, run};

#[test]
fn every_pattern_on_a_cube_is_print_ready() {
    let cube = primitives::box_mesh(Vec3::ZERO, Vec3::splat(10.0), 50); // 0.2 mm
    for (name, json) in PATTERNS {
        let (out, rep) = run(&cube, &params(json, ""));
        let c = check(&out, &CheckParams::default());
        assert!(c.print_ready, "{name}: {:?} {:?}", c.reasons, rep.warnings);
    }
}

#[test]
fn plain_normals_fold_where_smoothed_directions_do_not() {
    let cube = primitives::box_mesh(Vec3::ZERO, Vec3::splat(6.0), 60); // 0.1 mm
    let scales = PATTERNS[0].1; // 0.5 mm high: |d| up to 0.25 mm
    let (plain, _) = run(
        &cube,
        // The guard would repair the folds: off, to see what smoothing alone does.
        &params(
            scales,
            r#""direction_smoothing": {"radius": 0}, "guard": {"enabled": false}"#,
        ),
    );
    let (smooth, rep) = run(&cube, &params(scales, ""));
    assert!((rep.setup.smoothing_radius - 0.5).abs() < 1e-6);
    assert!(self_intersections(&plain).len() > 50);
    assert!(self_intersections(&smooth).is_empty());
}

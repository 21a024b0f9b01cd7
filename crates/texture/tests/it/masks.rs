//! Masks leave vertices exactly unchanged; the bed stays flat and nothing sinks below it.

use solidtex_mesh::{Vec3, primitives};

use crate::common::{PATTERNS, params, run};

#[test]
fn bed_face_stays_flat_and_nothing_goes_below_it() {
    let cube = primitives::box_mesh(Vec3::new(0.0, 0.0, 1.0), Vec3::new(5.0, 5.0, 6.0), 50);
    for (name, json) in PATTERNS {
        let (out, rep) = run(&cube, &params(json, ""));
        assert_eq!(rep.bed_faces, 2 * 50 * 50, "{name}");
        for (a, b) in cube.positions.iter().zip(&out.positions) {
            assert!(b.z >= 1.0, "{name}: {a} went to {b}");
            if a.z == 1.0 {
                assert_eq!(a, b, "{name}: bed vertex moved");
            }
        }
    }
    // Without the bed mask the bottom face is textured like any other and vertices do go
    // below the bed plane.
    let (out, _) = run(&cube, &params(PATTERNS[5].1, r#""mask": {"bed": false}"#));
    assert!(out.positions.iter().any(|p| p.z < 1.0));
    // With it, side-face vertices next to the bottom edge (whose smoothed directions tilt
    // downwards) are clamped rather than pushed below the plane.
    // Dots 0.5 mm high centred on the bottom edge (a lattice layer at z = 1 via the frame).
    let dots = r#"{"kind": "dots", "diameter": 2.0, "height": 0.5, "spacing": 2.5, "frame": {"origin": [0, 0, 1]}}"#;
    let (out, rep) = run(&cube, &params(dots, ""));
    assert!(rep.clamped_vertices > 0);
    assert!(out.positions.iter().all(|p| p.z >= 1.0));
    let (out, _) = run(&cube, &params(dots, r#""mask": {"bed": false}"#));
    assert!(out.positions.iter().any(|p| p.z < 1.0));
}

#[test]
fn facing_and_region_masks_leave_vertices_exactly_unchanged() {
    let cube = primitives::box_mesh(Vec3::ZERO, Vec3::splat(4.0), 40);
    let mask =
        r#""mask": {"bed": false, "facing": [0, 0, 1], "within_deg": 10, "z_range": [-1, 1]}"#;
    let (out, rep) = run(&cube, &params(PATTERNS[5].1, mask));
    let mut unchanged = 0;
    for (a, b) in cube.positions.iter().zip(&out.positions) {
        let top_interior = a.z == 4.0 && a.x > 0.0 && a.x < 4.0 && a.y > 0.0 && a.y < 4.0;
        if top_interior || a.z <= 1.0 {
            assert_eq!(a, b);
            unchanged += 1;
        }
    }
    assert_eq!(rep.masked_vertices, unchanged);
    assert!(rep.displaced_vertices > 1000);
}

#[test]
fn falloff_blends_between_masked_and_full_displacement() {
    let plate = primitives::grid_plate(4.0, 40);
    let mask = r#""mask": {"bed": false, "half_space": {"point": [2, 0, 0], "normal": [-1, 0, 0]}, "falloff": 1.0}"#;
    let p = params(PATTERNS[5].1, mask);
    let f = p.pattern.height_field();
    let (out, rep) = run(&plate, &p);
    assert!(rep.blended_vertices > 0);
    for (a, b) in plate.positions.iter().zip(&out.positions) {
        let t = (a.x - 2.0).clamp(0.0, 1.0);
        let m = if a.x <= 2.0 {
            0.0
        } else {
            t * t * (3.0 - 2.0 * t)
        };
        assert!(((b.z - a.z) - m * f.height(*a)).abs() < 1e-5, "{a}");
    }
}

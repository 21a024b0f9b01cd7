//! On a flat plate facing +Z, `z' − z = f(x, y, z)` and x, y do not move; `f` is a pure
//! function of the position (two different meshes agree at shared positions).

use solidtex_mesh::{Mesh, Vec3, primitives};

use crate::common::{PATTERNS, params, run};

#[test]
fn plate_displacement_equals_f_for_every_pattern() {
    let plate = primitives::grid_plate(8.0, 80); // 0.1 mm, open, normal +Z everywhere
    for (name, json) in PATTERNS {
        let p = params(json, r#""mask": {"bed": false}"#);
        let f = p.pattern.height_field();
        let (out, rep) = run(&plate, &p);
        assert_eq!(rep.setup.feature_vertices, 0, "{name}");
        for (a, b) in plate.positions.iter().zip(&out.positions) {
            assert_eq!((a.x, a.y), (b.x, b.y), "{name}");
            let e = f.height(*a);
            assert!(
                ((b.z - a.z) - e).abs() <= 1e-5,
                "{name} at {a}: {} vs {e}",
                b.z - a.z
            );
        }
        assert!(
            rep.max_displacement - rep.min_displacement > 0.05,
            "{name} is flat"
        );
    }
}

/// The same 6 mm plate meshed three ways: 0.2 mm grid, 0.3 mm grid, and the 0.2 mm grid with
/// vertices in reverse order. Displacements agree exactly at every shared position.
#[test]
fn displacement_is_a_pure_function_of_position() {
    let a = primitives::grid_plate(6.0, 30);
    let b = primitives::grid_plate(6.0, 20);
    let n = a.positions.len() as u32;
    let c = Mesh::new(
        a.positions.iter().rev().copied().collect(),
        a.triangles.iter().map(|t| t.map(|v| n - 1 - v)).collect(),
    );
    for (name, json) in PATTERNS {
        let p = params(json, r#""mask": {"bed": false}"#);
        let (oa, _) = run(&a, &p);
        let (ob, _) = run(&b, &p);
        let (oc, _) = run(&c, &p);
        let mut shared = 0;
        for (pa, qa) in a.positions.iter().zip(&oa.positions) {
            if let Some(k) = b.positions.iter().position(|pb| pb == pa) {
                assert_eq!(qa.z, ob.positions[k].z, "{name} at {pa}");
                shared += 1;
            }
        }
        assert!(shared >= 100, "{shared}");
        for (v, q) in oa.positions.iter().enumerate() {
            assert_eq!(*q, oc.positions[n as usize - 1 - v], "{name}");
        }
    }
}

#[test]
fn coarse_mesh_warns_with_the_needed_edge_length() {
    let plate = primitives::grid_plate(8.0, 8); // 1 mm edges, scales of 1 mm need 0.25 mm
    let (_, rep) = run(&plate, &params(PATTERNS[0].1, ""));
    assert_eq!(rep.needed_edge_length, 0.25);
    assert!(
        rep.warnings.iter().any(|w| w.contains("0.250 mm")),
        "{:?}",
        rep.warnings
    );
    let fine = primitives::grid_plate(2.0, 20);
    let (_, rep) = run(&fine, &params(PATTERNS[0].1, r#""mask": {"bed": false}"#));
    assert!(rep.warnings.is_empty(), "{:?}", rep.warnings);
    let _ = Vec3::ZERO;
}

//! The shared real-world models with degenerate triangles come out closed, without degenerate
//! triangles, with the same volume; the self-intersecting ones come out without intersections.

mod common;

use common::*;
use solidtex_mesh::NoProgress;
use solidtex_repair::{RepairError, RepairParams, repair};

fn check_model(name: &str, degenerate_in: usize, params: &RepairParams) {
    let m = read_stl(&shared_model(name));
    let (out, r) = repair(&m, params, &NoProgress).unwrap_or_else(|e| panic!("{name}: {e}"));
    assert!(
        degenerate_count(&m) >= degenerate_in,
        "{name}: fixture changed?"
    );
    assert!(r.degenerate_removed >= degenerate_in, "{name}: {r:?}");
    assert_eq!(degenerate_count(&out), 0, "{name}");
    assert!(closed_and_consistent(&out), "{name}");
    assert_eq!(duplicate_count(&out), 0, "{name}");
    assert!(all_vertices_referenced(&out), "{name}");
    assert_eq!(r.triangles_out, out.triangle_count(), "{name}");
    assert_eq!(
        accounted_triangles(&r),
        r.triangles_out as i64,
        "{name}: {r:?}"
    );
    let (v0, v1) = (m.signed_volume(), out.signed_volume());
    assert!(((v1 - v0) / v0).abs() < 1e-6, "{name}: volume {v0} -> {v1}");
    assert!(
        r.holes_filled.is_empty() && r.flipped_faces == 0 && r.shells_reoriented == 0,
        "{name}: {r:?}"
    );
}

#[test]
fn spur_gear_loses_its_72_repeated_vertex_and_all_zero_area_triangles() {
    check_model("spur_gear_1m_28t.stl", 72, &RepairParams::default());
}

/// audit17 E7: 23 476 → 20 528 triangles, of which the report used to explain 1 608 (the
/// degenerate ones); the other 1 340 went with the edge collapses, two triangles each.
#[test]
fn spur_gear_report_accounts_for_every_removed_triangle() {
    let m = read_stl(&shared_model("spur_gear_1m_28t.stl"));
    let (out, r) = repair(&m, &RepairParams::default(), &NoProgress).unwrap();
    assert_eq!(
        (r.triangles_in, r.triangles_out, out.triangle_count()),
        (23_476, 20_528, 20_528)
    );
    assert_eq!(r.repeated_vertex_triangles, 72);
    assert_eq!(r.triangles_removed_by_collapses, 2 * r.edges_collapsed);
    assert_eq!(accounted_triangles(&r), 20_528, "{r:?}");
}

#[test]
fn honeycomb_vase_loses_its_96_degenerate_triangles() {
    // The vase also has 78 intersecting pairs (its folded top fan and two folds in the relief):
    // refused without `remove_self_intersections`, counted when let through.
    let m = read_stl(&shared_model("curved_honeycomb_vase.stl"));
    let off = RepairParams {
        remove_self_intersections: false,
        ..RepairParams::default()
    };
    let err = repair(&m, &off, &NoProgress).unwrap_err();
    assert!(matches!(err, RepairError::SelfIntersecting { .. }), "{err}");
    assert!(
        err.to_string().contains("intersecting triangle pair"),
        "{err}"
    );
    let params = RepairParams {
        refuse_self_intersections: false,
        ..off
    };
    check_model("curved_honeycomb_vase.stl", 96, &params);
}

/// The two self-intersecting models come out clean with the default parameters, within the
/// default deviation (0.2 mm). About 0.2 s (teapot) and 3 s (vase) of CPU in release.
#[test]
fn teapot_and_vase_self_intersections_are_removed_by_default() {
    for (name, pairs_in) in [("utah_teapot.stl", 35), ("curved_honeycomb_vase.stl", 78)] {
        let m = read_stl(&shared_model(name));
        let (out, r) = repair(&m, &RepairParams::default(), &NoProgress)
            .unwrap_or_else(|e| panic!("{name}: {e}"));
        let removal = r
            .self_intersections_removed
            .clone()
            .expect("removal reported");
        assert_eq!(removal.pairs_in, pairs_in, "{name}");
        assert!(removal.max_deviation <= 0.2, "{name}: {removal:?}");
        assert!(
            solidtex_mesh::intersect::self_intersections(&out).is_empty(),
            "{name}"
        );
        assert!(closed_and_consistent(&out), "{name}");
        assert_eq!(degenerate_count(&out), 0, "{name}");
        assert_eq!(duplicate_count(&out), 0, "{name}");
        assert!(all_vertices_referenced(&out), "{name}");
        assert_eq!(
            accounted_triangles(&r),
            out.triangle_count() as i64,
            "{name}: {r:?}"
        );
        let (v0, v1) = (m.signed_volume(), out.signed_volume());
        assert!(((v1 - v0) / v0).abs() < 1e-4, "{name}: volume {v0} -> {v1}");
    }
}

//! The shared real-world models with degenerate triangles come out closed, without degenerate
//! triangles, with the same volume.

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

#[test]
fn honeycomb_vase_loses_its_96_degenerate_triangles() {
    // The vase also has a few genuinely intersecting facets in its relief (MeshLab finds 9
    // faces too): by default that is refused, naming a place; counted when allowed.
    let m = read_stl(&shared_model("curved_honeycomb_vase.stl"));
    let err = repair(&m, &RepairParams::default(), &NoProgress).unwrap_err();
    assert!(matches!(err, RepairError::SelfIntersecting { .. }), "{err}");
    assert!(
        err.to_string().contains("intersecting triangle pair"),
        "{err}"
    );
    let params = RepairParams {
        refuse_self_intersections: false,
        ..RepairParams::default()
    };
    check_model("curved_honeycomb_vase.stl", 96, &params);
}

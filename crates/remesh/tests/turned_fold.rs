//! audit21 F15: the shared vase tilted 5° remeshed with 89–139 self-intersecting pairs at its top
//! rim (upright 0). The rim is a flat disc triangulated as a fan folded over a non-convex
//! outline; upright the fold's triangles are exactly coplanar, `repair` sees them (as
//! intersecting pairs) and re-triangulates the whole disc, but on the turned file they are
//! coplanar only up to the f32 rounding, so repair replaced only a fragment (or, at some turns,
//! nothing) and the remesh of two sheets a rounding apart crossed itself. Here the same feature
//! in small (a 24-gon prism whose top is such a fan, its curved side one patch, so the
//! iterations run as on the vase), repaired then remeshed in several turns: every turn must
//! come out as upright, without crossings or folds.

mod common;

use common::*;
use solidtex_mesh::intersect::self_intersections;
use solidtex_mesh::primitives::{prism_with_folded_top, turned};
use solidtex_mesh::{Mesh, NoProgress};
use solidtex_remesh::{RemeshParams, remesh};
use solidtex_repair::{RepairParams, repair};

#[test]
fn a_turned_folded_rim_remeshes_without_crossings_as_upright() {
    let upright = prism_with_folded_top(5.0);
    let params = RemeshParams::new(0.5);
    let remeshed = |m: &Mesh| {
        let (fixed, _) = repair(m, &RepairParams::default(), &NoProgress).expect("repair");
        remesh(&fixed, &params, &NoProgress).expect("remesh")
    };
    let (out0, r0) = remeshed(&upright);
    assert!(r0.iterations > 0, "the iterative path, as on the vase");
    assert_eq!(r0.self_intersecting_pairs, Some(0));
    for (rx, ry) in [(5.0, 0.0), (33.0, 0.0), (17.0, 33.0)] {
        let (out, r) = remeshed(&turned(&upright, rx, ry));
        assert_eq!(
            (r.self_intersecting_pairs, r.untangle_pairs_before),
            (Some(0), Some(0)),
            "turned {rx}/{ry}: {r:?}"
        );
        assert!(self_intersections(&out).is_empty(), "turned {rx}/{ry}");
        assert_eq!(r.folded_edges, r0.folded_edges, "turned {rx}/{ry}");
        let (t0, t) = (topology(&out0), topology(&out));
        assert_eq!((t.boundary_edges, t.defects), (0, 0));
        assert_eq!(t.euler, t0.euler);
        // The same surface in part coordinates: about the same triangle count.
        let ratio = out.triangle_count() as f64 / out0.triangle_count() as f64;
        assert!((0.97..1.03).contains(&ratio), "turned {rx}/{ry}: {ratio}");
    }
}

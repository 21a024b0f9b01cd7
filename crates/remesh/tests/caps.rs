//! Rounded and chamfered blocks whose flat caps are triangulated the ways CAD exporters do
//! (first-vertex fan, centre fan, zig-zag strip), at several feature angles: no panic, no
//! internal-invariant failure, print-ready output on the input surface.

mod common;

use common::*;
use solidtex_mesh::{Mesh, NoProgress};
use solidtex_remesh::{PlanarMode, RemeshParams, remesh};

fn run(m: &Mesh, l: f32, feature_angle: f32, planar: PlanarMode) -> Mesh {
    let mut p = RemeshParams::new(l);
    p.feature_angle = feature_angle;
    p.planar = planar;
    remesh(m, &p, &NoProgress).expect("remesh").0
}

fn check(input: &Mesh, out: &Mesh, tol: f64, what: &str) {
    let check = solidtex_mesh::check::check(out, &solidtex_mesh::check::CheckParams::default());
    assert!(check.print_ready, "{what}: {:?}", check.reasons);
    let (ti, to) = (topology(input), topology(out));
    assert_eq!((to.boundary_edges, to.defects), (0, 0), "{what}");
    assert_eq!(
        (to.components, to.euler),
        (ti.components, ti.euler),
        "{what}"
    );
    let dev = max_vertex_deviation(input, out);
    assert!(dev <= tol, "{what}: deviation {dev}");
    assert_eq!(flipped_or_degenerate(input, out), 0, "{what}");
}

/// The cases that failed before this session, among others: centre fans and zig-zag strips on
/// rounded (8 facets per quarter) and chamfered corners, where whole faces and the chamfers or
/// fillets around them were one patch or several depending on the feature angle. They panicked
/// in debug builds ("degenerate face" after the split pass: a chain of splits of the short edges
/// of thin triangles beside one long edge; after relaxation: two neighbours moving onto one
/// point of a zig-zag sliver).
#[test]
fn rounded_and_chamfered_blocks_with_any_cap_triangulation() {
    let cases = [
        (8, 1.0, Caps::CentreFan, 0.25),
        (8, 1.0, Caps::ZigZag, 0.25),
        (8, 1.0, Caps::FirstFan, 0.4),
        (1, 1.0, Caps::CentreFan, 0.25),
        (1, 2.0, Caps::ZigZag, 0.25),
        (1, 1.0, Caps::FirstFan, 0.4),
        (4, 2.0, Caps::CentreFan, 0.25),
    ];
    for (segments, r, caps, l) in cases {
        let poly = rounded_rectangle(8.0, 5.0, r, segments);
        let input = prism_caps(&poly, 3.0, caps);
        for fa in [30.0f32, 45.0, 60.0] {
            let what = format!("{segments} facets, r {r}, {caps:?}, feature angle {fa}, L {l}");
            let out = run(&input, l, fa, PlanarMode::Off);
            check(&input, &out, 1e-3, &what);
            let min = min_angle(&out);
            assert!(min >= 20.0, "{what}: min angle {min}");
        }
    }
}

/// All-planar variants (chamfers only) through the default path: the planar fast path or, if it
/// declines, the iterations; either must give a clean mesh.
#[test]
fn chamfered_blocks_default_path() {
    for caps in [Caps::FirstFan, Caps::CentreFan, Caps::ZigZag] {
        let input = prism_caps(&rounded_rectangle(8.0, 5.0, 1.0, 1), 3.0, caps);
        for fa in [30.0f32, 60.0] {
            let what = format!("chamfered, {caps:?}, feature angle {fa}");
            let out = run(&input, 0.25, fa, PlanarMode::Auto);
            check(&input, &out, 1e-3, &what);
            assert!(min_angle(&out) >= 20.0, "{what}");
        }
    }
}

/// The full sweep the regression cases above were picked from (`cargo test --test caps --
/// --ignored`, ~1 min in debug); it also asserts the 25° minimum angle, which a few coarse
/// cases (L ≥ facet size, feature angle 15°) still miss by up to 1.8°.
#[test]
#[ignore]
fn probe() {
    let mut fails: Vec<String> = Vec::new();
    for segments in [1usize, 2, 3, 4, 8] {
        for r in [1.0, 2.0] {
            let poly = rounded_rectangle(8.0, 5.0, r, segments);
            for caps in [Caps::FirstFan, Caps::CentreFan, Caps::ZigZag] {
                let input = prism_caps(&poly, 3.0, caps);
                for fa in [15.0f32, 30.0, 45.0, 60.0, 80.0] {
                    for l in [0.4f32, 0.25] {
                        let what = format!("seg {segments} r {r} {caps:?} fa {fa} L {l}");
                        let r = std::panic::catch_unwind(|| run(&input, l, fa, PlanarMode::Off));
                        match r {
                            Ok(out) => {
                                let r2 =
                                    std::panic::catch_unwind(|| check(&input, &out, 1e-3, &what));
                                let m = min_angle(&out);
                                if r2.is_err() || m < 25.0 {
                                    fails.push(format!(
                                        "{what}: min angle {m:.2}, clean {}",
                                        r2.is_ok()
                                    ));
                                }
                            }
                            Err(_) => {
                                fails.push(format!("{what}: panic"));
                            }
                        }
                    }
                }
            }
        }
    }
    assert!(
        fails.is_empty(),
        "{} failures:\n{}",
        fails.len(),
        fails.join("\n")
    );
}

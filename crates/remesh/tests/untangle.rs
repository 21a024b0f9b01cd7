//! The final `untangle` pass, seen from outside: outputs of curved, thin-walled inputs checked
//! for self-intersections by the mesh crate's exact check and by brute force, and the report's
//! counts compared with those.

mod common;

use common::*;
use solidtex_mesh::intersect::mesh_triangles_intersect;
use solidtex_mesh::{Mesh, NoProgress, Vec3};
use solidtex_remesh::{RemeshParams, RemeshReport, remesh};

/// A closed tube (outer radius `r`, wall `wall`, height `h`, `n` facets round): two curved
/// sheets `wall` apart, joined by flat annular caps.
fn tube(r: f32, wall: f32, h: f32, n: u32) -> Mesh {
    let ri = r - wall;
    let mut p = Vec::new();
    for (rad, z) in [(r, 0.0), (r, h), (ri, 0.0), (ri, h)] {
        for i in 0..n {
            let a = std::f32::consts::TAU * i as f32 / n as f32;
            p.push(Vec3::new(rad * a.cos(), rad * a.sin(), z));
        }
    }
    let id = |ring: u32, i: u32| ring * n + i % n;
    let mut t = Vec::new();
    for i in 0..n {
        let j = i + 1;
        // outer wall (outward), inner wall (inward), top and bottom annuli
        t.push([id(0, i), id(0, j), id(1, j)]);
        t.push([id(0, i), id(1, j), id(1, i)]);
        t.push([id(2, i), id(3, j), id(2, j)]);
        t.push([id(2, i), id(3, i), id(3, j)]);
        t.push([id(1, i), id(1, j), id(3, j)]);
        t.push([id(1, i), id(3, j), id(3, i)]);
        t.push([id(0, i), id(2, j), id(0, j)]);
        t.push([id(0, i), id(2, i), id(2, j)]);
    }
    Mesh::new(p, t)
}

fn brute_pairs(m: &Mesh) -> usize {
    let n = m.triangle_count() as u32;
    (0..n)
        .flat_map(|i| (i + 1..n).map(move |j| (i, j)))
        .filter(|&(i, j)| mesh_triangles_intersect(m, i, j))
        .count()
}

fn run(m: &Mesh, l: f32, fa: f32) -> (Mesh, RemeshReport) {
    let mut params = RemeshParams::new(l);
    params.feature_angle = fa;
    remesh(m, &params, &NoProgress).expect("remesh")
}

/// Closed, one component, same Euler characteristic as the input, no self-intersecting pair by
/// brute force (the report must agree), and, if `normals`, no triangle flipped against the
/// nearest input triangle or degenerate.
fn check_untangled(input: &Mesh, out: &Mesh, r: &RemeshReport, normals: bool) {
    let (ti, to) = (topology(input), topology(out));
    assert_eq!((to.boundary_edges, to.defects), (0, 0));
    assert_eq!((to.components, to.euler), (ti.components, ti.euler));
    if normals {
        assert_eq!(flipped_or_degenerate(input, out), 0);
    }
    assert_eq!(brute_pairs(out), 0);
    let check = solidtex_mesh::check::check(out, &Default::default());
    assert!(check.print_ready, "{:?}", check.reasons);
    assert_eq!(r.self_intersecting_pairs, Some(0));
    assert_eq!(r.input_self_intersecting_pairs, Some(brute_pairs(input)));
}

/// A 7-sided tube with a 0.05 mm wall at L = 0.35 and feature angle 60° (its 51° creases are
/// smooth): triangles across the creases cut the corners of one wall through the other. The
/// iterations leave 12 intersecting pairs here (measured with the pass off); the pass moves 3
/// vertices and splits 8 edges.
#[test]
fn thin_faceted_tube_is_untangled() {
    let input = tube(2.0, 0.05, 1.0, 7);
    let (out, r) = run(&input, 0.35, 60.0);
    assert!(
        r.untangle_pairs_before.is_some_and(|n| n > 0),
        "no longer a case the pass has to repair: {r:?}"
    );
    // The nearest-input-triangle normal test is meaningless here: a chord across a crease cuts
    // ~0.08 mm deep, more than the wall, so the nearest input triangle can be the other wall's.
    // The print-ready check still refuses degenerate triangles.
    check_untangled(&input, &out, &r, false);
}

/// A round tube (64 facets, 0.1 mm wall) at L = 0.2: curved sheets half an edge apart.
#[test]
fn thin_round_tube_has_no_self_intersection() {
    let input = tube(2.0, 0.1, 1.0, 64);
    let (out, r) = run(&input, 0.2, 45.0);
    check_untangled(&input, &out, &r, true);
    let dev = max_vertex_deviation(&input, &out);
    assert!(dev <= 0.02, "deviation {dev}");
}

/// The sweep the faceted-tube case was picked from (`cargo test --release --test untangle --
/// --ignored`): walls 0.05–0.2 mm, L 0.1–0.35, 7–64 facets, feature angles 30° and 60°; every
/// output must be free of self-intersections by brute force, with the report agreeing.
#[test]
#[ignore]
fn probe() {
    let mut fails: Vec<String> = Vec::new();
    for wall in [0.05f32, 0.1, 0.2] {
        for l in [0.1f32, 0.2, 0.35] {
            for n in [7u32, 20, 64] {
                for fa in [30.0f32, 60.0] {
                    let input = tube(2.0, wall, 1.0, n);
                    let (out, r) = run(&input, l, fa);
                    let pairs = brute_pairs(&out);
                    if pairs > 0 || r.self_intersecting_pairs.is_some_and(|k| k != pairs) {
                        fails.push(format!(
                            "wall {wall} L {l} n {n} fa {fa}: {pairs} pairs, {r:?}"
                        ));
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

/// Audit 14 (B1): the Utah teapot (`../shared/models`), repaired as the pipeline does, remeshed
/// at L = 0.26 mm. Near the spout's tip its wall is 0.07–0.12 mm thick; the sweeps left an edge
/// of the inner sheet whose two ends were also vertices of the outer sheet, and that ridge
/// crossed the outer sheet's triangles there (4 pairs from an input with none; moves and splits
/// could not separate them). The pass now flips that edge (`untangle_topo`). Counted by the mesh
/// crate's exact check, independent of the pass's own count.
#[test]
fn teapot_spout_tip_at_0_26_is_untangled() {
    let path = format!(
        "{}/../../../shared/models/utah_teapot.stl",
        env!("CARGO_MANIFEST_DIR")
    );
    let raw = solidtex_stl::read_stl(std::path::Path::new(&path)).expect("read the teapot");
    let (input, _) =
        solidtex_repair::repair(&raw, &Default::default(), &NoProgress).expect("repair the teapot");
    let check_in = solidtex_mesh::check::check(&input, &Default::default());
    assert!(check_in.print_ready, "{:?}", check_in.reasons);
    let (out, r) = run(&input, 0.26, 45.0);
    assert_eq!(r.input_self_intersecting_pairs, Some(0));
    let check = solidtex_mesh::check::check(&out, &Default::default());
    assert!(check.print_ready, "{:?}", check.reasons);
    assert_eq!(r.self_intersecting_pairs, Some(0));
    assert!(r.warnings.is_empty(), "{:?}", r.warnings);
    let (ti, to) = (topology(&input), topology(&out));
    assert_eq!((to.boundary_edges, to.defects), (0, 0));
    assert_eq!((to.components, to.euler), (ti.components, ti.euler));
}

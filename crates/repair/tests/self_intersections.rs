//! `remove_self_intersections` on procedural meshes that self-intersect the way the shared
//! models do: a planar face triangulated as a fan that folds over a non-convex outline (the vase's
//! top), and a fold of a curved surface (the teapot's lid rim, the vase's relief). Each must fail
//! without the option and come out closed, consistent and free of intersections with it, within
//! the reported deviation.

mod common;

use common::*;
use solidtex_mesh::intersect::self_intersections;
use solidtex_mesh::primitives::{prism_with_folded_top, turned};
use solidtex_mesh::{Mesh, NoProgress, Vec3, primitives};
use solidtex_repair::{RepairError, RepairParams, repair};

fn off() -> RepairParams {
    RepairParams {
        remove_self_intersections: false,
        ..RepairParams::default()
    }
}

#[test]
fn folded_fan_on_a_flat_face_is_retriangulated_in_its_plane() {
    let m = prism_with_folded_top(5.0);
    assert!(closed_and_consistent(&m));
    let pairs_in = self_intersections(&m).len();
    assert!(pairs_in > 0, "the fixture must self-intersect");
    let err = repair(&m, &off(), &NoProgress).unwrap_err();
    assert!(matches!(err, RepairError::SelfIntersecting { .. }), "{err}");

    let (out, r) = repair(&m, &RepairParams::default(), &NoProgress).unwrap();
    let removal = r
        .self_intersections_removed
        .clone()
        .expect("removal reported");
    assert_eq!(removal.pairs_in, pairs_in);
    assert!(
        removal.triangles_removed >= 2 && removal.triangles_added >= 2,
        "{removal:?}"
    );
    assert_eq!(r.self_intersecting_pairs, Some(0));
    assert!(self_intersections(&out).is_empty());
    assert!(closed_and_consistent(&out));
    assert_eq!(degenerate_count(&out), 0);
    assert!(all_vertices_referenced(&out));
    // Re-triangulated in its plane: every vertex stays on the bottom or the top plane. What
    // moved is the flap of (0, 3, 4) outside the outline: at most its 0.07 mm depth.
    assert!(out.positions.iter().all(|p| p.z == 0.0 || p.z == 5.0));
    assert!(
        removal.max_deviation > 0.0 && removal.max_deviation < 0.08,
        "{removal:?}"
    );
    // The fan's layers summed to the outline's area, so the volume is unchanged.
    assert!(rel(out.signed_volume(), m.signed_volume()) < 1e-6);
}

/// A UV sphere (radius 20, about 2 mm edges) with one equator vertex pushed along the equator
/// past its neighbour: its fan turns over and crosses the neighbour's triangles.
fn sphere_with_fold() -> (Mesh, u32) {
    let mut m = primitives::uv_sphere(Vec3::ZERO, 20.0, 64, 32);
    // The vertex closest to (20, 0, 0) and the one closest to its neighbour along +y.
    let closest = |m: &Mesh, q: Vec3| {
        (0..m.vertex_count() as u32)
            .min_by(|&a, &b| {
                let (da, db) = (
                    m.positions[a as usize].distance(q),
                    m.positions[b as usize].distance(q),
                );
                da.total_cmp(&db)
            })
            .unwrap()
    };
    let v = closest(&m, Vec3::new(20.0, 0.0, 0.0));
    let p = m.positions[v as usize];
    let step = std::f32::consts::TAU / 64.0;
    let target = Vec3::new(20.0 * (1.5 * step).cos(), 20.0 * (1.5 * step).sin(), p.z);
    m.positions[v as usize] = target;
    (m, v)
}

#[test]
fn fold_of_a_curved_surface_is_cut_out_and_refilled_within_the_limit() {
    let (m, _) = sphere_with_fold();
    assert!(closed_and_consistent(&m));
    let pairs_in = self_intersections(&m).len();
    assert!(pairs_in > 0, "the fixture must self-intersect");
    let err = repair(&m, &off(), &NoProgress).unwrap_err();
    assert!(matches!(err, RepairError::SelfIntersecting { .. }), "{err}");

    let params = RepairParams {
        max_self_intersection_deviation: 1.0,
        ..RepairParams::default()
    };
    let (out, r) = repair(&m, &params, &NoProgress).unwrap();
    let removal = r
        .self_intersections_removed
        .clone()
        .expect("removal reported");
    assert!(removal.triangles_removed > 0, "{removal:?}");
    assert!(
        removal.max_deviation > 0.0 && removal.max_deviation <= 1.0,
        "{removal:?}"
    );
    assert!(self_intersections(&out).is_empty());
    assert!(closed_and_consistent(&out));
    assert_eq!(degenerate_count(&out), 0);
    assert!(all_vertices_referenced(&out));
    // Every output vertex lies within the reported deviation of the folded input surface (a
    // brute-force check on the vertices: the sphere's vertices or the fold's).
    let far = out
        .positions
        .iter()
        .map(|p| (p.length() - 20.0).abs())
        .fold(0.0f32, f32::max);
    assert!(far < 1.0, "a vertex {far} mm off the sphere");
    assert!(rel(out.signed_volume(), m.signed_volume()) < 1e-2);
}

#[test]
fn a_fix_beyond_the_deviation_limit_is_refused_or_left_in_place() {
    let (m, _) = sphere_with_fold();
    let params = RepairParams {
        max_self_intersection_deviation: 1e-4,
        ..RepairParams::default()
    };
    let err = repair(&m, &params, &NoProgress).unwrap_err();
    match &err {
        RepairError::SelfIntersectionFixTooLarge {
            deviation, limit, ..
        } => assert!(deviation > limit, "{err}"),
        e => panic!("unexpected {e}"),
    }
    assert!(
        err.to_string().contains("max_self_intersection_deviation"),
        "{err}"
    );
    // Let through: the surface is left exactly as it was, the pairs counted, the reason kept.
    let params = RepairParams {
        refuse_self_intersections: false,
        ..params
    };
    let (out, r) = repair(&m, &params, &NoProgress).unwrap();
    assert!(out == m, "changed");
    assert!(r.self_intersecting_pairs.unwrap() > 0);
    assert!(r.self_intersections_removed.is_none());
    assert!(
        r.self_intersections_kept_because
            .as_deref()
            .is_some_and(|s| s.contains("would change the shape")),
        "{r:?}"
    );
}

#[test]
fn clean_input_is_not_touched_by_the_removal() {
    let m = primitives::uv_sphere(Vec3::ZERO, 20.0, 64, 32);
    let (out, r) = repair(&m, &RepairParams::default(), &NoProgress).unwrap();
    assert!(out == m);
    assert!(r.self_intersections_removed.is_none());
    assert_eq!(r.self_intersecting_pairs, Some(0));
}

/// Edges whose two triangles are turned back onto each other (unit normals' dot < −0.9, the
/// remesher's `folded_edges` rule): what is left of a folded fan.
fn folded_edges(m: &Mesh) -> usize {
    let n: Vec<_> = (0..m.triangle_count())
        .map(|t| m.triangle_normal_f64(t).normalize_or_zero())
        .collect();
    let mut at: std::collections::HashMap<(u32, u32), Vec<usize>> = Default::default();
    for (t, tri) in m.triangles.iter().enumerate() {
        for k in 0..3 {
            let (a, b) = (tri[k], tri[(k + 1) % 3]);
            at.entry((a.min(b), a.max(b))).or_default().push(t);
        }
    }
    at.values()
        .filter(|ts| ts.len() == 2 && n[ts[0]].dot(n[ts[1]]) < -0.9)
        .count()
}

/// audit21 F14/F15: the vase tilted a few degrees kept its folded top fan (the fan was replaced
/// only when it was *exactly* coplanar), so the later remesh crossed itself at the rim, and some
/// turns were refused with a 10x larger change of shape. The folded prism, turned, must repair
/// as it does upright: the whole top re-triangulated (the same triangles removed), no fold left,
/// every vertex on the bottom or the top plane up to the rounding, the same small deviation.
#[test]
fn folded_fan_on_a_turned_flat_face_is_retriangulated_as_upright() {
    let upright = prism_with_folded_top(5.0);
    let (_, r0) = repair(&upright, &RepairParams::default(), &NoProgress).unwrap();
    let r0 = r0.self_intersections_removed.expect("removal reported");
    for (rx, ry) in [(5.0, 0.0), (33.0, 0.0), (17.0, 33.0), (0.3, 0.0)] {
        let m = turned(&upright, rx, ry);
        assert!(closed_and_consistent(&m));
        assert!(folded_edges(&m) > 0, "the fixture must have a fold");
        let (out, r) = repair(&m, &RepairParams::default(), &NoProgress)
            .unwrap_or_else(|e| panic!("turned {rx}/{ry}: {e}"));
        let removal = r
            .self_intersections_removed
            .clone()
            .unwrap_or_else(|| panic!("turned {rx}/{ry}: no removal, {r:?}"));
        assert_eq!(
            removal.triangles_removed, r0.triangles_removed,
            "turned {rx}/{ry}: {removal:?}, upright {r0:?}"
        );
        assert_eq!(folded_edges(&out), 0, "turned {rx}/{ry}");
        assert!(self_intersections(&out).is_empty());
        assert!(closed_and_consistent(&out));
        assert!(
            (removal.max_deviation - r0.max_deviation).abs() < 1e-3,
            "turned {rx}/{ry}: {removal:?}, upright {r0:?}"
        );
        // On the turned bottom or top plane, up to the f32 rounding of the turn.
        let bottom = turned(&Mesh::new(vec![Vec3::ZERO, Vec3::Z], vec![]), rx, ry).positions;
        let normal = (bottom[1] - bottom[0]).as_dvec3();
        let off = out
            .positions
            .iter()
            .map(|p| {
                let h = p.as_dvec3().dot(normal);
                h.abs().min((h - 5.0).abs())
            })
            .fold(0.0, f64::max);
        assert!(
            off < 1e-5,
            "turned {rx}/{ry}: a vertex {off} mm off the planes"
        );
    }
}

/// A tube (outer radius 10, inner 5, height `h`, 24 sides) whose top annulus is a strip, but
/// one quad of it is a fan from a point 0.05 mm outside its outer edge: the fan's triangle on
/// that edge turns over onto its two neighbours in the plane (a sliver, smaller angle than
/// they). The top is a flat patch that is not a disk (an annulus), so it is not re-triangulated
/// as a whole, and the fold crosses nothing else.
fn tube_with_folded_top(h: f32) -> Mesh {
    tube_with_fans(h, 0.05, None)
}

/// The tube of [`tube_with_folded_top`] with the top fan's point `top_out` mm outside the rim,
/// and, with `bottom = Some((into, up))`, one quad of the bottom annulus a fan from a point
/// `into` mm inside the bore and `up` mm above the bottom: its triangles from the outer ring
/// cross the bore's wall (intersecting pairs, whichever way the tube is turned).
fn tube_with_fans(h: f32, top_out: f32, bottom: Option<(f32, f32)>) -> Mesh {
    let n = 24u32;
    let ring = |r: f32| -> Vec<Vec3> {
        (0..n)
            .map(|i| {
                let a = i as f32 * std::f32::consts::TAU / n as f32;
                Vec3::new(r * a.cos(), r * a.sin(), 0.0)
            })
            .collect()
    };
    let (outer, inner) = (ring(10.0), ring(5.0));
    // Bottom outer 0..n, top outer n..2n, bottom inner 2n..3n, top inner 3n..4n, the top fan's
    // point 4n, the bottom fan's 4n + 1.
    let mut positions = outer.clone();
    positions.extend(outer.iter().map(|p| *p + Vec3::Z * h));
    positions.extend(inner.iter().copied());
    positions.extend(inner.iter().map(|p| *p + Vec3::Z * h));
    let mid = (outer[2] + outer[3]) * 0.5;
    positions.push(mid + mid.normalize() * top_out + Vec3::Z * h);
    let (bk, (into, up)) = (12, bottom.unwrap_or((0.0, 0.0)));
    let bmid = (inner[bk as usize] + inner[bk as usize + 1]) * 0.5;
    positions.push(bmid - bmid.normalize() * into + Vec3::Z * up);
    let o = |k: u32| k % n;
    let to = |k: u32| n + k % n;
    let bi = |k: u32| 2 * n + k % n;
    let ti = |k: u32| 3 * n + k % n;
    let (p, q) = (4 * n, 4 * n + 1);
    let mut tris = Vec::new();
    for k in 0..n {
        let j = k + 1;
        tris.push([o(k), o(j), to(j)]);
        tris.push([o(k), to(j), to(k)]);
        tris.push([bi(k), ti(j), bi(j)]);
        tris.push([bi(k), ti(k), ti(j)]);
        if k == bk && bottom.is_some() {
            for (a, b) in [(o(k), bi(k)), (bi(k), bi(j)), (bi(j), o(j)), (o(j), o(k))] {
                tris.push([a, b, q]);
            }
        } else {
            tris.push([o(k), bi(j), o(j)]);
            tris.push([o(k), bi(k), bi(j)]);
        }
        if k == 2 {
            for (a, b) in [
                (to(k), to(j)),
                (to(j), ti(j)),
                (ti(j), ti(k)),
                (ti(k), to(k)),
            ] {
                tris.push([a, b, p]);
            }
        } else {
            tris.push([to(k), to(j), ti(j)]);
            tris.push([to(k), ti(j), ti(k)]);
        }
    }
    if bottom.is_none() {
        positions.pop(); // no bottom fan: its point would be unreferenced
    }
    Mesh::new(positions, tris)
}

/// Review of session 24: a removed fold must be checked again. On a turned part the exact test
/// does not see the fold, and the annulus is not re-triangulated as one flat disk, so the
/// removal deleted the fold's sliver, filled the three-edge hole with the same triangle, found
/// no pair and reported the fold removed, still there (the old code fails this at 5°); and the
/// fold's triangles alone left a loop overlapping itself in the plane, whose fill was refused
/// (a ring within the flat patch fixes that). Turned or not, the repaired tube must be as
/// upright: the same triangles removed, the same small change of shape, no fold or crossing.
#[test]
fn a_fold_on_a_turned_flat_annulus_is_not_left_behind() {
    let upright = tube_with_folded_top(5.0);
    assert!(closed_and_consistent(&upright));
    assert!(folded_edges(&upright) > 0, "the fixture must have a fold");
    assert!(
        !self_intersections(&upright).is_empty(),
        "upright the fold is a pair"
    );
    let (_, r0) = repair(&upright, &RepairParams::default(), &NoProgress).unwrap();
    let r0 = r0.self_intersections_removed.expect("upright: a removal");
    for (rx, ry) in [(0.0, 0.0), (5.0, 0.0), (33.0, 0.0), (17.0, 33.0)] {
        let m = turned(&upright, rx, ry);
        let (out, r) = repair(&m, &RepairParams::default(), &NoProgress)
            .unwrap_or_else(|e| panic!("turned {rx}/{ry}: {e}"));
        let removal = r
            .self_intersections_removed
            .clone()
            .unwrap_or_else(|| panic!("turned {rx}/{ry}: no removal, {r:?}"));
        assert_eq!(folded_edges(&out), 0, "turned {rx}/{ry}: {r:?}");
        assert!(self_intersections(&out).is_empty(), "turned {rx}/{ry}");
        assert!(closed_and_consistent(&out), "turned {rx}/{ry}");
        assert_eq!(
            removal.triangles_removed, r0.triangles_removed,
            "turned {rx}/{ry}: {removal:?}, upright {r0:?}"
        );
        assert!(
            (removal.max_deviation - r0.max_deviation).abs() < 1e-3 && r0.max_deviation < 0.06,
            "turned {rx}/{ry}: {removal:?}, upright {r0:?}"
        );
    }
}

/// Review of session 24: pairs and folds are removed together, and where the folds' part cannot
/// be re-filled within the limit, the pairs alone must still be removed (before, the pairs were
/// refused with them). The tube turned 5°: a fan on the bottom crosses the bore's wall (pairs;
/// their removal re-fills a wall triangle too, about 0.3 mm, so the limit here is 0.6 mm), the
/// top's folded fan reaches 2 mm past the rim (a fold the exact test does not see; removing it
/// would move the surface by about 2 mm).
#[test]
fn pairs_are_removed_even_where_a_fold_beside_them_cannot_be() {
    let upright = tube_with_fans(5.0, 2.0, Some((0.05, 0.05)));
    let params = RepairParams {
        max_self_intersection_deviation: 0.6,
        ..RepairParams::default()
    };
    assert!(closed_and_consistent(&upright));
    let m = turned(&upright, 5.0, 0.0);
    let pairs_in = self_intersections(&m).len();
    assert!(pairs_in > 0, "the bottom fan must cross the wall");
    assert!(folded_edges(&m) > 0, "the top fan must be folded");
    let (out, r) = repair(&m, &params, &NoProgress).unwrap_or_else(|e| panic!("refused: {e}"));
    let removal = r.self_intersections_removed.clone().expect("a removal");
    assert_eq!(removal.pairs_in, pairs_in);
    assert_eq!(removal.folds_in, 0, "{r:?}");
    assert!(removal.max_deviation < 0.6, "{removal:?}");
    assert!(self_intersections(&out).is_empty());
    assert!(closed_and_consistent(&out));
    assert!(folded_edges(&out) > 0, "the fold is left");
    assert!(
        r.warnings.iter().any(|w| w.contains("are left")),
        "{:?}",
        r.warnings
    );
}

//! The print-ready guard on procedural hard cases: an L-bracket's inside corner, a 0.8 mm wall,
//! a 1 mm slot. Without the guard a texture at a depth comparable to the feature folds the
//! surface (asserted); with it the output passes `check` (independent exact predicates).

use std::collections::HashMap;

use solidtex_mesh::intersect::self_intersections;
use solidtex_mesh::triangle::closest_point_on_triangle;
use solidtex_mesh::{CheckParams, Mesh, Vec3, check, primitives};

use crate::common::{PATTERNS, params, run};

/// The boundary of a union of grid cells (see [`primitives::voxel_boundary`]).
fn voxels(dims: [u32; 3], h: f32, filled: impl Fn(i32, i32, i32) -> bool) -> Mesh {
    primitives::voxel_boundary(dims, h, filled)
}

/// An L-bracket: 10 × 10 mm outline, 3 mm arms, 4 mm tall, 0.5 mm cells; inside corner at
/// (3, 3) along z.
fn l_bracket() -> Mesh {
    voxels([20, 20, 8], 0.5, |i, j, _| i < 6 || j < 6)
}

/// A 0.8 mm wall standing on the bed: 8 × 0.8 × 6 mm, 0.4 mm cells.
fn thin_wall() -> Mesh {
    voxels([20, 2, 15], 0.4, |_, _, _| true)
}

/// A 6 × 4 × 5 mm block with a 1 mm slot (x from 2.5 to 3.5, z above 1.5) through y.
fn slotted_block() -> Mesh {
    voxels([12, 8, 10], 0.5, |i, _, k| !((5..7).contains(&i) && k >= 3))
}

fn with_guard(pattern: &str, on: bool) -> solidtex_texture::TextureParams {
    params(pattern, &format!(r#""guard": {{"enabled": {on}}}"#))
}

/// Directions smoothed over only 0.5 mm: the inside corner's normals converge within reach of
/// the 1.2 mm dots, so raised features on both sides run into each other.
fn l_params(pattern: &str, on: bool) -> solidtex_texture::TextureParams {
    params(
        pattern,
        &format!(r#""guard": {{"enabled": {on}}}, "direction_smoothing": {{"radius": 0.5}}"#),
    )
}

/// Unguarded: intersecting; guarded: print-ready, zero pairs after, report consistent.
fn assert_guard_fixes(
    name: &str,
    mesh: &Mesh,
    pattern: &str,
    make: fn(&str, bool) -> solidtex_texture::TextureParams,
) -> solidtex_texture::TextureReport {
    assert!(
        check(mesh, &CheckParams::default()).print_ready,
        "{name}: test mesh not print-ready"
    );
    let (bare, _) = run(mesh, &make(pattern, false));
    let before = self_intersections(&bare).len();
    assert!(
        before > 0,
        "{name}: the unguarded texture should self-intersect"
    );
    let (out, rep) = run(mesh, &make(pattern, true));
    let c = check(&out, &CheckParams::default());
    assert!(c.print_ready, "{name}: {:?} {:?}", c.reasons, rep.guard);
    let g = &rep.guard;
    assert!(g.enabled && g.vertices_attenuated > 0, "{name}: {g:?}");
    assert_eq!(g.intersecting_pairs_after, 0, "{name}");
    assert_eq!(g.input_intersecting_pairs, 0, "{name}");
    assert!(
        g.max_attenuation > 0.0 && g.max_attenuation <= 1.0,
        "{name}: {g:?}"
    );
    rep
}

#[test]
fn l_bracket_inside_corner() {
    let dots = r#"{"kind": "dots", "diameter": 2.0, "height": 1.2, "spacing": 2.0}"#;
    let rep = assert_guard_fixes("l-bracket dots", &l_bracket(), dots, l_params);
    assert!(rep.guard.rounds > 0, "{:?}", rep.guard);
}

#[test]
fn thin_wall_keeps_min_wall() {
    // Dimples 0.6 mm deep on both faces of a 0.8 mm wall cut through it.
    let dimples = r#"{"kind": "dimples", "diameter": 2.0, "depth": 0.6, "spacing": 2.0}"#;
    let mesh = thin_wall();
    let p = params(dimples, r#""guard": {"min_wall": 0.4}"#);
    let (bare, _) = run(&mesh, &with_guard(dimples, false));
    assert!(!self_intersections(&bare).is_empty());
    let (out, rep) = run(&mesh, &p);
    let c = check(&out, &CheckParams::default());
    assert!(c.print_ready, "{:?} {:?}", c.reasons, rep.guard);
    assert!(rep.guard.wall_limited_vertices > 0);
    // Independent wall measure: away from the rims (where directions tilt, 2·max|f| = 1.2 mm),
    // the vertices of the two big faces (y = 0 and y = 0.8) at the same (x, z) stay at least
    // min_wall apart in y (up to f32 rounding).
    let mut front = HashMap::new();
    for (v, p) in mesh.positions.iter().enumerate() {
        if p.y == 0.0 && p.x > 1.5 && p.x < 6.5 && p.z > 1.5 && p.z < 4.5 {
            front.insert(
                ((p.x * 10.0).round() as i32, (p.z * 10.0).round() as i32),
                v,
            );
        }
    }
    let mut pairs = 0;
    for (v, p) in mesh.positions.iter().enumerate() {
        let key = ((p.x * 10.0).round() as i32, (p.z * 10.0).round() as i32);
        if let Some(&u) = front.get(&key).filter(|_| (p.y - 0.8).abs() < 1e-6) {
            let gap = out.positions[v].y - out.positions[u].y;
            assert!(gap >= 0.4 - 1e-4, "wall {gap} at {p}");
            pairs += 1;
        }
    }
    assert!(pairs > 50, "{pairs}");
    // The report's estimate measures along tilted rays near the rims: same bound, looser slack.
    let w = rep.guard.min_wall_after.expect("rays found the wall");
    assert!(w >= 0.4 - 2e-3, "{w}");
    // Where: an output vertex of one big face whose distance to the displaced other big face
    // is at most the reported thickness (its ray met that face after `w`).
    let at = Vec3::from(rep.guard.min_wall_after_at.expect("with its place"));
    let v = out
        .positions
        .iter()
        .position(|&p| p == at)
        .expect("an output vertex");
    let other_y = if mesh.positions[v].y == 0.0 { 0.8 } else { 0.0 };
    assert!(mesh.positions[v].y == 0.8 - other_y, "not on a big face");
    let to_other_face = mesh
        .triangles
        .iter()
        .filter(|t| t.iter().all(|&i| mesh.positions[i as usize].y == other_y))
        .map(|t| {
            let [a, b, c] = t.map(|i| out.positions[i as usize].as_dvec3());
            let (q, _) = closest_point_on_triangle(at.as_dvec3(), a, b, c);
            q.distance(at.as_dvec3())
        })
        .fold(f64::INFINITY, f64::min);
    assert!(
        to_other_face <= w as f64 + 1e-4,
        "{to_other_face} > {w} at {at}"
    );
}

#[test]
fn slot_keeps_a_gap() {
    // Dots 0.8 mm high on both walls of a 1 mm slot meet in the middle.
    let dots = r#"{"kind": "dots", "diameter": 2.0, "height": 0.8, "spacing": 2.0}"#;
    let rep = assert_guard_fixes("slot dots", &slotted_block(), dots, with_guard);
    assert!(rep.guard.gap_limited_vertices > 0, "{:?}", rep.guard);
}

#[test]
fn every_pattern_on_the_l_bracket_is_print_ready_with_the_guard() {
    let mesh = l_bracket();
    for (name, json) in PATTERNS {
        for p in [with_guard(json, true), l_params(json, true)] {
            let (out, rep) = run(&mesh, &p);
            let c = check(&out, &CheckParams::default());
            assert!(c.print_ready, "{name}: {:?} {:?}", c.reasons, rep.guard);
        }
    }
}

#[test]
fn guard_only_lowers_weights_near_the_conflict() {
    let dots = r#"{"kind": "dots", "diameter": 2.0, "height": 1.2, "spacing": 2.0}"#;
    let mesh = l_bracket();
    let (bare, _) = run(&mesh, &l_params(dots, false));
    let (out, rep) = run(&mesh, &l_params(dots, true));
    let corner = |p: Vec3| Vec3::new(p.x - 3.0, p.y - 3.0, 0.0).length();
    let reach = 1.2 * 2.0 + rep.guard.falloff + 1.0; // directions, kernel, slack
    let mut changed = 0;
    for v in 0..mesh.positions.len() {
        let p = mesh.positions[v];
        let (a, b) = (bare.positions[v] - p, out.positions[v] - p);
        if corner(p) > reach && p.z > 1.5 {
            assert_eq!(
                bare.positions[v], out.positions[v],
                "vertex {v} at {p} moved"
            );
        }
        // Same direction and height, only a smaller factor: b = s·a with s ∈ [0, 1].
        if a != b {
            changed += 1;
            let s = b.dot(a) / a.length_squared();
            assert!((-1e-5..=1.0 + 1e-5).contains(&s), "{s}");
            assert!((b - a * s).length() < 1e-4, "{a} {b}");
        }
    }
    assert!(changed > 0 && changed <= rep.guard.vertices_attenuated);
}

/// Where the guard finds nothing to resolve, the output is the unguarded one bit for bit. On
/// the 10 mm cube at 0.2 mm that is `dots`, `dimples`, `noise` and `knurl`. The others leave
/// knife-edge fins along some of the cube's edges, which the fold rule opens: `scales` 1 / 0.5
/// mm raises edge vertices into fins whose faces are 20° apart, pointing diagonally out of the
/// edge (found by hand: faces (−0.12, 0.79, −0.60) and (−0.12, −0.60, 0.79) at y = z = 10,
/// 11 edges), and `wood`, `marble` and `cells` leave 4–7 such edges each (counted by the
/// guard's report, session 14).
#[test]
fn no_conflict_means_bit_identical() {
    let cube = primitives::box_mesh(Vec3::ZERO, Vec3::splat(10.0), 50);
    let mut quiet = Vec::new();
    for (name, json) in PATTERNS {
        let (bare, _) = run(&cube, &with_guard(json, false));
        let (out, rep) = run(&cube, &with_guard(json, true));
        let g = &rep.guard;
        let conflicts = g.intersecting_pairs_before
            + g.folded_edges_before
            + g.wall_limited_vertices
            + g.gap_limited_vertices;
        if conflicts == 0 {
            assert_eq!(g.vertices_attenuated, 0, "{name}: {g:?}");
            assert!(bare.positions == out.positions, "{name}");
            quiet.push(name);
        } else {
            // Only folds here: no pair, no wall or gap, and none left.
            assert!(
                g.vertices_attenuated > 0 && g.folded_edges_after == 0,
                "{name}: {g:?}"
            );
            assert_eq!(conflicts, g.folded_edges_before, "{name}: {g:?}");
        }
    }
    assert_eq!(quiet, ["dots", "dimples", "noise", "knurl"]);
}

#[test]
fn guard_repairs_plain_normal_folds_at_convex_edges() {
    // Plain vertex normals fold every cube edge under 0.5 mm scales (see print_ready.rs); the
    // guard flattens the texture there instead.
    let cube = primitives::box_mesh(Vec3::ZERO, Vec3::splat(6.0), 30); // 0.2 mm
    let scales = PATTERNS[0].1;
    let plain = r#""direction_smoothing": {"radius": 0}"#;
    let (bare, _) = run(
        &cube,
        &params(
            scales,
            &format!(r#"{plain}, "guard": {{"enabled": false}}"#),
        ),
    );
    assert!(!self_intersections(&bare).is_empty());
    let (out, rep) = run(&cube, &params(scales, plain));
    let c = check(&out, &CheckParams::default());
    assert!(c.print_ready, "{:?} {:?}", c.reasons, rep.guard);
    assert!(rep.guard.intersecting_pairs_before > 0 && rep.guard.intersecting_pairs_after == 0);
    // Face centres, farther than the falloff plus the texture height from any edge, untouched.
    let far = (0..cube.positions.len())
        .filter(|&v| {
            let p = cube.positions[v];
            let m = p.min_element().min((Vec3::splat(6.0) - p).min_element());
            let second = {
                let mut d = [p.x, p.y, p.z, 6.0 - p.x, 6.0 - p.y, 6.0 - p.z];
                d.sort_by(f32::total_cmp);
                d[1]
            };
            m == 0.0 && second > 1.0 + rep.guard.falloff + 0.5
        })
        .collect::<Vec<_>>();
    assert!(!far.is_empty());
    assert!(far.iter().all(|&v| out.positions[v] == bare.positions[v]));
}

/// The guard with and without the flat-patch certificate: same output bit for bit, same report
/// except the work counters.
fn assert_certificate_neutral(name: &str, mesh: &Mesh, p: &solidtex_texture::TextureParams) {
    let mut exact = p.clone();
    exact.guard.certificate = false;
    let (a, ra) = run(mesh, p);
    let (b, rb) = run(mesh, &exact);
    assert!(a.positions == b.positions, "{name}: outputs differ");
    let (mut ga, mut gb) = (ra.guard.clone(), rb.guard.clone());
    assert!(ga.rays_cast <= gb.rays_cast, "{name}");
    assert!(ga.triangles_scanned <= gb.triangles_scanned, "{name}");
    assert_eq!(gb.triangles_scanned, mesh.triangles.len(), "{name}");
    (
        ga.rays_cast,
        gb.rays_cast,
        ga.triangles_scanned,
        gb.triangles_scanned,
    ) = (0, 0, 0, 0);
    assert_eq!(ga, gb, "{name}");
}

#[test]
fn certificate_changes_nothing_on_the_hard_cases() {
    let dots = r#"{"kind": "dots", "diameter": 2.0, "height": 1.2, "spacing": 2.0}"#;
    assert_certificate_neutral("l-bracket dots", &l_bracket(), &l_params(dots, true));
    let slot_dots = r#"{"kind": "dots", "diameter": 2.0, "height": 0.8, "spacing": 2.0}"#;
    assert_certificate_neutral("slot", &slotted_block(), &with_guard(slot_dots, true));
    let dimples = r#"{"kind": "dimples", "diameter": 2.0, "depth": 0.6, "spacing": 2.0}"#;
    let wall = params(dimples, r#""guard": {"min_wall": 0.4}"#);
    assert_certificate_neutral("thin wall", &thin_wall(), &wall);
    let cube = primitives::box_mesh(Vec3::ZERO, Vec3::splat(6.0), 30);
    let plain = params(PATTERNS[0].1, r#""direction_smoothing": {"radius": 0}"#);
    assert_certificate_neutral("plain-normal cube", &cube, &plain);
    for (name, json) in PATTERNS {
        assert_certificate_neutral(name, &l_bracket(), &with_guard(json, true));
    }
}

#[test]
fn certificate_skips_the_flat_interior_of_a_box() {
    // 20 mm cube, 0.4 mm cells: only the bands along the 12 edges need rays and pair tests.
    let cube = primitives::box_mesh(Vec3::ZERO, Vec3::splat(20.0), 50);
    for (name, json) in PATTERNS {
        let p = with_guard(json, true);
        assert_certificate_neutral(name, &cube, &p);
        let (_, rep) = run(&cube, &p);
        let g = &rep.guard;
        assert_eq!(g.intersecting_pairs_before, 0, "{name}");
        assert!(
            g.triangles_scanned * 2 < cube.triangles.len(),
            "{name}: {} of {} scanned",
            g.triangles_scanned,
            cube.triangles.len()
        );
        assert!(g.rays_cast * 2 < rep.displaced_vertices, "{name}: {g:?}");
    }
}

/// Thin fins close together (the honeycomb vase's failure mode, F5): 0.4 mm fins 0.4 mm apart
/// on a base plate, 0.4 mm cells. A 0.6 mm deep texture pushes each fin through itself and into
/// its neighbours; the guard must leave no intersecting pair (independent exact count).
#[test]
fn thin_fins_close_together_end_with_zero_pairs() {
    let fins = voxels([12, 10, 12], 0.4, |i, _, k| k < 2 || i % 2 == 1);
    assert!(check(&fins, &CheckParams::default()).print_ready);
    for (name, json) in [
        (
            "dots",
            r#"{"kind": "dots", "diameter": 1.2, "height": 0.6, "spacing": 1.2}"#,
        ),
        (
            "dimples",
            r#"{"kind": "dimples", "diameter": 1.2, "depth": 0.6, "spacing": 1.2}"#,
        ),
        (
            "noise",
            r#"{"kind": "noise", "amplitude": 0.6, "feature_size": 1.0, "seed": 4}"#,
        ),
    ] {
        let (bare, _) = run(&fins, &with_guard(json, false));
        assert!(
            !self_intersections(&bare).is_empty(),
            "{name}: no conflict to resolve"
        );
        // Few halving rounds: the zero rounds must finish the job on their own.
        for rounds in [0, 8] {
            let p = params(json, &format!(r#""guard": {{"max_rounds": {rounds}}}"#));
            let (out, rep) = run(&fins, &p);
            let pairs = self_intersections(&out);
            assert!(
                pairs.is_empty(),
                "{name} {rounds}: {} pairs {:?}",
                pairs.len(),
                rep.guard
            );
            assert_eq!(rep.guard.intersecting_pairs_after, 0, "{name} {rounds}");
            assert_eq!(rep.guard.input_intersecting_pairs, 0, "{name} {rounds}");
        }
    }
}

/// Two 10 mm blocks of 0.4 mm cells interpenetrating (two shells whose walls cross, like the
/// vase's own intersections, F4); block b is tilted by 3° so its bottom crosses a's top at a
/// shallow angle, where a small displacement moves the crossing far (the vase's thin walls). The
/// texture cannot remove those pairs, so the guard must report them as the input's
/// (`input_intersecting_pairs`), add none (every pair of the output also intersects on the
/// input, by the independent exact count), leave `intersecting_pairs_after` at 0, and keep
/// texturing away from the crossing.
#[test]
fn input_self_intersections_are_reported_not_blamed_on_the_texture() {
    let a = voxels([25, 25, 25], 0.4, |_, _, _| true);
    let (sin, cos) = 3f32.to_radians().sin_cos();
    let shift = Vec3::new(2.1, 0.3, 9.95);
    let b = Mesh::new(
        a.positions
            .iter()
            .map(|p| Vec3::new(p.x, p.y * cos - p.z * sin, p.y * sin + p.z * cos) + shift)
            .collect(),
        a.triangles.clone(),
    );
    let mut mesh = a.clone();
    let base = mesh.positions.len() as u32;
    mesh.positions.extend(&b.positions);
    mesh.triangles
        .extend(b.triangles.iter().map(|t| t.map(|v| v + base)));
    let input: std::collections::HashSet<[u32; 2]> =
        self_intersections(&mesh).into_iter().collect();
    assert!(!input.is_empty());
    for (name, json) in PATTERNS {
        let p = with_guard(json, true);
        let (out, rep) = run(&mesh, &p);
        let g = &rep.guard;
        let pairs = self_intersections(&out);
        let new: Vec<_> = pairs.iter().filter(|p| !input.contains(*p)).collect();
        assert!(new.is_empty(), "{name}: {} new pairs {g:?}", new.len());
        assert_eq!(g.intersecting_pairs_after, 0, "{name}: {g:?}");
        assert!(
            g.input_intersecting_pairs > 0 && g.input_intersecting_pairs <= pairs.len(),
            "{name}: {} of {} {g:?}",
            g.input_intersecting_pairs,
            pairs.len()
        );
        let said = format!(
            "already has at least {} self-intersecting triangle pairs",
            g.input_intersecting_pairs
        );
        assert!(
            rep.warnings.iter().any(|w| w.contains(&said)),
            "{name}: {:?}",
            rep.warnings
        );
        // The input's own pairs are not counted as resolved (audit14 B1).
        let resolved = format!(
            "{} intersecting triangle pairs and",
            g.intersecting_pairs_before - g.input_intersecting_pairs
        );
        assert!(
            g.vertices_attenuated == 0 || rep.warnings.iter().any(|w| w.contains(&resolved)),
            "{name}: {resolved} {:?}",
            rep.warnings
        );
        // More than 2 mm below block b, block a's result is its guarded texture alone (same
        // bed, so the same masks). Within rounding: where the fold rule opens a fin at one of
        // a's edges (marble), the kernel's radius is 3 mean edges of each mesh, and the two
        // means differ in the last bit (1.3656855 against 1.3656853 mm alone), so a weight
        // does (1e-9 mm here).
        let (alone, _) = run(&a, &p);
        let mut n = 0;
        for v in 0..a.positions.len() {
            if mesh.positions[v].z < 7.5 {
                let (o, l) = (out.positions[v], alone.positions[v]);
                assert!(
                    (o - l).length() <= 1e-6,
                    "{name}: far vertex {v}: {o} against {l} alone"
                );
                n += 1;
            }
        }
        assert!(n > 100, "{n}");
    }
}

/// A cylinder (Ø 8 mm, 4 mm tall) with a small bore (Ø ≈ 1.5 mm) along z, 0.5 mm cells: the
/// bore's walls face each other across 1–1.5 mm.
fn bored_cylinder() -> Mesh {
    voxels([16, 16, 8], 0.5, |i, j, _| {
        let r2 = (i as f32 - 7.5).powi(2) + (j as f32 - 7.5).powi(2);
        r2 <= 7.5 * 7.5 && r2 > 1.5 * 1.5
    })
}

#[test]
fn small_bore_stays_open() {
    // Dots 0.8 mm high on the bore's walls grow into each other across it.
    let dots = r#"{"kind": "dots", "diameter": 1.5, "height": 0.8, "spacing": 1.5}"#;
    let mesh = bored_cylinder();
    let rep = assert_guard_fixes("bore dots", &mesh, dots, with_guard);
    assert!(rep.guard.gap_limited_vertices > 0, "{:?}", rep.guard);
    assert_certificate_neutral("bore", &mesh, &with_guard(dots, true));
}

/// Two open sheets in one plane (z = 0) with a 0.2 mm gap between them, moved along directions
/// tilted 40° towards the gap: both halves slide across it and overlap (coplanar) at the same
/// height. All their triangles share the axis-plane key `z = 0` with a zero lateral gradient,
/// so without the certificate's local premise check (every edge has a second triangle: the
/// sheets' rims are open) the whole plane would be one certified patch, no pair would be
/// tested and the overlap would be let through. With it the rim triangles get no key, the gap
/// is flagged and the guard resolves the overlap: the output must not self-intersect
/// (independent exact count) and must equal the uncertified guard's bit for bit.
#[test]
fn open_sheets_are_not_certified_as_one_patch() {
    use solidtex_mesh::NoProgress;
    use solidtex_texture::guard::{GuardParams, guard};
    use solidtex_texture::{Field, apply};
    let n = 20u32;
    let h = 0.2f32;
    let mut mesh = Mesh::default();
    for x0 in [0.0f32, 4.0 + 0.2] {
        let base = mesh.positions.len() as u32;
        for j in 0..=n {
            for i in 0..=n {
                mesh.positions
                    .push(Vec3::new(x0 + i as f32 * h, j as f32 * h, 0.0));
            }
        }
        let id = |i: u32, j: u32| base + j * (n + 1) + i;
        for j in 0..n {
            for i in 0..n {
                mesh.triangles
                    .push([id(i, j), id(i + 1, j), id(i + 1, j + 1)]);
                mesh.triangles
                    .push([id(i, j), id(i + 1, j + 1), id(i, j + 1)]);
            }
        }
    }
    let (sin, cos) = 40f32.to_radians().sin_cos();
    let field = Field {
        directions: mesh
            .positions
            .iter()
            .map(|p| {
                let towards_gap = if p.x < 4.1 { sin } else { -sin };
                Vec3::new(towards_gap, 0.0, cos)
            })
            .collect(),
        heights: vec![0.5; mesh.positions.len()],
        weights: vec![1.0; mesh.positions.len()],
        bed_z: None,
    };
    let bare = apply(&mesh, &field);
    assert!(
        !self_intersections(&bare).is_empty(),
        "the sheets should overlap"
    );
    let mut outputs = Vec::new();
    for certificate in [true, false] {
        let mut f = field.clone();
        let p = GuardParams {
            certificate,
            ..GuardParams::default()
        };
        let (out, rep) = guard(&mesh, &mut f, &p, 0.5, h, &NoProgress);
        let pairs = self_intersections(&out);
        assert!(
            pairs.is_empty(),
            "certificate {certificate}: {} pairs left, {rep:?}",
            pairs.len()
        );
        assert!(rep.intersecting_pairs_before > 0, "{certificate}: {rep:?}");
        outputs.push(out.positions);
    }
    assert!(outputs[0] == outputs[1], "certificate changed the output");
}

/// A copy of `mesh` with its triangles in a pseudo-random order and each triangle's corners
/// rotated (orientation kept).
fn shuffled_copy(mesh: &Mesh, seed: u64) -> Mesh {
    let mut s = seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1;
    let mut next = || {
        s ^= s << 13;
        s ^= s >> 7;
        s ^= s << 17;
        s
    };
    let mut tris = mesh.triangles.clone();
    for i in (1..tris.len()).rev() {
        let j = (next() % (i as u64 + 1)) as usize;
        tris.swap(i, j);
    }
    for t in &mut tris {
        let r = (next() % 3) as usize;
        t.rotate_left(r);
    }
    Mesh::new(mesh.positions.clone(), tris)
}

/// A copy of `mesh` moved by `d`.
fn translated_copy(mesh: &Mesh, d: Vec3) -> Mesh {
    Mesh::new(
        mesh.positions.iter().map(|p| *p + d).collect(),
        mesh.triangles.clone(),
    )
}

/// The certificate (runs over consecutive triangles) gives the exact path's output whatever the
/// triangle order and far from the origin: every hard case shuffled twice, moved, and both.
#[test]
fn certificate_is_neutral_on_shuffled_and_far_hard_cases() {
    let dots = r#"{"kind": "dots", "diameter": 2.0, "height": 1.2, "spacing": 2.0}"#;
    let slot_dots = r#"{"kind": "dots", "diameter": 2.0, "height": 0.8, "spacing": 2.0}"#;
    let dimples = r#"{"kind": "dimples", "diameter": 2.0, "depth": 0.6, "spacing": 2.0}"#;
    let bore_dots = r#"{"kind": "dots", "diameter": 1.5, "height": 0.8, "spacing": 1.5}"#;
    let fin_dots = r#"{"kind": "dots", "diameter": 1.2, "height": 0.6, "spacing": 1.2}"#;
    let fins = voxels([12, 10, 12], 0.4, |i, _, k| k < 2 || i % 2 == 1);
    let cases: Vec<(&str, Mesh, solidtex_texture::TextureParams)> = vec![
        ("l-bracket dots", l_bracket(), l_params(dots, true)),
        ("slot", slotted_block(), with_guard(slot_dots, true)),
        (
            "thin wall",
            thin_wall(),
            params(dimples, r#""guard": {"min_wall": 0.4}"#),
        ),
        ("bore", bored_cylinder(), with_guard(bore_dots, true)),
        ("fins", fins, with_guard(fin_dots, true)),
    ];
    for (name, mesh, p) in &cases {
        for seed in [1u64, 2] {
            let m = shuffled_copy(mesh, seed);
            assert_certificate_neutral(&format!("{name} shuffled {seed}"), &m, p);
        }
        let far = translated_copy(mesh, Vec3::new(3000.0, -1500.0, 700.0));
        assert_certificate_neutral(&format!("{name} far"), &far, p);
        let far = shuffled_copy(&far, 3);
        assert_certificate_neutral(&format!("{name} far shuffled"), &far, p);
    }
    for (name, json) in PATTERNS {
        let m = shuffled_copy(&l_bracket(), 7);
        assert_certificate_neutral(
            &format!("{name} shuffled l-bracket"),
            &m,
            &with_guard(json, true),
        );
    }
}

/// The guarded output and report (conflicts resolved) do not depend on the thread count.
#[test]
fn guarded_output_is_independent_of_the_thread_count() {
    let dots = r#"{"kind": "dots", "diameter": 2.0, "height": 1.2, "spacing": 2.0}"#;
    let fin_dots = r#"{"kind": "dots", "diameter": 1.2, "height": 0.6, "spacing": 1.2}"#;
    let fins = voxels([12, 10, 12], 0.4, |i, _, k| k < 2 || i % 2 == 1);
    for (name, mesh, p) in [
        ("l", shuffled_copy(&l_bracket(), 4), l_params(dots, true)),
        ("fins", fins, with_guard(fin_dots, true)),
    ] {
        let at = |k: usize| {
            rayon::ThreadPoolBuilder::new()
                .num_threads(k)
                .build()
                .unwrap()
                .install(|| run(&mesh, &p))
        };
        let one = at(1);
        assert!(one.1.guard.intersecting_pairs_before > 0);
        for k in [2, 3, 5] {
            let o = at(k);
            assert!(o.0.positions == one.0.positions, "{name} {k}");
            assert_eq!(o.1, one.1, "{name} {k}");
        }
    }
}

//! The guard's walls on the displaced surface: a wedge, whose two faces meet each other's inward
//! rays at 50°. Each face's ray cap budgets the other side by its displacement, but the other
//! face moves along its own normal, so along this ray it comes 1/cos 50° ≈ 1.56 times as far:
//! the caps alone leave walls far thinner than `min_wall` (0.2 mm here). The re-check on the
//! displaced surface must keep every wall at `min_wall`, measured independently (brute-force ray
//! casts against the displaced triangles), and `min_wall_after` must report that wall. The same
//! on a steeper wedge (67°), whose far side the re-cast rays meet at a grazing angle.

use solidtex_mesh::{CheckParams, Mesh, NoProgress, Vec3, check, primitives};
use solidtex_texture::displacement_field;

use crate::common::{params, run};

/// A 6 × 8 × 6 mm box (0.25 mm cells) tapered in y: `y ← y · (1 − 0.15 x)`, so the face y = 0
/// stays flat and the opposite face tilts to `y = 8 − 1.2 x` (0.8 mm thick at x = 6), at
/// atan(1.2) ≈ 50° to it.
fn wedge() -> Mesh {
    wedge_with(0.15, 6.0)
}

/// The box `x_len × 8 × 6` mm (0.25 mm cells) tapered by `y ← y · (1 − k x)` (the tilted face
/// `y = 8 − 8k·x`).
fn wedge_with(k: f32, x_len: f32) -> Mesh {
    let cells = [(4.0 * x_len) as u32, 32, 24];
    let mut mesh = primitives::box_mesh_cells(Vec3::ZERO, Vec3::new(x_len, 8.0, 6.0), cells);
    for p in &mut mesh.positions {
        p.y *= 1.0 - k * p.x;
    }
    mesh
}

/// First `t > 0` where `origin + t·dir` meets triangle `abc` (Möller–Trumbore in `f64`).
fn ray_triangle(origin: Vec3, dir: Vec3, [a, b, c]: [Vec3; 3]) -> Option<f64> {
    let (o, d) = (origin.as_dvec3(), dir.as_dvec3());
    let (a, b, c) = (a.as_dvec3(), b.as_dvec3(), c.as_dvec3());
    let (e1, e2) = (b - a, c - a);
    let p = d.cross(e2);
    let det = e1.dot(p);
    if det.abs() < 1e-15 {
        return None;
    }
    let s = o - a;
    let u = s.dot(p) / det;
    let q = s.cross(e1);
    let v = d.dot(q) / det;
    let t = e2.dot(q) / det;
    (u >= 0.0 && v >= 0.0 && u + v <= 1.0 && t > 0.0).then_some(t)
}

/// Whether `p` lies on the flat face (`true`) or on the tilted one (`false`).
fn on_face(p: Vec3, flat: bool, slope: f32) -> bool {
    if flat {
        p.y == 0.0
    } else {
        (p.y - (8.0 - slope * p.x)).abs() < 1e-4
    }
}

/// Nearest hit of the ray from vertex `v` of `m` along `dir` on the triangles `tris` of `m`.
fn nearest(m: &Mesh, tris: &[[u32; 3]], v: usize, dir: Vec3) -> f64 {
    tris.iter()
        .filter_map(|t| ray_triangle(m.positions[v], dir, t.map(|u| m.positions[u as usize])))
        .fold(f64::INFINITY, f64::min)
}

/// The walls across the wedge: from each vertex of one face (1 mm from the rims in z and from
/// x = 0) along its inward direction `−n`, the nearest triangle of the other face (told by its
/// undisplaced vertices), on the input and on the output. Returns the smallest margin
/// `wall_out − min(min_wall, wall_in)` with its two walls, the thinnest output wall, and the
/// number of rays.
fn wall_across(
    mesh: &Mesh,
    out: &Mesh,
    directions: &[Vec3],
    min_wall: f64,
    from_flat: bool,
    slope: f32,
) -> ((f64, f64, f64), f64, usize) {
    let other: Vec<[u32; 3]> = mesh
        .triangles
        .iter()
        .filter(|t| {
            t.iter()
                .all(|&u| on_face(mesh.positions[u as usize], !from_flat, slope))
        })
        .copied()
        .collect();
    assert!(!other.is_empty());
    let mut worst = (f64::INFINITY, 0.0, 0.0);
    let mut thinnest = f64::INFINITY;
    let mut rays = 0;
    for (v, p) in mesh.positions.iter().enumerate() {
        if !on_face(*p, from_flat, slope) || p.x < 1.0 || !(1.0..=5.0).contains(&p.z) {
            continue;
        }
        let wall_in = nearest(mesh, &other, v, -directions[v]);
        let wall_out = nearest(out, &other, v, -directions[v]);
        let margin = wall_out - min_wall.min(wall_in);
        if margin < worst.0 {
            worst = (margin, wall_in, wall_out);
        }
        thinnest = thinnest.min(wall_out);
        rays += 1;
    }
    (worst, thinnest, rays)
}

#[test]
fn wedge_keeps_min_wall_on_the_displaced_surface() {
    walls_kept(&wedge(), 1.2);
}

/// review10: the same at 67° (slope 2.4, 3 mm long, 0.8 mm at the thin end). Failed with
/// session 10's exit rule (the hit's undisplaced face pointing along the ray): walls of 0.36 mm
/// from the thin end's edge and 0.70 mm from the flat face at x = 2.5 (input: no wall within
/// reach), where the re-cast ray meets the displaced other side at a grazing angle to its
/// undisplaced normal; the rule now decides the exit on the displaced triangle and the side by
/// the faces around the vertex.
#[test]
fn steep_wedge_keeps_min_wall_on_the_displaced_surface() {
    walls_kept(&wedge_with(0.3, 3.0), 2.4);
}

fn walls_kept(mesh: &Mesh, slope: f32) {
    assert!(check(mesh, &CheckParams::default()).print_ready);
    let cells = r#"{"kind": "cells", "cell_size": 3.0, "depth": 1.0}"#;
    for certificate in [true, false] {
        let p = params(
            cells,
            &format!(r#""guard": {{"certificate": {certificate}}}"#),
        );
        let (out, rep) = run(mesh, &p);
        let c = check(&out, &CheckParams::default());
        assert!(c.print_ready, "{:?} {:?}", c.reasons, rep.guard);
        let min_wall = rep.guard.min_wall as f64;
        let (field, _) = displacement_field(mesh, &p, &NoProgress).unwrap();
        let mut wall = f64::INFINITY;
        for from_flat in [true, false] {
            let ((margin, wall_in, wall_out), thinnest, rays) =
                wall_across(mesh, &out, &field.directions, min_wall, from_flat, slope);
            assert!(rays > 100, "{rays}");
            // At least min_wall, or the input's own wall along the ray where that is thinner.
            assert!(
                margin >= -1e-3,
                "certificate {certificate}, from the flat face {from_flat}: wall {wall_out} \
                 (input {wall_in}) {:?}",
                rep.guard
            );
            wall = wall.min(thinnest);
        }
        // The report measures these rays and more: never thicker than the thinnest of them,
        // and no thinner than min_wall (the wedge's thin end, 0.8 mm, is not thinner).
        let after = rep
            .guard
            .min_wall_after
            .expect("the rays found the wedge's walls") as f64;
        assert!(after <= wall + 1e-4, "{after} vs {wall}");
        assert!(after >= min_wall - 1e-3, "{after} {:?}", rep.guard);
    }
}

/// The thinnest wall of the plate `out` (a displaced `plate`, whose faces y = 0 and y = `thick`
/// are its two sides) along lines parallel to y through `(x, z)`: each consecutive pair of
/// crossings that enters the solid through a triangle of the front face and leaves it through
/// one of the back face (told by the undisplaced corners) is a wall of the plate itself, not a
/// cut across a carved corner. Returns the wall and its line.
fn thinnest_plate_wall(
    plate: &Mesh,
    out: &Mesh,
    thick: f32,
    lines: &[(f32, f32)],
) -> (f64, f32, f32) {
    // 1 front, 2 back, 0 any other face.
    let label: Vec<u8> = plate
        .triangles
        .iter()
        .map(|t| {
            let ys = t.map(|v| plate.positions[v as usize].y);
            if ys.iter().all(|&y| y == 0.0) {
                1
            } else if ys.iter().all(|&y| y == thick) {
                2
            } else {
                0
            }
        })
        .collect();
    let mut thinnest = (f64::INFINITY, 0.0, 0.0);
    for &(x, z) in lines {
        let (px, pz) = (f64::from(x), f64::from(z));
        // (y, entering the solid, label) per crossing.
        let mut hits: Vec<(f64, bool, u8)> = Vec::new();
        for (t, tri) in out.triangles.iter().enumerate() {
            let [a, b, c] = tri.map(|v| out.positions[v as usize].as_dvec3());
            let det = (b.z - c.z) * (a.x - c.x) + (c.x - b.x) * (a.z - c.z);
            if det.abs() < 1e-14 {
                continue;
            }
            let l1 = ((b.z - c.z) * (px - c.x) + (c.x - b.x) * (pz - c.z)) / det;
            let l2 = ((c.z - a.z) * (px - c.x) + (a.x - c.x) * (pz - c.z)) / det;
            let l3 = 1.0 - l1 - l2;
            if l1.min(l2).min(l3) < 0.0 {
                continue;
            }
            let y = l1 * a.y + l2 * b.y + l3 * c.y;
            // Moving along +y, a face whose normal points to −y is entered.
            hits.push((y, (b - a).cross(c - a).y < 0.0, label[t]));
        }
        hits.sort_by(|p, q| p.0.total_cmp(&q.0));
        for w in hits.windows(2) {
            let ((y0, enter, l0), (y1, enter1, l1)) = (w[0], w[1]);
            if enter && l0 == 1 && !enter1 && l1 == 2 && y1 - y0 < thinnest.0 {
                thinnest = (y1 - y0, x, z);
            }
        }
    }
    thinnest
}

/// audit26b F1, **a known limit, not fixed**: near the free edges of a thin plate the smoothed
/// directions tilt towards the edge, the inward rays leave through the end faces (no wall by
/// the exit rule) and both sides are pushed in: a 20 × 1.2 × 15 mm plate remeshed at 0.3 mm
/// with cells 3 / 0.5 kept walls of 0.63 mm within 0.7 mm of its end and top faces (`min_wall`
/// 0.8), which `min_wall_after` did not see. This grid plate (0.3 mm cells) at session 26:
/// 0.6833 mm at x = 9.77, z = 14.67, `min_wall_after` 0.80006. Run with `--ignored` to see it;
/// it passes once the guard measures walls across the solid where the directions turn.
#[test]
#[ignore = "audit26b F1: walls near a thin plate's free edges thinner than min_wall (known limit)"]
fn a_thin_plate_keeps_min_wall_near_its_free_edges() {
    let thick = 1.2;
    let plate = primitives::box_mesh_cells(Vec3::ZERO, Vec3::new(20.0, thick, 15.0), [67, 4, 50]);
    let p = params(r#"{"kind": "cells", "cell_size": 3.0, "depth": 0.5}"#, "");
    let (out, rep) = run(&plate, &p);
    assert!(check(&out, &CheckParams::default()).print_ready);
    let min_wall = f64::from(rep.guard.min_wall);
    let mut lines = Vec::new();
    for i in 0..40 {
        for j in 0..40 {
            let x = [0.05 + 0.04 * i as f32, 19.95 - 0.04 * i as f32][j % 2];
            let z = 0.5 + 14.45 * (j as f32 / 39.0);
            lines.push((x, z));
            lines.push((1.0 + 18.0 * (i as f32 / 39.0), 14.95 - 0.04 * j as f32));
        }
    }
    let (wall, x, z) = thinnest_plate_wall(&plate, &out, thick, &lines);
    assert!(wall.is_finite(), "no wall found");
    assert!(
        wall >= min_wall - 1e-3,
        "a wall of {wall:.4} mm at x = {x}, z = {z} (min_wall {min_wall}; min_wall_after {:?})",
        rep.guard.min_wall_after
    );
}

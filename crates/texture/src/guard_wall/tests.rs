use super::*;
use crate::guard::{GuardParams, Rays, first_foreign_hit, guard_counted};
use crate::guard_cert::{certify, certify_rays};
use solidtex_mesh::{NoProgress, primitives};

/// The truncated wedge `0 ≤ x ≤ 3`, `0 ≤ y ≤ 2`, `1.2·x ≤ z ≤ 4.64` (0.1 mm cells; the
/// bottom face at 50° to the flat top), triangles sorted by face and then by x (runs along
/// y: the tilted face's runs are one cell wide in x, so their boxes stay below the top's
/// rays), and unit vertex normals (the top's interior exactly `+z`).
fn truncated_wedge() -> (Mesh, Vec<Vec3>) {
    let mut mesh = primitives::box_mesh_cells(Vec3::ZERO, Vec3::new(3.0, 2.0, 1.0), [30, 20, 20]);
    for p in &mut mesh.positions {
        let bottom = 1.2 * p.x;
        p.z = if p.z == 1.0 {
            4.64
        } else {
            bottom + (4.64 - bottom) * p.z
        };
    }
    let normal = |t: &[u32; 3]| face_normal(&mesh, *t);
    let order = |t: &[u32; 3]| {
        let n = normal(t);
        let c = t
            .iter()
            .fold(Vec3::ZERO, |s, &u| s + mesh.positions[u as usize])
            / 3.0;
        let face = (n.x.round() + 2.0 * n.y.round() + 4.0 * n.z.round()) as i32;
        (
            face,
            (c.x * 20.0) as i32,
            (c.y * 20.0) as i32,
            (c.z * 20.0) as i32,
        )
    };
    let mut tris = mesh.triangles.clone();
    tris.sort_by_key(order);
    mesh.triangles = tris;
    let mut sum = vec![Vec3::ZERO; mesh.positions.len()];
    for t in &mesh.triangles {
        let n = face_normal(&mesh, *t);
        for &u in t {
            sum[u as usize] += n;
        }
    }
    (mesh, sum.into_iter().map(|s| s.normalize()).collect())
}

/// Nearest hit on `out` of the ray from vertex `v`'s displaced position along `dir`,
/// skipping its own triangles (brute force).
fn wall(out: &Mesh, v: usize, dir: Vec3) -> f32 {
    let bvh = TriangleBvh::build(out);
    let mut t_min = 1e-4;
    while let Some(h) = bvh.ray_cast(out.positions[v], dir, t_min, 10.0) {
        if !out.triangles[h.triangle as usize].contains(&(v as u32)) {
            return h.t;
        }
        t_min = h.t;
    }
    f32::INFINITY
}

/// review10 2c / wall11 "left": an inward ray the certificate skips (its segment's box meets
/// no other key's run on the input: the tilted face lies 1.96 mm below the top at x = 2.2,
/// beyond the ray's 1.8 mm) whose far side comes within `min_wall` only on the displaced
/// surface (the tilted face moves 0.5 mm along its normal, 0.78 mm along the ray: the wall
/// is 0.72 mm). Pass 1b must re-cast it: the output keeps `min_wall` there, and the
/// certified run gives exactly the positions of the uncertified one.
#[test]
fn a_skipped_inward_ray_is_re_cast_on_the_displaced_surface() {
    let (mesh, directions) = truncated_wedge();
    let n = mesh.positions.len();
    let field = Field {
        directions,
        heights: vec![-0.5; n],
        weights: vec![1.0; n],
        bed_z: None,
    };
    // The top's vertices at x = 2.2 away from the caps (y = 2 is 0.8 mm away).
    let probe: Vec<usize> = (0..n)
        .filter(|&v| {
            let p = mesh.positions[v];
            p.z == 4.64 && (p.x - 2.2).abs() < 1e-4 && (0.5..=1.5).contains(&p.y)
        })
        .collect();
    assert!(probe.len() >= 9, "{}", probe.len());
    let down = Vec3::new(0.0, 0.0, -1.0);
    // The case: without the guard the wall there is below min_wall, and the certificate
    // skips these rays.
    let unguarded = crate::stage::apply(&mesh, &field);
    for &v in &probe {
        assert_eq!(field.directions[v], Vec3::Z);
        let w = wall(&unguarded, v, down);
        assert!(w > 0.6 && w < 0.75, "{w}");
    }
    let rays = Rays {
        max_abs: 0.5,
        min_wall: 0.8,
        min_gap: 0.05,
    };
    let cert = certify(&mesh, &field, 1.8, Some(&rays), &NoProgress);
    // Skipped in pass 1, re-checked in pass 1b.
    assert!(probe.iter().all(|&v| !cert.ray_needed[v]));
    assert!(
        probe
            .iter()
            .all(|&v| cert.recheck.binary_search(&(v as u32)).is_ok())
    );
    walls_kept_with_and_without_certificate(&mesh, &field, &probe, down, 0.1);
}

/// Directions: the normalised sum of the normals of the triangles whose centroid is within
/// `radius` of the vertex (smoothed across the creases: axis patches with lateral
/// displacement next to every edge); heights between `lo` and `hi`, varying over ~1 mm.
fn smooth_field(mesh: &Mesh, radius: f32, (lo, hi): (f32, f32), k: f32) -> Field {
    let centroids: Vec<(Vec3, Vec3)> = (0..mesh.triangles.len())
        .map(|t| {
            let [a, b, c] = mesh.corners(t);
            ((a + b + c) / 3.0, (b - a).cross(c - a).normalize())
        })
        .collect();
    let directions = mesh
        .positions
        .iter()
        .map(|p| {
            let s: Vec3 = centroids
                .iter()
                .filter(|(c, _)| c.distance(*p) < radius)
                .map(|(_, n)| *n)
                .sum();
            s.normalize_or_zero()
        })
        .collect();
    let heights = mesh
        .positions
        .iter()
        .map(|p| {
            let s = (k * p.x + 0.3).sin() * (1.3 * k * p.y).cos() * (1.1 * k * p.z + 0.7).sin();
            lo + (hi - lo) * (0.5 + 0.5 * s)
        })
        .collect();
    Field {
        directions,
        heights,
        weights: vec![1.0; mesh.positions.len()],
        bed_z: None,
    }
}

/// review12a: every inward ray the certificate neither casts nor re-checks finds no other
/// side in pass 1b's rule on the certified displacement (full BVH, its own 1-ring), and the
/// guard's output is the same with and without the certificate, on voxel hard cases with
/// smoothed directions (lateral displacement along every crease) and relief.
#[test]
fn skipped_inward_rays_find_no_wall_on_the_displaced_surface() {
    let vox =
        |d: [u32; 3], f: &dyn Fn(i32, i32, i32) -> bool| primitives::voxel_boundary(d, 0.25, f);
    let cases: Vec<(&str, Mesh)> = vec![
        ("step", vox([32, 8, 20], &|i, _, k| k < 8 || i < 16)),
        (
            "slot",
            vox([32, 8, 20], &|i, _, k| !((14..18).contains(&i) && k >= 8)),
        ),
        // Coplanar faces of opposite orientation at z = 2: the lower block's top (x < 1.5)
        // and the overhang's bottom (x ≥ 3), the two blocks overlapping for x in [1.5, 3).
        (
            "overhang",
            vox([32, 8, 16], &|i, _, k| {
                (k < 8 && i < 12) || (k >= 8 && i >= 6)
            }),
        ),
        ("thin plate", vox([24, 8, 4], &|_, _, _| true)),
        ("fins", vox([12, 6, 12], &|i, _, k| k < 2 || i % 3 == 1)),
    ];
    // The same shapes shuffled (short runs, large boxes) and far from the origin (the
    // pads at work).
    let mut cases = cases;
    for i in 0..2 {
        let m = &cases[2 * i].1;
        let mut s = 0x9E37_79B9_7F4A_7C15u64 + i as u64;
        let mut next = || {
            s ^= s << 13;
            s ^= s >> 7;
            s ^= s << 17;
            s
        };
        let mut tris = m.triangles.clone();
        for k in (1..tris.len()).rev() {
            tris.swap(k, (next() % (k as u64 + 1)) as usize);
        }
        let d = Vec3::new(1234.567, -987.65, 321.123);
        let far = Mesh::new(m.positions.iter().map(|p| *p + d).collect(), tris);
        let n: &'static str = if i == 0 {
            "step shuffled far"
        } else {
            "overhang shuffled far"
        };
        cases.push((n, far));
    }
    let fields = [
        ((-0.5, -0.05), 0.3, 2.0),
        ((-0.4, 0.4), 0.5, 3.0),
        ((-0.6, -0.3), 0.6, 5.0),
    ];
    let (mut checked, mut recheck_hits) = (0, 0);
    // Session 16: rays skipped although their segment box meets a triangle outside every axis
    // plane through the vertex (which the box test alone casts), and skipped inward rays not
    // re-checked although such a triangle is within `D` of the segment box: the half-space
    // rule (`guard_runs::behind`) and the exit-rule test (`guard_runs::may_count`) at work.
    // And cast inward rays pass 1b skips (`quiet`): checked with the skipped ones below.
    let (mut uncast, mut cleared, mut unchecked, mut quiets) = (0, 0, 0, 0);
    for (name, mesh) in &cases {
        for &(range, radius, k) in &fields {
            let field = smooth_field(mesh, radius, range, k);
            let max_abs = range.0.abs().max(range.1.abs());
            let rays = Rays {
                max_abs,
                min_wall: 0.8,
                min_gap: 0.1 * max_abs,
            };
            // The guard's own reach formula (`Rays::reach`), recomputed here.
            let reach = (0..mesh.positions.len())
                .map(|v| {
                    let d = field.weights[v] * field.heights[v];
                    if d == 0.0 || field.directions[v] == Vec3::ZERO {
                        return 0.0;
                    }
                    let m = if d < 0.0 { rays.min_wall } else { rays.min_gap };
                    (m + d.abs() + max_abs).max(2.0 * d.abs())
                })
                .fold(0.0f32, f32::max);
            // Session 15: the reach the certificate measures in its displacement pass is it.
            let cert = certify_rays(mesh, &field, &rays, &NoProgress);
            assert_eq!(cert.reach, reach);
            let skipped: Vec<WallRay> = (0..mesh.positions.len() as u32)
                .filter(|&v| {
                    let d = field.weights[v as usize] * field.heights[v as usize];
                    let quiet = cert.quiet.binary_search(&v).is_ok();
                    assert!(!quiet || cert.ray_needed[v as usize]);
                    quiets += quiet as usize;
                    d < 0.0
                        && field.directions[v as usize] != Vec3::ZERO
                        && (quiet
                            || !cert.ray_needed[v as usize]
                                && cert.recheck.binary_search(&v).is_err())
                })
                .map(|v| WallRay {
                    vertex: v,
                    t: f32::INFINITY,
                    capped: false,
                })
                .collect();
            // Every ray the certificate does not cast finds nothing on the undisplaced mesh
            // (pass 1's cast, on a BVH of every triangle).
            let full = TriangleBvh::build(mesh);
            let eps = 1e-3 * 0.25;
            let boxes: Vec<(Vec3, Vec3)> = (0..mesh.triangles.len())
                .map(|t| {
                    let [a, b, c] = mesh.corners(t);
                    (a.min(b).min(c), a.max(b).max(c))
                })
                .collect();
            let d_max = (0..mesh.positions.len())
                .map(|v| (field.weights[v] * field.heights[v]).abs())
                .fold(0.0f32, f32::max);
            // Whether a triangle outside every axis plane through `p` has its box within `r`
            // of the segment `p → q`'s box.
            let off_plane_near = |p: Vec3, q: Vec3, r: f32| {
                let (lo, hi) = (p.min(q) - r, p.max(q) + r);
                mesh.triangles.iter().zip(&boxes).any(|(t, b)| {
                    let in_plane =
                        (0..3).any(|a| t.iter().all(|&u| mesh.positions[u as usize][a] == p[a]));
                    !in_plane && b.0.cmple(hi).all() && lo.cmple(b.1).all()
                })
            };
            for v in 0..mesh.positions.len() {
                let Some(ray) = rays.ray(&field, v) else {
                    continue;
                };
                if cert.ray_needed[v] {
                    continue;
                }
                let hit = first_foreign_hit(mesh, &full, v as u32, ray.dir, eps, ray.t_max);
                assert!(
                    hit.is_none(),
                    "{name} {range:?}: uncast vertex {v} at {} hits {hit:?}",
                    mesh.positions[v]
                );
                uncast += 1;
                let p = mesh.positions[v];
                let q = p + ray.dir * ray.t_max;
                cleared += off_plane_near(p, q, 1e-3) as usize;
                if ray.inward() && cert.recheck.binary_search(&(v as u32)).is_err() {
                    unchecked += off_plane_near(p, q, d_max) as usize;
                }
            }
            let out = Mesh::new(cert.moved.clone(), mesh.triangles.clone());
            assert!(cert.finite);
            let bvh = TriangleBvh::build(&out);
            let ring = rings(mesh, &skipped, None);
            for (i, w) in skipped.iter().enumerate() {
                let hit = other_side_hit(
                    mesh,
                    &out,
                    &bvh,
                    &field,
                    w.vertex,
                    ring.of(i),
                    eps,
                    rays.min_wall + max_abs,
                );
                assert!(
                    hit.is_none(),
                    "{name} {range:?}: skipped vertex {} at {} hits {hit:?}",
                    w.vertex,
                    mesh.positions[w.vertex as usize]
                );
                checked += 1;
            }
            // The re-checked rays do find walls (the check above is not vacuous).
            let re: Vec<WallRay> = cert
                .recheck
                .iter()
                .map(|&v| WallRay {
                    vertex: v,
                    t: f32::INFINITY,
                    capped: false,
                })
                .collect();
            let re_ring = rings(mesh, &re, None);
            let re_hits = re
                .iter()
                .enumerate()
                .filter(|(i, w)| {
                    other_side_hit(
                        mesh,
                        &out,
                        &bvh,
                        &field,
                        w.vertex,
                        re_ring.of(*i),
                        eps,
                        rays.min_wall + max_abs,
                    )
                    .is_some()
                })
                .count();
            recheck_hits += re_hits;
            let mut outs = Vec::new();
            for certificate in [true, false] {
                let mut f = field.clone();
                let params = GuardParams {
                    certificate,
                    min_wall: 0.8,
                    ..GuardParams::default()
                };
                let (o, _, _) = guard_counted(mesh, &mut f, &params, max_abs, 0.25, &NoProgress);
                outs.push(o.positions);
            }
            let diff = outs[0].iter().zip(&outs[1]).filter(|(a, b)| a != b).count();
            assert!(
                diff == 0,
                "{name} {range:?}: the certificate changed {diff} positions"
            );
        }
    }
    assert!(checked > 1000, "{checked}");
    assert!(recheck_hits > 0, "{recheck_hits}");
    assert!(
        uncast > 1000 && cleared > 100 && unchecked > 100 && quiets > 0,
        "{uncast} {cleared} {unchecked} {quiets}"
    );
}

/// review12a: the ray window must cover `R + D`. A plate `0 ≤ z ≤ 1.2` over a bottom at
/// `z = −0.9`, below the bed at 0: the bottom moves outwards (no wall ray of its own) and the
/// bed clamp lifts it by 0.9 mm (`D` > max|f|), the top moves 0.5 mm inwards: 0.7 mm of wall
/// at the middle, whose 1.8 mm rays met nothing on the input (2.1 mm). A small unmoved box
/// below sets the grid's origin so that the bottom is three cells of `R/2` below the top.
#[test]
fn a_clamped_far_side_beyond_the_ray_is_re_checked() {
    let mut mesh = primitives::box_mesh_cells(Vec3::ZERO, Vec3::new(8.0, 8.0, 1.0), [16, 16, 8]);
    for p in &mut mesh.positions {
        let k = (p.z * 8.0).round();
        p.z = if k == 0.0 {
            -0.9
        } else {
            1.2 * (k - 1.0) / 7.0
        };
    }
    let plate = mesh.positions.len();
    let extra = primitives::box_mesh_cells(
        Vec3::new(20.0, 0.0, -1.51),
        Vec3::new(20.5, 0.5, -1.41),
        [1, 1, 1],
    );
    let base = mesh.positions.len() as u32;
    let mut positions = mesh.positions.clone();
    positions.extend(extra.positions.iter().copied());
    let mut triangles = mesh.triangles.clone();
    triangles.extend(extra.triangles.iter().map(|t| t.map(|v| v + base)));
    let mesh = Mesh::new(positions, triangles);
    let n = mesh.positions.len();
    let (mut directions, mut heights) = (vec![Vec3::Z; n], vec![0.0f32; n]);
    for v in 0..plate {
        let p = mesh.positions[v];
        (directions[v], heights[v]) = if p.z == 1.2 {
            (Vec3::Z, -0.5)
        } else if p.z == -0.9 {
            (Vec3::NEG_Z, 0.5)
        } else if p.x == 0.0 {
            (Vec3::NEG_X, 0.0)
        } else if p.x == 8.0 {
            (Vec3::X, 0.0)
        } else if p.y == 0.0 {
            (Vec3::NEG_Y, 0.0)
        } else {
            (Vec3::Y, 0.0)
        };
    }
    let field = Field {
        directions,
        heights,
        weights: vec![1.0; n],
        bed_z: Some(0.0),
    };
    let probe: Vec<usize> = (0..plate)
        .filter(|&v| {
            let p = mesh.positions[v];
            p.z == 1.2 && (3.0..=5.0).contains(&p.x) && (3.0..=5.0).contains(&p.y)
        })
        .collect();
    assert!(probe.len() >= 9, "{}", probe.len());
    let down = Vec3::NEG_Z;
    let unguarded = crate::stage::apply(&mesh, &field);
    for &v in &probe {
        let w = wall(&unguarded, v, down);
        assert!((w - 0.7).abs() < 1e-3, "{w}");
    }
    let rays = Rays {
        max_abs: 0.5,
        min_wall: 0.8,
        min_gap: 0.05,
    };
    let cert = certify(&mesh, &field, 1.8, Some(&rays), &NoProgress);
    assert!((cert.largest - 0.9).abs() < 1e-4, "{}", cert.largest);
    assert!(probe.iter().all(|&v| !cert.ray_needed[v]));
    walls_kept_with_and_without_certificate(&mesh, &field, &probe, down, 0.5);
}

/// Guards `field` on `mesh` with and without the certificate (max |f| 0.5 mm, the given mean
/// edge): the walls below the `probe` vertices along `down` must stay at `min_wall` (0.8 mm, up
/// to the rounding of the measure), and both outputs must be the same.
fn walls_kept_with_and_without_certificate(
    mesh: &Mesh,
    field: &Field,
    probe: &[usize],
    down: Vec3,
    mean_edge: f32,
) {
    let mut outs = Vec::new();
    for certificate in [true, false] {
        let mut f = field.clone();
        let params = GuardParams {
            certificate,
            ..GuardParams::default()
        };
        let (out, report, _) = guard_counted(mesh, &mut f, &params, 0.5, mean_edge, &NoProgress);
        for &v in probe {
            let w = wall(&out, v, down);
            assert!(
                w >= 0.8 - 0.0081,
                "certificate {certificate}: {w} {report:?}"
            );
        }
        outs.push(out.positions);
    }
    assert!(outs[0] == outs[1], "the certificate changed the output");
}

/// Session 13: with the certificate's runs, the triangles near the re-cast rays are found run by
/// run (each run's original box widened by the largest displacement); the set must be exactly
/// the one of the per-triangle sweep. Random soups whose triangles join nearby vertices (boxes
/// of every size), a third of them far outside the rays' union box on one axis, displaced by
/// up to 0.3 mm per axis against cells of 0.5–5.5 mm, runs of random keys and widths; with a
/// NaN corner or runs that do not cover the triangles the sweep is taken (the same set
/// trivially). Fails if the widening is halved or the displacement left out of it. The same
/// soups check the 1-rings found run by run (`rings` with runs, session 15) against the sweep's.
#[test]
fn near_ray_triangles_by_runs_match_the_sweep() {
    let mut seed = 0x2545_f491_4f6c_dd1du64;
    let mut rnd = move || {
        seed ^= seed << 13;
        seed ^= seed >> 7;
        seed ^= seed << 17;
        (seed >> 40) as f32 / (1u64 << 24) as f32
    };
    let mut total = 0;
    for case in 0..8 {
        let nv = 3000;
        let far = |i: usize| (i / 100).is_multiple_of(3);
        let positions: Vec<Vec3> = (0..nv)
            .map(|i| {
                let p = Vec3::new(rnd(), rnd(), rnd()) * 10.0 - 5.0;
                if far(i) {
                    return p + [Vec3::X, -Vec3::Z, Vec3::Y][i / 300 % 3] * 12.0;
                }
                p
            })
            .collect();
        let triangles: Vec<[u32; 3]> = (0..4000)
            .map(|_| {
                let a = (rnd() * nv as f32) as u32 % nv as u32;
                let near =
                    |r: f32| (a as i64 + (r * 40.0) as i64 - 20).rem_euclid(nv as i64) as u32;
                [a, near(rnd()), near(rnd())]
            })
            .collect();
        let mesh = Mesh::new(positions.clone(), triangles.clone());
        let mut moved: Vec<Vec3> = positions
            .iter()
            .map(|&p| p + (Vec3::new(rnd(), rnd(), rnd()) - 0.5) * 0.6)
            .collect();
        if case == 6 {
            moved[17] = Vec3::new(f32::NAN, 0.0, 0.0);
        }
        let out = Mesh::new(moved, triangles);
        let directions: Vec<Vec3> = (0..nv)
            .map(|_| (Vec3::new(rnd(), rnd(), rnd()) - 0.5).normalize_or_zero())
            .collect();
        let field = Field {
            directions,
            heights: vec![-0.3; nv],
            weights: vec![1.0; nv],
            bed_z: None,
        };
        let walls: Vec<WallRay> = (0..nv as u32)
            .filter(|&v| v % 4 == case as u32 % 4 && !far(v as usize))
            .map(|vertex| WallRay {
                vertex,
                t: f32::INFINITY,
                capped: false,
            })
            .collect();
        let rings = rings(&mesh, &walls, None);
        let keys: Vec<u64> = (0..4000u64).map(|t| (t / 7) % 3).collect();
        let mut runs = crate::guard_runs::runs(&mesh, &keys, 0.5 + case as f32);
        if case == 7 {
            runs.pop();
        }
        let len = 0.5 + 0.7 * case as f32;
        // Session 15: the 1-rings found run by run are those of the sweep, in the same order.
        let ring_runs = super::rings(&mesh, &walls, Some(&runs));
        assert_eq!(ring_runs.start, rings.start, "case {case}");
        assert_eq!(ring_runs.normals, rings.normals, "case {case}");
        assert!(!rings.normals.is_empty());
        let sweep = near_ray_triangles(&mesh, &out, &field, &walls, &rings, len, None);
        let by_runs = near_ray_triangles(&mesh, &out, &field, &walls, &rings, len, Some(&runs));
        assert_eq!(by_runs, sweep, "case {case}");
        // Not vacuous: some are selected, some are not.
        assert!(!sweep.is_empty() && sweep.len() < 4000, "{}", sweep.len());
        total += sweep.len();
    }
    assert!(total > 1000, "{total}");
}

use super::*;

/// Split over any number of vertex ranges (more than vertices too), the directions land
/// where one writer puts them, and the zero normals they replace are counted once.
#[test]
fn directions_are_written_the_same_for_any_split() {
    let n = 1000;
    let normals: Vec<Vec3> = (0..n)
        .map(|i| {
            if i % 7 == 0 {
                Vec3::ZERO
            } else {
                Vec3::new(i as f32, 1.0, 0.0)
            }
        })
        .collect();
    // Every third vertex, in a scrambled order (as cell order scrambles them).
    let smoothed: Vec<(u32, Vec3)> = (0..n as u32)
        .map(|i| (i * 389) % n as u32)
        .filter(|v| v % 3 == 0)
        .map(|v| (v, Vec3::new(0.0, 0.0, v as f32 + 0.5)))
        .collect();
    let mut expected = normals.clone();
    let mut zeros = 0;
    for &(v, d) in &smoothed {
        zeros += (expected[v as usize] == Vec3::ZERO) as usize;
        expected[v as usize] = d;
    }
    assert!(zeros > 0);
    for groups in [1, 2, 3, 7, 2000] {
        let mut out = normals.clone();
        assert_eq!(
            write_directions_in(&mut out, &smoothed, groups),
            zeros,
            "{groups}"
        );
        assert_eq!(out, expected, "{groups} groups");
    }
}

/// The shortcuts (the band narrowed to the cells the averaging reads, the short face test
/// of [`tight_entries`]) change no bit of the directions: on a cube with and without long
/// edges (all blocks read), its triangles shuffled between blocks, rotated off the axes,
/// and next to a far-away smooth ball (coordinates beyond the bound of the tight block
/// test).
#[test]
fn shortcuts_give_the_same_directions() {
    use solidtex_mesh::primitives::box_mesh;
    let fine = box_mesh(Vec3::ZERO, Vec3::splat(6.0), 60);
    let mut shuffled = fine.clone();
    shuffled.triangles.rotate_left(777);
    shuffled.triangles.swap(5, 9000);
    let mut rotated = fine.clone();
    let q = glam::Quat::from_euler(glam::EulerRot::XYZ, 0.3, -0.5, 0.7);
    rotated.positions.iter_mut().for_each(|p| *p = q * *p);
    let mut far = fine.clone();
    let ball = solidtex_mesh::primitives::uv_sphere(Vec3::splat(1.0e4), 1.0, 64, 32);
    let offset = far.positions.len() as u32;
    far.positions.extend(&ball.positions);
    far.triangles
        .extend(ball.triangles.iter().map(|t| t.map(|v| v + offset)));
    let mut mixed = fine.clone();
    let coarse = box_mesh(Vec3::splat(7.0), Vec3::splat(9.0), 2);
    let offset = mixed.positions.len() as u32;
    mixed.positions.extend(&coarse.positions);
    mixed
        .triangles
        .extend(coarse.triangles.iter().map(|t| t.map(|v| v + offset)));
    for (name, m) in [
        ("fine", &fine),
        ("shuffled", &shuffled),
        ("rotated", &rotated),
        ("far", &far),
        ("mixed", &mixed),
    ] {
        let pass = crate::normals::vertex_pass(m, Some(15f64.to_radians().cos()));
        for radius in [0.25f32, 0.4] {
            let run = |shortcuts: bool| {
                let mut n = pass.normals.clone();
                let counts = smooth(
                    m,
                    &mut n,
                    &pass.features,
                    &pass.blocks,
                    radius,
                    pass.max_edge,
                    &solidtex_mesh::NoProgress,
                    shortcuts,
                );
                (counts, n)
            };
            let (full, short) = (run(false), run(true));
            assert!(full.0.0 > 1000, "{name}: {:?}", full.0);
            assert_eq!(full.0, short.0, "{name} R {radius}");
            let bits = |n: &[Vec3]| -> Vec<[u32; 3]> {
                n.iter().map(|v| v.to_array().map(f32::to_bits)).collect()
            };
            assert!(bits(&full.1) == bits(&short.1), "{name} R {radius}");
        }
    }
}

/// The smoothed directions (and the normal pass) are the same for 1, 2, 3 and 5 threads, on a
/// cube in grid order and with its triangle order rotated.
#[test]
fn directions_are_the_same_for_any_thread_count() {
    use solidtex_mesh::primitives::box_mesh;
    let fine = box_mesh(Vec3::ZERO, Vec3::splat(6.0), 60);
    let mut shuffled = fine.clone();
    shuffled.triangles.rotate_left(777);
    shuffled.triangles.swap(5, 9000);
    for m in [&fine, &shuffled] {
        let pass = crate::normals::vertex_pass(m, Some(15f64.to_radians().cos()));
        let run = |threads: usize| {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap();
            pool.install(|| {
                let mut n = pass.normals.clone();
                let c = smooth(
                    m,
                    &mut n,
                    &pass.features,
                    &pass.blocks,
                    0.4,
                    pass.max_edge,
                    &solidtex_mesh::NoProgress,
                    true,
                );
                (
                    c,
                    n.iter()
                        .map(|v| v.to_array().map(f32::to_bits))
                        .collect::<Vec<_>>(),
                )
            })
        };
        let one = run(1);
        assert!(one.0.0 > 1000);
        for k in [2, 3, 5] {
            assert!(run(k) == one, "{k} threads");
        }
        // The normal pass too.
        let p1 = rayon::ThreadPoolBuilder::new()
            .num_threads(1)
            .build()
            .unwrap()
            .install(|| crate::normals::vertex_pass(m, Some(15f64.to_radians().cos())));
        let b = |v: &[Vec3]| {
            v.iter()
                .map(|v| v.to_array().map(f32::to_bits))
                .collect::<Vec<_>>()
        };
        assert!(b(&p1.normals) == b(&pass.normals));
    }
}

//! Weld properties against an independent brute-force reference (BTreeMap on canonical bits).

use std::collections::BTreeMap;

use glam::Vec3;
use proptest::prelude::*;
use solidtex_mesh::{Mesh, primitives};
use solidtex_stl::{weld, weld_by_sort};

fn bits(p: Vec3) -> [u32; 3] {
    p.to_array().map(|x| if x == 0.0 { 0 } else { x.to_bits() })
}

/// Brute-force reference: first-occurrence numbering through an ordered map.
fn reference(soup: &[[Vec3; 3]]) -> (usize, Vec<[u32; 3]>) {
    let mut ids = BTreeMap::new();
    let tris = soup
        .iter()
        .map(|tri| {
            tri.map(|p| {
                let n = ids.len() as u32;
                *ids.entry(bits(p)).or_insert(n)
            })
        })
        .collect();
    (ids.len(), tris)
}

fn soup_of(mesh: &Mesh) -> Vec<[Vec3; 3]> {
    (0..mesh.triangles.len()).map(|t| mesh.corners(t)).collect()
}

fn check(soup: &[[Vec3; 3]], welded: &Mesh) {
    let (count, tris) = reference(soup);
    assert_eq!(welded.positions.len(), count);
    assert_eq!(welded.triangles, tris);
    for (t, tri) in soup.iter().enumerate() {
        for (&v, &p) in welded.triangles[t].iter().zip(tri) {
            assert_eq!(bits(welded.positions[v as usize]), bits(p));
        }
    }
}

/// A random indexed mesh: distinct positions on a coarse lattice (so coordinates repeat across
/// vertices, and zeros occur), random triangles over them.
fn indexed_mesh() -> impl Strategy<Value = Mesh> {
    (1usize..40).prop_flat_map(|nv| {
        (
            proptest::collection::btree_set((-3i32..4, -3i32..4, -3i32..4), nv),
            proptest::collection::vec((0usize..1000, 0usize..1000, 0usize..1000), 0..120),
        )
            .prop_map(|(points, tris)| {
                let positions: Vec<Vec3> = points
                    .into_iter()
                    .map(|(x, y, z)| Vec3::new(x as f32 * 0.25, y as f32 * 0.25, z as f32 * 0.25))
                    .collect();
                let n = positions.len();
                let triangles = tris
                    .into_iter()
                    .map(|(a, b, c)| [(a % n) as u32, (b % n) as u32, (c % n) as u32])
                    .collect();
                Mesh::new(positions, triangles)
            })
    })
}

proptest! {
    #[test]
    fn weld_recovers_an_equivalent_mesh(mesh in indexed_mesh(), flip in proptest::collection::vec(any::<bool>(), 400)) {
        // Soup with some zeros written as -0.0: they must weld with +0.0.
        let mut soup = soup_of(&mesh);
        for (i, p) in soup.as_flattened_mut().iter_mut().enumerate() {
            if flip[i % flip.len()] {
                *p = Vec3::from(p.to_array().map(|x| if x == 0.0 { -0.0 } else { x }));
            }
        }
        let welded = weld(&soup);
        // Equivalent: same triangles, corner for corner, in the same order.
        prop_assert_eq!(welded.triangles.len(), mesh.triangles.len());
        for t in 0..mesh.triangles.len() {
            prop_assert_eq!(welded.corners(t), mesh.corners(t));
            // Same vertex identity pattern within the triangle.
            for (j, k) in [(0, 1), (1, 2), (0, 2)] {
                prop_assert_eq!(welded.triangles[t][j] == welded.triangles[t][k], mesh.triangles[t][j] == mesh.triangles[t][k]);
            }
        }
        // Vertex count = number of distinct referenced vertices = unique coordinates.
        let mut used: Vec<u32> = mesh.triangles.as_flattened().to_vec();
        used.sort_unstable();
        used.dedup();
        prop_assert_eq!(welded.positions.len(), used.len());
        let mut unique: Vec<[u32; 3]> = welded.positions.iter().map(|&p| bits(p)).collect();
        unique.sort_unstable();
        unique.dedup();
        prop_assert_eq!(unique.len(), welded.positions.len());
        // Welded zeros are stored as +0.0.
        prop_assert!(welded.positions.iter().all(|p| p.to_array().iter().all(|x| x.to_bits() != 0x8000_0000)));
        check(&soup, &welded);
        prop_assert_eq!(weld_by_sort(&soup), welded);
    }
}

#[test]
fn parallel_paths_match_the_reference_on_a_large_soup() {
    // Above the parallel threshold (65 536 corners), in a pool of 2 threads whatever the machine.
    let mesh = primitives::box_mesh(Vec3::splat(-1.0), Vec3::splat(1.0), 60);
    let mut soup = soup_of(&mesh);
    // Add a second, shifted and reversed copy, and flip the sign of some zeros.
    soup.extend(
        soup_of(&mesh)
            .into_iter()
            .rev()
            .map(|t| t.map(|p| p + Vec3::X * 0.5)),
    );
    for p in soup.as_flattened_mut().iter_mut().step_by(7) {
        *p = Vec3::from(p.to_array().map(|x| if x == 0.0 { -0.0 } else { x }));
    }
    assert!(soup.len() * 3 > 1 << 17);
    for threads in [1, 2, 3] {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        let (a, b) = pool.install(|| (weld(&soup), weld_by_sort(&soup)));
        check(&soup, &a);
        assert_eq!(a, b, "{threads} threads");
    }
}

#[test]
fn empty_and_degenerate_soups() {
    assert_eq!(weld(&[]), Mesh::default());
    assert_eq!(weld_by_sort(&[]), Mesh::default());
    let p = Vec3::new(1.0, 2.0, 3.0);
    let m = weld(&[[p, p, p]]);
    assert_eq!(m, Mesh::new(vec![p], vec![[0, 0, 0]]));
}

#[test]
fn all_distinct_corners_grow_the_tables() {
    // Six vertices per corner-triple estimate is far too low here: every corner is its own
    // vertex, so every table must grow several times.
    let soup: Vec<[Vec3; 3]> = (0..40_000)
        .map(|t| [0, 1, 2].map(|j| Vec3::new(t as f32, j as f32 * 0.5, -(t as f32) * 0.25)))
        .collect();
    for threads in [1, 2, 4] {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        let (a, b) = pool.install(|| (weld(&soup), weld_by_sort(&soup)));
        assert_eq!(a.positions.len(), 120_000);
        check(&soup, &a);
        assert_eq!(a, b, "{threads} threads");
    }
}

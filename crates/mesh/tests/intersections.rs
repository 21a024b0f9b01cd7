//! Exact triangle–triangle test against an independent exact reference, the mesh query against
//! brute force, and the named cases (folds, plates, closed solids).

mod common;

use proptest::prelude::*;
use solidtex_mesh::adjacency::EdgeTable;
use solidtex_mesh::intersect::{
    SelfIntersectionSummary, count_self_intersections, first_self_intersection,
    mesh_triangles_intersect, self_intersection_summary, self_intersections,
    self_intersections_among, triangles_intersect,
};
use solidtex_mesh::predicates::collinear;
use solidtex_mesh::{Mesh, TriangleBvh, Vec3, primitives};

fn v(x: f32, y: f32, z: f32) -> Vec3 {
    Vec3::new(x, y, z)
}

const A: [u32; 3] = [0, 1, 2];
const B: [u32; 3] = [3, 4, 5];

#[test]
fn fold_across_shared_edge_is_caught() {
    // Two triangles on edge (0,0,0)-(1,0,0); the second folded flat onto the first.
    let t0 = [v(0.0, 0.0, 0.0), v(1.0, 0.0, 0.0), v(0.3, 1.0, 0.0)];
    let t1 = [v(1.0, 0.0, 0.0), v(0.0, 0.0, 0.0), v(0.7, 0.5, 0.0)];
    assert!(triangles_intersect(t0, [0, 1, 2], t1, [1, 0, 3]));
    // Unfolded (other side of the edge): a flat plate, no intersection.
    let t2 = [v(1.0, 0.0, 0.0), v(0.0, 0.0, 0.0), v(0.7, -0.5, 0.0)];
    assert!(!triangles_intersect(t0, [0, 1, 2], t2, [1, 0, 3]));
    // Folded to a tiny but non-zero dihedral angle: the two only share the edge.
    let t3 = [v(1.0, 0.0, 0.0), v(0.0, 0.0, 0.0), v(0.7, 0.5, 1e-6)];
    assert!(!triangles_intersect(t0, [0, 1, 2], t3, [1, 0, 3]));
    // Same positions without shared ids: they touch along the edge, which counts.
    assert!(triangles_intersect(t0, A, t2, B));
    // The same as two-triangle meshes (a BVH whose root is a leaf).
    let fold = Mesh::new(vec![t0[0], t0[1], t0[2], t1[2]], vec![[0, 1, 2], [1, 0, 3]]);
    assert_eq!(self_intersections(&fold), vec![[0, 1]]);
    let plate = Mesh::new(vec![t0[0], t0[1], t0[2], t2[2]], vec![[0, 1, 2], [1, 0, 3]]);
    assert!(self_intersections(&plate).is_empty());
}

#[test]
fn shared_vertex_cases() {
    let t0 = [v(0.0, 0.0, 0.0), v(2.0, 0.0, 0.0), v(0.0, 2.0, 0.0)];
    // Fan neighbour in the same plane, no overlap.
    let t1 = [v(0.0, 0.0, 0.0), v(0.0, -2.0, 0.0), v(2.0, -1.0, 0.0)];
    assert!(!triangles_intersect(t0, [0, 1, 2], t1, [0, 3, 4]));
    // Coplanar wedges overlapping.
    let t2 = [v(0.0, 0.0, 0.0), v(2.0, 1.0, 0.0), v(3.0, -1.0, 0.0)];
    assert!(triangles_intersect(t0, [0, 1, 2], t2, [0, 3, 4]));
    // Edge along the other's edge, same direction.
    let t3 = [v(0.0, 0.0, 0.0), v(1.0, 0.0, 0.0), v(0.0, -1.0, 0.0)];
    assert!(triangles_intersect(t0, [0, 1, 2], t3, [0, 3, 4]));
    // Opposite edge pierces the other triangle.
    let t4 = [v(0.0, 0.0, 0.0), v(0.5, 0.5, -1.0), v(0.5, 0.5, 1.0)];
    assert!(triangles_intersect(t0, [0, 1, 2], t4, [0, 3, 4]));
    // Standing up on the shared vertex only.
    let t5 = [v(0.0, 0.0, 0.0), v(-1.0, 0.0, 1.0), v(0.0, -1.0, 1.0)];
    assert!(!triangles_intersect(t0, [0, 1, 2], t5, [0, 3, 4]));
}

#[test]
fn separate_triangles_touching_or_crossing() {
    let t0 = [v(0.0, 0.0, 0.0), v(2.0, 0.0, 0.0), v(0.0, 2.0, 0.0)];
    let crossing = [v(0.5, 0.5, -1.0), v(0.5, 0.5, 1.0), v(3.0, 3.0, 0.5)];
    assert!(triangles_intersect(t0, A, crossing, B));
    let above = [v(0.5, 0.5, 0.1), v(1.5, 0.5, 0.1), v(0.5, 1.5, 0.1)];
    assert!(!triangles_intersect(t0, A, above, B));
    let resting = [v(0.5, 0.5, 0.0), v(1.5, 0.5, 1.0), v(0.5, 1.5, 1.0)];
    assert!(triangles_intersect(t0, A, resting, B));
    // Tiny valid triangles far from the origin are handled exactly.
    let o = v(1000.0, 1000.0, 1000.0);
    let e = 1000.0 * f32::EPSILON;
    let s0 = [o, o + v(e, 0.0, 0.0), o + v(0.0, e, 0.0)];
    let s1 = [
        o + v(e, e, 0.0),
        o + v(2.0 * e, e, 0.0),
        o + v(e, 2.0 * e, 0.0),
    ];
    assert!(!triangles_intersect(s0, A, s1, B));
    let s2 = [o + v(0.0, 0.0, -e), o + v(0.0, 0.0, e), o + v(e, e, 0.0)];
    assert!(triangles_intersect(s0, A, s2, B));
    // Degenerate triangles are never reported.
    let seg = [v(0.5, 0.5, -1.0), v(0.5, 0.5, 1.0), v(0.5, 0.5, 0.0)];
    assert!(!triangles_intersect(t0, A, seg, B));
}

/// Small integer coordinates make coplanar, collinear and touching configurations frequent.
fn coord() -> impl Strategy<Value = f32> {
    (-3i32..=3).prop_map(|x| x as f32)
}

fn point() -> impl Strategy<Value = Vec3> {
    (coord(), coord(), coord()).prop_map(|(x, y, z)| Vec3::new(x, y, z))
}

fn flat_point() -> impl Strategy<Value = Vec3> {
    (coord(), coord()).prop_map(|(x, y)| Vec3::new(x, y, 0.0))
}

fn check_pair(
    t0: [Vec3; 3],
    ids0: [u32; 3],
    t1: [Vec3; 3],
    ids1: [u32; 3],
) -> Result<(), TestCaseError> {
    if collinear(t0[0], t0[1], t0[2]) || collinear(t1[0], t1[1], t1[2]) {
        // Degenerate triangles are never reported (the reference needs proper ones).
        prop_assert!(!triangles_intersect(t0, ids0, t1, ids1));
        return Ok(());
    }
    let want = common::reference_intersect(t0, ids0, t1, ids1);
    prop_assert_eq!(
        triangles_intersect(t0, ids0, t1, ids1),
        want,
        "{:?} {:?} / {:?} {:?}",
        t0,
        ids0,
        t1,
        ids1
    );
    prop_assert_eq!(triangles_intersect(t1, ids1, t0, ids0), want, "symmetry");
    Ok(())
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(3000))]

    #[test]
    fn no_shared_vertex_matches_reference(a in point(), b in point(), c in point(), d in point(), e in point(), f in point()) {
        check_pair([a, b, c], A, [d, e, f], B)?;
    }

    #[test]
    fn coplanar_matches_reference(a in flat_point(), b in flat_point(), c in flat_point(), d in flat_point(), e in flat_point(), f in flat_point()) {
        check_pair([a, b, c], A, [d, e, f], B)?;
        // The same positions with one or two corners declared shared where they coincide.
        check_pair([a, b, c], A, [a, e, f], [0, 4, 5])?;
        check_pair([a, b, c], A, [b, a, f], [1, 0, 5])?;
    }

    #[test]
    fn shared_vertex_matches_reference(a in point(), b in point(), c in point(), e in point(), f in point(), rot in 0usize..3) {
        let mut t1 = [a, e, f];
        let mut ids1 = [0, 4, 5];
        t1.rotate_left(rot);
        ids1.rotate_left(rot);
        check_pair([a, b, c], A, t1, ids1)?;
    }

    #[test]
    fn shared_edge_matches_reference(a in point(), b in point(), c in point(), f in flat_point(), flip in any::<bool>()) {
        let (t1, ids1) = if flip { ([b, a, f], [1, 0, 5]) } else { ([a, f, b], [0, 5, 1]) };
        check_pair([a, b, c], A, t1, ids1)?;
    }
}

fn brute_force(mesh: &Mesh) -> Vec<[u32; 2]> {
    let n = mesh.triangles.len() as u32;
    let mut out = Vec::new();
    for i in 0..n {
        for j in i + 1..n {
            if mesh_triangles_intersect(mesh, i, j) {
                out.push([i, j]);
            }
        }
    }
    out
}

#[test]
fn closed_solids_and_plates_have_none() {
    for m in [
        primitives::box_mesh(Vec3::ZERO, Vec3::splat(20.0), 11),
        primitives::box_mesh(Vec3::ZERO, Vec3::ONE, 1),
        primitives::uv_sphere(Vec3::ZERO, 15.0, 24, 12),
        primitives::cylinder(10.0, 30.0, 32, 3),
        primitives::grid_plate(10.0, 12),
    ] {
        assert!(self_intersections(&m).is_empty());
        let bvh = TriangleBvh::build(&m);
        assert_eq!(count_self_intersections(&m, &bvh, None), 0);
    }
}

#[test]
fn overlapping_shells_match_brute_force() {
    let (_, m) = common::bad_fixtures()
        .into_iter()
        .find(|(n, _)| *n == "overlap")
        .unwrap();
    let pairs = self_intersections(&m);
    assert!(!pairs.is_empty());
    assert_eq!(pairs, brute_force(&m));
    let bvh = TriangleBvh::build(&m);
    assert_eq!(count_self_intersections(&m, &bvh, None), pairs.len());
    assert!(count_self_intersections(&m, &bvh, Some(1)) >= 1);
    // Restricted to a subset: exactly the pairs touching it.
    let subset = [3u32, 17, 60, 80];
    let want: Vec<[u32; 2]> = pairs
        .iter()
        .copied()
        .filter(|p| subset.contains(&p[0]) || subset.contains(&p[1]))
        .collect();
    assert_eq!(self_intersections_among(&m, &bvh, &subset), want);
}

#[test]
fn folded_plate_vertex_is_found() {
    // Slide one interior vertex of a flat plate in its plane past its neighbours: its fan folds
    // over them, coplanar — the case MeshLab's test misses.
    let mut m = primitives::grid_plate(4.0, 4);
    let v = 2 * 5 + 2; // (2, 2)
    m.positions[v] = Vec3::new(3.5, 2.0, 0.0);
    let pairs = self_intersections(&m);
    assert!(!pairs.is_empty());
    assert_eq!(pairs, brute_force(&m));
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(150))]

    #[test]
    fn random_soup_matches_brute_force(
        pts in prop::collection::vec(point(), 8..20),
        tris in prop::collection::vec((0u32..20, 0u32..20, 0u32..20), 5..40),
    ) {
        let n = pts.len() as u32;
        let triangles: Vec<[u32; 3]> = tris.iter().map(|&(a, b, c)| [a % n, b % n, c % n]).collect();
        let m = Mesh::new(pts, triangles);
        prop_assert_eq!(self_intersections(&m), brute_force(&m));
        let bvh = TriangleBvh::build(&m);
        let all: Vec<u32> = (0..m.triangles.len() as u32).collect();
        prop_assert_eq!(self_intersections_among(&m, &bvh, &all), brute_force(&m));
        summary_matches_pairs(&m, &brute_force(&m));
    }

    #[test]
    fn random_flat_soup_matches_brute_force(
        pts in prop::collection::vec(flat_point(), 8..20),
        tris in prop::collection::vec((0u32..20, 0u32..20, 0u32..20), 5..40),
    ) {
        // All coplanar: exercises the flat-patch shortcut (wedge and 2D separating-axis tests).
        let n = pts.len() as u32;
        let triangles: Vec<[u32; 3]> = tris.iter().map(|&(a, b, c)| [a % n, b % n, c % n]).collect();
        let m = Mesh::new(pts, triangles);
        prop_assert_eq!(self_intersections(&m), brute_force(&m));
        summary_matches_pairs(&m, &brute_force(&m));
    }
}

/// The summary's counts and first pair are those of the full pair list, exactly below the limit
/// and as "at least `limit`" at or above it.
fn summary_matches_pairs(m: &Mesh, pairs: &[[u32; 2]]) {
    let bvh = TriangleBvh::build(m);
    let edges = EdgeTable::build(m);
    let mut tris: Vec<u32> = pairs.iter().flatten().copied().collect();
    tris.sort_unstable();
    tris.dedup();
    let exact = SelfIntersectionSummary {
        pairs: pairs.len(),
        capped: false,
        triangles: Some(tris.len()),
        first: pairs.first().copied(),
    };
    assert_eq!(
        self_intersection_summary(m, &bvh, &edges, usize::MAX),
        exact
    );
    assert_eq!(first_self_intersection(m, &bvh), pairs.first().copied());
    if let Some(limit) = pairs.len().checked_sub(1).filter(|&l| l > 0) {
        let capped = SelfIntersectionSummary {
            pairs: limit,
            capped: true,
            triangles: None,
            first: pairs.first().copied(),
        };
        assert_eq!(self_intersection_summary(m, &bvh, &edges, limit), capped);
    }
}

#[test]
fn a_large_soup_is_counted_up_to_the_limit() {
    // 1500 random triangles in a 10 mm box (what a corrupt file looks like): ~3·10⁵ pairs.
    let mut seed = 12345u64;
    let mut next = || {
        seed = seed
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (seed >> 40) as f32 / (1u64 << 24) as f32 * 10.0
    };
    let positions: Vec<Vec3> = (0..4500)
        .map(|_| Vec3::new(next(), next(), next()))
        .collect();
    let triangles = (0..1500u32)
        .map(|t| [3 * t, 3 * t + 1, 3 * t + 2])
        .collect();
    let m = Mesh::new(positions, triangles);
    let pairs = self_intersections(&m);
    assert!(pairs.len() > 20_000, "{}", pairs.len());
    summary_matches_pairs(&m, &pairs);
    let (bvh, edges) = (TriangleBvh::build(&m), EdgeTable::build(&m));
    let limit = 1000;
    let runs: Vec<_> = (0..3)
        .map(|_| self_intersection_summary(&m, &bvh, &edges, limit))
        .collect();
    assert!(runs.iter().all(|r| *r == runs[0]));
    assert_eq!(runs[0].pairs, limit);
    assert!(runs[0].capped);
    assert_eq!(runs[0].first, pairs.first().copied());
}

/// A clean part followed by a triangle soup (a corrupt region late in the file): the capped
/// summary's first pair is the full list's, and the search for it does not test the soup's
/// pairs (which would make the cap pointless).
#[test]
fn the_first_pair_after_a_clean_prefix_is_found_cheaply() {
    let clean = solidtex_mesh::primitives::box_mesh(Vec3::ZERO, Vec3::splat(20.0), 30);
    let mut seed = 99u64;
    let mut next = || {
        seed = seed
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (seed >> 40) as f32 / (1u64 << 24) as f32
    };
    let mut positions = clean.positions.clone();
    let mut triangles = clean.triangles.clone();
    let base = positions.len() as u32;
    for t in 0..1500u32 {
        for _ in 0..3 {
            positions.push(Vec3::splat(5.0) + Vec3::new(next(), next(), next()) * 10.0);
        }
        triangles.push([base + 3 * t, base + 3 * t + 1, base + 3 * t + 2]);
    }
    let m = Mesh::new(positions, triangles);
    let pairs = self_intersections(&m);
    let first = pairs.first().copied();
    assert!(first.is_some_and(|[i, _]| i as usize >= clean.triangles.len()));
    let (bvh, edges) = (TriangleBvh::build(&m), EdgeTable::build(&m));
    assert_eq!(first_self_intersection(&m, &bvh), first);
    let s = self_intersection_summary(&m, &bvh, &edges, 1000);
    assert!(s.capped && s.first == first, "{s:?}");
}

/// audit13 A3: an STL whose tail is zero bytes (an interrupted, pre-allocated download) welds to
/// a pile of zero-area triangles at one point. `check` must count them as degenerate and finish:
/// before the fix the self-intersection scan visits every pair of them (they share one bounding
/// box, so the BVH cannot split them): 8.9 CPU s for 100 000 in release, ×4 per doubling. Now the
/// scan's BVH holds only the proper triangles (asserted), so none of the pile is visited.
#[test]
fn a_pile_of_zero_area_triangles_is_counted_not_paired() {
    use solidtex_mesh::{CheckParams, check};
    let cube = primitives::box_mesh(v(0.0, 0.0, 0.0), v(10.0, 10.0, 10.0), 1);
    let real = cube.triangles.len();
    let pile = 100_000;
    // Repeated-index triangles: what the weld makes of all-zero STL facets.
    let mut positions = cube.positions.clone();
    let origin = positions.len() as u32;
    positions.push(v(0.0, 0.0, 0.0));
    let mut triangles = cube.triangles.clone();
    triangles.extend(std::iter::repeat_n([origin, origin, origin], pile));
    let piled = Mesh::new(positions, triangles);
    // The scan's tree holds the real triangles only.
    assert_eq!(
        solidtex_mesh::intersect::pair_scan_bvh(&piled).triangle_count(),
        real
    );
    let r = check(&piled, &CheckParams::default());
    assert!(!r.print_ready);
    assert_eq!(r.triangles, real + pile);
    assert_eq!(r.degenerate, pile);
    assert_eq!(r.self_intersecting_pairs, Some(0));
    // Zero-area triangles with distinct ids at one point (a library caller's unwelded mesh).
    let mut positions = cube.positions.clone();
    let mut triangles = cube.triangles.clone();
    for _ in 0..pile / 10 {
        let b = positions.len() as u32;
        positions.extend([v(20.0, 0.0, 0.0); 3]);
        triangles.push([b, b + 1, b + 2]);
    }
    let r = check(&Mesh::new(positions, triangles), &CheckParams::default());
    assert_eq!(r.degenerate, pile / 10);
    assert_eq!(r.self_intersecting_pairs, Some(0));
}

/// A mesh whose every triangle is degenerate: the pair scan's BVH is empty and the scan finds
/// nothing (no panic on an empty tree).
#[test]
fn only_degenerate_triangles_give_an_empty_scan() {
    let m = Mesh::new(vec![v(0.0, 0.0, 0.0), v(1.0, 0.0, 0.0)], vec![[0, 0, 1]; 5]);
    assert!(self_intersections(&m).is_empty());
    let r = solidtex_mesh::check(&m, &solidtex_mesh::CheckParams::default());
    assert_eq!(r.self_intersecting_pairs, Some(0));
    assert_eq!(r.degenerate, 5);
}

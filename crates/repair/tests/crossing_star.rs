//! Many triangles crossing each other pairwise (audit14 B11): the pair scan must stop at the cap
//! instead of storing a number of pairs quadratic in the input, and say so in input terms.

use solidtex_mesh::check::MAX_COUNTED_PAIRS;
use solidtex_mesh::{Mesh, NoProgress, Vec3};
use solidtex_repair::{RepairError, RepairParams, repair};

/// `n` separate flat tetrahedra: an equilateral base (circumradius 2 mm) centred on the origin
/// in planes of different normals, and an apex 0.2 mm above its centre. Two bases share only
/// the line through the origin of their planes, which runs through both interiors: every pair
/// of bases crosses, so there are at least n(n − 1)/2 crossing pairs, all between different
/// shells. (Lone triangles would be refused as open flat sheets before any pair is counted.)
fn star(n: usize) -> Mesh {
    let mut positions = Vec::with_capacity(4 * n);
    let mut triangles = Vec::with_capacity(4 * n);
    for k in 0..n {
        // Normals spread over the sphere (a Fibonacci lattice): no two planes coincide.
        let z = 1.0 - (2 * k + 1) as f32 / n as f32;
        let phi = k as f32 * 2.399_963;
        let r = (1.0 - z * z).sqrt();
        let normal = Vec3::new(r * phi.cos(), r * phi.sin(), z);
        let u = normal.any_orthonormal_vector();
        let v = normal.cross(u);
        let base = positions.len() as u32;
        for c in 0..3 {
            let a = k as f32 * 0.7 + c as f32 * std::f32::consts::TAU / 3.0;
            positions.push(2.0 * (a.cos() * u + a.sin() * v));
        }
        positions.push(0.2 * normal);
        let apex = base + 3;
        // Base facing away from the apex, sides round it: outward.
        triangles.push([base, base + 2, base + 1]);
        triangles.push([base, base + 1, apex]);
        triangles.push([base + 1, base + 2, apex]);
        triangles.push([base + 2, base, apex]);
    }
    Mesh::new(positions, triangles)
}

#[test]
fn a_star_of_crossing_triangles_is_refused_with_a_capped_count() {
    let n = 1000;
    // The cap must actually be reached for the test to mean anything: the bases alone cross in
    // n(n − 1)/2 pairs, the sides of every two tetrahedra cross too, and `at_least` below must be
    // the cap.
    let err = repair(&star(n), &RepairParams::default(), &NoProgress).unwrap_err();
    assert!(
        matches!(err, RepairError::TooManySelfIntersections { at_least, triangles_in, .. }
            if at_least == MAX_COUNTED_PAIRS && triangles_in == 4 * n),
        "{err}"
    );
    let msg = err.to_string();
    assert!(
        msg.contains("at least 1000000 intersecting triangle pairs (counting stopped there)"),
        "{msg}"
    );
    assert!(msg.contains("in the 4000-triangle input"), "{msg}");
    assert!(msg.contains("between two different shells"), "{msg}");
}

#[test]
fn the_capped_count_is_reported_when_the_pairs_are_kept() {
    let p = RepairParams {
        refuse_self_intersections: false,
        ..RepairParams::default()
    };
    let (out, r) = repair(&star(1000), &p, &NoProgress).unwrap();
    assert_eq!(r.self_intersecting_pairs, Some(MAX_COUNTED_PAIRS));
    assert!(r.self_intersecting_pairs_capped);
    let why = r.self_intersections_kept_because.unwrap();
    assert!(why.contains("at least 1000000"), "{why}");
    // Nothing was cut out: every input triangle is still there.
    assert_eq!(out.triangle_count(), 4000);
}

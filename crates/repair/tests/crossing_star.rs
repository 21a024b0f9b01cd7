//! Many triangles crossing each other pairwise (audit14 B11): the pair scan must stop at the cap
//! instead of storing a number of pairs quadratic in the input, and say so in input terms.

use solidtex_mesh::check::MAX_COUNTED_PAIRS;
use solidtex_mesh::{Mesh, NoProgress, Vec3};
use solidtex_repair::{RepairError, RepairParams, repair};

/// `n` separate equilateral triangles (circumradius 2 mm, inside the hole-size limit) centred
/// on the origin in planes of different normals. Two of them share only the line through the
/// origin of their planes, which runs through both interiors: every pair crosses. The hole fill
/// backs each with a reversed copy, so the repaired surface has 2n triangles and
/// 4 · n(n − 1)/2 crossing pairs between different shells.
fn star(n: usize) -> Mesh {
    let mut positions = Vec::with_capacity(3 * n);
    let mut triangles = Vec::with_capacity(n);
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
        triangles.push([base, base + 1, base + 2]);
    }
    Mesh::new(positions, triangles)
}

#[test]
fn a_star_of_crossing_triangles_is_refused_with_a_capped_count() {
    let n = 1000;
    // The cap must actually be reached for the test to mean anything.
    assert!(4 * n * (n - 1) / 2 > MAX_COUNTED_PAIRS);
    let err = repair(&star(n), &RepairParams::default(), &NoProgress).unwrap_err();
    assert!(
        matches!(err, RepairError::TooManySelfIntersections { at_least, triangles_in, .. }
            if at_least == MAX_COUNTED_PAIRS && triangles_in == n),
        "{err}"
    );
    let msg = err.to_string();
    assert!(
        msg.contains("at least 1000000 intersecting triangle pairs (counting stopped there)"),
        "{msg}"
    );
    assert!(msg.contains("in the 1000-triangle input"), "{msg}");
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
    // Nothing was cut out: every input triangle and its backing are still there.
    assert_eq!(out.triangle_count(), 2000);
}

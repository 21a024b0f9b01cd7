//! The two-phase mode (uncertified prepass, then the certified decimator on its result) keeps
//! the guarantees of the direct path, checked by independent means.

mod common;

use common::{bed_area, brute_one_sided, closed_manifold, cube_on_bed_with, textured_cube};
use solidtex_decimate::{DecimateParams, DecimateReport, Mode, decimate};
use solidtex_mesh::check::{CheckParams, check};
use solidtex_mesh::topology::analyze;
use solidtex_mesh::{Mesh, NoProgress};

fn two_phase(m: &Mesh, tol: f32) -> (Mesh, DecimateReport) {
    let p = DecimateParams {
        two_phase: true,
        ..DecimateParams::with_tolerance(tol)
    };
    decimate(m, &p, &NoProgress).expect("decimation succeeds")
}

/// A finely meshed textured cube (0.1 mm cells, so the prepass has room): the output is within
/// the tolerance of the input by a brute-force measure, closed, genus 0, print-ready, and its
/// cube corners are where they were.
#[test]
fn two_phase_is_within_tolerance_by_brute_force_and_print_ready() {
    let input = textured_cube(4.0, 40, 0.2, 2.0, 0.5);
    let tol = 0.02;
    let (out, r) = two_phase(&input, tol);
    // Not the fallback: the two-phase path itself produced this output.
    assert_eq!(r.mode, Mode::TwoPhase, "{r:?}");
    assert!(r.reduction >= 0.8, "{r:?}");
    assert!(r.max_deviation <= tol as f64, "{r:?}");
    let brute = brute_one_sided(&out, &input, 4).max(brute_one_sided(&input, &out, 1));
    assert!(
        brute <= tol as f64 * 1.0001,
        "brute-force Hausdorff {brute}"
    );
    assert!(
        (brute - r.max_deviation).abs() <= 0.25 * tol as f64,
        "{brute} vs {}",
        r.max_deviation
    );
    assert!(closed_manifold(&out));
    assert_eq!(analyze(&out).euler_characteristic, 2);
    let c = check(&out, &CheckParams::default());
    assert!(c.print_ready, "{:?}", c.reasons);
    for corner in [[0.0, 0.0, 0.0], [4.0, 4.0, 4.0], [4.0, 0.0, 4.0]] {
        let corner = glam::Vec3::from_array(corner);
        assert!(
            out.positions.contains(&corner),
            "cube corner {corner} moved"
        );
    }
}

/// The bed rules hold through both phases: nothing below the bed, the bed face still exactly
/// its 36 mm² of triangles on `z = 0`.
#[test]
fn two_phase_keeps_the_bed_exactly_flat() {
    let input = cube_on_bed_with(30);
    let (out, r) = two_phase(&input, 0.05);
    assert_eq!(r.mode, Mode::TwoPhase, "{r:?}");
    let lowest = out.positions.iter().fold(f32::INFINITY, |a, p| a.min(p.z));
    assert_eq!(lowest, 0.0, "a vertex went below the bed");
    let bed = bed_area(&out);
    assert!((bed - 36.0).abs() < 1e-6, "bed area {bed}");
    assert!(check(&out, &CheckParams::default()).print_ready);
}

/// The result does not depend on the number of threads (same triangles, bit for bit).
#[test]
fn two_phase_does_not_depend_on_thread_count() {
    let input = textured_cube(4.0, 40, 0.2, 2.0, 0.5);
    let in_pool = |threads: usize| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .expect("thread pool")
            .install(|| two_phase(&input, 0.02))
    };
    let (one, r1) = in_pool(1);
    let (three, r3) = in_pool(3);
    assert_eq!(r1.mode, Mode::TwoPhase);
    assert_eq!(one.triangles, three.triangles);
    assert_eq!(one.positions, three.positions);
    assert_eq!(r1.max_deviation, r3.max_deviation);
}

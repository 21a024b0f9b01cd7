//! The reported deviations are the exact maxima over the measure's samples (session 20): checked
//! against brute-force `f64` distances at the same samples, on a flat output whose every sample
//! lies on the input (once reported as 0.03–0.14 × the lattice spacing) and on textured cubes,
//! decimated to the tolerance and stopped early by a target (both directions far below the
//! tolerance, where the measure's descents stop early and only refined bounds are exact).

mod common;

use common::{brute_at_stage_samples, textured_cube};
use solidtex_decimate::{DecimateParams, DecimateReport, decimate};
use solidtex_mesh::primitives::box_mesh;
use solidtex_mesh::{Mesh, NoProgress, Vec3};

/// Decimates `input` and asserts that both reported directions equal the brute-force maxima at
/// the stage's samples, within `1e-9 × tol` plus `1e-6` of the value (the `f32` rounding of the
/// exact searches' distances).
fn reported_equals_brute_force(input: &Mesh, p: &DecimateParams) -> (DecimateReport, f64, f64) {
    let (out, r) = decimate(input, p, &NoProgress).expect("decimation succeeds");
    let (ab, ba) = brute_at_stage_samples(&out, input, p.tolerance);
    let near = |got: f64, want: f64| (got - want).abs() <= 1e-9 * p.tolerance as f64 + 1e-6 * want;
    assert!(
        near(r.deviation_output_to_input, ab),
        "output → input: reported {} vs brute force {ab} ({r:?})",
        r.deviation_output_to_input
    );
    assert!(
        near(r.deviation_input_to_output, ba),
        "input → output: reported {} vs brute force {ba} ({r:?})",
        r.deviation_input_to_output
    );
    assert_eq!(
        r.max_deviation,
        r.deviation_output_to_input.max(r.deviation_input_to_output)
    );
    assert!(r.rms_deviation <= r.max_deviation * (1.0 + 1e-6) + 1e-9 * p.tolerance as f64);
    (r, ab, ba)
}

/// A 20 mm cube of 1 mm cells decimated within 0.01 mm collapses to (nearly) its 12 triangles,
/// every input vertex on their planes: the true deviations are rounding (1e-15 mm), and were
/// reported as a few thousandths of a mm (a descent stopped at the first triangle within half
/// the tolerance, on the neighbouring face).
#[test]
fn a_flat_output_reports_its_exact_zero_deviation() {
    let input = box_mesh(Vec3::ZERO, Vec3::splat(20.0), 20);
    for tol in [0.01, 0.05] {
        let (r, ab, ba) = reported_equals_brute_force(&input, &DecimateParams::with_tolerance(tol));
        assert!(r.triangles_out <= 24, "{r:?}");
        assert!(ab < 1e-12 && ba < 1e-12, "{ab} {ba}");
        assert!(r.max_deviation < 1e-12, "{r:?}");
    }
}

/// A textured cube decimated to the tolerance (maxima near it, settled by the exact searches
/// above half the tolerance) and stopped early at 90 % of its triangles (maxima far below
/// half the tolerance: settled by the refined descents).
#[test]
fn textured_outputs_report_their_exact_deviations() {
    let input = textured_cube(3.0, 16, 0.15, 2.0, 0.5);
    let tol = 0.01;
    let (r, ..) = reported_equals_brute_force(&input, &DecimateParams::with_tolerance(tol));
    assert!(r.max_deviation > 0.5 * tol as f64, "{r:?}");
    let early = DecimateParams {
        target_ratio: Some(0.9),
        ..DecimateParams::with_tolerance(tol)
    };
    let (r, ab, ba) = reported_equals_brute_force(&input, &early);
    assert!(ab.max(ba) < 0.5 * tol as f64 && ab.min(ba) > 0.0, "{r:?}");
}

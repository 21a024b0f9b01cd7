//! Decimation properties on small procedural meshes, checked by independent means.

mod common;

use common::{bed_area, brute_one_sided, closed_manifold, cube_on_bed, textured_cube};
use solidtex_decimate::{DecimateParams, Mode, decimate, hausdorff};
use solidtex_mesh::check::{CheckParams, check};
use solidtex_mesh::primitives::{box_mesh, grid_plate, uv_sphere};
use solidtex_mesh::topology::analyze;
use solidtex_mesh::{NoProgress, Vec3};

fn run(
    m: &solidtex_mesh::Mesh,
    p: &DecimateParams,
) -> (solidtex_mesh::Mesh, solidtex_decimate::DecimateReport) {
    decimate(m, p, &NoProgress).expect("decimation succeeds")
}

#[test]
fn textured_cube_within_tolerance_by_brute_force_and_print_ready() {
    let input = textured_cube(6.0, 30, 0.3, 4.0, 1.0);
    assert!(check(&input, &CheckParams::default()).print_ready);
    let tol = 0.01;
    let (out, r) = run(&input, &DecimateParams::with_tolerance(tol));
    assert!(r.reduction >= 0.5, "reduction {}", r.reduction);
    assert_eq!(r.triangles_out, out.triangles.len());
    assert!(r.max_deviation <= tol as f64, "{r:?}");
    // Independent measure: brute force over every triangle, random samples.
    let fwd = brute_one_sided(&out, &input, 4);
    let back = brute_one_sided(&input, &out, 1);
    let brute = fwd.max(back);
    assert!(
        brute <= tol as f64 * 1.0001,
        "brute-force Hausdorff {brute}"
    );
    // The BVH measure and the brute force agree to a fraction of the tolerance.
    assert!(
        (brute - r.max_deviation).abs() <= 0.25 * tol as f64,
        "{brute} vs {}",
        r.max_deviation
    );
    let c = check(&out, &CheckParams::default());
    assert!(c.print_ready, "{:?}", c.reasons);
    assert!(closed_manifold(&out));
    assert_eq!(analyze(&out).euler_characteristic, 2);
    assert!((out.signed_volume() - input.signed_volume()).abs() < tol as f64 * input.area());
}

#[test]
fn flat_plate_reduces_massively_and_keeps_its_boundary() {
    let input = grid_plate(10.0, 40);
    let (out, r) = run(&input, &DecimateParams::with_tolerance(0.001));
    assert!(r.reduction > 0.9, "{r:?}");
    assert!(r.max_deviation <= 0.001);
    // Same area and the same square outline: every boundary vertex lies on the square's border.
    assert!((out.area() - 100.0).abs() < 1e-3, "area {}", out.area());
    let topo = analyze(&out);
    assert!(topo.edge_manifold && topo.consistently_oriented && topo.components == 1);
    for p in &out.positions {
        assert!(p.z == 0.0 && p.x >= 0.0 && p.x <= 10.0 && p.y >= 0.0 && p.y <= 10.0);
    }
    for c in [
        Vec3::ZERO,
        Vec3::new(10.0, 0.0, 0.0),
        Vec3::new(0.0, 10.0, 0.0),
        Vec3::new(10.0, 10.0, 0.0),
    ] {
        assert!(out.positions.contains(&c), "corner {c} lost");
    }
    assert!((0..out.triangles.len()).all(|t| out.triangle_normal_f64(t).z > 0.0));
}

#[test]
fn plain_cube_keeps_corners_and_edges() {
    let input = box_mesh(Vec3::ZERO, Vec3::splat(10.0), 20);
    let (out, r) = run(&input, &DecimateParams::with_tolerance(0.005));
    assert!(r.reduction > 0.9, "{r:?}");
    for i in 0..8 {
        let c = Vec3::new((i & 1) as f32, ((i >> 1) & 1) as f32, ((i >> 2) & 1) as f32) * 10.0;
        assert!(out.positions.contains(&c), "corner {c} lost");
    }
    // Every output vertex is on the cube's surface (on at least one face plane).
    for p in &out.positions {
        let on = (0..3).any(|a| p[a].abs() < 1e-4 || (p[a] - 10.0).abs() < 1e-4);
        assert!(on, "{p} off the surface");
    }
    assert!((out.signed_volume() - 1000.0).abs() < 1e-3);
    assert!(check(&out, &CheckParams::default()).print_ready);
}

#[test]
fn sphere_keeps_genus_and_tolerance() {
    let input = uv_sphere(Vec3::splat(1.0), 5.0, 96, 48);
    let tol = 0.02;
    let (out, r) = run(&input, &DecimateParams::with_tolerance(tol));
    assert!(r.reduction > 0.5, "{r:?}");
    assert_eq!(analyze(&out).euler_characteristic, 2);
    assert!(closed_manifold(&out));
    // Independent: every output vertex stays within the tolerance of the exact sphere shell the
    // input spans (input vertices on the sphere, chords at most the input's sagitta inside).
    let sagitta = 5.0 * (1.0 - (std::f64::consts::PI / 96.0).cos());
    for p in &out.positions {
        let r = (p.as_dvec3() - glam::DVec3::splat(1.0)).length();
        assert!(
            r <= 5.0 + tol as f64 + 1e-5 && r >= 5.0 - sagitta - tol as f64 - 1e-5,
            "radius {r}"
        );
    }
    assert!(r.max_deviation <= tol as f64);
    assert!(check(&out, &CheckParams::default()).print_ready);
}

#[test]
fn target_stops_early() {
    let input = grid_plate(10.0, 20);
    let p = DecimateParams {
        target_ratio: Some(0.5),
        ..DecimateParams::with_tolerance(0.01)
    };
    let (out, _) = run(&input, &p);
    assert!(
        out.triangles.len() >= 400 && out.triangles.len() <= 402,
        "{}",
        out.triangles.len()
    );
    let p = DecimateParams {
        target_triangles: Some(100),
        ..DecimateParams::with_tolerance(0.01)
    };
    let (out, _) = run(&input, &p);
    assert!(out.triangles.len() >= 100 && out.triangles.len() <= 102);
}

#[test]
fn fast_mode_is_verified() {
    let input = textured_cube(10.0, 40, 0.5, 2.5, 1.0);
    let tol = 0.01;
    let p = DecimateParams {
        fast: true,
        ..DecimateParams::with_tolerance(tol)
    };
    let (out, r) = run(&input, &p);
    assert!(r.max_deviation <= tol as f64);
    assert!(matches!(r.mode, Mode::Meshopt | Mode::Quadric));
    assert!(check(&out, &CheckParams::default()).print_ready);
    let h = hausdorff(&out, &input, 0.05);
    assert!(h.max <= tol as f64);
    // A fallback is said, with meshopt's best distance; a meshopt result needs no word.
    match r.mode {
        Mode::Quadric => {
            assert_eq!(r.warnings.len(), 1, "{:?}", r.warnings);
            assert!(
                r.warnings[0].contains("fast: meshoptimizer"),
                "{}",
                r.warnings[0]
            );
        }
        Mode::Meshopt => assert!(r.warnings.is_empty(), "{:?}", r.warnings),
    }
    // Without `fast` nothing is said.
    let (_, r) = run(&input, &DecimateParams::with_tolerance(tol));
    assert!(r.warnings.is_empty(), "{:?}", r.warnings);
}

/// A fallback from `fast` runs the stage that `fast` off runs, its chunked first pass included,
/// so it gives the same output (audit17 E14: it skipped the chunks, 15 168 triangles against
/// 15 066 on a textured 20 mm cube). 145 k triangles: more than two chunks of 32 768.
#[test]
fn a_fast_fallback_gives_the_certified_output() {
    let input = textured_cube(10.0, 110, 0.5, 2.5, 1.0);
    assert!(
        input.triangles.len() > 2 * 65_536,
        "{}",
        input.triangles.len()
    );
    let fast = DecimateParams {
        fast: true,
        ..DecimateParams::with_tolerance(0.01)
    };
    let (a, ra) = run(&input, &fast);
    assert!(
        matches!(ra.mode, Mode::Quadric),
        "meshopt met the tolerance here: no fallback to compare"
    );
    let (b, rb) = run(&input, &DecimateParams::with_tolerance(0.01));
    assert_eq!(a.triangles.len(), b.triangles.len());
    assert!(a.triangles == b.triangles && a.positions == b.positions);
    assert_eq!(ra.max_deviation, rb.max_deviation);
}

#[test]
fn hausdorff_of_offset_plates_is_the_offset() {
    let a = grid_plate(4.0, 8);
    let mut b = grid_plate(4.0, 3);
    b.transform_positions(|p| p + Vec3::new(0.0, 0.0, 0.3));
    let h = hausdorff(&a, &b, 0.1);
    assert!(
        (h.max - 0.3).abs() < 1e-6 && (h.rms - 0.3).abs() < 1e-6,
        "{h:?}"
    );
    // One plate shifted sideways by 1 mm: the far strips are at distance 1 in both directions.
    let mut c = grid_plate(4.0, 5);
    c.transform_positions(|p| p + Vec3::new(1.0, 0.0, 0.0));
    let h = hausdorff(&a, &c, 0.1);
    assert!(
        (h.a_to_b - 1.0).abs() < 1e-6 && (h.b_to_a - 1.0).abs() < 1e-6,
        "{h:?}"
    );
}

#[test]
fn invalid_params_are_rejected() {
    let input = grid_plate(1.0, 2);
    let err = decimate(&input, &DecimateParams::with_tolerance(-1.0), &NoProgress).unwrap_err();
    assert!(err.to_string().contains("tolerance"), "{err}");
}

#[test]
fn bed_plane_stays_exactly_flat_and_nothing_goes_below() {
    let input = cube_on_bed();
    let bed_in = bed_area(&input);
    assert!((bed_in - 36.0).abs() < 1e-6, "bed area {bed_in}");
    let (out, r) = run(&input, &DecimateParams::with_tolerance(0.01));
    assert!(r.reduction >= 0.5, "{r:?}");
    let lowest = out.positions.iter().fold(f32::INFINITY, |a, p| a.min(p.z));
    assert_eq!(lowest, 0.0, "a vertex went below the bed");
    // The whole bed face is still made of triangles exactly on z = 0, and no other triangle
    // touches the bed except along its outline.
    let bed_out = bed_area(&out);
    assert!((bed_out - 36.0).abs() < 1e-6, "bed area {bed_out}");
    for p in out.positions.iter().filter(|p| p.z == 0.0) {
        assert!(p.x >= -1e-6 && p.x <= 6.0 + 1e-6 && p.y >= -1e-6 && p.y <= 6.0 + 1e-6);
    }
    assert!(check(&out, &CheckParams::default()).print_ready);
}

/// The collapse checks run in parallel batches and the preparation is parallel too; the result
/// must not depend on how many threads run them (same triangles, same positions, bit for bit).
#[test]
fn result_does_not_depend_on_thread_count() {
    let input = textured_cube(4.0, 24, 0.3, 2.0, 0.5);
    let params = DecimateParams::with_tolerance(0.01);
    let in_pool = |threads: usize| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .expect("thread pool")
            .install(|| run(&input, &params))
    };
    let (one, r1) = in_pool(1);
    let (three, r3) = in_pool(3);
    assert!(r1.collapses > 500, "{r1:?}");
    assert_eq!(one.triangles, three.triangles);
    assert_eq!(one.positions, three.positions);
    assert_eq!(r1.max_deviation, r3.max_deviation);
    assert_eq!(r1.collapses, r3.collapses);
}

/// The shared GT2 pulley at 0.01 mm: its flanks are slivers (up to 7 mm long, 0.025 mm wide),
/// where the collapse loop's consistency check (debug builds), re-evaluating the tracked bounds
/// with the loop's `f32` distance kernel, flagged correct bounds ("an input sample lost or out of
/// bounds"). Fails in a debug build with that check; the result is measured independently too.
#[test]
fn pulley_slivers_keep_the_tracked_bound_consistent() {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../../shared/models/gt2_pulley_20t.stl"
    );
    let m = solidtex_stl::read_stl(std::path::Path::new(path)).expect("the shared pulley model");
    let tol = 0.01;
    let (out, r) = run(&m, &DecimateParams::with_tolerance(tol));
    assert!(r.reduction >= 0.5, "reduction {}", r.reduction);
    assert!(r.max_deviation <= tol as f64, "{r:?}");
    let exact = hausdorff(&out, &m, 0.2);
    assert!(exact.max <= tol as f64, "{exact:?}");
}

/// The RMS is of upper bounds, but never above the maximum: on a real model whose thin walls
/// leave some input vertices' descents in far local minima (the shared honeycomb vase), those
/// samples enter the RMS at their exact distance (it was 0.17 mm against a maximum of
/// 0.0084 mm before). Checked against the exact RMS of an independent measure as well.
#[test]
fn rms_stays_below_the_maximum_on_a_thin_walled_model() {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../../shared/models/curved_honeycomb_vase.stl"
    );
    let m = solidtex_stl::read_stl(std::path::Path::new(path)).expect("the shared vase model");
    let tol = 0.01;
    let (out, r) = decimate(&m, &DecimateParams::with_tolerance(tol), &NoProgress).unwrap();
    assert!(r.max_deviation <= tol as f64);
    assert!(
        r.rms_deviation <= r.max_deviation,
        "RMS {} above the maximum {}",
        r.rms_deviation,
        r.max_deviation
    );
    let exact = hausdorff(&out, &m, 0.2);
    assert!(
        r.rms_deviation <= 10.0 * exact.rms.max(1e-6),
        "RMS {} against the exact {}",
        r.rms_deviation,
        exact.rms
    );
}

/// The phases a run reports, with their totals and the sum of their advances.
#[derive(Default)]
struct Recorded(std::sync::Mutex<Vec<(String, Option<u64>, u64)>>);

impl solidtex_mesh::Progress for Recorded {
    fn phase(&self, name: &str, total: Option<u64>) {
        self.0.lock().unwrap().push((name.to_owned(), total, 0));
    }

    fn advance(&self, n: u64) {
        let mut phases = self.0.lock().unwrap();
        let last = phases.last_mut().expect("an advance inside a phase");
        last.2 += n;
        // Never past the total: the bar would stop short of its end before the phase does.
        assert!(last.1.is_none_or(|t| last.2 <= t), "{last:?}");
    }
}

/// The collapse bar ends full when the tolerance stops the loop (audit19 F5: it ended at the
/// share of the triangles removed, about 36 % on the scales cube), in one piece and in chunks
/// (above two chunks of 32 768 triangles), and is started once per pass.
#[test]
fn the_collapse_bar_ends_at_its_total() {
    for (segments, rings) in [(128, 64), (256, 140)] {
        let input = uv_sphere(Vec3::ZERO, 10.0, segments, rings);
        let rec = Recorded::default();
        let (out, r) = decimate(&input, &DecimateParams::with_tolerance(0.02), &rec)
            .expect("decimation succeeds");
        // Stopped by the tolerance (there is no target), with enough collapses to advance the
        // bar, not all the way.
        assert!(
            r.reduction > 0.3 && r.triangles_out > 1000,
            "{} → {}",
            input.triangles.len(),
            out.triangles.len()
        );
        let phases = rec.0.into_inner().unwrap();
        let bars: Vec<_> = phases.iter().filter(|p| p.1.is_some()).collect();
        assert_eq!(bars.len(), r.attempts as usize, "{phases:?}");
        for (name, total, done) in bars {
            assert_eq!(name, "decimate: collapse");
            assert_eq!(Some(*done), *total, "{phases:?}");
        }
    }
}

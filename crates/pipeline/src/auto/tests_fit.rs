//! The fitted edge length (audit14 B2) and the centred wood frame (audit14 B9).

use serde_json::json;
use solidtex_mesh::primitives::{box_mesh, cylinder, uv_sphere};
use solidtex_mesh::{Mesh, NoProgress, Vec3, hausdorff::hausdorff};

use super::*;
use crate::stage::StageOp;
use crate::stages::remesh::RemeshParams;
use crate::{Pipeline, Stage};

/// The phase names a run reports.
#[derive(Default)]
struct Phases(std::sync::Mutex<Vec<String>>);

impl Progress for Phases {
    fn phase(&self, name: &str, _: Option<u64>) {
        self.0.lock().unwrap().push(name.to_owned());
    }
}

fn fff() -> AutoParams {
    AutoParams::new(Process::Fff.profile())
}

/// A 3 mm high wheel of radius 5 mm with 24 rounded teeth 0.6 mm from root to tip
/// (`r = 5 + 0.3 sin 24θ`): tips of radius ≈ 0.15 mm, finer than the scales' 0.66 mm edges.
/// Facets about 0.065 × 0.0625 mm (no needles), turning at most 25° at the tips (under the
/// remesh's 45° feature angle: a smooth curve, as a CAD export gives it).
fn toothed_wheel() -> Mesh {
    let mut m = cylinder(5.0, 3.0, 480, 48);
    for p in &mut m.positions {
        let r = (p.x * p.x + p.y * p.y).sqrt();
        if r > 1e-3 {
            let theta = p.y.atan2(p.x);
            let scale = (5.0 + 0.3 * (24.0 * theta).sin()) / r;
            p.x *= scale;
            p.y *= scale;
        }
    }
    m
}

/// The surface's largest distance from `input` after a remesh at `l`, measured by sampling
/// both surfaces every 0.02 mm (not the remesher's own measure).
fn deviation_at(input: &Mesh, l: f64) -> f64 {
    let out = RemeshParams::new(l as f32)
        .run(input.clone(), &NoProgress)
        .expect("remeshed");
    hausdorff(input, &out.mesh, 0.02).max
}

#[test]
fn the_edge_length_is_fitted_to_fine_teeth_and_the_pattern_rule_alone_loses_them() {
    let scales = json!({"kind": "scales", "size": 3, "height": 0.6});
    let wheel = toothed_wheel();
    let allowed = DEVIATION_PER_RELIEF * 0.6;
    // The old rule: 0.22 × 3 mm, whatever the part.
    let (_, old) = texture_pipeline(&scales, &fff()).unwrap();
    assert_eq!(old.edge_length, 0.66);
    let lost = deviation_at(&wheel, old.edge_length);
    assert!(lost > allowed, "the old rule kept the teeth: {lost} mm");

    let mut trials = 0;
    let (doc, c) = fit_to_detail(
        &scales,
        &fff(),
        &wheel,
        10_000_000,
        &mut |_| trials += 1,
        &NoProgress,
    )
    .unwrap();
    let fit = c.detail.as_ref().expect("fitted");
    assert!(fit.kept && !fit.planar, "{:?} {:?}", fit.limit, fit.trials);
    assert!(
        c.edge_length < 0.66 && c.edge_length >= 0.2,
        "{}",
        c.edge_length
    );
    assert_eq!(trials, fit.trials.len());
    assert_eq!(doc["stages"][1]["edge_length"], c.edge_length);
    assert!(
        c.edge_length_rule
            .starts_with("fitted to the part's detail"),
        "{}",
        c.edge_length_rule
    );
    assert!(c.warnings.is_empty(), "{:?}", c.warnings);
    // Independently: the chosen length keeps the teeth within the share of the relief.
    let kept = deviation_at(&wheel, c.edge_length);
    assert!(kept <= allowed, "at {} mm: {kept} mm", c.edge_length);
    // One verdict: the remesh stage alone warns at this length (its threshold is a quarter of
    // the edge length), the record the run continues from does not.
    let alone = Stage::Remesh(RemeshParams::new(c.edge_length as f32))
        .op()
        .run(wheel.clone(), &NoProgress)
        .unwrap();
    let warned = |m: &serde_json::Map<String, serde_json::Value>| {
        m.get("warnings")
            .and_then(|w| w.as_array())
            .is_some_and(|w| {
                w.iter().any(|w| {
                    w.as_str()
                        .is_some_and(|w| w.starts_with(detail::REMESH_DEVIATION_WARNING))
                })
            })
    };
    assert!(warned(&alone.metrics), "{:?}", alone.metrics);
    let head = fit
        .head
        .as_ref()
        .expect("the run continues from the chosen trial");
    let (json, record) = head.stages.last().unwrap();
    assert_eq!(json["stage"], "remesh");
    let dev = record.metrics["max_deviation"].as_f64().unwrap();
    assert!(dev > 0.25 * c.edge_length && dev <= allowed, "{dev}");
    assert!(!warned(&record.metrics), "{:?}", record.metrics);
}

#[test]
fn a_given_edge_length_is_never_changed_and_a_plain_box_needs_no_trial() {
    let scales = json!({"kind": "scales", "size": 3, "height": 0.6});
    let given = AutoParams {
        edge_length: Some(0.66),
        ..fff()
    };
    let mut trials = 0;
    let on_trial = &mut |_: &Trial| trials += 1;
    let (_, c) = fit_to_detail(
        &scales,
        &given,
        &toothed_wheel(),
        10_000_000,
        on_trial,
        &NoProgress,
    )
    .unwrap();
    assert_eq!((c.edge_length, trials), (0.66, 0));
    assert!(c.detail.is_none());
    let block = box_mesh(Vec3::ZERO, Vec3::new(20.0, 10.0, 5.0), 3);
    assert!(piecewise_planar(&block, 45.0));
    assert!(!piecewise_planar(&toothed_wheel(), 45.0));
    let on_trial = &mut |_: &Trial| trials += 1;
    let (_, c) = fit_to_detail(&scales, &fff(), &block, 10_000_000, on_trial, &NoProgress).unwrap();
    assert_eq!((c.edge_length, trials), (0.66, 0));
    assert!(c.detail.unwrap().planar);
}

/// When the budget stops the fit, the warning gives the `--edge-length` that would keep it.
#[test]
fn a_part_finer_than_the_budget_allows_is_warned_in_the_commands_flags() {
    let scales = json!({"kind": "scales", "size": 3, "height": 0.6});
    let wheel = toothed_wheel();
    // 0.66 mm makes 1.4 k triangles here; the next length tried (0.38 mm) would be 4 k.
    let (_, c) = fit_to_detail(&scales, &fff(), &wheel, 2_000, &mut |_| {}, &NoProgress).unwrap();
    let fit = c.detail.as_ref().unwrap();
    assert!(
        !fit.kept && fit.limit == Some(Limit::Budget),
        "{:?} {:?}",
        fit.limit,
        fit.trials
    );
    assert_eq!(c.edge_length, 0.66);
    let w = c.warnings.last().expect("warned");
    assert!(
        w.contains("--max-triangles 2000") && w.contains("--edge-length 0."),
        "{w}"
    );
    // The suggestion lies past the budget just named: it is not called a fix.
    assert!(
        w.contains("keeping it would need about --edge-length 0.")
            && !w.contains("would probably keep"),
        "{w}"
    );
}

#[test]
fn the_next_length_follows_the_chords_law_within_bounds() {
    let t = |l: f64, d: f64| Trial {
        edge_length: l,
        max_deviation: d,
        new_self_intersecting_pairs: 0,
        triangles: 0,
        seconds: 0.0,
    };
    // 4× the allowed deviation: √(1/4) · 0.9 = 0.45, at least half.
    assert_eq!(next_edge_length(&t(0.66, 0.6), 0.15), 0.33);
    // Just over: at most 0.85 of it.
    assert_eq!(next_edge_length(&t(0.66, 0.16), 0.15), 0.56);
    // Kept but crossed itself: 5 % finer.
    let crossed = Trial {
        new_self_intersecting_pairs: 2,
        ..t(0.26, 0.05)
    };
    assert_eq!(next_edge_length(&crossed, 0.15), 0.24);
    // The warning's suggestion scales linearly: the teapot's 0.2 mm trial at 0.123 mm against
    // 0.1 (audit25 F5: the square root's 0.16 gave 0.105) is 0.9 · 0.1 / 0.123 = 0.73 of it.
    assert_eq!(suggested_edge_length(&t(0.2, 0.123), 0.1), 0.14);
    assert_eq!(suggested_edge_length(&t(0.66, 0.6), 0.15), 0.19);
    assert_eq!(suggested_edge_length(&t(0.66, 0.16), 0.15), 0.55);
}

/// Runs the texture stage of `doc` on `mesh`.
pub(super) fn textured(doc: &serde_json::Value, mesh: &Mesh) -> Mesh {
    let pipeline = Pipeline::from_value(doc.clone()).unwrap();
    let stage = pipeline
        .stages
        .iter()
        .find(|s| matches!(s, Stage::Texture(_)))
        .unwrap();
    stage.op().run(mesh.clone(), &NoProgress).unwrap().mesh
}

#[test]
fn wood_is_centred_on_the_part_so_a_moved_part_gets_the_same_rings() {
    let wood = json!({"kind": "wood", "spacing": 3, "width": 1.2, "depth": 0.4});
    let part = box_mesh(Vec3::ZERO, Vec3::new(20.0, 16.0, 8.0), 40);
    let shift = Vec3::new(100.0, 100.0, 0.0);
    let mut moved = part.clone();
    for p in &mut moved.positions {
        *p += shift;
    }
    let given = AutoParams {
        edge_length: Some(0.5),
        ..fff()
    };
    let doc_for = |mesh: &Mesh| {
        let (pattern, origin) = centre_on_part(&wood, mesh);
        (texture_pipeline(&pattern, &given).unwrap().0, origin)
    };
    let (doc_a, origin_a) = doc_for(&part);
    let (doc_b, origin_b) = doc_for(&moved);
    assert_eq!(origin_a, Some([10.0, 8.0, 0.0]));
    assert_eq!(origin_b, Some([110.0, 108.0, 0.0]));
    let (a, b) = (textured(&doc_a, &part), textured(&doc_b, &moved));
    let max_gap = |x: &Mesh, y: &Mesh| {
        x.positions
            .iter()
            .zip(&y.positions)
            .map(|(p, q)| (*q - shift - *p).length())
            .fold(0.0f32, f32::max)
    };
    assert!(max_gap(&a, &b) < 1e-4, "{}", max_gap(&a, &b));
    // In the world frame (the old behaviour) the moved part's rings differ.
    let (world, _) = texture_pipeline(&wood, &given).unwrap();
    let gap = max_gap(&textured(&world, &part), &textured(&world, &moved));
    assert!(gap > 0.05, "{gap}");
    // A frame of the user's own is kept; other patterns stay in the world frame.
    let own = json!({"kind": "wood", "spacing": 3, "depth": 0.4, "frame": {"origin": [1, 2, 3]}});
    assert_eq!(centre_on_part(&own, &moved), (own.clone(), None));
    let dots = json!({"kind": "dots", "diameter": 4, "height": 0.5, "spacing": 5});
    assert_eq!(centre_on_part(&dots, &moved).1, None);
}

/// A process whose floor (half its 1 mm line) sits above the length that keeps the teeth: the
/// fit tries the floor itself once, never below it, and warns in the floor's terms.
#[test]
fn the_fit_stops_at_the_process_floor_after_one_try_there() {
    let scales = json!({"kind": "scales", "size": 3, "height": 0.6});
    let wheel = toothed_wheel();
    let coarse = AutoParams::new(ProcessProfile {
        lateral_resolution: 1.0,
        ..Process::Fff.profile()
    });
    assert_eq!(edge_length_floor(&coarse.process), 0.5);
    let mut seen = Vec::new();
    let on_trial = &mut |t: &Trial| seen.push(t.edge_length);
    let (doc, c) =
        fit_to_detail(&scales, &coarse, &wheel, 10_000_000, on_trial, &NoProgress).unwrap();
    let fit = c.detail.as_ref().unwrap();
    assert_eq!(
        fit.limit,
        Some(Limit::Floor),
        "{:?} {:?}",
        fit.limit,
        fit.trials
    );
    assert!(!fit.kept);
    // 0.66 lost the teeth; the chords' law asks for about 0.38, under the floor: 0.5 instead.
    assert_eq!(seen, [0.66, 0.5]);
    assert_eq!(c.edge_length, 0.5);
    assert_eq!(doc["stages"][1]["edge_length"], 0.5);
    assert!(
        fit.suggested.is_some_and(|l| l < 0.5),
        "{:?} {:?}",
        fit.limit,
        fit.trials
    );
    let w = c.warnings.last().expect("warned");
    assert!(
        w.contains("at 0.5 mm") && w.contains("under half the process's lateral resolution"),
        "{w}"
    );
    // Independently of the remesher's measure: 0.5 mm really loses more than the share.
    let lost = deviation_at(&wheel, 0.5);
    assert!(lost > DEVIATION_PER_RELIEF * 0.6, "{lost}");
}

/// A sphere (r 10 mm) from 4 mm with a share no length of this run keeps: four remeshes, each
/// finer, then the fit stops on its trial limit with the best one.
#[test]
fn the_fit_runs_at_most_four_trial_remeshes() {
    let sphere = uv_sphere(Vec3::ZERO, 10.0, 64, 32);
    let doc = json!({"stages": [{"stage": "remesh", "edge_length": 4.0}]});
    let params = FitParams {
        relief: 0.0004,
        min_edge_length: 0.01,
        // Admits a fifth remesh (0.25 mm, ~46 k triangles), not a sixth: without the limit the
        // fit would go on.
        max_triangles: 100_000,
    };
    let mut seen = Vec::new();
    let phases = Phases::default();
    let fit = fit_edge_length(
        &doc,
        &sphere,
        4.0,
        &params,
        &mut |t| seen.push(t.edge_length),
        &phases,
    );
    assert_eq!(
        seen,
        [4.0, 2.0, 1.0, 0.5],
        "{:?} {:?}",
        fit.limit,
        fit.trials
    );
    assert_eq!(fit.trials.len(), 4);
    // audit19 F5: the trials' stages report their phases, each named after its trial (minutes
    // of silence on a large part before).
    let phases = phases.0.into_inner().unwrap();
    for (k, l) in seen.iter().enumerate() {
        let trial = format!("trial remesh {} at {l} mm: remesh: ", k + 1);
        assert!(
            phases.iter().any(|p| p.starts_with(&trial)),
            "{trial} {phases:?}"
        );
    }
    assert_eq!(fit.limit, Some(Limit::Trials));
    assert!(!fit.kept);
    // The best is the finest here (the deviation falls with the length), and the run
    // continues from its remesh.
    assert_eq!(fit.edge_length, 0.5);
    let head = fit.head.as_ref().expect("head");
    assert_eq!(head.mesh.triangle_count(), fit.trials[3].triangles);
}

/// audit21 F15: when every trial remesh made crossings, the fit says so with each trial's
/// count (the command then refuses before texturing); one clean trial, chosen, says nothing.
#[test]
fn every_trial_crossing_is_said_one_clean_trial_is_not() {
    let trial = |edge_length: f64, pairs: u64| Trial {
        edge_length,
        max_deviation: 0.01,
        new_self_intersecting_pairs: pairs,
        triangles: 1000,
        seconds: 0.1,
    };
    let mut fit = DetailFit {
        allowed_deviation: 0.05,
        edge_length: 0.48,
        kept: false,
        planar: false,
        trials: vec![trial(0.66, 102), trial(0.54, 147), trial(0.48, 61)],
        limit: None,
        suggested: None,
        head: None,
    };
    let said = fit.every_trial_crosses().expect("a refusal");
    assert!(
        said.contains("pairs at 0.66 mm: 102, 0.54 mm: 147, 0.48 mm: 61)"),
        "{said}"
    );
    fit.trials[2].new_self_intersecting_pairs = 0;
    fit.kept = true;
    assert_eq!(fit.every_trial_crosses(), None);
    // A planar part has no trials: nothing to say.
    fit.trials.clear();
    assert_eq!(fit.every_trial_crosses(), None);
}

//! Two-phase mode (`DecimateParams::two_phase`): an uncertified prepass, then the certified
//! decimator on its result. Measured no faster than the direct path on the benchmark cubes (see
//! `docs/decimate.md`, "Two-phase mode"), so it is off by default.
//!
//! The certified loop's cost per collapse grows with the input's resolution under the output
//! (input samples per output triangle, input triangles crossed by an output edge), so the late
//! collapses on a fine input are the expensive ones. Here the prepass takes the input down to a
//! quarter of its triangles with the same topology, shape, feature and bed rules, tracking the
//! input vertices on its result but locating only the new vertices on the input (no edge or
//! interior certificates), its result `A` is measured against the input (`h₁`), and one
//! certified pass reduces `A` within `tol − h₁`. The Hausdorff distance obeys the triangle
//! inequality, so the output is within `tol` of the input; it is measured against the input all
//! the same (that measure is the report's), and anything that misses (the prepass too far, the
//! measure above the tolerance, a new defect) leaves the decision to the direct path.

use solidtex_mesh::intersect::self_intersections_with;
use solidtex_mesh::topology::analyze;
use solidtex_mesh::{Mesh, Progress};

use crate::collapse::{self, Input, Outcome, Rejected};
use crate::measure::Seeds;
use crate::table::NONE;
use crate::{
    DecimateParams, DecimateReport, FIRST_BUDGET, Mode, Stage, Verifier, reduction, settings,
};

/// The prepass stops once this share of the input's triangles is left.
const PREPASS_RATIO: f64 = 0.25;
/// The prepass's budget, a share of the tolerance: for the input vertices tracked on the
/// prepass result, and for the mean plane distance of the quadric pre-filter.
const PREPASS_BUDGET: f64 = 0.3;
/// The prepass result is measured with this share of the tolerance as the measure's own
/// tolerance: its maximum is exact above half of it.
const PREPASS_MEASURE: f64 = 0.5;
/// Largest share of the tolerance the prepass may take; beyond it the direct path runs.
const PREPASS_MAX: f64 = 0.5;

/// The uncertified prepass on the (ordered) input.
pub(crate) fn prepass(
    mesh: &Mesh,
    input: &Input,
    params: &DecimateParams,
    target: usize,
    progress: &dyn Progress,
) -> Outcome {
    let tol = params.tolerance as f64;
    let stop = target.max((PREPASS_RATIO * mesh.triangles.len() as f64).ceil() as usize);
    let s = collapse::Settings {
        certify: false,
        ..settings(params, tol, stop, PREPASS_BUDGET, false)
    };
    let frozen = vec![false; mesh.positions.len()];
    collapse::run(mesh, input, s, &frozen, progress)
}

/// Measures the prepass result `pre`, decimates it within the tolerance left (one certified
/// pass) and measures the output against the stage's input; `None` if anything misses.
pub(crate) fn finish(
    stage: &Stage,
    pre: Outcome,
    progress: &dyn Progress,
) -> Option<(Mesh, DecimateReport)> {
    let tol = stage.tol;
    progress.phase("decimate: prepass measure", None);
    let verify = Verifier {
        tol: PREPASS_MEASURE * tol,
        ..stage.verify
    };
    let (m1, side) = rayon::join(
        || verify.measure_seeded(&pre, stage.input),
        || Input::new(&pre.mesh),
    );
    let h1 = m1.report.max;
    if h1.is_nan() || h1 > PREPASS_MAX * tol {
        return None;
    }
    if stage.input_closed && !side.table.is_closed() && !analyze(&pre.mesh).watertight {
        return None;
    }
    // One certified pass on the prepass result within `tol − h₁` (a little below, for the
    // rounding to `f32`); it is measured against the stage's input directly, and a miss leaves
    // the decision to the direct path (which can repeat passes).
    let params = DecimateParams {
        tolerance: ((tol - h1) * (1.0 - 1e-6)) as f32,
        ..stage.params.clone()
    };
    let s = settings(
        &params,
        params.tolerance as f64,
        stage.target,
        FIRST_BUDGET,
        false,
    );
    let frozen = vec![false; pre.mesh.positions.len()];
    let out = collapse::run(&pre.mesh, &side, s, &frozen, progress);
    progress.phase("decimate: measure", None);
    let out = Outcome {
        seeds: compose(&pre, &out),
        ..out
    };
    let m = stage.verify.measure_seeded(&out, stage.input);
    progress.phase("decimate: verify", None);
    let watertight = analyze(&out.mesh).watertight;
    let pairs = self_intersections_with(&out.mesh, &m.bvh);
    progress.phase("decimate: done", None);
    if m.report.max > tol
        || (stage.input_closed && !watertight)
        || (!pairs.is_empty() && !stage.input_intersects())
    {
        return None;
    }
    let report = DecimateReport {
        triangles_in: stage.mesh.triangles.len(),
        triangles_out: out.mesh.triangles.len(),
        reduction: reduction(stage.mesh, &out.mesh),
        tolerance: tol,
        max_deviation: m.report.max,
        rms_deviation: m.report.rms,
        deviation_input_to_output: m.report.b_to_a,
        deviation_output_to_input: m.report.a_to_b,
        bound: h1 + out.bound,
        collapses: pre.collapses + out.collapses,
        rejected: sum(pre.rejected, out.rejected),
        mode: Mode::TwoPhase,
        attempts: 1,
        watertight,
        self_intersections: pairs.len(),
    };
    Some((out.mesh, report))
}

/// Seeds of the measure of the output against the stage's input, through the prepass result:
/// an input vertex starts on the output triangle its prepass triangle's first corner was
/// tracked on, an output vertex or triangle on the input triangle under its prepass anchor.
/// Seeds only decide where the measure's searches start.
fn compose(pre: &Outcome, out: &Outcome) -> Seeds {
    let through = |t: u32| {
        if t == NONE {
            NONE
        } else {
            pre.seeds.face_anchor[t as usize]
        }
    };
    let vertex_face = pre
        .seeds
        .vertex_face
        .iter()
        .map(|&f| {
            if f == NONE {
                NONE
            } else {
                out.seeds.vertex_face[pre.mesh.triangles[f as usize][0] as usize]
            }
        })
        .collect();
    Seeds {
        vertex_face,
        vertex_anchor: out
            .seeds
            .vertex_anchor
            .iter()
            .map(|&t| through(t))
            .collect(),
        face_anchor: out.seeds.face_anchor.iter().map(|&t| through(t)).collect(),
        opp: out.seeds.opp.clone(),
    }
}

/// Rejections of both phases.
fn sum(a: Rejected, b: Rejected) -> Rejected {
    Rejected {
        link: a.link + b.link,
        feature: a.feature + b.feature,
        bed: a.bed + b.bed,
        normal_flip: a.normal_flip + b.normal_flip,
        fold: a.fold + b.fold,
        quality: a.quality + b.quality,
        tolerance_input: a.tolerance_input + b.tolerance_input,
        tolerance_output: a.tolerance_output + b.tolerance_output,
    }
}

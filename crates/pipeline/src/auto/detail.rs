//! Fitting the automatic edge length to the part's own detail (audit14 B2).
//!
//! The pattern alone gives `L` (0.22 × its smallest feature), but a part with details finer
//! than `L` (a pulley's belt teeth, a teapot's lid knob) is cut by the remesh's chords: at the
//! scales' 0.66 mm the GT2 pulley moved by 0.351 mm and the teapot by 0.598 mm, as much as the
//! 0.6 mm relief, with nothing in the command's own terms to say so. [`fit_edge_length`]
//! remeshes the (repaired) input at `L` and, while the measured deviation exceeds
//! [`DEVIATION_PER_RELIEF`] of the relief, at smaller lengths, within the process's floor, the
//! triangle budget and [`MAX_TRIALS`]. The deviation is the remesh stage's own measure (the
//! two-sided distance to the input at samples of both surfaces: a sampled maximum), so the
//! chosen `L` is the one that kept it.
//!
//! The deviation is not smooth in `L`: a detail is either followed or collapsed (the teapot:
//! 0.33 mm from 0.5 down to 0.26 mm, 0.13 mm at 0.2 mm; the gear: 0.58 mm at 0.5, 0.09 mm at
//! 0.4), so no estimate from the input's curvature predicted it (sampled dihedral angles and
//! facet widths were off by 10× either way on the shared models); a trial is the measurement.
//! A piecewise-planar input (every edge either flat or sharper than the remesh's feature
//! angle, which it keeps) is followed exactly and skips the trials.

use serde::Serialize;
use serde_json::Value;
use solidtex_mesh::{Mesh, Progress};

use crate::estimate::planar::planar_crease_deg;
use crate::estimate::triangles_for_edge_length;
use crate::model::{Pipeline, Stage};
use crate::run::{Head, StageRecord};
use crate::stages::remesh::RemeshParams;

/// Largest remesh deviation accepted, per relief height: a shape error a quarter of the relief
/// is small next to the texture that moves the surface by the relief anyway; beyond it a detail
/// as deep as the texture is visibly lost (the teapot's knob at 100 %).
pub const DEVIATION_PER_RELIEF: f64 = 0.25;
/// Remeshes tried at most (the first at the pattern's `L` included): each finer one costs more
/// than all before it, and three steps take `L` from 1 mm to the FFF floor of 0.2 mm.
pub const MAX_TRIALS: usize = 4;

/// Limits of [`fit_edge_length`].
#[derive(Debug, Clone, PartialEq)]
pub struct FitParams {
    /// The pattern's relief (mm).
    pub relief: f64,
    /// Smallest edge length tried (mm): the automatic rule's floor (half the process's lateral
    /// resolution).
    pub min_edge_length: f64,
    /// Largest estimated remesh triangle count tried (the command's `--max-triangles`).
    pub max_triangles: u64,
}

/// One trial remesh.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Trial {
    /// Edge length (mm).
    pub edge_length: f64,
    /// The remeshed surface's largest distance from the input (mm).
    pub max_deviation: f64,
    /// Self-intersecting triangle pairs the remesh made beyond the input's own.
    pub new_self_intersecting_pairs: u64,
    /// Triangles made.
    pub triangles: usize,
    /// Wall time (s).
    pub seconds: f64,
}

impl Trial {
    fn keeps(&self, target: f64) -> bool {
        self.max_deviation <= target && self.new_self_intersecting_pairs == 0
    }
}

/// Why the fit stopped without keeping the shape.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Limit {
    /// The next length would be under the process's floor.
    Floor,
    /// The next length would exceed the triangle budget.
    Budget,
    /// [`MAX_TRIALS`] remeshes ran.
    Trials,
    /// A trial stage failed (the run itself will report it).
    Failed,
}

/// What [`fit_edge_length`] found.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct DetailFit {
    /// The deviation accepted (mm): [`DEVIATION_PER_RELIEF`] × the relief; a limit, not a
    /// measure (the trials' `max_deviation` are measured; audit17 E5).
    pub allowed_deviation: f64,
    /// The edge length to use (mm): the first trial that kept the shape, else the best one.
    pub edge_length: f64,
    /// Whether that length keeps the remesh within `allowed_deviation` (and adds no crossings).
    pub kept: bool,
    /// The input is piecewise planar: no trial was needed.
    pub planar: bool,
    /// The remeshes tried, in order.
    pub trials: Vec<Trial>,
    /// Why the fit stopped short (when not kept).
    pub limit: Option<Limit>,
    /// The edge length that would probably keep the shape (mm), extrapolated from the best
    /// trial by the chords' `L²` law, when not kept.
    pub suggested: Option<f64>,
    /// The repair and the remesh at `edge_length` as the pipeline runs them (whenever a trial
    /// ran): the run continues from there instead of remeshing again
    /// ([`Plan::run_from`](crate::Plan::run_from)). The remesh record carries no deviation
    /// warning of its own: the fit's verdict (the choice's rule or warning) is the one.
    #[serde(skip)]
    pub head: Option<Head>,
}

impl DetailFit {
    /// The trial at the chosen edge length.
    pub fn chosen(&self) -> Option<&Trial> {
        self.trials
            .iter()
            .find(|t| t.edge_length == self.edge_length)
    }

    /// When every trial remesh made self-intersections (the chosen one is the best, so it
    /// did too), a sentence saying so with each trial's count: no texture on such a surface
    /// can pass the final check, which would refuse it only after the texture and the
    /// decimation (audit21 F15: a tilted vase, a minute of work for nothing). `None` otherwise.
    pub fn every_trial_crosses(&self) -> Option<String> {
        let chosen = self.chosen()?;
        if chosen.new_self_intersecting_pairs == 0 {
            return None;
        }
        let tried: Vec<String> = self
            .trials
            .iter()
            .map(|t| format!("{} mm: {}", t.edge_length, t.new_self_intersecting_pairs))
            .collect();
        Some(format!(
            "every trial remesh of the part crosses itself (new self-intersecting triangle \
             pairs at {}), so no texture on it can be print-ready",
            tried.join(", ")
        ))
    }
}

/// Remeshes `mesh` as `doc` (a [`texture_pipeline`](super::texture_pipeline) document) would,
/// starting at its `edge_length`, and lowers the length while the remesh moves the surface by
/// more than [`DEVIATION_PER_RELIEF`] of the relief. `doc`'s leading repair stage, if any,
/// runs once first, as in the pipeline. `progress` sees the stages' phases, named after the
/// trial they belong to ([`Labelled`]): the trials can take minutes on a large part.
pub fn fit_edge_length(
    doc: &Value,
    mesh: &Mesh,
    edge_length: f64,
    params: &FitParams,
    on_trial: &mut dyn FnMut(&Trial),
    progress: &dyn Progress,
) -> DetailFit {
    let target = DEVIATION_PER_RELIEF * params.relief;
    let mut fit = DetailFit {
        allowed_deviation: target,
        edge_length,
        kept: true,
        planar: false,
        trials: Vec::new(),
        limit: None,
        suggested: None,
        head: None,
    };
    let label = |what: String| Labelled {
        inner: progress,
        what,
    };
    let (repaired, repair_record) = match repaired(doc, mesh, &label("before the trials".into())) {
        Some(m) => m,
        None => {
            fit.kept = false;
            fit.limit = Some(Limit::Failed);
            return fit;
        }
    };
    if piecewise_planar(&repaired, RemeshParams::new(1.0).feature_angle as f64) {
        fit.planar = true;
        return fit;
    }
    let area = repaired.area();
    let mut l = edge_length;
    // The best trial so far (index) with its stage and output: the run continues from it.
    let mut best: Option<(usize, (Value, StageRecord, Mesh))> = None;
    loop {
        let what = format!("trial remesh {} at {l} mm", fit.trials.len() + 1);
        let Some((trial, stage)) = remesh_trial(&repaired, l, &label(what)) else {
            fit.limit = Some(Limit::Failed);
            break;
        };
        let keeps = trial.keeps(target);
        if best
            .as_ref()
            .is_none_or(|(i, _)| better(&trial, &fit.trials[*i], target))
        {
            best = Some((fit.trials.len(), stage));
        }
        let next = next_edge_length(&trial, target);
        on_trial(&trial);
        fit.trials.push(trial);
        if keeps {
            break;
        }
        if fit.trials.len() >= MAX_TRIALS {
            fit.limit = Some(Limit::Trials);
            break;
        }
        if next < params.min_edge_length {
            // One last try at the floor itself, unless that was this one.
            if l <= params.min_edge_length {
                fit.limit = Some(Limit::Floor);
                break;
            }
            l = params.min_edge_length;
        } else {
            l = next;
        }
        if triangles_for_edge_length(area, l) > params.max_triangles as f64 {
            fit.limit = Some(Limit::Budget);
            break;
        }
    }
    let Some((i, (json, mut record, out))) = best else {
        fit.kept = false;
        return fit;
    };
    let chosen = &fit.trials[i];
    fit.edge_length = chosen.edge_length;
    fit.kept = chosen.keeps(target);
    if fit.kept {
        fit.limit = None;
    } else {
        fit.suggested = Some(suggested_edge_length(chosen, target));
    }
    // The fit's verdict on the deviation (the choice's rule, or its warning in the command's
    // flags) replaces the stage's own: its threshold is a share of the edge length, not of the
    // relief, so it contradicted an accepted fit (a teapot at 0.2 mm: 22 % of the relief, "0.67
    // of the edge length ... an edge_length of about 0.075 mm follows them").
    drop_deviation_warning(&mut record);
    fit.head = Some(Head {
        stages: repair_record.into_iter().chain([(json, record)]).collect(),
        mesh: out,
    });
    fit
}

/// Whether trial `a` is a better choice than `b`: it keeps the shape (the fit stops at the
/// first that does), else it adds no crossings where `b` does (they fail the final check),
/// else it moves the surface less. Ties keep the earlier (coarser, cheaper) one.
fn better(a: &Trial, b: &Trial, target: f64) -> bool {
    if a.keeps(target) != b.keeps(target) {
        return a.keeps(target);
    }
    let key = |t: &Trial| (t.new_self_intersecting_pairs > 0, t.max_deviation);
    key(a).partial_cmp(&key(b)) == Some(std::cmp::Ordering::Less)
}

/// How the remesh stage's deviation warning begins (crates/pipeline/src/stages/remesh.rs);
/// a test checks that the stage still words it so.
pub(super) const REMESH_DEVIATION_WARNING: &str = "the remeshed surface lies up to";

/// Removes the remesh stage's deviation warning from its record (its other warnings stay).
fn drop_deviation_warning(record: &mut StageRecord) {
    let Some(Value::Array(list)) = record.metrics.get_mut("warnings") else {
        return;
    };
    list.retain(|w| {
        !w.as_str()
            .is_some_and(|w| w.starts_with(REMESH_DEVIATION_WARNING))
    });
    if list.is_empty() {
        record.metrics.remove("warnings");
    }
}

/// The next length to try after `trial`: chords of length `L` on a radius `r` stand off by
/// `L²/8r`, so the deviation scales as `L²`; 0.9 of that length for margin, between half and
/// 0.85 of `L` (a collapsed detail does not follow the law: at least a real step), rounded
/// down to two significant digits. A length whose remesh crossed itself (but kept the shape)
/// moves by 5 %: another length meshes that spot differently.
pub fn next_edge_length(trial: &Trial, target: f64) -> f64 {
    let ratio = if trial.max_deviation <= target {
        0.95
    } else {
        (0.9 * (target / trial.max_deviation).sqrt()).clamp(0.5, 0.85)
    };
    finer(trial.edge_length, ratio)
}

/// `l · ratio` (`ratio < 1`) rounded down to two digits, unless that rounding reaches `l`.
fn finer(l: f64, ratio: f64) -> f64 {
    let next = super::round_down_2(l * ratio);
    if next < l { next } else { l * ratio }
}

/// The edge length the warning suggests after the fit gave up at `trial`: its deviation
/// scaled down *linearly* with the edge length (`0.9 · target / deviation`, at most 0.85 and
/// at least 0.3 of it), where the trials' own step takes the square root. Details finer than
/// the edge length (a teapot's spout tip, a lid's seam) are cut by chords whose depth falls
/// with `L` rather than `L²`: audit25 F5 followed the square-root suggestion (0.2 → 0.16 mm
/// on the teapot, marble 2 / 0.4) and got 26 % of the relief against the 25 % it promised.
pub fn suggested_edge_length(trial: &Trial, target: f64) -> f64 {
    let ratio = if trial.max_deviation <= target {
        0.95
    } else {
        (0.9 * target / trial.max_deviation).clamp(0.3, 0.85)
    };
    finer(trial.edge_length, ratio)
}

/// `mesh` after `doc`'s first stage when that is a repair (as the pipeline gives it to the
/// remesh), with that stage's JSON and record, else a copy; `None` when the repair fails (the
/// run will say why).
fn repaired(
    doc: &Value,
    mesh: &Mesh,
    progress: &dyn Progress,
) -> Option<(Mesh, Option<(Value, StageRecord)>)> {
    let pipeline = Pipeline::from_value(doc.clone()).ok()?;
    match pipeline.stages.first() {
        Some(stage @ Stage::Repair(_)) => {
            let (record, out) = run_stage(stage, mesh, progress)?;
            Some((out, Some((serde_json::to_value(stage).ok()?, record))))
        }
        _ => Some((mesh.clone(), None)),
    }
}

/// The remesh stage at `l` on `mesh`: the trial's figures, and the stage's JSON, record and
/// output mesh.
fn remesh_trial(
    mesh: &Mesh,
    l: f64,
    progress: &dyn Progress,
) -> Option<(Trial, (Value, StageRecord, Mesh))> {
    let stage = Stage::Remesh(RemeshParams::new(l as f32));
    let (record, out) = run_stage(&stage, mesh, progress)?;
    let metric = |k: &str| record.metrics.get(k).and_then(Value::as_f64);
    let pairs = metric("self_intersecting_pairs").unwrap_or(0.0);
    let input_pairs = metric("input_self_intersecting_pairs").unwrap_or(0.0);
    let trial = Trial {
        edge_length: l,
        max_deviation: metric("max_deviation")?,
        new_self_intersecting_pairs: (pairs - input_pairs).max(0.0) as u64,
        triangles: out.triangle_count(),
        seconds: record.seconds,
    };
    Some((trial, (serde_json::to_value(&stage).ok()?, record, out)))
}

/// A [`Progress`] that names each phase after what it is part of: "trial remesh 2 at 0.56 mm:
/// remesh: iterate".
struct Labelled<'a> {
    inner: &'a dyn Progress,
    what: String,
}

impl Progress for Labelled<'_> {
    fn phase(&self, name: &str, total: Option<u64>) {
        self.inner.phase(&format!("{}: {name}", self.what), total);
    }

    fn advance(&self, n: u64) {
        self.inner.advance(n);
    }
}

/// Runs one stage as the pipeline's runner does: its record and output mesh.
fn run_stage(stage: &Stage, mesh: &Mesh, progress: &dyn Progress) -> Option<(StageRecord, Mesh)> {
    let start = std::time::Instant::now();
    let out = stage.op().run(mesh.clone(), progress).ok()?;
    let seconds = start.elapsed().as_secs_f64();
    Some(StageRecord::finished(
        stage,
        seconds,
        mesh.triangle_count(),
        out,
    ))
}

/// Whether `mesh` is made of flat faces meeting at creases sharper than `feature_angle_deg`
/// (creases the remesh keeps), each face on its plane: then the remesh follows it exactly. The
/// plan's planar test ([`planar_crease_deg`]); anything else (open or unwelded edges included)
/// is not proven planar.
pub fn piecewise_planar(mesh: &Mesh, feature_angle_deg: f64) -> bool {
    planar_crease_deg(mesh).is_some_and(|crease| crease > feature_angle_deg)
}

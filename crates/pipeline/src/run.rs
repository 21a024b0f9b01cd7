//! Running a [`Plan`]: stages in order, timed, with a report.

use std::time::Instant;

use serde::Serialize;
use serde_json::{Map, Value};
use solidtex_mesh::{Mesh, NoProgress, Progress};

use crate::estimate::MeshEstimate;
use crate::plan::Plan;
use crate::stage::{StageError, StageOutput, StageRole};
use crate::summary::MeshSummary;

/// Receives the run's events: the CLI shows progress bars and summaries with it.
pub trait RunObserver {
    /// Stage `index` (of `count`) named `stage` starts; returns the progress sink for it.
    fn stage_started(
        &mut self,
        index: usize,
        count: usize,
        stage: &'static str,
    ) -> Box<dyn Progress>;
    /// A stage finished (successfully or not).
    fn stage_finished(&mut self, _record: &StageRecord) {}
}

/// A [`RunObserver`] that ignores everything.
#[derive(Debug, Default, Clone, Copy)]
pub struct Quiet;

impl RunObserver for Quiet {
    fn stage_started(&mut self, _: usize, _: usize, _: &'static str) -> Box<dyn Progress> {
        Box::new(NoProgress)
    }
}

/// The report of a run: `{"input": …, "stages": [...], "output": …}`.
#[derive(Debug, Clone, Serialize)]
pub struct RunReport {
    /// The input mesh.
    pub input: MeshSummary,
    /// One entry per stage that ran, in order.
    pub stages: Vec<StageRecord>,
    /// The output mesh; `null` when a stage stopped the run.
    pub output: Option<MeshSummary>,
}

/// One stage's entry in the report.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct StageRecord {
    /// Stage name.
    pub stage: &'static str,
    /// Wall time, seconds.
    pub seconds: f64,
    /// Triangles before the stage.
    pub triangles_in: usize,
    /// Triangles after the stage (equal to `triangles_in` when it failed).
    pub triangles_out: usize,
    /// The plan's estimate of `triangles_out`; from a decimate stage on an upper bound (the
    /// count before decimation: what a tolerance removes is known only after the stage).
    pub estimated_triangles: u64,
    /// `"ok"` or `"failed"`.
    pub status: StageStatus,
    /// What the stage achieved, flattened (e.g. `max_deviation`).
    #[serde(flatten)]
    pub metrics: Map<String, Value>,
}

/// Whether a stage succeeded.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum StageStatus {
    /// It produced its mesh.
    Ok,
    /// It stopped the pipeline.
    Failed,
}

/// Keys of a [`StageRecord`] that stage metrics may not override.
const RESERVED_KEYS: [&str; 6] = [
    "stage",
    "seconds",
    "triangles_in",
    "triangles_out",
    "estimated_triangles",
    "status",
];

/// A stage stopped the run.
#[derive(Debug, thiserror::Error)]
#[error("stages[{index}] ({stage}): {error}")]
pub struct RunFailure {
    /// Index of the stage.
    pub index: usize,
    /// Its name.
    pub stage: &'static str,
    /// Why it stopped.
    pub error: StageError,
    /// The report up to and including the failed stage.
    pub report: RunReport,
}

impl RunFailure {
    /// Whether the run stopped because its output cannot be print-ready: a check refused the
    /// mesh, or a stage's mesh crossed itself with a check ahead ([`StageError::Doomed`]).
    pub fn is_check_failure(&self) -> bool {
        matches!(
            self.error,
            StageError::CheckFailed { .. } | StageError::Doomed(_)
        )
    }

    /// The texture stage's scale-check refusal, when that is what stopped the run.
    pub fn refusal(&self) -> Option<&solidtex_texture::scale::Refusal> {
        let StageError::Failed(e) = &self.error else {
            return None;
        };
        match e.downcast_ref::<solidtex_texture::TextureError>()? {
            solidtex_texture::TextureError::Refused(r) => Some(r),
            _ => None,
        }
    }

    /// What to try when a check failed on self-intersections with no `repair` stage before it:
    /// the crossings may be the input's own, which the stages before carried through (a remesh
    /// follows the input's surface, crossings included) and `repair` removes. With the count
    /// when a stage before measured the input's (`input_self_intersecting_pairs`).
    pub fn hint(&self, plan: &Plan) -> Option<String> {
        let StageError::CheckFailed { metrics, .. } = &self.error else {
            return None;
        };
        let stages = &plan.pipeline().stages[..self.index];
        // Passed a check, then only placements: their f32 rounding broke it (audit17 E4).
        let last_check = stages
            .iter()
            .rposition(|s| s.op().role() == StageRole::Check);
        if let Some(c) = last_check
            && c + 1 < stages.len()
            && stages[c + 1..]
                .iter()
                .all(|s| s.op().role() == StageRole::Placement)
        {
            return Some(format!(
                "stages[{c}] (check) passed and only placement stages ran after it: rounding \
                 every vertex to f32 after the move or scale broke the mesh (vertices merged or \
                 crossed); keep the part nearer the origin, or scale it less small"
            ));
        }
        let pairs = metrics
            .get("self_intersecting_pairs")
            .and_then(Value::as_u64);
        if pairs.unwrap_or(0) == 0 {
            return None;
        }
        // A texture stage with its guard switched off is the likelier source: say that first.
        let unguarded = stages.iter().enumerate().find_map(|(i, s)| match s {
            crate::Stage::Texture(p) if !p.guard.enabled => Some(i),
            _ => None,
        });
        if let Some(i) = unguarded {
            return Some(format!(
                "stages[{i}] (texture) ran with its print-ready guard off (`guard.enabled: \
                 false`), so nothing kept its displacement from crossing itself: remove that \
                 setting (or lower the pattern's height)"
            ));
        }
        if stages.iter().any(|s| s.op().role() == StageRole::Repair) {
            return None;
        }
        let measured = self.report.stages.iter().enumerate().find_map(|(i, r)| {
            let n = r.metrics.get("input_self_intersecting_pairs")?.as_u64()?;
            (n > 0).then(|| format!("stages[{i}] ({}) found {n} in its input", r.stage))
        });
        let fix = "add {\"stage\": \"repair\"} at the start of the pipeline (or run the `repair` \
                   preset first)";
        Some(match measured {
            Some(found) => format!("the input already crosses itself ({found}): {fix}"),
            None => format!(
                "no `repair` stage ran: if the input already crosses itself (`solidtex check` \
                 on it tells), {fix}"
            ),
        })
    }
}

/// The first stages of a plan, already run on its input by someone else (the `texture`
/// command's trial remesh at the chosen edge length): their records and the mesh after them.
/// [`Plan::run_from`] continues from it when the stages are the plan's own.
#[derive(Debug, Clone, PartialEq)]
pub struct Head {
    /// Each stage run, as its JSON (with every parameter, defaults included), and its record.
    pub stages: Vec<(Value, StageRecord)>,
    /// The mesh after the last of them.
    pub mesh: Mesh,
}

impl Head {
    /// Whether the head's stages are the first stages of `stages`, parameters and all.
    fn matches(&self, stages: &[crate::Stage]) -> bool {
        self.stages.len() <= stages.len()
            && (self.stages.iter().zip(stages))
                .all(|((json, _), stage)| serde_json::to_value(stage).ok().as_ref() == Some(json))
    }
}

impl StageRecord {
    /// The record of a stage that succeeded, as the runner writes it (`estimated_triangles`
    /// is the plan's, set by the runner), and the stage's mesh.
    pub fn finished(
        stage: &crate::Stage,
        seconds: f64,
        triangles_in: usize,
        out: StageOutput,
    ) -> (Self, Mesh) {
        let record = StageRecord {
            stage: stage.name(),
            seconds,
            triangles_in,
            triangles_out: out.mesh.triangle_count(),
            estimated_triangles: 0,
            status: StageStatus::Ok,
            metrics: without_reserved(out.metrics),
        };
        (record, out.mesh)
    }
}

impl Plan {
    /// Runs every stage on `mesh`, in order. Stops at the first failure.
    pub fn run(
        &self,
        mesh: Mesh,
        observer: &mut dyn RunObserver,
    ) -> Result<(Mesh, RunReport), Box<RunFailure>> {
        self.run_from(mesh, None, observer)
    }

    /// [`Plan::run`], continuing after `head`'s stages when they are this plan's first ones
    /// (the report lists them as if they had run here); otherwise from the start.
    pub fn run_from(
        &self,
        mesh: Mesh,
        head: Option<Head>,
        observer: &mut dyn RunObserver,
    ) -> Result<(Mesh, RunReport), Box<RunFailure>> {
        let estimates = self.estimate(&MeshEstimate::of_mesh(&mesh));
        let mut report = RunReport {
            input: MeshSummary::of(&mesh),
            stages: Vec::new(),
            output: None,
        };
        let stages = &self.pipeline().stages;
        let mut mesh = mesh;
        let mut first = 0;
        if let Some(head) = head.filter(|h| h.matches(stages)) {
            first = head.stages.len();
            for (index, (_, mut record)) in head.stages.into_iter().enumerate() {
                record.estimated_triangles = estimates[index].triangles;
                drop(observer.stage_started(index, stages.len(), record.stage));
                observer.stage_finished(&record);
                let doomed = doomed(stages, index, &record);
                report.stages.push(record);
                if let Some(error) = doomed {
                    return Err(Box::new(RunFailure {
                        index,
                        stage: stages[index].name(),
                        error,
                        report,
                    }));
                }
            }
            mesh = head.mesh;
        }
        for (index, (stage, estimate)) in stages.iter().zip(&estimates).enumerate().skip(first) {
            let progress = observer.stage_started(index, stages.len(), stage.name());
            let triangles_in = mesh.triangle_count();
            let start = Instant::now();
            let result = stage.op().run(mesh, progress.as_ref());
            let seconds = start.elapsed().as_secs_f64();
            match result {
                Ok(out) => {
                    let (mut record, out_mesh) =
                        StageRecord::finished(stage, seconds, triangles_in, out);
                    record.estimated_triangles = estimate.triangles;
                    observer.stage_finished(&record);
                    let doomed = doomed(stages, index, &record);
                    report.stages.push(record);
                    if let Some(error) = doomed {
                        return Err(Box::new(RunFailure {
                            index,
                            stage: stage.name(),
                            error,
                            report,
                        }));
                    }
                    mesh = out_mesh;
                }
                Err(error) => {
                    let metrics = match &error {
                        StageError::CheckFailed { metrics, .. } => {
                            without_reserved(metrics.clone())
                        }
                        _ => Map::new(),
                    };
                    let record = StageRecord {
                        stage: stage.name(),
                        seconds,
                        triangles_in,
                        triangles_out: triangles_in,
                        estimated_triangles: estimate.triangles,
                        status: StageStatus::Failed,
                        metrics,
                    };
                    observer.stage_finished(&record);
                    report.stages.push(record);
                    return Err(Box::new(RunFailure {
                        index,
                        stage: stage.name(),
                        error,
                        report,
                    }));
                }
            }
        }
        report.output = Some(MeshSummary::of(&mesh));
        Ok((mesh, report))
    }
}

/// Whether stage `index`'s mesh, which its record says crosses itself
/// (`self_intersecting_pairs`, counted by the remesh), can only be refused: a check stage comes
/// later and no repair stage runs before it (placements, textures and decimations keep
/// crossings; a pipeline without a check, or whose checks skip the self-intersection test,
/// asked for none, and is written with its warnings).
fn doomed(stages: &[crate::Stage], index: usize, record: &StageRecord) -> Option<StageError> {
    if stages[index].op().role() == StageRole::Check {
        return None;
    }
    let pairs = record
        .metrics
        .get("self_intersecting_pairs")
        .and_then(Value::as_u64)
        .filter(|&n| n > 0)?;
    // A check without the self-intersection test lets crossings through.
    let refuses = |s: &crate::Stage| matches!(s, crate::Stage::Check(p) if p.self_intersections);
    let later = &stages[index + 1..];
    let check = later
        .iter()
        .position(|s| refuses(s) || s.op().role() == StageRole::Repair)
        .filter(|&k| refuses(&later[k]))?
        + index
        + 1;
    let skipped = match check - index - 1 {
        0 => String::new(),
        1 => format!(", stages[{}] not run", index + 1),
        _ => format!(", stages[{}..={}] not run", index + 1, check - 1),
    };
    let input = match record
        .metrics
        .get("input_self_intersecting_pairs")
        .and_then(Value::as_u64)
    {
        Some(0) => " (its input had none)".to_owned(),
        Some(n) => format!(" (its input had {n})"),
        None => String::new(),
    };
    Some(StageError::Doomed(format!(
        "its mesh has {pairs} self-intersecting triangle pairs{input}, which no stage before \
         stages[{check}] (check) removes, so that check would refuse the output: the run stops \
         here{skipped} (the stage's warning says what to change)"
    )))
}

fn without_reserved(mut metrics: Map<String, Value>) -> Map<String, Value> {
    for k in RESERVED_KEYS {
        metrics.remove(k);
    }
    metrics
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Pipeline;
    use solidtex_mesh::Vec3;
    use solidtex_mesh::primitives::{box_mesh, grid_plate};

    fn plan(json: &str) -> Plan {
        Plan::new(Pipeline::from_json_str(json).unwrap()).unwrap()
    }

    /// Records what the runner tells its observer.
    #[derive(Default)]
    struct Recorder {
        started: Vec<(usize, usize, &'static str)>,
        finished: Vec<(&'static str, StageStatus)>,
    }

    impl RunObserver for Recorder {
        fn stage_started(
            &mut self,
            index: usize,
            count: usize,
            stage: &'static str,
        ) -> Box<dyn Progress> {
            self.started.push((index, count, stage));
            Box::new(NoProgress)
        }
        fn stage_finished(&mut self, record: &StageRecord) {
            self.finished.push((record.stage, record.status));
        }
    }

    #[test]
    fn stages_run_in_order_and_report_their_metrics() {
        let p = plan(
            r#"{"stages": [{"stage": "scale", "factor": 2}, {"stage": "translate", "offset": [0, 0, 5]},
                {"stage": "check"}]}"#,
        );
        let mut rec = Recorder::default();
        let (mesh, report) = p.run(box_mesh(Vec3::ZERO, Vec3::ONE, 2), &mut rec).unwrap();
        assert_eq!(mesh.bounding_box().min, Vec3::new(0.0, 0.0, 5.0));
        assert_eq!(mesh.bounding_box().max, Vec3::new(2.0, 2.0, 7.0));
        assert_eq!(
            rec.started,
            vec![(0, 3, "scale"), (1, 3, "translate"), (2, 3, "check")]
        );
        assert_eq!(report.stages.len(), 3);
        assert_eq!(
            report.stages[0].metrics["factors"],
            serde_json::json!([2.0, 2.0, 2.0])
        );
        assert_eq!(report.stages[2].metrics["print_ready"], true);
        assert!(
            report
                .stages
                .iter()
                .all(|s| s.triangles_in == 48 && s.triangles_out == 48)
        );
        assert!(
            report
                .stages
                .iter()
                .all(|s| s.estimated_triangles == 48 && s.seconds >= 0.0)
        );
        let out = report.output.unwrap();
        assert!((out.volume_mm3 - 8.0).abs() < 1e-9);
        assert!((report.input.volume_mm3 - 1.0).abs() < 1e-9);
    }

    #[test]
    fn a_failed_check_stops_the_run_with_the_report_so_far() {
        let p = plan(
            r#"{"stages": [{"stage": "place_on_bed"}, {"stage": "check"}, {"stage": "scale", "factor": 2}]}"#,
        );
        let mut rec = Recorder::default();
        let failure = p.run(grid_plate(10.0, 3), &mut rec).unwrap_err();
        assert!(failure.is_check_failure());
        assert_eq!((failure.index, failure.stage), (1, "check"));
        assert!(
            failure
                .to_string()
                .starts_with("stages[1] (check): the mesh is not print-ready"),
            "{failure}"
        );
        assert_eq!(
            rec.finished,
            vec![
                ("place_on_bed", StageStatus::Ok),
                ("check", StageStatus::Failed)
            ]
        );
        assert_eq!(failure.report.stages.len(), 2);
        assert_eq!(failure.report.stages[1].metrics["watertight"], false);
        assert!(failure.report.output.is_none());
    }

    /// Two boxes crossing each other: the check fails on self-intersections.
    fn crossing_boxes() -> Mesh {
        let mut m = box_mesh(Vec3::ZERO, Vec3::splat(10.0), 2);
        let other = box_mesh(Vec3::splat(5.0), Vec3::splat(15.0), 2);
        let base = m.positions.len() as u32;
        m.positions.extend(&other.positions);
        m.triangles
            .extend(other.triangles.iter().map(|t| t.map(|i| i + base)));
        m
    }

    #[test]
    fn a_failed_check_on_crossings_without_repair_hints_at_repair() {
        let p = plan(r#"{"stages": [{"stage": "check"}]}"#);
        let failure = p.run(crossing_boxes(), &mut Quiet).unwrap_err();
        let hint = failure.hint(&p).expect("a hint");
        assert!(hint.contains("no `repair` stage ran"), "{hint}");
        // Not on a check that failed for another reason (an open plate: no crossings).
        let failure = p.run(grid_plate(10.0, 3), &mut Quiet).unwrap_err();
        assert!(failure.is_check_failure());
        assert_eq!(failure.hint(&p), None);
        // Not when a repair stage ran before the check.
        let p = plan(r#"{"stages": [{"stage": "repair"}, {"stage": "check"}]}"#);
        if let Err(failure) = p.run(crossing_boxes(), &mut Quiet) {
            assert_eq!(failure.hint(&p), None, "{failure}");
        }
    }

    #[test]
    fn a_failed_check_after_an_unguarded_texture_names_the_guard() {
        // A 0.4 mm slab under a 1 mm deep texture: with the guard off its faces cross.
        let slab = || box_mesh(Vec3::ZERO, Vec3::new(10.0, 10.0, 0.4), 40);
        let stages = |guard: &str| {
            format!(
                r#"{{"stages": [{{"stage": "texture", "pattern": {{"kind": "noise", "feature_size": 1,
                "amplitude": 1}}, "guard": {{"enabled": {guard}}}}}, {{"stage": "check"}}]}}"#
            )
        };
        let p = plan(&stages("false"));
        let failure = p.run(slab(), &mut Quiet).unwrap_err();
        let hint = failure.hint(&p).expect("a hint");
        assert!(
            hint.contains("stages[0] (texture) ran with its print-ready guard off"),
            "{hint}"
        );
        // With the guard on, the same job passes its check: the hint was about the guard.
        let p = plan(&stages("true"));
        assert!(p.run(slab(), &mut Quiet).is_ok());
    }

    /// A remesh of two crossing boxes keeps their crossings (it follows the input's surface):
    /// with a check ahead and no repair before it the run stops after the remesh, saying which
    /// stages it skipped; a pipeline without a check, or with a repair first, goes on.
    #[test]
    fn a_stage_that_leaves_crossings_stops_the_run_when_a_check_follows() {
        // Corners off the other box's grid (`crossing_boxes` shares vertices, which the
        // remesh refuses as non-manifold).
        let crossing_boxes = || {
            let mut m = box_mesh(Vec3::ZERO, Vec3::splat(10.0), 2);
            let other = box_mesh(Vec3::splat(3.3), Vec3::splat(13.3), 2);
            let base = m.positions.len() as u32;
            m.positions.extend(&other.positions);
            m.triangles
                .extend(other.triangles.iter().map(|t| t.map(|i| i + base)));
            m
        };
        let remesh = r#"{"stage": "remesh", "edge_length": 1, "planar": "off"}"#;
        let p = plan(&format!(
            r#"{{"stages": [{remesh}, {{"stage": "scale", "factor": 2}},
                {{"stage": "translate", "offset": [1, 0, 0]}}, {{"stage": "check"}}]}}"#
        ));
        let mut rec = Recorder::default();
        let failure = p.run(crossing_boxes(), &mut rec).unwrap_err();
        assert!(matches!(failure.error, StageError::Doomed(_)), "{failure}");
        assert!(failure.is_check_failure());
        assert_eq!((failure.index, failure.stage), (0, "remesh"));
        assert_eq!(rec.finished, vec![("remesh", StageStatus::Ok)]);
        assert!(failure.report.output.is_none());
        let pairs = failure.report.stages[0].metrics["self_intersecting_pairs"]
            .as_u64()
            .unwrap();
        let text = failure.to_string();
        assert!(
            pairs > 0
                && text.contains(&format!(
                    "{pairs} self-intersecting triangle pairs (its input had"
                ))
                && text.contains("before stages[3] (check)")
                && text.contains("stages[1..=2] not run"),
            "{text}"
        );
        assert_eq!(failure.hint(&p), None);

        // No check, or none that tests crossings: the user asked for none, the run goes on.
        let p = plan(&format!(
            r#"{{"final_check": false, "stages": [{remesh}, {{"stage": "scale", "factor": 2}}]}}"#
        ));
        assert!(p.run(crossing_boxes(), &mut Quiet).is_ok());
        let p = plan(&format!(
            r#"{{"final_check": false, "stages": [{remesh},
                {{"stage": "check", "self_intersections": false}}]}}"#
        ));
        assert!(p.run(crossing_boxes(), &mut Quiet).is_ok());
        // A repair before the check may remove them: not stopped at the remesh.
        let p = plan(&format!(
            r#"{{"stages": [{remesh}, {{"stage": "repair"}}, {{"stage": "check"}}]}}"#
        ));
        if let Err(failure) = p.run(crossing_boxes(), &mut Quiet) {
            assert!(failure.index > 0, "{failure}");
        }
        // A check right after: stopped at the remesh, nothing skipped.
        let p = plan(&format!(
            r#"{{"stages": [{remesh}, {{"stage": "check"}}]}}"#
        ));
        let text = p.run(crossing_boxes(), &mut Quiet).unwrap_err().to_string();
        assert!(
            text.starts_with("stages[0] (remesh)") && text.contains("stops here (the"),
            "{text}"
        );
    }

    /// A continued head's stage that crossed itself stops the run before the stages after it.
    #[test]
    fn a_head_that_crossed_itself_stops_the_run() {
        let p = plan(r#"{"stages": [{"stage": "scale", "factor": 2}, {"stage": "check"}]}"#);
        let stage = &p.pipeline().stages[0];
        let mesh = box_mesh(Vec3::ZERO, Vec3::splat(10.0), 2);
        let mut metrics = Map::new();
        metrics.insert("self_intersecting_pairs".into(), 7.into());
        let out = StageOutput {
            mesh: mesh.clone(),
            metrics,
        };
        let (record, _) = StageRecord::finished(stage, 0.5, mesh.triangle_count(), out);
        let head = Head {
            stages: vec![(serde_json::to_value(stage).unwrap(), record)],
            mesh: mesh.clone(),
        };
        let failure = p.run_from(mesh, Some(head), &mut Quiet).unwrap_err();
        assert!(matches!(failure.error, StageError::Doomed(_)), "{failure}");
        assert_eq!((failure.index, failure.report.stages.len()), (0, 1));
    }

    /// A head whose stages are the plan's first ones is continued from (its mesh goes on, its
    /// records head the report); one whose parameters differ is ignored and everything runs.
    #[test]
    fn a_matching_head_is_continued_from_a_different_one_ignored() {
        let p = plan(r#"{"stages": [{"stage": "scale", "factor": 2}, {"stage": "check"}]}"#);
        let stage = &p.pipeline().stages[0];
        let input = box_mesh(Vec3::ZERO, Vec3::splat(10.0), 2);
        // The head's mesh is not the input scaled (a bigger box): only continuing uses it.
        let head_mesh = box_mesh(Vec3::ZERO, Vec3::splat(30.0), 3);
        let out = StageOutput {
            mesh: head_mesh.clone(),
            metrics: Map::new(),
        };
        let (record, _) = StageRecord::finished(stage, 0.5, input.triangle_count(), out);
        let head = |json: Value| Head {
            stages: vec![(json, record.clone())],
            mesh: head_mesh.clone(),
        };
        let json = serde_json::to_value(stage).unwrap();
        let (mesh, report) = p
            .run_from(input.clone(), Some(head(json.clone())), &mut Quiet)
            .unwrap();
        assert_eq!(mesh, head_mesh);
        assert_eq!(report.stages.len(), 2);
        assert_eq!(report.stages[0].seconds, 0.5);
        assert_eq!(report.stages[0].triangles_out, head_mesh.triangle_count());

        let mut other = json;
        other["factor"] = serde_json::json!(3.0);
        let (mesh, report) = p
            .run_from(input.clone(), Some(head(other)), &mut Quiet)
            .unwrap();
        let (plain, _) = p.run(input, &mut Quiet).unwrap();
        assert_eq!(mesh, plain);
        assert_ne!(report.stages[0].seconds, 0.5);
    }

    #[test]
    fn stage_errors_are_not_check_failures() {
        let p = plan(r#"{"stages": [{"stage": "scale", "size": [1, 1, 1]}]}"#);
        let failure = p.run(grid_plate(10.0, 3), &mut Quiet).unwrap_err();
        assert!(!failure.is_check_failure());
        assert!(
            failure.to_string().contains("no extent along z"),
            "{failure}"
        );
    }

    #[test]
    fn remesh_estimates_use_the_equilateral_tiling() {
        let p = plan(
            r#"{"stages": [{"stage": "remesh", "edge_length": 0.1}, {"stage": "decimate", "tolerance": 0.01}, {"stage": "check"}]}"#,
        );
        let cube = box_mesh(Vec3::ZERO, Vec3::splat(20.0), 11);
        let est = p.estimate(&MeshEstimate::of_mesh(&cube));
        let expected = 4.0 * 2400.0 / (3f64.sqrt() * 0.01);
        assert!(
            (est[0].triangles as f64 - expected).abs() <= 1.0,
            "{}",
            est[0].triangles
        );
        assert!((est[0].mesh.edge_length - 0.1).abs() < 1e-6);
        // Decimation's estimate is an upper bound: no reduction assumed.
        assert_eq!(est[1].triangles, est[0].triangles);
        // Remesh working memory dominates: on this plane-faced cube the planar path's figure,
        // at least 100 B per output triangle (130 B) plus both meshes.
        assert!(est[0].peak_memory_mb > 100.0 * expected / 1e6);
        let budget = crate::Budget {
            max_triangles: 500_000,
        };
        let e = p
            .check_budget(&MeshEstimate::of_mesh(&cube), &budget)
            .unwrap_err();
        assert_eq!(e.path(), Some("stages[0]"));
        assert!(
            e.to_string()
                .contains("(remesh): estimated 554257 triangles"),
            "{e}"
        );
    }
}

//! Semantic validation: from a parsed [`Pipeline`] to a [`Plan`] that can run.
//!
//! Three checks, all before any mesh is processed, all naming their JSON path:
//! 1. every stage's parameters pass [`Validate`](solidtex_mesh::params::Validate) (ranges,
//!    consistency);
//! 2. the stage order makes sense ([`order_rules`]): refused when it cannot give a useful result,
//!    warned when it is merely unusual;
//! 3. once the input's size is known, the estimated triangles after each stage stay within the
//!    [`Budget`] ([`Plan::check_budget`]).

use serde::Serialize;
use solidtex_mesh::Mesh;
use solidtex_remesh::PlanarMode;

use crate::error::{MAX_RUNNABLE_TRIANGLES, PipelineError, join_path};
use crate::estimate::{DEFAULT_MAX_TRIANGLES, MeshEstimate};
use crate::model::{Pipeline, Stage};
use crate::stage::StageRole;
use crate::stages::check::CheckParams;

/// Limits a plan must stay within.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Budget {
    /// Largest estimated triangle count after any stage.
    pub max_triangles: u64,
}

impl Default for Budget {
    fn default() -> Self {
        Budget {
            max_triangles: DEFAULT_MAX_TRIANGLES,
        }
    }
}

/// Something unusual about a plan that does not stop it.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct PlanWarning {
    /// JSON path of the stage concerned.
    pub path: String,
    /// What is unusual and what to do instead.
    pub message: String,
}

impl std::fmt::Display for PlanWarning {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}: {}", self.path, self.message)
    }
}

/// A validated pipeline.
#[derive(Debug)]
pub struct Plan {
    pipeline: Pipeline,
    warnings: Vec<PlanWarning>,
    /// The plan appended the final `check` itself ([`Pipeline::final_check`]).
    implicit_check: bool,
}

/// The estimate after one stage.
#[derive(Debug, Clone, Serialize)]
pub struct StageEstimate {
    /// Stage name.
    pub stage: &'static str,
    /// Estimated triangles after the stage.
    pub triangles: u64,
    /// Estimated binary STL size after the stage, MB.
    pub stl_mb: f64,
    /// Estimated peak memory while the stage runs, MB.
    pub peak_memory_mb: f64,
    /// The full estimate.
    #[serde(skip)]
    pub mesh: MeshEstimate,
}

impl Plan {
    /// Validates every stage's parameters and the stage order, and appends the final check
    /// unless the pipeline ends with a full one (self-intersections tested) or opts out
    /// ([`Pipeline::final_check`]).
    pub fn new(mut pipeline: Pipeline) -> Result<Plan, PipelineError> {
        for (i, stage) in pipeline.stages.iter().enumerate() {
            stage.op().validate().map_err(|e| {
                PipelineError::invalid(join_path(&format!("stages[{i}]"), &e.field), e.message)
            })?;
        }
        let mut roles: Vec<(&str, StageRole)> = pipeline
            .stages
            .iter()
            .map(|s| (s.name(), s.op().role()))
            .collect();
        // A last check without the self-intersection test certifies less than a write needs
        // (audit17 E11): a full one follows it.
        let partial_end = matches!(
            pipeline.stages.last(),
            Some(Stage::Check(p)) if !p.self_intersections
        );
        let implicit_check =
            pipeline.final_check && !roles.is_empty() && (!ends_checked(&roles) || partial_end);
        if implicit_check {
            roles.push(("check", StageRole::Check));
        }
        let mut warnings = order_rules(&roles)?;
        // Mask and pattern fields accepted but without effect (a `within_deg` with no `facing`,
        // a dots `rim` without the flat profile): named by
        // path, since nothing else would show the user's intent was lost.
        for (i, stage) in pipeline.stages.iter().enumerate() {
            if let Stage::Texture(p) = stage {
                for (field, why) in p.mask.ignored_fields() {
                    warnings.push(PlanWarning {
                        path: format!("stages[{i}].mask.{field}"),
                        message: format!("`{field}` {why}"),
                    });
                }
                for (field, why) in p.pattern.ignored_fields() {
                    warnings.push(PlanWarning {
                        path: format!("stages[{i}].pattern.{field}"),
                        message: format!("`{field}` {why}"),
                    });
                }
            }
        }
        if partial_end && !pipeline.final_check {
            warnings.push(PlanWarning {
                path: format!("stages[{}]", roles.len() - 1),
                message: "the last `check` has \"self_intersections\": false and \
                          \"final_check\" is false: the result is written without a \
                          self-intersection test"
                    .to_owned(),
            });
        }
        if implicit_check {
            pipeline.stages.push(Stage::Check(CheckParams::default()));
        }
        Ok(Plan {
            pipeline,
            warnings,
            implicit_check,
        })
    }

    /// Whether the last stage is a `check` the plan appended (the pipeline had none at its end).
    pub fn implicit_check(&self) -> bool {
        self.implicit_check
    }

    /// The pipeline this plan runs.
    pub fn pipeline(&self) -> &Pipeline {
        &self.pipeline
    }

    /// Unusual but accepted things about the stage order.
    pub fn warnings(&self) -> &[PlanWarning] {
        &self.warnings
    }

    /// The measured state of `mesh` as this plan's input: [`MeshEstimate::of_mesh`], without the
    /// planarity test when no remesh stage could take the planar path (it reads every edge:
    /// 0.27 CPU s on 8.86 M triangles, for nothing when no stage asks).
    pub fn input_estimate(&self, mesh: &Mesh) -> MeshEstimate {
        let reads_planarity = self
            .pipeline
            .stages
            .iter()
            .any(|s| matches!(s, Stage::Remesh(p) if p.planar != PlanarMode::Off));
        MeshEstimate::of_mesh_for(mesh, reads_planarity)
    }

    /// Estimates the mesh after every stage, starting from `input`.
    pub fn estimate(&self, input: &MeshEstimate) -> Vec<StageEstimate> {
        let mut state = *input;
        self.pipeline
            .stages
            .iter()
            .map(|stage| {
                state = stage.op().estimate(&state);
                StageEstimate {
                    stage: stage.name(),
                    triangles: state.triangles.ceil().max(0.0) as u64,
                    stl_mb: state.stl_bytes() / 1e6,
                    peak_memory_mb: state.peak_bytes / 1e6,
                    mesh: state,
                }
            })
            .collect()
    }

    /// Adds a warning found once the input is known ([`Plan::precision_warning`]).
    pub fn push_warning(&mut self, warning: PlanWarning) {
        self.warnings.push(warning);
    }

    /// A warning when the part lies so far from the origin that `f32` coordinates there are
    /// coarser than a tenth of a remesh stage's edge length or a decimate stage's tolerance:
    /// those stages then fight rounding (at 90 km a 0.01 mm decimation took 6× the time and kept
    /// 4× the triangles). Only the first such stage is named; `estimates` are
    /// [`Plan::estimate`]'s for `input`, so placement stages before it count.
    pub fn precision_warning(
        &self,
        input: &MeshEstimate,
        estimates: &[StageEstimate],
    ) -> Option<PlanWarning> {
        self.precision(input, estimates)
            .find(|p| p.spacing > 0.1 * f64::from(p.written))
            .map(|p| PlanWarning {
                path: format!("stages[{}]", p.index),
                message: format!(
                    "`{}`: the part lies up to {:.0} mm from the origin, where coordinates are \
                     only about {:.2e} mm apart, more than a tenth of the {} ({} mm): the stage \
                     will be slow and imprecise; {}",
                    p.stage,
                    p.far,
                    p.spacing,
                    p.what,
                    p.written,
                    p.advice()
                ),
            })
    }

    /// Refuses a decimate stage after a texture stage whose tolerance is below the `f32`
    /// coordinate spacing where the part lies (audit25 F3: 1e-9 mm after a texture ran 83 s in
    /// the decimate stage before failing, since a moved vertex off an axis plane can only land on
    /// a coordinate of that grid): before any work. A part made of axis-plane faces holds any
    /// tolerance, which only its mesh tells, so without a texture before it the decimate stage
    /// decides itself (`DecimateError::BelowCoordinateSpacing`, before its first collapse).
    pub fn precision_refusal(
        &self,
        input: &MeshEstimate,
        estimates: &[StageEstimate],
    ) -> Result<(), PipelineError> {
        let stages = &self.pipeline.stages;
        let textured_before = |i: usize| {
            stages[..i]
                .iter()
                .any(|s| s.op().role() == StageRole::Texture)
        };
        match self.precision(input, estimates).find(|p| {
            p.what == "tolerance" && p.spacing > f64::from(p.written) && textured_before(p.index)
        }) {
            Some(p) => Err(PipelineError::Invalid {
                path: format!("stages[{}].tolerance", p.index),
                message: format!(
                    "{} mm is below the spacing of `f32` coordinates where the part lies (about \
                     {:.2e} mm, up to {:.0} mm from the origin): no decimation can be held to it \
                     (a moved vertex lands on that grid); {}, or drop the decimate stage",
                    p.written,
                    p.spacing,
                    p.far,
                    p.advice()
                ),
            }),
            None => Ok(()),
        }
    }

    /// Per remesh and decimate stage, its length scale against the `f32` spacing of the
    /// coordinates it works on (`estimates` as for [`Plan::precision_warning`]).
    fn precision<'p>(
        &'p self,
        input: &'p MeshEstimate,
        estimates: &'p [StageEstimate],
    ) -> impl Iterator<Item = Precision> + 'p {
        let before = std::iter::once(input).chain(estimates.iter().map(|e| &e.mesh));
        self.pipeline
            .stages
            .iter()
            .zip(before)
            .enumerate()
            .filter_map(|(index, (stage, state))| {
                // The f32 value as written (0.01, not 0.009999999776482582).
                let (what, written) = match stage {
                    Stage::Remesh(p) => ("edge length", p.edge_length),
                    Stage::Decimate(p) => ("tolerance", p.tolerance),
                    _ => return None,
                };
                let far = state
                    .bbox_min
                    .iter()
                    .chain(&state.bbox_max)
                    .fold(0.0f64, |m, c| m.max(c.abs()));
                Some(Precision {
                    index,
                    stage: stage.name(),
                    what,
                    written,
                    far,
                    spacing: crate::estimate::f32_spacing(far),
                    size: state.size().into_iter().fold(0.0f64, f64::max),
                })
            })
    }

    /// Estimates every stage and refuses the first one beyond `budget`.
    pub fn check_budget(
        &self,
        input: &MeshEstimate,
        budget: &Budget,
    ) -> Result<Vec<StageEstimate>, PipelineError> {
        let estimates = self.estimate(input);
        for (i, (stage, e)) in self.pipeline.stages.iter().zip(&estimates).enumerate() {
            if let Some(limit) = stage.op().triangle_limit()
                && e.triangles > limit
            {
                return Err(PipelineError::OverStageLimit {
                    path: format!("stages[{i}]"),
                    stage: e.stage,
                    triangles: e.triangles,
                    limit,
                });
            }
        }
        if let Some((i, e)) = estimates
            .iter()
            .enumerate()
            .find(|(_, e)| e.triangles > budget.max_triangles)
        {
            return Err(PipelineError::OverBudget {
                path: format!("stages[{i}]"),
                stage: e.stage,
                triangles: e.triangles,
                stl_mb: e.stl_mb,
                memory_mb: e.peak_memory_mb,
                limit: budget.max_triangles,
                suggested: (e.triangles <= MAX_RUNNABLE_TRIANGLES)
                    .then(|| round_up_2_digits(e.triangles)),
            });
        }
        Ok(estimates)
    }
}

/// `n` rounded up to two significant digits (a readable limit that admits `n`).
fn round_up_2_digits(n: u64) -> u64 {
    let mut scale = 1u64;
    while n / scale >= 100 {
        scale *= 10;
    }
    n.div_ceil(scale) * scale
}

/// Whether the pipeline ends with a `check`. Placement stages after it count as changes too:
/// they move every vertex through `f32` rounding, which at a far offset or a tiny scale merges
/// vertices and folds triangles (audit17 E4: a 0.05 scale, a check, then a 99 km translate wrote
/// 9 082 degenerate triangles with exit 0), so the mesh written must be the mesh checked.
fn ends_checked(roles: &[(&str, StageRole)]) -> bool {
    roles
        .last()
        .is_some_and(|(_, role)| *role == StageRole::Check)
}

/// The stage-order rules, on `(name, role)` per stage.
///
/// Refused:
/// - an empty pipeline;
/// - `texture` after `decimate` with no `remesh` between: decimation leaves large triangles on
///   flat and gently curved regions, too coarse to carry any texture.
///
/// Warned:
/// - `texture` with no `remesh` before it: the texture is sampled only at the input's vertices;
/// - `remesh` after `texture`: re-sampling smooths relief finer than the edge length;
/// - `remesh` after `decimate`: undoes the decimation;
/// - any stage but `check` (placements too: their `f32` rounding can break a mesh) after the
///   last `check`, or with no `check` at all: the output would be written unverified.
pub fn order_rules(stages: &[(&str, StageRole)]) -> Result<Vec<PlanWarning>, PipelineError> {
    use StageRole::*;
    if stages.is_empty() {
        return Err(PipelineError::invalid(
            "stages",
            "a pipeline needs at least one stage, e.g. [{\"stage\": \"check\"}]",
        ));
    }
    let path = |i: usize| format!("stages[{i}]");
    let last_before = |i: usize, role: StageRole| stages[..i].iter().rposition(|s| s.1 == role);
    let mut warnings = Vec::new();
    let mut warn = |i: usize, message: String| {
        warnings.push(PlanWarning {
            path: path(i),
            message,
        })
    };
    for (i, &(name, role)) in stages.iter().enumerate() {
        match role {
            Texture => {
                let decimate = last_before(i, Decimate);
                let remesh = last_before(i, Remesh);
                if let Some(d) = decimate.filter(|&d| remesh.is_none_or(|r| r < d)) {
                    return Err(PipelineError::invalid(
                        format!("{}.stage", path(i)),
                        format!(
                            "`{name}` after `{}` ({}) with no remesh between: the decimated mesh \
                             is too coarse to carry a texture; decimate after texturing, or \
                             remesh before texturing",
                            stages[d].0,
                            path(d)
                        ),
                    ));
                }
                if remesh.is_none() {
                    warn(
                        i,
                        format!(
                            "`{name}` with no remesh before it: the texture is sampled only at the \
                             input's vertices; add {{\"stage\": \"remesh\", \"edge_length\": …}} first \
                             unless the input is already fine and uniform"
                        ),
                    );
                }
            }
            Remesh => {
                if let Some(t) = last_before(i, Texture) {
                    warn(
                        i,
                        format!(
                            "`{name}` after `{}` ({}) re-samples the textured surface and smooths \
                             relief finer than the edge length",
                            stages[t].0,
                            path(t)
                        ),
                    );
                }
                if let Some(d) = last_before(i, Decimate) {
                    warn(
                        i,
                        format!(
                            "`{name}` after `{}` ({}) undoes the decimation",
                            stages[d].0,
                            path(d)
                        ),
                    );
                }
            }
            Check | Placement | Decimate | Repair => {}
        }
    }
    let last_check = stages.iter().rposition(|s| s.1 == Check);
    let unverified: Vec<(usize, &str)> = stages
        .iter()
        .enumerate()
        .skip(last_check.map_or(0, |c| c + 1))
        .filter(|(_, s)| s.1 != Check)
        .map(|(i, s)| (i, s.0))
        .collect();
    match last_check {
        Some(c) => {
            for &(i, name) in &unverified {
                warn(
                    i,
                    format!(
                        "`{name}` runs after the last check ({}): its result is written without \
                         a print-readiness check; add {{\"stage\": \"check\"}} at the end",
                        path(c)
                    ),
                );
            }
        }
        // No check at all: one warning, at the last stage whose result goes unchecked.
        None => {
            if let Some(&(i, name)) = unverified.last() {
                warn(
                    i,
                    format!(
                        "no check stage: the result of `{name}` is written without a \
                         print-readiness check; add {{\"stage\": \"check\"}} at the end"
                    ),
                );
            }
        }
    }
    Ok(warnings)
}

/// A remesh or decimate stage's length scale against the `f32` spacing where it works
/// ([`Plan::precision_warning`], [`Plan::precision_refusal`]).
struct Precision {
    index: usize,
    stage: &'static str,
    /// "edge length" or "tolerance".
    what: &'static str,
    /// The length as written (mm).
    written: f32,
    /// The largest coordinate magnitude of the mesh the stage gets (mm).
    far: f64,
    /// The `f32` spacing there (mm).
    spacing: f64,
    /// The part's largest extent (mm).
    size: f64,
}

impl Precision {
    /// What to do: move the part, when it is far from the origin for its size (audit21 F6: a
    /// cube at the origin with a 1e-30 mm tolerance was told to move), or the length that holds.
    fn advice(&self) -> String {
        if self.far > 2.0 * self.size {
            "move the part near the origin first (a `place_on_bed` stage before it)".to_owned()
        } else {
            format!(
                "a {} of at least {:.2e} mm holds at this size",
                self.what,
                10.0 * self.spacing
            )
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use StageRole::*;

    fn rules(roles: &[StageRole]) -> Result<Vec<PlanWarning>, PipelineError> {
        let named: Vec<(&str, StageRole)> = roles
            .iter()
            .map(|&r| {
                let name = match r {
                    Check => "check",
                    Placement => "scale",
                    Remesh => "remesh",
                    Texture => "texture",
                    Decimate => "decimate",
                    Repair => "repair",
                };
                (name, r)
            })
            .collect();
        order_rules(&named)
    }

    #[test]
    fn a_part_far_from_the_origin_is_warned_at_the_first_stage_it_hurts() {
        use solidtex_mesh::{Vec3, primitives::box_mesh};
        let warning = |text: &str, at: f32| {
            let plan = Plan::new(Pipeline::from_json_str(text).unwrap()).unwrap();
            let mesh = box_mesh(Vec3::splat(at), Vec3::splat(at + 20.0), 2);
            let input = MeshEstimate::of_mesh(&mesh);
            plan.precision_warning(&input, &plan.estimate(&input))
        };
        let decimate = r#"{"stages": [{"stage": "remesh", "edge_length": 1}, {"stage": "decimate", "tolerance": 0.01}]}"#;
        // At 90 km f32 coordinates are 2^16 · 2^-23 = 0.0078 mm apart: a 0.01 mm tolerance
        // cannot be held, a 1 mm edge length still can (0.1 mm is the limit).
        let w = warning(decimate, 90_000.0).expect("a warning");
        assert_eq!(w.path, "stages[1]");
        assert!(w.message.contains("tolerance (0.01 mm)"), "{}", w.message);
        assert!(
            w.message.contains("about 7.81e-3 mm apart"),
            "{}",
            w.message
        );
        assert!(w.message.contains("place_on_bed"), "{}", w.message);
        // 800 mm away (a large bed): 1e-4 mm apart, fine.
        assert_eq!(warning(decimate, 800.0), None);
        // Placed on the bed first, the decimate stage works near the origin.
        let placed =
            r#"{"stages": [{"stage": "place_on_bed"}, {"stage": "decimate", "tolerance": 0.01}]}"#;
        assert_eq!(warning(placed, 90_000.0), None);
        // Moved away by the pipeline itself: its remesh is named.
        let moved = r#"{"stages": [{"stage": "translate", "offset": [0, 0, 99000]}, {"stage": "remesh", "edge_length": 0.05}]}"#;
        assert_eq!(warning(moved, 0.0).unwrap().path, "stages[1]");
        // At the origin, a tolerance below its own coordinates' spacing (audit21 F6): moving
        // cannot help; the message says what holds instead.
        let tiny = r#"{"stages": [{"stage": "decimate", "tolerance": 1e-7}]}"#;
        let w = warning(tiny, 0.0).expect("a warning");
        assert!(!w.message.contains("place_on_bed"), "{}", w.message);
        assert!(
            w.message
                .contains("a tolerance of at least 1.91e-5 mm holds at this size"),
            "{}",
            w.message
        );
    }

    /// A decimate tolerance below the `f32` spacing where the part lies, after a texture stage,
    /// is refused (audit25 F3), one above it only warned; edge lengths are the budget's
    /// business.
    #[test]
    fn a_tolerance_below_the_coordinate_spacing_is_refused() {
        use solidtex_mesh::{Vec3, primitives::box_mesh};
        let refusal = |text: &str, at: f32| {
            let plan = Plan::new(Pipeline::from_json_str(text).unwrap()).unwrap();
            let mesh = box_mesh(Vec3::splat(at), Vec3::splat(at + 20.0), 2);
            let input = MeshEstimate::of_mesh(&mesh);
            plan.precision_refusal(&input, &plan.estimate(&input))
        };
        let tol = |t: &str| {
            format!(
                r#"{{"stages": [{{"stage": "remesh", "edge_length": 1}}, {{"stage": "texture", "pattern": {{"kind": "dots", "diameter": 4, "height": 0.5, "spacing": 5}}}}, {{"stage": "decimate", "tolerance": {t}}}]}}"#
            )
        };
        // The cube at the origin reaches 20 mm: coordinates 2^4 · 2^-23 = 1.91e-6 mm apart.
        let e = refusal(&tol("1e-9"), 0.0).unwrap_err().to_string();
        assert!(
            e.starts_with("stages[2].tolerance: 0.000000001 mm is below"),
            "{e}"
        );
        assert!(e.contains("about 1.91e-6 mm"), "{e}");
        assert!(e.contains("at least 1.91e-5 mm holds"), "{e}");
        assert!(refusal(&tol("1.8e-6"), 0.0).is_err());
        assert!(refusal(&tol("2e-6"), 0.0).is_ok());
        assert!(refusal(&tol("0.01"), 0.0).is_ok());
        // At 90 km (7.81e-3 mm apart) 0.005 mm is refused, with the advice to move the part.
        let e = refusal(&tol("0.005"), 90_000.0).unwrap_err().to_string();
        assert!(e.contains("place_on_bed"), "{e}");
        // No decimate stage: nothing to refuse, however far; no texture before it: the stage
        // decides on its mesh (a box holds any tolerance).
        let remesh = r#"{"stages": [{"stage": "remesh", "edge_length": 0.001}]}"#;
        assert!(refusal(remesh, 90_000.0).is_ok());
        let plain = r#"{"stages": [{"stage": "decimate", "tolerance": 1e-9}]}"#;
        assert!(refusal(plain, 0.0).is_ok());
    }

    #[test]
    fn the_study_order_is_clean() {
        assert_eq!(
            rules(&[Placement, Remesh, Texture, Decimate, Check]).unwrap(),
            vec![]
        );
        assert_eq!(rules(&[Check]).unwrap(), vec![]);
        assert_eq!(rules(&[Placement, Placement, Check]).unwrap(), vec![]);
    }

    #[test]
    fn a_placement_after_the_last_check_is_unverified() {
        let w = rules(&[Placement, Check, Placement]).unwrap();
        assert_eq!(w.len(), 1, "{w:?}");
        assert_eq!(w[0].path, "stages[2]");
        assert!(w[0].message.contains("after the last check (stages[1])"));
    }

    #[test]
    fn texture_after_decimate_is_refused_unless_remeshed_between() {
        let e = rules(&[Remesh, Decimate, Texture, Check]).unwrap_err();
        assert_eq!(e.path(), Some("stages[2].stage"));
        assert!(
            e.to_string().contains("after `decimate` (stages[1])"),
            "{e}"
        );
        let w = rules(&[Decimate, Remesh, Texture, Check]).unwrap();
        assert_eq!(w.len(), 1, "{w:?}");
        assert!(w[0].message.contains("undoes the decimation"));
    }

    #[test]
    fn unusual_orders_are_warned_with_their_path() {
        let w = rules(&[Texture, Check]).unwrap();
        assert_eq!(w.len(), 1);
        assert_eq!(w[0].path, "stages[0]");
        assert!(w[0].message.contains("no remesh before it"));
        let w = rules(&[Remesh, Texture, Remesh, Check]).unwrap();
        assert_eq!(w.len(), 1);
        assert!(w[0].message.contains("smooths relief"), "{w:?}");
        let w = rules(&[Remesh, Check, Decimate]).unwrap();
        assert_eq!(w[0].path, "stages[2]");
        assert!(w[0].message.contains("after the last check (stages[1])"));
        let w = rules(&[Remesh]).unwrap();
        assert!(w[0].message.contains("no check stage"));
        // No check at all: one warning, naming the last unchecked stage.
        let w = rules(&[Remesh, Texture, Decimate]).unwrap();
        assert_eq!(w.len(), 1, "{w:?}");
        assert_eq!(w[0].path, "stages[2]");
        assert!(w[0].message.contains("no check stage"));
    }

    fn stage_names(plan: &Plan) -> Vec<&'static str> {
        plan.pipeline().stages.iter().map(|s| s.name()).collect()
    }

    #[test]
    fn a_final_check_is_appended_unless_the_pipeline_ends_checked_or_opts_out() {
        let plan = |text: &str| Plan::new(Pipeline::from_json_str(text).unwrap()).unwrap();
        let p = plan(r#"{"stages": [{"stage": "remesh", "edge_length": 0.5}]}"#);
        assert!(p.implicit_check());
        assert_eq!(stage_names(&p), ["remesh", "check"]);
        assert!(p.warnings().is_empty(), "{:?}", p.warnings());
        // Checked, then placed: checked again, since f32 rounding can break the mesh (E4).
        let p = plan(r#"{"stages": [{"stage": "check"}, {"stage": "place_on_bed"}]}"#);
        assert!(p.implicit_check());
        assert_eq!(stage_names(&p), ["check", "place_on_bed", "check"]);
        assert!(p.warnings().is_empty(), "{:?}", p.warnings());
        // A decimation after the check is checked again.
        let p =
            plan(r#"{"stages": [{"stage": "check"}, {"stage": "decimate", "tolerance": 0.01}]}"#);
        assert_eq!(stage_names(&p), ["check", "decimate", "check"]);
        // Opting out writes unchecked, with the warning that says so.
        let p =
            plan(r#"{"final_check": false, "stages": [{"stage": "remesh", "edge_length": 0.5}]}"#);
        assert!(!p.implicit_check());
        assert_eq!(stage_names(&p), ["remesh"]);
        assert!(p.warnings()[0].message.contains("no check stage"));
    }

    /// Pattern fields accepted but without effect likewise (audit26 F6), and not where they
    /// act: a dots `rim` with the flat profile, a seed or octaves with turbulence.
    #[test]
    fn pattern_fields_without_effect_are_named() {
        let warnings = |pattern: &str| -> Vec<String> {
            let text = format!(
                r#"{{"stages": [{{"stage": "remesh", "edge_length": 0.5}},
                    {{"stage": "texture", "pattern": {pattern}}}]}}"#
            );
            let plan = Plan::new(Pipeline::from_json_str(&text).unwrap()).unwrap();
            plan.warnings().iter().map(ToString::to_string).collect()
        };
        let w =
            warnings(r#"{"kind": "dots", "diameter": 4, "height": 0.5, "spacing": 5, "rim": 1}"#);
        assert_eq!(w.len(), 1, "{w:?}");
        assert!(w[0].starts_with("stages[1].pattern.rim: `rim` is the rim width of the `flat`"));
        let w = warnings(r#"{"kind": "wood", "spacing": 4, "width": 2, "depth": 0.3, "seed": 7}"#);
        assert_eq!(w.len(), 1, "{w:?}");
        assert!(w[0].starts_with("stages[1].pattern.seed: `seed` seeds the turbulence"));
        let w = warnings(
            r#"{"kind": "marble", "spacing": 4, "depth": 0.5, "turbulence": 0, "seed": 3, "octaves": 2}"#,
        );
        let paths: Vec<&str> = w.iter().map(|w| w.split(':').next().unwrap()).collect();
        assert_eq!(
            paths,
            ["stages[1].pattern.seed", "stages[1].pattern.octaves"]
        );
        for acting in [
            r#"{"kind": "dots", "diameter": 4, "height": 0.5, "spacing": 5, "rim": 1, "profile": "flat"}"#,
            r#"{"kind": "wood", "spacing": 4, "width": 2, "depth": 0.3, "seed": 7, "turbulence": 0.2}"#,
            r#"{"kind": "marble", "spacing": 4, "depth": 0.5, "seed": 3, "octaves": 2}"#,
            r#"{"kind": "marble", "spacing": 4, "depth": 0.5, "turbulence": 0}"#,
        ] {
            assert_eq!(warnings(acting), Vec::<String>::new(), "{acting}");
        }
    }

    /// Mask fields accepted but without effect are warned about by their JSON path; the same
    /// fields where they act are not.
    #[test]
    fn mask_fields_without_effect_are_named() {
        let warnings = |mask: &str| -> Vec<String> {
            let text = format!(
                r#"{{"stages": [{{"stage": "remesh", "edge_length": 0.5}}, {{"stage": "texture",
                    "pattern": {{"kind": "dots", "diameter": 4, "height": 0.5, "spacing": 5}},
                    "mask": {mask}}}]}}"#
            );
            let plan = Plan::new(Pipeline::from_json_str(&text).unwrap()).unwrap();
            plan.warnings().iter().map(ToString::to_string).collect()
        };
        let w = warnings(r#"{"within_deg": 10, "invert": true}"#);
        assert_eq!(w.len(), 2, "{w:?}");
        assert!(w[0].starts_with("stages[1].mask.within_deg: `within_deg` is the half-angle"));
        assert!(
            w[1].starts_with("stages[1].mask.invert: `invert` inverts"),
            "{w:?}"
        );
        let w = warnings(r#"{"bed": false, "bed_falloff": 1, "bed_tolerance": 0.2, "falloff": 2}"#);
        let paths: Vec<&str> = w.iter().map(|w| w.split(':').next().unwrap()).collect();
        assert_eq!(
            paths,
            [
                "stages[1].mask.bed_falloff",
                "stages[1].mask.bed_tolerance",
                "stages[1].mask.falloff"
            ]
        );
        // Where they act: nothing to say.
        assert_eq!(
            warnings(r#"{"facing": [0, 0, 1], "within_deg": 10, "invert": true}"#),
            Vec::<String>::new()
        );
        assert_eq!(
            warnings(r#"{"bed_falloff": 1, "bed_tolerance": 0.2, "falloff": 2}"#),
            Vec::<String>::new()
        );
        assert_eq!(
            warnings(r#"{"bed": false, "z_range": [0, 1], "falloff": 2}"#),
            Vec::<String>::new()
        );
    }

    #[test]
    fn empty_pipelines_are_refused() {
        assert_eq!(rules(&[]).unwrap_err().path(), Some("stages"));
    }

    #[test]
    fn suggested_limits_are_round() {
        assert_eq!(round_up_2_digits(88_612_345), 89_000_000);
        assert_eq!(round_up_2_digits(99), 99);
        assert_eq!(round_up_2_digits(101), 110);
    }

    #[test]
    fn ranges_are_checked_with_the_stage_path() {
        let p = Pipeline::from_json_str(
            r#"{"stages": [{"stage": "check"}, {"stage": "rotate", "degrees": [0, 0, 720]}]}"#,
        )
        .unwrap();
        let e = Plan::new(p).unwrap_err();
        assert_eq!(e.path(), Some("stages[1].degrees[2]"));
        assert!(
            e.to_string()
                .contains("between -360 and 360 degrees, got 720"),
            "{e}"
        );
        let p = Pipeline::from_json_str(r#"{"stages": [{"stage": "scale"}]}"#).unwrap();
        assert_eq!(Plan::new(p).unwrap_err().path(), Some("stages[0]"));
    }

    /// Whether the input is plane-faced follows the stages: kept by a rotation and a uniform
    /// scale, dropped by a texture and an unequal scale, after which a remesh is estimated
    /// at the iterations' cost (6.2× the fast path's per triangle).
    /// The input's planarity test runs only for a plan with a remesh that may take the planar
    /// path; the other estimates do not depend on it.
    #[test]
    fn the_input_estimate_tests_planarity_only_for_a_planar_remesh() {
        let cube = solidtex_mesh::primitives::box_mesh(
            solidtex_mesh::Vec3::ZERO,
            solidtex_mesh::Vec3::splat(20.0),
            4,
        );
        let input = |json: &str| {
            Plan::new(Pipeline::from_json_str(json).unwrap())
                .unwrap()
                .input_estimate(&cube)
        };
        let remesh = input(r#"{"stages": [{"stage": "remesh", "edge_length": 1}]}"#);
        assert_eq!(remesh.planar_crease_deg.map(f64::round), Some(90.0));
        let off = input(r#"{"stages": [{"stage": "remesh", "edge_length": 1, "planar": "off"}]}"#);
        let decimate = input(r#"{"stages": [{"stage": "decimate", "tolerance": 0.01}]}"#);
        for other in [off, decimate] {
            assert_eq!(other.planar_crease_deg, None);
            let full = MeshEstimate {
                planar_crease_deg: remesh.planar_crease_deg,
                ..other
            };
            assert_eq!(full, remesh);
        }
    }

    #[test]
    fn the_planar_remesh_estimate_follows_the_stages() {
        let cube = solidtex_mesh::primitives::box_mesh(
            solidtex_mesh::Vec3::ZERO,
            solidtex_mesh::Vec3::splat(20.0),
            11,
        );
        let remesh_peaks = |json: &str| -> Vec<f64> {
            let plan = Plan::new(Pipeline::from_json_str(json).unwrap()).unwrap();
            let est = plan.estimate(&MeshEstimate::of_mesh(&cube));
            est.iter()
                .filter(|e| e.stage == "remesh")
                .map(|e| e.peak_memory_mb)
                .collect()
        };
        let peaks = remesh_peaks(
            r#"{"stages": [{"stage": "rotate", "degrees": [10, 20, 30]}, {"stage": "scale", "factor": 2},
            {"stage": "remesh", "edge_length": 0.4},
            {"stage": "texture", "pattern": {"kind": "dots", "diameter": 4, "height": 0.5, "spacing": 5}},
            {"stage": "remesh", "edge_length": 0.4}]}"#,
        );
        let per_triangle =
            |mb: f64| mb * 1e6 / crate::estimate::triangles_for_edge_length(9600.0, 0.4);
        assert!((per_triangle(peaks[0]) - 148.0).abs() < 1.0, "{peaks:?}");
        assert!((per_triangle(peaks[1]) - 836.0).abs() < 1.0, "{peaks:?}");
        let peaks = remesh_peaks(
            r#"{"stages": [{"stage": "scale", "size": [20, 20, 40]}, {"stage": "remesh", "edge_length": 0.4}]}"#,
        );
        assert!(peaks[0] > 800e-6 * crate::estimate::triangles_for_edge_length(4000.0, 0.4));
    }

    #[test]
    fn placement_estimates_follow_the_box() {
        let p = Pipeline::from_json_str(
            r#"{"stages": [{"stage": "scale", "factor": 2}, {"stage": "rotate", "degrees": [0, 0, 90]},
                {"stage": "place_on_bed"}]}"#,
        )
        .unwrap();
        let plan = Plan::new(p).unwrap();
        let cube = solidtex_mesh::primitives::box_mesh(
            solidtex_mesh::Vec3::new(1.0, 1.0, 1.0),
            solidtex_mesh::Vec3::new(21.0, 11.0, 6.0),
            4,
        );
        let est = plan.estimate(&MeshEstimate::of_mesh(&cube));
        // The three placements and the final check the plan appended.
        assert_eq!(est.len(), 4);
        assert_eq!(est[3].stage, "check");
        assert!(est.iter().all(|e| e.triangles == 192));
        let last = est[2].mesh;
        assert!((last.area_mm2 - 4.0 * cube.area()).abs() < 1e-6);
        let size = last.size();
        assert!(
            (size[0] - 20.0).abs() < 1e-9
                && (size[1] - 40.0).abs() < 1e-9
                && (size[2] - 10.0).abs() < 1e-9
        );
        assert_eq!(last.bbox_min[2], 0.0);
        let budget = Budget { max_triangles: 100 };
        let e = plan
            .check_budget(&MeshEstimate::of_mesh(&cube), &budget)
            .unwrap_err();
        assert_eq!(e.path(), Some("stages[0]"));
        assert!(e.to_string().contains("--max-triangles 200"), "{e}");
    }
}

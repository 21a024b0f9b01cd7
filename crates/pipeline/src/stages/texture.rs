//! `texture`: glue to [`solidtex_texture::texture`], and its scale checks on the plan.

use solidtex_mesh::{Mesh, Progress};
/// The scale checks, for callers that format their refusals.
pub use solidtex_texture::scale;

use crate::error::PipelineError;
use crate::estimate::MeshEstimate;
use crate::model::Stage;
use crate::plan::{Plan, PlanWarning, StageEstimate};
use crate::stage::{StageError, StageOp, StageOutput, StageRole};

pub use solidtex_texture::TextureParams;

/// Working memory per triangle: direction, height and weight per vertex (half a vertex per
/// triangle), the smoothing query structure, and the displaced copy (a generous figure).
const TEXTURE_BYTES_PER_TRIANGLE: f64 = 100.0;

impl StageOp for TextureParams {
    fn role(&self) -> StageRole {
        StageRole::Texture
    }

    /// Displacement moves vertices and keeps triangles; the area grows with the relief, but by a
    /// factor the plan cannot know (it is bounded by the slopes of the pattern): kept as is.
    fn estimate(&self, before: &MeshEstimate) -> MeshEstimate {
        before.with_triangles(before.triangles, TEXTURE_BYTES_PER_TRIANGLE)
    }

    fn run(&self, mesh: Mesh, progress: &dyn Progress) -> Result<StageOutput, StageError> {
        let (out, report) = solidtex_texture::texture_owned(mesh, self, progress)
            .map_err(|e| StageError::Failed(e.into()))?;
        Ok(StageOutput::new(out, &report))
    }
}

/// The texture stages' scale checks ([`solidtex_texture::scale`]) on the mesh the plan expects
/// before each (its estimated edge length and box), once the input is known and before any
/// work: the first refusal (unless the stage has `force`), else the warnings, each with the
/// stage's path. The stage repeats the checks on the real mesh; a remesh before it makes the
/// estimate the remesh target, within a few per cent of the mean edge it will measure.
pub fn scale_checks(
    plan: &Plan,
    input: &MeshEstimate,
    estimates: &[StageEstimate],
) -> Result<Vec<PlanWarning>, PipelineError> {
    let before = std::iter::once(input).chain(estimates.iter().map(|e| &e.mesh));
    let mut warnings = Vec::new();
    for (i, (stage, state)) in plan.pipeline().stages.iter().zip(before).enumerate() {
        let Stage::Texture(p) = stage else { continue };
        let path = format!("stages[{i}]");
        let part = (state.triangles > 0.0).then_some(scale::Part {
            min: state.bbox_min,
            max: state.bbox_max,
        });
        let verdict = scale::check(
            &p.pattern,
            scale::EdgeLength::Planned(state.edge_length),
            part.as_ref(),
        );
        let found = verdict
            .resolve(p.force)
            .map_err(|refusal| PipelineError::Refused {
                path: path.clone(),
                refusal,
            })?;
        warnings.extend(found.into_iter().map(|message| PlanWarning {
            path: path.clone(),
            message: format!("`texture`: {message}"),
        }));
    }
    Ok(warnings)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Pipeline;
    use solidtex_mesh::Vec3;
    use solidtex_mesh::primitives::box_mesh;

    fn plan(json: &str) -> Plan {
        Plan::new(Pipeline::from_json_str(json).unwrap()).unwrap()
    }

    fn checks(json: &str, mesh: &Mesh) -> Result<Vec<PlanWarning>, PipelineError> {
        let p = plan(json);
        let input = MeshEstimate::of_mesh(mesh);
        scale_checks(&p, &input, &p.estimate(&input))
    }

    /// The plan refuses at the remesh target what the stage would refuse after it, names the
    /// stage, and lets `force` through with the refusal as a warning.
    #[test]
    fn the_plan_refuses_a_pattern_its_remesh_cannot_carry() {
        let cube = box_mesh(Vec3::ZERO, Vec3::splat(20.0), 11);
        let pipeline = |l: f64, extra: &str| {
            format!(
                r#"{{"stages": [{{"stage": "remesh", "edge_length": {l}}},
                {{"stage": "texture", "pattern": {{"kind": "knurl", "pitch": 0.5, "depth": 0.1}}{extra}}}]}}"#
            )
        };
        // Knurl of pitch 0.5: smallest feature 0.25 mm; refused beyond 1 mm edges.
        let e = checks(&pipeline(1.01, ""), &cube).unwrap_err();
        assert_eq!(e.path(), Some("stages[1]"), "{e}");
        assert!(
            e.to_string()
                .starts_with("stages[1] (texture): the mesh cannot carry pattern `knurl`"),
            "{e}"
        );
        let w = checks(&pipeline(0.99, ""), &cube).unwrap();
        assert!(
            w.len() == 1 && w[0].message.starts_with("`texture`: mesh too coarse"),
            "{w:?}"
        );
        assert_eq!(w[0].path, "stages[1]");
        let w = checks(&pipeline(1.01, r#", "force": true"#), &cube).unwrap();
        assert!(w[0].message.contains("textured anyway"), "{w:?}");
        assert!(checks(&pipeline(0.05, ""), &cube).unwrap().is_empty());
    }

    /// The box after the placement stages before it: a relief over half the part is refused
    /// once a scale makes the part small.
    #[test]
    fn the_part_checks_use_the_box_the_stage_will_see() {
        let cube = box_mesh(Vec3::ZERO, Vec3::splat(20.0), 11);
        let json = |factor: f64| {
            format!(
                r#"{{"stages": [{{"stage": "scale", "factor": {factor}}}, {{"stage": "remesh", "edge_length": 0.1}},
                {{"stage": "texture", "pattern": {{"kind": "knurl", "pitch": 2, "depth": 3}}}}]}}"#
            )
        };
        let w = checks(&json(1.0), &cube).unwrap();
        assert!(w.is_empty(), "{w:?}");
        let e = checks(&json(0.25), &cube).unwrap_err();
        assert!(
            matches!(
                &e,
                PipelineError::Refused {
                    refusal: scale::Refusal::ReliefOverPart { .. },
                    ..
                }
            ),
            "{e}"
        );
    }
}

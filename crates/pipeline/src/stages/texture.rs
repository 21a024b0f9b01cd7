//! `texture`: glue to [`solidtex_texture::texture`], and its scale checks on the plan.

use solidtex_mesh::{Mesh, Progress};
/// The scale checks, for callers that format their refusals.
pub use solidtex_texture::scale;

use crate::error::PipelineError;
use crate::estimate::MeshEstimate;
use crate::model::Stage;
use crate::plan::{Plan, StageEstimate};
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
        MeshEstimate {
            // The relief bends the faces: a remesh after it iterates.
            planar_crease_deg: None,
            ..before.with_triangles(before.triangles, TEXTURE_BYTES_PER_TRIANGLE)
        }
    }

    fn run(&self, mesh: Mesh, progress: &dyn Progress) -> Result<StageOutput, StageError> {
        // The library's warnings are the stage's: among them one bed-coverage warning.
        let (out, report) = solidtex_texture::texture_owned(mesh, self, progress)
            .map_err(|e| StageError::Failed(e.into()))?;
        Ok(StageOutput::new(out, &report))
    }
}

/// The plan's scale checks once the input is known and before any work: each remesh stage's
/// edge length against the part it gets ([`super::remesh::coarser_than_part`]), and the texture
/// stages' scale checks ([`solidtex_texture::scale`]) on the mesh the plan expects before each
/// (its estimated edge length and box): the first refusal in stage order (a texture's unless
/// the stage has `force`), else the texture's warnings, each with the stage's path. The stages
/// repeat the checks on the real mesh; a remesh before a texture makes the estimate the remesh
/// target, within a few per cent of the mean edge it will measure; without one it is the
/// input's mean edge sampled as the stage samples it, which repair and placement keep to first
/// order (repair drops degenerate and duplicate triangles, placement moves the part rigidly),
/// so the plan refuses what the stage would. The part's sizes are the input's measured ones
/// ([`MeshEstimate::sizes`], whichever way it lies, as the stages measure them), carried
/// through the stages; after a non-uniform `scale` only the box is known, and a part turned off
/// its axes can then pass here and be refused by the stage.
pub fn scale_checks(
    plan: &Plan,
    input: &MeshEstimate,
    estimates: &[StageEstimate],
) -> Result<Vec<ScaleWarning>, PipelineError> {
    let before = std::iter::once(input).chain(estimates.iter().map(|e| &e.mesh));
    let mut warnings = Vec::new();
    for (i, (stage, state)) in plan.pipeline().stages.iter().zip(before).enumerate() {
        let path = format!("stages[{i}]");
        let part = (state.triangles > 0.0).then(|| match state.sizes {
            Some(sizes) => scale::Part {
                min: state.bbox_min,
                max: state.bbox_max,
                sizes,
            },
            None => scale::Part::of_box(state.bbox_min, state.bbox_max),
        });
        if let (Stage::Remesh(r), Some(part)) = (stage, &part)
            && let Some(e) = super::remesh::coarser_than_part(r, part)
        {
            return Err(PipelineError::invalid(path, format!("`remesh`: {e}")));
        }
        let Stage::Texture(p) = stage else { continue };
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
        warnings.extend(found.into_iter().map(|warning| ScaleWarning {
            path: path.clone(),
            warning,
        }));
    }
    Ok(warnings)
}

/// A warning of [`scale_checks`]: the texture stage's path and the warning (typed, so that a
/// caller can tell the one-command path's own wording of the same problem).
#[derive(Debug, Clone, PartialEq)]
pub struct ScaleWarning {
    /// JSON path of the texture stage (`stages[2]`).
    pub path: String,
    /// What the checks found.
    pub warning: scale::Warning,
}

impl std::fmt::Display for ScaleWarning {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}: `texture`: {}", self.path, self.warning)
    }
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

    fn checks(json: &str, mesh: &Mesh) -> Result<Vec<ScaleWarning>, PipelineError> {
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
            w.len() == 1
                && w[0]
                    .to_string()
                    .starts_with("stages[1]: `texture`: mesh too coarse"),
            "{w:?}"
        );
        assert_eq!(w[0].path, "stages[1]");
        let w = checks(&pipeline(1.01, r#", "force": true"#), &cube).unwrap();
        assert!(w[0].to_string().contains("textured anyway"), "{w:?}");
        assert!(checks(&pipeline(0.05, ""), &cube).unwrap().is_empty());
    }

    /// Without a remesh the plan uses the input's mean edge, as the stage does: on a cylinder
    /// with fan caps and one stack (long slivers: mean edge 13.66 mm, equilateral edge of its
    /// area per triangle 4.76 mm) knurl of pitch 4 (refused above 8 mm edges) is refused by the
    /// plan as by the stage after repair; pitch 7.5 (refused above 15 mm) passes both.
    #[test]
    fn without_a_remesh_the_plan_refuses_what_the_stage_refuses() {
        let cylinder = solidtex_mesh::primitives::cylinder(10.0, 30.0, 64, 1);
        let json = |pitch: f64| {
            format!(
                r#"{{"stages": [{{"stage": "repair"}}, {{"stage": "rotate", "degrees": [90, 0, 0]}},
                {{"stage": "texture", "pattern": {{"kind": "knurl", "pitch": {pitch}, "depth": 0.5}}}}]}}"#
            )
        };
        let e = checks(&json(4.0), &cylinder).unwrap_err();
        assert!(
            e.to_string()
                .contains("the mesh's edges are 13.663 mm long"),
            "{e}"
        );
        let failure = plan(&json(4.0))
            .run(cylinder.clone(), &mut crate::Quiet)
            .unwrap_err();
        assert_eq!(failure.index, 2);
        assert!(
            failure
                .to_string()
                .contains("the mesh's edges are 13.663 mm long"),
            "{failure}"
        );
        assert!(checks(&json(7.5), &cylinder).is_ok());
        plan(&json(7.5))
            .run(cylinder, &mut crate::Quiet)
            .expect("the stage accepts what the plan accepts");
    }

    /// A cube tilted by 10° about x has no face flat on the bed: the stage says so once, in the
    /// coverage warning's words, and that is the library's own single warning (audit18 F5: the
    /// wrapper used to replace the library's shorter one by matching its opening words); a
    /// level cube gets no bed warning at all.
    #[test]
    fn a_tilted_part_gets_one_bed_warning() {
        let tilt = glam::Mat3::from_rotation_x(10f32.to_radians());
        let mut cube = box_mesh(Vec3::ZERO, Vec3::splat(20.0), 20);
        let level = cube.clone();
        for p in &mut cube.positions {
            *p = tilt * *p;
        }
        let params: TextureParams = serde_json::from_str(
            r#"{"pattern": {"kind": "dots", "diameter": 4, "height": 0.5, "spacing": 5}}"#,
        )
        .unwrap();
        let bed_warnings = |out: &StageOutput| -> Vec<String> {
            let all = out.metrics.get("warnings").and_then(|w| w.as_array());
            all.into_iter()
                .flatten()
                .filter_map(|w| w.as_str())
                .filter(|w| w.contains("bed"))
                .map(str::to_owned)
                .collect()
        };
        let (_, library) =
            solidtex_texture::texture(&cube, &params, &solidtex_mesh::NoProgress).unwrap();
        let from_library: Vec<&String> = library
            .warnings
            .iter()
            .filter(|w| w.contains("bed"))
            .collect();
        let out = params.run(cube, &solidtex_mesh::NoProgress).unwrap();
        let w = bed_warnings(&out);
        assert_eq!(w.len(), 1, "{w:?}");
        assert!(w[0].starts_with("bed mask: no bed face found"), "{w:?}");
        assert_eq!(
            from_library,
            [&w[0]],
            "the library's warnings are the stage's"
        );
        let out = params.run(level, &solidtex_mesh::NoProgress).unwrap();
        assert!(bed_warnings(&out).is_empty(), "{:?}", bed_warnings(&out));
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

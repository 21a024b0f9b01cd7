//! `remesh`: glue to [`solidtex_remesh::remesh`].

use solidtex_mesh::{Mesh, Progress};

use crate::estimate::{MeshEstimate, triangles_for_edge_length};
use crate::stage::{StageError, StageOp, StageOutput, StageRole};

use solidtex_remesh::PlanarMode;
pub use solidtex_remesh::RemeshParams;
use solidtex_texture::scale::{self, Part};

/// Working memory of the remesher's iterations per output triangle. Calibrated on curved parts,
/// which cost most (more vertices move per pass and the untangling of self-intersections keeps
/// its own tables): `solidtex run` of a lone remesh (release build, `/usr/bin/time -v`, maximum
/// resident size) peaked at 635 MB for `curved_honeycomb_vase.stl` at 0.4 mm (780 k triangles
/// made, 805 k estimated) and at 518 MB for `utah_teapot.stl` at 0.035 mm (695 k made, 733 k
/// estimated): 771 and 689 B per estimated triangle beyond the two meshes.
const REMESH_BYTES_PER_TRIANGLE: f64 = 800.0;

/// Working memory per output triangle of the planar fast path, which meshes each flat face
/// directly (lattice and a triangulation of the band along its boundary): a lone remesh of the
/// 20 mm cube (`cube20_grid.stl`, release build, `/usr/bin/time -v`, session 18) peaked at
/// 23.3 / 66.7 / 228 / 440 MB at 0.2 / 0.1 / 0.05 / 0.035 mm (137 k to 4.51 M triangles), about
/// 100 B per triangle above the process's own 10 MB, the output mesh included. With the two
/// meshes' 36 B the estimate is about 1.5× that (1.2–1.5× the whole peak from 0.1 mm on). When
/// the fast path's result does not check out the remesher iterates instead (rare); a plane-faced
/// part then needs about 350–400 B per triangle, some 2.5× this figure.
const PLANAR_REMESH_BYTES_PER_TRIANGLE: f64 = 130.0;

impl StageOp for RemeshParams {
    fn role(&self) -> StageRole {
        StageRole::Remesh
    }

    /// The output of a plane-faced input is plane-faced with the same creases (the fast path
    /// and the iterations both keep feature edges and project onto the input), so the field
    /// stays for a later stage.
    fn estimate(&self, before: &MeshEstimate) -> MeshEstimate {
        let l = self.edge_length as f64;
        let triangles = triangles_for_edge_length(before.area_mm2, l);
        let bytes = if takes_planar_path(self, before) {
            PLANAR_REMESH_BYTES_PER_TRIANGLE
        } else {
            REMESH_BYTES_PER_TRIANGLE
        };
        MeshEstimate {
            edge_length: l,
            ..before.with_triangles(triangles, bytes)
        }
    }

    fn triangle_limit(&self) -> Option<u64> {
        self.max_triangles
    }

    /// Refuses first an edge length the part cannot take ([`CoarserThanPart`]), measured on
    /// the mesh itself: the plan ([`coarser_than_part`] on its estimate) has the input's sizes
    /// carried through the stages, or only the box after a non-uniform `scale`.
    fn run(&self, mesh: Mesh, progress: &dyn Progress) -> Result<StageOutput, StageError> {
        if let Some(e) = Part::of_mesh(&mesh).and_then(|p| coarser_than_part(self, &p)) {
            return Err(StageError::Failed(e.into()));
        }
        let (out, report) = solidtex_remesh::remesh(&mesh, self, progress)
            .map_err(|e| StageError::Failed(e.into()))?;
        let mut output = StageOutput::new(out, &report);
        // The remesh's own warnings (pairs its untangle pass could not remove) and this
        // wrapper's word on the deviation, together.
        let mut warnings = report.warnings.clone();
        warnings.extend(deviation_warning(
            report.max_deviation,
            self.edge_length as f64,
        ));
        if !warnings.is_empty() {
            output.metrics.insert("warnings".into(), warnings.into());
        }
        Ok(output)
    }
}

/// The share of the part's middle size above which an edge length is refused. The remesher
/// then keeps a handful of triangles across the part and collapses it: `fixtures/sphere_r15.stl`
/// (Ø30 mm) at 20 mm came out a 13.7 mm³ tetrahedron (the sphere is 14 137 mm³) with exit 0,
/// at 30–100 mm a flat one the check called inside-out (audit21 F4). At half the size a part's
/// smallest section still spans two edges.
pub const MAX_EDGE_PER_PART: f64 = 0.5;

/// A remesh edge length over [`MAX_EDGE_PER_PART`] of the part's middle size.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error(
    "edge_length {} mm is over half the part's middle size ({}): the remesh would keep a \
     handful of triangles and collapse the part; use an edge_length of at most {} mm (a \
     twentieth of the size, {} mm, keeps its shape)",
    scale::mm(*.edge_length),
    scale::middle_size_text(*.middle_size, *.box_middle_side),
    scale::mm(MAX_EDGE_PER_PART * *.middle_size),
    two_digits(*.middle_size / 20.0)
)]
pub struct CoarserThanPart {
    /// The stage's edge length (mm).
    pub edge_length: f64,
    /// The part's middle size (mm; [`Part::middle_size`]).
    pub middle_size: f64,
    /// Its bounding box's middle side (mm), for the message.
    pub box_middle_side: f64,
}

/// The refusal of `params` on `part`, if its edge length is over [`MAX_EDGE_PER_PART`] of the
/// part's middle size (the thickness of a rod or of a plate's width, as the texture's scale
/// checks measure it). A part of no middle size (flat, empty) is the check's to refuse.
pub fn coarser_than_part(params: &RemeshParams, part: &Part) -> Option<CoarserThanPart> {
    let edge_length = f64::from(params.edge_length);
    let middle_size = part.middle_size();
    (middle_size > 0.0 && edge_length > MAX_EDGE_PER_PART * middle_size).then_some(
        CoarserThanPart {
            edge_length,
            middle_size,
            box_middle_side: part.box_middle_side(),
        },
    )
}

/// Whether the remesher's planar fast path applies to the estimated input: allowed (`planar`
/// not `"off"`) and every crease of a piecewise planar input sharper than the feature angle,
/// so that the remesher's patches are the input's flat faces.
fn takes_planar_path(params: &RemeshParams, before: &MeshEstimate) -> bool {
    params.planar != PlanarMode::Off
        && before
            .planar_crease_deg
            .is_some_and(|c| c > f64::from(params.feature_angle))
}

/// The share of the edge length above which the remesh's deviation is worth a word. Chords of
/// length `L` on a radius `r` stand off by about `L²/8r`, a quarter of `L` at `r = L/2`: beyond
/// it a rounded edge or a small detail was cut, not followed, and a user reading a later
/// stage's tolerance (decimate within 0.01 mm) would believe the shape kept to that.
const WARN_DEVIATION_PER_EDGE: f64 = 0.25;

/// The warning for a remesh whose surface lies `max_deviation` mm from the input at target
/// edge length `edge_length` mm, if that is more than [`WARN_DEVIATION_PER_EDGE`] of it. It
/// gives a value (audit14 B2: "a smaller edge_length" left the user to guess; `solidtex
/// texture` fits its own length to the part's detail and says so in its flags): chords stand off by `L²/8r`, so the deviation per
/// edge length scales as `L` and `L · (0.25 L / deviation)` brings it to the quarter, where a
/// detail is followed at all; a collapsed detail may need less.
fn deviation_warning(max_deviation: f64, edge_length: f64) -> Option<String> {
    (max_deviation > WARN_DEVIATION_PER_EDGE * edge_length).then(|| {
        let wanted = edge_length * WARN_DEVIATION_PER_EDGE * edge_length / max_deviation;
        format!(
            "the remeshed surface lies up to {max_deviation:.3} mm from the input ({:.2} of the \
             edge length {edge_length:.3} mm): rounded edges or details finer than the edge length \
             are cut by chords, not followed; an edge_length of about {} mm follows them to \
             within a quarter of that edge length, the remesh's own criterion (a texture judges \
             the loss against its relief instead; docs/remesh.md, \"Known limits\")",
            max_deviation / edge_length,
            two_digits(wanted)
        )
    })
}

/// `x` to two significant digits, for a suggested value (`0.066`, `0.15`).
fn two_digits(x: f64) -> String {
    if !(x.is_finite() && x > 0.0) {
        return format!("{x}");
    }
    let decimals = (1 - x.log10().floor() as i32).max(0) as usize;
    format!("{x:.decimals$}")
}

#[cfg(test)]
mod tests {
    use super::*;
    use solidtex_mesh::primitives::{box_mesh, uv_sphere};
    use solidtex_mesh::{NoProgress, Vec3};

    #[test]
    fn a_deviation_above_a_quarter_of_the_edge_is_warned() {
        assert_eq!(deviation_warning(0.049, 0.2), None);
        let w = deviation_warning(0.133, 0.2).expect("warned");
        assert!(
            w.contains("0.133 mm") && w.contains("0.67 of the edge length 0.200 mm"),
            "{w}"
        );
        // 0.2 · (0.25 · 0.2 / 0.133) = 0.075 mm: the quarter by the chords' L² law.
        assert!(w.contains("an edge_length of about 0.075 mm"), "{w}");
    }

    /// The estimates of the two measured curved remeshes (see [`REMESH_BYTES_PER_TRIANGLE`]:
    /// input triangles and area as `solidtex info` gives them, peak resident size from
    /// `/usr/bin/time -v`) cover the measured peak, by at most 1.2×.
    #[test]
    fn the_peak_estimate_covers_the_measured_curved_remeshes() {
        // (input triangles, area mm², edge length mm, measured peak bytes)
        let measured = [
            (8220.0, 55_761.206, 0.4, 620_432.0 * 1024.0),
            (9438.0, 388.606, 0.035, 505_708.0 * 1024.0),
        ];
        for (triangles, area_mm2, l, peak) in measured {
            let before = MeshEstimate {
                triangles,
                area_mm2,
                bbox_min: [0.0; 3],
                bbox_max: [100.0; 3],
                edge_length: 1.0,
                peak_bytes: 0.0,
                planar_crease_deg: None,
                sizes: None,
            };
            let est = RemeshParams::new(l).estimate(&before).peak_bytes;
            assert!(
                est >= peak && est <= 1.2 * peak,
                "L {l}: estimate {:.0} MB, measured {:.0} MB",
                est / 1e6,
                peak / 1e6
            );
        }
    }

    /// The planar fast path's estimate covers the measured peaks of the 20 mm cube (see
    /// [`PLANAR_REMESH_BYTES_PER_TRIANGLE`]) by at most 2×, where the iterations' figure put it
    /// 7–8.6× high; without the fast path (`planar` off, or a feature angle over the input's
    /// creases) the estimate is the iterations' again.
    #[test]
    fn the_peak_estimate_of_a_plane_faced_part_is_within_twice_the_measured() {
        let cube = MeshEstimate::of_mesh(&box_mesh(Vec3::ZERO, Vec3::splat(20.0), 11));
        assert_eq!(cube.planar_crease_deg.map(f64::round), Some(90.0));
        // (edge length mm, measured peak resident kB of `cube20_grid.stl`, 2 400 mm²)
        for (l, peak_kb) in [(0.1, 65_144.0), (0.05, 222_996.0), (0.035, 429_712.0)] {
            let peak = peak_kb * 1024.0;
            let est = RemeshParams::new(l).estimate(&cube).peak_bytes;
            assert!(
                est >= peak && est <= 2.0 * peak,
                "L {l}: estimate {:.0} MB, measured {:.0} MB",
                est / 1e6,
                peak / 1e6
            );
        }
        let iterated = |p: RemeshParams| {
            let planar = p.estimate(&cube).peak_bytes;
            let curved = p.estimate(&MeshEstimate {
                planar_crease_deg: None,
                ..cube
            });
            assert_eq!(planar, curved.peak_bytes);
        };
        let mut off = RemeshParams::new(0.1);
        off.planar = PlanarMode::Off;
        iterated(off);
        let mut blunt = RemeshParams::new(0.1);
        blunt.feature_angle = 95.0;
        iterated(blunt);
    }

    /// Through the stage: a box's faces are followed exactly (no warning); a sphere of radius
    /// 1 mm at edge length 1.6 mm is cut by chords (sagitta ≈ L²/8r = 0.32 mm = 0.2 L at the
    /// edge length, more where the remesher's edges are longer), a small one at 0.4 mm is not.
    /// The sphere is a detail beside a 10 mm box in the same mesh: alone, 1.6 mm is over half
    /// its size, which the stage refuses.
    #[test]
    fn the_stage_warns_where_chords_cut_a_curve() {
        let warned = |mesh: Mesh, l: f32| {
            let params = RemeshParams::new(l);
            let out = params.run(mesh, &NoProgress).expect("remeshed");
            let dev = out.metrics["max_deviation"].as_f64().unwrap();
            (out.metrics.contains_key("warnings"), dev)
        };
        let (w, dev) = warned(box_mesh(Vec3::ZERO, Vec3::splat(4.0), 4), 0.5);
        assert!(!w, "box: deviation {dev}");
        let sphere = || {
            let mut m = box_mesh(Vec3::new(3.0, -5.0, -5.0), Vec3::new(13.0, 5.0, 5.0), 5);
            let s = uv_sphere(Vec3::ZERO, 1.0, 48, 24);
            let base = m.positions.len() as u32;
            m.positions.extend(s.positions);
            m.triangles
                .extend(s.triangles.iter().map(|t| t.map(|i| i + base)));
            m
        };
        let (w, dev) = warned(sphere(), 0.2);
        assert!(!w && dev < 0.05, "sphere at 0.2: deviation {dev}");
        let (w, dev) = warned(sphere(), 1.6);
        assert_eq!(w, dev > 0.4, "sphere at 1.6: deviation {dev}");
        assert!(w, "sphere at 1.6: deviation {dev}");
    }

    /// `mesh` turned by `z_deg` about z (in `f64`, rounded to `f32`).
    fn turned(mut mesh: Mesh, z_deg: f64) -> Mesh {
        let r = glam::DMat3::from_rotation_z(z_deg.to_radians());
        mesh.transform_positions(|p| (r * p.as_dvec3()).as_vec3());
        mesh
    }

    /// The plan's check (the sizes of the stage's estimated input) on `json` for `mesh`.
    fn planned(json: &str, mesh: &Mesh) -> Result<(), crate::PipelineError> {
        let plan = crate::Plan::new(crate::Pipeline::from_json_str(json).unwrap()).unwrap();
        let input = MeshEstimate::of_mesh(mesh);
        crate::stages::texture::scale_checks(&plan, &input, &plan.estimate(&input)).map(|_| ())
    }

    /// audit21 F4: the Ø30 mm sphere at edge length 20 mm became a 13.7 mm³ tetrahedron with
    /// exit 0. An edge length over half the part's middle size is refused before any work,
    /// naming the stage, both figures and the largest that passes; the estimate after a scale
    /// counts; a part turned off its axes (box 73 mm across) is refused by the plan and by the
    /// stage, both by the rod's 4 mm.
    #[test]
    fn an_edge_length_over_half_the_part_is_refused() {
        let json = |l: f64| format!(r#"{{"stages": [{{"stage": "remesh", "edge_length": {l}}}]}}"#);
        let sphere = uv_sphere(Vec3::ZERO, 15.0, 64, 32);
        // The sphere's size is its solid's, 0.775 × its diameter (23.2 mm), in the plan as in
        // the stage: the plan carries the input's measured sizes (`MeshEstimate::sizes`).
        let e = planned(&json(20.0), &sphere).unwrap_err().to_string();
        assert!(
            e.starts_with(
                "stages[0]: `remesh`: edge_length 20.000 mm is over half the part's \
                           middle size (23.2"
            ) && e.contains("its bounding box's middle side is 30.000 mm")
                && e.contains("at most 11.6"),
            "{e}"
        );
        assert!(planned(&json(12.0), &sphere).is_err());
        assert!(planned(&json(11.5), &sphere).is_ok());
        assert!(planned(&json(1.0), &sphere).is_ok());
        let stage = RemeshParams::new(20.0)
            .run(sphere, &NoProgress)
            .unwrap_err();
        assert!(
            stage.to_string().contains("edge_length 20.000 mm"),
            "{stage}"
        );
        // A placement before it: the 20 mm cube scaled to 2 mm takes at most 1 mm.
        let cube = box_mesh(Vec3::ZERO, Vec3::splat(20.0), 4);
        let scaled = |l: f64| {
            format!(
                r#"{{"stages": [{{"stage": "scale", "factor": 0.1}},
                {{"stage": "remesh", "edge_length": {l}}}]}}"#
            )
        };
        let e = planned(&scaled(1.5), &cube).unwrap_err().to_string();
        assert!(
            e.starts_with("stages[1]: `remesh`") && e.contains("(2.000 mm)"),
            "{e}"
        );
        assert!(planned(&scaled(1.0), &cube).is_ok());
        // The rod: refused upright and turned by the plan (whose box is 73 mm across turned),
        // and by the stage before it remeshes.
        let rod = || box_mesh(Vec3::ZERO, Vec3::new(100.0, 4.0, 4.0), 10);
        let e = planned(&json(10.0), &rod()).unwrap_err().to_string();
        assert!(e.contains("(4.000 mm)"), "{e}");
        let rod45 = turned(rod(), 45.0);
        let e = planned(&json(10.0), &rod45).unwrap_err().to_string();
        assert!(
            e.contains("(4.000 mm, its size whichever way it lies"),
            "{e}"
        );
        let e = RemeshParams::new(10.0)
            .run(rod45, &NoProgress)
            .unwrap_err()
            .to_string();
        assert!(
            e.contains(
                "middle size (4.000 mm, its size whichever way it lies; its bounding box's middle \
                 side is 73."
            ),
            "{e}"
        );
        // Under 2 mm it is remeshed, whichever way it lies.
        let out = RemeshParams::new(1.9)
            .run(turned(rod(), 45.0), &NoProgress)
            .expect("remeshed");
        assert!(
            out.mesh.triangle_count() > 100,
            "{}",
            out.mesh.triangle_count()
        );
    }
}

#[cfg(test)]
mod model_tests {
    use super::*;
    use solidtex_mesh::NoProgress;

    /// The remesher's own warnings survive next to the stage's deviation warning: the repaired
    /// Utah teapot at L = 0.52 keeps 2 self-intersecting pairs (the spout tip's thin lip,
    /// `docs/remesh.md`) and is cut by chords; both are said. (The stage used to replace the
    /// report's warnings with its own.)
    #[test]
    fn the_remeshers_warnings_are_kept() {
        let path = format!(
            "{}/../../../shared/models/utah_teapot.stl",
            env!("CARGO_MANIFEST_DIR")
        );
        let raw = solidtex_stl::read_stl(std::path::Path::new(&path)).expect("read the teapot");
        let (input, _) = solidtex_repair::repair(&raw, &Default::default(), &NoProgress)
            .expect("repair the teapot");
        let out = RemeshParams::new(0.52)
            .run(input, &NoProgress)
            .expect("remeshed");
        let warnings: Vec<&str> = out.metrics["warnings"]
            .as_array()
            .expect("warnings")
            .iter()
            .map(|w| w.as_str().unwrap())
            .collect();
        let pairs = out.metrics["self_intersecting_pairs"].as_u64().unwrap();
        assert!(pairs > 0, "{warnings:?}");
        assert!(
            warnings.iter().any(|w| w.contains("self-intersecting")),
            "{warnings:?}"
        );
        assert!(
            warnings
                .iter()
                .any(|w| w.contains("the remeshed surface lies up to")),
            "{warnings:?}"
        );
    }
}

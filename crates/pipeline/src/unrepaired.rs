//! A pipeline without a `repair` stage on an input that is not closed, or that crosses itself:
//! said before any work.
//!
//! Without repair nothing closes an open input (remesh, texture and decimate keep its holes),
//! so a `check` stage would refuse it only after every stage before it ran, which on a large
//! part is minutes of work for a known answer. Placement stages cost next to nothing: a
//! pipeline of them still runs to its check, which reports the defects (exit 1, the report). With a check ahead the plan is refused; without
//! one it runs (the user asked for no check) with a warning that the output is not print-ready.

use solidtex_mesh::Mesh;
use solidtex_mesh::intersect::{first_self_intersection, pair_scan_bvh};
use solidtex_mesh::topology::{Topology, analyze};

use crate::plan::Plan;
use crate::stage::StageRole;

/// What [`unrepaired_input`] found.
#[derive(Debug, Clone, PartialEq)]
pub enum Unrepaired {
    /// A check stage would fail after the work before it: refuse before any work.
    Refuse(String),
    /// No check stage: the output will not be print-ready; run with this warning.
    Warn(String),
}

impl Unrepaired {
    /// The message.
    pub fn message(&self) -> &str {
        match self {
            Unrepaired::Refuse(m) | Unrepaired::Warn(m) => m,
        }
    }
}

/// The defects of `t` that only the repair stage fixes and every check refuses: open edges,
/// non-manifold edges and vertices, inconsistent orientation.
pub fn topology_defects(t: &Topology) -> Vec<String> {
    let mut defects = Vec::new();
    if t.open_edges > 0 {
        defects.push(format!("{} open edges", t.open_edges));
    }
    if t.non_manifold_edges > 0 || t.non_manifold_vertices > 0 {
        defects.push(format!(
            "{} non-manifold edges and {} non-manifold vertices",
            t.non_manifold_edges, t.non_manifold_vertices
        ));
    }
    if t.inconsistent_edges > 0 {
        defects.push(format!(
            "{} inconsistently oriented edges",
            t.inconsistent_edges
        ));
    }
    defects
}

/// For a plan with no `repair` stage before its first `check` (or none at all) and some work
/// (remesh, texture, decimate) before it: whether `mesh` has a defect only repair fixes (open or
/// non-manifold or inconsistent topology; else a self-intersection), and what to do about it.
/// `None` when there is a repair stage, no work to waste (a pipeline of checks or placements
/// reports the defects at its check) or nothing to fix. The topology pass and the crossing scan
/// run only in that case.
pub fn unrepaired_input(plan: &Plan, mesh: &Mesh) -> Option<Unrepaired> {
    let stages = &plan.pipeline().stages;
    let first_check = stages
        .iter()
        .position(|s| s.op().role() == StageRole::Check);
    let before = &stages[..first_check.unwrap_or(stages.len())];
    let repaired = before.iter().any(|s| s.op().role() == StageRole::Repair);
    let work = before.iter().any(|s| {
        matches!(
            s.op().role(),
            StageRole::Remesh | StageRole::Texture | StageRole::Decimate
        )
    });
    if repaired || !work {
        return None;
    }
    let defects = topology_defects(&analyze(mesh));
    let found = if !defects.is_empty() {
        format!(
            "the input is not a closed, consistently oriented manifold ({}) and the pipeline has \
             no `repair` stage",
            defects.join(", ")
        )
    } else if let Some((v, zero)) = inside_out(mesh) {
        // Every check refuses it, and the stages before would push the texture inwards and
        // look for the bed at the top (audit18 F4). A volume of 0 is no orientation at all
        // (audit21 F6: a flat closed sheet was called inside-out).
        if v.abs() <= zero {
            "the input encloses no volume (its signed volume is 0 within rounding: a flat or \
             collapsed closed surface, or shells of opposite orientation that cancel) and the \
             pipeline has no `repair` stage"
                .to_owned()
        } else {
            format!(
                "the input is inside-out (its signed volume is {v:.3} mm³: the triangles face \
                 inwards) and the pipeline has no `repair` stage"
            )
        }
    } else if let Some([a, b]) = first_self_intersection(mesh, &pair_scan_bvh(mesh)) {
        // Crossings too: no stage but repair removes them, so the check would fail on them
        // after all the work (audit16 D6). One scan, stopping at the first pair, as `check`.
        format!(
            "the input crosses itself (e.g. triangles {a} and {b}) and the pipeline has no \
             `repair` stage"
        )
    } else {
        return None;
    };
    let fix = "add {\"stage\": \"repair\"} at the start of the pipeline";
    Some(match first_check {
        Some(i) => Unrepaired::Refuse(format!(
            "{found}: its `check` (stages[{i}]) would refuse the result after the {i} stage(s) \
             before it ran; {fix}"
        )),
        None => Unrepaired::Warn(format!(
            "{found}: the output will not be print-ready (no stage closes it); {fix}"
        )),
    })
}

/// The signed volume of a closed, consistently oriented `mesh` that is not positive beyond
/// rounding (`check`'s `outward` rule for the whole mesh), or `None`.
/// The signed volume and its rounding band when the volume is not positive beyond rounding.
fn inside_out(mesh: &Mesh) -> Option<(f64, f64)> {
    let v = mesh.signed_volume_bounded();
    (v.volume <= v.zero_band()).then_some((v.volume, v.zero_band()))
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

    /// A box with its last two triangles (one square of the grid) removed: 4 open edges.
    fn open_box() -> Mesh {
        let mut m = box_mesh(Vec3::ZERO, Vec3::splat(10.0), 2);
        m.triangles.truncate(m.triangles.len() - 2);
        m
    }

    #[test]
    fn an_open_input_without_repair_is_refused_before_a_check_and_warned_without_one() {
        let open = open_box();
        assert_eq!(analyze(&open).open_edges, 4, "the fixture");
        let r = unrepaired_input(
            &plan(r#"{"stages": [{"stage": "remesh", "edge_length": 2}, {"stage": "check"}]}"#),
            &open,
        );
        let Some(Unrepaired::Refuse(m)) = &r else {
            panic!("{r:?}")
        };
        assert!(m.contains("(4 open edges)"), "{m}");
        assert!(m.contains("stages[1]") && m.contains("\"repair\""), "{m}");
        let r = unrepaired_input(
            &plan(
                r#"{"final_check": false, "stages": [{"stage": "decimate", "tolerance": 0.01}]}"#,
            ),
            &open,
        );
        assert!(
            matches!(&r, Some(Unrepaired::Warn(m)) if m.contains("not be print-ready")),
            "{r:?}"
        );
        // A repair before the check, a pipeline of checks or placements only, or a closed
        // input: nothing.
        for json in [
            r#"{"stages": [{"stage": "repair"}, {"stage": "remesh", "edge_length": 2}, {"stage": "check"}]}"#,
            r#"{"stages": [{"stage": "check"}]}"#,
            r#"{"stages": [{"stage": "place_on_bed"}, {"stage": "check"}]}"#,
        ] {
            assert_eq!(unrepaired_input(&plan(json), &open), None, "{json}");
        }
        let closed = box_mesh(Vec3::ZERO, Vec3::splat(10.0), 2);
        let p = plan(r#"{"stages": [{"stage": "remesh", "edge_length": 2}, {"stage": "check"}]}"#);
        assert_eq!(unrepaired_input(&p, &closed), None);
    }

    const REMESH_CHECK: &str =
        r#"{"stages": [{"stage": "remesh", "edge_length": 2}, {"stage": "check"}]}"#;

    /// The refusal of `m` by a remesh-then-check plan, which names the check and the fix.
    fn refused_before_the_check(m: &Mesh) -> String {
        let r = unrepaired_input(&plan(REMESH_CHECK), m);
        let Some(Unrepaired::Refuse(msg)) = &r else {
            panic!("{r:?}")
        };
        assert!(
            msg.contains("stages[1]") && msg.contains("\"repair\""),
            "{msg}"
        );
        msg.clone()
    }

    /// Two closed boxes that overlap: closed and manifold, but crossing each other, which only
    /// repair resolves (audit16 D6): refused before the work, naming a crossing pair.
    #[test]
    fn a_self_crossing_input_without_repair_is_refused_before_a_check() {
        let mut m = box_mesh(Vec3::ZERO, Vec3::splat(10.0), 2);
        let other = box_mesh(Vec3::splat(5.0), Vec3::splat(15.0), 2);
        let base = m.positions.len() as u32;
        m.positions.extend(&other.positions);
        m.triangles
            .extend(other.triangles.iter().map(|t| t.map(|v| v + base)));
        assert!(
            topology_defects(&analyze(&m)).is_empty(),
            "the fixture is closed"
        );
        let msg = refused_before_the_check(&m);
        assert!(
            msg.contains("the input crosses itself (e.g. triangles"),
            "{msg}"
        );
        // With a repair stage first, nothing is said here (repair decides).
        let repaired = plan(
            r#"{"stages": [{"stage": "repair"}, {"stage": "remesh", "edge_length": 2}, {"stage": "check"}]}"#,
        );
        assert_eq!(unrepaired_input(&repaired, &m), None);
    }

    /// A closed box with every triangle turned over: closed, manifold, consistently oriented,
    /// but inside-out, which every check refuses and only repair turns (audit18 F4): refused
    /// before the work, with its volume; the same box the right way round is not.
    #[test]
    fn an_inside_out_input_without_repair_is_refused_before_a_check() {
        let mut m = box_mesh(Vec3::ZERO, Vec3::splat(10.0), 2);
        for t in &mut m.triangles {
            t.swap(1, 2);
        }
        assert!(
            topology_defects(&analyze(&m)).is_empty(),
            "the fixture is closed"
        );
        let msg = refused_before_the_check(&m);
        assert!(
            msg.contains("the input is inside-out (its signed volume is -1000.000 mm³"),
            "{msg}"
        );
        for t in &mut m.triangles {
            t.swap(1, 2);
        }
        assert_eq!(unrepaired_input(&plan(REMESH_CHECK), &m), None);
    }

    /// A closed surface of no volume (a tetrahedron flattened into its base plane) is not called
    /// inside-out (audit21 F6): it has no orientation to turn.
    #[test]
    fn a_flat_closed_input_encloses_no_volume() {
        let m = Mesh {
            positions: vec![
                Vec3::ZERO,
                Vec3::new(10.0, 0.0, 0.0),
                Vec3::new(0.0, 10.0, 0.0),
                Vec3::new(3.0, 3.0, 0.0),
            ],
            triangles: vec![[0, 2, 1], [0, 1, 3], [1, 2, 3], [2, 0, 3]],
        };
        assert!(
            topology_defects(&analyze(&m)).is_empty(),
            "the fixture is closed"
        );
        let msg = refused_before_the_check(&m);
        assert!(msg.contains("the input encloses no volume"), "{msg}");
        assert!(!msg.contains("inside-out"), "{msg}");
    }
}

//! The guard's gap from the process (audit15 C6): a raised texture leaves a slot at least the
//! process's line wide, or as wide as it was when the part made it narrower.

use serde_json::json;
use solidtex_mesh::Mesh;
use solidtex_mesh::primitives::voxel_boundary;

use super::tests_fit::textured;
use super::*;

/// A 6 × 6 × 5 mm block of 0.2 mm cells with a slot through y, `cells` cells (0.2 mm each)
/// wide from x = 2.8 mm, from z = 1 mm up to the top.
fn slotted(cells: i32) -> Mesh {
    voxel_boundary([30, 30, 25], 0.2, |i, _, k| {
        !((14..14 + cells).contains(&i) && k >= 5)
    })
}

/// The slot's width after the texture, as a lower bound: the textured slot walls (the input's
/// vertices on the planes x = `lo` and x = `hi`) lie in the slabs x ≤ max(left) and x ≥
/// min(right), so no two points of them are closer than the difference. Only the walls' middle,
/// 1 mm (the direction smoothing's radius, 2 × the relief) from the slot's floor, rim and open
/// ends: nearer to those edges the displacement is tilted along the edge's other face, and so is
/// the guard's gap ray, which then meets the far wall obliquely or passes over its rim
/// (docs/pipelines.md, "Gaps").
fn opening(input: &Mesh, out: &Mesh, lo: f32, hi: f32) -> f32 {
    let on = |x: f32| {
        move |&(p, _): &(&solidtex_mesh::Vec3, &solidtex_mesh::Vec3)| {
            (p.x - x).abs() < 1e-4 && (2.0..=4.0).contains(&p.z) && (1.0..=5.0).contains(&p.y)
        }
    };
    let pairs: Vec<_> = input.positions.iter().zip(&out.positions).collect();
    let left = pairs.iter().copied().filter(on(lo)).map(|(_, q)| q.x);
    let right = pairs.iter().copied().filter(on(hi)).map(|(_, q)| q.x);
    right.fold(f32::INFINITY, f32::min) - left.fold(f32::NEG_INFINITY, f32::max)
}

#[test]
fn a_raised_texture_leaves_a_slot_the_process_line_wide_or_as_it_was() {
    // Scales cover the whole surface: every wall vertex is pushed into the slot.
    let scales = json!({"kind": "scales", "size": 2, "height": 0.5});
    let fff = AutoParams {
        edge_length: Some(0.44),
        ..AutoParams::new(Process::Fff.profile())
    };
    let (doc, c) = texture_pipeline(&scales, &fff).unwrap();
    assert_eq!(c.min_gap, 0.4);
    assert_eq!(doc["stages"][2]["guard"]["min_gap"], 0.4);
    // The guard's own default (0.1 × the 0.5 mm height) without the command's gap.
    let mut default = doc.clone();
    default["stages"][2]
        .as_object_mut()
        .unwrap()
        .remove("guard");
    for (cells, want) in [(3, 0.4), (2, 0.4), (1, 0.2)] {
        let width = 0.2 * cells as f32;
        let part = slotted(cells);
        let (lo, hi) = (2.8, 2.8 + width);
        let out = textured(&doc, &part);
        let got = opening(&part, &out, lo, hi);
        assert!(got >= want - 1e-3, "{width} mm slot: {got} mm");
        // Textured at all: the walls moved towards each other where the slot allowed it.
        if cells == 3 {
            assert!(got < width - 0.05, "{width} mm slot untouched: {got} mm");
        }
        // The guard's default lets the walls much closer (0.05 mm for a 0.5 mm relief).
        if cells > 1 {
            let closed = opening(&part, &textured(&default, &part), lo, hi);
            assert!(
                closed < want - 0.1,
                "{width} mm slot by default: {closed} mm"
            );
        }
    }
}

#[test]
fn the_gap_is_the_process_line_unless_the_guards_default_is_wider_or_it_is_given() {
    let (g, rule) = choose_min_gap(0.5, &Process::Fff.profile());
    assert_eq!(g, 0.4);
    assert!(rule.starts_with("the nozzle width"), "{rule}");
    assert_eq!(choose_min_gap(0.5, &Process::Polyjet.profile()).0, 0.05);
    assert_eq!(choose_min_gap(0.1, &Process::Polyjet.profile()).0, 0.042);
    assert_eq!(choose_min_gap(0.5, &Process::Sls.profile()).0, 0.3);
    let scales = json!({"kind": "scales", "size": 3, "height": 0.6});
    let given = AutoParams {
        min_gap: Some(0.1),
        ..AutoParams::new(Process::Fff.profile())
    };
    let (doc, c) = texture_pipeline(&scales, &given).unwrap();
    assert_eq!((c.min_gap, c.min_gap_rule.as_str()), (0.1, "given"));
    assert_eq!(doc["stages"][2]["guard"]["min_gap"], 0.1);
    let bad = AutoParams {
        min_gap: Some(-1.0),
        ..given
    };
    let e = texture_pipeline(&scales, &bad).unwrap_err().to_string();
    assert!(e.contains("min_gap"), "{e}");
}

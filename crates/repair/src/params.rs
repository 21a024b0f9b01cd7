//! Parameters of the repair stage.

use schemars::JsonSchema;
use serde::{Deserialize, Serialize};
use solidtex_mesh::params::{InvalidParam, Validate, check_positive, check_range};

/// What the repair stage may change, and how far. Every field is optional in JSON; the default
/// is given in each field's documentation. Lengths are millimetres.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields, default)]
pub struct RepairParams {
    /// Merge vertices whose coordinates are bit-identical (`-0.0` and `+0.0` are the same).
    /// This is the weld the STL reader and the checkers do, so it is safe. Default `true`.
    pub weld: bool,
    /// With `weld` on, also merge vertices on open edges that lie within this fraction of the
    /// bounding-box diagonal of each other (a ratio, no unit; default `1e-5`, 1 µm on a 100 mm
    /// part; `0` turns it off). Rounded ASCII digits and merged meshes leave copies of a vertex
    /// a float step or so apart, which open slits along the facets' edges. Vertices of closed
    /// edges are never moved, and a merge is made only when it pairs open edges without making
    /// an edge non-manifold or a triangle turned over or degenerate.
    #[schemars(range(min = 0, max = 1e-3))]
    pub weld_boundary_tolerance: f64,
    /// Remove triangles that repeat a vertex, and zero-area triangles by collapsing their
    /// (near-)zero-length edges or flipping the long edge of caps. Default `true`.
    pub remove_degenerate: bool,
    /// A triangle is degenerate when it repeats a vertex or its area is at most
    /// `degenerate_area_ratio · d²`, `d` the bounding-box diagonal: the same rule as `check`
    /// and `validate.py` (default `1e-12`, `solidtex_mesh::topology::DEGENERATE_AREA_RATIO`,
    /// the ratio `check` always uses). At most `1e-8`: at 1e-3 ordinary 1.5 mm triangles of
    /// the teapot counted as degenerate and every shared model was refused (audit21 F11).
    #[schemars(range(min = 0, max = 1e-8))]
    pub degenerate_area_ratio: f64,
    /// A degenerate triangle whose shortest edge is at most this long (mm) is removed by
    /// collapsing that edge, which moves one vertex by at most this distance; longer ones
    /// (caps: a vertex lying on the opposite edge) are removed by flipping their longest edge,
    /// which moves nothing. Default `0.01` mm.
    #[schemars(range(min = 0, max = 1))]
    pub collapse_length: f32,
    /// Remove duplicate triangles (same three vertices): one copy of the majority orientation
    /// is kept. When both orientations occur equally often, one copy is kept if the surface
    /// around needs it to close (a facet that also comes reversed), none otherwise (a
    /// zero-thickness fin or sheet, the wall between two solids sharing a face). Default `true`.
    pub remove_duplicates: bool,
    /// Make the orientation of every shell consistent and outward. Default `true`.
    pub orient: bool,
    /// Fill holes (boundary loops) that are within both limits below; a larger hole is refused.
    /// Default `true`.
    pub fill_holes: bool,
    /// Largest hole to fill, in boundary edges. Default `64`.
    #[schemars(range(min = 3, max = 100_000))]
    pub max_hole_edges: u32,
    /// Largest hole to fill: the greatest distance between two of its boundary vertices (mm).
    /// A missing facet (three boundary edges, or four in one plane) is filled whatever its
    /// size. Default `5` mm.
    #[schemars(extend("exclusiveMinimum" = 0), range(max = 1e6))]
    pub max_hole_diameter: f32,
    /// Insert interior vertices into each hole patch so its edges approach the mean edge
    /// length of the hole's boundary (instead of a fan of slivers). Default `true`.
    pub refine_holes: bool,
    /// Remove intersecting triangle pairs within one shell: the pairs and a ring of neighbours
    /// are deleted and the holes filled, with a wider ring until nothing intersects, as long as
    /// the surface moves at most `max_self_intersection_deviation` (`docs/repair.md`).
    /// Intersections between separate shells (overlapping solids) are not removed. Default
    /// `true`: it only acts on input that would otherwise be refused or not print-ready, and
    /// what it changed is reported (`self_intersections_removed`).
    pub remove_self_intersections: bool,
    /// Largest change of shape `remove_self_intersections` may make: the two-sided Hausdorff
    /// distance between the surface before and after (mm). Beyond it the input is refused (or,
    /// with `refuse_self_intersections: false`, left as it was). Default `0.2` mm: one typical
    /// layer height and half a typical nozzle width, below what a print can show.
    #[schemars(extend("exclusiveMinimum" = 0), range(max = 1e6))]
    pub max_self_intersection_deviation: f32,
    /// Refuse input whose triangles still intersect each other after the removal above (or
    /// without it). When `false` the pairs are only counted in the report. Default `true`.
    pub refuse_self_intersections: bool,
}

impl Default for RepairParams {
    fn default() -> Self {
        RepairParams {
            weld: true,
            weld_boundary_tolerance: 1e-5,
            remove_degenerate: true,
            degenerate_area_ratio: solidtex_mesh::topology::DEGENERATE_AREA_RATIO,
            collapse_length: 0.01,
            remove_duplicates: true,
            orient: true,
            fill_holes: true,
            max_hole_edges: 64,
            max_hole_diameter: 5.0,
            refine_holes: true,
            remove_self_intersections: true,
            max_self_intersection_deviation: 0.2,
            refuse_self_intersections: true,
        }
    }
}

impl Validate for RepairParams {
    fn validate(&self) -> Result<(), InvalidParam> {
        check_range(
            "weld_boundary_tolerance",
            self.weld_boundary_tolerance,
            0.0,
            1e-3,
            "",
        )?;
        check_range(
            "degenerate_area_ratio",
            self.degenerate_area_ratio,
            0.0,
            1e-8,
            "",
        )?;
        check_range(
            "collapse_length",
            self.collapse_length as f64,
            0.0,
            1.0,
            "mm",
        )?;
        if self.max_hole_edges < 3 || self.max_hole_edges > 100_000 {
            return Err(InvalidParam::new(
                "max_hole_edges",
                format!("must be between 3 and 100000, got {}", self.max_hole_edges),
            ));
        }
        check_positive(
            "max_hole_diameter",
            self.max_hole_diameter as f64,
            1e6,
            "mm",
        )?;
        check_positive(
            "max_self_intersection_deviation",
            self.max_self_intersection_deviation as f64,
            1e6,
            "mm",
        )?;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_round_trip_and_unknown_fields_are_refused() {
        let p: RepairParams = serde_json::from_str("{}").unwrap();
        assert_eq!(p, RepairParams::default());
        assert!(p.validate().is_ok());
        let p: RepairParams = serde_json::from_str(r#"{"max_hole_edges": 12}"#).unwrap();
        assert_eq!(p.max_hole_edges, 12);
        assert!(serde_json::from_str::<RepairParams>(r#"{"max_holes": 1}"#).is_err());
        let bad = RepairParams {
            max_hole_diameter: -1.0,
            ..RepairParams::default()
        };
        assert_eq!(bad.validate().unwrap_err().field, "max_hole_diameter");
        let bad = RepairParams {
            max_hole_edges: 2,
            ..RepairParams::default()
        };
        assert_eq!(bad.validate().unwrap_err().field, "max_hole_edges");
        let bad = RepairParams {
            max_self_intersection_deviation: 0.0,
            ..RepairParams::default()
        };
        assert_eq!(
            bad.validate().unwrap_err().field,
            "max_self_intersection_deviation"
        );
        let bad = RepairParams {
            weld_boundary_tolerance: 0.01,
            ..RepairParams::default()
        };
        assert_eq!(bad.validate().unwrap_err().field, "weld_boundary_tolerance");
        let p: RepairParams =
            serde_json::from_str(r#"{"remove_self_intersections": false}"#).unwrap();
        assert!(!p.remove_self_intersections && p.refuse_self_intersections);
    }
}

//! The print-readiness check behind `solidtex check`.
//!
//! A mesh is **print-ready** when all of these hold:
//! - it has at least one triangle, every index is in range and every position is finite;
//! - it is at most [`crate::extent::MAX_EXTENT_MM`] across (a larger one is a corrupt
//!   coordinate or the wrong units: [`crate::extent`]);
//! - watertight: every edge is used by exactly two triangles;
//! - vertex-manifold: every vertex has a single fan of triangles;
//! - consistently oriented: the two triangles on every edge wind oppositely;
//! - outward: the total signed volume is positive beyond rounding (beyond its error bound and
//!   1e-9 of the tetrahedra's absolute sum: [`crate::SignedVolume::zero_band`]), and every
//!   shell faces the way its nesting asks (`crate::nesting`: inner shells of hollow parts are
//!   legitimately negative, but a shell that no other contains, or one inside a cavity, must be
//!   positive — the rule `repair` orients by);
//! - no degenerate triangle (a repeated vertex index, or an area of at most `1e-12 · d²`, d the
//!   bounding-box diagonal: [`crate::topology::degenerate_area_threshold`], the rule of
//!   `validate.py` and `repair`) and no duplicate;
//! - no self-intersection in the exact sense of [`crate::intersect`] (when enabled). Pairs are
//!   counted, not stored, and the count stops at [`MAX_COUNTED_PAIRS`] (a triangle soup has
//!   millions: the scan would be quadratic), reported as "at least".
//!
//! Each failed condition adds a human-readable reason naming the first offending place.

use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

use crate::Mesh;
use crate::adjacency::EdgeTable;
use crate::extent::{fmt_coords, implausible_extent, tiny_extent};
use crate::intersect::{pair_scan_bvh, self_intersection_summary};
use crate::nesting::{ShellProbe, nesting_depths, winding_number};
use crate::params::{InvalidParam, Validate};
use crate::topology::{Topology, analyze_with};
use glam::DVec3;

/// The self-intersection scan stops once it has found this many pairs: enough to say the mesh is
/// broken, and a bounded cost (about a CPU second on a triangle soup, whose pairs grow with
/// the square of its size).
pub const MAX_COUNTED_PAIRS: usize = 1_000_000;

/// Parameters of the `check` stage.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct CheckParams {
    /// Test for self-intersections (exact, with the BVH). Default `true`; turning it off makes
    /// the check purely topological and the verdict ignores intersections.
    #[serde(default = "default_true")]
    pub self_intersections: bool,
}

fn default_true() -> bool {
    true
}

impl Default for CheckParams {
    fn default() -> Self {
        CheckParams {
            self_intersections: true,
        }
    }
}

impl Validate for CheckParams {
    fn validate(&self) -> Result<(), InvalidParam> {
        Ok(())
    }
}

/// What the check found.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct CheckReport {
    /// All conditions hold.
    pub print_ready: bool,
    /// One sentence per failed condition, naming the first offending place.
    pub reasons: Vec<String>,
    /// Triangles.
    pub triangles: usize,
    /// Vertices.
    pub vertices: usize,
    /// Every edge used by exactly two triangles.
    pub watertight: bool,
    /// No edge used by more than two triangles.
    pub edge_manifold: bool,
    /// Every vertex has one fan.
    pub vertex_manifold: bool,
    /// Opposite winding across every manifold edge.
    pub consistently_oriented: bool,
    /// Total signed volume is positive (beyond rounding), and every shell faces the way its
    /// nesting asks (one inside no other shell, or inside a cavity, faces outwards).
    pub outward: bool,
    /// Total signed volume in mm³.
    pub volume: f64,
    /// Components whose own signed volume is negative (inner shells, or inside-out parts).
    pub negative_volume_components: usize,
    /// Open edges.
    pub open_edges: usize,
    /// Non-manifold edges.
    pub non_manifold_edges: usize,
    /// Non-manifold vertices.
    pub non_manifold_vertices: usize,
    /// Inconsistently wound edges.
    pub inconsistent_edges: usize,
    /// Degenerate triangles.
    pub degenerate: usize,
    /// Duplicate triangles.
    pub duplicate: usize,
    /// Intersecting triangle pairs (`None` when not tested); when
    /// `self_intersecting_pairs_capped`, [`MAX_COUNTED_PAIRS`] (there are at least that many).
    pub self_intersecting_pairs: Option<usize>,
    /// The count stopped at [`MAX_COUNTED_PAIRS`]. In the JSON only when `true`.
    #[serde(skip_serializing_if = "std::ops::Not::not")]
    pub self_intersecting_pairs_capped: bool,
    /// Distinct triangles in intersecting pairs (`None` when not tested, or when the count was
    /// capped: a stopped parallel scan sees a different subset each run).
    pub self_intersecting_triangles: Option<usize>,
    /// The first intersecting pair (lexicographically smallest), if any.
    pub first_self_intersection: Option<[u32; 2]>,
    /// The mesh is larger than [`crate::extent::MAX_EXTENT_MM`] or smaller than
    /// [`crate::extent::MIN_EXTENT_MM`]: corrupt coordinates or the wrong units. In the JSON
    /// only when `true`.
    #[serde(skip_serializing_if = "std::ops::Not::not")]
    pub implausible_extent: bool,
    /// Vertices with a NaN or infinite coordinate.
    pub non_finite_vertices: usize,
    /// Triangle indices pointing past the vertex array.
    pub invalid_indices: usize,
    /// Connected components.
    pub components: usize,
}

/// Runs the check. Never panics on bad indices or coordinates: they are reported.
pub fn check(mesh: &Mesh, params: &CheckParams) -> CheckReport {
    let mut r = CheckReport {
        triangles: mesh.triangles.len(),
        vertices: mesh.positions.len(),
        ..Default::default()
    };
    let nv = mesh.positions.len() as u32;
    r.invalid_indices = mesh
        .triangles
        .iter()
        .flatten()
        .filter(|&&v| v >= nv)
        .count();
    r.non_finite_vertices = mesh.positions.iter().filter(|p| !p.is_finite()).count();
    if mesh.triangles.is_empty() {
        r.reasons.push("the mesh has no triangles".into());
    }
    if r.invalid_indices > 0 {
        r.reasons.push(format!(
            "{} triangle corners index past the {} vertices",
            r.invalid_indices, nv
        ));
    }
    if r.non_finite_vertices > 0 {
        let v = mesh
            .positions
            .iter()
            .position(|p| !p.is_finite())
            .unwrap_or(0);
        r.reasons.push(format!(
            "{} vertices with non-finite coordinates (first: vertex {v})",
            r.non_finite_vertices
        ));
    }
    if !r.reasons.is_empty() {
        return r;
    }

    // Topology (linear, mostly sequential) overlaps the BVH build (parallel); then the
    // self-intersection scan; then the verdict. The Morton-order BVH: a third of PLOC's build
    // CPU, and the self-join on it costs the same (examples/bench_check.rs); over the proper
    // triangles only, which the scan tests (`pair_scan_bvh`: degenerate ones are counted above).
    let want_bvh = params.self_intersections;
    let ((edges, topo), bvh) = rayon::join(
        || {
            let edges = EdgeTable::build(mesh);
            let topo = analyze_with(mesh, &edges);
            (edges, topo)
        },
        || want_bvh.then(|| pair_scan_bvh(mesh)),
    );
    if let Some(e) = implausible_extent(mesh) {
        r.implausible_extent = true;
        r.reasons.push(e.to_string());
    }
    if let Some(e) = tiny_extent(mesh) {
        r.implausible_extent = true;
        r.reasons.push(e.to_string());
    }
    let volume = mesh.signed_volume_bounded();
    r.volume = volume.volume;
    // Zero within rounding is not positive: two equal shells, one inside-out, sum to ~1e-12.
    r.outward = r.volume > volume.zero_band();
    fill_from_topology(&mut r, &topo, mesh, volume.zero_band());
    if topo.watertight && topo.consistently_oriented && topo.components > 1 {
        for reason in inside_out_shells(mesh, &topo) {
            r.outward = false;
            r.reasons.push(reason);
        }
    }
    if let Some(bvh) = bvh {
        let s = self_intersection_summary(mesh, &bvh, &edges, MAX_COUNTED_PAIRS);
        r.self_intersecting_pairs = Some(s.pairs);
        r.self_intersecting_pairs_capped = s.capped;
        r.self_intersecting_triangles = s.triangles;
        r.first_self_intersection = s.first;
        if s.pairs > 0 {
            let count = match s.triangles {
                Some(t) => format!(
                    "{} self-intersecting triangle pairs ({t} triangles",
                    s.pairs
                ),
                None => format!(
                    "at least {} self-intersecting triangle pairs (counting stopped there",
                    s.pairs
                ),
            };
            let first = s
                .first
                .map(|[i, j]| {
                    let c = mesh.corners(i as usize);
                    format!(
                        "; first: triangles {i} and {j} near {}",
                        fmt_coords((c[0] + c[1] + c[2]) / 3.0)
                    )
                })
                .unwrap_or_default();
            r.reasons.push(format!("{count}{first})"));
        }
    }
    r.print_ready = r.reasons.is_empty();
    r
}

/// One message per shell that faces inwards though no other shell contains it, or though it
/// lies inside a cavity (an even number of shells contain it): a body with its normals inside
/// out. A shell facing outwards inside another solid (overlapping bodies) is not flagged.
/// Shells are the components of `topo` (the same labels), with their signed volumes from it;
/// only the ones it details (the first `MAX_COMPONENT_DETAILS`) are judged.
fn inside_out_shells(mesh: &Mesh, topo: &Topology) -> Vec<String> {
    let comps = crate::adjacency::components(mesh);
    let n = comps.count.min(topo.component_info.len());
    let mut triangles: Vec<Vec<u32>> = vec![Vec::new(); n];
    for (t, &l) in comps.triangle_label.iter().enumerate() {
        if (l as usize) < n {
            triangles[l as usize].push(t as u32);
        }
    }
    let corners = |t: u32| mesh.corners_f64(t as usize);
    let probes: Vec<ShellProbe> = triangles
        .iter()
        .map(|ts| {
            let (mut min, mut max) = (DVec3::INFINITY, DVec3::NEG_INFINITY);
            for p in ts.iter().flat_map(|&t| corners(t)) {
                (min, max) = (min.min(p), max.max(p));
            }
            ShellProbe {
                min,
                max,
                probe: corners(ts[0])[0],
            }
        })
        .collect();
    let depths = nesting_depths(&probes, |j, p| {
        winding_number(p, triangles[j].iter().map(|&t| corners(t)))
    });
    let mut out = Vec::new();
    for (i, (ts, depth)) in triangles.iter().zip(depths).enumerate() {
        let volume = topo.component_info[i].signed_volume;
        if volume < 0.0 && depth % 2 == 0 {
            let where_ = if depth == 0 {
                "and no other shell contains it".to_string()
            } else {
                format!("inside a cavity ({depth} shells contain it)")
            };
            out.push(format!(
                "shell {} of {n} ({} triangles, near {}) is inside-out: signed volume {volume:.6} mm³ {where_}",
                i + 1,
                ts.len(),
                fmt_coords(probes[i].probe.as_vec3())
            ));
        }
    }
    out
}

fn at_vertex(mesh: &Mesh, v: u32) -> String {
    format!("vertex {v} {}", fmt_coords(mesh.positions[v as usize]))
}

fn fill_from_topology(r: &mut CheckReport, t: &Topology, mesh: &Mesh, zero_band: f64) {
    r.watertight = t.watertight;
    r.edge_manifold = t.edge_manifold;
    r.vertex_manifold = t.vertex_manifold;
    r.consistently_oriented = t.consistently_oriented;
    r.negative_volume_components = t
        .component_info
        .iter()
        .filter(|c| c.signed_volume < 0.0)
        .count();
    r.open_edges = t.open_edges;
    r.non_manifold_edges = t.non_manifold_edges;
    r.non_manifold_vertices = t.non_manifold_vertices;
    r.inconsistent_edges = t.inconsistent_edges;
    r.degenerate = t.degenerate_triangles;
    r.duplicate = t.duplicate_triangles;
    r.components = t.components;
    let edge_at = |e: Option<[u32; 2]>| e.map(|[a, _]| at_vertex(mesh, a)).unwrap_or_default();
    if t.open_edges > 0 {
        r.reasons.push(format!(
            "{} open edges (first at {})",
            t.open_edges,
            edge_at(t.first.open_edge)
        ));
    }
    if t.non_manifold_edges > 0 {
        r.reasons.push(format!(
            "{} non-manifold edges used by more than two triangles (first at {})",
            t.non_manifold_edges,
            edge_at(t.first.non_manifold_edge)
        ));
    }
    if t.non_manifold_vertices > 0 {
        let v = t
            .first
            .non_manifold_vertex
            .map(|v| at_vertex(mesh, v))
            .unwrap_or_default();
        r.reasons.push(format!(
            "{} non-manifold vertices (first: {v})",
            t.non_manifold_vertices
        ));
    }
    if t.inconsistent_edges > 0 {
        r.reasons.push(format!(
            "{} edges with inconsistent winding, some triangles are flipped (first at {})",
            t.inconsistent_edges,
            edge_at(t.first.inconsistent_edge)
        ));
    }
    if !r.outward {
        // Six decimals as always; a 1e32 volume (corrupt coordinates) and one that six decimals
        // show as -0.000000 (a collapsed part, audit21 F6) in scientific notation.
        let v = if (1e-3..1e9).contains(&r.volume.abs()) {
            format!("{:.6}", r.volume)
        } else {
            format!("{:.3e}", r.volume)
        };
        r.reasons.push(if r.volume < -zero_band {
            format!("signed volume {v} mm³ is not positive: the mesh is inside-out")
        } else {
            format!(
                "signed volume {v} mm³ is zero within rounding (|volume| ≤ {zero_band:.1e} \
                 mm³): the mesh encloses nothing, or shells of opposite orientation cancel"
            )
        });
    }
    if t.degenerate_triangles > 0 {
        let f = t.first.degenerate_triangle.unwrap_or(0);
        let at = |f: u32| at_vertex(mesh, mesh.triangles[f as usize][0]);
        let mut reason = format!(
            "{} degenerate triangles ({} with a repeated vertex, {} with zero area; first: triangle {f} at {}",
            t.degenerate_triangles,
            t.repeated_vertex_triangles,
            t.zero_area_triangles,
            at(f)
        );
        // A near-zero area is named with its figures: the triangle is not flat to the eye, the
        // rule (validate.py's and repair's) is what makes it degenerate.
        match t.first.zero_area_triangle {
            Some((g, a)) if g == f => reason += &format!(", area {a:.2e} mm²"),
            Some((g, a)) => {
                reason += &format!(
                    "; first of zero area: triangle {g} at {}, area {a:.2e} mm²",
                    at(g)
                )
            }
            None => {}
        }
        if t.zero_area_triangles > 0 {
            reason += &format!(
                "; an area of at most {:.2e} mm² (1e-12 of the bounding-box diagonal squared) counts as zero",
                t.degenerate_area_threshold
            );
        }
        reason.push(')');
        r.reasons.push(reason);
    }
    if t.duplicate_triangles > 0 {
        let f = t.first.duplicate_triangle.unwrap_or(0);
        r.reasons.push(format!(
            "{} duplicate triangles (first: triangle {f} at {})",
            t.duplicate_triangles,
            at_vertex(mesh, mesh.triangles[f as usize][0])
        ));
    }
}

//! What the repair stage changed, and why it refuses.

use glam::Vec3;
use serde::Serialize;
use solidtex_mesh::params::InvalidParam;

/// Exactly what [`repair`](crate::repair) changed. Vertex and triangle counts are of the mesh as
/// given and as returned.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct RepairReport {
    /// Triangles of the input.
    pub triangles_in: usize,
    /// Triangles of the output.
    pub triangles_out: usize,
    /// Vertices of the input (including unreferenced ones).
    pub vertices_in: usize,
    /// Vertices of the output (all referenced).
    pub vertices_out: usize,
    /// Vertices merged into an earlier vertex with bit-identical coordinates.
    pub vertices_welded: usize,
    /// Vertices on open edges merged into a near one by the boundary weld (pass 3b,
    /// `weld_boundary_tolerance`): copies a float step or so apart that left slits.
    pub boundary_vertices_welded: usize,
    /// Largest distance between two vertices the boundary weld merged (mm; the largest vertex
    /// move it made).
    pub max_boundary_weld_distance: f32,
    /// Degenerate triangles of the input (after the weld) that are gone from the output: those
    /// repeating a vertex plus the zero-area ones.
    pub degenerate_removed: usize,
    /// Of those, triangles that repeated a vertex (deleted: they cover nothing).
    pub repeated_vertex_triangles: usize,
    /// Of those, zero-area triangles with three distinct vertices.
    pub zero_area_triangles: usize,
    /// Edges collapsed to remove needles and tiny triangles.
    pub edges_collapsed: usize,
    /// Triangles those collapses deleted: the two on each collapsed edge (one on a boundary
    /// edge), the degenerate triangle and its neighbour. With them the counts add up:
    /// `triangles_out = triangles_in − repeated_vertex_triangles − duplicates_removed −
    /// triangles_removed_by_collapses + Σ holes_filled[].triangles +
    /// self_intersections_removed.(triangles_added − triangles_removed)`. Zero-area triangles
    /// removed by a flip leave the count as it is (the flip re-splits two triangles into two).
    pub triangles_removed_by_collapses: usize,
    /// Largest distance a vertex moved in a collapse (mm).
    pub max_collapse_length: f32,
    /// Edges flipped to remove caps.
    pub edges_flipped: usize,
    /// Duplicate triangles removed.
    pub duplicates_removed: usize,
    /// Vertex sets with as many copies one way round as the other (a facet and its reversed
    /// copy) of which one copy was kept because the surface around needs it to close; the
    /// orientation pass turns it like its neighbours. The other copies count in
    /// `duplicates_removed`.
    pub opposite_duplicates_kept: usize,
    /// Connected shells of the output.
    pub shells: usize,
    /// Triangles reversed to make each shell's orientation consistent.
    pub flipped_faces: usize,
    /// Shells reversed as a whole to face outwards.
    pub shells_reoriented: usize,
    /// The holes that were filled, in the order found.
    pub holes_filled: Vec<FilledHole>,
    /// Vertices dropped because no triangle uses them any more (includes those merged by the
    /// weld and removed by collapses, and any unreferenced in the input).
    pub unreferenced_vertices_removed: usize,
    /// Signed volume of the input (mm³, meaningful if it was closed and consistent).
    pub volume_in: f64,
    /// Signed volume of the output (mm³).
    pub volume_out: f64,
    /// Intersecting triangle pairs found in the output (`None` when not checked).
    pub self_intersecting_pairs: Option<usize>,
    /// The count stopped at `solidtex_mesh::check::MAX_COUNTED_PAIRS`: `self_intersecting_pairs`
    /// is a lower bound and the pairs were neither stored nor removed. In the JSON only when
    /// `true`.
    #[serde(skip_serializing_if = "std::ops::Not::not")]
    pub self_intersecting_pairs_capped: bool,
    /// What `remove_self_intersections` changed (`None`, and absent from the JSON, when the
    /// input had no intersecting pairs or the option is off).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub self_intersections_removed: Option<SelfIntersectionRemoval>,
    /// Why the input's intersecting pairs were left in place with `remove_self_intersections`
    /// on but `refuse_self_intersections` off (the refusal message); `None` (absent from the
    /// JSON) otherwise.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub self_intersections_kept_because: Option<String>,
    /// Changes a user should know about even though the output is valid (e.g. a nested
    /// outward shell turned into a cavity).
    pub warnings: Vec<String>,
}

/// The removal of the input's own self-intersections: what was deleted and re-filled, and how far
/// the surface moved.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SelfIntersectionRemoval {
    /// Intersecting triangle pairs before the removal.
    pub pairs_in: usize,
    /// Folds of flat faces removed with them: triangle pairs on an edge, in one plane up to the
    /// coordinates' `f32` rounding, one turned over onto the other (a zero-thickness overlap the
    /// exact test may or may not count, depending on the rounding: audit21 F14/F15). Left out
    /// when 0.
    #[serde(skip_serializing_if = "is_zero")]
    pub folds_in: usize,
    /// Rounds run: round `k` deleted the triangles still intersecting plus `k` vertex rings.
    pub rounds: usize,
    /// Triangles of the surface before the removal that were deleted (a patch may re-create a
    /// few of them; they count here and in `triangles_added`).
    pub triangles_removed: usize,
    /// Triangles of the output made by the removal (the patches, and neighbours the degenerate
    /// pass edited).
    pub triangles_added: usize,
    /// Holes cut and filled, over all rounds.
    pub holes_filled: usize,
    /// Two-sided Hausdorff distance between the surface before and after (mm), sampled on the
    /// changed triangles at most `sample_spacing` apart.
    pub max_deviation: f32,
    /// Where `max_deviation` is reached (a sample point, mm).
    pub deviation_at: [f32; 3],
    /// Spacing of the deviation samples (mm): half of `max_self_intersection_deviation`.
    pub sample_spacing: f32,
}

fn is_zero(n: &usize) -> bool {
    *n == 0
}

/// One filled hole.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FilledHole {
    /// Boundary edges of the hole.
    pub edges: usize,
    /// Greatest distance between two boundary vertices (mm).
    pub diameter: f32,
    /// Mean boundary edge length (mm): the target edge length of the patch.
    pub mean_edge: f32,
    /// Triangles of the patch.
    pub triangles: usize,
    /// Vertices inserted inside the patch.
    pub vertices_added: usize,
    /// How it was triangulated: `"cdt"` (constrained Delaunay on the best-fit plane) or
    /// `"min_area"` (minimum-area triangulation of the 3D loop, when the projection overlaps).
    pub method: &'static str,
    /// One boundary vertex's position, to find the hole.
    pub at: [f32; 3],
}

/// Why the mesh cannot be repaired safely. Vertex indices are those of the input mesh.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum RepairError {
    /// A parameter is out of range.
    #[error("invalid repair parameter {0}")]
    InvalidParams(#[from] InvalidParam),
    /// A triangle refers to a vertex that does not exist.
    #[error(
        "triangle {triangle} refers to vertex {index}, but the mesh has {vertex_count} vertices"
    )]
    IndexOutOfRange {
        triangle: usize,
        index: u32,
        vertex_count: usize,
    },
    /// Every triangle of the input is degenerate (a repeated vertex or zero area): nothing of a
    /// part is left to repair (audit25 F7: such a file went through `repair` and was refused
    /// only by the check, with exit 1 where other unusable inputs get exit 2).
    #[error(
        "all {triangles} triangles of the input are degenerate (repeated vertices or zero area): \
         no surface is left to repair; the file is damaged or not a mesh of a part"
    )]
    NothingLeft { triangles: usize },
    /// A vertex coordinate is NaN or infinite.
    #[error("vertex {vertex} has a non-finite position {position}")]
    NonFinite { vertex: u32, position: Vec3 },
    /// The mesh is larger than any part (a corrupt coordinate or the wrong units): its
    /// bounding box would also make the degeneracy tolerance blame sane triangles.
    #[error("{0}")]
    ImplausibleExtent(solidtex_mesh::extent::ImplausibleExtent),
    /// More than two triangles share an edge: splitting it would leave coincident vertices
    /// that any checker welds back, so it is refused.
    #[error(
        "non-manifold edge between vertices {a} at {pa} and {b} at {pb}: used by {faces} triangles \
         (repair cannot split it into separate surfaces)"
    )]
    NonManifoldEdge {
        a: u32,
        b: u32,
        pa: Vec3,
        pb: Vec3,
        faces: usize,
    },
    /// A vertex joins several separate fans of triangles (a bowtie). With open edges there,
    /// holes touch at it (or facets do not share their vertices exactly), and the hole filling
    /// could not close them (off, or beyond its limits); without, two bodies touch at a corner.
    #[error(
        "non-manifold vertex {vertex} at {position}: joins {fans} separate fans of triangles{}",
        bowtie_cause(*.open_edges)
    )]
    NonManifoldVertex {
        vertex: u32,
        position: Vec3,
        fans: usize,
        /// Open (boundary) edges that meet at the vertex.
        open_edges: usize,
    },
    /// A shell is non-orientable (a Möbius-like strip), found at this edge.
    #[error(
        "non-orientable shell: its orientation cannot be made consistent at the edge {a} at {pa} – {b} at {pb}"
    )]
    NonOrientable { a: u32, b: u32, pa: Vec3, pb: Vec3 },
    /// `orient` is off but a pass that needs consistent orientation found it inconsistent.
    #[error("inconsistent orientation at the edge {a} at {pa} – {b} at {pb} (enable `orient`)")]
    InconsistentOrientation { a: u32, b: u32, pa: Vec3, pb: Vec3 },
    /// A hole is larger than the limits.
    #[error(
        "hole too large to fill: {edges} boundary edges (limit `max_hole_edges` = {max_edges}), \
         diameter {diameter:.3} mm (limit `max_hole_diameter` = {max_diameter} mm), at vertex \
         {vertex} at {position}; {holes} hole(s) in all; raise the repair stage's limits to fill \
         it, or close the part in CAD"
    )]
    HoleTooLarge {
        edges: usize,
        diameter: f32,
        max_edges: u32,
        max_diameter: f32,
        vertex: u32,
        position: Vec3,
        holes: usize,
    },
    /// A boundary loop beyond the hole limits is a slit between unwelded near-duplicate
    /// vertices (rounded digits, merged meshes), not a missing surface.
    #[error(
        "crack of width {width:.2e} mm between near-duplicate vertices {a} at {pa} and {b} at \
         {pb}: a slit of {edges} boundary edges, {length:.3} mm long, not a hole to close in \
         CAD; the boundary weld (`weld_boundary_tolerance` = {ratio:e} of the bounding-box \
         diagonal, {tolerance:.2e} mm) {why}; {holes} boundary loop(s) in all; raise \
         `weld_boundary_tolerance`, or export the part with more digits"
    )]
    Crack {
        width: f32,
        a: u32,
        b: u32,
        pa: Vec3,
        pb: Vec3,
        edges: usize,
        length: f32,
        ratio: f64,
        tolerance: f64,
        why: &'static str,
        holes: usize,
    },
    /// A shell with a boundary lies wholly in one plane: a surface, not a solid. Filling its
    /// boundary would only back it with a reversed copy (no volume, every triangle touching its
    /// twin), so it is refused before the hole pass.
    #[error(
        "open flat sheet: a shell of {triangles} triangle(s) lies wholly in one plane and its \
         edge ({edges} boundary edges, at vertex {vertex} at {position}) is open, so it is a \
         surface, not a solid: filling it cannot enclose a volume; export the part as a closed \
         solid (a single facet or a surface body is not printable)"
    )]
    FlatSheet {
        triangles: usize,
        edges: usize,
        vertex: u32,
        position: Vec3,
    },
    /// A hole could not be triangulated without creating a non-manifold edge.
    #[error(
        "hole of {edges} boundary edges at vertex {vertex} at {position} cannot be filled: {reason}"
    )]
    HoleNotFillable {
        edges: usize,
        vertex: u32,
        position: Vec3,
        reason: &'static str,
    },
    /// The mesh still has boundary edges after filling (filling was off or refused).
    #[error(
        "open shell: boundary edge between vertices {a} at {pa} and {b} at {pb} ({open_edges} open edges in all)"
    )]
    OpenShell {
        a: u32,
        b: u32,
        pa: Vec3,
        pb: Vec3,
        open_edges: usize,
    },
    /// A degenerate triangle could be neither collapsed nor flipped away.
    #[error(
        "degenerate triangle with vertices {vertices:?} at {p0}, {p1}, {p2} (area {area:.3e} mm², \
         degenerate when at most `degenerate_area_ratio` × the bounding-box diagonal²) cannot \
         be removed without changing the shape or the topology ({remaining} degenerate \
         triangle(s) left)"
    )]
    DegenerateUnresolved {
        vertices: [u32; 3],
        /// Its area, mm² (0 for one that repeats a vertex).
        area: f64,
        p0: Vec3,
        p1: Vec3,
        p2: Vec3,
        remaining: usize,
    },
    /// Triangles of the (repaired) mesh intersect each other and `remove_self_intersections` is
    /// off. Repair does not move geometry otherwise, so these are the input's own intersections
    /// (or, rarely, a hole patch running into the surface).
    #[error(
        "self-intersecting surface: {pairs} intersecting triangle pair(s), e.g. the triangles with \
         vertices {first:?} and {second:?} near {position} (enable `remove_self_intersections` to \
         cut and re-fill them)"
    )]
    SelfIntersecting {
        pairs: usize,
        first: [u32; 3],
        second: [u32; 3],
        position: Vec3,
    },
    /// Removing the self-intersections would move the surface further than the limit.
    #[error(
        "removing the {pairs} self-intersecting triangle pair(s){} would change the shape by \
         {deviation:.4} mm near {position} after {rounds} round(s), more than \
         `max_self_intersection_deviation` = {limit} mm",
        fold_note(*.folds)
    )]
    SelfIntersectionFixTooLarge {
        pairs: usize,
        /// Folds of flat faces removed with the pairs (`SelfIntersectionRemoval::folds_in`).
        folds: usize,
        deviation: f32,
        limit: f32,
        position: Vec3,
        rounds: usize,
    },
    /// Separate shells intersect each other: overlapping solids need a union, which repair does
    /// not do; cutting and re-filling cannot separate them.
    #[error(
        "self-intersecting surface: {between_shells} of the {pairs} intersecting triangle pair(s) are \
         between different shells, e.g. near {position}: overlapping solids need a boolean union, \
         which repair does not do"
    )]
    SelfIntersectingShells {
        pairs: usize,
        between_shells: usize,
        position: Vec3,
    },
    /// So many triangle pairs intersect that the scan stopped counting: no bounded cut and
    /// re-fill can remove them, and storing them all would take memory quadratic in the input.
    #[error(
        "self-intersecting surface: at least {at_least} intersecting triangle pairs (counting \
         stopped there) in the {triangles_in}-triangle input after hole filling, e.g. the \
         triangles with vertices {first:?} and {second:?} near {position}{shells_hint}; far too \
         many to cut out and re-fill"
    )]
    TooManySelfIntersections {
        at_least: usize,
        triangles_in: usize,
        first: [u32; 3],
        second: [u32; 3],
        position: Vec3,
        /// Empty, or why no repair can help: the first pair joins two separate shells.
        shells_hint: &'static str,
    },
    /// The self-intersections could not be cut out and re-filled.
    #[error(
        "could not remove the {pairs} self-intersecting triangle pair(s){}: {reason} (round \
         {rounds}, {left} of them left, e.g. near {position})",
        fold_note(*.folds)
    )]
    SelfIntersectionUnresolved {
        pairs: usize,
        /// Folds of flat faces removed with the pairs (`SelfIntersectionRemoval::folds_in`).
        folds: usize,
        left: usize,
        rounds: usize,
        position: Vec3,
        reason: &'static str,
    },
}

/// The removal errors' mention of the flat folds it took with the pairs (none: nothing).
fn fold_note(folds: usize) -> String {
    if folds == 0 {
        String::new()
    } else {
        format!(" and {folds} folded flat face edge(s)")
    }
}

/// Why a vertex has several fans, from the open edges that meet there.
fn bowtie_cause(open_edges: usize) -> String {
    if open_edges == 0 {
        " (two bodies touching at a corner? move them apart or unite them in CAD)".to_owned()
    } else {
        format!(
            ", and {open_edges} open edges meet there: holes touching at this corner that the \
             hole filling could not close (is `fill_holes` off, or a hole beyond its limits?), \
             or facets that do not share their vertices exactly (cracks)"
        )
    }
}

//! The texture stage: setup → heights → weights → apply.

use rayon::prelude::*;
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};
use solidtex_mesh::params::{InvalidParam, Validate, check_range};
use solidtex_mesh::{Mesh, Progress, Vec3};
use solidtex_setup::{
    SetupParams, SetupReport, TriangleBlocks, displacement_directions_and_blocks, vertex_normals,
};

use crate::displace;
use crate::guard::{self, GuardParams, GuardReport};
use crate::masks::{self, MaskParams};
use crate::scale::{self, Refusal};
use crate::{HeightField, Pattern};

/// Default smoothing radius as a multiple of `max |d|`. The issue's measurement: 0.35 mm for
/// `max |d| = 0.25` mm (1.4×) makes the 20 mm cube print-ready.
pub const RADIUS_PER_MAX_HEIGHT: f64 = 2.0;

/// Displacement directions near sharp edges.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct DirectionSmoothing {
    /// Radius (mm) of the ball over which face normals are averaged near sharp edges; must
    /// exceed `max |d|` for convex edges not to fold. `0` turns smoothing off (plain vertex
    /// normals). Default `2 · max |d|` of the pattern.
    #[serde(default)]
    #[schemars(range(min = 0, max = 100))]
    pub radius: Option<f64>,
    /// Dihedral angle (degrees) from which an edge counts as sharp. Default 30.
    #[serde(default = "default_feature_angle")]
    #[schemars(range(min = 1, max = 179))]
    pub feature_angle_deg: f64,
}

fn default_feature_angle() -> f64 {
    30.0
}

impl Default for DirectionSmoothing {
    fn default() -> Self {
        DirectionSmoothing {
            radius: None,
            feature_angle_deg: default_feature_angle(),
        }
    }
}

/// Parameters of the texture stage.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct TextureParams {
    /// The pattern `f`. Required.
    pub pattern: Pattern,
    /// Where the texture applies. Default: everywhere except the bed face.
    #[serde(default)]
    pub mask: MaskParams,
    /// Direction field near sharp edges. Default: smoothing radius `2 · max |d|`.
    #[serde(default)]
    pub direction_smoothing: DirectionSmoothing,
    /// The print-ready guard (wall/gap caps, intersection attenuation). Default: on.
    #[serde(default)]
    pub guard: GuardParams,
    /// Texture even what the scale checks refuse (a pattern finer than a quarter of the mesh's
    /// edges, a
    /// relief over 10× the smallest feature or over half the part's middle size); the refusals
    /// become warnings. Default `false`.
    #[serde(default)]
    pub force: bool,
}

impl Validate for TextureParams {
    fn validate(&self) -> Result<(), InvalidParam> {
        self.pattern.validate().map_err(|e| e.within("pattern"))?;
        self.mask.validate().map_err(|e| e.within("mask"))?;
        self.guard.validate().map_err(|e| e.within("guard"))?;
        let s = &self.direction_smoothing;
        if let Some(r) = s.radius {
            check_range("direction_smoothing.radius", r, 0.0, 100.0, "mm")?;
        }
        check_range(
            "direction_smoothing.feature_angle_deg",
            s.feature_angle_deg,
            1.0,
            179.0,
            "degrees",
        )
    }
}

/// Errors of the texture stage.
#[derive(Debug, thiserror::Error)]
pub enum TextureError {
    /// A parameter is out of range.
    #[error("invalid texture parameter: {0}")]
    InvalidParam(#[from] InvalidParam),
    /// The scale checks refuse the pattern on this mesh (see [`crate::scale`]); `force`
    /// overrides.
    #[error("{0}")]
    Refused(#[from] Refusal),
    /// A vertex position is NaN or infinite.
    #[error("vertex {vertex} has a non-finite position")]
    NonFinite {
        /// Index of the first offending vertex.
        vertex: usize,
    },
    /// The guard left self-intersections the input did not have. Unreachable by design (its
    /// last resort is `m = 0`, the input itself); kept so that no code path can return such a
    /// mesh without an error.
    #[error(
        "the texture guard left {pairs} new self-intersecting triangle pairs after {rounds} rounds"
    )]
    Unresolved {
        /// New intersecting pairs left.
        pairs: usize,
        /// Resolution rounds run.
        rounds: u32,
    },
}

/// The three per-vertex arrays of `p' = p + m·f·n`, plus the bed clamp.
#[derive(Debug, Clone, PartialEq)]
pub struct Field {
    /// Unit displacement directions `n` (zero where undefined, or where `mask.gap_below`'s turn
    /// left too little of one: `masks::turn_away_from_gaps`). The guard relies on it: its
    /// certificate bounds how far a vertex moves by `|m·f|`.
    pub directions: Vec<Vec3>,
    /// Heights `f(p)` (mm).
    pub heights: Vec<f32>,
    /// Mask weights `m ∈ [0, 1]`; 0 means the vertex stays exactly where it is.
    pub weights: Vec<f32>,
    /// With the bed mask on: displaced vertices are clamped to `z ≥ bed_z`.
    pub bed_z: Option<f32>,
}

/// What the stage did.
#[derive(Debug, Clone, PartialEq, Serialize, JsonSchema)]
pub struct TextureReport {
    /// Pattern kind.
    pub pattern: String,
    /// Number of vertices.
    pub vertices: usize,
    /// Vertices whose position changed.
    pub displaced_vertices: usize,
    /// Vertices with weight 0 (left exactly unchanged).
    pub masked_vertices: usize,
    /// Vertices with a weight strictly between 0 and 1 (falloff).
    pub blended_vertices: usize,
    /// Vertices whose displaced z was clamped up to the bed plane.
    pub clamped_vertices: usize,
    /// Smallest applied displacement `m·f` (mm).
    pub min_displacement: f32,
    /// Largest applied displacement `m·f` (mm).
    pub max_displacement: f32,
    /// The pattern's bound of `|f|` (mm).
    pub max_abs_height: f32,
    /// The pattern's smallest feature (mm).
    pub smallest_feature: f32,
    /// Mean edge length of the input mesh (mm).
    pub mean_edge_length: f32,
    /// Edge length needed to resolve the pattern: a quarter of its smallest feature (mm).
    pub needed_edge_length: f32,
    /// Bed faces found (with the bed mask on).
    pub bed_faces: usize,
    /// The direction setup.
    pub setup: SetupReport,
    /// What the print-ready guard did (`enabled: false` and zeros when off).
    pub guard: GuardReport,
    /// Human-readable warnings (resolution too coarse, undefined normals, ...).
    pub warnings: Vec<String>,
}

/// Computes `n`, `f` and `m` for every vertex without moving anything.
pub fn displacement_field(
    mesh: &Mesh,
    params: &TextureParams,
    progress: &dyn Progress,
) -> Result<(Field, SetupReport), TextureError> {
    field_and_bed(mesh, params, progress).map(|(f, s, _)| (f, s))
}

/// [`displacement_field`] plus the number of bed faces found.
fn field_and_bed(
    mesh: &Mesh,
    params: &TextureParams,
    progress: &dyn Progress,
) -> Result<(Field, SetupReport, usize), TextureError> {
    check_input(mesh, params)?;
    let field = params.pattern.height_field();
    let (directions, setup, blocks) = directions(mesh, params, field.max_abs_height(), progress);
    progress.phase("evaluate texture", Some(mesh.positions.len() as u64));
    let heights = heights(mesh, field.as_ref());
    progress.advance(mesh.positions.len() as u64);
    progress.phase("masks", None);
    let normals = params.mask.facing.is_some().then(|| vertex_normals(mesh));
    let w = masks::weights(mesh, &params.mask, normals.as_deref(), &blocks);
    let mut directions = directions;
    if let Some(g) = &w.gaps {
        let radius = gap_radius(params, field.max_abs_height(), &setup);
        masks::turn_away_from_gaps(mesh, &mut directions, g, radius, &|v| heights[v]);
    }
    Ok((
        Field {
            directions,
            heights,
            weights: w.weights,
            bed_z: w.bed_z,
        },
        setup,
        w.bed_faces,
    ))
}

/// Before any work: valid parameters, finite positions, and the scale checks on the mesh's
/// (sampled) mean edge and box; their refusal is the error unless `force`, their warnings are
/// the report's first.
fn preflight(mesh: &Mesh, params: &TextureParams) -> Result<Vec<String>, TextureError> {
    check_input(mesh, params)?;
    let part = scale::Part::of_mesh(mesh);
    let verdict = scale::check(
        &params.pattern,
        scale::EdgeLength::Measured(scale::sampled_mean_edge(mesh)),
        part.as_ref(),
    );
    let warnings = verdict.resolve(params.force)?;
    Ok(warnings.iter().map(ToString::to_string).collect())
}

/// Valid parameters and finite positions.
fn check_input(mesh: &Mesh, params: &TextureParams) -> Result<(), TextureError> {
    params.validate()?;
    if let Some(vertex) = first_non_finite(&mesh.positions) {
        return Err(TextureError::NonFinite { vertex });
    }
    Ok(())
}

/// Index of the first non-finite position. A plain scan per chunk (the sum of the coordinates is
/// finite iff all are; no early exit inside a chunk), then the smallest chunk hit: `position_first`'s
/// per-item machinery cost several per cent of the unguarded stage.
fn first_non_finite(positions: &[Vec3]) -> Option<usize> {
    const CHUNK: usize = 1 << 14;
    positions
        .par_chunks(CHUNK)
        .enumerate()
        .filter_map(|(c, ps)| {
            // Any NaN or infinite coordinate makes `x + y + z` non-finite (`inf - inf` is NaN), so
            // this branch-free test never misses one; an overflowing sum of finite coordinates is
            // a false alarm the exact search below discards.
            let suspect = ps
                .iter()
                .fold(false, |bad, p| bad | !(p.x + p.y + p.z).is_finite());
            if !suspect {
                return None;
            }
            ps.iter()
                .position(|p| !p.is_finite())
                .map(|i| c * CHUNK + i)
        })
        .min()
}

/// Moves every vertex by `m·f·n` (computed in `f64`, rounded once). Vertices with `m = 0`, `f = 0`
/// or no direction keep their exact position; with `bed_z` set, displaced vertices are clamped to
/// `z ≥ bed_z`. Triangles are unchanged.
pub fn apply(mesh: &Mesh, field: &Field) -> Mesh {
    apply_counted(mesh, field).0
}

/// Vertex `v` moved by `m·f·n` (with the bed clamp), and whether it was clamped. The one place
/// the displacement formula lives, shared by [`apply`] and the guard's local re-apply.
pub(crate) fn displaced_position(mesh: &Mesh, field: &Field, v: usize) -> (Vec3, bool) {
    let (p, w, h, n) = (
        mesh.positions[v],
        field.weights[v],
        field.heights[v],
        field.directions[v],
    );
    displaced_point(p, w, h, n, field.bed_z)
}

/// [`displaced_position`] of a point `p` with weight `w`, height `h`, direction `n` and the
/// field's `bed_z` (for loops over slices of the field, without an index per array).
#[inline(always)]
pub(crate) fn displaced_point(
    p: Vec3,
    w: f32,
    h: f32,
    n: Vec3,
    bed_z: Option<f32>,
) -> (Vec3, bool) {
    let d = w as f64 * h as f64;
    if d == 0.0 || n == Vec3::ZERO {
        return (p, false);
    }
    let mut q = (p.as_dvec3() + n.as_dvec3() * d).as_vec3();
    let mut clamped = false;
    if let Some(z) = bed_z.filter(|&z| q.z < z) {
        q.z = z;
        clamped = true;
    }
    (q, clamped)
}

/// [`apply`] and the number of clamped vertices, in one pass writing the new positions in place.
fn apply_counted(mesh: &Mesh, field: &Field) -> (Mesh, usize) {
    const CHUNK: usize = 1 << 13;
    let mut positions = vec![Vec3::ZERO; mesh.positions.len()];
    let clamped = positions
        .par_chunks_mut(CHUNK)
        .enumerate()
        .map(|(c, out)| {
            let mut clamped = 0;
            for (i, o) in out.iter_mut().enumerate() {
                let (q, was_clamped) = displaced_position(mesh, field, c * CHUNK + i);
                *o = q;
                clamped += was_clamped as usize;
            }
            clamped
        })
        .sum();
    (Mesh::new(positions, mesh.triangles.clone()), clamped)
}

/// The texture stage: displaces `mesh` by `params.pattern` along smoothed normals, masked.
pub fn texture(
    mesh: &Mesh,
    params: &TextureParams,
    progress: &dyn Progress,
) -> Result<(Mesh, TextureReport), TextureError> {
    if !params.guard.enabled {
        let (positions, report) = texture_unguarded(mesh, params, progress)?;
        return Ok((Mesh::new(positions, mesh.triangles.clone()), report));
    }
    let mut early = preflight(mesh, params)?;
    let (mut field, setup, bed_faces) = field_and_bed(mesh, params, progress)?;
    let bed_z = field.bed_z;
    // The mask's weights, before the guard lowers any: the faces the user asked to texture.
    early.extend(scale::faces::low_relief_faces(
        mesh,
        &params.pattern,
        &|v| field.weights[v],
        Some(&field.heights),
    ));
    let max_abs = params.pattern.height_field().max_abs_height();
    let (out, guard, counted) = guard::guard_counted(
        mesh,
        &mut field,
        &params.guard,
        max_abs,
        setup.mean_edge_length,
        progress,
    );
    if guard.intersecting_pairs_after > 0 {
        return Err(TextureError::Unresolved {
            pairs: guard.intersecting_pairs_after,
            rounds: guard.rounds,
        });
    }
    let counts = Counts {
        setup,
        clamped_vertices: counted.clamped,
        bed_faces,
        bed_z,
        guard,
        tally: counted.tally.unwrap_or_else(|| tally(mesh, &out, &field)),
        early,
    };
    let report = report(mesh, params, counts);
    Ok((out, report))
}

/// [`texture`] for a caller that owns `mesh` and no longer needs it: the output keeps the input's
/// triangle list instead of copying it (48 MB at 2 M vertices) and, with the guard off, the input
/// positions are freed once displaced. Same output, bit for bit; on error the mesh is dropped.
pub fn texture_owned(
    mesh: Mesh,
    params: &TextureParams,
    progress: &dyn Progress,
) -> Result<(Mesh, TextureReport), TextureError> {
    if params.guard.enabled {
        return texture(&mesh, params, progress);
    }
    let (positions, report) = texture_unguarded(&mesh, params, progress)?;
    Ok((Mesh::new(positions, mesh.triangles), report))
}

/// The stage without the guard: directions, masks, then one fused pass for `f`, the displaced
/// positions and the tally (no height or weight arrays). Bit-identical to
/// [`displacement_field`] followed by [`apply`]. Returns the new positions; the triangles are
/// the input's (copied or moved by the caller).
fn texture_unguarded(
    mesh: &Mesh,
    params: &TextureParams,
    progress: &dyn Progress,
) -> Result<(Vec<Vec3>, TextureReport), TextureError> {
    let early = preflight(mesh, params)?;
    let field = params.pattern.height_field();
    let (dirs, setup, blocks) = directions(mesh, params, field.max_abs_height(), progress);
    progress.phase("masks", None);
    let normals = params.mask.facing.is_some().then(|| vertex_normals(mesh));
    let mut marks = masks::marks(mesh, &params.mask, normals.as_deref(), &blocks);
    drop(normals);
    let mut dirs = dirs;
    if let Some(g) = marks.gaps.take() {
        let radius = gap_radius(params, field.max_abs_height(), &setup);
        // `f` where a direction may turn (near the walls only; the fused pass computes it
        // again with the rest).
        masks::turn_away_from_gaps(mesh, &mut dirs, &g, radius, &|v| {
            field.height(mesh.positions[v])
        });
    }
    let mut early = early;
    early.extend(scale::faces::low_relief_faces(
        mesh,
        &params.pattern,
        &|v| marks.weight(v),
        None,
    ));
    progress.phase("displace", Some(mesh.positions.len() as u64));
    // `dirs` is handed over: its buffer becomes the output positions (no 24 MB first touch).
    let d = displace::displace(&mesh.positions, dirs, field.as_ref(), &marks);
    progress.advance(mesh.positions.len() as u64);
    let counts = Counts {
        setup,
        clamped_vertices: d.clamped,
        bed_faces: marks.bed_faces,
        bed_z: marks.bed_z,
        guard: GuardReport::default(),
        tally: d.tally,
        early,
    };
    let report = report(mesh, params, counts);
    Ok((d.positions, report))
}

/// The part's box for a message: `[x, y, z] to [x, y, z] mm` (`+ 0.0` prints a negative zero
/// as 0; audit25 F7: "[-0, -0, -0]").
fn part_box(mesh: &Mesh) -> String {
    let bb = mesh.bounding_box();
    let (lo, hi) = (bb.min + Vec3::ZERO, bb.max + Vec3::ZERO);
    format!(
        "[{}, {}, {}] to [{}, {}, {}] mm",
        lo.x, lo.y, lo.z, hi.x, hi.y, hi.z
    )
}

/// How far from a `gap_below` wall the directions may lean into the gap (mm): the direction
/// smoothing's radius, over which a sharp edge's normals are blended, plus four mean edge
/// lengths (the rim vertex and the first rows of the wall, whose rays may escape the gap, lie
/// between the smoothed band and the nearest masked wall vertex).
fn gap_radius(params: &TextureParams, max_abs: f32, setup: &SetupReport) -> f64 {
    smoothing_radius(params, max_abs) + 4.0 * setup.mean_edge_length as f64
}

/// The direction smoothing's radius (mm): the given one, or its default for the pattern's
/// largest height `max_abs`.
fn smoothing_radius(params: &TextureParams, max_abs: f32) -> f64 {
    params
        .direction_smoothing
        .radius
        .unwrap_or(RADIUS_PER_MAX_HEIGHT * max_abs as f64)
}

/// The displacement directions, and the triangle blocks the masks use.
fn directions(
    mesh: &Mesh,
    params: &TextureParams,
    max_abs: f32,
    progress: &dyn Progress,
) -> (Vec<Vec3>, SetupReport, TriangleBlocks) {
    let setup = SetupParams {
        smoothing_radius: Some(smoothing_radius(params, max_abs) as f32),
        feature_angle_deg: params.direction_smoothing.feature_angle_deg as f32,
    };
    displacement_directions_and_blocks(mesh, &setup, progress)
}

/// `f` at every vertex, in blocks through the pattern's batch method.
fn heights(mesh: &Mesh, field: &dyn HeightField) -> Vec<f32> {
    const BLOCK: usize = 4096;
    let mut out = vec![0.0; mesh.positions.len()];
    out.par_chunks_mut(BLOCK)
        .zip(mesh.positions.par_chunks(BLOCK))
        .for_each(|(o, ps)| field.heights(ps, o));
    out
}

/// Figures gathered by the passes, for the report.
struct Counts {
    setup: SetupReport,
    clamped_vertices: usize,
    bed_faces: usize,
    /// The bed z the mask pass found (with the bed mask on).
    bed_z: Option<f32>,
    guard: GuardReport,
    tally: Tally,
    /// The scale checks' warnings, made before the work.
    early: Vec<String>,
}

/// Per-vertex figures of the report, gathered in one pass.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Tally {
    pub displaced: usize,
    pub masked: usize,
    pub blended: usize,
    pub min_d: f32,
    pub max_d: f32,
}

impl Tally {
    pub const EMPTY: Tally = Tally {
        displaced: 0,
        masked: 0,
        blended: 0,
        min_d: f32::INFINITY,
        max_d: f32::NEG_INFINITY,
    };

    pub fn merge(self, o: Tally) -> Tally {
        Tally {
            displaced: self.displaced + o.displaced,
            masked: self.masked + o.masked,
            blended: self.blended + o.blended,
            min_d: self.min_d.min(o.min_d),
            max_d: self.max_d.max(o.max_d),
        }
    }
}

/// The report's per-vertex figures of `out` (`mesh` displaced by `field`), in one pass.
pub(crate) fn tally(mesh: &Mesh, out: &Mesh, field: &Field) -> Tally {
    (0..mesh.positions.len())
        .into_par_iter()
        .with_min_len(1 << 13)
        .fold(
            || Tally::EMPTY,
            |t, v| {
                let w = field.weights[v];
                let d = w * field.heights[v];
                Tally {
                    displaced: t.displaced + (mesh.positions[v] != out.positions[v]) as usize,
                    masked: t.masked + (w == 0.0) as usize,
                    blended: t.blended + (w > 0.0 && w < 1.0) as usize,
                    min_d: t.min_d.min(d),
                    max_d: t.max_d.max(d),
                }
            },
        )
        .reduce(|| Tally::EMPTY, Tally::merge)
}

/// What keeps more of the texture, for the causes the guard met. A smaller height does not
/// help where a wall is already thinner than `min_wall`: no inward relief fits there at all.
fn guard_advice(guard: &GuardReport) -> String {
    let mut advice = Vec::new();
    if guard.wall_limited_vertices > 0 {
        advice.push(format!(
            "inward relief stops guard.min_wall ({} mm) short of a wall's far side, so where the \
             part is thinner than that none fits: a raised pattern, or a smaller \
             guard.min_wall, keeps more there",
            // Three decimals: the f32 value itself prints as 0.80000001 or 0.030000001.
            scale::mm(guard.min_wall as f64)
        ));
    }
    if guard.gap_limited_vertices > 0 {
        // The gap rule keeps `min_gap` (0.1 × the relief by default), not what a process can
        // print open: a slot or clearance narrowed to it may fuse (audit15 C6).
        advice.push(format!(
            "gaps to a facing surface are kept at least guard.min_gap ({} mm) wide, which a \
             print may fuse: keep clearances plain with mask.gap_below (`texture --keep-holes \
             MM`), or raise guard.min_gap",
            scale::mm(guard.min_gap as f64)
        ));
    }
    let crowded = guard.gap_limited_vertices > 0
        || guard.intersecting_pairs_before > guard.input_intersecting_pairs
        || guard.folded_edges_before > 0;
    if crowded || advice.is_empty() {
        advice.push("a smaller height or a larger pattern keeps more where features meet".into());
    }
    advice.join("; ")
}

/// The warning for a mask whose fades reach every textured vertex: which fades, and how much of
/// the relief is left at most. `None` when no fade is on (the weights below 1 are then the
/// guard's, which has its own warning).
fn fade_everywhere_warning(
    params: &TextureParams,
    mesh: &Mesh,
    bed_faces: usize,
    tally: &Tally,
) -> Option<String> {
    let mask = &params.mask;
    let mut fades = Vec::new();
    if mask.falloff > 0.0 {
        fades.push(format!("`mask.falloff` {} mm", mask.falloff));
    }
    if mask.bed && bed_faces > 0 {
        let bed = mask.bed_falloff_on(mesh);
        if bed > 0.0 {
            fades.push(format!("`mask.bed_falloff` {bed:.3} mm"));
        }
    }
    if fades.is_empty() {
        return None;
    }
    let largest = tally.min_d.abs().max(tally.max_d.abs());
    Some(format!(
        "every one of the {} textured vertices lies within the fade ({}) of a masked vertex, so \
         the texture nowhere reaches its full height (largest displacement {largest:.3} mm of \
         the pattern's {:.3} mm); a shorter fade keeps the full relief",
        tally.blended,
        fades.join(", "),
        params.pattern.height_field().max_abs_height()
    ))
}

fn report(mesh: &Mesh, params: &TextureParams, counts: Counts) -> TextureReport {
    let Counts {
        setup,
        clamped_vertices,
        bed_faces,
        bed_z,
        guard,
        tally,
        early,
    } = counts;
    let hf = params.pattern.height_field();
    let (min_d, max_d) = (tally.min_d, tally.max_d);
    let smallest = hf.smallest_feature();
    let needed = 0.25 * smallest;
    let mut warnings = early;
    if guard.input_intersecting_pairs > 0 {
        warnings.push(format!(
            "the mesh this stage was given (in a pipeline, the previous stage's output) already \
             has at least {} self-intersecting triangle pairs, so the result is not print-ready \
             whatever the texture does (the texture added none); a `repair` stage right before \
             this one may remove them, or a remesh at another edge length avoid them",
            guard.input_intersecting_pairs
        ));
    }
    if guard.vertices_attenuated > 0 {
        // The texture the user asked for is not what they get there: say so, not only in the
        // report's numbers.
        warnings.push(format!(
            "the print-ready guard lowered the texture at {} of {} vertices (by up to {:.0} %; \
             {} capped by a thin wall, {} by a narrow gap, {} intersecting triangle pairs and \
             {} knife-edge folds resolved) so the part stays printable; {}",
            guard.vertices_attenuated,
            mesh.positions.len(),
            100.0 * guard.max_attenuation,
            guard.wall_limited_vertices,
            guard.gap_limited_vertices,
            // The input's own pairs are not resolved (no weight removes them): reported above.
            guard
                .intersecting_pairs_before
                .saturating_sub(guard.input_intersecting_pairs),
            guard.folded_edges_before,
            guard_advice(&guard)
        ));
    }
    if setup.zero_direction_vertices > 0 {
        warnings.push(format!(
            "{} vertices have no defined normal (isolated or only zero-area triangles) and were not moved",
            setup.zero_direction_vertices
        ));
    }
    let empty = params.mask.empty_regions(mesh);
    if !empty.is_empty() && !mesh.positions.is_empty() {
        let one = empty.len() == 1;
        warnings.push(format!(
            "the mask's {} contain{} no vertex of the part, so {} nothing flat: the part spans \
             {}; do the regions lie on it?",
            empty
                .iter()
                .map(|r| format!("`{r}`"))
                .collect::<Vec<_>>()
                .join(" and "),
            if one { "s" } else { "" },
            if one { "it keeps" } else { "they keep" },
            part_box(mesh)
        ));
    }
    if tally.masked == mesh.positions.len() && !mesh.positions.is_empty() {
        // A mask in the wrong coordinates (a CAD part far from the origin) or an inverted one
        // that selects nothing: the output is the input, print-ready and plain (audit15 C7).
        warnings.push(format!(
            "the mask keeps all {} vertices flat, so nothing was textured: the part spans {}; \
             do the mask's regions lie on it?",
            mesh.positions.len(),
            part_box(mesh)
        ));
    } else if tally.masked + tally.blended == mesh.positions.len() && tally.blended > 0 {
        // A fade longer than the part (audit20 nit): every textured vertex is below full weight,
        // so the relief is lower everywhere than the pattern says, which no count above shows.
        warnings.extend(fade_everywhere_warning(params, mesh, bed_faces, &tally));
    }
    // One warning for a bed that keeps little or nothing flat, in the coverage check's words
    // (areas and what to do), on the mesh the mask saw (audit17 E12, audit18 F5: the stage and
    // its pipeline wrapper each said "no bed face"). The short form remains only for a mesh
    // with no downward-facing area at all, where there is no footprint to compare with.
    let bed = masks::bed_coverage_at(mesh, &params.mask, bed_z);
    if let Some(w) = bed.and_then(|b| b.warning(params.mask.bed_tolerance)) {
        warnings.push(w);
    } else if params.mask.bed && bed_faces == 0 && !mesh.triangles.is_empty() {
        warnings
            .push("bed mask on, but no down-facing face at the lowest z: nothing kept flat".into());
    }
    TextureReport {
        pattern: params.pattern.kind().into(),
        vertices: mesh.positions.len(),
        displaced_vertices: tally.displaced,
        masked_vertices: tally.masked,
        blended_vertices: tally.blended,
        clamped_vertices,
        // `+ 0.0` turns `-0.0` into `+0.0`: which zero `f32::min/max` keep is unspecified.
        min_displacement: if min_d.is_finite() { min_d + 0.0 } else { 0.0 },
        max_displacement: if max_d.is_finite() { max_d + 0.0 } else { 0.0 },
        max_abs_height: hf.max_abs_height(),
        smallest_feature: smallest,
        mean_edge_length: setup.mean_edge_length,
        needed_edge_length: needed,
        bed_faces,
        setup,
        guard,
        warnings,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The chunked scan finds the first non-finite position across chunks, and finite
    /// coordinates whose sum overflows (the scan's false alarm) are not reported.
    #[test]
    fn first_non_finite_finds_the_first_and_ignores_overflowing_sums() {
        let n = 3 * (1 << 14) + 5;
        let mut ps = vec![Vec3::splat(1.0); n];
        assert_eq!(first_non_finite(&ps), None);
        ps[7] = Vec3::splat(f32::MAX);
        assert_eq!(first_non_finite(&ps), None);
        ps[(1 << 14) + 3] = Vec3::new(1.0, f32::NEG_INFINITY, 1.0);
        ps[2 * (1 << 14) + 1].z = f32::NAN;
        assert_eq!(first_non_finite(&ps), Some((1 << 14) + 3));
        ps[(1 << 14) + 2] = Vec3::new(f32::INFINITY, f32::NEG_INFINITY, 0.0);
        assert_eq!(first_non_finite(&ps), Some((1 << 14) + 2));
    }

    /// A bed fade longer than the part fades every textured vertex: the report says so, with the
    /// fade's length; a fade shorter than the part leaves full-height relief and no warning.
    #[test]
    fn a_fade_over_the_whole_part_is_warned_about() {
        let cube = solidtex_mesh::primitives::box_mesh(Vec3::ZERO, Vec3::splat(6.0), 24);
        let run = |bed_falloff: f64| {
            let p: TextureParams = serde_json::from_value(serde_json::json!({
                "pattern": {"kind": "dots", "diameter": 1.0, "height": 0.2, "spacing": 1.5},
                "mask": {"bed_falloff": bed_falloff},
                "guard": {"enabled": false}
            }))
            .unwrap();
            texture(&cube, &p, &solidtex_mesh::NoProgress).unwrap().1
        };
        let faded = run(100.0);
        let w = faded
            .warnings
            .iter()
            .find(|w| w.contains("nowhere reaches its full height"))
            .unwrap_or_else(|| panic!("no fade warning: {:?}", faded.warnings));
        assert!(w.contains("`mask.bed_falloff` 100.000 mm"), "{w}");
        assert_eq!(
            faded.masked_vertices + faded.blended_vertices,
            faded.vertices
        );
        let short = run(1.0);
        assert!(short.blended_vertices > 0);
        assert!(
            !short.warnings.iter().any(|w| w.contains("full height")),
            "{:?}",
            short.warnings
        );
    }

    /// A plate thinner than `min_wall` under an inward pattern: the guard caps it by the wall,
    /// and the advice names `guard.min_wall`, not a smaller height (which cannot help there).
    #[test]
    fn a_part_thinner_than_min_wall_gets_advice_that_can_help() {
        let plate = solidtex_mesh::primitives::box_mesh(Vec3::ZERO, Vec3::new(12.0, 12.0, 0.6), 60);
        let p: TextureParams = serde_json::from_str(
            r#"{"pattern": {"kind": "cells", "cell_size": 3.0, "depth": 0.3, "seed": 5}}"#,
        )
        .unwrap();
        let (_, rep) = texture(&plate, &p, &solidtex_mesh::NoProgress).unwrap();
        assert!(rep.guard.wall_limited_vertices > 0, "{:?}", rep.guard);
        let w = rep
            .warnings
            .iter()
            .find(|w| w.contains("lowered the texture"))
            .expect("an attenuation warning");
        assert!(
            w.contains("guard.min_wall (0.800 mm) short of a wall's far side"),
            "{w}"
        );

        // Only crowding (no wall cap): the height advice alone. The default gap, 0.1 x a
        // 0.3 mm height in f32, is named as the length it is (audit19 F7: "0.030000001 mm").
        let crowded = GuardReport {
            gap_limited_vertices: 3,
            min_gap: 0.1f32 * 0.3f32,
            ..GuardReport::default()
        };
        let advice = guard_advice(&crowded);
        assert!(
            advice.contains("kept at least guard.min_gap (0.030 mm) wide"),
            "{advice}"
        );
        assert!(advice.contains("--keep-holes"), "{advice}");
        assert!(advice.contains("a smaller height"), "{advice}");
        assert!(!advice.contains("min_wall"), "{advice}");
        // Folds only: the height advice alone.
        let folds = GuardReport {
            folded_edges_before: 2,
            ..GuardReport::default()
        };
        assert!(guard_advice(&folds).starts_with("a smaller height"));
    }

    /// A mask box away from the part, inverted (texture only inside it): nothing is textured,
    /// and the report says so with the part's box; a box on the part gives no such warning.
    #[test]
    fn a_mask_that_leaves_nothing_to_texture_is_named() {
        let cube = solidtex_mesh::primitives::box_mesh(Vec3::ZERO, Vec3::splat(10.0), 40);
        let p = |lo: f32| -> TextureParams {
            serde_json::from_str(&format!(
                r#"{{"pattern": {{"kind": "dots", "diameter": 2, "height": 0.4, "spacing": 2.5}},
                "mask": {{"box": {{"min": [{lo}, {lo}, {lo}], "max": [200, 200, 200]}}, "invert": true}}}}"#
            ))
            .unwrap()
        };
        let (out, rep) = texture(&cube, &p(100.0), &solidtex_mesh::NoProgress).unwrap();
        assert_eq!(rep.displaced_vertices, 0);
        assert_eq!(out.positions, cube.positions);
        let w = rep.warnings.iter().find(|w| w.contains("mask keeps all"));
        assert!(
            w.is_some_and(|w| w.contains("[0, 0, 0] to [10, 10, 10] mm")),
            "{:?}",
            rep.warnings
        );
        let (_, rep) = texture(&cube, &p(5.0), &solidtex_mesh::NoProgress).unwrap();
        assert!(rep.displaced_vertices > 0);
        assert!(!rep.warnings.iter().any(|w| w.contains("mask keeps all")));
    }

    /// The scale checks run first: a pattern finer than the mesh's edges is refused with the
    /// guard on or off, and `force` turns the refusal into the report's first warning.
    #[test]
    fn a_pattern_finer_than_the_edges_is_refused_unless_forced() {
        // 20 mm cube at 10 mm edges (mean 11.4 mm), dots with 1 mm features.
        let cube = solidtex_mesh::primitives::box_mesh(Vec3::ZERO, Vec3::splat(20.0), 2);
        let p = |extra: &str| -> TextureParams {
            serde_json::from_str(&format!(
                r#"{{"pattern": {{"kind": "dots", "diameter": 4, "height": 0.5, "spacing": 5}}{extra}}}"#
            ))
            .unwrap()
        };
        for guard in ["", r#", "guard": {"enabled": false}"#] {
            let e = texture(&cube, &p(guard), &solidtex_mesh::NoProgress).unwrap_err();
            assert!(
                matches!(e, TextureError::Refused(Refusal::UnderSampled { .. })),
                "{e}"
            );
            let owned = texture_owned(cube.clone(), &p(guard), &solidtex_mesh::NoProgress);
            assert!(matches!(owned, Err(TextureError::Refused(_))));
            let forced = format!(r#"{guard}, "force": true"#);
            let (_, r) = texture(&cube, &p(&forced), &solidtex_mesh::NoProgress).unwrap();
            assert!(
                r.warnings[0].starts_with("textured anyway (`force`): the mesh cannot carry"),
                "{:?}",
                r.warnings
            );
        }
        // Fine enough (0.5 mm edges for 1 mm features): a warning, no refusal.
        let fine = solidtex_mesh::primitives::box_mesh(Vec3::ZERO, Vec3::splat(20.0), 40);
        let (_, r) = texture(&fine, &p(""), &solidtex_mesh::NoProgress).unwrap();
        assert!(
            r.warnings[0].starts_with("mesh too coarse"),
            "{:?}",
            r.warnings
        );
    }

    /// The flat faces between lattice layers are named in the report, guard on or off (the two
    /// passes take `f` and the mask from different places): on the 20 mm cube the world frame's
    /// dots (layers 4.33 mm apart) give the z = 20 and y = 20 faces a third of the height; the
    /// bed face and the faces on layers are not named.
    #[test]
    fn faces_between_lattice_layers_are_warned_about() {
        let cube = solidtex_mesh::primitives::box_mesh(Vec3::ZERO, Vec3::splat(20.0), 40);
        for guard in ["", r#", "guard": {"enabled": false}"#] {
            let p: TextureParams = serde_json::from_str(&format!(
                r#"{{"pattern": {{"kind": "dots", "diameter": 4, "height": 0.5, "spacing": 5}}{guard}}}"#
            ))
            .unwrap();
            let (_, r) = texture(&cube, &p, &solidtex_mesh::NoProgress).unwrap();
            let faces: Vec<_> = r
                .warnings
                .iter()
                .filter(|w| w.starts_with("the flat face"))
                .collect();
            assert_eq!(faces.len(), 2, "{guard}: {:?}", r.warnings);
            for (w, normal, origin) in [
                (faces[0], "(0.000, 0.000, 1.000)", "[0, 0, 20]"),
                (faces[1], "(0.000, 1.000, 0.000)", "[0, 20, 0]"),
            ] {
                assert!(
                    w.contains(&format!(
                        "normal {normal} at offset 20.000 mm (17 % of the area)"
                    )) && w.contains("gets 0.166 mm of the 0.500 mm relief of `dots` (33 %)")
                        && w.contains(&format!("{{\"origin\": {origin}}}")),
                    "{w}"
                );
            }
        }
    }

    /// The guard's attenuation reaches the user as a warning, with the report's numbers; a
    /// texture the guard leaves alone gets none.
    #[test]
    fn attenuation_is_warned_about() {
        let cube = solidtex_mesh::primitives::box_mesh(Vec3::ZERO, Vec3::splat(6.0), 30);
        let p = |extra: &str| -> TextureParams {
            serde_json::from_str(&format!(
                r#"{{"pattern": {{"kind": "scales", "size": 1.0, "height": 0.5}}{extra}}}"#
            ))
            .unwrap()
        };
        let lowered = |r: &TextureReport| {
            r.warnings
                .iter()
                .filter(|w| w.contains("guard lowered the texture"))
                .cloned()
                .collect::<Vec<_>>()
        };
        // Plain normals fold the cube's edges: the guard attenuates.
        let (_, r) = texture(
            &cube,
            &p(r#", "direction_smoothing": {"radius": 0}"#),
            &solidtex_mesh::NoProgress,
        )
        .unwrap();
        assert!(r.guard.vertices_attenuated > 0, "{:?}", r.guard);
        let w = lowered(&r);
        assert_eq!(w.len(), 1, "{:?}", r.warnings);
        let expected = format!(
            "at {} of {} vertices",
            r.guard.vertices_attenuated,
            cube.positions.len()
        );
        assert!(w[0].contains(&expected), "{}", w[0]);
        let pairs = format!(
            "{} intersecting triangle pairs and {} knife-edge folds",
            r.guard.intersecting_pairs_before, r.guard.folded_edges_before
        );
        assert!(w[0].contains(&pairs), "{}", w[0]);
        // Smoothed directions and dots (scales raise this cube's edges into fins even so, see
        // `tests/it/guard.rs`): nothing to attenuate, nothing said.
        let dots: TextureParams = serde_json::from_str(
            r#"{"pattern": {"kind": "dots", "diameter": 2.0, "height": 0.4, "spacing": 2.5}}"#,
        )
        .unwrap();
        let (_, r) = texture(&cube, &dots, &solidtex_mesh::NoProgress).unwrap();
        assert_eq!(r.guard.vertices_attenuated, 0, "{:?}", r.guard);
        assert!(lowered(&r).is_empty(), "{:?}", r.warnings);
    }
}

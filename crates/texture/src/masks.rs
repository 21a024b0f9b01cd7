//! Masks: the per-vertex weight `m ∈ [0, 1]` in `p' = p + m·f(p)·n`.
//!
//! Passes: **mark** masked vertices (bed faces, facing cone, box, half-space, z-range, narrow
//! gaps), then
//! **blend**: with a `falloff`, unmasked vertices within `falloff` of a masked one get
//! `m = smoothstep(distance / falloff)`, and vertices within `bed_falloff` of the bed faces
//! (on by default) get that fade from them. Masked vertices always get exactly `m = 0`, so they
//! do not move at all. The weights stay an explicit array so later passes (local attenuation
//! against self-intersection) can reduce them further.

use std::sync::atomic::{AtomicBool, Ordering};

use glam::{DVec3, Vec3};
use rayon::prelude::*;
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};
use solidtex_mesh::params::{InvalidParam, Validate, check_range};
use solidtex_mesh::{Mesh, TriangleBvh};
use solidtex_setup::grid::{HashGrid, cell_of, dilated_cells, key};
use solidtex_setup::{TriangleBlocks, vertex_normals};

/// Faces within this many degrees of straight down count as bed faces.
pub const BED_ANGLE_DEG: f64 = 5.0;
/// Default [`MaskParams::bed_tolerance`] (mm). A 250 mm bed face exported 0.01° off level
/// rises 0.044 mm across the part, and anything this close to the bed lies inside the first
/// layer of every process (0.1 mm or more), so it prints flat anyway.
pub const BED_TOLERANCE: f64 = 0.05;
/// Largest accepted [`MaskParams::bed_tolerance`] (mm): beyond a millimetre the faces are not a
/// bed but a part of the shape.
pub const MAX_BED_TOLERANCE: f64 = 1.0;
/// Automatic [`MaskParams::bed_falloff`]: this many mean edge lengths of the mesh. Over one edge
/// length the first row of vertices above the bed gets the full relief next to bed vertices
/// that do not move (a step of the whole relief, a sawtooth where it tilts down and is clamped
/// to the bed); over three, the rows at one and two edge lengths get 26 % and 74 % of it.
pub const BED_FALLOFF_EDGES: f64 = 3.0;
/// Largest accepted [`MaskParams::bed_falloff`] (mm).
pub const MAX_BED_FALLOFF: f64 = 100.0;
/// [`bed_coverage`] below this share of the part's downward-facing area is worth a warning: the
/// bed mask found little or nothing to keep flat (a tilted part, a rounded or domed base).
pub const SMALL_BED_SHARE: f64 = 0.2;

/// An axis-aligned box region.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct BoxRegion {
    /// Minimum corner (mm).
    pub min: [f64; 3],
    /// Maximum corner (mm).
    pub max: [f64; 3],
}

/// A half-space region: the points `p` with `(p − point)·normal ≥ 0`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct HalfSpace {
    /// A point on the bounding plane (mm).
    pub point: [f64; 3],
    /// Normal of the plane, pointing into the region (any non-zero length).
    pub normal: [f64; 3],
}

/// Which vertices keep their position.
///
/// Every given selector (`facing`, `box`, `half_space`, `z_range`) marks a region as **masked**
/// (left unchanged); a vertex in any of them is masked. `invert: true` flips the selectors:
/// only vertices in at least one region are textured. The `bed` mask is applied on top and is
/// never inverted. Example: `{"facing": [0, 0, -1], "within_deg": 30}` leaves every surface
/// facing within 30° of straight down untextured.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct MaskParams {
    /// Keep the bed face flat: the down-facing faces (within 5°) at the part's lowest z (within
    /// `bed_tolerance`) are masked, and no vertex is moved below that z (displaced vertices are
    /// clamped to it). Default true; `false` turns both off.
    #[serde(default = "default_true")]
    pub bed: bool,
    /// How far above the part's lowest z (mm) a down-facing face may reach and still count as
    /// bed face: a bed exported slightly off level or a base that is not quite flat stays
    /// untextured. Default 0.05, at most 1.
    #[serde(default = "default_bed_tolerance")]
    #[schemars(range(min = 0, max = 1))]
    pub bed_tolerance: f64,
    /// Distance (mm) over which the texture fades in above the bed faces: a vertex at distance
    /// `d` from the nearest bed-face vertex on the border of the bed gets its weight multiplied
    /// by `smoothstep(d / bed_falloff)`, so the relief grows smoothly from the bed edge instead
    /// of starting in one step (which leaves a ragged first-layer outline). Default: 3 mean edge
    /// lengths of the mesh; `0` gives the hard edge; at most 100. With `falloff` as well, the
    /// two weights multiply.
    #[serde(default)]
    #[schemars(range(min = 0, max = 100))]
    pub bed_falloff: Option<f64>,
    /// Cone axis (any non-zero length): vertices whose normal lies within `within_deg` of it are
    /// masked. Default: none.
    #[serde(default)]
    pub facing: Option<[f64; 3]>,
    /// Half-angle of the `facing` cone (degrees). Default 30.
    #[serde(default = "default_within")]
    #[schemars(range(min = 0, max = 180))]
    pub within_deg: f64,
    /// Box region (mm), masked. Default: none.
    #[serde(default, rename = "box")]
    pub region_box: Option<BoxRegion>,
    /// Half-space region, masked. Default: none.
    #[serde(default)]
    pub half_space: Option<HalfSpace>,
    /// `[z_min, z_max]` (mm): vertices with z in this range are masked. Default: none.
    #[serde(default)]
    pub z_range: Option<[f64; 2]>,
    /// Gap width (mm): vertices whose outward normal meets the part again, on a face turned
    /// towards them, within this distance are masked. Bores, slots, grooves and threads narrower
    /// than this keep their exact size (a 5 mm bore with `gap_below: 6`); outer faces and wide
    /// openings stay textured. Default: none.
    #[serde(default)]
    #[schemars(extend("exclusiveMinimum" = 0), range(max = 1000))]
    pub gap_below: Option<f64>,
    /// Texture only inside the selector regions instead of outside them. Default false.
    #[serde(default)]
    pub invert: bool,
    /// Blend distance (mm): the weight rises from 0 at a masked vertex to 1 at this distance,
    /// smoothly (smoothstep). Default 0 (hard edge).
    #[serde(default)]
    #[schemars(range(min = 0, max = 1000))]
    pub falloff: f64,
}

fn default_true() -> bool {
    true
}
fn default_within() -> f64 {
    30.0
}
fn default_bed_tolerance() -> f64 {
    BED_TOLERANCE
}

impl Default for MaskParams {
    fn default() -> Self {
        MaskParams {
            bed: true,
            bed_tolerance: BED_TOLERANCE,
            bed_falloff: None,
            facing: None,
            within_deg: default_within(),
            region_box: None,
            half_space: None,
            z_range: None,
            gap_below: None,
            invert: false,
            falloff: 0.0,
        }
    }
}

fn check_direction(field: &str, v: [f64; 3]) -> Result<(), InvalidParam> {
    if unit(v).is_none() {
        return Err(InvalidParam::new(
            field,
            "must be a finite, non-zero vector",
        ));
    }
    Ok(())
}

/// The unit vector along `v`, `None` when `v` is zero or not finite. Divided by its largest
/// component first: the squared length of `[1e200, 0, 0]` overflows (the mask then matched
/// nothing) and that of `[1e-200, 0, 0]` underflows to 0 (refused as zero; audit26 F4).
fn unit(v: [f64; 3]) -> Option<DVec3> {
    let d = DVec3::from(v);
    let largest = d.abs().max_element();
    (d.is_finite() && largest > 0.0).then(|| (d / largest).normalize())
}

impl Validate for MaskParams {
    fn validate(&self) -> Result<(), InvalidParam> {
        if let Some(f) = self.facing {
            check_direction("facing", f)?;
        }
        check_range("within_deg", self.within_deg, 0.0, 180.0, "degrees")?;
        check_range(
            "bed_tolerance",
            self.bed_tolerance,
            0.0,
            MAX_BED_TOLERANCE,
            "mm",
        )?;
        if let Some(f) = self.bed_falloff {
            check_range("bed_falloff", f, 0.0, MAX_BED_FALLOFF, "mm")?;
        }
        if let Some(b) = self.region_box {
            for a in 0..3 {
                check_range(&format!("box.min[{a}]"), b.min[a], -1e6, 1e6, "mm")?;
                check_range(
                    &format!("box.max[{a}]"),
                    b.max[a],
                    b.min[a],
                    1e6,
                    "mm (at least box.min)",
                )?;
            }
        }
        if let Some(h) = self.half_space {
            check_direction("half_space.normal", h.normal)?;
            for a in 0..3 {
                check_range(
                    &format!("half_space.point[{a}]"),
                    h.point[a],
                    -1e6,
                    1e6,
                    "mm",
                )?;
            }
        }
        if let Some([lo, hi]) = self.z_range {
            check_range("z_range[0]", lo, -1e6, 1e6, "mm")?;
            check_range("z_range[1]", hi, lo, 1e6, "mm (at least z_range[0])")?;
        }
        if let Some(g) = self.gap_below {
            check_range("gap_below", g, 0.0, 1000.0, "mm")?;
            if g == 0.0 {
                return Err(InvalidParam::new("gap_below", "must be above 0 mm"));
            }
        }
        check_range("falloff", self.falloff, 0.0, 1000.0, "mm")
    }
}

impl MaskParams {
    /// Fields that are set but change nothing, with why: `(field, message)`, the field relative
    /// to the mask (`within_deg`). A `within_deg` without `facing`, an `invert` without a region,
    /// the bed's fields with `bed: false`, a `falloff` with nothing masked. Values equal to the
    /// default cannot be told from absent ones and are not named.
    pub fn ignored_fields(&self) -> Vec<(&'static str, String)> {
        let mut ignored = Vec::new();
        if self.facing.is_none() && self.within_deg != default_within() {
            ignored.push((
                "within_deg",
                "is the half-angle of the `facing` cone, and no `facing` is given: it does \
                 nothing; give `facing` too, or leave it out"
                    .to_owned(),
            ));
        }
        if self.invert && !self.has_selectors() {
            ignored.push((
                "invert",
                "inverts the selector regions, and there is none (`facing`, `box`, \
                 `half_space`, `z_range`, `gap_below`): it does nothing, the whole part but \
                 the bed is textured"
                    .to_owned(),
            ));
        }
        if !self.bed {
            if self.bed_falloff.is_some() {
                ignored.push((
                    "bed_falloff",
                    "fades the texture in above the bed faces, and `bed` is false: it does \
                     nothing"
                        .to_owned(),
                ));
            }
            if self.bed_tolerance != BED_TOLERANCE {
                ignored.push((
                    "bed_tolerance",
                    "widens the bed faces, and `bed` is false: it does nothing".to_owned(),
                ));
            }
            if self.falloff > 0.0 && !self.has_selectors() {
                ignored.push((
                    "falloff",
                    "blends the texture in away from masked vertices, and nothing is masked \
                     (`bed` false, no region): it does nothing"
                        .to_owned(),
                ));
            }
        }
        ignored
    }

    /// The bed fade distance on `mesh` (mm): `bed_falloff`, or its automatic value.
    pub fn bed_falloff_on(&self, mesh: &Mesh) -> f64 {
        self.bed_falloff
            .unwrap_or_else(|| BED_FALLOFF_EDGES * crate::scale::sampled_mean_edge(mesh))
    }

    fn has_selectors(&self) -> bool {
        self.facing.is_some()
            || self.region_box.is_some()
            || self.half_space.is_some()
            || self.z_range.is_some()
            || self.gap_below.is_some()
    }

    /// The regions (`box`, `half_space`, `z_range`) that contain no vertex of `mesh`, by name:
    /// such a region keeps nothing flat, which is as likely a mistake (a region in other
    /// coordinates, a box off the part) as a mask that keeps everything (audit25 F7: a
    /// `z_range` above the part was not mentioned). Empty with `invert` (then the region is what
    /// gets textured, and a whole plain part has its own warning).
    pub(crate) fn empty_regions(&self, mesh: &Mesh) -> Vec<&'static str> {
        if self.invert {
            return Vec::new();
        }
        let any = |inside: &(dyn Fn(DVec3) -> bool + Sync)| {
            mesh.positions.par_iter().any(|p| inside(p.as_dvec3()))
        };
        let mut empty = Vec::new();
        if let Some(b) = self.region_box
            && !any(&|p| p.cmpge(DVec3::from(b.min)).all() && p.cmple(DVec3::from(b.max)).all())
        {
            empty.push("box");
        }
        if let Some((point, normal)) = self
            .half_space
            .and_then(|h| Some((h.point, unit(h.normal)?)))
            && !any(&|p| (p - DVec3::from(point)).dot(normal) >= 0.0)
        {
            empty.push("half_space");
        }
        if let Some([lo, hi]) = self.z_range
            && !any(&|p| p.z >= lo && p.z <= hi)
        {
            empty.push("z_range");
        }
        empty
    }

    /// Whether any selector region contains vertex `p` with normal `n`.
    fn selected(&self, p: DVec3, n: Vec3) -> bool {
        if let Some(axis) = self.facing.and_then(unit)
            && n != Vec3::ZERO
            && n.as_dvec3().dot(axis) >= self.within_deg.to_radians().cos()
        {
            return true;
        }
        let in_box = self.region_box.is_some_and(|b| {
            p.cmpge(DVec3::from(b.min)).all() && p.cmple(DVec3::from(b.max)).all()
        });
        let in_half = self
            .half_space
            .and_then(|h| Some((h.point, unit(h.normal)?)))
            .is_some_and(|(point, normal)| (p - DVec3::from(point)).dot(normal) >= 0.0);
        let in_z = self.z_range.is_some_and(|[lo, hi]| p.z >= lo && p.z <= hi);
        in_box || in_half || in_z
    }
}

/// The result of the mask pass.
#[derive(Debug, Clone)]
pub(crate) struct Weights {
    pub weights: Vec<f32>,
    /// The bed plane z when the bed mask is on.
    pub bed_z: Option<f32>,
    /// Number of bed faces found.
    pub bed_faces: usize,
    /// See [`Marks::gaps`].
    pub gaps: Option<Gaps>,
}

/// The mask before the weights are materialised: which vertices are masked, and the blended
/// weights when there is a falloff. The fused displacement pass reads it directly (no full-size
/// weight array for the common hard-edged mask).
#[derive(Debug, Clone)]
pub(crate) struct Marks {
    /// Masked vertices (`m = 0`); `None` when nothing is masked.
    pub masked: Option<Vec<bool>>,
    /// The blended weights (with a `falloff`); then they, not `masked`, are the weights.
    pub blended: Option<Vec<f32>>,
    /// The bed plane z when the bed mask is on.
    pub bed_z: Option<f32>,
    /// Number of bed faces found.
    pub bed_faces: usize,
    /// The vertices `gap_below` keeps plain and every vertex's unsmoothed normal, with that
    /// selector on (and not inverted): the walls [`turn_away_from_gaps`] keeps the texture off.
    pub gaps: Option<Gaps>,
}

/// The vertices a `gap_below` mask keeps plain (the walls of bores and slots), with the
/// unsmoothed vertex normals their rays were cast along (pointing into the gap's air).
#[derive(Debug, Clone)]
pub(crate) struct Gaps {
    pub walls: Vec<bool>,
    pub normals: Vec<Vec3>,
}

impl Marks {
    /// The weight `m` of vertex `v` (the displacement pass computes the same per batch).
    pub fn weight(&self, v: usize) -> f32 {
        match (&self.blended, &self.masked) {
            (Some(w), _) => w[v],
            (None, Some(m)) if m[v] => 0.0,
            _ => 1.0,
        }
    }
}

/// Marks the masked vertices (and blends them with a falloff). `normals` are the (unsmoothed)
/// vertex normals, needed only by the `facing` selector; `blocks` are the mesh's triangle
/// blocks (the bed search reads only those that reach down to the bed).
pub(crate) fn marks(
    mesh: &Mesh,
    params: &MaskParams,
    normals: Option<&[Vec3]>,
    blocks: &TriangleBlocks,
) -> Marks {
    if !params.has_selectors() && !params.bed {
        return Marks {
            masked: None,
            blended: None,
            bed_z: None,
            bed_faces: 0,
            gaps: None,
        };
    }
    // Atomic flags so that the bed faces found in parallel mark their corners in parallel
    // (every store writes `true`: the result does not depend on the order).
    let n = mesh.positions.len();
    // The gap test needs the normals even when the caller had no `facing` selector.
    let own_normals =
        (normals.is_none() && params.gap_below.is_some()).then(|| vertex_normals(mesh));
    let normals = normals.or(own_normals.as_deref());
    let in_gap = params
        .gap_below
        .map(|g| narrow_gap_vertices(mesh, normals.expect("normals for the gap test"), g));
    let flags: Vec<AtomicBool> = if params.has_selectors() {
        (0..n)
            .into_par_iter()
            .with_min_len(1 << 12)
            .map(|v| {
                let normal = normals.map_or(Vec3::ZERO, |ns| ns[v]);
                let p = mesh.positions[v].as_dvec3();
                let gap = in_gap.as_ref().is_some_and(|g| g[v]);
                AtomicBool::new((gap || params.selected(p, normal)) != params.invert)
            })
            .collect()
    } else {
        (0..n).map(|_| AtomicBool::new(false)).collect()
    };
    let bed_falloff = if params.bed {
        params.bed_falloff_on(mesh)
    } else {
        0.0
    };
    // The bed faces fade in on their own distance, so with a fade they are marked apart first.
    let bed_flags: Option<Vec<AtomicBool>> =
        (bed_falloff > 0.0).then(|| (0..n).map(|_| AtomicBool::new(false)).collect());
    let (bed_z, bed_faces) = if params.bed {
        let into = bed_flags.as_deref().unwrap_or(&flags);
        mark_bed(mesh, into, blocks, params.bed_tolerance)
    } else {
        (None, 0)
    };
    let bed: Option<Vec<bool>> = bed_flags
        .filter(|_| bed_faces > 0)
        .map(|f| f.into_iter().map(AtomicBool::into_inner).collect());
    // Same layout: collected in place (no new allocation).
    let mut masked: Vec<bool> = flags.into_iter().map(AtomicBool::into_inner).collect();
    if let Some(bed) = &bed {
        masked.par_iter_mut().zip(bed).for_each(|(m, &b)| *m |= b);
    }
    let general = (params.falloff > 0.0).then(|| blend(mesh, &masked, params.falloff));
    let blended = match (general, bed.map(|b| blend(mesh, &b, bed_falloff))) {
        (general, None) => general,
        // `blend` of the bed alone is 1 at the other masked vertices: they stay 0.
        (None, Some(fade)) => Some(
            fade.par_iter()
                .zip(&masked)
                .map(|(&w, &m)| if m { 0.0 } else { w })
                .collect(),
        ),
        (Some(general), Some(fade)) => Some(
            general
                .par_iter()
                .zip(&fade)
                .map(|(&g, &w)| g * w)
                .collect(),
        ),
    };
    // The walls the texture must keep off, with the normals their rays took (the caller's, or
    // the ones computed for the test).
    let gaps = in_gap.filter(|_| !params.invert).map(|walls| Gaps {
        walls,
        normals: normals.expect("normals for the gap test").to_vec(),
    });
    Marks {
        masked: Some(masked),
        blended,
        bed_z,
        bed_faces,
        gaps,
    }
}

/// Turns the displacement directions near the walls a `gap_below` mask keeps plain away from
/// them (audit25 F1). The directions are smoothed across sharp edges, so those of a bore's rim
/// and of the face around it lean into the bore, and a raised texture there overhung the mouth:
/// the pulley's 5 mm bore with dots 4 / 0.5 mm kept Ø 4.98 mm at mid-height but only Ø 4.32 at
/// its top, no wider than without the mask.
///
/// Within `radius` (mm) of a wall vertex, take the nearest wall vertex's normal `n` (pointing
/// into the gap's air). An unmasked vertex whose displacement `f·d` (`height(v)` = `f`) moves
/// into the gap (`f · d·n > 0`) keeps of `d·n` only what its own unsmoothed normal has
/// (`max(0, n_v·n)`: a counterbore's wider wall faces the same way as the masked bore below it
/// and moves along its own normal as without the mask), none for a vertex sharing a triangle
/// with a wall vertex (the rim itself: its normal is half the wall's), and is normalised again;
/// when less than half of it is left (a direction smoothed almost onto the wall's normal),
/// its direction becomes zero rather than a blown-up remainder pointing anywhere. A vertex whose
/// displacement leaves the gap (an inward pattern at the rim) is left alone: turning it would
/// slide it along the wall into the masked rows (the first version of this change did, and
/// made 163 crossing pairs on a bored block with scales; review of session 25). The walls' own
/// directions are not touched (their weight is 0).
pub(crate) fn turn_away_from_gaps(
    mesh: &Mesh,
    dirs: &mut [Vec3],
    gaps: &Gaps,
    radius: f64,
    height: &(dyn Fn(usize) -> f32 + Sync),
) {
    let walls: Vec<u32> = (0..mesh.positions.len() as u32)
        .filter(|&v| gaps.walls[v as usize])
        .collect();
    if walls.is_empty() || radius.is_nan() || radius <= 0.0 {
        return;
    }
    // The rim: vertices that share a triangle with a wall vertex.
    let rim: Vec<AtomicBool> = (0..mesh.positions.len())
        .map(|_| AtomicBool::new(false))
        .collect();
    mesh.triangles.par_iter().for_each(|t| {
        if t.iter().any(|&v| gaps.walls[v as usize]) {
            for &v in t {
                rim[v as usize].store(true, Ordering::Relaxed);
            }
        }
    });
    let inv = 1.0 / radius;
    let cell = |v: u32| cell_of(mesh.positions[v as usize].as_dvec3(), inv);
    let grid = HashGrid::build(inv, walls.iter().map(|&v| (key(cell(v)), v)).collect());
    dirs.par_iter_mut()
        .enumerate()
        .with_min_len(1 << 12)
        .filter(|(v, d)| !gaps.walls[*v] && **d != Vec3::ZERO)
        .for_each(|(v, d)| {
            let p = mesh.positions[v].as_dvec3();
            let c = cell_of(p, inv);
            // The nearest wall vertex within the radius (ties: the lowest index), so the
            // result does not depend on the thread count.
            let best = grid
                .around(c)
                .map(|&w| {
                    (
                        (mesh.positions[w as usize].as_dvec3() - p).length_squared(),
                        w,
                    )
                })
                .filter(|&(d2, _)| d2 <= radius * radius)
                .min_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
            let Some((_, w)) = best else {
                return;
            };
            let n = gaps.normals[w as usize];
            let into = d.dot(n);
            if into <= 0.0 || height(v) <= 0.0 {
                return;
            }
            let allowed = if rim[v].load(Ordering::Relaxed) {
                0.0
            } else {
                gaps.normals[v].dot(n).max(0.0)
            };
            if into <= allowed {
                return;
            }
            let turned = *d - n * (into - allowed);
            *d = if turned.length_squared() < 0.25 {
                Vec3::ZERO
            } else {
                turned.normalize()
            };
        });
}

/// Computes the per-vertex weights (arguments as [`marks`]).
pub(crate) fn weights(
    mesh: &Mesh,
    params: &MaskParams,
    normals: Option<&[Vec3]>,
    blocks: &TriangleBlocks,
) -> Weights {
    let marks = marks(mesh, params, normals, blocks);
    let weights = match (marks.blended, marks.masked) {
        (Some(w), _) => w,
        (None, Some(masked)) => masked
            .par_iter()
            .map(|&m| if m { 0.0 } else { 1.0 })
            .collect(),
        (None, None) => vec![1.0; mesh.positions.len()],
    };
    Weights {
        weights,
        bed_z: marks.bed_z,
        bed_faces: marks.bed_faces,
        gaps: marks.gaps,
    }
}

/// Marks the vertices of bed faces; returns the bed z (the lowest z of any triangle corner,
/// `+0.0` for a zero of either sign) and the number of bed faces. Isolated vertices do not
/// count: the part rests on its faces.
///
/// Both come from the triangle blocks: the bed z is the lowest of their boxes, and only the
/// blocks whose box reaches down to the bed tolerance are read, face by face.
fn mark_bed(
    mesh: &Mesh,
    masked: &[AtomicBool],
    blocks: &TriangleBlocks,
    tolerance: f64,
) -> (Option<f32>, usize) {
    let Some(zmin) = blocks.min_z().filter(|z| z.is_finite()) else {
        return (None, 0);
    };
    let beds = mark_bed_faces(mesh, zmin, tolerance, blocks, masked);
    (Some(zmin), beds)
}

/// Marks the corners of the bed faces for bed height `zmin` (every corner within `tolerance`
/// above `zmin` and the normal within [`BED_ANGLE_DEG`] of straight down) and returns how many
/// there are.
fn mark_bed_faces(
    mesh: &Mesh,
    zmin: f32,
    tolerance: f64,
    blocks: &TriangleBlocks,
    masked: &[AtomicBool],
) -> usize {
    let cos = BED_ANGLE_DEG.to_radians().cos();
    let limit = zmin as f64 + tolerance;
    let boxes = blocks.boxes();
    let triangles = mesh.triangles.len();
    assert_eq!(boxes.len(), triangles.div_ceil(TriangleBlocks::SIZE));
    (0..boxes.len())
        .into_par_iter()
        .with_min_len(256)
        .filter(|&b| boxes[b].min.z as f64 <= limit)
        .map(|b| {
            let mut beds = 0;
            for t in blocks.triangles(b, triangles) {
                let tri = mesh.triangles[t];
                // The corners are read once for both tests; `n` is `Mesh::triangle_normal_f64`.
                let [a, b, c] = tri.map(|v| mesh.positions[v as usize].as_dvec3());
                if !(a.z <= limit && b.z <= limit && c.z <= limit) {
                    continue;
                }
                if faces_down((b - a).cross(c - a), cos) {
                    beds += 1;
                    for v in tri {
                        masked[v as usize].store(true, Ordering::Relaxed);
                    }
                }
            }
            beds
        })
        .sum()
}

/// How much of the part the bed mask keeps flat: see [`bed_coverage`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BedCoverage {
    /// The bed plane: the lowest z of any triangle corner (mm).
    pub bed_z: f64,
    /// Bed faces found (the faces the bed mask masks).
    pub bed_faces: usize,
    /// Their total area (mm²).
    pub bed_area: f64,
    /// The part's footprint: the area of all downward-facing faces projected onto the bed
    /// (mm²; overhangs count too, so for a part standing on its base it is at least the base).
    pub footprint: f64,
}

impl BedCoverage {
    /// The bed faces' share of the footprint (1 for a part on its flat base; 0 without bed faces).
    pub fn share(&self) -> f64 {
        if self.footprint > 0.0 {
            self.bed_area / self.footprint
        } else {
            0.0
        }
    }

    /// A warning when the bed faces cover less than [`SMALL_BED_SHARE`] of the footprint (or
    /// there are none): most of the bottom will be textured, which `tolerance` (the mask's
    /// `bed_tolerance`) may be too small for.
    pub fn warning(&self, tolerance: f64) -> Option<String> {
        if self.footprint <= 0.0 || self.share() >= SMALL_BED_SHARE {
            return None;
        }
        let found = if self.bed_faces == 0 {
            "no bed face found".to_owned()
        } else {
            format!(
                "the bed faces ({} mm², {} faces) cover only {} % of the part's {} mm² footprint",
                area(self.bed_area),
                self.bed_faces,
                percent(100.0 * self.share()),
                area(self.footprint)
            )
        };
        Some(format!(
            "bed mask: {found}: faces facing down within {BED_ANGLE_DEG}° and within {} mm of \
             the lowest z ({} mm) stay flat, the rest of the bottom is textured; if the part \
             should stand on a flat base, it may be tilted or its base not flat: raise \
             `mask.bed_tolerance` (at most {MAX_BED_TOLERANCE} mm) or level the part",
            crate::scale::mm(tolerance),
            crate::scale::mm(self.bed_z),
        ))
    }
}

/// An area in mm² for messages: one decimal, or three significant digits below 1 mm².
fn area(a: f64) -> String {
    if a >= 1.0 || a == 0.0 {
        format!("{a:.1}")
    } else {
        format!("{a:.3}")
    }
}

/// The bed faces the mask of `params` finds on `mesh` (the same faces, by the same test, as the
/// texture stage masks) and the part's footprint; `None` with the bed mask off or without
/// triangles. The texture stage's report takes its one bed warning from here
/// ([`BedCoverage::warning`]), so every caller of the library gets the same single warning.
pub fn bed_coverage(mesh: &Mesh, params: &MaskParams) -> Option<BedCoverage> {
    if !params.bed || mesh.triangles.is_empty() {
        return None;
    }
    let zmin = mesh
        .triangles
        .par_iter()
        .map(|t| {
            t.iter()
                .fold(f32::INFINITY, |z, &v| z.min(mesh.positions[v as usize].z))
        })
        .reduce(|| f32::INFINITY, f32::min);
    bed_coverage_at(mesh, params, Some(zmin).filter(|z| z.is_finite()))
}

/// [`bed_coverage`] with the bed z the mask pass found already (`Marks::bed_z`: the lowest
/// triangle corner), so the texture stage does not search it again; `None` without a bed.
pub(crate) fn bed_coverage_at(
    mesh: &Mesh,
    params: &MaskParams,
    bed_z: Option<f32>,
) -> Option<BedCoverage> {
    let zmin = bed_z.filter(|_| params.bed && !mesh.triangles.is_empty())? as f64;
    let corners = |t: &[u32; 3]| t.map(|v| mesh.positions[v as usize].as_dvec3());
    // The bed z as the mask sees it: the lowest corner in f32, then the tolerance in f64.
    let limit = zmin + params.bed_tolerance;
    let cos = BED_ANGLE_DEG.to_radians().cos();
    let (bed_faces, bed_area, footprint) = mesh
        .triangles
        .par_iter()
        .map(|t| {
            let [a, b, c] = corners(t);
            let n = (b - a).cross(c - a);
            let down = if n.z < 0.0 { -0.5 * n.z } else { 0.0 };
            let bed = a.z <= limit && b.z <= limit && c.z <= limit && faces_down(n, cos);
            if bed {
                (1, 0.5 * n.length(), down)
            } else {
                (0, 0.0, down)
            }
        })
        .reduce(
            || (0usize, 0.0, 0.0),
            |x, y| (x.0 + y.0, x.1 + y.1, x.2 + y.2),
        );
    Some(BedCoverage {
        bed_z: zmin,
        bed_faces,
        bed_area,
        footprint,
    })
}

/// A share in per cent for a message: whole per cents, but two decimals below 1 %
/// (a "0 %" next to 96 bed faces read as none found; audit25 F7).
fn percent(p: f64) -> String {
    if p > 0.0 && p < 0.01 {
        "under 0.01".to_owned()
    } else if p > 0.0 && p < 1.0 {
        format!("{p:.2}")
    } else {
        format!("{p:.0}")
    }
}

/// Whether the area normal `n` lies within the angle of cosine `cos > 0` of straight down:
/// `|n| > 0` and `−n.z / |n| ≥ cos`. A face exactly parallel to the bed (`n = (0, 0, n_z)`,
/// `n_z < 0`, the common case) passes without the square root and division: then
/// `|n| = √(fl(n_z²)) = |n_z|` exactly (for binary floating point without underflow or
/// overflow) and the quotient is 1.
#[inline]
fn faces_down(n: DVec3, cos: f64) -> bool {
    if n.z >= 0.0 {
        return false; // −n.z / |n| ≤ 0 < cos (and NaN fails both ways)
    }
    if n.x == 0.0 && n.y == 0.0 && (1e-150..1e150).contains(&-n.z) {
        return true;
    }
    let len = n.length();
    len > 0.0 && -n.z / len >= cos
}

/// The vertices that look across a gap narrower than `gap` (mm): the ray from the vertex along
/// its unit normal `n` first meets a triangle turned back towards it (`n_hit · n < 0`, the other
/// wall of a bore or slot seen from the air) within `gap`. A ray cannot meet the vertex's own
/// triangles after its start (their planes pass through it), so no self-hit needs excluding;
/// the tiny start offset only keeps the neighbours that share the vertex out. A first hit on a
/// face turned away (`n_hit · n ≥ 0`: the ray is inside the material, as from an inward-turned
/// shell) selects nothing: the gap is measured through air only.
fn narrow_gap_vertices(mesh: &Mesh, normals: &[Vec3], gap: f64) -> Vec<bool> {
    let bvh = TriangleBvh::build(mesh);
    let t_max = gap as f32;
    let t_min = t_max * 1e-6;
    (0..mesh.positions.len())
        .into_par_iter()
        .with_min_len(1 << 10)
        .map(|v| {
            let n = normals[v];
            if n == Vec3::ZERO {
                return false;
            }
            bvh.ray_cast(mesh.positions[v], n, t_min, t_max)
                .is_some_and(|hit| {
                    mesh.triangle_normal_f64(hit.triangle as usize)
                        .dot(n.as_dvec3())
                        < 0.0
                })
        })
        .collect()
}

/// Weights with a smooth transition: `smoothstep(dist / falloff)` to the nearest masked vertex
/// on the border of the masked region (masked vertices sharing a triangle with unmasked ones).
fn blend(mesh: &Mesh, masked: &[bool], falloff: f64) -> Vec<f32> {
    let mut border: Vec<u32> = mesh
        .triangles
        .par_iter()
        .flat_map_iter(|t| {
            let mixed =
                t.iter().any(|&v| masked[v as usize]) && t.iter().any(|&v| !masked[v as usize]);
            t.iter()
                .copied()
                .filter(move |&v| mixed && masked[v as usize])
        })
        .collect();
    border.par_sort_unstable();
    border.dedup();
    let inv = 1.0 / falloff;
    let cell = |v: u32| cell_of(mesh.positions[v as usize].as_dvec3(), inv);
    let grid = HashGrid::build(inv, border.iter().map(|&v| (key(cell(v)), v)).collect());
    let mut seeds: Vec<_> = border.iter().map(|&v| cell(v)).collect();
    seeds.sort_unstable();
    seeds.dedup();
    let near = dilated_cells(&seeds, 1);
    (0..mesh.positions.len())
        .into_par_iter()
        .map(|v| {
            if masked[v] {
                return 0.0;
            }
            let p = mesh.positions[v].as_dvec3();
            let c = cell_of(p, inv);
            if !near.contains(&key(c)) {
                return 1.0;
            }
            let best = grid
                .around(c)
                .map(|&b| (mesh.positions[b as usize].as_dvec3() - p).length_squared())
                .fold(falloff * falloff, f64::min);
            crate::patterns::smoothstep(best.sqrt() / falloff) as f32
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use solidtex_mesh::primitives;

    /// The shortcut for faces parallel to the bed gives the full formula's answer.
    #[test]
    fn faces_down_matches_the_formula() {
        let cos = BED_ANGLE_DEG.to_radians().cos();
        let full = |n: DVec3| {
            let len = n.length();
            len > 0.0 && -n.z / len >= cos
        };
        let mut state = 0x853c_49e6_748f_ea9bu64;
        let mut next = || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            (state >> 11) as f64 / (1u64 << 53) as f64
        };
        let mut cases = vec![
            DVec3::ZERO,
            DVec3::new(0.0, 0.0, -1e-200),
            DVec3::new(0.0, 0.0, -1e200),
            DVec3::new(0.0, 0.0, -0.0),
            DVec3::new(0.0, 0.0, f64::NAN),
            DVec3::new(1e-9, 0.0, -1.0),
            DVec3::new(0.0, 0.0, -3.7),
        ];
        for _ in 0..20_000 {
            let z = -(next() * 10.0).powi(3);
            cases.push(DVec3::new(0.0, 0.0, z));
            let t = next() * 0.2;
            cases.push(DVec3::new(t * z * next(), -t * z * next(), z));
        }
        for n in cases {
            assert_eq!(faces_down(n, cos), full(n), "{n}");
        }
    }

    /// [`super::weights`] with the mesh's triangle blocks computed alone.
    fn weights(m: &Mesh, params: &MaskParams, normals: Option<&[Vec3]>) -> Weights {
        super::weights(m, params, normals, &TriangleBlocks::of(m))
    }

    /// The bed from the blocks is the bed of a plain scan of all faces: with the triangle
    /// list reversed and rotated (blocks mixing bottom and side faces), and an isolated vertex
    /// below the part, which does not lower the bed.
    #[test]
    fn bed_from_blocks_equals_a_scan_of_all_faces() {
        let mut m = primitives::box_mesh(Vec3::new(-1.0, 0.0, -3.0), Vec3::new(3.0, 2.0, 1.0), 12);
        m.triangles.reverse();
        m.triangles.rotate_left(37);
        m.positions.push(Vec3::new(0.0, 0.0, -9.0));
        let w = weights(&m, &MaskParams::default(), None);
        assert_eq!(w.bed_z, Some(-3.0));
        let cos = BED_ANGLE_DEG.to_radians().cos();
        let expected: Vec<usize> = (0..m.triangles.len())
            .filter(|&t| {
                let n = m.triangle_normal_f64(t).normalize();
                m.corners(t)
                    .iter()
                    .all(|p| p.z as f64 <= -3.0 + BED_TOLERANCE)
                    && -n.z >= cos
            })
            .collect();
        assert_eq!(w.bed_faces, expected.len());
        assert_eq!(expected.len(), 2 * 144);
        let mut bed_vertices = vec![false; m.positions.len()];
        for &t in &expected {
            for &v in &m.triangles[t] {
                bed_vertices[v as usize] = true;
            }
        }
        for (v, &wv) in w.weights.iter().enumerate() {
            assert_eq!(wv == 0.0, bed_vertices[v], "vertex {v}");
        }
    }

    #[test]
    fn bed_mask_marks_exactly_the_bottom_face() {
        let m = primitives::box_mesh(Vec3::new(0.0, 0.0, 2.0), Vec3::new(4.0, 4.0, 6.0), 8);
        let w = weights(&m, &MaskParams::default(), None);
        assert_eq!(w.bed_z, Some(2.0));
        assert_eq!(w.bed_faces, 2 * 64);
        for (p, &m) in m.positions.iter().zip(&w.weights) {
            assert_eq!(m == 0.0, p.z == 2.0, "{p}");
        }
        let off = weights(
            &m,
            &MaskParams {
                bed: false,
                ..MaskParams::default()
            },
            None,
        );
        assert!(off.weights.iter().all(|&m| m == 1.0));
        assert_eq!(off.bed_z, None);
    }

    #[test]
    fn selectors_union_and_invert() {
        let m = primitives::box_mesh(Vec3::ZERO, Vec3::splat(4.0), 8);
        let normals = solidtex_setup::vertex_normals(&m);
        let params = MaskParams {
            bed: false,
            facing: Some([0.0, 0.0, 1.0]),
            within_deg: 10.0,
            z_range: Some([-1.0, 0.5]),
            ..MaskParams::default()
        };
        let w = weights(&m, &params, Some(&normals));
        for (p, &m) in m.positions.iter().zip(&w.weights) {
            // Top face interior (normal +Z; the top edges have 45° normals) or z ≤ 0.5.
            let top_interior = p.z == 4.0 && p.x > 0.0 && p.x < 4.0 && p.y > 0.0 && p.y < 4.0;
            assert_eq!(m == 0.0, top_interior || p.z <= 0.5, "{p}");
        }
        let inv = weights(
            &m,
            &MaskParams {
                invert: true,
                ..params
            },
            Some(&normals),
        );
        for (a, b) in w.weights.iter().zip(&inv.weights) {
            assert_eq!(*a, 1.0 - *b);
        }
    }

    /// Directions of any finite, non-zero size select the same vertices as their unit vector:
    /// `[1e200, 0, 0]` matched nothing (its squared length overflows) and `[1e-200, 0, 0]` was
    /// refused as zero (audit26 F4).
    #[test]
    fn directions_of_extreme_size_are_their_unit_vectors() {
        let m = primitives::box_mesh(Vec3::ZERO, Vec3::splat(2.0), 4);
        let normals = solidtex_setup::vertex_normals(&m);
        let with = |facing: [f64; 3], normal: [f64; 3]| {
            let params = MaskParams {
                bed: false,
                facing: Some(facing),
                within_deg: 10.0,
                half_space: Some(HalfSpace {
                    point: [0.0, 0.0, 1.5],
                    normal,
                }),
                ..MaskParams::default()
            };
            assert_eq!(params.validate(), Ok(()), "{facing:?} {normal:?}");
            weights(&m, &params, Some(&normals)).weights
        };
        let unit = with([1.0, 0.0, 0.0], [0.0, 0.0, 1.0]);
        assert!(unit.iter().filter(|&&w| w == 0.0).count() > 0);
        for (f, n) in [
            ([1e200, 0.0, 0.0], [0.0, 0.0, 1e200]),
            ([1e-200, 0.0, 0.0], [0.0, 0.0, 1e-300]),
            ([1e308, 1e-300, 0.0], [-1e-320, 0.0, 1e308]),
        ] {
            assert_eq!(with(f, n), unit, "{f:?} {n:?}");
        }
        for bad in [[0.0; 3], [f64::NAN, 0.0, 1.0], [f64::INFINITY, 0.0, 0.0]] {
            let params = MaskParams {
                facing: Some(bad),
                ..MaskParams::default()
            };
            assert!(params.validate().is_err(), "{bad:?}");
        }
    }

    #[test]
    fn box_and_half_space() {
        let m = primitives::grid_plate(4.0, 8);
        let params = MaskParams {
            bed: false,
            region_box: Some(BoxRegion {
                min: [0.0, 0.0, -1.0],
                max: [1.0, 1.0, 1.0],
            }),
            half_space: Some(HalfSpace {
                point: [3.0, 0.0, 0.0],
                normal: [1.0, 0.0, 0.0],
            }),
            ..MaskParams::default()
        };
        let w = weights(&m, &params, None);
        for (p, &m) in m.positions.iter().zip(&w.weights) {
            assert_eq!(m == 0.0, (p.x <= 1.0 && p.y <= 1.0) || p.x >= 3.0, "{p}");
        }
    }

    #[test]
    fn falloff_is_smoothstep_of_distance() {
        let m = primitives::grid_plate(4.0, 40); // 0.1 mm
        let params = MaskParams {
            bed: false,
            half_space: Some(HalfSpace {
                point: [1.0, 0.0, 0.0],
                normal: [-1.0, 0.0, 0.0],
            }),
            falloff: 0.5,
            ..MaskParams::default()
        };
        let w = weights(&m, &params, None);
        for (p, &m) in m.positions.iter().zip(&w.weights) {
            // Masked: x ≤ 1; the border vertices sit at x = 1.
            let dist = (p.x as f64 - 1.0).max(0.0);
            let t = (dist / 0.5).min(1.0);
            let e = if p.x <= 1.0 {
                0.0
            } else {
                t * t * (3.0 - 2.0 * t)
            };
            assert!((m as f64 - e).abs() < 1e-5, "{p}: {m} vs {e}");
        }
    }
}

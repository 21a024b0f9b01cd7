//! The print-ready guard: attenuates the displacement locally so the textured surface never
//! self-intersects and keeps walls and gaps (issue 7).
//!
//! Two passes on the [`Field`], both only ever *lower* weights `m` (the texture is never moved
//! sideways or re-triangulated, and `f(p)` is untouched everywhere):
//! 1. [`limit_by_wall_thickness`]: a short ray per displaced vertex on the undisplaced mesh —
//!    along `−n` for inward displacement (the wall behind it), along `+n` for outward (a facing
//!    surface: slot, bore). The displacement is capped so the wall stays `≥ min_wall` and the gap
//!    `≥ min_gap`, assuming the opposite side moves towards it by `max|f|·m` (its bound).
//!    Then [`thicken_walls`] (`guard_wall`) casts the inward rays again on the displaced
//!    surface and lowers the weights smoothly where a wall still came out thinner than
//!    `min_wall`: the other side of a wedge moves along its own normal, oblique to the ray, and
//!    its own ray may miss this side.
//! 2. [`resolve_intersections`]: apply, find intersecting triangle pairs with the BVH, lower the
//!    weights around them with a smooth kernel, re-apply and re-check locally, repeat; after
//!    `max_rounds` halvings the region is set to weight 0 (the undisplaced surface), round after
//!    round until no new pair is left (this terminates, see [`ZERO_ROUNDS`]). A pair whose two
//!    triangles intersect on the undisplaced mesh too is the input's own: no weight can remove
//!    it (weight 0 *is* the input), so it is not attenuated and is reported separately
//!    (`input_intersecting_pairs`). A final full scan confirms the result. Full scans skip the
//!    pairs inside planar patches, which cannot intersect (`guard_scan`).
//!
//! Before both, a flat-patch certificate (`guard_cert`) marks the vertices whose ray and the
//! triangles whose pair tests provably find nothing; only the rest is cast (on a BVH of what
//! those rays can reach) and tested (pairs of two flagged triangles, most of them cleared by the
//! premise-free filters of `guard_sep` before the exact test). Where conflicts are found,
//! the resolution rounds work on a BVH over the whole displaced mesh, as without the
//! certificate, and the final confirmation uses a fresh certificate of the attenuated field.
//!
//! Where no conflict is found no weight changes, so the output is bit-identical to the unguarded
//! stage.

use std::sync::atomic::{AtomicU32, Ordering};

use rayon::prelude::*;
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};
use solidtex_mesh::intersect::{mesh_triangles_intersect, self_intersections_among};
use solidtex_mesh::params::{InvalidParam, Validate, check_range};
use solidtex_mesh::{Aabb, Mesh, Progress, TriangleBvh, Vec3};

use crate::guard_cert::{Certificate, certify, certify_rays, flagged_pairs};
use crate::guard_fold::{new_folds, new_folds_among};
use crate::guard_scan::full_scan;
use crate::guard_sep::embedded_stars;
use crate::guard_wall::{Displaced, WallCheck, WallRay, rings, thicken_walls, thinnest_wall};
use crate::stage::{Field, Tally, displaced_position};

/// Rounds after `max_rounds` in which the offending region is zeroed outright (seeds to 0, the
/// falloff around them fully). Each such round sets every vertex of every new pair to weight 0,
/// and a new pair always has a displaced vertex (else it would be the input's own pair), so each
/// round flattens at least one more vertex: the rounds terminate. They are capped at
/// `ZERO_ROUNDS + MAX_EXTRA_ZERO_ROUNDS` only as a safety net, after which the whole field is
/// set to 0 (the input surface, which has no new pair).
pub(crate) const ZERO_ROUNDS: u32 = 4;
/// See [`ZERO_ROUNDS`].
pub(crate) const MAX_EXTRA_ZERO_ROUNDS: u32 = 256;
/// Weight factor at the centre of the kernel in an ordinary round.
pub(crate) const ROUND_FACTOR: f32 = 0.5;

/// Parameters of the print-ready guard (`texture.guard`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct GuardParams {
    /// Run the guard. Default `true`.
    #[serde(default = "default_enabled")]
    pub enabled: bool,
    /// Smallest gap (mm) the displaced surface may leave to a facing part of itself. Default
    /// `0.1 · max |f|` of the pattern.
    #[serde(default)]
    #[schemars(range(min = 0, max = 100))]
    pub min_gap: Option<f64>,
    /// Smallest wall thickness (mm) an inward displacement may leave. Default 0.8 (two FDM
    /// perimeters of a 0.4 mm nozzle).
    #[serde(default = "default_min_wall")]
    #[schemars(range(min = 0, max = 100))]
    pub min_wall: f64,
    /// Radius (mm) of the smooth weight reduction around an intersection. Default 3 × the mean
    /// edge length.
    #[serde(default)]
    #[schemars(range(min = 0, max = 100))]
    pub falloff: Option<f64>,
    /// Halving rounds before an offending region is set to weight 0. Default 8.
    #[serde(default = "default_max_rounds")]
    #[schemars(range(max = 64))]
    pub max_rounds: u32,
    /// Skip the rays and pair tests that the flat-patch certificate proves empty (same result,
    /// less work; see docs/textures.md). `false` runs the exact queries everywhere. Default
    /// `true`.
    #[serde(default = "default_enabled")]
    pub certificate: bool,
}

fn default_enabled() -> bool {
    true
}
fn default_min_wall() -> f64 {
    0.8
}
fn default_max_rounds() -> u32 {
    8
}

impl Default for GuardParams {
    fn default() -> Self {
        GuardParams {
            enabled: true,
            min_gap: None,
            min_wall: default_min_wall(),
            falloff: None,
            max_rounds: default_max_rounds(),
            certificate: true,
        }
    }
}

impl Validate for GuardParams {
    fn validate(&self) -> Result<(), InvalidParam> {
        if let Some(g) = self.min_gap {
            check_range("min_gap", g, 0.0, 100.0, "mm")?;
        }
        check_range("min_wall", self.min_wall, 0.0, 100.0, "mm")?;
        if let Some(f) = self.falloff {
            check_range("falloff", f, 0.0, 100.0, "mm")?;
        }
        check_range("max_rounds", self.max_rounds as f64, 0.0, 64.0, "rounds")
    }
}

/// What the guard did.
#[derive(Debug, Clone, Default, PartialEq, Serialize, JsonSchema)]
pub struct GuardReport {
    /// Whether the guard ran.
    pub enabled: bool,
    /// Vertices whose weight was lowered (by either pass).
    pub vertices_attenuated: usize,
    /// Largest relative attenuation `1 − m_after / m_before` (0 = none, 1 = flattened).
    pub max_attenuation: f32,
    /// Vertices capped by the wall-thickness rays, or lowered by their re-check on the displaced
    /// surface.
    pub wall_limited_vertices: usize,
    /// Vertices capped by the gap rays.
    pub gap_limited_vertices: usize,
    /// Intersecting triangle pairs after the ray pass, before resolution.
    pub intersecting_pairs_before: usize,
    /// Intersecting pairs left in the output that the guard caused or could not resolve (0).
    pub intersecting_pairs_after: usize,
    /// New folded edges after the ray caps, before resolution: edges whose two triangles turn
    /// back onto each other (unit normals' dot product below −0.9, an opening under 26°: a
    /// knife-edge fin) where the input's did not (`guard_fold`). The intersection rounds
    /// resolve them like pairs.
    pub folded_edges_before: usize,
    /// New folded edges left in the output (0).
    pub folded_edges_after: usize,
    /// Intersecting pairs left in the output whose two triangles intersect on the undisplaced
    /// input too: the input's own, which the texture neither caused nor can fix (the input is not
    /// print-ready). Only those the guard's scans reach (near displaced triangles) are counted;
    /// the `check` stage counts all.
    pub input_intersecting_pairs: usize,
    /// Thinnest wall (mm) of the output along the inward rays of pass 1b: from each displaced
    /// vertex along its `−n`, the distance to the first displaced triangle that the re-check
    /// counts as the wall's other side (the ray leaves the displaced solid there and the
    /// triangle's undisplaced face opposes one around the vertex, `guard_wall`); `None` when
    /// none is within `min_wall + max|f|`. Below `min_wall` where the input's own wall along the
    /// ray is thinner (the texture thins it by less than 1 % of `min_wall`), or where the
    /// re-check's rounds hit their cap or the intersection rounds after it thinned a wall again.
    /// Not in it: faces at 84° or more to the vertex's faces and direction (docs/textures.md,
    /// pass 1b); the rays the certificate skipped are in it where a wall can come within reach.
    pub min_wall_after: Option<f32>,
    /// Where `min_wall_after` was measured: the displaced vertex whose inward ray found that
    /// wall (mm; `None` with it), so a user can tell the input's own thin spot from the
    /// texture's.
    pub min_wall_after_at: Option<[f32; 3]>,
    /// Resolution rounds run.
    pub rounds: u32,
    /// Vertices whose ray the certificate could not skip (all displaced ones without it). A work
    /// counter, not an outcome: kept out of the serialized stage metrics (and the regression
    /// fixtures), like `triangles_scanned`.
    #[serde(skip)]
    #[schemars(skip)]
    pub rays_cast: usize,
    /// Triangles whose pairs the certificate could not rule out (all without it).
    #[serde(skip)]
    #[schemars(skip)]
    pub triangles_scanned: usize,
    /// The `min_gap`, `min_wall` and `falloff` used (mm).
    pub min_gap: f32,
    /// See `min_gap`.
    pub min_wall: f32,
    /// See `min_gap`.
    pub falloff: f32,
}

/// Runs both passes on `field` (weights lowered in place) and returns the displaced mesh.
/// `max_abs` is the pattern's bound of `|f|`, `mean_edge` the mesh's mean edge length (mm).
pub fn guard(
    mesh: &Mesh,
    field: &mut Field,
    params: &GuardParams,
    max_abs: f32,
    mean_edge: f32,
    progress: &dyn Progress,
) -> (Mesh, GuardReport) {
    let (out, report, _) = guard_counted(mesh, field, params, max_abs, mean_edge, progress);
    (out, report)
}

/// What [`guard_counted`] hands the stage besides the output and the report.
pub(crate) struct Counted {
    /// The number of vertices the bed clamp moves on the final field (the flag of
    /// `displaced_position`): taken from the certificate when its displacement is the output
    /// (no pair or fold found), counted otherwise.
    pub clamped: usize,
    /// The stage's tally of the output on the final field, when the certificate's displacement
    /// pass took it on the output's weights (`None`: the stage takes it).
    pub tally: Option<Tally>,
}

/// [`guard`], and what the stage reports from its passes ([`Counted`]).
pub(crate) fn guard_counted(
    mesh: &Mesh,
    field: &mut Field,
    params: &GuardParams,
    max_abs: f32,
    mean_edge: f32,
    progress: &dyn Progress,
) -> (Mesh, GuardReport, Counted) {
    // The certificate's ray reach (a displacement of at most `|f|` along each direction) needs
    // unit directions, as `Field` promises: checked in debug builds (the tests).
    debug_assert!(
        field.directions.iter().all(|d| {
            let l2 = d.length_squared();
            l2 == 0.0 || (l2 - 1.0).abs() < 1e-3
        }),
        "guard: a displacement direction is neither unit nor zero"
    );
    let mut report = GuardReport {
        enabled: true,
        min_gap: params.min_gap.map_or(0.1 * max_abs, |g| g as f32),
        min_wall: params.min_wall as f32,
        falloff: params.falloff.map_or(3.0 * mean_edge, |f| f as f32),
        ..GuardReport::default()
    };
    let original = field.weights.clone();
    let rays = Rays {
        max_abs,
        min_wall: report.min_wall,
        min_gap: report.min_gap,
    };
    let mut cert = params
        .certificate
        .then(|| certify_rays(mesh, field, &rays, progress));
    progress.phase("guard: build BVH", None);
    let bvh = match &cert {
        Some(c) => TriangleBvh::build_subset(mesh, &c.support),
        None => TriangleBvh::build_morton(mesh),
    };
    progress.phase("guard: wall thickness", Some(mesh.positions.len() as u64));
    let needed = cert.as_ref().map(|c| {
        (
            c.ray_needed.as_slice(),
            c.recheck.as_slice(),
            c.quiet.as_slice(),
        )
    });
    let walls = limit_by_wall_thickness(mesh, &bvh, field, &rays, mean_edge, needed, &mut report);
    progress.advance(mesh.positions.len() as u64);
    progress.phase("guard: walls on the displaced surface", None);
    let recheck = WallCheck {
        min_wall: report.min_wall,
        report_reach: report.min_wall + max_abs,
        falloff: report.falloff,
        max_rounds: params.max_rounds,
        mean_edge,
    };
    // The runs bound where the rays' vertices' triangles are (finite corners only).
    let ring_runs = cert
        .as_ref()
        .filter(|c| c.finite)
        .map(|c| c.runs.as_slice());
    let rings = rings(mesh, &walls, ring_runs);
    // The certificate's displaced positions as a mesh, built once (a copy of the triangles,
    // which the output needs anyway): pass 1b reads it, pass 2 takes it as its output.
    let mut displaced = cert
        .as_mut()
        .map(|c| Mesh::new(std::mem::take(&mut c.moved), mesh.triangles.clone()));
    // No cap: the certificate's displacement is the current one.
    let uncapped = report.wall_limited_vertices + report.gap_limited_vertices == 0;
    let moved = cert
        .as_ref()
        .zip(displaced.as_ref())
        .filter(|_| uncapped)
        .map(|(c, m)| Displaced {
            mesh: m,
            largest: c.largest,
        });
    let runs = cert.as_ref().map(|c| c.runs.as_slice());
    let thick = thicken_walls(mesh, field, &walls, &rings, &recheck, moved, runs);
    report.wall_limited_vertices += thick.lowered;
    // Capped weights change the lateral gradients the axis-plane patches rest on: certify the
    // pair tests again on the capped field (the reach only shrank; no rays are left to cast).
    // (`thick.changed` too: the certificate's displaced positions become the output below, so
    // any lowered weight must make them stale, whether or not a counter saw it.)
    if cert.is_some()
        && (thick.changed || report.wall_limited_vertices + report.gap_limited_vertices > 0)
    {
        let reach = cert.as_ref().map_or(0.0, |c| c.reach);
        let mut c = certify(mesh, field, reach, None, progress);
        if let Some(m) = displaced.as_mut() {
            m.positions = std::mem::take(&mut c.moved);
        }
        cert = Some(c);
    }
    // The certificate displaced every vertex by the current weights already: reuse that, with
    // the fold rule's candidates on it.
    let moved = cert.as_mut().zip(displaced).map(|(c, out)| Moved {
        out,
        largest: c.largest,
        fold_candidates: std::mem::take(&mut c.fold_candidates),
    });
    let certified = cert.as_ref().map(|c| (c.clamped, c.tally));
    let out = resolve_intersections(
        mesh,
        bvh,
        cert.as_ref(),
        moved,
        field,
        params.max_rounds,
        &mut report,
        progress,
    );
    // Only the caps of pass 1 (each counted), the re-check's rounds (`thick.changed`) and the
    // resolution rounds (only after a conflict) lower weights: without any, none is lower than
    // before and the comparison over every vertex is skipped (it would find none).
    let conflicts = report.intersecting_pairs_before + report.folded_edges_before;
    let capped = report.wall_limited_vertices + report.gap_limited_vertices > 0;
    if capped || thick.changed || conflicts > 0 {
        let (count, max_att) = original
            .par_iter()
            .zip(&field.weights)
            .filter(|(a, b)| b < a)
            .map(|(&a, &b)| (1usize, 1.0 - b / a))
            .reduce(|| (0, 0.0), |x, y| (x.0 + y.0, x.1.max(y.1)));
        report.vertices_attenuated = count;
        report.max_attenuation = max_att;
    }
    // Unchanged weights since the re-check's first measure: the output is what it measured.
    let thinnest = if !thick.changed && conflicts == 0 {
        thick.first_thinnest
    } else {
        progress.phase("guard: walls after", None);
        thinnest_wall(
            mesh,
            &out,
            field,
            &walls,
            &rings,
            recheck.report_reach,
            mean_edge,
        )
    };
    report.min_wall_after = thinnest.map(|(t, _)| t);
    report.min_wall_after_at = thinnest.map(|(_, v)| out.positions[v as usize].to_array());
    // No pair: the output is the certificate's displacement, on the same weights.
    let counted = match certified {
        Some((clamped, tally)) if conflicts == 0 => Counted {
            clamped,
            tally: Some(tally),
        },
        _ => Counted {
            clamped: (0..mesh.positions.len())
                .into_par_iter()
                .filter(|&v| displaced_position(mesh, field, v).1)
                .count(),
            tally: None,
        },
    };
    (out, report, counted)
}

/// The wall/gap rays of pass 1: which vertex casts one, in which direction, how far. Shared by
/// the pass and the certificate, which must bound exactly the segments the pass casts.
pub(crate) struct Rays {
    /// The pattern's bound of `|f|` (mm): how far the opposite side may come towards us.
    pub max_abs: f32,
    /// See [`GuardReport::min_wall`].
    pub min_wall: f32,
    /// See [`GuardReport::min_gap`].
    pub min_gap: f32,
}

/// One vertex's ray: along `dir` from the undisplaced vertex, up to `t_max`.
pub(crate) struct Ray {
    pub dir: Vec3,
    pub t_max: f32,
    /// `min_wall` (inward) or `min_gap` (outward).
    margin: f32,
    /// 1: wall (inward), 2: gap (outward).
    kind: u8,
    /// `|m·f|` (mm).
    a: f32,
}

impl Ray {
    /// Whether this is a wall ray (inward displacement), which pass 1b casts again.
    pub(crate) fn inward(&self) -> bool {
        self.kind == 1
    }
}

impl Rays {
    /// The reach `R` the certificate must cover for a vertex displaced by `d = m·f` along `n`
    /// (0 when it is not displaced): its wall/gap ray of pass 1 and twice its displacement (mm).
    #[inline]
    pub(crate) fn reach(&self, d: f32, n: Vec3) -> f32 {
        if d == 0.0 || n == Vec3::ZERO {
            return 0.0;
        }
        let margin = if d < 0.0 { self.min_wall } else { self.min_gap };
        (margin + d.abs() + self.max_abs).max(2.0 * d.abs())
    }

    /// The ray vertex `v` casts on the field's current weights (`None`: not displaced).
    /// Inlined: the run loop of `guard_runs::classify` calls it per corner (session 20: left to
    /// itself the compiler stopped inlining it there, 4 M instructions more on the scales cube).
    #[inline]
    pub(crate) fn ray(&self, field: &Field, v: usize) -> Option<Ray> {
        let d = field.weights[v] * field.heights[v];
        let n = field.directions[v];
        if d == 0.0 || n == Vec3::ZERO {
            return None;
        }
        let (dir, margin, kind) = if d < 0.0 {
            (-n, self.min_wall, 1u8)
        } else {
            (n, self.min_gap, 2u8)
        };
        let a = d.abs();
        Some(Ray {
            dir,
            t_max: margin + a + self.max_abs,
            margin,
            kind,
            a,
        })
    }
}

/// Pass 1: caps `|m·f|` by the wall thickness behind inward-moving vertices and by the gap in
/// front of outward-moving ones (rays on the undisplaced mesh `bvh`, see [`Rays`]). With
/// `needed` (the certificate's `ray_needed`, `recheck` and `quiet`), only the vertices marked
/// there cast a ray (the others are certified to hit nothing). Returns the inward rays cast
/// (except the uncapped ones of `quiet`, on which pass 1b's exit rule can accept no hit), and
/// those of `recheck` (certified to hit nothing here, but the far side may come within reach on
/// the displaced surface), by ascending vertex: the rays [`thicken_walls`] and
/// [`thinnest_wall`] cast again on the displaced surface.
pub(crate) fn limit_by_wall_thickness(
    mesh: &Mesh,
    bvh: &TriangleBvh,
    field: &mut Field,
    rays: &Rays,
    mean_edge: f32,
    needed: Option<(&[bool], &[u32], &[u32])>,
    report: &mut GuardReport,
) -> Vec<WallRay> {
    let eps = 1e-3 * mean_edge.max(1e-6);
    let w0 = &field.weights;
    // The opposite side's bound: it may move towards us by at most max|f| times its weight.
    let opposite = |tri: u32| {
        let t = mesh.triangles[tri as usize];
        rays.max_abs * t.iter().map(|&u| w0[u as usize]).fold(0.0f32, f32::max)
    };
    // The vertices that cast (all displaced ones without a certificate), ascending.
    let cast: Vec<u32> = (0..mesh.positions.len() as u32)
        .into_par_iter()
        .filter(|&v| needed.is_none_or(|r| r.0[v as usize]))
        .filter(|&v| rays.ray(field, v as usize).is_some())
        .collect();
    report.rays_cast = cast.len();
    // Per ray: the vertex, its cap factor and kind (0: not capped), and for an inward ray the
    // distance to the wall (infinite: none within reach).
    let caps: Vec<(u32, f32, u8, Option<f32>)> = cast
        .par_iter()
        .with_min_len(256)
        .filter_map(|&v| {
            let ray = rays.ray(field, v as usize)?;
            let Some((t, tri)) = first_foreign_hit(mesh, bvh, v, ray.dir, eps, ray.t_max) else {
                // No wall within reach of the input, but the other side of a wedge may still
                // come closer on the displaced surface: the re-check casts it again.
                return (ray.kind == 1).then_some((v, 1.0, 0, Some(f32::INFINITY)));
            };
            let (a, kind) = (ray.a, ray.kind);
            let o = opposite(tri);
            // Both sides take a share of the budget proportional to their displacement: the
            // two capped displacements sum to at most the budget.
            let allowed = (t - ray.margin).max(0.0) * a / (a + o);
            let hit = (kind == 1).then_some(t);
            Some(if allowed < a {
                (v, allowed / a, kind, hit)
            } else {
                (v, 1.0, 0, hit)
            })
        })
        .collect();
    let mut walls = Vec::new();
    for (v, factor, kind, hit) in caps {
        if kind != 0 {
            field.weights[v as usize] *= factor;
            if kind == 1 {
                report.wall_limited_vertices += 1;
            } else {
                report.gap_limited_vertices += 1;
            }
        }
        // A quiet ray (the certificate's `quiet`) would find nothing pass 1b counts; a capped
        // one stays (pass 1b's count of lowered vertices leaves out those pass 1 capped).
        let quiet = |v: u32| kind == 0 && needed.is_some_and(|r| r.2.binary_search(&v).is_ok());
        if let Some(t) = hit.filter(|_| !quiet(v)) {
            walls.push(WallRay {
                vertex: v,
                t,
                capped: kind != 0,
            });
        }
    }
    // The re-checked rays: what the cast would have returned (no hit within reach), on the
    // weights certified (pass 1 caps only cast vertices).
    let recheck = needed.map_or(&[][..], |r| r.1);
    if !recheck.is_empty() {
        walls.extend(recheck.iter().map(|&v| WallRay {
            vertex: v,
            t: f32::INFINITY,
            capped: false,
        }));
        walls.par_sort_unstable_by_key(|w| w.vertex);
    }
    walls
}

/// First hit of the ray from vertex `v` along `dir` within `(eps, t_max]`, skipping triangles
/// incident to `v` (its own 1-ring, which the ray may graze at `t ≈ 0`).
pub(crate) fn first_foreign_hit(
    mesh: &Mesh,
    bvh: &TriangleBvh,
    v: u32,
    dir: Vec3,
    eps: f32,
    t_max: f32,
) -> Option<(f32, u32)> {
    let origin = mesh.positions[v as usize];
    let mut t_min = eps;
    for _ in 0..8 {
        let hit = bvh.ray_cast(origin, dir, t_min, t_max)?;
        if !mesh.triangles[hit.triangle as usize].contains(&v) {
            return Some((hit.t, hit.triangle));
        }
        t_min = hit.t;
    }
    None
}

/// Every vertex displaced by the current weights, as the certificate computed it: the output's
/// positions, their largest displacement (`max |p' − p|`, the same measure as
/// [`resolve_intersections`]'s) and the fold rule's candidates on them (`guard_fold`).
pub(crate) struct Moved {
    /// The displaced mesh (the positions, on the input's triangles).
    pub out: Mesh,
    pub largest: f32,
    pub fold_candidates: Vec<u32>,
}

/// Pass 2: applies `field`, then lowers weights around intersecting pairs until none remain
/// (see the module docs). `bvh` is the undisplaced mesh's BVH (over `cert`'s ray support when
/// given); it is refitted to the output, or replaced by a full one when conflicts are found.
/// With a certificate, the first scan tests only pairs of flagged triangles (`guard_join`).
/// `moved`: the displaced positions on the current weights and what comes with them, when the
/// certificate computed them already.
#[allow(clippy::too_many_arguments)]
pub(crate) fn resolve_intersections(
    mesh: &Mesh,
    mut bvh: TriangleBvh,
    cert: Option<&Certificate>,
    moved: Option<Moved>,
    field: &mut Field,
    max_rounds: u32,
    report: &mut GuardReport,
    progress: &dyn Progress,
) -> Mesh {
    progress.phase("guard: apply", None);
    // `moved`: the displaced positions on the current weights, when already computed.
    let (mut out, largest, candidates) = match moved {
        Some(m) => (m.out, Some(m.largest), Some(m.fold_candidates)),
        None => (
            Mesh::new(
                (0..mesh.positions.len())
                    .into_par_iter()
                    .map(|v| displaced_position(mesh, field, v).0)
                    .collect(),
                mesh.triangles.clone(),
            ),
            None,
            None,
        ),
    };
    // Largest displacement: a vertex within ρ of a seed's undisplaced position is displaced to
    // within ρ + reach of it, so the one (refitted) BVH answers the neighbourhood queries.
    let reach = largest.unwrap_or_else(|| {
        (0..mesh.positions.len())
            .into_par_iter()
            .map(|v| out.positions[v].distance(mesh.positions[v]))
            .reduce(|| 0.0, f32::max)
    });
    // The certificate holds if no vertex moved farther than it assumed (the bed clamp could).
    let cert = cert.filter(|c| 2.0 * reach <= c.reach && 2.0 * reach <= c.pair_reach);
    // The confirmation scan after the rounds may use a fresh certificate of the same reach.
    let cert_reach = cert.map(|c| c.reach);
    let full = bvh.triangle_count() == mesh.triangles.len();
    progress.phase("guard: self-intersections", None);
    // `bvh` (the rays' one, over the undisplaced mesh) describes `out` only once refitted.
    let mut refitted = false;
    let mut pairs = match cert {
        Some(c) => {
            report.triangles_scanned = c.flagged.len();
            // A certified triangle intersects nothing, so only pairs of two flagged triangles
            // are tested.
            let stars = embedded_stars(&out, &field.directions, &c.flagged);
            progress.phase("guard: pair tests", None);
            flagged_pairs(&out, &c.flagged, &stars)
        }
        None => {
            if full {
                bvh.refit(&out);
            } else {
                bvh = TriangleBvh::build_morton(&out);
            }
            refitted = true;
            report.triangles_scanned = mesh.triangles.len();
            full_scan(mesh, &out, field, &bvh)
        }
    };
    report.intersecting_pairs_before = pairs.len();
    progress.phase("guard: folds", None);
    let mut folds = match candidates {
        Some(c) => new_folds_among(mesh, &out, &field.directions, &c),
        None => new_folds(mesh, &out, &field.directions),
    };
    report.folded_edges_before = folds.len();
    if pairs.is_empty() && folds.is_empty() {
        return out;
    }
    progress.phase("guard: resolution rounds", None);
    // Rounds need neighbourhoods and re-checks anywhere: a BVH over the whole displaced mesh.
    if bvh.triangle_count() != mesh.triangles.len() {
        bvh = TriangleBvh::build_morton(&out);
    } else if !refitted {
        bvh.refit(&out);
    }
    let mut local = false;
    let mut rounds = 0;
    let (active, input, folded) = loop {
        let (input, mut active) = split_input_pairs(mesh, &out, &pairs);
        if active.is_empty() && folds.is_empty() && local {
            // Local re-checks only see pairs touching changed triangles: confirm with a full scan.
            progress.phase("guard: confirmation scan", None);
            pairs = confirmation_scan(mesh, &out, field, &bvh, cert_reach, progress);
            folds = new_folds(mesh, &out, &field.directions);
            progress.phase("guard: resolution rounds", None);
            local = false;
            continue;
        }
        if active.is_empty() && folds.is_empty() {
            break (0, input.len(), 0);
        }
        if rounds >= max_rounds + ZERO_ROUNDS + MAX_EXTRA_ZERO_ROUNDS {
            // Safety net (not reached in practice: every zero round flattens at least one more
            // vertex): the undisplaced surface has no pair the input lacks.
            field.weights.par_iter_mut().for_each(|w| *w = 0.0);
            out = mesh.clone();
            bvh.refit(&out);
            pairs = full_scan(mesh, &out, field, &bvh);
            let (input, active) = split_input_pairs(mesh, &out, &pairs);
            // The input itself: no new fold.
            break (active.len(), input.len(), 0);
        }
        let strength = if rounds < max_rounds {
            ROUND_FACTOR
        } else {
            1.0
        };
        // A fold is seeded like a pair: the corners of its two triangles. A new fold has a
        // displaced corner (weight 0 everywhere on it would be the input's dihedral), so the
        // zero rounds end for folds for the same reason as for pairs.
        active.append(&mut folds);
        let changed = attenuate(mesh, &bvh, field, &active, report.falloff, reach, strength);
        let affected = reapply(mesh, field, &mut out, &changed);
        bvh.refit(&out);
        pairs = self_intersections_among(&out, &bvh, &affected);
        folds = new_folds(mesh, &out, &field.directions);
        local = true;
        rounds += 1;
    };
    report.intersecting_pairs_after = active;
    report.folded_edges_after = folded;
    report.input_intersecting_pairs = input;
    report.rounds = rounds;
    out
}

/// All intersecting pairs of `out` (the displacement by `field`'s current weights; `bvh` over the
/// whole of it), for the confirmation after the rounds. With `cert_reach` (the guard runs with the
/// certificate), the pair part of the certificate is computed again on the attenuated field (the
/// lowered weights change the lateral gradients the axis-plane patches rest on) and only the
/// flagged triangles are tested, as in the first scan; otherwise, or when the displacement
/// exceeds what it assumed, the full scan.
fn confirmation_scan(
    mesh: &Mesh,
    out: &Mesh,
    field: &Field,
    bvh: &TriangleBvh,
    cert_reach: Option<f32>,
    progress: &dyn Progress,
) -> Vec<[u32; 2]> {
    let Some(reach) = cert_reach else {
        return full_scan(mesh, out, field, bvh);
    };
    let cert = certify(mesh, field, reach, None, progress);
    progress.phase("guard: confirmation scan", None);
    let moved = (0..mesh.positions.len())
        .into_par_iter()
        .map(|v| out.positions[v].distance(mesh.positions[v]))
        .reduce(|| 0.0, f32::max);
    if 2.0 * moved > cert.reach || 2.0 * moved > cert.pair_reach {
        return full_scan(mesh, out, field, bvh);
    }
    let stars = embedded_stars(out, &field.directions, &cert.flagged);
    flagged_pairs(out, &cert.flagged, &stars)
}

/// Splits intersecting pairs of the displaced mesh `out` into the input's own (the same two
/// triangles intersect on the undisplaced `mesh` too: no weight can remove them, since weight 0
/// *is* the input) and the new ones the texture made (the guard must resolve them).
fn split_input_pairs(
    mesh: &Mesh,
    out: &Mesh,
    pairs: &[[u32; 2]],
) -> (Vec<[u32; 2]>, Vec<[u32; 2]>) {
    let is_static = |t: u32| {
        mesh.triangles[t as usize]
            .iter()
            .all(|&u| out.positions[u as usize] == mesh.positions[u as usize])
    };
    pairs.par_iter().partition(|p| {
        (is_static(p[0]) && is_static(p[1])) || mesh_triangles_intersect(mesh, p[0], p[1])
    })
}

/// Lowers the weights of the vertices within `falloff` (undisplaced distance) of any vertex of
/// the offending pairs: `m ← m · (1 − strength·k(ρ/falloff))`, `k(x) = (1 − x²)²`, taking the
/// strongest reduction over all seeds (continuous, no step). Seeds themselves get
/// `1 − strength`. `bvh` describes the displaced mesh, whose vertices are at most `reach` from
/// their undisplaced positions. Returns the vertices whose weight changed, sorted.
fn attenuate(
    mesh: &Mesh,
    bvh: &TriangleBvh,
    field: &mut Field,
    pairs: &[[u32; 2]],
    falloff: f32,
    reach: f32,
    strength: f32,
) -> Vec<u32> {
    let seeds: Vec<u32> = pairs
        .iter()
        .flat_map(|p| p.iter().flat_map(|&t| mesh.triangles[t as usize]))
        .collect();
    lower_around(mesh, bvh, field, seeds, falloff, reach, strength)
}

/// [`attenuate`] around the vertices `seeds` (any order, duplicates allowed).
pub(crate) fn lower_around(
    mesh: &Mesh,
    bvh: &TriangleBvh,
    field: &mut Field,
    mut seeds: Vec<u32>,
    falloff: f32,
    reach: f32,
    strength: f32,
) -> Vec<u32> {
    seeds.par_sort_unstable();
    seeds.dedup();
    let r = falloff.max(0.0);
    // The strongest kernel value per vertex, in one slot per vertex: a list of (vertex, k) per
    // seed and neighbour grew with seeds × the vertices within the radius (audit15 C2: 809 MB
    // for a 30 mm falloff on a 137 k-triangle box). Kernel values are in [0, 1], whose `f32`
    // bit patterns order like the integers, so an integer maximum keeps the largest.
    let best: Vec<AtomicU32> = (0..mesh.positions.len())
        .map(|_| AtomicU32::new(0))
        .collect();
    let raise = |u: u32, k: f32| {
        best[u as usize].fetch_max(k.to_bits(), Ordering::Relaxed);
    };
    seeds.par_iter().for_each(|&s| {
        raise(s, 1.0);
        if r > 0.0 {
            let c = mesh.positions[s as usize];
            let e = Vec3::splat(r + reach);
            let aabb = Aabb {
                min: c - e,
                max: c + e,
            };
            bvh.for_each_in_aabb(&aabb, |t| {
                for u in mesh.triangles[t as usize] {
                    let x = mesh.positions[u as usize].distance(c) / r;
                    if x < 1.0 {
                        raise(u, (1.0 - x * x) * (1.0 - x * x));
                    }
                }
            });
        }
    });
    let mut changed = Vec::new();
    for (u, k) in best.iter().enumerate() {
        let k = f32::from_bits(k.load(Ordering::Relaxed));
        if k == 0.0 {
            continue;
        }
        let w = &mut field.weights[u];
        let new = *w * (1.0 - strength * k);
        if new < *w {
            *w = new;
            changed.push(u as u32);
        }
    }
    changed
}

/// Recomputes the positions of `changed` vertices in `out`; returns the triangles incident to
/// them (the only ones whose intersections can have changed).
fn reapply(mesh: &Mesh, field: &Field, out: &mut Mesh, changed: &[u32]) -> Vec<u32> {
    let mut flag = vec![false; mesh.positions.len()];
    for &u in changed {
        out.positions[u as usize] = displaced_position(mesh, field, u as usize).0;
        flag[u as usize] = true;
    }
    (0..mesh.triangles.len() as u32)
        .into_par_iter()
        .filter(|&t| mesh.triangles[t as usize].iter().any(|&u| flag[u as usize]))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use solidtex_mesh::intersect::self_intersections;
    use solidtex_mesh::{NoProgress, primitives};

    /// A 5 mm box on a 25-cell grid whose bottom face starts below the bed (`z = 0.05`), moved
    /// along radial directions by heights of both signs, with `weight(vertex)`.
    fn box_below_the_bed(weight: impl Fn(usize) -> f32) -> (Mesh, Field) {
        let mesh = primitives::box_mesh(Vec3::ZERO, Vec3::splat(5.0), 25);
        let field = Field {
            directions: mesh
                .positions
                .iter()
                .map(|p| (*p - Vec3::splat(2.5)).normalize())
                .collect(),
            heights: mesh
                .positions
                .iter()
                .map(|p| 0.25 * (4.0 * p.x).sin() * (3.0 * p.y).cos())
                .collect(),
            weights: (0..mesh.positions.len()).map(weight).collect(),
            bed_z: Some(0.05),
        };
        (mesh, field)
    }

    /// The clamped-vertex count the guard hands to the stage equals a recount on the final field
    /// (`displaced_position`'s flag), with and without the certificate, on a box whose bottom
    /// face starts below the bed: its vertices moving down (radial directions) are clamped,
    /// some moving up end above the bed and are not. No conflict, so the certified run takes the
    /// count from the certificate.
    #[test]
    fn clamped_count_matches_a_recount() {
        let (mesh, field) = box_below_the_bed(|_| 1.0);
        let n = mesh.positions.len();
        for certificate in [true, false] {
            let mut f = field.clone();
            let params = GuardParams {
                certificate,
                ..GuardParams::default()
            };
            let (out, report, counted) =
                guard_counted(&mesh, &mut f, &params, 0.25, 0.2, &NoProgress);
            let clamped = counted.clamped;
            let recount = (0..n)
                .filter(|&v| displaced_position(&mesh, &f, v).1)
                .count();
            assert_eq!(report.intersecting_pairs_before, 0, "{report:?}");
            assert!(clamped > 0);
            assert_eq!(clamped, recount, "certificate {certificate}");
            // Some bottom vertices rose above the bed on their own (not clamped).
            let risen = (0..n)
                .filter(|&v| mesh.positions[v].z < 0.05 && out.positions[v].z > 0.05)
                .count();
            assert!(risen > 0);
        }
    }

    /// The stage's tally the guard hands over (from the certificate's displacement pass, whose
    /// positions are the output when nothing conflicts) equals `stage::tally` of the output on
    /// the final field: on the box of `clamped_count_matches_a_recount` with masked, blended
    /// and full weights and heights of both signs (bed clamp included). Without the
    /// certificate there is none (the stage counts). Fails if the pass counts a figure
    /// differently.
    #[test]
    fn certified_tally_matches_a_recount() {
        let (mesh, field) = box_below_the_bed(|v| match v % 5 {
            0 => 0.0,
            1 => 0.5,
            2 => 0.25,
            _ => 1.0,
        });
        let figures = |t: &Tally| {
            (
                t.displaced,
                t.masked,
                t.blended,
                (t.min_d + 0.0).to_bits(),
                (t.max_d + 0.0).to_bits(),
            )
        };
        for certificate in [true, false] {
            let mut f = field.clone();
            let params = GuardParams {
                certificate,
                ..GuardParams::default()
            };
            let (out, report, counted) =
                guard_counted(&mesh, &mut f, &params, 0.25, 0.2, &NoProgress);
            assert_eq!(report.intersecting_pairs_before, 0, "{report:?}");
            let recount = crate::stage::tally(&mesh, &out, &f);
            assert!(recount.masked > 0 && recount.blended > 0 && recount.displaced > 0);
            assert!(recount.min_d < 0.0 && recount.max_d > 0.0);
            match counted.tally {
                Some(t) => {
                    assert!(certificate);
                    assert_eq!(figures(&t), figures(&recount));
                }
                None => assert!(!certificate),
            }
        }
    }

    /// Pass 2 alone (no ray caps to keep the sides apart, no halving rounds) on two boxes that
    /// cross at a shallow angle — the input's own intersections, which a bumpy texture moves
    /// around. It must end with no pair the input lacks (independent exact count) and report
    /// the rest as the input's.
    #[test]
    fn zero_rounds_end_with_only_the_inputs_pairs() {
        let a = primitives::box_mesh(Vec3::ZERO, Vec3::splat(8.0), 40);
        let (sin, cos) = 1f32.to_radians().sin_cos();
        let shift = Vec3::new(2.1, 0.3, 7.8);
        let mut mesh = a.clone();
        let base = a.positions.len() as u32;
        mesh.positions.extend(
            a.positions
                .iter()
                .map(|p| Vec3::new(p.x, p.y * cos - p.z * sin, p.y * sin + p.z * cos) + shift),
        );
        mesh.triangles
            .extend(a.triangles.iter().map(|t| t.map(|v| v + base)));
        let centre = |v: usize| {
            if (v as u32) < base {
                Vec3::splat(4.0)
            } else {
                let c = Vec3::splat(4.0);
                Vec3::new(c.x, c.y * cos - c.z * sin, c.y * sin + c.z * cos) + shift
            }
        };
        let n = mesh.positions.len();
        let mut field = Field {
            directions: (0..n)
                .map(|v| (mesh.positions[v] - centre(v)).normalize())
                .collect(),
            heights: mesh
                .positions
                .iter()
                .map(|p| 0.8 * (3.0 * p.x).sin() * (3.0 * p.y).cos())
                .collect(),
            weights: vec![1.0; n],
            bed_z: None,
        };
        let input: std::collections::HashSet<[u32; 2]> =
            self_intersections(&mesh).into_iter().collect();
        assert!(!input.is_empty());
        let mut report = GuardReport {
            falloff: 0.3,
            ..GuardReport::default()
        };
        let bvh = TriangleBvh::build_morton(&mesh);
        let out = resolve_intersections(
            &mesh,
            bvh,
            None,
            None,
            &mut field,
            0,
            &mut report,
            &NoProgress,
        );
        let pairs = self_intersections(&out);
        let new = pairs.iter().filter(|p| !input.contains(*p)).count();
        assert_eq!(new, 0, "{report:?}");
        assert_eq!(report.intersecting_pairs_after, 0, "{report:?}");
        assert!(report.input_intersecting_pairs > 0, "{report:?}");
        assert!(report.intersecting_pairs_before > 0, "{report:?}");
        // Not all flattened: the far side of box a keeps its texture.
        assert!(field.weights.iter().filter(|&&w| w == 1.0).count() > n / 4);
    }
}

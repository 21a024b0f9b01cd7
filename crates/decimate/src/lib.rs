//! solidtex quadric edge-collapse decimation with a certified geometric tolerance.
//!
//! [`decimate`] reduces a mesh by Garland–Heckbert quadric edge collapses (SIGGRAPH 1997) in a
//! priority queue, under a guarantee: the two-sided Hausdorff distance between the output and
//! the input is at most [`DecimateParams::tolerance`]. The guarantee is kept by a conservative
//! bound tracked on samples during the collapses (see `docs/decimate.md`) and verified
//! afterwards by [`hausdorff()`], whose measured value is the report's `max_deviation`.
//! Topology is never damaged: link condition, bounded normal rotation, no folds, minimum triangle
//! quality, sharp features and boundaries kept, no new self-intersections.
//!
//! Main items: [`DecimateParams`], [`decimate`], [`DecimateReport`], [`DecimateError`],
//! [`hausdorff()`] and [`HausdorffReport`].

mod collapse;
mod fast;
mod geom;
mod lazy_bvh;
mod measure;
mod params;
mod prefetch;
mod quadric;
mod queue;
mod surface;
mod table;

use serde::Serialize;
use solidtex_mesh::adjacency::EdgeTable;
use solidtex_mesh::bvh::TriangleBvh;
use solidtex_mesh::intersect::{count_self_intersections, self_intersections_with_edges};
use solidtex_mesh::order::spatially_ordered;
use solidtex_mesh::params::{InvalidParam, Validate};
use solidtex_mesh::topology::analyze;
use solidtex_mesh::{Mesh, Progress};

pub use collapse::Rejected;
use lazy_bvh::LazyBvh;
pub use params::DecimateParams;
pub use solidtex_mesh::hausdorff::{HausdorffReport, for_each_sample, hausdorff, hausdorff_with};

/// Which simplifier produced the output.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Mode {
    /// The certified quadric decimator of this crate.
    Quadric,
    /// meshoptimizer's simplifier, verified by this crate's measurement and checks.
    Meshopt,
}

/// What a decimation achieved.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct DecimateReport {
    /// Triangles of the input (those with a repeated vertex included, which the stage drops:
    /// they have no area).
    pub triangles_in: usize,
    /// Triangles of the output.
    pub triangles_out: usize,
    /// Fraction of the triangles removed, `1 − out / in`.
    pub reduction: f64,
    /// The tolerance asked for, mm.
    pub tolerance: f64,
    /// Measured two-sided Hausdorff distance between output and input, mm: input vertices,
    /// edge midpoints and centroids against the output, output vertices and a lattice every
    /// 3.5 × the tolerance against the input: the exact maximum over those samples (up to
    /// `1e-9 ×` the tolerance and `f32` roundings).
    pub max_deviation: f64,
    /// Root mean square of the measured sample distances, mm: of upper bounds (each the
    /// distance to a nearest or locally nearest triangle, or the exact distance of a sample
    /// searched for the maximum) over the vertices of both meshes and the output's centroids,
    /// never above `max_deviation`; in fast mode the exact RMS of all samples.
    pub rms_deviation: f64,
    /// Largest measured distance from the input to the output, mm.
    pub deviation_input_to_output: f64,
    /// Largest measured distance from the output to the input, mm.
    pub deviation_output_to_input: f64,
    /// The conservative bound tracked during the collapses over all tracked samples, mm.
    pub bound: f64,
    /// Edge collapses performed.
    pub collapses: u64,
    /// Collapses rejected, by rule.
    pub rejected: Rejected,
    /// Which simplifier produced the output.
    pub mode: Mode,
    /// Decimation passes run (a pass is repeated with a tighter internal budget or frozen
    /// regions if its measured result misses the tolerance or has new self-intersections).
    pub attempts: u32,
    /// Whether the output is closed and manifold (true whenever the input was).
    pub watertight: bool,
    /// Intersecting triangle pairs in the output (0 unless the input had some).
    pub self_intersections: usize,
    /// What a user should know about how the result came about (e.g. `fast` fell back to the
    /// quadric decimator).
    pub warnings: Vec<String>,
}

/// Why a decimation failed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum DecimateError {
    /// A parameter is out of range.
    #[error("invalid decimate parameter: {0}")]
    InvalidParams(#[from] InvalidParam),
    /// Every pass missed the tolerance when measured (not expected: the tracked bound keeps a
    /// margin); the best measured deviation is given.
    #[error(
        "measured deviation {measured:.3e} mm (input to output {input_to_output:.3e}, output to \
         input {output_to_input:.3e}) exceeds the tolerance {} mm after {attempts} passes",
        *tolerance as f32
    )]
    ToleranceNotMet {
        /// Measured deviation of the last pass, mm.
        measured: f64,
        /// Its input → output part, mm.
        input_to_output: f64,
        /// Its output → input part, mm.
        output_to_input: f64,
        /// Requested tolerance, mm.
        tolerance: f64,
        /// Passes run.
        attempts: u32,
    },
    /// The tolerance is below the spacing of `f32` coordinates where the part lies and the part
    /// has a face off the axis planes: a moved vertex lands on that grid, off such a face, so
    /// no decimation can hold it (audit25 F3: 1e-9 mm on the pulley ran four passes, 23 s, and
    /// failed at 5.8e-7 mm). Refused before any collapse.
    #[error(
        "the tolerance {} mm is below the spacing of `f32` coordinates where the part lies \
         (about {spacing:.2e} mm, up to {far:.0} mm from the origin), and the part has faces off \
         the axis planes, where a moved vertex cannot land within it: no decimation can be held \
         to it; a tolerance of at least {:.2e} mm holds",
        // The value as written (1e-9, not its `f64` expansion 0.0000000009999999717…).
        *tolerance as f32,
        10.0 * spacing
    )]
    BelowCoordinateSpacing {
        /// Requested tolerance, mm.
        tolerance: f64,
        /// The `f32` spacing at the part's largest coordinate magnitude, mm.
        spacing: f64,
        /// That magnitude, mm.
        far: f64,
    },
    /// The output would have self-intersections or topology defects that the input did not have.
    #[error("decimation could not avoid new defects after {attempts} passes: {defect}")]
    NewDefects {
        /// What is wrong with the best output.
        defect: String,
        /// Passes run.
        attempts: u32,
    },
}

/// [`DecimateError::BelowCoordinateSpacing`] when it applies: a tolerance below the `f32`
/// spacing at the part's largest coordinate, on a part with a triangle whose corners share no
/// coordinate exactly (off every axis plane). A part made only of axis-plane faces holds any
/// tolerance (collapses within a plane keep its coordinate: the 20 mm cube decimates at 1e-9 mm
/// with a deviation of 5e-15; review of session 25), so it is not refused.
fn refuse_below_coordinate_spacing(mesh: &Mesh, tol: f64) -> Result<(), DecimateError> {
    use rayon::prelude::*;
    let far = mesh
        .positions
        .par_iter()
        .map(|p| p.abs().max_element())
        .reduce(|| 0.0, f32::max) as f64;
    let spacing = solidtex_mesh::extent::f32_spacing(far);
    if tol >= spacing {
        return Ok(());
    }
    let off_axis_planes = mesh.triangles.par_iter().any(|&t| {
        let [a, b, c] = t.map(|v| mesh.positions[v as usize]);
        !(0..3).any(|k| a[k] == b[k] && a[k] == c[k])
    });
    if off_axis_planes {
        Err(DecimateError::BelowCoordinateSpacing {
            tolerance: tol,
            spacing,
            far,
        })
    } else {
        Ok(())
    }
}

/// Passes of the quadric decimator before giving up.
const MAX_ATTEMPTS: u32 = 4;
/// Triangles per chunk of the first pass (`collapse::chunks`): meshes with fewer than twice as
/// many run in one piece. Small enough that a chunk's working set (its input surface, corner
/// table, quadrics, samples and queue: about 6 MB) stays in the last-level cache while its queue
/// visits it in cost order, i.e. all over the chunk (with 250 k, about 50 MB, many steps of a
/// walk or march waited for memory), and that the allocator reuses its arrays for the next
/// chunk instead of fresh pages. On the 0.05 mm bench cube, two threads (docs/decimate.md,
/// session 15): the collapse phase to 35 % took 0.70× the CPU; smaller chunks leave more
/// collapses to the joined loop around the cuts, which runs on the whole mesh.
const CHUNK_TRIANGLES: usize = 32_768;
/// Share of the tolerance the tracked bound may use on the first pass; the rest covers the
/// interpolation between samples.
const FIRST_BUDGET: f64 = 0.85;

/// Decimates `mesh` within `params.tolerance` (two-sided Hausdorff distance, mm).
///
/// The tracked bound keeps every tracked sample within a budget below the tolerance; the result
/// is then measured with [`hausdorff`] and checked for watertightness and self-intersections. A
/// pass that misses is repeated with a smaller budget (or with the offending regions frozen), so
/// an `Ok` result always has a measured `max_deviation ≤ tolerance`.
pub fn decimate(
    mesh: &Mesh,
    params: &DecimateParams,
    progress: &dyn Progress,
) -> Result<(Mesh, DecimateReport), DecimateError> {
    params.validate()?;
    refuse_below_coordinate_spacing(mesh, params.tolerance as f64)?;
    // Every pass walks the mesh by adjacency: with triangles and vertices in Morton order those
    // walks stay in cache (measured: 27 % less CPU on a remeshed, textured cube whose planar
    // remesh left its triangles in patch order). A pure permutation: the same surface.
    let mut ordered = spatially_ordered(mesh);
    // A triangle with a repeated vertex is a segment or a point, no part of the surface
    // (`analyze` leaves it out of every edge and fan). In the corner table it would add
    // half-edges to the edge it lies on, leaving that edge without twins and the fans of its
    // ends split; dropped, the surface is the same and a watertight input's table is closed.
    ordered
        .triangles
        .retain(|&[a, b, c]| a != b && b != c && c != a);
    let n_in = mesh.triangles.len();
    let mesh = &ordered;
    let target = target_triangles(n_in, params);
    let tol = params.tolerance as f64;
    let mut warnings = Vec::new();
    if params.fast {
        // The fast mode measures every sample of meshopt's results with the input's BVH (the
        // SAH build, for its faster queries). Dropped before a fallback: the certified stage
        // below is then the one `fast` off runs (audit17 E14: the fallback once skipped the
        // chunked first pass and gave another output).
        let (bvh, input) = rayon::join(|| TriangleBvh::build(mesh), || collapse::Input::new(mesh));
        let input_bvh = LazyBvh::built(mesh, bvh);
        let stage = Stage::new(mesh, &input, &input_bvh, params, target);
        match fast::run(mesh, target, &stage.verify, stage.input_closed, progress) {
            Ok((out, r)) => return Ok((out, counted_from(n_in, r))),
            Err(miss) => warnings.push(miss.warning(stage.verify.tol)),
        }
    }
    // The input's BVH serves only the measure's few exact searches and the failure paths, and
    // is built (in Morton order, ~2.7× cheaper) only if one of them needs it (`lazy_bvh`).
    let s = settings(params, tol, target, FIRST_BUDGET, false);
    let (input, first) = collapse::chunks::run(mesh, s, CHUNK_TRIANGLES, progress);
    let input_bvh = LazyBvh::new(mesh);
    let stage = Stage::new(mesh, &input, &input_bvh, params, target);
    stage.certified(Some(first), progress).map(|(out, r)| {
        let mut r = counted_from(n_in, r);
        r.warnings.extend(warnings);
        (out.mesh, r)
    })
}

/// The report with the triangles of the caller's input (dropped degenerate ones included).
fn counted_from(triangles_in: usize, r: DecimateReport) -> DecimateReport {
    DecimateReport {
        triangles_in,
        reduction: reduction(triangles_in, r.triangles_out),
        ..r
    }
}

/// The settings of a collapse pass with the given share of the tolerance as its budget.
fn settings(
    params: &DecimateParams,
    tol: f64,
    target: usize,
    budget: f64,
    careful: bool,
) -> collapse::Settings {
    collapse::Settings {
        tol_in2: (budget * tol).powi(2),
        tol_out2: (budget * tol).powi(2),
        cos_feature: (params.feature_angle as f64).to_radians().cos(),
        cos_rotation: (params.max_normal_rotation as f64).to_radians().cos(),
        min_quality: params.min_quality as f64,
        sample_spacing: out_spacing(tol) as f64,
        target_triangles: target,
        bed_lock: params.bed_lock,
        careful,
    }
}

/// Spacing of the output samples the collapses track, mm: between samples `5·tol` apart a
/// surface of curvature κ sags by κ·(5·tol)²/8, a few % of tol for the curvatures a
/// tolerance-bound decimation keeps (and half the edge of the 0.1 mm remeshes).
fn out_spacing(tol: f64) -> f32 {
    (5.0 * tol) as f32
}

/// One decimation problem: an (ordered) input with what every pass reads of it.
pub(crate) struct Stage<'a> {
    pub mesh: &'a Mesh,
    pub input: &'a collapse::Input,
    pub input_bvh: &'a LazyBvh<'a>,
    pub params: &'a DecimateParams,
    pub tol: f64,
    pub target: usize,
    /// Whether the input is watertight (then the output must be).
    pub input_closed: bool,
    pub verify: Verifier<'a>,
}

impl<'a> Stage<'a> {
    pub(crate) fn new(
        mesh: &'a Mesh,
        input: &'a collapse::Input,
        input_bvh: &'a LazyBvh<'a>,
        params: &'a DecimateParams,
        target: usize,
    ) -> Self {
        let tol = params.tolerance as f64;
        // A watertight input must give a watertight output. Closed (every edge has exactly one
        // twin in the corner table: two triangles, opposite directions) implies watertight, and
        // settles it for the usual input without `analyze` of the whole input (5 % of the
        // stage's CPU on the 0.1 mm scales cube). An input with an inconsistently wound
        // triangle is not closed in that sense but may still be watertight: then the whole
        // analysis decides (triangles with a repeated vertex are already gone).
        let input_closed = input.table.is_closed() || analyze(mesh).watertight;
        // The measure samples the input at every vertex, edge midpoint and centroid (the tracked
        // bound follows vertices and edge midpoints), and the output more densely than the
        // tracked bound does.
        let verify = Verifier {
            input: mesh,
            input_bvh,
            spacing: 0.7 * out_spacing(tol),
            tol,
        };
        Stage {
            mesh,
            input,
            input_bvh,
            params,
            tol,
            target,
            input_closed,
            verify,
        }
    }

    /// Whether the input has intersecting triangle pairs.
    pub(crate) fn input_intersects(&self) -> bool {
        count_self_intersections(self.mesh, self.input_bvh.get(), Some(1)) > 0
    }

    /// The certified decimator: passes of the collapse loop (the first one given, or run here),
    /// each measured and checked, until one meets the tolerance without new defects.
    pub(crate) fn certified(
        &self,
        mut first: Option<collapse::Outcome>,
        progress: &dyn Progress,
    ) -> Result<(collapse::Outcome, DecimateReport), DecimateError> {
        let (mesh, tol) = (self.mesh, self.tol);
        let mut budget = FIRST_BUDGET;
        let mut frozen = vec![false; mesh.positions.len()];
        let mut input_intersects: Option<bool> = None;
        let mut last_error = None;
        for attempt in 1..=MAX_ATTEMPTS {
            let out = match first.take() {
                Some(out) => out,
                // A repeated pass samples carefully.
                None => {
                    let s = settings(self.params, tol, self.target, budget, attempt > 1);
                    collapse::run(mesh, self.input, s, &frozen, progress)
                }
            };
            progress.phase("decimate: measure", None);
            // The output's edge table is built on one core: beside the measure's parallel
            // searches it costs no wall time, and it also serves the pair scan.
            let (m, edges) = rayon::join(
                || self.verify.measure_seeded(&out, self.input),
                || EdgeTable::build(&out.mesh),
            );
            progress.phase("decimate: verify", None);
            let watertight = watertight(&edges);
            let pairs = self_intersections_with_edges(&out.mesh, &m.bvh, &edges);
            progress.phase("decimate: done", None);
            let new_pairs = !pairs.is_empty()
                && !*input_intersects.get_or_insert_with(|| self.input_intersects());
            if m.report.max > tol {
                budget *= 0.95 * tol / m.report.max;
                last_error = Some(DecimateError::ToleranceNotMet {
                    measured: m.report.max,
                    input_to_output: m.report.b_to_a,
                    output_to_input: m.report.a_to_b,
                    tolerance: tol,
                    attempts: attempt,
                });
                continue;
            }
            if self.input_closed && !watertight {
                last_error = Some(DecimateError::NewDefects {
                    defect: "output is not watertight".into(),
                    attempts: attempt,
                });
                break;
            }
            if new_pairs {
                let input_bvh = self.input_bvh.get();
                freeze_around(&out, &pairs, input_bvh, mesh, tol as f32, &mut frozen);
                last_error = Some(DecimateError::NewDefects {
                    defect: format!("{} intersecting triangle pairs", pairs.len()),
                    attempts: attempt,
                });
                continue;
            }
            let report = DecimateReport {
                triangles_in: mesh.triangles.len(),
                triangles_out: out.mesh.triangles.len(),
                reduction: reduction(mesh.triangles.len(), out.mesh.triangles.len()),
                tolerance: tol,
                max_deviation: m.report.max,
                rms_deviation: m.report.rms,
                deviation_input_to_output: m.report.b_to_a,
                deviation_output_to_input: m.report.a_to_b,
                bound: out.bound,
                collapses: out.collapses,
                rejected: out.rejected,
                mode: Mode::Quadric,
                attempts: attempt,
                watertight,
                self_intersections: pairs.len(),
                warnings: Vec::new(),
            };
            return Ok((out, report));
        }
        Err(last_error.unwrap_or(DecimateError::NewDefects {
            defect: "no pass ran".into(),
            attempts: 0,
        }))
    }
}

/// Measurement of a candidate output against the input.
#[derive(Clone, Copy)]
pub(crate) struct Verifier<'a> {
    pub input: &'a Mesh,
    pub input_bvh: &'a LazyBvh<'a>,
    pub spacing: f32,
    pub tol: f64,
}

pub(crate) struct Measured {
    pub report: HausdorffReport,
    pub bvh: TriangleBvh,
}

impl Verifier<'_> {
    /// The measure of the collapse loop's result, its searches seeded by the loop's tracking
    /// (`measure`): the same samples and the same maxima as [`Verifier::measure_with`].
    pub fn measure_seeded(&self, out: &collapse::Outcome, input: &collapse::Input) -> Measured {
        // The output's BVH serves the pair scan, whose cost is the same on the Morton build
        // (docs/ARCHITECTURE.md), and the few exact searches for the maximum, for which its
        // slower closest-point queries do not matter; the PLOC build took 0.31 CPU s on the
        // 775 k-triangle output of the 0.05 mm scales cube at 35 %.
        let bvh = TriangleBvh::build_morton(&out.mesh);
        let report = measure::measure_seeded(&out.mesh, &bvh, &out.seeds, self, input);
        Measured { report, bvh }
    }

    /// The measure of any candidate output, with its BVH already built (exact BVH searches for
    /// every sample).
    pub fn measure_with(&self, out: &Mesh, bvh: TriangleBvh) -> Measured {
        let report = hausdorff_with(
            out,
            &bvh,
            self.spacing,
            self.input,
            self.input_bvh.get(),
            f32::INFINITY,
            self.tol as f32,
        );
        Measured { report, bvh }
    }
}

/// Whether every edge in `edges` has exactly two triangles: no open edge and no non-manifold
/// one, which is `topology::analyze`'s `watertight`, read from the output's own edge table
/// (independent of the loop's corner table) without the rest of the analysis (degenerate and
/// duplicate triangles, vertex fans, components, volume), which the stage never reported:
/// 1.6 % of the stage's instructions on the 0.1 mm cube to 35 % (docs/decimate.md, session
/// 18).
fn watertight(edges: &EdgeTable) -> bool {
    edges.edges.iter().all(|e| e.count == 2)
}

fn target_triangles(n: usize, p: &DecimateParams) -> usize {
    let by_ratio = p
        .target_ratio
        .map_or(0, |r| (r as f64 * n as f64).ceil() as usize);
    let by_count = p.target_triangles.map_or(0, |t| t as usize);
    by_ratio.max(by_count)
}

/// `1 − out / in`, 0 for an empty input.
pub(crate) fn reduction(triangles_in: usize, triangles_out: usize) -> f64 {
    if triangles_in == 0 {
        0.0
    } else {
        1.0 - triangles_out as f64 / triangles_in as f64
    }
}

/// Freezes the input vertices under the output triangles of intersecting pairs (plus the
/// tolerance), so the next pass leaves those regions as they were.
fn freeze_around(
    out: &collapse::Outcome,
    pairs: &[[u32; 2]],
    input_bvh: &TriangleBvh,
    input: &Mesh,
    tol: f32,
    frozen: &mut [bool],
) {
    for &t in pairs.iter().flatten() {
        let mut bb = solidtex_mesh::Aabb::EMPTY;
        for p in out.mesh.corners(t as usize) {
            bb.grow(p);
        }
        let pad = solidtex_mesh::Vec3::splat(tol + 0.5 * bb.size().max_element());
        let bb = solidtex_mesh::Aabb {
            min: bb.min - pad,
            max: bb.max + pad,
        };
        input_bvh.for_each_in_aabb(&bb, |it| {
            for &v in &input.triangles[it as usize] {
                frozen[v as usize] = true;
            }
        });
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use solidtex_mesh::primitives::{grid_plate, uv_sphere};

    /// The edge table's watertight test says what the whole analysis says: yes for a closed
    /// sphere, no for an open plate, for a sphere with a hole, for one with a third triangle
    /// on an edge and for one with a closed tetrahedron glued on an edge (non-manifold, no
    /// open edge), whatever a repeated-vertex triangle adds. Fails if it accepts an open or a
    /// non-manifold edge.
    #[test]
    fn watertight_from_the_edge_table_is_the_analysis_verdict() {
        let sphere = uv_sphere(glam::Vec3::ZERO, 1.0, 16, 8);
        let mut holed = sphere.clone();
        holed.triangles.remove(40);
        let mut fin = sphere.clone();
        let [a, b, _] = fin.triangles[10];
        fin.positions.push(glam::Vec3::new(0.0, 0.0, 3.0));
        fin.triangles.push([a, b, fin.positions.len() as u32 - 1]);
        // A closed tetrahedron on the edge `ab`: four triangles there, no open edge.
        let mut glued = sphere.clone();
        let n = glued.positions.len() as u32;
        glued.positions.extend([
            glam::Vec3::new(0.0, 0.0, 3.0),
            glam::Vec3::new(0.5, 0.0, 3.0),
        ]);
        let (x, y) = (n, n + 1);
        glued
            .triangles
            .extend([[a, b, x], [b, a, y], [a, x, y], [b, y, x]]);
        let mut stray = sphere.clone();
        stray.triangles.push([a, a, b]);
        let cases = [
            (sphere, true),
            (grid_plate(2.0, 4), false),
            (holed, false),
            (fin, false),
            (glued, false),
            (stray, true),
        ];
        for (i, (m, expected)) in cases.iter().enumerate() {
            assert_eq!(analyze(m).watertight, *expected, "case {i}: the analysis");
            assert_eq!(watertight(&EdgeTable::build(m)), *expected, "case {i}");
        }
    }
}

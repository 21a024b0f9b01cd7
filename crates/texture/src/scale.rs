//! Scale checks, made before any work: can the mesh carry the pattern, is the relief in
//! proportion with the pattern's features and with the part?
//!
//! One function, [`check`], from figures known before the stage runs (the mesh's edge length and
//! bounding box, or a plan's estimates of them), so the stage, the pipeline plan and the
//! one-command path all refuse and warn by the same rules and words. Three refusals, each
//! overridden by the stage's `force` field:
//! - **under-sampled** ([`MAX_EDGE_PER_FEATURE`]): a feature narrower than a quarter of an edge
//!   falls between vertices or on one, so the texture aliases into single-vertex spikes of the
//!   full relief at wrong places (dots 0.05 mm wide at 0.2 mm edges gave 13 876 needles 5 mm high). A low-pass
//!   alternative (each vertex takes the mean of `f` over its area, so unresolvable detail fades
//!   to its mean) would turn that into a plain offset of the surface: a print nobody asked for
//!   either, written without a word, so the stage refuses and says what to change;
//! - **steep** ([`MAX_RELIEF_PER_FEATURE`]): a relief many times the feature width is a slot or
//!   spike field no process prints, and a typo more often than not (5 for 0.5);
//! - **relief against the part** ([`MAX_RELIEF_PER_PART`]): reliefs of opposite walls meet.
//!
//! Below those limits the same figures give warnings ([`EDGE_PER_FEATURE`],
//! [`WARN_RELIEF_PER_FEATURE`], a quarter of the part), plus the part-size mistakes a slicer
//! would flag (a part smaller than one feature: inches? a part far from the origin).

use crate::Pattern;

pub mod faces;

/// The resolution rule: the mean edge should be at most this fraction of the smallest feature
/// (warned above).
pub const EDGE_PER_FEATURE: f64 = 0.25;
/// A part whose largest side is under this many periods of the pattern ([`Pattern::period`])
/// is warned about: it shows one or two features, the usual sign of a file in inches.
pub const MIN_PERIODS_PER_PART: f64 = 2.0;
/// A measured mean edge length up to this factor over [`EDGE_PER_FEATURE`] × the smallest
/// feature is not warned about (see `EdgeLength::slack`).
pub const MEASURED_EDGE_SLACK: f64 = 1.05;
/// Edges longer than this multiple of the smallest feature are refused: 16× the resolution
/// rule, where even the pattern whose smallest feature is its widest (knurl, half a period) is
/// sampled less than once per period, and a scale or dot at most once, a spike of the full relief
/// (dots 0.05 mm wide at 0.2 mm edges gave 13 876 needles 5 mm high). Below it the features are
/// crude but in place: dots whose smallest feature is the 1 mm gap keep their 4 mm bumps at 2 mm
/// edges (the unremeshed grid cube of the tests, 2.07×), and the guard's hard test cases run at
/// 1.1–1.8×.
pub const MAX_EDGE_PER_FEATURE: f64 = 4.0;
/// Relief (peak to valley) per smallest feature above which the stage warns: steep flanks and
/// deep narrow slots. The CLI's defaults are at most 0.8, aggressive settings (marble 1 mm wide,
/// 1 mm deep) 4.
pub const WARN_RELIEF_PER_FEATURE: f64 = 3.0;
/// Relief per smallest feature above which the stage refuses.
pub const MAX_RELIEF_PER_FEATURE: f64 = 10.0;
/// `max |f|` per middle side of the part above which the stage warns (a typo, or other units).
pub const WARN_RELIEF_PER_PART: f64 = 0.25;
/// `max |f|` per middle side of the part above which the stage refuses: reliefs from opposite
/// walls meet inside the part.
pub const MAX_RELIEF_PER_PART: f64 = 0.5;

/// The part as the checks see it: its bounding box (where it lies) and its three sizes (how
/// large it is, whichever way it lies).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Part {
    /// Bounding box minimum corner (mm).
    pub min: [f64; 3],
    /// Bounding box maximum corner (mm).
    pub max: [f64; 3],
    /// The part's sizes, ascending (mm): the sides of the box with the part's volume second
    /// moments ([`principal_sizes`]) when the mesh is known, else the box's sides. A box's
    /// sides would make the verdict depend on how the part lies (audit21 F13: a 100 × 4 × 4 mm
    /// rod was refused upright and textured turned 45°, its box 73 × 73 × 4 mm).
    pub sizes: [f64; 3],
}

impl Part {
    /// The part known only by its box (a plan's estimate): its sizes are the box's sides.
    pub fn of_box(min: [f64; 3], max: [f64; 3]) -> Part {
        Part {
            min,
            max,
            sizes: sorted_sides(min, max),
        }
    }

    /// The box and the [`principal_sizes`] of `mesh`; `None` for an empty mesh.
    pub fn of_mesh(mesh: &solidtex_mesh::Mesh) -> Option<Part> {
        let b = mesh.bounding_box();
        (!b.is_empty()).then(|| {
            let (min, max) = (b.min.as_dvec3().to_array(), b.max.as_dvec3().to_array());
            Part {
                min,
                max,
                sizes: principal_sizes(mesh, min, max),
            }
        })
    }

    /// The middle size (mm): a thin plate's width, a rod's thickness.
    pub fn middle_size(&self) -> f64 {
        self.sizes[1]
    }

    /// The largest size (mm).
    pub fn largest_size(&self) -> f64 {
        self.sizes[2]
    }

    /// The middle side of the bounding box (mm), for messages: what a user reads in a slicer.
    pub fn box_middle_side(&self) -> f64 {
        sorted_sides(self.min, self.max)[1]
    }

    /// Largest absolute coordinate (mm).
    fn far(&self) -> f64 {
        self.min
            .iter()
            .chain(&self.max)
            .fold(0.0f64, |m, c| m.max(c.abs()))
    }
}

/// `middle` mm for a message, with the bounding box's middle side `box_middle` when they differ
/// by over 1 %: a size measured however the part lies reads as a mistake next to the slicer's
/// box otherwise (a turned rod 4 mm thick in a box 73 mm across; a sphere `0.775·d`).
pub fn middle_size_text(middle: f64, box_middle: f64) -> String {
    if (middle - box_middle).abs() <= 0.01 * box_middle {
        format!("{} mm", mm(middle))
    } else {
        format!(
            "{} mm, its size whichever way it lies; its bounding box's middle side is {} mm",
            mm(middle),
            mm(box_middle)
        )
    }
}

/// The box's sides, ascending (mm).
fn sorted_sides(min: [f64; 3], max: [f64; 3]) -> [f64; 3] {
    let mut s: [f64; 3] = std::array::from_fn(|a| max[a] - min[a]);
    s.sort_by(f64::total_cmp);
    s
}

/// Triangles the moments of [`principal_sizes`] read, at most (about).
pub const MAX_MOMENT_TRIANGLES: usize = 1 << 17;

/// Volume below which (as a share of the box's) the moments of a mesh say nothing about its
/// size: an open or flat surface, whose divergence-theorem "volume" is noise or zero.
const MIN_VOLUME_PER_BOX: f64 = 1e-3;

/// Relative agreement with the box's sides under which those are taken as they are, so that an
/// axis-aligned box keeps exactly the figures (and the verdicts at a limit) of its box.
const BOX_AGREEMENT: f64 = 1e-9;

/// The part's sizes, ascending (mm), whichever way it lies: the sides of the box that has the
/// same volume second moments as the solid the mesh encloses, `sqrt(12 λ)` for each eigenvalue
/// `λ` of its covariance (a box of side `a` has variance `a²/12` along it). The eigenvalues do
/// not depend on the orientation, and unlike extents along principal axes they need no axes:
/// a cube's or a cylinder's covariance has a repeated eigenvalue, whose axes are arbitrary, and
/// a cube's extent along an arbitrary axis is anything from its side to its diagonal. For an
/// axis-aligned box the result is its box's sides (exactly: within [`BOX_AGREEMENT`] they are
/// taken as they are); elsewhere it differs from a box: a sphere of diameter `d` is
/// `0.775·d` in every direction (`sqrt(12/20)·d`), a cylinder `0.866·d` across, a thin-walled
/// shell larger than its box (its material lies at the outside: a tube `1.22·d` across, a
/// square tube `1.41` of its side). From the triangles in one parallel pass (signed tetrahedra
/// to the box centre, in `f64`, summed per fixed chunk in order: the same figures on any
/// number of threads). The box's sides when the mesh encloses no volume worth the name
/// ([`MIN_VOLUME_PER_BOX`]: open, flat or degenerate) or the moments are not finite.
///
/// A mesh over [`MAX_MOMENT_TRIANGLES`] is judged from a sample of about that many triangles
/// (chosen by a hash of the index, as [`faces`] does): the sums are then estimates, whose
/// ratios (the covariance) need no scaling. A full pass is about a hundred floating-point
/// operations a triangle by its formulas (not measured), a sizeable share of the unguarded
/// stage's ≈ 600 instructions a triangle on the 2 M-triangle bench cube, for a check that
/// needs the sizes to a per cent.
pub fn principal_sizes(mesh: &solidtex_mesh::Mesh, min: [f64; 3], max: [f64; 3]) -> [f64; 3] {
    use rayon::prelude::*;
    const CHUNK: usize = 1 << 14;
    let stride = mesh.triangles.len().div_ceil(MAX_MOMENT_TRIANGLES) as u64;
    let boxed = sorted_sides(min, max);
    let o = std::array::from_fn::<f64, 3, _>(|a| 0.5 * (min[a] + max[a]));
    let o = glam::DVec3::from_array(o);
    let p = |i: u32| mesh.positions[i as usize].as_dvec3() - o;
    // Volume, first moments (3), second moments xx yy zz xy xz yz (6).
    let sums: Vec<[f64; 10]> = mesh
        .triangles
        .par_chunks(CHUNK)
        .enumerate()
        .map(|(k, chunk)| {
            let mut m = [0.0f64; 10];
            for (i, tri) in chunk.iter().enumerate() {
                if !faces::sampled(k * CHUNK + i, stride) {
                    continue;
                }
                let [a, b, c] = tri.map(p);
                let v = a.dot(b.cross(c)) / 6.0;
                let s = a + b + c;
                // ∫ x_i x_j over the tetrahedron (0, a, b, c): V/20 · (Σ p_i p_j + s_i s_j).
                let second = |i: usize, j: usize| {
                    v / 20.0 * (a[i] * a[j] + b[i] * b[j] + c[i] * c[j] + s[i] * s[j])
                };
                let terms = [
                    v,
                    v / 4.0 * s.x,
                    v / 4.0 * s.y,
                    v / 4.0 * s.z,
                    second(0, 0),
                    second(1, 1),
                    second(2, 2),
                    second(0, 1),
                    second(0, 2),
                    second(1, 2),
                ];
                for (m, t) in m.iter_mut().zip(terms) {
                    *m += t;
                }
            }
            m
        })
        .collect();
    let mut m = [0.0f64; 10];
    for chunk in &sums {
        for (m, t) in m.iter_mut().zip(chunk) {
            *m += t;
        }
    }
    let volume = m[0];
    // The sample's volume against its share of the box's.
    let box_volume = boxed.iter().product::<f64>() / stride.max(1) as f64;
    if volume.is_nan() || volume.abs() <= MIN_VOLUME_PER_BOX * box_volume {
        return boxed;
    }
    // Central second moments per volume (an inside-out mesh flips every sum's sign alike).
    let c = [m[1] / volume, m[2] / volume, m[3] / volume];
    let cov = |k: usize, i: usize, j: usize| m[k] / volume - c[i] * c[j];
    let matrix = [
        [cov(4, 0, 0), cov(7, 0, 1), cov(8, 0, 2)],
        [cov(7, 0, 1), cov(5, 1, 1), cov(9, 1, 2)],
        [cov(8, 0, 2), cov(9, 1, 2), cov(6, 2, 2)],
    ];
    let mut sizes = symmetric_eigenvalues(matrix).map(|l| (12.0 * l.max(0.0)).sqrt());
    sizes.sort_by(f64::total_cmp);
    if !sizes.iter().all(|s| s.is_finite()) {
        return boxed;
    }
    let agree = sizes
        .iter()
        .zip(&boxed)
        .all(|(s, b)| (s - b).abs() <= BOX_AGREEMENT * boxed[2]);
    if agree { boxed } else { sizes }
}

/// The eigenvalues of the symmetric matrix `a` (any order), by the closed form for 3 × 3
/// (trigonometric solution of the characteristic cubic about the mean eigenvalue, exact for a
/// diagonal matrix).
fn symmetric_eigenvalues(a: [[f64; 3]; 3]) -> [f64; 3] {
    let off = a[0][1] * a[0][1] + a[0][2] * a[0][2] + a[1][2] * a[1][2];
    if off == 0.0 {
        return [a[0][0], a[1][1], a[2][2]];
    }
    let q = (a[0][0] + a[1][1] + a[2][2]) / 3.0;
    let d = [a[0][0] - q, a[1][1] - q, a[2][2] - q];
    let p = ((d[0] * d[0] + d[1] * d[1] + d[2] * d[2] + 2.0 * off) / 6.0).sqrt();
    if p == 0.0 {
        return [q; 3];
    }
    // B = (A − qI)/p; its determinant / 2 is the cosine of three times the angle.
    let b = |i: usize, j: usize| (if i == j { d[i] } else { a[i][j] }) / p;
    let det = b(0, 0) * (b(1, 1) * b(2, 2) - b(1, 2) * b(1, 2))
        - b(0, 1) * (b(0, 1) * b(2, 2) - b(1, 2) * b(0, 2))
        + b(0, 2) * (b(0, 1) * b(1, 2) - b(1, 1) * b(0, 2));
    let phi = (det / 2.0).clamp(-1.0, 1.0).acos() / 3.0;
    let third = 2.0 * std::f64::consts::PI / 3.0;
    let largest = q + 2.0 * p * phi.cos();
    let smallest = q + 2.0 * p * (phi + third).cos();
    [smallest, 3.0 * q - largest - smallest, largest]
}

/// Why the stage will not texture this mesh with this pattern (unless `force` is set).
#[derive(Debug, Clone, PartialEq)]
pub enum Refusal {
    /// The mesh's edges are longer than 4× the pattern's smallest feature.
    UnderSampled {
        /// Pattern kind.
        pattern: &'static str,
        /// The pattern's smallest feature (mm).
        smallest_feature: f64,
        /// The mesh's (mean or planned) edge length (mm).
        edge_length: f64,
        /// Peak-to-valley relief (mm).
        relief: f64,
    },
    /// The relief is many times the smallest feature.
    Steep {
        /// Pattern kind.
        pattern: &'static str,
        /// Peak-to-valley relief (mm).
        relief: f64,
        /// The pattern's smallest feature (mm).
        smallest_feature: f64,
    },
    /// The surface would move by more than half the part's middle size.
    ReliefOverPart {
        /// Pattern kind.
        pattern: &'static str,
        /// The pattern's bound of `|f|` (mm).
        max_abs_height: f64,
        /// The part's middle size (mm; [`Part::middle_size`]).
        middle_side: f64,
        /// Its bounding box's middle side (mm; [`Part::box_middle_side`]), for the message.
        box_middle_side: f64,
    },
}

impl Refusal {
    /// What is wrong, with the figures (no advice).
    pub fn problem(&self) -> String {
        match *self {
            Refusal::UnderSampled {
                pattern,
                smallest_feature: s,
                edge_length: l,
                relief,
            } => format!(
                "the mesh cannot carry pattern `{pattern}`: its smallest feature is {} mm but \
                 the mesh's edges are {} mm long ({:.2}× that, more than \
                 {MAX_EDGE_PER_FEATURE}×), so the texture would alias into \
                 single-vertex spikes {} mm high in the wrong places instead of the pattern",
                mm(s),
                mm(l),
                l / s,
                mm(relief)
            ),
            Refusal::Steep {
                pattern,
                relief,
                smallest_feature: s,
            } => format!(
                "pattern `{pattern}` has a relief of {} mm over features {} mm wide ({:.0}× the \
                 smallest feature, more than {MAX_RELIEF_PER_FEATURE}×): spikes and slots no \
                 process prints, and often a typo (5 for 0.5?)",
                mm(relief),
                mm(s),
                relief / s
            ),
            Refusal::ReliefOverPart {
                pattern,
                max_abs_height,
                middle_side,
                box_middle_side,
            } => format!(
                "pattern `{pattern}` moves the surface by up to {} mm, more than half the part's \
                 middle size ({}): the reliefs of opposite walls would meet (a typo in the \
                 height, or a part in other units?)",
                mm(max_abs_height),
                middle_size_text(middle_side, box_middle_side)
            ),
        }
    }

    /// What to change, in the stage's own terms (the CLI names its flags instead).
    pub fn advice(&self) -> String {
        match *self {
            Refusal::UnderSampled {
                smallest_feature: s,
                edge_length: l,
                ..
            } => format!(
                "remesh to {} mm or finer (a quarter of the feature), or enlarge the pattern \
                 {:.1}× or more",
                mm(EDGE_PER_FEATURE * s),
                l / (EDGE_PER_FEATURE * s)
            ),
            Refusal::Steep {
                smallest_feature: s,
                ..
            } => format!(
                "use a relief of at most {} mm ({WARN_RELIEF_PER_FEATURE}× the smallest feature; \
                 up to {} mm is textured with a warning), or a larger pattern",
                mm(WARN_RELIEF_PER_FEATURE * s),
                mm(MAX_RELIEF_PER_FEATURE * s)
            ),
            Refusal::ReliefOverPart { middle_side, .. } => format!(
                "use a relief of at most {} mm, or scale the part to millimetres",
                mm(WARN_RELIEF_PER_PART * middle_side)
            ),
        }
    }
}

impl std::fmt::Display for Refusal {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "{}; {}, or set `force` to texture it anyway",
            self.problem(),
            self.advice()
        )
    }
}

impl std::error::Error for Refusal {}

/// A warning of the checks. Displayed in the stage's own terms; the mesh-too-coarse one is
/// typed so that the one-command path can say which of its flags resolves it.
#[derive(Debug, Clone, PartialEq)]
pub enum Warning {
    /// The edges are longer than [`EDGE_PER_FEATURE`] × the smallest feature: the features come
    /// out crude.
    Coarse {
        /// The (measured or planned) edge length.
        edge_length: EdgeLength,
        /// The pattern's smallest feature (mm).
        smallest_feature: f64,
    },
    /// Any other warning, complete with its advice.
    Other(String),
}

impl Warning {
    /// What is doubtful, with the figures; for [`Warning::Other`] the whole text.
    pub fn problem(&self) -> String {
        match self {
            Warning::Coarse {
                edge_length,
                smallest_feature,
            } => format!(
                "mesh too coarse for the pattern: {} {} mm exceeds a quarter of its smallest \
                 feature ({} mm)",
                edge_length.name(),
                mm(edge_length.value()),
                mm(*smallest_feature)
            ),
            Warning::Other(s) => s.clone(),
        }
    }

    /// The edge length that meets the resolution rule (mm), for [`Warning::Coarse`].
    pub fn wanted_edge_length(&self) -> Option<f64> {
        match self {
            Warning::Coarse {
                smallest_feature, ..
            } => Some(EDGE_PER_FEATURE * smallest_feature),
            Warning::Other(_) => None,
        }
    }
}

impl std::fmt::Display for Warning {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match (self, self.wanted_edge_length()) {
            (Warning::Coarse { .. }, Some(l)) => {
                write!(f, "{}; remesh to {} mm or finer", self.problem(), mm(l))
            }
            _ => f.write_str(&self.problem()),
        }
    }
}

/// The outcome of [`check`].
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Verdict {
    /// What stops the stage (the first is the error; with `force`, all become warnings).
    pub refusals: Vec<Refusal>,
    /// What the user should know; never includes a refusal's own subject.
    pub warnings: Vec<Warning>,
}

impl Verdict {
    /// The first refusal unless `force`; with `force` the refusals join the warnings.
    pub fn resolve(mut self, force: bool) -> Result<Vec<Warning>, Refusal> {
        if !force && let Some(r) = self.refusals.first() {
            return Err(r.clone());
        }
        let forced = self
            .refusals
            .iter()
            .map(|r| Warning::Other(format!("textured anyway (`force`): {}", r.problem())));
        let mut warnings: Vec<Warning> = forced.collect();
        warnings.append(&mut self.warnings);
        Ok(warnings)
    }
}

/// The edge length the checks compare with the pattern (mm; 0 when unknown or empty).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum EdgeLength {
    /// The mean edge of the mesh itself (the stage).
    Measured(f64),
    /// A remesh target or a plan's estimate (before the mesh exists).
    Planned(f64),
}

impl EdgeLength {
    fn value(self) -> f64 {
        match self {
            EdgeLength::Measured(l) | EdgeLength::Planned(l) => l,
        }
    }

    /// How far over the resolution rule the edge length may be before a warning, and over
    /// [`MAX_EDGE_PER_FEATURE`] before a refusal. A remesher's mean edge lands within a few % of
    /// its target (0.201 mm for 0.2 mm), so a measured mean that close to a limit is the limit
    /// met, not a coarser mesh.
    fn slack(self) -> f64 {
        match self {
            EdgeLength::Measured(_) => MEASURED_EDGE_SLACK,
            EdgeLength::Planned(_) => 1.0,
        }
    }

    fn name(self) -> &'static str {
        match self {
            EdgeLength::Measured(_) => "mean edge length",
            EdgeLength::Planned(_) => "edge length",
        }
    }
}

/// The checks for `pattern` (validated) on a mesh of edge length `edge` and size `part` (`None`
/// when unknown).
pub fn check(pattern: &Pattern, edge: EdgeLength, part: Option<&Part>) -> Verdict {
    let edge_length = edge.value();
    let field = pattern.height_field();
    let smallest = f64::from(field.smallest_feature());
    let max_abs = f64::from(field.max_abs_height());
    let relief = pattern.relief();
    let kind = pattern.kind();
    let mut v = Verdict::default();
    // A measured mean gets the same slack over the refusal's limit as over the rule: the plan
    // passes a remesh targeted at the limit, whose mean then lands a few % above it (audit26
    // F1: 0.206 mm after a 0.2 mm remesh, refused after the work as 4.12× a 0.05 mm feature).
    if edge_length > edge.slack() * MAX_EDGE_PER_FEATURE * smallest {
        v.refusals.push(Refusal::UnderSampled {
            pattern: kind,
            smallest_feature: smallest,
            edge_length,
            relief,
        });
    } else if edge_length > edge.slack() * EDGE_PER_FEATURE * smallest {
        v.warnings.push(Warning::Coarse {
            edge_length: edge,
            smallest_feature: smallest,
        });
    }
    if relief > MAX_RELIEF_PER_FEATURE * smallest {
        v.refusals.push(Refusal::Steep {
            pattern: kind,
            relief,
            smallest_feature: smallest,
        });
    } else if relief > WARN_RELIEF_PER_FEATURE * smallest {
        v.warnings.push(Warning::Other(format!(
            "the relief ({} mm) is {:.1}× the smallest feature of pattern `{kind}` ({} mm): steep \
             flanks and deep narrow slots print poorly, and the print-ready guard may lower them; \
             a smaller relief or a larger pattern prints cleaner",
            mm(relief),
            relief / smallest,
            mm(smallest)
        )));
    }
    if let Some(part) = part {
        part_checks(pattern, max_abs, smallest, part, &mut v);
    }
    v
}

/// Mistakes of scale a slicer would flag: a part smaller than one texture feature (exported in
/// inches or metres?), a relief out of proportion with the part, a part so far from the origin
/// that `f32` coordinates are coarse.
fn part_checks(pattern: &Pattern, max_abs: f64, smallest: f64, part: &Part, v: &mut Verdict) {
    let kind = pattern.kind();
    let period = pattern.period();
    // The middle side, not the smallest: a thin plate (a coaster 2 mm thick) carries reliefs
    // of half its thickness legitimately.
    let (middle_side, largest_side) = (part.middle_size(), part.largest_size());
    if largest_side < smallest {
        v.warnings.push(Warning::Other(format!(
            "the part is only {largest_side:.3} mm across, smaller than one texture feature \
             ({smallest:.3} mm): was it exported in other units (inches: scale by 25.4)?"
        )));
    }
    // Independent of the size warning above: a feature larger than the part does not make a
    // relief of many times the part's size printable (audit20 F2: a 15 mm relief on a 20 mm
    // cube went on to the guard, which then ran for minutes).
    if middle_side > 0.0 && max_abs > MAX_RELIEF_PER_PART * middle_side {
        v.refusals.push(Refusal::ReliefOverPart {
            pattern: kind,
            max_abs_height: max_abs,
            middle_side,
            box_middle_side: part.box_middle_side(),
        });
    } else if middle_side > 0.0 && max_abs > WARN_RELIEF_PER_PART * middle_side {
        v.warnings.push(Warning::Other(format!(
            "the texture moves the surface by up to {max_abs:.3} mm, more than a quarter \
             of the part's middle size ({}): a typo in the height, or other units?",
            middle_size_text(middle_side, part.box_middle_side())
        )));
    }
    if (smallest..MIN_PERIODS_PER_PART * period).contains(&largest_side) {
        // A CAD part of 50–250 mm exported in inches is 2–10 units across: over the smallest
        // feature, but about one period of the default patterns (audit15 C9).
        v.warnings.push(Warning::Other(format!(
            "the part is only {largest_side:.3} mm across, under {MIN_PERIODS_PER_PART} periods of \
             pattern `{kind}` ({period:.3} mm), so it shows one or two of its features at most: \
             was it exported in inches (scaled by 25.4 it would be {:.0} mm)? Otherwise a \
             smaller pattern shows more of it",
            largest_side * 25.4
        )));
    }
    let far = part.far();
    let ulp = solidtex_mesh::extent::f32_spacing(far);
    if ulp > 1e-3 {
        v.warnings.push(Warning::Other(format!(
            "the part lies up to {far:.0} mm from the origin, where coordinates are only about \
             {ulp:.4} mm apart: move it near the origin first (`place_on_bed`)"
        )));
    }
}

/// Mean edge length (mm) of `mesh`'s triangles, each edge counted once per incident triangle,
/// over at most 2^16 triangles at a fixed stride (the stage's checks compare it with factors of
/// 4; a strided sample covers every region of the triangle order in proportion). 0 for an empty
/// mesh.
pub fn sampled_mean_edge(mesh: &solidtex_mesh::Mesh) -> f64 {
    const SAMPLES: usize = 1 << 16;
    let t = mesh.triangles.len();
    if t == 0 {
        return 0.0;
    }
    let stride = t.div_ceil(SAMPLES);
    let p = |i: u32| mesh.positions[i as usize].as_dvec3();
    let (sum, n) = mesh
        .triangles
        .iter()
        .step_by(stride)
        .fold((0.0, 0usize), |(sum, n), tri| {
            let [a, b, c] = tri.map(p);
            (sum + a.distance(b) + b.distance(c) + c.distance(a), n + 1)
        });
    sum / (3 * n) as f64
}

/// A length in mm for messages: three decimals, or three significant digits below 0.01 mm (so
/// 0.0025 does not print as 0.003 or 0.002).
pub fn mm(x: f64) -> String {
    if x == 0.0 || !x.is_finite() || x.abs() >= 0.01 {
        return format!("{x:.3}");
    }
    let decimals = (2 - x.abs().log10().floor() as i32).clamp(3, 12) as usize;
    format!("{x:.decimals$}")
}

#[cfg(test)]
mod tests;

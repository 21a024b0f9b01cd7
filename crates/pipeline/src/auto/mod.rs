//! Automatic parameters: from a pattern and a print process to a texture pipeline.
//!
//! [`texture_pipeline`] is what `solidtex texture` runs. It chooses
//! - the remesh edge length `L` from the pattern's smallest lateral feature (a quarter of it, the
//!   texture stage's own resolution rule, with a margin), never finer than the process can print (half its
//!   lateral resolution) and never coarser than [`MAX_EDGE_LENGTH`];
//! - the decimation tolerance from the relief: [`TOLERANCE_PER_RELIEF`] of it, at most half a
//!   layer height (an error the process cannot show);
//!
//! and returns the pipeline as a JSON document (`repair → remesh → texture → decimate → check`),
//! which is exactly what a user can save and give to `solidtex run`, with the [`AutoChoice`]s and
//! the process warnings (features finer than two lateral resolutions, relief below one layer).

mod centre;
mod detail;
mod process;

use serde::Serialize;
use serde_json::{Value, json};
use solidtex_mesh::params::Validate;
use solidtex_mesh::{Mesh, Progress};
use solidtex_texture::{Pattern, scale};

pub use centre::{AXIS_PATTERNS, centre_on_part};
pub use detail::{
    DEVIATION_PER_RELIEF, DetailFit, FitParams, Limit, MAX_TRIALS, Trial, fit_edge_length,
    next_edge_length, piecewise_planar, suggested_edge_length,
};
pub use process::{Process, ProcessProfile};

use crate::error::{PipelineError, join_path};

/// Coarsest edge length chosen (mm): beyond it the part's own curvature, not the texture,
/// decides how fine the mesh must be, and 1 mm is what a slicer needs for smooth walls.
pub const MAX_EDGE_LENGTH: f64 = 1.0;
/// Edge length per smallest feature. The texture stage warns when the mean edge exceeds a
/// quarter of the smallest feature, and a remeshed mean edge lands a few per cent above the
/// target `L` (measured: 0.764 mm for `L = 0.75`), hence the margin below 0.25.
pub const EDGE_PER_FEATURE: f64 = 0.22;
/// The texture stage's resolution rule: mean edge at most this fraction of the smallest feature.
pub const STAGE_EDGE_PER_FEATURE: f64 = scale::EDGE_PER_FEATURE;
/// Decimation tolerance per relief height (2 %): invisible next to the relief.
pub const TOLERANCE_PER_RELIEF: f64 = 0.02;
/// A decimation tolerance above this fraction of the relief is warned about: the texture may
/// be flattened.
pub const TOLERANCE_LIMIT_PER_RELIEF: f64 = 0.5;
/// Smallest tolerance chosen (mm), about 60 f32 ulps at 250 mm from the origin.
pub const MIN_TOLERANCE: f64 = 0.001;

/// Inputs of [`texture_pipeline`] besides the pattern.
#[derive(Debug, Clone, PartialEq)]
pub struct AutoParams {
    /// The print process.
    pub process: ProcessProfile,
    /// Remesh edge length (mm) instead of the automatic choice.
    pub edge_length: Option<f64>,
    /// Decimation tolerance (mm) instead of the automatic choice.
    pub tolerance: Option<f64>,
    /// Start with a `repair` stage. Default true.
    pub repair: bool,
    /// Texture even what the scale checks refuse (the texture stage's `force`). Default false.
    pub force: bool,
    /// Keep bores, slots and grooves narrower than this (mm) untextured: the texture stage's
    /// `mask.gap_below`. Default none.
    pub gap_below: Option<f64>,
    /// Smallest gap (mm) the texture may leave to a facing part of the surface (the texture
    /// guard's `min_gap`) instead of the automatic choice ([`choose_min_gap`]).
    pub min_gap: Option<f64>,
    /// Spacing (mm) of `f32` coordinates where the part lies farthest from the origin
    /// ([`crate::estimate::f32_spacing`]); 0 when not known. The automatic tolerance is at least
    /// [`TOLERANCE_PER_SPACING`] times it: a part 100 km out, whose coordinates are 0.0078 mm
    /// apart, failed its 0.004 mm decimation after every pass (audit21 F7). Default 0.
    pub coordinate_spacing: f64,
}

/// The automatic tolerance is at least this many times the spacing of the part's coordinates:
/// the plan warns below ten (the stage then is slow and imprecise, or fails).
pub const TOLERANCE_PER_SPACING: f64 = 10.0;

impl AutoParams {
    /// Automatic choices for `process`.
    pub fn new(process: ProcessProfile) -> Self {
        AutoParams {
            process,
            edge_length: None,
            tolerance: None,
            repair: true,
            force: false,
            gap_below: None,
            min_gap: None,
            coordinate_spacing: 0.0,
        }
    }
}

/// Serialises an `f64` that holds an `f32` as that `f32`'s shortest decimal.
fn as_f32<S: serde::Serializer>(x: &f64, s: S) -> Result<S::Ok, S::Error> {
    let short: f64 = (*x as f32).to_string().parse().unwrap_or(*x);
    s.serialize_f64(short)
}

/// What [`texture_pipeline`] chose, and why.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct AutoChoice {
    /// Pattern kind.
    pub pattern: &'static str,
    /// The pattern's smallest lateral feature (mm), an `f32` of the pattern's (written as its
    /// shortest decimal: 0.4, not 0.4000000059604645; audit25 F7).
    #[serde(serialize_with = "as_f32")]
    pub smallest_feature: f64,
    /// Peak-to-valley relief of the pattern (mm).
    pub relief: f64,
    /// The process the choices are for.
    pub process: ProcessProfile,
    /// Remesh edge length (mm).
    pub edge_length: f64,
    /// Why this edge length.
    pub edge_length_rule: String,
    /// Decimation tolerance (mm).
    pub tolerance: f64,
    /// Why this tolerance.
    pub tolerance_rule: String,
    /// The guard's smallest gap to a facing surface (mm).
    pub min_gap: f64,
    /// Why this gap.
    pub min_gap_rule: String,
    /// What the process will not reproduce well, and what the choices could not honour.
    pub warnings: Vec<String>,
    /// The trial remeshes that fitted the edge length to the part's detail
    /// ([`fit_to_detail`]); none when the length was given or the part is not known yet.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub detail: Option<DetailFit>,
    /// The frame origin (mm) put at the part's centre for an axis-bound pattern
    /// ([`centre_on_part`]); none when the pattern has no axis or sets its own `frame`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub frame_origin: Option<[f64; 3]>,
}

/// Builds the pipeline for texturing with `pattern` (the JSON of a pattern, `{"kind": ...}`).
///
/// Errors name the JSON path inside the pattern (`pattern.height`). The returned document is a
/// complete pipeline; parse it with [`Pipeline::from_value`](crate::Pipeline::from_value).
pub fn texture_pipeline(
    pattern: &Value,
    params: &AutoParams,
) -> Result<(Value, AutoChoice), PipelineError> {
    params
        .process
        .validate()
        .map_err(|e| PipelineError::invalid(e.field, e.message))?;
    let typed = parse_pattern(pattern)?;
    let field = typed.height_field();
    let smallest = field.smallest_feature() as f64;
    let relief = relief(&typed);
    let process = &params.process;

    let (edge_length, edge_length_rule) = match params.edge_length {
        Some(l) => {
            check_length("edge_length", l, 1000.0)?;
            (l, "given".to_owned())
        }
        None => choose_edge_length(smallest, process),
    };
    let (tolerance, tolerance_rule) = match params.tolerance {
        Some(t) => {
            check_length("tolerance", t, 100.0)?;
            (t, "given".to_owned())
        }
        None => choose_tolerance(relief, process, params.coordinate_spacing),
    };
    if let Some(g) = params.gap_below {
        check_length("gap_below", g, 1000.0)?;
    }
    let (min_gap, min_gap_rule) = match params.min_gap {
        Some(g) if g.is_finite() && (0.0..=100.0).contains(&g) => (g, "given".to_owned()),
        Some(g) => {
            return Err(PipelineError::invalid(
                "min_gap",
                format!("must be in [0, 100] mm, got {g}"),
            ));
        }
        None => choose_min_gap(f64::from(field.max_abs_height()), process),
    };
    let mut warnings = process.warnings(smallest, relief);
    // A given tolerance can be this large (the automatic one is 2 % of the relief): 50 for
    // 0.05 decimates the texture away and still passes every check. The automatic one only on
    // a relief under twice its floor, where its advice would be to give what was taken
    // (audit26 F5: "leave out the tolerance for 0.001 mm" when none was given).
    if tolerance > TOLERANCE_LIMIT_PER_RELIEF * relief && params.tolerance.is_none() {
        // At the coordinates' floor (a part far from the origin) no smaller tolerance holds
        // (audit21 F7): moving the part is the way then (review26).
        let far = choose_tolerance_for_relief(relief, process).0 < tolerance;
        warnings.push(format!(
            "the {} mm relief is under twice the smallest automatic decimate tolerance \
             ({tolerance} mm{}): decimation may flatten it; {}",
            mm(relief),
            if far {
                ", the coordinates' floor there"
            } else {
                ""
            },
            if far {
                "the part nearer the origin takes a smaller one"
            } else {
                "a smaller --tolerance keeps it"
            },
        ));
    } else if tolerance > TOLERANCE_LIMIT_PER_RELIEF * relief {
        warnings.push(format!(
            "decimate tolerance {tolerance} mm is more than half the {} mm relief: decimation \
             may flatten the texture (leave out the tolerance for {} mm)",
            mm(relief),
            choose_tolerance(relief, process, params.coordinate_spacing).0
        ));
    }
    // The texture stage's own scale checks at the planned edge length (as the remesh stage
    // reads it, in f32), so the plan refuses what the stage would, before the mesh is read.
    let planned = scale::check(
        &typed,
        scale::EdgeLength::Planned(f64::from(edge_length as f32)),
        None,
    );
    let scale_warnings =
        planned
            .resolve(params.force)
            .map_err(|refusal| PipelineError::Refused {
                path: "pattern".into(),
                refusal,
            })?;
    warnings.extend(scale_warnings.iter().map(in_flags));

    let mut stages = Vec::new();
    if params.repair {
        // Removing the input's own crossings may move the surface by up to the relief, which
        // the texture moves it by anyway (audit14 B15: the teapot scaled 5×, as a print wants
        // it, needs 0.28 mm, over the stage's fixed default of 0.2 mm, and the command has no
        // flag for it). The default stays the floor for shallow patterns.
        let deviation = REPAIR_DEVIATION.max(relief);
        stages.push(json!({"stage": "repair", "max_self_intersection_deviation": deviation}));
    }
    stages.push(json!({"stage": "remesh", "edge_length": edge_length}));
    let mut texture = json!({"stage": "texture", "pattern": pattern});
    if params.force {
        texture["force"] = json!(true);
    }
    if let Some(g) = params.gap_below {
        texture["mask"] = json!({"gap_below": g});
    }
    texture["guard"] = json!({"min_gap": min_gap});
    stages.push(texture);
    stages.push(json!({"stage": "decimate", "tolerance": tolerance}));
    stages.push(json!({"stage": "check"}));
    let description = format!(
        "solidtex texture: {} for {} (layer {} mm, {} {} mm): remesh {edge_length} mm, decimate within {tolerance} mm, check",
        typed.kind(),
        process.process.name(),
        process.layer_height,
        process.process.lateral_name(),
        process.lateral_resolution,
    );
    let doc = json!({"description": description, "stages": stages});
    let choice = AutoChoice {
        pattern: typed.kind(),
        smallest_feature: smallest,
        relief,
        process: process.clone(),
        edge_length,
        edge_length_rule,
        tolerance,
        tolerance_rule,
        min_gap,
        min_gap_rule,
        warnings,
        detail: None,
        frame_origin: None,
    };
    Ok((doc, choice))
}

/// [`texture_pipeline`] with the automatic edge length fitted to `mesh`'s own detail
/// ([`fit_edge_length`]): when the pattern's `L` moves the part by more than
/// [`DEVIATION_PER_RELIEF`] of the relief, the first smaller length that keeps it (within the
/// process's floor and `max_triangles`), else the best one tried, with a warning that gives
/// the `--edge-length` that would. A given edge length is never changed (nothing is tried).
/// `on_trial` sees each trial remesh as it finishes, `progress` the phases of its stages.
pub fn fit_to_detail(
    pattern: &Value,
    params: &AutoParams,
    mesh: &Mesh,
    max_triangles: u64,
    on_trial: &mut dyn FnMut(&Trial),
    progress: &dyn Progress,
) -> Result<(Value, AutoChoice), PipelineError> {
    let (doc, choice) = texture_pipeline(pattern, params)?;
    if params.edge_length.is_some() || choice.relief.is_nan() || choice.relief <= 0.0 {
        return Ok((doc, choice));
    }
    let fit_params = FitParams {
        relief: choice.relief,
        min_edge_length: edge_length_floor(&params.process),
        max_triangles,
    };
    let fit = fit_edge_length(
        &doc,
        mesh,
        choice.edge_length,
        &fit_params,
        on_trial,
        progress,
    );
    let (doc, mut fitted) = if fit.edge_length == choice.edge_length {
        (doc, choice.clone())
    } else {
        let given = AutoParams {
            edge_length: Some(fit.edge_length),
            ..params.clone()
        };
        texture_pipeline(pattern, &given)?
    };
    fitted.edge_length_rule = detail_rule(&choice, &fit);
    if !fit.kept && !fit.trials.is_empty() {
        fitted
            .warnings
            .push(detail_warning(&fit, &fit_params, mesh.area()));
    }
    fitted.detail = Some(fit);
    Ok((doc, fitted))
}

/// The finest automatic edge length: half the process's lateral resolution.
pub fn edge_length_floor(process: &ProcessProfile) -> f64 {
    round_down_2(0.5 * process.lateral_resolution)
}

/// Why the fitted length, for the printed choices.
fn detail_rule(first: &AutoChoice, fit: &DetailFit) -> String {
    let rule = &first.edge_length_rule;
    let pct = |d: f64| 100.0 * d / first.relief;
    match (fit.trials.first(), fit.chosen()) {
        // Followed exactly: the pattern's rule stands as it was.
        _ if fit.planar => rule.clone(),
        (Some(t0), Some(t)) if t.edge_length != t0.edge_length => format!(
            "fitted to the part's detail: {rule} gave {} mm, where the remesh moved the \
             surface by up to {} mm ({:.0} % of the {} mm relief); at {} mm it moves {} mm \
             ({:.0} %{}; {} trial remeshes)",
            t0.edge_length,
            mm(t0.max_deviation),
            pct(t0.max_deviation),
            mm(first.relief),
            t.edge_length,
            mm(t.max_deviation),
            pct(t.max_deviation),
            if fit.kept {
                format!(", within {:.0} %", 100.0 * DEVIATION_PER_RELIEF)
            } else {
                ", the least found".to_owned()
            },
            fit.trials.len()
        ),
        (_, Some(t)) => format!(
            "{rule}; the remesh moves the part by up to {} mm ({:.0} % of the relief)",
            mm(t.max_deviation),
            pct(t.max_deviation)
        ),
        _ => rule.clone(),
    }
}

/// The warning for a part whose detail no automatic length kept, in the command's flags.
fn detail_warning(fit: &DetailFit, p: &FitParams, area: f64) -> String {
    let Some(best) = fit.chosen() else {
        return String::new();
    };
    let why = match fit.limit {
        Some(Limit::Floor) => format!(
            "finer than {} mm is under half the process's lateral resolution",
            p.min_edge_length
        ),
        Some(Limit::Budget) => format!(
            "a finer one would exceed --max-triangles {}",
            p.max_triangles
        ),
        Some(Limit::Trials) => format!("after {MAX_TRIALS} trial remeshes"),
        Some(Limit::Failed) | None => "a trial remesh failed".to_owned(),
    };
    let crossings = if best.new_self_intersecting_pairs > 0 {
        format!(
            " and leaves {} self-intersecting triangle pairs",
            best.new_self_intersecting_pairs
        )
    } else {
        String::new()
    };
    let advice = match fit.suggested {
        // Past the floor or the budget the suggestion is beyond the limit just named: say so
        // rather than "would keep it" (review of session 25).
        Some(l) if matches!(fit.limit, Some(Limit::Floor) | Some(Limit::Budget)) => format!(
            "keeping it would need about --edge-length {} (about {} k triangles before \
             decimation), past that limit; a deeper --height makes the loss relatively smaller",
            flag_value(l),
            (crate::estimate::triangles_for_edge_length(area, l) / 1e3).ceil()
        ),
        Some(l) => format!(
            "--edge-length {} would probably keep it (about {} k triangles before \
             decimation), or a deeper --height makes the loss relatively smaller",
            flag_value(l),
            (crate::estimate::triangles_for_edge_length(area, l) / 1e3).ceil()
        ),
        None => "a smaller --edge-length keeps closer to it".to_owned(),
    };
    format!(
        "the part has details finer than the automatic edge length can follow: at {} mm \
         the remesh moves the surface by up to {} mm{crossings}, {:.0} % of the {} mm relief \
         (the automatic choice keeps it within {:.0} %, {} mm; {why}); {advice}",
        best.edge_length,
        mm(best.max_deviation),
        100.0 * best.max_deviation / p.relief,
        mm(p.relief),
        100.0 * DEVIATION_PER_RELIEF,
        mm(fit.allowed_deviation),
    )
}

/// A scale warning in the terms of `solidtex texture`, whose user sets the remesh through
/// `--edge-length` (the stage's "remesh to …" names a stage they never wrote).
fn in_flags(w: &scale::Warning) -> String {
    match w {
        scale::Warning::Coarse { edge_length, .. } => {
            let wanted = w.wanted_edge_length().unwrap_or(0.0);
            let planned = match *edge_length {
                scale::EdgeLength::Measured(l) | scale::EdgeLength::Planned(l) => l,
            };
            format!(
                "{}; --edge-length {} resolves it (slow, and the process may not print it), or a \
                 --size {:.1}× larger (with any length set by a pattern flag or -p scaled alike)",
                w.problem(),
                flag_value(wanted),
                planned / wanted
            )
        }
        scale::Warning::Other(_) => w.to_string(),
    }
}

/// A length as a flag value: [`mm`] without trailing zeros (`0.05`, not `0.050`).
fn flag_value(x: f64) -> String {
    let s = mm(x);
    if s.contains('.') {
        s.trim_end_matches('0').trim_end_matches('.').to_owned()
    } else {
        s
    }
}

/// The repair stage's default `max_self_intersection_deviation` (mm), the least the one-command
/// path allows it.
const REPAIR_DEVIATION: f64 = 0.2;

/// The pattern JSON → a validated [`Pattern`], errors at `pattern.<field>`.
fn parse_pattern(pattern: &Value) -> Result<Pattern, PipelineError> {
    let typed: Pattern = serde_path_to_error::deserialize(pattern)
        .map_err(|e| crate::parse::located_error("pattern", pattern, &e))?;
    typed
        .validate()
        .map_err(|e| PipelineError::invalid(join_path("pattern", &e.field), e.message))?;
    Ok(typed)
}

fn check_length(name: &str, v: f64, max: f64) -> Result<(), PipelineError> {
    if !(v.is_finite() && v > 0.0 && v <= max) {
        return Err(PipelineError::invalid(
            name,
            format!("must be in (0, {max}] mm, got {v}"),
        ));
    }
    Ok(())
}

/// Peak-to-valley height of the relief (mm): the pattern's height or depth.
pub fn relief(pattern: &Pattern) -> f64 {
    pattern.relief()
}

/// A length in mm for messages: three decimals, or three significant digits below 0.01 mm (so
/// 0.0025 does not print as 0.003 or 0.002). The texture stage's own formatting.
pub fn mm(x: f64) -> String {
    scale::mm(x)
}

/// `L = clamp(0.22 · smallest, lateral/2, 1 mm)`, rounded down to two significant digits.
fn choose_edge_length(smallest: f64, process: &ProcessProfile) -> (f64, String) {
    let wanted = EDGE_PER_FEATURE * smallest;
    let floor = 0.5 * process.lateral_resolution;
    let (l, rule) = if wanted < floor {
        (
            floor,
            format!(
                "half the {} ({floor} mm): 0.22 × the smallest feature ({} mm) = {} mm is finer than the process prints",
                process.process.lateral_name(),
                mm(smallest),
                mm(wanted)
            ),
        )
    } else if wanted > MAX_EDGE_LENGTH {
        (
            MAX_EDGE_LENGTH,
            format!("the largest automatic edge length ({MAX_EDGE_LENGTH} mm)"),
        )
    } else {
        (
            wanted,
            format!(
                "0.22 × the smallest feature ({} mm), just under the quarter the texture needs",
                mm(smallest)
            ),
        )
    };
    (round_down_2(l), rule)
}

/// `t = max(min(2 % of the relief, layer/2), 0.001 mm)`, rounded down to two significant digits,
/// and at least [`TOLERANCE_PER_SPACING`] × `spacing` (the part's coordinates), rounded up.
fn choose_tolerance(relief: f64, process: &ProcessProfile, spacing: f64) -> (f64, String) {
    let floor = TOLERANCE_PER_SPACING * spacing;
    let (t, rule) = choose_tolerance_for_relief(relief, process);
    if t < floor {
        return (
            round_up_2(floor),
            format!(
                "{TOLERANCE_PER_SPACING} × the spacing of the part's coordinates ({spacing:.2e} mm: it lies far from the origin; near it a finer one holds)"
            ),
        );
    }
    (t, rule)
}

/// [`choose_tolerance`] from the relief and the process alone.
fn choose_tolerance_for_relief(relief: f64, process: &ProcessProfile) -> (f64, String) {
    let wanted = TOLERANCE_PER_RELIEF * relief;
    let cap = 0.5 * process.layer_height;
    let (t, rule) = if wanted > cap {
        (
            cap,
            format!("half a layer ({cap} mm), below 2 % of the relief ({wanted:.4} mm)"),
        )
    } else {
        (wanted, format!("2 % of the relief ({relief} mm)"))
    };
    if t < MIN_TOLERANCE {
        return (
            MIN_TOLERANCE,
            format!("the smallest automatic tolerance ({MIN_TOLERANCE} mm)"),
        );
    }
    (round_down_2(t), rule)
}

/// The guard's gap (audit15 C6): the process's narrowest line, as no process prints a clearance
/// narrower than that open (the guard's own default, 0.1 × the largest displacement, closed a
/// 0.4 mm slot to 0.05 mm, which any FFF print fuses); the guard's default when that is wider (a deep
/// relief on PolyJet). The guard caps each outward displacement so the gap it faces stays at
/// least this wide; a gap the part already has narrower than this is not narrowed at all (its
/// faces stay plain), so no existing gap is asked to be wider than it was.
pub fn choose_min_gap(max_abs_height: f64, process: &ProcessProfile) -> (f64, String) {
    let line = process.lateral_resolution;
    let default = 0.1 * max_abs_height;
    if default.is_finite() && default > line {
        return (
            round_down_2(default),
            format!(
                "the guard's default, 0.1 × the pattern's largest displacement (max |f|), wider than the {} ({line} mm)",
                process.process.lateral_name()
            ),
        );
    }
    (
        line,
        format!(
            "the {}: a narrower clearance fuses; narrower gaps of the part stay as they are",
            process.process.lateral_name()
        ),
    )
}

/// `x` rounded up to two significant digits (as [`round_down_2`], the other way).
pub fn round_up_2(x: f64) -> f64 {
    let down = round_down_2(x);
    if down >= x {
        return down;
    }
    let e = x.log10().floor() as i32 - 1;
    let step = 10f64.powi(e);
    format!("{:.*}", (-e).max(0) as usize, down + step)
        .parse()
        .unwrap_or(down + step)
}

/// `x` rounded down to two significant digits (0.4375 → 0.43), so printed pipelines read well.
fn round_down_2(x: f64) -> f64 {
    if !(x.is_finite() && x > 0.0) {
        return x;
    }
    let e = x.log10().floor() as i32 - 1;
    let scale = 10f64.powi(-e);
    let r = (x * scale * (1.0 + 1e-12)).floor() / scale;
    // Re-parse through the shortest decimal so the JSON shows `0.43`, not `0.42999999999999994`.
    format!("{r:.*}", (-e).max(0) as usize).parse().unwrap_or(r)
}

#[cfg(test)]
mod tests;
#[cfg(test)]
mod tests_fit;
#[cfg(test)]
mod tests_gap;

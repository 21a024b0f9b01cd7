//! `solidtex texture INPUT -o OUTPUT --pattern KIND`: one command to a print-ready file.
//!
//! Order: arguments and outputs are checked, the pattern is parsed and the parameters chosen
//! (all before the mesh is read); then the mesh is read, the choices printed, the budget
//! checked with a refusal that says what to change, and the pipeline run exactly as
//! `solidtex run` would run the printed JSON.

use std::path::Path;

use anyhow::{Context, Result, bail};
use serde_json::Value;
use solidtex_mesh::Mesh;
use solidtex_pipeline::auto::{
    AutoChoice, AutoParams, Trial, centre_on_part, fit_to_detail, piecewise_planar, round_up_2,
    texture_pipeline,
};
use solidtex_pipeline::estimate::f32_spacing;
use solidtex_pipeline::stages::texture::scale::{self, Refusal};
use solidtex_pipeline::{
    Budget, MAX_RUNNABLE_TRIANGLES, Pipeline, PipelineError, Plan, StageEstimate, beyond_machine,
    megabytes,
};

use super::Outcome;
use super::run::{execute_from, print_estimates, warn_before_running};
use crate::config::{Outputs, PipelineSource, Probe, RunConfig, Verbosity, verbosity};
use crate::memory::Memory;
use crate::mesh_io::{display_name, read_mesh};
use crate::texture_cli::TextureArgs;
use crate::ui;

/// Reads the part and makes the command's own refusals, the same for a run and for
/// `--print-pipeline` (audit20 F9: the printed pipeline of a part the command refuses ran in
/// `solidtex run`).
fn read_checked_part(
    args: &TextureArgs,
    choice: &AutoChoice,
    verbosity: Verbosity,
) -> Result<Mesh> {
    let mesh = read_mesh(&args.input)?;
    print_pattern(choice, verbosity);
    refuse_a_part_smaller_than_a_feature(&mesh, choice, &args.input)?;
    if args.no_repair {
        refuse_what_repair_would_fix(&mesh, &args.input)?;
    }
    Ok(mesh)
}

pub fn run(args: TextureArgs) -> Result<Outcome> {
    let verbosity = verbosity(args.quiet, args.verbose);
    if args.max_triangles == 0 {
        bail!("--max-triangles must be at least 1");
    }
    let pattern = args.pattern_json()?;
    let auto = args.auto_params()?;
    // Before the mesh is read: the pattern's own checks at its planned edge length.
    let (doc, choice) = built(texture_pipeline(&pattern, &auto), &args)?;
    let budget = Budget {
        max_triangles: args.max_triangles,
    };

    if args.print_pipeline {
        // The frame and the edge length are fitted to the part, so the printed pipeline is
        // the one that runs: the part is read for it.
        let mesh = read_checked_part(&args, &choice, verbosity)?;
        let (doc, choice) = fitted(&args, &pattern, &auto, &mesh, doc, &budget, verbosity)?;
        let text = serde_json::to_string_pretty(&doc)? + "\n";
        Pipeline::from_value(doc)
            .and_then(Plan::new)
            .context("the generated pipeline is invalid (please report this)")?;
        if verbosity != Verbosity::Quiet {
            print_lengths(&choice);
        }
        ui::out(text.trim_end())?;
        // The files named with it are not written (audit19 F7: said nowhere before).
        let named: Vec<String> = [args.output.as_ref(), args.report.as_ref()]
            .into_iter()
            .flatten()
            .map(|p| p.display().to_string())
            .collect();
        if !named.is_empty() && verbosity != Verbosity::Quiet {
            ui::note(&format!(
                "--print-pipeline prints the pipeline only: nothing written to {}",
                named.join(" or ")
            ));
        }
        return Ok(Outcome::Success);
    }
    let Some(output) = args.output.clone() else {
        bail!("give -o OUTPUT (or --print-pipeline)");
    };
    let outputs = Outputs::check(
        &args.input,
        None,
        &output,
        args.ascii,
        args.report.as_deref(),
        &args.preview,
        Probe::CreateFile,
    )?;

    let mesh = read_checked_part(&args, &choice, verbosity)?;
    let (doc, mut choice) = fitted(&args, &pattern, &auto, &mesh, doc, &budget, verbosity)?;
    // The trial remesh at the chosen length is the pipeline's remesh: continue from it.
    let head = choice.detail.as_mut().and_then(|d| d.head.take());
    if verbosity != Verbosity::Quiet {
        print_lengths(&choice);
    }
    let text = serde_json::to_string_pretty(&doc)? + "\n";
    let document = doc.clone();
    // The same parser and validation as `solidtex run`, so the printed JSON is what runs.
    let mut plan = Pipeline::from_value(doc)
        .and_then(Plan::new)
        .context("the generated pipeline is invalid (please report this)")?;
    // Pattern fields given (by `-p` or `--pattern-json`) that do nothing with the others, in
    // the command's terms: no stage path (audit26 F6).
    if verbosity != Verbosity::Quiet {
        for w in plan
            .warnings()
            .iter()
            .filter(|w| w.path.contains(".pattern."))
        {
            ui::warning(&format!("pattern field {}", w.message));
        }
    }
    let config = RunConfig {
        pipeline: PipelineSource::Generated(text),
        input: args.input.clone(),
        output,
        format: outputs.format,
        report: args.report.clone(),
        preview: outputs.preview,
        overrides: Vec::new(),
        document,
        budget,
        verbosity,
        dry_run: false,
        choices: Some(serde_json::to_value(&choice)?),
    };

    let input = plan.input_estimate(&mesh);
    let estimates = match plan.check_budget(&input, &config.budget) {
        Ok(e) => e,
        Err(PipelineError::OverBudget {
            triangles,
            stl_mb,
            memory_mb,
            limit,
            suggested,
            stage,
            ..
        }) => {
            let what = if stage == "remesh" {
                format!("remeshing at {} mm would make", choice.edge_length)
            } else if stage == "repair" {
                // Repair keeps the input's triangles: the input itself is over the limit.
                "the input itself has".to_owned()
            } else {
                format!("the {stage} stage would hold")
            };
            // Past any machine the figures are saturated (a corrupt coordinate): not printed.
            let size = match suggested {
                Some(_) => format!(
                    "about {} triangles ({} as binary STL, about {} of memory in {stage})",
                    millions(triangles),
                    megabytes(stl_mb),
                    megabytes(memory_mb)
                ),
                None => format!(
                    "far more than {} M triangles",
                    MAX_RUNNABLE_TRIANGLES / 1_000_000
                ),
            };
            let machine = Memory::of_this_machine().map(|m| m.total);
            let advice = match suggested {
                // No limit admits what the machine cannot hold (audit D5).
                Some(_) if machine.is_some_and(|total| memory_mb * 1e6 > total) => format!(
                    "it {}; {}",
                    beyond_machine(memory_mb, machine.unwrap_or(0.0)),
                    if stage == "repair" {
                        "the input is too large for this machine".to_owned()
                    } else {
                        "use a larger pattern (--size) or a coarser --edge-length".to_owned()
                    }
                ),
                // No pattern or edge length changes the input's own size.
                Some(n) if stage == "repair" => {
                    format!("use --max-triangles {n} if the machine can take it")
                }
                Some(n) => format!(
                    "use a larger pattern (--size), a coarser --edge-length, or \
                     --max-triangles {n} if the machine can take it"
                ),
                None => format!(
                    "no machine can run that (over {} M triangles): use a larger pattern \
                     (--size) or a coarser --edge-length{}",
                    MAX_RUNNABLE_TRIANGLES / 1_000_000,
                    size_hint(&mesh)
                ),
            };
            bail!(
                "refusing to texture {}: {what} {size}, more than --max-triangles {limit}; \
                 {advice}; nothing written",
                config.input.display(),
            )
        }
        Err(e) => return Err(e.into()),
    };
    warn_before_running(&mut plan, &input, &estimates, &config)?;
    if verbosity == Verbosity::Verbose {
        print_estimates(&estimates);
    } else if verbosity == Verbosity::Normal
        && let Some(e) = estimates.iter().find(|e| e.stage == "remesh")
    {
        ui::note(&format!(
            "estimated {} triangles after remeshing (~{:.1} MB STL before decimation)",
            millions(e.triangles),
            e.stl_mb
        ));
    }
    if verbosity != Verbosity::Quiet
        && let Some(note) = estimates
            .iter()
            .find(|e| e.stage == "remesh")
            .and_then(large_job_note)
    {
        ui::note(&note);
    }
    execute_from(&config, &plan, mesh, head)
}

/// The built pipeline, or the error in the command's terms: a refusal of the scale checks
/// with the flags that change it.
fn built(
    result: Result<(Value, AutoChoice), PipelineError>,
    args: &TextureArgs,
) -> Result<(Value, AutoChoice)> {
    match result {
        Ok(built) => Ok(built),
        Err(PipelineError::Refused { refusal, .. }) => {
            bail!(refusal_in_flags(&refusal, &args.input))
        }
        Err(e) => {
            let missing = e.to_string().contains("missing field");
            let error = anyhow::Error::new(e);
            let error = if missing && args.pattern_json.is_some() {
                // The flags' defaults apply to --pattern only.
                error.context(
                    "--pattern-json takes the whole pattern, every required field included \
                     (the --pattern defaults do not apply)",
                )
            } else {
                error
            };
            Err(error.context("cannot build the pipeline"))
        }
    }
}

/// The pipeline fitted to the part: an axis-bound pattern (wood) centred on it, and the
/// automatic edge length fitted to its detail (trial remeshes,
/// `solidtex_pipeline::auto::fit_to_detail`). The length is unchanged for a given
/// `--edge-length`, and when the pattern's length is over the budget already (the budget
/// check refuses that, before any remesh). A part whose best remesh still moves it by the
/// whole relief is refused without `--force`, like the scale checks.
fn fitted(
    args: &TextureArgs,
    pattern: &Value,
    auto: &AutoParams,
    mesh: &Mesh,
    doc: Value,
    budget: &Budget,
    verbosity: Verbosity,
) -> Result<(Value, AutoChoice)> {
    let bb = mesh.bounding_box();
    let far = [bb.min, bb.max]
        .iter()
        .fold(0.0f32, |m, c| m.max(c.abs().max_element()));
    let auto = &AutoParams {
        coordinate_spacing: f32_spacing(f64::from(far)),
        ..auto.clone()
    };
    let (pattern, origin) = centre_on_part(pattern, mesh);
    let with_origin = |(doc, mut choice): (Value, AutoChoice)| {
        if let Some([x, y, _]) = origin {
            choice.frame_origin = origin;
            if verbosity != Verbosity::Quiet {
                ui::note(&format!(
                    "{} rings centred on the vertical axis through the part's centre, (x, y) = \
                     ({}, {}) mm (-p frame='{{\"origin\": [X, Y, 0]}}' moves it)",
                    choice.pattern,
                    // f32 box corners halved: 60.000001 printed as 60.000 (audit17 E2).
                    solidtex_pipeline::auto::mm(x),
                    solidtex_pipeline::auto::mm(y)
                ));
            }
        }
        (doc, choice)
    };
    let first_length = doc["stages"]
        .as_array()
        .and_then(|s| s.iter().find(|s| s["stage"] == "remesh"))
        .map(|s| s["edge_length"].clone())
        .unwrap_or_default();
    // A plan the run would refuse (the triangle budget, or more memory than the machine has)
    // gets no trials either: they are its remesh, and would fill the machine first (audit26
    // F3: a 300 mm part at 0.22 mm grew to 6.3 GB in a trial before the run's refusal).
    let over = Pipeline::from_value(doc)
        .and_then(Plan::new)
        .map(|p| match p.check_budget(&p.input_estimate(mesh), budget) {
            Err(_) => true,
            Ok(estimates) => Memory::of_this_machine()
                .is_some_and(|m| crate::memory::check(&estimates, m).is_err()),
        })
        .unwrap_or(true);
    if auto.edge_length.is_some() || over {
        return Ok(with_origin(built(texture_pipeline(&pattern, auto), args)?));
    }
    // A piecewise-planar part skips the trials (the fit finds the same after its repair).
    if verbosity != Verbosity::Quiet && !piecewise_planar(mesh, REMESH_FEATURE_ANGLE) {
        ui::note(&format!(
            "checking that remeshing at {} mm keeps the part's shape (trial remeshes; \
             --edge-length skips them)",
            first_length
        ));
    }
    let spinner = crate::progress::Spinner::start("fitting the edge length", verbosity);
    let mut on_trial = |t: &Trial| {
        if verbosity == Verbosity::Verbose {
            spinner.suspend(|| {
                ui::note(&format!(
                    "trial remesh at {} mm: {} triangles, deviation {} mm, {:.2} s",
                    t.edge_length,
                    t.triangles,
                    solidtex_pipeline::auto::mm(t.max_deviation),
                    t.seconds
                ))
            });
        }
    };
    let fit = fit_to_detail(
        &pattern,
        auto,
        mesh,
        budget.max_triangles,
        &mut on_trial,
        &spinner,
    );
    drop(spinner);
    let (doc, fitted) = with_origin(built(fit, args)?);
    if let Some(fit) = &fitted.detail
        && let Some(best) = fit.chosen()
        && !fit.kept
        && best.max_deviation >= fitted.relief
        && !args.force
    {
        let advice = match fit.suggested {
            Some(l) => format!("use --edge-length {} (slow)", flag_value(l)),
            None => "use a smaller --edge-length".to_owned(),
        };
        bail!(
            "refusing to texture {}: the part has details finer than the automatic edge length \
             can follow: at {} mm the remesh moves its surface by up to {} mm, as much as the \
             {} mm relief, so the part would lose more shape than the texture adds; {advice}, \
             a deeper --height, or --force to texture it anyway; nothing written",
            display_name(&args.input),
            best.edge_length,
            solidtex_pipeline::auto::mm(best.max_deviation),
            solidtex_pipeline::auto::mm(fitted.relief),
        );
    }
    // Not even with --force: the run would stop after the remesh, whose crossings no later
    // stage removes (`Plan::run_from`'s check for doomed stages).
    if let Some(crossing) = fitted.detail.as_ref().and_then(|f| f.every_trial_crosses()) {
        bail!(
            "refusing to texture {}: {crossing}; an --edge-length of your own may mesh it \
             without crossings; nothing written",
            display_name(&args.input)
        );
    }
    Ok((doc, fitted))
}

/// The remesh stage's default feature angle (degrees), above which it keeps an edge.
const REMESH_FEATURE_ANGLE: f64 = 45.0;

/// A length as a flag value, without trailing zeros.
fn flag_value(x: f64) -> String {
    let s = solidtex_pipeline::auto::mm(x);
    if s.contains('.') {
        s.trim_end_matches('0').trim_end_matches('.').to_owned()
    } else {
        s
    }
}

/// The scale checks' refusal before any work (`run` and `texture`): in the one-command path's
/// terms (its flags) when it comes from there, else with the stage path and the override that
/// forces it.
pub fn refusal_error(e: PipelineError, config: &RunConfig) -> anyhow::Error {
    let label = config.pipeline.label();
    match e {
        PipelineError::Refused { refusal, .. } if config.choices.is_some() => {
            anyhow::anyhow!(refusal_in_flags(&refusal, &config.input))
        }
        PipelineError::Refused { ref path, .. } => anyhow::anyhow!(
            "pipeline {label}: {e} (`--set {path}.force=true` forces it); nothing run, nothing \
             written to {}",
            config.output.display()
        ),
        e => anyhow::Error::new(e).context(format!("pipeline {label}")),
    }
}

/// A refusal of the texture stage itself at `stages[index]` (its mesh was coarser than the
/// plan's estimate), worded as [`refusal_error`] words the plan's; the caller adds what was not
/// written.
pub fn stage_refusal(refusal: &Refusal, index: usize, config: &RunConfig) -> String {
    if config.choices.is_some() {
        let text = refusal_in_flags(refusal, &config.input);
        return text
            .strip_suffix("; nothing written")
            .unwrap_or(&text)
            .to_owned();
    }
    format!(
        "{}: stages[{index}] (texture): {refusal} (`--set stages[{index}].force=true` forces it)",
        config.pipeline.label()
    )
}

/// A refusal of the scale checks with the flags that change it: `--size`, `--height`,
/// `--edge-length`, `--force`.
fn refusal_in_flags(refusal: &Refusal, input: &std::path::Path) -> String {
    let mm = solidtex_pipeline::auto::mm;
    let advice = match *refusal {
        Refusal::UnderSampled {
            smallest_feature: s,
            edge_length: l,
            ..
        } => format!(
            "use a larger --size ({:.1}× or more for a resolved texture), or a finer \
             --edge-length ({} mm, slow, and the process may not print it)",
            l / (scale::EDGE_PER_FEATURE * s),
            mm(scale::EDGE_PER_FEATURE * s)
        ),
        Refusal::Steep {
            smallest_feature: s,
            ..
        } => format!(
            "use a smaller --height (at most {} mm; up to {} mm is textured with a warning) or a \
             larger --size",
            mm(scale::WARN_RELIEF_PER_FEATURE * s),
            mm(scale::MAX_RELIEF_PER_FEATURE * s)
        ),
        Refusal::ReliefOverPart { middle_side, .. } => format!(
            "use a smaller --height (at most {} mm), or scale the part to millimetres first",
            mm(scale::WARN_RELIEF_PER_PART * middle_side)
        ),
    };
    format!(
        "refusing to texture {}: {}; {advice}, or --force to texture it anyway; nothing written",
        display_name(input),
        refusal.problem()
    )
}

/// Remeshed triangles from which the plan says how long the run will take (audit25 F6: the
/// vase with the defaults ran 1–3 minutes without a word on it).
const LARGE_JOB_TRIANGLES: u64 = 1_000_000;

/// CPU microseconds per remeshed triangle of a whole run (remesh, texture with the guard,
/// decimate, check, write), measured on 2 cores: a plane-faced part through the remesher's
/// planar path (the study cube, 2.2–7 M triangles: 6.5–8.2, docs/performance.md), and a curved
/// one through its iterations (the shared vase, 2.5–3.2 M triangles: 29 to over 35).
const MICROSECONDS_PER_TRIANGLE_PLANAR: (f64, f64) = (6.0, 9.0);
/// See [`MICROSECONDS_PER_TRIANGLE_PLANAR`].
const MICROSECONDS_PER_TRIANGLE_CURVED: (f64, f64) = (25.0, 45.0);

/// A note on how long a large run takes, and the coarser edge length that halves its size;
/// `None` below [`LARGE_JOB_TRIANGLES`]. CPU seconds on two cores: the wall time on a
/// laptop of more cores is shorter, on a loaded machine longer.
fn large_job_note(remesh: &StageEstimate) -> Option<String> {
    if remesh.triangles < LARGE_JOB_TRIANGLES {
        return None;
    }
    // The remesh estimate keeps the input's crease angle only for a plane-faced part.
    let planar = remesh.mesh.planar_crease_deg.is_some();
    let (lo, hi) = if planar {
        MICROSECONDS_PER_TRIANGLE_PLANAR
    } else {
        MICROSECONDS_PER_TRIANGLE_CURVED
    };
    let n = remesh.triangles as f64;
    let coarser = round_up_2(remesh.mesh.edge_length * std::f64::consts::SQRT_2);
    Some(format!(
        "a large job: {} triangles take about {} of CPU on 2 cores ({}); --edge-length {} \
         makes about half as many (coarser than the pattern asks: it comes out cruder)",
        millions(remesh.triangles),
        duration_range(n * lo * 1e-6, n * hi * 1e-6),
        if planar {
            "flat faces remesh fast"
        } else {
            "curved surfaces remesh by iterations, the slow part"
        },
        coarser,
    ))
}

/// A range of seconds in one unit: `"37–55 s"`, or `"1.3–2.4 min"` once its top reaches 90 s.
fn duration_range(lo: f64, hi: f64) -> String {
    if hi < 90.0 {
        format!("{:.0}–{:.0} s", lo.max(1.0), hi.max(1.0))
    } else {
        format!("{:.1}–{:.1} min", lo / 60.0, hi / 60.0)
    }
}

/// `1234567` → `1.23 M`, `12345` → `12.3 k`.
fn millions(n: u64) -> String {
    match n {
        n if n >= 1_000_000 => format!("{:.2} M", n as f64 / 1e6),
        n if n >= 1_000 => format!("{:.1} k", n as f64 / 1e3),
        n => n.to_string(),
    }
}

/// A note on an input far larger than any printer: wrong units or a corrupt coordinate are then
/// more likely than a real part (empty for ordinary sizes).
/// A part smaller than one feature of the pattern would come out untextured (a 0.02 mm cube: 12
/// triangles in, 12 out) after all the work: almost always a part exported in other units.
fn refuse_a_part_smaller_than_a_feature(
    mesh: &Mesh,
    choice: &AutoChoice,
    input: &Path,
) -> Result<()> {
    let b = mesh.bounding_box();
    let extent = f64::from(b.size().max_element());
    if b.is_empty() || extent >= choice.smallest_feature {
        return Ok(());
    }
    // The unit that brings the part closest to a typical 50 mm.
    let typical = |f: f64| (extent * f / 50.0).log10().abs();
    let (unit, factor) = [("inches", 25.4), ("metres", 1000.0)]
        .into_iter()
        .min_by(|a, b| typical(a.1).total_cmp(&typical(b.1)))
        .unwrap_or(("inches", 25.4));
    bail!(
        "refusing to texture {}: the part is only {} mm across, smaller than one feature of the \
         pattern ({} mm), so nothing would be textured; was it exported in {unit}? Scale it first \
         (`solidtex run` with {{\"stage\": \"scale\", \"factor\": {factor}}}), or give a smaller \
         --size; nothing written",
        display_name(input),
        solidtex_pipeline::auto::mm(extent),
        solidtex_pipeline::auto::mm(choice.smallest_feature),
    )
}

/// With `--no-repair` nothing fixes the input, and the final check would refuse a broken one
/// only after every stage ran: its exact topological tests (open, non-manifold, misoriented,
/// inside-out) come first. Degenerate triangles are left to that check (its area rule).
fn refuse_what_repair_would_fix(mesh: &Mesh, input: &Path) -> Result<()> {
    let t = solidtex_mesh::topology::analyze(mesh);
    let mut defects = Vec::new();
    if !t.watertight {
        defects.push(format!("{} open edges", t.open_edges));
    }
    if !t.edge_manifold || !t.vertex_manifold {
        defects.push(format!(
            "{} non-manifold edges and {} non-manifold vertices",
            t.non_manifold_edges, t.non_manifold_vertices
        ));
    }
    if !t.consistently_oriented {
        defects.push(format!(
            "{} inconsistently oriented edges",
            t.inconsistent_edges
        ));
    } else if mesh.signed_volume() < 0.0 {
        defects.push("inside-out (negative volume)".to_owned());
    }
    if defects.is_empty() {
        // Crossings too: otherwise every stage runs and the final check fails on them
        // (audit15 C8). One scan, as `check` does, stopping at the first pair.
        use solidtex_mesh::intersect::{first_self_intersection, pair_scan_bvh};
        if let Some([a, b]) = first_self_intersection(mesh, &pair_scan_bvh(mesh)) {
            defects.push(format!("it crosses itself, e.g. triangles {a} and {b}"));
        }
    }
    if defects.is_empty() {
        return Ok(());
    }
    bail!(
        "refusing to texture {} with --no-repair: the input is not print-ready ({}), which the \
         repair stage would fix; drop --no-repair; nothing written",
        display_name(input),
        defects.join(", ")
    )
}

fn size_hint(mesh: &Mesh) -> String {
    let b = mesh.bounding_box();
    let extent = b.size().max_element();
    if !b.is_empty() && extent > 10_000.0 {
        format!(
            "; the input is {extent:.3e} mm across: is it in the wrong units, or is a \
             coordinate corrupt?"
        )
    } else {
        String::new()
    }
}

/// The pattern and process lines of the choices (before any trial remesh).
fn print_pattern(c: &AutoChoice, verbosity: Verbosity) {
    if verbosity == Verbosity::Quiet {
        return;
    }
    let p = &c.process;
    ui::note(&format!(
        "pattern {}: smallest feature {} mm, relief {} mm",
        c.pattern,
        solidtex_pipeline::auto::mm(c.smallest_feature),
        solidtex_pipeline::auto::mm(c.relief)
    ));
    ui::note(&format!(
        "process {}: layer {} mm, {} {} mm",
        p.process.name(),
        p.layer_height,
        p.process.lateral_name(),
        p.lateral_resolution
    ));
}

/// The chosen lengths and the plan's warnings.
fn print_lengths(c: &AutoChoice) {
    ui::note(&format!(
        "remesh edge length {} mm ({})",
        c.edge_length, c.edge_length_rule
    ));
    ui::note(&format!(
        "decimate tolerance {} mm ({})",
        c.tolerance, c.tolerance_rule
    ));
    let how = if c.min_gap_rule == "given" {
        ""
    } else {
        "; --min-gap sets it"
    };
    ui::note(&format!(
        "narrowest gap the texture leaves {} mm ({}{how})",
        c.min_gap, c.min_gap_rule
    ));
    for w in &c.warnings {
        ui::warning(w);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use solidtex_pipeline::MeshEstimate;

    /// A remesh estimate of `triangles` at edge `l`, plane-faced or not.
    fn remesh_estimate(triangles: u64, l: f64, planar: bool) -> StageEstimate {
        let mesh = MeshEstimate {
            triangles: triangles as f64,
            area_mm2: 2400.0,
            bbox_min: [0.0; 3],
            bbox_max: [20.0; 3],
            edge_length: l,
            peak_bytes: 0.0,
            planar_crease_deg: planar.then_some(90.0),
            sizes: None,
        };
        StageEstimate {
            stage: "remesh",
            triangles,
            stl_mb: 0.0,
            peak_memory_mb: 0.0,
            mesh,
        }
    }

    /// Large runs get their time range (the path's rate times the count) and the edge length
    /// of half the triangles (√2 × L rounded up, so that it does halve them); small ones none.
    #[test]
    fn large_jobs_say_how_long_they_take() {
        assert_eq!(large_job_note(&remesh_estimate(999_999, 0.05, true)), None);
        let planar = large_job_note(&remesh_estimate(6_160_000, 0.03, true)).unwrap();
        // 6.16 M × 6–9 µs.
        assert!(planar.contains("about 37–55 s of CPU"), "{planar}");
        assert!(planar.contains("flat faces"), "{planar}");
        assert!(planar.contains("--edge-length 0.043 "), "{planar}");
        let curved = large_job_note(&remesh_estimate(3_220_000, 0.2, false)).unwrap();
        // 3.22 M × 25–45 µs = 80–145 s.
        assert!(curved.contains("about 1.3–2.4 min of CPU"), "{curved}");
        assert!(curved.contains("curved surfaces"), "{curved}");
        assert!(curved.contains("--edge-length 0.29 "), "{curved}");
    }
}

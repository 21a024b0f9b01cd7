//! `solidtex run PIPELINE INPUT -o OUTPUT`: validate, estimate, run, write.
//!
//! Order matters: every check that needs no mesh comes first (arguments, pipeline, overrides,
//! parameter ranges, stage order), then the input is read and the plan's size estimate is
//! checked against the budget, then the stages run; the output is written only after all of them
//! succeeded, atomically.

use std::path::Path;

use anyhow::{Context, Result};
use serde::Serialize;
use solidtex_pipeline::stages::texture::scale_checks;
use solidtex_pipeline::unrepaired::{Unrepaired, unrepaired_input};
use solidtex_pipeline::{
    Head, MeshEstimate, MeshSummary, Pipeline, Plan, RunReport, StageError, StageEstimate,
    apply_override, parse_json,
};

use std::io::Write;

use solidtex_mesh::Mesh;
use solidtex_mesh::atomic_file::{Prepared, commit_all, prepare_atomically};

use super::{Outcome, preview};
use crate::cli::RunArgs;
use crate::config::{RunConfig, Verbosity};
use crate::memory::{self, Memory};
use crate::mesh_io::{display_name, prepare_mesh, read_mesh};
use crate::progress::{CliObserver, same_problem};
use crate::ui;

/// The `--report` file.
#[derive(Serialize)]
struct ReportJson<'a> {
    pipeline: String,
    /// `run`'s `--set` assignments, in order, as given (audit18 F7: a report of a preset run
    /// with overrides could not be reproduced).
    overrides: &'a [String],
    /// The document that ran: the pipeline with the overrides applied, defaults not filled in
    /// (for `texture`, the generated pipeline): saved as a file, `solidtex run` repeats the run.
    effective_pipeline: &'a serde_json::Value,
    /// `solidtex texture` only: the automatic choices and why.
    #[serde(skip_serializing_if = "Option::is_none")]
    choices: Option<&'a serde_json::Value>,
    input: &'a MeshSummary,
    stages: &'a [solidtex_pipeline::StageRecord],
    output: Option<&'a MeshSummary>,
    warnings: Vec<String>,
    #[serde(skip_serializing_if = "Option::is_none")]
    error: Option<String>,
}

pub fn run(args: RunArgs) -> Result<Outcome> {
    let mut config = RunConfig::from_args(args)?;
    let (mut plan, document) = load_plan(&config)?;
    config.document = document;
    let label = config.pipeline.label();
    if config.verbosity != Verbosity::Quiet {
        for w in plan.warnings() {
            ui::warning(&format!("pipeline {label}: {w}"));
        }
    }
    let mesh = read_mesh(&config.input)?;
    match unrepaired_input(&plan, &mesh) {
        Some(Unrepaired::Refuse(m)) => {
            anyhow::bail!(
                "refusing pipeline {label} on {}: {m}; nothing run, nothing written",
                display_name(&config.input)
            )
        }
        Some(Unrepaired::Warn(m)) if config.verbosity != Verbosity::Quiet => {
            ui::warning(&format!("pipeline {label}: {m}"));
        }
        _ => {}
    }
    let input = plan.input_estimate(&mesh);
    let estimates = match plan.check_budget(&input, &config.budget) {
        Ok(e) => e,
        Err(e) => {
            let machine = Memory::of_this_machine().and_then(|m| e.over_machine(m.total));
            match machine {
                Some(m) => anyhow::bail!("pipeline {label}: {m}"),
                None => return Err(anyhow::Error::new(e).context(format!("pipeline {label}"))),
            }
        }
    };
    warn_before_running(&mut plan, &input, &estimates, &config)?;
    if config.verbosity == Verbosity::Verbose {
        print_estimates(&estimates);
    }
    if config.dry_run {
        if config.verbosity != Verbosity::Quiet {
            ui::note(&format!(
                "dry run: pipeline {label} is valid for {} ({} triangles) and within the budget; nothing run, nothing written",
                display_name(&config.input),
                mesh.triangles.len()
            ));
        }
        return Ok(Outcome::Success);
    }
    execute(&config, &plan, mesh)
}

/// Runs a checked plan on the input mesh and writes the output, the preview and the report.
/// Nothing is written unless every stage succeeded, and no file is replaced unless all of them
/// were written completely (the preview is rendered first, then each is written into a
/// temporary, then they are renamed into place).
pub fn execute(config: &RunConfig, plan: &Plan, mesh: Mesh) -> Result<Outcome> {
    execute_from(config, plan, mesh, None)
}

/// [`execute`], continuing after `head`'s stages when they are the plan's first ones
/// ([`Plan::run_from`]).
pub fn execute_from(
    config: &RunConfig,
    plan: &Plan,
    mesh: Mesh,
    head: Option<Head>,
) -> Result<Outcome> {
    let label = config.pipeline.label();
    let mut observer = CliObserver::new(config.verbosity, said_before(plan, config));
    match plan.run_from(mesh, head, &mut observer) {
        Ok((mesh, mut report)) => {
            let warnings = all_warnings(plan, &report, config);
            let picture = match &config.preview {
                Some(p) => Some((&p.path, preview::render_result(&mesh, &p.params)?)),
                None => None,
            };
            name_files(&mut report, config);
            let mut outputs = prepare_outputs(config, &mesh, picture.as_ref(), &report, warnings)?;
            // The mesh last: once it is replaced, so are the picture and report that go with it.
            outputs.rotate_left(1);
            commit_all(outputs)?;
            // `run` stays silent off a terminal (scripts); `texture` talks to a person.
            let announce = config.verbosity == Verbosity::Verbose
                || (config.choices.is_some() && config.verbosity == Verbosity::Normal);
            if announce {
                let written = std::iter::once(&config.output)
                    .chain(picture.as_ref().map(|(p, _)| *p))
                    .map(|p| p.display().to_string())
                    .collect::<Vec<_>>()
                    .join(" and ");
                ui::note(&format!(
                    "wrote {written} ({} triangles, {})",
                    mesh.triangles.len(),
                    config.format.label()
                ));
            }
            Ok(Outcome::Success)
        }
        Err(failure) => {
            let mut message = match (failure.refusal(), failure.hint(plan)) {
                // The stage measured what the plan's estimate passed (a decimate before it
                // lengthened the edges): the same words as the plan's refusal.
                (Some(refusal), _) => super::texture::stage_refusal(refusal, failure.index, config),
                (None, Some(hint)) => format!("{label}: {failure}; {hint}"),
                (None, None) => format!("{label}: {failure}"),
            };
            // A stage's advice is in its own parameters ("raise the repair stage's limits"),
            // which the one-command path has no flags for (audit19 F9): say how to reach them.
            // The decimate tolerance and the edge length have flags (audit21 F7: a far part's
            // tolerance failure was told there were none).
            if config.choices.is_some()
                && failure.refusal().is_none()
                && !matches!(failure.error, StageError::CheckFailed { .. })
            {
                message.push_str(&match failure.stage {
                    "decimate" => "; `solidtex texture --tolerance MM` sets this stage's \
                                   tolerance"
                        .to_owned(),
                    "remesh" => "; `solidtex texture --edge-length MM` sets this stage's edge \
                                 length"
                        .to_owned(),
                    _ => format!(
                        "; `solidtex texture` has no flags for stages[{}]'s own parameters: save \
                         the pipeline with --print-pipeline, change them there and run it with \
                         `solidtex run`",
                        failure.index
                    ),
                });
            }
            let mut report = failure.report.clone();
            let warnings = all_warnings(plan, &report, config);
            name_files(&mut report, config);
            if let Some(path) = &config.report {
                write_report(path, config, &report, warnings, Some(message.clone()))?;
            }
            if failure.is_check_failure() {
                ui::error(&format!(
                    "{message}; nothing written to {}",
                    config.output.display()
                ));
                Ok(Outcome::CheckFailed)
            } else {
                Err(anyhow::anyhow!(
                    "{message}; nothing written to {}",
                    config.output.display()
                ))
            }
        }
    }
}

/// Writes the output mesh, the preview and the report completely into temporaries beside
/// them, replacing nothing yet (audit14 B6: a failed picture or report used to delete the
/// user's previous mesh, which the new one had replaced already). On a failure the ones
/// prepared are deleted and the error says that no file was changed. A FIFO or device output
/// is written into at once, so the report (the one most likely `/dev/stdout`) comes last.
fn prepare_outputs(
    config: &RunConfig,
    mesh: &Mesh,
    picture: Option<&(&std::path::PathBuf, solidtex_preview::Image)>,
    report: &RunReport,
    warnings: Vec<String>,
) -> Result<Vec<Prepared>> {
    let mut prepared = Vec::new();
    let prepare_all = || -> Result<()> {
        prepared.push(prepare_mesh(&config.output, mesh, config.format)?);
        if let Some((path, image)) = picture {
            prepared.push(preview::prepare_result(path, image)?);
        }
        if let Some(path) = &config.report {
            prepared.push(prepare_report(path, config, report, warnings, None)?);
        }
        Ok(())
    };
    let Err(e) = prepare_all() else {
        return Ok(prepared);
    };
    let fed: Vec<String> = prepared
        .iter()
        .filter(|p| p.written_into())
        .map(|p| p.path().display().to_string())
        .collect();
    drop(prepared);
    let unchanged = if fed.is_empty() {
        "no file was changed".to_owned()
    } else {
        format!(
            "no file was replaced ({}, not a regular file, received its data already)",
            fed.join(", ")
        )
    };
    Err(anyhow::anyhow!("{e:#}; {unchanged}"))
}

/// Once the input is known, before any work: refuses a plan that needs more memory than the
/// machine has or a texture its mesh cannot carry (the texture stages' scale checks on the
/// plan's estimates), and prints the warnings about memory, about a part far from the origin and
/// the scale checks', keeping the first two with the plan's warnings for the report (the texture
/// stage reports its scale warnings itself, measured on its mesh). Scale warnings the one-command
/// path's choices printed already are not printed again.
pub fn warn_before_running(
    plan: &mut Plan,
    input: &MeshEstimate,
    estimates: &[StageEstimate],
    config: &RunConfig,
) -> Result<()> {
    let label = config.pipeline.label();
    plan.precision_refusal(input, estimates)
        .with_context(|| format!("pipeline {label}"))?;
    let scale = scale_checks(plan, input, estimates)
        .map_err(|e| super::texture::refusal_error(e, config))?;
    let memory = match Memory::of_this_machine() {
        Some(m) => memory::check(estimates, m).with_context(|| format!("pipeline {label}"))?,
        None => None,
    };
    let quiet = config.verbosity == Verbosity::Quiet;
    for w in plan
        .precision_warning(input, estimates)
        .into_iter()
        .chain(memory)
    {
        if !quiet {
            ui::warning(&format!("pipeline {label}: {w}"));
        }
        plan.push_warning(w);
    }
    // Kept with the plan's warnings: the stage's own measure of the same problem, which it
    // reports in its record, is then not printed again (the observer and `all_warnings` drop
    // it). The one-command path words the same problem with its flags: same figures, other
    // advice, printed once; so is a far part, whose precision warning above names the stage it
    // hurts.
    let said = said_before(plan, config);
    for w in scale {
        let problem = w.warning.problem();
        if said.iter().any(|s| same_problem(s, &problem)) {
            continue;
        }
        if !quiet {
            ui::warning(&format!("pipeline {label}: {w}"));
        }
        plan.push_warning(solidtex_pipeline::PlanWarning {
            path: w.path.clone(),
            message: format!("`texture`: {}", w.warning),
        });
    }
    Ok(())
}

/// The one-command path's choice warnings, as `solidtex texture` printed them.
fn choice_warnings(config: &RunConfig) -> Vec<String> {
    config
        .choices
        .as_ref()
        .and_then(|c| c["warnings"].as_array())
        .into_iter()
        .flatten()
        .filter_map(|w| w.as_str().map(str::to_owned))
        .collect()
}

/// What was printed before the stages ran: the choices' warnings and the plan's.
fn said_before(plan: &Plan, config: &RunConfig) -> Vec<String> {
    let mut said = choice_warnings(config);
    said.extend(plan.warnings().iter().map(|w| w.message.clone()));
    said
}

/// Every warning the run printed, for the report: the choices' (`solidtex texture`), the plan's,
/// then each stage's with its path (the stages print theirs as they finish; a script reading
/// the report sees them here at once), less the stage warnings of a problem said before the
/// run (the observer did not print them; the stage's record keeps them).
fn all_warnings(plan: &Plan, report: &RunReport, config: &RunConfig) -> Vec<String> {
    let said = said_before(plan, config);
    let stage_warnings = report.stages.iter().enumerate().flat_map(|(i, record)| {
        let list = record.metrics.get("warnings").and_then(|w| w.as_array());
        let said = &said;
        list.into_iter()
            .flatten()
            .filter_map(|w| w.as_str())
            .filter(move |w| !said.iter().any(|s| same_problem(s, w)))
            .map(move |w| format!("stages[{i}] ({}): {w}", record.stage))
    });
    choice_warnings(config)
        .into_iter()
        .chain(plan.warnings().iter().map(ToString::to_string))
        .chain(stage_warnings)
        .collect()
}

/// Pipeline text → JSON → overrides → parsed → validated plan, and the document it was parsed
/// from (overrides applied).
fn load_plan(config: &RunConfig) -> Result<(Plan, serde_json::Value)> {
    let label = config.pipeline.label();
    let text = config.pipeline.text()?;
    let mut doc = parse_json(&text).with_context(|| format!("pipeline {label}"))?;
    for assignment in &config.overrides {
        apply_override(&mut doc, assignment).with_context(|| format!("pipeline {label}"))?;
    }
    let pipeline =
        Pipeline::from_value(doc.clone()).with_context(|| format!("pipeline {label}"))?;
    let plan = Plan::new(pipeline).with_context(|| format!("pipeline {label}"))?;
    Ok((plan, doc))
}

fn name_files(report: &mut RunReport, config: &RunConfig) {
    report.input.file = Some(config.input.display().to_string());
    if let Some(out) = &mut report.output {
        out.file = Some(config.output.display().to_string());
    }
}

pub fn print_estimates(estimates: &[StageEstimate]) {
    // A decimation's output is estimated as its input (how much it removes depends on the
    // surface): from there on the figures are bounds, not estimates (audit25 F7: "~554 257"
    // printed for a decimate stage that kept 17 566).
    let mut bound = false;
    for (i, e) in estimates.iter().enumerate() {
        bound |= e.stage == "decimate";
        let about = if bound { "≤" } else { "~" };
        ui::note(&format!(
            "plan [{}/{}] {:<12} {about}{} triangles, {about}{:.1} MB STL, ~{:.1} MB peak memory",
            i + 1,
            estimates.len(),
            e.stage,
            e.triangles,
            e.stl_mb,
            e.peak_memory_mb
        ));
    }
}

/// Writes the report atomically, so a reader never sees half a file.
fn write_report(
    path: &Path,
    config: &RunConfig,
    report: &RunReport,
    warnings: Vec<String>,
    error: Option<String>,
) -> Result<()> {
    prepare_report(path, config, report, warnings, error)?
        .commit()
        .with_context(|| format!("cannot write the report {}", path.display()))
}

/// The report written completely beside `path`, to be committed.
fn prepare_report(
    path: &Path,
    config: &RunConfig,
    report: &RunReport,
    warnings: Vec<String>,
    error: Option<String>,
) -> Result<Prepared> {
    let json = ReportJson {
        pipeline: config.pipeline.label(),
        overrides: &config.overrides,
        effective_pipeline: &config.document,
        choices: config.choices.as_ref(),
        input: &report.input,
        stages: &report.stages,
        output: report.output.as_ref(),
        warnings,
        error,
    };
    let text = serde_json::to_string_pretty(&json)? + "\n";
    let fail = |e: std::io::Error| {
        anyhow::Error::new(e).context(format!("cannot write the report {}", path.display()))
    };
    prepare_atomically(path, ".json.tmp", fail, |w| {
        w.write_all(text.as_bytes()).map_err(fail)
    })
}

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
use solidtex_pipeline::{
    MeshEstimate, MeshSummary, Pipeline, Plan, RunReport, StageEstimate, apply_override, parse_json,
};

use std::io::Write;

use solidtex_mesh::Mesh;
use solidtex_mesh::atomic_file::write_atomically;

use super::{Outcome, preview};
use crate::cli::RunArgs;
use crate::config::{RunConfig, Verbosity};
use crate::memory::{self, Memory};
use crate::mesh_io::{display_name, read_mesh, write_mesh};
use crate::progress::CliObserver;
use crate::ui;

/// The `--report` file.
#[derive(Serialize)]
struct ReportJson<'a> {
    pipeline: String,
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
    let config = RunConfig::from_args(args)?;
    let mut plan = load_plan(&config)?;
    let label = config.pipeline.label();
    if config.verbosity != Verbosity::Quiet {
        for w in plan.warnings() {
            ui::warning(&format!("pipeline {label}: {w}"));
        }
    }
    let mesh = read_mesh(&config.input)?;
    let input = MeshEstimate::of_mesh(&mesh);
    let estimates = plan
        .check_budget(&input, &config.budget)
        .with_context(|| format!("pipeline {label}"))?;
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

/// Runs a checked plan on the input mesh and writes the output (then the preview and the
/// report). Nothing is written unless every stage succeeded; the preview is rendered before the
/// output is written, so a rendering problem leaves no file behind.
pub fn execute(config: &RunConfig, plan: &Plan, mesh: Mesh) -> Result<Outcome> {
    let label = config.pipeline.label();
    let mut observer = CliObserver::new(config.verbosity);
    match plan.run(mesh, &mut observer) {
        Ok((mesh, mut report)) => {
            let warnings = all_warnings(plan, &report);
            let picture = match &config.preview {
                Some(p) => Some((&p.path, preview::render_result(&mesh, &p.params)?)),
                None => None,
            };
            write_mesh(&config.output, &mesh, config.format)?;
            if let Some((path, image)) = &picture
                && let Err(e) = preview::write_result(path, image)
            {
                // The output and its preview go together: no output without the picture asked for.
                let _ = std::fs::remove_file(&config.output);
                return Err(e.context(format!(
                    "nothing written to {} either",
                    config.output.display()
                )));
            }
            name_files(&mut report, config);
            if let Some(path) = &config.report
                && let Err(e) = write_report(path, config, &report, warnings, None)
            {
                // As with the preview: a script that sees the failure must not find a mesh
                // without the report it asked for (a previous file of that name is gone too:
                // the new mesh had replaced it).
                let _ = std::fs::remove_file(&config.output);
                if let Some((picture, _)) = &picture {
                    let _ = std::fs::remove_file(picture);
                }
                return Err(e.context(format!(
                    "the output {} was removed again",
                    config.output.display()
                )));
            }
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
            let message = match (failure.refusal(), failure.hint(plan)) {
                // The stage measured what the plan's estimate passed (a decimate before it
                // lengthened the edges): the same words as the plan's refusal.
                (Some(refusal), _) => super::texture::stage_refusal(refusal, failure.index, config),
                (None, Some(hint)) => format!("{label}: {failure}; {hint}"),
                (None, None) => format!("{label}: {failure}"),
            };
            let mut report = failure.report.clone();
            let warnings = all_warnings(plan, &report);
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
    let scale = scale_checks(plan, input, estimates)
        .map_err(|e| super::texture::refusal_error(e, config))?;
    let memory = match Memory::of_this_machine() {
        Some(m) => memory::check(estimates, m).with_context(|| format!("pipeline {label}"))?,
        None => None,
    };
    let said: Vec<&str> = config
        .choices
        .as_ref()
        .and_then(|c| c["warnings"].as_array())
        .into_iter()
        .flatten()
        .filter_map(|w| w.as_str())
        .collect();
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
    // Printed, not kept: the stage reports the same checks on the mesh it measures. The
    // one-command path words the same problem with its flags: same figures, other advice.
    for w in scale {
        let problem = w.warning.problem();
        let repeated = said.iter().any(|s| s.starts_with(&problem));
        if !quiet && !repeated {
            ui::warning(&format!("pipeline {label}: {w}"));
        }
    }
    Ok(())
}

/// Every warning of a run for the report: the plan's, then each stage's with its path (the
/// stages print theirs as they finish; a script reading the report sees them here at once).
fn all_warnings(plan: &Plan, report: &RunReport) -> Vec<String> {
    let stage_warnings = report.stages.iter().enumerate().flat_map(|(i, record)| {
        let list = record.metrics.get("warnings").and_then(|w| w.as_array());
        list.into_iter()
            .flatten()
            .filter_map(|w| w.as_str())
            .map(move |w| format!("stages[{i}] ({}): {w}", record.stage))
    });
    plan.warnings()
        .iter()
        .map(ToString::to_string)
        .chain(stage_warnings)
        .collect()
}

/// Pipeline text → JSON → overrides → parsed → validated plan.
fn load_plan(config: &RunConfig) -> Result<Plan> {
    let label = config.pipeline.label();
    let text = config.pipeline.text()?;
    let mut doc = parse_json(&text).with_context(|| format!("pipeline {label}"))?;
    for assignment in &config.overrides {
        apply_override(&mut doc, assignment).with_context(|| format!("pipeline {label}"))?;
    }
    let pipeline = Pipeline::from_value(doc).with_context(|| format!("pipeline {label}"))?;
    Plan::new(pipeline).with_context(|| format!("pipeline {label}"))
}

fn name_files(report: &mut RunReport, config: &RunConfig) {
    report.input.file = Some(config.input.display().to_string());
    if let Some(out) = &mut report.output {
        out.file = Some(config.output.display().to_string());
    }
}

pub fn print_estimates(estimates: &[StageEstimate]) {
    for (i, e) in estimates.iter().enumerate() {
        ui::note(&format!(
            "plan [{}/{}] {:<12} ~{} triangles, ~{:.1} MB STL, ~{:.1} MB peak memory",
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
    let json = ReportJson {
        pipeline: config.pipeline.label(),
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
    write_atomically(path, ".json.tmp", fail, |w| {
        w.write_all(text.as_bytes()).map_err(fail)
    })
}

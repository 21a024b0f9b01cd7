//! `solidtex run PIPELINE INPUT -o OUTPUT`: validate, estimate, run, write.
//!
//! Order matters: every check that needs no mesh comes first (arguments, pipeline, overrides,
//! parameter ranges, stage order), then the input is read and the plan's size estimate is
//! checked against the budget, then the stages run; the output is written only after all of them
//! succeeded, atomically.

use std::path::Path;

use anyhow::{Context, Result};
use serde::Serialize;
use solidtex_pipeline::{
    MeshEstimate, MeshSummary, Pipeline, Plan, RunReport, StageEstimate, apply_override, parse_json,
};

use super::Outcome;
use crate::cli::RunArgs;
use crate::config::{RunConfig, Verbosity};
use crate::progress::CliObserver;
use crate::ui;

/// The `--report` file.
#[derive(Serialize)]
struct ReportJson<'a> {
    pipeline: String,
    input: &'a MeshSummary,
    stages: &'a [solidtex_pipeline::StageRecord],
    output: Option<&'a MeshSummary>,
    warnings: Vec<String>,
    #[serde(skip_serializing_if = "Option::is_none")]
    error: Option<String>,
}

pub fn run(args: RunArgs) -> Result<Outcome> {
    let config = RunConfig::from_args(args)?;
    let plan = load_plan(&config)?;
    let label = config.pipeline.label();
    if config.verbosity != Verbosity::Quiet {
        for w in plan.warnings() {
            ui::warning(&format!("pipeline {label}: {w}"));
        }
    }

    let mesh = solidtex_stl::read_stl(&config.input)?;
    let estimates = plan
        .check_budget(&MeshEstimate::of_mesh(&mesh), &config.budget)
        .with_context(|| format!("pipeline {label}"))?;
    if config.verbosity == Verbosity::Verbose {
        print_estimates(&estimates);
    }

    let mut observer = CliObserver::new(config.verbosity);
    let warnings: Vec<String> = plan.warnings().iter().map(ToString::to_string).collect();
    match plan.run(mesh, &mut observer) {
        Ok((mesh, mut report)) => {
            solidtex_stl::write_stl(&config.output, &mesh, config.format)?;
            name_files(&mut report, &config);
            if let Some(path) = &config.report {
                write_report(path, &label, &report, warnings, None)?;
            }
            Ok(Outcome::Success)
        }
        Err(failure) => {
            let message = format!("{label}: {failure}");
            let mut report = failure.report.clone();
            name_files(&mut report, &config);
            if let Some(path) = &config.report {
                write_report(path, &label, &report, warnings, Some(message.clone()))?;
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

fn print_estimates(estimates: &[StageEstimate]) {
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

/// Writes the report next to its final name, then renames, so a reader never sees half a file.
fn write_report(
    path: &Path,
    label: &str,
    report: &RunReport,
    warnings: Vec<String>,
    error: Option<String>,
) -> Result<()> {
    let json = ReportJson {
        pipeline: label.to_owned(),
        input: &report.input,
        stages: &report.stages,
        output: report.output.as_ref(),
        warnings,
        error,
    };
    let text = serde_json::to_string_pretty(&json)? + "\n";
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let tmp = path.with_file_name(format!(".{name}.{}.tmp", std::process::id()));
    let cleanup = |e: std::io::Error| {
        let _ = std::fs::remove_file(&tmp);
        anyhow::Error::new(e).context(format!("cannot write the report {}", path.display()))
    };
    std::fs::write(&tmp, text).map_err(cleanup)?;
    std::fs::rename(&tmp, path).map_err(cleanup)?;
    Ok(())
}

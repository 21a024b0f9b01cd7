//! `solidtex texture INPUT -o OUTPUT --pattern KIND`: one command to a print-ready file.
//!
//! Order: arguments and outputs are checked, the pattern is parsed and the parameters chosen
//! (all before the mesh is read); then the mesh is read, the choices printed, the budget
//! checked with a refusal that says what to change, and the pipeline run exactly as
//! `solidtex run` would run the printed JSON.

use anyhow::{Context, Result, bail};
use solidtex_mesh::Mesh;
use solidtex_pipeline::auto::{AutoChoice, texture_pipeline};
use solidtex_pipeline::{
    Budget, MAX_RUNNABLE_TRIANGLES, MeshEstimate, Pipeline, PipelineError, Plan,
};

use super::Outcome;
use super::run::{execute, print_estimates};
use crate::config::{Outputs, PipelineSource, RunConfig, Verbosity, verbosity};
use crate::mesh_io::read_mesh;
use crate::texture_cli::TextureArgs;
use crate::ui;

pub fn run(args: TextureArgs) -> Result<Outcome> {
    let verbosity = verbosity(args.quiet, args.verbose);
    if args.max_triangles == 0 {
        bail!("--max-triangles must be at least 1");
    }
    let pattern = args.pattern_json()?;
    let auto = args.auto_params()?;
    let (doc, choice) = texture_pipeline(&pattern, &auto).context("cannot build the pipeline")?;
    let text = serde_json::to_string_pretty(&doc)? + "\n";
    // The same parser and validation as `solidtex run`, so the printed JSON is what runs.
    let plan = Pipeline::from_value(doc)
        .and_then(Plan::new)
        .context("the generated pipeline is invalid (please report this)")?;

    if args.print_pipeline {
        if verbosity != Verbosity::Quiet {
            print_choice(&choice);
        }
        ui::out(text.trim_end());
        return Ok(Outcome::Success);
    }
    let Some(output) = args.output.clone() else {
        bail!("give -o OUTPUT (or --print-pipeline)");
    };
    let outputs = Outputs::check(
        &args.input,
        &output,
        args.ascii,
        args.report.as_deref(),
        &args.preview,
    )?;
    let config = RunConfig {
        pipeline: PipelineSource::Generated(text),
        input: args.input.clone(),
        output,
        format: outputs.format,
        report: args.report.clone(),
        preview: outputs.preview,
        overrides: Vec::new(),
        budget: Budget {
            max_triangles: args.max_triangles,
        },
        verbosity,
        dry_run: false,
        choices: Some(serde_json::to_value(&choice)?),
    };

    let mesh = read_mesh(&config.input)?;
    if verbosity != Verbosity::Quiet {
        print_choice(&choice);
    }
    let estimates = match plan.check_budget(&MeshEstimate::of_mesh(&mesh), &config.budget) {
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
            } else {
                format!("the {stage} stage would hold")
            };
            let advice = match suggested {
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
                "refusing to texture {}: {what} about {} triangles ({stl_mb:.0} MB as binary \
                 STL, about {memory_mb:.0} MB of memory in {stage}), more than \
                 --max-triangles {limit}; {advice}; nothing written",
                config.input.display(),
                millions(triangles),
            )
        }
        Err(e) => return Err(e.into()),
    };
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
    execute(&config, &plan, mesh)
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

fn print_choice(c: &AutoChoice) {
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
    ui::note(&format!(
        "remesh edge length {} mm ({})",
        c.edge_length, c.edge_length_rule
    ));
    ui::note(&format!(
        "decimate tolerance {} mm ({})",
        c.tolerance, c.tolerance_rule
    ));
    for w in &c.warnings {
        ui::warning(w);
    }
}

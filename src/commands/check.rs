//! `solidtex check FILE [--json]`: print-readiness, exit 0 or 1.

use serde::Serialize;
use solidtex_mesh::check::{CheckParams, CheckReport, check};

use super::Outcome;
use crate::cli::CheckArgs;
use crate::ui;

#[derive(Serialize)]
struct CheckJson<'a> {
    file: String,
    #[serde(flatten)]
    report: &'a CheckReport,
}

pub fn run(args: &CheckArgs) -> anyhow::Result<Outcome> {
    let mesh = match crate::mesh_io::read_mesh(&args.file) {
        Ok(mesh) => mesh,
        Err(e) => {
            if args.json {
                // A script reading stdout still gets an answer (and the usual stderr line).
                ui::out(&serde_json::to_string_pretty(&serde_json::json!({
                    "file": args.file.display().to_string(),
                    "print_ready": false,
                    "reasons": [format!("{e:#}")],
                    "error": format!("{e:#}"),
                }))?)?;
            }
            return Err(e);
        }
    };
    let report = check(&mesh, &CheckParams::default());
    let file = crate::mesh_io::display_name(&args.file);
    if args.json {
        ui::out(&serde_json::to_string_pretty(&CheckJson {
            file: args.file.display().to_string(),
            report: &report,
        })?)?;
    } else if report.print_ready {
        ui::out(&format!(
            "{file}: print-ready ({} triangles)",
            report.triangles
        ))?;
    } else {
        let mut text = format!("{file}: NOT print-ready");
        for reason in &report.reasons {
            text.push_str("\n  - ");
            text.push_str(reason);
        }
        ui::out(&text)?;
    }
    Ok(if report.print_ready {
        Outcome::Success
    } else {
        Outcome::CheckFailed
    })
}

//! `solidtex presets [NAME]`: list the embedded pipelines, or print one.

use anyhow::bail;

use super::Outcome;
use crate::cli::PresetsArgs;
use crate::{presets, ui};

pub fn run(args: &PresetsArgs) -> anyhow::Result<Outcome> {
    if let Some(name) = &args.name {
        let Some(text) = presets::find(name) else {
            bail!(
                "unknown preset `{name}`{}; known presets: {}",
                presets::did_you_mean(name),
                presets::names()
            );
        };
        ui::out(text.trim_end())?;
        return Ok(Outcome::Success);
    }
    let width = presets::PRESETS
        .iter()
        .map(|(n, _)| n.len())
        .max()
        .unwrap_or(0);
    for (name, text) in presets::PRESETS {
        let description = serde_json::from_str::<serde_json::Value>(text)
            .ok()
            .and_then(|v| {
                v.get("description")
                    .and_then(|d| d.as_str())
                    .map(str::to_owned)
            })
            .unwrap_or_default();
        ui::out(&format!("{name:<width$}  {description}"))?;
    }
    Ok(Outcome::Success)
}

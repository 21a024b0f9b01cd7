//! `solidtex schema`: the JSON Schema of the pipeline format.

use solidtex_pipeline::Pipeline;

use super::Outcome;
use crate::cli::SchemaArgs;
use crate::ui;

pub fn run(_args: &SchemaArgs) -> anyhow::Result<Outcome> {
    ui::out(&serde_json::to_string_pretty(&Pipeline::json_schema())?)?;
    Ok(Outcome::Success)
}

//! Pipelines shipped inside the binary: the files of `pipelines/`, embedded at build time.

include!(concat!(env!("OUT_DIR"), "/presets.rs"));

/// The JSON text of preset `name`.
pub fn find(name: &str) -> Option<&'static str> {
    PRESETS
        .iter()
        .find(|(n, _)| *n == name)
        .map(|(_, text)| *text)
}

/// Every preset name, comma-separated, for messages.
pub fn names() -> String {
    PRESETS
        .iter()
        .map(|(n, _)| *n)
        .collect::<Vec<_>>()
        .join(", ")
}

/// ` (did you mean `NAME`?)` for a near miss of a preset name, else nothing.
pub fn did_you_mean(name: &str) -> String {
    let names: Vec<&str> = PRESETS.iter().map(|(n, _)| *n).collect();
    solidtex_pipeline::closest_name(name, &names)
        .map_or(String::new(), |c| format!(" (did you mean `{c}`?)"))
}

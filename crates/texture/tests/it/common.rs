//! Shared helpers: sane parameters per pattern and stage runners.

use solidtex_mesh::{Mesh, NoProgress};
use solidtex_texture::{TextureParams, TextureReport, texture};

/// Default-ish parameters of every catalogue pattern for a 10–20 mm part.
pub const PATTERNS: [(&str, &str); 8] = [
    (
        "scales",
        r#"{"kind": "scales", "size": 1.0, "height": 0.5}"#,
    ),
    (
        "dots",
        r#"{"kind": "dots", "diameter": 2.0, "height": 0.4, "spacing": 2.5}"#,
    ),
    (
        "dimples",
        r#"{"kind": "dimples", "diameter": 3.0, "diameter_jitter": 1.0, "depth": 0.4, "spacing": 4.0, "seed": 1}"#,
    ),
    (
        "wood",
        r#"{"kind": "wood", "width": 0.8, "depth": 0.3, "spacing": 2.0, "rotation": [10, 20, 0], "turbulence": 0.5, "seed": 2}"#,
    ),
    (
        "marble",
        r#"{"kind": "marble", "spacing": 4.0, "depth": 0.5, "width": 1.0, "turbulence": 0.5, "pitch": 20, "yaw": 30, "seed": 3}"#,
    ),
    (
        "noise",
        r#"{"kind": "noise", "amplitude": 0.3, "feature_size": 2.0, "octaves": 3, "seed": 4}"#,
    ),
    (
        "knurl",
        r#"{"kind": "knurl", "pitch": 1.5, "depth": 0.3, "angle": 30}"#,
    ),
    (
        "cells",
        r#"{"kind": "cells", "cell_size": 3.0, "depth": 0.3, "seed": 5}"#,
    ),
];

/// Parses a stage JSON object with the given pattern and extra top-level fields.
pub fn params(pattern: &str, extra: &str) -> TextureParams {
    let json = if extra.is_empty() {
        format!(r#"{{"pattern": {pattern}}}"#)
    } else {
        format!(r#"{{"pattern": {pattern}, {extra}}}"#)
    };
    serde_json::from_str(&json).unwrap_or_else(|e| panic!("{json}: {e}"))
}

pub fn run(mesh: &Mesh, p: &TextureParams) -> (Mesh, TextureReport) {
    texture(mesh, p, &NoProgress).unwrap()
}

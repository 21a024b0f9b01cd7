//! JSON form: kind names, unknown fields refused, validation errors name the field path.

use solidtex_mesh::params::Validate;
use solidtex_texture::TextureParams;

use crate::common::{PATTERNS, params};

fn parse(json: &str) -> Result<TextureParams, serde_json::Error> {
    serde_json::from_str(json)
}

#[test]
fn every_kind_parses_validates_and_round_trips() {
    for (name, json) in PATTERNS {
        let p = params(json, "");
        assert_eq!(p.pattern.kind(), name);
        p.validate().unwrap();
        let again: TextureParams =
            serde_json::from_str(&serde_json::to_string(&p).unwrap()).unwrap();
        assert_eq!(again, p);
        assert!(p.mask.bed, "bed mask is on by default");
    }
}

#[test]
fn unknown_fields_and_kinds_are_refused() {
    assert!(
        parse(r#"{"pattern": {"kind": "scales", "size": 1, "height": 0.5, "hieght": 1}}"#).is_err()
    );
    assert!(parse(r#"{"pattern": {"kind": "scale", "size": 1, "height": 0.5}}"#).is_err());
    assert!(
        parse(r#"{"pattern": {"kind": "scales", "size": 1, "height": 0.5}, "masks": {}}"#).is_err()
    );
    assert!(parse(r#"{"pattern": {"kind": "dots", "diameter": 2, "height": 1, "spacing": 3, "frame": {"origin": [0, 0, 0], "rot": [0, 0, 0]}}}"#).is_err());
    assert!(parse(r#"{"pattern": {"kind": "scales", "size": 1, "height": 0.5}, "mask": {"bed": false, "box": {"min": [0,0,0], "max": [1,1,1]}}}"#).is_ok());
}

#[test]
fn validation_names_the_field_path() {
    let cases = [
        (
            r#"{"pattern": {"kind": "scales", "size": 1, "height": -0.5}}"#,
            "pattern.height",
        ),
        (
            r#"{"pattern": {"kind": "wood", "width": 3, "depth": 0.3, "spacing": 2}}"#,
            "pattern.width",
        ),
        (
            r#"{"pattern": {"kind": "dots", "diameter": 2, "height": 0.3, "spacing": 1}}"#,
            "pattern.spacing",
        ),
        (
            r#"{"pattern": {"kind": "noise", "amplitude": 0.3, "feature_size": 2, "frame": {"rotation": [0, 900, 0]}}}"#,
            "pattern.frame.rotation[1]",
        ),
        (
            r#"{"pattern": {"kind": "knurl", "pitch": 1, "depth": 0.2}, "mask": {"falloff": -1}}"#,
            "mask.falloff",
        ),
        (
            r#"{"pattern": {"kind": "cells", "cell_size": 2, "depth": 0.2}, "direction_smoothing": {"radius": -1}}"#,
            "direction_smoothing.radius",
        ),
    ];
    for (json, field) in cases {
        let e = parse(json).unwrap().validate().unwrap_err();
        assert_eq!(e.field, field, "{json}: {e}");
    }
}

#[test]
fn json_schema_is_generated() {
    let schema = serde_json::to_string(&schemars::schema_for!(TextureParams)).unwrap();
    for kind in [
        "scales", "dots", "dimples", "wood", "marble", "noise", "knurl", "cells",
    ] {
        assert!(schema.contains(&format!("\"{kind}\"")), "{kind}");
    }
}

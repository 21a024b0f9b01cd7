//! The texture patterns' parameter ranges two ways: the bounds `solidtex schema` gives every
//! numeric field of every pattern kind (what an editor checks), and what the binary refuses.
//! Each bound of the schema is checked just outside (refused by both, the binary naming the
//! field's path) and on its allowed side (accepted by both, except where the code's bound depends
//! on another field and is tighter, listed in `DEPENDENT`). A field without a schema bound on a
//! side must be accepted far out on that side: a bound the code enforces but the schema lacks
//! fails here.

use serde_json::{Value, json};

use crate::support::*;

/// A valid pattern of each kind, before the field under test is set.
fn base_pattern(kind: &str) -> Value {
    match kind {
        "scales" => json!({"size": 2, "height": 0.5}),
        "dots" => json!({"diameter": 4, "height": 0.5, "spacing": 5}),
        "dimples" => json!({"diameter": 3, "depth": 0.3, "spacing": 4}),
        "wood" => json!({"width": 0.5, "depth": 0.3, "spacing": 2}),
        "marble" => json!({"spacing": 5, "depth": 0.3}),
        "noise" => json!({"amplitude": 0.3, "feature_size": 3}),
        "knurl" => json!({"pitch": 2, "depth": 0.3}),
        "cells" => json!({"cell_size": 3, "depth": 0.3}),
        _ => panic!("no base pattern for kind {kind}: teach base_pattern"),
    }
}

/// `(kind.field, side)` whose code bound on that side depends on another field (documented in
/// docs/textures.md "Ranges"), tighter than the schema's: the schema's own end is refused there.
const DEPENDENT: &[(&str, Side)] = &[
    ("dots.spacing", Side::Min),
    ("dots.rim", Side::Max),
    ("dimples.diameter_jitter", Side::Max),
    ("dimples.spacing", Side::Min),
    ("dimples.rim", Side::Max),
    ("cells.groove_width", Side::Max),
    ("marble.width", Side::Max),
    ("wood.width", Side::Max),
    ("wood.flank", Side::Max),
];

#[derive(Debug, Clone, Copy, PartialEq)]
enum Side {
    Min,
    Max,
}

/// A numeric field of a pattern kind (or the items of an array field), with its schema.
struct Field<'a> {
    kind: String,
    name: String,
    schema: &'a Value,
    items: Option<usize>,
}

/// The schema of `p`, or of its non-null alternative for an optional field.
fn non_null(p: &Value) -> &Value {
    let types = |v: &Value| v["type"].clone();
    if let Some(any) = p["anyOf"].as_array() {
        return any
            .iter()
            .find(|v| types(v) != "null")
            .expect("a non-null alternative");
    }
    p
}

fn is_numeric(s: &Value) -> bool {
    let number = |t: &Value| t == "number" || t == "integer";
    number(&s["type"]) || s["type"].as_array().is_some_and(|ts| ts.iter().any(number))
}

/// Every numeric field of every pattern kind in the schema (frames included, as
/// `frame.origin`), or arrays of numbers.
fn numeric_fields(schema: &Value) -> Vec<Field<'_>> {
    let mut fields = Vec::new();
    for variant in schema["$defs"]["Pattern"]["oneOf"]
        .as_array()
        .expect("Pattern.oneOf")
    {
        let kind = variant["properties"]["kind"]["const"]
            .as_str()
            .expect("kind");
        for (name, p) in variant["properties"].as_object().unwrap() {
            let s = non_null(p);
            let (s, items) = if s["type"] == "array" {
                (&s["items"], s["minItems"].as_u64().map(|n| n as usize))
            } else {
                (s, None)
            };
            if is_numeric(s) {
                fields.push(Field {
                    kind: kind.to_owned(),
                    name: name.clone(),
                    schema: s,
                    items,
                });
            }
        }
        let frame = &schema["$defs"]["Frame"]["properties"];
        for (name, p) in frame.as_object().expect("Frame's properties") {
            fields.push(Field {
                kind: kind.to_owned(),
                name: format!("frame.{name}"),
                schema: &p["items"],
                items: p["minItems"].as_u64().map(|n| n as usize),
            });
        }
    }
    fields
}

/// `{"stages": [texture with pattern kind, field = v]}` (every item, for an array field).
fn pipeline(field: &Field, v: Value) -> Value {
    let mut pattern = base_pattern(&field.kind);
    pattern["kind"] = json!(field.kind);
    let v = match field.items {
        Some(n) => Value::Array(vec![v; n]),
        None => v,
    };
    match field.name.split_once('.') {
        Some((outer, inner)) => pattern[outer] = json!({ inner: v }),
        None => pattern[&field.name] = v,
    }
    json!({"stages": [{"stage": "texture", "pattern": pattern}]})
}

fn number(v: f64, integer: bool) -> Value {
    if integer { json!(v as i64) } else { json!(v) }
}

/// One value, checked by the schema and by `solidtex run --dry-run`.
struct Probe {
    schema: Value,
    validator: jsonschema::Validator,
    dir: tempfile::TempDir,
}

impl Probe {
    /// `solidtex schema` and a scratch directory.
    fn new() -> Probe {
        let schema = solidtex(&["schema"]).json();
        let validator = jsonschema::validator_for(&schema).expect("a valid JSON Schema");
        Probe {
            schema,
            validator,
            dir: tempdir(),
        }
    }

    /// Whether the schema accepts it, and whether the binary refuses it naming the field.
    fn verdicts(&self, field: &Field, v: Value) -> (bool, bool, String) {
        let p = pipeline(field, v);
        let schema_ok = self.validator.is_valid(&p);
        let file = write(self.dir.path(), "p.json", &p.to_string());
        let out = solidtex(&[
            "run",
            file.to_str().unwrap(),
            "fixtures/cube20_12.stl",
            "-o",
            self.dir.path().join("out.stl").to_str().unwrap(),
            "--dry-run",
        ]);
        let path = match field.items {
            Some(_) => format!("stages[0].pattern.{}[0]", field.name),
            None => format!("stages[0].pattern.{}", field.name),
        };
        // As parameter errors start: `path: message` (a size refusal names no field).
        let refused = out.code == 2
            && out
                .stderr
                .lines()
                .any(|l| l.starts_with("error") && l.contains(&format!("{path}:")));
        (schema_ok, refused, format!("{p}\n{}", out.stderr))
    }
}

#[test]
fn pattern_ranges_in_the_schema_are_the_binary_s() {
    let probe = Probe::new();
    let fields = numeric_fields(&probe.schema);
    let (mut bounded, mut unbounded) = (0, 0);
    for field in &fields {
        let key = format!("{}.{}", field.kind, field.name);
        let integer = field.schema["type"] == "integer";
        let get = |k: &str| field.schema.get(k).and_then(Value::as_f64);
        let step = |at: f64| match (integer, at) {
            (true, _) => 1.0,
            (false, 0.0) => 1e-6,
            (false, v) => v.abs() * 1e-3,
        };
        // (side, just outside, allowed side) from the schema, or a far value when unbounded.
        let min = match (get("exclusiveMinimum"), get("minimum")) {
            (Some(m), _) => Some((m, m + step(m))),
            (None, Some(m)) => Some((m - step(m), m)),
            (None, None) => None,
        };
        let max = get("maximum").map(|m| (m + step(m), m));
        for (side, bound, far) in [(Side::Min, min, -1e12), (Side::Max, max, 1e12)] {
            match bound {
                Some((outside, inside)) => {
                    let (schema_ok, refused, why) = probe.verdicts(field, number(outside, integer));
                    assert!(!schema_ok, "{key}: the schema accepts {outside}:\n{why}");
                    assert!(refused, "{key}: the binary accepts {outside}:\n{why}");
                    let (schema_ok, refused, why) = probe.verdicts(field, number(inside, integer));
                    assert!(schema_ok, "{key}: the schema refuses {inside}:\n{why}");
                    if !DEPENDENT.contains(&(key.as_str(), side)) {
                        assert!(!refused, "{key}: the binary refuses {inside}:\n{why}");
                    }
                    bounded += 1;
                }
                None => {
                    let (schema_ok, refused, why) = probe.verdicts(field, number(far, integer));
                    assert!(schema_ok, "{key}: the schema refuses {far}:\n{why}");
                    assert!(
                        !refused,
                        "{key}: the binary refuses {far} but the schema has no bound on that side:\n{why}"
                    );
                    unbounded += 1;
                }
            }
        }
    }
    // Eight kinds with two to eight numeric fields each, and their frames: a schema that lost
    // its patterns would pass vacuously.
    assert!(bounded >= 90, "only {bounded} schema bounds checked");
    assert!(unbounded >= 5, "only {unbounded} unbounded sides checked");
}

#[test]
fn dots_height_zero_is_refused_by_both() {
    let probe = Probe::new();
    let field = Field {
        kind: "dots".to_owned(),
        name: "height".to_owned(),
        schema: &Value::Null,
        items: None,
    };
    let (schema_ok, refused, why) = probe.verdicts(&field, json!(0));
    assert!(!schema_ok && refused, "{why}");
    let (schema_ok, refused, why) = probe.verdicts(&field, json!(-0.5));
    assert!(schema_ok && !refused, "{why}");
}

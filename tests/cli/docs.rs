//! `docs/pipelines.md` against `solidtex schema`: every stage and parameter of the schema is
//! documented, every documented one exists, and documented defaults agree with the schema's.

use std::collections::{BTreeMap, BTreeSet};

use serde_json::Value;

use crate::support::*;

/// A documented parameter row: `| `name` | type | default | unit | range | meaning |`.
#[derive(Debug)]
pub(crate) struct Row {
    pub type_cell: String,
    pub default_cell: String,
    pub range_cell: String,
}

/// Sections `### `stage`` (and `## The file` as "(file)") → their parameter rows.
pub(crate) fn documented() -> BTreeMap<String, BTreeMap<String, Row>> {
    let text = std::fs::read_to_string(repo("docs/pipelines.md")).expect("docs/pipelines.md");
    let mut sections = BTreeMap::new();
    let mut current: Option<String> = None;
    for line in text.lines() {
        if let Some(h) = line.strip_prefix("### `").and_then(|h| h.strip_suffix('`')) {
            current = Some(h.to_owned());
        } else if line == "## The file" {
            current = Some("(file)".to_owned());
        } else if line.starts_with("## ") || line.starts_with("### ") {
            current = None;
        } else if let (Some(section), Some(rest)) = (&current, line.strip_prefix("| `")) {
            let name = rest.split('`').next().unwrap().to_owned();
            let cells: Vec<&str> = line.split(" | ").collect();
            let row = Row {
                type_cell: cells[1].to_owned(),
                default_cell: cells[2].to_owned(),
                range_cell: cells[4].to_owned(),
            };
            sections
                .entry(section.clone())
                .or_insert_with(BTreeMap::new)
                .insert(name, row);
        }
    }
    sections
}

/// The object definition a property refers to (`$ref`, or `anyOf: [$ref, null]` for an optional
/// one), when it is an object with properties.
pub(crate) fn object_def<'a>(schema: &'a Value, p: &'a Value) -> Option<&'a Value> {
    let target = |r: &'a Value| {
        r.get("$ref")
            .and_then(Value::as_str)
            .and_then(|r| r.strip_prefix("#/$defs/"))
            .map(|n| &schema["$defs"][n])
    };
    let def = target(p).or_else(|| p["anyOf"].as_array()?.iter().find_map(target))?;
    def.get("properties").is_some().then_some(def)
}

/// Every value of an enumeration property: string constants, or the `kind` of tagged variants.
fn enum_values(schema: &Value, p: &Value) -> Vec<String> {
    let r = p
        .get("$ref")
        .and_then(Value::as_str)
        .and_then(|r| r.strip_prefix("#/$defs/"));
    let def = r.map_or(p, |n| &schema["$defs"][n]);
    let variants = def["oneOf"].as_array().into_iter().flatten();
    variants
        .filter_map(|v| {
            v["const"]
                .as_str()
                .or_else(|| v["properties"]["kind"]["const"].as_str())
        })
        .map(str::to_owned)
        .collect()
}

/// An expected documentation row.
struct Param {
    schema: Value,
    required: bool,
}

/// The rows a section must have: each property, and `parent.child` for the properties of
/// nested objects (e.g. `mask.box.min`).
fn expected_rows(
    schema: &Value,
    prefix: &str,
    obj: &Value,
    skip: &str,
    out: &mut BTreeMap<String, Param>,
) {
    let required: BTreeSet<&str> = obj["required"]
        .as_array()
        .into_iter()
        .flatten()
        .filter_map(Value::as_str)
        .collect();
    for (k, p) in obj["properties"].as_object().unwrap() {
        if k == skip {
            continue;
        }
        let name = format!("{prefix}{k}");
        if let Some(def) = object_def(schema, p) {
            expected_rows(schema, &format!("{name}."), def, "", out);
        }
        out.insert(
            name,
            Param {
                schema: p.clone(),
                required: required.contains(k.as_str()),
            },
        );
    }
}

/// Stage name (and "(file)" for the top level) → its expected rows.
fn from_schema(schema: &Value) -> BTreeMap<String, BTreeMap<String, Param>> {
    let mut out = BTreeMap::new();
    let mut top = BTreeMap::new();
    expected_rows(schema, "", schema, "", &mut top);
    out.insert("(file)".to_owned(), top);
    for v in schema["$defs"]["Stage"]["oneOf"]
        .as_array()
        .expect("Stage is a oneOf")
    {
        let name = v["properties"]["stage"]["const"]
            .as_str()
            .expect("stage const")
            .to_owned();
        let mut rows = BTreeMap::new();
        expected_rows(schema, "", v, "stage", &mut rows);
        out.insert(name, rows);
    }
    out
}

/// JSON equality with numbers compared as f64 to f32 precision (`0` equals `0.0`, and an `f32`
/// default of 0.1 appears in the schema as 0.10000000149011612).
fn same_json(a: &Value, b: &Value) -> bool {
    match (a, b) {
        (Value::Number(x), Value::Number(y)) => {
            let (x, y) = (x.as_f64().unwrap(), y.as_f64().unwrap());
            (x - y).abs() <= 1e-6 * x.abs().max(y.abs())
        }
        (Value::Array(x), Value::Array(y)) => {
            x.len() == y.len() && x.iter().zip(y).all(|(p, q)| same_json(p, q))
        }
        _ => a == b,
    }
}

#[test]
fn every_stage_and_parameter_is_documented_and_nothing_else() {
    let schema = solidtex(&["schema"]).json();
    let want = from_schema(&schema);
    let have = documented();
    let want_sections: BTreeSet<&String> = want.keys().collect();
    let have_sections: BTreeSet<&String> = have.keys().collect();
    assert_eq!(
        have_sections, want_sections,
        "documented stages vs schema stages"
    );
    for (section, params) in &want {
        let rows = &have[section];
        let want_names: BTreeSet<&String> = params.keys().collect();
        let have_names: BTreeSet<&String> = rows.keys().collect();
        assert_eq!(
            have_names, want_names,
            "parameters of `{section}`: docs vs schema"
        );
        for (name, p) in params {
            let row = &rows[name];
            for value in enum_values(&schema, &p.schema) {
                assert!(
                    row.type_cell.contains(&format!("\"{value}\"")),
                    "`{section}.{name}` type lacks \"{value}\""
                );
            }
            let default = p.schema.get("default").filter(|d| !d.is_null());
            if p.required {
                assert_eq!(
                    row.default_cell, "required",
                    "`{section}.{name}` is required in the schema"
                );
            } else if default.is_some_and(Value::is_object) {
                // An object's default is given field by field in its own rows.
            } else if let Some(default) = default {
                let cell = row.default_cell.trim_matches('`');
                let documented: Value = serde_json::from_str(cell).unwrap_or_else(|_| {
                    panic!(
                        "`{section}.{name}` default {:?} is not JSON",
                        row.default_cell
                    )
                });
                assert!(
                    same_json(&documented, default),
                    "`{section}.{name}`: docs say {cell}, schema {default}"
                );
            } else {
                assert_eq!(
                    row.default_cell, "none",
                    "`{section}.{name}` has no default in the schema"
                );
            }
        }
    }
}

/// Every `description` string in `v`, recursively.
fn descriptions<'a>(v: &'a Value, out: &mut Vec<&'a str>) {
    match v {
        Value::Object(m) => {
            for (k, x) in m {
                match (k.as_str(), x) {
                    ("description", Value::String(s)) => out.push(s),
                    _ => descriptions(x, out),
                }
            }
        }
        Value::Array(a) => a.iter().for_each(|x| descriptions(x, out)),
        _ => {}
    }
}

#[test]
fn schema_descriptions_hold_no_rustdoc_links() {
    // An editor shows these texts to the user; `[`Name`]` is only a link in rustdoc.
    let schema = solidtex(&["schema"]).json();
    let mut texts = Vec::new();
    descriptions(&schema, &mut texts);
    assert!(texts.len() > 50, "only {} descriptions", texts.len());
    let links: Vec<&&str> = texts.iter().filter(|t| t.contains("[`")).collect();
    assert!(links.is_empty(), "rustdoc links in the schema: {links:#?}");
}

#[test]
fn the_schema_asks_for_at_least_one_stage() {
    let schema = solidtex(&["schema"]).json();
    assert_eq!(
        schema["properties"]["stages"]["minItems"], 1,
        "{}",
        schema["properties"]["stages"]
    );
}

//! Parameter ranges three ways: the "range" column of `docs/pipelines.md`, the bounds in
//! `solidtex schema` (what an editor checks), and what the binary refuses. For every documented
//! bound, a value just outside is refused by both the schema and `solidtex run --dry-run`, naming
//! the parameter's path, and the bound itself (or, for `> 0`, a value just inside) is accepted.

use serde_json::{Map, Value, json};

use crate::docs::{documented, object_def};
use crate::support::*;

/// One end of a range.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Bound {
    value: f64,
    exclusive: bool,
}

/// A documented or schema range; `each` for the items of an array parameter.
#[derive(Debug, Default, PartialEq)]
struct Bounds {
    min: Option<Bound>,
    max: Option<Bound>,
    each: bool,
}

fn at_least(value: f64) -> Option<Bound> {
    Some(Bound {
        value,
        exclusive: false,
    })
}

/// `"10 000"` → 10000 (the docs group digits with spaces).
fn number(text: &str) -> f64 {
    let t: String = text.chars().filter(|c| !c.is_whitespace()).collect();
    t.parse()
        .unwrap_or_else(|_| panic!("range bound {text:?} is not a number"))
}

/// The numeric range a docs "range" cell states, if it states one: `[a, b]`, `> a, ≤ b`,
/// `≥ a`, `within ±a`, each optionally prefixed by `each`.
fn parse_range(cell: &str) -> Option<Bounds> {
    let (each, rest) = match cell.strip_prefix("each ") {
        Some(r) => (true, r),
        None => (false, cell),
    };
    let bounds = if let Some(a) = rest.strip_prefix("within ±") {
        Bounds {
            min: at_least(-number(a)),
            max: at_least(number(a)),
            each,
        }
    } else if let Some(inner) = rest.strip_prefix('[').and_then(|r| r.strip_suffix(']')) {
        let (a, b) = inner.split_once(", ").expect("[a, b]");
        Bounds {
            min: at_least(number(a)),
            max: at_least(number(b)),
            each,
        }
    } else if let Some(a) = rest.strip_prefix("≥ ") {
        Bounds {
            min: at_least(number(a)),
            max: None,
            each,
        }
    } else if let Some(x) = rest.strip_prefix("> ") {
        let (a, b) = x.split_once(", ≤ ").expect("> a, ≤ b");
        Bounds {
            min: Some(Bound {
                value: number(a),
                exclusive: true,
            }),
            max: at_least(number(b)),
            each,
        }
    } else {
        // `—`, `any`, `non-zero`, `at least one`, `see docs/textures.md`: no numbers to check.
        assert!(
            !cell.chars().any(|c| c.is_ascii_digit()),
            "range cell {cell:?}: unknown form, teach parse_range"
        );
        return None;
    };
    Some(bounds)
}

/// The bounds the schema gives `p` (or its items).
fn schema_bounds(p: &Value, each: bool) -> Bounds {
    let s = if each { &p["items"] } else { p };
    let get = |k: &str| s.get(k).and_then(Value::as_f64);
    let min = match (get("exclusiveMinimum"), get("minimum")) {
        (Some(value), _) => Some(Bound {
            value,
            exclusive: true,
        }),
        (None, Some(value)) => at_least(value),
        (None, None) => None,
    };
    Bounds {
        min,
        max: get("maximum").map(|value| Bound {
            value,
            exclusive: false,
        }),
        each,
    }
}

/// The schema of parameter `name` (`mask.within_deg`) of stage `stage`.
fn schema_property<'a>(schema: &'a Value, stage: &str, name: &str) -> &'a Value {
    let variant = schema["$defs"]["Stage"]["oneOf"]
        .as_array()
        .unwrap()
        .iter()
        .find(|v| v["properties"]["stage"]["const"] == stage)
        .unwrap_or_else(|| panic!("no stage {stage} in the schema"));
    let mut segments = name.split('.');
    let mut p = &variant["properties"][segments.next().unwrap()];
    for seg in segments {
        let def = object_def(schema, p).unwrap_or_else(|| panic!("{stage}.{name}: no object"));
        p = &def["properties"][seg];
    }
    assert!(!p.is_null(), "{stage}.{name} is not in the schema");
    p
}

/// A stage object with its required parameters, before the one under test is set.
fn base_stage(stage: &str) -> Value {
    match stage {
        "remesh" => json!({"edge_length": 1}),
        "decimate" => json!({"tolerance": 0.01}),
        "translate" => json!({"offset": [0, 0, 0]}),
        "rotate" => json!({"degrees": [0, 0, 0]}),
        "texture" => {
            json!({"pattern": {"kind": "dots", "diameter": 4, "height": 0.5, "spacing": 5}})
        }
        // scale needs exactly one target: the parameter under test is it.
        _ => json!({}),
    }
}

/// Sets the dotted parameter `name` of `stage_obj` to `value`, creating objects on the way.
fn set(stage_obj: &mut Value, name: &str, value: Value) {
    let mut here = stage_obj;
    let mut segments = name.split('.').peekable();
    while let Some(seg) = segments.next() {
        let map = here.as_object_mut().expect("an object");
        if segments.peek().is_none() {
            map.insert(seg.to_owned(), value);
            return;
        }
        here = map
            .entry(seg.to_owned())
            .or_insert_with(|| Value::Object(Map::new()));
    }
}

/// A value just beyond `b` (towards `outward`: −1 below a minimum, +1 above a maximum).
fn just_outside(b: Bound, outward: f64, integer: bool) -> f64 {
    if b.exclusive {
        b.value
    } else {
        b.value + outward * step(b.value, integer)
    }
}

/// A value on the allowed side of `b`: the bound itself, or just inside an exclusive one.
fn inside(b: Bound, outward: f64, integer: bool) -> f64 {
    if b.exclusive {
        b.value - outward * step(b.value, integer)
    } else {
        b.value
    }
}

fn step(at: f64, integer: bool) -> f64 {
    match (integer, at) {
        (true, _) => 1.0,
        (false, 0.0) => 1e-6,
        (false, v) => v.abs() * 1e-3,
    }
}

fn json_number(v: f64, integer: bool) -> Value {
    if integer { json!(v as i64) } else { json!(v) }
}

/// The pipeline with parameter `name` of `stage` set to `v` (every item, for arrays of `items`).
fn pipeline_with(stage: &str, name: &str, v: Value, items: Option<u64>) -> Value {
    let mut obj = base_stage(stage);
    let value = match items {
        Some(n) => Value::Array(vec![v; n as usize]),
        None => v,
    };
    set(&mut obj, name, value);
    obj["stage"] = json!(stage);
    json!({"stages": [obj]})
}

/// Parameters whose documented range is checked against the binary but not against the schema
/// (none since session 11, when the texture stage's ranges went into the schema too).
const SCHEMA_GAPS: &[&str] = &[];

#[test]
fn documented_ranges_are_in_the_schema_and_enforced_by_the_binary() {
    let schema = solidtex(&["schema"]).json();
    let validator = jsonschema::validator_for(&schema).expect("a valid JSON Schema");
    let dir = tempdir();
    let output = dir.path().join("out.stl");
    let mut checked = 0;
    for (section, rows) in documented() {
        if section == "(file)" {
            continue;
        }
        for (name, row) in &rows {
            let Some(doc) = parse_range(&row.range_cell) else {
                continue;
            };
            let key = format!("{section}.{name}");
            let p = schema_property(&schema, &section, name);
            let in_schema = schema_bounds(p, doc.each);
            let gap = SCHEMA_GAPS.contains(&key.as_str());
            let schema_has_it = in_schema == doc;
            assert!(
                schema_has_it || gap,
                "`{key}`: docs say {:?}, the schema {in_schema:?}",
                row.range_cell
            );
            let integer = row.type_cell.contains("integer");
            let items = doc.each.then(|| p["minItems"].as_u64().expect("minItems"));
            // As parameter errors start: `path: message`.
            let field = if doc.each {
                format!("stages[0].{name}[0]:")
            } else {
                format!("stages[0].{name}:")
            };
            for (bound, outward) in [(doc.min, -1.0), (doc.max, 1.0)] {
                let Some(b) = bound else { continue };
                for (v, allowed) in [
                    (just_outside(b, outward, integer), false),
                    (inside(b, outward, integer), true),
                ] {
                    let pipeline = pipeline_with(&section, name, json_number(v, integer), items);
                    if schema_has_it {
                        assert_eq!(
                            validator.is_valid(&pipeline),
                            allowed,
                            "schema on {pipeline}"
                        );
                    }
                    let file = write(dir.path(), "p.json", &pipeline.to_string());
                    let out = solidtex(&[
                        "run",
                        file.to_str().unwrap(),
                        "fixtures/cube20_12.stl",
                        "-o",
                        output.to_str().unwrap(),
                        "--dry-run",
                    ]);
                    if allowed {
                        // It may still be refused for its size (a 1e-6 mm edge length, over
                        // `max_triangles: 1`; a 1e-6 mm tolerance, below the 20 mm cube's
                        // `f32` spacing), never as a parameter.
                        // (A warning may name it: a `within_deg` without `facing` does nothing.)
                        let for_the_part = |l: &str| {
                            name == "tolerance" && l.contains("is below the spacing of `f32`")
                        };
                        assert!(
                            !out.stderr.lines().any(|l| l.starts_with("error")
                                && l.contains(&field)
                                && !for_the_part(l)),
                            "{pipeline} refused:\n{}",
                            out.stderr
                        );
                    } else {
                        out.assert_fails(2, &[&field]);
                    }
                    checked += 1;
                }
            }
        }
    }
    // Every stage's ranged parameters: a docs table that lost its range column would pass
    // vacuously.
    assert!(checked >= 100, "only {checked} values checked");
}

#[test]
fn range_cells_are_read_as_written() {
    assert_eq!(
        parse_range("each > 0, ≤ 10 000"),
        Some(Bounds {
            min: Some(Bound {
                value: 0.0,
                exclusive: true
            }),
            max: at_least(10_000.0),
            each: true
        })
    );
    assert_eq!(
        parse_range("[3, 100 000]").unwrap().max,
        at_least(100_000.0)
    );
    assert_eq!(
        parse_range("each within ±360").unwrap().min,
        at_least(-360.0)
    );
    assert_eq!(parse_range("≥ 1").unwrap().min, at_least(1.0));
    assert_eq!(parse_range("—"), None);
    assert_eq!(parse_range("see `docs/textures.md`"), None);
}

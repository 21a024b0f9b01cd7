//! Parsing in two steps, so that every error names its JSON path.
//!
//! serde's internally tagged enums buffer each stage before deserialising its variant, which
//! loses the path inside the stage (an error in `stages[1].pattern.height` would be reported at
//! `stages[1]`). So the text is first read into a [`serde_json::Value`] (syntax errors with line
//! and column), then each stage's `"stage"` key is read by hand and the rest of the object is
//! deserialised into that stage's `Params` with `serde_path_to_error`, the path prefixed with
//! `stages[i]`. Unknown fields are still rejected (`deny_unknown_fields` on every `Params`), and
//! so are repeated keys, which a `Value` would silently collapse to the last one
//! ([`duplicates`](crate::duplicates)).

use serde::Deserialize;
use serde_json::Value;

use crate::duplicates::{Duplicate, first_duplicate};
use crate::error::{PipelineError, join_path};
use crate::model::{Pipeline, Stage};

/// The path used for errors about the pipeline object itself.
pub const ROOT_PATH: &str = "(top level)";

/// The top level, with stages still raw.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawPipeline {
    #[serde(rename = "$schema", default)]
    schema: Option<String>,
    #[serde(default)]
    description: Option<String>,
    stages: Vec<Value>,
    #[serde(default = "default_final_check")]
    final_check: bool,
}

fn default_final_check() -> bool {
    true
}

/// Reads JSON text into a value; syntax errors carry line and column.
pub fn parse_json(text: &str) -> Result<Value, PipelineError> {
    // Windows editors may start a UTF-8 file with a byte-order mark, which JSON does not allow.
    let text = text.strip_prefix('\u{feff}').unwrap_or(text);
    let value = serde_json::from_str(text).map_err(|e| PipelineError::Syntax {
        line: e.line(),
        column: e.column(),
        message: strip_position(&e.to_string()),
    })?;
    match first_duplicate(text) {
        Some(d) => Err(duplicate_error(&value, &d)),
        None => Ok(value),
    }
}

/// A repeated key, named by its path, its stage and where it is in the text.
fn duplicate_error(value: &Value, d: &Duplicate) -> PipelineError {
    let path = join_path(&d.object, &d.key);
    // `stages[N]…`: name the stage by its `stage` value (the last one, if that is repeated).
    let stage = d
        .object
        .strip_prefix("stages[")
        .and_then(|rest| rest.split(']').next())
        .and_then(|i| i.parse::<usize>().ok())
        .and_then(|i| value["stages"][i]["stage"].as_str())
        .map(|name| format!(" in stage `{name}`"))
        .unwrap_or_default();
    PipelineError::invalid(
        path,
        format!(
            "duplicate field `{}`{stage} (line {}, column {}): give each field once (JSON would \
             silently keep the last)",
            d.key, d.line, d.column
        ),
    )
}

/// serde_json appends " at line L column C"; the error carries those separately.
fn strip_position(message: &str) -> String {
    match message.rfind(" at line ") {
        Some(i) => message[..i].to_owned(),
        None => message.to_owned(),
    }
}

impl Pipeline {
    /// Parses a pipeline from JSON text.
    pub fn from_json_str(text: &str) -> Result<Pipeline, PipelineError> {
        Pipeline::from_value(parse_json(text)?)
    }

    /// Parses a pipeline from a JSON value (e.g. after `--set` overrides).
    pub fn from_value(value: Value) -> Result<Pipeline, PipelineError> {
        if !value.is_object() {
            return Err(PipelineError::invalid(
                ROOT_PATH,
                format!(
                    "a pipeline is a JSON object with a \"stages\" array, got {}",
                    kind_of(&value)
                ),
            ));
        }
        let raw: RawPipeline = serde_path_to_error::deserialize(value).map_err(|e| {
            let path = join_path("", &e.path().to_string());
            let path = if path.is_empty() {
                ROOT_PATH.to_owned()
            } else {
                path
            };
            PipelineError::invalid(path, plain_types(&e.into_inner().to_string()))
        })?;
        let stages = raw
            .stages
            .into_iter()
            .enumerate()
            .map(|(i, v)| parse_stage(&format!("stages[{i}]"), v))
            .collect::<Result<_, _>>()?;
        Ok(Pipeline {
            schema: raw.schema,
            description: raw.description,
            stages,
            final_check: raw.final_check,
        })
    }
}

/// Parses one stage object found at `path`.
fn parse_stage(path: &str, value: Value) -> Result<Stage, PipelineError> {
    let Value::Object(mut map) = value else {
        return Err(PipelineError::invalid(
            path,
            format!(
                "a stage is an object such as {{\"stage\": \"check\"}}, got {}",
                kind_of(&value)
            ),
        ));
    };
    let name = match map.remove("stage") {
        Some(Value::String(name)) => name,
        Some(other) => {
            return Err(PipelineError::invalid(
                format!("{path}.stage"),
                format!(
                    "must be a string naming the stage ({}), got {}",
                    known_stages(),
                    kind_of(&other)
                ),
            ));
        }
        None => {
            return Err(PipelineError::invalid(
                path,
                format!("missing field `stage` (one of {})", known_stages()),
            ));
        }
    };
    let params = Value::Object(map);
    match Stage::from_params(&name, params.clone()) {
        None => Err(PipelineError::invalid(
            format!("{path}.stage"),
            unknown_stage_message(&name),
        )),
        Some(Err(e)) => Err(located_error(path, &params, &e)),
        Some(Ok(stage)) => Ok(stage),
    }
}

/// A deserialisation error of `value` (found at `path`), at the JSON path of the offending
/// field, inside buffered enums too, with its message in JSON terms.
pub(crate) fn located_error(
    path: &str,
    value: &Value,
    e: &serde_path_to_error::Error<serde_json::Error>,
) -> PipelineError {
    let message = e.inner().to_string();
    let mut inner_path = join_path(path, &e.path().to_string());
    if let Some(at) = value_at(value, e.path()) {
        inner_path.push_str(&locate_offender(at, &message).unwrap_or_default());
    }
    PipelineError::invalid(inner_path, plain_types(&message))
}

/// serde's messages name Rust types (`expected f32`, `expected struct GuardParams`): say what
/// the JSON needs instead.
pub(crate) fn plain_types(message: &str) -> String {
    if let Some(hinted) = suggest_variant(message) {
        return hinted;
    }
    let Some((head, expected)) = message.rsplit_once(", expected ") else {
        return message.to_owned();
    };
    let plain = match expected {
        "f32" | "f64" => "a number",
        "u8" | "u16" | "u32" | "u64" | "usize" => "a whole number, 0 or more",
        "i32" | "i64" => "a whole number",
        e if e.starts_with("struct ") => "an object",
        "internally tagged enum Pattern" => r#"a pattern object such as {"kind": "dots", ...}"#,
        "internally tagged enum Stage" => r#"a stage object such as {"stage": "remesh", ...}"#,
        e if e.starts_with("internally tagged enum ") => "an object",
        _ => return message.to_owned(),
    };
    format!("{head}, expected {plain}")
}

/// serde's "unknown variant" message with a "did you mean" hint, when one name is close.
fn suggest_variant(message: &str) -> Option<String> {
    let rest = message.strip_prefix("unknown variant `")?;
    let (given, expected) = rest.split_once("`, expected ")?;
    let names: Vec<&str> = expected.split('`').skip(1).step_by(2).collect();
    let close = closest_name(given, &names)?;
    Some(format!("{message} (did you mean `{close}`?)"))
}

/// The value at a `serde_path_to_error` path inside `root`.
fn value_at<'a>(root: &'a Value, path: &serde_path_to_error::Path) -> Option<&'a Value> {
    use serde_path_to_error::Segment;
    path.iter().try_fold(root, |v, seg| match seg {
        Segment::Seq { index } => v.get(*index),
        Segment::Map { key } => v.get(key.as_str()),
        Segment::Enum { .. } | Segment::Unknown => Some(v),
    })
}

/// serde buffers internally tagged enums nested in a stage (a texture's `pattern`, tagged by
/// `kind`) and then loses the path inside them: an error in `pattern.height` comes back at
/// `pattern`. When the error names the offending key (`unknown field `x``) or value
/// (`invalid type: string "x"`, `invalid length 2`, `unknown variant `x``) and exactly one place
/// below the reported one
/// matches it, that place's relative path (`.height`, `.frame.origin[2]`) is returned.
fn locate_offender(at: &Value, message: &str) -> Option<String> {
    if !(at.is_object() || at.is_array()) {
        return None;
    }
    let mut hits = Vec::new();
    if let Some(rest) = message.strip_prefix("unknown field `") {
        let key = rest.split('`').next()?;
        find_paths(at, String::new(), &mut |p, v| {
            if v.as_object().is_some_and(|m| m.contains_key(key)) {
                hits.push(format!("{p}.{key}"));
            }
        });
    } else {
        let matches = offender_matcher(message)?;
        find_paths(at, String::new(), &mut |p, v| {
            if !p.is_empty() && matches(v) {
                hits.push(p.to_owned());
            }
        });
    }
    (hits.len() == 1).then(|| hits.remove(0))
}

/// Calls `f(relative_path, value)` on `v` and everything below it.
fn find_paths(v: &Value, path: String, f: &mut dyn FnMut(&str, &Value)) {
    f(&path, v);
    match v {
        Value::Object(m) => m
            .iter()
            .for_each(|(k, x)| find_paths(x, format!("{path}.{k}"), f)),
        Value::Array(a) => a
            .iter()
            .enumerate()
            .for_each(|(i, x)| find_paths(x, format!("{path}[{i}]"), f)),
        _ => {}
    }
}

/// A test for the value an error message complains about.
type Matcher = Box<dyn Fn(&Value) -> bool>;

/// A predicate for the value serde's message complains about, if the message says which.
fn offender_matcher(message: &str) -> Option<Matcher> {
    if let Some(rest) = message.strip_prefix("invalid length ") {
        let n: usize = rest
            .split(|c: char| !c.is_ascii_digit())
            .next()?
            .parse()
            .ok()?;
        return Some(Box::new(move |v| {
            v.as_array().is_some_and(|a| a.len() == n)
        }));
    }
    // A string naming no variant of a field's enum (a dot `profile` of "round", audit18).
    if let Some(rest) = message.strip_prefix("unknown variant `") {
        let given = rest.split('`').next()?.to_owned();
        return Some(Box::new(move |v| v.as_str() == Some(given.as_str())));
    }
    let rest = message
        .strip_prefix("invalid type: ")
        .or_else(|| message.strip_prefix("invalid value: "))?;
    // Between the first pair of quotes (`"` for strings, backticks for other scalars).
    let quoted = |q: char| {
        let start = rest.find(q)? + 1;
        let len = rest[start..].find(q)?;
        Some(rest[start..start + len].to_owned())
    };
    let kind = rest.split([' ', ',']).next()?;
    Some(match kind {
        "string" => {
            let text = quoted('"')?;
            Box::new(move |v| v.as_str() == Some(text.as_str()))
        }
        "integer" | "floating" => {
            let number: f64 = quoted('`')?.parse().ok()?;
            Box::new(move |v| v.as_f64() == Some(number))
        }
        "boolean" => {
            let b = quoted('`')? == "true";
            Box::new(move |v| v.as_bool() == Some(b))
        }
        "null" => Box::new(Value::is_null),
        "sequence" => Box::new(Value::is_array),
        "map" => Box::new(Value::is_object),
        _ => return None,
    })
}

fn known_stages() -> String {
    Stage::NAMES.join(", ")
}

/// The name of `names` within two edits of `name` (the closest), for "did you mean" hints.
pub fn closest_name<'a>(name: &str, names: &[&'a str]) -> Option<&'a str> {
    names
        .iter()
        .min_by_key(|n| edit_distance(name, n))
        .copied()
        .filter(|c| edit_distance(name, c) <= 2)
}

fn unknown_stage_message(name: &str) -> String {
    match closest_name(name, Stage::NAMES) {
        Some(c) => {
            format!(
                "unknown stage `{name}` (did you mean `{c}`?); known stages: {}",
                known_stages()
            )
        }
        _ => format!("unknown stage `{name}`; known stages: {}", known_stages()),
    }
}

/// Levenshtein distance, for "did you mean" hints on short names.
fn edit_distance(a: &str, b: &str) -> usize {
    let b: Vec<char> = b.chars().collect();
    let mut row: Vec<usize> = (0..=b.len()).collect();
    for (i, ca) in a.chars().enumerate() {
        let mut diag = row[0];
        row[0] = i + 1;
        for (j, &cb) in b.iter().enumerate() {
            let next = (diag + usize::from(ca != cb))
                .min(row[j] + 1)
                .min(row[j + 1] + 1);
            diag = row[j + 1];
            row[j + 1] = next;
        }
    }
    row[b.len()]
}

/// A short name of a JSON value's type, for messages.
pub(crate) fn kind_of(v: &Value) -> &'static str {
    match v {
        Value::Null => "null",
        Value::Bool(_) => "a boolean",
        Value::Number(_) => "a number",
        Value::String(_) => "a string",
        Value::Array(_) => "an array",
        Value::Object(_) => "an object",
    }
}

/// One step of an override path.
#[derive(Debug, Clone, PartialEq)]
enum Step {
    Key(String),
    Index(usize),
}

/// Applies `PATH=VALUE` (e.g. `stages[1].pattern.height=0.8`) to a pipeline document.
///
/// `VALUE` is read as JSON (`0.8`, `true`, `[1, 2, 3]`, `"text"`); anything that is not JSON is
/// taken as a string, so `stages[0].pivot=center` works without quotes. Missing object keys along
/// the path are created; array indices must exist. The result is validated like the file.
pub fn apply_override(doc: &mut Value, assignment: &str) -> Result<(), PipelineError> {
    let fail = |message: String| PipelineError::Override {
        assignment: assignment.to_owned(),
        message,
    };
    let (path, raw_value) = assignment
        .split_once('=')
        .ok_or_else(|| fail("expected PATH=VALUE, e.g. stages[1].pattern.height=0.8".into()))?;
    let steps = parse_override_path(path.trim()).map_err(fail)?;
    let value = match serde_json::from_str(raw_value) {
        // A value with a repeated key is refused as in a pipeline file (audit25 F4: the last
        // one was kept silently).
        Ok(_) if let Some(d) = first_duplicate(raw_value) => {
            return Err(fail(format!(
                "duplicate field `{}` in the value{} (column {}): give each field once (JSON \
                 would silently keep the last)",
                d.key,
                if d.object.is_empty() {
                    String::new()
                } else {
                    format!(" at `{}`", d.object)
                },
                d.column
            )));
        }
        Ok(v) => v,
        // JSON with a number beyond `f64` (`1e400`): a number, not text (audit18: it was taken
        // as the string "1e400" and refused as "invalid type: string").
        Err(e) if e.to_string().starts_with("number out of range") => {
            return Err(fail(format!(
                "the number in `{}` is out of range: its magnitude exceeds {:e}, the largest double",
                raw_value.trim(),
                f64::MAX
            )));
        }
        Err(_) => Value::String(raw_value.to_owned()),
    };
    let (last, parents) = steps
        .split_last()
        .ok_or_else(|| fail("empty path".into()))?;
    let mut here = doc;
    let mut walked = String::new();
    for step in parents {
        here = descend(here, step, &walked).map_err(&fail)?;
        push_step(&mut walked, step);
    }
    match (last, here) {
        (Step::Key(k), Value::Object(map)) => {
            map.insert(k.clone(), value);
        }
        (Step::Index(i), Value::Array(items)) if *i < items.len() => items[*i] = value,
        (Step::Index(i), Value::Array(items)) => {
            return Err(fail(format!(
                "index {i} out of range: `{}` has {} entries",
                display(&walked),
                items.len()
            )));
        }
        (_, other) => {
            return Err(fail(format!(
                "`{}` is {}, which has no `{}`",
                display(&walked),
                kind_of(other),
                path
            )));
        }
    }
    Ok(())
}

fn display(walked: &str) -> &str {
    if walked.is_empty() { ROOT_PATH } else { walked }
}

fn push_step(walked: &mut String, step: &Step) {
    match step {
        Step::Key(k) if walked.is_empty() => walked.push_str(k),
        Step::Key(k) => {
            walked.push('.');
            walked.push_str(k);
        }
        Step::Index(i) => walked.push_str(&format!("[{i}]")),
    }
}

fn descend<'a>(here: &'a mut Value, step: &Step, walked: &str) -> Result<&'a mut Value, String> {
    match (step, here) {
        (Step::Key(k), Value::Object(map)) => Ok(map
            .entry(k.clone())
            .or_insert_with(|| Value::Object(Default::default()))),
        (Step::Index(i), Value::Array(items)) => {
            let n = items.len();
            items.get_mut(*i).ok_or_else(|| {
                format!(
                    "index {i} out of range: `{}` has {n} entries",
                    display(walked)
                )
            })
        }
        (Step::Key(k), other) => Err(format!(
            "`{}` is {}, not an object with `{k}`",
            display(walked),
            kind_of(other)
        )),
        (Step::Index(i), other) => Err(format!(
            "`{}` is {}, not an array with [{i}]",
            display(walked),
            kind_of(other)
        )),
    }
}

/// `stages[1].pattern.height` → `[Key(stages), Index(1), Key(pattern), Key(height)]`.
fn parse_override_path(path: &str) -> Result<Vec<Step>, String> {
    let mut steps = Vec::new();
    let mut rest = path;
    let bad = || format!("cannot read the path `{path}`: write it like stages[1].pattern.height");
    while !rest.is_empty() {
        if let Some(after) = rest.strip_prefix('[') {
            let close = after.find(']').ok_or_else(bad)?;
            steps.push(Step::Index(
                after[..close].trim().parse().map_err(|_| bad())?,
            ));
            rest = &after[close + 1..];
        } else {
            let r = if steps.is_empty() {
                rest
            } else {
                rest.strip_prefix('.').ok_or_else(bad)?
            };
            let end = r.find(['.', '[']).unwrap_or(r.len());
            if end == 0 {
                return Err(bad());
            }
            steps.push(Step::Key(r[..end].to_owned()));
            rest = &r[end..];
        }
    }
    Ok(steps)
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::json;

    fn err(text: &str) -> PipelineError {
        Pipeline::from_json_str(text).unwrap_err()
    }

    fn invalid(path: &str, contains: &str, e: PipelineError) {
        match e {
            PipelineError::Invalid { path: p, message } => {
                assert_eq!(p, path, "{message}");
                assert!(message.contains(contains), "{message:?} lacks {contains:?}");
            }
            other => panic!("expected Invalid at {path}, got {other:?}"),
        }
    }

    #[test]
    fn a_byte_order_mark_is_skipped() {
        let text = "\u{feff}{\"stages\": [{\"stage\": \"check\"}]}";
        assert_eq!(
            parse_json(text).unwrap(),
            json!({"stages": [{"stage": "check"}]})
        );
        // Only at the start: elsewhere it is a syntax error as before.
        assert!(parse_json("{\"stages\": \u{feff}[]}").is_err());
    }

    #[test]
    fn duplicate_fields_are_refused_with_path_stage_and_position() {
        invalid(
            "stages",
            "duplicate field `stages` (line 1, column",
            err(r#"{"stages": [{"stage": "check"}], "stages": []}"#),
        );
        invalid(
            "stages[1].edge_length",
            "duplicate field `edge_length` in stage `remesh` (line 2, column",
            err(
                "{\"stages\": [{\"stage\": \"check\"},\n {\"stage\": \"remesh\", \"edge_length\": 1, \"edge_length\": 2}]}",
            ),
        );
        invalid(
            "stages[0].pattern.height",
            "duplicate field `height` in stage `texture`",
            err(
                r#"{"stages": [{"stage": "texture", "pattern": {"kind": "dots", "height": 0.5, "height": 0.6}}]}"#,
            ),
        );
        // A syntax error comes first, as before.
        assert!(matches!(
            err(r#"{"stages": [], "stages": [],}"#),
            PipelineError::Syntax { .. }
        ));
    }

    #[test]
    fn parses_a_valid_pipeline() {
        let p = Pipeline::from_json_str(
            r#"{"description": "d", "stages": [{"stage": "rotate", "degrees": [0, 0, 90]},
                {"stage": "place_on_bed"}, {"stage": "check"}]}"#,
        )
        .unwrap();
        let names: Vec<_> = p.stages.iter().map(Stage::name).collect();
        assert_eq!(names, ["rotate", "place_on_bed", "check"]);
        assert_eq!(p.description.as_deref(), Some("d"));
    }

    #[test]
    fn serialised_stages_round_trip_with_their_tag() {
        let text = r#"{"stages": [{"stage": "translate", "offset": [1, 2, 3]}, {"stage": "scale", "factor": 2}]}"#;
        let p = Pipeline::from_json_str(text).unwrap();
        let v = serde_json::to_value(&p).unwrap();
        assert_eq!(v["stages"][0]["stage"], "translate");
        assert_eq!(v["stages"][1]["factor"], 2.0);
        let again = Pipeline::from_value(v.clone()).unwrap();
        assert_eq!(serde_json::to_value(&again).unwrap(), v);
        for (stage, name) in p.stages.iter().zip(["translate", "scale"]) {
            assert_eq!(stage.name(), name);
        }
    }

    #[test]
    fn syntax_errors_have_line_and_column() {
        match err("{\n  \"stages\": [\n    {\"stage\": \"check\"},,\n  ]\n}") {
            PipelineError::Syntax { line, column, .. } => assert_eq!((line, column), (3, 24)),
            other => panic!("{other:?}"),
        }
    }

    #[test]
    fn errors_inside_a_stage_keep_their_full_path() {
        invalid(
            "stages[1].offset[2]",
            "invalid type: string",
            err(
                r#"{"stages": [{"stage": "check"}, {"stage": "translate", "offset": [0, 0, "x"]}]}"#,
            ),
        );
        invalid(
            "stages[0].degrees",
            "invalid length 2",
            err(r#"{"stages": [{"stage": "rotate", "degrees": [0, 90]}]}"#),
        );
        invalid(
            "stages[0].pivot",
            "unknown variant `middle`",
            err(r#"{"stages": [{"stage": "scale", "factor": 2, "pivot": "middle"}]}"#),
        );
    }

    #[test]
    fn unknown_fields_are_rejected_inside_stages_and_at_the_top() {
        invalid(
            "stages[0].factr",
            "unknown field `factr`",
            err(r#"{"stages": [{"stage": "scale", "factr": 2}]}"#),
        );
        invalid(
            "stages[0].z",
            "unknown field `z`",
            err(r#"{"stages": [{"stage": "place_on_bed", "z": 1}]}"#),
        );
        invalid(
            "stage",
            "unknown field `stage`",
            err(r#"{"stage": "check", "stages": []}"#),
        );
    }

    #[test]
    fn unknown_missing_and_malformed_stages() {
        invalid(
            "stages[0].stage",
            "did you mean `check`",
            err(r#"{"stages": [{"stage": "chek"}]}"#),
        );
        invalid(
            "stages[0].stage",
            "known stages: check, scale",
            err(r#"{"stages": [{"stage": "paint"}]}"#),
        );
        invalid(
            "stages[0]",
            "missing field `stage`",
            err(r#"{"stages": [{"factor": 2}]}"#),
        );
        invalid(
            "stages[0].stage",
            "must be a string",
            err(r#"{"stages": [{"stage": 3}]}"#),
        );
        invalid(
            "stages[1]",
            "got a string",
            err(r#"{"stages": [{"stage": "check"}, "check"]}"#),
        );
        invalid(
            "stages[0]",
            "missing field `offset`",
            err(r#"{"stages": [{"stage": "translate"}]}"#),
        );
        invalid(
            ROOT_PATH,
            "missing field `stages`",
            err(r#"{"description": "x"}"#),
        );
        invalid(ROOT_PATH, "got an array", err(r#"[]"#));
        invalid("stages", "invalid type: map", err(r#"{"stages": {}}"#));
    }

    #[test]
    fn overrides_set_existing_and_new_values() {
        let mut doc = json!({"stages": [{"stage": "scale", "factor": 2}, {"stage": "rotate", "degrees": [0, 0, 0]}]});
        apply_override(&mut doc, "stages[0].factor=3.5").unwrap();
        apply_override(&mut doc, "stages[0].pivot=center").unwrap();
        apply_override(&mut doc, "stages[1].degrees[2]=90").unwrap();
        apply_override(&mut doc, "description=hello world").unwrap();
        assert_eq!(doc["stages"][0]["factor"], 3.5);
        assert_eq!(doc["stages"][0]["pivot"], "center");
        assert_eq!(doc["stages"][1]["degrees"], json!([0, 0, 90]));
        assert_eq!(doc["description"], "hello world");
        Pipeline::from_value(doc).unwrap();
    }

    #[test]
    fn bad_overrides_say_why() {
        let mut doc = json!({"stages": [{"stage": "scale", "factor": 2}]});
        let msg = |d: &mut Value, a: &str| apply_override(d, a).unwrap_err().to_string();
        assert!(
            msg(&mut doc, "stages[3].factor=1")
                .contains("index 3 out of range: `stages` has 1 entries")
        );
        assert!(msg(&mut doc, "stages[0].factor.x=1").contains("`stages[0].factor` is a number"));
        assert!(msg(&mut doc, "stages[0]factor").contains("expected PATH=VALUE"));
        assert!(msg(&mut doc, "stages[0]factor=1").contains("cannot read the path"));
        assert!(msg(&mut doc, "stages[x]=1").contains("cannot read the path"));
        // A number beyond `f64` is named as one, in an array too, and changes nothing.
        for a in ["stages[0].factor=1e400", "stages[0].size=[1, -1e999, 1]"] {
            let m = msg(&mut doc, a);
            assert!(m.contains("out of range") && !m.contains("string"), "{m}");
        }
        assert_eq!(doc["stages"][0], json!({"stage": "scale", "factor": 2}));
        // A well-formed override of the wrong type fails later, in validation, with its path.
        apply_override(&mut doc, "stages[0].factor=big").unwrap();
        invalid(
            "stages[0].factor",
            "invalid type: string \"big\"",
            Pipeline::from_value(doc).unwrap_err(),
        );
    }

    #[test]
    fn offenders_inside_buffered_enums_are_located() {
        let at = json!({"kind": "dots", "diameter": 4, "height": "x", "frame": {"origin": [0, 0, true]}});
        let at_msg = |m: &str| locate_offender(&at, m);
        assert_eq!(
            at_msg("invalid type: string \"x\", expected f64").as_deref(),
            Some(".height")
        );
        assert_eq!(
            at_msg("unknown field `diameter`, expected …").as_deref(),
            Some(".diameter")
        );
        assert_eq!(
            at_msg("invalid type: boolean `true`, expected f64").as_deref(),
            Some(".frame.origin[2]")
        );
        assert_eq!(
            at_msg("invalid length 3, expected 2").as_deref(),
            Some(".frame.origin")
        );
        let dots = json!({"kind": "dots", "diameter": 4, "height": 0.5, "profile": "round"});
        assert_eq!(
            locate_offender(&dots, "unknown variant `round`, expected `cap` or `flat`").as_deref(),
            Some(".profile")
        );
        assert_eq!(
            at_msg("invalid type: integer `4`, expected a string").as_deref(),
            Some(".diameter")
        );
        // Ambiguous or unnamed offenders leave the path as serde gave it.
        let two = json!({"a": 1.5, "b": 1.5});
        assert_eq!(
            locate_offender(
                &two,
                "invalid type: floating point `1.5`, expected a string"
            ),
            None
        );
        assert_eq!(locate_offender(&two, "missing field `c`"), None);
        assert_eq!(
            locate_offender(&json!(3), "invalid type: integer `3`"),
            None
        );
    }

    #[test]
    fn type_errors_name_json_types_not_rust_ones() {
        invalid(
            "stages[0].edge_length",
            "invalid type: string \"0.5\", expected a number",
            err(r#"{"stages": [{"stage": "remesh", "edge_length": "0.5"}]}"#),
        );
        invalid(
            "stages[0].iterations",
            "invalid value: integer `-1`, expected a whole number, 0 or more",
            err(r#"{"stages": [{"stage": "remesh", "edge_length": 1, "iterations": -1}]}"#),
        );
        assert_eq!(
            plain_types("invalid type: boolean `false`, expected struct GuardParams"),
            "invalid type: boolean `false`, expected an object"
        );
        assert_eq!(
            plain_types("unknown variant `centre`, expected `origin` or `center`"),
            "unknown variant `centre`, expected `origin` or `center` (did you mean `center`?)"
        );
        invalid(
            "stages[0].pattern.kind",
            "(did you mean `dots`?)",
            err(r#"{"stages": [{"stage": "texture", "pattern": {"kind": "dot"}}]}"#),
        );
        invalid(
            "stages[0].pattern",
            r#"invalid type: integer `5`, expected a pattern object such as {"kind": "dots", ...}"#,
            err(r#"{"stages": [{"stage": "texture", "pattern": 5}]}"#),
        );
        // Messages that already speak JSON stay as they are.
        let m = "invalid length 2, expected an array of length 3";
        assert_eq!(plain_types(m), m);
    }

    #[test]
    fn edit_distance_is_levenshtein() {
        assert_eq!(edit_distance("chek", "check"), 1);
        assert_eq!(edit_distance("", "abc"), 3);
        assert_eq!(edit_distance("kitten", "sitting"), 3);
    }
}

//! The per-stage regression harness: each `fixtures/expected/*.json` case runs its pipeline on its
//! input through the binary and compares the report's metrics with the stored ones, within
//! tolerances. `SOLIDTEX_UPDATE_EXPECTED=1 cargo test --test cli regression` rewrites them;
//! nothing else ever does. See docs/pipelines.md.

use std::collections::BTreeMap;
use std::path::Path;

use serde_json::{Map, Value};

use crate::support::*;

const UPDATE_VAR: &str = "SOLIDTEX_UPDATE_EXPECTED";

/// Report keys that vary from run to run or name files, left out of the metrics.
fn volatile(key: &str) -> bool {
    let last = key.rsplit('.').next().unwrap_or(key);
    matches!(last, "seconds" | "file") || key == "pipeline" || key == "error"
}

/// The report flattened to `path: scalar`.
fn flatten(prefix: &str, v: &Value, out: &mut BTreeMap<String, Value>) {
    match v {
        Value::Object(map) => {
            for (k, x) in map {
                let p = if prefix.is_empty() {
                    k.clone()
                } else {
                    format!("{prefix}.{k}")
                };
                flatten(&p, x, out);
            }
        }
        Value::Array(items) => {
            for (i, x) in items.iter().enumerate() {
                flatten(&format!("{prefix}[{i}]"), x, out);
            }
            if items.is_empty() {
                out.insert(prefix.to_owned(), Value::Array(vec![]));
            }
        }
        scalar => {
            if !volatile(prefix) {
                out.insert(prefix.to_owned(), scalar.clone());
            }
        }
    }
}

struct Tolerance {
    abs: f64,
    rel: f64,
    keys: Map<String, Value>,
}

impl Tolerance {
    fn of(case: &Value) -> Self {
        let t = &case["tolerance"];
        Tolerance {
            abs: t["abs"].as_f64().unwrap_or(1e-6),
            rel: t["rel"].as_f64().unwrap_or(1e-9),
            keys: t["keys"].as_object().cloned().unwrap_or_default(),
        }
    }

    /// `|want − got| ≤ abs + rel·|want|`. A key listed under `keys` takes its own `abs` (a
    /// number), or its own `abs` and `rel` (`{"abs": …, "rel": …}`, each defaulting to the
    /// case's): deterministic geometry can be held far tighter than counts that move with
    /// the algorithm.
    fn agrees(&self, key: &str, want: &Value, got: &Value) -> bool {
        let own = self.keys.get(key);
        let field = |name: &str, default: f64| match own {
            Some(Value::Number(n)) if name == "abs" => n.as_f64().unwrap_or(default),
            Some(k) => k[name].as_f64().unwrap_or(default),
            None => default,
        };
        match (want.as_f64(), got.as_f64()) {
            (Some(w), Some(g)) => {
                (w - g).abs() <= field("abs", self.abs) + field("rel", self.rel) * w.abs()
            }
            _ => want == got,
        }
    }
}

/// Runs one case; returns its measured metrics.
fn measure(name: &str, case: &Value) -> BTreeMap<String, Value> {
    let input = case["input"]
        .as_str()
        .unwrap_or_else(|| panic!("{name}: no \"input\""));
    let pipeline = case["pipeline"].to_string();
    let (out, _dir, _, report) = run_inline(&pipeline, input, &[]);
    let code = case["exit_code"].as_i64().unwrap_or(0) as i32;
    assert_eq!(out.code, code, "{name}: exit code; stderr:\n{}", out.stderr);
    let mut report: Value =
        serde_json::from_str(&std::fs::read_to_string(&report).unwrap()).unwrap();
    // What was asked, not a metric: the case's own pipeline, run without overrides.
    let asked = report.as_object_mut().map(|r| {
        (
            r.remove("effective_pipeline").unwrap_or_default(),
            r.remove("overrides").unwrap_or_default(),
        )
    });
    assert_eq!(
        asked,
        Some((case["pipeline"].clone(), Value::Array(vec![]))),
        "{name}: the report's effective_pipeline and overrides"
    );
    // The top-level `warnings` repeats each stage's (`stages[1] (texture): …`), which are
    // compared where they come from, under `stages[i].warnings`, and the plan's estimate of the
    // texture stages' scale checks (`stages[1]: `texture`: …`), which the stage measures again
    // in its own; the plan's other warnings stay.
    if let Some(list) = report["warnings"].as_array_mut() {
        let copied = |w: &str| {
            w.strip_prefix("stages[")
                .map(|r| r.trim_start_matches(|c: char| c.is_ascii_digit()))
                .is_some_and(|r| r.starts_with("] (") || r.starts_with("]: `texture`: "))
        };
        list.retain(|w| !w.as_str().is_some_and(copied));
    }
    let mut metrics = BTreeMap::new();
    flatten("", &report, &mut metrics);
    metrics
}

/// Metrics under the case's `"ignore"` prefixes (e.g. an algorithm's internal counters) are
/// neither stored nor compared.
fn without_ignored(case: &Value, mut metrics: BTreeMap<String, Value>) -> BTreeMap<String, Value> {
    let prefixes: Vec<&str> = case["ignore"]
        .as_array()
        .into_iter()
        .flatten()
        .filter_map(Value::as_str)
        .collect();
    metrics.retain(|k, _| !prefixes.iter().any(|p| k.starts_with(p)));
    metrics
}

fn compare(name: &str, case: &Value, got: &BTreeMap<String, Value>) -> Vec<String> {
    let tol = Tolerance::of(case);
    let want = case["metrics"].as_object().cloned().unwrap_or_default();
    let mut problems = Vec::new();
    if want.is_empty() {
        problems.push(format!(
            "{name}: no expectations stored; run {UPDATE_VAR}=1 cargo test --test cli regression"
        ));
        return problems;
    }
    for (k, w) in &want {
        match got.get(k) {
            None => problems.push(format!(
                "{name}: `{k}` is no longer reported (expected {w})"
            )),
            Some(g) if !tol.agrees(k, w, g) => {
                problems.push(format!("{name}: `{k}` = {g}, expected {w}"))
            }
            Some(_) => {}
        }
    }
    for k in got.keys().filter(|k| !want.contains_key(*k)) {
        problems.push(format!(
            "{name}: new metric `{k}` = {} not in the expectations",
            got[k]
        ));
    }
    problems
}

fn store(path: &Path, mut case: Value, got: BTreeMap<String, Value>) {
    case["metrics"] = Value::Object(got.into_iter().collect());
    std::fs::write(path, serde_json::to_string_pretty(&case).unwrap() + "\n").unwrap();
}

#[test]
fn regression_cases_match_their_stored_metrics() {
    let update = std::env::var_os(UPDATE_VAR).is_some_and(|v| v == "1");
    let cases = files("fixtures/expected", "json");
    assert!(!cases.is_empty(), "no cases in fixtures/expected");
    let mut problems = Vec::new();
    let mut stages_covered = std::collections::BTreeSet::new();
    for path in cases {
        let name = path.file_name().unwrap().to_string_lossy().into_owned();
        let case: Value = serde_json::from_str(&std::fs::read_to_string(&path).unwrap())
            .unwrap_or_else(|e| panic!("{name}: {e}"));
        for s in case["pipeline"]["stages"].as_array().into_iter().flatten() {
            stages_covered.insert(s["stage"].as_str().unwrap_or_default().to_owned());
        }
        let got = without_ignored(&case, measure(&name, &case));
        if update {
            store(&path, case, got);
        } else {
            problems.extend(compare(&name, &case, &got));
        }
    }
    assert!(
        problems.is_empty(),
        "{} regression differences:\n{}",
        problems.len(),
        problems.join("\n")
    );
    // Every stage the binary knows has at least one case.
    let schema = solidtex(&["schema"]).json();
    for v in schema["$defs"]["Stage"]["oneOf"].as_array().unwrap() {
        let stage = v["properties"]["stage"]["const"].as_str().unwrap();
        assert!(
            stages_covered.contains(stage),
            "no regression case covers the `{stage}` stage"
        );
    }
}

#[test]
fn tolerances_are_absolute_plus_relative() {
    let case = serde_json::json!({"tolerance": {"abs": 0.1, "rel": 0.01, "keys": {"x": 1.0}}});
    let t = Tolerance::of(&case);
    assert!(t.agrees("y", &Value::from(100.0), &Value::from(101.05)));
    assert!(!t.agrees("y", &Value::from(100.0), &Value::from(101.2)));
    assert!(t.agrees("x", &Value::from(0.0), &Value::from(0.9)));
    assert!(!t.agrees("y", &Value::from(true), &Value::from(false)));
    // Its own abs and rel: 1e-6 + 1e-6 × 20 around 20, where the case's rel allows 0.2.
    let case = serde_json::json!({"tolerance": {"abs": 0.1, "rel": 0.01,
        "keys": {"z": {"abs": 1e-6, "rel": 1e-6}, "w": {"rel": 0.0}}}});
    let t = Tolerance::of(&case);
    assert!(t.agrees("z", &Value::from(20.0), &Value::from(20.00002)));
    assert!(!t.agrees("z", &Value::from(20.0), &Value::from(20.0001)));
    assert!(t.agrees("y", &Value::from(20.0), &Value::from(20.2)));
    // A field left out takes the case's: abs 0.1, rel 0.
    assert!(t.agrees("w", &Value::from(20.0), &Value::from(20.09)));
    assert!(!t.agrees("w", &Value::from(20.0), &Value::from(20.15)));
}

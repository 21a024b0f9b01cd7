//! Progress on the terminal: an indicatif spinner or bar per stage, implementing the libraries'
//! [`Progress`] trait; a one-line summary per stage with `-v`; nothing when stderr is not a
//! terminal or with `--quiet`.

use std::io::IsTerminal;
use std::time::Duration;

use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use solidtex_mesh::{NoProgress, Progress};
use solidtex_pipeline::{RunObserver, StageRecord};

use crate::config::Verbosity;
use crate::ui;

/// Forwards a stage's progress events to its bar.
struct BarProgress {
    bar: ProgressBar,
}

impl Progress for BarProgress {
    fn phase(&self, name: &str, total: Option<u64>) {
        match total {
            Some(n) => {
                self.bar.set_style(bar_style());
                self.bar.set_length(n);
                self.bar.set_position(0);
            }
            None => self.bar.set_style(spinner_style()),
        }
        self.bar.set_message(name.to_owned());
    }

    fn advance(&self, n: u64) {
        self.bar.inc(n);
    }
}

/// A spinner (or bar) for work outside the stages, such as the one-command path's trial
/// remeshes (audit19 F5: minutes without a sign of life on a large part), showing the phases it
/// is told about; nothing when stderr is not a terminal or with `--quiet`. Cleared when dropped.
pub struct Spinner {
    bar: Option<BarProgress>,
}

impl Spinner {
    pub fn start(prefix: &str, verbosity: Verbosity) -> Self {
        let shown = verbosity != Verbosity::Quiet && std::io::stderr().is_terminal();
        let bar = shown.then(|| BarProgress {
            bar: ticking_spinner(prefix.to_owned()),
        });
        Spinner { bar }
    }

    /// Runs `f` (which prints) with the spinner's line cleared, redrawn after it.
    pub fn suspend<R>(&self, f: impl FnOnce() -> R) -> R {
        match &self.bar {
            Some(b) => b.bar.suspend(f),
            None => f(),
        }
    }
}

impl Progress for Spinner {
    fn phase(&self, name: &str, total: Option<u64>) {
        if let Some(b) = &self.bar {
            b.phase(name, total);
        }
    }

    fn advance(&self, n: u64) {
        if let Some(b) = &self.bar {
            b.advance(n);
        }
    }
}

impl Drop for Spinner {
    fn drop(&mut self) {
        if let Some(b) = &self.bar {
            b.bar.finish_and_clear();
        }
    }
}

/// A spinner on stderr, redrawn every 0.1 s, that phases turn into a bar when they know
/// their amount of work ([`BarProgress`]).
fn ticking_spinner(prefix: String) -> ProgressBar {
    let bar = ProgressBar::with_draw_target(None, ProgressDrawTarget::stderr());
    bar.set_style(spinner_style());
    bar.set_prefix(prefix);
    bar.enable_steady_tick(Duration::from_millis(100));
    bar
}

/// The line of a phase without a known amount of work. `{elapsed_precise}`, not `{elapsed}`,
/// which rounds to whole minutes after the first ("2m" for half a minute, audit19 F5).
const SPINNER_TEMPLATE: &str = "{spinner} {prefix} {elapsed_precise} {msg}";
/// The line of a phase with a known amount of work.
const BAR_TEMPLATE: &str = "{spinner} {prefix} {elapsed_precise} [{bar:30}] {percent:>3}% {msg}";

fn spinner_style() -> ProgressStyle {
    ProgressStyle::with_template(SPINNER_TEMPLATE)
        .unwrap_or_else(|_| ProgressStyle::default_spinner())
}

fn bar_style() -> ProgressStyle {
    ProgressStyle::with_template(BAR_TEMPLATE)
        .unwrap_or_else(|_| ProgressStyle::default_bar())
        .progress_chars("=> ")
}

/// The CLI's [`RunObserver`].
pub struct CliObserver {
    verbosity: Verbosity,
    bars: bool,
    current: Option<ProgressBar>,
    index: usize,
    count: usize,
    /// Warnings printed before the stages ran (the plan's, the one-command path's choices):
    /// a stage's warning of the same problem is not printed again ([`same_problem`]).
    said: Vec<String>,
}

impl CliObserver {
    /// Bars only when stderr is a terminal and not `--quiet`.
    pub fn new(verbosity: Verbosity, said: Vec<String>) -> Self {
        let bars = verbosity != Verbosity::Quiet && std::io::stderr().is_terminal();
        CliObserver {
            verbosity,
            bars,
            current: None,
            index: 0,
            count: 0,
            said,
        }
    }
}

/// The problem a warning names, for telling repeats: its text up to the first figure, `:` or
/// `;`, after a leading `` `stage`: `` (the plan's wording). The plan's estimate and the stage's
/// measure of one problem differ in their figures ("middle size (10.927 mm)" before the run,
/// "(10.918 mm)" after it) and the one-command path words its advice differently, but they open
/// alike (audit17 E10/E12: the same warning printed twice in one run).
fn problem_key(text: &str) -> &str {
    let text = text
        .strip_prefix('`')
        .and_then(|t| t.split_once('`'))
        .and_then(|(_, rest)| rest.strip_prefix(": "))
        .unwrap_or(text);
    let end = text
        .find(|c: char| c.is_ascii_digit() || c == ':' || c == ';')
        .unwrap_or(text.len());
    text[..end].trim_end()
}

/// Whether two warnings name the same problem ([`problem_key`]); openings under 12 characters
/// are too short to tell.
pub fn same_problem(a: &str, b: &str) -> bool {
    let (a, b) = (problem_key(a), problem_key(b));
    a.len() >= 12 && a == b
}

impl RunObserver for CliObserver {
    fn stage_started(
        &mut self,
        index: usize,
        count: usize,
        stage: &'static str,
    ) -> Box<dyn Progress> {
        (self.index, self.count) = (index, count);
        if !self.bars {
            return Box::new(NoProgress);
        }
        let bar = ticking_spinner(format!("[{}/{count}] {stage}", index + 1));
        self.current = Some(bar.clone());
        Box::new(BarProgress { bar })
    }

    fn stage_finished(&mut self, record: &StageRecord) {
        if let Some(bar) = self.current.take() {
            bar.finish_and_clear();
        }
        if self.verbosity == Verbosity::Verbose {
            ui::note(&stage_line(self.index, self.count, record));
        }
        // Stages report their own warnings (e.g. a mesh too coarse for a texture) as metrics.
        if self.verbosity != Verbosity::Quiet {
            let warnings = record.metrics.get("warnings").and_then(|w| w.as_array());
            for w in warnings.into_iter().flatten().filter_map(|w| w.as_str()) {
                if self.said.iter().any(|s| same_problem(s, w)) {
                    continue;
                }
                ui::warning(&format!("stages[{}] ({}): {w}", self.index, record.stage));
            }
        }
    }
}

/// Metrics shown on the `-v` line, in this order, when a stage reports them.
const SUMMARY_KEYS: &[&str] = &[
    "print_ready",
    "self_intersecting_pairs",
    "factors",
    "offset",
    "size",
    "min_angle_deg",
    "max_deviation",
    "displaced_vertices",
    "min_displacement",
    "max_displacement",
    "reduction",
];

/// Counters of what a stage changed, shown on the `-v` line only when non-zero (an array
/// counts its items): what `repair` fixed is otherwise invisible in `46 → 50 triangles`.
const CHANGE_KEYS: &[&str] = &[
    "boundary_vertices_welded",
    "degenerate_removed",
    "duplicates_removed",
    "opposite_duplicates_kept",
    "flipped_faces",
    "shells_reoriented",
    "holes_filled",
];

/// `[2/4] scale        0.001 s  1452 → 1452 triangles  factors=[2,2,2]`.
fn stage_line(index: usize, count: usize, r: &StageRecord) -> String {
    let status = match r.status {
        solidtex_pipeline::StageStatus::Ok => "",
        solidtex_pipeline::StageStatus::Failed => "  FAILED",
    };
    let mut line = format!(
        "[{}/{count}] {:<12} {:>8.3} s  {} → {} triangles{status}",
        index + 1,
        r.stage,
        r.seconds,
        r.triangles_in,
        r.triangles_out
    );
    // The metrics that say most about each stage, when present.
    for key in SUMMARY_KEYS {
        if let Some(v) = r.metrics.get(*key) {
            line.push_str(&format!("  {key}={}", short(v)));
        }
    }
    // repair's removal of self-intersections is an object, shown when it did something.
    if let Some(removed) = r.metrics.get("self_intersections_removed")
        && let Some(pairs) = removed["pairs_in"].as_u64().filter(|&n| n > 0)
    {
        line.push_str(&format!(
            "  self_intersections_removed={pairs} (moved ≤ {} mm)",
            short(&removed["max_deviation"])
        ));
    }
    for key in CHANGE_KEYS {
        let n = match r.metrics.get(*key) {
            Some(serde_json::Value::Array(a)) => a.len() as u64,
            Some(v) => v.as_u64().unwrap_or(0),
            None => 0,
        };
        if n > 0 {
            line.push_str(&format!("  {key}={n}"));
        }
    }
    line
}

/// A metric for the one-line summary: numbers to four significant digits (`36.72`, not
/// `36.72293472290039`; `-125`, not `-124.99999618530273`), arrays item by item.
fn short(v: &serde_json::Value) -> String {
    use serde_json::Value;
    match v {
        Value::Number(n) if n.is_f64() => {
            let x = n.as_f64().unwrap_or(f64::NAN);
            if x == 0.0 || !x.is_finite() {
                return format!("{x}");
            }
            let exponent = x.abs().log10().floor() as i32;
            if !(-3..6).contains(&exponent) {
                let text = format!("{x:.3e}");
                let (mantissa, exp) = text.split_once('e').unwrap_or((&text, "0"));
                let mantissa = mantissa.trim_end_matches('0').trim_end_matches('.');
                return format!("{mantissa}e{exp}");
            }
            let decimals = (3 - exponent).max(0) as usize;
            let text = format!("{x:.decimals$}");
            if text.contains('.') {
                text.trim_end_matches('0').trim_end_matches('.').to_owned()
            } else {
                text
            }
        }
        Value::Array(items) => {
            let parts: Vec<String> = items.iter().map(short).collect();
            format!("[{}]", parts.join(","))
        }
        other => other.to_string(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The styles fall back to indicatif's defaults on a template error, which would hide a
    /// malformed template (a width or alignment that does not parse): both must parse.
    #[test]
    fn the_progress_templates_parse() {
        for t in [SPINNER_TEMPLATE, BAR_TEMPLATE] {
            assert!(ProgressStyle::with_template(t).is_ok(), "{t}");
        }
        // What the check catches: a width that is not a number.
        assert!(ProgressStyle::with_template("{bar:x}").is_err());
    }

    #[test]
    fn one_problem_in_two_wordings_is_told_apart_from_another() {
        // The plan's estimate and the stage's measure of one problem (audit17 E12).
        assert!(same_problem(
            "`texture`: the texture moves the surface by up to 3.000 mm, more than a quarter of \
             the part's middle size (10.927 mm): a typo?",
            "the texture moves the surface by up to 3.000 mm, more than a quarter of the part's \
             middle size (10.918 mm): a typo?"
        ));
        // The command's wording and the stage's (audit17 E10).
        assert!(same_problem(
            "mesh too coarse for the pattern: edge length 0.200 mm exceeds ...; --edge-length 0.1",
            "mesh too coarse for the pattern: mean edge length 0.207 mm exceeds ...; remesh to"
        ));
        assert!(!same_problem(
            "mesh too coarse for the pattern: ...",
            "the relief (3 mm) is 3.7× the smallest feature"
        ));
        // Too short an opening to tell.
        assert!(!same_problem("the part 1", "the part 2"));
        // A backquoted opening that is not a stage prefix is kept.
        assert_eq!(
            problem_key("`within_deg` is the half-angle: x"),
            "`within_deg` is the half-angle"
        );
    }

    #[test]
    fn summary_numbers_have_four_significant_digits() {
        let s = |v: serde_json::Value| short(&v);
        assert_eq!(s(serde_json::json!(36.72293472290039)), "36.72");
        assert_eq!(s(serde_json::json!(3.55964579644083e-15)), "3.56e-15");
        assert_eq!(
            s(serde_json::json!([-124.99999618530273, -105.0, 0.0])),
            "[-125,-105,0]"
        );
        assert_eq!(s(serde_json::json!(0.9743887610196725)), "0.9744");
        assert_eq!(s(serde_json::json!(0.0085)), "0.0085");
        assert_eq!(s(serde_json::json!(1234567.0)), "1.235e6");
        // Integers and booleans as they are.
        assert_eq!(s(serde_json::json!(1452)), "1452");
        assert_eq!(s(serde_json::json!(true)), "true");
    }

    #[test]
    fn the_stage_line_shows_what_repair_changed() {
        let metrics = serde_json::json!({
            "self_intersecting_pairs": 0,
            "degenerate_removed": 3,
            "flipped_faces": 0,
            "holes_filled": [{"edges": 4}, {"edges": 6}],
            "self_intersections_removed": {"pairs_in": 35, "max_deviation": 0.05612345},
        });
        let record = StageRecord {
            stage: "repair",
            seconds: 0.004,
            triangles_in: 46,
            triangles_out: 50,
            estimated_triangles: 46,
            status: solidtex_pipeline::StageStatus::Ok,
            metrics: metrics.as_object().unwrap().clone(),
        };
        let line = stage_line(0, 2, &record);
        assert!(line.starts_with("[1/2] repair"), "{line}");
        assert!(line.contains("46 → 50 triangles"), "{line}");
        assert!(line.contains("self_intersecting_pairs=0"), "{line}");
        assert!(line.contains("degenerate_removed=3"), "{line}");
        assert!(line.contains("holes_filled=2"), "{line}");
        assert!(!line.contains("flipped_faces"), "{line}");
        assert!(
            line.contains("self_intersections_removed=35 (moved ≤ 0.05612 mm)"),
            "{line}"
        );
    }
}

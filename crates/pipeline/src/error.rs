//! Errors of parsing and planning a pipeline: every one names where it is.

/// A pipeline that cannot be run as written, found before any mesh is processed.
///
/// Every variant says where the problem is: a line and column for JSON syntax, a JSON path such as
/// `stages[1].pattern.height` for everything else.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PipelineError {
    /// The text is not JSON.
    #[error("JSON syntax error at line {line}, column {column}: {message}")]
    Syntax {
        /// 1-based line.
        line: usize,
        /// 1-based column.
        column: usize,
        /// What the JSON parser expected.
        message: String,
    },
    /// A value has the wrong type, is unknown, missing, out of range or out of order.
    #[error("{path}: {message}")]
    Invalid {
        /// JSON path of the offending value, e.g. `stages[1].pattern.height`.
        path: String,
        /// What is wrong, with the allowed values or range where there is one.
        message: String,
    },
    /// A `--set PATH=VALUE` override that cannot be applied.
    #[error("override `{assignment}`: {message}")]
    Override {
        /// The assignment as given.
        assignment: String,
        /// What is wrong with it.
        message: String,
    },
    /// The plan's estimate exceeds a stage's own triangle limit (remesh `max_triangles`).
    #[error(
        "{path} ({stage}): estimated {triangles} triangles after this stage exceeds its own \
         max_triangles of {limit}; raise {path}.max_triangles or use a coarser edge length"
    )]
    OverStageLimit {
        /// JSON path of the stage, e.g. `stages[0]`.
        path: String,
        /// Stage name.
        stage: &'static str,
        /// Estimated triangles after the stage.
        triangles: u64,
        /// The stage's `max_triangles`.
        limit: u64,
    },
    /// A texture stage's scale checks refuse its pattern on the mesh the plan expects there
    /// (before any work; the stage's `force` overrides).
    #[error("{path} (texture): {refusal}")]
    Refused {
        /// JSON path of the texture stage (`stages[2]`), or `pattern` for the one-command path.
        path: String,
        /// What the checks refuse, with the figures.
        refusal: solidtex_texture::scale::Refusal,
    },
    /// The plan's estimate exceeds the triangle budget.
    #[error(
        "{path} ({stage}): {} exceeds the budget of {limit} triangles; {}",
        estimate_clause(*.triangles, *.stl_mb, *.memory_mb, .suggested.is_some()),
        budget_advice(*.suggested)
    )]
    OverBudget {
        /// JSON path of the stage, e.g. `stages[0]`.
        path: String,
        /// Stage name.
        stage: &'static str,
        /// Estimated triangles after the stage.
        triangles: u64,
        /// Estimated binary STL size after the stage, MB.
        stl_mb: f64,
        /// Estimated peak memory of the stage, MB.
        memory_mb: f64,
        /// The budget in force.
        limit: u64,
        /// A limit that would admit this plan; `None` when no machine could run it (more than
        /// [`MAX_RUNNABLE_TRIANGLES`]), so raising the limit is no advice.
        suggested: Option<u64>,
    },
}

/// Beyond this many triangles a plan is not worth a `--max-triangles` hint: about 1 TB of
/// memory at the stages' few hundred bytes per triangle, and past the `u32` corner indices of
/// the mesh type soon after.
pub const MAX_RUNNABLE_TRIANGLES: u64 = 2_000_000_000;

/// What an over-budget stage would hold. Beyond [`MAX_RUNNABLE_TRIANGLES`] the figures are
/// saturated or meaningless (a corrupt coordinate gives `u64::MAX`), so they are not printed.
fn estimate_clause(triangles: u64, stl_mb: f64, memory_mb: f64, runnable: bool) -> String {
    if runnable {
        format!(
            "estimated {triangles} triangles after this stage ({} as binary STL, about {} of \
             memory while it runs)",
            megabytes(stl_mb),
            megabytes(memory_mb)
        )
    } else {
        format!("estimated far more than {MAX_RUNNABLE_TRIANGLES} triangles after this stage")
    }
}

/// A size in MB for a message: `under 1 MB` rather than a rounded `0 MB`.
pub fn megabytes(mb: f64) -> String {
    if mb < 1.0 {
        "under 1 MB".to_owned()
    } else {
        format!("{mb:.0} MB")
    }
}

/// What shrinks a plan that no limit can admit on this machine.
pub const MACHINE_ADVICE: &str =
    "use a coarser edge length or a larger pattern (fewer, larger triangles)";

/// Why no triangle limit admits a plan of `memory_mb` on a machine of `machine_bytes` (all its
/// memory, swap included), worded for both commands' over-budget messages.
pub fn beyond_machine(memory_mb: f64, machine_bytes: f64) -> String {
    format!(
        "needs about {:.1} GB of memory, more than this machine has ({:.1} GB with swap), so a \
         higher --max-triangles cannot run it either",
        memory_mb / 1e3,
        machine_bytes / 1e9
    )
}

/// The end of an over-budget message: how to admit the plan, if anything can.
fn budget_advice(suggested: Option<u64>) -> String {
    match suggested {
        Some(n) => format!("raise the limit with --max-triangles {n} if the machine can take it"),
        // The estimate already says "far more than MAX_RUNNABLE_TRIANGLES" (audit of session
        // 24: the number came twice in one message).
        None => "no machine can run that: use a coarser edge length, or check the input's \
                 units and size"
            .to_owned(),
    }
}

impl PipelineError {
    /// An [`PipelineError::OverBudget`] whose peak-memory estimate is beyond `machine_bytes`
    /// (all the memory the machine has, swap included), reworded: raising the triangle limit
    /// cannot help there (audit D5: the advice said "--max-triangles N if the machine can take
    /// it" for a plan estimated at 2.4 TB). `None` for any other error, or when it fits.
    pub fn over_machine(&self, machine_bytes: f64) -> Option<String> {
        let PipelineError::OverBudget {
            path,
            stage,
            triangles,
            stl_mb,
            memory_mb,
            limit,
            suggested: Some(_),
        } = self
        else {
            return None;
        };
        (memory_mb * 1e6 > machine_bytes).then(|| {
            format!(
                "{path} ({stage}): {} exceeds the budget of {limit} triangles, and {}; {}",
                estimate_clause(*triangles, *stl_mb, *memory_mb, true),
                beyond_machine(*memory_mb, machine_bytes),
                MACHINE_ADVICE
            )
        })
    }

    /// Builds an [`PipelineError::Invalid`].
    pub fn invalid(path: impl Into<String>, message: impl Into<String>) -> Self {
        PipelineError::Invalid {
            path: path.into(),
            message: message.into(),
        }
    }

    /// The JSON path the error refers to, if it has one.
    pub fn path(&self) -> Option<&str> {
        match self {
            PipelineError::Invalid { path, .. }
            | PipelineError::OverBudget { path, .. }
            | PipelineError::OverStageLimit { path, .. }
            | PipelineError::Refused { path, .. } => Some(path),
            PipelineError::Syntax { .. } | PipelineError::Override { .. } => None,
        }
    }
}

/// Joins a parent JSON path and a child path from `serde_path_to_error` or
/// [`InvalidParam`](solidtex_mesh::params::InvalidParam) (`a.b`, `[2].c`, or empty).
pub(crate) fn join_path(parent: &str, child: &str) -> String {
    let child = child.trim_start_matches('.');
    match (parent.is_empty(), child.is_empty()) {
        (_, true) => parent.to_owned(),
        (true, false) => child.to_owned(),
        (false, false) if child.starts_with('[') => format!("{parent}{child}"),
        (false, false) => format!("{parent}.{child}"),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn paths_join_with_dots_and_brackets() {
        assert_eq!(
            join_path("stages[1]", "pattern.height"),
            "stages[1].pattern.height"
        );
        assert_eq!(join_path("stages[1]", "."), "stages[1]");
        assert_eq!(join_path("stages[1]", "offset[2]"), "stages[1].offset[2]");
        assert_eq!(join_path("stages", "[0]"), "stages[0]");
        assert_eq!(join_path("", "stages"), "stages");
    }

    fn over_budget(triangles: u64, stl_mb: f64, suggested: Option<u64>) -> String {
        PipelineError::OverBudget {
            path: "stages[0]".into(),
            stage: "remesh",
            triangles,
            stl_mb,
            memory_mb: stl_mb * 16.0,
            limit: 1000,
            suggested,
        }
        .to_string()
    }

    #[test]
    fn over_budget_messages_print_sizes_a_reader_can_use() {
        let small = over_budget(1500, 0.07, Some(1500));
        assert!(small.contains("estimated 1500 triangles"), "{small}");
        assert!(
            small.contains("(under 1 MB as binary STL, about 1 MB"),
            "{small}"
        );
        assert!(small.contains("--max-triangles 1500"), "{small}");

        // A corrupt coordinate saturates the estimate: no 20-digit figures.
        let huge = over_budget(u64::MAX, 3.0e29, None);
        assert!(
            huge.contains("far more than 2000000000 triangles"),
            "{huge}"
        );
        assert!(!huge.contains("18446744073709551615"), "{huge}");
        assert!(!huge.contains(" MB"), "{huge}");
        // The limit's figure once, not again in the advice (audit of session 24).
        assert_eq!(huge.matches("2000000000").count(), 1, "{huge}");
        assert!(huge.contains("no machine can run that"), "{huge}");
    }
}

//! The plan's peak-memory estimate against the machine: the triangle budget alone lets a plan
//! start that needs most of the memory there is (the vase at PolyJet dots 1 mm: 19.8 GB
//! estimated on a 23 GB machine), to be killed for lack of it many minutes later.

use anyhow::{Result, bail};
use solidtex_pipeline::{PlanWarning, StageEstimate};

/// What `/proc/meminfo` says, in bytes.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Memory {
    /// `MemAvailable`: what can be allocated now without swapping.
    pub available: f64,
    /// `MemTotal + SwapTotal`: what can be allocated at all.
    pub total: f64,
    /// `SwapTotal`, so that a refusal says "with swap" only when there is some.
    pub swap: f64,
}

impl Memory {
    /// This machine's memory, where the system says (Linux); `None` elsewhere.
    pub fn of_this_machine() -> Option<Memory> {
        parse_meminfo(&std::fs::read_to_string("/proc/meminfo").ok()?)
    }
}

/// Reads `MemAvailable`, `MemTotal` and `SwapTotal` (kB) from `/proc/meminfo` text.
fn parse_meminfo(text: &str) -> Option<Memory> {
    let kb = |key: &str| -> Option<f64> {
        let line = text.lines().find(|l| l.starts_with(key))?;
        let n: f64 = line[key.len()..]
            .trim()
            .trim_end_matches("kB")
            .trim()
            .parse()
            .ok()?;
        Some(n * 1024.0)
    };
    let swap = kb("SwapTotal:").unwrap_or(0.0);
    Some(Memory {
        available: kb("MemAvailable:")?,
        total: kb("MemTotal:")? + swap,
        swap,
    })
}

/// Refuses a plan whose largest peak-memory estimate exceeds all the memory there is; warns
/// when it exceeds what is available now (other programs may free some, or the estimate may be
/// high: within 4–20 % of measured peaks on curved parts, up to 8.6× high on piecewise-planar
/// ones, docs/pipelines.md "Size estimate").
pub fn check(estimates: &[StageEstimate], memory: Memory) -> Result<Option<PlanWarning>> {
    let Some((i, e)) = estimates
        .iter()
        .enumerate()
        .max_by(|a, b| a.1.peak_memory_mb.total_cmp(&b.1.peak_memory_mb))
    else {
        return Ok(None);
    };
    let needed = e.peak_memory_mb * 1e6;
    let gb = |b: f64| b / 1e9;
    if needed > memory.total {
        // audit19 F7: "with swap" was said on machines without any.
        let swap = if memory.swap > 0.0 { " with swap" } else { "" };
        bail!(
            "stages[{i}] ({}): needs about {:.1} GB of memory at its peak, more than this machine \
             has ({:.1} GB{swap}); use a coarser edge length or a larger pattern",
            e.stage,
            gb(needed),
            gb(memory.total)
        );
    }
    Ok((needed > memory.available).then(|| PlanWarning {
        path: format!("stages[{i}]"),
        message: format!(
            "`{}` needs about {:.1} GB of memory at its peak, more than is available now \
             ({:.1} GB): the run may swap or be killed; a coarser edge length or a larger pattern \
             needs less",
            e.stage,
            gb(needed),
            gb(memory.available)
        ),
    }))
}

#[cfg(test)]
mod tests {
    use super::*;
    use solidtex_pipeline::MeshEstimate;

    fn estimate(stage: &'static str, peak_memory_mb: f64) -> StageEstimate {
        StageEstimate {
            stage,
            triangles: 0,
            stl_mb: 0.0,
            peak_memory_mb,
            mesh: MeshEstimate::of_mesh(&solidtex_mesh::Mesh::default()),
        }
    }

    #[test]
    fn meminfo_is_read_in_bytes() {
        let text = "MemTotal:       23000000 kB\nMemFree:  1 kB\nMemAvailable:   12000000 kB\nSwapTotal:  1000000 kB\n";
        assert_eq!(
            parse_meminfo(text),
            Some(Memory {
                available: 12_000_000.0 * 1024.0,
                total: 24_000_000.0 * 1024.0,
                swap: 1_000_000.0 * 1024.0,
            })
        );
        assert_eq!(parse_meminfo("MemTotal: 1 kB\n"), None);
    }

    #[test]
    fn the_largest_peak_is_warned_above_available_and_refused_above_total() {
        let memory = Memory {
            available: 12e9,
            total: 24e9,
            swap: 1e9,
        };
        let plan = |peak: f64| {
            check(
                &[
                    estimate("repair", 100.0),
                    estimate("remesh", peak),
                    estimate("check", 1.0),
                ],
                memory,
            )
        };
        assert_eq!(plan(500.0).unwrap(), None);
        let w = plan(15_700.0).unwrap().expect("a warning");
        assert_eq!(w.path, "stages[1]");
        assert!(w.message.contains("15.7 GB"), "{}", w.message);
        let e = plan(80_000.0).unwrap_err().to_string();
        assert!(
            e.starts_with("stages[1] (remesh): needs about 80.0 GB"),
            "{e}"
        );
        assert!(e.contains("(24.0 GB with swap)"), "{e}");
        // Without swap the total is the memory alone, and the message says no more.
        let no_swap = Memory {
            swap: 0.0,
            ..memory
        };
        let e = check(&[estimate("remesh", 80_000.0)], no_swap)
            .unwrap_err()
            .to_string();
        assert!(e.contains("(24.0 GB);"), "{e}");
    }
}

//! Measurement helpers shared by the benchmark binaries (`examples/bench_*`).
//!
//! The machines this project runs on are shared and noisy, so benchmarks report process CPU time
//! next to wall time and compare against a peer measured in the same run. Nothing here prints.

use std::sync::Mutex;
use std::time::Instant;

use crate::Progress;

/// CPU time (user + system, all threads) of this process so far, in seconds.
///
/// Read from Linux `/proc/self/stat` (10 ms ticks); 0 where it is missing, so benchmarks still
/// run elsewhere and just show no CPU column.
pub fn cpu_seconds() -> f64 {
    let stat = std::fs::read_to_string("/proc/self/stat").unwrap_or_default();
    // The command name is parenthesised and may contain spaces: count fields after the last ')'.
    // There, field 0 is the state letter and fields 11 and 12 are utime and stime.
    let fields: Vec<&str> = stat
        .rsplit(')')
        .next()
        .unwrap_or("")
        .split_whitespace()
        .collect();
    let ticks = |i: usize| fields.get(i).and_then(|x| x.parse::<f64>().ok());
    ticks(11)
        .zip(ticks(12))
        .map_or(0.0, |(user, system)| (user + system) / 100.0)
}

/// CPU seconds of the live threads of this process, at nanosecond resolution (the per-thread
/// run times in Linux `/proc/self/task/*/schedstat`); 0 where missing.
///
/// Fine enough for phases of a few milliseconds, which the 10 ms ticks of [`cpu_seconds`] are
/// not; but a thread that exits takes its time with it, so differences are only meaningful
/// while the measured threads live on (the rayon pool lives for the whole process).
pub fn live_threads_cpu_seconds() -> f64 {
    let Ok(tasks) = std::fs::read_dir("/proc/self/task") else {
        return 0.0;
    };
    tasks
        .filter_map(|t| std::fs::read_to_string(t.ok()?.path().join("schedstat")).ok())
        .filter_map(|s| s.split_whitespace().next()?.parse::<f64>().ok())
        .sum::<f64>()
        * 1e-9
}

/// Wall and CPU time of one closure run.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Timing {
    /// Wall seconds.
    pub wall: f64,
    /// Process CPU seconds (all threads) spent meanwhile.
    pub cpu: f64,
}

/// Runs `f` once and measures it; returns its result with the timing.
pub fn timed<T>(f: impl FnOnce() -> T) -> (T, Timing) {
    let cpu0 = cpu_seconds();
    let t0 = Instant::now();
    let out = std::hint::black_box(f());
    let wall = t0.elapsed().as_secs_f64();
    (
        out,
        Timing {
            wall,
            cpu: cpu_seconds() - cpu0,
        },
    )
}

/// Best wall time of `repeats` runs (at least one) and their mean CPU seconds.
pub fn best_of<T>(repeats: usize, mut f: impl FnMut() -> T) -> Timing {
    let repeats = repeats.max(1);
    let cpu0 = cpu_seconds();
    let wall = (0..repeats)
        .map(|_| timed(&mut f).1.wall)
        .fold(f64::INFINITY, f64::min);
    Timing {
        wall,
        cpu: (cpu_seconds() - cpu0) / repeats as f64,
    }
}

/// A [`Progress`] that records when each phase started (wall clock, and CPU time of the live
/// threads by [`live_threads_cpu_seconds`]), to report seconds per phase.
#[derive(Debug, Default)]
pub struct PhaseTimer(Mutex<Vec<(String, Instant, f64)>>);

impl Progress for PhaseTimer {
    fn phase(&self, name: &str, _total: Option<u64>) {
        self.lock()
            .push((name.to_owned(), Instant::now(), live_threads_cpu_seconds()));
    }
}

impl PhaseTimer {
    fn lock(&self) -> std::sync::MutexGuard<'_, Vec<(String, Instant, f64)>> {
        // A panic while holding the lock cannot leave the list inconsistent: keep using it.
        self.0
            .lock()
            .unwrap_or_else(std::sync::PoisonError::into_inner)
    }

    /// Seconds per phase, in order, each phase ending where the next starts (the last at `end`).
    pub fn phases(&self, end: Instant) -> Vec<(String, f64)> {
        let v = self.lock();
        v.iter()
            .enumerate()
            .map(|(i, (name, start, _))| {
                let stop = v.get(i + 1).map_or(end, |next| next.1);
                (name.clone(), (stop - *start).as_secs_f64())
            })
            .collect()
    }

    /// CPU seconds per phase, in order, each phase ending where the next starts (the last now).
    pub fn cpu_phases(&self) -> Vec<(String, f64)> {
        let end = live_threads_cpu_seconds();
        let v = self.lock();
        v.iter()
            .enumerate()
            .map(|(i, (name, _, start))| {
                let stop = v.get(i + 1).map_or(end, |next| next.2);
                (name.clone(), stop - start)
            })
            .collect()
    }

    /// `" name=seconds"` per phase of [`cpu_phases`](Self::cpu_phases), `prefix` removed from
    /// the names: one line for a benchmark's output.
    pub fn cpu_summary(&self, prefix: &str) -> String {
        self.cpu_phases()
            .iter()
            .map(|(name, s)| format!(" {}={s:.2}", name.trim_start_matches(prefix)))
            .collect()
    }
}

/// Mean CPU seconds per phase over `repeats` runs of `run`, which reports its phases to the
/// timer it is given (phases matched by position; the runs must report the same phases).
pub fn mean_cpu_phases(repeats: usize, mut run: impl FnMut(&PhaseTimer)) -> Vec<(String, f64)> {
    let repeats = repeats.max(1);
    let mut total: Vec<(String, f64)> = Vec::new();
    for _ in 0..repeats {
        let timer = PhaseTimer::default();
        run(&timer);
        let phases = timer.cpu_phases();
        if total.is_empty() {
            total = phases;
        } else {
            for (t, p) in total.iter_mut().zip(phases) {
                t.1 += p.1;
            }
        }
    }
    total.iter_mut().for_each(|t| t.1 /= repeats as f64);
    total
}

/// Exponent `k` of the least-squares fit `y = c·x^k` to `(x, y)` points (log–log): 1 means
/// linear cost, the study's setup had 2.
pub fn fitted_exponent(points: &[(f64, f64)]) -> f64 {
    let n = points.len() as f64;
    let (lx, ly): (Vec<f64>, Vec<f64>) = points.iter().map(|&(x, y)| (x.ln(), y.ln())).unzip();
    let (mx, my) = (lx.iter().sum::<f64>() / n, ly.iter().sum::<f64>() / n);
    let sxy: f64 = lx.iter().zip(&ly).map(|(x, y)| (x - mx) * (y - my)).sum();
    let sxx: f64 = lx.iter().map(|x| (x - mx) * (x - mx)).sum();
    sxy / sxx
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_fitted_exponent_recovers_a_power_law() {
        let points: Vec<(f64, f64)> = [1.0, 4.0, 16.0].iter().map(|&x| (x, 3.0 * x * x)).collect();
        assert!((fitted_exponent(&points) - 2.0).abs() < 1e-12);
        let linear = [(0.5e6, 0.16), (2e6, 0.64), (8e6, 2.56)];
        assert!((fitted_exponent(&linear) - 1.0).abs() < 1e-9);
    }

    #[test]
    fn cpu_time_grows_with_busy_work() {
        if !std::path::Path::new("/proc/self/stat").exists() {
            return;
        }
        let (_, t) = timed(|| {
            let start = Instant::now();
            let mut x = 0u64;
            while start.elapsed().as_millis() < 60 {
                x = x.wrapping_mul(6364136223846793005).wrapping_add(1);
            }
            x
        });
        assert!(t.wall >= 0.06);
        // A busy loop of 60 ms wall is at least a few ticks of CPU, unless the machine starves us.
        assert!(t.cpu > 0.0 && t.cpu < t.wall + 0.05, "{t:?}");
    }

    #[test]
    fn phase_timer_splits_at_phase_starts() {
        let timer = PhaseTimer::default();
        timer.phase("a", None);
        std::thread::sleep(std::time::Duration::from_millis(20));
        timer.phase("b", Some(3));
        let phases = timer.phases(Instant::now());
        assert_eq!(phases.len(), 2);
        assert_eq!((phases[0].0.as_str(), phases[1].0.as_str()), ("a", "b"));
        assert!(
            phases[0].1 >= 0.02 && phases[1].1 < phases[0].1,
            "{phases:?}"
        );
    }
}

//! Many scenarios in parallel (rayon).

use super::recorder::{SimulationResult, record_every};
use super::scenario::Scenario;
use super::summary::Summary;
use crate::error::{Error, Result};
use rayon::prelude::*;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};

/// The most worker threads a sweep starts (a larger request is capped to it, and to the number
/// of scenarios).
pub const MAX_SWEEP_THREADS: usize = 256;

/// Runs every scenario, in parallel on `threads` worker threads (all cores when `None`), and
/// returns the results in the input order. `progress(done, total)` is called from the workers
/// after each run.
///
/// `threads` is capped to the number of scenarios and to [`MAX_SWEEP_THREADS`]; when it then
/// equals the size of rayon's global pool (all cores), that pool is used.
///
/// # Errors
/// The outer error is a failure to start the thread pool; each run has its own result.
pub fn sweep(
    scenarios: &[Scenario],
    threads: Option<usize>,
    progress: &(dyn Fn(usize, usize) + Sync),
) -> Result<Vec<Result<SimulationResult>>> {
    sweep_cancellable(scenarios, threads, progress, &AtomicBool::new(false))
}

/// As [`sweep`], and the runs stop as soon as `cancel` is set (a run checks it before every
/// step): the runs not finished by then end with [`Error::Cancelled`].
///
/// # Errors
/// As [`sweep`].
pub fn sweep_cancellable(
    scenarios: &[Scenario],
    threads: Option<usize>,
    progress: &(dyn Fn(usize, usize) + Sync),
    cancel: &AtomicBool,
) -> Result<Vec<Result<SimulationResult>>> {
    sweep_map(scenarios, threads, progress, cancel, &|r| r)
}

/// As [`sweep_cancellable`], keeping only the [`Summary`] of each run: a run's time series are
/// dropped as soon as it is summarized, so memory stays flat in the number of runs.
///
/// # Errors
/// As [`sweep`].
pub fn sweep_summaries(
    scenarios: &[Scenario],
    threads: Option<usize>,
    progress: &(dyn Fn(usize, usize) + Sync),
    cancel: &AtomicBool,
) -> Result<Vec<Result<Summary>>> {
    sweep_map(scenarios, threads, progress, cancel, &|r| Summary::new(&r))
}

/// As [`sweep_cancellable`], each run's series thinned to every `every`-th sample
/// ([`SimulationResult::thinned`]) as soon as it ends, so a held result takes about 1/`every`
/// of the memory; its summary stays the full run's.
///
/// # Errors
/// [`Error::InvalidParameter`] naming `record` when `every` is 0 (before any run); otherwise
/// as [`sweep`].
pub fn sweep_thinned(
    scenarios: &[Scenario],
    threads: Option<usize>,
    progress: &(dyn Fn(usize, usize) + Sync),
    cancel: &AtomicBool,
    every: usize,
) -> Result<Vec<Result<SimulationResult>>> {
    let every = record_every(every)?;
    let thin = |r: SimulationResult| r.thinned_by(every);
    sweep_map(scenarios, threads, progress, cancel, &thin)
}

/// Runs every scenario in parallel and maps each finished run through `keep`.
fn sweep_map<T: Send>(
    scenarios: &[Scenario],
    threads: Option<usize>,
    progress: &(dyn Fn(usize, usize) + Sync),
    cancel: &AtomicBool,
    keep: &(dyn Fn(SimulationResult) -> T + Sync),
) -> Result<Vec<Result<T>>> {
    let total = scenarios.len();
    let done = AtomicUsize::new(0);
    let run = || {
        scenarios
            .par_iter()
            .map(|s| {
                let r = s.run_cancellable(cancel).map(keep);
                progress(done.fetch_add(1, Ordering::Relaxed) + 1, total);
                r
            })
            .collect()
    };
    let threads = threads.map(|n| n.clamp(1, total.clamp(1, MAX_SWEEP_THREADS)));
    match threads {
        Some(n) if n != rayon::current_num_threads() => {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(n)
                .build()
                .map_err(|e| {
                    Error::invalid_parameter(
                        "threads",
                        format!("cannot start the thread pool: {e}"),
                    )
                })?;
            Ok(pool.install(run))
        }
        _ => Ok(run()),
    }
}

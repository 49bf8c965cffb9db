//! Many scenarios in parallel (rayon).

use super::recorder::SimulationResult;
use super::scenario::Scenario;
use crate::error::{Error, Result};
use rayon::prelude::*;
use std::sync::atomic::{AtomicUsize, Ordering};

/// Runs every scenario, in parallel on `threads` worker threads (all cores when `None`), and
/// returns the results in the input order. `progress(done, total)` is called from the workers
/// after each run.
///
/// # Errors
/// The outer error is a failure to start the thread pool; each run has its own result.
pub fn sweep(
    scenarios: &[Scenario],
    threads: Option<usize>,
    progress: &(dyn Fn(usize, usize) + Sync),
) -> Result<Vec<Result<SimulationResult>>> {
    let total = scenarios.len();
    let done = AtomicUsize::new(0);
    let run = || {
        scenarios
            .par_iter()
            .map(|s| {
                let r = s.run();
                progress(done.fetch_add(1, Ordering::Relaxed) + 1, total);
                r
            })
            .collect()
    };
    match threads {
        None => Ok(run()),
        Some(n) => {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(n.max(1))
                .build()
                .map_err(|e| {
                    Error::invalid_parameter(
                        "threads",
                        format!("cannot start the thread pool: {e}"),
                    )
                })?;
            Ok(pool.install(run))
        }
    }
}

//! Real-time pacing: [`Simulation::run_paced`] runs the steps against the wall clock.
//!
//! At real-time factor F (1 = real time, 2 = twice as fast) step k (k = 1, 2, …, counted from
//! the start of the paced run) must be computed by its deadline `t₀ + k h / F` (h the step,
//! t₀ the wall-clock start). After each step the loop reads the clock: a step finished after
//! its deadline is a **missed deadline** (the loop goes straight on, the later deadlines stay
//! where they are, so one slow step does not shift the schedule); otherwise it sleeps until the
//! deadline. The **jitter** of a step is its wake time minus its deadline (≥ 0, s): what a
//! plant or a controller wired to the loop would see as the timing error of its sample. The
//! clock is injectable ([`Clock`]), so the pacing logic is tested with a scripted clock; the
//! [`WallClock`] sleeps with `std::thread::sleep` to within a margin of the deadline and spins
//! the rest, since a plain sleep overshoots by tens of microseconds.

use super::{Simulation, Sink};
use crate::error::{Error, Result};
use std::ops::ControlFlow;
use std::time::{Duration, Instant};

/// A monotonic clock that can sleep until a deadline (times from an arbitrary origin).
pub trait Clock {
    /// The current time.
    fn now(&mut self) -> Duration;
    /// Sleeps until `deadline` (returns at once if it has passed) and returns the wake time.
    fn sleep_until(&mut self, deadline: Duration) -> Duration;
}

/// The wall clock (`Instant`): sleeps until `spin` before a deadline, then spins to it.
#[derive(Clone, Copy, Debug)]
pub struct WallClock {
    origin: Instant,
    spin: Duration,
}

impl WallClock {
    /// A wall clock that spins the last 200 µs before each deadline.
    pub fn new() -> Self {
        WallClock::with_spin(Duration::from_micros(200))
    }

    /// A wall clock that spins the last `spin` before each deadline (zero: sleep only).
    pub fn with_spin(spin: Duration) -> Self {
        WallClock {
            origin: Instant::now(),
            spin,
        }
    }
}

impl Default for WallClock {
    fn default() -> Self {
        WallClock::new()
    }
}

impl Clock for WallClock {
    fn now(&mut self) -> Duration {
        self.origin.elapsed()
    }

    fn sleep_until(&mut self, deadline: Duration) -> Duration {
        let now = self.now();
        if let Some(rest) = deadline.checked_sub(now + self.spin) {
            std::thread::sleep(rest);
        }
        loop {
            let now = self.now();
            if now >= deadline {
                return now;
            }
            std::hint::spin_loop();
        }
    }
}

/// What a paced run measured (times in seconds).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct PacingReport {
    /// The real-time factor F.
    pub factor: f64,
    /// Steps taken.
    pub steps: usize,
    /// Steps that finished after their deadline.
    pub missed: usize,
    /// The largest lateness of a missed step: finish time − deadline (s; 0 if none missed).
    pub max_lateness: f64,
    /// The smallest slack of a step that made it: deadline − finish time (s; infinite if none).
    pub min_slack: f64,
    /// Wake jitter (wake time − deadline) of the steps that slept: mean, RMS and maximum (s).
    pub jitter_mean: f64,
    /// RMS of the wake jitter (s).
    pub jitter_rms: f64,
    /// Largest wake jitter (s).
    pub jitter_max: f64,
    /// Wall-clock time of the whole paced run (s).
    pub wall_time: f64,
}

impl<S: Sink> Simulation<S> {
    /// Runs to the end paced against `clock` at real-time factor `factor`: step k is due
    /// `k h / factor` after the start; each step is computed, then the loop sleeps until its
    /// deadline (a step that finishes late counts as missed and the loop goes straight on). Returns the missed deadlines and the jitter; the recorded run is the same as
    /// [`run`](Simulation::run)'s.
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] unless `factor` is finite and > 0; as [`Simulation::step`].
    pub fn run_paced(&mut self, factor: f64, clock: &mut dyn Clock) -> Result<PacingReport> {
        if !(factor.is_finite() && factor > 0.0) {
            return Err(Error::invalid_parameter(
                "realtime factor",
                format!("must be finite and > 0, got {factor}"),
            ));
        }
        let period = self.settings().dt / factor;
        let mut report = PacingReport {
            factor,
            min_slack: f64::INFINITY,
            ..Default::default()
        };
        let (mut sum, mut sum2, mut slept) = (0.0, 0.0, 0usize);
        self.recorder_mut().prefault();
        let start = clock.now();
        let _: ControlFlow<()> = self.run_monitored(1, &mut |_, _| {
            report.steps += 1;
            let deadline = start + Duration::from_secs_f64(report.steps as f64 * period);
            let done = clock.now();
            if done > deadline {
                report.missed += 1;
                report.max_lateness = report.max_lateness.max((done - deadline).as_secs_f64());
                return ControlFlow::Continue(());
            }
            report.min_slack = report.min_slack.min((deadline - done).as_secs_f64());
            let woke = clock.sleep_until(deadline);
            let jitter = woke.saturating_sub(deadline).as_secs_f64();
            sum += jitter;
            sum2 += jitter * jitter;
            slept += 1;
            report.jitter_max = report.jitter_max.max(jitter);
            ControlFlow::Continue(())
        })?;
        if slept > 0 {
            report.jitter_mean = sum / slept as f64;
            report.jitter_rms = (sum2 / slept as f64).sqrt();
        }
        report.wall_time = clock.now().saturating_sub(start).as_secs_f64();
        Ok(report)
    }
}

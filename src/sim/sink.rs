//! Recording through a sink: the [`Sink`] trait (what a run hands out at each sample and for
//! each event) and its implementation by the [`Recorder`]. The simulation depends on the
//! sink, never the other way round: this module and the recorder do not use the simulation
//! module (`tests/sink.rs` keeps it so).

use super::recorder::{Event, Recorder, RunInfo};
use crate::error::Result;
use crate::system::{BracedSystem, SystemData};

/// Where a run's samples and events go. Implementations must not allocate per call if the
/// run is to stay allocation-free.
///
/// A [`Simulation`](super::Simulation) owns one [`Sink`] (by default the [`Recorder`], which
/// keeps every series of [`TimeSeries::SERIES`](super::TimeSeries::SERIES) in memory for the
/// result). A run of N = round(duration / h) steps has the N + 1 samples t_k = k h,
/// k = 0, …, N. At each sample the simulation prepares the system at (q, q̇), runs the
/// controller, looks for events, then calls:
/// - [`Sink::event`] for each event of the sample (pull start/end, saturation start/end, …),
///   in the order found, before the sample's [`Sink::record`];
/// - [`Sink::record`] once, with the solved system data of the sample (sizes: s joints, p
///   contacts; `f_n_held` has length p, `telemetry` the controller's telemetry width, both as
///   in the [`RunInfo`]).
///
/// When a step fails after its sample was recorded (e.g. a non-finite state in the RK4
/// stages) and is taken again, the simulation first calls [`Sink::truncate`]`(k)` so that the
/// retried sample k does not appear twice. [`Sink::begin`] is called once, before the first
/// sample, with the run's description.
///
/// [`Simulation::with_sink`](super::Simulation::with_sink) runs with one (e.g. a sink that
/// streams samples to a file or keeps only a summary; `tests/sink.rs` has one that sees the
/// same samples as the recorder).
pub trait Sink {
    /// Called once before the first sample with the run's description (joint, contact,
    /// point and telemetry names, step, duration) and its number of samples N + 1. The
    /// default does nothing.
    ///
    /// # Errors
    /// Any: the run is refused (e.g. a file that cannot be opened).
    fn begin(&mut self, info: &RunInfo, samples: usize) -> Result<()> {
        let _ = (info, samples);
        Ok(())
    }

    /// One sample at time `t` (s): `sd` is the system data solved at the sample's state
    /// with this sample's input (positions, velocities, torques, f_n, …; read it through
    /// [`SystemData`]'s accessors and `system`'s model); `f_n_held` (N, length p) is f_n with
    /// the previous step's input still held (equal to f_n at the first sample and under
    /// continuous control); `telemetry` is the controller's telemetry row.
    ///
    /// # Errors
    /// Any: the run stops with it (the state is the one at the start of the step).
    fn record(
        &mut self,
        t: f64,
        system: &BracedSystem,
        sd: &SystemData,
        f_n_held: &[f64],
        telemetry: &[f64],
    ) -> Result<()>;

    /// An event found at a sample (before that sample's [`record`](Sink::record)).
    fn event(&mut self, e: Event);

    /// Drops the samples from index `rows` on (the first `rows` samples stay) and the events
    /// of steps ≥ `rows`: the step `rows` failed after its sample was recorded and is taken
    /// again.
    fn truncate(&mut self, rows: usize);

    /// Called by [`Simulation::run_paced`](super::Simulation::run_paced) before its clock
    /// starts: touch the memory the run will write, so that no sample of a real-time run
    /// waits for a first-touch page fault. The default does nothing.
    fn prefault(&mut self) {}
}

impl Sink for Recorder {
    fn record(
        &mut self,
        t: f64,
        system: &BracedSystem,
        sd: &SystemData,
        f_n_held: &[f64],
        telemetry: &[f64],
    ) -> Result<()> {
        Recorder::record(self, t, system, sd, f_n_held, telemetry)
    }

    fn event(&mut self, e: Event) {
        Recorder::event(self, e)
    }

    fn truncate(&mut self, rows: usize) {
        Recorder::truncate(self, rows)
    }

    fn prefault(&mut self) {
        Recorder::prefault(self)
    }
}

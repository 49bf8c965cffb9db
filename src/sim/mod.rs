//! Simulation: the RK4 loop with a sampled controller, recording, scenarios.

mod disturbance;
mod effort;
mod pacing;
mod paper;
mod recorder;
mod scenario;
mod settings;
mod simulation;
mod sink;
mod summary;
mod sweep;

pub use disturbance::{ControllerModel, Disturbances};
pub use pacing::{Clock, PacingReport, WallClock};
pub use paper::PAPER_SCENARIO_TOML;
pub use recorder::{
    Event, EventKind, Limit, MAX_RECORDING_BYTES, RESERVE_CHUNK_ROWS, Recorder, RunInfo, Series,
    SimulationResult, Thinning, TimeSeries, Width,
};
pub use scenario::{ControllerSpec, ModelSource, Scenario};
pub use simulation::{
    EVENT_TIME_TOLERANCE, InitialCurrent, InitialState, MAX_EVENTS_PER_STEP, PullPolicy,
    SampleMode, Simulation, SimulationSettings,
};
pub use sink::Sink;
pub use summary::{
    ContactModeSummary, EffortSummary, ForceSummary, Summary, SummaryOptions, TaskSummary,
};
pub use sweep::{MAX_SWEEP_THREADS, sweep, sweep_cancellable, sweep_summaries, sweep_thinned};

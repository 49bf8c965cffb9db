//! Simulation: the RK4 loop with a sampled controller, recording, scenarios.

mod recorder;
mod scenario;
mod simulation;

pub use recorder::{Event, EventKind, Limit, Recorder, RunInfo, SimulationResult, TimeSeries};
pub use scenario::{ControllerSpec, ModelSource, Scenario};
pub use simulation::{
    InitialCurrent, InitialState, PullPolicy, SampleMode, Simulation, SimulationSettings,
};

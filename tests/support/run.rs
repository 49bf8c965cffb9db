//! Running simulations to the end: a braced system under a controller, a scenario, or many
//! scenarios in parallel.

use bracing::control::Controller;
use bracing::sim::{InitialState, Scenario, SimulationSettings, sweep};
use bracing::{BracedSystem, Simulation, SimulationResult};

/// Simulates `system` under `controller` with `settings` from `init` to the end and returns the
/// result (panics on any error).
pub fn run(
    system: BracedSystem,
    controller: impl Controller + 'static,
    settings: SimulationSettings,
    init: &InitialState,
) -> SimulationResult {
    let mut sim =
        Simulation::new(system, Box::new(controller), settings, init).expect("valid simulation");
    sim.run().expect("simulation runs to the end");
    sim.into_result()
}

/// Runs a scenario to the end (panics with the scenario name on error).
pub fn run_scenario(sc: &Scenario) -> SimulationResult {
    sc.run()
        .unwrap_or_else(|e| panic!("scenario {:?} failed: {e}", sc.name))
}

/// Runs scenarios in parallel (rayon), results in the input order.
pub fn run_all(scs: &[Scenario]) -> Vec<SimulationResult> {
    sweep(scs, None, &|_, _| {})
        .expect("thread pool")
        .into_iter()
        .zip(scs)
        .map(|(r, sc)| r.unwrap_or_else(|e| panic!("scenario {:?} failed: {e}", sc.name)))
        .collect()
}

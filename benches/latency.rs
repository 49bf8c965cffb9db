//! Worst-case step time of the paper scenario: the distribution of single
//! `Simulation::step` wall times over 10⁶ steps after warm-up. Not run by CI.
//!
//! ```sh
//! cargo bench --bench latency                              # paper form, current actuation
//! cargo bench --bench latency -- --form priority --actuation voltage --steps 1000000
//! ```
//!
//! The steps come from back-to-back 20-s runs (4000 steps each); building each run is not
//! timed, the first run is a warm-up. Each step is timed alone with `Instant` (its overhead,
//! a few tens of ns, is included). Prints the median, p99, p99.9 and maximum, and p99.9 over
//! the median. Then the cost of one `StandaloneController::command` (the controller alone, at
//! the recorded samples of a run, in order; the mean over 100 passes). On a shared machine the tail measures the machine as much as the code: run it
//! idle, ideally pinned (`taskset -c 1 cargo bench --bench latency`).

use bracing::Actuation;
use bracing::control::{BracingForm, StandaloneController};
use bracing::sim::{ControllerSpec, Scenario};
use std::time::Instant;

fn arg(name: &str) -> Option<String> {
    let args: Vec<String> = std::env::args().collect();
    args.iter()
        .position(|a| a == name)
        .and_then(|i| args.get(i + 1).cloned())
}

fn main() {
    let form = match arg("--form").as_deref() {
        None | Some("paper") => BracingForm::Paper,
        Some("priority") => BracingForm::Priority,
        Some("inverse-dynamics") => BracingForm::InverseDynamics,
        Some(f) => panic!("unknown form {f:?} (paper, priority, inverse-dynamics)"),
    };
    let actuation = match arg("--actuation").as_deref() {
        None | Some("current") => Actuation::Current,
        Some("voltage") => Actuation::Voltage,
        Some("torque") => Actuation::Torque,
        Some(a) => panic!("unknown actuation {a:?} (torque, current, voltage)"),
    };
    let total: usize = arg("--steps").map_or(1_000_000, |s| s.parse().expect("--steps N"));
    let mut sc = Scenario::paper();
    sc.actuation = actuation;
    if let ControllerSpec::Bracing(b) = &mut sc.controller {
        b.form = form;
    }
    let mut times = Vec::with_capacity(total);
    let mut warm = sc.build().expect("paper scenario");
    warm.run().expect("warm-up run");
    while times.len() < total {
        let mut sim = sc.build().expect("paper scenario");
        while !sim.finished() && times.len() < total {
            let start = Instant::now();
            sim.step().expect("step");
            times.push(start.elapsed().as_secs_f64());
        }
    }
    times.sort_by(f64::total_cmp);
    let at = |p: f64| times[((times.len() as f64 * p) as usize).min(times.len() - 1)] * 1e6;
    let median = at(0.5);
    println!(
        "latency of one RK4 step, {form:?} form, {} actuation, {} steps: median {median:.3} µs, \
         p99 {:.3} µs, p99.9 {:.3} µs, max {:.1} µs; p99.9 / median = {:.2}",
        actuation.as_str(),
        times.len(),
        at(0.99),
        at(0.999),
        times[times.len() - 1] * 1e6,
        at(0.999) / median
    );

    let mut sim = sc.build().expect("paper scenario");
    sim.run().expect("run");
    let r = sim.into_result();
    let s = r.info.dof;
    let series = |name| r.series.series(name).expect("series");
    let (t, q, qd, i) = (series("t"), series("q"), series("qd"), series("current"));
    let voltage = actuation == Actuation::Voltage;
    let mut ctrl = StandaloneController::from_scenario(&sc).expect("controller");
    let passes = 100;
    let start = Instant::now();
    let mut sink = 0.0;
    for _ in 0..passes {
        for k in 0..r.rows {
            let row = k * s..(k + 1) * s;
            let current = voltage.then(|| &i[row.clone()]);
            sink += ctrl
                .command(t[k], &q[row.clone()], &qd[row], current)
                .expect("command")[0];
        }
    }
    let per_call = start.elapsed().as_secs_f64() / (passes * r.rows) as f64;
    assert!(sink.is_finite());
    println!(
        "StandaloneController::command, {form:?} form, {} actuation: {:.3} µs per call (mean of {} calls)",
        actuation.as_str(),
        per_call * 1e6,
        passes * r.rows
    );
}

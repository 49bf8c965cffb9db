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
//! the median. Next to it, the same statistics of the machine's floor: a fixed chain of
//! dependent multiply-adds calibrated to the step's median and timed between the steps, so that
//! both see the same interrupts and steal time. Then the cost of one
//! `StandaloneController::command` (the controller alone, at the recorded samples of a run, in
//! order; the mean over 100 passes). On a shared machine the tail measures the machine as much
//! as the code (the floor shows how much): run it idle, ideally pinned
//! (`taskset -c 1 cargo bench --bench latency`).

use bracing::Actuation;
use bracing::control::{BracingForm, StandaloneController};
use bracing::sim::{ControllerSpec, Scenario};
use std::hint::black_box;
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
    let mut warm = sc.build().expect("paper scenario");
    warm.run().expect("warm-up run");
    // The machine's floor: a fixed chain of dependent multiply-adds as long as a median step,
    // timed the same way and interleaved with the steps, so both see the same interrupts,
    // steal time and frequency changes. Its tail is what the machine adds to any work of that
    // length; the step's tail beyond it is the step's own.
    let step_median = {
        let mut sim = sc.build().expect("paper scenario");
        let mut t: Vec<f64> = (0..2000)
            .map(|_| {
                let start = Instant::now();
                sim.step().expect("step");
                start.elapsed().as_secs_f64()
            })
            .collect();
        t.sort_by(f64::total_cmp);
        t[t.len() / 2]
    };
    let chain = calibrate(step_median);
    let mut times = Vec::with_capacity(total);
    let mut floor = Vec::with_capacity(total);
    let mut x = 1.0;
    while times.len() < total {
        let mut sim = sc.build().expect("paper scenario");
        // As a real-time loop would: the recording's memory touched before the first step.
        sim.recorder_mut().prefault();
        while !sim.finished() && times.len() < total {
            let start = Instant::now();
            sim.step().expect("step");
            times.push(start.elapsed().as_secs_f64());
            let start = Instant::now();
            x = multiply_adds(chain, x);
            floor.push(start.elapsed().as_secs_f64());
        }
    }
    assert!(x.is_finite());
    let step = Distribution::of(times);
    let machine = Distribution::of(floor);
    println!(
        "latency of one RK4 step, {form:?} form, {} actuation, {} steps: {}",
        actuation.as_str(),
        step.count,
        step.line()
    );
    println!(
        "the machine's floor, {chain} dependent multiply-adds timed between the steps: {}",
        machine.line()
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

/// `n` dependent multiply-adds: a fixed amount of work whose time varies only with the machine.
fn multiply_adds(n: usize, mut x: f64) -> f64 {
    for _ in 0..n {
        x = black_box(x).mul_add(0.999_999_9, 1e-9);
    }
    x
}

/// The chain length whose median time is `target` seconds.
fn calibrate(target: f64) -> usize {
    let median = |n: usize| {
        let mut t: Vec<f64> = (0..501)
            .map(|_| {
                let start = Instant::now();
                black_box(multiply_adds(n, 1.0));
                start.elapsed().as_secs_f64()
            })
            .collect();
        t.sort_by(f64::total_cmp);
        t[t.len() / 2]
    };
    let mut n = 1000;
    for _ in 0..3 {
        n = ((n as f64 * target / median(n)).round() as usize).max(1);
    }
    n
}

/// Order statistics of a set of wall times (seconds).
struct Distribution {
    sorted: Vec<f64>,
    count: usize,
}

impl Distribution {
    fn of(mut times: Vec<f64>) -> Self {
        times.sort_by(f64::total_cmp);
        let count = times.len();
        Self {
            sorted: times,
            count,
        }
    }

    /// The `p`-quantile in µs.
    fn at(&self, p: f64) -> f64 {
        self.sorted[((self.count as f64 * p) as usize).min(self.count - 1)] * 1e6
    }

    fn line(&self) -> String {
        let median = self.at(0.5);
        format!(
            "median {median:.3} µs, p99 {:.3} µs, p99.9 {:.3} µs, max {:.1} µs; \
             p99 / median = {:.2}, p99.9 / median = {:.2}",
            self.at(0.99),
            self.at(0.999),
            self.at(1.0),
            self.at(0.99) / median,
            self.at(0.999) / median
        )
    }
}

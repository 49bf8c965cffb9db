//! Recording through a sink: a user's own sink sees exactly the samples and
//! events the in-memory recorder keeps; a step retried after a failure is not recorded twice;
//! the core run loop's hook stops a run where it says. And the layering: recording does not
//! depend on the simulation (the simulation uses the sink and the recorder;
//! `sim/recorder.rs`, `sim/sink.rs` and `sim/settings.rs` must not use `sim/simulation.rs`,
//! they formed an import cycle before).

use bracing::control::{ControlContext, Controller, State, TelemetryChannel};
use bracing::sim::{Event, RunInfo, SampleMode, Scenario, Simulation, Sink};
use bracing::{BracedSystem, Error, SystemData};
use std::ops::ControlFlow;
use std::path::Path;

/// Keeps t, f_n, f_n_held and q of every sample, and the events (a "summary" sink).
#[derive(Default)]
struct Keep {
    began: Option<(usize, usize, usize)>,
    t: Vec<f64>,
    f_n: Vec<f64>,
    f_n_held: Vec<f64>,
    q: Vec<f64>,
    telemetry: Vec<f64>,
    events: Vec<Event>,
    truncated: Vec<usize>,
}

impl Sink for Keep {
    fn begin(&mut self, info: &RunInfo, samples: usize) -> bracing::Result<()> {
        self.began = Some((samples, info.contacts.len(), info.telemetry.len()));
        Ok(())
    }

    fn record(
        &mut self,
        t: f64,
        _system: &BracedSystem,
        sd: &SystemData,
        f_n_held: &[f64],
        telemetry: &[f64],
    ) -> bracing::Result<()> {
        self.t.push(t);
        self.f_n.extend_from_slice(sd.normal_forces().as_slice());
        self.f_n_held.extend_from_slice(f_n_held);
        self.q.extend_from_slice(sd.positions().as_slice());
        self.telemetry.extend_from_slice(telemetry);
        Ok(())
    }

    fn event(&mut self, e: Event) {
        self.events.push(e);
    }

    fn truncate(&mut self, rows: usize) {
        self.truncated.push(rows);
        let p = self.f_n.len() / self.t.len().max(1);
        let s = self.q.len() / self.t.len().max(1);
        let w = self.telemetry.len() / self.t.len().max(1);
        self.t.truncate(rows);
        self.f_n.truncate(rows * p);
        self.f_n_held.truncate(rows * p);
        self.q.truncate(rows * s);
        self.telemetry.truncate(rows * w);
        self.events.retain(|e| e.step < rows);
    }
}

/// The paper scenario, shortened; pulls continue so that events are recorded.
fn scenario(duration: f64) -> Scenario {
    let mut sc = Scenario::paper();
    sc.simulation.duration = duration;
    sc.simulation.on_pull = bracing::sim::PullPolicy::Continue;
    sc
}

/// As [`scenario`], with joint 1's current limited to 60 % of the largest it draws unlimited,
/// so that the run has saturation events.
fn saturating(duration: f64) -> Scenario {
    let mut sc = scenario(duration);
    let r = sc.run().unwrap();
    let s = r.info.dof;
    let peak = (0..r.rows)
        .map(|k| r.series.current[k * s + 1].abs())
        .fold(0.0, f64::max);
    let mut spec = bracing::Model::paper_arm().spec().clone();
    spec.links[1].joint.motor.as_mut().unwrap().current_limit = Some(0.6 * peak);
    sc.model = bracing::sim::ModelSource::Inline(Box::new(spec));
    sc
}

fn with_sink<S: Sink>(sc: &Scenario, sink: S) -> Simulation<S> {
    let system = sc.system().unwrap();
    let controller = sc.controller.build(&system).unwrap();
    let mut sim = Simulation::with_sink(system, controller, sc.simulation, &sc.initial, sink)
        .expect("set-up");
    sc.attach_disturbances(&mut sim).unwrap();
    sim
}

#[test]
fn a_custom_sink_sees_the_recorders_samples_and_events() {
    for sample in [SampleMode::ZeroOrderHold, SampleMode::Continuous] {
        let mut sc = saturating(1.0);
        sc.simulation.sample = sample;
        let r = sc.run().unwrap();
        let mut sim = with_sink(&sc, Keep::default());
        sim.run().unwrap();
        let keep = sim.into_sink();
        let (s, p) = (r.info.dof, r.info.contacts.len());
        assert_eq!(keep.began, Some((r.rows, p, r.info.telemetry.len())));
        assert_eq!(keep.t.len(), r.rows, "{sample:?}: samples");
        assert_eq!(keep.t.len(), sc.simulation.steps() + 1);
        // The same computation hands the same numbers to both sinks: equal bit for bit.
        let same = |a: &[f64], b: &[f64]| {
            a.len() == b.len() && a.iter().zip(b).all(|(x, y)| x.to_bits() == y.to_bits())
        };
        assert!(same(&keep.t, &r.series.t));
        assert!(same(&keep.f_n, &r.series.f_n) && keep.f_n.len() == r.rows * p);
        assert!(same(&keep.f_n_held, &r.series.f_n_held));
        assert!(same(&keep.q, &r.series.q) && keep.q.len() == r.rows * s);
        assert!(same(&keep.telemetry, &r.series.telemetry));
        assert_eq!(keep.events, r.events, "{sample:?}: events");
        assert!(
            !keep.events.is_empty(),
            "{sample:?}: the run has saturation events"
        );
        assert!(keep.truncated.is_empty());
        // The times are the sample grid t_k = k h.
        for (k, t) in keep.t.iter().enumerate() {
            assert!((t - k as f64 * sc.simulation.dt).abs() < 1e-12);
        }
        println!(
            "{sample:?}: {} samples, {} events, identical in both sinks",
            keep.t.len(),
            keep.events.len()
        );
    }
}

/// Wraps a controller and fails once, at its first call inside step `fail_step` after the
/// sample (an RK4 stage at t = (k + ½) h: continuous control calls the controller there).
struct FailOnce {
    inner: Box<dyn Controller>,
    dt: f64,
    fail_step: usize,
    failed: bool,
}

impl Controller for FailOnce {
    fn control(
        &mut self,
        state: &State<'_>,
        ctx: &mut ControlContext<'_>,
        u: &mut [f64],
    ) -> bracing::Result<()> {
        let mid = (self.fail_step as f64 + 0.5) * self.dt;
        if !self.failed && (state.t - mid).abs() < 1e-12 {
            self.failed = true;
            return Err(Error::InvalidParameter {
                what: "test".into(),
                reason: "fails once".into(),
            });
        }
        self.inner.control(state, ctx, u)
    }

    fn telemetry_channels(&self) -> Vec<TelemetryChannel> {
        self.inner.telemetry_channels()
    }

    fn telemetry(&mut self, ctx: &mut ControlContext<'_>, out: &mut [f64]) {
        self.inner.telemetry(ctx, out)
    }
}

#[test]
fn a_retried_step_is_recorded_once() {
    let mut sc = scenario(0.05);
    sc.simulation.sample = SampleMode::Continuous;
    let system = sc.system().unwrap();
    let controller = Box::new(FailOnce {
        inner: sc.controller.build(&system).unwrap(),
        dt: sc.simulation.dt,
        fail_step: 3,
        failed: false,
    });
    let mut sim = Simulation::with_sink(
        system,
        controller,
        sc.simulation,
        &sc.initial,
        Keep::default(),
    )
    .unwrap();
    for _ in 0..3 {
        sim.step().unwrap();
    }
    let before = sim.state().to_vec();
    let err = sim.step().expect_err("the controller fails inside step 3");
    assert!(matches!(err, Error::InvalidParameter { .. }), "{err}");
    // The sample of step 3 went out before the failure; the state is the step's start.
    assert_eq!(sim.recorder().t.len(), 4);
    assert_eq!(sim.state(), &before[..]);
    assert_eq!(sim.step_index(), 3);
    sim.run().unwrap();
    let keep = sim.into_sink();
    assert_eq!(
        keep.truncated,
        vec![3],
        "the retried sample is dropped once"
    );
    let steps = sc.simulation.steps();
    assert_eq!(keep.t.len(), steps + 1);
    for (k, t) in keep.t.iter().enumerate() {
        assert!(
            (t - k as f64 * sc.simulation.dt).abs() < 1e-12,
            "sample {k} at {t}"
        );
    }
}

#[test]
fn the_run_loop_hook_reports_and_stops() {
    let sc = scenario(0.1);
    let steps = sc.simulation.steps();
    // Reports every 7 steps, never stopping: the whole run and its final sample.
    let mut sim = sc.build().unwrap();
    let mut seen = Vec::new();
    let flow = sim
        .run_monitored(7, &mut |k, total| {
            seen.push((k, total));
            ControlFlow::<()>::Continue(())
        })
        .unwrap();
    assert_eq!(flow, ControlFlow::Continue(()));
    let want: Vec<_> = (1..=steps)
        .filter(|k| k % 7 == 0)
        .map(|k| (k, steps))
        .collect();
    assert_eq!(seen, want);
    assert_eq!(sim.recorder().rows(), steps + 1);
    // Stops after step 5 with the hook's value: five samples, no final one.
    let mut sim = sc.build().unwrap();
    let flow = sim
        .run_monitored(1, &mut |k, _| {
            if k == 5 {
                ControlFlow::Break("stop")
            } else {
                ControlFlow::Continue(())
            }
        })
        .unwrap();
    assert_eq!(flow, ControlFlow::Break("stop"));
    assert_eq!((sim.step_index(), sim.recorder().rows()), (5, 5));
    // It can go on from there to the same end as an uninterrupted run.
    sim.run().unwrap();
    let whole = sc.run().unwrap();
    let r = sim.into_result();
    assert_eq!(r.rows, whole.rows);
    assert_eq!(r.series.q, whole.series.q);
}

/// The code of a source file without its comments (line comments and doc comments).
fn code(path: &str) -> String {
    let text = std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join(path))
        .unwrap_or_else(|e| panic!("{path}: {e}"));
    text.lines()
        .map(|l| l.split("//").next().unwrap_or(""))
        .collect::<Vec<_>>()
        .join("\n")
}

/// Whether `code` names the simulation module or its type through a path.
fn uses_simulation(code: &str) -> Option<&'static str> {
    [
        "simulation::",
        "super::Simulation",
        "sim::Simulation",
        "crate::Simulation",
        "super::{",
    ]
    .into_iter()
    .find(|pat| match *pat {
        // A grouped import from the parent module may bring Simulation in.
        "super::{" => code
            .split("super::{")
            .skip(1)
            .any(|rest| rest.split('}').next().unwrap_or("").contains("Simulation")),
        _ => code.contains(pat),
    })
}

#[test]
fn recording_does_not_use_the_simulation() {
    for file in [
        "src/sim/recorder.rs",
        "src/sim/sink.rs",
        "src/sim/settings.rs",
    ] {
        let c = code(file);
        assert!(c.contains("use "), "{file}: no imports read");
        if let Some(pat) = uses_simulation(&c) {
            panic!("{file} uses the simulation module ({pat:?}): recording must not");
        }
    }
}

#[test]
fn the_check_sees_an_import_of_the_simulation() {
    assert!(uses_simulation("use super::simulation::Simulation;").is_some());
    assert!(uses_simulation("use super::{Sink, Simulation};").is_some());
    assert!(uses_simulation("use crate::sim::Simulation;").is_some());
    assert!(uses_simulation("use super::recorder::{Event, Recorder};").is_none());
}

//! The standalone controller (`StandaloneController::command`) gives, at each sample of a run,
//! bit for bit the input the simulation applied there: fed the recorded (t, q, q̇, i) of the
//! samples in order, its commands equal the recorded `input` series (no limits are set, so
//! nothing saturates). Bad input is a typed error.

use bracing::control::{BracingForm, FeedForward, StandaloneController};
use bracing::sim::{ControllerSpec, InitialCurrent, Scenario};
use bracing::{Actuation, Error};

/// The paper scenario, shortened, in `mode` and `form`.
fn scenario(mode: Actuation, form: BracingForm) -> Scenario {
    let mut sc = Scenario::paper();
    sc.actuation = mode;
    sc.simulation.duration = 1.0;
    // Zero initial currents: the simulation then calls the controller at the samples only.
    sc.initial.current = InitialCurrent::Zero;
    if let ControllerSpec::Bracing(b) = &mut sc.controller {
        b.form = form;
        if form == BracingForm::Priority {
            b.feedforward = FeedForward::Full;
        }
    }
    sc
}

#[test]
fn commands_equal_the_inputs_a_run_applies() {
    let cases = [
        (Actuation::Current, BracingForm::Paper),
        (Actuation::Torque, BracingForm::Priority),
        (Actuation::Voltage, BracingForm::Paper),
    ];
    for (mode, form) in cases {
        let sc = scenario(mode, form);
        let mut sim = sc.build().unwrap();
        sim.run().unwrap();
        let r = sim.into_result();
        let s = r.info.dof;
        let series = |name| r.series.series(name).unwrap();
        let (t, q, qd, i, u) = (
            series("t"),
            series("q"),
            series("qd"),
            series("current"),
            series("input"),
        );
        assert!(r.rows > 100, "{mode:?}: {} rows", r.rows);
        let mut ctrl = StandaloneController::from_scenario(&sc).unwrap();
        let voltage = mode == Actuation::Voltage;
        for k in 0..r.rows {
            let row = k * s..(k + 1) * s;
            let current = voltage.then(|| &i[row.clone()]);
            let cmd = ctrl
                .command(t[k], &q[row.clone()], &qd[row.clone()], current)
                .unwrap();
            for j in 0..s {
                assert_eq!(
                    cmd[j].to_bits(),
                    u[k * s + j].to_bits(),
                    "{mode:?} {form:?}: sample {k}, joint {j}: {} vs {}",
                    cmd[j],
                    u[k * s + j]
                );
            }
        }
        // Negative control: the same states out of order give other commands (the time
        // enters through the trajectory), so the comparison can fail.
        let mut fresh = StandaloneController::from_scenario(&sc).unwrap();
        let cmd = fresh.command(t[50], &q[..s], &qd[..s], None).unwrap();
        assert!(cmd.iter().zip(&u[..s]).any(|(a, b)| a != b));
    }
}

#[test]
fn bad_input_is_a_typed_error() {
    let sc = Scenario::paper();
    let mut ctrl = StandaloneController::from_scenario(&sc).unwrap();
    let q = sc.initial.q.clone();
    let qd = [0.0; 4];
    assert!(matches!(
        ctrl.command(0.0, &q[..3], &qd, None),
        Err(Error::DimensionMismatch {
            argument: "q",
            expected: 4,
            actual: 3
        })
    ));
    assert!(matches!(
        ctrl.command(0.0, &q, &qd, Some(&[0.0; 5])),
        Err(Error::DimensionMismatch {
            argument: "current",
            ..
        })
    ));
    let mut bad = qd;
    bad[2] = f64::NAN;
    assert!(matches!(
        ctrl.command(0.0, &q, &bad, None),
        Err(Error::NonFinite {
            argument: "qd",
            index: 2,
            ..
        })
    ));
    assert!(matches!(
        ctrl.command(f64::INFINITY, &q, &qd, None),
        Err(Error::NonFinite { argument: "t", .. })
    ));
    // Still usable after an error.
    assert_eq!(ctrl.command(0.0, &q, &qd, None).unwrap().len(), 4);
    let mut with_model = sc.clone();
    with_model.controller_model = Some(Default::default());
    assert!(matches!(
        StandaloneController::from_scenario(&with_model),
        Err(Error::InvalidParameter { .. })
    ));
}

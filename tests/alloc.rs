//! The stepping loop and the dynamics kernels do not allocate once their buffers exist.
//!
//! A counting global allocator wraps the system allocator and counts `alloc`, `alloc_zeroed`
//! and `realloc` calls per thread (the test harness's own threads allocate concurrently, so a
//! process-wide counter would be racy); everything runs in one `#[test]` besides.

mod support;

use bracing::control::{BracingForm, Controller, FeedForward, GravityCompensation, VoltageLaw};
use bracing::dynamics;
use bracing::model::PAPER_INITIAL_Q;
use bracing::sim::SampleMode;
use bracing::sim::{ControllerSpec, Scenario};
use bracing::system::{Baumgarte, Solver};
use bracing::{Actuation, BracedSystem, ContactSpec, Model, Simulation, SystemSettings};
use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use support::*;

struct Counting;

thread_local! {
    // `const` initialisation and no destructor: touching it never allocates.
    static ALLOCATIONS: Cell<usize> = const { Cell::new(0) };
}

fn bump() {
    let _ = ALLOCATIONS.try_with(|c| c.set(c.get() + 1));
}

// SAFETY: every call is forwarded unchanged to `System`; the counter has no effect on memory.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        bump();
        unsafe { System.alloc(layout) }
    }
    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        bump();
        unsafe { System.alloc_zeroed(layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        bump();
        unsafe { System.realloc(ptr, layout, new_size) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

/// Allocations made on this thread by `f`, and its result.
fn count<R>(f: impl FnOnce() -> R) -> (usize, R) {
    let before = ALLOCATIONS.with(Cell::get);
    let r = f();
    (ALLOCATIONS.with(Cell::get) - before, r)
}

fn contact_sets() -> Vec<(&'static str, Vec<ContactSpec>)> {
    // The hand held on the horizontal plane through its initial position (z = 0.6545).
    let hand_z = {
        let m = Model::paper_arm();
        let hand = m.point_id("hand").unwrap();
        dynamics::point_position(&m, &mut m.create_data(), &PAPER_INITIAL_Q, hand)
            .unwrap()
            .z
    };
    vec![
        ("p = 1", vec![elbow_on_table(0.1)]),
        (
            "p = 2",
            vec![
                elbow_on_table(0.1),
                plane_contact("hand_on_shelf", "hand", [0.0, 0.0, 1.0], hand_z, 0.2),
            ],
        ),
    ]
}

fn system(specs: &[ContactSpec], actuation: Actuation, settings: SystemSettings) -> BracedSystem {
    braced_with(Model::paper_arm(), specs, actuation, settings)
}

/// Allocations of 200 steps after 5 warm-up steps, then of running to the end (which records
/// the final sample too).
fn stepping_allocations(
    system: BracedSystem,
    controller: Box<dyn Controller>,
    sample: SampleMode,
) -> (usize, usize) {
    let init = moving_start();
    let mut sim = Simulation::new(
        system,
        controller,
        moving_settings(0.005, 1.5, sample),
        &init,
    )
    .unwrap();
    let (steps, rest) = count_steps_and_rest(&mut sim);
    assert!(sim.finished());
    assert_eq!(sim.recorder().rows(), sim.total_steps() + 1);
    (steps, rest)
}

/// Allocations of 200 steps of `sim` after 5 warm-up steps, then of running it to the end.
fn count_steps_and_rest(sim: &mut Simulation) -> (usize, usize) {
    for _ in 0..5 {
        sim.step().unwrap();
    }
    let (steps, ()) = count(|| {
        for _ in 0..200 {
            sim.step().unwrap();
        }
    });
    let (rest, ()) = count(|| sim.run().unwrap());
    (steps, rest)
}

/// Prints the allocations `(steps, rest)` of one simulation case and adds the case to
/// `failures` unless both are zero.
fn report_case(what: String, (steps, rest): (usize, usize), failures: &mut Vec<String>) {
    eprintln!("{what}: {steps} allocations in 200 steps, {rest} in the rest of the run");
    if steps != 0 || rest != 0 {
        failures.push(what);
    }
}

/// Zero torque, through a freshly allocated buffer each call.
struct Allocating;

impl Controller for Allocating {
    fn control(
        &mut self,
        _state: &bracing::control::State<'_>,
        _ctx: &mut bracing::control::ControlContext<'_>,
        u: &mut [f64],
    ) -> bracing::Result<()> {
        let zeros = std::hint::black_box(vec![0.0; u.len()]);
        u.copy_from_slice(&zeros);
        Ok(())
    }
}

#[test]
fn stepping_and_kernels_do_not_allocate() {
    // The counter works: a Vec allocates.
    let (n, v) = count(|| vec![1.0_f64; 16]);
    assert!(
        n >= 1 && v.len() == 16,
        "the counting allocator does not count"
    );

    let modes = ACTUATIONS;
    let samples = [SampleMode::ZeroOrderHold, SampleMode::Continuous];
    let variants = [
        (
            "structured",
            SystemSettings {
                friction_model: bracing::FrictionModel::Regularized,
                ..Default::default()
            },
        ),
        (
            "general LU + Baumgarte",
            SystemSettings {
                solver: Solver::General,
                baumgarte: Some(Baumgarte::default()),
                friction_model: bracing::FrictionModel::Regularized,
                ..Default::default()
            },
        ),
        // The active set: sticking rows, slip/stick events located inside the steps.
        ("coulomb active set", SystemSettings::default()),
    ];
    let mut failures = Vec::new();
    let mut cases = 0;
    for (label, specs) in contact_sets() {
        for mode in modes {
            for sample in samples {
                for (variant, settings_) in variants {
                    let law = match sample {
                        SampleMode::ZeroOrderHold => VoltageLaw::Compensated { current_gain: 1.0 },
                        SampleMode::Continuous => VoltageLaw::Predictive,
                    };
                    let controllers: Vec<(&str, Box<dyn Controller>)> = vec![
                        (
                            "gravity compensation",
                            Box::new(GravityCompensation::new(4, true, law)),
                        ),
                        ("press and wiggle", {
                            let mut c = PressAndWiggle::new(4, 20.0, 1.0);
                            c.track = Some((0.59, 0.05, 3.0));
                            Box::new(c)
                        }),
                    ];
                    for (name, controller) in controllers {
                        let sys = system(&specs, mode, settings_);
                        let counts = stepping_allocations(sys, controller, sample);
                        let what =
                            format!("{label}, {}, {sample:?}, {variant}, {name}", mode.as_str());
                        report_case(what, counts, &mut failures);
                        cases += 1;
                    }
                }
            }
        }
    }
    eprintln!("{cases} simulation cases");

    // The bracing controller of the paper scenario, every form, actuation and sampling.
    for form in FORMS {
        for mode in modes {
            for sample in samples {
                let mut sc = Scenario::paper();
                sc.actuation = mode;
                sc.simulation.sample = sample;
                sc.simulation.duration = 1.5;
                if let ControllerSpec::Bracing(b) = &mut sc.controller {
                    b.form = form;
                    b.feedforward = if form == BracingForm::InverseDynamics {
                        FeedForward::None
                    } else {
                        FeedForward::Full
                    };
                    b.null_damping = 0.5;
                }
                let counts = count_steps_and_rest(&mut sc.build().unwrap());
                let what = format!("paper scenario, {form:?}, {}, {sample:?}", mode.as_str());
                report_case(what, counts, &mut failures);
                cases += 1;
            }
        }
    }
    eprintln!("{cases} cases with the paper scenario included");

    // With noise on the torque and the measurements and a mismatched controller model.
    for sample in samples {
        let mut sc = Scenario::paper();
        sc.simulation.sample = sample;
        sc.simulation.duration = 1.5;
        sc.disturbances = bracing::sim::Disturbances {
            seed: 1,
            torque_sigma: vec![0.3; 4],
            q_sigma: vec![1e-4; 4],
            qd_sigma: vec![1e-3; 4],
        };
        sc.controller_model = Some(bracing::sim::ControllerModel {
            mass_scale: 1.1,
            ..Default::default()
        });
        let counts = count_steps_and_rest(&mut sc.build().unwrap());
        report_case(
            format!("noisy paper scenario, {sample:?}"),
            counts,
            &mut failures,
        );
    }

    // The approach–brace–release phases (a bilateral contact on the table: every phase runs,
    // the release asking its pull) in every form.
    for form in [
        BracingForm::Paper,
        BracingForm::Priority,
        BracingForm::InverseDynamics,
    ] {
        let path = concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/scenarios/approach_brace_release.toml"
        );
        let mut sc = Scenario::from_file(path).unwrap();
        sc.contacts[0].bilateral = true;
        sc.initial.q = PAPER_INITIAL_Q.to_vec();
        sc.simulation.on_pull = bracing::sim::PullPolicy::Continue;
        if let bracing::sim::ControllerSpec::Bracing(b) = &mut sc.controller {
            b.form = form;
            for ph in &mut b.phases {
                match ph {
                    bracing::control::PhaseSpec::Task { duration } => *duration = 0.5,
                    bracing::control::PhaseSpec::Approach { kp, kd, .. }
                    | bracing::control::PhaseSpec::Release { kp, kd, .. } => {
                        (*kp, *kd) = (100.0, 20.0)
                    }
                    _ => {}
                }
            }
        }
        sc.simulation.duration = 4.5;
        let counts = count_steps_and_rest(&mut sc.build().unwrap());
        report_case(
            format!("approach_brace_release phases, {form:?}"),
            counts,
            &mut failures,
        );
    }

    // The Panda bracing scenario (7 joints, orientation and posture tasks, 33 contacts) in
    // every form, when example-robot-data is installed (it prints why it skips otherwise).
    for form in [
        BracingForm::Paper,
        BracingForm::Priority,
        BracingForm::InverseDynamics,
    ] {
        let Some(mut sc) = panda::panda_scenario(form) else {
            break;
        };
        sc.simulation.duration = 1.5;
        let counts = count_steps_and_rest(&mut sc.build().unwrap());
        report_case(format!("panda_brace, {form:?}"), counts, &mut failures);
    }

    // Negative control: a controller that allocates on every call is caught.
    let (steps, _) = stepping_allocations(
        system(
            &contact_sets()[0].1,
            Actuation::Torque,
            SystemSettings::default(),
        ),
        Box::new(Allocating),
        SampleMode::ZeroOrderHold,
    );
    eprintln!("allocating controller: {steps} allocations in 200 steps");
    assert!(
        steps >= 200,
        "an allocating controller went unnoticed ({steps})"
    );

    // The kernels, once the Data / SystemData exist.
    let model = Model::paper_arm();
    let mut data = model.create_data();
    let elbow = model.point_id("elbow").unwrap();
    let (q, qd, qdd) = (
        PAPER_INITIAL_Q,
        [0.3, -0.2, 0.1, 0.4],
        [1.0, -2.0, 0.5, 0.0],
    );
    let mut kernels: Vec<(String, usize)> = Vec::new();
    let mut sink = 0.0;
    kernels.push((
        "rnea".to_string(),
        count(|| {
            for _ in 0..100 {
                sink += dynamics::rnea(&model, &mut data, &q, &qd, &qdd).unwrap()[0];
            }
        })
        .0,
    ));
    kernels.push((
        "crba".to_string(),
        count(|| {
            for _ in 0..100 {
                sink += dynamics::crba(&model, &mut data, &q).unwrap()[(0, 0)];
            }
        })
        .0,
    ));
    kernels.push((
        "point_jacobian".to_string(),
        count(|| {
            for _ in 0..100 {
                sink += dynamics::point_jacobian(&model, &mut data, &q, elbow).unwrap()[(2, 0)];
            }
        })
        .0,
    ));
    kernels.push((
        "point_drift".to_string(),
        count(|| {
            for _ in 0..100 {
                sink += dynamics::point_drift(&model, &mut data, &q, &qd, elbow)
                    .unwrap()
                    .z;
            }
        })
        .0,
    ));
    for (label, specs) in contact_sets() {
        for mode in modes {
            for (variant, settings_) in variants {
                let sys = system(&specs, mode, settings_);
                let mut sd = sys.create_data();
                let u = [0.5, -0.2, 0.1, 0.3];
                let current = [1.0, 2.0, -1.0, 0.5];
                let n = count(|| {
                    for _ in 0..100 {
                        sys.forward_dynamics(&mut sd, &q, &qd, &u, Some(&current))
                            .unwrap();
                        sink += sd.qdd()[0];
                        sys.prepare(&mut sd, &q, &qd).unwrap();
                        sys.solve(&mut sd, &u, Some(&current)).unwrap();
                        sink += sys.reaction_coefficients(&mut sd, &q, &qd).unwrap().0[0];
                        sink += sys.constrained_map(&mut sd).unwrap().0[(0, 0)];
                    }
                })
                .0;
                kernels.push((
                    format!(
                        "forward_dynamics/prepare/solve/constrained_map ({label}, {}, {variant})",
                        mode.as_str()
                    ),
                    n,
                ));
            }
        }
    }
    // The standalone controller, once built, at a few states.
    for mode in modes {
        let mut sc = Scenario::paper();
        sc.actuation = mode;
        let mut ctrl = bracing::control::StandaloneController::from_scenario(&sc).unwrap();
        let i = [0.1, -0.2, 0.3, 0.0];
        let current = (mode == Actuation::Voltage).then_some(&i[..]);
        ctrl.command(0.0, &PAPER_INITIAL_Q, &[0.0; 4], current)
            .unwrap();
        kernels.push((
            format!("StandaloneController::command ({})", mode.as_str()),
            count(|| {
                for k in 0..100 {
                    let t = k as f64 * 0.005;
                    let qd = [0.01 * k as f64, 0.0, -0.01, 0.02];
                    sink += ctrl.command(t, &PAPER_INITIAL_Q, &qd, current).unwrap()[0];
                }
            })
            .0,
        ));
    }
    assert!(sink.is_finite());
    for (name, n) in &kernels {
        eprintln!("{name}: {n} allocations in 100 calls");
        if *n != 0 {
            failures.push(name.clone());
        }
    }
    assert!(failures.is_empty(), "allocations in: {failures:#?}");
}

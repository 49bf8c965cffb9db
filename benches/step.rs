//! Criterion benchmarks of the paper scenario: the controller alone, one full RK4 step
//! (4 evaluations + one sampled controller call + recording), and the whole 20-s run.
//!
//! `cargo bench --bench step`

use bracing::Actuation;
use bracing::control::{BracingController, BracingForm, ControlContext, Controller, State};
use bracing::sim::{ControllerSpec, Scenario};
use criterion::{Criterion, criterion_group, criterion_main};
use std::hint::black_box;
use std::time::Duration;

const FORMS: [(&str, BracingForm); 3] = [
    ("paper", BracingForm::Paper),
    ("priority", BracingForm::Priority),
    ("inverse_dynamics", BracingForm::InverseDynamics),
];

fn scenario(form: BracingForm, actuation: Actuation) -> Scenario {
    let mut sc = Scenario::paper();
    sc.actuation = actuation;
    if let ControllerSpec::Bracing(b) = &mut sc.controller {
        b.form = form;
    }
    sc
}

fn controller(c: &mut Criterion) {
    for (name, form) in FORMS {
        let sc = scenario(form, Actuation::Current);
        let sys = sc.system().unwrap();
        let ControllerSpec::Bracing(spec) = &sc.controller else {
            unreachable!()
        };
        let mut ctrl = BracingController::new(&sys, spec).unwrap();
        let mut sd = sys.create_data();
        // States along a real run, so the controller sees realistic configurations.
        let result = sc.run().unwrap();
        let states: Vec<(Vec<f64>, Vec<f64>)> = (0..64)
            .map(|k| {
                let r = k * (result.rows / 64);
                (
                    result.series.q[4 * r..4 * r + 4].to_vec(),
                    result.series.qd[4 * r..4 * r + 4].to_vec(),
                )
            })
            .collect();
        let zero = [0.0; 4];
        let mut u = [0.0; 4];
        let mut k = 0;
        c.bench_function(&format!("controller/{name}"), |b| {
            b.iter(|| {
                k = (k + 1) % 64;
                let (q, qd) = &states[k];
                sys.prepare(&mut sd, q, qd).unwrap();
                let st = State {
                    t: 0.01 * k as f64,
                    q,
                    qd,
                    current: &zero,
                };
                let mut ctx = ControlContext::new(&sys, &mut sd);
                ctrl.control(&st, &mut ctx, &mut u).unwrap();
                black_box(&u);
            })
        });
    }
}

fn step(c: &mut Criterion) {
    for (name, form) in FORMS {
        for actuation in [Actuation::Current, Actuation::Voltage] {
            let sc = scenario(form, actuation);
            let label = format!("step/{name}/{}", actuation.as_str());
            c.bench_function(&label, |b| {
                b.iter_batched_ref(
                    || sc.build().unwrap(),
                    |sim| {
                        for _ in 0..100 {
                            sim.step().unwrap();
                        }
                    },
                    criterion::BatchSize::LargeInput,
                )
            });
        }
    }
}

fn whole_run(c: &mut Criterion) {
    for (name, form) in FORMS {
        let sc = scenario(form, Actuation::Current);
        c.bench_function(&format!("run_20s/{name}/current"), |b| {
            b.iter(|| black_box(sc.run().unwrap().rows))
        });
    }
}

fn config() -> Criterion {
    Criterion::default()
        .warm_up_time(Duration::from_millis(500))
        .measurement_time(Duration::from_secs(3))
        .sample_size(20)
}

criterion_group! { name = benches; config = config(); targets = controller, step, whole_run }
criterion_main!(benches);

//! Criterion benchmarks of the rigid-body dynamics on the paper's 4-joint planar arm and the
//! 7-joint spatial arm (`models/spatial7.toml`).
//!
//! Each benchmark cycles through a pool of seeded random states (so the branch predictor and
//! the caches cannot learn a single state) and reports the time of one call. Benchmark ids are
//! `ALGORITHM/ARM`, e.g. `rnea/paper_arm`, `crba/spatial7`:
//!
//! | algorithm | calls |
//! |---|---|
//! | `rnea` | [`rnea`] (τ = M q̈ + h + g) |
//! | `crba` | [`crba`] (full symmetric M) |
//! | `bias_forces` | [`bias_forces`] (h + g) |
//! | `gravity_torques` | [`gravity_torques`] (g) |
//! | `point_jacobian_drift` | [`point_jacobian`] + [`point_drift`] of the point `"hand"` |
//! | `forward_kinematics` | [`forward_kinematics`] (the position pass the others start with) |
//! | `forward_velocity` | [`forward_velocity`] (positions, velocities, velocity products) |
//!
//! Run with `cargo bench --bench dynamics` (about 50 s); `benches/pinocchio_cpp/run.sh` runs
//! the same algorithms in Pinocchio (C++) and prints both side by side.

use bracing::dynamics::{
    bias_forces, crba, forward_kinematics, forward_velocity, gravity_torques, point_drift,
    point_jacobian, rnea,
};
use bracing::{Model, PointId};
use criterion::{Criterion, criterion_group, criterion_main};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::f64::consts::PI;
use std::hint::black_box;
use std::time::Duration;

/// Number of random states cycled through by every benchmark.
const POOL: usize = 64;

/// One random state: q ∈ [−π, π], q̇ ∈ [−2, 2], q̈ ∈ [−5, 5] (the ranges of the Pinocchio
/// oracle and of the C++ benchmark).
struct State {
    q: Vec<f64>,
    qd: Vec<f64>,
    qdd: Vec<f64>,
}

fn pool(dof: usize, seed: u64) -> Vec<State> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut draw = |r: f64| -> Vec<f64> { (0..dof).map(|_| rng.random_range(-r..r)).collect() };
    (0..POOL)
        .map(|_| State {
            q: draw(PI),
            qd: draw(2.0),
            qdd: draw(5.0),
        })
        .collect()
}

/// The arms benchmarked: (name used in benchmark ids, model, seed of its state pool).
fn arms() -> Vec<(&'static str, Model, u64)> {
    let root = env!("CARGO_MANIFEST_DIR");
    let spatial7 = Model::from_file(format!("{root}/models/spatial7.toml"))
        .expect("models/spatial7.toml loads");
    let mut arms = vec![
        ("paper_arm", Model::paper_arm(), 1),
        ("spatial7", spatial7, 2),
    ];
    // The Franka Panda, when benches/pinocchio_cpp/run.sh exports it from example-robot-data.
    if let Some(path) = std::env::var_os("BRACING_PANDA_MODEL") {
        let panda = Model::from_file(&path).expect("BRACING_PANDA_MODEL loads");
        arms.push(("panda", panda, 3));
    }
    arms
}

/// Runs `f` on the states of the pool in turn, one state per iteration.
fn cycle(c: &mut Criterion, group: &str, arm: &str, states: &[State], mut f: impl FnMut(&State)) {
    let mut g = c.benchmark_group(group);
    g.warm_up_time(Duration::from_millis(500))
        .measurement_time(Duration::from_secs(2));
    g.bench_function(arm, |b| {
        let mut k = 0;
        b.iter(|| {
            f(black_box(&states[k]));
            k += 1;
            if k == states.len() {
                k = 0;
            }
        });
    });
    g.finish();
}

fn dynamics(c: &mut Criterion) {
    for (arm, model, seed) in arms() {
        let states = pool(model.dof(), seed);
        let hand: PointId = model
            .point_id("hand")
            .expect("the arm has a point \"hand\"");
        let mut data = model.create_data();
        let m = &model;

        cycle(c, "rnea", arm, &states, |s| {
            black_box(rnea(m, &mut data, &s.q, &s.qd, &s.qdd).unwrap());
        });
        cycle(c, "crba", arm, &states, |s| {
            black_box(crba(m, &mut data, &s.q).unwrap());
        });
        cycle(c, "bias_forces", arm, &states, |s| {
            black_box(bias_forces(m, &mut data, &s.q, &s.qd).unwrap());
        });
        cycle(c, "gravity_torques", arm, &states, |s| {
            black_box(gravity_torques(m, &mut data, &s.q).unwrap());
        });
        cycle(c, "point_jacobian_drift", arm, &states, |s| {
            black_box(point_jacobian(m, &mut data, &s.q, hand).unwrap());
            black_box(point_drift(m, &mut data, &s.q, &s.qd, hand).unwrap());
        });
        // Building blocks, to see where the time of the algorithms above goes.
        cycle(c, "forward_kinematics", arm, &states, |s| {
            forward_kinematics(m, &mut data, &s.q).unwrap();
            black_box(&mut data);
        });
        cycle(c, "forward_velocity", arm, &states, |s| {
            forward_velocity(m, &mut data, &s.q, &s.qd).unwrap();
            black_box(&mut data);
        });
    }
}

criterion_group!(benches, dynamics);
criterion_main!(benches);

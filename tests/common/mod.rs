//! Seeded generators and small helpers shared by the integration tests.
#![allow(dead_code)]

use bracing::Model;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::f64::consts::PI;

/// A reproducible random-number generator.
pub fn rng(seed: u64) -> ChaCha8Rng {
    ChaCha8Rng::seed_from_u64(seed)
}

/// A random state `(q, q̇, q̈)`: q in [−π, π], q̇ in [−2, 2], q̈ in [−5, 5] (uniform, per entry).
pub fn random_state(model: &Model, rng: &mut ChaCha8Rng) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
    let n = model.dof();
    let q = (0..n).map(|_| rng.random_range(-PI..=PI)).collect();
    let qd = (0..n).map(|_| rng.random_range(-2.0..=2.0)).collect();
    let qdd = (0..n).map(|_| rng.random_range(-5.0..=5.0)).collect();
    (q, qd, qdd)
}

/// Path of a file of this package.
pub fn package_path(relative: &str) -> String {
    format!("{}/{relative}", env!("CARGO_MANIFEST_DIR"))
}

/// The 7-joint spatial test arm, `models/spatial7.toml`.
pub fn spatial7() -> Model {
    Model::from_file(concat!(env!("CARGO_MANIFEST_DIR"), "/models/spatial7.toml"))
        .expect("models/spatial7.toml is valid")
}

/// The branching test tree, `tests/models/tree.toml`.
pub fn tree() -> Model {
    Model::from_file(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/tests/models/tree.toml"
    ))
    .expect("tests/models/tree.toml is valid")
}

/// The three test models with their names: the paper arm, spatial7 and tree.
pub fn all_models() -> Vec<(&'static str, Model)> {
    vec![
        ("paper_arm", Model::paper_arm()),
        ("spatial7", spatial7()),
        ("tree", tree()),
    ]
}

/// `|a − b| ≤ tol · max(1, |b|)`: absolute for small values, relative for large ones.
/// Returns the scaled error so callers can report the worst one.
#[track_caller]
pub fn assert_close(a: f64, b: f64, tol: f64, what: &str) -> f64 {
    let err = scaled_error(a, b);
    assert!(
        err <= tol,
        "{what}: {a:.17e} vs {b:.17e} (scaled error {err:.3e} > {tol:e})"
    );
    err
}

/// `|a − b| / max(1, |b|)`, infinite if either is not finite.
pub fn scaled_error(a: f64, b: f64) -> f64 {
    if !a.is_finite() || !b.is_finite() {
        return f64::INFINITY;
    }
    (a - b).abs() / b.abs().max(1.0)
}

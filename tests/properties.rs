//! Property tests (proptest, fixed seed): random valid models obey the dynamics identities, and
//! random invalid edits of valid files give an error, never a panic.
//!
//! Valid models: chains and trees of 1–12 joints, revolute or prismatic about random axes, random
//! placements, masses and inertias `R diag(s_y+s_z, s_x+s_z, s_x+s_y) Rᵀ` from non-negative
//! second moments `s` (so symmetric positive semi-definite and satisfying the triangle
//! inequality by construction). Identities, each between two independent computations:
//!
//! - `M e_i = rnea(q, 0, e_i) − g(q)` (CRBA against RNEA columns);
//! - `rnea(q, q̇, q̈) = M q̈ + rnea(q, q̇, 0)` (CRBA against RNEA);
//! - `Ṁ − 2C` skew, with `Ṁ` by finite differences of CRBA along q̇ and `C` from RNEA by
//!   polarization of the quadratic `c(v) = rnea(q, v, 0) − g(q)`:
//!   `C e_j = (c(q̇ + e_j) − c(q̇ − e_j)) / 4` (the Christoffel form of C);
//! - power balance `dE/dt = q̇ᵀ τ` along `q(t) = q + t q̇ + t²/2 q̈` with `τ = rnea(q, q̇, q̈)`,
//!   `E = ½ q̇ᵀ M q̇ − Σ m_i g·c_i` from CRBA and the link poses (with joint damping D the
//!   applied torque is `τ + D q̇` and this is `dE/dt = q̇ᵀ(τ_applied − D q̇)`).
//!
//! Invalid files: the repository's models and the paper scenario, in TOML and JSON, with one
//! mutation — a key deleted, a value's type changed, a number replaced by a huge, negative or
//! NaN string, the text truncated, a key duplicated — go through the fuzz entries
//! ([`bracing::fuzz`]: load, render and reload, build, a few steps). Mutations that make any
//! document invalid (a number turned into a string or a table, a duplicated key) must give
//! `Err`; the others (a deleted optional key, a cut at a line end, a negative offset may stay
//! valid) must give `Ok` or `Err`, never a panic.

mod support;

use bracing::model::{Inertia, Inertial, Joint, Link, ModelSpec, Point};
use bracing::{Model, dynamics};
use nalgebra::{DMatrix, DVector, Rotation3};
use proptest::prelude::*;
use proptest::test_runner::{Config, RngSeed};
use serde_json::Value;
use support::Energy;

/// Random models per identity.
const MODEL_CASES: u32 = 200;
/// Random edits per file and format.
const MUTATION_CASES: u32 = 150;
/// The most joints of a random model.
const MAX_JOINTS: usize = 12;

fn config(cases: u32) -> Config {
    Config {
        cases,
        rng_seed: RngSeed::Fixed(0x5eed_b4ac),
        failure_persistence: None,
        ..Config::default()
    }
}

/// The random numbers of one link.
#[derive(Clone, Debug)]
struct LinkDraw {
    /// In [0, 1): picks the parent among the base and the previous links (trees only).
    parent: f64,
    prismatic: bool,
    axis: [f64; 3],
    xyz: [f64; 3],
    rpy: [f64; 3],
    mass: f64,
    com: [f64; 3],
    /// Second moments of the mass distribution about the COM (kg·m²), principal axes.
    moments: [f64; 3],
    /// Orientation of the principal axes.
    principal_rpy: [f64; 3],
    damping: f64,
}

fn vec3(lo: f64, hi: f64) -> impl Strategy<Value = [f64; 3]> {
    [lo..hi, lo..hi, lo..hi]
}

fn link_draw() -> impl Strategy<Value = LinkDraw> {
    (
        0.0..1.0,
        any::<bool>(),
        vec3(-1.0, 1.0).prop_filter("axis not near zero", |a| {
            a.iter().map(|x| x * x).sum::<f64>() > 0.01
        }),
        vec3(-0.5, 0.5),
        vec3(-3.2, 3.2),
        0.05..10.0,
        vec3(-0.3, 0.3),
        vec3(0.0, 0.05),
        vec3(-3.2, 3.2),
        0.0..3.0,
    )
        .prop_map(
            |(parent, prismatic, axis, xyz, rpy, mass, com, moments, principal_rpy, damping)| {
                LinkDraw {
                    parent,
                    prismatic,
                    axis,
                    xyz,
                    rpy,
                    mass,
                    com,
                    moments,
                    principal_rpy,
                    damping,
                }
            },
        )
}

/// A random valid model (chain or tree), with a point at every link's centre of mass.
fn model_strategy() -> impl Strategy<Value = Model> {
    (
        prop::collection::vec(link_draw(), 1..=MAX_JOINTS),
        any::<bool>(),
    )
        .prop_map(|(draws, tree)| {
            let mut spec = ModelSpec {
                name: "random".into(),
                gravity: [0.3, -0.2, -9.81],
                links: Vec::new(),
                points: Vec::new(),
                collisions: Vec::new(),
            };
            for (i, d) in draws.iter().enumerate() {
                let parent = if tree {
                    let k = (d.parent * (i + 1) as f64) as usize;
                    Some(if k == 0 {
                        "base".to_string()
                    } else {
                        format!("l{}", k - 1)
                    })
                } else {
                    None
                };
                let [sx, sy, sz] = d.moments;
                let [r, p, y] = d.principal_rpy;
                let rot = Rotation3::from_euler_angles(r, p, y);
                let i_c = rot.matrix()
                    * nalgebra::Matrix3::from_diagonal(&nalgebra::Vector3::new(
                        sy + sz,
                        sx + sz,
                        sx + sy,
                    ))
                    * rot.matrix().transpose();
                let mut joint = if d.prismatic {
                    Joint::prismatic(d.axis, d.xyz)
                } else {
                    Joint::revolute(d.axis, d.xyz)
                };
                joint.origin.rpy = d.rpy;
                joint.damping = d.damping;
                spec.links.push(Link {
                    name: format!("l{i}"),
                    parent,
                    joint,
                    inertial: Inertial {
                        mass: d.mass,
                        com: d.com,
                        inertia: Inertia::from_matrix(&i_c),
                    },
                });
                spec.points.push(Point {
                    name: format!("c{i}"),
                    link: format!("l{i}"),
                    position: d.com,
                });
            }
            Model::new(spec).expect("a generated model is valid")
        })
}

/// A model with a joint state (q, q̇, q̈ in [−1, 1]).
fn model_and_state() -> impl Strategy<Value = (Model, Vec<f64>, Vec<f64>, Vec<f64>)> {
    model_strategy().prop_flat_map(|m| {
        let n = m.dof();
        let v = move || prop::collection::vec(-1.0..1.0f64, n);
        (Just(m), v(), v(), v())
    })
}

/// `max |a − b| / (1 + max |b|)` over the entries.
fn scaled(a: &DMatrix<f64>, b: &DMatrix<f64>) -> f64 {
    (a - b).amax() / (1.0 + b.amax())
}

/// Five-point central difference of `f` at 0 with step `h`.
fn derivative<T>(h: f64, mut f: impl FnMut(f64) -> T) -> T
where
    T: std::ops::Sub<Output = T> + std::ops::Mul<f64, Output = T> + std::ops::Add<Output = T>,
{
    let (a, b, c, d) = (f(-2.0 * h), f(-h), f(h), f(2.0 * h));
    (a - d + (c - b) * 8.0) * (1.0 / (12.0 * h))
}

/// `q + t v`.
fn along(q: &[f64], v: &[f64], t: f64) -> Vec<f64> {
    q.iter().zip(v).map(|(a, b)| a + t * b).collect()
}

proptest! {
    #![proptest_config(config(MODEL_CASES))]

    #[test]
    fn mass_matrix_columns_are_rnea_of_unit_accelerations((model, q, _qd, _qdd) in model_and_state()) {
        let n = model.dof();
        let mut data = model.create_data();
        let m = dynamics::crba(&model, &mut data, &q).unwrap().clone();
        let g = dynamics::gravity_torques(&model, &mut data, &q).unwrap().clone();
        let zero = vec![0.0; n];
        let mut from_rnea = DMatrix::zeros(n, n);
        for i in 0..n {
            let mut e = zero.clone();
            e[i] = 1.0;
            let col = dynamics::rnea(&model, &mut data, &q, &zero, &e).unwrap() - &g;
            from_rnea.set_column(i, &col);
        }
        let err = scaled(&m, &from_rnea);
        prop_assert!(err < 1e-12, "M vs RNEA columns: {err:e} ({n} joints)");
        prop_assert!((&m - m.transpose()).amax() <= 1e-12 * (1.0 + m.amax()), "M symmetric");
        prop_assert!(m.clone().cholesky().is_some(), "M positive definite");
    }

    #[test]
    fn rnea_is_mass_matrix_times_qdd_plus_bias((model, q, qd, qdd) in model_and_state()) {
        let mut data = model.create_data();
        let m = dynamics::crba(&model, &mut data, &q).unwrap().clone();
        let h = dynamics::rnea(&model, &mut data, &q, &qd, &vec![0.0; model.dof()]).unwrap().clone();
        let tau = dynamics::rnea(&model, &mut data, &q, &qd, &qdd).unwrap().clone();
        let expect = m * DVector::from_column_slice(&qdd) + h;
        let err = (&tau - &expect).amax() / (1.0 + expect.amax());
        prop_assert!(err < 1e-12, "RNEA vs M q̈ + h: {err:e}");
    }

    #[test]
    fn mdot_minus_two_c_is_skew((model, q, qd, _qdd) in model_and_state()) {
        let n = model.dof();
        let mut data = model.create_data();
        let mdot = derivative(1e-4, |t| {
            dynamics::crba(&model, &mut data, &along(&q, &qd, t)).unwrap().clone()
        });
        let g = dynamics::gravity_torques(&model, &mut data, &q).unwrap().clone();
        let zero = vec![0.0; n];
        let mut c_of = |v: &[f64]| dynamics::rnea(&model, &mut data, &q, v, &zero).unwrap() - &g;
        let mut c = DMatrix::zeros(n, n);
        for j in 0..n {
            let mut plus = qd.clone();
            let mut minus = qd.clone();
            plus[j] += 1.0;
            minus[j] -= 1.0;
            let col = (c_of(&plus) - c_of(&minus)) * 0.25;
            c.set_column(j, &col);
        }
        let nmat = &mdot - 2.0 * &c;
        let asym = (&nmat + nmat.transpose()).amax() / (1.0 + mdot.amax() + c.amax());
        prop_assert!(asym < 1e-6, "Ṁ − 2C not skew: {asym:e} ({n} joints)");
    }

    #[test]
    fn power_balance((model, q, qd, qdd) in model_and_state()) {
        let mut energy = Energy::new(&model, &vec![0.0; model.dof()]);
        let de = derivative(1e-3, |t| {
            let qt: Vec<f64> = q.iter().zip(&qd).zip(&qdd)
                .map(|((a, v), w)| a + t * v + 0.5 * t * t * w).collect();
            let qdt = along(&qd, &qdd, t);
            energy.total(&qt, &qdt)
        });
        let mut data = model.create_data();
        let tau = dynamics::rnea(&model, &mut data, &q, &qd, &qdd).unwrap().clone();
        let power = tau.dot(&DVector::from_column_slice(&qd));
        let err = (de - power).abs() / (1.0 + power.abs() + tau.amax());
        prop_assert!(err < 1e-6, "dE/dt = {de} vs q̇ᵀτ = {power}: {err:e}");
    }
}

// --- Invalid edits of valid files ------------------------------------------------------------

/// A repository file.
fn repo_file(path: &str) -> String {
    std::fs::read_to_string(format!("{}/{path}", env!("CARGO_MANIFEST_DIR"))).unwrap()
}

/// The valid documents (as JSON values) with their loader kind: the models and the paper
/// scenario, plus the paper scenario with its model inline.
fn documents() -> Vec<(&'static str, Value)> {
    let toml_value = |text: &str| -> Value {
        serde_json::to_value(toml::from_str::<toml::Value>(text).unwrap()).unwrap()
    };
    let paper_arm = toml_value(&repo_file("models/paper_arm.toml"));
    let mut inline = toml_value(&repo_file("scenarios/paper.toml"));
    inline["model"] = paper_arm.clone();
    vec![
        ("model", paper_arm),
        ("model", toml_value(&repo_file("models/spatial7.toml"))),
        ("model", toml_value(&repo_file("tests/models/tree.toml"))),
        ("scenario", toml_value(&repo_file("scenarios/paper.toml"))),
        ("scenario", inline),
    ]
}

/// A mutation of a document tree, addressing the leaf or key by its rank in a walk.
#[derive(Clone, Debug)]
enum Mutation {
    /// Deletes the k-th key of any table.
    DeleteKey(usize),
    /// The k-th number becomes a string.
    NumberToString(usize, &'static str),
    /// The k-th number becomes a table.
    NumberToTable(usize),
    /// The k-th number becomes this (huge, negative or tiny) number.
    NumberTo(usize, f64),
    /// The k-th array or table becomes a boolean.
    ContainerToBool(usize),
    /// The text is cut at this fraction of its length.
    Truncate(f64),
    /// The k-th key of the text appears twice in its table.
    Duplicate(usize),
}

impl Mutation {
    /// Whether every document with this mutation is invalid.
    fn always_invalid(&self) -> bool {
        matches!(
            self,
            Mutation::NumberToString(..) | Mutation::NumberToTable(_) | Mutation::Duplicate(_)
        )
    }
}

fn mutation() -> impl Strategy<Value = Mutation> {
    let k = 0..400usize;
    prop_oneof![
        k.clone().prop_map(Mutation::DeleteKey),
        (
            k.clone(),
            prop::sample::select(vec![
                "nan", "NaN", "inf", "-inf", "1e999", "1e308", "-1", "x"
            ])
        )
            .prop_map(|(k, s)| Mutation::NumberToString(k, s)),
        k.clone().prop_map(Mutation::NumberToTable),
        (
            k.clone(),
            prop::sample::select(vec![1e308, -1e308, 1e200, -1.0, -1e-300, 1e-320, 0.0, 5e15])
        )
            .prop_map(|(k, x)| Mutation::NumberTo(k, x)),
        k.clone().prop_map(Mutation::ContainerToBool),
        (0.0..1.0f64).prop_map(Mutation::Truncate),
        k.prop_map(Mutation::Duplicate),
    ]
}

/// Visits the values of `v` depth-first; `f` may replace a value and returns whether it did.
fn visit(v: &mut Value, f: &mut dyn FnMut(&mut Value) -> bool) -> bool {
    if f(v) {
        return true;
    }
    match v {
        Value::Array(items) => items.iter_mut().any(|x| visit(x, f)),
        Value::Object(map) => map.values_mut().any(|x| visit(x, f)),
        _ => false,
    }
}

/// Applies a tree mutation; `None` when the document has no k-th target.
fn mutate_tree(doc: &Value, m: &Mutation) -> Option<Value> {
    let mut doc = doc.clone();
    let mut seen = 0usize;
    let mut hit = |k: usize| {
        let now = seen == k;
        seen += 1;
        now
    };
    let done = match *m {
        Mutation::DeleteKey(k) => visit(&mut doc, &mut |v| match v {
            Value::Object(map) => {
                let keys: Vec<String> = map.keys().cloned().collect();
                for key in keys {
                    if hit(k) {
                        map.remove(&key);
                        return true;
                    }
                }
                false
            }
            _ => false,
        }),
        Mutation::NumberToString(k, s) => visit(&mut doc, &mut |v| {
            v.is_number() && hit(k) && {
                *v = Value::String(s.into());
                true
            }
        }),
        Mutation::NumberToTable(k) => visit(&mut doc, &mut |v| {
            v.is_number() && hit(k) && {
                *v = serde_json::json!({ "a": 1 });
                true
            }
        }),
        Mutation::NumberTo(k, x) => visit(&mut doc, &mut |v| {
            v.is_number() && hit(k) && {
                *v = serde_json::json!(x);
                true
            }
        }),
        Mutation::ContainerToBool(k) => visit(&mut doc, &mut |v| {
            (v.is_array() || v.is_object()) && hit(k) && {
                *v = Value::Bool(true);
                true
            }
        }),
        Mutation::Truncate(_) | Mutation::Duplicate(_) => true,
    };
    done.then_some(doc)
}

/// The document as text in `format` with the mutation applied (`None`: no such target).
fn mutated_text(doc: &Value, m: &Mutation, toml: bool) -> Option<String> {
    let tree = mutate_tree(doc, m)?;
    let mut text = if toml {
        toml::to_string(&tree).ok()?
    } else {
        serde_json::to_string_pretty(&tree).unwrap()
    };
    match *m {
        Mutation::Truncate(f) => {
            let mut cut = (f * text.len() as f64) as usize;
            while !text.is_char_boundary(cut) {
                cut -= 1;
            }
            text.truncate(cut);
        }
        Mutation::Duplicate(k) => {
            // A line `key = value` (TOML) or `"key": value,` (JSON) repeated in place.
            let lines: Vec<&str> = text.lines().collect();
            let keyed: Vec<usize> = (0..lines.len())
                .filter(|&i| {
                    let l = lines[i].trim();
                    if toml {
                        !l.starts_with('[') && l.contains(" = ")
                    } else {
                        l.starts_with('"') && l.ends_with(',') && l.contains("\": ")
                    }
                })
                .collect();
            let &i = keyed.get(k % keyed.len().max(1))?;
            let mut out: Vec<&str> = lines[..=i].to_vec();
            out.push(lines[i]);
            out.extend_from_slice(&lines[i + 1..]);
            text = out.join("\n");
        }
        _ => {}
    }
    Some(text)
}

proptest! {
    #![proptest_config(config(MUTATION_CASES))]

    #[test]
    fn invalid_edits_give_an_error_never_a_panic(m in mutation(), which in 0..5usize, toml in any::<bool>()) {
        let docs = documents();
        let (kind, doc) = &docs[which];
        let Some(text) = mutated_text(doc, &m, toml) else { return Ok(()) };
        let entry = match (*kind, toml) {
            ("model", true) => bracing::fuzz::model_toml,
            ("model", false) => bracing::fuzz::model_json,
            (_, true) => bracing::fuzz::scenario_toml,
            (_, false) => bracing::fuzz::scenario_json,
        };
        let result = entry(text.as_bytes());
        if m.always_invalid() {
            prop_assert!(result.is_err(), "{kind} with {m:?} loads:\n{text}");
        }
        if let Err(e) = &result {
            prop_assert!(!e.to_string().is_empty());
        }
    }
}

#[test]
fn unmutated_documents_load() {
    for (kind, doc) in documents() {
        for toml in [true, false] {
            let text = mutated_text(&doc, &Mutation::Truncate(1.0), toml).unwrap();
            let r = match (kind, toml) {
                ("model", true) => bracing::fuzz::model_toml(text.as_bytes()),
                ("model", false) => bracing::fuzz::model_json(text.as_bytes()),
                (_, true) => bracing::fuzz::scenario_toml(text.as_bytes()),
                (_, false) => bracing::fuzz::scenario_json(text.as_bytes()),
            };
            assert!(r.is_ok(), "{kind} (toml: {toml}): {r:?}");
        }
    }
}

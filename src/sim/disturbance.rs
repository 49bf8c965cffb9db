//! Disturbances and imperfect knowledge, as scenario data.
//!
//! - **Joint-torque noise** w (N·m or N, length s): white, drawn at each sample and held over
//!   the step (zero-order hold), `w_j = σ_j ξ`, ξ ~ N(0, 1). Only the plant knows it: the
//!   dynamics see `τ + w` (and so `f_n = a − bᵀ(τ + w)`), the controller does not.
//! - **Measurement noise** on q (rad or m) and q̇ (rad/s or m/s): the controller sees
//!   `q + σ_q ξ`, `q̇ + σ_q̇ ξ`, drawn at each controller call.
//! - A **controller model** ([`ControllerModel`]): the model (a source, or the plant's with
//!   masses, lengths, friction and motor constants scaled) that the controller computes with;
//!   its `a`, `bᵀ`, M̃, n, g and Jacobians come from that model at the measured state.
//!
//! The stream is ChaCha8 (`rand_chacha`, a documented, portable stream) seeded with
//! [`Disturbances::seed`]; the normal variates are Box–Muller over two 53-bit uniforms, written
//! here, so the same seed gives the same bits on every platform and version. Draw order per
//! sample: the measurement noise (q, then q̇, joint by joint) at the controller call, then the
//! torque noise (joint by joint). Joints with σ = 0 draw nothing.

use crate::contact::{Contact, ContactSpec};
use crate::control::{ControlContext, Controller, State};
use crate::error::{Error, Result};
use crate::model::{Model, ModelSpec, Shape};
use crate::system::{BracedSystem, SystemData};
use rand_chacha::ChaCha8Rng;
use rand_chacha::rand_core::{Rng, SeedableRng};
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

use super::scenario::ModelSource;

/// Seeded noise on the plant's torque and on the controller's measurements.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(default, deny_unknown_fields)]
pub struct Disturbances {
    /// Seed of the noise stream.
    pub seed: u64,
    /// σ of the joint-torque noise per joint (N·m or N, length s; empty: none), ≥ 0.
    pub torque_sigma: Vec<f64>,
    /// σ of the position measurement noise per joint (rad or m, length s; empty: none), ≥ 0.
    pub q_sigma: Vec<f64>,
    /// σ of the velocity measurement noise per joint (rad/s or m/s, length s; empty: none),
    /// ≥ 0.
    pub qd_sigma: Vec<f64>,
}

impl Disturbances {
    /// No noise at all.
    pub fn is_none(&self) -> bool {
        [&self.torque_sigma, &self.q_sigma, &self.qd_sigma]
            .iter()
            .all(|v| v.iter().all(|&x| x == 0.0))
    }

    /// Checks the lengths (0 or s) and that every σ is finite and ≥ 0.
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] naming the field and joint.
    pub fn check(&self, s: usize) -> Result<()> {
        for (name, v) in [
            ("disturbances.torque_sigma", &self.torque_sigma),
            ("disturbances.q_sigma", &self.q_sigma),
            ("disturbances.qd_sigma", &self.qd_sigma),
        ] {
            if !v.is_empty() && v.len() != s {
                return Err(Error::invalid_parameter(
                    name,
                    format!("needs one σ per joint ({s}) or none, got {}", v.len()),
                ));
            }
            if let Some((j, x)) = v
                .iter()
                .enumerate()
                .find(|(_, x)| !(x.is_finite() && **x >= 0.0))
            {
                return Err(Error::invalid_parameter(
                    name,
                    format!("σ must be finite and non-negative, got {x} at joint {j}"),
                ));
            }
        }
        Ok(())
    }
}

/// The model the controller computes with, in place of the plant's.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(default, deny_unknown_fields)]
pub struct ControllerModel {
    /// The controller's model (a built-in name, a file or an inline model); the plant's when
    /// omitted. Must have the plant's joints and named points.
    pub model: Option<ModelSource>,
    /// Factor on every link mass and inertia (1: exact).
    pub mass_scale: f64,
    /// Factor on every length: joint origins, centres of mass, named points (inertias scale
    /// by its square). 1: exact.
    pub length_scale: f64,
    /// Factor on the contacts' friction coefficients K and the joints' viscous damping.
    pub friction_scale: f64,
    /// Factor on the motors' torque constants.
    pub motor_constant_scale: f64,
}

impl Default for ControllerModel {
    fn default() -> Self {
        ControllerModel {
            model: None,
            mass_scale: 1.0,
            length_scale: 1.0,
            friction_scale: 1.0,
            motor_constant_scale: 1.0,
        }
    }
}

impl ControllerModel {
    /// Checks the factors: each finite and > 0 (friction ≥ 0).
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] naming the factor.
    pub fn check(&self) -> Result<()> {
        for (name, v, zero_ok) in [
            ("controller_model.mass_scale", self.mass_scale, false),
            ("controller_model.length_scale", self.length_scale, false),
            ("controller_model.friction_scale", self.friction_scale, true),
            (
                "controller_model.motor_constant_scale",
                self.motor_constant_scale,
                false,
            ),
        ] {
            if !(v.is_finite() && (v > 0.0 || (zero_ok && v == 0.0))) {
                return Err(Error::invalid_parameter(
                    name,
                    format!("must be a finite, positive factor, got {v}"),
                ));
            }
        }
        Ok(())
    }

    /// The scaled model spec.
    pub fn scale(&self, spec: &ModelSpec) -> ModelSpec {
        let mut spec = spec.clone();
        let (m, l) = (self.mass_scale, self.length_scale);
        for link in &mut spec.links {
            let j = &mut link.joint;
            j.origin.xyz.iter_mut().for_each(|x| *x *= l);
            j.damping *= self.friction_scale;
            j.friction *= self.friction_scale;
            if let Some(motor) = &mut j.motor {
                motor.torque_constant *= self.motor_constant_scale;
            }
            let i = &mut link.inertial;
            i.mass *= m;
            i.com.iter_mut().for_each(|x| *x *= l);
            let k = m * l * l;
            let t = &mut i.inertia;
            for v in [
                &mut t.ixx, &mut t.iyy, &mut t.izz, &mut t.ixy, &mut t.ixz, &mut t.iyz,
            ] {
                *v *= k;
            }
        }
        for p in &mut spec.points {
            p.position.iter_mut().for_each(|x| *x *= l);
        }
        for c in &mut spec.collisions {
            match &mut c.shape {
                Shape::Sphere { center, radius } => {
                    center.iter_mut().for_each(|x| *x *= l);
                    *radius *= l;
                }
                Shape::Capsule { a, b, radius } => {
                    a.iter_mut().chain(b.iter_mut()).for_each(|x| *x *= l);
                    *radius *= l;
                }
            }
        }
        spec
    }
}

/// A standard normal variate (Box–Muller on two 53-bit uniforms in (0, 1]).
fn standard_normal(rng: &mut ChaCha8Rng) -> f64 {
    let unit =
        |r: &mut ChaCha8Rng| ((r.next_u64() >> 11) as f64 + 1.0) * (1.0 / (1u64 << 53) as f64);
    let (u1, u2) = (unit(rng), unit(rng));
    (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
}

/// Fills `out` with `σ_j ξ_j` (zero, without a draw, where σ_j = 0).
fn draw(rng: &mut ChaCha8Rng, sigma: &[f64], out: &mut [f64]) {
    for (o, &s) in out.iter_mut().zip(sigma) {
        *o = if s > 0.0 {
            s * standard_normal(rng)
        } else {
            0.0
        };
    }
}

/// What the controller sees, when it is not the plant's exact state and model: its own
/// system and data, and the noise stream. Allocation-free after construction.
pub(crate) struct Perturbation {
    rng: ChaCha8Rng,
    torque_sigma: Vec<f64>,
    q_sigma: Vec<f64>,
    qd_sigma: Vec<f64>,
    /// The torque noise of the current step (held).
    w: Vec<f64>,
    noise: Vec<f64>,
    q: Vec<f64>,
    qd: Vec<f64>,
    /// The controller's system (the plant's own or a mismatched one) and its data.
    system: BracedSystem,
    sd: SystemData,
}

impl Perturbation {
    /// `None` when the controller sees the plant exactly and nothing disturbs it.
    ///
    /// # Errors
    /// Bad σ or factors; a controller model that does not fit the plant.
    pub(crate) fn new(
        plant: &BracedSystem,
        disturbances: &Disturbances,
        controller_model: Option<&ControllerModel>,
        contacts: &[ContactSpec],
        obstacles: &[crate::contact::ObstacleSpec],
        base: Option<&std::path::Path>,
    ) -> Result<Option<Perturbation>> {
        let s = plant.dof();
        disturbances.check(s)?;
        if disturbances.is_none() && controller_model.is_none() {
            return Ok(None);
        }
        let system = match controller_model {
            None => plant.clone(),
            Some(cm) => {
                cm.check()?;
                let spec = match &cm.model {
                    Some(src) => src.load(base)?.spec().clone(),
                    None => plant.model().spec().clone(),
                };
                let model = Model::new(cm.scale(&spec))?;
                let names = |m: &Model| {
                    m.spec()
                        .points
                        .iter()
                        .map(|p| p.name.clone())
                        .collect::<Vec<_>>()
                };
                if model.dof() != s || names(&model) != names(plant.model()) {
                    return Err(Error::invalid_parameter(
                        "controller_model.model",
                        format!(
                            "must have the plant's {s} joints and named points {:?}",
                            names(plant.model())
                        ),
                    ));
                }
                let mut contacts = contacts
                    .iter()
                    .map(|c| {
                        let mut spec = c.clone();
                        spec.friction *= cm.friction_scale;
                        spec.static_friction = spec.static_friction.map(|m| m * cm.friction_scale);
                        Contact::new(&model, &spec)
                    })
                    .collect::<Result<Vec<_>>>()?;
                let obstacles: Vec<_> = obstacles
                    .iter()
                    .map(|o| crate::contact::ObstacleSpec {
                        friction: o.friction * cm.friction_scale,
                        static_friction: o.static_friction.map(|m| m * cm.friction_scale),
                        ..o.clone()
                    })
                    .collect();
                let candidates = crate::contact::candidate_contacts(&model, &obstacles, &contacts)?;
                contacts.extend(candidates);
                BracedSystem::with_settings(model, contacts, plant.actuation(), *plant.settings())?
            }
        };
        let sigma = |v: &Vec<f64>| {
            if v.is_empty() {
                vec![0.0; s]
            } else {
                v.clone()
            }
        };
        Ok(Some(Perturbation {
            rng: ChaCha8Rng::seed_from_u64(disturbances.seed),
            torque_sigma: sigma(&disturbances.torque_sigma),
            q_sigma: sigma(&disturbances.q_sigma),
            qd_sigma: sigma(&disturbances.qd_sigma),
            w: vec![0.0; s],
            noise: vec![0.0; s],
            q: vec![0.0; s],
            qd: vec![0.0; s],
            sd: system.create_data(),
            system,
        }))
    }

    /// The torque noise held over the current step.
    pub(crate) fn torque_noise(&self) -> &[f64] {
        &self.w
    }

    /// Draws the next step's torque noise.
    pub(crate) fn draw_torque(&mut self) {
        draw(&mut self.rng, &self.torque_sigma, &mut self.w);
    }

    /// Calls `f` with the state and context the controller sees: the measured `(q, q̇)` and
    /// its own system prepared there.
    pub(crate) fn with_view<T>(
        &mut self,
        state: &State<'_>,
        f: impl FnOnce(&State<'_>, &mut ControlContext<'_>) -> Result<T>,
    ) -> Result<T> {
        draw(&mut self.rng, &self.q_sigma, &mut self.noise);
        for j in 0..self.q.len() {
            self.q[j] = state.q[j] + self.noise[j];
        }
        draw(&mut self.rng, &self.qd_sigma, &mut self.noise);
        for j in 0..self.qd.len() {
            self.qd[j] = state.qd[j] + self.noise[j];
        }
        self.system.prepare(&mut self.sd, &self.q, &self.qd)?;
        let seen = State {
            t: state.t,
            q: &self.q,
            qd: &self.qd,
            current: state.current,
        };
        let mut ctx = ControlContext::new(&self.system, &mut self.sd);
        f(&seen, &mut ctx)
    }

    /// The controller's telemetry in its own context (as prepared by the last
    /// [`with_view`](Self::with_view)).
    pub(crate) fn telemetry(&mut self, controller: &mut dyn Controller, out: &mut [f64]) {
        let mut ctx = ControlContext::new(&self.system, &mut self.sd);
        controller.telemetry(&mut ctx, out);
    }
}

//! Helpers for the simulation-level tests (`tests/simulation.rs`, `tests/alloc.rs`,
//! `tests/errors.rs`): paper-arm variants, contacts, states on the plane, mechanical energy.
#![allow(dead_code)]

use bracing::contact::{Plane, SurfaceSpec};
use bracing::control::{ControlContext, Controller, State};
use bracing::dynamics;
use bracing::model::ModelSpec;
use bracing::sim::{InitialCurrent, InitialState, PullPolicy, SampleMode, SimulationSettings};
use bracing::{Actuation, BracedSystem, Contact, ContactSpec, Data, Model, Result};
use nalgebra::{DMatrix, DVector, Matrix3xX};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// A reproducible random-number generator.
pub fn rng(seed: u64) -> ChaCha8Rng {
    ChaCha8Rng::seed_from_u64(seed)
}

/// The paper arm's description with every joint's damping replaced by `damping` and, when
/// `motors` is false, the motors removed.
pub fn paper_spec(damping: f64, motors: bool) -> ModelSpec {
    let mut spec = Model::paper_arm().spec().clone();
    for link in &mut spec.links {
        link.joint.damping = damping;
        if !motors {
            link.joint.motor = None;
        }
    }
    spec
}

/// The paper arm with joint damping `damping` (the paper's is 2.9), with or without motors.
pub fn paper_arm(damping: f64, motors: bool) -> Model {
    Model::new(paper_spec(damping, motors)).expect("edited paper arm is valid")
}

/// A plane contact `n̂·r = offset` of a named point.
pub fn plane_contact(
    name: &str,
    point: &str,
    normal: [f64; 3],
    offset: f64,
    friction: f64,
) -> ContactSpec {
    ContactSpec {
        name: name.into(),
        point: point.into(),
        surface: SurfaceSpec::Plane(Plane { normal, offset }),
        friction,
    }
}

/// The elbow held on the plane z = 0 (the paper's table), friction `friction`.
pub fn elbow_on_table(friction: f64) -> ContactSpec {
    plane_contact("elbow_on_table", "elbow", [0.0, 0.0, 1.0], 0.0, friction)
}

/// A braced system of `model` with the given contacts and actuation (default settings).
pub fn braced(model: Model, specs: &[ContactSpec], actuation: Actuation) -> BracedSystem {
    let contacts = specs
        .iter()
        .map(|c| Contact::new(&model, c).expect("valid contact"))
        .collect();
    BracedSystem::new(model, contacts, actuation).expect("valid system")
}

/// Settings with the given step, duration and sampling; pulling contacts continue.
pub fn settings(dt: f64, duration: f64, sample: SampleMode) -> SimulationSettings {
    SimulationSettings {
        dt,
        duration,
        sample,
        on_pull: PullPolicy::Continue,
        pull_tolerance: 1e-9,
    }
}

/// An initial state with zero initial currents.
pub fn initial(q: &[f64], qd: &[f64]) -> InitialState {
    InitialState {
        q: q.to_vec(),
        qd: qd.to_vec(),
        current: InitialCurrent::Zero,
    }
}

/// The contact Jacobian J_c (p × s) of `system` at `q`.
pub fn contact_jacobian(system: &BracedSystem, q: &[f64]) -> DMatrix<f64> {
    let mut sd = system.create_data();
    let zeros = vec![0.0; system.dof()];
    system.prepare(&mut sd, q, &zeros).expect("prepare");
    sd.contact_jacobian().clone()
}

/// Projects `v` onto the null space of `J` (rows of J need not be orthogonal):
/// `v − Jᵀ (J Jᵀ)⁻¹ J v`.
pub fn project_null(j: &DMatrix<f64>, v: &[f64]) -> Vec<f64> {
    let v = DVector::from_column_slice(v);
    let jjt = j * j.transpose();
    let lambda = jjt.lu().solve(&(j * &v)).expect("J has full row rank");
    (v - j.transpose() * lambda).as_slice().to_vec()
}

/// A random velocity of `scale` (rad/s per entry, uniform in ±scale) tangent to the contacts of
/// `system` at `q` (J_c q̇ = 0).
pub fn tangent_velocity(
    system: &BracedSystem,
    q: &[f64],
    scale: f64,
    rng: &mut ChaCha8Rng,
) -> Vec<f64> {
    let v: Vec<f64> = (0..system.dof())
        .map(|_| rng.random_range(-scale..scale))
        .collect();
    project_null(&contact_jacobian(system, q), &v)
}

/// Mechanical energy with an independent computation (CRBA and link poses, not the system's
/// own terms): `½ q̇ᵀ (M + diag(armature)) q̇ + V`, `V = −Σ m_i g·c_i`.
pub struct Energy {
    model: Model,
    data: Data,
    armature: Vec<f64>,
}

impl Energy {
    /// For `model`, with reflected motor inertias `armature` (zeros in torque mode).
    pub fn new(model: &Model, armature: &[f64]) -> Self {
        Energy {
            model: model.clone(),
            data: model.create_data(),
            armature: armature.to_vec(),
        }
    }

    /// For the braced system's dynamics (its model and its J_m).
    pub fn of(system: &BracedSystem) -> Self {
        Energy::new(system.model(), system.motor_armature())
    }

    /// Kinetic energy `½ q̇ᵀ M̃ q̇` (J).
    pub fn kinetic(&mut self, q: &[f64], qd: &[f64]) -> f64 {
        let m = dynamics::crba(&self.model, &mut self.data, q).expect("crba");
        let v = DVector::from_column_slice(qd);
        let mut t = 0.5 * (v.transpose() * m * &v)[(0, 0)];
        for j in 0..qd.len() {
            t += 0.5 * self.armature[j] * qd[j] * qd[j];
        }
        t
    }

    /// Potential energy `−Σ m_i g·c_i` (J), c_i the world centre of mass of link i.
    pub fn potential(&mut self, q: &[f64]) -> f64 {
        dynamics::forward_kinematics(&self.model, &mut self.data, q).expect("fk");
        let g = self.model.gravity();
        let mut v = 0.0;
        for (i, link) in self.model.links().iter().enumerate() {
            let pose = self.data.link_pose(i).expect("link pose");
            let c = pose.transform_point(&nalgebra::Vector3::from(link.inertial.com));
            v -= link.inertial.mass * g.dot(&c);
        }
        v
    }

    /// Total mechanical energy (J).
    pub fn total(&mut self, q: &[f64], qd: &[f64]) -> f64 {
        self.kinetic(q, qd) + self.potential(q)
    }
}

/// Row `k` of a row-major series of width `w`.
pub fn row(series: &[f64], k: usize, w: usize) -> &[f64] {
    &series[k * w..(k + 1) * w]
}

/// Largest absolute value of a series.
pub fn max_abs(series: &[f64]) -> f64 {
    series.iter().fold(0.0, |m: f64, v| m.max(v.abs()))
}

/// Keeps the braced elbow pressed on the surface and moves links 3–4:
/// `τ = g(q) − J_cᵀ f_press + A (sin ωt on joint 3, cos ωt on joint 4) − k_d q̇`, converted to the
/// actuation's input by a quasi-static motor inversion. Allocation-free after construction.
pub struct PressAndWiggle {
    /// Pressing force (N) along −n̂ of every contact.
    pub press: f64,
    /// Oscillation amplitude (N·m) on joints 3 and 4.
    pub amplitude: f64,
    /// Oscillation frequency (rad/s).
    pub omega: f64,
    /// Joint velocity damping gain (N·m·s/rad).
    pub kd: f64,
    /// An extra tangential force on the elbow along +y (N), times cos(ω_y t) (constant for ω_y = 0).
    pub slide: f64,
    /// Frequency of the sliding force (rad/s).
    pub slide_omega: f64,
    /// Elbow tracking along y: `(y0, amplitude, ω)`, target `y0 + amplitude·sin ωt` (m),
    /// force `k_p (y_d − y) + k_d (ẏ_d − ẏ)` with k_p = 200 N/m, k_d = 30 N·s/m.
    pub track: Option<(f64, f64, f64)>,
    tau: Vec<f64>,
    jac: Matrix3xX<f64>,
    motor: bracing::control::MotorInversion,
}

impl PressAndWiggle {
    /// For `dof` joints: presses with `press` N, oscillates joints 3–4 with `amplitude` N·m.
    pub fn new(dof: usize, press: f64, amplitude: f64) -> Self {
        PressAndWiggle {
            press,
            amplitude,
            omega: 2.0 * std::f64::consts::PI * 0.5,
            kd: 0.0,
            slide: 0.0,
            slide_omega: 2.0 * std::f64::consts::PI,
            track: None,
            tau: vec![0.0; dof],
            jac: Matrix3xX::zeros(dof),
            motor: bracing::control::MotorInversion::new(
                dof,
                bracing::control::VoltageLaw::QuasiStatic,
            ),
        }
    }
}

impl Controller for PressAndWiggle {
    fn control(
        &mut self,
        state: &State<'_>,
        ctx: &mut ControlContext<'_>,
        u: &mut [f64],
    ) -> Result<()> {
        let sd = ctx.data();
        let g = sd.gravity_torques();
        let jc = sd.contact_jacobian();
        let s = u.len();
        for j in 0..s {
            let mut t = g[j] - self.kd * state.qd[j];
            for c in 0..jc.nrows() {
                t -= jc[(c, j)] * self.press;
            }
            self.tau[j] = t;
        }
        if s >= 4 {
            self.tau[2] += self.amplitude * (self.omega * state.t).sin();
            self.tau[3] += self.amplitude * (self.omega * state.t).cos();
        }
        if self.slide != 0.0 || self.track.is_some() {
            let elbow = ctx.model().point_id("elbow")?;
            ctx.point_jacobian(elbow, &mut self.jac)?;
            let mut fy = self.slide * (self.slide_omega * state.t).cos();
            if let Some((y0, amp, w)) = self.track {
                let (y, yd) = (ctx.point_position(elbow)?.y, ctx.point_velocity(elbow)?.y);
                let t = state.t;
                fy +=
                    200.0 * (y0 + amp * (w * t).sin() - y) + 30.0 * (amp * w * (w * t).cos() - yd);
            }
            for j in 0..s {
                self.tau[j] += self.jac[(1, j)] * fy;
            }
        }
        self.motor
            .convert(ctx.system(), state.t, state.qd, state.current, &self.tau, u)
    }

    fn desired_current(&self) -> Option<&[f64]> {
        Some(self.motor.desired_current())
    }
}

//! Controllers and probes for the tests: [`PressAndWiggle`] (keeps the elbow pressed, moves
//! links 3–4) and [`Probe`] (the bracing controller of a scenario, evaluated at chosen states).

use super::paper::bracing_ref;
use bracing::Result;
use bracing::control::{
    BracingController, ControlContext, Controller, MotorInversion, State, VoltageLaw,
};
use bracing::sim::Scenario;
use bracing::{BracedSystem, SystemData};
use nalgebra::{DMatrix, DVector, Matrix3xX};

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
    motor: MotorInversion,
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
            motor: MotorInversion::new(dof, VoltageLaw::QuasiStatic),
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

/// The bracing controller of a scenario on its own system, evaluated at chosen states.
pub struct Probe {
    /// The braced system of the scenario.
    pub system: BracedSystem,
    /// Its buffers, prepared at the last probed state.
    pub sd: SystemData,
    /// The controller.
    pub controller: BracingController,
    /// The input of the last call.
    pub u: Vec<f64>,
}

impl Probe {
    /// The system and controller of `sc` (which must use the bracing controller).
    pub fn new(sc: &Scenario) -> Probe {
        let system = sc.system().expect("valid system");
        let controller =
            BracingController::new(&system, bracing_ref(sc)).expect("valid controller");
        Probe {
            sd: system.create_data(),
            u: vec![0.0; system.dof()],
            system,
            controller,
        }
    }

    /// Prepares the system at (q, q̇), calls the controller at time t (zero currents) and
    /// returns its joint torque τ (before conversion to the input).
    pub fn torque(&mut self, t: f64, q: &[f64], qd: &[f64]) -> DVector<f64> {
        self.system.prepare(&mut self.sd, q, qd).expect("prepare");
        let zeros = vec![0.0; q.len()];
        let state = State {
            t,
            q,
            qd,
            current: &zeros,
        };
        let mut ctx = ControlContext::new(&self.system, &mut self.sd);
        self.controller
            .control(&state, &mut ctx, &mut self.u)
            .expect("controller");
        self.controller.torque().clone()
    }

    /// (a, bᵀ) at the last probed state.
    pub fn reaction(&self) -> (DVector<f64>, DMatrix<f64>) {
        let (a, bt) = self.sd.reaction_coefficients();
        (a.clone(), bt.clone())
    }

    /// f_n = a − bᵀτ at the last probed state.
    pub fn force(&self, tau: &DVector<f64>) -> f64 {
        let (a, bt) = self.sd.reaction_coefficients();
        a[0] - (bt * tau)[0]
    }

    /// The constrained map (Q, q̈₀), q̈ = Qτ + q̈₀, at the last probed state.
    pub fn constrained_map(&mut self) -> (DMatrix<f64>, DVector<f64>) {
        let (q, q0) = self.system.constrained_map(&mut self.sd).expect("prepared");
        (q.clone(), q0.clone())
    }
}

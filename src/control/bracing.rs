//! The bracing position/force controller (paper section 3) and its corrected forms.
//!
//! With the reaction coefficients `f_n = a − bᵀτ` (p contacts, s joints), the force part
//!
//! ```text
//! τ_f = (bᵀ)⁺ (a − f_nd),   (bᵀ)⁺ = b (bᵀ b)⁻¹            (s × p)
//! M₁  = I − (bᵀ)⁺ bᵀ                                     (s × s, projector onto null(bᵀ))
//! ```
//! gives `f_n = f_nd` exactly whatever is added in `range(M₁)`. The motion tasks (a named point
//! following a trajectory on chosen directions S) are added in one of three forms:
//!
//! - [`BracingForm::Paper`], eqs. (42)–(45) as printed:
//!   `τ = τ_f + M₁M₁⁺Δτ₁ + M₁M₂Δτ₂`, `M₂ = I − M₁⁺M₁`, `Δτ_k = (SJ_k)ᵀ(K_p e_k + K_d ė_k)`.
//!   M₁ is a symmetric idempotent matrix, so `M₁⁺ = M₁` (used here), `M₂ = I − M₁` and
//!   `M₁M₂ = M₁ − M₁² = 0`: **the second task (the elbow) has no effect**. Kept to reproduce the
//!   paper.
//! - [`BracingForm::Priority`]: force first, then each task in the null space of everything
//!   above it, with the same Jacobian-transpose PD terms. The projector of task k+1 is the null
//!   space of both bᵀ and the map from τ to task-k acceleration of the *constrained* system,
//!   `A_k = S_k J_k Q` with `q̈ = Qτ + q̈₀` ([`BracedSystem::constrained_map`](crate::BracedSystem::constrained_map)):
//!   `N₀ = M₁`, `B_k = A_k N_k`, `N_{k+1} = N_k − B_kᵀ(B_kB_kᵀ + λ_k²)⁻¹B_k`, `τ = τ_f + Σ N_k Δτ_k`.
//!   A lower task then changes neither f_n nor the instantaneous acceleration of the tasks above
//!   (the dynamically consistent null space of Khatib 1987, "A unified approach for motion and
//!   force control of robot manipulators: the operational space formulation", IEEE J. Robotics
//!   and Automation 3(1), here taken on the constrained dynamics).
//! - [`BracingForm::InverseDynamics`] (beyond the paper): computed torque on the constrained
//!   system. Each task asks for `S ẍ* = S(r̈_d + K_d ė + K_p e)`; with `y_k = S ẍ* − S(J q̈₀ + J̇q̇)
//!   − A_k τ` the task torque is `δ_k = B_kᵀ(B_kB_kᵀ + λ_k²)⁻¹ y_k` (damped least squares, so it
//!   stays bounded near singular configurations such as links 3–4 aligned), added in order of
//!   priority with the same projectors. Gains are then accelerations: K_p in 1/s², K_d in 1/s.
//!
//! Motion tasks are position tasks or orientation tasks (a link frame's rotation, error
//! `log(R_d Rᵀ)` on chosen world directions; see [`TaskSpec`]); both enter every form through
//! their rows `S J`, errors and drift alike.
//!
//! Posture ([`PostureSpec`], optional, lowest priority): a joint-space PD toward q_d that
//! resolves a redundant arm's remaining freedom, `Δτ_q = K_p(q_d − q) − K_d q̇`.
//! In the priority form `τ += N Δτ_q` with N the null space left by the force and every task;
//! in the inverse-dynamics form it is the last task with `A = Q` (J = 1): `q̈* = Δτ_q` (gains
//! in 1/s², 1/s), `y = q̈* − q̈₀ − Qτ`, `B = Q N`, `δ = Bᵀ(BBᵀ + λ²)⁻¹y` (s × s Gram matrix); in
//! the paper form `τ += M₁ Δτ_q`, beside the tasks (no priority; f_n stays exact).
//!
//! Damping (Nakamura & Hanafusa 1986; Chiaverini 1997): with σ the smallest singular value of
//! `B_k`, `λ_k² = λ_max² (1 − (σ/ε)²)` when σ < ε, else 0 ([`DampedLeastSquares`]).
//!
//! Optional null-space feed-forward (paper forms; item 7 of `docs/paper.md`):
//! `τ_ff = M₁ (g(q) − J_cᵀ f_nd)` ([`FeedForward::Gravity`]) or `M₁ (n(q, q̇) − J_cᵀ f_nd)` with
//! the Coriolis and viscous terms as well ([`FeedForward::Full`]); projected by M₁ so that f_n
//! stays exact. At rest, `τ_f + τ_ff = g − J_cᵀ f_nd`: the static torque that holds the arm
//! with the contact pushing f_nd.
//!
//! The torque is finally converted to the actuation's input by [`MotorInversion`].
//!
//! # Contacts that open and close, passive contacts
//!
//! The first `nf = force_target.len()` contacts are *force-controlled*; the contacts after them
//! (nf ≤ p, collision candidates included) are *passive*: they are part of the constrained
//! model through a, bᵀ and the constrained map (they constrain the motion), and no force is
//! commanded on them. The force task of a force-controlled contact applies while the contact
//! is closed ([`SystemData::contact_modes`](crate::SystemData::contact_modes)) and the active
//! phase has the force task on ([`PhaseSpec`]); the others are *off*. τ_f, M₁ and (bᵀ)⁺ are
//! built on the rows of the contacts that are on only (bᵀ_on, nf_on × s): with none on,
//! `τ_f = 0` and `M₁ = I`. An open contact has a zero row of bᵀ and a = 0, so the rows of the
//! contacts that are on are the normal-force rows of the current modes and `f_n,i = f_nd,i`
//! stays exact at the samples for each of them; a sticking contact's motion is left to the
//! rest of the null space. Internally the p_f × p_f Gram matrix keeps its size (no allocation):
//! a contact that is off gets a zero row in bᵀ_on and a unit diagonal in bᵀ_on bᵀ_onᵀ.
//!
//! Telemetry per force-controlled contact c: `f_nd_<c>` (the target, NaN while the force task
//! is off) and `force_on_<c>` (1 or 0); with phases, `phase` (the active phase's index, see
//! [`super::phase`]). The tangential margin `μ_s f_n − |f_t|` of every contact is a result
//! series of its own (`friction_margin`), recorded from the system's solve.

use super::phase::{self, PhaseSpec, Phases};
use super::task::{Task, TaskSpec};
use super::telemetry::{self, Meaning, TelemetryChannel};
use super::trajectory::TrajectorySpec;
use super::{ControlContext, Controller, MotorInversion, State, VoltageLaw};
use crate::error::{Error, Result};
use crate::linalg::products::{
    dot, gemv, gemv_mn, gemv_tr, gemv_tr_kn, mul_ab, mul_ab_mk, mul_abt, mul_abt_n, sub_atb,
    sub_atb_km,
};
use crate::linalg::{SpdFactor, smallest_eigenvalue};
use crate::system::BracedSystem;
use faer::Par;
use faer::dyn_stack::{MemBuffer, StackReq};
use faer::linalg::cholesky::llt;
use faer::linalg::evd;
use nalgebra::{DMatrix, DVector};
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

/// How the motion tasks are combined with the force part.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum BracingForm {
    /// Eqs. (42)–(45) as printed (the second task vanishes).
    #[default]
    Paper,
    /// Force, then tasks in strict priority (Jacobian-transpose PD).
    Priority,
    /// Computed torque on the constrained system, tasks in priority, damped least squares.
    InverseDynamics,
}

/// Null-space feed-forward of the Jacobian-transpose forms.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum FeedForward {
    /// None (the paper).
    #[default]
    None,
    /// `M₁ (g − J_cᵀ f_nd)`.
    Gravity,
    /// `M₁ (h + g + D̃q̇ − J_cᵀ f_nd)`.
    Full,
}

/// Damped least squares settings (see the module docs).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(default, deny_unknown_fields)]
pub struct DampedLeastSquares {
    /// Largest damping λ_max (same units as the singular values of B_k).
    pub lambda_max: f64,
    /// Singular value ε below which damping starts.
    pub threshold: f64,
}

impl Default for DampedLeastSquares {
    /// λ_max = 0.5, ε = 0.5: the paper arm's task maps have singular values of order 1–10
    /// away from singular configurations.
    fn default() -> Self {
        DampedLeastSquares {
            lambda_max: 0.5,
            threshold: 0.5,
        }
    }
}

/// The bracing controller as written in scenario files (`[controller] type = "bracing"`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct BracingSpec {
    /// Which form.
    #[serde(default)]
    pub form: BracingForm,
    /// Desired normal force f_nd per force-controlled contact (N): the first
    /// `force_target.len()` contacts (at most p); the contacts after them are passive
    /// (constrained, no force commanded). With phases, the target that `ramp` reaches by
    /// default.
    pub force_target: Vec<f64>,
    /// Motion tasks in priority order (the paper: hand, then elbow).
    pub tasks: Vec<TaskSpec>,
    /// Null-space feed-forward (paper and priority forms).
    #[serde(default)]
    pub feedforward: FeedForward,
    /// Damped least squares (priority and inverse-dynamics forms).
    #[serde(default)]
    pub damping: DampedLeastSquares,
    /// Joint-velocity damping (N·m·s/rad) in the null space left after all tasks
    /// (priority and inverse-dynamics forms); 0 by default.
    #[serde(default)]
    pub null_damping: f64,
    /// Torque → voltage law in voltage mode.
    #[serde(default)]
    pub voltage_law: VoltageLaw,
    /// Phases run in order (approach, touch-down, ramp, task, ramp down, release; see
    /// [`PhaseSpec`]); none by default: the force task is on from the start at
    /// `force_target`.
    #[serde(default)]
    pub phases: Vec<PhaseSpec>,
    /// Joint-space posture task of lowest priority (see the module docs); none by default.
    #[serde(default)]
    pub posture: Option<PostureSpec>,
}

/// A joint-space posture task: PD toward a posture q_d in the null space left by the force
/// and the motion tasks, so that a redundant arm's remaining freedom is resolved.
///
/// ```toml
/// [controller.posture]
/// q = [0.0, -0.5, 0.0, -2.0, 0.0, 1.6, 0.8]   # q_d (rad, m), length s
/// kp = 20.0     # N·m/rad (Jacobian-transpose forms) or 1/s² (inverse dynamics)
/// kd = 8.0      # N·m·s/rad or 1/s
/// ```
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct PostureSpec {
    /// The desired posture q_d (length s).
    pub q: Vec<f64>,
    /// Position gain K_p.
    pub kp: f64,
    /// Velocity gain K_d.
    pub kd: f64,
}

/// The bracing position/force controller (see the module docs).
pub struct BracingController {
    form: BracingForm,
    f_nd: DVector<f64>,
    tasks: Vec<Task>,
    feedforward: FeedForward,
    dls: DampedLeastSquares,
    null_damping: f64,
    /// The posture task, if any.
    posture: Option<Posture>,
    motor: MotorInversion,
    /// The motion tasks of the spec (`tasks[..n_user]`); the brace-point task of the phases,
    /// if any, is `tasks[n_user]`.
    n_user: usize,
    /// Gains (K_p, K_d) of the brace-point task per phase (approach and release).
    brace_gains: Vec<Option<(f64, f64)>>,
    phases: Phases,
    /// The force targets f_nd of the current call (N, nf).
    f_cmd: DVector<f64>,
    /// Per force-controlled contact, whether its force task is on in the current call.
    on: Vec<bool>,
    /// f_nd of the contacts that are on, zero for the others (N, p): the feed-forward's forces.
    f_ff: DVector<f64>,
    /// The commanded joint torque τ (s).
    tau: DVector<f64>,
    /// A task's PD torque Δτ_k (s).
    dtau: DVector<f64>,
    /// The null-space projector N_k of the task being added (s × s).
    nproj: DMatrix<f64>,
    /// q̈₀ of the constrained map (s).
    qdd0: DVector<f64>,
    force: ForcePart,
    /// Per task, in priority order.
    task_terms: Vec<TaskTerms>,
    /// Smallest singular value σ_k of each B_k (NaN until computed).
    sigma: Vec<f64>,
    /// Damping λ_k² of each task.
    lambda2: Vec<f64>,
    manipulability: Manipulability,
    scratch: Scratch,
    /// The telemetry channels, declared once at construction, and what fills each.
    channels: Vec<TelemetryChannel>,
    /// What each channel records, with its column offset and width (from `channels`).
    sources: Vec<(Source, usize, usize)>,
}

/// The posture task: q_d, gains, the PD term or desired acceleration (s), and its task terms
/// (A = Q, s × s) in the inverse-dynamics form.
struct Posture {
    q_d: DVector<f64>,
    kp: f64,
    kd: f64,
    /// `K_p (q_d − q) − K_d q̇` (s).
    pd: DVector<f64>,
    terms: TaskTerms,
    /// σ_min of B = Q N and the damping λ² of the last call.
    sigma: f64,
    lambda2: f64,
    /// |q_d − q| of the last call (rad, m).
    error: f64,
}

impl Posture {
    fn new(spec: &PostureSpec, s: usize) -> Result<Self> {
        if spec.q.len() != s {
            return Err(Error::DimensionMismatch {
                argument: "controller.posture.q",
                expected: s,
                actual: spec.q.len(),
            });
        }
        if let Some(x) = spec.q.iter().find(|x| !x.is_finite()) {
            return Err(Error::invalid_parameter(
                "controller.posture.q",
                format!("must be finite, got {x}"),
            ));
        }
        for (name, v) in [("kp", spec.kp), ("kd", spec.kd)] {
            if !(v.is_finite() && (0.0..=crate::bounds::MAX_GAIN).contains(&v)) {
                return Err(Error::invalid_parameter(
                    format!("controller.posture.{name}"),
                    format!(
                        "must be finite, non-negative and at most {:e}, got {v}",
                        crate::bounds::MAX_GAIN
                    ),
                ));
            }
        }
        Ok(Posture {
            q_d: DVector::from_column_slice(&spec.q),
            kp: spec.kp,
            kd: spec.kd,
            pd: DVector::zeros(s),
            terms: TaskTerms::new(s, s),
            sigma: f64::NAN,
            lambda2: 0.0,
            error: f64::NAN,
        })
    }

    fn update(&mut self, state: &State<'_>) {
        let mut e2 = 0.0;
        for j in 0..self.pd.len() {
            let e = self.q_d[j] - state.q[j];
            e2 += e * e;
            self.pd[j] = self.kp * e - self.kd * state.qd[j];
        }
        self.error = e2.sqrt();
    }
}

/// What fills a telemetry channel (indices into the controller's tasks and force targets).
#[derive(Clone, Copy, Debug)]
enum Source {
    Target(usize),
    Error(usize),
    PostureError,
    Sigma(usize),
    Manipulability,
    ForceTarget(usize),
    ForceOn(usize),
    Phase,
    Torque,
}

/// The force part on the force-controlled rows that are on: `bᵀ_on` (nf × s, zero rows for
/// the others), `G = bᵀ_on bᵀ_onᵀ` (nf × nf, unit diagonal for the others) and the buffer of
/// its factor for nf > 8, `K = G⁻¹bᵀ_on` (nf × s), τ_f (s), M₁ (s × s).
struct ForcePart {
    bt_on: DMatrix<f64>,
    gb: DMatrix<f64>,
    gb_dense: DMatrix<f64>,
    kmat: DMatrix<f64>,
    m1: DMatrix<f64>,
    tau_f: DVector<f64>,
}

/// The terms of one task with m rows: `A = S J Q`, `B = A N`, `X = (BBᵀ + λ²)⁻¹B` (m × s), the
/// Gram matrix `BBᵀ + λ²` and its factor (m × m), and `y` (m, inverse dynamics).
struct TaskTerms {
    a: DMatrix<f64>,
    b: DMatrix<f64>,
    x: DMatrix<f64>,
    gram: DMatrix<f64>,
    gram_dense: DMatrix<f64>,
    y: DVector<f64>,
}

impl TaskTerms {
    fn new(m: usize, s: usize) -> Self {
        TaskTerms {
            a: DMatrix::zeros(m, s),
            b: DMatrix::zeros(m, s),
            x: DMatrix::zeros(m, s),
            gram: DMatrix::zeros(m, m),
            gram_dense: DMatrix::zeros(m, m),
            y: DVector::zeros(m),
        }
    }
}

/// The task manipulability of the telemetry (see `task_manipulability`): the rows of the pc
/// closed contacts' J_c and of the stacked task rows J (m_tot), each contiguous (length s),
/// their lower Gram matrix (n × n, n = pc + m_tot, row-major) factored in place on its
/// leading pc block, with `L⁻¹Vᵀ` in its last m_tot rows, `J P Jᵀ` (m_tot × m_tot) and the
/// last value (m/rad).
struct Manipulability {
    rows: Vec<f64>,
    gram: Vec<f64>,
    /// The rows and the Gram matrix of the fixed-size path (s ≤ 8, pc + m_tot ≤ 8).
    work: Box<SchurWork>,
    stacked_gram: DMatrix<f64>,
    value: f64,
}

/// Work arrays of [`schur_fixed`]: the rows (row i in `r[i][..s]`) and their lower Gram
/// matrix, factored in place. Kept between calls, so that nothing is zeroed per call: every
/// entry read was written in the same call.
struct SchurWork {
    r: [[f64; SCHUR_ROWS]; SCHUR_ROWS],
    g: [[f64; SCHUR_ROWS]; SCHUR_ROWS],
}

impl SchurWork {
    fn new() -> Box<Self> {
        Box::new(SchurWork {
            r: [[0.0; SCHUR_ROWS]; SCHUR_ROWS],
            g: [[0.0; SCHUR_ROWS]; SCHUR_ROWS],
        })
    }
}

/// Work memory without meaning between calls.
struct Scratch {
    /// A joint-space vector (s).
    tmp: DVector<f64>,
    /// M₁Δτ₂ of the paper form (s).
    m1_dtau: DVector<f64>,
    /// `a − f_nd` on the force-controlled rows that are on, 0 on the others (N, nf).
    w: Vec<f64>,
    /// Eigenvalues of the Gram matrices.
    eig: Vec<f64>,
    /// faer's work memory.
    stack: MemBuffer,
}

impl BracingController {
    /// Builds the controller for `system`.
    ///
    /// # Errors
    /// Force targets of the wrong length or not finite, unknown task points, bad gains or
    /// axes, the paper form with other than two tasks, a feed-forward with the
    /// inverse-dynamics form, bad damping settings.
    pub fn new(system: &BracedSystem, spec: &BracingSpec) -> Result<Self> {
        let model = system.model();
        let (s, p) = (system.dof(), system.contact_count());
        let nf = spec.force_target.len();
        if nf > p {
            return Err(Error::DimensionMismatch {
                argument: "controller.force_target",
                expected: p,
                actual: nf,
            });
        }
        if let Some(f) = spec.force_target.iter().find(|f| !f.is_finite()) {
            return Err(Error::invalid_parameter(
                "controller.force_target",
                format!("must be finite, got {f}"),
            ));
        }
        if spec.form == BracingForm::Paper && spec.tasks.len() != 2 {
            return Err(Error::invalid_parameter(
                "controller.tasks",
                format!(
                    "the paper form takes exactly two tasks (hand, elbow), got {}",
                    spec.tasks.len()
                ),
            ));
        }
        if spec.form == BracingForm::InverseDynamics && spec.feedforward != FeedForward::None {
            return Err(Error::invalid_parameter(
                "controller.feedforward",
                "the inverse-dynamics form compensates the dynamics itself; use feedforward = \"none\"",
            ));
        }
        let d = spec.damping;
        if !(d.lambda_max.is_finite()
            && d.lambda_max >= 0.0
            && d.threshold.is_finite()
            && d.threshold >= 0.0)
        {
            return Err(Error::invalid_parameter(
                "controller.damping",
                format!("must be finite and non-negative, got {d:?}"),
            ));
        }
        if !(spec.null_damping.is_finite() && spec.null_damping >= 0.0) {
            return Err(Error::invalid_parameter(
                "controller.null_damping",
                format!("must be finite and non-negative, got {}", spec.null_damping),
            ));
        }
        let posture = spec
            .posture
            .as_ref()
            .map(|p| Posture::new(p, s))
            .transpose()?;
        let phases = Phases::new(&spec.phases, &spec.force_target)?;
        let brace_gains: Vec<_> = spec.phases.iter().map(phase::brace_gains).collect();
        let mut tasks = spec
            .tasks
            .iter()
            .enumerate()
            .map(|(i, t)| Task::new(model, t, i))
            .collect::<Result<Vec<_>>>()?;
        let n_user = tasks.len();
        let mtot: usize = tasks.iter().map(Task::dim).sum();
        if brace_gains.iter().any(Option::is_some) {
            // The brace-point task along the normal; its axis and gains are set per phase.
            let contact = &system.contacts()[0];
            let point = model.point_name(contact.point()).unwrap_or_default();
            let brace = TaskSpec {
                point: point.to_string(),
                axes: Some(vec![[0.0, 0.0, 1.0]]),
                kp: 0.0,
                kd: 0.0,
                trajectory: Some(TrajectorySpec::Constant { position: [0.0; 3] }),
                orientation: None,
            };
            tasks.push(Task::new(model, &brace, n_user)?);
        }
        let dims: Vec<usize> = tasks.iter().map(Task::dim).collect();
        let mmax = dims
            .iter()
            .copied()
            .max()
            .unwrap_or(1)
            .max(p)
            .max(mtot)
            .max(if posture.is_some() { s } else { 1 })
            .max(1);
        let par = Par::Seq;
        let req = StackReq::any_of(&[
            llt::factor::cholesky_in_place_scratch::<f64>(mmax, par, Default::default()),
            llt::solve::solve_in_place_scratch::<f64>(mmax, s.max(1), par),
            evd::self_adjoint_evd_scratch::<f64>(
                mmax,
                evd::ComputeEigenvectors::No,
                par,
                Default::default(),
            ),
        ]);
        let (channels, sources) = telemetry_channels(
            system,
            &tasks[..n_user],
            nf,
            !phases.is_empty(),
            posture.is_some(),
        );
        let sources = telemetry::with_offsets(&channels)
            .zip(sources)
            .map(|((offset, c), source)| (source, offset, c.width))
            .collect();
        Ok(BracingController {
            form: spec.form,
            f_nd: DVector::from_column_slice(&spec.force_target),
            feedforward: spec.feedforward,
            dls: d,
            null_damping: spec.null_damping,
            posture,
            motor: MotorInversion::new(s, spec.voltage_law),
            n_user,
            brace_gains,
            phases,
            f_cmd: DVector::from_column_slice(&spec.force_target),
            on: vec![false; nf],
            f_ff: DVector::zeros(p),
            tau: DVector::zeros(s),
            dtau: DVector::zeros(s),
            nproj: DMatrix::zeros(s, s),
            qdd0: DVector::zeros(s),
            force: ForcePart {
                bt_on: DMatrix::zeros(nf, s),
                gb: DMatrix::zeros(nf, nf),
                gb_dense: DMatrix::zeros(nf, nf),
                kmat: DMatrix::zeros(nf, s),
                m1: DMatrix::zeros(s, s),
                tau_f: DVector::zeros(s),
            },
            task_terms: dims.iter().map(|&m| TaskTerms::new(m, s)).collect(),
            sigma: vec![f64::NAN; tasks.len()],
            lambda2: vec![0.0; tasks.len()],
            manipulability: Manipulability {
                rows: vec![0.0; (p + mtot) * s],
                gram: vec![0.0; (p + mtot) * (p + mtot)],
                work: SchurWork::new(),
                stacked_gram: DMatrix::zeros(mtot, mtot),
                value: f64::NAN,
            },
            scratch: Scratch {
                tmp: DVector::zeros(s),
                m1_dtau: DVector::zeros(s),
                w: vec![0.0; nf],
                eig: vec![0.0; mmax],
                stack: MemBuffer::new(req),
            },
            channels,
            sources,
            tasks,
        })
    }

    /// The form.
    pub fn form(&self) -> BracingForm {
        self.form
    }

    /// The joint torque of the last call (N·m, length s), before conversion to the input.
    pub fn torque(&self) -> &DVector<f64> {
        &self.tau
    }

    /// The projector M₁ of the last call (s × s).
    pub fn force_null_projector(&self) -> &DMatrix<f64> {
        &self.force.m1
    }

    /// Smallest singular value σ of each task map B_k in the last call (NaN for the paper form).
    pub fn task_singular_values(&self) -> &[f64] {
        &self.sigma[..self.n_user]
    }

    /// The force targets f_nd of the last call (N, one per force-controlled contact).
    pub fn force_targets(&self) -> &DVector<f64> {
        &self.f_cmd
    }

    /// Per force-controlled contact, whether its force task was on in the last call.
    pub fn force_tasks_on(&self) -> &[bool] {
        &self.on
    }

    /// The active phase's index in the last call (`None` without phases or before the first
    /// call).
    pub fn phase(&self) -> Option<usize> {
        self.phases.index()
    }

    /// Computes τ_f and M₁ from (a, bᵀ) on the force-controlled rows that are on.
    fn force_part(&mut self, ctx: &ControlContext<'_>) -> Result<()> {
        let (a, bt) = ctx.reaction_coefficients();
        let modes = ctx.data().contact_modes();
        let nf = self.f_cmd.len();
        let force_on = self.phases.force_on();
        let fp = &mut self.force;
        self.f_ff.as_mut_slice().fill(0.0);
        let mut any = false;
        let (p, s) = bt.shape();
        let (bt_s, bt_on) = (bt.as_slice(), fp.bt_on.as_mut_slice());
        for c in 0..nf {
            let on = force_on && modes[c].is_closed();
            self.on[c] = on;
            // Row c of the column-major p × s bᵀ into row c of the nf × s bᵀ_on.
            for j in 0..s {
                bt_on[c + j * nf] = if on { bt_s[c + j * p] } else { 0.0 };
            }
            if on {
                any = true;
                self.f_ff[c] = self.f_cmd[c];
            }
        }
        let m1 = fp.m1.as_mut_slice();
        if any && nf == 1 {
            let w = a[0] - self.f_cmd[0];
            let k = fp.kmat.as_mut_slice();
            if let Some(g) = force_one(bt_on, w, k, fp.tau_f.as_mut_slice(), m1) {
                fp.gb[(0, 0)] = g;
                return Ok(());
            }
        }
        // By slices: nalgebra's fill_with_identity and fill cost ten times more here.
        m1.fill(0.0);
        for d in m1.iter_mut().step_by(s + 1) {
            *d = 1.0;
        }
        fp.tau_f.as_mut_slice().fill(0.0);
        if !any {
            return Ok(());
        }
        // G = bᵀ b (nf × nf), K = G⁻¹ bᵀ (nf × s), τ_f = Kᵀ (a − f_nd), M₁ = I − b K, on the
        // rows that are on (a unit diagonal in G keeps the others' rows of K zero).
        let stack = &mut self.scratch.stack;
        let bt_on = &fp.bt_on;
        mul_abt(&mut fp.gb, bt_on, bt_on);
        for c in (0..nf).filter(|&c| !self.on[c]) {
            fp.gb[(c, c)] = 1.0;
        }
        if !spd_solve(&fp.gb, &mut fp.gb_dense, stack, &fp.bt_on, &mut fp.kmat) {
            // Rows of bᵀ are dependent: the contact forces cannot be set independently.
            let rows = crate::linalg::dependent_rows(&fp.gb, 0..nf);
            return Err(Error::SingularMatrix {
                matrix: "bᵀb of the reaction coefficients",
                contacts: ctx.system().contact_names(rows),
            });
        }
        // τ_f = Kᵀ (a − f_nd) on the rows that are on (the others' rows of K are zero).
        let w = &mut self.scratch.w;
        for c in 0..nf {
            w[c] = if self.on[c] {
                a[c] - self.f_cmd[c]
            } else {
                0.0
            };
        }
        gemv_tr(&mut fp.tau_f, 1.0, &fp.kmat, &w[..nf], 0.0);
        sub_atb(&mut fp.m1, &fp.bt_on, &fp.kmat);
        Ok(())
    }

    /// Advances the phases, then points the brace-point task (when a phase has it) at the
    /// phase's path along the surface normal.
    fn phase_part(&mut self, t: f64, ctx: &ControlContext<'_>) -> Result<()> {
        self.phases.advance(t, ctx, &mut self.f_cmd)?;
        if !self.phases.brace_on() {
            return Ok(());
        }
        let (Some(i), Some(task)) = (self.phases.index(), self.tasks.get_mut(self.n_user)) else {
            return Ok(());
        };
        if let Some((kp, kd)) = self.brace_gains[i] {
            task.kp = kp;
            task.kd = kd;
        }
        task.axes[0] = self.phases.normal;
        task.update_with(&self.phases.brace_target(t), ctx)
    }

    /// The brace-point task's index when it applies in the current call.
    fn brace_task(&self) -> Option<usize> {
        (self.phases.brace_on() && self.tasks.len() > self.n_user).then_some(self.n_user)
    }

    /// Damped least squares on task k: `sigma[k]` (smallest singular value of B_k),
    /// `lambda2[k]`, and `X_k = (B Bᵀ + λ²)⁻¹ B`.
    fn dls(&mut self, k: usize) -> Result<()> {
        let (smin, l2) = damped_solve(
            &mut self.task_terms[k],
            &self.dls,
            &mut self.scratch,
            &self.tasks[k].name,
        )?;
        self.sigma[k] = smin;
        self.lambda2[k] = l2;
        Ok(())
    }

    /// `N ← N − Bᵀ X` with `X = (BBᵀ + λ²)⁻¹B` of task k.
    fn shrink_null_space(&mut self, k: usize) {
        let tt = &self.task_terms[k];
        sub_atb(&mut self.nproj, &tt.b, &tt.x);
    }

    fn feedforward_torque(&mut self, ctx: &ControlContext<'_>) {
        let data = ctx.data();
        let base = match self.feedforward {
            FeedForward::None => return,
            FeedForward::Gravity => data.gravity_torques(),
            FeedForward::Full => data.nonlinear_effects(),
        };
        let tmp = &mut self.scratch.tmp;
        tmp.copy_from(base);
        gemv_tr(
            tmp,
            -1.0,
            data.contact_jacobian(),
            self.f_ff.as_slice(),
            1.0,
        );
        gemv(&mut self.tau, 1.0, &self.force.m1, tmp.as_slice(), 1.0);
    }

    fn paper(&mut self, ctx: &ControlContext<'_>) {
        // τ = τ_f + M₁M₁⁺Δτ₁ + M₁M₂Δτ₂ with M₁⁺ = M₁ (symmetric idempotent), M₂ = I − M₁⁺M₁.
        self.tau
            .as_mut_slice()
            .copy_from_slice(self.force.tau_f.as_slice());
        self.feedforward_torque(ctx);
        if let Some(k) = self.brace_task() {
            // + M₁ Δτ_brace: the brace-point task, projected so that f_n stays exact.
            self.tasks[k].pd_torque(&mut self.dtau);
            gemv(
                &mut self.tau,
                1.0,
                &self.force.m1,
                self.dtau.as_slice(),
                1.0,
            );
        }
        let m1 = &self.force.m1;
        let sc = &mut self.scratch;
        // s ≤ 8: the four products below in registers (paper_fixed), the same sums.
        self.tasks[0].pd_torque(&mut sc.m1_dtau);
        self.tasks[1].pd_torque(&mut self.dtau);
        let (m, t, d1, d2) = (
            m1.as_slice(),
            self.tau.as_mut_slice(),
            sc.m1_dtau.as_slice(),
            self.dtau.as_slice(),
        );
        let fixed = match m1.nrows() {
            1 => paper_fixed::<1>(m, t, d1, d2),
            2 => paper_fixed::<2>(m, t, d1, d2),
            3 => paper_fixed::<3>(m, t, d1, d2),
            4 => paper_fixed::<4>(m, t, d1, d2),
            5 => paper_fixed::<5>(m, t, d1, d2),
            6 => paper_fixed::<6>(m, t, d1, d2),
            7 => paper_fixed::<7>(m, t, d1, d2),
            8 => paper_fixed::<8>(m, t, d1, d2),
            _ => None,
        };
        if fixed.is_some() {
            if let Some(p) = &self.posture {
                gemv(&mut self.tau, 1.0, m1, p.pd.as_slice(), 1.0);
            }
            return;
        }
        self.tasks[0].pd_torque(&mut self.dtau);
        gemv(&mut sc.tmp, 1.0, m1, self.dtau.as_slice(), 0.0); // M₁⁺ Δτ₁
        gemv(&mut self.tau, 1.0, m1, sc.tmp.as_slice(), 1.0); // + M₁ M₁⁺ Δτ₁
        self.tasks[1].pd_torque(&mut self.dtau);
        // M₂ Δτ₂ = Δτ₂ − M₁⁺(M₁ Δτ₂)
        gemv(&mut sc.m1_dtau, 1.0, m1, self.dtau.as_slice(), 0.0);
        sc.tmp.as_mut_slice().copy_from_slice(self.dtau.as_slice());
        gemv(&mut sc.tmp, -1.0, m1, sc.m1_dtau.as_slice(), 1.0);
        gemv(&mut self.tau, 1.0, m1, sc.tmp.as_slice(), 1.0); // + M₁ M₂ Δτ₂ (= 0 up to rounding)
        if let Some(p) = &self.posture {
            // + M₁ (K_p (q_d − q) − K_d q̇): beside the tasks (no priority), f_n stays exact.
            gemv(&mut self.tau, 1.0, m1, p.pd.as_slice(), 1.0);
        }
    }

    fn prioritized(&mut self, state: &State<'_>, ctx: &mut ControlContext<'_>) -> Result<()> {
        let inverse_dynamics = self.form == BracingForm::InverseDynamics;
        self.tau
            .as_mut_slice()
            .copy_from_slice(self.force.tau_f.as_slice());
        if !inverse_dynamics {
            self.feedforward_torque(ctx);
        }
        // After the feed-forward (which reads only the prepared terms): q_map borrows ctx.
        let (q_map, qdd0) = ctx.constrained_map()?;
        self.qdd0.as_mut_slice().copy_from_slice(qdd0.as_slice());
        if let Some(p) = &mut self.posture {
            p.terms.a.copy_from(q_map);
        }
        self.nproj
            .as_mut_slice()
            .copy_from_slice(self.force.m1.as_slice());
        // The brace-point task (approach, release) first, then the motion tasks in order.
        let order = self.brace_task().into_iter().chain(0..self.n_user);
        for k in order {
            // s ≤ 8 and m ≤ 2: the whole sequence below in registers (task_fixed), the same
            // operations in the same order.
            let task = &self.tasks[k];
            let m = task.dim();
            let fixed = if m <= 2 {
                let mut v = [0.0; 2];
                let input = if inverse_dynamics {
                    task.desired_acceleration(&mut v[..m]);
                    TaskInput::Acceleration(&v[..m], self.qdd0.as_slice())
                } else {
                    task.pd_force(&mut v[..m]);
                    TaskInput::Force(&v[..m])
                };
                let (js, qm) = (task.js.as_slice(), q_map.as_slice());
                let (np, t) = (self.nproj.as_mut_slice(), self.tau.as_mut_slice());
                let dls = &self.dls;
                task_fixed_dispatch!(q_map.nrows(), m, (js, qm, np, t, dls, input))
            } else {
                None
            };
            if let Some(r) = fixed {
                let (smin, l2) = r.ok_or_else(|| not_positive_definite(&task.name))?;
                self.sigma[k] = smin;
                self.lambda2[k] = l2;
                continue;
            }
            let tt = &mut self.task_terms[k];
            mul_ab(&mut tt.a, &task.js, q_map);
            mul_ab(&mut tt.b, &tt.a, &self.nproj);
            self.dls(k)?;
            if inverse_dynamics {
                // y = S ẍ* − S J̇q̇ − S J q̈₀ − A τ
                let task = &self.tasks[k];
                let tt = &mut self.task_terms[k];
                task.desired_acceleration(tt.y.as_mut_slice());
                gemv(&mut tt.y, -1.0, &task.js, self.qdd0.as_slice(), 1.0);
                gemv(&mut tt.y, -1.0, &tt.a, self.tau.as_slice(), 1.0);
                // δ = Bᵀ (BBᵀ + λ²)⁻¹ y = Xᵀ y (X = (BBᵀ + λ²)⁻¹ B, G symmetric)
                gemv_tr(&mut self.tau, 1.0, &tt.x, tt.y.as_slice(), 1.0);
            } else {
                self.tasks[k].pd_torque(&mut self.dtau);
                gemv(&mut self.tau, 1.0, &self.nproj, self.dtau.as_slice(), 1.0);
            }
            self.shrink_null_space(k);
        }
        if let Some(p) = &mut self.posture {
            if inverse_dynamics {
                // The posture as the lowest task with A = Q (J = 1): q̈* = K_p(q_d − q) − K_d q̇,
                // y = q̈* − q̈₀ − Qτ, δ = Xᵀ y, X = (BBᵀ + λ²)⁻¹B, B = Q N.
                let tt = &mut p.terms;
                // s × s × s products by loops: nalgebra hands products this size to
                // matrixmultiply, which allocates its packing buffers.
                mul_ab(&mut tt.b, &tt.a, &self.nproj);
                let (smin, l2) = damped_solve(tt, &self.dls, &mut self.scratch, "posture")?;
                p.sigma = smin;
                p.lambda2 = l2;
                tt.y.copy_from(&p.pd);
                tt.y -= &self.qdd0;
                gemv(&mut tt.y, -1.0, &tt.a, self.tau.as_slice(), 1.0);
                gemv_tr(&mut self.tau, 1.0, &tt.x, tt.y.as_slice(), 1.0);
                sub_atb(&mut self.nproj, &tt.b, &tt.x);
            } else {
                gemv(&mut self.tau, 1.0, &self.nproj, p.pd.as_slice(), 1.0);
            }
        }
        if self.null_damping > 0.0 {
            let tmp = &mut self.scratch.tmp;
            for j in 0..tmp.len() {
                tmp[j] = -self.null_damping * state.qd[j];
            }
            gemv(&mut self.tau, 1.0, &self.nproj, tmp.as_slice(), 1.0);
        }
        Ok(())
    }

    /// σ_min of the stacked task Jacobians restricted to the constraint's null space (m/rad):
    /// zero when the tasks cannot all be moved while the contacts hold (e.g. links 3–4 aligned
    /// with the elbow held on the table). With J the stacked task rows and P the projector onto
    /// null(J_c): `J P Jᵀ = J Jᵀ − V (J_c J_cᵀ)⁻¹ Vᵀ`, `V = J J_cᵀ`.
    fn task_manipulability(&mut self, ctx: &ControlContext<'_>) -> f64 {
        let data = ctx.data();
        let modes = data.contact_modes();
        let jc = data.contact_jacobian();
        let (p, s) = jc.shape();
        let mm = &mut self.manipulability;
        let mtot = mm.stacked_gram.nrows();
        if mtot == 0 {
            return f64::NAN;
        }
        // Only the closed contacts constrain the motion: their rows of J_c, then the task
        // rows, gathered from the column-major matrices into contiguous rows.
        let jcs = jc.as_slice();
        let sg = &mut mm.stacked_gram;
        let sc = &mut self.scratch;
        let tasks = &self.tasks[..self.n_user];
        let w = &mut *mm.work;
        let fixed = match s {
            1 => manipulability_fixed::<1>(jcs, p, modes, tasks, w, sg),
            2 => manipulability_fixed::<2>(jcs, p, modes, tasks, w, sg),
            3 => manipulability_fixed::<3>(jcs, p, modes, tasks, w, sg),
            4 => manipulability_fixed::<4>(jcs, p, modes, tasks, w, sg),
            5 => manipulability_fixed::<5>(jcs, p, modes, tasks, w, sg),
            6 => manipulability_fixed::<6>(jcs, p, modes, tasks, w, sg),
            7 => manipulability_fixed::<7>(jcs, p, modes, tasks, w, sg),
            8 => manipulability_fixed::<8>(jcs, p, modes, tasks, w, sg),
            _ => None,
        };
        match fixed {
            Some(true) => {}
            Some(false) => return f64::NAN,
            None => {
                let pc = (0..p).filter(|&c| modes[c].is_closed()).count();
                let n = pc + mtot;
                let mut i = 0;
                for c in (0..p).filter(|&c| modes[c].is_closed()) {
                    for (j, r) in mm.rows[i * s..(i + 1) * s].iter_mut().enumerate() {
                        *r = jcs[c + j * p];
                    }
                    i += 1;
                }
                for t in tasks {
                    let m = t.dim();
                    let js = t.js.as_slice();
                    for k in 0..m {
                        for (j, r) in mm.rows[i * s..(i + 1) * s].iter_mut().enumerate() {
                            *r = js[k + j * m];
                        }
                        i += 1;
                    }
                }
                let rows = &mm.rows[..n * s];
                if !schur_general(rows, s, pc, p > 0, &mut mm.gram[..n * n], sg) {
                    return f64::NAN;
                }
            }
        }
        smallest_eigenvalue(sg, &mut sc.eig, &mut sc.stack)
            .max(0.0)
            .sqrt()
    }
}

/// The force part with one force-controlled contact, on (the paper's elbow): the products of
/// the general path in closed form, each with its operations in their order (the same bits):
/// `G = Σ_j b_j²`, `K = bᵀ/G` into `k`, `τ_f = K (a − f_nd)` into `tau_f` (`w = a − f_nd`),
/// `M₁ = I − b K` into `m1` (s × s; the identity's entries minus the general path's products,
/// as its `M₁ −= b K` on the identity), for s ≤ 8 with the length a constant (the loops
/// unroll). Returns G, or `None` (nothing written but `k`) when G is not positive: the general
/// path then reports the error.
fn force_one(b: &[f64], w: f64, k: &mut [f64], tau_f: &mut [f64], m1: &mut [f64]) -> Option<f64> {
    match b.len() {
        1 => force_one_n(b, w, k, tau_f, m1, 1),
        2 => force_one_n(b, w, k, tau_f, m1, 2),
        3 => force_one_n(b, w, k, tau_f, m1, 3),
        4 => force_one_n(b, w, k, tau_f, m1, 4),
        5 => force_one_n(b, w, k, tau_f, m1, 5),
        6 => force_one_n(b, w, k, tau_f, m1, 6),
        7 => force_one_n(b, w, k, tau_f, m1, 7),
        8 => force_one_n(b, w, k, tau_f, m1, 8),
        s => force_one_n(b, w, k, tau_f, m1, s),
    }
}

/// [`force_one`] with s entries in b (a constant where inlined).
#[inline(always)]
fn force_one_n(
    b: &[f64],
    w: f64,
    k: &mut [f64],
    tau_f: &mut [f64],
    m1: &mut [f64],
    s: usize,
) -> Option<f64> {
    let (b, k) = (b.get(..s)?, k.get_mut(..s)?);
    let (tau_f, m1) = (tau_f.get_mut(..s)?, m1.get_mut(..s * s)?);
    let g = b.iter().fold(0.0, |acc, x| acc + x * x);
    if !(g > 0.0) {
        return None;
    }
    for (k, b) in k.iter_mut().zip(b) {
        *k = b / g;
    }
    for (t, k) in tau_f.iter_mut().zip(&*k) {
        *t = 0.0 + k * w;
    }
    // Index loops: with s a constant they unroll (iterator chains here did not).
    for j in 0..s {
        for i in 0..s {
            let identity = if i == j { 1.0 } else { 0.0 };
            m1[i + j * s] = identity - (0.0 + b[i] * k[j]);
        }
    }
    Some(g)
}

/// The paper form's task terms for s = S, in registers: `τ += M₁(M₁Δτ₁) + M₁(Δτ₂ − M₁(M₁Δτ₂))`
/// with M₁ column-major S × S. Each product sums over the columns in increasing order from 0,
/// as `gemv` does, and `gemv`'s `β y + α d` with β = 1, α = ±1 is `y ± d` exactly: the same
/// bits. `None` when the sizes do not fit.
fn paper_fixed<const S: usize>(m1: &[f64], tau: &mut [f64], d1: &[f64], d2: &[f64]) -> Option<()> {
    let m1 = m1.get(..S * S)?;
    let tau: &mut [f64; S] = tau.try_into().ok()?;
    let d1: &[f64; S] = d1.try_into().ok()?;
    let d2: &[f64; S] = d2.try_into().ok()?;
    let mv = |x: &[f64; S]| {
        let mut acc = [0.0; S];
        for j in 0..S {
            for i in 0..S {
                acc[i] += m1[i + j * S] * x[j];
            }
        }
        acc
    };
    let u1 = mv(&mv(d1)); // M₁ M₁⁺ Δτ₁
    let m = mv(&mv(d2)); // M₁⁺(M₁ Δτ₂)
    let mut t2 = [0.0; S]; // M₂ Δτ₂ = Δτ₂ − M₁⁺(M₁ Δτ₂)
    for i in 0..S {
        t2[i] = d2[i] - m[i];
    }
    let u2 = mv(&t2); // M₁ M₂ Δτ₂ (= 0 up to rounding)
    for i in 0..S {
        tau[i] += u1[i];
    }
    for i in 0..S {
        tau[i] += u2[i];
    }
    Some(())
}

/// Most rows [`schur_fixed`] takes (pc + m_tot).
const SCHUR_ROWS: usize = 8;

/// The fixed-size path of `task_manipulability` for s = S: the rows of the closed contacts'
/// J_c (column-major p × S in `jcs`), then the tasks' rows, gathered into
/// `w.r`, then [`schur_fixed`]. `None` when the sizes do not fit.
#[inline(always)]
fn manipulability_fixed<const S: usize>(
    jcs: &[f64],
    p: usize,
    modes: &[crate::contact::ContactMode],
    tasks: &[Task],
    w: &mut SchurWork,
    sg: &mut DMatrix<f64>,
) -> Option<bool> {
    let jcs = jcs.get(..p * S)?;
    let mut n = 0;
    for (c, mode) in modes.iter().enumerate().take(p) {
        if mode.is_closed() {
            let row = w.r.get_mut(n)?;
            for j in 0..S {
                row[j] = jcs[c + j * p];
            }
            n += 1;
        }
    }
    let pc = n;
    for t in tasks {
        let m = t.dim();
        let js = t.js.as_slice().get(..m * S)?;
        for k in 0..m {
            let row = w.r.get_mut(n)?;
            for j in 0..S {
                row[j] = js[k + j * m];
            }
            n += 1;
        }
    }
    schur_fixed::<S>(w, n, pc, p > 0, sg)
}

/// [`schur_general`] for rows of length S (row i in `w.r[i][..S]`) and n ≤ [`SCHUR_ROWS`]
/// rows, in fixed-size arrays: the same sums in the same order. `None` when the sizes do not
/// fit.
fn schur_fixed<const S: usize>(
    w: &mut SchurWork,
    n: usize,
    pc: usize,
    constrained: bool,
    sg: &mut DMatrix<f64>,
) -> Option<bool> {
    match n {
        1 => schur_n::<S, 1>(w, pc, constrained, sg),
        2 => schur_n::<S, 2>(w, pc, constrained, sg),
        3 => schur_n::<S, 3>(w, pc, constrained, sg),
        4 => schur_n::<S, 4>(w, pc, constrained, sg),
        5 => schur_n::<S, 5>(w, pc, constrained, sg),
        6 => schur_n::<S, 6>(w, pc, constrained, sg),
        7 => schur_n::<S, 7>(w, pc, constrained, sg),
        8 => schur_n::<S, 8>(w, pc, constrained, sg),
        _ => None,
    }
}

/// [`schur_fixed`] for N rows: the loops over the rows unroll too (those over the pc contact
/// rows stop at pc).
fn schur_n<const S: usize, const N: usize>(
    w: &mut SchurWork,
    pc: usize,
    constrained: bool,
    sg: &mut DMatrix<f64>,
) -> Option<bool> {
    if N > SCHUR_ROWS || S > SCHUR_ROWS || pc > N || sg.shape() != (N - pc, N - pc) {
        return None;
    }
    let (r, g) = (&w.r, &mut w.g);
    for i in 0..N {
        for k in 0..i + 1 {
            let mut d = 0.0;
            for l in 0..S {
                d += r[i][l] * r[k][l];
            }
            g[i][k] = d;
        }
    }
    for c in 0..N {
        if c >= pc {
            break;
        }
        let d = g[c][c] - (0..c).map(|k| g[c][k] * g[c][k]).sum::<f64>();
        if !(d > 0.0) {
            return Some(false);
        }
        let l = d.sqrt();
        g[c][c] = l;
        for rr in c + 1..N {
            if rr >= pc {
                break;
            }
            g[rr][c] = (g[rr][c] - (0..c).map(|k| g[rr][k] * g[c][k]).sum::<f64>()) / l;
        }
    }
    for t in 0..N {
        if t < pc {
            continue;
        }
        for rr in 0..N {
            if rr >= pc {
                break;
            }
            let v = g[t][rr] - (0..rr).map(|k| g[rr][k] * g[t][k]).sum::<f64>();
            g[t][rr] = v / g[rr][rr];
        }
    }
    let mtot = N - pc;
    let sgs = sg.as_mut_slice();
    for tx in 0..N {
        if tx < pc {
            continue;
        }
        for ty in 0..tx + 1 {
            if ty < pc {
                continue;
            }
            let mut v = g[tx][ty];
            if constrained {
                v -= (0..pc).map(|k| g[tx][k] * g[ty][k]).sum::<f64>();
            }
            let (x, y) = (tx - pc, ty - pc);
            sgs[x + y * mtot] = v;
            sgs[y + x * mtot] = v;
        }
    }
    Some(true)
}

/// `J P Jᵀ = J Jᵀ − (L⁻¹Vᵀ)ᵀ(L⁻¹Vᵀ)` into `sg` (m_tot × m_tot) from the contiguous rows
/// (length s) of the pc closed contacts' J_c, then of J: their lower Gram matrix into `g`
/// (n × n, row-major), `G = J_c J_cᵀ = L Lᵀ` in place on its leading pc block, `L⁻¹Vᵀ` in
/// place of `V = J J_cᵀ`. `false` when a pivot of G is not positive. Without contacts
/// (`constrained` false) `J Jᵀ` itself.
fn schur_general(
    rows: &[f64],
    s: usize,
    pc: usize,
    constrained: bool,
    g: &mut [f64],
    sg: &mut DMatrix<f64>,
) -> bool {
    let n = rows.len() / s.max(1);
    for (i, ri) in rows.chunks_exact(s).enumerate() {
        for (k, rk) in rows.chunks_exact(s).take(i + 1).enumerate() {
            g[i * n + k] = dot(ri, rk);
        }
    }
    // G = L Lᵀ in place, then L⁻¹Vᵀ in place of V and J P Jᵀ = J Jᵀ − (L⁻¹Vᵀ)ᵀ(L⁻¹Vᵀ).
    for c in 0..pc {
        let d = g[c * n + c] - (0..c).map(|k| g[c * n + k] * g[c * n + k]).sum::<f64>();
        if !(d > 0.0) {
            return false;
        }
        let l = d.sqrt();
        g[c * n + c] = l;
        for r in c + 1..pc {
            g[r * n + c] =
                (g[r * n + c] - (0..c).map(|k| g[r * n + k] * g[c * n + k]).sum::<f64>()) / l;
        }
    }
    for t in pc..n {
        for r in 0..pc {
            let v = g[t * n + r] - (0..r).map(|k| g[r * n + k] * g[t * n + k]).sum::<f64>();
            g[t * n + r] = v / g[r * n + r];
        }
    }
    for x in 0..n - pc {
        for y in 0..=x {
            let (tx, ty) = (pc + x, pc + y);
            let mut v = g[tx * n + ty];
            if constrained {
                v -= (0..pc).map(|r| g[tx * n + r] * g[ty * n + r]).sum::<f64>();
            }
            sg[(x, y)] = v;
            sg[(y, x)] = v;
        }
    }
    true
}

/// The controller's telemetry: per task its target r_d (3) and error |S(r_d − r)|, then per
/// task σ_min of B_k, the task manipulability, f_nd per force-controlled contact, the active
/// phase (with phases), per force-controlled contact whether its force task is on and its
/// tangential margin, and τ (s).
fn telemetry_channels(
    system: &BracedSystem,
    tasks: &[Task],
    nf: usize,
    with_phases: bool,
    with_posture: bool,
) -> (Vec<TelemetryChannel>, Vec<Source>) {
    let mut channels = Vec::new();
    let mut sources = Vec::new();
    let mut declare = |name: String, width: usize, meaning: Meaning, source: Source| {
        channels.push(TelemetryChannel::new(name, width, meaning));
        sources.push(source);
    };
    // A task's channels are named by its point (`<point>_orientation` for an orientation
    // task), with the task's index where two tasks of the same kind share a point
    // (`hand_0_error`, `hand_1_error`), so that every column name is unique.
    let label = |k: usize, t: &Task| {
        let shared = tasks
            .iter()
            .filter(|o| o.name == t.name && o.is_orientation() == t.is_orientation())
            .count()
            > 1;
        let stem = if t.is_orientation() {
            format!("{}_orientation", t.name)
        } else {
            t.name.clone()
        };
        if shared { format!("{stem}_{k}") } else { stem }
    };
    for (k, t) in tasks.iter().enumerate() {
        let point = || t.name.clone();
        let label = label(k, t);
        if t.is_orientation() {
            // log R_d (rad, width 3) and |S e_R| (rad).
            declare(
                format!("{label}_target"),
                3,
                Meaning::Other,
                Source::Target(k),
            );
            declare(
                format!("{label}_error"),
                1,
                Meaning::Other,
                Source::Error(k),
            );
            continue;
        }
        declare(
            format!("{label}_target"),
            3,
            Meaning::TaskTarget { point: point() },
            Source::Target(k),
        );
        declare(
            format!("{label}_error"),
            1,
            Meaning::TaskError { point: point() },
            Source::Error(k),
        );
    }
    for (k, t) in tasks.iter().enumerate() {
        declare(
            format!("{}_sigma", label(k, t)),
            1,
            Meaning::TaskSingularValue {
                point: t.name.clone(),
            },
            Source::Sigma(k),
        );
    }
    if with_posture {
        declare(
            "posture_error".into(),
            1,
            Meaning::Other,
            Source::PostureError,
        );
    }
    declare(
        "task_manipulability".into(),
        1,
        Meaning::TaskManipulability,
        Source::Manipulability,
    );
    let controlled = &system.contacts()[..nf];
    for (c, contact) in controlled.iter().enumerate() {
        declare(
            format!("f_nd_{}", contact.name()),
            1,
            Meaning::ForceTarget {
                contact: contact.name().to_string(),
            },
            Source::ForceTarget(c),
        );
    }
    if with_phases {
        declare("phase".into(), 1, Meaning::Phase, Source::Phase);
    }
    for (c, contact) in controlled.iter().enumerate() {
        let contact = || contact.name().to_string();
        declare(
            format!("force_on_{}", contact()),
            1,
            Meaning::ForceTaskOn { contact: contact() },
            Source::ForceOn(c),
        );
    }
    declare(
        "tau_cmd".into(),
        system.dof(),
        Meaning::JointTorque,
        Source::Torque,
    );
    (channels, sources)
}

/// Damped least squares on one task's terms: the Gram matrix `BBᵀ + λ²` with λ² from σ_min of
/// B (see the module docs), and `X = (BBᵀ + λ²)⁻¹ B`. Returns (σ_min, λ²).
fn damped_solve(
    tt: &mut TaskTerms,
    dls: &DampedLeastSquares,
    sc: &mut Scratch,
    name: &str,
) -> Result<(f64, f64)> {
    let m = tt.gram.nrows();
    mul_abt(&mut tt.gram, &tt.b, &tt.b);
    let smin = smallest_eigenvalue(&tt.gram, &mut sc.eig, &mut sc.stack)
        .max(0.0)
        .sqrt();
    let l2 = damping(smin, dls);
    add_damping(tt.gram.as_mut_slice(), m, l2);
    if !spd_solve(
        &tt.gram,
        &mut tt.gram_dense,
        &mut sc.stack,
        &tt.b,
        &mut tt.x,
    ) {
        return Err(not_positive_definite(name));
    }
    Ok((smin, l2))
}

/// The error of a task whose damped Gram matrix is not positive definite.
fn not_positive_definite(name: &str) -> Error {
    Error::invalid_parameter(
        "controller",
        format!("the Gram matrix of task {name:?} is not positive definite"),
    )
}

/// The damping λ² for σ_min (see the module docs).
#[inline(always)]
fn damping(smin: f64, dls: &DampedLeastSquares) -> f64 {
    let (lmax, eps) = (dls.lambda_max, dls.threshold);
    if smin < eps && eps > 0.0 {
        lmax * lmax * (1.0 - (smin / eps).powi(2))
    } else {
        0.0
    }
}

/// Adds `max(λ², floor)` to the diagonal of the m × m Gram matrix `g` (column-major).
#[inline(always)]
fn add_damping(g: &mut [f64], m: usize, l2: f64) {
    // Without damping a vanishing task map would make the Gram matrix singular; a
    // round-off-sized floor keeps the factorization defined without changing the result.
    let amax = g.iter().fold(0.0, |m: f64, x| m.max(x.abs()));
    let floor = f64::EPSILON * (1.0 + amax);
    for d in g.iter_mut().step_by(m + 1) {
        *d += l2.max(floor);
    }
}

/// What a task adds to the torque in [`task_fixed`]: the priority form's `N (SJ)ᵀ f` with the
/// task force f (m), or the inverse-dynamics form's `Xᵀ y`, `y = ẍ_d − S J q̈₀ − A τ` from the
/// desired task acceleration minus the drift ẍ_d (m) and q̈₀ (s).
enum TaskInput<'a> {
    Force(&'a [f64]),
    Acceleration(&'a [f64], &'a [f64]),
}

/// Calls [`task_fixed`]`::<S, M>` for s ≤ 8 joints and m ≤ 2 task rows (`Some` of its result),
/// `None` otherwise.
macro_rules! task_fixed_dispatch {
    ($s:expr, $m:expr, ($($arg:expr),*)) => {
        match ($s, $m) {
            (1, 1) => Some(task_fixed::<1, 1>($($arg),*)),
            (2, 1) => Some(task_fixed::<2, 1>($($arg),*)),
            (3, 1) => Some(task_fixed::<3, 1>($($arg),*)),
            (4, 1) => Some(task_fixed::<4, 1>($($arg),*)),
            (5, 1) => Some(task_fixed::<5, 1>($($arg),*)),
            (6, 1) => Some(task_fixed::<6, 1>($($arg),*)),
            (7, 1) => Some(task_fixed::<7, 1>($($arg),*)),
            (8, 1) => Some(task_fixed::<8, 1>($($arg),*)),
            (1, 2) => Some(task_fixed::<1, 2>($($arg),*)),
            (2, 2) => Some(task_fixed::<2, 2>($($arg),*)),
            (3, 2) => Some(task_fixed::<3, 2>($($arg),*)),
            (4, 2) => Some(task_fixed::<4, 2>($($arg),*)),
            (5, 2) => Some(task_fixed::<5, 2>($($arg),*)),
            (6, 2) => Some(task_fixed::<6, 2>($($arg),*)),
            (7, 2) => Some(task_fixed::<7, 2>($($arg),*)),
            (8, 2) => Some(task_fixed::<8, 2>($($arg),*)),
            _ => None,
        }
    };
}
use task_fixed_dispatch;

/// One task of the prioritized forms with S joints and M ≤ 2 task rows: `A = S J Q` (`js` M × S,
/// `q_map` S × S), `B = A N` (`nproj` S × S), the Gram `BBᵀ`, σ_min, λ² and the floor of
/// [`damped_solve`], `X = (BBᵀ + λ²)⁻¹B` (closed form: a division for M = 1, [`spd_solve_2`]),
/// the torque update of `input` and `N ← N − BᵀX`, with the operations of the general
/// products (`mul_ab`, `mul_abt`, `smallest_eigenvalue`, `gemv`, `gemv_tr`, `sub_atb`) in their
/// order, on arrays in registers: the same result to the bit. Returns (σ_min, λ²), `None` when
/// the damped Gram matrix is not positive definite (τ and N then unchanged).
#[inline(never)]
fn task_fixed<const S: usize, const M: usize>(
    js: &[f64],
    q_map: &[f64],
    nproj: &mut [f64],
    tau: &mut [f64],
    dls: &DampedLeastSquares,
    input: TaskInput<'_>,
) -> Option<(f64, f64)> {
    let mut a = [[0.0; M]; S];
    mul_ab_mk::<M, S>(a.as_flattened_mut(), js, q_map);
    let mut b = [[0.0; M]; S];
    mul_ab_mk::<M, S>(b.as_flattened_mut(), a.as_flattened(), nproj);
    let mut g = [[0.0; M]; M];
    mul_abt_n::<M>(g.as_flattened_mut(), b.as_flattened(), b.as_flattened(), M);
    let ev = match *g.as_flattened() {
        [g00] => g00,
        // smallest_eigenvalue's closed form, g₀₁ at column-major index 2.
        [a, _, b, c] => 0.5 * (a + c) - (0.25 * (a - c) * (a - c) + b * b).sqrt(),
        _ => return None,
    };
    let smin = ev.max(0.0).sqrt();
    let l2 = damping(smin, dls);
    add_damping(g.as_flattened_mut(), M, l2);
    let mut x = [[0.0; M]; S];
    match *g.as_flattened() {
        [g00] => {
            if !(g00 > 0.0) {
                return None;
            }
            for (x, b) in x.as_flattened_mut().iter_mut().zip(b.as_flattened()) {
                *x = b / g00;
            }
        }
        _ => {
            if !spd_solve_2(g.as_flattened(), b.as_flattened(), x.as_flattened_mut()) {
                return None;
            }
        }
    }
    match input {
        TaskInput::Force(f) => {
            let mut dtau = [0.0; S];
            gemv_tr_kn::<M, S>(&mut dtau, 1.0, js, f, 0.0);
            gemv_mn::<S, S>(tau, 1.0, nproj, &dtau, 1.0);
        }
        TaskInput::Acceleration(yd, qdd0) => {
            let mut y = [0.0; M];
            y.copy_from_slice(yd.get(..M)?);
            gemv_mn::<M, S>(&mut y, -1.0, js, qdd0, 1.0);
            gemv_mn::<M, S>(&mut y, -1.0, a.as_flattened(), tau, 1.0);
            gemv_tr_kn::<M, S>(tau, 1.0, x.as_flattened(), &y, 1.0);
        }
    }
    sub_atb_km::<M, S>(nproj, b.as_flattened(), x.as_flattened());
    Some((smin, l2))
}

/// `x = g⁻¹ b` for a symmetric positive definite g (n × n; b, x: n × c) by its Cholesky
/// factor (`dense` and `stack` for n > 8); for n = 1, the division itself (one contact, one
/// task row: no factor to build). Returns `false` when g is not positive definite.
fn spd_solve(
    g: &DMatrix<f64>,
    dense: &mut DMatrix<f64>,
    stack: &mut MemBuffer,
    b: &DMatrix<f64>,
    x: &mut DMatrix<f64>,
) -> bool {
    if g.nrows() == 1 {
        let g = g[(0, 0)];
        if !(g > 0.0) {
            return false;
        }
        for (x, b) in x.as_mut_slice().iter_mut().zip(b.as_slice()) {
            *x = b / g;
        }
        return true;
    }
    if g.nrows() == 2 {
        return spd_solve_2(g.as_slice(), b.as_slice(), x.as_mut_slice());
    }
    let Some(f) = SpdFactor::factor(g, dense, stack) else {
        return false;
    };
    x.copy_from(b);
    f.solve_mut(dense, x, stack);
    true
}

/// [`spd_solve`] for a 2 × 2 `g` (column-major), in closed form with the operations of the
/// fixed-size Cholesky factor and its two triangular solves, in their order (the same result to
/// the bit): `l₀₀ = √g₀₀`, `l₁₀ = g₁₀/l₀₀`, `l₁₁ = √(g₁₁ − l₁₀²)`, then per column of b
/// `y₀ = b₀/l₀₀`, `y₁ = (b₁ − y₀l₁₀)/l₁₁`, `x₁ = y₁/l₁₁`, `x₀ = (y₀ − l₁₀x₁)/l₀₀`.
fn spd_solve_2(g: &[f64], b: &[f64], x: &mut [f64]) -> bool {
    let [g00, g10, _, g11] = g else {
        return false;
    };
    if !(*g00 > 0.0) {
        return false;
    }
    let l00 = g00.sqrt();
    let l10 = g10 / l00;
    let d = g11 - l10 * l10;
    if !(d > 0.0) {
        return false;
    }
    let l11 = d.sqrt();
    for (x, b) in x.chunks_exact_mut(2).zip(b.chunks_exact(2)) {
        let y0 = b[0] / l00;
        let y1 = (b[1] - y0 * l10) / l11;
        let x1 = y1 / l11;
        x[0] = (y0 - l10 * x1) / l00;
        x[1] = x1;
    }
    true
}

impl Controller for BracingController {
    fn control(
        &mut self,
        state: &State<'_>,
        ctx: &mut ControlContext<'_>,
        u: &mut [f64],
    ) -> Result<()> {
        for t in &mut self.tasks[..self.n_user] {
            t.update(state.t, ctx)?;
        }
        if let Some(p) = &mut self.posture {
            p.update(state);
        }
        self.phase_part(state.t, ctx)?;
        self.force_part(ctx)?;
        match self.form {
            BracingForm::Paper => self.paper(ctx),
            BracingForm::Priority | BracingForm::InverseDynamics => self.prioritized(state, ctx)?,
        }
        self.motor.convert(
            ctx.system(),
            state.t,
            state.qd,
            state.current,
            self.tau.as_slice(),
            u,
        )
    }

    fn desired_current(&self) -> Option<&[f64]> {
        Some(self.motor.desired_current())
    }

    fn telemetry_channels(&self) -> Vec<TelemetryChannel> {
        self.channels.clone()
    }

    fn telemetry_names(&self) -> Vec<String> {
        telemetry::column_names(&self.channels)
    }

    fn telemetry(&mut self, ctx: &mut ControlContext<'_>, out: &mut [f64]) {
        self.manipulability.value = self.task_manipulability(ctx);
        for &(source, offset, width) in &self.sources {
            let out = &mut out[offset..offset + width];
            match source {
                Source::Target(t) => out.copy_from_slice(self.tasks[t].target.as_slice()),
                Source::Error(t) => out[0] = self.tasks[t].error_norm(),
                Source::PostureError => {
                    out[0] = self.posture.as_ref().map_or(f64::NAN, |p| p.error)
                }
                Source::Sigma(t) => out[0] = self.sigma[t],
                Source::Manipulability => out[0] = self.manipulability.value,
                Source::ForceTarget(i) => {
                    out[0] = if self.on[i] { self.f_cmd[i] } else { f64::NAN }
                }
                Source::ForceOn(i) => out[0] = if self.on[i] { 1.0 } else { 0.0 },
                Source::Phase => out[0] = self.phases.index_value(),
                Source::Torque => out.copy_from_slice(self.tau.as_slice()),
            }
        }
    }
}

impl std::fmt::Debug for BracingController {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("BracingController")
            .field("form", &self.form)
            .field("force_target", &self.f_nd.as_slice())
            .field(
                "tasks",
                &self.tasks.iter().map(|t| &t.name).collect::<Vec<_>>(),
            )
            .field("feedforward", &self.feedforward)
            .finish_non_exhaustive()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::contact::ContactMode;
    use crate::model::PAPER_INITIAL_Q;
    use crate::sim::{ControllerSpec, Scenario};

    /// The fixed-size Schur complement of the task manipulability is the general one to the
    /// bit, with and without closed contacts, and both agree with `J P Jᵀ` from a projector
    /// built by nalgebra (P = I − J_cᵀ(J_c J_cᵀ)⁻¹J_c).
    #[test]
    fn schur_fixed_matches_schur_general_and_the_projector() {
        let s = 4;
        for pc in 0..3 {
            for mtot in 1..4 {
                let n = pc + mtot;
                let rows: Vec<f64> = (0..n * s)
                    .map(|i| ((i * 7 + pc * 3 + mtot) as f64 * 0.61).sin())
                    .collect();
                let (mut a, mut b) = (DMatrix::zeros(mtot, mtot), DMatrix::zeros(mtot, mtot));
                let mut g = vec![0.0; n * n];
                let mut w = SchurWork::new();
                for (dst, src) in w.r.iter_mut().zip(rows.chunks_exact(s)) {
                    dst[..s].copy_from_slice(src);
                }
                assert_eq!(schur_fixed::<4>(&mut w, n, pc, pc > 0, &mut a), Some(true));
                assert!(schur_general(&rows, s, pc, pc > 0, &mut g, &mut b));
                for (x, y) in a.iter().zip(b.iter()) {
                    assert_eq!(x.to_bits(), y.to_bits(), "pc = {pc}, m = {mtot}");
                }
                let all = DMatrix::from_row_slice(n, s, &rows);
                let jc = all.rows(0, pc).into_owned();
                let j = all.rows(pc, mtot).into_owned();
                let proj = if pc > 0 {
                    let g = &jc * jc.transpose();
                    DMatrix::identity(s, s) - jc.transpose() * g.try_inverse().unwrap() * &jc
                } else {
                    DMatrix::identity(s, s)
                };
                let want = &j * proj * j.transpose();
                assert!((&a - want).amax() < 1e-12, "pc = {pc}, m = {mtot}");
            }
        }
    }

    /// The closed-form 2 × 2 solve gives SpdFactor's result to the bit, and refuses the
    /// matrices the factor refuses.
    #[test]
    fn spd_solve_2_matches_the_cholesky_factor_to_the_bit() {
        let mut stack = MemBuffer::new(StackReq::EMPTY);
        let mut dense = DMatrix::zeros(2, 2);
        for i in 0..200 {
            let t = i as f64;
            let a = DMatrix::from_row_slice(
                2,
                2,
                &[
                    (0.3 * t).sin() * 3.0,
                    (0.7 * t).cos(),
                    (1.1 * t).sin(),
                    1.5 + (0.2 * t).cos(),
                ],
            );
            let g = &a * a.transpose() + DMatrix::identity(2, 2) * (1e-3 * t);
            let b = DMatrix::from_fn(2, 4, |r, c| ((r * 5 + c) as f64 + 0.1 * t).sin());
            let mut want = b.clone();
            let factor = SpdFactor::factor(&g, &mut dense, &mut stack);
            let mut got = DMatrix::zeros(2, 4);
            let ok = spd_solve_2(g.as_slice(), b.as_slice(), got.as_mut_slice());
            assert_eq!(ok, factor.is_some(), "case {i}");
            if let Some(f) = factor {
                f.solve_mut(&dense, &mut want, &mut stack);
                for (x, y) in got.iter().zip(want.iter()) {
                    assert_eq!(x.to_bits(), y.to_bits(), "case {i}: {got} vs {want}");
                }
            }
        }
        let not_pd = [1.0, 2.0, 2.0, 1.0];
        let mut x = [0.0; 2];
        assert!(!spd_solve_2(&not_pd, &[1.0, 1.0], &mut x));
        assert!(!spd_solve_2(&[0.0, 0.0, 0.0, 1.0], &[1.0, 1.0], &mut x));
    }

    /// The closed-form force part of one contact is the general path's products to the bit
    /// (mul_abt, spd_solve, gemv_tr, sub_atb on the identity), for s = 1..=9.
    #[test]
    fn force_one_matches_the_general_products_to_the_bit() {
        let mut stack = MemBuffer::new(StackReq::EMPTY);
        for s in 1..=9 {
            for case in 0..20 {
                let t = (case * 13 + s) as f64;
                let bt = DMatrix::from_fn(1, s, |_, j| ((j as f64 + 0.3) * 0.7 + t).sin() * 2.0);
                let w = (0.37 * t).cos() * 40.0;
                let (mut gb, mut dense) = (DMatrix::zeros(1, 1), DMatrix::zeros(1, 1));
                let mut kmat = DMatrix::zeros(1, s);
                mul_abt(&mut gb, &bt, &bt);
                assert!(spd_solve(&gb, &mut dense, &mut stack, &bt, &mut kmat));
                let mut tau_f = DVector::zeros(s);
                gemv_tr(&mut tau_f, 1.0, &kmat, &[w], 0.0);
                let mut m1 = DMatrix::<f64>::identity(s, s);
                sub_atb(&mut m1, &bt, &kmat);
                let (mut k, mut tf) = (vec![0.0; s], vec![0.0; s]);
                let mut m = DMatrix::<f64>::identity(s, s);
                let g = force_one(bt.as_slice(), w, &mut k, &mut tf, m.as_mut_slice());
                assert_eq!(g.map(f64::to_bits), Some(gb[(0, 0)].to_bits()));
                let bits = |x: &[f64]| x.iter().map(|v| v.to_bits()).collect::<Vec<_>>();
                assert_eq!(bits(&k), bits(kmat.as_slice()), "s = {s}");
                assert_eq!(bits(&tf), bits(tau_f.as_slice()), "s = {s}");
                assert_eq!(bits(m.as_slice()), bits(m1.as_slice()), "s = {s}");
            }
        }
        let mut x = [0.0; 2];
        assert_eq!(
            force_one(&[0.0, 0.0], 1.0, &mut x.clone(), &mut x, &mut [0.0; 4]),
            None
        );
    }

    /// The prioritized forms' fixed-size task step (task_fixed) is the general sequence
    /// (mul_ab twice, damped_solve, gemv/gemv_tr, sub_atb) to the bit, for S = 1..=8, M = 1, 2,
    /// both torque updates, undamped and damped tasks (σ_min below and above ε), and fails
    /// where the general Gram matrix is not positive definite.
    #[test]
    fn task_fixed_matches_the_general_sequence_to_the_bit() {
        fn check<const S: usize, const M: usize>() {
            let bits = |x: &[f64]| x.iter().map(|v| v.to_bits()).collect::<Vec<_>>();
            for case in 0..24 {
                let t = (case * 17 + S * 5 + M) as f64;
                // case % 3 == 0: the task rows nearly parallel (damped for M = 2), else generic;
                // case % 4 == 0 on M = 1: rows of order 0.1 (σ_min < ε: damped).
                let scale = if M == 1 && case % 4 == 0 { 0.05 } else { 1.5 };
                let js = DMatrix::from_fn(M, S, |i, j| {
                    let i = if case % 3 == 0 { 0 } else { i };
                    ((i * 5 + j * 3) as f64 * 0.61 + t).sin() * scale + i as f64 * 1e-3
                });
                let q_map = DMatrix::from_fn(S, S, |i, j| {
                    ((i * 7 + j * 11) as f64 * 0.29 + 0.3 * t).cos()
                        + if i == j { 2.0 } else { 0.0 }
                });
                let n0 = DMatrix::from_fn(S, S, |i, j| {
                    ((i + j) as f64 * 0.43 + t).sin() * 0.3 + if i == j { 1.0 } else { 0.0 }
                });
                let tau0 = DVector::from_fn(S, |i, _| ((i as f64) * 1.3 + t).cos() * 5.0);
                let v: Vec<f64> = (0..M).map(|i| ((i as f64) * 2.1 + t).sin() * 7.0).collect();
                let qdd0 = DVector::from_fn(S, |i, _| ((i as f64) * 0.9 - t).sin() * 3.0);
                let dls = DampedLeastSquares::default();
                for inverse_dynamics in [false, true] {
                    // The general sequence of `prioritized`.
                    let mut tt = TaskTerms::new(M, S);
                    let mut sc = Scratch {
                        tmp: DVector::zeros(S),
                        m1_dtau: DVector::zeros(S),
                        w: Vec::new(),
                        eig: vec![0.0; M],
                        stack: MemBuffer::new(StackReq::EMPTY),
                    };
                    let (mut nproj, mut tau) = (n0.clone(), tau0.clone());
                    mul_ab(&mut tt.a, &js, &q_map);
                    mul_ab(&mut tt.b, &tt.a, &nproj);
                    let want = damped_solve(&mut tt, &dls, &mut sc, "t").ok();
                    if want.is_some() {
                        if inverse_dynamics {
                            tt.y.as_mut_slice().copy_from_slice(&v);
                            gemv(&mut tt.y, -1.0, &js, qdd0.as_slice(), 1.0);
                            gemv(&mut tt.y, -1.0, &tt.a, tau.as_slice(), 1.0);
                            gemv_tr(&mut tau, 1.0, &tt.x, tt.y.as_slice(), 1.0);
                        } else {
                            let mut dtau = DVector::zeros(S);
                            gemv_tr(&mut dtau, 1.0, &js, &v, 0.0);
                            gemv(&mut tau, 1.0, &nproj, dtau.as_slice(), 1.0);
                        }
                        sub_atb(&mut nproj, &tt.b, &tt.x);
                    }
                    let (mut n, mut tf) = (n0.clone(), tau0.clone());
                    let input = if inverse_dynamics {
                        TaskInput::Acceleration(&v, qdd0.as_slice())
                    } else {
                        TaskInput::Force(&v)
                    };
                    let got = task_fixed::<S, M>(
                        js.as_slice(),
                        q_map.as_slice(),
                        n.as_mut_slice(),
                        tf.as_mut_slice(),
                        &dls,
                        input,
                    );
                    let b2 = |r: Option<(f64, f64)>| r.map(|(a, b)| (a.to_bits(), b.to_bits()));
                    let at = format!("S = {S}, M = {M}, case {case}, id {inverse_dynamics}");
                    assert_eq!(b2(got), b2(want), "{at}");
                    if want.is_some() {
                        assert_eq!(bits(tf.as_slice()), bits(tau.as_slice()), "{at}");
                        assert_eq!(bits(n.as_slice()), bits(nproj.as_slice()), "{at}");
                    }
                }
            }
        }
        fn check_m<const M: usize>() {
            check::<1, M>();
            check::<2, M>();
            check::<3, M>();
            check::<4, M>();
            check::<5, M>();
            check::<6, M>();
            check::<7, M>();
            check::<8, M>();
        }
        check_m::<1>();
        check_m::<2>();
        // Both damped and undamped tasks occur among the cases above.
        let dls = DampedLeastSquares::default();
        for (js, damped) in [([0.05, 0.02, -0.01], true), ([1.0, 0.5, 0.2], false)] {
            let q = DMatrix::<f64>::identity(3, 3);
            let mut n = DMatrix::<f64>::identity(3, 3);
            let mut tau = [0.0; 3];
            let (_, l2) = task_fixed::<3, 1>(
                &js,
                q.as_slice(),
                n.as_mut_slice(),
                &mut tau,
                &dls,
                TaskInput::Force(&[1.0]),
            )
            .unwrap();
            assert_eq!(l2 > 0.0, damped);
        }
        // A NaN task map: not positive definite, None, where the general path returns its error.
        let mut n = DMatrix::<f64>::identity(2, 2);
        let mut tau = [0.0; 2];
        let nan = task_fixed::<2, 2>(
            &[f64::NAN; 4],
            DMatrix::<f64>::identity(2, 2).as_slice(),
            n.as_mut_slice(),
            &mut tau,
            &dls,
            TaskInput::Force(&[1.0, 1.0]),
        );
        assert_eq!(nan, None);
    }

    /// The paper form's fixed-size task terms are the five gemv calls of the general path to
    /// the bit, for S = 1..=8.
    #[test]
    fn paper_fixed_matches_the_gemv_sequence_to_the_bit() {
        fn check<const S: usize>() {
            for case in 0..20 {
                let t = case as f64 * 0.91 + S as f64;
                let m1 = DMatrix::from_fn(S, S, |i, j| ((i * 5 + j * 3) as f64 * 0.43 + t).sin());
                let d1 = DVector::from_fn(S, |i, _| (i as f64 * 1.7 + t).cos() * 3.0);
                let d2 = DVector::from_fn(S, |i, _| (i as f64 * 0.9 - t).sin() * 5.0);
                let tau0 = DVector::from_fn(S, |i, _| (i as f64 + t).cos());
                let (mut tmp, mut m1d) = (DVector::zeros(S), DVector::zeros(S));
                let mut want = tau0.clone();
                gemv(&mut tmp, 1.0, &m1, d1.as_slice(), 0.0);
                gemv(&mut want, 1.0, &m1, tmp.as_slice(), 1.0);
                gemv(&mut m1d, 1.0, &m1, d2.as_slice(), 0.0);
                tmp.copy_from(&d2);
                gemv(&mut tmp, -1.0, &m1, m1d.as_slice(), 1.0);
                gemv(&mut want, 1.0, &m1, tmp.as_slice(), 1.0);
                let mut got = tau0.clone();
                let ok = paper_fixed::<S>(
                    m1.as_slice(),
                    got.as_mut_slice(),
                    d1.as_slice(),
                    d2.as_slice(),
                );
                assert!(ok.is_some());
                for (x, y) in got.iter().zip(want.iter()) {
                    assert_eq!(x.to_bits(), y.to_bits(), "S = {S}, case {case}");
                }
            }
        }
        check::<1>();
        check::<2>();
        check::<3>();
        check::<4>();
        check::<5>();
        check::<6>();
        check::<7>();
        check::<8>();
    }

    /// An open contact (as the core marks it: mode open, zero rows of a and bᵀ) has no force
    /// task: M₁ = I, τ_f = 0, the paper form's torque is the hand task's alone, and the
    /// telemetry says the task is off (f_nd NaN, margin NaN).
    #[test]
    fn an_open_contact_has_no_force_task() {
        let sc = Scenario::paper();
        let system = sc.system().unwrap();
        let ControllerSpec::Bracing(spec) = &sc.controller else {
            unreachable!("the paper scenario has a bracing controller")
        };
        let mut ctl = BracingController::new(&system, spec).unwrap();
        let mut sd = system.create_data();
        let (q, qd, current) = (PAPER_INITIAL_Q, [0.1, -0.2, 0.05, 0.3], [0.0; 4]);
        system.prepare(&mut sd, &q, &qd).unwrap();
        sd.prepared.modes[0] = ContactMode::Open;
        sd.prepared.a[0] = 0.0;
        sd.prepared.bt.row_mut(0).fill(0.0);
        let state = State {
            t: 0.3,
            q: &q,
            qd: &qd,
            current: &current,
        };
        let mut u = [0.0; 4];
        let mut ctx = ControlContext::new(&system, &mut sd);
        ctl.control(&state, &mut ctx, &mut u).unwrap();
        assert_eq!(ctl.force_tasks_on(), &[false]);
        assert_eq!(ctl.force_null_projector(), &DMatrix::<f64>::identity(4, 4));
        assert!(ctl.force.tau_f.iter().all(|&x| x == 0.0));
        let mut hand = DVector::zeros(4);
        ctl.tasks[0].pd_torque(&mut hand);
        assert!((ctl.torque() - &hand).amax() <= 1e-12 * hand.amax());
        let names = ctl.telemetry_names();
        let mut out = vec![0.0; names.len()];
        ctl.telemetry(&mut ctx, &mut out);
        let col = |n: &str| out[names.iter().position(|x| x == n).unwrap()];
        assert!(col("f_nd_elbow_on_table").is_nan());
        assert_eq!(col("force_on_elbow_on_table"), 0.0);
        // Closed again: the force task is back on and f_n = a − bᵀτ = f_nd.
        let mut sd = system.create_data();
        system.prepare(&mut sd, &q, &qd).unwrap();
        let mut ctx = ControlContext::new(&system, &mut sd);
        ctl.control(&state, &mut ctx, &mut u).unwrap();
        assert_eq!(ctl.force_tasks_on(), &[true]);
        let (a, bt) = ctx.reaction_coefficients();
        let f_n = a[0] - (bt * ctl.torque())[0];
        assert!((f_n - 30.0).abs() < 1e-9, "f_n = {f_n}");
    }
}

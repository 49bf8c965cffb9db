//! Work buffers and results of one [`BracedSystem`](super::BracedSystem).

use super::BracedSystem;
use crate::model::Data;
use faer::Par;
use faer::dyn_stack::{MemBuffer, StackReq};
use faer::linalg::{cholesky::llt, lu::partial_pivoting as plu};
use nalgebra::{DMatrix, DVector, Matrix3xX};

/// Preallocated buffers and the results of the last evaluation of a [`BracedSystem`].
///
/// Sizes: s joints, p contacts, n = [`BracedSystem::augmented_dim`].
pub struct SystemData {
    pub(crate) system_id: u64,
    pub(crate) data: Data,
    pub(crate) s: usize,
    pub(crate) p: usize,
    pub(crate) q: DVector<f64>,
    pub(crate) qd: DVector<f64>,
    // Prepared (input-independent) terms.
    pub(crate) mass: DMatrix<f64>,
    pub(crate) chol: DMatrix<f64>,
    pub(crate) factor: crate::linalg::SpdFactor,
    pub(crate) nle: DVector<f64>,
    pub(crate) gravity: DVector<f64>,
    pub(crate) jp: Matrix3xX<f64>,
    pub(crate) jc: DMatrix<f64>,
    pub(crate) jt: DMatrix<f64>,
    pub(crate) w: DMatrix<f64>,
    pub(crate) gamma: DVector<f64>,
    pub(crate) residual: DVector<f64>,
    pub(crate) residual_rate: DVector<f64>,
    pub(crate) sliding_speed: DVector<f64>,
    pub(crate) x: DMatrix<f64>,
    pub(crate) y: DMatrix<f64>,
    pub(crate) mc: DMatrix<f64>,
    pub(crate) mc_lu: DMatrix<f64>,
    pub(crate) mc_perm: Vec<usize>,
    pub(crate) mc_perm_inv: Vec<usize>,
    pub(crate) a: DVector<f64>,
    pub(crate) bt: DMatrix<f64>,
    pub(crate) prepared: bool,
    // Results of the last solve.
    pub(crate) input: DVector<f64>,
    pub(crate) current: DVector<f64>,
    pub(crate) tau: DVector<f64>,
    pub(crate) qdd: DVector<f64>,
    pub(crate) f_n: DVector<f64>,
    pub(crate) f_t: DVector<f64>,
    pub(crate) di_dt: DVector<f64>,
    pub(crate) saturated: Vec<Option<super::Limit>>,
    // General (LU) path.
    pub(crate) aug: DMatrix<f64>,
    pub(crate) aug_rhs: DVector<f64>,
    pub(crate) aug_lu: DMatrix<f64>,
    pub(crate) aug_sol: DVector<f64>,
    pub(crate) aug_perm: Vec<usize>,
    pub(crate) aug_perm_inv: Vec<usize>,
    // Constrained τ → q̈ map (computed on demand).
    pub(crate) minv: DMatrix<f64>,
    pub(crate) cmap: DMatrix<f64>,
    pub(crate) cmap_offset: DVector<f64>,
    pub(crate) cmap_valid: bool,
    pub(crate) stack: MemBuffer,
}

impl std::fmt::Debug for SystemData {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("SystemData")
            .field("dof", &self.s)
            .field("contacts", &self.p)
            .field("prepared", &self.prepared)
            .field("qdd", &self.qdd.as_slice())
            .field("f_n", &self.f_n.as_slice())
            .finish_non_exhaustive()
    }
}

impl SystemData {
    pub(crate) fn new(system: &BracedSystem) -> Self {
        let s = system.dof();
        let p = system.contact_count();
        let n = system.augmented_dim();
        let par = Par::Seq;
        let req = StackReq::any_of(&[
            llt::factor::cholesky_in_place_scratch::<f64>(s, par, Default::default()),
            llt::solve::solve_in_place_scratch::<f64>(s, s.max(p).max(1), par),
            plu::factor::lu_in_place_scratch::<usize, f64>(p, p, par, Default::default()),
            plu::solve::solve_in_place_scratch::<usize, f64>(p, s.max(1), par),
            plu::factor::lu_in_place_scratch::<usize, f64>(n, n, par, Default::default()),
            plu::solve::solve_in_place_scratch::<usize, f64>(n, 1, par),
        ]);
        SystemData {
            system_id: system.id,
            data: system.model().create_data(),
            s,
            p,
            q: DVector::zeros(s),
            qd: DVector::zeros(s),
            mass: DMatrix::zeros(s, s),
            chol: DMatrix::zeros(s, s),
            factor: crate::linalg::SpdFactor::Empty,
            nle: DVector::zeros(s),
            gravity: DVector::zeros(s),
            jp: Matrix3xX::zeros(s),
            jc: DMatrix::zeros(p, s),
            jt: DMatrix::zeros(p, s),
            w: DMatrix::zeros(p, s),
            gamma: DVector::zeros(p),
            residual: DVector::zeros(p),
            residual_rate: DVector::zeros(p),
            sliding_speed: DVector::zeros(p),
            x: DMatrix::zeros(s, p),
            y: DMatrix::zeros(s, p),
            mc: DMatrix::zeros(p, p),
            mc_lu: DMatrix::zeros(p, p),
            mc_perm: vec![0; p],
            mc_perm_inv: vec![0; p],
            a: DVector::zeros(p),
            bt: DMatrix::zeros(p, s),
            prepared: false,
            input: DVector::zeros(s),
            current: DVector::zeros(s),
            tau: DVector::zeros(s),
            qdd: DVector::zeros(s),
            f_n: DVector::zeros(p),
            f_t: DVector::zeros(p),
            di_dt: DVector::zeros(s),
            saturated: vec![None; s],
            aug: DMatrix::zeros(n, n),
            aug_rhs: DVector::zeros(n),
            aug_lu: DMatrix::zeros(n, n),
            aug_sol: DVector::zeros(n),
            aug_perm: vec![0; n],
            aug_perm_inv: vec![0; n],
            minv: DMatrix::zeros(s, s),
            cmap: DMatrix::zeros(s, s),
            cmap_offset: DVector::zeros(s),
            cmap_valid: false,
            stack: MemBuffer::new(req),
        }
    }

    /// The rigid-body work buffers (link poses, velocities, ... of the prepared state).
    pub fn rigid_body(&self) -> &Data {
        &self.data
    }

    /// Joint accelerations q̈ of the last solve (length s).
    pub fn qdd(&self) -> &DVector<f64> {
        &self.qdd
    }

    /// Normal contact forces f_n of the last solve (N, length p; > 0 when the surface pushes).
    pub fn normal_forces(&self) -> &DVector<f64> {
        &self.f_n
    }

    /// Friction force magnitudes f_t = K f_n of the last solve (N, length p), acting against
    /// the sliding direction.
    pub fn friction_forces(&self) -> &DVector<f64> {
        &self.f_t
    }

    /// Current derivatives di/dt of the last solve (A/s, length s; zeros unless voltage mode).
    pub fn current_rates(&self) -> &DVector<f64> {
        &self.di_dt
    }

    /// The joint torque τ applied by the actuators in the last solve (N·m, length s): the input
    /// in torque mode, `K_m i` otherwise.
    pub fn joint_torques(&self) -> &DVector<f64> {
        &self.tau
    }

    /// The input after saturation in the last solve (length s).
    pub fn applied_input(&self) -> &DVector<f64> {
        &self.input
    }

    /// Per joint, the motor limit that clipped the input or held the current in the last
    /// solve (`None` where no limit was active).
    pub fn saturated(&self) -> &[Option<super::Limit>] {
        &self.saturated
    }

    /// Reaction coefficients of the prepared state: `a` (N, length p) and `bᵀ` (p × s) with
    /// `f_n = a − bᵀ τ`.
    pub fn reaction_coefficients(&self) -> (&DVector<f64>, &DMatrix<f64>) {
        (&self.a, &self.bt)
    }

    /// `M̃ = M + J_m` of the prepared state (s × s).
    pub fn mass_matrix(&self) -> &DMatrix<f64> {
        &self.mass
    }

    /// `n = h + g + D̃ q̇` of the prepared state (length s).
    pub fn nonlinear_effects(&self) -> &DVector<f64> {
        &self.nle
    }

    /// Gravity torques g(q) of the prepared state (length s).
    pub fn gravity_torques(&self) -> &DVector<f64> {
        &self.gravity
    }

    /// Contact normal Jacobian J_c (p × s, unit-normal rows).
    pub fn contact_jacobian(&self) -> &DMatrix<f64> {
        &self.jc
    }

    /// Sliding-direction Jacobian J_t (p × s).
    pub fn sliding_jacobian(&self) -> &DMatrix<f64> {
        &self.jt
    }

    /// `W = J_c − K J_t` (p × s): `Wᵀ f_n` is the generalized contact force.
    pub fn contact_force_map(&self) -> &DMatrix<f64> {
        &self.w
    }

    /// Right-hand side γ of the constraints `J_c q̈ = γ` (m/s², length p), Baumgarte included.
    pub fn constraint_drift(&self) -> &DVector<f64> {
        &self.gamma
    }

    /// The contact matrix `m_c = J_c M̃⁻¹ Wᵀ` (p × p).
    pub fn contact_matrix(&self) -> &DMatrix<f64> {
        &self.mc
    }

    /// Constraint residuals `C_i(r_i(q))` of the prepared state (m, length p).
    pub fn constraint_residual(&self) -> &DVector<f64> {
        &self.residual
    }

    /// Constraint velocity residuals `Ċ_i = ∇C_i · ṙ_i` (m/s, length p).
    pub fn constraint_rate(&self) -> &DVector<f64> {
        &self.residual_rate
    }

    /// Sliding speeds |ṙ_t| of the contact points (m/s, length p).
    pub fn sliding_speeds(&self) -> &DVector<f64> {
        &self.sliding_speed
    }

    /// The augmented matrix M* and right-hand side c of the last general solve or
    /// [`BracedSystem::augmented_system`] call (n × n, n).
    pub fn augmented(&self) -> (&DMatrix<f64>, &DVector<f64>) {
        (&self.aug, &self.aug_rhs)
    }
}

//! Work buffers and results of one [`BracedSystem`](super::BracedSystem), in named parts (see
//! [`SystemData`]).

use super::BracedSystem;
use crate::linalg::SpdFactor;
use crate::model::Data;
use faer::Par;
use faer::dyn_stack::{MemBuffer, StackReq};
use faer::linalg::{cholesky::llt, lu::partial_pivoting as plu};
use nalgebra::{DMatrix, DVector, Matrix3xX};

/// The input-independent terms at the prepared state (see the module docs).
pub(crate) struct Prepared {
    /// Whether the last `prepare` succeeded (the terms below describe `(q, qd)`).
    pub(crate) valid: bool,
    pub(crate) q: DVector<f64>,
    pub(crate) qd: DVector<f64>,
    /// M̃ = M + J_m.
    pub(crate) mass: DMatrix<f64>,
    /// Dense storage of M̃'s Cholesky factor (see [`SpdFactor`]).
    pub(crate) chol: DMatrix<f64>,
    pub(crate) factor: SpdFactor,
    /// n = h + g + D̃q̇.
    pub(crate) nle: DVector<f64>,
    pub(crate) gravity: DVector<f64>,
    pub(crate) jc: DMatrix<f64>,
    pub(crate) jt: DMatrix<f64>,
    pub(crate) w: DMatrix<f64>,
    pub(crate) gamma: DVector<f64>,
    pub(crate) residual: DVector<f64>,
    pub(crate) residual_rate: DVector<f64>,
    pub(crate) sliding_speed: DVector<f64>,
    /// X = M̃⁻¹J_cᵀ.
    pub(crate) x: DMatrix<f64>,
    /// Y = M̃⁻¹Wᵀ.
    pub(crate) y: DMatrix<f64>,
    pub(crate) mc: DMatrix<f64>,
    pub(crate) mc_lu: DMatrix<f64>,
    pub(crate) mc_perm: Vec<usize>,
    pub(crate) mc_perm_inv: Vec<usize>,
    pub(crate) a: DVector<f64>,
    pub(crate) bt: DMatrix<f64>,
    /// The mode of each contact at the prepared state.
    pub(crate) modes: Vec<crate::contact::ContactMode>,
    /// The active-set terms (unilateral contacts or Coulomb friction; see [`Active`]).
    pub(crate) active: Active,
}

/// The active-set path (`general`): every contact's three candidate rows, the rows in force
/// under the current modes, and their reaction coefficients. Row index `r` of the "all rows"
/// arrays: `r < p` the normal row of contact r, `p + 2i + k` tangent k of contact i.
pub(crate) struct Active {
    /// Whether this path is used (false: every contact bilateral under the regularized model,
    /// the paper's algebra of the block above, unchanged).
    pub(crate) general: bool,
    /// All candidate constraint rows (3p × s): n̂ᵀJ_p, t̂₁ᵀJ_p, t̂₂ᵀJ_p.
    pub(crate) jall: DMatrix<f64>,
    /// Their right-hand sides (3p): γ_n (Baumgarte included), −t̂ₖ·J̇_p q̇.
    pub(crate) gall: DVector<f64>,
    /// Their velocities J_r q̇ (3p, m/s).
    pub(crate) vall: DVector<f64>,
    /// M̃⁻¹ J_allᵀ (s × 3p).
    pub(crate) xall: DMatrix<f64>,
    /// Tangent basis (t̂₁, t̂₂) of each contact at the prepared state.
    pub(crate) tangents: Vec<[nalgebra::Vector3<f64>; 2]>,
    /// The unit normal each basis was formed for (zero before the first).
    pub(crate) normals: Vec<nalgebra::Vector3<f64>>,
    /// Whether each tangent row (2p) is reachable (kept by the rank test).
    pub(crate) reachable: Vec<bool>,
    /// The friction vector φ_i in tangent coordinates (2p): W_i = J_n,i − Σₖ φ_ik J_t,ik.
    pub(crate) phi: DVector<f64>,
    /// Sliding direction ŝ of each sliding contact in tangent coordinates (2p, unit), used
    /// when the sliding speed is below [`SLIDE_SPEED_FLOOR`](super::active::SLIDE_SPEED_FLOOR).
    pub(crate) slide: DVector<f64>,
    /// The rows in force (indices into the all-rows arrays; length m ≤ 3p).
    pub(crate) rows: Vec<usize>,
    /// m × m work block (3p × 3p storage) and its LU.
    pub(crate) mat: DMatrix<f64>,
    pub(crate) lu: DMatrix<f64>,
    pub(crate) piv: Vec<usize>,
    /// Reaction coefficients of the rows in force: λ = A − Bᵀτ (3p, 3p × s storage).
    pub(crate) ar: DVector<f64>,
    pub(crate) br: DMatrix<f64>,
    /// Tangential coefficients of every contact (2p, 2p × s; zero unless sticking).
    pub(crate) at: DVector<f64>,
    pub(crate) btt: DMatrix<f64>,
    /// LCP work: right-hand side q₀, solution λ, trial modes, candidates.
    pub(crate) q0: DVector<f64>,
    pub(crate) lam: DVector<f64>,
    pub(crate) trial: Vec<crate::contact::ContactMode>,
    pub(crate) candidate: Vec<bool>,
    pub(crate) cand_list: Vec<usize>,
    pub(crate) rhs: DVector<f64>,
    /// Gram matrix J_all M̃⁻¹ J_allᵀ (3p × 3p; filled by the mode selection only).
    pub(crate) gram: DMatrix<f64>,
    /// The gap at which each open contact opened, if below 0 (p, m): touch-down is measured
    /// from it, so that round-off at the opening is not a touch-down.
    pub(crate) gap_ref: DVector<f64>,
    /// The last velocity jump: normal and tangential impulse per contact (p, N·s), Δq̇ (s) and
    /// the kinetic energy it removed (J).
    pub(crate) imp_n: DVector<f64>,
    pub(crate) imp_t: DVector<f64>,
    pub(crate) dqd: DVector<f64>,
    pub(crate) energy_lost: f64,
    /// The kinetic energy removed by every velocity jump since the data was made (J).
    pub(crate) energy_total: f64,
    /// The regularized friction vector K t̂ in tangent coordinates (2p).
    pub(crate) phi_reg: DVector<f64>,
    /// The enumeration: each contact's options, the digit of the trial assignment (p), the
    /// trial sliding directions from rest (2p, tangent coordinates) and the number of
    /// assignments.
    pub(crate) options: Vec<super::active::Options>,
    pub(crate) digit: Vec<u8>,
    pub(crate) dir: DVector<f64>,
    pub(crate) assignments: usize,
    /// The dependences of the dropped tangent rows: their rows, coefficients over the basis
    /// rows (2p × 3p), the basis rows, NᵀDN (2p × 2p) and its pivots, a solve buffer, and
    /// the friction capacity μ_s|λ_n| of each contact (p) that weighs the split.
    pub(crate) dep_rows: Vec<usize>,
    pub(crate) dep_coef: DMatrix<f64>,
    pub(crate) basis_rows: Vec<usize>,
    pub(crate) dep_gram: DMatrix<f64>,
    pub(crate) dep_piv: Vec<usize>,
    pub(crate) dep_x: DVector<f64>,
    pub(crate) split_w: Vec<f64>,
    /// A vector over all rows (3p).
    pub(crate) vrow: DVector<f64>,
    /// Whether only the contacts that need them get rows (a simulation's data): the closed
    /// and bilateral ones and the open ones at rest on their surface (the candidates of a
    /// mode selection; others on demand, e.g. at an impact). The other open contacts get
    /// their gap, its rate, the sliding speed and the point's velocity in the tangent basis
    /// only, and zero rows. Off: every contact's rows (what `prepare` promises).
    pub(crate) lean: bool,
    /// With lean rows, whether the open contacts without rows are left out altogether (their
    /// C, Ċ, speeds as at the last evaluation that formed them): set by the simulation for
    /// the RK4 stages inside a step under zero-order hold, where nothing reads them.
    pub(crate) skip_open: bool,
    /// Whether contact i's rows (J_all, γ, J_c, J_t, W), its columns of M̃⁻¹J_allᵀ, X, Y
    /// and its rank test are formed at the prepared state (p).
    pub(crate) formed: Vec<bool>,
    /// The rows whose coefficients (a, bᵀ or a_t, b_tᵀ) the last factor set (≤ 3p).
    pub(crate) coef_rows: Vec<usize>,
    /// The candidates' rows of the last mode selection (≤ 3p).
    pub(crate) cand_rows: Vec<usize>,
    /// A solve buffer (s).
    pub(crate) col: DVector<f64>,
}

impl Active {
    fn new(s: usize, p: usize, general: bool) -> Self {
        let r = 3 * p;
        Active {
            general,
            jall: DMatrix::zeros(r, s),
            gall: DVector::zeros(r),
            vall: DVector::zeros(r),
            xall: DMatrix::zeros(s, r),
            tangents: vec![[nalgebra::Vector3::zeros(); 2]; p],
            normals: vec![nalgebra::Vector3::zeros(); p],
            reachable: vec![false; 2 * p],
            phi: DVector::zeros(2 * p),
            slide: DVector::zeros(2 * p),
            rows: Vec::with_capacity(r),
            mat: DMatrix::zeros(r, r),
            lu: DMatrix::zeros(r, r),
            piv: vec![0; r],
            ar: DVector::zeros(r),
            br: DMatrix::zeros(r, s),
            at: DVector::zeros(2 * p),
            btt: DMatrix::zeros(2 * p, s),
            q0: DVector::zeros(r),
            lam: DVector::zeros(r),
            trial: vec![crate::contact::ContactMode::Open; p],
            candidate: vec![false; p],
            cand_list: Vec::with_capacity(p),
            rhs: DVector::zeros(r.max(s)),
            gram: DMatrix::zeros(r, r),
            gap_ref: DVector::zeros(p),
            imp_n: DVector::zeros(p),
            imp_t: DVector::zeros(p),
            dqd: DVector::zeros(s),
            energy_lost: 0.0,
            energy_total: 0.0,
            phi_reg: DVector::zeros(2 * p),
            options: vec![super::active::Options::Open; p],
            digit: vec![0; p],
            dir: DVector::zeros(2 * p),
            assignments: 1,
            dep_rows: Vec::with_capacity(2 * p),
            dep_coef: DMatrix::zeros(2 * p, r),
            basis_rows: Vec::with_capacity(r),
            dep_gram: DMatrix::zeros(2 * p, 2 * p),
            dep_piv: vec![0; 2 * p],
            dep_x: DVector::zeros(2 * p),
            split_w: vec![0.0; p],
            vrow: DVector::zeros(r),
            lean: false,
            skip_open: false,
            formed: vec![false; p],
            coef_rows: Vec::with_capacity(r),
            cand_rows: Vec::with_capacity(r),
            col: DVector::zeros(s),
        }
    }
}

impl Prepared {
    fn new(s: usize, p: usize, general: bool) -> Self {
        Prepared {
            valid: false,
            q: DVector::zeros(s),
            qd: DVector::zeros(s),
            mass: DMatrix::zeros(s, s),
            chol: DMatrix::zeros(s, s),
            factor: SpdFactor::Empty,
            nle: DVector::zeros(s),
            gravity: DVector::zeros(s),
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
            modes: vec![crate::contact::ContactMode::Sticking; p],
            active: Active::new(s, p, general),
        }
    }

    /// `f_n = a − bᵀτ` into `out` (lengths s and p, checked by the caller).
    #[inline]
    pub(crate) fn reaction_force(&self, tau: &[f64], out: &mut [f64]) {
        // bᵀ is p × s, column-major: entry (i, j) at i + j p. The sums Σ_j b_ij τ_j fold
        // from −0.0 in order of j, the rounding of `Iterator::sum` on row i.
        let (p, bt) = (out.len(), self.bt.as_slice());
        if p == 1 {
            // One row, contiguous (the bilateral single contact of the paper's arm).
            let d = bt.iter().zip(tau).fold(-0.0, |d, (b, t)| d + b * t);
            out[0] = self.a[0] - d;
            return;
        }
        for (i, f) in out.iter_mut().enumerate() {
            let mut d = -0.0;
            for (j, t) in tau.iter().enumerate() {
                d += bt[i + j * p] * t;
            }
            *f = self.a[i] - d;
        }
    }
}

/// The reaction coefficients under the current contact modes ([`SystemData::coefficients`]):
/// `f_n = a − bᵀτ` (N) and `f_t = a_t − b_tᵀτ` (N, tangent coordinates: row `2i + k` the force
/// of contact i along t̂ₖ of [`SystemData::tangent_basis`]), τ the joint torque (N·m, length s).
/// An open contact has zero rows; a sliding one has zero tangential rows (its friction
/// `−μ_k f_n ŝ` is folded into its normal row's force map).
#[derive(Clone, Copy, Debug)]
pub struct ReactionCoefficients<'a> {
    /// a (N, length p).
    pub a: &'a DVector<f64>,
    /// bᵀ (p × s, N per N·m).
    pub bt: &'a DMatrix<f64>,
    /// a_t (N, length 2p).
    pub at: &'a DVector<f64>,
    /// b_tᵀ (2p × s).
    pub btt: &'a DMatrix<f64>,
    /// The mode of each contact (length p).
    pub modes: &'a [crate::contact::ContactMode],
}

/// The results of the last solve (see the module docs).
pub(crate) struct Solution {
    /// The input after clipping.
    pub(crate) input: DVector<f64>,
    /// The motor current used (the state in voltage mode, the input in current mode).
    pub(crate) current: DVector<f64>,
    pub(crate) tau: DVector<f64>,
    pub(crate) qdd: DVector<f64>,
    pub(crate) f_n: DVector<f64>,
    pub(crate) f_t: DVector<f64>,
    /// Tangential forces of sticking contacts in tangent coordinates (2p, N).
    pub(crate) f_tan: DVector<f64>,
    /// μ_s f_n − |f_t| of each contact (p, N; 0 unless sticking under Coulomb friction).
    pub(crate) margin: DVector<f64>,
    pub(crate) di_dt: DVector<f64>,
    pub(crate) saturated: Vec<Option<super::Limit>>,
    /// A joint-torque disturbance w added to the actuators' torque (zero unless set).
    pub(crate) disturbance: DVector<f64>,
    pub(crate) disturbed: bool,
}

impl Solution {
    fn new(s: usize, p: usize) -> Self {
        Solution {
            input: DVector::zeros(s),
            current: DVector::zeros(s),
            tau: DVector::zeros(s),
            qdd: DVector::zeros(s),
            f_n: DVector::zeros(p),
            f_t: DVector::zeros(p),
            f_tan: DVector::zeros(2 * p),
            margin: DVector::zeros(p),
            di_dt: DVector::zeros(s),
            saturated: vec![None; s],
            disturbance: DVector::zeros(s),
            disturbed: false,
        }
    }
}

/// The general path: the whole augmented system and its partial-pivot LU (n × n).
pub(crate) struct GeneralLu {
    /// M*.
    pub(crate) aug: DMatrix<f64>,
    /// c.
    pub(crate) rhs: DVector<f64>,
    pub(crate) lu: DMatrix<f64>,
    /// (q̈, f_n, di/dt).
    pub(crate) sol: DVector<f64>,
    pub(crate) perm: Vec<usize>,
    pub(crate) perm_inv: Vec<usize>,
}

impl GeneralLu {
    fn new(n: usize) -> Self {
        GeneralLu {
            aug: DMatrix::zeros(n, n),
            rhs: DVector::zeros(n),
            lu: DMatrix::zeros(n, n),
            sol: DVector::zeros(n),
            perm: vec![0; n],
            perm_inv: vec![0; n],
        }
    }
}

/// The constrained map `q̈ = Q τ + q̈₀` of the prepared state (computed on demand).
pub(crate) struct ConstrainedMap {
    pub(crate) minv: DMatrix<f64>,
    /// Q = M̃⁻¹ − Y bᵀ.
    pub(crate) map: DMatrix<f64>,
    /// q̈₀ = Y a − M̃⁻¹ n.
    pub(crate) offset: DVector<f64>,
    /// Whether `map` and `offset` belong to the prepared state.
    pub(crate) valid: bool,
}

impl ConstrainedMap {
    fn new(s: usize) -> Self {
        ConstrainedMap {
            minv: DMatrix::zeros(s, s),
            map: DMatrix::zeros(s, s),
            offset: DVector::zeros(s),
            valid: false,
        }
    }
}

/// Work memory without meaning between calls.
pub(crate) struct Scratch {
    /// A point's 3 × s Jacobian.
    pub(crate) jp: Matrix3xX<f64>,
    /// faer's work memory (Cholesky and LU factors and solves).
    pub(crate) stack: MemBuffer,
}

/// Preallocated buffers and the results of the last evaluation of a [`BracedSystem`].
///
/// Sizes: s joints, p contacts, n = [`BracedSystem::augmented_dim`]. The buffers are split by
/// what fills each part and when it is valid (read through the accessors below):
///
/// - prepared terms: the input-independent terms at the state (q, q̇) of the last successful
///   [`BracedSystem::prepare`] — M̃ = M + J_m (s × s) and its Cholesky factor,
///   n = h + g + D̃q̇, g (s), J_c, J_t, W = J_c − K J_t (p × s), γ, the residuals C, Ċ and
///   sliding speeds (p), X = M̃⁻¹J_cᵀ, Y = M̃⁻¹Wᵀ (s × p), m_c = J_c Y (p × p) and its LU, the
///   reaction coefficients a (p) and bᵀ (p × s) of `f_n = a − bᵀτ`;
/// - the solution of the last [`BracedSystem::solve`]: the clipped input and the current used,
///   τ, q̈ (s), f_n, f_t = K f_n (p), di/dt (s) and the active limits;
/// - the general path: M* (n × n), its right-hand side, LU and solution (n);
/// - the constrained map `q̈ = Q τ + q̈₀`: M̃⁻¹, Q (s × s) and q̈₀ (s), built on demand by
///   [`BracedSystem::constrained_map`] and valid until the next `prepare`;
/// - scratch: the point-Jacobian buffer (3 × s) and faer's work memory.
///
/// Data made by [`BracedSystem::create_data`] gets every contact's rows from `prepare`. A
/// [`Simulation`](crate::Simulation)'s own data (its
/// [`system_data`](crate::Simulation::system_data), the controller's
/// [`ControlContext`](crate::control::ControlContext)) is lean on the active-set path: an open
/// unilateral contact that is not at rest on its surface (a collision candidate in the air)
/// has zero rows in J_c, J_t, W, γ and m_c; its gap, rate, sliding speed, tangent basis and
/// zero force are as always.
pub struct SystemData {
    pub(crate) system_id: u64,
    pub(crate) data: Data,
    pub(crate) s: usize,
    pub(crate) p: usize,
    pub(crate) prepared: Prepared,
    pub(crate) solution: Solution,
    pub(crate) general: GeneralLu,
    pub(crate) map: ConstrainedMap,
    pub(crate) scratch: Scratch,
    /// The effort integrals since the start of the run (set by the simulation).
    pub(crate) effort: EffortIntegrals,
    /// The evaluation's kernels for this system's sizes and settings (chosen once here).
    pub(crate) kernels: super::evaluate::Kernels,
}

/// The effort integrals of a run from its start to the state of the data, integrated by the
/// [`Simulation`](crate::Simulation) at the RK4 stages with the RK4 weights (as if they were
/// states: `E(t + h) = E(t) + h/6 (e₁ + 2e₂ + 2e₃ + e₄)`, eᵢ the integrand at stage i), so
/// that the voltage held over a step is paired with the current inside it. Zero outside a
/// simulation. τ is the applied joint torque (disturbance included), q̇ the joint
/// velocities, i the motor currents and v the applied (clipped) voltages.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct EffortIntegrals {
    /// ∫ τᵀτ dt (N²·m²·s).
    pub torque_squared: f64,
    /// Mechanical work of the joint torques ∫ τᵀq̇ dt (J).
    pub mechanical_work: f64,
    /// Copper loss ∫ iᵀ R i dt (J; 0 in torque mode).
    pub copper_loss: f64,
    /// Electrical input energy (J): ∫ vᵀi dt in voltage mode; in current mode its equivalent
    /// with the inductance neglected, ∫ (iᵀ R i + τᵀq̇) dt; 0 in torque mode.
    pub electrical_energy: f64,
}

impl std::fmt::Debug for SystemData {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("SystemData")
            .field("dof", &self.s)
            .field("contacts", &self.p)
            .field("prepared", &self.prepared.valid)
            .field("qdd", &self.solution.qdd.as_slice())
            .field("f_n", &self.solution.f_n.as_slice())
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
            llt::solve::solve_in_place_scratch::<f64>(s, s.max(3 * p).max(1), par),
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
            prepared: {
                let mut pr = Prepared::new(s, p, system.uses_active_set());
                pr.modes = system.default_modes();
                pr
            },
            solution: Solution::new(s, p),
            general: GeneralLu::new(n),
            map: ConstrainedMap::new(s),
            scratch: Scratch {
                jp: Matrix3xX::zeros(s),
                stack: MemBuffer::new(req),
            },
            effort: EffortIntegrals::default(),
            kernels: system.kernels(),
        }
    }

    /// Marks every derived part stale (at the start of `prepare`, so that a failed `prepare`
    /// leaves nothing usable behind).
    pub(crate) fn invalidate(&mut self) {
        self.prepared.valid = false;
        self.map.valid = false;
    }

    /// Whether the last `prepare` succeeded.
    pub fn is_prepared(&self) -> bool {
        self.prepared.valid
    }

    /// The rigid-body work buffers (link poses, velocities, ... of the prepared state).
    pub fn rigid_body(&self) -> &Data {
        &self.data
    }

    /// Joint positions q of the last `prepare` (rad, length s).
    pub fn positions(&self) -> &DVector<f64> {
        &self.prepared.q
    }

    /// Joint velocities q̇ of the last `prepare` (rad/s, length s).
    pub fn velocities(&self) -> &DVector<f64> {
        &self.prepared.qd
    }

    /// Joint accelerations q̈ of the last solve (length s).
    pub fn qdd(&self) -> &DVector<f64> {
        &self.solution.qdd
    }

    /// Normal contact forces f_n of the last solve (N, length p; > 0 when the surface pushes).
    pub fn normal_forces(&self) -> &DVector<f64> {
        &self.solution.f_n
    }

    /// Friction force magnitudes f_t = K f_n of the last solve (N, length p), acting against
    /// the sliding direction.
    pub fn friction_forces(&self) -> &DVector<f64> {
        &self.solution.f_t
    }

    /// Current derivatives di/dt of the last solve (A/s, length s; zeros unless voltage mode).
    pub fn current_rates(&self) -> &DVector<f64> {
        &self.solution.di_dt
    }

    /// The motor currents of the last solve (A, length s): the state in voltage mode, the
    /// clipped input in current mode, zeros in torque mode.
    pub fn currents(&self) -> &DVector<f64> {
        &self.solution.current
    }

    /// The joint torque τ applied in the last solve (N·m, length s): the input in torque mode,
    /// `K_m i` otherwise, plus the [disturbance](Self::set_disturbance_torque) if one is set.
    pub fn joint_torques(&self) -> &DVector<f64> {
        &self.solution.tau
    }

    /// Sets a joint-torque disturbance w (N·m or N, length s) that every following solve adds
    /// to the actuators' torque: the dynamics and `f_n = a − bᵀ(τ + w)` see it. Zero by
    /// default; persists until set again. Allocation-free.
    ///
    /// # Errors
    /// A wrong length or a non-finite value.
    pub fn set_disturbance_torque(&mut self, w: &[f64]) -> crate::error::Result<()> {
        crate::error::check_vector("disturbance torque", w, self.s)?;
        self.solution.disturbance.as_mut_slice().copy_from_slice(w);
        self.solution.disturbed = w.iter().any(|&x| x != 0.0);
        Ok(())
    }

    /// The joint-torque disturbance w (N·m or N, length s) that solves add.
    pub fn disturbance_torque(&self) -> &DVector<f64> {
        &self.solution.disturbance
    }

    /// The input after saturation in the last solve (length s).
    pub fn applied_input(&self) -> &DVector<f64> {
        &self.solution.input
    }

    /// Per joint, the motor limit that clipped the input or held the current in the last
    /// solve (`None` where no limit was active).
    pub fn saturated(&self) -> &[Option<super::Limit>] {
        &self.solution.saturated
    }

    /// Reaction coefficients of the prepared state: `a` (N, length p) and `bᵀ` (p × s) with
    /// `f_n = a − bᵀ τ`.
    pub fn reaction_coefficients(&self) -> (&DVector<f64>, &DMatrix<f64>) {
        (&self.prepared.a, &self.prepared.bt)
    }

    /// The reaction coefficients of the prepared state under its contact modes, in one view:
    /// `[f_n; f_t] = A − Bᵀτ` with the normal part `(a, bᵀ)` of
    /// [`reaction_coefficients`](Self::reaction_coefficients), the tangential part of
    /// [`tangential_coefficients`](Self::tangential_coefficients), and the modes they hold for.
    pub fn coefficients(&self) -> ReactionCoefficients<'_> {
        let ac = &self.prepared.active;
        ReactionCoefficients {
            a: &self.prepared.a,
            bt: &self.prepared.bt,
            at: &ac.at,
            btt: &ac.btt,
            modes: &self.prepared.modes,
        }
    }

    /// The mode of each contact at the prepared state (length p): open contacts carry no
    /// force, and their rows of `a`, `bᵀ` are zero.
    pub fn contact_modes(&self) -> &[crate::contact::ContactMode] {
        &self.prepared.modes
    }

    /// Tangential force coefficients of the prepared state under the current modes:
    /// `a_t` (N, length 2p) and `b_tᵀ` (2p × s) with `f_t = a_t − b_tᵀ τ`, rows `2i + k` the
    /// force of contact i along its tangent t̂ₖ ([`tangent_basis`](Self::tangent_basis)). With
    /// [`reaction_coefficients`](Self::reaction_coefficients) these are `[f_n; f_t] = A − Bᵀτ`.
    /// Zero rows unless the contact sticks under Coulomb friction and can move along t̂ₖ.
    /// Sticking points linked along a direction (their tangent rows dependent: the paper arm's
    /// elbow and wrist on the table with link 3 flat) have one row here, the first kept, that
    /// carries their common tangential force (the dropped row is zero);
    /// [`tangential_forces`](Self::tangential_forces) splits it between them.
    pub fn tangential_coefficients(&self) -> (&DVector<f64>, &DMatrix<f64>) {
        (&self.prepared.active.at, &self.prepared.active.btt)
    }

    /// The tangent basis (t̂₁, t̂₂) of contact i at the prepared state (active-set path;
    /// zeros on the bilateral regularized path).
    pub fn tangent_basis(&self, i: usize) -> [nalgebra::Vector3<f64>; 2] {
        self.prepared.active.tangents[i]
    }

    /// Tangential forces of the last solve in tangent coordinates (N, length 2p; zero unless
    /// sticking). Sticking points linked along a direction share their common tangential
    /// force in proportion to their friction capacities μ_s f_n (each at the same fraction
    /// of its cone; two identical rows with equal f_n: half each), which leaves the
    /// generalized force, hence q̈, unchanged.
    pub fn tangential_forces(&self) -> &DVector<f64> {
        &self.solution.f_tan
    }

    /// The tangential margin μ_s f_n − |f_t| of each contact in the last solve (N, length p;
    /// 0 unless the contact sticks under Coulomb friction).
    pub fn friction_margins(&self) -> &DVector<f64> {
        &self.solution.margin
    }

    /// The last velocity jump (an impact of the simulation): normal and tangential impulse
    /// magnitude per contact (N·s, length p), Δq̇ (length s), and the kinetic energy it
    /// removed (J).
    pub fn last_impulses(&self) -> (&DVector<f64>, &DVector<f64>, &DVector<f64>, f64) {
        let ac = &self.prepared.active;
        (&ac.imp_n, &ac.imp_t, &ac.dqd, ac.energy_lost)
    }

    /// The kinetic energy removed by every impact since the data was made (J).
    pub fn impact_energy(&self) -> f64 {
        self.prepared.active.energy_total
    }

    /// The effort integrals from the start of the simulation to this data's state (zero
    /// outside a simulation; see [`EffortIntegrals`]).
    pub fn effort_integrals(&self) -> &EffortIntegrals {
        &self.effort
    }

    /// `M̃ = M + J_m` of the prepared state (s × s).
    pub fn mass_matrix(&self) -> &DMatrix<f64> {
        &self.prepared.mass
    }

    /// `n = h + g + D̃ q̇` of the prepared state (length s).
    pub fn nonlinear_effects(&self) -> &DVector<f64> {
        &self.prepared.nle
    }

    /// Gravity torques g(q) of the prepared state (length s).
    pub fn gravity_torques(&self) -> &DVector<f64> {
        &self.prepared.gravity
    }

    /// Contact normal Jacobian J_c (p × s, unit-normal rows).
    pub fn contact_jacobian(&self) -> &DMatrix<f64> {
        &self.prepared.jc
    }

    /// Sliding-direction Jacobian J_t (p × s).
    pub fn sliding_jacobian(&self) -> &DMatrix<f64> {
        &self.prepared.jt
    }

    /// `W = J_c − K J_t` (p × s): `Wᵀ f_n` is the generalized contact force.
    pub fn contact_force_map(&self) -> &DMatrix<f64> {
        &self.prepared.w
    }

    /// Right-hand side γ of the constraints `J_c q̈ = γ` (m/s², length p), Baumgarte included.
    pub fn constraint_drift(&self) -> &DVector<f64> {
        &self.prepared.gamma
    }

    /// The contact matrix `m_c = J_c M̃⁻¹ Wᵀ` (p × p).
    pub fn contact_matrix(&self) -> &DMatrix<f64> {
        &self.prepared.mc
    }

    /// Constraint residuals `C_i(r_i(q))` of the prepared state (m, length p).
    pub fn constraint_residual(&self) -> &DVector<f64> {
        &self.prepared.residual
    }

    /// Constraint velocity residuals `Ċ_i = ∇C_i · ṙ_i` (m/s, length p).
    pub fn constraint_rate(&self) -> &DVector<f64> {
        &self.prepared.residual_rate
    }

    /// Sliding speeds |ṙ_t| of the contact points (m/s, length p).
    pub fn sliding_speeds(&self) -> &DVector<f64> {
        &self.prepared.sliding_speed
    }

    /// The augmented matrix M* and right-hand side c of the last general solve or
    /// [`BracedSystem::augmented_system`] call (n × n, n).
    pub fn augmented(&self) -> (&DMatrix<f64>, &DVector<f64>) {
        (&self.general.aug, &self.general.rhs)
    }
}

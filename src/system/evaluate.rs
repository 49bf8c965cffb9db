//! Evaluation of the braced system: the input-independent part (`prepare`) and the solve.

use super::{Actuation, BracedSystem, Limit, Solver, SystemData};
use crate::contact::{Contact, PlaneTerms};
use crate::dynamics::crba::{crba_pass, gravity_from_composites};
use crate::dynamics::kinematics::{cached_point_terms, update_positions, update_velocities};
use crate::dynamics::planar;
use crate::dynamics::rnea::rnea_pass;
use crate::error::{Error, Result, check_output, check_vector};
use crate::linalg::small::{self, P_MAX};
use crate::linalg::{FixedFactor, SpdFactor, col_mut, view, view_mut};
use crate::model::Data;
use faer::Par;
use faer::dyn_stack::MemStack;
use faer::linalg::lu::partial_pivoting as plu;
use nalgebra::{DVector, Matrix3xX, SMatrix, SVector, Vector3};

/// `self.f::<S, P>(args)` for s = S ≤ 8 joints and p = P ≤ [`P_MAX`] contacts (the
/// fixed-size kernels, each size its own unrolled code), `otherwise` for other sizes. The
/// call is the match's value, so its `Result` is written in place (no copy through an
/// `Option`).
macro_rules! with_fixed_size {
    ($s:expr, $p:expr, $this:ident . $f:ident $args:tt, $otherwise:expr) => {
        with_fixed_size!(@arms ($s, $p), $this, $f, $args, $otherwise, [1 2 3 4 5 6 7 8])
    };
    (@arms $sp:expr, $this:ident, $f:ident, $args:tt, $otherwise:expr, [$($n:literal)*]) => {
        match $sp {
            $(
                ($n, 0) => $this.$f::<$n, 0> $args,
                ($n, 1) => $this.$f::<$n, 1> $args,
                ($n, 2) => $this.$f::<$n, 2> $args,
                ($n, 3) => $this.$f::<$n, 3> $args,
                ($n, 4) => $this.$f::<$n, 4> $args,
            )*
            _ => $otherwise,
        }
    };
}
const _: () = assert!(P_MAX == 4, "with_fixed_size! has an arm per p ≤ P_MAX");

/// A fixed-size solve ([`BracedSystem::solve_fixed`] for one s and p).
pub(crate) type SolveKernel =
    fn(&BracedSystem, &mut SystemData, &[f64], Option<&[f64]>) -> Result<()>;

/// A fixed-size factor ([`BracedSystem::factor_fixed`] for one s and p).
pub(crate) type FactorKernel = fn(&BracedSystem, &mut SystemData) -> Result<()>;

/// What the evaluation of one system takes from its sizes and settings, chosen once when its
/// data is made ([`BracedSystem::kernels`]) instead of matched at every call: the fixed-size
/// kernels (`None`: the dynamic buffers) and two properties of the contacts and motors.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Kernels {
    /// The factor for s ≤ 8, p ≤ [`P_MAX`] (bilateral path, either solver).
    pub(crate) factor: Option<FactorKernel>,
    /// The solve for s ≤ 8, p ≤ [`P_MAX`] on the structured solver's bilateral path.
    pub(crate) solve: Option<SolveKernel>,
    /// Whether some contact has friction (W ≠ J_c; otherwise Y = X).
    pub(crate) frictional: bool,
    /// Whether every motor limit is infinite: clipping is then the identity and no current is
    /// held at a limit.
    pub(crate) unlimited: bool,
}

impl BracedSystem {
    /// Computes everything that does not depend on the input at state `(q, q̇)`: M̃, n, g,
    /// the contact rows J_c, J_t, W, γ, residuals, the Cholesky factor of M̃, m_c and the
    /// reaction coefficients a, bᵀ. Allocation-free.
    ///
    /// `q`, `qd`: length s.
    ///
    /// # Errors
    /// Wrong lengths or non-finite entries; [`Error::InconsistentContact`] when m_c has a
    /// non-positive diagonal entry or a surface gradient vanishes; [`Error::SingularMatrix`]
    /// when m_c is singular (naming the dependent contacts); [`Error::NotPositiveDefinite`]
    /// for a mass matrix M̃ that is not positive definite; [`Error::NonFiniteOutput`] when M̃,
    /// n, a or bᵀ overflow (a state too large for `f64`).
    pub fn prepare(&self, sd: &mut SystemData, q: &[f64], qd: &[f64]) -> Result<()> {
        self.check_data(sd)?;
        sd.invalidate();
        let s = self.dof();
        let model = self.model();
        // The planar chain checks q, q̇, M̃ and n itself, one sum for each pair (chain_terms).
        let chain = match &model.planar {
            Some(pl) if model.is_chain && q.len() == s && qd.len() == s => {
                self.chain_terms(pl, sd, q, qd)?
            }
            _ => false,
        };
        if !chain {
            check_vector("q", q, s)?;
            check_vector("qd", qd, s)?;
            let pr = &mut sd.prepared;
            pr.q.as_mut_slice().copy_from_slice(q);
            pr.qd.as_mut_slice().copy_from_slice(qd);
            let data = &mut sd.data;
            if let Some(pl) = &model.planar {
                // One pass out and one back instead of five (the same operations).
                planar::evaluation_terms(
                    pl,
                    model,
                    data,
                    (q, qd),
                    pr.mass.as_mut_slice(),
                    pr.nle.as_mut_slice(),
                    pr.gravity.as_mut_slice(),
                );
            } else {
                update_positions(model, data, q);
                update_velocities(model, data, qd);
                crba_pass(model, data);
                rnea_pass(model, data, None, true);
                gravity_from_composites(model, data, pr.gravity.as_mut_slice());
                pr.mass.copy_from(&data.mass_matrix);
                pr.nle.copy_from(&data.tau);
            }
            let nle = pr.nle.as_mut_slice();
            let mass = pr.mass.as_mut_slice();
            for j in 0..s {
                mass[j * s + j] += self.armature[j];
                nle[j] += self.damping[j] * qd[j];
            }
            // With parameters inside `bounds`, only state too large for f64 gets here.
            check_output("mass matrix", sd.prepared.mass.as_slice())?;
            check_output("nonlinear effects", sd.prepared.nle.as_slice())?;
        }
        if sd.prepared.active.general {
            self.contact_rows_active(sd)?;
            self.factor_active(sd)?;
        } else {
            match &self.model().planar {
                Some(pl) => {
                    let (s, p) = (self.dof(), self.contact_count());
                    let fixed = self.model().is_chain
                        && with_fixed_size!(s, p, self.contact_rows_fixed(pl, sd), Ok(false))?;
                    if !fixed {
                        self.contact_rows_planar(pl, sd)?;
                    }
                }
                None => self.contact_rows(sd)?,
            }
            self.factor(sd)?;
        }
        let (s, p) = (self.dof(), self.contact_count());
        let finite = with_fixed_size!(
            s,
            p,
            self.coefficients_finite(sd),
            Self::coefficients_finite_dynamic(sd)
        );
        if !finite {
            let (a, bt) = sd.reaction_coefficients();
            Self::check_outputs([("a", a.as_slice()), ("bT", bt.as_slice())])?;
        }
        sd.prepared.valid = true;
        Ok(())
    }

    /// Solves for q̈, f_n, f_t and di/dt at the prepared state with input `u` (length s:
    /// torque, current or voltage by the actuation mode). `current` (length s) is the motor
    /// current state, required in voltage mode and ignored otherwise. Inputs beyond a motor's
    /// voltage or current limit are clipped (see [`clip_input`](Self::clip_input) and
    /// [`SystemData::saturated`]).
    ///
    /// # Errors
    /// [`Error::NotPrepared`] without a preceding successful [`prepare`](Self::prepare); wrong
    /// lengths or non-finite entries; in the general solver, [`Error::SingularMatrix`];
    /// [`Error::NonFiniteOutput`] when q̈, f_n or di/dt overflow (inputs too large for `f64`).
    pub fn solve(&self, sd: &mut SystemData, u: &[f64], current: Option<&[f64]>) -> Result<()> {
        // Prepared data of this system (or a clone) goes straight to its kernel: the kernel
        // was chosen for this system's sizes, which is all `check_data` would confirm.
        if let Some(kernel) = sd.kernels.solve
            && sd.system_id == self.id
            && sd.prepared.valid
        {
            return kernel(self, sd, u, current);
        }
        self.solve_checked(sd, u, current)
    }

    /// [`solve`](Self::solve) with the checks of its data first (out of line: the kernel's
    /// call above stays a jump).
    #[inline(never)]
    fn solve_checked(&self, sd: &mut SystemData, u: &[f64], current: Option<&[f64]>) -> Result<()> {
        self.check_data(sd)?;
        if !sd.prepared.valid {
            return Err(Error::NotPrepared { call: "solve" });
        }
        match sd.kernels.solve {
            Some(kernel) => kernel(self, sd, u, current),
            None => self.solve_dynamic(sd, u, current),
        }
    }

    /// The [`Kernels`] of this system, for its data ([`SystemData`] holds them).
    pub(crate) fn kernels(&self) -> Kernels {
        let (s, p) = (self.dof(), self.contact_count());
        let general = self.uses_active_set();
        let solve = if !general && self.settings().solver == Solver::Structured {
            with_fixed_size!(s, p, self.solve_kernel(), None)
        } else {
            None
        };
        let mut limits = self.voltage_limit.iter().chain(&self.current_limit);
        Kernels {
            factor: with_fixed_size!(s, p, self.factor_kernel(), None),
            solve,
            frictional: self.contacts().iter().any(|c| c.friction() != 0.0),
            unlimited: limits.all(|l| l.is_infinite()),
        }
    }

    /// [`solve_fixed`](Self::solve_fixed) for s = S, p = P as a [`SolveKernel`].
    fn solve_kernel<const S: usize, const P: usize>(&self) -> Option<SolveKernel>
    where
        SpdFactor: FixedFactor<S>,
    {
        Some(Self::solve_fixed::<S, P>)
    }

    /// [`factor_fixed`](Self::factor_fixed) for s = S, p = P as a [`FactorKernel`].
    fn factor_kernel<const S: usize, const P: usize>(&self) -> Option<FactorKernel>
    where
        SpdFactor: FixedFactor<S>,
    {
        Some(Self::factor_fixed::<S, P>)
    }

    /// [`solve`](Self::solve) in the dynamic buffers (any s, p, either solver, the active
    /// set), after the checks of `solve`.
    fn solve_dynamic(&self, sd: &mut SystemData, u: &[f64], current: Option<&[f64]>) -> Result<()> {
        self.apply_input(sd, u, current)?;
        match self.settings().solver {
            // The active set has its own block solve (the general LU is the bilateral path's
            // reference).
            _ if sd.prepared.active.general => self.solve_active(sd),
            Solver::Structured => self.solve_structured(sd),
            Solver::General => self.solve_general(sd)?,
        }
        self.finish_currents(sd);
        check_output("qdd", sd.qdd().as_slice())?;
        check_output("f_n", sd.normal_forces().as_slice())?;
        check_output("di/dt", sd.current_rates().as_slice())
    }

    /// Forward dynamics: [`prepare`](Self::prepare) at `(q, q̇)` then [`solve`](Self::solve)
    /// with input `u`. Results in `sd` ([`SystemData::qdd`], [`SystemData::normal_forces`], ...).
    ///
    /// # Errors
    /// As `prepare` and `solve`; [`Error::NonFiniteOutput`] when q̈ or f_n come out NaN or
    /// infinite (inputs too large for `f64`).
    pub fn forward_dynamics(
        &self,
        sd: &mut SystemData,
        q: &[f64],
        qd: &[f64],
        u: &[f64],
        current: Option<&[f64]>,
    ) -> Result<()> {
        self.prepare(sd, q, qd)?;
        self.solve(sd, u, current)
    }

    /// The reaction coefficients `(a, bᵀ)` at `(q, q̇)`, `f_n = a − bᵀ τ`, with friction folded in
    /// and, when motors are modelled, M + J_m and D + D_m (eqs. (16)–(20)).
    ///
    /// # Errors
    /// As [`prepare`](Self::prepare).
    pub fn reaction_coefficients<'d>(
        &self,
        sd: &'d mut SystemData,
        q: &[f64],
        qd: &[f64],
    ) -> Result<(&'d DVector<f64>, &'d nalgebra::DMatrix<f64>)> {
        self.prepare(sd, q, qd)?;
        Ok(sd.reaction_coefficients())
    }

    /// The normal forces `f_n = a − bᵀτ` (N, length p, into `out`) that the joint torque `tau`
    /// (N·m, length s) would give at the prepared state: the algebraic reaction of eqs.
    /// (16)–(20), without a solve. Allocation-free.
    ///
    /// # Errors
    /// [`Error::NotPrepared`] without a preceding successful [`prepare`](Self::prepare); wrong
    /// lengths.
    pub fn reaction_force(&self, sd: &SystemData, tau: &[f64], out: &mut [f64]) -> Result<()> {
        self.check_data(sd)?;
        if !sd.prepared.valid {
            return Err(Error::NotPrepared {
                call: "reaction_force",
            });
        }
        check_length("tau", tau, self.dof())?;
        check_length("reaction force buffer", out, self.contact_count())?;
        sd.prepared.reaction_force(tau, out);
        Ok(())
    }

    /// Clips an input `u` (length s) to the motor limits as [`solve`](Self::solve) does: motor
    /// currents to ±i_max (A) in current mode, terminal voltages to ±v_max (V) in voltage mode;
    /// torques pass unchanged. Writes the clipped input into `out` and, per joint, the limit
    /// that clipped it into `saturated` (`None` where none did). Allocation-free.
    ///
    /// # Errors
    /// Wrong lengths.
    pub fn clip_input(
        &self,
        u: &[f64],
        out: &mut [f64],
        saturated: &mut [Option<Limit>],
    ) -> Result<()> {
        let s = self.dof();
        check_length("u", u, s)?;
        check_length("clipped input buffer", out, s)?;
        if saturated.len() != s {
            return Err(Error::DimensionMismatch {
                argument: "saturation buffer",
                expected: s,
                actual: saturated.len(),
            });
        }
        self.clip_into(u, out, saturated);
        Ok(())
    }

    /// The joint torque τ (N·m, length s, into `tau`) that the input `u` (length s) applies,
    /// after clipping as [`clip_input`](Self::clip_input): `τ = u` in torque mode, `K_m clip(u)`
    /// in current mode, and `K_m i` with the current state `current` in voltage mode (the
    /// voltage acts on τ only through di/dt). Allocation-free.
    ///
    /// # Errors
    /// Wrong lengths; voltage mode without `current`.
    pub fn input_torque(&self, u: &[f64], current: Option<&[f64]>, tau: &mut [f64]) -> Result<()> {
        let s = self.dof();
        check_length("u", u, s)?;
        check_length("torque buffer", tau, s)?;
        let km = &self.km;
        match self.actuation() {
            Actuation::Torque => tau.copy_from_slice(u),
            Actuation::Current => {
                let joints = tau
                    .iter_mut()
                    .zip(u)
                    .zip(km.iter().zip(&self.current_limit));
                for ((t, &u), (&km, &lim)) in joints {
                    *t = km * clip(u, lim);
                }
            }
            Actuation::Voltage => {
                let i = current_state(current)?;
                check_length("current", i, s)?;
                for j in 0..s {
                    tau[j] = km[j] * i[j];
                }
            }
        }
        Ok(())
    }

    /// The constrained map from joint torque to acceleration at the prepared state:
    /// `q̈ = Q τ + q̈₀` with `Q = M̃⁻¹ − M̃⁻¹Wᵀ bᵀ` (s × s) and `q̈₀ = M̃⁻¹Wᵀ a − M̃⁻¹ n` (s).
    /// Computed on first use after each `prepare` and cached.
    ///
    /// # Errors
    /// [`Error::NotPrepared`] without a preceding successful `prepare`;
    /// [`Error::NonFiniteOutput`] when Q or q̈₀ overflow (a nearly singular M̃).
    pub fn constrained_map<'d>(
        &self,
        sd: &'d mut SystemData,
    ) -> Result<(&'d nalgebra::DMatrix<f64>, &'d DVector<f64>)> {
        self.check_data(sd)?;
        if !sd.prepared.valid {
            return Err(Error::NotPrepared {
                call: "constrained_map",
            });
        }
        let (pr, cm) = (&sd.prepared, &mut sd.map);
        if !cm.valid && !pr.active.general {
            let p = sd.p;
            let fixed = match sd.s {
                1 => constrained_map_fixed::<1>(pr, cm, p),
                2 => constrained_map_fixed::<2>(pr, cm, p),
                3 => constrained_map_fixed::<3>(pr, cm, p),
                4 => constrained_map_fixed::<4>(pr, cm, p),
                5 => constrained_map_fixed::<5>(pr, cm, p),
                6 => constrained_map_fixed::<6>(pr, cm, p),
                7 => constrained_map_fixed::<7>(pr, cm, p),
                8 => constrained_map_fixed::<8>(pr, cm, p),
                _ => None,
            };
            if let Some(finite) = fixed {
                if !finite {
                    check_output("constrained map", cm.map.as_slice())?;
                    check_output("constrained map offset", cm.offset.as_slice())?;
                }
                cm.valid = true;
            }
        }
        if !cm.valid {
            self.constrained_map_dynamic(sd)?;
        }
        let cm = &sd.map;
        Ok((&cm.map, &cm.offset))
    }

    /// [`constrained_map`](Self::constrained_map) in the dynamic buffers (any s, the active
    /// set): M̃⁻¹ by a solve with the identity, then the index loops.
    fn constrained_map_dynamic(&self, sd: &mut SystemData) -> Result<()> {
        let (pr, cm) = (&sd.prepared, &mut sd.map);
        cm.minv.fill_with_identity();
        pr.factor
            .solve_mut(&pr.chol, &mut cm.minv, &mut sd.scratch.stack);
        cm.map.copy_from(&cm.minv);
        cm.offset.gemv(-1.0, &cm.minv, &pr.nle, 0.0);
        if sd.p > 0 {
            // Q −= Y bᵀ by loops: with many contacts (p ≳ 16) nalgebra hands this product
            // to matrixmultiply, which allocates its packing buffers.
            if pr.active.general {
                // Active set: bᵀ has rows for the closed contacts only (the others are 0).
                let rows = &pr.active.coef_rows;
                for l in 0..cm.map.ncols() {
                    for j in 0..cm.map.nrows() {
                        cm.map[(j, l)] -= rows
                            .iter()
                            .filter(|&&k| k < sd.p)
                            .map(|&k| pr.y[(j, k)] * pr.bt[(k, l)])
                            .sum::<f64>();
                    }
                }
            } else {
                for l in 0..cm.map.ncols() {
                    for j in 0..cm.map.nrows() {
                        cm.map[(j, l)] -=
                            (0..sd.p).map(|k| pr.y[(j, k)] * pr.bt[(k, l)]).sum::<f64>();
                    }
                }
            }
            cm.offset.gemv(1.0, &pr.y, &pr.a, 1.0);
        }
        if pr.active.general {
            // The sticking contacts' tangential rows: − X_t b_tᵀ, + X_t a_t.
            let (ac, p) = (&pr.active, sd.p);
            // Only the rows with coefficients (the others are zero).
            for k in ac.coef_rows.iter().filter(|&&r| r >= p).map(|&r| r - p) {
                if ac.at[k] == 0.0 && ac.btt.row(k).iter().all(|&v| v == 0.0) {
                    continue;
                }
                for j in 0..sd.s {
                    let x = ac.xall[(j, p + k)];
                    cm.offset[j] += x * ac.at[k];
                    for l in 0..sd.s {
                        cm.map[(j, l)] -= x * ac.btt[(k, l)];
                    }
                }
            }
        }
        check_output("constrained map", cm.map.as_slice())?;
        check_output("constrained map offset", cm.offset.as_slice())?;
        cm.valid = true;
        Ok(())
    }

    /// The names of the contacts with indices `indices`.
    pub(crate) fn contact_names(&self, indices: Vec<usize>) -> Vec<String> {
        indices
            .into_iter()
            .map(|i| self.contacts()[i].name().to_string())
            .collect()
    }

    pub(crate) fn check_data(&self, sd: &SystemData) -> Result<()> {
        if sd.system_id != self.id {
            return Err(Error::invalid_parameter(
                "system data",
                "these buffers were made by another BracedSystem; use this system's create_data()",
            ));
        }
        if sd.s != self.dof()
            || sd.p != self.contact_count()
            || sd.general.aug.nrows() != self.augmented_dim()
        {
            return Err(Error::DimensionMismatch {
                argument: "system data (buffers made for another system)",
                expected: self.augmented_dim(),
                actual: sd.general.aug.nrows(),
            });
        }
        Ok(())
    }

    fn contact_rows(&self, sd: &mut SystemData) -> Result<()> {
        let eps2 = self.settings().friction_regularization.powi(2);
        let pr = &mut sd.prepared;
        let jp = &mut sd.scratch.jp;
        for (i, c) in self.contacts().iter().enumerate() {
            let geo = self.contact_geometry(c, &sd.data, jp)?;
            let (n, speed) = (geo.n, geo.speed);
            let t = geo.sliding / (speed * speed + eps2).sqrt();
            let k = c.friction();
            for j in 0..sd.s {
                let col = jp.column(j);
                let jc = n.dot(&col);
                let jt = t.dot(&col);
                pr.jc[(i, j)] = jc;
                pr.jt[(i, j)] = jt;
                pr.w[(i, j)] = jc - k * jt;
            }
            pr.gamma[i] = geo.gamma;
            pr.residual[i] = geo.value;
            pr.residual_rate[i] = geo.rate;
            pr.sliding_speed[i] = speed;
        }
        Ok(())
    }

    /// `prepare`'s free-arm terms on a planar serial chain of s ≤ 8 joints (`q`, `qd` of
    /// length s): q, q̇ checked and copied into the prepared state, M̃, n and g from
    /// [`planar::chain_terms`] with s a compile-time constant (as [`factor`](Self::factor)
    /// dispatches) and checked. `Ok(false)` (nothing checked or written) otherwise.
    ///
    /// # Errors
    /// Those of `prepare`'s checks of q, q̇, M̃ and n, with the same messages.
    fn chain_terms(
        &self,
        pl: &planar::Planar,
        sd: &mut SystemData,
        q: &[f64],
        qd: &[f64],
    ) -> Result<bool> {
        match q.len() {
            1 => self.chain_terms_fixed::<1>(pl, sd, q, qd),
            2 => self.chain_terms_fixed::<2>(pl, sd, q, qd),
            3 => self.chain_terms_fixed::<3>(pl, sd, q, qd),
            4 => self.chain_terms_fixed::<4>(pl, sd, q, qd),
            5 => self.chain_terms_fixed::<5>(pl, sd, q, qd),
            6 => self.chain_terms_fixed::<6>(pl, sd, q, qd),
            7 => self.chain_terms_fixed::<7>(pl, sd, q, qd),
            8 => self.chain_terms_fixed::<8>(pl, sd, q, qd),
            _ => Ok(false),
        }
    }

    /// `prepare`'s checks of the state, entry by entry (the cold path of a non-finite sum; `Ok`
    /// when the sum of finite entries overflowed).
    #[cold]
    #[inline(never)]
    fn check_state(q: &[f64], qd: &[f64]) -> Result<()> {
        check_vector("q", q, q.len())?;
        check_vector("qd", qd, qd.len())
    }

    /// `prepare`'s checks of two computed quantities (M̃ and n, or a and bᵀ), entry by entry,
    /// in order (cold path, as [`check_state`](Self::check_state)).
    #[cold]
    #[inline(never)]
    fn check_outputs(checks: [(&'static str, &[f64]); 2]) -> Result<()> {
        checks
            .into_iter()
            .try_for_each(|(quantity, values)| check_output(quantity, values))
    }

    /// Whether a and bᵀ (p = P, s = S: sums of known length) sum to a finite number, as
    /// [`coefficients_finite_dynamic`](Self::coefficients_finite_dynamic) for other sizes.
    #[inline(always)]
    fn coefficients_finite<const S: usize, const P: usize>(&self, sd: &SystemData) -> bool {
        let (a, bt) = sd.reaction_coefficients();
        let (a, bt) = (a.as_slice(), bt.as_slice());
        if a.len() == P && bt.len() == P * S {
            (sum(&a[..P]) + sum(&bt[..P * S])).is_finite()
        } else {
            Self::coefficients_finite_dynamic(sd)
        }
    }

    /// Whether a and bᵀ sum to a finite number (every entry finite but for an overflowing sum,
    /// which [`check_outputs`](Self::check_outputs) then tells apart).
    #[inline(always)]
    fn coefficients_finite_dynamic(sd: &SystemData) -> bool {
        let (a, bt) = sd.reaction_coefficients();
        (sum(a.as_slice()) + sum(bt.as_slice())).is_finite()
    }

    /// [`chain_terms`](Self::chain_terms) for s = S: every buffer as a fixed-size array.
    #[inline(never)]
    fn chain_terms_fixed<const S: usize>(
        &self,
        pl: &planar::Planar,
        sd: &mut SystemData,
        q: &[f64],
        qd: &[f64],
    ) -> Result<bool> {
        let pr = &mut sd.prepared;
        let (
            Ok(q),
            Ok(qd),
            Some(bodies),
            Ok(links),
            Ok(pq),
            Ok(pqd),
            Ok(nle),
            Ok(gravity),
            Ok(armature),
            Ok(damping),
        ) = (
            <&[f64; S]>::try_from(q),
            <&[f64; S]>::try_from(qd),
            pl.bodies.first_chunk::<S>(),
            <&mut [planar::PlanarLink; S]>::try_from(sd.data.planar.as_mut_slice()),
            <&mut [f64; S]>::try_from(pr.q.as_mut_slice()),
            <&mut [f64; S]>::try_from(pr.qd.as_mut_slice()),
            <&mut [f64; S]>::try_from(pr.nle.as_mut_slice()),
            <&mut [f64; S]>::try_from(pr.gravity.as_mut_slice()),
            <&[f64; S]>::try_from(self.armature.as_slice()),
            <&[f64; S]>::try_from(self.damping.as_slice()),
        )
        else {
            return Ok(false);
        };
        // One sum per pair: finite only if every entry is (a non-finite one, or a sum that
        // overflows, takes the entry-by-entry checks).
        if !(sum(q) + sum(qd)).is_finite() {
            Self::check_state(q, qd)?;
        }
        *pq = *q;
        *pqd = *qd;
        let mass = &mut pr.mass.as_mut_slice()[..S * S];
        planar::chain_terms(
            (bodies, pl.gravity),
            links,
            (q, qd),
            (armature, damping),
            (mass, nle, gravity),
        );
        // With parameters inside `bounds`, only state too large for f64 fails this.
        if !(sum(mass) + sum(nle)).is_finite() {
            Self::check_outputs([("mass matrix", mass), ("nonlinear effects", nle)])?;
        }
        Ok(true)
    }

    /// [`contact_rows`](Self::contact_rows) on the planar path: the rows straight from the
    /// joint subspaces (`n̂ᵀJ_p`, `t̂ᵀJ_p`), without the 3 × s point Jacobian in between.
    #[inline(always)]
    fn contact_rows_planar(&self, pl: &planar::Planar, sd: &mut SystemData) -> Result<()> {
        let eps2 = self.settings().friction_regularization.powi(2);
        let (model, pr, p) = (self.model(), &mut sd.prepared, sd.p);
        for (i, c) in self.contacts().iter().enumerate() {
            let m = planar::point_motion(pl, model, &sd.data, c.point());
            let (r, rd, drift) = m.embed(pl);
            let geo = self.geometry_at(c, r, rd, drift)?;
            let t = geo.sliding / (geo.speed * geo.speed + eps2).sqrt();
            let k = c.friction();
            let dirs = [pl.project(&geo.n), pl.project(&t)];
            let (jc, jt, w) = (
                pr.jc.as_mut_slice(),
                pr.jt.as_mut_slice(),
                pr.w.as_mut_slice(),
            );
            // p × s column-major: entry (i, j) at i + j p.
            planar::projected_jacobian(model, &sd.data, &m, dirs, |j, [n, t]| {
                jc[i + j * p] = n;
                jt[i + j * p] = t;
                w[i + j * p] = n - k * t;
            });
            // Slices: nalgebra's (i, 0) indexing costs two checks per store.
            pr.gamma.as_mut_slice()[i] = geo.gamma;
            pr.residual.as_mut_slice()[i] = geo.value;
            pr.residual_rate.as_mut_slice()[i] = geo.rate;
            pr.sliding_speed.as_mut_slice()[i] = geo.speed;
        }
        Ok(())
    }

    /// [`contact_rows_planar`](Self::contact_rows_planar) on a planar serial chain with s = S
    /// joints and p = P contacts, compile-time constants (every loop of known length, every
    /// index in range by construction). `Ok(false)` (nothing written) if a buffer has another
    /// size.
    #[inline(never)]
    fn contact_rows_fixed<const S: usize, const P: usize>(
        &self,
        pl: &planar::Planar,
        sd: &mut SystemData,
    ) -> Result<bool> {
        let eps2 = self.settings().friction_regularization.powi(2);
        let (model, pr) = (self.model(), &mut sd.prepared);
        let (
            Some(contacts),
            Some(links),
            Some(jc),
            Some(jt),
            Some(w),
            Some(gamma),
            Some(residual),
            Some(residual_rate),
            Some(sliding_speed),
        ) = (
            self.contacts().first_chunk::<P>(),
            sd.data.planar.first_chunk::<S>(),
            pr.jc.as_mut_slice().get_mut(..P * S),
            pr.jt.as_mut_slice().get_mut(..P * S),
            pr.w.as_mut_slice().get_mut(..P * S),
            pr.gamma.as_mut_slice().first_chunk_mut::<P>(),
            pr.residual.as_mut_slice().first_chunk_mut::<P>(),
            pr.residual_rate.as_mut_slice().first_chunk_mut::<P>(),
            pr.sliding_speed.as_mut_slice().first_chunk_mut::<P>(),
        )
        else {
            return Ok(false);
        };
        for (i, c) in contacts.iter().enumerate() {
            let m = planar::point_motion(pl, model, &sd.data, c.point());
            let (r, rd, drift) = m.embed(pl);
            // Matched here so that a plane's geometry is compiled for the plane alone.
            let geo = match c.plane_terms() {
                Some(pt) => self.geometry_with(c, Some(pt), r, rd, drift)?,
                None => self.geometry_with(c, None, r, rd, drift)?,
            };
            let t = geo.sliding / (geo.speed * geo.speed + eps2).sqrt();
            let k = c.friction();
            let dirs = [pl.project(&geo.n), pl.project(&t)];
            // P × S column-major: entry (i, j) at i + j P.
            planar::projected_jacobian_chain(links, &m, dirs, |j, [n, t]| {
                jc[i + j * P] = n;
                jt[i + j * P] = t;
                w[i + j * P] = n - k * t;
            });
            gamma[i] = geo.gamma;
            residual[i] = geo.value;
            residual_rate[i] = geo.rate;
            sliding_speed[i] = geo.speed;
        }
        Ok(true)
    }

    /// The geometry of contact `c` at the kinematics in `data`, common to the rows of both
    /// paths: the point Jacobian into `jp` (3 × s), the unit normal n̂ = ∇C/|∇C|, the point's
    /// velocity, normal and sliding parts, the drift J̇_p q̇, the residuals C and Ċ = ∇C·ṙ,
    /// and γ of eq. (15) (Baumgarte included).
    ///
    /// # Errors
    /// [`Error::InconsistentContact`] when the surface gradient vanishes at the point.
    pub(crate) fn contact_geometry(
        &self,
        c: &Contact,
        data: &Data,
        jp: &mut Matrix3xX<f64>,
    ) -> Result<ContactGeometry> {
        let (r, rd, drift) = cached_point_terms(self.model(), data, c.point(), jp);
        self.geometry_at(c, r, rd, drift)
    }

    /// The error of a surface gradient that vanishes at the point `r` (kept out of line: the
    /// evaluation's hot path only tests for it).
    #[cold]
    #[inline(never)]
    fn vanishing_gradient(c: &Contact, r: &Vector3<f64>) -> Error {
        Error::InconsistentContact {
            contact: c.name().to_string(),
            reason: format!(
                "the surface gradient vanishes at the point r = {:?} m; the normal is undefined",
                r.as_slice()
            ),
        }
    }

    /// [`contact_geometry`](Self::contact_geometry) from the point's position `r`, velocity
    /// `rd` and drift (world frame).
    #[inline(always)]
    pub(crate) fn geometry_at(
        &self,
        c: &Contact,
        r: Vector3<f64>,
        rd: Vector3<f64>,
        drift: Vector3<f64>,
    ) -> Result<ContactGeometry> {
        self.geometry_with(c, c.plane_terms(), r, rd, drift)
    }

    /// [`geometry_at`](Self::geometry_at) with `c`'s plane terms given (`plane`, those of
    /// [`Contact::plane_terms`]): a caller that matches on them gets code for each case.
    #[inline(always)]
    fn geometry_with(
        &self,
        c: &Contact,
        plane: Option<&PlaneTerms>,
        r: Vector3<f64>,
        rd: Vector3<f64>,
        drift: Vector3<f64>,
    ) -> Result<ContactGeometry> {
        let surface = c.surface();
        // A plane's gradient, its norm and the normal are constants (formed once).
        let (g, gn) = match plane {
            Some(pt) => (pt.gradient, pt.gradient_norm),
            None => {
                let g = surface.gradient(&r);
                (g, g.norm())
            }
        };
        if !(gn > 1e-12 && gn.is_finite()) {
            return Err(Self::vanishing_gradient(c, &r));
        }
        let n = plane.map_or_else(|| g / gn, |pt| pt.normal);
        let normal_rate = n.dot(&rd);
        let sliding = rd - n * normal_rate;
        let value = plane.map_or_else(|| surface.value(&r), |pt| pt.value(&r));
        let rate = g.dot(&rd);
        // A plane's curvature term 0/|∇C| is +0 (|∇C| > 0 above): added as such, no division.
        let curvature = plane.map_or_else(|| surface.curvature(&r, &rd) / gn, |_| 0.0);
        let mut gamma = -(n.dot(&drift) + curvature);
        if let Some(b) = self.settings().baumgarte {
            gamma -= (b.alpha * rate + b.beta * value) / gn;
        }
        Ok(ContactGeometry {
            velocity: rd,
            drift,
            n,
            normal_rate,
            sliding,
            speed: sliding.norm(),
            value,
            rate,
            gamma,
        })
    }

    /// Cholesky of M̃, `X = M̃⁻¹J_cᵀ`, `Y = M̃⁻¹Wᵀ`, `m_c = J_c Y`, and `a`, `bᵀ`: in fixed
    /// size on the stack for s ≤ 8 and p ≤ 4 ([`factor_fixed`](Self::factor_fixed)), in the
    /// dynamic buffers with faer otherwise ([`factor_dynamic`](Self::factor_dynamic)).
    fn factor(&self, sd: &mut SystemData) -> Result<()> {
        match sd.kernels.factor {
            Some(kernel) => kernel(self, sd),
            None => self.factor_dynamic(sd),
        }
    }

    /// [`factor`](Self::factor) for s = S ≤ 8 joints and p = P ≤ 4 contacts: M̃ and the
    /// contact rows read into fixed-size matrices, the Cholesky, the solves for X and Y and
    /// m_c unrolled on the stack with the rounding of the dynamic path; the results written
    /// once into the buffers that the accessors, the active-set path and the constrained map
    /// read. m_c⁻¹ as on the dynamic path (p = 1 a division, faer's LU for p ≥ 2).
    fn factor_fixed<const S: usize, const P: usize>(&self, sd: &mut SystemData) -> Result<()>
    where
        SpdFactor: FixedFactor<S>,
    {
        let friction = sd.kernels.frictional;
        let pr = &mut sd.prepared;
        let Some(l) = small::cholesky::<S>(pr.mass.as_slice()) else {
            return Err(Error::NotPositiveDefinite {
                matrix: "the mass matrix M + J_m",
            });
        };
        pr.factor.set_lower(l);
        if P == 0 {
            return Ok(());
        }
        // Sliced once to their constant lengths: no bounds check per entry below.
        // J_c, W: p × s column-major, entry (i, j) at i + j P; X, Y: s × p, column i at i S.
        let (jcs, ws) = (&pr.jc.as_slice()[..P * S], &pr.w.as_slice()[..P * S]);
        // Loops over the constant P (unrolled; closures over i would keep the checks).
        let mut jc = [SVector::<f64, S>::zeros(); P];
        let (mut x, mut y) = (jc, jc);
        for i in 0..P {
            for j in 0..S {
                jc[i][j] = jcs[i + j * P];
            }
            x[i] = jc[i];
            small::llt_solve(&l, &mut x[i]);
            if friction {
                for j in 0..S {
                    y[i][j] = ws[i + j * P];
                }
                small::llt_solve(&l, &mut y[i]);
            } else {
                y[i] = x[i];
            }
        }
        let (xs, ys) = (
            &mut pr.x.as_mut_slice()[..S * P],
            &mut pr.y.as_mut_slice()[..S * P],
        );
        for i in 0..P {
            for j in 0..S {
                xs[i * S + j] = x[i][j];
                ys[i * S + j] = y[i][j];
            }
        }
        let mc = &mut pr.mc.as_mut_slice()[..P * P];
        for k in 0..P {
            for i in 0..P {
                mc[i + k * P] = small::dot(&jc[i], &y[k]);
            }
        }
        for (i, c) in self.contacts().iter().enumerate().take(P) {
            let frictionless = small::dot(&jc[i], &x[i]);
            let scale = small::dot(&jc[i], &jc[i]);
            self.check_contact_pivot(c, i, frictionless, scale, mc[i + i * P], "K")?;
        }
        // a = m_c⁻¹ (γ + Xᵀ n),  bᵀ = m_c⁻¹ Xᵀ (p × s column-major).
        let nle = &pr.nle.as_slice()[..S];
        let nle = SVector::<f64, S>::from_fn(|j, _| nle[j]);
        let (a, gamma) = (&mut pr.a.as_mut_slice()[..P], &pr.gamma.as_slice()[..P]);
        let bt = &mut pr.bt.as_mut_slice()[..P * S];
        if P == 1 {
            // The dynamic path's operations (one reciprocal, then products), in registers.
            let inv = 1.0 / mc[0];
            a[0] = (gamma[0] + small::dot(&x[0], &nle)) * inv;
            for j in 0..S {
                bt[j] = x[0][j] * inv;
            }
            return Ok(());
        }
        for i in 0..P {
            a[i] = gamma[i] + small::dot(&x[i], &nle);
            for j in 0..S {
                bt[i + j * P] = x[i][j];
            }
        }
        self.solve_contact_matrix(sd)
    }

    /// The per-contact checks of [`factor`](Self::factor): the frictionless value
    /// `J_c,i M̃⁻¹ J_c,iᵀ` (> 0 unless the point cannot move along n̂; `scale` = |J_c,i|²) and
    /// the diagonal `m_c[i,i]` with friction (Painlevé); `friction` names the coefficient in
    /// the message (K, or μ_k on the active-set path).
    #[inline]
    pub(crate) fn check_contact_pivot(
        &self,
        c: &Contact,
        i: usize,
        frictionless: f64,
        scale: f64,
        mii: f64,
        friction: &str,
    ) -> Result<()> {
        if normal_is_free(frictionless, scale) && pivot_is_consistent(frictionless, mii) {
            return Ok(());
        }
        self.contact_pivot_error(c, i, frictionless, scale, mii, friction)
    }

    /// The error of [`check_contact_pivot`](Self::check_contact_pivot) (out of line: the
    /// checks run every evaluation, the messages almost never).
    #[cold]
    #[inline(never)]
    fn contact_pivot_error(
        &self,
        c: &Contact,
        i: usize,
        frictionless: f64,
        scale: f64,
        mii: f64,
        friction: &str,
    ) -> Result<()> {
        if !normal_is_free(frictionless, scale) {
            return Err(Error::InconsistentContact {
                contact: c.name().to_string(),
                reason: format!(
                    "the point cannot move along the surface normal in this configuration \
                     (J_c M̃⁻¹ J_cᵀ = {frictionless:e}): the contact force is undetermined"
                ),
            });
        }
        if !pivot_is_consistent(frictionless, mii) {
            return Err(Error::InconsistentContact {
                contact: c.name().to_string(),
                reason: format!(
                    "m_c[{i},{i}] = {mii:e} ≤ 0 (frictionless {frictionless:e}) with friction \
                     {friction} = {}: the rigid contact problem has no consistent solution \
                     (Painlevé); reduce the friction",
                    c.friction()
                ),
            });
        }
        Ok(())
    }

    /// [`factor`](Self::factor) in the dynamic buffers (any s, p).
    fn factor_dynamic(&self, sd: &mut SystemData) -> Result<()> {
        let pr = &mut sd.prepared;
        let stack = &mut sd.scratch.stack;
        if !pr.factor.refactor(&pr.mass, &mut pr.chol, stack) {
            return Err(Error::NotPositiveDefinite {
                matrix: "the mass matrix M + J_m",
            });
        }
        let (s, p) = (sd.s, sd.p);
        if p == 0 {
            return Ok(());
        }
        pr.x.tr_copy_from(&pr.jc);
        pr.factor.solve_mut(&pr.chol, &mut pr.x, stack);
        if self.contacts().iter().any(|c| c.friction() != 0.0) {
            pr.y.tr_copy_from(&pr.w);
            pr.factor.solve_mut(&pr.chol, &mut pr.y, stack);
        } else {
            pr.y.copy_from(&pr.x);
        }
        for i in 0..p {
            for k in 0..p {
                pr.mc[(i, k)] = (0..s).map(|j| pr.jc[(i, j)] * pr.y[(j, k)]).sum();
            }
        }
        for (i, c) in self.contacts().iter().enumerate() {
            let frictionless: f64 = (0..s).map(|j| pr.jc[(i, j)] * pr.x[(j, i)]).sum();
            let scale: f64 = (0..s).map(|j| pr.jc[(i, j)].powi(2)).sum();
            self.check_contact_pivot(c, i, frictionless, scale, pr.mc[(i, i)], "K")?;
        }
        // a = m_c⁻¹ (γ + Xᵀ n),  bᵀ = m_c⁻¹ Xᵀ.
        for i in 0..p {
            pr.a[i] = pr.gamma[i] + (0..s).map(|j| pr.x[(j, i)] * pr.nle[j]).sum::<f64>();
            for j in 0..s {
                pr.bt[(i, j)] = pr.x[(j, i)];
            }
        }
        if p == 1 {
            let inv = 1.0 / pr.mc[(0, 0)];
            pr.a[0] *= inv;
            for j in 0..s {
                pr.bt[(0, j)] *= inv;
            }
            return Ok(());
        }
        self.solve_contact_matrix(sd)
    }

    /// `a ← m_c⁻¹ a`, `bᵀ ← m_c⁻¹ bᵀ` by faer's partial-pivot LU of m_c (p ≥ 2).
    ///
    /// # Errors
    /// [`Error::SingularMatrix`] naming the dependent contacts.
    fn solve_contact_matrix(&self, sd: &mut SystemData) -> Result<()> {
        let (pr, p, stack) = (&mut sd.prepared, sd.p, &mut sd.scratch.stack);
        pr.mc_lu.copy_from(&pr.mc);
        let (_, perm) = plu::factor::lu_in_place(
            view_mut(&mut pr.mc_lu),
            &mut pr.mc_perm,
            &mut pr.mc_perm_inv,
            Par::Seq,
            MemStack::new(stack),
            Default::default(),
        );
        let scale = (0..p).map(|i| pr.mc[(i, i)].abs()).fold(0.0, f64::max);
        if (0..p).any(|k| !(pr.mc_lu[(k, k)].abs() > 1e-10 * scale)) {
            return Err(Error::SingularMatrix {
                matrix: "the contact matrix m_c",
                contacts: self.contact_names(crate::linalg::dependent_rows(&pr.mc, 0..p)),
            });
        }
        let lu = view(&pr.mc_lu);
        plu::solve::solve_in_place(
            lu,
            lu,
            perm,
            col_mut(&mut pr.a),
            Par::Seq,
            MemStack::new(stack),
        );
        plu::solve::solve_in_place(
            lu,
            lu,
            perm,
            view_mut(&mut pr.bt),
            Par::Seq,
            MemStack::new(stack),
        );
        Ok(())
    }

    /// The clipping of [`clip_input`](Self::clip_input) without the length checks (the rule
    /// of [`clip`], with the mode matched once, not per joint).
    #[inline]
    fn clip_into(&self, u: &[f64], out: &mut [f64], saturated: &mut [Option<Limit>]) {
        let (limits, kind) = match self.actuation() {
            Actuation::Torque => {
                out.copy_from_slice(u);
                saturated.fill(None);
                return;
            }
            Actuation::Current => (&self.current_limit[..], Limit::Current),
            Actuation::Voltage => (&self.voltage_limit[..], Limit::Voltage),
        };
        let joints = out.iter_mut().zip(saturated.iter_mut()).zip(u).zip(limits);
        for (((o, sat), &x), &lim) in joints {
            *o = clip(x, lim);
            *sat = (*o != x).then_some(kind);
        }
    }

    /// Clips the input, sets τ and the current used this evaluation.
    fn apply_input(&self, sd: &mut SystemData, u: &[f64], current: Option<&[f64]>) -> Result<()> {
        let s = self.dof();
        check_vector("u", u, s)?;
        let so = &mut sd.solution;
        let i = match self.actuation() {
            Actuation::Voltage => {
                let i = current_state(current)?;
                check_vector("current", i, s)?;
                Some(i)
            }
            _ => None,
        };
        self.clip_into(u, so.input.as_mut_slice(), &mut so.saturated);
        let (input, current) = (so.input.as_slice(), so.current.as_mut_slice());
        let tau = so.tau.as_mut_slice();
        match i {
            None if self.actuation() == Actuation::Torque => {
                tau.copy_from_slice(input);
                current.fill(0.0);
            }
            // τ = K_m i with i the clipped input (current mode) or the state (voltage mode).
            i => {
                let i = i.unwrap_or(input);
                let joints = tau.iter_mut().zip(current.iter_mut()).zip(i).zip(&self.km);
                for (((t, c), &i), &km) in joints {
                    *c = i;
                    *t = km * i;
                }
            }
        }
        if so.disturbed {
            so.tau += &so.disturbance;
        }
        Ok(())
    }

    /// `f_n = a − bᵀτ`, `q̈ = M̃⁻¹(τ − n + Wᵀ f_n)`.
    fn solve_structured(&self, sd: &mut SystemData) {
        let p = sd.p;
        let (pr, so) = (&sd.prepared, &mut sd.solution);
        pr.reaction_force(so.tau.as_slice(), so.f_n.as_mut_slice());
        // Slices, not nalgebra's strided iterators or (i, j) indexing: this runs every
        // evaluation. W is p × s column-major: column j is the chunk j.
        let (f_n, tau, nle) = (so.f_n.as_slice(), so.tau.as_slice(), pr.nle.as_slice());
        let qdd = &mut so.qdd.as_mut_slice()[..tau.len()];
        if p == 0 {
            for ((q, t), n) in qdd.iter_mut().zip(tau).zip(nle) {
                *q = t - n;
            }
        } else {
            let w = pr.w.as_slice().chunks_exact(p);
            for (((q, t), n), w) in qdd.iter_mut().zip(tau).zip(nle).zip(w) {
                *q = t - n + w.iter().zip(f_n).map(|(w, f)| w * f).sum::<f64>();
            }
        }
        pr.factor
            .solve_slice(&pr.chol, so.qdd.as_mut_slice(), &mut sd.scratch.stack);
        if self.actuation().has_current_state() {
            for j in 0..sd.s {
                so.di_dt[j] =
                    (so.input[j] - self.resistance[j] * so.current[j] - self.km[j] * pr.qd[j])
                        / self.inductance[j];
            }
        }
    }

    /// [`solve`](Self::solve) on the structured path for s = S ≤ 8 joints and p = P ≤ 4
    /// contacts in one pass, with the operations of `apply_input`, `solve_structured` and
    /// `finish_currents` in the same order (bit-identical results, the same errors) on
    /// fixed-size arrays: clip, `τ = K_m i` (+ w), `f_n = a − bᵀτ`, `q̈ = M̃⁻¹(τ − n + Wᵀf_n)`
    /// by the Cholesky factor, di/dt, f_t = K f_n, and one finiteness pass over q̈, f_n and
    /// di/dt (the per-quantity checks, for the message, only when it fails). The dynamic
    /// path when the factor is not the S × S variant.
    fn solve_fixed<const S: usize, const P: usize>(
        &self,
        sd: &mut SystemData,
        u: &[f64],
        current: Option<&[f64]>,
    ) -> Result<()>
    where
        SpdFactor: FixedFactor<S>,
    {
        let (pr, so, unlimited) = (&sd.prepared, &mut sd.solution, sd.kernels.unlimited);
        match pr.factor.lower() {
            Some(l) => self.solve_sized::<S, P>(l, pr, so, u, current, unlimited),
            None => self.solve_dynamic(sd, u, current),
        }
    }

    /// The body of [`solve_fixed`](Self::solve_fixed) with the factor L of M̃; `unlimited`:
    /// every motor limit infinite ([`Kernels::unlimited`]), the clipping the identity.
    #[inline]
    fn solve_sized<const S: usize, const P: usize>(
        &self,
        l: &SMatrix<f64, S, S>,
        pr: &super::data::Prepared,
        so: &mut super::data::Solution,
        u: &[f64],
        current: Option<&[f64]>,
        unlimited: bool,
    ) -> Result<()> {
        check_vector("u", u, S)?;
        let actuation = self.actuation();
        let state = match actuation {
            Actuation::Voltage => {
                let i = current_state(current)?;
                check_vector("current", i, S)?;
                &i[..S]
            }
            _ => &[],
        };
        let u = &u[..S];
        let km = &self.km[..S];
        let input = &mut so.input.as_mut_slice()[..S];
        let saturated = &mut so.saturated[..S];
        let cur = &mut so.current.as_mut_slice()[..S];
        let tau = &mut so.tau.as_mut_slice()[..S];
        match actuation {
            Actuation::Torque => {
                for j in 0..S {
                    input[j] = u[j];
                    saturated[j] = None;
                    tau[j] = u[j];
                    cur[j] = 0.0;
                }
            }
            // u is finite: clipped to ±∞ it is itself.
            Actuation::Current if unlimited => {
                for j in 0..S {
                    input[j] = u[j];
                    saturated[j] = None;
                    cur[j] = u[j];
                    tau[j] = km[j] * u[j];
                }
            }
            Actuation::Current => {
                let lim = &self.current_limit[..S];
                for j in 0..S {
                    let v = clip(u[j], lim[j]);
                    input[j] = v;
                    saturated[j] = (v != u[j]).then_some(Limit::Current);
                    cur[j] = v;
                    tau[j] = km[j] * v;
                }
            }
            Actuation::Voltage if unlimited => {
                for j in 0..S {
                    input[j] = u[j];
                    saturated[j] = None;
                    cur[j] = state[j];
                    tau[j] = km[j] * state[j];
                }
            }
            Actuation::Voltage => {
                let lim = &self.voltage_limit[..S];
                for j in 0..S {
                    let v = clip(u[j], lim[j]);
                    input[j] = v;
                    saturated[j] = (v != u[j]).then_some(Limit::Voltage);
                    cur[j] = state[j];
                    tau[j] = km[j] * state[j];
                }
            }
        }
        if so.disturbed {
            let w = &so.disturbance.as_slice()[..S];
            for j in 0..S {
                tau[j] += w[j];
            }
        }
        // f_n = a − bᵀτ and q̈ = M̃⁻¹(τ − n + Wᵀ f_n); the sums in order from their first
        // term, as `Iterator::sum` (from −0.0) on the dynamic path.
        let (a, bt) = (&pr.a.as_slice()[..P], &pr.bt.as_slice()[..P * S]);
        let (w, nle) = (&pr.w.as_slice()[..P * S], &pr.nle.as_slice()[..S]);
        let mut f = [0.0; P];
        for i in 0..P {
            let mut d = bt[i] * tau[0];
            for j in 1..S {
                d += bt[i + j * P] * tau[j];
            }
            f[i] = a[i] - d;
        }
        let mut qdd = SVector::<f64, S>::from_fn(|j, _| tau[j] - nle[j]);
        if P > 0 {
            for j in 0..S {
                let mut d = w[j * P] * f[0];
                for i in 1..P {
                    d += w[i + j * P] * f[i];
                }
                qdd[j] += d;
            }
        }
        small::llt_solve(l, &mut qdd);
        so.qdd.as_mut_slice()[..S].copy_from_slice(qdd.as_slice());
        so.f_n.as_mut_slice()[..P].copy_from_slice(&f);
        let f_t = &mut so.f_t.as_mut_slice()[..P];
        for (i, c) in self.contacts().iter().enumerate().take(P) {
            f_t[i] = c.friction() * f[i];
        }
        // di/dt = (v − R i − K_m q̇) / L, held at 0 at the current limit when it would
        // push further out.
        let di_dt = &mut so.di_dt.as_mut_slice()[..S];
        if actuation.has_current_state() {
            let (r, ind) = (&self.resistance[..S], &self.inductance[..S]);
            let qd = &pr.qd.as_slice()[..S];
            #[inline(always)]
            fn rate(v: f64, r: f64, i: f64, km: f64, qd: f64, l: f64) -> f64 {
                (v - r * i - km * qd) / l
            }
            if unlimited {
                // A finite current never reaches an infinite limit.
                for j in 0..S {
                    di_dt[j] = rate(input[j], r[j], cur[j], km[j], qd[j], ind[j]);
                }
            } else {
                let ilim = &self.current_limit[..S];
                for j in 0..S {
                    let i = cur[j];
                    let mut rate = rate(input[j], r[j], i, km[j], qd[j], ind[j]);
                    if (i >= ilim[j] && rate > 0.0) || (i <= -ilim[j] && rate < 0.0) {
                        rate = 0.0;
                        saturated[j] = Some(Limit::Current);
                    }
                    di_dt[j] = rate;
                }
            }
        } else {
            di_dt.fill(0.0);
        }
        // One sum: finite only if every term is (a sum of finite terms that overflows
        // takes the per-quantity checks too, which then pass).
        if !(sum(qdd.as_slice()) + sum(&f) + sum(di_dt)).is_finite() {
            check_output("qdd", so.qdd.as_slice())?;
            check_output("f_n", so.f_n.as_slice())?;
            check_output("di/dt", so.di_dt.as_slice())?;
        }
        Ok(())
    }

    /// Friction magnitudes, and the current limit in voltage mode (di/dt = 0 at the limit when
    /// it would push further out).
    fn finish_currents(&self, sd: &mut SystemData) {
        let so = &mut sd.solution;
        if !sd.prepared.active.general {
            for (i, c) in self.contacts().iter().enumerate() {
                so.f_t[i] = c.friction() * so.f_n[i];
            }
        }
        if self.actuation().has_current_state() {
            for j in 0..sd.s {
                let lim = self.current_limit[j];
                let i = so.current[j];
                if (i >= lim && so.di_dt[j] > 0.0) || (i <= -lim && so.di_dt[j] < 0.0) {
                    so.di_dt[j] = 0.0;
                    so.saturated[j] = Some(Limit::Current);
                }
            }
        } else {
            so.di_dt.fill(0.0);
        }
    }
}

/// The constrained map of the bilateral path for s = S ≤ 8 straight from the Cholesky factor
/// of M̃ ([`BracedSystem::constrained_map`]): M̃⁻¹ column by column
/// ([`llt_solve_unit`](small::llt_solve_unit)), `Q = M̃⁻¹ − Y bᵀ` and
/// `q̈₀ = −M̃⁻¹n + Y a`, with the operations of the dynamic path in the same order (nalgebra's
/// `gemv` sums column by column: `q̈₀_j = −M̃⁻¹_j0 n_0 − M̃⁻¹_j1 n_1 − … + Y_j0 a_0 + …`).
/// Writes Q and q̈₀ (not the M̃⁻¹ buffer) and returns whether both are finite; `None` when the
/// factor is not the S × S variant (nothing written then).
fn constrained_map_fixed<const S: usize>(
    pr: &super::data::Prepared,
    cm: &mut super::data::ConstrainedMap,
    p: usize,
) -> Option<bool>
where
    SpdFactor: FixedFactor<S>,
{
    let l = pr.factor.lower()?;
    let minv: [SVector<f64, S>; S] = std::array::from_fn(|c| small::llt_solve_unit(l, c));
    let nle = &pr.nle.as_slice()[..S];
    let mut offset = SVector::<f64, S>::from_fn(|j, _| -(minv[0][j] * nle[0]));
    for c in 1..S {
        for j in 0..S {
            offset[j] -= minv[c][j] * nle[c];
        }
    }
    // Y (s × p, column k at k S), bᵀ (p × s, entry (k, c) at k + c p).
    let (y, bt, a) = (
        &pr.y.as_slice()[..S * p],
        &pr.bt.as_slice()[..p * S],
        &pr.a.as_slice()[..p],
    );
    let map = &mut cm.map.as_mut_slice()[..S * S];
    let mut finite = true;
    for c in 0..S {
        let bt_c = &bt[c * p..c * p + p];
        for j in 0..S {
            let mut q = minv[c][j];
            if p > 0 {
                // Σ_k Y_jk b_kc from the first term (the dynamic path's `sum`).
                let mut d = y[j] * bt_c[0];
                for k in 1..p {
                    d += y[j + k * S] * bt_c[k];
                }
                q -= d;
            }
            map[j + c * S] = q;
            finite &= q.is_finite();
        }
    }
    for k in 0..p {
        for j in 0..S {
            offset[j] += y[j + k * S] * a[k];
        }
    }
    let out = &mut cm.offset.as_mut_slice()[..S];
    for j in 0..S {
        out[j] = offset[j];
        finite &= offset[j].is_finite();
    }
    Some(finite)
}

/// One contact's geometry at an evaluation ([`BracedSystem::contact_geometry`]).
pub(crate) struct ContactGeometry {
    /// ṙ, the point's velocity (m/s).
    pub(crate) velocity: Vector3<f64>,
    /// J̇_p q̇ (m/s²).
    pub(crate) drift: Vector3<f64>,
    /// The unit normal n̂.
    pub(crate) n: Vector3<f64>,
    /// n̂·ṙ (m/s).
    pub(crate) normal_rate: f64,
    /// ṙ_t = ṙ − n̂(n̂·ṙ), the sliding velocity (m/s).
    pub(crate) sliding: Vector3<f64>,
    /// |ṙ_t| (m/s).
    pub(crate) speed: f64,
    /// C(r) (m).
    pub(crate) value: f64,
    /// Ċ = ∇C·ṙ (m/s).
    pub(crate) rate: f64,
    /// γ of J_c q̈ = γ (m/s², Baumgarte included).
    pub(crate) gamma: f64,
}

/// `u` clipped to `[−lim, lim]` (`lim` ≥ 0, a validated motor limit), the one rule of
/// [`clip_input`](BracedSystem::clip_input), `solve` and
/// [`input_torque`](BracedSystem::input_torque): `f64::clamp` without its check of the
/// bounds' order, which costs a compare and a branch per joint.
#[inline]
fn clip(u: f64, lim: f64) -> f64 {
    if u < -lim {
        -lim
    } else if u > lim {
        lim
    } else {
        u
    }
}

/// Whether the point can move along the surface normal: `J_c,i M̃⁻¹ J_c,iᵀ` (`frictionless`)
/// above round-off of |J_c,i|² (`scale`).
#[inline]
fn normal_is_free(frictionless: f64, scale: f64) -> bool {
    frictionless > 1e-12 * scale.max(1e-300)
}

/// Whether the diagonal `m_c[i,i]` with friction (`mii`) keeps a consistent sign against the
/// frictionless value (Painlevé otherwise).
#[inline]
fn pivot_is_consistent(frictionless: f64, mii: f64) -> bool {
    mii > 1e-9 * frictionless
}

/// The sum of `values` in two interleaved lanes (for the finiteness tests: any order will do,
/// and two lanes halve the dependent adds).
#[inline(always)]
fn sum(values: &[f64]) -> f64 {
    let mut pairs = values.chunks_exact(2);
    let mut lanes = pairs.next().map_or([0.0; 2], |pair| [pair[0], pair[1]]);
    for pair in &mut pairs {
        lanes[0] += pair[0];
        lanes[1] += pair[1];
    }
    let rest: f64 = pairs.remainder().iter().sum();
    lanes[0] + lanes[1] + rest
}

/// The current state that voltage actuation needs.
fn current_state(current: Option<&[f64]>) -> Result<&[f64]> {
    current.ok_or_else(|| {
        Error::invalid_parameter("current", "voltage actuation needs the motor current state")
    })
}

/// A length check for buffers and inputs that need not be finite-checked.
fn check_length(argument: &'static str, values: &[f64], expected: usize) -> Result<()> {
    if values.len() != expected {
        return Err(Error::DimensionMismatch {
            argument,
            expected,
            actual: values.len(),
        });
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use crate::contact::{Plane, Sphere, SurfaceSpec};
    use crate::system::{FrictionModel, Limit, Solver, SystemSettings};
    use crate::{Actuation, BracedSystem, Contact, ContactSpec, Model};

    fn contact(model: &Model, point: &str, surface: SurfaceSpec, friction: f64) -> Contact {
        let spec = ContactSpec {
            name: point.into(),
            point: point.into(),
            surface,
            friction,
            static_friction: None,
            restitution: 0.0,
            bilateral: true,
        };
        Contact::new(model, &spec).unwrap()
    }

    fn plane(normal: [f64; 3], offset: f64) -> SurfaceSpec {
        SurfaceSpec::Plane(Plane { normal, offset })
    }

    /// The paper arm (p = 1, planar) and the 7-joint arm with one, two and three contacts.
    fn systems() -> Vec<BracedSystem> {
        let settings = SystemSettings {
            friction_model: FrictionModel::Regularized,
            ..Default::default()
        };
        let paper = Model::paper_arm();
        let s7 =
            Model::from_file(concat!(env!("CARGO_MANIFEST_DIR"), "/models/spatial7.toml")).unwrap();
        let sphere = SurfaceSpec::Sphere(Sphere {
            center: [0.3, 0.2, 0.9],
            radius: 0.4,
            inside: false,
        });
        let c7 = [
            contact(&s7, "elbow", plane([0.0, 0.0, 1.0], 0.0), 0.2),
            contact(&s7, "hand", sphere, 0.1),
            contact(&s7, "wrist", plane([1.0, 0.3, 0.0], 0.2), 0.0),
        ];
        let mut out = vec![
            BracedSystem::with_settings(
                paper.clone(),
                vec![contact(&paper, "elbow", plane([0.0, 0.0, 1.0], 0.0), 0.1)],
                Actuation::Voltage,
                settings,
            )
            .unwrap(),
        ];
        for p in 1..=3 {
            out.push(
                BracedSystem::with_settings(
                    s7.clone(),
                    c7[..p].to_vec(),
                    Actuation::Torque,
                    settings,
                )
                .unwrap(),
            );
        }
        out
    }

    /// The paper arm with one bilateral contact in each actuation mode, with motor limits
    /// (2 A, 10 V; the paper's motors have none) that the inputs below reach.
    fn paper_arms() -> Vec<BracedSystem> {
        let settings = SystemSettings {
            friction_model: FrictionModel::Regularized,
            ..Default::default()
        };
        let paper = Model::paper_arm();
        [Actuation::Torque, Actuation::Current, Actuation::Voltage]
            .into_iter()
            .map(|a| {
                let c = contact(&paper, "elbow", plane([0.0, 0.0, 1.0], 0.0), 0.1);
                let mut sys =
                    BracedSystem::with_settings(paper.clone(), vec![c], a, settings).unwrap();
                if a != Actuation::Torque {
                    sys.current_limit.fill(2.0);
                    sys.voltage_limit.fill(10.0);
                }
                sys
            })
            .collect()
    }

    fn bits(v: &nalgebra::DVector<f64>) -> Vec<u64> {
        v.iter().map(|x| x.to_bits()).collect()
    }

    /// The fixed-size solve (one pass over const-length slices) against the dynamic one
    /// (`apply_input`, `solve_structured`, `finish_currents`) on the same prepared state, bit
    /// for bit (signed zeros included) in every actuation mode, with inputs beyond the motor
    /// limits, currents at their limit and a disturbance torque; overflowing inputs give the
    /// same error on both. The constrained map from the factor against the dynamic one (the
    /// identity solve and index loops), bit for bit; and `Q τ + q̈₀` against q̈ of the
    /// general solver (faer's LU of the whole augmented system, an independent path).
    #[test]
    fn fixed_size_solve_and_map_match_the_dynamic_ones() {
        let mut uniform = crate::testing::uniform(0x9e37_79b9_7f4a_7c15_u64);
        let mut all = paper_arms();
        all.extend(systems());
        // The paper's motors (no limits) in current mode: the kernel's unclipped branch
        // (voltage mode has it in `systems`).
        let paper = Model::paper_arm();
        let c = contact(&paper, "elbow", plane([0.0, 0.0, 1.0], 0.0), 0.1);
        let settings = SystemSettings {
            friction_model: FrictionModel::Regularized,
            ..Default::default()
        };
        all.push(
            BracedSystem::with_settings(paper, vec![c], Actuation::Current, settings).unwrap(),
        );
        for actuation in [Actuation::Current, Actuation::Voltage] {
            for unlimited in [false, true] {
                assert!(all.iter().any(|sys| sys.actuation() == actuation
                    && sys.create_data().kernels.unlimited == unlimited));
            }
        }
        let (mut compared, mut clipped, mut held) = (0, 0, 0);
        for sys in all {
            let (s, p) = (sys.dof(), sys.contact_count());
            let general = BracedSystem::with_settings(
                sys.model().clone(),
                sys.contacts().to_vec(),
                sys.actuation(),
                SystemSettings {
                    solver: Solver::General,
                    ..*sys.settings()
                },
            )
            .unwrap();
            let (mut sd, mut gd) = (sys.create_data(), general.create_data());
            let limits = sys.current_limits().to_vec();
            for n in 0..40 {
                let q: Vec<f64> = (0..s).map(|_| uniform(-2.5, 2.5)).collect();
                let qd: Vec<f64> = (0..s).map(|_| uniform(-1.0, 1.0)).collect();
                let u: Vec<f64> = (0..s).map(|_| uniform(-40.0, 40.0)).collect();
                // Every fourth state with each finite current limit reached.
                let i: Vec<f64> = (0..s)
                    .map(|j| match n % 4 {
                        0 if limits[j].is_finite() => limits[j] * uniform(-1.2, 1.2).signum(),
                        _ => uniform(-2.0, 2.0),
                    })
                    .collect();
                let w: Vec<f64> = (0..s).map(|_| uniform(-0.5, 0.5)).collect();
                let disturbance = if n % 3 == 0 { w } else { vec![0.0; s] };
                sd.set_disturbance_torque(&disturbance).unwrap();
                gd.set_disturbance_torque(&disturbance).unwrap();
                if sys.prepare(&mut sd, &q, &qd).is_err() {
                    continue;
                }
                sys.solve(&mut sd, &u, Some(&i)).unwrap();
                let so = &sd.solution;
                let fixed = [&so.input, &so.current, &so.tau, &so.qdd, &so.f_n, &so.f_t]
                    .map(bits)
                    .to_vec();
                let (fixed_rates, fixed_saturated) = (bits(&so.di_dt), so.saturated.clone());
                sys.solve_dynamic(&mut sd, &u, Some(&i)).unwrap();
                let so = &sd.solution;
                let dynamic = [&so.input, &so.current, &so.tau, &so.qdd, &so.f_n, &so.f_t]
                    .map(bits)
                    .to_vec();
                let names = ["input", "current", "tau", "qdd", "f_n", "f_t"];
                for (name, (a, b)) in names.iter().zip(fixed.iter().zip(&dynamic)) {
                    assert_eq!(a, b, "s = {s}, p = {p}, {:?}: {name}", sys.actuation());
                }
                assert_eq!(fixed_rates, bits(&so.di_dt), "s = {s}, p = {p}: di/dt");
                assert_eq!(fixed_saturated, so.saturated, "s = {s}, p = {p}: saturated");
                clipped += so.saturated.iter().filter(|l| l.is_some()).count();
                held += so
                    .saturated
                    .iter()
                    .filter(|l| **l == Some(Limit::Current))
                    .count();
                // The same error from both paths for an input too large for f64.
                let huge = vec![1e308; s];
                let (a, b) = (
                    sys.solve(&mut sd, &huge, Some(&huge)),
                    sys.solve_dynamic(&mut sd, &huge, Some(&huge)),
                );
                assert_eq!(format!("{a:?}"), format!("{b:?}"), "s = {s}, p = {p}");
                // The constrained map: the fixed path (a fresh prepare), then the dynamic one.
                sys.prepare(&mut sd, &q, &qd).unwrap();
                let (map, offset) = sys.constrained_map(&mut sd).unwrap();
                let (map, offset) = (map.clone(), offset.clone());
                sys.constrained_map_dynamic(&mut sd).unwrap();
                let map_bits = |m: &nalgebra::DMatrix<f64>| -> Vec<u64> {
                    m.iter().map(|x| x.to_bits()).collect()
                };
                assert_eq!(map_bits(&map), map_bits(&sd.map.map), "s = {s}, p = {p}: Q");
                assert_eq!(
                    bits(&offset),
                    bits(&sd.map.offset),
                    "s = {s}, p = {p}: qdd0"
                );
                // q̈ = Q τ + q̈₀ against the general solver's q̈ for the torque τ.
                general.prepare(&mut gd, &q, &qd).unwrap();
                general.solve(&mut gd, &u, Some(&i)).unwrap();
                let qdd = &map * gd.joint_torques() + &offset;
                let scale = gd.qdd().amax().max(1.0);
                let err = (&qdd - gd.qdd()).amax();
                assert!(
                    err < 1e-9 * scale,
                    "s = {s}, p = {p}: |Qτ + q̈₀ − q̈| = {err:e}"
                );
                compared += 1;
            }
        }
        assert!(compared >= 150, "{compared} states compared");
        assert!(clipped > 0 && held > 0, "clipped {clipped}, held {held}");
    }

    /// The fixed-size factor (own unrolled kernels) against the dynamic one (nalgebra's
    /// Cholesky and solves) on the same prepared terms: X, Y, m_c, a, bᵀ and q̈ agree bit for
    /// bit (the same operations in the same order), and a state that one refuses the other
    /// refuses with the same error.
    #[test]
    fn fixed_size_factor_matches_the_dynamic_one() {
        let mut uniform = crate::testing::uniform(0x2545_f491_4f6c_dd1d_u64);
        for sys in systems() {
            let (s, p) = (sys.dof(), sys.contact_count());
            let mut sd = sys.create_data();
            let mut compared = 0;
            for _ in 0..40 {
                let q: Vec<f64> = (0..s).map(|_| uniform(-2.5, 2.5)).collect();
                let qd: Vec<f64> = (0..s).map(|_| uniform(-1.0, 1.0)).collect();
                let u: Vec<f64> = (0..s).map(|_| uniform(-5.0, 5.0)).collect();
                let i: Vec<f64> = (0..s).map(|_| uniform(-2.0, 2.0)).collect();
                let fixed = sys.prepare(&mut sd, &q, &qd);
                let dynamic = sys.factor_dynamic(&mut sd);
                match (&fixed, &dynamic) {
                    (Ok(()), Ok(())) => {}
                    (Err(a), Err(b)) => {
                        assert_eq!(a.to_string(), b.to_string());
                        continue;
                    }
                    _ => panic!("s = {s}, p = {p}: fixed {fixed:?}, dynamic {dynamic:?}"),
                }
                let pr = &sd.prepared;
                let saved = [
                    pr.x.clone(),
                    pr.y.clone(),
                    pr.mc.clone(),
                    nalgebra::DMatrix::from_column_slice(p, 1, pr.a.as_slice()),
                    pr.bt.clone(),
                ];
                sys.solve(&mut sd, &u, Some(&i)).unwrap();
                let qdd_dynamic = sd.qdd().clone();
                sys.prepare(&mut sd, &q, &qd).unwrap();
                sys.solve(&mut sd, &u, Some(&i)).unwrap();
                let pr = &sd.prepared;
                let now = [
                    pr.x.clone(),
                    pr.y.clone(),
                    pr.mc.clone(),
                    nalgebra::DMatrix::from_column_slice(p, 1, pr.a.as_slice()),
                    pr.bt.clone(),
                ];
                for (name, (a, b)) in ["X", "Y", "m_c", "a", "bT"]
                    .iter()
                    .zip(now.iter().zip(&saved))
                {
                    assert_eq!(a, b, "s = {s}, p = {p}: {name}");
                }
                assert_eq!(sd.qdd(), &qdd_dynamic, "s = {s}, p = {p}: qdd");
                compared += 1;
            }
            assert!(
                compared >= 10,
                "s = {s}, p = {p}: {compared} consistent states"
            );
        }
    }
}

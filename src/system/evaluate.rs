//! Evaluation of the braced system: the input-independent part (`prepare`) and the solve.

use super::{Actuation, BracedSystem, Limit, Solver, SystemData};
use crate::dynamics::crba::{crba_pass, gravity_from_composites};
use crate::dynamics::kinematics::{cached_point_terms, update_positions, update_velocities};
use crate::dynamics::rnea::rnea_pass;
use crate::error::{Error, Result, check_vector};
use crate::linalg::{col_mut, view, view_mut};
use faer::Par;
use faer::dyn_stack::MemStack;
use faer::linalg::lu::partial_pivoting as plu;
use nalgebra::DVector;

impl BracedSystem {
    /// Computes everything that does not depend on the input at state `(q, q̇)`: M̃, n, g,
    /// the contact rows J_c, J_t, W, γ, residuals, the Cholesky factor of M̃, m_c and the
    /// reaction coefficients a, bᵀ. Allocation-free.
    ///
    /// `q`, `qd`: length s.
    ///
    /// # Errors
    /// Wrong lengths or non-finite entries; [`Error::InconsistentContact`] when m_c is singular
    /// or has a non-positive diagonal entry, or a surface gradient vanishes; a mass matrix that
    /// is not positive definite.
    pub fn prepare(&self, sd: &mut SystemData, q: &[f64], qd: &[f64]) -> Result<()> {
        self.check_data(sd)?;
        sd.prepared = false;
        sd.cmap_valid = false;
        let s = self.dof();
        check_vector("q", q, s)?;
        check_vector("qd", qd, s)?;
        sd.q.as_mut_slice().copy_from_slice(q);
        sd.qd.as_mut_slice().copy_from_slice(qd);
        let model = self.model();
        update_positions(model, &mut sd.data, q);
        update_velocities(model, &mut sd.data, qd);
        crba_pass(model, &mut sd.data);
        rnea_pass(model, &mut sd.data, None, true);
        gravity_from_composites(model, &sd.data, sd.gravity.as_mut_slice());
        sd.mass.copy_from(&sd.data.mass_matrix);
        for j in 0..s {
            sd.mass[(j, j)] += self.armature[j];
            sd.nle[j] = sd.data.tau[j] + self.damping[j] * qd[j];
        }
        self.contact_rows(sd)?;
        self.factor(sd)?;
        sd.prepared = true;
        Ok(())
    }

    /// Solves for q̈, f_n, f_t and di/dt at the prepared state with input `u` (length s:
    /// torque, current or voltage by the actuation mode). `current` (length s) is the motor
    /// current state, required in voltage mode and ignored otherwise. Inputs beyond a motor's
    /// voltage or current limit are clipped (see [`SystemData::saturated`]).
    ///
    /// # Errors
    /// No preceding [`prepare`](Self::prepare); wrong lengths or non-finite entries.
    pub fn solve(&self, sd: &mut SystemData, u: &[f64], current: Option<&[f64]>) -> Result<()> {
        self.check_data(sd)?;
        if !sd.prepared {
            return Err(Error::invalid_parameter(
                "system data",
                "solve needs a successful prepare at the same state first",
            ));
        }
        self.apply_input(sd, u, current)?;
        match self.settings().solver {
            Solver::Structured => self.solve_structured(sd),
            Solver::General => self.solve_general(sd)?,
        }
        self.finish_currents(sd);
        Ok(())
    }

    /// Forward dynamics: [`prepare`](Self::prepare) at `(q, q̇)` then [`solve`](Self::solve)
    /// with input `u`. Results in `sd` ([`SystemData::qdd`], [`SystemData::normal_forces`], ...).
    ///
    /// # Errors
    /// As `prepare` and `solve`.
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
        Ok((&sd.a, &sd.bt))
    }

    /// The constrained map from joint torque to acceleration at the prepared state:
    /// `q̈ = Q τ + q̈₀` with `Q = M̃⁻¹ − M̃⁻¹Wᵀ bᵀ` (s × s) and `q̈₀ = M̃⁻¹Wᵀ a − M̃⁻¹ n` (s).
    /// Computed on first use after each `prepare` and cached.
    ///
    /// # Errors
    /// No preceding `prepare`.
    pub fn constrained_map<'d>(
        &self,
        sd: &'d mut SystemData,
    ) -> Result<(&'d nalgebra::DMatrix<f64>, &'d DVector<f64>)> {
        self.check_data(sd)?;
        if !sd.prepared {
            return Err(Error::invalid_parameter(
                "system data",
                "constrained_map needs a successful prepare first",
            ));
        }
        if !sd.cmap_valid {
            sd.minv.fill_with_identity();
            sd.factor.solve_mut(&sd.chol, &mut sd.minv, &mut sd.stack);
            sd.cmap.copy_from(&sd.minv);
            sd.cmap_offset.gemv(-1.0, &sd.minv, &sd.nle, 0.0);
            if sd.p > 0 {
                sd.cmap.gemm(-1.0, &sd.y, &sd.bt, 1.0);
                sd.cmap_offset.gemv(1.0, &sd.y, &sd.a, 1.0);
            }
            sd.cmap_valid = true;
        }
        Ok((&sd.cmap, &sd.cmap_offset))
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
            || sd.aug.nrows() != self.augmented_dim()
        {
            return Err(Error::DimensionMismatch {
                argument: "system data (buffers made for another system)",
                expected: self.augmented_dim(),
                actual: sd.aug.nrows(),
            });
        }
        Ok(())
    }

    fn contact_rows(&self, sd: &mut SystemData) -> Result<()> {
        let model = self.model();
        let eps2 = self.settings().friction_regularization.powi(2);
        let baumgarte = self.settings().baumgarte;
        for (i, c) in self.contacts().iter().enumerate() {
            let id = c.point();
            let (r, rd, drift) = cached_point_terms(model, &sd.data, id, &mut sd.jp);
            let surface = c.surface();
            let g = surface.gradient(&r);
            let gn = g.norm();
            if !(gn > 1e-12 && gn.is_finite()) {
                return Err(Error::InconsistentContact {
                    contact: c.name().to_string(),
                    reason: format!(
                        "the surface gradient vanishes at the point r = {:?} m; the normal is undefined",
                        r.as_slice()
                    ),
                });
            }
            let n = g / gn;
            let rdn = n.dot(&rd);
            let rt = rd - n * rdn;
            let speed = rt.norm();
            let t = rt / (speed * speed + eps2).sqrt();
            let k = c.friction();
            for j in 0..sd.s {
                let col = sd.jp.column(j);
                let jc = n.dot(&col);
                let jt = t.dot(&col);
                sd.jc[(i, j)] = jc;
                sd.jt[(i, j)] = jt;
                sd.w[(i, j)] = jc - k * jt;
            }
            let value = surface.value(&r);
            let rate = g.dot(&rd);
            let mut gamma = -(n.dot(&drift) + surface.curvature(&r, &rd) / gn);
            if let Some(b) = baumgarte {
                gamma -= (b.alpha * rate + b.beta * value) / gn;
            }
            sd.gamma[i] = gamma;
            sd.residual[i] = value;
            sd.residual_rate[i] = rate;
            sd.sliding_speed[i] = speed;
        }
        Ok(())
    }

    /// Cholesky of M̃, `X = M̃⁻¹J_cᵀ`, `Y = M̃⁻¹Wᵀ`, `m_c = J_c Y`, and `a`, `bᵀ`.
    fn factor(&self, sd: &mut SystemData) -> Result<()> {
        if !sd.factor.refactor(&sd.mass, &mut sd.chol, &mut sd.stack) {
            return Err(Error::invalid_parameter(
                "mass matrix",
                "M + J_m is not positive definite at this configuration: a joint moves no inertia",
            ));
        }
        let (s, p) = (sd.s, sd.p);
        if p == 0 {
            return Ok(());
        }
        sd.x.tr_copy_from(&sd.jc);
        sd.factor.solve_mut(&sd.chol, &mut sd.x, &mut sd.stack);
        if self.contacts().iter().any(|c| c.friction() != 0.0) {
            sd.y.tr_copy_from(&sd.w);
            sd.factor.solve_mut(&sd.chol, &mut sd.y, &mut sd.stack);
        } else {
            sd.y.copy_from(&sd.x);
        }
        for i in 0..p {
            for k in 0..p {
                sd.mc[(i, k)] = (0..s).map(|j| sd.jc[(i, j)] * sd.y[(j, k)]).sum();
            }
        }
        for (i, c) in self.contacts().iter().enumerate() {
            // The frictionless value J_c,i M̃⁻¹ J_c,iᵀ > 0 unless the point cannot move along n̂.
            let frictionless: f64 = (0..s).map(|j| sd.jc[(i, j)] * sd.x[(j, i)]).sum();
            let scale: f64 = (0..s).map(|j| sd.jc[(i, j)].powi(2)).sum();
            if !(frictionless > 1e-12 * scale.max(1e-300)) {
                return Err(Error::InconsistentContact {
                    contact: c.name().to_string(),
                    reason: format!(
                        "the point cannot move along the surface normal in this configuration \
                         (J_c M̃⁻¹ J_cᵀ = {frictionless:e}): the contact force is undetermined"
                    ),
                });
            }
            let mii = sd.mc[(i, i)];
            if !(mii > 1e-9 * frictionless) {
                return Err(Error::InconsistentContact {
                    contact: c.name().to_string(),
                    reason: format!(
                        "m_c[{i},{i}] = {mii:e} ≤ 0 (frictionless {frictionless:e}) with friction K = {}: \
                         the rigid contact problem has no consistent solution (Painlevé); reduce the friction",
                        c.friction()
                    ),
                });
            }
        }
        // a = m_c⁻¹ (γ + Xᵀ n),  bᵀ = m_c⁻¹ Xᵀ.
        for i in 0..p {
            sd.a[i] = sd.gamma[i] + (0..s).map(|j| sd.x[(j, i)] * sd.nle[j]).sum::<f64>();
            for j in 0..s {
                sd.bt[(i, j)] = sd.x[(j, i)];
            }
        }
        if p == 1 {
            let inv = 1.0 / sd.mc[(0, 0)];
            sd.a[0] *= inv;
            for j in 0..s {
                sd.bt[(0, j)] *= inv;
            }
            return Ok(());
        }
        sd.mc_lu.copy_from(&sd.mc);
        let (_, perm) = plu::factor::lu_in_place(
            view_mut(&mut sd.mc_lu),
            &mut sd.mc_perm,
            &mut sd.mc_perm_inv,
            Par::Seq,
            MemStack::new(&mut sd.stack),
            Default::default(),
        );
        let scale = (0..p).map(|i| sd.mc[(i, i)].abs()).fold(0.0, f64::max);
        for k in 0..p {
            if !(sd.mc_lu[(k, k)].abs() > 1e-10 * scale) {
                let row = sd.mc_perm[k];
                return Err(Error::InconsistentContact {
                    contact: self.contacts()[row].name().to_string(),
                    reason: format!(
                        "the contact matrix m_c is singular (pivot {k} = {:e}): this contact's \
                         constraint depends on the others (redundant or conflicting contacts)",
                        sd.mc_lu[(k, k)]
                    ),
                });
            }
        }
        let lu = view(&sd.mc_lu);
        plu::solve::solve_in_place(
            lu,
            lu,
            perm,
            col_mut(&mut sd.a),
            Par::Seq,
            MemStack::new(&mut sd.stack),
        );
        plu::solve::solve_in_place(
            lu,
            lu,
            perm,
            view_mut(&mut sd.bt),
            Par::Seq,
            MemStack::new(&mut sd.stack),
        );
        Ok(())
    }

    /// Clips the input, sets τ and the current used this evaluation.
    fn apply_input(&self, sd: &mut SystemData, u: &[f64], current: Option<&[f64]>) -> Result<()> {
        let s = self.dof();
        check_vector("u", u, s)?;
        sd.saturated.fill(None);
        match self.actuation() {
            Actuation::Torque => {
                sd.input.as_mut_slice().copy_from_slice(u);
                sd.tau.copy_from(&sd.input);
                sd.current.fill(0.0);
            }
            Actuation::Current => {
                for j in 0..s {
                    let lim = self.current_limit[j];
                    let i = u[j].clamp(-lim, lim);
                    sd.saturated[j] = (i != u[j]).then_some(Limit::Current);
                    sd.input[j] = i;
                    sd.current[j] = i;
                    sd.tau[j] = self.km[j] * i;
                }
            }
            Actuation::Voltage => {
                let Some(i) = current else {
                    return Err(Error::invalid_parameter(
                        "current",
                        "voltage actuation needs the motor current state",
                    ));
                };
                check_vector("current", i, s)?;
                for j in 0..s {
                    let lim = self.voltage_limit[j];
                    let v = u[j].clamp(-lim, lim);
                    sd.saturated[j] = (v != u[j]).then_some(Limit::Voltage);
                    sd.input[j] = v;
                    sd.current[j] = i[j];
                    sd.tau[j] = self.km[j] * i[j];
                }
            }
        }
        Ok(())
    }

    /// `f_n = a − bᵀτ`, `q̈ = M̃⁻¹(τ − n + Wᵀ f_n)`.
    fn solve_structured(&self, sd: &mut SystemData) {
        let (s, p) = (sd.s, sd.p);
        for i in 0..p {
            sd.f_n[i] = sd.a[i] - (0..s).map(|j| sd.bt[(i, j)] * sd.tau[j]).sum::<f64>();
        }
        for j in 0..s {
            sd.qdd[j] =
                sd.tau[j] - sd.nle[j] + (0..p).map(|i| sd.w[(i, j)] * sd.f_n[i]).sum::<f64>();
        }
        sd.factor.solve_mut(&sd.chol, &mut sd.qdd, &mut sd.stack);
        if self.actuation().has_current_state() {
            for j in 0..sd.s {
                sd.di_dt[j] =
                    (sd.input[j] - self.resistance[j] * sd.current[j] - self.km[j] * sd.qd[j])
                        / self.inductance[j];
            }
        }
    }

    /// Friction magnitudes, and the current limit in voltage mode (di/dt = 0 at the limit when
    /// it would push further out).
    fn finish_currents(&self, sd: &mut SystemData) {
        for (i, c) in self.contacts().iter().enumerate() {
            sd.f_t[i] = c.friction() * sd.f_n[i];
        }
        if self.actuation().has_current_state() {
            for j in 0..sd.s {
                let lim = self.current_limit[j];
                let i = sd.current[j];
                if (i >= lim && sd.di_dt[j] > 0.0) || (i <= -lim && sd.di_dt[j] < 0.0) {
                    sd.di_dt[j] = 0.0;
                    sd.saturated[j] = Some(Limit::Current);
                }
            }
        } else {
            sd.di_dt.fill(0.0);
        }
    }
}

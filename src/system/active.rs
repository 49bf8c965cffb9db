//! Contacts that make and break: modes, the exact active set, Coulomb stick–slip, velocity
//! jumps (impacts).
//!
//! # Rows
//! Each contact i offers three constraint rows (1 × s): the normal `J_n,i = n̂ᵀJ_p` and the
//! tangents `J_t,ik = t̂ₖᵀJ_p` (k = 1, 2; t̂₁, t̂₂ an orthonormal basis of the tangent plane,
//! t̂₁ along the world axis least aligned with n̂). Under the current [`ContactMode`]s the rows
//! in force are the normal rows of closed contacts and, under [`FrictionModel::Coulomb`], the
//! tangent rows of sticking ones (m ≤ 3p rows). A tangent row is dropped when the point cannot
//! move along it: its residual in the M̃⁻¹ metric after the rows of the same contact before it,
//! `d = G_kk − gᵀG⁻¹g` with `G = J M̃⁻¹ Jᵀ`, is below 1e-10 G_kk (the paper arm's x direction,
//! a zero row). Across contacts, a sticking tangent row whose residual after all the rows
//! in force before it is below 1e-10 G_rr is dropped too (two points rigidly linked along a
//! direction, like the paper arm's elbow and wrist both on the table with link 3 flat: the
//! kept row carries their common tangential force). Friction folds into the force map of a
//! normal row:
//! `W_i = J_n,i − Σₖ φ_ik J_t,ik` with φ = μ_k ŝ for a sliding contact (ŝ the unit sliding
//! direction in tangent coordinates, exact Coulomb, no ε), φ = K t̂ (regularized direction) under
//! [`FrictionModel::Regularized`], φ = 0 for sticking or frictionless ones.
//!
//! With J (m × s) the rows in force, W their force maps (tangent rows: W = J) and γ their
//! right-hand sides, the forces λ (m, N) solve `J M̃⁻¹ Wᵀ λ = γ + J M̃⁻¹ (n − τ)`, i.e.
//! `λ = A − Bᵀτ`, `A = m_c⁻¹(γ + J M̃⁻¹ n)`, `Bᵀ = m_c⁻¹ J M̃⁻¹` (m_c = J M̃⁻¹ Wᵀ, m × m, LU with
//! partial pivoting). The normal rows are scattered into `(a, bᵀ)` of
//! [`SystemData::reaction_coefficients`] (p, p × s; zero rows for open contacts), the tangent
//! rows into [`SystemData::tangential_coefficients`] (2p, 2p × s; zero unless sticking).
//!
//! # The active set (acceleration level)
//! At the start of a run and at every event, the modes are chosen by the linear
//! complementarity problem of the candidate contacts (closed ones, and open ones at rest on
//! their surface): with `w = J q̈ − γ` (m/s², the rows' accelerations),
//! `w = q₀ + M λ`, `q₀ = J M̃⁻¹ (τ − n) − γ`, `M = J M̃⁻¹ Wᵀ`, a unilateral normal row satisfies
//! `λ ≥ 0, w ≥ 0, λ w = 0`; bilateral normal rows and sticking tangent rows `w = 0`. It is
//! solved exactly by enumerating the 2^k subsets of the k unilateral candidates that are
//! active (all active first), solving `M_AA λ_A = −q₀_A` and testing the signs (relative
//! tolerance 1e-11): no iteration with a tolerance. Frictionless or sticking, M = J M̃⁻¹ Jᵀ is
//! symmetric positive definite once dependent rows are dropped, hence a P-matrix, and the LCP
//! has exactly one solution: the enumeration finds it. A sticking contact whose force leaves the
//! cone, |λ_t| > μ_s λ_n, then slides along ŝ = −λ_t/|λ_t| (the way it would accelerate without
//! the tangential force) and the LCP is solved again. When no subset is consistent with the
//! sticking contacts held (a sticking force or impulse that would need a pull), they are tried
//! sliding (along the sliding velocity, else the free tangential acceleration): at most
//! 2p + 1 rounds. With sliding friction M is not symmetric and the LCP may have no solution (Painlevé): that gives
//! [`Error::InconsistentContact`] naming the first unilateral candidate. Between events the
//! modes are held.
//!
//! # Velocity jumps (impacts)
//! At a touch-down the velocity jumps by `Δq̇ = M̃⁻¹ Wᵀ Λ` with impulses Λ (N·s) from the same
//! LCP at velocity level: `w = J q̇⁺ − target`, `q₀ = J q̇⁻ + e_i min(J_n,i q̇⁻, 0)` for the
//! normal rows (Newton restitution `v_n⁺ ≥ −e v_n⁻` with complementarity; e = 0 for the contacts
//! already closed), `q₀ = J_t q̇⁻` for the tangent rows (stick at impact). A tangential impulse
//! outside the cone |Λ_t| ≤ μ_s Λ_n becomes a sliding impulse `−μ_k Λ_n ŝ`. The kinetic energy
//! removed, ½q̇⁻ᵀM̃q̇⁻ − ½q̇⁺ᵀM̃q̇⁺ (J), is kept. Under the regularized model the impulse is
//! frictionless.

use super::{BracedSystem, FrictionModel, SystemData};
use crate::contact::ContactMode;
use crate::error::{Error, Result};
use nalgebra::{DMatrix, Vector3};

/// Below this sliding speed (m/s) a sliding contact keeps its stored direction ŝ instead of
/// the velocity's (at the start of sliding the speed is 0).
pub const SLIDE_SPEED_FLOOR: f64 = 1e-12;

/// A contact counts as at rest on its surface, a candidate of the mode selection while open,
/// when |C| ≤ this (m) and |Ċ| ≤ this (m/s).
pub const AT_REST_TOLERANCE: f64 = 1e-9;

/// Relative tolerance of the sign tests of the enumeration.
const SIGN_TOLERANCE: f64 = 1e-11;

/// Largest number of unilateral candidates the enumeration takes (2^16 subsets).
const MAX_CANDIDATES: usize = 16;

/// The level of a mode selection.
#[derive(Clone, Copy, PartialEq, Eq)]
pub(crate) enum Level {
    /// Accelerations and forces.
    Acceleration,
    /// Velocities and impulses; `cone`: test the friction cone (false for a projection).
    Impulse { cone: bool },
}

/// The tangent basis of a unit normal: t̂₁ along the world axis least aligned with n̂.
pub(crate) fn tangent_basis(n: &Vector3<f64>) -> [Vector3<f64>; 2] {
    let k = (0..3)
        .min_by(|&a, &b| n[a].abs().total_cmp(&n[b].abs()))
        .unwrap_or(0);
    let mut e = Vector3::zeros();
    e[k] = 1.0;
    let t1 = (e - n * n.dot(&e)).normalize();
    [t1, n.cross(&t1)]
}

/// `Σⱼ a[(r, j)] b[(j, c)]`: a row of `a` times a column of `b`.
#[inline]
fn row_col(a: &DMatrix<f64>, r: usize, b: &DMatrix<f64>, c: usize) -> f64 {
    (0..a.ncols()).map(|j| a[(r, j)] * b[(j, c)]).sum()
}

/// LU with partial pivoting of the leading m × m block of `a`, in place; false if a pivot is
/// below 1e-13 of the largest entry (singular).
pub(crate) fn lu_factor(a: &mut DMatrix<f64>, m: usize, piv: &mut [usize]) -> bool {
    let mut scale = 0.0f64;
    for j in 0..m {
        for i in 0..m {
            scale = scale.max(a[(i, j)].abs());
        }
    }
    for k in 0..m {
        let mut p = k;
        for i in k + 1..m {
            if a[(i, k)].abs() > a[(p, k)].abs() {
                p = i;
            }
        }
        if !(a[(p, k)].abs() > 1e-13 * scale) {
            return false;
        }
        piv[k] = p;
        if p != k {
            for j in 0..m {
                a.swap((k, j), (p, j));
            }
        }
        let d = a[(k, k)];
        for i in k + 1..m {
            let l = a[(i, k)] / d;
            a[(i, k)] = l;
            for j in k + 1..m {
                a[(i, j)] -= l * a[(k, j)];
            }
        }
    }
    true
}

/// Solves with the factor of [`lu_factor`]: `b` (length ≥ m) holds the right-hand side and
/// gets the solution.
pub(crate) fn lu_solve(a: &DMatrix<f64>, m: usize, piv: &[usize], b: &mut [f64]) {
    for k in 0..m {
        b.swap(k, piv[k]);
    }
    for i in 0..m {
        let mut v = b[i];
        for k in 0..i {
            v -= a[(i, k)] * b[k];
        }
        b[i] = v;
    }
    for i in (0..m).rev() {
        let mut v = b[i];
        for k in i + 1..m {
            v -= a[(i, k)] * b[k];
        }
        b[i] = v / a[(i, i)];
    }
}

impl BracedSystem {
    /// Whether this system uses the active-set path: some contact is unilateral, or friction
    /// is exact Coulomb. (Every contact bilateral under the regularized model: the paper's
    /// algebra, unchanged.)
    pub fn uses_active_set(&self) -> bool {
        self.settings().friction_model == FrictionModel::Coulomb
            || self.contacts().iter().any(|c| !c.is_bilateral())
    }

    /// The closed mode a contact takes by default: sticking under Coulomb friction with
    /// μ_s > 0, sliding (f_t = −μ_k f_n ŝ, or no friction) otherwise; sticking under the
    /// regularized model (which has no stick–slip: the mode only says "closed").
    pub(crate) fn closed_mode(&self, c: usize) -> ContactMode {
        let contact = &self.contacts()[c];
        match self.settings().friction_model {
            FrictionModel::Coulomb if contact.static_friction() == 0.0 => ContactMode::Sliding,
            _ => ContactMode::Sticking,
        }
    }

    /// The modes of fresh data: every contact closed ([`closed_mode`](Self::closed_mode)).
    pub(crate) fn default_modes(&self) -> Vec<ContactMode> {
        (0..self.contact_count())
            .map(|c| self.closed_mode(c))
            .collect()
    }

    /// Whether contact c is closed and has Coulomb friction that can stick or slide.
    fn coulomb(&self, c: usize) -> bool {
        self.settings().friction_model == FrictionModel::Coulomb
            && self.contacts()[c].static_friction() > 0.0
    }

    /// The contact rows of the active-set path (see the module docs); fills the legacy
    /// accessors too (J_c, J_t with the regularized direction, W, γ, residuals, speeds).
    pub(crate) fn contact_rows_active(&self, sd: &mut SystemData) -> Result<()> {
        let eps2 = self.settings().friction_regularization.powi(2);
        let regularized = self.settings().friction_model == FrictionModel::Regularized;
        let p = sd.p;
        let pr = &mut sd.prepared;
        let jp = &mut sd.scratch.jp;
        for (i, c) in self.contacts().iter().enumerate() {
            let geo = self.contact_geometry(c, &sd.data, jp)?;
            let (n, rd, drift, speed) = (geo.n, geo.velocity, geo.drift, geo.speed);
            let treg = geo.sliding / (speed * speed + eps2).sqrt();
            let tb = tangent_basis(&n);
            let ac = &mut pr.active;
            ac.tangents[i] = tb;
            let vt = [tb[0].dot(&rd), tb[1].dot(&rd)];
            ac.phi_reg[2 * i] = c.friction() * tb[0].dot(&treg);
            ac.phi_reg[2 * i + 1] = c.friction() * tb[1].dot(&treg);
            // The sliding direction follows the velocity while it points forward; once the
            // velocity turns back (past a stick event) the held direction stays, so that the
            // mode is fixed between events and the stick event is located exactly.
            if speed > SLIDE_SPEED_FLOOR
                && (vt[0] * ac.slide[2 * i] + vt[1] * ac.slide[2 * i + 1] > 0.0
                    || pr.modes[i] != ContactMode::Sliding)
            {
                ac.slide[2 * i] = vt[0] / speed;
                ac.slide[2 * i + 1] = vt[1] / speed;
            }
            let phi = match pr.modes[i] {
                ContactMode::Open => [0.0, 0.0],
                _ if regularized => [ac.phi_reg[2 * i], ac.phi_reg[2 * i + 1]],
                ContactMode::Sliding => {
                    let mu = c.friction();
                    [mu * ac.slide[2 * i], mu * ac.slide[2 * i + 1]]
                }
                ContactMode::Sticking => [0.0, 0.0],
            };
            ac.phi[2 * i] = phi[0];
            ac.phi[2 * i + 1] = phi[1];
            let (t1, t2) = (p + 2 * i, p + 2 * i + 1);
            for j in 0..sd.s {
                let col = jp.column(j);
                let jn = n.dot(&col);
                let (j1, j2) = (tb[0].dot(&col), tb[1].dot(&col));
                ac.jall[(i, j)] = jn;
                ac.jall[(t1, j)] = j1;
                ac.jall[(t2, j)] = j2;
                pr.jc[(i, j)] = jn;
                pr.jt[(i, j)] = treg.dot(&col);
                pr.w[(i, j)] = jn - phi[0] * j1 - phi[1] * j2;
            }
            ac.gall[i] = geo.gamma;
            ac.gall[t1] = -tb[0].dot(&drift);
            ac.gall[t2] = -tb[1].dot(&drift);
            ac.vall[i] = geo.normal_rate;
            ac.vall[t1] = vt[0];
            ac.vall[t2] = vt[1];
            pr.gamma[i] = geo.gamma;
            pr.residual[i] = geo.value;
            pr.residual_rate[i] = geo.rate;
            pr.sliding_speed[i] = speed;
        }
        Ok(())
    }

    /// Cholesky of M̃, `M̃⁻¹J_allᵀ`, the rank test of the tangent rows, Y, m_c (p × p, for
    /// the accessors) and the coefficients of the rows in force.
    pub(crate) fn factor_active(&self, sd: &mut SystemData) -> Result<()> {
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
        let ac = &mut pr.active;
        ac.xall.tr_copy_from(&ac.jall);
        pr.factor.solve_mut(&pr.chol, &mut ac.xall, stack);
        for i in 0..p {
            let (t1, t2) = (p + 2 * i, p + 2 * i + 1);
            for j in 0..s {
                pr.x[(j, i)] = ac.xall[(j, i)];
                pr.y[(j, i)] = ac.xall[(j, i)]
                    - ac.phi[2 * i] * ac.xall[(j, t1)]
                    - ac.phi[2 * i + 1] * ac.xall[(j, t2)];
            }
            // Rank test of the tangent rows in the M̃⁻¹ metric, after the normal row.
            let gnn = row_col(&ac.jall, i, &ac.xall, i);
            let g11 = row_col(&ac.jall, t1, &ac.xall, t1);
            let g22 = row_col(&ac.jall, t2, &ac.xall, t2);
            let g1n = row_col(&ac.jall, t1, &ac.xall, i);
            let g2n = row_col(&ac.jall, t2, &ac.xall, i);
            let g12 = row_col(&ac.jall, t1, &ac.xall, t2);
            let floor = 1e-12 * gnn.max(1e-300);
            let d1 = g11 - g1n * g1n / gnn;
            let keep1 = g11 > floor && d1 > 1e-10 * g11;
            let (d2, c12) = if keep1 {
                let c = g12 - g1n * g2n / gnn;
                (g22 - g2n * g2n / gnn - c * c / d1, c)
            } else {
                (g22 - g2n * g2n / gnn, 0.0)
            };
            let _ = c12;
            ac.reachable[2 * i] = keep1;
            ac.reachable[2 * i + 1] = g22 > floor && d2 > 1e-10 * g22;
        }
        for i in 0..p {
            for k in 0..p {
                pr.mc[(i, k)] = (0..s).map(|j| pr.jc[(i, j)] * pr.y[(j, k)]).sum();
            }
        }
        for (i, c) in self.contacts().iter().enumerate() {
            if !pr.modes[i].is_closed() {
                continue;
            }
            let frictionless = row_col(&pr.jc, i, &pr.x, i);
            let scale: f64 = (0..s).map(|j| pr.jc[(i, j)].powi(2)).sum();
            if !(frictionless > 1e-12 * scale.max(1e-300)) {
                return Err(Error::InconsistentContact {
                    contact: c.name().to_string(),
                    reason: format!(
                        "the point cannot move along the surface normal in this configuration \
                         (J_c M̃⁻¹ J_cᵀ = {frictionless:e}): the contact force is undetermined"
                    ),
                });
            }
            let mii = pr.mc[(i, i)];
            if !(mii > 1e-9 * frictionless) {
                return Err(Error::InconsistentContact {
                    contact: c.name().to_string(),
                    reason: format!(
                        "m_c[{i},{i}] = {mii:e} ≤ 0 (frictionless {frictionless:e}) with friction \
                         μ_k = {}: the rigid contact problem has no consistent solution \
                         (Painlevé); reduce the friction",
                        c.friction()
                    ),
                });
            }
        }
        self.coefficients_active(sd)
    }

    /// The rows in force under the modes `modes` (into `ac.rows`).
    fn rows_in_force(&self, sd: &mut SystemData, trial: bool) {
        let p = sd.p;
        let pr = &mut sd.prepared;
        let ac = &mut pr.active;
        ac.rows.clear();
        for i in 0..p {
            let mode = if trial { ac.trial[i] } else { pr.modes[i] };
            if mode.is_closed() {
                ac.rows.push(i);
            }
        }
        for i in 0..p {
            let mode = if trial { ac.trial[i] } else { pr.modes[i] };
            if mode == ContactMode::Sticking && self.coulomb(i) {
                for k in 0..2 {
                    if ac.reachable[2 * i + k] {
                        ac.rows.push(p + 2 * i + k);
                    }
                }
            }
        }
        Self::drop_dependent_tangents(ac, p);
    }

    /// Drops the sticking tangent rows that depend on the rows before them, of any contact:
    /// residual `d = G_rr − gᵀG⁻¹g` below 1e-10 G_rr (G = J M̃⁻¹ Jᵀ, an incremental
    /// Cholesky over the independent rows kept). Two sticking points rigidly linked along a
    /// direction (the paper arm's elbow and wrist on the table with link 3 flat: both y rows
    /// are the same) repeat a row; the tangential force the dropped row would carry is taken
    /// by the row it repeats (their split is not determined). Normal rows are kept: a
    /// dependent normal row is left to the enumeration (a singular subset is not a solution).
    /// Uses `ac.lu` and `ac.piv` as scratch (they are rewritten by the solve that follows).
    fn drop_dependent_tangents(ac: &mut super::data::Active, p: usize) {
        let g = |ac: &super::data::Active, a: usize, b: usize| row_col(&ac.jall, a, &ac.xall, b);
        let (mut kept, mut basis) = (0, 0);
        for idx in 0..ac.rows.len() {
            let r = ac.rows[idx];
            let grr = g(ac, r, r);
            let mut d = grr;
            for b in 0..basis {
                let mut l = g(ac, r, ac.piv[b]);
                for c in 0..b {
                    l -= ac.lu[(basis, c)] * ac.lu[(b, c)];
                }
                l /= ac.lu[(b, b)];
                ac.lu[(basis, b)] = l;
                d -= l * l;
            }
            let independent = d > 1e-10 * grr;
            if r >= p && !independent {
                continue;
            }
            if independent {
                ac.lu[(basis, basis)] = d.sqrt();
                ac.piv[basis] = r;
                basis += 1;
            }
            ac.rows[kept] = r;
            kept += 1;
        }
        ac.rows.truncate(kept);
    }

    /// `M̃⁻¹ W_cᵀ` of row c (a normal row with its friction φ folded in), entry j.
    #[inline]
    fn y_entry(ac: &super::data::Active, p: usize, c: usize, j: usize) -> f64 {
        if c < p {
            ac.xall[(j, c)]
                - ac.phi[2 * c] * ac.xall[(j, p + 2 * c)]
                - ac.phi[2 * c + 1] * ac.xall[(j, p + 2 * c + 1)]
        } else {
            ac.xall[(j, c)]
        }
    }

    /// m_c of the rows in force into `ac.mat` (m × m).
    fn block(ac: &mut super::data::Active, p: usize, s: usize) {
        let m = ac.rows.len();
        for a in 0..m {
            let r = ac.rows[a];
            for b in 0..m {
                let c = ac.rows[b];
                ac.mat[(a, b)] = (0..s)
                    .map(|j| ac.jall[(r, j)] * Self::y_entry(ac, p, c, j))
                    .sum();
            }
        }
    }

    /// A and Bᵀ of the rows in force, scattered into (a, bᵀ) and the tangential coefficients.
    fn coefficients_active(&self, sd: &mut SystemData) -> Result<()> {
        self.rows_in_force(sd, false);
        let (s, p) = (sd.s, sd.p);
        let pr = &mut sd.prepared;
        let ac = &mut pr.active;
        let m = ac.rows.len();
        Self::block(ac, p, s);
        ac.lu.copy_from(&ac.mat);
        if !lu_factor(&mut ac.lu, m, &mut ac.piv) {
            let rows: Vec<usize> = ac
                .rows
                .iter()
                .map(|&r| if r < p { r } else { (r - p) / 2 })
                .collect();
            let sub = DMatrix::from_fn(m, m, |a, b| ac.mat[(a, b)]);
            let dep = crate::linalg::dependent_rows(&sub, 0..m);
            let mut names: Vec<usize> = dep.into_iter().map(|a| rows[a]).collect();
            names.sort_unstable();
            names.dedup();
            return Err(Error::SingularMatrix {
                matrix: "the contact matrix m_c",
                contacts: self.contact_names(names),
            });
        }
        pr.a.fill(0.0);
        pr.bt.fill(0.0);
        ac.at.fill(0.0);
        ac.btt.fill(0.0);
        // A = m_c⁻¹ (γ + Xᵀn).
        for a in 0..m {
            let r = ac.rows[a];
            ac.rhs[a] = ac.gall[r] + (0..s).map(|j| ac.xall[(j, r)] * pr.nle[j]).sum::<f64>();
        }
        lu_solve(&ac.lu, m, &ac.piv, ac.rhs.as_mut_slice());
        for a in 0..m {
            ac.ar[a] = ac.rhs[a];
        }
        // Bᵀ = m_c⁻¹ Xᵀ, column by column.
        for j in 0..s {
            for a in 0..m {
                ac.rhs[a] = ac.xall[(j, ac.rows[a])];
            }
            lu_solve(&ac.lu, m, &ac.piv, ac.rhs.as_mut_slice());
            for a in 0..m {
                ac.br[(a, j)] = ac.rhs[a];
            }
        }
        for a in 0..m {
            let r = ac.rows[a];
            if r < p {
                pr.a[r] = ac.ar[a];
                for j in 0..s {
                    pr.bt[(r, j)] = ac.br[(a, j)];
                }
            } else {
                let k = r - p;
                ac.at[k] = ac.ar[a];
                for j in 0..s {
                    ac.btt[(k, j)] = ac.br[(a, j)];
                }
            }
        }
        Ok(())
    }

    /// Solve of the active-set path: `f_n = a − bᵀτ`, `f_t = a_t − b_tᵀτ`,
    /// `q̈ = M̃⁻¹(τ − n + Wᵀf_n + J_tᵀf_t)`, friction magnitudes and margins.
    pub(crate) fn solve_active(&self, sd: &mut SystemData) {
        let (s, p) = (sd.s, sd.p);
        let (pr, so) = (&sd.prepared, &mut sd.solution);
        let ac = &pr.active;
        pr.reaction_force(so.tau.as_slice(), so.f_n.as_mut_slice());
        for k in 0..2 * p {
            so.f_tan[k] = ac.at[k] - (0..s).map(|j| ac.btt[(k, j)] * so.tau[j]).sum::<f64>();
        }
        for j in 0..s {
            let normal: f64 = (0..p).map(|i| pr.w[(i, j)] * so.f_n[i]).sum();
            let tangential: f64 = (0..2 * p).map(|k| ac.jall[(p + k, j)] * so.f_tan[k]).sum();
            so.qdd[j] = so.tau[j] - pr.nle[j] + normal + tangential;
        }
        pr.factor
            .solve_mut(&pr.chol, &mut so.qdd, &mut sd.scratch.stack);
        for (i, c) in self.contacts().iter().enumerate() {
            let ft = so.f_tan[2 * i].hypot(so.f_tan[2 * i + 1]);
            let phi = ac.phi[2 * i].hypot(ac.phi[2 * i + 1]);
            match pr.modes[i] {
                ContactMode::Open => {
                    so.f_t[i] = 0.0;
                    so.margin[i] = 0.0;
                }
                ContactMode::Sticking if self.coulomb(i) => {
                    so.f_t[i] = ft;
                    so.margin[i] = c.static_friction() * so.f_n[i] - ft;
                }
                _ => {
                    so.f_t[i] = phi * so.f_n[i];
                    so.margin[i] = 0.0;
                }
            }
        }
    }

    /// The modes by the LCP of the module docs at the prepared state. Acceleration level: with
    /// the torque of the last `apply_input` (in `sd.solution.tau`). Impulse level: with the
    /// velocities of the prepared state and restitution `impacting[i]` for the impacting
    /// contacts (negative: not impacting). Candidates: `ac.candidate`. Writes the chosen modes into `ac.trial` and
    /// the multipliers (by all-rows index) into `ac.lam`.
    pub(crate) fn select(
        &self,
        sd: &mut SystemData,
        level: Level,
        impacting: &[f64],
    ) -> Result<()> {
        let (s, p) = (sd.s, sd.p);
        let r_all = 3 * p;
        {
            let pr = &mut sd.prepared;
            let ac = &mut pr.active;
            for a in 0..r_all {
                for b in 0..r_all {
                    ac.gram[(a, b)] = row_col(&ac.jall, a, &ac.xall, b);
                }
            }
            // Free values q₀ of every row.
            for r in 0..r_all {
                ac.q0[r] = match level {
                    Level::Acceleration => {
                        (0..s)
                            .map(|j| ac.xall[(j, r)] * (sd.solution.tau[j] - pr.nle[j]))
                            .sum::<f64>()
                            - ac.gall[r]
                    }
                    Level::Impulse { .. } => {
                        let v = ac.vall[r];
                        if r < p && impacting[r] >= 0.0 {
                            v + impacting[r] * v.min(0.0)
                        } else {
                            v
                        }
                    }
                };
            }
            ac.cand_list.clear();
            for i in 0..p {
                ac.forced[i] = level == Level::Acceleration
                    && pr.modes[i] == ContactMode::Sliding
                    && self.coulomb(i)
                    && pr.sliding_speed[i] > SLIDE_SPEED_FLOOR;
                if ac.candidate[i] && !self.contacts()[i].is_bilateral() {
                    ac.cand_list.push(i);
                }
            }
        }
        let k = sd.prepared.active.cand_list.len();
        if k > MAX_CANDIDATES {
            return Err(Error::invalid_parameter(
                "contacts",
                format!(
                    "{k} unilateral contacts closed at once: the exact active set takes at most {MAX_CANDIDATES}"
                ),
            ));
        }
        for _round in 0..=2 * p {
            let mut found = false;
            for mask in 0..(1usize << k) {
                self.set_trial(sd, level, mask);
                self.rows_in_force(sd, true);
                if self.try_subset(sd, s, p) {
                    found = true;
                    break;
                }
            }
            // No subset with the sticking contacts held: a closed candidate may have to
            // slide (a sticking force or impulse that would pull), so try them sliding.
            if !found && self.force_sliding(sd, level) {
                continue;
            }
            if !found {
                let c = sd.prepared.active.cand_list.first().copied().unwrap_or(0);
                return Err(Error::InconsistentContact {
                    contact: self.contacts()[c].name().to_string(),
                    reason: "no active set satisfies the contact complementarity conditions \
                             (f_n ≥ 0, normal acceleration ≥ 0): the rigid contact problem with \
                             sliding friction has no solution here (Painlevé)"
                        .to_string(),
                });
            }
            // Friction cone of the sticking contacts.
            let cone = !matches!(level, Level::Impulse { cone: false });
            let mut changed = false;
            let ac = &mut sd.prepared.active;
            for i in 0..p {
                if !(cone && ac.trial[i] == ContactMode::Sticking && self.coulomb(i)) {
                    continue;
                }
                let (l1, l2) = (ac.lam[p + 2 * i], ac.lam[p + 2 * i + 1]);
                let lt = l1.hypot(l2);
                let ln = ac.lam[i];
                let mu_s = self.contacts()[i].static_friction();
                if lt > mu_s * ln * (1.0 + SIGN_TOLERANCE) + 1e-300 && lt > 0.0 {
                    ac.slide[2 * i] = -l1 / lt;
                    ac.slide[2 * i + 1] = -l2 / lt;
                    let mu = self.contacts()[i].friction();
                    ac.phi[2 * i] = mu * ac.slide[2 * i];
                    ac.phi[2 * i + 1] = mu * ac.slide[2 * i + 1];
                    ac.forced[i] = true;
                    changed = true;
                }
            }
            if !changed {
                return Ok(());
            }
        }
        Ok(())
    }

    /// Makes every sticking Coulomb candidate not yet forced slide, along its sliding
    /// velocity (above [`SLIDE_SPEED_FLOOR`]), else along its free tangential acceleration
    /// (acceleration level; the stored direction if that vanishes too); says whether one
    /// changed. With sliding allowed the LCP covers every mode of a closed contact, so a
    /// failure after this is a true inconsistency.
    fn force_sliding(&self, sd: &mut SystemData, level: Level) -> bool {
        let p = sd.p;
        let pr = &mut sd.prepared;
        let ac = &mut pr.active;
        let mut changed = false;
        for i in 0..p {
            if !ac.candidate[i] || ac.forced[i] || !self.coulomb(i) {
                continue;
            }
            let (k0, k1) = (2 * i, 2 * i + 1);
            if pr.sliding_speed[i] <= SLIDE_SPEED_FLOOR && level == Level::Acceleration {
                let a = [
                    if ac.reachable[k0] { ac.q0[p + k0] } else { 0.0 },
                    if ac.reachable[k1] { ac.q0[p + k1] } else { 0.0 },
                ];
                let n = a[0].hypot(a[1]);
                if n > 0.0 {
                    ac.slide[k0] = a[0] / n;
                    ac.slide[k1] = a[1] / n;
                }
            }
            ac.forced[i] = true;
            changed = true;
        }
        changed
    }

    /// The trial modes and friction vectors of enumeration subset `mask` (bit b set: the
    /// b-th unilateral candidate open).
    fn set_trial(&self, sd: &mut SystemData, level: Level, mask: usize) {
        let p = sd.p;
        let regularized = self.settings().friction_model == FrictionModel::Regularized;
        let ac = &mut sd.prepared.active;
        for i in 0..p {
            let open_bit = ac
                .cand_list
                .iter()
                .position(|&c| c == i)
                .is_some_and(|b| mask & (1 << b) != 0);
            let (k0, k1) = (2 * i, 2 * i + 1);
            if !ac.candidate[i] || open_bit {
                ac.trial[i] = ContactMode::Open;
                ac.phi[k0] = 0.0;
                ac.phi[k1] = 0.0;
            } else if regularized {
                ac.trial[i] = ContactMode::Sticking;
                let impulse = level != Level::Acceleration;
                ac.phi[k0] = if impulse { 0.0 } else { ac.phi_reg[k0] };
                ac.phi[k1] = if impulse { 0.0 } else { ac.phi_reg[k1] };
            } else if ac.forced[i] || self.closed_mode(i) == ContactMode::Sliding {
                let mu = self.contacts()[i].friction();
                ac.trial[i] = ContactMode::Sliding;
                ac.phi[k0] = mu * ac.slide[k0];
                ac.phi[k1] = mu * ac.slide[k1];
            } else {
                ac.trial[i] = ContactMode::Sticking;
                ac.phi[k0] = 0.0;
                ac.phi[k1] = 0.0;
            }
        }
    }

    /// Solves the trial subset (rows in `ac.rows`) and tests the signs; the multipliers go
    /// into `ac.lam`.
    fn try_subset(&self, sd: &mut SystemData, s: usize, p: usize) -> bool {
        let ac = &mut sd.prepared.active;
        let m = ac.rows.len();
        for a in 0..m {
            let r = ac.rows[a];
            for b in 0..m {
                let c = ac.rows[b];
                ac.lu[(a, b)] = Self::m_entry(ac, p, r, c);
            }
            ac.rhs[a] = -ac.q0[r];
        }
        let _ = s;
        if !lu_factor(&mut ac.lu, m, &mut ac.piv) {
            return false;
        }
        lu_solve(&ac.lu, m, &ac.piv, ac.rhs.as_mut_slice());
        ac.lam.fill(0.0);
        let mut scale = 0.0f64;
        for a in 0..m {
            ac.lam[ac.rows[a]] = ac.rhs[a];
            scale = scale.max(ac.rhs[a].abs());
        }
        for &i in &ac.cand_list {
            if ac.trial[i].is_closed() {
                // Strict: a contact located at its lift-off (f_n just below 0) must open.
                let _ = scale;
                if ac.lam[i] < 0.0 {
                    return false;
                }
            } else {
                let w: f64 = ac.q0[i]
                    + ac.rows
                        .iter()
                        .map(|&c| Self::m_entry(ac, p, i, c) * ac.lam[c])
                        .sum::<f64>();
                if w < -SIGN_TOLERANCE * (1.0 + ac.q0[i].abs()) {
                    return false;
                }
            }
        }
        true
    }

    /// `J_r M̃⁻¹ W_cᵀ` from the Gram matrix and the friction of row c.
    #[inline]
    fn m_entry(ac: &super::data::Active, p: usize, r: usize, c: usize) -> f64 {
        if c < p {
            ac.gram[(r, c)]
                - ac.phi[2 * c] * ac.gram[(r, p + 2 * c)]
                - ac.phi[2 * c + 1] * ac.gram[(r, p + 2 * c + 1)]
        } else {
            ac.gram[(r, c)]
        }
    }

    /// Takes the trial modes of the last [`select`](Self::select) as the modes, noting the
    /// gap of each contact that opens, and recomputes the coefficients.
    pub(crate) fn adopt_modes(&self, sd: &mut SystemData) -> Result<()> {
        let p = sd.p;
        let pr = &mut sd.prepared;
        for i in 0..p {
            let (old, new) = (pr.modes[i], pr.active.trial[i]);
            if old.is_closed() && !new.is_closed() {
                pr.active.gap_ref[i] = pr.residual[i].min(0.0);
            }
            pr.modes[i] = new;
        }
        // The friction rows depend on the modes: recompute them at the same state.
        self.refresh_rows(sd)
    }

    /// Recomputes the contact rows and coefficients at the prepared state for the current
    /// modes (after a mode change; the rigid-body terms are unchanged).
    pub(crate) fn refresh_rows(&self, sd: &mut SystemData) -> Result<()> {
        self.contact_rows_active(sd)?;
        self.factor_active(sd)
    }

    /// Sets the candidates of a mode selection: every closed or bilateral contact, and the
    /// open ones at rest on their surface (|C|, |Ċ| ≤ [`AT_REST_TOLERANCE`]).
    pub(crate) fn mark_candidates(&self, sd: &mut SystemData) {
        let pr = &mut sd.prepared;
        for (i, c) in self.contacts().iter().enumerate() {
            pr.active.candidate[i] = c.is_bilateral()
                || pr.modes[i].is_closed()
                || (pr.residual[i].abs() <= AT_REST_TOLERANCE
                    && pr.residual_rate[i].abs() <= AT_REST_TOLERANCE);
        }
    }

    /// Chooses the modes at the prepared state by the acceleration-level LCP with input `u`
    /// (and the current state in voltage mode), then solves with them: the exact active set
    /// of the module docs. Candidates: the closed and bilateral contacts and the open ones at
    /// rest on their surface. Allocation-free.
    ///
    /// # Errors
    /// As [`solve`](Self::solve); [`Error::InconsistentContact`] when no active set is
    /// consistent (Painlevé), naming the contact.
    pub fn update_modes(
        &self,
        sd: &mut SystemData,
        u: &[f64],
        current: Option<&[f64]>,
    ) -> Result<()> {
        self.check_data(sd)?;
        if !sd.prepared.valid {
            return Err(Error::NotPrepared {
                call: "update_modes",
            });
        }
        if !sd.prepared.active.general {
            return self.solve(sd, u, current);
        }
        self.solve(sd, u, current)?;
        self.mark_candidates(sd);
        self.select(sd, Level::Acceleration, &[])?;
        self.adopt_modes(sd)?;
        self.solve(sd, u, current)
    }

    /// An impact at the prepared state (q, q̇⁻): the impulses of the velocity-level LCP of the
    /// module docs, with Newton restitution `restitution[i]` ∈ [0, 1] for the impacting
    /// contacts (negative: not impacting; length p) and complementarity (e = 0) for the closed
    /// ones; friction at impact sticks inside the cone, else slides. Read the impulses, Δq̇
    /// (q̇⁺ = q̇⁻ + Δq̇) and the energy removed with [`SystemData::last_impulses`]. The modes
    /// are unchanged. Allocation-free.
    ///
    /// # Errors
    /// [`Error::NotPrepared`]; a wrong length; [`Error::InconsistentContact`] when no impulse
    /// set is consistent.
    pub fn impact(&self, sd: &mut SystemData, restitution: &[f64]) -> Result<()> {
        self.check_data(sd)?;
        if !sd.prepared.valid {
            return Err(Error::NotPrepared { call: "impact" });
        }
        if restitution.len() != self.contact_count() {
            return Err(Error::DimensionMismatch {
                argument: "restitution",
                expected: self.contact_count(),
                actual: restitution.len(),
            });
        }
        if !sd.prepared.active.general {
            return Err(Error::invalid_parameter(
                "impact",
                "every contact is bilateral under the regularized model: nothing can impact",
            ));
        }
        self.velocity_jump(sd, restitution, true)
    }

    /// The velocity jump at the prepared state (q, q̇⁻): impulses by the velocity-level LCP
    /// of the module docs, with restitution `impacting[i]` for the impacting contacts
    /// (negative: not impacting) and complementarity for the closed ones. Writes the impulses, Δq̇ and the energy removed
    /// into the data (see [`SystemData::last_impulses`]); the caller applies Δq̇. With
    /// `cone = false` the tangential rows are projected without the cone test (a stick event's
    /// round-off correction).
    pub(crate) fn velocity_jump(
        &self,
        sd: &mut SystemData,
        impacting: &[f64],
        cone: bool,
    ) -> Result<()> {
        let (s, p) = (sd.s, sd.p);
        for i in 0..p {
            let closed = sd.prepared.modes[i].is_closed();
            sd.prepared.active.candidate[i] = closed || impacting[i] >= 0.0;
        }
        self.select(sd, Level::Impulse { cone }, impacting)?;
        let pr = &mut sd.prepared;
        let ac = &mut pr.active;
        ac.dqd.fill(0.0);
        for r in 0..3 * p {
            let l = ac.lam[r];
            if l == 0.0 {
                continue;
            }
            for j in 0..s {
                ac.dqd[j] += Self::y_entry(ac, p, r, j) * l;
            }
        }
        for i in 0..p {
            ac.imp_n[i] = ac.lam[i];
            let ln = ac.lam[i];
            let (l1, l2) = (ac.lam[p + 2 * i], ac.lam[p + 2 * i + 1]);
            ac.imp_t[i] = if l1 != 0.0 || l2 != 0.0 {
                l1.hypot(l2)
            } else {
                ac.phi[2 * i].hypot(ac.phi[2 * i + 1]) * ln
            };
        }
        // ΔT = ½q̇⁻ᵀM̃q̇⁻ − ½q̇⁺ᵀM̃q̇⁺ = −(q̇⁻ + ½Δq̇)ᵀ M̃ Δq̇.
        let mut lost = 0.0;
        for a in 0..s {
            let mut mv = 0.0;
            for b in 0..s {
                mv += pr.mass[(a, b)] * ac.dqd[b];
            }
            lost -= (pr.qd[a] + 0.5 * ac.dqd[a]) * mv;
        }
        ac.energy_lost = lost;
        ac.energy_total += lost;
        Ok(())
    }
}

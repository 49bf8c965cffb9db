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
//! **Lean rows.** A [`Simulation`](crate::Simulation)'s data forms rows only for the contacts
//! that need them: the closed and bilateral ones and the open ones at rest on their surface
//! (the candidates of a mode selection). Every other open contact (a collision candidate in
//! the air) gets its gap C, its rate Ċ, the sliding speed and the point's velocity in the
//! tangent basis, from the point's position and velocity (no Jacobian), and zero rows, no
//! columns of M̃⁻¹J_allᵀ and zero entries of m_c; an impact forms the rows of the contacts it
//! takes on demand. Inside a step under zero-order hold the RK4 stages leave such contacts out
//! altogether (nothing reads them there; the event functions are evaluated at the sample and
//! at the sub-step ends). The factor, the coefficients, the solve and the mode selection's
//! Gram matrix run over the contacts with rows, so that open candidates cost O(1) each per
//! evaluation. Data of [`BracedSystem::create_data`] forms every contact's rows.
//!
//! # The active set (acceleration level)
//! At the start of a run and at every event, the modes are chosen by the complementarity
//! problem of the candidate contacts (closed ones, and open ones at rest on their surface):
//! with `w = J q̈ − γ` (m/s², the rows' accelerations), `w = q₀ + M λ`,
//! `q₀ = J M̃⁻¹ (τ − n) − γ`, `M = J M̃⁻¹ Wᵀ`. Each candidate takes one of its options:
//!
//! - open: λ = 0 and `w_n ≥ 0`;
//! - closed (any mode): `w_n = 0` and `λ_n ≥ 0` (bilateral: λ_n free, never open);
//! - sticking (Coulomb, at rest along the surface): `w_t = 0` on its reachable tangent rows
//!   and `|λ_t| ≤ μ_s λ_n`;
//! - sliding along its velocity (moving): `λ_t = −μ_k λ_n ŝ`, ŝ the unit sliding velocity;
//! - sliding from rest along ±ŝ: ŝ the direction of the contact's tangential acceleration
//!   `w_t` when the contacts sliding from rest carry no friction (the rest of the assignment
//!   as tried), then `λ_t = −μ_k λ_n (±ŝ)` and the point must accelerate forward:
//!   `w_t · (±ŝ) ≥ 0` (the friction opposes the motion it starts).
//!
//! Every assignment of options is tried in a fixed order, a mixed-radix count over the
//! candidates (the first candidate the least significant digit; per contact: sticking,
//! sliding +ŝ, sliding −ŝ, open), each by one LU solve of `M_AA λ_A = −q₀_A` on the rows
//! in force and the sign tests above (relative tolerance 1e-11): a finite enumeration, no
//! iteration with a tolerance, at most [`MAX_ASSIGNMENTS`] assignments. The first consistent
//! one is taken (most closed, sticking before sliding); [`BracedSystem::consistent_modes`]
//! lists them all.
//!
//! **Uniqueness.** (i) Frictionless, regularized or sticking contacts only: M = J M̃⁻¹ Jᵀ
//! (regularized: with the fixed K t̂ folded in) is symmetric positive definite once dependent
//! rows are dropped, hence a P-matrix, and the normal LCP has exactly one solution. (ii) With
//! contacts sliding along known directions, M is not symmetric; the LCP has exactly one
//! solution for every q₀ iff M (after the sticking rows are eliminated) is a P-matrix, which
//! holds when its symmetric part is positive definite, i.e. when μ_k is small enough:
//! `μ_k ‖G_nt Ŝ‖₂ < λ_min(G_nn)` (G = J M̃⁻¹ Jᵀ, Ŝ the sliding directions). For a single
//! contact this is `m_c = G_nn − μ_k G_nt ŝ > 0`. An assignment in which a closed contact
//! has `m_c,ii ≤ 0` is not taken (the Painlevé rod can then be open or sliding with
//! f_n = −q₀/m_c > 0: it opens), and such a mode is refused when the coefficients are formed.
//! (iii) A contact at rest
//! is both sticking- and sliding-consistent when `μ_k λ_n ≤ |λ_t,stick| ≤ μ_s λ_n`: the
//! order keeps it sticking (static friction holds until its cone is left). (iv) In one
//! tangent direction (planar motion) the sliding sign is forced (the opposite sign decelerates
//! the point) and the rule is exact; in a 2-D tangent plane it is exact when the contact's
//! tangential block of the Delassus matrix G is isotropic (a point mass, a block on a plane),
//! and otherwise a documented choice: the onset direction is that of the frictionless
//! acceleration, and the forward test still holds. When no assignment is consistent (sliding
//! friction too large: Painlevé) the result is [`Error::InconsistentContact`] naming the
//! first candidate. Between events the modes are held.
//!
//! # Velocity jumps (impacts)
//! At a touch-down the velocity jumps by `Δq̇ = M̃⁻¹ Wᵀ Λ` with impulses Λ (N·s) from the same
//! enumeration at velocity level: `w = J q̇⁺ − target`, `q₀ = J q̇⁻ + e_i min(J_n,i q̇⁻, 0)`
//! for the normal rows (Newton restitution `v_n⁺ ≥ −e v_n⁻` with complementarity; e = 0 for
//! the contacts already closed), `q₀ = J_t q̇⁻` for the tangent rows. Every Coulomb contact
//! takes the options of a contact at rest: a sticking impulse (`v_t⁺ = 0`, |Λ_t| ≤ μ_s Λ_n),
//! else a sliding impulse `−μ_k Λ_n ŝ` with ŝ along the tangential velocity after a
//! frictionless impulse and the velocity after it forward along ŝ. The kinetic energy
//! removed, ½q̇⁻ᵀM̃q̇⁻ − ½q̇⁺ᵀM̃q̇⁺ (J), is kept. Under the regularized model the impulse is
//! frictionless.

use super::evaluate::ContactGeometry;
use super::{BracedSystem, FrictionModel, SystemData};
use crate::contact::ContactMode;
use crate::dynamics::kinematics::{cached_point_position, cached_point_velocity};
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

/// Largest number of mode assignments the enumeration takes (e.g. 8 unilateral Coulomb
/// contacts at rest, 4 options each).
pub const MAX_ASSIGNMENTS: usize = 1 << 16;

/// The modes a contact may take in the enumeration of the active set.
#[derive(Clone, Copy, PartialEq, Eq, Debug)]
pub(crate) enum Options {
    /// Not a candidate: open.
    Open,
    /// One closed mode with a known force map (regularized, frictionless, or sliding along
    /// its velocity), then open if unilateral.
    Closed,
    /// A Coulomb contact at rest along its surface (or any at impulse level): sticking,
    /// sliding along +ŝ, along −ŝ (ŝ the direction of its frictionless tangential
    /// acceleration), then open if unilateral.
    Rest,
    /// Sticking without the cone test (a projection), then open if unilateral.
    Stick,
}

impl Options {
    /// The number of options.
    pub(crate) fn count(self, bilateral: bool) -> usize {
        let open = usize::from(!bilateral);
        match self {
            Options::Open => 1,
            Options::Closed | Options::Stick => 1 + open,
            Options::Rest => 3 + open,
        }
    }
}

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
/// below 1e-13 of the largest entry (singular). Written out rather than faer's: at the sizes
/// of the active set (m ≤ 3p) factor + solve measured 65 ns against faer's 193 ns at m = 3,
/// 418 against 641 ns at m = 9, and even at m = 12 (851 against 875 ns).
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
    /// With lean rows (a simulation's data) an open unilateral contact that is not at rest on
    /// its surface gets only what needs no Jacobian — C, Ċ, the sliding speed, the tangent
    /// basis and the point's velocity in it — and zero rows: the event functions and the
    /// touch-down test read only those, and the impact forms its rows on demand.
    pub(crate) fn contact_rows_active(&self, sd: &mut SystemData) -> Result<()> {
        for (i, c) in self.contacts().iter().enumerate() {
            let pr = &sd.prepared;
            if pr.active.lean && !c.is_bilateral() && !pr.modes[i].is_closed() {
                if pr.active.skip_open {
                    Self::unform(sd, i);
                    continue;
                }
                let geo = self.open_geometry(c, &sd.data)?;
                let at_rest =
                    geo.value.abs() <= AT_REST_TOLERANCE && geo.rate.abs() <= AT_REST_TOLERANCE;
                if !at_rest {
                    Self::open_state(sd, i, &geo);
                    Self::unform(sd, i);
                    continue;
                }
            }
            let geo = self.contact_geometry(c, &sd.data, &mut sd.scratch.jp)?;
            self.contact_state(sd, i, &geo);
            self.write_rows(sd, i, &geo);
        }
        Ok(())
    }

    /// The geometry of an open contact without its Jacobian and drift (zero, as γ): the
    /// point's position and velocity from the link's pose and twist.
    fn open_geometry(
        &self,
        c: &crate::contact::Contact,
        data: &crate::model::Data,
    ) -> Result<ContactGeometry> {
        let model = self.model();
        let r = cached_point_position(model, data, c.point());
        let rd = cached_point_velocity(model, data, c.point());
        let mut geo = self.geometry_at(c, r, rd, Vector3::zeros())?;
        geo.gamma = 0.0;
        Ok(geo)
    }

    /// What every contact gets, rows or not: the tangent basis, the velocities along the
    /// normal and the tangents, the friction vectors φ (regularized and of the mode), the
    /// sliding direction, C, Ċ and the sliding speed.
    fn contact_state(&self, sd: &mut SystemData, i: usize, geo: &ContactGeometry) {
        let eps2 = self.settings().friction_regularization.powi(2);
        let regularized = self.settings().friction_model == FrictionModel::Regularized;
        let c = &self.contacts()[i];
        let tb = Self::motion_state(sd, i, geo);
        let pr = &mut sd.prepared;
        let speed = geo.speed;
        let treg = geo.sliding / (speed * speed + eps2).sqrt();
        let ac = &mut pr.active;
        ac.phi_reg[2 * i] = c.friction() * tb[0].dot(&treg);
        ac.phi_reg[2 * i + 1] = c.friction() * tb[1].dot(&treg);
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
    }

    /// [`contact_state`](Self::contact_state) of an open contact without rows: what the
    /// event functions, the touch-down test and the recorder read (φ = 0; the regularized
    /// φ is formed with the rows).
    fn open_state(sd: &mut SystemData, i: usize, geo: &ContactGeometry) {
        Self::motion_state(sd, i, geo);
        let ac = &mut sd.prepared.active;
        ac.phi[2 * i] = 0.0;
        ac.phi[2 * i + 1] = 0.0;
    }

    /// The part of [`contact_state`](Self::contact_state) that needs no friction: the tangent
    /// basis (returned), the velocities along the normal and the tangents, the sliding
    /// direction, C, Ċ and the sliding speed.
    fn motion_state(sd: &mut SystemData, i: usize, geo: &ContactGeometry) -> [Vector3<f64>; 2] {
        let p = sd.p;
        let pr = &mut sd.prepared;
        let (n, rd, speed) = (geo.n, geo.velocity, geo.speed);
        let ac = &mut pr.active;
        // The basis depends on n̂ only (constant on a plane): formed again when n̂ changes.
        if ac.normals[i] != n {
            ac.normals[i] = n;
            ac.tangents[i] = tangent_basis(&n);
        }
        let tb = ac.tangents[i];
        let vt = [tb[0].dot(&rd), tb[1].dot(&rd)];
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
        ac.vall[i] = geo.normal_rate;
        ac.vall[p + 2 * i] = vt[0];
        ac.vall[p + 2 * i + 1] = vt[1];
        pr.residual[i] = geo.value;
        pr.residual_rate[i] = geo.rate;
        pr.sliding_speed[i] = speed;
        tb
    }

    /// The rows of contact i from its geometry and the point Jacobian in `sd.scratch.jp`
    /// (after [`contact_state`](Self::contact_state)): J_all, γ_all, J_c, J_t, W, γ.
    fn write_rows(&self, sd: &mut SystemData, i: usize, geo: &ContactGeometry) {
        let eps2 = self.settings().friction_regularization.powi(2);
        let (p, s) = (sd.p, sd.s);
        let pr = &mut sd.prepared;
        let jp = &sd.scratch.jp;
        let (n, drift, speed) = (geo.n, geo.drift, geo.speed);
        let treg = geo.sliding / (speed * speed + eps2).sqrt();
        let ac = &mut pr.active;
        let tb = ac.tangents[i];
        let phi = [ac.phi[2 * i], ac.phi[2 * i + 1]];
        let (t1, t2) = (p + 2 * i, p + 2 * i + 1);
        for j in 0..s {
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
        pr.gamma[i] = geo.gamma;
        ac.formed[i] = true;
    }

    /// Contact i without rows: everything [`write_rows`](Self::write_rows) and
    /// [`form_columns`](Self::form_columns) set is zero (cleared once, when it loses them).
    #[inline]
    fn unform(sd: &mut SystemData, i: usize) {
        let p = sd.p;
        let pr = &mut sd.prepared;
        pr.gamma[i] = 0.0;
        let ac = &mut pr.active;
        if !ac.formed[i] {
            return;
        }
        ac.formed[i] = false;
        for r in [i, p + 2 * i, p + 2 * i + 1] {
            ac.jall.row_mut(r).fill(0.0);
            ac.xall.column_mut(r).fill(0.0);
            ac.gall[r] = 0.0;
        }
        ac.reachable[2 * i] = false;
        ac.reachable[2 * i + 1] = false;
        pr.jc.row_mut(i).fill(0.0);
        pr.jt.row_mut(i).fill(0.0);
        pr.w.row_mut(i).fill(0.0);
        pr.x.column_mut(i).fill(0.0);
        pr.y.column_mut(i).fill(0.0);
        pr.mc.row_mut(i).fill(0.0);
        pr.mc.column_mut(i).fill(0.0);
    }

    /// The rows of an open contact that a mode selection takes as a candidate but that a
    /// lean prepare left out (an impacting contact): rows and columns at the prepared state.
    fn form_on_demand(&self, sd: &mut SystemData, i: usize) -> Result<()> {
        let c = &self.contacts()[i];
        let geo = self.contact_geometry(c, &sd.data, &mut sd.scratch.jp)?;
        self.contact_state(sd, i, &geo);
        self.write_rows(sd, i, &geo);
        let (s, p) = (sd.s, sd.p);
        Self::form_columns(&mut sd.prepared, &mut sd.scratch.stack, s, p, i);
        Ok(())
    }

    /// Contact i's columns of `M̃⁻¹J_allᵀ`, X and Y, and the rank test of its tangent rows
    /// in the M̃⁻¹ metric (after its normal row); M̃ factored.
    fn form_columns(
        pr: &mut super::data::Prepared,
        stack: &mut faer::dyn_stack::MemBuffer,
        s: usize,
        p: usize,
        i: usize,
    ) {
        let ac = &mut pr.active;
        let (t1, t2) = (p + 2 * i, p + 2 * i + 1);
        for r in [i, t1, t2] {
            for j in 0..s {
                ac.col[j] = ac.jall[(r, j)];
            }
            pr.factor.solve_mut(&pr.chol, &mut ac.col, stack);
            for j in 0..s {
                ac.xall[(j, r)] = ac.col[j];
            }
        }
        for j in 0..s {
            pr.x[(j, i)] = ac.xall[(j, i)];
            pr.y[(j, i)] = ac.xall[(j, i)]
                - ac.phi[2 * i] * ac.xall[(j, t1)]
                - ac.phi[2 * i + 1] * ac.xall[(j, t2)];
        }
        let gnn = row_col(&ac.jall, i, &ac.xall, i);
        let g11 = row_col(&ac.jall, t1, &ac.xall, t1);
        let g22 = row_col(&ac.jall, t2, &ac.xall, t2);
        let g1n = row_col(&ac.jall, t1, &ac.xall, i);
        let g2n = row_col(&ac.jall, t2, &ac.xall, i);
        let g12 = row_col(&ac.jall, t1, &ac.xall, t2);
        let floor = 1e-12 * gnn.max(1e-300);
        let d1 = g11 - g1n * g1n / gnn;
        let keep1 = g11 > floor && d1 > 1e-10 * g11;
        let d2 = if keep1 {
            let c = g12 - g1n * g2n / gnn;
            g22 - g2n * g2n / gnn - c * c / d1
        } else {
            g22 - g2n * g2n / gnn
        };
        ac.reachable[2 * i] = keep1;
        ac.reachable[2 * i + 1] = g22 > floor && d2 > 1e-10 * g22;
    }

    /// Cholesky of M̃, the columns and rank tests of the contacts with rows
    /// ([`form_columns`](Self::form_columns)), m_c over them (p × p, for the accessors; zero
    /// for the others) and the coefficients of the rows in force.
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
        for i in 0..p {
            if pr.active.formed[i] {
                Self::form_columns(pr, stack, s, p, i);
            }
        }
        for i in 0..p {
            if !pr.active.formed[i] {
                continue;
            }
            for k in 0..p {
                if !pr.active.formed[k] {
                    continue;
                }
                let mut v = 0.0;
                for j in 0..s {
                    v += pr.jc[(i, j)] * pr.y[(j, k)];
                }
                pr.mc[(i, k)] = v;
            }
        }
        for (i, c) in self.contacts().iter().enumerate() {
            if !pr.modes[i].is_closed() {
                continue;
            }
            let frictionless = row_col(&pr.jc, i, &pr.x, i);
            let scale: f64 = (0..s).map(|j| pr.jc[(i, j)].powi(2)).sum();
            self.check_contact_pivot(c, i, frictionless, scale, pr.mc[(i, i)], "μ_k")?;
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
    /// are the same) repeat a row. The dependence `J_r = Σ_b c_b J_b` (b over the rows kept
    /// before it, c = G_BB⁻¹ g) of each dropped row is kept for the split of the tangential
    /// forces (`split_tangential`). Normal rows are kept: a
    /// dependent normal row is left to the enumeration (a singular subset is not a solution).
    /// Uses `ac.lu` and `ac.piv` as scratch (they are rewritten by the solve that follows).
    fn drop_dependent_tangents(ac: &mut super::data::Active, p: usize) {
        let g = |ac: &super::data::Active, a: usize, b: usize| row_col(&ac.jall, a, &ac.xall, b);
        let (mut kept, mut basis) = (0, 0);
        ac.dep_rows.clear();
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
                // c = L⁻ᵀ l over the basis so far.
                let k = ac.dep_rows.len();
                for b in (0..basis).rev() {
                    let mut v = ac.lu[(basis, b)];
                    for c in b + 1..basis {
                        v -= ac.lu[(c, b)] * ac.dep_coef[(k, c)];
                    }
                    ac.dep_coef[(k, b)] = v / ac.lu[(b, b)];
                }
                for b in basis..ac.dep_coef.ncols() {
                    ac.dep_coef[(k, b)] = 0.0;
                }
                ac.dep_rows.push(r);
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
        ac.basis_rows.clear();
        ac.basis_rows.extend_from_slice(&ac.piv[..basis]);
        // Only dependences among tangent rows move force: one that involves a normal row
        // (|c_b| above 1e-9 of the largest) is left with the rows kept.
        let mut n = 0;
        for k in 0..ac.dep_rows.len() {
            let big = (0..basis)
                .map(|b| ac.dep_coef[(k, b)].abs())
                .fold(0.0, f64::max);
            let normal =
                (0..basis).any(|b| ac.basis_rows[b] < p && ac.dep_coef[(k, b)].abs() > 1e-9 * big);
            if normal {
                continue;
            }
            ac.dep_rows[n] = ac.dep_rows[k];
            for b in 0..basis {
                ac.dep_coef[(n, b)] = ac.dep_coef[(k, b)];
            }
            n += 1;
        }
        ac.dep_rows.truncate(n);
    }

    /// The split of the tangential forces between linked sticking rows, in proportion to
    /// the contacts' friction capacities `c_i = μ_s |λ_n,i|` (`ac.split_w`, per contact):
    /// `v = ac.vrow` (indexed by all rows, zero on the dropped rows) is moved along the null
    /// vectors `n_k = e_{r_k} − Σ_b c_kb e_b` of the dropped rows' dependences (which leave
    /// the generalized force `Jᵀv` unchanged) to the v of least `Σ_r v_r²/c_r`:
    /// `v ← v − N (NᵀDN)⁻¹ NᵀD v`, D = diag(1/c_r). Two points sharing a tangent row then
    /// carry the common force F in proportion to their capacities, `F c_i/(c_1 + c_2)`, each
    /// at the same fraction of its cone: the split is inside both cones iff
    /// |F| ≤ c_1 + c_2 (a sticking pair holds iff some split does).
    fn split_tangential(ac: &mut super::data::Active, p: usize) {
        let nd = ac.dep_rows.len();
        if nd == 0 {
            return;
        }
        let basis = ac.basis_rows.len();
        // 1/c_r of each tangent row involved; equal weights when every capacity is 0.
        let big = ac.split_w.iter().copied().fold(0.0, f64::max);
        let inv = |w: &[f64], r: usize| {
            let c = if r < p { 1.0 } else { w[(r - p) / 2] };
            if big > 0.0 {
                1.0 / c.max(1e-12 * big)
            } else {
                1.0
            }
        };
        for a in 0..nd {
            for b in 0..nd {
                let mut g: f64 = (0..basis)
                    .map(|c| {
                        ac.dep_coef[(a, c)]
                            * ac.dep_coef[(b, c)]
                            * inv(&ac.split_w, ac.basis_rows[c])
                    })
                    .sum();
                if a == b {
                    g += inv(&ac.split_w, ac.dep_rows[a]);
                }
                ac.dep_gram[(a, b)] = g;
            }
        }
        // NᵀDN is SPD (D > 0, N of full column rank): the LU cannot fail.
        if !lu_factor(&mut ac.dep_gram, nd, &mut ac.dep_piv) {
            return;
        }
        for k in 0..nd {
            let r = ac.dep_rows[k];
            let ntv: f64 = ac.vrow[r] * inv(&ac.split_w, r)
                - (0..basis)
                    .map(|b| {
                        let rb = ac.basis_rows[b];
                        ac.dep_coef[(k, b)] * ac.vrow[rb] * inv(&ac.split_w, rb)
                    })
                    .sum::<f64>();
            ac.dep_x[k] = ntv;
        }
        lu_solve(&ac.dep_gram, nd, &ac.dep_piv, ac.dep_x.as_mut_slice());
        for k in 0..nd {
            let x = ac.dep_x[k];
            ac.vrow[ac.dep_rows[k]] -= x;
            for b in 0..basis {
                ac.vrow[ac.basis_rows[b]] += ac.dep_coef[(k, b)] * x;
            }
        }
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
        // The m × m block only (the storage is 3p × 3p).
        for b in 0..m {
            for a in 0..m {
                ac.lu[(a, b)] = ac.mat[(a, b)];
            }
        }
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
        // Only the rows set last time can be nonzero.
        for &r in &ac.coef_rows {
            if r < p {
                pr.a[r] = 0.0;
                pr.bt.row_mut(r).fill(0.0);
            } else {
                ac.at[r - p] = 0.0;
                ac.btt.row_mut(r - p).fill(0.0);
            }
        }
        ac.coef_rows.clear();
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
            ac.coef_rows.push(r);
        }
        Ok(())
    }

    /// Solve of the active-set path: `f_n = a − bᵀτ`, `f_t = a_t − b_tᵀτ`,
    /// `q̈ = M̃⁻¹(τ − n + Wᵀf_n + J_tᵀf_t)`, friction magnitudes and margins.
    pub(crate) fn solve_active(&self, sd: &mut SystemData) {
        let (s, p) = (sd.s, sd.p);
        let (pr, so) = (&sd.prepared, &mut sd.solution);
        let ac = &pr.active;
        // Only the rows with coefficients carry force (the others are zero): f_n = a − bᵀτ,
        // f_t = a_t − b_tᵀτ over them.
        so.f_n.fill(0.0);
        so.f_tan.fill(0.0);
        for &r in &ac.coef_rows {
            if r < p {
                so.f_n[r] = pr.a[r] - (0..s).map(|j| pr.bt[(r, j)] * so.tau[j]).sum::<f64>();
            } else {
                let k = r - p;
                so.f_tan[k] = ac.at[k] - (0..s).map(|j| ac.btt[(k, j)] * so.tau[j]).sum::<f64>();
            }
        }
        for j in 0..s {
            let (mut normal, mut tangential) = (0.0, 0.0);
            for &r in &ac.coef_rows {
                if r < p {
                    normal += pr.w[(r, j)] * so.f_n[r];
                } else {
                    tangential += ac.jall[(r, j)] * so.f_tan[r - p];
                }
            }
            so.qdd[j] = so.tau[j] - pr.nle[j] + normal + tangential;
        }
        pr.factor
            .solve_mut(&pr.chol, &mut so.qdd, &mut sd.scratch.stack);
        // Linked sticking rows: the common force split by the friction capacities (the same
        // generalized force, so q̈ above is unchanged).
        let ac = &mut sd.prepared.active;
        if !ac.dep_rows.is_empty() {
            for (i, c) in self.contacts().iter().enumerate() {
                ac.split_w[i] = c.static_friction() * so.f_n[i].abs();
            }
            ac.vrow.fill(0.0);
            for k in 0..2 * p {
                ac.vrow[p + k] = so.f_tan[k];
            }
            Self::split_tangential(ac, p);
            for k in 0..2 * p {
                so.f_tan[k] = ac.vrow[p + k];
            }
        }
        let ac = &sd.prepared.active;
        let pr = &sd.prepared;
        for (i, c) in self.contacts().iter().enumerate() {
            match pr.modes[i] {
                ContactMode::Open => {
                    so.f_t[i] = 0.0;
                    so.margin[i] = 0.0;
                }
                ContactMode::Sticking if self.coulomb(i) => {
                    let ft = so.f_tan[2 * i].hypot(so.f_tan[2 * i + 1]);
                    so.f_t[i] = ft;
                    so.margin[i] = c.static_friction() * so.f_n[i] - ft;
                }
                _ => {
                    let phi = ac.phi[2 * i].hypot(ac.phi[2 * i + 1]);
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
        // Lean rows: the candidates that have none (impacting contacts) get them now.
        for i in 0..p {
            if sd.prepared.active.candidate[i] && !sd.prepared.active.formed[i] {
                self.form_on_demand(sd, i)?;
            }
        }
        {
            let pr = &mut sd.prepared;
            let ac = &mut pr.active;
            // Only the candidates' rows enter the problem.
            ac.cand_rows.clear();
            for i in 0..p {
                if ac.candidate[i] {
                    ac.cand_rows
                        .extend_from_slice(&[i, p + 2 * i, p + 2 * i + 1]);
                }
            }
            for x in 0..ac.cand_rows.len() {
                let a = ac.cand_rows[x];
                for y in 0..ac.cand_rows.len() {
                    let b = ac.cand_rows[y];
                    ac.gram[(a, b)] = row_col(&ac.jall, a, &ac.xall, b);
                }
            }
            // Free values q₀ of the candidates' rows.
            for x in 0..ac.cand_rows.len() {
                let r = ac.cand_rows[x];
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
                let moving = level == Level::Acceleration
                    && self.coulomb(i)
                    && pr.sliding_speed[i] > SLIDE_SPEED_FLOOR
                    && (pr.modes[i] == ContactMode::Sliding
                        || pr.sliding_speed[i] > AT_REST_TOLERANCE);
                ac.options[i] = if !ac.candidate[i] {
                    Options::Open
                } else if !self.coulomb(i) || moving {
                    Options::Closed
                } else if matches!(level, Level::Impulse { cone: false }) {
                    Options::Stick
                } else {
                    Options::Rest
                };
                if ac.options[i].count(self.contacts()[i].is_bilateral()) > 1 {
                    ac.cand_list.push(i);
                }
            }
        }
        let mut total = 1usize;
        for &i in &sd.prepared.active.cand_list {
            let n = sd.prepared.active.options[i].count(self.contacts()[i].is_bilateral());
            total = total.saturating_mul(n);
        }
        if total > MAX_ASSIGNMENTS {
            let k = sd.prepared.active.cand_list.len();
            return Err(Error::invalid_parameter(
                "contacts",
                format!(
                    "{k} contacts closed at once ({total} mode assignments): the exact active set \
                     enumerates at most {MAX_ASSIGNMENTS}"
                ),
            ));
        }
        sd.prepared.active.assignments = total;
        if self.select_from(sd, level, 0).is_some() {
            return Ok(());
        }
        let c = sd.prepared.active.cand_list.first().copied().unwrap_or(0);
        Err(Error::InconsistentContact {
            contact: self.contacts()[c].name().to_string(),
            reason: format!(
                "none of the {total} mode assignments (open, sticking, sliding) satisfies the \
                 contact conditions (f_n ≥ 0, normal acceleration ≥ 0, the friction cone, \
                 sliding along the tangential acceleration): the rigid contact problem with \
                 sliding friction has no solution here (Painlevé)"
            ),
        })
    }

    /// The first consistent mode assignment of the enumeration at index ≥ `start` (the
    /// options set up by [`select`](Self::select)): its index, with its modes in `ac.trial`,
    /// its multipliers in `ac.lam` and the sliding directions of the contacts that start
    /// sliding in `ac.slide`; `None` if there is none.
    fn select_from(&self, sd: &mut SystemData, level: Level, start: usize) -> Option<usize> {
        let total = sd.prepared.active.assignments;
        for idx in start..total {
            if self.try_assignment(sd, level, idx) {
                let p = sd.p;
                let ac = &mut sd.prepared.active;
                for i in 0..p {
                    if ac.options[i] == Options::Rest && ac.trial[i] == ContactMode::Sliding {
                        ac.slide[2 * i] = ac.dir[2 * i];
                        ac.slide[2 * i + 1] = ac.dir[2 * i + 1];
                    }
                }
                return Some(idx);
            }
        }
        None
    }

    /// Every consistent mode assignment of the acceleration-level problem at the prepared
    /// state with input `u` (and the current state in voltage mode), in the order of the
    /// enumeration (the first is the one [`update_modes`](Self::update_modes) takes). One entry:
    /// the solution is unique. A diagnostic: it allocates, and leaves the modes unchanged.
    ///
    /// # Errors
    /// As [`solve`](Self::solve); more contacts closed at once than the enumeration takes.
    pub fn consistent_modes(
        &self,
        sd: &mut SystemData,
        u: &[f64],
        current: Option<&[f64]>,
    ) -> Result<Vec<Vec<ContactMode>>> {
        self.check_data(sd)?;
        if !sd.prepared.valid {
            return Err(Error::NotPrepared {
                call: "consistent_modes",
            });
        }
        if !sd.prepared.active.general {
            return Ok(vec![sd.prepared.modes.clone()]);
        }
        self.solve(sd, u, current)?;
        self.mark_candidates(sd);
        let slide = sd.prepared.active.slide.clone_owned();
        let mut found = Vec::new();
        match self.select(sd, Level::Acceleration, &[]) {
            Ok(()) => {}
            Err(Error::InconsistentContact { .. }) => return Ok(found),
            Err(e) => return Err(e),
        }
        let mut idx = 0;
        while let Some(i) = self.select_from(sd, Level::Acceleration, idx) {
            found.push(sd.prepared.active.trial.clone());
            idx = i + 1;
        }
        sd.prepared.active.slide.copy_from(&slide);
        Ok(found)
    }

    /// Sets the trial modes of assignment `idx` (mixed radix over `ac.cand_list`, the first
    /// candidate the least significant digit), solves, and tests the conditions of the module
    /// docs; the multipliers go into `ac.lam`.
    fn try_assignment(&self, sd: &mut SystemData, level: Level, idx: usize) -> bool {
        let p = sd.p;
        let regularized = self.settings().friction_model == FrictionModel::Regularized;
        let pending;
        {
            let ac = &mut sd.prepared.active;
            for i in 0..p {
                ac.digit[i] = 0;
            }
            let mut rest = idx;
            for &i in &ac.cand_list {
                let n = ac.options[i].count(self.contacts()[i].is_bilateral());
                ac.digit[i] = (rest % n) as u8;
                rest /= n;
            }
            let mut any = false;
            for i in 0..p {
                let (k0, k1) = (2 * i, 2 * i + 1);
                let d = ac.digit[i];
                let (mode, phi) = match (ac.options[i], d) {
                    (Options::Open, _) => (ContactMode::Open, [0.0, 0.0]),
                    (Options::Closed | Options::Stick, 1) | (Options::Rest, 3) => {
                        (ContactMode::Open, [0.0, 0.0])
                    }
                    (Options::Closed, _) if regularized => {
                        let phi = if level == Level::Acceleration {
                            [ac.phi_reg[k0], ac.phi_reg[k1]]
                        } else {
                            [0.0, 0.0]
                        };
                        (ContactMode::Sticking, phi)
                    }
                    (Options::Closed, _) if !self.coulomb(i) => (self.closed_mode(i), [0.0, 0.0]),
                    (Options::Closed, _) => {
                        let mu = self.contacts()[i].friction();
                        (ContactMode::Sliding, [mu * ac.slide[k0], mu * ac.slide[k1]])
                    }
                    (Options::Stick, _) | (Options::Rest, 0) => (ContactMode::Sticking, [0.0, 0.0]),
                    (Options::Rest, _) => {
                        // Sliding from rest: first without friction, for its direction.
                        any = true;
                        (ContactMode::Sliding, [0.0, 0.0])
                    }
                };
                ac.trial[i] = mode;
                ac.phi[k0] = phi[0];
                ac.phi[k1] = phi[1];
            }
            pending = any;
        }
        self.rows_in_force(sd, true);
        if !Self::solve_rows(&mut sd.prepared.active, p) {
            return false;
        }
        let ac = &mut sd.prepared.active;
        if pending {
            // ŝ = ±w_t/|w_t|, w_t the tangential acceleration (velocity after, at impulse
            // level) with the frictionless trial; then the solve with f_t = −μ_k f_n ŝ.
            for i in 0..p {
                if !(ac.options[i] == Options::Rest && ac.trial[i] == ContactMode::Sliding) {
                    continue;
                }
                let (k0, k1) = (2 * i, 2 * i + 1);
                let w = [
                    Self::row_value(ac, p, p + k0),
                    Self::row_value(ac, p, p + k1),
                ];
                let norm = w[0].hypot(w[1]);
                let scale = ac.q0[p + k0].abs() + ac.q0[p + k1].abs();
                if !(norm > SIGN_TOLERANCE * (1.0 + scale)) {
                    return false;
                }
                if !(ac.reachable[k0] || ac.reachable[k1]) {
                    return false;
                }
                let sign = if ac.digit[i] == 1 { 1.0 } else { -1.0 };
                let mu = self.contacts()[i].friction();
                ac.dir[k0] = sign * w[0] / norm;
                ac.dir[k1] = sign * w[1] / norm;
                ac.phi[k0] = mu * ac.dir[k0];
                ac.phi[k1] = mu * ac.dir[k1];
            }
            if !Self::solve_rows(ac, p) {
                return false;
            }
        }
        let cone = !matches!(level, Level::Impulse { cone: false });
        // The cone test takes the split of the tangential forces between linked rows.
        ac.vrow.copy_from(&ac.lam);
        for i in 0..p {
            ac.split_w[i] = self.contacts()[i].static_friction() * ac.lam[i].abs();
        }
        Self::split_tangential(ac, p);
        for i in 0..p {
            let bilateral = self.contacts()[i].is_bilateral();
            let ln = ac.lam[i];
            match ac.trial[i] {
                ContactMode::Open => {
                    if !ac.candidate[i] {
                        continue;
                    }
                    let w = Self::row_value(ac, p, i);
                    if w < -SIGN_TOLERANCE * (1.0 + ac.q0[i].abs()) {
                        return false;
                    }
                }
                // Strict: a contact located at its lift-off (f_n just below 0) must open.
                _ if !bilateral && ln < 0.0 => return false,
                // m_c,ii = J_n,i M̃⁻¹ W_iᵀ ≤ 0: refused when its coefficients are formed.
                _ if !(Self::m_entry(ac, p, i, i) > 1e-9 * ac.gram[(i, i)]) => return false,
                ContactMode::Sticking if cone && self.coulomb(i) => {
                    let lt = ac.vrow[p + 2 * i].hypot(ac.vrow[p + 2 * i + 1]);
                    let mu_s = self.contacts()[i].static_friction();
                    if lt > mu_s * ln.abs() * (1.0 + SIGN_TOLERANCE) {
                        return false;
                    }
                }
                ContactMode::Sliding if ac.options[i] == Options::Rest => {
                    let (k0, k1) = (2 * i, 2 * i + 1);
                    let w = [
                        Self::row_value(ac, p, p + k0),
                        Self::row_value(ac, p, p + k1),
                    ];
                    let scale = 1.0 + ac.q0[p + k0].abs() + ac.q0[p + k1].abs();
                    if w[0] * ac.dir[k0] + w[1] * ac.dir[k1] < -SIGN_TOLERANCE * scale {
                        return false;
                    }
                }
                _ => {}
            }
        }
        true
    }

    /// `w_r = q₀_r + Σ_c M_rc λ_c` of row r (over the rows in force).
    fn row_value(ac: &super::data::Active, p: usize, r: usize) -> f64 {
        ac.q0[r]
            + ac.rows
                .iter()
                .map(|&c| Self::m_entry(ac, p, r, c) * ac.lam[c])
                .sum::<f64>()
    }

    /// Solves `M_AA λ_A = −q₀_A` over the rows in force (`ac.rows`) into `ac.lam` (zero
    /// elsewhere); false if M_AA is singular.
    fn solve_rows(ac: &mut super::data::Active, p: usize) -> bool {
        let m = ac.rows.len();
        for a in 0..m {
            let r = ac.rows[a];
            for b in 0..m {
                let c = ac.rows[b];
                ac.lu[(a, b)] = Self::m_entry(ac, p, r, c);
            }
            ac.rhs[a] = -ac.q0[r];
        }
        if !lu_factor(&mut ac.lu, m, &mut ac.piv) {
            return false;
        }
        lu_solve(&ac.lu, m, &ac.piv, ac.rhs.as_mut_slice());
        ac.lam.fill(0.0);
        for a in 0..m {
            ac.lam[ac.rows[a]] = ac.rhs[a];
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
                // A lift-off: the constrained map q̈ = Qτ + q̈₀ (built on demand) is rebuilt,
                // so that a controller re-sampled now sees the contact open (with the held
                // map it would push the point back onto its surface: the release chattered).
                // At the other switches the re-sample keeps the map of the modes before.
                sd.map.valid = false;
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

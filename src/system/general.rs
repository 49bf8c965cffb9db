//! The general path: the whole augmented matrix (36)–(41) and faer's partial-pivot LU.

use super::{Actuation, BracedSystem, SystemData};
use crate::error::{Error, Result, check_output};
use crate::linalg::{col_mut, view, view_mut};
use faer::Par;
use faer::dyn_stack::MemStack;
use faer::linalg::lu::partial_pivoting as plu;
use nalgebra::{DMatrix, DVector};

impl BracedSystem {
    /// Assembles the augmented matrix M* and right-hand side c of eqs. (36)–(41) at the
    /// prepared state with input `u` (and current state in voltage mode), for inspection:
    ///
    /// ```text
    /// [ M̃    −Wᵀ  0 ] [ q̈     ]   [ τ − n           ]
    /// [ J_c   0   0 ] [ f_n   ] = [ γ               ]
    /// [ 0     0   L ] [ di/dt ]   [ v − R i − K_m q̇ ]   (last block row in voltage mode only)
    /// ```
    /// Unknowns are ordered (q̈, f_n, di/dt); n = [`augmented_dim`](Self::augmented_dim).
    ///
    /// # Errors
    /// As [`solve`](Self::solve); [`Error::NonFiniteOutput`] when M* or c overflow.
    pub fn augmented_system<'d>(
        &self,
        sd: &'d mut SystemData,
        u: &[f64],
        current: Option<&[f64]>,
    ) -> Result<(&'d DMatrix<f64>, &'d DVector<f64>)> {
        self.check_data(sd)?;
        if !sd.prepared.valid {
            return Err(Error::NotPrepared {
                call: "augmented_system",
            });
        }
        self.solve(sd, u, current)?;
        self.assemble(sd);
        let (m, c) = sd.augmented();
        check_output("augmented matrix", m.as_slice())?;
        check_output("augmented right-hand side", c.as_slice())?;
        Ok(sd.augmented())
    }

    pub(crate) fn assemble(&self, sd: &mut SystemData) {
        let (s, p) = (sd.s, sd.p);
        let (pr, so, g) = (&sd.prepared, &sd.solution, &mut sd.general);
        g.aug.fill(0.0);
        g.aug.view_mut((0, 0), (s, s)).copy_from(&pr.mass);
        for i in 0..p {
            for j in 0..s {
                g.aug[(j, s + i)] = -pr.w[(i, j)];
                g.aug[(s + i, j)] = pr.jc[(i, j)];
            }
        }
        for j in 0..s {
            g.rhs[j] = so.tau[j] - pr.nle[j];
        }
        for i in 0..p {
            g.rhs[s + i] = pr.gamma[i];
        }
        if self.actuation() == Actuation::Voltage {
            for j in 0..s {
                g.aug[(s + p + j, s + p + j)] = self.inductance[j];
                g.rhs[s + p + j] =
                    so.input[j] - self.resistance[j] * so.current[j] - self.km[j] * pr.qd[j];
            }
        }
    }

    pub(crate) fn solve_general(&self, sd: &mut SystemData) -> Result<()> {
        self.assemble(sd);
        let (s, p) = (sd.s, sd.p);
        let g = &mut sd.general;
        g.lu.copy_from(&g.aug);
        let (_, perm) = plu::factor::lu_in_place(
            view_mut(&mut g.lu),
            &mut g.perm,
            &mut g.perm_inv,
            Par::Seq,
            MemStack::new(&mut sd.scratch.stack),
            Default::default(),
        );
        let n = g.lu.nrows();
        let scale = g.aug.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        if (0..n).any(|k| !(g.lu[(k, k)].abs() > 1e-14 * scale)) {
            // The contact rows are s..s+p (the constraint rows J_c).
            let rows = crate::linalg::dependent_rows(&g.aug, s..s + p);
            return Err(Error::SingularMatrix {
                matrix: "the augmented matrix M*",
                contacts: self.contact_names(rows.into_iter().map(|r| r - s).collect()),
            });
        }
        g.sol.copy_from(&g.rhs);
        let lu = view(&g.lu);
        plu::solve::solve_in_place(
            lu,
            lu,
            perm,
            col_mut(&mut g.sol),
            Par::Seq,
            MemStack::new(&mut sd.scratch.stack),
        );
        let so = &mut sd.solution;
        for j in 0..s {
            so.qdd[j] = g.sol[j];
        }
        for i in 0..p {
            so.f_n[i] = g.sol[s + i];
        }
        if self.actuation() == Actuation::Voltage {
            for j in 0..s {
                so.di_dt[j] = g.sol[s + p + j];
            }
        }
        Ok(())
    }
}

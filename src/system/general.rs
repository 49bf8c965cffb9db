//! The general path: the whole augmented matrix (36)–(41) and faer's partial-pivot LU.

use super::{Actuation, BracedSystem, SystemData};
use crate::error::{Error, Result};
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
    /// As [`solve`](Self::solve).
    pub fn augmented_system<'d>(
        &self,
        sd: &'d mut SystemData,
        u: &[f64],
        current: Option<&[f64]>,
    ) -> Result<(&'d DMatrix<f64>, &'d DVector<f64>)> {
        self.check_data(sd)?;
        if !sd.prepared {
            return Err(Error::invalid_parameter(
                "system data",
                "augmented_system needs a successful prepare first",
            ));
        }
        self.solve(sd, u, current)?;
        self.assemble(sd);
        Ok((&sd.aug, &sd.aug_rhs))
    }

    pub(crate) fn assemble(&self, sd: &mut SystemData) {
        let (s, p) = (sd.s, sd.p);
        sd.aug.fill(0.0);
        sd.aug.view_mut((0, 0), (s, s)).copy_from(&sd.mass);
        for i in 0..p {
            for j in 0..s {
                sd.aug[(j, s + i)] = -sd.w[(i, j)];
                sd.aug[(s + i, j)] = sd.jc[(i, j)];
            }
        }
        for j in 0..s {
            sd.aug_rhs[j] = sd.tau[j] - sd.nle[j];
        }
        for i in 0..p {
            sd.aug_rhs[s + i] = sd.gamma[i];
        }
        if self.actuation() == Actuation::Voltage {
            for j in 0..s {
                sd.aug[(s + p + j, s + p + j)] = self.inductance[j];
                sd.aug_rhs[s + p + j] =
                    sd.input[j] - self.resistance[j] * sd.current[j] - self.km[j] * sd.qd[j];
            }
        }
    }

    pub(crate) fn solve_general(&self, sd: &mut SystemData) -> Result<()> {
        self.assemble(sd);
        let (s, p) = (sd.s, sd.p);
        sd.aug_lu.copy_from(&sd.aug);
        let (_, perm) = plu::factor::lu_in_place(
            view_mut(&mut sd.aug_lu),
            &mut sd.aug_perm,
            &mut sd.aug_perm_inv,
            Par::Seq,
            MemStack::new(&mut sd.stack),
            Default::default(),
        );
        let n = sd.aug_lu.nrows();
        let scale = sd.aug.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        if let Some(k) = (0..n).find(|&k| !(sd.aug_lu[(k, k)].abs() > 1e-14 * scale)) {
            let contact = if p > 0 {
                self.contacts()[0].name().to_string()
            } else {
                String::new()
            };
            return Err(Error::InconsistentContact {
                contact,
                reason: format!("the augmented matrix is singular (LU pivot {k})"),
            });
        }
        sd.aug_sol.copy_from(&sd.aug_rhs);
        let lu = view(&sd.aug_lu);
        plu::solve::solve_in_place(
            lu,
            lu,
            perm,
            col_mut(&mut sd.aug_sol),
            Par::Seq,
            MemStack::new(&mut sd.stack),
        );
        for j in 0..s {
            sd.qdd[j] = sd.aug_sol[j];
        }
        for i in 0..p {
            sd.f_n[i] = sd.aug_sol[s + i];
        }
        if self.actuation() == Actuation::Voltage {
            for j in 0..s {
                sd.di_dt[j] = sd.aug_sol[s + p + j];
            }
        }
        Ok(())
    }
}

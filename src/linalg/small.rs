//! Dense kernels for one fixed size N (const generic, unrolled by the compiler, on the stack):
//! the Cholesky factor `M = L Lᵀ` of an N × N SPD matrix, its solve, and a partial-pivot LU
//! of a small square block (the p × p contact matrix, p ≤ [`LU_MAX`]).
//!
//! The Cholesky is nalgebra's algorithm (left-looking by columns, the same operations in the
//! same order: `L_ij = (m_ij − Σ_{k<j} L_ik L_jk) / L_jj`, `L_jj = √(m_jj − Σ_{k<j} L_jk²)`),
//! so it gives the same factor bit for bit; what it saves is the generic dispatch around it.

use nalgebra::{SMatrix, SVector};

/// The largest block [`Lu`] factors.
pub(crate) const LU_MAX: usize = 4;

/// The lower Cholesky factor L of the symmetric `m` (only its lower triangle is read; L's
/// strict upper triangle is left as `m`'s), or `None` when `m` is not positive definite (a
/// pivot `m_jj − Σ L_jk²` that is not > 0, NaN included).
#[inline]
pub(crate) fn cholesky<const N: usize>(m: &SMatrix<f64, N, N>) -> Option<SMatrix<f64, N, N>> {
    let mut l = *m;
    for j in 0..N {
        let mut d = l[(j, j)];
        for k in 0..j {
            d -= l[(j, k)] * l[(j, k)];
        }
        if !(d > 0.0) {
            return None;
        }
        let d = d.sqrt();
        l[(j, j)] = d;
        for i in j + 1..N {
            let mut v = l[(i, j)];
            for k in 0..j {
                v -= l[(j, k)] * l[(i, k)];
            }
            l[(i, j)] = v / d;
        }
    }
    Some(l)
}

/// Overwrites `b` with `(L Lᵀ)⁻¹ b` (forward then back substitution; L's strict upper
/// triangle is not read).
#[inline]
pub(crate) fn llt_solve<const N: usize>(l: &SMatrix<f64, N, N>, b: &mut SVector<f64, N>) {
    for i in 0..N {
        let mut v = b[i];
        for k in 0..i {
            v -= l[(i, k)] * b[k];
        }
        b[i] = v / l[(i, i)];
    }
    for i in (0..N).rev() {
        let mut v = b[i];
        for k in i + 1..N {
            v -= l[(k, i)] * b[k];
        }
        b[i] = v / l[(i, i)];
    }
}

/// A partial-pivot LU `P A = L U` of an n × n block, n ≤ [`LU_MAX`] (row-major storage).
pub(crate) struct Lu {
    n: usize,
    lu: [[f64; LU_MAX]; LU_MAX],
    perm: [usize; LU_MAX],
}

impl Lu {
    /// Factors the n × n block `a(i, k)`; pivots by the largest magnitude in each column.
    #[inline]
    pub(crate) fn new(n: usize, a: impl Fn(usize, usize) -> f64) -> Lu {
        debug_assert!(n <= LU_MAX);
        let mut lu = [[0.0; LU_MAX]; LU_MAX];
        let mut perm = [0, 1, 2, 3];
        for (i, row) in lu.iter_mut().enumerate().take(n) {
            for (k, v) in row.iter_mut().enumerate().take(n) {
                *v = a(i, k);
            }
        }
        for k in 0..n {
            let mut best = k;
            for i in k + 1..n {
                if lu[i][k].abs() > lu[best][k].abs() {
                    best = i;
                }
            }
            lu.swap(k, best);
            perm.swap(k, best);
            let pivot = lu[k][k];
            if pivot == 0.0 {
                continue;
            }
            for i in k + 1..n {
                let f = lu[i][k] / pivot;
                lu[i][k] = f;
                for c in k + 1..n {
                    lu[i][c] -= f * lu[k][c];
                }
            }
        }
        Lu { n, lu, perm }
    }

    /// The pivot U_kk.
    #[inline]
    pub(crate) fn pivot(&self, k: usize) -> f64 {
        self.lu[k][k]
    }

    /// Overwrites `b` (length n) with `A⁻¹ b`.
    #[inline]
    pub(crate) fn solve(&self, b: &mut [f64]) {
        let n = self.n;
        let mut x = [0.0; LU_MAX];
        for i in 0..n {
            let mut v = b[self.perm[i]];
            for k in 0..i {
                v -= self.lu[i][k] * x[k];
            }
            x[i] = v;
        }
        for i in (0..n).rev() {
            let mut v = x[i];
            for k in i + 1..n {
                v -= self.lu[i][k] * x[k];
            }
            x[i] = v / self.lu[i][i];
        }
        b[..n].copy_from_slice(&x[..n]);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Cholesky, DMatrix};

    fn spd<const N: usize>() -> SMatrix<f64, N, N> {
        let a = SMatrix::<f64, N, N>::from_fn(|i, j| {
            1.0 / (1.0 + (i as f64 - j as f64).abs()) + 0.1 * ((i * j) % 3) as f64
        });
        a * a.transpose() + SMatrix::identity()
    }

    fn check<const N: usize>() {
        let m = spd::<N>();
        let l = cholesky(&m).unwrap();
        // Bit for bit nalgebra's factor (same operations in the same order).
        let reference = Cholesky::new(m).unwrap();
        for j in 0..N {
            for i in j..N {
                assert_eq!(l[(i, j)], reference.l_dirty()[(i, j)], "N = {N}");
            }
        }
        let x = SVector::<f64, N>::from_fn(|i, _| (i as f64 - 1.5).sin());
        let mut b = m * x;
        llt_solve(&l, &mut b);
        assert!((b - x).amax() < 1e-13, "N = {N}");
        let mut not_pd = m;
        not_pd[(N - 1, N - 1)] = -1.0;
        assert!(cholesky(&not_pd).is_none());
        not_pd[(N - 1, N - 1)] = f64::NAN;
        assert!(cholesky(&not_pd).is_none());
    }

    #[test]
    fn cholesky_matches_nalgebra_and_solves() {
        check::<1>();
        check::<2>();
        check::<3>();
        check::<4>();
        check::<7>();
        check::<8>();
    }

    /// The LU solves what nalgebra's LU solves, with a row exchange needed (zero leading entry).
    #[test]
    fn lu_solves_small_blocks() {
        for n in 1..=LU_MAX {
            let a = DMatrix::from_fn(n, n, |i, k| {
                if i == 0 && k == 0 && n > 1 {
                    0.0
                } else {
                    ((i * 5 + k * 3) % 7) as f64 - 2.5 + if i == k { 4.0 } else { 0.0 }
                }
            });
            let x: Vec<f64> = (0..n).map(|i| 0.3 * i as f64 - 1.0).collect();
            let mut b: Vec<f64> = (0..n)
                .map(|i| (0..n).map(|k| a[(i, k)] * x[k]).sum())
                .collect();
            let lu = Lu::new(n, |i, k| a[(i, k)]);
            assert!((0..n).all(|k| lu.pivot(k) != 0.0));
            lu.solve(&mut b);
            for i in 0..n {
                assert!((b[i] - x[i]).abs() < 1e-13, "n = {n}: {b:?} vs {x:?}");
            }
        }
    }
}

//! Dense kernels for one fixed size N (const generic, unrolled by the compiler, on the stack):
//! the Cholesky factor `M = L Lᵀ` of an N × N SPD matrix, its solve and dot products, for the
//! evaluation of systems with s ≤ 8 joints and p ≤ [`P_MAX`] contacts.
//!
//! The Cholesky is nalgebra's algorithm (left-looking by columns, the same operations in the
//! same order: `L_ij = (m_ij − Σ_{k<j} L_ik L_jk) / L_jj`, `L_jj = √(m_jj − Σ_{k<j} L_jk²)`),
//! so it gives the same factor bit for bit, and the solve rounds as nalgebra's Cholesky solve
//! (forward substitution by columns, back substitution by dot products); what they save is
//! the generic dispatch around them.

use nalgebra::{SMatrix, SVector};

/// The most contacts the fixed-size evaluation takes.
pub(crate) const P_MAX: usize = 4;

/// The lower Cholesky factor L of the symmetric `m` (N × N column-major, at least N² entries;
/// only its lower triangle is read; L's strict upper triangle is left as `m`'s), or `None`
/// when `m` is not positive definite (a pivot `m_jj − Σ L_jk²` that is not > 0, NaN included).
#[inline]
pub(crate) fn cholesky<const N: usize>(m: &[f64]) -> Option<SMatrix<f64, N, N>> {
    // One length check here, none per entry (the indices below are constants once unrolled).
    let m = &m[..N * N];
    let mut l = SMatrix::<f64, N, N>::from_fn(|i, j| m[i + j * N]);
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
    back_substitution(l, b);
}

/// Overwrites `b` with `L⁻ᵀ b` (the back substitution of [`llt_solve`]).
#[inline]
fn back_substitution<const N: usize>(l: &SMatrix<f64, N, N>, b: &mut SVector<f64, N>) {
    for i in (0..N).rev() {
        // The dot product first, then the difference: nalgebra's rounding.
        let mut d = 0.0;
        for k in i + 1..N {
            d += l[(k, i)] * b[k];
        }
        b[i] = (b[i] - d) / l[(i, i)];
    }
}

/// [`llt_solve`] of the unit vector e_c: column c of `(L Lᵀ)⁻¹`, bit for bit. The forward
/// substitution starts at row c: the rows above stay exactly +0 (`(0 − Σ L·0) / L_ii`), and
/// adding their zero products changes no later value.
#[inline]
pub(crate) fn llt_solve_unit<const N: usize>(l: &SMatrix<f64, N, N>, c: usize) -> SVector<f64, N> {
    let mut b = SVector::<f64, N>::zeros();
    b[c] = 1.0 / l[(c, c)];
    for i in c + 1..N {
        let mut v = 0.0;
        for k in c..i {
            v -= l[(i, k)] * b[k];
        }
        b[i] = v / l[(i, i)];
    }
    back_substitution(l, &mut b);
    b
}

/// `Σ_j a_j b_j` summed in order from j = 0, starting from the first product: the rounding of
/// `iter().sum()` (which folds from −0.0, and −0.0 + x = x), signed zeros included.
#[inline]
pub(crate) fn dot<const N: usize>(a: &SVector<f64, N>, b: &SVector<f64, N>) -> f64 {
    if N == 0 {
        return -0.0;
    }
    let mut d = a[0] * b[0];
    for j in 1..N {
        d += a[j] * b[j];
    }
    d
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Cholesky;

    fn spd<const N: usize>() -> SMatrix<f64, N, N> {
        let a = SMatrix::<f64, N, N>::from_fn(|i, j| {
            1.0 / (1.0 + (i as f64 - j as f64).abs()) + 0.1 * ((i * j) % 3) as f64
        });
        a * a.transpose() + SMatrix::identity()
    }

    fn check<const N: usize>() {
        let m = spd::<N>();
        let l = cholesky::<N>(m.as_slice()).unwrap();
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
        // The unit solves are the columns of nalgebra's inverse, bit for bit.
        let inverse = reference.inverse();
        for c in 0..N {
            assert_eq!(
                llt_solve_unit(&l, c),
                inverse.column(c),
                "N = {N}, column {c}"
            );
        }
        let mut not_pd = m;
        not_pd[(N - 1, N - 1)] = -1.0;
        assert!(cholesky::<N>(not_pd.as_slice()).is_none());
        not_pd[(N - 1, N - 1)] = f64::NAN;
        assert!(cholesky::<N>(not_pd.as_slice()).is_none());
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
}

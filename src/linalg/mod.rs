//! Linear algebra helpers: zero-copy faer views of nalgebra buffers, small SPD factors and
//! eigenvalues, fixed-size kernels (`small`) for the evaluation's factor and solve, and the
//! controller's small products (`products`).

pub(crate) mod products;
pub(crate) mod small;
mod spd;

pub(crate) use spd::{FixedFactor, SpdFactor};

use faer::{MatMut, MatRef};
use nalgebra::{DMatrix, DVector};

/// A faer view of an nalgebra matrix.
#[inline]
pub(crate) fn view(m: &DMatrix<f64>) -> MatRef<'_, f64> {
    MatRef::from_column_major_slice(m.as_slice(), m.nrows(), m.ncols())
}

/// A mutable faer view of an nalgebra matrix.
#[inline]
pub(crate) fn view_mut(m: &mut DMatrix<f64>) -> MatMut<'_, f64> {
    let (r, c) = m.shape();
    MatMut::from_column_major_slice_mut(m.as_mut_slice(), r, c)
}

/// A mutable faer view of an nalgebra vector as an n × 1 matrix.
#[inline]
pub(crate) fn col_mut(v: &mut DVector<f64>) -> MatMut<'_, f64> {
    let n = v.len();
    MatMut::from_column_major_slice_mut(v.as_mut_slice(), n, 1)
}

/// The rows among `rows` of a singular square matrix `m` that take part in a linear
/// dependence: the support of its left null vectors (yᵀm = 0), from an SVD. The null space is
/// spanned by the left singular vectors with σ ≤ 1e-8 σ_max, or by the one of the smallest σ
/// when none is that small (a matrix a pivot test found singular). For error reports only: it
/// allocates.
pub(crate) fn dependent_rows(m: &DMatrix<f64>, rows: std::ops::Range<usize>) -> Vec<usize> {
    if m.is_empty() || m.iter().any(|v| !v.is_finite()) {
        return Vec::new();
    }
    let svd = m.clone().svd(true, false);
    let (Some(u), sv) = (svd.u, svd.singular_values) else {
        return Vec::new();
    };
    let smax = sv.max();
    let smallest = sv.imin();
    let null: Vec<usize> = (0..sv.len())
        .filter(|&k| sv[k] <= 1e-8 * smax || k == smallest)
        .collect();
    rows.filter(|&i| null.iter().any(|&k| u[(i, k)].abs() > 1e-6))
        .collect()
}

/// Smallest eigenvalue of a small symmetric matrix `g` (m × m): closed form for m ≤ 3 (the
/// trigonometric solution of the characteristic cubic for m = 3; absolute error of order
/// ε·max|g|, enough for damping and singularity measures), faer's eigensolver for larger m (with
/// `stack`, which must hold `faer::linalg::evd::self_adjoint_evd_scratch(m, No)`). `eig` needs
/// m entries.
pub(crate) fn smallest_eigenvalue(
    g: &DMatrix<f64>,
    eig: &mut [f64],
    stack: &mut faer::dyn_stack::MemBuffer,
) -> f64 {
    match g.nrows() {
        0 => f64::NAN,
        1 => g[(0, 0)],
        2 => {
            let (a, b, c) = (g[(0, 0)], g[(0, 1)], g[(1, 1)]);
            0.5 * (a + c) - (0.25 * (a - c) * (a - c) + b * b).sqrt()
        }
        3 => smallest_eigenvalue_3(g),
        m => {
            let eig = &mut eig[..m];
            match faer::linalg::evd::self_adjoint_evd(
                view(g),
                faer::diag::DiagMut::from_slice_mut(eig),
                None,
                faer::Par::Seq,
                faer::dyn_stack::MemStack::new(stack),
                Default::default(),
            ) {
                Ok(()) => eig.iter().copied().fold(f64::INFINITY, f64::min),
                Err(_) => f64::NAN,
            }
        }
    }
}

/// Smallest eigenvalue of a symmetric 3 × 3 matrix (Smith 1961, "Eigenvalues of a symmetric
/// 3 × 3 matrix", Comm. ACM 4(4)).
fn smallest_eigenvalue_3(g: &DMatrix<f64>) -> f64 {
    let (a, b, c) = (g[(0, 0)], g[(1, 1)], g[(2, 2)]);
    let (d, e, f) = (g[(0, 1)], g[(0, 2)], g[(1, 2)]);
    let off = d * d + e * e + f * f;
    let q = (a + b + c) / 3.0;
    let (a1, b1, c1) = (a - q, b - q, c - q);
    let p2 = a1 * a1 + b1 * b1 + c1 * c1 + 2.0 * off;
    if p2 <= f64::MIN_POSITIVE {
        return q;
    }
    let p = (p2 / 6.0).sqrt();
    // det((g − q I) / p) / 2, clamped to the cosine's range against round-off.
    let det = a1 * (b1 * c1 - f * f) - d * (d * c1 - f * e) + e * (d * f - b1 * e);
    let r = (det / (2.0 * p * p * p)).clamp(-1.0, 1.0);
    let phi = r.acos() / 3.0;
    q + 2.0 * p * (phi + 2.0 * std::f64::consts::FRAC_PI_3).cos()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn smallest_eigenvalue_matches_a_full_eigensolver() {
        for m in 1..=6 {
            let a = DMatrix::from_fn(m, m, |i, j| {
                ((i * 7 + j * 3) % 5) as f64 - 1.7 + if i == j { 3.0 } else { 0.0 }
            });
            let g = &a * a.transpose();
            let reference = nalgebra::SymmetricEigen::new(g.clone()).eigenvalues.min();
            let req = faer::linalg::evd::self_adjoint_evd_scratch::<f64>(
                m,
                faer::linalg::evd::ComputeEigenvectors::No,
                faer::Par::Seq,
                Default::default(),
            );
            let mut stack = faer::dyn_stack::MemBuffer::new(req);
            let mut eig = vec![0.0; m];
            let got = smallest_eigenvalue(&g, &mut eig, &mut stack);
            assert!(
                (got - reference).abs() < 1e-10 * g.amax(),
                "m = {m}: {got} vs {reference}"
            );
        }
    }
}

#[cfg(test)]
mod dependent_rows_tests {
    use super::dependent_rows;
    use nalgebra::DMatrix;

    /// An augmented matrix `[M −Wᵀ; J_c 0]` (s = 2, p = 3) whose contact rows 2 and 4 are
    /// equal: those two are named, the independent contact row 3 is not; a singular block that
    /// involves no contact row names none.
    #[test]
    fn dependent_rows_of_an_augmented_matrix() {
        #[rustfmt::skip]
        let aug = DMatrix::from_row_slice(5, 5, &[
            2.0, 0.5, -1.0, -0.0, -1.0,
            0.5, 1.0, -0.3, -1.0, -0.3,
            1.0, 0.3,  0.0,  0.0,  0.0,
            0.0, 1.0,  0.0,  0.0,  0.0,
            1.0, 0.3,  0.0,  0.0,  0.0,
        ]);
        assert_eq!(dependent_rows(&aug, 2..5), vec![2, 4]);
        #[rustfmt::skip]
        let joints = DMatrix::from_row_slice(3, 3, &[
            1.0, 1.0, -1.0,
            1.0, 1.0, -1.0,
            0.0, 1.0,  0.0,
        ]);
        assert_eq!(dependent_rows(&joints, 2..3), Vec::<usize>::new());
    }
}

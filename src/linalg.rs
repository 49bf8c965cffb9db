//! Zero-copy views of nalgebra's column-major buffers as faer matrices.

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

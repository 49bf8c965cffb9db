//! Products of small dense matrices by loops over their column-major storage.
//!
//! The controller's matrices are a few rows by s columns (s ≤ 8 on the arms it is built for).
//! At these sizes nalgebra's `gemm`/`gemv` on dynamic matrices spend more instructions in
//! dispatch and per-element index checks than in the arithmetic, and hand larger products to
//! matrixmultiply, which allocates its packing buffers. Here the column length (the rows of a
//! column update, or the length of a dot product) is dispatched to a compile-time constant for
//! 1–8, so that the loops unroll without index checks, as nalgebra's fixed-size types do; longer
//! columns take plain loops. Measured with callgrind on x86-64: a 4 × 4 matrix-vector product
//! costs about 55 instructions this way, about 250 with index loops and more through nalgebra's
//! dynamic `gemv`; strided iterators (`step_by`) cost ten times more than index loops.
//! Every sum runs over the inner index in increasing order, as the plain triple loop does.
//!
//! Shapes (column-major, m × n means m rows):
//!
//! ```text
//! mul_ab:   out = a b      a: m × k, b: k × n, out: m × n
//! mul_abt:  out = a bᵀ     a: m × k, b: n × k, out: m × n
//! sub_atb:  out −= aᵀ b    a: k × m, b: k × n, out: m × n
//! gemv:     y = β y + α a x      a: m × n
//! gemv_tr:  y = β y + α aᵀ x     a: m × n
//! ```

use nalgebra::{DMatrix, DVector};

/// Calls `$f::<N>($args)` for the run-time length `$n` in 1..=8 (the loops of length N then
/// unroll without index checks), `$fallback` otherwise.
macro_rules! by_len {
    ($n:expr, $f:ident($($arg:expr),*), $fallback:expr) => {
        match $n {
            1 => $f::<1>($($arg),*),
            2 => $f::<2>($($arg),*),
            3 => $f::<3>($($arg),*),
            4 => $f::<4>($($arg),*),
            5 => $f::<5>($($arg),*),
            6 => $f::<6>($($arg),*),
            7 => $f::<7>($($arg),*),
            8 => $f::<8>($($arg),*),
            _ => $fallback,
        }
    };
}

/// Calls `$f::<$c, N>($args)` for the run-time length `$n` in 1..=8 inside a kernel already
/// specialized on `$c`, so that both loops of a product unroll; `$fallback` otherwise.
macro_rules! by_len_2nd {
    ($n:expr, $c:ident, $f:ident($($arg:expr),*), $fallback:expr) => {
        match $n {
            1 => $f::<$c, 1>($($arg),*),
            2 => $f::<$c, 2>($($arg),*),
            3 => $f::<$c, 3>($($arg),*),
            4 => $f::<$c, 4>($($arg),*),
            5 => $f::<$c, 5>($($arg),*),
            6 => $f::<$c, 6>($($arg),*),
            7 => $f::<$c, 7>($($arg),*),
            8 => $f::<$c, 8>($($arg),*),
            _ => $fallback,
        }
    };
}

/// The consecutive N-entry columns of a column-major slice (a trailing partial one is skipped).
#[inline(always)]
fn cols<const N: usize>(a: &[f64]) -> impl Iterator<Item = &[f64; N]> {
    a.chunks_exact(N).filter_map(|c| c.try_into().ok())
}

/// [`cols`], mutable.
#[inline(always)]
fn cols_mut<const N: usize>(a: &mut [f64]) -> impl Iterator<Item = &mut [f64; N]> {
    a.chunks_exact_mut(N).filter_map(|c| c.try_into().ok())
}

/// `Σ aᵢ bᵢ` over N entries, in increasing i.
#[inline(always)]
fn dot_n<const N: usize>(a: &[f64; N], b: &[f64; N]) -> f64 {
    let mut s = 0.0;
    for i in 0..N {
        s += a[i] * b[i];
    }
    s
}

/// `y += a f` over N entries.
#[inline(always)]
fn axpy_n<const N: usize>(y: &mut [f64; N], a: &[f64; N], f: f64) {
    for i in 0..N {
        y[i] += a[i] * f;
    }
}

/// `out = a b` with M rows: each column of out is `Σ_l a_l b_lj` over the columns a_l of a.
#[inline(always)]
fn mul_ab_n<const M: usize>(out: &mut [f64], a: &[f64], b: &[f64], k: usize) {
    by_len_2nd!(k, M, mul_ab_mk(out, a, b), {
        for (oj, bj) in cols_mut::<M>(out).zip(b.chunks_exact(k)) {
            *oj = [0.0; M];
            for (al, &blj) in cols::<M>(a).zip(bj) {
                axpy_n(oj, al, blj);
            }
        }
    })
}

/// [`mul_ab_n`] with K columns in a: `out_ij = Σ_l a_il b_lj` in increasing l.
#[inline(always)]
pub(crate) fn mul_ab_mk<const M: usize, const K: usize>(out: &mut [f64], a: &[f64], b: &[f64]) {
    let Some(a) = a.get(..M * K) else {
        return;
    };
    for (oj, bj) in cols_mut::<M>(out).zip(cols::<K>(b)) {
        let mut acc = [0.0; M];
        for l in 0..K {
            for i in 0..M {
                acc[i] += a[l * M + i] * bj[l];
            }
        }
        *oj = acc;
    }
}

/// `out = a bᵀ` with M rows: `Σ_l a_l (b_l)ᵀ` over the columns a_l, b_l (n entries).
#[inline(always)]
pub(crate) fn mul_abt_n<const M: usize>(out: &mut [f64], a: &[f64], b: &[f64], n: usize) {
    for (j, oj) in cols_mut::<M>(out).enumerate() {
        let mut acc = [0.0; M];
        for (l, al) in cols::<M>(a).enumerate() {
            axpy_n(&mut acc, al, b[j + l * n]);
        }
        *oj = acc;
    }
}

/// `out −= aᵀ b` with K rows in a and b: entry (i, j) is the dot product of columns a_i, b_j.
#[inline(always)]
fn sub_atb_n<const K: usize>(out: &mut [f64], a: &[f64], b: &[f64], m: usize) {
    by_len_2nd!(m, K, sub_atb_km(out, a, b), {
        for (oj, bj) in out.chunks_exact_mut(m).zip(cols::<K>(b)) {
            for (o, ai) in oj.iter_mut().zip(cols::<K>(a)) {
                *o -= dot_n(ai, bj);
            }
        }
    })
}

/// [`sub_atb_n`] with M columns in a (the rows of out).
#[inline(always)]
pub(crate) fn sub_atb_km<const K: usize, const M: usize>(out: &mut [f64], a: &[f64], b: &[f64]) {
    let Some(a) = a.get(..K * M) else {
        return;
    };
    for (oj, bj) in cols_mut::<M>(out).zip(cols::<K>(b)) {
        for i in 0..M {
            let mut d = 0.0;
            for l in 0..K {
                d += a[i * K + l] * bj[l];
            }
            oj[i] -= d;
        }
    }
}

/// `y = β y + α a x` with M rows.
#[inline(always)]
fn gemv_n<const M: usize>(y: &mut [f64], alpha: f64, a: &[f64], x: &[f64], beta: f64) {
    by_len_2nd!(x.len(), M, gemv_mn(y, alpha, a, x, beta), {
        let mut acc = [0.0; M];
        for (aj, &xj) in cols::<M>(a).zip(x) {
            axpy_n(&mut acc, aj, xj);
        }
        for (v, d) in y.iter_mut().zip(acc) {
            *v = if beta == 0.0 {
                alpha * d
            } else {
                beta * *v + alpha * d
            };
        }
    })
}

/// [`gemv_n`] with N columns in a.
#[inline(always)]
pub(crate) fn gemv_mn<const M: usize, const N: usize>(
    y: &mut [f64],
    alpha: f64,
    a: &[f64],
    x: &[f64],
    beta: f64,
) {
    let (Some(a), Some(x)) = (a.get(..M * N), x.get(..N)) else {
        return;
    };
    let mut acc = [0.0; M];
    for j in 0..N {
        for i in 0..M {
            acc[i] += a[j * M + i] * x[j];
        }
    }
    for (v, d) in y.iter_mut().zip(acc) {
        *v = if beta == 0.0 {
            alpha * d
        } else {
            beta * *v + alpha * d
        };
    }
}

/// `y = β y + α aᵀ x` with K rows in a.
#[inline(always)]
fn gemv_tr_n<const K: usize>(y: &mut [f64], alpha: f64, a: &[f64], x: &[f64], beta: f64) {
    by_len_2nd!(y.len(), K, gemv_tr_kn(y, alpha, a, x, beta), {
        let Some(x) = cols::<K>(x).next() else {
            return;
        };
        for (v, aj) in y.iter_mut().zip(cols::<K>(a)) {
            let d = alpha * dot_n(aj, x);
            *v = if beta == 0.0 { d } else { beta * *v + d };
        }
    })
}

/// [`gemv_tr_n`] with N columns in a (the entries of y).
#[inline(always)]
pub(crate) fn gemv_tr_kn<const K: usize, const N: usize>(
    y: &mut [f64],
    alpha: f64,
    a: &[f64],
    x: &[f64],
    beta: f64,
) {
    let (Some(a), Some(x)) = (a.get(..K * N), x.get(..K)) else {
        return;
    };
    for (j, v) in y.iter_mut().enumerate().take(N) {
        let mut s = 0.0;
        for l in 0..K {
            s += a[j * K + l] * x[l];
        }
        let d = alpha * s;
        *v = if beta == 0.0 { d } else { beta * *v + d };
    }
}

/// `out = a b` (a: m × k, b: k × n, out: m × n).
pub(crate) fn mul_ab(out: &mut DMatrix<f64>, a: &DMatrix<f64>, b: &DMatrix<f64>) {
    let (m, k) = a.shape();
    debug_assert_eq!(b.nrows(), k);
    debug_assert_eq!(out.shape(), (m, b.ncols()));
    if k == 0 {
        out.fill(0.0);
        return;
    }
    let (o, a, b) = (out.as_mut_slice(), a.as_slice(), b.as_slice());
    by_len!(m, mul_ab_n(o, a, b, k), {
        for j in 0..o.len() / m.max(1) {
            for i in 0..m {
                o[i + j * m] = (0..k).map(|l| a[i + l * m] * b[l + j * k]).sum();
            }
        }
    })
}

/// `out = a bᵀ` (a: m × k, b: n × k, out: m × n).
pub(crate) fn mul_abt(out: &mut DMatrix<f64>, a: &DMatrix<f64>, b: &DMatrix<f64>) {
    let (m, k) = a.shape();
    let n = b.nrows();
    debug_assert_eq!(b.ncols(), k);
    debug_assert_eq!(out.shape(), (m, n));
    if k == 0 || n == 0 {
        out.fill(0.0);
        return;
    }
    let (o, a, b) = (out.as_mut_slice(), a.as_slice(), b.as_slice());
    by_len!(m, mul_abt_n(o, a, b, n), {
        for j in 0..n {
            for i in 0..m {
                o[i + j * m] = (0..k).map(|l| a[i + l * m] * b[j + l * n]).sum();
            }
        }
    })
}

/// `out −= aᵀ b` (a: k × m, b: k × n, out: m × n).
pub(crate) fn sub_atb(out: &mut DMatrix<f64>, a: &DMatrix<f64>, b: &DMatrix<f64>) {
    let (k, m) = a.shape();
    debug_assert_eq!(b.nrows(), k);
    debug_assert_eq!(out.shape(), (m, b.ncols()));
    if m == 0 || k == 0 {
        return;
    }
    let (o, a, b) = (out.as_mut_slice(), a.as_slice(), b.as_slice());
    by_len!(k, sub_atb_n(o, a, b, m), {
        for (oj, bj) in o.chunks_exact_mut(m).zip(b.chunks_exact(k)) {
            for (v, ai) in oj.iter_mut().zip(a.chunks_exact(k)) {
                *v -= dot(ai, bj);
            }
        }
    })
}

/// `y = β y + α a x` (a: m × n, x: n, y: m); β = 0 overwrites y.
pub(crate) fn gemv(y: &mut DVector<f64>, alpha: f64, a: &DMatrix<f64>, x: &[f64], beta: f64) {
    let m = a.nrows();
    debug_assert_eq!(a.ncols(), x.len());
    debug_assert_eq!(y.len(), m);
    let (y, a) = (y.as_mut_slice(), a.as_slice());
    by_len!(m, gemv_n(y, alpha, a, x, beta), {
        for (i, v) in y.iter_mut().enumerate() {
            let d: f64 = x.iter().enumerate().map(|(j, &xj)| a[i + j * m] * xj).sum();
            *v = if beta == 0.0 {
                alpha * d
            } else {
                beta * *v + alpha * d
            };
        }
    })
}

/// `y = β y + α aᵀ x` (a: m × n, x: m, y: n); β = 0 overwrites y.
pub(crate) fn gemv_tr(y: &mut DVector<f64>, alpha: f64, a: &DMatrix<f64>, x: &[f64], beta: f64) {
    let m = a.nrows();
    debug_assert_eq!(x.len(), m);
    debug_assert_eq!(y.len(), a.ncols());
    let (y, a) = (y.as_mut_slice(), a.as_slice());
    if m == 0 {
        y.iter_mut()
            .for_each(|v| *v = if beta == 0.0 { 0.0 } else { beta * *v });
        return;
    }
    by_len!(m, gemv_tr_n(y, alpha, a, x, beta), {
        for (v, aj) in y.iter_mut().zip(a.chunks_exact(m)) {
            let d = alpha * dot(aj, x);
            *v = if beta == 0.0 { d } else { beta * *v + d };
        }
    })
}

/// `Σ aᵢ bᵢ` in increasing i.
#[inline]
pub(crate) fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).fold(0.0, |s, (x, y)| s + x * y)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn m(r: usize, c: usize, seed: f64) -> DMatrix<f64> {
        DMatrix::from_fn(r, c, |i, j| ((i * 7 + j * 3) as f64 * 0.37 + seed).sin())
    }

    /// Every product agrees with nalgebra's operators, for all shapes up to 5 (empty ones too).
    #[test]
    fn products_match_nalgebra() {
        for r in 0..=5 {
            for k in 0..=5 {
                for c in 0..=5 {
                    let (a, b) = (m(r, k, 0.1), m(k, c, 0.7));
                    let mut out = m(r, c, 2.0);
                    mul_ab(&mut out, &a, &b);
                    assert!((&out - &a * &b).amax() < 1e-14);
                    let bt = b.transpose();
                    mul_abt(&mut out, &a, &bt);
                    assert!((&out - &a * &b).amax() < 1e-14);
                    let at = a.transpose();
                    let mut acc = m(r, c, 3.0);
                    let before = acc.clone();
                    sub_atb(&mut acc, &at, &b);
                    assert!((&acc - (before - &a * &b)).amax() < 1e-14);
                }
                let a = m(r, k, 0.3);
                let x = DVector::from_fn(k, |i, _| (i as f64).cos());
                let y0 = DVector::from_fn(r, |i, _| (i as f64 + 0.5).sin());
                for beta in [0.0, 1.0, -0.5] {
                    let mut y = y0.clone();
                    gemv(&mut y, 1.5, &a, x.as_slice(), beta);
                    let want = &y0 * beta + &a * &x * 1.5;
                    assert!((y - want).amax() < 1e-14);
                    let xt = DVector::from_fn(r, |i, _| (i as f64 * 0.3).cos());
                    let yt0 = DVector::from_fn(k, |i, _| (i as f64 - 0.5).sin());
                    let mut yt = yt0.clone();
                    gemv_tr(&mut yt, -2.0, &a, xt.as_slice(), beta);
                    let want = &yt0 * beta - a.transpose() * &xt * 2.0;
                    assert!((yt - want).amax() < 1e-14);
                }
            }
        }
    }
}

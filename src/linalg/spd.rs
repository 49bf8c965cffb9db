//! Cholesky factors of small symmetric positive definite matrices, sized for speed: M̃ = M + J_m,
//! the controller's bᵀb and task Gram matrices.
//!
//! Up to 8 × 8 the factor is nalgebra's fixed-size Cholesky (unrolled, on the stack); larger
//! matrices use faer's in-place Cholesky with a preallocated `MemStack`. At 4 × 4 the fixed-size
//! path factors and solves in a fraction of the time of faer's general kernels, whose dispatch
//! dominates at that size (measured with callgrind: about 450 instructions per faer triangular
//! solve of a 4 × 4, against a few dozen).

use super::{view, view_mut};
use faer::Par;
use faer::dyn_stack::{MemBuffer, MemStack};
use faer::linalg::cholesky::llt;
use nalgebra::{
    Cholesky, Const, DMatrix, DefaultAllocator, Dim, Dyn, OMatrix, SMatrix, SVector,
    allocator::Allocator,
};

/// The fixed-size N × N factor, for kernels written for one size (const generic).
pub(crate) trait FixedFactor<const N: usize> {
    /// Stores a lower factor L computed elsewhere (strict upper triangle ignored) as the
    /// N × N variant, in place when it already is one.
    fn set_lower(&mut self, l: SMatrix<f64, N, N>);

    /// The lower factor L (strict upper triangle not meaningful) when the factor is the
    /// N × N variant.
    fn lower(&self) -> Option<&SMatrix<f64, N, N>>;
}

macro_rules! fixed_sizes {
    ($($n:literal => $var:ident),* $(,)?) => {
        /// A factored symmetric positive definite matrix.
        #[derive(Clone, Debug)]
        pub(crate) enum SpdFactor {
            $(
                #[doc = concat!("Fixed-size ", stringify!($n), " × ", stringify!($n), ".")]
                $var(Cholesky<f64, Const<$n>>),
            )*
            /// faer's factor, stored in the dense buffer.
            Dense,
            /// Not factored yet.
            Empty,
        }

        impl SpdFactor {
            /// Factors `m` (n × n, symmetric). `dense` (n × n) and `stack` are used for n > 8.
            /// Returns `None` when `m` is not positive definite.
            pub(crate) fn factor(m: &DMatrix<f64>, dense: &mut DMatrix<f64>, stack: &mut MemBuffer) -> Option<Self> {
                match m.nrows() {
                    $($n => Cholesky::new(m.fixed_view::<$n, $n>(0, 0).into_owned()).map(SpdFactor::$var),)*
                    _ => {
                        dense.copy_from(m);
                        llt::factor::cholesky_in_place(
                            view_mut(dense),
                            Default::default(),
                            Par::Seq,
                            MemStack::new(stack),
                            Default::default(),
                        )
                        .ok()
                        .map(|_| SpdFactor::Dense)
                    }
                }
            }

            /// Factors `m` into `self`, reusing the variant's storage when the size matches
            /// (no copy of the whole enum). Returns `false` when `m` is not positive definite.
            pub(crate) fn refactor(&mut self, m: &DMatrix<f64>, dense: &mut DMatrix<f64>, stack: &mut MemBuffer) -> bool {
                match (m.nrows(), &mut *self) {
                    $(($n, SpdFactor::$var(ch)) => match Cholesky::new(m.fixed_view::<$n, $n>(0, 0).into_owned()) {
                        Some(c) => {
                            *ch = c;
                            true
                        }
                        None => false,
                    },)*
                    _ => match SpdFactor::factor(m, dense, stack) {
                        Some(f) => {
                            *self = f;
                            true
                        }
                        None => false,
                    },
                }
            }

            /// Overwrites `b` (n × c) with `m⁻¹ b`.
            pub(crate) fn solve_mut<C: Dim>(&self, dense: &DMatrix<f64>, b: &mut OMatrix<f64, Dyn, C>, stack: &mut MemBuffer)
            where
                DefaultAllocator: Allocator<Dyn, C>,
            {
                match self {
                    $(SpdFactor::$var(ch) => ch.solve_mut(b),)*
                    SpdFactor::Dense => {
                        let (r, c) = b.shape();
                        let bm = faer::MatMut::from_column_major_slice_mut(b.as_mut_slice(), r, c);
                        llt::solve::solve_in_place(view(dense), bm, Par::Seq, MemStack::new(stack));
                    }
                    SpdFactor::Empty => {}
                }
            }

            /// Overwrites `b` (length n) with `m⁻¹ b`; the fixed sizes by unrolled
            /// substitutions on the stack ([`llt_solve`](super::small::llt_solve)).
            pub(crate) fn solve_slice(&self, dense: &DMatrix<f64>, b: &mut [f64], stack: &mut MemBuffer) {
                match self {
                    $(SpdFactor::$var(ch) => {
                        let mut v = SVector::<f64, $n>::from_fn(|i, _| b[i]);
                        super::small::llt_solve(ch.l_dirty(), &mut v);
                        for (b, v) in b[..$n].iter_mut().zip(v.as_slice()) {
                            *b = *v;
                        }
                    })*
                    SpdFactor::Dense => {
                        let bm = faer::MatMut::from_column_major_slice_mut(b, dense.nrows(), 1);
                        llt::solve::solve_in_place(view(dense), bm, Par::Seq, MemStack::new(stack));
                    }
                    SpdFactor::Empty => {}
                }
            }
        }

        $(
            impl FixedFactor<$n> for SpdFactor {
                #[inline]
                fn set_lower(&mut self, l: SMatrix<f64, $n, $n>) {
                    match self {
                        SpdFactor::$var(ch) => *ch = Cholesky::pack_dirty(l),
                        _ => *self = SpdFactor::$var(Cholesky::pack_dirty(l)),
                    }
                }

                #[inline]
                fn lower(&self) -> Option<&SMatrix<f64, $n, $n>> {
                    match self {
                        SpdFactor::$var(ch) => Some(ch.l_dirty()),
                        _ => None,
                    }
                }
            }
        )*
    };
}

fixed_sizes!(1 => S1, 2 => S2, 3 => S3, 4 => S4, 5 => S5, 6 => S6, 7 => S7, 8 => S8);

#[cfg(test)]
mod tests {
    use super::*;
    use faer::dyn_stack::StackReq;

    /// Both paths (fixed-size and faer) solve SPD systems of every size to round-off.
    #[test]
    fn solves_spd_systems_of_all_sizes() {
        for n in 1..=11 {
            let mut a = DMatrix::<f64>::zeros(n, n);
            for i in 0..n {
                for j in 0..n {
                    a[(i, j)] =
                        1.0 / (1.0 + (i as f64 - j as f64).abs()) + 0.1 * ((i * j) % 3) as f64;
                }
            }
            let a = &a * a.transpose() + DMatrix::identity(n, n);
            let x = DMatrix::from_fn(n, 2, |i, j| (i as f64 - 1.5 * j as f64).sin());
            let mut b = &a * &x;
            let mut dense = DMatrix::zeros(n, n);
            let req = StackReq::any_of(&[
                llt::factor::cholesky_in_place_scratch::<f64>(n, Par::Seq, Default::default()),
                llt::solve::solve_in_place_scratch::<f64>(n, 2, Par::Seq),
            ]);
            let mut stack = MemBuffer::new(req);
            let f = SpdFactor::factor(&a, &mut dense, &mut stack).unwrap();
            f.solve_mut(&dense, &mut b, &mut stack);
            assert!((b - x).amax() < 1e-12, "n = {n}");
        }
        let not_pd = DMatrix::from_row_slice(2, 2, &[1.0, 2.0, 2.0, 1.0]);
        let mut dense = DMatrix::zeros(2, 2);
        let mut stack = MemBuffer::new(StackReq::EMPTY);
        assert!(SpdFactor::factor(&not_pd, &mut dense, &mut stack).is_none());
    }
}

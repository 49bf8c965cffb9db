//! The classic fourth-order Runge–Kutta method with a fixed step.
//!
//! ```text
//! k₁ = f(t, x)            k₂ = f(t + h/2, x + h/2 k₁)
//! k₃ = f(t + h/2, x + h/2 k₂)   k₄ = f(t + h, x + h k₃)
//! x(t + h) = x + h/6 (k₁ + 2k₂ + 2k₃ + k₄)         local error O(h⁵), global O(h⁴)
//! ```

use crate::error::Result;

/// A first-order system `ẋ = f(t, x)` of fixed dimension.
pub trait OdeSystem {
    /// Dimension of x.
    fn dim(&self) -> usize;
    /// Writes `ẋ = f(t, x)` into `dx`; `stage` is 0–3 within an RK4 step (0 at the step start).
    ///
    /// # Errors
    /// Any; the step is abandoned and `x` left unchanged.
    fn derivative(&mut self, stage: usize, t: f64, x: &[f64], dx: &mut [f64]) -> Result<()>;
}

/// `dst.copy_from_slice(src)` for the short vectors of a step (a joint's or a contact's
/// values, the state of a small arm): up to 16 entries are copied by fixed-size moves
/// instead of a call to `memcpy`, whose call and size dispatch cost more than such a copy.
/// The bits copied are the same.
///
/// # Panics
/// When the lengths differ, as `copy_from_slice`.
#[inline(always)]
pub(crate) fn copy_small(dst: &mut [f64], src: &[f64]) {
    /// Copies `src` into `dst` when both have length `N`; says whether it did.
    #[inline(always)]
    fn fixed<const N: usize>(dst: &mut [f64], src: &[f64]) -> bool {
        match (<&mut [f64; N]>::try_from(dst), <&[f64; N]>::try_from(src)) {
            (Ok(d), Ok(s)) => {
                *d = *s;
                true
            }
            _ => false,
        }
    }
    macro_rules! by_length {
        ($($n:literal)*) => {
            match src.len() {
                $($n => fixed::<$n>(dst, src),)*
                _ => false,
            }
        };
    }
    if !by_length!(1 2 3 4 5 6 7 8 9 10 11 12 13 14 15 16) {
        dst.copy_from_slice(src);
    }
}

/// `out.extend_from_slice(src)` for short vectors as [`copy_small`] copies them: up to 16
/// entries by fixed-size moves, longer ones through `extend_from_slice`.
#[inline(always)]
pub(crate) fn extend_small(out: &mut Vec<f64>, src: &[f64]) {
    macro_rules! by_length {
        ($($n:literal)*) => {
            match src.len() {
                0 => {}
                1 => out.push(src[0]),
                $($n => match <&[f64; $n]>::try_from(src) {
                    Ok(a) => out.extend_from_slice(a),
                    Err(_) => out.extend_from_slice(src),
                },)*
                _ => out.extend_from_slice(src),
            }
        };
    }
    by_length!(2 3 4 5 6 7 8 9 10 11 12 13 14 15 16)
}

/// `v` as a slice of the constant length `N` (0: `v` as it is), so that the loops and
/// copies over it compile to fixed-size code: the caller dispatches once on its length.
///
/// # Panics
/// When `N` is not 0 and `v` does not have length `N` (a caller's broken invariant).
#[inline(always)]
pub(crate) fn fixed_len<const N: usize>(v: &[f64]) -> &[f64] {
    if N == 0 {
        return v;
    }
    assert_eq!(v.len(), N, "a vector of fixed length");
    &v[..N]
}

/// [`fixed_len`] for a mutable slice.
///
/// # Panics
/// As [`fixed_len`].
#[inline(always)]
pub(crate) fn fixed_len_mut<const N: usize>(v: &mut [f64]) -> &mut [f64] {
    if N == 0 {
        return v;
    }
    assert_eq!(v.len(), N, "a vector of fixed length");
    &mut v[..N]
}

/// RK4 with preallocated stage buffers: [`Rk4::step`] allocates nothing.
#[derive(Clone, Debug)]
pub struct Rk4 {
    k: [Vec<f64>; 4],
    tmp: Vec<f64>,
}

impl Rk4 {
    /// Buffers for systems of dimension `dim`.
    pub fn new(dim: usize) -> Self {
        Rk4 {
            k: std::array::from_fn(|_| vec![0.0; dim]),
            tmp: vec![0.0; dim],
        }
    }

    /// Advances `x` from `t` to `t + h`.
    ///
    /// # Errors
    /// An error of `f`; `x` is then unchanged.
    pub fn step<F: OdeSystem + ?Sized>(
        &mut self,
        f: &mut F,
        t: f64,
        h: f64,
        x: &mut [f64],
    ) -> Result<()> {
        self.step_to(f, t, t + h, x)
    }

    /// Advances `x` from `t` to `t1`; the last stage is evaluated at exactly `t1`, so that a
    /// caller computing sample times as `k h` sees the same time at the next step's start.
    ///
    /// # Errors
    /// An error of `f`; `x` is then unchanged.
    pub fn step_to<F: OdeSystem + ?Sized>(
        &mut self,
        f: &mut F,
        t: f64,
        t1: f64,
        x: &mut [f64],
    ) -> Result<()> {
        f.derivative(0, t, x, &mut self.k[0])?;
        self.finish_to(f, t, t1, x)
    }

    /// The first stage's buffer k₁ (length `dim`), for a caller that evaluates `f(t, x)`
    /// itself before [`finish_to`](Rk4::finish_to).
    pub fn k1_mut(&mut self) -> &mut [f64] {
        &mut self.k[0]
    }

    /// Advances `x` from `t` to `t1` as [`step_to`](Rk4::step_to) does, with k₁ = f(t, x)
    /// already in [`k1_mut`](Rk4::k1_mut): evaluates the stages 1–3 and combines them.
    ///
    /// # Errors
    /// An error of `f`; `x` is then unchanged.
    pub fn finish_to<F: OdeSystem + ?Sized>(
        &mut self,
        f: &mut F,
        t: f64,
        t1: f64,
        x: &mut [f64],
    ) -> Result<()> {
        let w = self.stages::<0, F>(f, t, t1, x)? / 6.0;
        let [k1, k2, k3, k4] = &self.k;
        for ((((xi, a), b), c), d) in x.iter_mut().zip(k1).zip(k2).zip(k3).zip(k4) {
            *xi += w * (a + 2.0 * b + 2.0 * c + d);
        }
        Ok(())
    }

    /// As [`finish_to`](Rk4::finish_to), but `x` is changed only when every entry of
    /// x(t₁) is finite: otherwise `x` is left as it was and the index of the first
    /// non-finite entry is returned (one pass for the combination and the check, and no
    /// copy of the start state for the caller to undo with).
    ///
    /// # Errors
    /// An error of `f`; `x` is then unchanged.
    pub fn finish_to_finite<F: OdeSystem + ?Sized>(
        &mut self,
        f: &mut F,
        t: f64,
        t1: f64,
        x: &mut [f64],
    ) -> Result<Option<usize>> {
        // The state dimension as a constant for the small arms (2s or 3s, s <= 8): the stage
        // updates and the combination compile to fixed-size code.
        macro_rules! by_dim {
            ($($n:literal)*) => {
                match x.len() {
                    $($n => self.finish_finite_n::<$n, F>(f, t, t1, x),)*
                    _ => self.finish_finite_n::<0, F>(f, t, t1, x),
                }
            };
        }
        by_dim!(2 3 4 6 8 9 10 12 14 15 16 18 21 24)
    }

    /// [`finish_to_finite`](Rk4::finish_to_finite) for `x` of the length `N` (0: any).
    #[inline(always)]
    fn finish_finite_n<const N: usize, F: OdeSystem + ?Sized>(
        &mut self,
        f: &mut F,
        t: f64,
        t1: f64,
        x: &mut [f64],
    ) -> Result<Option<usize>> {
        let w = self.stages::<N, F>(f, t, t1, x)? / 6.0;
        let [k1, k2, k3, k4] = &self.k;
        let k = [
            fixed_len::<N>(k1),
            fixed_len::<N>(k2),
            fixed_len::<N>(k3),
            fixed_len::<N>(k4),
        ];
        if !combine_finite(fixed_len_mut::<N>(&mut self.tmp), fixed_len::<N>(x), k, w) {
            return Ok(self.tmp.iter().position(|v| !v.is_finite()));
        }
        fixed_len_mut::<N>(x).copy_from_slice(fixed_len::<N>(&self.tmp));
        Ok(None)
    }

    /// The stages 1–3 from `t` to `t1` (k₁ already in place); returns the step h = t₁ − t.
    /// `N` is the length of `x` when the caller dispatched on it (fixed-size loops), else 0.
    #[inline]
    fn stages<const N: usize, F: OdeSystem + ?Sized>(
        &mut self,
        f: &mut F,
        t: f64,
        t1: f64,
        x: &[f64],
    ) -> Result<f64> {
        let h = t1 - t;
        let [k1, k2, k3, k4] = &mut self.k;
        let tmp = &mut self.tmp;
        let x = fixed_len::<N>(x);
        // Zipped loops: no per-element index checks.
        let stage = |tmp: &mut [f64], c: f64, k: &[f64]| {
            for ((y, &xi), &ki) in fixed_len_mut::<N>(tmp)
                .iter_mut()
                .zip(x)
                .zip(fixed_len::<N>(k))
            {
                *y = xi + c * ki;
            }
        };
        stage(tmp, 0.5 * h, k1.as_slice());
        f.derivative(1, t + 0.5 * h, tmp, k2)?;
        stage(tmp, 0.5 * h, k2.as_slice());
        f.derivative(2, t + 0.5 * h, tmp, k3)?;
        stage(tmp, h, k3.as_slice());
        f.derivative(3, t1, tmp, k4)?;
        Ok(h)
    }
}

/// `y = x + w (k₁ + 2k₂ + 2k₃ + k₄)`; whether every entry of y is finite. The slices are
/// arguments so that the compiler knows they do not overlap (fields of one struct it
/// cannot tell apart would need run-time overlap checks before the vector loop).
#[inline(always)]
fn combine_finite(y: &mut [f64], x: &[f64], k: [&[f64]; 4], w: f64) -> bool {
    let [k1, k2, k3, k4] = k;
    let mut finite = true;
    for (y, ((((&xi, a), b), c), d)) in y.iter_mut().zip(x.iter().zip(k1).zip(k2).zip(k3).zip(k4)) {
        *y = xi + w * (a + 2.0 * b + 2.0 * c + d);
        finite &= y.is_finite();
    }
    finite
}

#[cfg(test)]
mod tests {
    use super::*;

    struct Oscillator;
    impl OdeSystem for Oscillator {
        fn dim(&self) -> usize {
            2
        }
        fn derivative(&mut self, _s: usize, _t: f64, x: &[f64], dx: &mut [f64]) -> Result<()> {
            dx[0] = x[1];
            dx[1] = -x[0];
            Ok(())
        }
    }

    /// Global error of the harmonic oscillator falls ~16× per halving of the step.
    #[test]
    fn fourth_order_on_harmonic_oscillator() {
        let err = |n: usize| {
            let h = 1.0 / n as f64;
            let mut x = [1.0, 0.0];
            let mut rk = Rk4::new(2);
            for k in 0..n {
                rk.step(&mut Oscillator, k as f64 * h, h, &mut x).unwrap();
            }
            (x[0] - 1f64.cos()).abs() + (x[1] + 1f64.sin()).abs()
        };
        let ratio = err(20) / err(40);
        assert!((14.0..18.0).contains(&ratio), "ratio {ratio}");
    }

    /// ẋ = x² from x₀ = 10¹⁰⁰ overflows within one step of 1: x(t₁) is +∞.
    struct Blowup;
    impl OdeSystem for Blowup {
        fn dim(&self) -> usize {
            2
        }
        fn derivative(&mut self, _s: usize, _t: f64, x: &[f64], dx: &mut [f64]) -> Result<()> {
            dx[0] = 0.0;
            dx[1] = x[1] * x[1];
            Ok(())
        }
    }

    /// The checked finish gives the same bits as `finish_to`, and leaves x as it was when
    /// x(t₁) is not finite, naming the first such entry.
    #[test]
    fn checked_finish_matches_and_keeps_x_on_overflow() {
        let (t, t1) = (0.3, 0.3 + 0.05);
        let mut a = [0.7, -0.2];
        let mut b = a;
        let mut rk = Rk4::new(2);
        Oscillator.derivative(0, t, &a, rk.k1_mut()).unwrap();
        rk.finish_to(&mut Oscillator, t, t1, &mut a).unwrap();
        Oscillator.derivative(0, t, &b, rk.k1_mut()).unwrap();
        assert_eq!(
            rk.finish_to_finite(&mut Oscillator, t, t1, &mut b).unwrap(),
            None
        );
        assert_eq!(a.map(f64::to_bits), b.map(f64::to_bits));

        let mut x = [1.0, 1e100];
        Blowup.derivative(0, 0.0, &x, rk.k1_mut()).unwrap();
        let k = rk.finish_to_finite(&mut Blowup, 0.0, 1.0, &mut x).unwrap();
        assert_eq!(k, Some(1));
        assert_eq!(x, [1.0, 1e100]);
    }

    /// ẋᵢ = sin(x₍ᵢ₊₁₎ mod n) − 0.3 xᵢ: coupled and nonlinear, of any dimension.
    struct Ring(usize);
    impl OdeSystem for Ring {
        fn dim(&self) -> usize {
            self.0
        }
        fn derivative(&mut self, _s: usize, _t: f64, x: &[f64], dx: &mut [f64]) -> Result<()> {
            let n = x.len();
            for (i, d) in dx.iter_mut().enumerate() {
                *d = x[(i + 1) % n].sin() - 0.3 * x[i];
            }
            Ok(())
        }
    }

    /// The checked finish takes fixed-size code for the dimensions it dispatches on and the
    /// general loop for the others: on both it gives the bits of `finish_to` (the general
    /// loop, no dispatch).
    #[test]
    fn checked_finish_matches_at_every_dimension() {
        for n in 1..=30 {
            let x0: Vec<f64> = (0..n).map(|i| 0.1 + 0.37 * i as f64).collect();
            let (t, t1) = (0.2, 0.2 + 0.01);
            let mut rk = Rk4::new(n);
            let mut a = x0.clone();
            Ring(n).derivative(0, t, &a, rk.k1_mut()).unwrap();
            rk.finish_to(&mut Ring(n), t, t1, &mut a).unwrap();
            let mut b = x0.clone();
            Ring(n).derivative(0, t, &b, rk.k1_mut()).unwrap();
            assert_eq!(
                rk.finish_to_finite(&mut Ring(n), t, t1, &mut b).unwrap(),
                None
            );
            let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
            assert_eq!(bits(&a), bits(&b), "dimension {n}");
            assert_ne!(a, x0, "dimension {n}: the step moved the state");
        }
    }

    /// The short copies give what `copy_from_slice` and `extend_from_slice` give, at every
    /// length below, at and above the fixed-size ones.
    #[test]
    fn short_copies_match_the_slice_methods() {
        for n in 0..=20 {
            let src: Vec<f64> = (0..n).map(|i| -1.5 + i as f64 * 0.25).collect();
            let mut dst = vec![f64::NAN; n];
            copy_small(&mut dst, &src);
            assert_eq!(dst, src, "copy_small, length {n}");
            let mut out = vec![7.0];
            extend_small(&mut out, &src);
            let mut want = vec![7.0];
            want.extend_from_slice(&src);
            assert_eq!(out, want, "extend_small, length {n}");
            assert_eq!(fixed_len::<0>(&src), &src[..]);
        }
        assert_eq!(fixed_len::<3>(&[1.0, 2.0, 3.0]), &[1.0, 2.0, 3.0]);
    }

    /// Lengths that differ are refused as `copy_from_slice` refuses them.
    #[test]
    #[should_panic]
    fn short_copy_of_unequal_lengths_panics() {
        copy_small(&mut [0.0; 3], &[1.0, 2.0]);
    }
}

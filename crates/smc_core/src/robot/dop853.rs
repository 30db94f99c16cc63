//! The embedded Runge-Kutta pair DOP853 of Dormand and Prince (order 8, error estimators of
//! orders 5 and 3, Hairer's combined error norm) with its 7th-order dense output, following
//! `SciPy`'s `solve_ivp(method="DOP853")` step by step (coefficients in
//! [`super::dop853_coefficients`]).
//!
//! One step from `(t, y)` with size `h`: stages `K_s = f(t + c_s h, y + h sum_j A_sj K_j)`,
//! `y_new = y + h sum_s B_s K_s`, FSAL `K_12 = f(t + h, y_new)`. Error norm, with
//! `scale = atol + rtol max(|y|, |y_new|)`, `e5 = K^T E5 / scale`, `e3 = K^T E3 / scale`:
//! `err = |h| |e5|² / sqrt((|e5|² + 0.01 |e3|²) n)`. Accept iff `err < 1`; the next step is
//! `h * clamp(0.9 err^(-1/8), 0.2, 10)` (no growth right after a rejection).
//! Dense output on `[t, t + h]`, `x = (s - t)/h`: `y(s) = y + F_0 x + F_1 x(1-x) + ...`
//! evaluated by the nested Horner form of `SciPy`'s `Dop853DenseOutput`.

use super::dof::{Dof, by_state_shape};
use super::dop853_coefficients::{A, B, C, D, E3_CORRECTION, E5, INTERPOLATOR_POWER, N_STAGES};
use nalgebra::DVector;

/// Safety factor of the step-size controller.
const SAFETY: f64 = 0.9;
/// Smallest step reduction.
const MIN_FACTOR: f64 = 0.2;
/// Largest step growth.
const MAX_FACTOR: f64 = 10.0;
/// `-1/(error estimator order + 1)` with the estimator of order 7.
const ERROR_EXPONENT: f64 = -1.0 / 8.0;

/// RMS norm `sqrt(mean(v_i²))`.
pub fn rms(v: &DVector<f64>) -> f64 {
    if v.is_empty() {
        0.0
    } else {
        (v.norm_squared() / v.len() as f64).sqrt()
    }
}

/// The 3rd-order error weights `E3 = (B, 0) - corrections`, computed as `SciPy` does.
const E3: [f64; N_STAGES + 1] = {
    let mut e = [0.0; N_STAGES + 1];
    let mut i = 0;
    while i < N_STAGES {
        e[i] = B[i];
        i += 1;
    }
    let mut c = 0;
    while c < E3_CORRECTION.len() {
        let (k, v) = E3_CORRECTION[c];
        e[k] -= v;
        c += 1;
    }
    e
};

/// `out[i] = y[i] + h sum_j a_j K_j[i]` over the first `S` stages (stage `j` at
/// `k[j stride ..]`) for the first `live` components (the others, quadratures identically 0
/// when `live` excludes them, see [`Workspace::set_quadratures`], are set to 0 once per step:
/// [`Workspace::clear_dead`]). For each component the sum is accumulated in stage order
/// from `+0` with zero weights skipped, then `y + h sum`: the same bits as the full sum
/// (`numpy`'s dot product) for finite stages, since a zero weight adds `+-0` and a sum started
/// at `+0` is never `-0` (in round-to-nearest `x + (-x) = +0`), so adding `+-0` leaves it
/// unchanged. The loops run over the stages, then over the components (contiguous, so the
/// products of several components are computed together); with constant weights the zero
/// terms are dropped at compile time.
#[allow(clippy::inline_always)]
#[inline(always)]
fn combine<const S: usize, D: Dof>(
    out: &mut [f64],
    y: &[f64],
    h: f64,
    a: &[f64; S],
    k: &[f64],
    stride: usize,
    live: D,
) {
    let live = live.get();
    let out = &mut out[..live];
    accumulate::<S>(out, a, k, stride, live);
    for (o, v) in out.iter_mut().zip(&y[..live]) {
        *o = *v + *o * h;
    }
}

/// The most components whose sums [`accumulate`] keeps in a local array: the state of four
/// joints with its quadratures.
const LOCAL: usize = 12;

/// `out[i] = sum_j w_j K_j[i]` over the first `S` stages (stage `j` at `k[j stride ..]`),
/// accumulated in stage order from `+0`, zero weights skipped (the bits of [`combine`]'s sum).
#[allow(clippy::inline_always)]
#[inline(always)]
fn accumulate<const S: usize>(
    out: &mut [f64],
    w: &[f64; S],
    k: &[f64],
    stride: usize,
    live: usize,
) {
    const { assert!(S <= 16, "DOP853 has 16 stages") };
    // Unrolled over the stages, so that the weights (constants) and their zero tests are
    // folded at compile time; the sums of up to [`LOCAL`] components in a local array (kept
    // in registers), the others in `out`.
    macro_rules! terms {
        ($acc:ident; $($j:literal)*) => {$(
            if let Some(&wj) = w.get($j)
                && wj != 0.0
            {
                let kj = &k[$j * stride..$j * stride + live];
                for (o, v) in $acc.iter_mut().zip(kj) {
                    *o += wj * *v;
                }
            }
        )*};
    }
    if live <= LOCAL {
        let mut sum = [0.0f64; LOCAL];
        let acc = &mut sum[..live];
        terms!(acc; 0 1 2 3 4 5 6 7 8 9 10 11 12 13 14 15);
        out[..live].copy_from_slice(acc);
    } else {
        let acc = &mut out[..live];
        acc.fill(0.0);
        terms!(acc; 0 1 2 3 4 5 6 7 8 9 10 11 12 13 14 15);
    }
}

/// The weights `A_s0 ..= A_s(S-1)` of stage `s = S`.
fn weights<const S: usize>() -> &'static [f64; S] {
    A[S].first_chunk::<S>()
        .expect("a stage has at most 16 weights")
}

/// The storage of a run's DOP853 steps, allocated once for `n` states and reused by every
/// attempt and dense output: the 16 stages `K_0 ..= K_15` (`K_12 = f(t + h, y_new)`, FSAL;
/// `K_13 ..= K_15` the extra stages of the dense output) in one buffer, stage `j` at
/// `k[j n .. (j + 1) n]`, the trial state of a stage, the solution `y_new`, the error vectors
/// and the dense output.
#[derive(Debug, Clone)]
pub struct Workspace {
    k: Vec<f64>,
    /// Components of a state (the stride of `k`).
    n: usize,
    ys: DVector<f64>,
    y_new: DVector<f64>,
    e5: DVector<f64>,
    e3: DVector<f64>,
    scale: DVector<f64>,
    dense: Dense,
    /// Components `quadrature..` are quadratures `z' = q(t, y)` (see
    /// [`Workspace::set_quadratures`]).
    quadrature: usize,
    /// The `n` of the error norm (the components that count, see
    /// [`Workspace::set_quadratures`]).
    norm_dim: usize,
    /// The relative tolerance of the quadratures (at least `rtol`).
    quadrature_rtol: f64,
}

/// A right-hand side `f(t, y, out)` of the integrated states (slices of the state's length).
pub trait Field<E>: FnMut(f64, &[f64], &mut [f64]) -> Result<(), E> {}

impl<E, F: FnMut(f64, &[f64], &mut [f64]) -> Result<(), E>> Field<E> for F {}

impl Workspace {
    /// Storage for states of `n` components.
    pub fn new(n: usize) -> Self {
        Self::sized(n, C.len(), INTERPOLATOR_POWER)
    }

    /// `stages` stage vectors and `terms` dense-output coefficients of `n` components.
    fn sized(n: usize, stages: usize, terms: usize) -> Self {
        let z = || DVector::zeros(n);
        Self {
            k: vec![0.0; stages * n],
            n,
            ys: z(),
            y_new: z(),
            e5: z(),
            e3: z(),
            scale: z(),
            dense: Dense {
                t_old: 0.0,
                h: 0.0,
                y_old: z(),
                coeffs: vec![0.0; terms * n],
                live: n,
            },
            quadrature: n,
            norm_dim: n,
            quadrature_rtol: 0.0,
        }
    }

    /// Declares the components `from..` quadratures (their field does not depend on the state
    /// and they start every step at 0) of which `active` are not identically 0 (with
    /// `active = 0` they are all 0 and are not integrated: the steps and the dense output hold
    /// them at 0): their error
    /// scale is `atol + max(rtol, rtol_q) max(|h|, |z|, |z_new|)` (the integrand resolved to
    /// `max(rtol, rtol_q)` absolutely), and the error norm's `n` is `from + active` (so that a
    /// quadrature of 0 leaves the norm of the state unchanged; with `active = 0` the
    /// quadratures are not error-controlled). Defaults: none.
    pub fn set_quadratures(&mut self, from: usize, active: usize, rtol_q: f64) {
        self.quadrature = from;
        self.norm_dim = from + active;
        self.quadrature_rtol = rtol_q;
    }

    /// The components from `live` on of the trial state and the solution set to 0 (the
    /// quadratures when they are not integrated).
    fn clear_dead(&mut self, live: usize) {
        self.ys.as_mut_slice()[live..].fill(0.0);
        self.y_new.as_mut_slice()[live..].fill(0.0);
    }

    /// Stage `K_j`.
    fn stage(&self, j: usize) -> &[f64] {
        &self.k[j * self.n..(j + 1) * self.n]
    }

    /// The field at the start of the last step (`K_0`).
    pub fn f_old(&self) -> &[f64] {
        self.stage(0)
    }

    /// One DOP853 step of size `h` from `(t, y)` with `f0 = f(t, y)` and tolerances
    /// `tol = (rtol, atol)`; returns the error norm (accept iff `< 1`). The solution is
    /// [`Workspace::y_new`], the field there [`Workspace::f_new`].
    ///
    /// # Errors
    /// Whatever the right-hand side returns.
    pub fn step<E>(
        &mut self,
        f: &mut impl Field<E>,
        t: f64,
        y: &DVector<f64>,
        f0: &[f64],
        h: f64,
        tol: (f64, f64),
    ) -> Result<f64, E> {
        let live = self.live(y.len());
        by_state_shape!(self.n, live, |st, d| self.step_with(
            st,
            d,
            f,
            t,
            y.as_slice(),
            f0,
            h,
            tol
        ))
    }

    /// [`Workspace::step`] with the loops over the `live` components and the stages (`stride`
    /// apart) bounded by `live` and `stride` (the
    /// same operations for every [`Dof`]).
    #[inline]
    #[allow(clippy::too_many_arguments)]
    fn step_with<E, S: Dof, D: Dof>(
        &mut self,
        stride: S,
        live: D,
        f: &mut impl Field<E>,
        t: f64,
        y: &[f64],
        f0: &[f64],
        h: f64,
        tol: (f64, f64),
    ) -> Result<f64, E> {
        let (rtol, atol) = tol;
        let stride = stride.get();
        self.clear_dead(live.get());
        self.k[..stride].copy_from_slice(f0);
        // The stages `K_s = f(t + c_s h, y + h sum_j A_sj K_j)`, `s = 1 ..= 11`.
        macro_rules! stage {
            ($($s:literal)*) => {$(
                let (done, next) = self.k.split_at_mut($s * stride);
                combine::<$s, _>(self.ys.as_mut_slice(), y, h, weights::<$s>(), done, stride, live);
                f(t + C[$s] * h, self.ys.as_slice(), &mut next[..stride])?;
            )*};
        }
        stage!(1 2 3 4 5 6 7 8 9 10 11);
        let (done, next) = self.k.split_at_mut(N_STAGES * stride);
        combine::<N_STAGES, _>(self.y_new.as_mut_slice(), y, h, &B, done, stride, live);
        f(t + h, self.y_new.as_slice(), &mut next[..stride])?;
        // The error norm counts the first `live` components.
        let n = live.get();
        let (ys, yn) = (&y[..n], &self.y_new.as_slice()[..n]);
        let scale = &mut self.scale.as_mut_slice()[..n];
        let rtol_q = self.quadrature_rtol.max(rtol);
        for (i, sc) in scale.iter_mut().enumerate() {
            let size = ys[i].abs().max(yn[i].abs());
            *sc = if i >= self.quadrature {
                atol + rtol_q * size.max(h.abs())
            } else {
                atol + rtol * size
            };
        }
        // `e5 = sum_s E5_s K_s`, `e3 = sum_s E3_s K_s` (in stage order, zero weights skipped:
        // [`accumulate`]), divided by the scale.
        let (e5, e3) = (
            &mut self.e5.as_mut_slice()[..n],
            &mut self.e3.as_mut_slice()[..n],
        );
        accumulate::<{ N_STAGES + 1 }>(e5, &E5, &self.k, stride, n);
        accumulate::<{ N_STAGES + 1 }>(e3, &E3, &self.k, stride, n);
        for ((a, b), sc) in e5.iter_mut().zip(e3.iter_mut()).zip(scale.iter()) {
            *a /= *sc;
            *b /= *sc;
        }
        let (n5, n3) = (
            self.e5.rows(0, n).norm_squared(),
            self.e3.rows(0, n).norm_squared(),
        );
        Ok(if n5 == 0.0 && n3 == 0.0 {
            0.0
        } else {
            h.abs() * n5 / ((n5 + 0.01 * n3) * self.norm_dim.min(y.len()).max(1) as f64).sqrt()
        })
    }

    /// The components integrated of a state of `n`: all, or only those before the quadratures
    /// when these are identically 0 ([`Workspace::set_quadratures`] with `active = 0`).
    fn live(&self, n: usize) -> usize {
        if self.norm_dim > self.quadrature {
            n
        } else {
            self.quadrature.min(n)
        }
    }

    /// The 8th-order solution of the last step.
    pub fn y_new(&self) -> &DVector<f64> {
        &self.y_new
    }

    /// The field at the end of the last step (`K_12`, FSAL).
    pub fn f_new(&self) -> &[f64] {
        self.stage(N_STAGES)
    }

    /// The dense output of the last step (valid after [`Workspace::dense`]).
    pub fn interpolant(&self) -> &Dense {
        &self.dense
    }

    /// Builds the dense output of the last step, taken from `(t_old, y_old)` with size `h`
    /// (three more right-hand-side calls, `K_13 ..= K_15`): with `dy = y_new - y_old`,
    /// `F_0 = dy`, `F_1 = h K_0 - dy`, `F_2 = 2 dy - h (K_12 + K_0)`,
    /// `F_(3+r) = h sum_j D_rj K_j`.
    ///
    /// # Errors
    /// Whatever the right-hand side returns.
    pub fn dense<E>(
        &mut self,
        f: &mut impl Field<E>,
        t_old: f64,
        y_old: &DVector<f64>,
        h: f64,
    ) -> Result<(), E> {
        let live = self.live(y_old.len());
        by_state_shape!(self.n, live, |st, d| self
            .dense_with(st, d, f, t_old, y_old, h))
    }

    /// [`Workspace::dense`] with the loops bounded by `stride` and `live` (as [`Workspace::step`]).
    #[inline]
    fn dense_with<E, S: Dof, D: Dof>(
        &mut self,
        stride: S,
        live: D,
        f: &mut impl Field<E>,
        t_old: f64,
        y_old: &DVector<f64>,
        h: f64,
    ) -> Result<(), E> {
        let stride = stride.get();
        // The extra stages `s = 13 ..= 15`.
        macro_rules! stage {
            ($($s:literal)*) => {$(
                let (done, next) = self.k.split_at_mut($s * stride);
                combine::<$s, _>(self.ys.as_mut_slice(), y_old.as_slice(), h, weights::<$s>(), done, stride, live);
                f(t_old + C[$s] * h, self.ys.as_slice(), &mut next[..stride])?;
            )*};
        }
        stage!(13 14 15);
        let d = &mut self.dense;
        d.t_old = t_old;
        d.h = h;
        d.y_old.copy_from(y_old);
        let n = live.get();
        d.live = n;
        let k = &self.k;
        let (f_old, f_new) = (&k[..n], &k[N_STAGES * stride..N_STAGES * stride + n]);
        let (yn, yo) = (&self.y_new.as_slice()[..n], &y_old.as_slice()[..n]);
        let (coeffs, rest) = d.coeffs.split_at_mut(TERMS * n);
        rest.fill(0.0);
        for (i, c) in coeffs.chunks_exact_mut(TERMS).enumerate() {
            let dy = yn[i] - yo[i];
            c[0] = dy;
            c[1] = f_old[i] * h - dy;
            c[2] = dy * 2.0 - (f_new[i] + f_old[i]) * h;
        }
        // `F_(3+r) = h sum_j D_rj K_j` (in stage order, zero weights skipped: [`accumulate`]),
        // each row through the storage of `e5`.
        let sum = &mut self.e5.as_mut_slice()[..n];
        for (r, dr) in D.iter().enumerate() {
            accumulate::<{ C.len() }>(sum, dr, k, stride, n);
            for (c, v) in coeffs.chunks_exact_mut(TERMS).zip(sum.iter()) {
                c[3 + r] = *v * h;
            }
        }
        Ok(())
    }
}

/// The step-size factor after an attempt with this error norm.
pub fn factor(error: f64, rejected_before: bool) -> f64 {
    if error < 1.0 {
        let f = if error == 0.0 {
            MAX_FACTOR
        } else {
            MAX_FACTOR.min(SAFETY * error.powf(ERROR_EXPONENT))
        };
        if rejected_before { f.min(1.0) } else { f }
    } else {
        MIN_FACTOR.max(SAFETY * error.powf(ERROR_EXPONENT))
    }
}

/// `SciPy`'s `select_initial_step` for an order-7 error estimator.
///
/// # Errors
/// Whatever the right-hand side returns.
/// Only the first `dim` components count (the others are quadratures, see
/// [`Workspace::set_quadratures`]).
pub fn initial_step<E>(
    f: &mut impl Field<E>,
    t: f64,
    y: &DVector<f64>,
    f0: &DVector<f64>,
    span: f64,
    tol: (f64, f64),
    dim: usize,
) -> Result<f64, E> {
    let (rtol, atol) = tol;
    let dim = dim.min(y.len());
    if dim == 0 || span <= 0.0 {
        return Ok(span.max(0.0));
    }
    let head = |v: &DVector<f64>| v.rows(0, dim).into_owned();
    let scale = head(y).map(|v| atol + v.abs() * rtol);
    let d0 = rms(&head(y).component_div(&scale));
    let d1 = rms(&head(f0).component_div(&scale));
    let h0 = if d0 < 1e-5 || d1 < 1e-5 {
        1e-6
    } else {
        0.01 * d0 / d1
    }
    .min(span);
    let y1 = y + f0 * h0;
    let mut f1 = DVector::zeros(y.len());
    f(t + h0, y1.as_slice(), f1.as_mut_slice())?;
    let d2 = rms(&head(&(f1 - f0)).component_div(&scale)) / h0;
    let h1 = if d1 <= 1e-15 && d2 <= 1e-15 {
        (h0 * 1e-3).max(1e-6)
    } else {
        (0.01 / d1.max(d2)).powf(1.0 / 8.0)
    };
    Ok((100.0 * h0).min(h1).min(span))
}

/// The 7th-order continuous extension of one accepted step on `[t_old, t_old + h]`: with
/// `x = (s - t_old)/h`,
/// `y(s) = y_old + x (F_0 + (1-x) (F_1 + x (F_2 + (1-x) (F_3 + x (F_4 + (1-x) (F_5 + x F_6))))))`,
/// a polynomial of degree 7 in `x` (`SciPy`'s `Dop853DenseOutput`, same operations).
#[derive(Debug, Clone)]
pub struct Dense {
    t_old: f64,
    h: f64,
    y_old: DVector<f64>,
    /// `F_0 ..= F_6` of component `i` at `coeffs[7 i .. 7 i + 7]`.
    coeffs: Vec<f64>,
    /// The components integrated (the others, quadratures not integrated on the step, have
    /// zero coefficients: they stay at their start value).
    live: usize,
}

/// Number of coefficients `F_r` of the dense output per component.
const TERMS: usize = INTERPOLATOR_POWER;

/// The factors of the degree elevations of [`Dense::bernstein`]: `ELEVATION[m][k] = k/(m+1)`
/// (so `(m+1-k)/(m+1)` is `ELEVATION[m][m+1-k]`), the same quotients as computed at run time.
const ELEVATION: [[f64; TERMS + 1]; TERMS] = {
    let mut w = [[0.0; TERMS + 1]; TERMS];
    let mut m = 0;
    while m < TERMS {
        let mut k = 0;
        while k <= m + 1 {
            w[m][k] = k as f64 / (m + 1) as f64;
            k += 1;
        }
        m += 1;
    }
    w
};

impl Dense {
    /// The interpolated state at `t` (exact at both ends up to rounding).
    pub fn eval(&self, t: f64) -> DVector<f64> {
        let mut y = DVector::zeros(self.y_old.len());
        self.eval_into(t, &mut y);
        y
    }

    /// [`Dense::eval`] into `y` (same operations, component by component).
    pub fn eval_into(&self, t: f64, y: &mut DVector<f64>) {
        let n = self.y_old.len();
        let x = (t - self.t_old) / self.h;
        let (live, dead) = y.as_mut_slice()[..n].split_at_mut(self.live.min(n));
        for (i, v) in live.iter_mut().enumerate() {
            *v = self.component_at(i, x);
        }
        // What the nested form gives with zero coefficients (`0 + y_old`).
        for (v, y0) in dead
            .iter_mut()
            .zip(&self.y_old.as_slice()[self.live.min(n)..])
        {
            *v = 0.0 + *y0;
        }
    }

    /// `F_0 ..= F_6` of component `i`, as an array (the loops over them are unrolled).
    #[inline]
    fn terms(&self, i: usize) -> &[f64; TERMS] {
        self.coeffs[TERMS * i..TERMS * (i + 1)]
            .first_chunk::<TERMS>()
            .expect("TERMS coefficients per component")
    }

    /// Component `i` of the interpolated state at `t`, without building the state.
    pub fn component(&self, i: usize, t: f64) -> f64 {
        self.component_at(i, (t - self.t_old) / self.h)
    }

    /// [`Dense::component`] at `x = (t - t_old)/h`.
    #[inline]
    fn component_at(&self, i: usize, x: f64) -> f64 {
        let c = self.terms(i);
        // The nested form from `F_6` inward (`0 + F_6` first, as the sum it is).
        let mut y = 0.0;
        for (j, cj) in c.iter().rev().enumerate() {
            y += *cj;
            if j % 2 == 0 {
                y *= x;
            } else {
                y *= 1.0 - x;
            }
        }
        y + self.y_old[i]
    }

    /// [`Dense::component`] (the same value, by the same operations) and its slope
    /// `d y_i/dt` at `t`, carried through the nested form (`(x p)' = p + x p'`,
    /// `((1 - x) p)' = -p + (1 - x) p'` in `x = (t - t_old)/h`, then `/h`).
    pub fn component_slope(&self, i: usize, t: f64) -> (f64, f64) {
        let x = (t - self.t_old) / self.h;
        let c = self.terms(i);
        let (mut y, mut dy) = (0.0, 0.0);
        for (j, cj) in c.iter().rev().enumerate() {
            y += *cj;
            if j % 2 == 0 {
                dy = dy * x + y;
                y *= x;
            } else {
                dy = dy * (1.0 - x) - y;
                y *= 1.0 - x;
            }
        }
        (y + self.y_old[i], dy / self.h)
    }

    /// Component `i` at the start of the step, `y_old_i`.
    pub fn start(&self, i: usize) -> f64 {
        self.y_old[i]
    }

    /// A bound on `|y_i(s) - y_old_i|` on the step: `sum_r |F_r|` (in the nested form every
    /// factor `x`, `1 - x` lies in `[0, 1]`); it bounds the Bernstein coefficients of
    /// `y_i - y_old_i` too ([`Dense::bernstein`]: each degree elevation is a combination with
    /// weights in `[0, 1]` summing to at most 1).
    pub fn spread(&self, i: usize) -> f64 {
        self.terms(i).iter().map(|v| v.abs()).sum()
    }

    /// The Bernstein coefficients `b_0 ..= b_7` of component `i` on `x in [0, 1]`:
    /// `y_i(x) = sum_k b_k C(7, k) x^k (1-x)^(7-k)`, built by the nested form of
    /// [`Dense::eval`] with the degree elevations `x p -> (k/(m+1)) p_(k-1)` and
    /// `(1-x) p -> ((m+1-k)/(m+1)) p_k` of a polynomial `p` of degree `m` (a constant is the
    /// same value in every coefficient).
    pub fn bernstein(&self, i: usize) -> [f64; INTERPOLATOR_POWER + 1] {
        let mut b = [0.0; INTERPOLATOR_POWER + 1];
        let c = self.terms(i);
        // After `m` factors, `p` of degree `m` in `b[..=m]` (unrolled over `m`, so that every
        // loop has constant bounds and the factors are constants).
        macro_rules! elevate {
            ($($m:literal)*) => {$(
                for v in &mut b[..=$m] {
                    *v += c[TERMS - 1 - $m];
                }
                let w = &ELEVATION[$m];
                if $m % 2 == 0 {
                    for k in (1..=$m + 1).rev() {
                        b[k] = b[k - 1] * w[k];
                    }
                    b[0] = 0.0;
                } else {
                    b[$m + 1] = 0.0;
                    for (k, v) in b[..=$m].iter_mut().enumerate() {
                        *v *= w[$m + 1 - k];
                    }
                }
            )*};
        }
        const { assert!(TERMS == 7, "the dense output has degree 7") };
        elevate!(0 1 2 3 4 5 6);
        for v in &mut b {
            *v += self.y_old[i];
        }
        b
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::convert::Infallible;

    /// `sum_k b_k C(7, k) x^k (1-x)^(7-k)` summed directly.
    fn bernstein_value(b: &[f64; 8], x: f64) -> f64 {
        let binom = [1.0, 7.0, 21.0, 35.0, 35.0, 21.0, 7.0, 1.0];
        b.iter()
            .zip(binom)
            .zip(0i32..)
            .map(|((bk, c), k)| bk * c * x.powi(k) * (1.0 - x).powi(7 - k))
            .sum()
    }

    /// Harmonic oscillator `y'' = -y`: the solution and the dense output are checked against
    /// `(cos t, -sin t)` after one long step and at interior points.
    #[test]
    fn step_and_dense_output_are_high_order() {
        let mut f = |_t: f64, y: &[f64], out: &mut [f64]| -> Result<(), Infallible> {
            out.copy_from_slice(&[y[1], -y[0]]);
            Ok(())
        };
        let y0 = DVector::from_row_slice(&[1.0, 0.0]);
        let mut f0 = DVector::zeros(2);
        f(0.0, y0.as_slice(), f0.as_mut_slice()).unwrap();
        let mut ws = Workspace::new(2);
        for h in [0.4, 0.2] {
            let error = ws
                .step(&mut f, 0.0, &y0, f0.as_slice(), h, (1e-10, 1e-12))
                .unwrap();
            assert!(error.is_finite());
            let err = (ws.y_new()[0] - h.cos()).abs();
            // Order 8: the local error is ~ h^9 / 9!.
            assert!(err < 10.0 * h.powi(9) / 362_880.0, "h {h} err {err}");
            ws.dense(&mut f, 0.0, &y0, h).unwrap();
            let dense = ws.interpolant();
            for frac in [0.1, 0.37, 0.5, 0.9] {
                let s = frac * h;
                let y = dense.eval(s);
                assert!((y[0] - s.cos()).abs() < 1e-9 && (y[1] + s.sin()).abs() < 1e-9);
                // The Bernstein form is the same polynomial.
                for i in 0..2 {
                    let b = dense.bernstein(i);
                    let v = bernstein_value(&b, frac);
                    assert!((v - y[i]).abs() < 1e-14, "{v} vs {}", y[i]);
                }
            }
            assert!((dense.eval(h) - ws.y_new()).norm() < 1e-15);
        }
        assert_eq!(factor(0.0, false), 10.0);
        assert_eq!(factor(0.0, true), 1.0);
        assert!((factor(2.0_f64.powi(8), false) - 0.45).abs() < 1e-12);
    }
}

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
fn e3() -> [f64; N_STAGES + 1] {
    let mut e = [0.0; N_STAGES + 1];
    e[..N_STAGES].copy_from_slice(&B);
    for (i, c) in E3_CORRECTION {
        e[i] -= c;
    }
    e
}

/// `y + h sum_j a_j K_j` over the first `a.len()` stages.
fn combine(y: &DVector<f64>, h: f64, a: &[f64], k: &[DVector<f64>]) -> DVector<f64> {
    let mut dy = DVector::zeros(y.len());
    for (aj, kj) in a.iter().zip(k) {
        if *aj != 0.0 {
            dy.axpy(*aj, kj, 1.0);
        }
    }
    y + dy * h
}

/// Outcome of one attempted step.
pub struct Attempt {
    /// The 8th-order solution at `t + h`.
    pub y_new: DVector<f64>,
    /// The error norm (accept iff `< 1`).
    pub error: f64,
    /// Stages `K_0 ..= K_12` (the last is `f(t + h, y_new)`).
    pub k: Vec<DVector<f64>>,
}

/// One DOP853 step of size `h` from `(t, y)` with `f0 = f(t, y)`.
///
/// # Errors
/// Whatever the right-hand side returns.
pub fn step<E>(
    f: &mut impl FnMut(f64, &DVector<f64>) -> Result<DVector<f64>, E>,
    t: f64,
    y: &DVector<f64>,
    f0: &DVector<f64>,
    h: f64,
    rtol: f64,
    atol: f64,
) -> Result<Attempt, E> {
    let mut k: Vec<DVector<f64>> = Vec::with_capacity(N_STAGES + 1);
    k.push(f0.clone());
    for s in 1..N_STAGES {
        let ys = combine(y, h, &A[s][..s], &k);
        k.push(f(t + C[s] * h, &ys)?);
    }
    let y_new = combine(y, h, &B, &k);
    k.push(f(t + h, &y_new)?);
    let n = y.len();
    let scale = DVector::from_fn(n, |i, _| atol + rtol * y[i].abs().max(y_new[i].abs()));
    let e3w = e3();
    let mut e5 = DVector::zeros(n);
    let mut e3v = DVector::zeros(n);
    for (s, ks) in k.iter().enumerate() {
        e5.axpy(E5[s], ks, 1.0);
        e3v.axpy(e3w[s], ks, 1.0);
    }
    let e5 = e5.component_div(&scale);
    let e3v = e3v.component_div(&scale);
    let (n5, n3) = (e5.norm_squared(), e3v.norm_squared());
    let error = if n5 == 0.0 && n3 == 0.0 {
        0.0
    } else {
        h.abs() * n5 / ((n5 + 0.01 * n3) * n as f64).sqrt()
    };
    Ok(Attempt { y_new, error, k })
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
pub fn initial_step<E>(
    f: &mut impl FnMut(f64, &DVector<f64>) -> Result<DVector<f64>, E>,
    t: f64,
    y: &DVector<f64>,
    f0: &DVector<f64>,
    span: f64,
    rtol: f64,
    atol: f64,
) -> Result<f64, E> {
    if y.is_empty() || span <= 0.0 {
        return Ok(span.max(0.0));
    }
    let scale = y.map(|v| atol + v.abs() * rtol);
    let d0 = rms(&y.component_div(&scale));
    let d1 = rms(&f0.component_div(&scale));
    let h0 = if d0 < 1e-5 || d1 < 1e-5 {
        1e-6
    } else {
        0.01 * d0 / d1
    }
    .min(span);
    let y1 = y + f0 * h0;
    let f1 = f(t + h0, &y1)?;
    let d2 = rms(&(f1 - f0).component_div(&scale)) / h0;
    let h1 = if d1 <= 1e-15 && d2 <= 1e-15 {
        (h0 * 1e-3).max(1e-6)
    } else {
        (0.01 / d1.max(d2)).powf(1.0 / 8.0)
    };
    Ok((100.0 * h0).min(h1).min(span))
}

/// The 7th-order continuous extension of one accepted step on `[t_old, t_old + h]`.
#[derive(Debug, Clone)]
pub struct Dense {
    t_old: f64,
    h: f64,
    y_old: DVector<f64>,
    coeffs: Vec<DVector<f64>>,
}

impl Dense {
    /// Builds the interpolant from an accepted attempt (three more right-hand-side calls).
    ///
    /// # Errors
    /// Whatever the right-hand side returns.
    pub fn new<E>(
        f: &mut impl FnMut(f64, &DVector<f64>) -> Result<DVector<f64>, E>,
        t_old: f64,
        y_old: &DVector<f64>,
        h: f64,
        attempt: &Attempt,
    ) -> Result<Self, E> {
        let mut k = attempt.k.clone();
        for s in (N_STAGES + 1)..C.len() {
            let ys = combine(y_old, h, &A[s][..s], &k);
            k.push(f(t_old + C[s] * h, &ys)?);
        }
        let dy = &attempt.y_new - y_old;
        let f_old = &k[0];
        let f_new = &k[N_STAGES];
        let mut coeffs = Vec::with_capacity(INTERPOLATOR_POWER);
        coeffs.push(dy.clone());
        coeffs.push(f_old * h - &dy);
        coeffs.push(&dy * 2.0 - (f_new + f_old) * h);
        for row in &D {
            let mut c = DVector::zeros(y_old.len());
            for (dj, kj) in row.iter().zip(&k) {
                c.axpy(*dj, kj, 1.0);
            }
            coeffs.push(c * h);
        }
        Ok(Self {
            t_old,
            h,
            y_old: y_old.clone(),
            coeffs,
        })
    }

    /// The interpolated state at `t` (exact at both ends up to rounding).
    pub fn eval(&self, t: f64) -> DVector<f64> {
        let x = (t - self.t_old) / self.h;
        let mut y = DVector::zeros(self.y_old.len());
        for (i, c) in self.coeffs.iter().rev().enumerate() {
            y += c;
            if i % 2 == 0 {
                y *= x;
            } else {
                y *= 1.0 - x;
            }
        }
        y + &self.y_old
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::convert::Infallible;

    /// Harmonic oscillator `y'' = -y`: the solution and the dense output are checked against
    /// `(cos t, -sin t)` after one long step and at interior points.
    #[test]
    fn step_and_dense_output_are_high_order() {
        let mut f = |_t: f64, y: &DVector<f64>| -> Result<DVector<f64>, Infallible> {
            Ok(DVector::from_row_slice(&[y[1], -y[0]]))
        };
        let y0 = DVector::from_row_slice(&[1.0, 0.0]);
        let f0 = f(0.0, &y0).unwrap();
        for h in [0.4, 0.2] {
            let at = step(&mut f, 0.0, &y0, &f0, h, 1e-10, 1e-12).unwrap();
            let err = (at.y_new[0] - h.cos()).abs();
            // Order 8: the local error is ~ h^9 / 9!.
            assert!(err < 10.0 * h.powi(9) / 362_880.0, "h {h} err {err}");
            let dense = Dense::new(&mut f, 0.0, &y0, h, &at).unwrap();
            for frac in [0.1, 0.37, 0.5, 0.9] {
                let s = frac * h;
                let y = dense.eval(s);
                assert!((y[0] - s.cos()).abs() < 1e-9 && (y[1] + s.sin()).abs() < 1e-9);
            }
            assert!((dense.eval(h) - &at.y_new).norm() < 1e-15);
        }
        assert_eq!(factor(0.0, false), 10.0);
        assert_eq!(factor(0.0, true), 1.0);
        assert!((factor(2.0_f64.powi(8), false) - 0.45).abs() < 1e-12);
    }
}

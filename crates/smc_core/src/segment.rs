//! Closed-form motion between events (SPEC §3).
//!
//! With `u = -alpha*s` held, `c = (d - alpha*s)/b` and the dimensionless time `w = b*tau`:
//!
//! ```text
//! x2(w)   = c + (x2k - c) e^{-w}          = x2k + (c - x2k) h1(w)
//! b x1(w) = b x1k + c w + (x2k - c) h1(w) = b x1k + w (x2k q1(w) + c q2(w))
//! h1(w) = 1 - e^{-w} = -expm1(-w),  q1(w) = h1(w)/w,  q2(w) = 1 - q1(w) = (w - 1 + e^{-w})/w
//! ```
//!
//! `q1` and `q2` are evaluated without cancellation (`expm1`, and a Taylor series of `q2` for
//! small `w`), so `x1` keeps full relative accuracy even for the tiny oscillations near the
//! origin where `c w` and `x2k h1` almost cancel.

use nalgebra::Vector2;

/// `h1(w) = 1 - e^{-w}`, computed as `-expm1(-w)`.
#[inline]
pub fn h1(w: f64) -> f64 {
    -(-w).exp_m1()
}

/// `q1(w) = (1 - e^{-w})/w`, with `q1(0) = 1`.
#[inline]
pub fn q1(w: f64) -> f64 {
    if w == 0.0 { 1.0 } else { h1(w) / w }
}

/// Below this `w`, `q2` is summed as a series (`1 - q1` would lose up to `log10(2/w)` digits).
const Q2_SERIES_BELOW: f64 = 0.5;

/// `q2(w) = (w - 1 + e^{-w})/w = w/2 - w²/6 + w³/24 - ... = sum_{n>=2} (-1)^n w^{n-1}/n!`.
#[inline]
pub fn q2(w: f64) -> f64 {
    if w < Q2_SERIES_BELOW {
        series_q2(w)
    } else {
        1.0 - q1(w)
    }
}

/// `1/n` for `n = 3..=18`, the Horner factors of [`series_q2`].
const INV_N: [f64; 16] = [
    1.0 / 3.0,
    1.0 / 4.0,
    1.0 / 5.0,
    1.0 / 6.0,
    1.0 / 7.0,
    1.0 / 8.0,
    1.0 / 9.0,
    1.0 / 10.0,
    1.0 / 11.0,
    1.0 / 12.0,
    1.0 / 13.0,
    1.0 / 14.0,
    1.0 / 15.0,
    1.0 / 16.0,
    1.0 / 17.0,
    1.0 / 18.0,
];

/// Horner form of `sum_{n>=2} (-1)^n w^{n-1}/n!` = `w/2 (1 - w/3 (1 - w/4 (1 - ...)))`,
/// truncated after `n = N` with the first omitted term `w^N/(N+1)!` below `1e-17` relative:
/// `N = 17` for `w < 0.5`, 12 for `w < 0.1`, 8 for `w < 0.01`.
#[inline]
fn series_q2(w: f64) -> f64 {
    let terms = if w < 0.01 {
        7
    } else if w < 0.1 {
        11
    } else {
        16
    };
    let mut acc = 1.0;
    for inv in INV_N[..terms].iter().rev() {
        acc = 1.0 - w * inv * acc;
    }
    0.5 * w * acc
}

/// A free segment: `u = -alpha*s` held from the state `x0 = (x1k, x2k)`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Free {
    /// State at the start of the segment (error coordinates).
    pub x0: Vector2<f64>,
    /// Terminal velocity `c = (d - alpha*s)/b`.
    pub c: f64,
    /// Viscous coefficient `b` (1/s), to convert between `w` and `tau`.
    pub b: f64,
}

impl Free {
    /// Velocity at dimensionless time `w`.
    #[inline]
    pub fn x2(&self, w: f64) -> f64 {
        self.x0[1] + (self.c - self.x0[1]) * h1(w)
    }

    /// `(b x1(w) - b x1k)/w = x2k q1(w) + c q2(w)`: the mean velocity over `[0, w]`.
    #[inline]
    pub fn mean_velocity(&self, w: f64) -> f64 {
        self.velocities(w).1
    }

    /// `(x2(w), mean_velocity(w))` from a single exponential.
    #[inline]
    pub fn velocities(&self, w: f64) -> (f64, f64) {
        let h = h1(w);
        let x2 = self.x0[1] + (self.c - self.x0[1]) * h;
        let q1 = if w == 0.0 { 1.0 } else { h / w };
        let q2 = if w < Q2_SERIES_BELOW {
            series_q2(w)
        } else {
            1.0 - q1
        };
        (x2, self.x0[1] * q1 + self.c * q2)
    }

    /// Position at dimensionless time `w`.
    #[inline]
    pub fn x1(&self, w: f64) -> f64 {
        self.x0[0] + w * self.mean_velocity(w) / self.b
    }

    /// State at dimensionless time `w`.
    #[inline]
    pub fn state(&self, w: f64) -> Vector2<f64> {
        Vector2::new(self.x1(w), self.x2(w))
    }

    /// Dimensionless time at which the velocity equals `v`, `w = ln((x2k - c)/(v - c))`,
    /// computed as `ln_1p((x2k - v)/(v - c))`. Finite and `>= 0` exactly when `v` lies between
    /// `x2k` and `c` (SPEC §3: the ratio must exceed 1).
    #[inline]
    pub fn time_to_velocity(&self, v: f64) -> f64 {
        ((self.x0[1] - v) / (v - self.c)).ln_1p()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn q2_series_matches_direct_form_where_both_are_accurate() {
        for &w in &[0.3_f64, 0.45, 0.4999] {
            let direct = (w - 1.0 + (-w).exp()) / w;
            assert!((q2(w) - direct).abs() < 1e-15, "w = {w}");
        }
        // At the switch points of the truncation the series agrees with the longer one.
        for &w in &[0.009_999_f64, 0.099_99] {
            let direct = (w - 1.0 + (-w).exp()) / w;
            let long = 0.5 * w * INV_N.iter().rev().fold(1.0, |acc, inv| 1.0 - w * inv * acc);
            assert!((q2(w) / long - 1.0).abs() < 2e-16, "w = {w}");
            assert!((q2(w) / direct - 1.0).abs() < 1e-12, "w = {w}");
        }
        // Far below, the series keeps relative accuracy: q2 ~ w/2 - w^2/6.
        let w = 1e-9;
        assert!((q2(w) / (w / 2.0 - w * w / 6.0) - 1.0).abs() < 1e-15);
        assert_eq!(q1(0.0), 1.0);
        assert_eq!(q2(0.0), 0.0);
    }

    #[test]
    fn closed_form_satisfies_the_ode() {
        // x1' = x2 and x2' = -b x2 + u + d, checked by central differences.
        let seg = Free {
            x0: Vector2::new(0.3, 1.2),
            c: -2.5,
            b: 1.7,
        };
        let tau = 0.4;
        let h = 1e-5;
        let x = |t: f64| seg.state(seg.b * t);
        let dx = (x(tau + h) - x(tau - h)) / (2.0 * h);
        let xm = x(tau);
        assert!((dx[0] - xm[1]).abs() < 1e-8);
        assert!((dx[1] - (-seg.b * (xm[1] - seg.c))).abs() < 1e-8);
        assert_eq!(seg.state(0.0), seg.x0);
    }
}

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
    q2_given(w, q1(w))
}

/// `q2(w)` when `q1(w)` is already known: the series below [`Q2_SERIES_BELOW`], `1 - q1` above.
#[inline]
fn q2_given(w: f64, q1: f64) -> f64 {
    if w < Q2_SERIES_BELOW {
        series_q2(w)
    } else {
        1.0 - q1
    }
}

/// `(-1)^k/(k+2)!` for `k = 0..16`: `q2(w) = w sum_k Q2[k] w^k`.
const Q2: [f64; 16] = [
    0.5,
    -0.166_666_666_666_666_66,
    0.041_666_666_666_666_664,
    -0.008_333_333_333_333_333,
    0.001_388_888_888_888_889,
    -0.000_198_412_698_412_698_4,
    2.480_158_730_158_73e-5,
    -2.755_731_922_398_589_3e-6,
    2.755_731_922_398_589e-7,
    -2.505_210_838_544_172e-8,
    2.087_675_698_786_81e-9,
    -1.605_904_383_682_161_3e-10,
    1.147_074_559_772_972_5e-11,
    -7.647_163_731_819_816e-13,
    4.779_477_332_387_385e-14,
    -2.811_457_254_345_520_6e-15,
];

/// `sum_{n>=2} (-1)^n w^{n-1}/n!` truncated after 16 terms (the first omitted one is below
/// `3e-21` relative for `w < 0.5`), by Estrin's scheme: four levels of multiply-adds instead
/// of a chain of sixteen, since this sits on the critical path of every event. (Plain `a*b + c`:
/// `mul_add` is a library call on targets without FMA.) Below `w = 0.01` eight terms suffice.
#[inline]
#[allow(clippy::suboptimal_flops)]
fn series_q2(w: f64) -> f64 {
    let w2 = w * w;
    let w4 = w2 * w2;
    let p = |k: usize| Q2[k] + Q2[k + 1] * w;
    let p0 = p(0) + p(2) * w2;
    let p1 = p(4) + p(6) * w2;
    let low = p0 + p1 * w4;
    if w < 0.01 {
        return w * low;
    }
    let p2 = p(8) + p(10) * w2;
    let p3 = p(12) + p(14) * w2;
    w * (low + (w4 * w4) * (p2 + p3 * w4))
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

    /// `(x2(w), mean_velocity(w), 1/w)` from a single exponential and a single division.
    #[inline]
    pub fn velocities(&self, w: f64) -> (f64, f64, f64) {
        let h = h1(w);
        let x2 = self.x0[1] + (self.c - self.x0[1]) * h;
        let inv_w = 1.0 / w;
        // For subnormal w, 1/w overflows but q1 = 1 - w/2 + ... rounds to 1.
        let q1 = if w < f64::MIN_POSITIVE {
            1.0
        } else {
            h * inv_w
        };
        (x2, self.x0[1] * q1 + self.c * q2_given(w, q1), inv_w)
    }

    /// `x1(w)` at the time `w = time_to_velocity(v)` the velocity reaches `v`, where
    /// `h1(w) = 1 - e^{-w} = (x2k - v)/(x2k - c)` is known in closed form: the same mean
    /// velocity `x2k q1 + c q2` as [`Free::x1`], without evaluating the exponential.
    #[inline]
    pub fn x1_at_velocity(&self, w: f64, v: f64) -> f64 {
        let x2k = self.x0[1];
        let h = (x2k - v) / (x2k - self.c);
        // For subnormal w, h/w may overflow but q1 = 1 - w/2 + ... rounds to 1.
        let q1 = if w < f64::MIN_POSITIVE { 1.0 } else { h / w };
        self.x0[0] + w * (x2k * q1 + self.c * q2_given(w, q1)) / self.b
    }

    /// `(x1(w), x2(w))` from a single exponential (for iterations that need both).
    #[inline]
    pub fn position_velocity(&self, w: f64) -> (f64, f64) {
        let (x2, mean, _) = self.velocities(w);
        (self.x0[0] + w * mean / self.b, x2)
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
        // Estrin's evaluation agrees with Horner's on the same terms.
        for &w in &[1e-6_f64, 0.009_999, 0.099_99, 0.25, 0.49] {
            let horner = w * Q2.iter().rev().fold(0.0, |acc, c| acc * w + c);
            assert!((q2(w) / horner - 1.0).abs() < 3e-16, "w = {w}");
        }
        // Far below, the series keeps relative accuracy: q2 ~ w/2 - w^2/6.
        let w = 1e-9;
        assert!((q2(w) / (w / 2.0 - w * w / 6.0) - 1.0).abs() < 1e-15);
        assert_eq!(q1(0.0), 1.0);
        assert_eq!(q2(0.0), 0.0);
    }

    #[test]
    fn subnormal_times_stay_finite() {
        let seg = Free {
            x0: Vector2::new(0.0, 2.2e-309),
            c: -2.0,
            b: 1.0,
        };
        for w in [5e-324, 1e-310, 2.2e-308] {
            let (x2, f, _) = seg.velocities(w);
            assert!(x2.is_finite() && f.is_finite(), "w = {w}");
            assert!(seg.state(w).iter().all(|v| v.is_finite()));
        }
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

//! The two real branches of the Lambert W function, in the logarithmic form the basin
//! boundaries need.
//!
//! A level set of `gamma+-` meets a horizontal line where `ln v - v = -1 - eps` (`v > 0`,
//! `eps >= 0`, see [`crate::basin_probability`]). Its two roots are
//! `v = -W_0(-e^{-1-eps})` (in `(0, 1]`) and `v = -W_{-1}(-e^{-1-eps})` (in `[1, inf)`): the
//! argument `-e^{-1-eps}` of W is `-1/e` (the branch point) when `eps = 0`. Forming that
//! argument would round `eps` away near the branch point (and under- or overflow for large
//! `eps`), so [`root`] takes `eps` itself and returns `delta = v - 1`, which is well conditioned
//! in `eps` everywhere: `d delta / d eps = (1 + delta)/delta` and `eps ~ delta²/2` near 0.
//!
//! Method: a start from the branch-point series `delta = s + s²/3 + s³/36 - s⁴/270` with
//! `s = -+sqrt(2 eps)` (for `eps <= 1` on the lower branch, `eps <= 2` on the upper), from
//! `ln v ~ -1 - eps` (lower branch, larger `eps`, solved in `t = ln v` so that `v` may be as
//! small as the smallest double) or from the asymptotic `v ~ 1 + eps + L + L/(1 + eps)`,
//! `L = ln(1 + eps)` (upper branch); then Halley steps on `delta - ln(1 + delta) - eps = 0`,
//! with `ln(1 + delta) - delta` evaluated without cancellation ([`ln1p_minus`]), until a step
//! is below 2^-50 of the root (at most [`MAX_STEPS`]).

/// Halley steps at most (2 or 3 are taken from every start).
pub const MAX_STEPS: usize = 8;

/// The branch of a root of `ln v - v = -1 - eps`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Branch {
    /// `v = -W_0(-e^{-1-eps})` in `(0, 1]`: `delta = v - 1` in `(-1, 0]`.
    Lower,
    /// `v = -W_{-1}(-e^{-1-eps})` in `[1, inf)`: `delta = v - 1 >= 0`.
    Upper,
}

/// `ln(1 + d) - d` for `d > -1`, to a few ulps also for small `|d|` (where it is `-d²/2 + ...`
/// and the plain difference cancels): for `|d| < 1/2`, with `r = d/(2 + d)`,
/// `ln(1 + d) = 2 atanh(r)` gives `ln(1 + d) - d = -r d + 2 (r³/3 + r⁵/5 + ...)`.
pub fn ln1p_minus(d: f64) -> f64 {
    if d.abs() >= 0.5 {
        return d.ln_1p() - d;
    }
    let r = d / (2.0 + d);
    let r2 = r * r;
    let mut term = r * r2;
    let mut sum = 0.0;
    let mut k = 3.0;
    // |r| <= 1/3: each term is at most 1/9 of the previous one.
    for _ in 0..20 {
        let t = term / k;
        sum += t;
        if t.abs() <= 1e-17 * sum.abs() {
            break;
        }
        term *= r2;
        k += 2.0;
    }
    -r * d + 2.0 * sum
}

/// `delta = v - 1` for the root `v` of `ln v - v = -1 - eps` on `branch` (module
/// documentation): `-W_0(-e^{-1-eps}) - 1` or `-W_{-1}(-e^{-1-eps}) - 1`.
///
/// `eps = 0` gives 0 (the double root at the branch point); an infinite `eps` gives `-1`
/// (lower) or infinity (upper); a negative or NaN `eps` (no real root) gives NaN.
pub fn root(eps: f64, branch: Branch) -> f64 {
    if eps.is_nan() || eps < 0.0 {
        return f64::NAN;
    }
    if eps == 0.0 {
        return 0.0;
    }
    if eps == f64::INFINITY {
        return match branch {
            Branch::Lower => -1.0,
            Branch::Upper => f64::INFINITY,
        };
    }
    match branch {
        Branch::Lower if eps > 1.0 => lower_far(eps),
        Branch::Lower => halley(eps, series(-(2.0 * eps).sqrt())),
        Branch::Upper if eps > 2.0 => {
            let l = eps.ln_1p();
            halley(eps, eps + l + l / (1.0 + eps))
        }
        Branch::Upper => halley(eps, series((2.0 * eps).sqrt())),
    }
}

/// The branch-point series of `delta` in `s = -+sqrt(2 eps)` (from `-ln(1+delta) + delta = s²/2`).
fn series(s: f64) -> f64 {
    s * (1.0 + s * (1.0 / 3.0 + s * (1.0 / 36.0 - s / 270.0)))
}

/// Halley's iteration on `f(delta) = -ln1p_minus(delta) - eps` (convex, minimum 0 at 0).
fn halley(eps: f64, start: f64) -> f64 {
    let mut d = start;
    for _ in 0..MAX_STEPS {
        let f = -ln1p_minus(d) - eps;
        let one = 1.0 + d;
        let f1 = d / one;
        let f2 = 1.0 / (one * one);
        if f1 == 0.0 {
            break;
        }
        let newton = f / f1;
        let step = newton / (1.0 - 0.5 * newton * f2 / f1);
        let next = d - step;
        // Stay on the branch: the sign of delta is the branch's, and delta > -1.
        let next = if next * d <= 0.0 || next <= -1.0 {
            0.5 * d
        } else {
            next
        };
        let done = (next - d).abs() <= f64::EPSILON / 4.0 * next.abs();
        d = next;
        if done {
            break;
        }
    }
    d
}

/// The lower root for `eps > 1` (`v < 0.16`), solved in `t = ln v`:
/// `g(t) = t - e^t + 1 + eps = 0`, increasing (`g' = 1 - e^t > 0` for `t < 0`), by Halley
/// steps from `t = -1 - eps + e^{-1-eps}`; `delta = e^t - 1`.
fn lower_far(eps: f64) -> f64 {
    let t0 = -1.0 - eps;
    let mut t = t0 + t0.exp();
    for _ in 0..MAX_STEPS {
        let et = t.exp();
        let g = t - et + 1.0 + eps;
        let g1 = 1.0 - et;
        let newton = g / g1;
        let step = newton / (1.0 + 0.5 * newton * et / g1);
        let next = (t - step).min(-f64::MIN_POSITIVE);
        let done = (next - t).abs() <= f64::EPSILON / 4.0 * next.abs();
        t = next;
        if done {
            break;
        }
    }
    t.exp_m1()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `eps` of a given `delta`, computed without cancellation.
    fn eps_of(delta: f64) -> f64 {
        -ln1p_minus(delta)
    }

    #[test]
    fn ln1p_minus_has_no_cancellation() {
        // Against the Taylor series sum_{n >= 2} (-1)^(n+1) d^n/n, summed smallest first.
        for &d in &[1e-300_f64, -1e-200, 1e-9, -3e-5, 0.01, -0.2, 0.3, -0.49] {
            let exact: f64 = (2..400).rev().map(|n| -(-d).powi(n) / f64::from(n)).sum();
            let got = ln1p_minus(d);
            assert!(
                (got - exact).abs() <= 4.0 * f64::EPSILON * exact.abs(),
                "{d}: {got} vs {exact}"
            );
        }
        assert_eq!(ln1p_minus(0.0), 0.0);
        assert!((ln1p_minus(0.5) - (1.5f64.ln() - 0.5)).abs() < 1e-16);
    }

    #[test]
    fn roots_invert_their_equation_on_both_branches() {
        // From delta to eps (well conditioned) and back, over 600 orders of magnitude.
        let mut deltas = vec![];
        for k in -300..=300 {
            let m = 10f64.powf(f64::from(k) / 10.0);
            deltas.push(m);
            if m < 1.0 {
                deltas.push(-m);
                deltas.push(-(1.0 - m)); // v = m: tiny v on the lower branch
            }
        }
        for &delta in &deltas {
            let eps = eps_of(delta);
            if !(eps > 0.0 && eps.is_finite()) {
                continue;
            }
            let branch = if delta < 0.0 {
                Branch::Lower
            } else {
                Branch::Upper
            };
            let got = root(eps, branch);
            // d delta / d eps = (1 + delta)/delta: the relative condition number of delta is
            // eps (1 + delta)/delta², at most about 1/2 near the branch point.
            let cond = (eps * (1.0 + delta) / (delta * delta)).max(1.0);
            let tol =
                8.0 * f64::EPSILON * cond * delta.abs() + 4.0 * f64::EPSILON * (1.0 + delta).abs();
            assert!(
                (got - delta).abs() <= tol,
                "delta = {delta:e}: got {got:e} (eps = {eps:e}, {branch:?})"
            );
        }
    }

    #[test]
    fn roots_match_lambert_w_at_40_digits() {
        // delta = -W_k(-exp(-1 - eps)) - 1 by mpmath.lambertw at 40 digits, k = 0 then
        // k = -1, including eps close to the branch point -1/e.
        let cases: [(f64, f64, f64); 6] = [
            (
                1e-14,
                -1.414_213_495_706_429_2e-7,
                1.414_213_629_039_762_5e-7,
            ),
            (
                1e-6,
                -0.001_413_546_974_288_664_6,
                0.001_414_880_307_592_368_3,
            ),
            (0.3, -0.588_886_886_135_423_6, 0.986_246_855_970_233_9),
            (1.0, -0.841_405_660_436_960_6, 2.146_193_220_620_582_6),
            (5.0, -0.997_515_080_664_850_5, 7.090_717_405_155_485),
            (700.0, -1.0, 706.561_825_010_873_9),
        ];
        for (eps, d0, d1) in cases {
            let lo = root(eps, Branch::Lower);
            let hi = root(eps, Branch::Upper);
            assert!(
                (lo - d0).abs() <= 4.0 * f64::EPSILON * d0.abs(),
                "{eps}: {lo:e} vs {d0:e}"
            );
            assert!(
                (hi - d1).abs() <= 4.0 * f64::EPSILON * d1,
                "{eps}: {hi:e} vs {d1:e}"
            );
        }
    }

    #[test]
    fn edge_arguments() {
        assert_eq!(root(0.0, Branch::Lower), 0.0);
        assert_eq!(root(0.0, Branch::Upper), 0.0);
        assert!(root(-1e-300, Branch::Upper).is_nan());
        assert!(root(f64::NAN, Branch::Lower).is_nan());
        assert_eq!(root(f64::INFINITY, Branch::Lower), -1.0);
        assert_eq!(root(f64::INFINITY, Branch::Upper), f64::INFINITY);
        // v underflows: the lower root is -1 within rounding.
        assert_eq!(root(1e6, Branch::Lower), -1.0);
        assert!((root(1e300, Branch::Upper) - 1e300) / 1e300 < 1e-12);
        let tiny = root(5e-324, Branch::Upper);
        assert!(tiny > 0.0 && (tiny - (1e-323f64).sqrt()).abs() < 1e-3 * tiny);
    }
}

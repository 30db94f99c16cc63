//! Event times on a free segment (SPEC §3): the crossing of `x1 = 0` and the settling instant.
//!
//! The crossing time solves `x1(w) = 0`, whose closed form is Lambert-W (`A e^{-w} = B + C w`,
//! SPEC §3). Evaluating `W` costs an iteration of its own and loses every digit near the
//! branch point `-1/e` (tiny oscillations), so the engine solves `x1(w) = 0` directly on a
//! bracket where the root is unique: between the extremum of `x1` (where `x2 = 0`, or the
//! segment start if `x1` already moves toward the axis) and the time the velocity reaches the
//! sliding line. On that bracket `x1` is monotone and convex or concave (`x2` is monotone), so
//! Halley's iteration safeguarded by Newton and bisection converges from any start
//! ([`halley_bracketed`]). It starts from the quadratic Taylor model at the bracket's left end
//! ([`axis_crossing`]), or, for the oscillation's return from the axis inside `G`, from a
//! reversed series of the return map that is exact near the branch point
//! ([`return_crossing`]). For a segment starting on the axis (`x1k = 0`) the function is
//! divided by `w` (`x2k q1(w) + c q2(w) = 0`), which removes the root `w = 0` and keeps full
//! relative accuracy for arbitrarily small oscillations.

use crate::return_map;
use crate::segment::{Free, h1};

/// Iteration cap of every root refinement (each step at least halves the bracket when Newton
/// misbehaves, so 200 steps exhaust the f64 range).
const MAX_ITER: usize = 200;

/// A Halley step `|d| <= HALLEY_DONE |w|` leaves an error `K d^3` with `K = O(1/w^2)` for
/// these functions (their scale is `w` itself for `w < 1`), so below rounding for `w` up to
/// about 10: accept `w + d` without evaluating again.
const HALLEY_DONE: f64 = 1e-6;

/// One evaluation for the root refinement: `f`, `f'`, `f''` and the velocity `x2` at `w`.
pub type Eval = [f64; 4];

/// A crossing of `x1 = 0`: dimensionless time `w = b tau` and the velocity there.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Crossing {
    /// Dimensionless time `w = b*tau` of the crossing.
    pub w: f64,
    /// Velocity `x2` at the crossing.
    pub x2: f64,
}

/// `1 - e^{-d}`, by its Taylor polynomial for tiny `d` (relative error `< d^4/120`).
#[inline]
fn h1_small(d: f64) -> f64 {
    if d.abs() < 1e-3 {
        d * (1.0 - 0.5 * d * (1.0 - d / 3.0 * (1.0 - 0.25 * d)))
    } else {
        h1(d)
    }
}

/// Root of a monotone `f` on `[lo, hi]` with `sign(f(lo)) = sign_lo != sign(f(hi))` (or
/// `f(hi) = 0`), where `f` is the position (or a positive multiple of it) of a free segment
/// with terminal velocity `c`. Halley's iteration from `guess`, falling back to Newton and then
/// to bisection (geometric across binades) whenever a step leaves the current bracket; it
/// terminates after `MAX_ITER` steps. The velocity at the root is carried from the last
/// evaluation exactly, `x2(w + d) = c + (x2(w) - c) e^{-d}`.
pub fn halley_bracketed(
    mut f: impl FnMut(f64) -> Eval,
    mut lo: f64,
    mut hi: f64,
    sign_lo: f64,
    guess: f64,
    c: f64,
) -> Crossing {
    let mut w = if guess > lo && guess < hi {
        guess
    } else {
        0.5 * (lo + hi)
    };
    let mut x2 = f64::NAN;
    for _ in 0..MAX_ITER {
        let [fw, d1, d2, x2w] = f(w);
        x2 = x2w;
        if fw == 0.0 {
            break;
        }
        if fw * sign_lo > 0.0 {
            lo = w;
        } else {
            hi = w;
        }
        let halley = -2.0 * fw * d1 / (2.0 * d1 * d1 - fw * d2);
        let tol = 2.0 * f64::EPSILON * w.abs().max(f64::MIN_POSITIVE);
        // Converged: a step below rounding may land on a bracket end, so test it first.
        if halley.abs() <= tol.max(HALLEY_DONE * w.abs()) {
            return Crossing {
                w: w + halley,
                x2: x2w + (c - x2w) * h1_small(halley),
            };
        }
        let newton = -fw / d1;
        let inside = |d: f64| w + d > lo && w + d < hi;
        let step = if inside(halley) {
            halley
        } else if inside(newton) {
            newton
        } else if lo > 0.0 && hi > 4.0 * lo {
            // Bisect in log scale across many binades (roots may be as small as 1e-300).
            lo.sqrt() * hi.sqrt() - w
        } else {
            0.5 * (lo + hi) - w
        };
        let next = w + step;
        if hi - lo <= 2.0 * f64::EPSILON * next.abs().max(f64::MIN_POSITIVE) {
            return Crossing {
                w: next,
                x2: x2w + (c - x2w) * h1_small(step),
            };
        }
        w = next;
    }
    Crossing { w, x2 }
}

/// Smallest root `d > 0` of the quadratic model `g0 + g1 d + g2 d²/2 = 0` (NaN if none),
/// in the cancellation-free form `d = -2 g0 / (g1 + sgn(g1) sqrt(g1² - 2 g0 g2))`.
fn quadratic_step(g0: f64, g1: f64, g2: f64) -> f64 {
    let disc = g1 * g1 - 2.0 * g0 * g2;
    if disc < 0.0 {
        return f64::NAN;
    }
    let q = g1 + g1.signum() * disc.sqrt();
    let r1 = -2.0 * g0 / q;
    let r2 = -q / g2;
    match (r1 > 0.0, r2 > 0.0) {
        (true, true) => r1.min(r2),
        (true, false) => r1,
        (false, true) => r2,
        (false, false) => f64::NAN,
    }
}

/// `F(w) = x2k q1(w) + c q2(w) = b x1(w)/w` of a segment starting on the axis, with
/// `F' = (x2 - F)/w` and `F'' = (c - x2 - 2F')/w` (from `(wF)' = x2`, `(wF)'' = c - x2`).
#[inline]
fn eval_on_axis(seg: &Free, w: f64) -> Eval {
    let (x2, f, inv_w) = seg.velocities(w);
    let d1 = (x2 - f) * inv_w;
    [f, d1, (seg.c - x2 - 2.0 * d1) * inv_w, x2]
}

/// The return to the axis of an oscillation half-cycle: from `(0, v)` with `|v| <= beta`
/// (inside `G`), the first `w > 0` with `x1(w) = 0` (the return map of SPEC §3; always a
/// `switch`, since `|x2|` at the return is below `|v|`).
///
/// With `eps = -v/c`, the root solves
///
/// ```text
/// eps = q2(w)/q1(w) = w/(1 - e^{-w}) - 1 = w/2 + w²/12 - w⁴/720 + ...   (Bernoulli numbers)
/// w = 2 eps - 2eps²/3 + 4eps³/9 - 44eps⁴/135 + 104eps⁵/405 - 40eps⁶/189
///       + 7648eps⁷/42525 - 2848eps⁸/18225 + O(eps⁹)                    (series reversion)
/// ```
///
/// Taken to degree 16, the reversed series alone is the root to rounding for
/// `eps < 0.1`, the whole of the oscillation but its first half-cycles. On `[0.1, 1)`, which
/// holds every other return of a valid axis, the root is the tabulated
/// `w = eps (1 + R(eps))` of [`crate::return_map`] (within 1.7 ulps of `R`). Above (a segment
/// no valid axis produces), Halley's iteration on `F(w)` bracketed by `[0, 2 eps]` (since
/// `w/(1 - e^{-w}) >= 1 + w/2`, the root is below `2 eps`).
pub fn return_crossing(seg: &Free) -> Crossing {
    let v = seg.x0[1];
    // 1/c does not depend on v: off the critical path of the oscillation (one ulp from -v/c).
    let eps = -v * (1.0 / seg.c);
    if eps.abs() < f64::MIN_POSITIVE {
        // Subnormal amplitude: the series' first terms are exact to rounding, w = 2 eps and
        // x2 = -v (1 - 2 eps/3) = -v (w may underflow to 0: the half-period is not representable).
        return Crossing {
            w: 2.0 * eps,
            x2: -v,
        };
    }
    if eps < SERIES_EXACT_BELOW {
        let tail = reversed_tail(eps);
        // The truncated reversion is exact to rounding (below 3.4e-18 relative), and since
        // x1 returns to 0, x2 = v + c w = c (w - eps) = -v (1 + tail): no iteration, no
        // exponential, no cancellation.
        return Crossing {
            w: eps * (2.0 + tail),
            x2: -v * (1.0 + tail),
        };
    }
    if let Some(r) = return_map::ratio(eps) {
        // The tabulated R(eps) = w/eps - 1 (crate::return_map): w = eps (1 + R), x2 = -v R.
        return Crossing {
            w: eps * (1.0 + r),
            x2: -v * r,
        };
    }
    // Off the table (eps >= 1, never for a valid axis): one step of the fixed point
    // w = (1 + eps)(1 - e^{-w}) from w = 1 + eps, inside the bracket.
    let guess = (1.0 + eps) * h1(1.0 + eps);
    let hi = 2.0 * eps * (1.0 + 4.0 * f64::EPSILON);
    halley_bracketed(|w| eval_on_axis(seg, w), 0.0, hi, v.signum(), guess, seg.c)
}

/// Below this `eps` the reversed series of [`return_crossing`] to degree 16 is the root to
/// rounding: its truncation error, checked against a 60-digit root, is below `3.4e-18`
/// relative for `eps < 0.1` (`5e-23` at `0.05`).
const SERIES_EXACT_BELOW: f64 = 0.1;

/// Coefficients `W[k]` of `w(eps) = sum_k W[k] eps^(k+1)`, the reversion of
/// `eps = w/(1 - e^{-w}) - 1` (exact rationals `2, -2/3, 4/9, -44/135, ...`, rounded).
const W: [f64; 16] = [
    2.0,
    -0.666_666_666_666_666_6,
    0.444_444_444_444_444_4,
    -0.325_925_925_925_925_95,
    0.256_790_123_456_790_14,
    -0.211_640_211_640_211_63,
    0.179_847_148_736_037_63,
    -0.156_268_861_454_046_64,
    0.138_097_415_463_670_6,
    -0.123_671_064_291_091_73,
    0.111_944_482_069_245_27,
    -0.102_227_506_678_570_32,
    0.094_046_283_213_381_72,
    -0.087_064_780_471_892_73,
    0.081_038_139_771_354_56,
    -0.075_783_755_815_732_93,
];

/// `w(eps)/eps - 2 = sum_{k>=1} W[k] eps^k`, the reversed series of [`return_crossing`]
/// without its leading term (to degree 16 in `w`), by Estrin's scheme (four levels of
/// multiply-adds instead of a chain of fifteen: it is on the critical path of every event of
/// the oscillation). Below `eps = 0.01` degree 8 is exact to `7e-18`.
#[inline]
#[allow(clippy::suboptimal_flops)]
fn reversed_tail(eps: f64) -> f64 {
    let e2 = eps * eps;
    let e4 = e2 * e2;
    let p = |k: usize| W[k] + W[k + 1] * eps;
    let low = (p(1) + p(3) * e2) + e4 * (p(5) + p(7) * e2);
    if eps < 0.01 {
        return eps * low;
    }
    let high = (p(9) + p(11) * e2) + e4 * (p(13) + W[15] * e2);
    eps * (low + (e4 * e4) * high)
}

/// Dimensionless time `w` in `(w0, wv]` at which `x1` of `seg` returns to 0, where `w0` is the
/// extremum of `x1` (or 0) and `side` the sign of `x1` on `(0, w0]`. The caller has checked
/// that `x1(wv)` has the opposite sign of `side` or is 0.
pub fn axis_crossing(seg: &Free, w0: f64, wv: f64, side: f64) -> Crossing {
    let b = seg.b;
    let c = seg.c;
    // Quadratic Taylor model of b*x1 at w0: value, slope x2(w0), curvature c - x2(w0).
    let (v0, f0, _) = seg.velocities(w0);
    if seg.x0[0] == 0.0 {
        // At the extremum the slope vanishes, so the model's root is w0 + sqrt(-2 w0 F0/(c - v0)),
        // written to stay representable for oscillations down to the subnormal range.
        let guess = w0 + w0.sqrt() * (-2.0 * f0 / (c - v0)).sqrt();
        halley_bracketed(|w| eval_on_axis(seg, w), w0, wv, side, guess, c)
    } else {
        let g0 = b * seg.x0[0] + w0 * f0;
        let guess = w0 + quadratic_step(g0, v0, c - v0);
        halley_bracketed(
            |w| {
                let (x2, f, _) = seg.velocities(w);
                [b * seg.x0[0] + w * f, x2, c - x2, x2]
            },
            w0,
            wv,
            side,
            guess,
            c,
        )
    }
}

/// First `w` in `[lo, hi]` where the decreasing function `f(w) = V(w) - thr` vanishes, for
/// `f(lo) > 0 >= f(hi)`; `value` returns `(f, f', f'')` at `w`.
///
/// Halley's iteration `w <- w - 2 f f' / (2 f'^2 - f f'')` from `guess`, falling back to
/// Newton `w - f/f'` and then to bisection whenever a step leaves the current bracket, until
/// a step or the bracket is below two ulps of `w` (the root to rounding, as plain Newton
/// gives it, in about three evaluations from a good guess instead of eight from a secant
/// one). A Halley step `d` leaves an error `K d³`, where `K = O(1/r²)` and `r` is the
/// distance of `w` to `anchor` (the point where `f'` may vanish, or 0) capped at 1 (the scale
/// of the exponentials), so a step `|d| <= 1e-6 r` is accepted without evaluating again.
/// Terminates after `MAX_ITER` steps.
pub fn level_crossing(
    mut value: impl FnMut(f64) -> (f64, f64, f64),
    (mut lo, mut hi): (f64, f64),
    anchor: f64,
    guess: f64,
) -> f64 {
    let mut w = if guess > lo && guess < hi {
        guess
    } else {
        0.5 * (lo + hi)
    };
    for _ in 0..MAX_ITER {
        let (fw, d1, d2) = value(w);
        if fw == 0.0 {
            return w;
        }
        if fw > 0.0 {
            lo = w;
        } else {
            hi = w;
        }
        let halley = -2.0 * fw * d1 / (2.0 * d1 * d1 - fw * d2);
        let newton = -fw / d1;
        let inside = |d: f64| w + d > lo && w + d < hi;
        if inside(halley) && halley.abs() <= HALLEY_DONE * (w - anchor).abs().min(1.0) {
            return w + halley;
        }
        let next = if inside(halley) {
            w + halley
        } else if inside(newton) {
            w + newton
        } else {
            0.5 * (lo + hi)
        };
        let tol = 2.0 * f64::EPSILON * next.abs().max(f64::MIN_POSITIVE);
        if (next - w).abs() <= tol || hi - lo <= tol {
            return next;
        }
        w = next;
    }
    w
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Vector2;

    #[test]
    fn return_map_check_value_of_spec() {
        // SPEC §3: torsional parameters, from (0, v) with v = 0.748434931597434.
        let b = 0.05 / 0.0206;
        let alpha = 0.1 / 0.0206;
        let v = 0.748_434_931_597_434;
        let seg = Free {
            x0: Vector2::new(0.0, v),
            c: -alpha / b,
            b,
        };
        let w0 = seg.time_to_velocity(0.0);
        let wv = seg.time_to_velocity(-1.0);
        for cr in [axis_crossing(&seg, w0, wv, 1.0), return_crossing(&seg)] {
            assert!((cr.w / b - 0.277_448_259_462_086).abs() < 1e-14);
            assert!((cr.x2 + 0.598_401_279_383_568).abs() < 1e-14);
            assert!((seg.x2(cr.w) - cr.x2).abs() < 1e-15);
        }
    }

    #[test]
    fn tiny_oscillations_keep_relative_accuracy() {
        // Half-period ~ 2v/alpha, return speed ~ v (1 - 2 b v/(3 alpha)) for small v.
        let (b, alpha) = (2.0, 5.0);
        for &v in &[1e-3, 1e-6, 1e-9, 1e-12, 1e-100, 1e-300] {
            let seg = Free {
                x0: Vector2::new(0.0, v),
                c: -alpha / b,
                b,
            };
            let w0 = seg.time_to_velocity(0.0);
            let wv = seg.time_to_velocity(-1.0);
            let cr = axis_crossing(&seg, w0, wv, 1.0);
            let fast = return_crossing(&seg);
            assert!((fast.w / cr.w - 1.0).abs() < 1e-15, "v = {v}");
            assert!((fast.x2 / cr.x2 - 1.0).abs() < 1e-15, "v = {v}");
            let tau = cr.w / b;
            let eps = b * v / alpha;
            // w = 2 eps - 2 eps^2/3 + O(eps^3)
            let expect = (2.0 * eps - 2.0 * eps * eps / 3.0) / b;
            assert!(
                (tau / expect - 1.0).abs() < 1e-14 + 10.0 * eps * eps,
                "v = {v}: {tau} vs {expect}"
            );
            let back = cr.x2;
            assert!(back < 0.0 && -back <= v, "v = {v}: back = {back}");
            assert!((-back / v - (1.0 - 2.0 * eps / 3.0)).abs() < 1e-12 + 10.0 * eps * eps);
        }
    }

    #[test]
    fn every_return_map_path_agrees_with_the_bracketed_crossing() {
        // The series alone (eps < 0.1), the table (0.1 <= eps < 1) and the general iteration
        // (eps >= 1, beyond any valid axis), against the crossing located from the extremum
        // of x1 (no series, no table), with a disturbance so that c differs between the
        // half-cycles.
        let (b, alpha, d) = (0.05 / 0.0206, 0.1 / 0.0206, 0.7);
        let mut checked = [0usize; 3];
        for i in 0..6000 {
            let v = 1e-6 + f64::from(i) * 5e-4;
            for (vv, c) in [(v, (d - alpha) / b), (-v, (d + alpha) / b)] {
                let seg = Free {
                    x0: Vector2::new(0.0, vv),
                    c,
                    b,
                };
                let side = vv.signum();
                let w0 = seg.time_to_velocity(0.0);
                let wv = seg.time_to_velocity(0.9999 * c);
                let slow = axis_crossing(&seg, w0, wv, side);
                let fast = return_crossing(&seg);
                let eps = -vv / c;
                // To a few ulps (the bracketed path's x2 = x2(w) + (c - x2(w)) h1(d) loses up
                // to ~4 ulps in its cancellation, both paths round differently).
                let err = [
                    (fast.w / slow.w - 1.0).abs(),
                    (fast.x2 / slow.x2 - 1.0).abs(),
                ];
                assert!(err[0] < 2e-15, "v = {vv}: {fast:?} {slow:?}");
                assert!(err[1] < 4e-15, "v = {vv}: {fast:?} {slow:?}");
                checked[usize::from(eps >= SERIES_EXACT_BELOW) + usize::from(eps >= 1.0)] += 1;
            }
        }
        assert!(checked.iter().all(|&n| n > 500), "{checked:?}");
    }

    #[test]
    fn quadratic_step_picks_smallest_positive_root() {
        // 1 - 3d + d^2 = 0 -> d = (3 -+ sqrt 5)/2.
        let d = quadratic_step(1.0, -3.0, 2.0);
        assert!((d - (3.0 - 5.0_f64.sqrt()) / 2.0).abs() < 1e-15);
        assert!(quadratic_step(1.0, 0.0, 2.0).is_nan());
    }
}

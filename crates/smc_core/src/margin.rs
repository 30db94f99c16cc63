//! Basin margins: how far a start is from the nearest basin boundary, in the state and in the
//! parameters (SPEC §4; the boundaries are the gamma level sets of [`crate::basin`]).
//!
//! * State margin ([`state_margin`]): the distance from `x` (error coordinates) to the union of
//!   the four boundary pieces of [`crate::basin::boundary_points`], in the metric
//!   `|dx|² = (dx1/s1)² + (dx2/s2)²` (the default scales are `(s1, s2) = (beta/b, beta)`).
//!   Each piece is a graph `x1 = c(x2)` over a velocity interval:
//!   `gamma2+`: `c = level_plus(gamma+(0, -beta))` on `x2 >= -beta`;
//!   `gamma1-`: `c = level_minus(0)` on `x2 <= -beta`;
//!   `gamma2-`: `c = level_minus(gamma-(0, beta))` on `x2 <= beta`;
//!   `gamma1+`: `c = level_plus(0)` on `x2 >= beta`.
//!   The corners `(0, -+beta)` lie on the curves, so the distance `D0` to the nearer corner
//!   bounds the answer and only velocities `|x2 - p2| <= D0 s2` are searched. There the squared
//!   distance `f(x2) = ((p1 - c)/s1)² + ((p2 - x2)/s2)²` is minimized over its stationary
//!   points `f'(x2) = -2 (p1 - c) c'/s1² - 2 (p2 - x2)/s2² = 0` (with the closed-form slopes
//!   `c' = -x2/(b x2 + A)` on gamma+ level sets and `c' = x2/(B - b x2)` on gamma- ones), each
//!   bracketed by a sign change of `f'` on a grid of [`GRID`] cells and bisected to adjacent
//!   doubles, and the interval's ends.
//! * Parameter margins ([`parameter_margin`]): for `b` and `alpha` the relative change `delta`
//!   (`p -> p (1 + delta)`), for `d` the change relative to alpha (`d -> d + delta alpha`, since
//!   `d` is often 0), of smallest `|delta|` that changes the analytic label, within the
//!   parameters Theorem 5 admits (`alpha > b beta + |d|`, `b > 0`), up to `1 - 1e-6` of each
//!   limit and `b` not below `1e-3 b` ([`B_FLOOR`]); `+inf` if none. The region
//!   conditions of SPEC §4 (`sigma`, the signs of `x1` and `x2 -+ beta`) do not depend on `b`,
//!   `alpha` or `d`, so the label can only change at a zero of one of
//!   `h1 = gamma+ - gamma+(0, -beta)`, `h2 = gamma-`, `h3 = gamma- - gamma-(0, beta)`,
//!   `h4 = gamma+` as functions of `delta`. Each `h_k` is bracketed by its sign changes on a
//!   grid of [`GRID`] cells of each direction (denser near 0, mapped to the whole admissible
//!   range, `delta` up to about 1e12 where it is unbounded) and bisected on the closed form to
//!   adjacent doubles; the label is then evaluated between consecutive zeros and the first zero
//!   after which it differs is the margin. Exact to one ulp of `delta` for every zero that is
//!   alone in its grid cell; two zeros of one `h_k` inside one cell (a sliver of another basin
//!   thinner than a cell, or a tangency) are not resolved.

use crate::axis::Axis;
use crate::basin::{Basin, level_minus, level_plus};
use nalgebra::Vector2;

/// Cells of the bracketing grids.
pub const GRID: usize = 256;

/// Extra cells of the parameter grids toward the end of the admissible range.
pub const TAIL: usize = 64;

/// The parameters a margin is computed for.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Param {
    /// `b -> b (1 + delta)`.
    B,
    /// `alpha -> alpha (1 + delta)`.
    Alpha,
    /// `d -> d + delta alpha`.
    D,
}

impl Param {
    /// All parameters, in the order of the Python result.
    pub const ALL: [Param; 3] = [Param::B, Param::Alpha, Param::D];

    /// Stable name (`"b"`, `"alpha"`, `"d"`).
    pub const fn name(self) -> &'static str {
        match self {
            Param::B => "b",
            Param::Alpha => "alpha",
            Param::D => "d",
        }
    }
}

/// Bisects `g` on `[lo, hi]` (a sign change, or a zero at `lo`) to adjacent doubles; returns
/// `lo` if `g(lo) = 0`, else the first double past the sign change (`g` there has the sign of
/// `g(hi)`, or is 0).
fn bisect(g: impl Fn(f64) -> f64, mut lo: f64, mut hi: f64) -> f64 {
    let glo = g(lo);
    if glo == 0.0 {
        return lo;
    }
    for _ in 0..2100 {
        let mid = lo + (hi - lo) / 2.0;
        if mid == lo || mid == hi {
            break;
        }
        let gm = g(mid);
        if gm == 0.0 {
            return mid;
        }
        if (gm > 0.0) == (glo > 0.0) {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    hi
}

/// Distance from `x` (error coordinates) to the nearest basin boundary in the metric
/// `sqrt((dx1/s1)² + (dx2/s2)²)`, `scale = (s1, s2)` (see the module documentation).
pub fn state_margin(axis: &Axis, x: Vector2<f64>, scale: (f64, f64)) -> f64 {
    let (b, beta) = (axis.b(), axis.beta());
    let (a, bb) = (axis.alpha() - axis.d(), axis.alpha() + axis.d());
    let (g_plus, g_minus) = axis.basin_thresholds();
    let (s1, s2) = scale;
    let (p1, p2) = (x[0], x[1]);
    let dist2 = |y1: f64, y2: f64| ((p1 - y1) / s1).powi(2) + ((p2 - y2) / s2).powi(2);
    let mut best = dist2(0.0, -beta).min(dist2(0.0, beta));
    // (is_plus, level, x2 interval)
    let pieces = [
        (true, g_plus, -beta, f64::INFINITY),
        (false, 0.0, f64::NEG_INFINITY, -beta),
        (false, g_minus, f64::NEG_INFINITY, beta),
        (true, 0.0, beta, f64::INFINITY),
    ];
    for (plus, level, lo, hi) in pieces {
        let reach = best.sqrt() * s2;
        let (lo, hi) = (lo.max(p2 - reach), hi.min(p2 + reach));
        if lo >= hi || lo.is_nan() || hi.is_nan() {
            continue;
        }
        let c = |v: f64| {
            if plus {
                level_plus(axis, level, v)
            } else {
                level_minus(axis, level, v)
            }
        };
        let slope = |v: f64| {
            if plus {
                -v / (b * v + a)
            } else {
                v / (bb - b * v)
            }
        };
        let f = |v: f64| dist2(c(v), v);
        let df = |v: f64| -(p1 - c(v)) * slope(v) / (s1 * s1) - (p2 - v) / (s2 * s2);
        let mut consider = |v: f64| {
            let fv = f(v);
            if fv < best {
                best = fv;
            }
        };
        consider(lo);
        consider(hi);
        let mut prev = lo;
        let mut dprev = df(lo);
        for i in 1..=GRID {
            let v = if i == GRID {
                hi
            } else {
                lo + (hi - lo) * (i as f64) / (GRID as f64)
            };
            let dv = df(v);
            consider(v);
            if dprev < 0.0 && dv >= 0.0 {
                consider(bisect(df, prev, v));
            }
            prev = v;
            dprev = dv;
        }
    }
    best.sqrt()
}

/// The axis with `param` changed by `delta` (see [`Param`]), if Theorem 5 admits it.
pub fn perturbed(axis: &Axis, param: Param, delta: f64) -> Option<Axis> {
    let (b, alpha, beta, d) = (axis.b(), axis.alpha(), axis.beta(), axis.d());
    let (b, alpha, d) = match param {
        Param::B => (b * (1.0 + delta), alpha, d),
        Param::Alpha => (b, alpha * (1.0 + delta), d),
        Param::D => (b, alpha, d + delta * alpha),
    };
    if b > 0.0 && alpha > b * beta + d.abs() {
        Axis::new(b, alpha, beta, d).ok()
    } else {
        None
    }
}

/// `b` is searched down to `b (1 - B_FLOOR)` only: toward `b = 0` the invariants are `O(b²)`
/// differences of `O(1)` terms and lose their digits to cancellation (the label flickers).
pub const B_FLOOR: f64 = 0.999;

/// Largest admissible `|delta|` in direction `dir` (`+1` or `-1`); infinite for alpha upward.
fn delta_limit(axis: &Axis, param: Param, dir: f64) -> f64 {
    let (b, alpha, beta, d) = (axis.b(), axis.alpha(), axis.beta(), axis.d());
    match (param, dir > 0.0) {
        (Param::B, true) => (alpha - d.abs()) / (b * beta) - 1.0,
        (Param::B, false) => B_FLOOR,
        (Param::Alpha, true) => f64::INFINITY,
        (Param::Alpha, false) => 1.0 - (b * beta + d.abs()) / alpha,
        (Param::D, true) => (alpha - b * beta - d) / alpha,
        (Param::D, false) => (alpha - b * beta + d) / alpha,
    }
}

/// The bracketing grid of `|delta|` in `(0, limit)`: `limit (i/GRID)²`, then `limit (1 - g)`
/// for [`TAIL`] values of `g` from 3e-3 down to 1e-6 geometrically (a change of `b` toward 0, of
/// `alpha` toward `b beta + |d|`, ...); for an unbounded `limit` (alpha upward) `t²/(1 - t²)`
/// for `t = i/GRID < 0.99`, then geometrically up to 1e12.
fn magnitudes(limit: f64) -> Vec<f64> {
    let mut out = Vec::with_capacity(GRID + TAIL);
    let geo = |k: usize, from: f64, to: f64| from * (to / from).powf(k as f64 / (TAIL - 1) as f64);
    if limit.is_finite() {
        for i in 1..GRID {
            let t = i as f64 / GRID as f64;
            out.push(limit * t * t);
        }
        for k in 0..TAIL {
            out.push(limit * (1.0 - geo(k, 3e-3, 1e-6)));
        }
    } else {
        let mut last = 0.0;
        for i in 1..GRID {
            let t = 0.99 * i as f64 / GRID as f64;
            last = t * t / (1.0 - t * t);
            out.push(last);
        }
        for k in 1..TAIL {
            out.push(geo(k, last, 1e12));
        }
    }
    out
}

/// The four invariants `h1..h4` of the module documentation at `x` for `axis`.
fn invariants(axis: &Axis, x: Vector2<f64>) -> [f64; 4] {
    let (gp, gm) = axis.basin_thresholds();
    let (p, m) = (axis.gamma_plus(x), axis.gamma_minus(x));
    [p - gp, m, m - gm, p]
}

/// The signed change `delta` of `param` of smallest `|delta|` that changes the analytic basin
/// of `x` (error coordinates), `+inf` if no admissible change does (see the module
/// documentation for the definition, the method and its exactness). Ties go to `delta > 0`.
pub fn parameter_margin(axis: &Axis, x: Vector2<f64>, param: Param) -> f64 {
    let label = Basin::analytic(axis, x);
    if x[0] == 0.0 && x[1].abs() <= axis.beta() {
        return f64::INFINITY; // Sigma00 is T for every admissible axis
    }
    let mut best = f64::INFINITY;
    let mut sign = 1.0;
    for dir in [1.0, -1.0] {
        let grid = magnitudes(delta_limit(axis, param, dir));
        let h = |k: usize, m: f64| -> f64 {
            perturbed(axis, param, dir * m).map_or(f64::NAN, |ax| invariants(&ax, x)[k])
        };
        let mut zeros: Vec<f64> = Vec::new();
        let h0 = invariants(axis, x);
        for (k, &h0k) in h0.iter().enumerate() {
            let (mut prev, mut hprev) = (0.0, h0k);
            for &m in &grid {
                let hm = h(k, m);
                if hprev == 0.0 {
                    zeros.push(prev);
                } else if hm.is_finite() && hprev.is_finite() && (hm > 0.0) != (hprev > 0.0) {
                    zeros.push(bisect(|s| h(k, s), prev, m));
                }
                prev = m;
                hprev = hm;
            }
        }
        zeros.sort_by(f64::total_cmp);
        zeros.dedup();
        let end = grid[grid.len() - 1];
        for (j, &z) in zeros.iter().enumerate() {
            if z >= best {
                break;
            }
            let next = zeros.get(j + 1).copied().unwrap_or(end).max(z);
            let probe = if next > z { z + (next - z) / 2.0 } else { z };
            let flips = perturbed(axis, param, dir * probe)
                .is_some_and(|ax| Basin::analytic(&ax, x) != label);
            if flips {
                best = z;
                sign = dir;
                break;
            }
        }
        if best == 0.0 {
            break;
        }
    }
    sign * best
}

#[cfg(test)]
mod tests {
    use super::*;

    fn torsional() -> Axis {
        Axis::from_physical(0.0206, 0.05, 0.1, 1.0, 0.0).unwrap()
    }

    #[test]
    fn corners_have_zero_state_margin() {
        let a = torsional();
        let s = (a.beta() / a.b(), a.beta());
        assert_eq!(state_margin(&a, Vector2::new(0.0, a.beta()), s), 0.0);
        assert_eq!(state_margin(&a, Vector2::new(0.0, -a.beta()), s), 0.0);
    }

    #[test]
    fn parameter_margin_flips_the_label() {
        let a = Axis::new(1.0, 3.0, 1.0, 0.2).unwrap();
        let x = Vector2::new(1.0, 2.5);
        let label = Basin::analytic(&a, x);
        for p in Param::ALL {
            let m = parameter_margin(&a, x, p);
            if m.is_finite() {
                let before = perturbed(&a, p, m * (1.0 - 1e-9)).unwrap();
                let after = perturbed(&a, p, m * (1.0 + 1e-9)).unwrap();
                assert_eq!(Basin::analytic(&before, x), label, "{}", p.name());
                assert_ne!(Basin::analytic(&after, x), label, "{}", p.name());
            }
        }
    }
}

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
//!   `c' = -x2/(b x2 + A)` on gamma+ level sets and `c' = x2/(B - b x2)` on gamma- ones), and
//!   the interval's ends. Every zero of `f'` is isolated with a guarantee
//!   ([`crate::interval::zeros`]: enclosures of `f'` and `f''` by interval arithmetic on the
//!   closed form exclude zeros or prove a cell monotone, other cells are halved) and bisected
//!   to adjacent doubles, so no stationary point is missed.
//! * Parameter margins ([`parameter_margin`]): for `b` and `alpha` the relative change `delta`
//!   (`p -> p (1 + delta)`), for `d` the change relative to alpha (`d -> d + delta alpha`, since
//!   `d` is often 0), of smallest `|delta|` that changes the analytic label, within the
//!   parameters Theorem 5 admits (`alpha > b beta + |d|`, `b > 0`), up to `1 - 1e-6` of each
//!   limit and `b` not below `1e-3 b` ([`B_FLOOR`]); `+inf` if none. The region
//!   conditions of SPEC §4 (`sigma`, the signs of `x1` and `x2 -+ beta`) do not depend on `b`,
//!   `alpha` or `d`, so the label can only change at a zero of one of the invariants that
//!   the region of `x` consults: `h1 = gamma+ - gamma+(0, -beta)` (`sigma > 0`), `h2 = gamma-`
//!   (`x1 >= 0`, `x2 <= -beta`), `h3 = gamma- - gamma-(0, beta)` (`sigma < 0`), `h4 = gamma+`
//!   (`x1 <= 0`, `x2 >= beta`), as functions of `delta` (Theorem 5 keeps their logarithms
//!   defined there). Every zero of those on the admissible range (`delta` up to about 1e12
//!   where it is unbounded), starting from a grid of [`GRID`] + [`TAIL`] cells of each
//!   direction, is isolated with a guarantee ([`crate::interval::zeros`]: interval enclosures
//!   of `h_k` and `dh_k/ddelta` exclude zeros or prove a cell monotone; other cells are halved)
//!   and bisected on the closed form to adjacent doubles; the label is then evaluated between
//!   consecutive zeros and the first zero after which it differs is the margin. So a sliver
//!   of another basin much thinner than a grid cell (two close zeros) is found; a tangency
//!   (a double zero, where the label does not change) is kept as a candidate and rejected by
//!   the label test. Each zero is located to a point where the enclosure of `h_k` contains 0
//!   (or to adjacent doubles): exact up to the rounding of the closed form at the zero.

use crate::axis::{Axis, gamma_minus_of, gamma_plus_of};
use crate::basin::{Basin, level_minus, level_minus_of, level_plus, level_plus_of};
use crate::interval::{Dual, Iv, Real, zeros};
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
    let beta = axis.beta();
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
        let f = |v: f64| dist2(c(v), v);
        let df_iv = |v: Iv| distance_slope(axis, plus, level, (p1, p2), scale, Dual::var(v));
        let mut stationary = vec![lo, hi];
        for i in 0..GRID {
            let cell = |j: usize| lo + (hi - lo) * (j as f64) / (GRID as f64);
            let end = if i + 1 == GRID { hi } else { cell(i + 1) };
            zeros(df_iv, cell(i), end, &mut stationary);
        }
        for v in stationary {
            best = best.min(f(v));
        }
    }
    best.sqrt()
}

/// Half the derivative of the squared distance from `p` to the level curve `x1 = c(x2)`
/// (`level_plus` when `plus`, else `level_minus`) at velocity `v`, in the metric `scale`:
/// `-(p1 - c) c'/s1² - (p2 - v)/s2²` with `c' = -v/(b v + A)` or `c' = v/(B - b v)`.
fn distance_slope<T: Real>(
    axis: &Axis,
    plus: bool,
    level: f64,
    p: (f64, f64),
    scale: (f64, f64),
    v: T,
) -> T {
    let b = T::cst(axis.b());
    let (c, slope) = if plus {
        let a = T::cst(axis.alpha() - axis.d());
        (level_plus_of(axis, level, v), -v / (b * v + a))
    } else {
        let bb = T::cst(axis.alpha() + axis.d());
        (level_minus_of(axis, level, v), v / (bb - b * v))
    };
    let (s1, s2) = (T::cst(scale.0), T::cst(scale.1));
    -(T::cst(p.0) - c) * slope / (s1 * s1) - (T::cst(p.1) - v) / (s2 * s2)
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

/// Invariant `h_k` (module documentation: `h1..h4` are `k = 0..3`) at `x` of `axis` with
/// `param` changed by `dir m`, for an argument `m` of any [`Real`] type (the closed forms
/// `gamma+-` of [`crate::axis`]).
fn invariant_of<T: Real>(
    axis: &Axis,
    param: Param,
    dir: f64,
    m: T,
    k: usize,
    x: Vector2<f64>,
) -> T {
    let (b, alpha, beta, d) = (
        T::cst(axis.b()),
        T::cst(axis.alpha()),
        T::cst(axis.beta()),
        T::cst(axis.d()),
    );
    let step = T::cst(dir) * m;
    let (b, alpha, d) = match param {
        Param::B => (b * (T::cst(1.0) + step), alpha, d),
        Param::Alpha => (b, alpha * (T::cst(1.0) + step), d),
        Param::D => (b, alpha, d + step * alpha),
    };
    let corner = |v: f64| Vector2::new(0.0, v);
    match k {
        0 => {
            gamma_plus_of(b, alpha, beta, d, x)
                - gamma_plus_of(b, alpha, beta, d, corner(-axis.beta()))
        }
        1 => gamma_minus_of(b, alpha, beta, d, x),
        2 => {
            gamma_minus_of(b, alpha, beta, d, x)
                - gamma_minus_of(b, alpha, beta, d, corner(axis.beta()))
        }
        _ => gamma_plus_of(b, alpha, beta, d, x),
    }
}

/// Which invariants the analytic label of `x` consults ([`Basin::analytic_with`]); the
/// regions do not depend on `b`, `alpha`, `d`.
fn consulted(axis: &Axis, x: Vector2<f64>) -> [bool; 4] {
    let (beta, sigma) = (axis.beta(), axis.sigma(x));
    [
        sigma > 0.0,
        x[0] >= 0.0 && x[1] <= -beta,
        sigma < 0.0,
        x[0] <= 0.0 && x[1] >= beta,
    ]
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
        // 0 is always a candidate: on a boundary to within rounding the label of `x`
        // (evaluated in floating point, with cancellation) may differ from the sign the
        // exact invariant has next to 0, and then changes at once.
        let mut found: Vec<f64> = vec![0.0];
        for (k, _) in consulted(axis, x).iter().enumerate().filter(|(_, c)| **c) {
            let h_iv = |m: Iv| invariant_of(axis, param, dir, Dual::var(m), k, x);
            let mut prev = 0.0;
            for &m in &grid {
                zeros(h_iv, prev, m, &mut found);
                prev = m;
            }
        }
        found.sort_by(f64::total_cmp);
        found.dedup();
        let end = grid[grid.len() - 1];
        for (j, &z) in found.iter().enumerate() {
            if z >= best {
                break;
            }
            let next = found.get(j + 1).copied().unwrap_or(end).max(z);
            let probe = if next > z { z + (next - z) / 2.0 } else { z };
            let differs = |m: f64| {
                perturbed(axis, param, dir * m).is_some_and(|ax| Basin::analytic(&ax, x) != label)
            };
            if differs(probe) {
                // The first double after which the label differs (z itself for an isolated
                // zero; inside a cell left unresolved, by bisection on the label).
                best = if differs(z) || probe == z {
                    z
                } else {
                    bisect(|m| if differs(m) { 1.0 } else { -1.0 }, z, probe)
                };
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

    /// The four invariants `h1..h4` at `x` for `axis`, in plain arithmetic.
    fn invariants(axis: &Axis, x: Vector2<f64>) -> [f64; 4] {
        let (gp, gm) = axis.basin_thresholds();
        let (p, m) = (axis.gamma_plus(x), axis.gamma_minus(x));
        [p - gp, m, m - gm, p]
    }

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

    /// A sliver of `Gamma_r` much thinner than a grid cell in `alpha`: with `x2 = 3 > beta`,
    /// `h1 = b² x1 + F(alpha)` and `F` has a maximum near `alpha = 2`; `x1` puts that maximum
    /// `1e-10` above 0, so `h1 > 0` (label `Gamma_r`) only on an `alpha` interval of width
    /// ~3e-5, inside one cell of the grid, where no grid value of `h1` is positive.
    #[test]
    fn a_sliver_thinner_than_a_grid_cell_is_found() {
        let base = Axis::new(1.0, 1.2, 1.0, 0.0).unwrap();
        let f = |alpha: f64| {
            let ax = Axis::new(1.0, alpha, 1.0, 0.0).unwrap();
            invariants(&ax, Vector2::new(0.0, 3.0))[0]
        };
        // Golden-section search for the maximum of F on [1.5, 3].
        let (mut lo, mut hi) = (1.5, 3.0);
        let r = (5f64.sqrt() - 1.0) / 2.0;
        for _ in 0..200 {
            let (u, v) = (hi - r * (hi - lo), lo + r * (hi - lo));
            if f(u) < f(v) {
                lo = u;
            } else {
                hi = v;
            }
        }
        let peak = lo + (hi - lo) / 2.0;
        let x = Vector2::new(-(f(peak) - 1e-10), 3.0);
        assert_eq!(Basin::analytic(&base, x), Basin::T);
        let at_peak = perturbed(&base, Param::Alpha, peak / 1.2 - 1.0).unwrap();
        assert_eq!(Basin::analytic(&at_peak, x), Basin::GammaR);
        // No grid value of h1 is positive: the sliver lies inside one cell.
        let grid = magnitudes(delta_limit(&base, Param::Alpha, 1.0));
        let h1 = |m: f64| invariants(&perturbed(&base, Param::Alpha, m).unwrap(), x)[0];
        assert!(grid.iter().all(|&m| h1(m) < 0.0));
        let m = parameter_margin(&base, x, Param::Alpha);
        assert!(
            m > 0.0 && (m - (peak / 1.2 - 1.0)).abs() < 1e-4,
            "{m} vs {}",
            peak / 1.2 - 1.0
        );
        // Within the rounding of h1 at its zero (about 6e-11 in delta here: the slope of h1
        // at the sliver's edge is small) the label may flicker; outside it, it does not.
        let before = perturbed(&base, Param::Alpha, m * (1.0 - 1e-9)).unwrap();
        let after = perturbed(&base, Param::Alpha, m * (1.0 + 1e-9)).unwrap();
        assert_eq!(Basin::analytic(&before, x), Basin::T);
        assert_eq!(Basin::analytic(&after, x), Basin::GammaR);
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

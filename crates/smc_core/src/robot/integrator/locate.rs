//! The first event on an accepted step (the *locate* part of the stepper).
//!
//! Most event functions are affine in one component of the state
//! ([`Machine::linear`]: `side_i e1_i` and `s_i sigma_i = s_i (beta_i side_i + e2_i)`), so on
//! the step they are polynomials of degree 7 in `x = (s - t0)/h`, the dense output's
//! component under an affine map. Their roots on `[0, 1]` are isolated with a guarantee from
//! the Bernstein coefficients `g_0 ..= g_7` of the polynomial on a sub-interval
//! ([`super::super::dop853::Dense::bernstein`], split at midpoints by de Casteljau's
//! algorithm):
//! * all `g_k >= 0`: the polynomial is `>= 0` on the sub-interval (it lies in the convex hull
//!   of its coefficients), no crossing;
//! * one sign change in the sequence and `g_7 < 0`: exactly one root (Descartes' rule of signs
//!   in the Bernstein basis), a bracket;
//! * otherwise the two halves are examined, left first, down to a width of `2^-MAX_DEPTH`.
//!
//! So a pair of crossings (a short dip below zero) or a grazing crossing anywhere in the step
//! is found, whatever the step size, up to the rounding of the coefficients. The first
//! bracket is refined on the dense output to a few ulps in time by Newton's iteration with the
//! interpolant's own derivative, kept inside the bracket ([`newton_bracketed`]).
//!
//! The others, the bounds `1 -+ s_i` of a sliding axis's equivalent control `s_i` (which
//! depends on the state and on `t` through the models, the references and the disturbance),
//! are watched through the quadrature `z_i' = s_i` integrated with the state (restarted at 0
//! on every step, so its dense output's derivative `z_i'(t)`, a polynomial of degree 6, is a
//! polynomial approximation of `s_i` built from the step's 15 stage values). The error
//! control includes `z_i` with the absolute tolerance [`BOUND_TOLERANCE`] on `s_i`: a step
//! on which `s_i` varies more than its polynomial resolves is rejected and shortened, as for
//! the state itself. The roots of `1 -+ z_i'` are isolated by the same Bernstein rule, and
//! each bracket is checked on the equivalent control itself (evaluated on the dense output):
//! at its ends and, when both lie inside the bounds, at the polynomial's lowest point; a
//! negative value is refined by the Illinois method. So a brief exit between any fixed set
//! of samples of the step is found, to the resolution of the integrator: an exit that the field's stage values do not see on an accepted step (a
//! feature of the disturbance narrower than the stages' spacing) is missed as the same
//! feature would be on a free axis's state. A bound already negative at the start of the step
//! (the field there holds `s_i`) crosses there. The earliest crossing of all is the event.

use super::super::dop853::Dense;
use super::machine::{Machine, Stop};
use super::step::Accepted;
use nalgebra::DVector;

/// Depth of the midpoint subdivision of the root isolation: sub-intervals of `2^-52` of a step
/// are below the resolution of time.
const MAX_DEPTH: u32 = 52;

/// The accuracy to which the error control resolves the equivalent control of a sliding axis
/// (through the quadrature `z_i' = s_i`, absolutely: the bounds are at `+-1`).
pub(super) const BOUND_TOLERANCE: f64 = 1e-6;

/// Bernstein coefficients of a polynomial of degree 7 on a sub-interval.
type Bernstein = [f64; 8];

/// An event located on a step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct Found {
    /// The first point past the crossing (right end of the final bracket), s.
    pub(super) t: f64,
    /// Index of the event function in [`Machine::functions`].
    pub(super) function: usize,
}

/// The first event on `step`, or `None`.
///
/// # Errors
/// The field or a model failing on the dense output.
pub(super) fn locate(
    m: &Machine<'_, '_>,
    step: &Accepted,
    lw: &mut LocateWork,
) -> Result<Option<Found>, Stop> {
    // The earliest crossing `(t, j)` of the affine functions (the lowest `j` among equal
    // times): first every function's first bracket, without refining it, with a time its
    // crossing cannot precede ([`hull_bound`]) and an estimate of it; then the brackets in
    // the order of the estimates, each refined only when that time is not past the earliest
    // crossing known, it starts before it, and its function is not clearly positive there
    // ([`beyond`]: its crossing lies past it). The brackets skipped cannot hold an earlier
    // crossing, so the event is the one of refining them all, whatever the order.
    let mut found: Option<Found> = None;
    let earlier = |t: f64, j: usize, f: Option<Found>| {
        f.is_none_or(|f| t < f.t || (t == f.t && j < f.function))
    };
    lw.brackets.clear();
    for j in 0..m.functions.len() {
        let Some((k, c, b)) = m.linear(j) else {
            continue;
        };
        let phi = |s: f64| b * (c + step.component(k, s));
        // At the step's start the dense output is its start value (up to the sign of a zero,
        // which no test below sees).
        let phi0 = b * (c + step.dense().start(k));
        let first = if phi0 < 0.0 {
            Some(First::At(step.t0))
        } else if clears(phi0, b, c, step.dense(), k) {
            None
        } else {
            let g = step.dense().bernstein(k).map(|v| b * (c + v));
            // A bracket starting at or after a crossing found (at the start of its own
            // bracket, by a function before this one) cannot hold the event.
            let limit = found.map_or(f64::INFINITY, |f| f.t);
            first_bracket(&phi, (step.t0, step.h, step.t1), g, limit)
        };
        match first {
            Some(First::At(t)) if earlier(t, j, found) => found = Some(Found { t, function: j }),
            Some(First::Between(Bracket {
                ends,
                earliest,
                estimate,
            })) => lw.brackets.push(Pending {
                ends,
                earliest,
                estimate,
                j,
                k,
                b,
                c,
            }),
            _ => {}
        }
    }
    // In the order of their estimated crossings (the first is then usually the event, and
    // the others are skipped by the tests below).
    // (At most `4 n` brackets, usually two or three: an insertion sort.)
    let b = &mut lw.brackets;
    for i in 1..b.len() {
        let mut k = i;
        while k > 0
            && b[k]
                .estimate
                .total_cmp(&b[k - 1].estimate)
                .then(b[k].j.cmp(&b[k - 1].j))
                .is_lt()
        {
            b.swap(k, k - 1);
            k -= 1;
        }
    }
    for p in &lw.brackets {
        let (ta, fa, tb, fb) = p.ends;
        if found.is_some_and(|f| p.earliest > f.t || ta >= f.t) {
            continue;
        }
        let (k, b, c) = (p.k, p.b, p.c);
        if found.is_some_and(|f| {
            f.t < tb && beyond(b * (c + step.component(k, f.t)), b, c, step.dense(), k)
        }) {
            continue;
        }
        let t = newton_bracketed(
            &|s: f64| {
                let (y, dy) = step.component_slope(k, s);
                (b * (c + y), b * dy)
            },
            ta,
            fa,
            tb,
            fb,
        );
        if earlier(t, p.j, found) {
            found = Some(Found { t, function: p.j });
        }
    }
    if m.sliding_count() > 0 {
        bounds(m, step, &mut found, lw)?;
    }
    Ok(found)
}

/// The first bracket of an event function on a step: a start where it is already negative,
/// or `(ta, phi(ta), tb, phi(tb))` with `phi(ta) >= 0 > phi(tb)`.
enum First {
    At(f64),
    Between(Bracket),
}

/// A bracket `(ta, phi(ta), tb, phi(tb))` of one crossing, a time at or before it,
/// `earliest >= ta` ([`hull_bound`]), and an estimate of it ([`polygon_crossing`]).
#[derive(Debug, Clone, Copy)]
struct Bracket {
    ends: (f64, f64, f64, f64),
    earliest: f64,
    estimate: f64,
}

/// A bracket of an affine event function `j`, `b (c + y_k)`, to refine.
#[derive(Debug, Clone, Copy)]
struct Pending {
    ends: (f64, f64, f64, f64),
    /// A time at or before the crossing ([`hull_bound`]) and an estimate of it
    /// ([`polygon_crossing`]).
    earliest: f64,
    estimate: f64,
    j: usize,
    k: usize,
    b: f64,
    c: f64,
}

/// `true` when the event function `phi = b (c + y_k)` (value `phi0 >= 0` at the start of the
/// step) stays positive on the whole step by the bound `|y_k(s) - y_k(t0)| <= S`
/// ([`super::super::dop853::Dense::spread`]): `phi0 - |b| S` exceeds the rounding of the
/// Bernstein coefficients (`1e-12 |b| (|c| + |y_k(t0)| + S)`, far above it). Every Bernstein
/// coefficient of `phi` is then positive as well (they lie within `|b| S` of `phi0`), so the
/// isolation would find nothing: the same decision at the cost of a sum of seven terms.
fn clears(phi0: f64, b: f64, c: f64, dense: &Dense, k: usize) -> bool {
    let spread = b.abs() * dense.spread(k);
    let scale = b.abs() * (c.abs() + dense.start(k).abs()) + spread;
    phi0 - spread > 1e-12 * scale
}

/// `true` when the value `phi_t = b (c + y_k(t))` at a time `t` inside a bracket (which holds
/// exactly one crossing of `phi`) is positive beyond the rounding of the dense output
/// (`1e-12` of the scale of [`clears`]): the crossing, and every point of its refinement where
/// `phi < 0`, lies past `t`, so the bracket cannot hold a crossing before an event found at
/// `t` and is not refined.
fn beyond(phi_t: f64, b: f64, c: f64, dense: &Dense, k: usize) -> bool {
    let scale = b.abs() * (c.abs() + dense.start(k).abs() + dense.spread(k));
    phi_t > 1e-12 * scale
}

/// The first crossing from `>= 0` to `< 0` of `phi` (an event function affine in one state
/// component, on the dense output; `phi_slope` gives it with its derivative) on the step
/// `span = (t0, h, t1)` (`x = (s - t0)/h`, `x = 1` at `t1`), from the Bernstein coefficients
/// `g` of the same polynomial on the whole step: the right end of the final bracket of
/// [`newton_bracketed`], as [`locate`] refines it; `None` also when the first bracket starts
/// at or after `limit` (an earlier crossing of another function is known).
#[cfg(test)]
fn first_crossing(
    phi_slope: &impl Fn(f64) -> (f64, f64),
    span: (f64, f64, f64),
    g: Bernstein,
    limit: f64,
) -> Option<f64> {
    match first_bracket(&|s: f64| phi_slope(s).0, span, g, limit)? {
        First::At(t) => Some(t),
        First::Between(Bracket {
            ends: (ta, fa, tb, fb),
            ..
        }) => Some(newton_bracketed(phi_slope, ta, fa, tb, fb)),
    }
}

/// The first bracket of the crossings of [`first_crossing`], not refined: the first
/// sub-interval `[ta, tb]` of the isolation on which `phi` goes from `>= 0` to `< 0` (or
/// `ta` itself when `phi(ta) < 0`); `None` when there is none or it starts at or after
/// `limit`.
fn first_bracket(
    phi: &impl Fn(f64) -> f64,
    span: (f64, f64, f64),
    g: Bernstein,
    limit: f64,
) -> Option<First> {
    let (t0, h, t1) = span;
    let time = |x: f64| if x >= 1.0 { t1 } else { t0 + x * h };
    let mut result = None;
    isolate(g, 0.0, 1.0, 0, &mut |xa, xb, local| {
        let (ta, tb) = (time(xa), time(xb));
        if ta >= limit {
            return true;
        }
        let fa = phi(ta);
        if fa < 0.0 {
            result = Some(First::At(ta));
            return true;
        }
        let fb = phi(tb);
        if fb >= 0.0 {
            // A dip at the rounding level of the coefficients: not a crossing of `phi`.
            return false;
        }
        let earliest = time(xa + (xb - xa) * hull_bound(local)).max(ta);
        let estimate = time(xa + (xb - xa) * polygon_crossing(local));
        result = Some(First::Between(Bracket {
            ends: (ta, fa, tb, fb),
            earliest,
            estimate,
        }));
        true
    });
    result
}

/// Where the control polygon `(k/7, g_k)` of the Bernstein coefficients `g` (`g_0 >= 0`)
/// first goes below 0, in `[0, 1]`: an estimate of the polynomial's first crossing (1 when it
/// does not).
fn polygon_crossing(g: &Bernstein) -> f64 {
    for k in 1..8 {
        if g[k] < 0.0 {
            let (a, b) = (g[k - 1], g[k]);
            let frac = if a > 0.0 { a / (a - b) } else { 0.0 };
            return ((k - 1) as f64 + frac) / 7.0;
        }
    }
    1.0
}

/// A lower bound `x_lo` in `[0, 1]` of the roots on `[0, 1]` of the polynomial with Bernstein
/// coefficients `g` (`g_0 >= 0`), by Bezier clipping: the polynomial lies in the convex hull
/// of its control points `(k/7, g_k)`, so above the line from `(0, g_0)` with the lowest slope
/// to a control point, `min_k 7 (g_k - g_0)/k`, which crosses 0 at `x_lo`. The line's start is
/// first lowered by `1e-12` of the coefficients' largest size (far above their rounding, as
/// in [`clears`]), so that the bound holds for the polynomial they round; 0 when that leaves
/// it at or below 0.
fn hull_bound(g: &Bernstein) -> f64 {
    // `7/k` (the slopes' scale, multiplied: the bound's margin is far above their rounding).
    const SCALE: [f64; 8] = [0.0, 7.0, 3.5, 7.0 / 3.0, 1.75, 1.4, 7.0 / 6.0, 1.0];
    let size = g.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    let g0 = g[0] - 1e-12 * size;
    if g0 <= 0.0 {
        return 0.0;
    }
    let mut steepest = 0.0f64;
    for k in 1..8 {
        steepest = steepest.max((g[0] - g[k]) * SCALE[k]);
    }
    if steepest <= 0.0 {
        1.0
    } else {
        (g0 / steepest).min(1.0)
    }
}

/// Visits, left to right, sub-intervals `[xa, xb]` of `[xa, xb]` on each of which the
/// polynomial with Bernstein coefficients `g` has exactly one root, going from `>= 0` to `< 0`
/// (or, at a width of `2^-MAX_DEPTH`, goes from `>= 0` to `< 0` at all), until `bracket`
/// accepts one; returns whether one was accepted. A root where the polynomial only touches
/// zero, or rises through it, is no crossing.
fn isolate(
    g: Bernstein,
    xa: f64,
    xb: f64,
    depth: u32,
    bracket: &mut impl FnMut(f64, f64, &Bernstein) -> bool,
) -> bool {
    // One pass: some coefficient not `>= 0`, some not `<= 0` (NaN counts as both).
    let (mut negative, mut positive) = (false, false);
    for v in &g {
        negative |= v.partial_cmp(&0.0).is_none_or(std::cmp::Ordering::is_lt);
        positive |= v.partial_cmp(&0.0).is_none_or(std::cmp::Ordering::is_gt);
    }
    // Below zero from the start and never above it: no crossing from a value `>= 0`.
    let stays_negative = g[0] < 0.0 && !positive;
    if !negative || stays_negative {
        return false;
    }
    let down = g[0] >= 0.0 && g[7] < 0.0;
    if depth >= MAX_DEPTH || sign_changes(&g) == 1 {
        return down && bracket(xa, xb, &g);
    }
    let (left, right) = split(&g);
    let xm = 0.5 * (xa + xb);
    isolate(left, xa, xm, depth + 1, bracket) || isolate(right, xm, xb, depth + 1, bracket)
}

/// Sign changes of a sequence, zeros skipped.
fn sign_changes(g: &Bernstein) -> usize {
    let mut last = 0.0f64;
    let mut n = 0;
    for &v in g {
        if v != 0.0 {
            if last != 0.0 && (v < 0.0) != (last < 0.0) {
                n += 1;
            }
            last = v;
        }
    }
    n
}

/// De Casteljau's algorithm at `x = 1/2`: the Bernstein coefficients of the same polynomial
/// on the two halves of the sub-interval.
fn split(g: &Bernstein) -> (Bernstein, Bernstein) {
    let mut left = [0.0; 8];
    let mut right = [0.0; 8];
    let mut w = *g;
    for r in 0..8 {
        left[r] = w[0];
        right[7 - r] = w[7 - r];
        for k in 0..7 - r {
            w[k] = 0.5 * (w[k] + w[k + 1]);
        }
    }
    (left, right)
}

/// The storage of the event search of a run, allocated once for `n` axes.
pub(super) struct LocateWork {
    /// A state on the dense output.
    y: DVector<f64>,
    /// The brackets of the affine event functions on a step (at most four functions per
    /// axis, so the storage of `4 n` is never outgrown).
    brackets: Vec<Pending>,
}

impl LocateWork {
    pub(super) fn new(n: usize) -> Self {
        Self {
            y: DVector::zeros(3 * n),
            brackets: Vec::with_capacity(4 * n),
        }
    }
}

/// The Bernstein coefficients of `1 + c z'(x)/h` on `x in [0, 1]` (degree 6, elevated to 7)
/// from those `b` of the quadrature `z` (degree 7): `z'(x) = 7 sum_k (b_(k+1) - b_k)
/// C(6, k) x^k (1-x)^(6-k)`, and the elevation `e_k = (k/7) d_(k-1) + (1 - k/7) d_k`.
fn bound_bernstein(b: &Bernstein, c: f64, h: f64) -> Bernstein {
    let mut d = [0.0; 7];
    for (k, dk) in d.iter_mut().enumerate() {
        *dk = 1.0 + c * (7.0 * (b[k + 1] - b[k]) / h);
    }
    let mut e = [0.0; 8];
    e[0] = d[0];
    e[7] = d[6];
    for k in 1..7 {
        let w = k as f64 / 7.0;
        e[k] = w * d[k - 1] + (1.0 - w) * d[k];
    }
    e
}

/// The bounds `1 -+ s_i` of the sliding axes' equivalent controls on the step: negative at
/// its start (the field there, `K_0`, holds `s_i`), or a crossing found on the derivative of
/// the quadrature `z_i' = s_i` (a polynomial of degree 6 that the error control makes
/// approximate `s_i` to `rtol`) by the Bernstein rule, and located on the equivalent control
/// itself (evaluated on the dense output) by the Illinois method; `found` becomes the
/// earliest of both.
fn bounds(
    m: &Machine<'_, '_>,
    step: &Accepted,
    found: &mut Option<Found>,
    lw: &mut LocateWork,
) -> Result<(), Stop> {
    let n = m.dof();
    let y = &mut lw.y;
    for j in 0..m.functions.len() {
        let Some((i, c)) = m.bound(j) else {
            continue;
        };
        let limit = found.map_or(f64::INFINITY, |f| f.t);
        if 1.0 + c * step.start_field()[2 * n + i] < 0.0 {
            if step.t0 < limit {
                *found = Some(Found {
                    t: step.t0,
                    function: j,
                });
            }
            continue;
        }
        let g = bound_bernstein(&step.dense().bernstein(2 * n + i), c, step.h);
        let mut one = [0.0];
        let mut phi = |s: f64| -> Result<f64, Stop> {
            step.state_into(s, y);
            m.events_into(step.field_time(s), y, &[j], &mut one)?;
            Ok(one[0])
        };
        if let Some(t) = first_bound_crossing(&mut phi, (step.t0, step.h, step.t1), g, limit)? {
            *found = Some(Found { t, function: j });
        }
    }
    Ok(())
}

/// The first crossing from `>= 0` to `< 0` of a bound `phi` (evaluated on the dense output)
/// on the step `span = (t0, h, t1)`, from the Bernstein coefficients `g` of its polynomial
/// approximation: on each bracket of the isolation (left to right, up to `limit`), `phi` is
/// evaluated at its ends and, when both are `>= 0`, at the approximation's smallest value in
/// it; a negative value brackets a root of `phi`, refined by the Illinois method.
fn first_bound_crossing(
    phi: &mut impl FnMut(f64) -> Result<f64, Stop>,
    span: (f64, f64, f64),
    g: Bernstein,
    limit: f64,
) -> Result<Option<f64>, Stop> {
    let (t0, h, t1) = span;
    let time = |x: f64| if x >= 1.0 { t1 } else { t0 + x * h };
    let mut result: Result<Option<f64>, Stop> = Ok(None);
    isolate(g, 0.0, 1.0, 0, &mut |xa, xb, _| {
        let (ta, tb) = (time(xa), time(xb));
        if ta >= limit {
            return true;
        }
        let mut attempt = || -> Result<Option<f64>, Stop> {
            let fa = phi(ta)?;
            if fa < 0.0 {
                return Ok(Some(ta));
            }
            let fb = phi(tb)?;
            if fb < 0.0 {
                return Ok(Some(illinois(phi, ta, fa, tb, fb)?));
            }
            // Both ends inside the bounds: the approximation's lowest point in between.
            let xm = lowest(&g, xa, xb);
            let tm = time(xm);
            if tm > ta && tm < tb {
                let fm = phi(tm)?;
                if fm < 0.0 {
                    return Ok(Some(illinois(phi, ta, fa, tm, fm)?));
                }
            }
            Ok(None)
        };
        match attempt() {
            Ok(None) => false,
            other => {
                result = other;
                true
            }
        }
    });
    result
}

/// The point of `[xa, xb]` where the polynomial with Bernstein coefficients `g` on `[0, 1]`
/// is smallest, among 33 equally spaced ones (de Casteljau's evaluation).
fn lowest(g: &Bernstein, xa: f64, xb: f64) -> f64 {
    let value = |x: f64| {
        let mut w = *g;
        for r in 1..8 {
            for k in 0..8 - r {
                w[k] = (1.0 - x) * w[k] + x * w[k + 1];
            }
        }
        w[0]
    };
    (0..=32)
        .map(|k| xa + (xb - xa) * f64::from(k) / 32.0)
        .min_by(|a, b| value(*a).total_cmp(&value(*b)))
        .unwrap_or(xa)
}

/// Root of `phi` on `[a, b]` with `phi(a) >= 0 > phi(b)`, where `phi_slope` gives `phi` and
/// its derivative: the right end of the final bracket (the first point past the crossing),
/// the bracket within 4 ulps, as [`illinois`] returns it.
///
/// Newton's steps `x - phi/phi'` from the regula falsi point, each evaluation shrinking the
/// bracket by its sign; a step that leaves the bracket (or a zero slope) falls back to regula
/// falsi on the bracket. Once a Newton step is below the bracket's tolerance the next point is
/// put half that tolerance past the estimate, away from the side it was on, so that the
/// bracket closes around the root (Newton converges from one side). Quadratic convergence on
/// the simple crossings of a step (about five evaluations where the Illinois iteration takes
/// fifteen); after 32 evaluations it bisects, so at most 200 evaluations end any bracket.
fn newton_bracketed(
    phi_slope: &impl Fn(f64) -> (f64, f64),
    mut a: f64,
    mut fa: f64,
    mut b: f64,
    mut fb: f64,
) -> f64 {
    let tol = |a: f64, b: f64| 4.0 * f64::EPSILON * a.abs().max(b.abs()).max(f64::MIN_POSITIVE);
    let secant = |a: f64, fa: f64, b: f64, fb: f64| {
        let c = (a * fb - b * fa) / (fb - fa);
        if c > a && c < b { c } else { 0.5 * (a + b) }
    };
    let mut x = secant(a, fa, b, fb);
    // The tolerance of the current bracket (computed once per change of it).
    let mut tol_ab = tol(a, b);
    for k in 0..200 {
        if b - a <= tol_ab {
            break;
        }
        let (f, d) = phi_slope(x);
        if f >= 0.0 {
            a = x;
            fa = f;
        } else {
            b = x;
            fb = f;
        }
        tol_ab = tol(a, b);
        let step = -f / d;
        let newton = x + step;
        x = if k >= 32 {
            0.5 * (a + b)
        } else if step.abs() <= tol_ab {
            // Converged from one side (or onto a zero): close the bracket past the estimate.
            let half = 0.5 * tol_ab;
            let past = if f >= 0.0 {
                newton + half
            } else {
                newton - half
            };
            if past > a && past < b {
                past
            } else {
                0.5 * (a + b)
            }
        } else if !(newton > a && newton < b) {
            secant(a, fa, b, fb)
        } else {
            newton
        };
    }
    b
}

/// Illinois (modified regula falsi) root of `phi` on `[a, b]` with `phi(a) >= 0 > phi(b)`;
/// returns the right end of the final bracket (the first point past the crossing), within a
/// few ulps of the root.
fn illinois<E>(
    phi: &mut impl FnMut(f64) -> Result<f64, E>,
    mut a: f64,
    mut fa: f64,
    mut b: f64,
    mut fb: f64,
) -> Result<f64, E> {
    let mut side = 0i8;
    for _ in 0..200 {
        if b - a <= 4.0 * f64::EPSILON * a.abs().max(b.abs()).max(f64::MIN_POSITIVE) {
            break;
        }
        let mut c = (a * fb - b * fa) / (fb - fa);
        if !(c > a && c < b) {
            c = 0.5 * (a + b);
        }
        let fc = phi(c)?;
        if fc >= 0.0 {
            a = c;
            fa = fc;
            if side == 1 {
                fb *= 0.5;
            }
            side = 1;
        } else {
            b = c;
            fb = fc;
            if side == -1 {
                fa *= 0.5;
            }
            side = -1;
        }
    }
    Ok(b)
}

#[cfg(test)]
mod tests {
    use super::super::Options;
    use super::super::stepper::Stepper;
    use super::*;
    use crate::robot::{AxisReference, ClosedLoop, Torsional};
    use crate::{Axis, Trajectory};

    /// One DOP853 step over `[0, 1]` of `y' = p'(t)`, `y(0) = p(0)` for a polynomial `p` of
    /// degree <= 7 (roots `roots`, leading factor `lead`, plus `shift`), whose dense output
    /// is `p` itself (checked), and the first crossing that locate finds on it.
    fn first_on_polynomial(roots: &[f64], lead: f64, shift: f64) -> Option<f64> {
        use super::super::super::dop853::Workspace;
        let p = |t: f64| lead * roots.iter().map(|r| t - r).product::<f64>() + shift;
        // p' by the product rule.
        let dp = |t: f64| {
            lead * (0..roots.len())
                .map(|i| {
                    (0..roots.len())
                        .filter(|&j| j != i)
                        .map(|j| t - roots[j])
                        .product::<f64>()
                })
                .sum::<f64>()
        };
        let mut f = |t: f64, _y: &[f64], out: &mut [f64]| -> Result<(), std::convert::Infallible> {
            out[0] = dp(t);
            Ok(())
        };
        let y0 = DVector::from_element(1, p(0.0));
        let mut f0 = DVector::zeros(1);
        f(0.0, y0.as_slice(), f0.as_mut_slice()).unwrap();
        let mut ws = Workspace::new(1);
        ws.step(&mut f, 0.0, &y0, f0.as_slice(), 1.0, (1e-10, 1e-12))
            .unwrap();
        ws.dense(&mut f, 0.0, &y0, 1.0).unwrap();
        let dense = ws.interpolant();
        for k in 0..=64 {
            let s = f64::from(k) / 64.0;
            assert!(
                (dense.component(0, s) - p(s)).abs() < 1e-14,
                "dense output at {s}"
            );
        }
        let phi_slope = |s: f64| {
            if s >= 1.0 {
                (ws.y_new()[0], dense.component_slope(0, 1.0).1)
            } else {
                dense.component_slope(0, s)
            }
        };
        let phi = |s: f64| phi_slope(s).0;
        let found = first_crossing(
            &phi_slope,
            (0.0, 1.0, 1.0),
            dense.bernstein(0),
            f64::INFINITY,
        );
        if let Some(t) = found {
            assert!(phi(t) < 0.0, "negative past the crossing");
        }
        // Every case starts and ends the step inside: its crossings are interior.
        assert!(
            phi(0.0) >= 0.0 && phi(1.0) >= 0.0,
            "a crossing at an end of the step"
        );
        found
    }

    /// The Newton refinement returns the first point past the crossing, within 4 ulps of the
    /// root and with `phi(b) < 0 <= phi` just before it, in few evaluations: a simple root, a
    /// function that rises before it falls (Newton's first steps go the wrong way), and a
    /// root on a representable point (`phi = 0` there counts as not yet crossed).
    #[test]
    fn newton_refinement_closes_the_bracket_past_the_root() {
        type PhiSlope<'a> = &'a dyn Fn(f64) -> (f64, f64);
        let cases: [(PhiSlope<'_>, f64); 3] = [
            (
                &|t: f64| {
                    (
                        (0.3 - t) * (1.0 + t * t),
                        -(1.0 + t * t) + (0.3 - t) * 2.0 * t,
                    )
                },
                0.3,
            ),
            (
                &|t: f64| {
                    let w = 1.0 + 50.0 * t * (1.0 - t);
                    ((0.7 - t) * w, -w + (0.7 - t) * 50.0 * (1.0 - 2.0 * t))
                },
                0.7,
            ),
            (&|t: f64| (0.25 - t, -1.0), 0.25),
        ];
        for (k, (phi, root)) in cases.into_iter().enumerate() {
            let calls = std::cell::Cell::new(0);
            let counted = |t: f64| {
                calls.set(calls.get() + 1);
                phi(t)
            };
            let b = newton_bracketed(&counted, 0.0, phi(0.0).0, 1.0, phi(1.0).0);
            assert!(phi(b).0 < 0.0, "case {k}: phi(b) = {}", phi(b).0);
            assert!(
                (b - root).abs() <= 4.0 * f64::EPSILON * root,
                "case {k}: {b} vs {root}"
            );
            assert!(calls.get() <= 12, "case {k}: {} evaluations", calls.get());
        }
    }

    /// A slope that misleads Newton (here far too steep: every step inside the bracket but a
    /// tiny fraction of the distance to the root) cannot stall the refinement:
    /// after 32 evaluations it bisects, and still returns the first point past the root.
    #[test]
    fn newton_refinement_bisects_when_the_slope_misleads() {
        let calls = std::cell::Cell::new(0);
        let phi = |t: f64| {
            calls.set(calls.get() + 1);
            ((0.3 - t) * (1.0 + 5.0 * t), -1e6)
        };
        let b = newton_bracketed(&phi, 0.0, 0.3, 1.0, -4.2);
        assert!(
            phi(b).0 < 0.0 && (b - 0.3).abs() <= 4.0 * f64::EPSILON * 0.3,
            "{b}"
        );
        assert!(
            calls.get() > 32 && calls.get() <= 200,
            "{} evaluations",
            calls.get()
        );
    }

    /// The cheap rejection `clears` never rejects a function with a Bernstein coefficient
    /// `<= 0` (so it makes the isolation's own decision): dense outputs of `y'' = -y` over
    /// steps of several sizes, event functions `b (c + y_k)` shifted through the range of
    /// `y_k` on the step; both outcomes occur.
    #[test]
    fn the_excursion_bound_rejects_only_what_the_bernstein_rule_rejects() {
        use super::super::super::dop853::Workspace;
        let mut f = |_t: f64, y: &[f64], out: &mut [f64]| -> Result<(), std::convert::Infallible> {
            out.copy_from_slice(&[y[1], -y[0]]);
            Ok(())
        };
        let y0 = DVector::from_row_slice(&[0.3, -0.8]);
        let mut f0 = DVector::zeros(2);
        f(0.0, y0.as_slice(), f0.as_mut_slice()).unwrap();
        let (mut cleared, mut kept) = (0, 0);
        for h in [0.01, 0.3, 1.0] {
            let mut ws = Workspace::new(2);
            ws.step(&mut f, 0.0, &y0, f0.as_slice(), h, (1e-10, 1e-12))
                .unwrap();
            ws.dense(&mut f, 0.0, &y0, h).unwrap();
            let dense = ws.interpolant();
            for k in 0..2 {
                for b in [1.0, -1.0, 2.5] {
                    for step in 0..=400 {
                        let c = -2.0 + 0.01 * f64::from(step);
                        let phi0 = b * (c + dense.component(k, 0.0));
                        if phi0 < 0.0 {
                            continue;
                        }
                        let g = dense.bernstein(k).map(|v| b * (c + v));
                        if clears(phi0, b, c, dense, k) {
                            assert!(g.iter().all(|v| *v > 0.0), "h {h} k {k} b {b} c {c}");
                            cleared += 1;
                        } else {
                            kept += 1;
                        }
                    }
                }
            }
        }
        assert!(
            cleared > 100 && kept > 100,
            "{cleared} cleared, {kept} kept"
        );
    }

    /// `t` is the root `r` of a polynomial of slope `slope` there to the accuracy of the
    /// dense output (values to ~1e-15): `|t - r| |slope| < 2e-14`.
    fn assert_root(t: f64, r: f64, slope: f64) {
        assert!((t - r).abs() * slope.abs() < 2e-14, "{t} vs {r}");
    }

    /// Two crossings 0.05 of a step apart: the first, downward one is found at its exact
    /// time.
    #[test]
    fn a_double_crossing_within_an_eighth_of_a_step_is_found() {
        let t = first_on_polynomial(&[0.53, 0.58], 1.0, 0.0).expect("crossing found");
        assert_root(t, 0.53, 0.05);
        // Two dips: the first one counts.
        let t = first_on_polynomial(&[0.2, 0.2 + 1e-3, 0.7, 0.7 + 1e-3], 1.0, 0.0).unwrap();
        assert_root(t, 0.2, 1e-3 * 0.5 * 0.501);
    }

    /// A grazing crossing: `(t - 0.3)^2 - d^2` dips below zero by `d^2 = 1e-8` on a width of
    /// `2e-4`, crossing at `0.3 - d`; lifted by `1e-12` above zero it does not cross at all.
    #[test]
    fn a_grazing_crossing_is_found_and_a_near_miss_is_not() {
        let d = 1e-4;
        let t = first_on_polynomial(&[0.3 - d, 0.3 + d], 1.0, 0.0).expect("graze found");
        assert_root(t, 0.3 - d, 2.0 * d);
        assert_eq!(first_on_polynomial(&[0.3, 0.3], 1.0, 1e-12), None);
        // A dip of width 2e-6 at the top of a degree-7 polynomial whose other roots lie past
        // the step: the first root is found.
        let roots = [0.61, 0.61 + 2e-6, 1.3, 1.4, 1.5, 1.6, 1.7];
        let t = first_on_polynomial(&roots, -1.0, 0.0).expect("crossing found");
        let slope = 2e-6 * [0.69, 0.79, 0.89, 0.99, 1.09].iter().product::<f64>();
        assert_root(t, 0.61, slope);
    }

    /// `prod_r (x - r)` in the Bernstein basis of degree 7 on `[0, 1]`, by the
    /// monomial-to-Bernstein map `b_k = sum_j C(k, j)/C(7, j) a_j`.
    fn bernstein_of_roots(roots: &[f64]) -> Bernstein {
        let mut a = [0.0f64; 8];
        a[0] = 1.0;
        for (deg, r) in roots.iter().enumerate() {
            for j in (0..=deg + 1).rev() {
                a[j] = if j > 0 { a[j - 1] } else { 0.0 } - r * a[j];
            }
        }
        let mut g = [0.0f64; 8];
        for (k, gk) in g.iter_mut().enumerate() {
            *gk = (0..=k).map(|j| binom(k, j) / binom(7, j) * a[j]).sum();
        }
        g
    }

    /// The hull bound never passes the root: `-(x - r)` times a factor positive on `[0, 1]`
    /// (roots outside it), the root `r` anywhere in `[0, 1]` (at the ends too); and it is 0
    /// where the polynomial starts on 0, 1 where it never goes down.
    #[test]
    fn hull_bound_is_at_or_before_the_root() {
        let mut tested = 0;
        for r in (0..=64).map(|k| f64::from(k) / 64.0) {
            for others in [
                vec![],
                vec![-0.5],
                vec![1.5, 2.0],
                vec![-3.0, 1.01, 4.0],
                vec![-0.01, -0.02, 1.02, 1.03, 5.0, -7.0],
            ] {
                let mut roots = vec![r];
                roots.extend(&others);
                let g = bernstein_of_roots(&roots);
                // Oriented to go from >= 0 to < 0 through `r`.
                let sign = if bernstein_value(&g, 0.0) > bernstein_value(&g, 1.0) {
                    1.0
                } else {
                    -1.0
                };
                let g = g.map(|v| sign * v);
                let lo = hull_bound(&g);
                assert!(
                    (0.0..=r).contains(&lo),
                    "r {r} others {others:?}: bound {lo}"
                );
                tested += 1;
            }
        }
        assert!(tested > 300);
        assert_eq!(
            hull_bound(&[0.0, -1.0, -1.0, -1.0, -1.0, -1.0, -1.0, -1.0]),
            0.0
        );
        assert_eq!(hull_bound(&[1.0; 8]), 1.0);
        // A line from 1 to -1 crosses at 1/2; the bound is just below.
        let line: Bernstein = std::array::from_fn(|k| 1.0 - 2.0 * k as f64 / 7.0);
        let lo = hull_bound(&line);
        assert!(lo < 0.5 && lo > 0.5 - 1e-11, "{lo}");
    }

    fn binom(n: usize, k: usize) -> f64 {
        (0..k).fold(1.0, |acc, i| acc * (n - i) as f64 / (i + 1) as f64)
    }

    fn bernstein_value(b: &Bernstein, x: f64) -> f64 {
        b.iter()
            .enumerate()
            .zip(0i32..)
            .map(|((k, bk), p)| bk * binom(7, k) * x.powi(p) * (1.0 - x).powi(7 - p))
            .sum()
    }

    /// Isolation from the Bernstein coefficients alone: a subdivision is the same polynomial
    /// on both halves, and the sign rule brackets every downward root of polynomials with
    /// known roots (even degree, positive at 0), left to right, however close the pairs.
    #[test]
    fn bernstein_subdivision_isolates_every_downward_root_in_order() {
        let g = bernstein_of_roots(&[0.1, 0.35, 0.351, 0.9]);
        let (left, right) = split(&g);
        for x in [0.0, 0.2, 0.5, 0.77, 1.0] {
            assert!((bernstein_value(&left, x) - bernstein_value(&g, 0.5 * x)).abs() < 1e-15);
            let r = bernstein_value(&right, x) - bernstein_value(&g, 0.5 + 0.5 * x);
            assert!(r.abs() < 1e-15);
        }
        for (roots, want) in [
            (vec![0.1, 0.35, 0.351, 0.9], vec![0.1, 0.351]),
            (vec![0.2, 0.2005, 0.6, 0.600_000_1], vec![0.2, 0.6]),
            (
                vec![0.05, 0.06, 0.07, 0.08, 0.55, 0.97],
                vec![0.05, 0.07, 0.55],
            ),
        ] {
            let mut brackets = Vec::new();
            isolate(bernstein_of_roots(&roots), 0.0, 1.0, 0, &mut |xa, xb, _| {
                brackets.push((xa, xb));
                false
            });
            assert_eq!(brackets.len(), want.len(), "{roots:?}: {brackets:?}");
            for ((xa, xb), r) in brackets.iter().zip(want) {
                assert!(*xa <= r && r <= *xb && xa < xb, "{r} not in [{xa}, {xb}]");
            }
        }
    }

    /// Steps a one-axis run from `(0.5, 1.5)` until a step holds an event: the located time is
    /// the exact engine's first event time, its event function is negative there and not a
    /// few ulps before (the bracket of the Illinois refinement).
    #[test]
    fn the_first_event_on_a_step_is_the_exact_one_to_a_few_ulps() {
        let plant = Torsional::new(1.0, 0.5).unwrap();
        let axis = Axis::new(0.5, 2.0, 0.5, 0.0).unwrap();
        let refs: Vec<AxisReference> = vec![Box::new(0.0)];
        let lp = ClosedLoop::new(&plant, &plant, vec![axis], refs, None).unwrap();
        let o = Options::new(5.0, 1e-12, 1e-20, 100, 10_000, vec![]).unwrap();
        let (q0, dq0) = (DVector::from_element(1, 0.5), DVector::from_element(1, 1.5));
        let mut st = Stepper::new(&lp, &q0, &dq0, &o).unwrap();
        let mut ws = crate::robot::dop853::Workspace::new(3);
        let (step, found) = loop {
            let step = st.step(&mut ws, 5.0).ok().unwrap();
            if let Some(f) = locate(&st.m, &step, &mut st.lw).ok().unwrap() {
                break (step, f);
            }
            st.t = step.t1;
            st.y = step.end_state().clone();
            st.f0.copy_from_slice(step.end_field());
        };
        let exact = Trajectory::simulate(
            axis,
            nalgebra::Vector2::new(0.5, 1.5),
            crate::Options::new(Some(5.0), None, 10).unwrap(),
        )
        .unwrap();
        let t_exact = exact.events()[1].t;
        assert!((found.t - t_exact).abs() < 1e-9, "{} vs {t_exact}", found.t);
        let g = |s: f64| st.m.events(s, &step.state(s)).ok().unwrap()[found.function];
        assert!(g(found.t) < 0.0);
        assert!(g(found.t - 8.0 * f64::EPSILON * found.t) >= 0.0);
    }

    /// A smooth force bump `d(t) = A exp(-((t - 1)/w)^2)` on a sliding axis.
    struct Bump {
        amplitude: f64,
        width: f64,
    }

    impl crate::robot::Disturbance for Bump {
        fn force(&self, t: f64) -> Result<DVector<f64>, crate::CoreError> {
            let u = (t - 1.0) / self.width;
            Ok(DVector::from_element(1, self.amplitude * (-u * u).exp()))
        }
    }

    /// A brief slide exit: the axis `(b, alpha, beta) = (0.5, 2, 0.5)` of `q'' = tau + d(t)`
    /// slides on `e2 = -beta` from `e = (1, -0.5)` with the equivalent control
    /// `s = (b beta + d(t))/alpha`, which exceeds 1 only while `d > alpha - b beta = 1.75`: a
    /// bump of height `1.75 (1 + 1e-7)` and width 0.3 s leaves `[-1, 1]` for 1.9e-4 s, from
    /// `t* = 1 - 0.3 sqrt(ln(1 + 1e-7))`, inside a step whose ends are both within the
    /// bounds; the bound's polynomial sees the exit, and it is located at `t*` to the accuracy
    /// of the state.
    #[test]
    fn a_brief_slide_exit_inside_a_step_is_found() {
        let plant = Torsional::new(1.0, 0.0).unwrap();
        let axis = Axis::new(0.5, 2.0, 0.5, 0.0).unwrap();
        let threshold = 2.0 - 0.5 * 0.5;
        let eps = 1e-7;
        let bump = Bump {
            amplitude: threshold * (1.0 + eps),
            width: 0.3,
        };
        let refs: Vec<AxisReference> = vec![Box::new(0.0)];
        let lp = ClosedLoop::new(&plant, &plant, vec![axis], refs, Some(&bump)).unwrap();
        let o = Options::new(1.9, 1e-10, 1e-12, 100, 10_000, vec![]).unwrap();
        let (q0, dq0) = (
            DVector::from_element(1, 1.0),
            DVector::from_element(1, -0.5),
        );
        let mut st = Stepper::new(&lp, &q0, &dq0, &o).unwrap();
        assert_eq!(st.m.modes(), vec![crate::Mode::SlidePlus]);
        let mut ws = crate::robot::dop853::Workspace::new(3);
        let (step, found) = loop {
            let step = st.step(&mut ws, 1.9).ok().unwrap();
            if let Some(f) = locate(&st.m, &step, &mut st.lw).ok().unwrap() {
                break (step, f);
            }
            st.t = step.t1;
            st.y.copy_from(step.end_state());
            st.f0.copy_from_slice(step.end_field());
        };
        assert_eq!(
            st.m.functions[found.function],
            (0, super::super::machine::Which::Upper)
        );
        let t_star = 1.0 - 0.3 * (1.0 + eps).ln().sqrt();
        assert!((found.t - t_star).abs() < 1e-9, "{} vs {t_star}", found.t);
        let phi = |s: f64| {
            st.m.events(step.field_time(s), &step.state(s))
                .ok()
                .unwrap()[found.function]
        };
        assert!(phi(found.t) < 0.0 && phi(found.t - 1e-7) >= 0.0);
        assert!(
            phi(step.t0) >= 0.0 && phi(step.t1) >= 0.0,
            "the exit is not inside the step [{}, {}]",
            step.t0,
            step.t1
        );
    }
}

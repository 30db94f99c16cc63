//! Exact sensitivities of a run: the derivatives of every event's `(t, x1, x2)` with respect
//! to `p = (x1(0), x2(0), b, alpha, beta, d)`, propagated event to event through the closed
//! forms of [`crate::segment`] (the project's SPEC §2-§3).
//!
//! The module reads a finished [`Trajectory`] (or a [`crate::Stepper`]'s events as they come): it
//! depends only on the event list and the engine's public functions, not on how the roots
//! were found.
//!
//! # How each event's derivative is formed
//!
//! Write `J_k = (dt_k/dp, dx_k/dp)` (a 3x6 matrix; the state is continuous at events, so
//! `dx_k/dp` is the derivative of the event point itself). On the segment that starts at
//! event `k`, the state is the flow `x(tau) = phi(tau; x_k, p)` and its derivative at a fixed
//! `tau` is `dphi = Phi dx_k + d_p phi`. On a free segment (`u = -alpha s` held,
//! `c = (d - alpha s)/b`, `w = b tau`, `h = 1 - e^{-w}`, `q2 = (w - h)/w`):
//!
//! ```text
//! dx2 = e^{-w} dx2_k + h dc - (x2_k - c) tau e^{-w} db
//! dx1 = dx1_k + (h/b) dx2_k + (w q2/b) dc - (x2_k - c) w (h - q2)/b² db
//! dc  = -(c/b) db - (s/b) dalpha + (1/b) dd
//! ```
//!
//! On a slide `x2 = -side beta` is pinned: `dx1 = dx1_k - side tau dbeta`, `dx2 = -side dbeta`.
//! The next event happens where a function `g(x, p)` vanishes: `x1` for `switch`, `axis`
//! and `slide_end`; `x2 + side beta` for `slide_start`; `V_d(x) - (alpha - |d|) tol` for
//! `settled`. The implicit function theorem gives the segment's duration derivative and
//! the event's state derivative
//!
//! ```text
//! dtau = -(grad_x g . dphi + d_p g) / (grad_x g . f(x_{k+1}))
//! dx_{k+1} = dphi + f(x_{k+1}) dtau,    dt_{k+1} = dt_k + dtau
//! ```
//!
//! with `f` the vector field of the segment that ends there (before the event). The jump of
//! the vector field at an event shows in the dense derivatives ([`Sensitivities::state_at`]):
//! just after event `k` they are `dx_k - f_after dt_k`, just before it `dx_k - f_before dt_k`
//! (the saltation jump `(f_before - f_after) dt_k`). The `end` event is at the fixed `t_end`:
//! `dt = 0` and `dx = dphi - f dt_k`. A `max_events` event repeats the last event's.
//!
//! # Where derivatives do not exist
//!
//! The entries are NaN and the event's [`EventSensitivity::flags`] say why (bits, cumulative along the run:
//! a NaN entry stays NaN in every later event):
//! * [`START_ON_SWITCHING`]: a start in `Sigma00` (`x1 = 0`, `0 < |x2| <= beta`, corners
//!   included): moving `x1(0)` to one side switches `u` at once, to the other side not, so
//!   every later event has no derivative in `x1(0)` (the `x1(0)` column is NaN after the
//!   start). A start on a sliding line is differentiable (the line attracts from both sides).
//! * [`START_AT_REST`]: a start at the origin: the `x1(0)` and `x2(0)` columns are NaN after
//!   the start (the oscillation of a nearby start has no limit direction); the parameter
//!   columns are 0 (the origin is the equilibrium for all parameters).
//! * [`GRAZING`]: an event reached with zero rate of its defining function (a crossing of
//!   `x1 = 0` at `x2 = 0`, a settling instant where `V_d` is stationary).
//! * [`CORNER`]: a crossing of `x1 = 0` exactly at `|x2| = beta` from outside `Sigma00` (the
//!   boundary between a slide and a direct arrival, a basin boundary of SPEC §4).
//! * [`SETTLE_D_ZERO`]: a `settled` event with `d = 0`: the threshold `(alpha - |d|) tol` has
//!   no derivative in `d` there, so the `d` column is NaN.
//! * [`COINCIDENT`]: the terminal instant coincides with another event (the horizon at an
//!   event time, the settling instant at a crossing, a start exactly on the threshold).
//! * [`START_ON_SLIDING_LINE`] (batch outcome gradients only): a start on a sliding line;
//!   the time to cruise (0) and the cruise duration have a kink in `x2(0)` and `beta`.

use crate::axis::Axis;
use crate::batch::{self, BatchInputs, Column, OnInvalid, OutputSlices, RunOptions, Tails};
use crate::cancel::{Cancel, NEVER, Ran};
use crate::engine::{Options, Stepper, successor};
use crate::error::CoreError;
use crate::memory::{ARRAY_BYTES, Budget, EVENT_BYTES};
use crate::mode::{Event, EventKind, Mode};
use crate::outcome::{Outcome, OutcomeFold, RunStatus};
use crate::segment::{Free, h1, q2};
use crate::trajectory::{CANCEL_CHECK_EVENTS, Trajectory};
use nalgebra::{SVector, Vector2};

/// Number of differentiation parameters `(x1(0), x2(0), b, alpha, beta, d)`.
pub const N_PARAMS: usize = 6;
/// Names of the parameters, in column order.
pub const PARAM_NAMES: [&str; N_PARAMS] = ["x1_0", "x2_0", "b", "alpha", "beta", "d"];
/// Column of `x1(0)`.
pub const X10: usize = 0;
/// Column of `x2(0)`.
pub const X20: usize = 1;
/// Column of `b`.
pub const B: usize = 2;
/// Column of `alpha`.
pub const ALPHA: usize = 3;
/// Column of `beta`.
pub const BETA: usize = 4;
/// Column of `d`.
pub const D: usize = 5;

/// A row of derivatives with respect to the six parameters.
pub type Grad = SVector<f64, N_PARAMS>;

/// Flag: a start in `Sigma00`; no derivative in `x1(0)` after the start.
pub const START_ON_SWITCHING: u8 = 1;
/// Flag: a start at the origin; no derivative in `x1(0)`, `x2(0)` after the start.
pub const START_AT_REST: u8 = 2;
/// Flag: an event reached tangentially (zero rate of its defining function).
pub const GRAZING: u8 = 4;
/// Flag: a crossing exactly at a corner `(0, -+beta)` from outside `Sigma00`.
pub const CORNER: u8 = 8;
/// Flag: a settling instant with `d = 0` (no derivative of `|d|`); the `d` column is NaN.
pub const SETTLE_D_ZERO: u8 = 16;
/// Flag: the terminal instant coincides with another event.
pub const COINCIDENT: u8 = 32;
/// Flag (batch outcomes only): a start on a sliding line `x2 = -+beta`; the time to cruise
/// and the cruise duration have a kink in `x2(0)` and `beta` there, so those columns are NaN.
pub const START_ON_SLIDING_LINE: u8 = 64;
/// Flag names by bit (bit `i` is `1 << i`).
pub const FLAG_NAMES: [&str; 7] = [
    "start_on_switching",
    "start_at_rest",
    "grazing",
    "corner",
    "settle_d_zero",
    "coincident",
    "start_on_sliding_line",
];

/// The derivatives of one event's time and state (error coordinates) with respect to the six
/// parameters, and the flags explaining its NaN entries.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EventSensitivity {
    /// `dt/dp`.
    pub t: Grad,
    /// `dx1/dp` and `dx2/dp`.
    pub x: [Grad; 2],
    /// Bits of the flags above (0: every entry exists).
    pub flags: u8,
}

/// The unit row of column `j`.
fn unit(j: usize) -> Grad {
    let mut g = Grad::zeros();
    g[j] = 1.0;
    g
}

fn nan_row() -> Grad {
    Grad::repeat(f64::NAN)
}

impl EventSensitivity {
    /// The start: `t = 0` for all parameters, `x = x(0)`.
    pub fn start() -> Self {
        Self {
            t: Grad::zeros(),
            x: [unit(X10), unit(X20)],
            flags: 0,
        }
    }

    /// Every entry NaN, with `flag` added to `flags`.
    fn poisoned(flags: u8, flag: u8) -> Self {
        Self {
            t: nan_row(),
            x: [nan_row(), nan_row()],
            flags: flags | flag,
        }
    }

    /// The derivatives of the start as the first segment sees them: NaN in the columns of
    /// the initial state where the start lies on a switching boundary (module docs).
    #[must_use]
    pub fn entering_first_segment(self, x0: Vector2<f64>, beta: f64) -> Self {
        let mut s = self;
        let mut poison = |cols: &[usize], flag: u8| {
            for &j in cols {
                s.x[0][j] = f64::NAN;
                s.x[1][j] = f64::NAN;
            }
            s.flags |= flag;
        };
        if x0[0] == 0.0 && x0[1] == 0.0 {
            poison(&[X10, X20], START_AT_REST);
        } else if x0[0] == 0.0 && x0[1].abs() <= beta {
            poison(&[X10], START_ON_SWITCHING);
        }
        s
    }
}

/// `s` of `u = -alpha s` in a free mode.
fn control_sign(mode: Mode) -> f64 {
    if mode == Mode::SigmaPlus { 1.0 } else { -1.0 }
}

/// The side of the x2-axis a segment from `x` moves in: `sgn(x1)`, or `sgn(x2)` on the axis.
fn side_of(x: Vector2<f64>) -> f64 {
    if x[0] == 0.0 {
        x[1].signum()
    } else {
        x[0].signum()
    }
}

/// The flow's derivative `dphi` after `w = b tau` on the free segment from `xk` with
/// `u = -alpha s`, from the derivative `dxk` of its start (module docs).
fn free_flow(axis: &Axis, xk: Vector2<f64>, s: f64, dxk: &[Grad; 2], w: f64) -> [Grad; 2] {
    let b = axis.b();
    let c = axis.terminal_velocity(s);
    let h = h1(w);
    let e = (-w).exp();
    let q = q2(w);
    let a = xk[1] - c;
    let mut dc = Grad::zeros();
    dc[B] = -c / b;
    dc[ALPHA] = -s / b;
    dc[D] = 1.0 / b;
    let mut dx2 = dxk[1] * e + dc * h;
    dx2[B] -= a * (w / b) * e;
    let mut dx1 = dxk[0] + dxk[1] * (h / b) + dc * (w * q / b);
    dx1[B] -= a * w * (h - q) / (b * b);
    [dx1, dx2]
}

/// The settling condition `g = V_d(x) - (alpha - |d|) tol` at the settled state `xs` on a
/// segment on side `side`: `(grad_x g, d_p g)`; the `d` entry is NaN for `d = 0`. Without
/// `tol`, it is recovered as `V_d(xs)/(alpha - |d|)` (the engine sets the settled state on
/// the threshold to rounding).
fn settle_condition(
    axis: &Axis,
    xs: Vector2<f64>,
    side: f64,
    tol: Option<f64>,
) -> ([f64; 2], Grad) {
    let (alpha, d) = (axis.alpha(), axis.d());
    let tol = tol.unwrap_or_else(|| axis.lyapunov(xs) / (alpha - d.abs()));
    let mut dp = Grad::zeros();
    dp[ALPHA] = xs[0].abs() - tol;
    dp[D] = if d == 0.0 {
        f64::NAN
    } else {
        -xs[0] + d.signum() * tol
    };
    ([alpha * side - d, xs[1]], dp)
}

/// The derivatives of `next`, the event that ends the segment starting at `prev` (whose
/// derivatives are `js`): one step of the propagation of the module docs. `js` must be the
/// derivatives as the segment sees them (for the start, [`EventSensitivity::start`] passed
/// through [`EventSensitivity::entering_first_segment`]). `settle_tol` is the run's settling
/// tolerance (needed to tell a start that settles with room from one exactly on the
/// threshold; without it such a start is flagged [`COINCIDENT`]).
pub fn step(
    axis: &Axis,
    prev: &Event,
    js: &EventSensitivity,
    next: &Event,
    settle_tol: Option<f64>,
) -> EventSensitivity {
    let flags = js.flags;
    let beta = axis.beta();
    if next.kind == EventKind::MaxEvents {
        return *js;
    }
    // The derivatives at a fixed duration into the segment, and the vector field at `next.x`.
    let tau = match (prev.mode, next.kind) {
        (Mode::SlidePlus | Mode::SlideMinus, EventKind::SlideEnd) => prev.x[0].abs() / beta,
        (Mode::SlidePlus | Mode::SlideMinus, EventKind::Settled) => {
            (prev.x[0].abs() - next.x[0].abs()) / beta
        }
        _ => next.t - prev.t,
    };
    // On a free segment `w` from the velocities (full relative accuracy for the tiny
    // half-periods of the oscillation, where a difference of event times would lose it),
    // except toward the horizon, where `x2` may be close to its terminal value.
    let w = if next.kind == EventKind::End {
        axis.b() * tau
    } else {
        Free {
            x0: prev.x,
            c: axis.terminal_velocity(control_sign(prev.mode)),
            b: axis.b(),
        }
        .time_to_velocity(next.x[1])
    };
    let (dphi, f) = segment_flow(axis, prev, &js.x, w, tau, next.x);
    let with_tau = |dtau: Grad, flags: u8| moved(js, dphi, f, dtau, flags);
    match next.kind {
        EventKind::End => {
            let dtau = -js.t;
            if matches!(prev.mode, Mode::Rest) {
                return EventSensitivity {
                    t: Grad::zeros(),
                    x: dphi,
                    flags,
                };
            }
            // The horizon exactly at the segment's own end: one-sided derivatives differ.
            let (tau_c, ..) = successor(axis, prev.x, prev.mode);
            let tau = next.t - prev.t;
            if (tau_c - tau).abs() <= 4.0 * f64::EPSILON * next.t.abs() {
                return EventSensitivity::poisoned(flags, COINCIDENT);
            }
            let mut out = with_tau(dtau, flags);
            out.t = Grad::zeros();
            out
        }
        EventKind::Switch | EventKind::Axis | EventKind::SlideEnd => {
            if f[0] == 0.0 {
                return EventSensitivity::poisoned(flags, GRAZING);
            }
            let from_sigma00 = prev.x[0] == 0.0 && prev.x[1].abs() <= beta;
            if next.kind != EventKind::SlideEnd && next.x[1].abs() == beta && !from_sigma00 {
                return EventSensitivity::poisoned(flags, CORNER);
            }
            let dtau = -dphi[0] / f[0];
            let mut out = with_tau(dtau, flags);
            out.x[0] = Grad::zeros();
            out
        }
        EventKind::SlideStart => {
            let side = if next.mode == Mode::SlidePlus {
                1.0
            } else {
                -1.0
            };
            let dtau = -(dphi[1] + unit(BETA) * side) / f[1];
            let mut out = with_tau(dtau, flags);
            out.x[1] = unit(BETA) * (-side);
            out
        }
        EventKind::Settled => settled(axis, prev, js, next, (dphi, f), settle_tol),
        // Start and MaxEvents never end a segment.
        EventKind::Start | EventKind::MaxEvents => *js,
    }
}

/// The `settled` event `next` ending the segment from `prev` ([`step`]), from the flow's
/// derivative and vector field `(dphi, f)` at the settled state.
fn settled(
    axis: &Axis,
    prev: &Event,
    js: &EventSensitivity,
    next: &Event,
    (dphi, f): ([Grad; 2], [f64; 2]),
    settle_tol: Option<f64>,
) -> EventSensitivity {
    let flags = js.flags;
    if prev.mode == Mode::Rest {
        return EventSensitivity {
            t: js.t,
            x: dphi,
            flags,
        };
    }
    if next.t == prev.t && prev.kind == EventKind::Start {
        // Settled at the start: with room below the threshold nothing moves.
        let room = settle_tol
            .is_some_and(|tol| axis.lyapunov(next.x) < (axis.alpha() - axis.d().abs()) * tol);
        return if room {
            EventSensitivity {
                t: Grad::zeros(),
                x: js.x,
                flags,
            }
        } else {
            EventSensitivity::poisoned(flags, COINCIDENT)
        };
    }
    if next.x[0] == 0.0 {
        return EventSensitivity::poisoned(flags, COINCIDENT);
    }
    let (gx, gp) = settle_condition(axis, next.x, side_of(prev.x), settle_tol);
    let rate = gx[0] * f[0] + gx[1] * f[1];
    if rate == 0.0 {
        return EventSensitivity::poisoned(flags, GRAZING);
    }
    let dtau = -(dphi[0] * gx[0] + dphi[1] * gx[1] + gp) / rate;
    let flags = if axis.d() == 0.0 {
        flags | SETTLE_D_ZERO
    } else {
        flags
    };
    moved(js, dphi, f, dtau, flags)
}

/// The event reached `dtau` later (in derivative) than the segment's fixed-duration flow:
/// `dt = dt_k + dtau`, `dx = dphi + f dtau`.
fn moved(
    js: &EventSensitivity,
    dphi: [Grad; 2],
    f: [f64; 2],
    dtau: Grad,
    flags: u8,
) -> EventSensitivity {
    EventSensitivity {
        t: js.t + dtau,
        x: [dphi[0] + dtau * f[0], dphi[1] + dtau * f[1]],
        flags,
    }
}

/// Bytes per event of stored sensitivities (`size_of::<EventSensitivity>()`).
pub const SENSITIVITY_BYTES: u64 = std::mem::size_of::<EventSensitivity>() as u64;

/// Bytes per event of the sensitivity arrays the Python package makes on access: the
/// `(3, 6)` derivatives 144, their reference terms `vd`, `ad` 16, `sensitivity_flags` 1 and
/// `target_sensitivity` `(3,)` 24.
pub const SENSITIVITY_ARRAY_BYTES: u64 = 144 + 16 + 1 + 24;

/// Checks that a run of up to `max_events` events and its sensitivities fit in `budget`,
/// with the arrays made of both on access (`EVENT_BYTES + ARRAY_BYTES + SENSITIVITY_BYTES +
/// SENSITIVITY_ARRAY_BYTES` per event); returns the bytes needed.
///
/// # Errors
/// Over the budget, naming `max_events`, the bytes needed and the budget.
pub fn check_memory(max_events: u64, budget: &Budget) -> Result<u128, CoreError> {
    budget.check(
        "max_events",
        format_args!(
            "a run of up to max_events = {max_events} events with sensitivities ({} bytes \
             stored and {} for its arrays per event)",
            EVENT_BYTES + SENSITIVITY_BYTES,
            ARRAY_BYTES + SENSITIVITY_ARRAY_BYTES
        ),
        u128::from(max_events) + 2,
        EVENT_BYTES + SENSITIVITY_BYTES + ARRAY_BYTES + SENSITIVITY_ARRAY_BYTES,
    )
}

/// The sensitivities of every event of a run, `start` first.
#[derive(Debug, Clone, PartialEq)]
pub struct Sensitivities {
    events: Vec<EventSensitivity>,
}

/// Propagates along `events` (a run of `axis`, `start` first) from `first` on, pushing into
/// `out`; checks `cancel` every [`CANCEL_CHECK_EVENTS`] events and returns `false` if it was
/// set.
fn propagate(
    axis: &Axis,
    events: &[Event],
    settle_tol: Option<f64>,
    out: &mut Vec<EventSensitivity>,
    cancel: &Cancel,
) -> bool {
    let Some(first) = events.first() else {
        return true;
    };
    let start = EventSensitivity::start();
    out.push(start);
    let mut seen = start.entering_first_segment(first.x, axis.beta());
    for (k, pair) in events.windows(2).enumerate() {
        if k % CANCEL_CHECK_EVENTS == CANCEL_CHECK_EVENTS - 1 && cancel.is_cancelled() {
            return false;
        }
        let next = step(axis, &pair[0], &seen, &pair[1], settle_tol);
        out.push(next);
        seen = next;
    }
    true
}

impl Sensitivities {
    /// The sensitivities of every event of `tr`, a run with the settling tolerance
    /// `settle_tol` (module docs).
    ///
    /// ```
    /// use smc_core::sensitivity::{Sensitivities, BETA, X10};
    /// use smc_core::{Axis, Options, Trajectory};
    /// let axis = Axis::new(2.0, 5.0, 1.0, 0.0).unwrap();
    /// let opts = Options::new(Some(5.0), None, 1000).unwrap();
    /// let tr = Trajectory::simulate(axis, nalgebra::Vector2::new(3.0, 0.0), opts).unwrap();
    /// let s = Sensitivities::of(&tr, None, &smc_core::cancel::NEVER).unwrap();
    /// // [start, slide_start, slide_end, ...]: the slide lasts x1s/beta from x1s, so its end
    /// // moves with x1(0) by (dx1s/dx1(0))/beta.
    /// let (ss, se) = (&s.events()[1], &s.events()[2]);
    /// assert!((se.t[X10] - ss.t[X10] - ss.x[0][X10] / 1.0).abs() < 1e-12);
    /// assert_eq!(se.x[1][BETA], -1.0);
    /// ```
    ///
    /// Checks `cancel` every [`CANCEL_CHECK_EVENTS`] events: `None` if it was set (pass
    /// [`crate::cancel::NEVER`] for a computation that is never interrupted).
    pub fn of(tr: &Trajectory, settle_tol: Option<f64>, cancel: &Cancel) -> Option<Self> {
        let mut events = Vec::with_capacity(tr.events().len());
        propagate(tr.axis(), tr.events(), settle_tol, &mut events, cancel)
            .then_some(Self { events })
    }

    /// The derivatives of each event, in the order of the trajectory's events.
    pub fn events(&self) -> &[EventSensitivity] {
        &self.events
    }

    /// The event derivatives in absolute coordinates, one row-major 3x6 block per event
    /// (rows `t`, `x1`, `x2`), for a run of `tr` toward a reference of velocity `vd` and
    /// acceleration `ad` at the event times (columns; scalars 0 for a constant target): the
    /// absolute state at the moving event time is `e_k + (xd(t_k), vd(t_k))`, so
    /// `dx1 = de1 + vd(t_k) dt`, `dx2 = de2 + ad(t_k) dt` (the reference itself does not
    /// depend on the parameters).
    ///
    /// # Errors
    /// A column whose length is not the number of events.
    pub fn absolute(&self, vd: Column<'_>, ad: Column<'_>) -> Result<Vec<[f64; 18]>, CoreError> {
        let n = self.events.len();
        for (name, c) in [("vd", vd), ("ad", ad)] {
            if let Some(m) = c.len().filter(|&m| m != n) {
                return Err(CoreError::input(
                    name,
                    format!("must have one value per event ({n}), got {m}"),
                ));
            }
        }
        Ok(self
            .events
            .iter()
            .enumerate()
            .map(|(i, s)| {
                let rows = [s.t, s.x[0] + s.t * vd.get(i), s.x[1] + s.t * ad.get(i)];
                let mut out = [0.0; 18];
                for (r, g) in rows.iter().enumerate() {
                    out[6 * r..6 * r + 6].copy_from_slice(g.as_slice());
                }
                out
            })
            .collect())
    }

    /// [`Sensitivities::state_at`] at every time of `times`: row-major 2x6 blocks and flags.
    ///
    /// # Errors
    /// A time outside `[0, t_final]` or NaN.
    pub fn states(
        &self,
        tr: &Trajectory,
        times: &[f64],
    ) -> Result<(Vec<[f64; 12]>, Vec<u8>), CoreError> {
        let mut blocks = Vec::with_capacity(times.len());
        let mut flags = Vec::with_capacity(times.len());
        for &t in times {
            let (dx, f) = self.state_at(tr, t)?;
            let mut out = [0.0; 12];
            out[..6].copy_from_slice(dx[0].as_slice());
            out[6..].copy_from_slice(dx[1].as_slice());
            blocks.push(out);
            flags.push(f);
        }
        Ok((blocks, flags))
    }

    /// Derivatives of the state (error coordinates) of `tr` (the run these sensitivities
    /// are of) at a fixed time `t`: on the segment from event `k`,
    /// `dx(t) = dphi(t - t_k) - f(x(t)) dt_k` (right-continuous at events; at the final
    /// time, the terminal event's). Returns `(dx1/dp, dx2/dp, flags)`.
    ///
    /// # Errors
    /// `t` outside `[0, t_final]` or NaN.
    pub fn state_at(&self, tr: &Trajectory, t: f64) -> Result<([Grad; 2], u8), CoreError> {
        let k = tr.segment_index(t)?;
        if t == tr.t_final() {
            let s = &self.events[self.events.len() - 1];
            return Ok((s.x, s.flags));
        }
        let axis = tr.axis();
        let e = tr.events()[k];
        let mut js = self.events[k];
        if k == 0 {
            js = js.entering_first_segment(e.x, axis.beta());
        }
        let tau = t - e.t;
        let x = crate::engine::advance(axis, e.x, e.mode, tau);
        let (dphi, f) = segment_flow(axis, &e, &js.x, axis.b() * tau, tau, x);
        Ok(([dphi[0] - js.t * f[0], dphi[1] - js.t * f[1]], js.flags))
    }
}

/// `(dphi, f)` on the segment from event `e` (its start derivatives `dxk`) at the state `x`
/// reached after `w = b tau` (free segments) or `tau` seconds (slides): the flow's
/// derivative at a fixed duration and the segment's vector field at `x`.
fn segment_flow(
    axis: &Axis,
    e: &Event,
    dxk: &[Grad; 2],
    w: f64,
    tau: f64,
    x: Vector2<f64>,
) -> ([Grad; 2], [f64; 2]) {
    match e.mode {
        Mode::SigmaPlus | Mode::SigmaMinus => {
            let s = control_sign(e.mode);
            let c = axis.terminal_velocity(s);
            (
                free_flow(axis, e.x, s, dxk, w),
                [x[1], -axis.b() * (x[1] - c)],
            )
        }
        Mode::SlidePlus | Mode::SlideMinus => {
            let side = e.x[0].signum();
            (
                [dxk[0] - unit(BETA) * (side * tau), unit(BETA) * (-side)],
                [-side * axis.beta(), 0.0],
            )
        }
        _ => (*dxk, [0.0, 0.0]),
    }
}

/// Outcomes differentiated in a batch, in the order of their rows of gradients.
pub const OUTCOME_NAMES: [&str; 4] = [
    "time_to_cruise",
    "cruise_duration",
    "arrival_time",
    "settle_time",
];
/// Parameters of the batch gradients: the six of [`PARAM_NAMES`] and the target.
pub const BATCH_PARAM_NAMES: [&str; 7] = ["x1_0", "x2_0", "b", "alpha", "beta", "d", "target"];
/// Values per sample of the batch gradients (4 outcomes x 7 parameters, row-major).
pub const GRADIENT_STRIDE: usize = OUTCOME_NAMES.len() * BATCH_PARAM_NAMES.len();
/// Values per sample of a batch's gradient row: the [`GRADIENT_STRIDE`] gradients, then
/// each outcome's flags ([`FLAG_NAMES`] bits, why its NaN entries are NaN), as exact small
/// integers in `f64` (one row of `f64` per sample keeps the batch's single extra output).
pub const GRADIENT_ROW: usize = GRADIENT_STRIDE + OUTCOME_NAMES.len();

/// The settling instants' derivatives from the two corners `(0, -beta)` and `(0, beta)`
/// of a batch whose samples share their parameters, relative to the corner's time: the
/// sensitivities of the cached futures ([`crate::batch::Tails`]), with the corner's own
/// dependence on `beta` folded in (the tail starts at `x2 = -+beta`).
#[derive(Debug, Clone, Copy)]
pub struct TailGradients {
    from: [Option<(Grad, u8)>; 2],
}

impl TailGradients {
    /// The tails' settling derivatives of `axis` under `opts` (`None` entries where a tail
    /// does not settle).
    pub fn new(axis: Axis, opts: &RunOptions) -> Self {
        let tail = |v: f64| -> Option<(Grad, u8)> {
            let options = Options {
                max_events: opts.max_events().min(TAIL_EVENTS),
                ..opts.options()
            };
            let tr = Trajectory::simulate(axis, Vector2::new(0.0, v), options).ok()?;
            if tr.status() != EventKind::Settled {
                return None;
            }
            let s = Sensitivities::of(&tr, opts.settle_tol(), &NEVER)?;
            let last = s.events().last()?;
            let j = last.t;
            let mut g = Grad::zeros();
            for c in [B, ALPHA, D] {
                g[c] = j[c];
            }
            g[BETA] = j[BETA] + j[X20] * (v / axis.beta());
            // The tail starts at a corner, in `Sigma00`: its `x1(0)` column (NaN, flag
            // START_ON_SWITCHING) is not used, the sample's own start decides it.
            Some((g, last.flags & !START_ON_SWITCHING))
        };
        Self {
            from: [tail(-axis.beta()), tail(axis.beta())],
        }
    }
}

/// The tails' event cap: that of [`crate::batch::Tails`] (a tail cut by it is not cached).
const TAIL_EVENTS: u64 = 100_000;

/// The derivative of `|x1_s|/beta` (the cruise duration) from the slide's first state `x`
/// with derivatives `js` (a start on a sliding line: `x2(0)` and `beta` move the slide's
/// start with a kink, so those columns are NaN).
fn cruise_gradient(x: Vector2<f64>, js: &EventSensitivity, at_start: bool, beta: f64) -> Grad {
    let side = x[0].signum();
    let mut g = js.x[0] * (side / beta);
    g[BETA] -= x[0].abs() / (beta * beta);
    if at_start {
        g[X20] = f64::NAN;
        g[BETA] = f64::NAN;
    }
    g
}

/// The derivative of the arrival time when the start is already in `Sigma00` (arrival at
/// 0): moving `x1(0)` off the axis delays it with a kink (NaN, flag
/// [`START_ON_SWITCHING`]), and so do `x2(0)` and `beta` at the origin ([`START_AT_REST`])
/// and at a corner `|x2| = beta` (also [`START_ON_SLIDING_LINE`]); the others leave it at 0.
fn arrival_at_start(x: Vector2<f64>, beta: f64) -> (Grad, u8) {
    let mut g = Grad::zeros();
    g[X10] = f64::NAN;
    let mut flags = START_ON_SWITCHING;
    if x[1] == 0.0 || x[1].abs() == beta {
        g[X20] = f64::NAN;
        g[BETA] = f64::NAN;
        flags = if x[1] == 0.0 {
            START_AT_REST
        } else {
            START_ON_SWITCHING | START_ON_SLIDING_LINE
        };
    }
    (g, flags)
}

/// One sample of a batch with its outcome gradients: the [`Outcome`] of
/// [`crate::batch::run_with_tails`] and, in `grads` ([`GRADIENT_ROW`] values: row-major
/// 4x7, rows [`OUTCOME_NAMES`], columns [`BATCH_PARAM_NAMES`], then the four rows' flags), the
/// derivatives of its four outcome times (NaN where the outcome is NaN or the derivative does
/// not exist) and, per outcome, the [`FLAG_NAMES`] bits of the event that defines it (why
/// its NaN entries are NaN; 0 when the outcome itself is NaN). The target column is minus
/// the `x1(0)` one (the run depends on `x1(0) - target` only). The event sensitivities are
/// propagated only as far as an outcome still needs them.
///
/// # Errors
/// `e0` not finite.
#[allow(clippy::too_many_arguments)]
pub fn run_with_gradients(
    axis: Axis,
    e0: Vector2<f64>,
    opts: &RunOptions,
    tails: Option<(&Tails, &TailGradients)>,
    cancel: &Cancel,
    grads: &mut [f64],
) -> Result<Option<Outcome>, CoreError> {
    let beta = axis.beta();
    let mut stepper = Stepper::new(axis, e0, opts.options())?;
    let mut fold = OutcomeFold::new(beta, e0);
    let mut rows = [Grad::repeat(f64::NAN); 4];
    let mut flags = [0u8; 4];
    let mut pending_cruise = (Grad::repeat(f64::NAN), 0u8);
    let mut prev: Option<Event> = None;
    let mut js = EventSensitivity::start();
    let mut until_check = CANCEL_CHECK_EVENTS;
    let settle_tol = opts.settle_tol();
    while let Some(ev) = stepper.next_event() {
        // Past the arrival only the settling instant still needs the derivatives.
        let need = settle_tol.is_some() || fold.outcome().arrival_time.is_nan();
        if let Some(p) = prev.filter(|_| need) {
            let entering = if p.kind == EventKind::Start {
                js.entering_first_segment(p.x, beta)
            } else {
                js
            };
            js = step(&axis, &p, &entering, &ev, settle_tol);
        }
        let o = fold.outcome();
        let first_slide =
            matches!(ev.mode, Mode::SlidePlus | Mode::SlideMinus) && o.time_to_cruise.is_nan();
        if first_slide {
            let at_start = ev.kind == EventKind::Start;
            let kink = if at_start { START_ON_SLIDING_LINE } else { 0 };
            (rows[0], flags[0]) = if at_start {
                let mut g = Grad::zeros();
                g[X20] = f64::NAN;
                g[BETA] = f64::NAN;
                (g, kink)
            } else {
                (js.t, js.flags)
            };
            pending_cruise = (cruise_gradient(ev.x, &js, at_start, beta), js.flags | kink);
        }
        if ev.kind == EventKind::SlideEnd && o.cruise_duration.is_nan() {
            (rows[1], flags[1]) = pending_cruise;
        }
        if ev.x[0] == 0.0 && ev.x[1].abs() <= beta && o.arrival_time.is_nan() {
            (rows[2], flags[2]) = if ev.kind == EventKind::Start {
                arrival_at_start(ev.x, beta)
            } else {
                (js.t, js.flags)
            };
        }
        if ev.kind == EventKind::Settled {
            (rows[3], flags[3]) = (js.t, js.flags);
        }
        prev = Some(ev);
        if fold.observe(&ev) && opts.stop_at_arrival() && !ev.kind.is_terminal() {
            fold.arrived();
            break;
        }
        if let (EventKind::SlideEnd, Some((tails, tail_grads))) = (ev.kind, tails) {
            tails.finish(fold.outcome_mut(), &ev, stepper.recorded(), opts);
            if fold.outcome().status == RunStatus::Settled {
                let tail = tail_grads.from[usize::from(ev.x[1] > 0.0)];
                (rows[3], flags[3]) = tail.map_or((Grad::repeat(f64::NAN), 0), |(g, f)| {
                    (js.t + g, js.flags | f)
                });
            }
            break;
        }
        until_check -= 1;
        if until_check == 0 {
            if cancel.is_cancelled() {
                return Ok(None);
            }
            until_check = CANCEL_CHECK_EVENTS;
        }
    }
    let out = fold.finish();
    let values = [
        out.time_to_cruise,
        out.cruise_duration,
        out.arrival_time,
        out.settle_time,
    ];
    let width = BATCH_PARAM_NAMES.len();
    for (r, g) in rows.iter().enumerate() {
        let row = &mut grads[r * width..(r + 1) * width];
        if values[r].is_nan() {
            row.fill(f64::NAN);
            flags[r] = 0;
        } else {
            row[..N_PARAMS].copy_from_slice(g.as_slice());
            row[N_PARAMS] = -g[X10];
        }
    }
    for (slot, &f) in grads[GRADIENT_STRIDE..GRADIENT_ROW].iter_mut().zip(&flags) {
        *slot = f64::from(f);
    }
    Ok(Some(out))
}

/// [`crate::batch::run_into`] with the outcome gradients and flags of every sample in
/// `grads` ([`GRADIENT_ROW`] values per sample, [`run_with_gradients`]).
///
/// # Errors
/// As [`crate::batch::run_into`]; `grads` not [`GRADIENT_ROW`] values per sample.
pub fn run_into(
    inputs: &BatchInputs<'_>,
    start: usize,
    out: OutputSlices<'_>,
    grads: &mut [f64],
    opts: &RunOptions,
    on_invalid: OnInvalid,
    cancel: &Cancel,
) -> Result<Ran, CoreError> {
    let tails = Tails::new_for(inputs, opts);
    let tail_grads = match (&tails, inputs.shared_axis().ok().flatten()) {
        (Some(_), Some(axis)) if opts.settle_tol().is_some() => {
            Some(TailGradients::new(axis, opts))
        }
        _ => None,
    };
    let empty = TailGradients { from: [None; 2] };
    batch::run_into_with(
        inputs,
        start,
        out,
        Some((grads, GRADIENT_ROW)),
        on_invalid,
        cancel,
        |axis, e0, tails, row| {
            row.fill(f64::NAN);
            let both = tails.map(|t| (t, tail_grads.as_ref().unwrap_or(&empty)));
            run_with_gradients(axis, e0, opts, both, cancel, row)
        },
        tails,
    )
}

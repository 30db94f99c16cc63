//! The event-driven mode machine (SPEC §2-§4): from one event, compute the next one exactly.
//!
//! Invariants kept by every transition (tested in `tests/invariants.rs`):
//! * after `switch`, `axis` and `slide_end`, `x1 == 0.0`; after `slide_start`, `x2 == -+beta`;
//! * after `switch`, `|x2| <= beta` (the state is in `Sigma00`); after `axis`, `|x2| > beta`
//!   up to rounding, with `u` unchanged;
//! * on `slide+-` the state is exactly on its sliding line and the slide lasts `|x1|/beta`;
//! * time only increases; every call of [`Stepper::next_event`] records at most one event,
//!   and at most `max_events + 2` are ever produced.

use crate::axis::Axis;
use crate::error::{CoreError, finite_input};
use crate::mode::{Event, EventKind, Mode};
use crate::roots::{Crossing, axis_crossing, level_crossing, return_crossing};
use crate::segment::Free;
use nalgebra::Vector2;

/// Default bound on the events after the start (SPEC §2).
pub const DEFAULT_MAX_EVENTS: u64 = 1_000_000;

/// When a run stops.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Options {
    /// Horizon `t_end >= 0`, s. `None` requires `settle_tol`.
    pub(crate) t_end: Option<f64>,
    /// Certified settling tolerance `tol > 0` on `|x1|` (SPEC §4): stop at the first instant
    /// with `V_d <= (alpha - |d|) tol`.
    pub(crate) settle_tol: Option<f64>,
    /// Bound on the events after the start, the terminal one excluded (SPEC §2).
    pub(crate) max_events: u64,
}

impl Options {
    /// The horizon, s.
    pub fn t_end(&self) -> Option<f64> {
        self.t_end
    }
    /// The settling tolerance.
    pub fn settle_tol(&self) -> Option<f64> {
        self.settle_tol
    }
    /// The bound on events after the start.
    pub fn max_events(&self) -> u64 {
        self.max_events
    }

    /// Validated options.
    ///
    /// # Errors
    /// `t_end` negative or not finite, `settle_tol` not finite and positive, or both `None`.
    pub fn new(
        t_end: Option<f64>,
        settle_tol: Option<f64>,
        max_events: u64,
    ) -> Result<Self, CoreError> {
        if let Some(t) = t_end {
            finite_input("t_end", t)?;
            if t < 0.0 {
                return Err(CoreError::input(
                    "t_end",
                    format!("the horizon must be >= 0 s, got {t}"),
                ));
            }
        }
        if let Some(tol) = settle_tol {
            finite_input("settle_tol", tol)?;
            if tol <= 0.0 {
                return Err(CoreError::input(
                    "settle_tol",
                    format!("the settling tolerance must be > 0, got {tol}"),
                ));
            }
        }
        if t_end.is_none() && settle_tol.is_none() {
            return Err(CoreError::input(
                "t_end",
                "t_end=None needs a settle_tol: without a horizon only settling can stop the run \
                 (the oscillation never ends in finite time)",
            ));
        }
        Ok(Self {
            t_end,
            settle_tol,
            max_events,
        })
    }
}

/// Error-free transformation `a + b = s + e` (Knuth's TwoSum): event times are accumulated
/// in double-double so that a million events do not drift.
#[inline]
fn two_sum(a: f64, b: f64) -> (f64, f64) {
    let s = a + b;
    let bb = s - a;
    (s, (a - (s - bb)) + (b - bb))
}

/// A segment's next event before stopping conditions are applied.
#[derive(Debug, Clone, Copy)]
struct Candidate {
    /// Duration `tau` of the segment, s (infinite at rest).
    tau: f64,
    /// State at the end of the segment.
    x: Vector2<f64>,
    kind: EventKind,
    mode: Mode,
}

/// Sign of the side of the x2-axis the state moves in: `sgn(x1)`, or `sgn(x2)` on the axis.
#[inline]
fn side_of(x: Vector2<f64>) -> f64 {
    if x[0] == 0.0 {
        x[1].signum()
    } else {
        x[0].signum()
    }
}

/// `s` of `u = -alpha*s` in a free mode.
#[inline]
fn control_sign(mode: Mode) -> f64 {
    if mode == Mode::SigmaPlus { 1.0 } else { -1.0 }
}

/// How a free segment ends, before the stopping rules.
enum FreeEnd {
    /// On its sliding line (`slide_start`), as a full candidate.
    Slide(Candidate),
    /// On the axis `x1 = 0`: a `switch` if the segment moves toward `Sigma00`, else `axis`.
    Crossing(Crossing),
    /// A `switch` that was not located (only when `locate_switch` is false).
    Switch,
}

/// The end of the free segment `seg` under `u = -alpha*s` on the `side` of the x2-axis (see
/// [`next_candidate`]); with `locate_switch` false a crossing into `Sigma00` (a `switch`, whose only use for a
/// basin label is that it happens) is reported without its root refinement.
fn free_end(seg: &Free, beta: f64, side: f64, s: f64, locate_switch: bool) -> FreeEnd {
    let x = seg.x0;
    if x[0] == 0.0 && x[1].abs() <= beta {
        // On the axis inside G: the oscillation's return, always a switch.
        return if locate_switch {
            FreeEnd::Crossing(return_crossing(seg))
        } else {
            FreeEnd::Switch
        };
    }
    let v_star = -side * beta;
    let wv = seg.time_to_velocity(v_star);
    let x1v = seg.x1_at_velocity(wv, v_star);
    if x1v * side > 0.0 {
        return FreeEnd::Slide(Candidate {
            tau: wv / seg.b,
            x: Vector2::new(x1v, v_star),
            kind: EventKind::SlideStart,
            mode: if side > 0.0 {
                Mode::SlidePlus
            } else {
                Mode::SlideMinus
            },
        });
    }
    if !locate_switch && side == s {
        return FreeEnd::Switch;
    }
    if x1v == 0.0 {
        return FreeEnd::Crossing(Crossing { w: wv, x2: v_star });
    }
    // x1 moves away from the axis until x2 = 0 when x2 has the sign of `side`.
    let w0 = if x[1] * side > 0.0 {
        seg.time_to_velocity(0.0)
    } else {
        0.0
    };
    FreeEnd::Crossing(axis_crossing(seg, w0, wv, side))
}

/// Where the segment from `x` in `mode` lands, for a basin label ([`crate::batch::classify`]):
/// the decisions of [`successor`], but a `switch` (always an arrival in `Sigma00`) is not
/// located.
pub(crate) fn landing(axis: &Axis, x: Vector2<f64>, mode: Mode) -> Landing {
    let (Mode::SigmaPlus | Mode::SigmaMinus) = mode else {
        return Landing::Stays;
    };
    let s = control_sign(mode);
    let seg = Free {
        x0: x,
        c: axis.terminal_velocity(s),
        b: axis.b(),
    };
    match free_end(&seg, axis.beta(), side_of(x), s, false) {
        FreeEnd::Slide(cand) => Landing::Slide(cand.mode),
        FreeEnd::Switch => Landing::Arrival,
        FreeEnd::Crossing(cr) => Landing::Axis(Vector2::new(0.0, cr.x2)),
    }
}

/// The result of [`landing`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) enum Landing {
    /// The segment reaches the sliding line of this mode (`slide+-`).
    Slide(Mode),
    /// The segment crosses into `Sigma00` (a `switch`).
    Arrival,
    /// The segment crosses the axis outside `G` at this state, its mode unchanged.
    Axis(Vector2<f64>),
    /// Not a free segment (sliding, rest or terminal): no landing to compute.
    Stays,
}

/// The segment that starts at `x` in `mode`.
///
/// Free modes (`sigma+-`): the velocity moves monotonically toward `c`; the sliding line in
/// its way is `x2 = v* = -side*beta` (SPEC §2). If `x1` keeps its sign until `v*` is reached,
/// the next event is `slide_start`; otherwise it is the unique crossing of `x1 = 0` before it,
/// a `switch` when the crossing is toward `Sigma00` (`side == s`), an `axis` crossing otherwise.
/// From the axis inside `G` the crossing is the oscillation's return (`roots::return_crossing`).
fn next_candidate(axis: &Axis, x: Vector2<f64>, mode: Mode) -> Candidate {
    let beta = axis.beta();
    match mode {
        Mode::SlidePlus | Mode::SlideMinus => Candidate {
            tau: x[0].abs() / beta,
            x: Vector2::new(0.0, x[1]),
            kind: EventKind::SlideEnd,
            mode: if mode == Mode::SlidePlus {
                Mode::SigmaMinus
            } else {
                Mode::SigmaPlus
            },
        },
        Mode::SigmaPlus | Mode::SigmaMinus => {
            let s = control_sign(mode);
            let side = side_of(x);
            let seg = Free {
                x0: x,
                c: axis.terminal_velocity(s),
                b: axis.b(),
            };
            let crossing = match free_end(&seg, beta, side, s, true) {
                FreeEnd::Slide(cand) => return cand,
                FreeEnd::Crossing(crossing) => crossing,
                FreeEnd::Switch => unreachable!("located when asked"),
            };
            let tau = crossing.w / seg.b;
            if side == s {
                // Into Sigma00: clamp the rounding of x2 to the closed band |x2| <= beta.
                let x2c = crossing.x2.clamp(-beta, beta);
                // On the axis: u follows the sign of x2 (SPEC §2), the origin is rest.
                let mode = if x2c > 0.0 {
                    Mode::SigmaPlus
                } else if x2c < 0.0 {
                    Mode::SigmaMinus
                } else {
                    Mode::Rest
                };
                Candidate {
                    tau,
                    x: Vector2::new(0.0, x2c),
                    kind: EventKind::Switch,
                    mode,
                }
            } else {
                Candidate {
                    tau,
                    x: Vector2::new(0.0, crossing.x2),
                    kind: EventKind::Axis,
                    mode,
                }
            }
        }
        _ => Candidate {
            tau: f64::INFINITY,
            x,
            kind: EventKind::End,
            mode: Mode::Rest,
        },
    }
}

/// The next event of the segment that starts at `x` in `mode`, before stopping rules:
/// `(tau, x_next, kind, mode_next)` (`tau` infinite at rest). The engine's own transition,
/// exposed for the sensitivities, which follow the events of a run.
pub fn successor(axis: &Axis, x: Vector2<f64>, mode: Mode) -> (f64, Vector2<f64>, EventKind, Mode) {
    let c = next_candidate(axis, x, mode);
    (c.tau, c.x, c.kind, c.mode)
}

/// State after `tau` seconds of the segment that starts at `x` in `mode` (no event inside).
pub fn advance(axis: &Axis, x: Vector2<f64>, mode: Mode, tau: f64) -> Vector2<f64> {
    match mode {
        Mode::SigmaPlus | Mode::SigmaMinus => Free {
            x0: x,
            c: axis.terminal_velocity(control_sign(mode)),
            b: axis.b(),
        }
        .state(axis.b() * tau),
        Mode::SlidePlus | Mode::SlideMinus => {
            Vector2::new(x[0] - side_of(x) * axis.beta() * tau, x[1])
        }
        _ => x,
    }
}

/// Control in error coordinates on the segment in `mode` at state `x`: `-alpha*s` off the
/// sliding lines, the equivalent control `u_eq = b*x2 - d` on them and at rest (SPEC §2).
pub fn control(axis: &Axis, x: Vector2<f64>, mode: Mode) -> f64 {
    match mode {
        Mode::SigmaPlus => -axis.alpha(),
        Mode::SigmaMinus => axis.alpha(),
        _ => axis.b() * x[1] - axis.d(),
    }
}

/// Seconds into the segment (of duration `tau_e`, ending at `xe`) at which `V_d` first
/// drops to `thr`, given `V_d(x) > thr >= V_d(xe)`.
///
/// On a free segment `sgn(x1) = side` on the open segment, so with `w = b tau`
///
/// ```text
/// f(w)   = V_d - thr = x2²/2 + (alpha side - d) x1 - thr
/// f'(w)  = x2 (m - b x2)/b,             m = alpha (side - s)
/// f''(w) = (c - x2)(m - 2 b x2)/b       (x2' = c - x2, x1' = x2/b)
/// ```
///
/// solved by [`level_crossing`] (Halley). In the oscillation (`side = s`, `m = 0`) `f' = -x2²`
/// vanishes to second order where the velocity crosses 0 (`w0`, the extremum of `x1`), so
/// near it `f(w) = f(w0) - K (w - w0)³`: the bracket is cut at `w0` (known in closed form,
/// without an exponential) and the guess is the root of that cubic model through the far end,
/// `w0 + (we - w0) cbrt(f(w0)/(f(w0) - f(we)))` after `w0` and `w0 - w0 cbrt(-f(w0)/(f(0) -
/// f(w0)))` before it; elsewhere it is the secant through the ends.
fn settle_time(
    axis: &Axis,
    x: Vector2<f64>,
    mode: Mode,
    tau_e: f64,
    xe: Vector2<f64>,
    thr: f64,
) -> f64 {
    let v0 = axis.lyapunov(x) - thr;
    let ve = axis.lyapunov(xe) - thr;
    match mode {
        Mode::SigmaPlus | Mode::SigmaMinus => {
            let s = control_sign(mode);
            let side = side_of(x);
            let b = axis.b();
            let seg = Free {
                x0: x,
                c: axis.terminal_velocity(s),
                b,
            };
            let k = axis.alpha() * side - axis.d();
            let m = axis.alpha() * (side - s);
            let we = b * tau_e;
            let (lo, hi, anchor, guess) = settle_bracket(axis, &seg, side == s, (v0, ve, thr), we);
            if lo == hi {
                return lo / b;
            }
            let w = level_crossing(
                |w| {
                    let (x1, x2) = seg.position_velocity(w);
                    (
                        0.5 * x2 * x2 + k * x1 - thr,
                        x2 * (m - b * x2) / b,
                        (seg.c - x2) * (m - 2.0 * b * x2) / b,
                    )
                },
                (lo, hi),
                anchor,
                guess,
            );
            w / b
        }
        // V_d is affine along a slide, with rate -(alpha - d side) beta.
        _ => (tau_e * v0 / (v0 - ve)).clamp(0.0, tau_e),
    }
}

/// The bracket `(lo, hi)` of the settling root on `[0, we]`, the point where `f'` vanishes
/// (`w0`, or 0) and the guess of [`settle_time`] (`f(0) = v0 > 0 >= f(we) = ve`,
/// `f = V_d - thr`); `lo == hi` when the root is exactly the extremum `w0`. `oscillating`: `side = s`, so `f'` has a double zero where `x2 = 0`.
fn settle_bracket(
    axis: &Axis,
    seg: &Free,
    oscillating: bool,
    (v0, ve, thr): (f64, f64, f64),
    we: f64,
) -> (f64, f64, f64, f64) {
    let secant = (0.0, we, 0.0, we * v0 / (v0 - ve));
    if !oscillating || seg.x0[1] * seg.c >= 0.0 {
        return secant;
    }
    let w0 = seg.time_to_velocity(0.0);
    if !(w0 > 0.0 && w0 < we) {
        return secant;
    }
    let f0 = axis.lyapunov(Vector2::new(seg.x1_at_velocity(w0, 0.0), 0.0)) - thr;
    if f0 > 0.0 {
        (w0, we, w0, w0 + (we - w0) * cbrt_guess(f0 / (f0 - ve)))
    } else if f0 < 0.0 {
        (0.0, w0, w0, w0 - w0 * cbrt_guess(-f0 / (v0 - f0)))
    } else {
        (w0, w0, w0, w0)
    }
}

/// The settled event `(tau, x)` of a segment whose `V_d` drops to `thr` near `tau`: the
/// state satisfies the certificate `V_d(x) <= thr` to the last bit, however large the
/// segment's start (SPEC §2: the settled state is set on the threshold, not near it).
///
/// * On a slide `x2 = -+beta` is exact and `V_d = beta²/2 + (alpha side - d) x1` is affine in
///   `x1`, so `x1` is set from the threshold itself, `|x1| = (thr - beta²/2)/(alpha - d side)`
///   (moved toward 0 by ulps while rounding leaves `V_d` above `thr`), and the time from it,
///   `tau = (|x1_0| - |x1|)/beta`: no cancellation of `x1_0 - beta tau` when `|x1_0|` is large.
/// * On a free segment `V_d` decreases with `tau`, so `tau` is moved forward by a growing
///   number of ulps (at most to the segment's end `tau_e`, where `V_d <= thr` holds) until
///   the state computed from it satisfies the certificate.
fn settled_state(
    axis: &Axis,
    x: Vector2<f64>,
    mode: Mode,
    tau: f64,
    tau_e: f64,
    thr: f64,
) -> (f64, Vector2<f64>) {
    let v = |x: Vector2<f64>| axis.lyapunov(x);
    if tau == 0.0 && v(x) <= thr {
        return (0.0, x);
    }
    match mode {
        Mode::SlidePlus | Mode::SlideMinus => {
            let side = side_of(x);
            let slope = axis.alpha() - axis.d() * side;
            let beta = axis.beta();
            let mut mag = ((thr - 0.5 * x[1] * x[1]) / slope).clamp(0.0, x[0].abs());
            let mut xs = Vector2::new(side * mag, x[1]);
            while v(xs) > thr && mag > 0.0 {
                mag = prev_toward_zero(mag);
                xs[0] = side * mag;
            }
            ((x[0].abs() - mag) / beta, xs)
        }
        _ => {
            let mut t = tau;
            let mut xs = advance(axis, x, mode, t);
            let mut step = f64::EPSILON * t.abs().max(f64::MIN_POSITIVE);
            while v(xs) > thr && t < tau_e {
                t = (t + step).min(tau_e);
                xs = advance(axis, x, mode, t);
                step *= 2.0;
            }
            (t, xs)
        }
    }
}

/// `r^(1/3)` for normal `0 < r <= 1` to about 1e-10 relative, for a starting guess only
/// (the root is then refined by [`level_crossing`]): the bit pattern divided by 3 (Kahan's
/// trick, a few % off), then two Halley steps `y <- y (y³ + 2r)/(2y³ + r)` (cubic
/// convergence), cheaper than `f64::cbrt` (a software routine here). Any positive result is
/// a valid guess.
#[inline]
fn cbrt_guess(r: f64) -> f64 {
    let mut y = f64::from_bits(r.to_bits() / 3 + 0x2A9F_7893_782D_A1CE);
    for _ in 0..2 {
        let y3 = y * y * y;
        y *= (y3 + 2.0 * r) / (2.0 * y3 + r);
    }
    y
}

/// The largest float below a positive `v` (`v > 0`, finite).
#[inline]
fn prev_toward_zero(v: f64) -> f64 {
    f64::from_bits(v.to_bits() - 1)
}

/// Produces the events of one run, one at a time, without allocating (SPEC §2 conventions).
#[derive(Debug, Clone)]
pub struct Stepper {
    axis: Axis,
    options: Options,
    /// Settling threshold `(alpha - |d|) tol` on `V_d`.
    threshold: Option<f64>,
    t_hi: f64,
    t_lo: f64,
    x: Vector2<f64>,
    mode: Mode,
    /// Events recorded after the start (the terminal one excluded).
    count: u64,
    started: bool,
    finished: bool,
    /// The candidate of the current segment when [`Stepper::skip_switches`] computed it and
    /// stopped there (a pure function of `x` and `mode`, so `next_event` takes it as is).
    pending: Option<Candidate>,
}

impl Stepper {
    /// A run from `x0` (error coordinates) at `t = 0`.
    ///
    /// # Errors
    /// `x0` not finite.
    pub fn new(axis: Axis, x0: Vector2<f64>, options: Options) -> Result<Self, CoreError> {
        finite_input("x0", x0[0])?;
        finite_input("x0", x0[1])?;
        // -0.0 is 0.0 for the mode machine; normalise so that sign tests agree.
        let x0 = x0.map(|v| if v == 0.0 { 0.0 } else { v });
        Ok(Self {
            axis,
            options,
            threshold: options
                .settle_tol
                .map(|tol| (axis.alpha() - axis.d().abs()) * tol),
            t_hi: 0.0,
            t_lo: 0.0,
            x: x0,
            mode: Mode::at_start(x0, axis.beta()),
            count: 0,
            started: false,
            finished: false,
            pending: None,
        })
    }

    /// Number of events recorded after the start so far (terminal excluded).
    pub fn recorded(&self) -> u64 {
        self.count
    }

    fn event(&self, kind: EventKind, mode: Mode) -> Event {
        Event {
            t: self.t_hi + self.t_lo,
            x: self.x,
            kind,
            mode,
        }
    }

    /// Finishes at `tau` seconds into the current segment.
    fn finish_at(&mut self, tau: f64, x: Vector2<f64>, kind: EventKind, mode: Mode) -> Event {
        let (hi, lo) = two_sum(self.t_hi, tau);
        self.t_hi = hi;
        self.t_lo += lo;
        self.x = x;
        self.finished = true;
        self.event(kind, mode)
    }

    /// The next event, or `None` once the terminal event has been returned.
    pub fn next_event(&mut self) -> Option<Event> {
        if self.finished {
            return None;
        }
        if !self.started {
            self.started = true;
            return Some(self.event(EventKind::Start, self.mode));
        }
        let axis = self.axis;
        let cand = self
            .pending
            .take()
            .unwrap_or_else(|| next_candidate(&axis, self.x, self.mode));
        // Settling inside this segment: V_d is non-increasing, so test its end value.
        let mut settle = f64::INFINITY;
        if let Some(thr) = self.threshold {
            if axis.lyapunov(self.x) <= thr {
                settle = 0.0;
            } else if axis.lyapunov(cand.x) <= thr {
                settle = settle_time(&axis, self.x, self.mode, cand.tau, cand.x, thr);
            }
        }
        let t_now = self.t_hi + self.t_lo;
        let horizon = self
            .options
            .t_end
            .map_or(f64::INFINITY, |t_end| (t_end - self.t_hi) - self.t_lo);
        if settle.is_finite() && t_now + settle <= self.options.t_end.unwrap_or(f64::INFINITY) {
            let thr = self.threshold.unwrap_or(f64::INFINITY);
            let (settle, x) = settled_state(&axis, self.x, self.mode, settle, cand.tau, thr);
            // Re-setting the state on the threshold moves the instant by rounding only; it
            // stays within the horizon.
            let settle = settle.min(horizon.max(0.0));
            return Some(self.finish_at(settle, x, EventKind::Settled, Mode::Settled));
        }
        if cand.tau >= horizon {
            let t_end = self.options.t_end.unwrap_or(f64::INFINITY);
            let x = advance(&axis, self.x, self.mode, horizon.max(0.0));
            self.x = x;
            self.t_hi = t_end;
            self.t_lo = 0.0;
            self.finished = true;
            return Some(self.event(EventKind::End, Mode::End));
        }
        if self.count >= self.options.max_events {
            self.finished = true;
            return Some(self.event(EventKind::MaxEvents, Mode::MaxEvents));
        }
        self.take(&cand);
        Some(self.event(cand.kind, cand.mode))
    }

    /// Moves to the end of the segment `cand` (one recorded event): the time accumulated
    /// compensated (`t_hi + t_lo`, [`two_sum`]), the state and mode set. The one transition of
    /// [`Stepper::next_event`] and [`Stepper::skip_switches`], so both continue bit for bit.
    fn take(&mut self, cand: &Candidate) {
        let (hi, lo) = two_sum(self.t_hi, cand.tau);
        self.t_hi = hi;
        self.t_lo += lo;
        self.x = cand.x;
        self.mode = cand.mode;
        self.count += 1;
    }
}

impl Stepper {
    /// Takes up to `limit` `switch` events of the oscillation in `Sigma00` that no stopping
    /// rule ends, without returning them: the same transitions as [`Stepper::next_event`]
    /// (the same candidate and the same time accumulation, so the run continues bit for bit
    /// as if they had been returned), stopping before the first event that is not a plain
    /// `switch` from the axis inside `G`, or that settling, the horizon or `max_events` would
    /// end. Returns the number of switches taken (each an event with `x1 = 0`, counted by
    /// [`Stepper::recorded`]). For callers that only count the oscillation's switches.
    pub fn skip_switches(&mut self, limit: u64) -> u64 {
        if !self.started || self.finished {
            return 0;
        }
        let axis = self.axis;
        let beta = axis.beta();
        let thr = self.threshold.unwrap_or(f64::NEG_INFINITY);
        let t_end = self.options.t_end.unwrap_or(f64::INFINITY);
        if axis.lyapunov(self.x) <= thr {
            return 0;
        }
        let mut n = 0;
        // Each taken step leaves V_d(x) > thr at the new state, so only the end is tested.
        while n < limit && self.count < self.options.max_events {
            let x = self.x;
            let free = matches!(self.mode, Mode::SigmaPlus | Mode::SigmaMinus);
            if !(free && x[0] == 0.0 && x[1].abs() <= beta) {
                break;
            }
            let cand = next_candidate(&axis, x, self.mode);
            let horizon = (t_end - self.t_hi) - self.t_lo;
            if cand.kind != EventKind::Switch || axis.lyapunov(cand.x) <= thr || cand.tau >= horizon
            {
                self.pending = Some(cand);
                break;
            }
            self.take(&cand);
            n += 1;
        }
        n
    }
}

impl Iterator for Stepper {
    type Item = Event;
    fn next(&mut self) -> Option<Event> {
        self.next_event()
    }
}

#[cfg(test)]
mod tests {
    use super::cbrt_guess;

    #[test]
    fn cbrt_guess_is_close_to_the_cube_root() {
        for i in 0..=2000 {
            let r = (f64::from(i) * 5e-4).clamp(1e-300, 1.0);
            let rel = (cbrt_guess(r) / r.cbrt() - 1.0).abs();
            assert!(rel < 1e-9, "r = {r}: {rel}");
        }
        assert!(cbrt_guess(f64::MIN_POSITIVE / 4.0) > 0.0);
    }
}

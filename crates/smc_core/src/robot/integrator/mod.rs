//! The general event-driven integrator for the closed loop of [`super::control`] when it is
//! not piecewise linear (coupling, model mismatch, time-varying disturbances).
//!
//! Between events every axis has a fixed discrete state, so the vector field is smooth:
//! * a *free* axis (`sigma+`/`sigma-`) holds its relay value `s_i = +-1`;
//! * a *sliding* axis (`slide+`/`slide-`, or `rest` at `e = 0`) uses the equivalent control,
//!   solved jointly for the sliding set `S` from `e2_S' = 0`:
//!   `G_SS s_S = xd''_S - a_S - G_SN s_N` ([`super::control::Affine::equivalent`]).
//!
//! It is integrated by DOP853 ([`super::dop853`]); after each accepted step the event functions
//! below are sampled on the dense output (at eight interior points, so that a pair of
//! crossings inside one step is not missed) and the first sign change is refined by the
//! Illinois method on the dense output to a bracket of a few ulps in time. The integration
//! then restarts from the located state with the constraint of the event imposed exactly
//! (`e1_i = 0` after `switch`, `axis` and `slide_end`; `e2_i = -+beta_i` after `slide_start`).
//!
//! Event functions, positive while the discrete state holds (`side_i` is the sign of `e1_i`
//! on the current segment, `sigma_i = beta_i side_i + e2_i`):
//! * free axis: `side_i e1_i` (axis crossing: kind `switch` when `|e2_i| <= beta_i`, and `u`
//!   flips; `axis` otherwise, `u` unchanged; `rest_start` when `|e2_i| <= rest_fraction
//!   beta_i` and the joint equivalent control at the origin lies in `[-1, 1]`) and `s_i sigma_i` (sliding line reached: kind
//!   `slide_start` when the Filippov condition holds, `sigma_i' < 0` with `s_i = +1` and
//!   `> 0` with `s_i = -1` given the other axes; otherwise a transversal crossing, kind
//!   `switch`);
//! * sliding axis: `side_i e1_i` (kind `slide_end` at the corner `(0, -+beta_i)`, then
//!   `sigma-`/`sigma+` as in SPEC §2) and `1 -+ s_i` (the equivalent control leaves
//!   `[-1, 1]`: kind `slide_exit`, then the free mode of the bound reached);
//! * `rest` axis: `1 -+ s_i` only.
//!
//! Every run stops with a status: `end` at `t_end`, `max_events` (the oscillation phase of
//! each axis has ~`exp(b t/3)` switches up to `t`), `max_steps`, `step_size_underflow`,
//! `non_finite` (the state or the field stopped being finite: an exploding plant), or
//! `interrupted` (the cancellation token of [`simulate_until`], polled before every step,
//! was set).

use super::control::ClosedLoop;
use super::dop853::{self, Dense};
use crate::cancel::{Cancel, NEVER};
use crate::error::{CoreError, finite_input};
use crate::mode::Mode;
use nalgebra::DVector;

/// Sub-intervals of every accepted step on which the event functions are sampled.
const EVENT_SAMPLES: usize = 8;

/// Kinds of events of the n-DOF integrator: those of SPEC §2 per axis, plus `slide_exit` and
/// the terminal statuses of a numerical integration.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[repr(u8)]
pub enum Kind {
    /// First event, at `t = 0`.
    Start = 0,
    /// `u_i` changes sign (an axis crossing inside `G`, or a transversal crossing of a
    /// sliding line).
    Switch = 1,
    /// `e1_i` crosses 0 with `|e2_i| > beta_i`; `u_i` unchanged.
    Axis = 2,
    /// Sliding starts on axis i; `e2_i = -+beta_i` exactly.
    SlideStart = 3,
    /// A slide reaches the corner `(0, -+beta_i)`; `e1_i = 0` exactly.
    SlideEnd = 4,
    /// The equivalent control of a sliding axis leaves `[-1, 1]` (coupling or mismatch): the
    /// axis leaves the sliding line with `e1_i != 0`.
    SlideExit = 5,
    /// An axis crossing with `|e2_i| <= rest_fraction * beta_i` (a Zeno accumulation of the
    /// oscillation, which coupling can compress into finite time) where the equivalent
    /// control at the origin lies in `[-1, 1]`: the axis rests at `e = 0` (mode `rest`).
    RestStart = 6,
    /// Terminal: `t_end` reached.
    End = 7,
    /// Terminal: `max_events` events recorded after the start.
    MaxEvents = 8,
    /// Terminal: `max_steps` step attempts.
    MaxSteps = 9,
    /// Terminal: the step size fell below 10 ulps of `t`.
    StepSizeUnderflow = 10,
    /// Terminal: the state or the vector field is not finite.
    NonFinite = 11,
    /// Terminal: the cancellation token of [`simulate_until`] was set (polled before every
    /// step).
    Interrupted = 12,
}

impl Kind {
    /// All kinds, indexed by code.
    pub const ALL: [Kind; 13] = [
        Kind::Start,
        Kind::Switch,
        Kind::Axis,
        Kind::SlideStart,
        Kind::SlideEnd,
        Kind::SlideExit,
        Kind::RestStart,
        Kind::End,
        Kind::MaxEvents,
        Kind::MaxSteps,
        Kind::StepSizeUnderflow,
        Kind::NonFinite,
        Kind::Interrupted,
    ];

    /// Stable name (`"switch"`, `"slide_exit"`, `"non_finite"`, ...).
    pub fn name(self) -> &'static str {
        match self {
            Kind::Start => "start",
            Kind::Switch => "switch",
            Kind::Axis => "axis",
            Kind::SlideStart => "slide_start",
            Kind::SlideEnd => "slide_end",
            Kind::SlideExit => "slide_exit",
            Kind::RestStart => "rest_start",
            Kind::End => "end",
            Kind::MaxEvents => "max_events",
            Kind::MaxSteps => "max_steps",
            Kind::StepSizeUnderflow => "step_size_underflow",
            Kind::NonFinite => "non_finite",
            Kind::Interrupted => "interrupted",
        }
    }

    /// `true` for the statuses that end a run.
    pub fn is_terminal(self) -> bool {
        (self as u8) >= (Kind::End as u8)
    }
}

/// Integration and stopping options.
#[derive(Debug, Clone, PartialEq)]
pub struct Options {
    t_end: f64,
    rtol: f64,
    atol: f64,
    max_events: u64,
    max_steps: u64,
    samples: Vec<f64>,
    rest_fraction: f64,
}

/// Default `rest_fraction`: far below any speed the oscillation of a decoupled axis reaches
/// within a realistic event budget (its crossing speeds decay like `3 alpha/(2 b n)`).
pub const DEFAULT_REST_FRACTION: f64 = 1e-9;

impl Options {
    /// Sets the fraction of `beta_i` below which an axis crossing puts the axis at rest
    /// (kind `rest_start`; 0 disables it).
    ///
    /// # Errors
    /// `rest_fraction` not finite or outside `[0, 1)`.
    pub fn with_rest_fraction(mut self, rest_fraction: f64) -> Result<Self, CoreError> {
        if !(rest_fraction.is_finite() && (0.0..1.0).contains(&rest_fraction)) {
            return Err(CoreError::input(
                "rest_fraction",
                format!("must lie in [0, 1), got {rest_fraction}"),
            ));
        }
        self.rest_fraction = rest_fraction;
        Ok(self)
    }

    /// Validated options: horizon `t_end >= 0` s, tolerances `1e-15 <= rtol < 1`, `atol > 0`,
    /// `max_events` (events after the start, terminal excluded), `max_steps` (step attempts),
    /// and sample times, non-decreasing in `[0, t_end]`.
    ///
    /// # Errors
    /// [`CoreError::InvalidInput`] naming the argument.
    pub fn new(
        t_end: f64,
        rtol: f64,
        atol: f64,
        max_events: u64,
        max_steps: u64,
        samples: Vec<f64>,
    ) -> Result<Self, CoreError> {
        finite_input("t_end", t_end)?;
        if t_end < 0.0 {
            return Err(CoreError::input(
                "t_end",
                format!("must be >= 0 s, got {t_end}"),
            ));
        }
        if !(rtol.is_finite() && (1e-15..1.0).contains(&rtol)) {
            return Err(CoreError::input(
                "rtol",
                format!(
                    "must lie in [1e-15, 1) (below 1e-15 rounding dominates; 1 or more is no \
                     accuracy), got {rtol}"
                ),
            ));
        }
        if !(atol.is_finite() && atol > 0.0) {
            return Err(CoreError::input(
                "atol",
                format!("must be finite and > 0, got {atol}"),
            ));
        }
        if max_steps == 0 {
            return Err(CoreError::input("max_steps", "must be >= 1"));
        }
        if samples
            .iter()
            .any(|s| !(s.is_finite() && (0.0..=t_end).contains(s)))
        {
            return Err(CoreError::input(
                "samples",
                format!("sample times must be finite and lie in [0, t_end = {t_end}]"),
            ));
        }
        if samples.windows(2).any(|w| w[1] < w[0]) {
            return Err(CoreError::input(
                "samples",
                "sample times must be non-decreasing",
            ));
        }
        Ok(Self {
            t_end,
            rtol,
            atol,
            max_events,
            max_steps,
            samples,
            rest_fraction: DEFAULT_REST_FRACTION,
        })
    }
}

/// One event: time, axis (none for `start` and terminal events), kind, full state, every
/// axis's mode after the event.
#[derive(Debug, Clone, PartialEq)]
pub struct Event {
    /// Time, s.
    pub t: f64,
    /// The axis the event belongs to.
    pub axis: Option<usize>,
    /// What happened.
    pub kind: Kind,
    /// Positions `q`, (n,).
    pub q: DVector<f64>,
    /// Velocities `q'`, (n,).
    pub dq: DVector<f64>,
    /// Mode of every axis after the event.
    pub modes: Vec<Mode>,
}

/// The closed loop at a sample time (dense output).
#[derive(Debug, Clone, PartialEq)]
pub struct Sample {
    /// Time, s.
    pub t: f64,
    /// Positions `q`, (n,).
    pub q: DVector<f64>,
    /// Velocities `q'`, (n,).
    pub dq: DVector<f64>,
    /// Applied generalized forces `tau`, (n,).
    pub tau: DVector<f64>,
    /// Axis commands `u = -alpha s + b xd' + xd''` (equivalent control while sliding), (n,).
    pub u: DVector<f64>,
    /// `sigma_i = beta_i sgn(e1_i) + e2_i`, (n,).
    pub sigma: DVector<f64>,
    /// Mode of every axis.
    pub modes: Vec<Mode>,
}

/// A finished run.
#[derive(Debug, Clone, PartialEq)]
pub struct Run {
    /// Events, `start` first, one terminal event last.
    pub events: Vec<Event>,
    /// Samples at the requested times up to the final time.
    pub samples: Vec<Sample>,
    /// Accepted plus rejected steps.
    pub steps: u64,
}

impl Run {
    /// The terminal event's kind.
    pub fn status(&self) -> Kind {
        self.events[self.events.len() - 1].kind
    }
}

/// Discrete state of one axis.
#[derive(Debug, Clone, Copy, PartialEq)]
struct AxisState {
    mode: Mode,
    /// Sign of `e1` on the current segment (0 at rest).
    side: f64,
    /// Relay value of a free axis.
    s: f64,
}

impl AxisState {
    fn sliding(&self) -> bool {
        matches!(self.mode, Mode::SlidePlus | Mode::SlideMinus | Mode::Rest)
    }

    fn free(s: f64, side: f64) -> Self {
        Self {
            mode: if s > 0.0 {
                Mode::SigmaPlus
            } else {
                Mode::SigmaMinus
            },
            side,
            s,
        }
    }
}

/// Which event function of an axis.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Which {
    Cross,
    Sigma,
    Upper,
    Lower,
}

/// Why the right-hand side could not be evaluated.
enum Stop {
    NonFinite,
    Error(CoreError),
}

impl From<CoreError> for Stop {
    fn from(e: CoreError) -> Self {
        Stop::Error(e)
    }
}

struct Machine<'l, 'a> {
    lp: &'l ClosedLoop<'a>,
    n: usize,
    states: Vec<AxisState>,
    sliding: Vec<usize>,
    functions: Vec<(usize, Which)>,
    rest_fraction: f64,
}

fn split(y: &DVector<f64>, n: usize) -> (DVector<f64>, DVector<f64>) {
    (y.rows(0, n).into_owned(), y.rows(n, n).into_owned())
}

impl Machine<'_, '_> {
    /// Absolute `(q, q')` of the error state `y = (e1, e2)` at `t`.
    fn absolute(&self, t: f64, y: &DVector<f64>) -> (DVector<f64>, DVector<f64>) {
        let xd = self.lp.reference(t);
        let (e1, e2) = split(y, self.n);
        (e1 + &xd[0], e2 + &xd[1])
    }

    fn rebuild(&mut self) {
        self.sliding = (0..self.n).filter(|&i| self.states[i].sliding()).collect();
        self.functions.clear();
        for (i, st) in self.states.iter().enumerate() {
            match st.mode {
                Mode::Rest => {}
                Mode::SlidePlus | Mode::SlideMinus => self.functions.push((i, Which::Cross)),
                _ => {
                    self.functions.push((i, Which::Cross));
                    self.functions.push((i, Which::Sigma));
                }
            }
            if st.sliding() {
                self.functions.push((i, Which::Upper));
                self.functions.push((i, Which::Lower));
            }
        }
    }

    /// Relay values (free ones held, sliding ones equivalent) and the affine field.
    fn relays(
        &self,
        t: f64,
        y: &DVector<f64>,
    ) -> Result<(super::control::Affine, DVector<f64>), Stop> {
        if y.iter().any(|v| !v.is_finite()) {
            return Err(Stop::NonFinite);
        }
        let (q, dq) = self.absolute(t, y);
        let af = self.lp.affine(t, &q, &dq)?;
        let mut s = DVector::from_fn(self.n, |i, _| self.states[i].s);
        af.equivalent(&mut s, &self.sliding)?;
        Ok((af, s))
    }

    fn rhs(&self, t: f64, y: &DVector<f64>) -> Result<DVector<f64>, Stop> {
        let (af, s) = self.relays(t, y)?;
        let dde = af.acceleration(&s) - &af.xd[2];
        if dde.iter().any(|v| !v.is_finite()) {
            return Err(Stop::NonFinite);
        }
        let mut out = DVector::zeros(2 * self.n);
        out.rows_mut(0, self.n).copy_from(&y.rows(self.n, self.n));
        out.rows_mut(self.n, self.n).copy_from(&dde);
        Ok(out)
    }

    /// Values of the event functions at `(t, y)` (module docs).
    fn events(&self, t: f64, y: &DVector<f64>) -> Result<Vec<f64>, Stop> {
        let s = if self.sliding.is_empty() {
            None
        } else {
            Some(self.relays(t, y)?.1)
        };
        let axes = self.lp.axes();
        Ok(self
            .functions
            .iter()
            .map(|&(i, w)| {
                let st = self.states[i];
                let (e1, e2) = (y[i], y[self.n + i]);
                match w {
                    Which::Cross => st.side * e1,
                    Which::Sigma => st.s * (axes[i].beta() * st.side + e2),
                    Which::Upper => 1.0 - s.as_ref().map_or(0.0, |s| s[i]),
                    Which::Lower => 1.0 + s.as_ref().map_or(0.0, |s| s[i]),
                }
            })
            .collect())
    }

    fn sample(&self, t: f64, y: &DVector<f64>) -> Result<Sample, Stop> {
        let (af, s) = self.relays(t, y)?;
        let (q, dq) = self.absolute(t, y);
        let axes = self.lp.axes();
        let sigma = DVector::from_fn(self.n, |i, _| {
            let e1 = y[i];
            let sgn = if e1 > 0.0 {
                1.0
            } else if e1 < 0.0 {
                -1.0
            } else {
                0.0
            };
            axes[i].beta() * sgn + y[self.n + i]
        });
        Ok(Sample {
            t,
            u: af.command(axes, &s),
            tau: af.torque(&s),
            sigma,
            q,
            dq,
            modes: self.modes(),
        })
    }

    fn modes(&self) -> Vec<Mode> {
        self.states.iter().map(|s| s.mode).collect()
    }

    /// Puts axis `i` at rest at `e_i = 0` if the joint equivalent control there lies in
    /// `[-1, 1]` (Filippov at the origin); otherwise leaves everything unchanged.
    fn try_rest(&mut self, i: usize, t: f64, y: &mut DVector<f64>) -> Result<bool, Stop> {
        let saved = (self.states[i], y[self.n + i]);
        self.states[i] = AxisState {
            mode: Mode::Rest,
            side: 0.0,
            s: 0.0,
        };
        y[self.n + i] = 0.0;
        self.rebuild();
        let s = self.relays(t, y)?.1;
        if s[i].abs() <= 1.0 {
            return Ok(true);
        }
        (self.states[i], y[self.n + i]) = saved;
        self.rebuild();
        Ok(false)
    }

    /// Applies the event `(i, w)` at `(t, y)`: imposes its constraint on `y`, updates the
    /// discrete state and returns the kind recorded.
    fn transition(
        &mut self,
        i: usize,
        w: Which,
        t: f64,
        y: &mut DVector<f64>,
    ) -> Result<Kind, Stop> {
        let n = self.n;
        let beta = self.lp.axes()[i].beta();
        let st = self.states[i];
        let kind = match (st.sliding(), w) {
            (false, Which::Cross) => {
                y[i] = 0.0;
                let e2 = y[n + i];
                let side = -st.side;
                if self.rest_fraction > 0.0
                    && e2.abs() <= self.rest_fraction * beta
                    && self.try_rest(i, t, y)?
                {
                    Kind::RestStart
                } else if e2.abs() <= beta {
                    self.states[i] = AxisState::free(side, side);
                    Kind::Switch
                } else {
                    self.states[i] = AxisState::free(st.s, side);
                    Kind::Axis
                }
            }
            (false, _) => {
                y[n + i] = -beta * st.side;
                let (af, s) = self.relays(t, y)?;
                let rate = |si: f64| -> Result<f64, Stop> {
                    let mut s = s.clone();
                    s[i] = si;
                    af.equivalent(&mut s, &self.sliding)?;
                    Ok(af.acceleration(&s)[i] - af.xd[2][i])
                };
                if rate(1.0)? < 0.0 && rate(-1.0)? > 0.0 {
                    self.states[i] = AxisState {
                        mode: if st.side > 0.0 {
                            Mode::SlidePlus
                        } else {
                            Mode::SlideMinus
                        },
                        side: st.side,
                        s: st.s,
                    };
                    Kind::SlideStart
                } else {
                    self.states[i] = AxisState::free(-st.s, st.side);
                    Kind::Switch
                }
            }
            (true, Which::Cross) => {
                y[i] = 0.0;
                self.states[i] = AxisState::free(-st.side, -st.side);
                Kind::SlideEnd
            }
            (true, _) => {
                let s = if w == Which::Upper { 1.0 } else { -1.0 };
                self.states[i] = AxisState::free(s, st.side);
                if st.mode == Mode::Rest {
                    // From `e = 0` the axis leaves in the direction of its free acceleration
                    // `e2_i' = a_i + (G s)_i - xd''_i` at the exit (the other sliding axes
                    // on their equivalent controls).
                    self.rebuild();
                    let (af, sv) = self.relays(t, y)?;
                    let acc = af.acceleration(&sv)[i] - af.xd[2][i];
                    self.states[i].side = if acc == 0.0 { s } else { acc.signum() };
                }
                Kind::SlideExit
            }
        };
        self.rebuild();
        Ok(kind)
    }
}

/// Illinois (modified regula falsi) root of `phi` on `[a, b]` with `phi(a) >= 0 > phi(b)`;
/// returns the right end of the final bracket (the first point past the crossing), within a
/// few ulps of the root.
fn illinois(
    phi: &mut impl FnMut(f64) -> Result<f64, Stop>,
    mut a: f64,
    mut fa: f64,
    mut b: f64,
    mut fb: f64,
) -> Result<f64, Stop> {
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

/// Simulates the closed loop from `(q0, dq0)` (absolute coordinates) over `[0, t_end]`.
///
/// A step that would straddle a jump of the disturbance ends exactly on it, with its last
/// stages (FSAL, dense output, event functions at its end) evaluated at the left limit; the
/// next step starts from the force after the jump.
///
/// # Errors
/// `q0`/`dq0` of the wrong length or not finite, references not finite at `t = 0`, or a model
/// error at an accepted state (an inertia that is not symmetric positive definite, a model
/// output of the wrong shape, a singular joint equivalent-control system); an error at a
/// trial stage only rejects the step (`h *= 0.2`) and is returned if the step size then
/// underflows. An exploding or non-finite state is not an
/// error: the run stops with status `non_finite` (or `step_size_underflow`).
pub fn simulate(
    lp: &ClosedLoop<'_>,
    q0: &DVector<f64>,
    dq0: &DVector<f64>,
    options: &Options,
) -> Result<Run, CoreError> {
    simulate_until(lp, q0, dq0, options, &NEVER)
}

/// [`simulate`] that stops when `cancel` is set: the token is polled (one relaxed atomic
/// load) before every step, and once it is set the run stops at the current state (the end
/// of the last accepted step, or its event) with status `interrupted`; the events and
/// samples up to that time are kept. A step takes one DOP853 step (12 evaluations of the
/// field, plus at most a few rejected attempts) and its event search, so the run stops within
/// one step of the token being set.
///
/// # Errors
/// As [`simulate`].
#[allow(clippy::too_many_lines)]
pub fn simulate_until(
    lp: &ClosedLoop<'_>,
    q0: &DVector<f64>,
    dq0: &DVector<f64>,
    options: &Options,
    cancel: &Cancel,
) -> Result<Run, CoreError> {
    let n = lp.dof();
    for (name, v) in [("q0", q0), ("dq0", dq0)] {
        if v.len() != n {
            return Err(CoreError::input(
                name,
                format!(
                    "must have {n} entries (one per degree of freedom), got {}",
                    v.len()
                ),
            ));
        }
        if v.iter().any(|x| !x.is_finite()) {
            return Err(CoreError::input(
                name,
                format!("must be finite, got {:?}", v.as_slice()),
            ));
        }
    }
    let xd = lp.reference(0.0);
    for (what, v) in ["position", "velocity", "acceleration"].iter().zip(&xd) {
        if let Some(i) = v.iter().position(|x| !x.is_finite()) {
            return Err(CoreError::input(
                "references",
                format!("the {what} of axis {i} at t = 0 is not finite ({})", v[i]),
            ));
        }
    }
    let states = (0..n)
        .map(|i| {
            let beta = lp.axes()[i].beta();
            let e = nalgebra::Vector2::new(q0[i] - xd[0][i], dq0[i] - xd[1][i]);
            let mode = Mode::at_start(e, beta);
            let side = if e[0] != 0.0 {
                e[0].signum()
            } else if e[1] != 0.0 {
                e[1].signum()
            } else {
                0.0
            };
            let s = match mode {
                Mode::SigmaPlus => 1.0,
                Mode::SigmaMinus => -1.0,
                _ => 0.0,
            };
            AxisState { mode, side, s }
        })
        .collect();
    let mut m = Machine {
        lp,
        n,
        states,
        sliding: Vec::new(),
        functions: Vec::new(),
        rest_fraction: options.rest_fraction,
    };
    m.rebuild();
    // `q0`, `dq0` and the references at t = 0 are finite (checked above) and a non-finite
    // disturbance is an error of its own: a non-finite field comes from the models.
    let fail = |e: Stop| match e {
        Stop::Error(e) => e,
        Stop::NonFinite => CoreError::input(
            "plant",
            "the closed-loop field (from the plant and nominal models) is not finite at the \
             initial state",
        ),
    };
    // The state integrated is the error `(e1, e2) = (q - xd, q' - xd')`: the tolerances then
    // scale with the error, which is what the events depend on (near the target the
    // oscillation has amplitudes far below rtol |q|).
    let mut y = DVector::zeros(2 * n);
    y.rows_mut(0, n).copy_from(&(q0 - &xd[0]));
    y.rows_mut(n, n).copy_from(&(dq0 - &xd[1]));
    let mut t = 0.0_f64;
    let t_end = options.t_end;
    let mut events = vec![Event {
        t,
        axis: None,
        kind: Kind::Start,
        q: q0.clone(),
        dq: dq0.clone(),
        modes: m.modes(),
    }];
    let mut samples = Vec::with_capacity(options.samples.len());
    let mut next_sample = 0usize;
    while next_sample < options.samples.len() && options.samples[next_sample] <= 0.0 {
        samples.push(m.sample(0.0, &y).map_err(fail)?);
        next_sample += 1;
    }
    let mut breakpoints: Vec<f64> = lp
        .breakpoints()
        .into_iter()
        .filter(|b| b.is_finite() && *b > 0.0 && *b < t_end)
        .collect();
    breakpoints.sort_by(f64::total_cmp);
    let mut next_bp = 0usize;

    let mut f0 = m.rhs(t, &y).map_err(fail)?;
    let mut h = dop853::initial_step(
        &mut |tt, yy| m.rhs(tt, yy),
        t,
        &y,
        &f0,
        t_end,
        options.rtol,
        options.atol,
    )
    .map_err(fail)?;
    let mut recorded = 0u64;
    let mut steps = 0u64;
    let status = loop {
        if t >= t_end || t_end - t <= 10.0 * ulp(t) {
            break Kind::End;
        }
        if recorded >= options.max_events {
            break Kind::MaxEvents;
        }
        if steps >= options.max_steps {
            break Kind::MaxSteps;
        }
        if cancel.is_cancelled() {
            break Kind::Interrupted;
        }
        // A breakpoint within 10 ulps counts as reached: `t` moves onto it and the field is
        // re-evaluated with the force after the jump.
        let mut snapped = false;
        while next_bp < breakpoints.len() && breakpoints[next_bp] <= t + 10.0 * ulp(t) {
            if breakpoints[next_bp] > t {
                t = breakpoints[next_bp];
                snapped = true;
            }
            next_bp += 1;
        }
        if snapped {
            f0 = match m.rhs(t, &y) {
                Ok(f) => f,
                Err(Stop::NonFinite) => break Kind::NonFinite,
                Err(Stop::Error(e)) => return Err(e),
            };
        }
        let stop_at = breakpoints.get(next_bp).copied().unwrap_or(t_end);
        let span = stop_at - t;
        // One accepted step (or a status).
        let mut rejected = false;
        let mut last_non_finite = false;
        let mut last_error = None;
        let (attempt, h_used, clipped) = loop {
            let clipped = h >= span;
            let h_try = if clipped { span } else { h };
            if h_try < 10.0 * ulp(t) || steps >= options.max_steps {
                break (None, h_try, clipped);
            }
            steps += 1;
            // A step ending on a jump of the disturbance sees its left limit at the end.
            let left = clipped && next_bp < breakpoints.len();
            match dop853::step(
                &mut |tt, yy| m.rhs(left_limit(tt, stop_at, left), yy),
                t,
                &y,
                &f0,
                h_try,
                options.rtol,
                options.atol,
            ) {
                Ok(at) if at.error.is_finite() && at.y_new.iter().all(|v| v.is_finite()) => {
                    let fct = dop853::factor(at.error, rejected);
                    if at.error < 1.0 {
                        h = h_try * fct;
                        break (Some(at), h_try, clipped);
                    }
                    h = h_try * fct;
                    rejected = true;
                    last_non_finite = false;
                    last_error = None;
                }
                Ok(_) | Err(Stop::NonFinite) => {
                    h = h_try * 0.2;
                    rejected = true;
                    last_non_finite = true;
                    last_error = None;
                }
                // A model error at a trial stage rejects the step like a non-finite value;
                // it is reported only if no smaller step gets past it.
                Err(Stop::Error(e)) => {
                    h = h_try * 0.2;
                    rejected = true;
                    last_non_finite = false;
                    last_error = Some(e);
                }
            }
        };
        let Some(attempt) = attempt else {
            if let Some(e) = last_error {
                return Err(e);
            }
            break if steps >= options.max_steps && !last_non_finite {
                Kind::MaxSteps
            } else if last_non_finite {
                Kind::NonFinite
            } else {
                Kind::StepSizeUnderflow
            };
        };
        // A step clipped to `stop_at` ends there exactly (`t + (stop_at - t)` can fall an ulp
        // short).
        let t_new = if clipped { stop_at } else { t + h_used };
        let left = clipped && next_bp < breakpoints.len();
        let ev_t = |s: f64| left_limit(s, stop_at, left);
        let dense = match Dense::new(&mut |tt, yy| m.rhs(ev_t(tt), yy), t, &y, h_used, &attempt) {
            Ok(d) => d,
            Err(Stop::NonFinite) => break Kind::NonFinite,
            Err(Stop::Error(e)) => return Err(e),
        };
        let at = |s: f64| {
            if s >= t_new {
                attempt.y_new.clone()
            } else {
                dense.eval(s)
            }
        };
        // Event detection on the dense output.
        let mut found: Option<(f64, usize)> = None;
        let mut ta = t;
        let mut ga = match m.events(t, &y) {
            Ok(g) => g,
            Err(Stop::NonFinite) => break Kind::NonFinite,
            Err(Stop::Error(e)) => return Err(e),
        };
        let mut non_finite = false;
        for k in 1..=EVENT_SAMPLES {
            let tb = if k == EVENT_SAMPLES {
                t_new
            } else {
                t + h_used * (k as f64) / (EVENT_SAMPLES as f64)
            };
            let gb = match m.events(ev_t(tb), &at(tb)) {
                Ok(g) => g,
                Err(Stop::NonFinite) => {
                    non_finite = true;
                    break;
                }
                Err(Stop::Error(e)) => return Err(e),
            };
            for j in 0..gb.len() {
                let crossed = gb[j] < 0.0;
                if crossed {
                    let root = if ga[j] < 0.0 {
                        ta
                    } else {
                        let mut phi =
                            |s: f64| -> Result<f64, Stop> { Ok(m.events(ev_t(s), &at(s))?[j]) };
                        match illinois(&mut phi, ta, ga[j], tb, gb[j]) {
                            Ok(r) => r,
                            Err(Stop::NonFinite) => {
                                non_finite = true;
                                break;
                            }
                            Err(Stop::Error(e)) => return Err(e),
                        }
                    };
                    if found.is_none_or(|(r, _)| root < r) {
                        found = Some((root, j));
                    }
                }
            }
            if found.is_some() || non_finite {
                break;
            }
            ta = tb;
            ga = gb;
        }
        if non_finite {
            break Kind::NonFinite;
        }
        let t_stop = found.map_or(t_new, |(r, _)| r);
        while next_sample < options.samples.len() && options.samples[next_sample] <= t_stop {
            let ts = options.samples[next_sample];
            match m.sample(ts, &at(ts)) {
                Ok(s) => samples.push(s),
                Err(Stop::NonFinite) => {
                    non_finite = true;
                    break;
                }
                Err(Stop::Error(e)) => return Err(e),
            }
            next_sample += 1;
        }
        if non_finite {
            break Kind::NonFinite;
        }
        if let Some((root, j)) = found {
            let (axis, which) = m.functions[j];
            let mut ye = at(root);
            let root = ev_t(root);
            let kind = match m.transition(axis, which, root, &mut ye) {
                Ok(k) => k,
                Err(Stop::NonFinite) => break Kind::NonFinite,
                Err(Stop::Error(e)) => return Err(e),
            };
            t = root;
            y = ye;
            let (q, dq) = m.absolute(t, &y);
            events.push(Event {
                t,
                axis: Some(axis),
                kind,
                q,
                dq,
                modes: m.modes(),
            });
            recorded += 1;
            f0 = match m.rhs(t, &y) {
                Ok(f) => f,
                Err(Stop::NonFinite) => break Kind::NonFinite,
                Err(Stop::Error(e)) => return Err(e),
            };
        } else {
            t = t_new;
            y = attempt.y_new.clone();
            f0 = if breakpoints.get(next_bp).is_some_and(|b| *b <= t) {
                match m.rhs(t, &y) {
                    Ok(f) => f,
                    Err(Stop::NonFinite) => break Kind::NonFinite,
                    Err(Stop::Error(e)) => return Err(e),
                }
            } else {
                attempt.k[attempt.k.len() - 1].clone()
            };
        }
    };
    if status == Kind::End {
        // The last step may end a few ulps short of `t_end`.
        while next_sample < options.samples.len() {
            match m.sample(options.samples[next_sample], &y) {
                Ok(s) => samples.push(s),
                Err(Stop::NonFinite) => break,
                Err(Stop::Error(e)) => return Err(e),
            }
            next_sample += 1;
        }
    }
    let t_last = if status == Kind::End { t_end } else { t };
    let (q, dq) = m.absolute(t_last, &y);
    events.push(Event {
        t: if status == Kind::End { t_end } else { t },
        axis: None,
        kind: status,
        q,
        dq,
        modes: m.modes(),
    });
    Ok(Run {
        events,
        samples,
        steps,
    })
}

/// The time at which the field is evaluated for a trial time `s` of a step ending at
/// `stop_at`: `s` itself, or, when the step ends on a jump of the disturbance (`left`), at
/// most the float just below `stop_at` (the left limit of the right-continuous jump).
fn left_limit(s: f64, stop_at: f64, left: bool) -> f64 {
    if left {
        // `stop_at > 0` (breakpoints are filtered to `(0, t_end)`): the float below it.
        s.min(f64::from_bits(stop_at.to_bits() - 1))
    } else {
        s
    }
}

/// Spacing of floats at `t`.
fn ulp(t: f64) -> f64 {
    let t = t.abs();
    if t == 0.0 {
        f64::MIN_POSITIVE
    } else {
        f64::from_bits(t.to_bits() + 1) - t
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Axis;
    use crate::robot::Torsional;

    /// An axis crossing at `e2 = 0` exactly (where the joint equivalent control at the origin
    /// is 0): `rest_start` with a positive `rest_fraction`, a plain `switch` with 0.
    #[test]
    fn rest_fraction_zero_disables_the_rest_rule() {
        let plant = Torsional::new(1.0, 0.5).unwrap();
        let axis = Axis::new(0.5, 2.0, 0.5, 0.0).unwrap();
        let refs: Vec<crate::robot::AxisReference> = vec![Box::new(0.0)];
        let lp = ClosedLoop::new(&plant, &plant, vec![axis], refs, None).unwrap();
        for (fraction, want) in [(1e-9, Kind::RestStart), (0.0, Kind::Switch)] {
            let mut m = Machine {
                lp: &lp,
                n: 1,
                states: vec![AxisState::free(1.0, 1.0)],
                sliding: Vec::new(),
                functions: Vec::new(),
                rest_fraction: fraction,
            };
            m.rebuild();
            let mut y = DVector::from_row_slice(&[0.0, 0.0]);
            let kind = m.transition(0, Which::Cross, 0.0, &mut y).ok().unwrap();
            assert_eq!(kind, want, "rest_fraction {fraction}");
        }
    }
}

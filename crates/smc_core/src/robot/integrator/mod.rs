//! The general event-driven integrator for the closed loop of [`super::control`] when it is
//! not piecewise linear (coupling, model mismatch, time-varying disturbances).
//!
//! Between events every axis has a fixed discrete state, so the vector field is smooth:
//! * a *free* axis (`sigma+`/`sigma-`) holds its relay value `s_i = +-1`;
//! * a *sliding* axis (`slide+`/`slide-`, or `rest` at `e = 0`) uses the equivalent control,
//!   solved jointly for the sliding set `S` from `e2_S' = 0`:
//!   `G_SS s_S = xd''_S - a_S - G_SN s_N` ([`super::control::Affine::equivalent`]).
//!
//! It is integrated by DOP853 ([`super::dop853`], its storage allocated once per run); after
//! each accepted step the roots of the event functions below that are affine in the state
//! (`side_i e1_i`, `s_i sigma_i`: polynomials of degree 7 on the step) are isolated on the
//! dense output with a guarantee (Bernstein coefficients, Descartes' rule of signs and
//! subdivision, so that a grazing or a pair of crossings inside one step is found); the
//! bounds of a sliding axis's equivalent control are isolated the same way on the derivative
//! of the quadrature `z_i' = s_i` integrated with the state (error-controlled, `locate`) and
//! checked on the equivalent control itself; the first crossing is refined on the dense
//! output to a bracket of a few ulps in time (Newton's iteration with the interpolant's
//! derivative for the affine functions, the Illinois method for the bounds), the brackets in
//! the order of a lower bound of their crossing (Bezier clipping), so that those that cannot
//! hold the first crossing are not refined. The field is evaluated
//! without allocating (the models write into storage allocated once per run,
//! [`super::control::FieldWork`]), and an inertia matrix equal to the last one keeps its
//! checks, its Cholesky factor and `G`; constant model terms and constant references
//! ([`super::Model::constant_terms`], [`super::Model::constant_friction`],
//! [`crate::Reference::constant`]) are evaluated and checked once per run; when every term is
//! constant (both models, the references, no disturbance) the field is affine in the velocity
//! with constant coefficients, `a = a0 + A1 q'` (`ClosedLoop::velocity_affine`), and
//! with every axis free it is `e2' = k + A1 e2`, `k` fixed at each event. Event functions
//! that stay positive on a step by the bound on their component's excursion
//! ([`super::dop853::Dense::spread`]) skip the isolation (`locate`). The integration
//! then restarts from the located state with the constraint of the event imposed exactly
//! (`e1_i = 0` after `switch`, `axis` and `slide_end`; `e2_i = -+beta_i` after `slide_start`).
//!
//! The run is a *stepper* (`stepper`): a loop that takes one accepted step with error control
//! (`step`), locates the first event on its dense output (`locate`), samples the dense output
//! at the requested times up to there, and applies the event to the discrete state of the
//! axes (`machine`: the vector field, the event functions and the transition of each
//! discrete state) or accepts the step.
//!
//! Event functions, positive while the discrete state holds (`side_i` is the sign of `e1_i`
//! on the current segment, `sigma_i = beta_i side_i + e2_i`):
//! * free axis: `side_i e1_i` (axis crossing: kind `switch` when `|e2_i| <= beta_i`, and `u`
//!   flips; `axis` otherwise, `u` unchanged; `rest_start` when `|e2_i| <= rest_fraction
//!   beta_i` (an option, off by default) and the joint equivalent control at the origin lies
//!   in `[-1, 1]`) and `s_i sigma_i` (sliding line reached: the joint decision below, kind
//!   `slide_start` or `switch`);
//! * sliding axis: `side_i e1_i` (kind `slide_end` at the corner `(0, -+beta_i)`, then
//!   `sigma-`/`sigma+` as in SPEC §2) and `1 -+ s_i` (the equivalent control leaves
//!   `[-1, 1]`: kind `slide_exit`, then the free mode of the bound reached);
//! * `rest` axis: `1 -+ s_i` only.
//!
//! **Joint Filippov decision** (`filippov`): when a line is reached, the roles of that axis, of
//! any free axis on its own line at that instant and of every sliding axis are decided together
//! (each slides with `e2_i' = 0` and `s_i` in `[-1, 1]`, or is free with a relay `s_i = +-1`
//! such that `s_i e2_i' > 0`), by enumerating the `3^|C|` assignments of the candidate set `C`
//! (at most six axes). Several consistent assignments: the largest sliding set, then an event
//! `ambiguous`; none: the axis crosses (`switch`), then an event `inconsistent`. After a slide
//! exit the remaining sliding axes are decided the same way.
//!
//! **Accumulations** (`accumulation`): when the recent events repeat a pattern whose periods
//! shrink geometrically (ratio `rho <= 0.95`) and the remaining time `tau = P0 rho / (1 - rho)`
//! of the series is at most `1e-9 max(1, t)` s, every axis of the pattern is put on its limit
//! set (its origin or its line) and the roles are decided jointly there (events
//! `accumulation`); with no consistent assignment the run stops with status `unresolved`.
//!
//! Every run stops with a status: `end` at `t_end`, `max_events` (the oscillation phase of
//! each axis has ~`exp(b t/3)` switches up to `t`), `max_steps`, `step_size_underflow`,
//! `non_finite` (the state or the field stopped being finite: an exploding plant),
//! `unresolved` (above), or
//! `interrupted` (the cancellation token of [`simulate`], polled before every step, was
//! set).

mod accumulation;
mod events;
mod filippov;
mod locate;
mod machine;
mod step;
mod stepper;

use super::control::ClosedLoop;
use crate::cancel::Cancel;
use crate::error::{CoreError, finite_input};
use crate::mode::Mode;
pub use events::{Event, Events};
use nalgebra::DVector;
use stepper::Stepper;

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
    /// Terminal: the cancellation token of [`simulate`] was set (polled before every step).
    Interrupted = 12,
    /// A geometric accumulation of switchings was detected (module docs): the axis is put
    /// on its limit set (its sliding line or its origin) at the accumulation point and the
    /// sliding set is decided jointly there (one event per axis of the accumulation).
    Accumulation = 13,
    /// Several sliding sets were consistent at the previous event; the rule's choice (the
    /// largest set, module docs) was taken.
    Ambiguous = 14,
    /// No sliding set was consistent at the previous event; the fallback was taken (the axis
    /// crossed its line, the sliding axes kept sliding).
    Inconsistent = 15,
    /// Terminal: an accumulation of switchings was detected and no sliding set is consistent
    /// at its limit; the run stops there.
    Unresolved = 16,
}

impl Kind {
    /// All kinds, indexed by code.
    pub const ALL: [Kind; 17] = [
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
        Kind::Accumulation,
        Kind::Ambiguous,
        Kind::Inconsistent,
        Kind::Unresolved,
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
            Kind::Accumulation => "accumulation",
            Kind::Ambiguous => "ambiguous",
            Kind::Inconsistent => "inconsistent",
            Kind::Unresolved => "unresolved",
        }
    }

    /// `true` for the statuses that end a run.
    pub fn is_terminal(self) -> bool {
        matches!(
            self,
            Kind::End
                | Kind::MaxEvents
                | Kind::MaxSteps
                | Kind::StepSizeUnderflow
                | Kind::NonFinite
                | Kind::Interrupted
                | Kind::Unresolved
        )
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

/// Default `rest_fraction`: 0, the rest rule off. Accumulations of switchings are detected
/// and continued without it (module docs); a positive value (e.g. `1e-9`, far below any
/// speed the oscillation of a decoupled axis reaches within a realistic event budget: its
/// crossing speeds decay like `3 alpha/(2 b n)`) puts an axis at rest at the first crossing
/// slow enough.
pub const DEFAULT_REST_FRACTION: f64 = 0.0;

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
    pub events: Events,
    /// Samples at the requested times up to the final time.
    pub samples: Vec<Sample>,
    /// Accepted plus rejected steps.
    pub steps: u64,
}

impl Run {
    /// The terminal event's kind.
    pub fn status(&self) -> Kind {
        self.events.kinds()[self.events.len() - 1]
    }
}

/// Simulates the closed loop from `(q0, dq0)` (absolute coordinates) over `[0, t_end]`.
///
/// A step that would straddle a jump of the disturbance ends exactly on it, with its last
/// stages (FSAL, dense output, event functions at its end) evaluated at the left limit; the
/// next step starts from the force after the jump.
///
/// `cancel` is polled (one relaxed atomic load) before every step; once it is set the run
/// stops at the current state (the end of the last accepted step, or its event) with status
/// `interrupted`, the events and samples up to that time kept. A step takes one DOP853 step
/// (12 evaluations of the field, plus at most a few rejected attempts) and its event search,
/// so the run stops within one step of the token being set. A caller without an interrupt
/// source passes [`crate::cancel::NEVER`].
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
    cancel: &Cancel,
) -> Result<Run, CoreError> {
    Stepper::new(lp, q0, dq0, options)?.run(cancel)
}

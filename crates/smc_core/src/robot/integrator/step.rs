//! One accepted DOP853 step with error control (the *step* part of the stepper) and its dense
//! output.
//!
//! A step of size `h` from `(t, y)` is accepted when its error norm is below 1; the next size
//! is `h dop853::factor(error)`. A trial stage that is not finite, or a model error at one,
//! rejects the step with `h *= 0.2` (a model error is returned only if no smaller step gets
//! past it). A step never straddles the next breakpoint `stop_at` (a jump of the
//! disturbance) or `t_end`: it is clipped to end there exactly, and when it ends on a jump its
//! field is evaluated at the left limit ([`left_limit`]). The stages, the solution and the
//! dense output live in the run's [`Workspace`], allocated once and kept beside the stepper: an
//! accepted step borrows it (so that the stepper can be changed while the step is read).

use super::super::control::all_finite;
use super::super::dop853::{self, Dense, Workspace};
use super::Kind;
use super::machine::Stop;
use super::stepper::{Halt, Stepper};
use nalgebra::DVector;

/// An accepted step `[t0, t1]`: its end state and last stage, and its dense output.
pub(super) struct Accepted<'w> {
    /// Start of the step.
    pub(super) t0: f64,
    /// Step size used.
    pub(super) h: f64,
    /// End of the step (exactly `stop_at` for a clipped step).
    pub(super) t1: f64,
    /// Where the step was clipped to (the next breakpoint or `t_end`).
    stop_at: f64,
    /// The step ends on a jump of the disturbance: its field uses the left limit.
    ends_on_jump: bool,
    /// The stages, solution and dense output of the step.
    ws: &'w Workspace,
}

impl Accepted<'_> {
    /// The time at which the field is evaluated for a time `s` of this step
    /// ([`left_limit`]).
    pub(super) fn field_time(&self, s: f64) -> f64 {
        left_limit(s, self.stop_at, self.ends_on_jump)
    }

    /// The state at `s` in `[t0, t1]`: the dense output, and the step's solution from `t1` on.
    pub(super) fn state(&self, s: f64) -> DVector<f64> {
        let mut y = DVector::zeros(self.ws.y_new().len());
        self.state_into(s, &mut y);
        y
    }

    /// [`Accepted::state`] into `y`.
    pub(super) fn state_into(&self, s: f64, y: &mut DVector<f64>) {
        if s >= self.t1 {
            y.copy_from(self.ws.y_new());
        } else {
            self.ws.interpolant().eval_into(s, y);
        }
    }

    /// Component `i` of [`Accepted::state`] at `s`, without building the state.
    pub(super) fn component(&self, i: usize, s: f64) -> f64 {
        if s >= self.t1 {
            self.ws.y_new()[i]
        } else {
            self.ws.interpolant().component(i, s)
        }
    }

    /// [`Accepted::component`] and its slope on the dense output (the slope of the
    /// interpolant at `t1` for `s >= t1`).
    pub(super) fn component_slope(&self, i: usize, s: f64) -> (f64, f64) {
        if s >= self.t1 {
            (
                self.ws.y_new()[i],
                self.ws.interpolant().component_slope(i, self.t1).1,
            )
        } else {
            self.ws.interpolant().component_slope(i, s)
        }
    }

    /// The dense output of the step.
    pub(super) fn dense(&self) -> &Dense {
        self.ws.interpolant()
    }

    /// The 8th-order solution at `t1`.
    pub(super) fn end_state(&self) -> &DVector<f64> {
        self.ws.y_new()
    }

    /// The field at `(t0, y0)` (the first stage).
    pub(super) fn start_field(&self) -> &[f64] {
        self.ws.f_old()
    }

    /// The field at `(t1, y1)` (the last stage, FSAL).
    pub(super) fn end_field(&self) -> &[f64] {
        self.ws.f_new()
    }
}

/// Why the last attempt of a step failed.
enum Failure {
    /// The error norm was `>= 1`.
    Inaccurate,
    /// A stage or the solution was not finite.
    NonFinite,
    /// The model failed at a trial stage.
    Model(crate::error::CoreError),
}

impl Stepper<'_, '_, '_> {
    /// Attempts steps from the current `(t, y)` until one is accepted, ending at most at
    /// `stop_at`, and builds its dense output.
    ///
    /// # Errors
    /// [`Halt::Status`] `max_steps`, `non_finite` or `step_size_underflow` when no step is
    /// accepted (the step size fell below 10 ulps of `t`, or the step budget ran out), and
    /// the model's error when the last failed attempt was one.
    pub(super) fn step<'w>(
        &mut self,
        ws: &'w mut Workspace,
        stop_at: f64,
    ) -> Result<Accepted<'w>, Halt> {
        let span = stop_at - self.t;
        let on_breakpoint = self.next_bp < self.breakpoints.len();
        let mut rejected = false;
        let mut failure = Failure::Inaccurate;
        let (h_used, clipped) = loop {
            let clipped = self.h >= span;
            let h_try = if clipped { span } else { self.h };
            if h_try < 10.0 * ulp(self.t) || self.steps >= self.options.max_steps {
                return Err(self.no_step(failure));
            }
            self.steps += 1;
            // A step ending on a jump of the disturbance sees its left limit at the end.
            let left = clipped && on_breakpoint;
            let m = &self.m;
            let (t, y, f0, tol) = (
                self.t,
                &self.y,
                self.f0.as_slice(),
                (self.options.rtol, self.options.atol),
            );
            // The closed form of free axes taken once for the step (no time, no jump).
            let attempt = match m.free_field() {
                Some(f) => ws.step(&mut |_, yy, out| f.eval(yy, out), t, y, f0, h_try, tol),
                None => ws.step(
                    &mut |tt, yy, out| m.rhs_into(left_limit(tt, stop_at, left), yy, out),
                    t,
                    y,
                    f0,
                    h_try,
                    tol,
                ),
            };
            match attempt {
                Ok(error) if error.is_finite() && all_finite(ws.y_new().as_slice()) => {
                    let fct = dop853::factor(error, rejected);
                    self.h = h_try * fct;
                    if error < 1.0 {
                        break (h_try, clipped);
                    }
                    failure = Failure::Inaccurate;
                }
                Ok(_) | Err(Stop::NonFinite) => {
                    self.h = h_try * 0.2;
                    failure = Failure::NonFinite;
                }
                // A model error at a trial stage rejects the step like a non-finite value;
                // it is reported only if no smaller step gets past it.
                Err(Stop::Error(e)) => {
                    self.h = h_try * 0.2;
                    failure = Failure::Model(e);
                }
            }
            rejected = true;
        };
        // A step clipped to `stop_at` ends there exactly (`t + (stop_at - t)` can fall an ulp
        // short).
        let t1 = if clipped { stop_at } else { self.t + h_used };
        let ends_on_jump = clipped && on_breakpoint;
        let m = &self.m;
        match m.free_field() {
            Some(f) => ws.dense(&mut |_, yy, out| f.eval(yy, out), self.t, &self.y, h_used),
            None => ws.dense(
                &mut |tt, yy, out| m.rhs_into(left_limit(tt, stop_at, ends_on_jump), yy, out),
                self.t,
                &self.y,
                h_used,
            ),
        }?;
        Ok(Accepted {
            t0: self.t,
            h: h_used,
            t1,
            stop_at,
            ends_on_jump,
            ws,
        })
    }

    /// The status (or error) of a step that could not be taken after `last` failed.
    fn no_step(&self, last: Failure) -> Halt {
        match last {
            Failure::Model(e) => Halt::Error(e),
            Failure::NonFinite => Halt::Status(Kind::NonFinite),
            Failure::Inaccurate if self.steps >= self.options.max_steps => {
                Halt::Status(Kind::MaxSteps)
            }
            Failure::Inaccurate => Halt::Status(Kind::StepSizeUnderflow),
        }
    }
}

/// The time at which the field is evaluated for a trial time `s` of a step ending at
/// `stop_at`: `s` itself, or, when the step ends on a jump of the disturbance (`left`), at
/// most the float just below `stop_at` (the left limit of the right-continuous jump).
pub(super) fn left_limit(s: f64, stop_at: f64, left: bool) -> f64 {
    if left {
        // `stop_at > 0` (breakpoints are filtered to `(0, t_end)`): the float below it.
        s.min(f64::from_bits(stop_at.to_bits() - 1))
    } else {
        s
    }
}

/// Spacing of floats at `t`.
pub(super) fn ulp(t: f64) -> f64 {
    let t = t.abs();
    if t == 0.0 {
        f64::MIN_POSITIVE
    } else {
        f64::from_bits(t.to_bits() + 1) - t
    }
}

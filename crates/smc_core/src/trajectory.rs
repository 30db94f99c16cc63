//! A whole run: its event list and exact dense evaluation between events (SPEC §2, §6).

use crate::axis::Axis;
use crate::engine::{Options, Stepper, advance, control};
use crate::error::CoreError;
use crate::mode::{Event, EventKind};
use nalgebra::Vector2;

/// The events of one run in error coordinates, from `start` to the single terminal event.
#[derive(Debug, Clone, PartialEq)]
pub struct Trajectory {
    axis: Axis,
    events: Vec<Event>,
}

impl Trajectory {
    /// Simulates from `x0` (error coordinates) with the stopping rules of `options`.
    ///
    /// # Errors
    /// `x0` not finite.
    ///
    /// ```
    /// use smc_core::{Axis, Options, Trajectory, EventKind};
    /// let axis = Axis::from_physical(0.0206, 0.05, 0.1, 1.0, 0.0).unwrap();
    /// let opts = Options::new(Some(5.0), None, 1_000_000).unwrap();
    /// let tr = Trajectory::simulate(axis, nalgebra::Vector2::new(0.5, 1.5), opts).unwrap();
    /// assert_eq!(tr.events()[1].kind, EventKind::SlideStart);
    /// assert!((tr.events()[1].t - 0.516_138_343_020_091_56).abs() < 1e-14);
    /// assert_eq!(tr.status(), EventKind::End);
    /// ```
    pub fn simulate(axis: Axis, x0: Vector2<f64>, options: Options) -> Result<Self, CoreError> {
        let stepper = Stepper::new(axis, x0, options)?;
        Ok(Self {
            axis,
            events: stepper.collect(),
        })
    }

    /// Rebuilds a trajectory from its parts (e.g. arrays held by Python).
    ///
    /// # Errors
    /// An empty list, a first event that is not `start`, a last event that is not terminal,
    /// times that decrease, or non-finite values.
    pub fn from_events(axis: Axis, events: Vec<Event>) -> Result<Self, CoreError> {
        let bad = |rule: &str| Err(CoreError::input("events", rule.to_string()));
        match (events.first(), events.last()) {
            (Some(first), Some(last)) => {
                if first.kind != EventKind::Start || events.len() < 2 || !last.kind.is_terminal() {
                    return bad("must run from a start event to one terminal event");
                }
            }
            _ => return bad("must not be empty"),
        }
        if events
            .iter()
            .any(|e| !(e.t.is_finite() && e.x[0].is_finite() && e.x[1].is_finite()))
        {
            return bad("times and states must be finite");
        }
        if events.windows(2).any(|w| w[1].t < w[0].t) {
            return bad("times must be non-decreasing");
        }
        Ok(Self { axis, events })
    }

    /// The axis simulated.
    pub fn axis(&self) -> &Axis {
        &self.axis
    }

    /// All events, `start` first, the terminal one last.
    pub fn events(&self) -> &[Event] {
        &self.events
    }

    /// The kind of the terminal event: `End`, `Settled` or `MaxEvents`.
    pub fn status(&self) -> EventKind {
        self.events[self.events.len() - 1].kind
    }

    /// Final time, s.
    pub fn t_final(&self) -> f64 {
        self.events[self.events.len() - 1].t
    }

    /// Index of the event that starts the segment containing `t` (right-continuous: at an
    /// event time, the segment after it; at the final time, the last segment).
    fn segment_index(&self, t: f64) -> Result<usize, CoreError> {
        let tf = self.t_final();
        if !(0.0..=tf).contains(&t) {
            return Err(CoreError::input(
                "times",
                format!("must lie in [0, {tf}] (the simulated interval), got {t}"),
            ));
        }
        let k = self.events.partition_point(|e| e.t <= t);
        Ok(k.saturating_sub(1).min(self.events.len() - 2))
    }

    /// Exact state (error coordinates) at time `t` (at the final time, the terminal event's).
    ///
    /// # Errors
    /// `t` outside `[0, t_final]` or NaN.
    pub fn state_at(&self, t: f64) -> Result<Vector2<f64>, CoreError> {
        let k = self.segment_index(t)?;
        if t == self.t_final() {
            // The terminal state as recorded (its time was accumulated in double-double).
            return Ok(self.events[self.events.len() - 1].x);
        }
        let e = self.events[k];
        Ok(advance(&self.axis, e.x, e.mode, t - e.t))
    }

    /// Control in error coordinates at time `t` (equivalent control while sliding, `-d` at rest).
    /// Right-continuous at events; the left limit at the final time.
    ///
    /// # Errors
    /// `t` outside `[0, t_final]` or NaN.
    pub fn control_at(&self, t: f64) -> Result<f64, CoreError> {
        let mut k = self.segment_index(t)?;
        // At the final time, the segment that ends there (skip zero-length trailing events).
        while k > 0 && t == self.t_final() && self.events[k].t == t && self.events[k - 1].t < t {
            k -= 1;
        }
        let e = self.events[k];
        Ok(control(
            &self.axis,
            advance(&self.axis, e.x, e.mode, t - e.t),
            e.mode,
        ))
    }

    /// Lyapunov function `V_d` of SPEC §4 at time `t`.
    ///
    /// # Errors
    /// `t` outside `[0, t_final]` or NaN.
    pub fn lyapunov_at(&self, t: f64) -> Result<f64, CoreError> {
        Ok(self.axis.lyapunov(self.state_at(t)?))
    }
}

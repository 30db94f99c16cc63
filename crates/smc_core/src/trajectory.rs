//! A whole run: its event list and exact dense evaluation between events (SPEC §2, §6).

use crate::axis::Axis;
use crate::batch::Column;
use crate::cancel::{Cancel, NEVER};
use crate::engine::{Options, Stepper, advance, control};
use crate::error::CoreError;
use crate::mode::{Event, EventKind};
use crate::outcome::{self, Outcome};
use crate::tracking;
use nalgebra::Vector2;

/// The events of one run in error coordinates, from `start` to the single terminal event,
/// with its outcomes (folded once, when the run is made).
///
/// An event is stored in [`std::mem::size_of::<Event>()`] = 32 bytes (time, state, kind and
/// mode codes), so a run of `n` events holds `32 n` bytes.
#[derive(Debug, Clone, PartialEq)]
pub struct Trajectory {
    axis: Axis,
    events: Vec<Event>,
    outcome: Outcome,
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
        let mut sim = Simulation::new(axis, x0, options)?;
        sim.run(&NEVER);
        Ok(sim.finish())
    }

    /// Rebuilds a trajectory from its parts (e.g. a pickled run) by replaying it: the shape
    /// is checked first (a start at `t = 0`, one terminal event last whose mode is its kind,
    /// finite values, non-decreasing times), then the engine runs again from `x0` (error
    /// coordinates) with `options` and every stored event must be the replay's bit for bit
    /// (time, state, kind and mode), the terminal one included. A rebuilt run is therefore
    /// exactly the run [`Trajectory::simulate`] gives for `x0` and `options` on this build;
    /// the replay costs what the simulation costs and stops at the first difference.
    ///
    /// # Errors
    /// `x0` not finite; the first rule of the shape broken, or the first event that is not
    /// the replay's (named `events`, with both events).
    pub fn replay(
        axis: Axis,
        x0: Vector2<f64>,
        options: Options,
        events: Vec<Event>,
    ) -> Result<Self, CoreError> {
        check_structure(&events)?;
        let mut stepper = Stepper::new(axis, x0, options)?;
        for (i, e) in events.iter().enumerate() {
            let replayed = stepper.next_event();
            if replayed.is_none_or(|r| !same_event(e, &r)) {
                return Err(CoreError::input(
                    "events",
                    format!(
                        "event {i} ({}) is not the engine's: the replay from the run's start \
                         and options gives {}",
                        describe(e),
                        replayed.map_or_else(|| "no event".to_string(), |r| describe(&r))
                    ),
                ));
            }
        }
        let outcome = outcome::of_events(axis.beta(), &events);
        Ok(Self {
            axis,
            events,
            outcome,
        })
    }

    /// The outcomes of the run (module [`crate::outcome`]).
    pub fn outcome(&self) -> &Outcome {
        &self.outcome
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
    ///
    /// # Errors
    /// `t` outside `[0, t_final]` or NaN.
    pub fn segment_index(&self, t: f64) -> Result<usize, CoreError> {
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

    /// Absolute states (position, velocity) at `times`: `x = e(t) + (xd, xd')` (Corollary 7),
    /// with the reference's position `xd` and velocity `vd` at each time given as columns
    /// (a scalar for a constant target: `xd` the target, `vd` 0).
    ///
    /// # Errors
    /// A time outside `[0, t_final]`, or a column whose length is not that of `times`.
    pub fn states(
        &self,
        times: &[f64],
        xd: Column<'_>,
        vd: Column<'_>,
    ) -> Result<Vec<[f64; 2]>, CoreError> {
        check_column("xd", xd, times.len())?;
        check_column("vd", vd, times.len())?;
        times
            .iter()
            .enumerate()
            .map(|(i, &t)| {
                let x = tracking::absolute(self.state_at(t)?, xd.get(i), vd.get(i));
                Ok([x[0], x[1]])
            })
            .collect()
    }

    /// Applied controls at `times`: `u = u_e(t) + b xd' + xd''` (Corollary 7), with the
    /// reference's velocity `vd` and acceleration `ad` at each time as columns (scalars 0
    /// for a constant target). Right-continuous at events, the left limit at the final time.
    ///
    /// # Errors
    /// As [`Trajectory::states`].
    pub fn controls(
        &self,
        times: &[f64],
        vd: Column<'_>,
        ad: Column<'_>,
    ) -> Result<Vec<f64>, CoreError> {
        check_column("vd", vd, times.len())?;
        check_column("ad", ad, times.len())?;
        times
            .iter()
            .enumerate()
            .map(|(i, &t)| {
                Ok(tracking::applied_control(
                    &self.axis,
                    self.control_at(t)?,
                    vd.get(i),
                    ad.get(i),
                ))
            })
            .collect()
    }

    /// `V_d` (SPEC §4) at `times`.
    ///
    /// # Errors
    /// A time outside `[0, t_final]`.
    pub fn lyapunovs(&self, times: &[f64]) -> Result<Vec<f64>, CoreError> {
        times.iter().map(|&t| self.lyapunov_at(t)).collect()
    }

    /// Absolute states after each event, `e_k + (xd_k, vd_k)`, with the reference at the event
    /// times as columns (scalars for a constant target).
    ///
    /// # Errors
    /// A column whose length is not the number of events.
    pub fn absolute_events(
        &self,
        xd: Column<'_>,
        vd: Column<'_>,
    ) -> Result<Vec<[f64; 2]>, CoreError> {
        check_column("xd", xd, self.events.len())?;
        check_column("vd", vd, self.events.len())?;
        Ok(self
            .events
            .iter()
            .enumerate()
            .map(|(i, e)| {
                let x = tracking::absolute(e.x, xd.get(i), vd.get(i));
                [x[0], x[1]]
            })
            .collect())
    }
}

/// Events between two checks of the cancellation flag in [`Simulation::run`] (about
/// 0.5 ms of work at ~100 ns per event).
pub const CANCEL_CHECK_EVENTS: usize = 4096;

/// A run in progress: the stepper and the events recorded so far. It advances in slices, so
/// that a caller can stop it between two of them ([`Simulation::run`]) or run a short
/// first slice without any machinery ([`Simulation::advance`]).
#[derive(Debug, Clone)]
pub struct Simulation {
    axis: Axis,
    stepper: Stepper,
    events: Vec<Event>,
    finished: bool,
}

impl Simulation {
    /// A run from `x0` (error coordinates) with the stopping rules of `options`.
    ///
    /// # Errors
    /// `x0` not finite.
    pub fn new(axis: Axis, x0: Vector2<f64>, options: Options) -> Result<Self, CoreError> {
        let stepper = Stepper::new(axis, x0, options)?;
        // Room for a typical run (Example 9 has 76 events) without regrowing from 4.
        let cap =
            usize::try_from(options.max_events().saturating_add(2)).map_or(128, |n| n.min(128));
        Ok(Self {
            axis,
            stepper,
            events: Vec::with_capacity(cap),
            finished: false,
        })
    }

    /// Records at most `n` more events; returns `true` once the terminal event is recorded.
    pub fn advance(&mut self, n: usize) -> bool {
        for _ in 0..n {
            let Some(e) = self.stepper.next_event() else {
                self.finished = true;
                break;
            };
            self.events.push(e);
        }
        if self.events.last().is_some_and(|e| e.kind.is_terminal()) {
            self.finished = true;
        }
        self.finished
    }

    /// Runs to the terminal event, checking `cancel` every [`CANCEL_CHECK_EVENTS`] events;
    /// returns `false` if it stopped because `cancel` was set (the run is then unfinished).
    pub fn run(&mut self, cancel: &Cancel) -> bool {
        while !self.advance(CANCEL_CHECK_EVENTS) {
            if cancel.is_cancelled() {
                return false;
            }
        }
        true
    }

    /// Whether the terminal event has been recorded.
    pub fn is_finished(&self) -> bool {
        self.finished
    }

    /// Events recorded so far.
    pub fn recorded(&self) -> usize {
        self.events.len()
    }

    /// The finished run, its outcomes folded once.
    ///
    /// # Panics
    /// If the run is not finished (a programming error: check [`Simulation::is_finished`]).
    pub fn finish(self) -> Trajectory {
        assert!(self.finished, "Simulation::finish on an unfinished run");
        let mut events = self.events;
        events.shrink_to_fit(); // the run holds 32 bytes per event, no spare capacity
        let outcome = outcome::of_events(self.axis.beta(), &events);
        Trajectory {
            axis: self.axis,
            events,
            outcome,
        }
    }
}

/// The shape rules of [`Trajectory::replay`]: a start at 0, one terminal event last,
/// finite values, non-decreasing times.
fn check_structure(events: &[Event]) -> Result<(), CoreError> {
    let bad = |rule: String| Err(CoreError::input("events", rule));
    let n = events.len();
    let (Some(first), Some(last)) = (events.first(), events.last()) else {
        return bad("must not be empty".into());
    };
    if first.kind != EventKind::Start || n < 2 || !last.kind.is_terminal() {
        return bad("must run from a start event to one terminal event".into());
    }
    if first.t != 0.0 {
        return bad(format!("the start must be at t = 0, got {}", first.t));
    }
    if last.mode as u8 != last.kind as u8 {
        return bad("the terminal event's mode must be its kind".into());
    }
    for (i, e) in events.iter().enumerate() {
        if !(e.t.is_finite() && e.x[0].is_finite() && e.x[1].is_finite()) {
            return bad(format!("times and states must be finite (event {i})"));
        }
        if i + 1 < n && (e.kind.is_terminal() || e.mode.is_terminal()) {
            return bad(format!("event {i} is terminal but not the last one"));
        }
        if i > 0 && e.t < events[i - 1].t {
            return bad(format!("times must be non-decreasing (event {i})"));
        }
    }
    Ok(())
}

/// Two events with the same bits: time, both state entries, kind and mode.
fn same_event(a: &Event, b: &Event) -> bool {
    a.t.to_bits() == b.t.to_bits()
        && a.x[0].to_bits() == b.x[0].to_bits()
        && a.x[1].to_bits() == b.x[1].to_bits()
        && a.kind == b.kind
        && a.mode == b.mode
}

/// `kind -> mode at t = .., e = [.., ..]` for the messages of [`Trajectory::replay`].
fn describe(e: &Event) -> String {
    format!(
        "{} -> {} at t = {:?}, e = [{:?}, {:?}]",
        e.kind.name(),
        e.mode.name(),
        e.t,
        e.x[0],
        e.x[1]
    )
}

/// A reference column must be a scalar or have one value per time.
fn check_column(name: &'static str, c: Column<'_>, n: usize) -> Result<(), CoreError> {
    match c.len() {
        Some(m) if m != n => Err(CoreError::input(
            name,
            format!("must have one value per time ({n}), got {m}"),
        )),
        _ => Ok(()),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_simulation_in_slices_is_the_simulation_at_once_and_stops_when_cancelled() {
        let axis = Axis::new(2.0, 5.0, 1.0, 0.1).unwrap();
        let opts = Options::new(Some(30.0), None, 100_000).unwrap();
        let x0 = Vector2::new(2.0, -0.5);
        let whole = Trajectory::simulate(axis, x0, opts).unwrap();
        let mut sim = Simulation::new(axis, x0, opts).unwrap();
        while !sim.advance(7) {}
        assert_eq!(sim.finish().events(), whole.events());
        let cancel = Cancel::new();
        cancel.cancel();
        let long = Options::new(Some(1e9), None, 1_000_000).unwrap();
        let mut sim = Simulation::new(axis, x0, long).unwrap();
        assert!(!sim.run(&cancel));
        assert!(!sim.is_finished() && sim.recorded() == CANCEL_CHECK_EVENTS);
    }
}

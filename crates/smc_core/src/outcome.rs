//! The outcomes of one run (SPEC §4, "Outcome times"), folded from its events: the one
//! implementation used by single runs ([`crate::Trajectory::outcome`]) and batches
//! ([`crate::batch`]) alike.
//!
//! Rules (an outcome whose event did not happen within the run is NaN, never extrapolated):
//! * `time_to_cruise`: time of the first event whose mode is `slide+-` (the `slide_start`;
//!   0 for a start on a sliding line);
//! * `cruise_duration`: the time spent sliding, `|x1_s|/beta` from the slide's first state
//!   `x1_s`, counted only once the `slide_end` event happened (a run that stops while sliding
//!   has no cruise duration yet);
//! * `arrival_time`: the first event in `Sigma00 = {x1 = 0, |x2| <= beta}`;
//! * `settle_time`: the `settled` instant;
//! * `n_switches`: the number of `switch` events;
//! * the basin of the first landing (sliding on `Sigma0+-`, or `Sigma00` without sliding);
//! * the final time, error state and status.

use crate::basin::{Basin, UNDECIDED};
use crate::mode::{Event, EventKind, Mode};
use nalgebra::Vector2;

/// Per-run status codes (`RunStatus as u8`), shared by single runs and batches.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u8)]
pub enum RunStatus {
    /// The horizon was reached.
    End = 0,
    /// The certified settling test holds.
    Settled = 1,
    /// The `max_events` guard stopped the run.
    MaxEvents = 2,
    /// Stopped at the first arrival in `Sigma00` (`stop_at_arrival`).
    Arrived = 3,
    /// The sample's parameters or state are invalid (only with `OnInvalid::Flag`).
    Invalid = 4,
}

impl RunStatus {
    /// All statuses, by code.
    pub const ALL: [RunStatus; 5] = [
        RunStatus::End,
        RunStatus::Settled,
        RunStatus::MaxEvents,
        RunStatus::Arrived,
        RunStatus::Invalid,
    ];

    /// Stable name (`"end"`, `"settled"`, `"max_events"`, `"arrived"`, `"invalid"`).
    pub const fn name(self) -> &'static str {
        match self {
            RunStatus::End => "end",
            RunStatus::Settled => "settled",
            RunStatus::MaxEvents => "max_events",
            RunStatus::Arrived => "arrived",
            RunStatus::Invalid => "invalid",
        }
    }
}

/// Outcomes of one run (times in s; NaN where the event did not happen within the run).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Outcome {
    /// First landing: a [`Basin`] code, or [`UNDECIDED`].
    pub basin: u8,
    /// Time of the `slide_start` (0 for a start on a sliding line).
    pub time_to_cruise: f64,
    /// Time spent sliding, `|x1|/beta` at the slide start, once the slide has ended.
    pub cruise_duration: f64,
    /// First time in `Sigma00`.
    pub arrival_time: f64,
    /// Certified settling instant.
    pub settle_time: f64,
    /// Number of `switch` events.
    pub n_switches: u64,
    /// Time of the last event.
    pub t_final: f64,
    /// Error state at `t_final`.
    pub e_final: Vector2<f64>,
    /// How the run stopped.
    pub status: RunStatus,
}

impl Outcome {
    /// Nothing has happened yet: at `t_final` in `e_final` with `status`.
    pub fn nothing(t_final: f64, e_final: Vector2<f64>, status: RunStatus) -> Self {
        Self {
            basin: UNDECIDED,
            time_to_cruise: f64::NAN,
            cruise_duration: f64::NAN,
            arrival_time: f64::NAN,
            settle_time: f64::NAN,
            n_switches: 0,
            t_final,
            e_final,
            status,
        }
    }

    /// The outcome of an invalid sample: NaN everywhere, status `Invalid`.
    pub fn invalid() -> Self {
        Self::nothing(
            f64::NAN,
            Vector2::new(f64::NAN, f64::NAN),
            RunStatus::Invalid,
        )
    }
}

/// Folds the events of one run, in order, into its [`Outcome`].
#[derive(Debug, Clone, Copy)]
pub struct OutcomeFold {
    beta: f64,
    /// `|x1_s|/beta` of the slide in progress, confirmed at its `slide_end`.
    pending_cruise: f64,
    out: Outcome,
}

impl OutcomeFold {
    /// A fold for a run of cruise speed `beta` starting from `e0` (error coordinates).
    pub fn new(beta: f64, e0: Vector2<f64>) -> Self {
        Self {
            beta,
            pending_cruise: f64::NAN,
            out: Outcome::nothing(0.0, e0, RunStatus::End),
        }
    }

    /// Takes the next event into account; returns `true` when it is the first arrival in
    /// `Sigma00` (so a caller that stops at arrival knows when).
    pub fn observe(&mut self, ev: &Event) -> bool {
        let out = &mut self.out;
        out.t_final = ev.t;
        out.e_final = ev.x;
        match ev.kind {
            EventKind::Switch => out.n_switches += 1,
            EventKind::End => out.status = RunStatus::End,
            EventKind::Settled => {
                out.status = RunStatus::Settled;
                out.settle_time = ev.t;
            }
            EventKind::MaxEvents => out.status = RunStatus::MaxEvents,
            EventKind::SlideEnd if out.cruise_duration.is_nan() => {
                out.cruise_duration = self.pending_cruise;
            }
            _ => {}
        }
        if matches!(ev.mode, Mode::SlidePlus | Mode::SlideMinus) && out.time_to_cruise.is_nan() {
            out.time_to_cruise = ev.t;
            self.pending_cruise = ev.x[0].abs() / self.beta;
            out.basin = if ev.mode == Mode::SlidePlus {
                Basin::GammaR as u8
            } else {
                Basin::GammaL as u8
            };
        }
        if ev.x[0] == 0.0 && ev.x[1].abs() <= self.beta && out.arrival_time.is_nan() {
            out.arrival_time = ev.t;
            if out.basin == UNDECIDED {
                out.basin = Basin::T as u8;
            }
            return true;
        }
        false
    }

    /// Marks the run as stopped at its first arrival (`stop_at_arrival`).
    pub fn arrived(&mut self) {
        self.out.status = RunStatus::Arrived;
    }

    /// The outcome so far.
    pub fn outcome(&self) -> &Outcome {
        &self.out
    }

    /// The outcome so far, mutable (to finish a run from cached events).
    pub fn outcome_mut(&mut self) -> &mut Outcome {
        &mut self.out
    }

    /// The outcome of the events observed.
    pub fn finish(self) -> Outcome {
        self.out
    }
}

/// The outcome of a whole event list (`start` first).
pub fn of_events(beta: f64, events: &[Event]) -> Outcome {
    let e0 = events.first().map_or(Vector2::zeros(), |e| e.x);
    let mut fold = OutcomeFold::new(beta, e0);
    for ev in events {
        fold.observe(ev);
    }
    fold.finish()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{Axis, Options, Trajectory};

    #[test]
    fn status_codes_index_the_table() {
        for (i, s) in RunStatus::ALL.iter().enumerate() {
            assert_eq!(*s as usize, i);
        }
    }

    #[test]
    fn a_slide_cut_by_the_horizon_has_no_cruise_duration() {
        let axis = Axis::new(2.0, 5.0, 1.0, 0.0).unwrap();
        let opts = Options::new(Some(2.0), None, 1000).unwrap();
        // From (10, 0): the slide toward x1 = 0 lasts about 9.5 s, past the horizon.
        let tr = Trajectory::simulate(axis, Vector2::new(10.0, 0.0), opts).unwrap();
        let o = tr.outcome();
        assert!(o.time_to_cruise > 0.0 && o.time_to_cruise < 2.0);
        assert!(o.cruise_duration.is_nan());
        assert!(o.arrival_time.is_nan());
        assert_eq!(o.basin, Basin::GammaR as u8);
        assert_eq!(o.t_final, 2.0);
        // With a longer horizon the slide ends and lasts |x1_s|/beta exactly.
        let opts = Options::new(Some(20.0), None, 1000).unwrap();
        let tr = Trajectory::simulate(axis, Vector2::new(10.0, 0.0), opts).unwrap();
        let o = tr.outcome();
        let s = tr
            .events()
            .iter()
            .find(|e| e.kind == EventKind::SlideStart)
            .unwrap();
        assert_eq!(o.cruise_duration, s.x[0].abs() / 1.0);
        assert!(o.cruise_duration <= o.t_final - o.time_to_cruise + 1e-12);
        assert!((o.arrival_time - (o.time_to_cruise + o.cruise_duration)).abs() < 1e-12);
    }

    #[test]
    fn a_start_on_a_sliding_line_cruises_from_time_zero() {
        let axis = Axis::new(2.0, 5.0, 1.0, 0.0).unwrap();
        let opts = Options::new(Some(5.0), None, 1000).unwrap();
        let tr = Trajectory::simulate(axis, Vector2::new(-1.5, 1.0), opts).unwrap();
        let o = tr.outcome();
        assert_eq!(o.time_to_cruise, 0.0);
        assert_eq!(o.cruise_duration, 1.5);
        assert_eq!(o.basin, Basin::GammaL as u8);
        assert_eq!(o.arrival_time, 1.5);
    }

    #[test]
    fn settling_inside_a_slide_leaves_the_cruise_unfinished() {
        let axis = Axis::new(2.0, 5.0, 0.1, 0.0).unwrap();
        // V_d on the slide is beta²/2 + alpha |x1|: a tolerance of 0.5 is met at |x1| < 0.499.
        let opts = Options::new(None, Some(0.5), 1000).unwrap();
        let tr = Trajectory::simulate(axis, Vector2::new(3.0, -0.1), opts).unwrap();
        let o = tr.outcome();
        assert_eq!(o.status, RunStatus::Settled);
        assert_eq!(o.time_to_cruise, 0.0);
        assert!(o.cruise_duration.is_nan());
        assert_eq!(o.settle_time, o.t_final);
    }
}

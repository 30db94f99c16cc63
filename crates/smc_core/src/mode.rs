//! Modes of the hybrid closed loop and kinds of events (SPEC §2), with their stable names and
//! one-byte codes shared with the bindings.

use nalgebra::Vector2;

/// The mode a trajectory is in after an event (SPEC §2). The last three only follow the
/// terminal event.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[repr(u8)]
pub enum Mode {
    /// `sigma > 0`, `u = -alpha`.
    SigmaPlus = 0,
    /// `sigma < 0`, `u = +alpha`.
    SigmaMinus = 1,
    /// Sliding on `Sigma0+ = {x1 > 0, x2 = -beta}`.
    SlidePlus = 2,
    /// Sliding on `Sigma0- = {x1 < 0, x2 = +beta}`.
    SlideMinus = 3,
    /// At the origin, the only equilibrium.
    Rest = 4,
    /// After the terminal `end` event.
    End = 5,
    /// After the terminal `settled` event.
    Settled = 6,
    /// After the terminal `max_events` event.
    MaxEvents = 7,
}

/// Kinds of events (SPEC §2).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[repr(u8)]
pub enum EventKind {
    /// First event, at `t = 0`.
    Start = 0,
    /// `u` changes sign at a crossing of `x1 = 0` inside `G = {|x2| <= beta}`.
    Switch = 1,
    /// `x1` crosses 0 with `|x2| > beta`; `u` unchanged.
    Axis = 2,
    /// A sliding line is reached; `x2` is then exactly `-+beta`.
    SlideStart = 3,
    /// A slide reaches the x2-axis at `(0, -+beta)`.
    SlideEnd = 4,
    /// Terminal: the horizon `t_end` is reached.
    End = 5,
    /// Terminal: the certified settling test `V_d <= (alpha - |d|) tol` holds (SPEC §4).
    Settled = 6,
    /// Terminal: the `max_events` guard stopped the run.
    MaxEvents = 7,
}

impl Mode {
    /// All modes, indexed by their code.
    pub const ALL: [Mode; 8] = [
        Mode::SigmaPlus,
        Mode::SigmaMinus,
        Mode::SlidePlus,
        Mode::SlideMinus,
        Mode::Rest,
        Mode::End,
        Mode::Settled,
        Mode::MaxEvents,
    ];

    /// The stable name of SPEC §2 (`"sigma+"`, `"slide-"`, ...).
    pub fn name(self) -> &'static str {
        match self {
            Mode::SigmaPlus => "sigma+",
            Mode::SigmaMinus => "sigma-",
            Mode::SlidePlus => "slide+",
            Mode::SlideMinus => "slide-",
            Mode::Rest => "rest",
            Mode::End => "end",
            Mode::Settled => "settled",
            Mode::MaxEvents => "max_events",
        }
    }

    /// The mode with this one-byte code, if any.
    pub fn from_code(code: u8) -> Option<Mode> {
        Mode::ALL.get(usize::from(code)).copied()
    }

    /// The mode of SPEC §2 at an initial state `x` (error coordinates): on a sliding line it
    /// is `slide+-`, on the x2-axis it follows the sign of `x2`, at the origin it is `rest`.
    pub fn at_start(x: Vector2<f64>, beta: f64) -> Mode {
        let (x1, x2) = (x[0], x[1]);
        if x1 > 0.0 {
            if x2 > -beta {
                Mode::SigmaPlus
            } else if x2 == -beta {
                Mode::SlidePlus
            } else {
                Mode::SigmaMinus
            }
        } else if x1 < 0.0 {
            if x2 < beta {
                Mode::SigmaMinus
            } else if x2 == beta {
                Mode::SlideMinus
            } else {
                Mode::SigmaPlus
            }
        } else if x2 > 0.0 {
            Mode::SigmaPlus
        } else if x2 < 0.0 {
            Mode::SigmaMinus
        } else {
            Mode::Rest
        }
    }

    /// `true` for the modes that only follow a terminal event.
    pub fn is_terminal(self) -> bool {
        matches!(self, Mode::End | Mode::Settled | Mode::MaxEvents)
    }
}

impl EventKind {
    /// All kinds, indexed by their code.
    pub const ALL: [EventKind; 8] = [
        EventKind::Start,
        EventKind::Switch,
        EventKind::Axis,
        EventKind::SlideStart,
        EventKind::SlideEnd,
        EventKind::End,
        EventKind::Settled,
        EventKind::MaxEvents,
    ];

    /// The stable name of SPEC §2 (`"start"`, `"slide_start"`, ...).
    pub fn name(self) -> &'static str {
        match self {
            EventKind::Start => "start",
            EventKind::Switch => "switch",
            EventKind::Axis => "axis",
            EventKind::SlideStart => "slide_start",
            EventKind::SlideEnd => "slide_end",
            EventKind::End => "end",
            EventKind::Settled => "settled",
            EventKind::MaxEvents => "max_events",
        }
    }

    /// The kind with this one-byte code, if any.
    pub fn from_code(code: u8) -> Option<EventKind> {
        EventKind::ALL.get(usize::from(code)).copied()
    }

    /// `true` for `end`, `settled` and `max_events`.
    pub fn is_terminal(self) -> bool {
        matches!(
            self,
            EventKind::End | EventKind::Settled | EventKind::MaxEvents
        )
    }
}

/// One event: time (s), state in error coordinates after the event, its kind and the mode after.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Event {
    /// Time, s.
    pub t: f64,
    /// State `(x1, x2)` in error coordinates.
    pub x: Vector2<f64>,
    /// What happened.
    pub kind: EventKind,
    /// The mode from this event on.
    pub mode: Mode,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn codes_round_trip_and_names_are_the_spec_ones() {
        for (i, m) in Mode::ALL.iter().enumerate() {
            assert_eq!(*m as usize, i);
            assert_eq!(Mode::from_code(i as u8), Some(*m));
        }
        for (i, k) in EventKind::ALL.iter().enumerate() {
            assert_eq!(*k as usize, i);
            assert_eq!(EventKind::from_code(i as u8), Some(*k));
        }
        assert_eq!(Mode::from_code(8), None);
        assert_eq!(EventKind::SlideStart.name(), "slide_start");
        assert_eq!(Mode::SlideMinus.name(), "slide-");
    }

    #[test]
    fn start_modes_follow_spec_conventions() {
        let m = |a, b| Mode::at_start(Vector2::new(a, b), 1.0);
        assert_eq!(m(0.5, 1.5), Mode::SigmaPlus);
        assert_eq!(m(0.5, -1.0), Mode::SlidePlus);
        assert_eq!(m(-0.5, 1.0), Mode::SlideMinus);
        assert_eq!(m(0.5, -1.5), Mode::SigmaMinus);
        assert_eq!(m(-0.5, 1.5), Mode::SigmaPlus);
        assert_eq!(m(0.0, -1.0), Mode::SigmaMinus);
        assert_eq!(m(0.0, 1.0), Mode::SigmaPlus);
        assert_eq!(m(0.0, 0.0), Mode::Rest);
        assert_eq!(m(-0.0, 0.0), Mode::Rest);
    }
}

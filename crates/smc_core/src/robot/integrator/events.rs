//! The events of a run stored as columns: one row per event, the `n` positions, velocities
//! and modes of each row side by side in one vector per quantity. Recording an event copies
//! its values into the columns (no allocation once they have room; they grow by doubling),
//! and a row is read as an [`Event`] borrowing its slices.

use super::Kind;
use crate::mode::Mode;

/// One event: time, axis (none for `start` and terminal events), kind, full state, every
/// axis's mode after the event (a row of [`Events`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Event<'a> {
    /// Time, s.
    pub t: f64,
    /// The axis the event belongs to.
    pub axis: Option<usize>,
    /// What happened.
    pub kind: Kind,
    /// Positions `q`, (n,).
    pub q: &'a [f64],
    /// Velocities `q'`, (n,).
    pub dq: &'a [f64],
    /// Mode of every axis after the event, (n,).
    pub modes: &'a [Mode],
}

/// The events of an `n`-DOF run, as columns (`k` rows; row `i` of `q`, `dq` and `modes` at
/// `[i n, (i + 1) n)`).
#[derive(Debug, Clone, PartialEq)]
pub struct Events {
    n: usize,
    t: Vec<f64>,
    axis: Vec<Option<usize>>,
    kind: Vec<Kind>,
    q: Vec<f64>,
    dq: Vec<f64>,
    modes: Vec<Mode>,
}

impl Events {
    /// No events of an `n`-DOF run, with room for `rows` of them.
    pub fn with_capacity(n: usize, rows: usize) -> Self {
        Self {
            n,
            t: Vec::with_capacity(rows),
            axis: Vec::with_capacity(rows),
            kind: Vec::with_capacity(rows),
            q: Vec::with_capacity(rows * n),
            dq: Vec::with_capacity(rows * n),
            modes: Vec::with_capacity(rows * n),
        }
    }

    /// Appends the event `e`.
    ///
    /// # Panics
    /// If `e.q`, `e.dq` or `e.modes` does not hold `n` values (a bug of the caller).
    pub fn push(&mut self, e: Event<'_>) {
        let n = self.n;
        assert!(
            e.q.len() == n && e.dq.len() == n && e.modes.len() == n,
            "an event of a {n}-DOF run has n positions, velocities and modes"
        );
        self.t.push(e.t);
        self.axis.push(e.axis);
        self.kind.push(e.kind);
        // (Value by value: `extend_from_slice` calls `memcpy` for a few bytes.)
        for i in 0..n {
            self.q.push(e.q[i]);
            self.dq.push(e.dq[i]);
            self.modes.push(e.modes[i]);
        }
    }

    /// Number of degrees of freedom.
    pub fn dof(&self) -> usize {
        self.n
    }

    /// Number of events.
    pub fn len(&self) -> usize {
        self.t.len()
    }

    /// No event at all (a finished run always has its start and terminal event).
    pub fn is_empty(&self) -> bool {
        self.t.is_empty()
    }

    /// Event `i`, if there is one.
    pub fn get(&self, i: usize) -> Option<Event<'_>> {
        (i < self.len()).then(|| self.row(i))
    }

    /// Row `i < len` (every column holds it).
    fn row(&self, i: usize) -> Event<'_> {
        let n = self.n;
        let rows = i * n..(i + 1) * n;
        Event {
            t: self.t[i],
            axis: self.axis[i],
            kind: self.kind[i],
            q: &self.q[rows.clone()],
            dq: &self.dq[rows.clone()],
            modes: &self.modes[rows],
        }
    }

    /// The first event, if any.
    pub fn first(&self) -> Option<Event<'_>> {
        self.get(0)
    }

    /// The last event, if any.
    pub fn last(&self) -> Option<Event<'_>> {
        self.len().checked_sub(1).and_then(|i| self.get(i))
    }

    /// The events in order.
    pub fn iter(&self) -> impl DoubleEndedIterator<Item = Event<'_>> + ExactSizeIterator {
        (0..self.len()).map(|i| self.row(i))
    }

    /// Event times, s, (k,).
    pub fn times(&self) -> &[f64] {
        &self.t
    }

    /// The axis of every event, (k,).
    pub fn axes(&self) -> &[Option<usize>] {
        &self.axis
    }

    /// The kind of every event, (k,).
    pub fn kinds(&self) -> &[Kind] {
        &self.kind
    }

    /// Positions, (k, n) row-major.
    pub fn positions(&self) -> &[f64] {
        &self.q
    }

    /// Velocities, (k, n) row-major.
    pub fn velocities(&self) -> &[f64] {
        &self.dq
    }

    /// Modes, (k, n) row-major.
    pub fn modes(&self) -> &[Mode] {
        &self.modes
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rows_are_read_back_as_pushed() {
        let mut ev = Events::with_capacity(2, 0);
        assert!(ev.is_empty() && ev.first().is_none() && ev.last().is_none());
        let modes = [Mode::SigmaPlus, Mode::SlideMinus];
        ev.push(Event {
            t: 0.0,
            axis: None,
            kind: Kind::Start,
            q: &[1.0, 2.0],
            dq: &[3.0, 4.0],
            modes: &modes,
        });
        ev.push(Event {
            t: 0.5,
            axis: Some(1),
            kind: Kind::SlideStart,
            q: &[5.0, 6.0],
            dq: &[7.0, -8.0],
            modes: &[Mode::SigmaPlus, Mode::Rest],
        });
        assert_eq!((ev.len(), ev.dof()), (2, 2));
        let e = ev.get(1).unwrap();
        assert_eq!((e.t, e.axis, e.kind), (0.5, Some(1), Kind::SlideStart));
        assert_eq!((e.q, e.dq), (&[5.0, 6.0][..], &[7.0, -8.0][..]));
        assert_eq!(e.modes, &[Mode::SigmaPlus, Mode::Rest]);
        assert_eq!(ev.first().unwrap().modes, &modes);
        assert_eq!(ev.last(), ev.get(1));
        assert!(ev.get(2).is_none());
        assert_eq!(ev.iter().map(|e| e.t).collect::<Vec<_>>(), vec![0.0, 0.5]);
        assert_eq!(ev.iter().next_back(), ev.last());
        assert_eq!(ev.positions(), &[1.0, 2.0, 5.0, 6.0]);
        assert_eq!(ev.kinds(), &[Kind::Start, Kind::SlideStart]);
    }

    #[test]
    #[should_panic(expected = "n positions, velocities and modes")]
    fn a_row_of_the_wrong_length_is_refused() {
        let mut ev = Events::with_capacity(2, 1);
        ev.push(Event {
            t: 0.0,
            axis: None,
            kind: Kind::Start,
            q: &[1.0],
            dq: &[3.0, 4.0],
            modes: &[Mode::Rest, Mode::Rest],
        });
    }
}

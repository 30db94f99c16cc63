//! The integration state of one run and the loop that drives it: each pass checks the budgets,
//! moves onto a breakpoint it has reached, takes one accepted step ([`super::step`]), locates
//! the first event on it ([`super::locate`]), samples the dense output up to that event or the
//! step's end, and then applies the event ([`Machine::transition`]) or accepts the step.

use super::super::control::{ClosedLoop, check_vector};
use super::super::dop853;
use super::accumulation::{History, time_tolerance};
use super::locate::{Found, LocateWork, locate};
use super::machine::{AxisState, Machine, Stop};
use super::step::{Accepted, ulp};
use super::{Event, Events, Kind, Options, Run, Sample};
use crate::cancel::Cancel;
use crate::error::CoreError;
use crate::mode::Mode;
use nalgebra::DVector;

/// Events the columns of a run have room for from the start, at most `max_events + 2` (they
/// grow by doubling from there, within the bound of [`crate::robot::check_memory`]).
const EVENTS_RESERVED: usize = 64;

/// Why a run stops: a terminal status (the run is returned with it) or an error.
pub(super) enum Halt {
    Status(Kind),
    Error(CoreError),
}

impl From<Stop> for Halt {
    fn from(e: Stop) -> Self {
        match e {
            Stop::NonFinite => Halt::Status(Kind::NonFinite),
            Stop::Error(e) => Halt::Error(e),
        }
    }
}

/// The state of a run between steps.
pub(super) struct Stepper<'o, 'l, 'a> {
    pub(super) m: Machine<'l, 'a>,
    pub(super) options: &'o Options,
    /// Current time, s, and error state `y = (e1, e2) = (q - xd, q' - xd')`.
    pub(super) t: f64,
    pub(super) y: DVector<f64>,
    /// The field at `(t, y)`.
    pub(super) f0: DVector<f64>,
    /// Next step size to try, s.
    pub(super) h: f64,
    /// Jumps of the disturbance in `(0, t_end)`, sorted; `next_bp` is the first not reached.
    pub(super) breakpoints: Vec<f64>,
    pub(super) next_bp: usize,
    events: Events,
    /// The absolute state and the modes of the event being recorded (storage reused by
    /// every event).
    row: (Vec<f64>, Vec<f64>, Vec<Mode>),
    samples: Vec<Sample>,
    /// Index of the first sample time not yet sampled.
    next_sample: usize,
    /// Events recorded after the start.
    recorded: u64,
    /// Step attempts.
    pub(super) steps: u64,
    /// The recent events, for the detection of accumulations.
    history: History,
    /// The storage of the event search.
    pub(super) lw: LocateWork,
    /// The state at an event being applied, and the events of its transition (storage
    /// reused by every event).
    y_event: DVector<f64>,
    kinds: Vec<(usize, Kind)>,
}

/// The error of a field that is not finite at the initial state.
fn at_start(e: Stop) -> CoreError {
    match e {
        Stop::Error(e) => e,
        // `q0`, `dq0` and the references at t = 0 are finite (checked first) and a
        // non-finite disturbance is an error of its own: a non-finite field comes from the
        // models.
        Stop::NonFinite => CoreError::input(
            "plant",
            "the closed-loop field (from the plant and nominal models) is not finite at the \
             initial state",
        ),
    }
}

/// The references at `t = 0` after checking `q0`, `dq0` (n finite entries) and them (finite).
fn checked_start(
    lp: &ClosedLoop<'_>,
    q0: &DVector<f64>,
    dq0: &DVector<f64>,
) -> Result<[DVector<f64>; 3], CoreError> {
    check_vector("q0", q0, lp.dof())?;
    check_vector("dq0", dq0, lp.dof())?;
    let xd = lp.reference(0.0);
    for (what, v) in ["position", "velocity", "acceleration"].iter().zip(&xd) {
        if let Some(i) = v.iter().position(|x| !x.is_finite()) {
            return Err(CoreError::input(
                "references",
                format!("the {what} of axis {i} at t = 0 is not finite ({})", v[i]),
            ));
        }
    }
    Ok(xd)
}

/// The discrete state of an axis starting at the error `e = (e1, e2)` ([`Mode::at_start`]);
/// `side` is the sign of `e1` (of `e2` when `e1 = 0`, 0 at the origin).
fn initial_state(e: nalgebra::Vector2<f64>, beta: f64) -> AxisState {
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
}

impl<'o, 'l, 'a> Stepper<'o, 'l, 'a> {
    /// The run at `t = 0` from the absolute state `(q0, dq0)`: the `start` event, the samples
    /// at `t <= 0`, the field and the initial step size.
    ///
    /// # Errors
    /// As [`super::simulate`].
    pub(super) fn new(
        lp: &'l ClosedLoop<'a>,
        q0: &DVector<f64>,
        dq0: &DVector<f64>,
        options: &'o Options,
    ) -> Result<Self, CoreError> {
        let xd = checked_start(lp, q0, dq0)?;
        let n = lp.dof();
        let states = (0..n)
            .map(|i| {
                let e = nalgebra::Vector2::new(q0[i] - xd[0][i], dq0[i] - xd[1][i]);
                initial_state(e, lp.axes()[i].beta())
            })
            .collect();
        let mut m = Machine::new(lp, states, options.rest_fraction);
        // The state integrated is the error `(e1, e2) = (q - xd, q' - xd')`: the tolerances
        // then scale with the error, which is what the events depend on (near the target the
        // oscillation has amplitudes far below rtol |q|).
        // Plus the quadratures `z_i' = s_i` of the sliding axes' equivalent controls
        // (`super::locate`), restarted at 0 on every step.
        let mut y = DVector::zeros(3 * n);
        y.rows_mut(0, n).copy_from(&(q0 - &xd[0]));
        y.rows_mut(n, n).copy_from(&(dq0 - &xd[1]));
        let reserved = usize::try_from(options.max_events.saturating_add(2))
            .map_or(EVENTS_RESERVED, |k| k.min(EVENTS_RESERVED));
        let mut events = Events::with_capacity(n, reserved);
        let mut modes = Vec::with_capacity(n);
        m.modes_into(&mut modes);
        events.push(Event {
            t: 0.0,
            axis: None,
            kind: Kind::Start,
            q: q0.as_slice(),
            dq: dq0.as_slice(),
            modes: &modes,
        });
        let mut samples = Vec::with_capacity(options.samples.len());
        let mut next_sample = 0usize;
        while next_sample < options.samples.len() && options.samples[next_sample] <= 0.0 {
            samples.push(m.sample(0.0, &y).map_err(at_start)?);
            next_sample += 1;
        }
        let t_end = options.t_end;
        let mut breakpoints: Vec<f64> = lp
            .breakpoints()
            .into_iter()
            .filter(|b| b.is_finite() && *b > 0.0 && *b < t_end)
            .collect();
        breakpoints.sort_by(f64::total_cmp);
        let f0 = m.rhs(0.0, &y).map_err(at_start)?;
        m.fix_constant_field();
        let h = dop853::initial_step(
            &mut |tt, yy, out| m.rhs_into(tt, yy, out),
            0.0,
            &y,
            &f0,
            t_end,
            (options.rtol, options.atol),
            2 * n,
        )
        .map_err(at_start)?;
        Ok(Self {
            m,
            options,
            t: 0.0,
            y,
            f0,
            h,
            breakpoints,
            next_bp: 0,
            events,
            row: (vec![0.0; n], vec![0.0; n], modes),
            samples,
            next_sample,
            recorded: 0,
            steps: 0,
            history: History::new(n),
            lw: LocateWork::new(n),
            y_event: DVector::zeros(3 * n),
            kinds: Vec::with_capacity(2 * n + 2),
        })
    }

    /// Steps until a terminal status, then records it.
    ///
    /// # Errors
    /// A model error at an accepted state, or one that no smaller step got past.
    pub(super) fn run(mut self, cancel: &Cancel) -> Result<Run, CoreError> {
        // The DOP853 storage reused by every step (lent to the step being read).
        let mut ws = dop853::Workspace::new(3 * self.m.dof());
        let status = loop {
            match self.advance(cancel, &mut ws) {
                Ok(()) => {}
                Err(Halt::Status(k)) => break k,
                Err(Halt::Error(e)) => return Err(e),
            }
        };
        self.finish(status)
    }

    /// One pass: the budgets, a breakpoint reached, one accepted step, its first event, the
    /// samples up to it, and the event or the step's end.
    fn advance(&mut self, cancel: &Cancel, ws: &mut dop853::Workspace) -> Result<(), Halt> {
        self.check_budgets(cancel)?;
        self.snap_to_breakpoint()?;
        let stop_at = self
            .breakpoints
            .get(self.next_bp)
            .copied()
            .unwrap_or(self.options.t_end);
        let n = self.m.dof();
        self.y.rows_mut(2 * n, n).fill(0.0);
        ws.set_quadratures(
            2 * n,
            self.m.sliding_count(),
            super::locate::BOUND_TOLERANCE,
        );
        let step = self.step(ws, stop_at)?;
        let found = locate(&self.m, &step, &mut self.lw)?;
        self.sample_until(found.map_or(step.t1, |f| f.t), &step)?;
        match found {
            Some(event) => self.apply(event, &step),
            None => self.accept(&step),
        }
    }

    /// The terminal statuses checked before every step: `end`, `max_events`, `max_steps`,
    /// `interrupted`, in this order.
    fn check_budgets(&self, cancel: &Cancel) -> Result<(), Halt> {
        let t_end = self.options.t_end;
        let status = if self.t >= t_end || t_end - self.t <= 10.0 * ulp(self.t) {
            Kind::End
        } else if self.recorded >= self.options.max_events {
            Kind::MaxEvents
        } else if self.steps >= self.options.max_steps {
            Kind::MaxSteps
        } else if cancel.is_cancelled() {
            Kind::Interrupted
        } else {
            return Ok(());
        };
        Err(Halt::Status(status))
    }

    /// A breakpoint within 10 ulps counts as reached: `t` moves onto it and the field is
    /// re-evaluated with the force after the jump.
    fn snap_to_breakpoint(&mut self) -> Result<(), Halt> {
        let mut snapped = false;
        while self.next_bp < self.breakpoints.len()
            && self.breakpoints[self.next_bp] <= self.t + 10.0 * ulp(self.t)
        {
            if self.breakpoints[self.next_bp] > self.t {
                self.t = self.breakpoints[self.next_bp];
                snapped = true;
            }
            self.next_bp += 1;
        }
        if snapped {
            self.m
                .rhs_into(self.t, self.y.as_slice(), self.f0.as_mut_slice())?;
        }
        Ok(())
    }

    /// The samples at the requested times up to `t_stop` from the step's dense output.
    fn sample_until(&mut self, t_stop: f64, step: &Accepted) -> Result<(), Halt> {
        let times = &self.options.samples;
        while self.next_sample < times.len() && times[self.next_sample] <= t_stop {
            let ts = times[self.next_sample];
            self.samples.push(self.m.sample(ts, &step.state(ts))?);
            self.next_sample += 1;
        }
        Ok(())
    }

    /// Applies the event found on `step`: the state there with the event's constraint
    /// imposed, the new discrete state, the events recorded, and the field from there. When
    /// the recent events form a geometric accumulation whose remaining time is within the
    /// tolerance ([`super::accumulation`]), the continuation at its limit follows at the same
    /// instant (status `unresolved` when no sliding set is consistent there).
    fn apply(&mut self, event: Found, step: &Accepted) -> Result<(), Halt> {
        let (axis, which) = self.m.functions[event.function];
        // The located state into the spare storage, which becomes the state once the
        // transition succeeded (the state of a failed one stays the step's start).
        step.state_into(event.t, &mut self.y_event);
        let t = step.field_time(event.t);
        let mut kinds = std::mem::take(&mut self.kinds);
        let applied = self
            .m
            .transition(axis, which, t, &mut self.y_event, &mut kinds);
        if let Err(e) = applied {
            self.kinds = kinds;
            return Err(e.into());
        }
        self.t = t;
        std::mem::swap(&mut self.y, &mut self.y_event);
        self.record(&kinds);
        self.kinds = kinds;
        self.history.push(t, axis, which);
        if let Some(series) = self.history.detect(self.m.dof(), time_tolerance(t)) {
            let mut y = self.y.clone();
            match self.m.accumulate(&series.limits, t, &mut y)? {
                Some(kinds) => {
                    self.y = y;
                    self.record(&kinds);
                    self.history.clear();
                }
                None => return Err(Halt::Status(Kind::Unresolved)),
            }
        }
        self.m
            .rhs_into(self.t, self.y.as_slice(), self.f0.as_mut_slice())?;
        Ok(())
    }

    /// Records the events `(axis, kind)` at the current state, at most up to `max_events`
    /// (the run then stops with that status before its next step, so a run never stores more
    /// events than [`crate::robot::check_memory`] counts).
    fn record(&mut self, kinds: &[(usize, Kind)]) {
        let room = self.options.max_events.saturating_sub(self.recorded);
        let room = usize::try_from(room).unwrap_or(usize::MAX);
        let count = kinds.len().min(room);
        if count == 0 {
            return;
        }
        self.fill_row(self.t);
        let (q, dq, modes) = &self.row;
        for &(axis, kind) in &kinds[..count] {
            self.events.push(Event {
                t: self.t,
                axis: Some(axis),
                kind,
                q,
                dq,
                modes,
            });
        }
        self.recorded += count as u64;
    }

    /// The absolute state at `t` and the modes into [`Stepper::row`].
    fn fill_row(&mut self, t: f64) {
        let (q, dq, modes) = &mut self.row;
        self.m.absolute_into(t, &self.y, q, dq);
        self.m.modes_into(modes);
    }

    /// Moves to the end of a step without event (the field there is its last stage, or the
    /// field after the jump when it ends on a breakpoint).
    fn accept(&mut self, step: &Accepted) -> Result<(), Halt> {
        self.t = step.t1;
        self.y.copy_from(step.end_state());
        if self
            .breakpoints
            .get(self.next_bp)
            .is_some_and(|b| *b <= self.t)
        {
            self.m
                .rhs_into(self.t, self.y.as_slice(), self.f0.as_mut_slice())?;
        } else {
            self.f0.copy_from_slice(step.end_field());
        }
        Ok(())
    }

    /// The run with its terminal event (at `t_end` for `end`, whose remaining samples are
    /// taken at the final state: the last step may end a few ulps short of `t_end`).
    fn finish(mut self, status: Kind) -> Result<Run, CoreError> {
        if status == Kind::End {
            while self.next_sample < self.options.samples.len() {
                match self
                    .m
                    .sample(self.options.samples[self.next_sample], &self.y)
                {
                    Ok(s) => self.samples.push(s),
                    Err(Stop::NonFinite) => break,
                    Err(Stop::Error(e)) => return Err(e),
                }
                self.next_sample += 1;
            }
        }
        let t_last = if status == Kind::End {
            self.options.t_end
        } else {
            self.t
        };
        self.fill_row(t_last);
        let (q, dq, modes) = &self.row;
        self.events.push(Event {
            t: t_last,
            axis: None,
            kind: status,
            q,
            dq,
            modes,
        });
        Ok(Run {
            events: self.events,
            samples: self.samples,
            steps: self.steps,
        })
    }
}

//! A finished robot [`Run`] as flat columns (the layout the bindings hand out as arrays and
//! pickle), and back: [`Run::from_columns`] rebuilds a run and checks every structural rule of
//! the integrator's output, so a stored or shipped run is never used unchecked, and
//! [`Columns::check_replay`] compares stored columns with those of the run simulated again
//! from the same inputs, bit for bit. A run's worst-case memory is known before it starts
//! ([`check_memory`]).

use super::integrator::{Event, Events, Kind, Run, Sample};
use crate::error::CoreError;
use crate::memory::{Budget, human};
use crate::mode::Mode;
use nalgebra::DVector;
use std::mem::size_of;

const F64: u64 = size_of::<f64>() as u64;
const MODE: u64 = size_of::<Mode>() as u64;

/// Bytes one event of an `n`-DOF run takes at most: its row of the stored [`Events`] (time,
/// axis, kind, `n` positions, `n` velocities and `n` modes) counted three times (the columns
/// grow by doubling, and while one grows its old and new storage exist together), and its
/// row of the [`Columns`] the run is handed out as (time, axis, kind, positions, velocities,
/// modes), which exist together while the run is converted.
pub fn event_bytes(n: usize) -> u64 {
    let n = n as u64;
    let stored_row =
        F64 + size_of::<Option<usize>>() as u64 + size_of::<Kind>() as u64 + n * (2 * F64 + MODE);
    let stored = 3 * stored_row;
    let row = F64 + size_of::<i64>() as u64 + 1 + n * (2 * F64 + 1);
    stored + row
}

/// Bytes one sample of an `n`-DOF run takes at most: the stored [`Sample`] (the list is
/// reserved at its final length), its five vectors of `n` values (`q`, `dq`, `tau`, `u`,
/// `sigma`) and `n` modes, and its row of the [`Columns`] (time, five vectors, modes).
pub fn sample_bytes(n: usize) -> u64 {
    let n = n as u64;
    let stored = size_of::<Sample>() as u64 + n * (5 * F64 + MODE);
    let row = F64 + n * (5 * F64 + 1);
    stored + row
}

/// Checks the worst-case memory of an `n`-DOF run of up to `max_events` events after the
/// start (the start and the terminal event are stored too: `max_events + 2` events of
/// [`event_bytes`]) and `samples` samples (of [`sample_bytes`]) against `budget`; returns the
/// bytes needed.
///
/// # Errors
/// Above the budget: names the argument with the larger share (`max_events` or `samples`),
/// the bytes needed (events and samples, each as a count times its bytes) and the budget.
pub fn check_memory(
    n: usize,
    max_events: u64,
    samples: usize,
    budget: &Budget,
) -> Result<u128, CoreError> {
    let (eb, sb) = (event_bytes(n), sample_bytes(n));
    let events = (u128::from(max_events) + 2) * u128::from(eb);
    let m = samples as u128;
    let need = events + m * u128::from(sb);
    if need > u128::from(budget.bytes) {
        let name = if events >= m * u128::from(sb) {
            "max_events"
        } else {
            "samples"
        };
        return Err(CoreError::over_budget(
            name,
            format!(
                "a robot run of {n} degree{} of freedom with up to max_events = {max_events} \
                 events and {m} samples needs {need} bytes ({}: ({max_events} + 2) x {eb} \
                 bytes per event + {m} x {sb} bytes per sample), more than the memory budget \
                 of {budget}",
                if n == 1 { "" } else { "s" },
                human(need)
            ),
            need,
            budget.bytes,
        ));
    }
    Ok(need)
}

/// The modes an axis of a robot run can be in (the terminal modes of the exact engine never
/// occur: the terminal event keeps every axis's mode).
pub const ROBOT_MODES: [Mode; 5] = [
    Mode::SigmaPlus,
    Mode::SigmaMinus,
    Mode::SlidePlus,
    Mode::SlideMinus,
    Mode::Rest,
];

impl Kind {
    /// The kind with this one-byte code, if any.
    pub fn from_code(code: u8) -> Option<Kind> {
        Kind::ALL.get(usize::from(code)).copied()
    }
}

/// A row-major table of `rows x cols` values (`data.len()` must be `rows * cols`).
#[derive(Debug, Clone, PartialEq)]
pub struct Table<T> {
    /// Number of columns (the degrees of freedom).
    pub cols: usize,
    /// The values, row after row.
    pub data: Vec<T>,
}

/// A run as columns: samples `(t, q, dq, tau, u, sigma, mode)` (`m` rows), events
/// `(t, axis, kind, q, dq, mode)` (`k` rows; `axis` -1 for none), kinds and modes as their
/// one-byte codes ([`Kind::ALL`], [`Mode::ALL`]), and the step count.
#[derive(Debug, Clone, PartialEq)]
pub struct Columns {
    /// Sample times, s, (m,).
    pub sample_t: Vec<f64>,
    /// Positions at the samples, (m, n).
    pub sample_q: Table<f64>,
    /// Velocities at the samples, (m, n).
    pub sample_dq: Table<f64>,
    /// Applied generalized forces at the samples, (m, n).
    pub sample_tau: Table<f64>,
    /// Axis commands at the samples, (m, n).
    pub sample_u: Table<f64>,
    /// `sigma` at the samples, (m, n).
    pub sample_sigma: Table<f64>,
    /// Mode codes at the samples, (m, n).
    pub sample_mode: Table<u8>,
    /// Event times, s, (k,).
    pub event_t: Vec<f64>,
    /// Axis of each event, -1 for `start` and the terminal event, (k,).
    pub event_axis: Vec<i64>,
    /// Kind codes, (k,).
    pub event_kind: Vec<u8>,
    /// Positions after each event, (k, n).
    pub event_q: Table<f64>,
    /// Velocities after each event, (k, n).
    pub event_dq: Table<f64>,
    /// Mode codes after each event, (k, n).
    pub event_mode: Table<u8>,
    /// Step attempts.
    pub steps: u64,
}

fn bad(name: &'static str, rule: impl Into<String>) -> CoreError {
    CoreError::InvalidInput {
        name,
        rule: rule.into(),
    }
}

fn rows<T: Copy>(name: &'static str, t: &Table<T>, rows: usize, n: usize) -> Result<(), CoreError> {
    if t.cols != n || t.data.len() != rows * n {
        return Err(bad(
            name,
            format!(
                "must have shape ({rows}, {n}), got {} values in {} columns",
                t.data.len(),
                t.cols
            ),
        ));
    }
    Ok(())
}

fn row<T: Copy>(t: &Table<T>, r: usize) -> &[T] {
    &t.data[r * t.cols..(r + 1) * t.cols]
}

fn modes(name: &'static str, codes: &[u8]) -> Result<Vec<Mode>, CoreError> {
    codes
        .iter()
        .map(|&c| {
            Mode::from_code(c)
                .filter(|m| ROBOT_MODES.contains(m))
                .ok_or_else(|| {
                    bad(
                        name,
                        format!(
                            "mode code {c} is not a robot mode (codes {:?})",
                            ROBOT_MODES.map(|m| m as u8)
                        ),
                    )
                })
        })
        .collect()
}

fn times(name: &'static str, t: &[f64]) -> Result<(), CoreError> {
    if let Some(i) = t.iter().position(|v| !v.is_finite()) {
        return Err(bad(
            name,
            format!("times must be finite, got {} at {i}", t[i]),
        ));
    }
    if let Some(i) = t.windows(2).position(|w| w[1] < w[0]) {
        return Err(bad(
            name,
            format!(
                "times must be non-decreasing, got {} then {} at {i}",
                t[i],
                t[i + 1]
            ),
        ));
    }
    Ok(())
}

impl Columns {
    /// Checks what the columns of every run of [`super::simulate`] satisfy: at least one
    /// degree of freedom; consistent lengths and shapes; known kind and robot mode codes;
    /// `start` at `t = 0` first, exactly one terminal event, last; axis -1 on those two and a
    /// valid axis index on every other; finite non-decreasing event times; finite
    /// non-decreasing sample times within `[0, final time]`. States are not required to be
    /// finite (an exploding plant's last values may not be).
    ///
    /// # Errors
    /// [`CoreError::InvalidInput`] naming the column (`event_kind`, `sample_q`, ...) and the
    /// rule broken.
    pub fn validate(&self) -> Result<(), CoreError> {
        let (k, n) = self.check_shapes()?;
        self.check_times(k)?;
        let kinds = self.check_kinds(k)?;
        self.check_axes(&kinds, n)?;
        modes("event_mode", &self.event_mode.data)?;
        modes("sample_mode", &self.sample_mode.data)?;
        Ok(())
    }

    /// At least two events and one degree of freedom, and every column's length and shape
    /// consistent with them; returns `(events, dof)`.
    fn check_shapes(&self) -> Result<(usize, usize), CoreError> {
        let c = self;
        let k = c.event_t.len();
        if k < 2 {
            return Err(bad(
                "event_t",
                format!("a run has at least a start and a terminal event, got {k} events"),
            ));
        }
        let n = c.event_q.cols;
        if n == 0 {
            return Err(bad("event_q", "a run has at least one degree of freedom"));
        }
        for (name, len) in [
            ("event_axis", c.event_axis.len()),
            ("event_kind", c.event_kind.len()),
        ] {
            if len != k {
                return Err(bad(
                    name,
                    format!("must have one entry per event ({k}), got {len}"),
                ));
            }
        }
        rows("event_q", &c.event_q, k, n)?;
        rows("event_dq", &c.event_dq, k, n)?;
        rows("event_mode", &c.event_mode, k, n)?;
        let m = c.sample_t.len();
        for (name, t) in [
            ("sample_q", &c.sample_q),
            ("sample_dq", &c.sample_dq),
            ("sample_tau", &c.sample_tau),
            ("sample_u", &c.sample_u),
            ("sample_sigma", &c.sample_sigma),
        ] {
            rows(name, t, m, n)?;
        }
        rows("sample_mode", &c.sample_mode, m, n)?;
        Ok((k, n))
    }

    /// Finite non-decreasing event times from `t = 0`, and finite non-decreasing sample times
    /// within `[0, final time]` (`k` events).
    fn check_times(&self, k: usize) -> Result<(), CoreError> {
        let c = self;
        times("event_t", &c.event_t)?;
        if c.event_t[0] != 0.0 {
            return Err(bad(
                "event_t",
                format!("the start event is at t = 0, got {}", c.event_t[0]),
            ));
        }
        times("sample_t", &c.sample_t)?;
        let t_last = c.event_t[k - 1];
        if let Some(&t) = c.sample_t.iter().find(|&&t| !(0.0..=t_last).contains(&t)) {
            return Err(bad(
                "sample_t",
                format!("sample times lie in [0, final time = {t_last}], got {t}"),
            ));
        }
        Ok(())
    }

    /// Known kind codes, `start` first, exactly one terminal event, last (`k` events);
    /// returns the kinds.
    fn check_kinds(&self, k: usize) -> Result<Vec<Kind>, CoreError> {
        let kinds = self
            .event_kind
            .iter()
            .map(|&code| {
                Kind::from_code(code).ok_or_else(|| {
                    bad(
                        "event_kind",
                        format!(
                            "kind code {code} is unknown (codes 0..{})",
                            Kind::ALL.len() - 1
                        ),
                    )
                })
            })
            .collect::<Result<Vec<_>, _>>()?;
        if kinds[0] != Kind::Start {
            return Err(bad(
                "event_kind",
                format!("the first event is start, got {}", kinds[0].name()),
            ));
        }
        if !kinds[k - 1].is_terminal() {
            return Err(bad(
                "event_kind",
                format!("the last event is terminal, got {}", kinds[k - 1].name()),
            ));
        }
        if let Some(i) = kinds[1..k - 1]
            .iter()
            .position(|x| x.is_terminal() || *x == Kind::Start)
        {
            return Err(bad(
                "event_kind",
                format!(
                    "only the first event is start and only the last terminal, got {} at {}",
                    kinds[i + 1].name(),
                    i + 1
                ),
            ));
        }
        Ok(kinds)
    }

    /// Axis -1 on the start and terminal events and an index in `[0, n)` on every other.
    fn check_axes(&self, kinds: &[Kind], n: usize) -> Result<(), CoreError> {
        let k = kinds.len();
        for (i, &a) in self.event_axis.iter().enumerate() {
            if i == 0 || i == k - 1 {
                if a != -1 {
                    return Err(bad(
                        "event_axis",
                        format!("the start and terminal events belong to no axis (-1), got {a}"),
                    ));
                }
            } else if !usize::try_from(a).is_ok_and(|j| j < n) {
                return Err(bad(
                    "event_axis",
                    format!(
                        "event {i} ({}) has axis {a}, not in [0, {n})",
                        kinds[i].name()
                    ),
                ));
            }
        }
        Ok(())
    }

    /// Number of degrees of freedom.
    pub fn dof(&self) -> usize {
        self.event_q.cols
    }

    /// The bounds `(max_events, max_steps)` a replay of these (stored) columns runs with,
    /// from the run's own: one more than the events it recorded after the start and one more
    /// than the step attempts it took, unless its own bound was lower. A run of the integrator
    /// is the same under any bounds its events and steps do not reach (a bound only stops a
    /// run, or cuts a burst of events, once reached), so the replay of a genuine run is the
    /// run, and the replay of a forged one costs at most what the stored run claims.
    pub fn replay_bounds(&self, max_events: u64, max_steps: u64) -> (u64, u64) {
        let recorded = (self.event_t.len() as u64).saturating_sub(2);
        (
            max_events.min(recorded.saturating_add(1)),
            max_steps.min(self.steps.saturating_add(1)),
        )
    }

    /// Checks that these (stored) columns are `replay`'s bit for bit, `replay` being the run
    /// simulated again from the inputs the stored one was made with: the run is deterministic,
    /// so any difference is a change to the stored run.
    ///
    /// # Errors
    /// [`CoreError::InvalidInput`] naming the first column that differs (in the order of
    /// [`Columns`]) and its first row, with the stored and the replayed values.
    pub fn check_replay(&self, replay: &Columns) -> Result<(), CoreError> {
        let f =
            |name, a: &[f64], cols, b: &[f64]| first_row(name, a, cols, b, |v: &f64| v.to_bits());
        f("sample_t", &self.sample_t, 1, &replay.sample_t)?;
        for (name, a, b) in [
            ("sample_q", &self.sample_q, &replay.sample_q),
            ("sample_dq", &self.sample_dq, &replay.sample_dq),
            ("sample_tau", &self.sample_tau, &replay.sample_tau),
            ("sample_u", &self.sample_u, &replay.sample_u),
            ("sample_sigma", &self.sample_sigma, &replay.sample_sigma),
        ] {
            f(name, &a.data, a.cols.max(1), &b.data)?;
        }
        let code = |v: &u8| u64::from(*v);
        let m = &self.sample_mode;
        first_row(
            "sample_mode",
            &m.data,
            m.cols.max(1),
            &replay.sample_mode.data,
            code,
        )?;
        f("event_t", &self.event_t, 1, &replay.event_t)?;
        let axis = |v: &i64| *v as u64;
        first_row("event_axis", &self.event_axis, 1, &replay.event_axis, axis)?;
        first_row("event_kind", &self.event_kind, 1, &replay.event_kind, code)?;
        let (q, dq, em) = (&self.event_q, &self.event_dq, &self.event_mode);
        f("event_q", &q.data, q.cols.max(1), &replay.event_q.data)?;
        f("event_dq", &dq.data, dq.cols.max(1), &replay.event_dq.data)?;
        first_row(
            "event_mode",
            &em.data,
            em.cols.max(1),
            &replay.event_mode.data,
            code,
        )?;
        if self.steps != replay.steps {
            return Err(bad(
                "steps",
                format!(
                    "the run holds {} step attempts, its replay from the same inputs takes {}",
                    self.steps, replay.steps
                ),
            ));
        }
        Ok(())
    }

    /// The last event's kind (the status of a valid run), if its code is known.
    pub fn status(&self) -> Option<Kind> {
        self.event_kind.last().and_then(|&c| Kind::from_code(c))
    }
}

/// The first row (of `cols` values) where `stored` and `replay` differ by `key`, as the error
/// of [`Columns::check_replay`]; a different length differs at the first missing row.
fn first_row<T: std::fmt::Debug>(
    name: &'static str,
    stored: &[T],
    cols: usize,
    replay: &[T],
    key: impl Fn(&T) -> u64,
) -> Result<(), CoreError> {
    let n = stored.len().min(replay.len());
    let at = (0..n)
        .find(|&i| key(&stored[i]) != key(&replay[i]))
        .or((stored.len() != replay.len()).then_some(n));
    let Some(i) = at else {
        return Ok(());
    };
    let r = i / cols;
    let row = |v: &[T]| {
        v.get(r * cols..((r + 1) * cols).min(v.len()))
            .filter(|row| !row.is_empty())
            .map_or_else(|| "no such row".to_string(), |row| format!("{row:?}"))
    };
    Err(bad(
        name,
        format!(
            "row {r} is not the run's replay from the inputs it was made with: the run holds \
             {}, the replay gives {} ({} and {} rows)",
            row(stored),
            row(replay),
            stored.len() / cols,
            replay.len() / cols
        ),
    ))
}

/// The values of `items` in a vector reserved for `len` of them.
fn exact<T>(len: usize, items: impl Iterator<Item = T>) -> Vec<T> {
    let mut v = Vec::with_capacity(len);
    v.extend(items);
    v
}

impl Run {
    /// Number of degrees of freedom.
    pub fn dof(&self) -> usize {
        self.events.dof()
    }

    /// The run as columns (inverse of [`Run::from_columns`]).
    pub fn to_columns(&self) -> Columns {
        let n = self.dof();
        let s = &self.samples;
        let e = &self.events;
        // Every column is allocated at its final length (the bound of [`check_memory`]).
        let table = |f: &dyn Fn(&Sample) -> &DVector<f64>| Table {
            cols: n,
            data: exact(s.len() * n, s.iter().flat_map(|x| f(x).iter().copied())),
        };
        let etable = |values: &[f64]| Table {
            cols: n,
            data: values.to_vec(),
        };
        Columns {
            sample_t: s.iter().map(|x| x.t).collect(),
            sample_q: table(&|x| &x.q),
            sample_dq: table(&|x| &x.dq),
            sample_tau: table(&|x| &x.tau),
            sample_u: table(&|x| &x.u),
            sample_sigma: table(&|x| &x.sigma),
            sample_mode: Table {
                cols: n,
                data: exact(
                    s.len() * n,
                    s.iter().flat_map(|x| x.modes.iter().map(|&m| m as u8)),
                ),
            },
            event_t: e.times().to_vec(),
            event_axis: e
                .axes()
                .iter()
                .map(|x| x.map_or(-1, |a| i64::try_from(a).unwrap_or(i64::MAX)))
                .collect(),
            event_kind: e.kinds().iter().map(|&x| x as u8).collect(),
            event_q: etable(e.positions()),
            event_dq: etable(e.velocities()),
            event_mode: Table {
                cols: n,
                data: e.modes().iter().map(|&m| m as u8).collect(),
            },
            steps: self.steps,
        }
    }

    /// Rebuilds a run from its columns after [`Columns::validate`].
    ///
    /// # Errors
    /// As [`Columns::validate`].
    ///
    /// # Panics
    /// Never: the codes are validated first.
    pub fn from_columns(c: &Columns) -> Result<Run, CoreError> {
        c.validate()?;
        let k = c.event_t.len();
        let m = c.sample_t.len();
        let n = c.event_q.cols;
        let mut events = Events::with_capacity(n, k);
        for i in 0..k {
            let kind = Kind::from_code(c.event_kind[i]).expect("validated kind code");
            let axis = if i == 0 || i == k - 1 {
                None
            } else {
                usize::try_from(c.event_axis[i]).ok()
            };
            events.push(Event {
                t: c.event_t[i],
                axis,
                kind,
                q: row(&c.event_q, i),
                dq: row(&c.event_dq, i),
                modes: &modes("event_mode", row(&c.event_mode, i))?,
            });
        }
        let mut samples = Vec::with_capacity(m);
        for (i, &t) in c.sample_t.iter().enumerate() {
            samples.push(Sample {
                t,
                q: DVector::from_row_slice(row(&c.sample_q, i)),
                dq: DVector::from_row_slice(row(&c.sample_dq, i)),
                tau: DVector::from_row_slice(row(&c.sample_tau, i)),
                u: DVector::from_row_slice(row(&c.sample_u, i)),
                sigma: DVector::from_row_slice(row(&c.sample_sigma, i)),
                modes: modes("sample_mode", row(&c.sample_mode, i))?,
            });
        }
        Ok(Run {
            events,
            samples,
            steps: c.steps,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Axis;
    use crate::cancel::NEVER;
    use crate::robot::{AxisReference, ClosedLoop, RobotOptions, Torsional, simulate};

    fn run() -> Run {
        run_with(1000, 100_000)
    }

    fn run_with(max_events: u64, max_steps: u64) -> Run {
        let plant = Torsional::new(0.0206, 0.05).unwrap();
        let axis = Axis::from_physical(0.0206, 0.05, 0.1, 1.0, 0.0).unwrap();
        let refs: Vec<AxisReference> = vec![Box::new(0.0)];
        let lp = ClosedLoop::new(&plant, &plant, vec![axis], refs, None).unwrap();
        let samples = (0..=10).map(|i| 0.5 * f64::from(i)).collect();
        let o = RobotOptions::new(5.0, 1e-10, 1e-12, max_events, max_steps, samples).unwrap();
        let q0 = DVector::from_row_slice(&[0.5]);
        let dq0 = DVector::from_row_slice(&[1.5]);
        simulate(&lp, &q0, &dq0, &o, &NEVER).unwrap()
    }

    #[test]
    fn a_replay_within_the_run_s_bounds_is_the_run_and_a_change_is_named() {
        // Ended at t_end, on max_events, on max_steps: each replays to itself within the
        // bounds derived from it.
        for (me, ms) in [(1000, 100_000), (5, 100_000), (1000, 40)] {
            let c = run_with(me, ms).to_columns();
            let (e, s) = c.replay_bounds(me, ms);
            assert!(e <= me && s <= ms);
            c.check_replay(&run_with(e, s).to_columns()).unwrap();
        }
        let good = run().to_columns();
        let mut bad = good.clone();
        bad.sample_q.data[7] += 1e-12;
        let msg = bad.check_replay(&good).unwrap_err().to_string();
        assert!(
            msg.contains("sample_q: row 7 is not the run's replay"),
            "{msg}"
        );
        let mut bad = good.clone();
        bad.steps += 1;
        let msg = bad.check_replay(&good).unwrap_err().to_string();
        assert!(msg.contains("invalid input steps"), "{msg}");
        let short = run_with(5, 100_000).to_columns();
        let msg = good.check_replay(&short).unwrap_err().to_string();
        assert!(
            msg.contains("sample_t: row 4") && msg.contains("no such row"),
            "{msg}"
        );
    }

    #[test]
    fn columns_round_trip() {
        let r = run();
        assert!(
            r.events.len() > 10 && r.samples.len() == 11,
            "{}",
            r.events.len()
        );
        assert_eq!(Run::from_columns(&r.to_columns()).unwrap(), r);
    }

    #[test]
    fn corrupted_columns_are_refused_with_the_column_named() {
        let good = run().to_columns();
        let k = good.event_t.len();
        let check = |f: &dyn Fn(&mut Columns), want: &str| {
            let mut c = good.clone();
            f(&mut c);
            let msg = Run::from_columns(&c).unwrap_err().to_string();
            assert!(msg.contains(want), "{want:?} not in {msg}");
        };
        check(&|c| c.event_kind[1] = 99, "kind code 99 is unknown");
        check(&|c| c.event_kind[k - 1] = 1, "the last event is terminal");
        check(
            &|c| c.event_kind[1] = Kind::End as u8,
            "only the last terminal",
        );
        check(&|c| c.event_kind[0] = 1, "the first event is start");
        check(&|c| c.event_axis[1] = 5, "not in [0, 1)");
        check(&|c| c.event_axis[0] = 0, "belong to no axis");
        check(&|c| c.event_t[2] = -1.0, "non-decreasing");
        check(&|c| c.event_t[1] = f64::NAN, "must be finite");
        check(&|c| c.event_t[0] = 0.1, "at t = 0");
        check(
            &|c| c.event_mode.data[0] = Mode::End as u8,
            "not a robot mode",
        );
        check(&|c| c.sample_mode.data[3] = 200, "not a robot mode");
        check(&|c| c.sample_t[10] = 6.0, "final time");
        check(&|c| c.sample_q.data.truncate(1), "invalid input sample_q");
        check(&|c| c.event_dq.cols = 2, "invalid input event_dq");
        check(&|c| c.event_axis.truncate(1), "one entry per event");
        check(
            &|c| {
                c.event_t.truncate(1);
            },
            "at least a start and a terminal",
        );
    }
}

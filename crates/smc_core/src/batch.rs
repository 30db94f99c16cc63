//! Many independent runs at once: per-sample outcomes without storing events (SPEC §4, §8).
//!
//! Each sample is one [`Stepper`] consumed on the fly, so memory is that of the output slices
//! only. Samples are independent, so results do not depend on the number of threads.

use crate::axis::Axis;
use crate::basin::{Basin, UNDECIDED};
use crate::cancel::{Cancel, NEVER, Ran};
use crate::engine::{Landing, Options, Stepper, advance, landing};
use crate::error::{CoreError, finite_input};
use crate::mode::{Event, EventKind, Mode};
pub use crate::outcome::{Outcome, OutcomeFold, RunStatus};
use crate::trajectory::CANCEL_CHECK_EVENTS;
use nalgebra::Vector2;
use rayon::prelude::*;
use std::collections::HashMap;
use std::sync::{Arc, Mutex, OnceLock};

/// Samples per rayon task: large enough to amortise scheduling, small enough to balance.
const CHUNK: usize = 1024;

/// Stopping rules of a batch run.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RunOptions {
    /// Horizon, s (`None`: no horizon).
    t_end: Option<f64>,
    /// Certified settling tolerance on `|x1 - xd|` (SPEC §4).
    settle_tol: Option<f64>,
    /// Stop at the first arrival in `Sigma00` (the basin label is then decided).
    stop_at_arrival: bool,
    /// Bound on the events after the start (SPEC §2).
    max_events: u64,
}

impl RunOptions {
    /// Validated options: at least one of `t_end`, `settle_tol`, `stop_at_arrival`.
    ///
    /// # Errors
    /// As [`Options::new`] for the values given, or no stopping rule at all.
    pub fn new(
        t_end: Option<f64>,
        settle_tol: Option<f64>,
        stop_at_arrival: bool,
        max_events: u64,
    ) -> Result<Self, CoreError> {
        if t_end.is_none() && settle_tol.is_none() {
            if !stop_at_arrival {
                return Err(CoreError::input(
                    "t_end",
                    "a batch needs a stopping rule: t_end, settle_tol or stop_at_arrival \
                     (the oscillation never ends in finite time)",
                ));
            }
            // Arrival in Sigma00 always comes within 3 events (SPEC §4).
        } else {
            Options::new(t_end, settle_tol, max_events)?;
        }
        Ok(Self {
            t_end,
            settle_tol,
            stop_at_arrival,
            max_events,
        })
    }

    /// The horizon, s.
    pub fn t_end(&self) -> Option<f64> {
        self.t_end
    }
    /// The settling tolerance.
    pub fn settle_tol(&self) -> Option<f64> {
        self.settle_tol
    }
    /// Whether each sample stops at its first arrival in `Sigma00`.
    pub fn stop_at_arrival(&self) -> bool {
        self.stop_at_arrival
    }
    /// The bound on events after the start.
    pub fn max_events(&self) -> u64 {
        self.max_events
    }

    /// The engine's stopping rules of one sample.
    pub(crate) fn options(&self) -> Options {
        Options {
            t_end: self.t_end,
            settle_tol: self.settle_tol,
            max_events: self.max_events,
        }
    }
}

/// Runs one sample from the error state `e0` and folds its events into an [`Outcome`],
/// without storing them.
///
/// # Errors
/// `e0` not finite.
///
/// # Panics
/// Never: a run that is never cancelled always finishes.
pub fn run(axis: Axis, e0: Vector2<f64>, opts: &RunOptions) -> Result<Outcome, CoreError> {
    Ok(run_with_tails(axis, e0, opts, None, &NEVER)?
        .expect("a run that is never cancelled finishes"))
}

/// Longest tail worth caching (events): beyond it, runs step on their own.
const TAIL_CAP: u64 = 100_000;

/// The common future of every run that leaves a corner `(0, -+beta)` after a slide: all
/// trajectories leaving `(0, +-beta)` have identical futures (SPEC §4), so a batch whose
/// samples share their parameters computes those events once, at relative times from the
/// corner, and every sample that reaches a corner finishes from them (its times then differ
/// from a run stepped on its own by the rounding of one addition, below 1e-15 relative).
#[derive(Debug, Clone)]
pub struct Tails {
    axis: Axis,
    /// From `(0, -beta)` (after `slide+`) and from `(0, beta)` (after `slide-`), each from its
    /// `start` at relative time 0 to its terminal event.
    from: [Vec<Event>; 2],
}

impl Tails {
    /// The tails of `axis` under `opts`, or `None` when they are not needed (stop at arrival,
    /// no horizon nor tolerance) or too long to cache.
    pub fn new(axis: Axis, opts: &RunOptions) -> Option<Self> {
        if opts.stop_at_arrival || (opts.t_end.is_none() && opts.settle_tol.is_none()) {
            return None;
        }
        let cap = opts.max_events.min(TAIL_CAP);
        let options = Options {
            t_end: opts.t_end,
            settle_tol: opts.settle_tol,
            max_events: cap,
        };
        let tail = |v: f64| -> Option<Vec<Event>> {
            let events: Vec<Event> = Stepper::new(axis, Vector2::new(0.0, v), options)
                .ok()?
                .collect();
            // Cut by the cap rather than by the run's own rules: do not cache.
            let cut = events.last()?.kind == EventKind::MaxEvents && cap < opts.max_events;
            (!cut).then_some(events)
        };
        Some(Self {
            axis,
            from: [tail(-axis.beta())?, tail(axis.beta())?],
        })
    }

    /// The tails of a batch whose samples share their parameters (`None` otherwise, or when
    /// [`Tails::new`] gives none).
    pub fn new_for(inputs: &BatchInputs<'_>, opts: &RunOptions) -> Option<Self> {
        let shared = inputs.shared_axis().ok().flatten();
        shared.and_then(|axis| Self::new(axis, opts))
    }

    /// Completes `out` from the corner reached by the `slide_end` event `corner`, after
    /// `count` events (after the start) of the run, applying the stopping rules in the order
    /// of [`Stepper::next_event`]: settling first, then the horizon, then `max_events`.
    pub fn finish(&self, out: &mut Outcome, corner: &Event, mut count: u64, opts: &RunOptions) {
        let tail = &self.from[usize::from(corner.x[1] > 0.0)];
        let t_end = opts.t_end.unwrap_or(f64::INFINITY);
        let mut prev = *corner;
        for te in &tail[1..] {
            let t = corner.t + te.t;
            if te.kind == EventKind::Settled && t <= t_end {
                out.status = RunStatus::Settled;
                out.settle_time = t;
                out.t_final = t;
                out.e_final = te.x;
                return;
            }
            if te.kind == EventKind::Settled || te.kind == EventKind::End || t >= t_end {
                out.status = RunStatus::End;
                out.t_final = t_end;
                out.e_final = advance(&self.axis, prev.x, prev.mode, t_end - prev.t);
                return;
            }
            if te.kind == EventKind::MaxEvents || count >= opts.max_events {
                break;
            }
            count += 1;
            if te.kind == EventKind::Switch {
                out.n_switches += 1;
            }
            prev = Event { t, ..*te };
        }
        out.status = RunStatus::MaxEvents;
        out.t_final = prev.t;
        out.e_final = prev.x;
    }
}

/// [`run`], finishing from the cached `tails` (which must be those of `axis` and `opts`) once
/// the run reaches a corner.
///
/// Checks `cancel` every [`CANCEL_CHECK_EVENTS`] events: `None` if it was set before the run
/// finished (so one long sample cannot hold up an interruption; pass
/// [`crate::cancel::NEVER`] for a run that is never interrupted).
///
/// # Errors
/// `e0` not finite.
pub fn run_with_tails(
    axis: Axis,
    e0: Vector2<f64>,
    opts: &RunOptions,
    tails: Option<&Tails>,
    cancel: &Cancel,
) -> Result<Option<Outcome>, CoreError> {
    let beta = axis.beta();
    // A horizon-free, tolerance-free run is bounded by arrival (<= 3 events) and max_events.
    let mut stepper = Stepper::new(axis, e0, opts.options())?;
    let mut fold = OutcomeFold::new(beta, e0);
    let mut until_check = CANCEL_CHECK_EVENTS;
    while let Some(ev) = stepper.next_event() {
        if fold.observe(&ev) && opts.stop_at_arrival && !ev.kind.is_terminal() {
            fold.arrived();
            break;
        }
        if let (EventKind::SlideEnd, Some(tails)) = (ev.kind, tails) {
            tails.finish(fold.outcome_mut(), &ev, stepper.recorded(), opts);
            break;
        }
        if !fold.outcome().arrival_time.is_nan() {
            // After the first arrival a switch only adds to n_switches (the terminal event
            // sets the final time and state): take them without building events.
            let k = stepper.skip_switches((until_check - 1) as u64);
            fold.outcome_mut().n_switches += k;
            until_check -= k as usize;
        }
        until_check -= 1;
        if until_check == 0 {
            if cancel.is_cancelled() {
                return Ok(None);
            }
            until_check = CANCEL_CHECK_EVENTS;
        }
    }
    Ok(Some(fold.finish()))
}

/// The error of a non-finite input value at flat sample index `index`, naming the input
/// (`InvalidParameter` for `b`, `alpha`, `beta`, `d`; `InvalidInput` for the others).
pub fn non_finite(name: &'static str, index: usize) -> CoreError {
    let rule = format!("must be finite: non-finite value at flat index {index}");
    if matches!(name, "b" | "alpha" | "beta" | "d") {
        CoreError::InvalidParameter { name, rule }
    } else {
        CoreError::input(name, rule)
    }
}

/// One input column: a scalar shared by all samples or one value per sample.
#[derive(Debug, Clone, Copy)]
pub enum Column<'a> {
    /// The same value for every sample.
    Scalar(f64),
    /// One value per sample (indexed by the global sample index).
    Values(&'a [f64]),
}

impl Column<'_> {
    /// The value of sample `i`.
    #[inline]
    pub fn get(&self, i: usize) -> f64 {
        match self {
            Column::Scalar(v) => *v,
            Column::Values(v) => v[i],
        }
    }

    /// `None` for a scalar, the number of values otherwise.
    #[allow(clippy::len_without_is_empty)] // a scalar has no length, not an empty one
    pub fn len(&self) -> Option<usize> {
        match self {
            Column::Scalar(_) => None,
            Column::Values(v) => Some(v.len()),
        }
    }
}

/// The inputs of a batch: absolute initial states, parameters and targets per sample.
#[derive(Debug, Clone, Copy)]
pub struct BatchInputs<'a> {
    /// Initial position.
    pub x1: Column<'a>,
    /// Initial velocity.
    pub x2: Column<'a>,
    /// `b`, 1/s.
    pub b: Column<'a>,
    /// `alpha`.
    pub alpha: Column<'a>,
    /// `beta`.
    pub beta: Column<'a>,
    /// `d`.
    pub d: Column<'a>,
    /// Regulator target `xd`.
    pub target: Column<'a>,
}

impl BatchInputs<'_> {
    /// Number of samples: the common length of the per-sample columns (1 if all are scalars).
    ///
    /// # Errors
    /// Per-sample columns of different lengths.
    #[allow(clippy::len_without_is_empty)] // a batch always has at least one sample
    pub fn len(&self) -> Result<usize, CoreError> {
        Ok(self.rows()?.unwrap_or(1))
    }

    /// The columns by name, in the order `x1, x2, b, alpha, beta, d, target`.
    fn named(&self) -> [(&'static str, Column<'_>); 7] {
        [
            ("x1", self.x1),
            ("x2", self.x2),
            ("b", self.b),
            ("alpha", self.alpha),
            ("beta", self.beta),
            ("d", self.d),
            ("target", self.target),
        ]
    }

    /// Checks that every value of every column is finite (a scalar counts as sample 0).
    ///
    /// # Errors
    /// The first column (in the order of [`BatchInputs`]) with a non-finite value, at its
    /// first one ([`non_finite`]).
    pub fn check_finite(&self) -> Result<(), CoreError> {
        for (name, c) in self.named() {
            let bad = match c {
                Column::Scalar(v) => (!v.is_finite()).then_some(0),
                Column::Values(v) => v.iter().position(|x| !x.is_finite()),
            };
            if let Some(i) = bad {
                return Err(non_finite(name, i));
            }
        }
        Ok(())
    }

    /// The common length of the per-sample columns, `None` if every column is a scalar.
    ///
    /// # Errors
    /// Per-sample columns of different lengths.
    pub fn rows(&self) -> Result<Option<usize>, CoreError> {
        let cols = self.named();
        let mut n: Option<(&str, usize)> = None;
        for (name, c) in cols {
            if let Some(len) = c.len() {
                match n {
                    Some((first, m)) if m != len => {
                        return Err(CoreError::input(
                            "inputs",
                            format!("{first} has {m} samples but {name} has {len}"),
                        ));
                    }
                    None => n = Some((name, len)),
                    _ => {}
                }
            }
        }
        Ok(n.map(|(_, m)| m))
    }

    /// Sample `i`: its axis and initial error state.
    ///
    /// # Errors
    /// Invalid parameters or a non-finite state, with the message of [`Axis::new`].
    pub fn sample(&self, i: usize) -> Result<(Axis, Vector2<f64>, f64), CoreError> {
        self.sample_with(i, None)
    }

    /// The axis shared by every sample, when all four parameter columns are scalars.
    ///
    /// # Errors
    /// The shared parameters are invalid.
    pub fn shared_axis(&self) -> Result<Option<Axis>, CoreError> {
        match (self.b, self.alpha, self.beta, self.d) {
            (Column::Scalar(b), Column::Scalar(a), Column::Scalar(beta), Column::Scalar(d)) => {
                Axis::new(b, a, beta, d).map(Some)
            }
            _ => Ok(None),
        }
    }

    /// [`BatchInputs::sample`] reusing a `shared` axis (from [`BatchInputs::shared_axis`]).
    fn sample_with(
        &self,
        i: usize,
        shared: Option<Axis>,
    ) -> Result<(Axis, Vector2<f64>, f64), CoreError> {
        let axis = match shared {
            Some(axis) => axis,
            None => Axis::new(
                self.b.get(i),
                self.alpha.get(i),
                self.beta.get(i),
                self.d.get(i),
            )?,
        };
        let target = finite_input("target", self.target.get(i))?;
        let x1 = finite_input("x1", self.x1.get(i))?;
        let x2 = finite_input("x2", self.x2.get(i))?;
        let e1 = crate::tracking::error_coordinate("x1 - target", x1, target)?;
        Ok((axis, Vector2::new(e1, x2), target))
    }
}

/// Mutable output slices of one contiguous range of samples (absolute final states).
#[derive(Debug)]
pub struct OutputSlices<'a> {
    /// Basin codes ([`Basin`] or [`UNDECIDED`]).
    pub basin: &'a mut [u8],
    /// Time to cruise speed, s.
    pub time_to_cruise: &'a mut [f64],
    /// Time spent sliding (NaN unless the slide ended within the run), s.
    pub cruise_duration: &'a mut [f64],
    /// Arrival time in `Sigma00`, s.
    pub arrival_time: &'a mut [f64],
    /// Settle time, s.
    pub settle_time: &'a mut [f64],
    /// Number of switchings.
    pub n_switches: &'a mut [u64],
    /// Final time, s.
    pub t_final: &'a mut [f64],
    /// Final absolute position.
    pub x1_final: &'a mut [f64],
    /// Final velocity.
    pub x2_final: &'a mut [f64],
    /// [`RunStatus`] codes.
    pub status: &'a mut [u8],
}

/// Owned output arrays of a batch (one entry per sample), for Rust callers.
#[derive(Debug, Clone)]
pub struct BatchOutputs {
    /// Basin codes.
    pub basin: Vec<u8>,
    /// Time to cruise speed, s.
    pub time_to_cruise: Vec<f64>,
    /// Time spent sliding (NaN unless the slide ended within the run), s.
    pub cruise_duration: Vec<f64>,
    /// Arrival time in `Sigma00`, s.
    pub arrival_time: Vec<f64>,
    /// Settle time, s.
    pub settle_time: Vec<f64>,
    /// Number of switchings.
    pub n_switches: Vec<u64>,
    /// Final time, s.
    pub t_final: Vec<f64>,
    /// Final absolute position.
    pub x1_final: Vec<f64>,
    /// Final velocity.
    pub x2_final: Vec<f64>,
    /// [`RunStatus`] codes.
    pub status: Vec<u8>,
}

impl BatchOutputs {
    /// Outputs for `n` samples (NaN, undecided and invalid codes until a run writes them).
    pub fn new(n: usize) -> Self {
        Self {
            basin: vec![UNDECIDED; n],
            time_to_cruise: vec![f64::NAN; n],
            cruise_duration: vec![f64::NAN; n],
            arrival_time: vec![f64::NAN; n],
            settle_time: vec![f64::NAN; n],
            n_switches: vec![0; n],
            t_final: vec![f64::NAN; n],
            x1_final: vec![f64::NAN; n],
            x2_final: vec![f64::NAN; n],
            status: vec![RunStatus::Invalid as u8; n],
        }
    }

    /// Mutable views of all samples, for [`run_into`].
    pub fn slices(&mut self) -> OutputSlices<'_> {
        OutputSlices {
            basin: &mut self.basin,
            time_to_cruise: &mut self.time_to_cruise,
            cruise_duration: &mut self.cruise_duration,
            arrival_time: &mut self.arrival_time,
            settle_time: &mut self.settle_time,
            n_switches: &mut self.n_switches,
            t_final: &mut self.t_final,
            x1_final: &mut self.x1_final,
            x2_final: &mut self.x2_final,
            status: &mut self.status,
        }
    }
}

/// Runs every sample of `inputs` on the current rayon pool into new [`BatchOutputs`].
///
/// # Errors
/// Per-sample columns of different lengths, or as [`run_into`].
pub fn run_batch(
    inputs: &BatchInputs<'_>,
    opts: &RunOptions,
    on_invalid: OnInvalid,
) -> Result<BatchOutputs, CoreError> {
    let mut out = BatchOutputs::new(inputs.len()?);
    run_into(inputs, 0, out.slices(), opts, on_invalid, &NEVER)?;
    Ok(out)
}

/// What to do with a sample whose parameters or state are invalid.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum OnInvalid {
    /// Fail the batch with the error of the first invalid sample, naming its index.
    Raise,
    /// Record [`RunStatus::Invalid`] (and NaN outcomes) for that sample.
    Flag,
}

/// Checks that rows `start .. start + n` lie in a batch of `total` rows (`None`: every column
/// is a scalar, any range is valid), without overflow.
///
/// # Errors
/// `start + n` overflows or exceeds `total`, naming `start`.
pub fn check_range(start: usize, n: usize, total: Option<usize>) -> Result<(), CoreError> {
    match start.checked_add(n) {
        None => Err(CoreError::input(
            "start",
            format!("start = {start} plus {n} samples overflows the row index"),
        )),
        Some(end) => match total {
            Some(total) if end > total => Err(CoreError::input(
                "start",
                format!("samples {start}..{end} exceed the batch size {total}"),
            )),
            _ => Ok(()),
        },
    }
}

/// Runs samples `start .. start + out.basin.len()` of `inputs` in parallel on the current
/// rayon pool, writing into `out`, until `cancel` is set ([`crate::cancel::NEVER`]: never):
/// `cancel` is polled before every sample, and once it is set no further sample starts. Returns which samples (relative to `start`) ran; the
/// outputs of the others are untouched.
///
/// # Errors
/// With [`OnInvalid::Raise`], the first invalid sample (lowest index), as
/// `invalid input row i: ...`; output slices of different lengths.
#[allow(clippy::needless_pass_by_value)] // the slices are consumed by the parallel split
pub fn run_into(
    inputs: &BatchInputs<'_>,
    start: usize,
    out: OutputSlices<'_>,
    opts: &RunOptions,
    on_invalid: OnInvalid,
    cancel: &Cancel,
) -> Result<Ran, CoreError> {
    run_into_with(
        inputs,
        start,
        out,
        None,
        on_invalid,
        cancel,
        |axis, e0, tails, _| run_with_tails(axis, e0, opts, tails, cancel),
        Tails::new_for(inputs, opts),
    )
}

/// Rows of extra per-sample outputs: the slice and its number of values per sample.
pub type Extra<'a> = Option<(&'a mut [f64], usize)>;

/// The samples of [`run_into`], each run by `per_sample(axis, e0, tails, extra_row)`
/// (`None`: cancelled inside the sample), which may also fill its row of `extra` (`stride`
/// values per sample); `tails` are the cached futures from the corners of a batch whose
/// samples share their parameters.
///
/// # Errors
/// As [`run_into`]; `extra` of a length other than `stride` per sample.
#[allow(clippy::needless_pass_by_value, clippy::too_many_arguments)]
pub fn run_into_with<F>(
    inputs: &BatchInputs<'_>,
    start: usize,
    out: OutputSlices<'_>,
    extra: Extra<'_>,
    on_invalid: OnInvalid,
    cancel: &Cancel,
    per_sample: F,
    tails: Option<Tails>,
) -> Result<Ran, CoreError>
where
    F: Fn(Axis, Vector2<f64>, Option<&Tails>, &mut [f64]) -> Result<Option<Outcome>, CoreError>
        + Sync,
{
    let n = out.basin.len();
    let lens = [
        out.time_to_cruise.len(),
        out.cruise_duration.len(),
        out.arrival_time.len(),
        out.settle_time.len(),
        out.n_switches.len(),
        out.t_final.len(),
        out.x1_final.len(),
        out.x2_final.len(),
        out.status.len(),
    ];
    if lens.iter().any(|&l| l != n) || extra.as_ref().is_some_and(|(e, k)| e.len() != n * k) {
        return Err(CoreError::input(
            "outputs",
            "every output slice must have the same length",
        ));
    }
    check_range(start, n, inputs.rows()?)?;
    let (extra, stride) = match extra {
        Some((e, k)) if k > 0 => (e.chunks_mut(CHUNK * k).collect::<Vec<_>>(), k),
        _ => {
            let m = n.div_ceil(CHUNK).max(1);
            ((0..m).map(|_| <&mut [f64]>::default()).collect(), 0)
        }
    };
    let pieces = Mutex::new(Vec::new());
    let first_bad = (
        out.basin.par_chunks_mut(CHUNK),
        out.time_to_cruise.par_chunks_mut(CHUNK),
        out.cruise_duration.par_chunks_mut(CHUNK),
        out.arrival_time.par_chunks_mut(CHUNK),
        out.settle_time.par_chunks_mut(CHUNK),
        out.n_switches.par_chunks_mut(CHUNK),
        out.t_final.par_chunks_mut(CHUNK),
        out.x1_final.par_chunks_mut(CHUNK),
        out.x2_final.par_chunks_mut(CHUNK),
        out.status.par_chunks_mut(CHUNK),
        extra,
    )
        .into_par_iter()
        .enumerate()
        .filter_map(|(k, (bs, tc, sd, at, st, ns, tf, x1, x2, ss, ex))| {
            let mut bad: Option<(usize, CoreError)> = None;
            let mut ran = bs.len();
            for j in 0..bs.len() {
                if cancel.is_cancelled() {
                    ran = j;
                    break;
                }
                let i = start + k * CHUNK + j;
                let row = &mut ex[j * stride..(j + 1) * stride];
                let o = match inputs.sample(i).and_then(|(axis, e0, target)| {
                    Ok((per_sample(axis, e0, tails.as_ref(), row)?, target))
                }) {
                    Ok((None, _)) => {
                        // Cancelled inside this sample: its outputs stay untouched.
                        ran = j;
                        break;
                    }
                    Ok((Some(mut o), target)) => {
                        o.e_final[0] += target;
                        o
                    }
                    Err(err) => {
                        bad.get_or_insert((i, err));
                        Outcome::invalid()
                    }
                };
                bs[j] = o.basin;
                tc[j] = o.time_to_cruise;
                sd[j] = o.cruise_duration;
                at[j] = o.arrival_time;
                st[j] = o.settle_time;
                ns[j] = o.n_switches;
                tf[j] = o.t_final;
                x1[j] = o.e_final[0];
                x2[j] = o.e_final[1];
                ss[j] = o.status as u8;
            }
            lock(&pieces).push(k * CHUNK..k * CHUNK + ran);
            bad
        })
        .min_by_key(|(i, _)| *i);
    match (first_bad, on_invalid) {
        (Some((i, err)), OnInvalid::Raise) => Err(row_error(i, &err)),
        _ => Ok(Ran::from_pieces(into_inner(pieces), n)),
    }
}

fn lock<T>(m: &Mutex<T>) -> std::sync::MutexGuard<'_, T> {
    m.lock().unwrap_or_else(std::sync::PoisonError::into_inner)
}

fn into_inner<T>(m: Mutex<T>) -> T {
    m.into_inner()
        .unwrap_or_else(std::sync::PoisonError::into_inner)
}

/// Largest thread count accepted (pools are kept for the life of the process).
pub const MAX_THREADS: usize = 256;

/// Validates a worker thread count: `1..=MAX_THREADS`.
///
/// # Errors
/// `threads` is 0 or above [`MAX_THREADS`], naming `threads`.
pub fn check_threads(threads: i128) -> Result<usize, CoreError> {
    match usize::try_from(threads) {
        Ok(n) if (1..=MAX_THREADS).contains(&n) => Ok(n),
        _ => Err(threads_error(threads)),
    }
}

/// The error of a thread count outside `1..=MAX_THREADS` (`shown`: the value as given, also
/// one too large for any integer type).
pub fn threads_error(shown: impl std::fmt::Display) -> CoreError {
    CoreError::input(
        "threads",
        format!("must be between 1 and {MAX_THREADS} (or None for all cores), got {shown}"),
    )
}

/// Rayon pools by thread count, built once per process: a pool costs far more to start than a
/// chunk of samples costs to run.
static POOLS: OnceLock<Mutex<HashMap<usize, Arc<rayon::ThreadPool>>>> = OnceLock::new();

/// Runs `f` on a rayon pool of `threads` threads (`None`: the global pool).
///
/// # Errors
/// `threads == Some(0)`, or the pool cannot be built.
pub fn with_threads<T: Send>(
    threads: Option<usize>,
    f: impl FnOnce() -> T + Send,
) -> Result<T, CoreError> {
    let n = match threads {
        None => return Ok(f()),
        Some(n) => check_threads(n as i128)?,
    };
    let pool = {
        let mut pools = POOLS
            .get_or_init(|| Mutex::new(HashMap::new()))
            .lock()
            .unwrap_or_else(std::sync::PoisonError::into_inner);
        if let Some(p) = pools.get(&n) {
            Arc::clone(p)
        } else {
            let p = rayon::ThreadPoolBuilder::new()
                .num_threads(n)
                .build()
                .map_err(|e| {
                    CoreError::input("threads", format!("cannot start {n} threads: {e}"))
                })?;
            Arc::clone(pools.entry(n).or_insert_with(|| Arc::new(p)))
        }
    };
    Ok(pool.install(f))
}

/// Analytic basin codes (SPEC §4) of samples `0..n` of `inputs`, in parallel, until `cancel`
/// is set (polled before every chunk of `CHUNK` samples; [`crate::cancel::NEVER`]: never):
/// the labels and which samples were classified (the others stay [`UNDECIDED`]).
///
/// # Errors
/// With [`OnInvalid::Raise`], the first invalid sample; with `Flag` it gets [`UNDECIDED`].
pub fn classify_analytic(
    inputs: &BatchInputs<'_>,
    n: usize,
    on_invalid: OnInvalid,
    cancel: &Cancel,
) -> Result<(Vec<u8>, Ran), CoreError> {
    let mut labels = vec![UNDECIDED; n];
    let pieces = Mutex::new(Vec::new());
    let shared = inputs.shared_axis().ok().flatten();
    let thresholds = shared.map(|axis| axis.basin_thresholds());
    let first_bad = labels
        .par_chunks_mut(CHUNK)
        .enumerate()
        .filter_map(|(k, chunk)| {
            let mut bad: Option<(usize, CoreError)> = None;
            if cancel.is_cancelled() {
                return None;
            }
            lock(&pieces).push(k * CHUNK..k * CHUNK + chunk.len());
            for (j, l) in chunk.iter_mut().enumerate() {
                let i = k * CHUNK + j;
                match inputs.sample_with(i, shared) {
                    Ok((axis, e0, _)) => {
                        let thr = thresholds.unwrap_or_else(|| axis.basin_thresholds());
                        *l = Basin::analytic_with(&axis, thr, e0) as u8;
                    }
                    Err(err) => {
                        bad.get_or_insert((i, err));
                    }
                }
            }
            bad
        })
        .min_by_key(|(i, _)| *i);
    match (first_bad, on_invalid) {
        (Some((i, err)), OnInvalid::Raise) => Err(row_error(i, &err)),
        _ => Ok((labels, Ran::from_pieces(into_inner(pieces), n))),
    }
}

fn row_error(i: usize, err: &CoreError) -> CoreError {
    CoreError::input("inputs", format!("row {i} is invalid: {err}"))
}

/// Label of `x0` (error coordinates) by exact simulation until the first arrival in
/// `Sigma00` (at most 3 events after the start, SPEC §4).
///
/// The events are those of a [`Stepper`] without horizon, folded as [`OutcomeFold`] does (a
/// slide decides `Gamma_r`/`Gamma_l`, an arrival in `Sigma00` without a slide `T`), except that
/// a `switch`, always an arrival, is not located: its time and velocity do not change the label.
pub fn classify(axis: Axis, e0: Vector2<f64>) -> u8 {
    if !(e0[0].is_finite() && e0[1].is_finite()) {
        return UNDECIDED;
    }
    let beta = axis.beta();
    // -0.0 is 0.0 for the mode machine, as in `Stepper::new`.
    let mut x = e0.map(|v| if v == 0.0 { 0.0 } else { v });
    let mut mode = Mode::at_start(x, beta);
    // Arrival within 3 events (SPEC §4); the bound only guards the loop.
    for _ in 0..16 {
        match mode {
            Mode::SlidePlus => return Basin::GammaR as u8,
            Mode::SlideMinus => return Basin::GammaL as u8,
            _ => {}
        }
        if x[0] == 0.0 && x[1].abs() <= beta {
            return Basin::T as u8;
        }
        match landing(&axis, x, mode) {
            Landing::Slide(m) => mode = m,
            Landing::Arrival => return Basin::T as u8,
            Landing::Axis(xa) => x = xa,
            Landing::Stays => return UNDECIDED,
        }
    }
    UNDECIDED
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn check_finite_names_the_first_column_and_sample() {
        let x1 = [0.0, 1.0, f64::NAN];
        let x2 = [0.0, f64::INFINITY, 0.0];
        let inputs = BatchInputs {
            x1: Column::Values(&[0.0, 1.0, 2.0]),
            x2: Column::Values(&x2),
            b: Column::Scalar(2.0),
            alpha: Column::Scalar(5.0),
            beta: Column::Scalar(1.0),
            d: Column::Scalar(0.0),
            target: Column::Scalar(0.0),
        };
        let e = inputs.check_finite().unwrap_err();
        assert_eq!(
            e.to_string(),
            "invalid input x2: must be finite: non-finite value at flat index 1"
        );
        let e = BatchInputs {
            x1: Column::Values(&x1),
            ..inputs
        }
        .check_finite()
        .unwrap_err();
        assert!(matches!(e, CoreError::InvalidInput { name: "x1", .. }));
        let e = BatchInputs {
            x2: Column::Scalar(0.0),
            d: Column::Scalar(f64::NAN),
            ..inputs
        }
        .check_finite()
        .unwrap_err();
        assert!(matches!(e, CoreError::InvalidParameter { name: "d", .. }));
        assert!(
            BatchInputs {
                x2: Column::Scalar(0.0),
                ..inputs
            }
            .check_finite()
            .is_ok()
        );
    }

    #[test]
    fn outcome_of_the_torsional_example() {
        let axis = Axis::from_physical(0.0206, 0.05, 0.1, 1.0, 0.0).unwrap();
        let opts = RunOptions::new(Some(5.0), None, false, 1_000_000).unwrap();
        let o = run(axis, Vector2::new(0.5, 1.5), &opts).unwrap();
        assert_eq!(o.basin, Basin::GammaR as u8);
        assert!((o.time_to_cruise - 0.516_138_343_020_091_6).abs() < 1e-14);
        assert!((o.arrival_time - 1.013_861_656_979_908_3).abs() < 1e-14);
        assert_eq!(o.n_switches, 72);
        assert_eq!(o.status, RunStatus::End);
        assert_eq!(o.t_final, 5.0);
        assert_eq!(classify(axis, Vector2::new(0.5, 1.5)), Basin::GammaR as u8);
    }

    #[test]
    fn batch_matches_single_runs_and_names_bad_rows() {
        let x1: Vec<f64> = (0..3000).map(|i| f64::from(i) * 1e-3 - 1.5).collect();
        let alpha = vec![5.0; 3000];
        let mut bad_alpha = alpha.clone();
        bad_alpha[2100] = 1.0;
        let inp = BatchInputs {
            x1: Column::Values(&x1),
            x2: Column::Scalar(0.3),
            b: Column::Scalar(2.0),
            alpha: Column::Values(&alpha),
            beta: Column::Scalar(1.0),
            d: Column::Scalar(0.1),
            target: Column::Scalar(0.2),
        };
        assert_eq!(inp.len().unwrap(), 3000);
        let opts = RunOptions::new(Some(3.0), Some(1e-4), false, 10_000).unwrap();
        let mut bufs = BatchOutputs::new(3000);
        run_into(&inp, 0, bufs.slices(), &opts, OnInvalid::Raise, &NEVER).unwrap();
        for i in [0, 1234, 2999] {
            let (axis, e0, target) = inp.sample(i).unwrap();
            let o = run(axis, e0, &opts).unwrap();
            assert_eq!(bufs.basin[i], o.basin);
            assert_eq!(bufs.x1_final[i], o.e_final[0] + target);
            assert_eq!(bufs.status[i], o.status as u8);
        }
        let mut bad = inp;
        bad.alpha = Column::Values(&bad_alpha);
        let err = run_into(&bad, 0, bufs.slices(), &opts, OnInvalid::Raise, &NEVER).unwrap_err();
        assert!(err.to_string().contains("row 2100 is invalid"), "{err}");
        run_into(&bad, 0, bufs.slices(), &opts, OnInvalid::Flag, &NEVER).unwrap();
        assert_eq!(bufs.status[2100], RunStatus::Invalid as u8);
        assert_eq!(bufs.status[2099], RunStatus::End as u8);
        assert!(!bufs.time_to_cruise[2099].is_nan() || bufs.basin[2099] == Basin::T as u8);
        let whole = run_batch(&inp, &opts, OnInvalid::Raise).unwrap();
        let mut again = BatchOutputs::new(3000);
        run_into(&inp, 0, again.slices(), &opts, OnInvalid::Raise, &NEVER).unwrap();
        let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        assert_eq!(whole.basin, again.basin);
        assert_eq!(whole.status, again.status);
        assert_eq!(bits(&whole.settle_time), bits(&again.settle_time));
        assert_eq!(bits(&whole.x2_final), bits(&again.x2_final));
        let mut short = inp;
        short.x2 = Column::Values(&x1[..10]);
        assert!(short.len().is_err());
    }

    #[test]
    fn a_cancelled_batch_reports_exactly_what_ran() {
        let x1: Vec<f64> = (0..4000).map(|i| f64::from(i) * 1e-3 - 2.0).collect();
        let inp = BatchInputs {
            x1: Column::Values(&x1),
            x2: Column::Scalar(0.3),
            b: Column::Scalar(2.0),
            alpha: Column::Scalar(5.0),
            beta: Column::Scalar(1.0),
            d: Column::Scalar(0.1),
            target: Column::Scalar(0.2),
        };
        let opts = RunOptions::new(Some(3.0), Some(1e-4), false, 10_000).unwrap();
        let whole = run_batch(&inp, &opts, OnInvalid::Raise).unwrap();
        // Cancelled before the start: nothing runs, nothing is written.
        let cancel = Cancel::new();
        cancel.cancel();
        let mut out = BatchOutputs::new(x1.len());
        let ran = run_into(&inp, 0, out.slices(), &opts, OnInvalid::Raise, &cancel).unwrap();
        assert_eq!((ran.count(), ran.total), (0, x1.len()));
        assert!(out.status.iter().all(|&s| s == RunStatus::Invalid as u8));
        // Cancelled while running: the samples reported ran equal an uninterrupted batch,
        // the others are untouched.
        let cancel = Cancel::new();
        let mut out = BatchOutputs::new(x1.len());
        let ran = std::thread::scope(|s| {
            s.spawn(|| {
                std::thread::sleep(std::time::Duration::from_millis(1));
                cancel.cancel();
            });
            run_into(&inp, 0, out.slices(), &opts, OnInvalid::Raise, &cancel).unwrap()
        });
        let mut seen = vec![false; x1.len()];
        for r in &ran.ranges {
            seen[r.clone()].fill(true);
        }
        for (i, &done) in seen.iter().enumerate() {
            if done {
                assert_eq!(out.status[i], whole.status[i]);
                assert_eq!(out.t_final[i].to_bits(), whole.t_final[i].to_bits());
                assert_eq!(out.x2_final[i].to_bits(), whole.x2_final[i].to_bits());
            } else {
                assert_eq!(out.status[i], RunStatus::Invalid as u8);
                assert!(out.t_final[i].is_nan());
            }
        }
        let (labels, ran) = classify_analytic(&inp, x1.len(), OnInvalid::Raise, &{
            let c = Cancel::new();
            c.cancel();
            c
        })
        .unwrap();
        assert_eq!(ran.count(), 0);
        assert!(labels.iter().all(|&l| l == UNDECIDED));
        let (labels, ran) = classify_analytic(&inp, x1.len(), OnInvalid::Raise, &NEVER).unwrap();
        assert!(ran.is_complete());
        assert!(labels.iter().all(|&l| l != UNDECIDED));
    }

    #[test]
    fn a_start_past_the_rows_is_a_named_error_not_a_panic() {
        let x1: Vec<f64> = (0..100).map(|i| f64::from(i) * 1e-2).collect();
        let one = [0.5];
        let mut inp = BatchInputs {
            x1: Column::Values(&x1),
            x2: Column::Scalar(0.3),
            b: Column::Scalar(2.0),
            alpha: Column::Scalar(5.0),
            beta: Column::Scalar(1.0),
            d: Column::Scalar(0.1),
            target: Column::Scalar(0.2),
        };
        let opts = RunOptions::new(Some(1.0), None, false, 10_000).unwrap();
        let mut bufs = BatchOutputs::new(16);
        // 2^64 - 8 + 16 wraps to 8 <= 100 without the checked sum.
        for start in [usize::MAX - 7, 90] {
            let err =
                run_into(&inp, start, bufs.slices(), &opts, OnInvalid::Flag, &NEVER).unwrap_err();
            assert!(err.to_string().contains("start"), "{err}");
        }
        // A per-sample column of length 1 is one row, not a scalar: rows 1.. do not exist.
        inp.x1 = Column::Values(&one);
        let err = run_into(&inp, 5, bufs.slices(), &opts, OnInvalid::Flag, &NEVER).unwrap_err();
        assert!(err.to_string().contains("batch size 1"), "{err}");
        // All scalars: every row is the same sample, any start is valid.
        inp.x1 = Column::Scalar(0.5);
        run_into(
            &inp,
            usize::MAX - 16,
            bufs.slices(),
            &opts,
            OnInvalid::Raise,
            &NEVER,
        )
        .unwrap();
        assert!(bufs.status.iter().all(|&s| s == bufs.status[0]));
        assert_eq!(
            check_range(0, 16, Some(16)).map_err(|e| e.to_string()),
            Ok(())
        );
    }

    #[test]
    fn a_long_sample_stops_inside_when_cancelled() {
        let axis = Axis::new(2.0, 5.0, 1.0, 0.0).unwrap();
        let opts = RunOptions::new(Some(1e9), None, false, 1_000_000).unwrap();
        let cancel = Cancel::new();
        let e0 = Vector2::new(0.5, 0.2);
        assert!(
            run_with_tails(axis, e0, &opts, None, &cancel)
                .unwrap()
                .is_some()
        );
        cancel.cancel();
        assert!(
            run_with_tails(axis, e0, &opts, None, &cancel)
                .unwrap()
                .is_none()
        );
        // A short run finishes before its first check.
        let short = RunOptions::new(Some(1.0), None, false, 1_000_000).unwrap();
        assert!(
            run_with_tails(axis, e0, &short, None, &cancel)
                .unwrap()
                .is_some()
        );
    }

    #[test]
    fn classify_is_the_label_of_the_stepped_run() {
        // The label without locating switches equals the basin of the full run stopped at
        // arrival, on grids through the axis, the sliding lines and the corners.
        let arrival = RunOptions::new(None, None, true, 16).unwrap();
        for axis in [
            Axis::new(0.05 / 0.0206, 0.1 / 0.0206, 1.0, 0.0).unwrap(),
            Axis::new(2.0, 5.0, 1.0, 0.3).unwrap(),
            Axis::new(2.0, 5.0, 1.0, -0.3).unwrap(),
        ] {
            let beta = axis.beta();
            let mut grid: Vec<f64> = (0..241).map(|i| f64::from(i) * 0.025 - 3.0).collect();
            grid.extend([
                0.0,
                -0.0,
                beta,
                -beta,
                1e-300,
                -1e-300,
                beta * (1.0 + 1e-16),
            ]);
            for &x1 in &grid {
                for &x2 in &grid {
                    let e0 = Vector2::new(x1, x2);
                    let stepped = run(axis, e0, &arrival).unwrap().basin;
                    assert_eq!(classify(axis, e0), stepped, "{e0:?}");
                }
            }
            assert_eq!(classify(axis, Vector2::new(f64::NAN, 0.0)), UNDECIDED);
        }
    }

    #[test]
    fn skipped_switches_give_the_outcome_of_every_event() {
        // run() takes the oscillation's switches without building events
        // (Stepper::skip_switches); the outcome of the full event list must be the same bits.
        let axis = Axis::new(2.0, 5.0, 1.0, 0.3).unwrap();
        let cases = [
            RunOptions::new(Some(6.0), None, false, 1_000_000).unwrap(),
            RunOptions::new(Some(6.0), Some(1e-3), false, 1_000_000).unwrap(),
            RunOptions::new(None, Some(1e-6), false, 1_000_000).unwrap(),
            RunOptions::new(Some(60.0), None, false, 25).unwrap(),
        ];
        let grid: Vec<f64> = (0..81).map(|i| f64::from(i) * 0.05 - 2.0).collect();
        let mut skipped = 0;
        for opts in &cases {
            for &x1 in &grid {
                for x2 in [-1.7, -0.4, 0.0, 0.6, 1.0] {
                    let e0 = Vector2::new(x1, x2);
                    let run = run(axis, e0, opts).unwrap();
                    let tr = crate::Trajectory::simulate(axis, e0, opts.options()).unwrap();
                    let all = crate::outcome::of_events(axis.beta(), tr.events());
                    assert_eq!(run.n_switches, all.n_switches, "{e0:?}");
                    assert_eq!(run.status, all.status, "{e0:?}");
                    assert_eq!(run.basin, all.basin, "{e0:?}");
                    for (a, b) in [
                        (run.t_final, all.t_final),
                        (run.settle_time, all.settle_time),
                        (run.arrival_time, all.arrival_time),
                        (run.e_final[0], all.e_final[0]),
                        (run.e_final[1], all.e_final[1]),
                    ] {
                        assert_eq!(a.to_bits(), b.to_bits(), "{e0:?}");
                    }
                    skipped += usize::from(run.n_switches > 2);
                }
            }
        }
        assert!(skipped > 1000, "{skipped}");
    }

    #[test]
    fn cached_tails_agree_with_stepping() {
        let axis = Axis::new(2.0, 5.0, 1.0, 0.3).unwrap();
        let grid: Vec<f64> = (0..4000).map(|i| f64::from(i) * 2e-3 - 4.0).collect();
        let cases = [
            RunOptions::new(Some(6.0), None, false, 1_000_000).unwrap(),
            RunOptions::new(Some(6.0), Some(1e-3), false, 1_000_000).unwrap(),
            RunOptions::new(None, Some(1e-4), false, 1_000_000).unwrap(),
            RunOptions::new(Some(6.0), None, false, 40).unwrap(),
        ];
        for opts in &cases {
            let tails = Tails::new(axis, opts).expect("short tails are cached");
            let mut with_corner = 0;
            for &x1 in &grid {
                let e0 = Vector2::new(x1, 0.4);
                let plain = run(axis, e0, opts).unwrap();
                let cached = run_with_tails(axis, e0, opts, Some(&tails), &NEVER)
                    .unwrap()
                    .unwrap();
                assert_eq!(plain.status, cached.status, "x1 = {x1}");
                assert_eq!(plain.n_switches, cached.n_switches, "x1 = {x1}");
                assert_eq!(plain.basin, cached.basin);
                let close = |a: f64, b: f64| (a - b).abs() <= 1e-13 * a.abs().max(1.0) || a == b;
                assert!(close(plain.t_final, cached.t_final), "x1 = {x1}");
                assert!(close(plain.settle_time, cached.settle_time) || plain.settle_time.is_nan());
                assert!(
                    (plain.e_final - cached.e_final).norm() <= 1e-12,
                    "x1 = {x1}"
                );
                with_corner += usize::from(!plain.cruise_duration.is_nan());
            }
            assert!(with_corner > 1000);
        }
        let arrival = RunOptions::new(None, None, true, 10).unwrap();
        assert!(Tails::new(axis, &arrival).is_none());
    }
}

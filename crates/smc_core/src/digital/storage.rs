//! A stored sampled run ([`DigitalRun`]): every sample of the loop kept in memory
//! ([`crate::digital::sizing::BYTES_PER_SAMPLE`] bytes each), and the exact state between
//! samples from them. On `[t_k, t_{k+1})` the plant runs under the held `u_k`, so
//!
//! ```text
//! x(t) = the plant propagated from x(t_k) over t - t_k under u_k    (t_k the last sample <= t)
//! ```
//!
//! in closed form ([`Plant::advance`]; not offered with backlash, whose gap is not stored).
//! [`Pending`] is a run whose buffers are allocated and which the loop then fills; its checks
//! before the start are those of [`crate::digital::simulate`]. What a run must satisfy to be
//! one the loop could have produced is checked by [`DigitalRun::validate`]
//! ([`crate::digital::validate`]).

use crate::cancel::Cancel;
use crate::digital::config::Config;
use crate::digital::plant::Plant;
use crate::digital::reference::SampledReference;
use crate::digital::sampled::run_loop;
use crate::digital::sizing::{check_memory, sample_count};
use crate::error::{CoreError, finite_input};
use crate::memory::Budget;
use nalgebra::Vector2;

/// One sampled run (absolute coordinates).
#[derive(Debug, Clone, PartialEq)]
pub struct DigitalRun {
    /// The configuration it ran with.
    pub config: Config,
    /// Horizon, s.
    pub t_end: f64,
    /// Sampling instants `t_k = k h`.
    pub t: Vec<f64>,
    /// True state at `t_k` (with backlash: of the measured body).
    pub x: Vec<Vector2<f64>>,
    /// With backlash, the state of the other body at `t_k` (empty otherwise).
    pub other: Vec<Vector2<f64>>,
    /// Measured position `y_k`.
    pub y: Vec<f64>,
    /// `(position, speed)` used by the controller at `t_k`.
    pub estimate: Vec<Vector2<f64>>,
    /// Control applied on `[t_k, t_{k+1})`.
    pub u: Vec<f64>,
    /// Relay sign `s_k` computed at `t_k` (-1, 0 or 1).
    pub relay: Vec<i8>,
    /// `[xd, xd', xd'']` at `t_k`, then at `t_end`.
    pub reference: Vec<[f64; 3]>,
    /// Exact `[min x1, max x1, min x2, max x2]` over each period.
    pub envelope: Vec<[f64; 4]>,
    /// State at `t_end` (with backlash: of the measured body).
    pub x_end: Vector2<f64>,
    /// With backlash, the other body's state at `t_end`.
    pub other_end: Option<Vector2<f64>>,
    /// The constant target, if the reference is constant.
    pub target: Option<f64>,
}

impl DigitalRun {
    /// Exact state at time `t in [0, t_end]`: the plant propagated from the last sample
    /// before `t` under its held control (that sample is `floor(t / h)` when checked so, else
    /// found by binary search: O(log n) at worst).
    ///
    /// # Errors
    /// `t` not finite or outside `[0, t_end]`, or a run with backlash (not offered).
    pub fn state_at(&self, t: f64) -> Result<Vector2<f64>, CoreError> {
        let plant = dense_plant(&self.config)?;
        self.locate(&plant, t)
    }

    /// Exact states at `times` (each in `[0, t_end]`), as [`DigitalRun::state_at`]: the run
    /// is used as it is held (no check of its samples), so `m` times cost O(m log n).
    ///
    /// # Errors
    /// A run with backlash (not offered), a time not finite or outside `[0, t_end]` (named
    /// `times`).
    pub fn states_at(&self, times: &[f64]) -> Result<Vec<Vector2<f64>>, CoreError> {
        let plant = dense_plant(&self.config)?;
        times.iter().map(|&t| self.locate(&plant, t)).collect()
    }

    /// The state at `time` from the held samples, from the last `t_k <= time`.
    fn locate(&self, plant: &Plant, time: f64) -> Result<Vector2<f64>, CoreError> {
        let time = finite_input("times", time)?;
        if !(0.0..=self.t_end).contains(&time) {
            return Err(CoreError::input(
                "times",
                format!("must lie in [0, t_end = {}], got {time}", self.t_end),
            ));
        }
        // The last t_k <= time: t_k = k h, so floor(time / h) is almost always it (checked);
        // otherwise a binary search (t_0 = 0 <= time, so one sample precedes it).
        let n = self.t.len();
        let guess = ((time / self.config.period) as usize).min(n - 1);
        let k = if self.t[guess] <= time && self.t.get(guess + 1).is_none_or(|&next| next > time) {
            guess
        } else {
            self.t.partition_point(|&tk| tk <= time).max(1) - 1
        };
        Ok(plant.advance(self.x[k], self.u[k], time - self.t[k], |_| {}))
    }

    /// Number of samples.
    pub fn len(&self) -> usize {
        self.t.len()
    }

    /// No sample (never true of a run from [`crate::digital::simulate`] or
    /// [`DigitalRun::validate`]d).
    pub fn is_empty(&self) -> bool {
        self.t.is_empty()
    }

    /// Bytes this run holds: its inline size plus the heap buffers of its vectors (their
    /// capacities): [`crate::digital::sizing::BYTES_PER_SAMPLE`] per sample (16 more with
    /// backlash) plus a constant.
    pub fn heap_bytes(&self) -> usize {
        use std::mem::size_of;
        size_of::<Self>()
            + self.t.capacity() * size_of::<f64>()
            + self.x.capacity() * size_of::<Vector2<f64>>()
            + self.other.capacity() * size_of::<Vector2<f64>>()
            + self.y.capacity() * size_of::<f64>()
            + self.estimate.capacity() * size_of::<Vector2<f64>>()
            + self.u.capacity() * size_of::<f64>()
            + self.relay.capacity() * size_of::<i8>()
            + self.reference.capacity() * size_of::<[f64; 3]>()
            + self.envelope.capacity() * size_of::<[f64; 4]>()
    }
}

/// The plant of dense evaluation, refused with backlash.
fn dense_plant(config: &Config) -> Result<Plant, CoreError> {
    if config.backlash.is_some() {
        return Err(CoreError::input(
            "backlash",
            "dense evaluation is not offered for runs with backlash (use the samples)",
        ));
    }
    Plant::new(config.axis.b(), config.axis.d(), config.coulomb)
}

/// A stored run ready to start: its samples counted, its reference and memory checked, its
/// buffers allocated (on the thread that makes it: a caller that runs the loop on a worker
/// thread makes it on its own, so that the buffers come from, and return to, its allocator
/// arena instead of being mapped afresh on the worker's at every call).
#[derive(Debug)]
pub struct Pending {
    run: DigitalRun,
    x0: Vector2<f64>,
    n: usize,
}

impl Pending {
    /// Checks a run as [`crate::digital::simulate`] does before it starts (its samples, its
    /// reference's length, and its memory against `budget` if given: [`check_memory`]) and
    /// allocates its buffers.
    ///
    /// # Errors
    /// As [`crate::digital::simulate`] before the loop; above the budget, as [`check_memory`].
    pub fn new(
        config: &Config,
        x0: Vector2<f64>,
        t_end: f64,
        reference: &impl SampledReference,
        budget: Option<&Budget>,
    ) -> Result<Self, CoreError> {
        let cfg = *config;
        let n = sample_count(t_end, cfg.period, cfg.max_samples)?;
        reference.check(n + 1)?;
        if let Some(budget) = budget {
            check_memory(&cfg, t_end, reference.tabulated(), budget)?;
        }
        let run = DigitalRun {
            config: cfg,
            t_end,
            t: Vec::with_capacity(n),
            x: Vec::with_capacity(n),
            other: Vec::with_capacity(if cfg.backlash.is_some() { n } else { 0 }),
            y: Vec::with_capacity(n),
            estimate: Vec::with_capacity(n),
            u: Vec::with_capacity(n),
            relay: Vec::with_capacity(n),
            reference: Vec::with_capacity(n + 1),
            envelope: Vec::with_capacity(n),
            x_end: x0,
            other_end: None,
            target: reference.constant(),
        };
        Ok(Self { run, x0, n })
    }

    /// Runs the loop on `reference` (the one given to [`Pending::new`]) until `cancel` is set
    /// (polled every [`crate::digital::sampled::CANCEL_EVERY`] samples): `Ok(None)` when it
    /// stopped on it (an incomplete run is never returned).
    ///
    /// # Errors
    /// As [`crate::digital::simulate`] (the errors found by the loop: `x0`, the defects, the
    /// observer).
    pub fn run(
        self,
        reference: &impl SampledReference,
        cancel: &Cancel,
    ) -> Result<Option<DigitalRun>, CoreError> {
        let Self { mut run, x0, n } = self;
        let cfg = run.config;
        let end = run_loop(
            &cfg,
            x0,
            run.t_end,
            n,
            reference,
            |st| {
                run.t.push(st.t);
                run.x.push(st.x);
                if let Some(o) = st.other {
                    run.other.push(o);
                }
                run.y.push(st.y);
                run.estimate.push(st.estimate);
                run.u.push(st.u);
                run.relay.push(st.relay);
                run.reference.push(st.reference);
                run.envelope.push(st.envelope);
            },
            cancel,
        )?;
        let Some((x_end, other_end, r_end)) = end else {
            return Ok(None);
        };
        run.x_end = x_end;
        run.other_end = other_end;
        run.reference.push(r_end);
        Ok(Some(run))
    }
}

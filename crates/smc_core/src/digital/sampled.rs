//! The sampled-data loop: measure at `t_k = k h`, estimate, compute, hold (ZOH), propagate
//! the plant exactly to `t_{k+1}`.
//!
//! At each `t_k` (tracking form of Corollary 7, evaluated at the sample):
//!
//! ```text
//! y_k  = q round(x1(t_k)/q) + n_k                      (sensor)
//! v_k  = speed estimate (observer, difference or true)  (observer)
//! s_k  = sign(beta sgn(y_k - xd(t_k)) + v_k - xd'(t_k)) (sign(0) = 0: relay off)
//! u_k  = sat(-alpha s_k + b xd'(t_k) + xd''(t_k), u_max)
//! ```
//!
//! `u_k` is applied on `[t_k, t_{k+1})`, or with the one-sample computation delay on
//! `[t_{k+1}, t_{k+2})` (the actuator outputs 0 during the first period). Samples are the
//! instants `k h < t_end`; the last period may be shorter and ends at `t_end`. The run length
//! is bounded by `max_samples` (an error, never a hang).

use crate::axis::Axis;
use crate::cancel::{Cancel, NEVER};
use crate::digital::backlash::{self, Backlash, TwoInertia};
use crate::digital::metrics::{Accumulator, MetricOptions, Metrics, Record};
use crate::digital::observer::{self, Discretized, ObserverKind};
use crate::digital::plant::{Piece, Plant};
use crate::digital::sensor::Sensor;
use crate::ecp;
use crate::error::{CoreError, finite_input};
use crate::memory::Budget;
use crate::tracking::{Cosine, Reference};
use nalgebra::Vector2;

/// Default bound on the number of samples of one run: a stored run holds
/// [`BYTES_PER_SAMPLE`] bytes per sample, so 2 000 000 samples are about 230 MB.
pub const DEFAULT_MAX_SAMPLES: u64 = 2_000_000;

/// Bytes a stored [`DigitalRun`] holds per sample: `t`, `y`, `u` (8 each), `x`, `estimate`
/// (16 each), `reference` (24), `envelope` (32) and `relay` (1); 16 more with backlash.
pub const BYTES_PER_SAMPLE: u64 = 113;

/// Bytes more per sample of a stored run with backlash (the other body's state, `other`).
pub const BACKLASH_BYTES_PER_SAMPLE: u64 = 16;

/// Bytes per instant of a tabulated reference ([`Table`]: `[xd, xd', xd'']`), held beside
/// the run while it runs.
pub const TABLE_BYTES_PER_SAMPLE: u64 = 24;

/// Samples between two checks of the cancellation token in the loop (a relaxed atomic load
/// every 1024 samples: free beside a sample's closed forms).
pub const CANCEL_EVERY: usize = 1024;

/// The default observer gain of [`Config::new`]: Example 10's `K` ([`ecp::OBSERVER_GAIN`]).
pub const DEFAULT_GAIN: [f64; 2] = ecp::OBSERVER_GAIN;

/// Everything about the digital implementation of one run.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Config {
    /// Controller and plant parameters (the plant has this `b` and `d`).
    pub axis: Axis,
    /// Sample period `h`, s (> 0, not longer than the horizon).
    pub period: f64,
    /// Speed estimate.
    pub observer: ObserverKind,
    /// Observer gain `K`.
    pub gain: [f64; 2],
    /// Encoder counts per revolution (`None`: unquantized).
    pub counts_per_rev: Option<u64>,
    /// Standard deviation of the additive measurement noise (position units).
    pub noise_std: f64,
    /// Seed of the noise stream.
    pub seed: u64,
    /// One-sample computation delay.
    pub delay: bool,
    /// Actuator saturation `|u| <= u_max` (`None`: none).
    pub u_max: Option<f64>,
    /// Coulomb friction level `Fc >= 0` of the plant.
    pub coulomb: f64,
    /// Backlash between motor and load (`None`: a rigid axis).
    pub backlash: Option<Backlash>,
    /// Bound on the number of samples.
    pub max_samples: u64,
}

impl Config {
    /// The ideal sampled loop with period `period`: true state measured, no defects.
    pub fn new(axis: Axis, period: f64) -> Self {
        Self {
            axis,
            period,
            observer: ObserverKind::Ideal,
            gain: DEFAULT_GAIN,
            counts_per_rev: None,
            noise_std: 0.0,
            seed: 0,
            delay: false,
            u_max: None,
            coulomb: 0.0,
            backlash: None,
            max_samples: DEFAULT_MAX_SAMPLES,
        }
    }
}

/// Number of sampling instants `k h < t_end` (at least 1).
///
/// # Errors
/// `t_end` or `period` not finite and positive, `period > t_end`, or more than `max_samples`.
pub fn sample_count(t_end: f64, period: f64, max_samples: u64) -> Result<usize, CoreError> {
    let t_end = finite_input("t_end", t_end)?;
    let period = finite_input("period", period)?;
    if period <= 0.0 {
        return Err(CoreError::input(
            "period",
            format!("the sample period must be > 0, got {period}"),
        ));
    }
    if t_end <= 0.0 {
        return Err(CoreError::input(
            "t_end",
            format!("must be > 0, got {t_end}"),
        ));
    }
    if period > t_end {
        return Err(CoreError::input(
            "period",
            format!("the sample period {period} is longer than the horizon t_end = {t_end}"),
        ));
    }
    // k h < t_end, with a ratio that is an integer up to rounding counted as that integer.
    let ratio = t_end / period;
    let n = (ratio * (1.0 - 4.0 * f64::EPSILON)).ceil().max(1.0);
    if n > max_samples as f64 {
        return Err(CoreError::input(
            "period",
            format!(
                "t_end/period needs {n:.0} samples (a stored run holds {BYTES_PER_SAMPLE} B per \
                 sample: {:.3e} bytes), more than max_samples = {max_samples}: use a longer \
                 `period`, a shorter `t_end` or raise `max_samples`",
                n * BYTES_PER_SAMPLE as f64
            ),
        ));
    }
    Ok(n as usize)
}

/// Bytes a stored run of `config` holds per sample: [`BYTES_PER_SAMPLE`], plus
/// [`BACKLASH_BYTES_PER_SAMPLE`] with backlash and [`TABLE_BYTES_PER_SAMPLE`] with a
/// tabulated reference (`table`).
pub fn bytes_per_sample(config: &Config, table: bool) -> u64 {
    BYTES_PER_SAMPLE
        + if config.backlash.is_some() {
            BACKLASH_BYTES_PER_SAMPLE
        } else {
            0
        }
        + if table { TABLE_BYTES_PER_SAMPLE } else { 0 }
}

/// Checks, before a stored run starts, that its worst-case memory fits in `budget`: its
/// samples (`min(max_samples, t_end/period + 1)` bounds them: [`sample_count`] refuses more
/// than `max_samples`) plus the one at `t_end`, each of [`bytes_per_sample`] bytes. Returns
/// the bytes needed.
///
/// # Errors
/// As [`sample_count`]; above the budget, naming `t_end, period` (what sets the number of
/// samples), the bytes needed and the budget.
pub fn check_memory(
    config: &Config,
    t_end: f64,
    table: bool,
    budget: &Budget,
) -> Result<u128, CoreError> {
    let n = sample_count(t_end, config.period, config.max_samples)?;
    budget.check(
        "t_end, period",
        &format!(
            "a digital run of {n} samples (t_end / period = {t_end} / {})",
            config.period
        ),
        u128::from(n as u64) + 1,
        bytes_per_sample(config, table),
    )
}

/// The reference at the sampling instants: index `k < n` is `t_k`, index `n` is `t_end`.
pub trait SampledReference {
    /// `[xd, xd', xd'']` at sample `k` (time `t`).
    fn at(&self, k: usize, t: f64) -> [f64; 3];
    /// `Some(xd)` for a constant target (exact in-period error bounds are then available).
    fn constant(&self) -> Option<f64> {
        None
    }
    /// Whether the reference is a table held beside the run (its bytes count in the run's
    /// memory: [`TABLE_BYTES_PER_SAMPLE`] per instant).
    fn tabulated(&self) -> bool {
        false
    }
    /// Checks that the reference covers `instants` instants (the samples and `t_end`).
    ///
    /// # Errors
    /// A table of another length.
    fn check(&self, instants: usize) -> Result<(), CoreError> {
        let _ = instants;
        Ok(())
    }
}

impl SampledReference for f64 {
    fn at(&self, _k: usize, _t: f64) -> [f64; 3] {
        [*self, 0.0, 0.0]
    }
    fn constant(&self) -> Option<f64> {
        Some(*self)
    }
}

impl SampledReference for Cosine {
    fn at(&self, _k: usize, t: f64) -> [f64; 3] {
        [self.position(t), self.velocity(t), self.acceleration(t)]
    }
}

/// A reference tabulated at the sampling instants and `t_end` (e.g. evaluated by Python).
#[derive(Debug, Clone, PartialEq)]
pub struct Table {
    values: Vec<[f64; 3]>,
}

impl Table {
    /// `values[k] = [xd, xd', xd'']` at `t_k` for `k < n`, and at `t_end` for `k = n`.
    ///
    /// # Errors
    /// Non-finite values.
    pub fn new(values: Vec<[f64; 3]>) -> Result<Self, CoreError> {
        if values.iter().flatten().any(|v| !v.is_finite()) {
            return Err(CoreError::input("reference", "values must be finite"));
        }
        Ok(Self { values })
    }

    /// Number of tabulated instants.
    pub fn len(&self) -> usize {
        self.values.len()
    }

    /// No instant tabulated.
    pub fn is_empty(&self) -> bool {
        self.values.is_empty()
    }
}

impl SampledReference for Table {
    fn at(&self, k: usize, _t: f64) -> [f64; 3] {
        self.values[k]
    }
    fn tabulated(&self) -> bool {
        true
    }
    fn check(&self, instants: usize) -> Result<(), CoreError> {
        if self.values.len() == instants {
            Ok(())
        } else {
            Err(CoreError::input(
                "reference",
                format!(
                    "needs one value per sampling instant and one at t_end ({instants}), got {}",
                    self.values.len()
                ),
            ))
        }
    }
}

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

    /// No sample (never true of a run from [`simulate`] or [`DigitalRun::validate`]d).
    pub fn is_empty(&self) -> bool {
        self.t.is_empty()
    }

    /// Bytes this run holds: its inline size plus the heap buffers of its vectors (their
    /// capacities): [`BYTES_PER_SAMPLE`] per sample (16 more with backlash) plus a constant.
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

    /// Checks that `config` and the constant `target` (`None`: a moving reference) are those
    /// this run holds, e.g. the settings a Python run object restores beside it.
    ///
    /// # Errors
    /// The first field that differs, named (`axis`, `period`, ..., `target`).
    pub fn check_config(&self, config: &Config, target: Option<f64>) -> Result<(), CoreError> {
        let (a, b) = (&self.config, config);
        let fields: [(&'static str, bool); 12] = [
            ("axis", a.axis == b.axis),
            ("period", a.period == b.period),
            ("observer", a.observer == b.observer),
            ("gain", a.gain == b.gain),
            ("counts_per_rev", a.counts_per_rev == b.counts_per_rev),
            ("noise_std", a.noise_std == b.noise_std),
            ("seed", a.seed == b.seed),
            ("delay", a.delay == b.delay),
            ("u_max", a.u_max == b.u_max),
            ("coulomb", a.coulomb == b.coulomb),
            ("backlash", a.backlash == b.backlash),
            ("max_samples", a.max_samples == b.max_samples),
        ];
        if let Some((name, _)) = fields.iter().find(|(_, same)| !same) {
            return Err(CoreError::input(
                name,
                "differs from the configuration the run was made with",
            ));
        }
        if self.target != target {
            return Err(CoreError::input(
                "target",
                format!(
                    "the run's reference is {}, got {}",
                    self.target
                        .map_or_else(|| "moving".to_string(), |x| format!("the constant {x}")),
                    target.map_or_else(
                        || "a moving one".to_string(),
                        |x| format!("the constant {x}")
                    )
                ),
            ));
        }
        Ok(())
    }

    /// Checks that this is a run the loop could have produced under its `config` (e.g. a run
    /// decoded from bytes): the configuration as [`simulate`] checks it (plant, sensor,
    /// saturation, defects, observer stability, the bound on the samples), `t_k = k h` for the
    /// `n` samples of `[0, t_end]`, every part of its length (`n`; `reference` `n + 1`;
    /// `other` `n` and `other_end` present exactly with backlash) and finite, `relay` in
    /// {-1, 0, 1}, `estimate` of position `y`, `u` the held law of `relay` and `reference`
    /// (one sample later, 0 first, with the delay), and a constant `target` only if every
    /// reference row is `[target, 0, 0]`.
    ///
    /// # Errors
    /// The first violation, naming the part (`t`, `x`, `u`, `relay`, `reference`, ...).
    pub fn validate(&self) -> Result<(), CoreError> {
        let cfg = &self.config;
        prepare(cfg)?;
        sample_count(self.t_end, cfg.period, cfg.max_samples)?;
        let n = check_samples(cfg.period, self.t_end, &self.t, &self.x, &self.u)?;
        let len = |name: &'static str, got: usize, want: usize| {
            if got == want {
                Ok(())
            } else {
                Err(CoreError::input(
                    name,
                    format!(
                        "must have {want} entries (one per sample{}), got {got}",
                        if want > n { " and one at t_end" } else { "" }
                    ),
                ))
            }
        };
        len("y", self.y.len(), n)?;
        len("estimate", self.estimate.len(), n)?;
        len("relay", self.relay.len(), n)?;
        len("reference", self.reference.len(), n + 1)?;
        len("envelope", self.envelope.len(), n)?;
        let geared = cfg.backlash.is_some();
        if geared {
            len("other", self.other.len(), n)?;
        } else if !self.other.is_empty() || self.other_end.is_some() {
            return Err(CoreError::input(
                "other",
                "a run without backlash has no other body",
            ));
        }
        if geared && self.other_end.is_none() {
            return Err(CoreError::input(
                "other_end",
                "a run with backlash needs the other body's state at t_end",
            ));
        }
        all_finite("y", self.y.iter().copied())?;
        all_finite("estimate", self.estimate.iter().flat_map(|e| [e[0], e[1]]))?;
        if let Some(k) = (0..n).find(|&k| self.estimate[k][0] != self.y[k]) {
            return Err(CoreError::input(
                "estimate",
                format!(
                    "the position used by the controller is the measurement: estimate[{k}] has \
                     {}, y[{k}] = {}",
                    self.estimate[k][0], self.y[k]
                ),
            ));
        }
        if let Some(k) = self.relay.iter().position(|s| !(-1..=1).contains(s)) {
            return Err(CoreError::input(
                "relay",
                format!("must be -1, 0 or 1, got {} at {k}", self.relay[k]),
            ));
        }
        all_finite("reference", self.reference.iter().flatten().copied())?;
        all_finite("envelope", self.envelope.iter().flatten().copied())?;
        all_finite("other", self.other.iter().flat_map(|v| [v[0], v[1]]))?;
        for (name, v) in [("x_end", Some(self.x_end)), ("other_end", self.other_end)] {
            if let Some(v) = v {
                finite_input(name, v[0])?;
                finite_input(name, v[1])?;
            }
        }
        self.check_law()?;
        if let Some(xd) = self.target {
            let xd = finite_input("target", xd)?;
            if let Some(k) = self.reference.iter().position(|r| *r != [xd, 0.0, 0.0]) {
                return Err(CoreError::input(
                    "target",
                    format!(
                        "a constant target {xd} needs every reference row to be [{xd}, 0, 0], \
                         row {k} is {:?} (pass no target for a moving reference)",
                        self.reference[k]
                    ),
                ));
            }
        }
        Ok(())
    }

    /// Checks that `u` is the held law of `relay` and `reference` (with the delay: one sample
    /// later, and 0 during the first period), on parts of checked lengths.
    fn check_law(&self) -> Result<(), CoreError> {
        let cfg = &self.config;
        let n = self.t.len();
        for k in 0..n {
            let Some(j) = (if cfg.delay { k.checked_sub(1) } else { Some(k) }) else {
                if self.u[0] != 0.0 {
                    return Err(CoreError::input(
                        "u",
                        format!(
                            "u[0] must be 0 with the one-sample delay (nothing is applied during \
                             the first period), got {}",
                            self.u[0]
                        ),
                    ));
                }
                continue;
            };
            let want = held(&cfg.axis, cfg.u_max, self.relay[j], self.reference[j]);
            if self.u[k] != want {
                return Err(CoreError::input(
                    "u",
                    format!(
                        "u[{k}] = {} is not the held control {want} of relay[{j}] and \
                         reference[{j}]{}",
                        self.u[k],
                        if cfg.delay { " (one-sample delay)" } else { "" }
                    ),
                ));
            }
        }
        Ok(())
    }
}

/// Refuses a non-finite value among `values`, naming the part.
fn all_finite(name: &'static str, mut values: impl Iterator<Item = f64>) -> Result<(), CoreError> {
    if values.all(f64::is_finite) {
        Ok(())
    } else {
        Err(CoreError::input(name, "values must be finite"))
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

/// Checks samples `(t, x, u)` of a run with period `h` over `[0, t_end]`: `n` samples as
/// [`sample_count`] gives, `t_k = k h` (to 1e-9 h), all finite. Returns `n`.
fn check_samples(
    h: f64,
    t_end: f64,
    t: &[f64],
    x: &[Vector2<f64>],
    u: &[f64],
) -> Result<usize, CoreError> {
    let n = sample_count(t_end, h, u64::MAX)?;
    if t.len() != n {
        return Err(CoreError::input(
            "t",
            format!(
                "must hold the {n} sampling instants k*period < t_end (period = {h}, t_end = \
                 {t_end}), got {} values",
                t.len()
            ),
        ));
    }
    if let Some(k) = (0..n).find(|&k| !t[k].is_finite() || (t[k] - k as f64 * h).abs() > 1e-9 * h) {
        return Err(CoreError::input(
            "t",
            format!(
                "must be the sorted sampling instants t_k = k*period (period = {h}): t[{k}] = {}, \
                 expected {}",
                t[k],
                k as f64 * h
            ),
        ));
    }
    if x.len() != n || u.len() != n {
        return Err(CoreError::input(
            "samples",
            format!(
                "t, x and u must have the same length {n}, got x: {}, u: {}",
                x.len(),
                u.len()
            ),
        ));
    }
    if let Some(k) = x
        .iter()
        .position(|v| !(v[0].is_finite() && v[1].is_finite()))
    {
        return Err(CoreError::input(
            "x",
            format!("must be finite, got {:?} at {k}", [x[k][0], x[k][1]]),
        ));
    }
    if let Some(k) = u.iter().position(|v| !v.is_finite()) {
        return Err(CoreError::input(
            "u",
            format!("must be finite, got {} at {k}", u[k]),
        ));
    }
    Ok(n)
}

/// The body that is not measured.
fn other_body(two: &TwoInertia, bl: &Backlash) -> Vector2<f64> {
    match bl.measured {
        backlash::Measured::Motor => two.load,
        backlash::Measured::Load => two.motor,
    }
}

/// The control law at a sample: relay sign `s = sign(beta sgn(y - xd) + v - xd')` (0 at 0)
/// and `u = sat(-alpha s + b xd' + xd'', u_max)`.
fn control(axis: &Axis, u_max: Option<f64>, y: f64, v: f64, r: [f64; 3]) -> (i8, f64) {
    let e1 = y - r[0];
    let sgn = if e1 > 0.0 {
        1.0
    } else if e1 < 0.0 {
        -1.0
    } else {
        0.0
    };
    let sigma = axis.beta() * sgn + (v - r[1]);
    let s: i8 = if sigma > 0.0 {
        1
    } else if sigma < 0.0 {
        -1
    } else {
        0
    };
    (s, held(axis, u_max, s, r))
}

/// The control of relay sign `s` under the reference `r = [xd, xd', xd'']`:
/// `sat(-alpha s + b xd' + xd'', u_max)` (Corollary 7 at the sample).
fn held(axis: &Axis, u_max: Option<f64>, s: i8, r: [f64; 3]) -> f64 {
    let u = -axis.alpha() * f64::from(s) + axis.b() * r[1] + r[2];
    u_max.map_or(u, |m| u.clamp(-m, m))
}

/// Validates the defects and builds the plant, the sensor and the discretized observer.
fn prepare(cfg: &Config) -> Result<(Plant, Sensor, Option<Discretized>), CoreError> {
    let axis = cfg.axis;
    let plant = Plant::new(axis.b(), axis.d(), cfg.coulomb)?;
    if let Some(bl) = cfg.backlash {
        Backlash::new(bl.delta, bl.load_fraction, bl.measured)?;
        if cfg.coulomb > 0.0 {
            return Err(CoreError::param(
                "coulomb",
                "Coulomb friction and backlash cannot be combined (not modelled): set one to 0",
            ));
        }
    }
    let sensor = Sensor::new(cfg.counts_per_rev, cfg.noise_std, cfg.seed)?;
    if let Some(m) = cfg.u_max {
        let m = finite_input("u_max", m)?;
        if m <= 0.0 {
            return Err(CoreError::input("u_max", format!("must be > 0, got {m}")));
        }
    }
    let uses_gain = matches!(
        cfg.observer,
        ObserverKind::Discrete | ObserverKind::Continuous
    );
    if uses_gain {
        let period = (cfg.observer == ObserverKind::Discrete).then_some(cfg.period);
        observer::check_gain(axis.b(), cfg.gain, period)?;
    }
    let disc = (cfg.observer == ObserverKind::Discrete)
        .then(|| Discretized::new(axis.b(), cfg.gain, cfg.period));
    Ok((plant, sensor, disc))
}

/// The result of a call polling [`NEVER`], which is never cancelled (so always `Some`).
fn uncancelled<T>(value: Option<T>) -> T {
    value.expect("a call polling NEVER runs to its end")
}

/// One sample of the loop, as [`run_loop`] reports it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Step {
    /// `t_k`.
    pub t: f64,
    /// True state at `t_k` (with backlash: of the measured body).
    pub x: Vector2<f64>,
    /// With backlash, the other body's state at `t_k`.
    pub other: Option<Vector2<f64>>,
    /// Measured position `y_k`.
    pub y: f64,
    /// `(position, speed)` used by the controller.
    pub estimate: Vector2<f64>,
    /// Control held on `[t_k, t_{k+1})`.
    pub u: f64,
    /// Relay sign `s_k`.
    pub relay: i8,
    /// `[xd, xd', xd'']` at `t_k`.
    pub reference: [f64; 3],
    /// Exact `[min x1, max x1, min x2, max x2]` over the period.
    pub envelope: [f64; 4],
}

/// The end of a run: the state at `t_end` (measured body), the other body's state with
/// backlash, and the reference at `t_end`.
pub type End = (Vector2<f64>, Option<Vector2<f64>>, [f64; 3]);

/// Runs the sampled loop from the absolute state `x0` over the `n` samples of `[0, t_end]`
/// (`n` from [`sample_count`]), handing each sample to `sink` in order: nothing is stored.
///
/// # Errors
/// As [`simulate`].
pub fn run_loop(
    config: &Config,
    x0: Vector2<f64>,
    t_end: f64,
    n: usize,
    reference: &impl SampledReference,
    sink: impl FnMut(&Step),
) -> Result<End, CoreError> {
    let end = run_loop_until(config, x0, t_end, n, reference, sink, &NEVER)?;
    Ok(uncancelled(end))
}

/// [`run_loop`] until `cancel` is set: the token is polled every [`CANCEL_EVERY`] samples
/// (and before the first); `Ok(None)` when the loop stopped on it, the run then incomplete
/// (`sink` received its first samples only).
///
/// # Errors
/// As [`simulate`].
pub fn run_loop_until(
    config: &Config,
    x0: Vector2<f64>,
    t_end: f64,
    n: usize,
    reference: &impl SampledReference,
    mut sink: impl FnMut(&Step),
    cancel: &Cancel,
) -> Result<Option<End>, CoreError> {
    let cfg = *config;
    let axis = cfg.axis;
    reference.check(n + 1)?;
    let x0 = Vector2::new(finite_input("x0", x0[0])?, finite_input("x0", x0[1])?);
    let (plant, mut sensor, disc) = prepare(&cfg)?;
    let h = cfg.period;

    let mut x = x0;
    let mut two = TwoInertia::at_rest_gap(x0);
    let mut xh = Vector2::zeros();
    let mut y_prev = 0.0;
    let mut u_pending = 0.0;
    for k in 0..n {
        if k % CANCEL_EVERY == 0 && cancel.is_cancelled() {
            return Ok(None);
        }
        let t = k as f64 * h;
        let y = sensor.measure(x[0]);
        if k == 0 {
            xh = Vector2::new(y, 0.0);
        }
        let v = match cfg.observer {
            ObserverKind::Ideal => x[1],
            ObserverKind::Difference => {
                if k == 0 {
                    0.0
                } else {
                    (y - y_prev) / h
                }
            }
            ObserverKind::Discrete | ObserverKind::Continuous => xh[1],
        };
        let r = reference.at(k, t);
        let (s, uc) = control(&axis, cfg.u_max, y, v, r);
        let u = if cfg.delay {
            std::mem::replace(&mut u_pending, uc)
        } else {
            uc
        };
        let x_k = x;
        let other = cfg.backlash.as_ref().map(|bl| other_body(&two, bl));

        let dt = if k + 1 == n { t_end - t } else { h };
        let mut env = [x[0], x[0], x[1], x[1]];
        let continuous = cfg.observer == ObserverKind::Continuous;
        let mut visit = |piece: &Piece| {
            let (lo, hi) = plant.piece_x1_range(piece);
            let x2_end = plant.piece_state(piece, piece.tau)[1];
            env[0] = env[0].min(lo);
            env[1] = env[1].max(hi);
            env[2] = env[2].min(piece.x0[1]).min(x2_end);
            env[3] = env[3].max(piece.x0[1]).max(x2_end);
            if continuous {
                xh = observer::continuous_step(&plant, cfg.gain, piece, u, xh);
            }
        };
        x = match &cfg.backlash {
            None => plant.advance(x, u, dt, &mut visit),
            Some(bl) => {
                two = backlash::advance(axis.b(), axis.d(), bl, two, u, dt, &mut visit);
                two.measured(bl.measured)
            }
        };
        env[2] = env[2].min(x[1]);
        env[3] = env[3].max(x[1]);
        sink(&Step {
            t,
            x: x_k,
            other,
            y,
            estimate: Vector2::new(y, v),
            u,
            relay: s,
            reference: r,
            envelope: env,
        });
        if let Some(d) = &disc {
            xh = d.step(xh, u, y);
        }
        y_prev = y;
    }
    let other_end = cfg.backlash.as_ref().map(|bl| other_body(&two, bl));
    Ok(Some((x, other_end, reference.at(n, t_end))))
}

/// Runs the sampled loop from the absolute state `x0` over `[0, t_end]`, storing every sample
/// ([`BYTES_PER_SAMPLE`] bytes each, bounded by `max_samples`).
///
/// # Errors
/// Non-finite `x0`; a bad `period`, `t_end`, `counts_per_rev`, `noise_std`, `u_max`,
/// `coulomb`, or an unstable observer gain (its poles named); a table reference of the wrong
/// length; more samples than `max_samples`.
pub fn simulate(
    config: &Config,
    x0: Vector2<f64>,
    t_end: f64,
    reference: &impl SampledReference,
) -> Result<DigitalRun, CoreError> {
    let run = simulate_until(config, x0, t_end, reference, None, &NEVER)?;
    Ok(uncancelled(run))
}

/// [`simulate`], first checking the run's worst-case memory against `budget` ([`check_memory`],
/// before anything is allocated), then running until `cancel` is set (polled every
/// [`CANCEL_EVERY`] samples): `Ok(None)` when it stopped on it (an incomplete run is never
/// returned). The same as [`Pending::new`] then [`Pending::run_until`].
///
/// # Errors
/// As [`simulate`]; above the budget, as [`check_memory`].
pub fn simulate_until(
    config: &Config,
    x0: Vector2<f64>,
    t_end: f64,
    reference: &impl SampledReference,
    budget: Option<&Budget>,
    cancel: &Cancel,
) -> Result<Option<DigitalRun>, CoreError> {
    Pending::new(config, x0, t_end, reference, budget)?.run_until(reference, cancel)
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
    /// Checks a run as [`simulate_until`] does before it starts (memory against `budget` if
    /// given) and allocates its buffers.
    ///
    /// # Errors
    /// As [`simulate_until`], before the loop.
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

    /// Runs the loop on `reference` (the one given to [`Pending::new`]) until `cancel` is set:
    /// `Ok(None)` when it stopped on it.
    ///
    /// # Errors
    /// As [`simulate`] (the errors found by the loop: `x0`, the defects, the observer).
    pub fn run_until(
        self,
        reference: &impl SampledReference,
        cancel: &Cancel,
    ) -> Result<Option<DigitalRun>, CoreError> {
        let Self { mut run, x0, n } = self;
        let cfg = run.config;
        let end = run_loop_until(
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

/// The metrics of the run [`simulate`] would return, computed period by period without
/// storing it (constant memory: `max_samples` then bounds the time, not the memory).
///
/// # Errors
/// As [`simulate`].
pub fn simulate_metrics(
    config: &Config,
    x0: Vector2<f64>,
    t_end: f64,
    reference: &impl SampledReference,
    opts: &MetricOptions,
) -> Result<Metrics, CoreError> {
    let m = simulate_metrics_until(config, x0, t_end, reference, opts, &NEVER)?;
    Ok(uncancelled(m))
}

/// [`simulate_metrics`] until `cancel` is set (polled every [`CANCEL_EVERY`] samples):
/// `Ok(None)` when it stopped on it.
///
/// # Errors
/// As [`simulate`].
pub fn simulate_metrics_until(
    config: &Config,
    x0: Vector2<f64>,
    t_end: f64,
    reference: &impl SampledReference,
    opts: &MetricOptions,
    cancel: &Cancel,
) -> Result<Option<Metrics>, CoreError> {
    let n = sample_count(t_end, config.period, config.max_samples)?;
    let mut acc = Accumulator::new(config.axis.beta(), t_end, reference.constant(), opts);
    let end = run_loop_until(
        config,
        x0,
        t_end,
        n,
        reference,
        |st| {
            acc.push(&Record {
                t: st.t,
                x: [st.x[0], st.x[1]],
                u: st.u,
                relay: st.relay,
                reference: st.reference,
                envelope: st.envelope,
            });
        },
        cancel,
    )?;
    Ok(end.map(|(x_end, _, r_end)| acc.finish([x_end[0], x_end[1]], r_end)))
}

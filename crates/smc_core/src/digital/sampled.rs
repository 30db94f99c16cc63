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
use crate::digital::backlash::{self, Backlash, TwoInertia};
use crate::digital::observer::{self, Discretized, ObserverKind};
use crate::digital::plant::{Piece, Plant};
use crate::digital::sensor::Sensor;
use crate::error::{CoreError, finite_input};
use crate::tracking::{Cosine, Reference};
use nalgebra::Vector2;

/// Default bound on the number of samples of one run.
pub const DEFAULT_MAX_SAMPLES: u64 = 50_000_000;

/// Example 10's observer gain `K = (122.57, 3450)`.
pub const DEFAULT_GAIN: [f64; 2] = [122.57, 3450.0];

/// The ECP Model 220 controller period, s (SPEC §5).
pub const ECP_PERIOD: f64 = 4.42e-3;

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
                "t_end/period = {ratio:.6e} samples exceed max_samples = {max_samples}: use a \
                 longer period, a shorter horizon or raise max_samples"
            ),
        ));
    }
    Ok(n as usize)
}

/// The reference at the sampling instants: index `k < n` is `t_k`, index `n` is `t_end`.
pub trait SampledReference {
    /// `[xd, xd', xd'']` at sample `k` (time `t`).
    fn at(&self, k: usize, t: f64) -> [f64; 3];
    /// `Some(xd)` for a constant target (exact in-period error bounds are then available).
    fn constant(&self) -> Option<f64> {
        None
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
    fn plant(&self) -> Plant {
        Plant::new(
            self.config.axis.b(),
            self.config.axis.d(),
            self.config.coulomb,
        )
        .expect("validated at simulation")
    }

    /// Exact state at time `t in [0, t_end]`: the plant propagated from the last sample
    /// before `t` under its held control.
    ///
    /// # Errors
    /// `t` not finite or outside `[0, t_end]`, or a run with backlash (not offered).
    pub fn state_at(&self, t: f64) -> Result<Vector2<f64>, CoreError> {
        if self.config.backlash.is_some() {
            return Err(CoreError::input(
                "times",
                "dense evaluation is not offered for runs with backlash (use the samples)",
            ));
        }
        dense_state(
            &self.plant(),
            self.config.period,
            (&self.t, &self.x, &self.u),
            self.t_end,
            t,
        )
    }
}

/// Exact state at `time in [0, t_end]` of a run given by its samples `(t_k, x_k, u_k)`: the
/// plant propagated from the last sample before `time` under its held control.
///
/// # Errors
/// Samples of different lengths or none, `time` not finite or outside `[0, t_end]`.
pub fn dense_state(
    plant: &Plant,
    period: f64,
    samples: (&[f64], &[Vector2<f64>], &[f64]),
    t_end: f64,
    time: f64,
) -> Result<Vector2<f64>, CoreError> {
    let (t, x, u) = samples;
    let n = t.len();
    if n == 0 || x.len() != n || u.len() != n {
        return Err(CoreError::input(
            "samples",
            "t, x and u must have the same non-zero length",
        ));
    }
    let time = finite_input("times", time)?;
    if !(0.0..=t_end).contains(&time) {
        return Err(CoreError::input(
            "times",
            format!("must lie in [0, t_end = {t_end}], got {time}"),
        ));
    }
    let mut k = ((time / period).floor() as usize).min(n - 1);
    while k > 0 && t[k] > time {
        k -= 1;
    }
    while k + 1 < n && t[k + 1] <= time {
        k += 1;
    }
    Ok(plant.advance(x[k], u[k], time - t[k], |_| {}))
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
    let u = -axis.alpha() * f64::from(s) + axis.b() * r[1] + r[2];
    (s, u_max.map_or(u, |m| u.clamp(-m, m)))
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

/// Runs the sampled loop from the absolute state `x0` over `[0, t_end]`.
///
/// # Errors
/// Non-finite `x0`; a bad `period`, `t_end`, `counts_per_rev`, `noise_std`, `u_max`,
/// `coulomb`, or an unstable observer gain (its poles named); a table reference of the wrong
/// length.
pub fn simulate(
    config: &Config,
    x0: Vector2<f64>,
    t_end: f64,
    reference: &impl SampledReference,
) -> Result<DigitalRun, CoreError> {
    let cfg = *config;
    let axis = cfg.axis;
    let n = sample_count(t_end, cfg.period, cfg.max_samples)?;
    reference.check(n + 1)?;
    let x0 = Vector2::new(finite_input("x0", x0[0])?, finite_input("x0", x0[1])?);
    let (plant, mut sensor, disc) = prepare(&cfg)?;
    let h = cfg.period;

    let mut run = DigitalRun {
        config: cfg,
        t_end,
        t: Vec::with_capacity(n),
        x: Vec::with_capacity(n),
        other: Vec::new(),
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
    let mut x = x0;
    let mut two = TwoInertia::at_rest_gap(x0);
    let mut xh = Vector2::zeros();
    let mut y_prev = 0.0;
    let mut u_pending = 0.0;
    for k in 0..n {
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
        run.t.push(t);
        run.x.push(x);
        if let Some(bl) = &cfg.backlash {
            run.other.push(other_body(&two, bl));
        }
        run.y.push(y);
        run.estimate.push(Vector2::new(y, v));
        run.u.push(u);
        run.relay.push(s);
        run.reference.push(r);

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
        run.envelope.push(env);
        if let Some(d) = &disc {
            xh = d.step(xh, u, y);
        }
        y_prev = y;
    }
    run.x_end = x;
    run.other_end = cfg.backlash.as_ref().map(|bl| other_body(&two, bl));
    run.reference.push(reference.at(n, t_end));
    Ok(run)
}

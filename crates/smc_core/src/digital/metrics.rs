//! Chattering and accuracy metrics of a sampled run, from its samples and its exact
//! per-period envelopes.
//!
//! With `e = x - (xd, xd')` and the late window `W = [t_w, t_end]`, `t_w = (1 - window) t_end`:
//!
//! * `switching_frequency`: sign changes of the relay `s_k` (between consecutive non-zero
//!   signs) inside `W`, per second of `W`; `n_switches` counts them over the whole run.
//! * `total_variation`: `sum_k |u_k - u_{k-1}|` over the whole run (`u` is piecewise constant,
//!   so this is its exact total variation).
//! * `position_bound`, `velocity_bound`: `sup |e1|`, `sup |e2|` over the periods starting in
//!   `W`. For a constant target this is exact (the envelope of each period holds the true
//!   extremes: `x1` peaks where `x2 = 0`, a closed-form instant, and `x2` is monotone within a
//!   held period); for a moving reference it is the maximum over the samples.
//! * `position_ratio`, `velocity_ratio`: the bound over the second half of `W` divided by the
//!   bound over its first half. The window rule: the bounds are "ultimate" when both ratios
//!   are close to 1 (the bound stopped shrinking); a ratio well below 1 says that the window
//!   starts too early.
//! * `time_to_cruise`: the first sample with `e1 != 0` and `|e2 + beta sgn(e1)| <= band beta`
//!   (within `band` of the cruise speed, heading to the target); NaN if never.
//! * `cruise_rms`, `cruise_max`: RMS and maximum of `|e2 + beta sgn(e1)|` over the samples from
//!   `time_to_cruise` while `sgn(e1)` keeps its sign (the cruise); NaN without a cruise.
//! * `final_e1`, `final_e2`: the exact error at `t_end`.

use crate::digital::storage::DigitalRun;
use crate::error::{CoreError, finite_input};

/// Window and band of the metrics.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MetricOptions {
    /// Late window, as a fraction of the horizon in `(0, 1]` (default 0.5).
    pub window: f64,
    /// Cruise band, as a fraction of `beta` in `(0, 1)` (default 0.1).
    pub band: f64,
}

impl Default for MetricOptions {
    fn default() -> Self {
        Self {
            window: 0.5,
            band: 0.1,
        }
    }
}

impl MetricOptions {
    /// Validated options.
    ///
    /// # Errors
    /// `window` outside `(0, 1]` or `band` outside `(0, 1)`.
    pub fn new(window: f64, band: f64) -> Result<Self, CoreError> {
        let window = finite_input("window", window)?;
        let band = finite_input("band", band)?;
        if !(window > 0.0 && window <= 1.0) {
            return Err(CoreError::input(
                "window",
                format!("the late window is a fraction of the horizon in (0, 1], got {window}"),
            ));
        }
        if !(band > 0.0 && band < 1.0) {
            return Err(CoreError::input(
                "band",
                format!("the cruise band is a fraction of beta in (0, 1), got {band}"),
            ));
        }
        Ok(Self { window, band })
    }
}

/// The metrics of one run (see the module docs).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Metrics {
    /// Relay sign changes per second in the late window, Hz.
    pub switching_frequency: f64,
    /// Relay sign changes over the whole run.
    pub n_switches: u64,
    /// Total variation of `u` over the whole run.
    pub total_variation: f64,
    /// `sup |x1 - xd|` over the late window.
    pub position_bound: f64,
    /// `sup |x2 - xd'|` over the late window.
    pub velocity_bound: f64,
    /// Second-half over first-half position bound in the window.
    pub position_ratio: f64,
    /// Second-half over first-half velocity bound in the window.
    pub velocity_ratio: f64,
    /// First sample within the cruise band, s.
    pub time_to_cruise: f64,
    /// RMS cruise-speed error.
    pub cruise_rms: f64,
    /// Maximum cruise-speed error.
    pub cruise_max: f64,
    /// `x1 - xd` at `t_end`.
    pub final_e1: f64,
    /// `x2 - xd'` at `t_end`.
    pub final_e2: f64,
}

impl Metrics {
    /// Number of `f64` values of [`Metrics::to_array`].
    pub const LEN: usize = 12;

    /// Names of [`Metrics::to_array`], in order.
    pub const NAMES: [&'static str; Self::LEN] = [
        "switching_frequency",
        "n_switches",
        "total_variation",
        "position_bound",
        "velocity_bound",
        "position_ratio",
        "velocity_ratio",
        "time_to_cruise",
        "cruise_rms",
        "cruise_max",
        "final_e1",
        "final_e2",
    ];

    /// The metrics as an array, in the order of [`Metrics::NAMES`].
    pub fn to_array(&self) -> [f64; Self::LEN] {
        [
            self.switching_frequency,
            self.n_switches as f64,
            self.total_variation,
            self.position_bound,
            self.velocity_bound,
            self.position_ratio,
            self.velocity_ratio,
            self.time_to_cruise,
            self.cruise_rms,
            self.cruise_max,
            self.final_e1,
            self.final_e2,
        ]
    }

    /// Metrics of `run`.
    pub fn compute(run: &DigitalRun, opts: &MetricOptions) -> Self {
        let mut acc = Accumulator::new(run.config.axis.beta(), run.t_end, run.target, opts);
        for k in 0..run.t.len() {
            acc.push(&Record {
                t: run.t[k],
                x: [run.x[k][0], run.x[k][1]],
                u: run.u[k],
                relay: run.relay[k],
                reference: run.reference[k],
                envelope: run.envelope[k],
            });
        }
        acc.finish([run.x_end[0], run.x_end[1]], run.reference[run.t.len()])
    }
}

/// What the metrics need of one sample `k`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Record {
    /// `t_k`.
    pub t: f64,
    /// True state at `t_k`.
    pub x: [f64; 2],
    /// Control held on `[t_k, t_{k+1})`.
    pub u: f64,
    /// Relay sign `s_k`.
    pub relay: i8,
    /// `[xd, xd', xd'']` at `t_k`.
    pub reference: [f64; 3],
    /// Exact `[min x1, max x1, min x2, max x2]` over the period.
    pub envelope: [f64; 4],
}

/// The cruise, followed sample by sample.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Cruise {
    /// No sample in the band yet.
    Searching,
    /// From `t0`, on the side `side` of the target; `sum`, `max`, `m` of the cruise errors.
    On {
        t0: f64,
        side: f64,
        sum: f64,
        max: f64,
        m: u32,
        ended: bool,
    },
}

/// The metrics computed period by period (one pass, constant memory): a run streamed into
/// it sample by sample gives the same values as [`Metrics::compute`] on the stored run.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Accumulator {
    beta: f64,
    band: f64,
    t_end: f64,
    t_w: f64,
    t_mid: f64,
    target: Option<f64>,
    n_switches: u64,
    in_window: u64,
    last: i8,
    u_prev: Option<f64>,
    total_variation: f64,
    pos: [f64; 2],
    vel: [f64; 2],
    cruise: Cruise,
}

impl Accumulator {
    /// An empty accumulator for a run of horizon `t_end` (validated by the run), with the
    /// exact envelope bounds when the reference is the constant `target`.
    pub fn new(beta: f64, t_end: f64, target: Option<f64>, opts: &MetricOptions) -> Self {
        let t_w = (1.0 - opts.window) * t_end;
        Self {
            beta,
            band: opts.band * beta,
            t_end,
            t_w,
            t_mid: 0.5 * (t_w + t_end),
            target,
            n_switches: 0,
            in_window: 0,
            last: 0,
            u_prev: None,
            total_variation: 0.0,
            pos: [0.0; 2],
            vel: [0.0; 2],
            cruise: Cruise::Searching,
        }
    }

    /// Adds sample `k` (samples in order).
    pub fn push(&mut self, r: &Record) {
        // Relay sign changes.
        let s = r.relay;
        if s != 0 {
            if self.last != 0 && s != self.last {
                self.n_switches += 1;
                if r.t >= self.t_w {
                    self.in_window += 1;
                }
            }
            self.last = s;
        }
        if let Some(p) = self.u_prev {
            self.total_variation += (r.u - p).abs();
        }
        self.u_prev = Some(r.u);

        let (e1, e2) = (r.x[0] - r.reference[0], r.x[1] - r.reference[1]);
        // Bounds over the window, split in halves.
        if r.t >= self.t_w {
            let half = usize::from(r.t >= self.t_mid);
            let (p, v) = if let Some(xd) = self.target {
                let env = r.envelope;
                (
                    (env[0] - xd).abs().max((env[1] - xd).abs()),
                    env[2].abs().max(env[3].abs()),
                )
            } else {
                (e1.abs(), e2.abs())
            };
            self.pos[half] = self.pos[half].max(p);
            self.vel[half] = self.vel[half].max(v);
        }

        // Cruise.
        let (sg, c, moving) = (e1.signum(), (e2 + self.beta * e1.signum()).abs(), e1 != 0.0);
        match &mut self.cruise {
            Cruise::Searching => {
                if moving && c <= self.band {
                    self.cruise = Cruise::On {
                        t0: r.t,
                        side: sg,
                        sum: c * c,
                        max: c,
                        m: 1,
                        ended: false,
                    };
                }
            }
            Cruise::On {
                side,
                sum,
                max,
                m,
                ended,
                ..
            } => {
                if !*ended {
                    if !moving || sg != *side {
                        *ended = true;
                    } else {
                        *sum += c * c;
                        *max = max.max(c);
                        *m += 1;
                    }
                }
            }
        }
    }

    /// The metrics, given the state `x_end` and the reference `r_end` at `t_end`.
    pub fn finish(&self, x_end: [f64; 2], r_end: [f64; 3]) -> Metrics {
        let ratio = |b: [f64; 2]| if b[0] > 0.0 { b[1] / b[0] } else { f64::NAN };
        let (time_to_cruise, cruise_rms, cruise_max) = match self.cruise {
            Cruise::Searching => (f64::NAN, f64::NAN, f64::NAN),
            Cruise::On {
                t0, sum, max, m, ..
            } => (t0, (sum / f64::from(m)).sqrt(), max),
        };
        let (pos, vel) = (self.pos, self.vel);
        Metrics {
            switching_frequency: self.in_window as f64 / (self.t_end - self.t_w),
            n_switches: self.n_switches,
            total_variation: self.total_variation,
            position_bound: pos[0].max(pos[1]),
            velocity_bound: vel[0].max(vel[1]),
            position_ratio: ratio(pos),
            velocity_ratio: ratio(vel),
            time_to_cruise,
            cruise_rms,
            cruise_max,
            final_e1: x_end[0] - r_end[0],
            final_e2: x_end[1] - r_end[1],
        }
    }
}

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

use crate::digital::sampled::DigitalRun;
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
        let n = run.t.len();
        let beta = run.config.axis.beta();
        let t_end = run.t_end;
        let t_w = (1.0 - opts.window) * t_end;
        let t_mid = 0.5 * (t_w + t_end);
        let err = |k: usize| {
            let r = run.reference[k];
            (run.x[k][0] - r[0], run.x[k][1] - r[1])
        };

        // Relay sign changes.
        let (mut n_switches, mut in_window) = (0_u64, 0_u64);
        let mut last = 0_i8;
        for k in 0..n {
            let s = run.relay[k];
            if s != 0 {
                if last != 0 && s != last {
                    n_switches += 1;
                    if run.t[k] >= t_w {
                        in_window += 1;
                    }
                }
                last = s;
            }
        }
        let total_variation = run.u.windows(2).map(|w| (w[1] - w[0]).abs()).sum();

        // Bounds over the window, split in halves.
        let mut pos = [0.0_f64; 2];
        let mut vel = [0.0_f64; 2];
        for k in 0..n {
            if run.t[k] < t_w {
                continue;
            }
            let half = usize::from(run.t[k] >= t_mid);
            let (p, v) = if let Some(xd) = run.target {
                let env = run.envelope[k];
                (
                    (env[0] - xd).abs().max((env[1] - xd).abs()),
                    env[2].abs().max(env[3].abs()),
                )
            } else {
                let (e1, e2) = err(k);
                (e1.abs(), e2.abs())
            };
            pos[half] = pos[half].max(p);
            vel[half] = vel[half].max(v);
        }
        let ratio = |b: [f64; 2]| if b[0] > 0.0 { b[1] / b[0] } else { f64::NAN };

        // Cruise.
        let cruise_err = |k: usize| {
            let (e1, e2) = err(k);
            (e1.signum(), (e2 + beta * e1.signum()).abs(), e1 != 0.0)
        };
        let start = (0..n).find(|&k| {
            let (_, c, moving) = cruise_err(k);
            moving && c <= opts.band * beta
        });
        let (time_to_cruise, cruise_rms, cruise_max) = match start {
            None => (f64::NAN, f64::NAN, f64::NAN),
            Some(k0) => {
                let side = cruise_err(k0).0;
                let (mut sum, mut max, mut m) = (0.0, 0.0_f64, 0_u32);
                for k in k0..n {
                    let (sg, c, moving) = cruise_err(k);
                    if !moving || sg != side {
                        break;
                    }
                    sum += c * c;
                    max = max.max(c);
                    m += 1;
                }
                (run.t[k0], (sum / f64::from(m)).sqrt(), max)
            }
        };
        let r_end = run.reference[n];
        Self {
            switching_frequency: in_window as f64 / (t_end - t_w),
            n_switches,
            total_variation,
            position_bound: pos[0].max(pos[1]),
            velocity_bound: vel[0].max(vel[1]),
            position_ratio: ratio(pos),
            velocity_ratio: ratio(vel),
            time_to_cruise,
            cruise_rms,
            cruise_max,
            final_e1: run.x_end[0] - r_end[0],
            final_e2: run.x_end[1] - r_end[1],
        }
    }
}

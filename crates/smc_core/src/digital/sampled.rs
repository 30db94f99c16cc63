//! The sampled-data loop: measure at `t_k = k h`, decide, hold (ZOH), propagate the plant
//! exactly to `t_{k+1}`.
//!
//! At each sample `k` (samples are the instants `k h < t_end`; the last period may be shorter
//! and ends at `t_end`):
//!
//! ```text
//! y_k = q round(x1(t_k)/q) + n_k                        (sensor)
//! (v_k, s_k, u_k) = the controller's decision on y_k     (observer and law)
//! x(t_{k+1}) = plant under u_k held over [t_k, t_{k+1}), in closed form (plant, backlash)
//! ```
//!
//! with the envelope `[min x1, max x1, min x2, max x2]` of the period taken exactly over its
//! constant-mode pieces, and the continuous observer advanced over the same pieces. The run
//! length is bounded by `max_samples` (an error, never a hang), and every loop polls its
//! cancellation token every [`CANCEL_EVERY`] samples (callers with no interrupt source pass
//! [`crate::cancel::NEVER`]).
//!
//! [`run_loop`] hands each sample to a sink; [`simulate`] stores them
//! ([`crate::digital::DigitalRun`]); [`simulate_metrics`] folds them into the metrics without
//! storing them.

use crate::cancel::Cancel;
use crate::digital::backlash::{self, Backlash, TwoInertia};
use crate::digital::config::Config;
use crate::digital::metrics::{Accumulator, MetricOptions, Metrics, Record};
use crate::digital::plant::Piece;
use crate::digital::reference::SampledReference;
use crate::digital::sizing::sample_count;
use crate::digital::storage::{DigitalRun, Pending};
use crate::error::{CoreError, finite_input};
use nalgebra::Vector2;

/// Samples between two checks of the cancellation token in the loop (a relaxed atomic load
/// every 1024 samples: free beside a sample's closed forms).
pub const CANCEL_EVERY: usize = 1024;

/// The body that is not measured.
fn other_body(two: &TwoInertia, bl: &Backlash) -> Vector2<f64> {
    match bl.measured {
        backlash::Measured::Motor => two.load,
        backlash::Measured::Load => two.motor,
    }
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
/// (`n` from [`sample_count`]), handing each sample to `sink` in order (nothing is stored),
/// until `cancel` is set: the token is polled every [`CANCEL_EVERY`] samples (and before the
/// first); `Ok(None)` when the loop stopped on it, the run then incomplete (`sink` received
/// its first samples only).
///
/// # Errors
/// As [`simulate`].
pub fn run_loop(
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
    let (plant, mut sensor, mut controller) = cfg.prepare()?;
    let h = cfg.period;

    let mut x = x0;
    let mut two = TwoInertia::at_rest_gap(x0);
    for k in 0..n {
        if k % CANCEL_EVERY == 0 && cancel.is_cancelled() {
            return Ok(None);
        }
        let t = k as f64 * h;
        let y = sensor.measure(x[0]);
        let r = reference.at(k, t);
        let decision = controller.decide(y, x[1], r);
        let u = decision.u;
        let x_k = x;
        let other = cfg.backlash.as_ref().map(|bl| other_body(&two, bl));

        let dt = if k + 1 == n { t_end - t } else { h };
        let mut env = [x[0], x[0], x[1], x[1]];
        let mut visit = |piece: &Piece| {
            let (lo, hi) = plant.piece_x1_range(piece);
            let x2_end = plant.piece_state(piece, piece.tau)[1];
            env[0] = env[0].min(lo);
            env[1] = env[1].max(hi);
            env[2] = env[2].min(piece.x0[1]).min(x2_end);
            env[3] = env[3].max(piece.x0[1]).max(x2_end);
            controller.observe(&plant, piece, u);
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
            estimate: Vector2::new(y, decision.estimate),
            u,
            relay: decision.relay,
            reference: r,
            envelope: env,
        });
        controller.end_period(y, u);
    }
    let other_end = cfg.backlash.as_ref().map(|bl| other_body(&two, bl));
    Ok(Some((x, other_end, reference.at(n, t_end))))
}

/// Runs the sampled loop from the absolute state `x0` over `[0, t_end]`, storing every sample
/// ([`crate::digital::sizing::BYTES_PER_SAMPLE`] bytes each, bounded by `max_samples`), until
/// `cancel` is set (polled every [`CANCEL_EVERY`] samples): `Ok(None)` when it stopped on it
/// (an incomplete run is never returned). The same as [`Pending::new`] (without a memory
/// budget) then [`Pending::run`].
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
    cancel: &Cancel,
) -> Result<Option<DigitalRun>, CoreError> {
    Pending::new(config, x0, t_end, reference, None)?.run(reference, cancel)
}

/// The metrics of the run [`simulate`] would return, computed period by period without
/// storing it (constant memory: `max_samples` then bounds the time, not the memory), until
/// `cancel` is set (polled every [`CANCEL_EVERY`] samples): `Ok(None)` when it stopped on it.
///
/// # Errors
/// As [`simulate`].
pub fn simulate_metrics(
    config: &Config,
    x0: Vector2<f64>,
    t_end: f64,
    reference: &impl SampledReference,
    opts: &MetricOptions,
    cancel: &Cancel,
) -> Result<Option<Metrics>, CoreError> {
    let n = sample_count(t_end, config.period, config.max_samples)?;
    let mut acc = Accumulator::new(config.axis.beta(), t_end, reference.constant(), opts);
    let end = run_loop(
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

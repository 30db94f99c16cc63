//! The sampled controller: its law, its state between samples, its replay on a log, and the
//! ultimate bounds its relay settles to.
//!
//! At each sample `t_k` (the tracking form of Corollary 7, evaluated at the sample; [`Law`]):
//!
//! ```text
//! s_k = sign(beta sgn(y_k - xd(t_k)) + v_k - xd'(t_k))     (sign(0) = 0: relay off)
//! u_k = sat(-alpha s_k + b xd'(t_k) + xd''(t_k), u_max)
//! ```
//!
//! on the measured position `y_k` and the speed estimate `v_k` of the observer
//! ([`crate::digital::observer`]: the discrete observer `xh_{k+1} = Ad xh_k + Bu u_k + By y_k`,
//! the continuous one integrated with the plant, the difference `(y_k - y_{k-1})/h`, or the
//! true speed), every observer starting at `(y_0, 0)`. `u_k` is applied on `[t_k, t_{k+1})`,
//! or with the one-sample delay on `[t_{k+1}, t_{k+2})` (0 during the first period).
//! [`Controller`] holds what the controller carries from one sample to the next (the
//! observer's state, the last measurement, the pending control); the loop
//! ([`crate::digital::sampled`]) and [`replay`] step the same controller, so a replay on the
//! loop's measurements gives back the loop's controls exactly.
//!
//! # Ultimate bounds of the sampled relay ([`SampledLaw`])
//!
//! In the final phase `|x2| < beta`, so `sign(sigma) = sign(x1(t_k))`: a sampled relay on
//! position, damped only by viscosity. `V = x2²/2 + alpha |x1|` has `V' = -b x2²` while
//! `u = -alpha sign(x1)`. A crossing of `x1 = 0` at speed `v` is seen up to one period late:
//! during the delay `delta in [0, h)` the control still pushes forward and
//! `V' = -b x2² + 2 alpha |x2|`, so the late switch injects about `2 alpha v delta`, on
//! average `alpha v h` (`delta` uniform). Viscosity removes per half cycle (duration about
//! `2v/alpha`, `x2` going from `v` to `-v` at rate about `alpha`)
//! `b int x2² dt = 2 b v³ / (3 alpha)`. The balance gives
//!
//! ```text
//! v² = 3 alpha² h / (2 b),   velocity bound ~ alpha sqrt(3 h / (2 b))   ∝ h^(1/2)
//! position bound ~ v² / (2 alpha) = 3 alpha h / (4 b)                   ∝ h^1
//! switching frequency ~ alpha / (2 v)       (two sign changes per cycle of 4 v / alpha)
//! ```
//!
//! (not the `h²`/`h` of second-order sliding), valid while `sqrt(3 b h / 2) << 1` and
//! `v < beta`. The test `sampled_bounds_scale_as_predicted` fits both exponents and checks
//! the prefactors; `docs/theory/sampled_scaling.md` has the derivation and the measurements.

use crate::axis::Axis;
use crate::digital::observer::{self, Discretized, ObserverKind};
use crate::digital::plant::{Piece, Plant};
use crate::digital::reference::SampledReference;
use crate::error::{CoreError, finite_input, finite_param};
use nalgebra::Vector2;

/// The control law at a sample (module docs), with the controller's `b`, `alpha`, `beta` and
/// saturation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Law {
    b: f64,
    alpha: f64,
    beta: f64,
    u_max: Option<f64>,
}

/// Refuses a parameter that is not finite and > 0.
fn positive(name: &'static str, value: f64) -> Result<f64, CoreError> {
    let v = finite_param(name, value)?;
    if v > 0.0 {
        Ok(v)
    } else {
        Err(CoreError::param(name, format!("must be > 0, got {v}")))
    }
}

impl Law {
    /// The law with these gains, which need not satisfy Theorem 5 (a fit tries candidates).
    ///
    /// # Errors
    /// `b`, `alpha` or `beta` not finite and > 0, `u_max` not finite and > 0 (named).
    pub fn new(b: f64, alpha: f64, beta: f64, u_max: Option<f64>) -> Result<Self, CoreError> {
        let (b, alpha, beta) = (
            positive("b", b)?,
            positive("alpha", alpha)?,
            positive("beta", beta)?,
        );
        if let Some(m) = u_max {
            let m = finite_input("u_max", m)?;
            if m <= 0.0 {
                return Err(CoreError::input("u_max", format!("must be > 0, got {m}")));
            }
        }
        Ok(Self {
            b,
            alpha,
            beta,
            u_max,
        })
    }

    /// The law of a (valid) axis, with `u_max` checked by the caller.
    pub(crate) fn of_axis(axis: &Axis, u_max: Option<f64>) -> Self {
        Self {
            b: axis.b(),
            alpha: axis.alpha(),
            beta: axis.beta(),
            u_max,
        }
    }

    /// The relay sign `s = sign(beta sgn(y - xd) + v - xd')` (0 at 0) and the control
    /// `u = sat(-alpha s + b xd' + xd'', u_max)` on the measurement `y`, the speed estimate
    /// `v` and the reference `r = [xd, xd', xd'']`.
    pub fn control(&self, y: f64, v: f64, r: [f64; 3]) -> (i8, f64) {
        let e1 = y - r[0];
        let sgn = if e1 > 0.0 {
            1.0
        } else if e1 < 0.0 {
            -1.0
        } else {
            0.0
        };
        let sigma = self.beta * sgn + (v - r[1]);
        let s: i8 = if sigma > 0.0 {
            1
        } else if sigma < 0.0 {
            -1
        } else {
            0
        };
        (s, self.held(s, r))
    }

    /// The control of relay sign `s` under the reference `r = [xd, xd', xd'']`:
    /// `sat(-alpha s + b xd' + xd'', u_max)`.
    pub fn held(&self, s: i8, r: [f64; 3]) -> f64 {
        let u = -self.alpha * f64::from(s) + self.b * r[1] + r[2];
        self.u_max.map_or(u, |m| u.clamp(-m, m))
    }
}

/// What the controller decides at a sample.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Decision {
    /// The speed estimate `v_k` it used.
    pub estimate: f64,
    /// The relay sign `s_k` it computed.
    pub relay: i8,
    /// The control applied on `[t_k, t_{k+1})` (with the delay: the one computed at `t_{k-1}`,
    /// 0 first).
    pub u: f64,
}

/// The controller between samples: its law, its observer and what they carry over.
#[derive(Debug, Clone)]
pub struct Controller {
    law: Law,
    observer: ObserverKind,
    gain: [f64; 2],
    period: f64,
    delay: bool,
    disc: Option<Discretized>,
    xh: Vector2<f64>,
    y_prev: f64,
    pending: f64,
    k: usize,
}

impl Controller {
    /// A controller before its first sample (the gain and period checked by the caller; the
    /// discrete observer's matrices are computed here).
    pub(crate) fn new(
        law: Law,
        observer: ObserverKind,
        gain: [f64; 2],
        period: f64,
        delay: bool,
    ) -> Self {
        Self {
            law,
            observer,
            gain,
            period,
            delay,
            disc: (observer == ObserverKind::Discrete)
                .then(|| Discretized::new(law.b, gain, period)),
            xh: Vector2::zeros(),
            y_prev: 0.0,
            pending: 0.0,
            k: 0,
        }
    }

    /// The decision at the next sample, on the measured position `y`, the true speed `speed`
    /// (read by the ideal observer only) and the reference `r` there.
    pub fn decide(&mut self, y: f64, speed: f64, r: [f64; 3]) -> Decision {
        if self.k == 0 {
            self.xh = Vector2::new(y, 0.0);
        }
        let v = match self.observer {
            ObserverKind::Ideal => speed,
            ObserverKind::Difference => {
                if self.k == 0 {
                    0.0
                } else {
                    (y - self.y_prev) / self.period
                }
            }
            ObserverKind::Discrete | ObserverKind::Continuous => self.xh[1],
        };
        let (s, uc) = self.law.control(y, v, r);
        let u = if self.delay {
            std::mem::replace(&mut self.pending, uc)
        } else {
            uc
        };
        Decision {
            estimate: v,
            relay: s,
            u,
        }
    }

    /// Whether the observer follows the plant within the period ([`Controller::observe`]).
    pub fn is_continuous(&self) -> bool {
        self.observer == ObserverKind::Continuous
    }

    /// The continuous observer over one constant-mode `piece` of the plant under the applied
    /// `u` (nothing for the other observers).
    pub fn observe(&mut self, plant: &Plant, piece: &Piece, u: f64) {
        if self.is_continuous() {
            self.xh = observer::continuous_step(plant, self.gain, piece, u, self.xh);
        }
    }

    /// Closes the period of the last decision: the discrete observer's update with the applied
    /// `u` and the measured `y`.
    pub fn end_period(&mut self, y: f64, u: f64) {
        if let Some(d) = &self.disc {
            self.xh = d.step(self.xh, u, y);
        }
        self.y_prev = y;
        self.k += 1;
    }
}

/// The controller's decisions on a log of measured positions ([`replay`]).
#[derive(Debug, Clone, PartialEq)]
pub struct Replay {
    /// Speed estimates `v_k`.
    pub estimate: Vec<f64>,
    /// Relay signs `s_k`.
    pub relay: Vec<i8>,
    /// Controls applied on `[t_k, t_{k+1})`.
    pub u: Vec<f64>,
}

/// The controller of `law` run on the measured positions `y` (one per sample `t_k = k h`):
/// what a bench with this controller commanded, given what it measured. Only the observers
/// that need nothing but the measurements can replay: `Discrete` and `Difference`. The gain
/// is not required to be stable (a fit's candidate `b` may cross the border).
///
/// # Errors
/// `y` empty or not finite, `period` not finite and > 0, another observer, a non-finite gain,
/// a table reference without one row per sample.
pub fn replay(
    y: &[f64],
    law: &Law,
    observer: ObserverKind,
    gain: [f64; 2],
    period: f64,
    delay: bool,
    reference: &impl SampledReference,
) -> Result<Replay, CoreError> {
    if y.is_empty() {
        return Err(CoreError::input("y", "needs at least one measurement"));
    }
    if let Some(k) = y.iter().position(|v| !v.is_finite()) {
        return Err(CoreError::input(
            "y",
            format!("must be finite, got {} at {k}", y[k]),
        ));
    }
    let period = finite_input("period", period)?;
    if period <= 0.0 {
        return Err(CoreError::input(
            "period",
            format!("the sample period must be > 0, got {period}"),
        ));
    }
    if !matches!(observer, ObserverKind::Discrete | ObserverKind::Difference) {
        return Err(CoreError::input(
            "observer",
            format!(
                "a replay on measured positions runs 'discrete' or 'difference' (the others \
                 need the true angle or speed, which a log does not have), got {:?}",
                observer.name()
            ),
        ));
    }
    finite_param("gain", gain[0])?;
    finite_param("gain", gain[1])?;
    reference.check(y.len())?;
    let mut controller = Controller::new(*law, observer, gain, period, delay);
    let mut out = Replay {
        estimate: Vec::with_capacity(y.len()),
        relay: Vec::with_capacity(y.len()),
        u: Vec::with_capacity(y.len()),
    };
    for (k, &yk) in y.iter().enumerate() {
        let d = controller.decide(yk, f64::NAN, reference.at(k, k as f64 * period));
        controller.end_period(yk, d.u);
        out.estimate.push(d.estimate);
        out.relay.push(d.relay);
        out.u.push(d.u);
    }
    Ok(out)
}

/// The energy-balance prediction of the ultimate bounds of the sampled relay (module docs).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SampledLaw {
    /// `|x1 - xd| ~ 3 alpha h / (4 b)`.
    pub position: f64,
    /// `|x2| ~ v = alpha sqrt(3 h / (2 b))`.
    pub velocity: f64,
    /// `alpha / (2 v)` relay sign changes per second.
    pub switching_frequency: f64,
}

impl SampledLaw {
    /// The prediction for viscosity `b` (1/s), authority `alpha` and period `h` (s).
    ///
    /// # Errors
    /// `b`, `alpha` or `period` not finite and > 0 (named).
    pub fn new(b: f64, alpha: f64, period: f64) -> Result<Self, CoreError> {
        let (b, alpha) = (positive("b", b)?, positive("alpha", alpha)?);
        let h = finite_input("period", period)?;
        if h <= 0.0 {
            return Err(CoreError::input(
                "period",
                format!("the sample period must be > 0, got {h}"),
            ));
        }
        let v = alpha * (1.5 * h / b).sqrt();
        Ok(Self {
            position: 0.75 * alpha * h / b,
            velocity: v,
            switching_frequency: alpha / (2.0 * v),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_law_switches_on_the_sliding_variable_and_saturates() {
        let law = Law::new(2.0, 5.0, 1.0, Some(4.0)).unwrap();
        // e1 > 0, v = 0: sigma = beta > 0, s = 1, u = -alpha clipped to -4.
        assert_eq!(law.control(0.1, 0.0, [0.0; 3]), (1, -4.0));
        // sigma = beta sgn(e1) + v - xd' = -1 + 1 = 0: relay off, u = b xd' + xd''.
        assert_eq!(law.control(-0.1, 1.5, [0.0, 0.5, 0.25]), (0, 1.25));
        assert_eq!(law.held(-1, [0.0; 3]), 4.0);
        assert!(Law::new(2.0, 0.0, 1.0, None).is_err());
        let e = Law::new(2.0, 5.0, 1.0, Some(-1.0)).unwrap_err().to_string();
        assert_eq!(e, "invalid input u_max: must be > 0, got -1");
    }

    #[test]
    fn the_delay_applies_each_control_one_sample_later() {
        let law = Law::new(1.0, 3.0, 1.0, None).unwrap();
        let y = [0.5, 0.4, -0.2, -0.3];
        let now = replay(
            &y,
            &law,
            ObserverKind::Difference,
            [1.0, 1.0],
            0.1,
            false,
            &0.0,
        )
        .unwrap();
        let late = replay(
            &y,
            &law,
            ObserverKind::Difference,
            [1.0, 1.0],
            0.1,
            true,
            &0.0,
        )
        .unwrap();
        assert_eq!(now.relay, late.relay);
        assert_eq!(late.u[0], 0.0);
        assert_eq!(&late.u[1..], &now.u[..3]);
        // The difference observer: 0 first, then (y_k - y_{k-1}) / h.
        assert_eq!(now.estimate[0], 0.0);
        assert!((now.estimate[2] - (-6.0)).abs() < 1e-12);
    }

    #[test]
    fn a_replay_refuses_what_a_log_cannot_feed() {
        let law = Law::new(1.0, 3.0, 1.0, None).unwrap();
        let e = |y: &[f64], obs, h| {
            replay(y, &law, obs, [1.0, 1.0], h, false, &0.0)
                .unwrap_err()
                .to_string()
        };
        assert!(e(&[0.0], ObserverKind::Ideal, 0.1).starts_with(
            "invalid input observer: a replay on measured positions runs 'discrete' or \
             'difference'"
        ));
        assert!(e(&[], ObserverKind::Discrete, 0.1).contains("invalid input y"));
        assert!(e(&[f64::NAN], ObserverKind::Discrete, 0.1).contains("y: must be finite"));
        assert!(e(&[0.0], ObserverKind::Discrete, 0.0).contains("invalid input period"));
    }

    #[test]
    fn the_sampled_law_is_the_energy_balance() {
        let l = SampledLaw::new(2.0, 4.0, 0.01).unwrap();
        assert_eq!(l.position, 0.75 * 4.0 * 0.01 / 2.0);
        assert!((l.velocity * l.velocity - 3.0 * 16.0 * 0.01 / 4.0).abs() < 1e-15);
        assert_eq!(l.switching_frequency, 4.0 / (2.0 * l.velocity));
        assert!(SampledLaw::new(2.0, 4.0, 0.0).is_err());
        assert!(SampledLaw::new(-2.0, 4.0, 0.1).is_err());
    }
}

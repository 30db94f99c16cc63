//! The configuration of one sampled run ([`Config`]): the axis the controller and the plant
//! share, the sample period `h`, the speed estimate and its gain `K`, the sensor (encoder
//! counts, noise and its seed), the one-sample delay, the saturation `u_max` and the plant's
//! defects (Coulomb friction `Fc`, backlash), and the bound on the number of samples.
//!
//! A configuration is a plain value; [`Config::prepare`] checks it before a run (as
//! [`crate::digital::simulate`] and [`crate::digital::DigitalRun::validate`] do) and builds
//! what the loop needs from it: the plant `x2' = -b x2 + u + d - Fc sgn(x2)`
//! ([`Plant`]), the sensor `y_k = q round(x1(t_k)/q) + n_k` ([`Sensor`]), and the controller
//! with its observer ([`Controller`], whose gain must make `A - K C` stable, and for the
//! discrete observer `exp((A - K C) h)` too).

use crate::axis::Axis;
use crate::digital::backlash::Backlash;
use crate::digital::law::{Controller, Law};
use crate::digital::observer::{self, ObserverKind};
use crate::digital::plant::Plant;
use crate::digital::sensor::Sensor;
use crate::ecp;
use crate::error::{CoreError, finite_input};

/// Default bound on the number of samples of one run: a stored run holds
/// [`crate::digital::sizing::BYTES_PER_SAMPLE`] bytes per sample, so 2 000 000 samples are
/// about 230 MB.
pub const DEFAULT_MAX_SAMPLES: u64 = 2_000_000;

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

    /// Checks the configuration and builds the plant, the sensor and the controller of a run.
    ///
    /// # Errors
    /// A bad `coulomb`, `backlash` or `load_fraction`, Coulomb friction combined with
    /// backlash, a bad `counts_per_rev` or `noise_std`, `u_max` not finite and > 0, or an
    /// observer gain that makes the observer unstable (its poles named; for the discrete
    /// observer, those of the discretized one too).
    pub fn prepare(&self) -> Result<(Plant, Sensor, Controller), CoreError> {
        let axis = self.axis;
        let plant = Plant::new(axis.b(), axis.d(), self.coulomb)?;
        if let Some(bl) = self.backlash {
            Backlash::new(bl.delta, bl.load_fraction, bl.measured)?;
            if self.coulomb > 0.0 {
                return Err(CoreError::param(
                    "coulomb",
                    "Coulomb friction and backlash cannot be combined (not modelled): set one to 0",
                ));
            }
        }
        let sensor = Sensor::new(self.counts_per_rev, self.noise_std, self.seed)?;
        if let Some(m) = self.u_max {
            let m = finite_input("u_max", m)?;
            if m <= 0.0 {
                return Err(CoreError::input("u_max", format!("must be > 0, got {m}")));
            }
        }
        if matches!(
            self.observer,
            ObserverKind::Discrete | ObserverKind::Continuous
        ) {
            let period = (self.observer == ObserverKind::Discrete).then_some(self.period);
            observer::check_gain(axis.b(), self.gain, period)?;
        }
        let law = Law::of_axis(&axis, self.u_max);
        let controller = Controller::new(law, self.observer, self.gain, self.period, self.delay);
        Ok((plant, sensor, controller))
    }
}

//! External disturbances `d(t)`: a generalized force (N or N m per coordinate) added to the
//! *true* plant, `M q'' + C q' + g + f = tau + d(t)`. On a decoupled axis with effective mass
//! `m_i` it is the axis disturbance `d_i(t)/m_i` of SPEC §1 (an acceleration).

use crate::error::{CoreError, finite_param};
use nalgebra::DVector;

/// A time-dependent generalized force on every coordinate.
pub trait Disturbance: Send + Sync {
    /// `d(t)`, (n,).
    ///
    /// # Errors
    /// Implementation-specific (a user callable that fails or returns the wrong shape).
    fn force(&self, t: f64) -> Result<DVector<f64>, CoreError>;

    /// Times where `d` jumps: the integrator ends a step exactly there, so that no step
    /// straddles a discontinuity. Sorted or not; values outside the horizon are ignored.
    fn breakpoints(&self) -> Vec<f64> {
        Vec::new()
    }

    /// Number of coordinates, when known without evaluating `d` (`None` for a user callable:
    /// the length is then checked at every evaluation). [`super::ClosedLoop::new`] checks it
    /// against the plant.
    fn dof(&self) -> Option<usize> {
        None
    }

    /// [`Disturbance::force`] written into `out` (the closed loop's storage). The default
    /// moves the result of [`Disturbance::force`] into `out` (whatever its length: the caller
    /// checks it); [`PerAxis`] writes in place without allocating.
    ///
    /// # Errors
    /// As [`Disturbance::force`].
    fn force_into(&self, t: f64, out: &mut DVector<f64>) -> Result<(), CoreError> {
        *out = self.force(t)?;
        Ok(())
    }
}

/// One coordinate's profile.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Profile {
    /// `d(t) = value`.
    Constant(f64),
    /// `d(t) = before` for `t < time`, `after` from `time` on.
    Step {
        /// Jump time, s.
        time: f64,
        /// Value before the jump.
        before: f64,
        /// Value from the jump on.
        after: f64,
    },
    /// `d(t) = offset + amplitude sin(omega t + phase)`.
    Sinusoid {
        /// Amplitude.
        amplitude: f64,
        /// Angular frequency, rad/s.
        omega: f64,
        /// Phase, rad.
        phase: f64,
        /// Constant offset.
        offset: f64,
    },
}

impl Profile {
    /// The value at `t`.
    pub fn value(&self, t: f64) -> f64 {
        match *self {
            Profile::Constant(v) => v,
            Profile::Step {
                time,
                before,
                after,
            } => {
                if t < time {
                    before
                } else {
                    after
                }
            }
            Profile::Sinusoid {
                amplitude,
                omega,
                phase,
                offset,
            } => offset + amplitude * (omega * t + phase).sin(),
        }
    }

    fn check(&self) -> Result<(), CoreError> {
        match *self {
            Profile::Constant(v) => finite_param("disturbance", v).map(|_| ()),
            Profile::Step {
                time,
                before,
                after,
            } => {
                for v in [time, before, after] {
                    finite_param("disturbance", v)?;
                }
                Ok(())
            }
            Profile::Sinusoid {
                amplitude,
                omega,
                phase,
                offset,
            } => {
                for v in [amplitude, omega, phase, offset] {
                    finite_param("disturbance", v)?;
                }
                Ok(())
            }
        }
    }
}

/// One [`Profile`] per coordinate.
#[derive(Debug, Clone, PartialEq)]
pub struct PerAxis(Vec<Profile>);

impl PerAxis {
    /// Validated profiles (all parameters finite).
    ///
    /// # Errors
    /// [`CoreError::InvalidParameter`] named `disturbance` for a non-finite value.
    pub fn new(profiles: Vec<Profile>) -> Result<Self, CoreError> {
        for p in &profiles {
            p.check()?;
        }
        Ok(Self(profiles))
    }

    /// Number of coordinates.
    pub fn len(&self) -> usize {
        self.0.len()
    }

    /// `true` without coordinates.
    pub fn is_empty(&self) -> bool {
        self.0.is_empty()
    }
}

impl Disturbance for PerAxis {
    fn force(&self, t: f64) -> Result<DVector<f64>, CoreError> {
        Ok(DVector::from_iterator(
            self.0.len(),
            self.0.iter().map(|p| p.value(t)),
        ))
    }

    fn breakpoints(&self) -> Vec<f64> {
        self.0
            .iter()
            .filter_map(|p| match p {
                Profile::Step { time, .. } => Some(*time),
                _ => None,
            })
            .collect()
    }

    fn dof(&self) -> Option<usize> {
        Some(self.0.len())
    }

    fn force_into(&self, t: f64, out: &mut DVector<f64>) -> Result<(), CoreError> {
        if out.len() != self.0.len() {
            *out = DVector::zeros(self.0.len());
        }
        for (o, p) in out.iter_mut().zip(&self.0) {
            *o = p.value(t);
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn profiles_evaluate_and_report_jumps() {
        let d = PerAxis::new(vec![
            Profile::Constant(2.0),
            Profile::Step {
                time: 1.0,
                before: 0.0,
                after: -3.0,
            },
            Profile::Sinusoid {
                amplitude: 2.0,
                omega: 3.0,
                phase: 0.5,
                offset: 1.0,
            },
        ])
        .unwrap();
        let v = d.force(1.0).unwrap();
        assert_eq!(v[0], 2.0);
        assert_eq!(v[1], -3.0);
        assert_eq!(d.force(0.999).unwrap()[1], 0.0);
        assert!((v[2] - (1.0 + 2.0 * 3.5_f64.sin())).abs() < 1e-15);
        assert_eq!(d.breakpoints(), vec![1.0]);
        assert_eq!(d.dof(), Some(3));
        assert!(PerAxis::new(vec![Profile::Constant(f64::NAN)]).is_err());
    }
}

//! Tracking a reference (the paper's Corollary 7, SPEC §1).
//!
//! With `e = x - (xd, xd')` and `u = u_e + b xd' + xd''`, the error obeys exactly the axis
//! dynamics `e1' = e2`, `e2' = -b e2 + u_e + d`, with `u_e = -alpha sign(beta sgn(e1) + e2)`.
//! So a tracking run is a regulator run of the error: simulate `e`, add the reference back.

use crate::axis::Axis;
use crate::error::CoreError;
use nalgebra::Vector2;

/// A reference `xd(t)` with its first two derivatives (position, velocity, acceleration).
pub trait Reference {
    /// `xd(t)`.
    fn position(&self, t: f64) -> f64;
    /// `xd'(t)`.
    fn velocity(&self, t: f64) -> f64;
    /// `xd''(t)`.
    fn acceleration(&self, t: f64) -> f64;

    /// `(xd(t), xd'(t), xd''(t))` in one call (by default [`Reference::position`],
    /// [`Reference::velocity`], [`Reference::acceleration`] in this order; an implementation
    /// returns the same values).
    fn state(&self, t: f64) -> [f64; 3] {
        [self.position(t), self.velocity(t), self.acceleration(t)]
    }

    /// `true` when `xd` is a constant (the same [`Reference::state`] at every `t`), so that
    /// it is evaluated and checked once per run. Default `false`.
    fn constant(&self) -> bool {
        false
    }

    /// Error state `e = x - (xd(t), xd'(t))` of an absolute state `x`.
    fn error(&self, t: f64, x: Vector2<f64>) -> Vector2<f64> {
        x - Vector2::new(self.position(t), self.velocity(t))
    }

    /// Absolute state `x = e + (xd(t), xd'(t))` of an error state `e`.
    fn absolute(&self, t: f64, e: Vector2<f64>) -> Vector2<f64> {
        absolute(e, self.position(t), self.velocity(t))
    }

    /// Applied control `u = u_e + b xd'(t) + xd''(t)` for the error-coordinate control `u_e`.
    fn control(&self, axis: &Axis, t: f64, u_e: f64) -> f64 {
        applied_control(axis, u_e, self.velocity(t), self.acceleration(t))
    }
}

/// Absolute state `x = e + (xd, xd')` of the error state `e` (Corollary 7), given the
/// reference's position `xd` and velocity `vd` at the same instant.
#[inline]
pub fn absolute(e: Vector2<f64>, xd: f64, vd: f64) -> Vector2<f64> {
    e + Vector2::new(xd, vd)
}

/// Relative error up to which an error coordinate gives its absolute coordinate back:
/// `|((x - xd) + xd) - x| <= HOLD_TOLERANCE * |x|` (half the digits of a double, `2^-26`).
///
/// Rounding `x - xd` costs at most an ulp of `max(|x|, |xd|)`, so the exact round trip
/// `(x - xd) + xd == x` fails for about one pair in twenty of ordinary values; what this
/// refuses is a start that the error coordinates lose (`x = -1` with `xd = 1e16`: the run
/// would start at, and report, `x = 0`).
pub const HOLD_TOLERANCE: f64 = 1.0 / 67_108_864.0;

/// The error coordinate `x - xd` of the absolute coordinate `x` (a position or a velocity)
/// relative to the reference value `xd`, `name` naming it in an error (e.g. `"x1 - target"`).
///
/// # Errors
/// `x - xd` not finite, or not holding `x`: `(x - xd) + xd` differs from `x` by more than
/// [`HOLD_TOLERANCE`] relative (the reference is too far from `x` for a double to keep `x`).
pub fn error_coordinate(name: &'static str, x: f64, xd: f64) -> Result<f64, CoreError> {
    let e = x - xd;
    if !e.is_finite() {
        return Err(CoreError::input(
            name,
            format!("must be finite, got {x:?} - {xd:?} = {e:?}"),
        ));
    }
    let back = e + xd;
    if (back - x).abs() > HOLD_TOLERANCE * x.abs() {
        return Err(CoreError::input(
            name,
            format!(
                "the error coordinates cannot hold the start {x:?} relative to {xd:?}: \
                 {x:?} - {xd:?} rounds to {e:?}, which gives back {back:?} (a double keeps \
                 about 16 digits of the larger of the two; need (x - target) + target == x \
                 to a relative {HOLD_TOLERANCE:.1e})"
            ),
        ));
    }
    Ok(e)
}

/// Error state `e = x - (xd, xd')` of the absolute state `x` (Corollary 7), given the
/// reference's position `xd` and velocity `vd` at the same instant.
///
/// # Errors
/// As [`error_coordinate`] for either coordinate (e.g. `x1 - xd` overflows, or loses `x1`),
/// naming `x0 - target`.
pub fn error_state(x: Vector2<f64>, xd: f64, vd: f64) -> Result<Vector2<f64>, CoreError> {
    Ok(Vector2::new(
        error_coordinate("x0 - target", x[0], xd)?,
        error_coordinate("x0 - target", x[1], vd)?,
    ))
}

/// Applied control `u = u_e + b xd' + xd''` of Corollary 7, from the error-coordinate control
/// `u_e` and the reference's velocity `vd` and acceleration `ad` at the same instant.
#[inline]
pub fn applied_control(axis: &Axis, u_e: f64, vd: f64, ad: f64) -> f64 {
    u_e + axis.b() * vd + ad
}

/// A constant target `xd` (the regulator of Corollary 6).
impl Reference for f64 {
    fn position(&self, _t: f64) -> f64 {
        *self
    }
    fn velocity(&self, _t: f64) -> f64 {
        0.0
    }
    fn acceleration(&self, _t: f64) -> f64 {
        0.0
    }
    fn state(&self, _t: f64) -> [f64; 3] {
        [*self, 0.0, 0.0]
    }
    fn constant(&self) -> bool {
        true
    }
}

/// `xd(t) = amplitude cos(omega t)` (Example 11 uses amplitude 1, omega 1 rad/s).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Cosine {
    /// Amplitude, position units.
    pub amplitude: f64,
    /// Angular frequency, rad/s.
    pub omega: f64,
}

impl Reference for Cosine {
    fn position(&self, t: f64) -> f64 {
        self.amplitude * (self.omega * t).cos()
    }
    fn velocity(&self, t: f64) -> f64 {
        -self.amplitude * self.omega * (self.omega * t).sin()
    }
    fn acceleration(&self, t: f64) -> f64 {
        -self.amplitude * self.omega * self.omega * (self.omega * t).cos()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cosine_derivatives_are_consistent() {
        let r = Cosine {
            amplitude: 1.5,
            omega: 2.0,
        };
        let h = 1e-6;
        let t = 0.7;
        assert!(((r.position(t + h) - r.position(t - h)) / (2.0 * h) - r.velocity(t)).abs() < 1e-8);
        assert!(
            ((r.velocity(t + h) - r.velocity(t - h)) / (2.0 * h) - r.acceleration(t)).abs() < 1e-8
        );
        let x = Vector2::new(0.3, -0.2);
        assert!((r.absolute(t, r.error(t, x)) - x).norm() < 1e-15);
    }

    #[test]
    fn error_coordinates_refuse_a_start_they_lose() {
        // Ordinary values keep their start to rounding (the exact round trip may miss by an ulp).
        assert_eq!(error_coordinate("x", 0.1, 0.3).unwrap(), 0.1 - 0.3);
        assert_eq!(error_coordinate("x", 0.0, 1e300).unwrap(), -1e300);
        assert!(error_coordinate("x", 1e-6, 1.0).is_ok());
        // From target = 1e16 up, x1 = -1 is lost (the run would start at x1 = 0).
        let e = error_coordinate("x1 - target", -1.0, 1e16).unwrap_err();
        assert_eq!(e.name(), "x1 - target");
        assert!(
            e.rule().contains("cannot hold the start -1.0"),
            "{}",
            e.rule()
        );
        assert!(error_coordinate("x", -1.0, 1e308).is_err());
        assert!(error_coordinate("x", 1e-12, 1.0).is_err());
        assert!(
            error_coordinate("x", -1e308, 1e308)
                .unwrap_err()
                .rule()
                .contains("finite")
        );
        let e = error_state(Vector2::new(0.5, -1.0), 1e17, 0.0).unwrap_err();
        assert_eq!(e.name(), "x0 - target");
    }
}

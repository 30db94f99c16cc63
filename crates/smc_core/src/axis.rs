//! One decoupled axis `x1' = x2`, `x2' = -b x2 + u + d` under `u = -alpha sign(beta sgn(x1) + x2)`
//! (SPEC §1), its validated parameters and the analytic functions of SPEC §4.

use crate::error::{CoreError, finite_param};
use crate::interval::Real;
use nalgebra::Vector2;

/// Parameters of one axis in axis units (per unit inertia).
///
/// * `b` — viscous friction coefficient, 1/s (`b > 0`);
/// * `alpha` — control authority, position/s² (`alpha > b*beta + |d|`);
/// * `beta` — cruise speed magnitude, position/s (`beta > 0`);
/// * `d` — constant matched disturbance, position/s².
///
/// Only constructible through [`Axis::new`], so every `Axis` satisfies Theorem 5
/// (`alpha > b*beta + |d|`, hence both sliding lines exist and attract, SPEC §1).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Axis {
    b: f64,
    alpha: f64,
    beta: f64,
    d: f64,
    /// `(d - alpha)/b`, the terminal velocity under `u = -alpha` (cached: used every event).
    c_plus: f64,
    /// `(d + alpha)/b`, the terminal velocity under `u = +alpha`.
    c_minus: f64,
}

impl Axis {
    /// Validates and builds an axis.
    ///
    /// # Errors
    /// [`CoreError::InvalidParameter`] naming the first parameter that is not finite, `b <= 0`,
    /// `beta <= 0` (beta is a speed magnitude), `alpha <= b*beta + |d|`, or that the closed
    /// forms of SPEC §3 cannot use (SPEC §1, *Representable parameters*): `b`, `alpha` or
    /// `beta` subnormal (below [`f64::MIN_POSITIVE`], with fewer than 53 significant bits), or
    /// terminal velocities `c = (d -+ alpha)/b` that overflow (`(alpha + |d|)/b` above
    /// [`f64::MAX`]: every free segment is written in `c` and `w = b*tau`).
    ///
    /// ```
    /// let axis = smc_core::Axis::new(2.0, 5.0, 1.0, 0.5).unwrap();
    /// assert_eq!(axis.alpha(), 5.0);
    /// assert!(smc_core::Axis::new(2.0, 2.0, 1.0, 0.0).is_err());
    /// ```
    pub fn new(b: f64, alpha: f64, beta: f64, d: f64) -> Result<Self, CoreError> {
        let b = finite_param("b", b)?;
        let alpha = finite_param("alpha", alpha)?;
        let beta = finite_param("beta", beta)?;
        let d = finite_param("d", d)?;
        if b <= 0.0 {
            return Err(CoreError::param(
                "b",
                format!("the viscous friction coefficient must be > 0, got b = {b}"),
            ));
        }
        if beta <= 0.0 {
            return Err(CoreError::param(
                "beta",
                format!(
                    "beta is the cruise speed magnitude and must be > 0, got beta = {beta} \
                     (the paper's Example 8 prints negative betas; the direction of travel comes \
                     from sgn(x1 - xd), so use |beta|)"
                ),
            ));
        }
        normal("b", b)?;
        normal("beta", beta)?;
        if alpha <= b * beta + d.abs() {
            return Err(CoreError::param(
                "alpha",
                format!(
                    "Theorem 5 requires alpha > b*beta + |d| for the sliding lines to exist, got \
                     alpha = {alpha} <= b*beta + |d| = {}",
                    b * beta + d.abs()
                ),
            ));
        }
        normal("alpha", alpha)?;
        let (c_plus, c_minus) = ((d - alpha) / b, (d + alpha) / b);
        if !(c_plus.is_finite() && c_minus.is_finite()) {
            let reach = alpha + d.abs();
            let (name, why) = if reach.is_finite() {
                (
                    "b",
                    format!("b = {b:?} is too small for alpha + |d| = {reach:?}"),
                )
            } else {
                (
                    "alpha",
                    format!("alpha + |d| = {alpha:?} + {:?} overflows", d.abs()),
                )
            };
            return Err(CoreError::param(
                name,
                format!(
                    "the terminal velocities (d -+ alpha)/b of the closed forms must be finite \
                     ((alpha + |d|)/b <= {:?}): {why}",
                    f64::MAX
                ),
            ));
        }
        Ok(Self {
            b,
            alpha,
            beta,
            d,
            c_plus,
            c_minus,
        })
    }

    /// Builds an axis from physical quantities of a rotor or mass: `J x'' = -b^ x' + tau + tau_d`
    /// with `tau = -torque * sign(sigma)` becomes the axis `b = damping/inertia`,
    /// `alpha = torque/inertia`, `beta = cruise_speed`, `d = disturbance/inertia`.
    ///
    /// Units: inertia kg m² (or kg), damping N m s/rad (or N s/m), torque and disturbance N m
    /// (or N), cruise speed rad/s (or m/s).
    ///
    /// # Errors
    /// `inertia` or `damping` not finite and positive, or the resulting axis invalid ([`Axis::new`]).
    pub fn from_physical(
        inertia: f64,
        damping: f64,
        torque: f64,
        cruise_speed: f64,
        disturbance: f64,
    ) -> Result<Self, CoreError> {
        let inertia = finite_param("inertia", inertia)?;
        let damping = finite_param("damping", damping)?;
        let torque = finite_param("torque", torque)?;
        let cruise_speed = finite_param("cruise_speed", cruise_speed)?;
        let disturbance = finite_param("disturbance", disturbance)?;
        if inertia <= 0.0 {
            return Err(CoreError::param(
                "inertia",
                format!("must be > 0, got {inertia}"),
            ));
        }
        if damping <= 0.0 {
            return Err(CoreError::param(
                "damping",
                format!("the viscous friction must be > 0, got {damping}"),
            ));
        }
        if cruise_speed <= 0.0 {
            return Err(CoreError::param(
                "cruise_speed",
                format!("the cruise speed magnitude must be > 0, got {cruise_speed}"),
            ));
        }
        let need = damping * cruise_speed + disturbance.abs();
        if torque <= need {
            return Err(CoreError::param(
                "torque",
                format!(
                    "Theorem 5 requires torque > damping*cruise_speed + |disturbance| = {need} \
                     (same units as torque), got {torque}"
                ),
            ));
        }
        if !(damping / inertia).is_finite() || !(torque / inertia).is_finite() {
            return Err(CoreError::param(
                "inertia",
                format!("{inertia} is too small: damping/inertia or torque/inertia overflows"),
            ));
        }
        Self::new(
            damping / inertia,
            torque / inertia,
            cruise_speed,
            disturbance / inertia,
        )
    }

    /// Basin thresholds `(gamma+(0, -beta), gamma-(0, beta))` of SPEC §4 (for `d = 0`: `(g2, -g2)`).
    pub fn basin_thresholds(&self) -> (f64, f64) {
        (
            self.gamma_plus(Vector2::new(0.0, -self.beta)),
            self.gamma_minus(Vector2::new(0.0, self.beta)),
        )
    }

    /// Closed-form time (s) for the velocity to go from `x2` to `v_star` under the constant
    /// control that drives it there (SPEC §3): `u = -alpha` (`s = +1`) when `x2 > v_star`,
    /// `u = +alpha` otherwise, so `tau = ln((x2 - c)/(v* - c))/b` with `c = (d - alpha s)/b`,
    /// computed as `ln_1p((x2 - v*)/(v* - c))/b`. With `v* = -+beta` from outside `G` this is
    /// the paper's Remark 2 (whose printed formula for `x2 < -beta` has a wrong denominator).
    /// `0` when `x2 == v_star`; NaN or infinite when `v_star` is not between `x2` and `c`
    /// (never reached).
    pub fn time_to_speed(&self, x2: f64, v_star: f64) -> f64 {
        let s = if x2 > v_star { 1.0 } else { -1.0 };
        let seg = crate::segment::Free {
            x0: Vector2::new(0.0, x2),
            c: self.terminal_velocity(s),
            b: self.b,
        };
        seg.time_to_velocity(v_star) / self.b
    }

    /// Viscous friction coefficient `b`, 1/s.
    pub fn b(&self) -> f64 {
        self.b
    }
    /// Control authority `alpha`, position/s².
    pub fn alpha(&self) -> f64 {
        self.alpha
    }
    /// Cruise speed `beta`, position/s.
    pub fn beta(&self) -> f64 {
        self.beta
    }
    /// Constant matched disturbance `d`, position/s².
    pub fn d(&self) -> f64 {
        self.d
    }

    /// Terminal velocity `c = (d - alpha*s)/b` of a free segment with `u = -alpha*s`,
    /// `s = +-1` (SPEC §3).
    #[inline]
    pub fn terminal_velocity(&self, s: f64) -> f64 {
        if s > 0.0 { self.c_plus } else { self.c_minus }
    }

    /// `sigma = beta*sgn(x1) + x2` with `sgn(0) = 0` (SPEC §1, error coordinates).
    pub fn sigma(&self, x: Vector2<f64>) -> f64 {
        let sgn = if x[0] > 0.0 {
            1.0
        } else if x[0] < 0.0 {
            -1.0
        } else {
            0.0
        };
        self.beta * sgn + x[1]
    }

    /// Disturbed Lyapunov function `V_d = x2²/2 + alpha|x1| - d x1` (SPEC §4; `V` for `d = 0`).
    /// Non-increasing along every solution; `V_d >= (alpha - |d|)|x1|`.
    pub fn lyapunov(&self, x: Vector2<f64>) -> f64 {
        0.5 * x[1] * x[1] + self.alpha * x[0].abs() - self.d * x[0]
    }

    /// `gamma+` of SPEC §4 with `A = alpha - d`: constant along free segments with `s = +1`.
    /// `gamma+(x) = b(b x1 + x2 - beta) - A ln((b x2 + A)/(b beta + A))`.
    pub fn gamma_plus(&self, x: Vector2<f64>) -> f64 {
        gamma_plus_of(self.b, self.alpha, self.beta, self.d, x)
    }

    /// `gamma-` of SPEC §4 with `B = alpha + d`: constant along free segments with `s = -1`.
    /// `gamma-(x) = b(b x1 + x2 + beta) + B ln((-b x2 + B)/(b beta + B))`.
    pub fn gamma_minus(&self, x: Vector2<f64>) -> f64 {
        gamma_minus_of(self.b, self.alpha, self.beta, self.d, x)
    }
}

/// Refuses a subnormal positive parameter (below [`f64::MIN_POSITIVE`]): it has fewer than
/// 53 significant bits, and the closed forms divide by it or scale time with it.
fn normal(name: &'static str, value: f64) -> Result<(), CoreError> {
    if value < f64::MIN_POSITIVE {
        return Err(CoreError::param(
            name,
            format!(
                "must be a normal double (>= {:?}, the smallest with full precision), got \
                 {name} = {value:?} (subnormal: the closed forms lose their digits)",
                f64::MIN_POSITIVE
            ),
        ));
    }
    Ok(())
}

/// [`Axis::gamma_plus`] for parameters of any [`Real`] type (plain `f64`, or enclosures in
/// [`crate::interval`]): `b(b x1 + x2 - beta) - A ln((b x2 + A)/(b beta + A))`, `A = alpha - d`.
pub fn gamma_plus_of<T: Real>(b: T, alpha: T, beta: T, d: T, x: Vector2<f64>) -> T {
    let a = alpha - d;
    let (x1, x2) = (T::cst(x[0]), T::cst(x[1]));
    b * (b * x1 + x2 - beta) - a * T::ln_quotient(b * x2 + a, b * beta + a, b * (x2 - beta))
}

/// [`Axis::gamma_minus`] for parameters of any [`Real`] type:
/// `b(b x1 + x2 + beta) + B ln((-b x2 + B)/(b beta + B))`, `B = alpha + d`.
pub fn gamma_minus_of<T: Real>(b: T, alpha: T, beta: T, d: T, x: Vector2<f64>) -> T {
    let bb = alpha + d;
    let (x1, x2) = (T::cst(x[0]), T::cst(x[1]));
    b * (b * x1 + x2 + beta) + bb * T::ln_quotient(-b * x2 + bb, b * beta + bb, -(b * (x2 + beta)))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rejects_each_rule_with_its_name() {
        let msg = |r: Result<Axis, CoreError>| r.unwrap_err().to_string();
        assert!(msg(Axis::new(0.0, 1.0, 0.1, 0.0)).contains("parameter b"));
        assert!(msg(Axis::new(1.0, 1.0, -0.3, 0.0)).contains("cruise speed magnitude"));
        assert!(msg(Axis::new(1.0, 1.0, 0.5, 0.5)).contains("alpha > b*beta + |d|"));
        assert!(msg(Axis::new(1.0, f64::NAN, 0.5, 0.0)).contains("alpha: must be finite"));
        assert!(msg(Axis::new(1.0, 2.0, 0.5, f64::INFINITY)).contains("d: must be finite"));
        assert!(msg(Axis::from_physical(-1.0, 1.0, 1.0, 1.0, 0.0)).contains("inertia"));
        assert!(msg(Axis::from_physical(1.0, 0.0, 1.0, 1.0, 0.0)).contains("damping"));
        assert!(msg(Axis::from_physical(1.0, 1.0, 5.0, -1.0, 0.0)).contains("cruise_speed"));
        assert!(msg(Axis::from_physical(1.0, 1.0, 1.5, 1.0, 0.6)).contains("parameter torque"));
        assert!(msg(Axis::from_physical(1e-310, 1.0, 5.0, 1.0, 0.0)).contains("inertia"));
    }

    #[test]
    fn rejects_parameters_the_closed_forms_cannot_use() {
        let name = |r: Result<Axis, CoreError>| r.unwrap_err().name().to_owned();
        let tiny = f64::MIN_POSITIVE / 2.0;
        assert_eq!(name(Axis::new(1e-320, 4.854, 1.0, 0.0)), "b");
        assert_eq!(name(Axis::new(1.0, 4.854, tiny, 0.0)), "beta");
        assert_eq!(name(Axis::new(1e-10, tiny, 1e-300, 0.0)), "alpha");
        // b normal but (alpha + |d|)/b overflows: c = inf would give NaN states.
        assert_eq!(name(Axis::new(2.2e-308, 4.854, 1.0, 0.0)), "b");
        assert_eq!(name(Axis::new(1.0, 1.5e308, 1.0, -1e308)), "alpha");
        // The edges: the smallest normal values, and the largest (alpha + |d|)/b, are usable.
        let a = Axis::new(f64::MIN_POSITIVE, 1e-300, f64::MIN_POSITIVE, 0.0).unwrap();
        assert!(a.terminal_velocity(1.0).is_finite());
        let a = Axis::new(1.0, f64::MAX, 1.0, 0.0).unwrap();
        assert_eq!(a.terminal_velocity(-1.0), f64::MAX);
        assert!(Axis::new(1e-300, 4.854, 1.0, 0.0).is_ok());
    }

    #[test]
    fn time_to_speed_is_remark_2() {
        let a = Axis::new(2.0, 5.0, 1.0, 0.0).unwrap();
        // From x2 = 3 down to beta under u = -alpha: ln((3 + 2.5)/(1 + 2.5))/2.
        let want = ((3.0 + 2.5) / (1.0_f64 + 2.5)).ln() / 2.0;
        assert!((a.time_to_speed(3.0, 1.0) - want).abs() < 1e-15);
        // From x2 = -3 up to -beta under u = +alpha: ln((alpha - b x2)/(alpha + b beta))/b.
        let want = ((5.0 + 6.0) / (5.0_f64 + 2.0)).ln() / 2.0;
        assert!((a.time_to_speed(-3.0, -1.0) - want).abs() < 1e-15);
        assert_eq!(a.time_to_speed(0.7, 0.7), 0.0);
        // A speed beyond the terminal velocity is never reached.
        assert!(!a.time_to_speed(0.0, 3.0).is_finite());
        // Tiny differences keep their digits (ln_1p): tau ~ (x2 - v*)/(alpha + b v*).
        let x2 = 1.0 + 1e-12;
        let tiny = a.time_to_speed(x2, 1.0);
        assert!((tiny / ((x2 - 1.0) / 7.0) - 1.0).abs() < 1e-12, "{tiny}");
    }

    #[test]
    fn from_physical_is_per_unit_inertia() {
        let a = Axis::from_physical(0.0206, 0.05, 0.1, 1.0, 0.0).unwrap();
        assert_eq!(a.b(), 0.05 / 0.0206);
        assert_eq!(a.alpha(), 0.1 / 0.0206);
        assert_eq!(a.beta(), 1.0);
    }

    #[test]
    fn gammas_vanish_where_spec_says() {
        // The basin thresholds are g2 and -g2 for d = 0 (SPEC §4); the orbits through the
        // corners (0, +-beta) of the other control have gamma = 0.
        let a = Axis::new(2.0, 5.0, 1.0, 0.0).unwrap();
        let g2 = -2.0 * 2.0 * 1.0 - 5.0 * ((5.0 - 2.0) / (5.0 + 2.0_f64)).ln();
        assert!((a.basin_thresholds().0 - g2).abs() < 1e-14);
        assert!((a.basin_thresholds().1 + g2).abs() < 1e-14);
        assert!((a.gamma_plus(Vector2::new(0.0, -1.0)) - g2).abs() < 1e-14);
        assert!((a.gamma_minus(Vector2::new(0.0, 1.0)) + g2).abs() < 1e-14);
        assert_eq!(a.gamma_plus(Vector2::new(0.0, 1.0)), 0.0);
        assert_eq!(a.gamma_minus(Vector2::new(0.0, -1.0)), 0.0);
    }
}

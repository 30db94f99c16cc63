//! Backlash: a two-inertia axis, motor and load coupled through a dead zone.
//!
//! In axis units the total inertia is 1: the motor has `1 - r`, the load `r`
//! (`r = load_fraction` in `(0, 1)`), both with the viscous coefficient `b` per unit inertia,
//! `u` and `d` act on the motor. With the gap `g = theta_m - theta_l` in `[-delta, delta]`:
//!
//! ```text
//! free (|g| < delta):   omega_m' = -b omega_m + (u + d)/(1 - r),   omega_l' = -b omega_l
//! contact (g = ±delta): omega' = -b omega + u + d  (one rigid body: exactly the plain axis)
//! ```
//!
//! The contact is rigid and perfectly inelastic: when the gap closes, the two velocities
//! become the momentum average `(1 - r) omega_m + r omega_l` (the limit of a stiff, critically
//! damped contact; it keeps every mode a closed form, with no stiff contact oscillation to
//! resolve). In contact the force on the load is `F = r (u + d)` (from the load's equation
//! `r omega' = -r b omega + F`), constant over a held period: contact at `+delta` (motor pushing forward) persists
//! while `u + d >= 0` and separates at once otherwise (mirror at `-delta`).
//!
//! Free relative motion `g' = omega_m - omega_l`, `(omega_m - omega_l)' = -b (omega_m -
//! omega_l) + (u + d)/(1 - r)` is again a [`Free`] segment, so `g` has at most one extremum
//! (a closed-form instant); the impact instant is found by bisection on the monotone piece
//! that brackets `±delta`, to machine precision. A held period has at most four pieces
//! (contact, separation, free flight, impact, contact).
//!
//! `delta = 0` is the rigid axis. Coulomb friction is not combined with backlash.

use crate::digital::plant::Piece;
use crate::error::{CoreError, finite_param};
use crate::segment::Free;
use nalgebra::Vector2;

/// Which body the encoder measures.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Measured {
    /// The motor (collocated).
    Motor,
    /// The load.
    Load,
}

impl Measured {
    /// Both bodies.
    pub const ALL: [Measured; 2] = [Measured::Motor, Measured::Load];

    /// Stable name (`"motor"`, `"load"`).
    pub const fn name(self) -> &'static str {
        match self {
            Measured::Motor => "motor",
            Measured::Load => "load",
        }
    }

    /// The body of a name.
    ///
    /// # Errors
    /// An unknown name (named `measure`, the accepted names listed).
    pub fn from_name(name: &str) -> Result<Self, CoreError> {
        Self::ALL
            .iter()
            .copied()
            .find(|m| m.name() == name)
            .ok_or_else(|| {
                CoreError::input(
                    "measure",
                    format!("must be 'motor' or 'load', got {name:?}"),
                )
            })
    }
}

/// Backlash parameters.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Backlash {
    /// Half-width of the dead zone, position units (>= 0).
    pub delta: f64,
    /// Load inertia over total inertia, in `(0, 1)`.
    pub load_fraction: f64,
    /// The body whose angle is measured (and regulated).
    pub measured: Measured,
}

impl Backlash {
    /// Validated backlash.
    ///
    /// # Errors
    /// `delta` negative or not finite, `load_fraction` outside `(0, 1)`.
    pub fn new(delta: f64, load_fraction: f64, measured: Measured) -> Result<Self, CoreError> {
        let delta = finite_param("backlash", delta)?;
        let r = finite_param("load_fraction", load_fraction)?;
        if delta < 0.0 {
            return Err(CoreError::param(
                "backlash",
                format!("the dead-zone half-width must be >= 0, got {delta}"),
            ));
        }
        if !(r > 0.0 && r < 1.0) {
            return Err(CoreError::param(
                "load_fraction",
                format!("the load's share of the inertia must lie in (0, 1), got {r}"),
            ));
        }
        Ok(Self {
            delta,
            load_fraction: r,
            measured,
        })
    }
}

/// State of the two-inertia axis.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TwoInertia {
    /// Motor `(theta_m, omega_m)`.
    pub motor: Vector2<f64>,
    /// Load `(theta_l, omega_l)`.
    pub load: Vector2<f64>,
    /// `+1`/`-1`: in contact at `g = +delta`/`-delta`; `0`: free.
    pub contact: i8,
}

impl TwoInertia {
    /// Both bodies at `x`, gap centred (free), or in contact when `delta = 0`.
    pub fn at_rest_gap(x: Vector2<f64>) -> Self {
        Self {
            motor: x,
            load: x,
            contact: 0,
        }
    }

    /// The measured body's state.
    pub fn measured(&self, which: Measured) -> Vector2<f64> {
        match which {
            Measured::Motor => self.motor,
            Measured::Load => self.load,
        }
    }
}

/// Bisection of a monotone `g` on `[lo, hi]` for `g = level` (bracketed), to machine precision.
fn bisect(g: impl Fn(f64) -> f64, mut lo: f64, mut hi: f64, level: f64) -> f64 {
    let up = g(hi) > g(lo);
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if mid <= lo || mid >= hi {
            break;
        }
        if (g(mid) < level) == up {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    hi
}

/// Advances the two-inertia axis by `tau` with `u` held; `visit` receives the measured
/// body's constant-mode pieces (its velocity may jump between pieces, at impacts).
pub fn advance(
    b: f64,
    d: f64,
    bl: &Backlash,
    state: TwoInertia,
    u: f64,
    tau: f64,
    mut visit: impl FnMut(&Piece),
) -> TwoInertia {
    let f = u + d;
    let r = bl.load_fraction;
    let delta = bl.delta;
    let mut s = state;
    let mut left = tau;
    let free = |x0: Vector2<f64>, c: f64| Free { x0, c, b };
    for _ in 0..8 {
        if left <= 0.0 {
            break;
        }
        if delta == 0.0 {
            // Rigid axis: the bodies move together.
            let seg = free(s.motor, f / b);
            visit(&Piece {
                x0: s.motor,
                terminal: Some(f / b),
                tau: left,
            });
            s.motor = seg.state(b * left);
            s.load = s.motor;
            break;
        }
        if s.contact != 0 && f * f64::from(s.contact) >= 0.0 {
            let seg = free(s.motor, f / b);
            visit(&Piece {
                x0: s.measured(bl.measured),
                terminal: Some(f / b),
                tau: left,
            });
            s.motor = seg.state(b * left);
            s.load = Vector2::new(s.motor[0] - delta * f64::from(s.contact), s.motor[1]);
            break;
        }
        s.contact = 0;
        // Free flight: relative motion is a Free segment with terminal speed c_m.
        let c_m = f / ((1.0 - r) * b);
        let rel = free(
            Vector2::new(s.motor[0] - s.load[0], s.motor[1] - s.load[1]),
            c_m,
        );
        let g = |t: f64| rel.x1(b * t);
        // Monotone pieces [0, t_ext] and [t_ext, left].
        let t_ext = if rel.x0[1] * c_m < 0.0 {
            (rel.time_to_velocity(0.0) / b).min(left)
        } else {
            left
        };
        let mut hit: Option<(f64, i8)> = None;
        for (a, e) in [(0.0, t_ext), (t_ext, left)] {
            if e <= a {
                continue;
            }
            let (ga, ge) = (g(a), g(e));
            if ge > ga && ga < delta && ge >= delta {
                hit = Some((bisect(g, a, e, delta), 1));
            } else if ge < ga && ga > -delta && ge <= -delta {
                hit = Some((bisect(g, a, e, -delta), -1));
            }
            if hit.is_some() {
                break;
            }
        }
        let t = hit.map_or(left, |(t, _)| t);
        let motor_c = f / ((1.0 - r) * b);
        let (m_seg, l_seg) = (free(s.motor, motor_c), free(s.load, 0.0));
        visit(&Piece {
            x0: s.measured(bl.measured),
            terminal: Some(match bl.measured {
                Measured::Motor => motor_c,
                Measured::Load => 0.0,
            }),
            tau: t,
        });
        s.motor = m_seg.state(b * t);
        s.load = l_seg.state(b * t);
        left -= t;
        if let Some((_, side)) = hit {
            // Inelastic impact at g = side*delta exactly.
            let omega = (1.0 - r) * s.motor[1] + r * s.load[1];
            s.load = Vector2::new(s.motor[0] - delta * f64::from(side), omega);
            s.motor[1] = omega;
            s.contact = side;
        } else {
            break;
        }
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn free_flight_closes_the_gap_at_the_bisected_instant() {
        // From rest, centred gap, u > 0: g(t) = c_m (t - (1 - e^{-bt})/b) reaches delta.
        let (b, delta, r) = (2.0, 0.01, 0.4);
        let bl = Backlash::new(delta, r, Measured::Load).unwrap();
        let mut pieces = Vec::new();
        let s = advance(
            b,
            0.0,
            &bl,
            TwoInertia::at_rest_gap(Vector2::zeros()),
            3.0,
            0.5,
            |p| pieces.push(*p),
        );
        let c_m = 3.0 / ((1.0 - r) * b);
        let t = pieces[0].tau;
        let g = c_m * (t - (1.0 - (-b * t).exp()) / b);
        assert!((g - delta).abs() < 1e-15, "{g}");
        assert_eq!(s.contact, 1);
        assert!((s.motor[0] - s.load[0] - delta).abs() < 1e-15);
        assert_eq!(s.motor[1], s.load[1]);
        // Momentum is conserved by the impact: the total momentum after t is that of a rigid
        // axis pushed by u from rest, (u/b)(1 - e^{-b tau}) at the end.
        let want = 3.0 / b * (1.0 - (-b * 0.5_f64).exp());
        assert!(
            (s.motor[1] - want).abs() < 1e-14,
            "{} vs {want}",
            s.motor[1]
        );
        assert!(Backlash::new(-1.0, 0.5, Measured::Motor).is_err());
        assert!(Backlash::new(0.1, 1.0, Measured::Motor).is_err());
    }

    #[test]
    fn names_round_trip_and_an_unknown_one_is_named() {
        for m in Measured::ALL {
            assert_eq!(Measured::from_name(m.name()).unwrap(), m);
        }
        let e = Measured::from_name("gearbox").unwrap_err().to_string();
        assert_eq!(
            e,
            "invalid input measure: must be 'motor' or 'load', got \"gearbox\""
        );
    }
}

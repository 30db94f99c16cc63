//! The sampled plant: one axis with viscous and optional Coulomb friction under a held input.
//!
//! ```text
//! x1' = x2
//! x2' = -b x2 + u + d - Fc sgn(x2)              (x2 != 0)
//! x2  = 0 and x1' = 0 while |u + d| <= Fc       (sticking, Karnopp/Filippov)
//! ```
//!
//! With `u` held over a sample period, every contact mode is linear with constant input, so
//! the motion is a chain of closed-form pieces ([`crate::segment::Free`], terminal velocity
//! `c = (u + d - Fc s)/b` with `s = sgn(x2)`). The only mode change is the velocity reaching
//! zero, whose time is itself closed form, `tau0 = ln(1 + x2k/(-c))/b` (SPEC §3 with `v* = 0`):
//! no stepping and no root search. At `x2 = 0` the axis sticks if `|u + d| <= Fc`, otherwise
//! it leaves in the direction `sgn(u + d)` and, since then `c` has that same sign, never comes
//! back to zero within the period. So one held period has at most three pieces.

use crate::error::{CoreError, finite_param};
use crate::segment::Free;
use nalgebra::Vector2;

/// One constant-mode piece of a held period.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Piece {
    /// State at the start of the piece.
    pub x0: Vector2<f64>,
    /// `Some(c)`: moving with terminal velocity `c` (`x2' = -b (x2 - c)`); `None`: stuck.
    pub terminal: Option<f64>,
    /// Duration, s.
    pub tau: f64,
}

/// Axis parameters of the plant (axis units): viscous `b` (1/s), disturbance `d`, Coulomb
/// level `Fc >= 0` (same units as `u`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Plant {
    b: f64,
    d: f64,
    coulomb: f64,
}

impl Plant {
    /// Validated plant.
    ///
    /// # Errors
    /// `b` not finite and positive, `d` not finite, `coulomb` not finite or negative.
    pub fn new(b: f64, d: f64, coulomb: f64) -> Result<Self, CoreError> {
        let b = finite_param("b", b)?;
        let d = finite_param("d", d)?;
        let coulomb = finite_param("coulomb", coulomb)?;
        if b <= 0.0 {
            return Err(CoreError::param("b", format!("must be > 0, got {b}")));
        }
        if coulomb < 0.0 {
            return Err(CoreError::param(
                "coulomb",
                format!("the Coulomb friction level must be >= 0, got {coulomb}"),
            ));
        }
        Ok(Self { b, d, coulomb })
    }

    /// Viscous coefficient `b`.
    pub fn b(&self) -> f64 {
        self.b
    }

    /// State of a piece after `tau` s (`0 <= tau <= piece.tau`).
    #[inline]
    pub fn piece_state(&self, piece: &Piece, tau: f64) -> Vector2<f64> {
        match piece.terminal {
            None => piece.x0,
            Some(c) => Free {
                x0: piece.x0,
                c,
                b: self.b,
            }
            .state(self.b * tau),
        }
    }

    /// Advances `x` by `tau >= 0` with `u` held, calling `visit` on each constant-mode piece
    /// in order, and returns the final state (exact: closed forms only).
    pub fn advance(
        &self,
        x: Vector2<f64>,
        u: f64,
        tau: f64,
        mut visit: impl FnMut(&Piece),
    ) -> Vector2<f64> {
        let f = u + self.d;
        let mut x = x;
        let mut left = tau;
        // At most three pieces (moving, stopping, then stuck or reversed): the guard is loose.
        for _ in 0..4 {
            if left <= 0.0 {
                break;
            }
            let piece = if self.coulomb == 0.0 {
                Piece {
                    x0: x,
                    terminal: Some(f / self.b),
                    tau: left,
                }
            } else if x[1] == 0.0 {
                if f.abs() <= self.coulomb {
                    Piece {
                        x0: x,
                        terminal: None,
                        tau: left,
                    }
                } else {
                    let s = f.signum();
                    Piece {
                        x0: x,
                        terminal: Some((f - self.coulomb * s) / self.b),
                        tau: left,
                    }
                }
            } else {
                let s = x[1].signum();
                let c = (f - self.coulomb * s) / self.b;
                let stop = if c * s < 0.0 || c == 0.0 {
                    // The velocity decays toward c on the other side of 0 (or to 0 itself):
                    // it reaches 0 at tau0 = ln(1 + x2k/(-c))/b (infinite when c == 0).
                    Free {
                        x0: x,
                        c,
                        b: self.b,
                    }
                    .time_to_velocity(0.0)
                        / self.b
                } else {
                    f64::INFINITY
                };
                if stop < left {
                    let piece = Piece {
                        x0: x,
                        terminal: Some(c),
                        tau: stop,
                    };
                    visit(&piece);
                    x = Vector2::new(self.piece_state(&piece, stop)[0], 0.0);
                    left -= stop;
                    continue;
                }
                Piece {
                    x0: x,
                    terminal: Some(c),
                    tau: left,
                }
            };
            visit(&piece);
            x = self.piece_state(&piece, piece.tau);
            left = 0.0;
        }
        x
    }

    /// Exact range `(min, max)` of `x1` over a piece (endpoints, or where `x2` crosses 0).
    pub fn piece_x1_range(&self, piece: &Piece) -> (f64, f64) {
        let a = piece.x0[0];
        let b = self.piece_state(piece, piece.tau)[0];
        let (mut lo, mut hi) = (a.min(b), a.max(b));
        if let Some(c) = piece.terminal {
            let seg = Free {
                x0: piece.x0,
                c,
                b: self.b,
            };
            if piece.x0[1] * c < 0.0 {
                let w = seg.time_to_velocity(0.0);
                if w < self.b * piece.tau {
                    let m = seg.x1(w);
                    lo = lo.min(m);
                    hi = hi.max(m);
                }
            }
        }
        (lo, hi)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn held_input_equals_the_closed_form() {
        let (b, d) = (2.5, 0.3);
        let p = Plant::new(b, d, 0.0).unwrap();
        let (x0, u, tau) = (Vector2::new(0.4, -1.1), 1.7, 0.37);
        let x = p.advance(x0, u, tau, |_| {});
        let c = (u + d) / b;
        let e = (-b * tau).exp();
        let x2 = c + (x0[1] - c) * e;
        let x1 = x0[0] + c * tau + (x0[1] - c) * (1.0 - e) / b;
        assert!((x[0] - x1).abs() < 1e-15 && (x[1] - x2).abs() < 1e-15);
    }

    #[test]
    fn coulomb_stop_time_is_analytic_and_then_sticks() {
        // u = d = 0: x2' = -b x2 - Fc stops at t* = ln(1 + b v0/Fc)/b and sticks.
        let (b, fc, v0) = (1.5, 0.8, 2.0);
        let p = Plant::new(b, 0.0, fc).unwrap();
        let mut pieces = Vec::new();
        let x = p.advance(Vector2::new(0.0, v0), 0.0, 5.0, |pc| pieces.push(*pc));
        let t_stop = (1.0 + b * v0 / fc).ln() / b;
        assert_eq!(pieces.len(), 2);
        assert!((pieces[0].tau - t_stop).abs() < 1e-15);
        assert_eq!(pieces[1].terminal, None);
        let x1_stop = (v0 - fc / b * b * t_stop) / b;
        assert_eq!(x[1], 0.0);
        assert!((x[0] - x1_stop).abs() < 1e-14, "{} vs {x1_stop}", x[0]);
    }
}

//! Basins of attraction `Gamma_r`, `Gamma_l` and `T` (the paper's eqs. 20-23, SPEC §4).

use crate::axis::Axis;
use nalgebra::Vector2;

/// Where a trajectory lands first: sliding on `Sigma0+` (`GammaR`), on `Sigma0-` (`GammaL`),
/// or in `Sigma00` without sliding (`T`). Codes as in the Python `cs.Basin`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[repr(u8)]
pub enum Basin {
    /// Ends sliding on `Sigma0+ = {x1 > 0, x2 = -beta}` (approaches the target from the right).
    GammaR = 0,
    /// Ends sliding on `Sigma0- = {x1 < 0, x2 = +beta}`.
    GammaL = 1,
    /// Reaches `Sigma00 = {x1 = 0, |x2| <= beta}` without sliding.
    T = 2,
}

/// Code of a label that a run did not decide (it stopped before sliding or reaching `Sigma00`).
pub const UNDECIDED: u8 = 255;

impl Basin {
    /// Analytic label of `x` (error coordinates) by the gamma formulas of SPEC §4:
    ///
    /// * `Gamma_r = {sigma > 0, gamma+ >= gamma+(0, -beta)} U {x1 >= 0, x2 <= -beta, gamma- >= 0}`
    /// * `Gamma_l = {sigma < 0, gamma- <= gamma-(0, beta)} U {x1 <= 0, x2 >= beta, gamma+ <= 0}`
    /// * `T`: the rest, `Sigma00` (corners included) first.
    ///
    /// Uses the disturbed `gamma+-` (alpha replaced by `alpha -+ d`), so it holds for `d != 0`.
    pub fn analytic(axis: &Axis, x: Vector2<f64>) -> Basin {
        Self::analytic_with(axis, axis.basin_thresholds(), x)
    }

    /// [`Basin::analytic`] with the thresholds `axis.basin_thresholds()` computed by the caller
    /// (once for many points of the same axis).
    pub fn analytic_with(axis: &Axis, thresholds: (f64, f64), x: Vector2<f64>) -> Basin {
        let beta = axis.beta();
        let (x1, x2) = (x[0], x[1]);
        if x1 == 0.0 && x2.abs() <= beta {
            return Basin::T;
        }
        let sigma = axis.sigma(x);
        let (g_plus, g_minus) = thresholds;
        if sigma > 0.0 && axis.gamma_plus(x) >= g_plus {
            return Basin::GammaR;
        }
        if x1 >= 0.0 && x2 <= -beta && axis.gamma_minus(x) >= 0.0 {
            return Basin::GammaR;
        }
        if sigma < 0.0 && axis.gamma_minus(x) <= g_minus {
            return Basin::GammaL;
        }
        if x1 <= 0.0 && x2 >= beta && axis.gamma_plus(x) <= 0.0 {
            return Basin::GammaL;
        }
        Basin::T
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn simple_points() {
        let a = Axis::new(2.0, 5.0, 1.0, 0.0).unwrap();
        let l = |x1, x2| Basin::analytic(&a, Vector2::new(x1, x2));
        assert_eq!(l(3.0, 0.0), Basin::GammaR);
        assert_eq!(l(-3.0, 0.0), Basin::GammaL);
        assert_eq!(l(1.0, -1.0), Basin::GammaR); // on Sigma0+
        assert_eq!(l(-1.0, 1.0), Basin::GammaL); // on Sigma0-
        assert_eq!(l(0.0, 0.5), Basin::T);
        assert_eq!(l(0.0, -1.0), Basin::T); // a corner
        assert_eq!(l(1e-3, 0.0), Basin::T); // too close to slide
        assert_eq!(l(0.0, 0.0), Basin::T);
    }
}

//! Basins of attraction `Gamma_r`, `Gamma_l` and `T` (the paper's eqs. 20-23, SPEC §4).

use crate::axis::Axis;
use crate::interval::Real;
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
    /// All basins, indexed by their code (the Python `cs.Basin` is built from this table).
    pub const ALL: [Basin; 3] = [Basin::GammaR, Basin::GammaL, Basin::T];

    /// Stable name (`"gamma_r"`, `"gamma_l"`, `"t"`); the Python member is its upper case.
    pub const fn name(self) -> &'static str {
        match self {
            Basin::GammaR => "gamma_r",
            Basin::GammaL => "gamma_l",
            Basin::T => "t",
        }
    }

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

/// Position `x1` (error coordinates) on the level set `gamma+(x) = level` at velocity `x2`
/// (SPEC §4, `A = alpha - d`):
/// `x1 = (level + A ln((b x2 + A)/(b beta + A)))/b² - (x2 - beta)/b`;
/// NaN where `b x2 + A <= 0` (no free orbit with `u = -alpha` there).
pub fn level_plus(axis: &Axis, level: f64, x2: f64) -> f64 {
    let (b, beta, a) = (axis.b(), axis.beta(), axis.alpha() - axis.d());
    if (b * x2 + a) / (b * beta + a) > 0.0 {
        level_plus_of(axis, level, x2)
    } else {
        f64::NAN
    }
}

/// [`level_plus`] at a velocity of any [`Real`] type (plain, or an enclosure of
/// [`crate::interval`]), without the domain check.
pub fn level_plus_of<T: Real>(axis: &Axis, level: f64, x2: T) -> T {
    let (b, beta, a) = (axis.b(), axis.beta(), axis.alpha() - axis.d());
    let (b, beta, a, level) = (T::cst(b), T::cst(beta), T::cst(a), T::cst(level));
    let ln_arg = T::ln_quotient(b * x2 + a, b * beta + a, b * (x2 - beta));
    (level + a * ln_arg) / (b * b) - (x2 - beta) / b
}

/// Position `x1` on the level set `gamma-(x) = level` at velocity `x2` (SPEC §4,
/// `B = alpha + d`): `x1 = (level - B ln((B - b x2)/(b beta + B)))/b² - (x2 + beta)/b`;
/// NaN where `B - b x2 <= 0`.
pub fn level_minus(axis: &Axis, level: f64, x2: f64) -> f64 {
    let (b, beta, bb) = (axis.b(), axis.beta(), axis.alpha() + axis.d());
    if (bb - b * x2) / (b * beta + bb) > 0.0 {
        level_minus_of(axis, level, x2)
    } else {
        f64::NAN
    }
}

/// [`level_minus`] at a velocity of any [`Real`] type, without the domain check.
pub fn level_minus_of<T: Real>(axis: &Axis, level: f64, x2: T) -> T {
    let (b, beta, bb) = (axis.b(), axis.beta(), axis.alpha() + axis.d());
    let (b, beta, bb, level) = (T::cst(b), T::cst(beta), T::cst(bb), T::cst(level));
    let ln_arg = T::ln_quotient(bb - b * x2, b * beta + bb, -(b * (x2 + beta)));
    (level - bb * ln_arg) / (b * b) - (x2 + beta) / b
}

/// Names of the four boundary pieces returned by [`boundary_points`], in order.
pub const BOUNDARY_NAMES: [&str; 4] = ["gamma2+", "gamma1-", "gamma2-", "gamma1+"];

/// The basin boundaries crossing the velocity `x2` (error coordinates), as positions `x1`,
/// NaN where a piece does not bound a basin (the paper's Fig. 2(b)):
/// * `gamma2+`: `gamma+ = gamma+(0, -beta)` in `sigma > 0` (bounds `Gamma_r`);
/// * `gamma1-`: `gamma- = 0` in `x1 >= 0, x2 <= -beta` (bounds `Gamma_r`);
/// * `gamma2-`: `gamma- = gamma-(0, beta)` in `sigma < 0` (bounds `Gamma_l`);
/// * `gamma1+`: `gamma+ = 0` in `x1 <= 0, x2 >= beta` (bounds `Gamma_l`).
pub fn boundary_points(axis: &Axis, thresholds: (f64, f64), x2: f64) -> [f64; 4] {
    let beta = axis.beta();
    let (g_plus, g_minus) = thresholds;
    let keep = |x1: f64, ok: bool| if ok { x1 } else { f64::NAN };
    let c2p = level_plus(axis, g_plus, x2);
    let c1m = level_minus(axis, 0.0, x2);
    let c2m = level_minus(axis, g_minus, x2);
    let c1p = level_plus(axis, 0.0, x2);
    [
        keep(c2p, (c2p > 0.0 && x2 > -beta) || (c2p < 0.0 && x2 > beta)),
        keep(c1m, c1m >= 0.0 && x2 <= -beta),
        keep(c2m, (c2m < 0.0 && x2 < beta) || (c2m > 0.0 && x2 < -beta)),
        keep(c1p, c1p <= 0.0 && x2 >= beta),
    ]
}

/// Lengths of the positions of `Gamma_r` and of `Gamma_l` at velocity `x2` within the error
/// interval `[lo, hi]`: for a fixed `x2` each basin is an interval, because `gamma+-` increase
/// with `x1` (their `b² x1` term):
/// * `Gamma_r`: `x1 >= c2+(x2)` for `x2 > beta`, `x1 >= max(0, c2+(x2))` for
///   `-beta < x2 <= beta`, `x1 >= max(0, c1-(x2))` for `x2 <= -beta`;
/// * `Gamma_l`: `x1 <= c2-(x2)` for `x2 < -beta`, `x1 <= min(0, c2-(x2))` for
///   `-beta <= x2 < beta`, `x1 <= min(0, c1+(x2))` for `x2 >= beta`.
///
/// Integrated over `x2` this gives the exact basin areas in a box.
pub fn row_lengths(axis: &Axis, thresholds: (f64, f64), x2: f64, lo: f64, hi: f64) -> (f64, f64) {
    let beta = axis.beta();
    let (g_plus, g_minus) = thresholds;
    let start = if x2 > beta {
        level_plus(axis, g_plus, x2)
    } else if x2 > -beta {
        level_plus(axis, g_plus, x2).max(0.0)
    } else {
        level_minus(axis, 0.0, x2).max(0.0)
    };
    let stop = if x2 < -beta {
        level_minus(axis, g_minus, x2)
    } else if x2 < beta {
        level_minus(axis, g_minus, x2).min(0.0)
    } else {
        level_plus(axis, 0.0, x2).min(0.0)
    };
    ((hi - lo.max(start)).max(0.0), (hi.min(stop) - lo).max(0.0))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn basin_codes_index_the_table_and_undecided_is_outside_it() {
        for (i, b) in Basin::ALL.iter().enumerate() {
            assert_eq!(*b as usize, i);
        }
        assert!(usize::from(UNDECIDED) >= Basin::ALL.len());
        assert_eq!(Basin::T.name(), "t");
    }

    #[test]
    fn boundaries_are_the_level_sets_and_bound_the_labels() {
        let a = Axis::new(2.0, 5.0, 1.0, 0.4).unwrap();
        let thr = a.basin_thresholds();
        let mut seen = [0; 4];
        for k in 0..400 {
            let x2 = -3.0 + 6.0 * f64::from(k) / 399.0;
            let pts = boundary_points(&a, thr, x2);
            for (j, &x1) in pts.iter().enumerate() {
                if x1.is_nan() {
                    continue;
                }
                seen[j] += 1;
                let x = Vector2::new(x1, x2);
                let (g, level) = match j {
                    0 => (a.gamma_plus(x), thr.0),
                    1 => (a.gamma_minus(x), 0.0),
                    2 => (a.gamma_minus(x), thr.1),
                    _ => (a.gamma_plus(x), 0.0),
                };
                assert!((g - level).abs() < 1e-9 * (1.0 + level.abs()), "{j} {x2}");
                // Just inside and just outside the piece, the labels differ.
                let h = 1e-6 * (1.0 + x1.abs());
                let inside = Basin::analytic(&a, Vector2::new(x1 + h, x2));
                let outside = Basin::analytic(&a, Vector2::new(x1 - h, x2));
                assert_ne!(inside, outside, "{j} at x2 = {x2}");
            }
            // The row lengths agree with the labels on a fine row of positions.
            let (lo, hi) = (-3.0, 3.0);
            let (r, l) = row_lengths(&a, thr, x2, lo, hi);
            let n = 6000;
            let (mut nr, mut nl) = (0, 0);
            for i in 0..n {
                let x1 = lo + (hi - lo) * (f64::from(i) + 0.5) / f64::from(n);
                match Basin::analytic(&a, Vector2::new(x1, x2)) {
                    Basin::GammaR => nr += 1,
                    Basin::GammaL => nl += 1,
                    Basin::T => {}
                }
            }
            let dx = (hi - lo) / f64::from(n);
            assert!((r - f64::from(nr) * dx).abs() <= 2.0 * dx, "x2 = {x2}");
            assert!((l - f64::from(nl) * dx).abs() <= 2.0 * dx, "x2 = {x2}");
        }
        assert!(seen.iter().all(|&c| c > 10), "{seen:?}");
    }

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

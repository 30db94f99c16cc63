//! The paper's Example 8 (SPEC §5) and model mismatch on its Cartesian robot: the exact
//! equivalent axes of a decoupling law computed from a wrong nominal model, and Theorem 5 for
//! them (derivation in the [`super`] module docs).
//!
//! With true effective masses `mu = (m1 + m2 + m3, m2 + m3, m3)`, nominal `mu^`, true gravity
//! force `g = (0, 0, m3 g)`, nominal `gh = (0, 0, m3^ g^)` and a constant external force `f`
//! (N), coordinate `i` under the law `(b_i, alpha_i, beta_i)` is exactly the axis of SPEC §1
//!
//! `(b_i / rho_i, alpha_i / rho_i, beta_i, d_i)`, `rho_i = mu_i / mu^_i`,
//! `d_i = (gh_i - g_i + f_i) / mu_i` (m/s²),
//!
//! for a constant target (regulation). Theorem 5 for it, `alpha_i/rho_i > (b_i/rho_i) beta_i +
//! |d_i|`, reads in the law's own parameters (multiply by `rho_i > 0`)
//!
//! `alpha_i - b_i beta_i > rho_i |d_i| = |gh_i - g_i + f_i| / mu^_i`:
//!
//! a mass error alone never breaks it (it rescales `b` and `alpha` by the same factor); the
//! force left uncompensated, per unit of *nominal* effective mass, must stay below the law's
//! margin `alpha_i - b_i beta_i`. Without external force only `z` can fail, iff
//! `alpha_3 - b_3 beta_3 <= |g^ - g m3 / m3^|`.

use super::model::CartesianRobot;
use crate::axis::Axis;
use crate::error::CoreError;
use std::fmt;

/// Example 8: the masses `m1, m2, m3` (kg) and `g` (m/s²) of the Cartesian robot.
pub const EXAMPLE8_MASSES: (f64, f64, f64, f64) = CartesianRobot::PAPER;
/// Example 8: the injected frictions `b` of the axes x, y, z, 1/s.
pub const EXAMPLE8_B: [f64; 3] = [1.3, 2.3, 1.0];
/// Example 8: the authorities `alpha` of the axes x, y, z, m/s².
pub const EXAMPLE8_ALPHA: [f64; 3] = [1.0, 0.8, 0.6];
/// Example 8: the cruise speeds `|beta|` of the axes x, y, z, m/s. The paper prints
/// `(0.5, -0.3, -0.1)`, the signed cruise velocities; a negative `beta` violates Theorem 5
/// (SPEC §5), so the law uses the magnitudes.
pub const EXAMPLE8_BETA: [f64; 3] = [0.5, 0.3, 0.1];
/// Example 8: the targets of the axes x, y, z, m (from rest at 0).
pub const EXAMPLE8_TARGETS: [f64; 3] = [1.2, -0.5, -0.1];
/// Example 8: the horizon, s.
pub const EXAMPLE8_T_END: f64 = 10.0;

/// Names of the Cartesian robot's coordinates, in order.
pub const CARTESIAN_AXIS_NAMES: [&str; 3] = ["x", "y", "z"];

/// The paper's Cartesian robot (Example 8's masses and gravity).
///
/// # Panics
/// Never: the paper's parameters are valid.
pub fn example8_robot() -> CartesianRobot {
    let (m1, m2, m3, g) = EXAMPLE8_MASSES;
    CartesianRobot::new(m1, m2, m3, g).expect("the paper's masses are valid")
}

/// Example 8's per-axis laws `(b, alpha, |beta|)`, `d = 0`.
///
/// # Panics
/// Never: the parameters satisfy Theorem 5.
pub fn example8_axes() -> Vec<Axis> {
    (0..3)
        .map(|i| {
            Axis::new(EXAMPLE8_B[i], EXAMPLE8_ALPHA[i], EXAMPLE8_BETA[i], 0.0)
                .expect("Example 8's laws satisfy Theorem 5")
        })
        .collect()
}

/// The exact one-axis equivalent of a coordinate of the Cartesian robot under a decoupling law
/// computed from a nominal model (module docs). Units: `b` 1/s, `alpha` and `d` m/s², `beta`
/// m/s; `rho` = true / nominal effective mass (dimensionless).
///
/// Its numbers need not satisfy Theorem 5 (that is the point of [`theorem5_violations`]), so it
/// is not an [`Axis`]; [`EquivalentAxis::axis`] validates it into one.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EquivalentAxis {
    /// `b_i / rho_i`, 1/s.
    pub b: f64,
    /// `alpha_i / rho_i`, m/s².
    pub alpha: f64,
    /// `beta_i` (unchanged: `sigma` does not involve the model), m/s.
    pub beta: f64,
    /// `(gh_i - g_i + f_i) / mu_i`, m/s².
    pub d: f64,
    /// `mu_i / mu^_i`.
    pub rho: f64,
}

impl EquivalentAxis {
    /// Theorem 5 margin `alpha - b beta - |d|` of the equivalent axis, m/s² (`> 0`: the sliding
    /// lines exist).
    pub fn margin(&self) -> f64 {
        self.alpha - self.b * self.beta - self.d.abs()
    }

    /// The equivalent axis as an [`Axis`].
    ///
    /// # Errors
    /// [`Axis::new`]'s: outside Theorem 5 (`alpha <= b*beta + |d|`).
    pub fn axis(&self) -> Result<Axis, CoreError> {
        Axis::new(self.b, self.alpha, self.beta, self.d)
    }
}

fn check_axes(axes: &[Axis], force: [f64; 3]) -> Result<(), CoreError> {
    if axes.len() != 3 {
        return Err(CoreError::input(
            "axes",
            format!(
                "need one axis per degree of freedom of the Cartesian robot (3), got {}",
                axes.len()
            ),
        ));
    }
    if let Some(i) = axes.iter().position(|a| a.d() != 0.0) {
        return Err(CoreError::input(
            "axes",
            format!(
                "axes[{i}].d must be 0: the n-DOF law has no matched d (an external force is \
                 `force`), got {}",
                axes[i].d()
            ),
        ));
    }
    if force.iter().any(|f| !f.is_finite()) {
        return Err(CoreError::input(
            "force",
            format!("must be finite, got {force:?}"),
        ));
    }
    Ok(())
}

/// The exact equivalent axes of the Cartesian robot `truth` under the decoupling law computed
/// from `nominal` with the per-axis laws `axes` (their `d` must be 0) and a constant external
/// force `force` (N) on the true robot, for a constant target (module docs):
/// `(b/rho, alpha/rho, beta, d)` with `rho = mu/mu^` and `d = (gh - g + f)/mu`.
///
/// ```
/// use smc_core::robot::{CartesianRobot, equivalent_axes, example8_axes, example8_robot};
/// let truth = example8_robot();
/// let light = CartesianRobot::new(16.18, 14.562, 0.9 * 12.944, 9.81).unwrap();
/// let eq = equivalent_axes(&truth, &light, &example8_axes(), [0.0; 3]).unwrap();
/// assert!((eq[2].rho - 1.0 / 0.9).abs() < 1e-12);
/// assert!((eq[2].d - (0.9 - 1.0) * 9.81).abs() < 1e-12); // (m3^ g^ - m3 g)/m3
/// assert!(eq[2].margin() < 0.0 && eq[2].axis().is_err()); // z outside Theorem 5
/// ```
///
/// # Errors
/// [`CoreError::InvalidInput`] named `axes` (not 3 axes, or an axis with `d != 0`) or `force`
/// (not finite).
pub fn equivalent_axes(
    truth: &CartesianRobot,
    nominal: &CartesianRobot,
    axes: &[Axis],
    force: [f64; 3],
) -> Result<[EquivalentAxis; 3], CoreError> {
    check_axes(axes, force)?;
    let mu = truth.effective_masses();
    let muh = nominal.effective_masses();
    let grav = [0.0, 0.0, truth.weight()];
    let gh = [0.0, 0.0, nominal.weight()];
    Ok(std::array::from_fn(|i| {
        let rho = mu[i] / muh[i];
        EquivalentAxis {
            b: axes[i].b() / rho,
            alpha: axes[i].alpha() / rho,
            beta: axes[i].beta(),
            d: (gh[i] - grav[i] + force[i]) / mu[i],
            rho,
        }
    }))
}

/// A coordinate that a nominal model maps outside Theorem 5: its index, its law, its exact
/// equivalent axis and the rule broken. `Display` states all the numbers.
#[derive(Debug, Clone, PartialEq)]
pub struct Theorem5Violation {
    /// Index of the coordinate (0 = x, 1 = y, 2 = z).
    pub axis: usize,
    /// The law `(b, alpha, beta)` the controller applies on it.
    pub law: Axis,
    /// Its exact equivalent axis.
    pub equivalent: EquivalentAxis,
    /// The rule broken, as [`Axis::new`] states it for the equivalent axis (not repeated by
    /// `Display`, which states the same inequality with the numbers).
    pub rule: String,
}

/// `x` with 6 significant digits, trailing zeros dropped (`0.86`, `5.30907`, `1.2e-7`).
fn sig6(x: f64) -> String {
    if x == 0.0 || !x.is_finite() {
        return format!("{x}");
    }
    let exp = x.abs().log10().floor();
    if !(-4.0..6.0).contains(&exp) {
        return format!("{x:.5e}");
    }
    let decimals = (5.0 - exp).max(0.0) as usize;
    let s = format!("{x:.decimals$}");
    if s.contains('.') {
        s.trim_end_matches('0').trim_end_matches('.').to_string()
    } else {
        s
    }
}

impl fmt::Display for Theorem5Violation {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let e = &self.equivalent;
        let l = &self.law;
        let [lb, la, lbeta] = [l.b(), l.alpha(), l.beta()].map(sig6);
        let [eb, ea, ebeta, ed, rho] = [e.b, e.alpha, e.beta, e.d, e.rho].map(sig6);
        write!(
            f,
            "axis {} ({}): the nominal model maps the law (b, alpha, beta) = ({lb}, {la}, \
             {lbeta}) onto the exact axis (b/rho, alpha/rho, beta, d) = ({eb}, {ea}, {ebeta}, \
             {ed}) with rho = mu/mu^ = {rho}, outside Theorem 5: alpha/rho > (b/rho)*beta + |d| \
             fails ({ea} <= {}; equivalently alpha - b*beta = {} <= rho*|d| = {}); its sliding \
             lines do not exist and the axis need not reach its target",
            self.axis,
            CARTESIAN_AXIS_NAMES[self.axis],
            sig6(e.b * e.beta + e.d.abs()),
            sig6(l.alpha() - l.b() * l.beta()),
            sig6(e.rho * e.d.abs()),
        )
    }
}

/// The coordinates of the Cartesian robot that the law computed from `nominal` maps outside
/// Theorem 5 (arguments as [`equivalent_axes`]), in order; empty when every equivalent axis
/// satisfies it. The rule is [`Axis::new`]'s on the equivalent axis, i.e.
/// `alpha_i - b_i beta_i > rho_i |d_i|` (module docs).
///
/// ```
/// use smc_core::robot::{CartesianRobot, example8_axes, example8_robot, theorem5_violations};
/// let truth = example8_robot();
/// let wrong = CartesianRobot::new(8.0, 7.0, 6.0, 9.81).unwrap();
/// let bad = theorem5_violations(&truth, &wrong, &example8_axes(), [0.0; 3]).unwrap();
/// assert_eq!(bad.len(), 1);
/// assert_eq!(bad[0].axis, 2);
/// assert!(bad[0].to_string().contains("axis 2 (z)"));
/// ```
///
/// # Errors
/// As [`equivalent_axes`].
pub fn theorem5_violations(
    truth: &CartesianRobot,
    nominal: &CartesianRobot,
    axes: &[Axis],
    force: [f64; 3],
) -> Result<Vec<Theorem5Violation>, CoreError> {
    let eq = equivalent_axes(truth, nominal, axes, force)?;
    Ok(eq
        .iter()
        .enumerate()
        .filter_map(|(i, e)| {
            e.axis().err().map(|err| Theorem5Violation {
                axis: i,
                law: axes[i],
                equivalent: *e,
                rule: err.to_string(),
            })
        })
        .collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_perfect_model_maps_each_law_onto_itself() {
        let truth = example8_robot();
        let eq = equivalent_axes(&truth, &truth, &example8_axes(), [0.0; 3]).unwrap();
        for (e, a) in eq.iter().zip(example8_axes()) {
            assert_eq!(e.axis().unwrap(), a);
            assert_eq!(e.rho, 1.0);
        }
        assert!(
            theorem5_violations(&truth, &truth, &example8_axes(), [0.0; 3])
                .unwrap()
                .is_empty()
        );
    }

    #[test]
    fn the_rule_is_the_margin_in_the_laws_parameters() {
        // alpha - b beta > rho |d| iff the equivalent margin is positive, on both sides of the
        // z window with g^ = 9.81: m3^/m3 in (9.81/(9.81 + 0.5), 9.81/(9.81 - 0.5)).
        let truth = example8_robot();
        let (m1, m2, m3, g) = EXAMPLE8_MASSES;
        for k in [0.9, 0.95, 0.952, 1.0, 1.05, 1.06, 1.2] {
            let nominal = CartesianRobot::new(m1, m2, k * m3, g).unwrap();
            let eq = equivalent_axes(&truth, &nominal, &example8_axes(), [0.0; 3]).unwrap();
            let z = eq[2];
            let law_margin = EXAMPLE8_ALPHA[2] - EXAMPLE8_B[2] * EXAMPLE8_BETA[2];
            assert_eq!(z.margin() > 0.0, law_margin > z.rho * z.d.abs(), "k = {k}");
            // |d3| rho3 = |g^ - g m3/m3^|.
            assert!((z.rho * z.d.abs() - (g - g / k).abs()).abs() < 1e-12);
            let inside = (g / (g + 0.5)..g / (g - 0.5)).contains(&k);
            let bad = theorem5_violations(&truth, &nominal, &example8_axes(), [0.0; 3]).unwrap();
            assert_eq!(bad.is_empty(), inside, "k = {k}");
        }
    }

    #[test]
    fn a_constant_force_adds_to_the_gravity_mismatch() {
        let truth = example8_robot();
        let mu = truth.effective_masses();
        let eq = equivalent_axes(&truth, &truth, &example8_axes(), [8.0, -4.0, 3.0]).unwrap();
        for i in 0..3 {
            assert!((eq[i].d - [8.0, -4.0, 3.0][i] / mu[i]).abs() < 1e-15);
        }
        // A force that cancels the weight the nominal model forgets keeps z inside.
        let (m1, m2, m3, g) = EXAMPLE8_MASSES;
        let light = CartesianRobot::new(m1, m2, 0.8 * m3, g).unwrap();
        let axes = example8_axes();
        assert_eq!(
            theorem5_violations(&truth, &light, &axes, [0.0; 3])
                .unwrap()
                .len(),
            1
        );
        let lift = [0.0, 0.0, 0.2 * m3 * g];
        assert!(
            theorem5_violations(&truth, &light, &axes, lift)
                .unwrap()
                .is_empty()
        );
    }

    #[test]
    fn numbers_have_six_significant_digits() {
        for (x, want) in [
            (0.859_999_999_999_999_7, "0.86"),
            (5.309_072_929_542_646, "5.30907"),
            (1.0, "1"),
            (-84.582_272, "-84.5823"),
            (123_456.7, "123457"),
            (1.234_567e-7, "1.23457e-7"),
            (0.0, "0"),
        ] {
            assert_eq!(sig6(x), want);
        }
    }

    #[test]
    fn bad_arguments_are_named() {
        let truth = example8_robot();
        let axes = example8_axes();
        let msg = |axes: &[Axis], f: [f64; 3]| {
            equivalent_axes(&truth, &truth, axes, f)
                .unwrap_err()
                .to_string()
        };
        assert!(msg(&axes[..2], [0.0; 3]).contains("invalid input axes"));
        let with_d = [axes[0], axes[1], Axis::new(1.0, 0.6, 0.1, 0.2).unwrap()];
        assert!(msg(&with_d, [0.0; 3]).contains("axes[2].d must be 0"));
        assert!(msg(&axes, [0.0, f64::NAN, 0.0]).contains("invalid input force"));
    }

    #[test]
    fn the_violation_names_the_axis_and_the_numbers() {
        let truth = example8_robot();
        let wrong = CartesianRobot::new(8.0, 7.0, 6.0, 9.81).unwrap();
        let bad = theorem5_violations(&truth, &wrong, &example8_axes(), [0.0; 3]).unwrap();
        assert_eq!(bad.len(), 1);
        let text = bad[0].to_string();
        let z = bad[0].equivalent;
        assert!((z.rho - 12.944 / 6.0).abs() < 1e-12);
        for part in [
            "axis 2 (z)".to_string(),
            "(1, 0.6, 0.1)".to_string(),
            "rho = mu/mu^ = 2.15733,".to_string(),
            "(0.463535, 0.278121, 0.1, -5.26272)".to_string(),
            "fails (0.278121 <= 5.30907; equivalently alpha - b*beta = 0.5 <= rho*|d| = 11.3534)"
                .to_string(),
        ] {
            assert!(text.contains(&part), "{part:?} not in {text}");
        }
        assert!(
            bad[0]
                .rule
                .contains("Theorem 5 requires alpha > b*beta + |d|")
        );
    }
}

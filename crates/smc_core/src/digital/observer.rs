//! Speed estimates from the measured angle (the paper's Example 10).
//!
//! The linear observer `xh' = A xh + B u + K (y - xh1)`, `A = [[0, 1], [0, -b]]`,
//! `B = [0, 1]^T`, `C = [1, 0]`, i.e. `xh' = F xh + B u + K y` with
//!
//! ```text
//! F = A - K C = [[-k1, 1], [-k2, -b]],  poles: l^2 + (k1 + b) l + (k1 b + k2) = 0
//! ```
//!
//! (for the torsional `b` and `K = (122.57, 3450)` the poles are -49.9 and -75.1). It is
//! stable iff `k1 + b > 0` and `k1 b + k2 > 0`. Four estimators feed the controller:
//!
//! * [`ObserverKind::Discrete`]: the observer discretized exactly with `u` and `y` held over
//!   the period (zero-order hold), `xh_{k+1} = Ad xh_k + Bu u_k + By y_k` with
//!   `[Ad, Bu, By] = [I 0] exp([[F, B, K], [0, 0, 0]] h)`; poles `exp(l h)` (inside the unit
//!   circle iff the continuous poles are stable).
//! * [`ObserverKind::Continuous`]: the continuous observer driven by the true, unquantized
//!   angle `y = x1(t)` and the held `u`, integrated exactly together with the plant: on each
//!   constant-mode piece of the plant `z = (x1, x2, xh1, xh2, 1)` obeys `z' = M z` with `M`
//!   constant, so `z(tau) = exp(M tau) z(0)` (nalgebra's Padé-13 scaling-and-squaring
//!   `Matrix::exp`); the plant rows are taken from the closed forms instead.
//! * [`ObserverKind::Difference`]: `v_k = (y_k - y_{k-1})/h`, `v_0 = 0`.
//! * [`ObserverKind::Ideal`]: the true speed `x2(t_k)` (baseline without estimator).
//!
//! Every observer starts at `(y_0, 0)`.

use crate::digital::plant::{Piece, Plant};
use crate::error::{CoreError, finite_param};
use nalgebra::{Matrix4, Matrix5, Vector2, Vector5};

/// Which speed estimate the controller uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u8)]
pub enum ObserverKind {
    /// The ZOH-discretized observer, updated once per period.
    Discrete = 0,
    /// The continuous observer on the unquantized angle, integrated exactly with the plant.
    Continuous = 1,
    /// The finite difference `(y_k - y_{k-1})/h`.
    Difference = 2,
    /// The true state (no estimator).
    Ideal = 3,
}

impl ObserverKind {
    /// All kinds, by code.
    pub const ALL: [ObserverKind; 4] = [
        ObserverKind::Discrete,
        ObserverKind::Continuous,
        ObserverKind::Difference,
        ObserverKind::Ideal,
    ];

    /// Stable name (`"discrete"`, `"continuous"`, `"difference"`, `"ideal"`).
    pub const fn name(self) -> &'static str {
        match self {
            ObserverKind::Discrete => "discrete",
            ObserverKind::Continuous => "continuous",
            ObserverKind::Difference => "difference",
            ObserverKind::Ideal => "ideal",
        }
    }

    /// The kind of a code.
    pub fn from_code(code: u8) -> Option<Self> {
        Self::ALL.get(usize::from(code)).copied()
    }

    /// The kind of a name.
    ///
    /// # Errors
    /// An unknown name.
    pub fn from_name(name: &str) -> Result<Self, CoreError> {
        Self::ALL
            .iter()
            .copied()
            .find(|k| k.name() == name)
            .ok_or_else(|| {
                CoreError::input(
                    "observer",
                    format!(
                        "must be 'discrete', 'continuous', 'difference' or 'ideal', got {name:?}"
                    ),
                )
            })
    }
}

/// A pole as `(re, im)`.
pub type Pole = (f64, f64);

/// Poles of `F = A - K C`: the roots of `l^2 + (k1 + b) l + (k1 b + k2)`.
pub fn poles(b: f64, gain: [f64; 2]) -> [Pole; 2] {
    let half_tr = -0.5 * (gain[0] + b);
    let det = gain[0] * b + gain[1];
    let disc = half_tr * half_tr - det;
    if disc >= 0.0 {
        let r = disc.sqrt();
        // The larger-magnitude root first, the other from the product (no cancellation).
        let big = half_tr - r.copysign(half_tr);
        let small = if big == 0.0 { 0.0 } else { det / big };
        let (p, q) = if big <= small {
            (big, small)
        } else {
            (small, big)
        };
        [(p, 0.0), (q, 0.0)]
    } else {
        let im = (-disc).sqrt();
        [(half_tr, im), (half_tr, -im)]
    }
}

/// Poles `exp(l h)` of the discretized observer.
pub fn discrete_poles(b: f64, gain: [f64; 2], period: f64) -> [Pole; 2] {
    poles(b, gain).map(|(re, im)| {
        let m = (re * period).exp();
        (m * (im * period).cos(), m * (im * period).sin())
    })
}

fn fmt_poles(p: &[Pole; 2]) -> String {
    let one = |(re, im): Pole| {
        if im == 0.0 {
            format!("{re}")
        } else {
            format!("{re}{im:+}i")
        }
    };
    format!("{} and {}", one(p[0]), one(p[1]))
}

/// Validates the gain and checks that the observer is stable.
///
/// # Errors
/// A non-finite gain, or poles of `A - K C` not in the open left half plane (named), or for
/// `period = Some(h)` discrete poles not inside the unit circle (named).
pub fn check_gain(b: f64, gain: [f64; 2], period: Option<f64>) -> Result<(), CoreError> {
    finite_param("gain", gain[0])?;
    finite_param("gain", gain[1])?;
    let p = poles(b, gain);
    if p.iter().any(|&(re, _)| re >= 0.0 || !re.is_finite()) {
        return Err(CoreError::param(
            "gain",
            format!(
                "the observer is unstable: the poles of A - K C are {}, both must have a \
                 negative real part (k1 + b > 0 and k1 b + k2 > 0)",
                fmt_poles(&p)
            ),
        ));
    }
    if let Some(h) = period {
        let z = discrete_poles(b, gain, h);
        if z.iter().any(|&(re, im)| re.hypot(im) >= 1.0) {
            return Err(CoreError::param(
                "gain",
                format!(
                    "the discretized observer is unstable: its poles exp(l h) are {}, both must \
                     lie inside the unit circle",
                    fmt_poles(&z)
                ),
            ));
        }
    }
    Ok(())
}

/// Whether the gain makes the observer unstable at every `b > 0`: stability needs
/// `b > -k1` and `k1 b + k2 > 0`; for `k1 > 0` a large `b` meets both, for `k1 = 0` it takes
/// `k2 > 0`, and for `k1 < 0` it takes `-k1 < b < k2 / -k1`, a non-empty interval iff
/// `k2 > k1²`. Hence: unstable for every `b > 0` iff `k1 <= 0` and `k2 <= k1²`.
///
/// ```
/// use smc_core::digital::observer::unstable_for_every_b;
/// assert!(unstable_for_every_b([-200.0, 0.0]));
/// assert!(!unstable_for_every_b([-3.0, 10.0])); // stable for 3 < b < 10/3
/// assert!(!unstable_for_every_b(smc_core::ecp::OBSERVER_GAIN));
/// ```
pub fn unstable_for_every_b(gain: [f64; 2]) -> bool {
    let [k1, k2] = gain;
    k1 <= 0.0 && k2 <= k1 * k1
}

/// Checks a gain shared by runs whose `b` is not known yet (drawn per run): refused only when
/// it makes the observer unstable at every `b > 0` ([`unstable_for_every_b`]), with the poles
/// named at `b_typical` (e.g. the median of the draws; 1 when that is not finite and > 0).
/// The continuous poles only: the discrete ones are stable exactly when these are.
///
/// # Errors
/// A non-finite gain, or a gain unstable at every `b > 0` (the message of [`check_gain`] at
/// `b_typical`, and why it holds for every `b`).
pub fn check_gain_for_any_b(gain: [f64; 2], b_typical: f64) -> Result<(), CoreError> {
    finite_param("gain", gain[0])?;
    finite_param("gain", gain[1])?;
    if !unstable_for_every_b(gain) {
        return Ok(());
    }
    let b = if b_typical.is_finite() && b_typical > 0.0 {
        b_typical
    } else {
        1.0
    };
    match check_gain(b, gain, None) {
        Err(CoreError::InvalidParameter { name, rule }) => Err(CoreError::InvalidParameter {
            name,
            rule: format!(
                "{rule} (at the median b = {b}: the gain makes the observer unstable for every \
                 b > 0)"
            ),
        }),
        other => other,
    }
}

/// Poles of the observer (continuous, and with `period` the discretized ones), checked:
/// the diagnostic behind `observer_poles` (unstable gains are reported, not refused).
///
/// # Errors
/// `b` not finite and > 0, `gain` not finite, `period` not finite and > 0 (named).
pub fn checked_poles(
    b: f64,
    gain: [f64; 2],
    period: Option<f64>,
) -> Result<([Pole; 2], Option<[Pole; 2]>), CoreError> {
    let b = finite_param("b", b)?;
    if b <= 0.0 {
        return Err(CoreError::param(
            "b",
            format!("b must be > 0 (the viscous friction coefficient), got {b}"),
        ));
    }
    finite_param("gain", gain[0])?;
    finite_param("gain", gain[1])?;
    if let Some(h) = period {
        let h = crate::error::finite_input("period", h)?;
        if h <= 0.0 {
            return Err(CoreError::input(
                "period",
                format!("period must be > 0 (the sample period), got {h}"),
            ));
        }
    }
    Ok((poles(b, gain), period.map(|h| discrete_poles(b, gain, h))))
}

/// The ZOH discretization `xh_{k+1} = Ad xh_k + Bu u_k + By y_k`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Discretized {
    /// `Ad = exp(F h)`.
    pub ad: nalgebra::Matrix2<f64>,
    /// `Bu = int_0^h exp(F s) ds B`.
    pub bu: Vector2<f64>,
    /// `By = int_0^h exp(F s) ds K`.
    pub by: Vector2<f64>,
}

impl Discretized {
    /// Exact ZOH matrices of the observer with gain `K` over the period `h`.
    pub fn new(b: f64, gain: [f64; 2], period: f64) -> Self {
        let [k1, k2] = gain;
        #[rustfmt::skip]
        let m = Matrix4::new(
            -k1, 1.0, 0.0, k1,
            -k2, -b, 1.0, k2,
            0.0, 0.0, 0.0, 0.0,
            0.0, 0.0, 0.0, 0.0,
        ) * period;
        let e = m.exp();
        Self {
            ad: e.fixed_view::<2, 2>(0, 0).into_owned(),
            bu: e.fixed_view::<2, 1>(0, 2).into_owned(),
            by: e.fixed_view::<2, 1>(0, 3).into_owned(),
        }
    }

    /// One update.
    pub fn step(&self, xh: Vector2<f64>, u: f64, y: f64) -> Vector2<f64> {
        self.ad * xh + self.bu * u + self.by * y
    }
}

/// Advances the continuous observer `xh` over one plant `piece` with `u` held, driven by the
/// true angle `x1(t)` of that piece: `exp(M tau)` of the augmented 5x5 system.
pub fn continuous_step(
    plant: &Plant,
    gain: [f64; 2],
    piece: &Piece,
    u: f64,
    xh: Vector2<f64>,
) -> Vector2<f64> {
    let b = plant.b();
    let [k1, k2] = gain;
    // Plant rows: moving x2' = -b x2 + b c; stuck x1' = x2 = 0, x2' = 0.
    let (bm, f) = match piece.terminal {
        Some(c) => (b, b * c),
        None => (0.0, 0.0),
    };
    #[rustfmt::skip]
    let m = Matrix5::new(
        0.0, 1.0, 0.0, 0.0, 0.0,
        0.0, -bm, 0.0, 0.0, f,
        k1, 0.0, -k1, 1.0, 0.0,
        k2, 0.0, -k2, -b, u,
        0.0, 0.0, 0.0, 0.0, 0.0,
    ) * piece.tau;
    let z = m.exp() * Vector5::new(piece.x0[0], piece.x0[1], xh[0], xh[1], 1.0);
    Vector2::new(z[2], z[3])
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn example_10_poles() {
        let b = crate::ecp::DAMPING / crate::ecp::INERTIA;
        let p = poles(b, crate::ecp::OBSERVER_GAIN);
        assert!(
            (p[0].0 + 75.1).abs() < 0.05 && (p[1].0 + 49.9).abs() < 0.05,
            "{p:?}"
        );
        // Vieta: sum and product.
        assert!((p[0].0 + p[1].0 + 122.57 + b).abs() < 1e-12);
        assert!((p[0].0 * p[1].0 - (122.57 * b + 3450.0)).abs() < 1e-9);
        assert!(check_gain(b, crate::ecp::OBSERVER_GAIN, Some(crate::ecp::PERIOD)).is_ok());
        let err = check_gain(b, [-10.0, 3450.0], None)
            .unwrap_err()
            .to_string();
        assert!(err.contains("gain") && err.contains("poles"), "{err}");
        let err = check_gain(b, [1.0, -100.0], None).unwrap_err().to_string();
        assert!(err.contains("unstable"), "{err}");
    }

    #[test]
    fn discretization_matches_the_eigen_closed_form() {
        // Real distinct poles p, q: exp(F h) = (e^{ph} (F - q) - e^{qh} (F - p)) / (p - q).
        let (b, gain, h) = (2.0, [30.0, 100.0], 0.01);
        let d = Discretized::new(b, gain, h);
        let [(p, _), (q, _)] = poles(b, gain);
        let f = nalgebra::Matrix2::new(-gain[0], 1.0, -gain[1], -b);
        let i = nalgebra::Matrix2::identity();
        let ad = ((f - i * q) * (p * h).exp() - (f - i * p) * (q * h).exp()) / (p - q);
        assert!(
            (d.ad - ad).abs().max() < 1e-14,
            "{}",
            (d.ad - ad).abs().max()
        );
        // int_0^h exp(F s) ds = F^{-1} (exp(F h) - I).
        let int = f.try_inverse().unwrap() * (ad - i);
        let bu = int * Vector2::new(0.0, 1.0);
        let by = int * Vector2::new(gain[0], gain[1]);
        assert!((d.bu - bu).abs().max() < 1e-14 && (d.by - by).abs().max() < 1e-13);
    }

    #[test]
    fn discretization_matches_the_cosh_sinh_closed_form() {
        // With N = F h - mu I, mu = tr(F h)/2: N² = delta² I, so exp(F h) = e^mu (cosh(delta) I
        // + sinh(delta)/delta N) (cos/sin for delta² < 0), and [Bu, By] = F^-1 (Ad - I) [B, K].
        // Real distinct, complex and near-repeated poles.
        for (b, gain, h) in [
            (2.427, crate::ecp::OBSERVER_GAIN, crate::ecp::PERIOD),
            (2.0, [30.0, 100.0], 0.01),
            (1.0, [1.0, 0.25], 0.1),
            (0.5, [2.0, 5.0], 0.3),
        ] {
            let d = Discretized::new(b, gain, h);
            let f = nalgebra::Matrix2::new(-gain[0], 1.0, -gain[1], -b);
            let mu = 0.5 * (f[(0, 0)] + f[(1, 1)]) * h;
            let n = f * h - nalgebra::Matrix2::identity() * mu;
            let d2 = n[(0, 0)] * n[(0, 0)] + n[(0, 1)] * n[(1, 0)];
            let (ch, sh) = if d2 > 0.0 {
                (d2.sqrt().cosh(), d2.sqrt().sinh() / d2.sqrt())
            } else if d2 < 0.0 {
                ((-d2).sqrt().cos(), (-d2).sqrt().sin() / (-d2).sqrt())
            } else {
                (1.0, 1.0)
            };
            let i = nalgebra::Matrix2::identity();
            let ad = (i * ch + n * sh) * mu.exp();
            let int = f.try_inverse().unwrap() * (ad - i);
            let bu = int * Vector2::new(0.0, 1.0);
            let by = int * Vector2::new(gain[0], gain[1]);
            assert!((d.ad - ad).abs().max() < 1e-13, "{b} {gain:?} {h}");
            assert!((d.bu - bu).abs().max() < 1e-13, "{b} {gain:?} {h}");
            assert!((d.by - by).abs().max() < 1e-12, "{b} {gain:?} {h}");
        }
    }

    #[test]
    fn a_gain_is_refused_for_drawn_b_only_when_unstable_at_every_b() {
        // k1 = -3, k2 = 10: stable for 3 < b < 10/3 only, so accepted; the rule's border
        // k2 = k1² is unstable everywhere.
        assert!(check_gain_for_any_b([-3.0, 10.0], 2.0).is_ok());
        assert!(check_gain_for_any_b([-3.0, 9.0], 2.0).is_err());
        assert!(check_gain_for_any_b([0.0, 0.0], 2.0).is_err());
        assert!(check_gain_for_any_b([0.0, 1e-9], 2.0).is_ok());
        assert!(check_gain_for_any_b([1.0, -1e6], 2.0).is_ok());
        // The rule agrees with check_gain over a grid of b.
        for gain in [
            [-3.0, 10.0],
            [-3.0, 9.0],
            [-200.0, 0.0],
            [0.0, 0.0],
            [5.0, -50.0],
        ] {
            let some = (1..4000).any(|i| check_gain(f64::from(i) * 0.01, gain, None).is_ok());
            assert_eq!(unstable_for_every_b(gain), !some, "{gain:?}");
        }
        let e = check_gain_for_any_b([-200.0, 0.0], 2.5)
            .unwrap_err()
            .to_string();
        assert!(
            e.starts_with("invalid parameter gain: the observer is unstable: the poles of A - K C")
                && e.ends_with(
                    "(at the median b = 2.5: the gain makes the observer unstable for every b > 0)"
                ),
            "{e}"
        );
        let e = check_gain_for_any_b([-200.0, 0.0], f64::NAN)
            .unwrap_err()
            .to_string();
        assert!(e.contains("at the median b = 1:"), "{e}");
        assert!(check_gain_for_any_b([f64::NAN, 0.0], 1.0).is_err());
    }

    #[test]
    fn checked_poles_name_b_gain_and_period() {
        let (cont, disc) = checked_poles(1.0, [-3.0, 4.0], Some(0.1)).unwrap();
        assert_eq!(cont, [(1.0, 0.0), (1.0, 0.0)]); // l² - 2 l + 1: reported, not refused
        assert!(disc.is_some());
        assert!(checked_poles(1.0, [1.0, 1.0], None).unwrap().1.is_none());
        let e =
            |b: f64, g: [f64; 2], h: Option<f64>| checked_poles(b, g, h).unwrap_err().to_string();
        assert!(e(-1.0, [1.0, 1.0], None).contains("b must be > 0 (the viscous friction"));
        assert!(e(f64::NAN, [1.0, 1.0], None).contains("invalid parameter b: must be finite"));
        assert!(e(1.0, [f64::INFINITY, 1.0], None).contains("invalid parameter gain"));
        assert!(e(1.0, [1.0, 1.0], Some(0.0)).contains("period must be > 0 (the sample period)"));
        assert!(e(1.0, [1.0, 1.0], Some(f64::NAN)).contains("invalid input period"));
    }

    #[test]
    fn names_round_trip() {
        for k in ObserverKind::ALL {
            assert_eq!(ObserverKind::from_name(k.name()).unwrap(), k);
            assert_eq!(ObserverKind::from_code(k as u8), Some(k));
        }
        assert!(ObserverKind::from_name("kalman").is_err());
    }
}

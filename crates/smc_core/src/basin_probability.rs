//! The probability of each basin for a random start, given the parameters: `f(theta)`.
//!
//! The start `(x1, x2)` has independent coordinates, each a point, uniform or normal
//! ([`Law`]). In error coordinates (SPEC §4) the basins are, at each velocity `y = x2`,
//! `Gamma_r(y) = [r(y), inf)` and `Gamma_l(y) = (-inf, l(y)]` (see
//! [`crate::basin::row_lengths`]), so
//!
//! `P(Gamma_r) = E_y[S1(r(y))]`, `P(Gamma_l) = E_y[F1(l(y))]`, `P(T) = 1 - both`,
//!
//! with `S1`, `F1` the survival and distribution functions of `x1`. The clips `max(0, .)`
//! and `min(0, .)` of `row_lengths` never bind: `r(y)` is `c1-(y) >= 0` for `y <= -beta` and
//! `c2+(y)` above, which is `>= 0` on `[-beta, beta]` because `c2+(-beta) = 0` and
//! `gamma+(0, -beta) > 0`. `r` is continuous and monotone on `(-inf, -beta]` (decreasing),
//! `[-beta, 0]` (increasing) and `[0, inf)` (decreasing): the extremum of an orbit's position
//! is where its velocity is 0. `P(Gamma_l)` is `P(Gamma_r)` of the mirrored problem
//! (`x -> -x`, `d -> -d`), which maps `l` to `r`.
//!
//! Every boundary piece is a level set of `gamma+` with `A = alpha - d` (or of `gamma-`,
//! mirrored), written `Orbit` here:
//! `P(s) = (k + A ln(1 + b (s - beta)/(b beta + A)))/b² - (s - beta)/b`, which with
//! `v = 1 + b s/A` is `k' + (A/b²)(ln v - v)`. Hence:
//!
//! * **Crossings** `P(s) = L` solve `ln v - v = -1 - eps`, `eps = b² (P(0) - L)/A`: the two
//!   real branches of Lambert W ([`crate::lambert`]), the lower one on `[-beta, 0]`, the upper
//!   one beyond 0 (the branch point is a level tangent to the curve at `x2 = 0`).
//! * **Integrals** of `P` have a closed form, written about the midpoint `s_m` of the
//!   interval so that nothing cancels: `int (P - L) ds = Ds (P(s_m) - L) + A v_m'/b³ Q(tau)`,
//!   `v_m' = A + b s_m`, `tau = b Ds/(2 v_m')`, `Q(tau) = int_{-tau}^{tau} ln(1 + t) dt`
//!   (a series for small `tau`).
//!
//! A uniform position with a uniform or point velocity is therefore exact in closed form: the
//! curve is split where it crosses the box edges `x1 = low, high` (at most one crossing per
//! level and monotone piece), the probability is constant (0 or 1) or linear in the curve
//! on each part. Every other combination with a continuous velocity (a normal position or a
//! normal velocity) has no elementary integral; it is integrated by Gauss–Legendre
//! ([`crate::quadrature`]) on pieces where the integrand is analytic, with the a-priori
//! bound of the rule on each: the only singularity of a boundary piece is the logarithm's,
//! at `s = -A/b` (outside the piece, since `A > b beta`), and on the Bernstein ellipse of a
//! piece `|P'| <= (|s_m| + r)/(A + b (s_m - r))` (`r` the ellipse's half-length), which bounds
//! `|Im P|` and the growth of the normal cdf and density there
//! (`|Phi_c(u)| <= 1 + e^{(Im u)²/2}/2`, `<= e^{(Im u)²/2} Phi_c(Re u)` for `Re u >= 0`). A
//! piece is halved until its bound is at most [`TOLERANCE`] times its probability scale.
//! Where a normal position's cdf is within `Phi_c(`[`TAIL`]`)` of 0 or 1 over a whole piece
//! it is taken as that constant, and a normal velocity is kept within `TAIL` standard
//! deviations; both add their exact worst case to the bound. The bound, at most about
//! `1e-14` (0 for the closed forms), is returned with the probabilities ([`Probabilities`]);
//! rounding comes on top, of the order of `1e-16` times the ratio of the coordinates'
//! magnitude to the box's width.

use crate::axis::Axis;
use crate::basin::Basin;
use crate::batch::{BatchInputs, Column, OnInvalid};
use crate::cancel::{Cancel, Ran};
use crate::error::CoreError;
use crate::lambert::{self, Branch};
use crate::quadrature;
use nalgebra::Vector2;
use rayon::prelude::*;
use std::sync::Mutex;

/// Standard deviations of a normal velocity kept on each side of its mean, and the
/// standardized distance beyond which a normal position's survival function is taken as 0
/// or 1. Each adds at most `Phi_c(8.5) = 9.5e-18` to the bound.
pub const TAIL: f64 = 8.5;

/// A quadrature piece is accepted once its a-priori error bound is at most this times its
/// probability scale (its length times the largest density there).
pub const TOLERANCE: f64 = 1e-14;

/// Halvings of a quadrature piece at most (a guard: the bound of a piece accepted there is
/// still counted).
const MAX_DEPTH: u32 = 60;

/// Quadrature pieces per boundary piece at most (a guard, as [`MAX_DEPTH`]).
const MAX_PIECES: usize = 1 << 14;

/// Rows per parallel task.
const CHUNK: usize = 256;

/// Probabilities per row in the output of [`probabilities_into`]: `Gamma_r`, `Gamma_l`, `T`.
pub const OUTPUTS: usize = 3;

/// The distribution of one coordinate of the start.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Law {
    /// Always this value.
    Point(f64),
    /// Uniform on `[low, high]`, `low < high`.
    Uniform {
        /// Lower end.
        low: f64,
        /// Upper end.
        high: f64,
    },
    /// Normal with this mean and standard deviation `std > 0`.
    Normal {
        /// Mean.
        mean: f64,
        /// Standard deviation.
        std: f64,
    },
}

impl Law {
    /// The law of kind `"point"` (`p` the value, `q` unused), `"uniform"` (`p, q` = low,
    /// high) or `"normal"` (`p, q` = mean, standard deviation) of the argument `name`.
    ///
    /// # Errors
    /// An unknown kind, non-finite numbers, `high <= low` (or a width that overflows),
    /// `std <= 0` (or `|mean| + TAIL std` that overflows), naming `name`.
    pub fn new(name: &'static str, kind: &str, p: f64, q: f64) -> Result<Self, CoreError> {
        let finite = |v: f64, what: &str| {
            if v.is_finite() {
                Ok(v)
            } else {
                Err(CoreError::input(
                    name,
                    format!("{what} must be finite, got {v}"),
                ))
            }
        };
        match kind {
            "point" => Ok(Law::Point(finite(p, "the value")?)),
            "uniform" => {
                let (low, high) = (finite(p, "low")?, finite(q, "high")?);
                if high > low && (high - low).is_finite() {
                    Ok(Law::Uniform { low, high })
                } else {
                    Err(CoreError::input(
                        name,
                        format!(
                            "a uniform range needs low < high and a finite width, got low = \
                             {low}, high = {high}"
                        ),
                    ))
                }
            }
            "normal" => {
                let (mean, std) = (finite(p, "the mean")?, finite(q, "the std")?);
                if std <= 0.0 {
                    Err(CoreError::input(
                        name,
                        format!("a normal distribution needs std > 0, got std = {std}"),
                    ))
                } else if !(mean.abs() + TAIL * std).is_finite() {
                    Err(CoreError::input(
                        name,
                        format!(
                            "the mean -+ {TAIL} std (the range integrated) must be finite, got \
                             mean = {mean}, std = {std}"
                        ),
                    ))
                } else {
                    Ok(Law::Normal { mean, std })
                }
            }
            _ => Err(CoreError::input(
                name,
                format!("the kind must be 'point', 'uniform' or 'normal', got {kind:?}"),
            )),
        }
    }

    /// The law of `x - by`; `None` if it is not finite or a uniform range rounds to no width.
    fn shifted(self, by: f64) -> Option<Law> {
        let law = match self {
            Law::Point(x) => Law::Point(x - by),
            Law::Uniform { low, high } => Law::Uniform {
                low: low - by,
                high: high - by,
            },
            Law::Normal { mean, std } => Law::Normal {
                mean: mean - by,
                std,
            },
        };
        match law {
            Law::Point(x) if x.is_finite() => Some(law),
            Law::Uniform { low, high } if low.is_finite() && high.is_finite() && high > low => {
                Some(law)
            }
            Law::Normal { mean, .. } if mean.is_finite() => Some(law),
            _ => None,
        }
    }

    /// The law of `-x`.
    fn mirrored(self) -> Law {
        match self {
            Law::Point(x) => Law::Point(-x),
            Law::Uniform { low, high } => Law::Uniform {
                low: -high,
                high: -low,
            },
            Law::Normal { mean, std } => Law::Normal { mean: -mean, std },
        }
    }
}

/// The basin probabilities of one parameter row.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Probabilities {
    /// `P(Gamma_r)`, `P(Gamma_l)`, `P(T)`, indexed by the [`Basin`] codes.
    pub basins: [f64; 3],
    /// A-priori bound on the quadrature and truncation error of each of the three (0 for the
    /// closed forms); rounding comes on top (module documentation).
    pub bound: f64,
}

/// The basin probabilities of a start with independent coordinates `x1` (error coordinates:
/// position minus target) and `x2`, for `axis` and its `thresholds`
/// (`axis.basin_thresholds()`). Two points give the analytic label ([`Basin::analytic`]) with
/// probability 1. The methods and the bound are those of the module documentation.
pub fn probabilities(axis: &Axis, thresholds: (f64, f64), x1: Law, x2: Law) -> Probabilities {
    if let (Law::Point(p), Law::Point(v)) = (x1, x2) {
        let mut basins = [0.0; 3];
        basins[Basin::analytic_with(axis, thresholds, Vector2::new(p, v)) as usize] = 1.0;
        return Probabilities { basins, bound: 0.0 };
    }
    let (b, beta) = (axis.b(), axis.beta());
    let (a_plus, a_minus) = (axis.alpha() - axis.d(), axis.alpha() + axis.d());
    let right = Side::new(b, beta, a_minus, a_plus, thresholds.0);
    let left = Side::new(b, beta, a_plus, a_minus, -thresholds.1);
    let mut bound = 0.0;
    let r = right.probability(x1, x2, &mut bound).clamp(0.0, 1.0);
    let l = left
        .probability(x1.mirrored(), x2.mirrored(), &mut bound)
        .clamp(0.0, 1.0);
    Probabilities {
        basins: [r, l, (1.0 - r - l).max(0.0)],
        bound,
    }
}

/// Parameter rows: each column a scalar shared by all rows or one value per row.
#[derive(Debug, Clone, Copy)]
pub struct ParamRows<'a> {
    /// `b`, 1/s.
    pub b: Column<'a>,
    /// `alpha`.
    pub alpha: Column<'a>,
    /// `beta`.
    pub beta: Column<'a>,
    /// `d`.
    pub d: Column<'a>,
    /// Target position `xd` (the start laws are absolute positions).
    pub target: Column<'a>,
}

impl ParamRows<'_> {
    fn batch(&self) -> BatchInputs<'_> {
        BatchInputs {
            x1: Column::Scalar(0.0),
            x2: Column::Scalar(0.0),
            b: self.b,
            alpha: self.alpha,
            beta: self.beta,
            d: self.d,
            target: self.target,
        }
    }

    /// Number of rows: the common length of the per-row columns (1 if all are scalars).
    ///
    /// # Errors
    /// Per-row columns of different lengths.
    #[allow(clippy::len_without_is_empty)] // at least one row
    pub fn len(&self) -> Result<usize, CoreError> {
        self.batch().len()
    }
}

/// The basin probabilities of every row of `rows` for starts with absolute laws `x1`, `x2`,
/// in parallel on the current rayon pool: row `i` fills `out[3 i .. 3 i + 3]` ([`OUTPUTS`],
/// in [`Basin`] order) and `valid[i]`. A row outside Theorem 5 (or whose target makes the
/// position law degenerate) is an error ([`OnInvalid::Raise`], the lowest such row) or
/// flagged: NaN probabilities and `valid[i] = false`. `cancel` is polled before every row;
/// the rows that did not run stay NaN and invalid, and the result says which ran.
///
/// # Errors
/// `out` and `valid` not of `3 n` and `n` elements for the `n` rows; columns of different
/// lengths; an invalid row with [`OnInvalid::Raise`], as `invalid input params: row i is
/// invalid: ...`.
pub fn probabilities_into(
    rows: &ParamRows<'_>,
    x1: Law,
    x2: Law,
    out: &mut [f64],
    valid: &mut [bool],
    on_invalid: OnInvalid,
    cancel: &Cancel,
) -> Result<Ran, CoreError> {
    let n = rows.len()?;
    if valid.len() != n || out.len() != OUTPUTS * n {
        return Err(CoreError::input(
            "out",
            format!(
                "{n} rows need {} probabilities and {n} flags, got {} and {}",
                OUTPUTS * n,
                out.len(),
                valid.len()
            ),
        ));
    }
    out.fill(f64::NAN);
    valid.fill(false);
    let inputs = rows.batch();
    let shared = inputs
        .shared_axis()
        .ok()
        .flatten()
        .map(|axis| axis.basin_thresholds());
    let pieces = Mutex::new(Vec::new());
    let first_bad = out
        .par_chunks_mut(OUTPUTS * CHUNK)
        .zip(valid.par_chunks_mut(CHUNK))
        .enumerate()
        .filter_map(|(k, (out, valid))| {
            let first = k * CHUNK;
            let mut bad: Option<(usize, CoreError)> = None;
            let mut ran = 0;
            for (j, (p, ok)) in out
                .chunks_exact_mut(OUTPUTS)
                .zip(valid.iter_mut())
                .enumerate()
            {
                if cancel.is_cancelled() {
                    break;
                }
                ran = j + 1;
                match row(&inputs, shared, x1, x2, first + j) {
                    Ok(probs) => {
                        p.copy_from_slice(&probs.basins);
                        *ok = true;
                    }
                    Err(err) => {
                        bad.get_or_insert((first + j, err));
                    }
                }
            }
            pieces
                .lock()
                .unwrap_or_else(std::sync::PoisonError::into_inner)
                .push(first..first + ran);
            bad
        })
        .min_by_key(|(i, _)| *i);
    match (first_bad, on_invalid) {
        (Some((i, err)), OnInvalid::Raise) => Err(CoreError::input(
            "params",
            format!("row {i} is invalid: {err}"),
        )),
        _ => Ok(Ran::from_pieces(
            pieces
                .into_inner()
                .unwrap_or_else(std::sync::PoisonError::into_inner),
            n,
        )),
    }
}

/// Row `i`: its axis and target, then [`probabilities`].
fn row(
    inputs: &BatchInputs<'_>,
    shared: Option<(f64, f64)>,
    x1: Law,
    x2: Law,
    i: usize,
) -> Result<Probabilities, CoreError> {
    let (axis, _, target) = inputs.sample(i)?;
    let thresholds = shared.unwrap_or_else(|| axis.basin_thresholds());
    let e1 = x1.shifted(target).ok_or_else(|| {
        CoreError::input(
            "x1 - target",
            format!("the position law {x1:?} minus the target {target} degenerates"),
        )
    })?;
    Ok(probabilities(&axis, thresholds, e1, x2))
}

/// `Phi_c(z) = P(Z > z)` of a standard normal.
fn normal_sf(z: f64) -> f64 {
    0.5 * libm::erfc(z * std::f64::consts::FRAC_1_SQRT_2)
}

/// `P(za < Z < zb)` of a standard normal, from the tails (no cancellation), `za <= zb`.
fn normal_mass(za: f64, zb: f64) -> f64 {
    if za >= 0.0 {
        normal_sf(za) - normal_sf(zb)
    } else if zb <= 0.0 {
        normal_sf(-zb) - normal_sf(-za)
    } else {
        1.0 - normal_sf(-za) - normal_sf(zb)
    }
}

/// A level set `gamma+ = level` (with `A = a`) solved for the position `P(s)` at the
/// velocity `s` (module documentation); `gamma-` level sets are mirrored ones ([`Curve`]).
#[derive(Debug, Clone, Copy)]
struct Orbit {
    a: f64,
    b: f64,
    beta: f64,
    level: f64,
    /// `b beta + a`.
    den: f64,
    /// `P(0)`, the largest position.
    top: f64,
}

impl Orbit {
    fn new(a: f64, b: f64, beta: f64, level: f64) -> Self {
        let den = b * beta + a;
        let top = (level + a * (-b * beta / den).ln_1p()) / (b * b) + beta / b;
        Self {
            a,
            b,
            beta,
            level,
            den,
            top,
        }
    }

    fn at(&self, s: f64) -> f64 {
        let u = s - self.beta;
        (self.level + self.a * (self.b * u / self.den).ln_1p()) / (self.b * self.b) - u / self.b
    }

    /// The velocity on `branch` (lower: `s <= 0`, upper: `s >= 0`) where `P(s) = level`;
    /// a level above the top gives the top's velocity 0.
    fn crossing(&self, level: f64, branch: Branch) -> f64 {
        let eps = (self.b * self.b / self.a * (self.top - level)).max(0.0);
        self.a / self.b * lambert::root(eps, branch)
    }

    /// `int_{sa}^{sb} (P(s) - level) ds` in closed form about the midpoint, given
    /// `mid = P((sa + sb)/2)`.
    fn integral(&self, sa: f64, sb: f64, level: f64, mid: f64) -> f64 {
        let (b, a) = (self.b, self.a);
        let ds = sb - sa;
        let vm = a + b * 0.5 * (sa + sb);
        let tau = 0.5 * b * ds / vm;
        ds * (mid - level) + a * vm / (b * b * b) * ln1p_symmetric(tau)
    }

    /// Distance from `s` to the logarithm's singular point `-a/b`.
    fn room(&self, s: f64) -> f64 {
        s + self.a / self.b
    }

    /// Bound on `|P'(s)| = |s|/|a + b s|` over the complex disc `|s - sm| <= r`
    /// (`r < room(sm)`).
    fn slope_bound(&self, sm: f64, r: f64) -> f64 {
        (sm.abs() + r) / (self.a + self.b * (sm - r))
    }
}

/// `Q(tau) = int_{-tau}^{tau} ln(1 + t) dt = (1 + tau) ln(1 + tau) - (1 - tau) ln(1 - tau) -
/// 2 tau` for `0 <= tau < 1`, by its series `-sum_k tau^(2k+1)/(k (2k + 1))` below 0.3.
fn ln1p_symmetric(tau: f64) -> f64 {
    if tau >= 0.3 {
        return (1.0 + tau) * tau.ln_1p() - (1.0 - tau) * (-tau).ln_1p() - 2.0 * tau;
    }
    let t2 = tau * tau;
    let mut power = tau * t2;
    let mut sum = 0.0;
    for k in 1..40 {
        let k = f64::from(k);
        let term = power / (k * (2.0 * k + 1.0));
        sum += term;
        if term <= 1e-17 * sum {
            break;
        }
        power *= t2;
    }
    -sum
}

/// A boundary piece as a position of the velocity `y`: `P(y)`, or `-P(-y)` when `flip`.
#[derive(Debug, Clone, Copy)]
struct Curve {
    orbit: Orbit,
    flip: bool,
}

impl Curve {
    fn s(&self, y: f64) -> f64 {
        if self.flip { -y } else { y }
    }

    fn at(&self, y: f64) -> f64 {
        if self.flip {
            -self.orbit.at(-y)
        } else {
            self.orbit.at(y)
        }
    }

    fn crossing(&self, level: f64, branch: Branch) -> f64 {
        if self.flip {
            -self.orbit.crossing(-level, branch)
        } else {
            self.orbit.crossing(level, branch)
        }
    }

    /// `int_{ya}^{yb} (c(y) - level) dy`, given `mid = c((ya + yb)/2)`.
    fn integral(&self, ya: f64, yb: f64, level: f64, mid: f64) -> f64 {
        if self.flip {
            -self.orbit.integral(-yb, -ya, -level, -mid)
        } else {
            self.orbit.integral(ya, yb, level, mid)
        }
    }
}

/// A monotone part `[lo, hi]` of a curve, whose crossings are on `branch`, and the curve's
/// values `c_lo`, `c_hi` at its ends.
#[derive(Debug, Clone, Copy)]
struct Piece {
    curve: Curve,
    branch: Branch,
    lo: f64,
    hi: f64,
    c_lo: f64,
    c_hi: f64,
}

/// The density of the velocity over the interval integrated.
#[derive(Debug, Clone, Copy)]
enum Density {
    Uniform { inv: f64 },
    Normal { mean: f64, std: f64 },
}

impl Density {
    fn at(&self, y: f64) -> f64 {
        match *self {
            Density::Uniform { inv } => inv,
            Density::Normal { mean, std } => {
                let z = (y - mean) / std;
                (-0.5 * z * z).exp() / (std * (2.0 * std::f64::consts::PI).sqrt())
            }
        }
    }

    fn mass(&self, ya: f64, yb: f64) -> f64 {
        match *self {
            Density::Uniform { inv } => (yb - ya) * inv,
            Density::Normal { mean, std } => normal_mass((ya - mean) / std, (yb - mean) / std),
        }
    }

    /// `(bound of |density| on the ellipse about ym, largest density on its real extent)`.
    fn ellipse_bound(&self, ym: f64, along: f64, across: f64) -> (f64, f64) {
        match *self {
            Density::Uniform { inv } => (inv, inv),
            Density::Normal { mean, std } => {
                let near = ((ym - mean).abs() - along).max(0.0);
                let scale = self.at(mean + near);
                let w = across / std;
                (scale * (0.5 * w * w).exp(), scale)
            }
        }
    }
}

/// The factor of the position law in the integrand of `P(Gamma_r)` where the curve `c`
/// lies inside a uniform range (`Ramp`: `(high - c)/width`) or for a normal one (`Tail`:
/// `Phi_c((c - mean)/std)`).
#[derive(Debug, Clone, Copy)]
enum Weight {
    Ramp { high: f64, width: f64 },
    Tail { mean: f64, std: f64 },
}

impl Weight {
    fn at(&self, c: f64) -> f64 {
        match *self {
            Weight::Ramp { high, width } => (high - c) / width,
            Weight::Tail { mean, std } => normal_sf((c - mean) / std),
        }
    }

    /// Bound of `|weight(c)|` where `|c - cm| <= along` and `|Im c| <= across`.
    fn ellipse_bound(&self, cm: f64, along: f64, across: f64) -> f64 {
        match *self {
            Weight::Ramp { high, width } => ((high - cm).abs() + along) / width,
            Weight::Tail { mean, std } => {
                let v = across / std;
                let grow = (0.5 * v * v).exp();
                let low = (cm - along - mean) / std;
                if low >= 0.0 {
                    grow * normal_sf(low)
                } else {
                    1.0 + 0.5 * grow
                }
            }
        }
    }
}

/// `P(Gamma_r)` for one orientation: the boundary `r(y)` is the mirrored `near` orbit (the
/// `gamma- = 0` level set) for `y <= -beta` and the `far` orbit (`gamma+ = gamma+(0, -beta)`)
/// above.
struct Side {
    near: Curve,
    far: Curve,
    beta: f64,
}

impl Side {
    /// `a_near`, `a_far`: the `A` of the `gamma-` and `gamma+` orbits (`alpha + d` and
    /// `alpha - d` for `Gamma_r`), `threshold` the `gamma+` level.
    fn new(b: f64, beta: f64, a_near: f64, a_far: f64, threshold: f64) -> Self {
        Self {
            near: Curve {
                orbit: Orbit::new(a_near, b, beta, 0.0),
                flip: true,
            },
            far: Curve {
                orbit: Orbit::new(a_far, b, beta, threshold),
                flip: false,
            },
            beta,
        }
    }

    fn start(&self, y: f64) -> f64 {
        if y <= -self.beta {
            self.near.at(y)
        } else {
            self.far.at(y)
        }
    }

    /// The monotone pieces of `r` within `[ylo, yhi]`. At their structural ends the curve's
    /// values are known: both orbits pass through `(0, -beta)`, and the far one peaks at
    /// `x2 = 0`.
    fn pieces(&self, ylo: f64, yhi: f64) -> impl Iterator<Item = Piece> {
        let (beta, top) = (self.beta, self.far.orbit.top);
        let inf = f64::INFINITY;
        [
            (self.near, Branch::Upper, (-inf, f64::NAN), (-beta, 0.0)),
            (self.far, Branch::Lower, (-beta, 0.0), (0.0, top)),
            (self.far, Branch::Upper, (0.0, top), (inf, f64::NAN)),
        ]
        .into_iter()
        .filter_map(move |(curve, branch, (lo, c_lo), (hi, c_hi))| {
            let end = |y: f64, bound: f64, known: f64| {
                if y == bound { known } else { curve.at(y) }
            };
            let (a, b) = (lo.max(ylo), hi.min(yhi));
            (a < b).then(|| Piece {
                curve,
                branch,
                lo: a,
                hi: b,
                c_lo: end(a, lo, c_lo),
                c_hi: end(b, hi, c_hi),
            })
        })
    }

    fn probability(&self, x1: Law, x2: Law, bound: &mut f64) -> f64 {
        match x2 {
            Law::Point(y) => survival(x1, self.start(y)),
            Law::Uniform { low, high } => {
                let density = Density::Uniform {
                    inv: 1.0 / (high - low),
                };
                self.over(x1, density, low, high, bound)
            }
            Law::Normal { mean, std } => {
                *bound += 2.0 * normal_sf(TAIL);
                let density = Density::Normal { mean, std };
                self.over(x1, density, mean - TAIL * std, mean + TAIL * std, bound)
            }
        }
    }

    /// `int_{ylo}^{yhi} density(y) S1(r(y)) dy`.
    fn over(&self, x1: Law, density: Density, ylo: f64, yhi: f64, bound: &mut f64) -> f64 {
        let mut total = 0.0;
        for piece in self.pieces(ylo, yhi) {
            total += match x1 {
                Law::Normal { mean, std } => quad(
                    piece.curve,
                    (piece.lo, piece.c_lo),
                    (piece.hi, piece.c_hi),
                    Weight::Tail { mean, std },
                    density,
                    bound,
                ),
                Law::Point(x) => steps(&piece, [x, x], |u, v, c| {
                    if c <= x { density.mass(u, v) } else { 0.0 }
                }),
                Law::Uniform { low, high } => {
                    let width = high - low;
                    steps(&piece, [low, high], |u, v, c| {
                        if c <= low {
                            density.mass(u, v)
                        } else if c >= high {
                            0.0
                        } else {
                            match density {
                                Density::Uniform { inv } => {
                                    -inv / width * piece.curve.integral(u, v, high, c)
                                }
                                Density::Normal { .. } => {
                                    let weight = Weight::Ramp { high, width };
                                    let ends = ((u, piece.curve.at(u)), (v, piece.curve.at(v)));
                                    quad(piece.curve, ends.0, ends.1, weight, density, bound)
                                }
                            }
                        }
                    })
                }
            };
        }
        total
    }
}

/// `S1(t) = P(x1 >= t)`.
fn survival(x1: Law, t: f64) -> f64 {
    match x1 {
        Law::Point(x) => f64::from(u8::from(x >= t)),
        Law::Uniform { low, high } => ((high - t) / (high - low)).clamp(0.0, 1.0),
        Law::Normal { mean, std } => normal_sf((t - mean) / std),
    }
}

/// The sum of `part(u, v, c)` over the parts `[u, v]` of `piece` between the crossings of
/// the curve with `levels`, `c` the curve at the part's midpoint.
fn steps(piece: &Piece, levels: [f64; 2], mut part: impl FnMut(f64, f64, f64) -> f64) -> f64 {
    let (ya, yb) = (piece.lo, piece.hi);
    let (cmin, cmax) = (piece.c_lo.min(piece.c_hi), piece.c_lo.max(piece.c_hi));
    let mut cuts = [ya, yb, yb, yb];
    let mut n = 1;
    for (k, &level) in levels.iter().enumerate() {
        if k == 1 && level == levels[0] {
            break;
        }
        if cmin < level && level < cmax {
            cuts[n] = piece.curve.crossing(level, piece.branch).clamp(ya, yb);
            n += 1;
        }
    }
    cuts[n] = yb;
    cuts[1..n].sort_by(f64::total_cmp);
    let mut total = 0.0;
    for w in cuts[..=n].windows(2) {
        let (u, v) = (w[0], w[1]);
        if v > u {
            total += part(u, v, piece.curve.at(0.5 * (u + v)));
        }
    }
    total
}

/// `int_{ya}^{yb} density(y) weight(curve(y)) dy` by Gauss–Legendre on halved pieces until
/// each meets its a-priori bound (module documentation), which is added to `bound`; the ends
/// are given with the curve's values there, `(ya, c(ya))` and `(yb, c(yb))`.
fn quad(
    curve: Curve,
    (ya, ca): (f64, f64),
    (yb, cb): (f64, f64),
    weight: Weight,
    density: Density,
    bound: &mut f64,
) -> f64 {
    // Depth-first: a halving pops one piece and pushes two, so at most MAX_DEPTH + 1 wait.
    let mut stack = [(0.0, 0.0, 0.0, 0.0, 0u32); MAX_DEPTH as usize + 2];
    stack[0] = (ya, yb, ca, cb, 0);
    let mut len = 1;
    let mut total = 0.0;
    let mut count = 0;
    while len > 0 {
        len -= 1;
        let (a, b, ca, cb, depth) = stack[len];
        let (ym, h) = (0.5 * (a + b), 0.5 * (b - a));
        if h <= 0.0 {
            continue;
        }
        count += 1;
        if let Weight::Tail { mean, std } = weight {
            // The curve is monotone: its range on [a, b] is that of its ends.
            let (lo, hi) = ((ca.min(cb) - mean) / std, (ca.max(cb) - mean) / std);
            if lo >= TAIL {
                *bound += normal_sf(lo) * density.mass(a, b);
                continue;
            }
            if hi <= -TAIL {
                let mass = density.mass(a, b);
                total += mass;
                *bound += normal_sf(-hi) * mass;
                continue;
            }
        }
        let cm = curve.at(ym);
        let forced = depth >= MAX_DEPTH || count >= MAX_PIECES;
        let (along, across) = quadrature::ellipse(h);
        let sm = curve.s(ym);
        let err = if curve.orbit.room(sm) >= 2.0 * along {
            let slope = curve.orbit.slope_bound(sm, along);
            let mw = weight.ellipse_bound(cm, slope * along, slope * across);
            let (md, scale) = density.ellipse_bound(ym, along, across);
            let e = h * quadrature::ERROR_FACTOR * mw * md;
            (e <= TOLERANCE * scale * h || forced).then_some(e)
        } else {
            forced.then_some(f64::INFINITY)
        };
        if let Some(e) = err {
            *bound += e;
            total += quadrature::integrate(ym, h, |y| density.at(y) * weight.at(curve.at(y)));
        } else {
            stack[len] = (a, ym, ca, cm, depth + 1);
            stack[len + 1] = (ym, b, cm, cb, depth + 1);
            len += 2;
        }
    }
    total
}

//! Mechanical models `M(q) q'' + C(q, q') q' + g(q) + f(q') = tau` (SPEC §1), the trait and the
//! built-in plants: the Cartesian robot of the paper's eq. (31), a planar two-link arm with a
//! dialable coupling, and the torsional plant of Example 9; [`same_model`] says whether two
//! models are the same (a nominal model that is the plant: a perfect model).

use super::dof::{Dof, by_dof};
use crate::error::CoreError;
use nalgebra::{DMatrix, DVector};

/// A fully actuated n-DOF mechanism `M(q) q'' + C(q, q') q' + g(q) + f(q') = tau`.
///
/// A model writes its terms in place (`*_into`, into the closed loop's storage, reused by every
/// evaluation of a run); the allocating forms ([`Model::inertia`], ...) are provided on top of
/// them. `M` must be symmetric positive definite at every evaluated state (checked by
/// [`check_inertia`]); the methods are fallible so that user-defined models (e.g. Python
/// callables) can report their own errors.
pub trait Model: Send + Sync {
    /// Number of degrees of freedom `n`.
    fn dof(&self) -> usize;
    /// Inertia matrix `M(q)`, (n, n), written into `out` (whatever shape `out` has: a model
    /// may resize it; the caller checks the shape).
    ///
    /// # Errors
    /// Model-specific (a user callable that fails or returns the wrong shape).
    fn inertia_into(&self, q: &DVector<f64>, out: &mut DMatrix<f64>) -> Result<(), CoreError>;
    /// Coriolis and centrifugal matrix `C(q, q')`, (n, n), written into `out` (as
    /// [`Model::inertia_into`]).
    ///
    /// # Errors
    /// Model-specific.
    fn coriolis_into(
        &self,
        q: &DVector<f64>,
        dq: &DVector<f64>,
        out: &mut DMatrix<f64>,
    ) -> Result<(), CoreError>;
    /// Gravity vector `g(q)`, (n,), written into `out` (as [`Model::inertia_into`]).
    ///
    /// # Errors
    /// Model-specific.
    fn gravity_into(&self, q: &DVector<f64>, out: &mut DVector<f64>) -> Result<(), CoreError>;
    /// Physical viscous friction force `f(q')`, (n,), written into `out` (as
    /// [`Model::inertia_into`]). The default writes zeros: no friction.
    ///
    /// # Errors
    /// Model-specific.
    fn friction_into(&self, dq: &DVector<f64>, out: &mut DVector<f64>) -> Result<(), CoreError> {
        sized(out, dq.len()).fill(0.0);
        Ok(())
    }

    /// [`Model::inertia_into`] into a fresh `(n, n)` matrix.
    ///
    /// # Errors
    /// As [`Model::inertia_into`].
    fn inertia(&self, q: &DVector<f64>) -> Result<DMatrix<f64>, CoreError> {
        new_matrix(self.dof(), |m| self.inertia_into(q, m))
    }
    /// [`Model::coriolis_into`] into a fresh `(n, n)` matrix.
    ///
    /// # Errors
    /// As [`Model::coriolis_into`].
    fn coriolis(&self, q: &DVector<f64>, dq: &DVector<f64>) -> Result<DMatrix<f64>, CoreError> {
        new_matrix(self.dof(), |m| self.coriolis_into(q, dq, m))
    }
    /// [`Model::gravity_into`] into a fresh `(n,)` vector.
    ///
    /// # Errors
    /// As [`Model::gravity_into`].
    fn gravity(&self, q: &DVector<f64>) -> Result<DVector<f64>, CoreError> {
        new_vector(self.dof(), |v| self.gravity_into(q, v))
    }
    /// [`Model::friction_into`] into a fresh vector of the length of `dq`.
    ///
    /// # Errors
    /// As [`Model::friction_into`].
    fn friction(&self, dq: &DVector<f64>) -> Result<DVector<f64>, CoreError> {
        new_vector(dq.len(), |v| self.friction_into(dq, v))
    }
    /// `true` when `M`, `C` and `g` do not depend on the state: the same values at every
    /// `(q, q')` (the friction `f(q')` may). The closed loop then evaluates and checks them
    /// once per run ([`super::ClosedLoop::affine_into`]). Default `false` (evaluated at
    /// every state).
    fn constant_terms(&self) -> bool {
        false
    }
    /// `true` when the friction `f(q')` does not depend on `q'` (evaluated and checked once
    /// per run, as [`Model::constant_terms`]). Default `false`.
    fn constant_friction(&self) -> bool {
        false
    }
    /// The built-in model this is, by value; `None` (the default) for any other model. Two
    /// models with equal values are the same model ([`same_model`]).
    fn builtin(&self) -> Option<Builtin> {
        None
    }
}

/// A built-in model by value, compared by the numbers its terms are computed from (equal
/// values: equal outputs at every state); what [`same_model`] compares.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Builtin {
    /// [`CartesianRobot`].
    Cartesian(CartesianRobot),
    /// [`TwoLinkArm`].
    TwoLinkArm(TwoLinkArm),
    /// [`Torsional`].
    Torsional(Torsional),
}

/// `true` when `a` and `b` are the same model: the same object (one that is not zero-sized:
/// distinct zero-sized values may share an address), or equal built-in models
/// ([`Model::builtin`]: the same kind with equal numbers, so equal outputs at every state).
/// A closed loop whose nominal model is the plant (a perfect model) evaluates it once.
pub fn same_model(a: &dyn Model, b: &dyn Model) -> bool {
    let same_object = std::mem::size_of_val(a) > 0
        && std::ptr::addr_eq(std::ptr::from_ref(a), std::ptr::from_ref(b));
    same_object || a.builtin().is_some_and(|x| b.builtin() == Some(x))
}

/// A fresh `(n, n)` matrix written by `into` (the allocating form of an in-place method).
fn new_matrix(
    n: usize,
    into: impl FnOnce(&mut DMatrix<f64>) -> Result<(), CoreError>,
) -> Result<DMatrix<f64>, CoreError> {
    let mut m = DMatrix::zeros(n, n);
    into(&mut m)?;
    Ok(m)
}

/// [`new_matrix`] for an `(n,)` vector.
fn new_vector(
    n: usize,
    into: impl FnOnce(&mut DVector<f64>) -> Result<(), CoreError>,
) -> Result<DVector<f64>, CoreError> {
    let mut v = DVector::zeros(n);
    into(&mut v)?;
    Ok(v)
}

/// `out` as an `(n, n)` matrix (reallocated only when its shape differs).
fn shaped(out: &mut DMatrix<f64>, n: usize) -> &mut DMatrix<f64> {
    if out.shape() != (n, n) {
        *out = DMatrix::zeros(n, n);
    }
    out
}

/// `out` as an `(n,)` vector (reallocated only when its length differs).
fn sized(out: &mut DVector<f64>, n: usize) -> &mut DVector<f64> {
    if out.len() != n {
        *out = DVector::zeros(n);
    }
    out
}

fn positive(name: &'static str, value: f64) -> Result<f64, CoreError> {
    if value.is_finite() && value > 0.0 {
        Ok(value)
    } else {
        Err(CoreError::param(
            name,
            format!("must be finite and > 0, got {value}"),
        ))
    }
}

fn non_negative(name: &'static str, value: f64) -> Result<f64, CoreError> {
    if value.is_finite() && value >= 0.0 {
        Ok(value)
    } else {
        Err(CoreError::param(
            name,
            format!("must be finite and >= 0, got {value}"),
        ))
    }
}

/// Checks an evaluated inertia matrix: shape (n, n), finite, symmetric (to a relative 1e-12) and
/// positive definite (its Cholesky factorization exists). Returns the factorization.
///
/// # Errors
/// [`CoreError::InvalidInput`] named `inertia`, stating the rule broken and the state `q`.
pub fn check_inertia(
    m: DMatrix<f64>,
    n: usize,
    q: &DVector<f64>,
) -> Result<nalgebra::Cholesky<f64, nalgebra::Dyn>, CoreError> {
    check_inertia_entries(&m, n, q)?;
    m.cholesky().ok_or_else(|| not_positive_definite(q))
}

/// The checks of [`check_inertia`] before the factorization: shape, finite, symmetric.
fn check_inertia_entries(m: &DMatrix<f64>, n: usize, q: &DVector<f64>) -> Result<(), CoreError> {
    let at = || format!("at q = {:?}", q.as_slice());
    if m.shape() != (n, n) {
        return Err(CoreError::input(
            "inertia",
            format!("M(q) must be {n}x{n}, got {:?} {}", m.shape(), at()),
        ));
    }
    by_dof!(n, |d| check_entries_with(d, m.as_slice(), q))
}

/// The finite and symmetric checks of [`check_inertia_entries`] of the `(n, n)` entries `e`
/// (shape checked), the loops bounded by `dim`.
#[inline]
fn check_entries_with<D: Dof>(dim: D, e: &[f64], q: &DVector<f64>) -> Result<(), CoreError> {
    let at = || format!("at q = {:?}", q.as_slice());
    let n = dim.get();
    // Column-major: `M_ij` at `i + j n`.
    let e = &e[..n * n];
    if e.iter().any(|v| !v.is_finite()) {
        return Err(CoreError::input(
            "inertia",
            format!("M(q) must be finite {}", at()),
        ));
    }
    // `max |M_ij|` (finite entries: the order of the maxima does not matter).
    let scale = e.iter().fold(0.0f64, |acc, v| acc.max(v.abs()));
    // `max |M - M^T|`, without building the transpose.
    let mut asymmetry = 0.0f64;
    for i in 0..n {
        for j in 0..i {
            asymmetry = asymmetry.max((e[i + j * n] - e[j + i * n]).abs());
        }
    }
    if asymmetry > 1e-12 * scale {
        return Err(CoreError::input(
            "inertia",
            format!("M(q) must be symmetric {}", at()),
        ));
    }
    Ok(())
}

fn not_positive_definite(q: &DVector<f64>) -> CoreError {
    CoreError::input(
        "inertia",
        format!(
            "M(q) must be positive definite (its Cholesky factorization fails) at q = {:?}",
            q.as_slice()
        ),
    )
}

/// [`check_inertia`] without allocating: checks `m` and writes its Cholesky factor `L`
/// (`M = L L^T`) into the lower triangle of `factor` (same shape as `m`, its upper triangle
/// left as it was), for [`cholesky_solve`].
///
/// # Errors
/// As [`check_inertia`].
pub fn check_inertia_into(
    m: &DMatrix<f64>,
    n: usize,
    q: &DVector<f64>,
    factor: &mut DMatrix<f64>,
) -> Result<(), CoreError> {
    check_inertia_entries(m, n, q)?;
    let l = shaped(factor, n).as_mut_slice();
    if by_dof!(n, |d| factor_into(d, m.as_slice(), l)) {
        Ok(())
    } else {
        Err(not_positive_definite(q))
    }
}

/// The Cholesky factor of the `(n, n)` matrix `m` into `l` (column-major slices: `(i, j)` at
/// `i + j n`), the loops bounded by `dim` (the same operations for every [`Dof`]); `false`
/// when a pivot is not positive (`m` not positive definite).
#[inline]
fn factor_into<D: Dof>(dim: D, m: &[f64], l: &mut [f64]) -> bool {
    let n = dim.get();
    let (m, l) = (&m[..n * n], &mut l[..n * n]);
    for j in 0..n {
        let mut d = m[j + j * n];
        for k in 0..j {
            d -= l[j + k * n] * l[j + k * n];
        }
        if d.is_nan() || d <= 0.0 {
            return false;
        }
        let d = d.sqrt();
        l[j + j * n] = d;
        for i in j + 1..n {
            let mut v = m[i + j * n];
            for k in 0..j {
                v -= l[i + k * n] * l[j + k * n];
            }
            l[i + j * n] = v / d;
        }
    }
    true
}

/// [`cholesky_solve`] of every column of `x` at once (each column the same operations, the
/// columns interleaved so that their divisions overlap).
pub fn cholesky_solve_columns(l: &DMatrix<f64>, x: &mut DMatrix<f64>) {
    let (n, m) = x.shape();
    let r = l.nrows();
    if r == n {
        by_dof!(n, |d| solve_columns_with(
            d,
            m,
            d.get(),
            l.as_slice(),
            x.as_mut_slice()
        ));
    } else {
        solve_columns_with(n, m, r, l.as_slice(), x.as_mut_slice());
    }
}

/// [`cholesky_solve_columns`] of the `m` columns of `x` (`n` rows, `n` bounded by `dim`) with
/// the factor `l` of `r` rows (column-major slices: `L_ik` at `i + k r`, `x_ic` at `i + c n`).
#[inline]
fn solve_columns_with<D: Dof>(dim: D, m: usize, r: usize, l: &[f64], x: &mut [f64]) {
    let n = dim.get();
    for i in 0..n {
        let d = l[i + i * r];
        for c in 0..m {
            let col = &mut x[c * n..(c + 1) * n];
            let mut v = col[i];
            for k in 0..i {
                v -= l[i + k * r] * col[k];
            }
            col[i] = v / d;
        }
    }
    for i in (0..n).rev() {
        let d = l[i + i * r];
        for c in 0..m {
            let col = &mut x[c * n..(c + 1) * n];
            let mut dot = 0.0;
            for k in i + 1..n {
                dot += l[k + i * r] * col[k];
            }
            col[i] = (col[i] - dot) / d;
        }
    }
}

/// Solves `L L^T x = b` in place (`b` becomes `x`) with the factor of [`check_inertia_into`].
pub fn cholesky_solve(l: &DMatrix<f64>, b: &mut [f64]) {
    let n = b.len();
    debug_assert!(
        l.nrows() >= n && l.ncols() >= n,
        "factor smaller than the system"
    );
    // Column-major: `L_ik` at `i + k r` with `r` rows.
    let r = l.nrows();
    let l = l.as_slice();
    for i in 0..n {
        let mut v = b[i];
        for k in 0..i {
            v -= l[i + k * r] * b[k];
        }
        b[i] = v / l[i + i * r];
    }
    for i in (0..n).rev() {
        let mut dot = 0.0;
        for k in i + 1..n {
            dot += l[k + i * r] * b[k];
        }
        b[i] = (b[i] - dot) / l[i + i * r];
    }
}

/// The 3-DOF Cartesian robot of the paper's eq. (31), z vertical:
/// `M = diag(m1 + m2 + m3, m2 + m3, m3)`, `C = 0`, `g(q) = (0, 0, m3 g)`.
///
/// Masses in kg, `g` in m/s². SPEC §5 defaults: 16.18, 14.562, 12.944, 9.81.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CartesianRobot {
    m1: f64,
    m2: f64,
    m3: f64,
    g: f64,
}

impl CartesianRobot {
    /// The masses of SPEC §5 Example 8 and `g = 9.81`.
    pub const PAPER: (f64, f64, f64, f64) = (16.18, 14.562, 12.944, 9.81);

    /// Validated robot.
    ///
    /// # Errors
    /// A mass not finite and > 0, or `g` not finite and >= 0.
    pub fn new(m1: f64, m2: f64, m3: f64, g: f64) -> Result<Self, CoreError> {
        Ok(Self {
            m1: positive("m1", m1)?,
            m2: positive("m2", m2)?,
            m3: positive("m3", m3)?,
            g: non_negative("g", g)?,
        })
    }

    /// Effective masses of the three axes `(m1 + m2 + m3, m2 + m3, m3)`, kg.
    pub fn effective_masses(&self) -> [f64; 3] {
        [self.m1 + self.m2 + self.m3, self.m2 + self.m3, self.m3]
    }

    /// The gravity force on axis 3, `m3 g`, N.
    pub fn weight(&self) -> f64 {
        self.m3 * self.g
    }
}

impl Model for CartesianRobot {
    fn dof(&self) -> usize {
        3
    }
    fn builtin(&self) -> Option<Builtin> {
        Some(Builtin::Cartesian(*self))
    }
    /// `M = diag(m1 + m2 + m3, m2 + m3, m3)`, `C = 0`, `g = (0, 0, m3 g)`: constant.
    fn constant_terms(&self) -> bool {
        true
    }
    /// No friction: `f = 0`.
    fn constant_friction(&self) -> bool {
        true
    }
    fn inertia_into(&self, _q: &DVector<f64>, out: &mut DMatrix<f64>) -> Result<(), CoreError> {
        let out = shaped(out, 3);
        out.fill(0.0);
        for (i, m) in self.effective_masses().into_iter().enumerate() {
            out[(i, i)] = m;
        }
        Ok(())
    }
    fn coriolis_into(
        &self,
        _q: &DVector<f64>,
        _dq: &DVector<f64>,
        out: &mut DMatrix<f64>,
    ) -> Result<(), CoreError> {
        shaped(out, 3).fill(0.0);
        Ok(())
    }
    fn gravity_into(&self, _q: &DVector<f64>, out: &mut DVector<f64>) -> Result<(), CoreError> {
        sized(out, 3).copy_from_slice(&[0.0, 0.0, self.weight()]);
        Ok(())
    }
    fn friction_into(&self, _dq: &DVector<f64>, out: &mut DVector<f64>) -> Result<(), CoreError> {
        sized(out, 3).fill(0.0);
        Ok(())
    }
}

/// A planar two-link arm (revolute joints, link masses at their centres) with a coupling scale
/// `epsilon`:
///
/// `M = [[a + 2 eps h cos q2, eps (d + h cos q2)], [eps (d + h cos q2), d]]`,
/// `C = eps h sin q2 [[-q2', -(q1' + q2')], [q1', 0]]`,
/// `g = g0 [(m1 lc1 + m2 l1) cos q1 + eps m2 lc2 cos(q1 + q2), eps m2 lc2 cos(q1 + q2)]`,
///
/// with `a = I1 + I2 + m1 lc1² + m2 (l1² + lc2²)`, `d = I2 + m2 lc2²`, `h = m2 l1 lc2`
/// (`eps = 1`: the textbook arm; `eps = 0`: two decoupled joints with inertias `a`, `d`).
/// `C` is the Christoffel form of the scaled `M`, so `M' - 2C` stays skew-symmetric for any
/// `eps`. `g0 = 0` is the horizontal plane. `M` is positive definite iff
/// `(a + 2 eps h cos q2) d > eps² (d + h cos q2)²`; this is checked at every evaluation (once per
/// run when the terms are constant, [`Model::constant_terms`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TwoLinkArm {
    a: f64,
    d: f64,
    h: f64,
    gq1: f64,
    gq12: f64,
    epsilon: f64,
}

impl TwoLinkArm {
    /// Validated arm: masses kg, lengths m (`lc_i` the distance of link i's centre from its
    /// joint), inertias about the centres kg m², `g0` m/s² (0 in the horizontal plane).
    ///
    /// # Errors
    /// A mass or length not finite and > 0, an inertia, `g0` or `epsilon` not finite and >= 0.
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        m: [f64; 2],
        l1: f64,
        lc: [f64; 2],
        inertia: [f64; 2],
        g0: f64,
        epsilon: f64,
    ) -> Result<Self, CoreError> {
        let m1 = positive("m1", m[0])?;
        let m2 = positive("m2", m[1])?;
        let l1 = positive("l1", l1)?;
        let lc1 = positive("lc1", lc[0])?;
        let lc2 = positive("lc2", lc[1])?;
        let i1 = non_negative("i1", inertia[0])?;
        let i2 = non_negative("i2", inertia[1])?;
        let g0 = non_negative("g0", g0)?;
        let epsilon = non_negative("epsilon", epsilon)?;
        Ok(Self {
            a: i1 + i2 + m1 * lc1 * lc1 + m2 * (l1 * l1 + lc2 * lc2),
            d: i2 + m2 * lc2 * lc2,
            h: m2 * l1 * lc2,
            gq1: g0 * (m1 * lc1 + m2 * l1),
            gq12: g0 * m2 * lc2,
            epsilon,
        })
    }

    /// The same arm with another coupling scale (`0`: the decoupled nominal `diag(a, d)`).
    #[must_use]
    pub fn with_epsilon(mut self, epsilon: f64) -> Self {
        self.epsilon = epsilon;
        self
    }

    /// The coupling scale `eps`.
    pub fn epsilon(&self) -> f64 {
        self.epsilon
    }

    /// `g0 = 0`: the arm in the horizontal plane.
    fn weightless(&self) -> bool {
        self.gq1 == 0.0 && self.gq12 == 0.0
    }
}

impl Model for TwoLinkArm {
    fn dof(&self) -> usize {
        2
    }
    fn builtin(&self) -> Option<Builtin> {
        Some(Builtin::TwoLinkArm(*self))
    }
    /// Decoupled (`eps = 0`) in the horizontal plane (`g0 = 0`): `M = diag(a, d)`, `C = 0`,
    /// `g = 0` at every state.
    fn constant_terms(&self) -> bool {
        self.epsilon == 0.0 && self.weightless()
    }
    /// No friction: `f = 0`.
    fn constant_friction(&self) -> bool {
        true
    }
    fn inertia_into(&self, q: &DVector<f64>, out: &mut DMatrix<f64>) -> Result<(), CoreError> {
        let c2 = q[1].cos();
        let e = self.epsilon;
        let off = e * (self.d + self.h * c2);
        let out = shaped(out, 2);
        out[(0, 0)] = self.a + 2.0 * e * self.h * c2;
        out[(0, 1)] = off;
        out[(1, 0)] = off;
        out[(1, 1)] = self.d;
        Ok(())
    }
    fn coriolis_into(
        &self,
        q: &DVector<f64>,
        dq: &DVector<f64>,
        out: &mut DMatrix<f64>,
    ) -> Result<(), CoreError> {
        let k = self.epsilon * self.h * q[1].sin();
        let out = shaped(out, 2);
        out[(0, 0)] = -k * dq[1];
        out[(0, 1)] = -k * (dq[0] + dq[1]);
        out[(1, 0)] = k * dq[0];
        out[(1, 1)] = 0.0;
        Ok(())
    }
    /// `g = 0` in the horizontal plane (`g0 = 0`, no cosine evaluated).
    fn gravity_into(&self, q: &DVector<f64>, out: &mut DVector<f64>) -> Result<(), CoreError> {
        if self.weightless() {
            sized(out, 2).fill(0.0);
            return Ok(());
        }
        let g12 = self.epsilon * self.gq12 * (q[0] + q[1]).cos();
        sized(out, 2).copy_from_slice(&[self.gq1 * q[0].cos() + g12, g12]);
        Ok(())
    }
    fn friction_into(&self, _dq: &DVector<f64>, out: &mut DVector<f64>) -> Result<(), CoreError> {
        sized(out, 2).fill(0.0);
        Ok(())
    }
}

/// The torsional plant of SPEC §5 Example 9 (1 DOF): `J q'' + b^ q' = tau`, i.e. `M = [J]`,
/// `C = 0`, `g = 0`, physical viscous friction `f(q') = b^ q'`. Units kg m², N m s/rad.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Torsional {
    inertia: f64,
    damping: f64,
}

impl Torsional {
    /// Example 9's ECP 220 values `J = 0.0206`, `b^ = 0.05`.
    pub const PAPER: (f64, f64) = (0.0206, 0.05);

    /// Validated plant.
    ///
    /// # Errors
    /// `inertia` not finite and > 0, or `damping` not finite and >= 0.
    pub fn new(inertia: f64, damping: f64) -> Result<Self, CoreError> {
        Ok(Self {
            inertia: positive("inertia", inertia)?,
            damping: non_negative("damping", damping)?,
        })
    }

    /// `J`, kg m².
    pub fn inertia_value(&self) -> f64 {
        self.inertia
    }

    /// `b^`, N m s/rad.
    pub fn damping(&self) -> f64 {
        self.damping
    }
}

impl Model for Torsional {
    fn dof(&self) -> usize {
        1
    }
    fn builtin(&self) -> Option<Builtin> {
        Some(Builtin::Torsional(*self))
    }
    /// `M = J`, `C = 0`, `g = 0`: constant (the damping is the friction).
    fn constant_terms(&self) -> bool {
        true
    }
    fn inertia_into(&self, _q: &DVector<f64>, out: &mut DMatrix<f64>) -> Result<(), CoreError> {
        shaped(out, 1)[(0, 0)] = self.inertia;
        Ok(())
    }
    fn coriolis_into(
        &self,
        _q: &DVector<f64>,
        _dq: &DVector<f64>,
        out: &mut DMatrix<f64>,
    ) -> Result<(), CoreError> {
        shaped(out, 1)[(0, 0)] = 0.0;
        Ok(())
    }
    fn gravity_into(&self, _q: &DVector<f64>, out: &mut DVector<f64>) -> Result<(), CoreError> {
        sized(out, 1)[0] = 0.0;
        Ok(())
    }
    fn friction_into(&self, dq: &DVector<f64>, out: &mut DVector<f64>) -> Result<(), CoreError> {
        sized(out, 1)[0] = dq[0] * self.damping;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The arm's terms are declared constant only when they are: decoupled and weightless;
    /// its outputs at two states then agree (up to the sign of a zero).
    #[test]
    fn arm_terms_are_constant_only_decoupled_in_the_plane() {
        let arm = |g0: f64, eps: f64| {
            TwoLinkArm::new([1.0, 0.8], 0.5, [0.25, 0.2], [0.02, 0.01], g0, eps).unwrap()
        };
        let flags: Vec<bool> = [(0.0, 0.0), (0.0, 0.1), (9.81, 0.0), (9.81, 1.0)]
            .iter()
            .map(|&(g0, eps)| arm(g0, eps).constant_terms())
            .collect();
        assert_eq!(flags, [true, false, false, false]);
        assert!(arm(9.81, 1.0).constant_friction());
        let flat = arm(0.0, 0.0);
        let (qa, qb) = (
            DVector::from_row_slice(&[0.3, 0.7]),
            DVector::from_row_slice(&[-2.0, 2.9]),
        );
        let dq = DVector::from_row_slice(&[0.4, -1.1]);
        assert_eq!(flat.inertia(&qa).unwrap(), flat.inertia(&qb).unwrap());
        assert_eq!(flat.coriolis(&qa, &dq).unwrap().amax(), 0.0);
        assert_eq!(flat.gravity(&qb).unwrap().amax(), 0.0);
        // With gravity the cosines are evaluated.
        let g = arm(9.81, 0.0).gravity(&qa).unwrap();
        assert!((g[0] - 9.81 * (0.25 + 0.8 * 0.5) * 0.3f64.cos()).abs() < 1e-12);
    }

    #[test]
    fn arm_inertia_is_spd_and_coriolis_is_christoffel() {
        let arm = TwoLinkArm::new([1.0, 0.8], 0.5, [0.25, 0.2], [0.02, 0.01], 9.81, 1.0).unwrap();
        let q = DVector::from_row_slice(&[0.3, 0.7]);
        let dq = DVector::from_row_slice(&[0.4, -1.1]);
        let m = arm.inertia(&q).unwrap();
        assert!(check_inertia(m.clone(), 2, &q).is_ok());
        // M' - 2C is skew-symmetric, with M' = dM/dq2 * q2' (finite difference).
        let h = 1e-6;
        let qp = DVector::from_row_slice(&[0.3, 0.7 + h]);
        let qm = DVector::from_row_slice(&[0.3, 0.7 - h]);
        let mdot = (arm.inertia(&qp).unwrap() - arm.inertia(&qm).unwrap()) / (2.0 * h) * dq[1];
        let n = mdot - arm.coriolis(&q, &dq).unwrap() * 2.0;
        assert!((&n + n.transpose()).amax() < 1e-8);
        let flat = arm.with_epsilon(0.0);
        let m0 = flat.inertia(&q).unwrap();
        assert_eq!(m0[(0, 1)], 0.0);
        assert_eq!(flat.coriolis(&q, &dq).unwrap().amax(), 0.0);
    }

    #[test]
    fn inertia_checks_name_the_rule_and_state() {
        let q = DVector::from_row_slice(&[1.0, 2.0]);
        let msg = |m: DMatrix<f64>| check_inertia(m, 2, &q).unwrap_err().to_string();
        assert!(msg(DMatrix::identity(3, 3)).contains("must be 2x2"));
        assert!(
            msg(DMatrix::from_row_slice(2, 2, &[1.0, 2.0, 2.0, 1.0])).contains("positive definite")
        );
        assert!(msg(DMatrix::from_row_slice(2, 2, &[1.0, 0.1, 0.0, 1.0])).contains("symmetric"));
        assert!(msg(DMatrix::from_element(2, 2, f64::NAN)).contains("finite"));
        assert!(msg(DMatrix::from_row_slice(2, 2, &[1.0, 2.0, 2.0, 1.0])).contains("[1.0, 2.0]"));
        assert!(CartesianRobot::new(1.0, -1.0, 1.0, 9.81).is_err());
        assert!(Torsional::new(0.0, 0.1).is_err());
    }

    /// A user model: the identity inertia, no other term (not zero-sized).
    struct Unit(usize);

    impl Model for Unit {
        fn dof(&self) -> usize {
            self.0
        }
        fn inertia_into(&self, _q: &DVector<f64>, out: &mut DMatrix<f64>) -> Result<(), CoreError> {
            *out = DMatrix::identity(self.0, self.0);
            Ok(())
        }
        fn coriolis_into(
            &self,
            _q: &DVector<f64>,
            _dq: &DVector<f64>,
            out: &mut DMatrix<f64>,
        ) -> Result<(), CoreError> {
            *out = DMatrix::zeros(self.0, self.0);
            Ok(())
        }
        fn gravity_into(&self, _q: &DVector<f64>, out: &mut DVector<f64>) -> Result<(), CoreError> {
            *out = DVector::zeros(self.0);
            Ok(())
        }
    }

    #[test]
    fn same_model_is_the_same_object_or_an_equal_builtin_model() {
        let robot = CartesianRobot::new(1.0, 2.0, 3.0, 9.81).unwrap();
        let copy = CartesianRobot::new(1.0, 2.0, 3.0, 9.81).unwrap();
        assert!(same_model(&robot, &copy));
        assert!(!same_model(
            &robot,
            &CartesianRobot::new(1.0, 2.0, 3.5, 9.81).unwrap()
        ));
        let arm = TwoLinkArm::new([1.0, 0.8], 0.5, [0.25, 0.2], [0.02, 0.01], 9.81, 1.0).unwrap();
        assert!(same_model(&arm, &arm.with_epsilon(1.0)));
        assert!(!same_model(&arm, &arm.with_epsilon(0.0)));
        let j = Torsional::new(1.0, 0.5).unwrap();
        assert!(same_model(&j, &Torsional::new(1.0, 0.5).unwrap()));
        assert!(!same_model(&j, &Torsional::new(1.0, 0.0).unwrap()));
        assert!(!same_model(&robot, &j) && !same_model(&j, &arm));
        // A user model is the same only as itself.
        let (u, v) = (Unit(1), Unit(1));
        assert!(same_model(&u, &u));
        assert!(!same_model(&u, &v) && !same_model(&u, &j) && !same_model(&j, &u));
    }

    #[test]
    fn the_allocating_forms_are_the_in_place_ones() {
        let arm = TwoLinkArm::new([1.0, 0.8], 0.5, [0.25, 0.2], [0.02, 0.01], 9.81, 0.7).unwrap();
        let q = DVector::from_row_slice(&[0.3, 0.7]);
        let dq = DVector::from_row_slice(&[0.4, -1.1]);
        let mut m = DMatrix::from_element(1, 3, 7.0);
        arm.inertia_into(&q, &mut m).unwrap();
        assert_eq!(arm.inertia(&q).unwrap(), m);
        arm.coriolis_into(&q, &dq, &mut m).unwrap();
        assert_eq!(arm.coriolis(&q, &dq).unwrap(), m);
        let mut v = DVector::from_element(5, 7.0);
        arm.gravity_into(&q, &mut v).unwrap();
        assert_eq!(arm.gravity(&q).unwrap(), v);
        let j = Torsional::new(2.0, 0.5).unwrap();
        let w = DVector::from_row_slice(&[3.0]);
        assert_eq!(j.friction(&w).unwrap(), DVector::from_row_slice(&[1.5]));
        // The default friction: zeros of the length of `q'`.
        assert_eq!(Unit(2).friction(&dq).unwrap(), DVector::zeros(2));
        assert_eq!(Unit(2).inertia(&q).unwrap(), DMatrix::identity(2, 2));
    }
}

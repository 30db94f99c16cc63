//! The decoupling control of SPEC §1 computed from a *nominal* model, with the cruise-speed
//! sliding-mode law on every axis (Corollaries 6 and 7), and the closed loop written affine in
//! the relay values.
//!
//! With the nominal model `(M^, C^, g^, f^)`, `B = diag(b_i)` and the per-axis commands
//!
//! `u_i = -alpha_i s_i + b_i xd_i' + xd_i''`,  `s_i = sign(sigma_i)`,
//! `sigma_i = beta_i sgn(e1_i) + e2_i`,  `e = (q - xd, q' - xd')`,
//!
//! the applied generalized force is `tau = M^(q) u + [C^(q, q') - M^(q) B] q' + g^(q) + f^(q')`
//! (SPEC §1, plus the cancellation of the nominal physical friction `f^`, zero in the paper's
//! frictionless models; for the torsional plant it makes `tau = J u` as in Example 9). The true
//! plant `M q'' + C q' + g + f = tau + d(t)` then gives, affine in `s`,
//!
//! `q'' = a(t, q, q') + G(q) s`,  `G = M^-1 M^ diag(-alpha)`,
//! `a = M^-1 [M^ (B xd' + xd'') + (C^ - M^ B) q' + g^ + f^ - C q' - g - f + d(t)]`.
//!
//! With a perfect nominal model (`M^ = M`, ...) and `d = 0` this is `q_i'' = -b_i q_i' + u_i`:
//! n independent axes of SPEC §1.

use super::disturbance::Disturbance;
use super::model::{Model, check_inertia};
use crate::axis::Axis;
use crate::error::CoreError;
use crate::tracking::Reference;
use nalgebra::{DMatrix, DVector};

/// A reference for one axis; any [`Reference`] (a constant `f64` target, [`crate::Cosine`], or
/// user callables).
pub type AxisReference = Box<dyn Reference + Send + Sync>;

/// The closed loop: true plant, nominal model, per-axis laws and references, disturbance.
pub struct ClosedLoop<'a> {
    plant: &'a dyn Model,
    nominal: &'a dyn Model,
    axes: Vec<Axis>,
    references: Vec<AxisReference>,
    disturbance: Option<&'a dyn Disturbance>,
}

/// The closed loop at one instant, affine in the relay values: `q'' = a + G s`.
#[derive(Debug, Clone)]
pub struct Affine {
    /// `a(t, q, q')`, (n,).
    pub a: DVector<f64>,
    /// `G(q) = M^-1 M^ diag(-alpha)`, (n, n).
    pub g: DMatrix<f64>,
    /// `tau` at `s = 0`: `M^ (B xd' + xd'') + (C^ - M^ B) q' + g^ + f^`, (n,).
    pub tau0: DVector<f64>,
    /// `M^ diag(-alpha)`: `tau = tau0 + tau_s s`, (n, n).
    pub tau_s: DMatrix<f64>,
    /// Feedforward `B xd' + xd''`: `u = -alpha s + ff`, (n,).
    pub ff: DVector<f64>,
    /// References `xd(t)`, `xd'(t)`, `xd''(t)`, (n,) each.
    pub xd: [DVector<f64>; 3],
}

/// `v` has `n` finite entries (an error naming `name` otherwise).
pub(super) fn check_vector(
    name: &'static str,
    v: &DVector<f64>,
    n: usize,
) -> Result<(), CoreError> {
    if v.len() != n {
        return Err(CoreError::input(
            name,
            format!(
                "must have {n} entries (one per degree of freedom), got {}",
                v.len()
            ),
        ));
    }
    if v.iter().any(|x| !x.is_finite()) {
        return Err(CoreError::input(
            name,
            format!("must be finite, got {:?}", v.as_slice()),
        ));
    }
    Ok(())
}

fn check_matrix(name: &'static str, m: &DMatrix<f64>, n: usize) -> Result<(), CoreError> {
    if m.shape() != (n, n) {
        return Err(CoreError::input(
            name,
            format!("must be {n}x{n}, got {:?}", m.shape()),
        ));
    }
    if m.iter().any(|x| !x.is_finite()) {
        return Err(CoreError::input(name, "must be finite"));
    }
    Ok(())
}

impl<'a> ClosedLoop<'a> {
    /// Validated closed loop.
    ///
    /// # Errors
    /// [`CoreError::InvalidInput`] when the nominal model, the axes, the references or the
    /// disturbance do not have the plant's number of degrees of freedom (named `nominal`,
    /// `axes`, `references`, `disturbance`; a disturbance of unknown length, a user callable,
    /// is checked at every evaluation instead).
    pub fn new(
        plant: &'a dyn Model,
        nominal: &'a dyn Model,
        axes: Vec<Axis>,
        references: Vec<AxisReference>,
        disturbance: Option<&'a dyn Disturbance>,
    ) -> Result<Self, CoreError> {
        let n = plant.dof();
        if n == 0 {
            return Err(CoreError::input(
                "plant",
                "must have at least one degree of freedom",
            ));
        }
        if nominal.dof() != n {
            return Err(CoreError::input(
                "nominal",
                format!(
                    "the nominal model must have the plant's {n} degrees of freedom, got {}",
                    nominal.dof()
                ),
            ));
        }
        if axes.len() != n {
            return Err(CoreError::input(
                "axes",
                format!(
                    "need one axis per degree of freedom ({n}), got {}",
                    axes.len()
                ),
            ));
        }
        if references.len() != n {
            return Err(CoreError::input(
                "references",
                format!(
                    "need one target or reference per degree of freedom ({n}), got {}",
                    references.len()
                ),
            ));
        }
        if let Some(k) = disturbance.and_then(Disturbance::dof)
            && k != n
        {
            return Err(CoreError::input(
                "disturbance",
                format!("must have {n} entries (one per degree of freedom), got {k}"),
            ));
        }
        Ok(Self {
            plant,
            nominal,
            axes,
            references,
            disturbance,
        })
    }

    /// Number of degrees of freedom.
    pub fn dof(&self) -> usize {
        self.axes.len()
    }

    /// The per-axis laws.
    pub fn axes(&self) -> &[Axis] {
        &self.axes
    }

    /// `xd_i(t)`, `xd_i'(t)`, `xd_i''(t)`.
    pub fn reference(&self, t: f64) -> [DVector<f64>; 3] {
        let n = self.dof();
        let r = &self.references;
        [
            DVector::from_fn(n, |i, _| r[i].position(t)),
            DVector::from_fn(n, |i, _| r[i].velocity(t)),
            DVector::from_fn(n, |i, _| r[i].acceleration(t)),
        ]
    }

    /// Jump times of the disturbance.
    pub fn breakpoints(&self) -> Vec<f64> {
        self.disturbance
            .map(Disturbance::breakpoints)
            .unwrap_or_default()
    }

    /// The affine decomposition `q'' = a + G s` at `(t, q, q')` (module docs).
    ///
    /// # Errors
    /// A model output of the wrong shape or not finite, or an inertia matrix (true or nominal)
    /// that is not symmetric positive definite at `q` (the message names `q`).
    pub fn affine(&self, t: f64, q: &DVector<f64>, dq: &DVector<f64>) -> Result<Affine, CoreError> {
        let n = self.dof();
        let xd = self.reference(t);
        for v in &xd {
            check_vector("references", v, n)?;
        }
        let m = check_inertia(self.plant.inertia(q)?, n, q)?;
        let mh = self.nominal.inertia(q)?;
        check_inertia(mh.clone(), n, q)
            .map_err(|e| CoreError::input("nominal", format!("nominal model: {e}")))?;
        let c = self.plant.coriolis(q, dq)?;
        check_matrix("coriolis", &c, n)?;
        let ch = self.nominal.coriolis(q, dq)?;
        check_matrix("coriolis", &ch, n)?;
        let g = self.plant.gravity(q)?;
        check_vector("gravity", &g, n)?;
        let gh = self.nominal.gravity(q)?;
        check_vector("gravity", &gh, n)?;
        let f = self.plant.friction(dq)?;
        check_vector("friction", &f, n)?;
        let fh = self.nominal.friction(dq)?;
        check_vector("friction", &fh, n)?;
        let b = DVector::from_fn(n, |i, _| self.axes[i].b());
        let ff = b.component_mul(&xd[1]) + &xd[2];
        let tau0 = &mh * (&ff - b.component_mul(dq)) + &ch * dq + gh + fh;
        let mut force = &tau0 - &c * dq - g - f;
        if let Some(d) = self.disturbance {
            let dv = d.force(t)?;
            check_vector("disturbance", &dv, n)?;
            force += dv;
        }
        let alpha = DVector::from_fn(n, |i, _| -self.axes[i].alpha());
        let tau_s = mh * DMatrix::from_diagonal(&alpha);
        let a = m.solve(&force);
        let gm = m.solve(&tau_s);
        Ok(Affine {
            a,
            g: gm,
            tau0,
            tau_s,
            ff,
            xd,
        })
    }
}

impl Affine {
    /// Relay values with the equivalent control on the sliding set `sliding` (SPEC §2,
    /// jointly): the entries of `s` outside the set are kept, those inside solve
    /// `G_SS s_S = xd''_S - a_S - G_SN s_N` (so that `e2_i' = 0` on every sliding axis).
    ///
    /// # Errors
    /// [`CoreError::InvalidInput`] named `sliding` when `G_SS` is singular.
    pub fn equivalent(&self, s: &mut DVector<f64>, sliding: &[usize]) -> Result<(), CoreError> {
        let k = sliding.len();
        if k == 0 {
            return Ok(());
        }
        let n = s.len();
        let mut gss = DMatrix::zeros(k, k);
        let mut rhs = DVector::zeros(k);
        for (r, &i) in sliding.iter().enumerate() {
            let mut v = self.xd[2][i] - self.a[i];
            for j in 0..n {
                if !sliding.contains(&j) {
                    v -= self.g[(i, j)] * s[j];
                }
            }
            rhs[r] = v;
            for (cidx, &j) in sliding.iter().enumerate() {
                gss[(r, cidx)] = self.g[(i, j)];
            }
        }
        let sol = gss.lu().solve(&rhs).ok_or_else(|| {
            CoreError::input(
                "sliding",
                format!(
                    "the equivalent control is undefined: G_SS is singular on axes {sliding:?}"
                ),
            )
        })?;
        for (r, &i) in sliding.iter().enumerate() {
            s[i] = sol[r];
        }
        Ok(())
    }

    /// `q'' = a + G s`.
    pub fn acceleration(&self, s: &DVector<f64>) -> DVector<f64> {
        &self.a + &self.g * s
    }

    /// Axis commands `u = -alpha s + B xd' + xd''` (`-alpha` is the diagonal of `tau_s`
    /// divided by `M^`, so it is passed in).
    pub fn command(&self, axes: &[Axis], s: &DVector<f64>) -> DVector<f64> {
        DVector::from_fn(s.len(), |i, _| -axes[i].alpha() * s[i] + self.ff[i])
    }

    /// `tau = tau0 + M^ diag(-alpha) s`.
    pub fn torque(&self, s: &DVector<f64>) -> DVector<f64> {
        &self.tau0 + &self.tau_s * s
    }
}

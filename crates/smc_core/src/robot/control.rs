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
use super::dof::{Dof, by_dof};
use super::model::{Model, check_inertia_into, cholesky_solve, cholesky_solve_columns, same_model};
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
    /// Every reference is a constant ([`Reference::constant`]).
    constant_references: bool,
    /// The nominal model is the plant ([`same_model`]: a perfect model, evaluated once).
    nominal_is_plant: bool,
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

/// Every entry of `v` is finite: `sum_i 0 x_i` is 0 (`+-0` for a finite `x_i`, NaN for an
/// infinite or NaN one), a loop without branches for the checks of every field evaluation.
#[inline]
pub(super) fn all_finite(v: &[f64]) -> bool {
    v.iter().fold(0.0, |acc, x| acc + 0.0 * x) == 0.0
}

/// `v` has `n` finite entries (an error naming `name` otherwise).
#[inline]
pub(super) fn check_vector(
    name: &'static str,
    v: &DVector<f64>,
    n: usize,
) -> Result<(), CoreError> {
    if v.len() == n && all_finite(v.as_slice()) {
        Ok(())
    } else {
        vector_error(name, v, n)
    }
}

/// The error of [`check_vector`].
#[cold]
fn vector_error(name: &'static str, v: &DVector<f64>, n: usize) -> Result<(), CoreError> {
    if v.len() != n {
        return Err(CoreError::input(
            name,
            format!(
                "must have {n} entries (one per degree of freedom), got {}",
                v.len()
            ),
        ));
    }
    if !all_finite(v.as_slice()) {
        return Err(CoreError::input(
            name,
            format!("must be finite, got {:?}", v.as_slice()),
        ));
    }
    Ok(())
}

#[inline]
fn check_matrix(name: &'static str, m: &DMatrix<f64>, n: usize) -> Result<(), CoreError> {
    if m.shape() == (n, n) && all_finite(m.as_slice()) {
        Ok(())
    } else {
        matrix_error(name, m, n)
    }
}

/// The error of [`check_matrix`].
#[cold]
fn matrix_error(name: &'static str, m: &DMatrix<f64>, n: usize) -> Result<(), CoreError> {
    if m.shape() != (n, n) {
        return Err(CoreError::input(
            name,
            format!("must be {n}x{n}, got {:?}", m.shape()),
        ));
    }
    if !all_finite(m.as_slice()) {
        return Err(CoreError::input(name, "must be finite"));
    }
    Ok(())
}

impl<'a> ClosedLoop<'a> {
    /// Validated closed loop. A nominal model that is the plant ([`same_model`]: the same
    /// object, or an equal built-in model) is a perfect model: the closed loop evaluates the
    /// plant once per field evaluation and uses its outputs for both.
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
        let constant_references = references.iter().all(|r| r.constant());
        Ok(Self {
            plant,
            nominal,
            axes,
            references,
            disturbance,
            constant_references,
            nominal_is_plant: same_model(plant, nominal),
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

    /// `true` when every reference is a constant: `xd(t)` is the same at every `t`.
    pub fn constant_references(&self) -> bool {
        self.constant_references
    }

    /// Jump times of the disturbance.
    pub fn breakpoints(&self) -> Vec<f64> {
        self.disturbance
            .map(Disturbance::breakpoints)
            .unwrap_or_default()
    }

    /// `xd_i(t)`, `xd_i'(t)`, `xd_i''(t)` written into `xd` (three vectors of `n` entries).
    pub fn reference_into(&self, t: f64, xd: &mut [DVector<f64>; 3]) {
        let [x0, x1, x2] = xd;
        let (x0, x1, x2) = (x0.as_mut_slice(), x1.as_mut_slice(), x2.as_mut_slice());
        let refs = self.references.iter();
        for (((r, p), v), a) in refs
            .zip(x0.iter_mut())
            .zip(x1.iter_mut())
            .zip(x2.iter_mut())
        {
            [*p, *v, *a] = r.state(t);
        }
    }

    /// The affine decomposition `q'' = a + G s` at `(t, q, q')` (module docs).
    ///
    /// # Errors
    /// A model output of the wrong shape or not finite, or an inertia matrix (true or nominal)
    /// that is not symmetric positive definite at `q` (the message names `q`).
    pub fn affine(&self, t: f64, q: &DVector<f64>, dq: &DVector<f64>) -> Result<Affine, CoreError> {
        let n = self.dof();
        let mut work = FieldWork::new(n);
        let mut out = Affine::zeros(n);
        self.affine_into(t, q, dq, &mut work, &mut out)?;
        Ok(out)
    }

    /// [`ClosedLoop::affine`] into `out`, with the storage `work` of a run (`n` the plant's
    /// degrees of freedom for both): no allocation with the built-in models (a user model or
    /// disturbance may allocate its own outputs), the same checks and errors.
    ///
    /// # Errors
    /// As [`ClosedLoop::affine`].
    pub fn affine_into(
        &self,
        t: f64,
        q: &DVector<f64>,
        dq: &DVector<f64>,
        work: &mut FieldWork,
        out: &mut Affine,
    ) -> Result<(), CoreError> {
        self.reference_into(t, &mut out.xd);
        // A caller's output may have been changed since: `tau_s` and `G` are written.
        work.published = None;
        self.affine_at_reference(t, q, dq, work, out)
    }

    /// Makes `w` the storage of this closed loop: the values cached for another one (another
    /// address) are dropped.
    fn claim(&self, w: &mut FieldWork) {
        let key = std::ptr::from_ref(self).addr();
        if w.key != Some(key) {
            w.key = Some(key);
            w.factored = false;
            w.factored_nominal = false;
            w.solved = false;
            w.constant_plant = false;
            w.constant_nominal = false;
            w.constant_friction = false;
            w.references_checked = false;
            w.published = None;
        }
    }

    /// `M`, `C`, `g` of the plant and (unless `same`) of the nominal model at `(q, q')` into
    /// `w`, checked (an inertia matrix equal to the last one checked keeps its checks and
    /// factorization, and `G` its solution while both are unchanged).
    fn state_terms(
        &self,
        q: &DVector<f64>,
        dq: &DVector<f64>,
        same: bool,
        w: &mut FieldWork,
    ) -> Result<(), CoreError> {
        by_dof!(self.dof(), |dim| self.state_terms_with(dim, q, dq, same, w))
    }

    /// [`ClosedLoop::state_terms`] with the loops over the joints bounded by `dim` (the same
    /// operations for every [`Dof`]).
    #[inline]
    fn state_terms_with<D: Dof>(
        &self,
        dim: D,
        q: &DVector<f64>,
        dq: &DVector<f64>,
        same: bool,
        w: &mut FieldWork,
    ) -> Result<(), CoreError> {
        let n = dim.get();
        // Constant terms of a model (`Model::constant_terms`) are evaluated and checked at the
        // first state of the run only, the plant's and the nominal model's separately.
        let plant = !w.constant_plant;
        let nominal = !same && !w.constant_nominal;
        if plant {
            self.plant.inertia_into(q, &mut w.m)?;
            if !(w.factored && same_entries(&w.m, &w.m_prev)) {
                w.factored = false;
                w.solved = false;
                check_inertia_into(&w.m, n, q, &mut w.l)?;
                copy_matrix(&mut w.m_prev, &w.m);
                // Column-major: `L_ij` at `i + j n`.
                w.diagonal = off_diagonal_zero_n(&w.l.as_slice()[..n * n], n, true);
                if w.diagonal {
                    for i in 0..n {
                        w.inv_diagonal[i] = 1.0 / (w.l[(i, i)] * w.l[(i, i)]);
                    }
                }
                w.factored = true;
            }
        }
        if nominal {
            self.nominal.inertia_into(q, &mut w.mh)?;
            if !(w.factored_nominal && same_entries(&w.mh, &w.mh_prev)) {
                w.factored_nominal = false;
                w.solved = false;
                check_inertia_into(&w.mh, n, q, &mut w.lh)
                    .map_err(|e| CoreError::input("nominal", format!("nominal model: {e}")))?;
                copy_matrix(&mut w.mh_prev, &w.mh);
                w.factored_nominal = true;
            }
        }
        if plant {
            self.plant.coriolis_into(q, dq, &mut w.c)?;
            check_matrix("coriolis", &w.c, n)?;
            w.shape.m_diagonal = off_diagonal_zero_n(&w.m.as_slice()[..n * n], n, false);
            w.shape.c_zero = w.c.as_slice()[..n * n].iter().all(|v| *v == 0.0);
        }
        if nominal {
            self.nominal.coriolis_into(q, dq, &mut w.ch)?;
            check_matrix("coriolis", &w.ch, n)?;
            w.shape.mh_diagonal = off_diagonal_zero_n(&w.mh.as_slice()[..n * n], n, false);
            w.shape.ch_zero = w.ch.as_slice()[..n * n].iter().all(|v| *v == 0.0);
        }
        if plant {
            self.plant.gravity_into(q, &mut w.g)?;
            check_vector("gravity", &w.g, n)?;
        }
        if nominal {
            self.nominal.gravity_into(q, &mut w.gh)?;
            check_vector("gravity", &w.gh, n)?;
        }
        w.constant_plant = self.plant.constant_terms();
        w.constant_nominal = !same && self.nominal.constant_terms();
        Ok(())
    }

    /// The plant's and the nominal model's outputs and the disturbance at `(t, q, q')` into
    /// `w`, checked (an inertia matrix equal to the last one checked keeps its checks and
    /// factorization). Returns whether the nominal model is the plant ([`same_model`]): its
    /// outputs are then the plant's (`w.m`, `w.c`, `w.g`, `w.f`; `w.mh`, ... are not written).
    fn evaluate_models(
        &self,
        t: f64,
        q: &DVector<f64>,
        dq: &DVector<f64>,
        w: &mut FieldWork,
    ) -> Result<bool, CoreError> {
        let n = self.dof();
        // The nominal model is the plant (a perfect model): its outputs are the plant's,
        // already checked; the models are evaluated once.
        let same = self.nominal_is_plant;
        if !(w.constant_plant && (same || w.constant_nominal)) {
            self.state_terms(q, dq, same, w)?;
        }
        if !w.constant_friction {
            self.plant.friction_into(dq, &mut w.f)?;
            check_vector("friction", &w.f, n)?;
            if !same {
                self.nominal.friction_into(dq, &mut w.fh)?;
                check_vector("friction", &w.fh, n)?;
            }
            w.constant_friction =
                self.plant.constant_friction() && (same || self.nominal.constant_friction());
        }
        if let Some(d) = self.disturbance {
            d.force_into(t, &mut w.d)?;
            check_vector("disturbance", &w.d, n)?;
        }
        Ok(same)
    }

    /// [`ClosedLoop::affine_into`] with the references at `t` already in `out.xd`.
    pub(super) fn affine_at_reference(
        &self,
        t: f64,
        q: &DVector<f64>,
        dq: &DVector<f64>,
        work: &mut FieldWork,
        out: &mut Affine,
    ) -> Result<(), CoreError> {
        let n = self.dof();
        let w = work;
        self.claim(w);
        // Constant references are checked at the first evaluation only.
        if !(self.constant_references && w.references_checked) {
            for v in &out.xd {
                check_vector("references", v, n)?;
            }
            w.references_checked = self.constant_references;
        }
        let same = self.evaluate_models(t, q, dq, w)?;
        // The operations of the allocating form (`tau0 = M^ (ff - B q') + C^ q' + g^ + f^`,
        // `force = tau0 - C q' - g - f + d`, the products summed column by column), so that
        // the field is the same to the bit. Matrices are column-major: `(i, j)` at `i + j n`.
        let shape = if same {
            Shape {
                mh_diagonal: w.shape.m_diagonal,
                ch_zero: w.shape.c_zero,
                ..w.shape
            }
        } else {
            w.shape
        };
        let FieldWork {
            m,
            mh,
            c,
            ch,
            g,
            gh,
            f,
            fh,
            d,
            v,
            ..
        } = &mut *w;
        let (mh, ch, gh, fh) = if same {
            (m.as_slice(), c.as_slice(), g.as_slice(), f.as_slice())
        } else {
            (mh.as_slice(), ch.as_slice(), gh.as_slice(), fh.as_slice())
        };
        let terms = ForceTerms {
            mh,
            ch,
            gh,
            fh,
            c: c.as_slice(),
            g: g.as_slice(),
            f: f.as_slice(),
            d: self.disturbance.is_some().then_some(d.as_slice()),
            same,
            shape,
        };
        by_dof!(n, |dim| forces(
            dim,
            &self.axes,
            &terms,
            dq.as_slice(),
            v.as_mut_slice(),
            out
        ));
        if w.solved && w.diagonal {
            // A diagonal factor: `a_i = force_i / L_ii²`, a product by the reciprocal computed
            // with the factor (one rounding more than the two triangular solves, and no
            // division on the path from one stage to the next).
            let inv = &w.inv_diagonal.as_slice()[..n];
            for (ai, r) in out.a.as_mut_slice()[..n].iter_mut().zip(inv) {
                *ai *= *r;
            }
        } else if w.solved {
            // `M` and `M^` unchanged: `tau_s` and `G` too; only `a = M^-1 force` is solved.
            cholesky_solve(&w.l, out.a.as_mut_slice());
        } else {
            self.solve_columns(same, w, out);
        }
        // `tau_s` and `G` change only with `M`, `M^`: copied when solved again or into another
        // output.
        let dest = std::ptr::from_ref(out).addr();
        if w.published != Some(dest) {
            out.tau_s.as_mut_slice().copy_from_slice(w.tau_s.as_slice());
            out.g.as_mut_slice().copy_from_slice(w.gm.as_slice());
            w.published = Some(dest);
        }
        Ok(())
    }

    /// The field of a closed loop whose terms are all constant, with the terms that `w` holds
    /// after an evaluation at the run's first state (checked there): `None` unless both models
    /// have constant terms and friction ([`Model::constant_terms`],
    /// [`Model::constant_friction`]), every reference is constant and there is no
    /// disturbance. Then `force = M^ (ff - B q') + C^ q' + g^ + f^ - C q' - g - f` is affine
    /// in `q'` with constant coefficients ([`VelocityAffine`]):
    ///
    /// `a = M^-1 force = a0 + A1 q'`, `a0 = M^-1 (M^ ff + g^ + f^ - g - f)`,
    /// `A1 = M^-1 (C^ - C - M^ B)`; `tau0 = t0 + T1 q'`, `t0 = M^ ff + g^ + f^`,
    /// `T1 = C^ - M^ B`.
    ///
    /// With a perfect model (the nominal model is the plant) `M^-1 M^ = I` and the gravity and
    /// friction terms cancel: `a0 = ff`, `A1 = -B` exactly, the `n` independent axes
    /// `q_i'' = -b_i q_i' + u_i` of SPEC §1.
    pub(super) fn velocity_affine(&self, w: &FieldWork, ff: &[f64]) -> Option<VelocityAffine> {
        let n = self.dof();
        let same = self.nominal_is_plant;
        let constant = w.key == Some(std::ptr::from_ref(self).addr())
            && w.factored
            && w.constant_plant
            && (same || w.constant_nominal)
            && w.constant_friction
            && self.constant_references
            && self.disturbance.is_none();
        if !constant {
            return None;
        }
        let (mh, ch, gh, fh) = if same {
            (&w.m, &w.c, &w.g, &w.f)
        } else {
            (&w.mh, &w.ch, &w.gh, &w.fh)
        };
        let b: Vec<f64> = self.axes.iter().map(Axis::b).collect();
        // `T1 = C^ - M^ B` and `t0 = M^ ff + g^ + f^` (column-major: `(i, j)` at `i + j n`).
        let t1: Vec<f64> = (0..n * n)
            .map(|k| ch.as_slice()[k] - mh.as_slice()[k] * b[k / n])
            .collect();
        let t0: Vec<f64> = (0..n)
            .map(|i| (0..n).map(|j| mh[(i, j)] * ff[j]).sum::<f64>() + gh[i] + fh[i])
            .collect();
        let (a0, a1) = if same {
            let a1 = (0..n * n)
                .map(|k| if k % (n + 1) == 0 { -b[k / n] } else { 0.0 })
                .collect();
            (ff[..n].to_vec(), a1)
        } else {
            let mut a0: Vec<f64> = (0..n).map(|i| t0[i] - w.g[i] - w.f[i]).collect();
            cholesky_solve(&w.l, &mut a0);
            let mut a1: Vec<f64> = (0..n * n).map(|k| t1[k] - w.c.as_slice()[k]).collect();
            for col in a1.chunks_exact_mut(n) {
                cholesky_solve(&w.l, col);
            }
            (a0, a1)
        };
        Some(VelocityAffine { a0, a1, t0, t1 })
    }

    /// `a = M^-1 force` (`force` in `out.a`), `tau_s = M^ diag(-alpha)` and
    /// `G = M^-1 tau_s`, solved together (after `M` or `M^` changed).
    fn solve_columns(&self, same: bool, w: &mut FieldWork, out: &mut Affine) {
        by_dof!(self.dof(), |dim| self.solve_columns_with(dim, same, w, out));
    }

    /// [`ClosedLoop::solve_columns`] with the loops over the joints bounded by `dim`.
    #[inline]
    fn solve_columns_with<D: Dof>(&self, dim: D, same: bool, w: &mut FieldWork, out: &mut Affine) {
        let n = dim.get();
        // Column-major slices: `(i, j)` at `i + j n`; `x = [force | tau_s]`, (n, n + 1).
        let mh = if same {
            w.m.as_slice()
        } else {
            w.mh.as_slice()
        };
        let mh = &mh[..n * n];
        let (x, tau_s) = (
            &mut w.x.as_mut_slice()[..n * (n + 1)],
            &mut w.tau_s.as_mut_slice()[..n * n],
        );
        let a = &mut out.a.as_mut_slice()[..n];
        x[..n].copy_from_slice(a);
        for (j, axis) in self.axes[..n].iter().enumerate() {
            let alpha = -axis.alpha();
            for i in 0..n {
                let v = mh[i + j * n] * alpha;
                tau_s[i + j * n] = v;
                x[i + (j + 1) * n] = v;
            }
        }
        cholesky_solve_columns(&w.l, &mut w.x);
        w.published = None;
        let x = w.x.as_slice();
        a.copy_from_slice(&x[..n]);
        w.gm.as_mut_slice().copy_from_slice(&x[n..n * (n + 1)]);
        w.solved = true;
    }
}

/// The closed loop of constant terms as a function of the velocity alone
/// ([`ClosedLoop::velocity_affine`]): `a = a0 + A1 q'`, `tau0 = t0 + T1 q'` (`(n, n)` matrices
/// column-major, `(i, j)` at `i + j n`).
#[derive(Debug, Clone)]
pub(super) struct VelocityAffine {
    pub(super) a0: Vec<f64>,
    pub(super) a1: Vec<f64>,
    pub(super) t0: Vec<f64>,
    pub(super) t1: Vec<f64>,
}

/// The model terms of [`forces`], column-major (`(i, j)` at `i + j n`): the nominal model's
/// (`mh`, ...; the plant's own when `same`), the plant's, and the disturbance if any.
struct ForceTerms<'w> {
    mh: &'w [f64],
    ch: &'w [f64],
    gh: &'w [f64],
    fh: &'w [f64],
    c: &'w [f64],
    g: &'w [f64],
    f: &'w [f64],
    d: Option<&'w [f64]>,
    same: bool,
    shape: Shape,
}

/// Zeros in the model terms of the last evaluation: an inertia matrix with a zero
/// off-diagonal (`m_diagonal` the plant's, `mh_diagonal` the nominal model's) and a zero
/// Coriolis matrix (`c_zero`, `ch_zero`). [`forces`] then skips the products by these zeros:
/// the same bits, since each adds `+-0` (a finite state) to a sum started at `+0`, which is
/// never `-0` (`x + (-x) = +0` in round-to-nearest) and so stays unchanged.
#[derive(Debug, Clone, Copy, Default)]
#[allow(clippy::struct_excessive_bools)]
struct Shape {
    m_diagonal: bool,
    mh_diagonal: bool,
    c_zero: bool,
    ch_zero: bool,
}

/// Every entry off the diagonal of the `(n, n)` matrix `e` (column-major: `(i, j)` at
/// `i + j n`) is 0; with `lower` only those below it are read (a triangular factor).
#[inline]
fn off_diagonal_zero_n(e: &[f64], n: usize, lower: bool) -> bool {
    let e = &e[..n * n];
    for j in 0..n {
        for i in 0..n {
            if i != j && (i > j || !lower) && e[i + j * n] != 0.0 {
                return false;
            }
        }
    }
    true
}

/// The feedforward `ff = B xd' + xd''`, `v = ff - B q'` (into `v`), the nominal force
/// `tau0 = M^ v + C^ q' + g^ + f^` and the unsolved `force = tau0 - C q' - g - f + d` into
/// `out.ff`, `out.tau0` and `out.a` (products summed column by column, in the order of the
/// allocating form, so that the field is the same to the bit for every [`Dof`]).
#[inline]
fn forces<D: Dof>(
    dim: D,
    axes: &[Axis],
    k: &ForceTerms<'_>,
    dq: &[f64],
    v: &mut [f64],
    out: &mut Affine,
) {
    let n = dim.get();
    let (axes, dq, v) = (&axes[..n], &dq[..n], &mut v[..n]);
    let (xd1, xd2) = (&out.xd[1].as_slice()[..n], &out.xd[2].as_slice()[..n]);
    let ff = &mut out.ff.as_mut_slice()[..n];
    for i in 0..n {
        let b = axes[i].b();
        ff[i] = b * xd1[i] + xd2[i];
        v[i] = ff[i] - b * dq[i];
    }
    let (mh, ch, c) = (&k.mh[..n * n], &k.ch[..n * n], &k.c[..n * n]);
    let (gh, fh, g, f) = (&k.gh[..n], &k.fh[..n], &k.g[..n], &k.f[..n]);
    let tau0s = &mut out.tau0.as_mut_slice()[..n];
    let a = &mut out.a.as_mut_slice()[..n];
    let shape = k.shape;
    for i in 0..n {
        let (mut mv, mut chq, mut cq) = (0.0, 0.0, 0.0);
        if shape.mh_diagonal {
            mv += mh[i + i * n] * v[i];
        } else {
            for j in 0..n {
                mv += mh[i + j * n] * v[j];
            }
        }
        if !shape.ch_zero {
            for j in 0..n {
                chq += ch[i + j * n] * dq[j];
            }
        }
        if k.same {
            // `C = C^`: the same sum.
            cq = chq;
        } else if !shape.c_zero {
            for j in 0..n {
                cq += c[i + j * n] * dq[j];
            }
        }
        let tau0 = mv + chq + gh[i] + fh[i];
        tau0s[i] = tau0;
        let mut force = tau0 - cq - g[i] - f[i];
        if let Some(d) = k.d {
            force += d[i];
        }
        a[i] = force;
    }
}

/// `to = from` (without allocating when the shapes agree).
fn copy_matrix(to: &mut DMatrix<f64>, from: &DMatrix<f64>) {
    if to.shape() == from.shape() {
        to.as_mut_slice().copy_from_slice(from.as_slice());
    } else {
        to.clone_from(from);
    }
}

/// `a` and `b` have the same shape and equal entries (`==`, as `DMatrix`'s `PartialEq`).
fn same_entries(a: &DMatrix<f64>, b: &DMatrix<f64>) -> bool {
    a.shape() == b.shape() && a.as_slice() == b.as_slice()
}

/// The storage of the field evaluations of a run ([`ClosedLoop::affine_into`],
/// [`Affine::equivalent_into`]): the model outputs, the Cholesky factors of the inertia
/// matrices and the joint equivalent-control system, allocated once for `n` degrees of
/// freedom.
#[derive(Debug, Clone)]
// The flags are independent validity bits of the cached values (factors, `G`, constant terms).
#[allow(clippy::struct_excessive_bools)]
pub struct FieldWork {
    m: DMatrix<f64>,
    l: DMatrix<f64>,
    mh: DMatrix<f64>,
    lh: DMatrix<f64>,
    c: DMatrix<f64>,
    ch: DMatrix<f64>,
    g: DVector<f64>,
    gh: DVector<f64>,
    f: DVector<f64>,
    fh: DVector<f64>,
    d: DVector<f64>,
    v: DVector<f64>,
    /// The right-hand sides `[force | tau_s]`, then `[a | G]`.
    x: DMatrix<f64>,
    /// The closed loop the cached values below belong to (its address).
    key: Option<usize>,
    /// `l` is the factor of `m_prev` (checked), `lh` of `mh_prev` (checked).
    factored: bool,
    /// `l` is diagonal (a diagonal `M`).
    diagonal: bool,
    /// `1/L_ii²` of a diagonal factor (its solve is a product).
    inv_diagonal: DVector<f64>,
    /// `M`, `C`, `g` of the plant are constant and evaluated (`Model::constant_terms`).
    constant_plant: bool,
    /// `M^`, `C^`, `g^` of the nominal model (not the plant) are constant and evaluated.
    constant_nominal: bool,
    /// The friction of both models is constant and evaluated (`Model::constant_friction`).
    constant_friction: bool,
    /// The references are constant and checked.
    references_checked: bool,
    /// The output (its address) that holds the current `tau_s` and `G` (the internal path of
    /// the integrator, whose output only this storage writes; [`ClosedLoop::affine_into`]
    /// always copies them).
    published: Option<usize>,
    factored_nominal: bool,
    m_prev: DMatrix<f64>,
    mh_prev: DMatrix<f64>,
    /// The zeros of the terms last evaluated.
    shape: Shape,
    /// `tau_s` and `gm = M^-1 tau_s` are those of `m_prev`, `mh_prev`.
    solved: bool,
    tau_s: DMatrix<f64>,
    gm: DMatrix<f64>,
    eq: EquivalentWork,
}

impl FieldWork {
    /// Storage for `n` degrees of freedom.
    pub fn new(n: usize) -> Self {
        let mat = || DMatrix::zeros(n, n);
        let vec = || DVector::zeros(n);
        Self {
            m: mat(),
            l: mat(),
            mh: mat(),
            lh: mat(),
            c: mat(),
            ch: mat(),
            g: vec(),
            gh: vec(),
            f: vec(),
            fh: vec(),
            d: vec(),
            v: vec(),
            x: DMatrix::zeros(n, n + 1),
            key: None,
            factored: false,
            diagonal: false,
            inv_diagonal: vec(),
            constant_plant: false,
            constant_nominal: false,
            constant_friction: false,
            references_checked: false,
            published: None,
            factored_nominal: false,
            m_prev: mat(),
            mh_prev: mat(),
            solved: false,
            shape: Shape::default(),
            tau_s: mat(),
            gm: mat(),
            eq: EquivalentWork::new(n),
        }
    }

    /// The storage of the joint equivalent-control system.
    pub fn equivalent(&mut self) -> &mut EquivalentWork {
        &mut self.eq
    }
}

/// The storage of [`Affine::equivalent_into`] for at most `n` sliding axes.
#[derive(Debug, Clone)]
pub struct EquivalentWork {
    gss: DMatrix<f64>,
    rhs: Vec<f64>,
}

impl EquivalentWork {
    /// Storage for at most `n` sliding axes.
    pub fn new(n: usize) -> Self {
        Self {
            gss: DMatrix::zeros(n, n),
            rhs: vec![0.0; n],
        }
    }
}

impl Affine {
    /// The field at `s = 0` of `n` degrees of freedom, all zeros (storage for
    /// [`ClosedLoop::affine_into`]).
    pub fn zeros(n: usize) -> Self {
        let vec = || DVector::zeros(n);
        Self {
            a: vec(),
            g: DMatrix::zeros(n, n),
            tau0: vec(),
            tau_s: DMatrix::zeros(n, n),
            ff: vec(),
            xd: [vec(), vec(), vec()],
        }
    }

    /// Relay values with the equivalent control on the sliding set `sliding` (SPEC §2,
    /// jointly): the entries of `s` outside the set are kept, those inside solve
    /// `G_SS s_S = xd''_S - a_S - G_SN s_N` (so that `e2_i' = 0` on every sliding axis).
    ///
    /// # Errors
    /// [`CoreError::InvalidInput`] named `sliding` when `G_SS` is singular.
    pub fn equivalent(&self, s: &mut DVector<f64>, sliding: &[usize]) -> Result<(), CoreError> {
        self.equivalent_into(s, sliding, &mut EquivalentWork::new(s.len()))
    }

    /// [`Affine::equivalent`] with the storage `work` (no allocation): Gaussian elimination
    /// with partial pivoting of `G_SS`.
    ///
    /// # Errors
    /// As [`Affine::equivalent`].
    pub fn equivalent_into(
        &self,
        s: &mut DVector<f64>,
        sliding: &[usize],
        work: &mut EquivalentWork,
    ) -> Result<(), CoreError> {
        let k = sliding.len();
        if k == 0 {
            return Ok(());
        }
        let n = s.len();
        if work.gss.nrows() < k || work.rhs.len() < k {
            *work = EquivalentWork::new(k.max(n));
        }
        let (gss, rhs) = (&mut work.gss, &mut work.rhs);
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
        if !solve_in_place(gss, &mut rhs[..k], k) {
            return Err(CoreError::input(
                "sliding",
                format!(
                    "the equivalent control is undefined: G_SS is singular on axes {sliding:?}"
                ),
            ));
        }
        for (r, &i) in sliding.iter().enumerate() {
            s[i] = rhs[r];
        }
        Ok(())
    }

    /// `q'' = a + G s` into `out` (`n` entries).
    pub fn acceleration_into(&self, s: &DVector<f64>, out: &mut [f64]) {
        let n = s.len();
        for (i, o) in out.iter_mut().enumerate().take(n) {
            let mut gs = 0.0;
            for j in 0..n {
                gs += self.g[(i, j)] * s[j];
            }
            *o = self.a[i] + gs;
        }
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

/// Solves the leading `k x k` system `a x = b` in place (`b` becomes `x`) by Gaussian
/// elimination with partial pivoting, in the order of operations of `nalgebra`'s LU (the
/// multipliers by the pivot's reciprocal, the triangular solves column by column); `false`
/// when a pivot is zero (singular).
fn solve_in_place(a: &mut DMatrix<f64>, b: &mut [f64], k: usize) -> bool {
    for c in 0..k {
        let mut p = c;
        for r in c + 1..k {
            if a[(r, c)].abs() > a[(p, c)].abs() {
                p = r;
            }
        }
        if a[(p, c)] == 0.0 {
            return false;
        }
        if p != c {
            for j in 0..k {
                a.swap((p, j), (c, j));
            }
            b.swap(p, c);
        }
        let inv = 1.0 / a[(c, c)];
        for r in c + 1..k {
            a[(r, c)] *= inv;
        }
        for j in c + 1..k {
            let u = a[(c, j)];
            for r in c + 1..k {
                a[(r, j)] -= u * a[(r, c)];
            }
        }
    }
    // Unit lower triangle, then the upper one, column by column.
    for c in 0..k {
        let x = b[c];
        for r in c + 1..k {
            b[r] -= x * a[(r, c)];
        }
    }
    for c in (0..k).rev() {
        let x = b[c] / a[(c, c)];
        b[c] = x;
        for r in 0..c {
            b[r] -= x * a[(r, c)];
        }
    }
    true
}

//! The discrete state of the closed loop between events and its transitions (the *apply*
//! part of the stepper): the relay value or sliding set of every axis, the smooth vector field
//! of that state, the event functions whose sign changes end it, and the transition each
//! event makes (module docs of [`super`]).

use super::super::control::{Affine, ClosedLoop, FieldWork, VelocityAffine, all_finite};
use super::super::dof::{Dof, by_dof};
use super::filippov::{Candidate, Outcome, decide};
use super::{Kind, Sample};
use crate::error::CoreError;
use crate::mode::Mode;
use nalgebra::DVector;
use std::cell::RefCell;

/// A free axis within `ON_LINE beta` of its sliding line when another axis reaches its own is
/// taken to reach it at the same instant.
const ON_LINE: f64 = 1e-9;

/// Discrete state of one axis.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct AxisState {
    pub(super) mode: Mode,
    /// Sign of `e1` on the current segment (0 at rest).
    pub(super) side: f64,
    /// Relay value of a free axis.
    pub(super) s: f64,
}

impl AxisState {
    fn sliding(&self) -> bool {
        matches!(self.mode, Mode::SlidePlus | Mode::SlideMinus | Mode::Rest)
    }

    pub(super) fn free(s: f64, side: f64) -> Self {
        Self {
            mode: if s > 0.0 {
                Mode::SigmaPlus
            } else {
                Mode::SigmaMinus
            },
            side,
            s,
        }
    }
}

/// Which event function of an axis.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum Which {
    Cross,
    Sigma,
    Upper,
    Lower,
}

/// The events of a transition: the common single one, or several.
enum Transition {
    One((usize, Kind)),
    Several(Vec<(usize, Kind)>),
}

/// Why the right-hand side could not be evaluated.
pub(super) enum Stop {
    NonFinite,
    Error(CoreError),
}

impl From<CoreError> for Stop {
    fn from(e: CoreError) -> Self {
        Stop::Error(e)
    }
}

/// The storage of the field evaluations of a run, allocated once: the absolute state, the
/// affine field, its model storage and the relay values.
struct Scratch {
    q: DVector<f64>,
    dq: DVector<f64>,
    af: Affine,
    work: FieldWork,
    s: DVector<f64>,
    /// `af.xd` holds the references of a closed loop whose references are constant.
    constant_references: bool,
}

impl Scratch {
    fn new(n: usize) -> Self {
        Self {
            q: DVector::zeros(n),
            dq: DVector::zeros(n),
            af: Affine::zeros(n),
            work: FieldWork::new(n),
            s: DVector::zeros(n),
            constant_references: false,
        }
    }
}

/// The discrete state of every axis and what derives from it: the sliding set and the event
/// functions `(axis, which)` watched on the current segment.
pub(super) struct Machine<'l, 'a> {
    lp: &'l ClosedLoop<'a>,
    n: usize,
    states: Vec<AxisState>,
    sliding: Vec<usize>,
    /// The event functions of the current segment, in the order of [`Machine::events_into`].
    pub(super) functions: Vec<(usize, Which)>,
    rest_fraction: f64,
    /// The field's storage (the field is evaluated through `&self`).
    scratch: RefCell<Scratch>,
    /// The field of a closed loop of constant terms ([`Machine::fix_constant_field`]).
    velocity: Option<VelocityAffine>,
    /// Per axis: its relay value `s_i` (free axes; 0 on a sliding one) and whether it slides.
    relay_values: Vec<f64>,
    slides: Vec<bool>,
    /// With the field in closed form and every axis free: `k = a0 + A1 xd' - xd'' + G s`, so
    /// that `e2' = k + A1 e2` ([`free_rhs`]); `offset_base` is its part without `G s`.
    free_offset: Option<Vec<f64>>,
    offset_base: Option<Vec<f64>>,
    /// `A1` of [`Machine::velocity`] is diagonal (decoupled axes): [`free_rhs`] skips the
    /// products by its zeros; and `G`: [`Machine::update_offset`] skips them.
    diagonal: bool,
    g_diagonal: bool,
}

impl<'l, 'a> Machine<'l, 'a> {
    /// The machine of the axis states `states` (sliding set and event functions built).
    pub(super) fn new(lp: &'l ClosedLoop<'a>, states: Vec<AxisState>, rest_fraction: f64) -> Self {
        let n = states.len();
        let mut m = Self {
            lp,
            n,
            states,
            sliding: Vec::with_capacity(n),
            functions: Vec::with_capacity(4 * n),
            rest_fraction,
            scratch: RefCell::new(Scratch::new(n)),
            velocity: None,
            relay_values: vec![0.0; n],
            slides: vec![false; n],
            free_offset: None,
            offset_base: None,
            diagonal: false,
            g_diagonal: false,
        };
        m.rebuild();
        m
    }

    /// After a first evaluation of the field (its models checked there): a closed loop of
    /// constant terms evaluates its field from then on as `a = a0 + A1 q'`,
    /// `tau0 = t0 + T1 q'` ([`ClosedLoop::velocity_affine`]), its `G`, `tau_s`, references
    /// and feedforward those of the first evaluation.
    pub(super) fn fix_constant_field(&mut self) {
        let sc = self.scratch.get_mut();
        self.velocity = self.lp.velocity_affine(&sc.work, sc.af.ff.as_slice());
        let n = self.n;
        let is_diagonal = |m: &[f64]| (0..n).all(|j| (0..n).all(|i| i == j || m[i + j * n] == 0.0));
        self.diagonal = self.velocity.as_ref().is_some_and(|c| is_diagonal(&c.a1));
        self.g_diagonal = self.velocity.is_some() && is_diagonal(sc.af.g.as_slice());
        self.offset_base = self.velocity.as_ref().map(|c| {
            let xd = &sc.af.xd;
            (0..n)
                .map(|i| {
                    let mut v = c.a0[i];
                    for (j, x1) in xd[1].iter().enumerate().take(n) {
                        v += c.a1[i + j * n] * x1;
                    }
                    v - xd[2][i]
                })
                .collect()
        });
        self.update_offset();
    }

    /// [`Machine::free_offset`] for the current discrete state (its storage reused):
    /// `k = base + G s` with `base = a0 + A1 xd' - xd''` ([`Machine::fix_constant_field`]).
    fn update_offset(&mut self) {
        let (Some(base), true) = (&self.offset_base, self.sliding.is_empty()) else {
            self.free_offset = None;
            return;
        };
        let n = self.n;
        // `G` column-major, `(i, j)` at `i + j n`.
        let g = &self.scratch.get_mut().af.g.as_slice()[..n * n];
        let s = &self.relay_values[..n];
        let diagonal = self.g_diagonal;
        let mut k = self.free_offset.take().unwrap_or_default();
        k.clear();
        k.extend((0..n).map(|i| {
            if diagonal {
                return base[i] + g[i + i * n] * s[i];
            }
            let mut v = base[i];
            for j in 0..n {
                v += g[i + j * n] * s[j];
            }
            v
        }));
        self.free_offset = Some(k);
    }

    /// Number of axes.
    pub(super) fn dof(&self) -> usize {
        self.n
    }

    /// Absolute `(q, q')` of the error state `y = (e1, e2)` at `t`.
    pub(super) fn absolute(&self, t: f64, y: &DVector<f64>) -> (DVector<f64>, DVector<f64>) {
        let n = self.n;
        let (mut q, mut dq) = (DVector::zeros(n), DVector::zeros(n));
        self.absolute_into(t, y, q.as_mut_slice(), dq.as_mut_slice());
        (q, dq)
    }

    /// [`Machine::absolute`] into `q`, `dq` (`n` values each).
    pub(super) fn absolute_into(&self, t: f64, y: &DVector<f64>, q: &mut [f64], dq: &mut [f64]) {
        // The references into the field's storage (every field evaluation writes its own;
        // constant ones are there once written).
        let mut sc = self.scratch.borrow_mut();
        let Scratch {
            af,
            constant_references,
            ..
        } = &mut *sc;
        let xd = &mut af.xd;
        if !*constant_references {
            self.lp.reference_into(t, xd);
        }
        let n = self.n;
        let (e1, e2) = (&y.as_slice()[..n], &y.as_slice()[n..2 * n]);
        let (x0, x1) = (&xd[0].as_slice()[..n], &xd[1].as_slice()[..n]);
        for (i, (q, dq)) in q[..n].iter_mut().zip(&mut dq[..n]).enumerate() {
            *q = e1[i] + x0[i];
            *dq = e2[i] + x1[i];
        }
    }

    fn rebuild(&mut self) {
        for ((v, sl), st) in self
            .relay_values
            .iter_mut()
            .zip(self.slides.iter_mut())
            .zip(&self.states)
        {
            *v = st.s;
            *sl = st.sliding();
        }
        self.sliding.clear();
        let states = &self.states;
        self.sliding
            .extend((0..self.n).filter(|&i| states[i].sliding()));
        self.functions.clear();
        self.functions.extend(watched(&self.states));
        self.update_offset();
    }

    /// Relay values (free ones held, sliding ones equivalent) and the affine field into the
    /// scratch storage (no allocation with the built-in models).
    fn relays_in(&self, t: f64, y: &[f64], sc: &mut Scratch) -> Result<(), Stop> {
        by_dof!(self.n, |dim| self.relays_with(dim, t, y, sc))
    }

    /// [`Machine::relays_in`] with the loops over the joints bounded by `dim` (the same
    /// operations for every [`Dof`]).
    // Inlined into the field (measured: a call per evaluation otherwise).
    #[allow(clippy::inline_always)]
    #[inline(always)]
    fn relays_with<D: Dof>(&self, dim: D, t: f64, y: &[f64], sc: &mut Scratch) -> Result<(), Stop> {
        let n = dim.get();
        let ys = &y[..2 * n];
        if !all_finite(&y[..3 * n]) {
            return Err(Stop::NonFinite);
        }
        let Scratch {
            q,
            dq,
            af,
            work,
            s,
            constant_references,
        } = sc;
        // Constant references are written once (and `absolute` writes the same values).
        if !*constant_references {
            self.lp.reference_into(t, &mut af.xd);
            *constant_references = self.lp.constant_references();
        }
        if let Some(c) = &self.velocity {
            // `a = a0 + A1 q'`, `tau0 = t0 + T1 q'` (column-major, `(i, j)` at `i + j n`).
            let e2 = &ys[n..2 * n];
            let x1 = &af.xd[1].as_slice()[..n];
            let dqs = &mut dq.as_mut_slice()[..n];
            for i in 0..n {
                dqs[i] = e2[i] + x1[i];
            }
            // (`tau0` only when it is read: [`Machine::relays`].)
            let (a0, a1) = (&c.a0[..n], &c.a1[..n * n]);
            let a = &mut af.a.as_mut_slice()[..n];
            for i in 0..n {
                let mut av = a0[i];
                for j in 0..n {
                    av += a1[i + j * n] * dqs[j];
                }
                a[i] = av;
            }
        } else {
            {
                let (e1, e2) = (&ys[..n], &ys[n..2 * n]);
                let (x0, x1) = (&af.xd[0].as_slice()[..n], &af.xd[1].as_slice()[..n]);
                let (qs, dqs) = (&mut q.as_mut_slice()[..n], &mut dq.as_mut_slice()[..n]);
                for i in 0..n {
                    qs[i] = e1[i] + x0[i];
                    dqs[i] = e2[i] + x1[i];
                }
            }
            self.lp.affine_at_reference(t, q, dq, work, af)?;
        }
        s.as_mut_slice()[..n].copy_from_slice(&self.relay_values[..n]);
        if !self.sliding.is_empty() {
            af.equivalent_into(s, &self.sliding, work.equivalent())?;
        }
        Ok(())
    }

    /// Relay values (free ones held, sliding ones equivalent) and the affine field.
    fn relays(&self, t: f64, y: &DVector<f64>) -> Result<(Affine, DVector<f64>), Stop> {
        let mut sc = self.scratch.borrow_mut();
        self.relays_in(t, y.as_slice(), &mut sc)?;
        if let Some(c) = &self.velocity {
            // `tau0 = t0 + T1 q'` (column-major, `(i, j)` at `i + j n`).
            let n = self.n;
            let Scratch { dq, af, .. } = &mut *sc;
            for i in 0..n {
                let mut v = c.t0[i];
                for j in 0..n {
                    v += c.t1[i + j * n] * dq[j];
                }
                af.tau0[i] = v;
            }
        }
        Ok((sc.af.clone(), sc.s.clone()))
    }

    /// The field `y' = (e2, e2')` at `(t, y)` into `out` (no allocation with the built-in
    /// models).
    ///
    /// The closed form of free axes when it applies ([`Machine::free_field`]), otherwise the
    /// field through the models (a call).
    #[inline]
    pub(super) fn rhs_into(&self, t: f64, y: &[f64], out: &mut [f64]) -> Result<(), Stop> {
        if let Some(f) = self.free_field() {
            return f.eval(y, out);
        }
        self.general_rhs_into(t, y, out)
    }

    /// The field in closed form with every axis free ([`free_rhs`]), when it applies: the
    /// field of the current discrete state until its next event, independent of time (a
    /// step takes it once instead of dispatching at every stage).
    pub(super) fn free_field(&self) -> Option<FreeField<'_>> {
        match (&self.free_offset, &self.velocity) {
            (Some(k), Some(c)) => Some(FreeField {
                k,
                a1: &c.a1,
                diagonal: self.diagonal,
                n: self.n,
            }),
            _ => None,
        }
    }

    /// [`Machine::rhs_into`] through the models.
    #[inline(never)]
    fn general_rhs_into(&self, t: f64, y: &[f64], out: &mut [f64]) -> Result<(), Stop> {
        let mut guard = self.scratch.borrow_mut();
        let sc = &mut *guard;
        by_dof!(self.n, |dim| self.rhs_with(dim, t, y, out, sc))
    }

    /// [`Machine::rhs_into`] with the loops over the joints bounded by `dim`.
    #[inline]
    fn rhs_with<D: Dof>(
        &self,
        dim: D,
        t: f64,
        y: &[f64],
        out: &mut [f64],
        sc: &mut Scratch,
    ) -> Result<(), Stop> {
        self.relays_with(dim, t, y, sc)?;
        let n = dim.get();
        // `e2'_i = a_i + (G s)_i - xd''_i` (`G` column-major, `(i, j)` at `i + j n`).
        let g = &sc.af.g.as_slice()[..n * n];
        let (a, xd2, s) = (
            &sc.af.a.as_slice()[..n],
            &sc.af.xd[2].as_slice()[..n],
            &sc.s.as_slice()[..n],
        );
        let e2 = &y[n..2 * n];
        let (de1, rest) = out[..3 * n].split_at_mut(n);
        let (de2, dz) = rest.split_at_mut(n);
        let slides = &self.slides[..n];
        for i in 0..n {
            let mut gs = 0.0;
            for j in 0..n {
                gs += g[i + j * n] * s[j];
            }
            let dde = a[i] + gs - xd2[i];
            if !dde.is_finite() {
                return Err(Stop::NonFinite);
            }
            de1[i] = e2[i];
            de2[i] = dde;
            // The quadrature of the equivalent control (0 on a free axis).
            dz[i] = if slides[i] { s[i] } else { 0.0 };
        }
        Ok(())
    }

    pub(super) fn rhs(&self, t: f64, y: &DVector<f64>) -> Result<DVector<f64>, Stop> {
        let mut out = DVector::zeros(3 * self.n);
        self.rhs_into(t, y.as_slice(), out.as_mut_slice())?;
        Ok(out)
    }

    /// Values of the event functions at `(t, y)` (module docs).
    #[cfg(test)]
    pub(super) fn events(&self, t: f64, y: &DVector<f64>) -> Result<Vec<f64>, Stop> {
        let mut out = vec![0.0; self.functions.len()];
        let all: Vec<usize> = (0..self.functions.len()).collect();
        self.events_into(t, y, &all, &mut out)?;
        Ok(out)
    }

    /// Values of the event functions `which` (indices into [`Machine::functions`]) at
    /// `(t, y)` into `out[..which.len()]`; the equivalent control is evaluated only when a
    /// bound of a sliding axis is asked for.
    pub(super) fn events_into(
        &self,
        t: f64,
        y: &DVector<f64>,
        which: &[usize],
        out: &mut [f64],
    ) -> Result<(), Stop> {
        let needs_field = which
            .iter()
            .any(|&j| matches!(self.functions[j].1, Which::Upper | Which::Lower));
        let mut guard = self.scratch.borrow_mut();
        let sc = &mut *guard;
        if needs_field && !self.sliding.is_empty() {
            self.relays_in(t, y.as_slice(), sc)?;
        }
        let axes = self.lp.axes();
        for (o, &j) in out.iter_mut().zip(which) {
            let (i, w) = self.functions[j];
            let st = self.states[i];
            let (e1, e2) = (y[i], y[self.n + i]);
            *o = match w {
                Which::Cross => st.side * e1,
                Which::Sigma => st.s * (axes[i].beta() * st.side + e2),
                Which::Upper => 1.0 - sc.s[i],
                Which::Lower => 1.0 + sc.s[i],
            };
        }
        Ok(())
    }

    /// Event function `j` as `b (c + y_k)` when it is affine in one state component `y_k`:
    /// `(k, c, b)`, with the same value as [`Machine::events_into`] bit for bit (`side_i e1_i`:
    /// `(i, 0, side_i)`; `s_i sigma_i`: `(n + i, beta_i side_i, s_i)`); `None` for the bounds
    /// `1 -+ s_i` of a sliding axis's equivalent control.
    /// Number of sliding axes (`slide+-` and `rest`).
    pub(super) fn sliding_count(&self) -> usize {
        self.sliding.len()
    }

    /// Event function `j` as `1 + c s_i` when it is a bound of a sliding axis's equivalent
    /// control: `(i, c)` with `c = -1` for `1 - s_i`, `+1` for `1 + s_i`.
    pub(super) fn bound(&self, j: usize) -> Option<(usize, f64)> {
        match self.functions[j] {
            (i, Which::Upper) => Some((i, -1.0)),
            (i, Which::Lower) => Some((i, 1.0)),
            _ => None,
        }
    }

    pub(super) fn linear(&self, j: usize) -> Option<(usize, f64, f64)> {
        let (i, w) = self.functions[j];
        let st = self.states[i];
        match w {
            Which::Cross => Some((i, 0.0, st.side)),
            Which::Sigma => Some((self.n + i, self.lp.axes()[i].beta() * st.side, st.s)),
            Which::Upper | Which::Lower => None,
        }
    }

    pub(super) fn sample(&self, t: f64, y: &DVector<f64>) -> Result<Sample, Stop> {
        let (af, s) = self.relays(t, y)?;
        let (q, dq) = self.absolute(t, y);
        let axes = self.lp.axes();
        let sigma = DVector::from_fn(self.n, |i, _| {
            let e1 = y[i];
            let sgn = if e1 > 0.0 {
                1.0
            } else if e1 < 0.0 {
                -1.0
            } else {
                0.0
            };
            axes[i].beta() * sgn + y[self.n + i]
        });
        Ok(Sample {
            t,
            u: af.command(axes, &s),
            tau: af.torque(&s),
            sigma,
            q,
            dq,
            modes: self.modes(),
        })
    }

    pub(super) fn modes(&self) -> Vec<Mode> {
        self.states.iter().map(|s| s.mode).collect()
    }

    /// [`Machine::modes`] into `out` (cleared first).
    pub(super) fn modes_into(&self, out: &mut Vec<Mode>) {
        out.clear();
        out.extend(self.states.iter().map(|s| s.mode));
    }

    /// Puts axis `i` at rest at `e_i = 0` if the joint equivalent control there lies in
    /// `[-1, 1]` (Filippov at the origin); otherwise leaves everything unchanged.
    fn try_rest(&mut self, i: usize, t: f64, y: &mut DVector<f64>) -> Result<bool, Stop> {
        let saved = (self.states[i], y[self.n + i]);
        self.states[i] = AxisState {
            mode: Mode::Rest,
            side: 0.0,
            s: 0.0,
        };
        y[self.n + i] = 0.0;
        self.rebuild();
        let s = self.relays(t, y)?.1;
        if s[i].abs() <= 1.0 {
            return Ok(true);
        }
        (self.states[i], y[self.n + i]) = saved;
        self.rebuild();
        Ok(false)
    }

    /// The sliding axes (`slide+-` and `rest`) as candidates of a joint decision (both
    /// relays when they leave).
    fn candidates(&self) -> Vec<Candidate> {
        self.sliding
            .iter()
            .map(|&j| Candidate {
                axis: j,
                relays: vec![1.0, -1.0],
                may_slide: true,
            })
            .collect()
    }

    /// Sets the roles decided for `cands` ([`super::filippov`]): an axis that slides keeps or
    /// takes its sliding mode (`rest` when its `side` is 0, `e2 = -+beta` imposed on a line), an
    /// axis that is free takes its relay (`side` = the relay when it leaves the origin).
    /// Returns the events: `entered` for a free candidate that slides, `switched` for one whose
    /// relay changes, `slide_exit` for a sliding one that leaves.
    fn set_roles(
        &mut self,
        cands: &[Candidate],
        slides: &[bool],
        s: &DVector<f64>,
        y: &mut DVector<f64>,
        entered: Kind,
        switched: Kind,
    ) -> Vec<(usize, Kind)> {
        let n = self.n;
        let mut out = Vec::new();
        for (c, &sl) in cands.iter().zip(slides) {
            let j = c.axis;
            let st = self.states[j];
            let beta = self.lp.axes()[j].beta();
            if sl {
                if !st.sliding() {
                    self.states[j] = if st.side == 0.0 {
                        (y[j], y[n + j]) = (0.0, 0.0);
                        AxisState {
                            mode: Mode::Rest,
                            side: 0.0,
                            s: 0.0,
                        }
                    } else {
                        y[n + j] = -beta * st.side;
                        AxisState {
                            mode: if st.side > 0.0 {
                                Mode::SlidePlus
                            } else {
                                Mode::SlideMinus
                            },
                            side: st.side,
                            s: st.s,
                        }
                    };
                    out.push((j, entered));
                }
                continue;
            }
            let r = s[j];
            let side = if st.side == 0.0 || st.mode == Mode::Rest {
                r
            } else {
                st.side
            };
            if st.sliding() {
                self.states[j] = AxisState::free(r, side);
                out.push((j, Kind::SlideExit));
            } else {
                if st.side != 0.0 {
                    // On its line at this instant (the event's constraint).
                    y[n + j] = -beta * st.side;
                }
                self.states[j] = AxisState::free(r, side);
                if r != st.s || entered == Kind::Accumulation {
                    out.push((j, switched));
                }
            }
        }
        self.rebuild();
        out
    }

    /// A free axis `i` reaches its sliding line `sigma_i = 0` (`e2_i = -+beta_i` imposed): the
    /// roles of `i` (slide, or cross with the opposite relay) and of every sliding axis (stay,
    /// or leave with a consistent relay) are decided jointly ([`super::filippov`]). With no
    /// consistent assignment `i` crosses (kind `switch`) and the sliding axes keep sliding,
    /// followed by an `inconsistent` event; with several, the rule's choice is followed by an
    /// `ambiguous` event.
    fn reach_line(
        &mut self,
        i: usize,
        t: f64,
        y: &mut DVector<f64>,
    ) -> Result<Vec<(usize, Kind)>, Stop> {
        let st = self.states[i];
        let n = self.n;
        let axes = self.lp.axes();
        y[n + i] = -axes[i].beta() * st.side;
        let mut cands = vec![Candidate {
            axis: i,
            relays: vec![-st.s],
            may_slide: true,
        }];
        // Free axes on their own line at this instant (within `ON_LINE beta_k`) are decided
        // with `i`: several axes reaching their lines together.
        for (k, sk) in self.states.iter().enumerate() {
            let sigma = axes[k].beta() * sk.side + y[n + k];
            if k != i && !sk.sliding() && sigma.abs() <= ON_LINE * axes[k].beta() {
                cands.push(Candidate {
                    axis: k,
                    relays: vec![-sk.s, sk.s],
                    may_slide: true,
                });
            }
        }
        let (af, s) = self.relays(t, y)?;
        cands.extend(self.candidates());
        let (d, note) = match decide(&af, &s, &[], &cands) {
            Outcome::Unique(d) => (d, None),
            Outcome::Several(d) => (d, Some(Kind::Ambiguous)),
            Outcome::None => {
                self.states[i] = AxisState::free(-st.s, st.side);
                self.rebuild();
                return Ok(vec![(i, Kind::Switch), (i, Kind::Inconsistent)]);
            }
        };
        let mut out = self.set_roles(&cands, &d.slides, &d.s, y, Kind::SlideStart, Kind::Switch);
        out.sort_by_key(|&(j, _)| j != i);
        out.extend(note.map(|k| (i, k)));
        Ok(out)
    }

    /// After a slide exit, the remaining sliding axes are decided jointly (each stays or
    /// leaves with a consistent relay); none consistent keeps them (`inconsistent` event).
    fn redecide_sliding(
        &mut self,
        t: f64,
        y: &mut DVector<f64>,
    ) -> Result<Vec<(usize, Kind)>, Stop> {
        if self.sliding.is_empty() {
            return Ok(Vec::new());
        }
        let (af, s) = self.relays(t, y)?;
        let cands = self.candidates();
        let first = cands[0].axis;
        Ok(match decide(&af, &s, &[], &cands) {
            Outcome::Unique(d) => {
                self.set_roles(&cands, &d.slides, &d.s, y, Kind::SlideStart, Kind::Switch)
            }
            Outcome::Several(d) => {
                let mut out =
                    self.set_roles(&cands, &d.slides, &d.s, y, Kind::SlideStart, Kind::Switch);
                out.push((first, Kind::Ambiguous));
                out
            }
            Outcome::None => vec![(first, Kind::Inconsistent)],
        })
    }

    /// The continuation at the limit of a detected accumulation of switchings
    /// ([`super::accumulation`]): each axis of `limits` is put on its limit set (its sliding
    /// line, `e2 = -+beta`, or its origin, `e = 0`), then the roles of these axes and of the
    /// sliding ones are decided jointly. Returns the events (`accumulation` for every limit
    /// axis, `slide_exit` for a sliding axis that leaves, an `ambiguous` event after a rule's
    /// choice), or `None` when no assignment is consistent (the state is left unchanged).
    pub(super) fn accumulate(
        &mut self,
        limits: &[(usize, bool)],
        t: f64,
        y: &mut DVector<f64>,
    ) -> Result<Option<Vec<(usize, Kind)>>, Stop> {
        let saved = (self.states.clone(), y.clone());
        let n = self.n;
        let mut cands = Vec::new();
        for &(j, origin) in limits {
            let st = self.states[j];
            if st.sliding() {
                continue;
            }
            if origin {
                (y[j], y[n + j]) = (0.0, 0.0);
                self.states[j].side = 0.0;
            } else {
                y[n + j] = -self.lp.axes()[j].beta() * st.side;
            }
            cands.push(Candidate {
                axis: j,
                relays: vec![1.0, -1.0],
                may_slide: true,
            });
        }
        cands.extend(self.candidates());
        let (af, s) = self.relays(t, y)?;
        let (d, note) = match decide(&af, &s, &[], &cands) {
            Outcome::Unique(d) => (d, None),
            Outcome::Several(d) => (d, Some(Kind::Ambiguous)),
            Outcome::None => {
                (self.states, *y) = saved;
                self.rebuild();
                return Ok(None);
            }
        };
        let mut out = self.set_roles(
            &cands,
            &d.slides,
            &d.s,
            y,
            Kind::Accumulation,
            Kind::Accumulation,
        );
        if let Some(k) = note {
            out.push((cands[0].axis, k));
        }
        Ok(Some(out))
    }

    /// Applies the event `(i, w)` at `(t, y)`: imposes its constraint on `y`, updates the
    /// discrete state and writes the events recorded, `(axis, kind)`, into `out` (cleared
    /// first), the event's own first (a line reached or a slide exit can change other axes at
    /// the same instant, [`super::filippov`]). An axis crossing, the common event, allocates
    /// nothing.
    pub(super) fn transition(
        &mut self,
        i: usize,
        w: Which,
        t: f64,
        y: &mut DVector<f64>,
        out: &mut Vec<(usize, Kind)>,
    ) -> Result<(), Stop> {
        out.clear();
        let kinds = self.transition_kinds(i, w, t, y)?;
        match kinds {
            Transition::One(event) => out.push(event),
            Transition::Several(events) => out.extend(events),
        }
        Ok(())
    }

    /// [`Machine::transition`]'s state change and events.
    fn transition_kinds(
        &mut self,
        i: usize,
        w: Which,
        t: f64,
        y: &mut DVector<f64>,
    ) -> Result<Transition, Stop> {
        let n = self.n;
        let beta = self.lp.axes()[i].beta();
        let st = self.states[i];
        let kind = match (st.sliding(), w) {
            (false, Which::Cross) => {
                y[i] = 0.0;
                let e2 = y[n + i];
                let side = -st.side;
                if self.rest_fraction > 0.0
                    && e2.abs() <= self.rest_fraction * beta
                    && self.try_rest(i, t, y)?
                {
                    Kind::RestStart
                } else {
                    // A free axis stays free: its event functions are the same, only its relay
                    // value (and the offset of the closed form) change.
                    let (s, kind) = if e2.abs() <= beta {
                        (side, Kind::Switch)
                    } else {
                        (st.s, Kind::Axis)
                    };
                    self.states[i] = AxisState::free(s, side);
                    self.relay_values[i] = s;
                    self.update_offset();
                    debug_assert!(
                        self.functions.iter().copied().eq(watched(&self.states)),
                        "the event functions of a free axis after its crossing"
                    );
                    return Ok(Transition::One((i, kind)));
                }
            }
            (false, _) => return self.reach_line(i, t, y).map(Transition::Several),
            (true, Which::Cross) => {
                y[i] = 0.0;
                self.states[i] = AxisState::free(-st.side, -st.side);
                Kind::SlideEnd
            }
            (true, _) => {
                let s = if w == Which::Upper { 1.0 } else { -1.0 };
                self.states[i] = AxisState::free(s, st.side);
                if st.mode == Mode::Rest {
                    // From `e = 0` the axis leaves in the direction of its free acceleration
                    // `e2_i' = a_i + (G s)_i - xd''_i` at the exit (the other sliding axes
                    // on their equivalent controls).
                    self.rebuild();
                    let (af, sv) = self.relays(t, y)?;
                    let acc = af.acceleration(&sv)[i] - af.xd[2][i];
                    self.states[i].side = if acc == 0.0 { s } else { acc.signum() };
                }
                self.rebuild();
                let mut out = vec![(i, Kind::SlideExit)];
                out.extend(self.redecide_sliding(t, y)?);
                return Ok(Transition::Several(out));
            }
        };
        self.rebuild();
        Ok(Transition::One((i, kind)))
    }
}

/// The event functions watched in the discrete states `states`, axis by axis (module docs):
/// a free axis its crossing and its line, a sliding one its crossing and both bounds, an axis
/// at rest its bounds.
fn watched(states: &[AxisState]) -> impl Iterator<Item = (usize, Which)> + '_ {
    states.iter().enumerate().flat_map(|(i, st)| {
        let w: &[Which] = match st.mode {
            Mode::Rest => &[Which::Upper, Which::Lower],
            Mode::SlidePlus | Mode::SlideMinus => &[Which::Cross, Which::Upper, Which::Lower],
            _ => &[Which::Cross, Which::Sigma],
        };
        w.iter().map(move |&w| (i, w))
    })
}

/// [`free_rhs`] with its terms, for the current discrete state ([`Machine::free_field`]).
#[derive(Debug, Clone, Copy)]
pub(super) struct FreeField<'m> {
    k: &'m [f64],
    a1: &'m [f64],
    diagonal: bool,
    n: usize,
}

impl FreeField<'_> {
    /// The field at `y` into `out` ([`free_rhs`]).
    #[inline]
    pub(super) fn eval(&self, y: &[f64], out: &mut [f64]) -> Result<(), Stop> {
        by_dof!(self.n, |dim| free_rhs(
            dim,
            self.k,
            self.a1,
            self.diagonal,
            y,
            out
        ))
    }
}

/// The field with every axis free and the closed loop in closed form
/// ([`Machine::free_offset`]): `e1' = e2`, `e2' = k + A1 e2` (`A1` column-major, `(i, j)` at
/// `i + j n`; with `diagonal`, its off-diagonal entries are zeros and are skipped), the
/// quadratures' `z' = 0`.
///
/// The quadratures are 0 on every step of free axes and are not read. A state that is not
/// finite is `NonFinite`: `e1` is checked, and `e2` through `e2'`, since every `e2_j` enters
/// `e2_j'` (`0 x inf` and `0 x NaN` are NaN).
#[inline]
fn free_rhs<D: Dof>(
    dim: D,
    k: &[f64],
    a1: &[f64],
    diagonal: bool,
    y: &[f64],
    out: &mut [f64],
) -> Result<(), Stop> {
    let n = dim.get();
    if !all_finite(&y[..n]) {
        return Err(Stop::NonFinite);
    }
    let (k, a1, e2) = (&k[..n], &a1[..n * n], &y[n..2 * n]);
    let (de1, rest) = out[..3 * n].split_at_mut(n);
    let (de2, dz) = rest.split_at_mut(n);
    for i in 0..n {
        let v = if diagonal {
            k[i] + a1[i + i * n] * e2[i]
        } else {
            let mut v = k[i];
            for j in 0..n {
                v += a1[i + j * n] * e2[j];
            }
            v
        };
        if !v.is_finite() {
            return Err(Stop::NonFinite);
        }
        de1[i] = e2[i];
        de2[i] = v;
        dz[i] = 0.0;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Axis;
    use crate::robot::Torsional;

    /// The closed-form field of free axes: `e2' = k + A1 e2`, `e1' = e2`, `z' = 0`, the same
    /// with `A1` diagonal and its zeros skipped; a state (`e1` or `e2`) or a result that is
    /// not finite is `NonFinite`, for a run-time and a compile-time `n`.
    #[test]
    fn free_rhs_is_the_affine_field_and_refuses_non_finite_values() {
        // Two axes: `k = (1, -2)`, `A1 = [[-3, 0.5], [0, -4]]` (column-major), and its
        // diagonal.
        let k = [1.0, -2.0];
        let y = [0.1, 0.2, 2.0, -1.0, 0.0, 0.0];
        let cases = [
            (
                [-3.0, 0.0, 0.5, -4.0],
                false,
                [2.0, -1.0, 1.0 - 6.0 - 0.5, -2.0 + 4.0],
            ),
            (
                [-3.0, 0.0, 0.0, -4.0],
                true,
                [2.0, -1.0, 1.0 - 6.0, -2.0 + 4.0],
            ),
        ];
        for (a1, diagonal, want) in cases {
            for run_time in [false, true] {
                let field = |y: &[f64], out: &mut [f64]| {
                    if run_time {
                        free_rhs(2usize, &k, &a1, diagonal, y, out)
                    } else {
                        free_rhs(crate::robot::dof::Fixed::<2>, &k, &a1, diagonal, y, out)
                    }
                };
                let mut out = [9.0; 6];
                assert!(field(&y, &mut out).is_ok());
                assert_eq!(out[..4], want);
                assert_eq!(out[4..], [0.0, 0.0]);
                for (at, bad) in [
                    (0, f64::NAN),
                    (1, f64::INFINITY),
                    (2, f64::NAN),
                    (3, f64::NEG_INFINITY),
                ] {
                    let mut y_bad = y;
                    y_bad[at] = bad;
                    assert!(
                        matches!(field(&y_bad, &mut out), Err(Stop::NonFinite)),
                        "{bad} at {at}, diagonal {diagonal}"
                    );
                }
                // Finite state, overflowing field.
                let mut huge = y;
                huge[2] = f64::MAX;
                assert!(matches!(field(&huge, &mut out), Err(Stop::NonFinite)));
            }
        }
    }

    /// An axis crossing at `e2 = 0` exactly (where the joint equivalent control at the origin
    /// is 0): `rest_start` with a positive `rest_fraction`, a plain `switch` with 0.
    #[test]
    fn rest_fraction_zero_disables_the_rest_rule() {
        let plant = Torsional::new(1.0, 0.5).unwrap();
        let axis = Axis::new(0.5, 2.0, 0.5, 0.0).unwrap();
        let refs: Vec<crate::robot::AxisReference> = vec![Box::new(0.0)];
        let lp = ClosedLoop::new(&plant, &plant, vec![axis], refs, None).unwrap();
        for (fraction, want) in [(1e-9, Kind::RestStart), (0.0, Kind::Switch)] {
            let mut m = Machine::new(&lp, vec![AxisState::free(1.0, 1.0)], fraction);
            // `(e1, e2, z)`: the state with its quadrature.
            let mut y = DVector::from_row_slice(&[0.0, 0.0, 0.0]);
            let mut kind = Vec::new();
            m.transition(0, Which::Cross, 0.0, &mut y, &mut kind)
                .ok()
                .unwrap();
            assert_eq!(kind, vec![(0, want)], "rest_fraction {fraction}");
        }
    }
}

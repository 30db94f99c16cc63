//! The discrete state of the closed loop between events and its transitions (the *apply*
//! part of the stepper): the relay value or sliding set of every axis, the smooth vector field
//! of that state, the event functions whose sign changes end it, and the transition each
//! event makes (module docs of [`super`]).

use super::super::control::{Affine, ClosedLoop};
use super::{Kind, Sample};
use crate::error::CoreError;
use crate::mode::Mode;
use nalgebra::DVector;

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

/// The discrete state of every axis and what derives from it: the sliding set and the event
/// functions `(axis, which)` watched on the current segment.
pub(super) struct Machine<'l, 'a> {
    lp: &'l ClosedLoop<'a>,
    n: usize,
    states: Vec<AxisState>,
    sliding: Vec<usize>,
    /// The event functions of the current segment, in the order of [`Machine::events`].
    pub(super) functions: Vec<(usize, Which)>,
    rest_fraction: f64,
}

fn split(y: &DVector<f64>, n: usize) -> (DVector<f64>, DVector<f64>) {
    (y.rows(0, n).into_owned(), y.rows(n, n).into_owned())
}

impl<'l, 'a> Machine<'l, 'a> {
    /// The machine of the axis states `states` (sliding set and event functions built).
    pub(super) fn new(lp: &'l ClosedLoop<'a>, states: Vec<AxisState>, rest_fraction: f64) -> Self {
        let mut m = Self {
            lp,
            n: states.len(),
            states,
            sliding: Vec::new(),
            functions: Vec::new(),
            rest_fraction,
        };
        m.rebuild();
        m
    }

    /// Absolute `(q, q')` of the error state `y = (e1, e2)` at `t`.
    pub(super) fn absolute(&self, t: f64, y: &DVector<f64>) -> (DVector<f64>, DVector<f64>) {
        let xd = self.lp.reference(t);
        let (e1, e2) = split(y, self.n);
        (e1 + &xd[0], e2 + &xd[1])
    }

    fn rebuild(&mut self) {
        self.sliding = (0..self.n).filter(|&i| self.states[i].sliding()).collect();
        self.functions.clear();
        for (i, st) in self.states.iter().enumerate() {
            match st.mode {
                Mode::Rest => {}
                Mode::SlidePlus | Mode::SlideMinus => self.functions.push((i, Which::Cross)),
                _ => {
                    self.functions.push((i, Which::Cross));
                    self.functions.push((i, Which::Sigma));
                }
            }
            if st.sliding() {
                self.functions.push((i, Which::Upper));
                self.functions.push((i, Which::Lower));
            }
        }
    }

    /// Relay values (free ones held, sliding ones equivalent) and the affine field.
    fn relays(&self, t: f64, y: &DVector<f64>) -> Result<(Affine, DVector<f64>), Stop> {
        if y.iter().any(|v| !v.is_finite()) {
            return Err(Stop::NonFinite);
        }
        let (q, dq) = self.absolute(t, y);
        let af = self.lp.affine(t, &q, &dq)?;
        let mut s = DVector::from_fn(self.n, |i, _| self.states[i].s);
        af.equivalent(&mut s, &self.sliding)?;
        Ok((af, s))
    }

    pub(super) fn rhs(&self, t: f64, y: &DVector<f64>) -> Result<DVector<f64>, Stop> {
        let (af, s) = self.relays(t, y)?;
        let dde = af.acceleration(&s) - &af.xd[2];
        if dde.iter().any(|v| !v.is_finite()) {
            return Err(Stop::NonFinite);
        }
        let mut out = DVector::zeros(2 * self.n);
        out.rows_mut(0, self.n).copy_from(&y.rows(self.n, self.n));
        out.rows_mut(self.n, self.n).copy_from(&dde);
        Ok(out)
    }

    /// Values of the event functions at `(t, y)` (module docs).
    pub(super) fn events(&self, t: f64, y: &DVector<f64>) -> Result<Vec<f64>, Stop> {
        let s = if self.sliding.is_empty() {
            None
        } else {
            Some(self.relays(t, y)?.1)
        };
        let axes = self.lp.axes();
        Ok(self
            .functions
            .iter()
            .map(|&(i, w)| {
                let st = self.states[i];
                let (e1, e2) = (y[i], y[self.n + i]);
                match w {
                    Which::Cross => st.side * e1,
                    Which::Sigma => st.s * (axes[i].beta() * st.side + e2),
                    Which::Upper => 1.0 - s.as_ref().map_or(0.0, |s| s[i]),
                    Which::Lower => 1.0 + s.as_ref().map_or(0.0, |s| s[i]),
                }
            })
            .collect())
    }

    /// Event function `j` as `b (c + y_k)` when it is affine in one state component `y_k`:
    /// `(k, c, b)`, with the same value as [`Machine::events`] bit for bit (`side_i e1_i`:
    /// `(i, 0, side_i)`; `s_i sigma_i`: `(n + i, beta_i side_i, s_i)`); `None` for the bounds
    /// `1 -+ s_i` of a sliding axis's equivalent control.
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

    /// Applies the event `(i, w)` at `(t, y)`: imposes its constraint on `y`, updates the
    /// discrete state and returns the kind recorded.
    pub(super) fn transition(
        &mut self,
        i: usize,
        w: Which,
        t: f64,
        y: &mut DVector<f64>,
    ) -> Result<Kind, Stop> {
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
                } else if e2.abs() <= beta {
                    self.states[i] = AxisState::free(side, side);
                    Kind::Switch
                } else {
                    self.states[i] = AxisState::free(st.s, side);
                    Kind::Axis
                }
            }
            (false, _) => {
                y[n + i] = -beta * st.side;
                let (af, s) = self.relays(t, y)?;
                let rate = |si: f64| -> Result<f64, Stop> {
                    let mut s = s.clone();
                    s[i] = si;
                    af.equivalent(&mut s, &self.sliding)?;
                    Ok(af.acceleration(&s)[i] - af.xd[2][i])
                };
                if rate(1.0)? < 0.0 && rate(-1.0)? > 0.0 {
                    self.states[i] = AxisState {
                        mode: if st.side > 0.0 {
                            Mode::SlidePlus
                        } else {
                            Mode::SlideMinus
                        },
                        side: st.side,
                        s: st.s,
                    };
                    Kind::SlideStart
                } else {
                    self.states[i] = AxisState::free(-st.s, st.side);
                    Kind::Switch
                }
            }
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
                Kind::SlideExit
            }
        };
        self.rebuild();
        Ok(kind)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Axis;
    use crate::robot::Torsional;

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
            let mut y = DVector::from_row_slice(&[0.0, 0.0]);
            let kind = m.transition(0, Which::Cross, 0.0, &mut y).ok().unwrap();
            assert_eq!(kind, want, "rest_fraction {fraction}");
        }
    }
}

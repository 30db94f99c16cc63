//! The first event on an accepted step (the *locate* part of the stepper).
//!
//! The event functions of the current discrete state ([`Machine::events`]) are sampled on the
//! step's dense output at [`EVENT_SAMPLES`] equal sub-intervals, so that a pair of crossings
//! inside one step is not missed. On the first sub-interval where some function is negative at
//! its right end, each such function's crossing is refined by the Illinois method on the dense
//! output to a bracket of a few ulps in time (a function already negative at the left end
//! crosses there), and the earliest crossing is the event.

use super::machine::{Machine, Stop};
use super::step::Accepted;
use nalgebra::DVector;

/// Sub-intervals of every accepted step on which the event functions are sampled.
pub(super) const EVENT_SAMPLES: usize = 8;

/// An event located on a step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct Found {
    /// The first point past the crossing (right end of the final bracket), s.
    pub(super) t: f64,
    /// Index of the event function in [`Machine::functions`].
    pub(super) function: usize,
}

/// The first event on `step`, which starts from `y0` (the state at `step.t0`), or `None`.
///
/// # Errors
/// The field or a model failing on the dense output.
pub(super) fn locate(
    m: &Machine<'_, '_>,
    y0: &DVector<f64>,
    step: &Accepted,
) -> Result<Option<Found>, Stop> {
    let mut found: Option<Found> = None;
    let mut ta = step.t0;
    let mut ga = m.events(step.t0, y0)?;
    for k in 1..=EVENT_SAMPLES {
        let tb = if k == EVENT_SAMPLES {
            step.t1
        } else {
            step.t0 + step.h * (k as f64) / (EVENT_SAMPLES as f64)
        };
        let gb = m.events(step.field_time(tb), &step.state(tb))?;
        for j in (0..gb.len()).filter(|&j| gb[j] < 0.0) {
            let t = if ga[j] < 0.0 {
                ta
            } else {
                let mut phi = |s: f64| -> Result<f64, Stop> {
                    Ok(m.events(step.field_time(s), &step.state(s))?[j])
                };
                illinois(&mut phi, ta, ga[j], tb, gb[j])?
            };
            if found.is_none_or(|f| t < f.t) {
                found = Some(Found { t, function: j });
            }
        }
        if found.is_some() {
            break;
        }
        ta = tb;
        ga = gb;
    }
    Ok(found)
}

/// Illinois (modified regula falsi) root of `phi` on `[a, b]` with `phi(a) >= 0 > phi(b)`;
/// returns the right end of the final bracket (the first point past the crossing), within a
/// few ulps of the root.
fn illinois(
    phi: &mut impl FnMut(f64) -> Result<f64, Stop>,
    mut a: f64,
    mut fa: f64,
    mut b: f64,
    mut fb: f64,
) -> Result<f64, Stop> {
    let mut side = 0i8;
    for _ in 0..200 {
        if b - a <= 4.0 * f64::EPSILON * a.abs().max(b.abs()).max(f64::MIN_POSITIVE) {
            break;
        }
        let mut c = (a * fb - b * fa) / (fb - fa);
        if !(c > a && c < b) {
            c = 0.5 * (a + b);
        }
        let fc = phi(c)?;
        if fc >= 0.0 {
            a = c;
            fa = fc;
            if side == 1 {
                fb *= 0.5;
            }
            side = 1;
        } else {
            b = c;
            fb = fc;
            if side == -1 {
                fa *= 0.5;
            }
            side = -1;
        }
    }
    Ok(b)
}

#[cfg(test)]
mod tests {
    use super::super::Options;
    use super::super::stepper::Stepper;
    use super::*;
    use crate::robot::{AxisReference, ClosedLoop, Torsional};
    use crate::{Axis, Trajectory};

    /// Steps a one-axis run from `(0.5, 1.5)` until a step holds an event: the located time is
    /// the exact engine's first event time, its event function is negative there and not a
    /// few ulps before (the bracket of the Illinois refinement).
    #[test]
    fn the_first_event_on_a_step_is_the_exact_one_to_a_few_ulps() {
        let plant = Torsional::new(1.0, 0.5).unwrap();
        let axis = Axis::new(0.5, 2.0, 0.5, 0.0).unwrap();
        let refs: Vec<AxisReference> = vec![Box::new(0.0)];
        let lp = ClosedLoop::new(&plant, &plant, vec![axis], refs, None).unwrap();
        let o = Options::new(5.0, 1e-12, 1e-20, 100, 10_000, vec![]).unwrap();
        let (q0, dq0) = (DVector::from_element(1, 0.5), DVector::from_element(1, 1.5));
        let mut st = Stepper::new(&lp, &q0, &dq0, &o).unwrap();
        let (step, found) = loop {
            let step = st.step(5.0).ok().unwrap();
            if let Some(f) = locate(&st.m, &st.y, &step).ok().unwrap() {
                break (step, f);
            }
            st.t = step.t1;
            st.y = step.end_state().clone();
            st.f0 = step.end_field().clone();
        };
        let exact = Trajectory::simulate(
            axis,
            nalgebra::Vector2::new(0.5, 1.5),
            crate::Options::new(Some(5.0), None, 10).unwrap(),
        )
        .unwrap();
        let t_exact = exact.events()[1].t;
        assert!((found.t - t_exact).abs() < 1e-9, "{} vs {t_exact}", found.t);
        let g = |s: f64| st.m.events(s, &step.state(s)).ok().unwrap()[found.function];
        assert!(g(found.t) < 0.0);
        assert!(g(found.t - 8.0 * f64::EPSILON * found.t) >= 0.0);
    }
}

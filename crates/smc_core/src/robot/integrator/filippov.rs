//! The joint Filippov decision: which axes of a candidate set slide, and which leave with which
//! relay, at one instant.
//!
//! On the closed loop `e2' = a + G s - xd''` ([`Affine`]), every candidate axis `i` of the set
//! `C` (axes on their switching surface at this instant: a sliding line `sigma_i = 0`, or the
//! origin `e_i = 0`; `sigma_i' = e2_i'` on both) takes one of three roles:
//! * it slides (`i` in `S`): `e2_i' = 0`, with the equivalent control `s_i` in `[-1, 1]`;
//! * it is free with `s_i = +1`, which is consistent when `e2_i' > 0` (the motion enters the
//!   region `sigma_i > 0` where the relay is `+1`);
//! * it is free with `s_i = -1`, consistent when `e2_i' < 0`.
//!
//! Axes outside `C` keep their relay (free) or are held in their sliding set as given. The
//! equivalent controls on `S` solve `G_SS s_S = xd''_S - a_S - G_SN s_N` jointly with the
//! held sliding axes (a small linear complementarity problem). It is solved by enumerating the
//! `3^|C|` role assignments (`|C| <= 6`: at most 729 solves of at most 6x6 systems; beyond,
//! the candidate set is cut to its first six axes, the others keeping their state).
//!
//! **Rule** when several assignments are consistent (a non-unique Filippov continuation): the
//! largest `S`, then the first in the enumeration order (for each axis in `C` in index order:
//! slide, then the relay of its `preferred` side); when none is consistent: the caller's
//! fallback. Both are reported ([`Outcome`]).

use super::super::control::Affine;
use nalgebra::DVector;

/// At most this many candidate axes are decided jointly (`3^6 = 729` assignments).
pub(super) const MAX_CANDIDATES: usize = 6;

/// Slack on `|s_i| <= 1` for the equivalent control (the bound reached exactly is sliding).
const BOUND_SLACK: f64 = 1e-12;

/// One candidate axis: its index and the relay values it may take when free (`+1`, `-1`, or
/// both, the preferred first).
#[derive(Debug, Clone)]
pub(super) struct Candidate {
    pub(super) axis: usize,
    /// The free relays allowed (tried in this order after sliding).
    pub(super) relays: Vec<f64>,
    /// May the axis slide?
    pub(super) may_slide: bool,
}

/// The result of a decision.
#[derive(Debug, Clone, PartialEq)]
pub(super) struct Decision {
    /// Relay values of all axes: free ones `+-1`, sliding ones their equivalent control.
    pub(super) s: DVector<f64>,
    /// For each candidate (in order): `true` when it slides.
    pub(super) slides: Vec<bool>,
}

/// How a decision was reached.
#[derive(Debug, Clone, PartialEq)]
pub(super) enum Outcome {
    /// Exactly one consistent assignment.
    Unique(Decision),
    /// Several consistent assignments; the rule's choice.
    Several(Decision),
    /// No consistent assignment.
    None,
}

/// Decides the roles of `cands` at the field `af`, the relays `s` of the axes outside the
/// candidates (free ones) and the sliding set `held` of the axes outside the candidates that
/// keep sliding (module docs).
pub(super) fn decide(
    af: &Affine,
    s: &DVector<f64>,
    held: &[usize],
    cands: &[Candidate],
) -> Outcome {
    let cands = &cands[..cands.len().min(MAX_CANDIDATES)];
    let k = cands.len();
    let total = 3usize.pow(u32::try_from(k).unwrap_or(0));
    let mut best: Option<Decision> = None;
    let mut count = 0usize;
    'assign: for code in 0..total {
        let mut c = code;
        let mut trial = s.clone();
        let mut sliding: Vec<usize> = held.to_vec();
        let mut slides = Vec::with_capacity(k);
        for cand in cands {
            let role = c % 3;
            c /= 3;
            if role == 0 {
                if !cand.may_slide {
                    continue 'assign;
                }
                sliding.push(cand.axis);
                slides.push(true);
            } else {
                let Some(&r) = cand.relays.get(role - 1) else {
                    continue 'assign;
                };
                trial[cand.axis] = r;
                slides.push(false);
            }
        }
        sliding.sort_unstable();
        if af.equivalent(&mut trial, &sliding).is_err() {
            continue;
        }
        if held.iter().any(|&i| trial[i].abs() > 1.0 + BOUND_SLACK) {
            continue;
        }
        let rate = af.acceleration(&trial) - &af.xd[2];
        let ok = cands.iter().zip(&slides).all(|(cand, &sl)| {
            let i = cand.axis;
            if sl {
                trial[i].abs() <= 1.0 + BOUND_SLACK
            } else {
                trial[i] * rate[i] > 0.0
            }
        });
        if !ok {
            continue;
        }
        count += 1;
        let size = slides.iter().filter(|&&b| b).count();
        if best
            .as_ref()
            .is_none_or(|b| b.slides.iter().filter(|&&x| x).count() < size)
        {
            for (cand, &sl) in cands.iter().zip(&slides) {
                if sl {
                    trial[cand.axis] = trial[cand.axis].clamp(-1.0, 1.0);
                }
            }
            best = Some(Decision { s: trial, slides });
        }
    }
    match (best, count) {
        (Some(d), 1) => Outcome::Unique(d),
        (Some(d), _) => Outcome::Several(d),
        (None, _) => Outcome::None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::DMatrix;

    fn affine(a: [f64; 2], g: [[f64; 2]; 2]) -> Affine {
        Affine {
            a: DVector::from_row_slice(&a),
            g: DMatrix::from_row_slice(2, 2, &[g[0][0], g[0][1], g[1][0], g[1][1]]),
            tau0: DVector::zeros(2),
            tau_s: DMatrix::zeros(2, 2),
            ff: DVector::zeros(2),
            xd: [DVector::zeros(2), DVector::zeros(2), DVector::zeros(2)],
        }
    }

    fn both() -> Vec<Candidate> {
        (0..2)
            .map(|axis| Candidate {
                axis,
                relays: vec![1.0, -1.0],
                may_slide: true,
            })
            .collect()
    }

    /// `e2' = a + G s` with `G = -[[1, 2], [-2, 1]]`, `a = (0.1, 0.2)`: each axis alone with
    /// the other's relay at `+-1` would need `|s_i| > 1` (it crosses), jointly
    /// `s = G^-1 (-a)` lies inside the square: the only consistent assignment slides both.
    #[test]
    fn a_set_that_slides_only_jointly_is_found() {
        let af = affine([0.1, 0.2], [[-1.0, -2.0], [2.0, -1.0]]);
        let s = DVector::zeros(2);
        for r in [1.0, -1.0] {
            let mut one = DVector::from_row_slice(&[0.0, r]);
            af.equivalent(&mut one, &[0]).unwrap();
            assert!(one[0].abs() > 1.0, "axis 0 alone slides with s1 = {r}");
        }
        let Outcome::Unique(d) = decide(&af, &s, &[], &both()) else {
            panic!("not unique");
        };
        assert_eq!(d.slides, vec![true, true]);
        // G s = -a by hand: s0 + 2 s1 = 0.1, 2 s0 - s1 = -0.2, so s = (-0.06, 0.08).
        assert!(
            (d.s[0] + 0.06).abs() < 1e-15 && (d.s[1] - 0.08).abs() < 1e-15,
            "{}",
            d.s
        );
    }

    /// A decoupled field decides every axis on its own: with `a = (0.5, -3)` and `G = -I`, axis
    /// 0 slides (`s0 = 0.5`) and axis 1 cannot (it leaves with `s1 = -1`, `e2' = -2 < 0`).
    #[test]
    fn decoupled_axes_decide_independently() {
        let af = affine([0.5, -3.0], [[-1.0, 0.0], [0.0, -1.0]]);
        let Outcome::Unique(d) = decide(&af, &DVector::zeros(2), &[], &both()) else {
            panic!("not unique");
        };
        assert_eq!(d.slides, vec![true, false]);
        assert_eq!(d.s.as_slice(), &[0.5, -1.0]);
    }

    /// A repelling intersection (`G = +I`, `a = 0`): every assignment is consistent; the rule
    /// takes the largest sliding set.
    #[test]
    fn several_consistent_sets_take_the_largest() {
        let af = affine([0.0, 0.0], [[1.0, 0.0], [0.0, 1.0]]);
        let Outcome::Several(d) = decide(&af, &DVector::zeros(2), &[], &both()) else {
            panic!("not several");
        };
        assert_eq!(d.slides, vec![true, true]);
    }

    /// No consistent assignment: a candidate that may not slide and whose only relay moves
    /// the wrong way.
    #[test]
    fn no_consistent_set_is_reported() {
        let af = affine([0.0, 0.0], [[-1.0, 0.0], [0.0, -1.0]]);
        let c = vec![Candidate {
            axis: 0,
            relays: vec![1.0],
            may_slide: false,
        }];
        assert_eq!(decide(&af, &DVector::zeros(2), &[], &c), Outcome::None);
    }
}

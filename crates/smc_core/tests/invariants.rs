//! Property tests of the invariants of SPEC §2 and §4 over random parameters and starts.

use nalgebra::Vector2;
use proptest::prelude::*;
use smc_core::{Axis, EventKind, Mode, Options, Trajectory};

/// Random valid parameters: `alpha = (b beta + |d|)(1 + margin)`.
fn axis_strategy() -> impl Strategy<Value = Axis> {
    (
        0.05..20.0_f64,
        0.01..10.0_f64,
        -0.9..0.9_f64,
        1e-6..10.0_f64,
    )
        .prop_map(|(b, beta, dfrac, margin)| {
            let d = dfrac * b * beta;
            let alpha = (b * beta + d.abs()) * (1.0 + margin);
            Axis::new(b, alpha, beta, d).unwrap()
        })
}

/// Starts: generic, near the origin, on or near the sliding lines, on the x2-axis, corners.
fn start_strategy(beta: f64) -> impl Strategy<Value = Vector2<f64>> {
    let b = beta;
    prop_oneof![
        (-5.0..5.0_f64, -5.0..5.0_f64).prop_map(|(x1, x2)| Vector2::new(x1, x2)),
        (-1e-9..1e-9_f64, -1e-9..1e-9_f64).prop_map(|(x1, x2)| Vector2::new(x1, x2)),
        (-5.0..5.0_f64, -1e-9..1e-9_f64)
            .prop_map(move |(x1, dx)| Vector2::new(x1, -x1.signum() * b + dx)),
        (-5.0..5.0_f64).prop_map(move |x1| Vector2::new(x1, -x1.signum() * b)),
        (-5.0..5.0_f64).prop_map(|x2| Vector2::new(0.0, x2)),
        prop::sample::select(vec![Vector2::new(0.0, b), Vector2::new(0.0, -b)]),
    ]
}

fn case() -> impl Strategy<Value = (Axis, Vector2<f64>, f64)> {
    axis_strategy().prop_flat_map(|axis| {
        (
            Just(axis),
            start_strategy(axis.beta()),
            0.0..(12.0 / axis.b()).min(40.0),
        )
    })
}

fn rel_close(a: f64, b: f64, scale: f64, tol: f64) -> bool {
    (a - b).abs() <= tol * scale.max(1e-300)
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 2000, .. ProptestConfig::default() })]

    #[test]
    fn events_keep_the_spec_invariants((axis, x0, t_end) in case()) {
        let opts = Options::new(Some(t_end), None, 20_000).unwrap();
        let tr = Trajectory::simulate(axis, x0, opts).unwrap();
        let ev = tr.events();
        let beta = axis.beta();
        // Every run of the engine is given back by the replay of a loaded run.
        let back = Trajectory::replay(axis, x0, opts, ev.to_vec());
        prop_assert!(back.as_ref().is_ok_and(|b| b.events() == ev), "{:?}", back.err());
        prop_assert_eq!(ev[0].kind, EventKind::Start);
        prop_assert_eq!(ev[0].t, 0.0);
        prop_assert_eq!(ev[0].mode, Mode::at_start(x0, beta));
        prop_assert!(ev.last().unwrap().kind.is_terminal());
        prop_assert!(ev[..ev.len() - 1].iter().all(|e| !e.kind.is_terminal()));
        for w in ev.windows(2) {
            let (a, e) = (w[0], w[1]);
            prop_assert!(e.t >= a.t, "time decreased: {a:?} -> {e:?}");
            prop_assert!(e.x[0].is_finite() && e.x[1].is_finite());
            // The closed form of the segment carried to the next event's time lands on the
            // recorded event state (checks the roots and the transitions together).
            if !e.kind.is_terminal() || e.kind == EventKind::End {
                let lim = smc_core::engine::advance(&axis, a.x, a.mode, e.t - a.t);
                let scale = a.x.norm().max(beta) + axis.alpha() * (e.t - a.t);
                prop_assert!(
                    (lim - e.x).norm() <= 1e-11 * scale.max(1.0),
                    "left limit {lim:?} vs event {e:?} from {a:?}"
                );
            }
            // V_d never increases (SPEC §4), up to rounding of its terms.
            let (va, ve) = (axis.lyapunov(a.x), axis.lyapunov(e.x));
            let scale = 0.5 * a.x[1] * a.x[1] + axis.alpha() * a.x[0].abs();
            prop_assert!(ve <= va + 1e-12 * scale + 1e-300, "V_d rose: {va} -> {ve}");
            match e.kind {
                EventKind::Switch => {
                    prop_assert_eq!(e.x[0], 0.0);
                    prop_assert!(e.x[1].abs() <= beta);
                }
                EventKind::Axis => {
                    prop_assert_eq!(e.x[0], 0.0);
                    prop_assert!(e.x[1].abs() >= beta * (1.0 - 1e-12));
                    prop_assert_eq!(e.mode, a.mode, "u unchanged across an axis crossing");
                }
                EventKind::SlideStart => {
                    prop_assert_eq!(e.x[1].abs(), beta);
                    let want = if e.x[0] > 0.0 { Mode::SlidePlus } else { Mode::SlideMinus };
                    prop_assert_eq!(e.mode, want);
                    prop_assert_eq!(e.x[1], if e.x[0] > 0.0 { -beta } else { beta });
                }
                EventKind::SlideEnd => {
                    prop_assert_eq!(e.x[0], 0.0);
                    prop_assert!(matches!(a.mode, Mode::SlidePlus | Mode::SlideMinus));
                    // The slide lasts exactly |x1|/beta.
                    let dur = a.x[0].abs() / beta;
                    prop_assert!(rel_close(e.t - a.t, dur, dur.max(a.t) , 1e-12));
                }
                _ => {}
            }
            // gamma+- (disturbed form) constant on free segments.
            let g = match a.mode {
                Mode::SigmaPlus => Some((axis.gamma_plus(a.x), axis.gamma_plus(e.x))),
                Mode::SigmaMinus => Some((axis.gamma_minus(a.x), axis.gamma_minus(e.x))),
                _ => None,
            };
            if let Some((ga, ge)) = g {
                let b = axis.b();
                let scale = b * (b * a.x[0].abs() + a.x[1].abs() + beta) + axis.alpha() * 2.0;
                prop_assert!(rel_close(ga, ge, scale, 1e-9), "gamma drift {ga} -> {ge}");
            }
            // While sliding, dense states stay exactly on the line.
            if matches!(a.mode, Mode::SlidePlus | Mode::SlideMinus) {
                let mid = tr.state_at(0.5 * (a.t + e.t)).unwrap();
                prop_assert_eq!(mid[1], a.x[1]);
            }
        }
        let last = ev.last().unwrap();
        match last.kind {
            EventKind::End => prop_assert_eq!(last.t, t_end),
            EventKind::MaxEvents => {
                prop_assert_eq!(ev.len(), 20_000 + 2);
                let prev = ev[ev.len() - 2];
                prop_assert_eq!((prev.t, prev.x), (last.t, last.x));
            }
            _ => prop_assert!(false, "unexpected status {:?}", last.kind),
        }
    }

    #[test]
    fn settling_is_certified_and_first((axis, x0, _t) in case(), tol in 1e-6..1.0_f64) {
        let opts = Options::new(None, Some(tol), 200_000).unwrap();
        let tr = Trajectory::simulate(axis, x0, opts).unwrap();
        let ev = tr.events();
        let last = ev.last().unwrap();
        let thr = (axis.alpha() - axis.d().abs()) * tol;
        if last.kind == EventKind::Settled {
            let v = axis.lyapunov(last.x);
            prop_assert!(v <= thr * (1.0 + 1e-9) + 1e-300);
            prop_assert!(last.x[0].abs() <= tol * (1.0 + 1e-9));
            // No earlier event satisfied the test.
            for e in &ev[..ev.len() - 1] {
                if e.t < last.t {
                    prop_assert!(axis.lyapunov(e.x) > thr * (1.0 - 1e-12));
                }
            }
        } else {
            prop_assert_eq!(last.kind, EventKind::MaxEvents);
        }
    }
}

#[test]
fn slide_then_oscillation_sequence() {
    // From far away on the right: take-off, cruise on Sigma0+, landing in Sigma00, switches.
    let axis = Axis::new(1.0, 3.0, 1.0, 0.0).unwrap();
    let tr = Trajectory::simulate(
        axis,
        Vector2::new(3.0, 0.0),
        Options::new(Some(8.0), None, 100).unwrap(),
    )
    .unwrap();
    let kinds: Vec<_> = tr.events().iter().map(|e| e.kind).collect();
    assert_eq!(
        &kinds[..4],
        &[
            EventKind::Start,
            EventKind::SlideStart,
            EventKind::SlideEnd,
            EventKind::Switch
        ]
    );
    assert!(
        kinds[4..kinds.len() - 1]
            .iter()
            .all(|k| *k == EventKind::Switch)
    );
    // Remark 2 (corrected): from x2 < -beta the line -beta is reached after
    // ln((alpha - b x2)/(alpha + b beta))/b.
    let tr = Trajectory::simulate(
        axis,
        Vector2::new(5.0, -2.5),
        Options::new(Some(1.0), None, 100).unwrap(),
    )
    .unwrap();
    let e = tr.events()[1];
    assert_eq!(e.kind, EventKind::SlideStart);
    let want = ((3.0_f64 + 2.5) / (3.0 + 1.0)).ln();
    assert!((e.t - want).abs() < 1e-15);
}

#[test]
fn max_events_rule_keeps_what_was_computed() {
    let axis = Axis::new(2.0, 5.0, 1.0, 0.0).unwrap();
    let x0 = Vector2::new(0.0, 1e-3);
    let full =
        Trajectory::simulate(axis, x0, Options::new(Some(1.0), None, 1_000_000).unwrap()).unwrap();
    let n = full.events().len() - 2; // events after the start, terminal excluded
    assert!(n > 10);
    // Exactly enough: completes with `end`.
    let same =
        Trajectory::simulate(axis, x0, Options::new(Some(1.0), None, n as u64).unwrap()).unwrap();
    assert_eq!(same.events(), full.events());
    // One short: the first n-1 events, then max_events at the last one's time and state.
    let cut = Trajectory::simulate(
        axis,
        x0,
        Options::new(Some(1.0), None, n as u64 - 1).unwrap(),
    )
    .unwrap();
    assert_eq!(cut.status(), EventKind::MaxEvents);
    assert_eq!(&cut.events()[..n], &full.events()[..n]);
    let (a, b) = (cut.events()[n - 1], cut.events()[n]);
    assert_eq!((a.t, a.x), (b.t, b.x));
    assert_eq!(b.mode, Mode::MaxEvents);
    // max_events = 0: start then the guard.
    let zero = Trajectory::simulate(axis, x0, Options::new(Some(1.0), None, 0).unwrap()).unwrap();
    assert_eq!(zero.events().len(), 2);
    assert_eq!(zero.status(), EventKind::MaxEvents);
}

#[test]
fn origin_and_zero_horizon_conventions() {
    let axis = Axis::new(2.0, 5.0, 1.0, 0.3).unwrap();
    let o = Vector2::zeros();
    let tr = Trajectory::simulate(axis, o, Options::new(Some(2.0), None, 10).unwrap()).unwrap();
    let ev = tr.events();
    assert_eq!(ev.len(), 2);
    assert_eq!((ev[0].kind, ev[0].mode), (EventKind::Start, Mode::Rest));
    assert_eq!((ev[1].kind, ev[1].t, ev[1].x), (EventKind::End, 2.0, o));
    // Equivalent control at rest cancels the disturbance.
    assert_eq!(tr.control_at(1.0).unwrap(), -0.3);
    let tr = Trajectory::simulate(axis, o, Options::new(None, Some(1e-3), 10).unwrap()).unwrap();
    assert_eq!(tr.events()[1].kind, EventKind::Settled);
    assert_eq!(tr.events()[1].t, 0.0);
    // Already settled at t = 0 away from the origin.
    let x0 = Vector2::new(1e-5, 0.0);
    let tr =
        Trajectory::simulate(axis, x0, Options::new(Some(1.0), Some(1e-3), 10).unwrap()).unwrap();
    assert_eq!(tr.events().len(), 2);
    assert_eq!(
        (tr.events()[1].kind, tr.events()[1].t),
        (EventKind::Settled, 0.0)
    );
    // Zero horizon.
    let tr = Trajectory::simulate(
        axis,
        Vector2::new(1.0, 0.0),
        Options::new(Some(0.0), None, 10).unwrap(),
    )
    .unwrap();
    assert_eq!(tr.events().len(), 2);
    assert_eq!(tr.status(), EventKind::End);
}

#[test]
fn options_and_dense_evaluation_reject_bad_input() {
    let err = |r: Result<Options, smc_core::CoreError>| r.unwrap_err().to_string();
    assert!(err(Options::new(Some(-1.0), None, 1)).contains("t_end"));
    assert!(err(Options::new(Some(f64::NAN), None, 1)).contains("t_end: must be finite"));
    assert!(err(Options::new(None, None, 1)).contains("settle_tol"));
    assert!(err(Options::new(Some(1.0), Some(0.0), 1)).contains("settle_tol"));
    let axis = Axis::new(2.0, 5.0, 1.0, 0.0).unwrap();
    let opts = Options::new(Some(1.0), None, 10).unwrap();
    let x0 = Vector2::new(f64::NAN, 0.0);
    assert!(
        Trajectory::simulate(axis, x0, opts)
            .unwrap_err()
            .to_string()
            .contains("x0")
    );
    let tr = Trajectory::simulate(axis, Vector2::new(0.5, 0.0), opts).unwrap();
    assert!(tr.state_at(1.5).unwrap_err().to_string().contains("times"));
    assert!(tr.state_at(f64::NAN).is_err());
    assert!(tr.state_at(-0.1).is_err());
    assert!(tr.state_at(1.0).is_ok());
}

#[test]
fn control_uses_equivalent_control_while_sliding() {
    let axis = Axis::new(2.0, 5.0, 1.0, 0.4).unwrap();
    let tr = Trajectory::simulate(
        axis,
        Vector2::new(2.0, -1.0),
        Options::new(Some(1.0), None, 10).unwrap(),
    )
    .unwrap();
    assert_eq!(tr.events()[0].mode, Mode::SlidePlus);
    // u_eq = b x2 - d = -2 - 0.4, and |u_eq| < alpha.
    assert_eq!(tr.control_at(0.3).unwrap(), -2.4);
    assert_eq!(tr.state_at(0.5).unwrap(), Vector2::new(1.5, -1.0));
}

/// Long slides and large starts with a small authority and cruise speed (the class of inputs
/// where computing the settled state from the slide time cancels many digits).
fn long_slide_case() -> impl Strategy<Value = (Axis, Vector2<f64>, f64)> {
    (
        0.05..10.0_f64,
        -4.0..-1.0_f64,
        -0.9..0.9_f64,
        1e-3..2.0_f64,
        1.0..4.0_f64,
        -1.0..1.0_f64,
        -8.0..-3.0_f64,
    )
        .prop_map(|(b, log_beta, dfrac, margin, log_x1, x2f, log_tol)| {
            let beta = 10_f64.powf(log_beta);
            let d = dfrac * b * beta;
            let alpha = (b * beta + d.abs()) * (1.0 + margin);
            let axis = Axis::new(b, alpha, beta, d).unwrap();
            let x1 = 10_f64.powf(log_x1) * x2f.signum();
            (
                axis,
                Vector2::new(-x1, x2f * 50.0 * beta),
                10_f64.powf(log_tol),
            )
        })
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 1000, .. ProptestConfig::default() })]

    /// SPEC §2: the settled state satisfies `V_d <= (alpha - |d|) tol` to the last bit, on any
    /// scale of inputs (the state is set on the threshold, the time from it).
    #[test]
    fn the_settled_state_satisfies_the_certificate_exactly((axis, x0, tol) in long_slide_case()) {
        let opts = Options::new(None, Some(tol), 200_000).unwrap();
        let tr = Trajectory::simulate(axis, x0, opts).unwrap();
        let last = tr.events()[tr.events().len() - 1];
        prop_assert!(Trajectory::replay(axis, x0, opts, tr.events().to_vec()).is_ok());
        if last.kind == EventKind::Settled {
            let thr = (axis.alpha() - axis.d().abs()) * tol;
            prop_assert!(axis.lyapunov(last.x) <= thr, "V_d {} > {}", axis.lyapunov(last.x), thr);
            prop_assert!(last.x[0].abs() <= tol);
            prop_assert_eq!(tr.lyapunov_at(last.t).unwrap(), axis.lyapunov(last.x));
        }
    }
}

#[test]
fn the_long_slide_of_the_issue_settles_on_the_threshold() {
    let axis = Axis::new(
        3.841_075_728_999_992,
        0.018_482_370_925_070_05,
        0.001_038_914_146_590_81,
        0.0,
    )
    .unwrap();
    let tol = 6.108_373_165_435_216e-5;
    let opts = Options::new(None, Some(tol), 1_000_000).unwrap();
    let tr = Trajectory::simulate(
        axis,
        Vector2::new(-914.984_608_327_116_2, 62.465_559_031_441_42),
        opts,
    )
    .unwrap();
    let last = tr.events()[tr.events().len() - 1];
    assert_eq!(last.kind, EventKind::Settled);
    let thr = axis.alpha() * tol;
    assert!(axis.lyapunov(last.x) <= thr);
    // On the threshold itself, to rounding: not 2.6e-9 relative below or above it.
    assert!((axis.lyapunov(last.x) - thr).abs() <= 4.0 * f64::EPSILON * thr);
    // The slide lasted |x1_s - x1|/beta (~8.65e5 s).
    let s = tr.events()[1];
    assert_eq!(s.kind, EventKind::SlideStart);
    assert!(((last.t - s.t) - (s.x[0].abs() - last.x[0].abs()) / axis.beta()).abs() < 1e-9);
}

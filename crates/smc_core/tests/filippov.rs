//! Joint Filippov sliding on two switching lines: a constructed 2-DOF plant that slides only
//! jointly (each axis alone would cross its line), checked against the closed-form solution,
//! and the decoupled plant against the exact one-axis engine.

use nalgebra::{DMatrix, DVector, Vector2};
use smc_core::cancel::NEVER;
use smc_core::robot::{AxisReference, ClosedLoop, Kind, Model, RobotOptions, simulate};
use smc_core::{Axis, CoreError, Mode, Options, Trajectory};

/// `M q'' = tau` with a constant inertia `M = P^-1`, `P = [[1, p], [p, 1]]` (`|p| < 1`), no
/// Coriolis, gravity or friction. With the nominal model `M^ = I` the closed loop is
/// `e2' = P (-b e2 - alpha s)` (regulation, `B = b I`): `G = -alpha P`.
struct Coupled(f64);

impl Model for Coupled {
    fn dof(&self) -> usize {
        2
    }
    fn inertia_into(&self, _q: &DVector<f64>, out: &mut DMatrix<f64>) -> Result<(), CoreError> {
        let p = self.0;
        let det = 1.0 - p * p;
        *out = DMatrix::from_row_slice(2, 2, &[1.0, -p, -p, 1.0]) / det;
        Ok(())
    }
    fn coriolis_into(
        &self,
        _q: &DVector<f64>,
        _dq: &DVector<f64>,
        out: &mut DMatrix<f64>,
    ) -> Result<(), CoreError> {
        *out = DMatrix::zeros(2, 2);
        Ok(())
    }
    fn gravity_into(&self, _q: &DVector<f64>, out: &mut DVector<f64>) -> Result<(), CoreError> {
        *out = DVector::zeros(2);
        Ok(())
    }
}

const B: f64 = 2.0;
const ALPHA: f64 = 3.0;
const BETA: f64 = 0.5;
const V0: f64 = 1.5;

fn run(p: f64, t_end: f64, samples: Vec<f64>) -> smc_core::robot::Run {
    run_with(p, t_end, samples, 10_000)
}

fn run_with(p: f64, t_end: f64, samples: Vec<f64>, max_events: u64) -> smc_core::robot::Run {
    let plant = Coupled(p);
    let nominal = Coupled(0.0);
    let axis = Axis::new(B, ALPHA, BETA, 0.0).unwrap();
    let refs: Vec<AxisReference> = vec![Box::new(0.0), Box::new(0.0)];
    let lp = ClosedLoop::new(&plant, &nominal, vec![axis, axis], refs, None).unwrap();
    let o = RobotOptions::new(t_end, 1e-12, 1e-14, max_events, 100_000, samples)
        .unwrap()
        .with_rest_fraction(0.0)
        .unwrap();
    let q0 = DVector::from_element(2, -1.0);
    let dq0 = DVector::from_element(2, V0);
    simulate(&lp, &q0, &dq0, &o, &NEVER).unwrap()
}

/// From `e = (-1, 1.5)` on both axes (`sigma = 1 > 0`, `s = +1`) the velocities fall together,
/// `e2' = (1 + p)(-b e2 - alpha)`, to the lines `e2 = beta` at
/// `t_a = ln((v0 + alpha/b) / (beta + alpha/b)) / ((1 + p) b)`. There, with `p = 0.8`, axis i
/// alone (the other's relay at +1) needs `s_i = (-b beta - p (b beta + alpha)) / alpha
/// = -1.4`: it would cross. Jointly `e2' = 0` gives `s = -b beta / alpha = -1/3` on both (the
/// Filippov convex combination), so both slide at `t_a`, at the cruise speed, with
/// `u = -alpha s = b beta` and `e1 = e1(t_a) + beta (t - t_a)`.
#[test]
fn two_lines_that_slide_only_jointly_are_entered_together() {
    let p = 0.8;
    let k = (1.0 + p) * B;
    let c = ALPHA / B;
    let t_a = ((V0 + c) / (BETA + c)).ln() / k;
    let e1_a = -1.0 + (V0 + c) * (1.0 - (-k * t_a).exp()) / k - c * t_a;
    let samples: Vec<f64> = (1..=10).map(|j| t_a + 0.1 * f64::from(j)).collect();
    let r = run(p, 1.2, samples);
    let kinds: Vec<(Option<usize>, Kind)> = r.events.iter().map(|e| (e.axis, e.kind)).collect();
    assert_eq!(
        kinds,
        vec![
            (None, Kind::Start),
            (Some(0), Kind::SlideStart),
            (Some(1), Kind::SlideStart),
            (None, Kind::End)
        ]
    );
    let entry = r.events.get(1).unwrap();
    assert_eq!(entry.t, r.events.get(2).unwrap().t);
    assert!((entry.t - t_a).abs() < 1e-10, "{} vs {t_a}", entry.t);
    assert_eq!(entry.modes, vec![Mode::SlideMinus, Mode::SlideMinus]);
    for i in 0..2 {
        assert!(
            (entry.q[i] - e1_a).abs() < 1e-10,
            "{} vs {e1_a}",
            entry.q[i]
        );
        assert_eq!(entry.dq[i], BETA);
    }
    // Each axis alone, with the other's relay held at +1, would need |s_i| > 1.
    let plant = Coupled(p);
    let nominal = Coupled(0.0);
    let axis = Axis::new(B, ALPHA, BETA, 0.0).unwrap();
    let refs: Vec<AxisReference> = vec![Box::new(0.0), Box::new(0.0)];
    let lp = ClosedLoop::new(&plant, &nominal, vec![axis, axis], refs, None).unwrap();
    let (q, dq) = (
        DVector::from_column_slice(entry.q),
        DVector::from_column_slice(entry.dq),
    );
    let af = lp.affine(entry.t, &q, &dq).unwrap();
    for i in 0..2 {
        let mut s = DVector::from_element(2, 1.0);
        af.equivalent(&mut s, &[i]).unwrap();
        let alone = (-B * BETA - p * (B * BETA + ALPHA)) / ALPHA;
        assert!((s[i] - alone).abs() < 1e-12 && s[i] < -1.0, "{}", s[i]);
    }
    for smp in &r.samples {
        for i in 0..2 {
            let want = e1_a + BETA * (smp.t - t_a);
            assert!((smp.q[i] - want).abs() < 1e-9, "{} vs {want}", smp.q[i]);
            assert!((smp.u[i] - B * BETA).abs() < 1e-12, "{}", smp.u[i]);
            assert!(smp.sigma[i].abs() < 1e-12, "{}", smp.sigma[i]);
        }
    }
}

/// The same start on the decoupled plant (`p = 0`): both axes reach their lines at the same
/// instant and decide independently; every event of each axis is the exact engine's.
#[test]
fn simultaneous_entries_on_a_decoupled_plant_are_the_exact_engine() {
    let t_end = 6.0;
    let r = run(0.0, t_end, vec![]);
    assert_eq!(r.status(), Kind::End);
    let axis = Axis::new(B, ALPHA, BETA, 0.0).unwrap();
    let exact = Trajectory::simulate(
        axis,
        Vector2::new(-1.0, V0),
        Options::new(Some(t_end), None, 100_000).unwrap(),
    )
    .unwrap();
    let ex = &exact.events()[1..exact.events().len() - 1];
    for i in 0..2 {
        let mine: Vec<_> = r.events.iter().filter(|e| e.axis == Some(i)).collect();
        assert_eq!(mine.len(), ex.len(), "axis {i}");
        for (a, b) in mine.iter().zip(ex) {
            assert_eq!(a.kind.name(), b.kind.name(), "axis {i} at {}", b.t);
            assert!((a.t - b.t).abs() < 1e-8, "axis {i}: {} vs {}", a.t, b.t);
        }
    }
}

/// An event that changes two axes at once never stores more than `max_events` events (the
/// bound the memory check counts): with `max_events = 1` the joint entry keeps its first
/// event and the run stops with `max_events` at that instant.
#[test]
fn a_joint_event_stays_within_max_events() {
    let r = run_with(0.8, 1.2, vec![], 1);
    let kinds: Vec<Kind> = r.events.iter().map(|e| e.kind).collect();
    assert_eq!(kinds, vec![Kind::Start, Kind::SlideStart, Kind::MaxEvents]);
    assert_eq!(
        r.events.get(2).unwrap().modes,
        [Mode::SlideMinus, Mode::SlideMinus]
    );
}

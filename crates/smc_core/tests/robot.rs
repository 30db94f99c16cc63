//! The general n-DOF integrator against the exact one-axis engine, the paper's Example 8, the
//! mismatch mapping, weak coupling on a two-link arm, bad input and exploding plants.

use nalgebra::{DMatrix, DVector, Vector2};
use smc_core::cancel::{Cancel, NEVER};
use smc_core::memory::Budget;
use smc_core::robot::{
    AxisReference, CartesianRobot, ClosedLoop, EXAMPLE8_TARGETS, Kind, Model, PerAxis, Profile,
    RobotOptions, Run, Torsional, TwoLinkArm, check_memory, equivalent_axes, event_bytes,
    example8_axes, sample_bytes, simulate, theorem5_violations,
};
use smc_core::{Axis, CoreError, EventKind, Mode, Options, Trajectory};
use std::sync::atomic::{AtomicU64, Ordering};

fn targets(v: &[f64]) -> Vec<AxisReference> {
    v.iter().map(|&x| Box::new(x) as AxisReference).collect()
}

fn opts(t_end: f64, rtol: f64) -> RobotOptions {
    RobotOptions::new(t_end, rtol, 1e-20, 100_000, 2_000_000, vec![]).unwrap()
}

fn kind_name(k: EventKind) -> &'static str {
    k.name()
}

/// Compares the events of axis `i` of a robot run with the exact engine run of `axis` from
/// the error state `e0`; returns the largest event-time deviation.
fn compare_axis(run: &Run, i: usize, axis: Axis, e0: Vector2<f64>, t_end: f64) -> f64 {
    let exact =
        Trajectory::simulate(axis, e0, Options::new(Some(t_end), None, 100_000).unwrap()).unwrap();
    let ex: Vec<_> = exact.events()[1..exact.events().len() - 1].to_vec();
    let mine: Vec<_> = run.events.iter().filter(|e| e.axis == Some(i)).collect();
    assert_eq!(
        mine.len(),
        ex.len(),
        "axis {i}: {} events vs {} exact",
        mine.len(),
        ex.len()
    );
    let mut worst = 0.0_f64;
    for (a, b) in mine.iter().zip(&ex) {
        assert_eq!(a.kind.name(), kind_name(b.kind), "axis {i} at t = {}", b.t);
        assert_eq!(a.modes[i], b.mode, "axis {i} at t = {}", b.t);
        worst = worst.max((a.t - b.t).abs());
    }
    worst
}

#[test]
fn torsional_example9_reproduces_the_exact_engine() {
    let (j, bh) = Torsional::PAPER;
    let plant = Torsional::new(j, bh).unwrap();
    let axis = Axis::from_physical(j, bh, 0.1, 1.0, 0.0).unwrap();
    let lp = ClosedLoop::new(&plant, &plant, vec![axis], targets(&[0.0]), None).unwrap();
    let run = simulate(
        &lp,
        &DVector::from_row_slice(&[0.5]),
        &DVector::from_row_slice(&[1.5]),
        &opts(5.0, 1e-12),
        &NEVER,
    )
    .unwrap();
    assert_eq!(run.status(), Kind::End);
    let worst = compare_axis(&run, 0, axis, Vector2::new(0.5, 1.5), 5.0);
    assert!(worst < 1e-8, "worst event-time deviation {worst}");
}

#[test]
fn cartesian_example8_decoupled_matches_exact_engine_and_reaches_targets() {
    let (m1, m2, m3, g) = CartesianRobot::PAPER;
    let robot = CartesianRobot::new(m1, m2, m3, g).unwrap();
    let axes = example8_axes();
    let xd = EXAMPLE8_TARGETS;
    let lp = ClosedLoop::new(&robot, &robot, axes.clone(), targets(&xd), None).unwrap();
    let samples: Vec<f64> = (0..=100).map(|k| 0.1 * f64::from(k)).collect();
    // The oscillation phase has ~800 switches on axis y by t = 10; each event's relative
    // integration error shifts all later event times (measured worst deviation: 1.3e-7 at
    // rtol 1e-11, 8.5e-9 at 1e-12, 1.3e-10 at 1e-13), hence rtol 1e-13 here.
    let o = RobotOptions::new(10.0, 1e-13, 1e-20, 100_000, 2_000_000, samples).unwrap();
    let run = simulate(&lp, &DVector::zeros(3), &DVector::zeros(3), &o, &NEVER).unwrap();
    assert_eq!(run.status(), Kind::End);
    for i in 0..3 {
        let worst = compare_axis(&run, i, axes[i], Vector2::new(-xd[i], 0.0), 10.0);
        assert!(worst < 1e-8, "axis {i}: {worst}");
        // Each coordinate reaches its target (the exact engine's final error bounds it).
        let last = run.samples.last().unwrap();
        assert!(
            (last.q[i] - xd[i]).abs() < 0.02,
            "axis {i}: q = {}",
            last.q[i]
        );
        // Cruise: some sample is on the sliding line at speed |beta| toward the target.
        let toward = -xd[i].signum() * -axes[i].beta();
        assert!(
            run.samples.iter().any(|s| (s.dq[i] - toward).abs() < 1e-9),
            "axis {i} never cruises"
        );
    }
    // The applied torques of Figure 4(b): tau_i = mu_i (u_i - b_i q_i') (+ m3 g on z).
    let mu = robot.effective_masses();
    for s in &run.samples {
        for i in 0..3 {
            let grav = if i == 2 { m3 * g } else { 0.0 };
            let want = mu[i] * (s.u[i] - axes[i].b() * s.dq[i]) + grav;
            assert!((s.tau[i] - want).abs() < 1e-9 * (1.0 + want.abs()));
        }
    }
}

#[test]
fn cartesian_mismatch_maps_onto_scaled_axes() {
    let (m1, m2, m3, g) = CartesianRobot::PAPER;
    let truth = CartesianRobot::new(m1, m2, m3, g).unwrap();
    let axes = example8_axes();
    let xd = EXAMPLE8_TARGETS;
    for (scale, g_hat) in [([0.9, 1.1, 1.05], 9.7), ([1.2, 0.85, 0.97], 9.85)] {
        let nominal =
            CartesianRobot::new(m1 * scale[0], m2 * scale[1], m3 * scale[2], g_hat).unwrap();
        let lp = ClosedLoop::new(&truth, &nominal, axes.clone(), targets(&xd), None).unwrap();
        let run = simulate(
            &lp,
            &DVector::zeros(3),
            &DVector::zeros(3),
            &opts(8.0, 1e-12),
            &NEVER,
        )
        .unwrap();
        assert_eq!(run.status(), Kind::End);
        let mapped = equivalent_axes(&truth, &nominal, &axes, [0.0; 3]).unwrap();
        assert!(
            theorem5_violations(&truth, &nominal, &axes, [0.0; 3])
                .unwrap()
                .is_empty()
        );
        for i in 0..3 {
            let worst = compare_axis(
                &run,
                i,
                mapped[i].axis().unwrap(),
                Vector2::new(-xd[i], 0.0),
                8.0,
            );
            assert!(worst < 1e-8, "scale {scale:?} axis {i}: {worst}");
        }
    }
}

/// A nominal model that maps z outside Theorem 5 (masses (8, 7, 6) kg): the rule names z
/// only, and the robot's z runs away at the terminal velocity of its equivalent axis under
/// the relay at its lowest, `(d + alpha)/b` (the sliding lines do not exist), while x and y,
/// whose equivalent axes keep Theorem 5, still match the exact engine.
#[test]
fn cartesian_mismatch_outside_theorem5_is_named_and_z_runs_away() {
    let truth = smc_core::robot::example8_robot();
    let wrong = CartesianRobot::new(8.0, 7.0, 6.0, 9.81).unwrap();
    let axes = example8_axes();
    let bad = theorem5_violations(&truth, &wrong, &axes, [0.0; 3]).unwrap();
    assert_eq!(bad.iter().map(|v| v.axis).collect::<Vec<_>>(), vec![2]);
    let xd = EXAMPLE8_TARGETS;
    let lp = ClosedLoop::new(&truth, &wrong, axes.clone(), targets(&xd), None).unwrap();
    let run = simulate(
        &lp,
        &DVector::zeros(3),
        &DVector::zeros(3),
        &opts(10.0, 1e-12),
        &NEVER,
    )
    .unwrap();
    assert_eq!(run.status(), Kind::End);
    let last = run.events.last().unwrap();
    let z = bad[0].equivalent;
    let v_inf = (z.d + z.alpha) / z.b;
    assert!(v_inf < -8.0, "{v_inf}");
    assert!(last.q[2] < -80.0, "z = {}", last.q[2]);
    assert!(
        (last.dq[2] - v_inf).abs() < 0.05 * v_inf.abs(),
        "{}",
        last.dq[2]
    );
    let mapped = equivalent_axes(&truth, &wrong, &axes, [0.0; 3]).unwrap();
    for i in 0..2 {
        let worst = compare_axis(
            &run,
            i,
            mapped[i].axis().unwrap(),
            Vector2::new(-xd[i], 0.0),
            10.0,
        );
        assert!(worst < 1e-7, "axis {i}: {worst}");
    }
}

#[test]
fn constant_disturbance_force_is_an_axis_disturbance() {
    let (j, bh) = Torsional::PAPER;
    let plant = Torsional::new(j, bh).unwrap();
    let axis = Axis::from_physical(j, bh, 0.1, 1.0, 0.0).unwrap();
    let force = 0.01; // N m, d = force / J in axis units
    let dist = PerAxis::new(vec![Profile::Constant(force)]).unwrap();
    let lp = ClosedLoop::new(&plant, &plant, vec![axis], targets(&[0.0]), Some(&dist)).unwrap();
    let run = simulate(
        &lp,
        &DVector::from_row_slice(&[-1.0]),
        &DVector::from_row_slice(&[0.0]),
        &opts(4.0, 1e-12),
        &NEVER,
    )
    .unwrap();
    let mapped = Axis::new(axis.b(), axis.alpha(), axis.beta(), force / j).unwrap();
    let worst = compare_axis(&run, 0, mapped, Vector2::new(-1.0, 0.0), 4.0);
    assert!(worst < 1e-8, "{worst}");
}

fn arm(eps: f64) -> TwoLinkArm {
    TwoLinkArm::new([1.0, 1.0], 1.0, [0.5, 0.5], [0.083, 0.083], 0.0, eps).unwrap()
}

/// Runs the arm (true coupling `eps`, decoupled nominal) from rest at 0 to targets (1, -0.8).
fn arm_run(eps: f64) -> Run {
    arm_run_with(eps, smc_core::robot::DEFAULT_REST_FRACTION)
}

fn arm_run_with(eps: f64, rest_fraction: f64) -> Run {
    arm_run_disturbed(eps, rest_fraction, None)
}

fn arm_run_disturbed(eps: f64, rest_fraction: f64, d: Option<&PerAxis>) -> Run {
    let truth = arm(eps);
    let nominal = arm(0.0);
    let axes = vec![
        Axis::new(2.0, 3.0, 0.5, 0.0).unwrap(),
        Axis::new(2.0, 3.0, 0.5, 0.0).unwrap(),
    ];
    let d = d.map(|d| d as &dyn smc_core::robot::Disturbance);
    let lp = ClosedLoop::new(&truth, &nominal, axes, targets(&[1.0, -0.8]), d).unwrap();
    let samples: Vec<f64> = (0..=600).map(|k| 0.01 * f64::from(k)).collect();
    let o = RobotOptions::new(6.0, 1e-10, 1e-12, 2_000, 1_000_000, samples)
        .unwrap()
        .with_rest_fraction(rest_fraction)
        .unwrap();
    simulate(&lp, &DVector::zeros(2), &DVector::zeros(2), &o, &NEVER).unwrap()
}

/// One uninterrupted cruise per axis: exactly one `slide_start` and one `slide_end` on each
/// axis, no `slide_exit`, and the slide ends at the axis crossing.
fn clean_cruise(run: &Run) -> bool {
    (0..2).all(|i| {
        let k: Vec<Kind> = run
            .events
            .iter()
            .filter(|e| e.axis == Some(i))
            .map(|e| e.kind)
            .filter(|k| matches!(k, Kind::SlideStart | Kind::SlideEnd | Kind::SlideExit))
            .collect();
        k == [Kind::SlideStart, Kind::SlideEnd]
    })
}

fn converges_and_cruises(run: &Run) -> bool {
    let last = run.samples.last().unwrap();
    let close = (last.q[0] - 1.0).abs() < 0.05 && (last.q[1] + 0.8).abs() < 0.05;
    let cruised = run
        .events
        .iter()
        .filter(|e| e.kind == Kind::SlideStart)
        .count()
        >= 2;
    run.status() == Kind::End && close && cruised
}

/// Coupling sweep (true arm with scale `eps`, decoupled nominal `eps = 0`, targets (1, -0.8),
/// b = 2, alpha = 3, beta = 0.5 on both joints, t in [0, 6]), in steps of 0.025: one clean
/// cruise per joint and convergence for `eps <= 0.225`; a second slide on one joint from 0.25
/// (an overshoot, still converging); the equivalent control leaving [-1, 1] mid-cruise
/// (`slide_exit`) from 0.55, still converging; at the full textbook coupling `eps = 1`, at
/// t = 2.735 s joint 1's oscillation around its target collapses in finite time while joint 2
/// zigzags across its sliding line in step with it (a geometric accumulation, period ratio
/// ~0.61): the accumulation is detected and continued (joint 1 at rest, joint 2 sliding) with
/// `rest_fraction = 0`, or the `rest_start` rule puts joint 1 at rest first.
/// `diag_arm_sweep` prints the table.
#[test]
fn two_link_arm_weak_coupling_survives() {
    for eps in [0.0, 0.1, 0.2] {
        let run = arm_run(eps);
        assert!(converges_and_cruises(&run), "eps {eps}: {:?}", run.status());
        assert!(clean_cruise(&run), "eps {eps}");
    }
}

#[test]
fn two_link_arm_strong_coupling_breaks_the_cruise() {
    for eps in [0.6, 0.7] {
        let run = arm_run(eps);
        assert!(
            run.events.iter().any(|e| e.kind == Kind::SlideExit),
            "eps {eps}"
        );
        assert!(!clean_cruise(&run));
    }
    // The textbook arm converges through the detected accumulation (default options), or
    // through the optional rest rule when its threshold is met first.
    let run = arm_run(1.0);
    assert!(run.events.iter().any(|e| e.kind == Kind::Accumulation));
    assert!(converges_and_cruises(&run) && !clean_cruise(&run));
    let rest = arm_run_with(1.0, 1e-3);
    assert!(rest.events.iter().any(|e| e.kind == Kind::RestStart));
    assert!(rest.events.iter().all(|e| e.kind != Kind::Accumulation));
    assert!(converges_and_cruises(&rest) && !clean_cruise(&rest));
}

#[test]
fn bad_input_is_rejected_with_names() {
    let (m1, m2, m3, g) = CartesianRobot::PAPER;
    let robot = CartesianRobot::new(m1, m2, m3, g).unwrap();
    let torsion = Torsional::new(0.02, 0.05).unwrap();
    let axes = example8_axes();
    let msg = |r: Result<ClosedLoop<'_>, CoreError>| r.err().unwrap().to_string();
    assert!(
        msg(ClosedLoop::new(
            &robot,
            &torsion,
            axes.clone(),
            targets(&[0.0; 3]),
            None
        ))
        .contains("nominal")
    );
    assert!(
        msg(ClosedLoop::new(
            &robot,
            &robot,
            axes[..2].to_vec(),
            targets(&[0.0; 3]),
            None
        ))
        .contains("axes")
    );
    assert!(
        msg(ClosedLoop::new(
            &robot,
            &robot,
            axes.clone(),
            targets(&[0.0; 2]),
            None
        ))
        .contains("references")
    );
    let lp = ClosedLoop::new(&robot, &robot, axes, targets(&[0.0; 3]), None).unwrap();
    let e = simulate(
        &lp,
        &DVector::zeros(2),
        &DVector::zeros(3),
        &opts(1.0, 1e-10),
        &NEVER,
    )
    .unwrap_err();
    assert!(e.to_string().contains("q0"));
    let e = simulate(
        &lp,
        &DVector::from_row_slice(&[0.0, f64::NAN, 0.0]),
        &DVector::zeros(3),
        &opts(1.0, 1e-10),
        &NEVER,
    )
    .unwrap_err();
    assert!(e.to_string().contains("q0: must be finite"));
    assert!(RobotOptions::new(1.0, 0.0, 1e-12, 10, 10, vec![]).is_err());
    assert!(RobotOptions::new(1.0, 1e-10, 1e-12, 10, 10, vec![2.0]).is_err());
    // An arm whose coupling makes M indefinite somewhere: eps = 3 at q2 = 0.
    let bad = arm(3.0);
    let nominal = arm(0.0);
    let ax = vec![Axis::new(2.0, 3.0, 0.5, 0.0).unwrap(); 2];
    let lp = ClosedLoop::new(&bad, &nominal, ax, targets(&[1.0, 0.0]), None).unwrap();
    let e = simulate(
        &lp,
        &DVector::zeros(2),
        &DVector::zeros(2),
        &opts(1.0, 1e-10),
        &NEVER,
    )
    .unwrap_err();
    assert!(e.to_string().contains("positive definite"), "{e}");
}

/// `rtol` in `[1e-15, 1)`, the disturbance's length checked by `ClosedLoop::new`, a
/// non-finite reference at t = 0 named `references`.
#[test]
fn options_disturbance_and_references_are_checked() {
    let (m1, m2, m3, g) = CartesianRobot::PAPER;
    let robot = CartesianRobot::new(m1, m2, m3, g).unwrap();
    let e = RobotOptions::new(1.0, 1.0, 1e-12, 10, 10, vec![]).unwrap_err();
    assert!(
        e.to_string().contains("rtol") && e.to_string().contains("[1e-15, 1)"),
        "{e}"
    );
    assert!(RobotOptions::new(1.0, 0.5, 1e-12, 10, 10, vec![]).is_ok());
    let two = PerAxis::new(vec![Profile::Constant(0.0); 2]).unwrap();
    let e = ClosedLoop::new(
        &robot,
        &robot,
        example8_axes(),
        targets(&[0.0; 3]),
        Some(&two),
    )
    .err()
    .unwrap();
    assert!(
        e.to_string().contains("disturbance: must have 3 entries"),
        "{e}"
    );
    // A reference that is not finite at t = 0 is named as such (not q0).
    let refs: Vec<AxisReference> = vec![
        Box::new(0.0),
        Box::new(f64::NAN),
        Box::new(smc_core::Cosine {
            amplitude: 1.0,
            omega: 2.0,
        }),
    ];
    let lp = ClosedLoop::new(&robot, &robot, example8_axes(), refs, None).unwrap();
    let e = simulate(
        &lp,
        &DVector::zeros(3),
        &DVector::zeros(3),
        &opts(1.0, 1e-10),
        &NEVER,
    )
    .unwrap_err();
    assert!(
        e.to_string()
            .contains("references: the position of axis 1 at t = 0 is not finite"),
        "{e}"
    );
}

/// `q'' = k q³ + ...`: a plant whose gravity term destabilizes it in finite time.
struct Exploding;

impl Model for Exploding {
    fn dof(&self) -> usize {
        1
    }
    fn inertia_into(&self, _q: &DVector<f64>, out: &mut DMatrix<f64>) -> Result<(), CoreError> {
        *out = DMatrix::identity(1, 1);
        Ok(())
    }
    fn coriolis_into(
        &self,
        _q: &DVector<f64>,
        _dq: &DVector<f64>,
        out: &mut DMatrix<f64>,
    ) -> Result<(), CoreError> {
        *out = DMatrix::zeros(1, 1);
        Ok(())
    }
    fn gravity_into(&self, q: &DVector<f64>, out: &mut DVector<f64>) -> Result<(), CoreError> {
        *out = q.map(|v| -100.0 * v * v * v);
        Ok(())
    }
}

#[test]
fn exploding_plant_stops_with_a_status() {
    let plant = Exploding;
    let nominal = Torsional::new(1.0, 0.0).unwrap();
    let axis = Axis::new(1.0, 2.0, 0.5, 0.0).unwrap();
    let lp = ClosedLoop::new(&plant, &nominal, vec![axis], targets(&[0.0]), None).unwrap();
    let run = simulate(
        &lp,
        &DVector::from_row_slice(&[2.0]),
        &DVector::from_row_slice(&[0.0]),
        &opts(10.0, 1e-10),
        &NEVER,
    )
    .unwrap();
    assert!(
        matches!(run.status(), Kind::NonFinite | Kind::StepSizeUnderflow),
        "{:?}",
        run.status()
    );
    assert!(run.events.last().unwrap().t < 1.0);
}

#[test]
fn max_events_guards_the_oscillation() {
    let (j, bh) = Torsional::PAPER;
    let plant = Torsional::new(j, bh).unwrap();
    let axis = Axis::from_physical(j, bh, 0.1, 1.0, 0.0).unwrap();
    let lp = ClosedLoop::new(&plant, &plant, vec![axis], targets(&[0.0]), None).unwrap();
    let o = RobotOptions::new(50.0, 1e-10, 1e-12, 30, 1_000_000, vec![]).unwrap();
    let run = simulate(
        &lp,
        &DVector::from_row_slice(&[0.5]),
        &DVector::from_row_slice(&[1.5]),
        &o,
        &NEVER,
    )
    .unwrap();
    assert_eq!(run.status(), Kind::MaxEvents);
    assert_eq!(run.events.len(), 32);
    let steps = RobotOptions::new(5.0, 1e-10, 1e-12, 1000, 5, vec![]).unwrap();
    let run = simulate(
        &lp,
        &DVector::from_row_slice(&[0.5]),
        &DVector::from_row_slice(&[1.5]),
        &steps,
        &NEVER,
    )
    .unwrap();
    assert_eq!(run.status(), Kind::MaxSteps);
}

/// A plant that sets `cancel` at its `at`-th inertia evaluation (as the binding's guard sets
/// the token from another thread on Ctrl-C).
struct CancelAt<'a> {
    inner: Torsional,
    calls: AtomicU64,
    at: u64,
    cancel: &'a Cancel,
}

impl Model for CancelAt<'_> {
    fn dof(&self) -> usize {
        self.inner.dof()
    }
    fn inertia_into(&self, q: &DVector<f64>, out: &mut DMatrix<f64>) -> Result<(), CoreError> {
        if self.calls.fetch_add(1, Ordering::Relaxed) + 1 == self.at {
            self.cancel.cancel();
        }
        self.inner.inertia_into(q, out)
    }
    fn coriolis_into(
        &self,
        q: &DVector<f64>,
        dq: &DVector<f64>,
        out: &mut DMatrix<f64>,
    ) -> Result<(), CoreError> {
        self.inner.coriolis_into(q, dq, out)
    }
    fn gravity_into(&self, q: &DVector<f64>, out: &mut DVector<f64>) -> Result<(), CoreError> {
        self.inner.gravity_into(q, out)
    }
    fn friction_into(&self, dq: &DVector<f64>, out: &mut DVector<f64>) -> Result<(), CoreError> {
        self.inner.friction_into(dq, out)
    }
}

/// The token set mid-run (at an evaluation of the field, as from another thread): the run
/// stops at its next step with status `interrupted`, within one step of the evaluation that
/// set it; its events are those of the uninterrupted run up to that time, and a token never
/// set changes nothing.
#[test]
fn a_cancelled_token_stops_the_run_with_the_events_so_far() {
    let (j, bh) = Torsional::PAPER;
    let plant = Torsional::new(j, bh).unwrap();
    let axis = Axis::from_physical(j, bh, 0.1, 1.0, 0.0).unwrap();
    let q0 = DVector::from_row_slice(&[0.5]);
    let dq0 = DVector::from_row_slice(&[1.5]);
    let o = RobotOptions::new(50.0, 1e-10, 1e-12, 100_000, 3_000, vec![1.0, 2.0, 8.0]).unwrap();
    let lp = ClosedLoop::new(&plant, &plant, vec![axis], targets(&[0.0]), None).unwrap();
    let full = simulate(&lp, &q0, &dq0, &o, &NEVER).unwrap();
    assert_eq!(full.status(), Kind::MaxSteps);
    let never = Cancel::new();
    assert_eq!(simulate(&lp, &q0, &dq0, &o, &never).unwrap(), full);
    assert!(full.steps > 1000, "{} steps", full.steps);

    let cancel = Cancel::new();
    let counting = CancelAt {
        inner: plant,
        calls: AtomicU64::new(0),
        at: 5_000,
        cancel: &cancel,
    };
    let lp = ClosedLoop::new(&counting, &plant, vec![axis], targets(&[0.0]), None).unwrap();
    let run = simulate(&lp, &q0, &dq0, &o, &cancel).unwrap();
    assert!(cancel.is_cancelled());
    assert_eq!(run.status(), Kind::Interrupted);
    assert_eq!(run.status().name(), "interrupted");
    assert!(run.status().is_terminal());
    // Stopped within a step of the 5000th evaluation: a DOP853 step evaluates the field 12
    // times, its event search a few more; a step has at most a few rejected attempts.
    let calls = counting.calls.load(Ordering::Relaxed);
    assert!((5_000..5_000 + 200).contains(&calls), "{calls} evaluations");
    assert!(run.steps < full.steps);
    let last = run.events.last().unwrap();
    assert!(last.t > 0.0 && last.t < full.events.last().unwrap().t);
    assert_eq!(last.axis, None);
    assert!(last.q.iter().chain(last.dq.iter()).all(|v| v.is_finite()));
    let k = run.events.len() - 1;
    assert!(k >= 2, "{k} events before the interrupt");
    assert!(run.events.iter().take(k).eq(full.events.iter().take(k)));
    assert!(full.events.get(k).unwrap().t >= last.t);
    // The samples up to the stop are those of the full run.
    assert!(
        !run.samples.is_empty() && run.samples.len() < full.samples.len(),
        "{} of {} samples, stopped at {} of {}",
        run.samples.len(),
        full.samples.len(),
        last.t,
        full.events.last().unwrap().t
    );
    assert_eq!(run.samples[..], full.samples[..run.samples.len()]);

    // Set before the start: only the start and the terminal event.
    let run = simulate(&lp, &q0, &dq0, &o, &cancel).unwrap();
    assert_eq!(run.events.len(), 2);
    assert_eq!(run.status(), Kind::Interrupted);
}

/// A run's memory is bounded before it starts: `(max_events + 2)` events and the samples,
/// each at its bytes per item; above the budget the refusal names the argument with the
/// larger share, the bytes and the budget.
#[test]
fn memory_is_checked_before_the_run() {
    let (e3, s3) = (event_bytes(3), sample_bytes(3));
    assert!(e3 > event_bytes(1) && s3 > sample_bytes(1));
    // At least the column rows and the vectors of a stored event/sample.
    assert!(e3 >= 2 * (8 + 8 + 1 + 3 * 17));
    assert!(s3 >= 2 * (8 + 3 * 41));
    let need = u128::from(100_002 * e3 + 501 * s3);
    let fits = Budget::argument(u64::try_from(need).unwrap()).unwrap();
    assert_eq!(check_memory(3, 100_000, 501, &fits).unwrap(), need);
    let small = Budget::argument(u64::try_from(need).unwrap() - 1).unwrap();
    let msg = check_memory(3, 100_000, 501, &small)
        .unwrap_err()
        .to_string();
    assert!(
        msg.starts_with("invalid input max_events: a robot run of 3 degrees"),
        "{msg}"
    );
    assert!(msg.contains(&format!("needs {need} bytes")), "{msg}");
    assert!(
        msg.contains(&format!("(100000 + 2) x {e3} bytes per event")),
        "{msg}"
    );
    assert!(
        msg.contains(&format!("501 x {s3} bytes per sample")),
        "{msg}"
    );
    assert!(
        msg.contains(&format!("memory budget of {} bytes", need - 1)),
        "{msg}"
    );
    // Samples dominating: named.
    let msg = check_memory(3, 10, 10_000_000, &small)
        .unwrap_err()
        .to_string();
    assert!(msg.starts_with("invalid input samples:"), "{msg}");
    let msg = check_memory(1, u64::MAX, 0, &small)
        .unwrap_err()
        .to_string();
    assert!(
        msg.contains("a robot run of 1 degree of freedom with"),
        "{msg}"
    );
    // max_events = 2**64 - 1 does not overflow and is refused by any budget.
    let all = Budget::argument(u64::MAX).unwrap();
    let msg = check_memory(3, u64::MAX, 0, &all).unwrap_err().to_string();
    let want = (u128::from(u64::MAX) + 2) * u128::from(e3);
    assert!(msg.contains(&format!("needs {want} bytes")), "{msg}");
}

/// Without the rest rule (`rest_fraction = 0`) every coupling
/// `eps = 0, 0.1, ..., 1`, undisturbed and with `d = 0.05 sin(3 t)` on both joints, ends at
/// `t_end` within 1e-3 rad of the targets, never resting by the rule; at `eps = 1` the
/// switching accumulation of t = 2.735 s is detected and continued: joint 1 at rest at its
/// target, joint 2 sliding on its line, both at one instant, and joint 2 reaches its corner.
#[test]
fn every_coupling_converges_without_the_rest_rule() {
    let sine = Profile::Sinusoid {
        amplitude: 0.05,
        omega: 3.0,
        phase: 0.0,
        offset: 0.0,
    };
    let d = PerAxis::new(vec![sine, sine]).unwrap();
    for disturbed in [false, true] {
        for k in 0..=10 {
            let eps = 0.1 * f64::from(k);
            let run = arm_run_disturbed(eps, 0.0, disturbed.then_some(&d));
            let last = run.events.last().unwrap();
            let err = (last.q[0] - 1.0).abs().max((last.q[1] + 0.8).abs());
            assert!(
                run.status() == Kind::End && err < 1e-3,
                "eps {eps} disturbed {disturbed}: {:?}, error {err:e}",
                run.status()
            );
            assert!(run.events.iter().all(|e| e.kind != Kind::RestStart));
        }
    }
    let run = arm_run_with(1.0, 0.0);
    let acc: Vec<_> = run
        .events
        .iter()
        .filter(|e| e.kind == Kind::Accumulation)
        .collect();
    assert_eq!(acc.len(), 2);
    assert!((acc[0].t - 2.735_031_4).abs() < 1e-7, "{}", acc[0].t);
    assert_eq!(acc[0].t, acc[1].t);
    assert_eq!(acc[1].modes, vec![Mode::Rest, Mode::SlidePlus]);
    assert_eq!((acc[1].q[0] - 1.0, acc[1].dq[0]), (0.0, 0.0));
    assert_eq!(acc[1].dq[1], -0.5);
    assert!(run.events.len() < 300, "{}", run.events.len());
}

#[test]
#[ignore = "diagnostic: prints the coupling sweep quoted in the docs"]
fn diag_arm_sweep() {
    for k in 0..=40 {
        let eps = 0.025 * f64::from(k);
        let run = arm_run(eps);
        let last = run.samples.last().unwrap();
        let slides = run
            .events
            .iter()
            .filter(|e| e.kind == Kind::SlideStart)
            .count();
        let exits = run
            .events
            .iter()
            .filter(|e| e.kind == Kind::SlideExit)
            .count();
        let clean = clean_cruise(&run);
        println!(
            "clean {clean} eps {eps:.3} status {:?} events {} slides {slides} exits {exits} q_end ({:.4}, {:.4}) ok {}",
            run.status(),
            run.events.len(),
            last.q[0],
            last.q[1],
            converges_and_cruises(&run)
        );
    }
}

/// A step disturbance at `t_s` inside a free segment: before it the run is the undisturbed
/// exact one; after it, the exact run with `d = force/J` from the state reached at `t_s`
/// (the integrator ends a step exactly at the jump).
#[test]
fn step_disturbance_restarts_the_exact_dynamics_at_the_jump() {
    let (j, bh) = Torsional::PAPER;
    let plant = Torsional::new(j, bh).unwrap();
    let axis = Axis::from_physical(j, bh, 0.1, 1.0, 0.0).unwrap();
    let x0 = Vector2::new(0.5, 1.5);
    let before =
        Trajectory::simulate(axis, x0, Options::new(Some(3.0), None, 1000).unwrap()).unwrap();
    let ev = before.events();
    let t_s = 0.5 * (ev[4].t + ev[5].t);
    let force = -0.02;
    let dist = PerAxis::new(vec![Profile::Step {
        time: t_s,
        before: 0.0,
        after: force,
    }])
    .unwrap();
    let lp = ClosedLoop::new(&plant, &plant, vec![axis], targets(&[0.0]), Some(&dist)).unwrap();
    let o = RobotOptions::new(3.0, 1e-12, 1e-20, 10_000, 1_000_000, vec![t_s]).unwrap();
    let run = simulate(
        &lp,
        &DVector::from_row_slice(&[x0[0]]),
        &DVector::from_row_slice(&[x0[1]]),
        &o,
        &NEVER,
    )
    .unwrap();
    let at = &run.samples[0];
    let exact_at = before.state_at(t_s).unwrap();
    assert!((at.q[0] - exact_at[0]).abs() < 1e-10 && (at.dq[0] - exact_at[1]).abs() < 1e-10);
    let mine: Vec<_> = run.events.iter().filter(|e| e.axis == Some(0)).collect();
    for (a, b) in mine.iter().zip(&ev[1..5]) {
        assert_eq!(a.kind.name(), b.kind.name());
        assert!((a.t - b.t).abs() < 1e-10);
    }
    let disturbed = Axis::new(axis.b(), axis.alpha(), axis.beta(), force / j).unwrap();
    let after = Trajectory::simulate(
        disturbed,
        Vector2::new(at.q[0], at.dq[0]),
        Options::new(Some(3.0 - t_s), None, 1000).unwrap(),
    )
    .unwrap();
    let ex_after = &after.events()[1..after.events().len() - 1];
    let mine_after = &mine[4..];
    assert_eq!(mine_after.len(), ex_after.len());
    for (a, b) in mine_after.iter().zip(ex_after) {
        assert_eq!(a.kind.name(), b.kind.name());
        assert!((a.t - (t_s + b.t)).abs() < 1e-8, "{} vs {}", a.t, t_s + b.t);
    }
}

/// At rest at the target with a constant force `d/J = 2 alpha`: the equivalent control is 2
/// at once, the axis leaves `rest` on `sigma+` (the net acceleration `d/J - alpha > 0` drives
/// `e1` positive) with a continuous velocity, and then moves freely:
/// `e2(t) = (d/J - alpha)/b (1 - exp(-b t))`, `e1` its integral, with no further event.
#[test]
fn leaving_rest_follows_the_net_force() {
    let (j, bh) = Torsional::PAPER;
    let plant = Torsional::new(j, bh).unwrap();
    let axis = Axis::from_physical(j, bh, 0.1, 1.0, 0.0).unwrap();
    let (b, alpha) = (axis.b(), axis.alpha());
    for sign in [1.0, -1.0] {
        let force = sign * 2.0 * alpha * j;
        let dist = PerAxis::new(vec![Profile::Constant(force)]).unwrap();
        let lp = ClosedLoop::new(&plant, &plant, vec![axis], targets(&[0.0]), Some(&dist)).unwrap();
        let samples: Vec<f64> = (0..=20).map(|k| 0.1 * f64::from(k)).collect();
        let o = RobotOptions::new(2.0, 1e-12, 1e-20, 1000, 1_000_000, samples).unwrap();
        let run = simulate(&lp, &DVector::zeros(1), &DVector::zeros(1), &o, &NEVER).unwrap();
        assert_eq!(run.status(), Kind::End);
        let kinds: Vec<Kind> = run.events.iter().map(|e| e.kind).collect();
        assert_eq!(kinds, [Kind::Start, Kind::SlideExit, Kind::End], "{sign}");
        let exit = run.events.get(1).unwrap();
        assert_eq!(exit.dq[0], 0.0);
        assert_eq!(
            exit.modes[0],
            if sign > 0.0 {
                Mode::SigmaPlus
            } else {
                Mode::SigmaMinus
            }
        );
        let acc = force / j - sign * alpha;
        for s in &run.samples {
            let v = acc / b * (1.0 - (-b * s.t).exp());
            let x = acc / b * (s.t - (1.0 - (-b * s.t).exp()) / b);
            assert!((s.dq[0] - v).abs() < 1e-9, "t {}: {} vs {v}", s.t, s.dq[0]);
            assert!((s.q[0] - x).abs() < 1e-9, "t {}: {} vs {x}", s.t, s.q[0]);
        }
    }
}

/// A constant force (second field) with breakpoints where it does not jump: only the
/// stepping changes.
struct Jumps(Vec<f64>, f64);

impl smc_core::robot::Disturbance for Jumps {
    fn force(&self, _t: f64) -> Result<DVector<f64>, CoreError> {
        Ok(DVector::from_element(1, self.1))
    }
    fn breakpoints(&self) -> Vec<f64> {
        self.0.clone()
    }
    fn dof(&self) -> Option<usize> {
        Some(1)
    }
}

#[test]
fn steps_land_on_breakpoints_and_samples_reach_t_end() {
    // Leaving rest under a constant force as above (smooth free motion), with one breakpoint
    // per run (no jump: only the stepping changes). `t + (b - t)` is `b` but for about 4 % of
    // non-round `b > 2 t` (e.g. t = 0.9676090069670793, b = 5.503369230326206): jump times
    // spread over [0.001, 5]; those listed are, given this run's step from
    // t = 0.0005048470603479174, such cases.
    let (j, bh) = Torsional::PAPER;
    let plant = Torsional::new(j, bh).unwrap();
    let axis = Axis::from_physical(j, bh, 0.1, 1.0, 0.0).unwrap();
    let t_end = 5.503_369_230_326_206;
    let mut failures = Vec::new();
    let listed = [
        0.001_486_32,
        0.001_488_06,
        0.001_496_76,
        0.001_498_5,
        0.001_507_2,
    ];
    let spread = (0..100).map(|p| 0.001 * 5000.0_f64.powf(f64::from(p) / 100.0));
    for b in listed.into_iter().chain(spread) {
        let dist = Jumps(vec![b], 2.0 * axis.alpha() * j);
        let lp = ClosedLoop::new(&plant, &plant, vec![axis], targets(&[0.0]), Some(&dist)).unwrap();
        let samples: Vec<f64> = (0..=500).map(|k| t_end * f64::from(k) / 500.0).collect();
        let o = RobotOptions::new(t_end, 1e-12, 1e-20, 10_000, 1_000_000, samples).unwrap();
        let run = simulate(&lp, &DVector::zeros(1), &DVector::zeros(1), &o, &NEVER).unwrap();
        if run.status() != Kind::End || run.samples.len() != 501 {
            failures.push((b, run.status(), run.samples.len()));
            continue;
        }
        assert_eq!(run.samples[500].t, t_end);
        // e2(t) = (d/J - alpha)/b (1 - exp(-b t)) at every sample, t_end included.
        let acc = axis.alpha();
        for s in &run.samples {
            let v = acc / axis.b() * (1.0 - (-axis.b() * s.t).exp());
            assert!((s.dq[0] - v).abs() < 1e-9, "t {}: {} vs {v}", s.t, s.dq[0]);
        }
    }
    // The same times as horizons: the last step lands on `t_end` and its sample is there.
    let dist = PerAxis::new(vec![Profile::Constant(2.0 * axis.alpha() * j)]).unwrap();
    let lp = ClosedLoop::new(&plant, &plant, vec![axis], targets(&[0.0]), Some(&dist)).unwrap();
    for t_end in listed {
        let o =
            RobotOptions::new(t_end, 1e-12, 1e-20, 10_000, 1_000_000, vec![0.0, t_end]).unwrap();
        let run = simulate(&lp, &DVector::zeros(1), &DVector::zeros(1), &o, &NEVER).unwrap();
        if run.status() != Kind::End || run.samples.len() != 2 {
            failures.push((t_end, run.status(), run.samples.len()));
            continue;
        }
        let v = axis.alpha() / axis.b() * (1.0 - (-axis.b() * t_end).exp());
        assert_eq!(run.samples[1].t, t_end);
        assert!((run.samples[1].dq[0] - v).abs() < 1e-12);
    }
    assert!(failures.is_empty(), "{failures:?}");
}

/// A step ending on a jump of the disturbance evaluates its last stages (FSAL and dense
/// output) with the force before the jump: it is accepted exactly as without the jump (same
/// step count up to just past it), and the event inside it (`slide_start`, located on `e2`
/// by the dense output) is the exact undisturbed one. Jump times from just after the event to
/// half-way to the next one, so that some fall inside the step that contains the event.
#[test]
fn steps_ending_on_a_jump_use_the_force_before_it() {
    let (j, bh) = Torsional::PAPER;
    let plant = Torsional::new(j, bh).unwrap();
    let axis = Axis::from_physical(j, bh, 0.1, 1.0, 0.0).unwrap();
    let x0 = Vector2::new(0.5, 1.5);
    let before =
        Trajectory::simulate(axis, x0, Options::new(Some(3.0), None, 1000).unwrap()).unwrap();
    let ev = before.events();
    let run_with = |t_s: f64, after: f64| {
        let dist = PerAxis::new(vec![Profile::Step {
            time: t_s,
            before: 0.0,
            after,
        }])
        .unwrap();
        let lp = ClosedLoop::new(&plant, &plant, vec![axis], targets(&[0.0]), Some(&dist)).unwrap();
        let o = RobotOptions::new(t_s + 1e-7, 1e-12, 1e-20, 10_000, 1_000_000, vec![t_s]).unwrap();
        simulate(
            &lp,
            &DVector::from_row_slice(&[x0[0]]),
            &DVector::from_row_slice(&[x0[1]]),
            &o,
            &NEVER,
        )
        .unwrap()
    };
    for p in 0..40 {
        let frac = 5e-6 * 100_000.0_f64.powf(f64::from(p) / 39.0);
        let t_s = ev[1].t + frac * (ev[2].t - ev[1].t);
        let jump = run_with(t_s, -0.04);
        let none = run_with(t_s, 0.0);
        assert_eq!(jump.status(), Kind::End);
        assert_eq!(jump.steps, none.steps, "t_s {t_s}");
        let mine: Vec<_> = jump.events.iter().filter(|e| e.axis == Some(0)).collect();
        assert_eq!(mine.len(), 1, "t_s {t_s}");
        assert_eq!(mine[0].kind, Kind::SlideStart);
        assert!((mine[0].t - ev[1].t).abs() < 1e-10, "t_s {t_s}");
        let exact_at = before.state_at(t_s).unwrap();
        let at = &jump.samples[0];
        assert!((at.q[0] - exact_at[0]).abs() < 1e-10 && (at.dq[0] - exact_at[1]).abs() < 1e-10);
    }
}

/// The torsional plant with a gravity term that fails (a model error) for `q > q_max` and a
/// friction term that fails for `q' < v_min`.
struct Fenced {
    plant: Torsional,
    q_max: f64,
    v_min: f64,
}

impl Model for Fenced {
    fn dof(&self) -> usize {
        1
    }
    fn inertia_into(&self, q: &DVector<f64>, out: &mut DMatrix<f64>) -> Result<(), CoreError> {
        self.plant.inertia_into(q, out)
    }
    fn coriolis_into(
        &self,
        q: &DVector<f64>,
        dq: &DVector<f64>,
        out: &mut DMatrix<f64>,
    ) -> Result<(), CoreError> {
        self.plant.coriolis_into(q, dq, out)
    }
    fn gravity_into(&self, q: &DVector<f64>, out: &mut DVector<f64>) -> Result<(), CoreError> {
        if q[0] > self.q_max {
            Err(CoreError::InvalidInput {
                name: "q",
                rule: format!("outside the model's range: {}", q[0]),
            })
        } else {
            *out = DVector::zeros(1);
            Ok(())
        }
    }
    fn friction_into(&self, dq: &DVector<f64>, out: &mut DVector<f64>) -> Result<(), CoreError> {
        if dq[0] < self.v_min {
            return Err(CoreError::InvalidInput {
                name: "dq",
                rule: format!("below the model's range: {}", dq[0]),
            });
        }
        self.plant.friction_into(dq, out)
    }
}

/// Example 9 from (0.5, 1.5): the velocity never goes below `-beta` (free descent to the
/// sliding line `e2 = -beta`, the slide, then the oscillation with `|e2| < beta`), but the
/// stages of the step that contains `slide_start` run past it with the free acceleration.
/// A model failing just below `-beta` only rejects those trial steps: the run ends normally
/// on the exact engine's events.
#[test]
fn model_errors_past_an_event_reject_the_step() {
    let (j, bh) = Torsional::PAPER;
    let axis = Axis::from_physical(j, bh, 0.1, 1.0, 0.0).unwrap();
    let plant = Fenced {
        plant: Torsional::new(j, bh).unwrap(),
        q_max: f64::INFINITY,
        v_min: -axis.beta() - 1e-4,
    };
    let nominal = Torsional::new(j, bh).unwrap();
    let lp = ClosedLoop::new(&plant, &nominal, vec![axis], targets(&[0.0]), None).unwrap();
    let run = simulate(
        &lp,
        &DVector::from_row_slice(&[0.5]),
        &DVector::from_row_slice(&[1.5]),
        &opts(5.0, 1e-12),
        &NEVER,
    )
    .unwrap();
    assert_eq!(run.status(), Kind::End);
    let worst = compare_axis(&run, 0, axis, Vector2::new(0.5, 1.5), 5.0);
    assert!(worst < 1e-8, "worst event-time deviation {worst}");
}

/// Free motion on `sigma+` with `d/J = alpha` (the relay cancels the force):
/// `e2' = -b e2`, so `q -> q0 + dq0/b` from below. A model that fails just above that limit
/// does not stop the run (an error at a trial stage only rejects the step; here, measured, no
/// trial stage gets past the limit, so this checks only that the accepted states stay below
/// it); a limit below the motion's is reported with the model's own message.
#[test]
fn model_errors_at_trial_stages_reject_the_step() {
    let (j, bh) = Torsional::PAPER;
    let axis = Axis::from_physical(j, bh, 0.1, 1.0, 0.0).unwrap();
    let b = axis.b();
    let (q0, dq0) = (0.1, 0.5);
    let q_inf = q0 + dq0 / b;
    let nominal = Torsional::new(j, bh).unwrap();
    let dist = PerAxis::new(vec![Profile::Constant(axis.alpha() * j)]).unwrap();
    let run_with = |q_max: f64| {
        let plant = Fenced {
            plant: Torsional::new(j, bh).unwrap(),
            q_max,
            v_min: f64::NEG_INFINITY,
        };
        let lp =
            ClosedLoop::new(&plant, &nominal, vec![axis], targets(&[-1.0]), Some(&dist)).unwrap();
        let samples: Vec<f64> = (0..=40).map(|k| 0.5 * f64::from(k)).collect();
        let o = RobotOptions::new(20.0, 1e-12, 1e-12, 100, 20_000, samples).unwrap();
        simulate(
            &lp,
            &DVector::from_row_slice(&[q0]),
            &DVector::from_row_slice(&[dq0]),
            &o,
            &NEVER,
        )
    };
    let run = run_with(q_inf + 1e-9).unwrap();
    assert_eq!(run.status(), Kind::End);
    assert_eq!(run.events.len(), 2);
    for s in &run.samples {
        let want = q0 + dq0 / b * (1.0 - (-b * s.t).exp());
        assert!(
            (s.q[0] - want).abs() < 1e-9,
            "t {}: {} vs {want}",
            s.t,
            s.q[0]
        );
    }
    let e = run_with(q_inf - 0.01).unwrap_err();
    assert!(e.to_string().contains("outside the model's range"), "{e}");
}

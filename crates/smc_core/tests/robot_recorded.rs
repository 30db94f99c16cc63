//! The general integrator against runs recorded in `tests/data/robot_runs.json`: Example 8
//! (perfect and mismatched nominal models), the two-link arm at several couplings (a clean
//! cruise, slide exits, the accumulation at `eps = 1`, a sinusoidal disturbance, the rest
//! rule), a one-joint torsional plant with a step disturbance and samples, and a five-joint
//! chain of torsional plants (the run-time-`n` path). Every run must have the recorded events
//! (kinds, axes, modes), event times within 1e-9 s, states within 1e-9 and the recorded
//! samples within 1e-9.
//!
//! `SMC_RECORD_ROBOT_RUNS=1 cargo test -p smc_core --test robot_recorded` writes the file
//! from the current engine instead (then review the diff).

use nalgebra::{DMatrix, DVector};
use serde_json::{Value, json};
use smc_core::cancel::NEVER;
use smc_core::robot::{
    AxisReference, CartesianRobot, ClosedLoop, Model, PerAxis, Profile, RobotOptions, Run,
    Torsional, TwoLinkArm, example8_axes, example8_robot, simulate,
};
use smc_core::{Axis, CoreError};
use std::path::PathBuf;

const TOLERANCE: f64 = 1e-9;

fn targets(v: &[f64]) -> Vec<AxisReference> {
    v.iter().map(|&x| Box::new(x) as AxisReference).collect()
}

fn arm(eps: f64) -> TwoLinkArm {
    TwoLinkArm::new([1.0, 1.0], 1.0, [0.5, 0.5], [0.083, 0.083], 0.0, eps).unwrap()
}

/// Five torsional plants on one diagonal (no coupling): a model with `n = 5`, above the
/// compile-time joint counts.
struct Chain(Vec<Torsional>);

impl Model for Chain {
    fn dof(&self) -> usize {
        self.0.len()
    }
    fn inertia_into(&self, _q: &DVector<f64>, out: &mut DMatrix<f64>) -> Result<(), CoreError> {
        let n = self.0.len();
        *out = DMatrix::from_fn(n, n, |i, j| {
            if i == j {
                self.0[i].inertia_value()
            } else {
                0.0
            }
        });
        Ok(())
    }
    fn coriolis_into(
        &self,
        _q: &DVector<f64>,
        _dq: &DVector<f64>,
        out: &mut DMatrix<f64>,
    ) -> Result<(), CoreError> {
        *out = DMatrix::zeros(self.0.len(), self.0.len());
        Ok(())
    }
    fn gravity_into(&self, _q: &DVector<f64>, out: &mut DVector<f64>) -> Result<(), CoreError> {
        *out = DVector::zeros(self.0.len());
        Ok(())
    }
    fn friction_into(&self, dq: &DVector<f64>, out: &mut DVector<f64>) -> Result<(), CoreError> {
        *out = DVector::from_fn(self.0.len(), |i, _| dq[i] * self.0[i].damping());
        Ok(())
    }
}

/// A recorded case: its name and the run it simulates.
type Case = (&'static str, Box<dyn Fn() -> Run>);

/// The recorded cases, by name: each simulates one run.
fn cases() -> Vec<Case> {
    let ex8 = |nominal: CartesianRobot| {
        move || {
            let truth = example8_robot();
            let lp = ClosedLoop::new(
                &truth,
                &nominal,
                example8_axes(),
                targets(&[1.2, -0.5, -0.1]),
                None,
            )
            .unwrap();
            let o = RobotOptions::new(10.0, 1e-10, 1e-20, 100_000, 2_000_000, vec![]).unwrap();
            simulate(&lp, &DVector::zeros(3), &DVector::zeros(3), &o, &NEVER).unwrap()
        }
    };
    let arm_case = |eps: f64, rtol: f64, rest: f64, sine: bool| {
        move || {
            let (truth, nominal) = (arm(eps), arm(0.0));
            let p = Profile::Sinusoid {
                amplitude: 0.05,
                omega: 3.0,
                phase: 0.0,
                offset: 0.0,
            };
            let d = PerAxis::new(vec![p, p]).unwrap();
            let d = sine.then_some(&d as &dyn smc_core::robot::Disturbance);
            let axes = vec![Axis::new(2.0, 3.0, 0.5, 0.0).unwrap(); 2];
            let lp = ClosedLoop::new(&truth, &nominal, axes, targets(&[1.0, -0.8]), d).unwrap();
            let samples: Vec<f64> = (0..=60).map(|k| 0.1 * f64::from(k)).collect();
            let o = RobotOptions::new(6.0, rtol, 1e-12, 2_000, 1_000_000, samples)
                .unwrap()
                .with_rest_fraction(rest)
                .unwrap();
            simulate(&lp, &DVector::zeros(2), &DVector::zeros(2), &o, &NEVER).unwrap()
        }
    };
    let mismatched = CartesianRobot::new(
        CartesianRobot::PAPER.0 * 0.9,
        CartesianRobot::PAPER.1 * 1.1,
        CartesianRobot::PAPER.2 * 1.05,
        9.7,
    )
    .unwrap();
    vec![
        ("example8_perfect", Box::new(ex8(example8_robot()))),
        ("example8_mismatched", Box::new(ex8(mismatched))),
        (
            "arm_0.1_rtol_1e-10",
            Box::new(arm_case(0.1, 1e-10, 0.0, false)),
        ),
        (
            "arm_0.1_rtol_1e-11",
            Box::new(arm_case(0.1, 1e-11, 0.0, false)),
        ),
        ("arm_0.6", Box::new(arm_case(0.6, 1e-10, 0.0, false))),
        ("arm_1.0", Box::new(arm_case(1.0, 1e-10, 0.0, false))),
        (
            "arm_1.0_rest_rule",
            Box::new(arm_case(1.0, 1e-10, 1e-2, false)),
        ),
        ("arm_0.5_sine", Box::new(arm_case(0.5, 1e-10, 0.0, true))),
        ("torsional_step", Box::new(torsional_step)),
        ("chain_5", Box::new(chain_5)),
    ]
}

fn torsional_step() -> Run {
    let (j, bh) = Torsional::PAPER;
    let plant = Torsional::new(j, bh).unwrap();
    let axis = Axis::from_physical(j, bh, 0.1, 1.0, 0.0).unwrap();
    let dist = PerAxis::new(vec![Profile::Step {
        time: 1.3,
        before: 0.0,
        after: -0.02,
    }])
    .unwrap();
    let lp = ClosedLoop::new(&plant, &plant, vec![axis], targets(&[0.0]), Some(&dist)).unwrap();
    let samples: Vec<f64> = (0..=30).map(|k| 0.1 * f64::from(k)).collect();
    let o = RobotOptions::new(3.0, 1e-12, 1e-20, 10_000, 1_000_000, samples).unwrap();
    let (q0, dq0) = (DVector::from_element(1, 0.5), DVector::from_element(1, 1.5));
    simulate(&lp, &q0, &dq0, &o, &NEVER).unwrap()
}

fn chain_5() -> Run {
    let plants: Vec<Torsional> = (0..5)
        .map(|i| Torsional::new(1.0 + 0.2 * f64::from(i), 0.3).unwrap())
        .collect();
    let chain = Chain(plants);
    let axes: Vec<Axis> = (0..5)
        .map(|i| Axis::new(1.0 + 0.1 * f64::from(i), 2.0, 0.4, 0.0).unwrap())
        .collect();
    let lp = ClosedLoop::new(
        &chain,
        &chain,
        axes,
        targets(&[0.5, -0.4, 0.3, -0.2, 0.1]),
        None,
    )
    .unwrap();
    let o = RobotOptions::new(6.0, 1e-10, 1e-20, 2_000, 1_000_000, vec![1.0, 3.0, 6.0]).unwrap();
    simulate(&lp, &DVector::zeros(5), &DVector::zeros(5), &o, &NEVER).unwrap()
}

/// A run as JSON: every event as `[t, axis, kind, modes]`, the terminal event's state, the
/// samples with their states and commands, and the number of steps.
fn record(run: &Run) -> Value {
    let events: Vec<Value> = run
        .events
        .iter()
        .map(|e| {
            let modes: Vec<&str> = e.modes.iter().map(|m| m.name()).collect();
            json!([e.t, e.axis, e.kind.name(), modes])
        })
        .collect();
    let last = run.events.last().expect("a terminal event");
    let samples: Vec<Value> = run
        .samples
        .iter()
        .map(|s| json!({"t": s.t, "q": s.q.as_slice(), "dq": s.dq.as_slice(), "u": s.u.as_slice()}))
        .collect();
    json!({
        "steps": run.steps,
        "events": events,
        "last": {"q": last.q, "dq": last.dq},
        "samples": samples,
    })
}

fn path() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/data/robot_runs.json")
}

fn floats(v: &Value) -> Vec<f64> {
    v.as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect()
}

/// The largest deviation of `got` from the recorded `want` (same length asserted).
fn deviation(what: &str, got: &Value, want: &Value) -> f64 {
    let (g, w) = (floats(got), floats(want));
    assert_eq!(g.len(), w.len(), "{what}: length");
    g.iter()
        .zip(&w)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max)
}

/// Compares a run with its record: the same events (kind, axis, modes), samples at the same
/// times; returns the largest deviation of an event time, the final state or a sample.
fn compare(name: &str, got: &Value, want: &Value) -> f64 {
    let (ge, we) = (
        got["events"].as_array().unwrap(),
        want["events"].as_array().unwrap(),
    );
    assert_eq!(ge.len(), we.len(), "{name}: number of events");
    let mut worst = 0.0_f64;
    for (k, (a, b)) in ge.iter().zip(we).enumerate() {
        for field in 1..4 {
            assert_eq!(a[field], b[field], "{name}: event {k} ({a} vs {b})");
        }
        worst = worst.max((a[0].as_f64().unwrap() - b[0].as_f64().unwrap()).abs());
    }
    for key in ["q", "dq"] {
        let what = format!("{name} final {key}");
        worst = worst.max(deviation(&what, &got["last"][key], &want["last"][key]));
    }
    let (gs, ws) = (
        got["samples"].as_array().unwrap(),
        want["samples"].as_array().unwrap(),
    );
    assert_eq!(gs.len(), ws.len(), "{name}: number of samples");
    for (k, (a, b)) in gs.iter().zip(ws).enumerate() {
        assert_eq!(a["t"], b["t"], "{name}: sample {k} time");
        for key in ["q", "dq", "u"] {
            worst = worst.max(deviation(
                &format!("{name} sample {k} {key}"),
                &a[key],
                &b[key],
            ));
        }
    }
    worst
}

#[test]
fn runs_equal_the_recorded_ones_to_their_tolerance() {
    // Through the text both ways: `serde_json` parses the shortest representation of a float
    // to within an ulp of it, so equal floats compare equal only after the same round trip.
    let runs: Vec<(&str, Value)> = cases()
        .into_iter()
        .map(|(n, f)| (n, serde_json::from_str(&record(&f()).to_string()).unwrap()))
        .collect();
    if std::env::var_os("SMC_RECORD_ROBOT_RUNS").is_some() {
        let doc: serde_json::Map<String, Value> =
            runs.into_iter().map(|(n, v)| (n.to_owned(), v)).collect();
        std::fs::create_dir_all(path().parent().unwrap()).unwrap();
        std::fs::write(path(), serde_json::to_string(&doc).unwrap() + "\n").unwrap();
        return;
    }
    let text = std::fs::read_to_string(path()).expect("tests/data/robot_runs.json");
    let doc: Value = serde_json::from_str(&text).unwrap();
    assert_eq!(doc.as_object().unwrap().len(), runs.len(), "recorded cases");
    for (name, got) in &runs {
        let want = &doc[*name];
        assert!(want.is_object(), "{name} not recorded");
        let worst = compare(name, got, want);
        assert!(worst <= TOLERANCE, "{name}: deviation {worst:e}");
        let same = got == want;
        eprintln!(
            "{name}: {} events, {} steps (recorded {}), deviation {worst:e}{}",
            got["events"].as_array().unwrap().len(),
            got["steps"],
            want["steps"],
            if same { ", identical" } else { "" }
        );
    }
}

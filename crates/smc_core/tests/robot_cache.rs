//! What the general integrator evaluates once per run: the constant terms of a model
//! (`Model::constant_terms`, `Model::constant_friction`) and constant references
//! (`Reference::constant`). Declaring them changes how often they are evaluated, and their
//! checks still apply at the first evaluation. Declared alone they leave the run unchanged to
//! the bit; declared together (every term constant) the field is the closed form
//! `a = a0 + A1 q'` (`ClosedLoop::velocity_affine`), the same run to rounding.

use nalgebra::{DMatrix, DVector};
use smc_core::cancel::NEVER;
use smc_core::robot::{
    AxisReference, CartesianRobot, ClosedLoop, Model, RobotOptions, Run, example8_axes,
    example8_robot, simulate,
};
use smc_core::{CoreError, Reference};
use std::sync::atomic::{AtomicUsize, Ordering};

/// The Cartesian robot of Example 8 that counts its inertia evaluations, declares its terms
/// constant or not, and can return a non-finite gravity.
struct Counted {
    inner: CartesianRobot,
    constant: bool,
    nan_gravity: bool,
    inertia_calls: AtomicUsize,
    friction_calls: AtomicUsize,
}

impl Counted {
    fn new(constant: bool) -> Self {
        Self {
            inner: example8_robot(),
            constant,
            nan_gravity: false,
            inertia_calls: AtomicUsize::new(0),
            friction_calls: AtomicUsize::new(0),
        }
    }
}

impl Model for Counted {
    fn dof(&self) -> usize {
        3
    }
    fn inertia_into(&self, q: &DVector<f64>, out: &mut DMatrix<f64>) -> Result<(), CoreError> {
        self.inertia_calls.fetch_add(1, Ordering::Relaxed);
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
        self.inner.gravity_into(q, out)?;
        if self.nan_gravity {
            out[2] = f64::NAN;
        }
        Ok(())
    }
    fn friction_into(&self, dq: &DVector<f64>, out: &mut DVector<f64>) -> Result<(), CoreError> {
        self.friction_calls.fetch_add(1, Ordering::Relaxed);
        self.inner.friction_into(dq, out)
    }
    fn constant_terms(&self) -> bool {
        self.constant
    }
    fn constant_friction(&self) -> bool {
        self.constant
    }
}

/// A constant target that does not declare itself constant.
struct Plain(f64);

impl Reference for Plain {
    fn position(&self, _t: f64) -> f64 {
        self.0
    }
    fn velocity(&self, _t: f64) -> f64 {
        0.0
    }
    fn acceleration(&self, _t: f64) -> f64 {
        0.0
    }
}

fn references(declared: bool) -> Vec<AxisReference> {
    smc_core::robot::EXAMPLE8_TARGETS
        .iter()
        .map(|&x| {
            if declared {
                Box::new(x) as AxisReference
            } else {
                Box::new(Plain(x)) as AxisReference
            }
        })
        .collect()
}

fn run(model: &Counted, declared_references: bool) -> Result<Run, CoreError> {
    let lp = ClosedLoop::new(
        model,
        model,
        example8_axes(),
        references(declared_references),
        None,
    )?;
    let samples: Vec<f64> = (0..=20).map(|k| 0.25 * f64::from(k)).collect();
    let opts = RobotOptions::new(5.0, 1e-10, 1e-20, 100_000, 2_000_000, samples)?;
    simulate(&lp, &DVector::zeros(3), &DVector::zeros(3), &opts, &NEVER)
}

/// Every event and sample of a run, bit for bit.
fn fingerprint(run: &Run) -> Vec<u64> {
    let mut out = Vec::new();
    for e in run.events.iter() {
        out.push(e.t.to_bits());
        out.extend(e.q.iter().chain(e.dq.iter()).map(|v| v.to_bits()));
    }
    for s in &run.samples {
        out.push(s.t.to_bits());
        out.extend(s.q.iter().chain(s.u.iter()).map(|v| v.to_bits()));
    }
    out
}

/// The largest difference between two runs with the same events (kinds, axes, modes):
/// of event times, states and samples.
fn deviation(a: &Run, b: &Run) -> f64 {
    assert_eq!(a.events.len(), b.events.len(), "number of events");
    assert_eq!(a.samples.len(), b.samples.len(), "number of samples");
    let mut worst = 0.0_f64;
    let mut diff = |x: &[f64], y: &[f64]| {
        for (u, v) in x.iter().zip(y) {
            worst = worst.max((u - v).abs());
        }
    };
    for (e, f) in a.events.iter().zip(b.events.iter()) {
        assert_eq!((e.axis, e.kind, &e.modes), (f.axis, f.kind, &f.modes));
        diff(&[e.t], &[f.t]);
        diff(e.q, f.q);
        diff(e.dq, f.dq);
    }
    for (s, r) in a.samples.iter().zip(&b.samples) {
        for (x, y) in [(&s.q, &r.q), (&s.dq, &r.dq), (&s.u, &r.u)] {
            diff(x.as_slice(), y.as_slice());
        }
        // The forces relative to their size (`M B q'` carries the velocity's rounding).
        let scale = r.tau.amax().max(1.0);
        diff(&[(&s.tau - &r.tau).amax() / scale], &[0.0]);
    }
    worst
}

/// Constant terms and references are evaluated once per run, and the run is the one with
/// every term and reference evaluated at every field evaluation: the same events, times,
/// states and commands within 1e-10 and forces within 1e-10 of their size (the closed form of
/// the field rounds differently).
#[test]
fn constant_terms_and_references_are_evaluated_once_with_the_same_run() {
    let every = Counted::new(false);
    let once = Counted::new(true);
    let base = run(&every, false).unwrap();
    let fast = run(&once, true).unwrap();
    assert!(base.events.len() > 20, "{} events", base.events.len());
    let worst = deviation(&base, &fast);
    assert!(worst < 1e-10, "deviation {worst:e}");
    assert_ne!(
        fingerprint(&base),
        fingerprint(&fast),
        "the closed form is used"
    );
    assert_eq!(once.inertia_calls.load(Ordering::Relaxed), 1);
    assert_eq!(once.friction_calls.load(Ordering::Relaxed), 1);
    // Without the declaration: once per field evaluation (15 per step at least).
    let calls = every.inertia_calls.load(Ordering::Relaxed);
    assert!(calls as u64 > 15 * base.steps, "{calls} calls");
    // Declared references alone, or declared terms alone: the same run again.
    assert_eq!(
        fingerprint(&run(&Counted::new(true), false).unwrap()),
        fingerprint(&base)
    );
    assert_eq!(
        fingerprint(&run(&Counted::new(false), true).unwrap()),
        fingerprint(&base)
    );
}

/// A constant term that is not finite is still an error naming it (checked at the first
/// evaluation), with or without the declaration.
#[test]
fn a_non_finite_constant_term_is_still_an_error() {
    for constant in [false, true] {
        let mut model = Counted::new(constant);
        model.nan_gravity = true;
        let err = run(&model, true).unwrap_err();
        assert!(err.to_string().contains("gravity"), "{err}");
    }
}

/// `Reference::state` and `Reference::constant` of the built-in references.
#[test]
fn reference_state_is_position_velocity_acceleration() {
    let target = 0.7_f64;
    assert_eq!(target.state(3.0), [0.7, 0.0, 0.0]);
    assert!(target.constant());
    let c = smc_core::Cosine {
        amplitude: 1.5,
        omega: 2.0,
    };
    let t = 0.3;
    assert_eq!(
        c.state(t),
        [c.position(t), c.velocity(t), c.acceleration(t)]
    );
    assert!(!c.constant());
    assert!(!Plain(1.0).constant());
}

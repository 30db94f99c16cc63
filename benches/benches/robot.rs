//! `cargo bench -p smc_benches --bench robot`: the paper's Example 8 (Cartesian robot,
//! `|beta| = (0.5, 0.3, 0.1)`, targets `(1.2, -0.5, -0.1)` from rest, `[0, 10]` s) through the
//! general event-driven integrator (DOP853, rtol 1e-10), and the same per-axis problem
//! through the exact engine; the planar two-link arm with coupling `epsilon = 0.1` and the
//! decoupled arm as nominal model (the problem of `benches/robot_side_by_side.py`).

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use nalgebra::DVector;
use smc_benches::{
    EXAMPLE8_TARGETS, arm, arm_axes, arm_options, arm_references, axis_events, cartesian,
    cartesian_mismatched, exact_example8, example8_axes, example8_references, mapped_axes, rest,
    robot_options,
};
use smc_core::cancel::NEVER;
use smc_core::robot::{ClosedLoop, Kind, simulate};
use std::hint::black_box;

const RTOL: f64 = 1e-10;

/// The general integrator with a perfect nominal model and with wrong masses and gravity;
/// throughput in axis events (switches, slide and rest transitions).
fn robot_example8(c: &mut Criterion) {
    let truth = cartesian();
    let wrong = cartesian_mismatched();
    let opts = robot_options(RTOL);
    let (q0, dq0) = (rest(3), rest(3));
    let mut g = c.benchmark_group("robot_example8");
    // About 0.1 s per run: 20 samples keep a short measurement time honest.
    g.sample_size(20);
    for (name, nominal, exact_axes) in [
        ("perfect_nominal", &truth, example8_axes()),
        ("mismatched_nominal", &wrong, mapped_axes(&truth, &wrong)),
    ] {
        let lp = ClosedLoop::new(
            &truth,
            nominal,
            example8_axes(),
            example8_references(),
            None,
        )
        .expect("valid closed loop");
        let run = simulate(&lp, &q0, &dq0, &opts, &NEVER).expect("robot run");
        assert_eq!(run.status(), Kind::End, "{name}");
        let n = axis_events(&run);
        // The decoupled axes are the exact engine's (perfect nominal) or its mapped axes
        // (mismatch): the same number of events.
        assert_eq!(n, exact_example8(&exact_axes), "{name}");
        eprintln!(
            "robot_example8/{name}: {n} axis events, {} steps, q(10) = {:?} (targets {:?})",
            run.steps,
            run.events.last().expect("terminal event").q,
            EXAMPLE8_TARGETS
        );
        g.throughput(Throughput::Elements(n as u64));
        g.bench_function(format!("{name}_rtol_1e-10"), |b| {
            b.iter(|| {
                simulate(&lp, black_box(&q0), black_box(&dq0), &opts, &NEVER).expect("robot run")
            });
        });
    }
    g.finish();
}

/// General against exact in one group: the robot run (perfect nominal) and the three exact
/// per-axis runs it decouples into (collected trajectories), same events.
fn robot_vs_exact(c: &mut Criterion) {
    let truth = cartesian();
    let opts = robot_options(RTOL);
    let (q0, dq0) = (rest(3), rest(3));
    let axes = example8_axes();
    let lp = ClosedLoop::new(&truth, &truth, axes.clone(), example8_references(), None)
        .expect("valid closed loop");
    let n = exact_example8(&axes);
    let mut g = c.benchmark_group("robot_vs_exact");
    g.sample_size(20);
    g.throughput(Throughput::Elements(n as u64));
    g.bench_function("general_dop853_rtol_1e-10", |b| {
        b.iter(|| {
            simulate(&lp, black_box(&q0), black_box(&dq0), &opts, &NEVER).expect("robot run")
        });
    });
    g.bench_function("exact_3_axes", |b| {
        b.iter(|| exact_example8(black_box(&axes)));
    });
    g.finish();
}

/// The two-link arm (default links, no gravity) with coupling 0.1, axes `(2, 3, 0.5)`, targets
/// `(1, -0.8)` from rest over `[0, 6]` s, at rtol 1e-10 and at rtol 1e-11 (the accuracy of
/// `SciPy` at 1e-10 in `benches/robot_side_by_side.py`); throughput in axis events.
fn robot_arm(c: &mut Criterion) {
    let (truth, nominal) = (arm(0.1), arm(0.0));
    let lp = ClosedLoop::new(&truth, &nominal, arm_axes(), arm_references(), None)
        .expect("valid closed loop");
    let (q0, dq0) = (DVector::zeros(2), DVector::zeros(2));
    let mut g = c.benchmark_group("robot_arm");
    g.sample_size(20);
    for rtol in [1e-10, 1e-11] {
        let opts = arm_options(6.0, rtol);
        let run = simulate(&lp, &q0, &dq0, &opts, &NEVER).expect("arm run");
        assert_eq!(run.status(), Kind::End);
        let n = axis_events(&run);
        eprintln!(
            "robot_arm/rtol {rtol:e}: {n} axis events, {} steps",
            run.steps
        );
        g.throughput(Throughput::Elements(n as u64));
        g.bench_function(format!("eps_0.1_rtol_{rtol:e}"), |b| {
            b.iter(|| {
                simulate(&lp, black_box(&q0), black_box(&dq0), &opts, &NEVER).expect("arm run")
            });
        });
    }
    g.finish();
}

criterion_group!(benches, robot_example8, robot_vs_exact, robot_arm);
criterion_main!(benches);

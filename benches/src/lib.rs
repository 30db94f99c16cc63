//! Shared inputs of the benchmarks (`cargo bench -p smc_benches`) and of the side-by-side
//! scripts in `benches/`: the torsional plant of SPEC §5, a deterministic grid of starts,
//! the Cartesian robot of Example 8 (with its exact per-axis counterpart) and the digital
//! setup of Example 10.

use nalgebra::{DVector, Vector2};
use smc_core::batch::{BatchInputs, Column};
use smc_core::digital::{Config, ObserverKind};
use smc_core::ecp;
use smc_core::robot::{
    AxisReference, CartesianRobot, RobotOptions, Run, TwoLinkArm, equivalent_axes,
};
use smc_core::{Axis, Options, Trajectory};

/// The ECP 220 torsional plant of the paper's Example 9 (SPEC §5): [`ecp::torsional`].
pub fn torsional() -> Axis {
    ecp::torsional()
}

/// `n x n` grid of cell centres of `[-3, 3]^2`, flattened row-major with `x1` fastest:
/// the same points as `benches/bench_batch.py` builds with numpy.
pub fn grid(n: usize) -> (Vec<f64>, Vec<f64>) {
    let coord = |i: usize| (i as f64 + 0.5) / n as f64 * 6.0 - 3.0;
    let mut x1 = Vec::with_capacity(n * n);
    let mut x2 = Vec::with_capacity(n * n);
    for j in 0..n {
        for i in 0..n {
            x1.push(coord(i));
            x2.push(coord(j));
        }
    }
    (x1, x2)
}

/// Batch inputs of the starts `(x1, x2)` on `axis`, target 0.
pub fn inputs<'a>(axis: &Axis, x1: &'a [f64], x2: &'a [f64]) -> BatchInputs<'a> {
    BatchInputs {
        x1: Column::Values(x1),
        x2: Column::Values(x2),
        b: Column::Scalar(axis.b()),
        alpha: Column::Scalar(axis.alpha()),
        beta: Column::Scalar(axis.beta()),
        d: Column::Scalar(axis.d()),
        target: Column::Scalar(0.0),
    }
}

/// The Monte Carlo inputs of the `monte_carlo_1e6` bench: `n` uniform starts in `[-2, 2]^2`
/// and `+-20%` uniform uncertainty on `b` and `alpha` of the torsional axis, from a fixed
/// xorshift64* stream (`x1`, `x2`, `b`, `alpha`, in that order).
pub fn monte_carlo_columns(n: usize) -> [Vec<f64>; 4] {
    let axis = torsional();
    let mut state = 0x9E37_79B9_7F4A_7C15_u64;
    let mut uniform = |lo: f64, hi: f64| {
        state ^= state >> 12;
        state ^= state << 25;
        state ^= state >> 27;
        let u = (state.wrapping_mul(0x2545_F491_4F6C_DD1D) >> 11) as f64 / (1u64 << 53) as f64;
        lo + (hi - lo) * u
    };
    let x1: Vec<f64> = (0..n).map(|_| uniform(-2.0, 2.0)).collect();
    let x2: Vec<f64> = (0..n).map(|_| uniform(-2.0, 2.0)).collect();
    let b: Vec<f64> = (0..n).map(|_| axis.b() * uniform(0.8, 1.2)).collect();
    let alpha: Vec<f64> = (0..n).map(|_| axis.alpha() * uniform(0.8, 1.2)).collect();
    [x1, x2, b, alpha]
}

/// Example 8's per-axis controllers (`smc_core::robot::example8_axes`): `b = (1.3, 2.3, 1.0)`,
/// `alpha = (1.0, 0.8, 0.6)`, `|beta| = (0.5, 0.3, 0.1)`, `d = 0`.
pub use smc_core::robot::{EXAMPLE8_T_END, EXAMPLE8_TARGETS, example8_axes};

/// The constant targets of Example 8 as robot references.
pub fn example8_references() -> Vec<AxisReference> {
    EXAMPLE8_TARGETS
        .iter()
        .map(|&x| Box::new(x) as AxisReference)
        .collect()
}

/// The paper's Cartesian robot (masses and gravity of Example 8).
pub fn cartesian() -> CartesianRobot {
    smc_core::robot::example8_robot()
}

/// A mismatched nominal model: masses scaled by `(0.9, 1.1, 1.05)`, gravity 9.7 (the first
/// case of `cartesian_mismatch_maps_onto_scaled_axes` in `crates/smc_core/tests/robot.rs`).
///
/// # Panics
/// Never: the scaled parameters are valid.
pub fn cartesian_mismatched() -> CartesianRobot {
    let (m1, m2, m3, _) = CartesianRobot::PAPER;
    CartesianRobot::new(m1 * 0.9, m2 * 1.1, m3 * 1.05, 9.7).expect("valid nominal robot")
}

/// The axes the true robot follows under the controller built on `nominal`: the core's exact
/// mismatch mapping (`smc_core::robot::equivalent_axes`) of Example 8's laws.
///
/// # Panics
/// If a mapped axis violates Theorem 5 (none does for the nominal models here).
pub fn mapped_axes(truth: &CartesianRobot, nominal: &CartesianRobot) -> Vec<Axis> {
    equivalent_axes(truth, nominal, &example8_axes(), [0.0; 3])
        .expect("Example 8's laws")
        .iter()
        .map(|e| e.axis().expect("valid mapped axis"))
        .collect()
}

/// Options of the general integrator for Example 8: `[0, 10]` s, `rtol`, `atol = 1e-20`,
/// generous guards, no samples.
///
/// # Panics
/// If `rtol < 1e-15`.
pub fn robot_options(rtol: f64) -> RobotOptions {
    RobotOptions::new(EXAMPLE8_T_END, rtol, 1e-20, 100_000, 2_000_000, vec![])
        .expect("valid robot options")
}

/// The planar two-link arm of the `robot_arm` benchmark (default links, no gravity) with
/// coupling `epsilon`: 0.1 for the plant, 0 for its decoupled nominal model.
///
/// # Panics
/// If `epsilon` is negative or not finite.
pub fn arm(epsilon: f64) -> TwoLinkArm {
    TwoLinkArm::new([1.0, 1.0], 1.0, [0.5, 0.5], [0.083, 0.083], 0.0, epsilon).expect("arm")
}

/// The arm's axes `(b, alpha, beta) = (2, 3, 0.5)` on both joints.
///
/// # Panics
/// Never (the axis is valid).
pub fn arm_axes() -> Vec<Axis> {
    vec![Axis::new(2.0, 3.0, 0.5, 0.0).expect("axis"); 2]
}

/// The arm's targets `(1, -0.8)`.
pub fn arm_references() -> Vec<AxisReference> {
    vec![Box::new(1.0), Box::new(-0.8)]
}

/// The arm's options: `[0, t_end]`, `rtol`, atol 1e-12.
///
/// # Panics
/// If `t_end` or `rtol` is invalid.
pub fn arm_options(t_end: f64, rtol: f64) -> RobotOptions {
    RobotOptions::new(t_end, rtol, 1e-12, 100_000, 2_000_000, vec![]).expect("options")
}

/// Example 8's rest start `q = dq = 0` for `n` joints.
pub fn rest(n: usize) -> DVector<f64> {
    DVector::zeros(n)
}

/// The per-axis events of a robot run (start and terminal excluded).
pub fn axis_events(run: &Run) -> usize {
    run.events.iter().filter(|e| e.axis.is_some()).count()
}

/// Example 8 axis by axis through the exact engine: axis `i` from the error state
/// `(-xd_i, 0)` over `[0, 10]` s; returns the events, start and end excluded.
///
/// # Panics
/// If an axis run fails (it does not for valid axes).
pub fn exact_example8(axes: &[Axis]) -> usize {
    let opts = Options::new(Some(EXAMPLE8_T_END), None, 100_000).expect("valid options");
    axes.iter()
        .zip(EXAMPLE8_TARGETS)
        .map(|(a, xd)| {
            let tr = Trajectory::simulate(*a, Vector2::new(-xd, 0.0), opts).expect("exact run");
            tr.events().len() - 2
        })
        .sum()
}

/// The ECP 220 encoder resolution, counts per revolution ([`ecp::COUNTS_PER_REV`]).
pub const ECP_COUNTS: u64 = ecp::COUNTS_PER_REV;

/// Example 10's start `(0.5, 1.5)` and horizon, s.
pub const EXAMPLE10_X0: [f64; 2] = [0.5, 1.5];
/// Example 10's horizon, s.
pub const EXAMPLE10_T_END: f64 = 5.0;

/// Example 10: the torsional axis sampled every [`ecp::PERIOD`] (4.42 ms), an
/// [`ecp::COUNTS_PER_REV`]-count encoder, the discrete observer with Example 10's gain
/// ([`ecp::OBSERVER_GAIN`]), seed 0, no noise, no delay.
pub fn example10() -> Config {
    Config {
        observer: ObserverKind::Discrete,
        counts_per_rev: Some(ECP_COUNTS),
        gain: ecp::OBSERVER_GAIN,
        seed: 0,
        ..Config::new(torsional(), ecp::PERIOD)
    }
}

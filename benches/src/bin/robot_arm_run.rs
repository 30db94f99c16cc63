//! One run of the coupled two-link arm of the `robot_arm` benchmark (coupling 0.1 against the
//! decoupled nominal, axes `(2, 3, 0.5)`, targets `(1, -0.8)` from rest, rtol 1e-10, atol
//! 1e-12) up to `t_end` (default 6 s), repeated `repeats` times (a second argument, default
//! 1), printing `steps <k> events <m>`, for profilers and whole-process timings:
//! `cargo build --release -p smc_benches --bin robot_arm_run`, then
//! `valgrind --tool=callgrind target/release/robot_arm_run`.
use nalgebra::DVector;
use smc_benches::{arm, arm_axes, arm_options, arm_references};
use smc_core::cancel::NEVER;
use smc_core::robot::{ClosedLoop, simulate};

fn main() {
    let (truth, nominal) = (arm(0.1), arm(0.0));
    let lp = ClosedLoop::new(&truth, &nominal, arm_axes(), arm_references(), None)
        .expect("valid closed loop");
    let t_end = std::env::args()
        .nth(1)
        .map_or(6.0, |s| s.parse::<f64>().expect("t_end"));
    let opts = arm_options(t_end, 1e-10);
    // An optional second argument repeats the run (for timing the whole process).
    let repeats = std::env::args()
        .nth(2)
        .map_or(1, |s| s.parse::<u32>().expect("repeats"));
    let (q0, dq0) = (DVector::zeros(2), DVector::zeros(2));
    let mut run = simulate(&lp, &q0, &dq0, &opts, &NEVER).expect("arm run");
    for _ in 1..repeats {
        run = simulate(&lp, &q0, &dq0, &opts, &NEVER).expect("arm run");
    }
    println!("steps {} events {}", run.steps, run.events.len());
}

//! One run of the coupled two-link arm of the `robot_arm` benchmark (coupling 0.1 against the
//! decoupled nominal, axes `(2, 3, 0.5)`, targets `(1, -0.8)` from rest, rtol 1e-10, atol
//! 1e-12) up to `t_end` (default 6 s), printing `steps <k> events <m>`, for profilers:
//! `cargo build --release -p smc_benches --bin robot_arm_run`, then
//! `valgrind --tool=callgrind target/release/robot_arm_run`.
use nalgebra::DVector;
use smc_core::Axis;
use smc_core::robot::{AxisReference, ClosedLoop, RobotOptions, TwoLinkArm, simulate};

fn main() {
    let arm = |eps: f64| {
        TwoLinkArm::new([1.0, 1.0], 1.0, [0.5, 0.5], [0.083, 0.083], 0.0, eps).expect("arm")
    };
    let (truth, nominal) = (arm(0.1), arm(0.0));
    let axes = vec![Axis::new(2.0, 3.0, 0.5, 0.0).expect("axis"); 2];
    let refs: Vec<AxisReference> = vec![Box::new(1.0), Box::new(-0.8)];
    let lp = ClosedLoop::new(&truth, &nominal, axes, refs, None).expect("valid closed loop");
    let t_end = std::env::args()
        .nth(1)
        .map_or(6.0, |s| s.parse::<f64>().expect("t_end"));
    let opts = RobotOptions::new(t_end, 1e-10, 1e-12, 100_000, 2_000_000, vec![]).expect("options");
    let run = simulate(&lp, &DVector::zeros(2), &DVector::zeros(2), &opts).expect("arm run");
    println!("steps {} events {}", run.steps, run.events.len());
}

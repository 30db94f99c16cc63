//! One run of Example 8 (perfect nominal, rtol 1e-10, atol 1e-20 as `robot_options`) up to
//! `t_end` (default 10 s), repeated `repeats` times (a second argument, default 1), printing
//! `steps <k> events <m>`, for allocation counts, profilers and whole-process timings:
//! `cargo build --release -p smc_benches --bin robot_run`, then
//! `valgrind target/release/robot_run 0.3` and `... 0.8` (both inside the interval
//! (0.1823, 0.8076) s without events, where axis z slides): the same heap total, more steps.

use smc_benches::{example8_axes, example8_references, rest};
use smc_core::cancel::NEVER;
use smc_core::robot::{ClosedLoop, RobotOptions, simulate};

fn main() {
    let t_end = std::env::args()
        .nth(1)
        .map_or(10.0, |s| s.parse::<f64>().expect("t_end in s"));
    let truth = smc_benches::cartesian();
    let lp = ClosedLoop::new(&truth, &truth, example8_axes(), example8_references(), None)
        .expect("valid closed loop");
    let opts =
        RobotOptions::new(t_end, 1e-10, 1e-20, 100_000, 2_000_000, vec![]).expect("valid options");
    // An optional second argument repeats the run (for timing the whole process).
    let repeats = std::env::args()
        .nth(2)
        .map_or(1, |s| s.parse::<u32>().expect("repeats"));
    let mut run = simulate(&lp, &rest(3), &rest(3), &opts, &NEVER).expect("robot run");
    for _ in 1..repeats {
        run = simulate(&lp, &rest(3), &rest(3), &opts, &NEVER).expect("robot run");
    }
    println!("steps {} events {}", run.steps, run.events.len());
}

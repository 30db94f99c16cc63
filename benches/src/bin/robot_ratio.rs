//! Example 8's cost through the general integrator against the exact engine on the same three
//! axes, the two timed alternately in one process (criterion's `robot_vs_exact` times one for
//! seconds, then the other, so a machine whose speed drifts between the two moves its ratio):
//! `rounds` rounds (first argument, default 200), each one general run (perfect nominal, rtol
//! 1e-10, as `robot_vs_exact`) then `exact_per_round` exact runs (second argument, default 20),
//! each timed with [`Instant`]. Prints the median, quartiles and minimum of the per-round
//! ratios and of both times:
//! `cargo run --release -p smc_benches --bin robot_ratio`.

use smc_benches::{
    cartesian, exact_example8, example8_axes, example8_references, rest, robot_options,
};
use smc_core::cancel::NEVER;
use smc_core::robot::{ClosedLoop, simulate};
use std::hint::black_box;
use std::time::Instant;

/// The `p` quantile (nearest rank) of `v`, sorted in place.
fn quantile(v: &mut [f64], p: f64) -> f64 {
    v.sort_by(f64::total_cmp);
    let i = (p * (v.len() - 1) as f64).round() as usize;
    v[i]
}

/// Argument `i` (`name`), `default` when absent; a value that is not a positive integer
/// stops the program with a message naming it (exit status 2).
fn arg(i: usize, name: &str, default: usize) -> usize {
    std::env::args().nth(i).map_or(default, |s| {
        s.parse::<usize>()
            .ok()
            .filter(|&k| k > 0)
            .unwrap_or_else(|| {
                eprintln!("robot_ratio: {name} must be a positive integer, got {s:?}");
                std::process::exit(2)
            })
    })
}

fn main() {
    let (rounds, per) = (arg(1, "rounds", 200), arg(2, "exact_per_round", 20));
    let truth = cartesian();
    let axes = example8_axes();
    let lp = ClosedLoop::new(&truth, &truth, axes.clone(), example8_references(), None)
        .expect("valid closed loop");
    let opts = robot_options(1e-10);
    let (q0, dq0) = (rest(3), rest(3));
    let run = || simulate(&lp, black_box(&q0), black_box(&dq0), &opts, &NEVER).expect("run");
    let events = exact_example8(&axes);
    // Warm-up: a few of each.
    for _ in 0..5 {
        black_box(run());
        black_box(exact_example8(black_box(&axes)));
    }
    let (mut general, mut exact, mut ratio) = (vec![], vec![], vec![]);
    for _ in 0..rounds {
        let t0 = Instant::now();
        black_box(run());
        let g = t0.elapsed().as_secs_f64();
        let t1 = Instant::now();
        for _ in 0..per {
            black_box(exact_example8(black_box(&axes)));
        }
        let e = t1.elapsed().as_secs_f64() / per as f64;
        general.push(g);
        exact.push(e);
        ratio.push(g / e);
    }
    let summary = |v: &mut Vec<f64>, scale: f64| {
        let q = [0.0, 0.25, 0.5, 0.75].map(|p| quantile(v, p) * scale);
        format!(
            "median {:.4} (quartiles {:.4}-{:.4}, min {:.4})",
            q[2], q[1], q[3], q[0]
        )
    };
    println!("Example 8, {events} axis events, {rounds} rounds of 1 general run + {per} exact");
    println!(
        "general_dop853_rtol_1e-10 ms: {}",
        summary(&mut general, 1e3)
    );
    println!("exact_3_axes us:              {}", summary(&mut exact, 1e6));
    println!("ratio per round:              {}", summary(&mut ratio, 1.0));
}

//! Runs the oscillation of the `oscillation` bench (10 000 switches from `(0, 1e-3)` on the
//! torsional axis) `N` times (default 200), for profilers:
//! `cargo build --profile profiling -p smc_benches --bin profile_oscillation` then
//! `perf stat -e cycles,instructions target/profiling/profile_oscillation`.

use nalgebra::Vector2;
use smc_core::{Options, Stepper};
use std::hint::black_box;

fn main() {
    let n: usize = std::env::args()
        .nth(1)
        .map_or(200, |s| s.parse().expect("a count"));
    let axis = smc_benches::torsional();
    let opts = Options::new(Some(1e9), None, 10_000).expect("options");
    let mut events = 0usize;
    let mut last = 0.0;
    for _ in 0..n {
        let s = Stepper::new(axis, black_box(Vector2::new(0.0, 1e-3)), opts).expect("start");
        for e in s {
            events += 1;
            last = e.t;
        }
    }
    println!("{events} events, last at t = {last}");
}

//! Runs the torsional trajectory of SPEC §5 `N` times (default 2000), for profilers:
//! `cargo build --profile profiling -p smc_benches --bin profile_torsional` then
//! `valgrind --tool=callgrind target/profiling/profile_torsional`.

use nalgebra::Vector2;
use smc_core::{Options, Stepper};
use std::hint::black_box;

fn main() {
    let n: usize = std::env::args()
        .nth(1)
        .map_or(2000, |s| s.parse().expect("a count"));
    let axis = smc_benches::torsional();
    let opts = Options::new(Some(5.0), None, 1_000_000).expect("options");
    let mut events = 0usize;
    for _ in 0..n {
        let s = Stepper::new(axis, black_box(Vector2::new(0.5, 1.5)), opts).expect("start");
        events += s.count();
    }
    println!("{events} events");
}

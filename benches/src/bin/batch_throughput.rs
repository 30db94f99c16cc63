//! Classification of the 1000 x 1000 grid of `smc_benches::grid` through the Rust batch path,
//! outputs allocated per call as the Python path does, best of 5, printed as
//! `rust_batch_seconds <s>` (read by `benches/bench_batch.py`).
//! Usage: `cargo run --release -p smc_benches --bin batch_throughput [threads]`.

use smc_core::batch::{self, OnInvalid, RunOptions};
use std::time::Instant;

fn main() {
    let threads = std::env::args()
        .nth(1)
        .map(|s| s.parse::<usize>().expect("threads"));
    let axis = smc_benches::torsional();
    let (x1, x2) = smc_benches::grid(1000);
    let n = x1.len();
    let inputs = smc_benches::inputs(&axis, &x1, &x2);
    let opts = RunOptions::new(None, None, true, 1_000_000).expect("options");
    let mut best = f64::INFINITY;
    // Like the Python path, each call allocates its outputs (`batch::run_batch`).
    let mut out = None;
    for _ in 0..5 {
        let t0 = Instant::now();
        let o = batch::with_threads(threads, || {
            batch::run_batch(&inputs, &opts, OnInvalid::Raise)
        })
        .expect("pool")
        .expect("batch");
        best = best.min(t0.elapsed().as_secs_f64());
        out = Some(o);
    }
    let out = out.expect("five runs");
    let counts = out.basin.iter().fold([0usize; 3], |mut c, &b| {
        c[usize::from(b)] += 1;
        c
    });
    println!("samples {n}");
    println!("basin_counts {} {} {}", counts[0], counts[1], counts[2]);
    println!("rust_batch_seconds {best:.6}");
}

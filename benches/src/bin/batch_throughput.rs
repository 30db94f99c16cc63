//! Classification of the 1000 x 1000 grid of `smc_benches::grid` through the Rust batch path,
//! best of 5, printed as `rust_batch_seconds <s>` (read by `benches/bench_batch.py`).
//! Usage: `cargo run --release -p smc_benches --bin batch_throughput [threads]`.

use smc_core::batch::{self, BatchInputs, Column, OnInvalid, OutputSlices, RunOptions};
use std::time::Instant;

fn main() {
    let threads = std::env::args()
        .nth(1)
        .map(|s| s.parse::<usize>().expect("threads"));
    let axis = smc_benches::torsional();
    let (x1, x2) = smc_benches::grid(1000);
    let n = x1.len();
    let inputs = BatchInputs {
        x1: Column::Values(&x1),
        x2: Column::Values(&x2),
        b: Column::Scalar(axis.b()),
        alpha: Column::Scalar(axis.alpha()),
        beta: Column::Scalar(axis.beta()),
        d: Column::Scalar(0.0),
        target: Column::Scalar(0.0),
    };
    let opts = RunOptions::new(None, None, true, 1_000_000).expect("options");
    let mut best = f64::INFINITY;
    let mut basin = vec![0u8; n];
    for _ in 0..5 {
        let mut f: Vec<Vec<f64>> = (0..7).map(|_| vec![0.0; n]).collect();
        let mut ns = vec![0u64; n];
        let mut st = vec![0u8; n];
        let [a, b, c, d, e, g, h] = &mut f[..] else {
            unreachable!()
        };
        let out = OutputSlices {
            basin: &mut basin,
            time_to_cruise: a,
            slide_duration: b,
            arrival_time: c,
            settle_time: d,
            n_switches: &mut ns,
            t_final: e,
            x1_final: g,
            x2_final: h,
            status: &mut st,
        };
        let t0 = Instant::now();
        batch::with_threads(threads, || {
            batch::run_into(&inputs, 0, out, &opts, OnInvalid::Raise)
        })
        .expect("pool")
        .expect("batch");
        best = best.min(t0.elapsed().as_secs_f64());
    }
    let counts = basin.iter().fold([0usize; 3], |mut c, &b| {
        c[usize::from(b)] += 1;
        c
    });
    println!("samples {n}");
    println!("basin_counts {} {} {}", counts[0], counts[1], counts[2]);
    println!("rust_batch_seconds {best:.6}");
}

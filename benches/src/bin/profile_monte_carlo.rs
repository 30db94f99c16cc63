//! The Monte Carlo batch of the `monte_carlo_1e6` bench (`smc_benches::monte_carlo_columns`:
//! uniform starts in `[-2, 2]^2`, `+-20%` on `b` and `alpha`, settling tol 1e-2 or 10 s),
//! for profilers and for checking results across engine changes:
//! `cargo build --profile profiling -p smc_benches --bin profile_monte_carlo` then
//! `perf record target/profiling/profile_monte_carlo [n] [threads]`. Prints the time, the
//! status and basin counts, the switch total and an order-sensitive digest of the outputs.
//! With `MC_BASELINE=FILE`, writes the outputs to `FILE` if it does not exist, else compares
//! with it: the samples whose status, basin or switch count differ, and the largest
//! difference of every time and final state (relative to `max(|value|, 1)`).

use smc_core::batch::{self, BatchInputs, BatchOutputs, Column, OnInvalid, RunOptions};
use std::time::Instant;

fn main() {
    let mut args = std::env::args().skip(1);
    let n: usize = args
        .next()
        .map_or(1_000_000, |s| s.parse().expect("a count"));
    let threads = args.next().map(|s| s.parse::<usize>().expect("threads"));
    let axis = smc_benches::torsional();
    let [x1, x2, b, alpha] = smc_benches::monte_carlo_columns(n);
    let inputs = BatchInputs {
        b: Column::Values(&b),
        alpha: Column::Values(&alpha),
        ..smc_benches::inputs(&axis, &x1, &x2)
    };
    let opts = RunOptions::new(Some(10.0), Some(1e-2), false, 1_000_000).expect("options");
    let mut out = BatchOutputs::new(n);
    let t0 = Instant::now();
    batch::with_threads(threads, || {
        batch::run_into(
            &inputs,
            0,
            out.slices(),
            &opts,
            OnInvalid::Raise,
            &smc_core::cancel::NEVER,
        )
    })
    .expect("pool")
    .expect("batch");
    let secs = t0.elapsed().as_secs_f64();
    let mut status = [0usize; 5];
    let mut basin = [0usize; 4];
    for i in 0..n {
        status[usize::from(out.status[i])] += 1;
        basin[usize::from(out.basin[i]).min(3)] += 1;
    }
    let switches: u64 = out.n_switches.iter().sum();
    // FNV-1a over the bits of every output, in sample order.
    let mut h = 0xcbf2_9ce4_8422_2325_u64;
    let mut eat = |v: u64| {
        h ^= v;
        h = h.wrapping_mul(0x0100_0000_01b3);
    };
    for i in 0..n {
        for v in row(&out, i) {
            eat(v.to_bits());
        }
    }
    println!(
        "samples {n} seconds {secs:.4} ({:.0} samples/s)",
        n as f64 / secs
    );
    println!("status end/settled/max/arrived/invalid {status:?}; basin r/l/T/undecided {basin:?}");
    println!(
        "switches {switches} ({:.2} per sample)",
        switches as f64 / n as f64
    );
    println!("digest {h:016x}");
    if let Ok(path) = std::env::var("MC_BASELINE") {
        baseline(&path, &out);
    }
}

/// The outputs of sample `i` as 10 numbers (the integer ones as f64, exact below 2^53).
fn row(out: &BatchOutputs, i: usize) -> [f64; 10] {
    [
        out.time_to_cruise[i],
        out.cruise_duration[i],
        out.arrival_time[i],
        out.settle_time[i],
        out.t_final[i],
        out.x1_final[i],
        out.x2_final[i],
        out.n_switches[i] as f64,
        f64::from(out.status[i]),
        f64::from(out.basin[i]),
    ]
}

fn baseline(path: &str, out: &BatchOutputs) {
    let n = out.basin.len();
    let Ok(bytes) = std::fs::read(path) else {
        let mut buf = Vec::with_capacity(n * 80);
        for i in 0..n {
            for v in row(out, i) {
                buf.extend_from_slice(&v.to_le_bytes());
            }
        }
        std::fs::write(path, buf).expect("write the baseline");
        println!("baseline written to {path}");
        return;
    };
    assert_eq!(bytes.len(), n * 80, "baseline of another size");
    let mut worst = [0.0_f64; 7];
    let mut discrete = [0usize; 3];
    let mut identical = 0usize;
    for i in 0..n {
        let new = row(out, i);
        let old: Vec<f64> = bytes[i * 80..(i + 1) * 80]
            .chunks_exact(8)
            .map(|c| f64::from_le_bytes(c.try_into().expect("8 bytes")))
            .collect();
        identical += usize::from(
            new.iter()
                .zip(&old)
                .all(|(a, b)| a.to_bits() == b.to_bits()),
        );
        for k in 0..3 {
            discrete[k] += usize::from(new[7 + k] != old[7 + k]);
        }
        for k in 0..7 {
            let (a, b) = (new[k], old[k]);
            if a.is_nan() != b.is_nan() {
                worst[k] = f64::INFINITY;
            } else if !a.is_nan() {
                worst[k] = worst[k].max((a - b).abs() / a.abs().max(1.0));
            }
        }
    }
    println!("bit-identical samples {identical} of {n}");
    println!("differing switches/status/basin {discrete:?}");
    let shown: Vec<String> = worst.iter().map(|w| format!("{w:.2e}")).collect();
    println!(
        "largest differences (cruise, cruise_duration, arrival, settle, t_final, x1, x2) {}",
        shown.join(", ")
    );
}

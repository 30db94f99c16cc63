//! `cargo bench -p smc_benches`: the exact engine on the paper's torsional example (SPEC §5, §8).

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use nalgebra::Vector2;
use smc_core::{Options, Stepper};
use std::hint::black_box;

use smc_benches::{grid, torsional};
use smc_core::batch::{self, BatchInputs, BatchOutputs, Column, OnInvalid, RunOptions};

/// One full trajectory of Example 9, x(0) = (0.5, 1.5), t in [0, 5]: 76 events.
fn full_trajectory(c: &mut Criterion) {
    let axis = torsional();
    let opts = Options::new(Some(5.0), None, 1_000_000).unwrap();
    let n = Stepper::new(axis, Vector2::new(0.5, 1.5), opts)
        .unwrap()
        .count() as u64;
    assert_eq!(n, 76);
    let mut g = c.benchmark_group("torsional_trajectory");
    g.throughput(Throughput::Elements(n));
    g.bench_function("76_events_no_alloc", |b| {
        b.iter(|| {
            let mut s = Stepper::new(axis, black_box(Vector2::new(0.5, 1.5)), opts).unwrap();
            let mut last = None;
            while let Some(e) = s.next_event() {
                last = Some(e);
            }
            black_box(last)
        });
    });
    g.bench_function("76_events_collected", |b| {
        b.iter(|| {
            smc_core::Trajectory::simulate(axis, black_box(Vector2::new(0.5, 1.5)), opts).unwrap()
        });
    });
    g.finish();
}

/// The oscillation return map alone: events per second deep in the second-order phase.
fn oscillation(c: &mut Criterion) {
    let axis = torsional();
    let opts = Options::new(Some(1e9), None, 10_000).unwrap();
    let mut g = c.benchmark_group("oscillation");
    g.throughput(Throughput::Elements(10_000));
    g.bench_function("10k_switches_from_0_1e-3", |b| {
        b.iter(|| {
            let s = Stepper::new(axis, black_box(Vector2::new(0.0, 1e-3)), opts).unwrap();
            black_box(s.last())
        });
    });
    g.finish();
}

/// Basin classification by exact simulation, one initial condition at a time (one core).
fn classification(c: &mut Criterion) {
    let axis = torsional();
    let (x1, x2) = grid(100);
    let mut g = c.benchmark_group("classify");
    g.throughput(Throughput::Elements(x1.len() as u64));
    g.bench_function("10k_grid_one_core", |b| {
        b.iter(|| {
            let mut counts = [0u32; 256];
            for (a, v) in x1.iter().zip(&x2) {
                counts[usize::from(batch::classify(axis, Vector2::new(*a, *v)))] += 1;
            }
            black_box(counts)
        });
    });
    g.finish();
}

/// A 1e6-sample batch (1000 x 1000 grid, stop at arrival) on one thread and on all cores.
fn big_batch(c: &mut Criterion) {
    let axis = torsional();
    let (x1, x2) = grid(1000);
    let n = x1.len();
    let inputs = smc_benches::inputs(&axis, &x1, &x2);
    let opts = RunOptions::new(None, None, true, 1_000_000).unwrap();
    let mut out = BatchOutputs::new(n);
    let mut g = c.benchmark_group("batch_1e6");
    g.sample_size(10);
    g.throughput(Throughput::Elements(n as u64));
    let cores = std::thread::available_parallelism().map_or(1, std::num::NonZero::get);
    for threads in [1, cores] {
        g.bench_function(format!("classify_{threads}_threads"), |b| {
            b.iter(|| {
                batch::with_threads(Some(threads), || {
                    batch::run_into(
                        &inputs,
                        0,
                        out.slices(),
                        &opts,
                        OnInvalid::Raise,
                        &smc_core::cancel::NEVER,
                    )
                })
                .unwrap()
                .unwrap();
            });
        });
    }
    g.finish();
}

/// A 1e6-sample Monte Carlo batch: uniform starts in [-2, 2]^2 and +-20% uniform uncertainty
/// on b and alpha (a fixed xorshift stream), run to the certified settling test (tol 1e-2)
/// or t = 10 s, on all cores.
fn monte_carlo(c: &mut Criterion) {
    let axis = torsional();
    let n = 1_000_000;
    let [x1, x2, b, alpha] = smc_benches::monte_carlo_columns(n);
    let inputs = BatchInputs {
        b: Column::Values(&b),
        alpha: Column::Values(&alpha),
        ..smc_benches::inputs(&axis, &x1, &x2)
    };
    let opts = RunOptions::new(Some(10.0), Some(1e-2), false, 1_000_000).unwrap();
    let mut out = BatchOutputs::new(n);
    let mut g = c.benchmark_group("monte_carlo_1e6");
    g.sample_size(10);
    g.throughput(Throughput::Elements(n as u64));
    g.bench_function("uncertain_b_alpha_settle_1e-2_all_cores", |bch| {
        bch.iter(|| {
            batch::run_into(
                &inputs,
                0,
                out.slices(),
                &opts,
                OnInvalid::Raise,
                &smc_core::cancel::NEVER,
            )
            .unwrap()
        });
    });
    // Uncertain starts only: the parameters are shared, so the futures from the corners
    // (0, -+beta) are computed once per batch and every sliding sample finishes from them.
    let shared = smc_benches::inputs(&axis, &x1, &x2);
    g.bench_function("uncertain_starts_settle_1e-2_all_cores", |bch| {
        bch.iter(|| {
            batch::run_into(
                &shared,
                0,
                out.slices(),
                &opts,
                OnInvalid::Raise,
                &smc_core::cancel::NEVER,
            )
            .unwrap()
        });
    });
    g.finish();
}

criterion_group!(
    benches,
    full_trajectory,
    oscillation,
    classification,
    big_batch,
    monte_carlo
);
criterion_main!(benches);

//! `cargo bench -p smc_benches`: the exact engine on the paper's torsional example (SPEC §5, §8).

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use nalgebra::Vector2;
use smc_core::{Options, Stepper};
use std::hint::black_box;

use smc_benches::{grid, torsional};
use smc_core::batch::{self, BatchInputs, Column, OnInvalid, OutputSlices, RunOptions};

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
    let inputs = BatchInputs {
        x1: Column::Values(&x1),
        x2: Column::Values(&x2),
        b: Column::Scalar(axis.b()),
        alpha: Column::Scalar(axis.alpha()),
        beta: Column::Scalar(axis.beta()),
        d: Column::Scalar(0.0),
        target: Column::Scalar(0.0),
    };
    let opts = RunOptions::new(None, None, true, 1_000_000).unwrap();
    let mut bufs: Vec<Vec<f64>> = (0..7).map(|_| vec![0.0; n]).collect();
    let (mut basin, mut ns, mut st) = (vec![0u8; n], vec![0u64; n], vec![0u8; n]);
    let mut g = c.benchmark_group("batch_1e6");
    g.sample_size(10);
    g.throughput(Throughput::Elements(n as u64));
    let cores = std::thread::available_parallelism().map_or(1, std::num::NonZero::get);
    for threads in [1, cores] {
        g.bench_function(format!("classify_{threads}_threads"), |b| {
            b.iter(|| {
                let [a, b2, c2, d, e, f, h] = &mut bufs[..] else {
                    unreachable!()
                };
                let out = OutputSlices {
                    basin: &mut basin,
                    time_to_cruise: a,
                    slide_duration: b2,
                    arrival_time: c2,
                    settle_time: d,
                    n_switches: &mut ns,
                    t_final: e,
                    x1_final: f,
                    x2_final: h,
                    status: &mut st,
                };
                batch::with_threads(Some(threads), || {
                    batch::run_into(&inputs, 0, out, &opts, OnInvalid::Raise)
                })
                .unwrap()
                .unwrap();
            });
        });
    }
    g.finish();
}

criterion_group!(
    benches,
    full_trajectory,
    oscillation,
    classification,
    big_batch
);
criterion_main!(benches);

//! `cargo bench -p smc_benches`: the exact engine on the paper's torsional example (SPEC §5, §8).

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use nalgebra::Vector2;
use smc_core::{Axis, Options, Stepper};
use std::hint::black_box;

fn torsional() -> Axis {
    Axis::from_physical(0.0206, 0.05, 0.1, 1.0, 0.0).unwrap()
}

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

criterion_group!(benches, full_trajectory, oscillation);
criterion_main!(benches);

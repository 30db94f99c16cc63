//! `cargo bench -p smc_benches --bench digital`: the paper's Example 10 in simulation (the
//! torsional axis from (0.5, 1.5), 4.42 ms period, 16000-count encoder, discrete observer,
//! `[0, 5]` s), alone, with Coulomb friction, with backlash, and as a batch of 1e4 runs.

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use nalgebra::Vector2;
use smc_benches::{ECP_COUNTS, EXAMPLE10_T_END, EXAMPLE10_X0, example10, grid};
use smc_core::batch::{self, Column, OnInvalid};
use smc_core::cancel::NEVER;
use smc_core::digital::batch::{DigitalInputs, DigitalOptions, STATUS_END, Shared, run_into};
use smc_core::digital::sizing::sample_count;
use smc_core::digital::{Backlash, Config, Measured, MetricOptions, Metrics, simulate};
use std::hint::black_box;

/// Coulomb friction level of the friction case, axis units (the top of the reproduce sweep).
const COULOMB: f64 = 0.2;
/// Backlash half-width of the backlash case, rad (load 40% of the inertia, motor measured).
const BACKLASH: f64 = 0.01;

/// One run per iteration; throughput in controller samples (1132 over 5 s).
fn digital_example10(c: &mut Criterion) {
    let base = example10();
    let x0 = Vector2::new(EXAMPLE10_X0[0], EXAMPLE10_X0[1]);
    let n = sample_count(EXAMPLE10_T_END, base.period, base.max_samples).expect("samples");
    let cases = [
        ("observer_16000_counts", base),
        (
            "with_coulomb_0.2",
            Config {
                coulomb: COULOMB,
                ..base
            },
        ),
        (
            "with_backlash_0.01",
            Config {
                backlash: Some(Backlash::new(BACKLASH, 0.4, Measured::Motor).expect("backlash")),
                ..base
            },
        ),
    ];
    let mut g = c.benchmark_group("digital_example10");
    g.throughput(Throughput::Elements(n as u64));
    for (name, cfg) in cases {
        let run = simulate(&cfg, x0, EXAMPLE10_T_END, &0.0, &NEVER)
            .expect("digital run")
            .expect("never cancelled");
        assert_eq!(run.t.len(), n, "{name}");
        let m = Metrics::compute(&run, &MetricOptions::default());
        eprintln!(
            "digital_example10/{name}: {n} samples, final error ({:.3e}, {:.3e})",
            m.final_e1, m.final_e2
        );
        g.bench_function(name, |b| {
            b.iter(|| {
                simulate(&cfg, black_box(x0), EXAMPLE10_T_END, &0.0, &NEVER).expect("digital run")
            });
        });
    }

    // A batch of 1e4 Example 10 runs from the 100 x 100 grid of starts on [-3, 3]^2, metrics
    // written in place, on one thread and on all cores.
    let (x1, x2) = grid(100);
    let runs = x1.len();
    let inputs = DigitalInputs {
        x1: Column::Values(&x1),
        x2: Column::Values(&x2),
        b: Column::Scalar(base.axis.b()),
        alpha: Column::Scalar(base.axis.alpha()),
        beta: Column::Scalar(base.axis.beta()),
        d: Column::Scalar(base.axis.d()),
        target: Column::Scalar(0.0),
        period: Column::Scalar(base.period),
        counts: Column::Scalar(ECP_COUNTS as f64),
        coulomb: Column::Scalar(0.0),
        backlash: Column::Scalar(0.0),
        noise_std: Column::Scalar(0.0),
        delay: Column::Scalar(0.0),
        observer: Column::Scalar(f64::from(base.observer as u8)),
        seed: Column::Scalar(0.0),
    };
    let opts = DigitalOptions {
        shared: Shared::of(&base),
        t_end: EXAMPLE10_T_END,
        metrics: MetricOptions::default(),
    };
    let mut metrics = vec![0.0; runs * Metrics::LEN];
    let mut status = vec![u8::MAX; runs];
    run_into(
        &inputs,
        0,
        &opts,
        &mut metrics,
        &mut status,
        OnInvalid::Raise,
        &NEVER,
    )
    .expect("batch");
    assert!(status.iter().all(|&s| s == STATUS_END));
    g.sample_size(10);
    g.throughput(Throughput::Elements(runs as u64));
    let cores = std::thread::available_parallelism().map_or(1, std::num::NonZero::get);
    for threads in [1, cores] {
        g.bench_function(format!("batch_1e4_{threads}_threads"), |b| {
            b.iter(|| {
                batch::with_threads(Some(threads), || {
                    run_into(
                        &inputs,
                        0,
                        &opts,
                        &mut metrics,
                        &mut status,
                        OnInvalid::Raise,
                        &NEVER,
                    )
                })
                .expect("thread pool")
                .expect("batch");
            });
        });
    }
    g.finish();
}

criterion_group!(benches, digital_example10);
criterion_main!(benches);

//! The sampled controller outside the loop: its replay on a run's measurements gives back the
//! run's decisions exactly, and the discretised plant under the run's controls gives back the
//! run's states.

use nalgebra::Vector2;
use smc_core::cancel::NEVER;
use smc_core::digital::law::{Law, replay};
use smc_core::digital::zoh::held_response;
use smc_core::digital::{Config, DigitalRun, ObserverKind, SampledReference, simulate};
use smc_core::{Cosine, ecp};

fn run(cfg: &Config, t_end: f64, reference: &impl SampledReference) -> DigitalRun {
    simulate(cfg, Vector2::new(0.5, 1.5), t_end, reference, &NEVER)
        .unwrap()
        .expect("NEVER is never cancelled")
}

/// Example 10's loop with `observer`, quantized and noisy, with or without the delay.
fn config(observer: ObserverKind, delay: bool) -> Config {
    Config {
        observer,
        counts_per_rev: Some(ecp::COUNTS_PER_REV),
        noise_std: 2e-4,
        seed: 11,
        delay,
        u_max: Some(4.5),
        ..Config::new(ecp::torsional(), ecp::PERIOD)
    }
}

/// The replay of `cfg`'s controller on the measurements of its run towards `reference`.
fn replays_the_run(cfg: &Config, reference: &impl SampledReference) {
    let r = run(cfg, 5.0, reference);
    let a = cfg.axis;
    let law = Law::new(a.b(), a.alpha(), a.beta(), cfg.u_max).unwrap();
    let got = replay(
        &r.y,
        &law,
        cfg.observer,
        cfg.gain,
        cfg.period,
        cfg.delay,
        reference,
    )
    .unwrap();
    let what = format!("{:?}, delay {}", cfg.observer, cfg.delay);
    assert_eq!(got.u, r.u, "{what}");
    assert_eq!(got.relay, r.relay, "{what}");
    let v: Vec<f64> = r.estimate.iter().map(|e| e[1]).collect();
    assert_eq!(got.estimate, v, "{what}");
}

#[test]
fn a_replay_on_the_measurements_is_the_loop_exactly() {
    let cosine = Cosine {
        amplitude: 1.0,
        omega: 1.0,
    };
    for observer in [ObserverKind::Discrete, ObserverKind::Difference] {
        for delay in [false, true] {
            let cfg = config(observer, delay);
            replays_the_run(&cfg, &0.3);
            replays_the_run(&cfg, &cosine);
        }
    }
}

#[test]
fn the_discretised_plant_under_the_runs_controls_is_the_run() {
    let cfg = config(ObserverKind::Discrete, false);
    let r = run(&cfg, 2.0, &0.0);
    let a = cfg.axis;
    let s: Vec<f64> = r.u.iter().map(|u| u / a.alpha()).collect();
    let resp = held_response(a.b(), a.alpha(), a.d(), [0.5, 1.5], &s, cfg.period).unwrap();
    for (k, x) in r.x.iter().enumerate() {
        let got = resp.x[k];
        assert!(
            (got[0] - x[0]).abs() < 1e-12 && (got[1] - x[1]).abs() < 1e-12,
            "k = {k}: {got:?} vs {x:?}"
        );
    }
}

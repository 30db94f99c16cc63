//! A stored sampled run: the exact state between its samples, what it must satisfy to be one
//! the loop could have produced, the settings restored beside it, cancellation and the memory
//! budget.

use nalgebra::Vector2;
use smc_core::cancel::NEVER;
use smc_core::digital::{Config, DigitalRun, MetricOptions, ObserverKind, SampledReference};
use smc_core::{Axis, CoreError, Cosine, ecp};

fn torsional() -> Axis {
    smc_core::ecp::torsional()
}

/// [`smc_core::digital::simulate`] with nothing to cancel it.
fn simulate(
    config: &Config,
    x0: Vector2<f64>,
    t_end: f64,
    reference: &impl SampledReference,
) -> Result<DigitalRun, CoreError> {
    smc_core::digital::simulate(config, x0, t_end, reference, &NEVER)
        .map(|run| run.expect("NEVER is never cancelled"))
}

#[test]
fn dense_evaluation_uses_the_held_run_by_binary_search_and_refuses_backlash() {
    use smc_core::digital::{Backlash, Measured};
    let cfg = Config::new(torsional(), 0.01);
    let run = simulate(&cfg, Vector2::new(0.5, 1.5), 1.0, &0.0).unwrap();
    let b = torsional().b();
    // Every sample instant, a point inside each period (the closed form of its held input),
    // and t_end.
    let mut times: Vec<f64> = run.t.clone();
    times.extend(run.t.iter().map(|t| t + 0.0037));
    times.push(1.0);
    let states = run.states_at(&times).unwrap();
    let n = run.t.len();
    for (k, x) in states[..n].iter().enumerate() {
        assert_eq!(*x, run.x[k], "k = {k}");
    }
    for (k, x) in states[n..2 * n].iter().enumerate() {
        let (c, e) = (run.u[k] / b, (-b * 0.0037_f64).exp());
        let x2 = c + (run.x[k][1] - c) * e;
        let x1 = run.x[k][0] + c * 0.0037 + (run.x[k][1] - c) * (1.0 - e) / b;
        assert!(
            (x[0] - x1).abs() < 1e-14 && (x[1] - x2).abs() < 1e-14,
            "k = {k}"
        );
        assert_eq!(*x, run.state_at(times[n + k]).unwrap());
    }
    assert!((states[2 * n] - run.x_end).norm() < 1e-15);
    // Instants off k h by rounding: not the loop's (its instants are k h to the bit), so a
    // loaded run is refused; a held run is used as it is, its samples found by the binary
    // search.
    let mut nudged = run.clone();
    nudged.t[40] -= 1e-12;
    nudged.t[41] += 1e-12;
    let e = nudged.validate().unwrap_err().to_string();
    assert!(
        e.contains("invalid input t: t[40] is not the loop's"),
        "{e}"
    );
    for k in [39, 40, 41, 42] {
        assert_eq!(nudged.state_at(nudged.t[k]).unwrap(), run.x[k], "k = {k}");
    }
    for bad in [-1e-12, 1.0 + 1e-12, f64::NAN, f64::INFINITY] {
        let e = run.states_at(&[0.5, bad]).unwrap_err().to_string();
        assert!(e.contains("invalid input times"), "{bad}: {e}");
    }
    let geared = Config {
        backlash: Some(Backlash::new(0.01, 0.4, Measured::Motor).unwrap()),
        ..cfg
    };
    let run = simulate(&geared, Vector2::new(0.5, 1.5), 1.0, &0.0).unwrap();
    let e = run.states_at(&[0.5]).unwrap_err().to_string();
    assert!(
        e.contains("backlash: dense evaluation is not offered"),
        "{e}"
    );
}

/// Runs that exercise every part of a stored run: a constant target, a cosine, delay with
/// saturation and noise, backlash measured on the load, one sample.
fn stored_runs() -> Vec<DigitalRun> {
    use smc_core::digital::{Backlash, Measured};
    let mut cfg = Config::new(torsional(), 0.01);
    cfg.observer = ObserverKind::Discrete;
    cfg.counts_per_rev = Some(ecp::COUNTS_PER_REV);
    let x0 = Vector2::new(0.5, 1.5);
    let cosine = Cosine {
        amplitude: 1.0,
        omega: 1.0,
    };
    vec![
        simulate(&cfg, x0, 3.0, &0.2).unwrap(),
        simulate(&cfg, x0, 3.0, &cosine).unwrap(),
        simulate(
            &Config {
                delay: true,
                u_max: Some(4.0),
                noise_std: 1e-3,
                seed: 7,
                ..cfg
            },
            x0,
            3.0,
            &0.0,
        )
        .unwrap(),
        simulate(
            &Config {
                backlash: Some(Backlash::new(0.01, 0.3, Measured::Load).unwrap()),
                ..cfg
            },
            x0,
            1.0,
            &0.0,
        )
        .unwrap(),
        simulate(&Config::new(torsional(), 1.0), x0, 1.0, &0.0).unwrap(),
    ]
}

#[test]
fn every_stored_run_validates() {
    for run in &stored_runs() {
        run.validate().unwrap();
    }
}

#[test]
fn a_run_the_loop_could_not_produce_is_refused_naming_the_part() {
    let runs = stored_runs();
    let run = &runs[0];
    let err = |r: &DigitalRun| r.validate().unwrap_err().to_string();
    // The configuration, as the run checks it.
    let mut r = run.clone();
    r.config.gain = [-200.0, 0.0];
    assert!(err(&r).contains("poles of A - K C"));
    let mut r = run.clone();
    r.config.max_samples = 10;
    assert!(err(&r).contains("max_samples"));
    // The samples.
    let mut r = run.clone();
    r.t.swap(3, 4);
    let e = err(&r);
    assert!(e.contains("invalid input t") && e.contains("t[3]"), "{e}");
    let mut r = run.clone();
    r.config.period = 0.001;
    let e = err(&r);
    assert!(e.contains("invalid input t") && e.contains("3000"), "{e}");
    let mut r = run.clone();
    r.t_end = 5.0;
    assert!(err(&r).contains("invalid input t"));
    let mut r = run.clone();
    r.t_end = f64::NAN;
    assert!(err(&r).contains("t_end"));
    let mut r = run.clone();
    r.x[5][1] = f64::NAN;
    assert!(err(&r).contains("invalid input x: must be finite"));
    let mut r = run.clone();
    r.u[5] = f64::INFINITY;
    assert!(err(&r).contains("invalid input u: must be finite"));
    let mut r = run.clone();
    r.u[5] = -r.u[5] + 1.0;
    assert!(err(&r).contains("invalid input u: u[5]"));
    let mut r = runs[2].clone();
    r.u[0] = 1.0;
    assert!(err(&r).contains("u[0]"), "{}", err(&r));
    let mut r = run.clone();
    r.relay[4] = 2;
    assert!(err(&r).contains("invalid input relay"));
    let mut r = run.clone();
    r.estimate[4][0] += 1e-3;
    assert!(err(&r).contains("invalid input estimate"));
    let mut r = run.clone();
    r.envelope[4][2] = f64::NAN;
    assert!(err(&r).contains("invalid input envelope"));
    let mut r = run.clone();
    r.y[4] = f64::NEG_INFINITY;
    assert!(err(&r).contains("invalid input y"));
    let mut r = run.clone();
    r.reference.pop();
    assert!(err(&r).contains("invalid input reference: must have"));
    let mut r = run.clone();
    r.x_end[0] = f64::NAN;
    assert!(err(&r).contains("invalid input x_end"));
    // A constant target that is not the run's reference, and a tracking run with one.
    let mut r = run.clone();
    r.target = Some(0.0);
    assert!(err(&r).contains("invalid input target: a constant target 0"));
    let mut r = runs[1].clone();
    r.target = Some(1.0);
    assert!(err(&r).contains("invalid input target"));
    // Backlash parts: present exactly with backlash.
    let mut r = runs[3].clone();
    r.other.pop();
    assert!(err(&r).contains("invalid input other: must have"));
    let mut r = runs[3].clone();
    r.other_end = None;
    assert!(err(&r).contains("invalid input other_end"));
    let mut r = run.clone();
    r.other_end = Some(Vector2::zeros());
    assert!(err(&r).contains("invalid input other"));
}

#[test]
fn restored_settings_must_be_the_runs_own() {
    let runs = stored_runs();
    let run = &runs[0];
    run.check_config(&run.config, Some(0.2)).unwrap();
    runs[1].check_config(&runs[1].config, None).unwrap();
    let e = |c: &Config, target| run.check_config(c, target).unwrap_err().to_string();
    let seeded = Config {
        seed: 1,
        ..run.config
    };
    assert_eq!(
        e(&seeded, Some(0.2)),
        "invalid input seed: differs from the configuration the run was made with"
    );
    assert!(e(&run.config, Some(0.5)).starts_with("invalid input target: the run's reference"));
    assert!(e(&run.config, None).contains("got a moving one"));
}

// -- cancellation and the memory budget ------------------------------------------------------

#[test]
fn a_cancelled_run_is_never_returned_and_an_uncancelled_one_is_unchanged() {
    use smc_core::cancel::Cancel;
    use smc_core::digital::storage::Pending;
    use smc_core::memory::Budget;
    let mut cfg = Config::new(torsional(), 1e-3);
    cfg.observer = ObserverKind::Discrete;
    let x0 = Vector2::new(0.5, 1.5);
    let whole = simulate(&cfg, x0, 5.0, &0.0).unwrap();
    let big = Budget::argument(u64::MAX).unwrap();
    let same = Pending::new(&cfg, x0, 5.0, &0.0, Some(&big))
        .unwrap()
        .run(&0.0, &NEVER)
        .unwrap();
    assert_eq!(same.as_ref(), Some(&whole));
    let cancel = Cancel::new();
    cancel.cancel();
    assert_eq!(
        smc_core::digital::simulate(&cfg, x0, 5.0, &0.0, &cancel).unwrap(),
        None
    );
    let opts = MetricOptions::default();
    assert_eq!(
        smc_core::digital::simulate_metrics(&cfg, x0, 5.0, &0.0, &opts, &cancel).unwrap(),
        None
    );
    // Input errors still come first.
    assert!(smc_core::digital::simulate(&cfg, x0, -1.0, &0.0, &cancel).is_err());
}

#[test]
fn a_run_is_refused_above_the_budget_before_it_starts() {
    use smc_core::digital::sizing::{ARRAY_BYTES_PER_SAMPLE, BYTES_PER_SAMPLE, check_memory};
    // The stored run and the arrays read from it.
    const PER_SAMPLE: u64 = BYTES_PER_SAMPLE + ARRAY_BYTES_PER_SAMPLE;
    use smc_core::digital::storage::Pending;
    use smc_core::memory::Budget;
    let mut cfg = Config::new(torsional(), 1e-3);
    // 1000 samples over [0, 1) and the state at t_end.
    let need = 1001 * PER_SAMPLE;
    let fits = Budget::argument(need).unwrap();
    assert_eq!(
        check_memory(&cfg, 1.0, false, &fits).unwrap(),
        u128::from(need)
    );
    let tight = Budget::argument(need - 1).unwrap();
    let msg = check_memory(&cfg, 1.0, false, &tight)
        .unwrap_err()
        .to_string();
    assert!(
        msg.starts_with("invalid input t_end, period: a digital run of 1000 samples"),
        "{msg}"
    );
    assert!(msg.contains(&format!("needs {need} bytes")), "{msg}");
    assert!(msg.contains(&format!("1001 x {PER_SAMPLE} bytes")), "{msg}");
    let x0 = Vector2::new(0.5, 1.5);
    assert_eq!(
        Pending::new(&cfg, x0, 1.0, &0.0, Some(&tight)).unwrap_err(),
        check_memory(&cfg, 1.0, false, &tight).unwrap_err()
    );
    // A table reference and backlash hold more per sample.
    assert_eq!(
        check_memory(&cfg, 1.0, true, &Budget::argument(u64::MAX).unwrap()).unwrap(),
        1001 * u128::from(PER_SAMPLE + 24)
    );
    cfg.backlash = Some(
        smc_core::digital::Backlash::new(0.01, 0.5, smc_core::digital::Measured::Motor).unwrap(),
    );
    assert_eq!(
        check_memory(&cfg, 1.0, false, &Budget::argument(u64::MAX).unwrap()).unwrap(),
        1001 * u128::from(PER_SAMPLE + 32)
    );
    // More samples than max_samples: that error first, as before.
    cfg.max_samples = 10;
    let e = check_memory(&cfg, 1.0, false, &fits)
        .unwrap_err()
        .to_string();
    assert!(e.contains("more than max_samples = 10"), "{e}");
}

#[test]
fn a_stored_run_is_replayed_and_its_first_difference_named() {
    let cfg = Config {
        counts_per_rev: Some(ecp::COUNTS_PER_REV),
        noise_std: 1e-4,
        seed: 11,
        delay: true,
        ..Config::new(torsional(), ecp::PERIOD)
    };
    let run = simulate(&cfg, Vector2::new(0.5, 1.5), 1.0, &0.0).unwrap();
    run.validate().unwrap();
    let refused = |change: &dyn Fn(&mut DigitalRun), want: &str| {
        let mut bad = run.clone();
        change(&mut bad);
        let e = bad.validate().unwrap_err().to_string();
        assert!(e.contains(want), "{want:?} not in {e}");
    };
    refused(
        &|r| r.x[50][1] = 1e308,
        "invalid input x: x[50] is not the loop's",
    );
    refused(
        &|r| r.envelope[7][0] -= 1e-15,
        "invalid input envelope: envelope[7]",
    );
    refused(
        &|r| r.x_end[1] += 1e-15,
        "invalid input x_end: is not the loop's",
    );
    // Another noise seed gives other measurements from the first sample on.
    refused(
        &|r| r.config.seed = 12,
        "invalid input y: y[0] is not the loop's",
    );
    // A moving reference is replayed from the stored rows.
    let cosine = Cosine {
        amplitude: 1.0,
        omega: 1.0,
    };
    let tracked = simulate(&cfg, Vector2::new(0.0, 0.0), 1.0, &cosine).unwrap();
    tracked.validate().unwrap();
    let mut bad = tracked.clone();
    bad.reference[30][1] += 1e-9;
    let e = bad.validate().unwrap_err().to_string();
    assert!(e.contains("reference[30]"), "{e}");
}

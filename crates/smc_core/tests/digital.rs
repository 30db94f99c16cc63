//! The sampled-data implementation: exact ZOH propagation, convergence to the exact engine as
//! h -> 0, Coulomb sticking, the observers, metrics, the h-scaling of the bounds, the batch,
//! and the errors.

use nalgebra::{Matrix2, Vector2};
use smc_core::batch::{Column, OnInvalid};
use smc_core::cancel::NEVER;
use smc_core::digital::batch::{
    DigitalInputs, DigitalOptions, STATUS_END, STATUS_INVALID, Shared, run_into,
};
use smc_core::digital::observer::{self, poles};
use smc_core::digital::plant::Piece;
use smc_core::digital::{
    Config, DigitalRun, MetricOptions, Metrics, ObserverKind, Plant, SampledLaw, SampledReference,
    Table,
};
use smc_core::{Axis, CoreError, Cosine, Options, Trajectory, ecp};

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
fn every_period_is_the_closed_form_of_its_held_input() {
    let axis = torsional();
    let b = axis.b();
    let mut cfg = Config::new(axis, ecp::PERIOD);
    cfg.observer = ObserverKind::Discrete;
    cfg.counts_per_rev = Some(ecp::COUNTS_PER_REV);
    let run = simulate(&cfg, Vector2::new(0.5, 1.5), 5.0, &0.0).unwrap();
    assert_eq!(run.t.len(), 1132);
    for k in 0..run.t.len() - 1 {
        let (x, u, h) = (run.x[k], run.u[k], run.t[k + 1] - run.t[k]);
        // x2 = c + (x2k - c) e^{-b h}, x1 = x1k + c h + (x2k - c)(1 - e^{-b h})/b, c = u/b.
        let c = u / b;
        let e = (-b * h).exp();
        let x2 = c + (x[1] - c) * e;
        let x1 = x[0] + c * h + (x[1] - c) * (1.0 - e) / b;
        let next = run.x[k + 1];
        assert!(
            (next[0] - x1).abs() < 1e-14 && (next[1] - x2).abs() < 1e-14,
            "k = {k}"
        );
    }
    // The dense evaluation between samples is the same closed form.
    let t = run.t[100] + 1e-3;
    let x = run.state_at(t).unwrap();
    let (c, e) = (run.u[100] / b, (-b * 1e-3).exp());
    assert!((x[1] - (c + (run.x[100][1] - c) * e)).abs() < 1e-14);
    assert_eq!(run.state_at(run.t[7]).unwrap(), run.x[7]);
    assert!((run.state_at(5.0).unwrap() - run.x_end).norm() < 1e-15);
    assert!(run.state_at(5.1).is_err() && run.state_at(f64::NAN).is_err());
}

#[test]
fn converges_to_the_exact_engine_of_example_9_as_h_shrinks() {
    let axis = torsional();
    let x0 = Vector2::new(0.5, 1.5);
    let exact =
        Trajectory::simulate(axis, x0, Options::new(Some(5.0), None, 1_000_000).unwrap()).unwrap();
    let errs: Vec<f64> = [1e-3, 1e-4, 1e-5]
        .iter()
        .map(|&h| {
            let run = simulate(&Config::new(axis, h), x0, 5.0, &0.0).unwrap();
            (0..run.t.len())
                .step_by(7)
                .map(|k| (run.x[k][0] - exact.state_at(run.t[k]).unwrap()[0]).abs())
                .fold(0.0, f64::max)
        })
        .collect();
    // Measured: 8.8e-3, 2.1e-3, 4.5e-4 (a factor 4.3-4.5 per decade, about h^0.65: the
    // sampled relay's late switches shift the phase of the final oscillation).
    assert!(
        errs[1] < errs[0] / 3.0 && errs[2] < errs[1] / 3.0,
        "{errs:?}"
    );
    assert!(errs[2] < 1e-3, "{errs:?}");
}

#[test]
fn coulomb_stop_is_analytic_then_sticks_or_reverses() {
    let (b, fc, v0) = (1.5, 0.8, 2.0);
    let p = Plant::new(b, 0.0, fc).unwrap();
    // |u| < Fc: decelerate with net force u - Fc, stop at ln(1 + b v0/(Fc - u))/b, stick.
    let u = 0.5;
    let mut pieces: Vec<Piece> = Vec::new();
    let x = p.advance(Vector2::new(0.1, v0), u, 3.0, |pc| pieces.push(*pc));
    let t_stop = (1.0 + b * v0 / (fc - u)).ln() / b;
    assert!((pieces[0].tau - t_stop).abs() < 1e-15);
    assert_eq!(pieces.len(), 2);
    assert_eq!(pieces[1].terminal, None);
    assert!((x[0] - (0.1 + (v0 - (fc - u) * t_stop) / b)).abs() < 1e-14);
    assert_eq!(x[1], 0.0);
    // |u| > Fc against the motion: stop, then reverse under net force u + Fc.
    let u = -1.2;
    let mut pieces: Vec<Piece> = Vec::new();
    let x = p.advance(Vector2::new(0.0, v0), u, 3.0, |pc| pieces.push(*pc));
    let t_stop = (1.0 + b * v0 / (fc - u)).ln() / b;
    assert_eq!(pieces.len(), 2);
    assert!((pieces[0].tau - t_stop).abs() < 1e-15);
    let c = (u + fc) / b;
    let tau = 3.0 - t_stop;
    let x1_stop = (v0 - (fc - u) * t_stop) / b;
    let x1 = x1_stop + c * tau - c * (1.0 - (-b * tau).exp()) / b;
    let x2 = c * (1.0 - (-b * tau).exp());
    assert!((x[0] - x1).abs() < 1e-14 && (x[1] - x2).abs() < 1e-15);
    // In the loop: a friction level above the authority freezes the axis at its first stop.
    let axis = torsional();
    let mut cfg = Config::new(axis, 1e-3);
    cfg.coulomb = 1.2 * axis.alpha();
    let run = simulate(&cfg, Vector2::new(0.0, 0.3), 2.0, &1.0).unwrap();
    // u = +alpha (target ahead, below cruise speed): net force alpha - Fc < 0.
    let net = axis.alpha() - cfg.coulomb;
    let t_stop = (1.0 + axis.b() * 0.3 / -net).ln() / axis.b();
    let k = run.t.iter().position(|&t| t > t_stop).unwrap();
    assert!(run.x[k - 1][1] > 0.0 && run.x[k][1] == 0.0);
    assert!(run.x[k..].iter().all(|x| *x == run.x[k]));
}

#[test]
fn continuous_observer_error_decays_as_exp_f_t() {
    // Without friction and disturbance the observer error e = x - xh obeys e' = F e.
    let (b, gain) = (2.0, [30.0, 100.0]);
    let p = Plant::new(b, 0.0, 0.0).unwrap();
    let x0 = Vector2::new(0.3, -0.7);
    let xh0 = Vector2::new(0.1, 0.4);
    let (u, tau) = (1.3, 0.05);
    let mut xh = xh0;
    let x = p.advance(x0, u, tau, |pc| {
        xh = observer::continuous_step(&p, gain, pc, u, xh);
    });
    let [(pa, _), (pb, _)] = poles(b, gain);
    let f = Matrix2::new(-gain[0], 1.0, -gain[1], -b);
    let i = Matrix2::identity();
    let exp_ft = ((f - i * pb) * (pa * tau).exp() - (f - i * pa) * (pb * tau).exp()) / (pa - pb);
    let e = exp_ft * (x0 - xh0);
    assert!(
        ((x - xh) - e).abs().max() < 1e-14,
        "{}",
        ((x - xh) - e).abs().max()
    );
}

#[test]
fn continuous_and_discrete_observers_agree_for_short_periods() {
    // The discrete observer holds y over the period, the continuous one sees x1(t): their
    // speed estimates differ by O(h).
    let axis = torsional();
    let diff = |h: f64| {
        let mut a = Config::new(axis, h);
        a.observer = ObserverKind::Discrete;
        let mut c = a;
        c.observer = ObserverKind::Continuous;
        let ra = simulate(&a, Vector2::new(0.5, 1.5), 0.4, &0.0).unwrap();
        let rc = simulate(&c, Vector2::new(0.5, 1.5), 0.4, &0.0).unwrap();
        ra.estimate
            .iter()
            .zip(&rc.estimate)
            .map(|(p, q)| (p[1] - q[1]).abs())
            .fold(0.0, f64::max)
    };
    let (d1, d2) = (diff(1e-3), diff(1e-4));
    assert!(d2 < d1 / 5.0 && d2 < 0.05, "{d1} {d2}");
}

fn hand_run(relay: Vec<i8>, u: Vec<f64>, x: Vec<Vector2<f64>>) -> DigitalRun {
    let n = x.len();
    let mut config = Config::new(torsional(), 1.0);
    config.observer = ObserverKind::Ideal;
    DigitalRun {
        config,
        t_end: n as f64,
        t: (0..n).map(|k| k as f64).collect(),
        y: x.iter().map(|v| v[0]).collect(),
        estimate: x.clone(),
        envelope: x.iter().map(|v| [v[0], v[0], v[1], v[1]]).collect(),
        x_end: x[n - 1],
        other: Vec::new(),
        other_end: None,
        reference: vec![[0.0; 3]; n + 1],
        target: Some(0.0),
        x,
        u,
        relay,
    }
}

#[test]
fn metrics_of_a_hand_computable_signal() {
    // 8 samples, t = 0..7, window = last half [4, 8].
    let relay = vec![1, 1, -1, 0, 1, -1, -1, 1];
    let u: Vec<f64> = relay.iter().map(|&s| -2.0 * f64::from(s)).collect();
    let x = vec![
        Vector2::new(2.0, 0.0),
        Vector2::new(1.5, -0.95),
        Vector2::new(1.0, -1.05),
        Vector2::new(0.5, -1.0),
        Vector2::new(-0.1, 0.2),
        Vector2::new(0.05, 0.1),
        Vector2::new(-0.2, -0.3),
        Vector2::new(0.1, 0.05),
    ];
    let run = hand_run(relay, u, x);
    let m = Metrics::compute(&run, &MetricOptions::default());
    // Sign changes between non-zero signs: 1->-1 (k2), -1->1 (k4), 1->-1 (k5), -1->1 (k7).
    assert_eq!(m.n_switches, 4);
    assert_eq!(m.switching_frequency, 3.0 / 4.0);
    // |u| jumps of 4 at k2, k4, k5, k7 and of 2 at k3 and k4 around the 0 sign.
    assert_eq!(m.total_variation, 4.0 + 2.0 + 2.0 + 4.0 + 0.0 + 4.0);
    assert_eq!(m.position_bound, 0.2);
    assert_eq!(m.velocity_bound, 0.3);
    // Halves [4, 6) and [6, 8).
    assert_eq!(m.position_ratio, 0.2 / 0.1);
    assert_eq!(m.velocity_ratio, 0.3 / 0.2);
    // Cruise (beta = 1, band 0.1): from k1 while x1 > 0: errors 0.05, 0.05, 0.0.
    assert_eq!(m.time_to_cruise, 1.0);
    assert!((m.cruise_rms - (0.005_f64 / 3.0).sqrt()).abs() < 1e-15);
    assert!((m.cruise_max - 0.05).abs() < 1e-15);
    assert_eq!((m.final_e1, m.final_e2), (0.1, 0.05));
}

/// Least-squares slope of `ln y` against `ln x`.
fn slope(x: &[f64], y: &[f64]) -> f64 {
    let n = x.len() as f64;
    let lx: Vec<f64> = x.iter().map(|v| v.ln()).collect();
    let ly: Vec<f64> = y.iter().map(|v| v.ln()).collect();
    let mx = lx.iter().sum::<f64>() / n;
    let my = ly.iter().sum::<f64>() / n;
    let sxy: f64 = lx.iter().zip(&ly).map(|(a, b)| (a - mx) * (b - my)).sum();
    let sxx: f64 = lx.iter().map(|a| (a - mx) * (a - mx)).sum();
    sxy / sxx
}

#[test]
fn sampled_bounds_scale_as_predicted() {
    // Prediction (module docs): velocity bound alpha sqrt(3h/(2b)) ∝ h^(1/2), position bound
    // 3 alpha h/(4b) ∝ h. Ideal measurement, no quantization, torsional axis, 8 periods over
    // a factor 32 (sqrt(3 b h/2) <= 0.17).
    let axis = torsional();
    let (b, alpha) = (axis.b(), axis.alpha());
    let hs: Vec<f64> = (0..8)
        .map(|i| 2.5e-4 * 2_f64.powf(f64::from(i) * 5.0 / 7.0))
        .collect();
    let (mut pos, mut vel) = (Vec::new(), Vec::new());
    for &h in &hs {
        let run = simulate(&Config::new(axis, h), Vector2::new(0.5, 1.5), 20.0, &0.0).unwrap();
        let m = Metrics::compute(&run, &MetricOptions::default());
        // Stationary: the bound no longer shrinks over the window.
        assert!(
            m.position_ratio > 0.95 && m.velocity_ratio > 0.95,
            "h = {h}: {m:?}"
        );
        // Prefactors: the measured sup over the window lies between 1 and 1.6 times the mean-
        // delay prediction (a late switch is delayed by up to h, 2x the mean, in the worst
        // cycle; the measured ratios range over 1.03-1.56).
        let law = SampledLaw::new(b, alpha, h).unwrap();
        let (pp, vp) = (law.position, law.velocity);
        assert!(
            (0.9..1.8).contains(&(m.position_bound / pp)),
            "h = {h}: {m:?}"
        );
        assert!(
            (0.9..1.4).contains(&(m.velocity_bound / vp)),
            "h = {h}: {m:?}"
        );
        // Half cycles last about 2 v/alpha: alpha/(2 v) sign changes per second (at the
        // measured v; the law's own frequency is the same formula at its v).
        let f = alpha / (2.0 * m.velocity_bound);
        assert_eq!(law.switching_frequency, alpha / (2.0 * vp));
        assert!(
            (m.switching_frequency / f - 1.0).abs() < 0.25,
            "h = {h}: {m:?}"
        );
        pos.push(m.position_bound);
        vel.push(m.velocity_bound);
    }
    // The prefactor ratios stay within [0.9, 1.8], i.e. ln-residuals within +-0.35 over a ln-
    // range of 3.47: the fitted slopes cannot move by more than about 0.15 (position) and
    // 0.1 (velocity, ratios within [0.9, 1.4]).
    let (p, q) = (slope(&hs, &pos), slope(&hs, &vel));
    eprintln!("position exponent {p:.4}, velocity exponent {q:.4}");
    assert!((p - 1.0).abs() < 0.15, "position exponent {p}");
    assert!((q - 0.5).abs() < 0.1, "velocity exponent {q}");
}

#[test]
fn tracking_cosine_uses_the_reference_at_the_samples() {
    let axis = torsional();
    let mut cfg = Config::new(axis, ecp::PERIOD);
    cfg.observer = ObserverKind::Discrete;
    cfg.counts_per_rev = Some(ecp::COUNTS_PER_REV);
    let r = Cosine {
        amplitude: 1.0,
        omega: 1.0,
    };
    let run = simulate(&cfg, Vector2::new(0.0, 0.0), 20.0, &r).unwrap();
    let m = Metrics::compute(&run, &MetricOptions::default());
    assert!(m.position_bound < 0.02 && m.velocity_bound < 0.5, "{m:?}");
    // The same run from a table of the reference values.
    let vals: Vec<[f64; 3]> = run.reference.clone();
    let table = Table::new(vals).unwrap();
    let again = simulate(&cfg, Vector2::new(0.0, 0.0), 20.0, &table).unwrap();
    assert_eq!(again.x, run.x);
    assert!(
        simulate(
            &cfg,
            Vector2::zeros(),
            20.0,
            &Table::new(vec![[0.0; 3]]).unwrap()
        )
        .is_err()
    );
}

#[test]
fn noise_is_seeded_delay_shifts_and_saturation_clips() {
    let axis = torsional();
    let mut cfg = Config::new(axis, 1e-3);
    cfg.noise_std = 1e-3;
    cfg.seed = 11;
    let a = simulate(&cfg, Vector2::new(0.5, 1.5), 1.0, &0.0).unwrap();
    let b = simulate(&cfg, Vector2::new(0.5, 1.5), 1.0, &0.0).unwrap();
    assert_eq!(a, b);
    cfg.seed = 12;
    let c = simulate(&cfg, Vector2::new(0.5, 1.5), 1.0, &0.0).unwrap();
    assert_ne!(a.y, c.y);
    let mut cfg = Config::new(axis, 1e-3);
    cfg.delay = true;
    let d = simulate(&cfg, Vector2::new(0.5, 1.5), 1.0, &0.0).unwrap();
    assert_eq!(d.u[0], 0.0);
    for k in 1..d.u.len() {
        assert_eq!(d.u[k], -axis.alpha() * f64::from(d.relay[k - 1]));
    }
    let mut cfg = Config::new(axis, 1e-3);
    cfg.u_max = Some(1.0);
    let s = simulate(&cfg, Vector2::new(0.5, 1.5), 1.0, &0.0).unwrap();
    assert!(s.u.iter().all(|u| u.abs() == 1.0));
}

#[test]
fn bad_inputs_are_named() {
    let axis = torsional();
    let x0 = Vector2::new(0.5, 1.5);
    let err = |cfg: Config, t_end: f64| simulate(&cfg, x0, t_end, &0.0).unwrap_err().to_string();
    let base = Config::new(axis, 1e-3);
    assert!(
        err(
            Config {
                period: 0.0,
                ..base
            },
            1.0
        )
        .contains("period: the sample period must be > 0")
    );
    assert!(
        err(
            Config {
                period: 2.0,
                ..base
            },
            1.0
        )
        .contains("longer than the horizon")
    );
    assert!(
        err(
            Config {
                period: f64::NAN,
                ..base
            },
            1.0
        )
        .contains("period: must be finite")
    );
    assert!(err(base, f64::INFINITY).contains("t_end"));
    assert!(
        err(
            Config {
                coulomb: -1.0,
                ..base
            },
            1.0
        )
        .contains("coulomb")
    );
    assert!(
        err(
            Config {
                counts_per_rev: Some(0),
                ..base
            },
            1.0
        )
        .contains("counts_per_rev")
    );
    assert!(
        err(
            Config {
                noise_std: -1.0,
                ..base
            },
            1.0
        )
        .contains("noise_std")
    );
    assert!(
        err(
            Config {
                u_max: Some(0.0),
                ..base
            },
            1.0
        )
        .contains("u_max")
    );
    assert!(
        err(
            Config {
                max_samples: 10,
                ..base
            },
            1.0
        )
        .contains("max_samples")
    );
    let unstable = Config {
        observer: ObserverKind::Discrete,
        gain: [-200.0, 10.0],
        ..base
    };
    let msg = err(unstable, 1.0);
    assert!(msg.contains("gain") && msg.contains("poles"), "{msg}");
    let msg = simulate(&base, Vector2::new(f64::NAN, 0.0), 1.0, &0.0)
        .unwrap_err()
        .to_string();
    assert!(msg.contains("x0"), "{msg}");
}

#[test]
fn batch_matches_single_runs_and_flags_bad_rows() {
    let axis = torsional();
    let periods = [1e-3, 2e-3, 4.42e-3, -1.0];
    let coulomb = [0.0, 0.1, 0.5, 0.0];
    let inputs = DigitalInputs {
        x1: Column::Scalar(0.5),
        x2: Column::Scalar(1.5),
        b: Column::Scalar(axis.b()),
        alpha: Column::Scalar(axis.alpha()),
        beta: Column::Scalar(1.0),
        d: Column::Scalar(0.0),
        target: Column::Scalar(0.0),
        period: Column::Values(&periods),
        counts: Column::Scalar(16_000.0),
        coulomb: Column::Values(&coulomb),
        backlash: Column::Scalar(0.0),
        noise_std: Column::Scalar(1e-4),
        delay: Column::Scalar(0.0),
        observer: Column::Scalar(f64::from(ObserverKind::Discrete as u8)),
        seed: Column::Values(&[1.0, 2.0, 3.0, 4.0]),
    };
    let base = Config::new(axis, 1.0);
    let opts = MetricOptions::default();
    let dopts = DigitalOptions {
        shared: Shared::of(&base),
        t_end: 3.0,
        metrics: opts,
    };
    let mut metrics = vec![0.0; 4 * Metrics::LEN];
    let mut status = vec![9_u8; 4];
    let e = run_into(
        &inputs,
        0,
        &dopts,
        &mut metrics,
        &mut status,
        OnInvalid::Raise,
        &NEVER,
    )
    .unwrap_err()
    .to_string();
    assert!(
        e.contains("row 3 is invalid") && e.contains("period"),
        "{e}"
    );
    run_into(
        &inputs,
        0,
        &dopts,
        &mut metrics,
        &mut status,
        OnInvalid::Flag,
        &NEVER,
    )
    .unwrap();
    assert_eq!(status, [STATUS_END, STATUS_END, STATUS_END, STATUS_INVALID]);
    assert!(metrics[3 * Metrics::LEN..].iter().all(|v| v.is_nan()));
    for i in 0..3 {
        let (cfg, x0, target) = inputs.sample(i, &Shared::of(&base)).unwrap();
        let run = simulate(&cfg, x0, 3.0, &target).unwrap();
        let m = Metrics::compute(&run, &opts).to_array();
        assert_eq!(&metrics[i * Metrics::LEN..(i + 1) * Metrics::LEN], &m);
    }
}

#[test]
fn backlash_zero_is_the_rigid_axis_and_small_gaps_converge_to_it() {
    use smc_core::digital::{Backlash, Measured};
    let axis = torsional();
    let mut rigid = Config::new(axis, 1e-3);
    rigid.observer = ObserverKind::Continuous;
    let x0 = Vector2::new(0.5, 1.5);
    let base = simulate(&rigid, x0, 3.0, &0.0).unwrap();
    let with = |delta: f64, measured: Measured| {
        let cfg = Config {
            backlash: Some(Backlash::new(delta, 0.4, measured).unwrap()),
            ..rigid
        };
        simulate(&cfg, x0, 3.0, &0.0).unwrap()
    };
    let zero = with(0.0, Measured::Load);
    assert_eq!(zero.x, base.x);
    assert_eq!(zero.other, base.x);
    assert_eq!(zero.estimate, base.estimate);
    // Until the first relay decision differs, the gap perturbs the motor's velocity by at
    // most the free-flight gain: crossing the gap 2 delta at acceleration alpha/(1 - r) takes
    // sqrt(4 delta (1 - r)/alpha) and adds sqrt(4 alpha delta/(1 - r)): O(delta^(1/2)).
    let gap = |delta: f64| {
        let run = with(delta, Measured::Motor);
        let k = (0..run.u.len())
            .find(|&k| run.u[k] != base.u[k])
            .unwrap_or(run.u.len());
        assert!(k > 100, "delta = {delta}: decisions differ from sample {k}");
        (0..k)
            .map(|i| (run.x[i] - base.x[i]).abs().max())
            .fold(0.0, f64::max)
    };
    let bound = |delta: f64| (4.0 * axis.alpha() * delta / 0.6).sqrt();
    let (g1, g2) = (gap(1e-3), gap(1e-5));
    assert!(g1 <= bound(1e-3) && g2 <= bound(1e-5), "{g1} {g2}");
    // Measured 0.0696 and 0.00677: the sqrt law (a factor 10 for a factor 100).
    assert!(g2 < g1 / 7.0 && g2 > g1 / 14.0, "{g1} {g2}");
    // The gap stays within [-delta, delta] at every sample, and the load lags the motor.
    let run = with(0.02, Measured::Motor);
    for (m, l) in run.x.iter().zip(&run.other) {
        assert!((m[0] - l[0]).abs() <= 0.02 * (1.0 + 1e-12), "{m} {l}");
    }
    let m = Metrics::compute(&run, &MetricOptions::default());
    assert!(
        m.position_bound.is_finite() && m.position_bound < 0.1,
        "{m:?}"
    );
    assert!(run.state_at(1.0).is_err());
    let both = Config {
        coulomb: 0.1,
        ..Config {
            backlash: Some(Backlash::new(0.01, 0.4, Measured::Motor).unwrap()),
            ..rigid
        }
    };
    assert!(simulate(&both, x0, 1.0, &0.0).is_err());
}

#[test]
fn the_default_sample_bound_is_sized_by_memory_and_the_error_says_what_is_needed() {
    use smc_core::digital::config::DEFAULT_MAX_SAMPLES;
    use smc_core::digital::sizing::BYTES_PER_SAMPLE;
    // One stored run at the default bound fits in well under a gigabyte.
    const { assert!(DEFAULT_MAX_SAMPLES * BYTES_PER_SAMPLE < 500_000_000) };
    let cfg = Config::new(torsional(), 1e-6);
    let e = simulate(&cfg, Vector2::new(0.5, 1.5), 49.0, &0.0)
        .unwrap_err()
        .to_string();
    // 49 / 1e-6 = 49e6 samples, at 113 B each 5.537e9 bytes.
    for part in [
        "49000000 samples",
        "5.537e9 bytes",
        "`max_samples`",
        "`period`",
    ] {
        assert!(e.contains(part), "{part}: {e}");
    }
}

fn batch_inputs<'a>(x1: Column<'a>, period: Column<'a>) -> DigitalInputs<'a> {
    let axis = torsional();
    DigitalInputs {
        x1,
        x2: Column::Scalar(1.5),
        b: Column::Scalar(axis.b()),
        alpha: Column::Scalar(axis.alpha()),
        beta: Column::Scalar(1.0),
        d: Column::Scalar(0.0),
        target: Column::Scalar(0.0),
        period,
        counts: Column::Scalar(0.0),
        coulomb: Column::Scalar(0.0),
        backlash: Column::Scalar(0.0),
        noise_std: Column::Scalar(0.0),
        delay: Column::Scalar(0.0),
        observer: Column::Scalar(f64::from(ObserverKind::Discrete as u8)),
        seed: Column::Scalar(0.0),
    }
}

#[test]
fn batch_columns_are_taken_by_name() {
    let x1 = [0.1, 0.2];
    let inputs = batch_inputs(Column::Values(&x1), Column::Scalar(0.01));
    let named = DigitalInputs::NAMES.map(|name| {
        let column = match name {
            "x1" => inputs.x1,
            "period" => inputs.period,
            "observer" => inputs.observer,
            "x2" => inputs.x2,
            "b" => inputs.b,
            "alpha" => inputs.alpha,
            "beta" => inputs.beta,
            "counts_per_rev" => inputs.counts,
            _ => Column::Scalar(0.0),
        };
        (name, column)
    });
    let rebuilt = DigitalInputs::from_named(&named).unwrap();
    let shared = Shared::of(&Config::new(torsional(), 1.0));
    for i in 0..2 {
        assert_eq!(
            rebuilt.sample(i, &shared).unwrap(),
            inputs.sample(i, &shared).unwrap()
        );
    }
    let e = |cols: &[(&str, Column<'_>)]| DigitalInputs::from_named(cols).unwrap_err().to_string();
    assert!(e(&named[1..]).starts_with("invalid input inputs: column \"x1\" is missing"));
    let mut twice = named.to_vec();
    twice.push(("seed", Column::Scalar(1.0)));
    assert_eq!(
        e(&twice),
        "invalid input inputs: column \"seed\" is given twice"
    );
    twice.pop();
    twice.push(("gain", Column::Scalar(1.0)));
    assert!(e(&twice).starts_with("invalid input inputs: \"gain\" is not a column"));
}

#[test]
fn a_batch_row_past_the_sample_bound_is_flagged_not_an_abort() {
    let periods = [4.42e-3, 1e-6];
    let inputs = batch_inputs(Column::Scalar(0.5), Column::Values(&periods));
    let dopts = DigitalOptions {
        shared: Shared::of(&Config::new(torsional(), 1.0)),
        t_end: 49.0,
        metrics: MetricOptions::default(),
    };
    let mut metrics = vec![0.0; 2 * Metrics::LEN];
    let mut status = vec![9_u8; 2];
    let e = run_into(
        &inputs,
        0,
        &dopts,
        &mut metrics,
        &mut status,
        OnInvalid::Raise,
        &NEVER,
    )
    .unwrap_err()
    .to_string();
    assert!(e.contains("row 1") && e.contains("max_samples"), "{e}");
    run_into(
        &inputs,
        0,
        &dopts,
        &mut metrics,
        &mut status,
        OnInvalid::Flag,
        &NEVER,
    )
    .unwrap();
    assert_eq!(status, [STATUS_END, STATUS_INVALID]);
}

#[test]
fn streamed_metrics_equal_those_of_the_stored_run() {
    use smc_core::digital::simulate_metrics;
    use smc_core::digital::{Backlash, Measured};
    let axis = torsional();
    let mut cfg = Config::new(axis, ecp::PERIOD);
    cfg.observer = ObserverKind::Discrete;
    cfg.counts_per_rev = Some(ecp::COUNTS_PER_REV);
    cfg.noise_std = 1e-4;
    cfg.seed = 7;
    let opts = MetricOptions::new(0.4, 0.2).unwrap();
    let x0 = Vector2::new(0.5, 1.5);
    let bits = |m: Metrics| m.to_array().map(f64::to_bits);
    let cosine = Cosine {
        amplitude: 1.0,
        omega: 1.0,
    };
    let delayed = Config { delay: true, ..cfg };
    let geared = Config {
        backlash: Some(Backlash::new(0.01, 0.4, Measured::Load).unwrap()),
        ..cfg
    };
    let friction = Config {
        coulomb: 0.3,
        ..cfg
    };
    for c in [cfg, delayed, geared, friction] {
        let stored = Metrics::compute(&simulate(&c, x0, 6.0, &0.3).unwrap(), &opts);
        assert_eq!(
            bits(
                simulate_metrics(&c, x0, 6.0, &0.3, &opts, &NEVER)
                    .unwrap()
                    .unwrap()
            ),
            bits(stored)
        );
        assert!(
            stored.n_switches > 10 && stored.cruise_rms.is_finite(),
            "{stored:?}"
        );
    }
    let stored = Metrics::compute(&simulate(&cfg, x0, 12.0, &cosine).unwrap(), &opts);
    let streamed = simulate_metrics(&cfg, x0, 12.0, &cosine, &opts, &NEVER)
        .unwrap()
        .unwrap();
    assert_eq!(bits(streamed), bits(stored));
    // The same errors as the stored run.
    let bad = Config {
        max_samples: 10,
        ..cfg
    };
    let e = simulate_metrics(&bad, x0, 6.0, &0.0, &opts, &NEVER).unwrap_err();
    assert!(e.to_string().contains("max_samples"), "{e}");
}

#[test]
fn a_batch_start_past_the_rows_is_a_named_error_not_a_panic() {
    let x1: Vec<f64> = (0..100).map(|i| f64::from(i) * 1e-2).collect();
    let inputs = batch_inputs(Column::Values(&x1), Column::Scalar(0.1));
    let dopts = DigitalOptions {
        shared: Shared::of(&Config::new(torsional(), 1.0)),
        t_end: 1.0,
        metrics: MetricOptions::default(),
    };
    let mut metrics = vec![0.0; 16 * Metrics::LEN];
    let mut status = vec![9_u8; 16];
    // 2^64 - 8 + 16 wraps to 8 <= 100 without a checked sum; 90 + 16 > 100.
    for start in [usize::MAX - 7, 90] {
        let e = run_into(
            &inputs,
            start,
            &dopts,
            &mut metrics,
            &mut status,
            OnInvalid::Flag,
            &NEVER,
        )
        .unwrap_err()
        .to_string();
        assert!(e.contains("start"), "{e}");
    }
    // A per-sample column of length 1 holds one row, not a scalar.
    let one = [0.5];
    let single = batch_inputs(Column::Values(&one), Column::Scalar(0.1));
    let e = run_into(
        &single,
        3,
        &dopts,
        &mut metrics,
        &mut status,
        OnInvalid::Flag,
        &NEVER,
    )
    .unwrap_err();
    assert!(e.to_string().contains("batch size 1"), "{e}");
    run_into(
        &inputs,
        84,
        &dopts,
        &mut metrics,
        &mut status,
        OnInvalid::Raise,
        &NEVER,
    )
    .unwrap();
    assert!(status.iter().all(|&s| s == STATUS_END));
}

#[test]
fn a_cancelled_batch_reports_exactly_the_rows_that_ran() {
    use smc_core::cancel::Cancel;
    // 16 short rows (2000 samples: one chunk of the batch), then 16 rows of 10^8 samples
    // (seconds each, even in release builds): cancelled 0.5 s in, the long rows are cut
    // inside their runs.
    let x1: Vec<f64> = (0..32).map(|i| -1.0 + f64::from(i) / 16.0).collect();
    let periods: Vec<f64> = (0..32).map(|i| if i < 16 { 1e-3 } else { 2e-8 }).collect();
    let inputs = batch_inputs(Column::Values(&x1), Column::Values(&periods));
    let mut base = Config::new(torsional(), 1.0);
    base.max_samples = 200_000_000;
    let dopts = DigitalOptions {
        shared: Shared::of(&base),
        t_end: 2.0,
        metrics: MetricOptions::default(),
    };
    let n = x1.len();
    // Cancelled before the start: nothing runs, nothing is written.
    let cancel = Cancel::new();
    cancel.cancel();
    let mut m = vec![7.0; n * Metrics::LEN];
    let mut s = vec![9_u8; n];
    let ran = run_into(
        &inputs,
        0,
        &dopts,
        &mut m,
        &mut s,
        OnInvalid::Raise,
        &cancel,
    );
    assert_eq!(ran.unwrap().count(), 0);
    assert!(m.iter().all(|&v| v == 7.0) && s.iter().all(|&v| v == 9));
    // Cancelled while running: the rows reported ran are those of an uncancelled call, bit
    // for bit; the others are untouched.
    let cancel = Cancel::new();
    let (mut m, mut s) = (vec![7.0; n * Metrics::LEN], vec![9_u8; n]);
    let ran = std::thread::scope(|sc| {
        sc.spawn(|| {
            std::thread::sleep(std::time::Duration::from_millis(500));
            cancel.cancel();
        });
        run_into(
            &inputs,
            0,
            &dopts,
            &mut m,
            &mut s,
            OnInvalid::Raise,
            &cancel,
        )
    })
    .unwrap();
    assert!(ran.count() > 0 && !ran.is_complete(), "{ran:?}");
    let mut done = vec![false; n];
    for r in &ran.ranges {
        done[r.clone()].iter_mut().for_each(|d| *d = true);
    }
    assert!(
        done[16..].iter().all(|d| !d),
        "a row of 10^8 samples cannot end in 0.5 s"
    );
    for i in 0..n {
        let row = &m[i * Metrics::LEN..(i + 1) * Metrics::LEN];
        if done[i] {
            // Row i alone, uncancelled.
            let (mut want, mut want_s) = (vec![0.0; Metrics::LEN], vec![0_u8; 1]);
            run_into(
                &inputs,
                i,
                &dopts,
                &mut want,
                &mut want_s,
                OnInvalid::Raise,
                &NEVER,
            )
            .unwrap();
            assert_eq!(s[i], want_s[0]);
            assert!(
                row.iter()
                    .zip(&want)
                    .all(|(a, b)| a.to_bits() == b.to_bits()),
                "row {i}"
            );
        } else {
            assert_eq!(s[i], 9, "row {i}");
            assert!(row.iter().all(|&v| v == 7.0), "row {i}");
        }
    }
}

/// The metrics of rows `0..cuts.last()` of `inputs`, one `run_into` call per piece
/// `cuts[k]..cuts[k + 1]`, on a pool of `threads` threads.
fn noisy_batch(inputs: &DigitalInputs<'_>, cuts: &[usize], threads: usize) -> Vec<f64> {
    let opts = DigitalOptions {
        shared: Shared::of(&Config::new(torsional(), 1.0)),
        t_end: 0.5,
        metrics: MetricOptions::default(),
    };
    let n = *cuts.last().unwrap();
    let mut metrics = vec![0.0; n * Metrics::LEN];
    let mut status = vec![9_u8; n];
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap();
    pool.install(|| {
        for w in cuts.windows(2) {
            run_into(
                inputs,
                w[0],
                &opts,
                &mut metrics[w[0] * Metrics::LEN..w[1] * Metrics::LEN],
                &mut status[w[0]..w[1]],
                OnInvalid::Raise,
                &NEVER,
            )
            .unwrap();
        }
    });
    assert!(status.iter().all(|&s| s == STATUS_END));
    metrics
}

#[test]
fn the_noise_of_a_sample_does_not_depend_on_chunks_or_threads() {
    let seeds: Vec<f64> = (0..40).map(|i| f64::from(1000 + 7 * i)).collect();
    let x1: Vec<f64> = (0..40).map(|i| 0.3 + 0.01 * f64::from(i)).collect();
    let mut inputs = batch_inputs(Column::Values(&x1), Column::Scalar(2e-3));
    inputs.counts = Column::Scalar(16_000.0);
    inputs.noise_std = Column::Scalar(5e-3);
    inputs.seed = Column::Values(&seeds);
    let whole = noisy_batch(&inputs, &[0, 40], 2);
    assert_eq!(whole, noisy_batch(&inputs, &[0, 1, 7, 23, 24, 40], 1));
    assert_eq!(whole, noisy_batch(&inputs, &[0, 17, 40], 2));
    // Row 23 as a single run.
    let base = Config::new(torsional(), 1.0);
    let (cfg, x0, target) = inputs.sample(23, &Shared::of(&base)).unwrap();
    let single = Metrics::compute(
        &simulate(&cfg, x0, 0.5, &target).unwrap(),
        &MetricOptions::default(),
    );
    assert_eq!(
        &whole[23 * Metrics::LEN..24 * Metrics::LEN],
        &single.to_array()
    );
    // The noise matters: the noiseless batch differs, and so does a shifted seed column.
    inputs.noise_std = Column::Scalar(0.0);
    assert_ne!(whole, noisy_batch(&inputs, &[0, 40], 2));
    inputs.noise_std = Column::Scalar(5e-3);
    let shifted: Vec<f64> = seeds.iter().map(|s| s + 1.0).collect();
    inputs.seed = Column::Values(&shifted);
    assert_ne!(whole, noisy_batch(&inputs, &[0, 40], 2));
}

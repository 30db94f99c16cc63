//! The exact sensitivities against central finite differences of the double engine.

use nalgebra::Vector2;
use smc_core::cancel::NEVER;
use smc_core::sensitivity::{
    ALPHA, B, BETA, COINCIDENT, D, Grad, N_PARAMS, SETTLE_D_ZERO, START_AT_REST,
    START_ON_SWITCHING, Sensitivities, X10, X20,
};
use smc_core::{Axis, EventKind, Options, Trajectory};

/// A run at the parameter vector `p = (x1(0), x2(0), b, alpha, beta, d)`.
fn run(p: &[f64; N_PARAMS], t_end: Option<f64>, tol: Option<f64>) -> Trajectory {
    let axis = Axis::new(p[B], p[ALPHA], p[BETA], p[D]).unwrap();
    let opts = Options::new(t_end, tol, 100_000).unwrap();
    Trajectory::simulate(axis, Vector2::new(p[X10], p[X20]), opts).unwrap()
}

/// `[t, x1, x2]` of every event.
fn values(tr: &Trajectory) -> Vec<[f64; 3]> {
    tr.events().iter().map(|e| [e.t, e.x[0], e.x[1]]).collect()
}

fn kinds(tr: &Trajectory) -> Vec<EventKind> {
    tr.events().iter().map(|e| e.kind).collect()
}

/// Central difference of every event's `(t, x1, x2)` in column `j` with step `h`, or `None`
/// when the perturbed runs do not have the nominal sequence of events.
fn central(
    p: &[f64; N_PARAMS],
    j: usize,
    h: f64,
    t_end: Option<f64>,
    tol: Option<f64>,
    nominal: &[EventKind],
) -> Option<Vec<[f64; 3]>> {
    let (mut hi, mut lo) = (*p, *p);
    hi[j] += h;
    lo[j] -= h;
    let (a, b) = (run(&hi, t_end, tol), run(&lo, t_end, tol));
    if kinds(&a) != nominal || kinds(&b) != nominal {
        return None;
    }
    Some(
        values(&a)
            .iter()
            .zip(values(&b))
            .map(|(u, v)| [0, 1, 2].map(|r| (u[r] - v[r]) / (2.0 * h)))
            .collect(),
    )
}

fn row(s: &smc_core::sensitivity::EventSensitivity, r: usize) -> Grad {
    if r == 0 { s.t } else { s.x[r - 1] }
}

/// Checks every finite entry against central differences at two steps (a case whose two
/// differences disagree is ill-conditioned, e.g. within 1e-6 of a basin boundary, and is
/// skipped); returns the number of columns checked. `expect_nan` columns must be NaN after
/// the start.
fn check(p: [f64; N_PARAMS], t_end: Option<f64>, tol: Option<f64>, expect_nan: &[usize]) -> usize {
    let tr = run(&p, t_end, tol);
    let sens = Sensitivities::of(&tr, tol, &NEVER).unwrap();
    assert_eq!(sens.events().len(), tr.events().len());
    let nominal = kinds(&tr);
    let mut checked = 0;
    for j in 0..N_PARAMS {
        let h = 1e-6 * p[j].abs().max(1.0);
        let (Some(fd), Some(fd4)) = (
            central(&p, j, h, t_end, tol, &nominal),
            central(&p, j, h / 4.0, t_end, tol, &nominal),
        ) else {
            continue;
        };
        let mut stable = true;
        for (k, s) in sens.events().iter().enumerate() {
            for r in 0..3 {
                let an = row(s, r)[j];
                if k > 0 && expect_nan.contains(&j) {
                    assert!(
                        an.is_nan(),
                        "p = {p:?}: event {k} row {r} column {j} = {an}"
                    );
                    continue;
                }
                assert!(
                    an.is_finite(),
                    "p = {p:?}: event {k} row {r} column {j} = {an}"
                );
                let scale = 1.0 + an.abs();
                if (fd[k][r] - fd4[k][r]).abs() > 1e-7 * scale {
                    stable = false;
                    continue;
                }
                assert!(
                    (fd4[k][r] - an).abs() <= 2e-6 * scale,
                    "p = {p:?}, {:?} event {k} ({:?}) row {r} column {j}: exact {an}, \
                     finite difference {}",
                    t_end,
                    tr.events()[k].kind,
                    fd4[k][r]
                );
            }
        }
        if stable {
            checked += 1;
        }
    }
    checked
}

#[test]
fn torsional_slide_and_oscillation() {
    let (b, alpha) = (0.05 / 0.0206, 0.1 / 0.0206);
    assert_eq!(
        check([0.5, 1.5, b, alpha, 1.0, 0.0], Some(1.6), None, &[]),
        6
    );
}

#[test]
fn disturbed_slide_and_oscillation() {
    assert_eq!(
        check([2.0, -0.5, 2.0, 5.0, 1.0, 0.5], Some(3.0), None, &[]),
        6
    );
    assert_eq!(
        check([-1.2, 2.5, 1.5, 4.0, 0.7, -0.6], Some(2.5), None, &[]),
        6
    );
}

#[test]
fn t_basin_axis_crossing_and_sliding_start() {
    let tr = run(&[0.05, -0.5, 2.0, 5.0, 1.0, 0.0], Some(1.0), None);
    assert_eq!(tr.events()[1].kind, EventKind::Switch);
    assert_eq!(
        check([0.05, -0.5, 2.0, 5.0, 1.0, 0.0], Some(1.0), None, &[]),
        6
    );
    let tr = run(&[-0.2, 3.0, 2.0, 5.0, 1.0, 0.2], Some(2.0), None);
    assert_eq!(tr.events()[1].kind, EventKind::Axis);
    assert_eq!(
        check([-0.2, 3.0, 2.0, 5.0, 1.0, 0.2], Some(2.0), None, &[]),
        6
    );
    // A start on a sliding line: the line attracts from both sides, so x2(0) has derivative 0
    // (moving x2(0) or beta adds a short approach and a slide_start event: those two columns
    // are compared at the slide's end below).
    let p = [1.5, -1.0, 2.0, 5.0, 1.0, 0.3];
    assert_eq!(check(p, Some(2.5), None, &[]), 4);
    let s = Sensitivities::of(&run(&p, Some(2.5), None), None, &NEVER).unwrap();
    assert_eq!(s.events()[1].t[X20], 0.0);
    let slide_end = |q: &[f64; N_PARAMS]| {
        let tr = run(q, Some(2.5), None);
        let e = *tr
            .events()
            .iter()
            .find(|e| e.kind == EventKind::SlideEnd)
            .unwrap();
        e.t
    };
    for j in [X20, BETA] {
        let h = 1e-7;
        let (mut hi, mut lo) = (p, p);
        hi[j] += h;
        lo[j] -= h;
        let fd = (slide_end(&hi) - slide_end(&lo)) / (2.0 * h);
        assert!((fd - s.events()[1].t[j]).abs() < 1e-5, "column {j}: {fd}");
    }
}

#[test]
fn settling_instant() {
    // With d != 0 every column exists.
    let p = [2.0, 0.5, 2.0, 5.0, 1.0, 0.3];
    let tr = run(&p, None, Some(1e-3));
    assert_eq!(tr.status(), EventKind::Settled);
    assert_eq!(check(p, None, Some(1e-3), &[]), 6);
    // With d = 0 the threshold (alpha - |d|) tol has no derivative in d.
    let p = [2.0, 0.5, 2.0, 5.0, 1.0, 0.0];
    let tr = run(&p, None, Some(1e-3));
    let s = Sensitivities::of(&tr, Some(1e-3), &NEVER).unwrap();
    let last = s.events().last().unwrap();
    assert!(last.t[D].is_nan() && last.flags & SETTLE_D_ZERO != 0);
    assert!(last.t[ALPHA].is_finite() && last.t[X10].is_finite());
    // Settling on a slide, from a start on the sliding line (moving x2(0) or beta adds a
    // slide_start event, so only four columns have comparable finite differences).
    let p = [3.0, -0.1, 2.0, 5.0, 0.1, 0.2];
    let tr = run(&p, None, Some(0.5));
    assert_eq!(tr.events().len(), 2);
    assert_eq!(check(p, None, Some(0.5), &[]), 4);
    let p = [3.0, 0.5, 2.0, 5.0, 0.1, 0.2];
    assert_eq!(kinds(&run(&p, None, Some(0.5)))[1], EventKind::SlideStart);
    assert_eq!(check(p, None, Some(0.5), &[]), 6);
    // Settled at the start with room: nothing moves; exactly on the threshold: NaN.
    let p = [1e-4, 0.0, 2.0, 5.0, 1.0, 0.3];
    let s = Sensitivities::of(&run(&p, None, Some(1e-3)), Some(1e-3), &NEVER).unwrap();
    assert_eq!(s.events()[1].t, Grad::zeros());
    assert_eq!(s.events()[1].x[0][X10], 1.0);
    let s = Sensitivities::of(&run(&p, None, Some(1e-3)), None, &NEVER).unwrap();
    assert!(s.events()[1].flags & COINCIDENT != 0 && s.events()[1].t[X10].is_nan());
}

#[test]
fn starts_on_switching_boundaries_have_nan_columns() {
    // On Sigma00 the x1(0) column does not exist after the start; the others do.
    let p = [0.0, 0.5, 2.0, 5.0, 1.0, 0.1];
    check(p, Some(1.0), None, &[X10]);
    let s = Sensitivities::of(&run(&p, Some(1.0), None), None, &NEVER).unwrap();
    assert_eq!(s.events()[0].x[0][X10], 1.0);
    assert!(
        s.events()[1..]
            .iter()
            .all(|e| e.flags & START_ON_SWITCHING != 0)
    );
    // At a corner too.
    check([0.0, 1.0, 2.0, 5.0, 1.0, 0.0], Some(1.0), None, &[X10]);
    // At the origin: no derivative in the initial state; the parameters do not move it.
    let tr = run(&[0.0, 0.0, 2.0, 5.0, 1.0, 0.4], Some(1.0), None);
    let s = Sensitivities::of(&tr, None, &NEVER).unwrap();
    let end = s.events()[1];
    assert!(end.x[0][X10].is_nan() && end.x[1][X20].is_nan());
    assert_eq!(end.x[0][B], 0.0);
    assert_eq!(end.flags, START_AT_REST);
}

#[test]
fn dense_state_derivatives_match_finite_differences() {
    let p = [2.0, -0.5, 2.0, 5.0, 1.0, 0.5];
    let tr = run(&p, Some(3.0), None);
    let s = Sensitivities::of(&tr, None, &NEVER).unwrap();
    for &t in &[0.0, 0.1, 0.7, 1.3, 2.2, 2.9, 3.0] {
        let (dx, flags) = s.state_at(&tr, t).unwrap();
        assert_eq!(flags, 0);
        for j in 0..N_PARAMS {
            let h = 1e-6 * p[j].abs().max(1.0);
            let (mut hi, mut lo) = (p, p);
            hi[j] += h;
            lo[j] -= h;
            let a = run(&hi, Some(3.0), None).state_at(t).unwrap();
            let b = run(&lo, Some(3.0), None).state_at(t).unwrap();
            for r in 0..2 {
                let fd = (a[r] - b[r]) / (2.0 * h);
                assert!(
                    (fd - dx[r][j]).abs() <= 1e-6 * (1.0 + fd.abs()),
                    "t = {t} row {r} column {j}: {} vs {fd}",
                    dx[r][j]
                );
            }
        }
    }
    assert!(s.state_at(&tr, 3.5).is_err());
}

/// A small deterministic generator (no dependency on the engine's own randomness).
struct Lcg(u64);
impl Lcg {
    fn next(&mut self) -> f64 {
        self.0 = self
            .0
            .wrapping_mul(6_364_136_223_846_793_005)
            .wrapping_add(1_442_695_040_888_963_407);
        (self.0 >> 11) as f64 / (1u64 << 53) as f64
    }
    fn range(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.next()
    }
}

#[test]
fn random_cases_match_finite_differences() {
    let mut g = Lcg(17);
    let (mut cases, mut columns) = (0, 0);
    for _ in 0..60 {
        let b = g.range(0.5, 3.0);
        let beta = g.range(0.3, 1.5);
        let d = g.range(-1.0, 1.0);
        let alpha = (b * beta + d.abs()) * g.range(1.2, 3.0);
        let p = [g.range(-3.0, 3.0), g.range(-3.0, 3.0), b, alpha, beta, d];
        let settle = g.next() < 0.3;
        let (t_end, tol) = if settle {
            (None, Some(g.range(1e-3, 1e-1)))
        } else {
            (Some(g.range(0.5, 4.0)), None)
        };
        columns += check(p, t_end, tol, &[]);
        cases += 1;
    }
    // Only cases within about 1e-6 of a boundary are skipped.
    assert!(
        columns >= cases * N_PARAMS * 9 / 10,
        "{columns} of {}",
        cases * N_PARAMS
    );
}

/// The batch gradients of sample `i` recomputed from its single run's event sensitivities.
fn single_run_gradients(axis: Axis, e0: Vector2<f64>, opts: Options) -> [[f64; 7]; 4] {
    let tr = Trajectory::simulate(axis, e0, opts).unwrap();
    let s = Sensitivities::of(&tr, opts.settle_tol(), &NEVER).unwrap();
    let o = tr.outcome();
    let ev = tr.events();
    let mut out = [[f64::NAN; 7]; 4];
    let put = |g: Grad| {
        let mut r = [0.0; 7];
        r[..6].copy_from_slice(g.as_slice());
        r[6] = -g[X10];
        r
    };
    if let Some(k) = ev
        .iter()
        .position(|e| matches!(e.kind, EventKind::SlideStart))
        .filter(|_| !o.time_to_cruise.is_nan())
    {
        out[0] = put(s.events()[k].t);
        if !o.cruise_duration.is_nan() {
            let (x, j) = (ev[k].x, s.events()[k]);
            let mut g = j.x[0] * (x[0].signum() / axis.beta());
            g[BETA] -= x[0].abs() / (axis.beta() * axis.beta());
            out[1] = put(g);
        }
    }
    if let Some(k) = ev
        .iter()
        .position(|e| e.x[0] == 0.0 && e.x[1].abs() <= axis.beta())
    {
        out[2] = put(s.events()[k].t);
    }
    if o.status == smc_core::RunStatus::Settled {
        out[3] = put(s.events().last().unwrap().t);
    }
    out
}

/// The outputs and the gradient rows (`GRADIENT_ROW` per sample) of a whole batch, never
/// cancelled, raising on an invalid row.
fn batch_with_gradients(
    inputs: &smc_core::batch::BatchInputs<'_>,
    opts: &smc_core::batch::RunOptions,
) -> (smc_core::batch::BatchOutputs, Vec<f64>) {
    use smc_core::batch::{BatchOutputs, OnInvalid};
    use smc_core::sensitivity::{GRADIENT_ROW, run_into};
    let n = inputs.rows().unwrap().expect("per-sample columns");
    let mut out = BatchOutputs::new(n);
    let mut grads = vec![0.0; n * GRADIENT_ROW];
    run_into(
        inputs,
        0,
        out.slices(),
        &mut grads,
        opts,
        OnInvalid::Raise,
        &smc_core::cancel::NEVER,
    )
    .unwrap();
    (out, grads)
}

#[test]
fn batch_gradients_are_the_single_run_ones() {
    use smc_core::batch::{BatchInputs, Column, OnInvalid, RunOptions, run_batch};
    use smc_core::sensitivity::{GRADIENT_ROW, GRADIENT_STRIDE};
    let mut g = Lcg(5);
    let n = 300;
    let x1: Vec<f64> = (0..n).map(|_| g.range(-3.0, 3.0)).collect();
    let x2: Vec<f64> = (0..n).map(|_| g.range(-3.0, 3.0)).collect();
    let bs: Vec<f64> = (0..n).map(|_| g.range(1.0, 2.0)).collect();
    for (shared, t_end, tol) in [
        (true, Some(10.0), Some(1e-2)),
        (true, Some(3.0), None),
        (false, None, Some(1e-2)),
    ] {
        let b = if shared {
            Column::Scalar(1.5)
        } else {
            Column::Values(&bs)
        };
        let inputs = BatchInputs {
            x1: Column::Values(&x1),
            x2: Column::Values(&x2),
            b,
            alpha: Column::Scalar(6.0),
            beta: Column::Scalar(1.0),
            d: Column::Scalar(0.4),
            target: Column::Scalar(0.25),
        };
        let opts = RunOptions::new(t_end, tol, false, 100_000).unwrap();
        let plain = run_batch(&inputs, &opts, OnInvalid::Raise).unwrap();
        let (out, grads) = batch_with_gradients(&inputs, &opts);
        assert_eq!(out.status, plain.status);
        assert_eq!(out.n_switches, plain.n_switches);
        for (a, b) in [
            (&out.time_to_cruise, &plain.time_to_cruise),
            (&out.arrival_time, &plain.arrival_time),
            (&out.settle_time, &plain.settle_time),
            (&out.cruise_duration, &plain.cruise_duration),
        ] {
            assert!(
                a.iter()
                    .zip(b)
                    .all(|(u, v)| u == v || u.is_nan() && v.is_nan())
            );
        }
        let single_opts = Options::new(t_end, tol, 100_000).unwrap();
        let mut settled = 0;
        for i in 0..n {
            let axis = Axis::new(inputs.b.get(i), 6.0, 1.0, 0.4).unwrap();
            let e0 = Vector2::new(x1[i] - 0.25, x2[i]);
            let want = single_run_gradients(axis, e0, single_opts);
            let got = &grads[i * GRADIENT_ROW..i * GRADIENT_ROW + GRADIENT_STRIDE];
            let flags = &grads[i * GRADIENT_ROW + GRADIENT_STRIDE..(i + 1) * GRADIENT_ROW];
            for (r, &f) in flags.iter().enumerate() {
                // A flag says why entries are NaN: present exactly when a NaN entry is.
                let row_nan = got[r * 7..r * 7 + 7].iter().any(|v| v.is_nan());
                let value_nan = want[r].iter().all(|v| v.is_nan());
                assert!(
                    f.fract() == 0.0 && (0.0..128.0).contains(&f),
                    "sample {i} outcome {r}: flags {f}"
                );
                if !value_nan {
                    assert_eq!(row_nan, f != 0.0, "sample {i} outcome {r}: flags {f}");
                }
            }
            for (r, row) in want.iter().enumerate() {
                for (c, &w) in row.iter().enumerate() {
                    let v = got[r * 7 + c];
                    assert!(
                        (v.is_nan() && w.is_nan()) || (v - w).abs() <= 1e-9 * (1.0 + w.abs()),
                        "sample {i} outcome {r} column {c}: batch {v}, single run {w}"
                    );
                }
            }
            settled += usize::from(!want[3][0].is_nan());
        }
        if tol.is_some() {
            assert!(settled > n / 2, "{settled}");
        }
    }
}

#[test]
fn a_cancelled_propagation_stops_and_max_events_repeats_the_last_event() {
    let p = [0.5, 1.5, 2.0, 5.0, 1.0, 0.0];
    let tr = run(&p, Some(1e9), None);
    assert_eq!(tr.status(), EventKind::MaxEvents);
    let cancel = smc_core::cancel::Cancel::new();
    cancel.cancel();
    assert!(Sensitivities::of(&tr, None, &cancel).is_none());
    let s = Sensitivities::of(&tr, None, &NEVER).unwrap();
    let n = s.events().len();
    assert_eq!(n, tr.events().len());
    assert_eq!(s.events()[n - 1], s.events()[n - 2]);
    assert!(s.events()[n - 1].t.iter().all(|v| v.is_finite()));
}

/// Batch outcome flags at the starts where outcome derivatives do not exist.
#[test]
fn batch_flags_say_why_a_gradient_is_nan() {
    use smc_core::batch::{BatchInputs, Column, RunOptions};
    use smc_core::sensitivity::{
        GRADIENT_ROW, GRADIENT_STRIDE, SETTLE_D_ZERO, START_AT_REST, START_ON_SLIDING_LINE,
        START_ON_SWITCHING,
    };
    // (x1, x2) error starts, beta = 1: on the sliding line x2 = -beta; in Sigma00; the
    // origin; a generic start.
    let x1 = [2.0, 0.0, 0.0, 1.5];
    let x2 = [-1.0, 0.5, 0.0, 0.3];
    for d in [0.4, 0.0] {
        let inputs = BatchInputs {
            x1: Column::Values(&x1),
            x2: Column::Values(&x2),
            b: Column::Scalar(1.5),
            alpha: Column::Scalar(6.0),
            beta: Column::Scalar(1.0),
            d: Column::Scalar(d),
            target: Column::Scalar(0.0),
        };
        let opts = RunOptions::new(Some(20.0), Some(1e-2), false, 100_000).unwrap();
        let (out, grads) = batch_with_gradients(&inputs, &opts);
        let flags = |i: usize, r: usize| grads[i * GRADIENT_ROW + GRADIENT_STRIDE + r] as u8;
        let grad = |i: usize, r: usize, c: usize| grads[i * GRADIENT_ROW + r * 7 + c];
        // On the sliding line: time to cruise 0, kinked in x2(0) and beta.
        assert_eq!(out.time_to_cruise[0], 0.0);
        assert_eq!(flags(0, 0), START_ON_SLIDING_LINE);
        assert_eq!(flags(0, 1), START_ON_SLIDING_LINE);
        assert!(grad(0, 0, 1).is_nan() && grad(0, 0, 4).is_nan() && grad(0, 0, 2) == 0.0);
        // In Sigma00: arrival at 0, no derivative in x1(0); then every later event too.
        assert_eq!(out.arrival_time[1], 0.0);
        assert_eq!(flags(1, 2), START_ON_SWITCHING);
        assert!(grad(1, 2, 0).is_nan() && grad(1, 2, 6).is_nan() && grad(1, 2, 2) == 0.0);
        // At the origin.
        assert_eq!(flags(2, 2), START_AT_REST);
        // A generic start: every outcome differentiable, except the settling instant's d
        // column when d = 0.
        let settle_d_zero = if d == 0.0 { SETTLE_D_ZERO } else { 0 };
        assert_eq!([flags(3, 0), flags(3, 2)], [0, 0]);
        assert!(out.settle_time[3].is_finite());
        assert_eq!(flags(3, 3), settle_d_zero);
        assert_eq!(grad(3, 3, 5).is_nan(), d == 0.0);
    }
}

//! The basin probabilities of a random start (`smc_core::basin_probability`): additive over
//! boxes, equal to integrals of the basin sections of `smc_core::basin`, symmetric under the
//! mirror `x -> -x`, `d -> -d`, within their error bound, and the batch's invalid rows and
//! cancellation.

use proptest::prelude::*;
use smc_core::basin::{level_minus, level_plus, row_lengths};
use smc_core::basin_probability::{
    Law, ParamRows, Probabilities, probabilities, probabilities_into,
};
use smc_core::batch::{Column, OnInvalid};
use smc_core::cancel::{Cancel, NEVER};
use smc_core::quadrature;
use smc_core::{Axis, Basin};

fn probs(axis: &Axis, x1: Law, x2: Law) -> Probabilities {
    probabilities(axis, axis.basin_thresholds(), x1, x2)
}

fn uniform(low: f64, high: f64) -> Law {
    Law::Uniform { low, high }
}

/// Valid axes: `alpha` between 1.02 and 4 times `b beta + |d|`.
fn axes() -> impl Strategy<Value = Axis> {
    (0.2f64..4.0, 0.1f64..2.5, -1.0f64..1.0, 1.02f64..4.0).prop_map(|(b, beta, d, k)| {
        Axis::new(b, k * (b * beta + d.abs()), beta, d).expect("valid by construction")
    })
}

fn boxes() -> impl Strategy<Value = (f64, f64, f64, f64)> {
    (-5.0f64..3.0, 0.05f64..6.0, -5.0f64..3.0, 0.05f64..6.0)
        .prop_map(|(lo, w, ylo, h)| (lo, lo + w, ylo, ylo + h))
}

/// The core's 32-node Gauss–Legendre rule on `pieces` equal parts of `[a, b]`.
fn fine(a: f64, b: f64, pieces: usize, f: impl Fn(f64) -> f64) -> f64 {
    let h = (b - a) / pieces as f64 / 2.0;
    (0..pieces)
        .map(|k| quadrature::integrate(a + (2 * k + 1) as f64 * h, h, &f))
        .sum()
}

/// `Phi_c(z)`.
fn sf(z: f64) -> f64 {
    0.5 * libm::erfc(z / std::f64::consts::SQRT_2)
}

/// The start of `Gamma_r` at velocity `y` (error coordinates), from `smc_core::basin`.
fn start(axis: &Axis, y: f64) -> f64 {
    if y <= -axis.beta() {
        level_minus(axis, 0.0, y)
    } else {
        level_plus(axis, axis.basin_thresholds().0, y)
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(200))]

    #[test]
    fn a_uniform_box_is_the_weighted_sum_of_its_halves(
        axis in axes(), (lo, hi, ylo, yhi) in boxes(), u in 0.01f64..0.99, v in 0.01f64..0.99,
    ) {
        let whole = probs(&axis, uniform(lo, hi), uniform(ylo, yhi)).basins;
        let (xm, ym) = (lo + u * (hi - lo), ylo + v * (yhi - ylo));
        let left = probs(&axis, uniform(lo, xm), uniform(ylo, yhi)).basins;
        let right = probs(&axis, uniform(xm, hi), uniform(ylo, yhi)).basins;
        let low = probs(&axis, uniform(lo, hi), uniform(ylo, ym)).basins;
        let high = probs(&axis, uniform(lo, hi), uniform(ym, yhi)).basins;
        for k in 0..3 {
            prop_assert!((whole[k] - (u * left[k] + (1.0 - u) * right[k])).abs() < 1e-13);
            prop_assert!((whole[k] - (v * low[k] + (1.0 - v) * high[k])).abs() < 1e-13);
        }
        prop_assert!((whole.iter().sum::<f64>() - 1.0).abs() < 1e-14);
    }

    #[test]
    fn the_mirror_swaps_gamma_r_and_gamma_l(
        axis in axes(), (lo, hi, ylo, yhi) in boxes(), kind in 0usize..4,
    ) {
        let mirror = Axis::new(axis.b(), axis.alpha(), axis.beta(), -axis.d()).unwrap();
        let (m1, s1, m2, s2) = (0.5 * (lo + hi), 0.25 * (hi - lo), 0.5 * (ylo + yhi), 0.25 * (yhi - ylo));
        let (x1, x1m) = if kind % 2 == 0 {
            (uniform(lo, hi), uniform(-hi, -lo))
        } else {
            (Law::Normal { mean: m1, std: s1 }, Law::Normal { mean: -m1, std: s1 })
        };
        let (x2, x2m) = if kind < 2 {
            (uniform(ylo, yhi), uniform(-yhi, -ylo))
        } else {
            (Law::Normal { mean: m2, std: s2 }, Law::Normal { mean: -m2, std: s2 })
        };
        let p = probs(&axis, x1, x2).basins;
        let q = probs(&mirror, x1m, x2m).basins;
        prop_assert!((p[0] - q[1]).abs() < 1e-14 && (p[1] - q[0]).abs() < 1e-14, "{p:?} {q:?}");
    }

    #[test]
    fn every_bound_is_below_1e_13(
        axis in axes(), (lo, hi, ylo, yhi) in boxes(), kind in 0usize..4,
    ) {
        let (m1, s1, m2, s2) = (0.5 * (lo + hi), 0.25 * (hi - lo), 0.5 * (ylo + yhi), 0.25 * (yhi - ylo));
        let x1 = if kind % 2 == 0 { uniform(lo, hi) } else { Law::Normal { mean: m1, std: s1 } };
        let x2 = if kind < 2 { uniform(ylo, yhi) } else { Law::Normal { mean: m2, std: s2 } };
        let p = probs(&axis, x1, x2);
        prop_assert!(p.bound < 1e-13, "{p:?}");
        prop_assert!(p.basins.iter().all(|v| (0.0..=1.0).contains(v)));
        if kind == 0 {
            prop_assert_eq!(p.bound, 0.0); // closed forms
        }
    }
}

#[test]
fn uniform_boxes_integrate_the_row_lengths() {
    // The closed forms against a fine Gauss rule over the sections of smc_core::basin (whose
    // kinks, where a section meets a box edge, limit that rule to about 1e-9).
    let cases = [
        (
            Axis::new(0.05 / 0.0206, 0.1 / 0.0206, 1.0, 0.0).unwrap(),
            (-3.0, 3.0, -3.0, 3.0),
        ),
        (
            Axis::new(2.0, 5.0, 1.0, 1.2).unwrap(),
            (-2.5, 3.5, -2.5, 1.5),
        ),
        (
            Axis::new(1.0, 2.0, 0.8, -0.7).unwrap(),
            (-2.5, 1.5, -0.5, 2.5),
        ),
        (
            Axis::new(3.0, 3.2, 1.0, 0.1).unwrap(),
            (0.01, 0.2, -2.0, 0.3),
        ),
    ];
    for (axis, (lo, hi, ylo, yhi)) in cases {
        let thr = axis.basin_thresholds();
        let area = (hi - lo) * (yhi - ylo);
        let p = probs(&axis, uniform(lo, hi), uniform(ylo, yhi)).basins;
        let r = fine(ylo, yhi, 4000, |y| row_lengths(&axis, thr, y, lo, hi).0) / area;
        let l = fine(ylo, yhi, 4000, |y| row_lengths(&axis, thr, y, lo, hi).1) / area;
        assert!(
            (p[0] - r).abs() < 1e-8 && (p[1] - l).abs() < 1e-8,
            "{axis:?}: {p:?} {r} {l}"
        );
    }
}

#[test]
fn a_normal_position_integrates_its_survival_function() {
    // Normal x1 over a uniform velocity: the integrand Phi_c((r(y) - m)/s) is smooth except at
    // y = -beta, so a fine rule on both sides of it is exact to rounding.
    let axis = Axis::new(2.0, 5.0, 1.0, 0.4).unwrap();
    for &(m, s, ylo, yhi) in &[
        (0.3, 0.5, -2.0, 2.0),
        (1.0, 0.02, -1.5, 0.5),
        (-0.2, 3.0, -3.0, -1.2),
    ] {
        let f = |y: f64| sf((start(&axis, y) - m) / s) / (yhi - ylo);
        let split = (-axis.beta()).clamp(ylo, yhi);
        let want = fine(ylo, split, 800, f) + fine(split, yhi, 800, f);
        let got = probs(&axis, Law::Normal { mean: m, std: s }, uniform(ylo, yhi));
        assert!(
            (got.basins[0] - want).abs() < 1e-13,
            "{m} {s}: {got:?} vs {want}"
        );
    }
}

#[test]
fn points_and_tangent_edges() {
    let axis = Axis::new(2.0, 5.0, 1.0, 0.0).unwrap();
    let thr = axis.basin_thresholds();
    // Two points: the analytic label.
    for &(x, v) in &[(3.0, 0.0), (-3.0, 0.0), (0.0, 0.5), (1e-3, 0.0)] {
        let p = probs(&axis, Law::Point(x), Law::Point(v)).basins;
        let label = Basin::analytic(&axis, nalgebra::Vector2::new(x, v));
        assert_eq!(p[label as usize], 1.0);
    }
    // A point velocity: the section's length over the range.
    for &v in &[-2.5, -1.0, -0.3, 0.0, 0.7, 1.0, 2.2] {
        let p = probs(&axis, uniform(-3.0, 2.0), Law::Point(v)).basins;
        let (r, l) = row_lengths(&axis, thr, v, -3.0, 2.0);
        assert!(
            (p[0] - r / 5.0).abs() < 1e-15 && (p[1] - l / 5.0).abs() < 1e-15,
            "{v}"
        );
    }
    // A box edge tangent to the top of gamma2+ (at x2 = 0): continuous in the edge.
    let top = level_plus(&axis, thr.0, 0.0);
    let at = |hi: f64| probs(&axis, uniform(-0.5, hi), uniform(-1.0, 1.0)).basins;
    let p0 = at(top);
    for &dh in &[1e-14, 1e-10, 1e-6] {
        for hi in [top - dh, top + dh] {
            let p = at(hi);
            // The fractions move by at most the relative change of the box, and smoothly.
            assert!(
                (p[0] - p0[0]).abs() <= 2.0 * dh / (top + 0.5),
                "{dh}: {p:?} {p0:?}"
            );
        }
    }
}

#[test]
fn laws_are_validated_by_name() {
    assert!(Law::new("x1", "uniform", 0.0, 1.0).is_ok());
    for (kind, p, q, words) in [
        ("uniform", 1.0, 1.0, "low < high"),
        ("uniform", f64::NAN, 1.0, "finite"),
        ("uniform", -f64::MAX, f64::MAX, "finite width"),
        ("normal", 0.0, 0.0, "std > 0"),
        ("normal", 0.0, 1e308, "must be finite"),
        ("point", f64::INFINITY, 0.0, "finite"),
        ("beta", 0.0, 1.0, "'point', 'uniform' or 'normal'"),
    ] {
        let err = Law::new("x2", kind, p, q).unwrap_err();
        assert_eq!(err.name(), "x2");
        assert!(err.rule().contains(words), "{err}");
    }
}

#[test]
fn the_batch_flags_or_raises_invalid_rows_and_stops_when_cancelled() {
    let b = [2.0, 2.0, 2.0, 0.0];
    let alpha = [5.0, 1.0, 5.0, 5.0];
    let rows = ParamRows {
        b: Column::Values(&b),
        alpha: Column::Values(&alpha),
        beta: Column::Scalar(1.0),
        d: Column::Scalar(0.0),
        target: Column::Values(&[0.0, 0.0, 0.5, 0.0]),
    };
    let (x1, x2) = (uniform(-3.0, 3.0), uniform(-2.0, 2.0));
    let mut out = vec![0.0; 12];
    let mut valid = vec![true; 4];
    let ran =
        probabilities_into(&rows, x1, x2, &mut out, &mut valid, OnInvalid::Flag, &NEVER).unwrap();
    assert!(ran.is_complete());
    assert_eq!(valid, [true, false, true, false]);
    assert!(out[3..6].iter().chain(&out[9..]).all(|v| v.is_nan()));
    // Row 2 is row 0 with the target moved: the box in error coordinates is shifted.
    let axis = Axis::new(2.0, 5.0, 1.0, 0.0).unwrap();
    let shifted = probs(&axis, uniform(-3.5, 2.5), x2).basins;
    assert_eq!(out[6..9], shifted);
    let err = probabilities_into(
        &rows,
        x1,
        x2,
        &mut out,
        &mut valid,
        OnInvalid::Raise,
        &NEVER,
    )
    .unwrap_err();
    assert_eq!(err.name(), "params");
    assert!(err.rule().contains("row 1 is invalid"), "{err}");
    let err = probabilities_into(
        &rows,
        x1,
        x2,
        &mut out,
        &mut valid[..3],
        OnInvalid::Flag,
        &NEVER,
    )
    .unwrap_err();
    assert_eq!(err.name(), "out");
    let cancel = Cancel::new();
    cancel.cancel();
    let ran = probabilities_into(
        &rows,
        x1,
        x2,
        &mut out,
        &mut valid,
        OnInvalid::Flag,
        &cancel,
    )
    .unwrap();
    assert_eq!(ran.count(), 0);
    assert!(valid.iter().all(|v| !v) && out.iter().all(|v| v.is_nan()));
}

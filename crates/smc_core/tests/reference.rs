//! SPEC §7: the public high-precision reference, matched to 1e-11 (relative to max(1, |value|)),
//! with identical kinds and modes. An extra check on the copy kept in the repository,
//! `tests/data/axis_events.json` (40-digit event lists stored as 20-digit decimal strings).

use nalgebra::Vector2;
use serde_json::Value;
use smc_core::{Axis, Options, Trajectory};
use std::path::{Path, PathBuf};

/// The data folder of the repository's tests (shared with the Python tests).
fn data_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../tests/data")
}

/// The reference events; a missing or unreadable file fails the test (it is part of the
/// repository), it never skips it.
fn load(path: &Path) -> Value {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| {
        panic!(
            "the reference file {} is part of the repository: {e}",
            path.display()
        )
    });
    serde_json::from_str(&text).expect("reference file is JSON")
}

fn reference() -> Value {
    load(&data_dir().join("axis_events.json"))
}

#[test]
#[should_panic(expected = "is part of the repository")]
fn a_missing_reference_file_fails_the_tests() {
    load(&data_dir().join("no_such_reference.json"));
}

fn num(v: &Value) -> f64 {
    match v {
        Value::String(s) => s.parse().expect("decimal string"),
        other => other.as_f64().expect("number"),
    }
}

fn axis_of(p: &Value) -> Axis {
    Axis::new(
        num(&p["b"]),
        num(&p["alpha"]),
        num(&p["beta"]),
        num(&p["d"]),
    )
    .unwrap()
}

fn close(a: f64, b: f64) -> bool {
    (a - b).abs() <= 1e-11 * b.abs().max(1.0)
}

#[test]
fn event_cases_match_to_1e_11() {
    let r = reference();
    let cases = r["cases"].as_array().unwrap();
    assert!(!cases.is_empty());
    for (i, case) in cases.iter().enumerate() {
        let axis = axis_of(&case["params"]);
        let x0 = Vector2::new(num(&case["x0"][0]), num(&case["x0"][1]));
        let opts = Options::new(Some(num(&case["t_end"])), None, 1_000_000).unwrap();
        let tr = Trajectory::simulate(axis, x0, opts).unwrap();
        let want = case["events"].as_array().unwrap();
        assert_eq!(tr.events().len(), want.len(), "case {i}: event count");
        for (k, (got, w)) in tr.events().iter().zip(want).enumerate() {
            let (t, x1, x2) = (num(&w[0]), num(&w[1]), num(&w[2]));
            assert_eq!(
                got.kind.name(),
                w[3].as_str().unwrap(),
                "case {i} event {k}"
            );
            assert_eq!(
                got.mode.name(),
                w[4].as_str().unwrap(),
                "case {i} event {k}"
            );
            assert!(
                close(got.t, t) && close(got.x[0], x1) && close(got.x[1], x2),
                "case {i} event {k}: got ({}, {}, {}), want ({t}, {x1}, {x2})",
                got.t,
                got.x[0],
                got.x[1]
            );
        }
    }
}

#[test]
fn settle_cases_match_to_1e_11() {
    let r = reference();
    let cases = r["settle_cases"].as_array().unwrap();
    assert!(!cases.is_empty());
    for (i, case) in cases.iter().enumerate() {
        let axis = axis_of(&case["params"]);
        let x0 = Vector2::new(num(&case["x0"][0]), num(&case["x0"][1]));
        let t_end = case.get("t_end").map(num);
        let opts = Options::new(t_end, Some(num(&case["settle_tol"])), 1_000_000).unwrap();
        let tr = Trajectory::simulate(axis, x0, opts).unwrap();
        let last = tr.events().last().unwrap();
        assert_eq!(last.kind.name(), "settled", "settle case {i}");
        let (t, x1, x2) = (num(&case["t"]), num(&case["x1"]), num(&case["x2"]));
        assert!(
            close(last.t, t) && close(last.x[0], x1) && close(last.x[1], x2),
            "settle case {i}: got ({}, {}, {}), want ({t}, {x1}, {x2})",
            last.t,
            last.x[0],
            last.x[1]
        );
    }
}

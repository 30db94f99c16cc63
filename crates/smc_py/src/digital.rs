//! Bindings of `smc_core::digital`: the sampled-data loop, its metrics, dense evaluation,
//! observer poles and the parallel batch. Converts and releases the GIL; decides nothing.

use nalgebra::Vector2;
use numpy::ndarray::Array2;
use numpy::{
    IntoPyArray, PyArray1, PyArray2, PyReadonlyArray1, PyReadonlyArray2, PyReadwriteArray1,
};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use smc_core::batch::{Column, OnInvalid};
use smc_core::digital::batch::{DigitalInputs, DigitalOptions, run_into};
use smc_core::digital::observer::{self, ObserverKind, Pole};
use smc_core::digital::sampled::{self, Config, DigitalRun, Parts, Table, sample_count};
use smc_core::digital::{Backlash, Measured, MetricOptions, Metrics};
use smc_core::{Axis, CoreError};

#[allow(clippy::needless_pass_by_value)] // used as `map_err(to_py)`
fn to_py(err: CoreError) -> PyErr {
    PyValueError::new_err(err.to_string())
}

type Params = (f64, f64, f64, f64);

/// The digital settings as Python passes them.
#[derive(FromPyObject)]
struct Settings {
    period: f64,
    observer: String,
    gain: (f64, f64),
    counts_per_rev: Option<u64>,
    noise_std: f64,
    seed: u64,
    delay: bool,
    u_max: Option<f64>,
    coulomb: f64,
    backlash: Option<f64>,
    load_fraction: f64,
    measure: String,
    max_samples: u64,
}

fn config(params: Params, s: &Settings) -> PyResult<Config> {
    let (b, alpha, beta, d) = params;
    let axis = Axis::new(b, alpha, beta, d).map_err(to_py)?;
    let measured = match s.measure.as_str() {
        "motor" => Measured::Motor,
        "load" => Measured::Load,
        other => {
            return Err(PyValueError::new_err(format!(
                "invalid input measure: must be 'motor' or 'load', got {other:?}"
            )));
        }
    };
    let backlash = s
        .backlash
        .map(|delta| Backlash::new(delta, s.load_fraction, measured))
        .transpose()
        .map_err(to_py)?;
    Ok(Config {
        backlash,
        axis,
        period: s.period,
        observer: ObserverKind::from_name(&s.observer).map_err(to_py)?,
        gain: [s.gain.0, s.gain.1],
        counts_per_rev: s.counts_per_rev,
        noise_std: s.noise_std,
        seed: s.seed,
        delay: s.delay,
        u_max: s.u_max,
        coulomb: s.coulomb,
        max_samples: s.max_samples,
    })
}

/// Arrays of one sampled run: `t (n,)`, `x (n, 2)`, `y (n,)`, `estimate (n, 2)`, `u (n,)`,
/// `relay (n,)`, `reference (n + 1, 3)`, `envelope (n, 4)`, `x_end (2,)`, and with backlash
/// the other body's states `(n, 2)` and its state at `t_end`.
type RunArrays<'py> = (
    Bound<'py, PyArray1<f64>>,
    Bound<'py, PyArray2<f64>>,
    Bound<'py, PyArray1<f64>>,
    Bound<'py, PyArray2<f64>>,
    Bound<'py, PyArray1<f64>>,
    Bound<'py, PyArray1<i8>>,
    Bound<'py, PyArray2<f64>>,
    Bound<'py, PyArray2<f64>>,
    (f64, f64),
    Option<(Bound<'py, PyArray2<f64>>, (f64, f64))>,
);

fn rows<const N: usize>(v: impl Iterator<Item = [f64; N]>, n: usize) -> Array2<f64> {
    Array2::from_shape_vec((n, N), v.flatten().collect()).expect("n x N buffer")
}

fn vec2(v: &[Vector2<f64>]) -> Array2<f64> {
    rows(v.iter().map(|x| [x[0], x[1]]), v.len())
}

/// Number of sampling instants `k h < t_end`.
#[pyfunction]
fn digital_sample_count(t_end: f64, period: f64, max_samples: u64) -> PyResult<usize> {
    sample_count(t_end, period, max_samples).map_err(to_py)
}

/// Runs the sampled loop from the absolute state `x0`; the reference is the constant
/// `target`, or the table `reference` (`[xd, xd', xd'']` at each sample and at `t_end`).
#[pyfunction]
#[pyo3(signature = (params, x0, t_end, settings, target, reference))]
#[allow(clippy::needless_pass_by_value)]
fn digital_simulate<'py>(
    py: Python<'py>,
    params: Params,
    x0: (f64, f64),
    t_end: f64,
    settings: Settings,
    target: f64,
    reference: Option<PyReadonlyArray2<'py, f64>>,
) -> PyResult<RunArrays<'py>> {
    let cfg = config(params, &settings)?;
    let x0 = Vector2::new(x0.0, x0.1);
    let run = match reference {
        None => py.detach(|| sampled::simulate(&cfg, x0, t_end, &target)),
        Some(r) => {
            let r = r.as_array();
            if r.ncols() != 3 {
                return Err(PyValueError::new_err(
                    "invalid input reference: must have shape (n + 1, 3)",
                ));
            }
            let table = Table::new(r.rows().into_iter().map(|v| [v[0], v[1], v[2]]).collect())
                .map_err(to_py)?;
            py.detach(|| sampled::simulate(&cfg, x0, t_end, &table))
        }
    }
    .map_err(to_py)?;
    // The vectors are moved into numpy (t, y, u, relay) or converted one at a time, each
    // source freed as soon as its array exists: the peak is the run plus one array.
    let DigitalRun {
        t,
        x,
        other,
        y,
        estimate,
        u,
        relay,
        reference,
        envelope,
        x_end,
        other_end,
        ..
    } = run;
    let n = t.len();
    let t = t.into_pyarray(py);
    let x = pairs(x).into_pyarray(py);
    let y = y.into_pyarray(py);
    let estimate = pairs(estimate).into_pyarray(py);
    let u = u.into_pyarray(py);
    let relay = relay.into_pyarray(py);
    let reference = rows(reference.into_iter(), n + 1).into_pyarray(py);
    let envelope = rows(envelope.into_iter(), n).into_pyarray(py);
    let other = other_end.map(|e| (pairs(other).into_pyarray(py), (e[0], e[1])));
    Ok((
        t,
        x,
        y,
        estimate,
        u,
        relay,
        reference,
        envelope,
        (x_end[0], x_end[1]),
        other,
    ))
}

/// `(n, 2)` array of the states, consuming them.
#[allow(clippy::needless_pass_by_value)] // consumed so that it is freed here
fn pairs(v: Vec<Vector2<f64>>) -> Array2<f64> {
    vec2(&v)
}

fn vectors(name: &str, a: &PyReadonlyArray2<'_, f64>) -> PyResult<Vec<Vector2<f64>>> {
    let a = a.as_array();
    if a.ncols() != 2 {
        return Err(PyValueError::new_err(format!(
            "invalid input {name}: must have shape (n, 2)"
        )));
    }
    Ok(a.rows()
        .into_iter()
        .map(|r| Vector2::new(r[0], r[1]))
        .collect())
}

/// Metrics of a run given by its arrays (as returned by `digital_simulate`).
#[pyfunction]
#[pyo3(signature = (params, settings, t_end, run, target, window, band))]
#[allow(clippy::needless_pass_by_value, clippy::type_complexity)]
fn digital_metrics(
    params: Params,
    settings: Settings,
    t_end: f64,
    run: (
        PyReadonlyArray1<'_, f64>,
        PyReadonlyArray2<'_, f64>,
        PyReadonlyArray1<'_, f64>,
        PyReadonlyArray1<'_, i8>,
        PyReadonlyArray2<'_, f64>,
        PyReadonlyArray2<'_, f64>,
        (f64, f64),
    ),
    target: Option<f64>,
    window: f64,
    band: f64,
) -> PyResult<Vec<(&'static str, f64)>> {
    let config = config(params, &settings)?;
    let opts = MetricOptions::new(window, band).map_err(to_py)?;
    let (t, x, u, relay, reference, envelope, x_end) = run;
    let reference = reference.as_array();
    let envelope = envelope.as_array();
    if reference.ncols() != 3 {
        return Err(PyValueError::new_err(
            "invalid input reference: must have shape (n + 1, 3)",
        ));
    }
    if envelope.ncols() != 4 {
        return Err(PyValueError::new_err(
            "invalid input envelope: must have shape (n, 4)",
        ));
    }
    let parts = Parts {
        t: t.as_array().to_vec(),
        x: vectors("x", &x)?,
        u: u.as_array().to_vec(),
        relay: relay.as_array().to_vec(),
        reference: reference
            .rows()
            .into_iter()
            .map(|r| [r[0], r[1], r[2]])
            .collect(),
        envelope: envelope
            .rows()
            .into_iter()
            .map(|r| [r[0], r[1], r[2], r[3]])
            .collect(),
        x_end: Vector2::new(x_end.0, x_end.1),
    };
    let run = DigitalRun::from_parts(&config, t_end, parts, target).map_err(to_py)?;
    let m = Metrics::compute(&run, &opts).to_array();
    Ok(Metrics::NAMES.into_iter().zip(m).collect())
}

/// Exact states `(m, 2)` at `times` of a run given by its samples `(t_k, x_k, u_k)` and its
/// settings (the core checks the samples and refuses runs with backlash).
#[pyfunction]
#[allow(clippy::needless_pass_by_value, clippy::too_many_arguments)]
fn digital_sample<'py>(
    py: Python<'py>,
    params: Params,
    settings: Settings,
    t: PyReadonlyArray1<'py, f64>,
    x: PyReadonlyArray2<'py, f64>,
    u: PyReadonlyArray1<'py, f64>,
    t_end: f64,
    times: PyReadonlyArray1<'py, f64>,
) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let cfg = config(params, &settings)?;
    let t = t.as_array().to_vec();
    let x = vectors("x", &x)?;
    let u = u.as_array().to_vec();
    let times: Vec<f64> = times.as_array().to_vec();
    let out = py
        .detach(|| sampled::dense_states(&cfg, (&t, &x, &u), t_end, &times))
        .map_err(to_py)?;
    Ok(vec2(&out).into_pyarray(py))
}

/// `(continuous poles, discrete poles or None)` of the observer, each `[(re, im), (re, im)]`.
#[pyfunction]
#[pyo3(signature = (b, gain, period=None))]
fn digital_observer_poles(
    b: f64,
    gain: (f64, f64),
    period: Option<f64>,
) -> (Vec<Pole>, Option<Vec<Pole>>) {
    let g = [gain.0, gain.1];
    (
        observer::poles(b, g).to_vec(),
        period.map(|h| observer::discrete_poles(b, g, h).to_vec()),
    )
}

/// Checks the observer gain (stability), raising `ValueError` with the poles named.
#[pyfunction]
#[pyo3(signature = (b, gain, period=None))]
fn digital_check_gain(b: f64, gain: (f64, f64), period: Option<f64>) -> PyResult<()> {
    observer::check_gain(b, [gain.0, gain.1], period).map_err(to_py)
}

/// Names of the metrics (the columns of a batch's output) and of the observers, by code.
#[pyfunction]
fn digital_names() -> (Vec<&'static str>, Vec<&'static str>) {
    (
        Metrics::NAMES.to_vec(),
        ObserverKind::ALL.iter().map(|k| k.name()).collect(),
    )
}

fn column<'a>(name: &str, a: &'a PyReadonlyArray1<'_, f64>) -> PyResult<Column<'a>> {
    let v = a
        .as_slice()
        .map_err(|_| PyValueError::new_err(format!("invalid input {name}: must be contiguous")))?;
    Ok(if v.len() == 1 {
        Column::Scalar(v[0])
    } else {
        Column::Values(v)
    })
}

/// Input column names of a digital batch, in order.
const INPUTS: [&str; 15] = [
    "x1",
    "x2",
    "b",
    "alpha",
    "beta",
    "d",
    "target",
    "period",
    "counts_per_rev",
    "coulomb",
    "backlash",
    "noise_std",
    "delay",
    "observer",
    "seed",
];

/// Runs samples `start .. start + len(status)` of the 15 input columns (each of length 1 or
/// the batch size, order of `digital_input_names()`) into `metrics` (`len(status) * 12`,
/// row-major) and `status`, in parallel with the GIL released.
#[pyfunction]
#[pyo3(signature = (inputs, start, metrics, status, t_end, settings, window, band, flag_invalid, threads))]
#[allow(clippy::too_many_arguments, clippy::needless_pass_by_value)]
fn digital_run_batch(
    py: Python<'_>,
    inputs: Vec<PyReadonlyArray1<'_, f64>>,
    start: usize,
    mut metrics: PyReadwriteArray1<'_, f64>,
    mut status: PyReadwriteArray1<'_, u8>,
    t_end: f64,
    settings: Settings,
    window: f64,
    band: f64,
    flag_invalid: bool,
    threads: Option<usize>,
) -> PyResult<()> {
    if inputs.len() != INPUTS.len() {
        return Err(PyValueError::new_err(format!(
            "invalid input inputs: expected {} columns {INPUTS:?}, got {}",
            INPUTS.len(),
            inputs.len()
        )));
    }
    let c = |i: usize| column(INPUTS[i], &inputs[i]);
    let inp = DigitalInputs {
        x1: c(0)?,
        x2: c(1)?,
        b: c(2)?,
        alpha: c(3)?,
        beta: c(4)?,
        d: c(5)?,
        target: c(6)?,
        period: c(7)?,
        counts: c(8)?,
        coulomb: c(9)?,
        backlash: c(10)?,
        noise_std: c(11)?,
        delay: c(12)?,
        observer: c(13)?,
        seed: c(14)?,
    };
    // The shared settings: gain, u_max and max_samples (the columns override the rest).
    let base = config((1.0, 2.0, 1.0, 0.0), &settings)?;
    let opts = DigitalOptions {
        base,
        t_end,
        metrics: MetricOptions::new(window, band).map_err(to_py)?,
    };
    let metrics = metrics
        .as_slice_mut()
        .map_err(|_| PyValueError::new_err("invalid output metrics: must be contiguous"))?;
    let status = status
        .as_slice_mut()
        .map_err(|_| PyValueError::new_err("invalid output status: must be contiguous"))?;
    let on_invalid = if flag_invalid {
        OnInvalid::Flag
    } else {
        OnInvalid::Raise
    };
    py.detach(|| {
        smc_core::batch::with_threads(threads, || {
            run_into(&inp, start, &opts, metrics, status, on_invalid)
        })
    })
    .and_then(|r| r)
    .map_err(to_py)
}

/// Input column names of `digital_run_batch`.
#[pyfunction]
fn digital_input_names() -> Vec<&'static str> {
    INPUTS.to_vec()
}

/// Adds the `digital_*` functions to the native module.
pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(digital_sample_count, m)?)?;
    m.add_function(wrap_pyfunction!(digital_simulate, m)?)?;
    m.add_function(wrap_pyfunction!(digital_metrics, m)?)?;
    m.add_function(wrap_pyfunction!(digital_sample, m)?)?;
    m.add_function(wrap_pyfunction!(digital_observer_poles, m)?)?;
    m.add_function(wrap_pyfunction!(digital_check_gain, m)?)?;
    m.add_function(wrap_pyfunction!(digital_names, m)?)?;
    m.add_function(wrap_pyfunction!(digital_run_batch, m)?)?;
    m.add_function(wrap_pyfunction!(digital_input_names, m)?)?;
    Ok(())
}

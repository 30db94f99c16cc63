//! `cruise_smc._core`: converts between numpy/Python values and `smc_core`, releases the GIL
//! around the engine, and maps `CoreError` to `ValueError`. It decides nothing.

mod digital;
mod guard;

use guard::guard;
use nalgebra::Vector2;
use numpy::PyReadwriteArray1;
use numpy::ndarray::Array2;
use numpy::{IntoPyArray, PyArray1, PyArray2, PyReadonlyArray1, PyReadonlyArray2};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use smc_core::batch::{self, BatchInputs, Column, OnInvalid, OutputSlices, RunOptions, RunStatus};
use smc_core::memory::{self, Budget};
use smc_core::{Axis, Basin, CoreError, Event, EventKind, Mode, Options, Trajectory};

mod robot;

#[allow(clippy::needless_pass_by_value)] // used as `map_err(to_py)`
fn to_py(err: CoreError) -> PyErr {
    PyValueError::new_err(err.to_string())
}

fn axis(b: f64, alpha: f64, beta: f64, d: f64) -> PyResult<Axis> {
    Axis::new(b, alpha, beta, d).map_err(to_py)
}

/// Arrays of one run: times (n,), error states (n, 2), kind codes (n,), mode codes (n,).
type RunArrays<'py> = (
    Bound<'py, PyArray1<f64>>,
    Bound<'py, PyArray2<f64>>,
    Bound<'py, PyArray1<u8>>,
    Bound<'py, PyArray1<u8>>,
);

/// Rebuilds the core trajectory from the arrays a Python `Trajectory` holds.
fn trajectory(
    params: (f64, f64, f64, f64),
    t: &PyReadonlyArray1<'_, f64>,
    e: &PyReadonlyArray2<'_, f64>,
    kind: &PyReadonlyArray1<'_, u8>,
    mode: &PyReadonlyArray1<'_, u8>,
) -> PyResult<Trajectory> {
    let (t, e, kind, mode) = (t.as_array(), e.as_array(), kind.as_array(), mode.as_array());
    let n = t.len();
    if e.shape() != [n, 2] || kind.len() != n || mode.len() != n {
        return Err(PyValueError::new_err(
            "invalid input events: t (n,), e (n, 2), kind (n,) and mode (n,) must agree",
        ));
    }
    let mut events = Vec::with_capacity(n);
    for i in 0..n {
        let (Some(kind), Some(mode)) = (EventKind::from_code(kind[i]), Mode::from_code(mode[i]))
        else {
            return Err(PyValueError::new_err(format!(
                "invalid input events: unknown kind or mode code at index {i}"
            )));
        };
        events.push(Event {
            t: t[i],
            x: Vector2::new(e[[i, 0]], e[[i, 1]]),
            kind,
            mode,
        });
    }
    let (b, alpha, beta, d) = params;
    Trajectory::from_events(axis(b, alpha, beta, d)?, events).map_err(to_py)
}

/// Validates axis parameters (SPEC §1); raises `ValueError` naming the violated rule.
#[pyfunction]
fn check_axis(b: f64, alpha: f64, beta: f64, d: f64) -> PyResult<()> {
    axis(b, alpha, beta, d).map(|_| ())
}

/// `(b, alpha, beta, d)` of `Axis::from_physical`.
#[pyfunction]
fn axis_from_physical(
    inertia: f64,
    damping: f64,
    torque: f64,
    cruise_speed: f64,
    disturbance: f64,
) -> PyResult<(f64, f64, f64, f64)> {
    let a =
        Axis::from_physical(inertia, damping, torque, cruise_speed, disturbance).map_err(to_py)?;
    Ok((a.b(), a.alpha(), a.beta(), a.d()))
}

/// Names of event kinds and modes, indexed by their codes.
#[pyfunction]
fn names() -> (Vec<&'static str>, Vec<&'static str>) {
    (
        EventKind::ALL.iter().map(|k| k.name()).collect(),
        Mode::ALL.iter().map(|m| m.name()).collect(),
    )
}

/// Runs the exact engine from the error state `(e1, e2)`; the GIL is released meanwhile.
#[pyfunction]
#[pyo3(signature = (b, alpha, beta, d, e1, e2, t_end, settle_tol, max_events))]
#[allow(clippy::too_many_arguments)]
fn simulate(
    py: Python<'_>,
    b: f64,
    alpha: f64,
    beta: f64,
    d: f64,
    e1: f64,
    e2: f64,
    t_end: Option<f64>,
    settle_tol: Option<f64>,
    max_events: u64,
) -> PyResult<RunArrays<'_>> {
    let axis = axis(b, alpha, beta, d)?;
    let options = Options::new(t_end, settle_tol, max_events).map_err(to_py)?;
    let tr = py
        .detach(|| Trajectory::simulate(axis, Vector2::new(e1, e2), options))
        .map_err(to_py)?;
    let ev = tr.events();
    let n = ev.len();
    let t: Vec<f64> = ev.iter().map(|e| e.t).collect();
    let x: Vec<f64> = ev.iter().flat_map(|e| [e.x[0], e.x[1]]).collect();
    let kind: Vec<u8> = ev.iter().map(|e| e.kind as u8).collect();
    let mode: Vec<u8> = ev.iter().map(|e| e.mode as u8).collect();
    let x = Array2::from_shape_vec((n, 2), x).expect("n x 2 buffer");
    Ok((
        t.into_pyarray(py),
        x.into_pyarray(py),
        kind.into_pyarray(py),
        mode.into_pyarray(py),
    ))
}

/// Evaluates `quantity` (`"state"` (m, 2), `"control"` or `"lyapunov"` (m,)) at `times`
/// along the run given by its arrays; exact, from the closed forms of each segment.
#[pyfunction]
#[allow(clippy::too_many_arguments, clippy::needless_pass_by_value)]
fn evaluate<'py>(
    py: Python<'py>,
    params: (f64, f64, f64, f64),
    t: PyReadonlyArray1<'py, f64>,
    e: PyReadonlyArray2<'py, f64>,
    kind: PyReadonlyArray1<'py, u8>,
    mode: PyReadonlyArray1<'py, u8>,
    times: PyReadonlyArray1<'py, f64>,
    quantity: &str,
) -> PyResult<Bound<'py, PyAny>> {
    let tr = trajectory(params, &t, &e, &kind, &mode)?;
    let times = times.as_array();
    let m = times.len();
    let state = match quantity {
        "state" => true,
        "control" | "lyapunov" => false,
        other => {
            return Err(PyValueError::new_err(format!(
                "invalid input quantity: expected 'state', 'control' or 'lyapunov', got {other:?}"
            )));
        }
    };
    let control = quantity == "control";
    let times: Vec<f64> = times.iter().copied().collect();
    let out = py.detach(|| -> Result<Vec<f64>, CoreError> {
        let mut out = Vec::with_capacity(if state { 2 * m } else { m });
        for &ti in &times {
            if state {
                let x = tr.state_at(ti)?;
                out.extend([x[0], x[1]]);
            } else if control {
                out.push(tr.control_at(ti)?);
            } else {
                out.push(tr.lyapunov_at(ti)?);
            }
        }
        Ok(out)
    });
    let out = out.map_err(to_py)?;
    Ok(if state {
        Array2::from_shape_vec((m, 2), out)
            .expect("m x 2 buffer")
            .into_pyarray(py)
            .into_any()
    } else {
        out.into_pyarray(py).into_any()
    })
}

/// A column from a 1-D float64 array: length 1 is a scalar shared by every sample.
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

fn on_invalid(flag: bool) -> OnInvalid {
    if flag {
        OnInvalid::Flag
    } else {
        OnInvalid::Raise
    }
}

/// The seven input columns of a batch.
type InputArrays<'py> = (
    PyReadonlyArray1<'py, f64>,
    PyReadonlyArray1<'py, f64>,
    PyReadonlyArray1<'py, f64>,
    PyReadonlyArray1<'py, f64>,
    PyReadonlyArray1<'py, f64>,
    PyReadonlyArray1<'py, f64>,
    PyReadonlyArray1<'py, f64>,
);

fn batch_inputs<'a>(arrays: &'a InputArrays<'_>) -> PyResult<BatchInputs<'a>> {
    let (x1, x2, b, alpha, beta, d, target) = arrays;
    Ok(BatchInputs {
        x1: column("x1", x1)?,
        x2: column("x2", x2)?,
        b: column("b", b)?,
        alpha: column("alpha", alpha)?,
        beta: column("beta", beta)?,
        d: column("d", d)?,
        target: column("target", target)?,
    })
}

fn slice_mut<'a, T: numpy::Element>(
    name: &str,
    a: &'a mut PyReadwriteArray1<'_, T>,
) -> PyResult<&'a mut [T]> {
    a.as_slice_mut()
        .map_err(|_| PyValueError::new_err(format!("invalid output {name}: must be contiguous")))
}

/// Runs samples `start .. start + len(basin)` of the inputs `(x1, x2, b, alpha, beta, d,
/// target)` (each of length 1 or the batch size) into the preallocated outputs `(basin,
/// time_to_cruise, slide_duration, arrival_time, settle_time, n_switches, t_final, x1_final,
/// x2_final, status)`, in parallel under the guard. Returns `(ran, interrupted)`: the ranges
/// `(lo, hi)` of output rows that ran (the others are untouched) and whether Ctrl-C stopped
/// the call (a partial result, not an exception).
#[pyfunction]
#[pyo3(signature = (inputs, start, outputs, t_end, settle_tol, stop_at_arrival, max_events, flag_invalid, threads))]
#[allow(
    clippy::too_many_arguments,
    clippy::type_complexity,
    clippy::needless_pass_by_value
)]
fn run_batch(
    py: Python<'_>,
    inputs: InputArrays<'_>,
    start: usize,
    outputs: (
        PyReadwriteArray1<'_, u8>,
        PyReadwriteArray1<'_, f64>,
        PyReadwriteArray1<'_, f64>,
        PyReadwriteArray1<'_, f64>,
        PyReadwriteArray1<'_, f64>,
        PyReadwriteArray1<'_, u64>,
        PyReadwriteArray1<'_, f64>,
        PyReadwriteArray1<'_, f64>,
        PyReadwriteArray1<'_, f64>,
        PyReadwriteArray1<'_, u8>,
    ),
    t_end: Option<f64>,
    settle_tol: Option<f64>,
    stop_at_arrival: bool,
    max_events: u64,
    flag_invalid: bool,
    threads: Option<usize>,
) -> PyResult<(Vec<(usize, usize)>, bool)> {
    let inp = batch_inputs(&inputs)?;
    let opts = RunOptions::new(t_end, settle_tol, stop_at_arrival, max_events).map_err(to_py)?;
    let (mut bs, mut tc, mut sd, mut at, mut st, mut ns, mut tf, mut x1, mut x2, mut ss) = outputs;
    let out = OutputSlices {
        basin: slice_mut("basin", &mut bs)?,
        time_to_cruise: slice_mut("time_to_cruise", &mut tc)?,
        slide_duration: slice_mut("slide_duration", &mut sd)?,
        arrival_time: slice_mut("arrival_time", &mut at)?,
        settle_time: slice_mut("settle_time", &mut st)?,
        n_switches: slice_mut("n_switches", &mut ns)?,
        t_final: slice_mut("t_final", &mut tf)?,
        x1_final: slice_mut("x1_final", &mut x1)?,
        x2_final: slice_mut("x2_final", &mut x2)?,
        status: slice_mut("status", &mut ss)?,
    };
    let on_invalid = on_invalid(flag_invalid);
    let (ran, interrupted) = guard(py, |cancel| {
        batch::with_threads(threads, || {
            batch::run_into_until(&inp, start, out, &opts, on_invalid, cancel)
        })
        .and_then(|r| r)
    })?
    .partial(py)?;
    let ran = ran.map_err(to_py)?;
    Ok((
        ran.ranges.iter().map(|r| (r.start, r.end)).collect(),
        interrupted,
    ))
}

/// Analytic basin codes (SPEC §4) of the inputs `(x1, x2, b, alpha, beta, d, target)`;
/// raises on the first invalid row, or writes 255 there with `flag_invalid`; Ctrl-C raises
/// `KeyboardInterrupt` (a plain array has no way to say it is partial).
#[pyfunction]
#[allow(clippy::needless_pass_by_value)]
fn classify_analytic<'py>(
    py: Python<'py>,
    inputs: InputArrays<'py>,
    flag_invalid: bool,
    threads: Option<usize>,
) -> PyResult<Bound<'py, PyArray1<u8>>> {
    let inp = batch_inputs(&inputs)?;
    let n = inp.len().map_err(to_py)?;
    let on_invalid = on_invalid(flag_invalid);
    let labels = guard(py, |cancel| {
        batch::with_threads(threads, || {
            batch::classify_analytic_until(&inp, n, on_invalid, cancel)
        })
        .and_then(|r| r)
    })?
    .or_raise()?
    .map_err(to_py)?;
    Ok(labels.0.into_pyarray(py))
}

/// A per-call memory budget: bytes, or a size such as `"512M"`, `"1.5G"`, `"25%"`.
#[derive(FromPyObject)]
enum BudgetArg {
    Bytes(u64),
    Text(String),
}

fn budget(per_call: Option<BudgetArg>) -> PyResult<Budget> {
    let per_call = match per_call {
        None => None,
        Some(BudgetArg::Bytes(b)) => Some(Budget::argument(b).map_err(to_py)?),
        Some(BudgetArg::Text(t)) => Some(Budget::argument_text(&t).map_err(to_py)?),
    };
    Budget::resolve(per_call).map_err(to_py)
}

/// The memory budget in bytes of a call given `memory_budget` (None: the environment
/// variable `CRUISE_SMC_MEMORY_BUDGET`, else 50% of the physical memory).
#[pyfunction]
#[pyo3(signature = (memory_budget=None))]
fn memory_budget(memory_budget: Option<BudgetArg>) -> PyResult<u64> {
    Ok(budget(memory_budget)?.bytes)
}

/// This machine's physical memory in bytes (None where it is unknown).
#[pyfunction]
fn physical_memory() -> Option<u64> {
    memory::physical_memory()
}

/// Refuses (`ValueError` naming `argument`, the bytes needed and the budget) a request of
/// `count` items of `bytes_per_item` bytes above the budget; returns the bytes needed.
#[pyfunction]
#[pyo3(signature = (argument, what, count, bytes_per_item, memory_budget=None))]
fn check_memory(
    argument: &str,
    what: &str,
    count: u64,
    bytes_per_item: u64,
    memory_budget: Option<BudgetArg>,
) -> PyResult<u128> {
    budget(memory_budget)?
        .check(argument, what, count, bytes_per_item)
        .map_err(to_py)
}

/// Refuses an exact run whose `max_events` cannot fit in the memory budget (`ValueError`
/// naming `max_events`); returns the bytes needed.
#[pyfunction]
#[pyo3(signature = (max_events, memory_budget=None))]
fn check_events(max_events: u64, memory_budget: Option<BudgetArg>) -> PyResult<u128> {
    memory::check_events(max_events, &budget(memory_budget)?).map_err(to_py)
}

/// Names of the per-sample statuses of a batch, indexed by code.
#[pyfunction]
fn run_status_names() -> Vec<&'static str> {
    RunStatus::ALL.iter().map(|s| s.name()).collect()
}

/// `(GAMMA_R, GAMMA_L, T, UNDECIDED)` codes.
#[pyfunction]
fn basin_codes() -> (u8, u8, u8, u8) {
    (
        Basin::GammaR as u8,
        Basin::GammaL as u8,
        Basin::T as u8,
        smc_core::basin::UNDECIDED,
    )
}

/// The private native module of `cruise_smc`.
#[pymodule]
mod _core {
    /// Default bound on the events after the start (SPEC §2), shared with the Python API.
    #[pymodule_export]
    const DEFAULT_MAX_EVENTS: u64 = smc_core::DEFAULT_MAX_EVENTS;

    #[pymodule_export]
    use super::{
        axis_from_physical, basin_codes, check_axis, check_events, check_memory, classify_analytic,
        evaluate, memory_budget, names, physical_memory, run_batch, run_status_names, simulate,
    };

    /// Bytes per stored event of an exact run.
    #[pymodule_export]
    const EVENT_BYTES: u64 = smc_core::memory::EVENT_BYTES;

    #[pymodule_init]
    fn init(m: &pyo3::Bound<'_, pyo3::types::PyModule>) -> pyo3::PyResult<()> {
        super::robot::register(m)?;
        super::digital::register(m)
    }
}

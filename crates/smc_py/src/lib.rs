//! `cruise_smc._core`: converts between numpy/Python values and `smc_core`, releases the GIL
//! around the engine, and maps `CoreError` to the exceptions of `cruise_smc.errors`
//! (`errors.rs`). It decides nothing.

mod arrays;
mod digital;
mod errors;
mod exact;
mod guard;
mod outcomes;
mod simulate;
mod timing;

pub(crate) use errors::{input_error, to_py};

use guard::guard;
use numpy::ndarray::Array2;
use numpy::{IntoPyArray, PyArray1, PyArray2, PyReadonlyArray1};
use outcomes::BatchOutcomes;
use pyo3::prelude::*;
use smc_core::basin_probability;
use smc_core::batch::{self, BatchInputs, BatchOutputs, Column, OnInvalid, RunOptions};
use smc_core::margin;
use smc_core::memory::{self, Budget};
use smc_core::sensitivity;
use smc_core::strided;
use smc_core::{Axis, Basin, EventKind, Mode, RunStatus};

mod robot;

pub(crate) fn axis(b: f64, alpha: f64, beta: f64, d: f64) -> PyResult<Axis> {
    Axis::new(b, alpha, beta, d).map_err(to_py)
}

/// Validates axis parameters (SPEC §1); raises `InvalidParameterError` naming the violated
/// rule.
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

/// Closed-form time (s) for the velocity to go from `x2` to `v_star` (`Axis::time_to_speed`).
#[pyfunction]
fn time_to_speed(params: (f64, f64, f64, f64), x2: f64, v_star: f64) -> PyResult<f64> {
    let (b, alpha, beta, d) = params;
    Ok(axis(b, alpha, beta, d)?.time_to_speed(x2, v_star))
}

/// Basin thresholds `(gamma+(0, -beta), gamma-(0, beta))` (SPEC §4).
#[pyfunction]
fn basin_thresholds(params: (f64, f64, f64, f64)) -> PyResult<(f64, f64)> {
    let (b, alpha, beta, d) = params;
    Ok(axis(b, alpha, beta, d)?.basin_thresholds())
}

/// The four basin boundary pieces (`smc_core::basin::boundary_points`) at the error
/// velocities `x2`: an array (4, n) of positions, NaN outside each piece, and their names.
#[pyfunction]
#[allow(clippy::needless_pass_by_value)]
fn boundary_points<'py>(
    py: Python<'py>,
    params: (f64, f64, f64, f64),
    x2: PyReadonlyArray1<'py, f64>,
) -> PyResult<(Bound<'py, PyArray2<f64>>, Vec<&'static str>)> {
    let (b, alpha, beta, d) = params;
    let a = axis(b, alpha, beta, d)?;
    let thr = a.basin_thresholds();
    let x2 = x2.as_array();
    let n = x2.len();
    let mut out = Array2::<f64>::zeros((4, n));
    for (j, &v) in x2.iter().enumerate() {
        for (k, x1) in smc_core::basin::boundary_points(&a, thr, v)
            .into_iter()
            .enumerate()
        {
            out[[k, j]] = x1;
        }
    }
    Ok((
        out.into_pyarray(py),
        smc_core::basin::BOUNDARY_NAMES.to_vec(),
    ))
}

/// Distances (`smc_core::margin::state_margin`) from the error states `(x1, x2)` (equal
/// lengths) to the nearest basin boundary in the metric scaled by `scale = (s1, s2)`.
#[pyfunction]
#[allow(clippy::needless_pass_by_value)]
fn basin_state_margin<'py>(
    py: Python<'py>,
    params: (f64, f64, f64, f64),
    x1: PyReadonlyArray1<'py, f64>,
    x2: PyReadonlyArray1<'py, f64>,
    scale: (f64, f64),
) -> PyResult<Bound<'py, PyArray1<f64>>> {
    let (b, alpha, beta, d) = params;
    let a = axis(b, alpha, beta, d)?;
    let (x1, x2) = (x1.as_array(), x2.as_array());
    if x1.len() != x2.len() {
        return Err(input_error(
            "x1, x2",
            format!(
                "must have the same length, got {} and {}",
                x1.len(),
                x2.len()
            ),
        ));
    }
    let out: Vec<f64> = x1
        .iter()
        .zip(x2.iter())
        .map(|(&p, &v)| margin::state_margin(&a, nalgebra::Vector2::new(p, v), scale))
        .collect();
    Ok(out.into_pyarray(py))
}

/// Signed parameter margins (`smc_core::margin::parameter_margin`) of the error states
/// `(x1, x2)`: an array (3, n), rows in the order of the returned names (`b`, `alpha`, `d`).
#[pyfunction]
#[allow(clippy::needless_pass_by_value)]
fn basin_parameter_margins<'py>(
    py: Python<'py>,
    params: (f64, f64, f64, f64),
    x1: PyReadonlyArray1<'py, f64>,
    x2: PyReadonlyArray1<'py, f64>,
) -> PyResult<(Bound<'py, PyArray2<f64>>, Vec<&'static str>)> {
    let (b, alpha, beta, d) = params;
    let a = axis(b, alpha, beta, d)?;
    let (x1, x2) = (x1.as_array(), x2.as_array());
    if x1.len() != x2.len() {
        return Err(input_error(
            "x1, x2",
            format!(
                "must have the same length, got {} and {}",
                x1.len(),
                x2.len()
            ),
        ));
    }
    let mut out = Array2::<f64>::zeros((3, x1.len()));
    for (j, (&p, &v)) in x1.iter().zip(x2.iter()).enumerate() {
        for (k, param) in margin::Param::ALL.into_iter().enumerate() {
            out[[k, j]] = margin::parameter_margin(&a, nalgebra::Vector2::new(p, v), param);
        }
    }
    Ok((
        out.into_pyarray(py),
        margin::Param::ALL.iter().map(|p| p.name()).collect(),
    ))
}

/// Lengths of `Gamma_r` and `Gamma_l` at the error velocity `x2` within the error positions
/// `[lo, hi]` (`smc_core::basin::row_lengths`, the integrand of the exact basin areas).
#[pyfunction]
fn basin_row_lengths(
    params: (f64, f64, f64, f64),
    x2: f64,
    lo: f64,
    hi: f64,
) -> PyResult<(f64, f64)> {
    let (b, alpha, beta, d) = params;
    let a = axis(b, alpha, beta, d)?;
    Ok(smc_core::basin::row_lengths(
        &a,
        a.basin_thresholds(),
        x2,
        lo,
        hi,
    ))
}

/// One start law as `(kind, p, q)`: `("point", value, _)`, `("uniform", low, high)` or
/// `("normal", mean, std)` (`smc_core::basin_probability::Law::new`).
type LawArg = (String, f64, f64);

/// The five parameter columns `(b, alpha, beta, d, target)` of `basin_probabilities`.
type ParamArrays<'py> = (
    PyReadonlyArray1<'py, f64>,
    PyReadonlyArray1<'py, f64>,
    PyReadonlyArray1<'py, f64>,
    PyReadonlyArray1<'py, f64>,
    PyReadonlyArray1<'py, f64>,
);

/// The probabilities (rows, 3) and the validity flags (rows,) of `basin_probabilities`.
type ProbabilityArrays<'py> = (Bound<'py, PyArray2<f64>>, Bound<'py, PyArray1<bool>>);

/// Basin probabilities (`smc_core::basin_probability::probabilities_into`) of the parameter
/// rows `(b, alpha, beta, d, target)` (each of length 1 or the number of rows) for starts
/// with independent laws `x1` (absolute position) and `x2`: an array (rows, 3) in `Basin`
/// order and the rows' validity flags. Raises on the first invalid row, or flags it (NaN,
/// False) with `flag_invalid`; Ctrl-C raises `KeyboardInterrupt`.
#[pyfunction]
#[allow(clippy::needless_pass_by_value)]
fn basin_probabilities<'py>(
    py: Python<'py>,
    params: ParamArrays<'py>,
    x1: LawArg,
    x2: LawArg,
    flag_invalid: bool,
    threads: Option<usize>,
) -> PyResult<ProbabilityArrays<'py>> {
    let (b, alpha, beta, d, target) = &params;
    let rows = basin_probability::ParamRows {
        b: column("b", b)?,
        alpha: column("alpha", alpha)?,
        beta: column("beta", beta)?,
        d: column("d", d)?,
        target: column("target", target)?,
    };
    let law1 = basin_probability::Law::new("x1", &x1.0, x1.1, x1.2).map_err(to_py)?;
    let law2 = basin_probability::Law::new("x2", &x2.0, x2.1, x2.2).map_err(to_py)?;
    let n = rows.len().map_err(to_py)?;
    let mut out = vec![f64::NAN; basin_probability::OUTPUTS * n];
    let mut valid = vec![false; n];
    let on_invalid = on_invalid(flag_invalid);
    guard(py, |cancel| {
        batch::with_threads(threads, || {
            basin_probability::probabilities_into(
                &rows, law1, law2, &mut out, &mut valid, on_invalid, cancel,
            )
        })
        .and_then(|r| r)
    })?
    .or_raise()?
    .map_err(to_py)?;
    let out = Array2::from_shape_vec((n, basin_probability::OUTPUTS), out)
        .map_err(|e| input_error("params", e.to_string()))?;
    Ok((out.into_pyarray(py), valid.into_pyarray(py)))
}

/// Checks a worker thread count (`smc_core::batch::check_threads`); an integer too large for
/// any machine type gets the same error, showing it as given.
#[pyfunction]
fn check_threads(threads: &Bound<'_, PyAny>) -> PyResult<()> {
    match threads.extract::<i128>() {
        Ok(n) => batch::check_threads(n).map(|_| ()).map_err(to_py),
        Err(_) => Err(to_py(batch::threads_error(threads.str()?))),
    }
}

/// Names of event kinds and modes, indexed by their codes.
#[pyfunction]
fn names() -> (Vec<&'static str>, Vec<&'static str>) {
    (
        EventKind::ALL.iter().map(|k| k.name()).collect(),
        Mode::ALL.iter().map(|m| m.name()).collect(),
    )
}

/// A column from a 1-D float64 array: length 1 is a scalar shared by every sample.
pub(crate) fn column<'a>(name: &str, a: &'a PyReadonlyArray1<'_, f64>) -> PyResult<Column<'a>> {
    let v = a
        .as_slice()
        .map_err(|_| input_error(name, "must be contiguous"))?;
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

/// Refuses inputs `(x1, x2, b, alpha, beta, d, target)` (each of length 1 or the batch size)
/// with a non-finite value (`smc_core::batch::BatchInputs::check_finite`), naming the input
/// and the first flat index.
#[pyfunction]
#[allow(clippy::needless_pass_by_value)]
fn check_finite(inputs: InputArrays<'_>) -> PyResult<()> {
    batch_inputs(&inputs)?.check_finite().map_err(to_py)
}

/// Runs samples `start .. start + count` of the inputs `(x1, x2, b, alpha, beta, d, target)`
/// (each of length 1 or the batch size) in parallel under the guard, with the outcome
/// gradients and flags of `smc_core::sensitivity::run_with_gradients` when `gradients`.
/// Returns their [`BatchOutcomes`]: a Ctrl-C stops the call with a partial result (its
/// `interrupted` flag and the ranges that ran), not an exception.
#[pyfunction]
#[pyo3(signature = (inputs, start, count, *, t_end, settle_tol, stop_at_arrival, max_events, flag_invalid, threads, gradients=false))]
#[allow(clippy::too_many_arguments, clippy::needless_pass_by_value)]
fn run_batch(
    py: Python<'_>,
    inputs: InputArrays<'_>,
    start: usize,
    count: usize,
    t_end: Option<f64>,
    settle_tol: Option<f64>,
    stop_at_arrival: bool,
    max_events: u64,
    flag_invalid: bool,
    threads: Option<usize>,
    gradients: bool,
) -> PyResult<BatchOutcomes> {
    let inp = batch_inputs(&inputs)?;
    let opts = RunOptions::new(t_end, settle_tol, stop_at_arrival, max_events).map_err(to_py)?;
    let on_invalid = on_invalid(flag_invalid);
    let mut out = BatchOutputs::new(count);
    let mut grads = gradients.then(|| vec![f64::NAN; count * sensitivity::GRADIENT_ROW]);
    let (ran, interrupted) = guard(py, |cancel| {
        let slices = out.slices();
        batch::with_threads(threads, || match grads.as_deref_mut() {
            Some(g) => sensitivity::run_into(&inp, start, slices, g, &opts, on_invalid, cancel),
            None => batch::run_into(&inp, start, slices, &opts, on_invalid, cancel),
        })
        .and_then(|r| r)
    })?
    .partial(py)?;
    let ran = ran.map_err(to_py)?;
    BatchOutcomes::new(py, out, grads, &ran, interrupted)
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
            batch::classify_analytic(&inp, n, on_invalid, cancel)
        })
        .and_then(|r| r)
    })?
    .or_raise()?
    .map_err(to_py)?;
    Ok(labels.0.into_pyarray(py))
}

/// Samples of a classification run inline, without the guard's hand-off to a pool thread: each
/// sample needs at most 3 events after its start (SPEC §4), so these take about a millisecond
/// on one thread at most, well below the delay Ctrl-C is served within.
const QUICK_CLASSIFY: usize = 16_384;

/// One input of [`classify`]: a float shared by every sample, or its contiguous values and
/// one element stride per dimension of the broadcast shape (0 where it is broadcast).
#[derive(FromPyObject)]
enum StridedArg<'py> {
    Scalar(f64),
    Values(PyReadonlyArray1<'py, f64>, Vec<usize>),
}

/// Basin codes by exact simulation (`smc_core::batch::classify`) of the inputs `(x1, x2, b,
/// alpha, beta, d, target)` over the broadcast `shape`, each given by its own values and
/// strides (no per-sample inputs are made); raises on the first invalid row, or writes 255
/// there with `flag_invalid`; Ctrl-C raises `KeyboardInterrupt`.
#[pyfunction]
#[allow(clippy::needless_pass_by_value)]
fn classify<'py>(
    py: Python<'py>,
    inputs: [StridedArg<'py>; 7],
    shape: Vec<usize>,
    flag_invalid: bool,
    threads: Option<usize>,
) -> PyResult<Bound<'py, PyArray1<u8>>> {
    let names = ["x1", "x2", "b", "alpha", "beta", "d", "target"];
    let scalars = inputs.each_ref().map(|a| match a {
        StridedArg::Scalar(v) => [*v],
        StridedArg::Values(..) => [f64::NAN],
    });
    let mut columns = Vec::with_capacity(7);
    for ((arg, scalar), name) in inputs.iter().zip(&scalars).zip(names) {
        columns.push(match arg {
            StridedArg::Scalar(_) => strided::Strided::scalar(scalar, shape.len()),
            StridedArg::Values(values, strides) => {
                let v = values
                    .as_slice()
                    .map_err(|_| input_error(name, "must be contiguous"))?;
                strided::Strided::new(v, strides.clone())
            }
        });
    }
    let columns: [strided::Strided<'_>; 7] = columns.try_into().map_err(|_| {
        input_error(
            "inputs",
            "must be seven (x1, x2, b, alpha, beta, d, target)",
        )
    })?;
    let inp = strided::StridedInputs { shape, columns };
    let n = inp.len().map_err(to_py)?;
    let on_invalid = on_invalid(flag_invalid);
    let mut labels = vec![smc_core::basin::UNDECIDED; n];
    let work = |labels: &mut [u8], cancel: &smc_core::cancel::Cancel| {
        batch::with_threads(threads, || {
            strided::classify_into(&inp, 0, labels, on_invalid, cancel)
        })
        .and_then(|r| r)
    };
    if n <= QUICK_CLASSIFY {
        guard::quick(py, || work(&mut labels, &smc_core::cancel::NEVER))?
    } else {
        guard(py, |cancel| work(&mut labels, cancel))?.or_raise()?
    }
    .map_err(to_py)?;
    Ok(labels.into_pyarray(py))
}

/// A per-call memory budget: bytes, or a size such as `"512M"`, `"1.5G"`, `"25%"`.
#[derive(FromPyObject)]
pub(crate) enum BudgetArg {
    Bytes(u64),
    Text(String),
}

pub(crate) fn budget(per_call: Option<BudgetArg>) -> PyResult<Budget> {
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

/// Refuses (`MemoryBudgetError` naming `argument`, the bytes needed and the budget) a request of
/// `count` items of `bytes_per_item` bytes above the budget; returns the bytes needed.
#[pyfunction]
#[pyo3(signature = (argument, what, count, bytes_per_item, memory_budget=None))]
fn check_memory(
    argument: &str,
    what: &str,
    count: u128,
    bytes_per_item: u64,
    memory_budget: Option<BudgetArg>,
) -> PyResult<u128> {
    budget(memory_budget)?
        .check(argument, what, count, bytes_per_item)
        .map_err(to_py)
}

/// Refuses an exact run whose `max_events` cannot fit in the memory budget
/// (`MemoryBudgetError` naming `max_events`); returns the bytes needed.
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

/// Names of the basins (`smc_core::basin::Basin::ALL`), indexed by code.
#[pyfunction]
fn basin_names() -> Vec<&'static str> {
    Basin::ALL.iter().map(|b| b.name()).collect()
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

    /// The package version: the workspace `Cargo.toml`'s, which maturin also writes into the
    /// distribution's metadata (`cruise_smc.__version__` is this string).
    #[pymodule_export]
    const VERSION: &str = env!("CARGO_PKG_VERSION");

    #[pymodule_export]
    use super::exact::{ExactRun, sensitivity_names};

    #[pymodule_export]
    use super::outcomes::{BatchOutcomes, Outcome};

    /// Bytes of one event's stored sensitivities (3 x 6 derivatives and flags).
    #[pymodule_export]
    const SENSITIVITY_BYTES: u64 = smc_core::sensitivity::SENSITIVITY_BYTES;

    /// Values per sample of `run_batch`'s gradient rows (4 x 7 gradients, then the four
    /// outcomes' flags as small integers).
    #[pymodule_export]
    const GRADIENT_ROW: usize = smc_core::sensitivity::GRADIENT_ROW;

    /// Largest worker thread count a call accepts.
    #[pymodule_export]
    const MAX_THREADS: usize = smc_core::batch::MAX_THREADS;

    /// Bytes of one stored exact event (time, state, kind and mode codes).
    #[pymodule_export]
    const EVENT_BYTES: usize = std::mem::size_of::<smc_core::Event>();

    /// Relative error up to which an error coordinate must give its absolute one back.
    #[pymodule_export]
    const HOLD_TOLERANCE: f64 = smc_core::tracking::HOLD_TOLERANCE;

    /// Bytes per event of the arrays the package makes of an exact run on access.
    #[pymodule_export]
    const ARRAY_BYTES: u64 = smc_core::memory::ARRAY_BYTES;

    #[pymodule_export]
    use super::{
        axis_from_physical, basin_codes, basin_names, basin_parameter_margins, basin_probabilities,
        basin_row_lengths, basin_state_margin, basin_thresholds, boundary_points, check_axis,
        check_events, check_finite, check_memory, check_threads, classify, classify_analytic,
        memory_budget, names, physical_memory, run_batch, run_status_names, time_to_speed,
    };

    #[pymodule_export]
    use super::simulate::simulate;

    #[pymodule_export]
    use super::timing::{time_classify, time_run_batch, time_simulate};

    #[pymodule_init]
    fn init(m: &pyo3::Bound<'_, pyo3::types::PyModule>) -> pyo3::PyResult<()> {
        // Load NumPy's C API now: rust-numpy imports and caches it on first use, and a Ctrl-C
        // that lands during that import (a first array made after a long interrupted call)
        // would make it panic instead of raising KeyboardInterrupt.
        let _ = numpy::PyArray1::<f64>::zeros(m.py(), 0, false);
        super::robot::register(m)?;
        super::digital::register(m)
    }
}

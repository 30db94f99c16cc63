//! Bindings of `smc_core::digital`: the configuration of a run (`DigitalConfig`), the
//! sampled-data loop and the run object that holds its result (`DigitalRun`: lazy read-only
//! arrays, dense evaluation, metrics, pickling as its arrays and configuration), the
//! controller replayed on a log, the discretised plant of the identification, the ultimate
//! bounds of the sampled relay, observer poles, the parallel batch and the ECP 220 constants.
//! Results cross as named frozen classes. Converts and releases the GIL; decides nothing.

mod config;
mod run;

use crate::arrays::readonly;
use crate::guard::guard;
use crate::{BudgetArg, budget, column, to_py};
use config::PyConfig;
use nalgebra::Vector2;
use numpy::ndarray::{Array2, Array3};
use numpy::{
    Complex64, IntoPyArray, PyArray1, PyArray2, PyArray3, PyReadonlyArray1, PyReadonlyArray2,
    PyReadwriteArray1, PyUntypedArrayMethods,
};
use pyo3::exceptions::PyRuntimeError;
use pyo3::prelude::*;
use run::{PyDigitalRun, PyMetrics};
use smc_core::batch::{Column, OnInvalid};
use smc_core::cancel::NEVER;
use smc_core::digital::batch::{DigitalInputs, DigitalOptions, Shared, run_into};
use smc_core::digital::config::DEFAULT_MAX_SAMPLES;
use smc_core::digital::law::{self, Law};
use smc_core::digital::observer::{self, ObserverKind, Pole};
use smc_core::digital::sizing::{self, ARRAY_BYTES_PER_SAMPLE, BYTES_PER_SAMPLE, sample_count};
use smc_core::digital::storage::Pending;
use smc_core::digital::{
    Config, DigitalRun, Measured, MetricOptions, Metrics, SampledLaw, SampledReference, Table,
    simulate, zoh,
};
use smc_core::{CoreError, ecp};
use std::borrow::Cow;
use std::collections::HashMap;

/// An input the binding cannot convert (wrong shape, non-contiguous output), as the core
/// names its errors.
fn bad_input(name: &'static str, rule: impl Into<String>) -> PyErr {
    to_py(CoreError::InvalidInput {
        name,
        rule: rule.into(),
    })
}

/// A 1-D array as a slice, copied only when it is not contiguous.
fn values<'a>(a: &'a PyReadonlyArray1<'_, f64>) -> Cow<'a, [f64]> {
    a.as_slice()
        .map_or_else(|_| Cow::Owned(a.as_array().to_vec()), Cow::Borrowed)
}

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

/// The worst-case bytes of a stored run of `config` over `[0, t_end]` (`table`: with a
/// tabulated reference), checked against the memory budget (`ValueError` naming `t_end,
/// period`, the bytes needed and the budget).
#[pyfunction]
#[pyo3(signature = (config, t_end, table, memory_budget=None))]
#[allow(clippy::needless_pass_by_value)]
fn digital_check_memory(
    config: PyRef<'_, PyConfig>,
    t_end: f64,
    table: bool,
    memory_budget: Option<BudgetArg>,
) -> PyResult<u128> {
    sizing::check_memory(&config.config, t_end, table, &budget(memory_budget)?).map_err(to_py)
}

/// Runs of at most this many samples run on the calling thread with the GIL released instead
/// of as the guard's rayon job: at the slowest measured cost (~1.1 us per sample: continuous
/// observer with Coulomb friction or backlash) that is under 10 ms, far within Ctrl-C's
/// 0.5 s, and it saves the job's hand-off (~35 us, ten times a 10-sample run). A Ctrl-C
/// meanwhile is raised by Python's handler as soon as the call returns; a panic is caught as
/// the guard catches it.
const INLINE_SAMPLES: usize = 8192;

/// One guarded stored run: its memory checked against `budget` first, then run with the GIL
/// released; Ctrl-C raises `KeyboardInterrupt` (an incomplete run is never returned).
fn guarded_run(
    py: Python<'_>,
    cfg: &Config,
    x0: Vector2<f64>,
    t_end: f64,
    reference: &(impl SampledReference + Sync),
    budget: &smc_core::memory::Budget,
) -> PyResult<DigitalRun> {
    let short = sample_count(t_end, cfg.period, cfg.max_samples).is_ok_and(|n| n <= INLINE_SAMPLES);
    let run = if short {
        sizing::check_memory(cfg, t_end, reference.tabulated(), budget).map_err(to_py)?;
        crate::guard::quick(py, || simulate(cfg, x0, t_end, reference, &NEVER))?.map_err(to_py)?
    } else {
        // Checked and allocated here, run on the guard's worker (see `Pending`).
        let pending = Pending::new(cfg, x0, t_end, reference, Some(budget)).map_err(to_py)?;
        guard(py, |cancel| pending.run(reference, cancel))?
            .or_raise()?
            .map_err(to_py)?
    };
    // Cancelled only when a signal handler raised, which `or_raise` raised above.
    run.ok_or_else(|| PyRuntimeError::new_err("internal error: a run was cancelled unasked"))
}

/// Runs the sampled loop of `config` from the absolute state `x0`; the reference is the
/// constant `target`, or the table `reference` (`[xd, xd', xd'']` at each sample and at
/// `t_end`). Under the guard: the run's memory is checked against the budget before it
/// starts, Ctrl-C raises `KeyboardInterrupt`, a panic raises `RuntimeError`.
#[pyfunction]
#[pyo3(signature = (config, x0, t_end, target, reference, memory_budget=None))]
#[allow(clippy::needless_pass_by_value)]
fn digital_simulate<'py>(
    py: Python<'py>,
    config: Bound<'py, PyConfig>,
    x0: (f64, f64),
    t_end: f64,
    target: f64,
    reference: Option<PyReadonlyArray2<'py, f64>>,
    memory_budget: Option<BudgetArg>,
) -> PyResult<PyDigitalRun> {
    let cfg = config.get().config;
    let budget = budget(memory_budget)?;
    let x0 = Vector2::new(x0.0, x0.1);
    let run = match reference {
        None => guarded_run(py, &cfg, x0, t_end, &target, &budget)?,
        Some(r) => {
            let flat: Vec<f64> = r.as_array().iter().copied().collect();
            let table = Table::from_rows(&flat, r.shape()[1]).map_err(to_py)?;
            guarded_run(py, &cfg, x0, t_end, &table, &budget)?
        }
    };
    Ok(PyDigitalRun::new(run, config.unbind()))
}

/// The controller's decisions on a log (`smc_core::digital::law::Replay`), read-only arrays.
#[pyclass(frozen, get_all, module = "cruise_smc._core", name = "DigitalReplay")]
pub struct PyReplay {
    estimate: Py<PyArray1<f64>>,
    relay: Py<PyArray1<i8>>,
    u: Py<PyArray1<f64>>,
}

/// The sampled controller with gains `(b, alpha, beta)` replayed on the measured positions
/// `y` (one per period): speed estimates, relay signs and applied controls.
#[pyfunction]
#[pyo3(signature = (y, *, b, alpha, beta, period, observer, gain, delay, target, u_max=None))]
#[allow(clippy::too_many_arguments, clippy::needless_pass_by_value)]
fn digital_replay(
    py: Python<'_>,
    y: PyReadonlyArray1<'_, f64>,
    b: f64,
    alpha: f64,
    beta: f64,
    period: f64,
    observer: &str,
    gain: (f64, f64),
    delay: bool,
    target: f64,
    u_max: Option<f64>,
) -> PyResult<PyReplay> {
    let law = Law::new(b, alpha, beta, u_max).map_err(to_py)?;
    let observer = ObserverKind::from_name(observer).map_err(to_py)?;
    let y = values(&y);
    let r = py
        .detach(|| law::replay(&y, &law, observer, [gain.0, gain.1], period, delay, &target))
        .map_err(to_py)?;
    Ok(PyReplay {
        estimate: readonly(r.estimate.into_pyarray(py))?.unbind(),
        relay: readonly(r.relay.into_pyarray(py))?.unbind(),
        u: readonly(r.u.into_pyarray(py))?.unbind(),
    })
}

/// The discretised plant and its derivatives (`smc_core::digital::zoh::HeldResponse`):
/// states `x` `(n, 2)` and `dx` `(n, 2, 5)` with respect to `(b, alpha, d, x1_0, x2_0)`.
#[pyclass(
    frozen,
    get_all,
    module = "cruise_smc._core",
    name = "DigitalHeldResponse"
)]
pub struct PyHeldResponse {
    x: Py<PyArray2<f64>>,
    dx: Py<PyArray3<f64>>,
}

/// The plant `x2' = -b x2 + alpha s_k + d` under the held fractions `s`, from `x0`, exactly,
/// with its derivatives.
#[pyfunction]
#[allow(clippy::needless_pass_by_value)]
fn digital_held_response(
    py: Python<'_>,
    b: f64,
    alpha: f64,
    d: f64,
    x0: (f64, f64),
    s: PyReadonlyArray1<'_, f64>,
    period: f64,
) -> PyResult<PyHeldResponse> {
    let s = values(&s);
    let r = py
        .detach(|| zoh::held_response(b, alpha, d, [x0.0, x0.1], &s, period))
        .map_err(to_py)?;
    let n = r.x.len();
    let x = rows(r.x.into_iter(), n);
    let dx = Array3::from_shape_vec((n, 2, 5), r.dx.into_iter().flatten().flatten().collect())
        .expect("n x 2 x 5 buffer");
    Ok(PyHeldResponse {
        x: readonly(x.into_pyarray(py))?.unbind(),
        dx: readonly(dx.into_pyarray(py))?.unbind(),
    })
}

/// The energy-balance prediction of the sampled relay's ultimate bounds
/// (`smc_core::digital::SampledLaw`).
#[pyclass(
    frozen,
    get_all,
    module = "cruise_smc._core",
    name = "DigitalSampledLaw"
)]
pub struct PySampledLaw {
    position: f64,
    velocity: f64,
    switching_frequency: f64,
}

/// The ultimate bounds of the sampled relay for `b`, `alpha` and `period`.
#[pyfunction]
fn digital_sampled_law(b: f64, alpha: f64, period: f64) -> PyResult<PySampledLaw> {
    let l = SampledLaw::new(b, alpha, period).map_err(to_py)?;
    Ok(PySampledLaw {
        position: l.position,
        velocity: l.velocity,
        switching_frequency: l.switching_frequency,
    })
}

/// The poles of the observer: `continuous` (complex128, 1/s) and, with a period, `discrete`.
#[pyclass(
    frozen,
    get_all,
    module = "cruise_smc._core",
    name = "DigitalObserverPoles"
)]
pub struct PyObserverPoles {
    continuous: Py<PyArray1<Complex64>>,
    discrete: Option<Py<PyArray1<Complex64>>>,
}

fn complex(py: Python<'_>, p: &[Pole; 2]) -> PyResult<Py<PyArray1<Complex64>>> {
    let z = p.map(|(re, im)| Complex64::new(re, im));
    Ok(readonly(PyArray1::from_slice(py, &z))?.unbind())
}

/// The observer's poles; `b`, `gain` and `period` are checked by the core (unstable gains
/// are reported).
#[pyfunction]
#[pyo3(signature = (b, gain, period=None))]
fn digital_observer_poles(
    py: Python<'_>,
    b: f64,
    gain: (f64, f64),
    period: Option<f64>,
) -> PyResult<PyObserverPoles> {
    let (cont, disc) = observer::checked_poles(b, [gain.0, gain.1], period).map_err(to_py)?;
    Ok(PyObserverPoles {
        continuous: complex(py, &cont)?,
        discrete: disc.map(|d| complex(py, &d)).transpose()?,
    })
}

/// Checks the observer gain (stability), raising `ValueError` with the poles named.
#[pyfunction]
#[pyo3(signature = (b, gain, period=None))]
fn digital_check_gain(b: f64, gain: (f64, f64), period: Option<f64>) -> PyResult<()> {
    observer::check_gain(b, [gain.0, gain.1], period).map_err(to_py)
}

/// Checks a gain shared by runs with a drawn `b`: refused only when unstable at every
/// `b > 0`, the poles named at `b_typical`.
#[pyfunction]
fn digital_check_gain_for_any_b(gain: (f64, f64), b_typical: f64) -> PyResult<()> {
    observer::check_gain_for_any_b([gain.0, gain.1], b_typical).map_err(to_py)
}

/// The core's name tables: the metrics (the columns of a batch's output, in order), the
/// observers (by code) and the input columns of a batch.
#[pyclass(frozen, get_all, module = "cruise_smc._core", name = "DigitalNames")]
pub struct PyNames {
    metrics: Vec<&'static str>,
    observers: Vec<&'static str>,
    inputs: Vec<&'static str>,
}

/// The core's name tables of the digital implementation.
#[pyfunction]
fn digital_names() -> PyNames {
    PyNames {
        metrics: Metrics::NAMES.to_vec(),
        observers: ObserverKind::ALL.iter().map(|k| k.name()).collect(),
        inputs: DigitalInputs::NAMES.to_vec(),
    }
}

/// Runs samples `start .. start + len(status)` of the input columns (`inputs`: each name of
/// `digital_names().inputs` to a float64 array of length 1 or the batch size) into `metrics`
/// (`len(status) * 12`, row-major) and `status`, in parallel under the guard, with the
/// settings every row shares. Returns `(ran, interrupted)`: the ranges `(lo, hi)` of rows
/// that ran (the others are untouched) and whether Ctrl-C stopped the call (a partial result,
/// not an exception).
#[pyfunction]
#[pyo3(signature = (inputs, start, metrics, status, *, t_end, gain, u_max, max_samples, load_fraction, measure, window, band, flag_invalid, threads))]
#[allow(clippy::too_many_arguments, clippy::needless_pass_by_value)]
fn digital_run_batch(
    py: Python<'_>,
    inputs: HashMap<String, PyReadonlyArray1<'_, f64>>,
    start: usize,
    mut metrics: PyReadwriteArray1<'_, f64>,
    mut status: PyReadwriteArray1<'_, u8>,
    t_end: f64,
    gain: (f64, f64),
    u_max: Option<f64>,
    max_samples: u64,
    load_fraction: f64,
    measure: &str,
    window: f64,
    band: f64,
    flag_invalid: bool,
    threads: Option<usize>,
) -> PyResult<(Vec<(usize, usize)>, bool)> {
    let named = inputs
        .iter()
        .map(|(name, a)| Ok((name.as_str(), column(name, a)?)))
        .collect::<PyResult<Vec<(&str, Column<'_>)>>>()?;
    let inp = DigitalInputs::from_named(&named).map_err(to_py)?;
    let measured = Measured::from_name(measure).map_err(to_py)?;
    let shared = Shared::new(
        [gain.0, gain.1],
        u_max,
        max_samples,
        load_fraction,
        measured,
    )
    .map_err(to_py)?;
    let opts = DigitalOptions {
        shared,
        t_end,
        metrics: MetricOptions::new(window, band).map_err(to_py)?,
    };
    let metrics = metrics
        .as_slice_mut()
        .map_err(|_| bad_input("metrics", "the output must be contiguous"))?;
    let status = status
        .as_slice_mut()
        .map_err(|_| bad_input("status", "the output must be contiguous"))?;
    let on_invalid = if flag_invalid {
        OnInvalid::Flag
    } else {
        OnInvalid::Raise
    };
    let (ran, interrupted) = guard(py, |cancel| {
        smc_core::batch::with_threads(threads, || {
            run_into(&inp, start, &opts, metrics, status, on_invalid, cancel)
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

/// Adds the `digital_*` functions and classes to the native module.
pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(digital_sample_count, m)?)?;
    m.add_function(wrap_pyfunction!(digital_simulate, m)?)?;
    m.add_function(wrap_pyfunction!(digital_check_memory, m)?)?;
    m.add_function(wrap_pyfunction!(digital_observer_poles, m)?)?;
    m.add_function(wrap_pyfunction!(digital_check_gain, m)?)?;
    m.add_function(wrap_pyfunction!(digital_check_gain_for_any_b, m)?)?;
    m.add_function(wrap_pyfunction!(digital_replay, m)?)?;
    m.add_function(wrap_pyfunction!(digital_held_response, m)?)?;
    m.add_function(wrap_pyfunction!(digital_sampled_law, m)?)?;
    m.add_class::<PyConfig>()?;
    m.add_class::<PyDigitalRun>()?;
    m.add_class::<PyMetrics>()?;
    m.add_class::<PyReplay>()?;
    m.add_class::<PyHeldResponse>()?;
    m.add_class::<PySampledLaw>()?;
    m.add_class::<PyObserverPoles>()?;
    m.add_class::<PyNames>()?;
    // The ECP 220 of Examples 9-10 (`smc_core::ecp`) and the digital defaults.
    m.add("ECP_INERTIA", ecp::INERTIA)?;
    m.add("ECP_DAMPING", ecp::DAMPING)?;
    m.add("ECP_TORQUE", ecp::TORQUE)?;
    m.add("ECP_CRUISE_SPEED", ecp::CRUISE_SPEED)?;
    m.add("ECP_PERIOD", ecp::PERIOD)?;
    m.add("ECP_COUNTS_PER_REV", ecp::COUNTS_PER_REV)?;
    m.add(
        "ECP_OBSERVER_GAIN",
        (ecp::OBSERVER_GAIN[0], ecp::OBSERVER_GAIN[1]),
    )?;
    m.add("DIGITAL_DEFAULT_MAX_SAMPLES", DEFAULT_MAX_SAMPLES)?;
    m.add("DIGITAL_BYTES_PER_SAMPLE", BYTES_PER_SAMPLE)?;
    m.add("DIGITAL_ARRAY_BYTES_PER_SAMPLE", ARRAY_BYTES_PER_SAMPLE)?;
    m.add_function(wrap_pyfunction!(digital_names, m)?)?;
    m.add_function(wrap_pyfunction!(digital_run_batch, m)?)?;
    Ok(())
}

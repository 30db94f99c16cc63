//! Bindings of `smc_core::digital`: the sampled-data loop and the run object that holds its
//! result (`DigitalRun`: lazy read-only arrays, dense evaluation, metrics, pickling), observer
//! poles, the parallel batch and the ECP 220 constants. Converts and releases the GIL; decides
//! nothing.

use crate::arrays::{lazy, lazy_opt};
use crate::guard::guard;
use crate::{BudgetArg, budget, column};
use nalgebra::Vector2;
use numpy::ndarray::Array2;
use numpy::{
    IntoPyArray, PyArray1, PyArray2, PyReadonlyArray1, PyReadonlyArray2, PyReadwriteArray1,
};
use pyo3::exceptions::{PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use pyo3::sync::PyOnceLock;
use pyo3::types::{PyBytes, PyTuple};
use smc_core::batch::OnInvalid;
use smc_core::digital::batch::{DigitalInputs, DigitalOptions, run_into_until};
use smc_core::digital::observer::{self, ObserverKind, Pole};
use smc_core::digital::sampled::{
    self, BYTES_PER_SAMPLE, Config, DEFAULT_MAX_SAMPLES, DigitalRun, SampledReference, Table,
    sample_count,
};
use smc_core::digital::{Backlash, Measured, MetricOptions, Metrics};
use smc_core::{Axis, CoreError, ecp};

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

/// The worst-case bytes of a stored run of these settings over `[0, t_end]` (`table`: with a
/// tabulated reference), checked against the memory budget (`ValueError` naming `t_end,
/// period`, the bytes needed and the budget).
#[pyfunction]
#[pyo3(signature = (params, t_end, settings, table, memory_budget=None))]
#[allow(clippy::needless_pass_by_value)]
fn digital_check_memory(
    params: Params,
    t_end: f64,
    settings: Settings,
    table: bool,
    memory_budget: Option<BudgetArg>,
) -> PyResult<u128> {
    let cfg = config(params, &settings)?;
    sampled::check_memory(&cfg, t_end, table, &budget(memory_budget)?).map_err(to_py)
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
    if short {
        sampled::check_memory(cfg, t_end, reference.tabulated(), budget).map_err(to_py)?;
        return crate::guard::quick(py, || sampled::simulate(cfg, x0, t_end, reference))?
            .map_err(to_py);
    }
    // Checked and allocated here, run on the guard's worker (see `sampled::Pending`).
    let pending = sampled::Pending::new(cfg, x0, t_end, reference, Some(budget)).map_err(to_py)?;
    let run = guard(py, |cancel| pending.run_until(reference, cancel))?
        .or_raise()?
        .map_err(to_py)?;
    // Cancelled only when a signal handler raised, which `or_raise` raised above.
    run.ok_or_else(|| PyRuntimeError::new_err("internal error: a run was cancelled unasked"))
}

/// Runs the sampled loop from the absolute state `x0`; the reference is the constant
/// `target`, or the table `reference` (`[xd, xd', xd'']` at each sample and at `t_end`).
/// Under the guard: the run's memory is checked against the budget before it starts, Ctrl-C
/// raises `KeyboardInterrupt`, a panic raises `RuntimeError`.
#[pyfunction]
#[pyo3(signature = (params, x0, t_end, settings, target, reference, memory_budget=None))]
#[allow(clippy::needless_pass_by_value, clippy::too_many_arguments)]
fn digital_simulate<'py>(
    py: Python<'py>,
    params: Params,
    x0: (f64, f64),
    t_end: f64,
    settings: Settings,
    target: f64,
    reference: Option<PyReadonlyArray2<'py, f64>>,
    memory_budget: Option<BudgetArg>,
) -> PyResult<PyDigitalRun> {
    let cfg = config(params, &settings)?;
    let budget = budget(memory_budget)?;
    let x0 = Vector2::new(x0.0, x0.1);
    let run = match reference {
        None => guarded_run(py, &cfg, x0, t_end, &target, &budget)?,
        Some(r) => {
            let r = r.as_array();
            if r.ncols() != 3 {
                return Err(PyValueError::new_err(
                    "invalid input reference: must have shape (n + 1, 3)",
                ));
            }
            let table = Table::new(r.rows().into_iter().map(|v| [v[0], v[1], v[2]]).collect())
                .map_err(to_py)?;
            guarded_run(py, &cfg, x0, t_end, &table, &budget)?
        }
    };
    Ok(PyDigitalRun::new(run))
}

/// One sampled run as the core holds it (`smc_core::digital::DigitalRun`). Its arrays are
/// made on first access (one copy each, read-only); `sample` and `metrics` are evaluated by
/// the core on the held run; it pickles as the core's validated byte format.
#[pyclass(frozen, module = "cruise_smc._core", name = "DigitalRun")]
pub struct PyDigitalRun {
    run: DigitalRun,
    t: PyOnceLock<Py<PyArray1<f64>>>,
    x: PyOnceLock<Py<PyArray2<f64>>>,
    y: PyOnceLock<Py<PyArray1<f64>>>,
    estimate: PyOnceLock<Py<PyArray2<f64>>>,
    u: PyOnceLock<Py<PyArray1<f64>>>,
    relay: PyOnceLock<Py<PyArray1<i8>>>,
    reference: PyOnceLock<Py<PyArray2<f64>>>,
    envelope: PyOnceLock<Py<PyArray2<f64>>>,
    x_end: PyOnceLock<Py<PyArray1<f64>>>,
    other: PyOnceLock<Option<Py<PyArray2<f64>>>>,
    other_end: PyOnceLock<Option<Py<PyArray1<f64>>>>,
    e: PyOnceLock<Py<PyArray2<f64>>>,
}

impl PyDigitalRun {
    fn new(run: DigitalRun) -> Self {
        Self {
            run,
            t: PyOnceLock::new(),
            x: PyOnceLock::new(),
            y: PyOnceLock::new(),
            estimate: PyOnceLock::new(),
            u: PyOnceLock::new(),
            relay: PyOnceLock::new(),
            reference: PyOnceLock::new(),
            envelope: PyOnceLock::new(),
            x_end: PyOnceLock::new(),
            other: PyOnceLock::new(),
            other_end: PyOnceLock::new(),
            e: PyOnceLock::new(),
        }
    }
}

#[pymethods]
impl PyDigitalRun {
    /// Sampling instants `(n,)`.
    #[getter]
    fn t<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray1<f64>>> {
        lazy(py, &self.t, || PyArray1::from_slice(py, &self.run.t))
    }

    /// True states `(n, 2)`.
    #[getter]
    fn x<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        lazy(py, &self.x, || vec2(&self.run.x).into_pyarray(py))
    }

    /// Measured positions `(n,)`.
    #[getter]
    fn y<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray1<f64>>> {
        lazy(py, &self.y, || PyArray1::from_slice(py, &self.run.y))
    }

    /// `(position, speed)` used by the controller `(n, 2)`.
    #[getter]
    fn estimate<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        lazy(py, &self.estimate, || {
            vec2(&self.run.estimate).into_pyarray(py)
        })
    }

    /// Held controls `(n,)`.
    #[getter]
    fn u<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray1<f64>>> {
        lazy(py, &self.u, || PyArray1::from_slice(py, &self.run.u))
    }

    /// Relay signs `(n,)`, int8.
    #[getter]
    fn relay<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray1<i8>>> {
        lazy(py, &self.relay, || {
            PyArray1::from_slice(py, &self.run.relay)
        })
    }

    /// `(xd, xd', xd'')` at the samples and at `t_end`, `(n + 1, 3)`.
    #[getter]
    fn reference<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let r = &self.run.reference;
        lazy(py, &self.reference, || {
            rows(r.iter().copied(), r.len()).into_pyarray(py)
        })
    }

    /// Per-period `(min x1, max x1, min x2, max x2)`, `(n, 4)`.
    #[getter]
    fn envelope<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let v = &self.run.envelope;
        lazy(py, &self.envelope, || {
            rows(v.iter().copied(), v.len()).into_pyarray(py)
        })
    }

    /// State at `t_end`, `(2,)`.
    #[getter]
    fn x_end<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let x = self.run.x_end;
        lazy(py, &self.x_end, || PyArray1::from_slice(py, &[x[0], x[1]]))
    }

    /// With backlash, the other body's states `(n, 2)`; `None` otherwise.
    #[getter]
    fn other<'py>(&self, py: Python<'py>) -> PyResult<Option<Bound<'py, PyArray2<f64>>>> {
        let run = &self.run;
        lazy_opt(py, &self.other, || {
            run.other_end.map(|_| vec2(&run.other).into_pyarray(py))
        })
    }

    /// With backlash, the other body's state at `t_end` `(2,)`; `None` otherwise.
    #[getter]
    fn other_end<'py>(&self, py: Python<'py>) -> PyResult<Option<Bound<'py, PyArray1<f64>>>> {
        let end = self.run.other_end;
        lazy_opt(py, &self.other_end, || {
            end.map(|e| PyArray1::from_slice(py, &[e[0], e[1]]))
        })
    }

    /// Errors `x - (xd, xd')` at the samples, `(n, 2)`.
    #[getter]
    fn e<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let run = &self.run;
        lazy(py, &self.e, || {
            let e = run
                .x
                .iter()
                .zip(&run.reference)
                .map(|(x, r)| [x[0] - r[0], x[1] - r[1]]);
            rows(e, run.x.len()).into_pyarray(py)
        })
    }

    /// Horizon, s.
    #[getter]
    fn t_end(&self) -> f64 {
        self.run.t_end
    }

    /// The constant target, or `None` for a moving reference.
    #[getter]
    fn target(&self) -> Option<f64> {
        self.run.target
    }

    /// Bytes the held run takes (its buffers and inline size; the arrays made from it are
    /// not counted).
    #[getter]
    fn nbytes(&self) -> usize {
        self.run.heap_bytes()
    }

    fn __len__(&self) -> usize {
        self.run.len()
    }

    /// Exact states `(m, 2)` at `times` (1-D float64), evaluated on the held run.
    #[allow(clippy::needless_pass_by_value)]
    fn sample<'py>(
        &self,
        py: Python<'py>,
        times: PyReadonlyArray1<'py, f64>,
    ) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let owned;
        let times = if let Ok(s) = times.as_slice() {
            s
        } else {
            owned = times.as_array().to_vec();
            &owned
        };
        let run = &self.run;
        let out = py.detach(|| run.states_at(times)).map_err(to_py)?;
        Ok(vec2(&out).into_pyarray(py))
    }

    /// The metrics `[(name, value)]` (order of `digital_names()[0]`) of the held run.
    fn metrics(&self, window: f64, band: f64) -> PyResult<Vec<(&'static str, f64)>> {
        let opts = MetricOptions::new(window, band).map_err(to_py)?;
        let m = Metrics::compute(&self.run, &opts).to_array();
        Ok(Metrics::NAMES.into_iter().zip(m).collect())
    }

    /// Raises `ValueError` unless `params`, `settings` and `target` (`None`: a moving
    /// reference) are this run's.
    #[pyo3(signature = (params, settings, target))]
    #[allow(clippy::needless_pass_by_value)]
    fn check_settings(
        &self,
        params: Params,
        settings: Settings,
        target: Option<f64>,
    ) -> PyResult<()> {
        let cfg = config(params, &settings)?;
        self.run.check_config(&cfg, target).map_err(to_py)
    }

    /// The run in the core's byte format.
    fn to_bytes<'py>(&self, py: Python<'py>) -> Bound<'py, PyBytes> {
        PyBytes::new(py, &self.run.to_bytes())
    }

    /// A run from the core's byte format, validated (`ValueError` naming what is wrong).
    #[classmethod]
    fn from_bytes(
        _cls: &Bound<'_, pyo3::types::PyType>,
        py: Python<'_>,
        data: &[u8],
    ) -> PyResult<Self> {
        let run = py.detach(|| DigitalRun::from_bytes(data)).map_err(to_py)?;
        Ok(Self::new(run))
    }

    fn __reduce__<'py>(slf: &Bound<'py, Self>) -> PyResult<Bound<'py, PyTuple>> {
        let py = slf.py();
        let ctor = slf.get_type().getattr("from_bytes")?;
        let data = slf.get().to_bytes(py);
        PyTuple::new(py, [ctor, PyTuple::new(py, [data])?.into_any()])
    }

    fn __eq__(&self, other: &Bound<'_, PyAny>) -> bool {
        other.cast::<Self>().is_ok_and(|o| o.get().run == self.run)
    }

    fn __repr__(&self) -> String {
        format!(
            "DigitalRun(samples={}, period={}, t_end={})",
            self.run.len(),
            self.run.config.period,
            self.run.t_end
        )
    }
}

/// `(continuous poles, discrete poles or None)` of the observer, each `[(re, im), (re, im)]`;
/// `b`, `gain` and `period` are checked by the core (unstable gains are reported).
#[pyfunction]
#[pyo3(signature = (b, gain, period=None))]
fn digital_observer_poles(
    b: f64,
    gain: (f64, f64),
    period: Option<f64>,
) -> PyResult<(Vec<Pole>, Option<Vec<Pole>>)> {
    let (cont, disc) = observer::checked_poles(b, [gain.0, gain.1], period).map_err(to_py)?;
    Ok((cont.to_vec(), disc.map(|d| d.to_vec())))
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

/// Names of the metrics (the columns of a batch's output) and of the observers, by code.
#[pyfunction]
fn digital_names() -> (Vec<&'static str>, Vec<&'static str>) {
    (
        Metrics::NAMES.to_vec(),
        ObserverKind::ALL.iter().map(|k| k.name()).collect(),
    )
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
/// row-major) and `status`, in parallel under the guard. Returns `(ran, interrupted)`: the
/// ranges `(lo, hi)` of rows that ran (the others are untouched) and whether Ctrl-C stopped
/// the call (a partial result, not an exception).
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
) -> PyResult<(Vec<(usize, usize)>, bool)> {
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
    let (ran, interrupted) = guard(py, |cancel| {
        smc_core::batch::with_threads(threads, || {
            run_into_until(&inp, start, &opts, metrics, status, on_invalid, cancel)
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

/// Input column names of `digital_run_batch`.
#[pyfunction]
fn digital_input_names() -> Vec<&'static str> {
    INPUTS.to_vec()
}

/// Adds the `digital_*` functions to the native module.
pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(digital_sample_count, m)?)?;
    m.add_function(wrap_pyfunction!(digital_simulate, m)?)?;
    m.add_function(wrap_pyfunction!(digital_check_memory, m)?)?;
    m.add_function(wrap_pyfunction!(digital_observer_poles, m)?)?;
    m.add_function(wrap_pyfunction!(digital_check_gain, m)?)?;
    m.add_function(wrap_pyfunction!(digital_check_gain_for_any_b, m)?)?;
    m.add_class::<PyDigitalRun>()?;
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
    m.add_function(wrap_pyfunction!(digital_names, m)?)?;
    m.add_function(wrap_pyfunction!(digital_run_batch, m)?)?;
    m.add_function(wrap_pyfunction!(digital_input_names, m)?)?;
    Ok(())
}

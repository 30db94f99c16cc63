//! Bindings of `smc_core::robot`: the model classes ([`models`]), and the run: converts
//! references, disturbances and numpy arrays, checks the run's worst-case memory against the
//! budget (the core's rule), runs the n-DOF integrator under the guard
//! ([`mod@crate::guard`]: GIL released, Ctrl-C cancels the run, a panic becomes a
//! `RuntimeError`) and returns the run as a [`RobotRun`] object holding the core's columns,
//! whose arrays are made once, on first access, read-only. Python-defined models, references
//! and disturbances re-acquire the GIL for each call from the guard's worker (the slower
//! path).

mod models;

use crate::arrays::{lazy, lazy_try};
use crate::to_py;
use models::{ModelArg, callback_error, vector_into};
use nalgebra::DVector;
use numpy::ndarray::Array2;
use numpy::{Element, IntoPyArray, PyArray1, PyArray2, PyReadonlyArray1, PyReadonlyArray2};
use pyo3::exceptions::PyRuntimeError;
use pyo3::prelude::*;
use pyo3::sync::PyOnceLock;
use pyo3::types::PyTuple;
use smc_core::robot::{
    AxisReference, ClosedLoop, Columns, Disturbance, Kind, PerAxis, Profile, RobotOptions, Table,
    check_memory, simulate,
};
use smc_core::tracking::Reference;
use smc_core::{Axis, CoreError, Mode};
use std::sync::{Arc, Mutex};

use crate::guard::guard;
use crate::{BudgetArg, budget};

/// The first exception raised by a reference callable, with its axis.
type FirstError = Arc<Mutex<Option<(usize, PyErr)>>>;

/// A reference given by a Python callable `f(t) -> (xd, xd', xd'')`, cached per time.
struct PyReference {
    f: Py<PyAny>,
    axis: usize,
    cache: Mutex<Option<(f64, [f64; 3])>>,
    error: FirstError,
}

impl PyReference {
    /// The three values at `t`; NaN if the callable fails (the core then stops on non-finite
    /// references; the first exception is kept in `error` and reported by `robot_simulate`).
    fn values(&self, t: f64) -> [f64; 3] {
        if let Ok(guard) = self.cache.lock()
            && let Some((tc, v)) = *guard
            && tc.to_bits() == t.to_bits()
        {
            return v;
        }
        let v = Python::attach(|py| {
            self.f
                .bind(py)
                .call1((t,))
                .and_then(|r| r.extract::<(f64, f64, f64)>())
                .map_or_else(
                    |e| {
                        if let Ok(mut first) = self.error.lock()
                            && first.is_none()
                        {
                            *first = Some((self.axis, e));
                        }
                        [f64::NAN; 3]
                    },
                    |(a, b, c)| [a, b, c],
                )
        });
        if let Ok(mut guard) = self.cache.lock() {
            *guard = Some((t, v));
        }
        v
    }
}

impl Reference for PyReference {
    fn position(&self, t: f64) -> f64 {
        self.values(t)[0]
    }
    fn velocity(&self, t: f64) -> f64 {
        self.values(t)[1]
    }
    fn acceleration(&self, t: f64) -> f64 {
        self.values(t)[2]
    }
}

/// A disturbance given by a Python callable `d(t) -> float64 array (n,)`.
struct PyDisturbance {
    f: Py<PyAny>,
    breakpoints: Vec<f64>,
}

impl Disturbance for PyDisturbance {
    fn force(&self, t: f64) -> Result<DVector<f64>, CoreError> {
        let mut out = DVector::zeros(0);
        self.force_into(t, &mut out)?;
        Ok(out)
    }
    fn force_into(&self, t: f64, out: &mut DVector<f64>) -> Result<(), CoreError> {
        Python::attach(|py| {
            let r = self
                .f
                .bind(py)
                .call1((t,))
                .map_err(|e| callback_error("disturbance", &e))?;
            vector_into("disturbance", &r, out)
        })
    }
    fn breakpoints(&self) -> Vec<f64> {
        self.breakpoints.clone()
    }
}

/// Per-axis reference: a float target or a callable `f(t) -> (xd, xd', xd'')`.
#[derive(FromPyObject)]
enum RefSpec {
    Target(f64),
    Callable(Py<PyAny>),
}

/// One coordinate's disturbance profile (`smc_core::robot::Profile`), built by its named
/// constructors.
#[pyclass(frozen, module = "cruise_smc._core", name = "Profile")]
pub struct PyProfile {
    profile: Profile,
}

#[pymethods]
impl PyProfile {
    /// `d(t) = value`.
    #[staticmethod]
    fn constant(value: f64) -> Self {
        Self {
            profile: Profile::Constant(value),
        }
    }

    /// `d(t) = before` for `t < time` (s), `after` from `time` on.
    #[staticmethod]
    fn step(time: f64, before: f64, after: f64) -> Self {
        Self {
            profile: Profile::Step {
                time,
                before,
                after,
            },
        }
    }

    /// `d(t) = offset + amplitude sin(omega t + phase)` (omega in rad/s, phase in rad).
    #[staticmethod]
    fn sinusoid(amplitude: f64, omega: f64, phase: f64, offset: f64) -> Self {
        Self {
            profile: Profile::Sinusoid {
                amplitude,
                omega,
                phase,
                offset,
            },
        }
    }

    /// The constructor and its arguments (`Profile.step`, `(time, before, after)`, ...).
    fn __reduce__<'py>(slf: &Bound<'py, Self>) -> PyResult<(Bound<'py, PyAny>, Py<PyTuple>)> {
        let py = slf.py();
        let cls = slf.get_type();
        let (name, args) = match slf.get().profile {
            Profile::Constant(v) => ("constant", PyTuple::new(py, [v])?),
            Profile::Step {
                time,
                before,
                after,
            } => ("step", PyTuple::new(py, [time, before, after])?),
            Profile::Sinusoid {
                amplitude,
                omega,
                phase,
                offset,
            } => (
                "sinusoid",
                PyTuple::new(py, [amplitude, omega, phase, offset])?,
            ),
        };
        Ok((cls.getattr(name)?, args.unbind()))
    }

    /// The constant value of a constant profile, else `None`.
    #[getter]
    fn constant_value(&self) -> Option<f64> {
        match self.profile {
            Profile::Constant(v) => Some(v),
            _ => None,
        }
    }

    fn __repr__(&self) -> String {
        format!("Profile({:?})", self.profile)
    }
}

/// Disturbance: one profile per coordinate, or a callable with its jump times.
#[derive(FromPyObject)]
enum DistSpec {
    Profiles(Vec<Py<PyProfile>>),
    Callable((Py<PyAny>, Vec<f64>)),
}

/// Runs the n-DOF closed loop (see `smc_core::robot`) of the model objects `plant` and
/// `nominal` (the core decides whether the nominal model is the plant, a perfect model:
/// `smc_core::robot::same_model`); `axes` are `(b, alpha, beta)` per axis, `q0`, `dq0`
/// absolute, `samples` the output times. Refuses (`ValueError`) a run whose
/// worst-case memory exceeds the budget before it starts; raises `KeyboardInterrupt` on
/// Ctrl-C (the partial run is dropped).
#[pyfunction]
#[pyo3(signature = (plant, nominal, axes, references, disturbance, q0, dq0, t_end, rtol, atol, max_events, max_steps, samples, rest_fraction, memory_budget=None))]
#[allow(clippy::too_many_arguments, clippy::needless_pass_by_value)]
fn robot_simulate<'py>(
    py: Python<'py>,
    plant: ModelArg<'py>,
    nominal: ModelArg<'py>,
    axes: Vec<(f64, f64, f64)>,
    references: Vec<RefSpec>,
    disturbance: Option<DistSpec>,
    q0: PyReadonlyArray1<'py, f64>,
    dq0: PyReadonlyArray1<'py, f64>,
    t_end: f64,
    rtol: f64,
    atol: f64,
    max_events: u64,
    max_steps: u64,
    samples: PyReadonlyArray1<'py, f64>,
    rest_fraction: f64,
    memory_budget: Option<BudgetArg>,
) -> PyResult<RobotRun> {
    let inputs = Inputs {
        plant,
        nominal,
        axes,
        references,
        disturbance,
        q0,
        dq0,
        t_end,
        rtol,
        atol,
        max_events,
        max_steps,
        samples,
        rest_fraction,
    };
    Ok(RobotRun::new(inputs.run(py, memory_budget)?))
}

/// Checks that `run` is the run of these inputs (the arguments of `robot_simulate`): simulates
/// it again from them (within the memory budget, and within the bounds the core derives from
/// the run: `smc_core::robot::Columns::replay_bounds`) and has the core compare the columns
/// bit for bit (`smc_core::robot::Columns::check_replay`: `ValueError` naming the first
/// column and row that differ). The load of a pickled run.
#[pyfunction]
#[pyo3(signature = (run, plant, nominal, axes, references, disturbance, q0, dq0, t_end, rtol, atol, max_events, max_steps, samples, rest_fraction, memory_budget=None))]
#[allow(clippy::too_many_arguments, clippy::needless_pass_by_value)]
fn robot_replay<'py>(
    py: Python<'py>,
    run: PyRef<'py, RobotRun>,
    plant: ModelArg<'py>,
    nominal: ModelArg<'py>,
    axes: Vec<(f64, f64, f64)>,
    references: Vec<RefSpec>,
    disturbance: Option<DistSpec>,
    q0: PyReadonlyArray1<'py, f64>,
    dq0: PyReadonlyArray1<'py, f64>,
    t_end: f64,
    rtol: f64,
    atol: f64,
    max_events: u64,
    max_steps: u64,
    samples: PyReadonlyArray1<'py, f64>,
    rest_fraction: f64,
    memory_budget: Option<BudgetArg>,
) -> PyResult<()> {
    let (max_events, max_steps) = run.columns.replay_bounds(max_events, max_steps);
    let inputs = Inputs {
        plant,
        nominal,
        axes,
        references,
        disturbance,
        q0,
        dq0,
        t_end,
        rtol,
        atol,
        max_events,
        max_steps,
        samples,
        rest_fraction,
    };
    let replay = inputs.run(py, memory_budget)?;
    run.columns.check_replay(&replay).map_err(to_py)
}

/// The arguments of one robot run, converted from Python.
struct Inputs<'py> {
    plant: ModelArg<'py>,
    nominal: ModelArg<'py>,
    axes: Vec<(f64, f64, f64)>,
    references: Vec<RefSpec>,
    disturbance: Option<DistSpec>,
    q0: PyReadonlyArray1<'py, f64>,
    dq0: PyReadonlyArray1<'py, f64>,
    t_end: f64,
    rtol: f64,
    atol: f64,
    max_events: u64,
    max_steps: u64,
    samples: PyReadonlyArray1<'py, f64>,
    rest_fraction: f64,
}

impl Inputs<'_> {
    /// Builds the closed loop and the options (the core's checks), checks the worst-case
    /// memory against the budget, and runs the integrator under the guard; the run's columns.
    fn run(self, py: Python<'_>, memory_budget: Option<BudgetArg>) -> PyResult<Columns> {
        let axes = self
            .axes
            .into_iter()
            .map(|(b, alpha, beta)| Axis::new(b, alpha, beta, 0.0))
            .collect::<Result<Vec<_>, _>>()
            .map_err(to_py)?;
        let reference_error: FirstError = Arc::new(Mutex::new(None));
        let references = build_references(self.references, &reference_error);
        let dist = build_disturbance(self.disturbance)?;
        let lp = ClosedLoop::new(
            self.plant.model(),
            self.nominal.model(),
            axes,
            references,
            dist.as_deref(),
        )
        .map_err(to_py)?;
        let samples = &self.samples;
        // Before any array is copied: the samples alone may be above the budget.
        check_memory(
            lp.dof(),
            self.max_events,
            samples.len()?,
            &budget(memory_budget)?,
        )
        .map_err(to_py)?;
        let opts = RobotOptions::new(
            self.t_end,
            self.rtol,
            self.atol,
            self.max_events,
            self.max_steps,
            samples.as_array().to_vec(),
        )
        .and_then(|o| o.with_rest_fraction(self.rest_fraction))
        .map_err(to_py)?;
        let (q0, dq0) = (&self.q0, &self.dq0);
        let q0 = DVector::from_iterator(q0.len()?, q0.as_array().iter().copied());
        let dq0 = DVector::from_iterator(dq0.len()?, dq0.as_array().iter().copied());
        // The run and its conversion to columns, without the GIL (Python callables re-acquire
        // it per call); Ctrl-C raises `KeyboardInterrupt` here.
        let result = guard(py, |cancel| {
            simulate(&lp, &q0, &dq0, &opts, cancel).map(|run| run.to_columns())
        })?
        .or_raise()?;
        reference_raised(py, &reference_error)?;
        result.map_err(to_py)
    }
}

/// The worst-case bytes of a robot run of `dof` degrees of freedom, up to `max_events` events
/// and `samples` output samples (`smc_core::robot::check_memory`), checked against the budget
/// before the samples are made; returns the bytes.
#[pyfunction]
#[pyo3(signature = (dof, max_events, samples, memory_budget=None))]
fn robot_check_memory(
    dof: usize,
    max_events: u64,
    samples: usize,
    memory_budget: Option<BudgetArg>,
) -> PyResult<u128> {
    check_memory(dof, max_events, samples, &budget(memory_budget)?).map_err(to_py)
}

/// The references of the axes (a Python callable records its first error in `error`).
fn build_references(references: Vec<RefSpec>, error: &FirstError) -> Vec<AxisReference> {
    references
        .into_iter()
        .enumerate()
        .map(|(axis, r)| match r {
            RefSpec::Target(x) => Box::new(x) as AxisReference,
            RefSpec::Callable(f) => Box::new(PyReference {
                f,
                axis,
                cache: Mutex::new(None),
                error: Arc::clone(error),
            }),
        })
        .collect()
}

/// The disturbance of a spec: per-axis profiles or a Python callable with its jumps.
fn build_disturbance(spec: Option<DistSpec>) -> PyResult<Option<Box<dyn Disturbance>>> {
    Ok(match spec {
        None => None,
        Some(DistSpec::Profiles(p)) => Some(Box::new(
            PerAxis::new(p.iter().map(|p| p.get().profile).collect()).map_err(to_py)?,
        )),
        Some(DistSpec::Callable((f, breakpoints))) => {
            Some(Box::new(PyDisturbance { f, breakpoints }))
        }
    })
}

/// The `ValueError` (caused by the Python exception) of a reference callable that raised
/// during the run, if one did.
fn reference_raised(py: Python<'_>, error: &FirstError) -> PyResult<()> {
    let first = error.lock().ok().and_then(|mut e| e.take());
    if let Some((axis, err)) = first {
        let e = to_py(CoreError::InvalidInput {
            name: "references",
            rule: format!("the Python callable of axis {axis} raised {err}"),
        });
        e.set_cause(py, Some(err));
        return Err(e);
    }
    Ok(())
}

/// A finished robot run: holds the core's columns (`smc_core::robot::Columns`, validated when
/// built from arrays) and makes each numpy array once, on first access, as a read-only copy.
#[pyclass(frozen, module = "cruise_smc._core")]
pub struct RobotRun {
    columns: Columns,
    t: PyOnceLock<Py<PyArray1<f64>>>,
    q: PyOnceLock<Py<PyArray2<f64>>>,
    dq: PyOnceLock<Py<PyArray2<f64>>>,
    tau: PyOnceLock<Py<PyArray2<f64>>>,
    u: PyOnceLock<Py<PyArray2<f64>>>,
    sigma: PyOnceLock<Py<PyArray2<f64>>>,
    mode_code: PyOnceLock<Py<PyArray2<u8>>>,
    event_t: PyOnceLock<Py<PyArray1<f64>>>,
    event_axis: PyOnceLock<Py<PyArray1<i64>>>,
    event_kind_code: PyOnceLock<Py<PyArray1<u8>>>,
    event_q: PyOnceLock<Py<PyArray2<f64>>>,
    event_dq: PyOnceLock<Py<PyArray2<f64>>>,
    event_mode_code: PyOnceLock<Py<PyArray2<u8>>>,
}

/// A 1-D copy of `data` (made read-only by `lazy`).
fn vector_array<'py, T: Element + Copy>(py: Python<'py>, data: &[T]) -> Bound<'py, PyArray1<T>> {
    PyArray1::from_slice(py, data)
}

/// A 2-D copy of a table (made read-only by `lazy_try`).
fn table_array<'py, T: Element + Copy>(
    py: Python<'py>,
    table: &Table<T>,
) -> PyResult<Bound<'py, PyArray2<T>>> {
    let rows = table.data.len().checked_div(table.cols).unwrap_or(0);
    let a = Array2::from_shape_vec((rows, table.cols), table.data.clone())
        .map_err(|e| PyRuntimeError::new_err(format!("internal error: {e}")))?
        .into_pyarray(py);
    Ok(a)
}

fn table_from<T: Element + Copy>(a: &PyReadonlyArray2<'_, T>) -> Table<T> {
    Table {
        cols: a.as_array().ncols(),
        data: a.as_array().iter().copied().collect(),
    }
}

impl RobotRun {
    fn new(columns: Columns) -> Self {
        Self {
            columns,
            t: PyOnceLock::new(),
            q: PyOnceLock::new(),
            dq: PyOnceLock::new(),
            tau: PyOnceLock::new(),
            u: PyOnceLock::new(),
            sigma: PyOnceLock::new(),
            mode_code: PyOnceLock::new(),
            event_t: PyOnceLock::new(),
            event_axis: PyOnceLock::new(),
            event_kind_code: PyOnceLock::new(),
            event_q: PyOnceLock::new(),
            event_dq: PyOnceLock::new(),
            event_mode_code: PyOnceLock::new(),
        }
    }
}

#[pymethods]
impl RobotRun {
    /// Rebuilds a run from its arrays, each argument by name or in the order of `__reduce__`
    /// (the pickle path: the type and these arguments); the core validates them.
    #[new]
    #[pyo3(signature = (t, q, dq, tau, u, sigma, mode_code, event_t, event_axis, event_kind_code, event_q, event_dq, event_mode_code, steps))]
    #[allow(clippy::too_many_arguments, clippy::needless_pass_by_value)]
    fn py_new(
        t: PyReadonlyArray1<'_, f64>,
        q: PyReadonlyArray2<'_, f64>,
        dq: PyReadonlyArray2<'_, f64>,
        tau: PyReadonlyArray2<'_, f64>,
        u: PyReadonlyArray2<'_, f64>,
        sigma: PyReadonlyArray2<'_, f64>,
        mode_code: PyReadonlyArray2<'_, u8>,
        event_t: PyReadonlyArray1<'_, f64>,
        event_axis: PyReadonlyArray1<'_, i64>,
        event_kind_code: PyReadonlyArray1<'_, u8>,
        event_q: PyReadonlyArray2<'_, f64>,
        event_dq: PyReadonlyArray2<'_, f64>,
        event_mode_code: PyReadonlyArray2<'_, u8>,
        steps: u64,
    ) -> PyResult<Self> {
        let columns = Columns {
            sample_t: t.as_array().to_vec(),
            sample_q: table_from(&q),
            sample_dq: table_from(&dq),
            sample_tau: table_from(&tau),
            sample_u: table_from(&u),
            sample_sigma: table_from(&sigma),
            sample_mode: table_from(&mode_code),
            event_t: event_t.as_array().to_vec(),
            event_axis: event_axis.as_array().to_vec(),
            event_kind: event_kind_code.as_array().to_vec(),
            event_q: table_from(&event_q),
            event_dq: table_from(&event_dq),
            event_mode: table_from(&event_mode_code),
            steps,
        };
        columns.validate().map_err(to_py)?;
        Ok(Self::new(columns))
    }

    /// Sample times, s, (m,).
    #[getter]
    fn t<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray1<f64>>> {
        lazy(py, &self.t, || vector_array(py, &self.columns.sample_t))
    }

    /// Positions at the samples, (m, n).
    #[getter]
    fn q<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        lazy_try(py, &self.q, || table_array(py, &self.columns.sample_q))
    }

    /// Velocities at the samples, (m, n).
    #[getter]
    fn dq<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        lazy_try(py, &self.dq, || table_array(py, &self.columns.sample_dq))
    }

    /// Applied generalized forces at the samples, (m, n).
    #[getter]
    fn tau<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        lazy_try(py, &self.tau, || table_array(py, &self.columns.sample_tau))
    }

    /// Axis commands at the samples, (m, n).
    #[getter]
    fn u<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        lazy_try(py, &self.u, || table_array(py, &self.columns.sample_u))
    }

    /// `sigma` at the samples, (m, n).
    #[getter]
    fn sigma<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        lazy_try(py, &self.sigma, || {
            table_array(py, &self.columns.sample_sigma)
        })
    }

    /// Mode codes at the samples, (m, n) uint8.
    #[getter]
    fn mode_code<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<u8>>> {
        lazy_try(py, &self.mode_code, || {
            table_array(py, &self.columns.sample_mode)
        })
    }

    /// Event times, s, (k,).
    #[getter]
    fn event_t<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray1<f64>>> {
        lazy(py, &self.event_t, || {
            vector_array(py, &self.columns.event_t)
        })
    }

    /// Axis of each event (-1: none), (k,) int64.
    #[getter]
    fn event_axis<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray1<i64>>> {
        lazy(py, &self.event_axis, || {
            vector_array(py, &self.columns.event_axis)
        })
    }

    /// Kind codes of the events, (k,) uint8.
    #[getter]
    fn event_kind_code<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray1<u8>>> {
        lazy(py, &self.event_kind_code, || {
            vector_array(py, &self.columns.event_kind)
        })
    }

    /// Positions after each event, (k, n).
    #[getter]
    fn event_q<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        lazy_try(py, &self.event_q, || table_array(py, &self.columns.event_q))
    }

    /// Velocities after each event, (k, n).
    #[getter]
    fn event_dq<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        lazy_try(py, &self.event_dq, || {
            table_array(py, &self.columns.event_dq)
        })
    }

    /// Mode codes after each event, (k, n) uint8.
    #[getter]
    fn event_mode_code<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<u8>>> {
        lazy_try(py, &self.event_mode_code, || {
            table_array(py, &self.columns.event_mode)
        })
    }

    /// The terminal event's kind.
    #[getter]
    fn status(&self) -> &'static str {
        self.columns.status().map_or("?", Kind::name)
    }

    /// Step attempts of the integrator.
    #[getter]
    fn steps(&self) -> u64 {
        self.columns.steps
    }

    /// Degrees of freedom.
    #[getter]
    fn dof(&self) -> usize {
        self.columns.dof()
    }

    /// Names of the arrays made so far (laziness, for tests).
    fn _cached(&self, py: Python<'_>) -> Vec<&'static str> {
        let made = [
            ("t", self.t.get(py).is_some()),
            ("q", self.q.get(py).is_some()),
            ("dq", self.dq.get(py).is_some()),
            ("tau", self.tau.get(py).is_some()),
            ("u", self.u.get(py).is_some()),
            ("sigma", self.sigma.get(py).is_some()),
            ("mode_code", self.mode_code.get(py).is_some()),
            ("event_t", self.event_t.get(py).is_some()),
            ("event_axis", self.event_axis.get(py).is_some()),
            ("event_kind_code", self.event_kind_code.get(py).is_some()),
            ("event_q", self.event_q.get(py).is_some()),
            ("event_dq", self.event_dq.get(py).is_some()),
            ("event_mode_code", self.event_mode_code.get(py).is_some()),
        ];
        made.iter().filter(|m| m.1).map(|m| m.0).collect()
    }

    fn __reduce__<'py>(
        slf: &Bound<'py, Self>,
    ) -> PyResult<(Bound<'py, PyAny>, Bound<'py, PyTuple>)> {
        let py = slf.py();
        let r = slf.get();
        let args = PyTuple::new(
            py,
            [
                r.t(py)?.into_any(),
                r.q(py)?.into_any(),
                r.dq(py)?.into_any(),
                r.tau(py)?.into_any(),
                r.u(py)?.into_any(),
                r.sigma(py)?.into_any(),
                r.mode_code(py)?.into_any(),
                r.event_t(py)?.into_any(),
                r.event_axis(py)?.into_any(),
                r.event_kind_code(py)?.into_any(),
                r.event_q(py)?.into_any(),
                r.event_dq(py)?.into_any(),
                r.event_mode_code(py)?.into_any(),
                r.columns.steps.into_pyobject(py)?.into_any(),
            ],
        )?;
        Ok((slf.get_type().into_any(), args))
    }

    fn __repr__(&self) -> String {
        format!(
            "RobotRun(dof={}, samples={}, events={}, status='{}')",
            self.columns.dof(),
            self.columns.sample_t.len(),
            self.columns.event_t.len(),
            self.status()
        )
    }
}

/// Names of the robot event kinds and of the modes, indexed by their codes.
#[pyfunction]
fn robot_names() -> (Vec<&'static str>, Vec<&'static str>) {
    (
        Kind::ALL.iter().map(|k| k.name()).collect(),
        Mode::ALL.iter().map(|m| m.name()).collect(),
    )
}

/// Registers the `robot_*` functions and the robot classes in `cruise_smc._core`.
pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(robot_simulate, m)?)?;
    m.add_function(wrap_pyfunction!(robot_replay, m)?)?;
    m.add_function(wrap_pyfunction!(robot_names, m)?)?;
    m.add_function(wrap_pyfunction!(robot_check_memory, m)?)?;
    m.add_class::<RobotRun>()?;
    m.add_class::<PyProfile>()?;
    models::register(m)
}

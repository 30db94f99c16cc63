//! `DigitalRun`: one sampled run held by the core with the configuration it ran with (lazy
//! read-only arrays, dense evaluation, metrics), built from its configuration and arrays (the
//! core validates them as a run of the loop) and pickled as them; and its `DigitalMetrics`.

use super::config::PyConfig;
use super::{bad_input, rows, values, vec2};
use crate::arrays::{lazy, lazy_opt};
use crate::to_py;
use nalgebra::Vector2;
use numpy::{
    IntoPyArray, PyArray1, PyArray2, PyReadonlyArray1, PyReadonlyArray2, PyUntypedArrayMethods,
};
use pyo3::IntoPyObjectExt;
use pyo3::prelude::*;
use pyo3::sync::PyOnceLock;
use pyo3::types::PyTuple;
use smc_core::digital::{DigitalRun, MetricOptions, Metrics};

/// The rows of an `(n, N)` array (`name` in the error).
fn rows_of<const N: usize>(
    name: &'static str,
    a: &PyReadonlyArray2<'_, f64>,
) -> PyResult<Vec<[f64; N]>> {
    let v = a.as_array();
    if v.ncols() != N {
        return Err(bad_input(
            name,
            format!("must have shape (n, {N}), got {:?}", a.shape()),
        ));
    }
    Ok(v.rows()
        .into_iter()
        .map(|r| std::array::from_fn(|i| r[i]))
        .collect())
}

/// The states of an `(n, 2)` array.
fn states_of(name: &'static str, a: &PyReadonlyArray2<'_, f64>) -> PyResult<Vec<Vector2<f64>>> {
    Ok(rows_of::<2>(name, a)?
        .into_iter()
        .map(|[x1, x2]| Vector2::new(x1, x2))
        .collect())
}

/// A state of shape `(2,)`.
fn state_of(name: &'static str, a: &PyReadonlyArray1<'_, f64>) -> PyResult<Vector2<f64>> {
    match values(a)[..] {
        [x1, x2] => Ok(Vector2::new(x1, x2)),
        _ => Err(bad_input(
            name,
            format!("must have shape (2,), got {:?}", a.shape()),
        )),
    }
}

/// The metrics of a digital run (`smc_core::digital::Metrics`; their meaning in
/// `cruise_smc.digital.DigitalMetrics`).
#[pyclass(frozen, get_all, module = "cruise_smc._core", name = "DigitalMetrics")]
pub struct PyMetrics {
    switching_frequency: f64,
    n_switches: u64,
    total_variation: f64,
    position_bound: f64,
    velocity_bound: f64,
    position_ratio: f64,
    velocity_ratio: f64,
    time_to_cruise: f64,
    cruise_rms: f64,
    cruise_max: f64,
    final_e1: f64,
    final_e2: f64,
}

impl From<Metrics> for PyMetrics {
    fn from(m: Metrics) -> Self {
        Self {
            switching_frequency: m.switching_frequency,
            n_switches: m.n_switches,
            total_variation: m.total_variation,
            position_bound: m.position_bound,
            velocity_bound: m.velocity_bound,
            position_ratio: m.position_ratio,
            velocity_ratio: m.velocity_ratio,
            time_to_cruise: m.time_to_cruise,
            cruise_rms: m.cruise_rms,
            cruise_max: m.cruise_max,
            final_e1: m.final_e1,
            final_e2: m.final_e2,
        }
    }
}

/// One sampled run as the core holds it (`smc_core::digital::DigitalRun`) and the
/// configuration it ran with. Its arrays are made on first access (one copy each,
/// read-only); `sample` and `metrics` are evaluated by the core on the held run; it pickles
/// as its configuration and arrays, which the constructor validates as a run of the loop.
#[pyclass(frozen, module = "cruise_smc._core", name = "DigitalRun")]
pub struct PyDigitalRun {
    run: DigitalRun,
    config: Py<PyConfig>,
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
    pub(super) fn new(run: DigitalRun, config: Py<PyConfig>) -> Self {
        Self {
            run,
            config,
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

    fn t_array<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_slice(py, &self.run.t)
    }
    fn x_array<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        vec2(&self.run.x).into_pyarray(py)
    }
    fn y_array<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_slice(py, &self.run.y)
    }
    fn estimate_array<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        vec2(&self.run.estimate).into_pyarray(py)
    }
    fn u_array<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_slice(py, &self.run.u)
    }
    fn relay_array<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<i8>> {
        PyArray1::from_slice(py, &self.run.relay)
    }
    fn reference_array<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        let r = &self.run.reference;
        rows(r.iter().copied(), r.len()).into_pyarray(py)
    }
    fn envelope_array<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        let v = &self.run.envelope;
        rows(v.iter().copied(), v.len()).into_pyarray(py)
    }
    fn x_end_array<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        let x = self.run.x_end;
        PyArray1::from_slice(py, &[x[0], x[1]])
    }
    fn other_array<'py>(&self, py: Python<'py>) -> Option<Bound<'py, PyArray2<f64>>> {
        let run = &self.run;
        run.other_end.map(|_| vec2(&run.other).into_pyarray(py))
    }
    fn other_end_array<'py>(&self, py: Python<'py>) -> Option<Bound<'py, PyArray1<f64>>> {
        self.run
            .other_end
            .map(|e| PyArray1::from_slice(py, &[e[0], e[1]]))
    }
}

/// The array in `cell` if it was made, else a fresh one that is not kept (pickling a run does
/// not make it hold its arrays).
fn held_or_fresh<'py, T>(
    py: Python<'py>,
    cell: &PyOnceLock<Py<T>>,
    fresh: impl FnOnce() -> Bound<'py, T>,
) -> Bound<'py, PyAny> {
    cell.get(py)
        .map_or_else(fresh, |a| a.bind(py).clone())
        .into_any()
}

/// [`held_or_fresh`] for an optional array (`None` as Python's `None`).
fn held_or_fresh_opt<'py, T>(
    py: Python<'py>,
    cell: &PyOnceLock<Option<Py<T>>>,
    fresh: impl FnOnce() -> Option<Bound<'py, T>>,
) -> PyResult<Bound<'py, PyAny>> {
    cell.get(py)
        .map_or_else(fresh, |a| a.as_ref().map(|a| a.bind(py).clone()))
        .map(Bound::into_any)
        .into_bound_py_any(py)
}

#[pymethods]
impl PyDigitalRun {
    /// A run from its configuration and arrays, validated by the core as one the loop could
    /// have produced (`ValueError` naming the part that is not).
    #[new]
    #[pyo3(signature = (config, t_end, target, t, x, y, estimate, u, relay, reference, envelope, x_end, other=None, other_end=None))]
    #[allow(clippy::too_many_arguments, clippy::needless_pass_by_value)]
    fn py_new(
        py: Python<'_>,
        config: Bound<'_, PyConfig>,
        t_end: f64,
        target: Option<f64>,
        t: PyReadonlyArray1<'_, f64>,
        x: PyReadonlyArray2<'_, f64>,
        y: PyReadonlyArray1<'_, f64>,
        estimate: PyReadonlyArray2<'_, f64>,
        u: PyReadonlyArray1<'_, f64>,
        relay: PyReadonlyArray1<'_, i8>,
        reference: PyReadonlyArray2<'_, f64>,
        envelope: PyReadonlyArray2<'_, f64>,
        x_end: PyReadonlyArray1<'_, f64>,
        other: Option<PyReadonlyArray2<'_, f64>>,
        other_end: Option<PyReadonlyArray1<'_, f64>>,
    ) -> PyResult<Self> {
        let run = DigitalRun {
            config: config.get().config,
            t_end,
            t: values(&t).into_owned(),
            x: states_of("x", &x)?,
            other: other.map_or(Ok(Vec::new()), |o| states_of("other", &o))?,
            y: values(&y).into_owned(),
            estimate: states_of("estimate", &estimate)?,
            u: values(&u).into_owned(),
            relay: relay.as_array().to_vec(),
            reference: rows_of::<3>("reference", &reference)?,
            envelope: rows_of::<4>("envelope", &envelope)?,
            x_end: state_of("x_end", &x_end)?,
            other_end: other_end.map(|o| state_of("other_end", &o)).transpose()?,
            target,
        };
        py.detach(|| run.validate()).map_err(to_py)?;
        Ok(Self::new(run, config.unbind()))
    }

    /// The configuration the run was made with.
    #[getter]
    fn config(&self, py: Python<'_>) -> Py<PyConfig> {
        self.config.clone_ref(py)
    }

    /// Sampling instants `(n,)`.
    #[getter]
    fn t<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray1<f64>>> {
        lazy(py, &self.t, || self.t_array(py))
    }

    /// True states `(n, 2)`.
    #[getter]
    fn x<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        lazy(py, &self.x, || self.x_array(py))
    }

    /// Measured positions `(n,)`.
    #[getter]
    fn y<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray1<f64>>> {
        lazy(py, &self.y, || self.y_array(py))
    }

    /// `(position, speed)` used by the controller `(n, 2)`.
    #[getter]
    fn estimate<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        lazy(py, &self.estimate, || self.estimate_array(py))
    }

    /// Held controls `(n,)`.
    #[getter]
    fn u<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray1<f64>>> {
        lazy(py, &self.u, || self.u_array(py))
    }

    /// Relay signs `(n,)`, int8.
    #[getter]
    fn relay<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray1<i8>>> {
        lazy(py, &self.relay, || self.relay_array(py))
    }

    /// `(xd, xd', xd'')` at the samples and at `t_end`, `(n + 1, 3)`.
    #[getter]
    fn reference<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        lazy(py, &self.reference, || self.reference_array(py))
    }

    /// Per-period `(min x1, max x1, min x2, max x2)`, `(n, 4)`.
    #[getter]
    fn envelope<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        lazy(py, &self.envelope, || self.envelope_array(py))
    }

    /// State at `t_end`, `(2,)`.
    #[getter]
    fn x_end<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray1<f64>>> {
        lazy(py, &self.x_end, || self.x_end_array(py))
    }

    /// With backlash, the other body's states `(n, 2)`; `None` otherwise.
    #[getter]
    fn other<'py>(&self, py: Python<'py>) -> PyResult<Option<Bound<'py, PyArray2<f64>>>> {
        lazy_opt(py, &self.other, || self.other_array(py))
    }

    /// With backlash, the other body's state at `t_end` `(2,)`; `None` otherwise.
    #[getter]
    fn other_end<'py>(&self, py: Python<'py>) -> PyResult<Option<Bound<'py, PyArray1<f64>>>> {
        lazy_opt(py, &self.other_end, || self.other_end_array(py))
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
        let times = values(&times);
        let run = &self.run;
        let out = py.detach(|| run.states_at(&times)).map_err(to_py)?;
        Ok(vec2(&out).into_pyarray(py))
    }

    /// The metrics of the held run over the late `window` with the cruise `band`.
    fn metrics(&self, window: f64, band: f64) -> PyResult<PyMetrics> {
        let opts = MetricOptions::new(window, band).map_err(to_py)?;
        Ok(Metrics::compute(&self.run, &opts).into())
    }

    /// Raises `ValueError` unless `config` and `target` (`None`: a moving reference) are this
    /// run's (the first field that differs named).
    #[allow(clippy::needless_pass_by_value)]
    fn check_config(&self, config: PyRef<'_, PyConfig>, target: Option<f64>) -> PyResult<()> {
        self.run.check_config(&config.config, target).map_err(to_py)
    }

    /// `(DigitalRun, (config, t_end, target, t, x, ..., other_end))`: the constructor's
    /// arguments (the arrays already made, or fresh ones that the run does not keep).
    fn __reduce__<'py>(slf: &Bound<'py, Self>) -> PyResult<Bound<'py, PyTuple>> {
        let py = slf.py();
        let me = slf.get();
        let args = PyTuple::new(
            py,
            [
                me.config(py).into_bound(py).into_any(),
                me.t_end().into_bound_py_any(py)?,
                me.target().into_bound_py_any(py)?,
                held_or_fresh(py, &me.t, || me.t_array(py)),
                held_or_fresh(py, &me.x, || me.x_array(py)),
                held_or_fresh(py, &me.y, || me.y_array(py)),
                held_or_fresh(py, &me.estimate, || me.estimate_array(py)),
                held_or_fresh(py, &me.u, || me.u_array(py)),
                held_or_fresh(py, &me.relay, || me.relay_array(py)),
                held_or_fresh(py, &me.reference, || me.reference_array(py)),
                held_or_fresh(py, &me.envelope, || me.envelope_array(py)),
                held_or_fresh(py, &me.x_end, || me.x_end_array(py)),
                held_or_fresh_opt(py, &me.other, || me.other_array(py))?,
                held_or_fresh_opt(py, &me.other_end, || me.other_end_array(py))?,
            ],
        )?;
        PyTuple::new(py, [slf.get_type().into_any(), args.into_any()])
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

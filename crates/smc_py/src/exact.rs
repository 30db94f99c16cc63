//! The exact single run across the boundary: `ExactRun` holds the core's [`Trajectory`];
//! every query (dense states, controls, `V_d`, outcomes) goes to the held run, which is never
//! rebuilt from Python data. Its numpy arrays are made once, on first access, read-only.

use crate::arrays::{lazy, readonly};
use crate::guard::{guard, held, quick};
use crate::outcomes::Outcome;
use crate::{BudgetArg, axis, budget, column, input_error, to_py};
use nalgebra::Vector2;
use numpy::ndarray::Array2;
use numpy::ndarray::Array3;
use numpy::{IntoPyArray, PyArray1, PyArray2, PyArray3, PyReadonlyArray1, PyReadonlyArray2};
use pyo3::exceptions::PyRuntimeError;
use pyo3::prelude::*;
use pyo3::sync::PyOnceLock;
use pyo3::types::PyTuple;
use smc_core::sensitivity::{self, Sensitivities};
use smc_core::trajectory::Simulation;
use smc_core::{Event, EventKind, Mode, Options, Trajectory, memory, tracking};

/// Events of the first slice of a run, computed inline (about a millisecond at most); a run
/// that needs more continues under the guard, which serves Ctrl-C.
const FIRST_SLICE: usize = 8192;

/// Events of a run computed first with the GIL held (about 10 µs at most: less than releasing
/// and taking it back costs a short run, and far below Python's thread switch interval).
const HELD_SLICE: usize = 256;

fn pairs(py: Python<'_>, v: Vec<[f64; 2]>) -> Bound<'_, PyArray2<f64>> {
    let n = v.len();
    let flat: Vec<f64> = v.into_iter().flatten().collect();
    Array2::from_shape_vec((n, 2), flat)
        .expect("n x 2 buffer")
        .into_pyarray(py)
}

/// One exact run of the axis engine (SPEC §2), owned by the core, with its sensitivities
/// when asked for (`smc_core::sensitivity`).
#[pyclass(frozen, module = "cruise_smc._core")]
pub struct ExactRun {
    run: Trajectory,
    /// The absolute start `(x1, x2)` and the reference `(xd, xd')` at t = 0, kept for
    /// pickling (the replay of a loaded run starts from them).
    start: [f64; 4],
    /// The stopping rules the run ran with, kept for pickling (the replay runs with them; the
    /// sensitivities of a start already settled depend on the tolerance).
    options: Options,
    sens: Option<Sensitivities>,
    /// The `cruise_smc.Axis` and the float target of the trajectory made around the run by
    /// `cs.simulate` (`None` for a run made otherwise: its trajectory holds them).
    owner: Option<(Py<PyAny>, Py<PyAny>)>,
    outcome: PyOnceLock<Py<Outcome>>,
    sens_flags: PyOnceLock<Py<PyArray1<u8>>>,
    t: PyOnceLock<Py<PyArray1<f64>>>,
    e: PyOnceLock<Py<PyArray2<f64>>>,
    kind: PyOnceLock<Py<PyArray1<u8>>>,
    mode: PyOnceLock<Py<PyArray1<u8>>>,
}

impl ExactRun {
    fn new(
        run: Trajectory,
        start: [f64; 4],
        options: Options,
        sens: Option<Sensitivities>,
        owner: Option<(Py<PyAny>, Py<PyAny>)>,
    ) -> Self {
        Self {
            run,
            start,
            options,
            sens,
            owner,
            outcome: PyOnceLock::new(),
            sens_flags: PyOnceLock::new(),
            t: PyOnceLock::new(),
            e: PyOnceLock::new(),
            kind: PyOnceLock::new(),
            mode: PyOnceLock::new(),
        }
    }
}

#[pymethods]
impl ExactRun {
    /// Runs the exact engine from the absolute state `(x1, x2)` toward the reference at
    /// position `xd0` and velocity `vd0` at t = 0 (the error `x - (xd0, vd0)` is simulated,
    /// Corollary 7) with the GIL released: the
    /// worst-case memory (`max_events`) is checked against the budget first; a first slice
    /// of events runs inline, the rest under the guard (Ctrl-C raises `KeyboardInterrupt`,
    /// a panic is a `RuntimeError`).
    #[staticmethod]
    #[pyo3(signature = (b, alpha, beta, d, x1, x2, xd0, vd0, t_end, settle_tol, max_events, memory_budget=None, sensitivity=false))]
    #[allow(clippy::too_many_arguments)]
    fn simulate(
        py: Python<'_>,
        b: f64,
        alpha: f64,
        beta: f64,
        d: f64,
        x1: f64,
        x2: f64,
        xd0: f64,
        vd0: f64,
        t_end: Option<f64>,
        settle_tol: Option<f64>,
        max_events: u64,
        memory_budget: Option<BudgetArg>,
        sensitivity: bool,
    ) -> PyResult<Self> {
        let start = Start {
            axis: axis(b, alpha, beta, d)?,
            x: [x1, x2],
            reference: [xd0, vd0],
        };
        Self::run(
            py,
            start,
            t_end,
            settle_tol,
            max_events,
            memory_budget,
            sensitivity,
            None,
        )
    }

    /// A run rebuilt from its parts (the pickle path): the axis `params = (b, alpha, beta,
    /// d)` (through the axis constructor), the absolute `start = (x1, x2, xd0, vd0)` (state
    /// and reference at t = 0), the stopping rules `options = (t_end, settle_tol,
    /// max_events)`, and the events: times `t` (n,), error states `e` (n, 2), kind and mode
    /// codes (n,). The core replays the run from its start with its options and refuses
    /// any event that is not the replay's, bit for bit (`smc_core::Trajectory::replay`); its
    /// sensitivities (with `sensitivity`) are recomputed from the events.
    #[new]
    #[pyo3(signature = (params, start, options, t, e, kind, mode, sensitivity=false))]
    #[allow(clippy::needless_pass_by_value, clippy::too_many_arguments)]
    fn py_new(
        py: Python<'_>,
        params: (f64, f64, f64, f64),
        start: (f64, f64, f64, f64),
        options: (Option<f64>, Option<f64>, u64),
        t: PyReadonlyArray1<'_, f64>,
        e: PyReadonlyArray2<'_, f64>,
        kind: PyReadonlyArray1<'_, u8>,
        mode: PyReadonlyArray1<'_, u8>,
        sensitivity: bool,
    ) -> PyResult<Self> {
        let (b, alpha, beta, d) = params;
        let axis = axis(b, alpha, beta, d)?;
        let (t_end, settle_tol, max_events) = options;
        let options = Options::new(t_end, settle_tol, max_events).map_err(to_py)?;
        let (x1, x2, xd0, vd0) = start;
        let e0 = tracking::error_state(Vector2::new(x1, x2), xd0, vd0).map_err(to_py)?;
        let (t, e, kind, mode) = (t.as_array(), e.as_array(), kind.as_array(), mode.as_array());
        let n = t.len();
        if e.shape() != [n, 2] || kind.len() != n || mode.len() != n {
            return Err(input_error(
                "events",
                "t (n,), e (n, 2), kind (n,) and mode (n,) must agree",
            ));
        }
        let mut events = Vec::with_capacity(n);
        for i in 0..n {
            let (Some(k), Some(m)) = (EventKind::from_code(kind[i]), Mode::from_code(mode[i]))
            else {
                return Err(input_error(
                    "events",
                    format!("unknown kind or mode code at index {i}"),
                ));
            };
            events.push(Event {
                t: t[i],
                x: Vector2::new(e[[i, 0]], e[[i, 1]]),
                kind: k,
                mode: m,
            });
        }
        let run = if n <= FIRST_SLICE {
            Trajectory::replay(axis, e0, options, events).map_err(to_py)?
        } else {
            py.detach(|| Trajectory::replay(axis, e0, options, events))
                .map_err(to_py)?
        };
        Self::with_sensitivities(py, run, [x1, x2, xd0, vd0], options, sensitivity, None)
    }

    /// `(ExactRun, constructor arguments)`: the axis, the start, the options, the events,
    /// and whether to recompute the sensitivities.
    fn __reduce__<'py>(slf: &Bound<'py, Self>) -> PyResult<Bound<'py, PyTuple>> {
        let py = slf.py();
        let me = slf.get();
        let o = me.options;
        let args = (
            me.params(),
            me.start(),
            (o.t_end(), o.settle_tol(), o.max_events()),
            me.t(py)?,
            me.e(py)?,
            me.kind_codes(py)?,
            me.mode_codes(py)?,
            me.sens.is_some(),
        )
            .into_pyobject(py)?;
        PyTuple::new(py, [slf.get_type().into_any(), args.into_any()])
    }

    /// `(x1, x2, xd0, vd0)`: the absolute start and the reference at t = 0.
    #[getter]
    fn start(&self) -> (f64, f64, f64, f64) {
        let [x1, x2, xd0, vd0] = self.start;
        (x1, x2, xd0, vd0)
    }

    /// `(b, alpha, beta, d)` of the simulated axis.
    #[getter]
    fn params(&self) -> (f64, f64, f64, f64) {
        let a = self.run.axis();
        (a.b(), a.alpha(), a.beta(), a.d())
    }

    /// Event times, s (n,), read-only.
    #[getter]
    fn t<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray1<f64>>> {
        lazy(py, &self.t, || {
            let v: Vec<f64> = self.run.events().iter().map(|e| e.t).collect();
            v.into_pyarray(py)
        })
    }

    /// Error states after each event (n, 2), read-only.
    #[getter]
    fn e<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        lazy(py, &self.e, || {
            let v = self.run.events().iter().map(|e| [e.x[0], e.x[1]]).collect();
            pairs(py, v)
        })
    }

    /// Event kind codes (n,), uint8, read-only.
    #[getter]
    fn kind_codes<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray1<u8>>> {
        lazy(py, &self.kind, || {
            let v: Vec<u8> = self.run.events().iter().map(|e| e.kind as u8).collect();
            v.into_pyarray(py)
        })
    }

    /// Mode codes after each event (n,), uint8, read-only.
    #[getter]
    fn mode_codes<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray1<u8>>> {
        lazy(py, &self.mode, || {
            let v: Vec<u8> = self.run.events().iter().map(|e| e.mode as u8).collect();
            v.into_pyarray(py)
        })
    }

    /// The terminal event's kind name.
    #[getter]
    fn status(&self) -> &'static str {
        self.run.status().name()
    }

    /// Number of events.
    fn __len__(&self) -> usize {
        self.run.events().len()
    }

    /// Bytes the run holds in the core (its event list, and its sensitivities if any).
    #[getter]
    fn nbytes(&self) -> usize {
        std::mem::size_of_val(self.run.events())
            + self
                .sens
                .as_ref()
                .map_or(0, |s| std::mem::size_of_val(s.events()))
    }

    /// The run's [`Outcome`] (`smc_core::outcome`), made on first access.
    fn outcome<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, Outcome>> {
        self.outcome
            .get_or_try_init(py, || Py::new(py, Outcome::from(self.run.outcome())))
            .map(|o| o.bind(py).clone())
    }

    /// The `cruise_smc.Axis` of the trajectory `cs.simulate` made around the run (None for
    /// a run made otherwise).
    #[getter]
    fn axis(&self, py: Python<'_>) -> Option<Py<PyAny>> {
        self.owner.as_ref().map(|(a, _)| a.clone_ref(py))
    }

    /// The float target of the trajectory `cs.simulate` made around the run (None for a run
    /// made otherwise).
    #[getter]
    fn target(&self, py: Python<'_>) -> Option<Py<PyAny>> {
        self.owner.as_ref().map(|(_, t)| t.clone_ref(py))
    }

    /// Absolute states at `times` (m, 2), with the reference position `xd` and velocity `vd`
    /// at those times (length m, or 1 for a constant).
    #[allow(clippy::needless_pass_by_value)]
    fn states<'py>(
        &self,
        py: Python<'py>,
        times: PyReadonlyArray1<'py, f64>,
        xd: PyReadonlyArray1<'py, f64>,
        vd: PyReadonlyArray1<'py, f64>,
    ) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let (xd, vd) = (column("xd", &xd)?, column("vd", &vd)?);
        let times = slice("times", &times)?;
        let out = py
            .detach(|| self.run.states(times, xd, vd))
            .map_err(to_py)?;
        Ok(pairs(py, out))
    }

    /// Applied controls at `times` (m,), with the reference velocity `vd` and acceleration
    /// `ad` at those times (length m, or 1 for a constant).
    #[allow(clippy::needless_pass_by_value)]
    fn controls<'py>(
        &self,
        py: Python<'py>,
        times: PyReadonlyArray1<'py, f64>,
        vd: PyReadonlyArray1<'py, f64>,
        ad: PyReadonlyArray1<'py, f64>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let (vd, ad) = (column("vd", &vd)?, column("ad", &ad)?);
        let times = slice("times", &times)?;
        let out = py
            .detach(|| self.run.controls(times, vd, ad))
            .map_err(to_py)?;
        Ok(out.into_pyarray(py))
    }

    /// `V_d` at `times` (m,).
    #[allow(clippy::needless_pass_by_value)]
    fn lyapunov<'py>(
        &self,
        py: Python<'py>,
        times: PyReadonlyArray1<'py, f64>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let times = slice("times", &times)?;
        let out = py.detach(|| self.run.lyapunovs(times)).map_err(to_py)?;
        Ok(out.into_pyarray(py))
    }

    /// Absolute states after each event (n, 2), with the reference position and velocity at
    /// the event times (length n, or 1 for a constant).
    #[allow(clippy::needless_pass_by_value)]
    fn absolute<'py>(
        &self,
        py: Python<'py>,
        xd: PyReadonlyArray1<'py, f64>,
        vd: PyReadonlyArray1<'py, f64>,
    ) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let (xd, vd) = (column("xd", &xd)?, column("vd", &vd)?);
        let out = self.run.absolute_events(xd, vd).map_err(to_py)?;
        readonly(pairs(py, out))
    }

    /// Whether the run holds its sensitivities.
    #[getter]
    fn has_sensitivity(&self) -> bool {
        self.sens.is_some()
    }

    /// Derivatives of each event's absolute `(t, x1, x2)` with respect to
    /// `(x1(0), x2(0), b, alpha, beta, d)` (n, 3, 6), with the reference velocity `vd` and
    /// acceleration `ad` at the event times (length n, or 1 for a constant).
    #[allow(clippy::needless_pass_by_value)]
    fn sensitivity<'py>(
        &self,
        py: Python<'py>,
        vd: PyReadonlyArray1<'py, f64>,
        ad: PyReadonlyArray1<'py, f64>,
    ) -> PyResult<Bound<'py, PyArray3<f64>>> {
        let (vd, ad) = (column("vd", &vd)?, column("ad", &ad)?);
        let blocks = self.sens()?.absolute(vd, ad).map_err(to_py)?;
        let n = blocks.len();
        let flat: Vec<f64> = blocks.into_iter().flatten().collect();
        readonly(
            Array3::from_shape_vec((n, 3, sensitivity::N_PARAMS), flat)
                .expect("n x 3 x 6 buffer")
                .into_pyarray(py),
        )
    }

    /// The flags of each event's sensitivities (n,), uint8 bits, read-only.
    #[getter]
    fn sensitivity_flags<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray1<u8>>> {
        let sens = self.sens()?;
        lazy(py, &self.sens_flags, || {
            let v: Vec<u8> = sens.events().iter().map(|e| e.flags).collect();
            v.into_pyarray(py)
        })
    }

    /// Derivatives of the state at the fixed `times` (m, 2, 6) and their flags (m,).
    #[allow(clippy::needless_pass_by_value, clippy::type_complexity)]
    fn state_sensitivity<'py>(
        &self,
        py: Python<'py>,
        times: PyReadonlyArray1<'py, f64>,
    ) -> PyResult<(Bound<'py, PyArray3<f64>>, Bound<'py, PyArray1<u8>>)> {
        let sens = self.sens()?;
        let times = slice("times", &times)?;
        let (blocks, flags) = py.detach(|| sens.states(&self.run, times)).map_err(to_py)?;
        let m = blocks.len();
        let flat: Vec<f64> = blocks.into_iter().flatten().collect();
        let arr = Array3::from_shape_vec((m, 2, sensitivity::N_PARAMS), flat)
            .expect("m x 2 x 6 buffer")
            .into_pyarray(py);
        Ok((arr, flags.into_pyarray(py)))
    }
}

/// What a run starts from: the axis (checked by the core), the absolute state `(x1, x2)` and
/// the reference's position and velocity at t = 0.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Start {
    pub(crate) axis: smc_core::Axis,
    pub(crate) x: [f64; 2],
    pub(crate) reference: [f64; 2],
}

impl ExactRun {
    /// The run of [`ExactRun::simulate`]: the stopping rules checked by the core, the
    /// worst-case memory (`max_events`) against the budget, then a short first slice with the
    /// GIL held, the rest of the first [`FIRST_SLICE`] events inline with it released, and
    /// anything longer under the guard. `owner`: the `cruise_smc.Axis` and the float target
    /// of the trajectory made around the run, which the run holds for it.
    #[allow(clippy::too_many_arguments)]
    pub(crate) fn run(
        py: Python<'_>,
        start: Start,
        t_end: Option<f64>,
        settle_tol: Option<f64>,
        max_events: u64,
        memory_budget: Option<BudgetArg>,
        sensitivity: bool,
        owner: Option<(Py<PyAny>, Py<PyAny>)>,
    ) -> PyResult<Self> {
        let axis = start.axis;
        let [x1, x2] = start.x;
        let [xd0, vd0] = start.reference;
        let options = Options::new(t_end, settle_tol, max_events).map_err(to_py)?;
        let budget = budget(memory_budget)?;
        if sensitivity {
            sensitivity::check_memory(max_events, &budget).map_err(to_py)?;
        } else {
            memory::check_events(max_events, &budget).map_err(to_py)?;
        }
        let e0 = tracking::error_state(Vector2::new(x1, x2), xd0, vd0).map_err(to_py)?;
        let mut sim = Simulation::new(axis, e0, options).map_err(to_py)?;
        if !held(|| sim.advance(HELD_SLICE))?
            && !quick(py, || sim.advance(FIRST_SLICE - HELD_SLICE))?
        {
            guard(py, |cancel| sim.run(cancel))?.or_raise()?;
        }
        if !sim.is_finished() {
            return Err(PyRuntimeError::new_err(
                "internal error: the run stopped unfinished without an interruption",
            ));
        }
        let start = [x1, x2, xd0, vd0];
        Self::with_sensitivities(py, sim.finish(), start, options, sensitivity, owner)
    }

    /// The run, with its sensitivities when asked for: computed inline for a short run,
    /// under the guard for a long one (Ctrl-C raises `KeyboardInterrupt`); `owner` as for
    /// [`ExactRun::run`].
    fn with_sensitivities(
        py: Python<'_>,
        run: Trajectory,
        start: [f64; 4],
        options: Options,
        sensitivity: bool,
        owner: Option<(Py<PyAny>, Py<PyAny>)>,
    ) -> PyResult<Self> {
        let settle_tol = options.settle_tol();
        if !sensitivity {
            return Ok(Self::new(run, start, options, None, owner));
        }
        let sens = if run.events().len() <= FIRST_SLICE {
            quick(py, || {
                Sensitivities::of(&run, settle_tol, &smc_core::cancel::NEVER)
            })?
            .ok_or_else(|| {
                PyRuntimeError::new_err("internal error: uncancelled sensitivities stopped")
            })?
        } else {
            guard(py, |cancel| Sensitivities::of(&run, settle_tol, cancel))?
                .or_raise()?
                .ok_or_else(|| {
                    PyRuntimeError::new_err(
                        "internal error: the sensitivities stopped without an interruption",
                    )
                })?
        };
        Ok(Self::new(run, start, options, Some(sens), owner))
    }

    fn sens(&self) -> PyResult<&Sensitivities> {
        self.sens.as_ref().ok_or_else(|| {
            input_error(
                "sensitivity",
                "this run has no sensitivities (simulate with sensitivity=True)",
            )
        })
    }
}

/// `(parameter names, flag names by bit, batch outcome names, batch parameter names)` of
/// `smc_core::sensitivity`.
#[pyfunction]
#[allow(clippy::type_complexity)]
pub fn sensitivity_names() -> (
    Vec<&'static str>,
    Vec<&'static str>,
    Vec<&'static str>,
    Vec<&'static str>,
) {
    (
        sensitivity::PARAM_NAMES.to_vec(),
        sensitivity::FLAG_NAMES.to_vec(),
        sensitivity::OUTCOME_NAMES.to_vec(),
        sensitivity::BATCH_PARAM_NAMES.to_vec(),
    )
}

pub(crate) fn slice<'a>(name: &str, a: &'a PyReadonlyArray1<'_, f64>) -> PyResult<&'a [f64]> {
    a.as_slice()
        .map_err(|_| input_error(name, "must be contiguous"))
}

//! Bindings of `smc_core::robot`: converts model descriptions, references, disturbances and
//! numpy arrays, runs the n-DOF integrator (with the GIL released) and returns its arrays.
//! Python-defined models, references and disturbances re-acquire the GIL for each call (the
//! slower path).

use nalgebra::{DMatrix, DVector};
use numpy::ndarray::Array2;
use numpy::{IntoPyArray, PyArray1, PyArray2, PyArrayMethods, PyReadonlyArray1};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyTuple;
use smc_core::robot::{
    AxisReference, CartesianRobot, ClosedLoop, Disturbance, Kind, Model, PerAxis, Profile,
    RobotOptions, Torsional, TwoLinkArm, simulate_interruptible,
};
use smc_core::tracking::Reference;
use smc_core::{Axis, CoreError, Mode};
use std::sync::{Arc, Mutex};

#[allow(clippy::needless_pass_by_value)] // used as `map_err(to_py)`
fn to_py(err: CoreError) -> PyErr {
    PyValueError::new_err(err.to_string())
}

/// A Python exception raised inside a callback, as a core error naming the callback.
fn callback_error(name: &'static str, err: &PyErr) -> CoreError {
    CoreError::InvalidInput {
        name,
        rule: format!("the Python callable raised {err}"),
    }
}

fn input(name: &'static str, rule: &str) -> CoreError {
    CoreError::InvalidInput {
        name,
        rule: rule.to_string(),
    }
}

/// A model given by Python callables `inertia(q)`, `coriolis(q, dq)`, `gravity(q)` returning
/// float64 arrays (the Python wrapper converts and reshapes).
struct PyModel {
    dof: usize,
    inertia: Py<PyAny>,
    coriolis: Py<PyAny>,
    gravity: Py<PyAny>,
}

fn matrix(name: &'static str, obj: &Bound<'_, PyAny>) -> Result<DMatrix<f64>, CoreError> {
    let arr = obj
        .cast::<PyArray2<f64>>()
        .map_err(|_| input(name, "must return a 2-D float64 array"))?
        .readonly();
    let a = arr.as_array();
    let (r, c) = a.dim();
    Ok(DMatrix::from_fn(r, c, |i, j| a[[i, j]]))
}

fn vector(name: &'static str, obj: &Bound<'_, PyAny>) -> Result<DVector<f64>, CoreError> {
    let arr = obj
        .cast::<PyArray1<f64>>()
        .map_err(|_| input(name, "must return a 1-D float64 array"))?
        .readonly();
    Ok(DVector::from_iterator(
        arr.len().unwrap_or(0),
        arr.as_array().iter().copied(),
    ))
}

impl PyModel {
    fn call(
        name: &'static str,
        f: &Py<PyAny>,
        args: &[&DVector<f64>],
    ) -> Result<Py<PyAny>, CoreError> {
        Python::attach(|py| {
            let arrays: Vec<Bound<'_, PyArray1<f64>>> = args
                .iter()
                .map(|v| PyArray1::from_slice(py, v.as_slice()))
                .collect();
            let tuple = PyTuple::new(py, arrays).map_err(|e| callback_error(name, &e))?;
            f.bind(py)
                .call1(tuple)
                .map(Bound::unbind)
                .map_err(|e| callback_error(name, &e))
        })
    }
}

impl Model for PyModel {
    fn dof(&self) -> usize {
        self.dof
    }
    fn inertia(&self, q: &DVector<f64>) -> Result<DMatrix<f64>, CoreError> {
        let r = Self::call("inertia", &self.inertia, &[q])?;
        Python::attach(|py| matrix("inertia", r.bind(py)))
    }
    fn coriolis(&self, q: &DVector<f64>, dq: &DVector<f64>) -> Result<DMatrix<f64>, CoreError> {
        let r = Self::call("coriolis", &self.coriolis, &[q, dq])?;
        Python::attach(|py| matrix("coriolis", r.bind(py)))
    }
    fn gravity(&self, q: &DVector<f64>) -> Result<DVector<f64>, CoreError> {
        let r = Self::call("gravity", &self.gravity, &[q])?;
        Python::attach(|py| vector("gravity", r.bind(py)))
    }
}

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
        Python::attach(|py| {
            let r = self
                .f
                .bind(py)
                .call1((t,))
                .map_err(|e| callback_error("disturbance", &e))?;
            vector("disturbance", &r)
        })
    }
    fn breakpoints(&self) -> Vec<f64> {
        self.breakpoints.clone()
    }
}

/// `(kind, params, callables)`: kind `"cartesian"` (m1, m2, m3, g), `"two_link"` (m1, m2, l1,
/// lc1, lc2, i1, i2, g0, epsilon), `"torsional"` (inertia, damping) or `"python"` with
/// `callables = (inertia, coriolis, gravity, dof)`.
type ModelSpec = (
    String,
    Vec<f64>,
    Option<(Py<PyAny>, Py<PyAny>, Py<PyAny>, usize)>,
);

fn build_model(name: &'static str, spec: ModelSpec) -> PyResult<Box<dyn Model>> {
    let (kind, p, callables) = spec;
    let need = |k: usize| -> PyResult<()> {
        if p.len() == k {
            Ok(())
        } else {
            Err(PyValueError::new_err(format!(
                "invalid input {name}: a {kind} model takes {k} parameters, got {}",
                p.len()
            )))
        }
    };
    Ok(match kind.as_str() {
        "cartesian" => {
            need(4)?;
            Box::new(CartesianRobot::new(p[0], p[1], p[2], p[3]).map_err(to_py)?)
        }
        "two_link" => {
            need(9)?;
            Box::new(
                TwoLinkArm::new([p[0], p[1]], p[2], [p[3], p[4]], [p[5], p[6]], p[7], p[8])
                    .map_err(to_py)?,
            )
        }
        "torsional" => {
            need(2)?;
            Box::new(Torsional::new(p[0], p[1]).map_err(to_py)?)
        }
        "python" => {
            let Some((inertia, coriolis, gravity, dof)) = callables else {
                return Err(PyValueError::new_err(format!(
                    "invalid input {name}: a python model needs its callables"
                )));
            };
            Box::new(PyModel {
                dof,
                inertia,
                coriolis,
                gravity,
            })
        }
        other => {
            return Err(PyValueError::new_err(format!(
                "invalid input {name}: unknown model kind {other:?}"
            )));
        }
    })
}

/// Per-axis reference: a float target or a callable `f(t) -> (xd, xd', xd'')`.
#[derive(FromPyObject)]
enum RefSpec {
    Target(f64),
    Callable(Py<PyAny>),
}

/// Disturbance: per-axis profiles `(kind, params)` (kinds `"constant"` (value), `"step"`
/// (time, before, after), `"sinusoid"` (amplitude, omega, phase, offset)), or a callable with
/// its jump times.
#[derive(FromPyObject)]
enum DistSpec {
    Profiles(Vec<(String, Vec<f64>)>),
    Callable((Py<PyAny>, Vec<f64>)),
}

fn profile((kind, p): (String, Vec<f64>)) -> PyResult<Profile> {
    let bad = || {
        PyValueError::new_err(format!(
            "invalid input disturbance: profile {kind:?} with {} parameters",
            p.len()
        ))
    };
    match (kind.as_str(), p.as_slice()) {
        ("constant", [v]) => Ok(Profile::Constant(*v)),
        ("step", [time, before, after]) => Ok(Profile::Step {
            time: *time,
            before: *before,
            after: *after,
        }),
        ("sinusoid", [amplitude, omega, phase, offset]) => Ok(Profile::Sinusoid {
            amplitude: *amplitude,
            omega: *omega,
            phase: *phase,
            offset: *offset,
        }),
        _ => Err(bad()),
    }
}

/// Samples `(t, q, dq, tau, u, sigma, mode)` and events `(t, axis, kind, q, dq, mode)`.
type RobotArrays<'py> = (
    (
        Bound<'py, PyArray1<f64>>,
        Bound<'py, PyArray2<f64>>,
        Bound<'py, PyArray2<f64>>,
        Bound<'py, PyArray2<f64>>,
        Bound<'py, PyArray2<f64>>,
        Bound<'py, PyArray2<f64>>,
        Bound<'py, PyArray2<u8>>,
    ),
    (
        Bound<'py, PyArray1<f64>>,
        Bound<'py, PyArray1<i64>>,
        Bound<'py, PyArray1<u8>>,
        Bound<'py, PyArray2<f64>>,
        Bound<'py, PyArray2<f64>>,
        Bound<'py, PyArray2<u8>>,
    ),
    u64,
);

fn rows(py: Python<'_>, m: usize, n: usize, data: Vec<f64>) -> Bound<'_, PyArray2<f64>> {
    Array2::from_shape_vec((m, n), data)
        .expect("m x n buffer")
        .into_pyarray(py)
}

fn mode_rows(py: Python<'_>, m: usize, n: usize, modes: Vec<u8>) -> Bound<'_, PyArray2<u8>> {
    Array2::from_shape_vec((m, n), modes)
        .expect("m x n buffer")
        .into_pyarray(py)
}

/// Runs the n-DOF closed loop (see `smc_core::robot`); `axes` are `(b, alpha, beta)` per
/// axis, `q0`, `dq0` absolute, `samples` the output times.
#[pyfunction]
#[pyo3(signature = (plant, nominal, axes, references, disturbance, q0, dq0, t_end, rtol, atol, max_events, max_steps, samples, rest_fraction))]
#[allow(
    clippy::too_many_arguments,
    clippy::needless_pass_by_value,
    clippy::too_many_lines
)]
fn robot_simulate<'py>(
    py: Python<'py>,
    plant: ModelSpec,
    nominal: ModelSpec,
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
) -> PyResult<RobotArrays<'py>> {
    let plant = build_model("plant", plant)?;
    let nominal = build_model("nominal", nominal)?;
    let axes = axes
        .into_iter()
        .map(|(b, alpha, beta)| Axis::new(b, alpha, beta, 0.0))
        .collect::<Result<Vec<_>, _>>()
        .map_err(to_py)?;
    let reference_error: FirstError = Arc::new(Mutex::new(None));
    let references: Vec<AxisReference> = references
        .into_iter()
        .enumerate()
        .map(|(axis, r)| match r {
            RefSpec::Target(x) => Box::new(x) as AxisReference,
            RefSpec::Callable(f) => Box::new(PyReference {
                f,
                axis,
                cache: Mutex::new(None),
                error: Arc::clone(&reference_error),
            }),
        })
        .collect();
    let dist: Option<Box<dyn Disturbance>> = match disturbance {
        None => None,
        Some(DistSpec::Profiles(p)) => Some(Box::new(
            PerAxis::new(p.into_iter().map(profile).collect::<PyResult<_>>()?).map_err(to_py)?,
        )),
        Some(DistSpec::Callable((f, breakpoints))) => {
            Some(Box::new(PyDisturbance { f, breakpoints }))
        }
    };
    let lp = ClosedLoop::new(
        plant.as_ref(),
        nominal.as_ref(),
        axes,
        references,
        dist.as_deref(),
    )
    .map_err(to_py)?;
    let n = lp.dof();
    let opts = RobotOptions::new(
        t_end,
        rtol,
        atol,
        max_events,
        max_steps,
        samples.as_array().to_vec(),
    )
    .and_then(|o| o.with_rest_fraction(rest_fraction))
    .map_err(to_py)?;
    let q0 = DVector::from_iterator(q0.len()?, q0.as_array().iter().copied());
    let dq0 = DVector::from_iterator(dq0.len()?, dq0.as_array().iter().copied());
    // Without the GIL (Python callables re-acquire it per call). The interrupt hook
    // re-acquires it to run the pending signal handlers; the first exception they raise
    // (KeyboardInterrupt on Ctrl-C) stops the run and is raised here.
    let signal: Mutex<Option<PyErr>> = Mutex::new(None);
    #[allow(clippy::redundant_closure_for_method_calls)]
    // the method path is not general over the lifetime
    let interrupt = || match Python::attach(|py| py.check_signals()) {
        Ok(()) => false,
        Err(e) => {
            if let Ok(mut first) = signal.lock() {
                first.get_or_insert(e);
            }
            true
        }
    };
    let result = py.detach(|| simulate_interruptible(&lp, &q0, &dq0, &opts, &interrupt));
    if let Some(err) = signal.lock().ok().and_then(|mut e| e.take()) {
        return Err(err);
    }
    let first = reference_error.lock().ok().and_then(|mut e| e.take());
    if let Some((axis, err)) = first {
        let e = PyValueError::new_err(format!(
            "invalid input references: the Python callable of axis {axis} raised {err}"
        ));
        e.set_cause(py, Some(err));
        return Err(e);
    }
    let run = result.map_err(to_py)?;

    let m = run.samples.len();
    let flat = |f: &dyn Fn(&smc_core::robot::Sample) -> &DVector<f64>| -> Vec<f64> {
        run.samples
            .iter()
            .flat_map(|s| f(s).iter().copied().collect::<Vec<_>>())
            .collect()
    };
    let st: Vec<f64> = run.samples.iter().map(|s| s.t).collect();
    let sq = rows(py, m, n, flat(&|s| &s.q));
    let sdq = rows(py, m, n, flat(&|s| &s.dq));
    let stau = rows(py, m, n, flat(&|s| &s.tau));
    let su = rows(py, m, n, flat(&|s| &s.u));
    let ssig = rows(py, m, n, flat(&|s| &s.sigma));
    let smode = mode_rows(
        py,
        m,
        n,
        run.samples
            .iter()
            .flat_map(|s| s.modes.iter().map(|&x| x as u8).collect::<Vec<_>>())
            .collect(),
    );
    let k = run.events.len();
    let et: Vec<f64> = run.events.iter().map(|e| e.t).collect();
    let eaxis: Vec<i64> = run
        .events
        .iter()
        .map(|e| e.axis.map_or(-1, |a| i64::try_from(a).unwrap_or(i64::MAX)))
        .collect();
    let ekind: Vec<u8> = run.events.iter().map(|e| e.kind as u8).collect();
    let eq: Vec<f64> = run
        .events
        .iter()
        .flat_map(|e| e.q.iter().copied().collect::<Vec<_>>())
        .collect();
    let edq: Vec<f64> = run
        .events
        .iter()
        .flat_map(|e| e.dq.iter().copied().collect::<Vec<_>>())
        .collect();
    let emode: Vec<u8> = run
        .events
        .iter()
        .flat_map(|e| e.modes.iter().map(|&x| x as u8).collect::<Vec<_>>())
        .collect();
    Ok((
        (st.into_pyarray(py), sq, sdq, stau, su, ssig, smode),
        (
            et.into_pyarray(py),
            eaxis.into_pyarray(py),
            ekind.into_pyarray(py),
            rows(py, k, n, eq),
            rows(py, k, n, edq),
            mode_rows(py, k, n, emode),
        ),
        run.steps,
    ))
}

/// Names of the robot event kinds and of the modes, indexed by their codes.
#[pyfunction]
fn robot_names() -> (Vec<&'static str>, Vec<&'static str>) {
    (
        Kind::ALL.iter().map(|k| k.name()).collect(),
        Mode::ALL.iter().map(|m| m.name()).collect(),
    )
}

/// Registers the `robot_*` functions in `cruise_smc._core`.
pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(robot_simulate, m)?)?;
    m.add_function(wrap_pyfunction!(robot_names, m)?)?;
    Ok(())
}

//! The robot models across the boundary: one frozen class per model, built with keyword
//! arguments and holding the core's validated model (`CartesianRobotModel`,
//! `TwoLinkArmModel`, `TorsionalModel`) or the Python callables of a user model
//! (`CallableModel`, which is itself the core `Model`, re-acquiring the GIL per call). Each
//! has getters for its parameters, `__repr__` and `__reduce__` (its type and constructor
//! arguments). Example 8's constants and the Cartesian robot's mismatch mapping and Theorem 5
//! rule are the core's, converted.

use crate::to_py;
use nalgebra::{DMatrix, DVector};
use numpy::{PyArray1, PyArray2, PyArrayMethods};
use pyo3::exceptions::PyTypeError;
use pyo3::prelude::*;
use pyo3::types::{PyTuple, PyType};
use smc_core::robot::{
    CartesianRobot, EXAMPLE8_ALPHA, EXAMPLE8_B, EXAMPLE8_BETA, EXAMPLE8_MASSES, EXAMPLE8_T_END,
    EXAMPLE8_TARGETS, EquivalentAxis, Model, Torsional, TwoLinkArm, equivalent_axes,
    theorem5_violations,
};
use smc_core::{Axis, CoreError};

/// A Python exception raised inside a callback, as a core error naming the callback.
pub(super) fn callback_error(name: &'static str, err: &PyErr) -> CoreError {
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

/// The Cartesian robot of the paper's eq. (31) (`smc_core::robot::CartesianRobot`): masses
/// `m1`, `m2`, `m3` (kg, > 0) and `g` (m/s², >= 0), validated by the core when built.
#[pyclass(frozen, module = "cruise_smc._core")]
pub struct CartesianRobotModel {
    #[pyo3(get)]
    m1: f64,
    #[pyo3(get)]
    m2: f64,
    #[pyo3(get)]
    m3: f64,
    #[pyo3(get)]
    g: f64,
    pub(super) model: CartesianRobot,
}

impl CartesianRobotModel {
    fn build((m1, m2, m3, g): (f64, f64, f64, f64)) -> Result<Self, CoreError> {
        Ok(Self {
            m1,
            m2,
            m3,
            g,
            model: CartesianRobot::new(m1, m2, m3, g)?,
        })
    }
}

#[pymethods]
impl CartesianRobotModel {
    #[new]
    #[pyo3(signature = (m1, m2, m3, g))]
    fn py_new(m1: f64, m2: f64, m3: f64, g: f64) -> PyResult<Self> {
        Self::build((m1, m2, m3, g)).map_err(to_py)
    }

    /// Degrees of freedom (3).
    #[getter]
    fn dof(&self) -> usize {
        self.model.dof()
    }

    /// `(m1 + m2 + m3, m2 + m3, m3)`, kg.
    #[getter]
    fn effective_masses(&self) -> [f64; 3] {
        self.model.effective_masses()
    }

    /// The gravity force on axis 3, `m3 g`, N.
    #[getter]
    fn weight(&self) -> f64 {
        self.model.weight()
    }

    /// The type and its constructor arguments.
    fn __reduce__<'py>(slf: &Bound<'py, Self>) -> (Bound<'py, PyType>, (f64, f64, f64, f64)) {
        let m = slf.get();
        (slf.get_type(), (m.m1, m.m2, m.m3, m.g))
    }

    fn __repr__(&self) -> String {
        format!(
            "CartesianRobotModel(m1={:?}, m2={:?}, m3={:?}, g={:?})",
            self.m1, self.m2, self.m3, self.g
        )
    }
}

/// The planar two-link arm with coupling scale `epsilon` (`smc_core::robot::TwoLinkArm`):
/// link masses `m1`, `m2` (kg), length `l1` and centres `lc1`, `lc2` (m), inertias `i1`, `i2`
/// (kg m²), in-plane gravity `g0` (m/s²), validated by the core when built.
#[pyclass(frozen, module = "cruise_smc._core")]
pub struct TwoLinkArmModel {
    #[pyo3(get)]
    m1: f64,
    #[pyo3(get)]
    m2: f64,
    #[pyo3(get)]
    l1: f64,
    #[pyo3(get)]
    lc1: f64,
    #[pyo3(get)]
    lc2: f64,
    #[pyo3(get)]
    i1: f64,
    #[pyo3(get)]
    i2: f64,
    #[pyo3(get)]
    g0: f64,
    #[pyo3(get)]
    epsilon: f64,
    pub(super) model: TwoLinkArm,
}

#[pymethods]
impl TwoLinkArmModel {
    #[new]
    #[pyo3(signature = (m1, m2, l1, lc1, lc2, i1, i2, g0, epsilon))]
    #[allow(clippy::too_many_arguments)]
    fn py_new(
        m1: f64,
        m2: f64,
        l1: f64,
        lc1: f64,
        lc2: f64,
        i1: f64,
        i2: f64,
        g0: f64,
        epsilon: f64,
    ) -> PyResult<Self> {
        let model =
            TwoLinkArm::new([m1, m2], l1, [lc1, lc2], [i1, i2], g0, epsilon).map_err(to_py)?;
        Ok(Self {
            m1,
            m2,
            l1,
            lc1,
            lc2,
            i1,
            i2,
            g0,
            epsilon,
            model,
        })
    }

    /// Degrees of freedom (2).
    #[getter]
    fn dof(&self) -> usize {
        self.model.dof()
    }

    /// The type and its constructor arguments.
    #[allow(clippy::type_complexity)]
    fn __reduce__<'py>(
        slf: &Bound<'py, Self>,
    ) -> (
        Bound<'py, PyType>,
        (f64, f64, f64, f64, f64, f64, f64, f64, f64),
    ) {
        let m = slf.get();
        let args = (m.m1, m.m2, m.l1, m.lc1, m.lc2, m.i1, m.i2, m.g0, m.epsilon);
        (slf.get_type(), args)
    }

    fn __repr__(&self) -> String {
        format!(
            "TwoLinkArmModel(m1={:?}, m2={:?}, l1={:?}, lc1={:?}, lc2={:?}, i1={:?}, i2={:?}, \
             g0={:?}, epsilon={:?})",
            self.m1, self.m2, self.l1, self.lc1, self.lc2, self.i1, self.i2, self.g0, self.epsilon
        )
    }
}

/// The torsional plant of Example 9 (`smc_core::robot::Torsional`): `inertia` `J` (kg m², > 0)
/// and physical viscous friction `damping` (N m s/rad, >= 0), validated by the core when built.
#[pyclass(frozen, module = "cruise_smc._core")]
pub struct TorsionalModel {
    #[pyo3(get)]
    inertia: f64,
    #[pyo3(get)]
    damping: f64,
    pub(super) model: Torsional,
}

#[pymethods]
impl TorsionalModel {
    #[new]
    #[pyo3(signature = (inertia, damping))]
    fn py_new(inertia: f64, damping: f64) -> PyResult<Self> {
        Ok(Self {
            inertia,
            damping,
            model: Torsional::new(inertia, damping).map_err(to_py)?,
        })
    }

    /// Degrees of freedom (1).
    #[getter]
    fn dof(&self) -> usize {
        self.model.dof()
    }

    /// The type and its constructor arguments.
    fn __reduce__<'py>(slf: &Bound<'py, Self>) -> (Bound<'py, PyType>, (f64, f64)) {
        let m = slf.get();
        (slf.get_type(), (m.inertia, m.damping))
    }

    fn __repr__(&self) -> String {
        format!(
            "TorsionalModel(inertia={:?}, damping={:?})",
            self.inertia, self.damping
        )
    }
}

/// A model given by Python callables `inertia(q)`, `coriolis(q, dq)`, `gravity(q)` returning
/// float64 arrays of shapes (n, n), (n, n) and (n,) (the Python wrapper converts and
/// reshapes), with `dof = n >= 1` and no friction. It is the core `Model` itself: each term
/// calls Python (re-acquiring the GIL) and is written into the closed loop's storage.
#[pyclass(frozen, module = "cruise_smc._core")]
pub struct CallableModel {
    #[pyo3(get)]
    inertia: Py<PyAny>,
    #[pyo3(get)]
    coriolis: Py<PyAny>,
    #[pyo3(get)]
    gravity: Py<PyAny>,
    #[pyo3(get)]
    dof: usize,
}

#[pymethods]
impl CallableModel {
    #[new]
    #[pyo3(signature = (inertia, coriolis, gravity, dof))]
    fn py_new(
        inertia: Bound<'_, PyAny>,
        coriolis: Bound<'_, PyAny>,
        gravity: Bound<'_, PyAny>,
        dof: usize,
    ) -> PyResult<Self> {
        for (name, f) in [
            ("inertia", &inertia),
            ("coriolis", &coriolis),
            ("gravity", &gravity),
        ] {
            if !f.is_callable() {
                return Err(PyTypeError::new_err(format!(
                    "{name} must be callable, got {}",
                    f.get_type().name()?
                )));
            }
        }
        if dof == 0 {
            return Err(to_py(CoreError::InvalidParameter {
                name: "dof",
                rule: "must be >= 1, got 0".to_string(),
            }));
        }
        Ok(Self {
            inertia: inertia.unbind(),
            coriolis: coriolis.unbind(),
            gravity: gravity.unbind(),
            dof,
        })
    }

    /// The type and its constructor arguments.
    #[allow(clippy::type_complexity)]
    fn __reduce__<'py>(
        slf: &Bound<'py, Self>,
    ) -> (Bound<'py, PyType>, (Py<PyAny>, Py<PyAny>, Py<PyAny>, usize)) {
        let py = slf.py();
        let m = slf.get();
        let args = (
            m.inertia.clone_ref(py),
            m.coriolis.clone_ref(py),
            m.gravity.clone_ref(py),
            m.dof,
        );
        (slf.get_type(), args)
    }

    fn __repr__(&self) -> String {
        format!("CallableModel(dof={})", self.dof)
    }
}

/// `out` made `(r, c)` (reallocated only when its shape differs) and filled from the 2-D
/// float64 array a callable returned.
fn matrix_into(
    name: &'static str,
    obj: &Bound<'_, PyAny>,
    out: &mut DMatrix<f64>,
) -> Result<(), CoreError> {
    let arr = obj
        .cast::<PyArray2<f64>>()
        .map_err(|_| input(name, "must return a 2-D float64 array"))?
        .readonly();
    let a = arr.as_array();
    let (r, c) = a.dim();
    if out.shape() != (r, c) {
        *out = DMatrix::zeros(r, c);
    }
    for ((i, j), v) in a.indexed_iter() {
        out[(i, j)] = *v;
    }
    Ok(())
}

/// [`matrix_into`] for a 1-D float64 array.
pub(super) fn vector_into(
    name: &'static str,
    obj: &Bound<'_, PyAny>,
    out: &mut DVector<f64>,
) -> Result<(), CoreError> {
    let arr = obj
        .cast::<PyArray1<f64>>()
        .map_err(|_| input(name, "must return a 1-D float64 array"))?
        .readonly();
    let a = arr.as_array();
    if out.len() != a.len() {
        *out = DVector::zeros(a.len());
    }
    for (o, v) in out.iter_mut().zip(a.iter()) {
        *o = *v;
    }
    Ok(())
}

impl CallableModel {
    /// `f(*args)` with the vectors as float64 arrays, and `write` applied to its result, under
    /// the GIL.
    fn call(
        name: &'static str,
        f: &Py<PyAny>,
        args: &[&DVector<f64>],
        write: impl FnOnce(&Bound<'_, PyAny>) -> Result<(), CoreError>,
    ) -> Result<(), CoreError> {
        Python::attach(|py| {
            let arrays: Vec<Bound<'_, PyArray1<f64>>> = args
                .iter()
                .map(|v| PyArray1::from_slice(py, v.as_slice()))
                .collect();
            let tuple = PyTuple::new(py, arrays).map_err(|e| callback_error(name, &e))?;
            let r = f
                .bind(py)
                .call1(tuple)
                .map_err(|e| callback_error(name, &e))?;
            write(&r)
        })
    }
}

impl Model for CallableModel {
    fn dof(&self) -> usize {
        self.dof
    }
    fn inertia_into(&self, q: &DVector<f64>, out: &mut DMatrix<f64>) -> Result<(), CoreError> {
        Self::call("inertia", &self.inertia, &[q], |r| {
            matrix_into("inertia", r, out)
        })
    }
    fn coriolis_into(
        &self,
        q: &DVector<f64>,
        dq: &DVector<f64>,
        out: &mut DMatrix<f64>,
    ) -> Result<(), CoreError> {
        Self::call("coriolis", &self.coriolis, &[q, dq], |r| {
            matrix_into("coriolis", r, out)
        })
    }
    fn gravity_into(&self, q: &DVector<f64>, out: &mut DVector<f64>) -> Result<(), CoreError> {
        Self::call("gravity", &self.gravity, &[q], |r| {
            vector_into("gravity", r, out)
        })
    }
}

/// A model argument: one of the model classes (a `TypeError` naming the argument otherwise).
#[derive(FromPyObject)]
pub(super) enum ModelArg<'py> {
    Cartesian(Bound<'py, CartesianRobotModel>),
    TwoLinkArm(Bound<'py, TwoLinkArmModel>),
    Torsional(Bound<'py, TorsionalModel>),
    Callable(Bound<'py, CallableModel>),
}

impl ModelArg<'_> {
    /// The core model it holds (or is).
    pub(super) fn model(&self) -> &dyn Model {
        match self {
            Self::Cartesian(m) => &m.get().model,
            Self::TwoLinkArm(m) => &m.get().model,
            Self::Torsional(m) => &m.get().model,
            Self::Callable(m) => m.get(),
        }
    }
}

fn triple(v: [f64; 3]) -> (f64, f64, f64) {
    (v[0], v[1], v[2])
}

/// Example 8's constants (`smc_core::robot::EXAMPLE8_*`): the robot, and per axis x, y, z the
/// injected frictions `b` (1/s), the authorities `alpha` (m/s²), the cruise speeds `|beta|`
/// (m/s) and the targets (m), and the horizon `t_end` (s).
#[pyclass(frozen, module = "cruise_smc._core")]
pub struct Example8 {
    #[pyo3(get)]
    robot: Py<CartesianRobotModel>,
    #[pyo3(get)]
    b: (f64, f64, f64),
    #[pyo3(get)]
    alpha: (f64, f64, f64),
    #[pyo3(get)]
    beta: (f64, f64, f64),
    #[pyo3(get)]
    targets: (f64, f64, f64),
    #[pyo3(get)]
    t_end: f64,
}

/// Example 8's constants.
#[pyfunction]
fn robot_example8(py: Python<'_>) -> PyResult<Example8> {
    let robot = CartesianRobotModel::build(EXAMPLE8_MASSES).map_err(to_py)?;
    Ok(Example8 {
        robot: Py::new(py, robot)?,
        b: triple(EXAMPLE8_B),
        alpha: triple(EXAMPLE8_ALPHA),
        beta: triple(EXAMPLE8_BETA),
        targets: triple(EXAMPLE8_TARGETS),
        t_end: EXAMPLE8_T_END,
    })
}

/// The exact one-axis equivalent of a coordinate of the Cartesian robot under a mismatched
/// nominal model (`smc_core::robot::EquivalentAxis`).
#[pyclass(frozen, module = "cruise_smc._core", name = "EquivalentAxis")]
pub struct PyEquivalentAxis(EquivalentAxis);

#[pymethods]
impl PyEquivalentAxis {
    /// `b / rho`, 1/s.
    #[getter]
    fn b(&self) -> f64 {
        self.0.b
    }
    /// `alpha / rho`, m/s².
    #[getter]
    fn alpha(&self) -> f64 {
        self.0.alpha
    }
    /// `beta`, m/s.
    #[getter]
    fn beta(&self) -> f64 {
        self.0.beta
    }
    /// `(gh - g + f) / mu`, m/s².
    #[getter]
    fn d(&self) -> f64 {
        self.0.d
    }
    /// True over nominal effective mass.
    #[getter]
    fn rho(&self) -> f64 {
        self.0.rho
    }
    /// Theorem 5 margin `alpha - b beta - |d|`, m/s².
    #[getter]
    fn margin(&self) -> f64 {
        self.0.margin()
    }

    fn __repr__(&self) -> String {
        let e = &self.0;
        format!(
            "EquivalentAxis(b={:?}, alpha={:?}, beta={:?}, d={:?}, rho={:?})",
            e.b, e.alpha, e.beta, e.d, e.rho
        )
    }
}

fn laws(axes: Vec<(f64, f64, f64, f64)>) -> PyResult<Vec<Axis>> {
    axes.into_iter()
        .map(|(b, alpha, beta, d)| Axis::new(b, alpha, beta, d))
        .collect::<Result<Vec<_>, _>>()
        .map_err(to_py)
}

/// `smc_core::robot::equivalent_axes`: x, y, z.
#[pyfunction]
#[allow(clippy::needless_pass_by_value)]
fn robot_equivalent_axes(
    truth: PyRef<'_, CartesianRobotModel>,
    nominal: PyRef<'_, CartesianRobotModel>,
    axes: Vec<(f64, f64, f64, f64)>,
    force: [f64; 3],
) -> PyResult<Vec<PyEquivalentAxis>> {
    let eq = equivalent_axes(&truth.model, &nominal.model, &laws(axes)?, force).map_err(to_py)?;
    Ok(eq.into_iter().map(PyEquivalentAxis).collect())
}

/// `smc_core::robot::theorem5_violations`: `(axis, message)` per coordinate outside Theorem 5.
#[pyfunction]
#[allow(clippy::needless_pass_by_value)]
fn robot_theorem5_violations(
    truth: PyRef<'_, CartesianRobotModel>,
    nominal: PyRef<'_, CartesianRobotModel>,
    axes: Vec<(f64, f64, f64, f64)>,
    force: [f64; 3],
) -> PyResult<Vec<(usize, String)>> {
    let bad =
        theorem5_violations(&truth.model, &nominal.model, &laws(axes)?, force).map_err(to_py)?;
    Ok(bad.iter().map(|v| (v.axis, v.to_string())).collect())
}

/// Registers the model classes, Example 8's constants and the mismatch functions.
pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<CartesianRobotModel>()?;
    m.add_class::<TwoLinkArmModel>()?;
    m.add_class::<TorsionalModel>()?;
    m.add_class::<CallableModel>()?;
    m.add_class::<Example8>()?;
    m.add_class::<PyEquivalentAxis>()?;
    m.add_function(wrap_pyfunction!(robot_example8, m)?)?;
    m.add_function(wrap_pyfunction!(robot_equivalent_axes, m)?)?;
    m.add_function(wrap_pyfunction!(robot_theorem5_violations, m)?)?;
    Ok(())
}

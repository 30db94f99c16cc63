//! `cruise_smc.simulate` across the boundary in one call: the arguments converted, the run
//! made ([`ExactRun::run`]) and the package's `Trajectory` made around it.
//!
//! Arguments of the common types that the package's checks pass unchanged (an `Axis`, a
//! tuple of two finite floats, finite floats or `None` for `t_end`, `settle_tol` and the
//! target, an `int` for `max_events`, no `memory_budget`, a `bool`) are converted here; any
//! other goes, with all the others, through the package's own checks
//! (`cruise_smc.trajectory._arguments`), which raise the package's errors or give the
//! converted values. The rules themselves stay where they were: types and shapes in the
//! package, numeric rules in the core.

use crate::BudgetArg;
use crate::exact::{ExactRun, Start};
use pyo3::intern;
use pyo3::prelude::*;
use pyo3::sync::PyOnceLock;
use pyo3::types::{PyBool, PyDict, PyFloat, PyInt, PyTuple, PyType};

/// What the package gives this module, looked up once (`cruise_smc.trajectory`).
struct Package {
    axis: Py<PyType>,
    trajectory: Py<PyType>,
    arguments: Py<PyAny>,
    new: Py<PyAny>,
}

static PACKAGE: PyOnceLock<Package> = PyOnceLock::new();

fn package(py: Python<'_>) -> PyResult<&Package> {
    PACKAGE.get_or_try_init(py, || {
        let m = py.import("cruise_smc.trajectory")?;
        Ok(Package {
            axis: m.getattr("Axis")?.cast_into::<PyType>()?.unbind(),
            trajectory: m.getattr("Trajectory")?.cast_into::<PyType>()?.unbind(),
            arguments: m.getattr("_arguments")?.unbind(),
            new: py
                .import("builtins")?
                .getattr("object")?
                .getattr("__new__")?
                .unbind(),
        })
    })
}

/// The converted arguments of a run, and the target the trajectory keeps.
struct Arguments<'py> {
    start: Start,
    t_end: Option<f64>,
    settle_tol: Option<f64>,
    max_events: u64,
    memory_budget: Option<BudgetArg>,
    sensitivity: bool,
    target: Bound<'py, PyAny>,
}

/// A float object holding a finite value.
fn finite(v: &Bound<'_, PyAny>) -> Option<f64> {
    let x = v.cast_exact::<PyFloat>().ok()?.value();
    x.is_finite().then_some(x)
}

/// `None`, or a float object holding a finite value.
fn optional(v: &Bound<'_, PyAny>) -> Option<Option<f64>> {
    if v.is_none() {
        Some(None)
    } else {
        finite(v).map(Some)
    }
}

/// The arguments, when each is of a type converted here as it is (`None` otherwise).
#[allow(clippy::too_many_arguments)]
fn direct<'py>(
    pkg: &Package,
    axis: &Bound<'py, PyAny>,
    x0: &Bound<'py, PyAny>,
    t_end: &Bound<'py, PyAny>,
    target: &Bound<'py, PyAny>,
    settle_tol: &Bound<'py, PyAny>,
    max_events: &Bound<'py, PyAny>,
    memory_budget: &Bound<'py, PyAny>,
    sensitivity: &Bound<'py, PyAny>,
) -> PyResult<Option<Arguments<'py>>> {
    let py = axis.py();
    if !axis.get_type().is(pkg.axis.bind(py)) || !memory_budget.is_none() {
        return Ok(None);
    }
    let Ok(sensitivity) = sensitivity.cast_exact::<PyBool>() else {
        return Ok(None);
    };
    let (Some(xd0), Some(t_end), Some(settle_tol)) =
        (finite(target), optional(t_end), optional(settle_tol))
    else {
        return Ok(None);
    };
    let Some(max_events) = max_events
        .cast_exact::<PyInt>()
        .ok()
        .and_then(|n| n.extract::<u64>().ok())
    else {
        return Ok(None);
    };
    let Ok(x0) = x0.cast_exact::<PyTuple>() else {
        return Ok(None);
    };
    let [Some(x1), Some(x2)] = (x0.len() == 2)
        .then(|| [0, 1].map(|i| x0.get_borrowed_item(i).ok().and_then(|v| finite(&v))))
        .unwrap_or([None, None])
    else {
        return Ok(None);
    };
    // An `Axis` holds its checked parameters as `_params`, a tuple of four floats.
    let (b, alpha, beta, d) = axis.getattr(intern!(py, "_params"))?.extract()?;
    Ok(Some(Arguments {
        start: Start {
            params: [b, alpha, beta, d],
            x: [x1, x2],
            reference: [xd0, 0.0],
        },
        t_end,
        settle_tol,
        max_events,
        memory_budget: None,
        sensitivity: sensitivity.is_true(),
        target: target.clone(),
    }))
}

/// The arguments through the package's checks (`cruise_smc.trajectory._arguments`).
#[allow(clippy::too_many_arguments)]
fn checked<'py>(
    pkg: &Package,
    axis: &Bound<'py, PyAny>,
    x0: &Bound<'py, PyAny>,
    t_end: &Bound<'py, PyAny>,
    target: &Bound<'py, PyAny>,
    settle_tol: &Bound<'py, PyAny>,
    max_events: &Bound<'py, PyAny>,
    memory_budget: &Bound<'py, PyAny>,
    sensitivity: &Bound<'py, PyAny>,
) -> PyResult<Arguments<'py>> {
    let py = axis.py();
    let args = (
        axis,
        x0,
        t_end,
        target,
        settle_tol,
        max_events,
        memory_budget,
        sensitivity,
    );
    #[allow(clippy::type_complexity)]
    let (params, x, reference, t_end, settle_tol, max_events, memory_budget, sensitivity, target): (
        (f64, f64, f64, f64),
        (f64, f64),
        (f64, f64),
        Option<f64>,
        Option<f64>,
        u64,
        Option<BudgetArg>,
        bool,
        Bound<'py, PyAny>,
    ) = pkg.arguments.bind(py).call1(args)?.extract()?;
    let (b, alpha, beta, d) = params;
    Ok(Arguments {
        start: Start {
            params: [b, alpha, beta, d],
            x: [x.0, x.1],
            reference: [reference.0, reference.1],
        },
        t_end,
        settle_tol,
        max_events,
        memory_budget,
        sensitivity,
        target,
    })
}

/// `cruise_smc.simulate(axis, x0, t_end, target=..., settle_tol=..., max_events=...,
/// memory_budget=..., sensitivity=...)`, its arguments in that order: the run of
/// [`ExactRun::run`] in a new `cruise_smc.Trajectory` (made as `object.__new__` makes it, its
/// attributes `axis`, `target`, `_run` and `_outcome` set in its `__dict__`).
#[pyfunction]
#[allow(clippy::too_many_arguments)]
pub(crate) fn simulate<'py>(
    axis: &Bound<'py, PyAny>,
    x0: &Bound<'py, PyAny>,
    t_end: &Bound<'py, PyAny>,
    target: &Bound<'py, PyAny>,
    settle_tol: &Bound<'py, PyAny>,
    max_events: &Bound<'py, PyAny>,
    memory_budget: &Bound<'py, PyAny>,
    sensitivity: &Bound<'py, PyAny>,
) -> PyResult<Bound<'py, PyAny>> {
    let py = axis.py();
    let pkg = package(py)?;
    let a = match direct(
        pkg,
        axis,
        x0,
        t_end,
        target,
        settle_tol,
        max_events,
        memory_budget,
        sensitivity,
    )? {
        Some(a) => a,
        None => checked(
            pkg,
            axis,
            x0,
            t_end,
            target,
            settle_tol,
            max_events,
            memory_budget,
            sensitivity,
        )?,
    };
    let run = ExactRun::run(
        py,
        a.start,
        a.t_end,
        a.settle_tol,
        a.max_events,
        a.memory_budget,
        a.sensitivity,
    )?;
    let tr = pkg.new.bind(py).call1((pkg.trajectory.bind(py),))?;
    let attrs = tr.getattr(intern!(py, "__dict__"))?.cast_into::<PyDict>()?;
    attrs.set_item(intern!(py, "axis"), axis)?;
    attrs.set_item(intern!(py, "target"), a.target)?;
    attrs.set_item(intern!(py, "_run"), Bound::new(py, run)?)?;
    attrs.set_item(intern!(py, "_outcome"), py.None())?;
    Ok(tr)
}

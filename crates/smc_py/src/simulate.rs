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

use crate::exact::{ExactRun, Start};
use crate::{BudgetArg, axis};
use pyo3::intern;
use pyo3::prelude::*;
use pyo3::sync::PyOnceLock;
use pyo3::types::{PyBool, PyDict, PyFloat, PyInt, PyTuple, PyType};
use smc_core::Axis;
use std::sync::Mutex;

/// What the package gives this module, looked up once (`cruise_smc.trajectory`).
struct Package {
    axis: Py<PyType>,
    arguments: Py<PyAny>,
    /// `object.__new__` and its arguments `(Trajectory,)`: a trajectory made without its
    /// `__init__`.
    new: Py<PyAny>,
    new_args: Py<PyTuple>,
    /// The defaults of `target` and `max_events`.
    zero: Py<PyAny>,
    max_events: Py<PyAny>,
}

static PACKAGE: PyOnceLock<Package> = PyOnceLock::new();

fn package(py: Python<'_>) -> PyResult<&Package> {
    PACKAGE.get_or_try_init(py, || {
        let m = py.import("cruise_smc.trajectory")?;
        Ok(Package {
            axis: m.getattr("Axis")?.cast_into::<PyType>()?.unbind(),
            arguments: m.getattr("_arguments")?.unbind(),
            new_args: PyTuple::new(py, [m.getattr("Trajectory")?.cast_into::<PyType>()?])?.unbind(),
            new: py
                .import("builtins")?
                .getattr("object")?
                .getattr("__new__")?
                .unbind(),
            zero: PyFloat::new(py, 0.0).into_any().unbind(),
            max_events: smc_core::DEFAULT_MAX_EVENTS
                .into_pyobject(py)?
                .into_any()
                .unbind(),
        })
    })
}

/// `t_end, target, settle_tol, max_events, memory_budget, sensitivity`, as given or their
/// defaults.
type Rest<'a, 'py> = [&'a Bound<'py, PyAny>; 6];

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

/// `None` (`Some(None)`), or a float object holding a finite value; `None` (the outer) for
/// anything else.
#[allow(clippy::option_option)]
fn optional(v: &Bound<'_, PyAny>) -> Option<Option<f64>> {
    if v.is_none() {
        Some(None)
    } else {
        finite(v).map(Some)
    }
}

/// The `_params` of the last `Axis` simulated and the core's axis made of them: a tuple of
/// floats never changes, so the same tuple object gives the same axis (an `Axis` given other
/// parameters holds another tuple, which is converted and checked again).
static LAST_AXIS: Mutex<Option<(Py<PyAny>, Axis)>> = Mutex::new(None);

/// The core's axis of an `Axis`'s `_params` (four floats `(b, alpha, beta, d)`), checked by
/// the core ([`axis`]) unless these very parameters were the last ones checked.
fn core_axis(params: &Bound<'_, PyAny>) -> PyResult<Axis> {
    if let Ok(last) = LAST_AXIS.try_lock()
        && let Some((p, a)) = last.as_ref()
        && params.is(p)
    {
        return Ok(*a);
    }
    let (b, alpha, beta, d) = params.extract()?;
    let a = axis(b, alpha, beta, d)?;
    // Kept only for a tuple of floats (what an `Axis` holds), whose values are fixed.
    if let Ok(t) = params.cast_exact::<PyTuple>()
        && t.iter().all(|v| v.is_exact_instance_of::<PyFloat>())
    {
        // The replaced tuple is released after the lock.
        let replaced = LAST_AXIS
            .try_lock()
            .ok()
            .map(|mut last| last.replace((params.clone().unbind(), a)));
        drop(replaced);
    }
    Ok(a)
}

/// The arguments, when each is of a type converted here as it is (`None` otherwise); an
/// omitted one is its default.
fn direct<'py>(
    pkg: &Package,
    axis: &Bound<'py, PyAny>,
    x0: &Bound<'py, PyAny>,
    given: [&Given<'py>; 6],
) -> PyResult<Option<Arguments<'py>>> {
    let py = axis.py();
    let [
        t_end,
        target,
        settle_tol,
        max_events,
        memory_budget,
        sensitivity,
    ] = given;
    let no_budget = match memory_budget {
        Given::Missing => true,
        Given::Value(v) => v.is_none(),
    };
    if !axis.get_type().is(pkg.axis.bind(py)) || !no_budget {
        return Ok(None);
    }
    let (Some(sensitivity), Some(xd0), Some(t_end), Some(settle_tol), Some(max_events)) = (
        sensitivity.map(false, |v| {
            v.cast_exact::<PyBool>().ok().map(PyBoolMethods::is_true)
        }),
        target.map(0.0, finite),
        t_end.map(None, optional),
        settle_tol.map(None, optional),
        max_events.map(smc_core::DEFAULT_MAX_EVENTS, |v| {
            v.cast_exact::<PyInt>().ok()?.extract::<u64>().ok()
        }),
    ) else {
        return Ok(None);
    };
    let Ok(x0) = x0.cast_exact::<PyTuple>() else {
        return Ok(None);
    };
    if x0.len() != 2 {
        return Ok(None);
    }
    let [Some(x1), Some(x2)] =
        [0, 1].map(|i| x0.get_borrowed_item(i).ok().and_then(|v| finite(&v)))
    else {
        return Ok(None);
    };
    // An `Axis` holds its checked parameters as `_params`, a tuple of four floats.
    let axis = core_axis(&axis.getattr(intern!(py, "_params"))?)?;
    let target = match target {
        Given::Missing => pkg.zero.bind(py).clone(),
        Given::Value(v) => v.clone(),
    };
    Ok(Some(Arguments {
        start: Start {
            axis,
            x: [x1, x2],
            reference: [xd0, 0.0],
        },
        t_end,
        settle_tol,
        max_events,
        memory_budget: None,
        sensitivity,
        target,
    }))
}

/// The arguments through the package's checks (`cruise_smc.trajectory._arguments`).
fn checked<'py>(
    pkg: &Package,
    axis: &Bound<'py, PyAny>,
    x0: &Bound<'py, PyAny>,
    rest: Rest<'_, 'py>,
) -> PyResult<Arguments<'py>> {
    let py = axis.py();
    let [
        t_end,
        target,
        settle_tol,
        max_events,
        memory_budget,
        sensitivity,
    ] = rest;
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
            axis: crate::axis(b, alpha, beta, d)?,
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

/// An argument as the caller gave it (`None` included), or `Missing` when omitted: the
/// package's defaults apply to omitted arguments only (an explicit `target=None` is refused as
/// any other non-number is).
pub(crate) enum Given<'py> {
    Missing,
    Value(Bound<'py, PyAny>),
}

impl<'a, 'py> FromPyObject<'a, 'py> for Given<'py> {
    type Error = std::convert::Infallible;

    fn extract(obj: Borrowed<'a, 'py, PyAny>) -> Result<Self, Self::Error> {
        Ok(Given::Value(obj.to_owned()))
    }
}

impl<'py> Given<'py> {
    /// `default` for an omitted argument, else what `convert` makes of the object given.
    fn map<T>(
        &self,
        default: T,
        convert: impl FnOnce(&Bound<'py, PyAny>) -> Option<T>,
    ) -> Option<T> {
        match self {
            Given::Missing => Some(default),
            Given::Value(v) => convert(v),
        }
    }

    /// The object given, or `default()` for an omitted argument.
    fn or(
        self,
        default: impl FnOnce() -> PyResult<Bound<'py, PyAny>>,
    ) -> PyResult<Bound<'py, PyAny>> {
        match self {
            Given::Missing => default(),
            Given::Value(v) => Ok(v),
        }
    }
}

/// Simulate one axis exactly, event by event (no step size, no tolerance).
///
/// Parameters
/// ----------
/// axis : Axis
///     Plant and controller parameters.
/// x0 : array_like, shape (2,)
///     Initial absolute state (position, velocity) at t = 0.
/// t_end : float or None
///     Horizon, s (>= 0). ``None`` requires ``settle_tol``.
/// target : float or Reference, default 0.0
///     Regulator target ``xd`` (position units) or a :class:`Reference` to track.
/// settle_tol : float or None
///     Certified settling tolerance on ``|x1 - xd|`` (> 0): stop at the exact first instant
///     with ``V_d <= (alpha - |d|) * settle_tol``, after which ``|x1 - xd| <= settle_tol``
///     forever (status ``"settled"``).
/// max_events : int, default 1_000_000
///     Bound on the events after the start (the terminal one excluded). A run that needs
///     more events before its horizon or settling instant stops with status
///     ``"max_events"`` at its last event and keeps what it computed; a run that ends within
///     the bound ends normally. Its worst case with the arrays made of it on access,
///     ``(max_events + 2) * (EVENT_BYTES + ARRAY_BYTES)`` bytes (32 + 142 per event), must fit
///     in the memory budget.
/// memory_budget : int, str or None
///     Bytes (or a size such as ``"512M"``, ``"25%"``) this run may hold at most; default
///     the environment variable ``CRUISE_SMC_MEMORY_BUDGET``, else 50% of the physical
///     memory (:mod:`cruise_smc.memory`).
/// sensitivity : bool, default False
///     Also compute the exact derivatives of every event with respect to
///     ``(x1(0), x2(0), b, alpha, beta, d)`` (:attr:`Trajectory.sensitivity`,
///     :attr:`Trajectory.sensitivity_flags`, ``Trajectory.sample(times, sensitivity=True)``).
///     The core then holds :data:`SENSITIVITY_BYTES` (152) more bytes per event, and the
///     memory check of ``max_events`` counts them.
///
/// Returns
/// -------
/// Trajectory
///     Events from ``start`` to one terminal event ``end`` (at ``t_end``), ``settled`` or
///     ``max_events``.
///
/// Raises
/// ------
/// TypeError
///     ``axis`` is not an :class:`Axis`, ``target`` neither a real nor a :class:`Reference`,
///     or an argument is not a number.
/// ValueError
///     ``x0`` not of shape (2,) or not finite, ``t_end`` negative or not finite,
///     ``settle_tol`` not positive, both ``t_end`` and ``settle_tol`` missing,
///     ``max_events`` negative or too large for the memory budget (the message gives the
///     bytes needed and the budget); the message names the argument.
/// KeyboardInterrupt
///     Ctrl-C during a long run (served every few thousand events, well within 0.5 s); no
///     partial run is returned.
/// RuntimeError
///     An internal error of the core (a panic), never a crash.
///
/// Examples
/// --------
/// >>> import cruise_smc as cs
/// >>> tr = cs.simulate(cs.Axis.from_physical(0.0206, 0.05, 0.1, 1.0), (0.5, 1.5), 5.0)
/// >>> tr.kind[:3].tolist()
/// ['start', 'slide_start', 'slide_end']
///
/// (`cruise_smc._core.simulate`: the run of `ExactRun::run` in a new `cruise_smc.Trajectory`,
/// made as `object.__new__` makes it, with its `_run` set in its `__dict__`; the run holds
/// the axis and a float target, which the trajectory reads from it on first access.)
#[pyfunction]
#[pyo3(
    signature = (axis, x0, t_end=Given::Missing, *, target=Given::Missing, settle_tol=Given::Missing, max_events=Given::Missing, memory_budget=Given::Missing, sensitivity=Given::Missing),
    text_signature = "(axis, x0, t_end=None, *, target=0.0, settle_tol=None, max_events=1000000, memory_budget=None, sensitivity=False)"
)]
#[allow(
    clippy::too_many_arguments,
    clippy::doc_markdown,
    clippy::doc_link_with_quotes,
    clippy::needless_pass_by_value
)]
pub(crate) fn simulate<'py>(
    axis: &Bound<'py, PyAny>,
    x0: &Bound<'py, PyAny>,
    t_end: Given<'py>,
    target: Given<'py>,
    settle_tol: Given<'py>,
    max_events: Given<'py>,
    memory_budget: Given<'py>,
    sensitivity: Given<'py>,
) -> PyResult<Bound<'py, PyAny>> {
    let py = axis.py();
    let pkg = package(py)?;
    let given = [
        &t_end,
        &target,
        &settle_tol,
        &max_events,
        &memory_budget,
        &sensitivity,
    ];
    let a = if let Some(a) = direct(pkg, axis, x0, given)? {
        a
    } else {
        let none = || Ok(py.None().into_bound(py));
        let t_end = t_end.or(none)?;
        let settle_tol = settle_tol.or(none)?;
        let memory_budget = memory_budget.or(none)?;
        let target = target.or(|| Ok(pkg.zero.bind(py).clone()))?;
        let max_events = max_events.or(|| Ok(pkg.max_events.bind(py).clone()))?;
        let sensitivity = sensitivity.or(|| Ok(PyBool::new(py, false).to_owned().into_any()))?;
        let args = [
            &t_end,
            &target,
            &settle_tol,
            &max_events,
            &memory_budget,
            &sensitivity,
        ];
        checked(pkg, axis, x0, args)?
    };
    // With a float target the run holds the axis and the target (no reference cycle through
    // a float): the trajectory reads them from it on first access.
    let float_target = a.target.is_exact_instance_of::<PyFloat>();
    let owner = float_target.then(|| (axis.clone().unbind(), a.target.clone().unbind()));
    let run = ExactRun::run(
        py,
        a.start,
        a.t_end,
        a.settle_tol,
        a.max_events,
        a.memory_budget,
        a.sensitivity,
        owner,
    )?;
    let tr = pkg.new.bind(py).call1(pkg.new_args.bind(py))?;
    let attrs = tr.getattr(intern!(py, "__dict__"))?.cast_into::<PyDict>()?;
    if !float_target {
        attrs.set_item(intern!(py, "axis"), axis)?;
        attrs.set_item(intern!(py, "target"), a.target)?;
    }
    attrs.set_item(intern!(py, "_run"), Bound::new(py, run)?)?;
    Ok(tr)
}

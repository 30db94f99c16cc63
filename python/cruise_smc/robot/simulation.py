"""One robot run: :func:`simulate` (the event-driven DOP853 integrator of the core), the
:class:`RobotTrajectory` it returns, and the paper's Example 8."""

from __future__ import annotations

import dataclasses
import pickle
import warnings
from collections.abc import Sequence
from functools import cached_property
from typing import TYPE_CHECKING, Any, NamedTuple, NoReturn

import numpy as np
import numpy.typing as npt

from .. import _core, _pickled
from .. import memory as _memory
from .._validate import count, real, real_array
from ..axis import Axis
from ..errors import InvalidInputError, InvalidParameterError, Theorem5Warning
from ..reference import Reference
from . import _EX8, EXAMPLE8_TARGETS, KIND_NAMES, MODE_NAMES, FloatArray
from .models import CartesianRobot, Disturbance, Model, PythonModel, TorsionalPlant, TwoLinkArm
from .theorem5 import _check_theorem5, _example8_axes

if TYPE_CHECKING:
    pass


@dataclasses.dataclass(frozen=True)
class _ReferenceAt:
    """``ref`` as the core calls it, ``f(t) -> (xd, xd', xd'')``."""

    ref: Reference

    def __call__(self, t: float) -> tuple[float, float, float]:
        xd, vd, ad = self.ref.evaluate(np.array([t]))
        return float(xd[0]), float(vd[0]), float(ad[0])


def _frozen(a: npt.NDArray[Any]) -> npt.NDArray[Any]:
    a.setflags(write=False)
    return a


class RobotTrajectory:
    """A simulated n-DOF run: time series at the sample times and the events.

    A thin class over the core's run (``cruise_smc._core.RobotRun``): every array below is made
    once, on first access, and is read-only; kinds and modes are held as one-byte codes
    (``*_code``), the string arrays are made from them on first access. Equality is identity.
    A run of :func:`simulate` pickles with its inputs (the models, axes, targets,
    disturbance, start, horizon, options and sample times): its load simulates it again
    from them and the core refuses (``InvalidInputError``, naming the first column and row)
    any array that is not the replay's bit for bit, so a loaded run is the run of its inputs
    on this build; it costs what the simulation cost. Its inputs must pickle (a
    :class:`PythonModel`, :class:`Reference` or :meth:`Disturbance.callable` made of
    module-level functions does; lambdas do not).

    Attributes
    ----------
    t : ndarray, shape (m,), float64
        Sample times, s (those up to the final time).
    q : ndarray, shape (m, n), float64
        Positions, m or rad (absolute coordinates).
    dq : ndarray, shape (m, n), float64
        Velocities, m/s or rad/s (absolute coordinates).
    tau : ndarray, shape (m, n), float64
        Applied generalized forces (N or N m).
    u : ndarray, shape (m, n), float64
        Axis commands ``-alpha s + b xd' + xd''`` (equivalent control while sliding), m/s² or
        rad/s².
    sigma : ndarray, shape (m, n), float64
        ``beta sgn(e1) + e2`` per axis, m/s or rad/s.
    mode : ndarray, shape (m, n), str
        Mode of every axis: ``sigma+``, ``sigma-``, ``slide+``, ``slide-``, ``rest``.
    mode_code : ndarray, shape (m, n), uint8
        The same as codes, indices into ``MODE_NAMES`` (the core's table).
    event_t : ndarray, shape (k,), float64
        Event times, s: ``start`` first, one terminal event last.
    event_axis : ndarray, shape (k,), int64
        Axis of each event (-1 for ``start`` and the terminal event).
    event_kind : ndarray, shape (k,), str
        ``start``, ``switch``, ``axis``, ``slide_start``, ``slide_end``, ``slide_exit``,
        ``rest_start``, ``accumulation`` (a detected accumulation of switchings continued at
        its limit), ``ambiguous`` / ``inconsistent`` (after an event where several / no
        sliding sets were consistent: the rule's choice or the fallback was taken) and one
        terminal ``end``, ``max_events``, ``max_steps``, ``step_size_underflow``,
        ``non_finite`` or ``unresolved`` (an accumulation with no consistent sliding set at
        its limit); the core's ``interrupted`` never reaches Python: an interrupted run
        raises ``KeyboardInterrupt`` instead, see :func:`simulate`.
    event_kind_code : ndarray, shape (k,), uint8
        The same as codes, indices into ``KIND_NAMES`` (the core's table).
    event_q : ndarray, shape (k, n), float64
        Positions after each event, m or rad.
    event_dq : ndarray, shape (k, n), float64
        Velocities after each event, m/s or rad/s.
    event_mode : ndarray, shape (k, n), str
        Every axis's mode after each event.
    event_mode_code : ndarray, shape (k, n), uint8
        The same as codes.
    status : str
        The terminal event's kind.
    steps : int
        Step attempts of the integrator.
    axes : tuple of Axis
        The per-axis laws.
    targets : tuple of float or Reference
        The constant targets (m or rad) or tracking references of the axes.
    """

    _run: _core.RobotRun
    axes: tuple[Axis, ...]
    targets: tuple[float | Reference, ...]

    def __init__(
        self,
        run: _core.RobotRun,
        axes: Sequence[Axis] = (),
        targets: Sequence[float | Reference] = (),
    ) -> None:
        if not isinstance(run, _core.RobotRun):
            raise TypeError(f"run must be a core robot run, got {type(run).__name__}")
        object.__setattr__(self, "_run", run)
        object.__setattr__(self, "axes", tuple(axes))
        object.__setattr__(self, "targets", tuple(targets))

    def __setattr__(self, name: str, value: Any) -> NoReturn:
        raise dataclasses.FrozenInstanceError(f"cannot assign to field {name!r}")

    def __delattr__(self, name: str) -> NoReturn:
        raise dataclasses.FrozenInstanceError(f"cannot delete field {name!r}")

    def __reduce__(self) -> tuple[Any, ...]:
        inputs = self.__dict__.get("_inputs")
        if inputs is None:
            raise pickle.PicklingError(
                "a RobotTrajectory pickles with the inputs of its run (its load simulates it "
                "again); this one wraps a bare core run: pickle a run of simulate()"
            )
        return (_load, (_pickled.pack(self._run.__reduce__()[1]), _pickled.pack(inputs)))

    @property
    def t(self) -> FloatArray:
        return self._run.t

    @property
    def q(self) -> FloatArray:
        return self._run.q

    @property
    def dq(self) -> FloatArray:
        return self._run.dq

    @property
    def tau(self) -> FloatArray:
        return self._run.tau

    @property
    def u(self) -> FloatArray:
        return self._run.u

    @property
    def sigma(self) -> FloatArray:
        return self._run.sigma

    @property
    def mode_code(self) -> npt.NDArray[np.uint8]:
        return self._run.mode_code

    @cached_property
    def mode(self) -> npt.NDArray[np.str_]:
        return _frozen(MODE_NAMES[self._run.mode_code])

    @property
    def event_t(self) -> FloatArray:
        return self._run.event_t

    @property
    def event_axis(self) -> npt.NDArray[np.int64]:
        return self._run.event_axis

    @property
    def event_kind_code(self) -> npt.NDArray[np.uint8]:
        return self._run.event_kind_code

    @cached_property
    def event_kind(self) -> npt.NDArray[np.str_]:
        return _frozen(KIND_NAMES[self._run.event_kind_code])

    @property
    def event_q(self) -> FloatArray:
        return self._run.event_q

    @property
    def event_dq(self) -> FloatArray:
        return self._run.event_dq

    @property
    def event_mode_code(self) -> npt.NDArray[np.uint8]:
        return self._run.event_mode_code

    @cached_property
    def event_mode(self) -> npt.NDArray[np.str_]:
        return _frozen(MODE_NAMES[self._run.event_mode_code])

    @property
    def status(self) -> str:
        return self._run.status

    @property
    def steps(self) -> int:
        return self._run.steps

    def __repr__(self) -> str:
        # The core's counts (no array is made): RobotRun(dof=.., samples=.., events=.., ...).
        return "RobotTrajectory" + repr(self._run).removeprefix("RobotRun")

    def to_control(self, times: Any = None, *, unit: str = "m") -> Any:
        """The run as a ``control.TimeResponseData`` (python-control).

        States and outputs ``q1 (m)``, ..., ``dq1 (m/s)``, ... (positions, then velocities),
        inputs ``tau1 (N)``, ... (the applied generalized forces); the units are in the signal
        labels. A robot run holds its samples only (no dense output between them): choose
        them with ``simulate(..., samples=...)``.

        Parameters
        ----------
        times : array_like, shape (m,), optional
            Sample times of the run (a subset of :attr:`t`), s; default all of :attr:`t`.
        unit : {"m", "rad"}, default "m"
            The position unit of the plant: ``"m"`` (e.g. :class:`CartesianRobot`: velocities
            in m/s, forces in N) or ``"rad"`` (e.g. :class:`TwoLinkArm`,
            :class:`TorsionalPlant`: rad/s, N m).

        Returns
        -------
        control.TimeResponseData

        Raises
        ------
        ImportError
            python-control is not installed (``pip install 'cruise_smc[control]'``).
        TypeError, ValueError
            ``times`` not real numbers, not 1-D, not finite, or a time that is not a sample
            of the run; ``unit`` not ``"m"`` or ``"rad"``.
        """
        from .._control import grid, response, sample_index
        from .plots import _units

        pos, vel, force = _units(unit)
        t = self.t
        ts = grid(float(t[-1]) if t.size else 0.0, t, t if times is None else times)
        rule = (
            "must be sample times of the run (its attribute t): a robot run has no "
            "dense output; choose the samples with simulate(..., samples=...)"
        )
        idx = sample_index(t, ts, rule)
        n = self.q.shape[1]
        return response(
            ts,
            np.hstack([self.q[idx], self.dq[idx]]),
            self.tau[idx],
            [f"q{i + 1} ({pos})" for i in range(n)] + [f"dq{i + 1} ({vel})" for i in range(n)],
            [f"tau{i + 1} ({force})" for i in range(n)],
            f"cruise_smc robot run (status {self.status})",
            "cruise_smc.robot",
        )

    def axis_events(self, i: int) -> tuple[FloatArray, npt.NDArray[np.str_]]:
        """Times (s, float64, shape (j,)) and kinds (str, shape (j,)) of the events of axis ``i``.

        ``start`` and the terminal event belong to no axis and are not included.
        """
        sel = self.event_axis == i
        return self.event_t[sel], self.event_kind[sel]


_MAX_EVENTS = 100_000
_MAX_STEPS = 100_000
_REST_FRACTION = 0.0


def _check_model(name: str, model: Any) -> None:
    if isinstance(model, type) or not isinstance(
        model, CartesianRobot | TwoLinkArm | TorsionalPlant | PythonModel
    ):
        what = f"the class {model.__name__}" if isinstance(model, type) else type(model).__name__
        raise TypeError(
            f"{name} must be a model instance (CartesianRobot, TwoLinkArm, TorsionalPlant or "
            f"PythonModel), got {what}"
        )


def simulate(
    plant: Model,
    axes: Sequence[Axis],
    q0: npt.ArrayLike,
    dq0: npt.ArrayLike,
    t_end: float,
    *,
    nominal: Model | None = None,
    targets: Sequence[float | Reference] | None = None,
    references: Sequence[Reference] | None = None,
    disturbance: Disturbance | None = None,
    rtol: float = 1e-10,
    atol: float = 1e-12,
    max_events: int = _MAX_EVENTS,
    max_steps: int = _MAX_STEPS,
    samples: int | npt.ArrayLike = 501,
    rest_fraction: float = _REST_FRACTION,
    strict: bool = False,
    memory_budget: _memory.MemoryBudget = None,
) -> RobotTrajectory:
    """Simulates the decoupled closed loop of an n-DOF mechanism.

    Parameters
    ----------
    plant : CartesianRobot, TwoLinkArm, TorsionalPlant or PythonModel
        The true plant.
    axes : sequence of Axis, length n
        Per-axis laws ``(b, alpha, beta)`` (Theorem 5 holds per axis). ``Axis.d`` must be 0:
        disturbances come from ``disturbance``.
    q0, dq0 : array_like, shape (n,)
        Initial positions (m or rad) and velocities (m/s or rad/s), absolute.
    t_end : float
        Horizon, s (>= 0).
    nominal : model, optional
        The model the decoupling law uses; default the plant itself (perfect decoupling).
    targets : sequence of float or Reference, length n, optional
        Constant targets (m or rad) or tracking references per axis; default all 0.
    references : sequence of Reference, length n, optional
        Tracking references (Corollary 7) for every axis; an alternative to ``targets``
        (give one of the two).
    disturbance : Disturbance, optional
        External generalized force on the true plant (N or N m), length n.
    rtol, atol : float
        DOP853 tolerances on the error state ``(q - xd, q' - xd')`` (``1e-15 <= rtol < 1``,
        ``atol > 0``, in the units of the error).
    max_events : int
        Bound on the events after the start (the oscillation phase has ~``exp(b t/3)``
        switches up to ``t``); the run then stops with status ``max_events``.
    max_steps : int
        Bound on the step attempts (status ``max_steps``). The default keeps a stiff plant
        (e.g. masses of 1e-6 kg under Example 8's law) to about 10 s before it stops with
        status ``max_steps``; Example 8 over [0, 10] s takes about 1100 steps.
    samples : int or array_like
        Number of uniform sample times in ``[0, t_end]``, or the times themselves
        (non-decreasing, s).
    rest_fraction : float
        Optional rest rule: an axis crossing at ``|e2| <= rest_fraction * beta`` where the
        equivalent control at the origin lies in [-1, 1] puts the axis at rest (event
        ``rest_start``). In ``[0, 1)``; default 0 (off): a geometric accumulation of
        switchings in finite time (which coupling can produce) is detected and continued at
        its limit without it (event ``accumulation``).
    strict : bool
        Refuse (``ValueError``) instead of warning when a mismatched nominal model maps an
        axis outside Theorem 5 (see Warns).
    memory_budget : int or str, optional
        Bytes the run may use at most (an int, or a size such as ``"512M"``; default the
        environment variable ``CRUISE_SMC_MEMORY_BUDGET``, else 50% of the physical memory;
        see :mod:`cruise_smc.memory`). The run's worst case, ``(max_events + 2)`` events and
        the samples at the core's bytes per event and per sample (``n`` positions,
        velocities and modes per event, five vectors and the modes per sample, stored and as
        columns), is checked before it starts.

    Returns
    -------
    RobotTrajectory
        Samples at the requested times up to the final time, and every event.

    Warns
    -----
    Theorem5Warning
        When the plant and the nominal model are :class:`CartesianRobot` instances, the
        targets constant and the disturbance absent or :meth:`Disturbance.constant` (the cases
        where the mismatch maps each coordinate onto an exact axis, :func:`equivalent_axes`),
        one warning per coordinate whose equivalent axis ``(b/rho, alpha/rho, beta, d)``
        violates Theorem 5, ``alpha/rho > (b/rho) beta + |d|``, i.e. ``alpha - b beta >
        rho |d|`` (the core's rule, :func:`theorem5_violations`), naming the axis and the
        numbers: its sliding lines do not exist and it need not reach its target (e.g. the
        nominal masses (8, 7, 6) kg of Example 8 let z fall to -84.6 m by t = 10 s with status
        ``end``). Coupled models, tracking and time-varying disturbances are not checked.

    Raises
    ------
    TypeError
        A value has the wrong type.
    ValueError
        Wrong dimensions (axes, targets, q0, nominal of another size), invalid parameters, a
        non-symmetric-positive-definite inertia at an evaluated state, a failing callable;
        with ``strict=True``, an axis mapped outside Theorem 5 (the warning's text); a run
        whose worst-case memory exceeds ``memory_budget``, refused before it starts (``invalid
        input max_events: a robot run of 3 degrees of freedom with up to max_events = ...
        events and ... samples needs N bytes (...), more than the memory budget of ...``,
        naming ``samples`` when the samples take the larger share).
        An exploding plant is not an error: the run stops with status ``non_finite`` or
        ``step_size_underflow``.
    KeyboardInterrupt
        Ctrl-C during the run: the run goes through the package's guard, which checks
        Python's signal handlers every 10 ms while the core integrates without the GIL and
        cancels the run on Ctrl-C; the core stops before its next step (core status
        ``interrupted``), and the exception is raised here, the partial run discarded.
        Measured: within ~10 ms, with the built-in models and with a :class:`PythonModel` of
        ~1 ms per step; slower callables add at most one step's worth of calls.
    RuntimeError
        An internal error of the Rust core (a panic), with its message; never
        ``pyo3_runtime.PanicException``.
    """
    return _simulate(
        plant,
        axes,
        q0,
        dq0,
        t_end,
        nominal=nominal,
        targets=targets,
        references=references,
        disturbance=disturbance,
        rtol=rtol,
        atol=atol,
        max_events=max_events,
        max_steps=max_steps,
        samples=samples,
        rest_fraction=rest_fraction,
        strict=strict,
        memory_budget=memory_budget,
        stacklevel=4,
    )


def _simulate(
    plant: Model,
    axes: Sequence[Axis],
    q0: npt.ArrayLike,
    dq0: npt.ArrayLike,
    t_end: float,
    *,
    nominal: Model | None,
    targets: Sequence[float | Reference] | None,
    references: Sequence[Reference] | None,
    disturbance: Disturbance | None,
    rtol: float,
    atol: float,
    max_events: int,
    max_steps: int,
    samples: int | npt.ArrayLike,
    rest_fraction: float,
    strict: bool,
    stacklevel: int,
    memory_budget: _memory.MemoryBudget = None,
) -> RobotTrajectory:
    """:func:`simulate`, warning ``stacklevel`` frames up (the caller of the public function)."""
    _check_model("plant", plant)
    if nominal is not None:
        _check_model("nominal", nominal)
    n = plant.dof
    nominal = plant if nominal is None else nominal
    axes = tuple(axes)
    _check_axes(axes)
    if references is not None:
        if targets is not None:
            raise InvalidInputError("targets, references", "give one of them, not both")
        for i, ref in enumerate(references):
            if not isinstance(ref, Reference):
                raise TypeError(f"references[{i}] must be a cruise_smc.Reference")
        targets = tuple(references)
    tg: tuple[float | Reference, ...] = (0.0,) * n if targets is None else tuple(targets)
    for i, r in enumerate(tg):
        if not isinstance(r, Reference):
            real(f"targets[{i}]", r)
    t_end_f = real("t_end", t_end)
    if isinstance(samples, int | np.integer) and not isinstance(samples, bool):
        k = count("samples", samples)
        # The run's worst case, checked before the sample times are made.
        _core.robot_check_memory(n, count("max_events", max_events), k, _memory._arg(memory_budget))
        times = np.linspace(0.0, max(t_end_f, 0.0), max(k, 1)) if k else np.zeros(0)
    else:
        times = real_array("samples", samples, (None,))
    if not isinstance(strict, bool):
        raise TypeError(f"strict must be a bool, got {type(strict).__name__}")
    _check_theorem5(plant, nominal, axes, tg, disturbance, strict, stacklevel)
    inputs = _Inputs(
        plant,
        nominal,
        axes,
        tg,
        disturbance,
        real_array("q0", q0, (None,)),
        real_array("dq0", dq0, (None,)),
        t_end_f,
        real("rtol", rtol),
        real("atol", atol),
        count("max_events", max_events),
        count("max_steps", max_steps),
        np.ascontiguousarray(times, dtype=np.float64),
        real("rest_fraction", rest_fraction),
    )
    run = _core.robot_simulate(**inputs.core_arguments(), memory_budget=_memory._arg(memory_budget))
    return _with_inputs(run, inputs)


class _Inputs(NamedTuple):
    """What a robot run was made from, as :func:`simulate` validated it: what the run
    pickles, and what its load simulates again."""

    plant: Model
    nominal: Model
    axes: tuple[Axis, ...]
    targets: tuple[float | Reference, ...]
    disturbance: Disturbance | None
    q0: FloatArray
    dq0: FloatArray
    t_end: float
    rtol: float
    atol: float
    max_events: int
    max_steps: int
    samples: FloatArray
    rest_fraction: float

    def core_arguments(self) -> dict[str, Any]:
        """The arguments of ``_core.robot_simulate`` (the types checked: a loaded run's
        inputs come from a pickle; their values are checked by the core)."""
        _check_model("plant", self.plant)
        _check_model("nominal", self.nominal)
        for name in ("axes", "targets"):
            if not isinstance(getattr(self, name), tuple):
                raise TypeError(f"{name} must be a tuple")
        _check_axes(self.axes)
        d = self.disturbance
        if d is not None and not isinstance(d, Disturbance):
            raise TypeError(f"disturbance must be a Disturbance, got {type(d).__name__}")
        refs = [
            _ReferenceAt(r) if isinstance(r, Reference) else real(f"targets[{i}]", r)
            for i, r in enumerate(self.targets)
        ]
        return {
            "plant": self.plant._model,
            "nominal": self.nominal._model,
            "axes": [(a.b, a.alpha, a.beta) for a in self.axes],
            "references": refs,
            "disturbance": None if d is None else d._spec(),
            "q0": self.q0,
            "dq0": self.dq0,
            "t_end": self.t_end,
            "rtol": self.rtol,
            "atol": self.atol,
            "max_events": self.max_events,
            "max_steps": self.max_steps,
            "samples": self.samples,
            "rest_fraction": self.rest_fraction,
        }


def _check_axes(axes: tuple[Any, ...]) -> None:
    """Axes of the n-DOF law: :class:`Axis` objects with ``d = 0``."""
    for i, ax in enumerate(axes):
        if not isinstance(ax, Axis):
            raise TypeError(f"axes[{i}] must be a cruise_smc.Axis, got {type(ax).__name__}")
        if ax.d != 0.0:
            raise InvalidParameterError(
                f"axes[{i}].d",
                "must be 0: the n-DOF law has no matched d; pass the external force as "
                "disturbance=",
            )


def _with_inputs(run: _core.RobotRun, inputs: _Inputs) -> RobotTrajectory:
    out = RobotTrajectory(run, inputs.axes, inputs.targets)
    object.__setattr__(out, "_inputs", inputs)
    return out


#: The parts of a pickled ``_core.RobotRun`` (its constructor's arguments), with the dtype of
#: each array.
_RUN_LAYOUT = (
    *((name, _pickled.F8) for name in ("t", "q", "dq", "tau", "u", "sigma")),
    ("mode_code", _pickled.U1),
    ("event_t", _pickled.F8),
    ("event_axis", _pickled.I8),
    ("event_kind_code", _pickled.U1),
    ("event_q", _pickled.F8),
    ("event_dq", _pickled.F8),
    ("event_mode_code", _pickled.U1),
    ("steps", None),
)


#: The parts of pickled inputs (:class:`_Inputs`), the arrays with their dtype.
_INPUT_LAYOUT = tuple(
    (name, _pickled.F8 if name in ("q0", "dq0", "samples") else None) for name in _Inputs._fields
)


def _load(run: Any, inputs: Any) -> RobotTrajectory:
    """A pickled run, loaded: the core's run rebuilt from its parts (its structure checked),
    then simulated again from its inputs, the core refusing (``InvalidInputError`` naming the
    first column and row) any difference, bit for bit."""
    core = _core.RobotRun(*_pickled.unpack("run", run, _RUN_LAYOUT))
    given = _Inputs(*_pickled.unpack("inputs", inputs, _INPUT_LAYOUT))
    _core.robot_replay(core, **given.core_arguments())
    return _with_inputs(core, given)


def example8(
    t_end: float = _EX8.t_end,
    *,
    robot: CartesianRobot | None = None,
    nominal: CartesianRobot | None = None,
    samples: int | npt.ArrayLike = 1001,
    rtol: float = 1e-10,
    atol: float = 1e-12,
    strict: bool = False,
) -> RobotTrajectory:
    """The paper's Example 8: the Cartesian robot from rest at 0 to (1.2, -0.5, -0.1).

    ``b = (1.3, 2.3, 1.0)``, ``alpha = (1, 0.8, 0.6)``, cruise speeds ``|beta| = (0.5, 0.3,
    0.1)``. The paper prints ``beta = (0.5, -0.3, -0.1)``: with sigma as written a negative
    beta violates Theorem 5 and makes the axis slide *away* from its target, while the
    paper's figures show convergence, so the cruise speeds are the magnitudes (the direction
    of travel comes from ``sgn(x1 - xd)``; SPEC §5). The applied torques are what the
    decoupling gives: ``tau1 = (m1+m2+m3) tau1^``, ``tau2 = (m2+m3) tau2^``,
    ``tau3 = m3 (v3 + g)`` with ``tau_i^ = u_i - b_i q_i'`` (``RobotTrajectory.tau``).

    A ``nominal`` model that maps an axis outside Theorem 5 warns (or, with ``strict=True``,
    refuses): ``example8(10.0, nominal=CartesianRobot(8, 7, 6))`` makes z's equivalent axis
    ``alpha/rho = 0.278 < (b/rho) beta + |d| = 5.31`` m/s² (``rho = 12.944/6``, ``d = -5.26``
    m/s² from the weight the model underestimates): z falls to -84.6 m by t = 10 s.

    Parameters
    ----------
    t_end : float
        Horizon, s.
    robot : CartesianRobot, optional
        The true robot (default: the paper's masses).
    nominal : CartesianRobot, optional
        The model used by the controller (default: the robot).
    samples : int or array_like
        As in :func:`simulate`: the sample times, or how many uniform ones in ``[0, t_end]``;
        a run that stops before ``t_end`` (status ``max_steps``, ``max_events``, ...) is
        sampled at that many uniform times in ``[0, t_stop]`` instead, up to where it stopped
        (the run is simulated a second time with those times; the same run, as sampling does
        not change the integration): ``example8(t_end=1e6)`` stops on ``max_steps`` at t =
        16.24 s, and its ``q[-1]`` is the state there.
    rtol, atol, strict
        As in :func:`simulate`.

    Returns
    -------
    RobotTrajectory
        Positions in m, forces in N, times in s.

    Warns
    -----
    Theorem5Warning
        As :func:`simulate`.

    Raises
    ------
    TypeError, ValueError
        With the errors as :func:`simulate` (e.g. ``t_end < 0``; with ``strict=True`` an axis
        mapped outside Theorem 5).
    """
    robot = CartesianRobot() if robot is None else robot

    def run(times: int | npt.ArrayLike) -> RobotTrajectory:
        return _simulate(
            robot,
            _example8_axes(),
            np.zeros(3),
            np.zeros(3),
            t_end,
            nominal=nominal,
            targets=list(EXAMPLE8_TARGETS),
            references=None,
            disturbance=None,
            samples=times,
            rtol=rtol,
            atol=atol,
            max_events=_MAX_EVENTS,
            max_steps=_MAX_STEPS,
            rest_fraction=_REST_FRACTION,
            strict=strict,
            stacklevel=5,
        )

    tr = run(samples)
    if tr.status == "end" or not isinstance(samples, int | np.integer) or samples <= 0:
        return tr  # the run reached t_end (its arrays are not made here), or times given
    stopped = float(tr.event_t[-1])
    if not 0.0 < stopped < float(t_end):
        return tr
    # Stopped early: the same run again (sampling does not change the integration), its
    # samples spread over the time it ran; its warnings were given by the first run.
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", Theorem5Warning)
        return run(np.linspace(0.0, stopped, int(samples)))

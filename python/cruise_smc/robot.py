"""n-DOF mechanisms under the decoupling control with the cruise-speed law on every axis.

A fully actuated mechanism ``M(q) q'' + C(q, q') q' + g(q) + f(q') = tau + d(t)`` is driven by
the decoupling control of SPEC §1 computed from a *nominal* model (which may differ from the
true plant)::

    tau = M^(q) u + [C^(q, q') - M^(q) B] q' + g^(q) + f^(q'),   B = diag(b_i),
    u_i = -alpha_i sign(beta_i sgn(e1_i) + e2_i) + b_i xd_i' + xd_i''     (Corollary 7)

with ``e = (q - xd, q' - xd')``. With a perfect nominal model every coordinate is an
independent axis ``q_i'' = -b_i q_i' + u_i`` (the exact engine :func:`cruise_smc.simulate`
applies); otherwise the closed loop is integrated by an event-driven DOP853 integrator in Rust
(events located on the dense output, Filippov sliding on any subset of axes with the
equivalent control solved jointly). The disturbance ``d(t)`` is a generalized force (N or N m)
on the true plant.

Units: each coordinate is a position in m (prismatic joint) or rad (revolute joint), with
velocities in m/s or rad/s; the axis parameters are per unit of effective inertia (``b`` in 1/s,
``alpha`` in m/s² or rad/s², ``beta`` in m/s or rad/s); forces in N, torques in N m, times in s.
Arrays are float64 numpy arrays. Bad input raises ``TypeError`` (wrong type) or ``ValueError``
(wrong value, shape or size) naming the argument and the rule.

The run is a :class:`RobotTrajectory`, a thin class over the core's run object: its arrays are
made once, on first access, read-only; it pickles (the core validates a loaded run). With a
mismatched nominal :class:`CartesianRobot`, :func:`simulate` checks Theorem 5 on the exact
equivalent axes (:func:`equivalent_axes`) and warns (:class:`~cruise_smc.Theorem5Warning`)
or, with ``strict=True``, refuses.

>>> import cruise_smc.robot as rb
>>> tr = rb.example8(t_end=10.0)
>>> [round(float(v), 2) for v in tr.q[-1]]
[1.2, -0.5, -0.1]
"""

from __future__ import annotations

import dataclasses
import warnings
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from functools import cached_property
from typing import TYPE_CHECKING, Any, NoReturn

import numpy as np
import numpy.typing as npt

from . import _core
from . import memory as _memory
from ._validate import count, real, real_array
from .axis import Axis
from .errors import Theorem5Warning
from .reference import Reference

if TYPE_CHECKING:
    from matplotlib.figure import Figure

FloatArray = npt.NDArray[np.float64]
_KIND_NAMES, _MODE_NAMES = _core.robot_names()
#: Names of the event kinds, indexed by their one-byte code (the core's table).
KIND_NAMES = np.array(_KIND_NAMES)
#: Names of the modes, indexed by their one-byte code (the core's table).
MODE_NAMES = np.array(_MODE_NAMES)

Triple = tuple[float, float, float]


def _triple(v: Sequence[float]) -> Triple:
    return (float(v[0]), float(v[1]), float(v[2]))


_EX8_MASSES, _EX8_B, _EX8_ALPHA, _EX8_BETA, _EX8_TARGETS, _EX8_T_END = _core.robot_example8()

__all__ = [
    "EXAMPLE8_ALPHA",
    "EXAMPLE8_B",
    "EXAMPLE8_BETA",
    "EXAMPLE8_TARGETS",
    "CartesianRobot",
    "Disturbance",
    "EquivalentAxis",
    "PythonModel",
    "RobotTrajectory",
    "TorsionalPlant",
    "TwoLinkArm",
    "equivalent_axes",
    "example8",
    "plot_phase_planes",
    "plot_positions",
    "plot_torques",
    "simulate",
    "theorem5_violations",
]

_ModelSpec = tuple[str, list[float], Any]


@dataclass(frozen=True)
class CartesianRobot:
    """The 3-DOF Cartesian robot of the paper's eq. (31), z vertical.

    ``M = diag(m1 + m2 + m3, m2 + m3, m3)``, ``C = 0``, ``g(q) = (0, 0, m3 g)``.

    Parameters
    ----------
    m1, m2, m3 : float
        Point masses, kg (> 0). Defaults: Example 8 (SPEC §5).
    g : float
        Gravitational acceleration, m/s² (>= 0).

    Raises
    ------
    TypeError
        A value is not a real number.
    ValueError
        A value is not finite, or breaks its rule (raised by :func:`simulate`,
        :attr:`effective_masses` and :attr:`weight`, from the core).
    """

    m1: float = _EX8_MASSES[0]
    m2: float = _EX8_MASSES[1]
    m3: float = _EX8_MASSES[2]
    g: float = _EX8_MASSES[3]

    def __post_init__(self) -> None:
        for name in ("m1", "m2", "m3", "g"):
            object.__setattr__(self, name, real(name, getattr(self, name)))

    @property
    def dof(self) -> int:
        """Number of degrees of freedom (3)."""
        return 3

    @property
    def effective_masses(self) -> FloatArray:
        """``(m1 + m2 + m3, m2 + m3, m3)``, kg, shape (3,) (from the core; ``ValueError`` if a
        parameter breaks its rule)."""
        return np.array(_core.robot_cartesian_masses(self._params())[0])

    @property
    def weight(self) -> float:
        """The gravity force on axis 3, ``m3 g``, N (from the core)."""
        return _core.robot_cartesian_masses(self._params())[1]

    def _params(self) -> tuple[float, float, float, float]:
        return (self.m1, self.m2, self.m3, self.g)

    def _spec(self) -> _ModelSpec:
        return ("cartesian", [self.m1, self.m2, self.m3, self.g], None)


@dataclass(frozen=True)
class TwoLinkArm:
    """A planar two-link arm with a coupling scale ``epsilon`` (``0``: two decoupled joints).

    ``M = [[a + 2 eps h cos q2, eps (d + h cos q2)], [eps (d + h cos q2), d]]`` with
    ``a = i1 + i2 + m1 lc1² + m2 (l1² + lc2²)``, ``d = i2 + m2 lc2²``, ``h = m2 l1 lc2``;
    ``C`` is the Christoffel form of this ``M``; gravity ``g0`` acts in the arm's plane
    (``g0 = 0``: horizontal plane).

    Parameters
    ----------
    m1, m2 : float
        Link masses, kg (> 0).
    l1 : float
        Length of link 1, m (> 0).
    lc1, lc2 : float
        Distance of each link's centre of mass from its joint, m (> 0).
    i1, i2 : float
        Link inertias about their centres, kg m² (>= 0).
    g0 : float
        Gravity in the plane, m/s² (>= 0).
    epsilon : float
        Coupling scale (>= 0); 1 is the textbook arm.

    Raises
    ------
    TypeError
        A value is not a real number.
    ValueError
        A value is not finite, or breaks its rule (the rules are checked by :func:`simulate`,
        from the core, with the parameter's name).
    """

    m1: float = 1.0
    m2: float = 1.0
    l1: float = 1.0
    lc1: float = 0.5
    lc2: float = 0.5
    i1: float = 0.083
    i2: float = 0.083
    g0: float = 0.0
    epsilon: float = 1.0

    def __post_init__(self) -> None:
        for name in ("m1", "m2", "l1", "lc1", "lc2", "i1", "i2", "g0", "epsilon"):
            object.__setattr__(self, name, real(name, getattr(self, name)))

    @property
    def dof(self) -> int:
        """Number of degrees of freedom (2)."""
        return 2

    def decoupled(self) -> TwoLinkArm:
        """The same arm with ``epsilon = 0``, a natural nominal model."""
        return TwoLinkArm(
            self.m1, self.m2, self.l1, self.lc1, self.lc2, self.i1, self.i2, self.g0, 0.0
        )

    def _spec(self) -> _ModelSpec:
        p = [self.m1, self.m2, self.l1, self.lc1, self.lc2, self.i1, self.i2, self.g0]
        return ("two_link", [*p, self.epsilon], None)


@dataclass(frozen=True)
class TorsionalPlant:
    """The torsional plant of Example 9: ``J q'' + b^ q' = tau`` (1 DOF).

    Parameters
    ----------
    inertia : float
        ``J``, kg m² (> 0). Default 0.0206.
    damping : float
        Physical viscous friction ``b^``, N m s/rad (>= 0). Default 0.05. The decoupling law
        cancels the *nominal* friction, so with a perfect nominal model ``tau = J u`` and the
        axis friction is ``b`` of the axis law (Example 9: ``b = b^/J``).

    Raises
    ------
    TypeError
        A value is not a real number.
    ValueError
        A value is not finite, or breaks its rule (checked by :func:`simulate`, from the core).
    """

    inertia: float = 0.0206
    damping: float = 0.05

    def __post_init__(self) -> None:
        for name in ("inertia", "damping"):
            object.__setattr__(self, name, real(name, getattr(self, name)))

    @property
    def dof(self) -> int:
        """Number of degrees of freedom (1)."""
        return 1

    def _spec(self) -> _ModelSpec:
        return ("torsional", [self.inertia, self.damping], None)


ArrayFunction = Callable[..., npt.ArrayLike]


@dataclass(frozen=True)
class PythonModel:
    """A model from Python callables (the slower path: each call crosses into Python).

    Parameters
    ----------
    inertia : callable
        ``inertia(q) -> (n, n)`` array, ``M(q)`` in kg or kg m² (consistent with the coordinates);
        must be symmetric positive definite.
    coriolis : callable
        ``coriolis(q, dq) -> (n, n)`` array, ``C(q, q')`` (``C q'`` in N or N m).
    gravity : callable
        ``gravity(q) -> (n,)`` array, ``g(q)``, generalized forces in N or N m.
    dof : int
        ``n`` (>= 1). ``q`` and ``dq`` are passed as float64 arrays of shape (n,).

    Raises
    ------
    TypeError
        A callable is not callable or ``dof`` is not an integer.
    ValueError
        ``dof < 1``; at run time, a callable that raises or returns the wrong shape, or a
        non-SPD inertia (from :func:`simulate`).
    """

    inertia: ArrayFunction
    coriolis: ArrayFunction
    gravity: ArrayFunction
    dof: int

    def __post_init__(self) -> None:
        for name in ("inertia", "coriolis", "gravity"):
            if not callable(getattr(self, name)):
                raise TypeError(f"PythonModel.{name} must be callable")
        n = count("dof", self.dof)
        if n < 1:
            raise ValueError(f"dof must be >= 1, got {n}")

    def _spec(self) -> _ModelSpec:
        def mat(fn: ArrayFunction) -> Callable[..., FloatArray]:
            return lambda *a: np.ascontiguousarray(fn(*a), dtype=np.float64)

        def vec(fn: ArrayFunction) -> Callable[..., FloatArray]:
            return lambda *a: np.ascontiguousarray(np.asarray(fn(*a), dtype=np.float64).reshape(-1))

        return ("python", [], (mat(self.inertia), mat(self.coriolis), vec(self.gravity), self.dof))


Model = CartesianRobot | TwoLinkArm | TorsionalPlant | PythonModel


@dataclass(frozen=True)
class Disturbance:
    """An external generalized force ``d(t)`` on the true plant (N or N m per coordinate).

    Build it with :meth:`constant`, :meth:`step`, :meth:`sinusoid` or :meth:`callable`; its
    length must be the plant's number of degrees of freedom (checked by :func:`simulate`, a
    ``ValueError`` naming ``disturbance``).
    """

    _profiles: tuple[tuple[str, tuple[float, ...]], ...] | None = None
    _fn: Callable[[float], npt.ArrayLike] | None = None
    _jumps: tuple[float, ...] = ()

    @classmethod
    def constant(cls, values: Sequence[float]) -> Disturbance:
        """``d(t) = values``, one per coordinate (N or N m), shape (n,).

        Raises
        ------
        TypeError
            ``values`` is not an array of real numbers.
        ValueError
            ``values`` is not one-dimensional or not finite.
        """
        v = real_array("values", values, (None,))
        return cls(tuple(("constant", (float(x),)) for x in v))

    @classmethod
    def step(cls, time: float, before: Sequence[float], after: Sequence[float]) -> Disturbance:
        """``d(t) = before`` for ``t < time``, ``after`` from ``time`` on.

        ``time`` in s; ``before`` and ``after`` in N or N m, shape (n,) each. The integrator ends
        a step exactly at ``time``.

        Raises
        ------
        TypeError
            A value is not a real number (or array of real numbers).
        ValueError
            Not finite, or ``after`` does not have the shape of ``before``.
        """
        tt = real("time", time)
        b = real_array("before", before, (None,))
        a = real_array("after", after, (len(b),))
        return cls(tuple(("step", (tt, float(x), float(y))) for x, y in zip(b, a, strict=True)))

    @classmethod
    def sinusoid(
        cls,
        amplitude: Sequence[float],
        omega: float,
        phase: float = 0.0,
        offset: Sequence[float] | None = None,
    ) -> Disturbance:
        """``d(t) = offset + amplitude sin(omega t + phase)``.

        ``amplitude`` and ``offset`` (default 0) in N or N m, shape (n,); ``omega`` in rad/s;
        ``phase`` in rad.

        Raises
        ------
        TypeError
            A value is not a real number (or array of real numbers).
        ValueError
            Not finite, or ``offset`` does not have the shape of ``amplitude``.
        """
        amp = real_array("amplitude", amplitude, (None,))
        w = real("omega", omega)
        ph = real("phase", phase)
        off = np.zeros_like(amp) if offset is None else real_array("offset", offset, amp.shape)
        return cls(
            tuple(("sinusoid", (float(a), w, ph, float(o))) for a, o in zip(amp, off, strict=True))
        )

    @classmethod
    def callable(
        cls, fn: Callable[[float], npt.ArrayLike], jumps: Sequence[float] = ()
    ) -> Disturbance:
        """``d(t) = fn(t)``, ``t`` in s, returning an array of shape (n,) in N or N m.

        The slower path (each evaluation calls Python). ``jumps`` lists the times (s) where
        ``fn`` is discontinuous: the integrator ends a step exactly at each.

        Raises
        ------
        TypeError
            ``fn`` is not callable, or ``jumps`` is not an array of real numbers.
        ValueError
            ``jumps`` is not one-dimensional or not finite; at run time (from :func:`simulate`),
            ``fn`` raising or returning the wrong shape or non-finite values.
        """
        if not callable(fn):
            raise TypeError("fn must be callable")
        j = real_array("jumps", jumps, (None,))
        return cls(None, fn, tuple(float(x) for x in j))

    def _spec(self) -> Any:
        if self._profiles is not None:
            return [(k, list(p)) for k, p in self._profiles]
        fn = self._fn
        if fn is None:
            raise ValueError("use Disturbance.constant/step/sinusoid/callable")
        return (
            lambda t: np.ascontiguousarray(np.asarray(fn(t), dtype=np.float64).reshape(-1)),
            list(self._jumps),
        )


def _reference_callable(ref: Reference) -> Callable[[float], tuple[float, float, float]]:
    def f(t: float) -> tuple[float, float, float]:
        xd, vd, ad = ref.evaluate(np.array([t]))
        return float(xd[0]), float(vd[0]), float(ad[0])

    return f


def _frozen(a: npt.NDArray[Any]) -> npt.NDArray[Any]:
    a.setflags(write=False)
    return a


class RobotTrajectory:
    """A simulated n-DOF run: time series at the sample times and the events.

    A thin class over the core's run (``cruise_smc._core.RobotRun``): every array below is made
    once, on first access, and is read-only; kinds and modes are held as one-byte codes
    (``*_code``), the string arrays are made from them on first access. Equality is identity.
    Pickles (``__reduce__``); a loaded run is validated by the core (``ValueError`` if the
    payload is corrupted).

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
        return (RobotTrajectory, (self._run, self.axes, self.targets))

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
    for i, ax in enumerate(axes):
        if not isinstance(ax, Axis):
            raise TypeError(f"axes[{i}] must be a cruise_smc.Axis, got {type(ax).__name__}")
        if ax.d != 0.0:
            raise ValueError(
                f"axes[{i}].d must be 0: the n-DOF law has no matched d; pass the external "
                "force as disturbance="
            )
    if references is not None:
        if targets is not None:
            raise ValueError("give targets or references, not both")
        for i, ref in enumerate(references):
            if not isinstance(ref, Reference):
                raise TypeError(f"references[{i}] must be a cruise_smc.Reference")
        targets = tuple(references)
    tg: tuple[float | Reference, ...] = (0.0,) * n if targets is None else tuple(targets)
    refs: list[Any] = []
    for i, r in enumerate(tg):
        refs.append(
            _reference_callable(r) if isinstance(r, Reference) else real(f"targets[{i}]", r)
        )
    t_end_f = real("t_end", t_end)
    if isinstance(samples, int | np.integer) and not isinstance(samples, bool):
        k = count("samples", samples)
        times = np.linspace(0.0, max(t_end_f, 0.0), max(k, 1)) if k else np.zeros(0)
    else:
        times = real_array("samples", samples, (None,))
    if not isinstance(strict, bool):
        raise TypeError(f"strict must be a bool, got {type(strict).__name__}")
    _check_theorem5(plant, nominal, axes, tg, disturbance, strict, stacklevel)
    run = _core.robot_simulate(
        plant._spec(),
        nominal._spec(),
        [(a.b, a.alpha, a.beta) for a in axes],
        refs,
        None if disturbance is None else disturbance._spec(),
        real_array("q0", q0, (None,)),
        real_array("dq0", dq0, (None,)),
        t_end_f,
        real("rtol", rtol),
        real("atol", atol),
        count("max_events", max_events),
        count("max_steps", max_steps),
        np.ascontiguousarray(times, dtype=np.float64),
        real("rest_fraction", rest_fraction),
        memory_budget=_memory._arg(memory_budget),
    )
    return RobotTrajectory(run, axes, tg)


#: Example 8 of the paper (SPEC §5): the injected frictions ``b`` of the axes x, y, z, 1/s
#: (the core's constants, ``smc_core::robot::EXAMPLE8_B``).
EXAMPLE8_B: Triple = _triple(_EX8_B)
#: Example 8: the authorities ``alpha`` of the axes x, y, z, m/s² (the core's).
EXAMPLE8_ALPHA: Triple = _triple(_EX8_ALPHA)
#: Example 8: the cruise speeds ``|beta|`` of the axes x, y, z, m/s (the core's; the paper
#: prints ``(0.5, -0.3, -0.1)``, the signed cruise velocities; see :func:`example8`).
EXAMPLE8_BETA: Triple = _triple(_EX8_BETA)
#: Example 8: the targets of the axes x, y, z, m (from rest at 0; the core's).
EXAMPLE8_TARGETS: Triple = _triple(_EX8_TARGETS)


def _example8_axes() -> list[Axis]:
    return [
        Axis(b, a, s) for b, a, s in zip(EXAMPLE8_B, EXAMPLE8_ALPHA, EXAMPLE8_BETA, strict=True)
    ]


@dataclass(frozen=True)
class EquivalentAxis:
    """The exact one-axis equivalent of a coordinate of the Cartesian robot under a decoupling
    law computed from a mismatched nominal model (:func:`equivalent_axes`; the numbers are the
    core's). Its numbers need not satisfy Theorem 5, so it is not an :class:`~cruise_smc.Axis`;
    :meth:`axis` validates it into one.

    Attributes
    ----------
    b : float
        ``b_i / rho_i``, 1/s.
    alpha : float
        ``alpha_i / rho_i``, m/s².
    beta : float
        ``beta_i`` (unchanged: ``sigma`` does not involve the model), m/s.
    d : float
        ``(gh_i - g_i + f_i) / mu_i``, m/s²: the gravity force the model compensates minus the
        true one, plus the constant external force, per unit of true effective mass.
    rho : float
        ``mu_i / mu^_i``, true over nominal effective mass (dimensionless).
    margin : float
        Theorem 5 margin ``alpha - b beta - |d|``, m/s² (``> 0``: the sliding lines exist).
    """

    b: float
    alpha: float
    beta: float
    d: float
    rho: float
    margin: float

    def axis(self) -> Axis:
        """The equivalent axis as a :class:`cruise_smc.Axis` (``b`` in 1/s, ``alpha`` and ``d``
        in m/s², ``beta`` in m/s), for the exact engine.

        Raises
        ------
        ValueError
            Outside Theorem 5 (``alpha <= b*beta + |d|``).
        """
        return Axis(self.b, self.alpha, self.beta, self.d)


def _mismatch_args(
    truth: Any, nominal: Any, axes: Sequence[Axis] | None, force: npt.ArrayLike | None
) -> tuple[Any, ...]:
    for name, model in (("truth", truth), ("nominal", nominal)):
        if not isinstance(model, CartesianRobot):
            raise TypeError(f"{name} must be a CartesianRobot, got {type(model).__name__}")
    laws = _example8_axes() if axes is None else list(axes)
    for i, ax in enumerate(laws):
        if not isinstance(ax, Axis):
            raise TypeError(f"axes[{i}] must be a cruise_smc.Axis, got {type(ax).__name__}")
    f = np.zeros(3) if force is None else real_array("force", force, (3,))
    return (
        truth._params(),
        nominal._params(),
        [(a.b, a.alpha, a.beta, a.d) for a in laws],
        [float(v) for v in f],
    )


def equivalent_axes(
    truth: CartesianRobot,
    nominal: CartesianRobot,
    axes: Sequence[Axis] | None = None,
    *,
    force: npt.ArrayLike | None = None,
) -> tuple[EquivalentAxis, EquivalentAxis, EquivalentAxis]:
    """The exact axis each coordinate of the Cartesian robot ``truth`` follows under the
    decoupling law computed from ``nominal`` (the core's mapping, theory page "Model mismatch").

    With ``mu`` the effective masses (kg), ``rho_i = mu_i / mu^_i`` and ``u_i = -alpha_i s_i``
    (a constant target), coordinate ``i`` is exactly the axis ``(b_i/rho_i, alpha_i/rho_i,
    beta_i, d_i)`` with ``d_i = (gh_i - g_i + f_i)/mu_i``, ``g = (0, 0, m3 g)`` the true and
    ``gh = (0, 0, m3^ g^)`` the compensated gravity force (N), ``f`` the constant external force
    (N). The mapping is exact for regulation only (with a tracking reference the feedforward is
    scaled by ``1/rho`` too).

    Parameters
    ----------
    truth, nominal : CartesianRobot
        The true robot and the model the controller uses.
    axes : sequence of 3 Axis, optional
        The laws ``(b, alpha, beta)`` (``d = 0``); default Example 8's.
    force : array_like, shape (3,), optional
        Constant external force on the true robot, N; default 0.

    Returns
    -------
    tuple of 3 EquivalentAxis
        x, y, z.

    Raises
    ------
    TypeError
        A model is not a CartesianRobot, an axis not an Axis, ``force`` not real.
    ValueError
        A mass or ``g`` breaks its rule, not 3 axes, an axis with ``d != 0``, ``force`` not
        finite or of another shape.
    """
    rows = _core.robot_equivalent_axes(*_mismatch_args(truth, nominal, axes, force))
    x, y, z = (EquivalentAxis(*r) for r in rows)
    return x, y, z


def theorem5_violations(
    truth: CartesianRobot,
    nominal: CartesianRobot,
    axes: Sequence[Axis] | None = None,
    *,
    force: npt.ArrayLike | None = None,
) -> list[tuple[int, str]]:
    """The coordinates whose equivalent axis (:func:`equivalent_axes`, same arguments) violates
    Theorem 5, as ``(axis index, message)`` pairs; empty when every one keeps it.

    The rule (the core's): ``alpha_i/rho_i > (b_i/rho_i) beta_i + |d_i|``, equivalently
    ``alpha_i - b_i beta_i > rho_i |d_i| = |gh_i - g_i + f_i| / mu^_i`` in the law's own
    parameters (m/s²). A mass error alone never breaks it (it scales ``b`` and ``alpha`` by
    the same ``1/rho``); the uncompensated force per unit of *nominal* effective mass must stay
    below the law's margin ``alpha - b beta``. Without external force only z can fail, iff
    ``alpha_3 - b_3 beta_3 <= |g^ - g m3/m3^|``. The message names the axis and the numbers.

    Raises
    ------
    TypeError, ValueError
        With the errors as :func:`equivalent_axes`.
    """
    return [
        (int(i), str(m))
        for i, m in _core.robot_theorem5_violations(*_mismatch_args(truth, nominal, axes, force))
    ]


def _check_theorem5(
    plant: Model,
    nominal: Model,
    axes: tuple[Axis, ...],
    targets: tuple[float | Reference, ...],
    disturbance: Disturbance | None,
    strict: bool,
    stacklevel: int,
) -> None:
    """Warns (``Theorem5Warning``) or, with ``strict``, raises ``ValueError`` for every axis a
    mismatched Cartesian nominal model maps outside Theorem 5 (the core's rule), in the cases
    where the mapping is exact: both models Cartesian, 3 constant targets, no disturbance or a
    constant one. Anything else is left to :func:`simulate`'s own checks."""
    if not (isinstance(plant, CartesianRobot) and isinstance(nominal, CartesianRobot)):
        return
    if len(axes) != 3 or len(targets) != 3 or any(isinstance(t, Reference) for t in targets):
        return
    force = None
    if disturbance is not None:
        profiles = disturbance._profiles
        if profiles is None or len(profiles) != 3 or any(k != "constant" for k, _ in profiles):
            return
        force = [p[0] for _, p in profiles]
    bad = theorem5_violations(plant, nominal, axes, force=force)
    if bad and strict:
        raise ValueError("refused (strict=True): " + "; ".join(m for _, m in bad))
    for _, message in bad:
        warnings.warn(
            Theorem5Warning(f"{message} (pass strict=True to refuse such a run)"),
            stacklevel=stacklevel,
        )


def example8(
    t_end: float = _EX8_T_END,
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
    samples, rtol, atol, strict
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
        samples=samples,
        rtol=rtol,
        atol=atol,
        max_events=_MAX_EVENTS,
        max_steps=_MAX_STEPS,
        rest_fraction=_REST_FRACTION,
        strict=strict,
        stacklevel=4,
    )


def _pyplot() -> Any:
    import matplotlib.pyplot as plt

    return plt


def _labels(n: int) -> list[str]:
    return ["x1", "y1", "z1"] if n == 3 else [f"q{i + 1}" for i in range(n)]


def _figure_axes(ax: Any) -> tuple[Any, Any]:
    """The figure and Axes to draw on: ``ax`` and its figure, or a new figure's Axes."""
    if ax is not None:
        return ax.figure, ax
    fig = _pyplot().figure()
    return fig, fig.add_subplot()


def plot_positions(tr: RobotTrajectory, ax: Any = None) -> Figure:
    """Figure 4(a): positions (m or rad) versus time (s) with their targets (dashed).

    Draws on ``ax`` (a matplotlib Axes) if given, else on a new figure; returns the figure.

    Raises
    ------
    ImportError
        matplotlib is not installed.
    """
    fig, ax = _figure_axes(ax)
    for i, name in enumerate(_labels(tr.q.shape[1])):
        (line,) = ax.plot(tr.t, tr.q[:, i], label=name)
        target = tr.targets[i] if i < len(tr.targets) else None
        if isinstance(target, float):
            ax.axhline(target, ls="--", lw=0.8, color=line.get_color())
    ax.set_xlabel("t [s]")
    ax.set_ylabel("position")
    ax.legend()
    return fig  # type: ignore[no-any-return]


def plot_torques(tr: RobotTrajectory, ax: Any = None) -> Figure:
    """Figure 4(b): the applied generalized forces ``tau_i`` (N or N m) versus time (s).

    Draws on ``ax`` (a matplotlib Axes) if given, else on a new figure; returns the figure.

    Raises
    ------
    ImportError
        matplotlib is not installed.
    """
    fig, ax = _figure_axes(ax)
    for i in range(tr.tau.shape[1]):
        ax.plot(tr.t, tr.tau[:, i], label=f"tau{i + 1}")
    ax.set_xlabel("t [s]")
    ax.set_ylabel("tau [N or N m]")
    ax.legend()
    return fig  # type: ignore[no-any-return]


def plot_phase_planes(tr: RobotTrajectory) -> Figure:
    """Figure 5: each axis's phase plane ``(e1, e2)`` with the cruise-speed lines.

    One panel per axis, the error ``e1`` (m or rad) against ``e2`` (m/s or rad/s), with the
    lines ``e2 = -+beta`` dotted (the horizontal segments of the slides); returns the figure.

    Raises
    ------
    ImportError
        matplotlib is not installed.
    """
    plt = _pyplot()
    n = tr.q.shape[1]
    fig, axs = plt.subplots(1, n, figsize=(4 * n, 3.5), squeeze=False)
    for i in range(n):
        ax = axs[0, i]
        target = tr.targets[i] if i < len(tr.targets) else 0.0
        if isinstance(target, Reference):
            xd, vd, _ = target.evaluate(tr.t)
        else:
            xd, vd = np.full_like(tr.t, float(target)), np.zeros_like(tr.t)
        ax.plot(tr.q[:, i] - xd, tr.dq[:, i] - vd)
        if i < len(tr.axes):
            for v in (tr.axes[i].beta, -tr.axes[i].beta):
                ax.axhline(v, ls=":", lw=0.8, color="gray")
        ax.set_xlabel(f"e1 ({_labels(n)[i]})")
        ax.set_ylabel("e2")
    fig.tight_layout()
    return fig  # type: ignore[no-any-return]

"""Exact simulation of one axis and the resulting trajectory (SPEC §2, §6)."""

from __future__ import annotations

import enum
import functools
import math
import struct
from typing import TYPE_CHECKING, Any, Literal, overload

import numpy as np
import numpy.typing as npt

from . import _core, _pickled
from ._tables import code_enum
from ._validate import count, optional_real, real, real_array, show
from .axis import Axis
from .errors import InvalidInputError
from .memory import _arg as _memory_arg
from .reference import Reference

if TYPE_CHECKING:
    import pandas as pd

FloatArray = npt.NDArray[np.float64]
#: Names of the event kinds and modes of SPEC §2, indexed by their one-byte codes (the core's
#: table: ``smc_core::mode``).
KIND_NAMES, MODE_NAMES = (np.array(n) for n in _core.names())
#: Default bound on the events after the start (SPEC §2).
DEFAULT_MAX_EVENTS: int = _core.DEFAULT_MAX_EVENTS
#: Bytes the core holds per stored event (time, state, kind and mode codes).
EVENT_BYTES: int = _core.EVENT_BYTES


_PARAM_NAMES, _FLAG_NAMES, _, _ = _core.sensitivity_names()
#: The parameters of :attr:`Trajectory.sensitivity`, in column order:
#: ``("x1_0", "x2_0", "b", "alpha", "beta", "d")`` (the initial absolute state, then the axis).
SENSITIVITY_PARAMS: tuple[str, ...] = tuple(_PARAM_NAMES)
#: Bytes the core holds per event for the sensitivities (3 x 6 derivatives and flags).
SENSITIVITY_BYTES: int = _core.SENSITIVITY_BYTES


#: Event kinds by code (``EventKind.SLIDE_START == 3``), built from the core's table; the
#: SPEC name of a code is ``KIND_NAMES[code]``.
EventKind = code_enum(
    "EventKind",
    [str(n) for n in KIND_NAMES],
    __name__,
    "Event kinds of SPEC §2 by their one-byte codes (``Trajectory.kind_codes``).",
)
#: Modes by code (``Mode.SIGMA_PLUS == 0``), built from the core's table; the SPEC name of a
#: code is ``MODE_NAMES[code]``.
Mode = code_enum(
    "Mode",
    [str(n) for n in MODE_NAMES],
    __name__,
    "Modes of SPEC §2 by their one-byte codes (``Trajectory.mode_codes``).",
)


#: Why entries of :attr:`Trajectory.sensitivity` are NaN (bits of
#: :attr:`Trajectory.sensitivity_flags`, cumulative along the run), from the core's table:
#: ``START_ON_SWITCHING`` (a start in ``Sigma00``: no derivative in ``x1(0)`` after the start),
#: ``START_AT_REST`` (a start at the origin: none in ``x1(0)``, ``x2(0)``), ``GRAZING`` (an
#: event reached with zero rate of its defining function), ``CORNER`` (a crossing exactly at
#: ``(0, -+beta)`` from outside ``Sigma00``, a basin boundary), ``SETTLE_D_ZERO`` (a settling
#: instant with ``d = 0``: the threshold ``(alpha - |d|) tol`` has no derivative in ``d``) and
#: ``COINCIDENT`` (the terminal instant coincides with another event).
SensitivityFlag = enum.IntFlag(  # type: ignore[misc]
    "SensitivityFlag", [(n.upper(), 1 << i) for i, n in enumerate(_FLAG_NAMES)], module=__name__
)
SensitivityFlag.__doc__ = (
    "Why entries of Trajectory.sensitivity are NaN (bits of Trajectory.sensitivity_flags, "
    "cumulative along the run), from the core's table: "
    + ", ".join(f"{m.name} = {m.value}" for m in SensitivityFlag)
    + ". See the theory page *Sensitivities* for each case."
)


def _readonly(a: npt.NDArray[Any]) -> npt.NDArray[Any]:
    a.setflags(write=False)
    return a


class Trajectory:
    """The exact events of one run, with exact dense evaluation between them.

    The run is held by the Rust core (``_core.ExactRun``): queries go to it and cost
    O(m log n) for m times on n events; the arrays below are made once, on first access,
    and are read-only. Runs pickle; a loaded run is the one the engine gives back: its axis
    goes through :class:`Axis`, and the core replays it from its start and stopping rules,
    refusing (``InvalidInputError``) any event that is not the replay's bit for bit, and a
    target whose value at t = 0 is not the run's (a :class:`Reference` is the user's
    callables: it is checked at t = 0 only).

    Attributes
    ----------
    axis : Axis
        The simulated axis.
    target : float or Reference
        The regulator target ``xd`` (position units) or the tracked reference.
    t : ndarray, shape (n,), float64
        Event times, s. ``t[0] == 0``; the last is the terminal event.
    e : ndarray, shape (n, 2), float64
        States in error coordinates ``(x1 - xd, x2 - xd')`` after each event.
    x : ndarray, shape (n, 2), float64
        Absolute states (position, velocity) after each event.
    kind : ndarray, shape (n,), str
        Event kinds: ``start``, ``switch``, ``axis``, ``slide_start``, ``slide_end`` and one
        terminal ``end``, ``settled`` or ``max_events``.
    mode : ndarray, shape (n,), str
        Mode after each event: ``sigma+``, ``sigma-``, ``slide+``, ``slide-``, ``rest``, and for
        the terminal event ``end``, ``settled`` or ``max_events``.
    kind_codes : ndarray, shape (n,), uint8
        The kinds as one-byte codes (:data:`EventKind`): what the run stores.
    mode_codes : ndarray, shape (n,), uint8
        The modes as one-byte codes (:data:`Mode`).
    status : str
        The terminal event's kind.
    sensitivity : ndarray, shape (n, 3, 6), float64
        With ``simulate(..., sensitivity=True)``: the exact derivatives of each event's
        ``(t, x1, x2)`` with respect to :data:`SENSITIVITY_PARAMS`; NaN where they do not
        exist, with the reason in ``sensitivity_flags`` (:class:`SensitivityFlag`).
    """

    # Plain attributes in the instance's ``__dict__``: ``_run`` always (the core's ``simulate``
    # sets it), ``axis`` and ``target`` once set or read (see below).
    __slots__ = ("__dict__",)
    _run: _core.ExactRun

    def __init__(self, axis: Axis, target: float | Reference, run: _core.ExactRun) -> None:
        """Wraps a run of the core (use :func:`simulate` to make one)."""
        if not isinstance(axis, Axis):
            raise TypeError(f"axis must be a cruise_smc.Axis, got {type(axis).__name__}")
        if not isinstance(target, Reference):
            target = real("target", target)
        if not isinstance(run, _core.ExactRun):
            raise TypeError(f"run must be a cruise_smc._core.ExactRun, got {type(run).__name__}")
        if run.params != axis.params:
            raise InvalidInputError(
                "run", f"its parameters {run.params} are not those of axis {axis.params}"
            )
        _check_start(target, run)
        set_ = object.__setattr__
        set_(self, "axis", axis)
        set_(self, "target", target)
        set_(self, "_run", run)

    # A trajectory of the core's ``simulate`` with a float target has only ``_run`` at first:
    # the run holds the axis and the target, read once (then they are attributes like the
    # others). A cached_property is not a data descriptor: an attribute set wins.
    @functools.cached_property
    def axis(self) -> Axis:
        """The simulated axis."""
        axis = self._run.axis
        assert axis is not None  # set here when the run does not hold it
        return axis

    @functools.cached_property
    def target(self) -> float | Reference:
        """The regulator target ``xd`` (position units) or the tracked reference."""
        target = self._run.target
        assert target is not None  # set here when the run does not hold it
        return target

    def __setattr__(self, name: str, value: Any) -> None:
        raise AttributeError(f"Trajectory is read-only: cannot set {name!r}")

    def __reduce__(self) -> tuple[Any, ...]:
        run = _pickled.pack(self._run.__reduce__()[1])
        if not isinstance(self.target, Reference):
            return (_load, (self.axis, self.target, run))
        # A tracked reference's values at the events: the load checks the reference gives
        # them back (the run's absolute states are its error states plus these).
        (seen,) = _pickled.pack((np.stack(self._reference(self.t)),))
        return (_load, (self.axis, self.target, run, seen))

    # -- arrays, made once by the core --------------------------------------------------
    @property
    def t(self) -> FloatArray:
        """Event times, s, shape (n,), float64; read-only."""
        out: FloatArray = self._run.t
        return out

    @property
    def e(self) -> FloatArray:
        """States in error coordinates after each event, shape (n, 2), float64; read-only."""
        out: FloatArray = self._run.e
        return out

    @property
    def kind_codes(self) -> npt.NDArray[np.uint8]:
        """Event kind codes (:data:`EventKind`), shape (n,), uint8; read-only."""
        out: npt.NDArray[np.uint8] = self._run.kind_codes
        return out

    @property
    def mode_codes(self) -> npt.NDArray[np.uint8]:
        """Mode codes after each event (:data:`Mode`), shape (n,), uint8; read-only."""
        out: npt.NDArray[np.uint8] = self._run.mode_codes
        return out

    @property
    def status(self) -> str:
        """The terminal event's kind: ``end``, ``settled`` or ``max_events``."""
        return self._run.status

    @property
    def nbytes(self) -> int:
        """Bytes the core holds for the run (:data:`EVENT_BYTES` per event, and
        :data:`SENSITIVITY_BYTES` more with ``sensitivity=True``); the arrays made on first
        access add ``t`` 8, ``e`` 16, ``x`` 16 and the codes 1 + 1 bytes per
        event, and the string views ``kind``/``mode`` 44 and 40: the memory check of
        :func:`simulate` counts them (:data:`cruise_smc.memory.ARRAY_BYTES`)."""
        return self._run.nbytes

    @functools.cached_property
    def x(self) -> FloatArray:
        """Absolute states after each event, ``e + (xd(t), xd'(t))``, shape (n, 2), float64.

        Position (rad or m) and velocity (rad/s or m/s); read-only.
        """
        xd, vd, _ = self._reference(self.t)
        out: FloatArray = self._run.absolute(xd, vd)
        return out

    @functools.cached_property
    def kind(self) -> npt.NDArray[np.str_]:
        """Event kinds, shape (n,), numpy str array with the names of SPEC §2; read-only."""
        return _readonly(KIND_NAMES[self.kind_codes])

    @functools.cached_property
    def mode(self) -> npt.NDArray[np.str_]:
        """Mode after each event, shape (n,), numpy str array with the names of SPEC §2."""
        return _readonly(MODE_NAMES[self.mode_codes])

    # -- dense exact evaluation ------------------------------------------------------------
    def _times(self, times: Any) -> tuple[FloatArray, bool]:
        if type(times) is float and math.isfinite(times):
            return np.array([times]), True
        arr = np.asarray(times)
        scalar = arr.ndim == 0
        return real_array("times", arr.reshape(-1) if scalar else arr, (None,)), scalar

    def _reference(self, times: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
        """``(xd, xd', xd'')`` at ``times`` (length-1 arrays for a constant target)."""
        if isinstance(self.target, Reference):
            return self.target.evaluate(times)
        return np.array([self.target]), _ZERO, _ZERO

    @overload
    def sample(self, times: Any, *, sensitivity: Literal[False] = False) -> FloatArray: ...
    @overload
    def sample(
        self, times: Any, *, sensitivity: Literal[True]
    ) -> tuple[FloatArray, FloatArray]: ...
    def sample(
        self, times: Any, *, sensitivity: bool = False
    ) -> FloatArray | tuple[FloatArray, FloatArray]:
        """Exact absolute states at ``times``, and with ``sensitivity`` their derivatives.

        Parameters
        ----------
        times : float or array_like, shape (m,)
            Times in ``[0, t[-1]]``, s.
        sensitivity : bool, default False
            Also return the derivatives of the states at these fixed times with respect to
            :data:`SENSITIVITY_PARAMS` (the run must come from ``simulate(...,
            sensitivity=True)``). Right-continuous at events (where the derivatives jump
            with the vector field); NaN where they do not exist
            (:attr:`sensitivity_flags` of the segment's first event says why).

        Returns
        -------
        ndarray, shape (m, 2) (or (2,) for a scalar time), float64
            Position and velocity from the closed form of the segment containing each time.
        ndarray, shape (m, 2, 6) (or (2, 6)), float64
            With ``sensitivity``: ``d(x1, x2)/d(x1_0, x2_0, b, alpha, beta, d)``.

        Raises
        ------
        TypeError
            ``times`` is not real.
        ValueError
            ``times`` is not 1-D, not finite, or outside the simulated interval; or
            ``sensitivity`` for a run simulated without it.
        """
        ts, scalar = self._times(times)
        xd, vd, _ = self._reference(ts)
        x: FloatArray = self._run.states(ts, xd, vd)
        if not sensitivity:
            return x[0] if scalar else x
        dx: FloatArray = self._sens_run().state_sensitivity(ts)[0]
        return (x[0], dx[0]) if scalar else (x, dx)

    def control(self, times: Any) -> FloatArray:
        """Applied control ``u`` at ``times`` (acceleration units, rad/s² or m/s²).

        ``-alpha*s`` off the sliding lines, the equivalent control ``b*e2 - d`` while sliding
        (and ``-d`` at rest), plus ``b*xd' + xd''`` when tracking. Right-continuous at events,
        except at the final time ``t[-1]``, where it is the left limit.
        Same arguments and errors as :meth:`sample`; returns shape (m,) (or a scalar).
        """
        ts, scalar = self._times(times)
        _, vd, ad = self._reference(ts)
        u: FloatArray = self._run.controls(ts, vd, ad)
        return u[0] if scalar else u

    def lyapunov(self, times: Any) -> FloatArray:
        """``V_d = e2²/2 + alpha*|e1| - d*e1`` at ``times`` (SPEC §4; energy per unit inertia).

        In rad²/s² (or m²/s²); shape (m,) float64 (or a scalar). Non-increasing in time, and
        ``V_d >= (alpha - |d|) |e1|``. Same arguments and errors as :meth:`sample`.
        """
        ts, scalar = self._times(times)
        v: FloatArray = self._run.lyapunov(ts)
        return v[0] if scalar else v

    # -- sensitivities (smc_core::sensitivity) ---------------------------------------------
    def _sens_run(self) -> _core.ExactRun:
        if not self._run.has_sensitivity:
            raise InvalidInputError(
                "sensitivity", "this run has no sensitivities; simulate it with sensitivity=True"
            )
        return self._run

    @property
    def has_sensitivity(self) -> bool:
        """Whether the run was simulated with ``sensitivity=True``."""
        return self._run.has_sensitivity

    @functools.cached_property
    def sensitivity(self) -> FloatArray:
        """Exact derivatives of each event's absolute ``(t, x1, x2)``, shape (n, 3, 6).

        ``sensitivity[k, r, j]`` is the derivative of row ``r`` (time, position, velocity of
        event ``k``, as in :attr:`t` and :attr:`x`) with respect to parameter ``j`` of
        :data:`SENSITIVITY_PARAMS` ``(x1_0, x2_0, b, alpha, beta, d)``, propagated event to
        event through the closed forms by the implicit function theorem (see the theory
        page *Sensitivities*). The ``end`` event has ``dt = 0`` and the state derivative at
        ``t_end``. With a :class:`Reference` the event's absolute state moves with the event
        time: ``dx1 = de1 + xd'(t_k) dt``, ``dx2 = de2 + xd''(t_k) dt``. NaN where a
        derivative does not exist, with the reason in :attr:`sensitivity_flags`. Read-only.

        Raises
        ------
        ValueError
            The run was simulated without ``sensitivity=True``.
        """
        run = self._sens_run()
        if isinstance(self.target, Reference):
            _, vd, ad = self.target.evaluate(self.t)
        else:
            vd = ad = _ZERO
        out: FloatArray = run.sensitivity(vd, ad)
        return out

    @property
    def sensitivity_flags(self) -> npt.NDArray[np.uint8]:
        """Why entries of :attr:`sensitivity` are NaN, shape (n,), uint8 bits of
        :class:`SensitivityFlag` (0: every entry exists); cumulative along the run."""
        out: npt.NDArray[np.uint8] = self._sens_run().sensitivity_flags
        return out

    @functools.cached_property
    def target_sensitivity(self) -> FloatArray:
        """Derivatives of each event's absolute ``(t, x1, x2)`` with respect to a constant
        target ``xd``, shape (n, 3), from translation: the run depends on ``x1(0)`` and ``xd``
        only through ``x1(0) - xd``, and ``x1 = e1 + xd``, so ``dt/dxd = -dt/dx1_0``,
        ``dx1/dxd = 1 - dx1/dx1_0``, ``dx2/dxd = -dx2/dx1_0``. Read-only.

        Raises
        ------
        ValueError
            The target is a :class:`Reference` (a tracked reference is not a parameter:
            only the six of :attr:`sensitivity` are provided), or the run has no
            sensitivities.
        """
        if isinstance(self.target, Reference):
            raise InvalidInputError(
                "target",
                "the derivative with respect to the target is defined for a constant "
                "target only; with a Reference use sensitivity (the six parameters)",
            )
        col = self.sensitivity[:, :, 0]
        out = -col
        out[:, 1] += 1.0
        return _readonly(out)

    # -- outcomes (computed once by the core: smc_core::outcome) ----------------------------
    def _outcomes(self) -> _core.Outcome:
        return self._run.outcome()

    @property
    def n_switches(self) -> int:
        """Number of ``switch`` events (sign changes of u inside ``G``)."""
        return int(self._outcomes().n_switches)

    @property
    def time_to_cruise(self) -> float:
        """Time of the first ``slide_start`` (s); 0 for a start on a sliding line; NaN if none."""
        return float(self._outcomes().time_to_cruise)

    @property
    def cruise_duration(self) -> float:
        """Time spent sliding (s): ``|e1|/beta`` at the slide start, once the slide has ended
        within the run; NaN if the run did not slide or stopped while sliding."""
        return float(self._outcomes().cruise_duration)

    @property
    def arrival_time(self) -> float:
        """First time in ``Sigma00 = {e1 = 0, |e2| <= beta}`` (s); NaN if not reached."""
        return float(self._outcomes().arrival_time)

    @property
    def settle_time(self) -> float:
        """The certified settling instant (s, status ``settled``); NaN otherwise."""
        return float(self._outcomes().settle_time)

    @property
    def basin(self) -> int:
        """:class:`~cruise_smc.Basin` code of the first landing (255 if undecided)."""
        return int(self._outcomes().basin)

    def summary(self) -> dict[str, Any]:
        """The run's outcomes as a dict (times in s; NaN for what did not happen in the run).

        Keys: ``status``, ``events``, ``n_switches``, ``time_to_cruise``, ``cruise_duration``,
        ``arrival_time``, ``settle_time``, ``t_final``, ``x_final``.
        """
        o = self._outcomes()
        return dict(
            status=self.status,
            events=len(self._run),
            n_switches=int(o.n_switches),
            time_to_cruise=float(o.time_to_cruise),
            cruise_duration=float(o.cruise_duration),
            arrival_time=float(o.arrival_time),
            settle_time=float(o.settle_time),
            t_final=float(o.t_final),
            x_final=self._x_final(),
        )

    def _x_final(self) -> tuple[float, float]:
        """The absolute final state, from the core's final error state (no array built)."""
        x = self.sample(float(self._outcomes().t_final))
        return float(x[0]), float(x[1])

    def to_pandas(self) -> pd.DataFrame:
        """The events as a DataFrame with columns t, x1, x2, e1, e2, kind, mode.

        Raises
        ------
        ImportError
            pandas is not installed (``pip install cruise_smc[pandas]``).
        """
        try:
            import pandas as pd
        except ImportError as exc:  # pragma: no cover - depends on the environment
            raise ImportError(
                "Trajectory.to_pandas needs pandas: pip install 'cruise_smc[pandas]'"
            ) from exc
        return pd.DataFrame(
            {
                "t": self.t,
                "x1": self.x[:, 0],
                "x2": self.x[:, 1],
                "e1": self.e[:, 0],
                "e2": self.e[:, 1],
                "kind": self.kind,
                "mode": self.mode,
            }
        )

    def to_control(self, times: Any = None) -> Any:
        """The run as a ``control.TimeResponseData`` (python-control), so that its plotting and
        analysis work on it.

        States and outputs ``x1 (rad)``, ``x2 (rad/s)`` (absolute, from :meth:`sample`), input
        ``u (rad/s²)`` (axis units, from :meth:`control`); the units are in the signal labels.

        Parameters
        ----------
        times : array_like, shape (m,), optional
            Non-decreasing times in ``[0, t[-1]]``, s. Default: the event times :attr:`t` and
            a uniform grid of 1000 points on ``[0, t[-1]]``, sorted without repeats.

        Returns
        -------
        control.TimeResponseData

        Raises
        ------
        ImportError
            python-control is not installed (``pip install 'cruise_smc[control]'``).
        TypeError, ValueError
            ``times`` not real numbers, not 1-D, not finite or outside ``[0, t[-1]]``.
        """
        from ._control import grid, response

        ts = grid(float(self.t[-1]), self.t, times)
        return response(
            ts,
            self.sample(ts),
            self.control(ts)[:, None],
            ["x1 (rad)", "x2 (rad/s)"],
            ["u (rad/s²)"],
            f"cruise_smc run (status {self.status})",
            "cruise_smc",
        )

    def __len__(self) -> int:
        return len(self._run)

    def __repr__(self) -> str:
        target = self.target if isinstance(self.target, float) else "Reference(...)"
        xf = self._x_final()
        return (
            f"Trajectory(status={self.status!r}, events={len(self)}, "
            f"t=[0, {self._outcomes().t_final:.6g}] s, switches={self.n_switches}, "
            f"time_to_cruise={self.time_to_cruise:.6g} s, x_final=({xf[0]:.6g}, "
            f"{xf[1]:.6g}), target={target}, axis={self.axis!r})"
        )


_ZERO = _readonly(np.zeros(1))


if TYPE_CHECKING:

    def simulate(
        axis: Axis,
        x0: Any,
        t_end: float | None = None,
        *,
        target: float | Reference = 0.0,
        settle_tol: float | None = None,
        max_events: int = DEFAULT_MAX_EVENTS,
        memory_budget: int | str | None = None,
        sensitivity: bool = False,
    ) -> Trajectory:
        """The type checker's view of the core's ``simulate`` below."""

else:
    #: Simulate one axis exactly (the documentation is the function's own): one call into the
    #: core, which converts the arguments (through :func:`_arguments` for any it does not
    #: take as they are), runs, and makes the :class:`Trajectory`.
    simulate = _core.simulate


def _arguments(
    axis: Any,
    x0: Any,
    t_end: Any,
    target: Any,
    settle_tol: Any,
    max_events: Any,
    memory_budget: Any,
    sensitivity: Any,
) -> tuple[Any, ...]:
    """The checks of :func:`simulate`'s arguments, in the order of its signature: the core's
    ``simulate`` converts the common types (an :class:`Axis`, a tuple of two finite floats,
    finite floats or ``None``, an ``int``, no ``memory_budget``, a ``bool``) itself and calls
    this for any other. Returns ``(params, (x1, x2), (xd0, vd0), t_end, settle_tol,
    max_events, memory_budget, sensitivity, target)`` converted, the target a float or the
    :class:`Reference`."""
    if not isinstance(axis, Axis):
        raise TypeError(f"axis must be a cruise_smc.Axis, got {type(axis).__name__}")
    x0a = _state("x0", x0)
    t_end_f = optional_real("t_end", t_end)
    tol = optional_real("settle_tol", settle_tol)
    n_max = count("max_events", max_events)
    if type(sensitivity) is not bool:
        raise TypeError(f"sensitivity must be a bool, got {type(sensitivity).__name__}")
    if isinstance(target, Reference):
        ref: float | Reference = target
        xd, vd, _ = target.evaluate(np.zeros(1))
        start = (float(xd[0]), float(vd[0]))
    else:
        ref = real("target", target)
        start = (ref, 0.0)
    budget = _memory_arg(memory_budget)
    return (axis.params, x0a, start, t_end_f, tol, n_max, budget, sensitivity, ref)


#: The parts of a pickled ``_core.ExactRun`` (its constructor's arguments), with the dtype of
#: each array.
_RUN_LAYOUT = (
    ("params", None),
    ("start", None),
    ("options", None),
    ("t", _pickled.F8),
    ("e", _pickled.F8),
    ("kind", _pickled.U1),
    ("mode", _pickled.U1),
    ("sensitivity", None),
)


def _load(axis: Axis, target: float | Reference, run: Any, seen: Any = None) -> Trajectory:
    """A pickled trajectory, loaded: the core's run rebuilt (and replayed) from its parts,
    then the constructor (a function, not the class, so that no opcode of a damaged pickle
    builds the class without it); a tracked reference must give back, to the bit, its values
    ``seen`` at the run's events when it was pickled.

    Raises
    ------
    InvalidInputError
        A part is damaged (named), the replay differs, or (named ``target``) the reference's
        values at the events are not those of the run.
    """
    parts = _pickled.unpack("run", run, _RUN_LAYOUT)
    tr = Trajectory(axis, target, _core.ExactRun(*parts))
    if isinstance(target, Reference) != (seen is not None):
        raise InvalidInputError(
            "target", "a tracked reference's values at the events go with it, and only with it"
        )
    if seen is not None:
        (held,) = _pickled.unpack("target", (seen,), (("values", np.dtype(np.float64)),))
        now = np.stack(tr._reference(tr.t))
        if held.shape != now.shape or held.tobytes() != now.tobytes():
            differs = (
                (held.view(np.uint64) != now.view(np.uint64)).any(axis=0)
                if held.shape == now.shape
                else np.ones(1, dtype=bool)
            )
            first = int(np.flatnonzero(differs)[0])
            raise InvalidInputError(
                "target",
                f"the reference does not give the run's values at its events (first at event "
                f"{first}, t = {show(float(tr.t[first]))} s): another reference than the run's",
            )
    return tr


def _check_start(target: float | Reference, run: _core.ExactRun) -> None:
    """Refuses a target whose ``(xd, xd')`` at t = 0 are not those the run started from (to
    the bit: the run's error coordinates are measured from them)."""
    if isinstance(target, Reference):
        xd, vd, _ = target.evaluate(np.zeros(1))
        at0 = (float(xd[0]), float(vd[0]))
    else:
        at0 = (target, 0.0)
    held = run.start[2:]
    if struct.pack("<2d", *at0) != struct.pack("<2d", *held):
        raise InvalidInputError(
            "target",
            f"its value and rate at t = 0, {at0[0]!r} and {at0[1]!r}, are not those the run "
            f"started from, {held[0]!r} and {held[1]!r}",
        )


def _state(name: str, value: Any) -> tuple[float, float]:
    """A finite (position, velocity) pair; a fast path for tuples and lists of two reals."""
    if type(value) is tuple and len(value) == 2:
        a, b = value
        if type(a) is float and type(b) is float and math.isfinite(a) and math.isfinite(b):
            return a, b
    if (
        type(value) in (tuple, list)
        and len(value) == 2
        and all(type(v) in (float, int) for v in value)
    ):
        a, b = float(value[0]), float(value[1])
        if not (math.isfinite(a) and math.isfinite(b)):
            raise InvalidInputError(name, "must be finite, got non-finite values")
        return a, b
    arr = real_array(name, value, (2,))
    return float(arr[0]), float(arr[1])

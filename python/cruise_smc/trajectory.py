"""Exact simulation of one axis and the resulting trajectory (SPEC §2, §6)."""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np
import numpy.typing as npt

from . import _core
from ._validate import count, optional_real, real, real_array
from .axis import Axis
from .reference import Reference

if TYPE_CHECKING:
    import pandas as pd

FloatArray = npt.NDArray[np.float64]
KIND_NAMES, MODE_NAMES = (np.array(n) for n in _core.names())
#: Default bound on the events after the start (SPEC §2).
DEFAULT_MAX_EVENTS: int = _core.DEFAULT_MAX_EVENTS


def _readonly(a: npt.NDArray[Any]) -> npt.NDArray[Any]:
    a.setflags(write=False)
    return a


@dataclass(frozen=True, repr=False, eq=False)
class Trajectory:
    """The exact events of one run, with exact dense evaluation between them.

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
    status : str
        The terminal event's kind.
    """

    axis: Axis
    target: float | Reference
    t: FloatArray
    e: FloatArray
    status: str
    _codes: tuple[npt.NDArray[np.uint8], npt.NDArray[np.uint8]] = field(repr=False)

    # Derived arrays, built on first use (a simulate call stays close to the engine's cost).
    @functools.cached_property
    def x(self) -> FloatArray:
        """Absolute states after each event, ``e + (xd(t), xd'(t))``, shape (n, 2), float64.

        Position (rad or m) and velocity (rad/s or m/s); read-only.
        """
        if isinstance(self.target, Reference):
            xd, vd, _ = self.target.evaluate(self.t)
            return _readonly(self.e + np.column_stack([xd, vd]))
        return _readonly(self.e + np.array([self.target, 0.0]))

    @functools.cached_property
    def kind(self) -> npt.NDArray[np.str_]:
        """Event kinds, shape (n,), numpy str array with the names of SPEC §2; read-only."""
        return _readonly(KIND_NAMES[self._codes[0]])

    @functools.cached_property
    def mode(self) -> npt.NDArray[np.str_]:
        """Mode after each event, shape (n,), numpy str array with the names of SPEC §2."""
        return _readonly(MODE_NAMES[self._codes[1]])

    # -- dense exact evaluation ------------------------------------------------------------
    def _times(self, times: Any) -> tuple[FloatArray, bool]:
        arr = np.asarray(times)
        scalar = arr.ndim == 0
        return real_array("times", arr.reshape(-1) if scalar else arr, (None,)), scalar

    def _evaluate(self, times: FloatArray, quantity: str) -> FloatArray:
        kind, mode = self._codes
        out: FloatArray = _core.evaluate(
            self.axis.params, self.t, self.e, kind, mode, times, quantity
        )
        return out

    def _reference(self, times: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
        if isinstance(self.target, Reference):
            return self.target.evaluate(times)
        zero = np.zeros_like(times)
        return np.full_like(times, self.target), zero, zero

    def sample(self, times: Any) -> FloatArray:
        """Exact absolute states at ``times``.

        Parameters
        ----------
        times : float or array_like, shape (m,)
            Times in ``[0, t[-1]]``, s.

        Returns
        -------
        ndarray, shape (m, 2) (or (2,) for a scalar time), float64
            Position and velocity from the closed form of the segment containing each time.

        Raises
        ------
        TypeError
            ``times`` is not real.
        ValueError
            ``times`` is not 1-D, not finite, or outside the simulated interval.
        """
        ts, scalar = self._times(times)
        e = self._evaluate(ts, "state")
        xd, vd, _ = self._reference(ts)
        x = e + np.column_stack([xd, vd])
        return x[0] if scalar else x

    def control(self, times: Any) -> FloatArray:
        """Applied control ``u`` at ``times`` (acceleration units, rad/s² or m/s²).

        ``-alpha*s`` off the sliding lines, the equivalent control ``b*e2 - d`` while sliding
        (and ``-d`` at rest), plus ``b*xd' + xd''`` when tracking. Right-continuous at events,
        except at the final time ``t[-1]``, where it is the left limit.
        Same arguments and errors as :meth:`sample`; returns shape (m,) (or a scalar).
        """
        ts, scalar = self._times(times)
        u = self._evaluate(ts, "control")
        _, vd, ad = self._reference(ts)
        u = u + self.axis.b * vd + ad
        return u[0] if scalar else u

    def lyapunov(self, times: Any) -> FloatArray:
        """``V_d = e2²/2 + alpha*|e1| - d*e1`` at ``times`` (SPEC §4; energy per unit inertia).

        In rad²/s² (or m²/s²); shape (m,) float64 (or a scalar). Non-increasing in time, and
        ``V_d >= (alpha - |d|) |e1|``. Same arguments and errors as :meth:`sample`.
        """
        ts, scalar = self._times(times)
        v = self._evaluate(ts, "lyapunov")
        return v[0] if scalar else v

    # -- outcomes -------------------------------------------------------------------------
    @property
    def n_switches(self) -> int:
        """Number of ``switch`` events (sign changes of u inside ``G``)."""
        return int(np.count_nonzero(self.kind == "switch"))

    @property
    def time_to_cruise(self) -> float:
        """Time of the first ``slide_start`` (s); 0 for a start on a sliding line; NaN if none."""
        if self.mode[0] in ("slide+", "slide-"):
            return 0.0
        hits = np.flatnonzero(self.kind == "slide_start")
        return float(self.t[hits[0]]) if hits.size else float("nan")

    @property
    def cruise_duration(self) -> float:
        """Exact slide duration ``|e1|/beta`` at the first slide start (s); NaN if none."""
        hits = np.flatnonzero(np.isin(self.mode, ("slide+", "slide-")))
        if not hits.size:
            return float("nan")
        return float(abs(self.e[hits[0], 0]) / self.axis.beta)

    @property
    def arrival_time(self) -> float:
        """First time in ``Sigma00 = {e1 = 0, |e2| <= beta}`` (s); NaN if not reached."""
        inside = (self.e[:, 0] == 0.0) & (np.abs(self.e[:, 1]) <= self.axis.beta)
        hits = np.flatnonzero(inside)
        return float(self.t[hits[0]]) if hits.size else float("nan")

    def summary(self) -> dict[str, Any]:
        """The run's outcomes as a dict (times in s)."""
        return {
            "status": self.status,
            "events": len(self.t),
            "switches": self.n_switches,
            "time_to_cruise": self.time_to_cruise,
            "cruise_duration": self.cruise_duration,
            "arrival_time": self.arrival_time,
            "t_final": float(self.t[-1]),
            "x_final": (float(self.x[-1, 0]), float(self.x[-1, 1])),
        }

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

    def __len__(self) -> int:
        return len(self.t)

    def __repr__(self) -> str:
        target = self.target if isinstance(self.target, float) else "Reference(...)"
        return (
            f"Trajectory(status={self.status!r}, events={len(self.t)}, "
            f"t=[0, {self.t[-1]:.6g}] s, switches={self.n_switches}, "
            f"time_to_cruise={self.time_to_cruise:.6g} s, x_final=({self.x[-1, 0]:.6g}, "
            f"{self.x[-1, 1]:.6g}), target={target}, axis={self.axis!r})"
        )


def simulate(
    axis: Axis,
    x0: Any,
    t_end: float | None = None,
    *,
    target: float | Reference = 0.0,
    settle_tol: float | None = None,
    max_events: int = DEFAULT_MAX_EVENTS,
) -> Trajectory:
    """Simulate one axis exactly, event by event (no step size, no tolerance).

    Parameters
    ----------
    axis : Axis
        Plant and controller parameters.
    x0 : array_like, shape (2,)
        Initial absolute state (position, velocity) at t = 0.
    t_end : float or None
        Horizon, s (>= 0). ``None`` requires ``settle_tol``.
    target : float or Reference, default 0.0
        Regulator target ``xd`` (position units) or a :class:`Reference` to track.
    settle_tol : float or None
        Certified settling tolerance on ``|x1 - xd|`` (> 0): stop at the exact first instant
        with ``V_d <= (alpha - |d|) * settle_tol``, after which ``|x1 - xd| <= settle_tol``
        forever (status ``"settled"``).
    max_events : int, default 1_000_000
        Bound on the events after the start (the terminal one excluded). A run that needs
        more events before its horizon or settling instant stops with status
        ``"max_events"`` at its last event and keeps what it computed; a run that ends within
        the bound ends normally.

    Returns
    -------
    Trajectory
        Events from ``start`` to one terminal event ``end`` (at ``t_end``), ``settled`` or
        ``max_events``.

    Raises
    ------
    TypeError
        ``axis`` is not an :class:`Axis`, ``target`` neither a real nor a :class:`Reference`,
        or an argument is not a number.
    ValueError
        ``x0`` not of shape (2,) or not finite, ``t_end`` negative or not finite,
        ``settle_tol`` not positive, both ``t_end`` and ``settle_tol`` missing,
        ``max_events`` negative; the message names the argument.

    Examples
    --------
    >>> import cruise_smc as cs
    >>> tr = cs.simulate(cs.Axis.from_physical(0.0206, 0.05, 0.1, 1.0), (0.5, 1.5), 5.0)
    >>> tr.kind[:3].tolist()
    ['start', 'slide_start', 'slide_end']
    """
    if not isinstance(axis, Axis):
        raise TypeError(f"axis must be a cruise_smc.Axis, got {type(axis).__name__}")
    x0a = _state("x0", x0)
    t_end_f = optional_real("t_end", t_end)
    tol = optional_real("settle_tol", settle_tol)
    n_max = count("max_events", max_events)
    if isinstance(target, Reference):
        ref: float | Reference = target
        xd, vd, _ = target.evaluate(np.zeros(1))
        start = (float(xd[0]), float(vd[0]))
    else:
        ref = real("target", target)
        start = (ref, 0.0)
    e0 = (x0a[0] - start[0], x0a[1] - start[1])  # Python floats: overflow gives inf, no warning
    if not (math.isfinite(e0[0]) and math.isfinite(e0[1])):
        raise ValueError(f"x0 - target must be finite, got {list(e0)}")
    t, e, kind, mode = _core.simulate(*axis.params, e0[0], e0[1], t_end_f, tol, n_max)
    return Trajectory(
        axis=axis,
        target=ref,
        t=_readonly(t),
        e=_readonly(e),
        status=str(KIND_NAMES[kind[-1]]),
        _codes=(_readonly(kind), _readonly(mode)),
    )


def _state(name: str, value: Any) -> tuple[float, float]:
    """A finite (position, velocity) pair; a fast path for tuples and lists of two reals."""
    if (
        type(value) in (tuple, list)
        and len(value) == 2
        and all(type(v) in (float, int) for v in value)
    ):
        a, b = float(value[0]), float(value[1])
        if not (math.isfinite(a) and math.isfinite(b)):
            raise ValueError(f"{name} must be finite, got non-finite values")
        return a, b
    arr = real_array(name, value, (2,))
    return float(arr[0]), float(arr[1])

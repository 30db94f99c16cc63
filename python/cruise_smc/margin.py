"""Basin margins: distance of a start to the nearest basin boundary, in the state and in the
parameters (SPEC §4; the math is in the core, ``smc_core::margin``)."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import numpy.typing as npt

from . import _core, memory
from .axis import Axis
from .errors import InvalidInputError
from .memory import MemoryBudget

FloatArray = npt.NDArray[np.float64]
#: Starts per call into the core: between calls Python serves Ctrl-C (the three parameter
#: margins of a start cost a few milliseconds with the guaranteed zero isolation, 2 to 25 ms
#: on this project's 2-core machine, so a chunk returns within about a quarter of a second).
CHUNK = 64
#: Bytes per start: the contiguous error states (2 x 8) and up to three float64 outputs.
_BYTES_PER_START = 16 + 3 * 8


def _in_chunks(call: Any, e1: FloatArray, e2: FloatArray) -> list[Any]:
    """``call(e1[s:e], e2[s:e])`` for consecutive chunks of :data:`CHUNK` starts; a Ctrl-C
    raises ``KeyboardInterrupt`` between chunks (nothing partial is returned)."""
    return [call(e1[s : s + CHUNK], e2[s : s + CHUNK]) for s in range(0, max(e1.size, 1), CHUNK)]


def _states(
    axis: Any, x1: Any, x2: Any, target: Any, memory_budget: MemoryBudget
) -> tuple[tuple[int, ...], Any, Any]:
    if not isinstance(axis, Axis):
        raise TypeError(f"axis must be a cruise_smc.Axis, got {type(axis).__name__}")
    if isinstance(target, bool) or not isinstance(target, int | float):
        raise TypeError(f"target must be a real number, got {type(target).__name__}")
    if not math.isfinite(target):
        raise InvalidInputError("target", f"must be finite, got {target!r}")
    arrays = []
    for name, v in (("x1", x1), ("x2", x2)):
        try:
            a = np.asarray(v, dtype=np.float64)
        except (TypeError, ValueError) as err:
            raise TypeError(f"{name} must be an array of real numbers: {err}") from None
        if not np.all(np.isfinite(a)):
            raise InvalidInputError(name, "must be finite (it has NaN or inf values)")
        arrays.append(a)
    try:
        e1, e2 = np.broadcast_arrays(arrays[0] - float(target), arrays[1])
    except ValueError:
        raise InvalidInputError(
            "x1, x2",
            f"do not broadcast together: shapes {arrays[0].shape} and {arrays[1].shape}",
        ) from None
    shape = e1.shape
    memory.check("x1", f"margins of {e1.size} starts", e1.size, _BYTES_PER_START, memory_budget)
    return (
        shape,
        np.ascontiguousarray(e1, dtype=np.float64).ravel(),
        np.ascontiguousarray(e2, dtype=np.float64).ravel(),
    )


def basin_margin(
    axis: Axis,
    x1: Any,
    x2: Any,
    *,
    target: float = 0.0,
    scale: tuple[float, float] | None = None,
    memory_budget: MemoryBudget = None,
) -> FloatArray:
    """Distance from each start to the nearest basin boundary (the gamma curves of SPEC §4).

    The metric is ``sqrt((dx1/s1)**2 + (dx2/s2)**2)`` with ``(s1, s2) = (beta/b, beta)`` by
    default (so both coordinates are in units of the cruise motion: ``beta/b`` is the distance
    covered while the speed relaxes), or the given ``scale``. The boundary is the union of the
    four curves of :func:`boundary_curves` (``gamma2+``, ``gamma1-``, ``gamma2-``,
    ``gamma1+``); the minimum over each curve is found by the core from the stationary points
    of the squared distance, each isolated with a guarantee and bisected on interval enclosures
    (``smc_core::margin::state_margin``; see :doc:`/theory/basins`).

    Parameters
    ----------
    axis : Axis
        Plant and controller parameters.
    x1, x2 : array_like
        Absolute positions and velocities of the starts (broadcast together).
    target : float, default 0.0
        Target position.
    scale : (float, float), optional
        Positive finite scales ``(s1, s2)`` of position and velocity.
    memory_budget : int or str, optional
        Bytes the call may hold (:mod:`cruise_smc.memory`).

    Returns
    -------
    ndarray of float64
        The distances, of the broadcast shape of ``x1`` and ``x2``; 0 on a boundary.

    Raises
    ------
    TypeError, ValueError
        Naming the offending argument (``axis``, ``x1``, ``x2``, ``target``, ``scale``).
        More starts than the memory budget holds (:mod:`cruise_smc.memory`): a ``ValueError``
        naming ``x1``, before any work.

    Notes
    -----
    Ctrl-C raises ``KeyboardInterrupt`` within one chunk of :data:`CHUNK` starts.
    """
    shape, e1, e2 = _states(axis, x1, x2, target, memory_budget)
    if scale is None:
        s = (axis.beta / axis.b, axis.beta)
    else:
        try:
            s1, s2 = (float(v) for v in scale)
        except (TypeError, ValueError):
            raise TypeError(f"scale must be a pair of positive numbers, got {scale!r}") from None
        if not (math.isfinite(s1) and math.isfinite(s2) and s1 > 0 and s2 > 0):
            raise InvalidInputError(
                "scale", f"must be a pair of positive finite numbers, got {scale!r}"
            )
        s = (s1, s2)
    parts = _in_chunks(lambda a, b: _core.basin_state_margin(axis.params, a, b, s), e1, e2)
    out: FloatArray = np.concatenate(parts).reshape(shape)
    return out


def parameter_margins(
    axis: Axis, x1: Any, x2: Any, *, target: float = 0.0, memory_budget: MemoryBudget = None
) -> dict[str, FloatArray]:
    """Smallest change of ``b``, ``alpha`` or ``d`` that changes each start's basin.

    For ``b`` and ``alpha`` the relative change ``delta`` (``p -> p*(1 + delta)``), for ``d``
    the change relative to alpha (``d -> d + delta*alpha``, since ``d`` is often 0), signed
    (the direction that changes the basin; ties go to ``delta > 0``), of smallest ``|delta|``
    among the parameters Theorem 5 admits (``alpha > b*beta + |d|``, searched up to ``1 - 1e-6``
    of each limit, ``alpha`` up to ``delta = 1e12``, ``b`` down to ``1e-3 b``, below which the
    invariants lose their digits to cancellation); ``+inf`` if none does
    (e.g. on Sigma00, always T). The basin can only change where one of ``gamma+ - gamma+(0,
    -beta)``, ``gamma-``, ``gamma- - gamma-(0, beta)``, ``gamma+`` vanishes as a function of
    ``delta``: the core isolates every zero of the invariants the start's region consults with
    a guarantee (interval arithmetic on the closed forms and their derivatives, cells halved
    until each is proved zero-free or monotone, so two close zeros, a thin sliver of another
    basin, are both found) and bisects each on the enclosures, so a margin is exact up to the
    rounding of the closed form at the zero (``smc_core::margin::parameter_margin``,
    ``smc_core::interval``).

    Parameters
    ----------
    axis : Axis
        Plant and controller parameters.
    x1, x2 : array_like
        Absolute positions and velocities of the starts (broadcast together).
    target : float, default 0.0
        Target position.
    memory_budget : int or str, optional
        Bytes the call may hold (:mod:`cruise_smc.memory`).

    Returns
    -------
    dict of str to ndarray of float64
        ``{"b", "alpha", "d"}`` to the signed margins, of the broadcast shape.

    Raises
    ------
    TypeError, ValueError
        Naming the offending argument (``axis``, ``x1``, ``x2``, ``target``).
        More starts than the memory budget holds (:mod:`cruise_smc.memory`): a ``ValueError``
        naming ``x1``, before any work.

    Notes
    -----
    Ctrl-C raises ``KeyboardInterrupt`` within one chunk of :data:`CHUNK` starts (about a
    quarter of a second).
    """
    shape, e1, e2 = _states(axis, x1, x2, target, memory_budget)
    parts = _in_chunks(lambda a, b: _core.basin_parameter_margins(axis.params, a, b), e1, e2)
    names = parts[0][1]
    rows = np.concatenate([p[0] for p in parts], axis=1)
    return {name: rows[k].reshape(shape) for k, name in enumerate(names)}

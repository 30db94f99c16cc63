"""python-control interop (the extra ``control``): plants in, time responses out.

``Axis.from_plant`` reads a plant ``K/(s (J s + b))`` (or ``K/(s (tau s + 1))``) from a
``control.TransferFunction`` or ``control.StateSpace``; the runs' ``to_control`` methods return
a ``control.TimeResponseData`` whose signal labels carry the units (it has no units field).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
import numpy.typing as npt

from .errors import InvalidInputError

FloatArray = npt.NDArray[np.float64]

#: Points of the uniform grid that ``to_control`` adds to the event times by default.
DEFAULT_GRID_POINTS = 1000
#: Relative size below which a polynomial coefficient of a plant counts as zero (a
#: ``StateSpace`` converted to a transfer function leaves round-off in place of exact zeros).
_ZERO_RTOL = 1e-10


def import_control() -> Any:
    """The ``control`` module, or an ``ImportError`` saying how to install it."""
    try:
        import control
    except ImportError as exc:  # pragma: no cover - the test extras install it
        raise ImportError(
            "python-control is not installed: pip install 'cruise_smc[control]'"
        ) from exc
    return control


def _trim(c: FloatArray) -> FloatArray:
    """Leading coefficients that are round-off (relative to the largest) dropped."""
    scale = float(np.max(np.abs(c))) if c.size else 0.0
    nz = np.flatnonzero(np.abs(c) > _ZERO_RTOL * scale)
    return c[nz[0] :] if nz.size else c[-1:]


def _poly(c: FloatArray) -> str:
    terms = []
    deg = len(c) - 1
    for i, v in enumerate(c):
        p = deg - i
        terms.append(f"{v:g}" + ("" if p == 0 else " s" if p == 1 else f" s^{p}"))
    return " + ".join(terms)


def plant_gains(sys: Any) -> tuple[float, float]:
    """``(b, k)`` of a plant ``K/(s (J s + b^))``: ``b = b^/J`` (1/s) and the input gain
    ``k = K/J`` (acceleration per unit of input), so that ``x2' = -b x2 + k u``.

    Raises ``TypeError`` for anything but a continuous-time SISO ``TransferFunction`` or
    ``StateSpace`` and :class:`~cruise_smc.InvalidInputError` (``sys``) naming the expected
    form and what was found.
    """
    ct = import_control()
    if not isinstance(sys, ct.TransferFunction | ct.StateSpace):
        raise TypeError(
            f"sys must be a control.TransferFunction or control.StateSpace, "
            f"got {type(sys).__name__}"
        )
    if (sys.ninputs, sys.noutputs) != (1, 1):
        raise InvalidInputError(
            "sys",
            f"must be single-input single-output, got {sys.ninputs} inputs and "
            f"{sys.noutputs} outputs",
        )
    if sys.dt not in (0, None):
        raise InvalidInputError("sys", f"must be continuous-time (dt = 0), got dt = {sys.dt}")
    tf = ct.tf(sys)
    num = _trim(np.asarray(tf.num_list[0][0], dtype=np.float64))
    den = _trim(np.asarray(tf.den_list[0][0], dtype=np.float64))
    found = f"found ({_poly(num)})/({_poly(den)})"
    expected = "must be of the form K/(s (J s + b)) or K/(s (tau s + 1)) with K, J, b > 0"
    if len(num) != 1 or len(den) != 3:
        raise InvalidInputError(
            "sys", f"{expected}: a constant numerator over a second-order denominator; {found}"
        )
    a2, a1, a0 = (float(v) for v in den)
    if abs(a0) > _ZERO_RTOL * max(abs(a2), abs(a1)):
        raise InvalidInputError(
            "sys", f"{expected}: the denominator must have a pole at s = 0; {found}"
        )
    b, k = a1 / a2, float(num[0]) / a2
    if not b > 0:
        raise InvalidInputError(
            "sys", f"{expected}: the damping b/J must be > 0, got {b:g} 1/s; {found}"
        )
    if not k > 0:
        raise InvalidInputError(
            "sys", f"{expected}: the input gain K/J must be > 0, got {k:g}; {found}"
        )
    return b, k


def grid(t_end: float, events: FloatArray, times: Any) -> FloatArray:
    """The times of a ``to_control`` response: ``times`` as given (1-D, finite, within
    ``[0, t_end]``, non-decreasing) or, for ``None``, the event times and a uniform grid of
    :data:`DEFAULT_GRID_POINTS` points on ``[0, t_end]``, sorted without repeats
    (:class:`~cruise_smc.InvalidInputError` naming ``times`` otherwise)."""
    if times is None:
        return np.unique(np.concatenate([events, np.linspace(0.0, t_end, DEFAULT_GRID_POINTS)]))
    try:
        ts = np.asarray(times, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise TypeError(f"times must be an array of real numbers: {exc}") from exc
    if ts.ndim != 1 or ts.size == 0:
        raise InvalidInputError("times", f"must be a non-empty 1-D array, got shape {ts.shape}")
    if not np.all(np.isfinite(ts)):
        raise InvalidInputError("times", "must be finite")
    if ts[0] < 0 or ts[-1] > t_end or np.any(np.diff(ts) < 0):
        raise InvalidInputError(
            "times",
            f"must be non-decreasing within [0, t_end] = [0, {t_end:g}] s, got "
            f"[{ts.min():g}, {ts.max():g}]",
        )
    return ts


def sample_index(t: FloatArray, ts: FloatArray, rule: str) -> npt.NDArray[np.intp]:
    """Indices of ``ts`` in the sample times ``t``; :class:`~cruise_smc.InvalidInputError`
    naming ``times`` with ``rule`` for a time that is not one of them."""
    idx = np.searchsorted(t, ts)
    if np.any(idx >= len(t)) or np.any(t[np.minimum(idx, len(t) - 1)] != ts):
        raise InvalidInputError("times", rule)
    return idx


def response(
    t: FloatArray,
    states: FloatArray,
    inputs: FloatArray,
    state_labels: Sequence[str],
    input_labels: Sequence[str],
    title: str,
    sysname: str,
) -> Any:
    """A ``control.TimeResponseData`` with the states as outputs (``y = x``); ``states`` and
    ``inputs`` have shape ``(m, n)``, one row per time."""
    ct = import_control()
    x = np.ascontiguousarray(np.asarray(states, dtype=np.float64).T)
    u = np.ascontiguousarray(np.asarray(inputs, dtype=np.float64).T)
    return ct.TimeResponseData(
        np.asarray(t, dtype=np.float64),
        x.copy(),
        states=x,
        inputs=u,
        issiso=False,
        output_labels=list(state_labels),
        state_labels=list(state_labels),
        input_labels=list(input_labels),
        title=title,
        sysname=sysname,
    )

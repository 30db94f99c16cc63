"""The probability of each basin for a random start, given the parameters (``f(theta)``).

For a start whose position ``x1`` and velocity ``x2`` are independent, each a point, uniform
or normal, the probability that it lands in Gamma_r, Gamma_l or T is an integral over ``x2``
of the position law's distribution function at the basin boundaries (SPEC §4), which the Rust
core computes per parameter row (``smc_core::basin_probability``): in closed form for a
uniform position with a uniform or point velocity (the boundary curves are integrated
exactly between the points where they cross the box edges, found by Lambert W), and by
Gauss-Legendre quadrature with an a-priori error bound (at most about ``1e-14``) otherwise.
Averaged over parameter draws this is the conditional Monte Carlo estimator of a basin
fraction under parameter uncertainty.
"""

from __future__ import annotations

import numbers
from typing import Any

import numpy as np
import numpy.typing as npt

from . import _core, memory
from ._validate import threads as threads_arg
from .axis import Axis
from .errors import InvalidInputError
from .memory import MemoryBudget

FloatArray = npt.NDArray[np.float64]
BoolArray = npt.NDArray[np.bool_]
#: Bytes per row of the result: three float64 probabilities and a validity flag.
ROW_BYTES = 3 * 8 + 1

Law = tuple[str, float, float]


def start_law(name: str, value: Any) -> Law:
    """``value`` as the core's law ``(kind, p, q)`` of the start coordinate ``name``.

    Accepted: a pair ``(low, high)`` (uniform), a :class:`cruise_smc.montecarlo.Uniform` or
    :class:`~cruise_smc.montecarlo.Normal`, a frozen ``scipy.stats.uniform`` or
    ``scipy.stats.norm``, or a real number (every start at that value). The numbers are
    checked by the core (finite, ``low < high``, ``std > 0``), which names ``name``.

    Raises
    ------
    TypeError
        Any other kind of value.
    """
    from .montecarlo import Normal, Uniform

    if isinstance(value, Uniform):
        return ("uniform", value.low, value.high)
    if isinstance(value, Normal):
        return ("normal", value.mean, value.std)
    if isinstance(value, numbers.Real) and not isinstance(value, bool | np.bool_):
        return ("point", float(value), 0.0)
    dist = getattr(getattr(value, "dist", None), "name", None)
    if dist == "uniform":
        low, high = value.support()
        return ("uniform", float(low), float(high))
    if dist == "norm":
        return ("normal", float(value.mean()), float(value.std()))
    if isinstance(value, tuple | list) and len(value) == 2:
        low, high = value
        if all(isinstance(v, numbers.Real) and not isinstance(v, bool) for v in value):
            return ("uniform", float(low), float(high))
    raise TypeError(
        f"{name} must be a (low, high) range, a cruise_smc.montecarlo Uniform or Normal, a "
        f"frozen scipy.stats uniform or norm, or a number; got {type(value).__name__} "
        "(the probabilities are exact only for these laws)"
    )


def _column(name: str, value: Any) -> FloatArray:
    a = np.asarray(value)
    if a.dtype == object or a.dtype.kind not in "iuf":
        raise TypeError(f"{name} must be an array of real numbers, got dtype {a.dtype}")
    if a.ndim > 1:
        raise InvalidInputError(name, f"must be a scalar or 1-D, got shape {a.shape}")
    return np.ascontiguousarray(a, dtype=np.float64).reshape(-1)


def probability_rows(
    b: Any,
    alpha: Any,
    beta: Any,
    d: Any,
    target: Any,
    x1: Any,
    x2: Any,
    *,
    on_invalid: str = "flag",
    threads: int | None = None,
    memory_budget: MemoryBudget = None,
) -> tuple[FloatArray, BoolArray]:
    """Basin probabilities of parameter rows given as columns, with the rows' validity.

    The entry point of a chunk of a sweep: each column is a scalar or a 1-D array of the
    number of rows (``n``); the work runs in the Rust core in parallel with the GIL released,
    after a memory check, and Ctrl-C raises ``KeyboardInterrupt``.

    Parameters
    ----------
    b, alpha, beta, d, target : float or array_like, 1-D
        Parameters of each row (``target`` the absolute target position).
    x1, x2 : law
        The start's position (absolute) and velocity laws, shared by every row (see
        :func:`start_law`).
    on_invalid : {"flag", "raise"}
        A row outside Theorem 5 (or with a non-finite target) gets NaN probabilities and
        ``valid = False``, or raises.
    threads : int, optional
        Worker threads (default: all cores).
    memory_budget : int or str, optional
        As in :func:`cruise_smc.run_batch`: ``n`` rows of :data:`ROW_BYTES` must fit.

    Returns
    -------
    probabilities : ndarray, shape (n, 3)
        ``P(Gamma_r), P(Gamma_l), P(T)`` per row (:class:`cruise_smc.Basin` order).
    valid : ndarray of bool, shape (n,)
        Whether the row is valid.

    Raises
    ------
    TypeError
        A column is not numeric, a law of an unsupported kind.
    ValueError
        Columns of different lengths or not 1-D, a bad law (``InvalidInputError`` naming
        ``x1`` or ``x2``), an invalid row with ``on_invalid="raise"`` (naming ``params``), a
        bad ``threads``, the rows above the memory budget (naming ``params``).
    """
    if on_invalid not in ("raise", "flag"):
        raise InvalidInputError("on_invalid", f"must be 'raise' or 'flag', got {on_invalid!r}")
    law1, law2 = start_law("x1", x1), start_law("x2", x2)
    n_threads = threads_arg(threads)
    cols = (
        _column("b", b),
        _column("alpha", alpha),
        _column("beta", beta),
        _column("d", d),
        _column("target", target),
    )
    n = max((c.size for c in cols if c.size != 1), default=1)
    memory.check("params", f"basin probabilities of {n} rows", n, ROW_BYTES, memory_budget)
    probs, valid = _core.basin_probabilities(cols, law1, law2, on_invalid == "flag", n_threads)
    return probs, valid


def basin_probabilities(
    params: Any,
    x1: Any,
    x2: Any,
    *,
    target: float | None = None,
    on_invalid: str = "raise",
    threads: int | None = None,
    memory_budget: MemoryBudget = None,
) -> FloatArray:
    """Probability of each basin for a random start, given each parameter row (``f(theta)``).

    The start's position ``x1`` and velocity ``x2`` are independent. For a uniform position
    with a uniform (or fixed) velocity the probabilities are closed forms: at each velocity a
    basin is an interval of positions bounded by a gamma level set ``x1 = c(x2)`` (SPEC §4),
    whose integral has a closed form between the velocities where it crosses the box edges,
    and those are the real branches of Lambert W. With a normal position or velocity they are
    Gauss-Legendre integrals on pieces where the integrand is analytic, each with an
    a-priori error bound (the normal velocity kept within 8.5 standard deviations); the total
    bound is at most about ``1e-14`` per probability. Both are exact to about ``1e-15``
    beside rounding in the inputs (checked against 40-digit quadrature,
    ``tests/core/test_basin_probability.py``). Averaged over parameter draws the rows give the
    conditional Monte Carlo estimate of the basin fractions (the average of ``f(theta)`` is
    unbiased, its variance only the parameters' share).

    Parameters
    ----------
    params : Axis or array_like
        An :class:`Axis` (one row), or rows ``(b, alpha, beta, d[, target])``: shape
        ``(4,)`` or ``(5,)`` for one row, ``(n, 4)`` or ``(n, 5)`` for ``n`` rows.
    x1 : (low, high), Uniform, Normal, frozen scipy.stats uniform or norm, or float
        Law of the absolute initial position: uniform on a range (a pair or
        :class:`cruise_smc.montecarlo.Uniform`), normal (:class:`~cruise_smc.montecarlo.Normal`),
        or a fixed position.
    x2 : same kinds
        Law of the initial velocity.
    target : float, optional
        Target position of an :class:`Axis` or of rows without a target column (default 0).
    on_invalid : {"raise", "flag"}
        A row outside Theorem 5 raises, or gets NaN probabilities.
    threads : int, optional
        Worker threads of the Rust core (default: all cores).
    memory_budget : int or str, optional
        As in :func:`run_batch`.

    Returns
    -------
    ndarray, shape (3,) for one row, (n, 3) for n rows
        ``P(Gamma_r), P(Gamma_l), P(T)`` in :class:`Basin` order (each in ``[0, 1]``, summing
        to 1 within rounding).

    Raises
    ------
    TypeError
        ``params`` or a law of an unsupported kind.
    ValueError
        Rows of another shape, ``target`` given with a target column, a bad law
        (naming ``x1`` or ``x2``), an invalid row with ``on_invalid="raise"`` (naming
        ``params`` and the row), a bad ``threads``, the rows above the memory budget.
    KeyboardInterrupt
        Ctrl-C during the work.

    Examples
    --------
    >>> import cruise_smc as cs
    >>> p = cs.basin_probabilities(cs.Axis(2.0, 5.0, 1.0), (-3, 3), (-2, 2))
    >>> print(p.round(6), p.sum().round(12))
    [0.488915 0.488915 0.022171] 1.0
    """
    if isinstance(params, Axis):
        rows: FloatArray = np.array([[params.b, params.alpha, params.beta, params.d]])
        one = True
    else:
        arr = np.asarray(params)
        if arr.dtype == object or arr.dtype.kind not in "iuf":
            raise TypeError(
                "params must be an Axis or an array of rows (b, alpha, beta, d[, target]), "
                f"got {type(params).__name__} of dtype {arr.dtype}"
            )
        one = arr.ndim == 1
        rows = np.asarray(arr.reshape(1, -1) if one else arr, dtype=np.float64)
        if rows.ndim != 2 or rows.shape[1] not in (4, 5):
            raise InvalidInputError(
                "params",
                f"must be rows (b, alpha, beta, d[, target]) of shape (4,), (5,), (n, 4) or "
                f"(n, 5), got shape {arr.shape}",
            )
    if rows.shape[1] == 5:
        if target is not None:
            raise InvalidInputError("target", "is given by the fifth column of params")
        tcol: Any = rows[:, 4]
    else:
        tcol = 0.0 if target is None else target
    probs, _ = probability_rows(
        rows[:, 0],
        rows[:, 1],
        rows[:, 2],
        rows[:, 3],
        tcol,
        x1,
        x2,
        on_invalid=on_invalid,
        threads=threads,
        memory_budget=memory_budget,
    )
    out: FloatArray = probs[0] if one else probs
    return out

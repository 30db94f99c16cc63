"""Basins of attraction Gamma_r, Gamma_l and T (the paper's eqs. 20-23, SPEC §4)."""

from __future__ import annotations

import enum
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
import numpy.typing as npt

from . import _core
from ._tables import code_enum
from ._validate import threads as threads_arg
from .axis import Axis
from .basin_probability import basin_probabilities
from .batch import _param_values, prepare_inputs, strided_inputs
from .errors import InvalidInputError
from .memory import MemoryBudget

if TYPE_CHECKING:
    from matplotlib.axes import Axes

FloatArray = npt.NDArray[np.float64]


if TYPE_CHECKING:

    class Basin(enum.IntEnum):
        """The type checker's view of the members made from the core's table below."""

        GAMMA_R: Basin
        GAMMA_L: Basin
        T: Basin

else:
    Basin = code_enum(
        "Basin",
        _core.basin_names(),
        __name__,
        "Where a trajectory lands first (codes of :func:`classify`, from the core's table "
        "``smc_core::basin::Basin::ALL``): GAMMA_R slides on ``Sigma0+ = {x1 > xd, x2 = "
        "-beta}``, from the right; GAMMA_L slides on ``Sigma0- = {x1 < xd, x2 = +beta}``, from "
        "the left; T reaches ``Sigma00 = {x1 = xd, |x2| <= beta}`` without sliding.",
    )


#: Label of a sample whose basin is undecided (invalid row with ``on_invalid="flag"``).
UNDECIDED: int = _core.basin_codes()[3]


def _params(axis_or_params: Any) -> tuple[Axis | None, dict[str, Any]]:
    if isinstance(axis_or_params, Axis):
        return axis_or_params, {"b": None, "alpha": None, "beta": None, "d": None}
    if isinstance(axis_or_params, dict):
        unknown = set(axis_or_params) - {"b", "alpha", "beta", "d"}
        if unknown:
            raise InvalidInputError(
                "axis_or_params", f"has unknown parameter names {sorted(unknown)}"
            )
        p = {k: axis_or_params.get(k) for k in ("b", "alpha", "beta", "d")}
        return None, p
    if isinstance(axis_or_params, tuple | list) and len(axis_or_params) in (3, 4):
        names = ("b", "alpha", "beta", "d")
        p = dict(zip(names, axis_or_params, strict=False))
        p.setdefault("d", None)
        return None, p
    raise TypeError(
        "axis_or_params must be an Axis, a dict of b, alpha, beta[, d] arrays, or a tuple "
        f"(b, alpha, beta[, d]); got {type(axis_or_params).__name__}"
    )


def classify(
    axis_or_params: Any,
    x1: Any,
    x2: Any,
    *,
    target: Any = 0.0,
    on_invalid: str = "raise",
    threads: int | None = None,
    memory_budget: MemoryBudget = None,
) -> npt.NDArray[np.uint8]:
    """Basin of each initial state by exact simulation up to its first arrival in Sigma00.

    Each sample needs at most 3 events after its start (SPEC §4); samples run in parallel in
    the Rust core with the GIL released.

    Parameters
    ----------
    axis_or_params : Axis, dict or tuple
        An :class:`Axis`, or arrays ``b`` (1/s), ``alpha`` (rad/s²), ``beta`` (rad/s)
        ``[, d]`` (rad/s²) broadcast with ``x1, x2``, as a dict or a tuple.
    x1, x2 : array_like of float
        Initial absolute positions (rad or m) and velocities (rad/s or m/s); any shapes that
        broadcast together with the parameters and ``target``.
    target : array_like, default 0.0
        Target position (rad or m), broadcast like ``x1``.
    on_invalid, threads, memory_budget
        As in :func:`run_batch`.

    Returns
    -------
    ndarray of uint8, broadcast shape
        :class:`Basin` codes (:data:`UNDECIDED` = 255 for invalid rows with
        ``on_invalid="flag"``).

    Raises
    ------
    TypeError
        ``axis_or_params`` is not an Axis, dict or tuple; an input is not numeric.
    ValueError
        Unknown parameter names, inputs that do not broadcast or are not finite, a row that
        breaks Theorem 5 (with ``on_invalid="raise"``), a bad ``threads``, a grid above the
        memory budget; as :func:`run_batch`.
    KeyboardInterrupt
        Ctrl-C during the work (a plain array cannot say that it is partial).
    """
    if on_invalid not in ("raise", "flag"):
        raise InvalidInputError("on_invalid", f"must be 'raise' or 'flag', got {on_invalid!r}")
    n_threads = threads_arg(threads)
    axis, p = _params(axis_or_params)
    params = _param_values(axis, p)
    # Broadcast by strides: a grid from (1, n) and (m, 1) arrays is read in place.
    shape, cols = strided_inputs(
        {"x1": x1, "x2": x2, **params, "target": target},
        out_bytes=1,
        memory_budget=memory_budget,
    )
    labels = _core.classify(tuple(cols), list(shape), on_invalid == "flag", n_threads)
    out: npt.NDArray[np.uint8] = labels.reshape(shape)
    return out


def classify_analytic(
    axis_or_params: Any,
    x1: Any,
    x2: Any,
    *,
    target: Any = 0.0,
    on_invalid: str = "raise",
    threads: int | None = None,
    memory_budget: MemoryBudget = None,
) -> npt.NDArray[np.uint8]:
    """Basin of each initial state by the analytic gamma formulas of SPEC §4.

    ``Gamma_r = {sigma > 0, gamma+ >= gamma+(0, -beta)} U {x1 >= 0, x2 <= -beta, gamma- >= 0}``,
    ``Gamma_l`` symmetric, ``T`` the rest (Sigma00 included), with the disturbed gammas when
    ``d != 0``. Same arguments, result and errors as :func:`classify`.
    """
    if on_invalid not in ("raise", "flag"):
        raise InvalidInputError("on_invalid", f"must be 'raise' or 'flag', got {on_invalid!r}")
    axis, p = _params(axis_or_params)
    params = _param_values(axis, p)
    shape, flat = prepare_inputs(
        {"x1": x1, "x2": x2, **params, "target": target},
        out_bytes=1,
        memory_budget=memory_budget,
        what="a classification",
    )
    labels = _core.classify_analytic(tuple(flat), on_invalid == "flag", threads_arg(threads))
    out: npt.NDArray[np.uint8] = labels.reshape(shape)
    return out


@dataclass(frozen=True, eq=False)
class BasinMap:
    """Basin labels on a grid: ``labels[i, j]`` is the basin of ``(x1[j], x2[i])``.

    Returned by :func:`basin_map`; the arrays are read-only.

    Attributes
    ----------
    axis : Axis
        The axis whose basins these are.
    x1 : ndarray, shape (nx,)
        Positions (absolute), position units.
    x2 : ndarray, shape (ny,)
        Velocities, position/s.
    labels : ndarray of uint8, shape (ny, nx)
        :class:`Basin` codes.
    target : float
        Target position.
    method : str
        ``"simulate"`` or ``"analytic"``.
    """

    axis: Axis
    x1: FloatArray
    x2: FloatArray
    labels: npt.NDArray[np.uint8]
    target: float
    method: str

    def fractions(self) -> dict[Basin, float]:
        """Fraction of grid points in each basin."""
        counts = np.bincount(self.labels.reshape(-1), minlength=3)
        return {b: float(counts[b]) / self.labels.size for b in Basin}

    def to_xarray(self) -> Any:
        """The labels as an ``xarray.DataArray`` with coordinates ``x2``, ``x1``; needs xarray."""
        try:
            import xarray as xr
        except ImportError as exc:  # pragma: no cover - depends on the environment
            raise ImportError("BasinMap.to_xarray needs xarray: pip install xarray") from exc
        return xr.DataArray(
            self.labels,
            coords={"x2": self.x2, "x1": self.x1},
            dims=("x2", "x1"),
            name="basin",
            attrs={"codes": {b.name: int(b) for b in Basin}, "method": self.method},
        )

    def boundaries(self, n: int = 400) -> dict[str, tuple[FloatArray, FloatArray]]:
        """The analytic boundary curves, each as ``(x1, x2)`` arrays (NaN outside its piece).

        ``gamma2+``: ``gamma+ = gamma+(0, -beta)`` in sigma > 0 (bounds Gamma_r);
        ``gamma1-``: ``gamma- = 0`` in x1 >= 0, x2 <= -beta (bounds Gamma_r);
        ``gamma2-``: ``gamma- = gamma-(0, beta)`` in sigma < 0 (bounds Gamma_l);
        ``gamma1+``: ``gamma+ = 0`` in x1 <= 0, x2 >= beta (bounds Gamma_l).
        """
        return boundary_curves(self.axis, (float(self.x2[0]), float(self.x2[-1])), n, self.target)

    def plot(self, ax: Axes | None = None) -> Axes:
        """Draw the map with the boundary curves and the sliding lines (like Fig. 2(b)).

        Parameters
        ----------
        ax : matplotlib.axes.Axes, optional
            Where to draw; a new figure of 7 x 5 inches when omitted.

        Returns
        -------
        matplotlib.axes.Axes
            The axes drawn on; ``show()`` is never called.

        Raises
        ------
        ImportError
            matplotlib is not installed (``pip install 'cruise_smc[plot]'``).
        """
        import matplotlib.pyplot as plt
        from matplotlib.colors import ListedColormap

        from ._figures import legend_outside

        fig = None
        if ax is None:
            fig, ax = plt.subplots(figsize=(8, 5))
        cmap = ListedColormap(["#9ecae1", "#fdae6b", "#d9d9d9"])
        ax.pcolormesh(
            self.x1, self.x2, self.labels, cmap=cmap, vmin=-0.5, vmax=2.5, shading="nearest"
        )
        for name, (cx, cy) in self.boundaries().items():
            ax.plot(cx, cy, lw=1.5, label=name)
        beta, xd = self.axis.beta, self.target
        ax.plot([xd, self.x1[-1]], [-beta, -beta], "k", lw=2.5)
        ax.plot([self.x1[0], xd], [beta, beta], "k", lw=2.5, label="sliding lines")
        ax.plot([xd, xd], [-beta, beta], "k:", lw=2, label="Sigma00")
        ax.set_xlim(self.x1[0], self.x1[-1])
        ax.set_ylim(self.x2[0], self.x2[-1])
        ax.set_xlabel("x1 (rad)")
        ax.set_ylabel("x2 (rad/s)")
        fr = self.fractions()
        ax.set_title(
            f"basins ({self.method}): Gamma_r {fr[Basin.GAMMA_R]:.1%} (blue), "
            f"Gamma_l {fr[Basin.GAMMA_L]:.1%} (orange), T {fr[Basin.T]:.1%} (grey)",
            fontsize=9,
        )
        legend_outside(ax, fontsize=7)
        if fig is not None:  # a figure of its own: make room for the legend
            fig.tight_layout()
        return ax


def boundary_curves(
    axis: Axis, x2_range: tuple[float, float], n: int = 400, target: float = 0.0
) -> dict[str, tuple[FloatArray, FloatArray]]:
    """Boundary curves of the basins (see :meth:`BasinMap.boundaries`) over ``x2_range``.

    Each level set ``gamma+-(x) = level`` is solved for ``x1`` as a function of ``x2`` by the
    core (``smc_core::basin::boundary_points``):
    ``x1 = (level + A ln((b x2 + A)/(b beta + A)))/b² - (x2 - beta)/b`` for gamma+ (A = alpha - d),
    ``x1 = (level - B ln((B - b x2)/(b beta + B)))/b² - (x2 + beta)/b`` for gamma- (B = alpha + d).

    Parameters
    ----------
    axis : Axis
        Plant and controller parameters.
    x2_range : (float, float)
        Lowest and highest velocity of the curves, rad/s (or m/s).
    n : int, default 400
        Number of velocities (points per curve).
    target : float, default 0.0
        Target position (rad or m): the curves are shifted by it.

    Returns
    -------
    dict of str to (ndarray, ndarray)
        ``{"gamma2+", "gamma1-", "gamma2-", "gamma1+"}`` to ``(x1, x2)``, both float64 of
        shape ``(n,)``; ``x1`` is NaN where the piece does not bound a basin.

    Raises
    ------
    TypeError, ValueError
        ``n`` is not a non-negative integer, or ``x2_range`` not a pair of numbers (raised
        by numpy).
    """
    x2 = np.linspace(x2_range[0], x2_range[1], n)
    x1, names = _core.boundary_points(axis.params, x2)
    return {name: (x1[k] + target, x2) for k, name in enumerate(names)}


def basin_map(
    axis: Axis,
    x1: Any,
    x2: Any,
    *,
    method: str = "simulate",
    target: float = 0.0,
    threads: int | None = None,
    memory_budget: MemoryBudget = None,
) -> BasinMap:
    """Basin labels on the grid ``x1`` by ``x2`` (1-D arrays of positions and velocities).

    Parameters
    ----------
    axis : Axis
        Plant and controller parameters.
    x1, x2 : array_like, 1-D, at least 2 points each
        Grid coordinates: absolute positions (rad or m) and velocities (rad/s or m/s).
    method : {"simulate", "analytic"}
        Exact simulation (:func:`classify`) or the gamma formulas (:func:`classify_analytic`).
    target : float, default 0.0
        Target position (rad or m).
    threads : int, optional
        Worker threads (default: all cores).
    memory_budget : int or str, optional
        As in :func:`run_batch`: the grid's labels must fit (the grids are read in place).

    Returns
    -------
    BasinMap
        ``labels`` of shape ``(len(x2), len(x1))``, uint8 :class:`Basin` codes.

    Raises
    ------
    ValueError
        Non-1-D grids or an unknown method, a grid above the memory budget; otherwise as
        :func:`classify`.
    KeyboardInterrupt
        Ctrl-C during the work (no partial map is returned).
    """
    gx = np.array(x1, dtype=np.float64)
    gy = np.array(x2, dtype=np.float64)
    if gx.ndim != 1 or gy.ndim != 1 or gx.size < 2 or gy.size < 2:
        raise InvalidInputError("x1, x2", "must be 1-D grids of at least 2 points")
    fn = {"simulate": classify, "analytic": classify_analytic}.get(method)
    if fn is None:
        raise InvalidInputError("method", f"must be 'simulate' or 'analytic', got {method!r}")
    labels = fn(
        axis,
        gx[None, :],
        gy[:, None],
        target=target,
        threads=threads,
        memory_budget=memory_budget,
    )
    for arr in (gx, gy, labels):
        arr.setflags(write=False)
    return BasinMap(axis, gx, gy, labels, float(target), method)


def area_fractions(
    axis: Axis,
    x1_range: tuple[float, float],
    x2_range: tuple[float, float],
    *,
    target: float = 0.0,
) -> dict[Basin, float]:
    """Exact area fraction of each basin in the box ``x1_range`` by ``x2_range`` (SPEC §4).

    For a fixed velocity ``x2`` each basin is an interval of positions, because ``gamma+`` and
    ``gamma-`` increase with ``x1`` (their ``b² x1`` term). With ``e1 = x1 - target``:

    - Gamma_r: ``e1 >= c2+(x2)`` for ``x2 > beta``; ``e1 >= max(0, c2+(x2))`` for
      ``-beta < x2 <= beta``; ``e1 >= max(0, c1-(x2))`` for ``x2 <= -beta``,
    - Gamma_l: ``e1 <= c2-(x2)`` for ``x2 < -beta``; ``e1 <= min(0, c2-(x2))`` for
      ``-beta <= x2 < beta``; ``e1 <= min(0, c1+(x2))`` for ``x2 >= beta``,

    where ``c2+``, ``c1-``, ``c2-``, ``c1+`` are the boundary curves of :func:`boundary_curves`
    solved for ``x1``. The area is the integral over ``x2`` of the interval lengths clipped to
    the box, in closed form (:func:`basin_probabilities` of a uniform start in the box,
    exact to about ``1e-15``); T is the rest.

    Raises
    ------
    ValueError
        An empty or non-finite box.
    """
    lo, hi = (float(v) for v in x1_range)
    y_lo, y_hi = (float(v) for v in x2_range)
    if not (np.isfinite([lo, hi, y_lo, y_hi]).all() and hi > lo and y_hi > y_lo):
        raise InvalidInputError(
            "x1_range, x2_range",
            f"must be finite and increasing, got {tuple(x1_range)} by {tuple(x2_range)}",
        )
    p = basin_probabilities(axis, (lo, hi), (y_lo, y_hi), target=float(target))
    return {basin: float(p[basin]) for basin in Basin}

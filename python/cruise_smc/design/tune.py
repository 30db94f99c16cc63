"""Choose the cruise speed ``beta`` (and optionally ``alpha``) for the worst case.

Problem: over ``n`` scenarios ``(b_i, d_i, x1_i, x2_i)`` (a box's grid or draws from
distributions, :class:`Scenarios`), minimise the worst case ``max_i T_i`` (or a quantile) of the
arrival time (first time in ``Sigma00``) or the settle time, subject to Theorem 5 with a
relative margin ``m`` in every scenario::

    alpha - b_i beta - |d_i| >= m alpha    for every i   <=>   beta <= beta_cap(alpha).

``T_i(beta)`` is smooth between jumps (a scenario changing basin or gaining a switch), so the
worst case is the maximum of piecewise-smooth functions with jumps. Method:

1. a scan of ``beta`` over ``[beta_min, beta_cap]`` (one :func:`cruise_smc.run_batch` of
   ``n x n_scan`` runs) locates the best grid point and brackets it by its neighbours;
2. inside the bracket, the epigraph problem ``min tau`` subject to ``tau >= T_i(beta)`` (one
   constraint per scenario) and the Theorem 5 constraints, solved by SLSQP with the exact
   gradients ``dT_i/dbeta`` (and ``dT_i/dalpha``) of ``run_batch(..., sensitivity=True)``; for a
   quantile, SLSQP on the quantile with the gradient of the scenario that realises it;
3. a jump between the scan point and SLSQP's point (the objective there is worse than the
   scan's) is bracketed by bisection, which keeps the best point seen: the optimum can be the
   left or right limit at a jump (an infimum that is not attained), approached to
   ``xtol``.

A run that does not arrive (or settle) within ``t_end`` counts as ``+inf``.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np
import numpy.typing as npt
from scipy import optimize

from .. import memory
from .._validate import count, show
from ..batch import run_batch
from ..errors import InvalidInputError, InvalidParameterError

if TYPE_CHECKING:
    from matplotlib.figure import Figure

__all__ = ["OUTCOMES", "Scenarios", "TuneResult", "tune"]

FloatArray = npt.NDArray[np.float64]
#: Outcomes :func:`tune` can minimise, with their row in ``BatchResult.gradients``.
OUTCOMES = {"arrival": 2, "settle": 3}
_FIELDS = ("b", "d", "x1", "x2")
# Each constraint is 1 - margin - (b_i beta + |d_i|)/alpha >= 0: a hair inside the cap,
# so that every run is a valid Theorem 5 axis.
_SHRINK = 1 - 1e-12


@dataclass(frozen=True)
class Scenarios:
    """The uncertainty set: one row per scenario (arrays broadcast to a common length).

    Attributes
    ----------
    b : ndarray (n,)
        Viscous coefficient, 1/s (> 0).
    d : ndarray (n,)
        Constant disturbance, rad/s².
    x1, x2 : ndarray (n,)
        Start, rad and rad/s.
    target : float
        The target, rad.
    """

    b: FloatArray
    d: FloatArray
    x1: FloatArray
    x2: FloatArray
    target: float = 0.0

    def __post_init__(self) -> None:
        arrays = np.broadcast_arrays(
            *(np.atleast_1d(np.asarray(getattr(self, f), dtype=np.float64)) for f in _FIELDS)
        )
        for f, a in zip(_FIELDS, arrays, strict=True):
            # b and d are the plant's parameters, x1 and x2 the starts.
            error = InvalidParameterError if f in ("b", "d") else InvalidInputError
            if a.ndim != 1 or len(a) == 0:
                raise error(f, "needs a non-empty 1-D array")
            if not np.all(np.isfinite(a)):
                raise error(f, "values must be finite")
            object.__setattr__(self, f, np.array(a))
        if np.any(self.b <= 0):
            raise InvalidParameterError("b", "every b must be > 0")
        if not math.isfinite(self.target):
            raise InvalidInputError("target", "must be finite")

    def __len__(self) -> int:
        return len(self.b)

    @classmethod
    def box(cls, levels: int = 2, target: float = 0.0, **ranges: Any) -> Scenarios:
        """The grid of ``levels`` values per uncertain quantity over a box (``levels=2``: its
        corners). ``ranges``: ``b``, ``d``, ``x1``, ``x2``, each a number or ``(low, high)``
        (``d`` and ``x2`` default 0; ``b`` and ``x1`` are required)."""
        if count("levels", levels) < 2:
            raise InvalidInputError("levels", f"must be >= 2, got {levels}")
        unknown = sorted(set(ranges) - set(_FIELDS))
        if unknown:
            raise InvalidInputError(unknown[0], f"not one of {', '.join(_FIELDS)}")
        for req in ("b", "x1"):
            if req not in ranges:
                raise InvalidInputError(req, f"the box needs a value or range of {req}")
        # Before the grid is made: its points (levels ** ranged) and their arrays (the
        # meshgrid's and the four columns', 8 bytes each).
        ranged = sum(np.ndim(ranges.get(f, 0.0)) != 0 for f in _FIELDS)
        points = int(levels) ** ranged
        memory.check("levels", f"a grid of {levels}^{ranged} scenarios", points, 8 * (ranged + 4))
        axes = []
        for f in _FIELDS:
            v = ranges.get(f, 0.0)
            if np.ndim(v) == 0:
                axes.append(np.array([float(v)]))
            else:
                lo, hi = (float(x) for x in v)
                if not hi >= lo:
                    raise InvalidInputError(f, f"needs low <= high, got {show(v)}")
                axes.append(np.linspace(lo, hi, levels))
        grid = np.meshgrid(*axes, indexing="ij")
        b, d, x1, x2 = (np.asarray(g.ravel(), dtype=np.float64) for g in grid)
        return cls(b, d, x1, x2, target=target)

    @classmethod
    def draw(cls, spec: Mapping[str, Any], n: int, seed: int = 0, target: float = 0.0) -> Scenarios:
        """``n`` draws: each of ``b``, ``d``, ``x1``, ``x2`` a number or a distribution with a
        ``ppf`` (:class:`cruise_smc.montecarlo.Uniform`, ``Normal``, a scipy.stats frozen
        distribution), by inversion of independent uniforms from ``numpy.random.default_rng(
        seed)``."""
        # Before the draws are made: four columns and a draw's uniforms, 8 bytes each.
        memory.check("n", f"{count('n', n)} scenarios", n, 8 * 5)
        rng = np.random.default_rng(seed)
        vals: dict[str, Any] = {}
        for f in _FIELDS:
            v = spec.get(f, 0.0)
            u = rng.random(n)
            vals[f] = np.asarray(v.ppf(u), dtype=np.float64) if hasattr(v, "ppf") else float(v)
        return cls(vals["b"], vals["d"], vals["x1"], vals["x2"], target=target)

    def beta_cap(self, alpha: float, margin: float) -> float:
        """The largest ``beta`` with ``alpha - b_i beta - |d_i| >= margin alpha`` for every
        scenario, rad/s (<= 0 when even ``beta -> 0`` breaks the margin)."""
        return float(np.min(((1 - margin) * alpha - np.abs(self.d)) / self.b))


@dataclass(frozen=True)
class TuneResult:
    """The result of :func:`tune`.

    Attributes
    ----------
    beta, alpha : float
        The chosen cruise speed (rad/s) and authority (rad/s²).
    value : float
        The objective there (worst case or quantile of ``outcome``), s.
    outcome : str
        ``"arrival"`` or ``"settle"``.
    quantile : float or None
        The quantile minimised (``None``: the worst case).
    margin : float
        The Theorem 5 margin (fraction of ``alpha``).
    beta_cap : float
        The largest admissible ``beta`` at ``alpha``.
    times : ndarray (n,)
        Each scenario's ``outcome`` time at the optimum, s.
    scan_beta : ndarray (m,)
        The scan's cruise speeds (at ``alpha``).
    scan_times : ndarray (n, m)
        The scan's times per scenario (``inf``: did not arrive/settle within ``t_end``).
    evaluations : int
        Batches run (scan included).
    message : str
        How the optimum was reached.
    """

    beta: float
    alpha: float
    value: float
    outcome: str
    quantile: float | None
    margin: float
    beta_cap: float
    times: FloatArray = field(repr=False)
    scan_beta: FloatArray = field(repr=False)
    scan_times: FloatArray = field(repr=False)
    evaluations: int
    message: str

    @property
    def scan_objective(self) -> FloatArray:
        """The objective along the scan, s."""
        return _objective(self.scan_times, self.quantile)

    def plot(self) -> Figure:
        """``outcome`` time against ``beta`` for every scenario (thin), the objective (thick)
        and the chosen point, with the Theorem 5 cap."""
        import matplotlib.pyplot as plt

        fig, ax = plt.subplots(figsize=(6.4, 4.0), layout="constrained")
        st = np.where(np.isfinite(self.scan_times), self.scan_times, np.nan)
        ax.plot(self.scan_beta, st.T, color="0.6", lw=0.7)
        label = "worst case" if self.quantile is None else f"{self.quantile:g} quantile"
        ax.plot(self.scan_beta, self.scan_objective, color="C0", lw=2, label=label)
        chosen = f"chosen beta = {self.beta:.4g} rad/s"
        ax.plot([self.beta], [self.value], "o", color="C3", label=chosen)
        ax.axvline(self.beta_cap, color="C1", ls="--", label="Theorem 5 cap (margin)")
        ax.set_xlabel("beta (rad/s)")
        ax.set_ylabel(f"{self.outcome} time (s)")
        ax.set_title(f"{self.outcome} time per scenario and its {label} against beta")
        ax.legend(fontsize="small")
        return fig


def _objective(times: FloatArray, quantile: float | None) -> FloatArray:
    if quantile is None:
        return np.asarray(np.max(times, axis=0), dtype=np.float64)
    return np.asarray(np.quantile(times, quantile, axis=0, method="higher"), dtype=np.float64)


def tune(
    scenarios: Scenarios,
    alpha: float,
    *,
    margin: float = 0.1,
    beta_min: float | None = None,
    alpha_max: float | None = None,
    outcome: str = "arrival",
    quantile: float | None = None,
    t_end: float = 30.0,
    settle_tol: float | None = None,
    n_scan: int = 81,
    xtol: float = 1e-6,
) -> TuneResult:
    """Choose ``beta`` (and, with ``alpha_max``, ``alpha`` in ``[alpha, alpha_max]``) minimising
    the worst case (or ``quantile``) of ``outcome`` over ``scenarios`` under Theorem 5 with
    ``margin`` (module docs for the method).

    Parameters
    ----------
    scenarios : Scenarios
        The uncertainty set.
    alpha : float
        Control authority (torque over inertia), rad/s² (the lower bound with ``alpha_max``).
    margin : float
        Required ``alpha - b beta - |d| >= margin alpha`` in every scenario, in [0, 1).
    beta_min : float, optional
        Smallest cruise speed considered, rad/s (default ``beta_cap / 100``).
    alpha_max : float, optional
        Torque limit (as an authority, rad/s²): also tune ``alpha`` in ``[alpha, alpha_max]``.
    outcome : {"arrival", "settle"}
        Time to minimise (``"settle"`` needs ``settle_tol``).
    quantile : float, optional
        Minimise this quantile (in (0, 1]) instead of the worst case.
    t_end : float
        Horizon of every run, s.
    settle_tol : float, optional
        Settling tolerance on ``|x1 - target|``, rad.
    n_scan : int
        Points of the initial scan (>= 3).
    xtol : float
        Tolerance on ``beta`` of the jump bracketing, rad/s.

    Raises
    ------
    ValueError
        A bad argument (named) or a margin no ``beta > 0`` satisfies in every scenario.
    """
    a_hi, lo = _check_tune(
        scenarios, alpha, margin, beta_min, alpha_max, outcome, quantile, settle_tol, n_scan
    )
    sc = scenarios
    batch = _Batch(sc, outcome, t_end, settle_tol)
    # 1. scan at the largest authority (larger alpha only enlarges the admissible betas).
    a0 = a_hi
    grid = np.linspace(lo, sc.beta_cap(a0, margin) * _SHRINK, n_scan)
    scan_t, _ = batch(grid, a0, False)
    obj = _objective(scan_t, quantile)
    i = int(np.argmin(obj))
    best = (float(obj[i]), float(grid[i]), a0)
    msgs = [f"scan of {n_scan} betas: best {best[0]:.6g} s at beta = {best[1]:.6g}"]
    # 2. SLSQP in the bracket, epigraph (worst case) or direct (quantile).
    blo, bhi = float(grid[max(i - 1, 0)]), float(grid[min(i + 1, n_scan - 1)])
    zb, za, sol = _slsqp(batch, best, (blo, bhi), alpha, a_hi, margin, quantile, t_end)
    v = _value(batch, zb, za, quantile)
    msgs.append(f"SLSQP ({sol.message.strip()}, {sol.nit} iterations): {v:.6g} s at {zb:.6g}")
    if v <= best[0]:
        best = (v, zb, za)
    elif abs(zb - best[1]) > xtol:
        best = _bracket_jump(batch, best, (zb, za), quantile, xtol)
        msgs.append(f"jump bracketed to {xtol:g} rad/s: {best[0]:.6g} s at {best[1]:.6g}")
    times, _ = batch([best[1]], best[2], False)
    return TuneResult(
        beta=best[1],
        alpha=best[2],
        value=best[0],
        outcome=outcome,
        quantile=quantile,
        margin=margin,
        beta_cap=sc.beta_cap(best[2], margin),
        times=times[:, 0],
        scan_beta=grid,
        scan_times=scan_t,
        evaluations=batch.calls,
        message="; ".join(msgs),
    )


def _check_tune(
    scenarios: Scenarios,
    alpha: float,
    margin: float,
    beta_min: float | None,
    alpha_max: float | None,
    outcome: str,
    quantile: float | None,
    settle_tol: float | None,
    n_scan: int,
) -> tuple[float, float]:
    """Validate :func:`tune`'s arguments; the largest authority and the smallest beta."""
    if not isinstance(scenarios, Scenarios):
        raise TypeError(f"scenarios must be a Scenarios, got {type(scenarios).__name__}")
    if outcome not in OUTCOMES:
        raise InvalidInputError("outcome", f"{outcome!r} is not one of arrival, settle")
    if outcome == "settle" and settle_tol is None:
        raise InvalidInputError("settle_tol", "outcome='settle' needs a settling tolerance")
    if not (math.isfinite(alpha) and alpha > 0):
        raise InvalidParameterError("alpha", f"must be finite and > 0, got {show(alpha)}")
    if not 0 <= margin < 1:
        raise InvalidInputError("margin", f"must lie in [0, 1), got {show(margin)}")
    if quantile is not None and not 0 < quantile <= 1:
        raise InvalidInputError("quantile", f"must lie in (0, 1], got {show(quantile)}")
    if alpha_max is not None and not (math.isfinite(alpha_max) and alpha_max >= alpha):
        raise InvalidInputError("alpha_max", f"must be finite and >= alpha, got {alpha_max}")
    if n_scan < 3:
        raise InvalidInputError("n_scan", f"must be >= 3, got {n_scan}")
    sc = scenarios
    a_hi = alpha if alpha_max is None else alpha_max
    cap_hi = sc.beta_cap(a_hi, margin)
    if cap_hi <= 0:
        raise InvalidInputError(
            "margin",
            f"no beta > 0 keeps alpha - b beta - |d| >= {margin} alpha in "
            f"every scenario (the largest |d| is {np.max(np.abs(sc.d)):g} rad/s²)",
        )
    lo = beta_min if beta_min is not None else cap_hi / 100
    if not 0 < lo < cap_hi:
        raise InvalidInputError("beta_min", f"must lie in (0, {cap_hi:g}), got {show(lo)}")
    return a_hi, lo


class _Batch:
    """The scenarios' ``outcome`` times (and gradients) at cruise speeds ``beta``, counted."""

    def __init__(self, sc: Scenarios, outcome: str, t_end: float, settle_tol: float | None) -> None:
        self.sc, self.outcome, self.t_end, self.settle_tol = sc, outcome, t_end, settle_tol
        self.calls = 0

    def __call__(self, beta: Any, al: float, sens: bool) -> tuple[FloatArray, FloatArray | None]:
        """Times (n, m) and, with ``sens``, the gradients of the outcome (n, m, params)."""
        sc, outcome = self.sc, self.outcome
        self.calls += 1
        bb = np.atleast_1d(np.asarray(beta, dtype=np.float64))
        res = run_batch(
            sc.x1[:, None],
            sc.x2[:, None],
            b=sc.b[:, None],
            alpha=al,
            beta=bb[None, :],
            d=sc.d[:, None],
            target=sc.target,
            t_end=self.t_end,
            settle_tol=self.settle_tol,
            stop_at_arrival=outcome == "arrival",
            sensitivity=sens,
        )
        times = res.arrival_time if outcome == "arrival" else res.settle_time
        times = np.where(np.isfinite(times), times, np.inf)
        grad = None
        if sens:
            assert res.gradients is not None
            k = OUTCOMES[outcome]
            grad = np.nan_to_num(res.gradients[..., k, :], nan=0.0, posinf=0.0, neginf=0.0)
        return times, grad


def _value(batch: _Batch, beta: float, al: float, quantile: float | None) -> float:
    """The objective at one point ``(beta, alpha)``, s."""
    t, _ = batch([beta], al, False)
    return float(_objective(t, quantile)[0])


def _slsqp(
    batch: _Batch,
    best: tuple[float, float, float],
    bracket: tuple[float, float],
    alpha: float,
    a_hi: float,
    margin: float,
    quantile: float | None,
    t_end: float,
) -> tuple[float, float, Any]:
    """Stage 2: SLSQP from the scan's best point in its bracket; its point (clipped) and result."""
    sc = batch.sc
    a0 = a_hi
    tune_alpha = a_hi > alpha

    def unpack(z: FloatArray) -> tuple[float, float]:
        return float(z[0]), float(z[1]) if tune_alpha else a0

    def theorem5(z: FloatArray) -> FloatArray:
        beta, al = unpack(z)
        return np.asarray(
            (1 - margin) * _SHRINK - (sc.b * beta + np.abs(sc.d)) / al, dtype=np.float64
        )

    def theorem5_jac(z: FloatArray) -> FloatArray:
        beta, al = unpack(z)
        cols = [-sc.b / al] + ([(sc.b * beta + np.abs(sc.d)) / al**2] if tune_alpha else [])
        if quantile is None:
            cols.append(np.zeros(len(sc)))
        return np.column_stack(cols)

    bounds = [bracket] + ([(alpha, a_hi)] if tune_alpha else [])
    z0 = [best[1]] + ([a0] if tune_alpha else [])
    if quantile is None:

        def epi(z: FloatArray) -> FloatArray:
            beta, al = unpack(z)
            t, _ = batch([beta], al, False)
            return np.asarray(z[-1] - t[:, 0], dtype=np.float64)

        def epi_jac(z: FloatArray) -> FloatArray:
            beta, al = unpack(z)
            _, g = batch([beta], al, True)
            assert g is not None
            cols = [-g[:, 0, 4]] + ([-g[:, 0, 3]] if tune_alpha else [])
            return np.column_stack([*cols, np.ones(len(sc))])

        sol = optimize.minimize(
            lambda z: z[-1],
            np.array([*z0, best[0] if math.isfinite(best[0]) else t_end]),
            jac=lambda z: np.eye(len(z))[-1],
            method="SLSQP",
            bounds=[*bounds, (0.0, None)],
            constraints=[
                {"type": "ineq", "fun": epi, "jac": epi_jac},
                {"type": "ineq", "fun": theorem5, "jac": theorem5_jac},
            ],
            options={"maxiter": 100, "ftol": 1e-10},
        )
    else:
        qq = float(quantile)

        def qobj(z: FloatArray) -> tuple[float, FloatArray]:
            beta, al = unpack(z)
            t, g = batch([beta], al, True)
            assert g is not None
            tt = t[:, 0]
            val = float(np.quantile(tt, qq, method="higher"))
            j = int(np.flatnonzero(tt == val)[0])
            grad = [g[j, 0, 4]] + ([g[j, 0, 3]] if tune_alpha else [])
            return val, np.array(grad)

        sol = optimize.minimize(
            qobj,
            np.array(z0),
            jac=True,
            method="SLSQP",
            bounds=bounds,
            constraints=[{"type": "ineq", "fun": theorem5, "jac": theorem5_jac}],
            options={"maxiter": 100, "ftol": 1e-10},
        )
    nb = len(bounds)
    zb, za = unpack(np.clip(sol.x[:nb], [b[0] for b in bounds], [b[1] for b in bounds]))
    za = min(za, a_hi)
    zb = min(zb, sc.beta_cap(za, margin) * _SHRINK)
    return zb, za, sol


def _bracket_jump(
    batch: _Batch,
    best: tuple[float, float, float],
    bad: tuple[float, float],
    quantile: float | None,
    xtol: float,
) -> tuple[float, float, float]:
    """Stage 3: bisect the jump between the best point and ``bad``, keeping the best seen."""
    good = (best[1], best[2])
    while abs(bad[0] - good[0]) > xtol:
        mid = ((good[0] + bad[0]) / 2, (good[1] + bad[1]) / 2)
        vm = _value(batch, *mid, quantile)
        if vm <= best[0]:
            best, good = (vm, mid[0], mid[1]), mid
        else:
            bad = mid
    return best

"""The computations of the phase-plane explorer, without any browser (unit-testable).

:class:`Params` holds what the explorer's controls set (axis or physical units, the view
window, the horizon, the digital toggle); :func:`basins` computes the shaded basin map with
its boundary curves and sliding lines; :func:`run` one exact trajectory from a clicked start
(with the digital run drawn over it when the toggle is on); :func:`events_csv` and
:func:`sweep_toml` are the exports. The Bokeh layout (:mod:`cruise_smc.explore.app`) only
moves these results into its data sources.
"""

from __future__ import annotations

import math
import tempfile
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from .. import digital as dg
from ..axis import Axis
from ..basin import Basin, boundary_curves, classify, classify_analytic
from ..trajectory import DEFAULT_MAX_EVENTS, EventKind, Trajectory, simulate

FloatArray = npt.NDArray[np.float64]

#: The basin colours (Gamma_r, Gamma_l, T), as in :meth:`cruise_smc.BasinMap.plot`.
BASIN_COLORS = {Basin.GAMMA_R: "#9ecae1", Basin.GAMMA_L: "#fdae6b", Basin.T: "#d9d9d9"}
#: The basin names shown in the legend.
BASIN_NAMES = {Basin.GAMMA_R: "Γr", Basin.GAMMA_L: "Γl", Basin.T: "T"}
#: The event kinds of an exact run (the names of ``Trajectory.kind``), in the core's order.
EVENT_KINDS = tuple(k.name.lower() for k in EventKind)
#: The outcome rows of the table: (key of ``Trajectory.summary()``, label, unit).
OUTCOMES = (
    ("time_to_cruise", "time to cruise", "s"),
    ("cruise_duration", "cruise duration", "s"),
    ("arrival_time", "arrival", "s"),
    ("settle_time", "settle time", "s"),
    ("n_switches", "switches", ""),
    ("events", "events", ""),
    ("status", "status", ""),
)
#: Points drawn per trajectory between its events (the events themselves are added).
CURVE_POINTS = 1500


@dataclass(frozen=True)
class Params:
    """Everything the explorer's controls set.

    ``b, alpha, beta, d`` are per unit inertia (1/s, rad/s², rad/s, rad/s²); ``inertia`` is
    only used to show and enter them in physical units (:meth:`physical`,
    :meth:`from_physical`). ``x1_range``, ``x2_range`` and ``n`` are the view window (rad,
    rad/s) and the basin grid (``n`` by ``n`` points); ``t_end`` (s) and ``settle_tol`` (rad,
    0 for none) stop the runs; ``exact_basins`` classifies by simulation instead of the gamma
    formulas; ``digital`` draws :func:`cruise_smc.digital.simulate` over each run with
    ``period`` (s), ``counts_per_rev`` (0: unquantized), ``observer`` and ``coulomb`` (rad/s²).
    """

    b: float = dg.ECP_DAMPING / dg.ECP_INERTIA
    alpha: float = dg.ECP_TORQUE / dg.ECP_INERTIA
    beta: float = dg.ECP_CRUISE_SPEED
    d: float = 0.0
    target: float = 0.0
    inertia: float = dg.ECP_INERTIA
    x1_range: tuple[float, float] = (-3.0, 3.0)
    x2_range: tuple[float, float] = (-3.0, 3.0)
    n: int = 300
    t_end: float = 10.0
    settle_tol: float = 1e-3
    max_events: int = DEFAULT_MAX_EVENTS
    exact_basins: bool = False
    digital: bool = False
    period: float = dg.ECP_PERIOD
    counts_per_rev: int = dg.ECP_COUNTS
    observer: str = "discrete"
    coulomb: float = 0.0

    @classmethod
    def from_physical(
        cls,
        inertia: float,
        damping: float,
        torque: float,
        cruise_speed: float,
        disturbance: float = 0.0,
        **others: Any,
    ) -> Params:
        """The parameters of ``J x'' = -b^ x' + tau + tau_d`` (kg m², N m s/rad, N m, rad/s,
        N m), converted by :meth:`Axis.from_physical`; ``others`` are the remaining fields.

        Raises
        ------
        ValueError
            The values break a rule of :meth:`Axis.from_physical`; the message names the
            physical parameter (``inertia``, ``damping``, ``torque``, ...).
        """
        b, alpha, beta, d = Axis.from_physical(
            inertia, damping, torque, cruise_speed, disturbance
        ).params
        return cls(b=b, alpha=alpha, beta=beta, d=d, inertia=float(inertia), **others)

    def physical(self) -> dict[str, float]:
        """``inertia, damping, torque, cruise_speed, disturbance`` in kg m², N m s/rad, N m,
        rad/s and N m."""
        j = self.inertia
        return {
            "inertia": j,
            "damping": self.b * j,
            "torque": self.alpha * j,
            "cruise_speed": self.beta,
            "disturbance": self.d * j,
        }

    def theorem5(self) -> str | None:
        """``None`` when the axis satisfies Theorem 5 (``b > 0``, ``beta > 0``, ``alpha > b
        beta + |d|``), else the message of :class:`Axis` naming the broken rule."""
        try:
            Axis(self.b, self.alpha, self.beta, self.d)
        except (TypeError, ValueError) as exc:
            return str(exc)
        return None

    def axis(self) -> Axis:
        """The :class:`Axis` (raises ``ValueError`` when :meth:`theorem5` fails)."""
        return Axis(self.b, self.alpha, self.beta, self.d)

    def check_view(self) -> str | None:
        """``None`` when the window, grid and horizon (and, with ``digital``, the period,
        encoder and friction) are usable, else what is wrong."""
        for name, (lo, hi) in (("x1", self.x1_range), ("x2", self.x2_range)):
            if not (math.isfinite(lo) and math.isfinite(hi) and hi > lo):
                return f"the {name} range must be finite with low < high, got ({lo}, {hi})"
        if self.n < 2:
            return f"the grid needs at least 2 points per side, got {self.n}"
        if not (math.isfinite(self.t_end) and self.t_end > 0):
            return f"the horizon t_end must be > 0 s, got {self.t_end}"
        if not (math.isfinite(self.settle_tol) and self.settle_tol >= 0):
            return f"the settling tolerance must be >= 0 rad, got {self.settle_tol}"
        if self.digital:
            if not (math.isfinite(self.period) and self.period > 0):
                return f"the period h must be > 0 s, got {self.period}"
            if self.counts_per_rev < 0:
                return f"the encoder counts/rev must be >= 0 (0: none), got {self.counts_per_rev}"
            if not (math.isfinite(self.coulomb) and self.coulomb >= 0):
                return f"the Coulomb friction must be >= 0 rad/s², got {self.coulomb}"
        return None

    def with_(self, **changes: Any) -> Params:
        """A copy with ``changes``."""
        return replace(self, **changes)


@dataclass(frozen=True)
class BasinView:
    """The shaded phase plane: ``labels[i, j]`` is the :class:`Basin` of ``(x1[j], x2[i])``;
    ``curves`` the gamma boundary curves (``name -> (x1, x2)``, NaN where a piece does not
    bound a basin); ``sliding`` the sliding lines ``x2 = -beta`` (x1 > xd), ``x2 = +beta``
    (x1 < xd) and the segment ``Sigma00`` as ``name -> ((x1a, x1b), (x2a, x2b))``."""

    x1: FloatArray
    x2: FloatArray
    labels: npt.NDArray[np.uint8]
    curves: dict[str, tuple[FloatArray, FloatArray]]
    sliding: dict[str, tuple[tuple[float, float], tuple[float, float]]]

    def fractions(self) -> dict[Basin, float]:
        """The fraction of grid points in each basin."""
        counts = np.bincount(self.labels.reshape(-1), minlength=3)
        return {b: float(counts[b]) / self.labels.size for b in Basin}


def basins(p: Params) -> BasinView:
    """The basin map of ``p`` on its ``n`` by ``n`` grid over the view window
    (:func:`cruise_smc.classify_analytic`, or :func:`cruise_smc.classify` with
    ``exact_basins``), with the boundary curves and the sliding lines.

    Raises
    ------
    ValueError
        ``p`` breaks Theorem 5 or its window is unusable.
    """
    problem = p.check_view()
    if problem:
        raise ValueError(problem)
    axis = p.axis()
    x1 = np.linspace(*p.x1_range, p.n)
    x2 = np.linspace(*p.x2_range, p.n)
    how = classify if p.exact_basins else classify_analytic
    labels = how(axis, x1[None, :], x2[:, None], target=p.target)
    curves = boundary_curves(axis, p.x2_range, 400, p.target)
    (lo, hi), xd, beta = p.x1_range, p.target, p.beta
    sliding = {
        "Σ0+ (x2 = -β)": ((max(xd, lo), hi), (-beta, -beta)),
        "Σ0- (x2 = +β)": ((lo, min(xd, hi)), (beta, beta)),
        "Σ00": ((xd, xd), (-beta, beta)),
    }
    return BasinView(x1, x2, labels, curves, sliding)


@dataclass(frozen=True)
class DigitalRun:
    """The digital loop from the same start over the exact run's horizon: its samples
    ``t`` (s), state ``x`` (rad, rad/s) and held control ``u`` (rad/s²), or the reason it
    could not run (``error``, e.g. an observer gain unstable for this ``b``)."""

    t: FloatArray
    x: FloatArray
    u: FloatArray
    error: str | None = None


@dataclass(frozen=True)
class Run:
    """One clicked start: the exact :class:`~cruise_smc.Trajectory`, its curves sampled for
    drawing (``t`` with every event time, ``x``, ``u``, ``v``), its outcomes and, with the
    digital toggle, the :class:`DigitalRun`."""

    x0: tuple[float, float]
    trajectory: Trajectory
    t: FloatArray
    x: FloatArray
    u: FloatArray
    v: FloatArray
    digital: DigitalRun | None = field(default=None)

    def outcomes(self) -> dict[str, Any]:
        """The outcome table: the keys of :data:`OUTCOMES` (``Trajectory.summary()``)."""
        s = self.trajectory.summary()
        return {key: s[key] for key, _, _ in OUTCOMES}

    def events(self) -> dict[str, Any]:
        """The events: ``t``, ``x1``, ``x2`` (absolute) and ``kind`` as lists."""
        tr = self.trajectory
        return {
            "t": tr.t.tolist(),
            "x1": tr.x[:, 0].tolist(),
            "x2": tr.x[:, 1].tolist(),
            "kind": [str(k) for k in tr.kind],
        }


def run(p: Params, x0: tuple[float, float]) -> Run:
    """The exact run of ``p`` from ``x0`` (``cs.simulate(axis, x0, t_end, target=...,
    settle_tol=... or None, max_events=...)``), sampled for drawing, with the digital run
    over the same horizon when ``p.digital``.

    Raises
    ------
    ValueError
        ``p`` breaks Theorem 5, or ``x0`` is not finite.
    """
    axis = p.axis()
    start = (float(x0[0]), float(x0[1]))
    tr = simulate(
        axis,
        start,
        p.t_end,
        target=p.target,
        settle_tol=p.settle_tol or None,
        max_events=p.max_events,
    )
    t_final = float(tr.t[-1])
    t = np.union1d(np.linspace(0.0, t_final, CURVE_POINTS), tr.t)
    x = tr.sample(t)
    dig = _digital(p, axis, start, t_final) if p.digital else None
    return Run(start, tr, t, x, tr.control(t), tr.lyapunov(t), dig)


def _digital(p: Params, axis: Axis, x0: tuple[float, float], t_final: float) -> DigitalRun:
    empty = np.empty(0)
    horizon = max(t_final, p.period)
    try:
        dr = dg.simulate(
            axis,
            x0,
            horizon,
            period=p.period,
            target=p.target,
            observer=p.observer,
            counts_per_rev=p.counts_per_rev or None,
            coulomb=p.coulomb,
        )
    except (TypeError, ValueError) as exc:
        return DigitalRun(empty, np.empty((0, 2)), empty, str(exc))
    return DigitalRun(dr.t, dr.x, dr.u)


def events_csv(r: Run) -> str:
    """The events of ``r`` as CSV text, the columns of ``cruise-smc simulate --csv`` (``t,
    x1, x2, e1, e2, kind, mode``, full precision)."""
    from ..cli.simulate import write_events_csv  # the same writer as the command line

    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "events.csv"
        write_events_csv(r.trajectory, path)
        return path.read_text(encoding="utf-8")


def _toml_value(v: Any) -> str:
    if isinstance(v, str):
        return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, tuple):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    return repr(float(v))


def sweep_toml(p: Params, n: int = 10_000, seed: int = 1) -> str:
    """A ``cruise-smc sweep`` config for the explorer's axis: starts drawn uniformly over the
    view window, the axis parameters and target fixed at ``p``'s, the horizon and settling
    tolerance of the runs. With ``p.digital`` the sweep is of the digital engine (``engine =
    "digital"`` with the period, encoder counts, Coulomb friction and observer).

    Raises
    ------
    InvalidParameterError
        ``p`` breaks Theorem 5 (a sweep of it would only have invalid rows): the error of
        :class:`Axis` naming the broken rule.
    """
    p.axis()
    lines = [
        "# cruise-smc sweep config written by the phase-plane explorer (cruise-smc explore)",
        f"# physical: {', '.join(f'{k} = {v:.6g}' for k, v in p.physical().items())}",
    ]
    if p.digital:
        lines.append('engine = "digital"')
    lines += [f"n = {n}", f"seed = {seed}", 'method = "random"', "", "[inputs]"]
    lines.append(f"x1 = {{uniform = {_toml_value(p.x1_range)}}}  # rad")
    lines.append(f"x2 = {{uniform = {_toml_value(p.x2_range)}}}  # rad/s")
    for name, unit in (("b", "1/s"), ("alpha", "rad/s²"), ("beta", "rad/s"), ("d", "rad/s²")):
        lines.append(f"{name} = {_toml_value(getattr(p, name))}  # {unit}")
    lines.append(f"target = {_toml_value(p.target)}  # rad")
    run_keys: dict[str, Any] = {"t_end": p.t_end}
    if p.digital:
        lines.append(f"period = {_toml_value(p.period)}  # s")
        lines.append(f"counts_per_rev = {_toml_value(float(p.counts_per_rev))}  # 0: unquantized")
        lines.append(f"coulomb = {_toml_value(p.coulomb)}  # rad/s²")
        lines.append(f"observer = {_toml_value(p.observer)}")
    else:
        if p.settle_tol > 0:
            run_keys["settle_tol"] = p.settle_tol
        run_keys["max_events"] = p.max_events
    lines += ["", "[run]"] + [f"{k} = {_toml_value(v)}" for k, v in run_keys.items()]
    return "\n".join(lines) + "\n"

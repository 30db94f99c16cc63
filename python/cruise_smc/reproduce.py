"""The paper's results, regenerated: a registry of steps, figures and a report (SPEC §5).

Each step is a function of :class:`Settings` that runs the library, writes its figures into
``settings.out`` and returns a :class:`StepResult`: the numbers as a plain dict, and the
blocks of its report section (paragraphs, tables and figures), which are formatted from those
numbers only. :func:`reproduce` runs the steps of :data:`STEPS` in order and writes
``report.md``, ``report.html`` and ``numbers.json``.

The report is written only when every chosen step has run: on Ctrl-C :func:`reproduce` raises
:class:`ReproduceInterrupted` (a ``KeyboardInterrupt``) saying which steps completed and which
files they wrote, and writes no report; a step whose sweep came back partial (a Monte Carlo
sweep returns what ran on Ctrl-C) counts as not run. Each figure is written whole or not at
all, and the figures of the interrupted step are removed.

Adding an example is one step: write ``def step_x(settings) -> StepResult`` and append
``Step("key", "title", step_x, ENGINE_X)`` to :data:`STEPS`, naming the engine that computes
its numbers (the report says which engine each step uses).
"""

from __future__ import annotations

import contextlib
import html
import itertools
import json
import math
import os
import signal
import threading
import warnings
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, cast

import numpy as np
import numpy.typing as npt

from . import _core, robot
from . import digital as dg
from .axis import Axis
from .basin import Basin, area_fractions, basin_map, classify
from .errors import Theorem5Warning
from .montecarlo import Uniform, monte_carlo
from .reference import Reference
from .trajectory import Trajectory, simulate

if TYPE_CHECKING:
    from matplotlib.figure import Figure as MplFigure

FloatArray = npt.NDArray[np.float64]

# ECP Model 220 emulator of the paper's Examples 9-11 (SPEC §5), from the core (smc_core::ecp).
INERTIA = dg.ECP_INERTIA  # kg m²
DAMPING = dg.ECP_DAMPING  # N m s/rad
TORQUE = dg.ECP_TORQUE  # N m
CRUISE_SPEED = dg.ECP_CRUISE_SPEED  # rad/s
torsional_axis = dg.torsional_axis


# -- results and report blocks ------------------------------------------------------------
@dataclass(frozen=True)
class FigureRef:
    """A figure written by a step: its file name (relative to the output folder)."""

    file: str
    caption: str


@dataclass(frozen=True)
class Table:
    """A table of already formatted cells."""

    header: tuple[str, ...]
    rows: tuple[tuple[str, ...], ...]


Block = str | FigureRef | Table


@dataclass(frozen=True)
class StepResult:
    """What one step produced: plain numbers, report blocks, console summary lines."""

    key: str
    title: str
    numbers: dict[str, Any]
    blocks: tuple[Block, ...]
    summary: tuple[str, ...]

    @property
    def figures(self) -> tuple[str, ...]:
        """File names of the figures, in report order."""
        return tuple(b.file for b in self.blocks if isinstance(b, FigureRef))


@dataclass(frozen=True)
class Settings:
    """Where to write and how large to make the computations.

    ``quick`` shrinks grids and sample counts (for tests); the default sizes are those of the
    report. ``seed`` seeds every Monte Carlo estimate.
    """

    out: Path
    quick: bool = False
    seed: int = 2026
    dpi: int = 110

    @property
    def basin_grid(self) -> int:
        """Points per side of the basin map."""
        return 151 if self.quick else 601

    @property
    def mc_samples(self) -> int:
        """Samples of the basin Monte Carlo."""
        return 20_000 if self.quick else 400_000

    @property
    def dense(self) -> int:
        """Samples of the dense curves of a figure."""
        return 1500 if self.quick else 6000

    @property
    def digital_sweep_samples(self) -> int:
        """Runs of each digital sweep (the h-law and the defects)."""
        return 48 if self.quick else 200


#: The engines behind the steps' numbers, as the report names them.
ENGINE_EXACT = (
    "the exact event-driven engine (cruise_smc.simulate: closed-form flows between switching "
    "events)"
)
ENGINE_ROBOT = (
    "the event-driven DOP853 integrator of cruise_smc.robot (switching events located on the "
    "dense output, Filippov sliding on any subset of axes)"
)
ENGINE_DIGITAL = (
    "the sampled-data loop of cruise_smc.digital (zero-order hold; the plant propagated exactly "
    "by closed forms between samples)"
)


@dataclass(frozen=True)
class Step:
    """One entry of the registry: a key, a title, the function that runs it and the engine
    that computes its numbers (one of ``ENGINE_EXACT``, ``ENGINE_ROBOT``, ``ENGINE_DIGITAL``)."""

    key: str
    title: str
    run: Callable[[Settings], StepResult]
    engine: str


def fmt(value: Any) -> str:
    """The report's number format: 6 significant digits, integers and booleans as they are."""
    if isinstance(value, bool | np.bool_):
        return "yes" if value else "no"
    if isinstance(value, int | np.integer):
        return str(int(value))
    v = float(value)
    if math.isnan(v):
        return "-"
    return f"{v:.6g}"


def fmt_ci(est: float, low: float, high: float) -> str:
    """``estimate [low, high]`` with 4 decimals."""
    return f"{est:.4f} [{low:.4f}, {high:.4f}]"


def _pyplot() -> Any:
    try:
        import matplotlib
    except ImportError as exc:
        raise ImportError("the figures need matplotlib: pip install 'cruise_smc[plot]'") from exc
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _save(fig: MplFigure, settings: Settings, name: str) -> str:
    """Write ``fig`` to ``settings.out / name`` whole or not at all (a temporary file renamed
    into place), close it, and return ``name``."""
    path = settings.out / name
    tmp = path.with_name(f".{path.name}.writing")
    try:
        fig.savefig(tmp, dpi=settings.dpi, format=path.suffix.lstrip(".") or "png")
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)
        _pyplot().close(fig)
    if _Running.written is not None:
        _Running.written.append(path)
    return name


class _Running:
    """The :func:`reproduce` call in progress: whether SIGINT arrived (some calls, a Monte
    Carlo sweep, return a partial result on Ctrl-C instead of raising, and such a result must
    not make a step look complete), and the figures the running step wrote (removed if it is
    interrupted; None outside :func:`reproduce`)."""

    seen = False
    written: list[Path] | None = None


@contextlib.contextmanager
def _running() -> Iterator[list[Path]]:
    """Set up :class:`_Running`: record SIGINT and pass it on to the handler in place (on
    the main thread only; elsewhere Python runs no signal handler); yield the list of the
    running step's figures."""
    written: list[Path] = []
    _Running.seen = False
    _Running.written = written
    previous = signal.getsignal(signal.SIGINT)
    watching = threading.current_thread() is threading.main_thread() and callable(previous)
    if watching:
        handler = cast(Callable[[int, Any], Any], previous)

        def watch(signum: int, frame: Any) -> None:
            _Running.seen = True
            handler(signum, frame)

        signal.signal(signal.SIGINT, watch)
    try:
        yield written
    finally:
        if watching:
            signal.signal(signal.SIGINT, previous)
        _Running.seen = False
        _Running.written = None


def _stop_if_interrupted() -> None:
    """Raise ``KeyboardInterrupt`` if SIGINT arrived during this run (a call returned a
    partial result instead of raising): the step cannot complete."""
    if _Running.seen:
        raise KeyboardInterrupt


# -- Example 9: the torsional plant (Fig. 7) ------------------------------------------------
def time_to_speed(axis: Axis, x2: float, v_star: float) -> float:
    """Closed-form time (s) for the velocity to go from ``x2`` to ``v_star`` under the constant
    control that drives it there (SPEC §3): ``ln((x2 - c)/(v* - c))/b`` with the terminal
    velocity ``c = (d - alpha s)/b``, ``s = +1`` when ``x2 > v*``. With ``v* = +-beta`` from
    outside G it is Remark 2 of the paper (whose printed formula for ``x2 < -beta`` has a wrong
    denominator). Computed by the core (``Axis::time_to_speed``)."""
    return _core.time_to_speed(axis.params, x2, v_star)


def step_example9(settings: Settings) -> StepResult:
    """Example 9: x(0) = (0.5, 1.5), t in [0, 5]; Fig. 7 (angle, control torque, V)."""
    plt = _pyplot()
    axis = torsional_axis()
    x0, t_end, tol = (0.5, 1.5), 5.0, 1e-3
    tr = simulate(axis, x0, t_end)
    settled = simulate(axis, x0, settle_tol=tol)
    t = np.linspace(0.0, t_end, settings.dense)
    x = tr.sample(t)
    u = tr.control(t) * INERTIA  # applied torque, N m
    v = tr.lyapunov(t)
    crossing = tr.kind == "switch"
    tc, vc = tr.t[crossing], tr.lyapunov(tr.t[crossing])
    # V never increases: the largest step up on the dense grid is rounding only.
    v_rise = float(np.max(np.diff(v))) if v.size > 1 else 0.0

    fig, axs = plt.subplots(3, 1, figsize=(7, 8), sharex=True)
    axs[0].plot(t, x[:, 0])
    axs[0].axhline(0.0, color="k", lw=0.5)
    axs[0].set_ylabel("x1 (rad)")
    axs[0].set_title("(a) angular position")
    axs[1].plot(t, u, lw=0.8)
    axs[1].set_ylabel("u (N m)")
    axs[1].set_title("(b) control torque")
    axs[2].plot(t, v, label="V(t)")
    axs[2].plot(tc, vc, "o", ms=3, label="at the crossings of the x2-axis")
    axs[2].set_ylabel("V (rad²/s²)")
    axs[2].set_xlabel("t (s)")
    axs[2].set_title("(c) Lyapunov function V = x2²/2 + alpha |x1| (axis units)")
    axs[2].legend(fontsize=8)
    fig.tight_layout()
    fig7 = _save(fig, settings, "fig7_torsional.png")

    s = tr.summary()
    t_g = time_to_speed(axis, x0[1], axis.beta)
    numbers: dict[str, Any] = {
        "b": axis.b,
        "alpha": axis.alpha,
        "beta": axis.beta,
        "x0": list(x0),
        "t_end": t_end,
        "events": s["events"],
        "switches": s["n_switches"],
        "time_to_cruise": s["time_to_cruise"],
        # From (0.5, 1.5) (x1 > 0, sigma > 0) the state crosses G and slides on x2 = -beta.
        "time_to_cruise_closed_form": time_to_speed(axis, x0[1], -axis.beta),
        "time_to_g_remark2": t_g,
        "x2_at_time_to_g": float(tr.sample(t_g)[1]),
        "cruise_duration": s["cruise_duration"],
        "arrival_time": s["arrival_time"],
        "x_final": list(s["x_final"]),
        "settle_tol": tol,
        "settle_time": float(settled.t[-1]),
        "settle_events": len(settled),
        "settle_switches": settled.n_switches,
        "v_at_crossings": [float(a) for a in vc[:6]],
        "v_crossings_decreasing": bool(np.all(np.diff(vc) < 0)),
        "v_max_rise": v_rise,
    }
    n = numbers
    blocks: list[Block] = [
        f"Torsional plant in axis units: b = {fmt(n['b'])} 1/s, alpha = {fmt(n['alpha'])} "
        f"rad/s², beta = {fmt(n['beta'])} rad/s (J = {INERTIA} kg m², b^ = {DAMPING} N m s/rad, "
        f"alpha = {TORQUE} N m). Start x(0) = (0.5, 1.5), t in [0, 5] s, exact events.",
        Table(
            ("quantity", "value"),
            (
                ("events (start and end included)", fmt(n["events"])),
                ("switches in [0, 5] s", fmt(n["switches"])),
                ("time to reach the cruise speed (s)", fmt(n["time_to_cruise"])),
                (
                    "same, closed form ln((x2 - c)/(v* - c))/b (s)",
                    fmt(n["time_to_cruise_closed_form"]),
                ),
                ("time to enter G = {|x2| <= beta}, Remark 2 (s)", fmt(n["time_to_g_remark2"])),
                ("x2 at that time, exact engine (rad/s)", fmt(n["x2_at_time_to_g"])),
                ("cruise duration (s)", fmt(n["cruise_duration"])),
                ("arrival in Sigma00 (s)", fmt(n["arrival_time"])),
                (f"certified settle time, tol {fmt(tol)} rad (s)", fmt(n["settle_time"])),
                ("switches until settled", fmt(n["settle_switches"])),
                ("V at the first crossings", ", ".join(fmt(a) for a in n["v_at_crossings"])),
                ("V decreasing from crossing to crossing", fmt(n["v_crossings_decreasing"])),
                (
                    "largest change of V between plotted points (<= 0: never rises)",
                    fmt(n["v_max_rise"]),
                ),
            ),
        ),
        "The closed forms are those of SPEC §3 (c = -+alpha/b is the terminal speed of the "
        "segment). The paper's Remark 2 prints a wrong denominator for starts below -beta; the "
        "corrected form is ln((alpha - b x2)/(alpha + b beta))/b, the same formula with "
        "v* = -beta.",
        FigureRef(
            fig7,
            "Fig. 7: (a) angle, (b) control torque, (c) V(t) with its values at the "
            "crossings of the x2-axis.",
        ),
    ]
    summary = (
        f"cruise from t = {fmt(n['time_to_cruise'])} s for {fmt(n['cruise_duration'])} s, "
        f"arrival {fmt(n['arrival_time'])} s, {n['switches']} switches in [0, 5] s, "
        f"settled (tol {fmt(tol)}) at {fmt(n['settle_time'])} s",
    )
    return StepResult(
        "example9", "Example 9: torsional plant (Fig. 7)", numbers, tuple(blocks), summary
    )


# -- Fig. 8: phase plane from ten starts --------------------------------------------------
FIG8_STARTS = tuple((x1, x2) for x2 in (-1.5, 1.5) for x1 in (-2.0, -1.0, 0.0, 1.0, 2.0))


def step_phase_plane(settings: Settings) -> StepResult:
    """Fig. 8: trajectories from x(0) in {-2..2} x {-1.5, 1.5} over [0, 5] s."""
    plt = _pyplot()
    axis = torsional_axis()
    t_end = 5.0
    rows: list[dict[str, Any]] = []
    fig, ax = plt.subplots(figsize=(7, 5))
    t = np.linspace(0.0, t_end, settings.dense)
    labels = classify(axis, [s[0] for s in FIG8_STARTS], [s[1] for s in FIG8_STARTS])
    for x0, label in zip(FIG8_STARTS, labels, strict=True):
        tr = simulate(axis, x0, t_end)
        x = tr.sample(t)
        ax.plot(x[:, 0], x[:, 1], lw=1)
        ax.plot(*x0, "ko", ms=3)
        rows.append(
            {
                "x0": list(x0),
                "basin": Basin(int(label)).name,
                "time_to_cruise": tr.time_to_cruise,
                "cruise_duration": tr.cruise_duration,
                "arrival_time": tr.arrival_time,
                "switches": tr.n_switches,
            }
        )
    beta = axis.beta
    line = {"color": "0.6", "lw": 4, "zorder": 0}
    ax.plot([0, 3], [-beta, -beta], **line, label="sliding lines x2 = -+beta")
    ax.plot([-3, 0], [beta, beta], **line)
    ax.plot([0, 0], [-beta, beta], "k:", lw=1, zorder=0, label="Sigma00")
    ax.set_xlabel("x1 (rad)")
    ax.set_ylabel("x2 (rad/s)")
    ax.set_title("Fig. 8: phase plane, ten initial conditions, t in [0, 5] s")
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig8 = _save(fig, settings, "fig8_phase_plane.png")
    table = Table(
        ("x(0)", "basin", "time to cruise (s)", "cruise (s)", "arrival (s)", "switches"),
        tuple(
            (
                f"({fmt(r['x0'][0])}, {fmt(r['x0'][1])})",
                r["basin"],
                fmt(r["time_to_cruise"]),
                fmt(r["cruise_duration"]),
                fmt(r["arrival_time"]),
                fmt(r["switches"]),
            )
            for r in rows
        ),
    )
    slid = sum(1 for r in rows if math.isfinite(r["time_to_cruise"]))
    numbers = {"t_end": t_end, "runs": rows, "runs_with_cruise": slid}
    blocks: tuple[Block, ...] = (
        f"{slid} of the {len(rows)} starts reach a sliding line and cruise at |x2| = beta "
        "(the horizontal segments); every trajectory ends in the oscillation around the "
        "origin. '-' marks outcomes that do not happen (starts in T never cruise).",
        table,
        FigureRef(fig8, "Fig. 8: phase-plane trajectories with the sliding lines."),
    )
    summary = (f"{slid}/{len(rows)} starts cruise; all arrive at the x2-axis",)
    return StepResult("phase_plane", "Fig. 8: phase plane (Example 9)", numbers, blocks, summary)


# -- Fig. 2(b): basins -------------------------------------------------------------------
BASIN_BOX = ((-3.0, 3.0), (-3.0, 3.0))


def step_basins(settings: Settings) -> StepResult:
    """Fig. 2(b) basin map, exact area fractions and Monte Carlo fractions with CIs."""
    plt = _pyplot()
    axis = torsional_axis()
    (x_lo, x_hi), (y_lo, y_hi) = BASIN_BOX
    n = settings.basin_grid
    gx, gy = np.linspace(x_lo, x_hi, n), np.linspace(y_lo, y_hi, n)
    sim = basin_map(axis, gx, gy)
    ana = basin_map(axis, gx, gy, method="analytic")
    mismatches = int(np.count_nonzero(sim.labels != ana.labels))
    fig, ax = plt.subplots(figsize=(7, 5))
    sim.plot(ax)
    fig.tight_layout()
    fig2 = _save(fig, settings, "fig2b_basins.png")

    exact = area_fractions(axis, BASIN_BOX[0], BASIN_BOX[1])
    spec = {
        "x1": Uniform(x_lo, x_hi),
        "x2": Uniform(y_lo, y_hi),
        "b": axis.b,
        "alpha": axis.alpha,
        "beta": axis.beta,
    }
    mc = monte_carlo(
        spec, settings.mc_samples, seed=settings.seed, stop_at_arrival=True, progress=False
    )
    if mc.outcomes.interrupted:  # Ctrl-C: a partial sweep is not this step's result
        raise KeyboardInterrupt
    fr = mc.basin_fractions()
    grid = sim.fractions()
    numbers: dict[str, Any] = {
        "box": [list(BASIN_BOX[0]), list(BASIN_BOX[1])],
        "grid": n,
        "grid_mismatches": mismatches,
        "mc_samples": settings.mc_samples,
        "seed": settings.seed,
        "confidence": 0.95,
    }
    rows = []
    for basin in Basin:
        p = fr[basin]
        key = basin.name.lower()
        numbers[f"exact_{key}"] = exact[basin]
        numbers[f"grid_{key}"] = grid[basin]
        numbers[f"mc_{key}"] = p.estimate
        numbers[f"mc_{key}_low"] = p.low
        numbers[f"mc_{key}_high"] = p.high
        numbers[f"mc_{key}_covers_exact"] = bool(p.low <= exact[basin] <= p.high)
        rows.append(
            (
                basin.name,
                fmt(exact[basin]),
                fmt(grid[basin]),
                fmt_ci(p.estimate, p.low, p.high),
                fmt(numbers[f"mc_{key}_covers_exact"]),
            )
        )
    covered = sum(bool(numbers[f"mc_{b.name.lower()}_covers_exact"]) for b in Basin)
    blocks: tuple[Block, ...] = (
        f"Box x1 in [{fmt(x_lo)}, {fmt(x_hi)}] rad, x2 in [{fmt(y_lo)}, {fmt(y_hi)}] rad/s, "
        f"torsional parameters. The map classifies a {n} x {n} grid by exact simulation; the "
        f"analytic gamma formulas (paper eqs. 20-23) give the same label at "
        f"{n * n - mismatches} of the {n * n} points ({mismatches} differ). The exact area "
        "fraction integrates the interval each basin occupies at every velocity (the boundary "
        "curves solved for x1); the Monte Carlo estimate draws "
        f"{settings.mc_samples} uniform starts (seed {settings.seed}) with 95% Wilson "
        f"intervals, which cover the exact value for {covered} of the 3 basins.",
        Table(
            (
                "basin",
                "exact area fraction",
                "grid fraction",
                "Monte Carlo [95% CI]",
                "CI covers exact",
            ),
            tuple(rows),
        ),
        FigureRef(
            fig2,
            "Fig. 2(b): basins Gamma_r (blue), Gamma_l (orange), T (grey) with the "
            "boundary curves gamma1+-, gamma2+- and the sliding lines.",
        ),
    )
    summary = (
        "basins in [-3,3]²: Gamma_r "
        + fmt_ci(fr[Basin.GAMMA_R].estimate, fr[Basin.GAMMA_R].low, fr[Basin.GAMMA_R].high)
        + f" (exact {exact[Basin.GAMMA_R]:.4f}), T "
        + fmt_ci(fr[Basin.T].estimate, fr[Basin.T].low, fr[Basin.T].high)
        + f" (exact {exact[Basin.T]:.4f})",
    )
    return StepResult("basins", "Fig. 2(b): basins of attraction", numbers, blocks, summary)


# -- Example 11 (continuous): tracking cos(t) ---------------------------------------------
def switch_growth_rate(switch_times: FloatArray) -> float:
    """Least-squares slope of ``ln k`` against the time of the k-th switch over the second half
    of the switches: the oscillation has ~exp(b t / 3) switches up to time t (SPEC §4)."""
    k = np.arange(1, switch_times.size + 1, dtype=np.float64)
    half = switch_times.size // 2
    if switch_times.size - half < 2:
        return math.nan
    slope = np.polyfit(switch_times[half:], np.log(k[half:]), 1)[0]
    return float(slope)


def step_tracking(settings: Settings) -> StepResult:
    """Example 11 with the exact continuous engine: xd = cos t from x(0) = (0, 0)."""
    plt = _pyplot()
    axis = torsional_axis()
    t_end, tol = 20.0, 1e-9
    ref = Reference.cosine()
    tr: Trajectory = simulate(axis, (0.0, 0.0), t_end, target=ref, settle_tol=tol)
    t_stop = float(tr.t[-1])
    switches = tr.t[tr.kind == "switch"]
    rate = switch_growth_rate(switches)
    # Events the oscillation would need to reach t_end, from the exp(b t/3) law.
    extrapolated = (
        tr.n_switches * math.exp(axis.b * (t_end - t_stop) / 3.0)
        if tr.status == "settled"
        else float(tr.n_switches)
    )
    t = np.linspace(0.0, t_stop, settings.dense)
    x = tr.sample(t)
    xd = np.cos(t)
    u = tr.control(t) * INERTIA
    tt = np.linspace(0.0, t_end, settings.dense)
    fig, axs = plt.subplots(3, 1, figsize=(7, 8), sharex=True)
    axs[0].plot(tt, np.cos(tt), "k--", lw=1, label="reference xd = cos t")
    axs[0].plot(t, x[:, 0], label="x1")
    axs[0].set_ylabel("angle (rad)")
    axs[0].set_title("(a) angle and reference")
    axs[0].legend(fontsize=8)
    axs[1].plot(t, u, lw=0.5)
    axs[1].set_ylabel("u (N m)")
    axs[1].set_title("(b) control torque")
    axs[2].plot(t, xd - x[:, 0])
    axs[2].set_ylabel("xd - x1 (rad)")
    axs[2].set_xlabel("t (s)")
    axs[2].set_title("(c) tracking error")
    for a in axs:
        a.axvline(t_stop, color="r", lw=0.8, ls=":")
    axs[2].text(
        t_stop,
        0.5,
        f"  settled: |e1| <= {tol:g} from here on",
        color="r",
        fontsize=8,
        transform=axs[2].get_xaxis_transform(),
    )
    fig.tight_layout()
    fig11 = _save(fig, settings, "fig11_tracking.png")
    s = tr.summary()
    numbers: dict[str, Any] = {
        "t_end": t_end,
        "settle_tol": tol,
        "status": tr.status,
        "t_stop": t_stop,
        "events": s["events"],
        "switches": s["n_switches"],
        "time_to_cruise": s["time_to_cruise"],
        "cruise_duration": s["cruise_duration"],
        "arrival_time": s["arrival_time"],
        "switch_growth_rate": rate,
        "b_over_3": axis.b / 3.0,
        "events_to_t_end_estimate": extrapolated,
    }
    n = numbers
    blocks: tuple[Block, ...] = (
        "Tracking xd(t) = cos(t) (Corollary 7) from rest at x = (0, 0) with the exact engine "
        "on the error system. The oscillation around the reference has ~exp(b t/3) switches up "
        f"to time t (SPEC §4): reaching t = {fmt(t_end)} s would need about "
        f"{n['events_to_t_end_estimate']:.3g} switches, so the run stops at the certified "
        f"settling instant for |xd - x1| <= {fmt(tol)} rad (settle_tol; status "
        f"'{n['status']}' at t = {fmt(t_stop)} s after {n['events']} events). From then on the "
        "error stays below the tolerance for ever (V_d decreases), so the plot shows the "
        "reference alone after the dotted line.",
        Table(
            ("quantity", "value"),
            (
                ("time to reach the cruise speed (s)", fmt(n["time_to_cruise"])),
                ("cruise duration (s)", fmt(n["cruise_duration"])),
                ("arrival at the reference (Sigma00 of the error) (s)", fmt(n["arrival_time"])),
                (f"certified settle time, tol {fmt(tol)} rad (s)", fmt(t_stop)),
                ("switches until settled", fmt(n["switches"])),
                ("fitted growth rate of the switch count (1/s)", fmt(rate)),
                ("b/3 (1/s)", fmt(n["b_over_3"])),
            ),
        ),
        FigureRef(
            fig11,
            "Fig. 11 (continuous engine): (a) angle and reference, (b) control "
            "torque, (c) error xd - x1.",
        ),
    )
    summary = (
        f"tracking cos t: arrival {fmt(n['arrival_time'])} s, settled (tol {fmt(tol)}) at "
        f"{fmt(t_stop)} s after {n['switches']} switches; switch growth {fmt(rate)}/s vs "
        f"b/3 = {fmt(n['b_over_3'])}/s",
    )
    return StepResult(
        "tracking", "Example 11: tracking cos(t), exact continuous engine", numbers, blocks, summary
    )


# -- Example 8: the Cartesian robot (Figs. 4 and 5) -------------------------------------------
#: The paper's printed cruise speeds of Example 8 (SPEC §5); the run uses their magnitudes.
EXAMPLE8_PRINTED_BETA = (0.5, -0.3, -0.1)
#: Mismatched nominal models for Example 8: (m1^/m1, m2^/m2, m3^/m3, g^). The first is inside
#: the Theorem 5 window of the mapped axis 3, the second (m3 off by 10%) outside it.
EXAMPLE8_MISMATCHES = ((1.1, 0.9, 1.05, 9.7), (1.1, 0.9, 1.1, 9.7))
AXIS_NAMES = ("x", "y", "z")


def robot_axis_outcomes(tr: robot.RobotTrajectory, i: int) -> dict[str, Any]:
    """Outcomes of axis ``i`` of a regulation run from its events (times in s): the first
    ``slide_start`` (time to cruise), the first ``slide_end`` (arrival in Sigma00: e1 = 0 at
    speed beta), the measured slide length, the exact one ``|e1|/beta`` at the slide start, the
    ``switch`` count and the error ``q - xd`` at the last sample."""
    t, kind = tr.axis_events(i)
    target = float(cast(float, tr.targets[i]))
    beta = tr.axes[i].beta
    starts, ends = np.flatnonzero(kind == "slide_start"), np.flatnonzero(kind == "slide_end")
    t_cruise = float(t[starts[0]]) if starts.size else math.nan
    t_arrival = float(t[ends[0]]) if ends.size else math.nan
    exact = math.nan
    if starts.size:
        rows = np.flatnonzero((tr.event_axis == i) & (tr.event_kind == "slide_start"))
        exact = abs(float(tr.event_q[rows[0], i]) - target) / beta
    return {
        "time_to_cruise": t_cruise,
        "cruise_duration": t_arrival - t_cruise,
        "cruise_duration_exact": exact,
        "arrival_time": t_arrival,
        "switches": int(np.count_nonzero(kind == "switch")),
        "final_error": float(tr.q[-1, i]) - target,
    }


def cartesian_peak_torques(tr: robot.RobotTrajectory, model: robot.CartesianRobot) -> FloatArray:
    """Exact ``max |tau_i|`` of a regulation run of the Cartesian robot ``model`` controlled
    with the exact model (nominal = plant): ``tau_i = mu_i (u_i - b_i q_i') + g_i`` with
    ``g = (0, 0, m3 g)``. Between two events ``u_i = -alpha_i s_i`` is constant and ``q_i'``
    monotone (a linear first-order segment), so the extremes are at the events (the value just
    after an event with the new ``s_i`` and the one just before the next with the same
    ``s_i``); while sliding or at rest ``q_i'' = 0`` and ``tau_i = g_i``."""
    mu = model.effective_masses
    grav = np.array([0.0, 0.0, model.m3 * model.g])
    b = np.array([a.b for a in tr.axes])
    alpha = np.array([a.alpha for a in tr.axes])
    peak: FloatArray = np.abs(grav)
    for k in range(len(tr.event_t) - 1):
        for i in range(3):
            mode = tr.event_mode[k, i]
            if mode not in ("sigma+", "sigma-"):
                continue
            s = 1.0 if mode == "sigma+" else -1.0
            for v in (tr.event_dq[k, i], tr.event_dq[k + 1, i]):
                peak[i] = max(peak[i], abs(mu[i] * (-alpha[i] * s - b[i] * v) + grav[i]))
    return peak


def printed_sign_closed_form(
    b: float, alpha: float, beta_printed: float, target: float, t_end: float
) -> dict[str, float]:
    """One axis of Example 8 from rest at 0 with the printed (negative) beta, in closed form.

    ``sigma = beta sgn(e1) + e2`` with ``beta < 0`` and ``e2 = 0`` gives ``u = alpha sgn(e1)``:
    the axis accelerates *along* ``e1``, away from its target, reaches ``|e2| = |beta|`` at
    ``t* = -ln(1 - b |beta|/alpha)/b`` (the same time as the correct sign needs toward the
    target) and then slides on ``sigma = 0``, i.e. at ``e2 = |beta| sgn(e1)``, for ever: the
    line is attractive (``alpha > b |beta|``) and ``sgn(e1)`` never changes. So
    ``|e1(t)| = |xd| + (alpha/b) t* - |beta|/b + |beta| (t - t*)`` for ``t >= t*``."""
    speed = abs(beta_printed)
    t_star = _core.time_to_speed((b, alpha, speed, 0.0), 0.0, speed)  # Axis::time_to_speed
    grow = alpha / b * t_star - speed / b + speed * (t_end - t_star)
    direction = math.copysign(1.0, -target)  # sgn(e1(0)) = sgn(0 - xd)
    return {
        "time_to_cruise_away": t_star,
        "error_at_t_end": direction * (abs(target) + grow),
        "position_at_t_end": direction * grow,
    }


def printed_sign_euler(
    b: float, alpha: float, beta_printed: float, target: float, t_end: float, dt: float
) -> float:
    """The same axis by explicit Euler with step ``dt`` (an independent check of the closed
    form; the relay chatters around the sliding line with amplitude O(dt)): ``e1(t_end)``."""
    x1, x2 = 0.0, 0.0
    for _ in range(round(t_end / dt)):
        e1 = x1 - target
        sigma = beta_printed * (e1 > 0) - beta_printed * (e1 < 0) + x2
        s = (sigma > 0) - (sigma < 0)
        x1, x2 = x1 + dt * x2, x2 + dt * (-b * x2 - alpha * s)
    return x1 - target


def step_example8(settings: Settings) -> StepResult:
    """Example 8: the Cartesian robot from rest to (1.2, -0.5, -0.1), t in [0, 10]; Figs. 4, 5;
    the printed negative betas; mismatched nominal models."""
    plt = _pyplot()
    t_end = 10.0
    truth = robot.CartesianRobot()
    samples = settings.dense
    tr = robot.example8(t_end, samples=samples)
    peaks = cartesian_peak_torques(tr, truth)
    per_axis: list[dict[str, Any]] = []
    for i in range(3):
        row = {
            "name": AXIS_NAMES[i],
            "b": robot.EXAMPLE8_B[i],
            "alpha": robot.EXAMPLE8_ALPHA[i],
            "beta": robot.EXAMPLE8_BETA[i],
            "beta_printed": EXAMPLE8_PRINTED_BETA[i],
            "target": robot.EXAMPLE8_TARGETS[i],
            **robot_axis_outcomes(tr, i),
            "peak_torque": float(peaks[i]),
            "peak_torque_sampled": float(np.max(np.abs(tr.tau[:, i]))),
        }
        per_axis.append(row)

    fig, axs = plt.subplots(1, 2, figsize=(11, 4))
    robot.plot_positions(tr, axs[0])
    axs[0].set_ylabel("position (m)")
    axs[0].set_title("(a) positions x1, y1, z1 and targets (dashed)")
    robot.plot_torques(tr, axs[1])
    axs[1].set_ylabel("tau (N)")
    axs[1].set_title("(b) applied forces tau1, tau2, tau3")
    fig.tight_layout()
    fig4 = _save(fig, settings, "fig4_robot.png")
    fig = robot.plot_phase_planes(tr)
    for i, a in enumerate(fig.axes):
        a.set_title(f"({'abc'[i]}) {AXIS_NAMES[i]}: cruise at |e2| = {fmt(robot.EXAMPLE8_BETA[i])}")
        a.set_ylabel("e2 (m/s)")
    fig.tight_layout()
    fig5 = _save(fig, settings, "fig5_robot_phase.png")

    # The printed signs: the API refuses them; what they would do, in closed form and by Euler.
    try:
        Axis(robot.EXAMPLE8_B[1], robot.EXAMPLE8_ALPHA[1], EXAMPLE8_PRINTED_BETA[1])
        rejection = "accepted"
    except ValueError as exc:
        rejection = str(exc)
    dt = 1e-3 if settings.quick else 1e-4
    printed: list[dict[str, Any]] = []
    for i in range(3):
        if EXAMPLE8_PRINTED_BETA[i] > 0:
            continue
        args = (
            robot.EXAMPLE8_B[i],
            robot.EXAMPLE8_ALPHA[i],
            EXAMPLE8_PRINTED_BETA[i],
            robot.EXAMPLE8_TARGETS[i],
            t_end,
        )
        printed.append(
            {
                "name": AXIS_NAMES[i],
                "beta_printed": EXAMPLE8_PRINTED_BETA[i],
                **printed_sign_closed_form(*args),
                "euler_dt": dt,
                "euler_error_at_t_end": printed_sign_euler(*args, dt),
            }
        )

    mismatches: list[dict[str, Any]] = []
    for scale in EXAMPLE8_MISMATCHES:
        nominal = robot.CartesianRobot(
            truth.m1 * scale[0], truth.m2 * scale[1], truth.m3 * scale[2], scale[3]
        )
        # The library checks Theorem 5 on the exact equivalent axes and warns (a nominal model
        # outside it is the second case): record the warnings for the report.
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always", Theorem5Warning)
            run = robot.example8(t_end, nominal=nominal, samples=2)
        # The core's exact mapping (b/rho, alpha/rho, beta, d) and Theorem 5 margin per axis.
        mapped = robot.equivalent_axes(truth, nominal)
        mismatches.append(
            {
                "mass_scale": list(scale[:3]),
                "g_hat": scale[3],
                "status": run.status,
                "mapped": [[e.b, e.alpha, e.beta, e.d] for e in mapped],
                # Theorem 5 for the mapped axis: alpha' > b' beta + |d|.
                "margin": [e.margin for e in mapped],
                "final_error": [float(run.q[-1, i]) - robot.EXAMPLE8_TARGETS[i] for i in range(3)],
                "theorem5_warnings": [
                    str(w.message) for w in caught if issubclass(w.category, Theorem5Warning)
                ],
            }
        )
    # Far outside: the nominal masses (8, 7, 6) kg (the warned case of the robot docs).
    far_nominal = robot.CartesianRobot(8.0, 7.0, 6.0)
    far = robot.equivalent_axes(truth, far_nominal)
    with warnings.catch_warnings(record=True) as far_caught:
        warnings.simplefilter("always", Theorem5Warning)
        far_run = robot.example8(t_end, nominal=far_nominal, samples=2)
    far_z, far_status = float(far_run.q[-1, 2]), far_run.status
    # Window of m3^/m3 (g^ = 9.7) where the mapped axis 3 keeps Theorem 5:
    # (alpha3 - b3 beta3) k > |k g^ - g|.
    gap = robot.EXAMPLE8_ALPHA[2] - robot.EXAMPLE8_B[2] * robot.EXAMPLE8_BETA[2]
    g_hat = EXAMPLE8_MISMATCHES[0][3]
    window = [truth.g / (g_hat + gap), truth.g / (g_hat - gap)]

    numbers: dict[str, Any] = {
        "t_end": t_end,
        "samples": samples,
        "status": tr.status,
        "events": len(tr.event_t),
        "masses": [truth.m1, truth.m2, truth.m3],
        "g": truth.g,
        "axes": per_axis,
        "rejection": rejection,
        "printed_sign": printed,
        "mismatch": mismatches,
        "m3_window_g_hat": g_hat,
        "m3_window": window,
        "far_mismatch": {
            "masses": [far_nominal.m1, far_nominal.m2, far_nominal.m3],
            "status": far_status,
            "z_final": far_z,
            "violations": robot.theorem5_violations(truth, far_nominal),
            "theorem5_warnings": [
                str(w.message) for w in far_caught if issubclass(w.category, Theorem5Warning)
            ],
        },
    }
    axis_rows = tuple(
        (
            f"{r['name']} (target {fmt(r['target'])} m)",
            f"{fmt(r['b'])}, {fmt(r['alpha'])}, {fmt(r['beta'])}",
            fmt(r["time_to_cruise"]),
            f"{fmt(r['cruise_duration'])} ({fmt(r['cruise_duration_exact'])})",
            fmt(r["arrival_time"]),
            fmt(r["switches"]),
            fmt(r["final_error"]),
            fmt(r["peak_torque"]),
        )
        for r in per_axis
    )
    printed_text = "; ".join(
        f"{p['name']} (beta = {fmt(p['beta_printed'])}): leaves at full speed "
        f"{fmt(abs(p['beta_printed']))} m/s from t = {fmt(p['time_to_cruise_away'])} s on and "
        f"ends at q(10) = {fmt(p['position_at_t_end'])} m, error {fmt(p['error_at_t_end'])} m "
        f"(Euler with dt = {fmt(p['euler_dt'])} s: {fmt(p['euler_error_at_t_end'])} m)"
        for p in printed
    )
    mismatch_rows = tuple(
        (
            ", ".join(f"{fmt(k)}" for k in m["mass_scale"]) + f"; {fmt(m['g_hat'])}",
            "; ".join("(" + ", ".join(fmt(v) for v in ax) + ")" for ax in m["mapped"]),
            ", ".join(fmt(v) for v in m["margin"]),
            ", ".join(fmt(v) for v in m["final_error"]),
        )
        for m in mismatches
    )
    blocks: tuple[Block, ...] = (
        f"Cartesian robot of eq. (31), masses {fmt(truth.m1)}, {fmt(truth.m2)}, "
        f"{fmt(truth.m3)} kg, g = {fmt(truth.g)} m/s², from rest at 0 to (1.2, -0.5, -0.1) m, "
        f"t in [0, {fmt(t_end)}] s, decoupling control from the exact model (each coordinate "
        "is an axis q'' = -b q' + u), DOP853 with events on every axis "
        f"(status '{tr.status}', {len(tr.event_t)} events). Times in s. The cruise duration is "
        "measured between the slide's start and end events, in parentheses the exact |e1|/beta "
        "at the slide start; arrival is the slide's end at e1 = 0 (Sigma00). The peak force is "
        "the exact max |tau_i| over the run (tau_i = mu_i (u_i - b_i q_i') + g_i at the events, "
        "where it is extremal), applied as tau1 = (m1+m2+m3) tau1^, tau2 = (m2+m3) tau2^, "
        "tau3 = m3 (v3 + g).",
        Table(
            (
                "axis",
                "b, alpha, |beta|",
                "time to cruise (s)",
                "cruise (s)",
                "arrival (s)",
                "switches in [0, 10] s",
                "error q(10) - xd (m)",
                "peak |tau| (N)",
            ),
            axis_rows,
        ),
        "Discrepancy: the paper prints beta = (0.5, -0.3, -0.1). Theorem 5 needs "
        "alpha > b beta > 0, and with sigma = beta sgn(e1) + e2 as written a negative beta turns "
        "the attractive sliding line toward the target into one away from it. The library "
        f"refuses it: Axis({fmt(robot.EXAMPLE8_B[1])}, {fmt(robot.EXAMPLE8_ALPHA[1])}, "
        f"{fmt(EXAMPLE8_PRINTED_BETA[1])}) raises ValueError: {rejection}. With the printed "
        f"sign (closed form, from rest): {printed_text}. The paper's Figs. 4 and 5 show "
        "convergence with constant-speed segments at the printed magnitudes, so the figures "
        "use |beta| (the direction of travel comes from sgn(q - xd)).",
        FigureRef(
            fig4,
            "Fig. 4: (a) positions x1, y1, z1 converging to 1.2, -0.5, -0.1 m, (b) applied "
            "forces tau1, tau2, tau3.",
        ),
        FigureRef(
            fig5,
            "Fig. 5: phase planes (e1, e2) = (q - xd, q') of the three axes; the horizontal "
            "segments are the cruises at e2 = -+|beta| (dotted).",
        ),
        "Mismatched nominal model: the controller uses masses m_i^ = k_i m_i and gravity g^ "
        "while the robot keeps the paper's values. With rho_i = mu_i/mu_i^ (mu = (m1+m2+m3, "
        "m2+m3, m3)) every coordinate is exactly the axis (b_i/rho_i, alpha_i/rho_i, beta_i, d_i) "
        "with d1 = d2 = 0 and d3 = (m3^ g^ - m3 g)/m3 (crates/smc_core/src/robot/mod.rs; "
        "computed by the core, cruise_smc.robot.equivalent_axes); its sliding lines survive "
        "iff the margin alpha_i/rho_i - (b_i/rho_i) beta_i - |d_i| > 0, i.e. alpha_i - b_i "
        "beta_i > rho_i |d_i|. Axis 3 is the fragile one: with g^ = "
        f"{fmt(g_hat)} it needs m3^/m3 in ({fmt(window[0])}, {fmt(window[1])}), so a 10% error "
        "on m3 breaks it (second row: d3 > alpha3/rho3, the relay cannot hold the "
        "over-compensated gravity and z drifts up) while +-10% on m1 and m2 keep every margin "
        "positive. The run does not break silently: cruise_smc.robot.simulate and example8 "
        "check Theorem 5 on the equivalent axes and warn with Theorem5Warning (strict=True "
        "refuses the run instead); for the second row the warning reads: "
        + "; ".join(w for m in mismatches for w in m["theorem5_warnings"])
        + f". The same holds far outside the window: with the nominal masses (8, 7, 6) kg "
        f"(g^ = g) z's equivalent axis has alpha/rho = {fmt(far[2].alpha)} m/s² against "
        f"(b/rho) beta + |d| = {fmt(far[2].b * far[2].beta + abs(far[2].d))} m/s², and z ends "
        f"at {fmt(far_z)} m at t = {fmt(t_end)} s with status '{far_status}' (x and y, whose "
        "equivalent axes keep Theorem 5, still arrive); before the check this run gave no "
        "sign of it.",
        Table(
            (
                "k1, k2, k3; g^",
                "mapped (b, alpha, beta, d) of x; y; z",
                "margin x, y, z",
                "error q(10) - xd x, y, z (m)",
            ),
            mismatch_rows,
        ),
    )
    summary = (
        "robot: arrivals "
        + ", ".join(f"{r['name']} {fmt(r['arrival_time'])} s" for r in per_axis)
        + "; final errors "
        + ", ".join(f"{r['final_error']:.2g}" for r in per_axis)
        + " m; mismatch (m3 +5%) errors "
        + ", ".join(f"{e:.2g}" for e in mismatches[0]["final_error"]),
    )
    return StepResult(
        "example8", "Example 8: Cartesian robot (Figs. 4 and 5)", numbers, blocks, summary
    )


# -- Examples 10 and 11: the digital implementation (Figs. 9-11) ----------------------------
def sampled_law(axis: Axis, period: float) -> dict[str, float]:
    """The energy-balance law of the sampled relay (docs/theory/sampled_scaling.md):
    ``|x1| ~ 3 alpha h/(4 b)``, ``|x2| ~ alpha sqrt(3 h/(2 b))`` and the switching frequency
    ``alpha/(2 v)`` at that speed."""
    b, alpha = axis.b, axis.alpha
    v = alpha * math.sqrt(1.5 * period / b)
    return {
        "position": 0.75 * alpha * period / b,
        "velocity": v,
        "switching_frequency": alpha / (2.0 * v),
    }


def _metric_numbers(m: dg.DigitalMetrics) -> dict[str, Any]:
    return {
        "switching_frequency": m.switching_frequency,
        "n_switches": m.n_switches,
        "total_variation": m.total_variation,
        "position_bound": m.position_bound,
        "velocity_bound": m.velocity_bound,
        "position_ratio": m.position_ratio,
        "velocity_ratio": m.velocity_ratio,
        "time_to_cruise": m.time_to_cruise,
        "cruise_rms": m.cruise_rms,
        "cruise_max": m.cruise_max,
        "final_e1": m.final_e1,
        "final_e2": m.final_e2,
    }


#: Horizon of the runs that measure the ultimate bounds (the window is its second half).
ULTIMATE_HORIZON = 20.0


def _torque_axes(ax: Any) -> None:
    """The report's unit convention for a control plot drawn in axis units (rad/s²) by
    cruise_smc.digital: its lines rescaled to the applied torque J u (N m)."""
    for line in ax.lines:
        line.set_ydata(np.asarray(line.get_ydata(), dtype=float) * INERTIA)
    ax.relim()
    ax.autoscale_view()
    ax.set_ylabel("J u (N m)")


def step_example10(settings: Settings) -> StepResult:
    """Example 10 in simulation: the digital controller (4.42 ms, 16000 counts, the observer
    of gain K) from (0.5, 1.5) over [0, 5] s against the exact continuous run of Example 9."""
    plt = _pyplot()
    axis = torsional_axis()
    x0, t_end = (0.5, 1.5), 5.0
    h, counts = dg.ECP_PERIOD, dg.ECP_COUNTS
    dig = dg.example10()
    m = dig.metrics()
    cont = simulate(axis, x0, t_end)
    band = 0.1  # the metrics' default cruise band, a fraction of beta
    # The continuous run: exact sliding (zero cruise-speed error); its time to enter the band.
    t_band = time_to_speed(axis, x0[1], -(1.0 - band) * axis.beta)
    sw = cont.t[cont.kind == "switch"]
    window_start = 0.5 * t_end
    cont_freq = float(np.count_nonzero(sw >= window_start)) / (t_end - window_start)
    # Ultimate bounds: the Example 10 setup and ideal measurement over 20 s.
    setup: dict[str, Any] = {
        "period": h,
        "observer": "discrete",
        "counts_per_rev": counts,
        "seed": 0,
    }
    long = dg.simulate(axis, x0, ULTIMATE_HORIZON, **setup).metrics()
    ideal = dg.simulate(axis, x0, ULTIMATE_HORIZON, period=h, observer="ideal").metrics()
    law = sampled_law(axis, h)
    cont_poles, disc_poles = dg.observer_poles(axis, period=h)
    assert disc_poles is not None

    # Figs. 9-10 analogue, with the continuous exact run on the same axes.
    fig = dg.plot_regulation(dig)
    a1, a2, a3 = fig.axes
    t = np.linspace(0.0, t_end, settings.dense)
    xc = cont.sample(t)
    a1.plot(t, xc[:, 0], "k:", lw=1, label="x1 (continuous, exact)")
    a1.legend(fontsize=7)
    a2.lines[0].set_label("digital (held)")
    _torque_axes(a2)
    a2.plot(t, cont.control(t) * INERTIA, color="0.3", lw=0.5, alpha=0.6, label="continuous")
    a2.legend(fontsize=7)
    a3.plot(xc[:, 0], xc[:, 1], "k:", lw=1, label="continuous")
    a3.legend(fontsize=7)
    a1.set_title(f"(a) angle: digital, h = {h * 1e3:g} ms, {counts} counts")
    a2.set_title("(b) control torque J u (held)")
    a3.set_title("(c) phase plane")
    fig.tight_layout()
    fig9 = _save(fig, settings, "fig9_digital.png")

    # Fig. 10 analogue: the ten starts of Fig. 8, digital (solid) and continuous (dotted).
    fig, ax = plt.subplots(figsize=(7, 5))
    starts: list[dict[str, Any]] = []
    for k, start in enumerate(FIG8_STARTS):
        run = dg.simulate(axis, start, t_end, **setup)
        ref = simulate(axis, start, t_end).sample(t)
        color = f"C{k % 10}"
        ax.plot(run.x[:, 0], run.x[:, 1], color=color, lw=0.9)
        ax.plot(ref[:, 0], ref[:, 1], color=color, lw=0.8, ls=":")
        ax.plot(*start, "ko", ms=3)
        rm = run.metrics()
        starts.append(
            {
                "x0": list(start),
                "time_to_cruise": rm.time_to_cruise,
                "final_e1": rm.final_e1,
                "position_bound": rm.position_bound,
            }
        )
    ax.set_xlabel("x1 (rad)")
    ax.set_ylabel("x2 (rad/s)")
    ax.set_title("Fig. 10 analogue: digital (solid) and continuous (dotted), t in [0, 5] s")
    fig.tight_layout()
    fig10 = _save(fig, settings, "fig10_digital_phase.png")

    numbers: dict[str, Any] = {
        "x0": list(x0),
        "t_end": t_end,
        "period": h,
        "counts_per_rev": counts,
        "quantum": 2.0 * math.pi / counts,
        "observer": "discrete",
        "gain": list(dg.DEFAULT_GAIN),
        "observer_poles": sorted(float(p.real) for p in cont_poles),
        "observer_poles_discrete": sorted(float(p.real) for p in disc_poles),
        "samples": len(dig),
        "band": band,
        "digital": _metric_numbers(m),
        "continuous_time_to_cruise": cont.time_to_cruise,
        "continuous_time_to_band": t_band,
        "continuous_switches": cont.n_switches,
        "continuous_switching_frequency": cont_freq,
        "continuous_final_e1": float(cont.x[-1, 0]),
        "ultimate_horizon": ULTIMATE_HORIZON,
        "ultimate": _metric_numbers(long),
        "ultimate_ideal": _metric_numbers(ideal),
        "law_position": law["position"],
        "law_velocity": law["velocity"],
        "law_switching_frequency": law["switching_frequency"],
        "ideal_position_over_law": ideal.position_bound / law["position"],
        "ideal_velocity_over_law": ideal.velocity_bound / law["velocity"],
        "setup_position_over_law": long.position_bound / law["position"],
        "setup_velocity_over_law": long.velocity_bound / law["velocity"],
        "starts": starts,
    }
    n = numbers
    d, u, ui = n["digital"], n["ultimate"], n["ultimate_ideal"]
    blocks: tuple[Block, ...] = (
        f"The digital implementation of Example 10 in simulation: the controller samples the "
        f"encoder angle (q = 2 pi/{counts} = {fmt(n['quantum'])} rad) every h = "
        f"{fmt(h * 1e3)} ms, estimates the speed with the observer of gain K = "
        f"({fmt(dg.DEFAULT_GAIN[0])}, {fmt(dg.DEFAULT_GAIN[1])}) discretized exactly with u and "
        f"y held (continuous poles {', '.join(fmt(p) for p in n['observer_poles'])} 1/s, "
        f"discrete {', '.join(fmt(p) for p in n['observer_poles_discrete'])}), and holds u "
        f"between samples; the plant is propagated exactly in between (cruise_smc.digital). "
        f"Same start and horizon as Example 9, x(0) = (0.5, 1.5), t in [0, 5] s "
        f"({n['samples']} samples). The digital time to cruise is the first sample within "
        f"{fmt(band)} beta of the cruise speed; the continuous run enters that band at the "
        "closed-form instant ln((x2 - c)/(v* - c))/b with v* = -(1 - band) beta, and slides "
        "exactly on x2 = -beta (zero cruise-speed error). Switching frequencies count relay "
        f"sign changes per second over [{fmt(window_start)}, {fmt(t_end)}] s.",
        Table(
            ("quantity", "digital (Example 10)", "continuous exact (Example 9)"),
            (
                (
                    f"time to the cruise band {fmt(band)} beta (s)",
                    fmt(d["time_to_cruise"]),
                    fmt(t_band),
                ),
                ("time to exact cruise x2 = -beta (s)", "-", fmt(cont.time_to_cruise)),
                ("cruise-speed error, RMS (rad/s)", fmt(d["cruise_rms"]), "0"),
                ("cruise-speed error, max (rad/s)", fmt(d["cruise_max"]), "0"),
                (
                    f"switching frequency over [{fmt(window_start)}, {fmt(t_end)}] s (Hz)",
                    fmt(d["switching_frequency"]),
                    fmt(cont_freq),
                ),
                ("switches in [0, 5] s", fmt(d["n_switches"]), fmt(cont.n_switches)),
                (
                    "|x1| bound over [2.5, 5] s (rad); window ratio",
                    f"{fmt(d['position_bound'])}; {fmt(d['position_ratio'])}",
                    "-",
                ),
                (
                    "|x2| bound over [2.5, 5] s (rad/s); window ratio",
                    f"{fmt(d['velocity_bound'])}; {fmt(d['velocity_ratio'])}",
                    "-",
                ),
                ("x1(5) (rad)", fmt(d["final_e1"]), fmt(n["continuous_final_e1"])),
            ),
        ),
        f"Over [0, 5] s the window ratios (bound over the last quarter / bound over the third "
        f"quarter) are {fmt(d['position_ratio'])} and {fmt(d['velocity_ratio'])}: the limit "
        f"cycle is still shrinking, so those are not yet ultimate bounds. Over "
        f"[0, {fmt(ULTIMATE_HORIZON)}] s (window [{fmt(ULTIMATE_HORIZON / 2)}, "
        f"{fmt(ULTIMATE_HORIZON)}] s) the ratios are within "
        f"{fmt(max(abs(1 - u['position_ratio']), abs(1 - u['velocity_ratio'])))} of 1 "
        "(ultimate). The law is the energy balance of the sampled relay "
        "(docs/theory/sampled_scaling.md), derived for ideal measurement with the switching "
        "delay uniform over a period: |x1| ~ 3 alpha h/(4b), |x2| ~ alpha sqrt(3h/(2b)), "
        "f ~ alpha/(2 |x2|). The measured bounds are suprema over the window, so they sit "
        "above the mean-delay prediction. With the observer and the quantizer the bounds are "
        f"{'smaller' if n['setup_velocity_over_law'] < n['ideal_velocity_over_law'] else 'larger'}"
        " than with ideal measurement at this period (they change the effective switching "
        "delay).",
        Table(
            (
                f"h = {fmt(h * 1e3)} ms, window [{fmt(ULTIMATE_HORIZON / 2)}, "
                f"{fmt(ULTIMATE_HORIZON)}] s",
                "|x1| bound (rad)",
                "ratio to law",
                "|x2| bound (rad/s)",
                "ratio to law",
                "window ratios",
                "switching (Hz)",
            ),
            (
                (
                    "law 3 alpha h/(4b), alpha sqrt(3h/(2b)), alpha/(2v)",
                    fmt(law["position"]),
                    "1",
                    fmt(law["velocity"]),
                    "1",
                    "-",
                    fmt(law["switching_frequency"]),
                ),
                (
                    "ideal measurement",
                    fmt(ui["position_bound"]),
                    fmt(n["ideal_position_over_law"]),
                    fmt(ui["velocity_bound"]),
                    fmt(n["ideal_velocity_over_law"]),
                    f"{fmt(ui['position_ratio'])}, {fmt(ui['velocity_ratio'])}",
                    fmt(ui["switching_frequency"]),
                ),
                (
                    f"Example 10 setup (observer, {counts} counts)",
                    fmt(u["position_bound"]),
                    fmt(n["setup_position_over_law"]),
                    fmt(u["velocity_bound"]),
                    fmt(n["setup_velocity_over_law"]),
                    f"{fmt(u['position_ratio'])}, {fmt(u['velocity_ratio'])}",
                    fmt(u["switching_frequency"]),
                ),
            ),
        ),
        FigureRef(
            fig9,
            "Figs. 9-10 analogue: (a) angle (true, measured, continuous exact), (b) held "
            "control against the continuous relay, (c) phase plane with the observer's "
            "estimate and the continuous trajectory.",
        ),
        FigureRef(
            fig10,
            "Fig. 10 analogue: the digital implementation from the ten starts of Fig. 8 "
            "(solid) and the continuous exact trajectories (dotted).",
        ),
    )
    summary = (
        f"digital (h {fmt(h * 1e3)} ms, {counts} counts, observer): cruise band at "
        f"{fmt(d['time_to_cruise'])} s (continuous {fmt(t_band)} s), cruise error RMS "
        f"{fmt(d['cruise_rms'])} rad/s, {fmt(d['switching_frequency'])} Hz; ultimate |x1| "
        f"{fmt(u['position_bound'])} rad, |x2| {fmt(u['velocity_bound'])} rad/s (law "
        f"{fmt(law['position'])}, {fmt(law['velocity'])})",
    )
    return StepResult(
        "example10",
        "Example 10: digital implementation with the observer (Figs. 9-10)",
        numbers,
        blocks,
        summary,
    )


def step_example11_digital(settings: Settings) -> StepResult:
    """Example 11 with the digital implementation: tracking cos(t) over the whole [0, 20] s."""
    axis = torsional_axis()
    t_end, tol = 20.0, 1e-9
    tr = dg.example11()
    m = tr.metrics()
    e1 = tr.x[:, 0] - tr.reference[:-1, 0]
    # From this sample on, |xd - x1| stays within the ultimate bound (at the samples).
    outside = np.flatnonzero(np.abs(e1) > m.position_bound)
    t_within = float(tr.t[outside[-1] + 1]) if outside.size else 0.0
    # The continuous run of the same example needs the certified settling stop (step
    # "tracking"): its oscillation has ~exp(b t/3) switches up to t.
    cont = simulate(axis, (0.0, 0.0), t_end, target=Reference.cosine(), settle_tol=tol)
    t_stop = float(cont.t[-1])
    extrapolated = cont.n_switches * math.exp(axis.b * (t_end - t_stop) / 3.0)

    fig = dg.plot_tracking(tr)
    a1, a2, a3 = fig.axes
    a1.set_title("(a) angle x1 and reference xd = cos t")
    _torque_axes(a2)
    a2.set_title("(b) control torque J u (held)")
    a3.set_title("(c) error xd - x1")
    for a in (a1, a2, a3):
        a.axvline(t_stop, color="r", lw=0.8, ls=":")
    a3.text(
        t_stop,
        0.9,
        " continuous run stops here (settle_tol)",
        color="r",
        fontsize=7,
        transform=a3.get_xaxis_transform(),
    )
    fig.tight_layout()
    fig11 = _save(fig, settings, "fig11_digital_tracking.png")
    numbers: dict[str, Any] = {
        "t_end": t_end,
        "period": tr.settings.period,
        "counts_per_rev": tr.settings.counts_per_rev,
        "observer": tr.settings.observer,
        "samples": len(tr),
        "digital": _metric_numbers(m),
        "time_within_ultimate": t_within,
        "continuous_status": cont.status,
        "continuous_settle_tol": tol,
        "continuous_t_stop": t_stop,
        "continuous_switches": cont.n_switches,
        "continuous_switches_to_t_end_estimate": extrapolated,
    }
    n, d = numbers, numbers["digital"]
    blocks: tuple[Block, ...] = (
        f"Example 11 with the digital implementation (h = {fmt(n['period'] * 1e3)} ms, "
        f"{n['counts_per_rev']} counts, the observer of Example 10; xd, xd', xd'' evaluated at "
        f"the samples): the run covers the whole [0, {fmt(t_end)}] s in {n['samples']} samples "
        f"and {d['n_switches']} relay sign changes. There is no event blow-up: the relay can "
        "switch at most once per period, so the chattering is a limit cycle of bounded "
        "frequency instead of the continuous oscillation's accumulating switches. The exact "
        f"continuous run (step 'tracking') must stop at its certified settling instant "
        f"t = {fmt(t_stop)} s for |xd - x1| <= {fmt(tol)} rad after {cont.n_switches} switches; "
        f"reaching {fmt(t_end)} s would need about {extrapolated:.3g} (the ~exp(b t/3) law).",
        Table(
            ("quantity", "value"),
            (
                ("samples in [0, 20] s", fmt(n["samples"])),
                (
                    f"time to the cruise band {fmt(0.1)} beta (s)",
                    fmt(d["time_to_cruise"]),
                ),
                (
                    "cruise-speed error RMS, max (rad/s)",
                    f"{fmt(d['cruise_rms'])}, {fmt(d['cruise_max'])}",
                ),
                (
                    "error within the ultimate bound for good, from (s)",
                    fmt(n["time_within_ultimate"]),
                ),
                (
                    "ultimate |xd - x1| over [10, 20] s, at the samples (rad); window ratio",
                    f"{fmt(d['position_bound'])}; {fmt(d['position_ratio'])}",
                ),
                (
                    "ultimate |xd' - x2| over [10, 20] s (rad/s); window ratio",
                    f"{fmt(d['velocity_bound'])}; {fmt(d['velocity_ratio'])}",
                ),
                ("switching frequency over [10, 20] s (Hz)", fmt(d["switching_frequency"])),
                ("error xd(20) - x1(20) (rad)", fmt(-d["final_e1"])),
                (
                    f"continuous exact run: settle time for tol {fmt(tol)} rad (s)",
                    fmt(t_stop),
                ),
            ),
        ),
        FigureRef(
            fig11,
            "Fig. 11 (digital implementation): (a) angle and reference cos t, (b) held "
            "control, (c) error xd - x1 over [0, 20] s; the dotted line marks where the "
            "continuous run stops.",
        ),
    )
    summary = (
        f"digital tracking cos t over [0, {fmt(t_end)}] s: {n['samples']} samples, "
        f"{d['n_switches']} switches, ultimate |e1| {fmt(d['position_bound'])} rad at "
        f"{fmt(d['switching_frequency'])} Hz (continuous stops at {fmt(t_stop)} s)",
    )
    return StepResult(
        "example11_digital",
        "Example 11: tracking cos(t), digital implementation (Fig. 11)",
        numbers,
        blocks,
        summary,
    )


#: Period range of the digital sweeps (s).
SWEEP_PERIODS = (5e-4, 8e-3)
#: Coulomb friction range of the defects sweep (axis units, like alpha).
SWEEP_COULOMB = (0.0, 0.2)
#: Horizon of every sweep run (s); the bounds are taken over its second half.
SWEEP_HORIZON = 10.0


def digital_sweep_specs(axis: Axis) -> tuple[dict[str, Any], dict[str, Any]]:
    """The two sweeps: the h-law (ideal measurement, no friction, period uniform) and the
    defects (Example 10 setup, period and Coulomb friction uniform)."""
    base: dict[str, Any] = {
        "x1": 0.5,
        "x2": 1.5,
        "b": axis.b,
        "alpha": axis.alpha,
        "beta": axis.beta,
    }
    law = dict(base, period=Uniform(*SWEEP_PERIODS), observer="ideal")
    defects = dict(
        base,
        period=Uniform(*SWEEP_PERIODS),
        coulomb=Uniform(*SWEEP_COULOMB),
        observer="discrete",
        counts_per_rev=float(dg.ECP_COUNTS),
    )
    return law, defects


def loglog_slope(x: FloatArray, y: FloatArray) -> float:
    """Least-squares slope of ``ln y`` against ``ln x``."""
    return float(np.polyfit(np.log(x), np.log(y), 1)[0])


def step_digital_sweep(settings: Settings) -> StepResult:
    """Ultimate errors against the period and Coulomb friction (dg.monte_carlo, LHS)."""
    plt = _pyplot()
    axis = torsional_axis()
    n = settings.digital_sweep_samples
    spec_law, spec_def = digital_sweep_specs(axis)
    opts: dict[str, Any] = {"seed": settings.seed, "t_end": SWEEP_HORIZON, "method": "lhs"}
    law = dg.monte_carlo(spec_law, n, **opts)
    _stop_if_interrupted()
    dfc = dg.monte_carlo(spec_def, n, **opts)
    _stop_if_interrupted()
    h = law.inputs["period"]
    pos, vel = law.metrics["position_bound"], law.metrics["velocity_bound"]
    pred = [sampled_law(axis, float(p)) for p in h]
    r_pos = pos / np.array([p["position"] for p in pred])
    r_vel = vel / np.array([p["velocity"] for p in pred])
    hd, fc = dfc.inputs["period"], dfc.inputs["coulomb"]
    pred_d = [sampled_law(axis, float(p)) for p in hd]
    rd_vel = dfc.metrics["velocity_bound"] / np.array([p["velocity"] for p in pred_d])
    rd_pos = dfc.metrics["position_bound"] / np.array([p["position"] for p in pred_d])
    # Sample-rate chattering: the relay changes sign at (nearly) every sample.
    fast = dfc.metrics["switching_frequency"] > 0.5 / hd
    edges = np.linspace(*SWEEP_COULOMB, 5)
    bins: list[dict[str, Any]] = []
    for lo, hi in itertools.pairwise(edges):
        sel = (fc >= lo) & (fc < hi) if hi < edges[-1] else (fc >= lo) & (fc <= hi)
        bins.append(
            {
                "coulomb": [float(lo), float(hi)],
                "runs": int(np.count_nonzero(sel)),
                "median_position_over_law": float(np.median(rd_pos[sel])),
                "median_velocity_over_law": float(np.median(rd_vel[sel])),
                "median_abs_final_e1": float(np.median(np.abs(dfc.metrics["final_e1"][sel]))),
                "sample_rate_fraction": float(np.mean(fast[sel])),
            }
        )

    fig, (a1, a2) = plt.subplots(1, 2, figsize=(11, 4))
    hh = np.linspace(*SWEEP_PERIODS, 100)
    for a, key, y_law, ylabel in (
        (a1, "position_bound", 0.75 * axis.alpha * hh / axis.b, "ultimate |x1| (rad)"),
        (a2, "velocity_bound", axis.alpha * np.sqrt(1.5 * hh / axis.b), "ultimate |x2| (rad/s)"),
    ):
        a.loglog(h * 1e3, law.metrics[key], "k.", ms=3, label="ideal measurement, Fc = 0")
        sc = a.scatter(
            hd * 1e3, dfc.metrics[key], c=fc, s=6, cmap="viridis", label="observer, 16000 counts"
        )
        a.loglog(hh * 1e3, y_law, "r-", lw=1, label="law")
        a.set_xticks([0.5, 1, 2, 4, 8], ["0.5", "1", "2", "4", "8"])
        a.xaxis.set_minor_formatter(plt.NullFormatter())
        a.set_xlabel("period h (ms)")
        a.set_ylabel(ylabel)
        a.legend(fontsize=7)
    fig.colorbar(sc, ax=a2, label="Coulomb friction Fc (axis units)")
    a1.set_title("(a) position bound, window [5, 10] s")
    a2.set_title("(b) velocity bound, window [5, 10] s")
    fig.tight_layout()
    figs = _save(fig, settings, "digital_sweep.png")

    numbers: dict[str, Any] = {
        "runs": n,
        "seed": settings.seed,
        "method": "lhs",
        "t_end": SWEEP_HORIZON,
        "period_range": list(SWEEP_PERIODS),
        "coulomb_range": list(SWEEP_COULOMB),
        "law_valid": int(np.count_nonzero(law.valid)),
        "defects_valid": int(np.count_nonzero(dfc.valid)),
        "position_exponent": loglog_slope(h, pos),
        "velocity_exponent": loglog_slope(h, vel),
        "position_over_law": [float(v) for v in np.quantile(r_pos, (0.05, 0.5, 0.95))],
        "velocity_over_law": [float(v) for v in np.quantile(r_vel, (0.05, 0.5, 0.95))],
        "min_window_ratio": float(
            min(np.min(law.metrics["position_ratio"]), np.min(law.metrics["velocity_ratio"]))
        ),
        "coulomb_bins": bins,
        "sample_rate_runs": int(np.count_nonzero(fast)),
        "sample_rate_velocity_over_half_alpha_h": float(
            np.median(dfc.metrics["velocity_bound"][fast] / (0.5 * axis.alpha * hd[fast]))
        )
        if fast.any()
        else math.nan,
        "sample_rate_position_over_half_quantum": float(
            np.median(dfc.metrics["position_bound"][fast] / (math.pi / dg.ECP_COUNTS))
        )
        if fast.any()
        else math.nan,
    }
    nb = numbers
    q = nb["position_over_law"], nb["velocity_over_law"]
    blocks: tuple[Block, ...] = (
        f"Two Latin-hypercube sweeps of {n} runs each through cruise_smc.digital.monte_carlo "
        f"(seed {settings.seed}), torsional axis from (0.5, 1.5) over [0, {fmt(SWEEP_HORIZON)}] "
        f"s, bounds over [{fmt(SWEEP_HORIZON / 2)}, {fmt(SWEEP_HORIZON)}] s. (1) The h-law: "
        f"ideal measurement, no friction, h uniform in [{fmt(SWEEP_PERIODS[0] * 1e3)}, "
        f"{fmt(SWEEP_PERIODS[1] * 1e3)}] ms. Fitted log-log exponents: position "
        f"{fmt(nb['position_exponent'])} (law 1), velocity {fmt(nb['velocity_exponent'])} "
        f"(law 1/2); measured/law 5%, 50%, 95% quantiles: position "
        f"{', '.join(fmt(v) for v in q[0])}, velocity {', '.join(fmt(v) for v in q[1])}; "
        f"smallest window ratio {fmt(nb['min_window_ratio'])}. (2) The defects: the Example 10 "
        f"setup (observer, {dg.ECP_COUNTS} counts) with h as above and Coulomb friction Fc "
        f"uniform in [{fmt(SWEEP_COULOMB[0])}, {fmt(SWEEP_COULOMB[1])}] (axis units; alpha = "
        f"{fmt(axis.alpha)}). Two regimes appear. Either the position relay's limit cycle "
        "(bounds of the order of the law; friction removes energy in every half cycle), or "
        "sample-rate chattering: once the angle is caught in the zero count |x1| < q/2 the "
        "measurement is y = 0, sgn(y) = 0, and the law becomes u = -alpha sign(speed "
        "estimate), a relay on the speed that switches at (nearly) every sample with |x2| "
        "about alpha h/2 (measured median |x2|/(alpha h/2) = "
        f"{fmt(nb['sample_rate_velocity_over_half_alpha_h'])} "
        f"over the {nb['sample_rate_runs']} runs with switching frequency > 1/(2h), and median "
        f"|x1|/(q/2) = {fmt(nb['sample_rate_position_over_half_quantum'])}). By friction "
        "ranges, with the fraction of runs captured:",
        Table(
            (
                "Fc range",
                "runs",
                "median |x1| bound / law",
                "median |x2| bound / law",
                "median |x1(10)| (rad)",
                "fraction at sample-rate chattering",
            ),
            tuple(
                (
                    f"[{fmt(b['coulomb'][0])}, {fmt(b['coulomb'][1])}]",
                    fmt(b["runs"]),
                    fmt(b["median_position_over_law"]),
                    fmt(b["median_velocity_over_law"]),
                    fmt(b["median_abs_final_e1"]),
                    fmt(b["sample_rate_fraction"]),
                )
                for b in bins
            ),
        ),
        FigureRef(
            figs,
            "Ultimate bounds against the period: ideal measurement without friction (black), "
            "the Example 10 setup coloured by Coulomb friction, and the law (red).",
        ),
    )
    summary = (
        f"digital sweeps ({n} + {n} runs): exponents position {fmt(nb['position_exponent'])}, "
        f"velocity {fmt(nb['velocity_exponent'])} (law 1, 1/2); median |x2|/law "
        + ", ".join(fmt(b["median_velocity_over_law"]) for b in bins)
        + " over the Fc bins; sample-rate chattering in "
        + ", ".join(fmt(b["sample_rate_fraction"]) for b in bins),
    )
    return StepResult(
        "digital_sweep",
        "Digital sweeps: ultimate bounds vs period and Coulomb friction",
        numbers,
        blocks,
        summary,
    )


# -- the paper's claims and their status ---------------------------------------------------
@dataclass(frozen=True)
class Claim:
    """One claim of the paper and what checks it.

    ``status`` is ``"checked"`` (a test checks it), ``"reproduced"`` (a figure of this report
    shows it) or ``"discrepancy"`` (the paper's statement is wrong or ambiguous as printed;
    ``explained`` names the section of ``docs/paper.md`` that says what holds instead, and
    ``test`` the test that checks what holds). ``test`` is ``path::function`` from the
    repository root, ``figure`` a file name of this report.
    """

    paper: str
    claim: str
    status: str
    test: str = ""
    figure: str = ""
    explained: str = ""


_T = "tests/test_paper_claims.py::"
_PAPER = "docs/paper.md"

#: Every claim of the paper with its status (issue 22); the report's last section and the
#: table of ``docs/paper.md`` are built from it, and ``tests/test_paper_claims.py`` checks
#: that every test it names exists.
CLAIMS: tuple[Claim, ...] = (
    Claim(
        "(16)",
        "closed-form motion between switches",
        "checked",
        "tests/test_crosscheck.py::test_dense_state_matches_integrator",
    ),
    Claim(
        "Lemma 1",
        "both sliding lines attract from both sides; the slide lasts |x1|/beta",
        "checked",
        _T + "test_lemma1_both_sliding_lines_attract_from_both_sides_in_the_predicted_time",
    ),
    Claim(
        "Remark 2",
        "from x2 > beta, x2 = beta is reached at ln((b x2 + alpha)/(b beta + alpha))/b",
        "checked",
        _T + "test_remark2_printed_formula_is_the_time_to_the_opposite_line",
    ),
    Claim(
        "Remark 2",
        "from x2 < -beta, x2 = -beta is reached at ln((b x2 - alpha)/(b beta - alpha))/b",
        "discrepancy",
        _T + "test_remark2_printed_formula_is_the_time_to_the_opposite_line",
        explained=_PAPER + ": Remark 2 (the printed time is that to the opposite line +beta)",
    ),
    Claim(
        "Remark 2",
        "G = {|x2| <= beta} is attractive and invariant",
        "checked",
        _T + "test_theorem5_g_is_invariant_and_v_decreases_to_the_origin",
    ),
    Claim(
        "Remark 3",
        "sigma sigma' < 0 everywhere off Sigma0",
        "checked",
        _T + "test_remark3_sigma_sigma_dot_is_negative_off_sigma0",
    ),
    Claim(
        "Remark 4",
        "Sigma_s is non-connected and not invariant (slides leave it at x1 = 0)",
        "checked",
        _T + "test_remark4_sliding_set_is_non_connected_and_not_invariant",
    ),
    Claim(
        "(19)-(23), Fig. 2",
        "the gamma orbits bound the basins Gamma_r, Gamma_l and T",
        "checked",
        "tests/test_basins.py::test_simulated_labels_equal_analytic_labels",
        "fig2b_basins.png",
    ),
    Claim(
        "Section 3",
        "every trajectory reaches Sigma00 in finite time",
        "checked",
        _T + "test_theorem5_g_is_invariant_and_v_decreases_to_the_origin",
    ),
    Claim(
        "Theorem 5, (24)-(26)",
        "V' = -b x2^2 in G; the largest invariant set in {V' = 0} is the origin",
        "checked",
        _T + "test_theorem5_g_is_invariant_and_v_decreases_to_the_origin",
    ),
    Claim(
        "Abstract, Section 5",
        "the position converges exponentially",
        "checked",
        "tests/test_theory.py::test_switch_count_grows_like_exp_b_t_over_3",
    ),
    Claim(
        "Corollary 6",
        "regulator: x1 -> xd and x2 -> 0 for any target",
        "checked",
        _T + "test_corollary6_regulator_brings_x1_to_any_target_and_x2_to_zero",
    ),
    Claim(
        "Corollary 7",
        "tracking: x1 -> xd and x2 -> xd'",
        "checked",
        _T + "test_corollary7_tracking_also_drives_the_velocity_error_to_zero",
        "fig11_tracking.png",
    ),
    Claim(
        "Example 8, Figs. 4-5",
        "the Cartesian robot reaches its targets with the printed beta = (0.5, -0.3, -0.1)",
        "discrepancy",
        "tests/test_robot.py::test_example8_reaches_targets_and_matches_exact_axes",
        "fig4_robot.png, fig5_robot_phase.png",
        _PAPER
        + ": Example 8 (the printed betas are the signed cruise velocities; run with |beta|)",
    ),
    Claim(
        "Example 9, Fig. 7(a)-(b)",
        "angle and control of the torsional plant from (0.5, 1.5)",
        "reproduced",
        "tests/test_reference_file.py::test_event_cases",
        "fig7_torsional.png",
    ),
    Claim(
        "Example 9, Fig. 7(c)",
        "V(t) has peaks where the solution crosses the x2-axis, lower at each crossing",
        "discrepancy",
        _T + "test_fig7c_peaks_are_those_of_v_with_alpha_in_newton_metres",
        "fig7_torsional.png",
        _PAPER + ": Fig. 7(c) (the exact V never rises; the peaks are those of V with alpha "
        "in N m and x2 in rad/s)",
    ),
    Claim(
        "Example 9",
        "V is zero when the state arrives at the origin; Fig. 7(c) shows V of (4)",
        "discrepancy",
        "tests/test_theory.py::test_crossing_speeds_decay_like_3_alpha_over_2_b_n",
        explained=_PAPER + ": the origin is never reached in finite time; the V plotted is (25)",
    ),
    Claim(
        "Example 9, Fig. 8",
        "phase plane from {-2, -1, 0, 1, 2} x {-1.5, 1.5}",
        "reproduced",
        figure="fig8_phase_plane.png",
    ),
    Claim(
        "Section 4.2",
        "all solutions leaving (0, -+beta) have identical futures",
        "checked",
        _T + "test_section4_solutions_leaving_a_corner_have_identical_futures",
    ),
    Claim(
        "Example 10, Figs. 9-10",
        "experiment with the linear observer K = (122.57, 3.45e3)",
        "reproduced",
        "tests/test_digital.py::test_observer_poles_of_example_10",
        "fig9_digital.png, fig10_digital_phase.png",
    ),
    Claim(
        "Figs. 7(b), 9(b)",
        "the control u (Fig. 7(b) in N m, Fig. 9(b) in axis units)",
        "discrepancy",
        figure="fig7_torsional.png, fig9_digital.png, fig11_digital_tracking.png",
        explained=_PAPER + ": units (this report plots every control as the torque J u in N m)",
    ),
    Claim(
        "Example 11",
        "a cosine reference of amplitude and frequency one",
        "discrepancy",
        _T + "test_example11_frequency_one_is_one_radian_per_second",
        explained=_PAPER + ": Example 11 (read as 1 rad/s; 1 Hz needs xd'' = 39.5 rad/s² > alpha)",
    ),
    Claim(
        "Example 11, Fig. 11",
        "an early error due to dry friction, decreasing after a short transient",
        "checked",
        _T + "test_example11_dry_friction_causes_the_early_error_that_decreases_after_a_transient",
        "fig11_digital_tracking.png",
    ),
)

#: What the report says about the units of the control.
UNIT_CONVENTION = (
    "Units: positions in rad, speeds in rad/s, and every plotted control is the applied torque "
    "J u in N m, as in the paper's Fig. 7(b) (the paper's Fig. 9(b) plots u in axis units, "
    "rad/s², a factor 1/J = 48.5 larger); the tables give alpha, Coulomb friction and the "
    "digital metrics in axis units (rad/s²), as stated beside them."
)


def claim_status(claim: Claim) -> str:
    """The status column: ``checked by test X``, ``reproduced in figure Y`` or ``discrepancy,
    explained in Z``, with the test and figure that go with it."""
    parts: list[str] = []
    if claim.status == "discrepancy":
        parts.append(f"discrepancy, explained in {claim.explained}")
        if claim.test:
            parts.append(f"what holds is checked by test {claim.test}")
    elif claim.status == "checked":
        parts.append(f"checked by test {claim.test}")
    else:
        parts.append(f"reproduced in figure {claim.figure}")
        if claim.test:
            parts.append(f"checked by test {claim.test}")
    if claim.figure and claim.status != "reproduced":
        parts.append(f"figure {claim.figure}")
    return "; ".join(parts)


def step_claims(settings: Settings) -> StepResult:
    """Every claim of the paper with its status, from :data:`CLAIMS` (no computation)."""
    rows = [
        {
            "paper": c.paper,
            "claim": c.claim,
            "status": c.status,
            "test": c.test,
            "figure": c.figure,
            "explained": c.explained,
        }
        for c in CLAIMS
    ]
    counts = {
        k: sum(1 for c in CLAIMS if c.status == k) for k in ("checked", "reproduced", "discrepancy")
    }
    numbers: dict[str, Any] = {"claims": rows, "counts": counts}
    blocks: tuple[Block, ...] = (
        f"{len(CLAIMS)} claims of the paper: {counts['checked']} checked by a test, "
        f"{counts['reproduced']} reproduced in a figure of this report, "
        f"{counts['discrepancy']} discrepancies or ambiguities, each explained in "
        "docs/paper.md (with the test of what holds instead). Tests are named "
        "path::function from the repository root.",
        UNIT_CONVENTION,
        Table(
            ("paper", "claim", "status"),
            tuple((c.paper, c.claim, claim_status(c)) for c in CLAIMS),
        ),
    )
    summary = (
        f"{len(CLAIMS)} claims: {counts['checked']} checked, {counts['reproduced']} reproduced, "
        f"{counts['discrepancy']} discrepancies explained",
    )
    return StepResult("claims", "The paper's claims and their status", numbers, blocks, summary)


#: The engine of the claims step: none, it is a table.
ENGINE_TABLE = (
    "no engine (the table cruise_smc.reproduce.CLAIMS; the tests and figures it names hold "
    "the evidence)"
)


#: The registry of steps, run in this order.
STEPS: tuple[Step, ...] = (
    Step("example9", "Example 9: torsional plant (Fig. 7)", step_example9, ENGINE_EXACT),
    Step("phase_plane", "Fig. 8: phase plane", step_phase_plane, ENGINE_EXACT),
    Step("basins", "Fig. 2(b): basins", step_basins, ENGINE_EXACT),
    Step("tracking", "Example 11: tracking cos(t)", step_tracking, ENGINE_EXACT),
    Step("example8", "Example 8: Cartesian robot (Figs. 4, 5)", step_example8, ENGINE_ROBOT),
    Step(
        "example10",
        "Example 10: digital implementation (Figs. 9, 10)",
        step_example10,
        ENGINE_DIGITAL,
    ),
    Step(
        "example11_digital",
        "Example 11: digital tracking (Fig. 11)",
        step_example11_digital,
        ENGINE_DIGITAL,
    ),
    Step(
        "digital_sweep",
        "Digital sweeps: period and Coulomb friction",
        step_digital_sweep,
        ENGINE_DIGITAL,
    ),
    Step("claims", "The paper's claims and their status", step_claims, ENGINE_TABLE),
)


# -- the report ---------------------------------------------------------------------------
def _cell(text: str) -> str:
    """A Markdown table cell: a literal ``|`` (as in ``|x1|``) escaped."""
    return text.replace("|", "\\|")


def engines_header(steps: Sequence[Step]) -> str:
    """The report's sentence naming the engine of each step: ``Engines: E1 for key1, key2;
    E2 for key3.`` (engines in order of first use)."""
    by_engine: dict[str, list[str]] = {}
    for step in steps:
        by_engine.setdefault(step.engine, []).append(step.key)
    parts = [f"{engine} for {', '.join(keys)}" for engine, keys in by_engine.items()]
    return "Engines: " + "; ".join(parts) + "."


def _markdown(results: Sequence[StepResult], engines: Sequence[str], header: str) -> str:
    out = ["# cruise_smc: the paper's results, regenerated", "", header, ""]
    for res, engine in zip(results, engines, strict=True):
        out += [f"## {res.title}", "", f"*Engine: {engine}.*", ""]
        for block in res.blocks:
            if isinstance(block, FigureRef):
                out += [f"![{block.caption}]({block.file})", "", f"*{block.caption}*", ""]
            elif isinstance(block, Table):
                out.append("| " + " | ".join(_cell(c) for c in block.header) + " |")
                out.append("|" + "---|" * len(block.header))
                out += ["| " + " | ".join(_cell(c) for c in row) + " |" for row in block.rows]
                out.append("")
            else:
                out += [block, ""]
    return "\n".join(out)


def _html(results: Sequence[StepResult], engines: Sequence[str], header: str) -> str:
    e = html.escape
    out = [
        "<!DOCTYPE html>",
        '<html><head><meta charset="utf-8"><title>cruise_smc report</title>',
        "<style>body{font-family:sans-serif;max-width:60em;margin:auto}"
        "table{border-collapse:collapse}td,th{border:1px solid #999;padding:2px 6px}"
        "img{max-width:100%}</style></head><body>",
        "<h1>cruise_smc: the paper's results, regenerated</h1>",
        f"<p>{e(header)}</p>",
    ]
    for res, engine in zip(results, engines, strict=True):
        out.append(f"<h2>{e(res.title)}</h2>")
        out.append(f"<p><em>Engine: {e(engine)}.</em></p>")
        for block in res.blocks:
            if isinstance(block, FigureRef):
                out.append(
                    f'<figure><img src="{e(block.file)}" alt="{e(block.caption)}">'
                    f"<figcaption>{e(block.caption)}</figcaption></figure>"
                )
            elif isinstance(block, Table):
                out.append("<table><tr>" + "".join(f"<th>{e(h)}</th>" for h in block.header))
                out += [
                    "<tr>" + "".join(f"<td>{e(c)}</td>" for c in row) + "</tr>"
                    for row in block.rows
                ]
                out.append("</table>")
            else:
                out.append(f"<p>{e(block)}</p>")
    out.append("</body></html>")
    return "\n".join(out)


def _jsonable(value: Any) -> Any:
    if isinstance(value, dict):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_jsonable(v) for v in value]
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


#: The files of the report, written only when every chosen step has run.
REPORT_FILES = ("report.md", "report.html", "numbers.json")


@dataclass(frozen=True)
class Report:
    """The results of :func:`reproduce` and the files it wrote."""

    out: Path
    results: tuple[StepResult, ...]
    markdown: Path
    html: Path
    numbers: Path

    def numbers_dict(self) -> dict[str, dict[str, Any]]:
        """``{step key: numbers}``."""
        return {r.key: r.numbers for r in self.results}


class ReproduceInterrupted(KeyboardInterrupt):
    """Ctrl-C during :func:`reproduce`: no report was written.

    Attributes
    ----------
    out : Path
        The output folder.
    completed : tuple of StepResult
        The steps that ran to the end, in order; their figures are in ``out``.
    interrupted : str
        The key of the step that was running (its figures were removed), or ``"report"``
        when every step had run and the report was being written.
    not_run : tuple of str
        The keys of the chosen steps that did not run to the end (``interrupted`` first).
    """

    def __init__(
        self,
        out: Path,
        completed: tuple[StepResult, ...],
        interrupted: str,
        not_run: tuple[str, ...],
    ) -> None:
        done = ", ".join(r.key for r in completed) or "none"
        where = (
            "while writing the report" if interrupted == "report" else f"during step {interrupted}"
        )
        super().__init__(
            f"interrupted {where}; completed: {done}; not run: {', '.join(not_run) or 'none'}; "
            "no report written"
        )
        self.out = out
        self.completed = completed
        self.interrupted = interrupted
        self.not_run = not_run


def reproduce(
    out: str | Path = "cruise_smc_results",
    *,
    quick: bool = False,
    seed: int = 2026,
    steps: Sequence[str] | None = None,
    progress: bool = True,
) -> Report:
    """Run the steps of :data:`STEPS` (or those named in ``steps``) into ``out``.

    Writes each step's PNG figures, ``report.md`` and ``report.html`` (which embed the figures
    by relative links) and ``numbers.json`` (every step's numbers; NaN written as null). The
    three report files (:data:`REPORT_FILES`) are written only after every chosen step has
    run; those of an earlier run in ``out`` are removed before the first step, so that the
    report in ``out`` always describes a complete run of the figures beside it.

    Raises
    ------
    ValueError
        An unknown step name.
    ImportError
        matplotlib is missing.
    ReproduceInterrupted
        Ctrl-C (a ``KeyboardInterrupt``): which steps completed (their figures stay in
        ``out``) and which did not; no report is written, and the figures the interrupted
        step had written are removed. A step in which a sweep returned a partial result on
        Ctrl-C counts as interrupted.
    """
    known = {s.key: s for s in STEPS}
    if steps is None:
        chosen = list(STEPS)
    else:
        unknown = [k for k in steps if k not in known]
        if unknown:
            raise ValueError(f"unknown steps {unknown}; known: {list(known)}")
        chosen = [known[k] for k in steps]
    _pyplot()  # fail early, before any work, if matplotlib is missing
    settings = Settings(Path(out), quick=quick, seed=seed)
    settings.out.mkdir(parents=True, exist_ok=True)
    for name in REPORT_FILES:
        (settings.out / name).unlink(missing_ok=True)
    bar = None
    if progress:
        from tqdm.auto import tqdm

        bar = tqdm(total=len(chosen), unit="step", desc="reproduce")
    results: list[StepResult] = []
    engines = [step.engine for step in chosen]
    header = (
        "Every number below was computed by this run of `cruise-smc reproduce`"
        + (" (--quick sizes)" if quick else "")
        + "; the figures sit beside this file. "
        + engines_header(chosen)
    )
    paths = [settings.out / name for name in REPORT_FILES]
    current = "report"  # the step running, or the report being written
    written: list[Path] = []
    try:
        with _running() as written:
            for step in chosen:
                current = step.key
                if bar is not None:
                    bar.set_postfix_str(step.key)
                written.clear()
                res = step.run(settings)
                _stop_if_interrupted()
                written.clear()  # the step's figures are kept from here on
                results.append(res)
                if bar is not None:
                    bar.update(1)
            current = "report"
            data = {r.key: r.numbers for r in results}
            texts = (
                _markdown(results, engines, header),
                _html(results, engines, header),
                json.dumps(_jsonable(data), indent=2),
            )
            tmps = [p.with_name(f".{p.name}.writing") for p in paths]
            try:
                for tmp, text in zip(tmps, texts, strict=True):
                    tmp.write_text(text, encoding="utf-8")
                for tmp, path in zip(tmps, paths, strict=True):
                    os.replace(tmp, path)
            finally:
                for tmp in tmps:
                    tmp.unlink(missing_ok=True)
    except KeyboardInterrupt as exc:
        for path in [*written, *paths]:
            path.unlink(missing_ok=True)
        not_run = tuple(s.key for s in chosen[len(results) :])
        raise ReproduceInterrupted(settings.out, tuple(results), current, not_run) from exc
    finally:
        if bar is not None:
            bar.close()
    return Report(settings.out, tuple(results), paths[0], paths[1], paths[2])

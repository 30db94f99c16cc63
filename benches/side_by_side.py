"""Side by side: the exact engine against the simulators people actually use (SPEC §8).

Run from the repository root after ``pip install .`` and
``pip install -r benches/requirements-side-by-side.txt`` (Numba, JAX/diffrax, NOSNOC, PathSim
and sundials4py are optional: their rows are skipped with a note when they do not import):

    python benches/side_by_side.py [--markdown results.md] [--reference PATH] [--quick]
                                   [--no-record] [--peers-only]

``--peers-only`` runs part C alone and prints it (nothing is recorded). The case, the
reference and the comparison are in ``benches/axis_case.py``, the Numba and diffrax builders in
``benches/peers_jit.py``, part C in ``benches/peers_event.py``.

Everything runs in this one process on the same inputs, and the script exits 0 whatever the
numbers are (it is a benchmark, not a test). Its rows, ratios and targets go to section
``side_by_side`` of ``benches/results.json``, from which ``benches/tables.py`` writes the
tables of ``docs/performance.md``. It prints the machine, two tables, the speed
ratios and PASS/FAIL for the targets of SPEC §8.

A. One trajectory: the torsional plant of SPEC §5 (Example 9), ``b = 0.05/0.0206``,
``alpha = 0.1/0.0206``, ``beta = 1``, ``d = 0``, ``x0 = (0.5, 1.5)``, ``t in [0, 5]``: 76 events
(start, slide_start, slide_end, 72 switches, end). The reference is the first case of
``tests/data/axis_events.json`` (40-digit computation, rounded here to float64).
Error of an event-finding method: the largest ``|t - t_ref|``, ``|x1 - x1_ref|``,
``|x2 - x2_ref|`` over the events matched by index (if the counts differ, over the common
prefix, and the row says so), and separately the final-state error at ``t = 5``; the "error"
of the targets is the larger of the two. Methods:

1. ``cruise_smc.simulate(axis, x0, 5.0)``: the exact engine through the public API (input
   validation and the ``Trajectory`` wrapper included). Also, for information only, the private
   binding ``cruise_smc._core.simulate`` (the same engine call without the Python wrapper), so
   the wrapper's share of the time is visible.
2. The careful peer: ``scipy.integrate.solve_ivp`` (DOP853) restarted at every event with the
   Filippov field and its own mode logic (SPEC §2): in ``sigma+``/``sigma-`` it integrates the
   smooth constant-u field with two terminal event functions, ``x1 = 0`` (with the crossing
   direction fixed when the segment starts on the axis, so the start is not re-detected) and
   the sliding line of the side it is on (``x2 = -beta`` for ``x1 > 0``, ``+beta`` for
   ``x1 < 0``); an ``x1`` root is a ``switch`` if ``|x2| <= beta`` else an ``axis`` crossing;
   on a sliding line it integrates the sliding (Filippov) field ``x1' = -+beta`` to ``x1 = 0``.
   Event states are snapped exactly as the engine's conventions say (``x1 = 0`` after a
   crossing, ``x2 = -+beta`` at a slide start). Run at ``rtol = 1e-10, atol = 1e-12`` (the
   peer of the targets) and ``rtol = 1e-13, atol = 1e-15``.
3. Naive ``solve_ivp`` on the discontinuous right-hand side
   ``u = -alpha*np.sign(beta*np.sign(x1) + x2)``, default tolerances (RK45, DOP853, LSODA,
   Radau, BDF), plus RK45 at ``rtol = 1e-6`` (skipped with ``--quick``): what one writes
   first. On the sliding line the control chatters, so the step size collapses; its "events"
   are the sign changes of u between accepted steps (counted, not matched). A row is flagged
   INVALID when its solution leaves the level set ``V <= V(x0)`` (``V = x2^2/2 + alpha|x1|``
   never increases along true solutions, SPEC §4): the implicit methods do, while reporting
   success.
4. Explicit Euler with a fixed step in NumPy, as written in notebooks: a Python loop
   ``x[k+1] = x[k] + dt*f(x[k])`` over NumPy arrays (time stepping of one trajectory cannot be
   vectorized; the sign-change count is), ``dt = 1e-4`` and ``1e-5`` (the latter skipped with
   ``--quick``). Events: sign changes of u between steps.
5. The same Euler scheme compiled with Numba (``@njit``), ``dt = 1e-5`` and ``1e-6``; compile
   time excluded (one call first).

Timings are the best of several repeats with ``time.perf_counter`` (many for cheap methods,
one for the multi-second ones); ratios are "method time / cruise_smc.simulate time".

B. Basin classification (SPEC §4) of initial conditions on cell-centred grids
``(k + 1/2) * 6/n - 3`` in ``[-3, 3]^2`` (no point lies on ``x1 = 0`` or ``x2 = +-beta``)
into Gamma_r / Gamma_l / T. Reference labels: ``cruise_smc.classify_analytic`` (the paper's
gamma formulas, nothing excluded); every row reports its mismatches against them. Every peer's
speed ratio is taken against ``cruise_smc.classify`` on the same grid (all cores):

- ``cruise_smc.classify`` (exact simulation up to the label), all cores and ``threads=1``, on
  the fast grid (1000 x 1000) and on the smaller grids of the peers.
- ``cruise_smc.classify`` on the fast grid given as a row ``(1, n)`` and a column ``(n, 1)``
  (broadcast: read in place by strides, no per-sample inputs made) and
  ``cruise_smc.basin_map`` on the same grid.
- Numba, classical RK4 with ``dt = 1e-2`` in a ``prange`` loop over the same points as the
  fast grid (all cores), the control held over each step (evaluated inside the stages it
  chatters on the sliding line and the crossing is never seen), labelled by the rules of the
  Euler peer below: the fast fixed-step classifier one would write, and its mismatches.
- Numba, fixed-step explicit Euler per sample (``dt = 1e-4``) in a ``prange`` loop over the
  samples (all cores): the control is evaluated at every step as in A.4, and a sample is
  labelled when ``x1`` changes sign with ``|x2| <= beta`` (T) or when ``x2`` crosses the sliding
  line of the side it is on (Gamma_r for ``x2 = -beta, x1 > 0``, Gamma_l for
  ``x2 = +beta, x1 < 0``); an ``x1`` sign change with ``|x2| > beta`` (an ``axis`` crossing) goes
  on.
- diffrax (JAX, CPU, float64) with ``jax.vmap`` over the samples and its event root finding:
  u keeps its initial sign until the label is decided (SPEC §4), so each sample integrates the
  smooth constant-u field (Tsit5, ``PIDController(rtol=1e-10, atol=1e-12)``) to a
  ``diffrax.Event`` located by ``optimistix.Newton``. The event function is
  ``min(sx*x1, sl*(x2 + sx*beta))`` (``sx`` the side, ``sl`` the initial sign of the line
  distance): both terms start positive and the minimum reaches 0 at the first of the two
  crossings. (Two separate event functions are not enough: when both trigger in the same step,
  diffrax reports the first in pytree order, not the first in time, and mislabels samples near
  ``Sigma0+-``.) An ``axis`` crossing (``|x2| > beta`` at ``x1 = 0``) starts a second solve on
  the other side (at most one, SPEC §4); lanes that do not need it get ``t1 = t0``. The batch
  is fed in fixed-size chunks, so one compilation serves any grid; compile time is excluded.
- The careful SciPy peer of A.2 per sample (stopped at the label), on a small grid.

C. Event-locating peers on the trajectory of A (``benches/peers_event.py``,
whose docstring gives the details): ``cruise_smc.simulate`` on ``[0, 2]`` and ``[0, 5]`` (the
base of each row's ratio, same horizon), this project's general DOP853 integrator
(``cruise_smc.robot.simulate`` on ``TorsionalPlant()``), CVODE through ``sundials4py`` restarted
at its roots, a PathSim block diagram with zero-crossing comparators (defaults, and adaptive
under a wall-clock budget), and NOSNOC (FESD, Stewart's reformulation) over ``[0, 2]`` and
``[0, 5]`` at a few numbers of finite elements, with its failed steps counted.

Targets (SPEC §8 and this project's), each printed as PASS/FAIL:

- the exact engine (``cruise_smc.simulate``) >= 6000x faster than the careful peer at
  ``rtol = 1e-10`` on the trajectory of A (SPEC §8 asks for 3000x);
- at >= 1000x smaller error (error ratio ``err_peer / max(err_engine, 1e-16)``: the engine's
  error is at the level of float64 rounding, so it is floored at 1e-16);
- the peer at ``rtol = 1e-13`` still >= 1000x the engine's error;
- ``cruise_smc.classify`` on one thread >= 3e6 classifications/s (the Rust target; the
  Python batch path is within 10% of it, see ``benches/bench_batch.py``);
- ``cruise_smc.classify`` (flat and broadcast) and ``cruise_smc.basin_map`` >= 6x the Numba
  RK4 peer on the same points, with zero mismatches.

The machine is a shared 2-core VM: compare ratios within one run, not absolute times across
runs.
"""

from __future__ import annotations

import argparse
import importlib.metadata
import math
import os
import platform
import sys
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np
import scipy
from scipy.integrate import solve_ivp

import cruise_smc as cs
from cruise_smc import _core

sys.path.insert(0, str(Path(__file__).resolve().parent))
import peers_event
import results
from axis_case import (
    ALPHA,
    AXIS,
    BETA,
    DEFAULT_REFERENCE,
    GL,
    GR,
    T_END,
    T_MAX_CLASSIFY,
    TT,
    UNDECIDED,
    X0,
    B,
    Compared,
    D,
    Reference,
    compare,
    grid,
    load_reference,
)
from peers_jit import DIFFRAX_CHUNK, build_diffrax, build_numba

ERR_FLOOR = 1e-16


# ----------------------------------------------------------------------------------------------
# helpers
# ----------------------------------------------------------------------------------------------
def best_time(fn: Callable[[], Any], repeats: int, number: int = 1) -> tuple[float, Any]:
    """Best of ``repeats`` mean times of ``number`` calls (seconds per call), last result."""
    best = math.inf
    out = None
    for _ in range(repeats):
        t0 = time.perf_counter()
        for _ in range(number):
            out = fn()
        best = min(best, (time.perf_counter() - t0) / number)
    return best, out


def sign_changes(u: np.ndarray) -> int:
    """Number of sign changes of the nonzero entries of u."""
    nz = u[u != 0.0]
    return int(np.count_nonzero(nz[1:] != nz[:-1]))


def lyapunov_check(t: np.ndarray, x: np.ndarray) -> str:
    """A note if the solution leaves the level set V <= V(x0) (V never increases, SPEC §4)."""
    v = 0.5 * x[:, 1] ** 2 + ALPHA * np.abs(x[:, 0])
    bad = np.flatnonzero(~(v <= 1.01 * v[0]))
    if not bad.size:
        return ""
    i = bad[0]
    return (
        f"; INVALID: leaves V <= V(x0) at t = {t[i]:.4g} (V grows to {np.nanmax(v):.3g}), "
        f"x(5) = ({x[-1, 0]:.3g}, {x[-1, 1]:.3g})"
    )


def fmt_time(s: float | None) -> str:
    if s is None or not math.isfinite(s):
        return "-"
    if s < 1e-3:
        return f"{s * 1e6:.1f} us"
    if s < 1.0:
        return f"{s * 1e3:.2f} ms"
    return f"{s:.2f} s"


def fmt_err(e: float | None) -> str:
    return "-" if e is None else f"{e:.1e}"


def fmt_ratio(r: float | None) -> str:
    if r is None or not math.isfinite(r):
        return "-"
    return f"{r:.3g}x" if r < 1e4 else f"{r:.2e}x"


def render(headers: list[str], rows: list[list[str]], markdown: bool) -> str:
    if markdown:
        lines = ["| " + " | ".join(headers) + " |", "|" + "---|" * len(headers)]
        lines += ["| " + " | ".join(r) + " |" for r in rows]
        return "\n".join(lines)
    widths = [max(len(h), *(len(r[i]) for r in rows)) for i, h in enumerate(headers)]
    line = "  ".join(h.ljust(w) for h, w in zip(headers, widths, strict=True))
    out = [line, "-" * len(line)]
    out += ["  ".join(c.ljust(w) for c, w in zip(r, widths, strict=True)) for r in rows]
    return "\n".join(out)


def versions() -> dict[str, str]:
    out = {"python": platform.python_version(), "numpy": np.__version__, "scipy": scipy.__version__}
    for name in (
        "cruise_smc",
        "numba",
        "jax",
        "jaxlib",
        "diffrax",
        "equinox",
        "optimistix",
        "casadi",
        "nosnoc",
        "pathsim",
        "sundials4py",
    ):
        try:
            out[name] = importlib.metadata.version(name)
        except importlib.metadata.PackageNotFoundError:
            out[name] = "not installed"
    return out


def machine() -> str:
    model = platform.processor() or "unknown CPU"
    try:
        with open("/proc/cpuinfo", encoding="utf-8") as f:
            for line in f:
                if line.startswith("model name"):
                    model = line.split(":", 1)[1].strip()
                    break
    except OSError:
        pass
    cores = os.cpu_count() or 1
    try:
        usable = len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover - not Linux
        usable = cores
    load = os.getloadavg() if hasattr(os, "getloadavg") else (float("nan"),) * 3
    v = ", ".join(f"{k} {val}" for k, val in versions().items())
    return (
        f"CPU: {model}; {cores} logical cores ({usable} usable); {platform.system()} "
        f"{platform.release()}; load average at start {load[0]:.2f}\n{v}"
    )


# ----------------------------------------------------------------------------------------------
# A.2 the careful SciPy peer
# ----------------------------------------------------------------------------------------------
def _sgn(v: float) -> float:
    return 1.0 if v > 0.0 else (-1.0 if v < 0.0 else 0.0)


def initial_mode(x1: float, x2: float) -> str:
    """Mode at a start state, SPEC §2 conventions."""
    if x1 == 0.0 and x2 == 0.0:
        return "rest"
    if x1 != 0.0 and x2 == -BETA * _sgn(x1):
        return "slide+" if x1 > 0.0 else "slide-"
    if x1 == 0.0:
        return "sigma+" if x2 > 0.0 else "sigma-"
    return "sigma+" if BETA * _sgn(x1) + x2 > 0.0 else "sigma-"


def filippov_scipy(
    x0: tuple[float, float],
    t_end: float,
    rtol: float,
    atol: float,
    *,
    method: str = "DOP853",
    stop_at_label: bool = False,
) -> tuple[list[tuple[float, float, float, str, str]], int]:
    """Events of the Filippov solution by solve_ivp restarted at every event; and the basin.

    With ``stop_at_label`` the run stops as soon as the basin is decided (the first slide start
    or switch; SPEC §4) and the event list is not terminated with ``end``.
    """
    t = 0.0
    x1, x2 = float(x0[0]), float(x0[1])
    mode = initial_mode(x1, x2)
    events = [(t, x1, x2, "start", mode)]
    label = UNDECIDED
    if mode in ("slide+", "slide-"):
        label = GR if mode == "slide+" else GL
    elif x1 == 0.0 and abs(x2) <= BETA:
        label = TT
    if stop_at_label and label != UNDECIDED:
        return events, label
    while t < t_end and mode != "rest":
        if mode in ("slide+", "slide-"):
            v = x2  # the slide moves x1 at constant speed -+beta toward 0 (Filippov field)

            def slide(_t: float, _y: np.ndarray, v: float = v) -> np.ndarray:
                return np.array((v,))

            def hit_axis(_t: float, y: np.ndarray) -> float:
                return float(y[0])

            hit_axis.terminal = True  # type: ignore[attr-defined]
            hit_axis.direction = _sgn(v)  # type: ignore[attr-defined]
            sol = solve_ivp(
                slide, (t, t_end), [x1], method=method, rtol=rtol, atol=atol, events=hit_axis
            )
            if sol.status < 0:
                raise RuntimeError(f"solve_ivp failed: {sol.message}")
            if sol.status == 1:
                t, x1 = float(sol.t_events[0][0]), 0.0
                mode = "sigma+" if x2 > 0.0 else "sigma-"
                events.append((t, x1, x2, "slide_end", mode))
            else:
                t, x1 = t_end, float(sol.y[0, -1])
            continue
        s = 1.0 if mode == "sigma+" else -1.0
        u = -ALPHA * s + D
        side = _sgn(x1) if x1 != 0.0 else _sgn(x2)  # sign of x1 during this segment
        line = -side * BETA  # the sliding line of that side

        def free(_t: float, y: np.ndarray, u: float = u) -> np.ndarray:
            return np.array((y[1], -B * y[1] + u))

        def cross_axis(_t: float, y: np.ndarray) -> float:
            return float(y[0])

        def reach_line(_t: float, y: np.ndarray, line: float = line) -> float:
            return float(y[1] - line)

        cross_axis.terminal = True  # type: ignore[attr-defined]
        # Starting on the axis, the root at t0 must not count: the next one is the return.
        cross_axis.direction = -side if x1 == 0.0 else 0.0  # type: ignore[attr-defined]
        reach_line.terminal = True  # type: ignore[attr-defined]
        sol = solve_ivp(
            free,
            (t, t_end),
            [x1, x2],
            method=method,
            rtol=rtol,
            atol=atol,
            events=(cross_axis, reach_line),
        )
        if sol.status < 0:
            raise RuntimeError(f"solve_ivp failed: {sol.message}")
        if sol.status == 0:
            t, x1, x2 = t_end, float(sol.y[0, -1]), float(sol.y[1, -1])
            continue
        ta = sol.t_events[0][0] if sol.t_events[0].size else math.inf
        tl = sol.t_events[1][0] if sol.t_events[1].size else math.inf
        if ta <= tl:
            t, x1, x2 = float(ta), 0.0, float(sol.y_events[0][0][1])
            kind = "switch" if abs(x2) <= BETA else "axis"
            mode = "sigma+" if x2 > 0.0 else "sigma-"
            if kind == "switch":
                label = TT if label == UNDECIDED else label
        else:
            t, x1, x2 = float(tl), float(sol.y_events[1][0][0]), line
            kind = "slide_start"
            mode = "slide+" if line < 0.0 else "slide-"
            label = (GR if line < 0.0 else GL) if label == UNDECIDED else label
        events.append((t, x1, x2, kind, mode))
        if stop_at_label and label != UNDECIDED:
            return events, label
    if not stop_at_label:
        events.append((t_end, x1, x2, "end", "end"))
    return events, label


# ----------------------------------------------------------------------------------------------
# A.3 naive solve_ivp, A.4 NumPy Euler
# ----------------------------------------------------------------------------------------------
def naive_rhs(_t: float, y: np.ndarray) -> np.ndarray:
    x1, x2 = y
    u = -ALPHA * np.sign(BETA * np.sign(x1) + x2)
    return np.array((x2, -B * x2 + u + D))


def naive_solve(method: str, **tol: float) -> Any:
    return solve_ivp(naive_rhs, (0.0, T_END), list(X0), method=method, **tol)


def euler_numpy(dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Fixed-step explicit Euler, notebook style; returns the states and the applied controls."""
    n = round(T_END / dt)
    xs = np.empty((n + 1, 2))
    us = np.empty(n)
    x = np.array(X0, dtype=float)
    xs[0] = x
    for k in range(n):
        u = -ALPHA * np.sign(BETA * np.sign(x[0]) + x[1])
        x = x + dt * np.array((x[1], -B * x[1] + u + D))
        xs[k + 1] = x
        us[k] = u
    return xs, us


# ----------------------------------------------------------------------------------------------
# the benchmark
# ----------------------------------------------------------------------------------------------
@dataclass
class RowA:
    method: str
    seconds: float
    events: str
    event_err: float | None
    final_err: float | None
    note: str = ""


@dataclass
class RowB:
    method: str
    grid: int
    seconds: float
    mismatches: int
    base: float | None  # cruise_smc.classify (all cores) on the same grid, seconds
    note: str = ""

    @property
    def n(self) -> int:
        return self.grid * self.grid


def part_a(ref: Reference, quick: bool, numba_parts: Any, log: Callable[[str], None]) -> list[RowA]:
    rows: list[RowA] = []
    n_switch_ref = ref.kind.count("switch")

    def exact_row(name: str, secs: float, c: Compared, note: str = "") -> None:
        note = "; ".join(x for x in (note, c.note) if x)
        rows.append(RowA(name, secs, str(c.n_events), c.event_err, c.final_err, note))

    # 1. the exact engine
    secs, tr = best_time(lambda: cs.simulate(AXIS, X0, T_END), repeats=7, number=300)
    c = compare(ref, tr.t, tr.x, tr.kind.tolist(), tr.mode.tolist())
    exact_row("cruise_smc.simulate (exact)", secs, c)
    log(f"  cruise_smc.simulate: {fmt_time(secs)}, error {c.err:.1e}")
    kinds, modes = (np.array(v) for v in _core.names())
    params = AXIS.params

    def core() -> Any:
        return _core.ExactRun.simulate(*params, X0[0], X0[1], 0.0, 0.0, T_END, None, 1_000_000)

    secs, run = best_time(core, repeats=7, number=300)
    c = compare(ref, run.t, run.e, kinds[run.kind_codes].tolist(), modes[run.mode_codes].tolist())
    exact_row("cruise_smc._core.simulate (private binding, info)", secs, c, "no validation/wrapper")
    rows[0].note = "; ".join(
        x
        for x in (f"{fmt_time(rows[0].seconds - secs)} of it in the Python wrapper", rows[0].note)
        if x
    )

    # 2. careful peer
    for rtol, atol in ((1e-10, 1e-12), (1e-13, 1e-15)):
        secs, (ev, _) = best_time(lambda r=rtol, a=atol: filippov_scipy(X0, T_END, r, a), 5)
        t = np.array([v[0] for v in ev])
        x = np.array([[v[1], v[2]] for v in ev])
        c = compare(ref, t, x, [v[3] for v in ev], [v[4] for v in ev])
        exact_row(f"SciPy DOP853 + events + Filippov, rtol {rtol:.0e}", secs, c)
        log(f"  careful peer rtol {rtol:.0e}: {fmt_time(secs)}, error {c.err:.1e}")

    # 3. naive solve_ivp on the discontinuous right-hand side
    naive: list[tuple[str, dict[str, float], int]] = [
        ("RK45", {}, 3),
        ("DOP853", {}, 3),
        ("LSODA", {}, 2),
        ("Radau", {}, 2),
        ("BDF", {}, 3),
    ]
    if not quick:
        naive.append(("RK45", {"rtol": 1e-6, "atol": 1e-9}, 1))
    for method, tol, reps in naive:
        secs, sol = best_time(lambda m=method, t=tol: naive_solve(m, **t), reps)
        u = -ALPHA * np.sign(BETA * np.sign(sol.y[0]) + sol.y[1])
        final = float(np.abs(sol.y[:, -1] - ref.x[-1]).max())
        tols = ", ".join(f"{k} {v:.0e}" for k, v in tol.items()) or "default tol"
        note = f"{sol.t.size - 1} steps, {sol.nfev} f-evals, status {sol.status}"
        note += lyapunov_check(sol.t, sol.y.T)
        rows.append(
            RowA(
                f"naive solve_ivp {method}, {tols}",
                secs,
                f"{sign_changes(u)} u-flips",
                None,
                final,
                note,
            )
        )
        log(f"  naive {method} {tols}: {fmt_time(secs)}")

    # 4. NumPy Euler
    for dt, reps in ((1e-4, 3), (1e-5, 1)):
        if quick and dt < 1e-4:
            continue
        secs, (xs, us) = best_time(lambda h=dt: euler_numpy(h), reps)
        final = float(np.abs(xs[-1] - ref.x[-1]).max())
        steps = f"{us.size} steps" + lyapunov_check(np.arange(xs.shape[0]) * dt, xs)
        rows.append(
            RowA(
                f"NumPy explicit Euler, dt {dt:.0e}",
                secs,
                f"{sign_changes(us)} u-flips",
                None,
                final,
                steps,
            )
        )
        log(f"  NumPy Euler dt {dt:.0e}: {fmt_time(secs)}")

    # 5. Numba Euler
    if isinstance(numba_parts, str):
        rows.append(RowA("Numba explicit Euler", math.nan, "-", None, None, numba_parts))
    else:
        euler = numba_parts[0]
        for dt, reps in ((1e-5, 7), (1e-6, 5)):
            secs, (y1, y2, flips) = best_time(
                lambda h=dt: euler(X0[0], X0[1], T_END, h, B, ALPHA, BETA, D), reps
            )
            final = float(np.abs(np.array([y1, y2]) - ref.x[-1]).max())
            rows.append(
                RowA(
                    f"Numba explicit Euler, dt {dt:.0e}",
                    secs,
                    f"{flips} u-flips",
                    None,
                    final,
                    f"{round(T_END / dt)} steps, compile excluded",
                )
            )
            log(f"  Numba Euler dt {dt:.0e}: {fmt_time(secs)}")
    rows.insert(
        0,
        RowA(
            "reference (40 digits)",
            math.nan,
            f"{len(ref.t)} ({n_switch_ref} switches)",
            None,
            None,
            "tests/data/axis_events.json, case 0",
        ),
    )
    return rows


def part_b(
    grids: dict[str, int],
    numba_parts: Any,
    diffrax_classify: Any,
    compile_s: dict[str, float],
    log: Callable[[str], None],
) -> list[RowB]:
    rows: list[RowB] = []
    base: dict[int, float] = {}
    for n in sorted(set(grids.values()), reverse=True):
        x1, x2 = grid(n)
        ref = cs.classify_analytic(AXIS, x1, x2)
        reps = 5 if n >= 500 else 20
        for threads, name in ((None, "all cores"), (1, "threads=1")):
            secs, lab = best_time(
                lambda t=threads, a=x1, c=x2: cs.classify(AXIS, a, c, threads=t), reps
            )
            if threads is None:
                base[n] = secs
            mism = int(np.count_nonzero(lab != ref))
            rows.append(RowB(f"cruise_smc.classify ({name})", n, secs, mism, base[n]))
            log(f"  cruise_smc.classify {name} {n}x{n}: {fmt_time(secs)}")
    # The same fast grid given as a row and a column (broadcast, read in place by strides),
    # and as a basin map; then the Numba RK4 peer on the same points.
    n = grids["fast"]
    g = (np.arange(n) + 0.5) / n * 6.0 - 3.0
    x1, x2 = grid(n)
    ref = cs.classify_analytic(AXIS, x1, x2)
    secs, lab = best_time(lambda: cs.classify(AXIS, g[None, :], g[:, None]), 5)
    mism = int(np.count_nonzero(lab.ravel() != ref))
    rows.append(RowB("cruise_smc.classify, broadcast (1, n) x (n, 1)", n, secs, mism, base[n]))
    log(f"  cruise_smc.classify broadcast {n}x{n}: {fmt_time(secs)}")
    secs, bm = best_time(lambda: cs.basin_map(AXIS, g, g), 5)
    mism = int(np.count_nonzero(bm.labels.ravel() != ref))
    rows.append(RowB("cruise_smc.basin_map", n, secs, mism, base[n]))
    log(f"  cruise_smc.basin_map {n}x{n}: {fmt_time(secs)}")
    if not isinstance(numba_parts, str):
        rk4 = numba_parts[3]
        secs, lab = best_time(lambda: rk4(x1, x2, 1e-2, B, ALPHA, BETA, D, T_MAX_CLASSIFY), 3)
        mism = int(np.count_nonzero(lab != ref))
        rows.append(
            RowB(
                f"Numba RK4 dt 1e-2, prange ({numba_parts[2].get_num_threads()} threads)",
                n,
                secs,
                mism,
                base[n],
                f"compile {compile_s['numba']:.1f} s excluded",
            )
        )
        log(f"  Numba RK4 classify {n}x{n}: {fmt_time(secs)}")
    # Numba
    n = grids["numba"]
    x1, x2 = grid(n)
    ref = cs.classify_analytic(AXIS, x1, x2)
    if isinstance(numba_parts, str):
        rows.append(RowB("Numba Euler dt 1e-4", n, math.nan, -1, None, f"skipped: {numba_parts}"))
    else:
        classify, numba = numba_parts[1], numba_parts[2]
        secs, lab = best_time(lambda: classify(x1, x2, 1e-4, B, ALPHA, BETA, D, T_MAX_CLASSIFY), 3)
        mism = int(np.count_nonzero(lab != ref))
        threads = numba.get_num_threads()
        rows.append(
            RowB(
                f"Numba Euler dt 1e-4, prange ({threads} threads)",
                n,
                secs,
                mism,
                base[n],
                f"compile {compile_s['numba']:.1f} s excluded",
            )
        )
        log(f"  Numba classify {n}x{n}: {fmt_time(secs)}")
    # diffrax
    n = grids["diffrax"]
    x1, x2 = grid(n)
    ref = cs.classify_analytic(AXIS, x1, x2)
    if isinstance(diffrax_classify, str):
        rows.append(RowB("diffrax", n, math.nan, -1, None, f"skipped: {diffrax_classify}"))
    else:
        secs, lab = best_time(lambda: diffrax_classify(x1, x2), 3)
        mism = int(np.count_nonzero(lab != ref))
        rows.append(
            RowB(
                "diffrax Tsit5 + Event/Newton, vmap (JAX CPU)",
                n,
                secs,
                mism,
                base[n],
                f"chunks of {DIFFRAX_CHUNK}, JIT {compile_s['diffrax']:.1f} s excluded",
            )
        )
        log(f"  diffrax classify {n}x{n}: {fmt_time(secs)}")
    # SciPy careful peer per sample
    n = grids["scipy"]
    x1, x2 = grid(n)
    ref = cs.classify_analytic(AXIS, x1, x2)

    def scipy_all() -> np.ndarray:
        return np.array(
            [
                filippov_scipy((a, c), T_MAX_CLASSIFY, 1e-10, 1e-12, stop_at_label=True)[1]
                for a, c in zip(x1.tolist(), x2.tolist(), strict=True)
            ],
            dtype=np.uint8,
        )

    secs, lab = best_time(scipy_all, 1)
    mism = int(np.count_nonzero(lab != ref))
    rows.append(
        RowB("SciPy careful peer per sample, rtol 1e-10", n, secs, mism, base[n], "one run")
    )
    log(f"  SciPy classify {n}x{n}: {fmt_time(secs)}")
    return rows


def table_a(rows: list[RowA], md: bool) -> str:
    base = next(r.seconds for r in rows if r.method.startswith("cruise_smc.simulate"))
    headers = [
        "method",
        "time/trajectory",
        "events",
        "event error",
        "final error",
        "vs cs",
        "notes",
    ]
    body = [
        [
            r.method,
            fmt_time(r.seconds),
            r.events,
            fmt_err(r.event_err),
            fmt_err(r.final_err),
            fmt_ratio(r.seconds / base) if math.isfinite(r.seconds) else "-",
            r.note,
        ]
        for r in rows
    ]
    return render(headers, body, md)


def table_b(rows: list[RowB], md: bool) -> str:
    headers = [
        "method",
        "grid",
        "N",
        "time",
        "us/sample",
        "samples/s",
        "mismatches",
        "vs classify (same grid)",
        "vs classify/sample (largest grid)",
        "notes",
    ]
    fast = max(
        (r for r in rows if r.method == "cruise_smc.classify (all cores)"), key=lambda r: r.n
    )
    per_fast = fast.seconds / fast.n
    body = []
    for r in rows:
        ok = math.isfinite(r.seconds)
        body.append(
            [
                r.method,
                f"{r.grid}x{r.grid}",
                str(r.n),
                fmt_time(r.seconds) if ok else "-",
                f"{r.seconds / r.n * 1e6:.3g}" if ok else "-",
                f"{r.n / r.seconds:.3g}" if ok else "-",
                str(r.mismatches) if r.mismatches >= 0 else "-",
                fmt_ratio(r.seconds / r.base) if ok and r.base else "-",
                fmt_ratio(r.seconds / r.n / per_fast) if ok else "-",
                r.note,
            ]
        )
    return render(headers, body, md)


def table_c(rows: list[peers_event.PeerRow], md: bool) -> str:
    headers = [
        "method",
        "horizon",
        "time/trajectory",
        "events",
        "event error",
        "final error",
        "vs cs (same horizon)",
        "failures",
        "notes",
    ]
    body = [
        [
            r.method,
            f"[0, {r.t_end:g}]",
            fmt_time(r.seconds),
            r.events,
            fmt_err(r.event_err),
            fmt_err(r.final_err),
            fmt_ratio(r.seconds / r.base) if r.base and math.isfinite(r.seconds) else "-",
            r.failures,
            r.note,
        ]
        for r in rows
    ]
    return render(headers, body, md)


def _finite(v: Any) -> Any:
    """NaN and infinite times as None (JSON has no NaN)."""
    return None if isinstance(v, float) and not math.isfinite(v) else v


def record(
    argv: list[str],
    engine: RowA,
    rows_a: list[RowA],
    rows_b: list[RowB],
    rows_c: list[peers_event.PeerRow],
    targets: list[tuple[str, bool]],
    summary: list[str],
) -> None:
    """This run's rows, ratios and targets into ``benches/results.json``."""
    opts = [a for a in argv if a != "--no-record"]
    results.record(
        "side_by_side",
        " ".join(["python benches/side_by_side.py", *opts]),
        {
            "engine_s": engine.seconds,
            "trajectory": [{k: _finite(v) for k, v in asdict(r).items()} for r in rows_a],
            "classify": [{k: _finite(v) for k, v in asdict(r).items()} for r in rows_b],
            "peers": [{k: _finite(v) for k, v in asdict(r).items()} for r in rows_c],
            "targets": [[text, ok] for text, ok in targets],
            "summary": summary,
        },
        packages=tuple(k for k in versions() if k not in ("python", "cruise_smc")),
    )


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n", 1)[0])
    ap.add_argument("--reference", type=Path, default=DEFAULT_REFERENCE)
    ap.add_argument("--markdown", type=Path, default=None, help="also write the tables here")
    ap.add_argument("--quick", action="store_true", help="skip the multi-second rows")
    ap.add_argument("--grid-fast", type=int, default=1000, help="cruise_smc.classify grid")
    ap.add_argument("--grid-numba", type=int, default=200)
    ap.add_argument("--grid-diffrax", type=int, default=200)
    ap.add_argument("--grid-scipy", type=int, default=40)
    ap.add_argument("--no-record", action="store_true", help="do not write benches/results.json")
    ap.add_argument(
        "--peers-only",
        action="store_true",
        help="run only part C (the event-locating peers), print it, record nothing",
    )
    args = ap.parse_args(argv)
    t_start = time.perf_counter()

    def log(msg: str) -> None:
        print(msg, file=sys.stderr, flush=True)

    ref = load_reference(args.reference)
    mach = machine()
    print(mach, flush=True)
    if args.peers_only:
        rows_c = peers_event.run_peers(ref, best_time, args.quick, log)
        print()
        print(table_c(rows_c, args.markdown is not None))
        return 0
    log("compiling the Numba kernels ...")
    compile_s: dict[str, float] = {}
    t0 = time.perf_counter()
    numba_parts = build_numba()
    compile_s["numba"] = time.perf_counter() - t0
    log("compiling the diffrax classifier ...")
    t0 = time.perf_counter()
    diffrax_classify = build_diffrax()
    compile_s["diffrax"] = time.perf_counter() - t0
    for name in ("numba", "diffrax"):
        log(f"  {name}: {compile_s[name]:.1f} s to import and compile (excluded)")
    log("A. torsional trajectory ...")
    rows_a = part_a(ref, args.quick, numba_parts, log)
    log("B. basin classification ...")
    grids = {
        "fast": args.grid_fast,
        "numba": args.grid_numba,
        "diffrax": args.grid_diffrax,
        "scipy": args.grid_scipy,
    }
    rows_b = part_b(grids, numba_parts, diffrax_classify, compile_s, log)
    rows_c = peers_event.run_peers(ref, best_time, args.quick, log)

    # ratios and targets
    by = {r.method: r for r in rows_a}
    engine = by["cruise_smc.simulate (exact)"]
    core = by["cruise_smc._core.simulate (private binding, info)"]
    p10 = by["SciPy DOP853 + events + Filippov, rtol 1e-10"]
    p13 = by["SciPy DOP853 + events + Filippov, rtol 1e-13"]

    def err(r: RowA) -> float:
        return max(r.event_err or 0.0, r.final_err or 0.0)

    e_eng = max(err(engine), ERR_FLOOR)
    speed = p10.seconds / engine.seconds
    speed_core = p10.seconds / core.seconds
    acc10 = err(p10) / e_eng
    acc13 = err(p13) / e_eng
    one = next(r for r in rows_b if r.method == "cruise_smc.classify (threads=1)")
    rate1 = one.n / one.seconds
    allc = next(r for r in rows_b if r.method == "cruise_smc.classify (all cores)")
    per_fast = allc.seconds / allc.n

    def verdict(ok: bool) -> str:
        return "PASS" if ok else "FAIL"

    summary = [
        f"engine error {err(engine):.2e} (floored at {ERR_FLOOR:g} for the ratios); careful peer "
        f"error {err(p10):.2e} at rtol 1e-10, {err(p13):.2e} at rtol 1e-13",
        f"speed: careful peer (rtol 1e-10) / cruise_smc.simulate = {speed:,.0f}x "
        f"(/ private _core.simulate = {speed_core:,.0f}x, info); rtol 1e-13 peer / engine = "
        f"{p13.seconds / engine.seconds:,.0f}x",
        f"classification: {rate1 / 1e6:.2f} M/s on one thread, {allc.n / allc.seconds / 1e6:.2f} "
        f"M/s on all cores ({one.seconds / allc.seconds:.2f}x scaling), {allc.grid}x{allc.grid}",
    ]
    for r in rows_b:
        if r.base and math.isfinite(r.seconds) and not r.method.startswith("cruise_smc"):
            summary.append(
                f"{r.method}: {r.seconds / r.base:,.0f}x slower than cruise_smc.classify "
                f"on the same {r.grid}x{r.grid} grid ({r.seconds / r.n / per_fast:,.0f}x per "
                f"sample vs its {allc.grid}x{allc.grid} run), {r.mismatches} mismatches"
            )
    rk4 = next((r for r in rows_b if r.method.startswith("Numba RK4")), None)
    targets = [
        (
            f"engine >= 6000x faster than the careful peer (rtol 1e-10): {speed:,.0f}x",
            speed >= 6000,
        ),
        (f"at >= 1000x smaller error: {acc10:.2e}x", acc10 >= 1000),
        (f"peer at rtol 1e-13 still >= 1000x the engine's error: {acc13:.2e}x", acc13 >= 1000),
        (f"cruise_smc.classify >= 3e6/s on one thread: {rate1:.3g}/s", rate1 >= 3e6),
    ]
    if rk4 is not None:
        for r in rows_b:
            if r.grid == rk4.grid and r.method.startswith(
                (
                    "cruise_smc.classify (all",
                    "cruise_smc.classify, broadcast",
                    "cruise_smc.basin_map",
                )
            ):
                gain = rk4.seconds / r.seconds
                targets.append(
                    (
                        f"{r.method} >= 6x the Numba RK4 dt 1e-2 peer on the same "
                        f"{r.grid}x{r.grid} points: {gain:.2f}x, {r.mismatches} mismatches "
                        f"(RK4: {rk4.mismatches})",
                        gain >= 6 and r.mismatches == 0,
                    )
                )
    total = time.perf_counter() - t_start
    load = os.getloadavg() if hasattr(os, "getloadavg") else (float("nan"),) * 3

    def report(md: bool) -> str:
        h = "## " if md else ""
        parts = [
            f"{h}Side by side (benches/side_by_side.py)",
            mach.replace("\n", "  \n") if md else mach,
            f"{h}A. Torsional trajectory (SPEC §5), x0 = (0.5, 1.5), t in [0, 5]",
            table_a(rows_a, md),
            "Errors are absolute (max over t, x1, x2) against the 40-digit reference; "
            "'u-flips' are sign changes of the control, counted, not matched.",
            f"{h}B. Basin classification on [-3, 3]^2 (labels vs cruise_smc.classify_analytic)",
            table_b(rows_b, md),
            f"{h}C. Event-locating peers on the trajectory of A (benches/peers_event.py)",
            table_c(rows_c, md),
            f"{h}Ratios",
            "\n".join(("- " if md else "") + s for s in summary),
            f"{h}Targets (SPEC §8 and this project's)",
            "\n".join(("- " if md else "") + f"{verdict(ok)}  {txt}" for txt, ok in targets),
            f"total wall time {total:.1f} s; load average at the end {load[0]:.2f}",
        ]
        return "\n\n".join(parts) + "\n"

    print()
    print(report(False))
    if not args.no_record:
        record(
            argv if argv is not None else sys.argv[1:],
            engine,
            rows_a,
            rows_b,
            rows_c,
            targets,
            summary,
        )
    if args.markdown is not None:
        args.markdown.write_text(report(True), encoding="utf-8")
        print(f"wrote {args.markdown}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

"""Event-locating peers of ``benches/side_by_side.py``, part C of its report.

The tools a user would pick instead of the exact engine to simulate the sliding-mode loop of
part A (the torsional axis of Example 9 from ``x0 = (0.5, 1.5)``), each run in the same process
on the same trajectory, timed, with its errors against the 40-digit reference
(``tests/data/axis_events.json``, case 0). Each row also carries the time of
``cruise_smc.simulate`` on the same horizon in this run (``base``), so the ratio is taken on the
same axis and horizon. Every peer is optional: when a package does not import, its row says
why instead of a number.

1. ``cruise_smc.simulate`` on ``[0, 2]`` and ``[0, 5]`` (the base of the ratios). The reference
   on ``[0, 2]`` is the reference's events before ``t = 2`` and the engine's state at ``t = 2``
   (the engine matches the 40-digit events to ~1e-14, part A).
2. This project's general integrator, ``cruise_smc.robot.simulate`` (DOP853 with root isolation
   on the dense output, all in Rust) on ``TorsionalPlant()`` (``J = 0.0206``, ``b^ = 0.05``,
   perfect nominal model: the same axis) at ``rtol = 1e-10`` and ``1e-13``: the algorithmic
   cost of a compiled event-locating integrator against the closed forms, without Python in
   the loop.
3. CVODE (``sundials4py``, the official SUNDIALS bindings), Adams with a dense Newton solver,
   restarted at every event with the same Filippov mode logic as the careful SciPy peer of
   part A: root functions ``x1`` and ``x2 - line`` (the sliding line of the side), the sliding
   field ``(x2, 0)`` on the line; ``rtol = 1e-10`` and ``1e-13``. The right-hand side and root
   functions are Python callables: sundials4py takes Python callables only (no compiled
   function pointer), so each evaluation crosses into Python.
4. PathSim, a block-diagram simulator: two integrators, gains, sums and two ``Comparator``
   blocks (``sgn(x1)`` and ``sgn(sigma)``, each with its zero-crossing event), as one would draw
   it in Simulink. Run with its defaults (SSPRK22, ``dt = 0.01``, event tolerance 1e-4) and
   adaptive (RKDP54, ``rtol = 1e-10``, event tolerance 1e-10) under a wall-clock budget: the
   adaptive run chatters on the sliding line (the comparator on ``sigma`` fires at every step)
   and its row says how far it got. Event error: its ``x1`` crossings against the reference's
   (slide end and switches) by index.
5. NOSNOC (``nosnoc``, FESD with Stewart's reformulation, IPOPT through CasADi): the closed loop
   as a Filippov system with switching functions ``c = (x1, x2 + beta, x2 - beta)`` and one
   vector field ``(x2, -b x2 + u + d)`` per sign region (six regions; ``u = -alpha`` where
   ``sigma = beta sgn(x1) + x2 > 0``, ``+alpha`` where ``sigma < 0``), simulated by
   ``NosnocSimLooper`` in ``n_sim`` steps of 2 finite elements (Radau IIA, 2 stages,
   ``comp_tol = 1e-9``) over ``[0, 2]`` and ``[0, 5]``. A solver failure is a step whose IPOPT
   status is not a success. Its events are the finite-element boundaries where the effective
   control ``sum(theta_i u_i)`` changes between ``-alpha`` (``sigma+``), ``+alpha`` (``sigma-``)
   and the sliding value in between, matched by index like the event peers of part A.
"""

from __future__ import annotations

import contextlib
import io
import math
import time
import warnings
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
from axis_case import ALPHA, AXIS, BETA, T_END, X0, B, D, Reference, compare

import cruise_smc as cs
from cruise_smc import robot

#: Wall-clock budget of the adaptive PathSim runs (seconds; ``quick`` divides it by 4).
PATHSIM_BUDGET_S = 40.0
#: NOSNOC: (horizon, simulation steps of 2 finite elements each).
NOSNOC_RUNS = ((2.0, (10, 20, 40)), (5.0, (50, 100, 200)))
NOSNOC_QUICK = ((2.0, (10,)), (5.0, (50,)))

Timer = Callable[..., tuple[float, Any]]
Log = Callable[[str], None]


@dataclass
class PeerRow:
    method: str
    t_end: float
    seconds: float
    events: str
    event_err: float | None
    final_err: float | None
    base: float | None  # cruise_smc.simulate on the same horizon in this run, seconds
    failures: str = "-"
    note: str = ""


def horizon_reference(ref: Reference, t_end: float) -> Reference:
    """The reference on ``[0, t_end]``: its events before ``t_end``, the state at ``t_end``."""
    if t_end == float(ref.t[-1]):
        return ref
    keep = int(np.count_nonzero(ref.t < t_end))
    end = cs.simulate(AXIS, X0, t_end).x[-1]
    return Reference(
        t=np.append(ref.t[:keep], t_end),
        x=np.vstack([ref.x[:keep], end]),
        kind=[*ref.kind[:keep], "end"],
        mode=[*ref.mode[:keep], "end"],
    )


def _sgn(v: float) -> float:
    return 1.0 if v > 0.0 else (-1.0 if v < 0.0 else 0.0)


def _row(name: str, t_end: float, secs: float, c: Any, base: float, note: str = "") -> PeerRow:
    note = "; ".join(x for x in (note, c.note) if x)
    return PeerRow(name, t_end, secs, str(c.n_events), c.event_err, c.final_err, base, "-", note)


def _skipped(name: str, t_end: float, base: float | None, why: str) -> PeerRow:
    return PeerRow(name, t_end, math.nan, "-", None, None, base, "-", f"not run: {why}")


# ----------------------------------------------------------------------------------------------
# 1-2. the engine and this project's DOP853 path
# ----------------------------------------------------------------------------------------------
def own_rows(
    refs: dict[float, Reference], bases: dict[float, float], best_time: Timer
) -> list[PeerRow]:
    rows: list[PeerRow] = []
    for t_end, ref in refs.items():
        tr = cs.simulate(AXIS, X0, t_end)
        c = compare(ref, tr.t, tr.x, tr.kind.tolist(), tr.mode.tolist())
        note = "" if t_end == T_END else f"its state at t = {t_end:g} is the reference's"
        rows.append(_row("cruise_smc.simulate (exact)", t_end, bases[t_end], c, bases[t_end], note))
    plant, axes, t_end = robot.TorsionalPlant(), [AXIS], T_END
    for rtol, atol in ((1e-10, 1e-12), (1e-13, 1e-15)):

        def run(r: float = rtol, a: float = atol) -> Any:
            return robot.simulate(plant, axes, [X0[0]], [X0[1]], t_end, rtol=r, atol=a, samples=2)

        secs, tr = best_time(run, 7, 10)
        x = np.column_stack([tr.event_q[:, 0], tr.event_dq[:, 0]])
        modes = [m[0] for m in tr.event_mode.tolist()]
        modes[-1] = "end"
        c = compare(refs[t_end], tr.event_t, x, tr.event_kind.tolist(), modes)
        rows.append(
            _row(
                f"cruise_smc.robot.simulate (DOP853 + root isolation, Rust), rtol {rtol:.0e}",
                t_end,
                secs,
                c,
                bases[t_end],
                f"TorsionalPlant(), {tr.steps} steps, status {tr.status}",
            )
        )
    return rows


# ----------------------------------------------------------------------------------------------
# 3. CVODE through sundials4py
# ----------------------------------------------------------------------------------------------
def build_cvode() -> Callable[[float, float, float], tuple[list[tuple[Any, ...]], int]] | str:
    """``run(t_end, rtol, atol) -> (events, steps)`` with CVODE, or why it is not available."""
    try:
        from sundials4py import core as sc
        from sundials4py import cvodes as cv
    except Exception as exc:  # not installable on this Python, or a broken wheel
        return (
            f"sundials4py does not import ({type(exc).__name__}: {exc}); its wheels are "
            "cp312-abi3 only (Requires-Python >= 3.12) and there is no sdist, so pip finds no "
            "matching distribution on older Pythons"
        )

    def run(t_end: float, rtol: float, atol: float) -> tuple[list[tuple[Any, ...]], int]:
        st = {"slide": 0.0, "u": 0.0, "line": 0.0}

        def rhs(_t: float, yv: Any, ydv: Any, _ud: Any) -> int:
            y, yd = sc.N_VGetArrayPointer(yv), sc.N_VGetArrayPointer(ydv)
            yd[0] = y[1]
            yd[1] = 0.0 if st["slide"] else -B * y[1] + st["u"] + D
            return 0

        def roots(_t: float, yv: Any, g: Any, _ud: Any) -> int:
            y = sc.N_VGetArrayPointer(yv)
            g[0] = y[0]
            g[1] = 1.0 if st["slide"] else y[1] - st["line"]
            return 0

        _, ctx = sc.SUNContext_Create(sc.SUN_COMM_NULL)
        y = sc.N_VNew_Serial(2, ctx)
        ya = sc.N_VGetArrayPointer(y)
        x1, x2, t = X0[0], X0[1], 0.0
        ya[0], ya[1] = x1, x2
        mem = cv.CVodeCreate(cv.CV_ADAMS, ctx)
        m = mem.get()
        a = sc.SUNDenseMatrix(2, 2, ctx)
        ls = sc.SUNLinSol_Dense(y, a, ctx)
        for flag in (
            cv.CVodeInit(m, rhs, 0.0, y),
            cv.CVodeSStolerances(m, rtol, atol),
            cv.CVodeSetLinearSolver(m, ls, a),
            cv.CVodeRootInit(m, 2, roots),
            cv.CVodeSetStopTime(m, t_end),
            cv.CVodeSetMaxNumSteps(m, 1_000_000),
            cv.CVodeSetNoInactiveRootWarn(m),
        ):
            if flag < 0:
                raise RuntimeError(f"CVODE setup failed: {cv.CVodeGetReturnFlagName(flag)}")
        mode = "sigma+" if BETA * _sgn(x1) + x2 > 0.0 else "sigma-"
        events: list[tuple[Any, ...]] = [(t, x1, x2, "start", mode)]
        found = np.zeros(2, dtype=np.int32)
        steps = 0
        while t < t_end:
            ya[0], ya[1] = x1, x2
            cv.CVodeReInit(m, t, y)
            side = _sgn(x1) if x1 != 0.0 else _sgn(x2)
            st["slide"] = 1.0 if mode.startswith("slide") else 0.0
            st["u"] = -ALPHA * (1.0 if mode == "sigma+" else -1.0) + D
            st["line"] = -side * BETA
            # Starting on the axis the root at t0 must not count: the next one is the return.
            axis_dir = _sgn(x2) if st["slide"] else (-side if x1 == 0.0 else 0.0)
            cv.CVodeSetRootDirection(m, [int(axis_dir), 0])
            flag, t = cv.CVode(m, t_end, y, cv.CV_NORMAL)
            steps += cv.CVodeGetNumSteps(m)[1]
            if flag < 0:
                raise RuntimeError(f"CVODE failed: {cv.CVodeGetReturnFlagName(flag)}")
            if flag != cv.CV_ROOT_RETURN:
                x1, x2 = float(ya[0]), float(ya[1])
                break
            cv.CVodeGetRootInfo(m, found)
            if st["slide"]:
                x1, kind, mode = 0.0, "slide_end", "sigma+" if x2 > 0.0 else "sigma-"
            elif found[0] != 0:
                x1, x2 = 0.0, float(ya[1])
                kind = "switch" if abs(x2) <= BETA else "axis"
                mode = "sigma+" if x2 > 0.0 else "sigma-"
            else:
                x1, x2, kind = float(ya[0]), st["line"], "slide_start"
                mode = "slide+" if x2 < 0.0 else "slide-"
            events.append((t, x1, x2, kind, mode))
        events.append((t_end, x1, x2, "end", "end"))
        return events, steps

    return run


def cvode_rows(
    refs: dict[float, Reference], bases: dict[float, float], best_time: Timer
) -> list[PeerRow]:
    run = build_cvode()
    name = "CVODE (sundials4py) Adams + roots + Filippov, Python RHS"
    t_end = 5.0
    if isinstance(run, str):
        return [_skipped(name, t_end, bases[t_end], run)]
    rows = []
    for rtol, atol in ((1e-10, 1e-12), (1e-13, 1e-15)):
        secs, (ev, steps) = best_time(lambda r=rtol, a=atol: run(t_end, r, a), 5)
        t = np.array([v[0] for v in ev])
        x = np.array([[v[1], v[2]] for v in ev])
        c = compare(refs[t_end], t, x, [v[3] for v in ev], [v[4] for v in ev])
        note = f"{steps} steps; RHS and roots are Python callables (no compiled RHS)"
        rows.append(_row(f"{name}, rtol {rtol:.0e}", t_end, secs, c, bases[t_end], note))
    return rows


# ----------------------------------------------------------------------------------------------
# 4. PathSim
# ----------------------------------------------------------------------------------------------
def pathsim_run(t_end: float, adaptive_tol: float | None, budget: float) -> dict[str, Any]:
    """One PathSim run of the block diagram; stops at ``t_end`` or after ``budget`` seconds."""
    from pathsim import Connection, Simulation
    from pathsim.blocks import Adder, Amplifier, Comparator, Integrator
    from pathsim.solvers import RKDP54

    ev_tol = 1e-4 if adaptive_tol is None else adaptive_tol
    i2, i1 = Integrator(X0[1]), Integrator(X0[0])
    sgn_x1, sgn_sigma = Comparator(0.0, tolerance=ev_tol), Comparator(0.0, tolerance=ev_tol)
    g_beta, g_alpha, g_b = Amplifier(BETA), Amplifier(-ALPHA), Amplifier(-B)
    sigma, accel = Adder(), Adder()
    blocks = [i2, i1, sgn_x1, g_beta, sigma, sgn_sigma, g_alpha, g_b, accel]
    conns = [
        Connection(i2, i1, sigma[1], g_b),
        Connection(i1, sgn_x1),
        Connection(sgn_x1, g_beta),
        Connection(g_beta, sigma[0]),
        Connection(sigma, sgn_sigma),
        Connection(sgn_sigma, g_alpha),
        Connection(g_alpha, accel[0]),
        Connection(g_b, accel[1]),
        Connection(accel, i2),
    ]
    if adaptive_tol is None:
        sim = Simulation(blocks, conns, log=False)
    else:
        tols = {"tolerance_lte_rel": adaptive_tol, "tolerance_lte_abs": adaptive_tol * 1e-2}
        sim = Simulation(blocks, conns, Solver=RKDP54, log=False, **tols)
    t0 = time.perf_counter()
    stopped = False
    for _ in sim.run_streaming(t_end, tickrate=4):
        if time.perf_counter() - t0 > budget:
            sim.stop()
            stopped = True
    secs = time.perf_counter() - t0
    x = np.array([float(i1.outputs[0]), float(i2.outputs[0])])
    return {
        "seconds": secs,
        "t": float(sim.time),
        "x": x,
        "x1_events": np.array(list(sgn_x1.events[0]), dtype=float),  # the resolved times
        "sigma_events": len(sgn_sigma.events[0]),
        "stopped": stopped,
    }


def pathsim_rows(
    refs: dict[float, Reference], bases: dict[float, float], quick: bool, log: Log
) -> list[PeerRow]:
    t_end = 5.0
    name = "PathSim block diagram + Comparator zero crossings"
    try:
        import pathsim
    except Exception as exc:
        return [_skipped(name, t_end, bases[t_end], f"{type(exc).__name__}: {exc}")]
    ref = refs[t_end]
    ref_x1 = ref.t[[i for i, k in enumerate(ref.kind) if k in ("switch", "slide_end")]]
    budget = PATHSIM_BUDGET_S / (4.0 if quick else 1.0)
    rows = []
    for label, tol in (("defaults: SSPRK22, dt 1e-2, event tol 1e-4", None), ("RKDP54", 1e-10)):
        if tol is not None:
            label = f"RKDP54 adaptive, rtol {tol:.0e}, event tol {tol:.0e}"
        runs = [pathsim_run(t_end, tol, budget) for _ in range(3 if tol is None else 1)]
        r = min(runs, key=lambda v: v["seconds"])
        n = min(len(r["x1_events"]), len(ref_x1))
        ev_err = float(np.abs(r["x1_events"][:n] - ref_x1[:n]).max()) if n else None
        reached = r["t"] >= t_end - 1e-9
        final = float(np.abs(r["x"] - ref.x[-1]).max()) if reached else None
        note = (
            f"x1 crossings vs the reference's {len(ref_x1)} (slide end + switches) by index; "
            f"pathsim {pathsim.__version__}"
        )
        if not reached:
            note = (
                f"STALLED: reached t = {r['t']:.6g} s of {t_end:g} in the {budget:g} s budget "
                f"(the sliding line starts at t = {ref.t[1]:.6g}); " + note
            )
        events = f"{len(r['x1_events'])} x1 + {r['sigma_events']} sigma crossings"
        rows.append(
            PeerRow(
                f"{name}, {label}",
                t_end,
                r["seconds"] if reached else math.nan,
                events,
                ev_err,
                final,
                bases[t_end],
                "-",
                note,
            )
        )
        log(f"  PathSim {label}: {r['seconds']:.3g} s, t = {r['t']:.6g}")
    return rows


# ----------------------------------------------------------------------------------------------
# 5. NOSNOC
# ----------------------------------------------------------------------------------------------
#: Sign patterns of ``(x1, x2 + beta, x2 - beta)`` of the six nonempty regions, and u there.
NOSNOC_S = np.array([[1, 1, 1], [1, 1, -1], [1, -1, -1], [-1, 1, 1], [-1, 1, -1], [-1, -1, -1]])
NOSNOC_U = np.array([-ALPHA, -ALPHA, ALPHA, -ALPHA, ALPHA, ALPHA])


def nosnoc_events(
    t_grid: np.ndarray, xs: np.ndarray, theta: np.ndarray
) -> tuple[np.ndarray, np.ndarray, list[str], list[str]]:
    """Events at the finite-element boundaries where the effective control changes mode."""

    def mode_of(k: int) -> str:
        u = float(theta[k] @ NOSNOC_U)
        if u <= -0.9 * ALPHA:
            return "sigma+"
        if u >= 0.9 * ALPHA:
            return "sigma-"
        # the side over the element (its end lies on the axis when the slide ends there)
        return "slide+" if xs[k, 0] + xs[k + 1, 0] > 0.0 else "slide-"

    modes = [mode_of(k) for k in range(theta.shape[0])]
    t, x, kind, mode = [float(t_grid[0])], [xs[0]], ["start"], [modes[0]]
    for k in range(1, len(modes)):
        if modes[k] == modes[k - 1]:
            continue
        if modes[k].startswith("slide"):
            what = "slide_start"
        elif modes[k - 1].startswith("slide"):
            what = "slide_end"
        else:
            what = "switch" if abs(xs[k, 1]) <= BETA else "axis"
        t.append(float(t_grid[k]))
        x.append(xs[k])
        kind.append(what)
        mode.append(modes[k])
    t.append(float(t_grid[-1]))
    x.append(xs[-1])
    kind.append("end")
    mode.append("end")
    return np.array(t), np.array(x), kind, mode


def nosnoc_rows(
    refs: dict[float, Reference], bases: dict[float, float], quick: bool, log: Log
) -> list[PeerRow]:
    name = "NOSNOC FESD Stewart (IPOPT via CasADi)"
    try:
        import casadi as ca

        with warnings.catch_warnings():  # nosnoc sets simplefilter("always") on import
            import nosnoc
    except Exception as exc:
        return [_skipped(name, 5.0, bases[5.0], f"{type(exc).__name__}: {exc}")]
    x = ca.SX.sym("x", 2)
    c = [ca.vertcat(x[0], x[1] + BETA, x[1] - BETA)]
    f = [ca.horzcat(*[ca.vertcat(x[1], -B * x[1] + float(u) + D) for u in NOSNOC_U])]
    model = nosnoc.NosnocModel(x=x, F=f, S=[NOSNOC_S], c=c, x0=np.array(X0))
    rows = []
    for t_end, n_sims in NOSNOC_QUICK if quick else NOSNOC_RUNS:
        for n_sim in n_sims:
            opts = nosnoc.NosnocOpts()
            opts.use_fesd = True
            opts.irk_scheme = nosnoc.IrkSchemes.RADAU_IIA
            opts.n_s = 2
            opts.N_finite_elements = 2
            opts.comp_tol = 1e-9
            opts.print_level = 0
            opts.terminal_time = t_end / n_sim
            out = io.StringIO()
            with warnings.catch_warnings(), contextlib.redirect_stdout(out):
                warnings.simplefilter("ignore")
                t0 = time.perf_counter()
                solver = nosnoc.NosnocSolver(opts, model)
                looper = nosnoc.NosnocSimLooper(solver, np.array(X0), n_sim, print_level=0)
                t1 = time.perf_counter()
                looper.run()
                secs = time.perf_counter() - t1
            res = looper.get_results()
            statuses = [s.name for s in res["status"]]
            fails = sum(s != "SUCCESS" for s in statuses)
            theta = np.array([np.ravel(v) for v in nosnoc.flatten_layer(res["theta_sim"], 0)])
            t, xs, kind, mode = nosnoc_events(res["t_grid"], np.array(res["X_sim"]), theta)
            cmp = compare(refs[t_end], t, xs, kind, mode)
            note = (
                f"{n_sim} steps x 2 finite elements, {secs / n_sim:.3g} s per step, NLP built "
                f"in {t1 - t0:.2f} s (excluded), IPOPT CPU {float(np.sum(res['cpu_nlp'])):.2f} s"
            )
            row = _row(f"{name}, N = {2 * n_sim}", t_end, secs, cmp, bases[t_end], note)
            row.failures = f"{fails}/{n_sim} steps"
            rows.append(row)
            log(f"  NOSNOC [0, {t_end:g}] N = {2 * n_sim}: {secs:.3g} s, {fails} failed steps")
    return rows


# ----------------------------------------------------------------------------------------------
# all of part C
# ----------------------------------------------------------------------------------------------
def run_peers(ref: Any, best_time: Timer, quick: bool, log: Log) -> list[PeerRow]:
    """Every row of part C, in the order of the module docstring."""
    refs = {t_end: horizon_reference(ref, t_end) for t_end in (2.0, 5.0)}
    bases = {
        t_end: best_time(lambda t=t_end: cs.simulate(AXIS, X0, t), 7, 300)[0] for t_end in refs
    }
    log("C. event-locating peers ...")
    rows = own_rows(refs, bases, best_time)
    rows += cvode_rows(refs, bases, best_time)
    rows += pathsim_rows(refs, bases, quick, log)
    rows += nosnoc_rows(refs, bases, quick, log)
    return rows

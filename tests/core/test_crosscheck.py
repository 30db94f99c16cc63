"""Independent cross-check of the exact engine against SciPy (SPEC §2-§4).

The reference below integrates the closed loop with ``scipy.integrate.solve_ivp`` (DOP853,
rtol = atol = 1e-12), restarted at every event. It has its own event functions (``x1 = xd``,
and ``x2 - xd' = -+beta`` toward the sliding line in the current quadrant), its own Filippov
treatment of the sliding lines (``e2`` held at ``-+beta``, ``e1`` moving toward 0 at speed beta)
and its own mode logic written from SPEC §2; the engine is never asked which mode comes next.
Tracking is integrated in absolute coordinates with the full tracking law of Corollary 7, so it
also checks the engine's reduction to error coordinates.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.optimize import brentq

import cruise_smc as cs

RTOL = ATOL = 1e-12
#: Agreement demanded between the engine and the integrator (event times and states).
TOL = 1e-8

ScalarFn = Callable[[float], float]


def sgn(v: float) -> int:
    return int(v > 0) - int(v < 0)


@dataclass(frozen=True)
class Ref:
    """``xd``, ``xd'``, ``xd''`` as scalar functions of t."""

    pos: ScalarFn
    vel: ScalarFn
    acc: ScalarFn


def constant_ref(target: float) -> Ref:
    return Ref(lambda t: target, lambda t: 0.0, lambda t: 0.0)


COSINE = Ref(lambda t: float(np.cos(t)), lambda t: float(-np.sin(t)), lambda t: float(-np.cos(t)))


@dataclass
class Segment:
    """One piece of the reference solution on ``[t0, t1]`` in a fixed mode."""

    t0: float
    t1: float
    mode: str
    state: Callable[[float], np.ndarray]  # absolute (x1, x2)


@dataclass
class RefRun:
    events: list[tuple[float, np.ndarray, str, str]]  # (t, absolute x, kind, mode after)
    segments: list[Segment]


def start_mode(e1: float, e2: float, beta: float) -> str:
    """Mode at an initial error state, from the conventions of SPEC §2."""
    if e1 == 0.0 and e2 == 0.0:
        return "rest"
    if e1 != 0.0 and e2 == -beta * sgn(e1):
        return "slide+" if e1 > 0 else "slide-"
    if e1 == 0.0:
        return "sigma+" if e2 > 0 else "sigma-"
    return "sigma+" if beta * sgn(e1) + e2 > 0 else "sigma-"


def reference_run(
    b: float,
    alpha: float,
    beta: float,
    d: float,
    x0: tuple[float, float],
    t_end: float,
    ref: Ref,
    max_events: int = 60,
) -> RefRun:
    """The closed loop by solve_ivp restarted at every event, in absolute coordinates."""
    t = 0.0
    x = np.array(x0, dtype=float)
    err = lambda tt, y: (y[0] - ref.pos(tt), y[1] - ref.vel(tt))  # noqa: E731
    mode = start_mode(*err(t, x), beta)
    events: list[tuple[float, np.ndarray, str, str]] = [(t, x.copy(), "start", mode)]
    segments: list[Segment] = []
    while len(events) <= max_events:
        e1, e2 = err(t, x)
        if mode == "rest":
            seg = Segment(t, t_end, mode, lambda tt: np.array([ref.pos(tt), ref.vel(tt)]))
            segments.append(seg)
            events.append((t_end, seg.state(t_end), "end", "end"))
            break
        if mode in ("slide+", "slide-"):
            side = 1.0 if mode == "slide+" else -1.0
            t1 = t + abs(e1) / beta

            def on_line(tt, t0=t, e1k=e1, e2k=e2, side=side):
                return np.array([ref.pos(tt) + e1k - side * beta * (tt - t0), ref.vel(tt) + e2k])

            if t1 >= t_end:
                segments.append(Segment(t, t_end, mode, on_line))
                events.append((t_end, on_line(t_end), "end", "end"))
                break
            segments.append(Segment(t, t1, mode, on_line))
            t, x = t1, np.array([ref.pos(t1), ref.vel(t1) + e2])
            mode = "sigma-" if mode == "slide+" else "sigma+"
            events.append((t, x.copy(), "slide_end", mode))
            continue
        # Free motion with u = -alpha*s + b xd' + xd'' (Corollary 7).
        s = 1.0 if mode == "sigma+" else -1.0
        side = float(sgn(e1) if e1 != 0.0 else sgn(e2))
        v_star = -side * beta  # the sliding line of the quadrant the state moves in

        def rhs(tt, y, s=s):
            u = -alpha * s + b * ref.vel(tt) + ref.acc(tt)
            return [y[1], -b * y[1] + u + d]

        def hit_axis(tt, y):
            return y[0] - ref.pos(tt)

        def hit_line(tt, y, v_star=v_star):
            return y[1] - ref.vel(tt) - v_star

        hit_axis.terminal = True
        hit_axis.direction = -side  # x1 has at most one extremum: it returns from `side`
        hit_line.terminal = True
        hit_line.direction = 1.0 if e2 < v_star else -1.0
        sol = solve_ivp(
            rhs,
            (t, t_end),
            x,
            method="DOP853",
            rtol=RTOL,
            atol=ATOL,
            events=[hit_axis, hit_line],
            dense_output=True,
        )
        assert sol.success, sol.message
        dense = sol.sol
        te = float(sol.t[-1])
        segments.append(Segment(t, te, mode, lambda tt, f=dense: f(tt)))
        if sol.status == 0:
            events.append((t_end, sol.y[:, -1].copy(), "end", "end"))
            break
        crossed, reached = sol.t_events[0].size > 0, sol.t_events[1].size > 0
        assert crossed != reached, "simultaneous events: choose another test case"
        ye = sol.y_events[0][0] if crossed else sol.y_events[1][0]
        t = te
        if crossed:
            x = np.array([ref.pos(t), ye[1]])  # e1 = 0 exactly
            e2c = ye[1] - ref.vel(t)
            if abs(e2c) <= beta:
                kind, mode = "switch", ("sigma+" if e2c > 0 else "sigma-")
            else:
                kind = "axis"  # |x2| > beta: sign(sigma) = sign(x2) on both sides
        else:
            x = np.array([ye[0], ref.vel(t) + v_star])  # on the sliding line exactly
            kind, mode = "slide_start", ("slide+" if side > 0 else "slide-")
        events.append((t, x.copy(), kind, mode))
    return RefRun(events, segments)


def ref_state(run: RefRun, times: np.ndarray) -> np.ndarray:
    out = np.empty((len(times), 2))
    for i, tt in enumerate(times):
        seg = next(sg for sg in run.segments if sg.t0 <= tt <= sg.t1)
        out[i] = seg.state(tt)
    return out


def ref_mode(run: RefRun, tt: float) -> str:
    return next(sg.mode for sg in run.segments if sg.t0 <= tt <= sg.t1)


def close(a, b, tol=TOL) -> bool:
    a, b = np.asarray(a, float), np.asarray(b, float)
    return bool(np.all(np.abs(a - b) <= tol * np.maximum(1.0, np.abs(b))))


TORSIONAL = (0.05 / 0.0206, 0.1 / 0.0206, 1.0, 0.0)
DISTURBED = (2.0, 5.0, 1.0, 0.7)

CASES = {
    # name: (params, x0, t_end, target)
    "torsional": (TORSIONAL, (0.5, 1.5), 3.0, 0.0),
    "torsional_fig8": (TORSIONAL, (-2.0, -1.5), 3.0, 0.0),
    "disturbed": (DISTURBED, (0.5, 1.5), 3.5, 0.0),
    "disturbed_negative_d": ((2.0, 5.0, 1.0, -0.9), (2.0, -3.0), 4.0, 0.0),
    "axis_crossing": (DISTURBED, (-0.1, 2.5), 3.0, 0.0),
    "axis_crossing_torsional": (TORSIONAL, (0.05, -3.0), 3.0, 0.0),
    "target": (TORSIONAL, (-1.0, 0.3), 3.5, 1.2),
    "target_disturbed": ((1.3, 1.0, 0.5, 0.2), (0.0, 0.0), 6.0, 1.2),
    "start_on_line": (DISTURBED, (0.8, -1.0), 3.0, 0.0),
    "start_at_corner": (DISTURBED, (0.0, 1.0), 3.0, 0.0),
    "start_in_G": (TORSIONAL, (0.3, 0.2), 2.0, 0.0),
    "tracking_rest": (TORSIONAL, (0.0, 0.0), 4.0, "cosine"),
    "tracking": (TORSIONAL, (0.5, 1.5), 3.0, "cosine"),
}


def run_both(name: str):
    params, x0, t_end, target = CASES[name]
    axis = cs.Axis(*params)
    if target == "cosine":
        tr = cs.simulate(axis, x0, t_end, target=cs.Reference.cosine())
        ref = COSINE
    else:
        tr = cs.simulate(axis, x0, t_end, target=target)
        ref = constant_ref(target)
    run = reference_run(*params, x0, t_end, ref)
    return axis, tr, run, ref, t_end


@pytest.fixture(scope="module", params=sorted(CASES))
def case(request):
    return run_both(request.param)


def test_events_match_integrator(case):
    _, tr, run, _, t_end = case
    kinds = [ev[2] for ev in run.events]
    modes = [ev[3] for ev in run.events]
    assert tr.kind.tolist() == kinds
    assert tr.mode.tolist() == modes
    assert tr.status == "end"
    assert tr.t[-1] == t_end
    assert len(tr.t) >= 3
    t_ref = np.array([ev[0] for ev in run.events])
    x_ref = np.array([ev[1] for ev in run.events])
    assert np.max(np.abs(tr.t - t_ref)) <= TOL
    assert close(tr.x, x_ref), np.max(np.abs(tr.x - x_ref))


def test_dense_state_matches_integrator(case):
    _, tr, run, ref, t_end = case
    times = np.sort(np.random.default_rng(12345).uniform(0.0, t_end, 50))
    got = tr.sample(times)
    want = ref_state(run, times)
    assert close(got, want), np.max(np.abs(got - want))
    # Error coordinates and the Lyapunov function follow from the same states.
    e = want - np.column_stack([[ref.pos(t) for t in times], [ref.vel(t) for t in times]])
    a = tr.axis
    v_want = 0.5 * e[:, 1] ** 2 + a.alpha * np.abs(e[:, 0]) - a.d * e[:, 0]
    assert close(tr.lyapunov(times), v_want)


def test_control_matches_the_mode_of_the_integrator(case):
    axis, tr, run, ref, t_end = case
    rng = np.random.default_rng(777)
    # Random times plus the middle of every segment of the reference (so each slide is seen).
    mids = [0.5 * (sg.t0 + sg.t1) for sg in run.segments]
    times = np.sort(np.concatenate([rng.uniform(0.0, t_end, 60), mids]))
    # Away from events (the control jumps there).
    gap = np.min(np.abs(times[:, None] - tr.t[None, :]), axis=1)
    times = times[gap > 1e-6]
    got = tr.control(times)
    states = ref_state(run, times)
    n_slide = 0
    for tt, x, u in zip(times, states, got, strict=True):
        mode = ref_mode(run, tt)
        feedforward = axis.b * ref.vel(tt) + ref.acc(tt)
        if mode in ("sigma+", "sigma-"):
            want = -axis.alpha * (1.0 if mode == "sigma+" else -1.0)
        else:
            e2 = x[1] - ref.vel(tt)
            assert abs(abs(e2) - axis.beta) <= 1e-12 * axis.beta
            want = axis.b * e2 - axis.d  # equivalent control on the sliding line
            n_slide += 1
        assert abs(u - (want + feedforward)) <= 1e-12 * (axis.alpha + abs(feedforward))
    if any(sg.mode in ("slide+", "slide-") for sg in run.segments):
        assert n_slide > 0


def settle_reference(params, x0, tol, horizon):
    """First instant where V_d <= (alpha - |d|) tol along the integrator's solution."""
    b, alpha, beta, d = params
    run = reference_run(b, alpha, beta, d, x0, horizon, constant_ref(0.0), max_events=200)
    thr = (alpha - abs(d)) * tol

    def vd(tt):
        x = ref_state(run, np.array([tt]))[0]
        return 0.5 * x[1] ** 2 + alpha * abs(x[0]) - d * x[0] - thr

    for seg in run.segments:
        if vd(seg.t1) <= 0.0:
            if vd(seg.t0) <= 0.0:
                return seg.t0, ref_state(run, np.array([seg.t0]))[0]
            ts = brentq(vd, seg.t0, seg.t1, xtol=1e-15, rtol=4 * np.finfo(float).eps)
            return ts, ref_state(run, np.array([ts]))[0]
    raise AssertionError("the reference did not settle within its horizon")


@pytest.mark.parametrize(
    ("params", "x0", "tol"),
    [
        (TORSIONAL, (0.5, 1.5), 0.02),
        (TORSIONAL, (-2.0, 1.5), 0.005),
        (DISTURBED, (0.5, 1.5), 0.01),
        (DISTURBED, (-0.1, 2.5), 0.2),  # settles during the slide
    ],
)
def test_settling_instant_matches_integrator(params, x0, tol):
    tr = cs.simulate(cs.Axis(*params), x0, None, settle_tol=tol)
    assert tr.status == "settled"
    ts, xs = settle_reference(params, x0, tol, horizon=8.0)
    assert abs(tr.t[-1] - ts) <= TOL
    assert close(tr.x[-1], xs)
    # Events before settling are those of the integrator too.
    run = reference_run(*params, x0, float(tr.t[-1]), constant_ref(0.0))
    assert tr.kind[:-1].tolist() == [ev[2] for ev in run.events[:-1]]

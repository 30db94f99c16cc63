"""Property-based fuzzing of ``cruise_smc.simulate`` (SPEC §2-§4, §6).

Valid runs are drawn over the whole admissible parameter range (Theorem 5 with a relative
margin down to 1e-6) from generic and degenerate initial states, with bounded horizons or a
settling tolerance and a bounded ``max_events`` (the number of events grows like
``exp(b t/3)/v0``, so an unbounded run near the origin would be astronomically long). Every
run must satisfy the conventions of SPEC §2 and the analytic facts of SPEC §4. Invalid inputs
must raise the documented exception, with a message naming the argument.
"""

from __future__ import annotations

import json
import math
import re
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

import cruise_smc as cs

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from errtools import raises_named, refused

TERMINAL = ["end", "settled", "max_events"]
FREE = ["sigma+", "sigma-"]
SLIDE = ["slide+", "slide-"]
EPS = float(np.finfo(float).eps)
#: Absolute floor for comparisons of tiny positive quantities (subnormal states).
TINY = 1e-300
#: Relative tolerance of the gamma+- invariants (SPEC §4) against the size of their terms.
GAMMA_RTOL = 1e-9


def fuzz(n: int) -> settings:
    """Hypothesis settings of a fuzz test with ``n`` examples (no deadline: runs vary a lot)."""
    return settings(max_examples=n, deadline=None, suppress_health_check=[HealthCheck.too_slow])


# -- strategies ------------------------------------------------------------------------------


@st.composite
def axes(draw: st.DrawFn) -> cs.Axis:
    """Valid parameters: ``alpha = (b beta + |d|)(1 + m)``, m log-uniform in [1e-6, 10]."""
    b = draw(st.floats(0.05, 20.0))
    beta = draw(st.floats(0.01, 10.0))
    d = draw(st.one_of(st.just(0.0), st.floats(-5.0, 5.0)))
    margin = 10.0 ** draw(st.floats(-6.0, 1.0))
    return cs.Axis(b, (b * beta + abs(d)) * (1.0 + margin), beta, d)


SMALL = st.floats(-1e-9, 1e-9)
STATE_KINDS = [
    "generic",
    "in_G",
    "near_origin",
    "origin",
    "near_line",
    "on_line",
    "x2_axis",
    "near_x2_axis",
    "corner",
    "near_corner",
    "toward_axis",
]


def error_state(draw: st.DrawFn, label: str, b: float, beta: float) -> tuple[float, float]:
    """An initial state in error coordinates of the family ``label``.

    Positions are in units of 1 or of ``beta/b`` (a slide of ``|x1|/beta`` then lasts a few
    time constants ``1/b``, so the horizons of ``runs`` see the oscillation phase too).
    """
    unit = draw(st.sampled_from([1.0, beta / b]))
    x1 = unit * draw(st.floats(-10.0, 10.0).filter(lambda v: v != 0.0))
    side = 1.0 if x1 > 0 else -1.0
    sign = draw(st.sampled_from([-1.0, 1.0]))
    if label == "generic":
        return x1, beta * draw(st.floats(-20.0, 20.0))
    if label == "in_G":
        return x1, beta * draw(st.floats(-1.0, 1.0))
    if label == "near_origin":
        return draw(SMALL), draw(SMALL)
    if label == "origin":
        return draw(st.sampled_from([0.0, -0.0])), draw(st.sampled_from([0.0, -0.0]))
    if label == "near_line":  # within 1e-9 of the sliding line of x1's half-plane
        return x1, -side * beta + draw(SMALL)
    if label == "on_line":
        return x1, -side * beta
    if label == "x2_axis":
        return 0.0, beta * draw(st.floats(-20.0, 20.0).filter(lambda v: v != 0.0))
    if label == "near_x2_axis":
        return draw(SMALL), beta * draw(st.floats(-20.0, 20.0))
    if label == "corner":
        return 0.0, sign * beta
    if label == "toward_axis":  # fast toward the x2-axis outside G: `axis` crossings
        return side * unit * draw(st.floats(1e-6, 1.0)), -side * beta * draw(st.floats(1.0, 20.0))
    assert label == "near_corner"
    return draw(SMALL), sign * beta + draw(SMALL)


@st.composite
def runs(draw: st.DrawFn, labels: list[str] = STATE_KINDS) -> dict:
    axis = draw(axes())
    label = draw(st.sampled_from(labels))
    e1, e2 = error_state(draw, label, axis.b, axis.beta)
    target = draw(st.one_of(st.just(0.0), st.just(0.0), st.floats(-100.0, 100.0)))
    stop = draw(st.sampled_from(["t_end", "settle", "both"]))
    t_end = settle_tol = None
    if stop in ("t_end", "both"):
        zero = draw(st.sampled_from([False] * 19 + [True]))  # a zero horizon now and then
        t_end = 0.0 if zero else draw(st.floats(0.05, 1.0)) * 10.0 / axis.b
    if stop in ("settle", "both"):
        settle_tol = 10.0 ** draw(st.floats(-12.0, -1.0))
    max_events = draw(st.sampled_from([20_000] * 2 + [2_000] * 4 + [100, 0, 1, 2, 3, 5, 8, 13]))
    return {
        "axis": axis,
        "label": label,
        "x0": np.array([target + e1, e2]) if target != 0.0 else np.array([e1, e2]),
        "target": target,
        "t_end": t_end,
        "settle_tol": settle_tol,
        "max_events": max_events,
    }


# -- invariants ------------------------------------------------------------------------------


def expected_start_mode(e1: float, e2: float, beta: float) -> str:
    """The mode at t = 0 by the conventions of SPEC §2."""
    if e1 == 0.0:
        return "rest" if e2 == 0.0 else ("sigma+" if e2 > 0 else "sigma-")
    side = 1.0 if e1 > 0 else -1.0
    if e2 == -side * beta:
        return "slide+" if side > 0 else "slide-"
    return "sigma+" if side * beta + e2 > 0 else "sigma-"


def lyapunov_formula(axis: cs.Axis, e: np.ndarray) -> np.ndarray:
    return 0.5 * e[:, 1] ** 2 + axis.alpha * np.abs(e[:, 0]) - axis.d * e[:, 0]


def lyapunov_terms(axis: cs.Axis, e: np.ndarray) -> np.ndarray:
    """Size of the terms of V_d, the scale of its rounding error: ``alpha|e1| - d e1`` cancels
    down to ``(alpha - |d|)|e1|`` when ``|d|`` is close to ``alpha``."""
    return 0.5 * e[:, 1] ** 2 + (axis.alpha + abs(axis.d)) * np.abs(e[:, 0]) + TINY


def lyapunov_slack(
    axis: cs.Axis, t: np.ndarray, e: np.ndarray, times: np.ndarray, e_at: np.ndarray
) -> np.ndarray:
    """Rounding bound of V_d at states ``e_at`` (at ``times``) of the run ``(t, e)``.

    Relative 1e-12 of V_d's own terms, plus a few ulps of the state the segment started from:
    a state is computed from its segment's start (``x1 = x1k - beta tau`` on a slide cancels
    down from ``|x1k|``; ``x2`` carries an error ~ eps |c|, ``|c| <= (alpha + |d|)/b``).
    """
    b, alpha, _, d = axis.params
    k = (alpha + abs(d)) / b
    seg = np.clip(np.searchsorted(t, times, side="right") - 1, 0, len(t) - 2)
    start = lyapunov_terms(axis, e[seg]) + np.abs(e[seg, 1]) * k
    return 1e-12 * lyapunov_terms(axis, e_at) + 8.0 * EPS * (start + np.abs(e_at[:, 1]) * k)


def assert_non_increasing(v: np.ndarray, slack: np.ndarray, what: str) -> None:
    """``v`` never rises by more than its rounding bound ``slack``."""
    rise = v[1:] - v[:-1]
    slack = np.maximum(slack[1:], slack[:-1])
    bad = np.flatnonzero(rise > slack)
    assert bad.size == 0, f"{what} increases at {bad[:5]}: {v[bad[:5]]} -> {v[bad[:5] + 1]}"


def gamma(axis: cs.Axis, e: np.ndarray, s: float) -> tuple[np.ndarray, np.ndarray]:
    """``gamma+`` (s = +1) or ``gamma-`` (s = -1) of SPEC §4, disturbed form, and the size of
    its terms (the scale of its rounding error)."""
    b, alpha, beta, d = axis.params
    x1, x2 = e[:, 0], e[:, 1]
    if s > 0:
        a = alpha - d
        arg = (b * x2 + a) / (b * beta + a)
    else:
        a = alpha + d
        arg = (-b * x2 + a) / (b * beta + a)
    assert np.all(arg > 0.0), f"the state left the region of its mode: log argument {arg}"
    log = a * np.log(arg)
    g = b * (b * x1 + x2 - s * beta) - s * log
    scale = np.abs(b * b * x1) + np.abs(b * x2) + b * beta + np.abs(log)
    return g, scale


def check_run(tr: cs.Trajectory, r: dict) -> None:
    axis, target, t_end, tol, max_events = (
        r["axis"],
        r["target"],
        r["t_end"],
        r["settle_tol"],
        r["max_events"],
    )
    b, alpha, beta, d = axis.params
    t, e, kind, mode = tr.t, tr.e, tr.kind, tr.mode
    n = len(t)
    assert t.shape == (n,) and e.shape == (n, 2) and tr.x.shape == (n, 2)
    assert kind.shape == (n,) and mode.shape == (n,)
    assert n >= 2
    assert np.all(np.isfinite(t)) and np.all(np.isfinite(e))

    # Start (SPEC §2): t = 0, the initial error state, the conventional mode.
    e0 = r["x0"] - np.array([target, 0.0])
    assert t[0] == 0.0 and kind[0] == "start"
    assert e[0, 0] == e0[0] and e[0, 1] == e0[1]
    assert mode[0] == expected_start_mode(float(e0[0]), float(e0[1]), beta)
    np.testing.assert_array_equal(tr.x, e + np.array([target, 0.0]))

    # Exactly one terminal event, last, equal to the status; no terminal mode before it.
    is_term = np.isin(kind, TERMINAL)
    assert is_term.sum() == 1 and is_term[-1]
    assert tr.status == kind[-1] == mode[-1]
    assert not np.isin(mode[:-1], TERMINAL).any()
    assert np.all(np.diff(t) >= 0.0)
    if t_end is not None:
        assert t[-1] <= t_end
    count = n - 2  # events after the start, the terminal one excluded
    assert count <= max_events

    prev = mode[:-1]  # mode before event i + 1
    nxt = kind[1:]
    # After switch, axis and slide_end, e1 is exactly 0.
    zero = np.isin(kind, ["switch", "axis", "slide_end"])
    assert np.all(e[zero, 0] == 0.0)
    # slide_start: exactly on the sliding line of its half-plane, reached from a free mode.
    ss = np.flatnonzero(kind == "slide_start")
    assert np.all(np.abs(e[ss, 1]) == beta)
    assert np.all(e[ss, 1] == np.where(e[ss, 0] > 0, -beta, beta))
    assert np.all((mode[ss] == "slide+") == (e[ss, 0] > 0))
    assert np.all(np.isin(mode[ss], SLIDE)) and np.all(e[ss, 0] != 0.0)
    assert np.all(np.isin(prev[ss - 1], FREE))
    # switch: inside Sigma00, then the mode of sign(x2) (SPEC §2).
    sw = np.flatnonzero(kind == "switch")
    assert np.all(np.abs(e[sw, 1]) <= beta)
    want = np.where(e[sw, 1] > 0, "sigma+", np.where(e[sw, 1] < 0, "sigma-", "rest"))
    assert np.all(mode[sw] == want)
    # ... and u changes sign there (that is what a switch is, SPEC §2).
    assert np.all((mode[sw] != prev[sw - 1]) | (mode[sw] == "rest")), "switch without sign change"
    assert np.all(np.isin(prev[sw - 1], FREE))
    # axis: |x2| > beta (up to rounding) and u unchanged.
    ax = np.flatnonzero(kind == "axis")
    assert np.all(np.abs(e[ax, 1]) >= beta * (1.0 - 1e-12))
    assert np.all(np.isin(mode[ax], FREE)) and np.all(mode[ax] == prev[ax - 1])
    # slide_end: at the corner (0, -+beta), then the free mode of the corner.
    se = np.flatnonzero(kind == "slide_end")
    assert np.all(np.isin(prev[se - 1], SLIDE))
    plus = prev[se - 1] == "slide+"
    assert np.all(e[se, 1] == np.where(plus, -beta, beta))
    assert np.all(mode[se] == np.where(plus, "sigma-", "sigma+"))
    # A slide only ends by slide_end (or the terminal event); rest only by the terminal event.
    in_slide = np.flatnonzero(np.isin(prev, SLIDE))
    assert np.all(np.isin(nxt[in_slide], ["slide_end", *TERMINAL]))
    assert np.all(np.isin(nxt[np.flatnonzero(prev == "rest")], TERMINAL))
    # Slide duration |e1|/beta (SPEC §2); event times are rounded to double at output.
    dur = np.abs(e[in_slide, 0]) / beta
    dt = t[in_slide + 1] - t[in_slide]
    slack = 1e-12 * dur + 4.0 * EPS * t[in_slide + 1] + TINY
    ended = nxt[in_slide] == "slide_end"
    assert np.all(np.abs(dt - dur)[ended] <= slack[ended]), (dt[ended], dur[ended])
    assert np.all((dt <= dur + slack)[~ended])

    # Lyapunov function (SPEC §4): non-increasing along events and on a dense grid.
    # An event's state comes from the previous event's: its rounding bound is the one of the
    # end of the previous segment.
    v_ev = lyapunov_formula(axis, e)
    slack_ev = lyapunov_slack(axis, t, e, np.concatenate([[0.0], t[:-1]]), e)
    assert_non_increasing(v_ev, slack_ev, "V_d at events")
    v_api = tr.lyapunov(t)
    x_slack, v_slack = _time_slack(axis, e, t)
    assert np.all(np.abs(v_api - v_ev) <= 1e-12 * lyapunov_terms(axis, e) + v_slack)
    rng = np.random.default_rng(n)
    grid = np.sort(np.concatenate([t, rng.uniform(0.0, t[-1], 300), np.linspace(0, t[-1], 65)]))
    v_grid = tr.lyapunov(grid)
    assert np.all(np.isfinite(v_grid))
    e_grid = tr.sample(grid) - np.array([target, 0.0])
    slack_grid = lyapunov_slack(axis, t, e, grid, e_grid)
    assert_non_increasing(v_grid, slack_grid, "V_d on a dense grid")
    # sample() reproduces the events (the last one up to the rounding of the time sums).
    x_ev = tr.sample(t)
    err = np.abs(x_ev - tr.x)
    assert np.all(err <= 1e-12 * np.abs(tr.x) + x_slack[:, None]), err.max()

    # Control (SPEC §2, §6): -alpha*s on free segments, b*e2 - d sliding, -d at rest.
    pos = np.flatnonzero(t[1:] > t[:-1])
    if pos.size:
        mids = 0.5 * (t[pos] + t[pos + 1])
        mids = mids[(mids > t[pos]) & (mids < t[pos + 1])]
        seg = np.searchsorted(t, mids, side="right") - 1
        u = tr.control(mids)
        m = mode[seg]
        want = np.where(m == "sigma+", -alpha, alpha)
        want = np.where(np.isin(m, SLIDE), b * e[seg, 1] - d, want)
        want = np.where(m == "rest", -d, want)
        assert np.all(np.abs(u - want) <= 1e-14 * (alpha + abs(d)))

    # Stopping rules (SPEC §2).
    thr = None if tol is None else (alpha - abs(d)) * tol
    v_last = float(v_api[-1])
    slack_last = float(slack_ev[-1])
    if tr.status == "end":
        assert t_end is not None and t[-1] == t_end
        if thr is not None:
            assert v_last >= thr - slack_last  # otherwise it would have settled first
    elif tr.status == "settled":
        assert thr is not None
        assert v_last <= thr * (1.0 + 1e-12) + slack_last
        # The *first* such instant: V_d above the threshold before it.
        before = grid < t[-1]
        assert np.all(v_grid[before] >= thr - slack_grid[before])
        if t[-1] == 0.0:
            assert n == 2
    else:
        assert tr.status == "max_events"
        assert count == max_events
        assert t[-1] == t[-2] and np.array_equal(e[-1], e[-2])
        if thr is not None:
            assert v_last >= thr - slack_last

    # gamma+- are constant along free segments (SPEC §4).
    for s, name in ((1.0, "sigma+"), (-1.0, "sigma-")):
        i = np.flatnonzero(prev == name)
        if i.size:
            g0, sc0 = gamma(axis, e[i], s)
            g1, sc1 = gamma(axis, e[i + 1], s)
            bad = np.abs(g1 - g0) > GAMMA_RTOL * np.maximum(sc0, sc1)
            assert not bad.any(), (name, e[i][bad][:3], e[i + 1][bad][:3], (g1 - g0)[bad][:3])


def _time_slack(axis: cs.Axis, e: np.ndarray, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Bounds on the change of the state and of V_d over a few ulps of the final time.

    The engine sums event times in double-double and rounds them at output, so evaluating at
    an output time may move along the segment by ~ eps * t: ``|x'| <= |x2| (1 + b) + alpha +
    |d|`` and ``|V_d'| <= |x2| (|x2'| + alpha + |d|)``.
    """
    b, alpha, _, d = axis.params
    x2 = np.abs(e[:, 1])
    acc = b * x2 + alpha + abs(d)
    dt = 8.0 * EPS * max(float(t[-1]), 1.0)
    return (x2 + acc) * dt + TINY, x2 * (acc + alpha + abs(d)) * dt + TINY


def simulate(r: dict) -> cs.Trajectory:
    return cs.simulate(
        r["axis"],
        r["x0"],
        r["t_end"],
        target=r["target"],
        settle_tol=r["settle_tol"],
        max_events=r["max_events"],
    )


# -- valid runs ------------------------------------------------------------------------------


@pytest.mark.slow
@fuzz(2000)
@given(runs())
def test_invariants_hold_on_random_runs(r: dict) -> None:
    tr = simulate(r)
    check_run(tr, r)


@pytest.mark.slow
@fuzz(600)
@given(runs(labels=["near_origin", "near_line", "on_line", "corner", "near_corner", "x2_axis"]))
def test_invariants_hold_on_degenerate_starts(r: dict) -> None:
    tr = simulate(r)
    check_run(tr, r)
    again = simulate(r)  # deterministic
    np.testing.assert_array_equal(again.t, tr.t)
    np.testing.assert_array_equal(again.e, tr.e)


@pytest.mark.slow
@fuzz(300)
@given(
    runs(labels=["generic", "in_G", "near_line", "x2_axis"]),
    st.floats(-6.0, 0.0),
    st.floats(0.1, 5.0),
)
def test_settled_state_stays_within_tolerance(r: dict, log_tol: float, horizon: float) -> None:
    """SPEC §4: once V_d <= (alpha - |d|) tol, |e1| <= tol forever."""
    r = {**r, "t_end": None, "settle_tol": 10.0**log_tol, "max_events": 20_000}
    tr = simulate(r)
    check_run(tr, r)
    if tr.status != "settled":
        return
    tol = r["settle_tol"]
    later = cs.simulate(
        r["axis"], tr.x[-1], horizon / r["axis"].b, target=r["target"], max_events=2_000
    )
    grid = np.linspace(0.0, later.t[-1], 400)
    e1 = np.concatenate([later.e[:, 0], later.sample(grid)[:, 0] - r["target"]])
    assert np.all(np.abs(e1) <= tol * (1.0 + 1e-9) + 1e-12 * abs(r["target"]))


@pytest.mark.parametrize(
    ("params", "x1"),
    [
        ((2.0, 5.0, 1.0, 0.0), -1e-250),
        ((2.0, 5.0, 1.0, 0.0), -1e-300),
        ((2.0, 5.0, 1.0, 0.0), 1e-297),
        ((0.05 / 0.0206, 0.1 / 0.0206, 1.0, 0.0), 1e-300),
        ((1.0, 0.02, 0.01, 0.0), -2.60617164e-248),
        (
            (0.2358213166842703, 0.6307300504554656, 0.0784804626639659, -0.6118030823550209),
            -1e-306,
        ),
    ],
)
def test_crossing_from_a_tiny_position_is_exact(params: tuple, x1: float) -> None:
    """Regression (found by this fuzz on an earlier build): from rest at a tiny |x1| the first
    crossing came far too late (V_d grew by up to 1e30). The switch conserves V_d to O(b w)
    (SPEC §4: V_d' = -b x2^2 in G): 0.5 v^2 = (alpha - d sgn x1) |x1| to a relative 1e-12."""
    axis = cs.Axis(*params)
    tr = cs.simulate(axis, (x1, 0.0), 1.0, max_events=1)
    assert tr.kind[1] == "switch"
    v0 = axis.alpha * abs(x1) - axis.d * x1
    assert abs(0.5 * tr.e[1, 1] ** 2 / v0 - 1.0) <= 1e-12


@pytest.mark.parametrize("v", [5e-324, -5e-324, 1e-323, 1e-322])
def test_oscillation_from_a_subnormal_velocity_switches_sign(v: float) -> None:
    """Regression (earlier build): from (0, v) with subnormal v, where v/|c| underflows, the
    engine emitted zero-length 'switch' events that kept the sign of u. Half-periods are
    ~2|v|/alpha here, so the run ends on the guard after ~1e-317 s."""
    tr = cs.simulate(cs.Axis(1.0, 2.0, 1.0), (0.0, v), 10.0, max_events=6)
    assert tr.status == "max_events" and tr.t[-1] <= 1e-300
    sw = tr.kind == "switch"
    assert sw.sum() == 6
    modes = tr.mode[: 1 + 6]
    assert np.all(modes[1:] != modes[:-1])  # u changes sign at every switch
    assert np.all(np.abs(tr.e[sw, 1]) <= abs(v))


def test_near_origin_runs_terminate_quickly() -> None:
    """From within 1e-9 of the origin the switches pile up like 1/v0: the guard must stop the
    run (checked in a child process with a timeout, so that a hang fails instead of stalling)."""
    code = textwrap.dedent(
        """
        import json, cruise_smc as cs
        out = []
        for params in [(0.05 / 0.0206, 0.1 / 0.0206, 1.0, 0.0), (2.0, 5.0, 1.0, 0.7),
                       (20.0, 250.0, 10.0, -5.0), (0.05, 0.0100001, 0.2, 0.0)]:
            axis = cs.Axis(*params)
            for x0 in [(1e-9, 0.0), (0.0, 1e-9), (-1e-9, 1e-9), (1e-12, -1e-12),
                       (5e-324, 0.0), (0.0, -5e-324), (1e-9, -1e-9)]:
                tr = cs.simulate(axis, x0, 1.0, max_events=10_000)
                out.append([tr.status, len(tr.t), float(tr.t[-1])])
        print(json.dumps(out))
        """
    )
    proc = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, timeout=60, check=True
    )
    results = json.loads(proc.stdout)
    assert len(results) == 28
    for status, n, t_last in results:
        assert status in ("end", "max_events")
        assert n <= 10_002
        assert t_last <= 1.0
        if status == "end":
            assert t_last == 1.0
        else:
            assert n == 10_002


# -- invalid inputs --------------------------------------------------------------------------


def names_arg(exc: pytest.ExceptionInfo, name: str) -> bool:
    return re.search(rf"(?<![\w]){re.escape(name)}(?![\w])", str(exc.value)) is not None


PARAMS = ("b", "alpha", "beta", "d")
NON_NUMBERS = st.sampled_from(["1.0", "x", None, [1.0], (1.0,), 1 + 2j, {"b": 1.0}, b"1"])
NON_FINITE = st.sampled_from([math.nan, math.inf, -math.inf, np.float64("nan")])


def valid_params(axis: cs.Axis) -> dict:
    return dict(zip(PARAMS, axis.params, strict=True))


@fuzz(300)
@given(axes(), st.sampled_from(PARAMS), NON_NUMBERS)
def test_axis_rejects_non_numbers(axis: cs.Axis, name: str, bad: object) -> None:
    kw = valid_params(axis) | {name: bad}
    with pytest.raises(TypeError) as exc:
        cs.Axis(**kw)
    assert names_arg(exc, name)


@fuzz(200)
@given(axes(), st.sampled_from(PARAMS), NON_FINITE)
def test_axis_rejects_non_finite(axis: cs.Axis, name: str, bad: float) -> None:
    kw = valid_params(axis) | {name: bad}
    with raises_named(cs.InvalidParameterError, name):
        cs.Axis(**kw)


@fuzz(300)
@given(
    axes(),
    st.sampled_from(["b", "beta"]),
    st.one_of(st.just(0.0), st.just(-0.0), st.floats(-1e3, -1e-300), st.just(-5e-324)),
)
def test_axis_rejects_non_positive_b_and_beta(axis: cs.Axis, name: str, bad: float) -> None:
    kw = valid_params(axis) | {name: bad}
    with raises_named(cs.InvalidParameterError, name):
        cs.Axis(**kw)


@fuzz(400)
@given(axes(), st.sampled_from(["equal", "below", "tiny", "far", "negative"]))
def test_axis_rejects_alpha_at_or_below_theorem_5(axis: cs.Axis, how: str) -> None:
    b, _, beta, d = axis.params
    bound = b * beta + abs(d)
    alpha = {
        "equal": bound,
        "below": float(np.nextafter(bound, -np.inf)),
        "tiny": bound * (1.0 - 1e-12),
        "far": bound * 0.5,
        "negative": -bound,
    }[how]
    with raises_named(cs.InvalidParameterError, "alpha"):
        cs.Axis(b, alpha, beta, d)
    # The next float above the bound is admissible (the inequality is strict, nothing more).
    cs.Axis(b, float(np.nextafter(bound, np.inf)), beta, d)


def test_axis_rejects_negative_beta_of_the_paper() -> None:
    with raises_named(cs.InvalidParameterError, "beta"):
        cs.Axis(2.3, 0.8, -0.3)
    with pytest.raises(TypeError, match="alpha"):
        cs.Axis(2.3, True, 0.3)


VALID_AXIS = cs.Axis(2.0, 5.0, 1.0, 0.7)


@fuzz(300)
@given(
    st.one_of(
        st.lists(st.floats(-5, 5), min_size=0, max_size=5).filter(lambda v: len(v) != 2),
        st.floats(-5, 5),
        hnp.arrays(
            st.sampled_from([np.float64, np.float32, np.int64]),
            hnp.array_shapes(min_dims=0, max_dims=3, min_side=0, max_side=3).filter(
                lambda shape: shape != (2,)
            ),
            elements=st.integers(-5, 5),
        ),
    )
)
def test_simulate_rejects_wrong_shapes(x0: object) -> None:
    with raises_named(cs.InvalidInputError, "x0"):
        cs.simulate(VALID_AXIS, x0, 1.0)


def test_simulate_rejects_ragged_x0_by_name() -> None:
    """Regression: an earlier build let numpy's 'inhomogeneous shape' error through unnamed."""
    with raises_named(cs.InvalidInputError, "x0"):
        cs.simulate(VALID_AXIS, [[0.0], [0.0, 0.0]], 1.0)


@pytest.mark.parametrize(
    "x0",
    [
        ["a", "b"],
        ["1.0", "2.0"],
        [None, 1.0],
        [1.0 + 2j, 0.0],
        [True, False],
        np.array([1.0, 2.0], dtype=object),
        np.array(["0", "1"]),
        [{}, 1.0],
    ],
)
def test_simulate_rejects_non_numeric_x0(x0: object) -> None:
    with pytest.raises(TypeError) as exc:
        cs.simulate(VALID_AXIS, x0, 1.0)
    assert names_arg(exc, "x0")


@fuzz(200)
@given(NON_FINITE, st.floats(-5, 5), st.booleans())
def test_simulate_rejects_non_finite_x0(bad: float, other: float, first: bool) -> None:
    x0 = [bad, other] if first else [other, bad]
    with raises_named(cs.InvalidInputError, "x0"):
        cs.simulate(VALID_AXIS, x0, 1.0)


def test_simulate_rejects_x0_minus_target_overflow() -> None:
    """Also a regression: an earlier build let numpy's overflow RuntimeWarning escape."""
    with raises_named(cs.InvalidInputError, "x0 - target", "must be finite"):
        cs.simulate(VALID_AXIS, (1e308, 0.0), 1.0, target=-1e308)


@fuzz(200)
@given(st.one_of(st.floats(max_value=-1e-300), st.just(-5e-324), NON_FINITE))
def test_simulate_rejects_bad_t_end(t_end: float) -> None:
    with raises_named(cs.InvalidInputError, "t_end"):
        cs.simulate(VALID_AXIS, (0.5, 1.5), t_end)


@fuzz(100)
@given(NON_NUMBERS.filter(lambda v: v is not None))
def test_simulate_rejects_non_numeric_t_end(t_end: object) -> None:
    with pytest.raises(TypeError) as exc:
        cs.simulate(VALID_AXIS, (0.5, 1.5), t_end)
    assert names_arg(exc, "t_end")


def test_simulate_requires_t_end_or_settle_tol() -> None:
    with raises_named(cs.InvalidInputError, "t_end"):
        cs.simulate(VALID_AXIS, (0.5, 1.5))
    with raises_named(cs.InvalidInputError, "t_end"):
        cs.simulate(VALID_AXIS, (0.5, 1.5), None, settle_tol=None)


@fuzz(200)
@given(
    st.one_of(st.just(0.0), st.just(-0.0), st.floats(max_value=-1e-300), NON_FINITE),
    st.one_of(st.none(), st.floats(0.0, 10.0)),
)
def test_simulate_rejects_bad_settle_tol(tol: float, t_end: float | None) -> None:
    with raises_named(cs.InvalidInputError, "settle_tol"):
        cs.simulate(VALID_AXIS, (0.5, 1.5), t_end, settle_tol=tol)


@fuzz(100)
@given(NON_NUMBERS.filter(lambda v: v is not None))
def test_simulate_rejects_non_numeric_settle_tol(tol: object) -> None:
    with pytest.raises(TypeError) as exc:
        cs.simulate(VALID_AXIS, (0.5, 1.5), 1.0, settle_tol=tol)
    assert names_arg(exc, "settle_tol")


@fuzz(100)
@given(st.integers(max_value=-1))
def test_simulate_rejects_negative_max_events(n: int) -> None:
    with raises_named(cs.InvalidInputError, "max_events"):
        cs.simulate(VALID_AXIS, (0.5, 1.5), 1.0, max_events=n)


@fuzz(100)
@given(st.one_of(st.floats(allow_nan=True), NON_NUMBERS, st.booleans(), st.none()))
def test_simulate_rejects_non_integer_max_events(n: object) -> None:
    with pytest.raises(TypeError) as exc:
        cs.simulate(VALID_AXIS, (0.5, 1.5), 1.0, max_events=n)
    assert names_arg(exc, "max_events")


def test_simulate_accepts_numpy_integer_max_events() -> None:
    tr = cs.simulate(VALID_AXIS, (0.5, 1.5), 5.0, max_events=np.int64(3))
    assert tr.status == "max_events" and len(tr.t) == 5


@pytest.mark.parametrize("n", [2**64, 2**100])
def test_simulate_rejects_huge_max_events_by_name(n: int) -> None:
    """Regression: an earlier build raised an unnamed OverflowError beyond u64."""
    with raises_named(cs.InvalidInputError, "max_events"):
        cs.simulate(VALID_AXIS, (0.5, 1.5), 1.0, max_events=n)


@pytest.mark.parametrize(
    "axis",
    [(2.0, 5.0, 1.0), (2.0, 5.0, 1.0, 0.7), {"b": 2.0}, None, "axis", VALID_AXIS.params],
)
def test_simulate_rejects_non_axis(axis: object) -> None:
    with pytest.raises(TypeError) as exc:
        cs.simulate(axis, (0.5, 1.5), 1.0)
    assert names_arg(exc, "axis")


@pytest.mark.parametrize(
    ("target", "error", "what"),
    [
        (math.nan, cs.InvalidInputError, "target"),
        (math.inf, cs.InvalidInputError, "target"),
        ("1.0", TypeError, "target must be a real number"),
        (None, TypeError, "target must be a real number"),
    ],
)
def test_simulate_rejects_bad_target(target: object, error: type[Exception], what: str) -> None:
    with refused(error, what):
        cs.simulate(VALID_AXIS, (0.5, 1.5), 1.0, target=target)


@fuzz(150)
@given(
    b=st.floats(0.05, 10.0),
    log_beta=st.floats(-4.0, -1.0),
    dfrac=st.floats(-0.9, 0.9),
    margin=st.floats(1e-3, 2.0),
    log_x1=st.floats(0.0, 4.0),
    x2f=st.floats(-60.0, 60.0),
    log_tol=st.floats(-9.0, -2.0),
    target=st.sampled_from([0.0, 3.25, -1e3]),
)
def test_the_settled_state_satisfies_the_certificate_to_the_last_bit(
    b: float,
    log_beta: float,
    dfrac: float,
    margin: float,
    log_x1: float,
    x2f: float,
    log_tol: float,
    target: float,
) -> None:
    """Long slides, large starts, small alpha and beta: V_d(settled) <= (alpha - |d|) tol
    exactly (the settled state is set on the threshold, then the time from it)."""
    beta = 10.0**log_beta
    d = dfrac * b * beta
    axis = cs.Axis(b, (b * beta + abs(d)) * (1.0 + margin), beta, d)
    tol = 10.0**log_tol
    x1 = -(10.0**log_x1) if x2f >= 0 else 10.0**log_x1
    tr = cs.simulate(axis, (x1 + target, x2f * beta), settle_tol=tol, target=target)
    if tr.status != "settled":
        return
    thr = (axis.alpha - abs(axis.d)) * tol
    e1, e2 = (float(v) for v in tr.e[-1])
    v = e2 * e2 / 2 + axis.alpha * abs(e1) - axis.d * e1
    assert float(tr.lyapunov(tr.t[-1])) <= thr
    assert v <= thr * (1 + 4e-16)  # the same V_d in Python's rounding
    assert abs(e1) <= tol


def test_the_long_slide_settles_on_the_threshold() -> None:
    axis = cs.Axis(3.841075728999992, 0.01848237092507005, 0.00103891414659081)
    tol = 6.108373165435216e-05
    tr = cs.simulate(axis, (-914.9846083271162, 62.46555903394142), settle_tol=tol)
    assert tr.status == "settled" and list(tr.kind) == ["start", "slide_start", "settled"]
    thr = axis.alpha * tol
    assert float(tr.lyapunov(tr.t[-1])) <= thr
    assert tr.t[-1] == pytest.approx(865072.8858368713, rel=1e-12)

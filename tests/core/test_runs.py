"""Runs owned by the core: the exact Trajectory holds a core run, outcomes come from one rule.

Queries go to the held run (never rebuilt from arrays), arrays are made once and
read-only, runs pickle with validation on load, kinds and modes are one-byte codes from the
core's table, outcomes are NaN when their event did not happen within the run, and the
formulas (basin thresholds and curves, tracking composition, time to speed, thread rule)
come from the core.
"""

from __future__ import annotations

import math
import pickle
import sys
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import cruise_smc as cs
from cruise_smc import _core
from cruise_smc.trajectory import EVENT_BYTES, EventKind, Mode

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from errtools import raises_named


@pytest.fixture
def torsional() -> cs.Axis:
    return cs.Axis.from_physical(0.0206, 0.05, 0.1, 1.0)


def test_arrays_are_made_once_and_read_only(torsional: cs.Axis) -> None:
    tr = cs.simulate(torsional, (0.5, 1.5), 5.0)
    assert tr.t is tr.t and tr.e is tr.e and tr.x is tr.x and tr.kind is tr.kind
    for a in (tr.t, tr.e, tr.x, tr.kind, tr.mode, tr.kind_codes, tr.mode_codes):
        assert not a.flags.writeable
    with pytest.raises(AttributeError, match="read-only"):
        tr.target = 1.0  # type: ignore[misc]
    assert tr.nbytes == len(tr) * EVENT_BYTES and EVENT_BYTES <= 34


def test_kind_and_mode_codes_come_from_the_core_table(torsional: cs.Axis) -> None:
    tr = cs.simulate(torsional, (0.5, 1.5), 5.0)
    assert tr.kind_codes.dtype == np.uint8 and tr.mode_codes.dtype == np.uint8
    kinds, modes = _core.names()
    assert [k.value for k in EventKind] == list(range(len(kinds)))
    assert [m.value for m in Mode] == list(range(len(modes)))
    assert kinds.index("slide_start") == EventKind.SLIDE_START
    assert modes.index("sigma+") == Mode.SIGMA_PLUS and modes.index("slide-") == Mode.SLIDE_MINUS
    assert np.array_equal(tr.kind_codes == EventKind.SWITCH, tr.kind == "switch")
    assert np.array_equal(tr.mode_codes == Mode.SLIDE_PLUS, tr.mode == "slide+")
    assert cs.EventKind is EventKind and cs.Mode is Mode


def test_a_run_pickles_and_a_corrupted_one_is_refused(torsional: cs.Axis) -> None:
    tr = cs.simulate(torsional, (0.5, 1.5), 5.0, settle_tol=1e-3)
    back = pickle.loads(pickle.dumps(tr))
    assert back.axis == tr.axis and back.target == tr.target and back.status == tr.status
    for name in ("t", "e", "x", "kind_codes", "mode_codes"):
        assert np.array_equal(getattr(back, name), getattr(tr, name))
    assert back.n_switches == tr.n_switches and back.settle_time == tr.settle_time
    ts = np.linspace(0.0, float(tr.t[-1]), 101)
    assert np.array_equal(back.sample(ts), tr.sample(ts))
    # The payload of the core run: (its type, (params, start, options, t, e, kind, mode,
    # sensitivity)).
    ctor, (params, start, options, t, e, kind, mode, sens) = tr._run.__reduce__()
    assert ctor is _core.ExactRun and sens is False
    assert start == (0.5, 1.5, 0.0, 0.0) and options == (5.0, 1e-3, cs.DEFAULT_MAX_EVENTS)
    head = (params, start, options)
    shape = {
        "times must be non-decreasing": (_set(t, 3, t[2] - 1e-3), e, kind, mode),
        "start must be at t = 0": (t + 1.0, e, kind, mode),
        "unknown kind or mode code": (t, e, _set(kind, 1, 200), mode),
        "terminal but not the last": (t, e, _set(kind, 1, kind[-1]), mode),
        "must agree": (t[:-1].copy(), e, kind, mode),
    }
    for rule, args in shape.items():
        with raises_named(cs.InvalidInputError, "events", rule):
            ctor(*head, *args)
    # Runs the engine does not give back: the loaded run is replayed from its start with its
    # options, and the first event that is not the replay's, bit for bit, is named.
    replayed = {
        "event 3 (switch -> sigma+ at t = 1.37": (t, _shift_switch(e, kind), kind, mode),
        "event 1 (slide_start -> slide+": (t, _off_line(e, mode), kind, mode),
        "event 3 (start -> sigma+": (t, e, _set(kind, 3, 0), mode),
        "event 3 (switch -> rest": (t, e, kind, _set(mode, 3, Mode.REST)),
        "event 1 (slide_start -> sigma+ at": (t, e, kind, _set(mode, 1, Mode.SIGMA_PLUS)),
        "event 1 (settled -> settled": (t[[0, -1]], e[[0, -1]], kind[[0, -1]], mode[[0, -1]]),
        f"event {len(t) - 1} (settled": (t, _set2(e, -1, 1e-3), kind, mode),
        "event 5 (switch -> sigma+ at t = 1.87747260757142": (
            _set(t, 5, np.nextafter(t[5], np.inf)),
            e,
            kind,
            mode,
        ),
        "event 0 (start -> sigma+ at t = 0.0, e = [1e308": (t, _set2(e, 0, 0.0, 1e308), kind, mode),
    }
    for rule, args in replayed.items():
        with raises_named(cs.InvalidInputError, "events", rule, "is not the engine's"):
            ctor(*head, *(np.ascontiguousarray(a) for a in args))
    # The start, the reference at t = 0 and the options are the replay's: any other is refused.
    for x1 in (1e300, 1e308, 1.7e308, sys.float_info.max):
        with raises_named(cs.InvalidInputError, "events", "event 0", "is not the engine's"):
            ctor(params, (x1, *start[1:]), options, t, e, kind, mode)
    with raises_named(cs.InvalidInputError, "events", "is not the engine's"):
        ctor(params, start, (5.0, 2e-3, options[2]), t, e, kind, mode)
    with raises_named(cs.InvalidInputError, "events", "is not the engine's"):
        ctor(params, (*start[:2], 1e-9, 0.0), options, t, e, kind, mode)
    with raises_named(cs.InvalidInputError, "settle_tol", "must be > 0"):
        ctor(params, start, (5.0, -1.0, options[2]), t, e, kind, mode)
    with raises_named(cs.InvalidParameterError, "alpha", "Theorem 5"):
        ctor((1.0, 1.0, 1.0, 0.0), start, options, t, e, kind, mode)
    with raises_named(cs.InvalidParameterError, "b", "must be finite"):
        ctor((float("inf"), *params[1:]), start, options, t, e, kind, mode)
    with raises_named(cs.InvalidInputError, "target", "not those the run started from"):
        cs.Trajectory(tr.axis, 1e-9, tr._run)
    with raises_named(cs.InvalidInputError, "run", "are not those of axis"):
        cs.Trajectory(cs.Axis(2.0, 5.0, 1.0), 0.0, tr._run)
    with raises_named(cs.InvalidInputError, "target", "must be finite"):
        cs.Trajectory(tr.axis, float("nan"), tr._run)
    with pytest.raises(TypeError, match="target must be a real number"):
        cs.Trajectory(tr.axis, "abc", tr._run)  # type: ignore[arg-type]


def _set(a: np.ndarray, i: int, v: float) -> np.ndarray:
    out = a.copy()
    out[i] = v
    return out


def _set2(a: np.ndarray, i: int, dv: float, value: float | None = None) -> np.ndarray:
    """``a[i, 1] += dv``, or with ``value``, ``a[i, 0] = value``."""
    out = a.copy()
    if value is None:
        out[i, 1] += dv
    else:
        out[i, 0] = value
    return out


def _shift_switch(e: np.ndarray, kind: np.ndarray) -> np.ndarray:
    out = e.copy()
    out[int(np.flatnonzero(kind == EventKind.SWITCH)[0]), 0] = 1e-3
    return out


def _off_line(e: np.ndarray, mode: np.ndarray) -> np.ndarray:
    out = e.copy()
    out[int(np.flatnonzero(mode == Mode.SLIDE_PLUS)[0]), 1] += 1e-9
    return out


def test_queries_use_the_held_run_whatever_its_length(torsional: cs.Axis) -> None:
    # A run of ~2e5 events answers like the short one on the times they share (the same
    # segments), without the arrays ever being read.
    short = cs.simulate(torsional, (0.5, 1.5), 5.0)
    long = cs.simulate(torsional, (0.5, 1.5), 1e9, max_events=200_000)
    assert len(long) == 200_002 and long.status == "max_events"
    # (5 s itself is short's final time, where it returns its recorded terminal state.)
    ts = np.linspace(0.0, 5.0, 77)[:-1]
    assert np.array_equal(short.sample(ts), long.sample(ts))
    assert np.array_equal(short.control(ts), long.control(ts))
    assert np.array_equal(short.lyapunov(ts), long.lyapunov(ts))
    assert np.allclose(short.sample(5.0), long.sample(5.0), rtol=0, atol=1e-12)
    assert "t" not in long.__dict__ and "x" not in long.__dict__


def test_cruise_duration_is_nan_when_the_slide_did_not_end(torsional: cs.Axis) -> None:
    # The slide toward target 10 would last ~9.4 s; the run ends at 2 s.
    tr = cs.simulate(torsional, (0.5, 1.5), 2.0, target=10.0)
    s = tr.summary()
    assert s["t_final"] == 2.0 and 0.0 < s["time_to_cruise"] < 2.0
    assert math.isnan(s["cruise_duration"]) and math.isnan(s["arrival_time"])
    res = cs.run_batch(0.5, 1.5, torsional, target=10.0, t_end=2.0)
    assert math.isnan(float(res.cruise_duration)) and float(res.t_final) == 2.0
    # Given the time, the slide ends and its duration is |e1|/beta at the slide start.
    done = cs.simulate(torsional, (0.5, 1.5), 20.0, target=10.0)
    k = int(np.flatnonzero(done.kind == "slide_start")[0])
    assert done.cruise_duration == abs(done.e[k, 0]) / torsional.beta
    assert done.summary()["n_switches"] == done.n_switches


@settings(max_examples=60, deadline=None)
@given(
    # Not |x1| < 1e-6 (but 0): error coordinates around the target 0.25 cannot hold it.
    x1=st.floats(-20, 20).filter(lambda v: v == 0.0 or abs(v) >= 1e-6),
    x2=st.floats(-4, 4),
    t_end=st.floats(0.0, 12.0),
    tol=st.one_of(st.none(), st.floats(1e-6, 1.0)),
    d=st.floats(-0.5, 0.5),
)
def test_single_runs_and_batches_share_one_outcome_rule(
    x1: float, x2: float, t_end: float, tol: float | None, d: float
) -> None:
    axis = cs.Axis(2.0, 5.0, 1.0, d)
    tr = cs.simulate(axis, (x1, x2), t_end, settle_tol=tol, max_events=5000, target=0.25)
    res = cs.run_batch(
        x1, x2, axis, target=0.25, t_end=t_end, settle_tol=tol, max_events=5000, threads=1
    )
    s = tr.summary()
    pairs = {
        "time_to_cruise": res.time_to_cruise,
        "cruise_duration": res.cruise_duration,
        "arrival_time": res.arrival_time,
        "settle_time": res.settle_time,
        "t_final": res.t_final,
    }
    for key, col in pairs.items():
        a, b = s[key], float(col)
        assert (math.isnan(a) and math.isnan(b)) or abs(a - b) <= 1e-12 * max(1.0, abs(a)), key
    assert s["n_switches"] == int(res.n_switches)
    assert tr.basin == int(res.basin)
    # Nothing extrapolated: every outcome time lies within the run.
    for key in ("time_to_cruise", "arrival_time", "settle_time"):
        assert math.isnan(s[key]) or s[key] <= s["t_final"]
    if not math.isnan(s["cruise_duration"]):
        assert s["time_to_cruise"] + s["cruise_duration"] <= s["t_final"] * (1 + 1e-15) + 1e-15


def test_tracking_composition_is_the_core_s(torsional: cs.Axis) -> None:
    ref = cs.Reference.cosine(1.0, 1.0)
    tr = cs.simulate(torsional, (0.0, 0.0), 3.0, target=ref)
    ts = np.linspace(0.0, 3.0, 31)
    xd, vd, ad = ref.evaluate(ts)
    x = tr.sample(ts)
    e = tr._run.states(ts, np.zeros(1), np.zeros(1))  # the error itself
    assert np.array_equal(x, e + np.column_stack([xd, vd]))
    u_e = tr._run.controls(ts, np.zeros(1), np.zeros(1))
    assert np.array_equal(tr.control(ts), u_e + torsional.b * vd + ad)
    xe, ve, _ = ref.evaluate(tr.t)
    assert np.array_equal(tr.x, tr.e + np.column_stack([xe, ve]))
    with raises_named(cs.InvalidInputError, "vd", "must have one value per time"):
        tr._run.states(ts, xd, vd[:-1].copy())


def test_time_to_speed_and_thread_rule_come_from_the_core(torsional: cs.Axis) -> None:
    b, alpha = torsional.b, torsional.alpha
    # Remark 2 (corrected): from x2 < -beta up to -beta, ln((alpha - b x2)/(alpha + b beta))/b.
    want = math.log((alpha + b * 3.0) / (alpha + b * 1.0)) / b
    assert torsional.time_to_speed(-3.0, -1.0) == pytest.approx(want, rel=1e-15)
    assert torsional.time_to_speed(-3.0, -1.0) == _core.time_to_speed(torsional.params, -3.0, -1.0)
    # From above, under u = -alpha toward c = -alpha/b; there already; a speed past c never.
    down = math.log((1.5 + alpha / b) / (-1.0 + alpha / b)) / b
    assert torsional.time_to_speed(1.5, -1.0) == pytest.approx(down, rel=1e-15)
    assert torsional.time_to_speed(0.7, 0.7) == 0.0
    assert math.isnan(torsional.time_to_speed(0.0, 2.0 * alpha / b))
    with raises_named(cs.InvalidInputError, "v_star", "must be finite"):
        torsional.time_to_speed(0.0, math.inf)
    with pytest.raises(TypeError, match="x2 must be a real number"):
        torsional.time_to_speed("1", 0.0)
    assert _core.MAX_THREADS == 256
    with raises_named(cs.InvalidInputError, "threads", "must be between 1 and 256"):
        cs.run_batch(0.0, 0.0, torsional, t_end=1.0, threads=-3)
    with raises_named(cs.InvalidInputError, "threads", "got 257"):
        cs.classify(torsional, 0.0, 0.0, threads=257)


def test_boundary_curves_are_the_level_sets_of_the_core(torsional: cs.Axis) -> None:
    curves = cs.boundary_curves(torsional, (-3.0, 3.0), 301)
    g_plus, g_minus = _core.basin_thresholds(torsional.params)
    b, alpha, beta, _ = torsional.params

    def gamma_plus(x1: np.ndarray, x2: np.ndarray) -> np.ndarray:
        return b * (b * x1 + x2 - beta) - alpha * np.log((b * x2 + alpha) / (b * beta + alpha))

    def gamma_minus(x1: np.ndarray, x2: np.ndarray) -> np.ndarray:
        return b * (b * x1 + x2 + beta) + alpha * np.log((-b * x2 + alpha) / (b * beta + alpha))

    levels = {
        "gamma2+": (gamma_plus, g_plus),
        "gamma1-": (gamma_minus, 0.0),
        "gamma2-": (gamma_minus, g_minus),
        "gamma1+": (gamma_plus, 0.0),
    }
    for name, (cx, cy) in curves.items():
        keep = np.isfinite(cx)
        assert keep.sum() > 20, name
        fn, level = levels[name]
        assert np.allclose(fn(cx[keep], cy[keep]), level, atol=1e-9), name


def test_max_events_is_bounded_by_the_memory_budget(torsional: cs.Axis) -> None:
    with raises_named(cs.MemoryBudgetError, "max_events"):
        cs.simulate(torsional, (0.5, 1.5), 5.0, max_events=2**63)
    with raises_named(
        cs.MemoryBudgetError, "max_events", "1000002 x 174 bytes", "from memory_budget="
    ) as info:
        cs.simulate(torsional, (0.5, 1.5), 5.0, max_events=10**6, memory_budget="1M")
    assert (info.value.needed, info.value.budget) == (1_000_002 * (32 + 142), 2**20)
    # Within the budget the run is the same as without one.
    a = cs.simulate(torsional, (0.5, 1.5), 5.0, max_events=100, memory_budget=10**5)
    assert np.array_equal(a.t, cs.simulate(torsional, (0.5, 1.5), 5.0).t)
    with pytest.raises(TypeError, match="memory_budget must be"):
        cs.simulate(torsional, (0.5, 1.5), 5.0, memory_budget=1.5)  # type: ignore[arg-type]

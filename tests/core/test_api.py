"""The public Python API of SPEC §6, end to end, including every error path."""

from __future__ import annotations

import math
import pickle
import sys
from pathlib import Path

import numpy as np
import pytest

import cruise_smc as cs

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from errtools import raises_named, refused


def test_acceptance_values(torsional: cs.Axis) -> None:
    tr = cs.simulate(torsional, (0.5, 1.5), 5.0)
    np.testing.assert_allclose(
        tr.t[:3], [0.0, 0.51613834302009156, 1.0138616569799083], rtol=0, atol=1e-12
    )
    assert tr.kind[:3].tolist() == ["start", "slide_start", "slide_end"]
    assert tr.mode[:3].tolist() == ["sigma+", "slide+", "sigma-"]
    assert tr.status == "end" and tr.t[-1] == 5.0 and len(tr) == 76


def test_axis_is_frozen_validated_picklable(torsional: cs.Axis) -> None:
    assert torsional.b == 0.05 / 0.0206 and torsional.alpha == 0.1 / 0.0206
    assert pickle.loads(pickle.dumps(torsional)) == torsional
    assert "Axis(b=2.427" in repr(torsional)
    with pytest.raises(AttributeError):
        torsional.b = 1.0  # type: ignore[misc]
    assert cs.Axis(2, 5, 1).alpha == 5.0 and isinstance(cs.Axis(2, 5, 1).b, float)
    assert cs.Axis(np.float32(2.0), 5.0, 1.0).b == 2.0


@pytest.mark.parametrize(
    ("args", "exc", "what"),
    [
        ((0.0, 1.0, 0.5), cs.InvalidParameterError, "b: must be > 0, got b = 0"),
        ((-1.0, 1.0, 0.5), cs.InvalidParameterError, "b: viscous friction"),
        ((1.0, 1.0, -0.3), cs.InvalidParameterError, "beta: cruise speed magnitude"),
        ((1.0, 1.0, 0.0), cs.InvalidParameterError, "beta: must be > 0, got beta = 0"),
        ((1.0, 1.0, 1.0), cs.InvalidParameterError, "alpha: alpha > b*beta + |d|"),
        ((1.0, 1.0, 0.5, 0.5), cs.InvalidParameterError, "alpha: alpha > b*beta + |d|"),
        ((1.0, 1.0, 0.5, -0.6), cs.InvalidParameterError, "alpha: b*beta + |d| = 1.1"),
        ((math.nan, 1.0, 0.5), cs.InvalidParameterError, "b: must be finite"),
        ((1.0, math.inf, 0.5), cs.InvalidParameterError, "alpha: must be finite"),
        ((1.0, 2.0, 0.5, math.nan), cs.InvalidParameterError, "d: must be finite"),
        (("1", 2.0, 0.5), TypeError, "b must be a real number"),
        ((1.0, None, 0.5), TypeError, "alpha must be a real number"),
        ((1.0, 2.0, True), TypeError, "beta must be a real number"),
    ],
)
def test_axis_errors_name_the_rule(
    args: tuple[object, ...], exc: type[Exception], what: str
) -> None:
    with refused(exc, what):
        cs.Axis(*args)  # type: ignore[arg-type]


def test_example_8_negative_beta_is_explained() -> None:
    with raises_named(cs.InvalidParameterError, "beta", "Example 8 prints negative betas"):
        cs.Axis(2.3, 0.8, -0.3)


@pytest.mark.parametrize(
    ("args", "name", "words"),
    [
        ((0.0, 0.05, 0.1, 1.0), "inertia", "must be > 0"),
        ((0.0206, -0.05, 0.1, 1.0), "damping", "must be > 0"),
        ((0.0206, 0.05, 0.001, 1.0), "torque", "torque > damping*cruise_speed"),
        ((0.0206, 0.05, 0.1, -1.0), "cruise_speed", "must be > 0"),
        ((0.0206, 0.05, 0.1, math.nan), "cruise_speed", "must be finite"),
    ],
)
def test_from_physical_errors(args: tuple[float, ...], name: str, words: str) -> None:
    with raises_named(cs.InvalidParameterError, name, words):
        cs.Axis.from_physical(*args)


def test_trajectory_arrays_and_outcomes(torsional: cs.Axis) -> None:
    tr = cs.simulate(torsional, (0.5, 1.5), 5.0)
    assert tr.t.shape == (76,) and tr.x.shape == (76, 2) and tr.e.shape == (76, 2)
    assert tr.t.dtype == np.float64 and tr.kind.dtype.kind == "U"
    with pytest.raises(ValueError):
        tr.t[0] = 1.0  # arrays are read-only
    s = tr.summary()
    assert s["n_switches"] == tr.n_switches == int(np.sum(tr.kind == "switch"))
    assert set(s) == {
        "status",
        "events",
        "n_switches",
        "time_to_cruise",
        "cruise_duration",
        "arrival_time",
        "settle_time",
        "t_final",
        "x_final",
    }
    assert s["time_to_cruise"] == tr.t[1]
    assert s["cruise_duration"] == pytest.approx(tr.t[2] - tr.t[1], rel=1e-14)
    assert s["arrival_time"] == tr.t[2]
    assert "status='end'" in repr(tr) and "events=76" in repr(tr)
    df = tr.to_pandas()
    assert list(df.columns) == ["t", "x1", "x2", "e1", "e2", "kind", "mode"]
    assert len(df) == 76 and df["kind"].iloc[-1] == "end"
    trp = pickle.loads(pickle.dumps(tr))
    np.testing.assert_array_equal(trp.sample([0.3, 2.0]), tr.sample([0.3, 2.0]))


def test_outcomes_of_a_run_in_t_basin() -> None:
    # Inside G from the x2-axis: no slide, arrival at t = 0.
    tr = cs.simulate(cs.Axis(2.0, 5.0, 1.0), (0.0, 0.5), 1.0)
    assert math.isnan(tr.time_to_cruise) and math.isnan(tr.cruise_duration)
    assert tr.arrival_time == 0.0


def test_start_on_sliding_line_has_zero_time_to_cruise() -> None:
    tr = cs.simulate(cs.Axis(2.0, 5.0, 1.0), (1.5, -1.0), 2.0)
    assert tr.mode[0] == "slide+" and tr.time_to_cruise == 0.0
    assert tr.cruise_duration == 1.5 and tr.t[1] == 1.5


def test_dense_evaluation(torsional: cs.Axis) -> None:
    tr = cs.simulate(torsional, (0.5, 1.5), 5.0)
    # Just before each event, the closed form of the previous segment arrives at the event
    # state (the roots and the transitions agree with the dense evaluation).
    gaps = np.diff(tr.t)
    k = np.flatnonzero(gaps > 1e-6) + 1
    before = tr.sample(tr.t[k] - 1e-9)
    np.testing.assert_allclose(before, tr.x[k], rtol=0, atol=1e-8)
    assert np.all(np.abs(before[:, 0] - tr.x[k, 0]) > 0)  # not the event state itself
    # While sliding, x2 is exactly -beta and the control is the equivalent one.
    mid = 0.5 * (tr.t[1] + tr.t[2])
    assert tr.sample(mid)[1] == -1.0
    assert tr.control(mid) == pytest.approx(torsional.b * -1.0, rel=1e-15)
    assert tr.control(0.1) == -torsional.alpha
    times = np.linspace(0.0, 5.0, 2001)
    v = tr.lyapunov(times)
    assert v.shape == (2001,) and np.all(np.diff(v) <= 1e-12)
    # Derivative of the sample is the velocity (closed forms are consistent).
    h = 1e-6
    for ti in (0.2, 1.2, 3.3):
        d = (tr.sample(ti + h)[0] - tr.sample(ti - h)[0]) / (2 * h)
        assert d == pytest.approx(tr.sample(ti)[1], abs=1e-6)


@pytest.mark.parametrize(
    ("times", "exc", "what"),
    [
        (6.0, cs.InvalidInputError, "times: must lie in [0, 5]"),
        (-0.1, cs.InvalidInputError, "times: must lie in [0, 5]"),
        ([0.1, math.nan], cs.InvalidInputError, "times: must be finite"),
        ([[0.1, 0.2]], cs.InvalidInputError, "times: must have shape (n,)"),
        (["a"], TypeError, "times must be an array of real numbers"),
    ],
)
def test_dense_evaluation_errors(
    torsional: cs.Axis, times: object, exc: type[Exception], what: str
) -> None:
    tr = cs.simulate(torsional, (0.5, 1.5), 5.0)
    for fn in (tr.sample, tr.control, tr.lyapunov):
        with refused(exc, what):
            fn(times)


def test_regulator_target_shifts_positions(torsional: cs.Axis) -> None:
    base = cs.simulate(torsional, (0.5, 1.5), 3.0)
    moved = cs.simulate(torsional, (2.5, 1.5), 3.0, target=2.0)
    np.testing.assert_array_equal(moved.e, base.e)
    np.testing.assert_array_equal(moved.t, base.t)
    np.testing.assert_allclose(moved.x[:, 0], base.x[:, 0] + 2.0, atol=1e-15)
    # After an axis crossing the position equals the target exactly.
    assert np.all(moved.x[moved.kind == "switch", 0] == 2.0)


def test_tracking_cosine(torsional: cs.Axis) -> None:
    ref = cs.Reference.cosine(amplitude=1.0, omega=1.0)
    # The error oscillation has ~exp(b t/3) switchings: 10 s keeps it to a few thousand.
    tr = cs.simulate(torsional, (0.0, 0.0), 10.0, target=ref)
    assert tr.status == "end"
    # Error coordinates: e(0) = (0 - 1, 0 - 0).
    np.testing.assert_array_equal(tr.e[0], [-1.0, 0.0])
    np.testing.assert_allclose(tr.x[:, 0], tr.e[:, 0] + np.cos(tr.t), atol=1e-15)
    ts = np.linspace(0.0, 10.0, 101)
    err = tr.sample(ts)[:, 0] - np.cos(ts)
    assert abs(err[-1]) < 1e-3  # converged onto the reference
    # Control adds b xd' + xd'' to the error-coordinate control.
    u = tr.control(ts[1:-1])
    ue = u - (torsional.b * -np.sin(ts[1:-1]) - np.cos(ts[1:-1]))
    assert np.all(np.abs(ue) <= torsional.alpha * (1 + 1e-12))
    assert pickle.loads(pickle.dumps(ref)).position(np.array([0.0]))[0] == 1.0


def test_reference_errors() -> None:
    with pytest.raises(TypeError, match=r"Reference.velocity must be callable"):
        cs.Reference(np.cos, 3.0, np.cos)  # type: ignore[arg-type]
    bad = cs.Reference(lambda t: np.full_like(t, np.nan), np.sin, np.cos)
    with raises_named(cs.InvalidInputError, "Reference.position", "non-finite"):
        cs.simulate(cs.Axis(2.0, 5.0, 1.0), (0.0, 0.0), 1.0, target=bad)
    wrong = cs.Reference(lambda t: np.zeros(3), np.sin, np.cos)
    with raises_named(cs.InvalidInputError, "Reference.position", "must return an array of shape"):
        cs.simulate(cs.Axis(2.0, 5.0, 1.0), (0.0, 0.0), 1.0, target=wrong)
    with raises_named(cs.InvalidInputError, "omega", "must be finite"):
        cs.Reference.cosine(omega=math.inf)
    const = cs.Reference.constant(0.7)
    a = cs.simulate(cs.Axis(2.0, 5.0, 1.0), (1.0, 0.0), 2.0, target=const)
    b = cs.simulate(cs.Axis(2.0, 5.0, 1.0), (1.0, 0.0), 2.0, target=0.7)
    np.testing.assert_array_equal(a.x, b.x)


@pytest.mark.parametrize(
    ("kwargs", "exc", "what"),
    [
        ({"x0": (1.0, 2.0, 3.0)}, cs.InvalidInputError, "x0: must have shape (2,)"),
        ({"x0": [[1.0, 2.0]]}, cs.InvalidInputError, "x0: must have shape (2,)"),
        ({"x0": ("a", "b")}, TypeError, "x0 must be an array of real numbers"),
        ({"x0": (math.nan, 0.0)}, cs.InvalidInputError, "x0: must be finite"),
        ({"x0": (0.0, math.inf)}, cs.InvalidInputError, "x0: must be finite"),
        ({"t_end": -1.0}, cs.InvalidInputError, "t_end: must be >= 0"),
        ({"t_end": math.nan}, cs.InvalidInputError, "t_end: must be finite"),
        ({"t_end": "5"}, TypeError, "t_end must be a real number"),
        ({"t_end": None}, cs.InvalidInputError, "t_end: t_end=None needs a settle_tol"),
        ({"settle_tol": 0.0}, cs.InvalidInputError, "settle_tol: must be > 0"),
        ({"settle_tol": -1e-3}, cs.InvalidInputError, "settle_tol: must be > 0"),
        ({"settle_tol": math.inf}, cs.InvalidInputError, "settle_tol: must be finite"),
        ({"max_events": -1}, cs.InvalidInputError, "max_events: must be >= 0"),
        ({"max_events": 1.5}, TypeError, "max_events must be an integer"),
        ({"max_events": True}, TypeError, "max_events must be an integer"),
        ({"target": "home"}, TypeError, "target must be a real number"),
        ({"target": math.nan}, cs.InvalidInputError, "target: must be finite"),
        ({"axis": (2.0, 5.0, 1.0)}, TypeError, "axis must be a cruise_smc.Axis"),
        ({"target": None}, TypeError, "target must be a real number"),
        ({"sensitivity": 1}, TypeError, "sensitivity must be a bool"),
        ({"max_events": 2**64}, cs.InvalidInputError, "max_events: must be <= 2**64 - 1"),
        ({"memory_budget": 0}, cs.InvalidInputError, "memory_budget: must be at least 1 byte"),
    ],
)
def test_simulate_errors_name_the_argument(
    kwargs: dict[str, object], exc: type[Exception], what: str
) -> None:
    args: dict[str, object] = {"axis": cs.Axis(2.0, 5.0, 1.0), "x0": (1.0, 0.0), "t_end": 1.0}
    args.update(kwargs)
    with refused(exc, what):
        cs.simulate(**args)  # type: ignore[arg-type]


def test_simulate_converts_any_argument_type_to_the_same_run() -> None:
    axis = cs.Axis(2.0, 5.0, 1.0)
    plain = cs.simulate(axis, (1.0, 0.0), 1.0)
    assert plain.axis is axis and plain.target == 0.0 and type(plain.target) is float
    # numpy scalars and arrays, a list, ints: the package's checks convert them.
    other = cs.simulate(
        axis,
        np.array([1, 0]),
        np.float64(1.0),
        target=np.float64(0.0),
        max_events=np.int64(1_000_000),
        memory_budget=10**12,
    )
    assert other.axis is axis and other.target == 0.0
    assert plain.t.tobytes() == other.t.tobytes() and plain.e.tobytes() == other.e.tobytes()
    assert repr(plain.summary()) == repr(other.summary())  # NaN outcomes compare as text
    loaded = pickle.loads(pickle.dumps(plain))
    assert loaded.axis == axis and loaded.target == 0.0 and len(loaded) == len(plain)


def test_simulate_runs_the_parameters_the_axis_holds_now() -> None:
    # The core's axis is kept for the parameters last simulated; parameters swapped under an
    # Axis (past its frozen fields) are converted and checked again, never taken for them.
    axis = cs.Axis(2.0, 5.0, 1.0)
    first = cs.simulate(axis, (1.0, 0.0), 1.0)
    object.__setattr__(axis, "_params", (2.0, 8.0, 1.0, 0.0))
    faster = cs.simulate(axis, (1.0, 0.0), 1.0)
    assert faster.t.tobytes() == cs.simulate(cs.Axis(2.0, 8.0, 1.0), (1.0, 0.0), 1.0).t.tobytes()
    assert faster.t.tobytes() != first.t.tobytes()
    object.__setattr__(axis, "_params", (2.0, 1.0, 1.0, 0.0))
    with raises_named(cs.InvalidParameterError, "alpha", "alpha"):
        cs.simulate(axis, (1.0, 0.0), 1.0)


def test_max_events_keeps_what_it_computed(torsional: cs.Axis) -> None:
    full = cs.simulate(torsional, (0.5, 1.5), 5.0)
    cut = cs.simulate(torsional, (0.5, 1.5), 5.0, max_events=10)
    assert cut.status == "max_events" and len(cut) == 12
    np.testing.assert_array_equal(cut.t[:11], full.t[:11])
    assert cut.t[-1] == cut.t[-2] and np.array_equal(cut.x[-1], cut.x[-2])
    assert cut.mode[-1] == "max_events"


def test_settle_only_run_terminates_at_certified_instant(torsional: cs.Axis) -> None:
    tr = cs.simulate(torsional, (0.5, 1.5), None, settle_tol=1e-2)
    assert tr.status == "settled" and tr.mode[-1] == "settled"
    thr = torsional.alpha * 1e-2
    assert tr.lyapunov(tr.t[-1]) == pytest.approx(thr, rel=1e-12)
    assert np.all(tr.lyapunov(tr.t[:-1]) > thr)
    # Whichever comes first: a short horizon ends it before settling.
    short = cs.simulate(torsional, (0.5, 1.5), 1.0, settle_tol=1e-2)
    assert short.status == "end"
    # Tiny tolerances need many events but still stop.
    tiny = cs.simulate(torsional, (0.5, 1.5), None, settle_tol=1e-9)
    assert tiny.status == "settled" and abs(tiny.e[-1, 0]) <= 1e-9


def test_origin_start() -> None:
    axis = cs.Axis(2.0, 5.0, 1.0, d=0.5)
    tr = cs.simulate(axis, (0.0, 0.0), 3.0)
    assert tr.kind.tolist() == ["start", "end"] and tr.mode.tolist() == ["rest", "end"]
    assert tr.control(1.0) == -0.5  # equivalent control cancels d
    tr = cs.simulate(axis, (0.0, 0.0), None, settle_tol=1e-6)
    assert tr.kind.tolist() == ["start", "settled"] and tr.t[-1] == 0.0


def test_long_horizon_never_hangs(torsional: cs.Axis) -> None:
    # Event counts grow like exp(b t / 3): a 1e4 s horizon stops on the guard.
    tr = cs.simulate(torsional, (0.5, 1.5), 1e4, max_events=50_000)
    assert tr.status == "max_events" and len(tr) == 50_002


def test_public_names() -> None:
    assert set(cs.__all__) >= {"Axis", "Reference", "Trajectory", "simulate"}
    for name in cs.__all__:
        obj = getattr(cs, name)
        if callable(obj):
            assert obj.__doc__, name

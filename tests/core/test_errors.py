"""The exception hierarchy: each error of the core reaches Python as its own class, a
``ValueError``, with the core's fields as attributes; named results cross the binding."""

from __future__ import annotations

import pickle
import sys
from pathlib import Path

import numpy as np
import pytest

import cruise_smc as cs
from cruise_smc import _core

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from errtools import raises_named


def test_the_classes_subclass_the_types_raised_before() -> None:
    for cls in (cs.InvalidParameterError, cs.InvalidInputError, cs.MemoryBudgetError):
        assert issubclass(cls, ValueError)
        assert issubclass(cls, cs.InvalidArgumentError)
        assert issubclass(cls, cs.CruiseSmcError)
    assert issubclass(cs.MemoryBudgetError, cs.InvalidInputError)
    assert not issubclass(cs.InvalidParameterError, cs.InvalidInputError)


def test_an_invalid_parameter_names_the_parameter_and_the_rule() -> None:
    with pytest.raises(cs.InvalidParameterError) as info:
        cs.Axis(-1.0, 5.0, 1.0)
    err = info.value
    assert err.name == "b"
    assert err.rule == "the viscous friction coefficient must be > 0, got b = -1"
    assert str(err) == f"invalid parameter b: {err.rule}"
    with pytest.raises(cs.InvalidParameterError) as info:
        cs.Axis(2.0, 1.0, 1.0)  # alpha <= b * beta: Theorem 5
    assert info.value.name == "alpha"
    assert "b*beta" in info.value.rule.replace(" ", "")


def test_an_invalid_input_names_the_input() -> None:
    axis = cs.Axis(2.0, 5.0, 1.0)
    with pytest.raises(cs.InvalidInputError) as info:
        cs.simulate(axis, (0.5, 0.0), -1.0)
    assert info.value.name == "t_end"
    assert not isinstance(info.value, cs.MemoryBudgetError)
    with pytest.raises(cs.InvalidInputError) as info:
        cs.simulate(axis, (0.5, 0.0), 1.0, memory_budget="lots")
    assert info.value.name == "memory_budget"
    assert "not a size" in info.value.rule


def test_a_request_above_the_budget_carries_needed_and_budget() -> None:
    axis = cs.Axis(2.0, 5.0, 1.0)
    with pytest.raises(cs.MemoryBudgetError) as info:
        cs.run_batch(np.zeros(10**6), 0.0, axis, t_end=1.0, memory_budget="1M")
    err = info.value
    assert err.name == "x1, x2"
    assert err.budget == 2**20
    assert err.needed == 10**6 * cs.batch.output_bytes()
    assert err.needed > err.budget
    assert f"needs {err.needed} bytes" in err.rule
    with pytest.raises(cs.MemoryBudgetError) as info:
        cs.simulate(axis, (0.5, 0.0), 1.0, max_events=10**9, memory_budget="1M")
    assert info.value.name == "max_events"
    assert info.value.needed == (10**9 + 2) * (_core.EVENT_BYTES + _core.ARRAY_BYTES)


def test_the_tests_check_of_a_refusal_can_fail() -> None:
    """``raises_named`` (``tests/errtools.py``, used across the tests) fails on another name,
    another rule, a subclass of the class it expects, or no error at all."""
    axis = cs.Axis(2.0, 5.0, 1.0)
    with raises_named(cs.InvalidParameterError, "b", "must be > 0"):
        cs.Axis(-1.0, 5.0, 1.0)
    for name, rule in (("alpha", "must be > 0"), ("b", "must be finite")):
        with pytest.raises(AssertionError), raises_named(cs.InvalidParameterError, name, rule):
            cs.Axis(-1.0, 5.0, 1.0)
    subclass = "MemoryBudgetError raised, not InvalidInputError"
    with pytest.raises(AssertionError, match=subclass), raises_named(cs.InvalidInputError, "n"):
        cs.simulate(axis, (0.5, 0.0), 1.0, max_events=10**6, memory_budget="1M")
    with pytest.raises(pytest.fail.Exception), raises_named(cs.InvalidParameterError, "b"):
        cs.Axis(1.0, 5.0, 1.0)


def test_errors_pickle_with_their_attributes() -> None:
    for err in (
        cs.InvalidParameterError("b", "must be > 0, got -1"),
        cs.InvalidInputError("x0", "must be finite"),
        cs.MemoryBudgetError("n", "needs 10 bytes", 10, 5),
    ):
        back = pickle.loads(pickle.dumps(err))
        assert type(back) is type(err)
        assert (back.name, back.rule, str(back)) == (err.name, err.rule, str(err))
    back = pickle.loads(pickle.dumps(cs.MemoryBudgetError("n", "r", 10, 5)))
    assert (back.needed, back.budget) == (10, 5)


def test_a_run_outcome_is_a_named_object() -> None:
    tr = cs.simulate(cs.Axis(2.0, 5.0, 1.0), (0.5, 0.0), 5.0)
    o = tr._run.outcome()
    assert isinstance(o, _core.Outcome)
    assert o.status == "end" and o.t_final == 5.0
    assert o.n_switches == tr.n_switches and o.basin == tr.basin
    assert (o.time_to_cruise, o.arrival_time) == (tr.time_to_cruise, tr.arrival_time)
    assert (o.e1_final, o.e2_final) == tuple(tr.e[-1])
    with pytest.raises(AttributeError):
        o.basin = 3  # type: ignore[misc]


def test_a_batch_slice_comes_back_named_and_read_only() -> None:
    x1 = np.linspace(-2.0, 2.0, 7)
    one = np.array([0.0])
    inputs = (x1, one, np.array([2.0]), np.array([5.0]), np.array([1.0]), one, one)
    res = _core.run_batch(
        inputs,
        2,
        4,
        t_end=5.0,
        settle_tol=None,
        stop_at_arrival=False,
        max_events=1000,
        flag_invalid=False,
        threads=1,
    )
    assert isinstance(res, _core.BatchOutcomes)
    assert len(res) == 4 and res.count == 4 and res.ran == ((0, 4),)
    assert not res.interrupted and res.gradients is None
    whole = cs.run_batch(x1, 0.0, cs.Axis(2.0, 5.0, 1.0), t_end=5.0)
    assert np.array_equal(res.basin, whole.basin[2:6])
    assert np.array_equal(res.n_switches, whole.n_switches[2:6])
    assert res.basin is res.basin  # made once
    with pytest.raises(ValueError, match="read-only"):
        res.t_final[0] = 1.0

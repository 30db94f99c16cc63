"""Loaded robot runs are validated as strictly as computed ones: a run pickles with its
inputs and its load simulates it again, the core refusing the first column and row that
differ; 500 seeded mutations of a pickled run each either raise a clear error or give back
the run bit for bit."""

from __future__ import annotations

import pickle
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest

import cruise_smc as cs
from cruise_smc import _pickled
from cruise_smc import robot as rb

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
import picklefuzz
from errtools import raises_named

ARRAYS = ("t", "q", "dq", "tau", "u", "sigma", "mode_code", "event_t", "event_axis")
ARRAYS += ("event_kind_code", "event_q", "event_dq", "event_mode_code")


def _arrays(tr: rb.RobotTrajectory) -> dict[str, Any]:
    out: dict[str, Any] = {name: getattr(tr, name) for name in ARRAYS}
    out.update(steps=tr.steps, status=tr.status, targets=tr.targets)
    out["axes"] = tuple(a.params[:3] for a in tr.axes)  # the law's (b, alpha, beta); d is 0
    return out


def _example8_disturbed() -> rb.RobotTrajectory:
    axes = [
        cs.Axis(b, a, s)
        for b, a, s in zip(rb.EXAMPLE8_B, rb.EXAMPLE8_ALPHA, rb.EXAMPLE8_BETA, strict=True)
    ]
    return rb.simulate(
        rb.CartesianRobot(),
        axes,
        np.zeros(3),
        np.zeros(3),
        2.0,
        targets=list(rb.EXAMPLE8_TARGETS),
        disturbance=rb.Disturbance.sinusoid([0.1, 0.0, 0.2], 3.0),
        samples=6,
    )


def test_500_mutations_of_a_pickled_run_are_refused_or_give_the_run_back() -> None:
    seen = picklefuzz.check_loads(_example8_disturbed(), _arrays, 500, seed=40)
    assert seen["refused:InvalidInputError"] >= 150, seen


def test_mutations_of_a_tracking_run() -> None:
    tr = rb.simulate(
        rb.TwoLinkArm(epsilon=0.3),
        [cs.Axis(2.0, 3.0, 0.5)] * 2,
        [0.0, 0.0],
        [0.0, 0.0],
        1.5,
        targets=[cs.Reference.cosine(0.5, 1.0), -0.8],
        samples=5,
    )
    seen = picklefuzz.check_loads(tr, _arrays, 200, seed=41)
    assert seen["refused:InvalidInputError"] >= 50, seen


def test_a_loaded_run_is_its_inputs_replay() -> None:
    tr = rb.example8(2.0, samples=5)
    load, (run, packed) = tr.__reduce__()
    back = load(run, packed)
    assert back.steps == tr.steps and np.array_equal(back.q, tr.q)
    inputs = tr._inputs

    def with_inputs(**change: Any) -> Any:
        return load(run, _pickled.pack(inputs._replace(**change)))

    # The last sample's q1 set to -123: the replay gives the run's own value back.
    q = np.array(tr.q)
    q[-1, 0] = -123.0
    forged = (*run[:1], (q.shape, q.tobytes()), *run[2:])
    with raises_named(cs.InvalidInputError, "sample_q", "row 4 is not the run's replay", "-123"):
        load(forged, packed)
    # Inputs changed beside the run: another target, another start, another law.
    with raises_named(cs.InvalidInputError, "sample_q", "row 1 is not the run's replay"):
        with_inputs(targets=(1.3, -0.5, -0.1))
    with raises_named(cs.InvalidInputError, "sample_q", "row 0 is not the run's replay"):
        with_inputs(q0=np.array([1e-9, 0.0, 0.0]))
    with raises_named(cs.InvalidInputError, "sample_q", "row 1 is not the run's replay"):
        with_inputs(axes=(cs.Axis(1.3, 1.1, 0.5), *inputs.axes[1:]))
    with pytest.raises(TypeError, match="axes must be a tuple"):
        with_inputs(axes=list(inputs.axes))
    with raises_named(cs.InvalidInputError, "inputs.samples", "are not an array of shape"):
        load(run, (*packed[:12], ((5,), b"\0" * 39), *packed[13:]))


def test_a_run_wrapped_by_hand_does_not_pickle() -> None:
    tr = rb.example8(1.0, samples=3)
    with pytest.raises(pickle.PicklingError, match="inputs of its run"):
        pickle.dumps(rb.RobotTrajectory(tr._run, tr.axes, tr.targets))

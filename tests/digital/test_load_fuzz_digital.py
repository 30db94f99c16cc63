"""Loaded digital runs are validated as strictly as computed ones: the core replays the loop
from the run's start with its configuration (the noise seed included) and reference, and
refuses any state, envelope or end state that the replay does not give back, naming the
first sample; 500 seeded mutations of a pickled run each either raise a clear error or give
back the run bit for bit."""

from __future__ import annotations

import dataclasses
import pickle
import sys
from pathlib import Path
from typing import Any

import numpy as np

import cruise_smc as cs
from cruise_smc import digital as dg

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
import picklefuzz
from errtools import raises_named

ARRAYS = ("t", "x", "y", "estimate", "u", "relay", "reference", "envelope", "x_end", "e")


def _arrays(tr: dg.DigitalTrajectory) -> dict[str, Any]:
    out: dict[str, Any] = {name: getattr(tr, name) for name in (*ARRAYS, "other", "other_end")}
    out.update(t_end=tr.t_end, params=tr.axis.params, settings=tr.settings)
    out["metrics"] = tuple(vars(tr.metrics()).values())
    return out


def _tracking() -> dg.DigitalTrajectory:
    """A tracking run with quantization, seeded noise and the delay: every part of the
    configuration matters to its samples."""
    return dg.simulate(
        dg.torsional_axis(),
        (0.0, 0.0),
        1.0,
        target=cs.Reference.cosine(1.0, 1.0),
        counts_per_rev=16000,
        noise_std=1e-4,
        seed=7,
        delay=True,
    )


def test_500_mutations_of_a_pickled_run_are_refused_or_give_the_run_back() -> None:
    seen = picklefuzz.check_loads(_tracking(), _arrays, 500, seed=30)
    assert seen["refused:InvalidInputError"] >= 150, seen


def test_mutations_of_a_run_with_backlash() -> None:
    tr = dg.simulate(dg.torsional_axis(), (0.5, 1.5), 1.0, backlash=0.01, measure="load")
    seen = picklefuzz.check_loads(tr, _arrays, 200, seed=31)
    assert seen["refused:InvalidInputError"] >= 50, seen


def _rebuilt(tr: dg.DigitalTrajectory, **change: np.ndarray) -> Any:
    """The core run rebuilt from its arguments with some arrays changed."""
    run_type, args = tr._run.__reduce__()
    names = ("config", "t_end", "target", "t", "x", "y", "estimate", "u", "relay")
    names += ("reference", "envelope", "x_end", "other", "other_end")
    given = dict(zip(names, args, strict=True))
    return run_type(**{**given, **change})


def _edit(a: np.ndarray, index: tuple[int, ...] | int, value: float) -> np.ndarray:
    out = a.copy()
    out[index] = value
    return out


def test_the_replay_names_the_first_sample_it_does_not_give_back() -> None:
    tr = dg.example10()
    x = tr.x
    with raises_named(cs.InvalidInputError, "x", "x[50] is not the loop's", "1e308"):
        _rebuilt(tr, x=_edit(x, (50, 1), 1e308))
    last = len(tr) - 1
    with raises_named(cs.InvalidInputError, "x", f"x[{last}] is not the loop's"):
        _rebuilt(tr, x=_edit(x, (last, 0), np.nextafter(x[last, 0], 1.0)))
    env = tr.envelope
    with raises_named(cs.InvalidInputError, "envelope", "envelope[100] is not the loop's"):
        _rebuilt(tr, envelope=_edit(env, (100, 3), env[100, 3] + 1e-12))
    with raises_named(cs.InvalidInputError, "x_end", "is not the loop's"):
        _rebuilt(tr, x_end=_edit(tr.x_end, 0, tr.x_end[0] + 1e-15))
    # A start one ulp away is another run: its first part that moves is named.
    with raises_named(cs.InvalidInputError, "envelope", "envelope[0] is not the loop's"):
        _rebuilt(tr, x=_edit(x, (0, 1), np.nextafter(x[0, 1], 2.0)))
    # The noise comes from the seed: the measurements of another seed are refused.
    noisy = dg.example10(noise_std=1e-3, seed=3)
    other = dg.example10(noise_std=1e-3, seed=4)
    with raises_named(cs.InvalidInputError, "y", "y[0] is not the loop's"):
        _rebuilt(noisy, y=other.y, estimate=other.estimate)


def test_a_reference_and_the_settings_must_be_the_run_s() -> None:
    tr = dg.example11()
    back = pickle.loads(pickle.dumps(tr))
    assert back.target == tr.target
    with raises_named(cs.InvalidInputError, "target", "at instant 0, the run holds"):
        dg.DigitalTrajectory(tr.axis, cs.Reference.cosine(1.0, 1.0 + 1e-9), tr.settings, tr._run)
    # A setting the core's configuration keeps without using it (no backlash here).
    moved = dataclasses.replace(tr.settings, load_fraction=0.7)
    with raises_named(cs.InvalidInputError, "settings", "load_fraction or measure differs"):
        dg.DigitalTrajectory(tr.axis, tr.target, moved, tr._run)
    # cos(-t) is cos(t) to the bit: the same reference rows, so the same run.
    same = dg.DigitalTrajectory(tr.axis, cs.Reference.cosine(1.0, -1.0), tr.settings, tr._run)
    assert same._run is tr._run
    # A reference's parts are loaded through their constructors.
    blob = pickle.dumps(tr)
    order = b"K\x02\x87"  # the order 2 of the acceleration's cosine, then TUPLE3
    assert blob.count(order) == 1
    with raises_named(cs.InvalidInputError, "order", "must be 0, 1 or 2, got 255"):
        pickle.loads(blob.replace(order, b"K\xff\x87"))

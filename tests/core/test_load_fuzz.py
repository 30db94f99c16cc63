"""Loaded exact runs are validated as strictly as computed ones: an axis goes through its
constructor, a trajectory's run is replayed by the core from its start and stopping rules,
and 500 seeded mutations of a pickled run (byte flips, truncations, float edits, code and
length bytes, opcodes) each either raise a clear error or give back the run bit for bit."""

from __future__ import annotations

import pickle
import struct
import sys
from pathlib import Path
from typing import Any

import numpy as np

import cruise_smc as cs

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
import picklefuzz
from errtools import raises_named


def _arrays(tr: cs.Trajectory) -> dict[str, Any]:
    names = ("t", "e", "x", "kind_codes", "mode_codes")
    out: dict[str, Any] = {name: getattr(tr, name) for name in names}
    out.update(status=tr.status, params=tr.axis.params, target=tr.target)
    if tr.has_sensitivity:
        out.update(sensitivity=tr.sensitivity, flags=tr.sensitivity_flags)
    return out


def _run(**kw: Any) -> cs.Trajectory:
    return cs.simulate(cs.Axis.from_physical(0.0206, 0.05, 0.1, 1.0), (0.5, 1.5), 5.0, **kw)


def test_500_mutations_of_a_pickled_run_are_refused_or_give_the_run_back() -> None:
    seen = picklefuzz.check_loads(_run(settle_tol=1e-3), _arrays, 500, seed=20)
    # The replay refuses what the stream carries: float and code edits of the events.
    assert seen["refused:InvalidInputError"] >= 150, seen
    assert sum(seen.values()) - seen["unraisable"] == 500


def test_mutations_of_a_run_with_sensitivities_and_a_target() -> None:
    tr = cs.simulate(cs.Axis(2.0, 5.0, 1.0, 0.3), (1.5, -0.5), 8.0, target=0.25, sensitivity=True)
    seen = picklefuzz.check_loads(tr, _arrays, 200, seed=21)
    assert seen["refused:InvalidInputError"] >= 50, seen


def test_the_oracle_tells_another_run_from_the_run() -> None:
    # The check compares every array bit for bit: a run one ulp away at its start differs.
    a, b = _run(), cs.simulate(_run().axis, (0.5, np.nextafter(1.5, 2.0)), 5.0)
    bits = picklefuzz.bits
    assert any(bits(v) != bits(_arrays(b)[k]) for k, v in _arrays(a).items())
    assert all(
        bits(v) == bits(_arrays(pickle.loads(pickle.dumps(a)))[k]) for k, v in _arrays(a).items()
    )


def _binfloat(v: float) -> bytes:
    """The pickle opcode of the float ``v`` (``BINFLOAT``, big-endian)."""
    return b"G" + struct.pack(">d", v)


def test_an_axis_pickle_goes_through_the_constructor() -> None:
    axis = cs.Axis(2.0, 5.0, 1.0, 0.5)
    assert pickle.loads(pickle.dumps(axis)) == axis
    assert axis.__reduce__() == (cs.Axis, (2.0, 5.0, 1.0, 0.5))
    blob = pickle.dumps(axis)
    assert blob.count(_binfloat(2.0)) == 1
    for b, rule in ((-1.0, "must be > 0"), (float("inf"), "must be finite")):
        with raises_named(cs.InvalidParameterError, "b", rule):
            pickle.loads(blob.replace(_binfloat(2.0), _binfloat(b)))
    # A trajectory's axis is restored through the same constructor: a b of inf is refused
    # (the run's own parameters are checked against the axis as well).
    tr = _run()
    blob = pickle.dumps(tr)
    assert blob.count(_binfloat(tr.axis.b)) == 2
    with raises_named(cs.InvalidParameterError, "b", "must be finite"):
        pickle.loads(blob.replace(_binfloat(tr.axis.b), _binfloat(float("inf")), 1))
    with raises_named(cs.InvalidInputError, "run", "are not those of axis"):
        pickle.loads(blob.replace(_binfloat(tr.axis.b), _binfloat(2.5), 1))


def test_a_tracked_reference_must_give_the_run_its_values_at_the_events() -> None:
    """A run tracking a reference pickles the reference's values at its events: a reference
    with another rate (equal at t = 0, so the start check passes) is refused on load, and 300
    mutations of such a pickle are refused or give the run back bit for bit."""
    tr = _run(target=cs.Reference.cosine(1.0, 1.0))
    blob = pickle.dumps(tr)
    assert blob.count(_binfloat(1.0)) >= 2  # the cosine's amplitude and omega
    fn, args = tr.__reduce__()
    with raises_named(cs.InvalidInputError, "target", "does not give the run's values"):
        fn(args[0], cs.Reference.cosine(1.0, 1.5), *args[2:])
    with raises_named(cs.InvalidInputError, "target", "go with it, and only with it"):
        fn(*args[:3])
    back = pickle.loads(blob)
    assert all(
        picklefuzz.bits(v) == picklefuzz.bits(_arrays(back)[k])
        for k, v in _arrays(tr).items()
        if k != "target"
    )
    seen = picklefuzz.check_loads(tr, _arrays, 300, seed=22)
    assert seen["refused:InvalidInputError"] >= 75, seen

"""SPEC §7: the public high-precision reference, matched to 1e-11 through the Python API.

An extra check on top of the project's own tests, on the copy of the reference kept in the
repository (``tests/data/axis_events.json``: event lists computed at 40 significant digits,
stored as 20-digit decimal strings, for the paper's examples, a disturbed case and edge cases).
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

import cruise_smc as cs

REF = Path(__file__).resolve().parents[1] / "data" / "axis_events.json"


def _load() -> dict[str, Any]:
    data: dict[str, Any] = json.loads(REF.read_text())
    return data


def _axis(p: dict[str, Any]) -> cs.Axis:
    return cs.Axis(float(p["b"]), float(p["alpha"]), float(p["beta"]), float(p["d"]))


def _assert_close(got: np.ndarray, want: np.ndarray, what: str) -> None:
    scale = np.maximum(1.0, np.abs(want))
    err = np.max(np.abs(got - want) / scale)
    assert err <= 1e-11, f"{what}: max scaled error {err:.3g}"


def test_event_cases() -> None:
    cases = _load()["cases"]
    assert len(cases) >= 10
    for i, case in enumerate(cases):
        x0 = [float(v) for v in case["x0"]]
        tr = cs.simulate(_axis(case["params"]), x0, float(case["t_end"]))
        ev = case["events"]
        assert len(tr) == len(ev), f"case {i}: event count"
        assert tr.kind.tolist() == [e[3] for e in ev], f"case {i}: kinds"
        assert tr.mode.tolist() == [e[4] for e in ev], f"case {i}: modes"
        want = np.array([[float(v) for v in e[:3]] for e in ev])
        _assert_close(tr.t, want[:, 0], f"case {i} times")
        _assert_close(tr.e, want[:, 1:], f"case {i} states")


def test_settle_cases() -> None:
    for i, case in enumerate(_load()["settle_cases"]):
        x0 = [float(v) for v in case["x0"]]
        t_end = float(case["t_end"]) if "t_end" in case else None
        tr = cs.simulate(_axis(case["params"]), x0, t_end, settle_tol=float(case["settle_tol"]))
        assert tr.status == "settled", f"settle case {i}"
        want = np.array([float(case["t"]), float(case["x1"]), float(case["x2"])])
        got = np.array([tr.t[-1], tr.e[-1, 0], tr.e[-1, 1]])
        _assert_close(got, want, f"settle case {i}")

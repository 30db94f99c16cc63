"""Ctrl-C (SIGINT) and the memory budget for robot runs.

The long calls run in child processes (``tests/sigint.py``) and are sent SIGINT: a robot run
(built-in model, and a :class:`~cruise_smc.robot.PythonModel` whose callables the guard's
worker calls back into Python) raises ``KeyboardInterrupt`` and leaves the process sound. The
bound on the time to return is a hang detector, not a benchmark
(``benches/bench_interrupt.py`` measures it).
"""

from __future__ import annotations

import re
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).parent))
from sigint import ROBOT_CASES, interrupt

import cruise_smc as cs
import cruise_smc.robot as rb
from cruise_smc import memory

#: Seconds from SIGINT to return beyond which a call counts as hung.
HANG = 10.0
EX8_END = ["end", [1.2, -0.5, -0.1]]


def _axes() -> list[cs.Axis]:
    return [
        cs.Axis(b, a, s)
        for b, a, s in zip(rb.EXAMPLE8_B, rb.EXAMPLE8_ALPHA, rb.EXAMPLE8_BETA, strict=True)
    ]


# -- robot runs ---------------------------------------------------------------------------
def test_robot_run_raises_keyboard_interrupt_and_leaves_the_process_sound() -> None:
    got = interrupt(ROBOT_CASES["robot_simulate"], delay=0.5)
    assert got.returncode == 0, got.stderr
    assert got.result == {"raised": "KeyboardInterrupt", "after": EX8_END}, got.stdout
    assert got.seconds is not None and got.seconds < HANG
    assert "PanicException" not in got.stderr


def test_python_model_run_raises_keyboard_interrupt_and_its_worker_stops() -> None:
    got = interrupt(ROBOT_CASES["robot_python_model"], delay=0.5)
    assert got.returncode == 0, got.stderr
    r = got.result
    assert r["raised"] == "KeyboardInterrupt", got.stdout + got.stderr
    assert got.seconds is not None and got.seconds < HANG
    # The worker called back into Python before SIGINT, and never after the call returned.
    assert r["calls"] > 0
    assert r["later"] == r["calls"]
    assert r["after"] == EX8_END
    assert "PanicException" not in got.stderr


def test_a_run_above_the_budget_is_refused_before_it_starts(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    plant = rb.CartesianRobot()
    args: tuple[Any, ...] = (plant, _axes(), np.zeros(3), np.zeros(3), 10.0)
    kw: dict[str, Any] = {"targets": list(rb.EXAMPLE8_TARGETS)}
    # Example 8 with the defaults fits the default budget.
    assert rb.example8(10.0).status == "end"
    assert rb.simulate(*args, **kw).status == "end"
    # 2**63 events: refused by any budget, before any work (max_steps would allow hours).
    with pytest.raises(ValueError) as exc:
        rb.simulate(*args, **kw, max_events=2**63, max_steps=10**12)
    msg = str(exc.value)
    assert msg.startswith("invalid input max_events: a robot run of 3 degrees of freedom")
    per = re.search(r"x (\d+) bytes per event \+ 501 x (\d+) bytes per sample", msg)
    assert per is not None, msg
    need = (2**63 + 2) * int(per[1]) + 501 * int(per[2])
    assert f"needs {need} bytes" in msg, msg
    assert f"memory budget of {memory.budget()} bytes" in msg, msg
    # The per-call budget, in bytes or as a size; the refusal names what takes the most.
    with pytest.raises(ValueError, match=r"max_events: .*budget of 1048576 bytes .*memory_budget="):
        rb.simulate(*args, **kw, memory_budget="1M")
    need = rb.simulate(*args, **kw, memory_budget=10**9)  # fits
    assert need.status == "end"
    with pytest.raises(ValueError, match=r"^invalid input samples: .* 10000000 samples needs"):
        rb.simulate(*args, **kw, samples=10**7, max_events=10, memory_budget="1G")
    # The environment variable, when no per-call value is given.
    monkeypatch.setenv(memory.ENV, "64k")
    with pytest.raises(ValueError, match=r"budget of 65536 bytes .*from CRUISE_SMC_MEMORY_BUDGET"):
        rb.simulate(*args, **kw)
    assert rb.simulate(*args, **kw, memory_budget="1G").status == "end"
    with pytest.raises(TypeError, match="memory_budget must be bytes"):
        rb.simulate(*args, **kw, memory_budget=1.5)  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="invalid input memory_budget"):
        rb.simulate(*args, **kw, memory_budget=0)


def test_the_refusal_counts_the_degrees_of_freedom() -> None:
    # A 1-DOF run of max_events events needs less than a 3-DOF one: the bytes per event
    # grow with n (positions, velocities and modes per event).
    def need(plant: Any, axes: list[cs.Axis], n: int) -> int:
        with pytest.raises(ValueError) as exc:
            rb.simulate(plant, axes, np.zeros(n), np.zeros(n), 1.0, max_events=2**40)
        return int(str(exc.value).split(" needs ")[1].split()[0])

    one = need(rb.TorsionalPlant(), [cs.Axis(2.0, 3.0, 0.5)], 1)
    three = need(rb.CartesianRobot(), _axes(), 3)
    assert 0 < one < three

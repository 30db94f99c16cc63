"""Ctrl-C (SIGINT) and the memory budget for robot runs, ``cruise-smc reproduce`` and
``cruise-smc simulate``.

The long calls run in child processes (``tests/sigint.py``) and are sent SIGINT: a robot run
(built-in model, and a :class:`~cruise_smc.robot.PythonModel` whose callables the guard's
worker calls back into Python) raises ``KeyboardInterrupt`` and leaves the process sound;
``reproduce`` exits 130, says which steps completed and where their files are, and writes no
report; ``simulate`` exits 130 and writes no file. The bound on the time to return is a hang
detector, not a benchmark (``benches/bench_interrupt.py`` measures it).
"""

from __future__ import annotations

import contextlib
import dataclasses
import re
import signal
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from errtools import raises_named
from sigint import ROBOT_CASES, cli_case, interrupt, reproduce_case

import cruise_smc as cs
import cruise_smc.reproduce as rp
import cruise_smc.robot as rb
from cruise_smc import cli, memory
from cruise_smc.reproduce.base import _pyplot, _save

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
    with raises_named(
        cs.MemoryBudgetError, "max_events", "a robot run of 3 degrees of freedom"
    ) as exc:
        rb.simulate(*args, **kw, max_events=2**63, max_steps=10**12)
    rule = exc.value.rule
    per = re.search(r"x (\d+) bytes per event \+ 501 x (\d+) bytes per sample", rule)
    assert per is not None, rule
    need = (2**63 + 2) * int(per[1]) + 501 * int(per[2])
    assert (exc.value.needed, exc.value.budget) == (need, memory.budget())
    assert f"needs {need} bytes" in rule, rule
    assert f"memory budget of {memory.budget()} bytes" in rule, rule
    # The per-call budget, in bytes or as a size; the refusal names what takes the most.
    with raises_named(
        cs.MemoryBudgetError, "max_events", "budget of 1048576 bytes", "memory_budget="
    ):
        rb.simulate(*args, **kw, memory_budget="1M")
    need = rb.simulate(*args, **kw, memory_budget=10**9)  # fits
    assert need.status == "end"
    with raises_named(cs.MemoryBudgetError, "samples", "10000000 samples needs"):
        rb.simulate(*args, **kw, samples=10**7, max_events=10, memory_budget="1G")
    # The environment variable, when no per-call value is given.
    monkeypatch.setenv(memory.ENV, "64k")
    with raises_named(
        cs.MemoryBudgetError, "max_events", "budget of 65536 bytes", "from CRUISE_SMC_MEMORY_BUDGET"
    ):
        rb.simulate(*args, **kw)
    assert rb.simulate(*args, **kw, memory_budget="1G").status == "end"
    with pytest.raises(TypeError, match="memory_budget must be bytes"):
        rb.simulate(*args, **kw, memory_budget=1.5)  # type: ignore[arg-type]
    with raises_named(cs.InvalidInputError, "memory_budget", "must be at least 1 byte"):
        rb.simulate(*args, **kw, memory_budget=0)


def test_the_refusal_counts_the_degrees_of_freedom() -> None:
    # A 1-DOF run of max_events events needs less than a 3-DOF one: the bytes per event
    # grow with n (positions, velocities and modes per event).
    def need(plant: Any, axes: list[cs.Axis], n: int) -> int:
        with raises_named(cs.MemoryBudgetError, "max_events") as exc:
            rb.simulate(plant, axes, np.zeros(n), np.zeros(n), 1.0, max_events=2**40)
        return exc.value.needed

    one = need(rb.TorsionalPlant(), [cs.Axis(2.0, 3.0, 0.5)], 1)
    three = need(rb.CartesianRobot(), _axes(), 3)
    assert 0 < one < three


# -- cruise-smc reproduce -----------------------------------------------------------------
def test_reproduce_interrupted_exits_130_and_writes_no_report(tmp_path: Path) -> None:
    out = tmp_path / "r"
    out.mkdir()
    (out / "report.md").write_text("an earlier run's report", encoding="utf-8")
    # SIGINT 1 s into the slow step (its sweep would take minutes), after two quick ones.
    got = interrupt(reproduce_case(out, ["example9", "phase_plane", "slow"]), delay=1.0)
    assert got.result == {"rc": 130}, got.stdout + got.stderr
    assert got.seconds is not None and got.seconds < HANG
    err = got.stderr
    assert (
        f"reproduce: interrupted during step slow; 2 of 3 steps completed, their figures in "
        f"{out}; no report written" in err
    ), err
    assert "completed example9: fig7_torsional.png" in err
    assert "completed phase_plane: fig8_phase_plane.png" in err
    assert "not run: slow" in err
    # Nothing that looks like a report (the earlier one is gone too), no half-written file.
    assert sorted(p.name for p in out.iterdir()) == ["fig7_torsional.png", "fig8_phase_plane.png"]


def _fake_step(monkeypatch: pytest.MonkeyPatch, run: Any, key: str = "fake") -> None:
    monkeypatch.setattr(rp, "STEPS", (*rp.STEPS, rp.Step(key, "A fake step", run, rp.ENGINE_EXACT)))


def test_an_interrupted_step_leaves_none_of_its_figures(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    def step(settings: rp.Settings) -> rp.StepResult:
        plt = _pyplot()
        _save(plt.figure(), settings, "fake.png")
        raise KeyboardInterrupt

    _fake_step(monkeypatch, step)
    with pytest.raises(rp.ReproduceInterrupted) as exc:
        rp.reproduce(tmp_path, quick=True, steps=["example9", "fake"], progress=False)
    stop = exc.value
    assert isinstance(stop, KeyboardInterrupt)
    assert [r.key for r in stop.completed] == ["example9"]
    assert (stop.interrupted, stop.not_run, stop.out) == ("fake", ("fake",), tmp_path)
    assert "interrupted during step fake; completed: example9; not run: fake" in str(stop)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["fig7_torsional.png"]


def test_a_step_whose_call_swallowed_ctrl_c_counts_as_not_run(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    # As a Monte Carlo sweep does: Ctrl-C arrives during the call, which returns a partial
    # result instead of raising. The step must not count as complete.
    def step(settings: rp.Settings) -> rp.StepResult:
        with contextlib.suppress(KeyboardInterrupt):
            signal.raise_signal(signal.SIGINT)
        return rp.StepResult("swallow", "A step", {"n": 1}, (), ())

    before = signal.getsignal(signal.SIGINT)
    if not callable(before):
        pytest.skip("SIGINT is ignored here: no handler to raise KeyboardInterrupt")
    _fake_step(monkeypatch, step, "swallow")
    with pytest.raises(rp.ReproduceInterrupted) as exc:
        rp.reproduce(tmp_path, quick=True, steps=["swallow", "example9"], progress=False)
    assert exc.value.completed == ()
    assert exc.value.not_run == ("swallow", "example9")
    assert not any(tmp_path.iterdir())
    # The handler in place before reproduce is back, and a later run is not affected.
    assert signal.getsignal(signal.SIGINT) is before
    report = rp.reproduce(tmp_path, quick=True, steps=["example9"], progress=False)
    assert report.markdown.exists() and report.numbers.exists()


def test_a_sweep_stops_when_ctrl_c_reaches_a_chunk_as_it_completes(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    # The race behind a sweep step that would not stop: Ctrl-C reaches the batch of a chunk
    # after its last samples started, so every sample ran and the batch says interrupted=True.
    # The sweep must stop there rather than run the remaining chunks.
    from cruise_smc import montecarlo as mc

    calls = [0]
    real = mc.run_batch

    def batch(*args: Any, **kw: Any) -> Any:
        calls[0] += 1
        res = real(*args, **kw)
        # Call 1 checks the spec on one sample; 2 and 3 are the first two chunks.
        return dataclasses.replace(res, interrupted=True) if calls[0] == 3 else res

    monkeypatch.setattr(mc, "run_batch", batch)
    spec = {"x1": mc.Uniform(-2, 2), "x2": 0.0, "b": 2.427, "alpha": 4.854, "beta": 1.0}
    part = mc.monte_carlo(spec, 30, seed=1, t_end=10.0, chunk_size=10, progress=False)
    assert calls[0] == 3  # the third chunk never ran
    assert part.outcomes.interrupted is True
    assert part.n_completed == 10
    assert part.completed[:10].all() and not part.completed[10:].any()


# -- cruise-smc simulate ------------------------------------------------------------------
def test_cli_simulate_interrupted_exits_130_and_writes_no_file(tmp_path: Path) -> None:
    csv = tmp_path / "events.csv"
    args = ["simulate", "--t-end", "1e9", "--max-events", "10000000", "--csv", str(csv)]
    got = interrupt(cli_case(args), delay=0.3, timeout=120)
    assert got.result == {"rc": 130}, got.stdout + got.stderr
    assert got.seconds is not None and got.seconds < HANG
    assert "cruise-smc simulate: interrupted; no file written" in got.stderr
    assert not any(tmp_path.iterdir())


def test_cli_simulate_writes_its_files_whole(tmp_path: Path) -> None:
    csv = tmp_path / "events.csv"
    assert cli.main(["simulate", "--t-end", "5", "--csv", str(csv), "--print-events", "2"]) == 0
    assert csv.read_text(encoding="utf-8").startswith("t,x1,x2,e1,e2,kind,mode\n")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["events.csv"]

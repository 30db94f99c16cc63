"""The memory budget (``cruise_smc.memory``, ``smc_core::memory``): requests above it are
refused before any work, naming the argument, the bytes needed and the budget."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

import cruise_smc as cs
from cruise_smc import cli, memory
from cruise_smc.montecarlo import Uniform, monte_carlo

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from errtools import raises_named


@pytest.fixture
def axis() -> cs.Axis:
    return cs.Axis.from_physical(inertia=0.0206, damping=0.05, torque=0.1, cruise_speed=1.0)


def test_budget_sources(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delenv(memory.ENV, raising=False)
    phys = memory.physical_memory()
    if phys is not None:
        assert memory.budget() == phys // 2
    else:
        assert memory.budget() == 4 << 30
    assert memory.budget("1.5G") == 3 << 29
    assert memory.budget(12345) == 12345
    monkeypatch.setenv(memory.ENV, "64M")
    assert memory.budget() == 64 << 20
    assert memory.budget("1k") == 1024  # the per-call value wins
    monkeypatch.setenv(memory.ENV, "plenty")
    with raises_named(cs.InvalidInputError, memory.ENV, "not a size"):
        memory.budget()
    with pytest.raises(TypeError, match="memory_budget must be bytes"):
        memory.budget(1.5)  # type: ignore[arg-type]
    with raises_named(cs.InvalidInputError, "memory_budget", "must be at least 1 byte"):
        memory.budget(0)


def test_max_events_2_to_the_63_is_refused() -> None:
    per_event = memory.EVENT_BYTES + memory.ARRAY_BYTES
    needed = (2**63 + 2) * per_event
    with raises_named(
        cs.MemoryBudgetError, "max_events", f"{needed} bytes", "memory budget of"
    ) as info:
        memory.check_events(2**63)
    assert info.value.needed == needed
    assert memory.check_events(cs.DEFAULT_MAX_EVENTS) == (cs.DEFAULT_MAX_EVENTS + 2) * per_event


def test_the_budget_counts_the_arrays_a_run_makes_on_access() -> None:
    """A run accepted under a budget stays under it once its arrays are read: the check of
    max_events counts the bytes of t, e, x (and the reference it is made from), the codes
    and the names, which are these arrays' own sizes."""
    axis = cs.Axis(2.0, 5.0, 1.0)
    tr = cs.simulate(axis, (0.5, 1.5), 5.0)
    n = len(tr)
    made = sum(a.nbytes for a in (tr.t, tr.e, tr.x, tr.kind, tr.mode, tr.kind_codes, tr.mode_codes))
    assert made + 16 * n == memory.ARRAY_BYTES * n  # 16: the xd, vd that x is made from
    # max_events = 10**6 holds in 200 MB only with its arrays counted in full.
    per_event = memory.EVENT_BYTES + memory.ARRAY_BYTES
    budget = (10**6 + 2) * per_event
    cs.simulate(axis, (0.5, 1.5), 1.0, max_events=10**6, memory_budget=budget)
    with raises_named(cs.MemoryBudgetError, "max_events", f"{budget + per_event} bytes"):
        cs.simulate(axis, (0.5, 1.5), 1.0, max_events=10**6 + 1, memory_budget=budget)


@pytest.mark.parametrize("share", ["150%", "100.5%", "1e400%"])
def test_a_percentage_above_100_is_refused(share: str, monkeypatch: pytest.MonkeyPatch) -> None:
    with raises_named(cs.InvalidInputError, "memory_budget", "at most 100%", share):
        memory.budget(share)
    monkeypatch.setenv(memory.ENV, share)
    with raises_named(cs.InvalidInputError, memory.ENV, "at most 100%"):
        memory.budget()
    if memory.physical_memory() is not None:
        assert abs(memory.budget("100%") - memory.physical_memory()) <= 1


def test_batches_and_grids_are_refused_before_any_work(axis: cs.Axis) -> None:
    x = np.linspace(-1, 1, 100)
    with raises_named(
        cs.MemoryBudgetError,
        "x1, x2",
        "a batch of shape 100 needs 6600 bytes",
        "100 x 66 bytes",
        "memory budget of 1000 bytes",
        "from memory_budget=",
    ) as info:
        cs.run_batch(x, 0.0, axis, t_end=1.0, memory_budget=1000)
    assert (info.value.needed, info.value.budget) == (6600, 1000)
    cs.run_batch(x, 0.0, axis, t_end=1.0, memory_budget=6600)  # exactly the budget is fine
    # A 10^6 x 10^6 grid would need ~82 TB: refused at once, nothing allocated.
    g = np.linspace(-3, 3, 10**6)
    for fn in (cs.classify, cs.classify_analytic):
        with raises_named(cs.MemoryBudgetError, "x1, x2", "of shape 1000000 x 1000000"):
            fn(axis, g[None, :], g[:, None])
    # The simulated map reads its grids in place: only its labels (1 byte a cell) count.
    with raises_named(cs.MemoryBudgetError, "x1, x2", "10000 x 1 bytes") as info:
        cs.basin_map(axis, x, x, memory_budget="5k")
    assert (info.value.needed, info.value.budget) == (10_000, 5 << 10)
    with raises_named(cs.MemoryBudgetError, "x1, x2", "10000 x 17 bytes"):
        cs.basin_map(axis, x, x, method="analytic", memory_budget="100k")


def test_sweeps_are_refused_naming_n(monkeypatch: pytest.MonkeyPatch) -> None:
    spec = {"x1": Uniform(-1, 1), "x2": 0.0, "b": 2.4, "alpha": 4.8, "beta": 1.0}
    with raises_named(cs.MemoryBudgetError, "n", "a sweep of 100000 samples needs"):
        monte_carlo(spec, 100_000, seed=1, t_end=1.0, progress=False, memory_budget="1M")
    monkeypatch.setenv(memory.ENV, "1M")
    with raises_named(cs.MemoryBudgetError, "n", f"from {memory.ENV}"):
        monte_carlo(spec, 100_000, seed=1, t_end=1.0, progress=False)
    monkeypatch.delenv(memory.ENV)
    res = monte_carlo(spec, 1000, seed=1, t_end=1.0, progress=False, memory_budget="1M")
    assert res.n_completed == 1000


def test_cli_sweep_over_the_budget_is_one_line(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    cfg = tmp_path / "s.toml"
    cfg.write_text(
        "n = 100000\nseed = 1\n[inputs]\nx1 = {uniform = [-1, 1]}\nx2 = 0.0\nb = 2.4\n"
        "alpha = 4.8\nbeta = 1.0\n[run]\nt_end = 1.0\n",
        encoding="utf-8",
    )
    monkeypatch.setenv(memory.ENV, "1M")
    assert cli.main(["sweep", str(cfg), "--out", str(tmp_path / "o.csv")]) == 1
    err = capsys.readouterr().err
    assert err.startswith("cruise-smc: error: invalid input n: a sweep of 100000 samples")
    assert f"from {memory.ENV}" in err and len(err.splitlines()) == 1
    assert not (tmp_path / "o.csv").exists()

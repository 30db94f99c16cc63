"""Precision targets (``monte_carlo(..., until=...)``, :mod:`cruise_smc.precision`): the sweep
stops at the first scheduled look that meets every target and holds exactly the chunks before
it, the same locally, on one thread and after a resume; bad targets are refused by name before
any work. The coverage over seeded repeats is measured by ``benches/bench_precision.py``."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest

import cruise_smc as cs
from cruise_smc import montecarlo, precision
from cruise_smc.montecarlo import Uniform, monte_carlo

SPEC = {"x1": Uniform(-3, 3), "x2": Uniform(-2, 2), "b": 2.427, "alpha": 4.854, "beta": 1.0}
RUN: dict[str, Any] = {"seed": 2, "stop_at_arrival": True, "chunk_size": 1024, "progress": False}


def test_the_schedule_doubles_and_ends_at_the_last_chunk() -> None:
    assert precision.schedule(1) == (1,)
    assert precision.schedule(5) == (1, 2, 4, 5)
    assert precision.schedule(8) == (1, 2, 4, 8)
    assert precision.look_confidence(4) == pytest.approx(1 - 0.05 / 4)


def test_a_sweep_stops_at_the_first_look_that_meets_its_target() -> None:
    r = monte_carlo(SPEC, 2**20, until={"GAMMA_R": 1e-2}, **RUN)
    assert r.stopped_by == "until" and not r.outcomes.interrupted
    k = r.n_completed
    assert k % 1024 == 0 and 0 < k < 2**20
    # Exactly the first k samples, as those of a sweep without targets.
    assert r.completed[:k].all() and not r.completed[k:].any()
    full = monte_carlo(SPEC, k, **RUN)
    np.testing.assert_array_equal(r.outcomes.basin[:k], full.outcomes.basin)
    np.testing.assert_array_equal(r.outcomes.t_final[:k], full.outcomes.t_final)
    # The half-width reported is that of the look's interval, and the look before did not
    # meet the target.
    level = r.until_confidence
    n_looks = len(precision.schedule(2**20 // 1024))
    assert level == pytest.approx(1 - 0.05 / n_looks)
    p = r.basin_fractions(confidence=level)[cs.Basin.GAMMA_R]
    assert r.half_widths["GAMMA_R"] == pytest.approx((p.high - p.low) / 2, rel=1e-12)
    assert r.half_widths["GAMMA_R"] <= 1e-2
    before = monte_carlo(SPEC, k // 2, **RUN).basin_fractions(confidence=level)
    q = before[cs.Basin.GAMMA_R]
    assert (q.high - q.low) / 2 > 1e-2


def test_the_result_does_not_depend_on_threads_or_chunks_that_finished_beyond() -> None:
    a = monte_carlo(SPEC, 2**20, until={"GAMMA_R": 1e-2, "T": 5e-3}, **RUN)
    b = monte_carlo(SPEC, 2**20, until={"GAMMA_R": 1e-2, "T": 5e-3}, threads=1, **RUN)
    assert a.n_completed == b.n_completed and a.half_widths == b.half_widths
    for name, arr in a.outcomes.arrays():
        np.testing.assert_array_equal(arr, getattr(b.outcomes, name), err_msg=name)


def test_a_success_fraction_with_a_time_limit_can_be_the_target() -> None:
    spec = {**SPEC, "b": Uniform(2.0, 2.8)}
    r = monte_carlo(
        spec,
        2**18,
        seed=5,
        t_end=20.0,
        settle_tol=1e-2,
        chunk_size=1024,
        progress=False,
        until={"settle<=6.0": 2e-2},
    )
    assert r.stopped_by == "until"
    frac = r.fraction("settle", within=6.0, confidence=r.until_confidence)
    assert r.half_widths["settle<=6.0"] == pytest.approx((frac.high - frac.low) / 2, rel=1e-12)


def test_an_unreachable_target_runs_every_sample() -> None:
    r = monte_carlo(SPEC, 4096, until={"GAMMA_R": 1e-4}, **RUN)
    assert r.stopped_by == "n" and r.n_completed == 4096
    assert r.half_widths["GAMMA_R"] > 1e-4


def test_an_interrupted_sweep_with_targets_resumes_to_the_same_stop(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    whole = monte_carlo(SPEC, 2**20, until={"GAMMA_R": 1e-2}, **RUN)
    real = montecarlo.run_chunk
    calls: list[int] = []

    def chunk(*args: Any) -> dict[str, Any]:
        calls.append(args[2])
        if len(calls) == 6:  # Ctrl-C between two chunks, before the stopping look
            raise KeyboardInterrupt
        return real(*args)

    monkeypatch.setattr(montecarlo, "run_chunk", chunk)
    cut = monte_carlo(SPEC, 2**20, until={"GAMMA_R": 1e-2}, **RUN)
    assert cut.stopped_by == "interrupt" and cut.outcomes.interrupted
    assert 0 < cut.n_completed < whole.n_completed
    assert math.isfinite(cut.half_widths["GAMMA_R"])
    monkeypatch.undo()
    done = monte_carlo(SPEC, 2**20, until={"GAMMA_R": 1e-2}, resume=cut, **RUN)
    assert done.stopped_by == "until" and done.n_completed == whole.n_completed
    assert done.half_widths == whole.half_widths
    np.testing.assert_array_equal(done.outcomes.basin, whole.outcomes.basin)
    # A finished sweep resumed stops at once, at the same look.
    again = monte_carlo(SPEC, 2**20, until={"GAMMA_R": 1e-2}, resume=done, **RUN)
    assert again.n_completed == whole.n_completed and again.stopped_by == "until"


def test_statistics_only_and_dataset_sweeps_stop_where_the_in_memory_one_stops(
    tmp_path: Path,
) -> None:
    """The same look, half-widths and fractions in the three modes; the journal and the
    dataset keep exactly the chunks before the look, and the same call again stops at once."""
    until = {"GAMMA_R": 1e-2, "arrive<=3.0": 1.5e-2}
    rows = monte_carlo(SPEC, 2**20, until=until, **RUN)
    journal = tmp_path / "journal"
    st = monte_carlo(SPEC, 2**20, until=until, rows=False, journal=journal, **RUN)
    ds = monte_carlo(SPEC, 2**20, until=until, dataset=tmp_path / "ds", **RUN)
    k = rows.n_completed
    assert rows.stopped_by == st.stopped_by == ds.stopped_by == "until"
    assert st.n_completed == ds.n_completed == k < 2**20
    assert rows.half_widths == st.half_widths == ds.half_widths
    assert rows.until_confidence == st.until_confidence == ds.until_confidence
    for other in (st, ds):
        assert other.basin_fractions() == rows.basin_fractions()
        assert other.fraction("arrive", 3.0) == rows.fraction("arrive", 3.0)
    assert len(list(journal.glob("chunk-*.json"))) == k // 1024
    assert sorted(p.name for p in (tmp_path / "ds").glob("part-*.parquet")) == [
        f"part-{s:012d}.parquet" for s in range(0, k, 1024)
    ]
    manifest = json.loads((tmp_path / "ds" / "_manifest.json").read_text())
    assert manifest["until"]["half_widths"] == rows.half_widths
    again = monte_carlo(SPEC, 2**20, until=until, rows=False, journal=journal, **RUN)
    assert again.stats == st.stats and again.stopped_by == "until"
    assert monte_carlo(SPEC, 2**20, until=until, dataset=tmp_path / "ds", **RUN).n_completed == k
    # The dataset continued without targets runs to n: it is no longer stopped by them.
    full = monte_carlo(SPEC, 2**20, dataset=tmp_path / "ds", **RUN)
    assert full.stopped_by == "n" and full.half_widths == {} and full.until_confidence is None


def test_an_interrupted_statistics_only_sweep_with_targets_continues_to_the_same_stop(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    until = {"GAMMA_R": 1e-2}
    whole = monte_carlo(SPEC, 2**20, until=until, rows=False, **RUN)
    real = montecarlo.run_chunk
    calls: list[int] = []

    def chunk(*args: Any) -> dict[str, Any]:
        calls.append(args[2])
        if len(calls) == 6:  # Ctrl-C between two chunks, before the stopping look
            raise KeyboardInterrupt
        return real(*args)

    monkeypatch.setattr(montecarlo, "run_chunk", chunk)
    journal = tmp_path / "j"
    cut = monte_carlo(SPEC, 2**20, until=until, rows=False, journal=journal, **RUN)
    assert cut.stopped_by == "interrupt" and 0 < cut.n_completed < whole.n_completed
    assert cut.until_half_widths is not None and math.isfinite(cut.half_widths["GAMMA_R"])
    monkeypatch.undo()
    done = monte_carlo(SPEC, 2**20, until=until, rows=False, journal=journal, **RUN)
    assert done.stopped_by == "until" and done.stats == whole.stats
    assert done.half_widths == whole.half_widths


@pytest.mark.parametrize(
    ("until", "words"),
    [
        ({}, "needs at least one target"),
        ({"gamma": 1e-3}, "unknown fraction 'gamma'"),
        ({"GAMMA_R": 0.0}, "must be in (0, 0.5)"),
        ({"GAMMA_R": 0.7}, "must be in (0, 0.5)"),
        ({"GAMMA_R": "1e-3"}, "must be a number"),
        ({"settle<=x": 1e-3}, "the time limit must be a number"),
        ({"settle<=inf": 1e-3}, "the time limit must be finite"),
    ],
)
def test_bad_targets_are_refused_by_name_before_any_work(
    until: dict[str, Any], words: str, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setattr(montecarlo, "run_chunk", None)  # any work would fail differently
    with pytest.raises(cs.InvalidInputError) as info:
        monte_carlo(SPEC, 100, until=until, **RUN)
    assert info.value.name == "until"
    assert words in info.value.rule
    with pytest.raises(TypeError, match="until must be a mapping"):
        monte_carlo(SPEC, 100, until=[("GAMMA_R", 1e-3)], **RUN)  # type: ignore[arg-type]


def test_the_option_of_the_command_line_parses_a_list() -> None:
    assert precision.parse_option("GAMMA_R:1e-4, settle<=5:1e-3") == {
        "GAMMA_R": 1e-4,
        "settle<=5": 1e-3,
    }
    for bad in ("GAMMA_R", "GAMMA_R:x", ":1e-3"):
        with pytest.raises(cs.InvalidInputError) as info:
            precision.parse_option(bad)
        assert info.value.name == "--until"


def test_targets_on_a_finished_dataset_or_journal_delete_nothing(tmp_path: Path) -> None:
    """A finished sweep continued with targets stops at its first look that meets them and
    answers over the chunks before it, but its files and journal records stay (no chunk
    beyond the look is deleted); the same sweep without targets is whole again at once."""
    n, until = 2**16, {"GAMMA_R": 0.2}
    whole = monte_carlo(SPEC, n, dataset=tmp_path / "ds", **RUN)
    files = sorted((tmp_path / "ds").glob("part-*.parquet"))
    st = monte_carlo(SPEC, n, rows=False, journal=tmp_path / "j", **RUN)
    records = sorted((tmp_path / "j").glob("chunk-*.json"))
    cut = monte_carlo(SPEC, n, dataset=tmp_path / "ds", until=until, **RUN)
    assert cut.stopped_by == "until" and 0 < cut.n_completed < n
    assert len(cut.files) == cut.n_completed // 1024
    assert sorted((tmp_path / "ds").glob("part-*.parquet")) == files
    cut_st = monte_carlo(SPEC, n, rows=False, journal=tmp_path / "j", until=until, **RUN)
    assert cut_st.stopped_by == "until" and cut_st.n_completed == cut.n_completed
    assert sorted((tmp_path / "j").glob("chunk-*.json")) == records
    again = monte_carlo(SPEC, n, dataset=tmp_path / "ds", **RUN)
    assert again.stopped_by == "n" and again.manifest["chunks"] == whole.manifest["chunks"]
    assert monte_carlo(SPEC, n, rows=False, journal=tmp_path / "j", **RUN).stats == st.stats

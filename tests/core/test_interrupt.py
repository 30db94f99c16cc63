"""Ctrl-C (SIGINT) sent to our own long calls, each in a child process (``tests/sigint.py``).

Each call would take many seconds to minutes uninterrupted. What comes back must say exactly
what ran: ``classify``/``basin_map``/``classify_analytic`` raise ``KeyboardInterrupt``;
``run_batch`` and ``monte_carlo`` return ``interrupted=True`` with every sample that did not
run marked ``NOT_RUN`` and excluded from the counts; the CLI exits 130 and never writes a file
that looks complete. The bound on the time to return is generous (a hang detector, not a
benchmark: ``benches/bench_interrupt.py`` measures it).
"""

from __future__ import annotations

import errno
import io
import shlex
import signal
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import pytest
import tqdm.auto

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from sigint import CASES, SWEEP_TOML, cli_case, interrupt

from cruise_smc import cli, montecarlo, sweepconfig
from cruise_smc.batch import BatchResult, mark_not_run
from cruise_smc.montecarlo import SweepResult

#: Seconds from SIGINT to return beyond which a call counts as hung (measured: well under 1 s).
HANG = 10.0


@pytest.mark.slow
def test_run_batch_returns_exactly_the_samples_that_ran() -> None:
    got = interrupt(CASES["run_batch"], delay=2.0)
    assert got.returncode == 0, got.stderr
    assert got.seconds is not None and got.seconds < HANG
    r = got.result
    assert r["interrupted"] is True
    assert 0 < r["ran"] < r["n"]
    # The samples reported as run equal the same samples run again, uninterrupted.
    assert r["same"] is True
    assert r["not_run_nan"] is True


@pytest.mark.slow
def test_an_interrupted_batch_with_gradients_leaves_the_rows_not_run_empty() -> None:
    got = interrupt(CASES["run_batch_gradients"], delay=2.0)
    assert got.returncode == 0, got.stderr
    assert got.seconds is not None and got.seconds < HANG
    r = got.result
    assert r["interrupted"] is True
    assert 0 < r["ran"] < r["n"]
    assert r["same_gradients"] is True and r["same_flags"] is True
    assert r["not_run_nan"] is True and r["not_run_flags_zero"] is True


def test_a_single_exact_run_raises_keyboard_interrupt_and_no_panic() -> None:
    got = interrupt(CASES["simulate"], delay=0.5)
    assert got.returncode == 0, got.stderr
    assert got.seconds is not None and got.seconds < HANG
    # The last result line: the interrupted call raised, and the next call works (76 events).
    assert got.result == {"raised": "KeyboardInterrupt", "after": 76, "x0": 0.5}, got.stdout
    assert "PanicException" not in got.stderr and "Traceback" not in got.stderr


def test_a_batch_stops_inside_one_long_sample() -> None:
    got = interrupt(CASES["run_batch_long_samples"], delay=0.5)
    assert got.returncode == 0, got.stderr
    assert got.seconds is not None and got.seconds < HANG
    # Neither sample finished before Ctrl-C (each takes ~3 s): both are NOT_RUN, not max_events.
    assert got.result == {"interrupted": True, "not_run": 2}, got.stdout


@pytest.mark.slow
@pytest.mark.parametrize(
    "entry", ["classify", "basin_map", "classify_analytic", "parameter_margins"]
)
def test_plain_array_entry_points_raise_keyboard_interrupt(entry: str) -> None:
    got = interrupt(CASES[entry], delay=0.3)
    assert got.returncode == 0, got.stderr
    assert got.result == {"raised": "KeyboardInterrupt"}, got.stdout
    assert got.seconds is not None and got.seconds < HANG
    assert "PanicException" not in got.stderr


@pytest.mark.slow
def test_monte_carlo_interrupted_counts_only_what_ran_and_resumes_bit_identical() -> None:
    got = interrupt(CASES["monte_carlo"], delay=1.0, timeout=300)
    assert got.returncode == 0, got.stderr
    assert got.seconds is not None and got.seconds < HANG
    r = got.result
    assert r["interrupted"] is True
    assert 0 < r["completed"] < r["n"]
    assert r["completed_is_status"] and r["inputs_nan"]
    assert r["counts_ok"] and r["fraction_n"] == r["valid"] <= r["completed"]
    assert r["resumed_complete"] is True
    assert r["same"] is True


@pytest.mark.slow
def test_dask_sweep_interrupted_cancels_outstanding_futures() -> None:
    pytest.importorskip("distributed")
    got = interrupt(CASES["monte_carlo_dask"], delay=2.0, timeout=300)
    assert got.returncode == 0, got.stderr
    assert got.seconds is not None and got.seconds < HANG
    r = got.result
    assert r["interrupted"] is True and r["completed"] < r["n"]
    assert r["completed"] % 256 == 0  # whole chunks: a Dask task is never cut
    assert r["left"] == 0


@pytest.mark.slow
@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_cli_sweep_interrupted_writes_a_partial_file_and_resumes(
    tmp_path: Path, sig: signal.Signals
) -> None:
    cfg = tmp_path / "sweep.toml"
    cfg.write_text(SWEEP_TOML, encoding="utf-8")
    out = tmp_path / "out.parquet"
    args = ["sweep", str(cfg), "--out", str(out), "--no-progress"]
    got = interrupt(cli_case(args), delay=1.5, timeout=300, sig=sig)
    assert got.result == {"rc": 130}, got.stdout + got.stderr
    assert got.seconds is not None and got.seconds < HANG
    partial = tmp_path / "out.partial.parquet"
    assert not out.exists()  # nothing that looks complete
    assert partial.exists()
    assert not list(tmp_path.glob(".*writing*"))
    df = pd.read_parquet(partial)
    assert 0 < len(df) < 3000
    assert f"{len(df)} of 3000 samples saved to {partial}" in got.stderr
    assert not (df["status"] == 255).any()
    assert df["sample_index"].is_unique
    # The command it prints resumes the sweep when copied as it is (--out kept).
    command = got.stderr.split("Resume with: ", 1)[1].strip().splitlines()[0]
    words = shlex.split(command)
    assert words[:2] == ["cruise-smc", "sweep"] and words[-2:] == ["--resume", str(partial)]
    assert cli.main(words[1:]) == 0
    # ... to the file of an uninterrupted sweep, bit for bit.
    full = tmp_path / "full.parquet"
    assert cli.main(["sweep", str(cfg), "--out", str(full), "--no-progress"]) == 0
    a, b = pd.read_parquet(out), pd.read_parquet(full)
    assert list(a.columns) == list(b.columns) and len(a) == 3000
    pd.testing.assert_frame_equal(a, b)  # the label columns too
    for col in a.select_dtypes(exclude="category").columns:
        x, y = a[col].to_numpy(), b[col].to_numpy()
        assert x.dtype == y.dtype and np.array_equal(x.view(np.uint8), y.view(np.uint8)), col


def _interrupt_at_chunk(monkeypatch: pytest.MonkeyPatch, k: int) -> None:
    """Make the exact sweep's chunk function raise ``KeyboardInterrupt`` (a Ctrl-C between
    two chunks) when its ``k``-th call starts."""
    real = montecarlo.run_chunk
    calls = []

    def chunk(*args: Any) -> dict[str, Any]:
        calls.append(args[2])
        if len(calls) == k:
            raise KeyboardInterrupt
        return real(*args)

    monkeypatch.setattr(montecarlo, "run_chunk", chunk)


def test_an_interrupted_sweep_that_cannot_save_exits_130_saying_what_was_lost(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    """A full disk when the partial file is written: exit 130 (the interrupt happened), the
    samples that ran said to be lost and why, no file left behind."""
    cfg = tmp_path / "sweep.toml"
    cfg.write_text(SWEEP_TOML.replace("t_end = 1e6", "t_end = 1.0"), encoding="utf-8")
    # Call 1 checks the stopping rules on one sample; calls 2 and 3 run chunks 0 and 1.
    _interrupt_at_chunk(monkeypatch, 4)

    def full_disk(*args: Any, **kwargs: Any) -> None:
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(sweepconfig, "write_outcomes", full_disk)
    out = tmp_path / "out.csv"
    assert cli.main(["sweep", str(cfg), "--out", str(out), "--no-progress"]) == 130
    err = capsys.readouterr().err
    assert "interrupted; the 256 of 3000 samples that ran could not be saved to" in err
    assert "No space left on device" in err and "are lost" in err
    assert "Resume with" not in err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["sweep.toml"]


def test_a_resumed_sweep_counts_each_sample_once(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """The progress bar of a resumed sweep starts at the samples done and counts only the
    new ones, also for a chunk that had finished in part."""
    from cruise_smc.montecarlo import Uniform, monte_carlo

    spec = {"x1": Uniform(-2, 2), "x2": 0.0, "b": 2.427, "alpha": 4.854, "beta": 1.0}
    whole = monte_carlo(spec, 1000, seed=3, t_end=1.0, chunk_size=256, progress=False)
    # A sweep that ran chunk 0 whole and chunk 1 in part (Ctrl-C inside it).
    done = np.zeros(1000, dtype=bool)
    done[:300] = True
    outs = {name: np.array(a) for name, a in whole.outcomes.arrays()}
    mark_not_run(outs, done)
    inputs = {k: np.where(done, v, np.nan) for k, v in whole.inputs.items()}
    part = SweepResult(
        whole.sampler,
        whole.options,
        inputs,
        BatchResult(**outs, interrupted=True),
        done,
    )
    bars: list[Any] = []
    real_tqdm = tqdm.auto.tqdm

    def recording(*args: Any, **kwargs: Any) -> Any:
        bar = real_tqdm(*args, file=io.StringIO(), **kwargs)
        bars.append(bar)
        return bar

    monkeypatch.setattr(tqdm.auto, "tqdm", recording)
    again = monte_carlo(spec, 1000, seed=3, t_end=1.0, chunk_size=256, resume=part)
    (bar,) = bars
    assert bar.n == 1000 and bar.total == 1000
    assert again.n_completed == 1000
    np.testing.assert_array_equal(again.outcomes.basin, whole.outcomes.basin)


def test_resume_refuses_another_sweep(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    cfg = tmp_path / "sweep.toml"
    cfg.write_text(SWEEP_TOML.replace("n = 3000", "n = 300"), encoding="utf-8")
    full = tmp_path / "full.csv"
    assert cli.main(["sweep", str(cfg), "--out", str(full), "--no-progress"]) == 0
    capsys.readouterr()
    # A complete file has no sample_index: it is not a partial sweep.
    assert cli.main(["sweep", str(cfg), "--out", str(tmp_path / "o.csv"), "--resume", str(full)])
    assert "not a partial sweep file" in capsys.readouterr().err
    df = pd.read_csv(full).head(100)
    df.insert(0, "sample_index", np.arange(100))
    part = tmp_path / "p.partial.csv"
    df.to_csv(part, index=False)
    other = tmp_path / "other.toml"
    other.write_text(SWEEP_TOML.replace("n = 3000", "n = 300").replace("seed = 5", "seed = 6"))
    assert cli.main(["sweep", str(other), "--out", str(tmp_path / "o.csv"), "--resume", str(part)])
    assert "from another sweep" in capsys.readouterr().err
    # The same config resumes from the 100 rows to the file of the uninterrupted sweep.
    o = tmp_path / "o.csv"
    assert (
        cli.main(["sweep", str(cfg), "--out", str(o), "--no-progress", "--resume", str(part)]) == 0
    )
    assert o.read_bytes() == full.read_bytes()


def test_cli_basin_interrupted_writes_nothing(tmp_path: Path) -> None:
    npz = tmp_path / "b.npz"
    # 1.6e7 starts: about a second of work on 2 idle cores, so the Ctrl-C lands in the map.
    args = ["basin", "--n", "4000", "--npz", str(npz)]
    got = interrupt(cli_case(args), delay=0.5)
    assert got.result == {"rc": 130}, got.stdout + got.stderr
    assert got.seconds is not None and got.seconds < HANG
    assert not npz.exists() and not list(tmp_path.iterdir())
    assert "interrupted; 0 of 16000000 grid points saved, no file written" in got.stderr

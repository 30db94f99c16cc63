"""Ctrl-C (SIGINT) sent to our own long calls, each in a child process (``tests/sigint.py``).

Each call would take many seconds to minutes uninterrupted. What comes back must say exactly
what ran: ``classify``/``basin_map``/``classify_analytic`` raise ``KeyboardInterrupt``;
``run_batch`` and ``monte_carlo`` return ``interrupted=True`` with every sample that did not
run marked ``NOT_RUN`` and excluded from the counts; the CLI exits 130 and never writes a file
that looks complete. The bound on the time to return is generous (a hang detector, not a
benchmark: ``benches/bench_interrupt.py`` measures it).
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from sigint import CASES, SWEEP_TOML, cli_case, interrupt

from cruise_smc import cli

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
def test_cli_sweep_interrupted_writes_a_partial_file_and_resumes(tmp_path: Path) -> None:
    cfg = tmp_path / "sweep.toml"
    cfg.write_text(SWEEP_TOML, encoding="utf-8")
    out = tmp_path / "out.parquet"
    args = ["sweep", str(cfg), "--out", str(out), "--no-progress"]
    got = interrupt(cli_case(args), delay=1.5, timeout=300)
    assert got.result == {"rc": 130}, got.stdout + got.stderr
    assert got.seconds is not None and got.seconds < HANG
    partial = tmp_path / "out.partial.parquet"
    assert not out.exists()  # nothing that looks complete
    assert partial.exists()
    assert not list(tmp_path.glob(".*writing*"))
    df = pd.read_parquet(partial)
    assert 0 < len(df) < 3000
    assert f"{len(df)} of 3000 samples saved to {partial}" in got.stderr
    assert f"--resume {partial}" in got.stderr
    assert not (df["status"] == 255).any()
    assert df["sample_index"].is_unique
    # Resume, and compare with an uninterrupted sweep, bit for bit.
    assert cli.main([*args, "--resume", str(partial)]) == 0
    full = tmp_path / "full.parquet"
    assert cli.main(["sweep", str(cfg), "--out", str(full), "--no-progress"]) == 0
    a, b = pd.read_parquet(out), pd.read_parquet(full)
    assert list(a.columns) == list(b.columns) and len(a) == 3000
    pd.testing.assert_frame_equal(a, b)  # the label columns too
    for col in a.select_dtypes(exclude="category").columns:
        x, y = a[col].to_numpy(), b[col].to_numpy()
        assert x.dtype == y.dtype and np.array_equal(x.view(np.uint8), y.view(np.uint8)), col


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

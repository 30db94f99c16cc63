"""Ctrl-C and the memory budget in the digital implementation (:mod:`cruise_smc.digital`).

SIGINT is sent to long digital calls in child processes (``tests/sigint.py``): a single run
raises ``KeyboardInterrupt`` and never comes back incomplete; a sweep (``monte_carlo``,
``run_chunk``) returns exactly the rows that ran, the others ``NOT_RUN`` and left out of
every count; ``cruise-smc sweep`` with ``engine = "digital"`` exits 130 and writes only
``NAME.partial.SUFFIX``, which ``--resume`` finishes bit for bit. The bound on the time to
return is a hang detector (``benches/bench_interrupt.py`` measures it). The memory budget
refuses a run or sweep above it before it starts.
"""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from errtools import raises_named
from sigint import CASES, DIGITAL_SWEEP_TOML, cli_case, interrupt

import cruise_smc as cs
import cruise_smc.digital as dg
from cruise_smc import cli, memory
from cruise_smc.montecarlo import Uniform

#: Seconds from SIGINT to return beyond which a call counts as hung.
HANG = 10.0


def test_digital_simulate_interrupted_raises_and_returns_no_run() -> None:
    got = interrupt(CASES["digital_simulate"], delay=1.0)
    assert got.returncode == 0, got.stderr
    assert got.result == {"raised": "KeyboardInterrupt", "after": True}, got.stdout
    assert got.seconds is not None and got.seconds < HANG
    assert "PanicException" not in got.stderr


def test_digital_run_chunk_stops_inside_long_runs() -> None:
    got = interrupt(CASES["digital_run_chunk"], delay=1.0)
    assert got.returncode == 0, got.stderr
    assert got.seconds is not None and got.seconds < HANG
    # Both rows were running (seconds each): cut inside the runs, neither counts as run.
    assert got.result == {"status": [dg.NOT_RUN, dg.NOT_RUN], "nan": True}


@pytest.mark.slow
def test_digital_monte_carlo_interrupted_counts_only_what_ran_and_resumes() -> None:
    # The Ctrl-C must land after the first chunk: on a loaded machine none may have finished
    # by the first delay, so a later signal is tried then (as for the command line below).
    for delay in (1.5, 3.0, 6.0):
        got = interrupt(CASES["digital_monte_carlo"], delay=delay, timeout=300)
        assert got.returncode == 0, got.stderr
        if got.result["completed"] > 0:
            break
    assert got.returncode == 0, got.stderr
    assert got.seconds is not None and got.seconds < HANG
    r = got.result
    assert r["interrupted"] is True
    assert 0 < r["completed"] < r["n"]
    assert r["completed_is_status"] and r["not_run_nan"]
    assert r["valid"] <= r["completed"] == r["rows"]
    assert r["median_ok"] and r["ran_same"]
    assert r["resumed_complete"] is True
    assert r["same"] is True


@pytest.mark.slow
def test_cli_digital_sweep_interrupted_writes_a_partial_file_and_resumes(tmp_path: Path) -> None:
    cfg = tmp_path / "digital.toml"
    cfg.write_text(DIGITAL_SWEEP_TOML, encoding="utf-8")
    out = tmp_path / "out.parquet"
    args = ["sweep", str(cfg), "--out", str(out)]
    partial = tmp_path / "out.partial.parquet"
    # The Ctrl-C must land after the first chunk and before the last: the machine's speed
    # decides when that is, so a later signal is tried when none had finished yet.
    for delay in (1.5, 3.0, 6.0):
        partial.unlink(missing_ok=True)
        got = interrupt(cli_case(args), delay=delay, timeout=300)
        assert got.result == {"rc": 130}, got.stdout + got.stderr
        assert got.seconds is not None and got.seconds < HANG
        assert not out.exists()  # nothing that looks complete
        assert partial.exists()
        assert not list(tmp_path.glob(".*writing*"))
        df = pd.read_parquet(partial)
        assert f"{len(df)} of 240 samples saved to {partial}" in got.stderr
        if len(df) > 0:
            break
    assert 0 < len(df) < 240
    assert f"{len(df)} of 240 samples saved to {partial}" in got.stderr
    assert f"--resume {partial}" in got.stderr
    assert f"/{len(df)} valid runs" in got.stdout
    assert not (df["status"] == dg.NOT_RUN).any()
    assert df["sample_index"].is_unique
    # Resume, and compare with an uninterrupted sweep, bit for bit.
    assert cli.main([*args, "--resume", str(partial)]) == 0
    full = tmp_path / "full.parquet"
    assert cli.main(["sweep", str(cfg), "--out", str(full)]) == 0
    a, b = pd.read_parquet(out), pd.read_parquet(full)
    assert list(a.columns) == list(b.columns) and len(a) == 240
    pd.testing.assert_frame_equal(a, b)  # the label columns too
    for col in a.select_dtypes(exclude="category").columns:
        x, y = a[col].to_numpy(), b[col].to_numpy()
        assert x.dtype == y.dtype and np.array_equal(x.view(np.uint8), y.view(np.uint8)), col


#: A small digital sweep (fast rows) for the resume checks that need no signal.
SMALL_TOML = """
engine = "digital"
n = 40
seed = 5
[inputs]
x1 = {uniform = [-1, 1]}
x2 = 0.0
b = 2.427
alpha = 4.854
beta = 1.0
period = {uniform = [2e-3, 8e-3]}
[run]
t_end = 2.0
chunk_size = 16
"""


@pytest.mark.parametrize("suffix", [".csv", ".nc"])
def test_cli_digital_resume_from_rows_and_refuses_another_sweep(
    tmp_path: Path, suffix: str, capsys: pytest.CaptureFixture[str]
) -> None:
    if suffix == ".nc":
        pytest.importorskip("xarray")
    cfg = tmp_path / "small.toml"
    cfg.write_text(SMALL_TOML, encoding="utf-8")
    full = tmp_path / f"full{suffix}"
    assert cli.main(["sweep", str(cfg), "--out", str(full)]) == 0
    capsys.readouterr()
    if suffix == ".csv":
        df = pd.read_csv(full)
    else:
        import xarray as xr

        with xr.open_dataset(full) as ds:
            df = ds.to_dataframe().reset_index(drop=True)
    # Rows 0..9 and 20..24 of a sweep, as an interrupted sweep writes them.
    keep = np.r_[0:10, 20:25]
    part_df = df.iloc[keep].copy()
    part_df.insert(0, "sample_index", keep)
    part = tmp_path / f"p.partial{suffix}"
    if suffix == ".csv":
        part_df.to_csv(part, index=False)
    else:
        ds = xr.Dataset.from_dataframe(part_df.reset_index(drop=True).rename_axis("sample"))
        ds["status"] = ds["status"].astype("int16")
        ds.to_netcdf(part)
    other = tmp_path / "other.toml"
    other.write_text(SMALL_TOML.replace("seed = 5", "seed = 6"), encoding="utf-8")
    o = tmp_path / f"o{suffix}"
    assert cli.main(["sweep", str(other), "--out", str(o), "--resume", str(part)]) == 1
    assert "from another sweep" in capsys.readouterr().err
    assert not o.exists()
    assert cli.main(["sweep", str(cfg), "--out", str(o), "--resume", str(part)]) == 0
    assert "resuming" in capsys.readouterr().out
    if suffix == ".csv":
        assert o.read_bytes() == full.read_bytes()
    else:
        with xr.open_dataset(o) as a, xr.open_dataset(full) as b:
            assert a.identical(b)


def test_monte_carlo_resume_refuses_another_sweep() -> None:
    spec = {"x1": Uniform(-1, 1), "x2": 0.0, "b": 2.427, "alpha": 4.854, "beta": 1.0}
    sw = dg.monte_carlo(spec, 8, seed=1, t_end=1.0)
    assert not sw.interrupted and sw.n_completed == 8 and sw.completed.all()
    with pytest.raises(ValueError, match="another spec, n, seed or method"):
        dg.monte_carlo(spec, 8, seed=2, t_end=1.0, resume=sw)
    with pytest.raises(ValueError, match="other options"):
        dg.monte_carlo(spec, 8, seed=1, t_end=1.5, resume=sw)
    with pytest.raises(TypeError, match="DigitalSweep"):
        dg.monte_carlo(spec, 8, seed=1, t_end=1.0, resume=object())  # type: ignore[arg-type]
    # A complete sweep resumed runs nothing and is the same sweep.
    again = dg.monte_carlo(spec, 8, seed=1, t_end=1.0, resume=sw, threads=1)
    for k, v in sw.metrics.items():
        assert np.array_equal(v, again.metrics[k], equal_nan=True), k


# -- the memory budget ---------------------------------------------------------------------
AX = cs.Axis(2.427, 4.854, 1.0)
# The stored run and the arrays made from it on access, per sample.
PER_SAMPLE = dg.BYTES_PER_SAMPLE + dg.ARRAY_BYTES_PER_SAMPLE


@pytest.mark.parametrize(
    ("kwargs", "per_sample"),
    [
        ({}, PER_SAMPLE),
        ({"backlash": 0.01}, PER_SAMPLE + 32),
        ({"target": cs.Reference.cosine(1.0, 1.0)}, PER_SAMPLE + 24),
    ],
)
def test_simulate_refuses_a_run_above_the_budget(kwargs: dict[str, Any], per_sample: int) -> None:
    # 1000 samples over [0, 1) and the state at t_end: 1001 x per_sample bytes.
    need = 1001 * per_sample
    tr = dg.simulate(AX, (0.5, 1.5), 1.0, period=1e-3, memory_budget=need, **kwargs)
    assert len(tr) == 1000
    with raises_named(
        cs.MemoryBudgetError,
        "t_end, period",
        "a digital run of 1000 samples",
        f"needs {need} bytes",
        f"1001 x {per_sample} bytes",
        f"more than the memory budget of {need - 1} bytes",
        "from memory_budget=",
    ) as err:
        dg.simulate(AX, (0.5, 1.5), 1.0, period=1e-3, memory_budget=need - 1, **kwargs)
    assert (err.value.needed, err.value.budget) == (need, need - 1)


def test_simulate_budget_from_the_environment(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv(memory.ENV, "1M")
    # 10^6 samples of 242 bytes (the run and its arrays): far above 1 MiB, refused before
    # anything is allocated.
    with raises_named(cs.MemoryBudgetError, "t_end, period", "from CRUISE_SMC_MEMORY_BUDGET"):
        dg.simulate(AX, (0.5, 1.5), 100.0, period=1e-4)
    # The per-call value wins over the variable.
    assert len(dg.simulate(AX, (0.5, 1.5), 100.0, period=1e-2, memory_budget="3M")) == 10000
    with raises_named(cs.InvalidInputError, "memory_budget", "not a size"):
        dg.simulate(AX, (0.5, 1.5), 1.0, memory_budget="lots")


def test_digital_sweep_refused_naming_n() -> None:
    spec = {"x1": Uniform(-1, 1), "x2": 0.0, "b": 2.427, "alpha": 4.854, "beta": 1.0}
    with raises_named(
        cs.MemoryBudgetError,
        "n",
        "a digital sweep of 1000000 samples needs ",
        "memory budget of 10485760 bytes",
    ) as err:
        dg.monte_carlo(spec, 10**6, seed=1, t_end=1.0, memory_budget="10M")
    assert err.value.budget == 10 << 20
    small = dg.monte_carlo(spec, 4, seed=1, t_end=1.0, memory_budget="10M")
    assert small.n_completed == 4


@pytest.mark.slow
def test_digital_dask_sweep_interrupted_cancels_outstanding_futures() -> None:
    pytest.importorskip("distributed")
    got = interrupt(CASES["digital_monte_carlo_dask"], delay=2.0, timeout=300)
    assert got.returncode == 0, got.stderr
    assert got.seconds is not None and got.seconds < HANG
    r = got.result
    assert r["interrupted"] is True and r["completed"] < r["n"]
    assert r["completed"] % 16 == 0  # whole chunks: a Dask task is never cut
    assert r["not_run"] == r["n"] - r["completed"]
    assert r["left"] == 0

"""``cruise-smc sweep`` end to end: every output format, YAML configs, Dask and the digital
engine, equal to the library's sweep."""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest

import cruise_smc as cs
import cruise_smc.digital as dg
from cruise_smc.cli import main
from cruise_smc.digital.sweep import _noise_seeds
from cruise_smc.montecarlo import Normal, Uniform, monte_carlo, relative
from cruise_smc.sweepconfig import read_outcomes

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from clitools import CONFIG, DIGITAL_CONFIG, run

# -- sweep ----------------------------------------------------------------------------------
SPEC = {
    "x1": Uniform(-2, 2),
    "x2": 0.0,
    "b": relative(2.427, 0.3),
    "alpha": Normal(4.854, 0.2),
    "beta": 1.0,
}


@pytest.fixture(scope="module")
def expected_sweep() -> Any:
    sweep = monte_carlo(SPEC, 5000, seed=11, t_end=10.0, settle_tol=0.01, progress=False)
    return sweep.to_pandas().reset_index(drop=True)


def check_table(df: Any, want: Any) -> None:
    assert list(df.columns) == list(want.columns)
    for col in want.columns:
        np.testing.assert_array_equal(
            np.asarray(df[col], dtype=np.float64),
            np.asarray(want[col], dtype=np.float64),
            err_msg=col,
        )


@pytest.mark.parametrize("suffix", [".parquet", ".csv", ".nc"])
def test_sweep_outputs(tmp_path: Path, suffix: str, expected_sweep: Any) -> None:
    pd = pytest.importorskip("pandas")
    cfg = tmp_path / "sweep.toml"
    cfg.write_text(CONFIG)
    out = tmp_path / f"out{suffix}"
    code = main(["sweep", str(cfg), "--out", str(out), "--no-progress"])
    assert code == 0
    df = read_outcomes(out)
    check_table(df, expected_sweep)
    pd.testing.assert_frame_equal(df, expected_sweep)  # and the dtypes


def test_sweep_yaml_and_output_from_config(
    tmp_path: Path, expected_sweep: Any, capsys: pytest.CaptureFixture[str]
) -> None:
    pytest.importorskip("pandas")
    pytest.importorskip("yaml")
    cfg = tmp_path / "sweep.yaml"
    cfg.write_text(
        "n: 5000\nseed: 11\noutput: res.csv\ninputs:\n  x1: {uniform: [-2, 2]}\n  x2: 0.0\n"
        "  b: {relative: 0.3, nominal: 2.427}\n  alpha: {normal: [4.854, 0.2]}\n  beta: 1.0\n"
        "run:\n  t_end: 10.0\n  settle_tol: 0.01\n"
    )
    proc = run("sweep", str(cfg), "--no-progress", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    check_table(read_outcomes(tmp_path / "res.csv"), expected_sweep)
    sweep = monte_carlo(SPEC, 5000, seed=11, t_end=10.0, settle_tol=0.01, progress=False)
    assert str(sweep.basin_fractions()[cs.Basin.GAMMA_R]) in proc.stdout
    capsys.readouterr()


def test_sweep_on_dask(tmp_path: Path, expected_sweep: Any) -> None:
    distributed = pytest.importorskip("distributed")
    pytest.importorskip("pandas")
    cfg = tmp_path / "sweep.toml"
    cfg.write_text(CONFIG.replace("[run]", "[run]\nchunk_size = 1024"))
    with distributed.LocalCluster(
        n_workers=1, threads_per_worker=2, processes=False, protocol="tcp", dashboard_address=None
    ) as cluster:
        code = main(
            [
                "sweep",
                str(cfg),
                "--out",
                str(tmp_path / "d.parquet"),
                "--no-progress",
                "--dask",
                cluster.scheduler_address,
            ]
        )
    assert code == 0
    check_table(read_outcomes(tmp_path / "d.parquet"), expected_sweep)


@pytest.mark.parametrize("suffix", [".parquet", ".csv", ".nc"])
def test_sweep_digital(tmp_path: Path, suffix: str, capsys: pytest.CaptureFixture[str]) -> None:
    pd = pytest.importorskip("pandas")
    cfg = tmp_path / "digital.toml"
    cfg.write_text(DIGITAL_CONFIG)
    out = tmp_path / f"d{suffix}"
    assert main(["sweep", str(cfg), "--out", str(out)]) == 0  # no bar: the engine has none
    spec = {
        "x1": 0.5,
        "x2": 1.5,
        "b": 2.427,
        "alpha": 4.854,
        "beta": 1.0,
        "period": Uniform(1e-3, 8e-3),
        "coulomb": Uniform(0.0, 0.2),
        "counts_per_rev": 16000,
        "noise_std": 1e-4,
        "observer": "discrete",
    }
    want = dg.monte_carlo(spec, 48, seed=7, t_end=4.0, method="lhs", window=0.4)
    assert np.all(want.status == 0)
    if suffix == ".nc":
        xr = pytest.importorskip("xarray")
        with xr.open_dataset(out) as ds:
            assert ds.attrs["method"] == "lhs"
    df = read_outcomes(out, "digital")
    check_table(df, want.to_pandas())
    assert list(df.columns[:2]) == ["period", "coulomb"]
    stdout = capsys.readouterr().out
    assert "48/48 valid runs (seed 7, lhs)" in stdout
    q = want.quantiles("position_bound")
    assert f"50% {q[1]:.4g}" in stdout
    # --n overrides the config's n; a row's metrics are those of its single run.
    assert main(["sweep", str(cfg), "--out", str(tmp_path / "n.csv"), "--n", "5"]) == 0
    small = pd.read_csv(tmp_path / "n.csv")
    assert len(small) == 5
    i = 3
    tr = dg.simulate(
        cs.Axis(2.427, 4.854, 1.0),
        (0.5, 1.5),
        4.0,
        period=float(small["period"][i]),
        coulomb=float(small["coulomb"][i]),
        counts_per_rev=16000,
        noise_std=1e-4,
        seed=int(_noise_seeds(7, i, i + 1)[0]),
    )
    assert tr.metrics(window=0.4).velocity_bound == small["velocity_bound"][i]


def test_sweep_until_a_precision_target(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """``--until``: the sweep stops at the first look meeting the target, says so with the
    half-widths, and writes exactly the samples that ran (the first chunks); a malformed
    target, or one for the digital engine, is one line before any work."""
    cfg = tmp_path / "c.toml"
    cfg.write_text(CONFIG.replace("n = 5000", "n = 1000000"), encoding="utf-8")
    out = tmp_path / "o.parquet"
    args = ["sweep", str(cfg), "--out", str(out), "--no-progress", "--until", "GAMMA_R:2e-2"]
    assert main(args) == 0
    text = capsys.readouterr().out
    assert "stopped: the precision targets were met; half-widths GAMMA_R" in text
    df = read_outcomes(out)
    want = monte_carlo(
        SPEC,
        10**6,
        seed=11,
        t_end=10.0,
        settle_tol=0.01,
        until={"GAMMA_R": 2e-2},
        progress=False,
    )
    assert want.stopped_by == "until" and len(df) == want.n_completed < 10**6
    np.testing.assert_array_equal(df["basin"].to_numpy(), want.outcomes.basin[: len(df)])
    for bad, words in [
        ("GAMMA_R", "invalid input --until: expected FRACTION:HALF_WIDTH"),
        ("gamma:1e-3", "invalid input --until: unknown fraction 'gamma'"),
    ]:
        assert main([*args[:-1], bad]) == 1
        assert words in capsys.readouterr().err
    dcfg = tmp_path / "d.toml"
    dcfg.write_text(DIGITAL_CONFIG, encoding="utf-8")
    assert main(["sweep", str(dcfg), "--out", str(tmp_path / "d.csv"), "--until", "T:1e-2"]) == 2
    assert "a digital sweep has no basin or success fractions" in capsys.readouterr().err
    assert not (tmp_path / "d.csv").exists()


def test_until_with_stats_only_and_a_dataset(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """``--until`` goes with ``--stats-only`` and ``--dataset``: the same stop and half-widths
    as the sweep in memory, said the same way; the commands printed to continue them keep
    ``--until``."""
    from cruise_smc.cli import build_parser
    from cruise_smc.cli.sweep import continue_command, stats_command
    from cruise_smc.dataset import read_dataset

    cfg = tmp_path / "c.toml"
    cfg.write_text(CONFIG.replace("n = 5000", "n = 1000000"), encoding="utf-8")
    want = monte_carlo(
        SPEC, 10**6, seed=11, t_end=10.0, settle_tol=0.01, until={"GAMMA_R": 2e-2}, progress=False
    )
    widths = f"half-widths GAMMA_R {want.half_widths['GAMMA_R']:.3g}"
    base = ["sweep", str(cfg), "--no-progress", "--until", "GAMMA_R:2e-2"]
    journal = tmp_path / "j"
    assert main([*base, "--stats-only", "--journal", str(journal)]) == 0
    text = capsys.readouterr().out
    assert f"{want.n_completed}/1000000 samples, statistics only" in text
    assert "stopped: the precision targets were met; " + widths in text
    ds = tmp_path / "ds"
    assert main([*base, "--dataset", str(ds)]) == 0
    text = capsys.readouterr().out
    assert f"{want.n_completed}/1000000 samples" in text and widths in text
    written = read_dataset(ds)
    assert written.stopped_by == "until" and written.n_completed == want.n_completed
    assert sorted(ds.glob("part-*.parquet")) == written.files
    ns = build_parser().parse_args([*base, "--dataset", str(ds)])
    assert "--until GAMMA_R:2e-2" in continue_command(ns, ds, 10**6)
    ns = build_parser().parse_args([*base, "--stats-only", "--journal", str(journal)])
    assert "--until GAMMA_R:2e-2" in stats_command(ns)

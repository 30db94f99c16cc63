"""``cruise-smc sweep`` of a config with ``estimator = "conditional"``: the estimates printed,
the draws written, statistics only with a journal, and the refusals."""

from __future__ import annotations

import sys
from pathlib import Path

import pandas as pd
import pytest

from cruise_smc.basin import Basin
from cruise_smc.cli import main
from cruise_smc.montecarlo import Uniform, monte_carlo, relative

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from clitools import DIGITAL_CONFIG, one_error_line, run

CONFIG = """
n = 4096
seed = 5
method = "sobol"
estimator = "conditional"
[inputs]
x1 = {uniform = [-3, 3]}
x2 = {uniform = [-2, 2]}
b = {relative = 0.3, nominal = 2.427}
alpha = {relative = 0.3, nominal = 4.854}
beta = 1.0
[run]
chunk_size = 1024
"""
SPEC = {
    "x1": Uniform(-3, 3),
    "x2": Uniform(-2, 2),
    "b": relative(2.427, 0.3),
    "alpha": relative(4.854, 0.3),
    "beta": 1.0,
}


def test_prints_the_estimates_and_writes_the_draws(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    cfg = tmp_path / "c.toml"
    cfg.write_text(CONFIG)
    out = tmp_path / "draws.csv"
    assert main(["sweep", str(cfg), "--no-progress", "--out", str(out)]) == 0
    text = capsys.readouterr().out
    lib = monte_carlo(SPEC, 4096, seed=5, method="sobol", estimator="conditional", progress=False)
    for b, e in lib.basin_fractions().items():
        assert f"{b.name:8s} {e}" in text
    assert "4096/4096 parameter draws, conditional estimator" in text
    df = pd.read_csv(out)
    assert list(df.columns) == ["b", "alpha", "P_GAMMA_R", "P_GAMMA_L", "P_T", "valid"]
    assert df["P_GAMMA_R"].mean() == pytest.approx(lib.basin_fractions()[Basin.GAMMA_R].value)
    # Statistics only, journaled next to the config, with a precision target.
    argv = ["sweep", str(cfg), "--no-progress", "--stats-only", "--until", "GAMMA_R:1e-5"]
    assert main(argv) == 0
    text = capsys.readouterr().out
    assert "stopped: the precision targets were met" in text
    assert (tmp_path / "c.stats" / "header.json").is_file()


def test_refusals_are_one_line_errors(tmp_path: Path) -> None:
    cfg = tmp_path / "c.toml"
    cfg.write_text(CONFIG.replace("[run]", "[run]\nt_end = 5.0"))
    err = one_error_line(run("sweep", str(cfg), "--no-progress", "--out", "x.csv").stderr)
    assert "estimator" in err and "t_end" in err
    cfg.write_text(CONFIG)
    err = one_error_line(run("sweep", str(cfg), "--until", "settle:1e-3", "--out", "x.csv").stderr)
    assert "until" in err and "conditional" in err
    err = one_error_line(run("sweep", str(cfg), "--dataset", str(tmp_path / "d")).stderr)
    assert "--dataset" in err and "conditional" in err
    dig = tmp_path / "d.toml"
    dig.write_text('estimator = "conditional"\n' + DIGITAL_CONFIG)
    err = one_error_line(run("sweep", str(dig), "--out", "x.csv").stderr)
    assert "exact engine" in err and "estimator" in err

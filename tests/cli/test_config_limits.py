"""Sweep configs are parsed within bounds and refused in one line naming the file and the key
path: alias bombs, deep nesting, duplicate YAML keys, recursive aliases, non-finite numbers;
a sweep whose NetCDF output cannot be written, or whose fractions would all be NaN, ends in one
line too."""

from __future__ import annotations

import sys
import time
from pathlib import Path

import pytest

from cruise_smc import sweepconfig
from cruise_smc.cli import main
from cruise_smc.sweepconfig import load_config

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from clitools import CONFIG, one_error_line, run

pytest.importorskip("yaml")

SMALL = CONFIG.replace("n = 5000", "n = 20")
YAML = """n: 20
seed: 1
inputs:
  x1: {uniform: [-2, 2]}
  x2: 0.0
  b: 2.427
  alpha: 4.854
  beta: 1.0
run:
  t_end: 1.0
"""


def alias_bomb(levels: int) -> str:
    """``levels`` chained aliases of nine uses each: 9**levels values once expanded."""
    lines = ["a0: &a0 [1, 2, 3, 4, 5, 6, 7, 8, 9]"]
    lines += [f"a{i}: &a{i} [{', '.join([f'*a{i - 1}'] * 9)}]" for i in range(1, levels + 1)]
    return "\n".join([*lines, f"n: *a{levels}"]) + "\n"


def refused(tmp_path: Path, name: str, text: str) -> str:
    path = tmp_path / name
    path.write_text(text)
    with pytest.raises(ValueError) as info:
        load_config(path)
    msg = str(info.value)
    assert msg.startswith(f"config {path}: ") and "\n" not in msg
    return msg


def test_an_alias_bomb_is_refused_at_once(tmp_path: Path) -> None:
    text = alias_bomb(9)
    assert len(text) < 600  # 9**10 values once expanded
    start = time.perf_counter()
    msg = refused(tmp_path, "bomb.yaml", text)
    assert time.perf_counter() - start < 5.0
    assert f"more than {sweepconfig.MAX_VALUES} values" in msg
    assert len(msg) < 300  # the expanded input is never shown
    # Ten levels (3.5e9 values) just as fast.
    assert "values" in refused(tmp_path, "bomb10.yaml", alias_bomb(10))


@pytest.mark.parametrize("suffix", [".toml", ".yaml"])
def test_a_config_nested_700_deep_is_one_line(tmp_path: Path, suffix: str) -> None:
    deep = "[" * 700 + "]" * 700
    text = (
        SMALL.replace("x2 = 0.0", f"x2 = {deep}")
        if suffix == ".toml"
        else YAML.replace("x2: 0.0", f"x2: {deep}")
    )
    path = tmp_path / f"deep{suffix}"
    path.write_text(text)
    proc = run("sweep", str(path), "--out", str(tmp_path / "o.csv"), "--no-progress")
    assert proc.returncode == 1
    line = one_error_line(proc.stderr)
    assert "nested too deeply" in line and "RecursionError" not in line


def test_nesting_past_the_limit_names_the_key_path(tmp_path: Path) -> None:
    deep = "[" * 9 + "1" + "]" * 9
    msg = refused(tmp_path, "deep.yaml", YAML.replace("x2: 0.0", f"x2: {deep}"))
    assert "inputs.x2[0][0][0][0][0][0][0]: nested deeper than 8 levels" in msg


def test_duplicate_and_recursive_yaml_keys_are_errors(tmp_path: Path) -> None:
    msg = refused(tmp_path, "dup.yaml", YAML.replace("  b: 2.427\n", "  b: 2.427\n  b: 3.0\n"))
    assert "inputs.b: duplicate key" in msg
    msg = refused(tmp_path, "top.yaml", YAML + "seed: 2\n")
    assert "seed: duplicate key" in msg
    assert "recursive value" in refused(tmp_path, "rec.yaml", "n: &a [*a]\n")


def test_a_config_above_the_size_limit_is_refused(tmp_path: Path) -> None:
    big = SMALL + "#" * (sweepconfig.MAX_CONFIG_BYTES + 1) + "\n"
    assert "larger than" in refused(tmp_path, "big.toml", big)


@pytest.mark.parametrize(
    ("old", "new", "where"),
    [
        ("x2 = 0.0", "x2 = nan", "inputs.x2: Input should be a finite number, got nan"),
        ("t_end = 10.0", "t_end = inf", "run.t_end: Input should be a finite number, got inf"),
        ("b = {relative", "b = {relative = -inf, x = 0} # {relative", "inputs.b"),
    ],
)
def test_non_finite_numbers_are_refused_at_their_key_path(
    tmp_path: Path, old: str, new: str, where: str
) -> None:
    assert where in refused(tmp_path, "c.toml", CONFIG.replace(old, new))


def test_a_netcdf_write_failure_is_one_line(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    pytest.importorskip("netCDF4")
    import xarray as xr

    def full_disk(*args: object, **kwargs: object) -> None:
        raise RuntimeError("NetCDF: HDF error")  # what netCDF4 raises on a full disk

    config = tmp_path / "c.toml"
    config.write_text(SMALL)
    monkeypatch.setattr(xr.Dataset, "to_netcdf", full_disk)
    out = tmp_path / "o.nc"
    assert main(["sweep", str(config), "--out", str(out), "--no-progress"]) == 1
    line = one_error_line(capsys.readouterr().err)
    assert "NetCDF output could not be written (NetCDF: HDF error)" in line
    assert "disk may be full" in line
    assert not out.exists()


def test_a_sweep_of_subnormal_b_exits_1_without_nan(tmp_path: Path) -> None:
    config = tmp_path / "c.toml"
    config.write_text(SMALL.replace("b = {relative = 0.3, nominal = 2.427}", "b = 1e-320"))
    proc = run("sweep", str(config), "--out", str(tmp_path / "o.csv"), "--no-progress")
    assert proc.returncode == 1
    assert "none of the 20 exact runs is valid" in one_error_line(proc.stderr)
    assert "nan" not in proc.stdout.lower()


def test_the_cli_refuses_a_start_lost_around_its_target() -> None:
    proc = run(
        "simulate",
        *("--b", "2", "--alpha", "5", "--beta", "1", "--x0", "-1", "0"),
        *("--target", "1e308", "--settle-tol", "1e-3"),
    )
    assert proc.returncode == 1
    assert "cannot hold the start -1.0" in one_error_line(proc.stderr)

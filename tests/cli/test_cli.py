"""The ``cruise-smc`` command line end to end, into temporary folders: ``reproduce`` subsets,
``simulate``, ``basin``, and the error paths (one line ``cruise-smc: error: ...``, non-zero)
and the checks made before any work. The sweep subcommand is in ``test_cli_sweep.py``; the
report of the default ``reproduce`` in ``tests/reproduce/test_report.py``.
"""

from __future__ import annotations

import csv
import json
import math
import subprocess
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest

import cruise_smc as cs
import cruise_smc.digital as dg
from cruise_smc.cli import base as cli_base
from cruise_smc.cli import basin as cli_basin
from cruise_smc.cli import build_parser, main
from cruise_smc.cli import simulate as cli_simulate
from cruise_smc.reproduce import (
    ENGINE_DIGITAL,
    ENGINE_EXACT,
    ENGINE_ROBOT,
)

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from clitools import CONFIG, DIGITAL_CONFIG, assert_png, one_error_line, run, script


def test_reproduce_quick_subset_through_the_module(tmp_path: Path) -> None:
    proc = run(
        "reproduce",
        "--quick",
        "--no-progress",
        "--out",
        str(tmp_path / "new" / "r"),  # the folder is created with its parents
        "--steps",
        "example9",
        "basins",
    )
    assert proc.returncode == 0, proc.stderr
    assert sorted(p.name for p in (tmp_path / "new" / "r").glob("*.png")) == [
        "fig2b_basins.png",
        "fig7_torsional.png",
    ]
    for name in ("fig2b_basins.png", "fig7_torsional.png"):
        assert_png(tmp_path / "new" / "r" / name)
    nums = json.loads((tmp_path / "new" / "r" / "numbers.json").read_text())
    assert set(nums) == {"example9", "basins"}
    md = (tmp_path / "new" / "r" / "report.md").read_text()
    assert "(--quick sizes)" in md
    assert f"Engines: {ENGINE_EXACT} for example9, basins." in md  # only the steps run
    assert ENGINE_ROBOT not in md and ENGINE_DIGITAL not in md


def test_reproduce_quick_digital_steps(tmp_path: Path) -> None:
    out = tmp_path / "q"
    assert (
        main(
            [
                "reproduce",
                "--quick",
                "--no-progress",
                "--out",
                str(out),
                "--steps",
                "digital_sweep",
                "example10",
            ]
        )
        == 0
    )
    assert sorted(p.name for p in out.glob("*.png")) == [
        "digital_sweep.png",
        "fig10_digital_phase.png",
        "fig9_digital.png",
    ]
    for p in out.glob("*.png"):
        assert_png(p)
    nums = json.loads((out / "numbers.json").read_text())
    assert list(nums) == ["digital_sweep", "example10"]  # the order asked for
    assert nums["digital_sweep"]["runs"] == 48
    assert nums["example10"]["samples"] == 1132  # the run itself does not shrink
    md = (out / "report.md").read_text()
    assert f"Engines: {ENGINE_DIGITAL} for digital_sweep, example10." in md
    assert md.count(f"*Engine: {ENGINE_DIGITAL}.*") == 2 and ENGINE_EXACT not in md


# -- simulate -------------------------------------------------------------------------------
def read_events(path: Path) -> list[dict[str, str]]:
    with path.open(newline="") as fh:
        return list(csv.DictReader(fh))


def test_simulate_prints_events_and_writes_csv_and_plot(tmp_path: Path, torsional: cs.Axis) -> None:
    csv_path, png = tmp_path / "ev.csv", tmp_path / "tr.png"
    proc = subprocess.run(
        [
            script(),
            "simulate",
            "--x0",
            "0.5",
            "1.5",
            "--t-end",
            "5",
            "--csv",
            str(csv_path),
            "--plot",
            str(png),
            "--print-events",
            "1000",
        ],
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )
    assert proc.returncode == 0, proc.stderr
    tr = cs.simulate(torsional, (0.5, 1.5), 5.0)
    rows = read_events(csv_path)
    assert len(rows) == len(tr) == 76
    for i, row in enumerate(rows):
        assert float(row["t"]) == tr.t[i] and float(row["x1"]) == tr.x[i, 0]
        assert float(row["x2"]) == tr.x[i, 1] and float(row["e1"]) == tr.e[i, 0]
        assert (row["kind"], row["mode"]) == (tr.kind[i], tr.mode[i])
    assert_png(png)
    lines = proc.stdout.splitlines()
    assert lines[1].split() == ["t", "[s]", "x1", "x2", "kind", "->", "mode"]
    events = lines[2 : 2 + 76]
    assert [line.split()[-3:] for line in events] == [
        [k, "->", m] for k, m in zip(tr.kind, tr.mode, strict=True)
    ]
    assert [float(line.split()[0]) for line in events] == pytest.approx(tr.t, rel=1e-14)
    assert "status end: 76 events, 72 switches" in proc.stdout


def test_simulate_units_and_tracking(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    phys = tmp_path / "phys.csv"
    code = main(
        [
            "simulate",
            "--inertia",
            "0.0206",
            "--damping",
            "0.05",
            "--torque",
            "0.1",
            "--cruise-speed",
            "1",
            "--x0",
            "0.5",
            "1.5",
            "--t-end",
            "5",
            "--csv",
            str(phys),
        ]
    )
    assert code == 0
    default = tmp_path / "default.csv"
    assert main(["simulate", "--t-end", "5", "--csv", str(default)]) == 0
    assert phys.read_text() == default.read_text()

    axis_csv = tmp_path / "axis.csv"
    assert (
        main(
            [
                "simulate",
                "--b",
                "2",
                "--alpha",
                "5",
                "--beta",
                "1",
                "--d",
                "0.5",
                "--x0",
                "-1",
                "0",
                "--target",
                "0.5",
                "--settle-tol",
                "1e-3",
                "--csv",
                str(axis_csv),
            ]
        )
        == 0
    )
    tr = cs.simulate(cs.Axis(2.0, 5.0, 1.0, 0.5), (-1.0, 0.0), target=0.5, settle_tol=1e-3)
    rows = read_events(axis_csv)
    assert [float(r["t"]) for r in rows] == tr.t.tolist()
    assert rows[-1]["kind"] == "settled"

    track = tmp_path / "track.csv"
    assert (
        main(
            [
                "simulate",
                "--x0",
                "0",
                "0",
                "--track-cosine",
                "1",
                "1",
                "--t-end",
                "3",
                "--csv",
                str(track),
                "--print-events",
                "4",
            ]
        )
        == 0
    )
    out = capsys.readouterr().out
    assert "events not shown" in out
    trc = cs.simulate(
        cs.Axis.from_physical(0.0206, 0.05, 0.1, 1.0), (0.0, 0.0), 3.0, target=cs.Reference.cosine()
    )
    rows = read_events(track)
    assert [float(r["x1"]) for r in rows] == trc.x[:, 0].tolist()


# -- basin ----------------------------------------------------------------------------------
def test_basin_writes_png_and_npz(tmp_path: Path, torsional: cs.Axis) -> None:
    png, npz = tmp_path / "m.png", tmp_path / "m.npz"
    proc = run(
        "basin",
        "--n",
        "121",
        "81",
        "--x1",
        "-2",
        "2",
        "--x2",
        "-3",
        "3",
        "--png",
        str(png),
        "--npz",
        str(npz),
    )
    assert proc.returncode == 0, proc.stderr
    assert_png(png)
    with np.load(npz) as z:
        gx, gy = np.linspace(-2, 2, 121), np.linspace(-3, 3, 81)
        np.testing.assert_array_equal(z["x1"], gx)
        np.testing.assert_array_equal(z["x2"], gy)
        want = cs.classify_analytic(torsional, gx[None, :], gy[:, None])
        np.testing.assert_array_equal(z["labels"], want)
        np.testing.assert_array_equal(z["params"], torsional.params)
        assert str(z["method"]) == "simulate"
    frac = np.count_nonzero(want == cs.Basin.T) / want.size
    assert f"T        {frac:.6f}" in proc.stdout


# -- errors: one line, non-zero -----------------------------------------------------------
BAD_CONFIG = "n = 10\n[inputs]\nx1 = 0.5\nx2 = 0.0\nb = 1.0\nalpha = 5.0\nbeta = 1.0\n"


@pytest.mark.parametrize(
    ("args", "status", "needle"),
    [
        (["simulate", "--b", "1", "--alpha", "0.5", "--beta", "1", "--t-end", "1"], 1, "alpha"),
        (["simulate", "--t-end", "-1"], 1, "t_end"),
        (["simulate", "--settle-tol", "0"], 1, "settle_tol"),
        (
            [
                "simulate",
                "--inertia",
                "-1",
                "--damping",
                "0.05",
                "--torque",
                "0.1",
                "--cruise-speed",
                "1",
                "--t-end",
                "1",
            ],
            1,
            "inertia",
        ),
        (["simulate", "--b", "1", "--inertia", "1", "--t-end", "1"], 2, "not both"),
        (["simulate", "--b", "1", "--t-end", "1"], 2, "--alpha --beta"),
        (["simulate"], 2, "--t-end or --settle-tol"),
        (["simulate", "--x0", "1", "--t-end", "1"], 2, "--x0"),
        (["simulate", "--t-end", "abc"], 2, "--t-end"),
        (["simulate", "--t-end", "1", "--max-events", "-3"], 1, "max_events"),
        (["simulate", "--t-end", "1", "--target", "1", "--track-cosine", "1", "1"], 2, "both"),
        (["fly"], 2, "invalid choice"),
        ([], 2, "required"),
        (["basin", "--n", "1"], 1, "--n"),
        (["basin", "--x1", "2", "1"], 1, "--x1"),
        (["basin", "--threads", "0"], 1, "threads"),
        (["simulate", "--t-end", "1", "--print-events", "-1"], 1, "--print-events"),
        (["reproduce", "--steps", "nope", "--out", "{tmp}/r"], 1, "unknown steps"),
        (["reproduce", "--quick", "--out", "{tmp}/bad.toml"], 1, "bad.toml"),
        (["sweep", "{tmp}/missing.toml", "--out", "{tmp}/o.csv"], 1, "missing.toml: no such file"),
        (["sweep", "{tmp}/missing.yaml", "--out", "{tmp}/o.csv"], 1, "missing.yaml: no such file"),
        (["sweep", "{tmp}/binary.toml", "--out", "{tmp}/o.csv"], 1, "binary.toml: not a text file"),
        (["sweep", "{tmp}/bad.toml", "--out", "{tmp}/o.xlsx"], 1, ".parquet"),
        (["sweep", "{tmp}/bad.toml"], 2, "--out"),
        (["sweep", "{tmp}/typo.toml", "--out", "{tmp}/o.csv"], 1, "inputs.b"),
        (["sweep", "{tmp}/broken.toml", "--out", "{tmp}/o.csv"], 1, "invalid TOML"),
        (["sweep", "{tmp}/bad.json", "--out", "{tmp}/o.csv"], 1, ".toml"),
        (
            ["sweep", "{tmp}/engine.toml", "--out", "{tmp}/o.csv"],
            1,
            "engine.toml: engine: Input should be 'exact' or 'digital'",
        ),
        (["sweep", "{tmp}/d_settle.toml", "--out", "{tmp}/o.csv"], 1, "settle_tol"),
        (
            ["sweep", "{tmp}/d_no_t_end.toml", "--out", "{tmp}/o.csv"],
            1,
            "run.t_end: required by the",
        ),
        (["sweep", "{tmp}/d_observer.toml", "--out", "{tmp}/o.csv"], 1, "inputs.observer"),
        (["sweep", "{tmp}/d_measure.toml", "--out", "{tmp}/o.csv"], 1, "run.measure"),
        (["sweep", "{tmp}/d_gain.toml", "--out", "{tmp}/o.csv"], 1, "run.gain"),
        (["sweep", "{tmp}/exact_period.toml", "--out", "{tmp}/o.csv"], 1, "exact engine"),
        (
            ["sweep", "{tmp}/d_period.toml", "--out", "{tmp}/o.csv", "--no-progress"],
            1,
            "none of the 10",
        ),
        (
            ["sweep", "{tmp}/b_negative.toml", "--out", "{tmp}/o.csv", "--no-progress"],
            1,
            "none of the 10 exact runs is valid (status 4)",
        ),
        (["basin", "--n", "3", "4", "5"], 2, "--n takes N or NX NY, got 3 values"),
        (["sweep", "{tmp}/d_const_period.toml", "--out", "{tmp}/o.csv"], 1, "period: the"),
        (["sweep", "{tmp}/d_choice.toml", "--out", "{tmp}/o.csv"], 1, "inputs.delay.choice"),
    ],
)
def test_errors_are_one_line(
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
    args: list[str],
    status: int,
    needle: str,
) -> None:
    (tmp_path / "bad.toml").write_text(BAD_CONFIG)
    (tmp_path / "bad.json").write_text("{}")
    (tmp_path / "typo.toml").write_text(BAD_CONFIG.replace("b = 1.0", "b = {unifrom = [1, 2]}"))
    (tmp_path / "broken.toml").write_text("n = = 3")
    (tmp_path / "binary.toml").write_bytes(bytes(range(256)))
    digital = "engine = 'digital'\n" + BAD_CONFIG + "[run]\nt_end = 1.0\n"
    files = {
        "engine.toml": "engine = 'analog'\n" + BAD_CONFIG,
        "d_settle.toml": digital + "settle_tol = 0.1\n",
        "d_no_t_end.toml": digital.replace("t_end = 1.0", "window = 0.5"),
        "d_observer.toml": digital.replace("[run]", "observer = 'kalman'\n[run]"),
        "d_measure.toml": digital + "measure = 'shaft'\n",
        "d_gain.toml": digital + "gain = [1.0]\n",
        "exact_period.toml": BAD_CONFIG + "period = 0.001\n",
        "d_period.toml": digital.replace("[run]", "period = {uniform = [-2e-3, -1e-3]}\n[run]"),
        "d_const_period.toml": digital.replace("[run]", "period = -0.001\n[run]"),
        "d_choice.toml": digital.replace("[run]", "delay = {choice = ['yes']}\n[run]"),
        "b_negative.toml": BAD_CONFIG.replace("b = 1.0", "b = -1.0") + "[run]\nt_end = 1.0\n",
        "d_valid.toml": digital,
    }
    for name, text in files.items():
        (tmp_path / name).write_text(text)
    argv = [a.replace("{tmp}", str(tmp_path)) for a in args]
    assert main(argv) == status
    err = capsys.readouterr().err
    line = one_error_line(err)
    assert needle in line, line
    assert not (tmp_path / "o.csv").exists()  # nothing written on an error


def test_exact_sweep_with_some_invalid_rows_still_runs(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """The all-invalid guard refuses only a sweep with no valid row: with b drawn in
    [-1, 1], the rows with b <= 0 are flagged (status 4) and the fractions use the others."""
    pd = pytest.importorskip("pandas")
    cfg = tmp_path / "mixed.toml"
    cfg.write_text(
        BAD_CONFIG.replace("n = 10", "n = 40\nseed = 3").replace(
            "b = 1.0", "b = {uniform = [-1, 1]}"
        )
        + "[run]\nt_end = 10.0\n"
    )
    out = tmp_path / "m.csv"
    assert main(["sweep", str(cfg), "--out", str(out), "--no-progress"]) == 0
    df = pd.read_csv(out)
    invalid = np.asarray(df["status"] == 4)
    np.testing.assert_array_equal(invalid, np.asarray(df["b"] <= 0))
    assert 0 < invalid.sum() < 40
    decided = ~invalid & np.asarray(df["basin"] != 255)
    t = np.count_nonzero(decided & np.asarray(df["basin"] == int(cs.Basin.T)))
    stdout = capsys.readouterr().out
    assert f"T        {t / decided.sum():.4f}" in stdout
    # How many are invalid, why, and what the fractions count.
    n_bad, n_ok = int(invalid.sum()), int((~invalid).sum())
    assert "cruise-smc sweep: 40/40 samples (seed 3, random)" in stdout
    assert (
        f"  INVALID  {n_bad} of 40 samples (status 4, NaN outcomes) break a rule: b > 0 "
        f"({n_bad}); the fractions count the {n_ok} valid samples only"
    ) in stdout
    assert f"/{int(decided.sum())})" in stdout.split("T        ")[1]
    if decided.sum() < n_ok:
        assert f"UNDECIDED {n_ok - int(decided.sum())} of the {n_ok} valid samples" in stdout
    else:
        assert "UNDECIDED" not in stdout


def test_a_sweep_without_invalid_rows_prints_no_invalid_line(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    cfg = tmp_path / "ok.toml"
    cfg.write_text(
        BAD_CONFIG.replace("x1 = 0.5", "x1 = {uniform = [-1, 1]}") + "[run]\nt_end = 1.0\n"
    )
    assert main(["sweep", str(cfg), "--out", str(tmp_path / "ok.csv"), "--no-progress"]) == 0
    stdout = capsys.readouterr().out
    assert "10/10 samples" in stdout and "INVALID" not in stdout


# -- checks before the work ---------------------------------------------------------------
def forbid_work(monkeypatch: pytest.MonkeyPatch) -> None:
    """Make every engine entry point of the CLI fail the test if it is called."""

    def ran(*args: Any, **kwargs: Any) -> Any:
        raise AssertionError("the work ran before the check")

    monkeypatch.setattr(cli_simulate, "simulate", ran)
    monkeypatch.setattr(cli_basin, "basin_map", ran)
    monkeypatch.setattr("cruise_smc.montecarlo.monte_carlo", ran)
    monkeypatch.setattr(dg, "monte_carlo", ran)


@pytest.mark.parametrize(
    ("args", "needle"),
    [
        (["sweep", "{tmp}/c.toml", "--out", "{tmp}/nodir/o.csv"], "--out {tmp}/nodir/o.csv"),
        (["sweep", "{tmp}/d.toml", "--out", "{tmp}/nodir/o.nc"], "--out {tmp}/nodir/o.nc"),
        (["sweep", "{tmp}/out_in_config.toml"], "config output {tmp}/nodir/o.parquet"),
        (["simulate", "--t-end", "1", "--csv", "{tmp}/nodir/e.csv"], "--csv {tmp}/nodir"),
        (["simulate", "--t-end", "1", "--plot", "{tmp}/nodir/p.png"], "--plot {tmp}/nodir"),
        (["basin", "--npz", "{tmp}/nodir/m.npz"], "--npz {tmp}/nodir/m.npz"),
        (["basin", "--npz", "{tmp}/ok.npz", "--png", "{tmp}/nodir/m.png"], "--png {tmp}/nodir"),
    ],
)
def test_missing_output_folder_fails_before_the_work(
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
    monkeypatch: pytest.MonkeyPatch,
    args: list[str],
    needle: str,
) -> None:
    (tmp_path / "c.toml").write_text(CONFIG)
    (tmp_path / "d.toml").write_text(DIGITAL_CONFIG)
    (tmp_path / "out_in_config.toml").write_text(
        f"output = '{tmp_path}/nodir/o.parquet'\n" + CONFIG
    )
    forbid_work(monkeypatch)
    assert main([a.replace("{tmp}", str(tmp_path)) for a in args]) == 1
    line = one_error_line(capsys.readouterr().err)
    assert needle.replace("{tmp}", str(tmp_path)) in line, line
    assert f"the folder {tmp_path / 'nodir'} does not exist" in line
    assert sorted(p.name for p in tmp_path.iterdir()) == [
        "c.toml",
        "d.toml",
        "out_in_config.toml",
    ]  # nothing written (in particular not ok.npz)


def test_output_path_rules(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    forbid_work(monkeypatch)
    (tmp_path / "file.txt").write_text("")
    cases = [
        (["basin", "--npz", f"{tmp_path}/file.txt/m.npz"], f"{tmp_path}/file.txt is not a folder"),
        (["basin", "--png", str(tmp_path)], f"--png {tmp_path}: is a folder, not a file"),
        (["reproduce", "--out", f"{tmp_path}/file.txt"], "exists and is not a folder"),
    ]
    for args, needle in cases:
        assert main(args) == 1
        assert needle in one_error_line(capsys.readouterr().err)
    # An unwritable folder (root may write anywhere, so os.access stands in for the OS).
    monkeypatch.setattr(cli_base.os, "access", lambda *a, **k: False)
    assert main(["simulate", "--t-end", "1", "--csv", f"{tmp_path}/e.csv"]) == 1
    assert f"the folder {tmp_path} is not writable" in one_error_line(capsys.readouterr().err)
    assert main(["reproduce", "--out", str(tmp_path)]) == 1
    assert f"--out {tmp_path}: the folder is not writable" in one_error_line(
        capsys.readouterr().err
    )
    assert sorted(p.name for p in tmp_path.iterdir()) == ["file.txt"]


def test_huge_sizes_fail_upfront_without_traceback(tmp_path: Path) -> None:
    """Sizes beyond the memory limit: one line naming --n, the bytes needed and the limit."""
    limit = cli_base.memory_limit()
    if limit is None:  # pragma: no cover - an OS without sysconf
        pytest.skip("this OS does not report its physical memory")
    proc = run("basin", "--n", "100000")
    assert proc.returncode == 1, proc.stderr
    line = one_error_line(proc.stderr)
    # Per cell at least: x1 and x2 broadcast (2 x 8 bytes), the labels (1) and the batch
    # outputs: basin, status (uint8), n_switches (uint64) and 7 float64 columns = 66.
    assert line.startswith("cruise-smc: error: --n: a 100000 x 100000 basin map needs at least")
    assert f"{1e10 * 83:.3g} bytes" in line and "(10000000000 cells x 83 bytes)" in line
    assert f"this machine's {limit:.3g} bytes" in line
    cfg = tmp_path / "c.toml"
    cfg.write_text(CONFIG)
    proc = run("sweep", str(cfg), "--n", "100000000000", "--out", str(tmp_path / "x.csv"))
    assert proc.returncode == 1, proc.stderr
    line = one_error_line(proc.stderr)
    # Per sample: 3 drawn inputs (x1, b, alpha; 24 bytes) + 66 outputs + 1 completed flag,
    # twice (the sweep and the table written).
    assert "--n: a sweep of 100000000000 samples (exact engine) needs at least" in line
    assert "(100000000000 samples x 182 bytes)" in line and f"{1e11 * 182:.3g} bytes" in line
    assert not (tmp_path / "x.csv").exists()


def test_memory_check_against_the_limit(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setattr(cli_base, "memory_limit", lambda: 1_000_000)
    # Analytic map: 17 bytes per cell (two float64 grids broadcast, uint8 labels).
    assert main(["basin", "--method", "analytic", "--n", "300", "200"]) == 1  # 1.02e6 bytes
    line = one_error_line(capsys.readouterr().err)
    assert "1.02e+06 bytes of memory (60000 cells x 17 bytes)" in line
    assert "more than this machine's 1e+06 bytes; use a smaller --n" in line
    assert main(["basin", "--method", "analytic", "--n", "240", "240"]) == 0  # 979200 bytes
    assert "240 x 240 grid (analytic)" in capsys.readouterr().out
    # A digital LHS sweep: 2 drawn inputs (16 bytes) + 12 float64 metrics + the status byte,
    # twice, plus the design (16): 2 * (16 + 97) + 16 = 242 bytes per sample.
    cfg = tmp_path / "d.toml"
    cfg.write_text(DIGITAL_CONFIG.replace("n = 48", "n = 5000"))
    assert main(["sweep", str(cfg), "--out", str(tmp_path / "d.csv")]) == 1
    line = one_error_line(capsys.readouterr().err)
    assert line.startswith("cruise-smc: error: config n: a sweep of 5000 samples (digital engine)")
    assert "(5000 samples x 242 bytes)" in line and "use a smaller config n" in line


def test_memory_error_is_one_line(
    capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    def exhausted(*args: Any, **kwargs: Any) -> Any:
        raise MemoryError("Unable to allocate 74.5 GiB for an array with shape (10000000000,)")

    monkeypatch.setattr(cli_basin, "basin_map", exhausted)
    assert main(["basin", "--n", "50"]) == 1
    line = one_error_line(capsys.readouterr().err)
    assert line == (
        "cruise-smc: error: out of memory: Unable to allocate 74.5 GiB for an array with shape "
        "(10000000000,); use smaller sizes"
    )


def test_error_through_the_script_has_no_traceback() -> None:
    proc = subprocess.run(
        [script(), "simulate", "--b", "1", "--alpha", "0.5", "--beta", "1", "--t-end", "1"],
        capture_output=True,
        text=True,
        timeout=60,
        check=False,
    )
    assert proc.returncode == 1
    line = one_error_line(proc.stderr)
    assert "alpha > b*beta + |d|" in line
    assert proc.stdout == ""
    usage = run("basin", "--method", "guess")
    assert usage.returncode == 2
    assert "invalid choice" in one_error_line(usage.stderr)


@pytest.mark.parametrize("command", ["reproduce", "simulate", "basin", "sweep"])
def test_help_everywhere(command: str, capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as exc:
        main([command, "--help"])
    assert exc.value.code == 0
    out = capsys.readouterr().out
    assert out.startswith(f"usage: cruise-smc {command}")
    with pytest.raises(SystemExit):
        main(["--help"])
    assert "reproduce" in capsys.readouterr().out


@pytest.mark.parametrize(
    ("module", "args", "needle"),
    [
        ("matplotlib", ["simulate", "--t-end", "1", "--plot", "{tmp}/p.png"], "cruise_smc[plot]"),
        ("matplotlib", ["reproduce", "--out", "{tmp}/r"], "cruise_smc[plot]"),
        ("pyarrow", ["sweep", "{tmp}/c.toml", "--out", "{tmp}/o.parquet"], "pip install pyarrow"),
        ("xarray", ["sweep", "{tmp}/c.toml", "--out", "{tmp}/o.nc"], "pip install xarray"),
        ("netCDF4", ["sweep", "{tmp}/c.toml", "--out", "{tmp}/o.nc"], "pip install netCDF4"),
    ],
)
def test_missing_optional_dependency_is_one_line(
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
    monkeypatch: pytest.MonkeyPatch,
    module: str,
    args: list[str],
    needle: str,
) -> None:
    (tmp_path / "c.toml").write_text(BAD_CONFIG.replace("n = 10", "n = 10\n[run]\nt_end = 1.0"))
    monkeypatch.setitem(sys.modules, module, None)  # makes `import module` fail
    assert main([a.replace("{tmp}", str(tmp_path)) for a in args]) == 1
    assert needle in one_error_line(capsys.readouterr().err)
    assert not (tmp_path / "r").exists()


@pytest.mark.parametrize("value", ["-inf", "-Infinity", "-nan", "-1e-3", "-1.5E+2", "-.5", "-2."])
def test_negative_numbers_are_values_not_flags(value: str) -> None:
    """``--x0 0 -inf`` is two values (argparse alone reads ``-inf`` and ``-1e-3`` as flags)."""
    assert cli_base.NEGATIVE_NUMBER.match(value)
    ns = build_parser().parse_args(["simulate", "--x0", "0", value, "--target", value])
    assert ns.x0[0] == 0.0 and ns.target == pytest.approx(float(value), nan_ok=True)
    assert math.isnan(ns.x0[1]) if "nan" in value else ns.x0[1] == float(value)
    ns = build_parser().parse_args(["basin", "--x1", value, "3"])
    assert str(ns.x1[0]) == str(float(value))


@pytest.mark.parametrize("value", ["-x", "--inf", "-1e", "-e5", "-infx", "-1.2.3"])
def test_other_dashes_are_still_flags(value: str) -> None:
    assert not cli_base.NEGATIVE_NUMBER.match(value)


def test_non_finite_x0_is_a_value_error_naming_x0(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["simulate", "--x0", "0", "-inf", "--t-end", "1"]) == 1
    line = one_error_line(capsys.readouterr().err)
    assert "invalid input x0: must be finite" in line
    assert main(["simulate", "--x0", "-1e-3", "0", "--t-end", "1", "--print-events", "0"]) == 0
    out = capsys.readouterr()
    assert out.err == "" and "status end" in out.out

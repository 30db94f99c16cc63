"""``cruise-smc sweep CONFIG --stats-only``: statistics equal to the library's, a journal next
to the config, SIGKILL then the same command again ends bit-identical, SIGTERM exits 130 with
a command that continues, and a journal of another seed is refused in one line."""

from __future__ import annotations

import signal
import sys
from pathlib import Path
from typing import Any

import pytest

import cruise_smc as cs
import cruise_smc.digital as dg
from cruise_smc.cli import main
from cruise_smc.montecarlo import Normal, Uniform, monte_carlo, relative
from tests.sigint import interrupt

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from clitools import CONFIG, DIGITAL_CONFIG, one_error_line, run

SPEC = {
    "x1": Uniform(-2, 2),
    "x2": 0.0,
    "b": relative(2.427, 0.3),
    "alpha": Normal(4.854, 0.2),
    "beta": 1.0,
}
LIB: dict[str, Any] = {"seed": 11, "t_end": 10.0, "settle_tol": 0.01, "progress": False}
# Chunks that run to max_events (~0.05 s per chunk of 512 samples on one thread).
SLOW_CONFIG = """
n = 40960
seed = 3
[inputs]
x1 = {uniform = [-2, 2]}
x2 = {uniform = [-2, 2]}
b = {uniform = [2.3, 2.5]}
alpha = {uniform = [3.9, 5.8]}
beta = 1.0
[run]
t_end = 200.0
max_events = 2000
chunk_size = 512
threads = 1
"""
SLOW_SPEC = {
    "x1": Uniform(-2, 2),
    "x2": Uniform(-2, 2),
    "b": Uniform(2.3, 2.5),
    "alpha": Uniform(3.9, 5.8),
    "beta": 1.0,
}
SLOW_LIB: dict[str, Any] = {
    "seed": 3,
    "t_end": 200.0,
    "max_events": 2000,
    "chunk_size": 512,
    "progress": False,
    "rows": False,
}


def test_stats_only_prints_the_library_statistics_and_journals_next_to_the_config(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    cfg = tmp_path / "sweep.toml"
    cfg.write_text(CONFIG)
    argv = ["sweep", str(cfg), "--stats-only", "--no-progress", "--within", "settle:2.0"]
    assert main([*argv, "--map", "x1,-,settle,2.0,4"]) == 0
    out = capsys.readouterr().out
    journal = tmp_path / "sweep.stats"
    assert (journal / "header.json").is_file()
    rows = monte_carlo(SPEC, 5000, **LIB)
    assert str(rows.basin_fractions()[cs.Basin.GAMMA_R]) in out
    assert f"settle <= 2: {rows.fraction('settle', 2.0)}" in out
    assert "settle quantiles (to 1%)" in out
    st = monte_carlo(
        SPEC,
        5000,
        rows=False,
        within={"settle": [2.0]},
        maps=[("x1", None, "settle", 2.0, 4)],
        journal=journal,
        **LIB,
    )
    assert st.stopped_by == "n" and st.n_completed == 5000
    # Run again: everything is in the journal, nothing runs, the same statistics.
    assert main([*argv, "--map", "x1,-,settle,2.0,4"]) == 0
    assert capsys.readouterr().out == out


def test_digital_stats_only(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    cfg = tmp_path / "digital.toml"
    cfg.write_text(DIGITAL_CONFIG)
    journal = tmp_path / "j"
    assert (
        main(["sweep", str(cfg), "--stats-only", "--journal", str(journal), "--no-progress"]) == 0
    )
    out = capsys.readouterr().out
    assert "48/48 samples, statistics only" in out and "position_bound quantiles" in out
    assert len(list(journal.glob("chunk-*.json"))) >= 1
    assert dg.METRIC_NAMES  # the digital metrics are the outcomes summarised


@pytest.mark.slow
def test_bad_stats_options_are_one_line_errors(tmp_path: Path) -> None:
    cfg = tmp_path / "sweep.toml"
    cfg.write_text(CONFIG)
    for extra, rule in (
        (["--within", "settle"], "expected METRIC:T"),
        (["--within", "speed:1"], "unknown metric 'speed'"),
        (["--map", "b,alpha,settle"], "expected X,Y,METRIC,T,BINS"),
        (["--out", str(tmp_path / "x.csv")], "drop --out"),
    ):
        proc = run("sweep", str(cfg), "--stats-only", "--no-progress", *extra)
        assert proc.returncode != 0 and rule in one_error_line(proc.stderr), (extra, proc.stderr)
    proc = run("sweep", str(cfg), "--within", "settle:1", "--out", str(tmp_path / "x.csv"))
    assert proc.returncode != 0 and "--within needs --stats-only" in one_error_line(proc.stderr)


@pytest.mark.slow
def test_a_journal_of_another_seed_is_refused(tmp_path: Path) -> None:
    cfg = tmp_path / "sweep.toml"
    cfg.write_text(CONFIG.replace("n = 5000", "n = 300"))
    journal = tmp_path / "j"
    assert run("sweep", str(cfg), "--stats-only", "--journal", str(journal)).returncode == 0
    cfg.write_text(CONFIG.replace("n = 5000", "n = 300").replace("seed = 11", "seed = 12"))
    proc = run("sweep", str(cfg), "--stats-only", "--journal", str(journal))
    assert proc.returncode != 0
    assert "its seed is 11, this sweep's is 12" in one_error_line(proc.stderr)


CHILD = """
import sys
sys.path.insert(0, {root!r})
from cruise_smc.cli import main
started()
code = main(["sweep", {cfg!r}, "--stats-only", "--no-progress", "--within", "cruise:1.0"])
returned()
result(code=code)
"""


@pytest.mark.slow
@pytest.mark.parametrize("sig", [signal.SIGKILL, signal.SIGTERM], ids=["SIGKILL", "SIGTERM"])
def test_killed_then_the_same_command_ends_bit_identical(tmp_path: Path, sig: Any) -> None:
    root = str(Path(__file__).resolve().parents[2])
    cfg = tmp_path / "slow.toml"
    cfg.write_text(SLOW_CONFIG)
    journal = tmp_path / "slow.stats"
    out = interrupt(CHILD.format(root=root, cfg=str(cfg)), delay=1.0, sig=sig, cwd=Path(root))
    if sig == signal.SIGKILL:
        assert out.returncode == -signal.SIGKILL
    else:
        assert out.result == {"code": 130}, out.stderr
        assert "Continue with: cruise-smc sweep" in out.stderr
    kept = list(journal.glob("chunk-*.json"))
    assert 0 < len(kept) < 80, len(kept)
    proc = run("sweep", str(cfg), "--stats-only", "--no-progress", "--within", "cruise:1.0")
    assert proc.returncode == 0, proc.stderr
    assert "40960/40960 samples" in proc.stdout
    within = {"cruise": [1.0]}
    done = monte_carlo(SLOW_SPEC, 40960, within=within, journal=journal, **SLOW_LIB)
    fresh = monte_carlo(SLOW_SPEC, 40960, within=within, **SLOW_LIB)
    assert done.stats == fresh.stats

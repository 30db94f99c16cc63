"""cruise-smc identify / tune: reports written into tmp folders, errors on stderr."""

from __future__ import annotations

import pytest

import cruise_smc as cs
import cruise_smc.digital as dg
from cruise_smc.cli import main
from cruise_smc.design import EncoderLog

TOML = """alpha = 4.854
margin = 0.1
outcome = "settle"
settle_tol = 1e-3
t_end = 20.0

[scenarios]
levels = 3
b = [2.0, 3.0]
d = [-0.3, 0.3]
x1 = [0.3, 2.0]
"""


def test_identify_writes_report(tmp_path, capsys) -> None:
    tr = dg.simulate(cs.Axis(2.427, 4.854, 1.0, 0.3), (0.5, 1.5), 5.0, counts_per_rev=16000)
    log = tmp_path / "log.csv"
    EncoderLog.from_digital(tr).to_csv(log)
    out = tmp_path / "out"
    assert main(["identify", str(log), "--out", str(out), "--b", "2", "--alpha", "4"]) == 0
    text = (out / "report.md").read_text()
    assert "model: `input`" in text and "| b (1/s) | 2.427" in text
    assert (out / "fit.png").stat().st_size > 1000
    assert "report:" in capsys.readouterr().out


def test_identify_positions_only_log(tmp_path) -> None:
    tr = cs.simulate(cs.Axis(2.427, 4.854, 1.0, 0.3), (0.5, 1.5), 5.0)
    log = tmp_path / "pos.csv"
    EncoderLog.from_trajectory(tr, [0.005 * k for k in range(1, 800)]).to_csv(log)
    out = tmp_path / "out"
    assert main(["identify", str(log), "--out", str(out), "--b", "2.3", "--alpha", "4.6"]) == 0
    text = (out / "report.md").read_text()
    assert "model: `closed_loop`" in text and "| alpha (rad/s²) | 4.854" in text


def test_identify_sampled_positions_only_log(tmp_path, capsys) -> None:
    tr = dg.simulate(cs.Axis(2.427, 4.854, 1.0, 0.3), (0.5, 1.5), 5.0, counts_per_rev=16000)
    log = tmp_path / "pos.csv"
    EncoderLog.from_digital(tr, inputs=False).to_csv(log)
    out = tmp_path / "out"
    args = ["identify", str(log), "--out", str(out), "--b", "2", "--alpha", "4"]
    assert main([*args, "--model", "digital"]) == 1
    assert "invalid input period: model 'digital' needs" in capsys.readouterr().err
    assert main([*args, "--period", str(dg.ECP_PERIOD), "--counts", "16000"]) == 0
    text = (out / "report.md").read_text()
    assert "model: `digital`" in text and "| alpha (rad/s²) | 4.85" in text


def test_identify_bad_log(tmp_path, capsys) -> None:
    log = tmp_path / "bad.csv"
    log.write_text("time,y\n0,0\n")
    assert main(["identify", str(log), "--out", str(tmp_path / "o")]) == 1
    err = capsys.readouterr().err
    assert err.startswith("cruise-smc: error: invalid log") and "missing column(s) t" in err


def test_tune_writes_report(tmp_path, capsys) -> None:
    cfg = tmp_path / "tune.toml"
    cfg.write_text(TOML)
    out = tmp_path / "out"
    assert main(["tune", str(cfg), "--out", str(out)]) == 0
    text = (out / "report.md").read_text()
    assert "worst case of the settle time" in text and "| beta (rad/s) | 1.21" in text
    assert (out / "tune.png").stat().st_size > 1000
    assert "beta = 1.21" in capsys.readouterr().out


def test_tune_draws_and_quantile(tmp_path) -> None:
    cfg = tmp_path / "tune.toml"
    cfg.write_text(
        'alpha = 4.854\noutcome = "settle"\nsettle_tol = 1e-3\nquantile = 0.5\n'
        "[scenarios]\nn = 20\nseed = 3\nb = {uniform = [2.0, 3.0]}\nx1 = {normal = [1.0, 0.2]}\n"
    )
    assert main(["tune", str(cfg), "--out", str(tmp_path / "o")]) == 0
    assert "0.5 quantile" in (tmp_path / "o" / "report.md").read_text()


@pytest.mark.parametrize(
    ("text", "match"),
    [
        ("alpha = 4.854\nspeed = 1\n[scenarios]\nb = 2.0\nx1 = 1.0\n", "unknown key 'speed'"),
        ("margin = 0.1\n", "needs alpha and a [scenarios] table"),
        ("alpha = 4.854\n[scenarios]\nn = 5\nb = {beta = [1, 2]}\nx1 = 1.0\n", "scenarios.b"),
        ("alpha = 4.854\n[scenarios]\nb = 2.0\n", "the box needs a value or range of x1"),
    ],
)
def test_tune_config_errors(tmp_path, capsys, text: str, match: str) -> None:
    cfg = tmp_path / "bad.toml"
    cfg.write_text(text)
    assert main(["tune", str(cfg), "--out", str(tmp_path / "o")]) == 1
    assert match in capsys.readouterr().err


def test_out_is_a_file(tmp_path, capsys) -> None:
    cfg = tmp_path / "tune.toml"
    cfg.write_text(TOML)
    f = tmp_path / "file"
    f.write_text("")
    assert main(["tune", str(cfg), "--out", str(f)]) == 1
    assert "exists and is not a folder" in capsys.readouterr().err

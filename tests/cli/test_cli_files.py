"""The output files of the ``cruise-smc`` subcommands as users expect them: a symlink's target
written (the link kept), a FIFO and ``/dev/null``-like devices written directly (never
replaced by a regular file), a socket refused, every path and figure format checked before the
run and named with its option, errors naming the user's path (never the temporary name), and
``--resume`` of a missing file saying what is wrong."""

from __future__ import annotations

import os
import socket
import stat
import sys
import threading
from pathlib import Path

import pandas as pd
import pytest

from cruise_smc.cli import main

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from clitools import CONFIG, assert_png, device, one_error_line
from test_cli import forbid_work  # the engine entry points made to fail the test

SIMULATE = ["simulate", "--t-end", "2"]


def _reference_csv(tmp_path: Path) -> str:
    ref = tmp_path / "ref" / "events.csv"
    ref.parent.mkdir()
    assert main([*SIMULATE, "--csv", str(ref)]) == 0
    return ref.read_text()


def test_csv_through_a_symlink_writes_its_target(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    want = _reference_csv(tmp_path)
    data = tmp_path / "data"
    data.mkdir()
    target = data / "events.csv"
    target.write_text("old content")
    link = tmp_path / "link.csv"
    link.symlink_to(target)
    assert main([*SIMULATE, "--csv", str(link)]) == 0
    assert f"events written to {link}" in capsys.readouterr().out
    assert link.is_symlink() and os.readlink(link) == str(target)
    assert target.read_text() == want
    assert sorted(p.name for p in data.iterdir()) == ["events.csv"]


def test_csv_into_a_fifo_streams_it_and_keeps_the_fifo(tmp_path: Path) -> None:
    want = _reference_csv(tmp_path)
    fifo = tmp_path / "events.csv"
    os.mkfifo(fifo)
    got: list[str] = []
    reader = threading.Thread(target=lambda: got.append(fifo.read_text()), daemon=True)
    reader.start()
    assert main([*SIMULATE, "--csv", str(fifo)]) == 0
    reader.join(30)
    assert got == [want]
    assert stat.S_ISFIFO(os.stat(fifo).st_mode)


def test_outputs_into_character_devices_are_written_not_replaced(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    null = device(tmp_path, "null")
    assert main([*SIMULATE, "--csv", str(null)]) == 0
    assert stat.S_ISCHR(os.stat(null).st_mode)
    # A NetCDF sweep (HDF5 seeks in its file) into the device: made whole, then streamed.
    cfg = tmp_path / "c.toml"
    cfg.write_text(CONFIG.replace("n = 5000", "n = 64"))
    link = tmp_path / "discard.nc"  # the suffix names the format; the link, the device
    link.symlink_to(null)
    assert main(["sweep", str(cfg), "--out", str(link), "--no-progress"]) == 0
    assert link.is_symlink() and stat.S_ISCHR(os.stat(null).st_mode)
    full = device(tmp_path, "full")
    capsys.readouterr()
    assert main([*SIMULATE, "--csv", str(full)]) == 1
    line = one_error_line(capsys.readouterr().err)
    assert line == f"cruise-smc: error: cannot write {full}: No space left on device"
    assert stat.S_ISCHR(os.stat(full).st_mode)  # still the device, even for root


def test_special_files_and_unusable_folders_are_refused_before_the_run(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    forbid_work(monkeypatch)
    cfg = tmp_path / "c.toml"
    cfg.write_text(CONFIG)
    sock_path = tmp_path / "s.csv"
    with socket.socket(socket.AF_UNIX) as sock:
        sock.bind(str(sock_path))
        for args, option in (
            ([*SIMULATE, "--csv", str(sock_path)], "--csv"),
            (["sweep", str(cfg), "--out", str(sock_path)], "--out"),
        ):
            assert main(args) == 1
            line = one_error_line(capsys.readouterr().err)
            assert line.startswith(f"cruise-smc: error: {option} {sock_path}: is a socket")
        assert stat.S_ISSOCK(os.stat(sock_path).st_mode)
    # /proc takes no new file (even for root): said before the run, with the user's path.
    assert main([*SIMULATE, "--csv", "/proc/x.csv"]) == 1
    line = one_error_line(capsys.readouterr().err)
    assert line.startswith("cruise-smc: error: --csv /proc/x.csv: no file can be created in ")
    assert ".writing" not in line and "/proc/.x" not in line
    # A read-only folder (root writes anyway: os.access stands in for the OS then).
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o555)
    try:
        if os.access(ro, os.W_OK):
            monkeypatch.setattr(os, "access", lambda *a, **k: False)
        assert main(["basin", "--npz", str(ro / "m.npz")]) == 1
        line = one_error_line(capsys.readouterr().err)
        assert line == f"cruise-smc: error: --npz {ro / 'm.npz'}: the folder {ro} is not writable"
    finally:
        ro.chmod(0o755)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["c.toml", "ro", "s.csv"]


@pytest.mark.parametrize(
    ("args", "option", "name"),
    [
        ([*SIMULATE, "--plot", "{tmp}/run.txt"], "--plot", "run.txt"),
        ([*SIMULATE, "--csv", "{tmp}/e.csv", "--plot", "{tmp}/run"], "--plot", "run"),
        (["basin", "--n", "5", "--npz", "{tmp}/m.npz", "--png", "{tmp}/m.dat"], "--png", "m.dat"),
    ],
)
def test_a_figure_suffix_matplotlib_cannot_write_fails_before_the_run(
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
    monkeypatch: pytest.MonkeyPatch,
    args: list[str],
    option: str,
    name: str,
) -> None:
    forbid_work(monkeypatch)
    assert main([a.replace("{tmp}", str(tmp_path)) for a in args]) == 1
    line = one_error_line(capsys.readouterr().err)
    assert line.startswith(f"cruise-smc: error: {option} {tmp_path / name}: "), line
    assert "the figure's format is that of its suffix, one of" in line and ".png" in line
    assert list(tmp_path.iterdir()) == []  # nothing written, the CSV and .npz included


def test_a_figure_through_a_symlink_keeps_the_format_of_the_name_given(tmp_path: Path) -> None:
    target = tmp_path / "figure.data"  # a name without a figure suffix
    link = tmp_path / "run.png"
    link.symlink_to(target.name)
    assert main([*SIMULATE, "--plot", str(link)]) == 0
    assert link.is_symlink()
    assert_png(target)


def test_resume_of_a_missing_file_says_what_is_wrong(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    forbid_work(monkeypatch)
    cfg = tmp_path / "c.toml"
    cfg.write_text(CONFIG)
    out = tmp_path / "o.parquet"
    for resume, what in (
        (tmp_path / "missing.partial.parquet", "no such file"),
        (tmp_path / "nodir" / "o.partial.parquet", f"no folder {tmp_path / 'nodir'}"),
        (tmp_path, "is a folder without _manifest.json"),
    ):
        assert main(["sweep", str(cfg), "--out", str(out), "--resume", str(resume)]) == 1
        line = one_error_line(capsys.readouterr().err)
        assert line.startswith(f"cruise-smc: error: --resume {resume}: {what}"), line
        assert f"NAME.partial.SUFFIX (this sweep's: {tmp_path / 'o.partial.parquet'})" in line


def test_a_sweep_through_a_symlink_writes_its_target(tmp_path: Path) -> None:
    cfg = tmp_path / "c.toml"
    cfg.write_text(CONFIG.replace("n = 5000", "n = 64"))
    data = tmp_path / "data"
    data.mkdir()
    link = tmp_path / "o.csv"
    link.symlink_to(data / "real.csv")
    assert main(["sweep", str(cfg), "--out", str(link), "--no-progress"]) == 0
    assert link.is_symlink()
    assert len(pd.read_csv(data / "real.csv")) == 64
    assert sorted(p.name for p in data.iterdir()) == ["real.csv"]

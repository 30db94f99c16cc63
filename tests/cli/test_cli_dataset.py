"""``cruise-smc sweep CONFIG --dataset DIR``: real sweeps killed (SIGKILL at several moments,
SIGTERM) and a full disk lose at most the chunks in flight; the same command again finishes
the dataset with the bytes of an uninterrupted run; another sweep's folder is refused."""

from __future__ import annotations

import errno
import shlex
import signal
import subprocess
import sys
import time
import uuid
from pathlib import Path
from typing import Any

import pytest

pq = pytest.importorskip("pyarrow.parquet")

import cruise_smc.dataset as cds  # noqa: E402
from cruise_smc.cli import main  # noqa: E402
from cruise_smc.sweepconfig import read_outcomes  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from clitools import DIGITAL_CONFIG, one_error_line  # noqa: E402
from sigint import PRELUDE  # noqa: E402

# Every run goes to max_events: ~0.2-0.3 s per chunk of 512 samples on one thread, 24
# chunks in all, so a kill lands in the middle.
SLOW_CONFIG = """
n = 12288
seed = 1
method = "random"

[inputs]
x1 = {uniform = [-2, 2]}
x2 = {uniform = [-1, 1]}
b = {relative = 0.3, nominal = 2.427}
alpha = {normal = [4.854, 0.2]}
beta = 1.0

[run]
t_end = 200.0
max_events = 2000
threads = 1
chunk_size = 512
"""
CHUNKS = 24


def digests(folder: Path) -> dict[str, str]:
    """The chunk files of the dataset's manifest with their digests (none before it exists)."""
    if not (folder / cds.MANIFEST).exists():
        return {}
    manifest = cds.read_manifest(folder)  # with its log's records
    return {e["file"]: e["sha256"] for e in manifest["chunks"].values()}


@pytest.fixture(scope="module")
def config(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("cfg") / "sweep.toml"
    path.write_text(SLOW_CONFIG)
    return path


@pytest.fixture(scope="module")
def uninterrupted(config: Path, tmp_path_factory: pytest.TempPathFactory) -> dict[str, str]:
    folder = tmp_path_factory.mktemp("whole") / "d"
    assert main(["sweep", str(config), "--dataset", str(folder), "--no-progress"]) == 0
    files = digests(folder)
    assert len(files) == CHUNKS
    return files


def child(config: Path, folder: Path) -> str:
    argv = ["sweep", str(config), "--dataset", str(folder), "--no-progress"]
    return f"from cruise_smc.cli import main\nstarted()\nraise SystemExit(main({argv!r}))\n"


def stop_after(
    config: Path, folder: Path, chunks: int, sig: signal.Signals = signal.SIGKILL
) -> tuple[int, str]:
    """Run the sweep into ``folder`` in a child process and send it ``sig`` as soon as its
    manifest records ``chunks`` chunks (0: right after it starts); its exit status and
    stderr."""
    with subprocess.Popen(
        [sys.executable, "-c", PRELUDE + child(config, folder)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    ) as proc:
        assert proc.stdout is not None
        assert proc.stdout.readline().strip() == "started"
        deadline = time.monotonic() + 120
        while len(digests(folder)) < chunks and proc.poll() is None:
            assert time.monotonic() < deadline, "the sweep recorded no chunks"
            time.sleep(0.005)
        proc.send_signal(sig)
        _, err = proc.communicate(timeout=60)
        return proc.returncode, err


@pytest.mark.slow
@pytest.mark.parametrize("chunks", [0, 1, 12])
def test_sigkill_loses_at_most_the_chunks_in_flight_and_the_same_command_finishes(
    config: Path, uninterrupted: dict[str, str], tmp_path: Path, chunks: int
) -> None:
    folder = tmp_path / "d"
    assert stop_after(config, folder, chunks)[0] == -signal.SIGKILL
    durable = digests(folder)  # the manifest is whole, whenever the kill came
    assert chunks <= len(durable) < CHUNKS
    for name, digest in durable.items():  # every chunk recorded is the finished one
        assert uninterrupted[name] == digest
    assert main(["sweep", str(config), "--dataset", str(folder), "--no-progress"]) == 0
    assert digests(folder) == uninterrupted
    assert not [p for p in folder.iterdir() if p.name.startswith(".")]


@pytest.mark.slow
def test_sigterm_stops_with_130_and_the_printed_command_continues(
    config: Path, uninterrupted: dict[str, str], tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    folder = tmp_path / "d"
    status, stderr = stop_after(config, folder, 3, signal.SIGTERM)
    assert status == 130, stderr
    done = sum(e["rows_completed"] for e in cds.read_manifest(folder)["chunks"].values())
    assert 0 < done < 12288
    assert f"interrupted; {done} of 12288 samples are durable in {folder}" in stderr
    command = stderr.split("Continue with: ")[1].strip()
    words = shlex.split(command)
    assert words[:2] == ["cruise-smc", "sweep"] and "--resume" not in words
    assert main(words[1:]) == 0
    assert digests(folder) == uninterrupted
    # --resume DIR is the same as --dataset DIR: a finished dataset runs nothing.
    assert main(["sweep", str(config), "--resume", str(folder), "--no-progress"]) == 0
    assert digests(folder) == uninterrupted


@pytest.mark.slow
def test_a_full_disk_exits_1_saying_what_is_durable_and_the_same_command_finishes(
    config: Path,
    uninterrupted: dict[str, str],
    tmp_path: Path,
    monkeypatch: pytest.MonkeyPatch,
    capsys: pytest.CaptureFixture[str],
) -> None:
    real = pq.write_table
    calls: list[Any] = []

    def full(table: Any, where: Any, **kw: Any) -> None:
        calls.append(where)
        if len(calls) == 4:
            raise OSError(errno.ENOSPC, "No space left on device")
        real(table, where, **kw)

    monkeypatch.setattr(pq, "write_table", full)
    folder = tmp_path / "d"
    argv = ["sweep", str(config), "--dataset", str(folder), "--no-progress"]
    assert main(argv) == 1
    err = one_error_line(capsys.readouterr().err)
    assert "No space left on device" in err
    assert f"the {3 * 512} of 12288 samples of its 3 finished chunks are durable" in err
    assert len(digests(folder)) == 3
    monkeypatch.setattr(pq, "write_table", real)
    assert main(argv) == 0
    assert digests(folder) == uninterrupted


def test_another_seed_is_refused_in_one_line_naming_the_difference(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    cfg = tmp_path / "a.toml"
    cfg.write_text(DIGITAL_CONFIG)
    folder = tmp_path / "d"
    assert main(["sweep", str(cfg), "--dataset", str(folder), "--no-progress"]) == 0
    out = capsys.readouterr().out
    assert "dataset written to" in out and "(5 chunk files" in out
    before = (folder / cds.MANIFEST).read_bytes()
    other = tmp_path / "b.toml"
    other.write_text(DIGITAL_CONFIG.replace("seed = 7", "seed = 8"))
    assert main(["sweep", str(other), "--dataset", str(folder), "--no-progress"]) == 1
    err = one_error_line(capsys.readouterr().err)
    assert "seed 7 there, 8 in this sweep" in err
    assert (folder / cds.MANIFEST).read_bytes() == before
    # The digital dataset holds the rows of the outcome file, in the same dtypes.
    assert main(["sweep", str(cfg), "--out", str(tmp_path / "o.parquet"), "--no-progress"]) == 0
    want = read_outcomes(tmp_path / "o.parquet", "digital")
    got = cds.read_dataset(folder).to_pandas().to_pandas().drop(columns="status_label")
    assert got.drop(columns="sample_index").equals(want)


def test_dataset_and_out_together_is_a_usage_error(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    cfg = tmp_path / "a.toml"
    cfg.write_text(DIGITAL_CONFIG)
    argv = ["sweep", str(cfg), "--dataset", str(tmp_path / "d"), "--out", str(tmp_path / "o.csv")]
    assert main(argv) == 2
    assert "--dataset DIR replaces --out FILE" in one_error_line(capsys.readouterr().err)
    argv = ["sweep", str(cfg), "--dataset", str(tmp_path / "d"), "--resume", str(tmp_path / "e")]
    assert main(argv) == 2
    assert "a dataset continues from its own folder" in one_error_line(capsys.readouterr().err)
    assert not (tmp_path / "d").exists()


def test_a_dataset_url_and_its_storage_options_on_the_command_line(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    cfg = tmp_path / "a.toml"
    cfg.write_text(DIGITAL_CONFIG)
    url = f"memory://cruise-smc-cli-tests/{uuid.uuid4().hex}"  # a Path would fold its "//"
    assert main(["sweep", str(cfg), "--dataset", url, "--no-progress"]) == 0
    assert f"dataset written to {url} (5 chunk files" in capsys.readouterr().out
    assert len(cds.read_dataset(url).files) == 5
    for argv, code, words in [
        (["--dataset", "nosuch://b/d"], 1, "dataset: 'nosuch://b/d': fsspec knows no protocol"),
        (["--dataset", url, "--storage-options", "[1]"], 2, "must be a JSON object"),
        (["--dataset", url, "--storage-options", "{"], 2, "--storage-options: not JSON"),
        (["--dataset", str(tmp_path / "d"), "--storage-options", "{}"], 2, "a --dataset URL"),
        (["--stats-only", "--storage-options", "{}"], 2, "a --dataset URL"),
    ]:
        assert main(["sweep", str(cfg), "--no-progress", *argv]) == code, argv
        assert words in one_error_line(capsys.readouterr().err), argv
    assert not (tmp_path / "d").exists()


def test_the_continue_command_keeps_the_url_and_its_storage_options() -> None:
    from cruise_smc.cli import build_parser
    from cruise_smc.cli.sweep import continue_command, dataset_folder

    options = '{"client_kwargs": {"endpoint_url": "http://127.0.0.1:9000"}}'
    argv = ["sweep", "c.toml", "--dataset", "s3://b/d/", "--storage-options", options]
    ns = build_parser().parse_args(argv)
    folder = dataset_folder(ns)
    assert folder == "s3://b/d/"
    assert shlex.split(continue_command(ns, folder, 10))[1:] == argv
    ns = build_parser().parse_args(["sweep", "c.toml", "--resume", "s3://b/d"])
    assert dataset_folder(ns) == "s3://b/d"


def test_a_file_url_names_its_local_folder(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    cfg = tmp_path / "a.toml"
    cfg.write_text(DIGITAL_CONFIG)
    monkeypatch.chdir(tmp_path)
    folder = tmp_path / "by url"
    url = folder.as_uri()  # file:///.../by%20url
    assert main(["sweep", str(cfg), "--dataset", url, "--no-progress"]) == 0
    assert len(digests(folder)) == 5 and not (tmp_path / "file:").exists()
    capsys.readouterr()
    # --resume with the same URL continues the same folder (nothing left to run).
    assert main(["sweep", str(cfg), "--resume", url, "--no-progress"]) == 0
    assert len(digests(folder)) == 5 and not (tmp_path / "file:").exists()
    bad = ["sweep", str(cfg), "--dataset", "file://elsewhere/d", "--no-progress"]
    assert main(bad) == 1
    assert "a file:// URL names a local folder" in one_error_line(capsys.readouterr().err)


def test_the_continue_command_leaves_secret_storage_options_out() -> None:
    from cruise_smc.cli import build_parser
    from cruise_smc.cli.sweep import continue_command

    options = '{"key": "AKIA1", "secret": "s3cr3t", "client_kwargs": {"endpoint_url": "http://h"}}'
    argv = ["sweep", "c.toml", "--dataset", "s3://b/d", "--storage-options", options]
    shown = continue_command(build_parser().parse_args(argv), "s3://b/d", 10)
    assert "AKIA1" not in shown and "s3cr3t" not in shown and "http://h" in shown
    assert shown.count("<secret>") == 2

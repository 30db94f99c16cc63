"""Sweeps streamed to a dataset at an fsspec URL: ``memory://`` (fast, in this process) and
``s3://`` on an S3-compatible server in this process (moto's ``ThreadedMotoServer``, reached
with ``s3fs``). The dataset at a URL must hold the bytes of the local one, chunk for chunk;
its result must answer as the local one does; a chunk record is the commit point (a file
without one is rewritten, a record whose file is missing or changed is refused); Dask workers
write their own files there; a SIGKILLed sweep continued by the same command ends with the
bytes of an uninterrupted run; pyarrow, polars and dask read the dataset from the URL; bad
URLs are refused in one line naming ``dataset`` before any work."""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import time
import uuid
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest

pa = pytest.importorskip("pyarrow")
fsspec = pytest.importorskip("fsspec")

import cruise_smc.dataset as cds  # noqa: E402
from cruise_smc.cli import main  # noqa: E402
from cruise_smc.errors import InvalidInputError, InvalidParameterError  # noqa: E402
from cruise_smc.montecarlo import Uniform, monte_carlo, relative  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from errtools import raises_named  # noqa: E402

SPEC = {"x1": Uniform(-3, 3), "x2": Uniform(-1, 1), "b": relative(2.4, 0.5), "alpha": 4.8}
SPEC["beta"] = 1.0
KW: dict[str, Any] = {"seed": 4, "t_end": 10.0, "settle_tol": 0.01, "progress": False}
N, CHUNK = 5000, 1000
BUCKET = "sweeps"


def files_of(sweep: Any) -> dict[str, str]:
    return {e["file"]: e["sha256"] for e in sweep.manifest["chunks"].values()}


def records(url: str) -> list[str]:
    """The record objects under ``_manifest/`` of the dataset at the memory URL ``url``."""
    try:
        return sorted(fsspec.filesystem("memory").ls(f"{url}/{cds.RECORDS}", detail=False))
    except FileNotFoundError:
        return []


def memory_url() -> str:
    return f"memory://cruise-smc-tests/{uuid.uuid4().hex}"


@pytest.fixture(scope="module")
def local(tmp_path_factory: pytest.TempPathFactory) -> cds.DatasetSweep:
    return monte_carlo(SPEC, N, chunk_size=CHUNK, dataset=tmp_path_factory.mktemp("l"), **KW)


@pytest.fixture(scope="module")
def s3() -> Iterator[dict[str, Any]]:
    """The storage options of an S3 server of this process (a free port), with the bucket
    ``sweeps``."""
    pytest.importorskip("s3fs")
    server_mod = pytest.importorskip("moto.server")
    server = server_mod.ThreadedMotoServer(ip_address="127.0.0.1", port=0, verbose=False)
    server.start()
    host, port = server.get_host_and_port()
    options = {
        "key": "testing",
        "secret": "testing",
        "client_kwargs": {"endpoint_url": f"http://{host}:{port}"},
    }
    fsspec.filesystem("s3", **options).mkdir(BUCKET)
    yield options
    server.stop()


def s3_url() -> str:
    return f"s3://{BUCKET}/{uuid.uuid4().hex}"


# -- memory:// ------------------------------------------------------------------------------


def test_a_memory_dataset_holds_the_local_bytes_and_answers_the_same(
    local: cds.DatasetSweep,
) -> None:
    url = memory_url()
    ds = monte_carlo(SPEC, N, chunk_size=CHUNK, dataset=url, **KW)
    assert isinstance(ds, cds.DatasetSweep) and not ds.interrupted
    assert ds.root == url and files_of(ds) == files_of(local)
    assert ds.files == [f"{url}/{cds.chunk_file(s)}" for s in range(0, N, CHUNK)]
    back = cds.read_dataset(url)
    assert files_of(back) == files_of(local)
    assert back.basin_fractions() == local.basin_fractions()
    assert back.fraction("settle", 3.0) == local.fraction("settle", 3.0)
    assert back.quantiles("settle") == local.quantiles("settle")
    assert back.times("arrive").equals(local.times("arrive"))
    assert back.to_pandas().equals(local.to_pandas())
    got, want = back.robustness_map("x1", "b", bins=4), local.robustness_map("x1", "b", bins=4)
    assert np.array_equal(got.n, want.n) and np.array_equal(got.k, want.k)
    assert back.invalid_reasons() == local.invalid_reasons()
    assert records(url) == []  # folded into the manifest at the end


def test_a_memory_dataset_keeps_one_record_object_per_chunk_until_folded(
    monkeypatch: pytest.MonkeyPatch, local: cds.DatasetSweep
) -> None:
    url = memory_url()
    real = cds.ChunkFiles.write
    seen: list[list[str]] = []

    def fold(self: cds.ChunkFiles) -> None:  # the records there when the manifest is written
        seen.append(records(url))
        real(self)

    monkeypatch.setattr(cds.ChunkFiles, "write", fold)
    monte_carlo(SPEC, N, chunk_size=CHUNK, dataset=url, **KW)
    # Created (no record), then at the end every chunk's record, folded in and removed.
    assert seen[0] == [] and len(seen[-1]) == N // CHUNK
    assert seen[-1][0].endswith(f"/{cds.RECORDS}/000000000000.json")
    assert records(url) == []
    assert files_of(cds.read_dataset(url)) == files_of(local)


def test_the_record_is_the_commit_point(
    monkeypatch: pytest.MonkeyPatch, local: cds.DatasetSweep
) -> None:
    url = memory_url()
    fs = fsspec.filesystem("memory")
    real = cds.ChunkFiles.put

    def stop_after_two(self: cds.ChunkFiles, start: int, stop: int, part: dict[str, Any]) -> bool:
        if start >= 2 * CHUNK:  # this chunk's file is written, its record never is
            raise KeyboardInterrupt
        return real(self, start, stop, part)

    def create_only(self: cds.ChunkFiles) -> None:  # never folded: the records stay
        if not self.manifest["chunks"]:
            fold(self)

    fold = cds.ChunkFiles.write
    monkeypatch.setattr(cds.ChunkFiles, "put", stop_after_two)
    monkeypatch.setattr(cds.ChunkFiles, "write", create_only)
    cut = monte_carlo(SPEC, N, chunk_size=CHUNK, dataset=url, **KW)
    monkeypatch.undo()
    assert cut.interrupted and cut.n_completed == 2 * CHUNK
    assert sorted(cds.read_manifest(url)["chunks"]) == ["0", "1000"]  # from the record objects
    unrecorded = f"{url}/{cds.chunk_file(2 * CHUNK)}"
    assert fs.exists(unrecorded)
    fs.pipe_file(unrecorded, b"torn")  # a file without a record: ignored, then rewritten
    assert cds.durable_rows(url) == 2 * CHUNK
    ds = monte_carlo(SPEC, N, chunk_size=CHUNK, dataset=url, **KW)
    assert files_of(ds) == files_of(local)
    # A record whose file is changed or missing is refused, before any work.
    first = f"{url}/{cds.chunk_file(0)}"
    data = fs.cat_file(first)
    fs.pipe_file(first, data[:-1] + bytes([data[-1] ^ 1]))
    with raises_named(InvalidInputError, "dataset", "SHA-256 digest"):
        monte_carlo(SPEC, N, chunk_size=CHUNK, dataset=url, **KW)
    fs.rm_file(first)
    with raises_named(InvalidInputError, "dataset", "is missing"):
        cds.read_dataset(url)


def test_a_store_lost_mid_sweep_says_what_is_durable_and_the_same_call_finishes(
    monkeypatch: pytest.MonkeyPatch, local: cds.DatasetSweep
) -> None:
    url = memory_url()
    fs = type(fsspec.filesystem("memory"))
    real = fs.pipe_file
    parts: list[str] = []

    class LostError(Exception):  # a backend's own error, not an OSError
        pass

    def lost(self: Any, path: str, value: bytes, *args: Any, **kw: Any) -> None:
        if path.endswith(".parquet"):
            parts.append(path)
            if len(parts) == 3:
                raise LostError("the endpoint went away")
        real(self, path, value, *args, **kw)

    monkeypatch.setattr(fs, "pipe_file", lost)
    with pytest.raises(OSError, match=f"the {2 * CHUNK} of {N} samples of its 2 finished") as e:
        monte_carlo(SPEC, N, chunk_size=CHUNK, dataset=url, **{**KW, "threads": 1})
    assert "LostError: the endpoint went away" in str(e.value)
    assert "in flight were lost" in str(e.value)
    monkeypatch.undo()
    assert cds.durable_rows(url) == 2 * CHUNK
    assert files_of(monte_carlo(SPEC, N, chunk_size=CHUNK, dataset=url, **KW)) == files_of(local)


def test_precision_targets_stop_a_memory_dataset_as_a_local_one(tmp_path: Path) -> None:
    args: dict[str, Any] = {**KW, "chunk_size": 500, "until": {"GAMMA_R": 0.02}}
    here = monte_carlo(SPEC, 40_000, dataset=tmp_path / "d", **args)
    url = memory_url()
    there = monte_carlo(SPEC, 40_000, dataset=url, **args)
    assert here.stopped_by == there.stopped_by == "until"
    assert there.n_completed == here.n_completed < 40_000
    assert there.half_widths == here.half_widths
    assert [f.rsplit("/", 1)[1] for f in there.files] == [f.name for f in here.files]
    assert cds.read_dataset(url).basin_fractions() == here.basin_fractions()


def test_bad_urls_and_options_are_refused_in_one_line_before_any_work(tmp_path: Path) -> None:
    fsspec.register_implementation(
        "cruisesmcmissing",
        "cruise_smc_no_such_package.FS",
        errtxt="install the package",
        clobber=True,
    )
    for url, words in [
        ("nosuch://bucket/sweep", ("fsspec knows no protocol 'nosuch'",)),
        ("cruisesmcmissing://bucket/sweep", ("needs a package", "install the package")),
    ]:
        with raises_named(InvalidInputError, "dataset", *words) as info:
            monte_carlo(SPEC, N, dataset=url, **KW)
        assert "\n" not in str(info.value)
        with raises_named(InvalidInputError, "dataset", *words):
            cds.read_dataset(url)
    with raises_named(InvalidParameterError, "storage_options", "local folder"):
        monte_carlo(SPEC, N, dataset=tmp_path / "d", storage_options={"key": "k"}, **KW)
    with raises_named(InvalidParameterError, "storage_options", "give dataset="):
        monte_carlo(SPEC, N, storage_options={"key": "k"}, **KW)
    with raises_named(InvalidParameterError, "storage_options", "mapping"):
        monte_carlo(SPEC, N, dataset=memory_url(), storage_options=["key"], **KW)
    assert not (tmp_path / "d").exists()


# -- s3:// on an S3 server of this process ---------------------------------------------------


def test_an_s3_dataset_holds_the_local_bytes_and_reads_as_one_table(
    s3: dict[str, Any], local: cds.DatasetSweep
) -> None:
    url = s3_url()
    ds = monte_carlo(SPEC, N, chunk_size=CHUNK, dataset=url, storage_options=s3, **KW)
    assert files_of(ds) == files_of(local)
    back = cds.read_dataset(url, storage_options=s3)
    assert back.quantiles("settle") == local.quantiles("settle")
    assert back.basin_fractions() == local.basin_fractions()
    want = local.to_pandas()
    assert back.to_pandas().equals(want)
    # Other readers: the folder as one table (the manifest and its records are not data).
    import pyarrow.dataset as pads

    fs = fsspec.filesystem("s3", **s3)
    table = pads.dataset(url.removeprefix("s3://"), filesystem=fs, format="parquet").to_table()
    assert table.equals(want)
    dd = pytest.importorskip("dask.dataframe")
    got = dd.read_parquet(url, storage_options=s3).compute().reset_index(drop=True)
    assert got.equals(want.to_pandas())
    pl = pytest.importorskip("polars")
    endpoint = s3["client_kwargs"]["endpoint_url"]
    polars_options = {
        "aws_access_key_id": s3["key"],
        "aws_secret_access_key": s3["secret"],
        "aws_endpoint_url": endpoint,
        "aws_region": "us-east-1",
        "aws_allow_http": "true",
    }
    got = pl.scan_parquet(f"{url}/*.parquet", storage_options=polars_options).collect()
    expected = pl.from_arrow(want)
    assert isinstance(expected, pl.DataFrame) and got.columns == expected.columns
    # Categorical labels compare as their strings; every other column value for value.
    cast = {c: pl.String for c, t in expected.schema.items() if t == pl.Categorical}
    assert got.cast(cast).equals(expected.cast(cast))


def test_an_unreachable_endpoint_is_refused_in_one_line_naming_dataset() -> None:
    pytest.importorskip("s3fs")
    import socket

    with socket.socket() as sock:  # a port nothing listens on
        sock.bind(("127.0.0.1", 0))
        port = sock.getsockname()[1]
    options = {
        "key": "k",
        "secret": "s",
        "client_kwargs": {"endpoint_url": f"http://127.0.0.1:{port}"},
        "config_kwargs": {"connect_timeout": 2, "retries": {"max_attempts": 1}},
    }
    started = time.monotonic()
    with raises_named(InvalidInputError, "dataset", "cannot be written", "127.0.0.1") as info:
        monte_carlo(SPEC, N, dataset=s3_url(), storage_options=options, **KW)
    assert "\n" not in str(info.value) and time.monotonic() - started < 30


@pytest.mark.slow
def test_dask_workers_write_their_own_files_to_s3(
    s3: dict[str, Any], local: cds.DatasetSweep, monkeypatch: pytest.MonkeyPatch
) -> None:
    distributed = pytest.importorskip("distributed")
    pq = pytest.importorskip("pyarrow.parquet")
    with (
        distributed.LocalCluster(
            n_workers=2, threads_per_worker=1, processes=True, dashboard_address=":0"
        ) as cluster,
        distributed.Client(cluster) as client,
    ):
        client.wait_for_workers(2, timeout=60)

        def not_here(*args: Any, **kwargs: Any) -> None:
            raise AssertionError("the driver process wrote a chunk file")

        monkeypatch.setattr(pq, "write_table", not_here)  # this process only, not the workers
        url = s3_url()
        remote = monte_carlo(
            SPEC, N, chunk_size=CHUNK, dataset=url, storage_options=s3, client=client, **KW
        )
        monkeypatch.undo()
    assert isinstance(remote, cds.DatasetSweep) and not remote.interrupted
    assert files_of(remote) == files_of(local)
    assert files_of(cds.read_dataset(url, storage_options=s3)) == files_of(local)


# Every run goes to max_events: ~0.2-0.3 s per chunk of 512 samples on one thread, 16 chunks.
SLOW_CONFIG = """
n = 8192
seed = 2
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


@pytest.mark.slow
@pytest.mark.timeout(600)
def test_a_sigkilled_sweep_to_s3_continued_by_the_same_command_is_bit_identical(
    s3: dict[str, Any], tmp_path: Path
) -> None:
    config = tmp_path / "sweep.toml"
    config.write_text(SLOW_CONFIG)
    whole = s3_url()
    argv = ["sweep", str(config), "--dataset", whole, "--no-progress"]
    # The endpoint from the config's [storage_options], the credentials from the option.
    endpoint = s3["client_kwargs"]["endpoint_url"]
    table = f'[storage_options]\nclient_kwargs = {{endpoint_url = "{endpoint}"}}\n'
    config.write_text(SLOW_CONFIG + table)
    secret = json.dumps({"key": s3["key"], "secret": s3["secret"]})
    assert main([*argv, "--storage-options", secret]) == 0
    want = files_of(cds.read_dataset(whole, storage_options=s3))
    assert len(want) == 16
    url = s3_url()
    argv = ["sweep", str(config), "--dataset", url, "--no-progress", "--storage-options", secret]
    code = f"from cruise_smc.cli import main\nprint('started', flush=True)\nmain({argv!r})\n"
    with subprocess.Popen(
        [sys.executable, "-c", code], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
    ) as proc:
        assert proc.stdout is not None and proc.stdout.readline().strip() == "started"
        deadline = time.monotonic() + 120
        durable = 0
        while durable < 4 * 512 and proc.poll() is None:
            assert time.monotonic() < deadline, "the sweep recorded no chunks"
            durable = cds.durable_rows(url, s3) or 0
            time.sleep(0.05)
        proc.send_signal(signal.SIGKILL)
        proc.communicate(timeout=60)
        assert proc.returncode == -signal.SIGKILL
    kept = files_of(cds.read_dataset(url, storage_options=s3))
    assert 4 <= len(kept) < 16 and all(want[name] == d for name, d in kept.items())
    assert main(argv) == 0
    assert files_of(cds.read_dataset(url, storage_options=s3)) == want

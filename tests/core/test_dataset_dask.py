"""Sweeps streamed to a dataset on a Dask cluster: each worker process writes its own chunk
files to the shared folder and sends back only their records; the dataset is the local
run's, file for file, also when a worker is SIGKILLed mid-sweep (its chunk is rerun)."""

from __future__ import annotations

import os
import signal
import threading
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

distributed = pytest.importorskip("distributed")
pq = pytest.importorskip("pyarrow.parquet")

import cruise_smc.dataset as cds  # noqa: E402
import cruise_smc.digital as dg  # noqa: E402
from cruise_smc.montecarlo import Uniform, monte_carlo, relative  # noqa: E402

SPEC = {"x1": Uniform(-2, 2), "x2": Uniform(-2, 2), "b": 2.427, "alpha": relative(4.854, 0.2)}
KW: dict[str, Any] = {"seed": 5, "t_end": 5.0, "settle_tol": 1e-2, "progress": False}
TIMEOUT = 60.0
# Slow chunks for the worker-loss test: every run goes to max_events, ~0.2-0.3 s per chunk of
# 512 samples on one thread.
SLOW = {"t_end": 200.0, "settle_tol": None, "max_events": 2000, "threads": 1, "chunk_size": 512}


@pytest.fixture(scope="module")
def client() -> Iterator[Any]:
    """Two single-threaded worker processes; the scheduler's HTTP server on a free port (another
    cluster on this machine may hold the default one)."""
    with (
        distributed.LocalCluster(
            n_workers=2, threads_per_worker=1, processes=True, dashboard_address=":0"
        ) as cluster,
        distributed.Client(cluster) as cl,
    ):
        cl.wait_for_workers(2, timeout=TIMEOUT)
        yield cl


def files_of(sweep: Any) -> dict[str, str]:
    return {e["file"]: e["sha256"] for e in sweep.manifest["chunks"].values()}


@pytest.mark.slow
def test_workers_write_their_own_chunk_files_equal_to_the_local_run(
    client: Any, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    spec = {**SPEC, "beta": 1.0}
    local = monte_carlo(spec, 6000, chunk_size=1000, dataset=tmp_path / "local", **KW)

    def not_here(*args: Any, **kwargs: Any) -> None:
        raise AssertionError("the driver process wrote a chunk file")

    # Only this (the driver's) process is patched: the workers write with the real writer.
    monkeypatch.setattr(pq, "write_table", not_here)
    remote = monte_carlo(
        spec, 6000, chunk_size=1000, dataset=tmp_path / "remote", client=client, **KW
    )
    assert isinstance(remote, cds.DatasetSweep) and not remote.interrupted
    assert files_of(remote) == files_of(local)
    monkeypatch.undo()
    assert remote.basin_fractions() == local.basin_fractions()
    assert remote.quantiles("settle") == local.quantiles("settle")


@pytest.mark.slow
def test_a_digital_dataset_on_dask_is_the_local_one(client: Any, tmp_path: Path) -> None:
    spec = {**SPEC, "beta": 1.0, "period": Uniform(1e-3, 8e-3), "coulomb": Uniform(0.0, 0.3)}
    args: dict[str, Any] = {"seed": 9, "t_end": 2.0, "chunk_size": 16}
    local = dg.monte_carlo(spec, 48, dataset=tmp_path / "local", **args)
    remote = dg.monte_carlo(spec, 48, dataset=tmp_path / "remote", client=client, **args)
    assert files_of(remote) == files_of(local) and len(files_of(local)) == 3


@pytest.mark.slow
def test_a_worker_killed_mid_sweep_leaves_the_dataset_of_the_local_run(
    client: Any, tmp_path: Path
) -> None:
    spec = {**SPEC, "beta": 1.0}
    n = 24 * SLOW["chunk_size"]
    local = monte_carlo(spec, n, seed=11, progress=False, dataset=tmp_path / "local", **SLOW)
    client.wait_for_workers(2, timeout=TIMEOUT)
    pids: dict[str, int] = client.run(os.getpid)
    out: dict[str, Any] = {}

    def sweep() -> None:
        try:
            out["result"] = monte_carlo(
                spec, n, seed=11, progress=False, client=client, dataset=tmp_path / "d", **SLOW
            )
        except BaseException as exc:  # reported in the main thread
            out["error"] = exc

    thread = threading.Thread(target=sweep, name="sweep", daemon=True)
    thread.start()
    try:
        deadline = time.monotonic() + TIMEOUT
        victim = None
        while victim is None:  # a worker running a chunk
            assert time.monotonic() < deadline, "no chunk ever started on the cluster"
            assert thread.is_alive(), out
            busy = client.run(lambda dask_worker: len(dask_worker.state.executing))
            victim = next((a for a, k in busy.items() if k and a in pids), None)
            time.sleep(0.01)
        manifest = tmp_path / "d" / cds.MANIFEST
        recorded = len(cds.read_manifest(tmp_path / "d")["chunks"]) if manifest.exists() else 0
        os.kill(pids[victim], signal.SIGKILL)
        assert recorded < 24  # the kill really happened mid-sweep
    finally:
        thread.join(TIMEOUT)
    assert not thread.is_alive() and "error" not in out, out
    result = out["result"]
    assert not result.interrupted
    assert files_of(result) == files_of(local)  # the lost chunk rerun, to the same bytes
    client.wait_for_workers(2, timeout=TIMEOUT)

"""Sweeps streamed to a dataset on a Dask cluster: each worker process writes its own chunk
files to the shared folder and sends back only their records; the dataset is the local
run's, file for file."""

from __future__ import annotations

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


@pytest.fixture(scope="module")
def client() -> Iterator[Any]:
    """Two single-threaded worker processes, no dashboard."""
    with (
        distributed.LocalCluster(
            n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None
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

"""Monte Carlo sweeps on a Dask cluster (``cruise_smc.distributed``).

A sweep on a two-process local cluster must be bit-identical to the local run, whether it is
given the ``Client`` or the scheduler's address, and even when a worker process is killed
hard in the middle of the sweep (the nanny restarts it, the scheduler reruns the lost chunks,
and results are placed by chunk index, so nothing is lost or counted twice).
"""

from __future__ import annotations

import os
import re
import signal
import subprocess
import threading
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest

distributed = pytest.importorskip("distributed")

import cruise_smc.digital as dg  # noqa: E402
import cruise_smc.distributed as csd  # noqa: E402
from cruise_smc.batch import RunStatus  # noqa: E402
from cruise_smc.driver import plan  # noqa: E402
from cruise_smc.montecarlo import (  # noqa: E402
    METHODS,
    SweepResult,
    Uniform,
    monte_carlo,
    relative,
)

SPEC = {
    "x1": Uniform(-2, 2),
    "x2": Uniform(-2, 2),
    "b": 2.427,
    "alpha": relative(4.854, 0.2),
    "beta": 1.0,
}
FAST = {"t_end": 5.0, "settle_tol": 1e-2}
DIGITAL_SPEC = {"x1": Uniform(-1, 1), "x2": 0.0, "b": 2.427, "alpha": 4.854, "beta": 1.0}
# Slow chunks for the worker-loss test: every run goes to max_events, ~0.2-0.3 s per chunk of
# 512 samples on one thread (measured: ~0.2 us per event).
SLOW = {"t_end": 200.0, "settle_tol": None, "max_events": 2000, "threads": 1, "chunk_size": 512}
TIMEOUT = 60.0


@pytest.fixture(scope="module")
def client() -> Iterator[Any]:
    """Two single-threaded worker processes (each under a nanny), no dashboard."""
    with (
        distributed.LocalCluster(
            n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None
        ) as cluster,
        distributed.Client(cluster) as cl,
    ):
        cl.wait_for_workers(2, timeout=TIMEOUT)
        yield cl


def assert_identical(got: SweepResult, want: SweepResult, n: int) -> None:
    """Every input and outcome array equal bit for bit (NaN where NaN), every sample done."""
    assert got.completed.shape == (n,) and got.completed.all()
    assert got.n_completed == n and not got.outcomes.interrupted
    assert sorted(got.inputs) == sorted(want.inputs) == sorted(want.sampler.uncertain)
    for name, a in want.inputs.items():
        b = got.inputs[name]
        assert a.shape == b.shape == (n,) and a.dtype == b.dtype, name
        assert np.array_equal(a, b, equal_nan=True), name
    want_out = dict(want.outcomes.arrays())
    got_out = dict(got.outcomes.arrays())
    assert sorted(got_out) == sorted(want_out)
    for name, a in want_out.items():
        b = got_out[name]
        assert a.shape == b.shape == (n,) and a.dtype == b.dtype, name
        assert np.array_equal(a, b, equal_nan=True), name
    assert not np.any(got.outcomes.status == RunStatus.NOT_RUN)
    assert got.basin_fractions() == want.basin_fractions()


@pytest.mark.slow
@pytest.mark.parametrize("method", METHODS)
def test_cluster_sweep_is_bit_identical_to_local(client: Any, method: str) -> None:
    n = 50_000  # 13 chunks, the last one partial
    kw: dict[str, Any] = {"seed": 7, "method": method, "chunk_size": 4096, "progress": False}
    local = monte_carlo(SPEC, n, client=None, **kw, **FAST)
    remote = monte_carlo(SPEC, n, client=client, **kw, **FAST)
    assert_identical(remote, local, n)
    # Not a degenerate sweep: several basins are reached and the inputs really vary.
    assert sum(p.k > 0 for p in local.basin_fractions().values()) >= 2
    assert np.unique(local.inputs["alpha"]).size == n


def test_scheduler_address_works_like_the_client(
    client: Any, monkeypatch: pytest.MonkeyPatch
) -> None:
    # map_chunks makes its own Client from an address: it must not become the default client
    # and must be closed when the sweep ends.
    made: list[Any] = []
    real_connect = csd.connect

    def capture(c: Any) -> tuple[Any, bool]:
        cl, owned = real_connect(c)
        made.append((cl, owned))
        return cl, owned

    monkeypatch.setattr(csd, "connect", capture)
    address = client.scheduler.address
    assert isinstance(address, str)
    n = 20_000
    kw: dict[str, Any] = {"seed": 3, "chunk_size": 4096, "progress": False}
    local = monte_carlo(SPEC, n, **kw, **FAST)
    remote = monte_carlo(SPEC, n, client=address, **kw, **FAST)
    assert_identical(remote, local, n)
    assert len(made) == 1
    own, owned = made[0]
    assert owned
    assert isinstance(own, distributed.Client)
    assert own is not client
    assert own.status == "closed"
    assert distributed.default_client() is client


def test_invalid_client_type_raises() -> None:
    for bad in (42, object(), [b"tcp://127.0.0.1:8786"]):
        with pytest.raises(TypeError, match=r"^client must be a dask\.distributed\.Client"):
            monte_carlo(SPEC, 10, seed=0, progress=False, client=bad, **FAST)


@pytest.mark.parametrize(
    ("address", "rule"),
    [
        ("garbage", "missing port number in address 'garbage'"),
        ("tcp://127.0.0.1", "missing port number"),
        ("tcp://127.0.0.1:x", "invalid literal for int()"),
        ("tcp://127.0.0.1:99999", "port 99999 outside 1..65535"),
        ("foo://127.0.0.1:8786", "unknown scheme 'foo'"),
    ],
)
def test_a_malformed_address_fails_before_a_client_exists(
    address: str, rule: str, monkeypatch: pytest.MonkeyPatch
) -> None:
    """No Client is made for a malformed address (a Client that fails to start blocks for
    a minute in its __del__ and then prints a traceback)."""

    def no_client(*args: Any, **kwargs: Any) -> Any:
        raise AssertionError("a Client was made")

    monkeypatch.setattr(distributed, "Client", no_client)
    msg = f"{address!r} is not a Dask scheduler address ({rule}"
    with pytest.raises(ValueError, match=re.escape(msg)):
        monte_carlo(SPEC, 10, seed=0, progress=False, client=address, **FAST)
    with pytest.raises(ValueError, match=re.escape(msg)):
        dg.monte_carlo(DIGITAL_SPEC, 4, seed=0, t_end=0.5, client=address)
    csd.check_address("tcp://127.0.0.1:8786")  # well formed: no error, no connection
    csd.check_address("127.0.0.1:8786")


def test_no_scheduler_at_the_address_is_an_error_within_the_timeout(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    monkeypatch.setattr(csd, "CONNECT_TIMEOUT", 0.5)
    with pytest.raises(
        OSError, match=r"no Dask scheduler at tcp://127\.0\.0\.1:1 answered within 0\.5 s"
    ):
        monte_carlo(SPEC, 10, seed=0, progress=False, client="tcp://127.0.0.1:1", **FAST)


@pytest.mark.slow
@pytest.mark.parametrize(
    ("address", "needle"),
    [
        ("garbage", "'garbage' is not a Dask scheduler address (missing port number"),
        ("tcp://127.0.0.1:1", "no Dask scheduler at tcp://127.0.0.1:1 answered within 5 s"),
    ],
)
def test_cli_bad_dask_address_is_one_line(
    tmp_path: Path,
    address: str,
    needle: str,
    run_cli: Callable[..., subprocess.CompletedProcess[str]],
) -> None:
    """A bad address is one line, no traceback from Client.__del__ (the subprocess timeout
    only guards against a hang)."""
    cfg = tmp_path / "s.toml"
    cfg.write_text(
        "n = 10\n[inputs]\nx1 = {uniform = [-1, 1]}\nx2 = 0.0\nb = 1.0\nalpha = 5.0\n"
        "beta = 1.0\n[run]\nt_end = 1.0\n"
    )
    proc = run_cli(
        "sweep",
        str(cfg),
        "--out",
        str(tmp_path / "o.csv"),
        "--no-progress",
        "--dask",
        address,
        timeout=60,
    )
    assert proc.returncode == 1
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"cruise-smc: error: {needle}"), proc.stderr
    assert "Traceback" not in proc.stderr and not (tmp_path / "o.csv").exists()


def _pids(client: Any) -> dict[str, int]:
    pids: dict[str, int] = client.run(os.getpid)
    return pids


@pytest.mark.slow
def test_worker_killed_mid_sweep_loses_and_double_counts_nothing(
    client: Any, monkeypatch: pytest.MonkeyPatch
) -> None:
    n = 24 * SLOW["chunk_size"]
    n_chunks = len(plan(n, SLOW["chunk_size"]))
    local = monte_carlo(SPEC, n, seed=11, progress=False, **SLOW)

    # Record every chunk the sweep receives, to check each one is stored exactly once.
    yielded: list[int] = []
    real_map = csd.map_chunks

    def counting(*args: Any, **kwargs: Any) -> Iterator[tuple[int, dict[str, Any]]]:
        for i, part in real_map(*args, **kwargs):
            yielded.append(i)
            yield i, part

    monkeypatch.setattr(csd, "map_chunks", counting)

    client.wait_for_workers(2, timeout=TIMEOUT)
    before = _pids(client)
    assert len(before) == 2
    out: dict[str, Any] = {}

    def sweep() -> None:
        try:
            out["result"] = monte_carlo(SPEC, n, seed=11, progress=False, client=client, **SLOW)
        except BaseException as exc:  # reported in the main thread
            out["error"] = exc

    thread = threading.Thread(target=sweep, name="sweep", daemon=True)
    thread.start()
    try:
        # Wait until a worker is running a chunk (scheduler side, then worker side).
        deadline = time.monotonic() + TIMEOUT
        victim, lost = None, []
        while victim is None:
            assert time.monotonic() < deadline, "no chunk ever started on the cluster"
            assert thread.is_alive(), out
            for addr, keys in client.processing().items():
                if keys and addr in before:
                    executing = client.run(
                        lambda dask_worker: len(dask_worker.state.executing), workers=[addr]
                    )
                    if executing.get(addr):
                        victim, lost = addr, list(keys)
                        break
            else:
                time.sleep(0.01)
        done_at_kill = len(yielded)
        os.kill(before[victim], signal.SIGKILL)
        assert done_at_kill < n_chunks  # the kill really happened mid-sweep
    finally:
        thread.join(TIMEOUT)
    assert not thread.is_alive(), "the sweep did not finish after the worker was killed"
    assert "error" not in out, out.get("error")

    result: SweepResult = out["result"]
    assert_identical(result, local, n)
    # Each chunk stored exactly once, and the chunks add up to exactly n samples.
    assert sorted(yielded) == list(range(n_chunks))
    assert sum(e - s for s, e in plan(n, SLOW["chunk_size"])) == n

    # The killed worker was really replaced: the nanny restarted its process.
    client.wait_for_workers(2, timeout=TIMEOUT)
    deadline = time.monotonic() + TIMEOUT
    while len(after := _pids(client)) != 2:
        assert time.monotonic() < deadline, after
        time.sleep(0.1)
    assert before[victim] not in after.values()
    survivor = next(a for a in before if a != victim)
    assert after.get(survivor) == before[survivor]
    assert victim not in after

    # And the scheduler really lost and reran a chunk that was on the killed worker: one of
    # its keys left "processing" other than to "memory", then later finished in "memory".
    story = client.run_on_scheduler(
        lambda dask_scheduler, keys: [tuple(t[:3]) for t in dask_scheduler.story(*keys)],
        keys=lost,
    )

    def rerun(key: Any) -> bool:
        steps = [(s, f) for k, s, f in story if k == key]
        lost_at = [i for i, (s, f) in enumerate(steps) if s == "processing" and f != "memory"]
        return bool(lost_at) and ("processing", "memory") in steps[lost_at[0] + 1 :]

    assert any(rerun(k) for k in lost), story


def test_digital_sweep_on_dask_is_identical_to_the_local_run(client: Any) -> None:
    spec = {
        "x1": 0.5,
        "x2": 1.5,
        "b": 2.427,
        "alpha": 4.854,
        "beta": 1.0,
        "period": Uniform(1e-3, 8e-3),
        "coulomb": Uniform(0.0, 0.5),
        "noise_std": 1e-4,
    }
    local = dg.monte_carlo(spec, 48, seed=9, t_end=2.0, chunk_size=48)
    remote = dg.monte_carlo(spec, 48, seed=9, t_end=2.0, chunk_size=16, client=client)
    for name in dg.METRIC_NAMES:
        assert np.array_equal(local.metrics[name], remote.metrics[name], equal_nan=True), name
    np.testing.assert_array_equal(local.status, remote.status)
    np.testing.assert_array_equal(local.inputs["period"], remote.inputs["period"])


@pytest.mark.slow
def test_a_precision_target_stops_a_cluster_sweep_where_it_stops_the_local_one(
    client: Any, tmp_path: Path
) -> None:
    """With ``until``, the cluster's chunks finish in any order and some beyond the stopping
    look: the result holds exactly the chunks before it, as the local run's."""
    kw: dict[str, Any] = {"seed": 3, "chunk_size": 1024, "progress": False}
    until = {"GAMMA_R": 2e-2}
    local = monte_carlo(SPEC, 2**18, until=until, **kw, **FAST)
    remote = monte_carlo(SPEC, 2**18, until=until, client=client, **kw, **FAST)
    assert local.stopped_by == remote.stopped_by == "until"
    assert remote.n_completed == local.n_completed < 2**18
    assert remote.half_widths == local.half_widths
    np.testing.assert_array_equal(remote.completed, local.completed)
    for name, a in local.outcomes.arrays():
        assert np.array_equal(a, getattr(remote.outcomes, name), equal_nan=True), name
    # Statistics only, and to a dataset: the same stop, the same statistics and rows.
    st = monte_carlo(SPEC, 2**18, until=until, rows=False, client=client, **kw, **FAST)
    assert st.stopped_by == "until" and st.n_completed == local.n_completed
    assert st.half_widths == local.half_widths
    assert st.stats == monte_carlo(SPEC, 2**18, until=until, rows=False, **kw, **FAST).stats
    ds = monte_carlo(SPEC, 2**18, until=until, dataset=tmp_path / "d", client=client, **kw, **FAST)
    assert ds.stopped_by == "until" and ds.n_completed == local.n_completed
    assert len(list((tmp_path / "d").glob("part-*.parquet"))) == len(ds.files)
    table = ds.to_pandas()
    np.testing.assert_array_equal(table["basin"].to_numpy(), local.outcomes.basin[: ds.n_completed])

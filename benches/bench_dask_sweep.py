"""A sweep on a Dask ``LocalCluster`` of 2 worker processes, one worker SIGKILLed mid-run: the
statistics-only sweep and the dataset equal the local run's (the statistics bit for bit, the
dataset file for file by SHA-256), and the driver's memory stays flat (it never holds rows).

    python benches/bench_dask_sweep.py [N] [--chunk C] [--kill-after SECONDS]

prints one JSON line per mode (``stats``, ``dataset``): n, seconds on the cluster, whether a
worker was killed and after how many chunks, the driver's RSS (MB; sampled every 0.1 s
while the sweep runs: first sample, peak, and the peak minus the first), and whether the
result equals the local run's. The spec is the example notebook's
(``examples/robustness_sweep.ipynb``).
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import signal
import tempfile
import threading
import time
from pathlib import Path
from typing import Any

from notebook_sweep import notebook_spec

from cruise_smc.montecarlo import monte_carlo


def rss_mb() -> float:
    """This process's resident set size now, MB (``VmRSS`` of ``/proc/self/status``)."""
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) / 1024
    return float("nan")


class Sampler(threading.Thread):
    """Samples this process's RSS every 0.1 s until stopped."""

    def __init__(self) -> None:
        super().__init__(daemon=True)
        self.samples: list[float] = []
        self.halt = threading.Event()

    def run(self) -> None:
        while not self.halt.is_set():
            self.samples.append(rss_mb())
            self.halt.wait(0.1)


def killer(
    client: Any, after: float, done: threading.Event, seen: dict[str, Any]
) -> threading.Thread:
    """A thread that SIGKILLs one worker process ``after`` seconds, if the sweep is not
    ``done`` by then (the nanny restarts it; its chunks are rerun)."""

    def kill() -> None:
        if done.wait(after):
            return
        pids = client.run(os.getpid)
        victim = sorted(pids)[0]
        os.kill(pids[victim], signal.SIGKILL)
        seen["killed_after_s"] = after

    t = threading.Thread(target=kill, daemon=True)
    t.start()
    return t


def digests(folder: Path) -> dict[str, str]:
    return {
        p.name: hashlib.sha256(p.read_bytes()).hexdigest()
        for p in sorted(folder.glob("part-*.parquet"))
    }


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("n", type=float, nargs="?", default=2e7)
    p.add_argument("--chunk", type=int, default=1 << 16)
    p.add_argument("--kill-after", type=float, default=4.0)
    a = p.parse_args()
    from distributed import Client, LocalCluster

    spec = notebook_spec()
    n = int(a.n)
    kw: dict[str, Any] = {
        "seed": 7,
        "settle_tol": 1e-2,
        "t_end": 10.0,
        "progress": False,
        "chunk_size": a.chunk,
    }
    stats_kw: dict[str, Any] = {
        "rows": False,
        "within": {"settle": [5.0]},
        "maps": [("b", "alpha", "settle", 5.0, 12)],
    }
    tmp = Path(tempfile.mkdtemp(prefix="bench_dask_"))
    local_stats = monte_carlo(spec, n, **kw, **stats_kw).stats
    monte_carlo(spec, n, dataset=tmp / "local", **kw)
    with (
        LocalCluster(
            n_workers=2, threads_per_worker=1, processes=True, dashboard_address=":0"
        ) as cluster,
        Client(cluster) as client,
    ):
        for mode in ("stats", "dataset"):
            seen: dict[str, Any] = {}
            watch = Sampler()
            watch.start()
            done = threading.Event()
            kill = killer(client, a.kill_after, done, seen)
            t0 = time.perf_counter()
            if mode == "stats":
                st = monte_carlo(spec, n, client=client, **kw, **stats_kw)
                same = st.stats == local_stats and st.stopped_by == "n"
            else:
                ds = monte_carlo(spec, n, client=client, dataset=tmp / "remote", **kw)
                same = ds.stopped_by == "n" and digests(tmp / "remote") == digests(tmp / "local")
            seconds = time.perf_counter() - t0
            done.set()
            watch.halt.set()
            watch.join()
            kill.join()
            first, peak = watch.samples[0], max(watch.samples)
            print(
                json.dumps(
                    {
                        "mode": mode,
                        "n": n,
                        "chunk": a.chunk,
                        "seconds": round(seconds, 2),
                        "worker_killed_after_s": seen.get("killed_after_s"),
                        "driver_rss_first_mb": round(first, 1),
                        "driver_rss_peak_mb": round(peak, 1),
                        "driver_rss_growth_mb": round(peak - first, 1),
                        "equal_to_local": same,
                    }
                ),
                flush=True,
            )


if __name__ == "__main__":
    main()

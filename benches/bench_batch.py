"""Python batch path vs the Rust batch path on the same 1e6 classifications (SPEC §8).

Run from the repository root after ``pip install .``:

    python benches/bench_batch.py [--no-record]

It builds and runs ``cargo run --release -p smc_benches --bin batch_throughput`` for the Rust
timing, times ``cruise_smc.classify`` on the same 1e6 starts (the 1000 x 1000 grid as flat
per-sample arrays, as the Rust side gets them) in this process, checks that both give the same
basin counts, and prints the ratio (target: Python within 10%); the timings go to section
``batch`` of ``benches/results.json`` (see ``benches/results.py``). Broadcasting a grid from
``(1, n)`` and ``(n, 1)`` arrays adds the cost of materialising the per-sample inputs.
"""

from __future__ import annotations

import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

import cruise_smc as cs

sys.path.insert(0, str(Path(__file__).resolve().parent))
import results


def rust(threads: int) -> tuple[float, list[int]]:
    """Best-of-5 seconds and basin counts of the Rust batch path."""
    out = subprocess.run(
        [
            "cargo",
            "run",
            "--quiet",
            "--release",
            "-p",
            "smc_benches",
            "--bin",
            "batch_throughput",
            str(threads),
        ],
        check=True,
        capture_output=True,
        text=True,
    ).stdout.split("\n")
    fields = dict(line.split(" ", 1) for line in out if line)
    return float(fields["rust_batch_seconds"]), [int(v) for v in fields["basin_counts"].split()]


def python(threads: int) -> tuple[float, list[int]]:
    """Best-of-5 seconds and basin counts of ``cs.classify`` on the same grid."""
    axis = cs.Axis.from_physical(0.0206, 0.05, 0.1, 1.0)
    g = (np.arange(1000) + 0.5) / 1000 * 6.0 - 3.0
    # The same flat per-sample arrays as the Rust side (x1 fastest), built outside the timing.
    x1 = np.ascontiguousarray(np.broadcast_to(g[None, :], (1000, 1000))).ravel()
    x2 = np.repeat(g, 1000)
    best = np.inf
    labels = np.empty(0, dtype=np.uint8)
    for _ in range(5):
        t0 = time.perf_counter()
        labels = cs.classify(axis, x1, x2, threads=threads)
        best = min(best, time.perf_counter() - t0)
    return best, np.bincount(labels.ravel(), minlength=3).tolist()


def main() -> int:
    cores = os.cpu_count() or 1
    print(
        f"machine: {os.cpu_count()} logical cores, {sys.platform}, Python {sys.version.split()[0]}"
    )
    print(f"{'threads':>8} {'rust [s]':>10} {'python [s]':>11} {'ratio':>7} {'Mclass/s (py)':>14}")
    worst = 0.0
    rows = []
    for threads in sorted({1, cores}):
        tr, cr = rust(threads)
        tp, cp = python(threads)
        if cr != cp:
            print(f"basin counts differ: rust {cr} vs python {cp}")
            return 1
        ratio = tp / tr
        worst = max(worst, ratio)
        rows.append({"threads": threads, "rust_s": tr, "python_s": tp, "basin_counts": cp})
        print(f"{threads:>8} {tr:>10.4f} {tp:>11.4f} {ratio:>7.3f} {1e6 / tp / 1e6:>14.2f}")
    print(f"python/rust worst ratio {worst:.3f} (target <= 1.10)")
    if "--no-record" not in sys.argv[1:]:
        results.record("batch", "python benches/bench_batch.py", {"rows": rows})
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

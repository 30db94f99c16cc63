"""A sweep of the exact engine streamed to a dataset: wall time, bytes per row on disk, and
(run under ``/usr/bin/time -v``) the peak RSS of the whole process; then the time of opening
the dataset (every file's digest checked) and of two scans, ``basin_fractions()`` and the exact
``quantiles("settle")``.

Run: ``/usr/bin/time -v python benches/bench_dataset.py --n 100000000 --dataset /tmp/ds
--no-scan``, then ``/usr/bin/time -v python benches/bench_dataset.py --dataset /tmp/ds
--scan-only`` (the folder must not hold another sweep; about 116 bytes per sample on
disk). The spec is the example notebook's. Prints its numbers; nothing is recorded
(``docs/performance.md`` copies them by hand).
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from notebook_sweep import notebook_spec

from cruise_smc.dataset import read_dataset
from cruise_smc.montecarlo import monte_carlo


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--n", type=int, default=10_000_000, help="samples")
    parser.add_argument("--dataset", type=Path, required=True, help="the dataset folder")
    parser.add_argument("--no-scan", action="store_true", help="skip the scans")
    parser.add_argument(
        "--scan-only", action="store_true", help="only the scans, of an existing dataset"
    )
    args = parser.parse_args()
    spec = notebook_spec()
    if not args.scan_only:
        t = time.perf_counter()
        sweep = monte_carlo(
            spec, args.n, seed=7, settle_tol=1e-2, t_end=10.0, progress=False, dataset=args.dataset
        )
        seconds = time.perf_counter() - t
        size = sum(p.stat().st_size for p in args.dataset.iterdir())
        print(f"{sweep}: {seconds:.1f} s, {size / args.n:.1f} bytes per row ({size} bytes)")
    if args.no_scan:
        return
    t = time.perf_counter()
    opened = read_dataset(args.dataset)
    print(f"read_dataset (digests checked): {time.perf_counter() - t:.1f} s")
    t = time.perf_counter()
    fractions = opened.basin_fractions()
    print(f"basin_fractions: {time.perf_counter() - t:.1f} s, {fractions}")
    t = time.perf_counter()
    q = opened.quantiles("settle")
    print(f"quantiles('settle'): {time.perf_counter() - t:.1f} s, {q}")


if __name__ == "__main__":
    main()

"""The per-row cost of ``cs.basin_probabilities`` (``f(theta)``), by start law.

    python benches/bench_basin_probability.py [--markdown] [--rows N] [--threads T]

Rows are the example notebook's sweep: the torsional axis of Example 9 with ``b`` and
``alpha`` uniform within +-30%, ``beta = 1``, ``d = 0``. The starts are uniform in
``[-3, 3] x [-2, 2]`` (closed forms; ``N`` rows, default 1,000,000) or normal with the same
means and a quarter of the widths as standard deviations, in either coordinate or both
(Gauss-Legendre with its error bound; ``N/50`` rows). One process, one thread by default, best
of 3 calls; the time includes the Python wrapper and the memory check (one call per law).
"""

from __future__ import annotations

import argparse
import time

import numpy as np

import cruise_smc as cs
from cruise_smc.montecarlo import Normal, Uniform


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--markdown", action="store_true", help="print a Markdown table")
    ap.add_argument("--rows", type=int, default=1_000_000, help="rows for the uniform box")
    ap.add_argument("--threads", type=int, default=1, help="threads of the core (default 1)")
    args = ap.parse_args()
    axis = cs.Axis.from_physical(0.0206, 0.05, 0.1, 1.0)
    rng = np.random.default_rng(0)
    n = args.rows
    rows = np.column_stack(
        [
            axis.b * rng.uniform(0.7, 1.3, n),
            axis.alpha * rng.uniform(0.7, 1.3, n),
            np.ones(n),
            np.zeros(n),
        ]
    )
    u1, u2 = Uniform(-3.0, 3.0), Uniform(-2.0, 2.0)
    n1, n2 = Normal(0.0, 1.5), Normal(0.0, 1.0)
    cases = [
        ("uniform x uniform (closed form)", u1, u2, n),
        ("normal x uniform", n1, u2, max(1, n // 50)),
        ("uniform x normal", u1, n2, max(1, n // 50)),
        ("normal x normal", n1, n2, max(1, n // 50)),
    ]
    table = []
    for label, x1, x2, m in cases:
        best = float("inf")
        for _ in range(3):
            t0 = time.perf_counter()
            cs.basin_probabilities(rows[:m], x1, x2, threads=args.threads)
            best = min(best, time.perf_counter() - t0)
        table.append((label, m, best / m * 1e6))
    if args.markdown:
        print(f"| start law | rows | us per row ({args.threads} thread(s)) |")
        print("| --- | --- | --- |")
        for label, m, us in table:
            print(f"| {label} | {m:,} | {us:.2f} |")
    else:
        for label, m, us in table:
            print(f"{label:34s} {m:>10,} rows  {us:8.2f} us/row")


if __name__ == "__main__":
    main()

"""Coverage of the precision targets (``monte_carlo(..., until=...)``): 200 seeded sweeps stop
at a half-width target of 1e-2 on the Gamma_r fraction; how often does the interval they
report hold the exact fraction?

The starts are uniform in a box and the parameters fixed, so the exact fraction is the area of
Gamma_r in the box (``cs.area_fractions``, closed form and quadrature). Each sweep stops at the
first scheduled look (:mod:`cruise_smc.precision`) whose interval, at the look level that keeps
95% across the looks, has a half-width <= 1e-2; its reported interval is
``basin_fractions(confidence=until_confidence)``. Prints the coverage with its own 95%
interval, the sample sizes at the stop, and the same for plain 95% intervals computed at the
stop (what a naive rule would report). Usage: ``python benches/bench_precision.py [--repeats
200] [--json FILE]``.
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

import cruise_smc as cs
from cruise_smc.montecarlo import Uniform, monte_carlo, wilson_interval

AXIS = cs.Axis(2.427, 4.854, 1.0)
BOX = ((-3.0, 3.0), (-2.0, 2.0))
SPEC = {
    "x1": Uniform(*BOX[0]),
    "x2": Uniform(*BOX[1]),
    "b": AXIS.b,
    "alpha": AXIS.alpha,
    "beta": AXIS.beta,
}
TARGET = 1e-2
CHUNK = 1024


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=200)
    ap.add_argument("--json", help="write the results to this file")
    args = ap.parse_args()
    exact = cs.area_fractions(AXIS, *BOX)[cs.Basin.GAMMA_R]
    covered = naive = 0
    sizes = []
    t0 = time.perf_counter()
    for seed in range(args.repeats):
        r = monte_carlo(
            SPEC,
            2**22,
            seed=seed,
            stop_at_arrival=True,
            chunk_size=CHUNK,
            until={"GAMMA_R": TARGET},
            progress=False,
        )
        assert r.stopped_by == "until" and r.half_widths["GAMMA_R"] <= TARGET
        p = r.basin_fractions(confidence=r.until_confidence)[cs.Basin.GAMMA_R]
        q = r.basin_fractions()[cs.Basin.GAMMA_R]
        covered += p.low <= exact <= p.high
        naive += q.low <= exact <= q.high
        sizes.append(r.n_completed)
    seconds = time.perf_counter() - t0
    lo, hi = wilson_interval(covered, args.repeats, 0.95)
    out = {
        "repeats": args.repeats,
        "target": TARGET,
        "exact_fraction": exact,
        "coverage": covered / args.repeats,
        "coverage_interval": [float(lo), float(hi)],
        "plain_95_at_the_stop_coverage": naive / args.repeats,
        "samples_at_stop": sorted(set(sizes)),
        "median_samples": float(np.median(sizes)),
        "seconds": seconds,
    }
    print(json.dumps(out, indent=2))
    if args.json:
        with open(args.json, "w", encoding="utf-8") as fh:
            json.dump(out, fh, indent=2)


if __name__ == "__main__":
    main()

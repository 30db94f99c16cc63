"""Peak memory and throughput of a statistics-only exact sweep (``rows=False``) on the example
notebook's spec (``examples/robustness_sweep.ipynb``).

    python benches/bench_sweepstats.py N [--method random|sobol] [--journal DIR] [--serial]
    python benches/bench_sweepstats.py N --rows

prints one JSON line: n, method, seconds, samples per second, peak RSS (MB, ``ru_maxrss`` of
this process), and the GAMMA_R fraction. ``--serial`` runs each chunk's engine and reduction
one after the other (no pipeline: the reduction of a chunk no longer overlaps the next chunk's
engine), for a side-by-side of the two. ``--rows`` runs the same sweep keeping its rows in
memory (``rows=True``, the sweep a statistics-only one replaces), for the ratio of the two in
one sitting (the machine's speed drifts between sittings). Run each size in its own process
(peak RSS is per process).
"""

from __future__ import annotations

import argparse
import functools
import json
import resource
import time

from notebook_sweep import notebook_spec

import cruise_smc as cs
from cruise_smc import sweepstats
from cruise_smc.montecarlo import monte_carlo


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("n", type=float)
    p.add_argument("--method", default="random", choices=("random", "sobol"))
    p.add_argument("--journal", default=None)
    p.add_argument("--threads", type=int, default=None)
    p.add_argument("--serial", action="store_true")
    p.add_argument("--rows", action="store_true")
    a = p.parse_args()
    if a.serial:  # a plain chunk function: the driver runs its two stages one after the other
        sweepstats.stats_chunks = lambda task, draw, spec: functools.partial(  # type: ignore[assignment]
            sweepstats.stats_task, task, spec
        )
    spec = notebook_spec()
    n = int(a.n)
    t0 = time.perf_counter()
    st = monte_carlo(
        spec,
        n,
        seed=7,
        method=a.method,
        settle_tol=1e-2,
        t_end=10.0,
        progress=False,
        threads=a.threads,
        **(
            {}
            if a.rows
            else {
                "rows": False,
                "within": {"settle": [5.0]},
                "maps": [("b", "alpha", "settle", 5.0, 12)],
                "journal": a.journal,
            }
        ),
    )
    dt = time.perf_counter() - t0
    rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    print(
        json.dumps(
            {
                "n": n,
                "method": a.method,
                "seconds": round(dt, 2),
                "samples_per_s": round(n / dt),
                "peak_rss_mb": round(rss, 1),
                "gamma_r": st.basin_fractions()[cs.Basin.GAMMA_R].estimate,
                "stopped_by": st.stopped_by,
                "pipeline": not a.serial and not a.rows,
                "rows": a.rows,
            }
        )
    )


if __name__ == "__main__":
    main()

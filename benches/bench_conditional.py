"""The conditional Monte Carlo estimator (``monte_carlo(..., estimator="conditional")``) on the
example notebook's sweep (starts uniform in [-3, 3] x [-2, 2], b and alpha +-30% around the
notebook's axis, as ``benches/bench_sweepstats.py``).

    python benches/bench_conditional.py [--repeats 200] [--draws 16384] [--seconds 10]

prints one JSON object:

- ``coverage``: over ``--repeats`` seeded repeats of ``--draws`` parameter draws each, for
  random and for Sobol (16 scrambled replicates) draws, the fraction of the 95% intervals of
  GAMMA_R and T that contain a reference value (Sobol, 2**22 draws, another seed, its own
  half-width given);
- ``budget``: with ``until=`` targets (GAMMA_R half-width 1e-6 for Sobol, 1e-5 for random,
  at most 2**23 draws, ``rows=False``), the half-width reached, the draws and the seconds,
  next to plain Monte Carlo of the exact engine's labels (``stop_at_arrival=True``: every
  label decided) run for the same time, and its half-width;
- ``variance_reduction``: per sample (plain ``p(1-p)`` over the conditional per-draw
  variance of ``f``) and per second (times the ratio of the costs per sample), for GAMMA_R
  and T;
- ``loadavg``: the 1, 5 and 15 minute load averages before and after (the machine is shared).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import time
from typing import Any

from notebook_sweep import notebook_spec

from cruise_smc.basin import Basin
from cruise_smc.montecarlo import monte_carlo

COND: dict[str, Any] = {"estimator": "conditional", "progress": False}


def coverage(spec: dict[str, Any], ref: dict[Basin, float], repeats: int, draws: int) -> Any:
    out = {}
    for method in ("random", "sobol"):
        hits = {b.name: 0 for b in (Basin.GAMMA_R, Basin.T)}
        widths = {b.name: 0.0 for b in (Basin.GAMMA_R, Basin.T)}
        for seed in range(repeats):
            r = monte_carlo(spec, draws, seed=1000 + seed, method=method, **COND)
            est = r.basin_fractions()
            for b in (Basin.GAMMA_R, Basin.T):
                e = est[b]
                hits[b.name] += int(e.value - e.half_width <= ref[b] <= e.value + e.half_width)
                widths[b.name] += e.half_width / repeats
        out[method] = {
            "coverage": {k: v / repeats for k, v in hits.items()},
            "mean_half_width": widths,
        }
    return out


def budget(spec: dict[str, Any], seconds: float) -> Any:
    out: dict[str, Any] = {}
    for method, target in (("sobol", 1e-6), ("random", 1e-5)):
        t0 = time.perf_counter()
        r = monte_carlo(
            spec, 2**23, seed=3, method=method, rows=False, until={"GAMMA_R": target}, **COND
        )
        dt = time.perf_counter() - t0
        plain95 = r.basin_fractions()[Basin.GAMMA_R].half_width
        out[method] = {
            "target": target,
            "stopped_by": r.stopped_by,
            "half_width_at_look_level": r.half_widths["GAMMA_R"],
            "look_level": r.until_confidence,
            "half_width_95": plain95,
            "draws": r.n_completed,
            "seconds": round(dt, 3),
            "estimate": r.basin_fractions()[Basin.GAMMA_R].value,
        }
    # Plain Monte Carlo for the same time (calibrated on a short run).
    t0 = time.perf_counter()
    monte_carlo(spec, 200_000, seed=4, stop_at_arrival=True, progress=False, rows=False)
    rate = 200_000 / (time.perf_counter() - t0)
    n = int(rate * seconds)
    t0 = time.perf_counter()
    p = monte_carlo(spec, n, seed=5, stop_at_arrival=True, progress=False, rows=False)
    dt = time.perf_counter() - t0
    fr = p.basin_fractions()
    plain = {b.name: fr[b] for b in (Basin.GAMMA_R, Basin.T)}
    out["plain"] = {
        "samples": n,
        "seconds": round(dt, 3),
        "half_width_95": {k: (v.high - v.low) / 2 for k, v in plain.items()},
        "estimate": {k: v.estimate for k, v in plain.items()},
        "seconds_per_sample": dt / n,
    }
    return out


def variance_reduction(spec: dict[str, Any], plain: Any) -> Any:
    n = 2**20
    t0 = time.perf_counter()
    r = monte_carlo(spec, n, seed=6, method="random", rows=False, **COND)
    cost = (time.perf_counter() - t0) / n
    out = {"conditional_seconds_per_draw": cost}
    for b in (Basin.GAMMA_R, Basin.T):
        e = r.basin_fractions()[b]
        var_cond = (e.half_width / 1.959963984540054) ** 2 * e.draws
        p = plain["estimate"][b.name]
        var_plain = p * (1 - p)
        per_sample = var_plain / var_cond
        out[b.name] = {
            "plain_variance_per_sample": var_plain,
            "conditional_variance_per_draw": var_cond,
            "per_sample": per_sample,
            "per_second": per_sample * plain["seconds_per_sample"] / cost,
        }
    return out


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--repeats", type=int, default=200)
    p.add_argument("--draws", type=int, default=16384)
    p.add_argument("--seconds", type=float, default=10.0)
    a = p.parse_args()
    load0 = os.getloadavg()
    spec = notebook_spec()
    t0 = time.perf_counter()
    ref_run = monte_carlo(spec, 2**22, seed=999_999, method="sobol", **COND, rows=False)
    ref = {b: e.value for b, e in ref_run.basin_fractions().items()}
    ref_info = {
        "draws": 2**22,
        "seconds": round(time.perf_counter() - t0, 3),
        "values": {b.name: v for b, v in ref.items()},
        "half_width_95": {b.name: e.half_width for b, e in ref_run.basin_fractions().items()},
    }
    result: dict[str, Any] = {"reference": ref_info}
    result["coverage"] = coverage(spec, ref, a.repeats, a.draws)
    result["budget"] = budget(spec, a.seconds)
    result["variance_reduction"] = variance_reduction(spec, result["budget"]["plain"])
    result["loadavg"] = {"before": load0, "after": os.getloadavg()}
    result["cpus"] = os.cpu_count()
    print(json.dumps(result, indent=1, default=lambda x: None if math.isnan(x) else x))


if __name__ == "__main__":
    main()

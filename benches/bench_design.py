"""Time of ``cruise_smc.design.identify`` and ``tune`` on the tutorial problems.

    python benches/bench_design.py [--repeat R]

Rows: the input-logged fit of Example 10's log (4.42 ms, 16000 counts, one count of noise,
1132 samples, start fitted); the positions-only closed-loop fit (999 samples of the exact
run, noise 1e-4 rad); ``tune`` for the worst settle time over the 27-scenario box of the
tutorial; ``tune`` for the 90% quantile over 100 draws. Best and median of ``R`` repeats
(default 5), each a whole call (the log is made once, outside the timing).
"""

from __future__ import annotations

import argparse
import math
import statistics
import time
from collections.abc import Callable

import numpy as np

import cruise_smc as cs
import cruise_smc.digital as dg
from cruise_smc.design import EncoderLog, Scenarios, identify, tune
from cruise_smc.montecarlo import Uniform


def timed(fn: Callable[[], object], repeat: int) -> tuple[float, float]:
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return min(times), statistics.median(times)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--repeat", type=int, default=5, help="repeats per row")
    args = ap.parse_args()
    truth = cs.Axis(2.427, 4.854, 1.0, 0.3)
    q = 2 * math.pi / dg.ECP_COUNTS
    bench = dg.simulate(truth, (0.5, 1.5), 5.0, counts_per_rev=dg.ECP_COUNTS, noise_std=q, seed=7)
    log = EncoderLog.from_digital(bench)
    run = cs.simulate(truth, (0.5, 1.5), 5.0)
    pos = EncoderLog.from_trajectory(run, np.arange(1, 1000) * 5e-3, noise_std=1e-4, seed=1)
    box = Scenarios.box(3, b=(2.0, 3.0), d=(-0.3, 0.3), x1=(0.3, 2.0), x2=0.0)
    draws = Scenarios.draw(
        {"b": Uniform(2.0, 3.0), "d": Uniform(-0.3, 0.3), "x1": Uniform(0.3, 2.0)}, 100, seed=1
    )
    rows = [
        (
            "identify, input logged (1132 samples)",
            lambda: identify(log, {"b": 2.0, "alpha": 4.0}, noise_std=q, counts_per_rev=16000),
        ),
        (
            "identify, positions only, closed loop (999 samples)",
            lambda: identify(pos, cs.Axis(2.3, 4.6, 1.0, 0.2)),
        ),
        (
            "tune, worst settle time, 27 scenarios",
            lambda: tune(box, 4.854, outcome="settle", settle_tol=1e-3, t_end=20.0),
        ),
        (
            "tune, 90% quantile of settle time, 100 draws",
            lambda: tune(draws, 4.854, outcome="settle", settle_tol=1e-3, quantile=0.9, t_end=20.0),
        ),
    ]
    print("| call | best (ms) | median (ms) |")
    print("|---|---:|---:|")
    for label, fn in rows:
        b, m = timed(fn, args.repeat)
        print(f"| {label} | {1e3 * b:.1f} | {1e3 * m:.1f} |")


if __name__ == "__main__":
    main()

"""Time of ``cruise_smc.design.identify`` and ``tune`` on the tutorial problems, and the
coverage of ``identify``'s intervals on seeded logs.

    python benches/bench_design.py [--repeat R] [--only identify|tune]
    python benches/bench_design.py --coverage N

Timing rows: the input-logged fit of Example 10's log (4.42 ms, 16000 counts, one count of
noise, 1132 samples, start fitted); the positions-only fit of the same log with the sampled
loop (model ``"digital"``); the positions-only closed-loop fit (999 samples of the exact run,
noise 1e-4 rad); ``tune`` for the worst settle time over the 27-scenario box of the tutorial;
``tune`` for the 90% quantile over 100 draws. Best and median of ``R`` repeats (default 5),
each a whole call (the log is made once, outside the timing). Recorded in
``benches/results.json``, section ``design``.

``--coverage N``: ``N`` seeded Example 10 logs (seeds 0 to N-1, one count of noise), each fitted
with the input logged and positions only (model ``"digital"``): how often the 95% intervals of
``b``, ``alpha``, ``d`` cover the truth, and the digital fit's largest relative errors. Recorded
in section ``design_coverage``.
"""

from __future__ import annotations

import argparse
import math
import statistics
import time
from collections.abc import Callable

import numpy as np
import results

import cruise_smc as cs
import cruise_smc.digital as dg
from cruise_smc.design import EncoderLog, Scenarios, identify, tune
from cruise_smc.montecarlo import Uniform

TRUTH = {"b": 2.427, "alpha": 4.854, "d": 0.3}
Q = 2 * math.pi / dg.ECP_COUNTS


def timed(fn: Callable[[], object], repeat: int) -> tuple[float, float]:
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return min(times), statistics.median(times)


def coverage(n: int) -> dict[str, object]:
    """Coverage of the input-logged and the digital fits over ``n`` seeded logs."""
    truth = cs.Axis(TRUTH["b"], TRUTH["alpha"], 1.0, TRUTH["d"])
    hits = {m: dict.fromkeys(TRUTH, 0) for m in ("input", "digital")}
    worst = dict.fromkeys(TRUTH, 0.0)
    seconds = 0.0
    for seed in range(n):
        tr = dg.simulate(
            truth, (0.5, 1.5), 5.0, counts_per_rev=dg.ECP_COUNTS, noise_std=Q, seed=seed
        )
        log = EncoderLog.from_digital(tr)
        opts = {"noise_std": Q, "counts_per_rev": dg.ECP_COUNTS}
        fits = {"input": identify(log, {"b": 2.0, "alpha": 4.0}, **opts)}
        t0 = time.perf_counter()
        fits["digital"] = identify(
            log.positions_only(), {"b": 2.0, "alpha": 4.0}, period=dg.ECP_PERIOD, beta=1.0, **opts
        )
        seconds += time.perf_counter() - t0
        for m, fit in fits.items():
            for k, ok in fit.covers(TRUTH).items():
                hits[m][k] += ok
        for k in TRUTH:
            worst[k] = max(worst[k], abs(fits["digital"][k] / TRUTH[k] - 1))
        print(f"seed {seed}: {hits}", flush=True)
    return {
        "logs": n,
        "noise_counts": 1.0,
        "level": 0.95,
        "hits": hits,
        "digital_max_rel_error": worst,
        "digital_mean_seconds": seconds / n,
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--repeat", type=int, default=5, help="repeats per row")
    ap.add_argument("--coverage", type=int, metavar="N", help="coverage over N seeded logs")
    ap.add_argument(
        "--only",
        choices=("identify", "tune"),
        help="time only the identify or the tune calls (the section records what ran)",
    )
    ap.add_argument("--no-record", action="store_true", help="do not write benches/results.json")
    args = ap.parse_args()
    if args.coverage is not None:
        if args.coverage < 1:
            ap.error(f"--coverage must be >= 1, got {args.coverage}")
        cov = coverage(args.coverage)
        print(cov)
        if not args.no_record:
            results.record(
                "design_coverage", f"python benches/bench_design.py --coverage {args.coverage}", cov
            )
        return
    if args.repeat < 1:
        ap.error(f"--repeat must be >= 1, got {args.repeat}")
    truth = cs.Axis(TRUTH["b"], TRUTH["alpha"], 1.0, TRUTH["d"])
    q = Q
    bench = dg.simulate(truth, (0.5, 1.5), 5.0, counts_per_rev=dg.ECP_COUNTS, noise_std=q, seed=7)
    log = EncoderLog.from_digital(bench)
    sampled = log.positions_only()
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
            "identify, positions only, sampled loop (1132 samples)",
            lambda: identify(
                sampled,
                {"b": 2.0, "alpha": 4.0},
                period=dg.ECP_PERIOD,
                beta=1.0,
                noise_std=q,
                counts_per_rev=16000,
            ),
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
    if args.only is not None:
        rows = [r for r in rows if r[0].startswith(args.only)]
    print("| call | best (ms) | median (ms) |")
    print("|---|---:|---:|")
    out = []
    for label, fn in rows:
        b, m = timed(fn, args.repeat)
        print(f"| {label} | {1e3 * b:.1f} | {1e3 * m:.1f} |", flush=True)
        out.append({"label": label, "best_s": b, "median_s": m, "repeats": args.repeat})
    if not args.no_record:
        results.record(
            "design",
            f"python benches/bench_design.py --repeat {args.repeat}"
            + ("" if args.only is None else f" --only {args.only}"),
            {"rows": out},
        )


if __name__ == "__main__":
    main()

"""How the cost scales: with the horizon, with the settling tolerance, and of batches.

    python benches/bench_scaling.py [--no-record]

Through the public Python API, in one process, on the torsional axis of Example 9:

- horizon: ``cs.simulate(axis, (0.5, 1.5), t_end)`` for ``t_end`` from 2 s to 18 s: events
  (which grow like ``exp(b t/3)`` in the oscillation, see the docs' theory pages) and time
  per call;
- settling tolerance: ``cs.simulate(axis, (0.5, 1.5), None, settle_tol=tol)`` for ``tol``
  from 1e-1 to 1e-12: events and time to the certified settling;
- batches: ``cs.classify`` on ``n`` starts (flat arrays, uniform in ``[-3, 3]^2``) and
  ``cs.run_batch`` to settling (tol 1e-2, or 10 s) with ``b`` and ``alpha`` uncertain by
  +-20 %, for ``n`` from 1e3 to 1e6, on 1 and 2 threads.

Each time is the best of several repeats. The numbers go to section ``scaling`` of
``benches/results.json``; ``benches/plots.py`` draws the docs' scaling figure from it.
"""

from __future__ import annotations

import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

import cruise_smc as cs

sys.path.insert(0, str(Path(__file__).resolve().parent))
import results

AXIS = cs.Axis(0.05 / 0.0206, 0.1 / 0.0206, 1.0, 0.0)
X0 = (0.5, 1.5)


def best(fn: Callable[[], Any], budget: float = 0.3, repeats: int = 5) -> tuple[float, Any]:
    """Best seconds per call over ``repeats`` loops of about ``budget`` s each."""
    t0 = time.perf_counter()
    out = fn()
    once = max(time.perf_counter() - t0, 1e-7)
    number = max(1, int(budget / once))
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        for _ in range(number):
            out = fn()
        times.append((time.perf_counter() - t0) / number)
    return min(times), out


def horizon() -> list[dict[str, float]]:
    rows = []
    for t_end in (2.0, 4.0, 6.0, 8.0, 10.0, 12.0, 14.0, 16.0, 18.0):
        secs, tr = best(lambda t=t_end: cs.simulate(AXIS, X0, t, max_events=10**8))
        rows.append({"t_end": t_end, "events": len(tr), "seconds": secs})
        print(f"t_end {t_end:5g} s: {len(tr):>10} events, {secs * 1e6:12.1f} us", flush=True)
    return rows


def tolerance() -> list[dict[str, float]]:
    rows = []
    for tol in (1e-1, 1e-2, 1e-3, 1e-4, 1e-6, 1e-8, 1e-10, 1e-12):
        secs, tr = best(lambda s=tol: cs.simulate(AXIS, X0, None, settle_tol=s))
        rows.append({"settle_tol": tol, "events": len(tr), "seconds": secs})
        print(f"settle_tol {tol:7.0e}: {len(tr):>8} events, {secs * 1e6:10.1f} us", flush=True)
    return rows


def batches() -> list[dict[str, Any]]:
    rng = np.random.default_rng(0)
    rows = []
    for n in (1_000, 10_000, 100_000, 1_000_000):
        x1 = rng.uniform(-3.0, 3.0, n)
        x2 = rng.uniform(-3.0, 3.0, n)
        b = AXIS.b * rng.uniform(0.8, 1.2, n)
        alpha = AXIS.alpha * rng.uniform(0.8, 1.2, n)
        for threads in (1, 2):
            c_s, _ = best(lambda t=threads, a=x1, c=x2: cs.classify(AXIS, a, c, threads=t), 0.5, 3)
            m_s, _ = best(
                lambda t=threads, a=x1, c=x2, bb=b, al=alpha: cs.run_batch(
                    a, c, b=bb, alpha=al, beta=AXIS.beta, t_end=10.0, settle_tol=1e-2, threads=t
                ),
                0.5,
                3,
            )
            rows.append({"n": n, "threads": threads, "classify_s": c_s, "monte_carlo_s": m_s})
            print(
                f"n {n:>8} threads {threads}: classify {n / c_s:10.3g}/s, "
                f"Monte Carlo to settling {n / m_s:10.3g}/s",
                flush=True,
            )
    return rows


def main() -> None:
    data = {"horizon": horizon(), "tolerance": tolerance(), "batches": batches()}
    if "--no-record" not in sys.argv[1:]:
        results.record("scaling", "python benches/bench_scaling.py", data)


if __name__ == "__main__":
    main()

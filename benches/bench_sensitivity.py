"""The cost of exact sensitivities relative to a plain run, single and batched.

    python benches/bench_sensitivity.py [--markdown] [--n N] [--threads T]

Prints, in one process: ``cs.simulate`` on the torsional Example 9 (76 events) with and
without ``sensitivity=True``, and on a long run (1e5 events); ``cs.run_batch`` of ``N``
random starts (default 200 000, torsional axis) with and without ``sensitivity=True``,
once with a horizon only (``t_end=5``: the gradients stop at the arrival) and once with a
settling tolerance (``settle_tol=1e-3``: the settle-time gradient follows the whole
oscillation, from the cached futures of the corners). Best of several repeats; the ratios
are what the "Sensitivities" section of ``docs/performance.md`` quotes.
"""

from __future__ import annotations

import argparse
import timeit

import numpy as np

import cruise_smc as cs


def best(fn: object, number: int, repeats: int = 5) -> float:
    """Best time per call over ``repeats`` runs of ``number`` calls, s."""
    return min(timeit.repeat(fn, number=number, repeat=repeats)) / number  # type: ignore[arg-type]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--markdown", action="store_true", help="print a Markdown table")
    ap.add_argument("--n", type=int, default=200_000, help="batch samples")
    ap.add_argument("--threads", type=int, default=None, help="batch threads (default all)")
    args = ap.parse_args()
    axis = cs.Axis.from_physical(0.0206, 0.05, 0.1, 1.0)
    rows: list[tuple[str, str, str, str]] = []

    def single(label: str, x0: tuple[float, float], t_end: float, number: int, **kw: int) -> None:
        plain = best(lambda: cs.simulate(axis, x0, t_end, **kw), number)
        sens = best(lambda: cs.simulate(axis, x0, t_end, sensitivity=True, **kw), number)
        rows.append(
            (label, f"{plain * 1e6:.1f} us", f"{sens * 1e6:.1f} us", f"{sens / plain:.2f}x")
        )

    single("simulate, Example 9 (76 events)", (0.5, 1.5), 5.0, 2000)
    single("simulate, 1e5 events", (0.5, 1.5), 1e9, 5, max_events=100_000)
    rng = np.random.default_rng(0)
    x1, x2 = rng.uniform(-2, 2, args.n), rng.uniform(-2, 2, args.n)
    for label, kw in (
        (f"run_batch, {args.n:,} samples, t_end=5", {"t_end": 5.0}),
        (f"run_batch, {args.n:,} samples, settle_tol=1e-3", {"settle_tol": 1e-3}),
    ):
        plain = best(lambda kw=kw: cs.run_batch(x1, x2, axis, threads=args.threads, **kw), 1, 3)
        sens = best(
            lambda kw=kw: cs.run_batch(x1, x2, axis, threads=args.threads, sensitivity=True, **kw),
            1,
            3,
        )
        rows.append(
            (label, f"{plain * 1e3:.1f} ms", f"{sens * 1e3:.1f} ms", f"{sens / plain:.2f}x")
        )
    header = ("case", "plain", "sensitivity=True", "ratio")
    if args.markdown:
        print("| " + " | ".join(header) + " |\n|---|---|---|---|")
        for r in rows:
            print("| " + " | ".join(r) + " |")
    else:
        width = max(len(r[0]) for r in rows)
        print(f"{header[0]:<{width}}  {header[1]:>10}  {header[2]:>16}  {header[3]:>6}")
        for r in rows:
            print(f"{r[0]:<{width}}  {r[1]:>10}  {r[2]:>16}  {r[3]:>6}")


if __name__ == "__main__":
    main()

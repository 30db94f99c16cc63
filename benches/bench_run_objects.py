"""Run objects across the boundary: the cost of a single exact run and of queries on it.

    python benches/bench_run_objects.py [--markdown] [--no-record]

Prints, in one process: ``cs.simulate`` per call on the torsional Example 9 (76 events)
against the private binding alone (``_core.ExactRun.simulate``: the engine plus argument
conversion); ``Trajectory.sample(0.5)`` on runs of 76 and of about 1e6 events (the run is
held by the core, so a query costs O(log n)); and the bytes a run holds per event. Compare
with ``cargo bench -p smc_benches --bench engine -- torsional_trajectory/76_events_collected``
(the Rust ``Trajectory::simulate``). The numbers go to section ``run_objects`` of
``benches/results.json`` (see ``benches/results.py``).
"""

from __future__ import annotations

import argparse
import sys
import timeit
from pathlib import Path

import cruise_smc as cs
from cruise_smc import _core

sys.path.insert(0, str(Path(__file__).resolve().parent))
import results


def best(fn: object, number: int, repeats: int = 7) -> float:
    """Best time per call over ``repeats`` runs of ``number`` calls, s."""
    return min(timeit.repeat(fn, number=number, repeat=repeats)) / number  # type: ignore[arg-type]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--markdown", action="store_true", help="print a Markdown table")
    ap.add_argument("--no-record", action="store_true", help="do not write benches/results.json")
    args = ap.parse_args()
    axis = cs.Axis.from_physical(0.0206, 0.05, 0.1, 1.0)
    params = axis.params
    rows: list[tuple[str, str]] = []
    t_py = best(lambda: cs.simulate(axis, (0.5, 1.5), 5.0), 2000)
    t_core = best(
        lambda: _core.ExactRun.simulate(*params, 0.5, 1.5, 0.0, 0.0, 5.0, None, 10**6), 2000
    )
    rows.append(("cs.simulate, Example 9 (76 events)", f"{t_py * 1e6:.2f} us"))
    rows.append(("_core.ExactRun.simulate (binding only)", f"{t_core * 1e6:.2f} us"))
    rows.append(("  Python wrapper share", f"{(t_py - t_core) * 1e6:.2f} us"))
    short = cs.simulate(axis, (0.5, 1.5), 5.0)
    # 1e6 events: deep in the oscillation (~exp(b t/3) switches), stopped by the guard.
    long = cs.simulate(axis, (0.5, 1.5), 1e9, max_events=10**6)
    s_short = best(lambda: short.sample(0.5), 20000)
    s_long = best(lambda: long.sample(0.5), 20000)
    rows.append((f"sample(0.5) on {len(short)} events", f"{s_short * 1e6:.2f} us"))
    rows.append((f"sample(0.5) on {len(long):,} events", f"{s_long * 1e6:.2f} us"))
    rows.append(("  ratio long / short", f"{s_long / s_short:.2f}x"))
    rows.append(("bytes held per exact event", f"{long.nbytes / len(long):.0f} B"))
    if not args.no_record:
        results.record(
            "run_objects",
            "python benches/bench_run_objects.py",
            {
                "simulate_s": t_py,
                "core_s": t_core,
                "n_short": len(short),
                "n_long": len(long),
                "sample_short_s": s_short,
                "sample_long_s": s_long,
                "bytes_per_event": long.nbytes / len(long),
            },
        )
    width = max(len(r[0]) for r in rows)
    if args.markdown:
        print("| quantity | value |\n|---|---|")
        for name, value in rows:
            print(f"| {name.strip()} | {value} |")
    else:
        for name, value in rows:
            print(f"{name:<{width}}  {value}")


if __name__ == "__main__":
    main()

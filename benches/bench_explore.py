"""The explorer's recompute on a parameter change: a 300x300 basin map and the selected run.

    python benches/bench_explore.py [--repeats N]

Prints, per stage, the median and the worst of ``N`` runs (ms) on the torsional plant of
Example 9 with a start of 30 events: the basin map by the gamma formulas (the explorer's
default) and by exact simulation, the boundary curves, the selected trajectory with its
curves sampled for drawing, the same with the digital run drawn over it, and the whole
server-side update of the Bokeh layout (:meth:`cruise_smc.explore.app.Explorer.update`: the
model plus filling the data sources, with one kept run) as the app does it on a slider move.
The browser's share (sending the 90 000 labels, drawing) is not in these numbers.
"""

from __future__ import annotations

import argparse
import statistics
import time
from collections.abc import Callable

from cruise_smc.explore import model
from cruise_smc.explore.model import Params


def times_ms(fn: Callable[[], object], repeats: int) -> list[float]:
    fn()  # warm up
    out = []
    for _ in range(repeats):
        start = time.perf_counter()
        fn()
        out.append((time.perf_counter() - start) * 1e3)
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--repeats", type=int, default=30, help="runs per stage (default 30)")
    args = ap.parse_args()
    p = Params()  # n = 300
    start = (-1.7, 1.25)
    stages: dict[str, Callable[[], object]] = {
        "basins 300x300 (gamma formulas) + curves": lambda: model.basins(p),
        "basins 300x300 (exact simulation) + curves": lambda: model.basins(
            p.with_(exact_basins=True)
        ),
        "selected run (exact, sampled)": lambda: model.run(p, start),
        "selected run + digital run": lambda: model.run(p.with_(digital=True), start),
        "recompute = basins (gamma) + run": lambda: (model.basins(p), model.run(p, start)),
    }
    try:
        from cruise_smc.explore.app import Explorer
    except ImportError:
        print("(bokeh not installed: the layout update is not measured)")
    else:
        e = Explorer()
        e.add_start(*start)
        stages["Explorer.update (model + data sources)"] = e.update
    print(f"{'stage':<46} {'median ms':>10} {'max ms':>8}")
    for name, fn in stages.items():
        t = times_ms(fn, args.repeats)
        print(f"{name:<46} {statistics.median(t):10.2f} {max(t):8.2f}")


if __name__ == "__main__":
    main()

"""Time from SIGINT (Ctrl-C) to return, per guarded entry point.

Each entry point runs in a child process on a job that takes many seconds to minutes
uninterrupted (the children of ``tests/sigint.py``, also used by ``tests/core/test_interrupt.py``);
the child is sent SIGINT ``--delay`` s after it starts the call, and the time until the call
returns (or raises) is read from the system's monotonic clock. Prints one table row per entry
point: median and maximum over ``--repeat`` runs.

Run: ``python benches/bench_interrupt.py [--repeat 5] [--delay 1.0] [--only NAME ...]``

A full run (no ``--only``) records its rows in ``benches/results.json`` (section ``interrupt``;
``--no-record`` to skip), from which ``benches/tables.py`` writes the table of
``docs/internals.md``.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "tests"))
sys.path.insert(0, str(Path(__file__).resolve().parent))
import results
from sigint import (
    CASES,
    DIGITAL_SWEEP_TOML,
    ROBOT_CASES,
    SWEEP_TOML,
    cli_case,
    interrupt,
    reproduce_case,
)

# What each case runs (the table of docs/internals.md shows these labels).
LABELS = {
    "cs.simulate": "`cs.simulate` (a run of 3 x 10^7 events)",
    "cs.run_batch": "`cs.run_batch` (runs of 10^6 events each)",
    "cs.run_batch (inside a sample)": (
        "`cs.run_batch`, two samples of 3 x 10^7 events (stopped inside a sample)"
    ),
    "cs.classify": "`cs.classify` (5 x 10^7 states)",
    "cs.basin_map": "`cs.basin_map` (6400 x 6400)",
    "cs.classify_analytic": "`cs.classify_analytic` (5 x 10^7 states)",
    "monte_carlo": "`monte_carlo`",
    "monte_carlo (Dask)": "`monte_carlo` on Dask (local cluster)",
    "cruise-smc sweep": "`cruise-smc sweep` (to `main` returning, partial Parquet written)",
    "cruise-smc basin": "`cruise-smc basin` (6400 x 6400)",
    "robot.simulate": "`robot.simulate` (a stiff Cartesian robot, ~40 us per step)",
    "robot.simulate (PythonModel)": (
        "`robot.simulate` with a `PythonModel` (callbacks into Python, ~1 ms per step)"
    ),
    "cruise-smc reproduce": "`cruise-smc reproduce` (in a Monte Carlo step; to `main` returning)",
    "cruise-smc simulate": "`cruise-smc simulate` (3 x 10^7 events; to `main` returning)",
    "dg.simulate": "`digital.simulate` (1.5 x 10^7 samples)",
    "dg.run_chunk": "`digital.run_chunk` (rows of 3 x 10^7 samples, cut inside the runs)",
    "dg.monte_carlo": "`digital.monte_carlo` (one thread)",
    "dg.monte_carlo (Dask)": "`digital.monte_carlo` on Dask (local cluster)",
    "cruise-smc sweep digital": (
        "`cruise-smc sweep` digital (to `main` returning, partial Parquet written)"
    ),
}


def cases(tmp: Path) -> dict[str, str]:
    cfg = tmp / "sweep.toml"
    cfg.write_text(SWEEP_TOML, encoding="utf-8")
    out = {
        "cs.simulate": CASES["simulate"],
        "cs.run_batch": CASES["run_batch"],
        "cs.run_batch (inside a sample)": CASES["run_batch_long_samples"],
        "cs.classify": CASES["classify"],
        "cs.basin_map": CASES["basin_map"],
        "cs.classify_analytic": CASES["classify_analytic"],
        "monte_carlo": CASES["monte_carlo"],
        "monte_carlo (Dask)": CASES["monte_carlo_dask"],
        "cruise-smc sweep": cli_case(
            ["sweep", str(cfg), "--out", str(tmp / "o.parquet"), "--no-progress"]
        ),
        "cruise-smc basin": cli_case(["basin", "--n", "6400", "--npz", str(tmp / "b.npz")]),
        "robot.simulate": ROBOT_CASES["robot_simulate"],
        "robot.simulate (PythonModel)": ROBOT_CASES["robot_python_model"],
        # SIGINT in the slow sweep step (tests/sigint.py): the time includes removing the
        # step's files and printing what completed.
        "cruise-smc reproduce": reproduce_case(tmp / "r", ["slow"]),
        "cruise-smc simulate": cli_case(
            ["simulate", "--t-end", "1e9", "--max-events", "30000000", "--print-events", "2"]
        ),
    }
    dcfg = tmp / "digital.toml"
    dcfg.write_text(DIGITAL_SWEEP_TOML, encoding="utf-8")
    out.update(
        {
            "dg.simulate": CASES["digital_simulate"],
            "dg.run_chunk": CASES["digital_run_chunk"],
            "dg.monte_carlo": CASES["digital_monte_carlo"],
            "dg.monte_carlo (Dask)": CASES["digital_monte_carlo_dask"],
            "cruise-smc sweep digital": cli_case(
                ["sweep", str(dcfg), "--out", str(tmp / "d.parquet")]
            ),
        }
    )
    return out


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--repeat", type=int, default=5)
    p.add_argument("--delay", type=float, default=1.0, help="seconds from start to SIGINT")
    p.add_argument("--only", nargs="+", help="entry points to time (default all)")
    p.add_argument("--no-record", action="store_true", help="do not write benches/results.json")
    ns = p.parse_args()
    rows = []
    with tempfile.TemporaryDirectory() as d:
        table = cases(Path(d))
        print(f"{'entry point':30s} {'median (ms)':>12s} {'max (ms)':>10s}  runs")
        for name, code in table.items():
            if ns.only and name not in ns.only:
                continue
            times = []
            for _ in range(ns.repeat):
                got = interrupt(code, delay=ns.delay, timeout=120, stop_after_return=True)
                if got.seconds is None:
                    raise SystemExit(f"{name}: never returned\n{got.stdout}\n{got.stderr}")
                if got.seconds < 0:
                    # The call returned before the signal: nothing was interrupted, so no
                    # latency was measured (make the case longer or the delay shorter).
                    raise SystemExit(f"{name}: returned {-got.seconds:.3f} s before the SIGINT")
                times.append(got.seconds * 1e3)
            print(
                f"{name:30s} {statistics.median(times):12.1f} {max(times):10.1f}  {len(times)}",
                flush=True,
            )
            rows.append(
                {
                    "name": name,
                    "label": LABELS[name],
                    "median_ms": statistics.median(times),
                    "max_ms": max(times),
                    "runs": len(times),
                }
            )
    if not ns.only and not ns.no_record:
        results.record(
            "interrupt",
            f"python benches/bench_interrupt.py --repeat {ns.repeat} --delay {ns.delay}",
            {"rows": rows},
            packages=("distributed",),
        )


if __name__ == "__main__":
    main()

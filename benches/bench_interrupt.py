"""Time from SIGINT (Ctrl-C) to return, per guarded entry point.

Each entry point runs in a child process on a job that takes many seconds to minutes
uninterrupted (the children of ``tests/sigint.py``, also used by ``tests/test_interrupt.py``);
the child is sent SIGINT ``--delay`` s after it starts the call, and the time until the call
returns (or raises) is read from the system's monotonic clock. Prints one table row per entry
point: median and maximum over ``--repeat`` runs.

Run: ``python benches/bench_interrupt.py [--repeat 5] [--delay 1.0] [--only NAME ...]``
"""

from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "tests"))
from sigint import (
    CASES,
    DIGITAL_SWEEP_TOML,
    ROBOT_CASES,
    SWEEP_TOML,
    cli_case,
    interrupt,
    reproduce_case,
)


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
        "cruise-smc basin": cli_case(["basin", "--n", "3200", "--npz", str(tmp / "b.npz")]),
        "robot.simulate": ROBOT_CASES["robot_simulate"],
        "robot.simulate (PythonModel)": ROBOT_CASES["robot_python_model"],
        # SIGINT in the slow sweep step (tests/sigint.py): the time includes removing the
        # step's files and printing what completed.
        "cruise-smc reproduce": reproduce_case(tmp / "r", ["slow"]),
        "cruise-smc simulate": cli_case(
            ["simulate", "--t-end", "1e9", "--max-events", "10000000", "--print-events", "2"]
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
    ns = p.parse_args()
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
                times.append(got.seconds * 1e3)
            print(
                f"{name:30s} {statistics.median(times):12.1f} {max(times):10.1f}  {len(times)}",
                flush=True,
            )


if __name__ == "__main__":
    main()

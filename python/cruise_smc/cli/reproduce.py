"""``cruise-smc reproduce``: the paper's figures, ``report.md``, ``report.html`` and
``numbers.json`` (:func:`cruise_smc.reproduce.reproduce`, imported when the command runs)."""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from .base import PROG, Parser, check_output_folder


def add_parser(sub: argparse._SubParsersAction[Parser]) -> None:
    """Add the ``reproduce`` subcommand to ``sub``."""
    p = sub.add_parser(
        "reproduce",
        help="regenerate the paper's figures and a report",
        description="Run the paper's examples and the basin analysis; write PNG figures, "
        "report.md, report.html and numbers.json into --out.",
    )
    p.add_argument(
        "--out",
        type=Path,
        default=Path("cruise_smc_results"),
        help="output folder (default ./cruise_smc_results)",
    )
    p.add_argument(
        "--quick",
        action="store_true",
        help="smaller grids and sample counts (a few seconds; for tests)",
    )
    p.add_argument("--seed", type=int, default=2026, help="Monte Carlo seed (default 2026)")
    p.add_argument("--steps", nargs="+", metavar="STEP", help="run only these steps (default: all)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(func=run)


def run(ns: argparse.Namespace) -> int:
    """Run the steps into ``--out`` and print what each found; on Ctrl-C, say on stderr which
    steps completed (their figures stay) and return 130 (no report is written)."""
    from ..reproduce import ReproduceInterrupted, reproduce

    check_output_folder("--out", ns.out)  # created with its parents by reproduce()
    start = time.perf_counter()
    try:
        report = reproduce(
            ns.out, quick=ns.quick, seed=ns.seed, steps=ns.steps, progress=not ns.no_progress
        )
    except ReproduceInterrupted as stop:
        # The report is written only complete: say what ran and where its files are.
        where = (
            "while writing the report"
            if stop.interrupted == "report"
            else f"during step {stop.interrupted}"
        )
        lines = [
            f"{PROG} reproduce: interrupted {where}; {len(stop.completed)} of "
            f"{len(stop.completed) + len(stop.not_run)} steps completed, their figures in "
            f"{stop.out}; no report written (report.md, report.html and numbers.json are "
            "written only when every step has run)"
        ]
        lines += [
            f"  completed {r.key}: {', '.join(r.figures) or 'no figures'}" for r in stop.completed
        ]
        lines += [f"  not run: {', '.join(stop.not_run)}"] if stop.not_run else []
        print("\n".join(lines), file=sys.stderr)
        return 130
    elapsed = time.perf_counter() - start
    print(f"cruise-smc reproduce: {len(report.results)} steps in {elapsed:.1f} s -> {report.out}")
    for res in report.results:
        print(f"  {res.title}")
        for line in res.summary:
            print(f"    {line}")
        print(f"    figures: {', '.join(res.figures)}")
    print(f"  report: {report.markdown} and {report.html.name}; numbers: {report.numbers.name}")
    return 0

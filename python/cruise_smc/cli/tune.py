"""``cruise-smc tune``: choose the cruise speed ``beta`` for the worst case over scenarios; the
parser here, the work in :func:`cruise_smc.design.commands.cmd_tune` (imported when the
command runs: it needs SciPy)."""

from __future__ import annotations

import argparse
from pathlib import Path

from .base import Parser


def add_parser(sub: argparse._SubParsersAction[Parser]) -> None:
    """Add the ``tune`` subcommand to ``sub``."""
    p = sub.add_parser(
        "tune",
        help="choose beta for the worst case over scenarios (report.md + tune.png)",
        description="Choose the cruise speed beta minimising the worst case (or a quantile) "
        "of the arrival or settle time over the scenarios of CONFIG.toml, under Theorem 5 "
        "with a margin; write report.md and tune.png into --out (cruise_smc.design.tune).",
        epilog='CONFIG example:\n  alpha = 4.854\n  margin = 0.1\n  outcome = "arrival"\n'
        "  t_end = 20.0\n\n  [scenarios]\n  levels = 3\n  b = [2.0, 3.0]\n  d = [-0.3, 0.3]\n"
        "  x1 = [0.3, 2.0]\n  x2 = 0.0\n",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("config", type=Path, help="TOML file (cruise_smc.design.report)")
    p.add_argument("--out", type=Path, default=Path("tune_results"), help="output folder")
    p.set_defaults(func=run)


def run(ns: argparse.Namespace) -> int:
    """Run :func:`cruise_smc.design.commands.cmd_tune` (SciPy and the design package are
    imported only here)."""
    from ..design.commands import cmd_tune

    return cmd_tune(ns)

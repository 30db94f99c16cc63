"""``cruise-smc identify``: fit ``b``, ``alpha``, ``d`` to an encoder log; the parser here, the
work in :func:`cruise_smc.design.commands.cmd_identify` (imported when the command runs:
it needs SciPy)."""

from __future__ import annotations

import argparse
from pathlib import Path

from .base import Parser


def add_parser(sub: argparse._SubParsersAction[Parser]) -> None:
    """Add the ``identify`` subcommand to ``sub``."""
    p = sub.add_parser(
        "identify",
        help="fit b, alpha, d to an encoder log (report.md + fit.png)",
        description="Fit b, alpha, d (and the start unless --x0) to LOG.csv (columns t in s, "
        "y in rad, optionally s: the applied torque fraction) by least squares with the exact "
        "Jacobian; write report.md and fit.png into --out (cruise_smc.design.identify).",
    )
    p.add_argument("log", type=Path, help="CSV log with columns t, y [, s]")
    p.add_argument("--out", type=Path, default=Path("identify_results"), help="output folder")
    p.add_argument(
        "--model",
        choices=("input", "closed_loop", "digital"),
        help="input: the plant driven by the logged s; closed_loop: the continuous-time loop "
        "(positions only); digital: the sampled loop, its controller replayed on the logged "
        "positions (positions only, needs --period); default: input if the log has s, else "
        "digital with --period, else closed_loop",
    )
    p.add_argument("--b", type=float, default=2.427, help="guess of b, 1/s (default 2.427)")
    p.add_argument(
        "--alpha", type=float, default=4.854, help="guess of alpha, rad/s² (default 4.854)"
    )
    p.add_argument("--d", type=float, default=0.0, help="guess of d, rad/s² (default 0)")
    p.add_argument(
        "--beta",
        type=float,
        default=1.0,
        help="controller cruise speed, rad/s (positions-only models; default 1)",
    )
    p.add_argument("--target", type=float, default=0.0, help="controller target, rad")
    p.add_argument(
        "--x0",
        type=float,
        nargs=2,
        metavar=("X1", "X2"),
        help="known start (rad, rad/s); default: fitted",
    )
    p.add_argument("--counts", type=int, help="encoder counts per revolution (quantisation)")
    p.add_argument(
        "--noise-std",
        type=float,
        help="position noise std, rad (default: estimated from the residuals)",
    )
    p.add_argument("--level", type=float, default=0.95, help="confidence level (default 0.95)")
    p.add_argument(
        "--period",
        type=float,
        help="controller sample period, s (model digital; e.g. 0.00442 for the ECP 220)",
    )
    p.add_argument(
        "--observer",
        choices=("discrete", "difference"),
        default="discrete",
        help="controller speed estimate (model digital; default discrete, Example 10's gain)",
    )
    p.add_argument(
        "--delay", action="store_true", help="the controller applied u one period late (digital)"
    )
    p.set_defaults(func=run)


def run(ns: argparse.Namespace) -> int:
    """Run :func:`cruise_smc.design.commands.cmd_identify` (SciPy and the design package are
    imported only here)."""
    from ..design.commands import cmd_identify

    return cmd_identify(ns)

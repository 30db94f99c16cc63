"""The ``cruise-smc identify`` and ``cruise-smc tune`` subcommands (wired in
:mod:`cruise_smc.cli`): each runs the library call and writes ``report.md`` and a figure into
the output folder."""

from __future__ import annotations

import argparse
import time
from pathlib import Path
from typing import Any

__all__ = ["add_identify", "add_tune", "cmd_identify", "cmd_tune"]


def _out(path: Path) -> Path:
    if path.exists() and not path.is_dir():
        raise ValueError(f"--out {path}: exists and is not a folder")
    path.mkdir(parents=True, exist_ok=True)
    return path


def cmd_identify(ns: argparse.Namespace) -> int:
    from .identify import identify
    from .log import read_log
    from .report import identify_report

    log = read_log(ns.log)
    out = _out(ns.out)
    guess: dict[str, float] = {"b": ns.b, "alpha": ns.alpha, "d": ns.d}
    kwargs: dict[str, Any] = {}
    if ns.model is not None:
        kwargs["model"] = ns.model
    if ns.x0 is not None:
        kwargs["x0"] = tuple(ns.x0)
    if ns.counts is not None:
        kwargs["counts_per_rev"] = ns.counts
    t0 = time.perf_counter()
    fit = identify(
        log,
        guess,
        beta=ns.beta,
        target=ns.target,
        noise_std=ns.noise_std,
        level=ns.level,
        **kwargs,
    )
    seconds = time.perf_counter() - t0
    path = identify_report(fit, log, out, str(ns.log), seconds)
    print(fit.table())
    print(f"report: {path}")
    return 0


def cmd_tune(ns: argparse.Namespace) -> int:
    from .report import load_tune_config, tune_report
    from .tune import tune

    scenarios, kwargs = load_tune_config(ns.config)
    out = _out(ns.out)
    t0 = time.perf_counter()
    res = tune(scenarios, **kwargs)
    seconds = time.perf_counter() - t0
    path = tune_report(res, scenarios, out, str(ns.config), seconds)
    what = "worst case" if res.quantile is None else f"{res.quantile:g} quantile"
    print(
        f"beta = {res.beta:.6g} rad/s, alpha = {res.alpha:.6g} rad/s²: {what} {res.outcome} "
        f"time {res.value:.6g} s over {len(scenarios)} scenarios"
    )
    print(f"report: {path}")
    return 0


def add_identify(sub: Any) -> None:
    """The ``identify`` subparser."""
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
        help="default: input if the log has s, else digital",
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
    p.set_defaults(func=cmd_identify)


def add_tune(sub: Any) -> None:
    """The ``tune`` subparser."""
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
    p.set_defaults(func=cmd_tune)

"""What the ``cruise-smc identify`` and ``cruise-smc tune`` subcommands run (their parsers are
in :mod:`cruise_smc.cli.identify` and :mod:`cruise_smc.cli.tune`, which import this module only
when their command runs): each runs the library call and writes ``report.md`` and a figure into
the output folder."""

from __future__ import annotations

import argparse
import time
from pathlib import Path
from typing import Any

__all__ = ["cmd_identify", "cmd_tune"]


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
    if ns.period is not None:
        kwargs.update(period=ns.period, observer=ns.observer, delay=ns.delay)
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

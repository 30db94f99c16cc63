"""``cruise-smc sweep CONFIG --stats-only``: a sweep that keeps no rows, only statistics
(:mod:`cruise_smc.sweepstats`), journaled chunk by chunk to a folder (next to the config,
``STEM.stats/``, or ``--journal DIR``); the same command again continues from the journal."""

from __future__ import annotations

import argparse
import math
import shlex
import sys
from pathlib import Path
from typing import Any

from .base import PROG, UsageError


def add_arguments(p: argparse.ArgumentParser) -> None:
    """The ``--stats-only`` options of ``sweep``."""
    p.add_argument(
        "--stats-only",
        action="store_true",
        help="keep no rows, only statistics merged chunk by chunk (memory flat in n), "
        "journaled to --journal; no output file",
    )
    p.add_argument(
        "--journal",
        type=Path,
        metavar="DIR",
        help="with --stats-only: the journal folder (default: CONFIG's name with .stats, "
        "next to it); the same command again continues from it",
    )
    p.add_argument(
        "--within",
        action="append",
        default=[],
        metavar="METRIC:T",
        help="with --stats-only: count the samples with METRIC finite and <= T (repeatable), "
        "e.g. settle:5.0",
    )
    p.add_argument(
        "--map",
        action="append",
        default=[],
        metavar="X,Y,METRIC,T,BINS",
        help="with --stats-only: bin a robustness map (repeatable; Y and T may be '-'), "
        "e.g. b,alpha,settle,5.0,12",
    )


def journal_path(ns: argparse.Namespace) -> Path:
    """The journal folder of a stats-only sweep: ``--journal`` or ``CONFIG.stem + ".stats"``
    next to the config."""
    if ns.journal is not None:
        return Path(ns.journal)
    cfg = Path(ns.config)
    return cfg.with_name(cfg.stem + ".stats")


def _number(option: str, text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise UsageError(f"{option}: {text!r} is not a number") from None
    if not math.isfinite(value):
        raise UsageError(f"{option}: {text!r} is not a finite number")
    return value


def parse_within(items: list[str]) -> dict[str, list[float]]:
    """``--within METRIC:T`` options as ``{metric: [t, ...]}``."""
    out: dict[str, list[float]] = {}
    for item in items:
        metric, sep, t = item.partition(":")
        if not sep or not metric:
            raise UsageError(f"--within: expected METRIC:T, e.g. settle:5.0, got {item!r}")
        out.setdefault(metric, []).append(_number("--within", t))
    return out


def parse_maps(items: list[str]) -> list[tuple[Any, ...]]:
    """``--map X,Y,METRIC,T,BINS`` options as ``(x, y, metric, t, bins)`` (``-``: None)."""
    out = []
    for item in items:
        parts = item.split(",")
        if len(parts) != 5:
            raise UsageError(
                f"--map: expected X,Y,METRIC,T,BINS, e.g. b,alpha,settle,5.0,12, got {item!r}"
            )
        x, y, metric, t, bins = (p.strip() for p in parts)
        if not bins.isdigit():
            raise UsageError(f"--map: BINS must be a positive integer, got {bins!r}")
        out.append(
            (
                x,
                None if y == "-" else y,
                metric,
                None if t == "-" else _number("--map", t),
                int(bins),
            )
        )
    return out


def command(ns: argparse.Namespace) -> str:
    """The command that ran (and that continues it), quoted for a POSIX shell."""
    words = [PROG, "sweep", str(ns.config), "--stats-only", "--journal", str(journal_path(ns))]
    if ns.n is not None:
        words += ["--n", str(ns.n)]
    for item in ns.within:
        words += ["--within", item]
    for item in ns.map:
        words += ["--map", item]
    if ns.dask is not None:
        words += ["--dask", ns.dask]
    if ns.no_progress:
        words.append("--no-progress")
    return shlex.join(words)


def run_stats(ns: argparse.Namespace, cfg: Any) -> int:
    """Run the stats-only sweep of ``cfg``, print its statistics; 130 if interrupted (what
    ran is in the journal, and the same command continues it)."""
    from .. import digital as dg
    from ..montecarlo import monte_carlo

    if ns.out is not None or ns.resume is not None:
        raise UsageError(
            "--stats-only writes no outcome file and continues from its --journal: "
            "drop --out and --resume"
        )
    n = cfg.n if ns.n is None else ns.n
    journal = journal_path(ns)
    sweep = dg.monte_carlo if cfg.engine == "digital" else monte_carlo
    st = sweep(
        cfg.spec,
        n,
        seed=cfg.seed,
        method=cfg.method,
        progress=not ns.no_progress,
        client=ns.dask,
        rows=False,
        within=parse_within(ns.within),
        maps=parse_maps(ns.map),
        journal=journal,
        **cfg.options,
    )
    engine = " (digital)" if cfg.engine == "digital" else ""
    print(
        f"{PROG} sweep{engine}: {st.n_completed}/{n} samples, statistics only "
        f"(seed {cfg.seed}, {cfg.method}; journal {journal})"
    )
    acc = f"{st.spec.accuracy:.0%}"
    if cfg.engine == "digital":
        metrics: tuple[str, ...] = ("position_bound", "velocity_bound", "switching_frequency")
    else:
        for basin, p in st.basin_fractions().items():
            print(f"  {basin.name:8s} {p}")
        metrics = ("settle",) if cfg.options.get("settle_tol") is not None else ()
        if metrics:
            print(f"  settled  {st.fraction('settle')}")
    for metric, ts in st.spec.within:
        for t in ts:
            print(f"  {metric} <= {t:g}: {st.fraction(metric, t)}")
    for metric in metrics:
        q = st.quantiles(metric, (0.05, 0.5, 0.95))
        worst, index = st.worst(metric)
        print(
            f"  {metric} quantiles (to {acc}): "
            + ", ".join(f"{k:.0%} {v:.4g}" for k, v in q.items())
            + f"; worst {worst:.4g} (sample {index})"
        )
    if st.interrupted:
        print(
            f"{PROG} sweep: interrupted; {st.n_completed} of {n} samples kept in the journal "
            f"{journal} (the chunks in flight are lost). Continue with: {command(ns)}",
            file=sys.stderr,
        )
        return 130
    return 0

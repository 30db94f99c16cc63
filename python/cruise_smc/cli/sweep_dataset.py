"""``cruise-smc sweep CONFIG --dataset DIR``: the sweep of :mod:`cruise_smc.cli.sweep`
streamed to a dataset folder (:mod:`cruise_smc.dataset`: one Parquet file per chunk and a
manifest, durable as each chunk finishes). Running the same command again continues an
interrupted sweep (SIGKILL, SIGTERM, Ctrl-C, a full disk) from its durable chunks."""

from __future__ import annotations

import argparse
import shlex
import sys
from pathlib import Path
from typing import TYPE_CHECKING, Any

from .base import PROG, UsageError

if TYPE_CHECKING:
    from ..dataset import DatasetSweep, DigitalDatasetSweep
    from ..sweepconfig import SweepConfig


def dataset_folder(ns: argparse.Namespace) -> Path | None:
    """The dataset folder of a ``sweep`` command line: ``--dataset DIR``, or ``--resume DIR``
    naming a dataset folder (one with a manifest); ``None`` for a sweep to a file.

    Raises
    ------
    UsageError
        ``--dataset`` with ``--out``, or with a ``--resume`` that names another path.
    """
    from ..dataset import MANIFEST

    if ns.dataset is None:
        if ns.resume is not None and (ns.resume / MANIFEST).is_file():
            return Path(ns.resume)
        return None
    if ns.out is not None:
        raise UsageError("--dataset DIR replaces --out FILE: give one of them")
    if ns.resume is not None and Path(ns.resume).absolute() != Path(ns.dataset).absolute():
        raise UsageError(
            f"--resume {ns.resume} is not --dataset {ns.dataset}: a dataset continues from its "
            "own folder (run the same command again, or give --resume the same folder)"
        )
    return Path(ns.dataset)


def continue_command(ns: argparse.Namespace, folder: Path, n: int) -> str:
    """The command that continues the sweep into ``folder``: the one that ran (every option
    that changes the sweep), quoted for a POSIX shell so that it works when copied."""
    words = [PROG, "sweep", str(ns.config), "--dataset", str(folder)]
    if ns.n is not None:
        words += ["--n", str(n)]
    if ns.dask is not None:
        words += ["--dask", ns.dask]
    if ns.no_progress:
        words.append("--no-progress")
    return shlex.join(words)


def run(cfg: SweepConfig, folder: Path, ns: argparse.Namespace) -> int:
    """Run the sweep ``cfg`` into ``folder`` (continued if it holds the same sweep), print its
    fractions and quantiles (scanned from the files); an interrupted sweep says how many
    samples are durable and the command that continues it, and returns 130."""
    from .. import digital as dg
    from ..dataset import durable_rows
    from ..montecarlo import monte_carlo

    n = cfg.n if ns.n is None else ns.n
    before = durable_rows(folder)  # read before the sweep checks the folder is this sweep's
    common: dict[str, Any] = {
        "seed": cfg.seed,
        "method": cfg.method,
        "progress": not ns.no_progress,
        "client": ns.dask,
        **cfg.options,
    }
    sweep: DatasetSweep | DigitalDatasetSweep
    if cfg.engine == "digital":
        sweep = dg.monte_carlo(cfg.spec, n, dataset=folder, **common)
        _digital_summary(sweep, cfg)
    else:
        sweep = monte_carlo(cfg.spec, n, dataset=folder, **common)
        _exact_summary(sweep, cfg)
    done = sweep.n_completed
    files = len(sweep.files)
    if before:
        print(f"  continued: {before} of these samples were already durable in {folder}")
    if sweep.interrupted:
        print(
            f"{PROG} sweep: interrupted; {done} of {n} samples are durable in {folder} "
            f"({files} chunk files; the chunks in flight were lost). Continue with: "
            f"{continue_command(ns, folder, n)}",
            file=sys.stderr,
        )
        return 130
    print(f"dataset written to {folder} ({files} chunk files and its manifest)")
    return 0


def _exact_summary(sweep: DatasetSweep, cfg: SweepConfig) -> None:
    """Print what :func:`cruise_smc.cli.sweep.run` prints of an exact sweep, scanned from
    the dataset."""
    from .sweep import _sweep_denominators, require_valid

    done, valid = sweep.n_completed, sweep.n_valid
    if done > 0:
        require_valid(valid, done, "exact runs", "e.g. b <= 0, beta <= 0, alpha <= b*beta + |d|")
    print(f"{PROG} sweep: {done}/{sweep.n} samples (seed {cfg.seed}, {cfg.method})")
    fractions = sweep.basin_fractions()
    for line in _sweep_denominators(sweep, next(iter(fractions.values())).n, valid):
        print(f"  {line}")
    for basin, p in fractions.items():
        print(f"  {basin.name:8s} {p}")
    if cfg.options.get("settle_tol") is not None:
        print(f"  settled  {sweep.fraction('settle')}")
        q = sweep.quantiles("settle")
        print("  settle time quantiles (s): " + ", ".join(f"{k:.0%} {v:.4g}" for k, v in q.items()))


def _digital_summary(sweep: DigitalDatasetSweep, cfg: SweepConfig) -> None:
    """Print what :func:`cruise_smc.cli.sweep.run` prints of a digital sweep, scanned from
    the dataset."""
    from .sweep import require_valid

    done, valid = sweep.n_completed, sweep.n_valid
    if done > 0:
        require_valid(
            valid,
            done,
            "digital runs",
            "e.g. period <= 0 or longer than run.t_end, alpha <= b*beta + |d|, counts_per_rev < 0",
        )
    print(f"{PROG} sweep (digital): {valid}/{done} valid runs (seed {cfg.seed}, {cfg.method})")
    for metric in ("position_bound", "velocity_bound", "switching_frequency"):
        q = sweep.quantiles(metric)
        print(f"  {metric:20s} 5% {q[0]:.4g}, 50% {q[1]:.4g}, 95% {q[2]:.4g}")

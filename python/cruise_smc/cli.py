"""The ``cruise-smc`` command line: reproduce, simulate, basin, sweep, explore, identify, tune.

Every subcommand is a thin layer over the library (no hidden state). Usage errors exit with
status 2, invalid values with status 1; both print one line ``cruise-smc: error: ...`` to
stderr, never a traceback. Everything that can be checked before the work is: every output
path (its folder must exist and be writable), the optional libraries the outputs need, and the
memory the requested sizes need at least (against this machine's physical memory).
"""

from __future__ import annotations

import argparse
import csv
import math
import os
import re
import sys
import time
import warnings
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any, NoReturn

import numpy as np

from .axis import Axis
from .basin import Basin, basin_map
from .reference import Reference
from .trajectory import DEFAULT_MAX_EVENTS, Trajectory, simulate

if TYPE_CHECKING:
    from .montecarlo import SweepResult
    from .sweepconfig import SweepConfig

PROG = "cruise-smc"


class UsageError(Exception):
    """A command line that cannot be run as written (exit status 2)."""


#: What reads as a negative number, not an option: ``-1``, ``-.5``, ``-1e-3``, ``-inf``,
#: ``-nan`` (argparse alone takes only ``-1`` and ``-.5``: ``--x0 0 -inf`` would be an error).
NEGATIVE_NUMBER = re.compile(
    r"^-(?:(?:\d+\.?\d*|\.\d+)(?:e[-+]?\d+)?|inf|infinity|nan)$", re.IGNORECASE
)


class _Parser(argparse.ArgumentParser):
    """An ArgumentParser whose errors are one line on stderr (exit status 2) and which reads
    every negative float (:data:`NEGATIVE_NUMBER`) as a value."""

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self._negative_number_matcher = NEGATIVE_NUMBER

    def error(self, message: str) -> NoReturn:
        raise UsageError(f"{message} (see '{self.prog} --help')")


# -- shared arguments ---------------------------------------------------------------------
AXIS_NAMES = ("b", "alpha", "beta")
PHYSICAL_NAMES = ("inertia", "damping", "torque", "cruise_speed")


def _add_axis_args(p: argparse.ArgumentParser) -> None:
    g = p.add_argument_group(
        "axis parameters",
        "Either per-unit-inertia values (--b --alpha --beta [--d]) or physical units (--inertia "
        "--damping --torque --cruise-speed [--disturbance]); default: the torsional plant of "
        "the paper's Example 9 (J = 0.0206 kg m², b^ = 0.05 N m s/rad, 0.1 N m, 1 rad/s).",
    )
    g.add_argument("--b", type=float, help="viscous friction b, 1/s (> 0)")
    g.add_argument("--alpha", type=float, help="control authority, rad/s² (> b*beta + |d|)")
    g.add_argument("--beta", type=float, help="cruise speed, rad/s (> 0)")
    g.add_argument("--d", type=float, help="constant disturbance, rad/s² (default 0)")
    g.add_argument("--inertia", type=float, help="J, kg m² (or mass, kg)")
    g.add_argument("--damping", type=float, help="b^, N m s/rad (or N s/m)")
    g.add_argument("--torque", type=float, help="control torque magnitude, N m (or N)")
    g.add_argument("--cruise-speed", type=float, help="cruise speed, rad/s (or m/s)")
    g.add_argument("--disturbance", type=float, help="disturbance torque, N m (default 0)")


def _axis(ns: argparse.Namespace) -> Axis:
    axis_given = [n for n in (*AXIS_NAMES, "d") if getattr(ns, n) is not None]
    phys_given = [n for n in (*PHYSICAL_NAMES, "disturbance") if getattr(ns, n) is not None]
    if axis_given and phys_given:
        raise UsageError(
            "give either axis parameters (--b --alpha --beta --d) or physical ones (--inertia "
            "--damping --torque --cruise-speed --disturbance), not both"
        )
    if axis_given:
        missing = [f"--{n}" for n in AXIS_NAMES if getattr(ns, n) is None]
        if missing:
            raise UsageError(f"axis parameters need {' '.join(missing)} as well")
        return Axis(ns.b, ns.alpha, ns.beta, 0.0 if ns.d is None else ns.d)
    if phys_given:
        missing = [f"--{n.replace('_', '-')}" for n in PHYSICAL_NAMES if getattr(ns, n) is None]
        if missing:
            raise UsageError(f"physical parameters need {' '.join(missing)} as well")
        return Axis.from_physical(
            ns.inertia,
            ns.damping,
            ns.torque,
            ns.cruise_speed,
            0.0 if ns.disturbance is None else ns.disturbance,
        )
    from .reproduce import torsional_axis

    return torsional_axis()


# -- checks before any work ---------------------------------------------------------------
def check_output_file(option: str, path: Path) -> None:
    """Fail before any work when ``path`` (given by ``option``) cannot be written: its folder
    must exist and be a writable folder, and ``path`` itself must not be a folder.

    Raises
    ------
    ValueError
        The rule broken, naming ``option`` and the path.
    """
    folder = path.parent  # Path("o.csv").parent is Path(".")
    if path.is_dir():
        raise ValueError(f"{option} {path}: is a folder, not a file")
    if not folder.exists():
        raise ValueError(f"{option} {path}: the folder {folder} does not exist")
    if not folder.is_dir():
        raise ValueError(f"{option} {path}: {folder} is not a folder")
    if not os.access(folder, os.W_OK | os.X_OK):
        raise ValueError(f"{option} {path}: the folder {folder} is not writable")


def check_output_folder(option: str, path: Path) -> None:
    """Fail before any work when the folder ``path`` (which the command creates with its
    parents when missing) exists but is not a writable folder.

    Raises
    ------
    ValueError
        The rule broken, naming ``option`` and the path.
    """
    if path.exists() and not path.is_dir():
        raise ValueError(f"{option} {path}: exists and is not a folder")
    if path.is_dir() and not os.access(path, os.W_OK | os.X_OK):
        raise ValueError(f"{option} {path}: the folder is not writable")


def memory_limit() -> int | None:
    """This machine's physical memory in bytes (``None`` where the OS does not report it)."""
    try:
        return int(os.sysconf("SC_PAGE_SIZE")) * int(os.sysconf("SC_PHYS_PAGES"))
    except (AttributeError, ValueError, OSError):  # no sysconf (Windows) or no such name
        return None


def check_memory(option: str, what: str, count: int, per_item: int, unit: str) -> None:
    """Fail before any work when ``count`` items of at least ``per_item`` bytes each (a lower
    bound: the arrays the command must hold at once) exceed this machine's memory.

    Raises
    ------
    ValueError
        Naming ``option``, the bytes needed and the limit.
    """
    need = count * per_item
    limit = memory_limit()
    if limit is not None and need > limit:
        raise ValueError(
            f"{option}: {what} needs at least {need:.3g} bytes of memory ({count} {unit}s x "
            f"{per_item} bytes), more than this machine's {limit:.3g} bytes; use a smaller "
            f"{option}"
        )


def require_valid(valid: int, n: int, runs: str, domain: str) -> None:
    """Refuse a sweep in which no run is valid (every row status 4): its fractions and
    quantiles would all be NaN.

    Raises
    ------
    ValueError
        ``valid == 0``, with the domain rules an input may break.
    """
    if valid == 0:
        raise ValueError(
            f"none of the {n} {runs} is valid (status 4): an input is outside its domain ({domain})"
        )


# -- reproduce ----------------------------------------------------------------------------
def cmd_reproduce(ns: argparse.Namespace) -> int:
    from .reproduce import ReproduceInterrupted, reproduce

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


# -- simulate -----------------------------------------------------------------------------
def cmd_simulate(ns: argparse.Namespace) -> int:
    axis = _axis(ns)
    if ns.print_events < 0:
        raise ValueError(f"--print-events must be >= 0, got {ns.print_events}")
    if ns.t_end is None and ns.settle_tol is None:
        raise UsageError("simulate needs --t-end or --settle-tol (or both)")
    if ns.track_cosine is not None and ns.target != 0.0:
        raise UsageError("give either --target or --track-cosine, not both")
    target: float | Reference = ns.target
    if ns.track_cosine is not None:
        target = Reference.cosine(*ns.track_cosine)
    for option, path in (("--csv", ns.csv), ("--plot", ns.plot)):
        if path is not None:
            check_output_file(option, path)
    if ns.plot is not None:
        from .reproduce.base import _pyplot

        _pyplot()  # matplotlib missing: fail before the work
    written: list[Path] = []
    try:
        return _simulate_and_write(ns, axis, target, written)
    except KeyboardInterrupt:
        # Every file is written whole (a temporary file renamed) or not at all.
        files = ", ".join(map(str, written)) if written else "no file"
        print(f"{PROG} simulate: interrupted; {files} written", file=sys.stderr)
        return 130


def _atomic(path: Path, write: Callable[[Path], None]) -> None:
    """``write(tmp)`` to a temporary file next to ``path``, then rename it to ``path``: a
    Ctrl-C while writing leaves no file at ``path`` that looks complete."""
    tmp = path.with_name(f".{path.stem}.writing{path.suffix}")
    try:
        write(tmp)
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)


def _simulate_and_write(
    ns: argparse.Namespace, axis: Axis, target: float | Reference, written: list[Path]
) -> int:
    tr = simulate(
        axis,
        tuple(ns.x0),
        ns.t_end,
        target=target,
        settle_tol=ns.settle_tol,
        max_events=ns.max_events,
    )
    _print_events(tr, ns.print_events)
    s = tr.summary()
    print(
        f"status {s['status']}: {s['events']} events, {s['n_switches']} switches, "
        f"time to cruise {s['time_to_cruise']:.9g} s, cruise {s['cruise_duration']:.9g} s, "
        f"arrival {s['arrival_time']:.9g} s, t_final {s['t_final']:.9g} s, "
        f"x_final ({s['x_final'][0]:.6g}, {s['x_final'][1]:.6g})"
    )
    if ns.csv is not None:
        _atomic(ns.csv, lambda p: _write_events_csv(tr, p))
        written.append(ns.csv)
        print(f"events written to {ns.csv}")
    if ns.plot is not None:
        _atomic(ns.plot, lambda p: _plot_trajectory(tr, p, ns.inertia))
        written.append(ns.plot)
        print(f"plot written to {ns.plot}")
    return 0


def _print_events(tr: Trajectory, limit: int) -> None:
    n = len(tr)
    print(f"{axis_repr(tr.axis)}; {n} events")
    print(f"{'t [s]':>22} {'x1':>22} {'x2':>22}  kind -> mode")
    shown = range(n) if n <= limit else [*range(limit // 2), *range(n - (limit - limit // 2), n)]
    last = -1
    for i in shown:
        if i != last + 1:
            print(f"{'...':>22} ({i - last - 1} events not shown; --print-events N)")
        print(
            f"{tr.t[i]:22.15g} {tr.x[i, 0]:22.15g} {tr.x[i, 1]:22.15g}  {tr.kind[i]} -> "
            f"{tr.mode[i]}"
        )
        last = i


def axis_repr(axis: Axis) -> str:
    """``b=..., alpha=..., beta=..., d=...`` with 10 significant digits."""
    return ", ".join(
        f"{k}={v:.10g}" for k, v in zip(("b", "alpha", "beta", "d"), axis.params, strict=True)
    )


def _write_events_csv(tr: Trajectory, path: Path) -> None:
    with path.open("w", newline="", encoding="utf-8") as fh:
        w = csv.writer(fh)
        w.writerow(["t", "x1", "x2", "e1", "e2", "kind", "mode"])
        for i in range(len(tr)):
            w.writerow(
                [
                    repr(float(tr.t[i])),
                    repr(float(tr.x[i, 0])),
                    repr(float(tr.x[i, 1])),
                    repr(float(tr.e[i, 0])),
                    repr(float(tr.e[i, 1])),
                    tr.kind[i],
                    tr.mode[i],
                ]
            )


def _plot_trajectory(tr: Trajectory, path: Path, inertia: float | None = None) -> None:
    """The run's figure; the control in the units of the input: the torque ``J u`` (N m) when
    the axis was given in physical units (``inertia``), else ``u`` in axis units (rad/s²)."""
    from ._figures import legend_outside
    from .reproduce.base import _pyplot

    plt = _pyplot()
    t = np.linspace(0.0, float(tr.t[-1]), 4000)
    x = tr.sample(t)
    fig, axs = plt.subplots(2, 2, figsize=(11, 6.5))
    axs[0, 0].plot(t, x[:, 0], label="x1 (rad)")
    axs[0, 0].plot(t, x[:, 1], label="x2 (rad/s)")
    axs[0, 0].set_xlabel("t (s)")
    axs[0, 0].set_ylabel("x1 (rad), x2 (rad/s)")
    legend_outside(axs[0, 0])
    axs[0, 0].set_title("state")
    if inertia is None:
        axs[1, 0].plot(t, tr.control(t), lw=0.7)
        axs[1, 0].set_ylabel("u (rad/s²)")
        axs[1, 0].set_title("control u (axis units)")
    else:
        axs[1, 0].plot(t, inertia * tr.control(t), lw=0.7)
        axs[1, 0].set_ylabel("J u (N m)")
        axs[1, 0].set_title("control torque J u")
    axs[1, 0].set_xlabel("t (s)")
    axs[0, 1].plot(x[:, 0], x[:, 1], label="trajectory")
    axs[0, 1].plot(tr.x[:, 0], tr.x[:, 1], "k.", ms=2, label="events")
    axs[0, 1].set_xlabel("x1 (rad)")
    axs[0, 1].set_ylabel("x2 (rad/s)")
    axs[0, 1].set_title("phase plane")
    legend_outside(axs[0, 1])
    axs[1, 1].plot(t, tr.lyapunov(t))
    axs[1, 1].set_xlabel("t (s)")
    axs[1, 1].set_ylabel("V_d (rad²/s²)")
    axs[1, 1].set_title("Lyapunov function V_d (error coordinates)")
    fig.suptitle(f"status {tr.status}, {len(tr)} events", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


# -- basin --------------------------------------------------------------------------------
def basin_bytes_per_cell(method: str) -> int:
    """A lower bound of the bytes per grid cell that :func:`basin_map` holds at once: both
    grids broadcast to float64 and the uint8 labels, plus every output of the batch engine
    with ``method="simulate"``."""
    from .batch import empty_outputs

    grids = 2 * 8 + 1
    if method != "simulate":
        return grids
    return grids + sum(a.itemsize for a in empty_outputs(1).values())


def cmd_basin(ns: argparse.Namespace) -> int:
    axis = _axis(ns)
    if len(ns.n) > 2:
        raise UsageError(
            f"--n takes N or NX NY, got {len(ns.n)} values: {' '.join(map(str, ns.n))}"
        )
    nx, ny = (ns.n[0], ns.n[0]) if len(ns.n) == 1 else (ns.n[0], ns.n[1])
    if min(nx, ny) < 2:
        raise ValueError(f"--n must be >= 2 points per side, got {ns.n}")
    for name, (lo, hi) in (("--x1", ns.x1), ("--x2", ns.x2)):
        if not (math.isfinite(lo) and math.isfinite(hi) and hi > lo):
            raise ValueError(f"{name} needs finite LOW < HIGH, got {lo} {hi}")
    for option, path in (("--npz", ns.npz), ("--png", ns.png)):
        if path is not None:
            check_output_file(option, path)
    if ns.png is not None:
        from .reproduce.base import _pyplot

        _pyplot()  # matplotlib missing: fail before the work
    check_memory(
        "--n", f"a {nx} x {ny} basin map", nx * ny, basin_bytes_per_cell(ns.method), "cell"
    )
    written: list[Path] = []
    try:
        _basin_and_write(ns, axis, nx, ny, written)
    except KeyboardInterrupt:
        # A map is written only complete, each file atomically: an interrupted run names the
        # files finished before the Ctrl-C (none while the map is computed).
        files = ", ".join(map(str, written)) if written else "no file written"
        saved = nx * ny if written else 0
        print(
            f"{PROG} basin: interrupted; {saved} of {nx * ny} grid points saved, {files}",
            file=sys.stderr,
        )
        return 130
    return 0


def _savez(path: Path, **arrays: Any) -> None:
    """``np.savez_compressed`` to exactly ``path`` (through a file object: no ``.npz`` appended)."""
    with open(path, "wb") as f:
        np.savez_compressed(f, **arrays)


def _basin_and_write(
    ns: argparse.Namespace, axis: Axis, nx: int, ny: int, written: list[Path]
) -> None:
    """The basin map of ``cmd_basin`` and its files (each atomically), appended to
    ``written`` as they are complete."""
    m = basin_map(
        axis,
        np.linspace(ns.x1[0], ns.x1[1], nx),
        np.linspace(ns.x2[0], ns.x2[1], ny),
        method=ns.method,
        target=ns.target,
        threads=ns.threads,
    )
    fr = m.fractions()
    print(f"{axis_repr(axis)}; {nx} x {ny} grid ({ns.method}), target {ns.target:g}")
    for basin in Basin:
        print(f"  {basin.name:8s} {fr[basin]:.6f}")
    if ns.npz is not None:
        _atomic(
            Path(ns.npz),
            lambda tmp: _savez(
                tmp,
                x1=m.x1,
                x2=m.x2,
                labels=m.labels,
                params=np.array(axis.params),
                target=np.float64(ns.target),
                method=np.str_(ns.method),
                codes=np.array([b.name for b in Basin]),
            ),
        )
        written.append(Path(ns.npz))
        print(f"labels written to {ns.npz}")
    if ns.png is not None:
        from .reproduce.base import _pyplot

        plt = _pyplot()
        fig, ax = plt.subplots(figsize=(7, 5))
        m.plot(ax)
        fig.tight_layout()
        _atomic(Path(ns.png), lambda tmp: fig.savefig(tmp, dpi=110))
        plt.close(fig)
        written.append(Path(ns.png))
        print(f"map written to {ns.png}")


# -- sweep --------------------------------------------------------------------------------
def cmd_sweep(ns: argparse.Namespace) -> int:
    from .montecarlo import SweepResult, monte_carlo
    from .sweepconfig import check_output, load_config, partial_path, read_partial

    cfg = load_config(ns.config)
    out = ns.out if ns.out is not None else cfg.output
    if out is None:
        raise UsageError("sweep needs an output file: --out FILE or output = '...' in the config")
    # Before any work: the output's format, libraries and folder, the flags, the memory.
    check_output(Path(out))
    check_output_file("--out" if ns.out is not None else "config output", Path(out))
    if cfg.engine == "digital" and ns.no_progress:
        raise UsageError(
            "--no-progress: the digital engine shows no progress bar "
            "(cruise_smc.digital.monte_carlo has no progress option); drop the flag"
        )
    n = cfg.n if ns.n is None else ns.n
    check_memory(
        "--n" if ns.n is not None else "config n",
        f"a sweep of {n} samples ({cfg.engine} engine)",
        n,
        sweep_bytes_per_sample(cfg),
        "sample",
    )
    resume = None
    if ns.resume is not None:
        resume = read_partial(ns.resume, cfg, n)
        print(f"{PROG} sweep: resuming {ns.resume}: {resume.n_completed}/{n} samples done")
    if cfg.engine == "digital":
        return _digital_sweep(cfg, n, Path(out), ns, resume)
    assert resume is None or isinstance(resume, SweepResult)  # read_partial of an exact config
    sweep = monte_carlo(
        cfg.spec,
        n,
        seed=cfg.seed,
        method=cfg.method,
        progress=not ns.no_progress,
        client=ns.dask,
        resume=resume,
        **cfg.options,
    )
    if sweep.n_completed > 0:
        require_valid(
            int(np.count_nonzero(sweep.valid)),
            sweep.n_completed,
            "exact runs",
            "e.g. b <= 0, beta <= 0, alpha <= b*beta + |d|",
        )
    interrupted = sweep.outcomes.interrupted
    # An interrupted sweep never writes the requested file: NAME.partial.SUFFIX instead.
    path = _write_atomic(sweep, partial_path(Path(out)) if interrupted else Path(out), interrupted)
    print(f"cruise-smc sweep: {sweep.n_completed}/{n} samples (seed {cfg.seed}, {cfg.method})")
    fractions = sweep.basin_fractions()
    for line in _sweep_denominators(sweep, next(iter(fractions.values())).n):
        print(f"  {line}")
    for basin, p in fractions.items():
        print(f"  {basin.name:8s} {p}")
    if cfg.options.get("settle_tol") is not None:
        print(f"  settled  {sweep.fraction('settle')}")
        q = sweep.quantiles("settle")
        print("  settle time quantiles (s): " + ", ".join(f"{k:.0%} {v:.4g}" for k, v in q.items()))
    if interrupted:
        _say_interrupted(ns, sweep.n_completed, n, path, out)
        return 130
    print(f"outcomes written to {path}")
    return 0


def _sweep_denominators(sweep: SweepResult, decided: int) -> list[str]:
    """What the fractions of an exact sweep count: the invalid samples left out (how many,
    and the rules they break) and the valid ones whose basin is undecided."""
    done = sweep.n_completed
    valid = int(np.count_nonzero(sweep.valid))
    lines = []
    if valid < done:
        why = ", ".join(f"{rule} ({k})" for rule, k in sweep.invalid_reasons().items())
        lines.append(
            f"INVALID  {done - valid} of {done} samples (status 4, NaN outcomes) break a "
            f"rule: {why}; the fractions count the {valid} valid samples only"
        )
    if decided < valid:
        lines.append(
            f"UNDECIDED {valid - decided} of the {valid} valid samples stopped (settled, at "
            f"t_end or max_events) before their first landing: the basin fractions count the "
            f"other {decided}"
        )
    return lines


def _say_interrupted(ns: argparse.Namespace, done: int, n: int, path: Path, out: Any) -> None:
    """What an interrupted sweep saved, where, and how to resume it (on stderr)."""
    print(
        f"{PROG} sweep: interrupted; {done} of {n} samples saved to {path} "
        f"(partial; {out} not written). Resume with: {PROG} sweep {ns.config} --resume "
        f"{path}" + (f" --n {n}" if ns.n is not None else ""),
        file=sys.stderr,
    )


def _write_atomic(sweep: Any, path: Path, partial: bool) -> Path:
    """Write the outcomes to a temporary file next to ``path``, then rename it: a Ctrl-C while
    writing leaves no file at ``path`` that looks complete."""
    from .sweepconfig import write_outcomes

    tmp = path.with_name(f".{path.stem}.writing{path.suffix}")
    try:
        write_outcomes(sweep, tmp, partial=partial)
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)
    return path


def sweep_bytes_per_sample(cfg: SweepConfig) -> int:
    """A lower bound of the bytes per sample a sweep holds at once: its drawn inputs (float64)
    and outcomes, twice (the sweep and the table written), plus the Latin hypercube design
    (float64, one row per sample) with ``method = "lhs"``."""
    from .batch import empty_outputs

    drawn = 8 * sum(hasattr(v, "ppf") for v in cfg.spec.values())
    if cfg.engine == "digital":
        from .digital import METRIC_NAMES

        outcomes = 8 * len(METRIC_NAMES) + 1  # float64 metrics, uint8 status
    else:
        outcomes = sum(a.itemsize for a in empty_outputs(1).values()) + 1  # + completed
    return 2 * (drawn + outcomes) + (drawn if cfg.method == "lhs" else 0)


def _digital_sweep(cfg: SweepConfig, n: int, out: Path, ns: argparse.Namespace, resume: Any) -> int:
    from . import digital as dg
    from .sweepconfig import partial_path

    sweep = dg.monte_carlo(
        cfg.spec,
        n,
        seed=cfg.seed,
        method=cfg.method,
        client=ns.dask,
        resume=resume,
        **cfg.options,
    )
    valid = int(np.count_nonzero(sweep.valid))
    if sweep.n_completed > 0:
        require_valid(
            valid,
            sweep.n_completed,
            "digital runs",
            "e.g. period <= 0 or longer than run.t_end, alpha <= b*beta + |d|, counts_per_rev < 0",
        )
    interrupted = sweep.interrupted
    # As the exact sweep: an interrupted sweep writes NAME.partial.SUFFIX, never the file.
    path = _write_atomic(sweep, partial_path(out) if interrupted else out, interrupted)
    # valid / completed: an interrupted sweep counts the runs that ran, no others.
    print(
        f"cruise-smc sweep (digital): {valid}/{sweep.n_completed} valid runs "
        f"(seed {cfg.seed}, {cfg.method})"
    )
    for metric in ("position_bound", "velocity_bound", "switching_frequency"):
        q = sweep.quantiles(metric)
        print(f"  {metric:20s} 5% {q[0]:.4g}, 50% {q[1]:.4g}, 95% {q[2]:.4g}")
    if interrupted:
        _say_interrupted(ns, sweep.n_completed, n, path, out)
        return 130
    print(f"outcomes written to {path}")
    return 0


# -- the parser ---------------------------------------------------------------------------
# -- explore ------------------------------------------------------------------------------
def cmd_explore(ns: argparse.Namespace) -> int:
    from .explore import serve

    if not 0 <= ns.port <= 65535:
        raise ValueError(f"--port must be in 0..65535, got {ns.port}")
    return serve(ns.port, ns.host, open_browser=not ns.no_browser, announce=_announce)


def _announce(url: str) -> None:
    print(f"{PROG} explore: serving the phase-plane explorer at {url} (Ctrl-C stops)", flush=True)


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``cruise-smc`` (all subcommands)."""
    from . import __version__

    parser = _Parser(
        prog=PROG,
        description="Exact event-driven simulation of the cruise-speed sliding-mode controller.",
    )
    parser.add_argument("--version", action="version", version=f"%(prog)s {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    _add_reproduce(sub)
    _add_simulate(sub)
    _add_basin(sub)
    _add_sweep(sub)
    _add_explore(sub)
    _add_identify(sub)
    _add_tune(sub)
    return parser


def _add_reproduce(sub: argparse._SubParsersAction[_Parser]) -> None:
    """The ``reproduce`` subcommand."""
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
    p.set_defaults(func=cmd_reproduce)


def _add_simulate(sub: argparse._SubParsersAction[_Parser]) -> None:
    """The ``simulate`` subcommand."""
    p = sub.add_parser(
        "simulate",
        help="one exact trajectory: events, summary, plot, CSV",
        description="Simulate one axis exactly and print its events (absolute coordinates).",
    )
    _add_axis_args(p)
    p.add_argument(
        "--x0",
        type=float,
        nargs=2,
        metavar=("X1", "X2"),
        default=(0.5, 1.5),
        help="initial position and velocity (default 0.5 1.5)",
    )
    p.add_argument("--t-end", type=float, help="horizon, s")
    p.add_argument("--settle-tol", type=float, help="stop when |x1 - xd| <= TOL for ever")
    p.add_argument("--target", type=float, default=0.0, help="target position (default 0)")
    p.add_argument(
        "--track-cosine",
        type=float,
        nargs=2,
        metavar=("AMPLITUDE", "OMEGA"),
        help="track xd = AMPLITUDE*cos(OMEGA t) instead of a fixed target",
    )
    p.add_argument(
        "--max-events",
        type=int,
        default=DEFAULT_MAX_EVENTS,
        help=f"event guard (default {DEFAULT_MAX_EVENTS})",
    )
    p.add_argument(
        "--print-events",
        type=int,
        default=40,
        metavar="N",
        help="print at most N events (first and last; default 40)",
    )
    p.add_argument("--plot", type=Path, metavar="FILE.png", help="write a figure")
    p.add_argument("--csv", type=Path, metavar="FILE", help="write the events as CSV")
    p.set_defaults(func=cmd_simulate)


def _add_basin(sub: argparse._SubParsersAction[_Parser]) -> None:
    """The ``basin`` subcommand."""
    p = sub.add_parser(
        "basin",
        help="basin map on a grid to PNG and .npz",
        description="Classify a grid of initial states into Gamma_r, Gamma_l and T.",
    )
    _add_axis_args(p)
    p.add_argument(
        "--x1",
        type=float,
        nargs=2,
        metavar=("LOW", "HIGH"),
        default=(-3.0, 3.0),
        help="position range (default -3 3)",
    )
    p.add_argument(
        "--x2",
        type=float,
        nargs=2,
        metavar=("LOW", "HIGH"),
        default=(-3.0, 3.0),
        help="velocity range (default -3 3)",
    )
    p.add_argument(
        "--n",
        type=int,
        nargs="+",
        default=[401],
        metavar="N",
        help="grid points per side (N, or NX NY; default 401)",
    )
    p.add_argument(
        "--method",
        choices=("simulate", "analytic"),
        default="simulate",
        help="exact simulation or the gamma formulas (default simulate)",
    )
    p.add_argument("--target", type=float, default=0.0, help="target position (default 0)")
    p.add_argument("--threads", type=int, help="threads (default: all cores)")
    p.add_argument("--png", type=Path, metavar="FILE.png", help="write the map")
    p.add_argument("--npz", type=Path, metavar="FILE.npz", help="write grid and labels")
    p.set_defaults(func=cmd_basin)


def _add_sweep(sub: argparse._SubParsersAction[_Parser]) -> None:
    """The ``sweep`` subcommand."""
    p = sub.add_parser(
        "sweep",
        help="Monte Carlo sweep from a TOML or YAML config",
        description="Run a Monte Carlo sweep described by CONFIG (TOML, or YAML with PyYAML) "
        "and write one row per sample to a .parquet, .csv or .nc file (by its suffix).",
        epilog="CONFIG example:\n"
        '  n = 100000\n  seed = 1\n  method = "random"   # or sobol, lhs\n'
        '  output = "sweep.parquet"\n\n  [inputs]\n  x1 = {uniform = [-2, 2]}\n  x2 = 0.0\n'
        "  b = {relative = 0.3, nominal = 2.427}\n  alpha = {normal = [4.854, 0.2]}\n"
        "  beta = 1.0\n\n  [run]\n  t_end = 10.0\n  settle_tol = 0.01\n\n"
        'A digital sweep (cruise_smc.digital.monte_carlo) adds engine = "digital", the '
        "inputs period, counts_per_rev, coulomb, backlash, noise_std, delay, observer, and "
        "[run] t_end, gain, u_max, window, band (see cruise_smc.sweepconfig).\n",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("config", type=Path, help="sweep description (.toml, .yaml or .yml)")
    p.add_argument(
        "--out",
        type=Path,
        help="output file (.parquet, .csv or .nc); overrides the config's output",
    )
    p.add_argument("--n", type=int, help="number of samples (overrides the config's n)")
    p.add_argument(
        "--dask", metavar="ADDRESS", help="run the chunks on the Dask scheduler at ADDRESS"
    )
    p.add_argument(
        "--no-progress",
        action="store_true",
        help="no progress bar (exact engine; the digital engine has none and refuses the flag)",
    )
    p.add_argument(
        "--resume",
        type=Path,
        metavar="FILE",
        help="finish the interrupted sweep saved in FILE (NAME.partial.SUFFIX, written on "
        "Ctrl-C): only the chunks not completed run; same config and --n",
    )
    p.set_defaults(func=cmd_sweep)


def _add_explore(sub: argparse._SubParsersAction[_Parser]) -> None:
    """The ``explore`` subcommand."""
    p = sub.add_parser(
        "explore",
        help="interactive phase-plane explorer in the browser (needs the explore extra)",
        description="Serve the phase-plane explorer (cruise_smc.explore, Bokeh) on this machine "
        "and open it in the browser; everything is served locally. Ctrl-C stops it.",
    )
    p.add_argument("--port", type=int, default=5006, help="port (default 5006; 0: any free)")
    p.add_argument("--host", default="127.0.0.1", help="address to bind (default 127.0.0.1)")
    p.add_argument("--no-browser", action="store_true", help="do not open a browser")
    p.set_defaults(func=cmd_explore)


def _add_identify(sub: argparse._SubParsersAction[_Parser]) -> None:
    """The ``identify`` subcommand."""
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
    p.set_defaults(func=_cmd_identify)


def _add_tune(sub: argparse._SubParsersAction[_Parser]) -> None:
    """The ``tune`` subcommand."""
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
    p.set_defaults(func=_cmd_tune)


def _cmd_identify(ns: argparse.Namespace) -> int:
    from .design.commands import cmd_identify  # scipy and the design package: only when used

    return cmd_identify(ns)


def _cmd_tune(ns: argparse.Namespace) -> int:
    from .design.commands import cmd_tune

    return cmd_tune(ns)


def _fail(message: str, status: int) -> int:
    line = " ".join(str(message).split())  # one line, whatever the message
    print(f"{PROG}: error: {line}", file=sys.stderr)
    return status


def _show_warning(
    message: Warning | str,
    category: type[Warning],
    filename: str,
    lineno: int,
    file: Any = None,
    line: str | None = None,
) -> None:
    """A warning shown as one line ``cruise-smc: warning: ...`` on stderr."""
    text = " ".join(str(message).split())
    print(f"{PROG}: warning: {text}", file=sys.stderr if file is None else file)


def main(argv: Sequence[str] | None = None) -> int:
    """Run ``cruise-smc`` with ``argv`` (default ``sys.argv[1:]``); return the exit status.
    Warnings (as filtered) are shown as one line each, ``cruise-smc: warning: ...``."""
    parser = build_parser()
    try:
        with warnings.catch_warnings():
            warnings.showwarning = _show_warning
            ns = parser.parse_args(argv)
            status: int = ns.func(ns)
    except UsageError as exc:
        return _fail(str(exc), 2)
    except (ValueError, TypeError, OSError, ImportError) as exc:
        return _fail(str(exc), 1)
    except MemoryError as exc:  # e.g. numpy's _ArrayMemoryError: "Unable to allocate ..."
        return _fail(f"out of memory: {exc or 'an allocation failed'}; use smaller sizes", 1)
    except KeyboardInterrupt:
        return _fail("interrupted", 130)
    return status


if __name__ == "__main__":
    sys.exit(main())

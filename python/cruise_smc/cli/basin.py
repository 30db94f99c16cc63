"""``cruise-smc basin``: the basin map of a grid of initial states
(:func:`cruise_smc.basin_map`), its fractions printed, written as ``.npz`` and PNG."""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path
from typing import Any

import numpy as np

from ..axis import Axis
from ..basin import Basin, basin_map
from .base import (
    PROG,
    Parser,
    UsageError,
    add_axis_args,
    atomic_write,
    axis_from_args,
    axis_repr,
    check_figure_file,
    check_memory,
    check_output_file,
)


def add_parser(sub: argparse._SubParsersAction[Parser]) -> None:
    """Add the ``basin`` subcommand to ``sub``."""
    p = sub.add_parser(
        "basin",
        help="basin map on a grid to PNG and .npz",
        description="Classify a grid of initial states into Gamma_r, Gamma_l and T.",
    )
    add_axis_args(p)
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
    p.set_defaults(func=run)


def basin_bytes_per_cell(method: str) -> int:
    """A lower bound of the bytes per grid cell that :func:`~cruise_smc.basin_map` holds at
    once: both grids broadcast to float64 and the uint8 labels, plus every output of the
    batch engine with ``method="simulate"``."""
    from ..batch import empty_outputs

    grids = 2 * 8 + 1
    if method != "simulate":
        return grids
    return grids + sum(a.itemsize for a in empty_outputs(1).values())


def run(ns: argparse.Namespace) -> int:
    """Check the options, the output files and the memory, map, print and write; on Ctrl-C,
    name the files written (each whole) on stderr and return 130."""
    axis = axis_from_args(ns)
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
    if ns.npz is not None:
        check_output_file("--npz", ns.npz)
    # The figure's format (its suffix) and matplotlib: checked before the work.
    png_format = None if ns.png is None else check_figure_file("--png", ns.png)
    check_memory(
        "--n", f"a {nx} x {ny} basin map", nx * ny, basin_bytes_per_cell(ns.method), "cell"
    )
    written: list[Path] = []
    try:
        _basin_and_write(ns, axis, nx, ny, png_format, written)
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
    ns: argparse.Namespace,
    axis: Axis,
    nx: int,
    ny: int,
    png_format: str | None,
    written: list[Path],
) -> None:
    """The basin map of :func:`run` and its files (each atomically; the PNG in the format
    ``png_format``), appended to ``written`` as they are complete."""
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
        atomic_write(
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
        from ..reproduce.base import _pyplot

        plt = _pyplot()
        fig, ax = plt.subplots(figsize=(7, 5))
        m.plot(ax)
        fig.tight_layout()
        atomic_write(Path(ns.png), lambda tmp: fig.savefig(tmp, dpi=110, format=png_format))
        plt.close(fig)
        written.append(Path(ns.png))
        print(f"map written to {ns.png}")

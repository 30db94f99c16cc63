"""``cruise-smc simulate``: one exact trajectory (:func:`cruise_smc.simulate`), its events and
summary printed, optionally written as CSV (:func:`write_events_csv`) and as a figure."""

from __future__ import annotations

import argparse
import csv
import sys
from pathlib import Path

import numpy as np

from ..axis import Axis
from ..reference import Reference
from ..trajectory import DEFAULT_MAX_EVENTS, Trajectory, simulate
from .base import (
    PROG,
    Parser,
    UsageError,
    add_axis_args,
    atomic_write,
    axis_from_args,
    axis_repr,
    check_figure_file,
    check_output_file,
)


def add_parser(sub: argparse._SubParsersAction[Parser]) -> None:
    """Add the ``simulate`` subcommand to ``sub``."""
    p = sub.add_parser(
        "simulate",
        help="one exact trajectory: events, summary, plot, CSV",
        description="Simulate one axis exactly and print its events (absolute coordinates).",
    )
    add_axis_args(p)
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
    p.set_defaults(func=run)


def run(ns: argparse.Namespace) -> int:
    """Check the options and the output files, simulate, print and write; on Ctrl-C, name
    the files written (each whole) on stderr and return 130."""
    axis = axis_from_args(ns)
    if ns.print_events < 0:
        raise ValueError(f"--print-events must be >= 0, got {ns.print_events}")
    if ns.t_end is None and ns.settle_tol is None:
        raise UsageError("simulate needs --t-end or --settle-tol (or both)")
    if ns.track_cosine is not None and ns.target != 0.0:
        raise UsageError("give either --target or --track-cosine, not both")
    target: float | Reference = ns.target
    if ns.track_cosine is not None:
        target = Reference.cosine(*ns.track_cosine)
    if ns.csv is not None:
        check_output_file("--csv", ns.csv)
    # The figure's format (its suffix) and matplotlib: checked before the work.
    plot_format = None if ns.plot is None else check_figure_file("--plot", ns.plot)
    written: list[Path] = []
    try:
        return _simulate_and_write(ns, axis, target, plot_format, written)
    except KeyboardInterrupt:
        # Every file is written whole (a temporary file renamed) or not at all.
        files = ", ".join(map(str, written)) if written else "no file"
        print(f"{PROG} simulate: interrupted; {files} written", file=sys.stderr)
        return 130


def _simulate_and_write(
    ns: argparse.Namespace,
    axis: Axis,
    target: float | Reference,
    plot_format: str | None,
    written: list[Path],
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
        atomic_write(ns.csv, lambda p: write_events_csv(tr, p))
        written.append(ns.csv)
        print(f"events written to {ns.csv}")
    if ns.plot is not None:
        atomic_write(ns.plot, lambda p: _plot_trajectory(tr, p, ns.inertia, plot_format))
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


def write_events_csv(tr: Trajectory, path: Path) -> None:
    """Write the events of ``tr`` to ``path`` as CSV: the columns ``t, x1, x2, e1, e2, kind,
    mode`` (times in s, positions in rad, velocities in rad/s; floats at full precision)."""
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


def _plot_trajectory(
    tr: Trajectory, path: Path, inertia: float | None = None, fmt: str | None = None
) -> None:
    """The run's figure in the format ``fmt`` (default: by ``path``'s suffix); the control in
    the units of the input: the torque ``J u`` (N m) when the axis was given in physical
    units (``inertia``), else ``u`` in axis units (rad/s²)."""
    from .._figures import legend_outside
    from ..reproduce.base import _pyplot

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
    fig.savefig(path, dpi=100, format=fmt)
    plt.close(fig)

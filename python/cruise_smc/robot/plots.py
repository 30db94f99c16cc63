"""Figures of a robot run (positions, torques, phase planes); they need matplotlib."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np

from ..reference import Reference
from .simulation import RobotTrajectory

if TYPE_CHECKING:
    from matplotlib.figure import Figure


def _pyplot() -> Any:
    import matplotlib.pyplot as plt

    return plt


def _labels(n: int) -> list[str]:
    return ["x1", "y1", "z1"] if n == 3 else [f"q{i + 1}" for i in range(n)]


def _figure_axes(ax: Any) -> tuple[Any, Any]:
    """The figure and Axes to draw on: ``ax`` and its figure, or a new figure's Axes."""
    if ax is not None:
        return ax.figure, ax
    fig = _pyplot().figure()
    return fig, fig.add_subplot()


def plot_positions(tr: RobotTrajectory, ax: Any = None) -> Figure:
    """Figure 4(a): positions (m or rad) versus time (s) with their targets (dashed).

    Draws on ``ax`` (a matplotlib Axes) if given, else on a new figure; returns the figure.

    Raises
    ------
    ImportError
        matplotlib is not installed.
    """
    fig, ax = _figure_axes(ax)
    for i, name in enumerate(_labels(tr.q.shape[1])):
        (line,) = ax.plot(tr.t, tr.q[:, i], label=name)
        target = tr.targets[i] if i < len(tr.targets) else None
        if isinstance(target, float):
            ax.axhline(target, ls="--", lw=0.8, color=line.get_color())
    ax.set_xlabel("t [s]")
    ax.set_ylabel("position")
    ax.legend()
    return fig  # type: ignore[no-any-return]


def plot_torques(tr: RobotTrajectory, ax: Any = None) -> Figure:
    """Figure 4(b): the applied generalized forces ``tau_i`` (N or N m) versus time (s).

    Draws on ``ax`` (a matplotlib Axes) if given, else on a new figure; returns the figure.

    Raises
    ------
    ImportError
        matplotlib is not installed.
    """
    fig, ax = _figure_axes(ax)
    for i in range(tr.tau.shape[1]):
        ax.plot(tr.t, tr.tau[:, i], label=f"tau{i + 1}")
    ax.set_xlabel("t [s]")
    ax.set_ylabel("tau [N or N m]")
    ax.legend()
    return fig  # type: ignore[no-any-return]


def plot_phase_planes(tr: RobotTrajectory) -> Figure:
    """Figure 5: each axis's phase plane ``(e1, e2)`` with the cruise-speed lines.

    One panel per axis, the error ``e1`` (m or rad) against ``e2`` (m/s or rad/s), with the
    lines ``e2 = -+beta`` dotted (the horizontal segments of the slides); returns the figure.

    Raises
    ------
    ImportError
        matplotlib is not installed.
    """
    plt = _pyplot()
    n = tr.q.shape[1]
    fig, axs = plt.subplots(1, n, figsize=(4 * n, 3.5), squeeze=False)
    for i in range(n):
        ax = axs[0, i]
        target = tr.targets[i] if i < len(tr.targets) else 0.0
        if isinstance(target, Reference):
            xd, vd, _ = target.evaluate(tr.t)
        else:
            xd, vd = np.full_like(tr.t, float(target)), np.zeros_like(tr.t)
        ax.plot(tr.q[:, i] - xd, tr.dq[:, i] - vd)
        if i < len(tr.axes):
            for v in (tr.axes[i].beta, -tr.axes[i].beta):
                ax.axhline(v, ls=":", lw=0.8, color="gray")
        ax.set_xlabel(f"e1 ({_labels(n)[i]})")
        ax.set_ylabel("e2")
    fig.tight_layout()
    return fig  # type: ignore[no-any-return]

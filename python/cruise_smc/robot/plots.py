"""Figures of a robot run (positions, torques, phase planes); they need matplotlib."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np

from .._figures import legend_outside
from ..errors import InvalidInputError
from ..reference import Reference
from .simulation import RobotTrajectory

if TYPE_CHECKING:
    from matplotlib.figure import Figure


def _pyplot() -> Any:
    import matplotlib.pyplot as plt

    return plt


def _labels(n: int) -> list[str]:
    return ["x1", "y1", "z1"] if n == 3 else [f"q{i + 1}" for i in range(n)]


#: Position, velocity and generalized-force units by the position unit of the plant.
_UNITS = {"m": ("m", "m/s", "N"), "rad": ("rad", "rad/s", "N m")}


def _units(unit: Any) -> tuple[str, str, str]:
    """``(position, velocity, force)`` units for ``unit`` ``"m"`` or ``"rad"``."""
    if not isinstance(unit, str) or unit not in _UNITS:
        raise InvalidInputError(
            "unit",
            f'must be "m" (e.g. CartesianRobot) or "rad" (e.g. TwoLinkArm, TorsionalPlant), '
            f"got {unit!r}",
        )
    return _UNITS[unit]


def _figure_axes(ax: Any) -> tuple[Any, Any]:
    """The figure and Axes to draw on: ``ax`` and its figure, or a new figure's Axes."""
    if ax is not None:
        return ax.figure, ax
    fig = _pyplot().figure(figsize=(7, 4))
    return fig, fig.add_subplot()


def plot_positions(tr: RobotTrajectory, ax: Any = None, *, unit: str = "m") -> Figure:
    """Figure 4(a): positions versus time (s) with their targets (dashed).

    Draws on ``ax`` (a matplotlib Axes) if given, else on a new figure; returns the figure.
    ``unit`` is the plant's position unit, ``"m"`` (:class:`CartesianRobot`) or ``"rad"``
    (:class:`TwoLinkArm`, :class:`TorsionalPlant`); the legend is outside the data.

    Raises
    ------
    ImportError
        matplotlib is not installed.
    ValueError
        ``unit`` is not ``"m"`` or ``"rad"``.
    """
    pos, _, _ = _units(unit)
    new = ax is None
    fig, ax = _figure_axes(ax)
    for i, name in enumerate(_labels(tr.q.shape[1])):
        (line,) = ax.plot(tr.t, tr.q[:, i], label=name)
        target = tr.targets[i] if i < len(tr.targets) else None
        if isinstance(target, float):
            ax.axhline(target, ls="--", lw=0.8, color=line.get_color())
    ax.set_xlabel("t (s)")
    ax.set_ylabel(f"position ({pos})")
    ax.set_title("positions and targets (dashed)")
    legend_outside(ax)
    if new:
        fig.tight_layout()
    return fig  # type: ignore[no-any-return]


def plot_torques(tr: RobotTrajectory, ax: Any = None, *, unit: str = "m") -> Figure:
    """Figure 4(b): the applied generalized forces ``tau_i`` versus time (s), in N for
    ``unit="m"`` and N m for ``unit="rad"`` (as in :func:`plot_positions`).

    Draws on ``ax`` (a matplotlib Axes) if given, else on a new figure; returns the figure.

    Raises
    ------
    ImportError
        matplotlib is not installed.
    ValueError
        ``unit`` is not ``"m"`` or ``"rad"``.
    """
    _, _, force = _units(unit)
    new = ax is None
    fig, ax = _figure_axes(ax)
    for i in range(tr.tau.shape[1]):
        ax.plot(tr.t, tr.tau[:, i], label=f"tau{i + 1}")
    ax.set_xlabel("t (s)")
    ax.set_ylabel(f"tau ({force})")
    ax.set_title("applied generalized forces")
    legend_outside(ax)
    if new:
        fig.tight_layout()
    return fig  # type: ignore[no-any-return]


def plot_phase_planes(tr: RobotTrajectory, *, unit: str = "m") -> Figure:
    """Figure 5: each axis's phase plane ``(e1, e2)`` with the cruise-speed lines.

    One panel per axis, the error ``e1`` (m, or rad with ``unit="rad"``) against ``e2``
    (m/s or rad/s), with the lines ``e2 = -+beta`` dotted (the horizontal segments of the
    slides); returns the figure.

    Raises
    ------
    ImportError
        matplotlib is not installed.
    ValueError
        ``unit`` is not ``"m"`` or ``"rad"``.
    """
    pos, vel, _ = _units(unit)
    plt = _pyplot()
    n = tr.q.shape[1]
    names = _labels(n)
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
        ax.set_xlabel(f"e1 of {names[i]} ({pos})")
        ax.set_ylabel(f"e2 of {names[i]} ({vel})")
        ax.set_title(f"{names[i]}: phase plane (dotted: e2 = -+beta)", fontsize=10)
    fig.tight_layout()
    return fig  # type: ignore[no-any-return]

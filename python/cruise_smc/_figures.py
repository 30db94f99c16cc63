"""The conventions every figure of the package follows (tests/repo/test_figures.py checks them).

Every axis has a label with its unit in parentheses, ``x1 (rad)`` (``(-)`` for a
dimensionless quantity), every Axes a title, and legends sit outside the data (right of the
Axes), so they never cover a curve. Units are axis units (per unit inertia: ``u`` and
``alpha`` in rad/s²) unless a figure is about a physical plant (torques in N m).
"""

from __future__ import annotations

import textwrap
from typing import Any

#: Units of the inputs of a sweep (:data:`cruise_smc.batch.INPUT_NAMES`), axis units.
INPUT_UNITS = {
    "x1": "rad",
    "x2": "rad/s",
    "b": "1/s",
    "alpha": "rad/s²",
    "beta": "rad/s",
    "d": "rad/s²",
    "target": "rad",
}


def input_label(name: str) -> str:
    """``name (unit)`` for a sweep input (``(-)`` for an input of no known unit)."""
    return f"{name} ({INPUT_UNITS.get(name, '-')})"


def legend_outside(ax: Any, **kwargs: Any) -> Any:
    """A legend to the right of ``ax``, outside the plotted data; returns it."""
    kwargs.setdefault("fontsize", 8)
    return ax.legend(loc="upper left", bbox_to_anchor=(1.02, 1.0), borderaxespad=0.0, **kwargs)


def plot_map(m: Any, ax: Any = None) -> Any:
    """Draw the robustness map ``m`` (:meth:`cruise_smc.montecarlo.RobustnessMap.plot`)."""
    import matplotlib.pyplot as plt

    fig = None
    if ax is None:
        fig, ax = plt.subplots(figsize=(7, 4))
    # Long metric descriptions (a conditional sweep's) wrap rather than run off the axes.
    what = textwrap.fill(f"fraction {m.metric} (-)", 44)
    if m.y is None or m.y_edges is None:
        mid = 0.5 * (m.x_edges[1:] + m.x_edges[:-1])
        ax.plot(mid, m.fraction, "o-", label="fraction per bin")
        ax.fill_between(mid, m.low, m.high, alpha=0.3, label="confidence interval")
        ax.set_xlabel(input_label(m.x))
        ax.set_ylabel(what)
        ax.set_ylim(-0.02, 1.02)
        ax.set_title(textwrap.fill(f"fraction {m.metric} per bin of {m.x}", 48))
        legend_outside(ax)
    else:
        im = ax.pcolormesh(m.x_edges, m.y_edges, m.fraction, vmin=0, vmax=1)
        ax.figure.colorbar(im, ax=ax, label=what)
        ax.set_xlabel(input_label(m.x))
        ax.set_ylabel(input_label(m.y))
        ax.set_title(textwrap.fill(f"fraction {m.metric} per bin of ({m.x}, {m.y})", 48))
    if fig is not None:  # a figure of its own: make room for the legend
        fig.tight_layout()
    return ax

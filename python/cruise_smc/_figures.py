"""The conventions every figure of the package follows (tests/repo/test_figures.py checks them).

Every axis has a label with its unit in parentheses, ``x1 (rad)`` (``(-)`` for a
dimensionless quantity), every Axes a title, and legends sit outside the data (right of the
Axes), so they never cover a curve. Units are axis units (per unit inertia: ``u`` and
``alpha`` in rad/s²) unless a figure is about a physical plant (torques in N m).
"""

from __future__ import annotations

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

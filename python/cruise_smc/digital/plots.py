"""Figures of a digital run (regulation, tracking); they need matplotlib."""

from __future__ import annotations

from typing import TYPE_CHECKING

from .simulation import DigitalTrajectory

if TYPE_CHECKING:
    from matplotlib.figure import Figure


def plot_regulation(tr: DigitalTrajectory) -> Figure:
    """Figures 9-10 analogue: angle (rad), held control (rad/s²) and phase plane with the
    estimate, against t (s); a new matplotlib figure with three axes."""
    import matplotlib.pyplot as plt

    from .._figures import legend_outside

    fig, (a1, a2, a3) = plt.subplots(1, 3, figsize=(14, 3.8))
    a1.plot(tr.t, tr.x[:, 0], label="x1 (true)")
    a1.plot(tr.t, tr.y, lw=0.8, ls="--", label="y (measured)")
    a1.set(xlabel="t (s)", ylabel="angle (rad)", title="angle")
    legend_outside(a1)
    a2.step(tr.t, tr.u, where="post", lw=0.6)
    a2.set(xlabel="t (s)", ylabel="u (rad/s²)", title="held control (axis units)")
    a3.plot(tr.x[:, 0], tr.x[:, 1], lw=0.8, label="true")
    a3.plot(tr.estimate[:, 0], tr.estimate[:, 1], lw=0.6, alpha=0.7, label="estimate")
    a3.set(xlabel="x1 (rad)", ylabel="x2 (rad/s)", title="phase plane")
    legend_outside(a3)
    fig.tight_layout()
    return fig


def plot_tracking(tr: DigitalTrajectory) -> Figure:
    """Figure 11 analogue: angle and reference (rad), control (rad/s²), error ``xd - x1``
    (rad), against t (s); a new matplotlib figure with three axes."""
    import matplotlib.pyplot as plt

    from .._figures import legend_outside

    fig, (a1, a2, a3) = plt.subplots(1, 3, figsize=(14, 3.8))
    xd = tr.reference[:-1, 0]
    a1.plot(tr.t, tr.x[:, 0], label="x1")
    a1.plot(tr.t, xd, ls="--", label="xd")
    a1.set(xlabel="t (s)", ylabel="angle (rad)", title="angle and reference")
    legend_outside(a1)
    a2.step(tr.t, tr.u, where="post", lw=0.6)
    a2.set(xlabel="t (s)", ylabel="u (rad/s²)", title="held control (axis units)")
    a3.plot(tr.t, xd - tr.x[:, 0], lw=0.8)
    a3.set(xlabel="t (s)", ylabel="xd - x1 (rad)", title="tracking error")
    fig.tight_layout()
    return fig

"""Fig. 8: the phase plane of the torsional plant."""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

import numpy as np

from .._figures import legend_outside
from ..basin import Basin, classify
from ..trajectory import simulate
from .base import Block, FigureRef, Settings, StepResult, Table, _pyplot, _save, fmt, torsional_axis

if TYPE_CHECKING:
    pass


# -- Fig. 8: phase plane from ten starts --------------------------------------------------
FIG8_STARTS = tuple((x1, x2) for x2 in (-1.5, 1.5) for x1 in (-2.0, -1.0, 0.0, 1.0, 2.0))


def step_phase_plane(settings: Settings) -> StepResult:
    """Fig. 8: trajectories from x(0) in {-2..2} x {-1.5, 1.5} over [0, 5] s."""
    plt = _pyplot()
    axis = torsional_axis()
    t_end = 5.0
    rows: list[dict[str, Any]] = []
    fig, ax = plt.subplots(figsize=(7, 5))
    t = np.linspace(0.0, t_end, settings.dense)
    labels = classify(axis, [s[0] for s in FIG8_STARTS], [s[1] for s in FIG8_STARTS])
    for x0, label in zip(FIG8_STARTS, labels, strict=True):
        tr = simulate(axis, x0, t_end)
        x = tr.sample(t)
        ax.plot(x[:, 0], x[:, 1], lw=1)
        ax.plot(*x0, "ko", ms=3)
        rows.append(
            {
                "x0": list(x0),
                "basin": Basin(int(label)).name,
                "time_to_cruise": tr.time_to_cruise,
                "cruise_duration": tr.cruise_duration,
                "arrival_time": tr.arrival_time,
                "switches": tr.n_switches,
            }
        )
    beta = axis.beta
    line = {"color": "0.6", "lw": 4, "zorder": 0}
    ax.plot([0, 3], [-beta, -beta], **line, label="sliding lines x2 = -+beta")
    ax.plot([-3, 0], [beta, beta], **line)
    ax.plot([0, 0], [-beta, beta], "k:", lw=1, zorder=0, label="Sigma00")
    ax.set_xlabel("x1 (rad)")
    ax.set_ylabel("x2 (rad/s)")
    ax.set_title("Fig. 8: phase plane, ten initial conditions, t in [0, 5] s")
    legend_outside(ax)
    fig.tight_layout()
    fig8 = _save(fig, settings, "fig8_phase_plane.png")
    table = Table(
        ("x(0)", "basin", "time to cruise (s)", "cruise (s)", "arrival (s)", "switches"),
        tuple(
            (
                f"({fmt(r['x0'][0])}, {fmt(r['x0'][1])})",
                r["basin"],
                fmt(r["time_to_cruise"]),
                fmt(r["cruise_duration"]),
                fmt(r["arrival_time"]),
                fmt(r["switches"]),
            )
            for r in rows
        ),
    )
    slid = sum(1 for r in rows if math.isfinite(r["time_to_cruise"]))
    numbers = {"t_end": t_end, "runs": rows, "runs_with_cruise": slid}
    blocks: tuple[Block, ...] = (
        f"{slid} of the {len(rows)} starts reach a sliding line and cruise at |x2| = beta "
        "(the horizontal segments); every trajectory ends in the oscillation around the "
        "origin. '-' marks outcomes that do not happen (starts in T never cruise).",
        table,
        FigureRef(fig8, "Fig. 8: phase-plane trajectories with the sliding lines."),
    )
    summary = (f"{slid}/{len(rows)} starts cruise; all arrive at the x2-axis",)
    return StepResult("phase_plane", "Fig. 8: phase plane (Example 9)", numbers, blocks, summary)

"""Fig. 2(b): the basins, mapped and estimated by Monte Carlo."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np

from ..basin import Basin, area_fractions, basin_map
from ..montecarlo import Uniform, monte_carlo
from .base import (
    Block,
    FigureRef,
    Settings,
    StepResult,
    Table,
    _pyplot,
    _save,
    fmt,
    fmt_ci,
    torsional_axis,
)

if TYPE_CHECKING:
    pass


# -- Fig. 2(b): basins -------------------------------------------------------------------
BASIN_BOX = ((-3.0, 3.0), (-3.0, 3.0))


def step_basins(settings: Settings) -> StepResult:
    """Fig. 2(b) basin map, exact area fractions and Monte Carlo fractions with CIs."""
    plt = _pyplot()
    axis = torsional_axis()
    (x_lo, x_hi), (y_lo, y_hi) = BASIN_BOX
    n = settings.basin_grid
    gx, gy = np.linspace(x_lo, x_hi, n), np.linspace(y_lo, y_hi, n)
    sim = basin_map(axis, gx, gy)
    ana = basin_map(axis, gx, gy, method="analytic")
    mismatches = int(np.count_nonzero(sim.labels != ana.labels))
    fig, ax = plt.subplots(figsize=(7, 5))
    sim.plot(ax)
    fig.tight_layout()
    fig2 = _save(fig, settings, "fig2b_basins.png")

    exact = area_fractions(axis, BASIN_BOX[0], BASIN_BOX[1])
    spec = {
        "x1": Uniform(x_lo, x_hi),
        "x2": Uniform(y_lo, y_hi),
        "b": axis.b,
        "alpha": axis.alpha,
        "beta": axis.beta,
    }
    mc = monte_carlo(
        spec, settings.mc_samples, seed=settings.seed, stop_at_arrival=True, progress=False
    )
    if mc.outcomes.interrupted:  # Ctrl-C: a partial sweep is not this step's result
        raise KeyboardInterrupt
    fr = mc.basin_fractions()
    grid = sim.fractions()
    numbers: dict[str, Any] = {
        "box": [list(BASIN_BOX[0]), list(BASIN_BOX[1])],
        "grid": n,
        "grid_mismatches": mismatches,
        "mc_samples": settings.mc_samples,
        "seed": settings.seed,
        "confidence": 0.95,
    }
    rows = []
    for basin in Basin:
        p = fr[basin]
        key = basin.name.lower()
        numbers[f"exact_{key}"] = exact[basin]
        numbers[f"grid_{key}"] = grid[basin]
        numbers[f"mc_{key}"] = p.estimate
        numbers[f"mc_{key}_low"] = p.low
        numbers[f"mc_{key}_high"] = p.high
        numbers[f"mc_{key}_covers_exact"] = bool(p.low <= exact[basin] <= p.high)
        rows.append(
            (
                basin.name,
                fmt(exact[basin]),
                fmt(grid[basin]),
                fmt_ci(p.estimate, p.low, p.high),
                fmt(numbers[f"mc_{key}_covers_exact"]),
            )
        )
    covered = sum(bool(numbers[f"mc_{b.name.lower()}_covers_exact"]) for b in Basin)
    blocks: tuple[Block, ...] = (
        f"Box x1 in [{fmt(x_lo)}, {fmt(x_hi)}] rad, x2 in [{fmt(y_lo)}, {fmt(y_hi)}] rad/s, "
        f"torsional parameters. The map classifies a {n} x {n} grid by exact simulation; the "
        f"analytic gamma formulas (paper eqs. 20-23) give the same label at "
        f"{n * n - mismatches} of the {n * n} points ({mismatches} differ). The exact area "
        "fraction integrates the interval each basin occupies at every velocity (the boundary "
        "curves solved for x1); the Monte Carlo estimate draws "
        f"{settings.mc_samples} uniform starts (seed {settings.seed}) with 95% Wilson "
        f"intervals, which cover the exact value for {covered} of the 3 basins.",
        Table(
            (
                "basin",
                "exact area fraction",
                "grid fraction",
                "Monte Carlo [95% CI]",
                "CI covers exact",
            ),
            tuple(rows),
        ),
        FigureRef(
            fig2,
            "Fig. 2(b): basins Gamma_r (blue), Gamma_l (orange), T (grey) with the "
            "boundary curves gamma1+-, gamma2+- and the sliding lines.",
        ),
    )
    summary = (
        "basins in [-3,3]²: Gamma_r "
        + fmt_ci(fr[Basin.GAMMA_R].estimate, fr[Basin.GAMMA_R].low, fr[Basin.GAMMA_R].high)
        + f" (exact {exact[Basin.GAMMA_R]:.4f}), T "
        + fmt_ci(fr[Basin.T].estimate, fr[Basin.T].low, fr[Basin.T].high)
        + f" (exact {exact[Basin.T]:.4f})",
    )
    return StepResult("basins", "Fig. 2(b): basins of attraction", numbers, blocks, summary)

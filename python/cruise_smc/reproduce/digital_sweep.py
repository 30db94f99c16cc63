"""The digital sweeps: the period law and Coulomb friction."""

from __future__ import annotations

import itertools
import math
from typing import TYPE_CHECKING, Any

import numpy as np

from .. import digital as dg
from .._figures import legend_outside
from ..axis import Axis
from ..digital import sampled_law
from ..montecarlo import Uniform
from .base import (
    Block,
    FigureRef,
    FloatArray,
    Settings,
    StepResult,
    Table,
    _pyplot,
    _save,
    _stop_if_interrupted,
    fmt,
    torsional_axis,
)

if TYPE_CHECKING:
    pass


#: Period range of the digital sweeps (s).
SWEEP_PERIODS = (5e-4, 8e-3)
#: Coulomb friction range of the defects sweep (axis units, like alpha).
SWEEP_COULOMB = (0.0, 0.2)
#: Horizon of every sweep run (s); the bounds are taken over its second half.
SWEEP_HORIZON = 10.0


def digital_sweep_specs(axis: Axis) -> tuple[dict[str, Any], dict[str, Any]]:
    """The two sweeps: the h-law (ideal measurement, no friction, period uniform) and the
    defects (Example 10 setup, period and Coulomb friction uniform)."""
    base: dict[str, Any] = {
        "x1": 0.5,
        "x2": 1.5,
        "b": axis.b,
        "alpha": axis.alpha,
        "beta": axis.beta,
    }
    law = dict(base, period=Uniform(*SWEEP_PERIODS), observer="ideal")
    defects = dict(
        base,
        period=Uniform(*SWEEP_PERIODS),
        coulomb=Uniform(*SWEEP_COULOMB),
        observer="discrete",
        counts_per_rev=float(dg.ECP_COUNTS),
    )
    return law, defects


def loglog_slope(x: FloatArray, y: FloatArray) -> float:
    """Least-squares slope of ``ln y`` against ``ln x``."""
    return float(np.polyfit(np.log(x), np.log(y), 1)[0])


def _digital_sweep_figure(
    settings: Settings, axis: Axis, law: dg.DigitalSweep, dfc: dg.DigitalSweep
) -> str:
    """The figure of both sweeps: the ultimate bounds against the period, with the law."""
    plt = _pyplot()
    h, hd, fc = law.inputs["period"], dfc.inputs["period"], dfc.inputs["coulomb"]
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(13, 4))
    hh = np.linspace(*SWEEP_PERIODS, 100)
    for a, key, y_law, ylabel in (
        (a1, "position_bound", 0.75 * axis.alpha * hh / axis.b, "ultimate |x1| (rad)"),
        (a2, "velocity_bound", axis.alpha * np.sqrt(1.5 * hh / axis.b), "ultimate |x2| (rad/s)"),
    ):
        a.loglog(h * 1e3, law.metrics[key], "k.", ms=3, label="ideal measurement, Fc = 0")
        sc = a.scatter(
            hd * 1e3, dfc.metrics[key], c=fc, s=6, cmap="viridis", label="observer, 16000 counts"
        )
        a.loglog(hh * 1e3, y_law, "r-", lw=1, label="law")
        a.set_xticks([0.5, 1, 2, 4, 8], ["0.5", "1", "2", "4", "8"])
        a.xaxis.set_minor_formatter(plt.NullFormatter())
        a.set_xlabel("period h (ms)")
        a.set_ylabel(ylabel)
    legend_outside(a1, fontsize=7)
    fig.colorbar(sc, ax=a2, label="Coulomb friction Fc (rad/s²)")
    a1.set_title("(a) position bound, window [5, 10] s")
    a2.set_title("(b) velocity bound, window [5, 10] s")
    fig.tight_layout()
    return _save(fig, settings, "digital_sweep.png")


def step_digital_sweep(settings: Settings) -> StepResult:
    """Ultimate errors against the period and Coulomb friction (dg.monte_carlo, LHS)."""
    axis = torsional_axis()
    n = settings.digital_sweep_samples
    spec_law, spec_def = digital_sweep_specs(axis)
    opts: dict[str, Any] = {"seed": settings.seed, "t_end": SWEEP_HORIZON, "method": "lhs"}
    law = dg.monte_carlo(spec_law, n, **opts)
    _stop_if_interrupted()
    dfc = dg.monte_carlo(spec_def, n, **opts)
    _stop_if_interrupted()
    h = law.inputs["period"]
    pos, vel = law.metrics["position_bound"], law.metrics["velocity_bound"]
    pred = [sampled_law(axis, float(p)) for p in h]
    r_pos = pos / np.array([p["position"] for p in pred])
    r_vel = vel / np.array([p["velocity"] for p in pred])
    hd, fc = dfc.inputs["period"], dfc.inputs["coulomb"]
    pred_d = [sampled_law(axis, float(p)) for p in hd]
    rd_vel = dfc.metrics["velocity_bound"] / np.array([p["velocity"] for p in pred_d])
    rd_pos = dfc.metrics["position_bound"] / np.array([p["position"] for p in pred_d])
    # Sample-rate chattering: the relay changes sign at (nearly) every sample.
    fast = dfc.metrics["switching_frequency"] > 0.5 / hd
    edges = np.linspace(*SWEEP_COULOMB, 5)
    bins: list[dict[str, Any]] = []
    for lo, hi in itertools.pairwise(edges):
        sel = (fc >= lo) & (fc < hi) if hi < edges[-1] else (fc >= lo) & (fc <= hi)
        bins.append(
            {
                "coulomb": [float(lo), float(hi)],
                "runs": int(np.count_nonzero(sel)),
                "median_position_over_law": float(np.median(rd_pos[sel])),
                "median_velocity_over_law": float(np.median(rd_vel[sel])),
                "median_abs_final_e1": float(np.median(np.abs(dfc.metrics["final_e1"][sel]))),
                "sample_rate_fraction": float(np.mean(fast[sel])),
            }
        )

    figs = _digital_sweep_figure(settings, axis, law, dfc)

    numbers: dict[str, Any] = {
        "runs": n,
        "seed": settings.seed,
        "method": "lhs",
        "t_end": SWEEP_HORIZON,
        "period_range": list(SWEEP_PERIODS),
        "coulomb_range": list(SWEEP_COULOMB),
        "law_valid": int(np.count_nonzero(law.valid)),
        "defects_valid": int(np.count_nonzero(dfc.valid)),
        "position_exponent": loglog_slope(h, pos),
        "velocity_exponent": loglog_slope(h, vel),
        "position_over_law": [float(v) for v in np.quantile(r_pos, (0.05, 0.5, 0.95))],
        "velocity_over_law": [float(v) for v in np.quantile(r_vel, (0.05, 0.5, 0.95))],
        "min_window_ratio": float(
            min(np.min(law.metrics["position_ratio"]), np.min(law.metrics["velocity_ratio"]))
        ),
        "coulomb_bins": bins,
        "sample_rate_runs": int(np.count_nonzero(fast)),
        "sample_rate_velocity_over_half_alpha_h": float(
            np.median(dfc.metrics["velocity_bound"][fast] / (0.5 * axis.alpha * hd[fast]))
        )
        if fast.any()
        else math.nan,
        "sample_rate_position_over_half_quantum": float(
            np.median(dfc.metrics["position_bound"][fast] / (math.pi / dg.ECP_COUNTS))
        )
        if fast.any()
        else math.nan,
    }
    nb = numbers
    q = nb["position_over_law"], nb["velocity_over_law"]
    blocks: tuple[Block, ...] = (
        f"Two Latin-hypercube sweeps of {n} runs each through cruise_smc.digital.monte_carlo "
        f"(seed {settings.seed}), torsional axis from (0.5, 1.5) over [0, {fmt(SWEEP_HORIZON)}] "
        f"s, bounds over [{fmt(SWEEP_HORIZON / 2)}, {fmt(SWEEP_HORIZON)}] s. (1) The h-law: "
        f"ideal measurement, no friction, h uniform in [{fmt(SWEEP_PERIODS[0] * 1e3)}, "
        f"{fmt(SWEEP_PERIODS[1] * 1e3)}] ms. Fitted log-log exponents: position "
        f"{fmt(nb['position_exponent'])} (law 1), velocity {fmt(nb['velocity_exponent'])} "
        f"(law 1/2); measured/law 5%, 50%, 95% quantiles: position "
        f"{', '.join(fmt(v) for v in q[0])}, velocity {', '.join(fmt(v) for v in q[1])}; "
        f"smallest window ratio {fmt(nb['min_window_ratio'])}. (2) The defects: the Example 10 "
        f"setup (observer, {dg.ECP_COUNTS} counts) with h as above and Coulomb friction Fc "
        f"uniform in [{fmt(SWEEP_COULOMB[0])}, {fmt(SWEEP_COULOMB[1])}] (axis units; alpha = "
        f"{fmt(axis.alpha)}). Two regimes appear. Either the position relay's limit cycle "
        "(bounds of the order of the law; friction removes energy in every half cycle), or "
        "sample-rate chattering: once the angle is caught in the zero count |x1| < q/2 the "
        "measurement is y = 0, sgn(y) = 0, and the law becomes u = -alpha sign(speed "
        "estimate), a relay on the speed that switches at (nearly) every sample with |x2| "
        "about alpha h/2 (measured median |x2|/(alpha h/2) = "
        f"{fmt(nb['sample_rate_velocity_over_half_alpha_h'])} "
        f"over the {nb['sample_rate_runs']} runs with switching frequency > 1/(2h), and median "
        f"|x1|/(q/2) = {fmt(nb['sample_rate_position_over_half_quantum'])}). By friction "
        "ranges, with the fraction of runs captured:",
        Table(
            (
                "Fc range",
                "runs",
                "median |x1| bound / law",
                "median |x2| bound / law",
                "median |x1(10)| (rad)",
                "fraction at sample-rate chattering",
            ),
            tuple(
                (
                    f"[{fmt(b['coulomb'][0])}, {fmt(b['coulomb'][1])}]",
                    fmt(b["runs"]),
                    fmt(b["median_position_over_law"]),
                    fmt(b["median_velocity_over_law"]),
                    fmt(b["median_abs_final_e1"]),
                    fmt(b["sample_rate_fraction"]),
                )
                for b in bins
            ),
        ),
        FigureRef(
            figs,
            "Ultimate bounds against the period: ideal measurement without friction (black), "
            "the Example 10 setup coloured by Coulomb friction, and the law (red).",
        ),
    )
    summary = (
        f"digital sweeps ({n} + {n} runs): exponents position {fmt(nb['position_exponent'])}, "
        f"velocity {fmt(nb['velocity_exponent'])} (law 1, 1/2); median |x2|/law "
        + ", ".join(fmt(b["median_velocity_over_law"]) for b in bins)
        + " over the Fc bins; sample-rate chattering in "
        + ", ".join(fmt(b["sample_rate_fraction"]) for b in bins),
    )
    return StepResult(
        "digital_sweep",
        "Digital sweeps: ultimate bounds vs period and Coulomb friction",
        numbers,
        blocks,
        summary,
    )

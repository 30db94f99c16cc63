"""Example 11: tracking cos(t) with the exact engine."""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

import numpy as np

from .._figures import legend_outside
from ..reference import Reference
from ..trajectory import Trajectory, simulate
from .base import (
    INERTIA,
    Block,
    FigureRef,
    FloatArray,
    Settings,
    StepResult,
    Table,
    _pyplot,
    _save,
    fmt,
    torsional_axis,
)

if TYPE_CHECKING:
    pass


# -- Example 11 (continuous): tracking cos(t) ---------------------------------------------
def switch_growth_rate(switch_times: FloatArray) -> float:
    """Least-squares slope of ``ln k`` against the time of the k-th switch over the second half
    of the switches: the oscillation has ~exp(b t / 3) switches up to time t (SPEC §4)."""
    k = np.arange(1, switch_times.size + 1, dtype=np.float64)
    half = switch_times.size // 2
    if switch_times.size - half < 2:
        return math.nan
    slope = np.polyfit(switch_times[half:], np.log(k[half:]), 1)[0]
    return float(slope)


def step_tracking(settings: Settings) -> StepResult:
    """Example 11 with the exact continuous engine: xd = cos t from x(0) = (0, 0)."""
    plt = _pyplot()
    axis = torsional_axis()
    t_end, tol = 20.0, 1e-9
    ref = Reference.cosine()
    tr: Trajectory = simulate(axis, (0.0, 0.0), t_end, target=ref, settle_tol=tol)
    t_stop = float(tr.t[-1])
    switches = tr.t[tr.kind == "switch"]
    rate = switch_growth_rate(switches)
    # Events the oscillation would need to reach t_end, from the exp(b t/3) law.
    extrapolated = (
        tr.n_switches * math.exp(axis.b * (t_end - t_stop) / 3.0)
        if tr.status == "settled"
        else float(tr.n_switches)
    )
    t = np.linspace(0.0, t_stop, settings.dense)
    x = tr.sample(t)
    xd = np.cos(t)
    u = tr.control(t) * INERTIA
    tt = np.linspace(0.0, t_end, settings.dense)
    fig, axs = plt.subplots(3, 1, figsize=(7, 8), sharex=True)
    axs[0].plot(tt, np.cos(tt), "k--", lw=1, label="reference xd = cos t")
    axs[0].plot(t, x[:, 0], label="x1")
    axs[0].set_ylabel("angle (rad)")
    axs[0].set_title("(a) angle and reference")
    legend_outside(axs[0])
    axs[1].plot(t, u, lw=0.5)
    axs[1].set_ylabel("u (N m)")
    axs[1].set_title("(b) control torque")
    axs[2].plot(t, xd - x[:, 0])
    axs[2].set_ylabel("xd - x1 (rad)")
    axs[2].set_xlabel("t (s)")
    axs[2].set_title("(c) tracking error")
    for a in axs:
        a.axvline(t_stop, color="r", lw=0.8, ls=":")
    axs[2].text(
        t_stop,
        0.5,
        f"  settled: |e1| <= {tol:g} from here on",
        color="r",
        fontsize=8,
        transform=axs[2].get_xaxis_transform(),
    )
    fig.tight_layout()
    fig11 = _save(fig, settings, "fig11_tracking.png")
    s = tr.summary()
    numbers: dict[str, Any] = {
        "t_end": t_end,
        "settle_tol": tol,
        "status": tr.status,
        "t_stop": t_stop,
        "events": s["events"],
        "switches": s["n_switches"],
        "time_to_cruise": s["time_to_cruise"],
        "cruise_duration": s["cruise_duration"],
        "arrival_time": s["arrival_time"],
        "switch_growth_rate": rate,
        "b_over_3": axis.b / 3.0,
        "events_to_t_end_estimate": extrapolated,
    }
    n = numbers
    blocks: tuple[Block, ...] = (
        "Tracking xd(t) = cos(t) (Corollary 7) from rest at x = (0, 0) with the exact engine "
        "on the error system. The oscillation around the reference has ~exp(b t/3) switches up "
        f"to time t (SPEC §4): reaching t = {fmt(t_end)} s would need about "
        f"{n['events_to_t_end_estimate']:.3g} switches, so the run stops at the certified "
        f"settling instant for |xd - x1| <= {fmt(tol)} rad (settle_tol; status "
        f"'{n['status']}' at t = {fmt(t_stop)} s after {n['events']} events). From then on the "
        "error stays below the tolerance for ever (V_d decreases), so the plot shows the "
        "reference alone after the dotted line.",
        Table(
            ("quantity", "value"),
            (
                ("time to reach the cruise speed (s)", fmt(n["time_to_cruise"])),
                ("cruise duration (s)", fmt(n["cruise_duration"])),
                ("arrival at the reference (Sigma00 of the error) (s)", fmt(n["arrival_time"])),
                (f"certified settle time, tol {fmt(tol)} rad (s)", fmt(t_stop)),
                ("switches until settled", fmt(n["switches"])),
                ("fitted growth rate of the switch count (1/s)", fmt(rate)),
                ("b/3 (1/s)", fmt(n["b_over_3"])),
            ),
        ),
        FigureRef(
            fig11,
            "Fig. 11 (continuous engine): (a) angle and reference, (b) control "
            "torque, (c) error xd - x1.",
        ),
    )
    summary = (
        f"tracking cos t: arrival {fmt(n['arrival_time'])} s, settled (tol {fmt(tol)}) at "
        f"{fmt(t_stop)} s after {n['switches']} switches; switch growth {fmt(rate)}/s vs "
        f"b/3 = {fmt(n['b_over_3'])}/s",
    )
    return StepResult(
        "tracking", "Example 11: tracking cos(t), exact continuous engine", numbers, blocks, summary
    )

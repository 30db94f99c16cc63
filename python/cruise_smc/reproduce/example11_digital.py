"""Example 11 on the digital loop: tracking (Fig. 11)."""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

import numpy as np

from .. import digital as dg
from ..reference import Reference
from ..trajectory import simulate
from .base import Block, FigureRef, Settings, StepResult, Table, _save, fmt, torsional_axis
from .example10 import _metric_numbers, _torque_axes

if TYPE_CHECKING:
    pass


def step_example11_digital(settings: Settings) -> StepResult:
    """Example 11 with the digital implementation: tracking cos(t) over the whole [0, 20] s."""
    axis = torsional_axis()
    t_end, tol = 20.0, 1e-9
    tr = dg.example11()
    m = tr.metrics()
    e1 = tr.x[:, 0] - tr.reference[:-1, 0]
    # From this sample on, |xd - x1| stays within the ultimate bound (at the samples).
    outside = np.flatnonzero(np.abs(e1) > m.position_bound)
    t_within = float(tr.t[outside[-1] + 1]) if outside.size else 0.0
    # The continuous run of the same example needs the certified settling stop (step
    # "tracking"): its oscillation has ~exp(b t/3) switches up to t.
    cont = simulate(axis, (0.0, 0.0), t_end, target=Reference.cosine(), settle_tol=tol)
    t_stop = float(cont.t[-1])
    extrapolated = cont.n_switches * math.exp(axis.b * (t_end - t_stop) / 3.0)

    fig = dg.plot_tracking(tr)
    a1, a2, a3 = fig.axes
    a1.set_title("(a) angle x1 and reference xd = cos t")
    _torque_axes(a2)
    a2.set_title("(b) control torque J u (held)")
    a3.set_title("(c) error xd - x1")
    for a in (a1, a2, a3):
        a.axvline(t_stop, color="r", lw=0.8, ls=":")
    a3.text(
        t_stop,
        0.9,
        " continuous run stops here (settle_tol)",
        color="r",
        fontsize=7,
        transform=a3.get_xaxis_transform(),
    )
    fig.tight_layout()
    fig11 = _save(fig, settings, "fig11_digital_tracking.png")
    numbers: dict[str, Any] = {
        "t_end": t_end,
        "period": tr.settings.period,
        "counts_per_rev": tr.settings.counts_per_rev,
        "observer": tr.settings.observer,
        "samples": len(tr),
        "digital": _metric_numbers(m),
        "time_within_ultimate": t_within,
        "continuous_status": cont.status,
        "continuous_settle_tol": tol,
        "continuous_t_stop": t_stop,
        "continuous_switches": cont.n_switches,
        "continuous_switches_to_t_end_estimate": extrapolated,
    }
    n, d = numbers, numbers["digital"]
    blocks: tuple[Block, ...] = (
        f"Example 11 with the digital implementation (h = {fmt(n['period'] * 1e3)} ms, "
        f"{n['counts_per_rev']} counts, the observer of Example 10; xd, xd', xd'' evaluated at "
        f"the samples): the run covers the whole [0, {fmt(t_end)}] s in {n['samples']} samples "
        f"and {d['n_switches']} relay sign changes. There is no event blow-up: the relay can "
        "switch at most once per period, so the chattering is a limit cycle of bounded "
        "frequency instead of the continuous oscillation's accumulating switches. The exact "
        f"continuous run (step 'tracking') must stop at its certified settling instant "
        f"t = {fmt(t_stop)} s for |xd - x1| <= {fmt(tol)} rad after {cont.n_switches} switches; "
        f"reaching {fmt(t_end)} s would need about {extrapolated:.3g} (the ~exp(b t/3) law).",
        Table(
            ("quantity", "value"),
            (
                ("samples in [0, 20] s", fmt(n["samples"])),
                (
                    f"time to the cruise band {fmt(0.1)} beta (s)",
                    fmt(d["time_to_cruise"]),
                ),
                (
                    "cruise-speed error RMS, max (rad/s)",
                    f"{fmt(d['cruise_rms'])}, {fmt(d['cruise_max'])}",
                ),
                (
                    "error within the ultimate bound for good, from (s)",
                    fmt(n["time_within_ultimate"]),
                ),
                (
                    "ultimate |xd - x1| over [10, 20] s, at the samples (rad); window ratio",
                    f"{fmt(d['position_bound'])}; {fmt(d['position_ratio'])}",
                ),
                (
                    "ultimate |xd' - x2| over [10, 20] s (rad/s); window ratio",
                    f"{fmt(d['velocity_bound'])}; {fmt(d['velocity_ratio'])}",
                ),
                ("switching frequency over [10, 20] s (Hz)", fmt(d["switching_frequency"])),
                ("error xd(20) - x1(20) (rad)", fmt(-d["final_e1"])),
                (
                    f"continuous exact run: settle time for tol {fmt(tol)} rad (s)",
                    fmt(t_stop),
                ),
            ),
        ),
        FigureRef(
            fig11,
            "Fig. 11 (digital implementation): (a) angle and reference cos t, (b) held "
            "control, (c) error xd - x1 over [0, 20] s; the dotted line marks where the "
            "continuous run stops.",
        ),
    )
    summary = (
        f"digital tracking cos t over [0, {fmt(t_end)}] s: {n['samples']} samples, "
        f"{d['n_switches']} switches, ultimate |e1| {fmt(d['position_bound'])} rad at "
        f"{fmt(d['switching_frequency'])} Hz (continuous stops at {fmt(t_stop)} s)",
    )
    return StepResult(
        "example11_digital",
        "Example 11: tracking cos(t), digital implementation (Fig. 11)",
        numbers,
        blocks,
        summary,
    )

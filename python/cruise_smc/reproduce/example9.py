"""Example 9: the torsional plant (Fig. 7)."""

from __future__ import annotations

from typing import Any

import numpy as np

from .._figures import legend_outside
from ..trajectory import simulate
from .base import (
    DAMPING,
    INERTIA,
    TORQUE,
    Block,
    FigureRef,
    Settings,
    StepResult,
    Table,
    _pyplot,
    _save,
    fmt,
    torsional_axis,
)


# -- Example 9: the torsional plant (Fig. 7) ------------------------------------------------
def step_example9(settings: Settings) -> StepResult:
    """Example 9: x(0) = (0.5, 1.5), t in [0, 5]; Fig. 7 (angle, control torque, V)."""
    plt = _pyplot()
    axis = torsional_axis()
    x0, t_end, tol = (0.5, 1.5), 5.0, 1e-3
    tr = simulate(axis, x0, t_end)
    settled = simulate(axis, x0, settle_tol=tol)
    t = np.linspace(0.0, t_end, settings.dense)
    x = tr.sample(t)
    u = tr.control(t) * INERTIA  # applied torque, N m
    v = tr.lyapunov(t)
    crossing = tr.kind == "switch"
    tc, vc = tr.t[crossing], tr.lyapunov(tr.t[crossing])
    # V never increases: the largest step up on the dense grid is rounding only.
    v_rise = float(np.max(np.diff(v))) if v.size > 1 else 0.0

    fig, axs = plt.subplots(3, 1, figsize=(7, 8), sharex=True)
    axs[0].plot(t, x[:, 0])
    axs[0].axhline(0.0, color="k", lw=0.5)
    axs[0].set_ylabel("x1 (rad)")
    axs[0].set_title("(a) angular position")
    axs[1].plot(t, u, lw=0.8)
    axs[1].set_ylabel("u (N m)")
    axs[1].set_title("(b) control torque")
    axs[2].plot(t, v, label="V(t)")
    axs[2].plot(tc, vc, "o", ms=3, label="at the crossings of the x2-axis")
    axs[2].set_ylabel("V (rad²/s²)")
    axs[2].set_xlabel("t (s)")
    axs[2].set_title("(c) Lyapunov function V = x2²/2 + alpha |x1| (axis units)")
    legend_outside(axs[2])
    fig.tight_layout()
    fig7 = _save(fig, settings, "fig7_torsional.png")

    s = tr.summary()
    t_g = axis.time_to_speed(x0[1], axis.beta)
    numbers: dict[str, Any] = {
        "b": axis.b,
        "alpha": axis.alpha,
        "beta": axis.beta,
        "x0": list(x0),
        "t_end": t_end,
        "events": s["events"],
        "switches": s["n_switches"],
        "time_to_cruise": s["time_to_cruise"],
        # From (0.5, 1.5) (x1 > 0, sigma > 0) the state crosses G and slides on x2 = -beta.
        "time_to_cruise_closed_form": axis.time_to_speed(x0[1], -axis.beta),
        "time_to_g_remark2": t_g,
        "x2_at_time_to_g": float(tr.sample(t_g)[1]),
        "cruise_duration": s["cruise_duration"],
        "arrival_time": s["arrival_time"],
        "x_final": list(s["x_final"]),
        "settle_tol": tol,
        "settle_time": float(settled.t[-1]),
        "settle_events": len(settled),
        "settle_switches": settled.n_switches,
        "v_at_crossings": [float(a) for a in vc[:6]],
        "v_crossings_decreasing": bool(np.all(np.diff(vc) < 0)),
        "v_max_rise": v_rise,
    }
    n = numbers
    blocks: list[Block] = [
        f"Torsional plant in axis units: b = {fmt(n['b'])} 1/s, alpha = {fmt(n['alpha'])} "
        f"rad/s², beta = {fmt(n['beta'])} rad/s (J = {INERTIA} kg m², b^ = {DAMPING} N m s/rad, "
        f"alpha = {TORQUE} N m). Start x(0) = (0.5, 1.5), t in [0, 5] s, exact events.",
        Table(
            ("quantity", "value"),
            (
                ("events (start and end included)", fmt(n["events"])),
                ("switches in [0, 5] s", fmt(n["switches"])),
                ("time to reach the cruise speed (s)", fmt(n["time_to_cruise"])),
                (
                    "same, closed form ln((x2 - c)/(v* - c))/b (s)",
                    fmt(n["time_to_cruise_closed_form"]),
                ),
                ("time to enter G = {|x2| <= beta}, Remark 2 (s)", fmt(n["time_to_g_remark2"])),
                ("x2 at that time, exact engine (rad/s)", fmt(n["x2_at_time_to_g"])),
                ("cruise duration (s)", fmt(n["cruise_duration"])),
                ("arrival in Sigma00 (s)", fmt(n["arrival_time"])),
                (f"certified settle time, tol {fmt(tol)} rad (s)", fmt(n["settle_time"])),
                ("switches until settled", fmt(n["settle_switches"])),
                ("V at the first crossings", ", ".join(fmt(a) for a in n["v_at_crossings"])),
                ("V decreasing from crossing to crossing", fmt(n["v_crossings_decreasing"])),
                (
                    "largest change of V between plotted points (<= 0: never rises)",
                    fmt(n["v_max_rise"]),
                ),
            ),
        ),
        "The closed forms are those of SPEC §3 (c = -+alpha/b is the terminal speed of the "
        "segment). The paper's Remark 2 prints a wrong denominator for starts below -beta; the "
        "corrected form is ln((alpha - b x2)/(alpha + b beta))/b, the same formula with "
        "v* = -beta.",
        FigureRef(
            fig7,
            "Fig. 7: (a) angle, (b) control torque, (c) V(t) with its values at the "
            "crossings of the x2-axis.",
        ),
    ]
    summary = (
        f"cruise from t = {fmt(n['time_to_cruise'])} s for {fmt(n['cruise_duration'])} s, "
        f"arrival {fmt(n['arrival_time'])} s, {n['switches']} switches in [0, 5] s, "
        f"settled (tol {fmt(tol)}) at {fmt(n['settle_time'])} s",
    )
    return StepResult(
        "example9", "Example 9: torsional plant (Fig. 7)", numbers, tuple(blocks), summary
    )

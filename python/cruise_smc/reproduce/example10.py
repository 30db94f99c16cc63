"""Example 10: the digital implementation (Figs. 9, 10)."""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

import numpy as np

from .. import digital as dg
from .._figures import legend_outside
from ..digital import sampled_law as sampled_law
from ..trajectory import Trajectory, simulate
from .base import (
    INERTIA,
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
from .phase_plane import FIG8_STARTS

if TYPE_CHECKING:
    pass


def _metric_numbers(m: dg.DigitalMetrics) -> dict[str, Any]:
    return {
        "switching_frequency": m.switching_frequency,
        "n_switches": m.n_switches,
        "total_variation": m.total_variation,
        "position_bound": m.position_bound,
        "velocity_bound": m.velocity_bound,
        "position_ratio": m.position_ratio,
        "velocity_ratio": m.velocity_ratio,
        "time_to_cruise": m.time_to_cruise,
        "cruise_rms": m.cruise_rms,
        "cruise_max": m.cruise_max,
        "final_e1": m.final_e1,
        "final_e2": m.final_e2,
    }


#: Horizon of the runs that measure the ultimate bounds (the window is its second half).
ULTIMATE_HORIZON = 20.0


def _torque_axes(ax: Any) -> None:
    """The report's unit convention for a control plot drawn in axis units (rad/s²) by
    cruise_smc.digital: its lines rescaled to the applied torque J u (N m)."""
    for line in ax.lines:
        line.set_ydata(np.asarray(line.get_ydata(), dtype=float) * INERTIA)
    ax.relim()
    ax.autoscale_view()
    ax.set_ylabel("J u (N m)")


def _example10_figures(
    settings: Settings,
    dig: dg.DigitalTrajectory,
    cont: Trajectory,
    setup: dict[str, Any],
    t_end: float,
) -> tuple[str, str, list[dict[str, Any]]]:
    """Figs. 9-10 analogue (regulation against the continuous run) and the Fig. 10 analogue
    (the ten starts of Fig. 8): their file names and the metrics of each start."""
    plt = _pyplot()
    axis = torsional_axis()
    h, counts = setup["period"], setup["counts_per_rev"]
    # Figs. 9-10 analogue, with the continuous exact run on the same axes.
    fig = dg.plot_regulation(dig)
    a1, a2, a3 = fig.axes
    t = np.linspace(0.0, t_end, settings.dense)
    xc = cont.sample(t)
    a1.plot(t, xc[:, 0], "k:", lw=1, label="x1 (continuous, exact)")
    legend_outside(a1, fontsize=7)
    a2.lines[0].set_label("digital (held)")
    _torque_axes(a2)
    a2.plot(t, cont.control(t) * INERTIA, color="0.3", lw=0.5, alpha=0.6, label="continuous")
    legend_outside(a2, fontsize=7)
    a3.plot(xc[:, 0], xc[:, 1], "k:", lw=1, label="continuous")
    legend_outside(a3, fontsize=7)
    a1.set_title(f"(a) angle: digital, h = {h * 1e3:g} ms, {counts} counts")
    a2.set_title("(b) control torque J u (held)")
    a3.set_title("(c) phase plane")
    fig.tight_layout()
    fig9 = _save(fig, settings, "fig9_digital.png")

    # Fig. 10 analogue: the ten starts of Fig. 8, digital (solid) and continuous (dotted).
    fig, ax = plt.subplots(figsize=(7, 5))
    starts: list[dict[str, Any]] = []
    for k, start in enumerate(FIG8_STARTS):
        run = dg.simulate(axis, start, t_end, **setup)
        ref = simulate(axis, start, t_end).sample(t)
        color = f"C{k % 10}"
        ax.plot(run.x[:, 0], run.x[:, 1], color=color, lw=0.9)
        ax.plot(ref[:, 0], ref[:, 1], color=color, lw=0.8, ls=":")
        ax.plot(*start, "ko", ms=3)
        rm = run.metrics()
        starts.append(
            {
                "x0": list(start),
                "time_to_cruise": rm.time_to_cruise,
                "final_e1": rm.final_e1,
                "position_bound": rm.position_bound,
            }
        )
    ax.set_xlabel("x1 (rad)")
    ax.set_ylabel("x2 (rad/s)")
    ax.set_title("Fig. 10 analogue: digital (solid) and continuous (dotted), t in [0, 5] s")
    fig.tight_layout()
    fig10 = _save(fig, settings, "fig10_digital_phase.png")

    return fig9, fig10, starts


def _example10_blocks(
    n: dict[str, Any], law: dict[str, float], fig9: str, fig10: str
) -> tuple[Block, ...]:
    """The report section of Example 10, formatted from its numbers."""
    h, counts, band, t_end = n["period"], n["counts_per_rev"], n["band"], n["t_end"]
    window_start = 0.5 * t_end
    t_band, cont_freq = n["continuous_time_to_band"], n["continuous_switching_frequency"]
    d, u, ui = n["digital"], n["ultimate"], n["ultimate_ideal"]
    blocks: tuple[Block, ...] = (
        f"The digital implementation of Example 10 in simulation: the controller samples the "
        f"encoder angle (q = 2 pi/{counts} = {fmt(n['quantum'])} rad) every h = "
        f"{fmt(h * 1e3)} ms, estimates the speed with the observer of gain K = "
        f"({fmt(dg.DEFAULT_GAIN[0])}, {fmt(dg.DEFAULT_GAIN[1])}) discretized exactly with u and "
        f"y held (continuous poles {', '.join(fmt(p) for p in n['observer_poles'])} 1/s, "
        f"discrete {', '.join(fmt(p) for p in n['observer_poles_discrete'])}), and holds u "
        f"between samples; the plant is propagated exactly in between (cruise_smc.digital). "
        f"Same start and horizon as Example 9, x(0) = (0.5, 1.5), t in [0, 5] s "
        f"({n['samples']} samples). The digital time to cruise is the first sample within "
        f"{fmt(band)} beta of the cruise speed; the continuous run enters that band at the "
        "closed-form instant ln((x2 - c)/(v* - c))/b with v* = -(1 - band) beta, and slides "
        "exactly on x2 = -beta (zero cruise-speed error). Switching frequencies count relay "
        f"sign changes per second over [{fmt(window_start)}, {fmt(t_end)}] s.",
        Table(
            ("quantity", "digital (Example 10)", "continuous exact (Example 9)"),
            (
                (
                    f"time to the cruise band {fmt(band)} beta (s)",
                    fmt(d["time_to_cruise"]),
                    fmt(t_band),
                ),
                ("time to exact cruise x2 = -beta (s)", "-", fmt(n["continuous_time_to_cruise"])),
                ("cruise-speed error, RMS (rad/s)", fmt(d["cruise_rms"]), "0"),
                ("cruise-speed error, max (rad/s)", fmt(d["cruise_max"]), "0"),
                (
                    f"switching frequency over [{fmt(window_start)}, {fmt(t_end)}] s (Hz)",
                    fmt(d["switching_frequency"]),
                    fmt(cont_freq),
                ),
                ("switches in [0, 5] s", fmt(d["n_switches"]), fmt(n["continuous_switches"])),
                (
                    "|x1| bound over [2.5, 5] s (rad); window ratio",
                    f"{fmt(d['position_bound'])}; {fmt(d['position_ratio'])}",
                    "-",
                ),
                (
                    "|x2| bound over [2.5, 5] s (rad/s); window ratio",
                    f"{fmt(d['velocity_bound'])}; {fmt(d['velocity_ratio'])}",
                    "-",
                ),
                ("x1(5) (rad)", fmt(d["final_e1"]), fmt(n["continuous_final_e1"])),
            ),
        ),
        f"Over [0, 5] s the window ratios (bound over the last quarter / bound over the third "
        f"quarter) are {fmt(d['position_ratio'])} and {fmt(d['velocity_ratio'])}: the limit "
        f"cycle is still shrinking, so those are not yet ultimate bounds. Over "
        f"[0, {fmt(ULTIMATE_HORIZON)}] s (window [{fmt(ULTIMATE_HORIZON / 2)}, "
        f"{fmt(ULTIMATE_HORIZON)}] s) the ratios are within "
        f"{fmt(max(abs(1 - u['position_ratio']), abs(1 - u['velocity_ratio'])))} of 1 "
        "(ultimate). The law is the energy balance of the sampled relay "
        "(docs/theory/sampled_scaling.md), derived for ideal measurement with the switching "
        "delay uniform over a period: |x1| ~ 3 alpha h/(4b), |x2| ~ alpha sqrt(3h/(2b)), "
        "f ~ alpha/(2 |x2|). The measured bounds are suprema over the window, so they sit "
        "above the mean-delay prediction. With the observer and the quantizer the bounds are "
        f"{'smaller' if n['setup_velocity_over_law'] < n['ideal_velocity_over_law'] else 'larger'}"
        " than with ideal measurement at this period (they change the effective switching "
        "delay).",
        Table(
            (
                f"h = {fmt(h * 1e3)} ms, window [{fmt(ULTIMATE_HORIZON / 2)}, "
                f"{fmt(ULTIMATE_HORIZON)}] s",
                "|x1| bound (rad)",
                "ratio to law",
                "|x2| bound (rad/s)",
                "ratio to law",
                "window ratios",
                "switching (Hz)",
            ),
            (
                (
                    "law 3 alpha h/(4b), alpha sqrt(3h/(2b)), alpha/(2v)",
                    fmt(law["position"]),
                    "1",
                    fmt(law["velocity"]),
                    "1",
                    "-",
                    fmt(law["switching_frequency"]),
                ),
                (
                    "ideal measurement",
                    fmt(ui["position_bound"]),
                    fmt(n["ideal_position_over_law"]),
                    fmt(ui["velocity_bound"]),
                    fmt(n["ideal_velocity_over_law"]),
                    f"{fmt(ui['position_ratio'])}, {fmt(ui['velocity_ratio'])}",
                    fmt(ui["switching_frequency"]),
                ),
                (
                    f"Example 10 setup (observer, {counts} counts)",
                    fmt(u["position_bound"]),
                    fmt(n["setup_position_over_law"]),
                    fmt(u["velocity_bound"]),
                    fmt(n["setup_velocity_over_law"]),
                    f"{fmt(u['position_ratio'])}, {fmt(u['velocity_ratio'])}",
                    fmt(u["switching_frequency"]),
                ),
            ),
        ),
        FigureRef(
            fig9,
            "Figs. 9-10 analogue: (a) angle (true, measured, continuous exact), (b) held "
            "control against the continuous relay, (c) phase plane with the observer's "
            "estimate and the continuous trajectory.",
        ),
        FigureRef(
            fig10,
            "Fig. 10 analogue: the digital implementation from the ten starts of Fig. 8 "
            "(solid) and the continuous exact trajectories (dotted).",
        ),
    )
    return blocks


def step_example10(settings: Settings) -> StepResult:
    """Example 10 in simulation: the digital controller (4.42 ms, 16000 counts, the observer
    of gain K) from (0.5, 1.5) over [0, 5] s against the exact continuous run of Example 9."""
    axis = torsional_axis()
    x0, t_end = (0.5, 1.5), 5.0
    h, counts = dg.ECP_PERIOD, dg.ECP_COUNTS
    dig = dg.example10()
    m = dig.metrics()
    cont = simulate(axis, x0, t_end)
    band = 0.1  # the metrics' default cruise band, a fraction of beta
    # The continuous run: exact sliding (zero cruise-speed error); its time to enter the band.
    t_band = axis.time_to_speed(x0[1], -(1.0 - band) * axis.beta)
    sw = cont.t[cont.kind == "switch"]
    window_start = 0.5 * t_end
    cont_freq = float(np.count_nonzero(sw >= window_start)) / (t_end - window_start)
    # Ultimate bounds: the Example 10 setup and ideal measurement over 20 s.
    setup: dict[str, Any] = {
        "period": h,
        "observer": "discrete",
        "counts_per_rev": counts,
        "seed": 0,
    }
    long = dg.simulate(axis, x0, ULTIMATE_HORIZON, **setup).metrics()
    ideal = dg.simulate(axis, x0, ULTIMATE_HORIZON, period=h, observer="ideal").metrics()
    law = sampled_law(axis, h)
    cont_poles, disc_poles = dg.observer_poles(axis, period=h)
    assert disc_poles is not None

    fig9, fig10, starts = _example10_figures(settings, dig, cont, setup, t_end)

    numbers: dict[str, Any] = {
        "x0": list(x0),
        "t_end": t_end,
        "period": h,
        "counts_per_rev": counts,
        "quantum": 2.0 * math.pi / counts,
        "observer": "discrete",
        "gain": list(dg.DEFAULT_GAIN),
        "observer_poles": sorted(float(p.real) for p in cont_poles),
        "observer_poles_discrete": sorted(float(p.real) for p in disc_poles),
        "samples": len(dig),
        "band": band,
        "digital": _metric_numbers(m),
        "continuous_time_to_cruise": cont.time_to_cruise,
        "continuous_time_to_band": t_band,
        "continuous_switches": cont.n_switches,
        "continuous_switching_frequency": cont_freq,
        "continuous_final_e1": float(cont.x[-1, 0]),
        "ultimate_horizon": ULTIMATE_HORIZON,
        "ultimate": _metric_numbers(long),
        "ultimate_ideal": _metric_numbers(ideal),
        "law_position": law["position"],
        "law_velocity": law["velocity"],
        "law_switching_frequency": law["switching_frequency"],
        "ideal_position_over_law": ideal.position_bound / law["position"],
        "ideal_velocity_over_law": ideal.velocity_bound / law["velocity"],
        "setup_position_over_law": long.position_bound / law["position"],
        "setup_velocity_over_law": long.velocity_bound / law["velocity"],
        "starts": starts,
    }
    n = numbers
    d, u = n["digital"], n["ultimate"]
    blocks = _example10_blocks(n, law, fig9, fig10)
    summary = (
        f"digital (h {fmt(h * 1e3)} ms, {counts} counts, observer): cruise band at "
        f"{fmt(d['time_to_cruise'])} s (continuous {fmt(t_band)} s), cruise error RMS "
        f"{fmt(d['cruise_rms'])} rad/s, {fmt(d['switching_frequency'])} Hz; ultimate |x1| "
        f"{fmt(u['position_bound'])} rad, |x2| {fmt(u['velocity_bound'])} rad/s (law "
        f"{fmt(law['position'])}, {fmt(law['velocity'])})",
    )
    return StepResult(
        "example10",
        "Example 10: digital implementation with the observer (Figs. 9-10)",
        numbers,
        blocks,
        summary,
    )

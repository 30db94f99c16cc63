"""Example 8: the Cartesian robot (Figs. 4, 5)."""

from __future__ import annotations

import math
import warnings
from collections.abc import Sequence
from typing import Any, cast

import numpy as np

from .. import robot
from ..axis import Axis
from ..errors import Theorem5Warning
from .base import Block, FigureRef, FloatArray, Settings, StepResult, Table, _pyplot, _save, fmt

# -- Example 8: the Cartesian robot (Figs. 4 and 5) -------------------------------------------
#: The paper's printed cruise speeds of Example 8 (SPEC §5); the run uses their magnitudes.
EXAMPLE8_PRINTED_BETA = (0.5, -0.3, -0.1)
#: Mismatched nominal models for Example 8: (m1^/m1, m2^/m2, m3^/m3, g^). The first is inside
#: the Theorem 5 window of the mapped axis 3, the second (m3 off by 10%) outside it.
EXAMPLE8_MISMATCHES = ((1.1, 0.9, 1.05, 9.7), (1.1, 0.9, 1.1, 9.7))
AXIS_NAMES = ("x", "y", "z")


def robot_axis_outcomes(tr: robot.RobotTrajectory, i: int) -> dict[str, Any]:
    """Outcomes of axis ``i`` of a regulation run from its events (times in s): the first
    ``slide_start`` (time to cruise), the first ``slide_end`` (arrival in Sigma00: e1 = 0 at
    speed beta), the measured slide length, the exact one ``|e1|/beta`` at the slide start, the
    ``switch`` count and the error ``q - xd`` at the last sample."""
    t, kind = tr.axis_events(i)
    target = float(cast(float, tr.targets[i]))
    beta = tr.axes[i].beta
    starts, ends = np.flatnonzero(kind == "slide_start"), np.flatnonzero(kind == "slide_end")
    t_cruise = float(t[starts[0]]) if starts.size else math.nan
    t_arrival = float(t[ends[0]]) if ends.size else math.nan
    exact = math.nan
    if starts.size:
        rows = np.flatnonzero((tr.event_axis == i) & (tr.event_kind == "slide_start"))
        exact = abs(float(tr.event_q[rows[0], i]) - target) / beta
    return {
        "time_to_cruise": t_cruise,
        "cruise_duration": t_arrival - t_cruise,
        "cruise_duration_exact": exact,
        "arrival_time": t_arrival,
        "switches": int(np.count_nonzero(kind == "switch")),
        "final_error": float(tr.q[-1, i]) - target,
    }


def cartesian_peak_torques(tr: robot.RobotTrajectory, model: robot.CartesianRobot) -> FloatArray:
    """Exact ``max |tau_i|`` of a regulation run of the Cartesian robot ``model`` controlled
    with the exact model (nominal = plant): ``tau_i = mu_i (u_i - b_i q_i') + g_i`` with
    ``g = (0, 0, m3 g)``. Between two events ``u_i = -alpha_i s_i`` is constant and ``q_i'``
    monotone (a linear first-order segment), so the extremes are at the events (the value just
    after an event with the new ``s_i`` and the one just before the next with the same
    ``s_i``); while sliding or at rest ``q_i'' = 0`` and ``tau_i = g_i``."""
    mu = model.effective_masses
    grav = np.array([0.0, 0.0, model.m3 * model.g])
    b = np.array([a.b for a in tr.axes])
    alpha = np.array([a.alpha for a in tr.axes])
    peak: FloatArray = np.abs(grav)
    for k in range(len(tr.event_t) - 1):
        for i in range(3):
            mode = tr.event_mode[k, i]
            if mode not in ("sigma+", "sigma-"):
                continue
            s = 1.0 if mode == "sigma+" else -1.0
            for v in (tr.event_dq[k, i], tr.event_dq[k + 1, i]):
                peak[i] = max(peak[i], abs(mu[i] * (-alpha[i] * s - b[i] * v) + grav[i]))
    return peak


def printed_sign_closed_form(
    b: float, alpha: float, beta_printed: float, target: float, t_end: float
) -> dict[str, float]:
    """One axis of Example 8 from rest at 0 with the printed (negative) beta, in closed form.

    ``sigma = beta sgn(e1) + e2`` with ``beta < 0`` and ``e2 = 0`` gives ``u = alpha sgn(e1)``:
    the axis accelerates *along* ``e1``, away from its target, reaches ``|e2| = |beta|`` at
    ``t* = -ln(1 - b |beta|/alpha)/b`` (the same time as the correct sign needs toward the
    target) and then slides on ``sigma = 0``, i.e. at ``e2 = |beta| sgn(e1)``, for ever: the
    line is attractive (``alpha > b |beta|``) and ``sgn(e1)`` never changes. So
    ``|e1(t)| = |xd| + (alpha/b) t* - |beta|/b + |beta| (t - t*)`` for ``t >= t*``."""
    speed = abs(beta_printed)
    t_star = Axis(b, alpha, speed).time_to_speed(0.0, speed)
    grow = alpha / b * t_star - speed / b + speed * (t_end - t_star)
    direction = math.copysign(1.0, -target)  # sgn(e1(0)) = sgn(0 - xd)
    return {
        "time_to_cruise_away": t_star,
        "error_at_t_end": direction * (abs(target) + grow),
        "position_at_t_end": direction * grow,
    }


def printed_sign_euler(
    b: float, alpha: float, beta_printed: float, target: float, t_end: float, dt: float
) -> float:
    """The same axis by explicit Euler with step ``dt`` (an independent check of the closed
    form; the relay chatters around the sliding line with amplitude O(dt)): ``e1(t_end)``."""
    x1, x2 = 0.0, 0.0
    for _ in range(round(t_end / dt)):
        e1 = x1 - target
        sigma = beta_printed * (e1 > 0) - beta_printed * (e1 < 0) + x2
        s = (sigma > 0) - (sigma < 0)
        x1, x2 = x1 + dt * x2, x2 + dt * (-b * x2 - alpha * s)
    return x1 - target


def _example8_printed_sign(quick: bool, t_end: float) -> tuple[str, list[dict[str, Any]]]:
    """The printed negative betas: the API's refusal, and what they would do (closed form and
    Euler) on each axis where the paper prints one."""
    # The printed signs: the API refuses them; what they would do, in closed form and by Euler.
    try:
        Axis(robot.EXAMPLE8_B[1], robot.EXAMPLE8_ALPHA[1], EXAMPLE8_PRINTED_BETA[1])
        rejection = "accepted"
    except ValueError as exc:
        rejection = str(exc)
    dt = 1e-3 if quick else 1e-4
    printed: list[dict[str, Any]] = []
    for i in range(3):
        if EXAMPLE8_PRINTED_BETA[i] > 0:
            continue
        args = (
            robot.EXAMPLE8_B[i],
            robot.EXAMPLE8_ALPHA[i],
            EXAMPLE8_PRINTED_BETA[i],
            robot.EXAMPLE8_TARGETS[i],
            t_end,
        )
        printed.append(
            {
                "name": AXIS_NAMES[i],
                "beta_printed": EXAMPLE8_PRINTED_BETA[i],
                **printed_sign_closed_form(*args),
                "euler_dt": dt,
                "euler_error_at_t_end": printed_sign_euler(*args, dt),
            }
        )

    return rejection, printed


def _example8_mismatches(
    truth: robot.CartesianRobot, t_end: float
) -> tuple[dict[str, Any], Sequence[robot.EquivalentAxis]]:
    """Mismatched nominal models: the runs, their exact equivalent axes and Theorem 5 margins,
    the far-off nominal masses (8, 7, 6) kg and the m3^/m3 window that keeps axis 3; and the
    equivalent axes of the far-off masses."""
    mismatches: list[dict[str, Any]] = []
    for scale in EXAMPLE8_MISMATCHES:
        nominal = robot.CartesianRobot(
            truth.m1 * scale[0], truth.m2 * scale[1], truth.m3 * scale[2], scale[3]
        )
        # The library checks Theorem 5 on the exact equivalent axes and warns (a nominal model
        # outside it is the second case): record the warnings for the report.
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always", Theorem5Warning)
            run = robot.example8(t_end, nominal=nominal, samples=2)
        # The core's exact mapping (b/rho, alpha/rho, beta, d) and Theorem 5 margin per axis.
        mapped = robot.equivalent_axes(truth, nominal)
        mismatches.append(
            {
                "mass_scale": list(scale[:3]),
                "g_hat": scale[3],
                "status": run.status,
                "mapped": [[e.b, e.alpha, e.beta, e.d] for e in mapped],
                # Theorem 5 for the mapped axis: alpha' > b' beta + |d|.
                "margin": [e.margin for e in mapped],
                "final_error": [float(run.q[-1, i]) - robot.EXAMPLE8_TARGETS[i] for i in range(3)],
                "theorem5_warnings": [
                    str(w.message) for w in caught if issubclass(w.category, Theorem5Warning)
                ],
            }
        )
    # Far outside: the nominal masses (8, 7, 6) kg (the warned case of the robot docs).
    far_nominal = robot.CartesianRobot(8.0, 7.0, 6.0)
    far = robot.equivalent_axes(truth, far_nominal)
    with warnings.catch_warnings(record=True) as far_caught:
        warnings.simplefilter("always", Theorem5Warning)
        far_run = robot.example8(t_end, nominal=far_nominal, samples=2)
    far_z, far_status = float(far_run.q[-1, 2]), far_run.status
    # Window of m3^/m3 (g^ = 9.7) where the mapped axis 3 keeps Theorem 5:
    # (alpha3 - b3 beta3) k > |k g^ - g|.
    gap = robot.EXAMPLE8_ALPHA[2] - robot.EXAMPLE8_B[2] * robot.EXAMPLE8_BETA[2]
    g_hat = EXAMPLE8_MISMATCHES[0][3]
    window = [truth.g / (g_hat + gap), truth.g / (g_hat - gap)]

    numbers: dict[str, Any] = {
        "mismatch": mismatches,
        "m3_window_g_hat": g_hat,
        "m3_window": window,
        "far_mismatch": {
            "masses": [far_nominal.m1, far_nominal.m2, far_nominal.m3],
            "status": far_status,
            "z_final": far_z,
            "violations": robot.theorem5_violations(truth, far_nominal),
            "theorem5_warnings": [
                str(w.message) for w in far_caught if issubclass(w.category, Theorem5Warning)
            ],
        },
    }
    return numbers, far


def _example8_blocks(
    numbers: dict[str, Any],
    truth: robot.CartesianRobot,
    far: Sequence[robot.EquivalentAxis],
    fig4: str,
    fig5: str,
) -> tuple[Block, ...]:
    """The report section of Example 8, formatted from its numbers."""
    per_axis, printed, mismatches = numbers["axes"], numbers["printed_sign"], numbers["mismatch"]
    t_end, rejection, g_hat = numbers["t_end"], numbers["rejection"], numbers["m3_window_g_hat"]
    window, far_z = numbers["m3_window"], numbers["far_mismatch"]["z_final"]
    far_status = numbers["far_mismatch"]["status"]
    tr_status, tr_events = numbers["status"], numbers["events"]
    axis_rows = tuple(
        (
            f"{r['name']} (target {fmt(r['target'])} m)",
            f"{fmt(r['b'])}, {fmt(r['alpha'])}, {fmt(r['beta'])}",
            fmt(r["time_to_cruise"]),
            f"{fmt(r['cruise_duration'])} ({fmt(r['cruise_duration_exact'])})",
            fmt(r["arrival_time"]),
            fmt(r["switches"]),
            fmt(r["final_error"]),
            fmt(r["peak_torque"]),
        )
        for r in per_axis
    )
    printed_text = "; ".join(
        f"{p['name']} (beta = {fmt(p['beta_printed'])}): leaves at full speed "
        f"{fmt(abs(p['beta_printed']))} m/s from t = {fmt(p['time_to_cruise_away'])} s on and "
        f"ends at q(10) = {fmt(p['position_at_t_end'])} m, error {fmt(p['error_at_t_end'])} m "
        f"(Euler with dt = {fmt(p['euler_dt'])} s: {fmt(p['euler_error_at_t_end'])} m)"
        for p in printed
    )
    mismatch_rows = tuple(
        (
            ", ".join(f"{fmt(k)}" for k in m["mass_scale"]) + f"; {fmt(m['g_hat'])}",
            "; ".join("(" + ", ".join(fmt(v) for v in ax) + ")" for ax in m["mapped"]),
            ", ".join(fmt(v) for v in m["margin"]),
            ", ".join(fmt(v) for v in m["final_error"]),
        )
        for m in mismatches
    )
    blocks: tuple[Block, ...] = (
        f"Cartesian robot of eq. (31), masses {fmt(truth.m1)}, {fmt(truth.m2)}, "
        f"{fmt(truth.m3)} kg, g = {fmt(truth.g)} m/s², from rest at 0 to (1.2, -0.5, -0.1) m, "
        f"t in [0, {fmt(t_end)}] s, decoupling control from the exact model (each coordinate "
        "is an axis q'' = -b q' + u), DOP853 with events on every axis "
        f"(status '{tr_status}', {tr_events} events). Times in s. The cruise duration is "
        "measured between the slide's start and end events, in parentheses the exact |e1|/beta "
        "at the slide start; arrival is the slide's end at e1 = 0 (Sigma00). The peak force is "
        "the exact max |tau_i| over the run (tau_i = mu_i (u_i - b_i q_i') + g_i at the events, "
        "where it is extremal), applied as tau1 = (m1+m2+m3) tau1^, tau2 = (m2+m3) tau2^, "
        "tau3 = m3 (v3 + g).",
        Table(
            (
                "axis",
                "b, alpha, |beta|",
                "time to cruise (s)",
                "cruise (s)",
                "arrival (s)",
                "switches in [0, 10] s",
                "error q(10) - xd (m)",
                "peak |tau| (N)",
            ),
            axis_rows,
        ),
        "Discrepancy: the paper prints beta = (0.5, -0.3, -0.1). Theorem 5 needs "
        "alpha > b beta > 0, and with sigma = beta sgn(e1) + e2 as written a negative beta turns "
        "the attractive sliding line toward the target into one away from it. The library "
        f"refuses it: Axis({fmt(robot.EXAMPLE8_B[1])}, {fmt(robot.EXAMPLE8_ALPHA[1])}, "
        f"{fmt(EXAMPLE8_PRINTED_BETA[1])}) raises ValueError: {rejection}. With the printed "
        f"sign (closed form, from rest): {printed_text}. The paper's Figs. 4 and 5 show "
        "convergence with constant-speed segments at the printed magnitudes, so the figures "
        "use |beta| (the direction of travel comes from sgn(q - xd)).",
        FigureRef(
            fig4,
            "Fig. 4: (a) positions x1, y1, z1 converging to 1.2, -0.5, -0.1 m, (b) applied "
            "forces tau1, tau2, tau3.",
        ),
        FigureRef(
            fig5,
            "Fig. 5: phase planes (e1, e2) = (q - xd, q') of the three axes; the horizontal "
            "segments are the cruises at e2 = -+|beta| (dotted).",
        ),
        "Mismatched nominal model: the controller uses masses m_i^ = k_i m_i and gravity g^ "
        "while the robot keeps the paper's values. With rho_i = mu_i/mu_i^ (mu = (m1+m2+m3, "
        "m2+m3, m3)) every coordinate is exactly the axis (b_i/rho_i, alpha_i/rho_i, beta_i, d_i) "
        "with d1 = d2 = 0 and d3 = (m3^ g^ - m3 g)/m3 (crates/smc_core/src/robot/mod.rs; "
        "computed by the core, cruise_smc.robot.equivalent_axes); its sliding lines survive "
        "iff the margin alpha_i/rho_i - (b_i/rho_i) beta_i - |d_i| > 0, i.e. alpha_i - b_i "
        "beta_i > rho_i |d_i|. Axis 3 is the fragile one: with g^ = "
        f"{fmt(g_hat)} it needs m3^/m3 in ({fmt(window[0])}, {fmt(window[1])}), so a 10% error "
        "on m3 breaks it (second row: d3 > alpha3/rho3, the relay cannot hold the "
        "over-compensated gravity and z drifts up) while +-10% on m1 and m2 keep every margin "
        "positive. The run does not break silently: cruise_smc.robot.simulate and example8 "
        "check Theorem 5 on the equivalent axes and warn with Theorem5Warning (strict=True "
        "refuses the run instead); for the second row the warning reads: "
        + "; ".join(w for m in mismatches for w in m["theorem5_warnings"])
        + f". The same holds far outside the window: with the nominal masses (8, 7, 6) kg "
        f"(g^ = g) z's equivalent axis has alpha/rho = {fmt(far[2].alpha)} m/s² against "
        f"(b/rho) beta + |d| = {fmt(far[2].b * far[2].beta + abs(far[2].d))} m/s², and z ends "
        f"at {fmt(far_z)} m at t = {fmt(t_end)} s with status '{far_status}' (x and y, whose "
        "equivalent axes keep Theorem 5, still arrive): without the check, nothing in the "
        "run's status would show it.",
        Table(
            (
                "k1, k2, k3; g^",
                "mapped (b, alpha, beta, d) of x; y; z",
                "margin x, y, z",
                "error q(10) - xd x, y, z (m)",
            ),
            mismatch_rows,
        ),
    )
    return blocks


def step_example8(settings: Settings) -> StepResult:
    """Example 8: the Cartesian robot from rest to (1.2, -0.5, -0.1), t in [0, 10]; Figs. 4, 5;
    the printed negative betas; mismatched nominal models."""
    plt = _pyplot()
    t_end = 10.0
    truth = robot.CartesianRobot()
    samples = settings.dense
    tr = robot.example8(t_end, samples=samples)
    peaks = cartesian_peak_torques(tr, truth)
    per_axis: list[dict[str, Any]] = []
    for i in range(3):
        row = {
            "name": AXIS_NAMES[i],
            "b": robot.EXAMPLE8_B[i],
            "alpha": robot.EXAMPLE8_ALPHA[i],
            "beta": robot.EXAMPLE8_BETA[i],
            "beta_printed": EXAMPLE8_PRINTED_BETA[i],
            "target": robot.EXAMPLE8_TARGETS[i],
            **robot_axis_outcomes(tr, i),
            "peak_torque": float(peaks[i]),
            "peak_torque_sampled": float(np.max(np.abs(tr.tau[:, i]))),
        }
        per_axis.append(row)

    fig, axs = plt.subplots(1, 2, figsize=(12, 4))
    robot.plot_positions(tr, axs[0])
    axs[0].set_title("(a) positions x1, y1, z1 and targets (dashed)")
    robot.plot_torques(tr, axs[1])
    axs[1].set_title("(b) applied forces tau1, tau2, tau3")
    fig.tight_layout()
    fig4 = _save(fig, settings, "fig4_robot.png")
    fig = robot.plot_phase_planes(tr)
    for i, a in enumerate(fig.axes):
        a.set_title(f"({'abc'[i]}) {AXIS_NAMES[i]}: cruise at |e2| = {fmt(robot.EXAMPLE8_BETA[i])}")
    fig.tight_layout()
    fig5 = _save(fig, settings, "fig5_robot_phase.png")

    rejection, printed = _example8_printed_sign(settings.quick, t_end)
    mismatch, far = _example8_mismatches(truth, t_end)
    numbers: dict[str, Any] = {
        "t_end": t_end,
        "samples": samples,
        "status": tr.status,
        "events": len(tr.event_t),
        "masses": [truth.m1, truth.m2, truth.m3],
        "g": truth.g,
        "axes": per_axis,
        "rejection": rejection,
        "printed_sign": printed,
        **mismatch,
    }
    blocks = _example8_blocks(numbers, truth, far, fig4, fig5)
    summary = (
        "robot: arrivals "
        + ", ".join(f"{r['name']} {fmt(r['arrival_time'])} s" for r in per_axis)
        + "; final errors "
        + ", ".join(f"{r['final_error']:.2g}" for r in per_axis)
        + " m; mismatch (m3 +5%) errors "
        + ", ".join(f"{e:.2g}" for e in mismatch["mismatch"][0]["final_error"]),
    )
    return StepResult(
        "example8", "Example 8: Cartesian robot (Figs. 4 and 5)", numbers, blocks, summary
    )

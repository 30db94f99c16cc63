"""cruise_smc.robot end to end: exact-engine cross-checks, Example 8, mismatch, errors, plots."""

from __future__ import annotations

import signal
import threading
import time
from pathlib import Path

import matplotlib
import numpy as np
import numpy.typing as npt
import pytest

import cruise_smc as cs
import cruise_smc.robot as rb

matplotlib.use("Agg")


def _compare(
    tr: rb.RobotTrajectory, i: int, axis: cs.Axis, e0: tuple[float, float], t_end: float
) -> float:
    """Largest event-time deviation of axis ``i`` from the exact engine (kinds and modes equal)."""
    exact = cs.simulate(axis, e0, t_end)
    t, kind = tr.axis_events(i)
    ex_t, ex_kind, ex_mode = exact.t[1:-1], exact.kind[1:-1], exact.mode[1:-1]
    assert len(t) == len(ex_t)
    assert list(kind) == list(ex_kind)
    modes = tr.event_mode[tr.event_axis == i, i]
    assert list(modes) == list(ex_mode)
    return float(np.max(np.abs(t - ex_t))) if len(t) else 0.0


def test_torsional_plant_reproduces_example9(torsional: cs.Axis) -> None:
    plant = rb.TorsionalPlant(0.0206, 0.05)
    tr = rb.simulate(plant, [torsional], [0.5], [1.5], 5.0, rtol=1e-12, atol=1e-20, samples=51)
    assert tr.status == "end"
    assert _compare(tr, 0, torsional, (0.5, 1.5), 5.0) < 1e-8
    exact = cs.simulate(torsional, (0.5, 1.5), 5.0)
    np.testing.assert_allclose(tr.q[:, 0], exact.sample(tr.t)[:, 0], atol=1e-9)
    # With a perfect nominal model the torque is J u (Example 9), u the exact control.
    np.testing.assert_allclose(tr.tau[:, 0], 0.0206 * tr.u[:, 0], rtol=1e-12, atol=1e-15)


def test_example8_reaches_targets_and_matches_exact_axes() -> None:
    tr = rb.example8(10.0, rtol=1e-13, atol=1e-20, samples=201)
    assert tr.status == "end"
    np.testing.assert_allclose(tr.q[-1], rb.EXAMPLE8_TARGETS, atol=0.02)
    for i in range(3):
        axis = cs.Axis(rb.EXAMPLE8_B[i], rb.EXAMPLE8_ALPHA[i], rb.EXAMPLE8_BETA[i])
        assert _compare(tr, i, axis, (-rb.EXAMPLE8_TARGETS[i], 0.0), 10.0) < 1e-8
        # Figure 5: the cruise at speed |beta| toward the target is visited.
        cruise = -np.sign(rb.EXAMPLE8_TARGETS[i]) * -rb.EXAMPLE8_BETA[i]
        assert np.any(np.abs(tr.dq[:, i] - cruise) < 1e-9)
    # Figure 4(b): tau1 = (m1+m2+m3)(u1 - b1 x2), ..., tau3 = m3 (v3 + g).
    mu = rb.CartesianRobot().effective_masses
    b = np.array(rb.EXAMPLE8_B)
    want = mu * (tr.u - b * tr.dq) + np.array([0.0, 0.0, 12.944 * 9.81])
    np.testing.assert_allclose(tr.tau, want, rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize(("scale", "g_hat"), [((0.9, 1.1, 1.05), 9.7), ((1.2, 0.85, 0.97), 9.85)])
def test_mismatched_cartesian_maps_onto_exact_axes(
    scale: tuple[float, float, float], g_hat: float
) -> None:
    truth = rb.CartesianRobot()
    nominal = rb.CartesianRobot(16.18 * scale[0], 14.562 * scale[1], 12.944 * scale[2], g_hat)
    tr = rb.example8(8.0, nominal=nominal, rtol=1e-12, atol=1e-20, samples=0)
    rho = truth.effective_masses / nominal.effective_masses
    d3 = (nominal.m3 * nominal.g - truth.m3 * truth.g) / truth.m3
    for i in range(3):
        b, alpha, beta = rb.EXAMPLE8_B[i], rb.EXAMPLE8_ALPHA[i], rb.EXAMPLE8_BETA[i]
        mapped = cs.Axis(b / rho[i], alpha / rho[i], beta, d3 if i == 2 else 0.0)
        assert _compare(tr, i, mapped, (-rb.EXAMPLE8_TARGETS[i], 0.0), 8.0) < 1e-8


def test_disturbances_constant_step_and_callable_agree(torsional: cs.Axis) -> None:
    plant = rb.TorsionalPlant()
    kw = {"rtol": 1e-12, "atol": 1e-20, "samples": 0}
    const = rb.simulate(
        plant, [torsional], [-1.0], [0.0], 4.0, disturbance=rb.Disturbance.constant([0.01]), **kw
    )
    mapped = cs.Axis(torsional.b, torsional.alpha, torsional.beta, 0.01 / 0.0206)
    assert _compare(const, 0, mapped, (-1.0, 0.0), 4.0) < 1e-8
    # A step at t = 0 and the same constant as a Python callable give the same events.
    step = rb.simulate(
        plant,
        [torsional],
        [-1.0],
        [0.0],
        4.0,
        disturbance=rb.Disturbance.step(0.0, [0.0], [0.01]),
        **kw,
    )
    call = rb.simulate(
        plant,
        [torsional],
        [-1.0],
        [0.0],
        4.0,
        disturbance=rb.Disturbance.callable(lambda t: [0.01]),
        **kw,
    )
    for other in (step, call):
        assert list(other.event_kind) == list(const.event_kind)
        np.testing.assert_allclose(other.event_t, const.event_t, atol=1e-12)
    sine = rb.simulate(
        plant,
        [torsional],
        [-1.0],
        [0.0],
        4.0,
        disturbance=rb.Disturbance.sinusoid([0.01], 3.0),
        samples=41,
    )
    assert sine.status == "end" and abs(sine.q[-1, 0]) < 0.05


def test_python_model_matches_builtin(torsional: cs.Axis) -> None:
    robot = rb.CartesianRobot()
    mu = robot.effective_masses
    py = rb.PythonModel(
        inertia=lambda q: np.diag(mu),
        coriolis=lambda q, dq: np.zeros((3, 3)),
        gravity=lambda q: [0.0, 0.0, 12.944 * 9.81],
        dof=3,
    )
    axes = [
        cs.Axis(b, a, s)
        for b, a, s in zip(rb.EXAMPLE8_B, rb.EXAMPLE8_ALPHA, rb.EXAMPLE8_BETA, strict=True)
    ]
    a = rb.simulate(
        py, axes, np.zeros(3), np.zeros(3), 3.0, targets=list(rb.EXAMPLE8_TARGETS), samples=7
    )
    b = rb.simulate(
        robot, axes, np.zeros(3), np.zeros(3), 3.0, targets=list(rb.EXAMPLE8_TARGETS), samples=7
    )
    np.testing.assert_array_equal(a.event_kind, b.event_kind)
    np.testing.assert_allclose(a.event_t, b.event_t, atol=1e-12)
    np.testing.assert_allclose(a.q, b.q, atol=1e-12)


def test_tracking_cosine_follows_the_reference(torsional: cs.Axis) -> None:
    plant = rb.TorsionalPlant()
    ref = cs.Reference.cosine()
    tr = rb.simulate(
        plant, [torsional], [0.0], [0.0], 6.0, targets=[ref], samples=61, rtol=1e-12, atol=1e-20
    )
    exact = cs.simulate(torsional, (0.0, 0.0), 6.0, target=ref)
    np.testing.assert_allclose(tr.q[:, 0], exact.sample(tr.t)[:, 0], atol=1e-8)
    np.testing.assert_allclose(tr.u[:, 0], exact.control(tr.t), atol=1e-7)
    same = rb.simulate(plant, [torsional], [0.0], [0.0], 6.0, references=[ref], samples=61)
    assert list(same.event_kind) == list(tr.event_kind)
    with pytest.raises(ValueError, match="not both"):
        rb.simulate(plant, [torsional], [0.0], [0.0], 1.0, targets=[0.0], references=[ref])


def test_two_link_arm_weak_coupling_converges() -> None:
    arm = rb.TwoLinkArm(epsilon=0.1)
    axes = [cs.Axis(2.0, 3.0, 0.5)] * 2
    tr = rb.simulate(
        arm, axes, [0.0, 0.0], [0.0, 0.0], 6.0, nominal=arm.decoupled(), targets=[1.0, -0.8]
    )
    assert tr.status == "end"
    np.testing.assert_allclose(tr.q[-1], [1.0, -0.8], atol=0.05)
    assert np.count_nonzero(tr.event_kind == "slide_start") == 2
    assert "slide_exit" not in set(tr.event_kind)


def test_textbook_arm_rests_instead_of_zeno() -> None:
    arm = rb.TwoLinkArm(epsilon=1.0)
    axes = [cs.Axis(2.0, 3.0, 0.5)] * 2
    kw = {"nominal": arm.decoupled(), "targets": [1.0, -0.8], "samples": 61}
    tr = rb.simulate(arm, axes, [0.0, 0.0], [0.0, 0.0], 6.0, **kw)
    assert tr.status == "end" and "rest_start" in set(tr.event_kind)
    np.testing.assert_allclose(tr.q[-1], [1.0, -0.8], atol=0.05)
    zeno = rb.simulate(
        arm, axes, [0.0, 0.0], [0.0, 0.0], 6.0, rest_fraction=0.0, max_events=2000, **kw
    )
    assert zeno.status == "max_events" and zeno.event_t[-1] < 3.0
    with pytest.raises(ValueError, match="rest_fraction"):
        rb.simulate(arm, axes, [0.0, 0.0], [0.0, 0.0], 1.0, rest_fraction=1.5, **kw)


def test_bad_input_errors(torsional: cs.Axis) -> None:
    robot = rb.CartesianRobot()
    axes = [cs.Axis(1.3, 1.0, 0.5)] * 3
    with pytest.raises(ValueError, match="nominal"):
        rb.simulate(robot, axes, np.zeros(3), np.zeros(3), 1.0, nominal=rb.TorsionalPlant())
    with pytest.raises(ValueError, match="axes"):
        rb.simulate(robot, axes[:2], np.zeros(3), np.zeros(3), 1.0)
    with pytest.raises(ValueError, match="q0"):
        rb.simulate(robot, axes, np.zeros(2), np.zeros(3), 1.0)
    with pytest.raises(ValueError, match="finite"):
        rb.simulate(robot, axes, [0.0, np.nan, 0.0], np.zeros(3), 1.0)
    with pytest.raises(ValueError, match="m2"):
        rb.simulate(rb.CartesianRobot(m2=-1.0), axes, np.zeros(3), np.zeros(3), 1.0)
    with pytest.raises(ValueError, match=r"axes\[0\]\.d"):
        rb.simulate(rb.TorsionalPlant(), [cs.Axis(1.0, 2.0, 0.5, 0.1)], [0.0], [0.0], 1.0)
    with pytest.raises(TypeError, match="axes"):
        rb.simulate(rb.TorsionalPlant(), [(1.0, 2.0, 0.5)], [0.0], [0.0], 1.0)  # type: ignore[list-item]
    not_spd = rb.PythonModel(
        lambda q: [[1.0, 2.0], [2.0, 1.0]], lambda q, dq: np.zeros((2, 2)), lambda q: np.zeros(2), 2
    )
    with pytest.raises(ValueError, match="positive definite"):
        rb.simulate(not_spd, [torsional] * 2, [0.0, 0.0], [0.0, 0.0], 1.0)
    wrong = rb.PythonModel(
        lambda q: np.eye(3), lambda q, dq: np.zeros((2, 2)), lambda q: np.zeros(2), 2
    )
    with pytest.raises(ValueError, match="2x2"):
        rb.simulate(wrong, [torsional] * 2, [0.0, 0.0], [0.0, 0.0], 1.0)

    def boom(q: np.ndarray) -> np.ndarray:
        raise RuntimeError("boom")

    raising = rb.PythonModel(boom, lambda q, dq: np.zeros((1, 1)), lambda q: np.zeros(1), 1)
    with pytest.raises(ValueError, match="boom"):
        rb.simulate(raising, [torsional], [0.0], [0.0], 1.0)


def test_exploding_plant_stops_with_a_status() -> None:
    boom = rb.PythonModel(
        lambda q: np.eye(1), lambda q, dq: np.zeros((1, 1)), lambda q: -100.0 * q**3, 1
    )
    # The nominal model knows nothing of the destabilizing term q'' = 100 q³ + ...
    nominal = rb.TorsionalPlant(1.0, 0.0)
    tr = rb.simulate(boom, [cs.Axis(1.0, 2.0, 0.5)], [2.0], [0.0], 10.0, nominal=nominal, samples=0)
    assert tr.status in ("non_finite", "step_size_underflow")
    assert tr.event_t[-1] < 1.0


def test_max_events_guard(torsional: cs.Axis) -> None:
    tr = rb.simulate(rb.TorsionalPlant(), [torsional], [0.5], [1.5], 50.0, max_events=25, samples=0)
    assert tr.status == "max_events" and len(tr.event_t) == 27


def test_plots_write_png(tmp_path: Path) -> None:
    tr = rb.example8(10.0, samples=201)
    for name, fig in (
        ("positions", rb.plot_positions(tr)),
        ("torques", rb.plot_torques(tr)),
        ("phase", rb.plot_phase_planes(tr)),
    ):
        path = tmp_path / f"{name}.png"
        fig.savefig(path)
        assert path.stat().st_size > 1000
        matplotlib.pyplot.close(fig)


def test_a_stiff_plant_stops_on_the_step_guard_and_models_are_type_checked() -> None:
    axes = [cs.Axis(1.3, 1.0, 0.5), cs.Axis(2.3, 0.8, 0.3), cs.Axis(1.0, 0.6, 0.1)]
    tiny = rb.CartesianRobot(m1=1e-6, m2=1e-6, m3=1e-6)
    tr = rb.simulate(
        tiny, axes, np.zeros(3), np.zeros(3), 10.0, nominal=rb.CartesianRobot(), max_steps=2000
    )
    assert tr.status == "max_steps" and tr.t[-1] < 10.0
    for bad, what in (("x", "got str"), (rb.CartesianRobot, "the class CartesianRobot")):
        with pytest.raises(TypeError, match=f"nominal must be a model instance.*{what}"):
            rb.simulate(rb.CartesianRobot(), axes, np.zeros(3), np.zeros(3), 1.0, nominal=bad)
    with pytest.raises(TypeError, match="plant must be a model instance"):
        rb.simulate(None, axes, np.zeros(3), np.zeros(3), 1.0)  # type: ignore[arg-type]


def test_leaving_rest_follows_the_net_force(torsional: cs.Axis) -> None:
    """At rest at the target with ``d/J = 2 alpha``: one ``slide_exit`` at t = 0 onto ``sigma+``
    with a continuous velocity, then ``e2 = alpha/b (1 - exp(-b t))`` with no further event."""
    j = 0.0206
    force = 2.0 * torsional.alpha * j
    tr = rb.simulate(
        rb.TorsionalPlant(),
        [torsional],
        [0.0],
        [0.0],
        2.0,
        disturbance=rb.Disturbance.constant([force]),
        rtol=1e-12,
        atol=1e-20,
        samples=21,
    )
    assert list(tr.event_kind) == ["start", "slide_exit", "end"]
    assert tr.event_dq[1, 0] == 0.0
    v = torsional.alpha / torsional.b * (1.0 - np.exp(-torsional.b * tr.t))
    np.testing.assert_allclose(tr.dq[:, 0], v, atol=1e-9)


def test_samples_include_t_end(torsional: cs.Axis) -> None:
    """The default 501 samples all come back, ``t_end`` included (this ``t_end`` has a last step
    where ``t + (t_end - t)`` falls an ulp short)."""
    t_end = 0.00148632
    tr = rb.simulate(
        rb.TorsionalPlant(),
        [torsional],
        [0.0],
        [0.0],
        t_end,
        disturbance=rb.Disturbance.constant([2.0 * torsional.alpha * 0.0206]),
        rtol=1e-12,
        atol=1e-20,
    )
    assert tr.status == "end"
    assert len(tr.t) == 501 and tr.t[-1] == t_end


def test_reference_exceptions_and_lengths_are_reported(torsional: cs.Axis) -> None:
    def boom(t: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
        raise RuntimeError("reference boom")

    zero = np.zeros_like
    bad = cs.Reference(boom, zero, zero)
    plant = rb.TorsionalPlant()
    with pytest.raises(ValueError, match=r"references.*axis 0.*reference boom"):
        rb.simulate(plant, [torsional], [0.0], [0.0], 1.0, references=[bad])
    with pytest.raises(ValueError, match="disturbance: must have 1 entries"):
        rb.simulate(
            plant,
            [torsional],
            [0.0],
            [0.0],
            1.0,
            disturbance=rb.Disturbance.constant([0.0, 0.0]),
        )
    with pytest.raises(ValueError, match=r"rtol.*\[1e-15, 1\)"):
        rb.simulate(plant, [torsional], [0.0], [0.0], 1.0, rtol=1.0)


def test_ctrl_c_interrupts_a_long_run() -> None:
    """SIGINT during a long run of built-in models (no Python callable to see it) raises
    KeyboardInterrupt from ``simulate``: the core polls the signal handlers every 256 steps.
    Uninterrupted, the run takes its 2e6 steps (about 90 s); a signal handled only after it
    returned would still raise, hence the generous bound (not a speed check)."""
    axes = [cs.Axis(1.3, 1.0, 0.5), cs.Axis(2.3, 0.8, 0.3), cs.Axis(1.0, 0.6, 0.1)]
    tiny = rb.CartesianRobot(m1=1e-6, m2=1e-6, m3=1e-6)
    timer = threading.Timer(0.3, signal.raise_signal, (signal.SIGINT,))
    start = time.monotonic()
    timer.start()
    try:
        with pytest.raises(KeyboardInterrupt):
            rb.simulate(
                tiny,
                axes,
                np.zeros(3),
                np.zeros(3),
                10.0,
                nominal=rb.CartesianRobot(),
                max_steps=2_000_000,
                samples=0,
            )
    finally:
        timer.cancel()
        timer.join(5.0)
    assert time.monotonic() - start < 60.0

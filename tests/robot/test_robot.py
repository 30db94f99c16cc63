"""cruise_smc.robot end to end: exact-engine cross-checks, Example 8, mismatch, errors, plots."""

from __future__ import annotations

import dataclasses
import pickle
import signal
import sys
import threading
import time
from pathlib import Path

import matplotlib
import numpy as np
import numpy.typing as npt
import pytest

import cruise_smc as cs
import cruise_smc.robot as rb
from cruise_smc import _core
from cruise_smc.errors import Theorem5Warning

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from errtools import raises_named, refused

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
    # The core's mapping, checked against the formula written out here independently.
    rho = truth.effective_masses / nominal.effective_masses
    d3 = (nominal.m3 * nominal.g - truth.m3 * truth.g) / truth.m3
    equivalent = rb.equivalent_axes(truth, nominal)
    assert rb.theorem5_violations(truth, nominal) == []
    for i in range(3):
        b, alpha, beta = rb.EXAMPLE8_B[i], rb.EXAMPLE8_ALPHA[i], rb.EXAMPLE8_BETA[i]
        want = (b / rho[i], alpha / rho[i], beta, d3 if i == 2 else 0.0)
        e = equivalent[i]
        np.testing.assert_allclose((e.b, e.alpha, e.beta, e.d), want, rtol=1e-14, atol=1e-15)
        assert e.rho == pytest.approx(rho[i], rel=1e-15)
        assert e.margin == pytest.approx(want[1] - want[0] * beta - abs(want[3]), rel=1e-12)
        assert _compare(tr, i, e.axis(), (-rb.EXAMPLE8_TARGETS[i], 0.0), 8.0) < 1e-8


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
    with raises_named(cs.InvalidInputError, "targets, references", "not both"):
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
    """The optional rest rule still puts joint 1 at rest when its threshold is met before the
    accumulation is detected; by default (no rule) the accumulation is continued."""
    arm = rb.TwoLinkArm(epsilon=1.0)
    axes = [cs.Axis(2.0, 3.0, 0.5)] * 2
    kw = {"nominal": arm.decoupled(), "targets": [1.0, -0.8], "samples": 61}
    tr = rb.simulate(arm, axes, [0.0, 0.0], [0.0, 0.0], 6.0, rest_fraction=1e-3, **kw)
    assert tr.status == "end" and "rest_start" in set(tr.event_kind)
    assert "accumulation" not in set(tr.event_kind)
    np.testing.assert_allclose(tr.q[-1], [1.0, -0.8], atol=0.05)
    default = rb.simulate(arm, axes, [0.0, 0.0], [0.0, 0.0], 6.0, **kw)
    assert default.status == "end" and "rest_start" not in set(default.event_kind)
    assert np.count_nonzero(default.event_kind == "accumulation") == 2
    with raises_named(cs.InvalidInputError, "rest_fraction"):
        rb.simulate(arm, axes, [0.0, 0.0], [0.0, 0.0], 1.0, rest_fraction=1.5, **kw)


@pytest.mark.parametrize("disturbed", [False, True])
def test_every_coupling_converges_without_the_rest_rule(disturbed: bool) -> None:
    """Every coupling eps = 0, 0.1, ..., 1 with ``rest_fraction=0``, undisturbed and
    with ``0.05 sin(3 t)`` on both joints, end at t_end within 1e-3 rad of the targets."""
    axes = [cs.Axis(2.0, 3.0, 0.5)] * 2
    d = rb.Disturbance.sinusoid([0.05, 0.05], omega=3.0) if disturbed else None
    for eps in np.round(np.arange(0.0, 1.0001, 0.1), 2):
        arm = rb.TwoLinkArm(epsilon=float(eps))
        tr = rb.simulate(
            arm, axes, [0, 0], [0, 0], 6.0, nominal=arm.decoupled(), targets=[1.0, -0.8],
            rest_fraction=0.0, disturbance=d, samples=0,
        )  # fmt: skip
        err = np.abs(tr.event_q[-1] - [1.0, -0.8]).max()
        assert tr.status == "end" and err < 1e-3, (eps, tr.status, err)
        assert "rest_start" not in set(tr.event_kind)
    assert "accumulation" in set(tr.event_kind)  # eps = 1


def test_bad_input_errors(torsional: cs.Axis) -> None:
    robot = rb.CartesianRobot()
    axes = [cs.Axis(1.3, 1.0, 0.5)] * 3
    with raises_named(cs.InvalidInputError, "nominal", "3 degrees of freedom"):
        rb.simulate(robot, axes, np.zeros(3), np.zeros(3), 1.0, nominal=rb.TorsionalPlant())
    with raises_named(cs.InvalidInputError, "axes", "one axis per degree of freedom"):
        rb.simulate(robot, axes[:2], np.zeros(3), np.zeros(3), 1.0)
    with raises_named(cs.InvalidInputError, "q0", "must have 3 entries"):
        rb.simulate(robot, axes, np.zeros(2), np.zeros(3), 1.0)
    with raises_named(cs.InvalidInputError, "q0", "must be finite"):
        rb.simulate(robot, axes, [0.0, np.nan, 0.0], np.zeros(3), 1.0)
    with raises_named(cs.InvalidParameterError, "m2"):
        rb.simulate(rb.CartesianRobot(m2=-1.0), axes, np.zeros(3), np.zeros(3), 1.0)
    with raises_named(cs.InvalidParameterError, "axes[0].d", "must be 0"):
        rb.simulate(rb.TorsionalPlant(), [cs.Axis(1.0, 2.0, 0.5, 0.1)], [0.0], [0.0], 1.0)
    with pytest.raises(TypeError, match="axes"):
        rb.simulate(rb.TorsionalPlant(), [(1.0, 2.0, 0.5)], [0.0], [0.0], 1.0)  # type: ignore[list-item]
    not_spd = rb.PythonModel(
        lambda q: [[1.0, 2.0], [2.0, 1.0]], lambda q, dq: np.zeros((2, 2)), lambda q: np.zeros(2), 2
    )
    with raises_named(cs.InvalidInputError, "inertia", "positive definite"):
        rb.simulate(not_spd, [torsional] * 2, [0.0, 0.0], [0.0, 0.0], 1.0)
    wrong = rb.PythonModel(
        lambda q: np.eye(3), lambda q, dq: np.zeros((2, 2)), lambda q: np.zeros(2), 2
    )
    with raises_named(cs.InvalidInputError, "inertia", "must be 2x2"):
        rb.simulate(wrong, [torsional] * 2, [0.0, 0.0], [0.0, 0.0], 1.0)

    def boom(q: np.ndarray) -> np.ndarray:
        raise RuntimeError("boom")

    raising = rb.PythonModel(boom, lambda q, dq: np.zeros((1, 1)), lambda q: np.zeros(1), 1)
    with raises_named(cs.InvalidInputError, "inertia", "RuntimeError: boom"):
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
    # The paper's masses as the model of a 1e-6 kg robot over-compensate its weight 1e7-fold:
    # z's equivalent axis is far outside Theorem 5.
    with pytest.warns(Theorem5Warning, match=r"axis 2 \(z\)"):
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
    with raises_named(cs.InvalidInputError, "references", "axis 0", "RuntimeError: reference boom"):
        rb.simulate(plant, [torsional], [0.0], [0.0], 1.0, references=[bad])
    with raises_named(cs.InvalidInputError, "disturbance", "must have 1 entries"):
        rb.simulate(
            plant,
            [torsional],
            [0.0],
            [0.0],
            1.0,
            disturbance=rb.Disturbance.constant([0.0, 0.0]),
        )
    with raises_named(cs.InvalidInputError, "rtol", "[1e-15, 1)"):
        rb.simulate(plant, [torsional], [0.0], [0.0], 1.0, rtol=1.0)


def test_ctrl_c_interrupts_a_long_run() -> None:
    """SIGINT during a long run of built-in models (no Python callable to see it) raises
    KeyboardInterrupt from ``simulate``: the guard serves the signal handlers every 10 ms and
    cancels the run, whose core polls the token before every step.
    Uninterrupted, the run takes its 2e6 steps (about 90 s); a signal handled only after it
    returned would still raise, hence the generous bound (not a speed check)."""
    axes = [cs.Axis(1.3, 1.0, 0.5), cs.Axis(2.3, 0.8, 0.3), cs.Axis(1.0, 0.6, 0.1)]
    tiny = rb.CartesianRobot(m1=1e-6, m2=1e-6, m3=1e-6)
    timer = threading.Timer(0.3, signal.raise_signal, (signal.SIGINT,))
    start = time.monotonic()
    timer.start()
    try:
        with pytest.warns(Theorem5Warning), pytest.raises(KeyboardInterrupt):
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


def test_run_arrays_are_made_once_lazily_and_read_only() -> None:
    tr = rb.example8(3.0, samples=31)
    run = tr._run
    assert isinstance(run, _core.RobotRun)
    assert run._cached() == []  # nothing made by the run (nor by repr)
    assert repr(tr).startswith("RobotTrajectory(dof=3, samples=31, events=")
    assert run._cached() == []
    q = tr.q
    assert run._cached() == ["q"]
    assert tr.q is q  # made once
    assert "event_kind" not in vars(tr)  # the string view too is made on first access
    kinds = tr.event_kind
    assert tr.event_kind is kinds and set(run._cached()) == {"q", "event_kind_code"}
    names = ("t", "q", "dq", "tau", "u", "sigma", "mode", "mode_code", "event_t", "event_axis")
    names += ("event_kind", "event_kind_code", "event_q", "event_dq", "event_mode")
    names += ("event_mode_code",)
    for name in names:
        a = getattr(tr, name)
        assert not a.flags.writeable, name
        with pytest.raises(ValueError, match="read-only"):
            a[(0,) * a.ndim] = a[(0,) * a.ndim]
    assert set(run._cached()) == {n for n in names if n not in ("mode", "event_kind", "event_mode")}
    assert tr.event_mode_code.dtype == np.uint8 == tr.mode_code.dtype == tr.event_kind_code.dtype
    # The string views are the core's code tables applied to the one-byte codes.
    assert list(tr.event_kind) == [rb.KIND_NAMES[c] for c in tr.event_kind_code]
    np.testing.assert_array_equal(tr.mode, rb.MODE_NAMES[tr.mode_code])
    assert tr.event_kind[0] == "start" and tr.event_kind[-1] == tr.status == "end"
    assert set(tr.mode.ravel()) <= {"sigma+", "sigma-", "slide+", "slide-", "rest"}
    with pytest.raises(dataclasses.FrozenInstanceError):
        tr.status = "x"  # type: ignore[misc]
    with pytest.raises(TypeError, match="core robot run"):
        rb.RobotTrajectory("not a run")  # type: ignore[arg-type]


def test_pickle_round_trip_keeps_every_array() -> None:
    tr = rb.simulate(
        rb.TorsionalPlant(), [cs.Axis(2.0, 5.0, 1.0)], [0.3], [0.0], 2.0, targets=[0.5], samples=9
    )
    other = rb.example8(2.0, samples=5)
    for run in (tr, other):
        back = pickle.loads(pickle.dumps(run))
        assert isinstance(back, rb.RobotTrajectory) and back is not run
        assert repr(back) == repr(run) and back.status == run.status
        assert back.steps == run.steps and back.axes == run.axes and back.targets == run.targets
        for name in ("t", "q", "dq", "tau", "u", "sigma", "mode", "event_t", "event_axis"):
            np.testing.assert_array_equal(getattr(back, name), getattr(run, name))
        for name in ("event_kind", "event_q", "event_dq", "event_mode", "mode_code"):
            np.testing.assert_array_equal(getattr(back, name), getattr(run, name))
        assert not back.q.flags.writeable


def test_models_pickle_round_trip() -> None:
    models = (
        rb.CartesianRobot(m1=9.0, m2=8.0, m3=7.0),
        rb.TwoLinkArm(epsilon=0.5),
        rb.TorsionalPlant(),
    )
    for model in models:
        back = pickle.loads(pickle.dumps(model))
        assert type(back) is type(model) and back == model


#: The arguments of ``_core.RobotRun``, in the order of its pickle.
RUN_ARGS = (
    "t",
    "q",
    "dq",
    "tau",
    "u",
    "sigma",
    "mode_code",
    "event_t",
    "event_axis",
    "event_kind_code",
    "event_q",
    "event_dq",
    "event_mode_code",
    "steps",
)


def test_a_corrupted_payload_is_refused_by_the_core() -> None:
    tr = rb.example8(2.0, samples=5)
    cls, args = tr._run.__reduce__()
    assert cls is _core.RobotRun
    # The pickle's arguments are the constructor's, by name; each can be passed by keyword.
    good = dict(zip(RUN_ARGS, args, strict=True))
    assert good["steps"] == tr.steps
    rebuilt = cls(**good)
    assert isinstance(rebuilt, _core.RobotRun) and repr(rebuilt) == repr(tr._run)

    def corrupted(name: str, f: object) -> dict[str, object]:
        out = dict(good)
        a = np.array(out[name])
        out[name] = f(a) if callable(f) else f
        return out

    def set_at(index: tuple[int, ...] | int, value: float) -> object:
        def f(a: npt.NDArray[np.generic]) -> npt.NDArray[np.generic]:
            a[index] = value
            return a

        return f

    k = len(tr.event_t)
    cases = [
        ("event_kind_code", set_at(1, 99), "event_kind: kind code 99 is unknown"),
        ("event_kind_code", set_at(k - 1, 1), "event_kind: the last event is terminal"),
        ("event_axis", set_at(1, 7), "event_axis: event 1"),
        ("event_t", set_at(2, -1.0), "event_t: times must be non-decreasing"),
        ("event_mode_code", set_at((0, 0), 5), "event_mode: mode code 5 is not a robot mode"),
        ("mode_code", set_at((0, 0), 200), "sample_mode: mode code 200"),
        ("t", set_at(4, 50.0), "sample_t: sample times lie in"),
        ("q", lambda a: a[:, :2].copy(), "sample_q: must have shape"),
        ("event_q", lambda a: a[:-1].copy(), "event_q: must have shape"),
    ]
    for field, f, what in cases:
        with refused(cs.InvalidInputError, what):
            cls(**corrupted(field, f))

    # The same through pickle: a forged payload is refused when loaded.
    forged = tuple(corrupted("event_kind_code", set_at(1, 99)).values())

    class Forged:
        def __reduce__(self) -> tuple[object, tuple[object, ...]]:
            return (cls, forged)

    blob = pickle.dumps(Forged())
    with raises_named(cs.InvalidInputError, "event_kind", "kind code 99"):
        pickle.loads(blob)
    with pytest.raises(TypeError):
        cls(**{**good, "event_mode_code": np.zeros((k, 3))})  # of the wrong dtype


def test_mismatch_outside_theorem5_warns_names_the_axis_or_refuses() -> None:
    """Nominal masses (8, 7, 6) kg. z's equivalent axis has
    alpha/rho = 0.278 < (b/rho) beta + |d| = 5.31 m/s²: it falls to about -84.6 m by t = 10 s
    with status ``end``, and the run says so."""
    truth = rb.CartesianRobot()
    wrong = rb.CartesianRobot(8, 7, 6)
    g = truth.g
    with pytest.warns(Theorem5Warning) as record:
        tr = rb.example8(10.0, nominal=wrong, samples=11)
    assert len(record) == 1 and record[0].filename == __file__  # points at the caller
    text = str(record[0].message)
    z = rb.equivalent_axes(truth, wrong)[2]
    for part in (
        "axis 2 (z)",
        "outside Theorem 5",
        f"{z.alpha:.6g} <= {z.b * z.beta + abs(z.d):.6g}",
    ):
        assert part in text, part
    assert "strict=True" in text
    assert tr.status == "end" and tr.q[-1, 2] == pytest.approx(-84.6, abs=0.05)
    assert abs(tr.q[-1, 0] - 1.2) < 0.05 and abs(tr.q[-1, 1] + 0.5) < 0.05  # x, y still arrive
    with raises_named(cs.InvalidParameterError, "nominal", "refused (strict=True): axis 2 (z)"):
        rb.example8(10.0, nominal=wrong, strict=True)
    laws = (rb.EXAMPLE8_B, rb.EXAMPLE8_ALPHA, rb.EXAMPLE8_BETA)
    axes = [cs.Axis(*p) for p in zip(*laws, strict=True)]
    args = (truth, axes, np.zeros(3), np.zeros(3), 1.0)
    kw = {"nominal": wrong, "targets": list(rb.EXAMPLE8_TARGETS), "samples": 0}
    with pytest.warns(Theorem5Warning, match=r"axis 2 \(z\)"):
        rb.simulate(*args, **kw)  # type: ignore[arg-type]
    with raises_named(cs.InvalidParameterError, "nominal", "refused (strict=True)"):
        rb.simulate(*args, strict=True, **kw)  # type: ignore[arg-type]
    with pytest.raises(TypeError, match="strict must be a bool"):
        rb.simulate(*args, strict=1, **kw)  # type: ignore[arg-type]
    # A constant force that lifts the weight the model forgets brings z back inside: no warning
    # (pytest turns any warning into an error here).
    lift = rb.Disturbance.constant([0.0, 0.0, (truth.m3 - wrong.m3) * g])
    assert rb.theorem5_violations(truth, wrong, force=[0.0, 0.0, (truth.m3 - wrong.m3) * g]) == []
    fine = rb.simulate(*args, disturbance=lift, strict=True, **kw)  # type: ignore[arg-type]
    assert fine.status == "end"
    # Tracking and time-varying forces are not checked (the mapping is not exact there).
    ref = [cs.Reference.cosine(amplitude=0.01)] * 3
    rb.simulate(*args, nominal=wrong, references=ref, samples=0, strict=True)
    step = rb.Disturbance.step(0.5, [0.0] * 3, [0.0] * 3)
    rb.simulate(*args, disturbance=step, strict=True, **kw)  # type: ignore[arg-type]


def test_equivalent_axes_and_the_rule_come_from_the_core() -> None:
    truth = rb.CartesianRobot()
    g = truth.g
    for k in (0.9, 0.95, 0.96, 1.0, 1.05, 1.06):
        nominal = rb.CartesianRobot(m3=k * truth.m3)
        z = rb.equivalent_axes(truth, nominal)[2]
        # The rule in the law's parameters: alpha - b beta > rho |d| = |g^ - g m3/m3^|.
        law_margin = rb.EXAMPLE8_ALPHA[2] - rb.EXAMPLE8_B[2] * rb.EXAMPLE8_BETA[2]
        assert z.rho * abs(z.d) == pytest.approx(abs(g - g / k), rel=1e-12, abs=1e-15)
        inside = law_margin > abs(g - g / k)
        assert (z.margin > 0) == inside
        bad = rb.theorem5_violations(truth, nominal)
        assert [i for i, _ in bad] == ([] if inside else [2])
        if inside:
            assert isinstance(z.axis(), cs.Axis)
        else:
            with raises_named(cs.InvalidParameterError, "alpha", "Theorem 5"):
                z.axis()
    with pytest.raises(TypeError, match="nominal must be a CartesianRobot"):
        rb.equivalent_axes(truth, rb.TorsionalPlant())  # type: ignore[arg-type]
    with raises_named(cs.InvalidInputError, "axes", "one axis per degree of freedom"):
        rb.equivalent_axes(truth, truth, [cs.Axis(1.0, 2.0, 0.5)])
    with raises_named(cs.InvalidInputError, "axes", "axes[1].d must be 0"):
        rb.equivalent_axes(truth, truth, [cs.Axis(1.0, 2.0, 0.5, 0.1 * i) for i in range(3)])
    with raises_named(cs.InvalidInputError, "force", "must have shape (3,)"):
        rb.equivalent_axes(truth, truth, force=[0.0, 1.0])
    with raises_named(cs.InvalidParameterError, "m2"):
        rb.equivalent_axes(truth, rb.CartesianRobot(m2=-1.0))


def test_example8_constants_and_masses_are_the_cores() -> None:
    ex8 = _core.robot_example8()
    assert (ex8.b, ex8.alpha, ex8.beta) == (rb.EXAMPLE8_B, rb.EXAMPLE8_ALPHA, rb.EXAMPLE8_BETA)
    assert rb.EXAMPLE8_TARGETS == ex8.targets == (1.2, -0.5, -0.1)
    robot = rb.CartesianRobot()
    masses = (ex8.robot.m1, ex8.robot.m2, ex8.robot.m3, ex8.robot.g)
    assert (robot.m1, robot.m2, robot.m3, robot.g) == masses == (16.18, 14.562, 12.944, 9.81)
    assert all(isinstance(v, tuple) and len(v) == 3 for v in (rb.EXAMPLE8_B, rb.EXAMPLE8_BETA))
    m = rb.CartesianRobot(1.0, 2.0, 4.0, 10.0)
    np.testing.assert_array_equal(m.effective_masses, [7.0, 6.0, 4.0])
    assert m.weight == 40.0
    with raises_named(cs.InvalidParameterError, "m3"):
        rb.CartesianRobot(m3=0.0)  # refused when built, by the core
    assert rb.example8.__defaults__ == (ex8.t_end,)


def test_example8_stopped_early_is_sampled_up_to_where_it_stopped() -> None:
    tr = rb.example8(t_end=1e6)  # stops on max_steps after ~16 s
    stop = float(tr.event_t[-1])
    assert tr.status == "max_steps" and 10.0 < stop < 100.0
    assert len(tr.t) == 1001 and tr.t[0] == 0.0 and tr.t[-1] == stop
    np.testing.assert_allclose(tr.q[-1], rb.EXAMPLE8_TARGETS, atol=1e-5)  # not the start
    # The same run as one sampled at those times from the start, array by array.
    again = rb.example8(t_end=1e6, samples=np.linspace(0.0, stop, 1001))
    for name in ("t", "q", "dq", "tau", "u", "event_t", "event_q", "event_kind_code"):
        np.testing.assert_array_equal(getattr(tr, name), getattr(again, name), err_msg=name)
    assert len(rb.example8(t_end=1e6, samples=0).t) == 0  # no samples asked, none given
    # A run that reaches t_end keeps the uniform samples over [0, t_end].
    np.testing.assert_array_equal(rb.example8(2.0, samples=5).t, np.linspace(0.0, 2.0, 5))


def test_example8_warns_once_at_the_caller_when_it_runs_again() -> None:
    wrong = rb.CartesianRobot(8.0, 7.0, 6.0)
    with pytest.warns(Theorem5Warning) as record:
        rb.example8(1e6, nominal=wrong, samples=11)
    assert len(record) == 1 and record[0].filename == __file__


def test_the_docs_state_example8_defaults_as_they_are(monkeypatch: pytest.MonkeyPatch) -> None:
    """docs/internals.md: Example 8's default sample count and bytes, as the refusal prints."""
    text = " ".join((Path(__file__).parents[2] / "docs" / "internals.md").read_text().split())
    claim = "Example 8's defaults (10^5 events, 1001 samples: `robot.example8(10.0)`) need "
    assert claim in text
    need = text.split(claim)[1].split()[0]
    assert len(rb.example8(10.0).t) == 1001
    monkeypatch.setenv("CRUISE_SMC_MEMORY_BUDGET", "1")
    with pytest.raises(cs.MemoryBudgetError, match=f"and 1001 samples needs {need} bytes"):
        rb.example8(10.0)

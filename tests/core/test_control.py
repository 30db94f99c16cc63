"""python-control interop: Axis.from_plant and the runs' to_control."""

from __future__ import annotations

import math
import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt
import numpy as np
import pytest

import cruise_smc as cs
from cruise_smc import digital as dg
from cruise_smc import robot as rb

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from errtools import raises_named

ct = pytest.importorskip("control")

J, B_HAT, TORQUE, BETA, DIST = 0.0206, 0.05, 0.1, 1.0, 0.01


# -- from_plant ---------------------------------------------------------------------------
@pytest.mark.parametrize("gain", [1.0, 2.5])
def test_from_plant_of_k_over_s_js_plus_b(gain: float) -> None:
    plant = ct.tf([gain], [J, B_HAT, 0.0])
    axis = cs.Axis.from_plant(plant, torque=TORQUE, cruise_speed=BETA, disturbance=DIST)
    assert axis.b == pytest.approx(B_HAT / J, rel=1e-12)
    assert axis.alpha == pytest.approx(gain * TORQUE / J, rel=1e-12)
    assert axis.d == pytest.approx(gain * DIST / J, rel=1e-12)
    assert axis.beta == BETA
    if gain == 1.0:
        phys = cs.Axis.from_physical(J, B_HAT, TORQUE, BETA, DIST)
        assert axis.params == pytest.approx(phys.params, rel=1e-12)


def test_from_plant_of_k_over_s_tau_s_plus_1() -> None:
    tau, k = 0.4, 3.0
    s = ct.tf("s")
    axis = cs.Axis.from_plant(k / (s * (tau * s + 1)), torque=2.0, cruise_speed=0.5)
    assert axis.params == pytest.approx((1 / tau, k / tau * 2.0, 0.5, 0.0), rel=1e-12)


def test_from_plant_of_a_state_space() -> None:
    # x1' = x2, x2' = -(b^/J) x2 + (K/J) u, y = x1: the same plant as K/(s (J s + b^)).
    k = 1.7
    ss = ct.ss([[0.0, 1.0], [0.0, -B_HAT / J]], [[0.0], [k / J]], [[1.0, 0.0]], [[0.0]])
    from_ss = cs.Axis.from_plant(ss, torque=TORQUE, cruise_speed=BETA)
    from_tf = cs.Axis.from_plant(ct.tf([k], [J, B_HAT, 0.0]), torque=TORQUE, cruise_speed=BETA)
    assert from_ss.params == pytest.approx(from_tf.params, rel=1e-9)
    # ...and in another realisation (control.ss of the transfer function).
    again = cs.Axis.from_plant(ct.ss(ct.tf([k], [J, B_HAT, 0.0])), torque=TORQUE, cruise_speed=1)
    assert again.params == pytest.approx(from_tf.params, rel=1e-9)


@pytest.mark.parametrize(
    ("plant", "message"),
    [
        (ct.tf([1.0], [1.0, 2.0]), "second-order denominator; found (1)/(1 s + 2)"),
        (ct.tf([1.0, 1.0], [1.0, 2.0, 0.0]), "a constant numerator"),
        (ct.tf([1.0], [1.0, 2.0, 3.0]), "pole at s = 0; found (1)/(1 s^2 + 2 s + 3)"),
        (ct.tf([1.0], [1.0, -2.0, 0.0]), "damping b/J must be > 0, got -2 1/s"),
        (ct.tf([-1.0], [1.0, 2.0, 0.0]), "input gain K/J must be > 0, got -1"),
        (ct.tf([1.0], [1.0, 2.0, 0.0], 0.01), "continuous-time"),
        (ct.tf([[[1.0]], [[1.0]]], [[[1.0, 2.0, 0.0]], [[1.0, 2.0, 0.0]]]), "single-input"),
    ],
)
def test_from_plant_refuses_other_plants(plant: object, message: str) -> None:
    with raises_named(cs.InvalidInputError, "sys", message):
        cs.Axis.from_plant(plant, torque=1.0, cruise_speed=0.1)


def test_from_plant_names_the_arguments() -> None:
    with pytest.raises(TypeError, match=r"sys must be a control\.TransferFunction"):
        cs.Axis.from_plant([1.0, 2.0], torque=1.0, cruise_speed=0.1)
    plant = ct.tf([1.0], [1.0, 2.0, 0.0])
    with pytest.raises(TypeError, match="torque must be a real number"):
        cs.Axis.from_plant(plant, torque="1", cruise_speed=0.1)
    with raises_named(cs.InvalidParameterError, "alpha", "Theorem 5"):  # 1 <= b beta = 2
        cs.Axis.from_plant(plant, torque=1.0, cruise_speed=1.0)


# -- to_control ---------------------------------------------------------------------------
def _labels(resp: object, kind: str) -> list[str]:
    return list(getattr(resp, f"{kind}_labels"))


def test_trajectory_to_control_default_times() -> None:
    axis = cs.Axis.from_physical(J, B_HAT, TORQUE, BETA)
    tr = cs.simulate(axis, (0.5, 1.5), t_end=5.0)
    resp = tr.to_control()
    assert isinstance(resp, ct.TimeResponseData)
    expected = np.unique(np.concatenate([tr.t, np.linspace(0.0, 5.0, 1000)]))
    np.testing.assert_array_equal(resp.time, expected)
    assert set(tr.t) <= set(resp.time)
    np.testing.assert_array_equal(resp.states.T, tr.sample(expected))
    np.testing.assert_array_equal(resp.outputs.T, tr.sample(expected))
    np.testing.assert_array_equal(resp.inputs.reshape(-1), tr.control(expected))
    assert _labels(resp, "state") == ["x1 (rad)", "x2 (rad/s)"]
    assert _labels(resp, "output") == ["x1 (rad)", "x2 (rad/s)"]
    assert _labels(resp, "input") == ["u (rad/s²)"]


def test_trajectory_to_control_given_times_and_errors() -> None:
    tr = cs.simulate(cs.Axis(2.0, 5.0, 1.0), (-1.0, 0.0), t_end=3.0, target=0.5)
    ts = np.linspace(0.0, 3.0, 7)
    resp = tr.to_control(ts)
    np.testing.assert_array_equal(resp.time, ts)
    np.testing.assert_array_equal(resp.states.T, tr.sample(ts))
    np.testing.assert_array_equal(resp.inputs.reshape(-1), tr.control(ts))
    with raises_named(cs.InvalidInputError, "times", "non-decreasing within [0, t_end]"):
        tr.to_control([0.0, 4.0])
    with raises_named(cs.InvalidInputError, "times", "non-decreasing"):
        tr.to_control([1.0, 0.5])
    with raises_named(cs.InvalidInputError, "times", "non-empty 1-D"):
        tr.to_control([[0.0, 1.0]])
    with raises_named(cs.InvalidInputError, "times", "must be finite"):
        tr.to_control([0.0, math.nan])


def test_control_plotting_works_on_a_run() -> None:
    tr = cs.simulate(cs.Axis.from_physical(J, B_HAT, TORQUE, BETA), (0.5, 1.5), t_end=5.0)
    cplt = tr.to_control().plot()
    fig = cplt.figure
    ylabels = [ax.get_ylabel() for ax in fig.axes]
    assert {"x1 (rad)", "x2 (rad/s)", "u (rad/s²)"} <= set(ylabels)
    assert sum(len(ax.get_lines()) for ax in fig.axes) >= 3
    plt.close(fig)


def test_digital_to_control() -> None:
    run = dg.example10()
    resp = run.to_control()
    expected = np.unique(np.concatenate([run.t, np.linspace(0.0, run.t_end, 1000)]))
    np.testing.assert_array_equal(resp.time, expected)
    np.testing.assert_array_equal(resp.states.T, run.sample(expected))
    held = np.searchsorted(run.t, expected, side="right") - 1
    np.testing.assert_array_equal(resp.inputs.reshape(-1), run.u[np.minimum(held, len(run) - 1)])
    # at the sampling instants: the run's own arrays
    at = run.to_control(run.t)
    np.testing.assert_allclose(at.states.T, run.x, rtol=0, atol=1e-12)
    np.testing.assert_array_equal(at.inputs.reshape(-1), run.u)
    assert _labels(resp, "input") == ["u (rad/s²)"]
    assert _labels(resp, "state") == ["x1 (rad)", "x2 (rad/s)"]


def test_digital_to_control_with_backlash_is_at_the_samples() -> None:
    run = dg.simulate(dg.torsional_axis(), (0.5, 1.5), 1.0, backlash=1e-3)
    resp = run.to_control()
    np.testing.assert_array_equal(resp.time, run.t)
    np.testing.assert_array_equal(resp.states.T, run.x)
    with raises_named(cs.InvalidInputError, "times", "must be sampling instants"):
        run.to_control([0.5 * float(run.t[1])])


def test_robot_to_control() -> None:
    tr = rb.example8(t_end=1.0, samples=201)
    resp = tr.to_control()
    np.testing.assert_array_equal(resp.time, tr.t)
    np.testing.assert_array_equal(resp.states.T, np.hstack([tr.q, tr.dq]))
    np.testing.assert_array_equal(resp.inputs.T, tr.tau)
    assert _labels(resp, "state")[:3] == ["q1 (m)", "q2 (m)", "q3 (m)"]
    assert _labels(resp, "state")[3:] == ["dq1 (m/s)", "dq2 (m/s)", "dq3 (m/s)"]
    assert _labels(resp, "input") == ["tau1 (N)", "tau2 (N)", "tau3 (N)"]
    rad = tr.to_control(tr.t[::10], unit="rad")
    np.testing.assert_array_equal(rad.inputs.T, tr.tau[::10])
    assert _labels(rad, "input")[0] == "tau1 (N m)"
    with raises_named(cs.InvalidInputError, "times", "must be sample times of the run"):
        tr.to_control([0.5 * float(tr.t[1])])
    with raises_named(cs.InvalidInputError, "unit", 'must be "m"'):
        tr.to_control(unit="deg")

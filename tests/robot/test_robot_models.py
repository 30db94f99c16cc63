"""cruise_smc.robot.models: each public model holds the core's model object, built with keyword
arguments and validated when built; the objects pickle as their type and constructor
arguments; the core decides whether a nominal model is the plant."""

from __future__ import annotations

import dataclasses
import inspect
import pickle
from typing import Any

import numpy as np
import numpy.typing as npt
import pytest

import cruise_smc as cs
import cruise_smc.robot as rb
from cruise_smc import _core


def inertia3(q: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
    return np.diag([43.686, 27.506, 12.944])


def coriolis3(q: npt.NDArray[np.float64], dq: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
    return np.zeros((3, 3))


def gravity3(q: npt.NDArray[np.float64]) -> list[float]:
    return [0.0, 0.0, 12.944 * 9.81]


MODELS: list[Any] = [
    rb.CartesianRobot(1.0, 2.0, 4.0, 10.0),
    rb.TwoLinkArm(m1=1.2, l1=0.8, lc2=0.3, i2=0.05, g0=9.81, epsilon=0.4),
    rb.TorsionalPlant(0.03, 0.1),
    rb.PythonModel(inertia3, coriolis3, gravity3, 3),
]


def _params(model: Any) -> dict[str, Any]:
    return {f.name: getattr(model, f.name) for f in dataclasses.fields(model) if f.init}


@pytest.mark.parametrize("model", MODELS, ids=lambda m: type(m).__name__)
def test_a_model_holds_the_cores_object_with_its_parameters(model: Any) -> None:
    core = model._model
    params = _params(model)
    names = list(inspect.signature(type(core)).parameters)
    assert names == list(params)  # the core class takes the public class's parameters
    assert core.dof == model.dof
    if isinstance(model, rb.PythonModel):
        # The callables the core calls are the public ones, converted to float64 arrays.
        q = np.zeros(3)
        np.testing.assert_array_equal(core.inertia(q), inertia3(q))
        assert core.gravity(q).dtype == np.float64 and core.gravity(q).shape == (3,)
        assert repr(core) == "CallableModel(dof=3)"
    else:
        assert {n: getattr(core, n) for n in names} == params
        assert (
            repr(core)
            == type(core).__name__ + "(" + ", ".join(f"{n}={v!r}" for n, v in params.items()) + ")"
        )
    # One pickle pattern: the type and its constructor arguments, which rebuild it by keyword.
    cls, args = core.__reduce__()
    assert cls is type(core) and len(args) == len(names)
    again = cls(**dict(zip(names, args, strict=True)))
    assert again.dof == core.dof and repr(again) == repr(core)
    with pytest.raises(AttributeError):
        core.dof = 5
    back = pickle.loads(pickle.dumps(model))
    assert back == model and back is not model and _params(back) == params
    assert type(back._model) is type(core) and back._model is not core


@pytest.mark.parametrize(
    ("build", "name"),
    [
        (lambda: rb.CartesianRobot(m2=-1.0), "m2"),
        (lambda: rb.CartesianRobot(g=-9.81), "g"),
        (lambda: rb.TwoLinkArm(lc1=0.0), "lc1"),
        (lambda: rb.TwoLinkArm(i2=-0.1), "i2"),
        (lambda: rb.TwoLinkArm(epsilon=-1.0), "epsilon"),
        (lambda: rb.TorsionalPlant(inertia=0.0), "inertia"),
        (lambda: rb.TorsionalPlant(damping=-0.05), "damping"),
        (lambda: rb.PythonModel(inertia3, coriolis3, gravity3, 0), "dof"),
        (lambda: _core.TorsionalModel(inertia=np.inf, damping=0.0), "inertia"),
    ],
)
def test_a_parameter_breaking_its_rule_is_refused_when_the_model_is_built(
    build: Any, name: str
) -> None:
    with pytest.raises(cs.InvalidParameterError) as info:
        build()
    assert info.value.name == name and info.value.rule.startswith("must be")
    assert isinstance(info.value, ValueError)


def test_the_core_classes_refuse_what_is_not_a_model() -> None:
    with pytest.raises(TypeError, match="coriolis must be callable, got int"):
        _core.CallableModel(inertia=inertia3, coriolis=1, gravity=gravity3, dof=3)
    with pytest.raises(TypeError):
        _core.CartesianRobotModel(m1=1.0, m2=2.0, m3="3", g=9.81)  # type: ignore[arg-type]
    run = rb.example8(1.0, samples=2)
    with pytest.raises(TypeError, match="nominal"):
        _core.robot_simulate(
            plant=rb.CartesianRobot()._model,
            nominal=(16.18, 14.562, 12.944, 9.81),  # type: ignore[arg-type]
            axes=[(a.b, a.alpha, a.beta) for a in run.axes],
            references=[0.0, 0.0, 0.0],
            disturbance=None,
            q0=np.zeros(3),
            dq0=np.zeros(3),
            t_end=1.0,
            rtol=1e-10,
            atol=1e-12,
            max_events=100,
            max_steps=1000,
            samples=np.zeros(1),
            rest_fraction=0.0,
        )


def test_a_nominal_model_equal_to_the_plant_is_the_perfect_model() -> None:
    """The core decides: a nominal built-in model equal to the plant runs as the plant itself
    (the same run, bit for bit), one that differs in any parameter does not."""
    arm = rb.TwoLinkArm(epsilon=0.3, g0=9.81)
    axes = [cs.Axis(2.0, 3.0, 0.5)] * 2
    kw: dict[str, Any] = {"targets": [1.0, -0.8], "samples": 31}
    perfect = rb.simulate(arm, axes, np.zeros(2), np.zeros(2), 3.0, **kw)
    equal = rb.simulate(
        arm, axes, np.zeros(2), np.zeros(2), 3.0, nominal=rb.TwoLinkArm(epsilon=0.3, g0=9.81), **kw
    )
    assert perfect.status == equal.status == "end"
    for name in ("t", "q", "dq", "tau", "u", "sigma", "event_t", "event_kind_code"):
        np.testing.assert_array_equal(getattr(perfect, name), getattr(equal, name))
    assert perfect.steps == equal.steps
    off = rb.simulate(
        arm, axes, np.zeros(2), np.zeros(2), 3.0, nominal=rb.TwoLinkArm(epsilon=0.3, g0=9.8), **kw
    )
    assert not np.array_equal(off.q, perfect.q)


def test_a_python_model_pickles_and_runs_as_before() -> None:
    model = rb.PythonModel(inertia3, coriolis3, gravity3, 3)
    back = pickle.loads(pickle.dumps(model))
    assert back.inertia is inertia3 and back.dof == 3
    axes = [
        cs.Axis(b, a, s)
        for b, a, s in zip(rb.EXAMPLE8_B, rb.EXAMPLE8_ALPHA, rb.EXAMPLE8_BETA, strict=True)
    ]
    kw: dict[str, Any] = {"targets": list(rb.EXAMPLE8_TARGETS), "samples": 5}
    a = rb.simulate(model, axes, np.zeros(3), np.zeros(3), 2.0, **kw)
    b = rb.simulate(back, axes, np.zeros(3), np.zeros(3), 2.0, **kw)
    np.testing.assert_array_equal(a.q, b.q)
    np.testing.assert_array_equal(a.event_t, b.event_t)


def test_the_equivalent_axes_come_back_by_name() -> None:
    truth, nominal = rb.CartesianRobot(), rb.CartesianRobot(8.0, 7.0, 6.0)
    laws = [
        (b, a, s, 0.0)
        for b, a, s in zip(rb.EXAMPLE8_B, rb.EXAMPLE8_ALPHA, rb.EXAMPLE8_BETA, strict=True)
    ]
    rows = _core.robot_equivalent_axes(truth._model, nominal._model, laws, [0.0, 0.0, 0.0])
    public = rb.equivalent_axes(truth, nominal)
    for row, eq, law, mu, muh in zip(
        rows, public, laws, truth.effective_masses, nominal.effective_masses, strict=True
    ):
        assert row.rho == eq.rho == mu / muh
        assert (row.b, row.alpha, row.beta, row.d) == (eq.b, eq.alpha, eq.beta, eq.d)
        assert row.b == law[0] / row.rho and row.beta == law[2]
        assert row.margin == eq.margin == row.alpha - row.b * row.beta - abs(row.d)
    assert rows[2].d == (nominal.weight - truth.weight) / truth.m3
    assert repr(rows[0]).startswith("EquivalentAxis(b=")


def test_disturbance_profiles_are_core_objects() -> None:
    """A disturbance crosses the binding as the core's profiles, one per coordinate, built by
    name (no kind strings): only a constant profile has a constant value."""

    const = rb.Disturbance.constant([1.0, -2.0, 0.5])
    assert [p.constant_value for p in const._profiles or ()] == [1.0, -2.0, 0.5]
    step = rb.Disturbance.step(0.3, [0.0], [1.0])
    (p,) = step._profiles or ()
    assert isinstance(p, _core.Profile) and p.constant_value is None
    assert "Step" in repr(p) and "0.3" in repr(p)
    wave = rb.Disturbance.sinusoid([1.0, 2.0], 3.0, offset=[0.5, 0.0])
    assert all(q.constant_value is None for q in wave._profiles or ())

"""cruise_smc.design.tune against brute-force grid searches, and its errors."""

from __future__ import annotations

import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt
import numpy as np
import pytest

import cruise_smc as cs
from cruise_smc.design import Scenarios, tune
from cruise_smc.montecarlo import Uniform

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from errtools import raises_named

ALPHA = 4.854


def brute(sc: Scenarios, lo: float, hi: float, outcome: str, q: float | None = None):
    g = np.linspace(lo, hi, 2001)
    res = cs.run_batch(
        sc.x1[:, None],
        sc.x2[:, None],
        b=sc.b[:, None],
        alpha=ALPHA,
        beta=g[None, :],
        d=sc.d[:, None],
        t_end=20.0,
        settle_tol=1e-3 if outcome == "settle" else None,
        stop_at_arrival=outcome == "arrival",
    )
    t = res.settle_time if outcome == "settle" else res.arrival_time
    t = np.where(np.isfinite(t), t, np.inf)
    obj = t.max(axis=0) if q is None else np.quantile(t, q, axis=0, method="higher")
    i = int(np.argmin(obj))
    return g[i], obj[i]


@pytest.fixture(scope="module")
def box() -> Scenarios:
    return Scenarios.box(3, b=(2.0, 3.0), d=(-0.3, 0.3), x1=(0.3, 2.0), x2=0.0)


def test_box_grid() -> None:
    sc = Scenarios.box(2, b=(2.0, 3.0), d=(-0.3, 0.3), x1=1.0, x2=(-1.0, 1.0))
    assert len(sc) == 8
    assert sorted(set(sc.b)) == [2.0, 3.0] and set(sc.x1) == {1.0}


def test_worst_case_settle_matches_brute_force(box: Scenarios) -> None:
    r = tune(box, ALPHA, margin=0.1, outcome="settle", settle_tol=1e-3, t_end=20.0)
    gb, gv = brute(box, r.scan_beta[0], r.scan_beta[-1], "settle")
    # An interior optimum (below the Theorem 5 cap), found by the epigraph SLSQP.
    assert r.beta < 0.95 * r.beta_cap
    assert r.value == pytest.approx(gv, rel=1e-2) and r.value <= gv * (1 + 1e-9)
    assert r.beta == pytest.approx(gb, rel=1e-2)
    assert r.value == pytest.approx(r.times.max(), rel=1e-12)
    # Theorem 5 with the margin in every scenario.
    assert np.all(ALPHA - box.b * r.beta - np.abs(box.d) >= 0.1 * ALPHA * (1 - 1e-9))


def test_worst_case_arrival_sits_on_the_cap(box: Scenarios) -> None:
    # Arrival only gets faster with beta here: the optimum is the Theorem 5 cap.
    r = tune(box, ALPHA, margin=0.1, outcome="arrival", t_end=20.0)
    gb, gv = brute(box, r.scan_beta[0], r.scan_beta[-1], "arrival")
    assert r.value == pytest.approx(gv, rel=1e-2)
    assert r.beta == pytest.approx(r.beta_cap, rel=1e-9) and gb == pytest.approx(r.beta, rel=1e-2)
    assert r.beta_cap == pytest.approx((0.9 * ALPHA - 0.3) / 3.0, rel=1e-12)


def test_quantile_matches_brute_force() -> None:
    sc = Scenarios.draw(
        {"b": Uniform(2.0, 3.0), "d": Uniform(-0.3, 0.3), "x1": Uniform(0.3, 2.0)}, 60, seed=1
    )
    r = tune(sc, ALPHA, outcome="settle", settle_tol=1e-3, quantile=0.9, t_end=20.0)
    gb, gv = brute(sc, r.scan_beta[0], r.scan_beta[-1], "settle", q=0.9)
    assert r.beta == pytest.approx(gb, rel=1e-2)
    assert r.value == pytest.approx(gv, rel=1e-2)
    assert r.value == pytest.approx(np.quantile(r.times, 0.9, method="higher"), rel=1e-12)


def test_torque_limit(box: Scenarios) -> None:
    r = tune(box, 4.0, alpha_max=6.0, outcome="settle", settle_tol=1e-3, t_end=20.0)
    assert 4.0 <= r.alpha <= 6.0 * (1 + 1e-12)
    assert np.all(r.alpha - box.b * r.beta - np.abs(box.d) >= 0.1 * r.alpha * (1 - 1e-9))
    fixed = tune(box, r.alpha, outcome="settle", settle_tol=1e-3, t_end=20.0)
    assert r.value <= fixed.value * (1 + 1e-9)


def test_plot_labels(box: Scenarios) -> None:
    r = tune(box, ALPHA, outcome="settle", settle_tol=1e-3, t_end=20.0, n_scan=11)
    fig = r.plot()
    ax = fig.axes[0]
    assert ax.get_xlabel() == "beta (rad/s)" and ax.get_ylabel() == "settle time (s)"
    plt.close(fig)


@pytest.mark.parametrize(
    ("kwargs", "name", "words"),
    [
        ({"outcome": "speed"}, "outcome", "'speed' is not one of"),
        ({"outcome": "settle"}, "settle_tol", "outcome='settle' needs"),
        ({"margin": 1.0}, "margin", "must lie in [0, 1)"),
        ({"margin": 0.99}, "margin", "no beta > 0 keeps"),
        ({"quantile": 0.0}, "quantile", "must lie in (0, 1]"),
        ({"alpha_max": 1.0}, "alpha_max", "must be finite and >= alpha"),
        ({"n_scan": 2}, "n_scan", "must be >= 3"),
    ],
)
def test_errors(box: Scenarios, kwargs: dict, name: str, words: str) -> None:
    with raises_named(cs.InvalidInputError, name, words):
        tune(box, ALPHA, **kwargs)


def test_the_gain_alpha_is_a_parameter(box: Scenarios) -> None:
    with raises_named(cs.InvalidParameterError, "alpha", "must be finite and > 0"):
        tune(box, -1.0)


def test_scenario_errors() -> None:
    with raises_named(cs.InvalidParameterError, "b", "every b must be > 0"):
        Scenarios.box(2, b=(-1.0, 1.0), x1=1.0)
    with raises_named(cs.InvalidInputError, "x1", "the box needs"):
        Scenarios.box(2, b=2.0)
    with raises_named(cs.InvalidInputError, "speed", "not one of"):
        Scenarios.box(2, b=2.0, x1=1.0, speed=1.0)


@pytest.mark.parametrize("right_slope", [0.0, -1.0])
def test_a_jump_is_bracketed(monkeypatch: pytest.MonkeyPatch, right_slope: float) -> None:
    # A model time with a known jump: T = 2 - beta below beta = 1, 5 from there on; the
    # optimum is the left limit at beta = 1 (1 s, not attained). The scan's best point sits
    # left of the jump. With the true slope 0 on the right, SLSQP stops at the jump itself;
    # with a misleading slope -1 there (the gradient of a scenario that is not the one
    # changing basin), SLSQP ends on the high side and the bisection brings the answer back.
    import importlib
    import types

    tmod = importlib.import_module("cruise_smc.design.tune")  # the module, not the function

    def fake(x1, x2, *, b, alpha, beta, d, target, t_end, settle_tol, stop_at_arrival, **kw):
        beta = np.broadcast_to(beta, np.broadcast_shapes(np.shape(x1), np.shape(beta)))
        t = np.where(beta < 1.0, 2.0 - beta, 5.0)
        g = np.zeros((*t.shape, 4, 7))
        g[..., 2, 4] = np.where(beta < 1.0, -1.0, right_slope)
        return types.SimpleNamespace(arrival_time=t, settle_time=t, gradients=g)

    monkeypatch.setattr(tmod, "run_batch", fake)
    sc = Scenarios.box(2, b=1.0, x1=1.0)
    r = tune(sc, 3.0, margin=0.1, beta_min=0.1, n_scan=11, xtol=1e-9)
    assert ("jump bracketed" in r.message) == (right_slope != 0.0)
    assert r.beta < 1.0 and r.beta == pytest.approx(1.0, abs=1e-8)
    assert r.value == pytest.approx(1.0, abs=1e-8)


def test_a_scenario_grid_or_draw_above_the_budget_is_refused_before_it_is_made() -> None:
    with raises_named(cs.MemoryBudgetError, "levels", "a grid of 1000000^4 scenarios"):
        Scenarios.box(levels=10**6, b=(1, 2), x1=(0, 1), d=(0, 1), x2=(0, 1))
    with raises_named(cs.MemoryBudgetError, "n", "1000000000000 scenarios"):
        Scenarios.draw({"b": 2.0, "x1": 0.0}, 10**12)
    with pytest.raises(TypeError, match="levels must be an integer"):
        Scenarios.box(levels=2.5, b=(1, 2), x1=(0, 1))  # type: ignore[arg-type]

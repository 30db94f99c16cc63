"""Basin margins: state distance and parameter margins against brute force."""

from __future__ import annotations

import dataclasses
import math
import sys
from pathlib import Path

import numpy as np
import pytest

import cruise_smc as cs

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from errtools import raises_named

AXES = [
    cs.Axis(2.0, 5.0, 1.0),
    cs.Axis(1.0, 3.0, 1.0, d=0.4),
    cs.Axis(1.5, 4.0, 0.8, d=-0.6),
]


def _starts(axis: cs.Axis, n: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    s = 3.0 * axis.beta
    return rng.uniform(-s / axis.b * 2, s / axis.b * 2, n), rng.uniform(-s, s, n)


def _brute_distance(axis: cs.Axis, x1: float, x2: float, scale: tuple[float, float]) -> float:
    curves = cs.boundary_curves(axis, (x2 - 12 * axis.beta, x2 + 12 * axis.beta), n=400_001)
    best = math.inf
    for c1, c2 in curves.values():
        d = np.hypot((c1 - x1) / scale[0], (c2 - x2) / scale[1])
        if np.any(np.isfinite(d)):
            best = min(best, float(np.nanmin(d)))
    # the corners (0, +-beta) close the pieces
    for v in (-axis.beta, axis.beta):
        best = min(best, math.hypot(x1 / scale[0], (x2 - v) / scale[1]))
    return best


@pytest.mark.parametrize("k", range(len(AXES)))
def test_state_margin_matches_dense_sampling(k: int) -> None:
    axis = AXES[k]
    x1, x2 = _starts(axis, 25, seed=k)
    scale = (axis.beta / axis.b, axis.beta)
    m = cs.basin_margin(axis, x1, x2)
    assert m.shape == (25,)
    for j in range(25):
        brute = _brute_distance(axis, float(x1[j]), float(x2[j]), scale)
        assert m[j] <= brute + 1e-12
        assert brute - m[j] <= 1e-4 * max(1.0, brute)
    other = cs.basin_margin(axis, x1, x2, scale=(1.0, 2.0))
    brute = _brute_distance(axis, float(x1[0]), float(x2[0]), (1.0, 2.0))
    assert other[0] <= brute + 1e-12 and brute - other[0] <= 1e-4


def _perturbed(axis: cs.Axis, name: str, delta: float) -> cs.Axis:
    if name == "d":
        return dataclasses.replace(axis, d=axis.d + delta * axis.alpha)
    return dataclasses.replace(axis, **{name: getattr(axis, name) * (1.0 + delta)})


def _limit(axis: cs.Axis, name: str, direction: float) -> float:
    b, alpha, beta, d = axis.params
    table = {
        ("b", 1): (alpha - abs(d)) / (b * beta) - 1.0,
        ("b", -1): 0.999,
        ("alpha", 1): math.inf,
        ("alpha", -1): 1.0 - (b * beta + abs(d)) / alpha,
        ("d", 1): (alpha - b * beta - d) / alpha,
        ("d", -1): (alpha - b * beta + d) / alpha,
    }
    return table[(name, int(direction))]


def _labels(axis: cs.Axis, name: str, deltas: np.ndarray, x1: float, x2: float) -> np.ndarray:
    b, alpha, beta, d = (np.full(deltas.shape, v) for v in axis.params)
    if name == "b":
        b = b * (1 + deltas)
    elif name == "alpha":
        alpha = alpha * (1 + deltas)
    else:
        d = d + deltas * axis.alpha
    return cs.classify_analytic({"b": b, "alpha": alpha, "beta": beta, "d": d}, x1, x2)


def _brute_parameter_margin(axis: cs.Axis, name: str, x1: float, x2: float) -> float:
    label = cs.classify_analytic(axis, x1, x2)
    best = math.inf
    for direction in (1.0, -1.0):
        lim = _limit(axis, name, direction)
        # denser near both ends, up to 1 - 1e-6 of the admissible range, or 1e12 (as the core)
        t = np.linspace(0.0, 1.0, 20_001)[1:-1]
        if math.isfinite(lim):
            mags = np.concatenate([lim * t**2, lim * (1.0 - np.geomspace(1e-4, 1e-6, 2000))])
        else:
            t = 0.99 * t
            mags = t**2 / (1.0 - t**2)
            mags = np.concatenate([mags, np.geomspace(mags[-1], 1e12, 4000)])
        labs = _labels(axis, name, direction * mags, x1, x2)
        idx = np.flatnonzero(labs != label)
        if idx.size == 0:
            continue
        hi = float(mags[idx[0]])
        lo = float(mags[idx[0] - 1]) if idx[0] > 0 else 0.0
        for _ in range(200):
            mid = 0.5 * (lo + hi)
            if mid in (lo, hi):
                break
            if _labels(axis, name, np.array([direction * mid]), x1, x2)[0] != label:
                hi = mid
            else:
                lo = mid
        best = min(best, hi)
    return best


@pytest.mark.parametrize("k", range(len(AXES)))
def test_parameter_margins_match_bisection_on_classify_analytic(k: int) -> None:
    axis = AXES[k]
    x1, x2 = _starts(axis, 15, seed=10 + k)
    margins = cs.parameter_margins(axis, x1, x2)
    assert set(margins) == {"b", "alpha", "d"}
    for name, m in margins.items():
        for j in range(15):
            brute = _brute_parameter_margin(axis, name, float(x1[j]), float(x2[j]))
            got = abs(float(m[j]))
            if math.isinf(brute):
                assert math.isinf(got), (name, j, got)
            else:
                assert got == pytest.approx(brute, rel=1e-9, abs=1e-14), (name, j)


@pytest.mark.parametrize("k", range(len(AXES)))
def test_perturbing_by_the_margin_flips_the_basin(k: int) -> None:
    axis = AXES[k]
    x1, x2 = _starts(axis, 30, seed=20 + k)
    labels = cs.classify_analytic(axis, x1, x2)
    flipped = 0
    for name, m in cs.parameter_margins(axis, x1, x2).items():
        for j in range(30):
            delta = float(m[j])
            if not math.isfinite(delta):
                continue
            before = _perturbed(axis, name, delta * (1 - 1e-9))
            after = _perturbed(axis, name, delta * (1 + 1e-9))
            assert cs.classify_analytic(before, x1[j], x2[j]) == labels[j], (name, j)
            assert cs.classify_analytic(after, x1[j], x2[j]) != labels[j], (name, j)
            flipped += 1
    assert flipped > 0


@pytest.mark.parametrize("k", range(len(AXES)))
def test_a_start_on_a_boundary_has_margin_zero(k: int) -> None:
    axis = AXES[k]
    curves = cs.boundary_curves(axis, (-3 * axis.beta, 3 * axis.beta), n=61, target=0.5)
    for name, (c1, c2) in curves.items():
        ok = np.isfinite(c1) & (np.abs(c1 - 0.5) > 1e-3)
        assert ok.any(), name
        m = cs.basin_margin(axis, c1[ok], c2[ok], target=0.5)
        assert np.all(m <= 1e-12), name
        pm = cs.parameter_margins(axis, c1[ok], c2[ok], target=0.5)
        smallest = np.minimum.reduce([np.abs(v) for v in pm.values()])
        assert np.all(smallest <= 1e-9), name


def test_sigma00_and_shapes() -> None:
    axis = AXES[0]
    pm = cs.parameter_margins(axis, [[0.0, 0.0]], [[0.5, -1.0]])
    assert pm["b"].shape == (1, 2)
    assert np.all(np.isinf(pm["alpha"]))
    assert cs.basin_margin(axis, 0.0, np.array([0.2, 1.0])).shape == (2,)
    assert cs.basin_margin(axis, 0.0, 1.0) == 0.0


def test_errors_name_the_argument() -> None:
    axis = AXES[0]
    with pytest.raises(TypeError, match="axis"):
        cs.basin_margin((2.0, 5.0, 1.0), 0.0, 0.0)  # type: ignore[arg-type]
    with raises_named(cs.InvalidInputError, "x1", "must be finite"):
        cs.basin_margin(axis, np.nan, 0.0)
    with raises_named(cs.InvalidInputError, "x2", "must be finite"):
        cs.parameter_margins(axis, 0.0, np.inf)
    with raises_named(cs.InvalidInputError, "scale"):
        cs.basin_margin(axis, 0.0, 0.0, scale=(1.0, -1.0))
    with pytest.raises(TypeError, match="scale"):
        cs.basin_margin(axis, 0.0, 0.0, scale=3.0)  # type: ignore[arg-type]
    with raises_named(cs.InvalidInputError, "x1, x2", "broadcast"):
        cs.basin_margin(axis, [1.0, 2.0], [1.0, 2.0, 3.0])
    with pytest.raises(TypeError, match="target"):
        cs.parameter_margins(axis, 0.0, 0.0, target="0")  # type: ignore[arg-type]


def test_chunked_calls_equal_one_start_at_a_time_and_memory_is_checked_first() -> None:
    from cruise_smc import margin

    ax = cs.Axis(2.0, 3.0, 0.5)
    n = margin.CHUNK * 2 + 7  # three chunks, the last one short
    x1 = np.linspace(-2.5, 2.5, n)
    x2 = np.linspace(1.5, -1.5, n)
    whole = cs.parameter_margins(ax, x1, x2)
    dist = cs.basin_margin(ax, x1, x2)
    for k in (0, margin.CHUNK - 1, margin.CHUNK, n - 1):
        one = cs.parameter_margins(ax, x1[k], x2[k])
        assert all(np.array_equal(whole[p][k], one[p]) for p in ("b", "alpha", "d"))
        assert dist[k] == cs.basin_margin(ax, x1[k], x2[k])
    with raises_named(cs.MemoryBudgetError, "x1", "margins of 1000 starts") as info:
        cs.parameter_margins(ax, np.zeros(1000), 0.0, memory_budget=1000)
    assert info.value.budget == 1000
    with raises_named(cs.MemoryBudgetError, "x1"):
        cs.basin_margin(ax, np.zeros(1000), 0.0, memory_budget=1000)

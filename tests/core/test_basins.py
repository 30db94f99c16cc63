"""Basins: exact classification equals the analytic formulas of SPEC §4; maps and plots."""

from __future__ import annotations

import sys
from pathlib import Path

import matplotlib
import numpy as np
import pytest

import cruise_smc as cs

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from errtools import raises_named

matplotlib.use("Agg")


def _near_boundary(
    params: tuple[float, float, float, float], x1: np.ndarray, x2: np.ndarray
) -> np.ndarray:
    """Points whose analytic label changes within a relative 1e-9 box."""
    base = cs.classify_analytic(params, x1, x2)
    h = 1e-9 * np.maximum(np.hypot(x1, x2), params[2])
    near = np.zeros(x1.shape, dtype=bool)
    for a, b in [(-1, 0), (1, 0), (0, -1), (0, 1), (1, 1), (-1, -1), (1, -1), (-1, 1)]:
        near |= cs.classify_analytic(params, x1 + a * h, x2 + b * h) != base
    return near


@pytest.mark.parametrize("d_frac", [0.0, 0.6, -0.45])
def test_simulated_labels_equal_analytic_labels(d_frac: float) -> None:
    rng = np.random.default_rng(11)
    for _ in range(4):
        b, beta = rng.uniform(0.2, 4.0), rng.uniform(0.2, 2.5)
        d = d_frac * b * beta
        alpha = (b * beta + abs(d)) * rng.uniform(1.02, 3.0)
        params = (b, alpha, beta, d)
        x1 = rng.uniform(-4 * beta, 4 * beta, 100_000)
        x2 = rng.uniform(-3 * beta, 3 * beta, 100_000)
        sim = cs.classify(params, x1, x2)
        ana = cs.classify_analytic(params, x1, x2)
        bad = sim != ana
        assert np.all(_near_boundary(params, x1[bad], x2[bad]))
        assert bad.sum() <= 5
        assert np.all(np.bincount(ana, minlength=3) > 100)


def test_target_shifts_the_basins(torsional: cs.Axis) -> None:
    x1 = np.linspace(-3, 3, 301)
    a = cs.classify(torsional, x1 + 1.5, 0.3, target=1.5)
    b = cs.classify(torsional, x1, 0.3)
    np.testing.assert_array_equal(a, b)
    np.testing.assert_array_equal(cs.classify_analytic(torsional, x1 + 1.5, 0.3, target=1.5), b)


def test_classify_accepts_dicts_and_rejects_garbage(torsional: cs.Axis) -> None:
    p = {"b": torsional.b, "alpha": torsional.alpha, "beta": 1.0}
    assert cs.classify(p, 2.0, 0.0).item() == cs.Basin.GAMMA_R
    with raises_named(cs.InvalidInputError, "axis_or_params", "unknown parameter names"):
        cs.classify({"b": 1.0, "alpha": 3.0, "beta": 1.0, "gamma": 2.0}, 0.0, 0.0)
    with pytest.raises(TypeError, match="axis_or_params must be an Axis"):
        cs.classify("torsional", 0.0, 0.0)
    with raises_named(cs.InvalidInputError, "on_invalid"):
        cs.classify_analytic(torsional, 0.0, 0.0, on_invalid="skip")
    flagged = cs.classify_analytic((1.0, [3.0, 0.5], 1.0), 1.0, 0.0, on_invalid="flag")
    assert flagged.tolist() == [cs.Basin.GAMMA_R, cs.UNDECIDED]


def test_basin_map_and_plot(torsional: cs.Axis, tmp_path: object) -> None:
    m = cs.basin_map(torsional, np.linspace(-3, 3, 121), np.linspace(-2, 2, 81))
    assert m.labels.shape == (81, 121)
    ana = cs.basin_map(torsional, m.x1, m.x2, method="analytic")
    assert np.count_nonzero(m.labels != ana.labels) <= 2
    fr = m.fractions()
    assert sum(fr.values()) == pytest.approx(1.0)
    assert fr[cs.Basin.GAMMA_R] == pytest.approx(fr[cs.Basin.GAMMA_L], abs=0.02)
    da = m.to_xarray()
    assert da.dims == ("x2", "x1")
    assert int(da.sel(x1=3.0, x2=0.0)) == cs.Basin.GAMMA_R
    ax = m.plot()
    assert len(ax.lines) >= 4
    # The boundary gamma2+ passes through the corner (0, -beta).
    c1, c2 = m.boundaries()["gamma2+"]
    i = np.nanargmin(np.abs(c2 + 1.0))
    assert abs(c1[i]) < 0.05
    with raises_named(cs.InvalidInputError, "method"):
        cs.basin_map(torsional, m.x1, m.x2, method="guess")
    with raises_named(cs.InvalidInputError, "x1, x2", "1-D grids"):
        cs.basin_map(torsional, [[0.0]], m.x2)


@pytest.mark.parametrize(
    ("params", "target", "box"),
    [
        ((0.05 / 0.0206, 0.1 / 0.0206, 1.0, 0.0), 0.0, ((-3.0, 3.0), (-3.0, 3.0))),
        ((2.0, 5.0, 1.0, 1.2), 0.5, ((-2.0, 4.0), (-2.5, 1.5))),
        ((1.0, 2.0, 0.8, -0.7), -1.0, ((-3.5, 0.5), (-0.5, 2.5))),
    ],
)
def test_area_fractions_match_a_fine_analytic_grid(
    params: tuple[float, float, float, float],
    target: float,
    box: tuple[tuple[float, float], tuple[float, float]],
) -> None:
    axis = cs.Axis(*params)
    exact = cs.area_fractions(axis, box[0], box[1], target=target)
    # Cell-centred grid of the analytic labels: its fractions converge to the areas (the
    # error is of the order of the boundary length times the cell size).
    n = 1500
    (x_lo, x_hi), (y_lo, y_hi) = box
    gx = x_lo + (x_hi - x_lo) * (np.arange(n) + 0.5) / n
    gy = y_lo + (y_hi - y_lo) * (np.arange(n) + 0.5) / n
    labels = cs.classify_analytic(axis, gx[None, :], gy[:, None], target=target)
    for basin in cs.Basin:
        frac = np.count_nonzero(labels == basin) / labels.size
        assert exact[basin] == pytest.approx(frac, abs=1e-4), basin
    assert sum(exact.values()) == pytest.approx(1.0, abs=1e-12)
    assert min(exact.values()) > 0.0


def test_area_fractions_reject_an_empty_box(torsional: cs.Axis) -> None:
    with raises_named(cs.InvalidInputError, "x1_range, x2_range", "increasing"):
        cs.area_fractions(torsional, (1.0, -1.0), (-1.0, 1.0))
    with raises_named(cs.InvalidInputError, "x1_range, x2_range", "finite"):
        cs.area_fractions(torsional, (0.0, 1.0), (0.0, float("inf")))


def test_classify_names_the_first_non_finite_input_at_its_flat_index() -> None:
    axis = cs.Axis(2.0, 5.0, 1.0)
    x1 = np.linspace(-1.0, 1.0, 5)[None, :]
    x2 = np.linspace(-1.0, 1.0, 3)[:, None]
    with raises_named(cs.InvalidInputError, "x1", "non-finite value at flat index 2"):
        cs.classify(axis, np.where(np.arange(5) == 2, np.nan, x1), x2)
    with raises_named(cs.InvalidInputError, "x2", "non-finite value at flat index 10"):
        cs.classify(axis, x1, np.where(np.arange(3)[:, None] == 2, np.inf, x2))
    with raises_named(cs.InvalidParameterError, "b", "non-finite value at flat index 0"):
        cs.classify((float("nan"), 5.0, 1.0), x1, x2)
    with raises_named(cs.InvalidInputError, "target", "non-finite value at flat index 5"):
        cs.classify(axis, x1, x2, target=np.array([[0.0], [np.nan], [0.0]]))

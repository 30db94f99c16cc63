"""Basin probabilities of a random start (``cs.basin_probabilities``, ``f(theta)``): 40-digit
mpmath quadrature of the gamma boundaries of SPEC §4, the scipy quadrature ``area_fractions``
used before, Monte Carlo of the analytic labels, and the API's shapes and refusals."""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Any

import mpmath as mp
import numpy as np
import pytest
from scipy import stats
from scipy.integrate import quad

import cruise_smc as cs
from cruise_smc import _core
from cruise_smc.montecarlo import Normal, Uniform

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from errtools import raises_named

Params = tuple[float, float, float, float]
LawT = tuple[str, float, float]


def reference(params: Params, target: float, x1: LawT, x2: LawT, dps: int = 40) -> list[float]:
    """``P(Gamma_r), P(Gamma_l), P(T)`` by mpmath at ``dps`` digits, from SPEC §4 directly: the
    sections ``[r(y), inf)`` and ``(-inf, l(y)]`` of the basins at velocity ``y`` (with the
    spec's clips), integrated over ``y`` against the laws, split at ``+-beta``, 0 and every
    point where a section meets a box edge (found on a float grid, refined by bisection)."""
    with mp.workdps(dps):
        b, alpha, beta, d = (mp.mpf(v) for v in params)
        big_a, big_b = alpha - d, alpha + d

        def cp(level: Any, y: Any) -> Any:  # gamma+ = level solved for x1
            return (level + big_a * mp.log((b * y + big_a) / (b * beta + big_a))) / b**2 - (
                y - beta
            ) / b

        def cm(level: Any, y: Any) -> Any:  # gamma- = level solved for x1
            return (level - big_b * mp.log((big_b - b * y) / (b * beta + big_b))) / b**2 - (
                y + beta
            ) / b

        g_plus = b * (-2 * beta) - big_a * mp.log((big_a - b * beta) / (big_a + b * beta))
        g_minus = b * (2 * beta) + big_b * mp.log((big_b - b * beta) / (big_b + b * beta))

        def r(y: Any) -> Any:
            if y > beta:
                return cp(g_plus, y)
            return max(mp.mpf(0), cp(g_plus, y) if y > -beta else cm(0, y))

        def left(y: Any) -> Any:
            if y < -beta:
                return cm(g_minus, y)
            return min(mp.mpf(0), cm(g_minus, y) if y < beta else cp(0, y))

        t = mp.mpf(target)
        if x1[0] == "uniform":
            lo, hi = mp.mpf(x1[1]) - t, mp.mpf(x1[2]) - t

            def surv(c: Any) -> Any:
                return min(max((hi - c) / (hi - lo), 0), 1)

            def cdf(c: Any) -> Any:
                return min(max((c - lo) / (hi - lo), 0), 1)

            levels = [lo, hi, mp.mpf(0)]
        else:
            m1, s1 = mp.mpf(x1[1]) - t, mp.mpf(x1[2])

            def surv(c: Any) -> Any:
                return mp.ncdf(-(c - m1) / s1)

            def cdf(c: Any) -> Any:
                return mp.ncdf((c - m1) / s1)

            levels = [mp.mpf(0)]
        if x2[0] == "uniform":
            ylo, yhi = mp.mpf(x2[1]), mp.mpf(x2[2])

            def dens(y: Any) -> Any:
                return 1 / (yhi - ylo)
        else:
            my, sy = mp.mpf(x2[1]), mp.mpf(x2[2])
            ylo, yhi = my - 12 * sy, my + 12 * sy

            def dens(y: Any) -> Any:
                return mp.npdf(y, my, sy)

        cuts = {ylo, yhi} | {k for k in (-beta, beta, mp.mpf(0)) if ylo < k < yhi}
        grid = [ylo + (yhi - ylo) * k / 3000 for k in range(3001)]
        for fn in (r, left):
            vals = [fn(y) for y in grid]
            for lev in levels:
                for i in range(3000):
                    fa, fb = vals[i] - lev, vals[i + 1] - lev
                    if fa * fb < 0:
                        a, c = grid[i], grid[i + 1]
                        for _ in range(4 * dps):
                            mid = (a + c) / 2
                            if ((fn(mid) - lev) < 0) == (fa < 0):
                                a = mid
                            else:
                                c = mid
                        cuts.add((a + c) / 2)
        pts = sorted(cuts)
        if x2[0] == "normal":
            pts = [mp.ninf, *pts[1:-1], mp.inf]
        pr = mp.quad(lambda y: dens(y) * surv(r(y)), pts)
        pl = mp.quad(lambda y: dens(y) * cdf(left(y)), pts)
        return [float(pr), float(pl), float(1 - pr - pl)]


def quad_area_fractions(
    params: Params, target: float, box: tuple[tuple[float, float], ...], epsabs: float = 1e-14
) -> list[float]:
    """The previous ``area_fractions``: scipy ``quad`` of the core's section lengths
    (``smc_core::basin::row_lengths``) with breakpoints at ``-+beta``."""
    (lo, hi), (y_lo, y_hi) = ((v - target for v in box[0]), box[1])
    beta = params[2]
    breaks = [v for v in (-beta, beta) if y_lo < v < y_hi] or None
    area = (hi - lo) * (y_hi - y_lo)
    out = []
    for k in (0, 1):
        value, _ = quad(
            lambda y, k=k: _core.basin_row_lengths(params, y, lo, hi)[k],
            y_lo,
            y_hi,
            points=breaks,
            limit=400,
            epsabs=epsabs,
        )
        out.append(value / area)
    return [*out, 1.0 - out[0] - out[1]]


def random_cases(n: int, seed: int) -> list[tuple[Params, float, tuple[tuple[float, float], ...]]]:
    """Parameters with d and target, alpha up to 3x above Theorem 5's bound, random boxes."""
    rng = np.random.default_rng(seed)
    cases = []
    for _ in range(n):
        b, beta = rng.uniform(0.3, 3.0), rng.uniform(0.2, 2.0)
        d = float(rng.uniform(-1.0, 1.0)) if rng.random() < 0.7 else 0.0
        alpha = (b * beta + abs(d)) * rng.uniform(1.03, 3.0)
        target = float(rng.uniform(-1.0, 1.0))
        lo, ylo = rng.uniform(-4.0, 2.0, 2)
        box = ((lo, lo + rng.uniform(0.2, 5.0)), (ylo, ylo + rng.uniform(0.2, 5.0)))
        cases.append(((b, alpha, beta, d), target, box))
    return cases


def probabilities(params: Params, target: float, x1: Any, x2: Any) -> np.ndarray:
    return cs.basin_probabilities(np.array([*params, target]), x1, x2)


def test_one_box_matches_the_40_digit_quadrature() -> None:
    params, target, box = (2.0, 5.0, 1.0, 0.4), 0.3, ((-2.5, 3.0), (-1.7, 2.2))
    got = probabilities(params, target, *box)
    want = reference(params, target, ("uniform", *box[0]), ("uniform", *box[1]), dps=30)
    assert np.abs(got - want).max() < 1e-13, (got, want)


@pytest.mark.slow
@pytest.mark.timeout(900)
def test_fifty_boxes_match_the_40_digit_quadrature_and_the_scipy_one() -> None:
    # The closed forms agree with 40 digits to rounding in all 50 cases. scipy's quad
    # (epsabs=1e-14, breakpoints at -+beta only) agrees to 1e-12 where it is itself that
    # accurate; elsewhere (a kink where a section meets a box edge, which it is not told of)
    # it is off by up to 3e-8 without a warning, and the whole difference is quad's error.
    worst, quad_off = 0.0, 0
    for params, target, box in random_cases(50, seed=29):
        got = probabilities(params, target, *box)
        want = np.array(reference(params, target, ("uniform", *box[0]), ("uniform", *box[1])))
        worst = max(worst, float(np.abs(got - want).max()))
        old = np.array(quad_area_fractions(params, target, box))
        quad_error = float(np.abs(old - want).max())
        assert np.abs(got - old).max() <= quad_error + 1e-15
        quad_off += quad_error > 1e-12
    assert worst < 1e-14, worst
    assert quad_off < 25, quad_off


@pytest.mark.slow
@pytest.mark.timeout(900)
@pytest.mark.parametrize("kinds", ["normal-uniform", "uniform-normal", "normal-normal"])
def test_normal_starts_match_the_40_digit_quadrature(kinds: str) -> None:
    k1, k2 = kinds.split("-")
    worst = 0.0
    for params, target, box in random_cases(12, seed=290 + len(k1) + 3 * len(k2)):
        laws = []
        for kind, (lo, hi) in zip((k1, k2), box, strict=True):
            laws.append(
                (kind, lo, hi) if kind == "uniform" else (kind, (lo + hi) / 2, (hi - lo) / 4)
            )
        x1 = Uniform(*laws[0][1:]) if k1 == "uniform" else Normal(*laws[0][1:])
        x2 = Uniform(*laws[1][1:]) if k2 == "uniform" else Normal(*laws[1][1:])
        got = probabilities(params, target, x1, x2)
        want = reference(params, target, laws[0], laws[1])
        worst = max(worst, float(np.abs(got - want).max()))
    assert worst < 1e-12, worst


def test_monte_carlo_of_the_analytic_labels_agrees() -> None:
    # Normal position and velocity, a disturbance and a target: the fraction of 400,000
    # analytic labels lies within 5 standard errors of each probability.
    params, target = (1.6, 4.0, 0.9, -0.5), 0.4
    x1, x2 = Normal(0.2, 1.1), Normal(-0.3, 0.8)
    p = probabilities(params, target, x1, x2)
    rng = np.random.default_rng(5)
    n = 400_000
    labels = cs.classify_analytic(
        params, rng.normal(0.2, 1.1, n), rng.normal(-0.3, 0.8, n), target=target
    )
    freq = np.bincount(labels, minlength=3) / n
    assert np.all(np.abs(freq - p) <= 5 * np.sqrt(p * (1 - p) / n)), (freq, p)


def test_area_fractions_are_the_probabilities_of_a_uniform_box() -> None:
    axis = cs.Axis(0.05 / 0.0206, 0.1 / 0.0206, 1.0)
    fr = cs.area_fractions(axis, (-3.0, 3.0), (-3.0, 3.0), target=0.25)
    p = cs.basin_probabilities(axis, (-3.0, 3.0), (-3.0, 3.0), target=0.25)
    assert [fr[k] for k in cs.Basin] == list(p)
    old = quad_area_fractions(axis.params, 0.25, ((-3.0, 3.0), (-3.0, 3.0)))
    assert np.abs(p - old).max() < 1e-12


def test_shapes_targets_and_law_kinds() -> None:
    axis = cs.Axis(2.0, 5.0, 1.0, 0.3)
    one = cs.basin_probabilities(axis, (-3, 3), (-2, 2), target=0.5)
    assert one.shape == (3,)
    rows = np.array([[2.0, 5.0, 1.0, 0.3, 0.5], [2.0, 6.0, 1.0, 0.3, 0.5]])
    many = cs.basin_probabilities(rows, (-3, 3), (-2, 2))
    assert many.shape == (2, 3)
    np.testing.assert_array_equal(many[0], one)
    assert cs.basin_probabilities(rows[0, :4], (-3, 3), (-2, 2), target=0.5).tolist() == list(one)
    # The same laws in every accepted spelling give the same numbers.
    for x1 in ((-3, 3), [-3.0, 3.0], Uniform(-3, 3), stats.uniform(loc=-3, scale=6)):
        assert cs.basin_probabilities(axis, x1, (-2, 2), target=0.5).tolist() == list(one)
    norm = cs.basin_probabilities(axis, Normal(0.1, 0.7), (-2, 2))
    assert cs.basin_probabilities(axis, stats.norm(0.1, 0.7), (-2, 2)).tolist() == list(norm)
    # A fixed start is its analytic label; a fixed velocity the section of the box.
    p = cs.basin_probabilities(axis, 2.5, -0.4)
    assert p[cs.classify_analytic(axis, 2.5, -0.4)] == 1.0
    section = _core.basin_row_lengths(axis.params, 0.7, -3.0, 3.0)
    p = cs.basin_probabilities(axis, (-3, 3), 0.7)
    assert p[:2] == pytest.approx(np.array(section) / 6.0, abs=1e-15)
    assert p.sum() == pytest.approx(1.0, abs=1e-15)


def test_invalid_rows_are_flagged_or_named() -> None:
    rows = np.array([[2.0, 5.0, 1.0, 0.0], [2.0, 1.0, 1.0, 0.0], [2.0, 5.0, 1.0, np.nan]])
    p = cs.basin_probabilities(rows, (-3, 3), (-2, 2), on_invalid="flag")
    assert np.isfinite(p[0]).all() and np.isnan(p[1:]).all()
    with raises_named(cs.InvalidInputError, "params", "row 1 is invalid", "alpha > b*beta"):
        cs.basin_probabilities(rows, (-3, 3), (-2, 2))
    probs, valid = cs.basin_probability.probability_rows(
        rows[:, 0], rows[:, 1], 1.0, rows[:, 3], 0.0, (-3, 3), (-2, 2)
    )
    assert valid.tolist() == [True, False, False] and probs.shape == (3, 3)


@pytest.mark.parametrize(
    ("call", "cls", "name"),
    [
        (
            lambda: cs.basin_probabilities(cs.Axis(2, 5, 1), (3, -3), (-2, 2)),
            cs.InvalidInputError,
            "x1",
        ),
        (
            lambda: cs.basin_probabilities(cs.Axis(2, 5, 1), (-3, 3), (0, np.inf)),
            cs.InvalidInputError,
            "x2",
        ),
        (
            lambda: cs.basin_probabilities(np.ones((2, 3)), (-3, 3), (-2, 2)),
            cs.InvalidInputError,
            "params",
        ),
        (
            lambda: cs.basin_probabilities(np.ones(5), (-3, 3), (-2, 2), target=1.0),
            cs.InvalidInputError,
            "target",
        ),
        (
            lambda: cs.basin_probabilities(cs.Axis(2, 5, 1), (-3, 3), (-2, 2), on_invalid="x"),
            cs.InvalidInputError,
            "on_invalid",
        ),
        (
            lambda: cs.basin_probabilities(cs.Axis(2, 5, 1), (-3, 3), (-2, 2), threads=0),
            cs.InvalidInputError,
            "threads",
        ),
        (
            lambda: cs.basin_probabilities(np.ones((100, 4)), (-3, 3), (-2, 2), memory_budget=100),
            cs.MemoryBudgetError,
            "params",
        ),
    ],
)
def test_bad_arguments_are_named(call: Any, cls: type[cs.InvalidArgumentError], name: str) -> None:
    with raises_named(cls, name):
        call()


def test_unsupported_laws_are_type_errors() -> None:
    with pytest.raises(TypeError, match="x2 must be a"):
        cs.basin_probabilities(cs.Axis(2, 5, 1), (-3, 3), stats.expon())
    with pytest.raises(TypeError, match="params must be"):
        cs.basin_probabilities("axis", (-3, 3), (-2, 2))

"""Monte Carlo sweeps: reproducibility, fractions against exact areas, intervals, maps."""

from __future__ import annotations

import math
import sys
from pathlib import Path

import matplotlib
import numpy as np
import pytest
from scipy import stats

import cruise_smc as cs
from cruise_smc import montecarlo as mc

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from errtools import refused

matplotlib.use("Agg")


def _spec(axis: cs.Axis) -> dict[str, object]:
    return {
        "x1": mc.Uniform(-2, 2),
        "x2": mc.Uniform(-2, 2),
        "b": axis.b,
        "alpha": axis.alpha,
        "beta": axis.beta,
    }


@pytest.mark.parametrize("method", ["random", "sobol", "lhs"])
def test_samples_depend_only_on_seed_and_index(method: str, torsional: cs.Axis) -> None:
    s = mc.Sampler(_spec(torsional), seed=5, n=20_000, method=method)
    whole = s.uniforms(0, 20_000)
    assert whole.shape == (20_000, 2)
    for a, b in [(0, 1), (3, 4099), (4095, 12_289), (19_000, 20_000)]:
        np.testing.assert_array_equal(s.uniforms(a, b), whole[a:b])
    other = mc.Sampler(_spec(torsional), seed=6, n=20_000, method=method).uniforms(0, 100)
    assert not np.array_equal(other, whole[:100])


def test_sweep_is_independent_of_chunks_and_threads(torsional: cs.Axis) -> None:
    kw = {"seed": 2, "t_end": 3.0, "settle_tol": 1e-2, "progress": False}
    a = mc.monte_carlo(_spec(torsional), 30_000, chunk_size=30_000, threads=1, **kw)
    b = mc.monte_carlo(_spec(torsional), 30_000, chunk_size=4_000, threads=2, **kw)
    for (_, x), (_, y) in zip(a.outcomes.arrays(), b.outcomes.arrays(), strict=True):
        assert np.array_equal(x, y, equal_nan=True)
    for k in a.inputs:
        np.testing.assert_array_equal(a.inputs[k], b.inputs[k])
    assert a.completed.all()
    assert set(a.inputs) == {"x1", "x2"}


@pytest.mark.parametrize("method", ["random", "sobol"])
def test_basin_fractions_match_the_exact_area(method: str, torsional: cs.Axis) -> None:
    # Exact area fractions of the box [-2, 2]^2 from a fine analytic grid (cell centres).
    g = (np.arange(2000) + 0.5) / 2000 * 4 - 2
    labels = cs.classify_analytic(torsional, g[None, :], g[:, None])
    area = np.bincount(labels.ravel(), minlength=3) / labels.size
    res = mc.monte_carlo(
        _spec(torsional), 100_000, seed=9, method=method, stop_at_arrival=True, progress=False
    )
    for basin, p in res.basin_fractions(confidence=0.999).items():
        assert p.low <= area[basin] <= p.high, (basin, p, area[basin])
        assert p.n == 100_000
    cp = res.basin_fractions(method="clopper-pearson")[cs.Basin.T]
    assert cp.low < cp.estimate < cp.high


def test_intervals_against_known_values() -> None:
    lo, hi = mc.clopper_pearson_interval(0, 10, 0.95)
    assert lo == 0.0
    assert hi == pytest.approx(1 - 0.025 ** (1 / 10), rel=1e-12)
    lo, hi = mc.wilson_interval(5, 10, 0.95)
    z = stats.norm.ppf(0.975)
    half = z * np.sqrt(0.25 / 10 + z * z / 400) / (1 + z * z / 10)
    assert (lo, hi) == pytest.approx((0.5 - half, 0.5 + half), rel=1e-12)
    lo, hi = mc.wilson_interval(0, 0)
    assert np.isnan(lo)
    assert np.isnan(hi)


def test_parameter_uncertainty_and_robustness_map(torsional: cs.Axis) -> None:
    spec = {
        "x1": 1.0,
        "x2": 0.0,
        "b": mc.relative(torsional.b, 0.5),
        "alpha": stats.norm(torsional.alpha, 0.5),
        "beta": 1.0,
    }
    res = mc.monte_carlo(spec, 5_000, seed=4, t_end=5.0, settle_tol=1e-2, progress=False)
    # Rows breaking alpha > b*beta are flagged, not fatal, and excluded from fractions.
    invalid = res.outcomes.status == cs.RunStatus.INVALID
    assert np.array_equal(invalid, res.inputs["alpha"] <= res.inputs["b"] * 1.0)
    assert invalid.any()
    settle = res.fraction("settle", within=4.0)
    assert settle.n == np.count_nonzero(~invalid)
    assert 0.5 < settle.estimate <= 1.0
    assert res.times("settle").size == np.count_nonzero(res.success("settle"))
    qs = res.quantiles("settle", (0.1, 0.5, 0.9))
    assert qs[0.1] <= qs[0.5] <= qs[0.9] <= 5.0
    assert qs[0.5] == pytest.approx(np.median(res.times("settle")))
    m1 = res.robustness_map("b", metric="settle", within=4.0, bins=8)
    assert m1.fraction.shape == (8,)
    assert m1.n.sum() == settle.n
    m2 = res.robustness_map("b", "alpha", metric="cruise", bins=5)
    assert m2.fraction.shape == (5, 5)
    m1.plot()
    m2.plot()
    df = res.to_pandas()
    assert {"b", "alpha", "basin", "settle_time"} <= set(df.columns)
    with pytest.raises(ValueError, match="not an uncertain input"):
        res.robustness_map("beta")
    with pytest.raises(ValueError, match="metric must be"):
        res.fraction("fast")


def test_interrupted_sweep_keeps_completed_chunks(
    torsional: cs.Axis, monkeypatch: pytest.MonkeyPatch
) -> None:
    real = mc.run_chunk
    seen: list[int] = []

    def interrupting(sampler: mc.Sampler, options: mc.SweepOptions, s: int, e: int) -> dict:
        seen.append(s)
        if len(seen) == 4:  # the first call validates the options on one sample
            raise KeyboardInterrupt
        return real(sampler, options, s, e)

    monkeypatch.setattr(mc, "run_chunk", interrupting)
    res = mc.monte_carlo(
        _spec(torsional), 10_000, seed=1, chunk_size=4096, stop_at_arrival=True, progress=False
    )
    assert res.n_completed == 8192
    assert res.outcomes.interrupted
    assert np.all(res.outcomes.status[8192:] == cs.RunStatus.NOT_RUN)
    assert res.basin_fractions()[cs.Basin.T].n == 8192


@pytest.mark.parametrize(
    ("spec", "kwargs", "exc", "what"),
    [
        ({"x2": None}, {}, ValueError, "spec must give x2"),
        ({"speed": 1.0}, {}, ValueError, "unknown inputs"),
        ({"b": "fast"}, {}, TypeError, "spec['b'] must be a real number"),
        ({}, {"method": "halton"}, ValueError, "method must be one of"),
        ({}, {"seed": -1}, cs.InvalidInputError, "seed: must be >= 0"),
        ({}, {"n": 0}, cs.InvalidInputError, "n: must be >= 1 (the number of samples), got 0"),
        ({}, {"n": -1}, cs.InvalidInputError, "n: must be >= 1 (the number of samples), got -1"),
        ({}, {"chunk_size": 0}, ValueError, "chunk_size must be >= 1"),
        ({}, {"t_end": None}, cs.InvalidInputError, "t_end: needs a stopping rule"),
    ],
)
def test_sweep_errors(
    torsional: cs.Axis,
    spec: dict[str, object],
    kwargs: dict[str, object],
    exc: type[Exception],
    what: str,
) -> None:
    # None removes an input from the valid spec.
    full = {k: v for k, v in {**_spec(torsional), **spec}.items() if v is not None}
    args: dict[str, object] = {"n": 10, "seed": 0, "t_end": 1.0, "progress": False}
    args.update(kwargs)
    with refused(exc, what):
        mc.monte_carlo(full, **args)  # type: ignore[arg-type]


def test_distribution_checks() -> None:
    with pytest.raises(ValueError, match="high > low"):
        mc.Uniform(1.0, 1.0)
    with pytest.raises(ValueError, match="std > 0"):
        mc.Normal(0.0, 0.0)
    with pytest.raises(ValueError, match="kind must be"):
        mc.relative(1.0, 0.1, "cauchy")
    u = np.array([0.025, 0.5, 0.975])
    np.testing.assert_allclose(mc.Normal(1.0, 2.0).ppf(u), stats.norm(1.0, 2.0).ppf(u))


def test_resume_refuses_another_sweep(torsional: cs.Axis) -> None:
    spec = {
        "x1": mc.Uniform(-2, 2),
        "x2": 0.0,
        "b": torsional.b,
        "alpha": torsional.alpha,
        "beta": 1.0,
    }
    done = mc.monte_carlo(spec, 64, seed=1, t_end=1.0, chunk_size=16, progress=False)
    again = mc.monte_carlo(spec, 64, seed=1, t_end=1.0, chunk_size=16, resume=done)
    assert np.array_equal(again.outcomes.t_final, done.outcomes.t_final)
    with pytest.raises(TypeError, match="resume must be a SweepResult, got dict"):
        mc.monte_carlo(spec, 64, seed=1, t_end=1.0, resume={})
    with pytest.raises(ValueError, match="another spec, n, seed or method"):
        mc.monte_carlo(spec, 64, seed=2, t_end=1.0, resume=done)
    with pytest.raises(ValueError, match="other stopping rules"):
        mc.monte_carlo(spec, 64, seed=1, t_end=2.0, resume=done)


def test_invalid_reasons_name_the_first_rule_each_sample_breaks() -> None:
    """The core's order: finite parameters, b > 0, beta > 0, Theorem 5, a finite state."""
    spec = {
        "x1": mc.Uniform(-1, 1),
        "x2": 0.0,
        "b": mc.Choice((1.0, -1.0, 0.0, 2.0)),
        "alpha": mc.Choice((5.0, 0.5)),
        "beta": mc.Choice((1.0, -2.0)),
    }
    sw = mc.monte_carlo(spec, 400, seed=2, t_end=1.0, progress=False)
    reasons = sw.invalid_reasons()
    assert sum(reasons.values()) == sw.n_completed - int(np.count_nonzero(sw.valid))
    b, alpha, beta = (sw.column(k) for k in ("b", "alpha", "beta"))
    want = {
        "b > 0": int(np.count_nonzero(b <= 0)),
        "beta > 0": int(np.count_nonzero((b > 0) & (beta <= 0))),
        "alpha > b*beta + |d| (Theorem 5)": int(
            np.count_nonzero((b > 0) & (beta > 0) & (alpha <= b * beta))
        ),
    }
    assert reasons == want and min(want.values()) > 0
    np.testing.assert_array_equal(sw.column("x2"), np.zeros(400))
    np.testing.assert_array_equal(sw.column("d"), np.zeros(400))
    with pytest.raises(ValueError, match="'period' is not an input"):
        sw.column("period")
    # A state whose error x1 - target overflows is not finite: the last rule.
    far = {"x1": mc.Uniform(1e308, 1.7e308), "x2": 0.0, "b": 1.0, "alpha": 5.0, "beta": 1.0}
    sw = mc.monte_carlo({**far, "target": -1e308}, 8, seed=1, t_end=1.0, progress=False)
    assert sw.invalid_reasons() == {"x1, x2, target finite": 8}
    assert mc.monte_carlo(_spec(cs.Axis(1, 5, 1)), 8, seed=1, t_end=1.0).invalid_reasons() == {}


def test_a_proportion_prints_distinct_bounds_distinct() -> None:
    lo, hi = mc.INTERVALS["wilson"](100000, 100000, 0.95)
    p = mc.Proportion(100000, 100000, float(lo), float(hi), 0.95, "wilson")
    assert 0.99996 < p.low < 0.999965 and p.high == 1.0
    assert str(p) == "1.00000 [0.99996, 1.00000] (95% wilson, 100000/100000)"
    assert str(mc.Proportion(37, 74, 0.39, 0.61, 0.95, "wilson")).startswith(
        "0.5000 [0.3900, 0.6100]"
    )
    tight = mc.Proportion(1, 3, 1 / 3 - 1e-9, 1 / 3 + 1e-9, 0.95, "wilson")
    assert str(tight).startswith("0.333333333 [0.333333332, 0.333333334] ")
    empty = str(mc.Proportion(0, 0, math.nan, math.nan, 0.95, "wilson"))
    assert empty == "no samples (0/0): the fraction is undefined"
    assert mc.distinct_decimals([1.0, 1.0]) == 4  # equal values need no more
    assert mc.distinct_decimals([0.0, 1e-11]) == 11
    assert mc.distinct_decimals([0.0, 2e-13]) == 4  # closer than 1e-12: alike
    # Rounding noise on a bound of 1 (as the docs' sweep of 20000 settled runs has) is no
    # reason for 12 decimals.
    noisy = mc.Proportion(20000, 20000, 0.999807963944, 1.0 - 1e-16, 0.95, "wilson")
    assert str(noisy).startswith("1.0000 [0.9998, 1.0000] ")

"""Digital sweeps (``cruise_smc.digital.monte_carlo`` and the core's batch): determinism and
equality with single runs, invalid rows, the shared options checked once and named like those of
``simulate``, drawn parameters, choices, integer inputs, configs, and rows that combine Coulomb
friction and backlash."""

from __future__ import annotations

import math
import subprocess
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

import matplotlib
import numpy as np
import pytest

import cruise_smc as cs
import cruise_smc.digital as dg
from cruise_smc.digital.sweep import _noise_seeds
from cruise_smc.errors import InvalidRowsWarning
from cruise_smc.montecarlo import Choice, Normal, Sampler, Uniform
from cruise_smc.sweepconfig import load_config

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from errtools import raises_named

matplotlib.use("Agg")

SWEEP = {
    "x1": 0.5,
    "x2": 1.5,
    "b": 2.427,
    "alpha": 4.854,
    "beta": 1.0,
    "period": Uniform(1e-3, 8e-3),
    "coulomb": Uniform(0.0, 0.5),
    "counts_per_rev": 16000,
    "noise_std": 1e-4,
}


def test_sweep_is_deterministic_and_matches_single_runs() -> None:
    a = dg.monte_carlo(SWEEP, 40, seed=3, t_end=3.0, chunk_size=7)
    b = dg.monte_carlo(SWEEP, 40, seed=3, t_end=3.0, chunk_size=40, threads=1)
    for k in dg.METRIC_NAMES:
        np.testing.assert_array_equal(a.metrics[k], b.metrics[k])
    assert sorted(a.inputs) == ["coulomb", "period"]
    assert np.all(a.status == 0)
    # Row 11 again as a single run (its noise seed is a function of (seed, i) only).
    i = 11
    seed = int(_noise_seeds(3, i, i + 1)[0])
    axis = cs.Axis(2.427, 4.854, 1.0)
    tr = dg.simulate(
        axis,
        (0.5, 1.5),
        3.0,
        period=float(a.inputs["period"][i]),
        coulomb=float(a.inputs["coulomb"][i]),
        counts_per_rev=16000,
        noise_std=1e-4,
        seed=seed,
    )
    assert tr.metrics().position_bound == a.metrics["position_bound"][i]
    c = dg.monte_carlo(SWEEP, 40, seed=4, t_end=3.0)
    assert not np.array_equal(c.metrics["position_bound"], a.metrics["position_bound"])
    q = a.quantiles("position_bound")
    assert q.shape == (3,) and q[0] <= q[1] <= q[2]
    assert len(a.to_pandas()) == 40


def test_sweep_flags_invalid_rows_and_checks_its_spec() -> None:
    spec: dict[str, Any] = dict(SWEEP, period=Uniform(-1e-3, 8e-3), observer="difference")
    sw = dg.monte_carlo(spec, 32, seed=0, t_end=1.0)
    bad = sw.inputs["period"] <= 0
    assert bad.any() and np.all(sw.status[bad] == 4) and np.all(sw.status[~bad] == 0)
    assert np.all(np.isnan(sw.metrics["position_bound"][bad]))
    with pytest.raises(ValueError, match="unknown inputs"):
        dg.monte_carlo(dict(SWEEP, stiffness=0.1), 4, seed=0, t_end=1.0)
    with pytest.raises(ValueError, match="observer"):
        dg.monte_carlo(dict(SWEEP, observer="kalman"), 4, seed=0, t_end=1.0)
    with pytest.raises(ValueError, match="must give b"):
        dg.monte_carlo({k: v for k, v in SWEEP.items() if k != "b"}, 4, seed=0, t_end=1.0)


def test_sweep_over_backlash() -> None:
    spec = dict(SWEEP, coulomb=0.0, backlash=Uniform(0.0, 0.05))
    sw = dg.monte_carlo(spec, 16, seed=2, t_end=2.0, load_fraction=0.3)
    assert np.all(sw.status == 0)
    i = 5
    tr = dg.simulate(
        cs.Axis(2.427, 4.854, 1.0),
        (0.5, 1.5),
        2.0,
        period=float(sw.inputs["period"][i]),
        backlash=float(sw.inputs["backlash"][i]),
        load_fraction=0.3,
        counts_per_rev=16000,
        noise_std=1e-4,
        seed=int(_noise_seeds(2, i, i + 1)[0]),
    )
    assert tr.metrics().velocity_bound == sw.metrics["velocity_bound"][i]


def test_a_run_too_long_for_memory_is_a_value_error_naming_what_it_needs(
    torsional: cs.Axis,
) -> None:
    # 49 s at 1 us: 49e6 samples, 113 B each (5.5 GB stored), beyond the default bound.
    assert dg.DEFAULT_MAX_SAMPLES * 113 < 500e6
    with raises_named(
        cs.InvalidInputError,
        "period",
        "needs 49000000 samples",
        "5.537e9 bytes",
        "`max_samples`",
        "`period`",
    ):
        dg.simulate(torsional, (0.5, 1.5), 49.0, period=1e-6)
    # The same row in a batch is flagged (or raised), never an abort.
    cols = {k: np.array([SWEEP_DEFAULTS[k]], dtype=np.float64) for k in dg.INPUT_NAMES}
    cols["period"] = np.array([4.42e-3, 1e-6])
    metrics = np.zeros(2 * len(dg.METRIC_NAMES))
    status = np.full(2, 9, dtype=np.uint8)
    _core_batch(cols, 0, metrics, status, 49.0, flag_invalid=True)
    assert list(status) == [0, 4]
    with raises_named(cs.InvalidInputError, "inputs", "row 1 is invalid", "max_samples"):
        _core_batch(cols, 0, metrics, status, 49.0, flag_invalid=False)


def _core_batch(
    cols: dict[str, np.ndarray],
    start: int,
    metrics: np.ndarray,
    status: np.ndarray,
    t_end: float,
    *,
    flag_invalid: bool = True,
    **shared: Any,
) -> tuple[list[tuple[int, int]], bool]:
    """The core's batch with the default shared settings (``shared`` overrides them)."""
    kwargs: dict[str, Any] = {
        "gain": dg.DEFAULT_GAIN,
        "u_max": None,
        "max_samples": dg.DEFAULT_MAX_SAMPLES,
        "load_fraction": 0.5,
        "measure": "motor",
        "window": 0.5,
        "band": 0.1,
        "threads": 1,
        **shared,
    }
    return cs._core.digital_run_batch(
        cols, start, metrics, status, t_end=t_end, flag_invalid=flag_invalid, **kwargs
    )


SWEEP_DEFAULTS = {
    "x1": 0.5,
    "x2": 1.5,
    "b": 2.427,
    "alpha": 4.854,
    "beta": 1.0,
    "d": 0.0,
    "target": 0.0,
    "period": 4.42e-3,
    "counts_per_rev": 0.0,
    "coulomb": 0.0,
    "backlash": 0.0,
    "noise_std": 0.0,
    "delay": 0.0,
    "observer": 0.0,
    "seed": 0.0,
}


def test_a_batch_start_past_the_rows_raises_naming_start() -> None:
    cols = {k: np.array([SWEEP_DEFAULTS[k]], dtype=np.float64) for k in dg.INPUT_NAMES}
    cols["x1"] = np.linspace(0.0, 1.0, 100)
    metrics = np.zeros(16 * len(dg.METRIC_NAMES))
    status = np.zeros(16, dtype=np.uint8)
    for start in (2**64 - 8, 90):
        with raises_named(cs.InvalidInputError, "start"):
            _core_batch(cols, start, metrics, status, 1.0)
    _core_batch(cols, 84, metrics, status, 1.0)
    assert np.all(status == 0)


def test_the_batch_columns_are_named_and_the_shared_settings_checked_by_the_core() -> None:
    cols = {k: np.array([SWEEP_DEFAULTS[k]], dtype=np.float64) for k in dg.INPUT_NAMES}
    metrics, status = np.zeros(len(dg.METRIC_NAMES)), np.zeros(1, dtype=np.uint8)
    assert _core_batch(cols, 0, metrics, status, 0.1) == ([(0, 1)], False)
    with raises_named(
        cs.InvalidInputError, "inputs", 'column "seed" is missing (the columns are x1'
    ):
        _core_batch({k: v for k, v in cols.items() if k != "seed"}, 0, metrics, status, 0.1)
    with raises_named(cs.InvalidInputError, "inputs", '"x3" is not a column'):
        _core_batch({**cols, "x3": cols["x1"]}, 0, metrics, status, 0.1)
    with raises_named(cs.InvalidInputError, "measure", "must be 'motor' or 'load'"):
        _core_batch(cols, 0, metrics, status, 0.1, measure="gearbox")
    with raises_named(cs.InvalidParameterError, "load_fraction"):
        _core_batch(cols, 0, metrics, status, 0.1, load_fraction=1.5)


AX = dg.torsional_axis()


BASE: dict[str, Any] = {"x1": 0.5, "x2": 1.5, "b": AX.b, "alpha": AX.alpha, "beta": AX.beta}


def _refusal(call: Any) -> tuple[type, str, str]:
    """The class, name and rule of the error ``call()`` raises."""
    with pytest.raises(cs.InvalidArgumentError) as err:
        call()
    return type(err.value), err.value.name, err.value.rule


@pytest.mark.parametrize(
    ("options", "spec", "name", "words"),
    [
        ({"gain": (-200.0, 0.0)}, {}, "gain", "poles of A - K C are"),
        ({"t_end": -1.0}, {}, "t_end", "must be > 0"),
        ({"u_max": 0.0}, {}, "u_max", "must be > 0"),
        ({"max_samples": 0}, {}, "period", "max_samples = 0"),
        ({}, {"coulomb": -0.1}, "coulomb", "must be >= 0"),
        ({}, {"backlash": 0.01, "coulomb": 0.1}, "coulomb", "cannot be combined"),
        ({}, {"backlash": -0.01}, "backlash", "must be >= 0"),
        ({"load_fraction": 1.5}, {"backlash": 0.01}, "load_fraction", "must lie in (0, 1)"),
        ({}, {"period": 2.0}, "period", "longer than the horizon"),
        ({}, {"noise_std": -1e-3}, "noise_std", "must be >= 0"),
        ({"measure": "shaft"}, {}, "measure", "must be 'motor' or 'load'"),
    ],
)
def test_sweep_checks_shared_options_once_with_the_errors_of_simulate(
    options: dict[str, Any], spec: dict[str, Any], name: str, words: str
) -> None:
    kw = {"t_end": 1.0, **options}
    got = _refusal(lambda: dg.monte_carlo({**BASE, **spec}, 8, seed=0, **kw))
    t_end = kw.pop("t_end")
    want = _refusal(lambda: dg.simulate(AX, (0.5, 1.5), t_end, **kw, **spec))
    assert want[1] == name and words in want[2]
    assert got == want


def test_sweep_names_the_axis_and_the_gain_for_drawn_parameters() -> None:
    # A constant parameter that makes every axis invalid, whatever the drawn ones.
    with raises_named(cs.InvalidParameterError, "beta", "beta is the cruise speed magnitude"):
        dg.monte_carlo({**BASE, "b": Uniform(1.0, 3.0), "beta": -1.0}, 8, seed=0, t_end=1.0)
    with raises_named(cs.InvalidParameterError, "alpha", "alpha > b*beta"):
        dg.monte_carlo({**BASE, "b": Uniform(1.0, 3.0), "alpha": -1.0}, 8, seed=0, t_end=1.0)
    # k1 <= 0 and k2 <= k1²: unstable for every b > 0, named with the poles at the median b.
    with raises_named(cs.InvalidParameterError, "gain", "poles of A - K C are", "every b > 0"):
        dg.monte_carlo({**BASE, "b": Uniform(1.0, 3.0)}, 8, seed=0, t_end=1.0, gain=(-200.0, 0.0))
    # k1 = -3, k2 = 10: stable only for 3 < b < 10/3, so the rows decide, one by one.
    sw = dg.monte_carlo(
        {**BASE, "b": Uniform(2.0, 4.0), "alpha": 9.0}, 64, seed=1, t_end=0.2, gain=(-3.0, 10.0)
    )
    b = sw.inputs["b"]
    stable = (b - 3.0 > 0) & (-3.0 * b + 10.0 > 0)
    assert 0 < np.count_nonzero(stable) < 64
    np.testing.assert_array_equal(sw.status, np.where(stable, 0, 4))
    # The gain is shared only by the runs that use it: an ideal observer ignores it.
    ideal = dg.monte_carlo({**BASE, "observer": "ideal"}, 4, seed=0, t_end=1.0, gain=(-200, 0))
    assert np.all(ideal.status == 0)
    # load_fraction is shared: checked even when the backlash is drawn (or 0).
    for spec in (BASE, {**BASE, "backlash": Uniform(0.0, 0.01), "coulomb": Uniform(0, 1)}):
        with raises_named(cs.InvalidParameterError, "load_fraction", "the load's share"):
            dg.monte_carlo(spec, 4, seed=0, t_end=1.0, load_fraction=1.5)


def test_choice_is_a_deterministic_discrete_distribution() -> None:
    c = Choice((1, 2, 3), (0.0, 1.0, 3.0))
    q = np.array([0.0, 0.2499, 0.25, 0.9999, 1.0])
    np.testing.assert_array_equal(c.ppf(q), [2.0, 2.0, 3.0, 3.0, 3.0])
    np.testing.assert_allclose(c.probabilities, [0.0, 0.25, 0.75])
    assert c.support == (2.0, 3.0)
    trailing = Choice((5, 6, 7), (1.0, 1.0, 0.0))
    assert set(trailing.ppf(np.linspace(0.0, 1.0, 1001))) == {5.0, 6.0}
    assert Choice((True, False)).values == (1.0, 0.0)
    sampler = Sampler({**BASE, "x1": c}, seed=3, n=20000)
    x1 = sampler.draw(0, 20000)["x1"]
    assert abs(np.mean(x1 == 3.0) - 0.75) < 0.015 and not np.any(x1 == 1.0)
    np.testing.assert_array_equal(x1[100:200], sampler.draw(100, 200)["x1"])
    with pytest.raises(ValueError, match="at least one value"):
        Choice(())
    with pytest.raises(ValueError, match="one weight per value"):
        Choice((1, 2), (1.0,))
    with pytest.raises(ValueError, match="not all 0"):
        Choice((1, 2), (1.0, -1.0))
    with pytest.raises(TypeError, match="Choice value"):
        Choice((None,))  # type: ignore[arg-type]
    with pytest.raises(TypeError, match="names"):
        Sampler({**BASE, "x1": Choice(("a", "b"))}, seed=0, n=4)


def test_integer_inputs_can_be_swept() -> None:
    sw = dg.monte_carlo({**BASE, "counts_per_rev": Uniform(1000, 20000)}, 8, seed=0, t_end=1.0)
    counts = sw.inputs["counts_per_rev"]
    assert np.all(sw.status == 0)
    np.testing.assert_array_equal(counts, np.rint(counts))
    assert np.all((counts >= 1000) & (counts <= 20000)) and len(set(counts)) == 8
    spec = {
        **BASE,
        "counts_per_rev": Choice((0, 4000, 16000)),
        "observer": Choice(("discrete", "difference", "ideal"), (1.0, 1.0, 2.0)),
        "delay": Choice((False, True)),
        "noise_std": 1e-4,
    }
    sw = dg.monte_carlo(spec, 24, seed=5, t_end=1.0)
    assert np.all(sw.status == 0)
    assert set(sw.inputs["counts_per_rev"]) <= {0.0, 4000.0, 16000.0}
    assert set(sw.inputs["observer"]) == {0.0, 2.0, 3.0}
    assert set(sw.inputs["delay"]) == {0.0, 1.0}
    for i in (0, 7, 19):
        c = int(sw.inputs["counts_per_rev"][i])
        tr = dg.simulate(
            AX,
            (0.5, 1.5),
            1.0,
            counts_per_rev=c,
            observer=dg.OBSERVERS[int(sw.inputs["observer"][i])],
            delay=bool(sw.inputs["delay"][i]),
            noise_std=1e-4,
            seed=int(_noise_seeds(5, i, i + 1)[0]),
        )
        m = tr.metrics()
        assert m.position_bound == sw.metrics["position_bound"][i]
        assert m.total_variation == sw.metrics["total_variation"][i]
    with pytest.raises(TypeError, match=r"delay is discrete.*Choice"):
        dg.monte_carlo({**BASE, "delay": Uniform(0, 1)}, 4, seed=0, t_end=1.0)
    with pytest.raises(TypeError, match="observer is discrete"):
        dg.monte_carlo({**BASE, "observer": Normal(1, 1)}, 4, seed=0, t_end=1.0)
    with pytest.raises(ValueError, match="observer must be one of"):
        dg.monte_carlo({**BASE, "observer": Choice(("ideal", "kalman"))}, 4, seed=0, t_end=1.0)
    with pytest.raises(ValueError, match="observer code"):
        dg.monte_carlo({**BASE, "observer": 7}, 4, seed=0, t_end=1.0)
    with pytest.raises(ValueError, match="delay must be 0 or 1"):
        dg.monte_carlo({**BASE, "delay": Choice((0, 2))}, 4, seed=0, t_end=1.0)
    with pytest.raises(ValueError, match="counts_per_rev must be an integer"):
        dg.monte_carlo({**BASE, "counts_per_rev": 1.5}, 4, seed=0, t_end=1.0)
    with pytest.raises(TypeError, match="counts_per_rev values must be numbers"):
        dg.monte_carlo({**BASE, "counts_per_rev": Choice(("many",))}, 4, seed=0, t_end=1.0)
    # A negative drawn resolution is a bad row, named by the core, not an error of the sweep.
    neg = dg.monte_carlo({**BASE, "counts_per_rev": Uniform(-2000, 2000)}, 16, seed=0, t_end=1.0)
    np.testing.assert_array_equal(neg.status, np.where(neg.inputs["counts_per_rev"] < 0, 4, 0))


def test_a_sweep_config_takes_choices(tmp_path: Path) -> None:
    path = tmp_path / "d.toml"
    path.write_text(
        'engine = "digital"\nn = 6\n[inputs]\nx1 = 0.5\nx2 = 1.5\nb = 2.427\nalpha = 4.854\n'
        "beta = 1.0\ncounts_per_rev = {uniform = [1000, 2000]}\n"
        'observer = {choice = ["ideal", 1], weights = [3, 1]}\n'
        "delay = {choice = [0, 1]}\n[run]\nt_end = 1.0\n"
    )
    cfg = load_config(path)
    assert cfg.spec["observer"] == Choice(("ideal", 1.0), (3.0, 1.0))
    assert cfg.spec["delay"] == Choice((0.0, 1.0))
    sw = dg.monte_carlo(cfg.spec, cfg.n, seed=cfg.seed, **cfg.options)
    assert np.all(sw.status == 0) and set(sw.inputs["observer"]) <= {1.0, 3.0}
    path.write_text(path.read_text().replace("weights = [3, 1]", "weights = [3]"))
    with pytest.raises(ValueError, match=r"inputs\.observer: Choice needs one weight per value"):
        load_config(path)
    path.write_text(path.read_text().replace('"ideal"', '"kalman"'))
    with pytest.raises(
        ValueError, match=r"inputs\.observer\.choice\.0: must be a number or one of \["
    ):
        load_config(path)


def test_metrics_refuse_a_window_shorter_than_one_period(torsional: cs.Axis) -> None:
    tr = dg.simulate(torsional, (0.5, 1.5), 1.0, period=0.01, observer="ideal")
    with raises_named(cs.InvalidInputError, "window", "shorter than one period"):
        tr.metrics(window=1e-3)
    # One whole period: the bound is that of the exact envelope of the periods in the window.
    for w in (0.01, 0.02, 0.05):
        m = tr.metrics(window=w)
        late = tr.t >= (1.0 - w) * 1.0
        assert np.count_nonzero(late) >= 1
        assert m.position_bound == np.max(np.abs(tr.envelope[late, :2]))
        assert m.velocity_bound == np.max(np.abs(tr.envelope[late, 2:]))
        assert m.position_bound > 0
    # In a sweep: a constant period longer than the window raises, a drawn one flags its row.
    with raises_named(cs.InvalidInputError, "window", "shorter than one period"):
        dg.monte_carlo({**BASE, "period": 0.01}, 4, seed=0, t_end=1.0, window=1e-3)
    sw = dg.monte_carlo({**BASE, "period": Uniform(0.1, 0.9)}, 16, seed=0, t_end=1.0)
    short = sw.inputs["period"] > 0.5
    assert short.any() and not short.all()
    np.testing.assert_array_equal(sw.status, np.where(short, 4, 0))
    assert np.all(np.isnan(sw.metrics["position_bound"][short]))
    assert np.all(sw.metrics["position_bound"][~short] > 0)


def test_observer_poles_validate_b_and_the_period() -> None:
    with raises_named(cs.InvalidInputError, "period", "must be > 0"):
        dg.observer_poles(AX, period=0)
    with raises_named(cs.InvalidInputError, "period", "must be > 0"):
        dg.observer_poles(AX, period=-1)
    with raises_named(cs.InvalidParameterError, "b", "must be > 0"):
        dg.observer_poles(-1.0)
    with raises_named(cs.InvalidParameterError, "b", "must be finite"):
        dg.observer_poles(math.nan)
    # Unstable gains are reported, not refused: this is the diagnostic.
    cont, disc = dg.observer_poles(1.0, (-3.0, 4.0), period=0.1)
    np.testing.assert_allclose(sorted(cont.real), [1.0, 1.0])  # l² - 2 l + 1
    assert disc is not None
    np.testing.assert_allclose(disc, np.exp(cont * 0.1), rtol=1e-14)


def test_threads_and_times_are_named(torsional: cs.Axis) -> None:
    with pytest.raises(TypeError, match="threads must be an integer"):
        dg.monte_carlo(BASE, 4, seed=0, t_end=1.0, threads="2")
    with raises_named(cs.InvalidInputError, "threads", "must be between 1 and 256"):
        dg.monte_carlo(BASE, 4, seed=0, t_end=1.0, threads=0)
    tr = dg.simulate(torsional, (0.5, 1.5), 0.1, period=0.01, observer="ideal")
    with pytest.raises(TypeError, match="times must be real numbers"):
        tr.sample(["a"])
    with raises_named(cs.InvalidInputError, "times", "must be a scalar or 1-D"):
        tr.sample([[0.0, 0.1], [0.05]])
    np.testing.assert_array_equal(tr.sample(0.0)[0], tr.x[0])


def test_quantiles_of_an_all_invalid_sweep_are_nan_of_the_shape_of_q() -> None:
    sw = dg.monte_carlo({**BASE, "period": Uniform(-2e-3, -1e-3)}, 6, seed=0, t_end=1.0)
    assert np.all(sw.status == 4)
    q = sw.quantiles("position_bound")  # filterwarnings = error: no RuntimeWarning either
    assert q.shape == (3,) and np.all(np.isnan(q))
    assert sw.quantiles("position_bound", 0.5).shape == ()
    assert sw.quantiles("position_bound", [[0.1, 0.2]]).shape == (1, 2)
    with pytest.raises(ValueError, match="q must lie in"):
        sw.quantiles("position_bound", 1.5)
    ok = dg.monte_carlo({**BASE, "period": Uniform(1e-3, 2e-3)}, 6, seed=0, t_end=1.0)
    vals = ok.metrics["position_bound"]
    np.testing.assert_allclose(ok.quantiles("position_bound", (0.0, 1.0)), [vals.min(), vals.max()])
    # time_to_cruise is NaN where no sample reaches the cruise band: ignored, no warning.
    never = dg.monte_carlo({**BASE, "x1": 0.0, "x2": 0.0}, 4, seed=0, t_end=1.0)
    assert np.all(never.status == 0) and np.all(np.isnan(never.metrics["time_to_cruise"]))
    assert np.all(np.isnan(never.quantiles("time_to_cruise")))


def test_counts_zero_is_unquantized_everywhere_and_variation_is_never_negative_zero(
    torsional: cs.Axis,
) -> None:
    zero = dg.simulate(torsional, (0.5, 1.5), 1.0, counts_per_rev=0, seed=0)
    none = dg.simulate(torsional, (0.5, 1.5), 1.0, counts_per_rev=None, seed=0)
    assert zero.settings.counts_per_rev is None
    np.testing.assert_array_equal(zero.y, none.y)
    np.testing.assert_array_equal(zero.y, zero.x[:, 0])  # unquantized, noiseless
    sw = dg.monte_carlo({**BASE, "counts_per_rev": 0.0}, 2, seed=0, t_end=1.0)
    seed = int(_noise_seeds(0, 1, 2)[0])
    tr = dg.simulate(AX, (0.5, 1.5), 1.0, counts_per_rev=0, seed=seed)
    assert tr.metrics().position_bound == sw.metrics["position_bound"][1]
    one = dg.simulate(torsional, (0.5, 1.5), 0.01, period=0.01, observer="ideal")
    tv = one.metrics(window=1.0).total_variation
    assert tv == 0.0 and math.copysign(1.0, tv) == 1.0
    sw = dg.monte_carlo({**BASE, "period": 1.0}, 2, seed=0, t_end=1.0, window=1.0)
    assert np.all(np.copysign(1.0, sw.metrics["total_variation"]) == 1.0)


@pytest.mark.parametrize(("kwargs"), [{"window": 0.0}, {"window": 2.0}, {"band": 1.5}])
def test_sweep_checks_window_and_band_as_the_metrics_do(kwargs: dict[str, float]) -> None:
    tr = dg.simulate(AX, (0.5, 1.5), 1.0)
    want = _refusal(lambda: tr.metrics(**kwargs))
    assert want[1] == next(iter(kwargs))
    assert want == _refusal(lambda: dg.monte_carlo(BASE, 4, seed=0, t_end=1.0, **kwargs))


DEFECT_SPEC = {"x1": 0.5, "x2": 1.5, "b": 2.427, "alpha": 4.854, "beta": 1.0, "period": 2e-3}


@pytest.mark.parametrize(
    ("coulomb", "backlash"),
    [
        (Uniform(0.0, 0.2), Uniform(0.0, 0.01)),  # 0 has probability 0
        (0.1, Uniform(1e-3, 1e-2)),
        (Choice((0.1, 0.2)), 0.01),
    ],
)
def test_a_sweep_whose_every_row_combines_coulomb_and_backlash_is_refused(
    coulomb: Any, backlash: Any
) -> None:
    """The model has no Coulomb friction with backlash (a run with both is refused): every
    row of such a sweep would be invalid, so the sweep is refused before any run."""
    with pytest.raises(ValueError, match="inputs coulomb and backlash: Coulomb friction and "):
        dg.monte_carlo(
            {**DEFECT_SPEC, "coulomb": coulomb, "backlash": backlash}, 8, seed=1, t_end=0.5
        )
    with raises_named(cs.InvalidParameterError, "coulomb", "cannot be combined"):
        dg.simulate(
            cs.Axis(2.427, 4.854, 1.0), (0.5, 1.5), 0.5, period=2e-3, coulomb=0.1, backlash=0.01
        )


def test_a_sweep_whose_some_rows_combine_them_warns_and_flags_those() -> None:
    spec = {**DEFECT_SPEC, "coulomb": Choice((0.0, 0.1), (1, 3)), "backlash": Uniform(1e-3, 1e-2)}
    with pytest.warns(
        InvalidRowsWarning, match=r"the rows that draw both nonzero \(a fraction 0\.75"
    ):
        sw = dg.monte_carlo(spec, 40, seed=1, t_end=0.5)
    both = sw.inputs["coulomb"] != 0
    assert 0 < both.sum() < 40
    np.testing.assert_array_equal(sw.status == 4, both)
    # One defect alone, or both possibly 0: no warning (filterwarnings = error).
    dg.monte_carlo({**DEFECT_SPEC, "coulomb": Uniform(0.0, 0.2)}, 4, seed=1, t_end=0.5)
    dg.monte_carlo({**DEFECT_SPEC, "coulomb": 0.0, "backlash": 0.01}, 4, seed=1, t_end=0.5)


def test_mass_at() -> None:
    from cruise_smc.montecarlo import mass_at

    assert mass_at(0.0, 0.0) == 1.0 and mass_at(0.1, 0.0) == 0.0
    assert mass_at(Uniform(-1, 1), 0.0) == 0.0 and mass_at(Normal(0, 1), 0.0) == 0.0
    assert mass_at(Choice((0.0, 1.0, 0.0), (1, 2, 1)), 0.0) == 0.5
    assert mass_at(Choice((1.0, 2.0)), 0.0) == 0.0


def test_cli_warns_in_one_line_for_rows_that_combine_coulomb_and_backlash(
    tmp_path: Path, run_cli: Callable[..., subprocess.CompletedProcess[str]]
) -> None:
    cfg = tmp_path / "cb.toml"
    cfg.write_text(
        "engine = 'digital'\nn = 8\n[inputs]\nx1 = 0.5\nx2 = 1.5\nb = 2.427\nalpha = 4.854\n"
        "beta = 1.0\nperiod = 2e-3\ncoulomb = {choice = [0.0, 0.1]}\n"
        "backlash = {uniform = [1e-3, 1e-2]}\n[run]\nt_end = 0.5\n"
    )
    proc = run_cli("sweep", str(cfg), "--out", str(tmp_path / "o.csv"), "--no-progress")
    assert proc.returncode == 0, proc.stderr
    assert proc.stderr.splitlines() == [
        "cruise-smc: warning: inputs coulomb and backlash: Coulomb friction and backlash cannot "
        "be combined (not modelled); the rows that draw both nonzero (a fraction 0.5 of them) "
        "get status 4 (invalid)"
    ]
    cfg.write_text(cfg.read_text().replace("{choice = [0.0, 0.1]}", "0.1"))
    proc = run_cli("sweep", str(cfg), "--out", str(tmp_path / "o.csv"), "--no-progress")
    assert proc.returncode == 1
    assert proc.stderr.startswith("cruise-smc: error: inputs coulomb and backlash: ")
    assert len(proc.stderr.splitlines()) == 1


def test_a_digital_sweep_shows_itself_in_a_notebook() -> None:
    sw = dg.monte_carlo({**BASE, "period": Uniform(2e-3, 6e-3)}, 8, seed=1, t_end=1.0)
    html = sw._repr_html_()
    assert "<b>Digital sweep</b>: 8 of 8 samples" in html and "stopped: every sample ran" in html
    assert "position_bound" in html and "valid rows" in html
    assert sw.stopped_by == "n" and sw.seconds > 0

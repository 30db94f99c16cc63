"""Values the closed forms, the error coordinates or the memory budget cannot hold are refused
before any work, naming the argument: subnormal parameters, terminal velocities that overflow,
a start lost to rounding around a far target, sizes above the budget; and no NaN result or
numpy repr ever reaches a message."""

from __future__ import annotations

import math
import sys
import tracemalloc
from pathlib import Path

import numpy as np
import pytest

import cruise_smc as cs
from cruise_smc import memory
from cruise_smc import montecarlo as mc
from cruise_smc import robot as rb
from cruise_smc._proportion import Proportion
from cruise_smc.design.log import EncoderLog, read_log
from cruise_smc.montecarlo import Uniform, monte_carlo

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from errtools import raises_named

TINY = 5e-324  # the smallest subnormal double


@pytest.mark.parametrize(
    ("b", "alpha", "beta", "name", "words"),
    [
        (1e-320, 4.854, 1.0, "b", ("normal double", "subnormal")),
        (2.2e-308, 4.854, 1.0, "b", ("normal double", "2.2e-308")),
        (TINY, 4.854, 1.0, "b", ("subnormal",)),
        (2.0, 5.0, 1e-320, "beta", ("subnormal",)),
        (1e-10, 1e-309, 1e-300, "alpha", ("subnormal",)),
        # b normal, but alpha/b overflows: the terminal velocity would be inf.
        (2.3e-308, 4.854, 1.0, "b", ("terminal velocities", "too small")),
        (1.0, 1.5e308, 1.0, "alpha", ("terminal velocities", "overflows")),
    ],
)
def test_the_axis_refuses_what_the_closed_forms_cannot_use(
    b: float, alpha: float, beta: float, name: str, words: tuple[str, ...]
) -> None:
    d = -1e308 if alpha == 1.5e308 else 0.0
    with raises_named(cs.InvalidParameterError, name, *words):
        cs.Axis(b, alpha, beta, d)


def test_the_smallest_usable_parameters_run_to_finite_states() -> None:
    # The edge of the rule: normal b with a finite (alpha + |d|)/b gives finite states.
    for b in (sys.float_info.min, 1e-300):
        alpha = 4.854 if b == 1e-300 else 1e-300
        tr = cs.simulate(cs.Axis(b, alpha, 1.0), (0.5, 0.0), 5.0)
        assert np.all(np.isfinite(tr.x)), b


def test_a_sweep_of_subnormal_b_refuses_and_prints_no_nan(tmp_path: Path) -> None:
    spec = {"x1": Uniform(-2, 2), "x2": 0.0, "b": 1e-320, "alpha": 4.854, "beta": 1.0}
    sweep = monte_carlo(spec, 20, seed=1, t_end=1.0, progress=False)
    assert not np.any(sweep.valid)
    for p in sweep.basin_fractions().values():
        assert "nan" not in str(p).lower()
        assert str(p) == "no samples (0/0): the fraction is undefined"
    assert "nan" not in str(Proportion(0, 0, math.nan, math.nan, 0.95, "wilson"))


def test_a_start_the_error_coordinates_lose_is_refused() -> None:
    axis = cs.Axis(2.0, 5.0, 1.0)
    for target in (1e16, 1e308):
        with raises_named(cs.InvalidInputError, "x0 - target", "cannot hold the start -1.0"):
            cs.simulate(axis, (-1.0, 0.0), 5.0, target=target)
        with raises_named(cs.InvalidInputError, "inputs", "x1 - target", "cannot hold"):
            cs.run_batch(-1.0, 0.0, axis, target=target, t_end=1.0)
    # Below 1e16 the start is held, and the run starts where it was asked to.
    tr = cs.simulate(axis, (-1.0, 0.0), 5.0, target=1e15)
    assert tuple(tr.x[0]) == (-1.0, 0.0)
    # Ordinary values whose round trip misses by an ulp are not refused.
    assert (0.1 - -0.2) + -0.2 != 0.1
    tr = cs.simulate(axis, (0.1, 0.0), 1.0, target=-0.2)
    assert tr.x[0, 0] == pytest.approx(0.1, abs=1e-16)
    res = cs.run_batch(-1.0, 0.0, axis, target=1e16, t_end=1.0, on_invalid="flag")
    assert int(res.status) == cs.RunStatus.INVALID


def test_a_sweep_whose_starts_are_lost_is_refused() -> None:
    spec = {"x1": Uniform(-2, -1), "x2": 0.0, "b": 2.0, "alpha": 5.0, "beta": 1.0, "target": 1e17}
    sweep = monte_carlo(spec, 10, seed=0, t_end=1.0, progress=False)
    assert not np.any(sweep.valid)
    assert list(sweep.invalid_reasons()) == [mc.INVALID_RULES[-1]]
    spec["target"], spec["b"] = 0.0, 1e-320
    sweep = monte_carlo(spec, 10, seed=0, t_end=1.0, progress=False)
    assert sweep.invalid_reasons() == {"b, alpha, beta normal doubles, (alpha + |d|)/b finite": 10}


def test_robot_samples_are_checked_before_the_sample_times_are_made() -> None:
    axes = [cs.Axis(2.0, 5.0, 1.0)] * 3
    tracemalloc.start()
    try:
        with raises_named(cs.MemoryBudgetError, "samples", "100000000 samples"):
            rb.simulate(
                rb.CartesianRobot(),
                axes,
                np.zeros(3),
                np.zeros(3),
                1.0,
                samples=10**8,
                memory_budget="100M",
            )
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert peak < 10 * 2**20, peak  # 10**8 sample times alone would be 800 MB


@pytest.mark.parametrize("two_d", [False, True])
def test_a_robustness_map_is_checked_before_its_arrays(two_d: bool) -> None:
    spec = {"x1": Uniform(-2, 2), "x2": 0.0, "b": Uniform(2.0, 3.0), "alpha": 6.0, "beta": 1.0}
    sweep = monte_carlo(spec, 50, seed=0, t_end=1.0, progress=False)
    bins = 10**6 if two_d else 10**12
    with raises_named(cs.MemoryBudgetError, "bins", "a robustness map of"):
        sweep.robustness_map("x1", "b" if two_d else None, bins=bins)
    assert memory.check_map(12, True) == 144 * memory.MAP_CELL_BYTES


def test_messages_show_plain_numbers() -> None:
    t = np.array([0.0, 0.3, 0.2, 0.4, 0.5])
    with pytest.raises(ValueError, match=r"t\[2\] = 0\.2 <= t\[1\] = 0\.3") as info:
        EncoderLog(t, np.zeros(5))
    assert "np." not in str(info.value)
    with pytest.raises(ValueError) as info:
        EncoderLog(np.arange(5.0), np.array([0.0, 1.0, np.float64("nan"), 0.0, 0.0]))
    assert "y[2] = nan" in str(info.value) and "np." not in str(info.value)


def test_a_binary_log_is_refused_naming_the_file(tmp_path: Path) -> None:
    path = tmp_path / "run.csv"
    path.write_bytes(b"\xff\xfe\x00\x01binary")
    with pytest.raises(ValueError, match="not a text file") as info:
        read_log(path)
    assert str(path) in str(info.value)

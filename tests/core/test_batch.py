"""The batch runner: equal to single runs, deterministic, broadcasting, and its error paths."""

from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np
import pytest

import cruise_smc as cs
from cruise_smc import _core, batch

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from errtools import raises_named, refused


def _same(a: cs.BatchResult, b: cs.BatchResult) -> bool:
    return all(
        np.array_equal(x, y, equal_nan=True)
        for (_, x), (_, y) in zip(a.arrays(), b.arrays(), strict=True)
    )


def test_batch_equals_single_runs() -> None:
    rng = np.random.default_rng(7)
    n = 300
    x1, x2 = rng.uniform(-3, 3, n), rng.uniform(-3, 3, n)
    b = rng.uniform(0.5, 3.0, n)
    beta = rng.uniform(0.3, 2.0, n)
    d = rng.uniform(-0.3, 0.3, n) * b * beta
    alpha = (b * beta + np.abs(d)) * rng.uniform(1.1, 3.0, n)
    res = cs.run_batch(
        x1, x2, b=b, alpha=alpha, beta=beta, d=d, target=0.4, t_end=4.0, settle_tol=1e-3
    )
    for i in range(0, n, 7):
        axis = cs.Axis(b[i], alpha[i], beta[i], d[i])
        tr = cs.simulate(axis, (x1[i], x2[i]), 4.0, target=0.4, settle_tol=1e-3)
        assert res.t_final[i] == tr.t[-1]
        np.testing.assert_array_equal(res.x_final[i], tr.x[-1])
        assert res.n_switches[i] == tr.n_switches
        assert cs.RunStatus(res.status[i]).name.lower() == tr.status
        for got, want in [
            (res.time_to_cruise[i], tr.time_to_cruise),
            (res.cruise_duration[i], tr.cruise_duration),
            (res.arrival_time[i], tr.arrival_time),
        ]:
            assert got == want or (math.isnan(got) and math.isnan(want))
        if tr.status == "settled":
            assert res.settle_time[i] == tr.t[-1]
        else:
            assert math.isnan(res.settle_time[i])


def test_results_do_not_depend_on_threads_or_chunks(torsional: cs.Axis) -> None:
    rng = np.random.default_rng(3)
    x1, x2 = rng.uniform(-2, 2, 20_000), rng.uniform(-2, 2, 20_000)
    kw = {"t_end": 3.0, "settle_tol": 1e-2}
    one = cs.run_batch(x1, x2, torsional, threads=1, chunk_size=20_000, **kw)
    two = cs.run_batch(x1, x2, torsional, threads=2, chunk_size=999, **kw)
    default = cs.run_batch(x1, x2, torsional, **kw)
    assert _same(one, two)
    assert _same(one, default)
    assert not one.interrupted


def test_broadcasting_a_grid(torsional: cs.Axis) -> None:
    g1 = np.linspace(-2, 2, 41)
    g2 = np.linspace(-1.5, 1.5, 31)
    res = cs.run_batch(g1[None, :], g2[:, None], torsional, stop_at_arrival=True)
    assert res.shape == (31, 41)
    assert res.x_final.shape == (31, 41, 2)
    flat = cs.run_batch(
        np.broadcast_to(g1, (31, 41)).ravel(), np.repeat(g2, 41), torsional, stop_at_arrival=True
    )
    np.testing.assert_array_equal(res.basin.ravel(), flat.basin)
    assert np.all(res.status == cs.RunStatus.ARRIVED)
    # Per-sample parameters broadcast too: one beta per row.
    betas = np.linspace(0.5, 1.5, 31)[:, None]
    res = cs.run_batch(g1[None, :], 0.0, torsional, beta=betas, stop_at_arrival=True)
    assert res.shape == (31, 41)
    df = res.to_pandas()
    assert len(df) == 31 * 41
    assert "basin" in df.columns
    assert "BatchResult(shape=(31, 41), arrived=1271" in repr(res)
    with pytest.raises(ValueError, match="read-only"):
        res.basin[0, 0] = 1


def test_scalar_batch_and_classification_of_special_points(torsional: cs.Axis) -> None:
    res = cs.run_batch(0.5, 1.5, torsional, t_end=5.0)
    assert res.shape == ()
    assert res.n_switches == 72
    labels = cs.classify(torsional, [0.0, 0.5, -0.5, 0.0], [0.0, -1.0, 1.0, 1.0])
    assert labels.tolist() == [cs.Basin.T, cs.Basin.GAMMA_R, cs.Basin.GAMMA_L, cs.Basin.T]


def test_invalid_rows_raise_or_are_flagged(torsional: cs.Axis) -> None:
    alpha = np.full(5000, torsional.alpha)
    alpha[3210] = 1.0  # alpha <= b*beta
    alpha[4000] = -2.0
    with raises_named(
        cs.InvalidInputError, "inputs", "row 3210 is invalid: invalid parameter alpha"
    ):
        cs.run_batch(0.5, 1.5, torsional, alpha=alpha, t_end=1.0)
    res = cs.run_batch(0.5, 1.5, torsional, alpha=alpha, t_end=1.0, on_invalid="flag")
    assert res.status[3210] == cs.RunStatus.INVALID
    assert res.status[4000] == cs.RunStatus.INVALID
    assert math.isnan(res.t_final[3210])
    assert res.basin[3210] == cs.UNDECIDED
    assert np.count_nonzero(res.status == cs.RunStatus.END) == 4998
    beta = np.full(10, 1.0)
    beta[6] = -0.3
    with raises_named(cs.InvalidInputError, "inputs", "row 6 is invalid", "cruise speed magnitude"):
        cs.classify((torsional.b, torsional.alpha, beta), 0.0, 1.0)
    # x1 - target overflowing is an invalid row, not a crash, in both paths.
    with raises_named(
        cs.InvalidInputError, "inputs", "row 0 is invalid: invalid input x1 - target"
    ):
        cs.run_batch(1e308, 0.0, torsional, target=-1e308, t_end=1.0)
    with raises_named(
        cs.InvalidInputError, "inputs", "row 0 is invalid: invalid input x1 - target"
    ):
        cs.classify_analytic(torsional, 1e308, 0.0, target=-1e308)
    with raises_named(cs.InvalidInputError, "threads", "must be between 1 and 256"):
        cs.classify_analytic(torsional, 0.0, 0.0, threads=-1)


@pytest.mark.parametrize(
    ("kwargs", "exc", "what"),
    [
        ({"x1": np.zeros(3), "x2": np.zeros(4)}, cs.InvalidInputError, "inputs: do not broadcast"),
        (
            {"x1": [0.0, math.nan]},
            cs.InvalidInputError,
            "x1: must be finite: non-finite value at flat index 1",
        ),
        ({"b": [1.0, math.inf]}, cs.InvalidParameterError, "b: must be finite"),
        ({"x2": ["a"]}, TypeError, "x2 must be an array of real numbers"),
        (
            {"t_end": None},
            cs.InvalidInputError,
            "t_end: needs a stopping rule: t_end, settle_tol or stop_at_arrival",
        ),
        ({"t_end": -1.0}, cs.InvalidInputError, "t_end: must be >= 0"),
        ({"settle_tol": 0.0}, cs.InvalidInputError, "settle_tol: must be > 0"),
        ({"max_events": -3}, cs.InvalidInputError, "max_events: must be >= 0"),
        ({"threads": 0}, cs.InvalidInputError, "threads: must be between 1 and 256"),
        ({"threads": 100_000}, cs.InvalidInputError, "threads: must be between 1 and 256"),
        ({"threads": 1.5}, TypeError, "threads must be an integer"),
        ({"chunk_size": 0}, cs.InvalidInputError, "chunk_size: must be >= 1"),
        ({"on_invalid": "ignore"}, cs.InvalidInputError, "on_invalid: must be 'raise' or 'flag'"),
        ({"axis": "torsional"}, TypeError, "axis must be a cruise_smc.Axis"),
        ({"axis": None}, cs.InvalidParameterError, "b: is required when no axis is given"),
    ],
)
def test_batch_errors_name_the_argument(
    torsional: cs.Axis, kwargs: dict[str, object], exc: type[Exception], what: str
) -> None:
    args: dict[str, object] = {"x1": 0.5, "x2": 1.5, "axis": torsional, "t_end": 1.0}
    args.update(kwargs)
    with refused(exc, what):
        cs.run_batch(**args)  # type: ignore[arg-type]


def test_ctrl_c_keeps_completed_chunks(torsional: cs.Axis, monkeypatch: pytest.MonkeyPatch) -> None:
    calls = []
    real = _core.run_batch

    def interrupting(*args: object, **kwargs: object) -> _core.BatchOutcomes:
        calls.append(args[1])
        if len(calls) == 3:  # Ctrl-C between two calls into the core
            raise KeyboardInterrupt
        return real(*args, **kwargs)  # type: ignore[arg-type]

    monkeypatch.setattr(batch._core, "run_batch", interrupting)
    x1 = np.linspace(-2, 2, 10_000)
    res = cs.run_batch(x1, 0.0, torsional, stop_at_arrival=True, chunk_size=1000)
    assert res.interrupted
    assert calls == [0, 1000, 2000]
    assert np.all(res.status[:2000] == cs.RunStatus.ARRIVED)
    assert np.all(res.status[2000:] == cs.RunStatus.NOT_RUN)
    monkeypatch.undo()
    full = cs.run_batch(x1, 0.0, torsional, stop_at_arrival=True)
    np.testing.assert_array_equal(res.basin[:2000], full.basin[:2000])


def test_progress_bar_runs(torsional: cs.Axis, capsys: pytest.CaptureFixture[str]) -> None:
    res = cs.run_batch(
        np.linspace(-1, 1, 5000), 0.0, torsional, t_end=1.0, progress=True, chunk_size=1000
    )
    assert np.all(res.status == cs.RunStatus.END)
    assert "5.00k" in capsys.readouterr().err

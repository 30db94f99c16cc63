"""cruise_smc.design.identify: the exact ZOH propagation, and fits on synthetic Example 10
logs (cruise_smc.digital) with known truth."""

from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np
import pytest

import cruise_smc as cs
import cruise_smc.digital as dg
from cruise_smc.design import EncoderLog, identify, propagate, read_log
from cruise_smc.design.sampled import replay

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from errtools import raises_named

TRUTH = {"b": 2.427, "alpha": 4.854, "d": 0.3, "x1_0": 0.5, "x2_0": 1.5}
Q = 2 * math.pi / dg.ECP_COUNTS


def truth_axis() -> cs.Axis:
    return cs.Axis(TRUTH["b"], TRUTH["alpha"], 1.0, TRUTH["d"])


def example10_log(noise_std: float = 0.0, seed: int = 0, inputs: bool = True) -> EncoderLog:
    tr = dg.simulate(
        truth_axis(),
        (TRUTH["x1_0"], TRUTH["x2_0"]),
        5.0,
        counts_per_rev=dg.ECP_COUNTS,
        noise_std=noise_std,
        seed=seed,
    )
    return EncoderLog.from_digital(tr, inputs=inputs)


GUESS = {"b": 2.0, "alpha": 4.0, "d": 0.0}


def test_propagate_matches_digital_plant() -> None:
    tr = dg.simulate(truth_axis(), (0.5, 1.5), 2.0, counts_per_rev=dg.ECP_COUNTS)
    x, _ = propagate(2.427, 4.854, 0.3, (0.5, 1.5), tr.u / 4.854, dg.ECP_PERIOD)
    np.testing.assert_allclose(x, tr.x, rtol=0, atol=1e-12)


def test_propagate_jacobian_against_central_differences() -> None:
    rng = np.random.default_rng(3)
    s = rng.choice([-1.0, 0.0, 1.0], 300)
    p = np.array([2.427, 4.854, 0.3, 0.5, 1.5])

    def run(q: np.ndarray) -> np.ndarray:
        return propagate(q[0], q[1], q[2], (q[3], q[4]), s, 0.01)[0]

    _, dx = propagate(*p[:3], (p[3], p[4]), s, 0.01)
    for j in range(5):
        e = np.zeros(5)
        e[j] = 1e-6 * max(1.0, abs(p[j]))
        fd = (run(p + e) - run(p - e)) / (2 * e[j])
        np.testing.assert_allclose(dx[:, :, j], fd, rtol=1e-6, atol=1e-8)


def test_input_logged_noiseless_recovers_truth() -> None:
    fit = identify(example10_log(), GUESS)
    assert fit.model == "input" and fit.names == ("b", "alpha", "d", "x1_0", "x2_0")
    for name in ("b", "alpha"):
        assert fit[name] == pytest.approx(TRUTH[name], rel=1e-3)
    assert fit["d"] == pytest.approx(TRUTH["d"], abs=1e-3 * TRUTH["alpha"])
    # Only the encoder's rounding is left: residual RMS that of a uniform error, q/sqrt(12).
    assert fit.sigma_estimated and fit.sigma == pytest.approx(Q / math.sqrt(12), rel=0.1)


def test_input_logged_coverage_over_100_seeded_logs() -> None:
    # Noise of one count plus quantisation, modelled as sigma^2 = noise^2 + q^2/12.
    hits = {k: 0 for k in ("b", "alpha", "d")}
    for seed in range(100):
        log = example10_log(noise_std=Q, seed=seed)
        fit = identify(log, GUESS, noise_std=Q, counts_per_rev=dg.ECP_COUNTS)
        for k, ok in fit.covers(TRUTH).items():
            if k in hits:
                hits[k] += ok
    assert min(hits.values()) >= 90, hits


def test_positions_only_closed_loop_noiseless_recovers_truth() -> None:
    tr = cs.simulate(truth_axis(), (0.5, 1.5), 5.0)
    log = EncoderLog.from_trajectory(tr, np.arange(1, 1000) * 5e-3)
    fit = identify(log, cs.Axis(2.3, 4.6, 1.0, 0.2))
    assert fit.model == "closed_loop"
    for name in ("b", "alpha", "x1_0", "x2_0"):
        assert fit[name] == pytest.approx(TRUTH[name], rel=1e-2)
    assert fit["d"] == pytest.approx(TRUTH["d"], abs=1e-2 * TRUTH["alpha"])


def test_positions_only_closed_loop_recovers_truth() -> None:
    tr = cs.simulate(truth_axis(), (0.5, 1.5), 5.0)
    log = EncoderLog.from_trajectory(tr, np.arange(1, 1000) * 5e-3, noise_std=1e-4, seed=1)
    fit = identify(log, cs.Axis(2.3, 4.6, 1.0, 0.2), model="closed_loop")
    for name in ("b", "alpha", "x1_0", "x2_0"):
        assert fit[name] == pytest.approx(TRUTH[name], rel=1e-2)
    assert fit["d"] == pytest.approx(TRUTH["d"], abs=1e-2 * TRUTH["alpha"])
    assert fit.sigma_estimated and fit.sigma == pytest.approx(1e-4, rel=0.1)


def test_csv_round_trip(tmp_path) -> None:
    log = example10_log()
    path = tmp_path / "log.csv"
    log.to_csv(path)
    back = read_log(path)
    np.testing.assert_array_equal(back.t, log.t)
    np.testing.assert_array_equal(back.y, log.y)
    assert back.s is not None and log.s is not None
    np.testing.assert_array_equal(back.s, log.s)


@pytest.mark.parametrize(
    ("text", "match"),
    [
        ("t,pos\n0,1\n", r"missing column\(s\) y \(found: t, pos"),
        ("t,y\n0,0\n0.1,0\n0.1,0\n0.3,0\n0.4,0\n", r"increase strictly, but t\[2\]"),
        ("t,y\n0,0\n0.1,abc\n", r"line 3, column y: 'abc' is not a number"),
        ("t,y,s\n0,0,1\n0.1,0,2\n0.2,0,1\n0.3,0,1\n", r"torque fraction must lie in \[-1, 1\]"),
        ("t,y\n0,0\n0.1\n", r"line 3 has 1 fields, the header 2"),
        ("t,y\n0,0\n1,0\n", "at least 4 samples"),
    ],
)
def test_read_log_errors(tmp_path, text: str, match: str) -> None:
    path = tmp_path / "bad.csv"
    path.write_text(text)
    with pytest.raises(ValueError, match=match):
        read_log(path)


def test_identify_argument_errors() -> None:
    log = example10_log()
    with raises_named(cs.InvalidInputError, "model", "'input' needs the log's input column s"):
        identify(log.positions_only(), GUESS, model="input")
    with raises_named(cs.InvalidInputError, "model", "'fancy' is not one of"):
        identify(log, GUESS, model="fancy")
    with raises_named(cs.InvalidParameterError, "beta", "model 'closed_loop' needs"):
        identify(log.positions_only(), GUESS)
    with raises_named(cs.InvalidInputError, "level", "must lie in"):
        identify(log, GUESS, level=1.5)
    with raises_named(cs.InvalidInputError, "guess", "missing alpha"):
        identify(log, {"b": 2.0})
    jitter = EncoderLog(log.t + 1e-3 * log.period * (np.arange(len(log)) % 2), log.y, log.s)
    with pytest.raises(ValueError, match="uniform sample times, but step"):
        identify(jitter, GUESS)


# ----------------------------------------------------------------------------------------------
# model "digital": positions-only logs of the sampled loop
# ----------------------------------------------------------------------------------------------
H = dg.ECP_PERIOD


@pytest.mark.parametrize(
    ("observer", "delay", "noise"),
    [
        ("discrete", False, 0.0),
        ("discrete", False, Q),
        ("difference", False, Q),
        ("discrete", True, 0.0),
    ],
)
def test_replay_gives_back_the_digital_decisions(observer: str, delay: bool, noise: float) -> None:
    tr = dg.simulate(
        truth_axis(),
        (0.5, 1.5),
        3.0,
        counts_per_rev=dg.ECP_COUNTS,
        observer=observer,
        delay=delay,
        noise_std=noise,
        seed=4,
    )
    s = replay(tr.y, TRUTH["b"], TRUTH["alpha"], 1.0, H, observer=observer, delay=delay)
    np.testing.assert_array_equal(s, tr.u / TRUTH["alpha"])
    # The decisions do depend on the observer's b: 10% off changes some of them.
    if observer == "discrete":
        assert np.any(replay(tr.y, 1.1 * TRUTH["b"], TRUTH["alpha"], 1.0, H) != s)


def test_simulated_sampled_loop_is_too_sensitive_to_fit() -> None:
    # Why the digital model replays the controller on the log instead of simulating the loop
    # from theta: 0.1% more alpha moves the simulated x1 by more than ten counts within 3.5 s.
    runs = [
        dg.simulate(cs.Axis(TRUTH["b"], a, 1.0, TRUTH["d"]), (0.5, 1.5), 3.5, counts_per_rev=16000)
        for a in (TRUTH["alpha"], 1.001 * TRUTH["alpha"])
    ]
    assert np.max(np.abs(runs[1].x[:, 0] - runs[0].x[:, 0])) > 10 * Q


def test_digital_noiseless_recovers_truth() -> None:
    log = example10_log(inputs=False)
    fit = identify(log, GUESS, model="digital", period=H, beta=1.0)
    assert fit.model == "digital" and fit.names == ("b", "alpha", "d", "x1_0", "x2_0")
    rel = {k: abs(fit[k] - TRUTH[k]) / TRUTH[k] for k in ("b", "alpha", "d")}
    assert max(rel.values()) < 1e-2, rel
    # The residuals are the encoder's rounding alone: the estimates are within 1e-4.
    assert max(rel.values()) < 1e-4, rel
    # No decision changes within 0.1% of the truth (the truth's decision cell).
    s = replay(log.y, TRUTH["b"], TRUTH["alpha"], 1.0, H)
    for fb, fa in ((1.001, 1), (0.999, 1), (1, 1.001), (1, 0.999)):
        moved = replay(log.y, fb * TRUTH["b"], fa * TRUTH["alpha"], 1.0, H)
        np.testing.assert_array_equal(moved, s)
    assert fit.sigma == pytest.approx(Q / math.sqrt(12), rel=0.1)
    # The model is chosen by the period when the log has no input.
    assert identify(log, GUESS, period=H, beta=1.0).model == "digital"


def test_digital_noisy_log() -> None:
    # One count of noise (seed 3: a log on which the alternation alone, without the global
    # stage's other steps, ended in a decision cell next to the truth's); the intervals cover.
    log = example10_log(noise_std=Q, seed=3, inputs=False)
    fit = identify(log, GUESS, period=H, beta=1.0, noise_std=Q, counts_per_rev=dg.ECP_COUNTS)
    assert fit.model == "digital"
    for k in ("b", "alpha", "d"):
        assert fit[k] == pytest.approx(TRUTH[k], rel=1e-2)
    assert all(fit.covers(TRUTH).values()), fit.table()


def test_digital_argument_errors() -> None:
    log = example10_log(inputs=False)
    with raises_named(
        cs.InvalidInputError, "period", "model 'digital' needs the controller's sample period"
    ):
        identify(log, GUESS, model="digital", beta=1.0)
    with raises_named(
        cs.InvalidParameterError, "beta", "model 'digital' needs the controller's cruise speed"
    ):
        identify(log, GUESS, period=H)
    with raises_named(cs.InvalidParameterError, "beta", "got -1.0"):
        identify(log, GUESS, period=H, beta=-1.0)
    with raises_named(cs.InvalidInputError, "period", "the log's sample step is", "not the period"):
        identify(log, GUESS, period=2 * H, beta=1.0)
    with raises_named(cs.InvalidInputError, "period", "must be finite and > 0"):
        identify(log, GUESS, model="digital", period=-H, beta=1.0)
    with raises_named(
        cs.InvalidInputError, "observer", "a replay on measured positions runs 'discrete'"
    ):
        identify(log, GUESS, period=H, beta=1.0, observer="ideal")
    with raises_named(cs.InvalidInputError, "gain", "needs two numbers (k1, k2)"):
        identify(log, GUESS, period=H, beta=1.0, gain=(1.0, 2.0, 3.0))
    with raises_named(cs.InvalidParameterError, "gain", "must be finite"):
        identify(log, GUESS, period=H, beta=1.0, gain=(1.0, math.nan))
    with pytest.raises(TypeError, match="delay must be a bool"):
        identify(log, GUESS, period=H, beta=1.0, delay=1)  # type: ignore[arg-type]


def test_digital_other_configurations() -> None:
    # The difference observer, a one-period delay and a target of 0.2 rad; the start known.
    tr = dg.simulate(
        truth_axis(),
        (0.5, 1.5),
        5.0,
        counts_per_rev=dg.ECP_COUNTS,
        observer="difference",
        delay=True,
        target=0.2,
    )
    log = EncoderLog.from_digital(tr, inputs=False)
    opts = {"period": H, "beta": 1.0, "observer": "difference", "delay": True, "target": 0.2}
    fit = identify(log, GUESS, x0=(0.5, 1.5), **opts)
    assert fit.names == ("b", "alpha", "d")
    for k in ("b", "alpha", "d"):
        assert fit[k] == pytest.approx(TRUTH[k], rel=1e-3)


def test_replay_is_the_cores_controller_on_the_measurements() -> None:
    # The replay of a run's measurements with its settings gives back the run's controls, for
    # each observer a log can feed, with and without the delay, at a target of 0.2 rad.
    for observer in ("discrete", "difference"):
        for delay in (False, True):
            tr = dg.simulate(
                truth_axis(),
                (0.5, 1.5),
                2.0,
                counts_per_rev=dg.ECP_COUNTS,
                noise_std=Q,
                seed=5,
                observer=observer,
                delay=delay,
                target=0.2,
            )
            opts = {"target": 0.2, "observer": observer, "delay": delay}
            s = replay(tr.y, TRUTH["b"], TRUTH["alpha"], 1.0, H, **opts)
            np.testing.assert_array_equal(s, tr.u / TRUTH["alpha"])
    with raises_named(cs.InvalidInputError, "observer", "a replay on measured positions"):
        replay(tr.y, TRUTH["b"], TRUTH["alpha"], 1.0, H, observer="continuous")
    with raises_named(cs.InvalidParameterError, "b", "must be > 0"):
        replay(tr.y, -1.0, TRUTH["alpha"], 1.0, H)


def test_propagate_refuses_what_the_plant_cannot_run() -> None:
    with raises_named(cs.InvalidParameterError, "b", "must be > 0"):
        propagate(0.0, 1.0, 0.0, (0.0, 0.0), [0.0, 1.0], 0.01)
    with raises_named(cs.InvalidInputError, "s", "must be finite"):
        propagate(1.0, 1.0, 0.0, (0.0, 0.0), [0.0, math.nan], 0.01)
    x, dx = propagate(1.0, 1.0, 0.0, (0.2, 0.0), [1.0], 0.01)
    assert x.shape == (1, 2) and dx.shape == (1, 2, 5) and not x.flags.writeable
    np.testing.assert_array_equal(dx[0], [[0, 0, 0, 1, 0], [0, 0, 0, 0, 1]])


def test_shooting_profile_against_segment_restarts() -> None:
    from cruise_smc.design.sampled import shooting_profile

    # The closed-form projection equals a dense least-squares fit in which every segment of 50
    # samples (the last one takes the remainder) restarts from its own free state, d shared.
    log = example10_log(noise_std=Q, seed=3, inputs=False)
    b, alpha, seg = 2.3, 4.7, 50
    s = replay(log.y, b, alpha, 1.0, H)
    n = len(log)
    nseg = n // seg
    idx = np.minimum(np.arange(n) // seg, nseg - 1)
    cols = np.zeros((n, 2 * nseg + 1))
    forced = np.zeros(n)
    for j in range(nseg):
        k = np.flatnonzero(idx == j)
        x, dx = propagate(b, alpha, 0.0, (0.0, 0.0), np.append(s[k], 0.0), H)
        forced[k] = x[: len(k), 0]
        cols[k, 0] = dx[: len(k), 0, 2]
        cols[k, 1 + 2 * j] = 1.0
        cols[k, 2 + 2 * j] = dx[: len(k), 0, 4]
    coef = np.linalg.lstsq(cols, log.y - forced, rcond=None)[0]
    r = log.y - forced - cols @ coef
    assert shooting_profile(log.y, b, alpha, s, H, seg) == pytest.approx(float(r @ r), rel=1e-9)

"""The digital implementation (``cruise_smc.digital``): the sampled loop against an
independent SciPy integration, the h-scaling of the ultimate bounds against the energy-balance
prediction, observers, quantization, Coulomb sticking, sweeps, errors and plots."""

from __future__ import annotations

import dataclasses
import math
import pickle
import subprocess
from collections.abc import Callable
from pathlib import Path
from typing import Any

import matplotlib
import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.linalg import expm

import cruise_smc as cs
import cruise_smc.digital as dg
from cruise_smc.digital.sweep import _noise_seeds
from cruise_smc.errors import InvalidRowsWarning
from cruise_smc.montecarlo import Choice, Normal, Sampler, Uniform
from cruise_smc.sweepconfig import load_config

matplotlib.use("Agg")

K = dg.DEFAULT_GAIN


def _sign(v: float) -> float:
    return 0.0 if v == 0.0 else math.copysign(1.0, v)


def scipy_loop(
    axis: cs.Axis,
    x0: tuple[float, float],
    t_end: float,
    h: float,
    *,
    observer: str,
    counts: int | None = None,
    coulomb: float = 0.0,
    target: float = 0.0,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The same sampled loop written independently: solve_ivp per period (DOP853, rtol 1e-12)
    with a terminal event at x2 = 0 under Coulomb friction, the observer by scipy's expm."""
    b, alpha, beta = axis.b, axis.alpha, axis.beta
    q = 2 * math.pi / counts if counts else 0.0
    n = math.ceil(t_end / h * (1 - 1e-15))
    f = np.array([[-K[0], 1.0], [-K[1], -b]])
    aug = np.zeros((4, 4))
    aug[:2, :2] = f
    aug[:2, 2] = [0.0, 1.0]
    aug[:2, 3] = K
    ed = expm(aug * h)
    ad, bu, by = ed[:2, :2], ed[:2, 2], ed[:2, 3]
    x = np.array(x0, dtype=float)
    xh = np.zeros(2)
    xs, us, ests = [], [], []
    for k in range(n):
        y = q * round(x[0] / q) if q else x[0]
        if k == 0:
            xh = np.array([y, 0.0])
        v = x[1] if observer == "ideal" else xh[1]
        s = _sign(beta * _sign(y - target) + v)
        u = -alpha * s
        xs.append(x.copy())
        us.append(u)
        ests.append(v)
        dt = min(h, t_end - k * h)
        x = _advance(x, u, dt, b, coulomb)
        xh = ad @ xh + bu * u + by * y
    return np.array(xs), np.array(us), np.array(ests)


def _advance(x: np.ndarray, u: float, dt: float, b: float, fc: float) -> np.ndarray:
    t = 0.0
    x = x.copy()
    while dt - t > 1e-15:
        if fc > 0 and x[1] == 0.0:
            if abs(u) <= fc:
                return x  # stuck for the rest of the period
            s = _sign(u)
        else:
            s = _sign(x[1]) if fc > 0 else 0.0

        def rhs(_t: float, z: np.ndarray, s: float = s) -> list[float]:
            return [z[1], -b * z[1] + u - fc * s]

        def stop(_t: float, z: np.ndarray) -> float:
            return float(z[1])

        stop.terminal = True  # type: ignore[attr-defined]
        stop.direction = -s  # type: ignore[attr-defined]
        sol = solve_ivp(
            rhs,
            (t, dt),
            x,
            method="DOP853",
            rtol=1e-12,
            atol=1e-14,
            events=stop if fc > 0 else None,
        )
        x = sol.y[:, -1]
        if fc > 0 and sol.status == 1:
            x = np.array([sol.y_events[0][0][0], 0.0])
            t = float(sol.t_events[0][0])
        else:
            t = dt
    return x


@pytest.mark.parametrize(
    ("observer", "counts", "coulomb"),
    [("discrete", 16000, 0.0), ("ideal", None, 0.0), ("ideal", None, 0.6)],
)
def test_sampled_loop_matches_an_independent_scipy_integration(
    torsional: cs.Axis, observer: str, counts: int | None, coulomb: float
) -> None:
    tr = dg.simulate(
        torsional,
        (0.5, 1.5),
        1.5,
        period=dg.ECP_PERIOD,
        observer=observer,
        counts_per_rev=counts,
        coulomb=coulomb,
    )
    xs, us, est = scipy_loop(
        torsional, (0.5, 1.5), 1.5, dg.ECP_PERIOD, observer=observer, counts=counts, coulomb=coulomb
    )
    assert tr.x.shape == xs.shape == (340, 2)
    np.testing.assert_array_equal(tr.u, us)
    np.testing.assert_allclose(tr.x, xs, rtol=0, atol=1e-9)
    np.testing.assert_allclose(tr.estimate[:, 1], est, rtol=0, atol=1e-8)
    if coulomb:
        # The velocity reverses inside periods (a Coulomb mode change located exactly).
        assert np.any(np.diff(np.sign(tr.x[:, 1])) != 0)


def test_sample_is_the_closed_form_between_samples(torsional: cs.Axis) -> None:
    tr = dg.example10()
    b = torsional.b
    k, tau = 200, 1.7e-3
    c = tr.u[k] / b
    e = math.exp(-b * tau)
    x1 = tr.x[k, 0] + c * tau + (tr.x[k, 1] - c) * (1 - e) / b
    x2 = c + (tr.x[k, 1] - c) * e
    got = tr.sample([tr.t[k] + tau, tr.t[k], 5.0])
    assert abs(got[0, 0] - x1) < 1e-14 and abs(got[0, 1] - x2) < 1e-14
    np.testing.assert_array_equal(got[1], tr.x[k])
    np.testing.assert_allclose(got[2], tr.x_end, atol=1e-15)
    with pytest.raises(ValueError, match="times"):
        tr.sample([5.5])


def test_bounds_scale_with_the_period_as_the_energy_balance_predicts(torsional: cs.Axis) -> None:
    """Prediction (docs/theory/sampled_scaling.md): |x1| ~ 3 alpha h/(4b) ∝ h,
    |x2| ~ alpha sqrt(3h/(2b)) ∝ h^(1/2). Six periods spanning a factor 8, ideal measurement."""
    b, alpha = torsional.b, torsional.alpha
    hs = 5e-4 * 2.0 ** (np.arange(6) * 0.6)
    pos, vel = [], []
    for h in hs:
        m = dg.simulate(torsional, (0.5, 1.5), 20.0, period=float(h), observer="ideal").metrics()
        assert m.position_ratio > 0.95 and m.velocity_ratio > 0.95  # stationary bounds
        pos.append(m.position_bound)
        vel.append(m.velocity_bound)
    pos_a, vel_a = np.array(pos), np.array(vel)
    p = np.polyfit(np.log(hs), np.log(pos_a), 1)[0]
    v = np.polyfit(np.log(hs), np.log(vel_a), 1)[0]
    # Prefactor ratios measured between 1.03 and 1.56 (sup over the window vs the mean-delay
    # balance); ln-residuals within +-0.25 over a ln-range of 2.08 bound the slope error by
    # about 0.2 (position) and 0.12 (velocity, ratios within 1.03-1.25).
    ratio_p = pos_a / (0.75 * alpha * hs / b)
    ratio_v = vel_a / (alpha * np.sqrt(1.5 * hs / b))
    assert np.all((ratio_p > 0.9) & (ratio_p < 1.8)), ratio_p
    assert np.all((ratio_v > 0.9) & (ratio_v < 1.4)), ratio_v
    assert abs(p - 1.0) < 0.2, p
    assert abs(v - 0.5) < 0.12, v


def test_continuous_and_discrete_observers_agree_as_h_shrinks(torsional: cs.Axis) -> None:
    def gap(h: float) -> float:
        a = dg.simulate(torsional, (0.5, 1.5), 0.4, period=h, observer="discrete")
        c = dg.simulate(torsional, (0.5, 1.5), 0.4, period=h, observer="continuous")
        return float(np.max(np.abs(a.estimate[:, 1] - c.estimate[:, 1])))

    g1, g2 = gap(1e-3), gap(1e-4)
    assert g2 < g1 / 5 and g2 < 0.05, (g1, g2)


def test_observer_poles_of_example_10(torsional: cs.Axis) -> None:
    cont, disc = dg.observer_poles(torsional, period=dg.ECP_PERIOD)
    assert np.allclose(sorted(cont.real), [-75.1, -49.9], atol=0.05)
    assert disc is not None
    np.testing.assert_allclose(disc, np.exp(cont * dg.ECP_PERIOD), rtol=1e-14)
    assert dg.observer_poles(1.0, (1.0, 1.0))[1] is None


def test_quantization_and_noise(torsional: cs.Axis) -> None:
    q = 2 * math.pi / 16000
    tr = dg.example10()
    assert np.all(np.abs(tr.y - tr.x[:, 0]) <= q / 2 + 1e-15)
    np.testing.assert_allclose(tr.y / q, np.round(tr.y / q), atol=1e-9)
    a = dg.example10(noise_std=1e-3, seed=5)
    b = dg.example10(noise_std=1e-3, seed=5)
    c = dg.example10(noise_std=1e-3, seed=6)
    np.testing.assert_array_equal(a.y, b.y)
    assert not np.array_equal(a.y, c.y)
    noise = a.y - np.round(a.x[:, 0] / q) * q
    assert 0.8e-3 < noise.std() < 1.2e-3
    fresh = dg.example10(noise_std=1e-3, seed=None)
    again = dg.example10(noise_std=1e-3, seed=fresh.settings.seed)
    np.testing.assert_array_equal(fresh.y, again.y)


def test_coulomb_friction_above_the_authority_sticks_at_the_analytic_time(
    torsional: cs.Axis,
) -> None:
    b, alpha = torsional.b, torsional.alpha
    fc = 1.2 * alpha
    tr = dg.simulate(
        torsional, (0.0, 0.3), 2.0, period=1e-3, target=1.0, observer="ideal", coulomb=fc
    )
    t_stop = math.log(1 + b * 0.3 / (fc - alpha)) / b
    k = int(np.searchsorted(tr.t, t_stop))
    assert tr.x[k - 1, 1] > 0 and tr.x[k, 1] == 0.0
    assert np.all(tr.x[k:] == tr.x[k])
    x1_stop = (0.3 - (fc - alpha) * t_stop) / b
    assert abs(tr.x[k, 0] - x1_stop) < 1e-14


def test_delay_saturation_and_tracking(torsional: cs.Axis) -> None:
    d = dg.example10(delay=True)
    assert d.u[0] == 0.0
    np.testing.assert_array_equal(d.u[1:], -torsional.alpha * d.relay[:-1])
    s = dg.example10(u_max=1.0)
    assert np.all(np.abs(s.u) == 1.0)
    tr = dg.example11()
    m = tr.metrics()
    assert m.position_bound < 0.02 and abs(m.final_e1) < 0.02
    np.testing.assert_allclose(tr.reference[:-1, 0], np.cos(tr.t), atol=1e-15)
    assert tr.reference[-1, 0] == pytest.approx(math.cos(20.0))
    assert tr.e.shape == (len(tr), 2) and not tr.x.flags.writeable


def test_metrics_are_consistent_with_the_arrays(torsional: cs.Axis) -> None:
    tr = dg.simulate(torsional, (0.5, 1.5), 10.0, period=2e-3, observer="ideal")
    m = tr.metrics(window=0.5)
    late = tr.t >= 5.0
    # Exact bounds include the extremes between samples: at least the sampled ones.
    assert m.position_bound >= np.max(np.abs(tr.x[late, 0]))
    assert m.position_bound <= np.max(np.abs(tr.x[late, 0])) + 1e-2
    assert m.total_variation == pytest.approx(np.sum(np.abs(np.diff(tr.u))))
    nz = tr.relay[tr.relay != 0]
    assert m.n_switches == int(np.count_nonzero(np.diff(nz)))
    assert m.final_e1 == tr.x_end[0] and m.final_e2 == tr.x_end[1]
    df = tr.to_pandas()
    assert list(df["t"]) == list(tr.t)
    with pytest.raises(ValueError, match="window"):
        tr.metrics(window=0.0)
    with pytest.raises(ValueError, match="band"):
        tr.metrics(band=1.5)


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


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"period": 0.0}, "period: the sample period must be > 0"),
        ({"period": -1e-3}, "period: the sample period must be > 0"),
        ({"period": 6.0}, "longer than the horizon"),
        ({"period": math.nan}, "period: must be finite"),
        ({"coulomb": -0.1}, "coulomb"),
        ({"counts_per_rev": -1}, "counts_per_rev: must be >= 0"),
        ({"noise_std": -1.0}, "noise_std"),
        ({"u_max": 0.0}, "u_max"),
        ({"gain": (-200.0, 10.0)}, "gain: the observer is unstable: the poles of A - K C are"),
        ({"gain": (1.0, -100.0)}, "poles"),
        ({"observer": "kalman"}, "observer must be one of"),
        ({"max_samples": 10}, "max_samples"),
        ({"target": math.inf}, "target: must be finite"),
    ],
)
def test_bad_input_is_named(torsional: cs.Axis, kwargs: dict[str, Any], match: str) -> None:
    with pytest.raises(ValueError, match=match):
        dg.simulate(torsional, (0.5, 1.5), 5.0, **kwargs)


def test_bad_types_and_states(torsional: cs.Axis) -> None:
    with pytest.raises(TypeError, match="axis"):
        dg.simulate((1.0, 2.0, 1.0), (0.0, 0.0), 1.0)  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="x0"):
        dg.simulate(torsional, (math.nan, 0.0), 1.0)
    with pytest.raises(ValueError, match="x0"):
        dg.simulate(torsional, (0.0, 0.0, 0.0), 1.0)
    with pytest.raises(ValueError, match="t_end"):
        dg.simulate(torsional, (0.0, 0.0), -1.0)
    with pytest.raises(TypeError, match="delay"):
        dg.simulate(torsional, (0.0, 0.0), 1.0, delay=1)
    with pytest.raises(TypeError, match="observer"):
        dg.simulate(torsional, (0.0, 0.0), 1.0, observer=3)  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="gain"):
        dg.simulate(torsional, (0.0, 0.0), 1.0, gain=(math.nan, 1.0))


def test_plots_of_figures_9_and_11(tmp_path: Path) -> None:
    fig = dg.plot_regulation(dg.example10())
    fig.savefig(tmp_path / "fig9.png")
    fig2 = dg.plot_tracking(dg.example11())
    fig2.savefig(tmp_path / "fig11.png")
    assert (tmp_path / "fig9.png").stat().st_size > 10_000
    assert (tmp_path / "fig11.png").stat().st_size > 10_000
    assert len(fig.axes) == 3 and len(fig2.axes) == 3
    import matplotlib.pyplot as plt

    plt.close("all")


def test_backlash_zero_is_rigid_and_the_gap_is_respected(torsional: cs.Axis) -> None:
    rigid = dg.example10()
    zero = dg.example10(backlash=0.0, measure="load")
    np.testing.assert_array_equal(zero.x, rigid.x)
    assert zero.other is not None
    np.testing.assert_array_equal(zero.other, rigid.x)
    delta = 0.02
    tr = dg.example10(backlash=delta, load_fraction=0.3)
    assert tr.other is not None and tr.other_end is not None
    gap = tr.x[:, 0] - tr.other[:, 0]
    assert np.all(np.abs(gap) <= delta * (1 + 1e-12))
    assert np.any(np.abs(gap) >= delta * (1 - 1e-12))  # contact happens
    assert np.any(np.abs(gap) < delta * 0.99)  # and free flight
    # Total momentum (1 - r) w_m + r w_l obeys P' = -b P + u in every mode and at impacts.
    b = torsional.b
    p = 0.7 * tr.x[:, 1] + 0.3 * tr.other[:, 1]
    h = np.diff(tr.t)
    e = np.exp(-b * h)
    pred = tr.u[:-1] / b + (p[:-1] - tr.u[:-1] / b) * e
    np.testing.assert_allclose(p[1:], pred, rtol=0, atol=1e-12)
    m = tr.metrics()
    assert math.isfinite(m.position_bound)
    with pytest.raises(ValueError, match="backlash"):
        tr.sample([1.0])
    load = dg.example10(backlash=delta, measure="load")
    assert not np.array_equal(load.x, tr.x)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"backlash": -0.1}, "backlash"),
        ({"backlash": 0.1, "load_fraction": 1.0}, "load_fraction"),
        ({"backlash": 0.1, "coulomb": 0.2}, "cannot be combined"),
        ({"backlash": 0.1, "measure": "shaft"}, "measure"),
    ],
)
def test_backlash_errors(torsional: cs.Axis, kwargs: dict[str, Any], match: str) -> None:
    with pytest.raises(ValueError, match=match):
        dg.simulate(torsional, (0.5, 1.5), 1.0, **kwargs)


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


def test_the_final_phase_is_a_relay_on_position_that_gains_energy_only_at_crossings(
    torsional: cs.Axis,
) -> None:
    """docs/theory/sampled_scaling.md: once |x2| < beta, s_k = sgn(x1(t_k)); V = x2²/2 +
    alpha |x1| cannot grow over a period in which x1 keeps its sign (V' = -b x2²), and grows
    only over periods that contain a crossing of x1 = 0 (the late switches)."""
    alpha, beta = torsional.alpha, torsional.beta
    tr = dg.simulate(torsional, (0.5, 1.5), 10.0, period=2e-3, observer="ideal")
    final = np.flatnonzero(np.abs(tr.x[:, 1]) < beta)
    final = final[final > np.flatnonzero(np.abs(tr.x[:, 1]) >= beta).max()]
    assert len(final) > 1000
    np.testing.assert_array_equal(tr.relay[final], np.sign(tr.x[final, 0]))
    v = 0.5 * tr.x[:, 1] ** 2 + alpha * np.abs(tr.x[:, 0])
    k = final[:-1]
    dv = v[k + 1] - v[k]
    one_sign = (tr.envelope[k, 0] > 0) | (tr.envelope[k, 1] < 0)
    assert np.all(dv[one_sign] <= 1e-15), dv[one_sign].max()
    assert np.any(dv[~one_sign] > 0)


def test_delay_and_coulomb_friction_move_the_bounds_as_the_energy_balance_predicts(
    torsional: cs.Axis,
) -> None:
    """docs/theory/sampled_scaling.md: a one-sample delay multiplies the velocity bound by
    about sqrt(3) and the position bound by about 3; Coulomb friction Fc turns the balance into
    2 b v²/(3 alpha) + Fc v / alpha = alpha h."""
    b, alpha, fc = torsional.b, torsional.alpha, 0.5
    for h in (5e-4, 1e-3, 2e-3, 4e-3):
        runs = [
            dg.simulate(torsional, (0.5, 1.5), 20.0, period=h, observer="ideal", **kw).metrics()
            for kw in ({}, {"delay": True}, {"coulomb": fc})
        ]
        plain, late, fric = runs
        assert all(m.velocity_ratio > 0.95 for m in runs)  # stationary
        # Measured 1.48-1.70 (sqrt 3 = 1.73) and 2.2-2.9 (3).
        assert 1.3 < late.velocity_bound / plain.velocity_bound < 1.9
        assert 1.9 < late.position_bound / plain.position_bound < 3.3
        # Positive root of (2b/(3 alpha)) v² + (Fc/alpha) v - alpha h = 0, over the frictionless
        # root; measured/predicted 0.84-1.09.
        qa, qb, qc = 2 * b / (3 * alpha), fc / alpha, -alpha * h
        v_fric = (-qb + math.sqrt(qb * qb - 4 * qa * qc)) / (2 * qa)
        v_plain = alpha * math.sqrt(1.5 * h / b)
        measured = fric.velocity_bound / plain.velocity_bound
        assert 0.75 < measured / (v_fric / v_plain) < 1.25, (h, measured, v_fric / v_plain)


def test_a_run_too_long_for_memory_is_a_value_error_naming_what_it_needs(
    torsional: cs.Axis,
) -> None:
    # 49 s at 1 us: 49e6 samples, 113 B each (5.5 GB stored), beyond the default bound.
    assert dg.DEFAULT_MAX_SAMPLES * 113 < 500e6
    with pytest.raises(ValueError, match=r"needs 49000000 samples .* 5\.537e9 bytes") as e:
        dg.simulate(torsional, (0.5, 1.5), 49.0, period=1e-6)
    assert "`max_samples`" in str(e.value) and "`period`" in str(e.value)
    # The same row in a batch is flagged (or raised), never an abort.
    cols = {k: np.array([SWEEP_DEFAULTS[k]], dtype=np.float64) for k in dg.INPUT_NAMES}
    cols["period"] = np.array([4.42e-3, 1e-6])
    metrics = np.zeros(2 * len(dg.METRIC_NAMES))
    status = np.full(2, 9, dtype=np.uint8)
    _core_batch(cols, 0, metrics, status, 49.0, flag_invalid=True)
    assert list(status) == [0, 4]
    with pytest.raises(ValueError, match=r"row 1 is invalid.*max_samples"):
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
        with pytest.raises(ValueError, match="start"):
            _core_batch(cols, start, metrics, status, 1.0)
    _core_batch(cols, 84, metrics, status, 1.0)
    assert np.all(status == 0)


def test_the_batch_columns_are_named_and_the_shared_settings_checked_by_the_core() -> None:
    cols = {k: np.array([SWEEP_DEFAULTS[k]], dtype=np.float64) for k in dg.INPUT_NAMES}
    metrics, status = np.zeros(len(dg.METRIC_NAMES)), np.zeros(1, dtype=np.uint8)
    assert _core_batch(cols, 0, metrics, status, 0.1) == ([(0, 1)], False)
    with pytest.raises(ValueError, match=r'inputs: column "seed" is missing \(the columns are x1'):
        _core_batch({k: v for k, v in cols.items() if k != "seed"}, 0, metrics, status, 0.1)
    with pytest.raises(ValueError, match=r'inputs: "x3" is not a column'):
        _core_batch({**cols, "x3": cols["x1"]}, 0, metrics, status, 0.1)
    with pytest.raises(ValueError, match="invalid input measure: must be 'motor' or 'load'"):
        _core_batch(cols, 0, metrics, status, 0.1, measure="gearbox")
    with pytest.raises(ValueError, match="invalid parameter load_fraction"):
        _core_batch(cols, 0, metrics, status, 0.1, load_fraction=1.5)


# Main's DigitalTrajectory.sample (before the run object held by the core) on this run:
# dg.simulate(torsional, (0.5, 1.5), 1000.0, counts_per_rev=16000, seed=0), 226245 samples.
LONG_RUN_SAMPLES = [
    (0.0, 0.5, 1.5),
    (1e-09, 0.5000000015, 1.4999999915048543),
    (0.5, 0.5135414138959102, -0.9600519754755101),
    (2.71828, 0.00957683310046174, -0.16324474053510016),
    (123.456789, -0.006195748438468658, 0.05517900106422395),
    (499.99999, -0.006425737039413643, 0.029334313202365875),
    (500.0, -0.006425443457125839, 0.029382144313195246),
    (777.7777, -0.0009839718311700093, 0.22287371803622114),
    (999.99, -0.004060293422235393, 0.15043760539320752),
    (1000.0, -0.0023332609775073205, 0.19478946839157213),
    (166.66790066666667, 0.005292113369855665, -0.0814889483087123),
    (333.3345673333333, 0.0022641754593248744, 0.19641057736433457),
    (500.001234, -0.006385547812777364, 0.035275601487159323),
    (666.6679006666666, -0.0006020242478194831, -0.24252259486686512),
    (833.3345673333332, 0.005980346664245506, 0.012050938518189946),
]


def test_sample_on_a_long_run_is_evaluated_on_the_held_run_as_before(torsional: cs.Axis) -> None:
    tr = dg.simulate(torsional, (0.5, 1.5), 1000.0, counts_per_rev=16000, seed=0)
    assert len(tr) == 226245
    want = np.array(LONG_RUN_SAMPLES)
    # Bit for bit the values of the former implementation (which rebuilt the run per call).
    np.testing.assert_array_equal(tr.sample(want[:, 0]), want[:, 1:])
    # At every 97th sample instant exactly the stored state; inside a period the closed form.
    k = np.arange(0, len(tr), 97)
    np.testing.assert_array_equal(tr.sample(tr.t[k]), tr.x[k])
    b, tau = torsional.b, 1.3e-3
    c, e = tr.u[k] / b, math.exp(-b * tau)
    x1 = tr.x[k, 0] + c * tau + (tr.x[k, 1] - c) * (1 - e) / b
    x2 = c + (tr.x[k, 1] - c) * e
    np.testing.assert_allclose(tr.sample(tr.t[k] + tau), np.column_stack([x1, x2]), atol=1e-13)
    # A strided view is accepted, the errors are named.
    np.testing.assert_array_equal(tr.sample(want[::2, 0]), want[::2, 1:])
    with pytest.raises(ValueError, match=r"invalid input times: must lie in \[0, t_end = 1000\]"):
        tr.sample([10.0, 1000.5])
    with pytest.raises(ValueError, match="invalid input times: must be finite"):
        tr.sample([math.nan])


def test_arrays_are_made_once_read_only_and_queries_go_to_the_held_run() -> None:
    tr = dg.example10()
    names = ("t", "x", "y", "estimate", "u", "relay", "reference", "envelope", "x_end", "e")
    for name in names:
        a = getattr(tr, name)
        assert a is getattr(tr, name), name  # made once
        assert not a.flags.writeable, name
        with pytest.raises(ValueError, match="read-only"):
            a[0] = 0
    assert tr.other is None and tr.other_end is None
    assert tr.relay.dtype == np.int8 and tr.reference.shape == (len(tr) + 1, 3)
    np.testing.assert_array_equal(tr.e, tr.x - tr.reference[:-1, :2])
    with pytest.raises(AttributeError, match="read-only"):
        tr.t_end = 1.0  # type: ignore[misc]
    with pytest.raises(AttributeError, match="read-only"):
        tr.axis = dg.torsional_axis()  # type: ignore[misc]
    # The core holds BYTES_PER_SAMPLE per sample (plus a constant).
    assert dg.BYTES_PER_SAMPLE == 113
    assert 113 * len(tr) < tr._run.nbytes < 113 * len(tr) + 1024
    geared = dg.example10(backlash=0.01)
    assert geared.other is not None and geared.other is geared.other
    assert geared.other.shape == (len(geared), 2) and not geared.other.flags.writeable


def test_a_run_pickles_through_the_core_and_a_loaded_run_is_validated(torsional: cs.Axis) -> None:
    runs = [
        dg.example10(),
        dg.example11(),
        dg.example10(delay=True, u_max=4.0, noise_std=1e-3, seed=3),
        dg.example10(backlash=0.01, load_fraction=0.3, measure="load"),
        dg.simulate(torsional, (0.5, 1.5), 1.0, period=0.01, observer="ideal", coulomb=0.5),
    ]
    names = ("t", "x", "y", "estimate", "u", "relay", "reference", "envelope", "x_end", "e")
    for tr in runs:
        loaded = pickle.loads(pickle.dumps(tr))
        assert loaded._run == tr._run and loaded._run is not tr._run
        assert (loaded.axis, loaded.target, loaded.settings) == (tr.axis, tr.target, tr.settings)
        assert loaded._run.config == tr._run.config
        assert loaded.t_end == tr.t_end and repr(loaded) == repr(tr)
        for name in (*names, "other", "other_end"):
            np.testing.assert_array_equal(getattr(loaded, name), getattr(tr, name), err_msg=name)
        assert loaded.metrics() == tr.metrics()
        if tr.settings.backlash is None:
            np.testing.assert_array_equal(loaded.sample([0.3, 0.7]), tr.sample([0.3, 0.7]))
    assert runs[0]._run != runs[2]._run
    # One pattern: each object reduces to its type and its constructor's arguments.
    tr = dg.simulate(torsional, (0.5, 1.5), 1.0, counts_per_rev=16000, seed=0)
    cls, (axis, target, settings, run) = tr.__reduce__()
    assert cls is dg.DigitalTrajectory and run is tr._run
    run_type, args = run.__reduce__()
    assert run_type is type(run) and run_type(*args) == run
    # Reducing a run does not make it keep the arrays it had not made; it reuses those it had.
    t = run.t
    assert args[3] is not t and run.__reduce__()[1][3] is t
    config = args[0]
    assert config is run.config and type(config)(*config.__reduce__()[1]) == config
    assert (config.observer, config.measure, config.seed) == ("discrete", "motor", 0)
    # The constructor validates the arrays as a run of the loop, naming what is wrong.
    fields = ("config", "t_end", "target", "t", "x", "y", "estimate", "u", "relay")
    fields += ("reference", "envelope", "x_end", "other", "other_end")
    given = dict(zip(fields, args, strict=True))

    def rebuilt(**change: Any) -> Any:
        return run_type(**{**given, **change})

    x = tr.x.copy()
    x[7, 0] = math.nan
    with pytest.raises(ValueError, match=r"invalid input x: must be finite, got \[NaN, .*\] at 7"):
        rebuilt(x=x)
    t = tr.t.copy()
    t[[3, 4]] = t[[4, 3]]
    with pytest.raises(ValueError, match=r"invalid input t: must be the sorted .* t\[3\]"):
        rebuilt(t=t)
    u = tr.u.copy()
    u[0] += 1.0
    with pytest.raises(ValueError, match=r"invalid input u: u\[0\] = .* is not the held control"):
        rebuilt(u=u)
    with pytest.raises(ValueError, match=r"invalid input x: must have shape \(n, 2\)"):
        rebuilt(x=np.zeros((len(tr), 3)))
    with pytest.raises(ValueError, match="invalid input other: a run without backlash"):
        rebuilt(other=tr.x, other_end=tr.x_end)
    with pytest.raises(ValueError, match=r"invalid input target: a constant target 0\.5"):
        rebuilt(target=0.5)

    class Tampered:
        """Pickles as the run with ``x`` corrupted."""

        def __reduce__(self) -> tuple[Any, ...]:
            return (run_type, tuple({**given, "x": x}.values()))

    # So does loading a pickle that carries such arrays.
    with pytest.raises(ValueError, match=r"invalid input x: must be finite, got \[NaN, .*\] at 7"):
        pickle.loads(pickle.dumps(Tampered()))
    # The configuration's names are parsed by the core (the accepted ones listed).
    with pytest.raises(ValueError, match="invalid input measure: must be 'motor' or 'load'"):
        type(config)(*config.__reduce__()[1][:15], "gearbox", config.max_samples)
    # The axis, settings and target restored beside the run must be the run's.
    restore = dg.DigitalTrajectory
    with pytest.raises(ValueError, match="invalid input seed: differs from the configuration"):
        restore(axis, target, dataclasses.replace(settings, seed=1), run)
    with pytest.raises(ValueError, match="invalid input axis: differs"):
        restore(cs.Axis(2.0, 5.0, 1.0), target, settings, run)
    with pytest.raises(ValueError, match="invalid input target: the run's reference is"):
        restore(axis, 0.5, settings, run)
    with pytest.raises(ValueError, match="invalid input target"):
        restore(axis, cs.Reference.cosine(), settings, run)
    with pytest.raises(TypeError, match=r"run must be a cruise_smc\._core\.DigitalRun"):
        restore(axis, target, settings, pickle.dumps(run))  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="backlash: dense evaluation is not offered"):
        pickle.loads(pickle.dumps(runs[3])).sample([0.5])


# --- review fixes: shared options, integer inputs, windows, validation -------------------

AX = dg.torsional_axis()
BASE: dict[str, Any] = {"x1": 0.5, "x2": 1.5, "b": AX.b, "alpha": AX.alpha, "beta": AX.beta}


def _message(call: Any) -> str:
    with pytest.raises(ValueError) as err:
        call()
    return str(err.value)


@pytest.mark.parametrize(
    ("options", "spec", "needle"),
    [
        ({"gain": (-200.0, 0.0)}, {}, "poles of A - K C are"),
        ({"t_end": -1.0}, {}, "t_end"),
        ({"u_max": 0.0}, {}, "u_max"),
        ({"max_samples": 0}, {}, "max_samples = 0"),
        ({}, {"coulomb": -0.1}, "coulomb"),
        ({}, {"backlash": 0.01, "coulomb": 0.1}, "cannot be combined"),
        ({}, {"backlash": -0.01}, "backlash"),
        ({"load_fraction": 1.5}, {"backlash": 0.01}, "load_fraction"),
        ({}, {"period": 2.0}, "longer than the horizon"),
        ({}, {"noise_std": -1e-3}, "noise_std"),
        ({"measure": "shaft"}, {}, "measure"),
    ],
)
def test_sweep_checks_shared_options_once_with_the_errors_of_simulate(
    options: dict[str, Any], spec: dict[str, Any], needle: str
) -> None:
    kw = {"t_end": 1.0, **options}
    got = _message(lambda: dg.monte_carlo({**BASE, **spec}, 8, seed=0, **kw))
    t_end = kw.pop("t_end")
    want = _message(lambda: dg.simulate(AX, (0.5, 1.5), t_end, **kw, **spec))
    assert needle in want
    assert got == want


def test_sweep_names_the_axis_and_the_gain_for_drawn_parameters() -> None:
    # A constant parameter that makes every axis invalid, whatever the drawn ones.
    with pytest.raises(ValueError, match="beta is the cruise speed magnitude"):
        dg.monte_carlo({**BASE, "b": Uniform(1.0, 3.0), "beta": -1.0}, 8, seed=0, t_end=1.0)
    with pytest.raises(ValueError, match="alpha > b\\*beta"):
        dg.monte_carlo({**BASE, "b": Uniform(1.0, 3.0), "alpha": -1.0}, 8, seed=0, t_end=1.0)
    # k1 <= 0 and k2 <= k1²: unstable for every b > 0, named with the poles at the median b.
    with pytest.raises(ValueError, match=r"poles of A - K C are .*every b > 0"):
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
        with pytest.raises(ValueError, match="load_fraction: the load's share"):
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
    with pytest.raises(ValueError, match="window shorter than one period"):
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
    with pytest.raises(ValueError, match="window shorter than one period"):
        dg.monte_carlo({**BASE, "period": 0.01}, 4, seed=0, t_end=1.0, window=1e-3)
    sw = dg.monte_carlo({**BASE, "period": Uniform(0.1, 0.9)}, 16, seed=0, t_end=1.0)
    short = sw.inputs["period"] > 0.5
    assert short.any() and not short.all()
    np.testing.assert_array_equal(sw.status, np.where(short, 4, 0))
    assert np.all(np.isnan(sw.metrics["position_bound"][short]))
    assert np.all(sw.metrics["position_bound"][~short] > 0)


def test_observer_poles_validate_b_and_the_period() -> None:
    with pytest.raises(ValueError, match="period must be > 0"):
        dg.observer_poles(AX, period=0)
    with pytest.raises(ValueError, match="period must be > 0"):
        dg.observer_poles(AX, period=-1)
    with pytest.raises(ValueError, match="b must be > 0"):
        dg.observer_poles(-1.0)
    with pytest.raises(ValueError, match="b: must be finite"):
        dg.observer_poles(math.nan)
    # Unstable gains are reported, not refused: this is the diagnostic.
    cont, disc = dg.observer_poles(1.0, (-3.0, 4.0), period=0.1)
    np.testing.assert_allclose(sorted(cont.real), [1.0, 1.0])  # l² - 2 l + 1
    assert disc is not None
    np.testing.assert_allclose(disc, np.exp(cont * 0.1), rtol=1e-14)


def test_threads_and_times_are_named(torsional: cs.Axis) -> None:
    with pytest.raises(TypeError, match="threads must be an integer"):
        dg.monte_carlo(BASE, 4, seed=0, t_end=1.0, threads="2")
    with pytest.raises(ValueError, match="threads: must be between 1 and 256"):
        dg.monte_carlo(BASE, 4, seed=0, t_end=1.0, threads=0)
    tr = dg.simulate(torsional, (0.5, 1.5), 0.1, period=0.01, observer="ideal")
    with pytest.raises(TypeError, match="times must be real numbers"):
        tr.sample(["a"])
    with pytest.raises(ValueError, match="times must be a scalar or 1-D"):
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
    want = _message(lambda: tr.metrics(**kwargs))
    assert want == _message(lambda: dg.monte_carlo(BASE, 4, seed=0, t_end=1.0, **kwargs))


def test_the_ecp_constants_and_the_observer_rule_come_from_the_core() -> None:
    # SPEC §5 (Examples 9-10), held once in smc_core::ecp and exported by the binding.
    assert (dg.ECP_INERTIA, dg.ECP_DAMPING, dg.ECP_TORQUE, dg.ECP_CRUISE_SPEED) == (
        0.0206,
        0.05,
        0.1,
        1.0,
    )
    assert (dg.ECP_PERIOD, dg.ECP_COUNTS, dg.DEFAULT_GAIN) == (4.42e-3, 16000, (122.57, 3450.0))
    assert dg.ECP_PERIOD is cs._core.ECP_PERIOD and dg.ECP_COUNTS is cs._core.ECP_COUNTS_PER_REV
    assert dg.DEFAULT_GAIN == cs._core.ECP_OBSERVER_GAIN and isinstance(dg.DEFAULT_GAIN, tuple)
    assert dg.DEFAULT_MAX_SAMPLES == cs._core.DIGITAL_DEFAULT_MAX_SAMPLES == 2_000_000
    axis = dg.torsional_axis()
    assert (axis.b, axis.alpha, axis.beta, axis.d) == (0.05 / 0.0206, 0.1 / 0.0206, 1.0, 0.0)
    # The observer rule for drawn b: refused only for a gain unstable at every b > 0.
    cs._core.digital_check_gain_for_any_b((-3.0, 10.0), 2.0)
    with pytest.raises(ValueError, match=r"at the median b = 2: the gain makes the observer"):
        cs._core.digital_check_gain_for_any_b((-3.0, 9.0), 2.0)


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
    with pytest.raises(ValueError, match="cannot be combined"):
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
    proc = run_cli("sweep", str(cfg), "--out", str(tmp_path / "o.csv"))
    assert proc.returncode == 0, proc.stderr
    assert proc.stderr.splitlines() == [
        "cruise-smc: warning: inputs coulomb and backlash: Coulomb friction and backlash cannot "
        "be combined (not modelled); the rows that draw both nonzero (a fraction 0.5 of them) "
        "get status 4 (invalid)"
    ]
    cfg.write_text(cfg.read_text().replace("{choice = [0.0, 0.1]}", "0.1"))
    proc = run_cli("sweep", str(cfg), "--out", str(tmp_path / "o.csv"))
    assert proc.returncode == 1
    assert proc.stderr.startswith("cruise-smc: error: inputs coulomb and backlash: ")
    assert len(proc.stderr.splitlines()) == 1

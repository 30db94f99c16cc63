"""The digital loop (``cruise_smc.digital.simulate``): against an independent SciPy integration,
the h-scaling of the ultimate bounds against the energy-balance prediction, observers,
quantization, Coulomb sticking, backlash, delay, metrics, the held run, pickling, errors and
plots. The sweeps and the core's batch are in ``test_digital_sweep.py``."""

from __future__ import annotations

import dataclasses
import math
import pickle
import sys
from pathlib import Path
from typing import Any

import matplotlib
import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.linalg import expm

import cruise_smc as cs
import cruise_smc.digital as dg

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from errtools import raises_named, refused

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
    with raises_named(cs.InvalidInputError, "times", "must lie in [0, t_end = 5]"):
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
    with raises_named(cs.InvalidInputError, "window"):
        tr.metrics(window=0.0)
    with raises_named(cs.InvalidInputError, "band"):
        tr.metrics(band=1.5)


@pytest.mark.parametrize(
    ("kwargs", "exc", "name", "words"),
    [
        ({"period": 0.0}, cs.InvalidInputError, "period", "the sample period must be > 0"),
        ({"period": -1e-3}, cs.InvalidInputError, "period", "the sample period must be > 0"),
        ({"period": 6.0}, cs.InvalidInputError, "period", "longer than the horizon"),
        ({"period": math.nan}, cs.InvalidInputError, "period", "must be finite"),
        ({"coulomb": -0.1}, cs.InvalidParameterError, "coulomb", "must be >= 0"),
        ({"counts_per_rev": -1}, cs.InvalidInputError, "counts_per_rev", "must be >= 0"),
        ({"noise_std": -1.0}, cs.InvalidInputError, "noise_std", "must be >= 0"),
        ({"u_max": 0.0}, cs.InvalidInputError, "u_max", "must be > 0"),
        (
            {"gain": (-200.0, 10.0)},
            cs.InvalidParameterError,
            "gain",
            "the observer is unstable: the poles of A - K C",
        ),
        ({"gain": (1.0, -100.0)}, cs.InvalidParameterError, "gain", "poles"),
        ({"observer": "kalman"}, cs.InvalidInputError, "observer", "must be one of"),
        ({"max_samples": 10}, cs.InvalidInputError, "period", "more than max_samples"),
        ({"target": math.inf}, cs.InvalidInputError, "target", "must be finite"),
    ],
)
def test_bad_input_is_named(
    torsional: cs.Axis,
    kwargs: dict[str, Any],
    exc: type[cs.InvalidArgumentError],
    name: str,
    words: str,
) -> None:
    with raises_named(exc, name, words):
        dg.simulate(torsional, (0.5, 1.5), 5.0, **kwargs)


def test_bad_types_and_states(torsional: cs.Axis) -> None:
    with pytest.raises(TypeError, match="axis"):
        dg.simulate((1.0, 2.0, 1.0), (0.0, 0.0), 1.0)  # type: ignore[arg-type]
    with raises_named(cs.InvalidInputError, "x0", "must be finite"):
        dg.simulate(torsional, (math.nan, 0.0), 1.0)
    with raises_named(cs.InvalidInputError, "x0", "must have shape (2,)"):
        dg.simulate(torsional, (0.0, 0.0, 0.0), 1.0)
    with raises_named(cs.InvalidInputError, "t_end"):
        dg.simulate(torsional, (0.0, 0.0), -1.0)
    with pytest.raises(TypeError, match="delay"):
        dg.simulate(torsional, (0.0, 0.0), 1.0, delay=1)
    with pytest.raises(TypeError, match="observer"):
        dg.simulate(torsional, (0.0, 0.0), 1.0, observer=3)  # type: ignore[arg-type]
    with raises_named(cs.InvalidInputError, "gain", "must be finite"):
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
    with raises_named(cs.InvalidInputError, "backlash", "dense evaluation is not offered"):
        tr.sample([1.0])
    load = dg.example10(backlash=delta, measure="load")
    assert not np.array_equal(load.x, tr.x)


@pytest.mark.parametrize(
    ("kwargs", "exc", "what"),
    [
        ({"backlash": -0.1}, cs.InvalidParameterError, "backlash: must be >= 0"),
        (
            {"backlash": 0.1, "load_fraction": 1.0},
            cs.InvalidParameterError,
            "load_fraction: must lie in (0, 1)",
        ),
        (
            {"backlash": 0.1, "coulomb": 0.2},
            cs.InvalidParameterError,
            "coulomb: cannot be combined",
        ),
        (
            {"backlash": 0.1, "measure": "shaft"},
            cs.InvalidInputError,
            "measure: must be 'motor' or 'load'",
        ),
    ],
)
def test_backlash_errors(
    torsional: cs.Axis, kwargs: dict[str, Any], exc: type[Exception], what: str
) -> None:
    with refused(exc, what):
        dg.simulate(torsional, (0.5, 1.5), 1.0, **kwargs)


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
    with raises_named(cs.InvalidInputError, "times", "must lie in [0, t_end = 1000]"):
        tr.sample([10.0, 1000.5])
    with raises_named(cs.InvalidInputError, "times", "must be finite"):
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
    # The arrays made on access take ARRAY_BYTES_PER_SAMPLE per sample, which the memory
    # budget counts with the stored run (the reference has the state at t_end too).
    arrays = ("t", "y", "u", "x", "estimate", "e", "reference", "envelope", "relay")
    made = sum(getattr(tr, name).nbytes for name in arrays)
    assert dg.ARRAY_BYTES_PER_SAMPLE * len(tr) <= made <= dg.ARRAY_BYTES_PER_SAMPLE * len(tr) + 24
    assert geared.other.nbytes == 16 * len(geared)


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
    # One pattern: each object reduces to its constructor's arguments (the core's run to its
    # type, within a trajectory as its arrays' shapes and bytes).
    tr = dg.simulate(torsional, (0.5, 1.5), 1.0, counts_per_rev=16000, seed=0)
    load, (axis, target, settings, packed) = tr.__reduce__()
    assert load(axis, target, settings, packed)._run == tr._run
    run = tr._run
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
    with raises_named(cs.InvalidInputError, "x", "must be finite, got [NaN, ", "] at 7"):
        rebuilt(x=x)
    t = tr.t.copy()
    t[[3, 4]] = t[[4, 3]]
    with raises_named(cs.InvalidInputError, "t", "must be the sorted sampling instants", "t[3]"):
        rebuilt(t=t)
    u = tr.u.copy()
    u[0] += 1.0
    with raises_named(cs.InvalidInputError, "u", "u[0] = ", "is not the held control"):
        rebuilt(u=u)
    with raises_named(cs.InvalidInputError, "x", "must have shape (n, 2)"):
        rebuilt(x=np.zeros((len(tr), 3)))
    with raises_named(cs.InvalidInputError, "other", "a run without backlash"):
        rebuilt(other=tr.x, other_end=tr.x_end)
    with raises_named(cs.InvalidInputError, "target", "a constant target 0.5"):
        rebuilt(target=0.5)

    class Tampered:
        """Pickles as the run with ``x`` corrupted."""

        def __reduce__(self) -> tuple[Any, ...]:
            return (run_type, tuple({**given, "x": x}.values()))

    # So does loading a pickle that carries such arrays.
    with raises_named(cs.InvalidInputError, "x", "must be finite, got [NaN, ", "] at 7"):
        pickle.loads(pickle.dumps(Tampered()))
    # The configuration's names are parsed by the core (the accepted ones listed).
    with raises_named(cs.InvalidInputError, "measure", "must be 'motor' or 'load'"):
        type(config)(*config.__reduce__()[1][:15], "gearbox", config.max_samples)
    # The axis, settings and target restored beside the run must be the run's.
    restore = dg.DigitalTrajectory
    with raises_named(cs.InvalidInputError, "seed", "differs from the configuration"):
        restore(axis, target, dataclasses.replace(settings, seed=1), run)
    with raises_named(cs.InvalidInputError, "axis", "differs"):
        restore(cs.Axis(2.0, 5.0, 1.0), target, settings, run)
    with raises_named(
        cs.InvalidInputError,
        "target",
        "the run's reference is the constant 0, got the constant 0.5",
    ):
        restore(axis, 0.5, settings, run)
    with raises_named(cs.InvalidInputError, "target", "got a moving one"):
        restore(axis, cs.Reference.cosine(), settings, run)
    with pytest.raises(TypeError, match=r"run must be a cruise_smc\._core\.DigitalRun"):
        restore(axis, target, settings, pickle.dumps(run))  # type: ignore[arg-type]
    with raises_named(cs.InvalidInputError, "backlash", "dense evaluation is not offered"):
        pickle.loads(pickle.dumps(runs[3])).sample([0.5])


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
    with raises_named(
        cs.InvalidParameterError, "gain", "at the median b = 2: the gain makes the observer"
    ):
        cs._core.digital_check_gain_for_any_b((-3.0, 9.0), 2.0)

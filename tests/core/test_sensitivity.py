"""Exact sensitivities of single runs (``simulate(..., sensitivity=True)``).

The reference is an independent 40-digit closed-form simulator written here with mpmath
(the segment formulas of the theory pages, bracketed root finding; nothing of the engine),
differentiated by central differences with a step of 1e-15: truncation ~1e-30 and rounding
~1e-25, so its derivatives are exact to far below what a double can carry.
"""

from __future__ import annotations

import pickle
import sys
from pathlib import Path
from typing import Any

import mpmath as mp
import numpy as np
import pytest

import cruise_smc as cs

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from errtools import raises_named

mp.mp.dps = 40
PARAMS = cs.SENSITIVITY_PARAMS


# -- an independent high-precision simulator ----------------------------------------------
def _free(x1: Any, x2: Any, c: Any, b: Any, tau: Any) -> tuple[Any, Any]:
    """State after tau on a free segment with terminal velocity c (x2' = -b (x2 - c))."""
    e = mp.exp(-b * tau)
    return x1 + c * tau + (x2 - c) * (1 - e) / b, c + (x2 - c) * e


def _time_to_velocity(x2: Any, v: Any, c: Any, b: Any) -> Any:
    return mp.log((x2 - c) / (v - c)) / b


def _lyapunov(x1: Any, x2: Any, alpha: Any, d: Any) -> Any:
    return x2**2 / 2 + alpha * abs(x1) - d * x1


def _root(f: Any, lo: Any, hi: Any) -> Any:
    """The root of f on [lo, hi] (a sign change), by the Illinois method, to 40 digits."""
    return mp.findroot(f, (lo, hi), solver="illinois", tol=mp.mpf(10) ** -70, maxsteps=400)


def mp_run(
    p: tuple[Any, ...], t_end: float | None, tol: float | None
) -> list[tuple[Any, Any, Any, str]]:
    """Events ``(t, e1, e2, kind)`` of a run from ``p = (x1_0, x2_0, b, alpha, beta, d)``
    (target 0), following the mode rules of the engine's documentation."""
    x1, x2, b, alpha, beta, d = (mp.mpf(v) for v in p)
    t = mp.mpf(0)
    horizon = mp.inf if t_end is None else mp.mpf(t_end)
    thr = None if tol is None else (alpha - abs(d)) * mp.mpf(tol)
    if x1 > 0:
        mode = "sigma+" if x2 > -beta else ("slide+" if x2 == -beta else "sigma-")
    elif x1 < 0:
        mode = "sigma-" if x2 < beta else ("slide-" if x2 == beta else "sigma+")
    else:
        mode = "sigma+" if x2 > 0 else ("sigma-" if x2 < 0 else "rest")
    events = [(t, x1, x2, "start")]
    if thr is not None and _lyapunov(x1, x2, alpha, d) <= thr:
        return [*events, (t, x1, x2, "settled")]
    for _ in range(200):
        if mode.startswith("slide"):
            side = 1 if mode == "slide+" else -1
            tau = abs(x1) / beta

            def state(s: Any, x1: Any = x1, x2: Any = x2, side: int = side) -> tuple[Any, Any]:
                return x1 - side * beta * s, x2

            end = (mp.mpf(0), x2, "slide_end", "sigma-" if side > 0 else "sigma+")
        elif mode == "rest":
            tau, end = mp.inf, None

            def state(s: Any, x1: Any = x1, x2: Any = x2) -> tuple[Any, Any]:
                return x1, x2
        else:
            s_ = 1 if mode == "sigma+" else -1
            c = (d - alpha * s_) / b
            side = (1 if x2 > 0 else -1) if x1 == 0 else (1 if x1 > 0 else -1)

            def state(s: Any, x1: Any = x1, x2: Any = x2, c: Any = c) -> tuple[Any, Any]:
                return _free(x1, x2, c, b, s)

            vstar = -side * beta
            tv = _time_to_velocity(x2, vstar, c, b)
            x1v = state(tv)[0]
            if not (x1 == 0 and abs(x2) <= beta) and x1v * side > 0:
                tau, end = tv, (x1v, vstar, "slide_start", "slide+" if side > 0 else "slide-")
            else:
                lo = _time_to_velocity(x2, 0, c, b) if x2 * side > 0 else mp.mpf(0)
                tau = _root(lambda s, state=state: state(s)[0], lo, tv)
                v = state(tau)[1]
                if side == s_:
                    kind, nxt = "switch", ("sigma+" if v > 0 else "sigma-")
                else:
                    kind, nxt = "axis", mode
                end = (mp.mpf(0), v, kind, nxt)
        if thr is not None:
            xe = state(tau) if end is None or tau == mp.inf else (end[0], end[1])
            if tau != mp.inf and _lyapunov(*xe, alpha, d) <= thr:
                ts = _root(lambda s, state=state: _lyapunov(*state(s), alpha, d) - thr, 0, tau)
                if t + ts <= horizon:
                    xs = state(ts)
                    return [*events, (t + ts, xs[0], xs[1], "settled")]
        if t + tau >= horizon:
            xe = state(horizon - t)
            return [*events, (horizon, xe[0], xe[1], "end")]
        assert end is not None
        t += tau
        x1, x2, kind, mode = end[0], end[1], end[2], end[3]
        events.append((t, x1, x2, kind))
    raise AssertionError("more than 200 events")


def mp_sensitivity(
    p: tuple[float, ...], t_end: float | None, tol: float | None, kinds: list[str]
) -> np.ndarray:
    """Central differences (n, 3, 6) of the 40-digit simulator; NaN for a column whose
    perturbed runs do not have the event sequence ``kinds``."""
    out = np.full((len(kinds), 3, 6), np.nan)
    for j in range(6):
        h = mp.mpf(10) ** -15 * max(1, abs(mp.mpf(p[j])))
        runs = []
        for sign in (1, -1):
            q = [mp.mpf(v) for v in p]
            q[j] += sign * h
            runs.append(mp_run(tuple(q), t_end, tol))
        if [e[3] for e in runs[0]] != kinds or [e[3] for e in runs[1]] != kinds:
            continue
        for k, (a, b_) in enumerate(zip(*runs, strict=True)):
            for r in range(3):
                out[k, r, j] = float((a[r] - b_[r]) / (2 * h))
    return out


def _case(
    p: tuple[float, ...], t_end: float | None = None, tol: float | None = None
) -> tuple[cs.Trajectory, np.ndarray]:
    axis = cs.Axis(*p[2:])
    tr = cs.simulate(axis, p[:2], t_end, settle_tol=tol, sensitivity=True)
    mine = mp_run(p, t_end, tol)
    assert [e[3] for e in mine] == tr.kind.tolist()
    for k, e in enumerate(mine):
        assert abs(float(e[0]) - tr.t[k]) <= 1e-11 * max(1.0, abs(tr.t[k]))
    return tr, mp_sensitivity(p, t_end, tol, tr.kind.tolist())


def _close(exact: np.ndarray, ref: np.ndarray, rtol: float = 1e-8) -> int:
    """Asserts agreement where the reference exists; returns how many columns it had."""
    have = np.isfinite(ref)
    assert np.isfinite(exact[have]).all()
    scale = 1.0 + np.abs(ref[have])
    err = np.abs(exact[have] - ref[have]) / scale
    assert err.max(initial=0.0) <= rtol, (err.max(), np.argwhere(have)[np.argmax(err)])
    return int(have[1:].all(axis=(0, 1)).sum()) if len(ref) > 1 else 6


TORSIONAL = (0.05 / 0.0206, 0.1 / 0.0206, 1.0, 0.0)

NAMED = {
    "slide_and_oscillation": ((0.5, 1.5, *TORSIONAL), 3.0, None),
    "disturbed": ((2.0, -0.5, 2.0, 5.0, 1.0, 0.5), 2.0, None),
    "t_basin": ((0.05, -0.5, 2.0, 5.0, 1.0, 0.0), 0.6, None),
    "axis_crossing": ((-0.2, 3.0, 2.0, 5.0, 1.0, 0.2), 1.0, None),
    "settling": ((2.0, 0.5, 2.0, 5.0, 1.0, 0.3), None, 2e-2),
    "settling_on_a_slide": ((3.0, 0.5, 2.0, 5.0, 0.1, 0.2), None, 0.5),
}


@pytest.mark.parametrize("name", sorted(NAMED))
def test_named_cases_match_40_digit_central_differences(name: str) -> None:
    p, t_end, tol = NAMED[name]
    tr, ref = _case(p, t_end, tol)
    assert _close(tr.sensitivity, ref) == 6
    assert (tr.sensitivity_flags == 0).all()


def test_random_cases_match_40_digit_central_differences() -> None:
    rng = np.random.default_rng(17)
    kinds: set[str] = set()
    columns = cases = 0
    for _ in range(12):
        b, beta, d = rng.uniform(0.5, 3.0), rng.uniform(0.3, 1.5), rng.uniform(-1.0, 1.0)
        alpha = (b * beta + abs(d)) * rng.uniform(1.2, 3.0)
        p = (*rng.uniform(-2.5, 2.5, 2), b, alpha, beta, d)
        if rng.uniform() < 0.35:
            t_end, tol = None, float(rng.uniform(0.02, 0.2))
        else:
            t_end, tol = float(rng.uniform(1.0, 3.5)), None
        tr, ref = _case(p, t_end, tol)
        kinds.update(tr.kind.tolist())
        columns += _close(tr.sensitivity, ref)
        cases += 1
    assert {"slide_start", "slide_end", "switch", "settled", "end"} <= kinds
    assert columns >= 0.9 * 6 * cases


def test_dense_derivatives_match_finite_differences_of_the_engine() -> None:
    p = (2.0, -0.5, 2.0, 5.0, 1.0, 0.5)
    tr = cs.simulate(cs.Axis(*p[2:]), p[:2], 3.0, target=0.7, sensitivity=True)
    ts = np.array([0.0, 0.1, 0.7, 1.3, 2.2, 2.9, 3.0])
    x, dx = tr.sample(ts, sensitivity=True)
    assert np.array_equal(x, tr.sample(ts)) and dx.shape == (7, 2, 6)
    for j in range(6):
        h = 1e-6 * max(1.0, abs(p[j]))
        runs = []
        for sign in (1, -1):
            q = list(p)
            q[j] += sign * h
            runs.append(cs.simulate(cs.Axis(*q[2:]), q[:2], 3.0, target=0.7).sample(ts))
        fd = (runs[0] - runs[1]) / (2 * h)
        np.testing.assert_allclose(dx[:, :, j], fd, rtol=1e-6, atol=1e-6)
    x0, dx0 = tr.sample(0.7, sensitivity=True)
    assert x0.shape == (2,) and dx0.shape == (2, 6)
    np.testing.assert_array_equal(dx0, dx[2])


def test_target_derivative_by_translation_matches_finite_differences() -> None:
    p = (2.0, -0.5, 2.0, 5.0, 1.0, 0.5)
    axis = cs.Axis(*p[2:])
    tr = cs.simulate(axis, p[:2], 3.0, target=0.4, sensitivity=True)
    h = 1e-6
    hi = cs.simulate(axis, p[:2], 3.0, target=0.4 + h)
    lo = cs.simulate(axis, p[:2], 3.0, target=0.4 - h)
    fd_t = (hi.t - lo.t) / (2 * h)
    fd_x = (hi.x - lo.x) / (2 * h)
    np.testing.assert_allclose(tr.target_sensitivity[:, 0], fd_t, atol=1e-6)
    np.testing.assert_allclose(tr.target_sensitivity[:, 1:], fd_x, atol=1e-6)
    # The absolute initial state does not move with the target.
    np.testing.assert_array_equal(tr.target_sensitivity[0], [0.0, 0.0, 0.0])


def test_a_reference_target_moves_the_event_states_with_the_event_times() -> None:
    ref = cs.Reference.cosine(amplitude=1.0, omega=1.0)
    p = (0.0, 0.0, *TORSIONAL)
    tr = cs.simulate(cs.Axis(*p[2:]), p[:2], 4.0, target=ref, sensitivity=True)
    n = min(len(tr), 8)
    for j in (1, 2, 3, 5):
        h = 1e-6 * max(1.0, abs(p[j]))
        runs = []
        for sign in (1, -1):
            q = list(p)
            q[j] += sign * h
            runs.append(cs.simulate(cs.Axis(*q[2:]), q[:2], 4.0, target=ref))
        assert all(r.kind[:n].tolist() == tr.kind[:n].tolist() for r in runs)
        fd_t = (runs[0].t[:n] - runs[1].t[:n]) / (2 * h)
        fd_x = (runs[0].x[:n] - runs[1].x[:n]) / (2 * h)
        np.testing.assert_allclose(tr.sensitivity[:n, 0, j], fd_t, rtol=1e-5, atol=1e-6)
        np.testing.assert_allclose(tr.sensitivity[:n, 1:, j], fd_x, rtol=1e-5, atol=1e-6)
    with raises_named(cs.InvalidInputError, "target", "constant target only"):
        _ = tr.target_sensitivity


def test_where_no_derivative_exists_the_entries_are_nan_and_flagged() -> None:
    flag = cs.SensitivityFlag
    # A start in Sigma00: the x1(0) column after the start; the others are exact.
    p = (0.0, 0.5, 2.0, 5.0, 1.0, 0.1)
    tr, ref = _case(p, 0.8, None)
    s = tr.sensitivity
    assert np.isnan(s[1:-1, :, 0]).all() and np.isfinite(s[1:, :, 1:]).all()
    assert np.isnan(s[-1, 1:, 0]).all() and s[-1, 0, 0] == 0.0  # the horizon is fixed
    assert (tr.sensitivity_flags[1:] == flag.START_ON_SWITCHING).all()
    assert tr.sensitivity_flags[0] == 0
    _close(s[:, :, 1:], ref[:, :, 1:])
    # At the origin: the initial-state columns; the parameters do not move the equilibrium.
    tr = cs.simulate(cs.Axis(2.0, 5.0, 1.0, 0.4), (0.0, 0.0), 1.0, sensitivity=True)
    assert np.isnan(tr.sensitivity[-1, 1:, :2]).all()
    np.testing.assert_array_equal(tr.sensitivity[-1, :, 2:], 0.0)
    assert tr.sensitivity_flags[-1] == flag.START_AT_REST
    # Settling with d = 0: the threshold (alpha - |d|) tol has no derivative in d.
    tr = cs.simulate(cs.Axis(2.0, 5.0, 1.0), (2.0, 0.5), None, settle_tol=1e-2, sensitivity=True)
    assert np.isnan(tr.sensitivity[-1, :, 5]).all()
    assert np.isfinite(tr.sensitivity[-1, :, :5]).all()
    assert tr.sensitivity_flags[-1] == flag.SETTLE_D_ZERO
    # A start already settled, with room: nothing moves.
    tr = cs.simulate(
        cs.Axis(2.0, 5.0, 1.0, 0.3), (1e-4, 0.0), None, settle_tol=1e-3, sensitivity=True
    )
    np.testing.assert_array_equal(tr.sensitivity[-1], tr.sensitivity[0])


def test_pickles_recompute_and_bad_requests_are_refused() -> None:
    axis = cs.Axis(2.0, 5.0, 1.0, 0.3)
    tr = cs.simulate(axis, (2.0, 0.5), None, settle_tol=1e-3, sensitivity=True)
    back = pickle.loads(pickle.dumps(tr))
    assert back.has_sensitivity
    np.testing.assert_array_equal(back.sensitivity, tr.sensitivity)
    np.testing.assert_array_equal(back.sensitivity_flags, tr.sensitivity_flags)
    assert not tr.sensitivity.flags.writeable
    assert tr.nbytes == len(tr) * (cs.trajectory.EVENT_BYTES + cs.trajectory.SENSITIVITY_BYTES)
    plain = cs.simulate(axis, (2.0, 0.5), 1.0)
    assert not plain.has_sensitivity
    assert not pickle.loads(pickle.dumps(plain)).has_sensitivity
    with raises_named(cs.InvalidInputError, "sensitivity", "simulate it with sensitivity=True"):
        _ = plain.sensitivity
    with raises_named(cs.InvalidInputError, "sensitivity", "simulate it with sensitivity=True"):
        plain.sample(0.5, sensitivity=True)
    with pytest.raises(TypeError, match="sensitivity must be a bool"):
        cs.simulate(axis, (2.0, 0.5), 1.0, sensitivity=1)  # type: ignore[arg-type]
    # The memory check counts the sensitivities' bytes.
    cs.simulate(axis, (2.0, 0.5), 1.0, max_events=10_000, memory_budget=3_000_000)
    with raises_named(cs.MemoryBudgetError, "max_events", "with sensitivities"):
        cs.simulate(
            axis, (2.0, 0.5), 1.0, max_events=10_000, memory_budget=3_000_000, sensitivity=True
        )
    assert cs.SENSITIVITY_PARAMS == ("x1_0", "x2_0", "b", "alpha", "beta", "d")


def _single_run_gradients(tr: cs.Trajectory, beta: float) -> np.ndarray:
    """The batch's four outcome gradients (4, 7) from one run's event sensitivities."""
    out = np.full((4, 7), np.nan)
    s = tr.sensitivity
    kinds, e = tr.kind.tolist(), tr.e

    def put(row: int, g: np.ndarray) -> None:
        out[row, :6] = g
        out[row, 6] = -g[0]

    if "slide_start" in kinds and not np.isnan(tr.time_to_cruise):
        k = kinds.index("slide_start")
        put(0, s[k, 0])
        if not np.isnan(tr.cruise_duration):
            g = s[k, 1] * np.sign(e[k, 0]) / beta
            g[4] -= abs(e[k, 0]) / beta**2
            put(1, g)
    arrived = np.flatnonzero((e[:, 0] == 0.0) & (np.abs(e[:, 1]) <= beta))
    if len(arrived):
        put(2, s[arrived[0], 0])
    if tr.status == "settled":
        put(3, s[-1, 0])
    return out


@pytest.mark.parametrize("shared", [True, False])
def test_batch_gradients_are_the_single_run_ones(shared: bool) -> None:
    rng = np.random.default_rng(3)
    x1, x2 = rng.uniform(-3, 3, 200), rng.uniform(-3, 3, 200)
    b = 1.5 if shared else rng.uniform(1.0, 2.0, 200)
    res = cs.run_batch(
        x1, x2, b=b, alpha=6.0, beta=1.0, d=0.4, target=0.3, t_end=10.0, settle_tol=1e-2,
        sensitivity=True,
    )  # fmt: skip
    assert res.gradients is not None and res.gradients.shape == (200, 4, 7)
    assert not res.gradients.flags.writeable
    plain = cs.run_batch(
        x1, x2, b=b, alpha=6.0, beta=1.0, d=0.4, target=0.3, t_end=10.0, settle_tol=1e-2
    )
    assert plain.gradients is None
    np.testing.assert_array_equal(res.settle_time, plain.settle_time)
    bs = np.broadcast_to(b, (200,))
    for i in range(200):
        tr = cs.simulate(
            cs.Axis(float(bs[i]), 6.0, 1.0, 0.4), (x1[i], x2[i]), 10.0, target=0.3,
            settle_tol=1e-2, sensitivity=True,
        )  # fmt: skip
        np.testing.assert_allclose(
            res.gradients[i], _single_run_gradients(tr, 1.0), rtol=1e-9, atol=1e-12
        )
    assert np.isfinite(res.gradients[:, 3]).mean() > 0.5
    # The flags say why a row is NaN: nonzero exactly where a row of an outcome that
    # happened has a NaN entry.
    assert res.gradient_flags is not None and res.gradient_flags.shape == (200, 4)
    assert res.gradient_flags.dtype == np.uint8 and not res.gradient_flags.flags.writeable
    happened = np.isfinite(np.stack([getattr(res, o) for o in cs.batch.GRADIENT_OUTCOMES], -1))
    row_nan = np.isnan(res.gradients).any(axis=-1)
    np.testing.assert_array_equal((res.gradient_flags != 0)[happened], row_nan[happened])
    assert (res.gradient_flags[~happened] == 0).all()


def test_batch_flags_name_the_starts_without_a_derivative() -> None:
    flag = cs.SensitivityFlag
    # On a sliding line, in Sigma00, at the origin, a generic start (error = x1 - 0.5).
    x1 = np.array([2.5, 0.5, 0.5, 2.0])
    x2 = np.array([-1.0, 0.5, 0.0, 0.3])
    for d, settle in [(0.4, 0), (0.0, flag.SETTLE_D_ZERO)]:
        res = cs.run_batch(
            x1, x2, b=1.5, alpha=6.0, beta=1.0, d=d, target=0.5, t_end=20.0, settle_tol=1e-2,
            sensitivity=True,
        )  # fmt: skip
        assert res.gradients is not None and res.gradient_flags is not None
        fl, g = res.gradient_flags, res.gradients
        assert fl[0, 0] == fl[0, 1] == flag.START_ON_SLIDING_LINE
        assert np.isnan(g[0, 0, [1, 4]]).all() and np.isfinite(g[0, 0, [0, 2, 3, 5, 6]]).all()
        assert fl[1, 2] == flag.START_ON_SWITCHING and np.isnan(g[1, 2, [0, 6]]).all()
        assert fl[2, 2] == flag.START_AT_REST
        assert fl[3, 0] == fl[3, 2] == 0 and np.isfinite(g[3, [0, 2]]).all()
        assert fl[3, 3] == settle and np.isnan(g[3, 3, 5]) == (d == 0.0)


def test_batch_gradients_match_finite_differences_of_the_batch() -> None:
    rng = np.random.default_rng(8)
    base = {
        "x1": rng.uniform(-3, 3, 50),
        "x2": rng.uniform(-3, 3, 50),
        "b": 1.5,
        "alpha": 6.0,
        "beta": 1.0,
        "d": 0.4,
        "target": 0.3,
    }
    opts = {"t_end": 10.0, "settle_tol": 1e-2}
    res = cs.run_batch(**base, **opts, sensitivity=True)
    assert res.gradients is not None
    for j, name in enumerate(cs.batch.GRADIENT_PARAMS):
        key = {"x1_0": "x1", "x2_0": "x2"}.get(name, name)
        h = 1e-6
        hi, lo = dict(base), dict(base)
        hi[key] = base[key] + h
        lo[key] = base[key] - h
        rh, rl = cs.run_batch(**hi, **opts), cs.run_batch(**lo, **opts)
        for r, out in enumerate(cs.batch.GRADIENT_OUTCOMES):
            fd = (getattr(rh, out) - getattr(rl, out)) / (2 * h)
            g = res.gradients[:, r, j]
            both = np.isfinite(fd) & np.isfinite(g)
            # Away from kinks (a sample whose perturbed runs differ in structure), the two agree.
            close = np.abs(fd - g) <= 1e-5 * (1 + np.abs(g))
            assert close[both].mean() > 0.95, (out, name)
            assert both.sum() >= 20 or out == "cruise_duration", (out, name, both.sum())


def test_monte_carlo_gradients_are_the_batch_ones_and_resume_keeps_them() -> None:
    from cruise_smc.montecarlo import Uniform, monte_carlo, relative

    spec = {
        "x1": Uniform(-2, 2),
        "x2": 0.5,
        "b": relative(2.0, 0.2),
        "alpha": 5.0,
        "beta": 1.0,
        "d": 0.3,
    }
    kw: dict[str, Any] = {"seed": 1, "settle_tol": 1e-2, "t_end": 10.0, "progress": False}
    sweep = monte_carlo(spec, 700, chunk_size=256, sensitivity=True, **kw)
    g = sweep.outcomes.gradients
    assert g is not None and g.shape == (700, 4, 7)
    res = cs.run_batch(
        sweep.inputs["x1"], 0.5, b=sweep.inputs["b"], alpha=5.0, beta=1.0, d=0.3,
        settle_tol=1e-2, t_end=10.0, sensitivity=True,
    )  # fmt: skip
    assert res.gradients is not None
    np.testing.assert_array_equal(g, res.gradients)
    np.testing.assert_array_equal(sweep.outcomes.gradient_flags, res.gradient_flags)
    assert np.isfinite(g[:, 3, :5]).mean() > 0.9
    again = monte_carlo(spec, 700, chunk_size=256, sensitivity=True, resume=sweep, **kw)
    np.testing.assert_array_equal(again.outcomes.gradients, g)
    np.testing.assert_array_equal(again.outcomes.gradient_flags, res.gradient_flags)
    plain = monte_carlo(spec, 700, chunk_size=256, **kw)
    assert plain.outcomes.gradients is None
    with pytest.raises(ValueError, match="resume"):
        monte_carlo(spec, 700, chunk_size=256, sensitivity=True, resume=plain, **kw)
    with pytest.raises(TypeError, match="sensitivity must be a bool"):
        monte_carlo(spec, 10, sensitivity="yes", **kw)  # type: ignore[arg-type]


def test_batch_gradients_with_arrival_stops_and_flagged_rows() -> None:
    axis = cs.Axis(2.0, 5.0, 1.0, 0.3)
    x1 = np.array([2.0, -1.0, 0.05])
    res = cs.run_batch(x1, 0.5, axis, stop_at_arrival=True, sensitivity=True)
    assert res.gradients is not None
    full = cs.run_batch(x1, 0.5, axis, t_end=20.0, sensitivity=True)
    assert full.gradients is not None
    np.testing.assert_array_equal(res.gradients[:, :3], full.gradients[:, :3])
    assert np.isnan(res.gradients[:, 3]).all()  # no settling rule
    bad = cs.run_batch(
        x1, 0.5, b=2.0, alpha=np.array([5.0, 1.0, 5.0]), beta=1.0, d=0.3, t_end=5.0,
        on_invalid="flag", sensitivity=True,
    )  # fmt: skip
    assert bad.gradients is not None
    assert np.isnan(bad.gradients[1]).all() and np.isfinite(bad.gradients[0, 0]).all()

"""Joint Filippov sliding on two switching lines, checked against SciPy and a convex
combination solved by hand."""

from __future__ import annotations

import numpy as np
import numpy.typing as npt
from scipy.integrate import solve_ivp

import cruise_smc as cs
import cruise_smc.robot as rb

B, ALPHA, BETA, V0, P = 2.0, 3.0, 0.5, 1.5, 0.8
# True inertia M = P_MAT^-1, nominal I: the closed loop is q'' = P_MAT (u - b q'), u = -alpha s.
P_MAT = np.array([[1.0, P], [P, 1.0]])


def _model(m: npt.NDArray[np.float64]) -> rb.PythonModel:
    return rb.PythonModel(
        inertia=lambda q: m,
        coriolis=lambda q, dq: np.zeros((2, 2)),
        gravity=lambda q: np.zeros(2),
        dof=2,
    )


def _field(s: npt.NDArray[np.float64], e2: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
    """e2' = P (-alpha s - b e2), the closed loop affine in the relays (target 0)."""
    return np.asarray(P_MAT @ (-ALPHA * s - B * e2), dtype=np.float64)


def test_two_lines_that_slide_only_jointly() -> None:
    """From e = (-1, 1.5) on both axes (s = +1) both reach their lines e2 = beta together.
    Each axis alone, the other's relay held at +1, needs |s_i| > 1 (it would cross); the
    Filippov combination on both lines, G s = -a solved by hand, lies in [-1, 1]^2: the run
    slides on the intersection at the time SciPy finds, at the cruise speed."""
    e2_line = np.full(2, BETA)
    a = _field(np.zeros(2), e2_line)
    g = -ALPHA * P_MAT
    for i in range(2):
        k = 1 - i
        alone = -(a[i] + g[i, k] * 1.0) / g[i, i]  # e2_i' = 0 with s_k = +1
        assert alone < -1.0
    joint = np.linalg.solve(g, -a)
    np.testing.assert_allclose(joint, [-B * BETA / ALPHA] * 2, rtol=1e-14)
    assert np.all(np.abs(joint) <= 1.0)

    # The free phase with SciPy: y = (e1, e2), s = (+1, +1), until e2_0 = beta.
    def rhs(t: float, y: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
        return np.concatenate([y[2:], _field(np.ones(2), y[2:])])

    def reach(t: float, y: npt.NDArray[np.float64]) -> float:
        return float(y[2] - BETA)

    reach.terminal = True  # type: ignore[attr-defined]
    sol = solve_ivp(
        rhs, (0.0, 1.0), [-1.0, -1.0, V0, V0], method="DOP853", events=reach,
        rtol=1e-13, atol=1e-14,
    )  # fmt: skip
    t_a = float(sol.t_events[0][0])
    e1_a = sol.y_events[0][0][:2]

    times = t_a + 0.1 * np.arange(1, 10)
    tr = rb.simulate(
        _model(np.linalg.inv(P_MAT)), [cs.Axis(B, ALPHA, BETA)] * 2, [-1.0, -1.0], [V0, V0],
        1.2, nominal=_model(np.eye(2)), rtol=1e-12, atol=1e-14, samples=times,
    )  # fmt: skip
    assert list(tr.event_kind) == ["start", "slide_start", "slide_start", "end"]
    assert sorted(tr.event_axis[1:3]) == [0, 1]  # one event each, at one instant
    np.testing.assert_allclose(tr.event_t[1:3], [t_a, t_a], atol=1e-9)
    np.testing.assert_allclose(tr.event_q[1], e1_a, atol=1e-9)
    np.testing.assert_allclose(tr.q, e1_a + BETA * (times - t_a)[:, None], atol=1e-9)
    np.testing.assert_allclose(tr.u, np.tile(-ALPHA * joint, (len(times), 1)), atol=1e-12)
    np.testing.assert_allclose(tr.sigma, 0.0, atol=1e-12)
    assert (tr.mode == "slide-").all()

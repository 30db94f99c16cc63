"""Asymptotics of the oscillation phase derived in docs/theory/oscillation.md (ours, not the
paper's): crossing speeds ``v_n ~ 3 alpha / (2 b n)``, switch counts ``~ exp(b t / 3)``, and
``n(t) ~ 3 alpha / (2 b v0) (exp(b t / 3) - 1)`` for tiny starts. Each is checked against the
engine's exact events, with tolerances set by the size of the neglected terms (``O(log n / n)``
and ``O(eps0)`` relative)."""

from __future__ import annotations

import numpy as np

import cruise_smc as cs


def _switches(axis: cs.Axis, v0: float, **kw: float) -> tuple[np.ndarray, np.ndarray]:
    """Times and speeds of the ``switch`` events of the oscillation started at ``(0, v0)``."""
    tr = cs.simulate(axis, (0.0, v0), **kw)
    sw = tr.kind == "switch"
    return tr.t[sw], np.abs(tr.e[sw, 1])


def test_crossing_speeds_decay_like_3_alpha_over_2_b_n(torsional: cs.Axis) -> None:
    b, alpha = torsional.b, torsional.alpha
    _, v = _switches(torsional, torsional.beta, t_end=1e6, max_events=50_000)
    assert v.size == 50_000
    n = np.arange(1, v.size + 1)
    ratio = n * v / (1.5 * alpha / b)
    # 1/eps_n = 1/eps_0 + 2n/3 + O(log n): the ratio tends to 1 like log(n)/n.
    assert abs(ratio[-1] - 1.0) < 5e-4
    assert abs(ratio[999] - 1.0) < 1e-2
    # and the speeds decrease at every switch (V decreases in G).
    assert np.all(np.diff(v) < 0)


def test_switch_count_grows_like_exp_b_t_over_3(torsional: cs.Axis) -> None:
    b = torsional.b
    t, _ = _switches(torsional, torsional.beta, t_end=1e6, max_events=100_000)
    n = np.arange(1, t.size + 1)
    late = t > t[-1] - 5.0
    slope = np.polyfit(t[late], np.log(n[late]), 1)[0]
    assert abs(slope / (b / 3.0) - 1.0) < 1e-2


def test_switch_count_of_a_tiny_start_is_proportional_to_1_over_v0(torsional: cs.Axis) -> None:
    b, alpha = torsional.b, torsional.alpha
    horizon = 2.0
    counts = {}
    for v0 in (1e-3, 2e-4):
        t, _ = _switches(torsional, v0, t_end=horizon)
        counts[v0] = t.size
        predicted = 1.5 * alpha / (b * v0) * np.expm1(b * horizon / 3.0)
        assert abs(t.size / predicted - 1.0) < 1e-3, (v0, t.size, predicted)
    assert abs(counts[2e-4] / counts[1e-3] / 5.0 - 1.0) < 1e-3

"""The ``"digital"`` model of :func:`cruise_smc.design.identify`: a positions-only log of the
*sampled* loop (:mod:`cruise_smc.digital`), fitted through the controller replayed on the log.

The bench's controller is known and deterministic: at each sample it read the logged position
``y_k`` (quantised, with the noise), updated its speed estimate ``v_k`` and commanded the relay
``r_k = sign(beta sgn(y_k - xd) + v_k)`` (``sign(0) = 0``), the held torque fraction being
``s_k = -r_k`` (applied on ``[t_k, t_{k+1})``, or one period later with ``delay``). With the
discrete observer (Example 10) ``xh_{k+1} = Ad xh_k + Bu u_k + By y_k``, ``xh_0 = (y_0, 0)``,
``v_k = xh_k[1]``, ``u_k = alpha s_k`` the applied control and
``[Ad, Bu, By] = [I 0] exp([[F, B, K], [0, 0, 0]] h)``, ``F = [[-k1, 1], [-k2, -b]]``; with
the difference observer ``v_k = (y_k - y_{k-1}) / h`` (``v_0 = 0``). :func:`replay` runs this
on the log with the core's controller, the one :func:`cruise_smc.digital.simulate` runs
(``smc_core::digital::law``): for the true ``(b, alpha)`` it gives back the bench's decisions
exactly (noise included: the controller saw the logged ``y``), so the model

``x1(t_k; theta)`` = the plant ``x2' = -b x2 + alpha s_k(b, alpha) + d`` from ``(x1_0, x2_0)``
under the zero-order hold (:func:`cruise_smc.design.propagate`)

is the loop that produced the log, with the feedback closed through the logged positions. The
decisions depend on ``b`` and ``alpha`` only (through the observer; not at all with the
difference observer) and are piecewise constant in them; for fixed decisions the positions are
smooth, closed-form, and *linear* in ``(d, x1_0, x2_0)``.

Why not the simulated loop (:func:`cruise_smc.digital.simulate` from ``theta``)? After the
reaching transient the sampled loop converges through a relay oscillation whose phase depends
chaotically on the parameters: on Example 10's noiseless log, 0.1% more ``alpha`` moves the
simulated ``x1`` by more than ten counts within 3.5 s
(``tests/design/test_design_identify.py``), and a noisy log's decisions (made on noisy
positions) are not those of a noiseless simulation at all. The output-error fit of the
simulated loop is ill-posed; the replay is not.

The fit's global stage (:func:`globalise`; ``identify`` then runs the held-decision least
squares from its result, every iterate's residual recomputed with the decisions replayed at
it, so a step that changes decisions is judged by its true sum of squares):

1. Nelder-Mead on ``(log b, log alpha)`` minimising the multiple-shooting sum of squares
   (:func:`shooting_profile`: the plant restarted from a free state every 50, then 200
   samples, so that a changed decision moves only the rest of its segment; far smoother than
   the single-shooting sum of squares, and linear in ``d`` and the segment states);
2. :func:`fixed_point`: the decisions replayed at the current ``(b, alpha)`` and the input
   model fitted with them held, alternated while the true sum of squares improves;
3. a pattern search of the neighbouring decision cells (:data:`CELL_STEPS`, 3% down to
   0.1%): fixed points from the best one with ``b``, ``alpha`` or both scaled.

Steps 1 and 3 are there because, without them, some of Example 10's noisy logs (one count of
noise) ended a few percent from the truth in another cell, with a larger sum of squares; the
coverage of the intervals over 100 seeded logs is measured by
``python benches/bench_design.py --coverage 100`` (``docs/performance.md``, Design).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import numpy as np
import numpy.typing as npt
from scipy import optimize

from .. import _core
from ..digital import DEFAULT_GAIN
from .identify import propagate

__all__ = [
    "CELL_STEPS",
    "SEGMENTS",
    "fixed_point",
    "globalise",
    "replay",
    "shooting_profile",
]

FloatArray = npt.NDArray[np.float64]


def replay(
    y: Any,
    b: float,
    alpha: float,
    beta: float,
    period: float,
    *,
    target: float = 0.0,
    observer: str = "discrete",
    gain: tuple[float, float] = DEFAULT_GAIN,
    delay: bool = False,
) -> FloatArray:
    """The torque fractions ``s_k`` (in {-1, 0, 1}, held on ``[t_k, t_{k+1})``) that the
    sampled cruise-speed controller commands on the measured positions ``y`` (module docs):
    ``r_k = sign(beta sgn(y_k - target) + v_k)``, ``s_k = -r_k`` (with ``delay``: applied one
    period later, ``s_0 = 0``), the speed estimate ``v_k`` of ``observer`` with its plant
    model ``b`` and the applied control ``u_k = alpha s_k``.

    This is :func:`cruise_smc.digital.simulate`'s controller, run by the core: on a run's
    ``y`` with the run's axis and settings (constant target, no saturation) it returns
    ``run.u / alpha``. Only ``"discrete"`` and ``"difference"`` can replay (the others need
    the true angle or speed, which a log does not have).

    Raises
    ------
    ValueError
        ``y`` empty or not finite, ``b``, ``alpha``, ``beta`` or ``period`` not finite and
        > 0, another observer, a non-finite gain (each named).
    """
    r = _core.digital_replay(
        np.ascontiguousarray(y, dtype=np.float64),
        b=b,
        alpha=alpha,
        beta=beta,
        period=period,
        observer=observer,
        gain=gain,
        delay=delay,
        target=target,
    )
    return np.asarray(r.u) / alpha


def _input_fit(
    y: FloatArray, s: FloatArray, p0: FloatArray, period: float, x0: FloatArray | None
) -> FloatArray:
    """The ``"input"`` model's least squares with the torque fractions ``s`` held: the
    parameters ``(b, alpha, d[, x1_0, x2_0])`` from ``p0``."""
    cols = [0, 1, 2] if x0 is not None else [0, 1, 2, 3, 4]

    def run(p: FloatArray) -> tuple[FloatArray, FloatArray]:
        start = (float(p[3]), float(p[4])) if x0 is None else (float(x0[0]), float(x0[1]))
        return propagate(float(p[0]), float(p[1]), float(p[2]), start, s, period)

    lower = [1e-9, 1e-9] + [-np.inf] * (len(p0) - 2)
    sol = optimize.least_squares(
        lambda p: y - run(p)[0][:, 0],
        p0,
        jac=lambda p: -run(p)[1][:, 0, cols],
        bounds=(lower, np.inf),
        method="trf",
        x_scale="jac",
        max_nfev=100,
    )
    return np.asarray(sol.x, dtype=np.float64)


def _ssr(
    y: FloatArray, p: FloatArray, s: FloatArray, period: float, x0: FloatArray | None
) -> float:
    start = (float(p[3]), float(p[4])) if x0 is None else (float(x0[0]), float(x0[1]))
    r = y - propagate(float(p[0]), float(p[1]), float(p[2]), start, s, period)[0][:, 0]
    return float(r @ r)


def fixed_point(
    y: FloatArray,
    p0: FloatArray,
    decide: Callable[[float, float], FloatArray],
    period: float,
    x0: FloatArray | None,
    max_rounds: int = 40,
    patience: int = 3,
) -> tuple[FloatArray, float, int, bool]:
    """Alternate the decisions replayed at the current ``(b, alpha)`` (``decide``) and the
    input model's fit with them held (:func:`_input_fit`) until the fit replays the decisions
    it was fitted with, the true sum of squares (decisions replayed at the fit) has not
    improved for ``patience`` rounds (the alternation can cycle between decision sets), or
    ``max_rounds``. Returns the parameters of the least true sum of squares met, that sum,
    the rounds and whether the decisions settled."""
    p = np.asarray(p0, dtype=np.float64)
    s = decide(float(p[0]), float(p[1]))
    best_p, best = p, _ssr(y, p, s, period, x0)
    settled = False
    rounds = stale = 0
    while rounds < max_rounds and stale < patience and not settled:
        rounds += 1
        p = _input_fit(y, s, p, period, x0)
        s_new = decide(float(p[0]), float(p[1]))
        settled = bool(np.array_equal(s_new, s))
        s = s_new
        ssr = _ssr(y, p, s, period, x0)
        if ssr < best:
            best_p, best, stale = p, ssr, 0
        else:
            stale += 1
    return best_p, best, rounds, settled


#: Segment lengths (samples) of :func:`globalise`'s multiple-shooting stages.
SEGMENTS = (50, 200)
#: The relative steps of :func:`globalise`'s search of the neighbouring decision cells.
CELL_STEPS = (0.03, 0.01, 0.003, 0.001)
_MAX_SWEEPS = 5
_MAX_NM = 300


def shooting_profile(
    y: FloatArray,
    b: float,
    alpha: float,
    decisions: FloatArray,
    period: float,
    segment: int,
) -> float:
    """The multiple-shooting sum of squares for fixed ``b``, ``alpha`` and decisions:
    ``min sum_k (y_k - x1_k)^2`` where every ``segment`` samples (the last segment takes the
    remainder) the plant restarts from a free state ``(x1_j, x2_j)`` and ``d`` is shared.

    On segment ``j`` the positions are ``f_k + d g_k + x1_j + x2_j e_k`` with ``f`` and ``g``
    the chained run's forced responses to ``alpha s`` and to ``d`` (the chained run's free
    response lies in the same span) and ``e_k = (1 - exp(-b (t_k - t_j))) / b``: linear in
    ``d`` and the segment states. Each segment's two columns are projected out in closed form
    (2x2 normal equations per segment), then ``d`` by one division: no dense solve. A changed
    decision moves only the rest of its segment, so this is far smoother in ``(b, alpha)``
    than the single-shooting sum of squares."""
    n = len(y)
    x, dx = propagate(b, alpha, 0.0, (0.0, 0.0), decisions, period)
    k = np.arange(n)
    nseg = max(n // segment, 1)
    seg = np.minimum(k // segment, nseg - 1)
    e = -np.expm1(-b * (k - seg * segment) * period) / b

    def project(v: FloatArray) -> FloatArray:
        """``v`` minus its least-squares fit by ``(1, e)`` on each segment."""
        s11 = np.bincount(seg, minlength=nseg).astype(np.float64)
        s1e = np.bincount(seg, e, nseg)
        see = np.bincount(seg, e * e, nseg)
        s1v = np.bincount(seg, v, nseg)
        sev = np.bincount(seg, e * v, nseg)
        det = s11 * see - s1e * s1e
        c1 = (see * s1v - s1e * sev) / det
        ce = (s11 * sev - s1e * s1v) / det
        out: FloatArray = v - c1[seg] - ce[seg] * e
        return out

    r = project(y - x[:, 0])
    g = project(dx[:, 0, 2])
    gg = float(g @ g)
    if gg > 0:
        r = r - (float(g @ r) / gg) * g
    return float(r @ r)


def globalise(
    y: FloatArray,
    p0: FloatArray,
    decide: Callable[[float, float], FloatArray],
    period: float,
    x0: FloatArray | None,
) -> tuple[FloatArray, int]:
    """The start of the held-decision least squares, in three stages:

    1. Nelder-Mead on ``(log b, log alpha)`` minimising :func:`shooting_profile` with the
       decisions replayed at each point, from ``p0``, for each segment length of
       :data:`SEGMENTS` in turn (at most 300 evaluations each);
    2. :func:`fixed_point` on the whole log from there;
    3. a pattern search over the neighbouring decision cells: fixed points from the best one
       with ``b``, ``alpha`` or both scaled by ``1 +- step`` for each step of
       :data:`CELL_STEPS`, until none is better (at most five sweeps a step); the best is the
       fixed point of least sum of squares (decisions replayed at it).

    Returns the parameters ``(b, alpha, d[, x1_0, x2_0])`` and the model evaluations used."""
    z = np.log(np.asarray(p0[:2], dtype=np.float64))
    total = 0
    for segment in SEGMENTS:

        def cost(zz: FloatArray, segment: int = segment) -> float:
            b, alpha = math.exp(float(zz[0])), math.exp(float(zz[1]))
            return shooting_profile(y, b, alpha, decide(b, alpha), period, segment)

        res = optimize.minimize(
            cost,
            z,
            method="Nelder-Mead",
            options={
                "initial_simplex": z + np.array([[0.0, 0.0], [0.1, 0.0], [0.0, 0.1]]),
                "xatol": 1e-4,
                "fatol": 0.0,
                "maxfev": _MAX_NM,
            },
        )
        z = np.asarray(res.x, dtype=np.float64)
        total += int(res.nfev)
    best_p = np.array(p0, dtype=np.float64)
    best_p[:2] = np.exp(z)
    best_ssr = math.inf

    def consider(start: FloatArray) -> bool:
        nonlocal best_p, best_ssr, total
        p, ssr, rounds, _ = fixed_point(y, start, decide, period, x0)
        total += rounds
        if ssr < best_ssr:
            best_p, best_ssr = p, ssr
            return True
        return False

    consider(best_p.copy())
    for step in CELL_STEPS:
        for _ in range(_MAX_SWEEPS):
            centre = best_p.copy()
            improved = False
            for fb, fa in ((1, 0), (-1, 0), (0, 1), (0, -1), (1, 1), (-1, -1)):
                start = centre.copy()
                start[0] *= 1 + fb * step
                start[1] *= 1 + fa * step
                improved |= consider(start)
            if not improved:
                break
    return best_p, total

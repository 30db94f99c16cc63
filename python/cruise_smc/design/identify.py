"""Identify ``b``, ``alpha``, ``d`` (and the start) of an axis from an encoder log.

Least squares on the positions, ``min sum_k ((y_k - x1(t_k; theta)) / sigma)^2``, solved by
:func:`scipy.optimize.least_squares` with the exact Jacobian (``jac=``). Three models, each the
one that produced its kind of log:

``"input"`` (a log with the applied torque fraction ``s_k``, :mod:`cruise_smc.design.log`)
    The plant alone, ``x1' = x2``, ``x2' = -b x2 + alpha s_k + d``, driven by the logged
    zero-order-hold input and propagated exactly between samples: with ``a_k = alpha s_k + d``,
    ``phi = exp(-b h)``, ``c = (1 - phi)/b``, ``g = (h - c)/b``,
    ``x2_{k+1} = phi x2_k + c a_k`` and ``x1_{k+1} = x1_k + c x2_k + g a_k``. Its Jacobian with
    respect to ``(b, alpha, d, x1_0, x2_0)`` comes from differentiating this closed form (the
    same recursions driven by the derivatives of ``phi``, ``c``, ``g`` and ``a_k``); both are
    computed by the core (:func:`propagate`, ``smc_core::digital::zoh``). The controller is
    not involved: neither ``beta`` nor the observer nor the target matter.
``"closed_loop"`` (a positions-only log of the continuous-time loop)
    The exact engine :func:`cruise_smc.simulate` with the controller's known ``beta`` and
    target, Jacobian from ``Trajectory.sample(..., sensitivity=True)`` (exact event
    sensitivities).
``"digital"`` (a positions-only log of the *sampled* loop, :mod:`cruise_smc.digital`)
    The sampled loop as configured (``period``, ``observer``, ``gain``, ``delay``, the
    controller's ``beta`` and target) with its feedback closed through the logged positions:
    the controller is replayed on ``y`` by the core (:func:`cruise_smc.design.sampled.replay`:
    the observer with the candidate ``b`` and the applied ``u = alpha s``, the relay
    ``s_k = -sign(beta sgn(y_k - xd) + v_k)``), which gives back the bench's decisions exactly
    at the true ``(b, alpha)``, noise included; the positions are then the ``"input"`` model's
    closed form driven by these decisions. As in :mod:`cruise_smc.digital`, the observer's
    plant model is the plant's own ``b`` and applied ``u = alpha s``; a bench whose observer
    was built with a nominal ``b0`` or ``alpha0`` is not this model (no option for it yet:
    the replay would need them). The relay decisions are piecewise constant in
    ``(b, alpha)`` (they do not depend on ``d`` or the start): each decision sequence owns a
    cell of parameter space in which the positions are smooth (on Example 10's noiseless log
    no decision changes within 0.1% of the truth), and one changed decision drives the
    replayed plant open loop (one period of ``2 alpha`` more or less torque moves ``x1`` by up
    to ``2 alpha h / b``, 18 mrad), so the sum of squares jumps between cells and has local
    minima. The fit is therefore global first (:func:`cruise_smc.design.sampled.globalise`:
    the decisions and the held-decision fit alternated to a fixed point, from four scalings of
    the guess of ``alpha``, then a pattern search of the neighbouring cells), then the trust
    region with the exact held-decision Jacobian, every iterate's residual recomputed with its
    own replayed decisions. The *simulated* sampled loop (:func:`cruise_smc.digital.simulate`
    from ``theta``) is not the model: after the reaching transient its relay oscillation
    depends chaotically on the parameters (0.1% more ``alpha`` moves the simulated ``x1`` by
    more than ten counts within 3.5 s), and a noisy log's decisions are not a noiseless
    simulation's.

Which information the positions-only fits use. The reaching transient at full torque gives
``b`` and ``alpha - d`` (and the start); the convergence after the cruise, at full torque the
other way, gives ``alpha + d``. During the cruise the position falls at ``beta`` whatever
``b``, ``alpha``, ``d`` in the continuous-time loop, which carries little information. In the
sampled loop the cruise is a duty cycle of full-torque periods and the convergence a relay
oscillation about the target: with the decisions replayed these are known inputs, as in the
``"input"`` model, so the whole log informs the fit, which is why the ``"digital"`` fit of
Example 10's log is about as precise as the input-logged one. Its intervals treat the decisions
at the optimum as known (the covariance is the held-decision Jacobian's): they are the
``"input"`` model's intervals given that the optimum lies in the truth's decision cell, and are
too narrow when noise moves the optimum to another cell (coverage over 100 seeded logs:
``python benches/bench_design.py --coverage 100``, in ``docs/performance.md``).

Noise model: ``sigma^2 = noise_std^2 + q^2/12`` with ``q = 2 pi / counts_per_rev``: the
encoder's rounding error, uniform on ``[-q/2, q/2]`` while the shaft moves over many counts,
is added as its variance (it is not white noise when the shaft rests within a count, but the
noise dithers it). With ``noise_std=None`` sigma is estimated from the residuals
(``SSR / (n - p)``). The covariance is ``sigma^2 (J^T J)^{-1}`` at the optimum and the
confidence intervals ``estimate +- z sigma_i`` (normal quantile ``z``).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import numpy.typing as npt
from scipy import optimize, stats

from .. import _core
from .._validate import show
from ..axis import Axis
from ..errors import InvalidInputError, InvalidParameterError
from .log import EncoderLog

__all__ = ["MODELS", "Identification", "identify", "propagate"]

FloatArray = npt.NDArray[np.float64]
#: The models :func:`identify` fits (module docs).
MODELS = ("input", "closed_loop", "digital")
_PHYS = ("b", "alpha", "d")


def propagate(
    b: float,
    alpha: float,
    d: float,
    x0: tuple[float, float],
    s: Any,
    period: float,
) -> tuple[FloatArray, FloatArray]:
    """The plant ``x2' = -b x2 + alpha s_k + d`` driven by the zero-order-hold input ``s``
    (held on ``[k h, (k+1) h)``), exactly, and its derivatives (module docs; computed by the
    core).

    Returns
    -------
    x : ndarray (n, 2)
        ``(x1, x2)`` at ``t_k = k h`` (``x[0] = x0``; ``s[-1]`` is not used), read-only.
    dx : ndarray (n, 2, 5)
        Derivatives of ``x`` with respect to ``(b, alpha, d, x1_0, x2_0)``, read-only.

    Raises
    ------
    ValueError
        ``b`` or ``period`` not finite and > 0, ``alpha``, ``d``, ``x0`` or ``s`` not finite,
        or ``s`` empty (named).
    """
    r = _core.digital_held_response(
        b,
        alpha,
        d,
        (float(x0[0]), float(x0[1])),
        np.ascontiguousarray(s, dtype=np.float64),
        period,
    )
    return r.x, r.dx


@dataclass(frozen=True)
class Identification:
    """The result of :func:`identify`.

    Attributes
    ----------
    model : str
        One of :data:`MODELS`.
    names : tuple of str
        The fitted parameters, in order: ``b`` (1/s), ``alpha`` (rad/s²), ``d`` (rad/s²), then
        ``x1_0`` (rad) and ``x2_0`` (rad/s) when the start is fitted.
    estimate : ndarray (p,)
        Least-squares estimates.
    covariance : ndarray (p, p)
        Their covariance ``sigma^2 (J^T J)^{-1}``.
    stderr : ndarray (p,)
        Standard errors (square roots of the diagonal).
    ci : ndarray (p, 2)
        Confidence intervals at ``level``.
    level : float
        Confidence level of ``ci``.
    sigma : float
        Position noise standard deviation used, rad (given, with quantisation, or estimated).
    sigma_estimated : bool
        Whether ``sigma`` was estimated from the residuals.
    residuals : ndarray (n,)
        ``y - x1`` at the optimum, rad.
    n : int
        Samples fitted.
    nfev : int
        Model evaluations.
    message : str
        The optimiser's message.
    """

    model: str
    names: tuple[str, ...]
    estimate: FloatArray
    covariance: FloatArray
    stderr: FloatArray
    ci: FloatArray
    level: float
    sigma: float
    sigma_estimated: bool
    residuals: FloatArray = field(repr=False)
    n: int
    nfev: int
    message: str

    def __getitem__(self, name: str) -> float:
        return float(self.estimate[self.names.index(name)])

    def as_dict(self) -> dict[str, dict[str, float]]:
        """``{name: {"estimate", "stderr", "ci_low", "ci_high"}}``."""
        return {
            nm: {
                "estimate": float(self.estimate[i]),
                "stderr": float(self.stderr[i]),
                "ci_low": float(self.ci[i, 0]),
                "ci_high": float(self.ci[i, 1]),
            }
            for i, nm in enumerate(self.names)
        }

    def covers(self, truth: Mapping[str, float]) -> dict[str, bool]:
        """Whether each interval contains ``truth[name]`` (for the names given)."""
        return {
            nm: bool(self.ci[i, 0] <= truth[nm] <= self.ci[i, 1])
            for i, nm in enumerate(self.names)
            if nm in truth
        }

    def axis(self, beta: float) -> Axis:
        """The identified axis with cruise speed ``beta`` (``ValueError`` if it breaks
        Theorem 5)."""
        return Axis(self["b"], self["alpha"], beta, self["d"])

    def table(self) -> str:
        """A Markdown table of the estimates, standard errors and intervals."""
        units = {"b": "1/s", "alpha": "rad/s²", "d": "rad/s²", "x1_0": "rad", "x2_0": "rad/s"}
        pct = round(100 * self.level)
        rows = [
            f"| parameter | estimate | std. error | {pct}% interval |",
            "|---|---:|---:|---|",
        ]
        for i, nm in enumerate(self.names):
            rows.append(
                f"| {nm} ({units[nm]}) | {self.estimate[i]:.6g} | {self.stderr[i]:.3g} | "
                f"[{self.ci[i, 0]:.6g}, {self.ci[i, 1]:.6g}] |"
            )
        return "\n".join(rows)


def _guess(guess: Axis | Mapping[str, float] | None) -> dict[str, float]:
    if guess is None:
        raise InvalidInputError("guess", "identify needs a starting guess of b and alpha")
    if isinstance(guess, Axis):
        return {"b": guess.b, "alpha": guess.alpha, "d": guess.d}
    missing = [k for k in ("b", "alpha") if k not in guess]
    if missing:
        raise InvalidInputError("guess", f"missing {', '.join(missing)}")
    out = {"b": float(guess["b"]), "alpha": float(guess["alpha"]), "d": float(guess.get("d", 0))}
    for k in ("b", "alpha"):
        if not (math.isfinite(out[k]) and out[k] > 0):
            raise InvalidInputError("guess", f"{k} must be finite and > 0, got {show(out[k])}")
    return out


def identify(
    log: EncoderLog,
    guess: Axis | Mapping[str, float] | None = None,
    *,
    model: str | None = None,
    x0: Any = None,
    beta: float | None = None,
    target: float = 0.0,
    noise_std: float | None = None,
    counts_per_rev: int | None = None,
    level: float = 0.95,
    period: float | None = None,
    observer: str = "discrete",
    gain: Any = None,
    delay: bool = False,
) -> Identification:
    """Fit ``b``, ``alpha``, ``d`` (and the start unless ``x0`` is given) to a log.

    Parameters
    ----------
    log : EncoderLog
        The log (:func:`cruise_smc.design.read_log`).
    guess : Axis or mapping
        Starting values of ``b`` (1/s), ``alpha`` (rad/s²) and ``d`` (rad/s², default 0),
        e.g. the nominal axis.
    model : {"input", "closed_loop", "digital"}, optional
        Module docs; default ``"input"`` when the log has its input column ``s``, else
        ``"digital"`` when ``period`` is given, else ``"closed_loop"``.
    x0 : (float, float), optional
        The known start ``(x1_0, x2_0)``; default: fitted (started from ``(y_0, 0)``).
    beta : float
        The controller's cruise speed, rad/s (positions-only models; default: the guess
        axis' ``beta``).
    target : float
        The controller's target, rad (positions-only models).
    noise_std : float, optional
        The position noise standard deviation, rad; with ``counts_per_rev`` the noise model
        is ``sigma^2 = noise_std^2 + q^2/12``. ``None``: sigma estimated from the residuals.
    counts_per_rev : int, optional
        Encoder resolution (``q = 2 pi / counts_per_rev``) of the noise model.
    level : float
        Confidence level of the intervals, in (0, 1).
    period : float
        The controller's sample period, s (model ``"digital"``, which needs it; the log's
        times must be uniform with this step and start at the controller's first sample).
    observer : {"discrete", "difference"}
        The controller's speed estimate (model ``"digital"``; :mod:`cruise_smc.digital`).
    gain : (float, float), optional
        The discrete observer's gain ``(k1, k2)``, 1/s and 1/s² (default Example 10's,
        :data:`cruise_smc.digital.DEFAULT_GAIN`).
    delay : bool
        Whether the controller applied each control one period late (model ``"digital"``).

    Returns
    -------
    Identification

    Raises
    ------
    ValueError
        An unknown model, a model the log cannot feed (``"input"`` without ``s``), non-uniform
        times for the sampled models, a missing or wrong ``period`` (``"digital"``), an
        observer a log cannot replay, a bad guess, noise, gain or level (each named); a fit whose
        iterates leave Theorem 5 (``alpha > b beta + |d|``) is a rejected trial step; a
        singular Jacobian (parameters not identifiable from this log).
    TypeError
        ``log`` not an :class:`~cruise_smc.design.EncoderLog`, ``delay`` not a bool.
    KeyboardInterrupt
        Ctrl-C: every stage is a Python loop over bounded iterations (the ``"digital"`` global
        stage at most 300 Nelder-Mead evaluations per segment length, 40 rounds per fixed
        point, five sweeps per cell step), so it stops at the next bytecode.
    """
    mdl, g, cruise, x0a = _check_identify(
        log,
        guess,
        model if model is not None or period is None else "digital",
        x0,
        beta,
        noise_std,
        level,
    )
    fit_start = x0a is None
    y = log.y
    names = _PHYS + (("x1_0", "x2_0") if fit_start else ())
    p0 = [g["b"], g["alpha"], g["d"]] + ([float(y[0]), 0.0] if fit_start else [])
    decide = None
    rounds = 0
    if mdl == "digital":
        h = _check_period(log, period)
        assert cruise is not None  # _check_identify: the digital model needs beta
        decide = _decisions(log, cruise, h, target, observer, gain, delay)
        from .sampled import globalise

        start, rounds = globalise(y, np.array(p0), decide, h, x0a)
        p0 = [float(v) for v in start]
    else:
        h = log.uniform_period() if mdl == "input" else 0.0
    evaluate = _residuals(log, mdl, h, x0a, cruise, target, decide)
    sol = _least_squares(evaluate, p0, fit_start)
    sol.nfev += rounds
    return _identification(mdl, names, sol, evaluate, noise_std, counts_per_rev, level)


def _check_period(log: EncoderLog, period: float | None) -> float:
    """The ``"digital"`` model's sample period: given, finite, > 0, and the log's step."""
    if period is None:
        raise InvalidInputError("period", "model 'digital' needs the controller's sample period, s")
    if not (isinstance(period, int | float) and math.isfinite(period) and period > 0):
        raise InvalidInputError("period", f"must be finite and > 0, got {show(period)}")
    h = log.uniform_period()
    if abs(h - period) > 1e-6 * period:
        raise InvalidInputError(
            "period",
            f"the log's sample step is {show(h)} s, not the period "
            f"{show(period)} s (the digital model needs one log sample per controller period)",
        )
    return float(period)


def _decisions(
    log: EncoderLog,
    beta: float,
    period: float,
    target: float,
    observer: str,
    gain: Any,
    delay: bool,
) -> Callable[[float, float], FloatArray]:
    """``decide(b, alpha)``: the torque fractions the controller commands on the log's
    positions (:func:`cruise_smc.design.sampled.replay`; the core checks the observer and the
    values of the gain at the first call)."""
    from ..digital import DEFAULT_GAIN
    from .sampled import replay

    k = np.asarray(DEFAULT_GAIN if gain is None else gain, dtype=np.float64).reshape(-1)
    if k.shape != (2,):
        raise InvalidInputError("gain", f"needs two numbers (k1, k2), got {show(gain)}")
    if not isinstance(delay, bool):
        raise TypeError(f"delay must be a bool, got {type(delay).__name__}")
    kk = (float(k[0]), float(k[1]))
    y = log.y

    def decide(b: float, alpha: float) -> FloatArray:
        return replay(
            y, b, alpha, beta, period, target=target, observer=observer, gain=kk, delay=delay
        )

    return decide


def _check_identify(
    log: EncoderLog,
    guess: Axis | Mapping[str, float] | None,
    model: str | None,
    x0: Any,
    beta: float | None,
    noise_std: float | None,
    level: float,
) -> tuple[str, dict[str, float], float | None, FloatArray | None]:
    """Validate :func:`identify`'s arguments: the model, guess, cruise speed and known start."""
    if not isinstance(log, EncoderLog):
        raise TypeError(f"log must be a cruise_smc.design.EncoderLog, got {type(log).__name__}")
    mdl = model if model is not None else ("input" if log.s is not None else "closed_loop")
    if mdl not in MODELS:
        raise InvalidInputError("model", f"{mdl!r} is not one of {', '.join(MODELS)}")
    if mdl == "input" and log.s is None:
        raise InvalidInputError(
            "model",
            "'input' needs the log's input column s (the torque "
            "fraction); fit a positions-only log with model='closed_loop'",
        )
    if not 0 < level < 1:
        raise InvalidInputError("level", f"must lie in (0, 1), got {show(level)}")
    if noise_std is not None and not (math.isfinite(noise_std) and noise_std >= 0):
        raise InvalidInputError("noise_std", f"must be finite and >= 0, got {show(noise_std)}")
    g = _guess(guess)
    cruise = beta if beta is not None else (guess.beta if isinstance(guess, Axis) else None)
    if mdl != "input" and (cruise is None or not (math.isfinite(cruise) and cruise > 0)):
        raise InvalidParameterError(
            "beta",
            f"model {mdl!r} needs the controller's cruise speed (finite, > 0), got {show(cruise)}",
        )
    x0a = None
    if x0 is not None:
        x0a = np.asarray(x0, dtype=np.float64).reshape(-1)
        if x0a.shape != (2,) or not np.all(np.isfinite(x0a)):
            raise InvalidInputError("x0", f"needs two finite numbers, got {show(x0)}")
    return mdl, g, cruise, x0a


def _residuals(
    log: EncoderLog,
    mdl: str,
    h: float,
    x0a: FloatArray | None,
    cruise: float | None,
    target: float,
    decide: Callable[[float, float], FloatArray] | None = None,
) -> Callable[[FloatArray], tuple[FloatArray, FloatArray]]:
    """The model's residuals ``y - x1`` and their Jacobian at ``p`` (cached for the last ``p``;
    ``"digital"``: the decisions ``decide(b, alpha)`` replayed at ``p``, held in the Jacobian)."""
    t = log.t
    y = log.y
    fit_start = x0a is None

    def start(p: FloatArray) -> tuple[float, float]:
        if x0a is None:
            return float(p[3]), float(p[4])
        return float(x0a[0]), float(x0a[1])

    cols = list(range(5)) if fit_start else [0, 1, 2]
    cache: dict[bytes, tuple[FloatArray, FloatArray]] = {}

    def evaluate(p: FloatArray) -> tuple[FloatArray, FloatArray]:
        key = p.tobytes()
        if key in cache:
            return cache[key]
        b, alpha, d = float(p[0]), float(p[1]), float(p[2])
        if mdl in ("input", "digital"):
            s = log.s if decide is None else decide(b, alpha)
            assert s is not None
            x, dx = propagate(b, alpha, d, start(p), s, h)
            x1, jac = x[:, 0], dx[:, 0, cols]
        else:
            from ..trajectory import simulate

            ax = _axis(b, alpha, float(cruise), d)  # type: ignore[arg-type]
            if ax is None:
                # A trial step outside Theorem 5: a cost far above any fit's, so that the
                # trust region rejects the step and shrinks (never the returned optimum).
                return np.full(len(y), 1e3 * (1.0 + float(np.max(np.abs(y))))), np.zeros(
                    (len(y), len(cols))
                )
            x1 = simulate(ax, start(p), float(t[-1]), target=target).sample(t)[:, 0]
            jac = _closed_loop_jacobian(ax, start(p), t, target)[:, cols]
        cache.clear()
        cache[key] = (y - x1, -jac)
        return cache[key]

    return evaluate


def _least_squares(
    evaluate: Callable[[FloatArray], tuple[FloatArray, FloatArray]],
    p0: list[float],
    fit_start: bool,
) -> Any:
    """The trust-region least-squares fit from ``p0`` (``b`` and ``alpha`` kept > 0)."""
    lower = [1e-9, 1e-9, -np.inf] + ([-np.inf, -np.inf] if fit_start else [])
    return optimize.least_squares(
        lambda p: evaluate(p)[0],
        np.array(p0),
        jac=lambda p: evaluate(p)[1],
        bounds=(lower, np.inf),
        method="trf",
        x_scale="jac",
        xtol=1e-12,
        ftol=1e-12,
        gtol=1e-12,
        max_nfev=200,
    )


def _identification(
    mdl: str,
    names: tuple[str, ...],
    sol: Any,
    evaluate: Callable[[FloatArray], tuple[FloatArray, FloatArray]],
    noise_std: float | None,
    counts_per_rev: int | None,
    level: float,
) -> Identification:
    """The noise level, covariance and intervals at the optimum ``sol``, as an Identification."""
    q = 2 * math.pi / counts_per_rev if counts_per_rev else 0.0
    r, jac = evaluate(sol.x)
    n, npar = len(r), len(sol.x)
    if noise_std is None:
        sigma2 = float(r @ r) / max(n - npar, 1)
        estimated = True
    else:
        sigma2 = noise_std**2 + q**2 / 12
        estimated = False
    jtj = jac.T @ jac
    try:
        cov = np.asarray(sigma2 * np.linalg.inv(jtj), dtype=np.float64)
    except np.linalg.LinAlgError:
        raise ValueError(
            "identify: singular Jacobian: the parameters are not identifiable from this log "
            f"({', '.join(names)}); log a longer or richer run, or fix the start with x0="
        ) from None
    se = np.asarray(np.sqrt(np.diag(cov)), dtype=np.float64)
    z = float(stats.norm.ppf(0.5 + level / 2))
    est = np.array(sol.x, dtype=np.float64)
    ci = np.column_stack([est - z * se, est + z * se])
    return Identification(
        mdl,
        names,
        est,
        cov,
        se,
        ci,
        level,
        math.sqrt(sigma2),
        estimated,
        r,
        n,
        int(sol.nfev),
        str(sol.message),
    )


def _closed_loop_jacobian(
    ax: Axis, x0: tuple[float, float], t: FloatArray, target: float
) -> FloatArray:
    """``d x1(t) / d(b, alpha, d, x1_0, x2_0)`` of the continuous-time loop (exact event
    sensitivities), shape (n, 5)."""
    from ..trajectory import simulate

    tr = simulate(ax, x0, float(t[-1]), target=target, sensitivity=True)
    _, dxs = tr.sample(t, sensitivity=True)
    # sample's order: (x1_0, x2_0, b, alpha, beta, d) -> (b, alpha, d, x1_0, x2_0).
    jac = np.asarray(dxs[:, 0, [2, 3, 5, 0, 1]], dtype=np.float64)
    if not np.all(np.isfinite(jac)):
        raise ValueError(
            "identify: the exact sensitivities are undefined at a logged time (a start on a "
            "switching boundary or a grazing crossing); drop that sample"
        )
    return jac


def _axis(b: float, alpha: float, beta: float, d: float) -> Axis | None:
    try:
        return Axis(b, alpha, beta, d)
    except ValueError:
        return None

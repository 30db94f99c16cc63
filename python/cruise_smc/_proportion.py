"""Confidence intervals for an estimated fraction ``k/n`` (the basin fractions of a Monte Carlo
sweep): Wilson's score interval, the exact Clopper-Pearson interval, and :class:`Proportion`.
Re-exported by :mod:`cruise_smc.montecarlo`, where they are documented."""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

FloatArray = npt.NDArray[np.float64]


def wilson_interval(k: Any, n: Any, confidence: float = 0.95) -> tuple[FloatArray, FloatArray]:
    """Wilson score interval for ``k`` successes in ``n`` trials (vectorized; NaN if n = 0).

    ``(p + z²/2n -+ z sqrt(p(1-p)/n + z²/4n²)) / (1 + z²/n)`` with ``z`` the two-sided normal
    quantile; good coverage even for p near 0 or 1, unlike the Wald interval.
    """
    from scipy.special import ndtri

    k = np.asarray(k, dtype=np.float64)
    n = np.asarray(n, dtype=np.float64)
    z = float(ndtri(1.0 - (1.0 - confidence) / 2.0))
    with np.errstate(invalid="ignore", divide="ignore"):
        p = k / n
        den = 1.0 + z * z / n
        center = (p + z * z / (2 * n)) / den
        half = z * np.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / den
    return np.asarray(center - half), np.asarray(center + half)


def clopper_pearson_interval(
    k: Any, n: Any, confidence: float = 0.95
) -> tuple[FloatArray, FloatArray]:
    """Exact (conservative) Clopper-Pearson interval from beta quantiles (vectorized)."""
    from scipy.stats import beta

    k = np.asarray(k, dtype=np.float64)
    n = np.asarray(n, dtype=np.float64)
    a = (1.0 - confidence) / 2.0
    with np.errstate(invalid="ignore", divide="ignore"):
        lo = np.where(k > 0, beta.ppf(a, k, n - k + 1), 0.0)
        hi = np.where(k < n, beta.ppf(1 - a, k + 1, n - k), 1.0)
    return np.asarray(lo, dtype=np.float64), np.asarray(hi, dtype=np.float64)


INTERVALS: dict[str, Callable[..., tuple[FloatArray, FloatArray]]] = {
    "wilson": wilson_interval,
    "clopper-pearson": clopper_pearson_interval,
}


@dataclass(frozen=True, repr=False)
class Proportion:
    """An estimated fraction ``k/n`` with its confidence interval ``[low, high]``."""

    k: int
    n: int
    low: float
    high: float
    confidence: float
    method: str

    @property
    def estimate(self) -> float:
        """``k/n`` (NaN if ``n = 0``)."""
        return self.k / self.n if self.n else math.nan

    def __str__(self) -> str:
        """``estimate [low, high] (95% wilson, k/n)`` with 4 decimals, or more where fewer
        would print two distinct numbers alike (``1.0000 [0.99996, 1.0000]`` reads
        ``1.00000 [0.99996, 1.00000]``); ``no samples (0/0)`` for ``n = 0``, whose estimate
        and interval are NaN: a NaN never prints as a fraction."""
        values = (self.estimate, self.low, self.high)
        if not all(math.isfinite(v) for v in values):
            return f"no samples ({self.k}/{self.n}): the fraction is undefined"
        d = distinct_decimals(values)
        est, lo, hi = (f"{v:.{d}f}" for v in values)
        return f"{est} [{lo}, {hi}] ({self.confidence:.0%} {self.method}, {self.k}/{self.n})"

    def __repr__(self) -> str:
        return f"Proportion({self})"


def distinct_decimals(values: Sequence[float], least: int = 4, most: int = 12) -> int:
    """The fewest decimals, at least ``least`` and at most ``most``, with which finite
    ``values`` that differ by ``10**-most`` or more print distinct (``f"{v:.{d}f}"``); closer
    values (rounding noise, e.g. ``1 - 1e-16``) may print alike."""
    finite = [v for v in values if math.isfinite(v)]
    pairs = [
        (a, b) for i, a in enumerate(finite) for b in finite[i + 1 :] if abs(a - b) >= 10.0**-most
    ]
    d = least
    while d < most and any(f"{a:.{d}f}" == f"{b:.{d}f}" for a, b in pairs):
        d += 1
    return d

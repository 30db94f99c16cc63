"""Monte Carlo sweeps over uncertain initial states and parameters (SPEC §4, §6).

A sweep draws every uncertain input from a distribution, runs the batch engine and reports
basin fractions with confidence intervals, distributions of the outcome times and robustness
maps. Sample ``i`` is a function of ``(seed, i)`` only, never of the chunking or of the number
of workers: pseudo-random draws come in fixed blocks of :data:`BLOCK` samples, block ``k``
from ``SeedSequence(seed, spawn_key=(k,))``; Sobol points are the ``i``-th of one scrambled
sequence (``fast_forward``); a Latin hypercube is one design of the whole size ``n``.
"""

from __future__ import annotations

import functools
import math
import os
import time
import warnings
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, Protocol, overload

import numpy as np
import numpy.typing as npt

from . import _core, driver, memory, precision, sweepstats
from ._proportion import INTERVALS as INTERVALS
from ._proportion import Proportion as Proportion
from ._proportion import clopper_pearson_interval as clopper_pearson_interval
from ._proportion import distinct_decimals as distinct_decimals
from ._proportion import wilson_interval as wilson_interval
from ._sobol import sobol_seek
from ._sweep_rows import Rows
from ._validate import count, real
from .basin import UNDECIDED, Basin
from .batch import (
    GRADIENT_BYTES,
    INPUT_NAMES,
    BatchResult,
    RunStatus,
    output_bytes,
    run_batch,
)
from .dataset import DatasetSweep, check_storage, dataset_bytes, run_sweep
from .errors import InvalidInputError
from .memory import MemoryBudget
from .trajectory import DEFAULT_MAX_EVENTS

if TYPE_CHECKING:
    import pandas as pd
    from matplotlib.axes import Axes

FloatArray = npt.NDArray[np.float64]
#: Pseudo-random samples per block of the random stream.
BLOCK = 4096
#: Samples per chunk of a sweep (a multiple of BLOCK).
DEFAULT_CHUNK = 16 * BLOCK
METHODS = ("random", "sobol", "lhs")


class Distribution(Protocol):
    """Anything with a vectorized inverse CDF ``ppf(u)`` (e.g. a scipy.stats frozen dist)."""

    def ppf(self, q: Any) -> Any: ...


@dataclass(frozen=True)
class Uniform:
    """Uniform on ``[low, high]`` (in the units of the input it is drawn for).

    Raises
    ------
    TypeError
        ``low`` or ``high`` is not a real number.
    ValueError
        They are not finite, or ``high <= low``.
    """

    low: float
    high: float

    def __post_init__(self) -> None:
        lo, hi = real("low", self.low), real("high", self.high)
        if not hi > lo:
            raise ValueError(f"Uniform needs high > low, got low={lo}, high={hi}")
        object.__setattr__(self, "low", lo)
        object.__setattr__(self, "high", hi)

    def ppf(self, q: FloatArray) -> FloatArray:
        """Inverse CDF."""
        return np.asarray(self.low + (self.high - self.low) * q, dtype=np.float64)


@dataclass(frozen=True)
class Normal:
    """Normal with ``mean`` and standard deviation ``std`` (> 0), in the input's units.

    Raises
    ------
    TypeError
        ``mean`` or ``std`` is not a real number.
    ValueError
        They are not finite, or ``std <= 0``.
    """

    mean: float
    std: float

    def __post_init__(self) -> None:
        m, s = real("mean", self.mean), real("std", self.std)
        if not s > 0:
            raise ValueError(f"Normal needs std > 0, got {s}")
        object.__setattr__(self, "mean", m)
        object.__setattr__(self, "std", s)

    def ppf(self, q: FloatArray) -> FloatArray:
        """Inverse CDF (``scipy.special.ndtri``)."""
        from scipy.special import ndtri

        return np.asarray(self.mean + self.std * ndtri(q), dtype=np.float64)


@dataclass(frozen=True)
class Choice:
    """A discrete distribution: ``values[j]`` with probability ``weights[j] / sum(weights)``
    (equal weights by default), for integer-valued or coded inputs (an encoder resolution,
    a 0/1 flag, an observer of :mod:`cruise_smc.digital` by name).

    The inverse CDF maps ``q`` in ``[0, 1)`` to ``values[j]`` for the first ``j`` with
    ``q < c_j``, ``c_j = (w_0 + ... + w_j) / sum(w)`` (``q >= 1`` gives the last value with
    a positive weight), so draws are as deterministic as the sampler's points.

    Parameters
    ----------
    values : sequence of real numbers or strings
        The outcomes (booleans count as 0 and 1; strings are names that a consumer maps to
        codes, such as the observers of :func:`cruise_smc.digital.monte_carlo`).
    weights : sequence of float, optional
        Relative probabilities, finite and >= 0, not all 0, one per value.

    Raises
    ------
    TypeError
        A value that is neither a real number nor a string, a weight that is not a real number.
    ValueError
        No values, non-finite values, weights of another length, negative, non-finite or
        all-zero weights.
    """

    values: tuple[float | str, ...]
    weights: tuple[float, ...] | None = None

    def __post_init__(self) -> None:
        vals = tuple(_choice_value(v) for v in self.values)
        if not vals:
            raise ValueError("Choice needs at least one value")
        object.__setattr__(self, "values", vals)
        if self.weights is not None:
            w = tuple(real("Choice weight", x) for x in self.weights)
            if len(w) != len(vals):
                raise ValueError(
                    f"Choice needs one weight per value, got {len(w)} weights for "
                    f"{len(vals)} values"
                )
            if any(x < 0 for x in w) or not sum(w) > 0:
                raise ValueError(f"Choice weights must be >= 0 and not all 0, got {w}")
            object.__setattr__(self, "weights", w)

    @property
    def probabilities(self) -> FloatArray:
        """``weights / sum(weights)`` (equal without weights), float64 array (k,)."""
        if self.weights is None:
            return np.full(len(self.values), 1.0 / len(self.values))
        w = np.asarray(self.weights, dtype=np.float64)
        return np.asarray(w / w.sum(), dtype=np.float64)

    @property
    def support(self) -> tuple[float | str, ...]:
        """The values with a positive probability, in order."""
        return tuple(v for v, p in zip(self.values, self.probabilities, strict=True) if p > 0)

    def ppf(self, q: FloatArray) -> FloatArray:
        """Inverse CDF.

        Raises
        ------
        TypeError
            The values are strings (map them to numbers first).
        """
        if any(isinstance(v, str) for v in self.values):
            raise TypeError(
                f"Choice of names {self.values} has no numeric inverse CDF: map the names to "
                "codes first"
            )
        cum = np.cumsum(self.probabilities)
        cum[-1] = 1.0
        last = len(self.values) - 1 - int(np.argmax(self.probabilities[::-1] > 0))
        idx = np.minimum(np.searchsorted(cum, np.asarray(q, dtype=np.float64), side="right"), last)
        return np.asarray(np.asarray(self.values, dtype=np.float64)[idx], dtype=np.float64)


def mass_at(value: Any, point: float) -> float:
    """The probability that a sweep input (a constant or a distribution) equals ``point``:
    1 or 0 for a constant, the probability of ``point`` for a :class:`Choice`, 0 for a continuous
    distribution (any other object with ``ppf``)."""
    if isinstance(value, Choice):
        hits = (p for v, p in zip(value.values, value.probabilities, strict=True) if v == point)
        return float(sum(hits))
    if hasattr(value, "ppf"):
        return 0.0
    return 1.0 if float(value) == point else 0.0


def _choice_value(v: Any) -> float | str:
    if isinstance(v, str):
        return v
    if isinstance(v, bool | np.bool_):
        return float(v)
    return real("Choice value", v)


def relative(nominal: float, spread: float, kind: str = "uniform") -> Uniform | Normal:
    """Parameter uncertainty around ``nominal``: ``uniform`` on ``nominal*(1 -+ spread)``
    or ``normal`` with standard deviation ``spread*|nominal|``.

    Parameters
    ----------
    nominal : float
        Nominal value, in the parameter's units (e.g. ``b`` in 1/s).
    spread : float
        Relative half-width (uniform) or relative standard deviation (normal), e.g. 0.2.
    kind : {"uniform", "normal"}
        The distribution.

    Returns
    -------
    Uniform or Normal

    Raises
    ------
    TypeError
        ``nominal`` or ``spread`` is not a real number.
    ValueError
        An unknown ``kind``, or a distribution of zero width (``spread*nominal == 0``).
    """
    nom, sp = real("nominal", nominal), real("spread", spread)
    if kind == "uniform":
        return Uniform(nom - sp * abs(nom), nom + sp * abs(nom))
    if kind == "normal":
        return Normal(nom, sp * abs(nom))
    raise ValueError(f"kind must be 'uniform' or 'normal', got {kind!r}")


@dataclass(frozen=True)
class Sampler:
    """Draws the inputs of a sweep: each name of :data:`INPUT_NAMES` is a constant or a
    distribution (an object with ``ppf``).

    Parameters
    ----------
    spec : mapping
        ``{"x1": Uniform(-3, 3), "x2": 0.0, "b": Normal(2.4, 0.1), "alpha": 4.85, ...}``;
        ``d`` and ``target`` default to 0, the others are required.
    seed : int
        Seed of the whole sweep (>= 0).
    method : {"random", "sobol", "lhs"}
        Pseudo-random blocks, scrambled Sobol points, or one Latin hypercube of size ``n``.
    n : int
        Total number of samples (used by ``lhs`` and to check ranges).
    names : tuple of str
        The known inputs, in draw order (default: the batch inputs; the digital sweeps of
        :mod:`cruise_smc.digital` add the period and the defects).
    required : tuple of str
        Inputs that ``spec`` must give; the others default to 0.

    Raises
    ------
    TypeError
        A constant of ``spec`` is not a real number, a :class:`Choice` of names, or
        ``seed``/``n`` not integers.
    ValueError
        Unknown input names, a required input missing, ``n < 1``, a negative seed, an
        unknown ``method``.
    """

    spec: Mapping[str, Any]
    seed: int
    n: int
    method: str = "random"
    names: tuple[str, ...] = INPUT_NAMES
    required: tuple[str, ...] = ("x1", "x2", "b", "alpha", "beta")

    def __post_init__(self) -> None:
        unknown = set(self.spec) - set(self.names)
        if unknown:
            raise ValueError(f"spec has unknown inputs {sorted(unknown)}; known: {self.names}")
        for name in self.required:
            if name not in self.spec:
                raise ValueError(f"spec must give {name} (a constant or a distribution)")
        for name, v in self.spec.items():
            if not hasattr(v, "ppf"):
                real(f"spec[{name!r}]", v)
            elif isinstance(v, Choice) and any(isinstance(x, str) for x in v.values):
                raise TypeError(f"spec[{name!r}] must be a Choice of numbers, got names {v.values}")
        count("seed", self.seed)
        if isinstance(self.n, int | np.integer) and not isinstance(self.n, bool) and self.n < 1:
            raise InvalidInputError("n", f"must be >= 1 (the number of samples), got {self.n}")
        count("n", self.n)
        if self.method not in METHODS:
            raise ValueError(f"method must be one of {METHODS}, got {self.method!r}")

    @property
    def uncertain(self) -> tuple[str, ...]:
        """Names drawn from distributions, in ``names`` order."""
        return tuple(k for k in self.names if hasattr(self.spec.get(k), "ppf"))

    def uniforms(self, start: int, stop: int) -> FloatArray:
        """The points in ``[0, 1)^k`` of samples ``start..stop`` (shape ``(stop-start, k)``)."""
        k = len(self.uncertain)
        if not 0 <= start <= stop <= self.n:
            raise ValueError(f"samples {start}..{stop} outside 0..{self.n}")
        if k == 0 or stop == start:
            return np.zeros((stop - start, k))
        if self.method == "random":
            first, last = start // BLOCK, (stop - 1) // BLOCK
            blocks = [
                np.random.default_rng(np.random.SeedSequence(self.seed, spawn_key=(blk,))).random(
                    (BLOCK, k)
                )
                for blk in range(first, last + 1)
            ]
            u = np.concatenate(blocks)
            return u[start - first * BLOCK : stop - first * BLOCK]
        from scipy.stats import qmc

        with warnings.catch_warnings():
            # Balance warnings for sizes that are not powers of 2: documented, not an error.
            warnings.simplefilter("ignore", UserWarning)
            if self.method == "sobol":
                sob = qmc.Sobol(d=k, scramble=True, rng=np.random.default_rng(self.seed))
                if start:
                    sobol_seek(sob, start)
                return np.asarray(sob.random(stop - start), dtype=np.float64)
            return _lhs_design(self.seed, self.n, k)[start:stop]

    def draw(self, start: int, stop: int) -> dict[str, FloatArray]:
        """Input arrays of samples ``start..stop`` (constants as length-1 arrays)."""
        u = self.uniforms(start, stop)
        out: dict[str, FloatArray] = {}
        for name in self.names:
            v = self.spec.get(name, 0.0)
            if name in self.uncertain:
                col = u[:, self.uncertain.index(name)]
                out[name] = np.ascontiguousarray(v.ppf(col), dtype=np.float64)
            else:
                out[name] = np.array([float(v)])
        return out


@functools.lru_cache(maxsize=4)
def _lhs_design(seed: int, n: int, k: int) -> FloatArray:
    """The whole Latin hypercube of a sweep (one design of size ``n``; cached, read-only)."""
    from scipy.stats import qmc

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)
        design = qmc.LatinHypercube(d=k, rng=np.random.default_rng(seed)).random(n)
    out = np.asarray(design, dtype=np.float64)
    out.setflags(write=False)
    return out


@dataclass(frozen=True)
class SweepOptions:
    """Stopping rules and engine options of every run of a sweep (see :func:`run_batch`)."""

    t_end: float | None = None
    settle_tol: float | None = None
    stop_at_arrival: bool = False
    max_events: int = DEFAULT_MAX_EVENTS
    threads: int | None = None
    #: Also the per-sample outcome gradients (``run_batch(..., sensitivity=True)``).
    sensitivity: bool = False


def run_chunk(
    sampler: Sampler,
    options: SweepOptions,
    start: int,
    stop: int,
    inputs: dict[str, FloatArray] | None = None,
) -> dict[str, Any]:
    """Samples ``start..stop`` of a sweep: their uncertain inputs and outcomes (a plain dict of
    arrays, so that it pickles cheaply to and from Dask workers). Invalid parameter rows are
    flagged (status ``INVALID``), never raised. ``inputs``: the chunk's
    ``sampler.draw(start, stop)`` if already drawn."""
    if inputs is None:
        inputs = sampler.draw(start, stop)
    res = run_batch(
        inputs["x1"],
        inputs["x2"],
        b=inputs["b"],
        alpha=inputs["alpha"],
        beta=inputs["beta"],
        d=inputs["d"],
        target=inputs["target"],
        t_end=options.t_end,
        settle_tol=options.settle_tol,
        stop_at_arrival=options.stop_at_arrival,
        max_events=options.max_events,
        on_invalid="flag",
        threads=options.threads,
        chunk_size=max(1, stop - start),
        sensitivity=options.sensitivity,
    )
    if res.interrupted and bool(np.all(res.status != RunStatus.NOT_RUN)):
        # Ctrl-C reached the batch as its last samples finished: the chunk looks whole, but
        # the sweep must stop (the chunk is dropped, marked not run; a resume runs it again).
        raise KeyboardInterrupt
    out: dict[str, Any] = {f"in_{k}": inputs[k] for k in sampler.uncertain}
    # With every input constant the batch has shape (1,): broadcast it to the chunk.
    out.update({k: np.broadcast_to(a, (stop - start,)) for k, a in res.arrays()})
    if res.gradients is not None and res.gradient_flags is not None:
        out["gradients"] = np.broadcast_to(res.gradients, (stop - start, *res.gradients.shape[-2:]))
        out["gradient_flags"] = np.broadcast_to(
            res.gradient_flags, (stop - start, res.gradient_flags.shape[-1])
        )
    return out


@dataclass(frozen=True)
class RobustnessMap:
    """Fraction of successful runs per bin of one or two uncertain inputs.

    ``fraction``, ``low``, ``high``, ``n`` have shape ``(len(x_edges) - 1,)`` or
    ``(len(y_edges) - 1, len(x_edges) - 1)``; bins without samples hold NaN.
    """

    x: str
    x_edges: FloatArray
    y: str | None
    y_edges: FloatArray | None
    n: npt.NDArray[np.int64]
    k: npt.NDArray[np.int64]
    fraction: FloatArray
    low: FloatArray
    high: FloatArray
    metric: str

    def plot(self, ax: Axes | None = None) -> Axes:
        """Draw the map (a line with its interval band in 1-D, an image in 2-D), the inputs
        labelled with their axis units, the legend outside the data; returns the Axes."""
        from ._figures import plot_map

        out: Axes = plot_map(self, ax)
        return out


#: The rules of a valid sample of an exact sweep, in the order the core checks them
#: (:meth:`SweepResult.invalid_reasons`).
INVALID_RULES = (
    "b, alpha, beta, d finite",
    "b > 0",
    "beta > 0",
    "alpha > b*beta + |d| (Theorem 5)",
    "b, alpha, beta normal doubles, (alpha + |d|)/b finite",
    "x1, x2, target finite",
    "x1 held by x1 - target (the target is too far from x1 for a double)",
)
_TINY = np.finfo(np.float64).tiny


def broken_rules(c: Mapping[str, Any]) -> tuple[npt.NDArray[np.bool_], ...]:
    """Per rule of :data:`INVALID_RULES`, in order, where the inputs ``c`` (``x1, x2, b,
    alpha, beta, d, target``: arrays or scalars that broadcast) break it."""
    b, alpha, beta, d, x1, t = (c[k] for k in ("b", "alpha", "beta", "d", "x1", "target"))
    with np.errstate(invalid="ignore", over="ignore", divide="ignore"):
        return (
            ~(np.isfinite(b) & np.isfinite(alpha) & np.isfinite(beta) & np.isfinite(d)),
            np.asarray(b <= 0),
            np.asarray(beta <= 0),
            np.asarray(alpha <= b * beta + np.abs(d)),
            (np.minimum(np.minimum(b, alpha), beta) < _TINY) | ~np.isfinite((alpha + abs(d)) / b),
            ~(np.isfinite(x1) & np.isfinite(c["x2"]) & np.isfinite(t)) | ~np.isfinite(x1 - t),
            np.asarray(np.abs((x1 - t) + t - x1) > _core.HOLD_TOLERANCE * np.abs(x1)),
        )


@dataclass(frozen=True, eq=False)
class SweepResult:
    """Inputs and outcomes of a Monte Carlo sweep (flat arrays of length ``n``).

    ``inputs`` holds the drawn values of the uncertain inputs; ``outcomes`` is a
    :class:`BatchResult`; ``completed`` marks exactly the samples that ran (all True unless
    the sweep was interrupted: then ``outcomes.interrupted`` is True, the other samples have
    status ``NOT_RUN`` and NaN inputs, and every count, fraction, interval and quantile covers
    the completed samples only; or stopped by its precision targets, holding its first
    chunks). Pass an interrupted result as ``resume=`` to :func:`monte_carlo` to finish it.

    ``stopped_by`` says what ended the sweep: ``"n"`` (every sample ran), ``"until"`` (the precision
    targets were met at a scheduled look, :mod:`cruise_smc.precision`) or ``"interrupt"`` (Ctrl-C).
    ``half_widths`` gives, for each target of ``until=``, the half-width of its interval at the
    stop, at the level ``until_confidence`` that keeps the 95% coverage across the looks
    (``basin_fractions(confidence=until_confidence)`` and ``fraction(...,
    confidence=until_confidence)`` give these intervals); empty and ``None`` without targets.
    """

    sampler: Sampler
    options: SweepOptions
    inputs: dict[str, FloatArray]
    outcomes: BatchResult
    completed: npt.NDArray[np.bool_]
    stopped_by: str = "n"
    half_widths: Mapping[str, float] = field(default_factory=dict)
    until_confidence: float | None = None
    #: Wall-clock seconds of the call that made it (NaN: unknown).
    seconds: float = math.nan

    def _repr_html_(self) -> str:
        """The result in a notebook: samples done of the maximum, what stopped it, the basin
        fractions with their 95% intervals (and the half-widths of the targets), the time."""
        from . import _html

        rows = [(b.name, str(p)) for b, p in self.basin_fractions().items()]
        rows += [(f"half-width {k}", f"{v:.3g}") for k, v in self.half_widths.items()]
        return _html.sweep(
            "Monte Carlo sweep",
            self.n_completed,
            self.sampler.n,
            self.stopped_by,
            rows,
            self.seconds,
        )

    @property
    def n_completed(self) -> int:
        """Number of samples computed."""
        return int(np.count_nonzero(self.completed))

    @property
    def valid(self) -> npt.NDArray[np.bool_]:
        """Completed samples with valid parameters."""
        st = self.outcomes.status
        ok: npt.NDArray[np.bool_] = (
            self.completed & (st != RunStatus.INVALID) & (st != RunStatus.NOT_RUN)
        )
        return ok

    def column(self, name: str) -> FloatArray:
        """The values of input ``name`` (drawn, or the spec's constant; ``d`` and ``target``
        default to 0) for every sample, shape ``(n,)`` (NaN where a drawn sample did not run)."""
        if name in self.inputs:
            return self.inputs[name]
        if name not in self.sampler.names:
            raise ValueError(f"{name!r} is not an input: {list(self.sampler.names)}")
        return np.full(self.sampler.n, float(self.sampler.spec.get(name, 0.0)))

    def invalid_reasons(self) -> dict[str, int]:
        """Why the completed samples with status ``INVALID`` are invalid: the number of them
        that break each rule of :data:`INVALID_RULES` first (the core's order of checks),
        only the rules broken; ``"other"`` counts any left unexplained."""
        c = {k: self.column(k) for k in ("x1", "x2", "b", "alpha", "beta", "d", "target")}
        broken = broken_rules(c)
        left = self.completed & (self.outcomes.status == RunStatus.INVALID)
        counts: dict[str, int] = {}
        for rule, bad in zip(INVALID_RULES, broken, strict=True):
            hit = left & bad
            counts[rule] = int(np.count_nonzero(hit))
            left &= ~hit
        counts["other"] = int(np.count_nonzero(left))
        return {rule: k for rule, k in counts.items() if k}

    def _proportion(
        self,
        success: npt.NDArray[np.bool_],
        among: npt.NDArray[np.bool_],
        confidence: float,
        method: str,
    ) -> Proportion:
        if method not in INTERVALS:
            raise ValueError(f"method must be one of {sorted(INTERVALS)}, got {method!r}")
        n = int(np.count_nonzero(among))
        k = int(np.count_nonzero(success & among))
        lo, hi = INTERVALS[method](k, n, confidence)
        return Proportion(k, n, float(lo), float(hi), confidence, method)

    def basin_fractions(
        self, confidence: float = 0.95, method: str = "wilson"
    ) -> dict[Basin, Proportion]:
        """Fraction of valid samples in each basin, among those whose basin is decided."""
        decided = self.valid & (self.outcomes.basin != UNDECIDED)
        return {
            b: self._proportion(self.outcomes.basin == b, decided, confidence, method)
            for b in Basin
        }

    def success(self, metric: str, within: float | None = None) -> npt.NDArray[np.bool_]:
        """Per-sample success: ``"cruise"`` (reached the cruise speed, optionally within
        ``within`` s), ``"settle"`` (settled, optionally by ``within`` s), ``"arrive"``."""
        col = {
            "cruise": self.outcomes.time_to_cruise,
            "settle": self.outcomes.settle_time,
            "arrive": self.outcomes.arrival_time,
        }.get(metric)
        if col is None:
            raise ValueError(f"metric must be 'cruise', 'settle' or 'arrive', got {metric!r}")
        ok = np.isfinite(col)
        if within is not None:
            ok &= col <= real("within", within)
        out: npt.NDArray[np.bool_] = np.asarray(ok, dtype=bool)
        return out

    def fraction(
        self,
        metric: str,
        within: float | None = None,
        confidence: float = 0.95,
        method: str = "wilson",
    ) -> Proportion:
        """Fraction of valid samples that succeed by ``metric`` (see :meth:`success`).

        Parameters
        ----------
        metric : {"cruise", "settle", "arrive"}
            Reached the cruise speed, settled (certified), or arrived in Sigma00.
        within : float, optional
            Count a success only if it happened by this time, s.
        confidence : float, default 0.95
            Confidence level of the interval.
        method : {"wilson", "clopper-pearson"}
            The interval.

        Returns
        -------
        Proportion
            ``k/n`` with its interval ``[low, high]``.

        Raises
        ------
        ValueError
            An unknown ``metric`` or ``method``.
        """
        return self._proportion(self.success(metric, within), self.valid, confidence, method)

    def times(self, metric: str) -> FloatArray:
        """The finite outcome times of ``metric`` (``cruise``, ``settle``, ``arrive``,
        ``slide``) over valid samples, for histograms and quantiles."""
        col = {
            "cruise": self.outcomes.time_to_cruise,
            "settle": self.outcomes.settle_time,
            "arrive": self.outcomes.arrival_time,
            "slide": self.outcomes.cruise_duration,
        }.get(metric)
        if col is None:
            raise ValueError(
                f"metric must be 'cruise', 'settle', 'arrive' or 'slide', got {metric!r}"
            )
        v = col[self.valid]
        return np.asarray(v[np.isfinite(v)])

    def quantiles(
        self, metric: str, q: tuple[float, ...] = (0.05, 0.25, 0.5, 0.75, 0.95)
    ) -> dict[float, float]:
        """Quantiles (s) of the finite outcome times of ``metric`` (see :meth:`times`);
        NaN when no sample has that outcome."""
        v = self.times(metric)
        if not v.size:
            return dict.fromkeys(q, math.nan)
        return dict(zip(q, (float(x) for x in np.quantile(v, q)), strict=True))

    def robustness_map(
        self,
        x: str,
        y: str | None = None,
        *,
        metric: str = "settle",
        within: float | None = None,
        bins: int = 20,
        confidence: float = 0.95,
    ) -> RobustnessMap:
        """Fraction of successful runs (see :meth:`success`) per bin of the uncertain input
        ``x`` (and ``y``), with Wilson intervals per bin.

        Parameters
        ----------
        x, y : str
            Names of uncertain inputs of the sweep (``y`` optional, for a 2-D map).
        metric, within
            As in :meth:`fraction`.
        bins : int, default 20
            Equal-width bins per input, between its smallest and largest drawn value.
        confidence : float, default 0.95
            Confidence level of the per-bin Wilson intervals.

        Returns
        -------
        RobustnessMap
            Arrays of shape ``(bins,)`` or ``(bins, bins)`` (y by x).

        Raises
        ------
        ValueError
            ``x`` or ``y`` is not an uncertain input, ``bins < 1``, an unknown ``metric``.
        """
        for name in (x, y):
            if name is not None and name not in self.inputs:
                raise ValueError(
                    f"{name!r} is not an uncertain input of this sweep: {sorted(self.inputs)}"
                )
        if count("bins", bins) < 1:
            raise ValueError("bins must be >= 1")
        memory.check_map(bins, y is not None)
        ok = self.success(metric, within)
        m = self.valid
        xv = self.inputs[x][m]
        xe = np.linspace(xv.min(), xv.max(), bins + 1) if xv.size else np.linspace(0, 1, bins + 1)
        if y is None:
            n, _ = np.histogram(xv, xe)
            k, _ = np.histogram(xv[ok[m]], xe)
            ye = None
        else:
            yv = self.inputs[y][m]
            ye = np.linspace(yv.min(), yv.max(), bins + 1)
            n = np.histogram2d(yv, xv, (ye, xe))[0].astype(np.int64)
            k = np.histogram2d(yv[ok[m]], xv[ok[m]], (ye, xe))[0].astype(np.int64)
        lo, hi = wilson_interval(k, n, confidence)
        with np.errstate(invalid="ignore", divide="ignore"):
            frac = k / n
        return RobustnessMap(
            x,
            xe,
            y,
            ye,
            n.astype(np.int64),
            k.astype(np.int64),
            np.asarray(frac),
            lo,
            hi,
            metric,
        )

    def to_pandas(self) -> pd.DataFrame:
        """One row per completed sample: uncertain inputs and outcomes; needs pandas."""
        df = self.outcomes.to_pandas()
        for k, v in self.inputs.items():
            df.insert(0, k, v)
        return df[self.completed]


@overload
def monte_carlo(
    spec: Mapping[str, Any],
    n: int,
    *,
    seed: int,
    method: str = "random",
    t_end: float | None = None,
    settle_tol: float | None = None,
    stop_at_arrival: bool = False,
    max_events: int = DEFAULT_MAX_EVENTS,
    chunk_size: int = DEFAULT_CHUNK,
    threads: int | None = None,
    progress: bool = True,
    client: Any = None,
    resume: SweepResult | None = None,
    memory_budget: MemoryBudget = None,
    sensitivity: bool = False,
    until: Mapping[str, float] | None = None,
    rows: bool = True,
    within: Mapping[str, Any] | None = None,
    maps: Any = None,
    journal: Any = None,
    relative_accuracy: float = 0.01,
    estimator: str = "plain",
    dataset: None = None,
    storage_options: None = None,
) -> Any: ...


@overload
def monte_carlo(
    spec: Mapping[str, Any],
    n: int,
    *,
    seed: int,
    method: str = "random",
    t_end: float | None = None,
    settle_tol: float | None = None,
    stop_at_arrival: bool = False,
    max_events: int = DEFAULT_MAX_EVENTS,
    chunk_size: int = DEFAULT_CHUNK,
    threads: int | None = None,
    progress: bool = True,
    client: Any = None,
    resume: SweepResult | None = None,
    memory_budget: MemoryBudget = None,
    sensitivity: bool = False,
    until: Mapping[str, float] | None = None,
    rows: bool = True,
    within: Mapping[str, Any] | None = None,
    maps: Any = None,
    journal: Any = None,
    relative_accuracy: float = 0.01,
    estimator: str = "plain",
    dataset: str | os.PathLike[str],
    storage_options: Mapping[str, Any] | None = None,
) -> DatasetSweep: ...


def monte_carlo(
    spec: Mapping[str, Any],
    n: int,
    *,
    seed: int,
    method: str = "random",
    t_end: float | None = None,
    settle_tol: float | None = None,
    stop_at_arrival: bool = False,
    max_events: int = DEFAULT_MAX_EVENTS,
    chunk_size: int = DEFAULT_CHUNK,
    threads: int | None = None,
    progress: bool = True,
    client: Any = None,
    resume: SweepResult | None = None,
    memory_budget: MemoryBudget = None,
    sensitivity: bool = False,
    until: Mapping[str, float] | None = None,
    rows: bool = True,
    within: Mapping[str, Any] | None = None,
    maps: Any = None,
    journal: Any = None,
    relative_accuracy: float = 0.01,
    estimator: str = "plain",
    dataset: str | os.PathLike[str] | None = None,
    storage_options: Mapping[str, Any] | None = None,
) -> Any:
    """Run a Monte Carlo sweep of ``n`` samples drawn from ``spec``.

    Parameters
    ----------
    spec : mapping
        Each input of ``x1, x2, b, alpha, beta, d, target`` as a constant or a distribution
        (:class:`Uniform`, :class:`Normal`, :func:`relative`, or any scipy.stats frozen
        distribution); ``d`` and ``target`` default to 0.
    n : int
        Number of samples.
    seed : int
        The results are a function of ``(spec, n, seed, method)`` only: identical for any
        ``chunk_size``, ``threads``, and on a Dask cluster.
    method : {"random", "sobol", "lhs"}
        Pseudo-random, scrambled Sobol (best with ``n`` a power of 2), Latin hypercube.
    t_end, settle_tol, stop_at_arrival, max_events
        Stopping rules of each run (see :func:`cruise_smc.run_batch`).
    chunk_size : int
        Samples per task (a local call or a Dask task).
    threads : int, optional
        Threads per chunk (default: all cores locally, 1 per Dask task).
    progress : bool
        tqdm progress bar over samples.
    client : dask.distributed.Client or str, optional
        Run the chunks on this Dask cluster (or the scheduler at this address); needs
        ``pip install 'cruise_smc[dask]'``.
    resume : SweepResult, optional
        An interrupted sweep of the same ``spec, n, seed, method`` and stopping rules: its
        completed samples are kept and only the chunks with samples not completed are run, so
        the result is bit-identical to an uninterrupted sweep.
    memory_budget : int or str, optional
        Bytes the sweep may hold (its inputs, outcomes and one chunk's temporaries), e.g.
        ``"4G"``; default ``CRUISE_SMC_MEMORY_BUDGET`` or 50% of the physical memory
        (:mod:`cruise_smc.memory`).
    sensitivity : bool
        Also the exact gradients of each sample's outcome times with respect to
        ``(x1, x2, b, alpha, beta, d, target)``: ``outcomes.gradients``, shape (n, 4, 7), and
        why entries are NaN, ``outcomes.gradient_flags``, shape (n, 4), as in
        :func:`cruise_smc.run_batch` (NaN and 0 for samples not run).
    until : mapping, optional
        Precision targets: the half-width of the 95% interval of a basin fraction
        (``{"GAMMA_R": 1e-4}``) or of a success fraction (``"settle"``, ``"arrive"``, ``"cruise"``,
        or with a time limit, ``"settle<=5.0"``). The sweep runs chunks until every target is met
        at a scheduled look or ``n`` (then the maximum) samples ran, and holds exactly the chunks
        before that look; the rule and its coverage are those of :mod:`cruise_smc.precision`
        (``stopped_by`` and ``half_widths`` of the result say what happened).
    rows, within, maps, journal, relative_accuracy
        ``rows=False``: statistics only, no rows (:mod:`cruise_smc.sweepstats`).
    estimator : {"plain", "conditional"}
        ``"conditional"``: the exact basin probabilities averaged (:mod:`cruise_smc.conditional`).
    dataset : str or path, optional
        Stream the rows to this folder (a path; on Dask, one every worker shares) or fsspec URL
        (``s3://bucket/sweep``) instead of holding them: one Parquet file per chunk, written where
        the chunk ran, and a manifest (:mod:`cruise_smc.dataset`); the sweep then holds one chunk
        at a time, whatever ``n``. Calling again with the same arguments continues an interrupted
        sweep from its durable chunks (bit-identical to an uninterrupted one); a folder of another
        sweep is refused, the difference named. Not with ``resume`` or ``sensitivity``.
    storage_options : mapping, optional
        The fsspec filesystem options of a ``dataset`` URL (also sent to the Dask workers).

    Returns
    -------
    SweepResult or DatasetSweep or SweepStats or ConditionalSweep
        With ``dataset``, a :class:`~cruise_smc.dataset.DatasetSweep` that answers from the
        files; with ``rows=False``, a :class:`~cruise_smc.sweepstats.SweepStats`.
        Ctrl-C stops the sweep (locally as :func:`cruise_smc.run_batch` stops; on Dask the
        outstanding futures are cancelled) and returns exactly what ran: ``completed`` marks it,
        ``outcomes.interrupted`` is True and the other samples have status ``NOT_RUN``.

    Raises
    ------
    TypeError, ValueError
        Bad spec, sizes or stopping rules, a sweep above the memory budget (naming ``n``),
        a ``resume`` of another sweep, a ``dataset`` folder refused
        (:func:`cruise_smc.dataset.open_store`; all checked before anything runs).
    OSError
        A ``dataset`` that cannot be written (a full disk): the message says what is durable.
    """
    place = check_storage(dataset, storage_options)  # a URL's store, with its options
    if estimator != "plain":  # only the parameters drawn, f(theta) averaged
        from . import conditional

        return conditional.sweep(dict(locals()))
    sampler = Sampler(dict(spec), seed=seed, n=n, method=method)
    if type(sensitivity) is not bool:
        raise TypeError(f"sensitivity must be a bool, got {type(sensitivity).__name__}")
    options = SweepOptions(t_end, settle_tol, stop_at_arrival, max_events, threads, sensitivity)
    if count("chunk_size", chunk_size) < 1:
        raise ValueError("chunk_size must be >= 1")
    k = len(sampler.uncertain)
    chunk = min(chunk_size, n)
    ask = sweepstats.Request(rows, within, maps, journal, relative_accuracy, until, resume)
    if not ask.rows_kept():
        if dataset is not None:
            raise InvalidInputError("dataset", "rows=False keeps no rows: not with dataset=")
        return sweepstats.exact(sampler, options, ask, chunk_size, memory_budget, client, progress)
    # Whole-sweep arrays (inputs, outcomes, completed), one chunk's uniforms, draws and
    # outcomes, and the Latin hypercube design.
    worst = n * (8 * k + output_bytes() + 1) + chunk * (16 * k + output_bytes())
    worst += n * 8 * k if method == "lhs" else 0
    worst += (n + chunk) * GRADIENT_BYTES if sensitivity else 0
    if dataset is not None:  # one chunk at a time, never arrays of length n
        worst = dataset_bytes(n, k, chunk, output_bytes(), method)
    memory.check("n", f"a sweep of {n} samples", n, -(-worst // n), memory_budget)
    targets = precision.parse_targets(until)
    if resume is not None:
        driver.check_resume(resume, SweepResult, sampler, options)
    # Validate the stopping rules once, on a tiny batch, and the client, before any work.
    run_chunk(Sampler(dict(spec), seed=seed, n=1, method="random"), options, 0, 1)
    if client is not None:
        from .distributed import check_address, connect

        check_address(client) if isinstance(client, str) else connect(client)
    label = "monte carlo" if progress else None
    if place is not None:
        args = (run_chunk, sampler, options, place, chunk_size, client, label, memory_budget)
        return run_sweep(
            DatasetSweep, *args, resume=resume, sensitivity=sensitivity, targets=targets
        )
    return _in_memory(sampler, options, resume, chunk_size, client, label, targets)


def _in_memory(
    sampler: Sampler,
    options: SweepOptions,
    resume: SweepResult | None,
    chunk_size: int,
    client: Any,
    progress: str | None,
    targets: tuple[precision.Target, ...],
) -> SweepResult:
    """The sweep of :func:`monte_carlo` with its rows in memory (a :class:`Rows` store),
    stopped at the first look that meets the precision ``targets`` if any."""
    started = time.perf_counter()
    store = Rows(sampler, resume, options.sensitivity)
    chunks = driver.plan(sampler.n, chunk_size)
    looks = precision.Looks(
        targets, len(chunks), lambda k, level: store.half_widths(chunks[k - 1][1], targets, level)
    )
    stopped_at = driver.run(
        run_chunk,
        sampler,
        options,
        store,
        chunks,
        client=client,
        progress=progress,
        looks=looks.looks,
        check=looks.check,
    )
    return store.result(sampler, options, stopped_at, targets, looks.level, looks.seen, started)

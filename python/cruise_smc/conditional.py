"""Conditional Monte Carlo of the basin fractions: ``monte_carlo(..., estimator="conditional")``.

For a parameter draw ``theta = (b, alpha, beta, d, target)`` the probability of each basin
for a random start, ``f(theta)``, is known exactly (:func:`cruise_smc.basin_probabilities`:
the gamma boundaries of SPEC §4 integrated over the start's law). The sweep draws only the
uncertain parameters and averages ``f(theta)``: since ``E[f(theta)]`` is the basin fraction
of plain Monte Carlo (the start integrated out first, Rao-Blackwell), the average is
unbiased and its variance is only the parameters' share, never the binomial
``p(1 - p)/n`` of counting labels.

Draws and intervals (95% unless asked):

- ``method="random"``: the pseudo-random blocks of :class:`cruise_smc.montecarlo.Sampler`;
  the interval is the normal (CLT) one from the sample variance of ``f(theta)``.
- ``method="sobol"``: :data:`REPLICATES` independently scrambled Sobol sequences, sample
  ``i`` the point ``i // R`` of replicate ``i % R`` (seeded from ``(seed, r)``); the estimate
  is the mean of the replicate means and the interval Student's t with ``R - 1`` degrees of
  freedom from their spread (randomized quasi-Monte Carlo: each replicate mean is unbiased).
- ``method="lhs"``: one Latin hypercube of size ``n``; the interval is the CLT one of
  random draws, ``s^2 / n``; a Latin hypercube's variance is at most that of ``n - 1``
  independent draws (Owen 1997), ``sigma^2 / (n - 1)``, so the interval is conservative up to
  that factor ``n / (n - 1)`` (and the sample variance, computed as if the draws were
  independent, over-estimates the variance of a smooth ``f``).
- A fixed start (``x1`` and ``x2`` both numbers) is refused: ``f`` is then the 0/1 label.
  A look needs :data:`MIN_LOOK_DRAWS` valid draws before it can stop a sweep.

Rows outside Theorem 5 are flagged and excluded (the fractions are among the valid
parameter draws, as plain Monte Carlo's are among the valid samples). The sweep runs on
:func:`cruise_smc.driver.run` with its chunk function :func:`run_chunk`: precision targets on
the basin fractions (``until={"GAMMA_R": 1e-6}``, the looks of :mod:`cruise_smc.precision`),
statistics only (``rows=False``, optionally journaled) and Dask work as for plain sweeps.
Each chunk is reduced to the count, mean and sum of squared deviations of ``f`` per
replicate, merged pairwise in chunk order, so the estimate is bit-identical for any chunk
completion order, thread count or cluster, with rows kept or not.

What it does not give: outcome times, settle or arrival fractions, quantiles (a basin
probability is about the asymptotic behaviour only), the digital loop, gradients, datasets.
"""

from __future__ import annotations

import dataclasses
import math
import time
import warnings
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import numpy.typing as npt

from . import driver, memory, precision, sweepstats
from ._sobol import sobol_seek
from ._validate import count, real
from ._validate import threads as threads_arg
from .basin import Basin
from .basin_probability import probability_rows, start_law
from .errors import InvalidInputError
from .montecarlo import Normal, RobustnessMap, Sampler, Uniform
from .trajectory import DEFAULT_MAX_EVENTS

if TYPE_CHECKING:
    import pandas as pd

FloatArray = npt.NDArray[np.float64]
#: The estimators of ``monte_carlo(..., estimator=...)``.
ESTIMATORS = ("plain", "conditional")
#: The parameters a conditional sweep draws (the start is integrated out).
PARAMS = ("b", "alpha", "beta", "d", "target")
#: Independently scrambled Sobol replicates of ``method="sobol"``.
REPLICATES = 16
#: Format of a conditional sweep's journal header.
JOURNAL_FORMAT = "cruise_smc.conditional/1"
_WHAT = "estimator='conditional' (the basin probabilities averaged over parameter draws)"


def refused(what: str, name: str = "estimator") -> InvalidInputError:
    """The error of what the conditional estimator cannot give, naming ``name``."""
    return InvalidInputError(name, f"{what} is not available with {_WHAT}")


@dataclass(frozen=True)
class ThetaSampler(Sampler):
    """The parameter draws of a conditional sweep (:data:`PARAMS` only): random and LHS as
    :class:`~cruise_smc.montecarlo.Sampler`; Sobol as ``replicates`` scrambled sequences,
    sample ``i`` the point ``i // replicates`` of replicate ``i % replicates``."""

    replicates: int = 1

    def group(self, start: int, stop: int) -> npt.NDArray[np.int64]:
        """The replicate of each sample ``start..stop`` (all 0 unless Sobol)."""
        return np.arange(start, stop, dtype=np.int64) % self.replicates

    def uniforms(self, start: int, stop: int) -> FloatArray:
        k, r_all = len(self.uncertain), self.replicates
        if self.method != "sobol" or k == 0 or stop == start:
            return super().uniforms(start, stop)
        from scipy.stats import qmc

        u = np.empty((stop - start, k))
        for r in range(r_all):
            first = start + (r - start) % r_all
            rows = len(range(first, stop, r_all))
            if not rows:
                continue
            rng = np.random.default_rng(np.random.SeedSequence(self.seed, spawn_key=(r,)))
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", UserWarning)
                sob = qmc.Sobol(d=k, scramble=True, rng=rng)
                if first // r_all:
                    sobol_seek(sob, first // r_all)
                u[first - start :: r_all] = sob.random(rows)
        return u


@dataclass(frozen=True)
class ConditionalOptions:
    """The start's laws (shared by every parameter draw) and the threads of each chunk."""

    x1: Uniform | Normal | float
    x2: Uniform | Normal | float
    threads: int | None = None


def _law(name: str, value: Any) -> Uniform | Normal | float:
    """``value`` (a start coordinate of the spec) as a law the core integrates over.

    Raises
    ------
    InvalidInputError
        (named ``estimator``) a law it cannot condition on.
    """
    try:
        kind, p, q = start_law(name, value)
    except TypeError:
        raise InvalidInputError(
            "estimator",
            f"spec[{name!r}] is a {type(value).__name__}: {_WHAT} integrates the start "
            "exactly and takes for x1 and x2 only a number, a Uniform or Normal (or a "
            "frozen scipy.stats uniform or norm); use estimator='plain'",
        ) from None
    if kind == "uniform":
        return Uniform(p, q)
    if kind == "normal":
        return Normal(p, q)
    return real(f"spec[{name!r}]", p)


def run_chunk(
    sampler: ThetaSampler, options: ConditionalOptions, start: int, stop: int
) -> dict[str, Any]:
    """Parameter draws ``start..stop`` and their basin probabilities ``probs`` (shape
    ``(rows, 3)``, :class:`~cruise_smc.Basin` order; NaN and ``valid`` False outside Theorem
    5), a plain dict of arrays (cheap to pickle to and from Dask workers)."""
    drawn = sampler.draw(start, stop)
    rows = stop - start
    b, alpha, beta, d, target = (np.broadcast_to(drawn[k], (rows,)) for k in PARAMS)
    probs, valid = probability_rows(
        b,
        alpha,
        beta,
        d,
        target,
        options.x1,
        options.x2,
        on_invalid="flag",
        threads=options.threads,
    )
    out: dict[str, Any] = {f"in_{k}": drawn[k] for k in sampler.uncertain}
    out.update(probs=probs, valid=valid)
    return out


#: Every double is an integer multiple of ``2**-SCALE_BITS`` (the exact sums' unit).
SCALE_BITS = 1127
#: Rows reduced at a time (the integer halves of the mantissas then sum exactly in float64).
_SLICE = 1 << 24


def exact_sums(values: FloatArray, keys: npt.NDArray[np.int64], n_keys: int) -> list[int]:
    """The exact sum of ``values`` per key (``keys`` in ``0..n_keys``), as integers in units
    of ``2**-SCALE_BITS``: each value is split into its binary exponent and the two 27-bit
    halves of its 53-bit mantissa, and the halves are summed per (key, exponent) with
    ``np.bincount``, where sums of fewer than ``2**26`` integers below ``2**27`` are exact in
    any order. So a sum does not depend on how the rows are cut into chunks."""
    out = [0] * n_keys
    for lo in range(0, values.size, _SLICE):
        v, k = values[lo : lo + _SLICE], keys[lo : lo + _SLICE]
        m, e = np.frexp(v)
        mant = m * 2.0**53  # an integer below 2**53, also for subnormal values
        hi = np.floor(mant / 2.0**27)
        low = mant - hi * 2.0**27
        e_min = int(e.min()) if e.size else 0
        span = (int(e.max()) - e_min + 1) if e.size else 1
        bins = k * span + (e - e_min)
        size = n_keys * span
        s_hi = np.bincount(bins, weights=hi, minlength=size).reshape(n_keys, span)
        s_lo = np.bincount(bins, weights=low, minlength=size).reshape(n_keys, span)
        for key in range(n_keys):
            for j in np.flatnonzero((s_hi[key] != 0) | (s_lo[key] != 0)):
                whole = (int(s_hi[key, j]) << 27) + int(s_lo[key, j])
                out[key] += whole << (e_min + int(j) - 53 + SCALE_BITS)
    return out


def reduce_chunk(sampler: ThetaSampler, part: Mapping[str, Any], start: int) -> dict[str, Any]:
    """The statistics of a chunk (JSON types): its rows, valid rows and, per replicate, the
    count of its valid rows and the exact sums (:func:`exact_sums`) of ``f`` and of ``f*f``
    (rounded per row) per basin over them."""
    probs, valid = np.asarray(part["probs"]), np.asarray(part["valid"], dtype=bool)
    group = sampler.group(start, start + valid.size)[valid]
    f = probs[valid]
    reps = sampler.replicates
    keys = (group[:, None] * 3 + np.arange(3)[None, :]).reshape(-1)
    s1 = exact_sums(f.reshape(-1), keys, 3 * reps)
    s2 = exact_sums((f * f).reshape(-1), keys, 3 * reps)
    counts = np.bincount(group, minlength=reps)
    groups = [
        {"count": int(counts[r]), "s1": s1[3 * r : 3 * r + 3], "s2": s2[3 * r : 3 * r + 3]}
        for r in range(reps)
    ]
    return {"n": int(valid.size), "valid": int(valid.sum()), "groups": groups}


def stats_chunk(
    sampler: ThetaSampler, options: ConditionalOptions, start: int, stop: int
) -> dict[str, Any]:
    """The chunk function of ``rows=False``: :func:`run_chunk` reduced where it ran."""
    return {"stats": reduce_chunk(sampler, run_chunk(sampler, options, start, stop), start)}


def merge(a: dict[str, Any] | None, b: dict[str, Any]) -> dict[str, Any]:
    """The statistics of ``a`` and ``b`` (``None``: nothing yet): counts and exact sums add,
    so merging is exact and its result independent of the order and of the chunking."""
    if a is None:
        return b
    groups = [
        {
            "count": ga["count"] + gb["count"],
            "s1": [x + y for x, y in zip(ga["s1"], gb["s1"], strict=True)],
            "s2": [x + y for x, y in zip(ga["s2"], gb["s2"], strict=True)],
        }
        for ga, gb in zip(a["groups"], b["groups"], strict=True)
    ]
    return {"n": a["n"] + b["n"], "valid": a["valid"] + b["valid"], "groups": groups}


def moments(group: Mapping[str, Any]) -> tuple[FloatArray, FloatArray]:
    """The mean and the sample variance (``ddof=1``) of ``f`` per basin of a replicate's
    statistics, each computed exactly from the sums and rounded once (NaN: too few rows)."""
    from fractions import Fraction

    n = group["count"]
    unit = Fraction(1, 1 << SCALE_BITS)
    mean, var = np.full(3, math.nan), np.full(3, math.nan)
    for b in range(3):
        if n:
            m = group["s1"][b] * unit / n
            mean[b] = float(m)
            if n > 1:
                var[b] = float(max((group["s2"][b] * unit - n * m * m) / (n - 1), Fraction(0)))
    return mean, var


@dataclass(frozen=True, repr=False)
class Estimate:
    """A basin fraction estimated by conditional Monte Carlo with its interval
    ``[low, high]`` (``value -+ half_width``, clipped to ``[0, 1]``) at ``confidence``, from
    ``draws`` valid parameter draws; ``method`` names the interval (``"clt"``, ``"lhs-clt"``,
    ``"sobol-16-replicates"``)."""

    value: float
    half_width: float
    low: float
    high: float
    confidence: float
    draws: int
    method: str

    @property
    def estimate(self) -> float:
        """The estimated fraction (NaN without valid draws)."""
        return self.value

    def __str__(self) -> str:
        """``value +- half-width [low, high] (95% clt, n draws)`` with enough decimals to
        show the half-width."""
        if not math.isfinite(self.value):
            return f"no valid parameter draws ({self.draws}): the fraction is undefined"
        h = self.half_width
        d = (
            4
            if not (math.isfinite(h) and h > 0)
            else min(15, max(4, 1 - math.floor(math.log10(h))))
        )
        return (
            f"{self.value:.{d}f} +- {h:.2g} [{self.low:.{d}f}, {self.high:.{d}f}] "
            f"({100 * self.confidence:g}% {self.method}, {self.draws} draws)"
        )

    def __repr__(self) -> str:
        return f"Estimate({self})"


def estimates(
    stats: dict[str, Any] | None, sampler: ThetaSampler, confidence: float
) -> dict[Basin, Estimate]:
    """The basin fractions of the merged ``stats`` at ``confidence`` (see the module)."""
    from scipy.special import ndtri
    from scipy.stats import t as student

    groups = [] if stats is None else stats["groups"]
    counts = np.array([g["count"] for g in groups], dtype=np.int64)
    draws = int(counts.sum())
    tail = 1.0 - (1.0 - confidence) / 2.0
    half = np.full(3, math.inf)
    if sampler.replicates > 1:
        method = f"sobol-{sampler.replicates}-replicates"
        means = np.array([moments(g)[0] for g in groups])
        if draws and counts.min() > 0:
            value = means.mean(axis=0)
            spread = means.std(axis=0, ddof=1) / math.sqrt(len(groups))
            half = float(student.ppf(tail, len(groups) - 1)) * spread
        else:  # a replicate without draws: the pooled mean, no interval
            pooled = {
                k: [sum(col) for col in zip(*(g[k] for g in groups), strict=True)]
                for k in ("s1", "s2")
            }
            value = moments({"count": draws, **pooled})[0]
    else:
        method = "lhs-clt" if sampler.method == "lhs" else "clt"
        value, var = moments(groups[0]) if groups else (np.full(3, math.nan),) * 2
        if draws > 1:
            half = float(ndtri(tail)) * np.sqrt(var / draws)
    out = {}
    for b in Basin:
        v, h = float(value[b]), float(half[b])
        lo, hi = max(0.0, v - h), min(1.0, v + h)
        out[b] = Estimate(v, h, lo, hi, confidence, draws, method)
    return out


def target_half_widths(
    stats: dict[str, Any] | None,
    sampler: ThetaSampler,
    targets: tuple[precision.Target, ...],
    level: float,
) -> dict[str, float]:
    """Each (basin) target's half-width at ``level`` in the merged ``stats``; ``inf`` (a look
    that cannot stop the sweep) below :data:`MIN_LOOK_DRAWS` valid draws, where the
    large-sample interval is not to be trusted."""
    est = estimates(stats, sampler, level)
    draws = 0 if stats is None else sum(int(g["count"]) for g in stats["groups"])
    if draws < MIN_LOOK_DRAWS:
        return {t.key: math.inf for t in targets}
    return {t.key: est[Basin[str(t.basin)]].half_width for t in targets}


#: Valid draws a look needs before it can stop a sweep with precision targets (with Sobol
#: draws, 4 per replicate).
MIN_LOOK_DRAWS = 64


class RowStore:
    """The in-memory store of a conditional sweep (a :class:`~cruise_smc.driver.ChunkStore`):
    the drawn parameters, probabilities, validity and completed mark of every draw, and each
    finished chunk's statistics (:func:`reduce_chunk`, by chunk index)."""

    def __init__(
        self, sampler: ThetaSampler, chunks: list[tuple[int, int]], resume: Any = None
    ) -> None:
        n = sampler.n
        self.sampler, self.chunks = sampler, chunks
        self.index = {s: i for i, (s, _) in enumerate(chunks)}
        if resume is None:
            self.inputs = {k: np.full(n, np.nan) for k in sampler.uncertain}
            self.probs = np.full((n, 3), np.nan)
            self.valid = np.zeros(n, dtype=bool)
            self.completed = np.zeros(n, dtype=bool)
        else:
            self.inputs = {k: np.array(v) for k, v in resume.inputs.items()}
            self.probs, self.valid = np.array(resume.probs), np.array(resume.valid)
            self.completed = np.array(resume.completed)
        self.reduced: dict[int, dict[str, Any]] = {}
        for i, (s, e) in enumerate(chunks):
            if self.completed[s:e].all():
                self.reduced[i] = self._reduce(s, e)

    def _reduce(self, start: int, stop: int) -> dict[str, Any]:
        part = {"probs": self.probs[start:stop], "valid": self.valid[start:stop]}
        return reduce_chunk(self.sampler, part, start)

    def done(self, start: int, stop: int) -> int:
        return int(np.count_nonzero(self.completed[start:stop]))

    def put(self, start: int, stop: int, part: dict[str, Any]) -> bool:
        reduced = reduce_chunk(self.sampler, part, start)
        for k in self.inputs:
            self.inputs[k][start:stop] = part[f"in_{k}"]
        self.probs[start:stop] = part["probs"]
        self.valid[start:stop] = part["valid"]
        self.reduced[self.index[start]] = reduced
        self.completed[start:stop] = True
        return True

    def settle(self) -> None:
        """Make the rows agree with the chunks reduced (a Ctrl-C may land between the two in
        :meth:`put`): exactly those are completed, the others NaN and not valid."""
        self.completed[:] = False
        for i in self.reduced:
            self.completed[slice(*self.chunks[i])] = True
        for arr in (*self.inputs.values(), self.probs):
            arr[~self.completed] = np.nan
        self.valid &= self.completed

    def discard(self, start: int, stop: int) -> None:
        self.completed[start:stop] = False
        self.reduced.pop(self.index[start], None)

    def merged_to(self, k: int | None = None) -> dict[str, Any] | None:
        """The statistics of the chunks done among the first ``k`` (all: ``None``), merged in
        chunk order."""
        out = None
        for i in sorted(self.reduced):
            if k is None or i < k:
                out = merge(out, self.reduced[i])
        return out


class MergedStore(sweepstats.StatsStore):
    """The store of ``rows=False`` (:class:`cruise_smc.sweepstats.StatsStore`: chunk order,
    ``hold`` with targets, the journal) merging conditional statistics (:func:`merge`)."""

    def _merge(self) -> None:
        while self.next in self.waiting and (self.horizon is None or self.next < self.horizon):
            self.merged = merge(self.merged, self.waiting.pop(self.next))
            self.next += 1

    def result(self) -> dict[str, Any] | None:
        out = self.merged
        for i in sorted(self.waiting):
            out = merge(out, self.waiting[i])
        return out


@dataclass(frozen=True, eq=False)
class ConditionalSweep:
    """The result of ``monte_carlo(..., estimator="conditional")``.

    ``stats`` holds the merged statistics (JSON types; ``None`` when nothing ran); with rows
    kept (``rows=True``), ``inputs`` (the drawn uncertain parameters), ``probs`` (``f(theta)``
    per draw, shape ``(n, 3)``), ``valid`` and ``completed`` hold every draw (NaN and False
    where a draw did not run), else they are ``None``. ``stopped_by``, ``half_widths``
    (each target's half-width at the stop, at ``until_confidence``), ``seconds`` as in
    :class:`cruise_smc.montecarlo.SweepResult`.
    """

    sampler: ThetaSampler
    options: ConditionalOptions
    stats: dict[str, Any] | None
    inputs: dict[str, FloatArray] | None
    probs: FloatArray | None
    valid: npt.NDArray[np.bool_] | None
    completed: npt.NDArray[np.bool_] | None
    stopped_by: str = "n"
    half_widths: Mapping[str, float] = dataclasses.field(default_factory=dict)
    until_confidence: float | None = None
    seconds: float = math.nan

    @property
    def n_completed(self) -> int:
        """Parameter draws computed."""
        return 0 if self.stats is None else int(self.stats["n"])

    @property
    def n_valid(self) -> int:
        """Parameter draws computed inside Theorem 5 (the others are excluded)."""
        return 0 if self.stats is None else int(self.stats["valid"])

    def basin_fractions(self, confidence: float = 0.95) -> dict[Basin, Estimate]:
        """The fraction of starts in each basin, averaged over the valid parameter draws,
        with its interval at ``confidence`` (see :mod:`cruise_smc.conditional`)."""
        c = real("confidence", confidence)
        if not 0.0 < c < 1.0:
            raise InvalidInputError("confidence", f"must be in (0, 1), got {c}")
        return estimates(self.stats, self.sampler, c)

    def fraction(self, *args: Any, **kwargs: Any) -> Any:
        """Refused: a basin probability says nothing of cruising, settling or arriving."""
        raise refused("fraction() (settle, arrive, cruise)")

    def times(self, *args: Any, **kwargs: Any) -> Any:
        """Refused: no trajectory is run, so there are no outcome times."""
        raise refused("times() (no trajectory is run)")

    def quantiles(self, *args: Any, **kwargs: Any) -> Any:
        """Refused: no trajectory is run, so there are no outcome times."""
        raise refused("quantiles() (no trajectory is run)")

    def _rows(self, what: str) -> tuple[FloatArray, npt.NDArray[np.bool_]]:
        if self.probs is None or self.valid is None or self.completed is None:
            raise InvalidInputError("rows", f"{what} needs the rows: run with rows=True")
        return self.probs, self.valid & self.completed

    def robustness_map(
        self,
        x: str,
        y: str | None = None,
        *,
        basin: str = "GAMMA_R",
        bins: int = 20,
        confidence: float = 0.95,
    ) -> RobustnessMap:
        """The fraction of starts in ``basin`` per bin of the uncertain parameter ``x`` (and
        ``y``): the mean of ``f(theta)`` over the valid draws in each bin, with a per-bin
        CLT interval (``n`` the draws per bin, ``k`` their expected count in the basin,
        ``n`` times the mean, rounded; NaN without draws). Equal-width bins between the
        smallest and largest drawn value; needs the rows.

        Raises
        ------
        InvalidInputError
            ``x`` or ``y`` not an uncertain parameter, an unknown ``basin``, ``bins < 1``,
            no rows kept.
        """
        from scipy.special import ndtri

        probs, m = self._rows("robustness_map()")
        assert self.inputs is not None
        for name in (x, y):
            if name is not None and name not in self.inputs:
                raise InvalidInputError(
                    "x" if name == x else "y",
                    f"{name!r} is not an uncertain parameter of this sweep: {sorted(self.inputs)}",
                )
        if basin not in Basin.__members__:
            raise InvalidInputError("basin", f"must be one of {list(Basin.__members__)}")
        if count("bins", bins) < 1:
            raise InvalidInputError("bins", "must be >= 1")
        memory.check_map(bins, y is not None)
        f = probs[m, Basin[basin]]
        xv = self.inputs[x][m]
        xe = np.linspace(xv.min(), xv.max(), bins + 1) if xv.size else np.linspace(0, 1, bins + 1)
        ye = None
        if y is None:
            hist = [np.histogram(xv, xe, weights=w)[0] for w in (None, f, f * f)]
        else:
            yv = self.inputs[y][m]
            ye = (
                np.linspace(yv.min(), yv.max(), bins + 1)
                if yv.size
                else np.linspace(0, 1, bins + 1)
            )
            hist = [np.histogram2d(yv, xv, (ye, xe), weights=w)[0] for w in (None, f, f * f)]
        n, s, s2 = (np.asarray(h, dtype=np.float64) for h in hist)
        with np.errstate(invalid="ignore", divide="ignore"):
            mean = s / n
            var = np.maximum(s2 - n * mean * mean, 0.0) / (n - 1)
            half = float(ndtri(1.0 - (1.0 - confidence) / 2.0)) * np.sqrt(var / n)
        half = np.where(n > 1, half, np.inf)
        low, high = np.clip(mean - half, 0, 1), np.clip(mean + half, 0, 1)
        k = np.rint(np.nan_to_num(s)).astype(np.int64)
        label = f"in {basin} (mean of P({basin} | parameters))"
        return RobustnessMap(x, xe, y, ye, n.astype(np.int64), k, mean, low, high, label)

    def to_pandas(self) -> pd.DataFrame:
        """One row per completed draw: the uncertain parameters, ``P_GAMMA_R``,
        ``P_GAMMA_L``, ``P_T`` and ``valid``; needs pandas and the rows."""
        import pandas as pd

        probs, _ = self._rows("to_pandas()")
        assert self.inputs is not None
        assert self.completed is not None
        assert self.valid is not None
        cols: dict[str, Any] = dict(self.inputs)
        cols.update({f"P_{b.name}": probs[:, b] for b in Basin})
        cols["valid"] = self.valid
        return pd.DataFrame(cols)[self.completed].reset_index(drop=True)

    def _repr_html_(self) -> str:
        """The result in a notebook: draws done of the maximum, what stopped it, the basin
        fractions with their 95% intervals (and the targets' half-widths), the time."""
        from . import _html

        rows = [(b.name, str(e)) for b, e in self.basin_fractions().items()]
        rows += [(f"half-width {k}", f"{v:.3g}") for k, v in self.half_widths.items()]
        title = f"Conditional Monte Carlo sweep ({self.sampler.method})"
        return _html.sweep(
            title, self.n_completed, self.sampler.n, self.stopped_by, rows, self.seconds
        )

    def __repr__(self) -> str:
        return (
            f"ConditionalSweep({self.n_completed} of {self.sampler.n} draws, "
            f"{self.sampler.method}, stopped_by={self.stopped_by!r})"
        )


_DEFAULTS = {
    "t_end": None,
    "settle_tol": None,
    "stop_at_arrival": False,
    "max_events": DEFAULT_MAX_EVENTS,
    "relative_accuracy": sweepstats.DEFAULT_ACCURACY,
    "within": None,
    "maps": None,
    "sensitivity": False,
    "dataset": None,
}


#: Bytes per row a chunk's temporaries take at their peak (the draws, the probabilities, their
#: squares and the exact sums' integer parts: 316 B measured with ``tracemalloc`` at k = 3).
CHUNK_ROW_BYTES = 320


def check(args: Mapping[str, Any]) -> tuple[ThetaSampler, ConditionalOptions, Any]:
    """The sampler, options and targets of a conditional sweep from the arguments of
    :func:`cruise_smc.montecarlo.monte_carlo`, every refusal raised before any work.

    Raises
    ------
    InvalidInputError
        An unknown ``estimator``; what it cannot give or condition on (named ``estimator``,
        or ``until`` for a metric target): the run options ``t_end``, ``settle_tol``,
        ``stop_at_arrival``, ``max_events``, the statistics ``within``, ``maps``,
        ``relative_accuracy``, ``sensitivity``, ``dataset``; bad sizes.
    """
    if args["estimator"] not in ESTIMATORS:
        raise InvalidInputError(
            "estimator", f"must be one of {ESTIMATORS}, got {args['estimator']!r}"
        )
    for name, default in _DEFAULTS.items():
        if args[name] is not default and args[name] != default:
            raise refused(f"{name}={args[name]!r}")
    spec, n, method = dict(args["spec"]), args["n"], args["method"]
    Sampler(spec, seed=args["seed"], n=n, method=method)  # the usual checks of spec, n, seed
    options = ConditionalOptions(
        _law("x1", spec["x1"]), _law("x2", spec["x2"]), threads_arg(args["threads"])
    )
    if all(isinstance(spec[c], int | float) for c in ("x1", "x2")):
        raise refused(
            "a fixed start (x1 and x2 both numbers: f(theta) is then the 0/1 label of the "
            "start, conditioning gains nothing and the interval from its sample variance is "
            "not valid; use the plain estimator)"
        )
    theta = {k: v for k, v in spec.items() if k in PARAMS}
    reps = REPLICATES if method == "sobol" else 1
    sampler = ThetaSampler(
        theta, args["seed"], n, method, PARAMS, ("b", "alpha", "beta"), replicates=reps
    )
    if n < 2 * reps:
        raise InvalidInputError("n", f"must be >= {2 * reps} with method={method!r} ({_WHAT})")
    targets = precision.parse_targets(args["until"])
    for t in targets:
        if t.basin is None:
            raise refused(f"the target {t.key!r} (only basin targets)", "until")
    if count("chunk_size", args["chunk_size"]) < 1:
        raise InvalidInputError("chunk_size", "must be >= 1")
    # The laws and threads checked by the core on one row, before any work.
    probability_rows(2.0, 5.0, 1.0, 0.0, 0.0, options.x1, options.x2, threads=options.threads)
    return sampler, options, targets


def sweep(args: Mapping[str, Any]) -> ConditionalSweep:
    """``monte_carlo(**args)`` with ``estimator="conditional"`` (the arguments of
    :func:`cruise_smc.montecarlo.monte_carlo`; see this module)."""
    sampler, options, targets = check(args)
    n, k, chunk_size = sampler.n, len(sampler.uncertain), args["chunk_size"]
    ask = sweepstats.Request(
        args["rows"], None, None, args["journal"], 0.01, args["until"], args["resume"]
    )
    chunk = min(chunk_size, n)
    keep = ask.rows_kept()
    if keep:
        per_row = 8 * k + 3 * 8 + 2 + (8 * k if sampler.method == "lhs" else 0)
        memory.check("n", f"a conditional sweep of {n} draws", n, per_row, args["memory_budget"])
        sweepstats.check_memory(sampler, chunk, CHUNK_ROW_BYTES, args["memory_budget"])
        if args["resume"] is not None:
            if getattr(args["resume"], "completed", None) is None:
                raise InvalidInputError(
                    "resume",
                    "a statistics-only sweep (rows=False) keeps no rows to resume from: it "
                    "continues from its journal=",
                )
            driver.check_resume(args["resume"], ConditionalSweep, sampler, options, "start laws")
    else:
        ask.check_stats()
        sweepstats.check_memory(sampler, chunk, CHUNK_ROW_BYTES, args["memory_budget"])
    client = args["client"]
    if client is not None:
        from .distributed import check_address, connect

        check_address(client) if isinstance(client, str) else connect(client)
    label = "conditional monte carlo" if args["progress"] else None
    return _run(sampler, options, targets, chunk_size, keep, args, client, label)


def _describe(value: Any) -> str:
    """A stable description of a parameter's entry of the spec (a constant, a distribution of
    this package, a frozen scipy.stats distribution), for the journal header."""
    if dataclasses.is_dataclass(value) or isinstance(value, int | float):
        return repr(value)
    dist = getattr(value, "dist", None)
    if dist is not None and hasattr(value, "args"):
        return f"{getattr(dist, 'name', type(dist).__name__)}{value.args}{value.kwds}"
    return f"{type(value).__name__}{getattr(value, '__dict__', '')}"


def _header(sampler: ThetaSampler, options: ConditionalOptions, chunk_size: int) -> dict[str, Any]:
    """The journal header: what a continued sweep must share with it."""
    return {
        "format": JOURNAL_FORMAT,
        "spec": {k: _describe(sampler.spec[k]) for k in sorted(sampler.spec)},
        "seed": sampler.seed,
        "method": sampler.method,
        "replicates": sampler.replicates,
        "n": sampler.n,
        "chunk_size": chunk_size,
        "options": repr(dataclasses.replace(options, threads=None)),
    }


def _run(
    sampler: ThetaSampler,
    options: ConditionalOptions,
    targets: tuple[precision.Target, ...],
    chunk_size: int,
    keep: bool,
    args: Mapping[str, Any],
    client: Any,
    label: str | None,
) -> ConditionalSweep:
    started = time.perf_counter()
    chunks = driver.plan(sampler.n, chunk_size)
    store: RowStore | MergedStore
    if keep:
        store = RowStore(sampler, chunks, args["resume"])
        task: driver.Task = run_chunk
    else:
        journal = None if args["journal"] is None else Path(args["journal"])
        head = _header(sampler, options, chunk_size)
        store = MergedStore(chunks, journal, head, hold=bool(targets))
        task = stats_chunk
    looks = precision.Looks(
        targets,
        len(chunks),
        lambda k, level: target_half_widths(store.merged_to(k), sampler, targets, level),
    )

    stopped_at = driver.run(
        task,
        sampler,
        options,
        store,
        chunks,
        client=client,
        progress=label,
        looks=looks.looks,
        check=looks.check,
    )
    if isinstance(store, RowStore):
        store.settle()
    stats = store.merged_to(None) if isinstance(store, RowStore) else store.result()
    if stopped_at is not None:
        stopped_by = "until"
    else:
        whole = stats is not None and stats["n"] == sampler.n
        stopped_by = "n" if whole else "interrupt"
        if targets:
            looks.seen = target_half_widths(stats, sampler, targets, looks.level)
    rows: dict[str, Any] = dict.fromkeys(("inputs", "probs", "valid", "completed"))
    if isinstance(store, RowStore):
        rows = {"inputs": store.inputs, "probs": store.probs, "valid": store.valid}
        rows["completed"] = store.completed
    return ConditionalSweep(
        sampler,
        options,
        stats,
        **rows,
        stopped_by=stopped_by,
        half_widths=looks.seen,
        until_confidence=looks.level if targets else None,
        seconds=time.perf_counter() - started,
    )

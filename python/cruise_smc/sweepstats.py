"""Statistics-only sweeps: ``monte_carlo(..., rows=False)`` of the exact and the digital engines.

No row is kept. Each chunk (here, or on the Dask worker that ran it) is reduced to mergeable
statistics (plain JSON types, :func:`reduce_chunk`):

- counts per status and, for the exact engine, per basin (among the valid samples);
- per outcome (the exact engine's times ``cruise``, ``settle``, ``arrive``, ``slide``; the
  digital engine's metrics), over the finite values of the valid samples: the count, mean
  and sum of squared deviations (merged pairwise, Chan, Golub and LeVeque), the largest value
  with the index of its sample, and a quantile sketch;
- exact counts of the valid samples whose outcome is finite and at most each threshold
  declared up front (``within={"settle": [5.0]}``);
- the bins of each robustness map declared up front (``maps=[("b", "alpha", "settle", 5.0,
  12)]``: two inputs (or one and ``None``), a metric, a threshold (or ``None``), bins per
  axis): equal-width bins between the smallest and largest value the input's distribution
  can take (a bounded distribution), the counts as ``np.histogram``/``np.histogram2d`` make
  them.

The sketch has DDSketch semantics: a value ``x > 0`` counts in bucket
``ceil(log(x) / log(gamma))``, ``gamma = (1 + a) / (1 - a)`` (``-x`` likewise in a negative
store, zeros apart), all computed with vectorised numpy per chunk; a bucket ``i`` stands for
``2 gamma**i / (gamma + 1)``, within relative error ``a`` of every value in it. So
:meth:`SweepStats.quantiles` returns the order statistic of rank ``floor(q (N - 1))`` (numpy's
``method="lower"``) to within relative error ``a`` (:data:`DEFAULT_ACCURACY`).

The chunks are merged in chunk order (a chunk that finishes early waits in a buffer), so the
statistics are bit-identical whatever order the chunks complete in, the thread count or the
cluster. A chunk cut short by Ctrl-C is dropped (a resume runs it again).

A journal (``journal=PATH``) makes every finished chunk durable: a folder with ``header.json``
(engine, spec, seed, method, n, chunk size, options, declared statistics) and one
``chunk-START.json`` per chunk, each written atomically (a temporary name, fsync, rename,
fsync of the folder: ``cruise_smc._atomic.atomic_write``). A kill loses at most the chunks
in flight; running the same sweep again reads the chunks journaled and runs only the others,
ending bit-identical to an uninterrupted run. A journal of another sweep is refused, naming
the field that differs.
"""

from __future__ import annotations

import functools
import math
import numbers
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from . import driver, memory
from ._proportion import INTERVALS, Proportion, wilson_interval
from ._stats_store import JOURNAL_FORMAT, StatsStore, header
from ._validate import count, real
from .errors import InvalidInputError

__all__ = [
    "DEFAULT_ACCURACY",
    "JOURNAL_FORMAT",
    "MapSpec",
    "Request",
    "RowsNotKeptError",
    "StatsSpec",
    "StatsStore",
    "SweepStats",
    "header",
    "merge",
    "outcome_names",
    "reduce_chunk",
    "run",
    "stats_chunks",
    "stats_spec",
    "stats_task",
]

FloatArray = npt.NDArray[np.float64]
#: Relative accuracy of the quantile sketch by default.
DEFAULT_ACCURACY = 0.01
#: Confidence of :attr:`SweepStats.half_widths`.
HALF_WIDTH_CONFIDENCE = 0.95
_NOT_RUN = 255


# --- what a chunk is reduced to ------------------------------------------------------------


def _exact_view(part: dict[str, Any]) -> tuple[Any, Any, dict[str, Any], dict[str, Any]]:
    from .batch import RunStatus

    status = np.asarray(part["status"])
    valid = (status != RunStatus.INVALID) & (status != RunStatus.NOT_RUN)
    outcomes = {
        "cruise": part["time_to_cruise"],
        "settle": part["settle_time"],
        "arrive": part["arrival_time"],
        "slide": part["cruise_duration"],
    }
    return status, valid, outcomes, {"basin": np.asarray(part["basin"])[valid]}


def _digital_view(part: dict[str, Any]) -> tuple[Any, Any, dict[str, Any], dict[str, Any]]:
    from .digital import METRIC_NAMES

    status = np.asarray(part["status"])
    return status, status == 0, {m: part[m] for m in METRIC_NAMES}, {}


_VIEWS: dict[str, Callable[[dict[str, Any]], tuple[Any, Any, dict[str, Any], dict[str, Any]]]] = {
    "exact": _exact_view,
    "digital": _digital_view,
}


def outcome_names(engine: str) -> tuple[str, ...]:
    """The outcomes summarised for ``engine`` (``"exact"``: the times; ``"digital"``: the
    metrics)."""
    if engine == "exact":
        return ("cruise", "settle", "arrive", "slide")
    from .digital import METRIC_NAMES

    return METRIC_NAMES


@dataclass(frozen=True)
class MapSpec:
    """A robustness map declared up front: the inputs ``x`` (and ``y`` or ``None``), the
    success ``metric`` finite and at most ``within`` (``None``: finite), ``bins`` per axis
    over the bounds ``x_range`` (``y_range``) of the inputs' distributions."""

    x: str
    y: str | None
    metric: str
    within: float | None
    bins: int
    x_range: tuple[float, float]
    y_range: tuple[float, float] | None

    def edges(self) -> tuple[FloatArray, FloatArray | None]:
        """The bin edges of ``x`` and ``y``."""
        xe = np.linspace(*self.x_range, self.bins + 1)
        ye = None if self.y_range is None else np.linspace(*self.y_range, self.bins + 1)
        return xe, ye


@dataclass(frozen=True)
class StatsSpec:
    """The statistics a chunk is reduced to: the ``engine``, the declared thresholds
    ``within`` (``(metric, (t, ...))`` pairs), the declared ``maps`` and the sketch's relative
    ``accuracy``."""

    engine: str
    within: tuple[tuple[str, tuple[float, ...]], ...]
    maps: tuple[MapSpec, ...]
    accuracy: float

    @property
    def gamma(self) -> float:
        """The ratio of consecutive sketch buckets, ``(1 + a) / (1 - a)``."""
        return (1.0 + self.accuracy) / (1.0 - self.accuracy)


def _bounds(sampler: Any, name: str) -> tuple[float, float]:
    if name not in sampler.uncertain:
        raise InvalidInputError(
            "maps", f"{name!r} is not an uncertain input of this sweep: {list(sampler.uncertain)}"
        )
    dist = sampler.spec[name]
    values = getattr(dist, "support", None)
    if isinstance(values, tuple) and values:  # a Choice
        lo, hi = float(min(values)), float(max(values))
    else:
        lo, hi = float(dist.ppf(0.0)), float(dist.ppf(1.0))
    if not (math.isfinite(lo) and math.isfinite(hi)):
        raise InvalidInputError(
            "maps",
            f"input {name!r} has an unbounded distribution ({lo}..{hi}): a map declared up "
            "front bins between the bounds of its inputs",
        )
    return lo, hi


@dataclass(frozen=True)
class Request:
    """The statistics-only keywords of an engine's ``monte_carlo``: ``rows``, ``within``,
    ``maps``, ``journal``, ``relative_accuracy``."""

    rows: Any
    within: Any
    maps: Any
    journal: Any
    accuracy: float
    #: Precision targets (``until=``), which need rows.
    until: Any = None
    #: A sweep to resume (``resume=``), which needs rows.
    resume: Any = None

    def rows_kept(self) -> bool:
        """Whether rows are kept (``rows=True``): then the keywords of the statistics-only
        mode are refused.

        Raises
        ------
        InvalidInputError
            ``within``, ``maps`` or ``journal`` given with ``rows=True``.
        """
        if self.rows is not True:
            return False
        for name in ("within", "maps", "journal"):
            if getattr(self, name) is not None:
                raise InvalidInputError(name, "needs rows=False (a statistics-only sweep)")
        return True

    def check_stats(self) -> None:
        """With ``rows=False``, refuse what a statistics-only sweep cannot do.

        Raises
        ------
        TypeError
            ``rows`` is not a bool.
        InvalidInputError
            A ``resume`` (a statistics-only sweep resumes from its journal).
        """
        if self.rows is not False:
            raise TypeError(f"rows must be a bool, got {type(self.rows).__name__}")
        if self.resume is not None:
            raise InvalidInputError(
                "resume", "needs rows=True; a statistics-only sweep resumes from journal="
            )


def stats_spec(
    engine: str,
    sampler: Any,
    within: Mapping[str, Any] | None,
    maps: Sequence[Sequence[Any]] | None,
    accuracy: float,
) -> StatsSpec:
    """Check and normalise the declared statistics of a sweep (before any work).

    Raises
    ------
    InvalidInputError
        An unknown metric, a threshold that is not a finite number, a map that is not
        ``(x, y, metric, within, bins)`` of uncertain inputs with bounded distributions and
        ``bins >= 1``, an ``accuracy`` outside (0, 1).
    """
    names = outcome_names(engine)
    acc = real("relative_accuracy", accuracy)
    if not 0.0 < acc < 1.0:
        raise InvalidInputError("relative_accuracy", f"must be in (0, 1), got {acc}")
    declared: list[tuple[str, tuple[float, ...]]] = []
    for metric, ts in dict(within or {}).items():
        if metric not in names:
            raise InvalidInputError("within", f"unknown metric {metric!r}; known: {list(names)}")
        values = [ts] if isinstance(ts, numbers.Real) else list(ts)
        declared.append((metric, tuple(sorted({real(f"within[{metric!r}]", t) for t in values}))))
    specs: list[MapSpec] = []
    for m in maps or ():
        if isinstance(m, str) or len(m) != 5:
            raise InvalidInputError(
                "maps",
                f"each map is (x, y, metric, within, bins), e.g. ('b', 'alpha', "
                f"'settle', 5.0, 12); got {m!r}",
            )
        x, y, metric, thr, bins = m
        if metric not in names:
            raise InvalidInputError("maps", f"unknown metric {metric!r}; known: {list(names)}")
        if count("bins", bins) < 1:
            raise InvalidInputError("maps", f"bins must be >= 1, got {bins}")
        memory.check_map(bins, y is not None, "maps")
        thr = None if thr is None else real("maps within", thr)
        specs.append(
            MapSpec(
                x,
                y,
                metric,
                thr,
                int(bins),
                _bounds(sampler, x),
                None if y is None else _bounds(sampler, y),
            )
        )
    return StatsSpec(engine, tuple(declared), tuple(specs), acc)


def _sketch(v: FloatArray, log_gamma: float) -> dict[str, Any]:
    """The sketch of the finite values ``v``: positive and negative stores as sorted
    ``(keys, counts)`` lists, and the number of zeros."""

    def store(x: FloatArray) -> list[list[int]]:
        if not x.size:
            return [[], []]
        idx = np.ceil(np.log(x) / log_gamma).astype(np.int64)
        lo = int(idx.min())
        counts = np.bincount(idx - lo)
        keys = np.flatnonzero(counts)
        return [(keys + lo).tolist(), counts[keys].tolist()]

    pos = store(v[v > 0])
    neg = store(-v[v < 0])
    return {"pos": pos, "neg": neg, "zero": int(np.count_nonzero(v == 0))}


def _merge_store(a: list[list[int]], b: list[list[int]]) -> list[list[int]]:
    if not a[0]:
        return b
    if not b[0]:
        return a
    keys = np.concatenate([np.asarray(a[0], np.int64), np.asarray(b[0], np.int64)])
    counts = np.concatenate([np.asarray(a[1], np.int64), np.asarray(b[1], np.int64)])
    uk, inv = np.unique(keys, return_inverse=True)
    total = np.zeros(uk.size, np.int64)
    np.add.at(total, inv, counts)
    return [uk.tolist(), total.tolist()]


def _bin(v: FloatArray, edges: FloatArray) -> tuple[Any, Any]:
    """The bin of each value of ``v`` among the equal-width ``edges`` and whether it has one,
    as ``np.histogram`` bins them (its arithmetic, corrected against the edges): ``[e_i,
    e_i+1)``, the last bin closed, values outside (or NaN) in none."""
    bins = edges.size - 1
    inside = (v >= edges[0]) & (v <= edges[-1])
    x = np.where(inside, v, edges[0])
    i = ((x - edges[0]) * (bins / (edges[-1] - edges[0]))).astype(np.intp)
    i[i == bins] = bins - 1
    i[x < edges[i]] -= 1
    i[(x >= edges[i + 1]) & (i != bins - 1)] += 1
    return i, inside


def reduce_chunk(
    spec: StatsSpec, part: dict[str, Any], start: int, stop: int
) -> dict[str, Any] | None:
    """The statistics of the chunk ``start..stop`` from its columns ``part`` (a plain dict of
    JSON types), or ``None`` if some of its rows did not run (Ctrl-C inside it)."""
    status, valid, outcomes, categories = _VIEWS[spec.engine](part)
    m = stop - start
    status = np.broadcast_to(status, (m,))
    if bool(np.any(status == _NOT_RUN)):
        return None
    valid = np.broadcast_to(valid, (m,))
    log_gamma = math.log(spec.gamma)
    out: dict[str, Any] = {
        "n": m,
        "status": {str(k): int(c) for k, c in enumerate(np.bincount(status)) if c},
        "valid": int(np.count_nonzero(valid)),
    }
    for name, col in categories.items():  # uint8 codes
        out[name] = {str(k): int(c) for k, c in enumerate(np.bincount(col, minlength=1)) if c}
    moments: dict[str, Any] = {}
    values: dict[str, FloatArray] = {}
    for name, col in outcomes.items():
        v = np.broadcast_to(np.asarray(col, dtype=np.float64), (m,))
        ok = valid & np.isfinite(v)
        x = v[ok]
        values[name] = v
        rec: dict[str, Any] = {"count": int(x.size)}
        if x.size:
            mean = float(np.mean(x))
            rec.update(
                mean=mean,
                m2=float(np.sum((x - mean) ** 2)),
                max=float(x.max()),
                argmax=start + int(np.flatnonzero(ok)[int(np.argmax(x))]),
            )
        rec["sketch"] = _sketch(x, log_gamma)
        moments[name] = rec
    out["outcomes"] = moments
    out["within"] = {
        metric: [int(np.count_nonzero(valid & (values[metric] <= t))) for t in ts]
        for metric, ts in spec.within
    }
    maps = []
    for ms in spec.maps:
        ok = valid & np.isfinite(values[ms.metric])
        if ms.within is not None:
            ok &= values[ms.metric] <= ms.within
        xe, ye = ms.edges()
        cell, inside = _bin(np.broadcast_to(part[f"in_{ms.x}"], (m,)), xe)
        if ye is not None:
            row, inside_y = _bin(np.broadcast_to(part[f"in_{ms.y}"], (m,)), ye)
            cell = row * ms.bins + cell
            inside &= inside_y
        size = ms.bins if ye is None else ms.bins * ms.bins
        shape = (ms.bins,) if ye is None else (ms.bins, ms.bins)
        cell = cell[valid & inside]
        n_ = np.bincount(cell, minlength=size).reshape(shape)
        k_ = np.bincount(cell, weights=ok[valid & inside], minlength=size).reshape(shape)
        maps.append({"n": n_.astype(np.int64).tolist(), "k": k_.astype(np.int64).tolist()})
    out["maps"] = maps
    return out


def stats_task(
    task: driver.Task,
    spec: StatsSpec,
    sampler: Any,
    options: Any,
    start: int,
    stop: int,
) -> dict[str, Any]:
    """Run the engine's chunk function ``task`` and reduce its rows to statistics (``None``
    if Ctrl-C cut the chunk short): :func:`stats_chunks` in one call."""
    return _reduce_stage(spec, task(sampler, options, start, stop), start, stop)


def _engine_stage(
    task: Callable[..., dict[str, Any]],
    engine: str,
    sampler: Any,
    options: Any,
    start: int,
    stop: int,
    inputs: Any,
) -> dict[str, Any]:
    part = task(sampler, options, start, stop, inputs)
    if bool(np.any(np.asarray(_VIEWS[engine](part)[0]) == _NOT_RUN)):
        raise KeyboardInterrupt  # Ctrl-C cut the chunk short: a sweep keeps no part of it
    return part


def _reduce_stage(spec: StatsSpec, part: dict[str, Any], start: int, stop: int) -> dict[str, Any]:
    return {"stats": reduce_chunk(spec, part, start, stop)}


def stats_chunks(
    task: Callable[..., dict[str, Any]], draw: Callable[[Any, int, int], Any], spec: StatsSpec
) -> driver.Staged:
    """The chunk function of a statistics-only sweep: the inputs drawn by ``draw(sampler,
    start, stop)``, run by the engine's chunk function ``task(sampler, options, start, stop,
    inputs)``, its rows reduced to statistics where it ran (on a Dask worker: only the
    statistics travel). :func:`cruise_smc.driver.run` pipelines the three stages when it
    runs the chunks here. A chunk that Ctrl-C cut short raises ``KeyboardInterrupt`` (a
    statistics-only sweep keeps no part of a chunk)."""
    return driver.Staged(
        draw,
        functools.partial(_engine_stage, task, spec.engine),
        functools.partial(_reduce_stage, spec),
    )


def _add_counts(a: dict[str, int], b: dict[str, int]) -> dict[str, int]:
    out = dict(a)
    for k, v in b.items():
        out[k] = out.get(k, 0) + v
    return dict(sorted(out.items(), key=lambda kv: int(kv[0])))


def merge(a: dict[str, Any] | None, b: dict[str, Any]) -> dict[str, Any]:
    """The statistics of ``a`` then ``b`` (``a`` the earlier chunks; ``None``: nothing yet).
    Counts add; means and squared deviations merge pairwise (Chan et al.); the largest value
    keeps the earlier sample on a tie; sketch buckets add."""
    if a is None:
        return b
    out: dict[str, Any] = {
        "n": a["n"] + b["n"],
        "status": _add_counts(a["status"], b["status"]),
        "valid": a["valid"] + b["valid"],
    }
    if "basin" in a:
        out["basin"] = _add_counts(a["basin"], b["basin"])
    moments = {}
    for name, ra in a["outcomes"].items():
        rb = b["outcomes"][name]
        na, nb = ra["count"], rb["count"]
        rec: dict[str, Any] = {"count": na + nb}
        if na and nb:
            n = na + nb
            delta = rb["mean"] - ra["mean"]
            rec["mean"] = ra["mean"] + delta * (nb / n)
            rec["m2"] = ra["m2"] + rb["m2"] + delta * delta * (na * nb / n)
            best = ra if ra["max"] >= rb["max"] else rb
            rec["max"], rec["argmax"] = best["max"], best["argmax"]
        elif na or nb:
            src = ra if na else rb
            rec.update({k: src[k] for k in ("mean", "m2", "max", "argmax")})
        sa, sb = ra["sketch"], rb["sketch"]
        rec["sketch"] = {
            "pos": _merge_store(sa["pos"], sb["pos"]),
            "neg": _merge_store(sa["neg"], sb["neg"]),
            "zero": sa["zero"] + sb["zero"],
        }
        moments[name] = rec
    out["outcomes"] = moments
    out["within"] = {
        k: [x + y for x, y in zip(v, b["within"][k], strict=True)] for k, v in a["within"].items()
    }
    out["maps"] = [
        {
            "n": (np.asarray(ma["n"]) + np.asarray(mb["n"])).tolist(),
            "k": (np.asarray(ma["k"]) + np.asarray(mb["k"])).tolist(),
        }
        for ma, mb in zip(a["maps"], b["maps"], strict=True)
    ]
    return out


def target_counts(
    stats: dict[str, Any] | None, spec: StatsSpec, targets: tuple[Any, ...]
) -> dict[str, tuple[int, int]]:
    """Each precision target's ``(successes, trials)`` in the merged ``stats`` of an exact
    sweep, counted as :meth:`SweepStats.basin_fractions` and :meth:`SweepStats.fraction` count
    them (a metric target's time limit is among the declared thresholds, see
    :func:`with_targets`)."""
    from .basin import Basin

    out: dict[str, tuple[int, int]] = {}
    for t in targets:
        if stats is None:
            out[t.key] = (0, 0)
        elif t.basin is not None:
            counts = stats["basin"]
            decided = sum(int(counts.get(str(int(b)), 0)) for b in Basin)
            out[t.key] = (int(counts.get(str(int(Basin[t.basin])), 0)), decided)
        elif t.within is None:
            out[t.key] = (int(stats["outcomes"][t.metric]["count"]), int(stats["valid"]))
        else:
            declared = dict(spec.within)[t.metric]
            k = stats["within"][t.metric][declared.index(t.within)]
            out[t.key] = (int(k), int(stats["valid"]))
    return out


def with_targets(within: Mapping[str, Any] | None, targets: tuple[Any, ...]) -> dict[str, Any]:
    """The thresholds ``within`` to declare, with the time limit of each metric target
    (``"settle<=5.0"``) added, so that its fraction is counted."""
    out: dict[str, Any] = dict(within or {})
    for t in targets:
        if t.within is not None:
            ts = out.get(t.metric, [])
            values = [ts] if isinstance(ts, numbers.Real) else list(ts)
            out[t.metric] = [*values, t.within]
    return out


# --- the result ------------------------------------------------------------------------------


class RowsNotKeptError(AttributeError):
    """A statistics-only sweep was asked for its rows."""


def _no_rows(what: str) -> RowsNotKeptError:
    return RowsNotKeptError(
        f"{what} is not available: a statistics-only sweep (rows=False) keeps no rows; run "
        "it with rows kept, or declare the statistic up front (within=, maps=)"
    )


@dataclass(frozen=True, eq=False)
class SweepStats:
    """The statistics of a statistics-only sweep (``monte_carlo(..., rows=False)``).

    Attributes
    ----------
    sampler, options
        The sweep's sampler and options (as in :class:`~cruise_smc.montecarlo.SweepResult`).
    spec : StatsSpec
        The declared statistics.
    stats : dict
        The merged statistics (JSON types; ``None`` when no chunk ran).
    stopped_by : str
        ``"n"`` when every chunk ran, ``"until"`` when the precision targets were met at a
        scheduled look (:mod:`cruise_smc.precision`; the statistics are then those of exactly
        the chunks before it), ``"interrupt"`` otherwise (Ctrl-C or SIGTERM).
    chunks_done : int
        Chunks merged (of ``chunks_total``).
    seconds : float
        Wall time of the call, s (the chunks read from a journal cost none).
    until_half_widths : dict or None
        With ``until=``: each target's half-width at the stop, at the level
        ``until_confidence`` that keeps the 95% coverage across the looks (``None``: no
        targets); :attr:`half_widths` is then this.
    until_confidence : float or None
        The level of each look's intervals (``None``: no targets).
    """

    sampler: Any
    options: Any
    spec: StatsSpec
    stats: dict[str, Any] | None
    stopped_by: str
    chunks_done: int
    chunks_total: int
    seconds: float = math.nan
    until_half_widths: Mapping[str, float] | None = None
    until_confidence: float | None = None

    def _repr_html_(self) -> str:
        """The result in a notebook: samples done of the maximum, what stopped it, the basin
        fractions (exact engine) and the declared fractions with their 95% intervals, the
        time taken."""
        from . import _html

        rows: list[tuple[str, str]] = []
        if self.spec.engine == "exact":
            rows += [(b.name, str(p)) for b, p in self.basin_fractions().items()]
        for metric, ts in self.spec.within:
            rows += [(f"{metric} <= {t:g}", str(self.fraction(metric, t))) for t in ts]
        for key, h in (self.until_half_widths or {}).items():
            rows.append((f"half-width {key}", f"{h:.3g}"))
        title = f"Statistics-only sweep ({self.spec.engine})"
        return _html.sweep(
            title, self.n_completed, self.sampler.n, self.stopped_by, rows, self.seconds
        )

    @property
    def n_completed(self) -> int:
        """Samples computed (in whole chunks)."""
        return 0 if self.stats is None else int(self.stats["n"])

    @property
    def n_valid(self) -> int:
        """Completed samples with valid inputs."""
        return 0 if self.stats is None else int(self.stats["valid"])

    @property
    def interrupted(self) -> bool:
        """Whether the sweep was stopped (Ctrl-C, SIGTERM) before its chunks ran."""
        return self.stopped_by == "interrupt"

    def status_counts(self) -> dict[int, int]:
        """Completed samples per run status code."""
        return {} if self.stats is None else {int(k): v for k, v in self.stats["status"].items()}

    def _outcome(self, metric: str) -> dict[str, Any]:
        names = outcome_names(self.spec.engine)
        if metric not in names:
            raise InvalidInputError("metric", f"must be one of {list(names)}, got {metric!r}")
        if self.stats is None:
            return {"count": 0, "sketch": {"pos": [[], []], "neg": [[], []], "zero": 0}}
        rec: dict[str, Any] = self.stats["outcomes"][metric]
        return rec

    def count(self, metric: str) -> int:
        """Valid samples with a finite ``metric``."""
        return int(self._outcome(metric)["count"])

    def mean(self, metric: str) -> float:
        """Mean of the finite values of ``metric`` over the valid samples (NaN: none)."""
        rec = self._outcome(metric)
        return float(rec["mean"]) if rec["count"] else math.nan

    def variance(self, metric: str, ddof: int = 0) -> float:
        """Variance of the finite values of ``metric`` (``ddof`` as in ``np.var``)."""
        rec = self._outcome(metric)
        n = rec["count"] - ddof
        return float(rec["m2"]) / n if n > 0 else math.nan

    def worst(self, metric: str) -> tuple[float, int]:
        """The largest finite value of ``metric`` (the longest time; the largest digital
        metric) and the index of its sample (the first such sample on a tie), which
        ``Sampler.draw(i, i + 1)`` gives the inputs of to rerun it; ``(NaN, -1)``: none."""
        rec = self._outcome(metric)
        if not rec["count"]:
            return math.nan, -1
        return float(rec["max"]), int(rec["argmax"])

    def quantiles(
        self, metric: str, q: Sequence[float] = (0.05, 0.25, 0.5, 0.75, 0.95)
    ) -> dict[float, float]:
        """Quantiles of the finite values of ``metric`` over the valid samples, from the
        sketch: the order statistic of rank ``floor(q (N - 1))`` to within the relative error
        :attr:`StatsSpec.accuracy` (NaN when no sample has a finite value).

        Raises
        ------
        InvalidInputError
            An unknown ``metric``, ``q`` outside [0, 1].
        """
        rec = self._outcome(metric)
        sk = rec["sketch"]
        neg_k, neg_c = (np.asarray(a, dtype=np.int64) for a in sk["neg"])
        pos_k, pos_c = (np.asarray(a, dtype=np.int64) for a in sk["pos"])
        g = self.spec.gamma
        # Ascending values: the negative store from its largest key, zeros, the positive one.
        vals = np.concatenate(
            [-2 * g ** neg_k[::-1] / (g + 1), [0.0], 2 * g ** pos_k.astype(np.float64) / (g + 1)]
        )
        cum = np.cumsum(np.concatenate([neg_c[::-1], [sk["zero"]], pos_c]))
        out = {}
        for p in q:
            p = real("q", p)
            if not 0.0 <= p <= 1.0:
                raise InvalidInputError("q", f"quantiles must be in [0, 1], got {p}")
            total = int(rec["count"])
            if not total:
                out[p] = math.nan
                continue
            rank = math.floor(p * (total - 1))
            out[p] = float(vals[int(np.searchsorted(cum, rank, side="right"))])
        return out

    def _prop(self, k: int, n: int, confidence: float, method: str) -> Proportion:
        if method not in INTERVALS:
            raise InvalidInputError("method", f"must be one of {sorted(INTERVALS)}, got {method!r}")
        lo, hi = INTERVALS[method](k, n, confidence)
        return Proportion(k, n, float(lo), float(hi), confidence, method)

    def basin_fractions(
        self, confidence: float = 0.95, method: str = "wilson"
    ) -> dict[Any, Proportion]:
        """Fraction of valid samples in each basin, among those whose basin is decided (the
        exact engine), with its interval.

        Raises
        ------
        InvalidInputError
            A digital sweep (its runs have no basin).
        """
        from .basin import Basin

        if self.spec.engine != "exact":
            raise InvalidInputError("basin_fractions", "a digital sweep has no basins")
        counts = {} if self.stats is None else {int(k): v for k, v in self.stats["basin"].items()}
        decided = sum(counts.get(int(b), 0) for b in Basin)
        return {b: self._prop(counts.get(int(b), 0), decided, confidence, method) for b in Basin}

    def fraction(
        self,
        metric: str,
        within: float | None = None,
        confidence: float = 0.95,
        method: str = "wilson",
    ) -> Proportion:
        """Fraction of valid samples whose ``metric`` is finite (and at most ``within``, a
        threshold declared up front), with its interval.

        Raises
        ------
        InvalidInputError
            An unknown ``metric``, a ``within`` not declared for it.
        """
        rec = self._outcome(metric)
        if within is None:
            return self._prop(int(rec["count"]), self.n_valid, confidence, method)
        t = real("within", within)
        declared = dict(self.spec.within).get(metric, ())
        if t not in declared:
            raise InvalidInputError(
                "within",
                f"{metric} <= {t} was not declared: a statistics-only sweep counts only the "
                f"thresholds declared up front (within={{{metric!r}: [{t}]}}); declared: "
                f"{list(declared)}",
            )
        k = 0 if self.stats is None else self.stats["within"][metric][declared.index(t)]
        return self._prop(int(k), self.n_valid, confidence, method)

    @property
    def half_widths(self) -> dict[str, float]:
        """With ``until=``, each target's half-width at the stop (:attr:`until_half_widths`);
        otherwise the half-widths of the 95% Wilson intervals of the basin fractions (exact
        engine, by basin name) and of each declared ``fraction(metric, within)``
        (``"metric<=t"``)."""
        if self.until_half_widths is not None:
            return dict(self.until_half_widths)
        out: dict[str, float] = {}
        if self.spec.engine == "exact":
            for b, p in self.basin_fractions(HALF_WIDTH_CONFIDENCE).items():
                out[b.name] = (p.high - p.low) / 2
        for metric, ts in self.spec.within:
            for t in ts:
                p = self.fraction(metric, t, HALF_WIDTH_CONFIDENCE)
                out[f"{metric}<={t:g}"] = (p.high - p.low) / 2
        return out

    def robustness_map(
        self,
        x: str,
        y: str | None = None,
        *,
        metric: str = "settle",
        within: float | None = None,
        bins: int = 20,
        confidence: float = 0.95,
    ) -> Any:
        """The robustness map declared up front as ``(x, y, metric, within, bins)`` (a
        :class:`~cruise_smc.montecarlo.RobustnessMap`, Wilson intervals per bin).

        Raises
        ------
        InvalidInputError
            No such map was declared.
        """
        from .montecarlo import RobustnessMap

        maps = self.spec.maps
        for i, ms in enumerate(maps):  # noqa: B007 (i is the map found)
            if (ms.x, ms.y, ms.metric, ms.within, ms.bins) == (x, y, metric, within, bins):
                break
        else:
            raise InvalidInputError(
                "robustness_map",
                f"the map {(x, y, metric, within, bins)} was not declared: a statistics-only "
                "sweep bins only the maps declared up front (maps=[(x, y, metric, within, "
                f"bins)]); declared: {[(m.x, m.y, m.metric, m.within, m.bins) for m in maps]}",
            )
        xe, ye = ms.edges()
        shape = (bins,) if y is None else (bins, bins)
        if self.stats is None:
            n = np.zeros(shape, np.int64)
            k = np.zeros(shape, np.int64)
        else:
            n = np.asarray(self.stats["maps"][i]["n"], np.int64)
            k = np.asarray(self.stats["maps"][i]["k"], np.int64)
        lo, hi = wilson_interval(k, n, confidence)
        with np.errstate(invalid="ignore", divide="ignore"):
            frac = k / n
        return RobustnessMap(x, xe, y, ye, n, k, np.asarray(frac), lo, hi, metric)

    @property
    def outcomes(self) -> Any:
        """Not available (no rows kept): raises :class:`RowsNotKeptError`."""
        raise _no_rows("outcomes")

    @property
    def inputs(self) -> Any:
        """Not available (no rows kept): raises :class:`RowsNotKeptError`."""
        raise _no_rows("inputs")

    @property
    def completed(self) -> Any:
        """Not available (no rows kept): raises :class:`RowsNotKeptError`."""
        raise _no_rows("completed")

    @property
    def metrics(self) -> Any:
        """Not available (no rows kept): raises :class:`RowsNotKeptError`."""
        raise _no_rows("metrics")

    def times(self, metric: str) -> Any:
        """Not available (no rows kept): raises :class:`RowsNotKeptError`."""
        raise _no_rows("times()")

    def to_pandas(self) -> Any:
        """Not available (no rows kept): raises :class:`RowsNotKeptError`."""
        raise _no_rows("to_pandas()")

    def __repr__(self) -> str:
        return (
            f"SweepStats({self.spec.engine}, {self.n_completed} of {self.sampler.n} samples, "
            f"stopped_by={self.stopped_by!r})"
        )


def check_memory(
    sampler: Any, chunk: int, chunk_bytes: int, memory_budget: Any, in_flight: int = 1
) -> None:
    """Refuse a sweep that holds no rows above the memory budget: ``method="lhs"`` holds its
    whole design (``8 k`` bytes per sample, named by ``n``), every method the temporaries
    (``chunk_bytes`` per sample, named by ``chunk_size``) of the ``in_flight`` chunks it
    holds at once (:data:`cruise_smc.driver.IN_FLIGHT` for the local pipeline of a
    statistics-only sweep, one on Dask and for the conditional estimator)."""
    from . import memory

    n, k = sampler.n, len(sampler.uncertain)
    if sampler.method == "lhs":
        memory.check(
            "n",
            f"the Latin hypercube design (method='lhs') of {n} samples",
            n,
            8 * k,
            memory_budget,
        )
    what = f"a chunk of {chunk} samples"
    if in_flight > 1:
        what = f"the {in_flight} chunks of {chunk} samples in flight"
    memory.check("chunk_size", what, chunk, in_flight * chunk_bytes, memory_budget)


def exact(
    sampler: Any,
    options: Any,
    ask: Request,
    chunk_size: int,
    memory_budget: Any,
    client: Any,
    progress: bool,
) -> SweepStats:
    """:func:`cruise_smc.montecarlo.monte_carlo` with ``rows=False``: its checks (before any
    work), then :func:`run` of its chunk function.

    Raises
    ------
    TypeError, ValueError
        As :meth:`Request.check_stats`, :func:`stats_spec` and :func:`check_memory`;
        ``sensitivity`` (no gradients are kept); bad stopping rules or client.
    """
    from . import precision
    from .batch import output_bytes
    from .montecarlo import Sampler, run_chunk

    ask.check_stats()
    if options.sensitivity:
        raise InvalidInputError("sensitivity", "needs rows=True (no gradients are kept)")
    targets = precision.parse_targets(ask.until)
    within = with_targets(ask.within, targets)
    spec = stats_spec("exact", sampler, within, ask.maps, ask.accuracy)
    k, chunk = len(sampler.uncertain), min(chunk_size, sampler.n)
    in_flight = driver.IN_FLIGHT if client is None else 1
    check_memory(sampler, chunk, 16 * k + output_bytes(), memory_budget, in_flight)
    run_chunk(Sampler(dict(sampler.spec), seed=sampler.seed, n=1, method="random"), options, 0, 1)
    if client is not None:
        from .distributed import check_address, connect

        check_address(client) if isinstance(client, str) else connect(client)
    label = "monte carlo" if progress else None
    return run(
        run_chunk,
        Sampler.draw,
        spec,
        sampler,
        options,
        chunk_size,
        journal=ask.journal,
        client=client,
        progress=label,
        targets=targets,
    )


def run(
    task: Callable[..., dict[str, Any]],
    draw: Callable[[Any, int, int], Any],
    spec: StatsSpec,
    sampler: Any,
    options: Any,
    chunk_size: int,
    *,
    journal: str | Path | None = None,
    client: Any = None,
    progress: str | None = None,
    targets: tuple[Any, ...] = (),
) -> SweepStats:
    """Run a statistics-only sweep of the engine's chunk function ``task`` of the inputs
    ``draw`` gives (:func:`stats_chunks`; checks done by the engine's ``monte_carlo``): each
    chunk reduced where it ran, merged in chunk order,
    journaled to ``journal`` if given (continued from it if it exists). With precision
    ``targets`` (:func:`cruise_smc.precision.parse_targets`, an exact sweep's), the sweep
    stops at the first scheduled look whose statistics meet them all and holds exactly the
    chunks before it (those beyond are dropped, from the journal too).

    Raises
    ------
    InvalidInputError
        A ``journal`` of another sweep, or one that cannot be written (before any work).
    """
    from . import precision

    started = time.perf_counter()
    chunks = driver.plan(sampler.n, chunk_size)
    folder = None if journal is None else Path(journal)
    head = header(sampler, options, spec, chunk_size)
    store = StatsStore(chunks, folder, head, hold=bool(targets))
    looks = precision.Looks(
        targets,
        len(chunks),
        lambda k, level: precision.half_widths(
            target_counts(store.merged_to(k), spec, targets), targets, level
        ),
    )

    stopped_at = driver.run(
        stats_chunks(task, draw, spec),
        sampler,
        options,
        store,
        chunks,
        client=client,
        progress=progress,
        looks=looks.looks,
        check=looks.check,
    )
    done = len(store.finished)
    stats = store.result()
    if stopped_at is not None:
        stopped_by = "until"
    else:
        stopped_by = "n" if done == len(chunks) else "interrupt"
        if targets:  # every look passed, or an interrupt: the targets over what ran
            counts = target_counts(stats, spec, targets)
            looks.seen = precision.half_widths(counts, targets, looks.level)
    return SweepStats(
        sampler,
        options,
        spec,
        stats,
        stopped_by,
        done,
        len(chunks),
        time.perf_counter() - started,
        looks.seen if targets else None,
        looks.level if targets else None,
    )

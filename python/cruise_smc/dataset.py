"""Sweeps streamed to a dataset: one Parquet file per chunk and a manifest, durable as they
finish (``monte_carlo(..., dataset=PATH)`` of the exact and the digital engines).

A dataset is a local folder (a path or a ``file://`` URL) or any URL whose filesystem fsspec
supports (``s3://bucket/sweep``, ``gs://``, ``az://``, ``memory://``, ...; the protocol's
package, such as ``s3fs``, installed; its options passed as ``storage_options=``, which the
Dask workers get with their chunks). It holds:

- ``part-START.parquet``, one per finished chunk (``START``: the chunk's first sample index,
  12 digits, so the files sort in sample order; a chunk cut short by a Ctrl-C is not
  written): the chunk's rows, with the columns,
  labels and dtypes of a partial outcome file of :func:`cruise_smc.sweepconfig.write_outcomes`
  (``sample_index`` first, then the uncertain inputs and the outcomes, ``basin_label`` and
  ``status_label`` categorical next to their codes). The process that ran the chunk writes
  it (:func:`write_chunk`; on Dask the worker, so the folder or URL must be one all workers
  reach). In a local folder it is written atomically: a temporary name in the same folder,
  fsync, rename, fsync of the folder (:func:`cruise_smc._atomic.atomic_write`); at a URL it
  is written with one ``pipe_file`` (one PUT on an object store), and no atomicity is
  claimed.
- ``_manifest.json``: the sweep (engine, spec, seed, method, ``n``, chunk size, options) and
  the chunk -> file map, with each file's rows and SHA-256 digest, and the records of the
  chunks finished since it was last rewritten, written by the driver as each chunk finishes:
  in a local folder appended to ``_manifest.log`` and fsynced, one JSON line each; at a URL
  (object stores cannot append) one small object each, ``_manifest/START.json``. The records
  are folded into the manifest (rewritten, atomically in a local folder) once there are as
  many as it holds: the manifest's bytes written grow linearly with the chunks. A record is
  the commit point: a chunk file without one is not part of the dataset (a resumed sweep
  writes it again, identically); a record whose file is missing or has another digest is
  refused; a last log line torn by a kill is ignored. The leading ``_`` keeps Parquet readers
  from taking them for data. (:mod:`cruise_smc._dataset_files` and
  :mod:`cruise_smc._dataset_store` write and read them.)

The dataset reads as one table with ``pyarrow.dataset.dataset(DIR)`` or
``dask.dataframe.read_parquet(DIR)`` or ``polars.scan_parquet(DIR + "/*.parquet")`` (all
three tested, also at an ``s3://`` URL with the reader's own storage options), or any other
Parquet reader. The result, :class:`DatasetSweep` (exact engine) or
:class:`DigitalDatasetSweep`, answers from the files of the manifest by scanning them in
batches: memory bounded by a batch, never an array of length ``n``.
"""

from __future__ import annotations

import math
import os
from collections.abc import Callable, Iterator, Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Any, TypeVar

import numpy as np
import numpy.typing as npt

from . import memory
from ._dataset_files import (
    ChunkFiles,
    chunk_file,
    dataset_bytes,
    durable_rows,
    open_store,
    read_manifest,
    verify,
    write_chunk,
)
from ._dataset_store import LOG, MANIFEST, RECORDS, Store, locate
from ._proportion import INTERVALS, Proportion, wilson_interval
from ._validate import count, real, show
from .errors import InvalidInputError, InvalidParameterError
from .memory import MemoryBudget

if TYPE_CHECKING:
    import pyarrow as pa
    import pyarrow.dataset as pads

    from .montecarlo import RobustnessMap
__all__ = [
    "LOG",
    "MANIFEST",
    "RECORDS",
    "ChunkFiles",
    "DatasetSweep",
    "DigitalDatasetSweep",
    "check_storage",
    "chunk_file",
    "dataset_bytes",
    "durable_rows",
    "exact_quantiles",
    "open_store",
    "read_dataset",
    "read_manifest",
    "run_sweep",
    "write_chunk",
]

#: Rows per batch when a result scans its dataset.
BATCH_ROWS = 1 << 16
#: Candidates gathered in memory by the exact quantile selection (:meth:`DatasetSweep.quantiles`).
SELECT_ROWS = 1 << 20
_INVALID = 4


def read_dataset(
    path: str | os.PathLike[str],
    memory_budget: MemoryBudget = None,
    storage_options: Mapping[str, Any] | None = None,
) -> DatasetSweep | DigitalDatasetSweep:
    """The sweep result of the dataset ``path`` (a folder, or a URL opened with fsspec and
    ``storage_options``; complete or not), from its manifest, after checking every file it
    lists (exists, size, SHA-256 digest); ``memory_budget`` bounds the tables it returns
    (:meth:`DatasetSweep.to_pandas`, :meth:`DatasetSweep.times`; default as
    :func:`cruise_smc.memory.check`).

    Raises
    ------
    InvalidInputError
        (a ``ValueError``, named ``dataset``) an unknown protocol or one whose package is
        missing, no readable manifest, a listed file missing or changed.
    """
    store = locate(path, storage_options)
    manifest = read_manifest(store)
    verify(store, manifest)
    kind = DatasetSweep if manifest["engine"] == "exact" else DigitalDatasetSweep
    return kind(store, manifest, memory_budget)


# --- results --------------------------------------------------------------------------------


class _NoArrays:
    """A whole-sweep array attribute that a dataset result does not hold."""

    def __set_name__(self, owner: type, name: str) -> None:
        self.name = name

    def __get__(self, obj: Any, owner: type | None = None) -> Any:
        raise AttributeError(
            f"{self.name} is not available in dataset mode: a sweep streamed to a dataset "
            "keeps no arrays of length n; scan the files with .dataset() or .to_pandas(), or "
            "ask the result's methods"
        )


class _Dataset:
    """What the results of both engines share: the store, its manifest, the scan."""

    def __init__(
        self, store: Store, manifest: dict[str, Any], memory_budget: MemoryBudget = None
    ) -> None:
        self.store = store
        #: The dataset: its folder (a ``Path``), or its URL (a ``str``).
        self.root = store.root
        self.manifest = manifest
        self.memory_budget = memory_budget

    completed = _NoArrays()
    inputs = _NoArrays()
    valid = _NoArrays()

    def _entries(self) -> list[dict[str, Any]]:
        """The manifest's chunk records of the result: all of them, or, when precision targets
        stopped the sweep, those before the stopping look (the folder may hold chunks beyond
        it from an earlier call: they stay there, out of the result)."""
        chunks = list(self.manifest["chunks"].values())
        until = self.manifest.get("until")
        if until is None:
            return chunks
        return [e for e in chunks if int(e["start"]) < int(until["stop"])]

    @property
    def n(self) -> int:
        """Samples of the whole sweep."""
        return int(self.manifest["n"])

    @property
    def n_completed(self) -> int:
        """Samples computed (the rows of the dataset)."""
        return sum(int(e["rows_completed"]) for e in self._entries())

    @property
    def interrupted(self) -> bool:
        """Whether the sweep was stopped (Ctrl-C, SIGTERM, a kill) before its samples ran
        (not by its precision targets)."""
        return self.stopped_by == "interrupt"

    @property
    def stopped_by(self) -> str:
        """What ended the sweep: ``"n"`` (every sample ran), ``"until"`` (its precision
        targets were met at a scheduled look: the dataset holds exactly the chunks before
        it) or ``"interrupt"``."""
        if "until" in self.manifest:
            return "until"
        return "interrupt" if self.n_completed < self.n else "n"

    @property
    def half_widths(self) -> dict[str, float]:
        """Each precision target's half-width at the stop, at the level
        :attr:`until_confidence` (empty without targets)."""
        return dict(self.manifest.get("until", {}).get("half_widths", {}))

    @property
    def until_confidence(self) -> float | None:
        """The level of each look's intervals (``None`` without targets)."""
        until = self.manifest.get("until")
        return None if until is None else float(until["confidence"])

    def _html(self, title: str, rows: list[tuple[str, str]]) -> str:
        from . import _html

        files = f"{len(self._entries())} chunk files in {self.root}"
        return _html.sweep(
            title, self.n_completed, self.n, self.stopped_by, [("dataset", files), *rows], math.nan
        )

    @property
    def uncertain(self) -> tuple[str, ...]:
        """The names of the uncertain inputs (the input columns)."""
        return tuple(self.manifest["uncertain"])

    def _names(self) -> list[str]:
        entries = sorted(self._entries(), key=lambda e: int(e["start"]))
        return [e["file"] for e in entries]

    @property
    def files(self) -> list[Path] | list[str]:
        """The chunk files of the dataset, in sample order: paths in a local folder, URLs
        (``str``) at a URL."""
        return [self.store.file(name) for name in self._names()]  # type: ignore[return-value]

    def dataset(self) -> pads.Dataset:
        """The manifest's files as one ``pyarrow.dataset.Dataset`` (rows in sample order; at a
        URL, read through its fsspec filesystem)."""
        return self.store.dataset(self._names())

    def _batches(self, columns: list[str]) -> Iterator[dict[str, np.ndarray]]:
        """The columns of every row, a batch at a time, as numpy arrays (one file open at a
        time, in sample order)."""
        import pyarrow.parquet as pq

        columns = list(dict.fromkeys(columns))
        for name in self._names():
            with self.store.open(name) as raw, pq.ParquetFile(raw) as f:
                for batch in f.iter_batches(batch_size=BATCH_ROWS, columns=columns):
                    yield {c: batch.column(c).to_numpy(zero_copy_only=False) for c in columns}

    def _row_bytes(self) -> int:
        import pyarrow as pa

        if not self._entries():
            return 1
        schema = self.dataset().schema
        total = 0
        for t in schema.types:
            total += t.index_type.bit_width // 8 if pa.types.is_dictionary(t) else t.bit_width // 8
        return max(total, 1)

    def to_pandas(self) -> pa.Table:
        """Every row of the dataset (the columns of a partial outcome file, ``sample_index``
        first), in sample order, as a ``pyarrow.Table`` (``.to_pandas()`` of it is the
        DataFrame).

        Raises
        ------
        MemoryBudgetError
            The table is above the memory budget (named with the bytes it needs).
        """
        rows = self.n_completed
        memory.check(
            "to_pandas", f"a table of {rows} rows", rows, self._row_bytes(), self.memory_budget
        )
        return self.dataset().to_table()

    def _repr(self, kind: str) -> str:
        return (
            f"{kind}({str(self.root)!r}, {self.n_completed}/{self.n} samples, "
            f"{len(self._entries())} chunk files)"
        )


def _lerp(a: float, b: float, t: float) -> float:
    """numpy's linear interpolation of a quantile between the order statistics ``a, b``."""
    diff = np.float64(b) - np.float64(a)
    if t >= 0.5:
        return float(np.float64(b) - diff * (1 - np.float64(t)))
    return float(np.float64(a) + diff * np.float64(t))


def _keys(v: npt.NDArray[np.float64]) -> npt.NDArray[np.uint64]:
    """Unsigned keys that sort as the float64 values ``v`` do."""
    u = np.ascontiguousarray(v, dtype=np.float64).view(np.uint64)
    sign = np.uint64(1 << 63)
    return np.where(u & sign, ~u, u | sign)


def _value(key: int) -> float:
    sign = 1 << 63
    u = (key ^ sign) if key & sign else (~key & ((1 << 64) - 1))
    return float(np.array([u], dtype=np.uint64).view(np.float64)[0])


def exact_quantiles(
    values: Callable[[], Iterator[npt.NDArray[np.float64]]], q: npt.NDArray[np.float64]
) -> npt.NDArray[np.float64]:
    """``np.quantile(v, q)`` (linear) of the values that ``values()`` yields batch by batch,
    without holding them: each pass over the values histograms the next 16 bits of the order
    statistics sought, until at most :data:`SELECT_ROWS` candidates are left, which are
    gathered and sorted. All NaN when there are no values."""
    m = sum(int(v.size) for v in values())
    if m == 0:
        return np.full(q.shape, np.nan)
    virtual = (m - 1) * q.reshape(-1)
    prev = np.floor(virtual)
    gamma = virtual - prev
    lo = np.clip(prev.astype(np.int64), 0, m - 1)
    hi = np.clip(lo + 1, 0, m - 1)
    above = virtual >= m - 1
    lo[above] = hi[above] = m - 1
    ranks = sorted({int(r) for r in (*lo, *hi)})
    # Per rank: the known leading bits of its key, how many, its rank among the candidates
    # that share them, and how many candidates there are.
    state = {r: [0, 0, r, m] for r in ranks}
    found: dict[int, float] = {}
    while True:
        todo = [r for r in ranks if r not in found and state[r][3] > SELECT_ROWS]
        if not todo:
            break
        hists = {r: np.zeros(1 << 16, dtype=np.int64) for r in todo}
        for v in values():
            key = _keys(v)
            for r in todo:
                prefix, bits = state[r][0], state[r][1]
                sel = key if bits == 0 else key[(key >> np.uint64(64 - bits)) == np.uint64(prefix)]
                digit = (sel >> np.uint64(48 - bits)) & np.uint64(0xFFFF)
                hists[r] += np.bincount(digit.astype(np.int64), minlength=1 << 16)
        for r in todo:
            cum = np.cumsum(hists[r])
            d = int(np.searchsorted(cum, state[r][2], side="right"))
            below = int(cum[d - 1]) if d else 0
            state[r] = [
                (state[r][0] << 16) | d,
                state[r][1] + 16,
                state[r][2] - below,
                int(hists[r][d]),
            ]
            if state[r][1] == 64:
                found[r] = _value(state[r][0])
    left = [r for r in ranks if r not in found]
    if left:
        groups: dict[tuple[int, int], list[npt.NDArray[np.uint64]]] = {
            (state[r][0], state[r][1]): [] for r in left
        }
        for v in values():
            key = _keys(v)
            for prefix, bits in groups:
                hit = key if bits == 0 else key[(key >> np.uint64(64 - bits)) == np.uint64(prefix)]
                groups[(prefix, bits)].append(hit)
        for r in left:
            cand = np.sort(np.concatenate(groups[(state[r][0], state[r][1])]))
            found[r] = _value(int(cand[state[r][2]]))
    out = [
        _lerp(found[int(a)], found[int(b)], float(t)) for a, b, t in zip(lo, hi, gamma, strict=True)
    ]
    return np.asarray(out, dtype=np.float64).reshape(q.shape)


#: The outcome column of each metric of an exact sweep.
_TIMES = {
    "cruise": "time_to_cruise",
    "settle": "settle_time",
    "arrive": "arrival_time",
    "slide": "cruise_duration",
}


class DatasetSweep(_Dataset):
    """The result of an exact sweep streamed to a dataset (``monte_carlo(..., dataset=)``):
    the questions of :class:`~cruise_smc.montecarlo.SweepResult`, answered by scanning the
    files of the manifest in batches (bounded memory; the same numbers as the in-memory
    result, exactly). ``outcomes``, ``inputs``, ``completed`` and ``valid`` (arrays of length
    ``n``) are not available: reading them raises ``AttributeError`` saying why."""

    outcomes = _NoArrays()

    def __repr__(self) -> str:
        return self._repr("DatasetSweep")

    def _repr_html_(self) -> str:
        """The result in a notebook: samples done of the maximum, what stopped it, the folder,
        the basin fractions with their 95% intervals (scanned from the files)."""
        rows = [(b.name, str(p)) for b, p in self.basin_fractions().items()]
        return self._html("Monte Carlo sweep to a dataset", rows)

    def _valid_batches(self, columns: list[str]) -> Iterator[dict[str, np.ndarray]]:
        """The columns of the valid rows (status not INVALID), a batch at a time."""
        for b in self._batches([*columns, "status"]):
            ok = b["status"] != _INVALID
            yield {c: b[c][ok] for c in columns}

    @property
    def n_valid(self) -> int:
        """Completed samples with valid parameters."""
        return sum(int(b["status"].size) for b in self._valid_batches(["status"]))

    def _proportion(self, k: int, n: int, confidence: float, method: str) -> Proportion:
        if method not in INTERVALS:
            raise ValueError(f"method must be one of {sorted(INTERVALS)}, got {method!r}")
        lo, hi = INTERVALS[method](k, n, confidence)
        return Proportion(k, n, float(lo), float(hi), confidence, method)

    def basin_fractions(
        self, confidence: float = 0.95, method: str = "wilson"
    ) -> dict[Any, Proportion]:
        """Fraction of valid samples in each basin, among those whose basin is decided."""
        from .basin import UNDECIDED, Basin

        counts = np.zeros(256, dtype=np.int64)
        for b in self._valid_batches(["basin"]):
            counts += np.bincount(b["basin"].astype(np.int64), minlength=256)
        decided = int(counts.sum() - counts[UNDECIDED])
        return {
            basin: self._proportion(int(counts[int(basin)]), decided, confidence, method)
            for basin in Basin
        }

    def _success(
        self, metric: str, within: float | None
    ) -> Callable[[npt.NDArray[np.float64]], npt.NDArray[np.bool_]]:
        col = {"cruise": "time_to_cruise", "settle": "settle_time", "arrive": "arrival_time"}
        if metric not in col:
            raise ValueError(f"metric must be 'cruise', 'settle' or 'arrive', got {metric!r}")
        limit = None if within is None else real("within", within)

        def ok(v: npt.NDArray[np.float64]) -> npt.NDArray[np.bool_]:
            good: npt.NDArray[np.bool_] = np.isfinite(v)
            if limit is not None:
                good &= v <= limit
            return good

        return ok

    def fraction(
        self,
        metric: str,
        within: float | None = None,
        confidence: float = 0.95,
        method: str = "wilson",
    ) -> Proportion:
        """Fraction of valid samples that succeed by ``metric`` (as
        :meth:`cruise_smc.montecarlo.SweepResult.fraction`)."""
        ok = self._success(metric, within)
        column = {"cruise": "time_to_cruise", "settle": "settle_time", "arrive": "arrival_time"}
        k = n = 0
        for b in self._valid_batches([column[metric]]):
            v = b[column[metric]]
            k += int(np.count_nonzero(ok(v)))
            n += int(v.size)
        return self._proportion(k, n, confidence, method)

    def _times(self, metric: str) -> Callable[[], Iterator[npt.NDArray[np.float64]]]:
        if metric not in _TIMES:
            raise ValueError(
                f"metric must be 'cruise', 'settle', 'arrive' or 'slide', got {metric!r}"
            )
        col = _TIMES[metric]

        def values() -> Iterator[npt.NDArray[np.float64]]:
            for b in self._valid_batches([col]):
                v = b[col]
                yield v[np.isfinite(v)]

        return values

    def times(self, metric: str) -> pa.Table:
        """The finite outcome times of ``metric`` (``cruise``, ``settle``, ``arrive``,
        ``slide``) over valid samples, in sample order: a ``pyarrow.Table`` of one column
        named ``metric``.

        Raises
        ------
        MemoryBudgetError
            The column is above the memory budget.
        """
        import pyarrow as pa

        values = self._times(metric)
        rows = self.n_completed
        memory.check("times", f"{rows} {metric} times", rows, 8, self.memory_budget)
        parts = list(values())
        return pa.table({metric: np.concatenate(parts) if parts else np.zeros(0)})

    def quantiles(
        self, metric: str, q: tuple[float, ...] = (0.05, 0.25, 0.5, 0.75, 0.95)
    ) -> dict[float, float]:
        """Quantiles (s) of the finite outcome times of ``metric``, exactly those of
        ``np.quantile`` over them (an out-of-core selection, :func:`exact_quantiles`); NaN
        when no sample has that outcome."""
        out = exact_quantiles(self._times(metric), np.asarray(q, dtype=np.float64))
        return dict(zip(q, (float(x) for x in out), strict=True))

    def invalid_reasons(self) -> dict[str, int]:
        """As :meth:`cruise_smc.montecarlo.SweepResult.invalid_reasons`."""
        from .montecarlo import INVALID_RULES, broken_rules

        names = ("x1", "x2", "b", "alpha", "beta", "d", "target")
        drawn = [k for k in names if k in self.uncertain]
        counts = dict.fromkeys((*INVALID_RULES, "other"), 0)
        for batch in self._batches([*drawn, "status"]):
            bad_rows = batch["status"] == _INVALID
            c = {
                k: batch[k][bad_rows] if k in drawn else np.float64(self.manifest["constants"][k])
                for k in names
            }
            broken = broken_rules(c)
            left = np.ones(int(np.count_nonzero(bad_rows)), dtype=bool)
            for rule, bad in zip(INVALID_RULES, broken, strict=True):
                hit = left & bad
                counts[rule] += int(np.count_nonzero(hit))
                left &= ~hit
            counts["other"] += int(np.count_nonzero(left))
        return {rule: k for rule, k in counts.items() if k}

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
        """As :meth:`cruise_smc.montecarlo.SweepResult.robustness_map` (two scans: the
        range of the inputs, then the bins)."""
        from .montecarlo import RobustnessMap

        for name in (x, y):
            if name is not None and name not in self.uncertain:
                raise ValueError(
                    f"{name!r} is not an uncertain input of this sweep: {sorted(self.uncertain)}"
                )
        if count("bins", bins) < 1:
            raise ValueError("bins must be >= 1")
        memory.check_map(bins, y is not None)
        ok = self._success(metric, within)
        col = {"cruise": "time_to_cruise", "settle": "settle_time", "arrive": "arrival_time"}
        names = [x] if y is None else [x, y]
        lo = dict.fromkeys(names, math.inf)
        hi = dict.fromkeys(names, -math.inf)
        for b in self._valid_batches(names):
            for name in names:
                if b[name].size:
                    lo[name] = min(lo[name], float(b[name].min()))
                    hi[name] = max(hi[name], float(b[name].max()))

        def edges(name: str) -> npt.NDArray[np.float64]:
            if lo[name] <= hi[name]:
                return np.linspace(lo[name], hi[name], bins + 1)
            return np.linspace(0.0, 1.0, bins + 1)

        xe = edges(x)
        ye = None if y is None else edges(y)
        shape = (bins,) if y is None else (bins, bins)
        n = np.zeros(shape, dtype=np.int64)
        k = np.zeros(shape, dtype=np.int64)
        for b in self._valid_batches([*names, col[metric]]):
            good = ok(b[col[metric]])
            if y is None:
                n += np.histogram(b[x], xe)[0]
                k += np.histogram(b[x][good], xe)[0]
            else:
                assert ye is not None
                n += np.histogram2d(b[y], b[x], (ye, xe))[0].astype(np.int64)
                k += np.histogram2d(b[y][good], b[x][good], (ye, xe))[0].astype(np.int64)
        low, high = wilson_interval(k, n, confidence)
        with np.errstate(invalid="ignore", divide="ignore"):
            frac = k / n
        return RobustnessMap(x, xe, y, ye, n, k, np.asarray(frac), low, high, metric)


class DigitalDatasetSweep(_Dataset):
    """The result of a digital sweep streamed to a dataset
    (``cruise_smc.digital.monte_carlo(..., dataset=)``): the questions of
    :class:`~cruise_smc.digital.DigitalSweep`, answered by scanning the dataset's files.
    ``inputs``, ``metrics``, ``status``, ``completed`` and ``valid`` (arrays of length
    ``n``) are not available: reading them raises ``AttributeError`` saying why."""

    metrics = _NoArrays()
    status = _NoArrays()

    def __repr__(self) -> str:
        return self._repr("DigitalDatasetSweep")

    def _repr_html_(self) -> str:
        """The result in a notebook: rows done of the maximum, what stopped it, the folder,
        the 5%, 50% and 95% quantiles of the main metrics (scanned from the files)."""
        rows = [("valid rows", f"{self.n_valid:,}")]
        for metric in ("position_bound", "velocity_bound", "switching_frequency"):
            q = self.quantiles(metric)
            rows.append((metric, f"5% {q[0]:.4g}, 50% {q[1]:.4g}, 95% {q[2]:.4g}"))
        return self._html("Digital sweep to a dataset", rows)

    @property
    def n_valid(self) -> int:
        """Rows that ran with valid inputs (status 0)."""
        return sum(int(np.count_nonzero(b["status"] == 0)) for b in self._batches(["status"]))

    def quantiles(self, metric: str, q: Any = (0.05, 0.5, 0.95)) -> npt.NDArray[np.float64]:
        """As :meth:`cruise_smc.digital.DigitalSweep.quantiles`, exactly (an out-of-core
        selection, :func:`exact_quantiles`)."""
        from .digital import METRIC_NAMES

        if metric not in METRIC_NAMES:
            raise ValueError(f"metric must be one of {METRIC_NAMES}, got {metric!r}")
        qa = np.asarray(q, dtype=np.float64)
        if not np.all((qa >= 0.0) & (qa <= 1.0)):
            raise ValueError(f"q must lie in [0, 1], got {show(q)}")

        def values() -> Iterator[npt.NDArray[np.float64]]:
            for b in self._batches([metric, "status"]):
                v = b[metric][b["status"] == 0]
                yield v[~np.isnan(v)]

        return exact_quantiles(values, qa)


# --- the sweep ------------------------------------------------------------------------------

#: The result class of a sweep streamed to a dataset.
R = TypeVar("R", DatasetSweep, DigitalDatasetSweep)


def check_mode(resume: Any, sensitivity: bool = False) -> None:
    """Refuse what a sweep streamed to a dataset cannot do, before any work.

    Raises
    ------
    InvalidInputError
        ``resume=`` (a dataset continues from its folder) or ``sensitivity=True`` (a dataset
        holds the columns of an outcome file, which have no gradients).
    """
    if resume is not None:
        raise InvalidInputError(
            "resume",
            "a sweep streamed to a dataset continues from its folder: pass the same dataset= "
            "again, without resume=",
        )
    if sensitivity:
        raise InvalidInputError(
            "sensitivity",
            "a dataset holds the columns of an outcome file, without gradients: run a "
            "sensitivity sweep in memory",
        )


def check_storage(dataset: Any, storage_options: Any) -> Store | None:
    """The store of ``dataset`` with its ``storage_options``
    (:func:`cruise_smc._dataset_store.locate`; ``None`` without a dataset), nothing read or
    written yet: refuses, before any work, ``storage_options`` without a ``dataset`` URL, and a
    URL whose protocol fsspec does not know or whose package is missing.

    Raises
    ------
    InvalidParameterError
        ``storage_options`` without ``dataset``, not a mapping, or for a local folder.
    InvalidInputError
        (named ``dataset``) an unknown protocol, or one whose package is not installed.
    """
    if dataset is None:
        if storage_options is not None:
            raise InvalidParameterError(
                "storage_options", "are the options of a dataset= URL: give dataset= too"
            )
        return None
    return locate(dataset, storage_options)


def run_sweep(
    kind: type[R],
    task: Callable[[Any, Any, int, int], dict[str, Any]],
    sampler: Any,
    options: Any,
    path: str | os.PathLike[str] | Store,
    chunk_size: int,
    client: Any = None,
    progress: str | None = None,
    memory_budget: MemoryBudget = None,
    *,
    resume: Any = None,
    sensitivity: bool = False,
    targets: tuple[Any, ...] = (),
    storage_options: Mapping[str, Any] | None = None,
) -> R:
    """Run the sweep of ``task`` (an engine's chunk function) into the dataset ``path`` (a
    folder, a URL opened with fsspec and ``storage_options``, or the store of either,
    :func:`check_storage`; :func:`open_store`: created, or continued when it holds the same
    sweep): each
    chunk not yet in the manifest runs here or on the Dask ``client``, where it runs its
    chunk file is written, and the manifest records it. Returns the dataset's result, a
    ``kind`` (:class:`DatasetSweep` or :class:`DigitalDatasetSweep`, the engine's), also
    after a Ctrl-C (then ``interrupted``); ``progress`` labels the progress bar (``None``:
    none); ``resume`` and ``sensitivity`` are refused (:func:`check_mode`). With precision
    ``targets`` (:mod:`cruise_smc.precision`) the sweep stops at the first scheduled look
    that meets them all (no chunk beyond it runs) and the manifest records the stop
    (``"until"``: the look, the first sample beyond it, the half-widths, their level); the
    result holds exactly the chunks before it. Chunks beyond it that an earlier call made
    stay in the folder and the manifest, out of the result: a stop never deletes finished
    work, and a later call without targets uses them.

    Raises
    ------
    InvalidInputError
        ``resume`` or ``sensitivity`` given, or the folder refused (see :func:`open_store`),
        before any work.
    OSError
        A chunk file or the manifest cannot be written (a full disk): the message says how
        many samples are durable and that the chunks in flight were lost; running the same
        sweep again continues from the durable chunks.
    """
    import functools

    from . import driver, precision

    check_mode(resume, sensitivity)
    engine = "exact" if kind is DatasetSweep else "digital"
    store = open_store(path, engine, sampler, options, chunk_size, storage_options)
    if store.manifest.pop("until", None) is not None:  # continued: not stopped (yet)
        store.write()
    write = functools.partial(write_chunk, task, store.store, targets=targets)
    chunks = driver.plan(sampler.n, chunk_size)
    looks = precision.Looks(
        targets,
        len(chunks),
        lambda k, level: precision.half_widths(store.counts(chunks[:k], targets), targets, level),
    )

    try:
        stopped_at = driver.run(
            write,
            sampler,
            options,
            store,
            chunks,
            client=client,
            progress=progress,
            looks=looks.looks,
            check=looks.check,
        )
        if stopped_at is not None:
            store.manifest["until"] = {
                "look": stopped_at,
                "stop": chunks[stopped_at - 1][1],
                "half_widths": looks.seen,
                "confidence": looks.level,
            }
        else:
            store.manifest.pop("until", None)
        store.write()
    except OSError as exc:
        done = kind(store.store, store.manifest)
        raise OSError(
            exc.errno,
            f"writing the dataset {store.root} failed ({exc}); the {done.n_completed} of "
            f"{done.n} samples of its {len(store.manifest['chunks'])} finished chunks are "
            "durable there, the chunks in flight were lost; run the same sweep again to "
            "continue",
        ) from exc
    return kind(store.store, store.manifest, memory_budget)

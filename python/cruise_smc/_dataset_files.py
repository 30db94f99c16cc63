"""The files of a dataset (:mod:`cruise_smc.dataset`): the chunk files, written by the
process that ran the chunk, and the manifest with its chunk records, written by the driver,
in a local folder or at a URL (:mod:`cruise_smc._dataset_store` writes and reads them)."""

from __future__ import annotations

import dataclasses
import hashlib
import json
import os
import re
from collections.abc import Callable
from typing import TYPE_CHECKING, Any

import numpy as np
import numpy.typing as npt

from ._dataset_store import MANIFEST, FsspecStore, LocalStore, Store, locate
from .errors import InvalidInputError

if TYPE_CHECKING:
    import pyarrow as pa

#: Records the log holds at least before it is folded into the manifest.
FOLD_RECORDS = 64
#: The manifest's format tag.
FORMAT = "cruise_smc dataset 1"
_NOT_RUN = 255


def chunk_file(start: int) -> str:
    """The file name of the chunk that starts at sample ``start``."""
    return f"part-{start:012d}.parquet"


def _labels(name: str, codes: npt.NDArray[np.uint8]) -> pa.Array:
    """The categorical labels of a coded column, as ``write_outcomes`` writes them to
    Parquet (every label a category, in code order, int8 indices)."""
    import pyarrow as pa

    from .sweepconfig import CODE_LABELS

    table = CODE_LABELS[name]
    index = np.full(256, -1, dtype=np.int64)
    index[list(table)] = np.arange(len(table))
    cat = index[codes]
    if np.any(cat < 0):
        raise ValueError(f"{name}: the codes {sorted(set(codes[cat < 0]))} have no label")
    return pa.DictionaryArray.from_arrays(
        pa.array(cat.astype(np.int8)), pa.array(list(table.values()))
    )


def chunk_table(part: dict[str, Any], start: int) -> pa.Table:
    """The completed rows of one chunk's columns ``part`` (a chunk function's result; rows
    with status "not run" left out) as the table of its Parquet file."""
    import pyarrow as pa

    from .sweepconfig import CODE_LABELS, LABEL_SUFFIX, SAMPLE_COLUMN

    status = np.asarray(part["status"])
    keep = status != _NOT_RUN
    inputs = [k for k in part if k.startswith("in_")]
    exact = "basin" in part
    # The column order of the engine's to_pandas(): the exact one puts the inputs first in
    # reverse order, the digital one in draw order.
    names = [k[3:] for k in (reversed(inputs) if exact else inputs)]
    outcomes = [k for k in part if not k.startswith("in_") and not k.startswith("gradient")]
    cols: dict[str, Any] = {SAMPLE_COLUMN: np.flatnonzero(keep).astype(np.int64) + start}
    # NaN as null, as pandas writes a float column to Parquet (read back, it is NaN again).
    for name in names:
        cols[name] = pa.array(np.asarray(part[f"in_{name}"])[keep], from_pandas=True)
    for name in outcomes:
        values = np.ascontiguousarray(np.asarray(part[name])[keep])
        cols[name] = pa.array(values, from_pandas=True)
        if name in CODE_LABELS:
            cols[name + LABEL_SUFFIX] = _labels(name, values)
    return pa.table(cols)


def write_chunk(
    task: Callable[[Any, Any, int, int], dict[str, Any]],
    store: Store,
    sampler: Any,
    options: Any,
    start: int,
    stop: int,
    *,
    targets: tuple[Any, ...] = (),
) -> dict[str, Any]:
    """Run the chunk ``task(sampler, options, start, stop)`` and write its rows to the file
    ``part-START.parquet`` of the dataset ``store`` (atomically in a local folder); return
    only its record (``file``, ``start``, ``stop``, ``rows_completed``, ``bytes``, ``sha256``,
    and with precision ``targets`` their ``counts``,
    :func:`cruise_smc.precision.target_counts`). A chunk cut short by a Ctrl-C is not written
    (``file`` is ``None``): a dataset holds whole chunks only, and a chunk file, once
    recorded, is never written again. A module-level function, so that
    ``functools.partial(write_chunk, task, store)`` is a chunk function that runs on a Dask
    worker (the store pickled as its URL and storage options) and sends back a few bytes."""
    from .precision import target_counts

    part = task(sampler, options, start, stop)
    table = chunk_table(part, start)
    record: dict[str, Any] = {
        "file": None,
        "start": start,
        "stop": stop,
        "rows_completed": table.num_rows,
        "bytes": 0,
        "sha256": None,
    }
    if table.num_rows < stop - start:
        return record
    name = chunk_file(start)
    size, digest = store.write_parquet(name, table)
    record.update(file=name, bytes=size, sha256=digest)
    if targets:
        record["counts"] = target_counts(part, targets)
    return record


# --- the manifest ---------------------------------------------------------------------------


def _stable_repr(value: Any) -> str:
    """``repr`` without memory addresses (a scipy frozen distribution's repr has one)."""
    return re.sub(r" at 0x[0-9a-fA-F]+", "", repr(value))


def describe(engine: str, sampler: Any, options: Any, chunk_size: int) -> dict[str, Any]:
    """What identifies a sweep in its manifest (everything a resumed sweep must share): the
    engine, spec, a digest of its first draws (so that two distributions of one repr are
    told apart), seed, method, ``n``, chunk size and options (``threads`` left out: results
    do not depend on it)."""
    first = sampler.draw(0, min(sampler.n, 64))
    h = hashlib.sha256()
    for name in sampler.names:
        h.update(name.encode())
        h.update(np.ascontiguousarray(first[name], dtype=np.float64).tobytes())
    spec = {k: _stable_repr(sampler.spec[k]) for k in sorted(sampler.spec)}
    constants = {
        k: float(sampler.spec.get(k, 0.0)) for k in sampler.names if k not in sampler.uncertain
    }
    return {
        "engine": engine,
        "n": sampler.n,
        "seed": sampler.seed,
        "method": sampler.method,
        "chunk_size": chunk_size,
        "spec": spec,
        "draws": h.hexdigest(),
        "options": _stable_repr(dataclasses.replace(options, threads=None)),
        "uncertain": list(sampler.uncertain),
        "constants": constants,
    }


#: The keys of :func:`describe` a resumed sweep must match, with how the error names them.
_IDENTITY = (
    ("engine", "engine"),
    ("n", "n"),
    ("seed", "seed"),
    ("method", "method"),
    ("chunk_size", "chunk size"),
    ("spec", "inputs (spec)"),
    ("draws", "drawn inputs (spec)"),
    ("options", "options"),
)


def _as_store(path: str | os.PathLike[str] | Store, storage_options: Any = None) -> Store:
    if isinstance(path, (LocalStore, FsspecStore)):
        return path
    return locate(path, storage_options)


def read_manifest(
    path: str | os.PathLike[str] | Store, storage_options: Any = None
) -> dict[str, Any]:
    """The manifest of the dataset ``path`` (a folder, a URL with its ``storage_options``, or
    a store of :mod:`cruise_smc._dataset_store`): ``_manifest.json`` with the chunk records
    written since applied in chunk order (the log ``_manifest.log`` of a local folder, whose
    last line torn by a kill is ignored; the objects under ``_manifest/`` at a URL).

    Raises
    ------
    InvalidInputError
        (named ``dataset``) no readable manifest, or a record that is not one.
    """
    store = _as_store(path, storage_options)
    where = store.where(MANIFEST)
    try:
        data = json.loads(store.read_text(MANIFEST))
    except FileNotFoundError:
        raise InvalidInputError("dataset", f"{where} cannot be read (no such file)") from None
    except Exception as exc:  # OSError, bad JSON, or a remote backend's own error
        msg = " ".join(str(exc).split())
        raise InvalidInputError("dataset", f"{where} cannot be read ({msg})") from None
    if not isinstance(data, dict) or data.get("format") != FORMAT:
        raise InvalidInputError("dataset", f"{where} is not a {FORMAT!r} manifest")
    for i, op in enumerate(store.records()):
        if not isinstance(op, dict) or not isinstance(op.get("put"), dict):
            raise InvalidInputError(
                "dataset", f"{where}: chunk record {i + 1} is not one: the dataset is damaged"
            )
        data["chunks"][str(op["put"]["start"])] = op["put"]
    return data


def verify(path: str | os.PathLike[str] | Store, manifest: dict[str, Any]) -> None:
    """Every file the manifest lists exists with its size and digest.

    Raises
    ------
    InvalidInputError
        (named ``dataset``) a listed file missing, or with another size or digest.
    """
    store = _as_store(path)
    for entry in manifest["chunks"].values():
        problem = store.check(entry["file"], int(entry["bytes"]), entry["sha256"])
        if problem == "missing":
            raise InvalidInputError(
                "dataset",
                f"{store.where(entry['file'])}, listed in {store.where(MANIFEST)}, is missing: "
                "the dataset is damaged (remove the folder to start the sweep over)",
            )
        if problem is not None:
            raise InvalidInputError(
                "dataset",
                f"{store.where(entry['file'])} does not have the size and SHA-256 digest "
                f"{store.where(MANIFEST)} lists for it: the dataset is damaged (remove the "
                "folder to start the sweep over)",
            )


class ChunkFiles:
    """The store of a sweep streamed to a dataset (a :class:`~cruise_smc.driver.ChunkStore`):
    the manifest's chunk map. Each chunk's record (its file was written by
    :func:`write_chunk`) is made durable before the chunk counts as done: appended to the
    log ``_manifest.log`` and fsynced in a local folder, written as its own object under
    ``_manifest/`` at a URL. The records are folded into ``_manifest.json`` (rewritten, then
    the log or the record objects removed) once there are as many as the manifest holds, so
    the bytes written for the manifest grow linearly with the chunks, not quadratically.
    Replaying records over the manifest they were folded into gives that manifest again (a
    record sets one chunk), so a kill at any point leaves a readable dataset that lost at
    most the chunks in flight."""

    def __init__(self, store: Store, manifest: dict[str, Any]) -> None:
        self.store = store
        self.root = store.root
        self.manifest = manifest
        self.logged = 0  # records written since the manifest was last written

    def done(self, start: int, stop: int) -> int:
        entry = self.manifest["chunks"].get(str(start))
        return int(entry["rows_completed"]) if entry and entry["stop"] == stop else 0

    def put(self, start: int, stop: int, part: dict[str, Any]) -> bool:
        """Record the chunk's file durably, then count it (a record that cannot be written
        leaves the chunk out of what is said to be durable); fold the records if many."""
        if part["file"] is not None:
            op = {"put": part}
            self.store.write_record(int(part["start"]), json.dumps(op, separators=(",", ":")))
            self.manifest["chunks"][str(start)] = part
            self.logged += 1
            if self.logged > max(FOLD_RECORDS, len(self.manifest["chunks"])):
                self.write()
        return bool(part["rows_completed"] == stop - start)

    def discard(self, start: int, stop: int) -> None:
        """Keep the chunk at ``start`` (beyond the look a sweep with precision targets stopped
        at, made by an earlier call) in the manifest and in the store: the stop recorded in
        the manifest (``"until"``) leaves it out of the result, and a later call without
        targets uses it."""

    def counts(self, chunks: list[tuple[int, int]], targets: tuple[Any, ...]) -> dict[str, Any]:
        """The precision ``targets``' ``(successes, trials)`` over the ``chunks`` (all in the
        manifest): from each chunk's record, or, for a chunk written by a sweep with other
        targets, from its file."""
        from .precision import add_counts, target_counts
        from .sweepconfig import SAMPLE_COLUMN

        total: dict[str, tuple[int, int]] = {}
        for s, _ in chunks:
            entry = self.manifest["chunks"][str(s)]
            have = entry.get("counts", {})
            if not all(t.key in have for t in targets):
                import pyarrow.parquet as pq

                with self.store.open(entry["file"]) as f:
                    table = pq.read_table(f).drop_columns([SAMPLE_COLUMN])
                cols = {
                    c: table.column(c).to_numpy(zero_copy_only=False) for c in table.column_names
                }
                have = target_counts(cols, targets)
            add_counts(total, {t.key: have[t.key] for t in targets})
        return total

    def write(self) -> None:
        """Rewrite the manifest with every record (atomically in a local folder), then remove
        the records it folds in."""
        self.store.write_manifest(json.dumps(self.manifest, separators=(",", ":")))
        self.logged = 0


def open_store(
    path: str | os.PathLike[str] | Store,
    engine: str,
    sampler: Any,
    options: Any,
    chunk_size: int,
    storage_options: Any = None,
) -> ChunkFiles:
    """The dataset ``path`` (a folder, or a URL opened with fsspec and ``storage_options``,
    :func:`cruise_smc._dataset_store.locate`) for this sweep, before any work: created (with
    its manifest) if it does not exist or is empty; a dataset of the same sweep is checked
    (every listed file present with its digest) and continued; anything else is refused.
    Temporary files left by a killed writer are removed.

    Raises
    ------
    InvalidInputError
        (a ``ValueError``, named ``dataset``) an unknown protocol or one whose package is
        missing, an unreachable endpoint, a path that is a file, a folder that cannot be
        created or written, a non-empty folder without a manifest, a dataset of another sweep
        (the difference named: engine, ``n``, seed, method, chunk size, inputs or options),
        a listed file missing or changed.
    InvalidParameterError
        (named ``storage_options``) options that are not a dict, or given for a local path.
    """
    store = _as_store(path, storage_options)
    names = store.prepare()
    root = store.root
    mine = describe(engine, sampler, options, chunk_size)
    if MANIFEST not in names:
        if names:
            raise InvalidInputError(
                "dataset",
                f"{root} is not empty and has no {MANIFEST}: not a dataset; use a new or "
                "empty folder",
            )
        files = ChunkFiles(store, {"format": FORMAT, **mine, "chunks": {}})
        files.write()
        return files
    manifest = read_manifest(store)
    for key, what in _IDENTITY:
        if manifest.get(key) != mine[key]:
            raise InvalidInputError(
                "dataset",
                f"{root} holds another sweep: {what} {manifest.get(key)!r} there, "
                f"{mine[key]!r} in this sweep; use another folder, or the same arguments to "
                "continue it",
            )
    verify(store, manifest)
    files = ChunkFiles(store, manifest)
    files.write()  # the records folded in: a continued sweep starts with none
    return files


def dataset_bytes(n: int, k: int, chunk: int, outcome_bytes: int, method: str) -> int:
    """Bytes a sweep of ``n`` samples streamed to a dataset holds at once: one chunk's draws,
    outcomes and table (three copies of a row, ``k`` drawn inputs), whatever ``n`` is, and
    the Latin hypercube design (``n`` rows) with ``method = "lhs"``."""
    return 3 * chunk * (8 * k + outcome_bytes + 8) + (n * 8 * k if method == "lhs" else 0)


def durable_rows(path: str | os.PathLike[str], storage_options: Any = None) -> int | None:
    """The samples recorded in the manifest of the dataset ``path`` (``None``: no readable
    manifest there).

    Raises
    ------
    InvalidInputError
        (named ``dataset``) a URL whose store cannot be reached (one line), or that cannot be
        opened (:func:`cruise_smc._dataset_store.locate`).
    """
    store = _as_store(path, storage_options)
    if not store.has(MANIFEST):
        return None
    try:
        manifest = read_manifest(store)
    except InvalidInputError:
        return None
    return sum(int(e["rows_completed"]) for e in manifest["chunks"].values())

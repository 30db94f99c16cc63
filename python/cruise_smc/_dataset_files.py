"""The files of a dataset folder (:mod:`cruise_smc.dataset`): the chunk files, written by
the process that ran the chunk, and the manifest with its log, written by the driver."""

from __future__ import annotations

import dataclasses
import hashlib
import json
import os
import re
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import numpy.typing as npt

from ._atomic import atomic_write, fsync_dir
from .errors import InvalidInputError

if TYPE_CHECKING:
    import pyarrow as pa

#: The manifest's file name in a dataset folder.
MANIFEST = "_manifest.json"
#: The log of chunk records appended since the manifest was last rewritten.
LOG = "_manifest.log"
#: Records the log holds at least before it is folded into the manifest.
FOLD_RECORDS = 64
#: The manifest's format tag.
FORMAT = "cruise_smc dataset 1"
_NOT_RUN = 255
_STRAY = re.compile(r"^\.(part-\d+|_manifest)\.\d+-[0-9a-f]+\.writing\.(parquet|json)$")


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


def _sha256(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def write_chunk(
    task: Callable[[Any, Any, int, int], dict[str, Any]],
    root: str,
    sampler: Any,
    options: Any,
    start: int,
    stop: int,
    *,
    targets: tuple[Any, ...] = (),
) -> dict[str, Any]:
    """Run the chunk ``task(sampler, options, start, stop)`` and write its rows to
    ``root/part-START.parquet`` atomically; return only its record (``file``, ``start``,
    ``stop``, ``rows_completed``, ``bytes``, ``sha256``, and with precision ``targets`` their
    ``counts``, :func:`cruise_smc.precision.target_counts`). A chunk cut short by a Ctrl-C is
    not written (``file`` is ``None``): a dataset holds whole chunks only, and a chunk file,
    once recorded, is never written again. A module-level function, so that
    ``functools.partial(write_chunk, task, root)`` is a chunk function that runs on a Dask
    worker and sends back a few bytes."""
    import pyarrow.parquet as pq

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
    path = Path(root) / chunk_file(start)
    atomic_write(path, lambda tmp: pq.write_table(table, tmp))
    record.update(file=path.name, bytes=path.stat().st_size, sha256=_sha256(path))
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


def read_manifest(root: Path) -> dict[str, Any]:
    """The manifest of the dataset ``root``: ``_manifest.json`` with the records of its log
    ``_manifest.log`` applied in order (a last line torn by a kill is ignored)."""
    try:
        data = json.loads((root / MANIFEST).read_text())
    except (OSError, ValueError) as exc:
        raise InvalidInputError("dataset", f"{root / MANIFEST} cannot be read ({exc})") from None
    if not isinstance(data, dict) or data.get("format") != FORMAT:
        raise InvalidInputError("dataset", f"{root / MANIFEST} is not a {FORMAT!r} manifest")
    try:
        lines = (root / LOG).read_text().splitlines()
    except FileNotFoundError:
        lines = []
    except OSError as exc:
        raise InvalidInputError("dataset", f"{root / LOG} cannot be read ({exc})") from None
    for i, line in enumerate(lines):
        try:
            op = json.loads(line)
        except ValueError:
            if i == len(lines) - 1:
                break  # the last append, cut short by a kill: that chunk is not durable
            raise InvalidInputError(
                "dataset", f"{root / LOG} line {i + 1} is not a record: the dataset is damaged"
            ) from None
        if not isinstance(op, dict) or not isinstance(op.get("put"), dict):
            raise InvalidInputError(
                "dataset",
                f"{root / LOG} line {i + 1} is not a chunk record: the dataset is damaged",
            )
        data["chunks"][str(op["put"]["start"])] = op["put"]
    return data


def verify(root: Path, manifest: dict[str, Any]) -> None:
    """Every file the manifest lists exists with its size and digest."""
    for entry in manifest["chunks"].values():
        path = root / entry["file"]
        if not path.is_file():
            raise InvalidInputError(
                "dataset",
                f"{path}, listed in {root / MANIFEST}, is missing: the dataset is damaged "
                "(remove the folder to start the sweep over)",
            )
        if path.stat().st_size != entry["bytes"] or _sha256(path) != entry["sha256"]:
            raise InvalidInputError(
                "dataset",
                f"{path} does not have the size and SHA-256 digest {root / MANIFEST} lists for "
                "it: the dataset is damaged (remove the folder to start the sweep over)",
            )


class ChunkFiles:
    """The store of a sweep streamed to a dataset (a :class:`~cruise_smc.driver.ChunkStore`):
    the manifest's chunk map. Each chunk's record (its file was written by
    :func:`write_chunk`) is appended to the log ``_manifest.log`` and fsynced before the
    chunk counts as done; the log is folded into ``_manifest.json`` (rewritten atomically,
    then the log removed) once it holds as many records as the manifest, so the bytes written
    for the manifest grow linearly with the chunks, not quadratically. Replaying a log over
    the manifest it was folded into gives that manifest again (a record sets one
    chunk), so a kill at any point leaves a readable dataset."""

    def __init__(self, root: Path, manifest: dict[str, Any]) -> None:
        self.root = root
        self.manifest = manifest
        self.logged = 0  # records in the log since it was last folded

    def done(self, start: int, stop: int) -> int:
        entry = self.manifest["chunks"].get(str(start))
        return int(entry["rows_completed"]) if entry and entry["stop"] == stop else 0

    def _log(self, op: dict[str, Any]) -> None:
        """Append the record ``op`` to the log, durably (a log just created has its folder
        entry fsynced too); fold the log if it is long."""
        new = not (self.root / LOG).exists()
        with open(self.root / LOG, "a", encoding="utf-8") as f:
            f.write(json.dumps(op, separators=(",", ":")) + "\n")
            f.flush()
            os.fsync(f.fileno())
        if new:
            fsync_dir(self.root)
        self.logged += 1
        if self.logged > max(FOLD_RECORDS, len(self.manifest["chunks"])):
            self.write()

    def put(self, start: int, stop: int, part: dict[str, Any]) -> bool:
        if part["file"] is not None:
            self.manifest["chunks"][str(start)] = part
            self._log({"put": part})
        return bool(part["rows_completed"] == stop - start)

    def discard(self, start: int, stop: int) -> None:
        """Keep the chunk at ``start`` (beyond the look a sweep with precision targets stopped
        at, made by an earlier call) in the manifest and on disk: the stop recorded in the
        manifest (``"until"``) leaves it out of the result, and a later call without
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

                table = pq.read_table(self.root / entry["file"]).drop_columns([SAMPLE_COLUMN])
                cols = {
                    c: table.column(c).to_numpy(zero_copy_only=False) for c in table.column_names
                }
                have = target_counts(cols, targets)
            add_counts(total, {t.key: have[t.key] for t in targets})
        return total

    def write(self) -> None:
        """Rewrite the manifest (atomically) with every record, then remove the log."""
        text = json.dumps(self.manifest, separators=(",", ":"))
        atomic_write(self.root / MANIFEST, lambda tmp: tmp.write_text(text))
        # Folded: the log goes (were its removal lost to a crash, replaying it over this
        # manifest gives this manifest again).
        (self.root / LOG).unlink(missing_ok=True)
        self.logged = 0


def local_path(path: str | os.PathLike[str]) -> Path:
    """The folder of ``path``: a filesystem path, or a ``file://`` URL (a local path, as
    ``fsspec`` and ``pyarrow`` spell one), made absolute.

    Raises
    ------
    InvalidInputError
        Another URL: a dataset is written with POSIX renames and fsyncs, which object stores
        (``s3://``, ``gs://``, ...) do not have.
    """
    from urllib.parse import unquote, urlsplit

    text = os.fspath(path)
    if "://" in text:
        url = urlsplit(text)
        if url.scheme != "file" or url.netloc not in ("", "localhost"):
            raise InvalidInputError(
                "dataset",
                f"{text!r}: a dataset is a folder of a filesystem every worker shares (a path "
                "or a file:// URL); object stores such as s3:// are not supported",
            )
        text = unquote(url.path)
    return Path(text).absolute()


def open_store(
    path: str | os.PathLike[str], engine: str, sampler: Any, options: Any, chunk_size: int
) -> ChunkFiles:
    """The dataset folder ``path`` for this sweep, before any work: created (with its
    manifest) if it does not exist or is empty; a dataset of the same sweep is checked
    (every listed file present with its digest) and continued; anything else is refused.
    Temporary files left by a killed writer are removed.

    Raises
    ------
    InvalidInputError
        (a ``ValueError``, named ``dataset``) a URL other than ``file://``, a path that is
        a file, a folder that cannot be created or written, a non-empty folder without a
        manifest, a dataset of another sweep (the difference named: engine, ``n``, seed,
        method, chunk size, inputs or options), a listed file missing or changed.
    """
    root = local_path(path)
    if root.exists() and not root.is_dir():
        raise InvalidInputError("dataset", f"{root} is a file, not a folder")
    try:
        root.mkdir(parents=True, exist_ok=True)
        probe = root / f".probe.{os.getpid()}"
        probe.write_bytes(b"")
        probe.unlink()
    except OSError as exc:
        raise InvalidInputError("dataset", f"{root} cannot be written ({exc})") from None
    for stray in root.iterdir():
        if _STRAY.match(stray.name):
            stray.unlink(missing_ok=True)
    mine = describe(engine, sampler, options, chunk_size)
    if not (root / MANIFEST).exists():
        if any(root.iterdir()):
            raise InvalidInputError(
                "dataset",
                f"{root} is not empty and has no {MANIFEST}: not a dataset; use a new or "
                "empty folder",
            )
        store = ChunkFiles(root, {"format": FORMAT, **mine, "chunks": {}})
        store.write()
        return store
    manifest = read_manifest(root)
    for key, what in _IDENTITY:
        if manifest.get(key) != mine[key]:
            raise InvalidInputError(
                "dataset",
                f"{root} holds another sweep: {what} {manifest.get(key)!r} there, "
                f"{mine[key]!r} in this sweep; use another folder, or the same arguments to "
                "continue it",
            )
    verify(root, manifest)
    store = ChunkFiles(root, manifest)
    store.write()  # the log folded in: a continued sweep starts with an empty one
    return store


def dataset_bytes(n: int, k: int, chunk: int, outcome_bytes: int, method: str) -> int:
    """Bytes a sweep of ``n`` samples streamed to a dataset holds at once: one chunk's draws,
    outcomes and table (three copies of a row, ``k`` drawn inputs), whatever ``n`` is, and
    the Latin hypercube design (``n`` rows) with ``method = "lhs"``."""
    return 3 * chunk * (8 * k + outcome_bytes + 8) + (n * 8 * k if method == "lhs" else 0)


def durable_rows(path: str | os.PathLike[str]) -> int | None:
    """The samples recorded in the manifest of the dataset folder ``path`` (``None``: no
    readable manifest there)."""
    try:
        manifest = read_manifest(local_path(path))
    except InvalidInputError:
        return None
    return sum(int(e["rows_completed"]) for e in manifest["chunks"].values())

"""Where a dataset (:mod:`cruise_smc.dataset`) lives, and how its files are written and read
there: a local folder (a path or a ``file://`` URL) or any other URL whose filesystem fsspec
supports (``s3://``, ``gs://``, ``az://``, ``memory://``, ...; the protocol's package, such as
``s3fs``, installed).

Both kinds of store keep the same files; they differ in what makes a write durable:

- :class:`LocalStore`, a POSIX folder: every file is written atomically (a temporary name in
  the folder, fsync, rename, fsync of the folder: :func:`cruise_smc._atomic.atomic_write`),
  and the chunk records are appended to one log, ``_manifest.log``, fsynced line by line.
- :class:`FsspecStore`, any other URL: a file is written with one ``pipe_file`` (on an object
  store one PUT, whole or not at all; other filesystems may leave a partial file after a
  kill, which no record lists), and since object stores cannot append, each chunk record is
  one small object, ``_manifest/START.json``, written after its chunk file. A record is the
  commit point: a chunk file without one is ignored (and written again by a resumed sweep); a
  record whose file is missing or has another digest is refused. No atomicity is claimed.

A store pickles to a few bytes (the URL and its storage options), so the chunk function that
writes a chunk file on a Dask worker carries it.
"""

from __future__ import annotations

import contextlib
import errno
import functools
import hashlib
import json
import os
import re
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Any

from ._atomic import atomic_write, fsync_dir
from .errors import InvalidInputError, InvalidParameterError

if TYPE_CHECKING:
    import pyarrow as pa
    import pyarrow.dataset as pads

#: The manifest's file name in a dataset.
MANIFEST = "_manifest.json"
#: The log of chunk records of a local dataset, appended since the manifest was last written.
LOG = "_manifest.log"
#: The folder of chunk records of a dataset at a URL, one object per record.
RECORDS = "_manifest"
_STRAY = re.compile(r"^\.(part-\d+|_manifest)\.\d+-[0-9a-f]+\.writing\.(parquet|json)$")
_PROBE = re.compile(r"^\.probe\.\d+$")


def _one_line(text: str) -> str:
    return " ".join(str(text).split())


def _damaged(where: str, what: str) -> InvalidInputError:
    return InvalidInputError("dataset", f"{where} {what}: the dataset is damaged")


def record_name(start: int) -> str:
    """The name, under ``_manifest/``, of the record of the chunk that starts at ``start``."""
    return f"{start:012d}.json"


class LocalStore:
    """A dataset folder on a POSIX filesystem (atomic, fsynced writes)."""

    def __init__(self, root: Path) -> None:
        self.root: Path | str = root
        self.folder = root

    def __repr__(self) -> str:
        return f"LocalStore({str(self.folder)!r})"

    def where(self, name: str) -> str:
        """The path of the file ``name``, as messages show it."""
        return str(self.folder / name)

    def file(self, name: str) -> Path:
        """The file ``name`` (as the result's ``files`` lists it)."""
        return self.folder / name

    def prepare(self) -> list[str]:
        """Create the folder if needed, check it can be written, remove the temporary files
        of a killed writer; the names it holds.

        Raises
        ------
        InvalidInputError
            A file, not a folder, or a folder that cannot be created or written.
        """
        root = self.folder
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
        return [p.name for p in root.iterdir()]

    def has(self, name: str) -> bool:
        return (self.folder / name).exists()

    def read_text(self, name: str) -> str:
        """The text of the file ``name`` (``FileNotFoundError`` if there is none)."""
        return (self.folder / name).read_text()

    def write_manifest(self, text: str) -> None:
        """Write the manifest (atomically), then remove the log it folds in (were the removal
        lost to a crash, replaying the log over this manifest gives this manifest again)."""
        atomic_write(self.folder / MANIFEST, lambda tmp: tmp.write_text(text))
        (self.folder / LOG).unlink(missing_ok=True)

    def write_record(self, start: int, text: str) -> None:
        """Append the chunk record ``text`` to the log, durably (a log just created has its
        folder entry fsynced too)."""
        new = not (self.folder / LOG).exists()
        with open(self.folder / LOG, "a", encoding="utf-8") as f:
            f.write(text + "\n")
            f.flush()
            os.fsync(f.fileno())
        if new:
            fsync_dir(self.folder)

    def records(self) -> list[Any]:
        """The chunk records of the log, in order (a last line torn by a kill is ignored).

        Raises
        ------
        InvalidInputError
            The log cannot be read, or a line before the last is not JSON.
        """
        log = self.folder / LOG
        try:
            lines = log.read_text().splitlines()
        except FileNotFoundError:
            return []
        except OSError as exc:
            raise InvalidInputError("dataset", f"{log} cannot be read ({exc})") from None
        out = []
        for i, line in enumerate(lines):
            try:
                out.append(json.loads(line))
            except ValueError:
                if i == len(lines) - 1:
                    break  # the last append, cut short by a kill: that chunk is not durable
                raise _damaged(str(log), f"line {i + 1} is not a record") from None
        return out

    def write_parquet(self, name: str, table: pa.Table) -> tuple[int, str]:
        """Write ``table`` to the file ``name`` atomically; its size and SHA-256 digest."""
        import pyarrow.parquet as pq

        path = self.folder / name
        atomic_write(path, lambda tmp: pq.write_table(table, tmp))
        return path.stat().st_size, _sha256_file(path)

    def check(self, name: str, size: int, digest: str) -> str | None:
        """What is wrong with the file ``name`` (``None``: it exists with that size and
        SHA-256 digest)."""
        path = self.folder / name
        if not path.is_file():
            return "missing"
        if path.stat().st_size != size or _sha256_file(path) != digest:
            return "changed"
        return None

    def open(self, name: str) -> Any:
        """A context giving what a Parquet reader opens the file ``name`` from: here its
        path (``str``), so that pyarrow reads it natively."""
        return contextlib.nullcontext(str(self.folder / name))

    def dataset(self, names: list[str]) -> pads.Dataset:
        import pyarrow.dataset as pads

        return pads.dataset([str(self.folder / n) for n in names], format="parquet")


class FsspecStore:
    """A dataset at an fsspec URL (no rename, no append: see the module docstring)."""

    def __init__(self, url: str, fs: Any, path: str, storage_options: dict[str, Any]) -> None:
        self.root: Path | str = url
        self.url = url
        self.fs = fs
        self.path = path.rstrip("/")
        self.storage_options = storage_options

    def __repr__(self) -> str:
        return f"FsspecStore({self.url!r})"

    def __reduce__(self) -> tuple[Any, ...]:
        return (_reopen, (self.url, self.storage_options))

    def _p(self, name: str) -> str:
        return f"{self.path}/{name}"

    def where(self, name: str) -> str:
        return f"{self.url}/{name}"

    def file(self, name: str) -> str:
        return self.where(name)

    def _fail(self, what: str, exc: BaseException) -> InvalidInputError:
        return InvalidInputError(
            "dataset", f"{self.url} {what} ({type(exc).__name__}: {_one_line(str(exc))})"
        )

    def _put(self, path: str, data: bytes) -> None:
        """``pipe_file(path, data)`` (:meth:`_written`)."""
        self._written(path, lambda: self.fs.pipe_file(path, data))

    @staticmethod
    def _written(path: str, op: Callable[[], Any]) -> Any:
        """``op()``, a write to ``path``, with a backend's own error (a lost connection)
        raised as an ``OSError`` naming the file, as a local write would raise it."""
        try:
            return op()
        except OSError:
            raise
        except Exception as exc:  # every backend raises its own errors
            raise OSError(
                errno.EIO, f"{path} cannot be written ({type(exc).__name__}: {_one_line(str(exc))})"
            ) from exc

    def _read(self, path: str, op: Callable[[], Any]) -> Any:
        """``op()``, a read of ``path``; a missing file is ``FileNotFoundError``, any other
        error (a backend's own, a lost connection) the one-line error naming ``dataset``."""
        try:
            return op()
        except FileNotFoundError:
            raise
        except Exception as exc:
            raise self._fail(f"cannot be read at {path}", exc) from None

    def _names(self, path: str) -> list[str]:
        self.fs.invalidate_cache(path)
        try:
            entries = self._read(path, lambda: self.fs.ls(path, detail=False))
        except FileNotFoundError:
            return []
        return [str(e).rstrip("/").rsplit("/", 1)[-1] for e in entries]

    def prepare(self) -> list[str]:
        """Create the folder if needed (``makedirs``), check a file can be written there and
        removed (the endpoint reached, the credentials accepted); the names it holds.

        Raises
        ------
        InvalidInputError
            Any failure of these (an unreachable endpoint, a missing bucket that cannot be
            created, refused credentials), as one line.
        """
        try:
            self.fs.makedirs(self.path, exist_ok=True)
            probe = self._p(f".probe.{os.getpid()}")
            self.fs.pipe_file(probe, b"")
            self.fs.rm_file(probe)
            names = self._names(self.path)
        except Exception as exc:  # every backend raises its own errors
            raise self._fail("cannot be written", exc) from None
        for name in names:
            if _PROBE.match(name):
                self.fs.rm_file(self._p(name))
        return [n for n in names if not _PROBE.match(n)]

    def has(self, name: str) -> bool:
        """Whether the file ``name`` exists.

        Raises
        ------
        InvalidInputError
            The store cannot be reached (an unreachable endpoint, refused credentials).
        """
        try:
            return bool(self.fs.exists(self._p(name)))
        except Exception as exc:  # every backend raises its own errors
            raise self._fail("cannot be reached", exc) from None

    def read_text(self, name: str) -> str:
        data: bytes = self.fs.cat_file(self._p(name))
        return data.decode("utf-8")

    def write_manifest(self, text: str) -> None:
        """Write the manifest, then remove the record objects it folds in (a record left by a
        crash in between sets its chunk to what the manifest already says)."""
        # Written whole under another name, then moved over the manifest: a backend that
        # writes a file in place (sftp, smb, ...) never leaves a manifest cut short.
        final, tmp = self._p(MANIFEST), self._p(MANIFEST + ".tmp")
        self._put(tmp, text.encode("utf-8"))
        self._written(final, lambda: self.fs.mv(tmp, final))
        try:
            folded = [f"{self.path}/{RECORDS}/{n}" for n in self._names(self._p(RECORDS))]
        except InvalidInputError as exc:
            raise OSError(errno.EIO, exc.rule) from exc
        if folded:
            self._written(folded[0], lambda: self.fs.rm(folded))

    def write_record(self, start: int, text: str) -> None:
        """Write the chunk record ``text`` as its own object (durable once written)."""
        self._put(f"{self.path}/{RECORDS}/{record_name(start)}", text.encode("utf-8"))

    def records(self) -> list[Any]:
        """The record objects under ``_manifest/``, in chunk order; one that is not JSON
        (a write cut short on a filesystem that does not write files whole) is ignored: its
        chunk is not durable."""
        out = []
        for name in sorted(self._names(self._p(RECORDS))):
            try:
                path = f"{self.path}/{RECORDS}/{name}"
                out.append(json.loads(self._read(path, functools.partial(self.fs.cat_file, path))))
            except ValueError:
                continue
        return out

    def write_parquet(self, name: str, table: pa.Table) -> tuple[int, str]:
        """Write ``table`` to the file ``name`` (one ``pipe_file`` of its bytes); its size
        and SHA-256 digest."""
        import pyarrow as pa
        import pyarrow.parquet as pq

        sink = pa.BufferOutputStream()
        pq.write_table(table, sink)
        data = sink.getvalue().to_pybytes()
        self._put(self._p(name), data)
        return len(data), hashlib.sha256(data).hexdigest()

    def check(self, name: str, size: int, digest: str) -> str | None:
        path = self._p(name)
        try:
            info = self._read(path, lambda: self.fs.info(path))
        except FileNotFoundError:
            return "missing"
        if int(info.get("size", -1)) != size:
            return "changed"

        def sha256() -> str:
            h = hashlib.sha256()
            with self.fs.open(path, "rb") as f:
                for block in iter(lambda: f.read(1 << 22), b""):
                    h.update(block)
            return h.hexdigest()

        try:
            seen = self._read(path, sha256)
        except FileNotFoundError:
            return "missing"
        return None if seen == digest else "changed"

    def open(self, name: str) -> Any:
        """The file ``name``, open for reading in binary (a context)."""
        return self.fs.open(self._p(name), "rb")

    def dataset(self, names: list[str]) -> pads.Dataset:
        import pyarrow.dataset as pads

        return pads.dataset([self._p(n) for n in names], format="parquet", filesystem=self.fs)


Store = LocalStore | FsspecStore


def _sha256_file(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def _reopen(url: str, storage_options: dict[str, Any]) -> FsspecStore:
    store = locate(url, storage_options)
    assert isinstance(store, FsspecStore)
    return store


def _check_options(storage_options: Any) -> dict[str, Any]:
    if storage_options is None:
        return {}
    if not isinstance(storage_options, Mapping) or not all(
        isinstance(k, str) for k in storage_options
    ):
        raise InvalidParameterError(
            "storage_options",
            "must be a mapping of keyword arguments (str keys) of the URL's filesystem",
        )
    return dict(storage_options)


def locate(path: str | os.PathLike[str], storage_options: Any = None) -> Store:
    """The store of the dataset ``path``: a path or a ``file://`` URL is a local folder
    (made absolute); any other URL is opened with fsspec, ``storage_options`` passed to its
    filesystem (for ``s3://``: ``key``, ``secret``, ``client_kwargs={"endpoint_url": ...}``,
    ...). Nothing is read or written here.

    Raises
    ------
    InvalidInputError
        (named ``dataset``) a ``file://`` URL with a host, an unknown protocol, a protocol
        whose package is not installed, or fsspec not installed.
    InvalidParameterError
        (named ``storage_options``) options that are not a dict, or options for a local path.
    """
    from urllib.parse import unquote, urlsplit

    options = _check_options(storage_options)
    text = os.fspath(path)
    if "://" not in text or text.startswith("file://"):
        if "://" in text:
            url = urlsplit(text)
            if url.netloc not in ("", "localhost"):
                raise InvalidInputError(
                    "dataset",
                    f"{text!r}: a file:// URL names a local folder (file:///PATH), not one on "
                    f"the host {url.netloc!r}",
                )
            text = unquote(url.path)
        if options:
            raise InvalidParameterError(
                "storage_options", f"are for a dataset at a URL, not the local folder {text!r}"
            )
        return LocalStore(Path(text).absolute())
    return _remote(text.rstrip("/"), options)


def _remote(url: str, options: dict[str, Any]) -> FsspecStore:
    try:
        import fsspec
        from fsspec.core import split_protocol
    except ImportError:
        raise InvalidInputError(
            "dataset", f"{url!r}: a dataset at a URL needs fsspec (pip install fsspec)"
        ) from None
    protocol, _ = split_protocol(url.split("::")[-1])
    try:
        fsspec.get_filesystem_class(protocol)
    except ValueError:
        raise InvalidInputError(
            "dataset", f"{url!r}: fsspec knows no protocol {protocol!r}"
        ) from None
    except ImportError as exc:
        raise InvalidInputError(
            "dataset", f"{url!r}: the protocol {protocol!r} needs a package ({_one_line(str(exc))})"
        ) from None
    try:
        fs, path = fsspec.core.url_to_fs(url, **options)
    except Exception as exc:  # a backend's own check of its options
        raise InvalidInputError(
            "dataset", f"{url!r} cannot be opened ({type(exc).__name__}: {_one_line(str(exc))})"
        ) from None
    return FsspecStore(url, fs, path, options)

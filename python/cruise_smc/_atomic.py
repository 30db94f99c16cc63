"""The package's one atomic-write helper: a file appears whole at its path or not at all.

Every file the package writes goes through :func:`atomic_write`, and every command checks its
output paths with :func:`output_problem` before any work. The rules, by what the path is:

- a regular file, or nothing yet: written to a temporary file next to it, then renamed over
  it (atomic; durable once renamed);
- a symbolic link (or a chain of them): the same for the file it points to, next to that file;
  the link stays a link (a dangling link's target is created);
- a FIFO or a character device (``/dev/null``, a named pipe, a process substitution), or a
  file reached through ``/proc`` (``/dev/stdout`` redirected to a file): written directly,
  never replaced; the whole output is first made as a regular temporary file in the
  system's temporary folder (so every format works, even those that seek), then copied into
  it in one stream (a FIFO blocks until a reader opens it, as for any writer; a failure
  while copying, e.g. ``/dev/full``, leaves what was copied);
- a folder, a block device, a socket or any other special file: refused.

Errors name the path the caller gave (and the link's target where there is one), never a
temporary name.
"""

from __future__ import annotations

import os
import secrets
import shutil
import stat
import sys
import tempfile
from collections.abc import Callable, Sequence
from pathlib import Path

from .errors import InvalidInputError

#: What :func:`atomic_write` writes directly (never replacing it), by ``stat`` test.
STREAMS = {"FIFO": stat.S_ISFIFO, "character device": stat.S_ISCHR}
#: The special files :func:`atomic_write` refuses, by ``stat`` test.
REFUSED = {"block device": stat.S_ISBLK, "socket": stat.S_ISSOCK}


class OutputPathError(InvalidInputError):
    """A path :func:`atomic_write` cannot write (an
    :class:`~cruise_smc.errors.InvalidInputError` whose ``name`` is the path as the caller
    gave it)."""

    def __init__(self, path: Path, rule: str) -> None:
        super().__init__(str(path), rule)
        self.path = Path(path)


def fsync_dir(folder: Path) -> None:
    """Make the entries of ``folder`` (a rename into it) durable (a no-op where folders
    cannot be opened, e.g. on Windows)."""
    try:
        fd = os.open(folder, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def resolve(path: Path) -> Path:
    """The file a replacing write to ``path`` changes: ``path`` itself, or the final target
    of a symbolic link (absolute; a dangling link's target, which the write creates).

    Raises
    ------
    OutputPathError
        A link that cannot be followed (a loop).
    """
    path = Path(path)
    if not path.is_symlink():
        return path
    try:
        return Path(os.path.realpath(path, strict=True))
    except FileNotFoundError:
        return Path(os.path.realpath(path))
    except OSError as exc:
        raise OutputPathError(
            path, f"a symbolic link that cannot be followed ({exc.strerror})"
        ) from None


def _links(path: Path) -> list[Path]:
    """``path`` and each path its links lead to, in order (absolute; at most 40 links, the
    kernel's limit)."""
    chain = [Path(os.path.abspath(path))]
    while chain[-1].is_symlink() and len(chain) <= 40:
        chain.append(Path(os.path.abspath(chain[-1].parent / os.readlink(chain[-1]))))
    return chain


def _via_proc(path: Path) -> bool:
    """Whether ``path`` is in ``/proc`` or its links lead through it (``/dev/stdout`` is
    ``/proc/self/fd/1``): it names a file a process holds open, which a rename would not
    reach (the process would go on writing to the file replaced), so it is written directly."""
    return any(p.parts[1:2] == ("proc",) for p in _links(path))


def _own_fd(path: Path) -> int | None:
    """The file descriptor of this process that ``path`` names (``/dev/stdout``,
    ``/dev/fd/N``, ``/proc/self/fd/N``), else ``None``."""
    own = {("proc", "self", "fd"), ("proc", str(os.getpid()), "fd"), ("dev", "fd")}
    for p in _links(path):
        if tuple(p.parts[1:-1]) in own and p.name.isdigit():
            return int(p.name)
    return None


def _direct(path: Path, mode: int | None) -> bool:
    """Whether :func:`atomic_write` writes ``path`` (of ``st_mode`` ``mode``) directly: a
    FIFO, a character device, or a file reached through ``/proc`` (:func:`_via_proc`)."""
    if mode is None:
        return False
    return _kind(mode, STREAMS) is not None or (stat.S_ISREG(mode) and _via_proc(path))


def _kind(mode: int, table: dict[str, Callable[[int], bool]]) -> str | None:
    return next((name for name, test in table.items() if test(mode)), None)


def _mode(path: Path) -> int | None:
    """The ``st_mode`` of what ``path`` names, links followed (``None``: nothing there yet,
    or a dangling link).

    Raises
    ------
    OutputPathError
        ``path`` cannot be examined (a link loop, a component that is not a folder, ...).
    """
    try:
        return os.stat(path).st_mode
    except FileNotFoundError:
        return None
    except OSError as exc:
        if path.is_symlink():
            raise OutputPathError(
                path, f"a symbolic link that cannot be followed ({exc.strerror})"
            ) from None
        raise OutputPathError(path, f"cannot be examined ({exc.strerror})") from None


def output_problem(path: Path) -> str | None:
    """Why :func:`atomic_write` cannot write ``path`` (``None``: it can), checked without
    writing anything at ``path``: what it names (links followed) must not be a folder or a
    refused special file; a FIFO or character device must be writable; otherwise the folder
    of the file it changes (:func:`resolve`) must exist, be a writable folder, and a file
    must be creatable in it (a file is created there and removed again: this catches what
    permissions do not, e.g. ``/proc`` or a read-only mount)."""
    path = Path(path)
    try:
        dest = resolve(path)
        mode = _mode(path) if dest.parent.is_dir() else None  # else: said by the folder
    except OutputPathError as exc:
        return exc.rule
    prefix = f"its target {dest}: " if dest != path else ""
    if mode is not None and stat.S_ISDIR(mode):
        return f"{prefix}is a folder, not a file"
    if mode is not None and _direct(path, mode):
        if not os.access(path, os.W_OK):
            return f"is a {_kind(mode, STREAMS) or 'file'} that is not writable"
        return None
    if mode is not None and not stat.S_ISREG(mode):
        kind = _kind(mode, REFUSED) or "special file"
        return (
            f"is a {kind}: only regular files (replaced atomically), FIFOs and character "
            "devices (written directly) are written"
        )
    folder = dest.parent  # Path("o.csv").parent is Path(".")
    if not folder.exists():
        return f"{prefix}the folder {folder} does not exist"
    if not folder.is_dir():
        return f"{prefix}{folder} is not a folder"
    if not os.access(folder, os.W_OK | os.X_OK):
        return f"{prefix}the folder {folder} is not writable"
    probe = folder / f".{dest.name}.{os.getpid()}-{secrets.token_hex(4)}.probe"
    try:
        os.close(os.open(probe, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600))
    except OSError as exc:
        return f"{prefix}no file can be created in the folder {folder} ({exc.strerror})"
    probe.unlink(missing_ok=True)
    return None


class OutputWriteError(OSError):
    """Writing a path failed (e.g. a full disk); the message names the path as the caller
    gave it, ``errno`` is that of the failure."""


def _named(exc: OSError, tmp: Path, path: Path) -> OSError:
    """``exc`` as an :class:`OutputWriteError` naming ``path`` (the caller's) instead of
    ``tmp`` (``exc`` itself when it already is one: a nested write's)."""
    if isinstance(exc, OutputWriteError):
        return exc
    detail = (exc.strerror or str(exc)).replace(str(tmp), str(path))
    err = OutputWriteError(f"cannot write {path}: {detail}")
    err.errno = exc.errno
    return err


def atomic_write(path: Path, write: Callable[[Path], object]) -> None:
    """Write ``path`` with ``write(tmp)``, which writes a whole file at ``tmp`` (a name that
    keeps ``path``'s suffix, for writers that pick the format by it), by the rules of this
    module: for a regular file (or none yet, or a link's target) ``tmp`` is next to it
    (``.STEM.TOKEN.writing.SUFFIX``, a name of its own, so that two writers of one path never
    share it), fsynced, renamed over it and the folder fsynced: a Ctrl-C, a kill or a full
    disk while writing leaves no file at ``path`` that looks complete, and a file renamed
    survives a power loss; a file replaced keeps its permission bits; a FIFO or character
    device gets the file's bytes copied into it.
    The temporary file is removed if anything fails.

    Raises
    ------
    OutputPathError
        ``path`` is (or links to) a folder, a block device, a socket or another special file
        that is neither a FIFO nor a character device; or a link loop.
    OutputWriteError
        (an ``OSError``) writing failed (e.g. a full disk): the message names ``path``, not
        the temporary file.
    """
    path = Path(path)
    mode = _mode(path)
    if _direct(path, mode):
        _write_stream(path, write)
        return
    if mode is not None and not stat.S_ISREG(mode):
        raise OutputPathError(path, output_problem(path) or "not a regular file")
    dest = resolve(path)
    token = f"{os.getpid()}-{secrets.token_hex(4)}"
    tmp = dest.with_name(f".{dest.stem}.{token}.writing{path.suffix}")
    try:
        write(tmp)
        if mode is not None:  # the file replaced keeps its permissions
            os.chmod(tmp, stat.S_IMODE(mode))
        fd = os.open(tmp, os.O_RDONLY)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)
        os.replace(tmp, dest)
        fsync_dir(dest.parent)
    except OSError as exc:
        raise _named(exc, tmp, path) from exc
    finally:
        tmp.unlink(missing_ok=True)


def atomic_write_all(files: Sequence[tuple[Path, Callable[[Path], object]]]) -> None:
    """:func:`atomic_write` of several ``(path, write)``, every file written to its
    temporary file before any is renamed into place: a failure or a Ctrl-C while writing any
    of them leaves every path as it was. (The renames come last, the last file's first: a
    failure among them, e.g. of a rename itself, can leave the files after it renamed.)"""
    if files:
        (path, write), rest = files[0], files[1:]

        def write_then_rest(tmp: Path) -> None:
            write(tmp)
            atomic_write_all(rest)

        atomic_write(path, write_then_rest)


def _write_stream(path: Path, write: Callable[[Path], object]) -> None:
    """:func:`atomic_write` into what ``path`` names when it is written directly
    (:func:`_direct`: a FIFO, a character device, ``/dev/stdout``): ``write`` makes the file
    in a private temporary folder, then its bytes are copied into ``path`` (links followed),
    which stays what it is."""
    with tempfile.TemporaryDirectory(prefix="cruise_smc-") as folder:
        tmp = Path(folder) / f"output{path.suffix}"
        fd = _own_fd(path)
        try:
            write(tmp)
            if fd is not None:
                # One of this process's open files (e.g. stdout redirected to a file): written
                # through that descriptor, after what Python buffered for it, so that the
                # bytes land where the process's own output goes on.
                for stream in (sys.stdout, sys.stderr):
                    if stream is not None:
                        stream.flush()
                with open(tmp, "rb") as src, os.fdopen(os.dup(fd), "wb") as out:
                    shutil.copyfileobj(src, out, 1 << 20)
            else:
                with open(tmp, "rb") as src, open(path, "wb") as out:
                    shutil.copyfileobj(src, out, 1 << 20)
        except OSError as exc:
            raise _named(exc, tmp, path) from exc

"""The package's one atomic-write helper: a file appears whole at its path or not at all."""

from __future__ import annotations

import os
import secrets
from collections.abc import Callable
from pathlib import Path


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


def atomic_write(path: Path, write: Callable[[Path], object]) -> None:
    """``write(tmp)`` to a temporary file next to ``path`` (``.STEM.TOKEN.writing.SUFFIX``:
    the suffix kept, for writers that pick the format by it, and a name of its own, so that
    two writers of one path never share it), fsync it, rename it to ``path`` and fsync the
    folder: a Ctrl-C, a kill or a full disk while writing leaves no file at ``path`` that
    looks complete, and a file renamed survives a power loss. The temporary file is removed
    if anything fails."""
    path = Path(path)
    token = f"{os.getpid()}-{secrets.token_hex(4)}"
    tmp = path.with_name(f".{path.stem}.{token}.writing{path.suffix}")
    try:
        write(tmp)
        fd = os.open(tmp, os.O_RDONLY)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)
        os.replace(tmp, path)
        fsync_dir(path.parent)
    finally:
        tmp.unlink(missing_ok=True)

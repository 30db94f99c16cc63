"""The package's one atomic-write helper (``cruise_smc._atomic``) on what a path can be: a
regular file (replaced whole, the temporary file next to it), a symbolic link (its target
written, the link kept), a FIFO and a character device (written directly, never replaced), a
socket or a block device (refused, untouched), a folder where no file can be created, and
errors that name the caller's path, never the temporary name."""

from __future__ import annotations

import errno
import os
import socket
import stat
import sys
import threading
from collections.abc import Iterator
from pathlib import Path

import pytest

from cruise_smc._atomic import (
    OutputPathError,
    OutputWriteError,
    atomic_write,
    atomic_write_all,
    output_problem,
)
from cruise_smc.errors import InvalidInputError

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from clitools import device


def _text(text: str, seen: list[Path] | None = None) -> object:
    def write(tmp: Path) -> None:
        if seen is not None:
            seen.append(tmp)
        tmp.write_text(text)

    return write


def _seeking(tmp: Path) -> None:
    """A writer that seeks back (as NetCDF's and PDF's do): a FIFO alone could not take it."""
    with open(tmp, "wb") as f:
        f.write(b"xxxx tail")
        f.seek(0)
        f.write(b"head")


def test_a_regular_file_is_replaced_whole_from_a_temporary_file_next_to_it(
    tmp_path: Path,
) -> None:
    out = tmp_path / "o.csv"
    out.write_text("old")
    seen: list[Path] = []
    atomic_write(out, _text("new", seen))
    assert out.read_text() == "new"
    assert seen[0].parent == tmp_path and seen[0].suffix == ".csv"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["o.csv"]


def test_a_symlink_writes_its_target_next_to_the_target_and_stays_a_link(tmp_path: Path) -> None:
    elsewhere = tmp_path / "data"
    elsewhere.mkdir()
    target = elsewhere / "real.csv"
    target.write_text("old")
    link = tmp_path / "link.csv"
    link.symlink_to(target)
    (tmp_path / "chain.csv").symlink_to(link)  # a chain of links: the last target
    seen: list[Path] = []
    assert output_problem(tmp_path / "chain.csv") is None
    atomic_write(tmp_path / "chain.csv", _text("new", seen))
    assert link.is_symlink() and (tmp_path / "chain.csv").is_symlink()
    assert target.read_text() == "new"
    assert seen[0].parent == elsewhere  # atomic: the rename stays inside the target's folder
    assert sorted(p.name for p in elsewhere.iterdir()) == ["real.csv"]


def test_a_dangling_link_creates_its_target_and_a_loop_is_refused(tmp_path: Path) -> None:
    link = tmp_path / "link.csv"
    link.symlink_to("created.csv")  # relative: next to the link
    atomic_write(link, _text("new"))
    assert link.is_symlink() and (tmp_path / "created.csv").read_text() == "new"
    gone = tmp_path / "gone.csv"
    gone.symlink_to(tmp_path / "nodir" / "x.csv")
    assert output_problem(gone) == (
        f"its target {tmp_path / 'nodir' / 'x.csv'}: the folder {tmp_path / 'nodir'} does not exist"
    )
    (tmp_path / "a").symlink_to(tmp_path / "b")
    (tmp_path / "b").symlink_to(tmp_path / "a")
    problem = output_problem(tmp_path / "a")
    assert problem is not None and "symbolic link that cannot be followed" in problem
    with pytest.raises(OutputPathError, match="cannot be followed") as err:
        atomic_write(tmp_path / "a", _text("x"))
    assert isinstance(err.value, InvalidInputError) and err.value.name == str(tmp_path / "a")
    assert (tmp_path / "a").is_symlink() and (tmp_path / "b").is_symlink()


@pytest.fixture
def fifo(tmp_path: Path) -> Iterator[tuple[Path, list[bytes]]]:
    """A FIFO with a reader thread that collects what is written into it."""
    if not hasattr(os, "mkfifo"):  # pragma: no cover - Windows
        pytest.skip("no FIFOs on this OS")
    path = tmp_path / "pipe.bin"
    os.mkfifo(path)
    got: list[bytes] = []
    reader = threading.Thread(target=lambda: got.append(path.read_bytes()), daemon=True)
    reader.start()
    yield path, got
    if reader.is_alive():  # nothing opened it for writing: release the reader
        with open(path, "wb"):
            pass
    reader.join(10)


def test_a_fifo_is_written_directly_and_stays_a_fifo(
    fifo: tuple[Path, list[bytes]], tmp_path: Path
) -> None:
    path, got = fifo
    assert output_problem(path) is None
    atomic_write(path, _seeking)  # any format: the file is made whole, then streamed
    assert stat.S_ISFIFO(os.stat(path).st_mode)
    for _ in range(100):
        if got:
            break
        threading.Event().wait(0.05)
    assert got == [b"head tail"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["pipe.bin"]


def test_a_character_device_is_written_directly_never_replaced(tmp_path: Path) -> None:
    null = device(tmp_path, "null")
    assert output_problem(null) is None
    atomic_write(null, _seeking)
    assert stat.S_ISCHR(os.stat(null).st_mode)
    full = device(tmp_path, "full")
    with pytest.raises(OutputWriteError) as err:
        atomic_write(full, _text("x" * 100_000))
    assert str(err.value) == f"cannot write {full}: No space left on device"
    assert err.value.errno == errno.ENOSPC
    assert stat.S_ISCHR(os.stat(full).st_mode)  # a device node still, whoever ran this


def test_a_socket_and_a_block_device_are_refused_untouched(tmp_path: Path) -> None:
    sock_path = tmp_path / "s.csv"
    with socket.socket(socket.AF_UNIX) as sock:
        sock.bind(str(sock_path))
        problem = output_problem(sock_path)
        assert problem is not None and problem.startswith("is a socket: only regular files")
        with pytest.raises(OutputPathError, match="is a socket") as err:
            atomic_write(sock_path, _text("x"))
        assert err.value.name == str(sock_path)
        assert stat.S_ISSOCK(os.stat(sock_path).st_mode)
    blocks = [p for p in Path("/dev").glob("loop*") if stat.S_ISBLK(os.stat(p).st_mode)]
    if blocks:  # the OS's block devices (their content is never opened)
        problem = output_problem(blocks[0])
        assert problem is not None and problem.startswith("is a block device")


def test_a_folder_is_refused(tmp_path: Path) -> None:
    assert output_problem(tmp_path) == "is a folder, not a file"
    with pytest.raises(OutputPathError, match="is a folder"):
        atomic_write(tmp_path, _text("x"))
    link = tmp_path / "to_folder"
    link.symlink_to(tmp_path)
    assert output_problem(link) == f"its target {tmp_path}: is a folder, not a file"


def test_a_folder_where_no_file_can_be_created(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    # /proc takes no new file, whatever the permissions say (root's included).
    problem = output_problem(Path("/proc/x.csv"))
    assert problem is not None and "no file can be created in the folder /proc" in problem
    with pytest.raises(OutputWriteError) as err:
        atomic_write(Path("/proc/x.csv"), _text("x"))
    assert str(err.value).startswith("cannot write /proc/x.csv: ")
    assert ".writing" not in str(err.value) and ".x." not in str(err.value)
    # A folder without write permission (os.access stands in for the OS: root writes anyway).
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o555)
    try:
        if os.access(ro, os.W_OK):
            monkeypatch.setattr(os, "access", lambda *a, **k: False)
        assert output_problem(ro / "o.csv") == f"the folder {ro} is not writable"
    finally:
        ro.chmod(0o755)


def test_write_errors_name_the_callers_path_not_the_temporary_file(tmp_path: Path) -> None:
    out = tmp_path / "o.csv"

    def fails(tmp: Path) -> None:
        raise OSError(errno.ENOSPC, f"No space left on device: '{tmp}'")

    with pytest.raises(OutputWriteError) as err:
        atomic_write(out, fails)
    assert str(err.value) == f"cannot write {out}: No space left on device: '{out}'"
    assert err.value.errno == errno.ENOSPC
    assert list(tmp_path.iterdir()) == []  # no temporary file left


def test_atomic_write_all_renames_nothing_until_every_file_is_written(tmp_path: Path) -> None:
    a, b = tmp_path / "a.md", tmp_path / "b.json"
    a.write_text("old a")
    b.write_text("old b")

    def fails(tmp: Path) -> None:
        raise OSError(errno.EIO, "I/O error")

    with pytest.raises(OutputWriteError, match=f"cannot write {b}: I/O error"):
        atomic_write_all([(a, _text("new a")), (b, fails)])
    assert (a.read_text(), b.read_text()) == ("old a", "old b")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.md", "b.json"]
    atomic_write_all([(a, _text("new a")), (b, _text("new b"))])
    assert (a.read_text(), b.read_text()) == ("new a", "new b")


def test_a_replaced_file_keeps_its_permissions(tmp_path: Path) -> None:
    path = tmp_path / "out.txt"
    path.write_text("old")
    path.chmod(0o600)
    atomic_write(path, lambda tmp: tmp.write_text("new"))
    assert path.read_text() == "new" and stat.S_IMODE(path.stat().st_mode) == 0o600

"""What several subcommands share: the parser class and its :class:`UsageError`, the axis
options (:func:`add_axis_args`, :func:`axis_from_args`), the checks made before any work
(output files and folders, memory), atomic writes and the one-line error and warning
displays."""

from __future__ import annotations

import argparse
import os
import re
import sys
from pathlib import Path
from typing import Any, NoReturn

from .._atomic import atomic_write as atomic_write
from .._atomic import output_problem
from ..axis import Axis

#: The command's name, as its usage lines and messages print it.
PROG = "cruise-smc"


class UsageError(Exception):
    """A command line that cannot be run as written (exit status 2)."""


#: What reads as a negative number, not an option: ``-1``, ``-.5``, ``-1e-3``, ``-inf``,
#: ``-nan`` (argparse alone takes only ``-1`` and ``-.5``, so ``--x0 0 -inf`` was an error).
NEGATIVE_NUMBER = re.compile(
    r"^-(?:(?:\d+\.?\d*|\.\d+)(?:e[-+]?\d+)?|inf|infinity|nan)$", re.IGNORECASE
)


class Parser(argparse.ArgumentParser):
    """An ArgumentParser whose errors are one line on stderr (exit status 2) and which reads
    every negative float (:data:`NEGATIVE_NUMBER`) as a value."""

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self._negative_number_matcher = NEGATIVE_NUMBER

    def error(self, message: str) -> NoReturn:
        """Raise :class:`UsageError` with ``message`` and where to find the usage."""
        raise UsageError(f"{message} (see '{self.prog} --help')")


# -- the axis options of simulate and basin -----------------------------------------------
AXIS_NAMES = ("b", "alpha", "beta")
PHYSICAL_NAMES = ("inertia", "damping", "torque", "cruise_speed")


def add_axis_args(p: argparse.ArgumentParser) -> None:
    """Add the axis options to ``p``: per-unit-inertia or physical parameters."""
    g = p.add_argument_group(
        "axis parameters",
        "Either per-unit-inertia values (--b --alpha --beta [--d]) or physical units (--inertia "
        "--damping --torque --cruise-speed [--disturbance]); default: the torsional plant of "
        "the paper's Example 9 (J = 0.0206 kg m², b^ = 0.05 N m s/rad, 0.1 N m, 1 rad/s).",
    )
    g.add_argument("--b", type=float, help="viscous friction b, 1/s (> 0)")
    g.add_argument("--alpha", type=float, help="control authority, rad/s² (> b*beta + |d|)")
    g.add_argument("--beta", type=float, help="cruise speed, rad/s (> 0)")
    g.add_argument("--d", type=float, help="constant disturbance, rad/s² (default 0)")
    g.add_argument("--inertia", type=float, help="J, kg m² (or mass, kg)")
    g.add_argument("--damping", type=float, help="b^, N m s/rad (or N s/m)")
    g.add_argument("--torque", type=float, help="control torque magnitude, N m (or N)")
    g.add_argument("--cruise-speed", type=float, help="cruise speed, rad/s (or m/s)")
    g.add_argument("--disturbance", type=float, help="disturbance torque, N m (default 0)")


def axis_from_args(ns: argparse.Namespace) -> Axis:
    """The axis the options of :func:`add_axis_args` describe (the torsional plant of the
    paper's Example 9 when none is given).

    Raises
    ------
    UsageError
        Both kinds of parameters given, or one kind given incompletely.
    ValueError
        The parameters break a rule of :class:`~cruise_smc.Axis`.
    """
    axis_given = [n for n in (*AXIS_NAMES, "d") if getattr(ns, n) is not None]
    phys_given = [n for n in (*PHYSICAL_NAMES, "disturbance") if getattr(ns, n) is not None]
    if axis_given and phys_given:
        raise UsageError(
            "give either axis parameters (--b --alpha --beta --d) or physical ones (--inertia "
            "--damping --torque --cruise-speed --disturbance), not both"
        )
    if axis_given:
        missing = [f"--{n}" for n in AXIS_NAMES if getattr(ns, n) is None]
        if missing:
            raise UsageError(f"axis parameters need {' '.join(missing)} as well")
        return Axis(ns.b, ns.alpha, ns.beta, 0.0 if ns.d is None else ns.d)
    if phys_given:
        missing = [f"--{n.replace('_', '-')}" for n in PHYSICAL_NAMES if getattr(ns, n) is None]
        if missing:
            raise UsageError(f"physical parameters need {' '.join(missing)} as well")
        return Axis.from_physical(
            ns.inertia,
            ns.damping,
            ns.torque,
            ns.cruise_speed,
            0.0 if ns.disturbance is None else ns.disturbance,
        )
    from ..reproduce import torsional_axis

    return torsional_axis()


def axis_repr(axis: Axis) -> str:
    """``b=..., alpha=..., beta=..., d=...`` with 10 significant digits."""
    return ", ".join(
        f"{k}={v:.10g}" for k, v in zip(("b", "alpha", "beta", "d"), axis.params, strict=True)
    )


# -- checks before any work ---------------------------------------------------------------
def check_output_file(option: str, path: Path) -> None:
    """Fail before any work when ``path`` (given by ``option``) cannot be written by
    :func:`~cruise_smc._atomic.atomic_write` (:func:`~cruise_smc._atomic.output_problem`):
    a regular file (or none yet) needs a writable folder in which a file can be created, a
    symbolic link is followed to its target, a FIFO or character device must be writable, a
    folder or another special file is refused.

    Raises
    ------
    ValueError
        The rule broken, naming ``option`` and the path.
    """
    problem = output_problem(path)
    if problem is not None:
        raise ValueError(f"{option} {path}: {problem}")


def check_figure_file(option: str, path: Path) -> str:
    """:func:`check_output_file`, and the figure format ``path``'s suffix names, which
    matplotlib must know (checked before any work); return it (for ``savefig(format=)``:
    the format of the path as given, whatever the file it links to or the device).

    Raises
    ------
    ValueError
        No suffix or one matplotlib cannot write, naming ``option`` and the formats it can.
    ImportError
        matplotlib is not installed.
    """
    check_output_file(option, path)
    from ..reproduce.base import _pyplot

    _pyplot()  # matplotlib missing: fail before the work
    from matplotlib.backend_bases import FigureCanvasBase

    formats = sorted(FigureCanvasBase.get_supported_filetypes())
    fmt = path.suffix.lstrip(".").lower()
    if fmt not in formats:
        got = f"the suffix {path.suffix!r} names no figure format" if fmt else "no suffix"
        raise ValueError(
            f"{option} {path}: {got}; the figure's format is that of its suffix, one of "
            f"{', '.join('.' + f for f in formats)}"
        )
    return fmt


def check_output_folder(option: str, path: Path) -> None:
    """Fail before any work when the folder ``path`` (which the command creates with its
    parents when missing) exists but is not a writable folder.

    Raises
    ------
    ValueError
        The rule broken, naming ``option`` and the path.
    """
    if path.exists() and not path.is_dir():
        raise ValueError(f"{option} {path}: exists and is not a folder")
    if path.is_dir() and not os.access(path, os.W_OK | os.X_OK):
        raise ValueError(f"{option} {path}: the folder is not writable")


def memory_limit() -> int | None:
    """This machine's physical memory in bytes (``None`` where the OS does not report it)."""
    try:
        return int(os.sysconf("SC_PAGE_SIZE")) * int(os.sysconf("SC_PHYS_PAGES"))
    except (AttributeError, ValueError, OSError):  # no sysconf (Windows) or no such name
        return None


def check_memory(option: str, what: str, count: int, per_item: int, unit: str) -> None:
    """Fail before any work when ``count`` items of at least ``per_item`` bytes each (a lower
    bound: the arrays the command must hold at once) exceed this machine's memory
    (:func:`memory_limit`).

    Raises
    ------
    ValueError
        Naming ``option``, the bytes needed and the limit.
    """
    need = count * per_item
    limit = memory_limit()
    if limit is not None and need > limit:
        raise ValueError(
            f"{option}: {what} needs at least {need:.3g} bytes of memory ({count} {unit}s x "
            f"{per_item} bytes), more than this machine's {limit:.3g} bytes; use a smaller "
            f"{option}"
        )


# -- writing and reporting ----------------------------------------------------------------
def fail(message: str, status: int) -> int:
    """Print ``message`` as one line ``cruise-smc: error: ...`` on stderr; return ``status``."""
    line = " ".join(str(message).split())  # one line, whatever the message
    print(f"{PROG}: error: {line}", file=sys.stderr)
    return status


def show_warning(
    message: Warning | str,
    category: type[Warning],
    filename: str,
    lineno: int,
    file: Any = None,
    line: str | None = None,
) -> None:
    """A warning shown as one line ``cruise-smc: warning: ...`` on stderr (the signature of
    :func:`warnings.showwarning`)."""
    text = " ".join(str(message).split())
    print(f"{PROG}: warning: {text}", file=sys.stderr if file is None else file)

"""The ``cruise-smc`` command line: reproduce, simulate, basin, sweep, explore, identify, tune.

Every subcommand is a thin layer over the library (no hidden state). Usage errors exit with
status 2, invalid values with status 1; both print one line ``cruise-smc: error: ...`` to
stderr, never a traceback. Everything that can be checked before the work is: every output
path (:func:`cruise_smc._atomic.output_problem`: a writable folder that takes a new file, a
link followed to its target, a FIFO or character device writable, nothing else special) and
a figure's format (its suffix), the optional libraries the outputs need, and the memory the
requested sizes need at least (against this machine's physical memory). Every file is
written through :func:`cruise_smc._atomic.atomic_write`.

Each subcommand is a module of this package that adds its parser (``add_parser``) and holds
the function it runs (``run``): :mod:`~cruise_smc.cli.reproduce`,
:mod:`~cruise_smc.cli.simulate`, :mod:`~cruise_smc.cli.basin`, :mod:`~cruise_smc.cli.sweep`,
:mod:`~cruise_smc.cli.explore`, :mod:`~cruise_smc.cli.identify` and
:mod:`~cruise_smc.cli.tune`; what several of them use is in :mod:`~cruise_smc.cli.base`. The
libraries a subcommand alone needs (matplotlib, the sweep writers, Bokeh, SciPy) are imported
when it runs, so ``cruise-smc --help`` stays fast.
"""

from __future__ import annotations

import argparse
import warnings
from collections.abc import Sequence

from . import basin, explore, identify, reproduce, simulate, sweep, tune
from .base import PROG, Parser, UsageError, fail, show_warning

__all__ = ["build_parser", "main"]


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``cruise-smc`` (all subcommands)."""
    from .. import __version__

    parser = Parser(
        prog=PROG,
        description="Exact event-driven simulation of the cruise-speed sliding-mode controller.",
    )
    parser.add_argument("--version", action="version", version=f"%(prog)s {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    for command in (reproduce, simulate, basin, sweep, explore, identify, tune):
        command.add_parser(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run ``cruise-smc`` with ``argv`` (default ``sys.argv[1:]``); return the exit status.
    Warnings (as filtered) are shown as one line each, ``cruise-smc: warning: ...``."""
    parser = build_parser()
    try:
        with warnings.catch_warnings():
            warnings.showwarning = show_warning
            ns = parser.parse_args(argv)
            status: int = ns.func(ns)
    except UsageError as exc:
        return fail(str(exc), 2)
    except (ValueError, TypeError, OSError, ImportError) as exc:
        return fail(str(exc), 1)
    except MemoryError as exc:  # e.g. numpy's _ArrayMemoryError: "Unable to allocate ..."
        return fail(f"out of memory: {exc or 'an allocation failed'}; use smaller sizes", 1)
    except KeyboardInterrupt:
        return fail("interrupted", 130)
    return status

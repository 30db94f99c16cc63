"""What every step shares: the settings, results and report blocks, the engines, the
number formats and the figure writer (whole or not at all, removed on Ctrl-C)."""

from __future__ import annotations

import contextlib
import math
import signal
import threading
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, cast

import numpy as np
import numpy.typing as npt

from .. import digital as dg
from .._atomic import atomic_write

if TYPE_CHECKING:
    from matplotlib.figure import Figure as MplFigure


FloatArray = npt.NDArray[np.float64]

# ECP Model 220 emulator of the paper's Examples 9-11 (SPEC §5), from the core (smc_core::ecp).
INERTIA = dg.ECP_INERTIA  # kg m²
DAMPING = dg.ECP_DAMPING  # N m s/rad
TORQUE = dg.ECP_TORQUE  # N m
CRUISE_SPEED = dg.ECP_CRUISE_SPEED  # rad/s
torsional_axis = dg.torsional_axis


# -- results and report blocks ------------------------------------------------------------
@dataclass(frozen=True)
class FigureRef:
    """A figure written by a step: its file name (relative to the output folder)."""

    file: str
    caption: str


@dataclass(frozen=True)
class Table:
    """A table of already formatted cells."""

    header: tuple[str, ...]
    rows: tuple[tuple[str, ...], ...]


Block = str | FigureRef | Table


@dataclass(frozen=True)
class StepResult:
    """What one step produced: plain numbers, report blocks, console summary lines."""

    key: str
    title: str
    numbers: dict[str, Any]
    blocks: tuple[Block, ...]
    summary: tuple[str, ...]

    @property
    def figures(self) -> tuple[str, ...]:
        """File names of the figures, in report order."""
        return tuple(b.file for b in self.blocks if isinstance(b, FigureRef))


@dataclass(frozen=True)
class Settings:
    """Where to write and how large to make the computations.

    ``quick`` shrinks grids and sample counts (for tests); the default sizes are those of the
    report. ``seed`` seeds every Monte Carlo estimate.
    """

    out: Path
    quick: bool = False
    seed: int = 2026
    dpi: int = 110

    @property
    def basin_grid(self) -> int:
        """Points per side of the basin map."""
        return 151 if self.quick else 601

    @property
    def mc_samples(self) -> int:
        """Samples of the basin Monte Carlo."""
        return 20_000 if self.quick else 400_000

    @property
    def dense(self) -> int:
        """Samples of the dense curves of a figure."""
        return 1500 if self.quick else 6000

    @property
    def digital_sweep_samples(self) -> int:
        """Runs of each digital sweep (the h-law and the defects)."""
        return 48 if self.quick else 200


#: The engines behind the steps' numbers, as the report names them.
ENGINE_EXACT = (
    "the exact event-driven engine (cruise_smc.simulate: closed-form flows between switching "
    "events)"
)
ENGINE_ROBOT = (
    "the event-driven DOP853 integrator of cruise_smc.robot (switching events located on the "
    "dense output, Filippov sliding on any subset of axes)"
)
ENGINE_DIGITAL = (
    "the sampled-data loop of cruise_smc.digital (zero-order hold; the plant propagated exactly "
    "by closed forms between samples)"
)


@dataclass(frozen=True)
class Step:
    """One entry of the registry: a key, a title, the function that runs it and the engine
    that computes its numbers (one of ``ENGINE_EXACT``, ``ENGINE_ROBOT``, ``ENGINE_DIGITAL``)."""

    key: str
    title: str
    run: Callable[[Settings], StepResult]
    engine: str


def fmt(value: Any) -> str:
    """The report's number format: 6 significant digits, integers and booleans as they are."""
    if isinstance(value, bool | np.bool_):
        return "yes" if value else "no"
    if isinstance(value, int | np.integer):
        return str(int(value))
    v = float(value)
    if math.isnan(v):
        return "-"
    return f"{v:.6g}"


def fmt_ci(est: float, low: float, high: float) -> str:
    """``estimate [low, high]`` with 4 decimals."""
    return f"{est:.4f} [{low:.4f}, {high:.4f}]"


def _pyplot() -> Any:
    try:
        import matplotlib
    except ImportError as exc:
        raise ImportError("the figures need matplotlib: pip install 'cruise_smc[plot]'") from exc
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _save(fig: MplFigure, settings: Settings, name: str) -> str:
    """Write ``fig`` to ``settings.out / name`` whole or not at all
    (:func:`cruise_smc._atomic.atomic_write`), close it, and return ``name``."""
    path = settings.out / name
    fmt = path.suffix.lstrip(".") or "png"
    try:
        atomic_write(path, lambda tmp: fig.savefig(tmp, dpi=settings.dpi, format=fmt))
    finally:
        _pyplot().close(fig)
    if _Running.written is not None:
        _Running.written.append(path)
    return name


class _Running:
    """The :func:`reproduce` call in progress: whether SIGINT arrived (some calls, a Monte
    Carlo sweep, return a partial result on Ctrl-C instead of raising, and such a result must
    not make a step look complete), and the figures the running step wrote (removed if it is
    interrupted; None outside :func:`reproduce`)."""

    seen = False
    written: list[Path] | None = None


@contextlib.contextmanager
def _running() -> Iterator[list[Path]]:
    """Set up :class:`_Running`: record SIGINT and pass it on to the handler in place (on
    the main thread only; elsewhere Python runs no signal handler); yield the list of the
    running step's figures."""
    written: list[Path] = []
    _Running.seen = False
    _Running.written = written
    previous = signal.getsignal(signal.SIGINT)
    watching = threading.current_thread() is threading.main_thread() and callable(previous)
    if watching:
        handler = cast(Callable[[int, Any], Any], previous)

        def watch(signum: int, frame: Any) -> None:
            _Running.seen = True
            handler(signum, frame)

        signal.signal(signal.SIGINT, watch)
    try:
        yield written
    finally:
        if watching:
            signal.signal(signal.SIGINT, previous)
        _Running.seen = False
        _Running.written = None


def _stop_if_interrupted() -> None:
    """Raise ``KeyboardInterrupt`` if SIGINT arrived during this run (a call returned a
    partial result instead of raising): the step cannot complete."""
    if _Running.seen:
        raise KeyboardInterrupt

"""Digital Monte Carlo sweeps: :func:`monte_carlo` over drawn periods, encoders, observers,
friction and noise, its chunks (:func:`run_chunk`) and the :class:`DigitalSweep` it returns."""

from __future__ import annotations

import math
import numbers
import os
import time
import warnings
from collections.abc import Mapping
from dataclasses import dataclass, replace
from typing import TYPE_CHECKING, Any, overload

import numpy as np
import numpy.typing as npt

from .. import _core, driver, memory, sweepstats
from .._validate import count, optional_real, real, real_array, show
from .._validate import threads as _threads
from ..axis import Axis
from ..batch import RunStatus
from ..dataset import DigitalDatasetSweep, check_storage, dataset_bytes, run_sweep
from ..errors import InvalidInputError, InvalidParameterError, InvalidRowsWarning
from ..memory import MemoryBudget
from ..montecarlo import DEFAULT_CHUNK, Choice, Sampler, mass_at
from . import (
    DEFAULT_GAIN,
    DEFAULT_MAX_SAMPLES,
    INPUT_DEFAULTS,
    INPUT_NAMES,
    METRIC_NAMES,
    NOT_RUN,
    OBSERVERS,
    FloatArray,
)
from .parameters import Settings, _check_window, _config

if TYPE_CHECKING:
    import pandas as pd


# --- sweeps -------------------------------------------------------------------------------


@dataclass(frozen=True)
class DigitalSweepOptions:
    """What every run of a digital sweep shares (validated by :func:`monte_carlo`).

    Attributes
    ----------
    t_end : float
        Horizon, s.
    gain, u_max, max_samples, load_fraction, measure
        As in :func:`simulate`.
    window, band : float
        As in :meth:`DigitalTrajectory.metrics`.
    threads : int or None
        Worker threads of the core (``None``: all cores).
    """

    t_end: float
    gain: tuple[float, float] = DEFAULT_GAIN
    u_max: float | None = None
    max_samples: int = DEFAULT_MAX_SAMPLES
    load_fraction: float = 0.5
    measure: str = "motor"
    window: float = 0.5
    band: float = 0.1
    threads: int | None = None


def _noise_seeds(seed: int, start: int, stop: int) -> FloatArray:
    """Noise seed of sample ``i``: a function of ``(seed, i)`` only, below 2**53."""
    mask = 2**53 - 1
    base = (seed * 0x9E3779B97F4A7C15) & mask
    i = np.arange(start, stop, dtype=np.uint64)
    mixed = (np.uint64(base) + i) & np.uint64(mask)
    return np.asarray(mixed, dtype=np.float64)


def _run_batch(
    cols: dict[str, FloatArray],
    metrics: FloatArray,
    status: npt.NDArray[np.uint8],
    options: DigitalSweepOptions,
) -> list[tuple[int, int]]:
    """The core's batch on the input columns (named as :data:`INPUT_NAMES`), with the shared
    settings of ``options``, under the guard: returns the ranges ``(lo, hi)`` of the rows that
    ran (all of them unless Ctrl-C stopped the call; the other rows are untouched). A Ctrl-C
    that reached the call as its last rows finished raises ``KeyboardInterrupt``: the chunk
    looks whole, but the sweep must stop (the chunk is dropped; a resume runs it again)."""
    ran, interrupted = _core.digital_run_batch(
        cols,
        0,
        metrics,
        status,
        t_end=options.t_end,
        gain=options.gain,
        u_max=options.u_max,
        max_samples=options.max_samples,
        load_fraction=options.load_fraction,
        measure=options.measure,
        window=options.window,
        band=options.band,
        flag_invalid=True,
        threads=options.threads,
    )
    if interrupted and sum(hi - lo for lo, hi in ran) == status.size:
        raise KeyboardInterrupt
    return ran


def run_chunk(
    sampler: Sampler,
    options: DigitalSweepOptions,
    start: int,
    stop: int,
    inputs: dict[str, FloatArray] | None = None,
) -> dict[str, Any]:
    """Samples ``start..stop`` of a digital sweep: drawn inputs, metrics and status (a plain
    dict of arrays, picklable for Dask). Invalid rows are flagged, never raised; drawn
    ``counts_per_rev`` are rounded to the nearest integer (the value stored is the one run).
    Ctrl-C stops the chunk (between rows, and inside a run within 1024 periods): the rows
    that did not run have status :data:`NOT_RUN` and NaN metrics.

    Returns
    -------
    dict
        ``in_<name>`` for each uncertain input and one float64 array (``stop - start``,) per
        name of :data:`METRIC_NAMES`, and ``status`` (uint8: 0 ran, 4 invalid row: bad drawn
        inputs, or a drawn period longer than the metrics window ``window * t_end``; 255
        :data:`NOT_RUN`).

    ``inputs``: the chunk's :func:`draw` if already drawn.
    """
    if inputs is None:
        inputs = draw(sampler, start, stop)
    m = stop - start
    metrics = np.full(m * len(METRIC_NAMES), np.nan)
    status = np.full(m, NOT_RUN, dtype=np.uint8)
    cols = {k: np.ascontiguousarray(inputs[k], dtype=np.float64) for k in INPUT_NAMES}
    ran = np.zeros(m, dtype=bool)
    for lo, hi in _run_batch(cols, metrics, status, options):
        ran[lo:hi] = True
    out: dict[str, Any] = {f"in_{k}": inputs[k] for k in sampler.uncertain}
    table = metrics.reshape(m, len(METRIC_NAMES))
    # A period longer than the late window leaves it without a whole period: no bounds.
    short = np.broadcast_to(inputs["period"] > options.window * options.t_end, (m,)) & ran
    table[short] = np.nan
    status[short] = RunStatus.INVALID
    table[:, METRIC_NAMES.index("total_variation")] += 0.0  # 0.0, never -0.0
    out.update({k: table[:, j].copy() for j, k in enumerate(METRIC_NAMES)})
    out["status"] = status
    return out


def draw(sampler: Sampler, start: int, stop: int) -> dict[str, FloatArray]:
    """The input columns of samples ``start..stop``: drawn, ``counts_per_rev`` rounded, and
    the noise seeds (a function of ``(seed, i)``)."""
    inputs = sampler.draw(start, stop)
    if "counts_per_rev" in sampler.uncertain:
        inputs["counts_per_rev"] = np.rint(inputs["counts_per_rev"])
    inputs["seed"] = _noise_seeds(sampler.seed, start, stop)
    return inputs


@dataclass(frozen=True, eq=False)
class DigitalSweep:
    """Inputs and metrics of a digital sweep, returned by :func:`monte_carlo`.

    Attributes
    ----------
    sampler : Sampler
        The inputs' sampler (spec, seed, method).
    options : DigitalSweepOptions
        What the runs shared.
    inputs : dict of str to ndarray (n,)
        The drawn value of each uncertain input (float64, units of the spec).
    metrics : dict of str to ndarray (n,)
        One float64 array per name of :data:`METRIC_NAMES` (units of
        :class:`DigitalMetrics`; NaN for an invalid row).
    status : ndarray (n,), uint8
        0 for a run that reached its horizon, 4 for an invalid row (bad drawn parameters),
        255 (:data:`NOT_RUN`) for a row that did not run (the sweep was interrupted).
    completed : ndarray (n,), bool
        The rows that ran (all True unless the sweep was interrupted; then the others have
        status :data:`NOT_RUN`, NaN inputs and NaN metrics, and every count and quantile
        covers the completed rows only). Pass an interrupted sweep as ``resume=`` to
        :func:`monte_carlo` to finish it.
    """

    sampler: Sampler
    options: DigitalSweepOptions
    inputs: dict[str, FloatArray]
    metrics: dict[str, FloatArray]
    status: npt.NDArray[np.uint8]
    completed: npt.NDArray[np.bool_]
    #: Wall-clock seconds of the call that made it (NaN: unknown).
    seconds: float = math.nan

    @property
    def interrupted(self) -> bool:
        """Whether some rows did not run (Ctrl-C stopped the sweep)."""
        return not bool(self.completed.all())

    @property
    def stopped_by(self) -> str:
        """What ended the sweep: ``"n"`` (every row ran) or ``"interrupt"`` (Ctrl-C)."""
        return "interrupt" if self.interrupted else "n"

    def _repr_html_(self) -> str:
        """The result in a notebook: rows done of the maximum, what stopped it, the 5%, 50%
        and 95% quantiles of the main metrics among the valid rows, the time taken."""
        from .. import _html

        rows = [("valid rows", f"{int(np.count_nonzero(self.valid)):,}")]
        for metric in ("position_bound", "velocity_bound", "switching_frequency"):
            q = self.quantiles(metric)
            rows.append((metric, f"5% {q[0]:.4g}, 50% {q[1]:.4g}, 95% {q[2]:.4g}"))
        return _html.sweep(
            "Digital sweep",
            self.n_completed,
            self.sampler.n,
            self.stopped_by,
            rows,
            self.seconds,
        )

    @property
    def n_completed(self) -> int:
        """Number of rows that ran."""
        return int(np.count_nonzero(self.completed))

    @property
    def valid(self) -> npt.NDArray[np.bool_]:
        """Rows that ran with valid inputs (status 0)."""
        ok: npt.NDArray[np.bool_] = self.status == RunStatus.END
        return ok

    def quantiles(self, metric: str, q: Any = (0.05, 0.5, 0.95)) -> FloatArray:
        """Quantiles ``q`` (in [0, 1]) of ``metric`` over the valid rows (NaN ignored): float64
        array of the shape of ``q``, all NaN (without a warning) when no valid row has a value.

        Raises
        ------
        ValueError
            ``metric`` not in :data:`METRIC_NAMES`, ``q`` outside [0, 1].
        """
        if metric not in self.metrics:
            raise ValueError(f"metric must be one of {METRIC_NAMES}, got {metric!r}")
        qa = np.asarray(q, dtype=np.float64)
        if not np.all((qa >= 0.0) & (qa <= 1.0)):
            raise ValueError(f"q must lie in [0, 1], got {show(q)}")
        vals = self.metrics[metric][self.valid]
        vals = vals[~np.isnan(vals)]
        if vals.size == 0:
            return np.full(qa.shape, np.nan)
        return np.asarray(np.quantile(vals, qa), dtype=np.float64)

    def to_pandas(self) -> pd.DataFrame:
        """One row per completed sample (every sample unless interrupted): the uncertain
        inputs, the metrics and ``status``."""
        import pandas as pd

        cols: dict[str, Any] = dict(self.inputs)
        cols.update(self.metrics)
        cols["status"] = self.status
        df = pd.DataFrame(cols)
        return df if not self.interrupted else df[self.completed]


# The integer-valued inputs of a sweep, and the observer codes that use the gain.
_CODED = ("counts_per_rev", "delay", "observer")
_GAIN_CODES = frozenset((OBSERVERS.index("discrete"), OBSERVERS.index("continuous")))


def _code_value(name: str, v: float | str) -> float:
    """One value of an integer-valued input as its float code (named errors)."""
    if isinstance(v, str):
        if name != "observer":
            raise TypeError(f"{name} values must be numbers, got {show(v)}")
        if v not in OBSERVERS:
            raise ValueError(f"observer must be one of {OBSERVERS}, got {show(v)}")
        return float(OBSERVERS.index(v))
    x = float(v)
    if name == "delay":
        if x not in (0.0, 1.0):
            raise ValueError(f"delay must be 0 or 1 (or a bool), got {show(v)}")
    elif name == "observer":
        if x not in range(len(OBSERVERS)):
            raise ValueError(
                f"observer code must be an integer in 0..{len(OBSERVERS) - 1} (the index in "
                f"{OBSERVERS}), got {show(v)}"
            )
    elif not (x.is_integer() and 0.0 <= x <= 2.0**53):
        raise ValueError(f"counts_per_rev must be an integer >= 0 (0: unquantized), got {show(v)}")
    return x


def _coded(name: str, v: Any) -> Any:
    """A spec entry of ``counts_per_rev``, ``delay`` or ``observer``, checked and mapped to
    numbers: constants and the values of a :class:`Choice`; another distribution only for
    ``counts_per_rev`` (its draws are rounded in :func:`run_chunk`)."""
    if isinstance(v, Choice):
        return Choice(tuple(_code_value(name, x) for x in v.values), v.weights)
    if hasattr(v, "ppf"):
        if name == "counts_per_rev":
            return v
        what = "0 and 1" if name == "delay" else "observer names or codes"
        raise TypeError(
            f"{name} is discrete: draw it from a cruise_smc.montecarlo.Choice over {what}, "
            f"got {type(v).__name__}"
        )
    if isinstance(v, str) or (isinstance(v, bool | np.bool_) and name == "delay"):
        return _code_value(name, v if isinstance(v, str) else float(v))
    if isinstance(v, numbers.Real) and not isinstance(v, bool | np.bool_):
        return _code_value(name, float(v))
    return v  # not a number: the sampler names it


def _check_defects_combine(spec: Mapping[str, Any]) -> None:
    """Coulomb friction and backlash are not modelled together (a run with both is refused):
    refuse a spec whose every row draws both nonzero, warn when some rows may."""
    if not any(hasattr(spec[k], "ppf") for k in ("coulomb", "backlash")):
        return  # two constants: the probe run of _check_shared refuses them
    both = (1.0 - mass_at(spec["coulomb"], 0.0)) * (1.0 - mass_at(spec["backlash"], 0.0))
    rule = "Coulomb friction and backlash cannot be combined (not modelled)"
    if both == 1.0:
        raise ValueError(
            f"inputs coulomb and backlash: {rule}, and every row of this sweep has both "
            "nonzero: make one of them 0 (or a choice that includes 0)"
        )
    if both > 0.0:
        warnings.warn(
            f"inputs coulomb and backlash: {rule}; the rows that draw both nonzero (a "
            f"fraction {both:.3g} of them) get status 4 (invalid)",
            InvalidRowsWarning,
            stacklevel=4,
        )


def _check_shared(sampler: Sampler, options: DigitalSweepOptions) -> None:
    """Validates what every run of a sweep shares, once, with the errors of :func:`simulate`.

    The uncertain entries of the spec are left out: where a check needs one, it takes a value
    with which the check can only fail because of the shared part (the smallest positive
    ``b`` the closed forms can use and the smallest normal ``beta`` for the axis, no defect
    for the probe run), so that only rows that
    their draws make invalid are flagged.
    """
    unc = set(sampler.uncertain)
    c = {k: float(v) for k, v in sampler.spec.items() if k not in unc}
    # The axis (Theorem 5), from its constant parameters.
    if {"b", "alpha", "beta", "d"} - unc:
        tiny, huge = float(np.finfo(np.float64).tiny), float(np.finfo(np.float64).max)
        beta, d = c.get("beta", tiny), c.get("d", 0.0)
        if "b" in c:
            b = c["b"]
            alpha = c.get("alpha", 2.0 * (abs(b) * abs(beta) + abs(d)) + 1.0)
        else:  # the smallest b that keeps the terminal velocities (alpha + |d|)/b finite
            alpha = c.get("alpha", 2.0 * abs(d) + 1.0)
            b = max(tiny, 2.0 * (abs(alpha) / huge + abs(d) / huge))
        Axis(b, alpha, beta, d)
    # The horizon, the period and the bound on the samples.
    period = c.get("period")
    t_end = options.t_end
    h = period if period is not None else (t_end if t_end > 0 else 1.0)
    _core.digital_sample_count(t_end, h, options.max_samples)
    if period is not None and 0.0 < options.window <= 1.0:
        _check_window(options.window, t_end, period)
    # The observer gain, wherever every run uses it.
    obs = sampler.spec["observer"]  # a constant code or a Choice of codes (see _coded)
    codes = {int(x) for x in obs.support} if isinstance(obs, Choice) else {int(obs)}
    if codes <= _GAIN_CODES:
        discrete = codes == {OBSERVERS.index("discrete")}
        _check_gain(sampler, options.gain, period if discrete else None)
    # A one-sample run with the constant defects and the shared settings: the validation of
    # simulate itself (an uncertain defect is absent), then one with backlash for the shared
    # load_fraction (which every sweep checks, as the core's batch does).
    coulomb = c.get("coulomb", 0.0)
    delta = c.get("backlash", 0.0)
    counts = int(c.get("counts_per_rev", 0.0))
    probe = Settings(
        period=h,
        observer="ideal",
        gain=options.gain,
        counts_per_rev=counts or None,
        noise_std=c.get("noise_std", 0.0),
        u_max=options.u_max,
        coulomb=coulomb,
        backlash=delta or None,
        load_fraction=options.load_fraction,
        measure=options.measure,
        max_samples=options.max_samples,
    )
    probe_axis = Axis(1.0, 3.0, 1.0, 0.0)
    for settings in (probe, replace(probe, coulomb=0.0, backlash=1.0)):
        _core.digital_simulate(_config(probe_axis, settings), (0.0, 0.0), h, 0.0, None)
    _check_defects_combine(sampler.spec)
    # The batch's own checks of the shared options (window, band, threads), on no rows.
    cols = {k: np.zeros(1) for k in INPUT_NAMES}
    _run_batch(cols, np.empty(0), np.empty(0, dtype=np.uint8), options)


def _check_gain(sampler: Sampler, gain: tuple[float, float], period: float | None) -> None:
    """The observer stability of :func:`simulate` for a constant ``b``; for a drawn ``b``, an
    error only for a gain unstable at every ``b > 0`` (the core's rule)."""
    b = sampler.spec["b"]
    if "b" not in sampler.uncertain:
        _core.digital_check_gain(float(b), gain, period)
        return
    # The rule (refused only if unstable at every b > 0) is the core's; the median of the
    # draws is where it names the poles.
    median = float(np.asarray(b.ppf(np.array([0.5])), dtype=np.float64)[0])
    _core.digital_check_gain_for_any_b(gain, median)


class _Rows:
    """The in-memory store of a digital sweep (a :class:`~cruise_smc.driver.ChunkStore`):
    every row's inputs, metrics, status and completed mark, not run yet or copies of those of
    the sweep resumed."""

    def __init__(self, sampler: Sampler, resume: DigitalSweep | None) -> None:
        n = sampler.n
        if resume is None:
            self.inputs = {k: np.full(n, np.nan) for k in sampler.uncertain}
            self.metrics = {k: np.full(n, np.nan) for k in METRIC_NAMES}
            self.status = np.full(n, NOT_RUN, dtype=np.uint8)
            self.completed = np.zeros(n, dtype=bool)
        else:
            self.inputs = {k: np.array(v) for k, v in resume.inputs.items()}
            self.metrics = {k: np.array(v) for k, v in resume.metrics.items()}
            self.status = np.array(resume.status)
            self.completed = np.array(resume.completed, dtype=bool)

    def done(self, start: int, stop: int) -> int:
        return int(np.count_nonzero(self.completed[start:stop]))

    def put(self, start: int, stop: int, part: dict[str, Any]) -> bool:
        for k in self.inputs:
            self.inputs[k][start:stop] = part[f"in_{k}"]
        for k in METRIC_NAMES:
            self.metrics[k][start:stop] = part[k]
        self.status[start:stop] = part["status"]
        ran = np.asarray(part["status"]) != NOT_RUN
        self.completed[start:stop] = ran
        return bool(ran.all())

    def discard(self, start: int, stop: int) -> None:
        self.completed[start:stop] = False

    def result(
        self, sampler: Sampler, options: DigitalSweepOptions, started: float
    ) -> DigitalSweep:
        """The :class:`DigitalSweep` of the sweep that ran into this store from the time
        ``started`` (``time.perf_counter``): the rows not run marked so, NaN inputs and
        metrics."""
        not_run = ~self.completed
        self.status[not_run] = NOT_RUN
        for arr in (*self.inputs.values(), *self.metrics.values()):
            arr[not_run] = np.nan
        seconds = time.perf_counter() - started
        return DigitalSweep(
            sampler, options, self.inputs, self.metrics, self.status, self.completed, seconds
        )


@overload
def monte_carlo(
    spec: Mapping[str, Any],
    n: int,
    *,
    seed: int,
    t_end: float,
    method: str = "random",
    gain: Any = DEFAULT_GAIN,
    u_max: float | None = None,
    max_samples: int = DEFAULT_MAX_SAMPLES,
    load_fraction: float = 0.5,
    measure: str = "motor",
    window: float = 0.5,
    band: float = 0.1,
    chunk_size: int = DEFAULT_CHUNK,
    threads: int | None = None,
    client: Any = None,
    resume: DigitalSweep | None = None,
    memory_budget: MemoryBudget = None,
    progress: bool = False,
    rows: bool = True,
    within: Mapping[str, Any] | None = None,
    maps: Any = None,
    journal: Any = None,
    relative_accuracy: float = 0.01,
    dataset: None = None,
    storage_options: None = None,
) -> Any: ...


@overload
def monte_carlo(
    spec: Mapping[str, Any],
    n: int,
    *,
    seed: int,
    t_end: float,
    method: str = "random",
    gain: Any = DEFAULT_GAIN,
    u_max: float | None = None,
    max_samples: int = DEFAULT_MAX_SAMPLES,
    load_fraction: float = 0.5,
    measure: str = "motor",
    window: float = 0.5,
    band: float = 0.1,
    chunk_size: int = DEFAULT_CHUNK,
    threads: int | None = None,
    client: Any = None,
    resume: DigitalSweep | None = None,
    memory_budget: MemoryBudget = None,
    progress: bool = False,
    rows: bool = True,
    within: Mapping[str, Any] | None = None,
    maps: Any = None,
    journal: Any = None,
    relative_accuracy: float = 0.01,
    dataset: str | os.PathLike[str],
    storage_options: Mapping[str, Any] | None = None,
) -> DigitalDatasetSweep: ...


def monte_carlo(
    spec: Mapping[str, Any],
    n: int,
    *,
    seed: int,
    t_end: float,
    method: str = "random",
    gain: Any = DEFAULT_GAIN,
    u_max: float | None = None,
    max_samples: int = DEFAULT_MAX_SAMPLES,
    load_fraction: float = 0.5,
    measure: str = "motor",
    window: float = 0.5,
    band: float = 0.1,
    chunk_size: int = DEFAULT_CHUNK,
    threads: int | None = None,
    client: Any = None,
    resume: DigitalSweep | None = None,
    memory_budget: MemoryBudget = None,
    progress: bool = False,
    rows: bool = True,
    within: Mapping[str, Any] | None = None,
    maps: Any = None,
    journal: Any = None,
    relative_accuracy: float = 0.01,
    dataset: str | os.PathLike[str] | None = None,
    storage_options: Mapping[str, Any] | None = None,
) -> Any:
    """A Monte Carlo sweep of the digital loop with parameters and defects as uncertain
    inputs, through the same :class:`~cruise_smc.montecarlo.Sampler` (seeded blocks, Sobol,
    LHS), chunking and Dask scale-out (``client=``) as :func:`cruise_smc.montecarlo.monte_carlo`.

    ``spec`` maps each of ``x1, x2, b, alpha, beta`` (required) and ``d, target, period,
    counts_per_rev`` (0: unquantized), ``coulomb, backlash`` (0: rigid; with the shared
    ``load_fraction`` and ``measure``), ``noise_std, delay`` (0/1) and ``observer``
    (a name or its code) to a constant or a distribution. Sample ``i``'s noise seed is a
    function of ``(seed, i)``, so the results depend on ``(spec, n, seed, method)`` only.
    Units: those of :func:`simulate` (``period`` in s, ``coulomb`` in rad/s², ``backlash`` in
    rad).

    The integer-valued inputs: ``counts_per_rev`` takes any distribution, its draws rounded
    to the nearest integer (``Uniform(1000, 20000)``: resolutions from 1000 to 20000 counts;
    the rounded value is the one stored in :attr:`DigitalSweep.inputs`); ``delay`` and
    ``observer`` take a :class:`~cruise_smc.montecarlo.Choice` (``Choice((0, 1), (0.8,
    0.2))``, ``Choice(("discrete", "difference"))``: observer names are mapped to their codes,
    the indices in :data:`OBSERVERS`), as may ``counts_per_rev`` (``Choice((4000, 8000))``).

    What every run shares is checked once, before any run, with the errors of
    :func:`simulate`: the options (``t_end``, ``gain`` with its poles named when unstable
    wherever every run uses it, ``u_max``, ``max_samples``, ``load_fraction``, ``measure``,
    ``window``, ``band``, ``threads``) and the constant entries of ``spec`` (the axis, the
    period, the defects and their combinations); only rows made bad by their drawn values
    are flagged invalid (status 4, NaN metrics), as are rows whose drawn period is longer than
    the late window ``window * t_end`` (no whole period to bound).

    Parameters
    ----------
    spec : mapping
        Input name to a float or a :class:`~cruise_smc.montecarlo.Distribution`.
    n : int
        Number of runs.
    seed : int
        Seed of the draws and of the noise.
    t_end : float
        Horizon of every run, s.
    method : {"random", "sobol", "lhs"}
        Sampling method (as :func:`cruise_smc.montecarlo.monte_carlo`).
    gain, u_max, max_samples, load_fraction, measure
        Shared by every run, as in :func:`simulate`. A sweep row's metrics are computed
        period by period without storing its run (constant memory per thread), so
        ``max_samples`` bounds each row's time only; a row beyond it is flagged invalid.
    window, band : float
        Of the metrics (:meth:`DigitalTrajectory.metrics`).
    chunk_size : int
        Runs per chunk (per Dask task with ``client``).
    threads : int, optional
        Core threads per chunk.
    client : dask.distributed.Client, optional
        Run the chunks on a Dask cluster.
    resume : DigitalSweep, optional
        An interrupted sweep of the same ``spec, n, seed, method`` and shared options: its
        completed rows are kept and only the chunks with rows not completed run, so the
        result is bit-identical to an uninterrupted sweep.
    memory_budget : int or str, optional
        Bytes the sweep may hold (its inputs, metrics and one chunk's temporaries), e.g.
        ``"4G"``; default ``CRUISE_SMC_MEMORY_BUDGET`` or 50% of the physical memory
        (:mod:`cruise_smc.memory`). Refused before anything runs, naming ``n``.
    progress : bool
        Show a progress bar over runs (``tqdm.auto``: a terminal or a notebook), as
        :func:`cruise_smc.montecarlo.monte_carlo` does.
    dataset, storage_options : str or path, mapping, optional
        Stream the rows to this folder or fsspec URL (with its filesystem's options), as
        :func:`cruise_smc.montecarlo.monte_carlo` does: the result is then a
        :class:`~cruise_smc.dataset.DigitalDatasetSweep`. Not with ``resume``.
    rows, within, maps, journal, relative_accuracy
        ``rows=False``: statistics only (:class:`~cruise_smc.sweepstats.SweepStats`).

    Returns
    -------
    DigitalSweep or DigitalDatasetSweep
        Ctrl-C stops the sweep (between rows, and inside a run within 1024 periods; on Dask
        the outstanding futures are cancelled) and returns exactly what ran: ``completed``
        marks it, ``interrupted`` is True and the other rows have status :data:`NOT_RUN`.

    Raises
    ------
    ValueError
        Unknown inputs, a required input missing, an unknown observer, a constant
        ``counts_per_rev``, ``delay`` or ``observer`` (or a value of their ``Choice``) that is
        not an integer, 0/1 or a code; bad shared options or constant entries, named as by
        :func:`simulate` (an unstable gain names the poles); a sweep above the memory budget;
        a ``resume`` of another sweep, a ``dataset`` folder refused (as by
        :func:`cruise_smc.montecarlo.monte_carlo`). Invalid drawn rows are flagged, not raised.
    TypeError
        A spec value that is neither a number nor a distribution, a distribution other than a
        ``Choice`` for ``delay`` or ``observer``, ``threads`` not an integer.
    """
    place = check_storage(dataset, storage_options)  # a URL's store, with its options
    sampler = _sampler(spec, n, seed, method)
    options = _sweep_options(
        t_end, gain, u_max, max_samples, load_fraction, measure, window, band, threads
    )
    if count("chunk_size", chunk_size) < 1:
        raise ValueError("chunk_size must be >= 1")
    ask = sweepstats.Request(rows, within, maps, journal, relative_accuracy, None, resume)
    if not ask.rows_kept():
        if dataset is not None:
            raise InvalidInputError("dataset", "rows=False keeps no rows: not with dataset=")
        return _stats(sampler, options, ask, chunk_size, memory_budget, client, progress)
    _check_memory(sampler, chunk_size, dataset is not None, memory_budget)
    if resume is not None:
        driver.check_resume(resume, DigitalSweep, sampler, options, "options")
    _check_shared(sampler, options)
    if type(progress) is not bool:
        raise TypeError(f"progress must be a bool, got {type(progress).__name__}")
    label = "digital sweep" if progress else None
    if place is not None:
        args = (run_chunk, sampler, options, place, chunk_size, client, label, memory_budget)
        return run_sweep(DigitalDatasetSweep, *args, resume=resume)
    started, store = time.perf_counter(), _Rows(sampler, resume)
    driver.run(
        run_chunk,
        sampler,
        options,
        store,
        driver.plan(n, chunk_size),
        client=client,
        progress=label,
    )
    return store.result(sampler, options, started)


def _check_memory(
    sampler: Sampler, chunk_size: int, to_dataset: bool, memory_budget: MemoryBudget
) -> None:
    """Refuse, naming ``n``, a digital sweep whose worst-case memory is above the budget: the
    whole-sweep arrays (inputs, metrics, status, completed), one chunk's uniforms, draws,
    seeds, metrics, status and the copies it returns, and the Latin hypercube design; to a
    dataset, one chunk at a time (never arrays of length ``n``)."""
    n, method = sampler.n, sampler.method
    k, chunk = len(sampler.uncertain), min(chunk_size, n)
    metric_bytes = 8 * len(METRIC_NAMES)
    worst = n * (8 * k + metric_bytes + 2) + chunk * (8 * 3 * k + 8 + 2 * metric_bytes + 1)
    worst += n * 8 * k if method == "lhs" else 0
    if to_dataset:
        worst = dataset_bytes(n, k, chunk, metric_bytes + 1, method)
    memory.check("n", f"a digital sweep of {n} samples", n, -(-worst // n), memory_budget)


def _stats(
    sampler: Sampler,
    options: DigitalSweepOptions,
    ask: Any,
    chunk_size: int,
    memory_budget: MemoryBudget,
    client: Any,
    progress: Any,
) -> Any:
    """:func:`monte_carlo` with ``rows=False`` (its outcomes: the metrics of
    :data:`METRIC_NAMES`): checks, then :func:`cruise_smc.sweepstats.run`."""
    ask.check_stats()
    spec = sweepstats.stats_spec("digital", sampler, ask.within, ask.maps, ask.accuracy)
    k, chunk, metric_bytes = (
        len(sampler.uncertain),
        min(chunk_size, sampler.n),
        8 * len(METRIC_NAMES),
    )
    # One chunk's uniforms, draws, seeds, metrics, status and the copies it returns.
    chunk_bytes = 8 * 3 * k + 8 + 2 * metric_bytes + 1
    in_flight = driver.IN_FLIGHT if client is None else 1
    sweepstats.check_memory(sampler, chunk, chunk_bytes, memory_budget, in_flight)
    _check_shared(sampler, options)
    if type(progress) is not bool:
        raise TypeError(f"progress must be a bool, got {type(progress).__name__}")
    return sweepstats.run(
        run_chunk,
        draw,
        spec,
        sampler,
        options,
        chunk_size,
        journal=ask.journal,
        client=client,
        progress="digital sweep" if progress else None,
    )


def _sweep_options(
    t_end: Any,
    gain: Any = DEFAULT_GAIN,
    u_max: Any = None,
    max_samples: Any = DEFAULT_MAX_SAMPLES,
    load_fraction: Any = 0.5,
    measure: Any = "motor",
    window: Any = 0.5,
    band: Any = 0.1,
    threads: Any = None,
) -> DigitalSweepOptions:
    """The shared options of :func:`monte_carlo` (its keywords), checked for type (the core
    checks the values, ``measure`` among them)."""
    g = real_array("gain", gain, (2,))
    return DigitalSweepOptions(
        t_end=real("t_end", t_end),
        gain=(float(g[0]), float(g[1])),
        u_max=optional_real("u_max", u_max),
        max_samples=count("max_samples", max_samples),
        load_fraction=real("load_fraction", load_fraction, InvalidParameterError),
        measure=measure,
        window=real("window", window),
        band=real("band", band),
        threads=_threads(threads),
    )


def _sampler(spec: Mapping[str, Any], n: int, seed: int, method: str) -> Sampler:
    """The sampler of a digital sweep: ``spec`` with the defaults of :data:`INPUT_DEFAULTS`
    and the integer-valued inputs mapped to codes."""
    full: dict[str, Any] = dict(INPUT_DEFAULTS)
    for k, v in spec.items():
        full[k] = _coded(k, v) if k in _CODED else v
    names = tuple(k for k in INPUT_NAMES if k != "seed")
    return Sampler(
        full,
        seed=seed,
        n=n,
        method=method,
        names=names,
        required=("x1", "x2", "b", "alpha", "beta"),
    )

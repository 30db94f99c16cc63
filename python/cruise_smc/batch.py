"""Many exact runs at once: per-sample outcomes from broadcast numpy arrays (SPEC §4, §6).

The Rust core runs the samples in parallel (rayon, GIL released) and writes straight into
preallocated numpy arrays, chunk by chunk; no events are stored, so memory is that of the
outputs. Each sample is independent, so results do not depend on ``threads`` or chunking.
"""

from __future__ import annotations

import enum
import functools
import math
from collections.abc import Iterator
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
import numpy.typing as npt

from . import _core, memory
from ._tables import code_enum
from ._validate import count, optional_real
from ._validate import threads as threads_arg
from .axis import Axis
from .errors import InvalidInputError, InvalidParameterError
from .memory import MemoryBudget
from .trajectory import DEFAULT_MAX_EVENTS

if TYPE_CHECKING:
    import pandas as pd

FloatArray = npt.NDArray[np.float64]
#: Input names of a batch, in the order the core takes them.
INPUT_NAMES = ("x1", "x2", "b", "alpha", "beta", "d", "target")
#: Samples per call into the core (between calls, Ctrl-C and the progress bar are served).
DEFAULT_CHUNK = 1 << 18


_, _, _GRAD_OUTCOMES, _GRAD_PARAMS = _core.sensitivity_names()
#: Rows of :attr:`BatchResult.gradients`: the outcome times differentiated.
GRADIENT_OUTCOMES: tuple[str, ...] = tuple(_GRAD_OUTCOMES)
#: Columns of :attr:`BatchResult.gradients`:
#: ``("x1_0", "x2_0", "b", "alpha", "beta", "d", "target")``.
GRADIENT_PARAMS: tuple[str, ...] = tuple(_GRAD_PARAMS)
_GRAD_SIZE = len(GRADIENT_OUTCOMES) * len(GRADIENT_PARAMS)
#: Values per sample the core writes: the 4 x 7 gradients, then the four outcomes' flags.
_GRAD_ROW: int = _core.GRADIENT_ROW
#: Bytes per sample of ``run_batch(..., sensitivity=True)``: the core's rows of gradients and
#: flags (float64) and :attr:`BatchResult.gradients` and :attr:`BatchResult.gradient_flags`.
GRADIENT_BYTES: int = 8 * _GRAD_ROW + 8 * _GRAD_SIZE + len(GRADIENT_OUTCOMES)

if TYPE_CHECKING:

    class RunStatus(enum.IntEnum):
        """The type checker's view of the members made from the core's table below."""

        END: RunStatus
        SETTLED: RunStatus
        MAX_EVENTS: RunStatus
        ARRIVED: RunStatus
        INVALID: RunStatus
        NOT_RUN: RunStatus

else:
    RunStatus = code_enum(
        "RunStatus",
        _core.run_status_names(),
        __name__,
        "How one sample of a batch stopped (codes of ``BatchResult.status``, from the core's "
        "table ``smc_core::outcome::RunStatus::ALL``): END, the horizon t_end was reached; "
        "SETTLED, the certified settling test holds; MAX_EVENTS, the max_events guard stopped "
        "it; ARRIVED, stopped at the first arrival in Sigma00 (stop_at_arrival); INVALID, "
        'invalid parameters or state (on_invalid="flag"); NOT_RUN (the Python side\'s mark, '
        "not a core status), not computed (the batch was interrupted).",
        {"NOT_RUN": 255},
    )


@dataclass(frozen=True, eq=False)
class BatchResult:
    """Per-sample outcomes of a batch; every array has the broadcast ``shape`` of the inputs.

    Attributes
    ----------
    basin : ndarray of uint8
        :class:`~cruise_smc.Basin` code of the first landing, 255 if undecided.
    time_to_cruise, cruise_duration, arrival_time, settle_time : ndarray of float64
        Seconds; NaN where it did not happen within the run (no slide, a slide not ended,
        not arrived, not settled). ``cruise_duration`` is the time spent sliding.
    n_switches : ndarray of uint64
        Number of ``switch`` events.
    t_final : ndarray of float64
        Time of the last event, s.
    x1_final, x2_final : ndarray of float64
        Final absolute position and velocity.
    status : ndarray of uint8
        :class:`RunStatus` codes.
    interrupted : bool
        True if Ctrl-C stopped the batch; unfinished samples have status ``NOT_RUN``.
    gradients : ndarray of float64, shape ``shape + (4, 7)``, or None
        With ``run_batch(..., sensitivity=True)``: the exact derivatives of the outcome
        times :data:`GRADIENT_OUTCOMES` (rows: time to cruise, cruise duration, arrival
        time, settle time) with respect to :data:`GRADIENT_PARAMS` (columns: ``x1_0``,
        ``x2_0``, ``b``, ``alpha``, ``beta``, ``d``, ``target``). NaN where the outcome is
        NaN or its derivative does not exist (e.g. the ``x2_0`` and ``beta`` columns of the
        time to cruise of a start on a sliding line, which has a kink there; the ``d``
        column of a settle time with ``d = 0``). ``None`` without ``sensitivity``.
    gradient_flags : ndarray of uint8, shape ``shape + (4,)``, or None
        Per sample and outcome (rows as in ``gradients``), the :class:`SensitivityFlag` bits
        saying why entries of that row are NaN: nonzero exactly when a row of an outcome that
        happened has a NaN entry (``START_ON_SLIDING_LINE``: a start on a sliding line, the
        time to cruise and cruise duration are kinked in ``x2_0`` and ``beta``;
        ``START_ON_SWITCHING``/``START_AT_REST``: a start in ``Sigma00``/at the origin;
        ``SETTLE_D_ZERO``, ``GRAZING``, ``CORNER``, ``COINCIDENT`` as for single runs). 0
        where the outcome itself is NaN or the sample did not run. ``None`` without
        ``sensitivity``.
    """

    basin: npt.NDArray[np.uint8]
    time_to_cruise: FloatArray
    cruise_duration: FloatArray
    arrival_time: FloatArray
    settle_time: FloatArray
    n_switches: npt.NDArray[np.uint64]
    t_final: FloatArray
    x1_final: FloatArray
    x2_final: FloatArray
    status: npt.NDArray[np.uint8]
    interrupted: bool = False
    gradients: FloatArray | None = None
    gradient_flags: npt.NDArray[np.uint8] | None = None

    @property
    def shape(self) -> tuple[int, ...]:
        """Broadcast shape of the inputs."""
        return self.basin.shape

    @property
    def x_final(self) -> FloatArray:
        """Final states, shape ``shape + (2,)`` (a new array)."""
        return np.stack([self.x1_final, self.x2_final], axis=-1)

    def arrays(self) -> Iterator[tuple[str, npt.NDArray[Any]]]:
        """``(name, array)`` for every outcome array."""
        for name in OUTPUT_NAMES:
            yield name, getattr(self, name)

    def to_pandas(self) -> pd.DataFrame:
        """One row per sample (flattened), one column per outcome; needs pandas."""
        try:
            import pandas as pd
        except ImportError as exc:  # pragma: no cover - depends on the environment
            raise ImportError("BatchResult.to_pandas needs pandas: pip install pandas") from exc
        return pd.DataFrame({name: a.reshape(-1) for name, a in self.arrays()})

    def __repr__(self) -> str:
        counts = np.bincount(self.status.reshape(-1), minlength=256)
        st = ", ".join(f"{s.name.lower()}={counts[s]}" for s in RunStatus if counts[s])
        return f"BatchResult(shape={self.shape}, {st}, interrupted={self.interrupted})"


OUTPUT_NAMES = (
    "basin",
    "time_to_cruise",
    "cruise_duration",
    "arrival_time",
    "settle_time",
    "n_switches",
    "t_final",
    "x1_final",
    "x2_final",
    "status",
)


def empty_outputs(n: int) -> dict[str, npt.NDArray[Any]]:
    """Output arrays of ``n`` samples, in the core's order: ``basin`` and ``status`` hold
    "not run" codes, the others are uninitialised until :func:`mark_not_run` or the core
    writes them (so that a large batch does not pay for filling them twice)."""
    out: dict[str, npt.NDArray[Any]] = {name: np.empty(n) for name in OUTPUT_NAMES}
    out["basin"] = np.full(n, 255, dtype=np.uint8)
    out["n_switches"] = np.empty(n, dtype=np.uint64)
    out["status"] = np.full(n, RunStatus.NOT_RUN, dtype=np.uint8)
    return out


def mark_not_run(outs: dict[str, npt.NDArray[Any]], done: npt.NDArray[np.bool_]) -> None:
    """Give the samples not in ``done`` the "not run" values (NaN, 0, 255 codes)."""
    todo = ~done
    if not todo.any():
        return
    # Runs of consecutive samples, filled by slices (a memset each): much faster than a
    # boolean mask on large batches, so that an interrupted call returns at once.
    edges = np.flatnonzero(np.diff(np.concatenate(([0], todo.view(np.int8), [0]))))
    for name, arr in outs.items():
        fill = 255 if name in ("basin", "status") else (0 if arr.dtype.kind == "u" else np.nan)
        for lo, hi in zip(edges[::2], edges[1::2], strict=True):
            arr[lo:hi] = fill


@functools.cache
def output_bytes() -> int:
    """Bytes per sample of the outputs of a batch (every array of :func:`empty_outputs`)."""
    return sum(a.itemsize for a in empty_outputs(1).values())


def _broadcast_shape(arrays: dict[str, npt.NDArray[Any]]) -> tuple[int, ...]:
    """The broadcast shape of the inputs by numpy's rule, also when it is too large for numpy
    to build (the memory budget then refuses it by name, not a broadcast error)."""
    ndim = max((a.ndim for a in arrays.values()), default=0)
    shape = []
    for k in range(ndim):
        dims = {a.shape[k - ndim + a.ndim] for a in arrays.values() if k - ndim + a.ndim >= 0}
        big = dims - {1}
        if len(big) > 1:
            desc = ", ".join(f"{n} {a.shape}" for n, a in arrays.items() if a.size != 1)
            raise InvalidInputError("inputs", f"do not broadcast together: {desc}")
        shape.append(big.pop() if big else (0 if 0 in dims else 1))
    return tuple(shape)


def _input_arrays(
    values: dict[str, Any], names: tuple[str, ...] = INPUT_NAMES
) -> dict[str, npt.NDArray[Any]]:
    """The inputs ``names`` as numpy arrays of real numbers, in the core's order."""
    arrays = {}
    for name in names:
        try:
            a = np.asarray(values[name])
        except ValueError as exc:  # ragged nested sequences
            rule = f"must be a rectangular array of real numbers: {exc}"
            raise InvalidInputError(name, rule) from exc
        if a.dtype == object or a.dtype.kind not in "iuf":
            raise TypeError(f"{name} must be an array of real numbers, got dtype {a.dtype}")
        arrays[name] = a
    return arrays


def prepare_inputs(
    values: dict[str, Any],
    *,
    out_bytes: int = 0,
    memory_budget: MemoryBudget = None,
    size_arg: str = "x1, x2",
    what: str = "a batch",
) -> tuple[tuple[int, ...], list[FloatArray]]:
    """Broadcast the inputs; return the shape and one 1-D float64 array per input.

    A size-1 input stays a 1-element array (a scalar for the core); a full-size C-contiguous
    float64 input is passed as a view (no copy); anything else is materialised. Before
    anything is materialised, the inputs to materialise and ``out_bytes`` of outputs per
    sample are checked against the memory budget (:mod:`cruise_smc.memory`; the refusal
    names ``size_arg``, the argument that sets the size). Then the core refuses non-finite
    values (``BatchInputs::check_finite``), naming the input and the first flat index.
    """
    arrays = _input_arrays(values)
    shape = _broadcast_shape(arrays)
    n = math.prod(shape)
    copied = sum(
        8
        for a in arrays.values()
        if a.size != 1 and not (a.shape == shape and a.dtype == np.float64 and a.flags.c_contiguous)
    )
    shown = " x ".join(map(str, shape)) or "1"
    memory.check(size_arg, f"{what} of shape {shown}", n, out_bytes + copied, memory_budget)
    flat = []
    for a in arrays.values():
        if a.size == 1:
            flat.append(np.asarray(a, dtype=np.float64).reshape(1))
        elif a.shape == shape and a.dtype == np.float64 and a.flags.c_contiguous:
            flat.append(a.reshape(-1))
        else:
            flat.append(np.ascontiguousarray(np.broadcast_to(a, shape), dtype=np.float64).ravel())
    _core.check_finite(tuple(flat))
    return shape, flat


#: One input of :func:`strided_inputs`: a Python float (the same for every sample), or its
#: own values with one element stride per dimension of the shape.
StridedInput = float | tuple[FloatArray, list[int]]


def strided_inputs(
    values: dict[str, Any],
    *,
    out_bytes: int,
    memory_budget: MemoryBudget = None,
    size_arg: str = "x1, x2",
    what: str = "a classification",
) -> tuple[tuple[int, ...], list[StridedInput]]:
    """Broadcast the inputs without making per-sample arrays: the shape and, per input in the
    core's order, a Python float as it is (a 0-d input) or its own values (contiguous
    float64, a copy only if the input is not one already) with one element stride per
    dimension of the shape (0 where it is broadcast, numpy's rule), for the core's strided
    readers. Only ``out_bytes`` per sample are checked against the memory budget; the core's
    reader refuses non-finite values (``smc_core::strided``), naming the input and the first
    flat index that reads one."""
    arrays = _input_arrays(values, tuple(n for n in INPUT_NAMES if type(values[n]) is not float))
    shape = _broadcast_shape(arrays)
    shown = " x ".join(map(str, shape)) or "1"
    memory.check(size_arg, f"{what} of shape {shown}", math.prod(shape), out_bytes, memory_budget)
    out: list[StridedInput] = []
    ndim = len(shape)
    for name in INPUT_NAMES:
        a = arrays.get(name)
        if a is None:
            out.append(values[name])
            continue
        base = np.asarray(a, dtype=np.float64, order="C")  # keeps 0-d inputs 0-d
        lead = [0] * (ndim - base.ndim)
        steps = [s // 8 if n != 1 else 0 for s, n in zip(base.strides, base.shape, strict=True)]
        out.append((base.reshape(-1), lead + steps))
    return shape, out


def _param_values(axis: Axis | None, params: dict[str, Any]) -> dict[str, Any]:
    out = {}
    for name in ("b", "alpha", "beta", "d"):
        value = params[name]
        if value is None:
            if axis is None:
                if name == "d":
                    value = 0.0
                else:
                    raise InvalidParameterError(name, "is required when no axis is given")
            else:
                value = getattr(axis, name)
        out[name] = value
    return out


def run_batch(
    x1: Any,
    x2: Any,
    axis: Axis | None = None,
    *,
    b: Any = None,
    alpha: Any = None,
    beta: Any = None,
    d: Any = None,
    target: Any = 0.0,
    t_end: float | None = None,
    settle_tol: float | None = None,
    stop_at_arrival: bool = False,
    max_events: int = DEFAULT_MAX_EVENTS,
    on_invalid: str = "raise",
    threads: int | None = None,
    chunk_size: int = DEFAULT_CHUNK,
    progress: bool = False,
    memory_budget: MemoryBudget = None,
    sensitivity: bool = False,
) -> BatchResult:
    """Run many samples exactly and return their outcomes.

    Parameters
    ----------
    x1, x2 : array_like of float
        Initial absolute positions (rad or m) and velocities (rad/s or m/s); any shapes that
        broadcast together with the parameters and ``target``.
    axis : Axis, optional
        Default parameters; any of ``b`` (1/s), ``alpha`` (rad/s²), ``beta`` (rad/s), ``d``
        (rad/s²) given as arrays override it (same units as :class:`Axis`).
    target : array_like, default 0.0
        Regulator target per sample (rad or m).
    t_end, settle_tol, max_events
        Stopping rules, as in :func:`cruise_smc.simulate`: horizon in s, settling tolerance
        on ``|x1 - target|`` in rad (or m), event bound; at least one of ``t_end``,
        ``settle_tol`` or ``stop_at_arrival``.
    stop_at_arrival : bool
        Stop each sample at its first arrival in ``Sigma00`` (then the basin is decided).
    on_invalid : {"raise", "flag"}
        ``"raise"``: a ``ValueError`` naming the first invalid row (parameters breaking
        Theorem 5); ``"flag"``: such rows get status ``INVALID`` and NaN outcomes.
    threads : int, optional
        Worker threads (default: all cores). Results do not depend on it.
    chunk_size : int
        Samples per call into the core (a progress bar step; results do not depend on it).
    progress : bool
        Show a tqdm progress bar.
    memory_budget : int or str, optional
        Bytes the outputs (and any inputs to broadcast) may take, e.g. ``"2G"``; default
        ``CRUISE_SMC_MEMORY_BUDGET`` or 50% of the physical memory (:mod:`cruise_smc.memory`).
    sensitivity : bool
        Also return per sample the exact gradients of the time to cruise, cruise duration,
        arrival time and settle time with respect to ``(x1, x2, b, alpha, beta, d,
        target)`` (:attr:`BatchResult.gradients`, 224 more bytes per sample). The target
        column is minus the ``x1`` one (a run depends on ``x1 - target`` only).

    Returns
    -------
    BatchResult
        One array per outcome, each of the broadcast shape of the inputs. Ctrl-C stops the
        batch (signals are checked every 10 ms; no new sample starts once it is seen, so
        the longest running sample bounds the delay) and returns a partial result:
        ``interrupted=True``, every sample that did not run has status ``NOT_RUN`` (NaN
        times, basin 255), every sample with another status ran to its end.

    Raises
    ------
    TypeError
        Non-numeric inputs.
    ValueError
        Inputs that do not broadcast, non-finite inputs, an invalid row (with
        ``on_invalid="raise"``), bad stopping rules, ``threads < 1``, ``chunk_size < 1``,
        outputs above the memory budget (naming ``x1, x2``, the bytes needed and the budget).
    """
    return _run_batch(
        x1,
        x2,
        axis,
        b=b,
        alpha=alpha,
        beta=beta,
        d=d,
        target=target,
        t_end=t_end,
        settle_tol=settle_tol,
        stop_at_arrival=stop_at_arrival,
        max_events=max_events,
        on_invalid=on_invalid,
        threads=threads,
        chunk_size=chunk_size,
        progress=progress,
        memory_budget=memory_budget,
        sensitivity=sensitivity,
    )


def _run_batch(
    x1: Any,
    x2: Any,
    axis: Axis | None = None,
    *,
    b: Any = None,
    alpha: Any = None,
    beta: Any = None,
    d: Any = None,
    target: Any = 0.0,
    t_end: float | None = None,
    settle_tol: float | None = None,
    stop_at_arrival: bool = False,
    max_events: int = DEFAULT_MAX_EVENTS,
    on_invalid: str = "raise",
    threads: int | None = None,
    chunk_size: int = DEFAULT_CHUNK,
    progress: bool = False,
    memory_budget: MemoryBudget = None,
    raise_on_interrupt: bool = False,
    sensitivity: bool = False,
) -> BatchResult:
    """:func:`run_batch`; with ``raise_on_interrupt``, Ctrl-C raises ``KeyboardInterrupt``
    at once instead of filling the samples not run (for callers that would raise anyway)."""
    if axis is not None and not isinstance(axis, Axis):
        raise TypeError(f"axis must be a cruise_smc.Axis or None, got {type(axis).__name__}")
    if on_invalid not in ("raise", "flag"):
        raise InvalidInputError("on_invalid", f"must be 'raise' or 'flag', got {on_invalid!r}")
    n_threads = threads_arg(threads)
    if count("chunk_size", chunk_size) < 1:
        raise InvalidInputError("chunk_size", "must be >= 1")
    params = _param_values(axis, {"b": b, "alpha": alpha, "beta": beta, "d": d})
    t_end_f = optional_real("t_end", t_end)
    tol = optional_real("settle_tol", settle_tol)
    n_max = count("max_events", max_events)
    if type(sensitivity) is not bool:
        raise TypeError(f"sensitivity must be a bool, got {type(sensitivity).__name__}")
    shape, flat = prepare_inputs(
        {"x1": x1, "x2": x2, **params, "target": target},
        out_bytes=output_bytes() + (GRADIENT_BYTES if sensitivity else 0),
        memory_budget=memory_budget,
    )
    n = math.prod(shape)
    named = empty_outputs(n)
    grads = np.full(n * _GRAD_ROW, np.nan) if sensitivity else None
    # Exactly the samples the core reports as run; the others become NOT_RUN.
    done = np.zeros(n, dtype=bool)
    interrupted = False
    bar = _progress(n) if progress else None
    inputs = tuple(flat)
    try:
        for start in range(0, n, chunk_size):
            stop = min(n, start + chunk_size)
            res = _core.run_batch(
                inputs,
                start,
                stop - start,
                t_end=t_end_f,
                settle_tol=tol,
                stop_at_arrival=bool(stop_at_arrival),
                max_events=n_max,
                flag_invalid=on_invalid == "flag",
                threads=n_threads,
                gradients=grads is not None,
            )
            for name, out in named.items():
                out[start:stop] = getattr(res, name)
            if grads is not None and res.gradients is not None:
                grads[start * _GRAD_ROW : stop * _GRAD_ROW] = res.gradients
            for lo, hi in res.ran:
                done[start + lo : start + hi] = True
            if bar is not None:
                bar.update(res.count)
            interrupted = res.interrupted
            if interrupted:
                if raise_on_interrupt:
                    raise KeyboardInterrupt
                break
    except KeyboardInterrupt:  # between two calls into the core, or raise_on_interrupt
        if raise_on_interrupt:
            raise
        interrupted = True
    finally:
        if bar is not None:
            bar.close()
    mark_not_run(named, done)
    shaped = {name: named[name].reshape(shape) for name in OUTPUT_NAMES}
    for arr in shaped.values():
        arr.setflags(write=False)
    gradients, flags = _split_gradients(grads, shape)
    return BatchResult(**shaped, interrupted=interrupted, gradients=gradients, gradient_flags=flags)


def _split_gradients(
    rows: FloatArray | None, shape: tuple[int, ...]
) -> tuple[FloatArray | None, npt.NDArray[np.uint8] | None]:
    """The core's rows (``_GRAD_ROW`` values per sample: 4 x 7 gradients, then 4 flags as
    small integers) as :attr:`BatchResult.gradients` and :attr:`BatchResult.gradient_flags`.
    Samples not run keep NaN gradients (the rows start filled with it) and flags 0."""
    if rows is None:
        return None, None
    r = rows.reshape(-1, _GRAD_ROW)
    k = len(GRADIENT_OUTCOMES)
    gradients = np.ascontiguousarray(r[:, :_GRAD_SIZE]).reshape(*shape, k, len(GRADIENT_PARAMS))
    flags = np.nan_to_num(r[:, _GRAD_SIZE:], nan=0.0).astype(np.uint8).reshape(*shape, k)
    gradients.setflags(write=False)
    flags.setflags(write=False)
    return gradients, flags


def _progress(total: int) -> Any:
    from tqdm.auto import tqdm

    return tqdm(total=total, unit="sample", unit_scale=True, desc="cruise_smc")

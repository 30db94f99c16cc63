"""Type and shape checks at the Python boundary.

Numeric rules (b > 0, t_end >= 0, ...) are decided by the Rust core, which names the argument
and the rule; this module only makes sure values *are* real numbers and arrays of the right
shape, raising ``TypeError`` (not a number) or :class:`~cruise_smc.InvalidInputError` (not
finite, wrong shape; :class:`~cruise_smc.InvalidParameterError` for a model parameter), each
naming the argument.
"""

from __future__ import annotations

import math
import numbers
import reprlib
from typing import Any

import numpy as np
import numpy.typing as npt

from . import _core
from .errors import InvalidArgumentError, InvalidInputError


def real(name: str, value: Any, error: type[InvalidArgumentError] = InvalidInputError) -> float:
    """``value`` as a finite float; ``TypeError`` if it is not a real number, ``error`` if it
    is not finite."""
    if type(value) is float and math.isfinite(value):  # the common case, without ABC checks
        return value
    if isinstance(value, bool | np.bool_) or not isinstance(value, numbers.Real):
        raise TypeError(f"{name} must be a real number, got {type(value).__name__}")
    out = float(value)
    if not np.isfinite(out):
        raise error(name, f"must be finite, got {out}")
    return out


class _Plain(reprlib.Repr):
    """:func:`show`'s bounded repr: numpy scalars as the Python numbers they hold."""

    def __init__(self) -> None:
        super().__init__()
        self.maxstring = self.maxother = 60
        self.maxlevel, self.maxlist, self.maxtuple, self.maxdict = 3, 8, 8, 6

    def repr1(self, x: Any, level: int) -> str:
        if isinstance(x, np.generic):
            x = x.item()
        if isinstance(x, np.ndarray):
            return self.repr_list(x.flat[: self.maxlist + 1].tolist(), level)
        return super().repr1(x, level)


_PLAIN = _Plain()


def show(value: Any) -> str:
    """``value`` for an error message: numbers as plain Python numbers (``0.2``, never
    ``np.float64(0.2)``), containers element by element, and at most a few dozen characters
    however large the value (no full ``repr`` of unbounded input is ever built)."""
    return _PLAIN.repr(value)


def optional_real(name: str, value: Any) -> float | None:
    """``None`` or :func:`real`."""
    return None if value is None else real(name, value)


#: Largest count the core accepts (u64).
MAX_COUNT = 2**64 - 1


def count(name: str, value: Any) -> int:
    """A non-negative integer that fits the core's u64 (bool rejected)."""
    if type(value) is int and 0 <= value <= MAX_COUNT:  # the common case, without ABC checks
        return value
    if isinstance(value, bool | np.bool_) or not isinstance(value, numbers.Integral):
        raise TypeError(f"{name} must be an integer, got {type(value).__name__}")
    out = int(value)
    if out < 0:
        raise InvalidInputError(name, f"must be >= 0, got {out}")
    if out > MAX_COUNT:
        raise InvalidInputError(name, f"must be <= 2**64 - 1, got {out}")
    return out


def real_array(name: str, value: Any, shape: tuple[int | None, ...]) -> npt.NDArray[np.float64]:
    """A finite float64 array of ``shape`` (``None`` = any length); ``TypeError`` on dtype."""
    try:
        arr = np.asarray(value)
    except ValueError as exc:  # ragged nested sequences
        raise InvalidInputError(
            name, f"must be a rectangular array of real numbers: {exc}"
        ) from exc
    if arr.dtype == object or arr.dtype.kind not in "iuf":
        raise TypeError(f"{name} must be an array of real numbers, got dtype {arr.dtype}")
    if arr.ndim != len(shape) or any(
        want is not None and got != want for got, want in zip(arr.shape, shape, strict=True)
    ):
        want_s = "(" + ", ".join("n" if w is None else str(w) for w in shape)
        want_s += ",)" if len(shape) == 1 else ")"
        raise InvalidInputError(name, f"must have shape {want_s}, got {arr.shape}")
    out = np.ascontiguousarray(arr, dtype=np.float64)
    if not np.all(np.isfinite(out)):
        raise InvalidInputError(name, "must be finite, got non-finite values")
    return out


def threads(value: Any) -> int | None:
    """``None`` (all cores) or a thread count the core accepts (``1..=MAX_THREADS``)."""
    if value is None:
        return None
    if isinstance(value, bool | np.bool_) or not isinstance(value, numbers.Integral):
        raise TypeError(f"threads must be an integer, got {type(value).__name__}")
    n = int(value)
    _core.check_threads(n)  # the rule is the core's
    return n

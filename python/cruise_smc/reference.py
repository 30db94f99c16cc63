"""References ``xd(t)`` with their first two derivatives, for tracking (Corollary 7)."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from ._validate import real
from .errors import InvalidInputError

FloatArray = npt.NDArray[np.float64]
TimeFunction = Callable[[FloatArray], npt.ArrayLike]


@dataclass(frozen=True)
class Reference:
    """A reference trajectory ``xd(t)`` given with ``xd'(t)`` and ``xd''(t)``.

    Each callable takes a float64 array of times (s) and returns an array of the same shape
    (position units, position/s, position/s²). With the tracking law
    ``u = -alpha*sign(beta*sgn(x1 - xd) + x2 - xd') + b*xd' + xd''`` the error
    ``e = x - (xd, xd')`` obeys exactly the regulator dynamics, so the exact engine applies.

    Raises
    ------
    TypeError
        A field is not callable.
    ValueError
        When evaluated: a callable returned values of the wrong shape or non-finite values.
    """

    position: TimeFunction
    velocity: TimeFunction
    acceleration: TimeFunction

    def __post_init__(self) -> None:
        for name in ("position", "velocity", "acceleration"):
            if not callable(getattr(self, name)):
                raise TypeError(f"Reference.{name} must be callable")

    def __reduce__(self) -> tuple[Any, tuple[TimeFunction, TimeFunction, TimeFunction]]:
        # Loaded through the constructor and its checks.
        return (type(self), (self.position, self.velocity, self.acceleration))

    @classmethod
    def cosine(cls, amplitude: float = 1.0, omega: float = 1.0) -> Reference:
        """``xd(t) = amplitude * cos(omega t)`` (Example 11: amplitude 1, omega 1 rad/s)."""
        a = real("amplitude", amplitude)
        w = real("omega", omega)
        return cls(
            position=_Cosine(a, w, 0),
            velocity=_Cosine(a, w, 1),
            acceleration=_Cosine(a, w, 2),
        )

    @classmethod
    def constant(cls, value: float) -> Reference:
        """The constant target ``xd(t) = value`` (the regulator)."""
        v = real("value", value)
        return cls(_Cosine(v, 0.0, 0), _Cosine(0.0, 0.0, 0), _Cosine(0.0, 0.0, 0))

    def evaluate(self, t: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
        """``(xd, xd', xd'')`` at the times ``t``, validated."""
        out = []
        for name in ("position", "velocity", "acceleration"):
            fn = getattr(self, name)
            vals = np.asarray(fn(t), dtype=np.float64)
            if vals.shape != t.shape:
                vals = np.broadcast_to(vals, t.shape) if vals.ndim == 0 else vals
            if vals.shape != t.shape:
                raise InvalidInputError(
                    f"Reference.{name}",
                    f"must return an array of shape {t.shape}, got {vals.shape}",
                )
            if not np.all(np.isfinite(vals)):
                raise InvalidInputError(f"Reference.{name}", "returned non-finite values")
            out.append(np.array(vals, dtype=np.float64))
        return out[0], out[1], out[2]


@dataclass(frozen=True)
class _Cosine:
    """The ``order``-th derivative of ``amplitude*cos(omega t)`` (picklable, vectorized)."""

    amplitude: float
    omega: float
    order: int

    def __post_init__(self) -> None:
        object.__setattr__(self, "amplitude", real("amplitude", self.amplitude))
        object.__setattr__(self, "omega", real("omega", self.omega))
        if type(self.order) is not int or self.order not in (0, 1, 2):
            raise InvalidInputError("order", f"must be 0, 1 or 2, got {self.order!r}")

    def __reduce__(self) -> tuple[Any, tuple[float, float, int]]:
        # Loaded through the constructor and its checks.
        return (_Cosine, (self.amplitude, self.omega, self.order))

    def __call__(self, t: FloatArray) -> FloatArray:
        a, w = self.amplitude, self.omega
        phase = w * np.asarray(t, dtype=np.float64)
        if self.order == 0:
            return np.asarray(a * np.cos(phase), dtype=np.float64)
        if self.order == 1:
            return np.asarray(-a * w * np.sin(phase), dtype=np.float64)
        return np.asarray(-a * w * w * np.cos(phase), dtype=np.float64)

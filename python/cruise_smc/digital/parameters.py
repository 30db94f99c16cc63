"""The parameters of a digital run: the :class:`Settings` of the loop (period, encoder, observer,
delay, saturation, friction, backlash), their checks, the observer's poles, the predicted
ultimate bounds of the sampled relay and the ECP 220 torsional axis."""

from __future__ import annotations

from dataclasses import dataclass, fields
from typing import TYPE_CHECKING, Any

import numpy as np
import numpy.typing as npt

from .. import _core
from .._validate import count, optional_real, real, real_array
from ..axis import Axis
from ..errors import InvalidInputError, InvalidParameterError
from . import (
    DEFAULT_GAIN,
    DEFAULT_MAX_SAMPLES,
    ECP_CRUISE_SPEED,
    ECP_DAMPING,
    ECP_INERTIA,
    ECP_PERIOD,
    ECP_TORQUE,
    OBSERVERS,
    FloatArray,
)

if TYPE_CHECKING:
    pass


def _check_window(window: float, t_end: float, period: float) -> None:
    """The metrics' late window must hold a whole period: ``window * t_end >= period``."""
    if window * t_end < period:
        raise InvalidInputError(
            "window",
            f"shorter than one period: window * t_end = {window * t_end:g} s < "
            f"period = {period:g} s (the bounds would cover no sample); use a larger window",
        )


def _times(times: Any) -> FloatArray:
    """``times`` as a float64 array of at least one dimension (named errors)."""
    try:
        ts = np.asarray(times)
    except ValueError as exc:  # ragged nested sequences
        raise InvalidInputError(
            "times", f"must be a scalar or 1-D array of real numbers: {exc}"
        ) from exc
    if ts.dtype == object or ts.dtype.kind not in "iuf":
        raise TypeError(f"times must be real numbers, got dtype {ts.dtype}")
    return np.atleast_1d(np.asarray(ts, dtype=np.float64))


@dataclass(frozen=True)
class Settings:
    """The digital implementation of a run (validated by the core when it runs; built by
    :func:`simulate` from its keyword arguments, which document each field).

    Attributes
    ----------
    period : float
        Sample period ``h``, s.
    observer : str
        One of :data:`OBSERVERS`.
    gain : (float, float)
        Observer gain ``(k1, k2)``, 1/s and 1/s².
    counts_per_rev : int or None
        Encoder resolution (``None``: unquantized; :func:`simulate` maps 0 to ``None``).
    noise_std : float
        Standard deviation of the position noise, rad (or m).
    seed : int
        Noise seed actually used.
    delay : bool
        One-sample computation delay.
    u_max : float or None
        Saturation of ``|u|``, rad/s² (axis units).
    coulomb : float
        Coulomb friction level ``Fc``, rad/s² (axis units).
    backlash : float or None
        Dead-zone half-width, rad (``None``: the rigid axis).
    load_fraction : float
        The load's share of the inertia, in (0, 1) (with backlash).
    measure : str
        ``"motor"`` or ``"load"``: the body the encoder measures (with backlash).
    max_samples : int
        Bound on the number of samples.
    """

    period: float = ECP_PERIOD
    observer: str = "discrete"
    gain: tuple[float, float] = DEFAULT_GAIN
    counts_per_rev: int | None = None
    noise_std: float = 0.0
    seed: int = 0
    delay: bool = False
    u_max: float | None = None
    coulomb: float = 0.0
    backlash: float | None = None
    load_fraction: float = 0.5
    measure: str = "motor"
    max_samples: int = DEFAULT_MAX_SAMPLES


def _config(axis: Axis, settings: Settings) -> _core.DigitalConfig:
    """The core's configuration of a run of ``axis`` with ``settings`` (the observer and the
    measured body parsed, the axis and the backlash checked by the core; the rest is checked
    when the run starts)."""
    return _core.DigitalConfig(
        b=axis.b,
        alpha=axis.alpha,
        beta=axis.beta,
        d=axis.d,
        **{f.name: getattr(settings, f.name) for f in fields(settings)},
    )


def _settings(
    period: Any,
    observer: Any,
    gain: Any,
    counts_per_rev: Any,
    noise_std: Any,
    seed: Any,
    delay: Any,
    u_max: Any,
    coulomb: Any,
    backlash: Any,
    load_fraction: Any,
    measure: Any,
    max_samples: Any,
) -> Settings:
    if not isinstance(observer, str):
        raise TypeError(f"observer must be a string, got {type(observer).__name__}")
    if observer not in OBSERVERS:
        raise InvalidInputError("observer", f"must be one of {OBSERVERS}, got {observer!r}")
    g = real_array("gain", gain, (2,))
    counts = None if counts_per_rev is None else count("counts_per_rev", counts_per_rev)
    counts = counts or None  # 0: unquantized, as in a sweep
    if seed is None:
        seed_i = int(np.random.SeedSequence().generate_state(1, np.uint64)[0])
    else:
        seed_i = count("seed", seed)
    if not isinstance(delay, bool | np.bool_):
        raise TypeError(f"delay must be a bool, got {type(delay).__name__}")
    return Settings(
        period=real("period", period),
        observer=observer,
        gain=(float(g[0]), float(g[1])),
        counts_per_rev=counts,
        noise_std=real("noise_std", noise_std),
        seed=seed_i,
        delay=bool(delay),
        u_max=optional_real("u_max", u_max),
        coulomb=real("coulomb", coulomb, InvalidParameterError),
        backlash=None if backlash is None else real("backlash", backlash, InvalidParameterError),
        load_fraction=real("load_fraction", load_fraction, InvalidParameterError),
        measure=measure,
        max_samples=count("max_samples", max_samples),
    )


def observer_poles(
    b: float | Axis, gain: Any = DEFAULT_GAIN, period: float | None = None
) -> tuple[npt.NDArray[np.complex128], npt.NDArray[np.complex128] | None]:
    """Poles of ``A - K C`` (roots of ``l² + (k1 + b) l + k1 b + k2``) and, with a period,
    those of the discretized observer ``exp(l h)``.

    Parameters
    ----------
    b : float or Axis
        Viscous coefficient ``b > 0``, 1/s (or the axis whose ``b`` to use).
    gain : (k1, k2)
        Observer gain, 1/s and 1/s² (unstable gains are allowed: this is the diagnostic).
    period : float, optional
        Sample period ``h > 0``, s.

    Returns
    -------
    (ndarray (2,), ndarray (2,) or None)
        complex128 poles of the continuous observer (1/s) and, with ``period``, of the
        discrete one (dimensionless; inside the unit disc when stable).

    Raises
    ------
    ValueError
        ``b`` or ``period`` not finite and > 0, ``gain`` not two finite numbers (named).
    TypeError
        ``b``, ``period`` or ``gain`` not real numbers.
    """
    bb = b.b if isinstance(b, Axis) else real("b", b, InvalidParameterError)
    g = real_array("gain", gain, (2,))
    h = optional_real("period", period)
    poles = _core.digital_observer_poles(bb, (float(g[0]), float(g[1])), h)
    disc = poles.discrete
    return np.array(poles.continuous), None if disc is None else np.array(disc)


def sampled_law(axis: Axis, period: float) -> dict[str, float]:
    """The energy-balance law of the sampled relay's ultimate bounds
    (docs/theory/sampled_scaling.md; computed by the core): ``position`` ``3 alpha h/(4 b)``
    (rad), ``velocity`` ``v = alpha sqrt(3 h/(2 b))`` (rad/s) and ``switching_frequency``
    ``alpha/(2 v)`` (Hz), for the axis' ``b`` and ``alpha`` and the period ``h`` (s).

    Raises
    ------
    ValueError
        ``period`` not finite and > 0 (named).
    TypeError
        ``axis`` not a :class:`~cruise_smc.Axis`, ``period`` not a real number.
    """
    if not isinstance(axis, Axis):
        raise TypeError(f"axis must be a cruise_smc.Axis, got {type(axis).__name__}")
    law = _core.digital_sampled_law(axis.b, axis.alpha, real("period", period))
    return {
        "position": law.position,
        "velocity": law.velocity,
        "switching_frequency": law.switching_frequency,
    }


def torsional_axis() -> Axis:
    """The ECP 220 torsional axis of Examples 9-11 (inertia :data:`ECP_INERTIA` kg m², damping
    :data:`ECP_DAMPING` N m s/rad, torque :data:`ECP_TORQUE` N m, cruise speed
    :data:`ECP_CRUISE_SPEED` rad/s: the core's constants), in axis units ``b = 2.427`` 1/s and
    ``alpha = 4.854`` rad/s²."""
    return Axis.from_physical(
        inertia=ECP_INERTIA, damping=ECP_DAMPING, torque=ECP_TORQUE, cruise_speed=ECP_CRUISE_SPEED
    )

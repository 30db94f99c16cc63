"""The digital implementation: sampled-data control with zero-order hold (issue 5).

The controller runs at the sampling instants ``t_k = k h`` on the measured angle
``y_k = q round(x1(t_k)/q) + n_k`` (encoder with ``q = 2 pi / counts_per_rev``, optional
seeded Gaussian noise) and a speed estimate, computes the tracking law of Corollary 7
``u_k = -alpha sign(beta sgn(y_k - xd) + v_k - xd') + b xd' + xd''`` (``sign(0) = 0``),
saturates it, and holds it until the next sample (or, with ``delay=True``, applies it one
period later). Between samples the plant ``x1' = x2``, ``x2' = -b x2 + u + d - Fc sgn(x2)``
(Coulomb friction with sticking while ``|u + d| <= Fc``) is propagated exactly by closed
forms: there is no integration error.

Speed estimates (``observer=``): ``"discrete"`` (the Example 10 observer
``xh' = A xh + B u + K (y - xh1)`` discretized exactly with ``u`` and ``y`` held),
``"continuous"`` (the same observer on the true unquantized angle ``x1(t)``, integrated
exactly with the plant), ``"difference"`` (``(y_k - y_{k-1})/h``) and ``"ideal"`` (the true
speed). Every observer starts at ``(y_0, 0)``.

In the final phase the loop is a sampled relay on position; its ultimate bounds scale as
``|x1 - xd| ~ 3 alpha h / (4 b)`` and ``|x2| ~ alpha sqrt(3 h / (2 b))`` (see
``docs/theory/sampled_scaling.md``).

Backlash (``backlash=delta``): a two-inertia axis, motor (inertia share ``1 - r``) driven by
``u`` and load (share ``r = load_fraction``) behind a dead zone of half-width ``delta``, both
with the viscous coefficient ``b``; the contact is rigid and perfectly inelastic (velocities
become the momentum average when the gap closes; the limit of a stiff, critically damped
contact, which keeps every mode a closed form). The encoder measures ``measure="motor"``
(default, collocated) or ``"load"``; ``x`` holds that body, ``other`` the other one. Coulomb
friction and backlash are not combined.
"""

from __future__ import annotations

import numbers
import warnings
from collections.abc import Mapping
from dataclasses import dataclass, replace
from typing import TYPE_CHECKING, Any

import numpy as np
import numpy.typing as npt

from . import _core, memory
from ._validate import count, optional_real, real, real_array
from ._validate import threads as _threads
from .axis import Axis
from .errors import InvalidRowsWarning
from .memory import MemoryBudget
from .montecarlo import DEFAULT_CHUNK, Choice, Sampler, _check_resume, _chunks, mass_at
from .reference import Reference

if TYPE_CHECKING:
    import pandas as pd
    from matplotlib.figure import Figure

__all__ = [
    "BYTES_PER_SAMPLE",
    "DEFAULT_GAIN",
    "DEFAULT_MAX_SAMPLES",
    "ECP_COUNTS",
    "ECP_CRUISE_SPEED",
    "ECP_DAMPING",
    "ECP_INERTIA",
    "ECP_PERIOD",
    "ECP_TORQUE",
    "INPUT_DEFAULTS",
    "INPUT_NAMES",
    "METRIC_NAMES",
    "NOT_RUN",
    "OBSERVERS",
    "DigitalMetrics",
    "DigitalSweep",
    "DigitalSweepOptions",
    "DigitalTrajectory",
    "Settings",
    "example10",
    "example11",
    "monte_carlo",
    "observer_poles",
    "plot_regulation",
    "plot_tracking",
    "run_chunk",
    "simulate",
    "torsional_axis",
]

FloatArray = npt.NDArray[np.float64]
#: The inertia ``J`` of the ECP Model 220 torsional plant of Examples 9-11, kg m² (SPEC §5;
#: from the core, ``smc_core::ecp``, as are the other ``ECP_`` constants).
ECP_INERTIA: float = _core.ECP_INERTIA
#: The viscous damping ``b^`` of the ECP 220 torsional plant, N m s/rad (SPEC §5).
ECP_DAMPING: float = _core.ECP_DAMPING
#: The control torque magnitude of Example 9, N m (SPEC §5).
ECP_TORQUE: float = _core.ECP_TORQUE
#: The cruise speed ``beta`` of Example 9, rad/s (SPEC §5).
ECP_CRUISE_SPEED: float = _core.ECP_CRUISE_SPEED
#: The ECP Model 220 controller period, s (SPEC §5; from the core).
ECP_PERIOD: float = _core.ECP_PERIOD
#: The ECP Model 220 encoder resolution in counts per revolution (SPEC §5; from the core), a
#: quantization step ``q = 2 pi / ECP_COUNTS = 3.93e-4`` rad.
ECP_COUNTS: int = _core.ECP_COUNTS_PER_REV
#: Example 10's observer gain ``K = (k1, k2)``, in 1/s and 1/s² (from the core; poles of
#: ``A - K C`` at about -49.9 and -75.1 1/s for the torsional ``b = 2.427`` 1/s).
DEFAULT_GAIN: tuple[float, float] = _core.ECP_OBSERVER_GAIN
#: Default bound on the samples of one run (beyond it, :func:`simulate` raises ``ValueError``
#: naming the samples and bytes needed; from the core). A stored run holds about 113 bytes
#: per sample (129 with backlash; :data:`BYTES_PER_SAMPLE`), so the default caps one
#: trajectory near 230 MB; a sweep computes its metrics period by period without storing the
#: run, so there the bound limits time only.
DEFAULT_MAX_SAMPLES: int = _core.DIGITAL_DEFAULT_MAX_SAMPLES
#: Bytes the core holds per sample of a stored run without backlash (16 more with backlash);
#: the numpy arrays of :class:`DigitalTrajectory`, made on first access, add about as much.
BYTES_PER_SAMPLE: int = _core.DIGITAL_BYTES_PER_SAMPLE
#: ``METRIC_NAMES`` are the fields of :class:`DigitalMetrics` in the order of the sweep
#: columns (:attr:`DigitalSweep.metrics`); ``OBSERVERS`` are the speed estimates accepted by
#: ``observer=``, ``("discrete", "continuous", "difference", "ideal")``, and a sweep encodes
#: an observer as its index in that tuple.
METRIC_NAMES, OBSERVERS = (tuple(n) for n in _core.digital_names())
#: Input columns of a digital sweep (:func:`monte_carlo`), in the order the core reads them;
#: ``seed`` (the per-sample noise seed) is derived, never given in the spec.
INPUT_NAMES: tuple[str, ...] = tuple(_core.digital_input_names())
#: Status of a sweep row that did not run (the sweep was interrupted), as
#: ``cruise_smc.RunStatus.NOT_RUN``; 0 is a run that reached its horizon, 4 an invalid row.
NOT_RUN = 255
#: Defaults of the digital sweep inputs that are not required (``period`` in s,
#: ``counts_per_rev = 0``: unquantized, as in :func:`simulate`; ``backlash = 0``: rigid,
#: ``delay`` 0 or 1, ``observer`` the index in :data:`OBSERVERS` of ``"discrete"``).
INPUT_DEFAULTS: dict[str, float] = {
    "d": 0.0,
    "target": 0.0,
    "period": ECP_PERIOD,
    "counts_per_rev": 0.0,
    "coulomb": 0.0,
    "backlash": 0.0,
    "noise_std": 0.0,
    "delay": 0.0,
    "observer": float(OBSERVERS.index("discrete")),
}


def _check_window(window: float, t_end: float, period: float) -> None:
    """The metrics' late window must hold a whole period: ``window * t_end >= period``."""
    if window * t_end < period:
        raise ValueError(
            f"window shorter than one period: window * t_end = {window * t_end:g} s < "
            f"period = {period:g} s (the bounds would cover no sample); use a larger window"
        )


def _times(times: Any) -> FloatArray:
    """``times`` as a float64 array of at least one dimension (named errors)."""
    try:
        ts = np.asarray(times)
    except ValueError as exc:  # ragged nested sequences
        raise ValueError(f"times must be a scalar or 1-D array of real numbers: {exc}") from exc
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


@dataclass(frozen=True)
class DigitalMetrics:
    """Chattering and accuracy metrics of a sampled run (window ``W`` = the last ``window``
    fraction of the horizon; ``e = x - (xd, xd')``).

    Attributes
    ----------
    switching_frequency : float
        Relay sign changes per second in ``W``, Hz (1/s).
    n_switches : int
        Relay sign changes over the whole run.
    total_variation : float
        Total variation ``sum |u_{k+1} - u_k|`` of ``u`` over the run, rad/s² (axis units).
    position_bound, velocity_bound : float
        ``sup |e1|`` (rad) and ``sup |e2|`` (rad/s) over ``W`` (exact for a constant target,
        from the closed-form extremes inside each period; over the samples when tracking).
    position_ratio, velocity_ratio : float
        The bound over the second half of ``W`` divided by that over its first half: close
        to 1 when the bound stopped shrinking (the bounds are then ultimate).
    time_to_cruise : float
        First sample with ``e1 != 0`` and ``|e2 + beta sgn(e1)| <= band beta``, s; NaN if
        never.
    cruise_rms, cruise_max : float
        RMS and maximum of ``|e2 + beta sgn(e1)|`` from then while ``sgn(e1)`` is unchanged,
        rad/s.
    final_e1, final_e2 : float
        The exact error at ``t_end``, rad and rad/s.
    """

    switching_frequency: float
    n_switches: int
    total_variation: float
    position_bound: float
    velocity_bound: float
    position_ratio: float
    velocity_ratio: float
    time_to_cruise: float
    cruise_rms: float
    cruise_max: float
    final_e1: float
    final_e2: float


class DigitalTrajectory:
    """One sampled run, returned by :func:`simulate` (absolute coordinates; every array is
    float64 unless stated, and read-only). Positions in rad (or m), velocities in rad/s,
    the control in rad/s² (axis units: multiply by the inertia for a torque), times in s.

    The run is held by the core (``cruise_smc._core.DigitalRun``): each array is made once, on
    first access; :meth:`sample` and :meth:`metrics` are evaluated by the core on the held run
    (``m`` times cost O(m log n), whatever the run's length). A run pickles (e.g. to Dask
    workers) in the core's byte format, and a loaded run is validated by the core.

    Attributes
    ----------
    axis, target, t_end, settings
        What ran (``settings.seed`` is the noise seed actually used).
    t : ndarray (n,)
        Sampling instants ``k h < t_end``, s.
    x : ndarray (n, 2)
        True state ``(x1, x2)`` at ``t_k``.
    y : ndarray (n,)
        Measured position (quantized, with noise).
    estimate : ndarray (n, 2)
        ``(position, speed)`` used by the controller.
    u : ndarray (n,)
        Control held on ``[t_k, t_{k+1})`` (after saturation; 0 at ``t_0`` with ``delay``).
    relay : ndarray (n,), int8
        Relay sign ``s_k`` in {-1, 0, 1}.
    reference : ndarray (n + 1, 3)
        ``(xd, xd', xd'')`` at ``t_k`` and at ``t_end``.
    envelope : ndarray (n, 4)
        Exact ``(min x1, max x1, min x2, max x2)`` over each period.
    x_end : ndarray (2,)
        State at ``t_end``.
    other, other_end : ndarray (n, 2) and (2,), or None
        With backlash, the body that is not measured (at the samples and at ``t_end``).
    """

    __slots__ = ("_run", "axis", "settings", "target")

    axis: Axis
    target: float | Reference
    settings: Settings
    _run: _core.DigitalRun

    def __init__(
        self, axis: Axis, target: float | Reference, settings: Settings, run: _core.DigitalRun
    ) -> None:
        for name, value in (("axis", axis), ("target", target), ("settings", settings)):
            object.__setattr__(self, name, value)
        object.__setattr__(self, "_run", run)

    def __setattr__(self, name: str, value: Any) -> None:
        raise AttributeError(f"DigitalTrajectory is read-only: cannot set {name!r}")

    def __delattr__(self, name: str) -> None:
        raise AttributeError(f"DigitalTrajectory is read-only: cannot delete {name!r}")

    def __reduce__(self) -> tuple[Any, ...]:
        return (_restore, (self.axis, self.target, self.settings, self._run))

    @property
    def t_end(self) -> float:
        """Horizon, s."""
        return self._run.t_end

    @property
    def t(self) -> FloatArray:
        """Sampling instants ``k h < t_end``, shape (n,), s."""
        return self._run.t

    @property
    def x(self) -> FloatArray:
        """True state ``(x1, x2)`` at the samples, shape (n, 2)."""
        return self._run.x

    @property
    def y(self) -> FloatArray:
        """Measured position at the samples, shape (n,)."""
        return self._run.y

    @property
    def estimate(self) -> FloatArray:
        """``(position, speed)`` used by the controller, shape (n, 2)."""
        return self._run.estimate

    @property
    def u(self) -> FloatArray:
        """Control held on ``[t_k, t_{k+1})``, shape (n,)."""
        return self._run.u

    @property
    def relay(self) -> npt.NDArray[np.int8]:
        """Relay sign ``s_k`` in {-1, 0, 1}, shape (n,), int8."""
        return self._run.relay

    @property
    def reference(self) -> FloatArray:
        """``(xd, xd', xd'')`` at the samples and at ``t_end``, shape (n + 1, 3)."""
        return self._run.reference

    @property
    def envelope(self) -> FloatArray:
        """Exact ``(min x1, max x1, min x2, max x2)`` over each period, shape (n, 4)."""
        return self._run.envelope

    @property
    def x_end(self) -> FloatArray:
        """State at ``t_end``, shape (2,)."""
        return self._run.x_end

    @property
    def other(self) -> FloatArray | None:
        """With backlash, the other body's state at the samples, shape (n, 2); else None."""
        return self._run.other

    @property
    def other_end(self) -> FloatArray | None:
        """With backlash, the other body's state at ``t_end``, shape (2,); else None."""
        return self._run.other_end

    @property
    def e(self) -> FloatArray:
        """Error ``x - (xd, xd')`` at the samples, shape (n, 2)."""
        return self._run.e

    def metrics(self, window: float = 0.5, band: float = 0.1) -> DigitalMetrics:
        """The metrics of :class:`DigitalMetrics` over the last ``window`` fraction of the
        horizon, with the cruise band ``band * beta`` (rad/s).

        Parameters
        ----------
        window : float
            Fraction of the horizon ending at ``t_end``, in (0, 1].
        band : float
            Relative width of the cruise band, in (0, 1).

        Raises
        ------
        ValueError
            ``window`` or ``band`` outside its range, or not finite (named); a window
            shorter than one period (``window * t_end < period``: no whole period to bound).
        """
        w, bd = real("window", window), real("band", band)
        if 0.0 < w <= 1.0:
            _check_window(w, self.t_end, self.settings.period)
        vals: dict[str, Any] = dict(self._run.metrics(w, bd))
        vals["n_switches"] = int(vals["n_switches"])
        vals["total_variation"] += 0.0  # the empty sum of a one-sample run is 0.0, not -0.0
        return DigitalMetrics(**vals)

    def sample(self, times: Any) -> FloatArray:
        """Exact true states at ``times`` in ``[0, t_end]``, s: float64 array (m, 2) of
        ``(x1, x2)`` in rad and rad/s, the plant propagated from the last sample under its held
        control (not offered with backlash).

        Raises
        ------
        ValueError
            ``times`` not scalar or 1-D, outside ``[0, t_end]`` or not finite, or a run with
            backlash.
        TypeError
            ``times`` not real numbers (named).
        """
        ts = _times(times)
        if ts.ndim != 1:
            raise ValueError(f"times must be a scalar or 1-D, got shape {ts.shape}")
        return self._run.sample(ts)

    def to_pandas(self) -> pd.DataFrame:
        """One row per sample: columns ``t, x1, x2, y, speed_estimate, u, relay, xd`` (s, rad,
        rad/s, rad, rad/s, rad/s², int8, rad)."""
        import pandas as pd

        return pd.DataFrame(
            {
                "t": self.t,
                "x1": self.x[:, 0],
                "x2": self.x[:, 1],
                "y": self.y,
                "speed_estimate": self.estimate[:, 1],
                "u": self.u,
                "relay": self.relay,
                "xd": self.reference[:-1, 0],
            }
        )

    def __len__(self) -> int:
        return len(self._run)

    def __repr__(self) -> str:
        return (
            f"DigitalTrajectory(samples={len(self)}, period={self.settings.period}, "
            f"observer={self.settings.observer!r}, t_end={self.t_end})"
        )


def _restore(axis: Any, target: Any, settings: Any, run: Any) -> DigitalTrajectory:
    """A pickled :class:`DigitalTrajectory`: the run was validated by the core as it loaded
    (``_core.DigitalRun.from_bytes``); here the core checks that the axis, settings and target
    restored beside it are the run's."""
    if not isinstance(axis, Axis):
        raise TypeError(f"axis must be a cruise_smc.Axis, got {type(axis).__name__}")
    if not isinstance(settings, Settings):
        raise TypeError(
            f"settings must be a cruise_smc.digital.Settings, got {type(settings).__name__}"
        )
    if not isinstance(run, _core.DigitalRun):
        raise TypeError(f"run must be a cruise_smc._core.DigitalRun, got {type(run).__name__}")
    constant = None if isinstance(target, Reference) else real("target", target)
    run.check_settings(axis.params, settings, constant)
    return DigitalTrajectory(axis, target, settings, run)


def _measure(measure: Any) -> str:
    if measure not in ("motor", "load"):
        raise ValueError(f"measure must be 'motor' or 'load', got {measure!r}")
    return str(measure)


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
    _measure(measure)
    if not isinstance(observer, str):
        raise TypeError(f"observer must be a string, got {type(observer).__name__}")
    if observer not in OBSERVERS:
        raise ValueError(f"observer must be one of {OBSERVERS}, got {observer!r}")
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
        coulomb=real("coulomb", coulomb),
        backlash=optional_real("backlash", backlash),
        load_fraction=real("load_fraction", load_fraction),
        measure=measure,
        max_samples=count("max_samples", max_samples),
    )


def simulate(
    axis: Axis,
    x0: Any,
    t_end: float,
    *,
    period: float = ECP_PERIOD,
    target: float | Reference = 0.0,
    observer: str = "discrete",
    gain: Any = DEFAULT_GAIN,
    counts_per_rev: int | None = None,
    noise_std: float = 0.0,
    seed: int | None = None,
    delay: bool = False,
    u_max: float | None = None,
    coulomb: float = 0.0,
    backlash: float | None = None,
    load_fraction: float = 0.5,
    measure: str = "motor",
    max_samples: int = DEFAULT_MAX_SAMPLES,
    memory_budget: MemoryBudget = None,
) -> DigitalTrajectory:
    """Simulate the digital controller on one axis, exactly between samples.

    Parameters
    ----------
    axis : Axis
        Plant and controller (the plant has the axis' ``b`` and ``d``).
    x0 : array_like (2,)
        Initial absolute state.
    t_end : float
        Horizon, s (> 0, at least one period).
    period : float, default :data:`ECP_PERIOD`
        Sample period ``h``, s.
    target : float or Reference
        Constant target or a reference to track (evaluated at the samples).
    observer : {"discrete", "continuous", "difference", "ideal"}
        Speed estimate (module docs).
    gain : (k1, k2), default :data:`DEFAULT_GAIN`
        Observer gain; unstable gains raise ``ValueError`` naming the poles.
    counts_per_rev : int, optional
        Encoder resolution, e.g. :data:`ECP_COUNTS` for the ECP 220 (``None`` or 0: unquantized, the
        convention of the sweep input ``counts_per_rev``).
    noise_std : float
        Standard deviation of additive Gaussian position noise.
    seed : int, optional
        Noise seed (``None``: fresh entropy, recorded in ``settings.seed``).
    delay : bool
        One-sample computation delay.
    u_max : float, optional
        Actuator saturation ``|u| <= u_max``.
    coulomb : float
        Coulomb friction level ``Fc >= 0`` (axis units, like ``u``), with sticking.
    backlash : float, optional
        Dead-zone half-width ``delta >= 0`` between motor and load (position units; module
        docs). ``0`` is the rigid axis.
    load_fraction : float
        The load's share of the total inertia, in (0, 1).
    measure : {"motor", "load"}
        The body the encoder measures (and the controller regulates).
    max_samples : int
        Bound on the number of samples (an error beyond it, never a hang). The stored run
        takes about 113 bytes per sample (129 with backlash): raise it knowingly.
    memory_budget : int or str, optional
        Bytes the stored run may take (``t_end / period`` samples of :data:`BYTES_PER_SAMPLE`,
        16 more with backlash, 24 more with a :class:`Reference` table), e.g. ``"1G"``;
        default ``CRUISE_SMC_MEMORY_BUDGET`` or 50% of the physical memory
        (:mod:`cruise_smc.memory`). Checked by the core before the run starts.

    Raises
    ------
    TypeError, ValueError
        Bad arguments, named (non-positive period, period longer than the horizon,
        non-finite values, negative friction, negative counts, unstable observer); a run
        above the memory budget (``invalid input t_end, period: a digital run of N samples
        ... needs B bytes ..., more than the memory budget of ...``).
    KeyboardInterrupt
        Ctrl-C during the run (the core stops within 1024 samples; signals are checked every
        10 ms): a run is never returned incomplete.
    RuntimeError
        An internal error of the core (a panic), with its message.
    """
    if not isinstance(axis, Axis):
        raise TypeError(f"axis must be a cruise_smc.Axis, got {type(axis).__name__}")
    x0a = real_array("x0", x0, (2,))
    t_end_f = real("t_end", t_end)
    s = _settings(
        period,
        observer,
        gain,
        counts_per_rev,
        noise_std,
        seed,
        delay,
        u_max,
        coulomb,
        backlash,
        load_fraction,
        measure,
        max_samples,
    )
    table = None
    budget = memory._arg(memory_budget)
    if isinstance(target, Reference):
        # The run's memory (with the table) is checked before the table is made.
        _core.digital_check_memory(axis.params, t_end_f, s, True, budget)
        n = _core.digital_sample_count(t_end_f, s.period, s.max_samples)
        times = np.append(np.arange(n, dtype=np.float64) * s.period, t_end_f)
        table = np.ascontiguousarray(np.column_stack(target.evaluate(times)))
        ref: float | Reference = target
        xd = 0.0
    else:
        ref = xd = real("target", target)
    run = _core.digital_simulate(
        axis.params, (float(x0a[0]), float(x0a[1])), t_end_f, s, xd, table, budget
    )
    return DigitalTrajectory(axis, ref, s, run)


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
    bb = b.b if isinstance(b, Axis) else real("b", b)
    g = real_array("gain", gain, (2,))
    h = optional_real("period", period)
    cont, disc = _core.digital_observer_poles(bb, (float(g[0]), float(g[1])), h)

    def arr(p: list[tuple[float, float]]) -> npt.NDArray[np.complex128]:
        return np.array([complex(re, im) for re, im in p], dtype=np.complex128)

    return arr(cont), None if disc is None else arr(disc)


def torsional_axis() -> Axis:
    """The ECP 220 torsional axis of Examples 9-11 (inertia :data:`ECP_INERTIA` kg m², damping
    :data:`ECP_DAMPING` N m s/rad, torque :data:`ECP_TORQUE` N m, cruise speed
    :data:`ECP_CRUISE_SPEED` rad/s: the core's constants), in axis units ``b = 2.427`` 1/s and
    ``alpha = 4.854`` rad/s²."""
    return Axis.from_physical(
        inertia=ECP_INERTIA, damping=ECP_DAMPING, torque=ECP_TORQUE, cruise_speed=ECP_CRUISE_SPEED
    )


def example10(**kwargs: Any) -> DigitalTrajectory:
    """Example 10 in simulation: the torsional axis from (0.5, 1.5) over [0, 5] s with the
    discrete observer, the :data:`ECP_PERIOD` period and an :data:`ECP_COUNTS`-count encoder
    (``kwargs``: any keyword of :func:`simulate`, overriding these; errors as
    :func:`simulate`)."""
    opts: dict[str, Any] = {
        "period": ECP_PERIOD,
        "observer": "discrete",
        "counts_per_rev": ECP_COUNTS,
        "seed": 0,
    }
    opts.update(kwargs)
    return simulate(torsional_axis(), (0.5, 1.5), 5.0, **opts)


def example11(**kwargs: Any) -> DigitalTrajectory:
    """Example 11 in simulation: tracking ``cos(t)`` from rest at 0 over [0, 20] s, same
    digital setup as :func:`example10` (``kwargs`` override it; errors as :func:`simulate`)."""
    opts: dict[str, Any] = {
        "period": ECP_PERIOD,
        "observer": "discrete",
        "counts_per_rev": ECP_COUNTS,
        "seed": 0,
        "target": Reference.cosine(1.0, 1.0),
    }
    opts.update(kwargs)
    return simulate(torsional_axis(), (0.0, 0.0), 20.0, **opts)


def plot_regulation(tr: DigitalTrajectory) -> Figure:
    """Figures 9-10 analogue: angle (rad), held control (rad/s²) and phase plane with the
    estimate, against t (s); a new matplotlib figure with three axes."""
    import matplotlib.pyplot as plt

    fig, (a1, a2, a3) = plt.subplots(1, 3, figsize=(13, 3.8))
    a1.plot(tr.t, tr.x[:, 0], label="x1 (true)")
    a1.plot(tr.t, tr.y, lw=0.8, ls="--", label="y (measured)")
    a1.set(xlabel="t [s]", ylabel="angle [rad]", title="angle")
    a1.legend()
    a2.step(tr.t, tr.u, where="post", lw=0.6)
    a2.set(xlabel="t [s]", ylabel="u [rad/s²]", title="control")
    a3.plot(tr.x[:, 0], tr.x[:, 1], lw=0.8, label="true")
    a3.plot(tr.estimate[:, 0], tr.estimate[:, 1], lw=0.6, alpha=0.7, label="estimate")
    a3.set(xlabel="x1 [rad]", ylabel="x2 [rad/s]", title="phase plane")
    a3.legend()
    fig.tight_layout()
    return fig


def plot_tracking(tr: DigitalTrajectory) -> Figure:
    """Figure 11 analogue: angle and reference (rad), control (rad/s²), error ``xd - x1``
    (rad), against t (s); a new matplotlib figure with three axes."""
    import matplotlib.pyplot as plt

    fig, (a1, a2, a3) = plt.subplots(1, 3, figsize=(13, 3.8))
    xd = tr.reference[:-1, 0]
    a1.plot(tr.t, tr.x[:, 0], label="x1")
    a1.plot(tr.t, xd, ls="--", label="xd")
    a1.set(xlabel="t [s]", ylabel="angle [rad]", title="angle and reference")
    a1.legend()
    a2.step(tr.t, tr.u, where="post", lw=0.6)
    a2.set(xlabel="t [s]", ylabel="u [rad/s²]", title="control")
    a3.plot(tr.t, xd - tr.x[:, 0], lw=0.8)
    a3.set(xlabel="t [s]", ylabel="xd - x1 [rad]", title="error")
    fig.tight_layout()
    return fig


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
    cols: list[FloatArray],
    metrics: FloatArray,
    status: npt.NDArray[np.uint8],
    options: DigitalSweepOptions,
) -> list[tuple[int, int]]:
    """The core's batch on the input columns, with the shared settings of ``options``, under
    the guard: returns the ranges ``(lo, hi)`` of the rows that ran (all of them unless Ctrl-C
    stopped the call; the other rows are untouched)."""
    settings = Settings(
        gain=options.gain,
        u_max=options.u_max,
        max_samples=options.max_samples,
        backlash=0.0,
        load_fraction=options.load_fraction,
        measure=options.measure,
    )
    ran, _ = _core.digital_run_batch(
        cols,
        0,
        metrics,
        status,
        options.t_end,
        settings,
        options.window,
        options.band,
        True,
        options.threads,
    )
    return ran


def run_chunk(
    sampler: Sampler, options: DigitalSweepOptions, start: int, stop: int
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
    """
    inputs = _draw(sampler, start, stop)
    m = stop - start
    metrics = np.full(m * len(METRIC_NAMES), np.nan)
    status = np.full(m, NOT_RUN, dtype=np.uint8)
    cols = [np.ascontiguousarray(inputs[k], dtype=np.float64) for k in INPUT_NAMES]
    ran = np.zeros(m, dtype=bool)
    for lo, hi in _run_batch(cols, metrics, status, options):
        ran[lo:hi] = True
    out: dict[str, Any] = {f"in_{k}": inputs[k] for k in sampler.uncertain}
    table = metrics.reshape(m, len(METRIC_NAMES))
    # A period longer than the late window leaves it without a whole period: no bounds.
    short = np.broadcast_to(inputs["period"] > options.window * options.t_end, (m,)) & ran
    table[short] = np.nan
    status[short] = 4
    table[:, METRIC_NAMES.index("total_variation")] += 0.0  # 0.0, never -0.0
    out.update({k: table[:, j].copy() for j, k in enumerate(METRIC_NAMES)})
    out["status"] = status
    return out


def _draw(sampler: Sampler, start: int, stop: int) -> dict[str, FloatArray]:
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

    @property
    def interrupted(self) -> bool:
        """Whether some rows did not run (Ctrl-C stopped the sweep)."""
        return not bool(self.completed.all())

    @property
    def n_completed(self) -> int:
        """Number of rows that ran."""
        return int(np.count_nonzero(self.completed))

    @property
    def valid(self) -> npt.NDArray[np.bool_]:
        """Rows that ran with valid inputs (status 0)."""
        ok: npt.NDArray[np.bool_] = self.status == 0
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
            raise ValueError(f"q must lie in [0, 1], got {q!r}")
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
            raise TypeError(f"{name} values must be numbers, got {v!r}")
        if v not in OBSERVERS:
            raise ValueError(f"observer must be one of {OBSERVERS}, got {v!r}")
        return float(OBSERVERS.index(v))
    x = float(v)
    if name == "delay":
        if x not in (0.0, 1.0):
            raise ValueError(f"delay must be 0 or 1 (or a bool), got {v!r}")
    elif name == "observer":
        if x not in range(len(OBSERVERS)):
            raise ValueError(
                f"observer code must be an integer in 0..{len(OBSERVERS) - 1} (the index in "
                f"{OBSERVERS}), got {v!r}"
            )
    elif not (x.is_integer() and 0.0 <= x <= 2.0**53):
        raise ValueError(f"counts_per_rev must be an integer >= 0 (0: unquantized), got {v!r}")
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
    ``b`` and ``beta`` for the axis, no defect for the probe run), so that only rows that
    their draws make invalid are flagged.
    """
    unc = set(sampler.uncertain)
    c = {k: float(v) for k, v in sampler.spec.items() if k not in unc}
    # The axis (Theorem 5), from its constant parameters.
    if {"b", "alpha", "beta", "d"} - unc:
        tiny = float(np.finfo(np.float64).tiny)
        b, beta, d = c.get("b", tiny), c.get("beta", tiny), c.get("d", 0.0)
        Axis(b, c.get("alpha", 2.0 * (abs(b) * abs(beta) + abs(d)) + 1.0), beta, d)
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
    for settings in (probe, replace(probe, coulomb=0.0, backlash=1.0)):
        _core.digital_simulate((1.0, 3.0, 1.0, 0.0), (0.0, 0.0), h, settings, 0.0, None)
    _check_defects_combine(sampler.spec)
    # The batch's own checks of the shared options (window, band, threads), on no rows.
    cols = [np.zeros(1) for _ in INPUT_NAMES]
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
) -> DigitalSweep:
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

    Returns
    -------
    DigitalSweep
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
        a ``resume`` of another sweep. Invalid drawn rows are flagged in ``status``, never
        raised.
    TypeError
        A spec value that is neither a number nor a distribution, a distribution other than a
        ``Choice`` for ``delay`` or ``observer``, ``threads`` not an integer.
    """
    sampler = _sampler(spec, n, seed, method)
    options = _sweep_options(
        t_end, gain, u_max, max_samples, load_fraction, measure, window, band, threads
    )
    if count("chunk_size", chunk_size) < 1:
        raise ValueError("chunk_size must be >= 1")
    k = len(sampler.uncertain)
    chunk = min(chunk_size, n)
    metric_bytes = 8 * len(METRIC_NAMES)
    # Whole-sweep arrays (inputs, metrics, status, completed); one chunk's uniforms, draws,
    # seeds, metrics, status and the copies it returns; the Latin hypercube design.
    worst = n * (8 * k + metric_bytes + 2) + chunk * (8 * 3 * k + 8 + 2 * metric_bytes + 1)
    worst += n * 8 * k if method == "lhs" else 0
    memory.check("n", f"a digital sweep of {n} samples", n, -(-worst // n), memory_budget)
    if resume is not None:
        _check_resume(resume, DigitalSweep, sampler, options, "options")
    _check_shared(sampler, options)
    chunks = _chunks(n, chunk_size)
    if resume is None:
        inputs = {k: np.full(n, np.nan) for k in sampler.uncertain}
        metrics = {k: np.full(n, np.nan) for k in METRIC_NAMES}
        status = np.full(n, NOT_RUN, dtype=np.uint8)
        completed = np.zeros(n, dtype=bool)
    else:
        inputs = {k: np.array(v) for k, v in resume.inputs.items()}
        metrics = {k: np.array(v) for k, v in resume.metrics.items()}
        status = np.array(resume.status)
        completed = np.array(resume.completed, dtype=bool)
    # Only the chunks with rows not completed run.
    todo = [i for i, (s, e) in enumerate(chunks) if not completed[s:e].all()]

    def store(i: int, part: dict[str, Any]) -> bool:
        """Store chunk ``i``; False if its batch was interrupted (it has rows not run)."""
        s, e = chunks[i]
        for k in sampler.uncertain:
            inputs[k][s:e] = part[f"in_{k}"]
        for k in METRIC_NAMES:
            metrics[k][s:e] = part[k]
        status[s:e] = part["status"]
        ran = np.asarray(part["status"]) != NOT_RUN
        completed[s:e] = ran
        return bool(ran.all())

    try:
        if client is None:
            for i in todo:
                s, e = chunks[i]
                if not store(i, run_chunk(sampler, options, s, e)):
                    break  # Ctrl-C inside the chunk: it returned what ran
        else:
            import contextlib

            from .distributed import map_chunks

            # closing(): a Ctrl-C in the loop closes the generator, which cancels the
            # outstanding futures.
            with contextlib.closing(
                map_chunks(client, sampler, options, [chunks[i] for i in todo], task=run_chunk)
            ) as parts:
                for j, part in parts:
                    store(todo[j], part)
    except KeyboardInterrupt:  # between two chunks
        pass
    not_run = ~completed
    status[not_run] = NOT_RUN
    for arr in (*inputs.values(), *metrics.values()):
        arr[not_run] = np.nan
    return DigitalSweep(sampler, options, inputs, metrics, status, completed)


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
    checks the values)."""
    g = real_array("gain", gain, (2,))
    return DigitalSweepOptions(
        t_end=real("t_end", t_end),
        gain=(float(g[0]), float(g[1])),
        u_max=optional_real("u_max", u_max),
        max_samples=count("max_samples", max_samples),
        load_fraction=real("load_fraction", load_fraction),
        measure=_measure(measure),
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

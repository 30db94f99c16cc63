"""One digital run: :func:`simulate`, the stored :class:`DigitalTrajectory` and its
:class:`DigitalMetrics`, and the paper's Examples 10 and 11."""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
import numpy.typing as npt

from .. import _core, _pickled, memory
from .._validate import real, real_array
from ..axis import Axis
from ..errors import InvalidInputError
from ..memory import MemoryBudget
from ..reference import Reference
from . import DEFAULT_GAIN, DEFAULT_MAX_SAMPLES, ECP_COUNTS, ECP_PERIOD, METRIC_NAMES, FloatArray
from .parameters import Settings, _check_window, _config, _settings, _times, torsional_axis

if TYPE_CHECKING:
    import pandas as pd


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
    workers) through its constructor's arguments: the core's run pickles as its configuration
    (the noise seed included) and arrays, and when it loads the core replays the loop from
    ``x[0]`` and refuses (``InvalidInputError``, naming the part and the first sample) any
    sample, envelope or end state that is not the replay's bit for bit; the constructor has
    the core check that the axis, settings and target beside it are the run's (a
    :class:`Reference` must give the run's reference rows at its instants, to the bit).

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
        """The run ``run`` of ``axis`` with ``settings`` towards ``target``, as
        :func:`simulate` returns it (``TypeError`` for arguments of the wrong type,
        ``ValueError`` naming the first of the axis, settings or target that is not the
        run's)."""
        if not isinstance(axis, Axis):
            raise TypeError(f"axis must be a cruise_smc.Axis, got {type(axis).__name__}")
        if not isinstance(settings, Settings):
            raise TypeError(
                f"settings must be a cruise_smc.digital.Settings, got {type(settings).__name__}"
            )
        if not isinstance(run, _core.DigitalRun):
            raise TypeError(f"run must be a cruise_smc._core.DigitalRun, got {type(run).__name__}")
        constant = None if isinstance(target, Reference) else real("target", target)
        config = _config(axis, settings)
        run.check_config(config, constant)
        if run.config != config:
            raise InvalidInputError(
                "settings",
                "load_fraction or measure differs from the configuration the run was made with",
            )
        if isinstance(target, Reference):
            _check_reference(target, settings.period, run)
        _fill(self, axis, target, settings, run)

    def __setattr__(self, name: str, value: Any) -> None:
        raise AttributeError(f"DigitalTrajectory is read-only: cannot set {name!r}")

    def __delattr__(self, name: str) -> None:
        raise AttributeError(f"DigitalTrajectory is read-only: cannot delete {name!r}")

    def __reduce__(self) -> tuple[Any, ...]:
        run = _pickled.pack(self._run.__reduce__()[1])
        return (_load, (self.axis, self.target, self.settings, run))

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
        m = self._run.metrics(w, bd)
        return DigitalMetrics(**{name: getattr(m, name) for name in METRIC_NAMES})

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
            raise InvalidInputError("times", f"must be a scalar or 1-D, got shape {ts.shape}")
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

    def to_control(self, times: Any = None) -> Any:
        """The run as a ``control.TimeResponseData`` (python-control).

        States and outputs ``x1 (rad)``, ``x2 (rad/s)`` (the true state, :meth:`sample`),
        input ``u (rad/s²)`` (the held control, axis units); the units are in the signal
        labels. With backlash the state between samples is not offered: the response is then
        at the sampling instants only.

        Parameters
        ----------
        times : array_like, shape (m,), optional
            Non-decreasing times in ``[0, t_end]``, s (with backlash: sampling instants).
            Default: the sampling instants :attr:`t` and a uniform grid of 1000 points on
            ``[0, t_end]``, sorted without repeats (with backlash: :attr:`t`).

        Returns
        -------
        control.TimeResponseData

        Raises
        ------
        ImportError
            python-control is not installed (``pip install 'cruise_smc[control]'``).
        TypeError, ValueError
            ``times`` not real numbers, not 1-D, not finite or outside ``[0, t_end]``; with
            backlash, a time that is not a sampling instant.
        """
        from .._control import grid, response, sample_index

        t = self.t
        if self.other is not None:
            ts = grid(self.t_end, t, t if times is None else times)
            rule = (
                "must be sampling instants of the run (its attribute t) with backlash: "
                "the state between samples is not offered"
            )
            x = self.x[sample_index(t, ts, rule)]
        else:
            ts = grid(self.t_end, t, times)
            x = self.sample(ts)
        held = np.clip(np.searchsorted(t, ts, side="right") - 1, 0, len(t) - 1)
        return response(
            ts,
            x,
            self.u[held][:, None],
            ["x1 (rad)", "x2 (rad/s)"],
            ["u (rad/s²)"],
            f"cruise_smc digital run (period {self.settings.period:g} s)",
            "cruise_smc.digital",
        )

    def __len__(self) -> int:
        return len(self._run)

    def __repr__(self) -> str:
        return (
            f"DigitalTrajectory(samples={len(self)}, period={self.settings.period}, "
            f"observer={self.settings.observer!r}, t_end={self.t_end})"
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
    config = _config(axis, s)
    if isinstance(target, Reference):
        # The run's memory (with the table) is checked before the table is made.
        _core.digital_check_memory(config, t_end_f, True, budget)
        n = _core.digital_sample_count(t_end_f, s.period, s.max_samples)
        times = _instants(n, s.period, t_end_f)
        table = np.ascontiguousarray(np.column_stack(target.evaluate(times)))
        ref: float | Reference = target
        xd = 0.0
    else:
        ref = xd = real("target", target)
    run = _core.digital_simulate(config, (float(x0a[0]), float(x0a[1])), t_end_f, xd, table, budget)
    # The run is the one of these arguments: the checks of DigitalTrajectory.__init__ are
    # for the pieces of a loaded run.
    out: DigitalTrajectory = object.__new__(DigitalTrajectory)
    _fill(out, axis, ref, s, run)
    return out


#: The parts of a pickled ``_core.DigitalRun`` (its constructor's arguments), with the dtype
#: of each array.
_RUN_LAYOUT = (
    ("config", None),
    ("t_end", None),
    ("target", None),
    ("t", _pickled.F8),
    ("x", _pickled.F8),
    ("y", _pickled.F8),
    ("estimate", _pickled.F8),
    ("u", _pickled.F8),
    ("relay", _pickled.I1),
    ("reference", _pickled.F8),
    ("envelope", _pickled.F8),
    ("x_end", _pickled.F8),
    ("other", _pickled.F8),
    ("other_end", _pickled.F8),
)


def _load(axis: Axis, target: float | Reference, settings: Settings, run: Any) -> DigitalTrajectory:
    """A pickled run, loaded: the core's run rebuilt (and replayed) from its parts, then the
    constructor (a function, not the class, so that no opcode of a damaged pickle builds the
    class without it)."""
    parts = _pickled.unpack("run", run, _RUN_LAYOUT)
    return DigitalTrajectory(axis, target, settings, _core.DigitalRun(*parts))


def _fill(
    tr: DigitalTrajectory,
    axis: Axis,
    target: float | Reference,
    settings: Settings,
    run: _core.DigitalRun,
) -> None:
    for name, value in (("axis", axis), ("target", target), ("settings", settings)):
        object.__setattr__(tr, name, value)
    object.__setattr__(tr, "_run", run)


def _instants(n: int, period: float, t_end: float) -> FloatArray:
    """The ``n`` sampling instants ``k h`` and ``t_end``: where a reference is tabulated."""
    return np.append(np.arange(n, dtype=np.float64) * period, t_end)


def _check_reference(target: Reference, period: float, run: _core.DigitalRun) -> None:
    """Refuses a reference that does not give the run's rows at its instants, to the bit
    (the first row that differs named)."""
    rows = np.column_stack(target.evaluate(_instants(len(run), period, run.t_end)))
    held = run.reference
    if rows.shape != held.shape:
        raise InvalidInputError(
            "target", f"the reference gives rows of shape {rows.shape}, the run {held.shape}"
        )
    if rows.tobytes() != held.tobytes():
        differs = rows.view(np.uint64) != held.view(np.uint64)
        k = int(np.flatnonzero(differs.any(axis=1))[0])
        raise InvalidInputError(
            "target",
            f"the reference gives {rows[k].tolist()} at instant {k}, the run holds "
            f"{held[k].tolist()}",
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

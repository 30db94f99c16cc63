"""The digital implementation: sampled-data control with zero-order hold.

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

Modules: ``parameters`` (:class:`Settings`, the observer's poles, the sampled law, the
torsional axis), ``simulation`` (:func:`simulate`, :class:`DigitalTrajectory`, Examples 10
and 11), ``plots`` and ``sweep`` (:func:`monte_carlo`); this package defines the constants
and re-exports every public name.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from .. import _core
from ..batch import RunStatus

__all__ = [
    "ARRAY_BYTES_PER_SAMPLE",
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
    "sampled_law",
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
#: Bytes the core holds per sample of a stored run without backlash (16 more with backlash).
BYTES_PER_SAMPLE: int = _core.DIGITAL_BYTES_PER_SAMPLE
#: Bytes per sample of the numpy arrays of :class:`DigitalTrajectory` (copies made on first
#: access; 16 more with backlash). The memory budget of :func:`simulate` counts them with the
#: stored run: ``BYTES_PER_SAMPLE + ARRAY_BYTES_PER_SAMPLE`` per sample.
ARRAY_BYTES_PER_SAMPLE: int = _core.DIGITAL_ARRAY_BYTES_PER_SAMPLE
_NAMES = _core.digital_names()
#: The fields of :class:`DigitalMetrics` in the order of the sweep columns
#: (:attr:`DigitalSweep.metrics`; the core's table).
METRIC_NAMES: tuple[str, ...] = tuple(_NAMES.metrics)
#: The speed estimates accepted by ``observer=``, ``("discrete", "continuous", "difference",
#: "ideal")`` (the core's table); a sweep encodes an observer as its index in this tuple.
OBSERVERS: tuple[str, ...] = tuple(_NAMES.observers)
#: Input columns of a digital sweep (:func:`monte_carlo`; the core's table);
#: ``seed`` (the per-sample noise seed) is derived, never given in the spec.
INPUT_NAMES: tuple[str, ...] = tuple(_NAMES.inputs)
#: Status of a sweep row that did not run (the sweep was interrupted),
#: ``cruise_smc.RunStatus.NOT_RUN``; a row that ran has ``RunStatus.END`` (0), an invalid row
#: ``RunStatus.INVALID`` (4).
NOT_RUN: int = int(RunStatus.NOT_RUN)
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


from .parameters import (
    Settings,
    observer_poles,
    sampled_law,
    torsional_axis,
)
from .plots import (
    plot_regulation,
    plot_tracking,
)
from .simulation import (
    DigitalMetrics,
    DigitalTrajectory,
    example10,
    example11,
    simulate,
)
from .sweep import (
    DigitalSweep,
    DigitalSweepOptions,
    monte_carlo,
    run_chunk,
)

"""n-DOF mechanisms under the decoupling control with the cruise-speed law on every axis.

A fully actuated mechanism ``M(q) q'' + C(q, q') q' + g(q) + f(q') = tau + d(t)`` is driven by
the decoupling control of SPEC §1 computed from a *nominal* model (which may differ from the
true plant)::

    tau = M^(q) u + [C^(q, q') - M^(q) B] q' + g^(q) + f^(q'),   B = diag(b_i),
    u_i = -alpha_i sign(beta_i sgn(e1_i) + e2_i) + b_i xd_i' + xd_i''     (Corollary 7)

with ``e = (q - xd, q' - xd')``. With a perfect nominal model every coordinate is an
independent axis ``q_i'' = -b_i q_i' + u_i`` (the exact engine :func:`cruise_smc.simulate`
applies); otherwise the closed loop is integrated by an event-driven DOP853 integrator in Rust
(events located on the dense output, Filippov sliding on any subset of axes with the
equivalent control solved jointly). The disturbance ``d(t)`` is a generalized force (N or N m)
on the true plant.

Units: each coordinate is a position in m (prismatic joint) or rad (revolute joint), with
velocities in m/s or rad/s; the axis parameters are per unit of effective inertia (``b`` in 1/s,
``alpha`` in m/s² or rad/s², ``beta`` in m/s or rad/s); forces in N, torques in N m, times in s.
Arrays are float64 numpy arrays. Bad input raises ``TypeError`` (wrong type) or ``ValueError``
(wrong value, shape or size) naming the argument and the rule.

The run is a :class:`RobotTrajectory`, a thin class over the core's run object: its arrays are
made once, on first access, read-only; it pickles with its inputs (its load simulates it
again, the core refusing any array that is not the replay's bit for bit). With a
mismatched nominal :class:`CartesianRobot`, :func:`simulate` checks Theorem 5 on the exact
equivalent axes (:func:`equivalent_axes`) and warns (:class:`~cruise_smc.Theorem5Warning`)
or, with ``strict=True``, refuses.

Modules: ``models`` (the mechanisms and :class:`Disturbance`), ``simulation``
(:func:`simulate`, :class:`RobotTrajectory`, :func:`example8`), ``theorem5`` (the equivalent
axes of a mismatched model) and ``plots``; this package defines the constants and re-exports
every public name.

>>> import cruise_smc.robot as rb
>>> tr = rb.example8(t_end=10.0)
>>> [round(float(v), 2) for v in tr.q[-1]]
[1.2, -0.5, -0.1]
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from .. import _core

FloatArray = npt.NDArray[np.float64]
_KIND_NAMES, _MODE_NAMES = _core.robot_names()
#: Names of the event kinds, indexed by their one-byte code (the core's table).
KIND_NAMES = np.array(_KIND_NAMES)
#: Names of the modes, indexed by their one-byte code (the core's table).
MODE_NAMES = np.array(_MODE_NAMES)

Triple = tuple[float, float, float]

#: Example 8's constants (the core's ``smc_core::robot::EXAMPLE8_*``): ``robot`` (the masses
#: ``m1``, ``m2``, ``m3`` and ``g``), ``b``, ``alpha``, ``beta``, ``targets`` and ``t_end``.
_EX8: _core.Example8 = _core.robot_example8()

__all__ = [
    "EXAMPLE8_ALPHA",
    "EXAMPLE8_B",
    "EXAMPLE8_BETA",
    "EXAMPLE8_TARGETS",
    "CartesianRobot",
    "Disturbance",
    "EquivalentAxis",
    "PythonModel",
    "RobotTrajectory",
    "TorsionalPlant",
    "TwoLinkArm",
    "equivalent_axes",
    "example8",
    "plot_phase_planes",
    "plot_positions",
    "plot_torques",
    "simulate",
    "theorem5_violations",
]


#: Example 8 of the paper (SPEC §5): the injected frictions ``b`` of the axes x, y, z, 1/s
#: (the core's constants, ``smc_core::robot::EXAMPLE8_B``).
EXAMPLE8_B: Triple = _EX8.b
#: Example 8: the authorities ``alpha`` of the axes x, y, z, m/s² (the core's).
EXAMPLE8_ALPHA: Triple = _EX8.alpha
#: Example 8: the cruise speeds ``|beta|`` of the axes x, y, z, m/s (the core's; the paper
#: prints ``(0.5, -0.3, -0.1)``, the signed cruise velocities; see :func:`example8`).
EXAMPLE8_BETA: Triple = _EX8.beta
#: Example 8: the targets of the axes x, y, z, m (from rest at 0; the core's).
EXAMPLE8_TARGETS: Triple = _EX8.targets


from .models import ArrayFunction as ArrayFunction
from .models import (
    CartesianRobot,
    Disturbance,
    PythonModel,
    TorsionalPlant,
    TwoLinkArm,
)
from .models import Model as Model
from .plots import (
    plot_phase_planes,
    plot_positions,
    plot_torques,
)
from .simulation import (
    RobotTrajectory,
    example8,
    simulate,
)
from .theorem5 import (
    EquivalentAxis,
    equivalent_axes,
    theorem5_violations,
)

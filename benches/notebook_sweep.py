"""The example notebook's sweep (``examples/robustness_sweep.ipynb``), shared by the sweep
benchmarks: starts uniform in ``[-3, 3] x [-2, 2]``, ``b`` and ``alpha`` of the torsional axis
of Example 9 within +-30 %, ``beta`` its cruise speed."""

from __future__ import annotations

from typing import Any

import cruise_smc as cs
from cruise_smc.montecarlo import Uniform, relative


def notebook_spec() -> dict[str, Any]:
    """The sweep's spec (a new one per call)."""
    axis = cs.Axis.from_physical(inertia=0.0206, damping=0.05, torque=0.1, cruise_speed=1.0)
    return {
        "x1": Uniform(-3.0, 3.0),
        "x2": Uniform(-2.0, 2.0),
        "b": relative(axis.b, 0.3),
        "alpha": relative(axis.alpha, 0.3),
        "beta": axis.beta,
    }

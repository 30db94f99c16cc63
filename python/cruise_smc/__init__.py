"""cruise_smc: exact simulation of the cruise-speed sliding-mode controller.

The controller ``u = -alpha*sign(beta*sgn(x1 - xd) + x2)`` drives an axis with viscous
friction to its target while holding the cruise speed ``beta`` on a sliding line for most of
the trip. Between switches the closed loop is linear with constant input, so this package
simulates it exactly, event by event, in a Rust core.

>>> import cruise_smc as cs
>>> axis = cs.Axis.from_physical(inertia=0.0206, damping=0.05, torque=0.1, cruise_speed=1.0)
>>> tr = cs.simulate(axis, (0.5, 1.5), t_end=5.0)
>>> tr.status
'end'
"""

from . import _core
from . import digital as digital
from . import robot as robot
from .axis import Axis
from .basin import (
    UNDECIDED,
    Basin,
    BasinMap,
    area_fractions,
    basin_map,
    boundary_curves,
    classify,
    classify_analytic,
)
from .basin_probability import basin_probabilities
from .batch import BatchResult, RunStatus, run_batch
from .errors import (
    CruiseSmcError,
    CruiseSmcWarning,
    InvalidArgumentError,
    InvalidInputError,
    InvalidParameterError,
    MemoryBudgetError,
    Theorem5Warning,
)
from .margin import basin_margin, parameter_margins
from .reference import Reference
from .trajectory import (
    DEFAULT_MAX_EVENTS,
    SENSITIVITY_PARAMS,
    EventKind,
    Mode,
    SensitivityFlag,
    Trajectory,
    simulate,
)

#: The package version, a PEP 440 string such as ``"0.1.0"``: the one of the workspace
#: ``Cargo.toml``, compiled into ``cruise_smc._core`` (maturin writes the same string into the
#: distribution's metadata, ``importlib.metadata.version("cruise_smc")``).
__version__: str = _core.VERSION
__all__ = [
    "DEFAULT_MAX_EVENTS",
    "SENSITIVITY_PARAMS",
    "UNDECIDED",
    "Axis",
    "Basin",
    "BasinMap",
    "BatchResult",
    "CruiseSmcError",
    "CruiseSmcWarning",
    "EventKind",
    "InvalidArgumentError",
    "InvalidInputError",
    "InvalidParameterError",
    "MemoryBudgetError",
    "Mode",
    "Reference",
    "RunStatus",
    "SensitivityFlag",
    "Theorem5Warning",
    "Trajectory",
    "__version__",
    "area_fractions",
    "basin_map",
    "basin_margin",
    "basin_probabilities",
    "boundary_curves",
    "classify",
    "classify_analytic",
    "parameter_margins",
    "run_batch",
    "simulate",
]

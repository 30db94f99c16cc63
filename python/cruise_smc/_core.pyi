"""Private native module of cruise_smc (built from crates/smc_py). Not a public API."""

from collections.abc import Callable
from typing import Any, final

import numpy as np
import numpy.typing as npt

from cruise_smc.axis import Axis
from cruise_smc.reference import Reference
from cruise_smc.trajectory import Trajectory

__all__ = [
    "ARRAY_BYTES",
    "DEFAULT_MAX_EVENTS",
    "DIGITAL_ARRAY_BYTES_PER_SAMPLE",
    "DIGITAL_BYTES_PER_SAMPLE",
    "DIGITAL_DEFAULT_MAX_SAMPLES",
    "ECP_COUNTS_PER_REV",
    "ECP_CRUISE_SPEED",
    "ECP_DAMPING",
    "ECP_INERTIA",
    "ECP_OBSERVER_GAIN",
    "ECP_PERIOD",
    "ECP_TORQUE",
    "EVENT_BYTES",
    "GRADIENT_ROW",
    "HOLD_TOLERANCE",
    "MAX_THREADS",
    "SENSITIVITY_BYTES",
    "VERSION",
    "BatchOutcomes",
    "CallableModel",
    "CartesianRobotModel",
    "DigitalConfig",
    "DigitalHeldResponse",
    "DigitalMetrics",
    "DigitalNames",
    "DigitalObserverPoles",
    "DigitalReplay",
    "DigitalRun",
    "DigitalSampledLaw",
    "EquivalentAxis",
    "ExactRun",
    "Example8",
    "Outcome",
    "Profile",
    "RobotRun",
    "TorsionalModel",
    "TwoLinkArmModel",
    "_time_classify",
    "_time_run_batch",
    "_time_simulate",
    "axis_from_physical",
    "basin_codes",
    "basin_names",
    "basin_parameter_margins",
    "basin_probabilities",
    "basin_row_lengths",
    "basin_state_margin",
    "basin_thresholds",
    "boundary_points",
    "check_axis",
    "check_events",
    "check_finite",
    "check_memory",
    "check_threads",
    "classify",
    "classify_analytic",
    "digital_check_gain",
    "digital_check_gain_for_any_b",
    "digital_check_memory",
    "digital_held_response",
    "digital_names",
    "digital_observer_poles",
    "digital_replay",
    "digital_run_batch",
    "digital_sample_count",
    "digital_sampled_law",
    "digital_simulate",
    "memory_budget",
    "names",
    "physical_memory",
    "robot_check_memory",
    "robot_equivalent_axes",
    "robot_example8",
    "robot_names",
    "robot_replay",
    "robot_simulate",
    "robot_theorem5_violations",
    "run_batch",
    "run_status_names",
    "sensitivity_names",
    "simulate",
    "time_to_speed",
]

ARRAY_BYTES: int
DEFAULT_MAX_EVENTS: int
EVENT_BYTES: int
HOLD_TOLERANCE: float
MAX_THREADS: int
VERSION: str

_FloatArray = npt.NDArray[np.float64]
_Inputs = tuple[_FloatArray, ...]

def check_axis(b: float, alpha: float, beta: float, d: float) -> None: ...
def axis_from_physical(
    inertia: float, damping: float, torque: float, cruise_speed: float, disturbance: float
) -> tuple[float, float, float, float]: ...
def names() -> tuple[list[str], list[str]]: ...

_Params = tuple[float, float, float, float]

@final
class Outcome:
    @property
    def basin(self) -> int: ...
    @property
    def time_to_cruise(self) -> float: ...
    @property
    def cruise_duration(self) -> float: ...
    @property
    def arrival_time(self) -> float: ...
    @property
    def settle_time(self) -> float: ...
    @property
    def n_switches(self) -> int: ...
    @property
    def t_final(self) -> float: ...
    @property
    def e1_final(self) -> float: ...
    @property
    def e2_final(self) -> float: ...
    @property
    def status(self) -> str: ...

@final
class BatchOutcomes:
    def __len__(self) -> int: ...
    @property
    def basin(self) -> npt.NDArray[np.uint8]: ...
    @property
    def time_to_cruise(self) -> npt.NDArray[np.float64]: ...
    @property
    def cruise_duration(self) -> npt.NDArray[np.float64]: ...
    @property
    def arrival_time(self) -> npt.NDArray[np.float64]: ...
    @property
    def settle_time(self) -> npt.NDArray[np.float64]: ...
    @property
    def n_switches(self) -> npt.NDArray[np.uint64]: ...
    @property
    def t_final(self) -> npt.NDArray[np.float64]: ...
    @property
    def x1_final(self) -> npt.NDArray[np.float64]: ...
    @property
    def x2_final(self) -> npt.NDArray[np.float64]: ...
    @property
    def status(self) -> npt.NDArray[np.uint8]: ...
    @property
    def gradients(self) -> npt.NDArray[np.float64] | None: ...
    @property
    def ran(self) -> tuple[tuple[int, int], ...]: ...
    @property
    def count(self) -> int: ...
    @property
    def interrupted(self) -> bool: ...

@final
class ExactRun:
    @staticmethod
    def simulate(
        b: float,
        alpha: float,
        beta: float,
        d: float,
        x1: float,
        x2: float,
        xd0: float,
        vd0: float,
        t_end: float | None,
        settle_tol: float | None,
        max_events: int,
        memory_budget: int | str | None = None,
        sensitivity: bool = False,
    ) -> ExactRun: ...
    def __new__(
        cls,
        params: _Params,
        start: tuple[float, float, float, float],
        options: tuple[float | None, float | None, int],
        t: npt.NDArray[np.float64],
        e: npt.NDArray[np.float64],
        kind: npt.NDArray[np.uint8],
        mode: npt.NDArray[np.uint8],
        sensitivity: bool = False,
    ) -> ExactRun: ...
    def __reduce__(self) -> tuple[Any, ...]: ...
    def __len__(self) -> int: ...
    @property
    def params(self) -> _Params: ...
    @property
    def start(self) -> tuple[float, float, float, float]: ...
    @property
    def t(self) -> npt.NDArray[np.float64]: ...
    @property
    def e(self) -> npt.NDArray[np.float64]: ...
    @property
    def kind_codes(self) -> npt.NDArray[np.uint8]: ...
    @property
    def mode_codes(self) -> npt.NDArray[np.uint8]: ...
    @property
    def status(self) -> str: ...
    @property
    def nbytes(self) -> int: ...
    def outcome(self) -> Outcome: ...
    @property
    def axis(self) -> Axis | None: ...
    @property
    def target(self) -> float | None: ...
    def states(
        self,
        times: npt.NDArray[np.float64],
        xd: npt.NDArray[np.float64],
        vd: npt.NDArray[np.float64],
    ) -> npt.NDArray[np.float64]: ...
    def controls(
        self,
        times: npt.NDArray[np.float64],
        vd: npt.NDArray[np.float64],
        ad: npt.NDArray[np.float64],
    ) -> npt.NDArray[np.float64]: ...
    def lyapunov(self, times: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]: ...
    def absolute(
        self, xd: npt.NDArray[np.float64], vd: npt.NDArray[np.float64]
    ) -> npt.NDArray[np.float64]: ...
    @property
    def has_sensitivity(self) -> bool: ...
    def sensitivity(
        self, vd: npt.NDArray[np.float64], ad: npt.NDArray[np.float64]
    ) -> npt.NDArray[np.float64]: ...
    @property
    def sensitivity_flags(self) -> npt.NDArray[np.uint8]: ...
    def state_sensitivity(
        self, times: npt.NDArray[np.float64]
    ) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.uint8]]: ...

def sensitivity_names() -> tuple[list[str], list[str], list[str], list[str]]: ...

SENSITIVITY_BYTES: int
GRADIENT_ROW: int

def time_to_speed(params: _Params, x2: float, v_star: float) -> float: ...
def basin_thresholds(params: _Params) -> tuple[float, float]: ...
def boundary_points(
    params: _Params, x2: npt.NDArray[np.float64]
) -> tuple[npt.NDArray[np.float64], list[str]]: ...
def basin_probabilities(
    params: tuple[
        npt.NDArray[np.float64],
        npt.NDArray[np.float64],
        npt.NDArray[np.float64],
        npt.NDArray[np.float64],
        npt.NDArray[np.float64],
    ],
    x1: tuple[str, float, float],
    x2: tuple[str, float, float],
    flag_invalid: bool,
    threads: int | None,
) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.bool_]]: ...
def basin_row_lengths(params: _Params, x2: float, lo: float, hi: float) -> tuple[float, float]: ...
def basin_state_margin(
    params: _Params,
    x1: npt.NDArray[np.float64],
    x2: npt.NDArray[np.float64],
    scale: tuple[float, float],
) -> npt.NDArray[np.float64]: ...
def basin_parameter_margins(
    params: _Params, x1: npt.NDArray[np.float64], x2: npt.NDArray[np.float64]
) -> tuple[npt.NDArray[np.float64], list[str]]: ...
def check_threads(threads: int) -> None: ...
def run_batch(
    inputs: _Inputs,
    start: int,
    count: int,
    *,
    t_end: float | None,
    settle_tol: float | None,
    stop_at_arrival: bool,
    max_events: int,
    flag_invalid: bool,
    threads: int | None,
    gradients: bool = False,
) -> BatchOutcomes: ...
def classify_analytic(
    inputs: _Inputs, flag_invalid: bool, threads: int | None
) -> npt.NDArray[np.uint8]: ...
def classify(
    inputs: tuple[float | tuple[npt.NDArray[np.float64], list[int]], ...],
    shape: list[int],
    flag_invalid: bool,
    threads: int | None,
) -> npt.NDArray[np.uint8]: ...
def run_status_names() -> list[str]: ...
def memory_budget(memory_budget: int | str | None = None) -> int: ...
def physical_memory() -> int | None: ...
def check_memory(
    argument: str,
    what: str,
    count: int,
    bytes_per_item: int,
    memory_budget: int | str | None = None,
) -> int: ...
def check_events(max_events: int, memory_budget: int | str | None = None) -> int: ...
def check_finite(inputs: _Inputs) -> None: ...
def simulate(
    axis: Axis,
    x0: Any,
    t_end: float | None = None,
    *,
    target: float | Reference = 0.0,
    settle_tol: float | None = None,
    max_events: int = 1000000,
    memory_budget: int | str | None = None,
    sensitivity: bool = False,
) -> Trajectory: ...

# The Rust comparators of benches/bench_binding.py: seconds per call of the smc_core call.
def _time_simulate(
    params: _Params, x0: tuple[float, float], t_end: float, max_events: int, number: int
) -> float: ...
def _time_run_batch(
    x1: _FloatArray,
    x2: _FloatArray,
    params: _Params,
    t_end: float,
    threads: int | None,
    number: int,
) -> float: ...
def _time_classify(
    x1: _FloatArray, x2: _FloatArray, params: _Params, threads: int | None, number: int
) -> float: ...
def basin_codes() -> tuple[int, int, int, int]: ...
def basin_names() -> list[str]: ...

# --- robot ---

_Law = tuple[float, float, float, float]
_Triple = tuple[float, float, float]
_U8Array = npt.NDArray[np.uint8]

@final
class CartesianRobotModel:
    def __new__(cls, m1: float, m2: float, m3: float, g: float) -> CartesianRobotModel: ...
    @property
    def m1(self) -> float: ...
    @property
    def m2(self) -> float: ...
    @property
    def m3(self) -> float: ...
    @property
    def g(self) -> float: ...
    @property
    def dof(self) -> int: ...
    @property
    def effective_masses(self) -> list[float]: ...
    @property
    def weight(self) -> float: ...
    def __reduce__(self) -> tuple[type[CartesianRobotModel], tuple[float, ...]]: ...

@final
class TwoLinkArmModel:
    def __new__(
        cls,
        m1: float,
        m2: float,
        l1: float,
        lc1: float,
        lc2: float,
        i1: float,
        i2: float,
        g0: float,
        epsilon: float,
    ) -> TwoLinkArmModel: ...
    @property
    def m1(self) -> float: ...
    @property
    def m2(self) -> float: ...
    @property
    def l1(self) -> float: ...
    @property
    def lc1(self) -> float: ...
    @property
    def lc2(self) -> float: ...
    @property
    def i1(self) -> float: ...
    @property
    def i2(self) -> float: ...
    @property
    def g0(self) -> float: ...
    @property
    def epsilon(self) -> float: ...
    @property
    def dof(self) -> int: ...
    def __reduce__(self) -> tuple[type[TwoLinkArmModel], tuple[float, ...]]: ...

@final
class TorsionalModel:
    def __new__(cls, inertia: float, damping: float) -> TorsionalModel: ...
    @property
    def inertia(self) -> float: ...
    @property
    def damping(self) -> float: ...
    @property
    def dof(self) -> int: ...
    def __reduce__(self) -> tuple[type[TorsionalModel], tuple[float, ...]]: ...

@final
class CallableModel:
    def __new__(
        cls,
        inertia: Callable[..., Any],
        coriolis: Callable[..., Any],
        gravity: Callable[..., Any],
        dof: int,
    ) -> CallableModel: ...
    @property
    def inertia(self) -> Callable[..., Any]: ...
    @property
    def coriolis(self) -> Callable[..., Any]: ...
    @property
    def gravity(self) -> Callable[..., Any]: ...
    @property
    def dof(self) -> int: ...
    def __reduce__(self) -> tuple[type[CallableModel], tuple[Any, ...]]: ...

_RobotModel = CartesianRobotModel | TwoLinkArmModel | TorsionalModel | CallableModel

@final
class Example8:
    @property
    def robot(self) -> CartesianRobotModel: ...
    @property
    def b(self) -> _Triple: ...
    @property
    def alpha(self) -> _Triple: ...
    @property
    def beta(self) -> _Triple: ...
    @property
    def targets(self) -> _Triple: ...
    @property
    def t_end(self) -> float: ...

@final
class EquivalentAxis:
    @property
    def b(self) -> float: ...
    @property
    def alpha(self) -> float: ...
    @property
    def beta(self) -> float: ...
    @property
    def d(self) -> float: ...
    @property
    def rho(self) -> float: ...
    @property
    def margin(self) -> float: ...

@final
class Profile:
    @staticmethod
    def constant(value: float) -> Profile: ...
    @staticmethod
    def step(time: float, before: float, after: float) -> Profile: ...
    @staticmethod
    def sinusoid(amplitude: float, omega: float, phase: float, offset: float) -> Profile: ...
    def __reduce__(self) -> tuple[Any, tuple[float, ...]]: ...
    @property
    def constant_value(self) -> float | None: ...

@final
class RobotRun:
    def __new__(
        cls,
        t: npt.NDArray[np.float64],
        q: npt.NDArray[np.float64],
        dq: npt.NDArray[np.float64],
        tau: npt.NDArray[np.float64],
        u: npt.NDArray[np.float64],
        sigma: npt.NDArray[np.float64],
        mode_code: _U8Array,
        event_t: npt.NDArray[np.float64],
        event_axis: npt.NDArray[np.int64],
        event_kind_code: _U8Array,
        event_q: npt.NDArray[np.float64],
        event_dq: npt.NDArray[np.float64],
        event_mode_code: _U8Array,
        steps: int,
    ) -> RobotRun: ...
    @property
    def t(self) -> npt.NDArray[np.float64]: ...
    @property
    def q(self) -> npt.NDArray[np.float64]: ...
    @property
    def dq(self) -> npt.NDArray[np.float64]: ...
    @property
    def tau(self) -> npt.NDArray[np.float64]: ...
    @property
    def u(self) -> npt.NDArray[np.float64]: ...
    @property
    def sigma(self) -> npt.NDArray[np.float64]: ...
    @property
    def mode_code(self) -> _U8Array: ...
    @property
    def event_t(self) -> npt.NDArray[np.float64]: ...
    @property
    def event_axis(self) -> npt.NDArray[np.int64]: ...
    @property
    def event_kind_code(self) -> _U8Array: ...
    @property
    def event_q(self) -> npt.NDArray[np.float64]: ...
    @property
    def event_dq(self) -> npt.NDArray[np.float64]: ...
    @property
    def event_mode_code(self) -> _U8Array: ...
    @property
    def status(self) -> str: ...
    @property
    def steps(self) -> int: ...
    @property
    def dof(self) -> int: ...
    def _cached(self) -> list[str]: ...
    def __reduce__(self) -> tuple[type[RobotRun], tuple[Any, ...]]: ...

def robot_simulate(
    plant: _RobotModel,
    nominal: _RobotModel,
    axes: list[tuple[float, float, float]],
    references: list[Any],
    disturbance: Any,
    q0: npt.NDArray[np.float64],
    dq0: npt.NDArray[np.float64],
    t_end: float,
    rtol: float,
    atol: float,
    max_events: int,
    max_steps: int,
    samples: npt.NDArray[np.float64],
    rest_fraction: float,
    memory_budget: int | str | None = None,
) -> RobotRun: ...
def robot_replay(
    run: RobotRun,
    plant: _RobotModel,
    nominal: _RobotModel,
    axes: list[tuple[float, float, float]],
    references: list[Any],
    disturbance: Any,
    q0: npt.NDArray[np.float64],
    dq0: npt.NDArray[np.float64],
    t_end: float,
    rtol: float,
    atol: float,
    max_events: int,
    max_steps: int,
    samples: npt.NDArray[np.float64],
    rest_fraction: float,
    memory_budget: int | str | None = None,
) -> None: ...
def robot_names() -> tuple[list[str], list[str]]: ...
def robot_check_memory(
    dof: int, max_events: int, samples: int, memory_budget: int | str | None = None
) -> int: ...
def robot_example8() -> Example8: ...
def robot_equivalent_axes(
    truth: CartesianRobotModel, nominal: CartesianRobotModel, axes: list[_Law], force: list[float]
) -> list[EquivalentAxis]: ...
def robot_theorem5_violations(
    truth: CartesianRobotModel, nominal: CartesianRobotModel, axes: list[_Law], force: list[float]
) -> list[tuple[int, str]]: ...

# --- digital ---

ECP_INERTIA: float
ECP_DAMPING: float
ECP_TORQUE: float
ECP_CRUISE_SPEED: float
ECP_PERIOD: float
ECP_COUNTS_PER_REV: int
ECP_OBSERVER_GAIN: tuple[float, float]
DIGITAL_DEFAULT_MAX_SAMPLES: int
DIGITAL_ARRAY_BYTES_PER_SAMPLE: int
DIGITAL_BYTES_PER_SAMPLE: int

@final
class DigitalConfig:
    def __new__(
        cls,
        b: float,
        alpha: float,
        beta: float,
        d: float,
        period: float,
        observer: str,
        gain: tuple[float, float],
        counts_per_rev: int | None,
        noise_std: float,
        seed: int,
        delay: bool,
        u_max: float | None,
        coulomb: float,
        backlash: float | None,
        load_fraction: float,
        measure: str,
        max_samples: int,
    ) -> DigitalConfig: ...
    @property
    def b(self) -> float: ...
    @property
    def alpha(self) -> float: ...
    @property
    def beta(self) -> float: ...
    @property
    def d(self) -> float: ...
    @property
    def period(self) -> float: ...
    @property
    def observer(self) -> str: ...
    @property
    def gain(self) -> tuple[float, float]: ...
    @property
    def counts_per_rev(self) -> int | None: ...
    @property
    def noise_std(self) -> float: ...
    @property
    def seed(self) -> int: ...
    @property
    def delay(self) -> bool: ...
    @property
    def u_max(self) -> float | None: ...
    @property
    def coulomb(self) -> float: ...
    @property
    def backlash(self) -> float | None: ...
    @property
    def load_fraction(self) -> float: ...
    @property
    def measure(self) -> str: ...
    @property
    def max_samples(self) -> int: ...
    def __reduce__(self) -> tuple[Any, ...]: ...
    def __eq__(self, value: object, /) -> bool: ...

@final
class DigitalMetrics:
    @property
    def switching_frequency(self) -> float: ...
    @property
    def n_switches(self) -> int: ...
    @property
    def total_variation(self) -> float: ...
    @property
    def position_bound(self) -> float: ...
    @property
    def velocity_bound(self) -> float: ...
    @property
    def position_ratio(self) -> float: ...
    @property
    def velocity_ratio(self) -> float: ...
    @property
    def time_to_cruise(self) -> float: ...
    @property
    def cruise_rms(self) -> float: ...
    @property
    def cruise_max(self) -> float: ...
    @property
    def final_e1(self) -> float: ...
    @property
    def final_e2(self) -> float: ...

@final
class DigitalRun:
    def __new__(
        cls,
        config: DigitalConfig,
        t_end: float,
        target: float | None,
        t: npt.NDArray[np.float64],
        x: npt.NDArray[np.float64],
        y: npt.NDArray[np.float64],
        estimate: npt.NDArray[np.float64],
        u: npt.NDArray[np.float64],
        relay: npt.NDArray[np.int8],
        reference: npt.NDArray[np.float64],
        envelope: npt.NDArray[np.float64],
        x_end: npt.NDArray[np.float64],
        other: npt.NDArray[np.float64] | None = None,
        other_end: npt.NDArray[np.float64] | None = None,
    ) -> DigitalRun: ...
    @property
    def config(self) -> DigitalConfig: ...
    @property
    def t(self) -> npt.NDArray[np.float64]: ...
    @property
    def x(self) -> npt.NDArray[np.float64]: ...
    @property
    def y(self) -> npt.NDArray[np.float64]: ...
    @property
    def estimate(self) -> npt.NDArray[np.float64]: ...
    @property
    def u(self) -> npt.NDArray[np.float64]: ...
    @property
    def relay(self) -> npt.NDArray[np.int8]: ...
    @property
    def reference(self) -> npt.NDArray[np.float64]: ...
    @property
    def envelope(self) -> npt.NDArray[np.float64]: ...
    @property
    def x_end(self) -> npt.NDArray[np.float64]: ...
    @property
    def other(self) -> npt.NDArray[np.float64] | None: ...
    @property
    def other_end(self) -> npt.NDArray[np.float64] | None: ...
    @property
    def e(self) -> npt.NDArray[np.float64]: ...
    @property
    def t_end(self) -> float: ...
    @property
    def target(self) -> float | None: ...
    @property
    def nbytes(self) -> int: ...
    def __len__(self) -> int: ...
    def sample(self, times: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]: ...
    def metrics(self, window: float, band: float) -> DigitalMetrics: ...
    def check_config(self, config: DigitalConfig, target: float | None) -> None: ...
    def __reduce__(self) -> tuple[Any, ...]: ...
    def __eq__(self, value: object, /) -> bool: ...

@final
class DigitalReplay:
    @property
    def estimate(self) -> npt.NDArray[np.float64]: ...
    @property
    def relay(self) -> npt.NDArray[np.int8]: ...
    @property
    def u(self) -> npt.NDArray[np.float64]: ...

@final
class DigitalHeldResponse:
    @property
    def x(self) -> npt.NDArray[np.float64]: ...
    @property
    def dx(self) -> npt.NDArray[np.float64]: ...

@final
class DigitalSampledLaw:
    @property
    def position(self) -> float: ...
    @property
    def velocity(self) -> float: ...
    @property
    def switching_frequency(self) -> float: ...

@final
class DigitalObserverPoles:
    @property
    def continuous(self) -> npt.NDArray[np.complex128]: ...
    @property
    def discrete(self) -> npt.NDArray[np.complex128] | None: ...

@final
class DigitalNames:
    @property
    def metrics(self) -> list[str]: ...
    @property
    def observers(self) -> list[str]: ...
    @property
    def inputs(self) -> list[str]: ...

def digital_sample_count(t_end: float, period: float, max_samples: int) -> int: ...
def digital_simulate(
    config: DigitalConfig,
    x0: tuple[float, float],
    t_end: float,
    target: float,
    reference: npt.NDArray[np.float64] | None,
    memory_budget: int | str | None = None,
) -> DigitalRun: ...
def digital_check_memory(
    config: DigitalConfig,
    t_end: float,
    table: bool,
    memory_budget: int | str | None = None,
) -> int: ...
def digital_replay(
    y: npt.NDArray[np.float64],
    *,
    b: float,
    alpha: float,
    beta: float,
    period: float,
    observer: str,
    gain: tuple[float, float],
    delay: bool,
    target: float,
    u_max: float | None = None,
) -> DigitalReplay: ...
def digital_held_response(
    b: float,
    alpha: float,
    d: float,
    x0: tuple[float, float],
    s: npt.NDArray[np.float64],
    period: float,
) -> DigitalHeldResponse: ...
def digital_sampled_law(b: float, alpha: float, period: float) -> DigitalSampledLaw: ...
def digital_observer_poles(
    b: float, gain: tuple[float, float], period: float | None = None
) -> DigitalObserverPoles: ...
def digital_check_gain(
    b: float, gain: tuple[float, float], period: float | None = None
) -> None: ...
def digital_check_gain_for_any_b(gain: tuple[float, float], b_typical: float) -> None: ...
def digital_names() -> DigitalNames: ...
def digital_run_batch(
    inputs: dict[str, npt.NDArray[np.float64]],
    start: int,
    metrics: npt.NDArray[np.float64],
    status: npt.NDArray[np.uint8],
    *,
    t_end: float,
    gain: tuple[float, float],
    u_max: float | None,
    max_samples: int,
    load_fraction: float,
    measure: str,
    window: float,
    band: float,
    flag_invalid: bool,
    threads: int | None,
) -> tuple[list[tuple[int, int]], bool]: ...

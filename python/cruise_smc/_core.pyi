"""Private native module of cruise_smc (built from crates/smc_py). Not a public API."""

from typing import Any

import numpy as np
import numpy.typing as npt

__all__ = [
    "DEFAULT_MAX_EVENTS",
    "EVENT_BYTES",
    "axis_from_physical",
    "basin_codes",
    "check_axis",
    "check_events",
    "check_memory",
    "classify_analytic",
    "digital_check_gain",
    "digital_input_names",
    "digital_metrics",
    "digital_names",
    "digital_observer_poles",
    "digital_run_batch",
    "digital_sample",
    "digital_sample_count",
    "digital_simulate",
    "evaluate",
    "memory_budget",
    "names",
    "physical_memory",
    "robot_names",
    "robot_simulate",
    "run_batch",
    "run_status_names",
    "simulate",
]

DEFAULT_MAX_EVENTS: int
EVENT_BYTES: int

_FloatArray = npt.NDArray[np.float64]
_Inputs = tuple[_FloatArray, ...]

def check_axis(b: float, alpha: float, beta: float, d: float) -> None: ...
def axis_from_physical(
    inertia: float, damping: float, torque: float, cruise_speed: float, disturbance: float
) -> tuple[float, float, float, float]: ...
def names() -> tuple[list[str], list[str]]: ...
def simulate(
    b: float,
    alpha: float,
    beta: float,
    d: float,
    e1: float,
    e2: float,
    t_end: float | None,
    settle_tol: float | None,
    max_events: int,
) -> tuple[
    npt.NDArray[np.float64],
    npt.NDArray[np.float64],
    npt.NDArray[np.uint8],
    npt.NDArray[np.uint8],
]: ...
def evaluate(
    params: tuple[float, float, float, float],
    t: npt.NDArray[np.float64],
    e: npt.NDArray[np.float64],
    kind: npt.NDArray[np.uint8],
    mode: npt.NDArray[np.uint8],
    times: npt.NDArray[np.float64],
    quantity: str,
) -> npt.NDArray[np.float64]: ...
def run_batch(
    inputs: _Inputs,
    start: int,
    outputs: tuple[npt.NDArray[Any], ...],
    t_end: float | None,
    settle_tol: float | None,
    stop_at_arrival: bool,
    max_events: int,
    flag_invalid: bool,
    threads: int | None,
) -> tuple[list[tuple[int, int]], bool]: ...
def classify_analytic(
    inputs: _Inputs, flag_invalid: bool, threads: int | None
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
def basin_codes() -> tuple[int, int, int, int]: ...

# --- robot ---

_ModelSpec = tuple[str, list[float], Any]

def robot_simulate(
    plant: _ModelSpec,
    nominal: _ModelSpec,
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
) -> tuple[
    tuple[
        npt.NDArray[np.float64],
        npt.NDArray[np.float64],
        npt.NDArray[np.float64],
        npt.NDArray[np.float64],
        npt.NDArray[np.float64],
        npt.NDArray[np.float64],
        npt.NDArray[np.uint8],
    ],
    tuple[
        npt.NDArray[np.float64],
        npt.NDArray[np.int64],
        npt.NDArray[np.uint8],
        npt.NDArray[np.float64],
        npt.NDArray[np.float64],
        npt.NDArray[np.uint8],
    ],
    int,
]: ...
def robot_names() -> tuple[list[str], list[str]]: ...

# --- digital ---

def digital_sample_count(t_end: float, period: float, max_samples: int) -> int: ...
def digital_simulate(
    params: tuple[float, float, float, float],
    x0: tuple[float, float],
    t_end: float,
    settings: Any,
    target: float,
    reference: npt.NDArray[np.float64] | None,
) -> tuple[
    npt.NDArray[np.float64],
    npt.NDArray[np.float64],
    npt.NDArray[np.float64],
    npt.NDArray[np.float64],
    npt.NDArray[np.float64],
    npt.NDArray[np.int8],
    npt.NDArray[np.float64],
    npt.NDArray[np.float64],
    tuple[float, float],
    tuple[npt.NDArray[np.float64], tuple[float, float]] | None,
]: ...
def digital_metrics(
    params: tuple[float, float, float, float],
    settings: Any,
    t_end: float,
    run: tuple[Any, ...],
    target: float | None,
    window: float,
    band: float,
) -> list[tuple[str, float]]: ...
def digital_sample(
    params: tuple[float, float, float, float],
    settings: Any,
    t: npt.NDArray[np.float64],
    x: npt.NDArray[np.float64],
    u: npt.NDArray[np.float64],
    t_end: float,
    times: npt.NDArray[np.float64],
) -> npt.NDArray[np.float64]: ...
def digital_observer_poles(
    b: float, gain: tuple[float, float], period: float | None = None
) -> tuple[list[tuple[float, float]], list[tuple[float, float]] | None]: ...
def digital_check_gain(
    b: float, gain: tuple[float, float], period: float | None = None
) -> None: ...
def digital_names() -> tuple[list[str], list[str]]: ...
def digital_run_batch(
    inputs: list[npt.NDArray[np.float64]],
    start: int,
    metrics: npt.NDArray[np.float64],
    status: npt.NDArray[np.uint8],
    t_end: float,
    settings: Any,
    window: float,
    band: float,
    flag_invalid: bool,
    threads: int | None,
) -> None: ...
def digital_input_names() -> list[str]: ...

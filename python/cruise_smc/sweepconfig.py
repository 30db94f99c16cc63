"""Sweep descriptions in TOML (or YAML) and sweep outcome files (``cruise-smc sweep``).

A config names the samples, the uncertain inputs and the stopping rules::

    n = 100000              # samples
    seed = 1
    method = "random"       # random, sobol or lhs
    output = "sweep.parquet"

    [inputs]                # x1, x2, b, alpha, beta required; d, target default to 0
    x1 = {uniform = [-2, 2]}
    x2 = 0.0
    b = {relative = 0.3, nominal = 2.427}          # uniform on nominal*(1 -+ 0.3)
    alpha = {normal = [4.854, 0.2]}                # mean, standard deviation
    beta = {relative = 0.1, nominal = 1.0, kind = "normal"}

    [run]                   # stopping rules of every run (see cruise_smc.run_batch)
    t_end = 10.0
    settle_tol = 0.01
    stop_at_arrival = false
    max_events = 1000000
    chunk_size = 65536
    threads = 2

Every key is checked; an unknown or malformed one raises ``ValueError`` naming it.
"""

from __future__ import annotations

import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from .batch import INPUT_NAMES
from .montecarlo import Normal, SweepResult, Uniform, relative

TOP_KEYS = ("n", "seed", "method", "output", "inputs", "run")
RUN_KEYS = ("t_end", "settle_tol", "stop_at_arrival", "max_events", "chunk_size", "threads")


@dataclass(frozen=True)
class SweepConfig:
    """A parsed sweep description: the arguments of :func:`cruise_smc.montecarlo.monte_carlo`."""

    n: int
    seed: int
    method: str
    spec: dict[str, Any]
    options: dict[str, Any]
    output: Path | None


def _read(path: Path) -> dict[str, Any]:
    suffix = path.suffix.lower()
    if suffix in (".yaml", ".yml"):
        try:
            import yaml
        except ImportError as exc:
            raise ImportError("a YAML sweep config needs PyYAML: pip install pyyaml") from exc
        with path.open(encoding="utf-8") as fh:
            try:
                data = yaml.safe_load(fh)
            except yaml.YAMLError as exc:
                raise ValueError(f"config {path}: invalid YAML: {exc}") from exc
    elif suffix == ".toml":
        if sys.version_info >= (3, 11):
            import tomllib
        else:  # pragma: no cover - Python 3.10
            import tomli as tomllib
        with path.open("rb") as fh:
            try:
                data = tomllib.load(fh)
            except tomllib.TOMLDecodeError as exc:
                raise ValueError(f"config {path}: invalid TOML: {exc}") from exc
    else:
        raise ValueError(f"config {path}: the suffix must be .toml, .yaml or .yml")
    if not isinstance(data, dict):
        raise ValueError(f"config {path}: the top level must be a table of keys")
    return data


def _number(where: str, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise ValueError(f"config {where} must be a number, got {value!r}")
    return float(value)


def _pair(where: str, value: Any) -> tuple[float, float]:
    if not isinstance(value, list) or len(value) != 2:
        raise ValueError(f"config {where} must be a list of two numbers, got {value!r}")
    return _number(where, value[0]), _number(where, value[1])


def _input(name: str, value: Any) -> Any:
    """A constant or a distribution from ``{uniform = [lo, hi]}``, ``{normal = [mean, std]}``
    or ``{relative = spread, nominal = value, kind = "uniform"|"normal"}``."""
    where = f"inputs.{name}"
    if not isinstance(value, dict):
        return _number(where, value)
    kinds = [k for k in ("uniform", "normal", "relative") if k in value]
    if len(kinds) != 1:
        raise ValueError(
            f"config {where} must have exactly one of uniform, normal, relative; got "
            f"{sorted(value)}"
        )
    kind = kinds[0]
    allowed = {
        "uniform": {"uniform"},
        "normal": {"normal"},
        "relative": {"relative", "nominal", "kind"},
    }[kind]
    extra = sorted(set(value) - allowed)
    if extra:
        raise ValueError(f"config {where}: unknown keys {extra} for a {kind} input")
    if kind == "uniform":
        lo, hi = _pair(f"{where}.uniform", value["uniform"])
        return Uniform(lo, hi)
    if kind == "normal":
        mean, std = _pair(f"{where}.normal", value["normal"])
        return Normal(mean, std)
    if "nominal" not in value:
        raise ValueError(f"config {where}: relative needs nominal = VALUE")
    shape = value.get("kind", "uniform")
    if shape not in ("uniform", "normal"):
        raise ValueError(f"config {where}.kind must be 'uniform' or 'normal', got {shape!r}")
    return relative(
        _number(f"{where}.nominal", value["nominal"]),
        _number(f"{where}.relative", value["relative"]),
        shape,
    )


def _int(where: str, value: Any) -> int:
    if isinstance(value, bool) or not isinstance(value, int):
        raise ValueError(f"config {where} must be an integer, got {value!r}")
    return value


def load_config(path: Path) -> SweepConfig:
    """Parse and check a sweep description (see the module docstring).

    Raises
    ------
    ValueError
        Unreadable syntax, unknown keys, missing inputs, wrong types; the message names the key.
    OSError
        The file cannot be read.
    ImportError
        A YAML file without PyYAML installed.
    """
    data = _read(Path(path))
    unknown = sorted(set(data) - set(TOP_KEYS))
    if unknown:
        raise ValueError(f"config: unknown keys {unknown}; known: {list(TOP_KEYS)}")
    for key in ("n", "inputs"):
        if key not in data:
            raise ValueError(f"config: missing key {key!r}")
    inputs = data["inputs"]
    if not isinstance(inputs, dict):
        raise ValueError("config inputs must be a table")
    bad = sorted(set(inputs) - set(INPUT_NAMES))
    if bad:
        raise ValueError(f"config inputs: unknown names {bad}; known: {list(INPUT_NAMES)}")
    spec = {name: _input(name, v) for name, v in inputs.items()}
    run = data.get("run", {})
    if not isinstance(run, dict):
        raise ValueError("config run must be a table")
    bad = sorted(set(run) - set(RUN_KEYS))
    if bad:
        raise ValueError(f"config run: unknown keys {bad}; known: {list(RUN_KEYS)}")
    options: dict[str, Any] = {}
    for key, v in run.items():
        where = f"run.{key}"
        if key in ("t_end", "settle_tol"):
            options[key] = _number(where, v)
        elif key == "stop_at_arrival":
            if not isinstance(v, bool):
                raise ValueError(f"config {where} must be true or false, got {v!r}")
            options[key] = v
        else:
            options[key] = _int(where, v)
    output = data.get("output")
    if output is not None and not isinstance(output, str):
        raise ValueError(f"config output must be a file name, got {output!r}")
    method = data.get("method", "random")
    if not isinstance(method, str):
        raise ValueError(f"config method must be a string, got {method!r}")
    return SweepConfig(
        n=_int("n", data["n"]),
        seed=_int("seed", data.get("seed", 0)),
        method=method,
        spec=spec,
        options=options,
        output=None if output is None else Path(output),
    )


#: The libraries each output format needs, with the hint printed when one is missing.
WRITERS: dict[str, tuple[tuple[str, str], ...]] = {
    ".csv": (("pandas", "pip install pandas"),),
    ".parquet": (("pandas", "pip install pandas"), ("pyarrow", "pip install pyarrow")),
    ".nc": (("pandas", "pip install pandas"), ("xarray", "pip install xarray")),
}
FORMAT_NAMES = {".csv": "CSV", ".parquet": "Parquet", ".nc": "NetCDF"}


def check_output(path: Path) -> str:
    """The output format of ``path`` from its suffix, after checking that the libraries it
    needs import (so that a sweep never runs only to fail at writing).

    Raises
    ------
    ValueError
        An unknown suffix.
    ImportError
        A library the format needs is missing.
    """
    import importlib

    suffix = path.suffix.lower()
    if suffix not in WRITERS:
        raise ValueError(f"output {path}: the suffix must be one of {', '.join(WRITERS)}")
    for module, hint in WRITERS[suffix]:
        try:
            importlib.import_module(module)
        except ImportError as exc:
            raise ImportError(f"{FORMAT_NAMES[suffix]} output needs {module}: {hint}") from exc
    return suffix


def write_outcomes(sweep: SweepResult, path: Path) -> Path:
    """Write one row per completed sample (uncertain inputs, then outcomes) to ``path``:
    Parquet (pandas + pyarrow), CSV (pandas) or NetCDF (xarray; dimension ``sample``).

    Raises
    ------
    ValueError
        An unknown suffix.
    ImportError
        The library the format needs is missing.
    """
    suffix = check_output(path)
    df = sweep.to_pandas()
    if suffix == ".csv":
        df.to_csv(path, index=False)
    elif suffix == ".parquet":
        df.to_parquet(path, index=False)
    else:
        import xarray as xr

        ds = xr.Dataset.from_dataframe(df.reset_index(drop=True).rename_axis("sample"))
        # NetCDF3 (scipy engine) has no unsigned or 64-bit integers: store counts as int32
        # when they fit and codes as int16.
        for name in ("basin", "status"):
            ds[name] = ds[name].astype("int16")
        if ds["n_switches"].size == 0 or int(ds["n_switches"].max()) < 2**31:
            ds["n_switches"] = ds["n_switches"].astype("int32")
        else:
            ds["n_switches"] = ds["n_switches"].astype("float64")
        ds.attrs["seed"] = sweep.sampler.seed
        ds.attrs["method"] = sweep.sampler.method
        ds.to_netcdf(path)
    return path

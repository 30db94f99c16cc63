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

A digital sweep (:func:`cruise_smc.digital.monte_carlo`: the sampled-data loop with its
defects, one row of chattering metrics per run) sets ``engine = "digital"``::

    engine = "digital"      # default "exact" (the event-driven engine above)
    n = 400
    method = "lhs"

    [inputs]                # also: d, target, period, counts_per_rev (0: unquantized),
    x1 = 0.5                # coulomb, backlash, noise_std, delay (0/1), observer
    x2 = 1.5
    b = 2.427
    alpha = 4.854
    beta = 1.0
    period = {uniform = [1e-3, 8e-3]}
    coulomb = {uniform = [0.0, 0.2]}
    counts_per_rev = 16000  # a distribution is rounded to integers
    observer = "discrete"   # discrete, continuous, difference or ideal
    delay = {choice = [0, 1], weights = [0.8, 0.2]}    # a discrete distribution

    [run]                   # t_end required; gain = [k1, k2], u_max, max_samples,
    t_end = 10.0            # load_fraction, measure ("motor"/"load"), window, band,
    window = 0.5            # chunk_size, threads

Every key is checked; an unknown or malformed one raises ``ValueError`` naming it.
"""

from __future__ import annotations

import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from . import digital as dg
from .batch import INPUT_NAMES
from .montecarlo import Choice, Normal, SweepResult, Uniform, relative

TOP_KEYS = ("engine", "n", "seed", "method", "output", "inputs", "run")
RUN_KEYS = ("t_end", "settle_tol", "stop_at_arrival", "max_events", "chunk_size", "threads")
#: The engines of ``engine = ...``: the exact event-driven one and the digital loop.
ENGINES = ("exact", "digital")
#: Inputs of a digital sweep (the noise seed is drawn per run, not an input).
DIGITAL_INPUT_NAMES = tuple(k for k in dg.INPUT_NAMES if k != "seed")
#: ``[run]`` keys of a digital sweep (the keyword arguments of dg.monte_carlo).
DIGITAL_RUN_KEYS = (
    "t_end",
    "gain",
    "u_max",
    "max_samples",
    "load_fraction",
    "measure",
    "window",
    "band",
    "chunk_size",
    "threads",
)


@dataclass(frozen=True)
class SweepConfig:
    """A parsed sweep description: the arguments of :func:`cruise_smc.montecarlo.monte_carlo`
    (``engine = "exact"``) or :func:`cruise_smc.digital.monte_carlo` (``"digital"``)."""

    n: int
    seed: int
    method: str
    spec: dict[str, Any]
    options: dict[str, Any]
    output: Path | None
    engine: str = "exact"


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


def _input(name: str, value: Any, names: tuple[str, ...] = ()) -> Any:
    """A constant or a distribution from ``{uniform = [lo, hi]}``, ``{normal = [mean, std]}``,
    ``{relative = spread, nominal = value, kind = "uniform"|"normal"}`` or ``{choice =
    [v1, v2, ...], weights = [w1, w2, ...]}`` (weights optional; the values numbers, or one
    of ``names``)."""
    where = f"inputs.{name}"
    if not isinstance(value, dict):
        return _number(where, value)
    kinds = [k for k in ("uniform", "normal", "relative", "choice") if k in value]
    if len(kinds) != 1:
        raise ValueError(
            f"config {where} must have exactly one of uniform, normal, relative, choice; got "
            f"{sorted(value)}"
        )
    kind = kinds[0]
    allowed = {
        "uniform": {"uniform"},
        "normal": {"normal"},
        "relative": {"relative", "nominal", "kind"},
        "choice": {"choice", "weights"},
    }[kind]
    extra = sorted(set(value) - allowed)
    if extra:
        raise ValueError(f"config {where}: unknown keys {extra} for a {kind} input")
    if kind == "choice":
        return _choice(where, value, names)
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


def _choice(where: str, value: dict[str, Any], names: tuple[str, ...]) -> Choice:
    values = value["choice"]
    if not isinstance(values, list) or not values:
        raise ValueError(f"config {where}.choice must be a non-empty list, got {values!r}")
    vals: list[float | str] = []
    for v in values:
        if isinstance(v, str) and v in names:
            vals.append(v)
        elif isinstance(v, str):
            raise ValueError(
                f"config {where}.choice values must be numbers"
                + (f" or one of {list(names)}" if names else "")
                + f", got {v!r}"
            )
        else:
            vals.append(_number(f"{where}.choice", v))
    weights = value.get("weights")
    if weights is None:
        return Choice(tuple(vals))
    if not isinstance(weights, list):
        raise ValueError(f"config {where}.weights must be a list of numbers, got {weights!r}")
    w = tuple(_number(f"{where}.weights", x) for x in weights)
    try:
        return Choice(tuple(vals), w)
    except ValueError as exc:
        raise ValueError(f"config {where}: {exc}") from exc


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
    engine = data.get("engine", "exact")
    if engine not in ENGINES:
        raise ValueError(f"config engine must be one of {list(ENGINES)}, got {engine!r}")
    digital = engine == "digital"
    inputs = data["inputs"]
    if not isinstance(inputs, dict):
        raise ValueError("config inputs must be a table")
    names = DIGITAL_INPUT_NAMES if digital else INPUT_NAMES
    bad = sorted(set(inputs) - set(names))
    if bad:
        raise ValueError(
            f"config inputs: unknown names {bad} for the {engine} engine; known: {list(names)}"
        )
    spec = {
        name: _observer(v) if digital and name == "observer" else _input(name, v)
        for name, v in inputs.items()
    }
    run = data.get("run", {})
    if not isinstance(run, dict):
        raise ValueError("config run must be a table")
    keys = DIGITAL_RUN_KEYS if digital else RUN_KEYS
    bad = sorted(set(run) - set(keys))
    if bad:
        raise ValueError(
            f"config run: unknown keys {bad} for the {engine} engine; known: {list(keys)}"
        )
    options = _digital_options(run) if digital else _exact_options(run)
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
        engine=engine,
    )


def _observer(value: Any) -> Any:
    """``inputs.observer``: a name of :data:`cruise_smc.digital.OBSERVERS`, a code (its
    index there) or a ``{choice = [...]}`` of names or codes (the only distribution a coded
    input takes: :func:`cruise_smc.digital.monte_carlo` refuses the others)."""
    if isinstance(value, str):
        if value not in dg.OBSERVERS:
            raise ValueError(
                f"config inputs.observer must be one of {list(dg.OBSERVERS)}, got {value!r}"
            )
        return value
    return _input("observer", value, dg.OBSERVERS)


def _exact_options(run: dict[str, Any]) -> dict[str, Any]:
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
    return options


def _digital_options(run: dict[str, Any]) -> dict[str, Any]:
    if "t_end" not in run:
        raise ValueError("config run.t_end is required by the digital engine")
    options: dict[str, Any] = {}
    for key, v in run.items():
        where = f"run.{key}"
        if key in ("t_end", "u_max", "load_fraction", "window", "band"):
            options[key] = _number(where, v)
        elif key == "gain":
            options[key] = _pair(where, v)
        elif key == "measure":
            if v not in ("motor", "load"):
                raise ValueError(f"config {where} must be 'motor' or 'load', got {v!r}")
            options[key] = v
        else:
            options[key] = _int(where, v)
    return options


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


#: Column of a partial sweep file: the index of each completed sample.
SAMPLE_COLUMN = "sample_index"


def partial_path(path: Path) -> Path:
    """Where an interrupted sweep bound for ``path`` is written: ``NAME.partial.SUFFIX``."""
    return path.with_name(f"{path.stem}.partial{path.suffix}")


def write_outcomes(
    sweep: SweepResult | dg.DigitalSweep, path: Path, *, partial: bool = False
) -> Path:
    """Write one row per completed sample (uncertain inputs, then outcomes) to ``path``:
    Parquet (pandas + pyarrow), CSV (pandas) or NetCDF (xarray; dimension ``sample``). A
    digital sweep writes every completed row (uncertain inputs, metrics, ``status``: 4 flags
    an invalid row, whose metrics are NaN). With ``partial`` (an interrupted sweep, exact or
    digital), the first column ``sample_index`` gives each row's sample index, so that
    :func:`read_partial` can resume it (NetCDF files also get the attribute ``partial = 1``).

    Raises
    ------
    ValueError
        An unknown suffix.
    ImportError
        The library the format needs is missing.
    """
    suffix = check_output(path)
    df = sweep.to_pandas()
    if partial:
        import numpy as np

        df.insert(0, SAMPLE_COLUMN, np.flatnonzero(sweep.completed))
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
            if name in ds:
                ds[name] = ds[name].astype("int16")
        if ds["n_switches"].dtype.kind not in "iu":
            pass  # the digital metrics: float64, NaN on invalid rows
        elif ds["n_switches"].size == 0 or int(ds["n_switches"].max()) < 2**31:
            ds["n_switches"] = ds["n_switches"].astype("int32")
        else:
            ds["n_switches"] = ds["n_switches"].astype("float64")
        ds.attrs["seed"] = sweep.sampler.seed
        ds.attrs["method"] = sweep.sampler.method
        ds.attrs["partial"] = int(partial)
        ds.to_netcdf(path)
    return path


def read_partial(path: Path, cfg: SweepConfig, n: int) -> SweepResult | dg.DigitalSweep:
    """The interrupted sweep in ``path`` (written by ``write_outcomes(..., partial=True)``) as
    the result of the sweep ``cfg`` with ``n`` samples, to pass as ``resume=``: a
    :class:`SweepResult` for :func:`cruise_smc.montecarlo.monte_carlo`, or with ``engine =
    "digital"`` a :class:`cruise_smc.digital.DigitalSweep` for
    :func:`cruise_smc.digital.monte_carlo`.

    Raises
    ------
    ValueError
        Not a partial sweep file (no ``sample_index`` column), other columns than this
        sweep's, sample indices outside ``0..n`` or repeated, or drawn inputs that differ from
        this config's (another seed, spec or method).
    """
    import numpy as np
    import pandas as pd

    from .batch import OUTPUT_NAMES, BatchResult, empty_outputs
    from .montecarlo import Sampler, SweepOptions

    suffix = check_output(path)
    if suffix == ".csv":
        df = pd.read_csv(path)
    elif suffix == ".parquet":
        df = pd.read_parquet(path)
    else:
        import xarray as xr

        with xr.open_dataset(path) as ds:
            df = ds.to_dataframe().reset_index(drop=True)
    digital = cfg.engine == "digital"
    if digital:
        sampler = dg._sampler(cfg.spec, n, cfg.seed, cfg.method)
        outputs: tuple[str, ...] = (*dg.METRIC_NAMES, "status")
    else:
        sampler = Sampler(dict(cfg.spec), seed=cfg.seed, n=n, method=cfg.method)
        outputs = OUTPUT_NAMES
    expected = {SAMPLE_COLUMN, *sampler.uncertain, *outputs}
    if SAMPLE_COLUMN not in df.columns:
        raise ValueError(
            f"--resume {path}: not a partial sweep file (no {SAMPLE_COLUMN} column); an "
            "interrupted sweep writes NAME.partial.SUFFIX"
        )
    if set(df.columns) != expected:
        raise ValueError(
            f"--resume {path}: its columns {sorted(df.columns)} are not those of this sweep "
            f"{sorted(expected)}"
        )
    idx = df[SAMPLE_COLUMN].to_numpy()
    if idx.size and (idx.min() < 0 or idx.max() >= n or np.unique(idx).size != idx.size):
        raise ValueError(
            f"--resume {path}: sample indices must be distinct and in 0..{n - 1} (n = {n})"
        )
    completed = np.zeros(n, dtype=bool)
    completed[idx] = True
    inputs = {k: np.full(n, np.nan) for k in sampler.uncertain}
    for k, arr in inputs.items():
        arr[idx] = df[k].to_numpy(dtype=np.float64)
    if idx.size and sampler.uncertain:
        # The first completed sample's chunk, drawn again: another seed or spec differs.
        first = int(idx.min())
        again = dg._draw(sampler, first, first + 1) if digital else sampler.draw(first, first + 1)
        for k in sampler.uncertain:
            if again[k][0] != inputs[k][first]:
                raise ValueError(
                    f"--resume {path}: sample {first} has {k} = {inputs[k][first]!r} but this "
                    f"config draws {again[k][0]!r}: the file is from another sweep (seed, "
                    "inputs or method)"
                )
    if digital:
        metrics = {k: np.full(n, np.nan) for k in dg.METRIC_NAMES}
        for k, arr in metrics.items():
            arr[idx] = df[k].to_numpy(dtype=np.float64)
        status = np.full(n, dg.NOT_RUN, dtype=np.uint8)
        status[idx] = df["status"].to_numpy().astype(np.uint8)
        opts = {k: v for k, v in cfg.options.items() if k != "chunk_size"}
        d_options = dg._sweep_options(**opts)
        return dg.DigitalSweep(sampler, d_options, inputs, metrics, status, completed)
    fields = {f for f in SweepOptions.__dataclass_fields__}
    options = SweepOptions(**{k: v for k, v in cfg.options.items() if k in fields})
    outs = empty_outputs(n)
    for name, arr in outs.items():
        arr[idx] = df[name].to_numpy().astype(arr.dtype)
    outcomes = BatchResult(**outs, interrupted=not bool(completed.all()))
    return SweepResult(sampler, options, inputs, outcomes, completed)

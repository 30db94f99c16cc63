"""Sweep descriptions in TOML (or YAML) and sweep outcome files (``cruise-smc sweep``).

A config names the samples, the uncertain inputs and the stopping rules::

    n = 100000              # samples
    seed = 1
    method = "random"       # random, sobol or lhs
    output = "sweep.parquet"
    estimator = "plain"     # or "conditional": exact basin probabilities averaged over
                            # parameter draws (cruise_smc.conditional; exact engine only)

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

    [storage_options]       # optional, with --dataset URL: its fsspec filesystem's options
    client_kwargs = {endpoint_url = "http://localhost:9000"}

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

Every key is checked by the pydantic models :class:`ExactConfig` and :class:`DigitalConfig`
(by ``engine``): an unknown, missing or malformed key raises ``ValueError`` naming the file,
the key path (e.g. ``inputs.b.relative``) and the rule; numbers are never read from strings.
"""

from __future__ import annotations

import sys
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Any, Literal

import numpy as np
import numpy.typing as npt
from pydantic import (
    AfterValidator,
    AllowInfNan,
    BaseModel,
    ConfigDict,
    Discriminator,
    Field,
    PlainValidator,
    Strict,
    StrictBool,
    StrictInt,
    Tag,
    ValidationError,
    model_validator,
)

from . import digital as dg
from ._validate import show
from .basin import UNDECIDED, Basin
from .batch import RunStatus
from .digital.sweep import _sampler, _sweep_options, draw
from .montecarlo import Choice, Normal, SweepResult, Uniform, relative

if TYPE_CHECKING:
    import pandas as pd

#: The engines of ``engine = ...``: the exact event-driven one and the digital loop.
ENGINES = ("exact", "digital")
#: Inputs of a digital sweep (the noise seed is drawn per run, not an input).
DIGITAL_INPUT_NAMES = tuple(k for k in dg.INPUT_NAMES if k != "seed")


#: A number of a config: a float written as a number (never read from text), finite.
StrictFloat = Annotated[float, Strict(), AllowInfNan(False)]
#: Size limits of a config file, checked before its values are validated (a file above them
#: is refused in one line naming the key path where it breaks them).
MAX_CONFIG_BYTES = 1 << 20
#: Deepest nesting of tables and lists (a distribution's list is at depth 3: inputs.x1.uniform).
MAX_DEPTH = 8
#: Most values (tables, lists and scalars, YAML aliases counted at every use) in a config.
MAX_VALUES = 100_000


# -- the models of a config file (pydantic v2) ----------------------------------------------
class _Table(BaseModel):
    """A TOML/YAML table: unknown keys are errors, values are never converted from text."""

    model_config = ConfigDict(extra="forbid", frozen=True)


class _Distribution(_Table):
    """A table that describes a distribution; its object is built once while validating, so
    that its own rule (e.g. ``high > low``) is an error at the table's key path."""

    def build(self) -> Any:
        """The :mod:`cruise_smc.montecarlo` distribution."""
        raise NotImplementedError  # pragma: no cover - every subclass defines it

    @model_validator(mode="after")
    def _buildable(self) -> _Distribution:
        self.build()
        return self


class UniformInput(_Distribution):
    """``{uniform = [low, high]}``: :class:`~cruise_smc.montecarlo.Uniform`."""

    uniform: tuple[StrictFloat, StrictFloat]

    def build(self) -> Uniform:
        return Uniform(*self.uniform)


class NormalInput(_Distribution):
    """``{normal = [mean, std]}``: :class:`~cruise_smc.montecarlo.Normal`."""

    normal: tuple[StrictFloat, StrictFloat]

    def build(self) -> Normal:
        return Normal(*self.normal)


class RelativeInput(_Distribution):
    """``{relative = spread, nominal = value, kind = "uniform" | "normal"}``:
    :func:`~cruise_smc.montecarlo.relative`."""

    relative: StrictFloat
    nominal: StrictFloat
    kind: Literal["uniform", "normal"] = "uniform"

    def build(self) -> Uniform | Normal:
        return relative(self.nominal, self.relative, self.kind)


class _Weighted(_Distribution):
    weights: list[StrictFloat] | None = None

    def _choice(self, values: list[float] | list[float | str]) -> Choice:
        return Choice(tuple(values), None if self.weights is None else tuple(self.weights))


class ChoiceInput(_Weighted):
    """``{choice = [v1, v2, ...], weights = [w1, w2, ...]}`` (weights optional):
    :class:`~cruise_smc.montecarlo.Choice` of numbers."""

    choice: list[StrictFloat] = Field(min_length=1)

    def build(self) -> Choice:
        return self._choice(self.choice)


def _observer_name(value: str) -> str:
    if value not in dg.OBSERVERS:
        raise ValueError(f"must be one of {list(dg.OBSERVERS)}")
    return value


def _observer_value(value: Any) -> float | str:
    """A value of an observer choice: a name of :data:`cruise_smc.digital.OBSERVERS` or a
    number (its code)."""
    if isinstance(value, str) and value in dg.OBSERVERS:
        return value
    if isinstance(value, int | float) and not isinstance(value, bool):
        return float(value)
    raise ValueError(f"must be a number or one of {list(dg.OBSERVERS)}")


class ObserverChoiceInput(_Weighted):
    """``inputs.observer = {choice = [...]}``: observer names or codes."""

    choice: list[Annotated[float | str, PlainValidator(_observer_value)]] = Field(min_length=1)

    def build(self) -> Choice:
        return self._choice(self.choice)


#: The distribution tables by their key (one of these keys names the table's kind).
DISTRIBUTIONS: dict[str, type[_Distribution]] = {
    "uniform": UniformInput,
    "normal": NormalInput,
    "relative": RelativeInput,
    "choice": ChoiceInput,
}
_KIND_RULE = "a table needs exactly one of the keys " + ", ".join(DISTRIBUTIONS)


def _kind(value: Any) -> str | None:
    """The tag of an input: ``number`` (anything that is not a table: the number check
    names it) or the one distribution key of a table (``None``: not exactly one)."""
    if not isinstance(value, dict):
        return "number"
    kinds = [k for k in DISTRIBUTIONS if k in value]
    return kinds[0] if len(kinds) == 1 else None


def _observer_kind(value: Any) -> str | None:
    """:func:`_kind`, and ``name`` for a string (an observer's name)."""
    return "name" if isinstance(value, str) else _kind(value)


#: An input: a number or a distribution table.
Input = Annotated[
    Annotated[StrictFloat, Tag("number")]
    | Annotated[UniformInput, Tag("uniform")]
    | Annotated[NormalInput, Tag("normal")]
    | Annotated[RelativeInput, Tag("relative")]
    | Annotated[ChoiceInput, Tag("choice")],
    Discriminator(_kind, custom_error_type="input_kind", custom_error_message=_KIND_RULE),
]
#: ``inputs.observer``: a name, a code, or a choice of names or codes (the other tables are
#: refused by :func:`cruise_smc.digital.monte_carlo`, naming the rule).
Observer = Annotated[
    Annotated[StrictFloat, Tag("number")]
    | Annotated[str, AfterValidator(_observer_name), Tag("name")]
    | Annotated[UniformInput, Tag("uniform")]
    | Annotated[NormalInput, Tag("normal")]
    | Annotated[RelativeInput, Tag("relative")]
    | Annotated[ObserverChoiceInput, Tag("choice")],
    Discriminator(_observer_kind, custom_error_type="input_kind", custom_error_message=_KIND_RULE),
]


class ExactInputs(_Table):
    """``[inputs]`` of the exact engine (``d`` and ``target`` default to 0)."""

    x1: Input
    x2: Input
    b: Input
    alpha: Input
    beta: Input
    d: Input = 0.0
    target: Input = 0.0


class DigitalInputs(ExactInputs):
    """``[inputs]`` of the digital engine (the defaults of
    :data:`cruise_smc.digital.INPUT_DEFAULTS`)."""

    period: Input = dg.INPUT_DEFAULTS["period"]
    counts_per_rev: Input = dg.INPUT_DEFAULTS["counts_per_rev"]
    coulomb: Input = dg.INPUT_DEFAULTS["coulomb"]
    backlash: Input = dg.INPUT_DEFAULTS["backlash"]
    noise_std: Input = dg.INPUT_DEFAULTS["noise_std"]
    delay: Input = dg.INPUT_DEFAULTS["delay"]
    observer: Observer = "discrete"


class ExactRun(_Table):
    """``[run]`` of the exact engine: keyword arguments of
    :func:`cruise_smc.montecarlo.monte_carlo` (only those given are passed)."""

    t_end: StrictFloat | None = None
    settle_tol: StrictFloat | None = None
    stop_at_arrival: StrictBool = False
    max_events: StrictInt | None = None
    chunk_size: StrictInt | None = None
    threads: StrictInt | None = None


class DigitalRun(_Table):
    """``[run]`` of the digital engine: keyword arguments of
    :func:`cruise_smc.digital.monte_carlo` (``t_end`` required)."""

    t_end: StrictFloat
    gain: tuple[StrictFloat, StrictFloat] | None = None
    u_max: StrictFloat | None = None
    max_samples: StrictInt | None = None
    load_fraction: StrictFloat | None = None
    measure: Literal["motor", "load"] = "motor"
    window: StrictFloat | None = None
    band: StrictFloat | None = None
    chunk_size: StrictInt | None = None
    threads: StrictInt | None = None


class _SweepFile(_Table):
    engine: Literal["exact", "digital"] = "exact"
    n: StrictInt
    seed: StrictInt = 0
    method: Literal["random", "sobol", "lhs"] = "random"
    output: str | None = None
    estimator: Literal["plain", "conditional"] = "plain"
    storage_options: dict[str, Any] | None = None


class ExactConfig(_SweepFile):
    """A config file of the exact engine (``engine = "exact"``, the default)."""

    inputs: ExactInputs
    run: ExactRun = ExactRun()


class DigitalConfig(_SweepFile):
    """A config file of the digital engine (``engine = "digital"``)."""

    inputs: DigitalInputs
    run: DigitalRun


TOP_KEYS = tuple(ExactConfig.model_fields)
RUN_KEYS = tuple(ExactRun.model_fields)
#: ``[run]`` keys of a digital sweep (the keyword arguments of dg.monte_carlo).
DIGITAL_RUN_KEYS = tuple(DigitalRun.model_fields)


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
    #: ``"conditional"``: the basin probabilities averaged over parameter draws
    #: (:mod:`cruise_smc.conditional`, exact engine only).
    estimator: str = "plain"
    #: ``[storage_options]``: the fsspec filesystem options of a ``--dataset`` URL.
    storage_options: dict[str, Any] | None = None


def _read(path: Path) -> dict[str, Any]:
    suffix = path.suffix.lower()
    if suffix not in (".toml", ".yaml", ".yml"):
        raise ValueError(f"config {path}: the suffix must be .toml, .yaml or .yml")
    try:
        with path.open("rb") as f:
            raw = f.read(MAX_CONFIG_BYTES + 1)
    except FileNotFoundError:
        raise FileNotFoundError(f"config {path}: no such file") from None
    except IsADirectoryError:
        raise IsADirectoryError(f"config {path}: is a folder, not a file") from None
    if len(raw) > MAX_CONFIG_BYTES:
        raise ValueError(f"config {path}: larger than {MAX_CONFIG_BYTES} bytes (1 MiB)")
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise ValueError(
            f"config {path}: not a text file (not UTF-8: byte {exc.start} is "
            f"{raw[exc.start : exc.start + 1]!r})"
        ) from None
    data = _parse_toml(path, text) if suffix == ".toml" else _parse_yaml(path, text)
    if not isinstance(data, dict):
        raise ValueError(f"config {path}: the top level must be a table of keys")
    return data


def _too_deep(path: Path) -> ValueError:
    return ValueError(
        f"config {path}: nested too deeply (a config has at most {MAX_DEPTH} levels of "
        "tables and lists)"
    )


def _parse_toml(path: Path, text: str) -> Any:
    """The TOML document, within the size limits (:func:`_check_tree`)."""
    if sys.version_info >= (3, 11):
        import tomllib
    else:  # pragma: no cover - Python 3.10
        import tomli as tomllib
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ValueError(f"config {path}: invalid TOML: {exc}") from None
    except RecursionError:
        raise _too_deep(path) from None

    def children(value: Any) -> list[tuple[str, Any]] | None:
        if isinstance(value, dict):
            return [(str(k), v) for k, v in value.items()]
        if isinstance(value, list):
            return [(f"[{i}]", v) for i, v in enumerate(value)]
        return None

    _check_tree(path, data, children)
    return data


def _parse_yaml(path: Path, text: str) -> Any:
    """The YAML document (safe types only), refused with its key path if a key is given twice
    in one table or it breaks the size limits with its aliases expanded (:func:`_check_tree`);
    checked on the composed nodes, before any value is built."""
    try:
        import yaml
    except ImportError as exc:
        raise ImportError(
            f"config {path}: a YAML sweep config needs PyYAML: pip install 'cruise_smc[yaml]'"
        ) from exc
    loader = yaml.SafeLoader(text)
    try:
        node = loader.get_single_node()
        if node is None:
            return None

        def children(n: Any) -> list[tuple[str, Any]] | None:
            if isinstance(n, yaml.MappingNode):
                keys = [k.value if isinstance(k, yaml.ScalarNode) else "?" for k, _ in n.value]
                seen: set[str] = set()
                for k in keys:
                    if k in seen and k != "<<":
                        raise _DuplicateKeyError(k)
                    seen.add(k)
                return [(k, v) for k, (_, v) in zip(keys, n.value, strict=True)]
            if isinstance(n, yaml.SequenceNode):
                return [(f"[{i}]", v) for i, v in enumerate(n.value)]
            return None

        _check_tree(path, node, children)
        return loader.construct_document(node)
    except yaml.YAMLError as exc:
        raise ValueError(f"config {path}: invalid YAML: {_one_line(str(exc))}") from None
    except RecursionError:
        raise _too_deep(path) from None
    finally:
        loader.dispose()


class _DuplicateKeyError(Exception):
    """A key given twice in one YAML table (raised by a ``children`` of :func:`_check_tree`)."""

    def __init__(self, key: str) -> None:
        super().__init__(key)
        self.key = key


def _one_line(text: str) -> str:
    return " ".join(text.split())


def _key_path(keys: tuple[str, ...]) -> str:
    """``inputs.x1.uniform[0]`` of the keys from the top level (long keys shortened)."""
    out = ""
    for k in keys:
        label = k if len(k) <= 40 else show(k)
        out += label if label.startswith("[") else (f".{label}" if out else label)
    return out or "the top level"


def _check_tree(path: Path, root: Any, children: Any) -> None:
    """Refuse a document nested deeper than :data:`MAX_DEPTH`, with more than
    :data:`MAX_VALUES` values (a shared value, a YAML alias, counted at each use), or with a
    value that contains itself (a recursive YAML alias); ``children(value)`` lists the
    ``(key, child)`` pairs of a table or list (``None`` for a scalar). Shared values are
    measured once, so the walk is linear in the document, however far its aliases expand.

    Raises
    ------
    ValueError
        One line naming the file and the key path where the document breaks a limit.
    """
    measured: dict[int, tuple[int, int]] = {}  # id -> (values, height)
    open_: set[int] = set()
    total = 0

    def walk(value: Any, keys: tuple[str, ...]) -> tuple[int, int]:
        nonlocal total
        if len(keys) > MAX_DEPTH:
            raise ValueError(
                f"config {path}: {_key_path(keys[: MAX_DEPTH + 1])}: nested deeper than "
                f"{MAX_DEPTH} levels of tables and lists"
            )
        known = measured.get(id(value))
        if known is None:
            if id(value) in open_:
                raise ValueError(
                    f"config {path}: {_key_path(keys)}: a YAML alias refers to a value that "
                    "contains it (a recursive value)"
                )
            try:
                items = children(value)
            except _DuplicateKeyError as dup:
                raise ValueError(
                    f"config {path}: {_key_path((*keys, dup.key))}: duplicate key (given twice "
                    "in the same table)"
                ) from None
            size, height = 1, 0
            if items:
                open_.add(id(value))
                for key, child in items:
                    n, h = walk(child, (*keys, key))
                    size, height = size + n, max(height, h + 1)
                open_.discard(id(value))
            known = measured[id(value)] = (size, height)
            total += 1
        elif len(keys) + known[1] > MAX_DEPTH:
            walk_too_deep(value, keys)
        else:
            total += known[0]
        if total > MAX_VALUES:
            raise ValueError(
                f"config {path}: {_key_path(keys)}: the config holds more than {MAX_VALUES} "
                "values (YAML aliases count at each use)"
            )
        return known

    def walk_too_deep(value: Any, keys: tuple[str, ...]) -> None:
        measured.clear()  # measure the shared value again, at this depth: it fails there
        walk(value, keys)

    walk(root, ())


def _explain(error: Any, model: type[_SweepFile], engine: str) -> str:
    """``key.path: rule`` of one pydantic error (the tags of the input unions left out)."""
    raw = tuple(error["loc"])
    loc = raw[:2] + raw[3:] if raw[:1] == ("inputs",) and len(raw) > 2 else raw
    kind, msg = error["type"], str(error["msg"]).removeprefix("Value error, ")
    if kind == "extra_forbidden":
        parent = raw[:-1]
        if parent[:1] == ("inputs",) and len(parent) == 3 and parent[2] in DISTRIBUTIONS:
            table = f"a {parent[2]} input"
            known = tuple(DISTRIBUTIONS[str(parent[2])].model_fields)
        else:
            sub = model.model_fields[str(parent[0])].annotation if parent else model
            assert isinstance(sub, type)  # the inputs and run tables are models
            table = f"the {engine} engine"
            known = tuple(sub.model_fields)
        msg = f"unknown key for {table}; known: {', '.join(known)}"
    elif kind == "missing":
        msg = "required" + (f" by the {engine} engine" if loc[:1] == ("run",) else "")
    elif kind != "value_error":
        msg += f", got {show(error['input'])}"
    return f"{'.'.join(map(str, loc)) or 'the top level'}: {msg}"


def _spec(inputs: ExactInputs) -> dict[str, Any]:
    """The spec of the inputs given (the others take the engine's defaults)."""
    spec: dict[str, Any] = {}
    for name in type(inputs).model_fields:
        if name in inputs.model_fields_set:
            v = getattr(inputs, name)
            spec[name] = v.build() if isinstance(v, _Distribution) else v
    return spec


def load_config(path: Path) -> SweepConfig:
    """Parse and check a sweep description (see the module docstring) with the pydantic
    models :class:`ExactConfig` or :class:`DigitalConfig` (by ``engine``).

    Raises
    ------
    ValueError
        Unreadable syntax or encoding, unknown keys, missing keys, wrong types: the message
        names the file and, for each broken rule, the key path (e.g. ``inputs.b.relative``).
    OSError
        The file does not exist or cannot be read (the message names it).
    ImportError
        A YAML file without PyYAML installed.
    """
    path = Path(path)
    data = _read(path)
    digital = data.get("engine") == "digital"
    model: type[ExactConfig] | type[DigitalConfig] = DigitalConfig if digital else ExactConfig
    try:
        cfg = model.model_validate(data)
    except ValidationError as exc:
        errors = exc.errors(include_url=False)
        engine = "digital" if digital else "exact"  # the model's (an unknown one is an error)
        shown = [_explain(e, model, engine) for e in errors[:6]]
        more = f"; and {len(errors) - 6} more" if len(errors) > 6 else ""
        head = f"{len(errors)} errors: " if len(errors) > 1 else ""
        raise ValueError(f"config {path}: {head}{'; '.join(shown)}{more}") from None
    if digital and cfg.estimator != "plain":
        raise ValueError(
            f"config {path}: estimator: 'conditional' is for the exact engine (the digital "
            "loop has no closed-form basin probabilities); drop it or use engine = 'exact'"
        )
    return SweepConfig(
        n=cfg.n,
        seed=cfg.seed,
        method=cfg.method,
        spec=_spec(cfg.inputs),
        options=cfg.run.model_dump(exclude_unset=True),
        output=None if cfg.output is None else Path(cfg.output),
        engine=cfg.engine,
        estimator=cfg.estimator,
        storage_options=cfg.storage_options,
    )


#: The libraries each output format needs, with the hint printed when one is missing.
WRITERS: dict[str, tuple[tuple[str, str], ...]] = {
    ".csv": (("pandas", "pip install pandas"),),
    ".parquet": (("pandas", "pip install pandas"), ("pyarrow", "pip install pyarrow")),
    ".nc": (
        ("pandas", "pip install pandas"),
        ("xarray", "pip install xarray"),
        ("netCDF4", "pip install netCDF4"),
    ),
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
#: The labels of the coded columns of an outcome file, by code: ``basin`` (the names of
#: :class:`cruise_smc.Basin`, ``UNDECIDED`` for :data:`cruise_smc.UNDECIDED`) and ``status``
#: (:class:`cruise_smc.RunStatus` in lower case, the names of ``Trajectory.status``; a
#: digital row is ``end`` or ``invalid``).
CODE_LABELS: dict[str, dict[int, str]] = {
    "basin": {**{int(b): b.name for b in Basin}, UNDECIDED: "UNDECIDED"},
    "status": {int(s): s.name.lower() for s in RunStatus},
}
#: CSV and Parquet files give each coded column ``NAME`` a label column ``NAME_label`` next to
#: it (categorical in Parquet); NetCDF files give the coded variable the CF attributes
#: ``flag_values`` and ``flag_meanings`` instead.
LABEL_SUFFIX = "_label"


def partial_path(path: Path) -> Path:
    """Where an interrupted sweep bound for ``path`` is written: ``NAME.partial.SUFFIX``."""
    return path.with_name(f"{path.stem}.partial{path.suffix}")


def _labels(name: str, codes: npt.NDArray[np.uint8]) -> Any:
    """The categorical labels of a coded column (every label a category, in code order)."""
    import pandas as pd

    table = CODE_LABELS[name]
    index = np.full(256, -1, dtype=np.int64)
    index[list(table)] = np.arange(len(table))
    cat = index[codes]
    if np.any(cat < 0):
        raise ValueError(f"{name}: the codes {sorted(set(codes[cat < 0]))} have no label")
    return pd.Categorical.from_codes(cat, categories=list(table.values()))


def write_outcomes(
    sweep: SweepResult | dg.DigitalSweep, path: Path, *, partial: bool = False
) -> Path:
    """Write one row per completed sample (uncertain inputs, then outcomes) to ``path``:
    Parquet (pandas + pyarrow), CSV (pandas) or NetCDF-4 (xarray + netCDF4; dimension
    ``sample``). A digital sweep writes every completed row (uncertain inputs, metrics,
    ``status``: 4 flags an invalid row, whose metrics are NaN). With ``partial`` (an
    interrupted sweep, exact or digital), the first column ``sample_index`` gives each row's
    sample index, so that :func:`read_partial` can resume it (NetCDF files also get the
    attribute ``partial = 1``).

    The coded columns ``basin`` and ``status`` keep their integer codes and get their labels
    (:data:`CODE_LABELS`): a column ``basin_label`` next to ``basin`` in CSV (text) and
    Parquet (categorical), the attributes ``flag_values`` and ``flag_meanings`` in NetCDF.
    Every column keeps its dtype in Parquet and NetCDF (``n_switches`` uint64, the codes
    uint8); :func:`read_outcomes` reads any of the three back with the sweep's dtypes.

    Raises
    ------
    ValueError
        An unknown suffix.
    ImportError
        The library the format needs is missing.
    OSError
        The file cannot be written (a full disk: NetCDF's HDF errors are raised as this too).
    """
    suffix = check_output(path)
    df = sweep.to_pandas().reset_index(drop=True)
    if partial:
        df.insert(0, SAMPLE_COLUMN, np.flatnonzero(sweep.completed))
    coded = [name for name in CODE_LABELS if name in df.columns]
    if suffix == ".nc":
        import xarray as xr

        ds = xr.Dataset.from_dataframe(df.rename_axis("sample"))
        for name in coded:
            table = CODE_LABELS[name]
            ds[name].attrs["flag_values"] = np.array(list(table), dtype=np.uint8)
            ds[name].attrs["flag_meanings"] = " ".join(table.values())
        ds.attrs["seed"] = sweep.sampler.seed
        ds.attrs["method"] = sweep.sampler.method
        ds.attrs["partial"] = int(partial)
        try:
            ds.to_netcdf(path, format="NETCDF4", engine="netcdf4")
        except RuntimeError as exc:  # the HDF5 library's failures, e.g. a full disk
            raise OSError(
                f"NetCDF output could not be written ({_one_line(str(exc))}): the disk may be "
                "full, or the file system refuses the write"
            ) from None
        return path
    for name in coded:
        at = df.columns.get_loc(name)
        assert isinstance(at, int)  # column names are unique
        df.insert(at + 1, name + LABEL_SUFFIX, _labels(name, df[name].to_numpy()))
    if suffix == ".csv":
        df.to_csv(path, index=False)
    else:
        df.to_parquet(path, index=False)
    return path


def _dtypes(columns: Any, engine: str) -> dict[str, np.dtype[Any]]:
    """The dtype of each column of an outcome table of ``engine``: the sweep's."""
    from .batch import empty_outputs

    known: dict[str, np.dtype[Any]] = (
        {k: a.dtype for k, a in empty_outputs(1).items()}
        if engine == "exact"
        else {"status": np.dtype(np.uint8)}
    )
    known[SAMPLE_COLUMN] = np.dtype(np.int64)
    return {c: known.get(c, np.dtype(np.float64)) for c in columns}


def read_outcomes(path: Path, engine: str = "exact") -> pd.DataFrame:
    """The table that :func:`write_outcomes` wrote to ``path`` (CSV, Parquet or NetCDF), as
    ``sweep.to_pandas()`` of the ``engine``'s sweep (``"exact"`` or ``"digital"``) with a
    default index: the same columns (``sample_index`` first in a partial file) with the
    same dtypes; the label columns are checked against the codes and left out.

    Raises
    ------
    ValueError
        An unknown suffix or engine, a label column that disagrees with its codes.
    ImportError
        The library the format needs is missing.
    """
    import pandas as pd

    if engine not in ENGINES:
        raise ValueError(f"engine must be one of {list(ENGINES)}, got {engine!r}")
    suffix = check_output(path)
    if suffix == ".csv":
        df = pd.read_csv(path)
    elif suffix == ".parquet":
        df = pd.read_parquet(path)
    else:
        import xarray as xr

        with xr.open_dataset(path) as ds:
            df = ds.to_dataframe().reset_index(drop=True)
    for name in CODE_LABELS:
        label = name + LABEL_SUFFIX
        if label in df.columns:
            want = _labels(name, df[name].to_numpy().astype(np.uint8))
            if not np.array_equal(np.asarray(want, dtype=object), df[label].to_numpy(object)):
                raise ValueError(f"{path}: the column {label} disagrees with the codes {name}")
            df = df.drop(columns=label)
    return df.astype(_dtypes(df.columns, engine))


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
    from .batch import OUTPUT_NAMES, BatchResult, empty_outputs
    from .montecarlo import Sampler, SweepOptions

    df = read_outcomes(path, cfg.engine)
    digital = cfg.engine == "digital"
    if digital:
        sampler = _sampler(cfg.spec, n, cfg.seed, cfg.method)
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
        again = draw(sampler, first, first + 1) if digital else sampler.draw(first, first + 1)
        for k in sampler.uncertain:
            if again[k][0] != inputs[k][first]:
                raise ValueError(
                    f"--resume {path}: sample {first} has {k} = {show(inputs[k][first])} but this "
                    f"config draws {show(again[k][0])}: the file is from another sweep (seed, "
                    "inputs or method)"
                )
    if digital:
        metrics = {k: np.full(n, np.nan) for k in dg.METRIC_NAMES}
        for k, arr in metrics.items():
            arr[idx] = df[k].to_numpy(dtype=np.float64)
        status = np.full(n, dg.NOT_RUN, dtype=np.uint8)
        status[idx] = df["status"].to_numpy().astype(np.uint8)
        opts = {k: v for k, v in cfg.options.items() if k != "chunk_size"}
        d_options = _sweep_options(**opts)
        return dg.DigitalSweep(sampler, d_options, inputs, metrics, status, completed)
    fields = {f for f in SweepOptions.__dataclass_fields__}
    options = SweepOptions(**{k: v for k, v in cfg.options.items() if k in fields})
    outs = empty_outputs(n)
    for name, arr in outs.items():
        arr[idx] = df[name].to_numpy().astype(arr.dtype)
    outcomes = BatchResult(**outs, interrupted=not bool(completed.all()))
    return SweepResult(sampler, options, inputs, outcomes, completed)

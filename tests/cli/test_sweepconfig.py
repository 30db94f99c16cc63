"""The sweep config files of ``cruise-smc sweep``: the pydantic models accept every config the
docs show, and each error names the file, the key path and the rule."""

from __future__ import annotations

import argparse
import inspect
import re
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import pytest

import cruise_smc as cs
import cruise_smc.digital as dg
import cruise_smc.montecarlo as mc
import cruise_smc.sweepconfig as sc
from cruise_smc import cli
from cruise_smc.batch import INPUT_NAMES, RunStatus
from cruise_smc.montecarlo import Choice, Normal, Uniform

DOCS = Path(__file__).resolve().parents[2] / "docs"
GOOD = "n = 10\n[inputs]\nx1 = 0.5\nx2 = 0.0\nb = 1.0\nalpha = 5.0\nbeta = 1.0\n"


def docstring_configs() -> list[str]:
    """The two configs of the module docstring (its ``::`` blocks)."""
    doc = sc.__doc__
    assert doc is not None
    blocks = re.findall(r"::\n\n((?:    .*\n|\n)+)", doc)
    assert len(blocks) == 2
    return [re.sub(r"(?m)^    ", "", b) for b in blocks]


def cli_md_configs() -> list[str]:
    """The TOML configs written by docs/cli.md (``config = \"\"\"...\"\"\"`` cells)."""
    text = (DOCS / "cli.md").read_text(encoding="utf-8")
    found = re.findall(r'= """\\\n(.*?)"""', text, flags=re.S)
    assert len(found) >= 2, "docs/cli.md writes an exact and a digital config"
    return list(found)


def cli_md_toml_configs() -> list[str]:
    """The ``toml`` blocks of docs/cli.md (shown, not executed by the docs build)."""
    text = (DOCS / "cli.md").read_text(encoding="utf-8")
    found = re.findall(r"```toml\n(.*?)```", text, flags=re.S)
    assert found
    return list(found)


def help_configs() -> list[str]:
    """The config example of ``cruise-smc sweep --help`` (its indented lines)."""
    parser = cli.build_parser()
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    epilog = sub.choices["sweep"].epilog
    assert epilog is not None and epilog.startswith("CONFIG example:\n")
    block = epilog.split("\n\nA digital sweep")[0].removeprefix("CONFIG example:\n")
    return [re.sub(r"(?m)^  ", "", block)]


@pytest.mark.parametrize(
    "which",
    [
        "docstring",
        pytest.param("cli.md", marks=pytest.mark.source_tree),
        pytest.param("cli.md toml", marks=pytest.mark.source_tree),
        "--help",
    ],
)
def test_the_documented_configs_are_accepted(tmp_path: Path, which: str) -> None:
    texts = {
        "docstring": docstring_configs,
        "cli.md": cli_md_configs,
        "cli.md toml": cli_md_toml_configs,
        "--help": help_configs,
    }[which]()
    engines = set()
    for i, text in enumerate(texts):
        path = tmp_path / f"c{i}.toml"
        path.write_text(text, encoding="utf-8")
        cfg = sc.load_config(path)
        engines.add(cfg.engine)
        assert cfg.n >= 1 and cfg.spec and cfg.options
    assert engines == ({"exact", "digital"} if len(texts) > 1 else {"exact"})


def test_the_docstring_configs_parse_to_these_arguments(tmp_path: Path) -> None:
    exact, digital = docstring_configs()
    (tmp_path / "e.toml").write_text(exact)
    cfg = sc.load_config(tmp_path / "e.toml")
    assert (cfg.n, cfg.seed, cfg.method, cfg.output) == (100000, 1, "random", Path("sweep.parquet"))
    assert cfg.spec == {
        "x1": Uniform(-2.0, 2.0),
        "x2": 0.0,
        "b": mc.relative(2.427, 0.3),
        "alpha": Normal(4.854, 0.2),
        "beta": mc.relative(1.0, 0.1, "normal"),
    }
    assert cfg.options == {
        "t_end": 10.0,
        "settle_tol": 0.01,
        "stop_at_arrival": False,
        "max_events": 1000000,
        "chunk_size": 65536,
        "threads": 2,
    }
    assert all(type(v) is float for v in cfg.options.values() if not isinstance(v, bool | int))
    (tmp_path / "d.toml").write_text(digital)
    cfg = sc.load_config(tmp_path / "d.toml")
    assert cfg.engine == "digital" and cfg.method == "lhs" and cfg.seed == 0
    assert cfg.spec["delay"] == Choice((0.0, 1.0), (0.8, 0.2))
    assert cfg.spec["observer"] == "discrete" and cfg.spec["counts_per_rev"] == 16000.0
    assert cfg.options == {"t_end": 10.0, "window": 0.5}  # only the keys given


def test_the_models_have_the_engines_names() -> None:
    """One source: the models' keys are the engines' inputs and keyword arguments."""
    assert tuple(sc.ExactInputs.model_fields) == INPUT_NAMES
    assert set(sc.DigitalInputs.model_fields) == set(sc.DIGITAL_INPUT_NAMES)
    exact = inspect.signature(mc.monte_carlo).parameters
    assert set(sc.RUN_KEYS) <= set(exact)
    digital = inspect.signature(dg.monte_carlo).parameters
    assert set(sc.DIGITAL_RUN_KEYS) <= set(digital)
    for name in sc.DIGITAL_RUN_KEYS:  # the models' defaults are the engine's
        default = sc.DigitalRun.model_fields[name].default
        if default is not None and name != "t_end":
            assert default == digital[name].default, name
    for name in ("period", "coulomb", "backlash", "counts_per_rev", "noise_std", "delay"):
        assert sc.DigitalInputs.model_fields[name].default == dg.INPUT_DEFAULTS[name]


@pytest.mark.parametrize(
    ("edit", "needles"),
    [
        # A string is not a number, even one that reads as one.
        (
            ("b = 1.0", 'b = {relative = "0.3", nominal = 1.0}'),
            ["inputs.b.relative: Input should be a valid number, got '0.3'"],
        ),
        (("b = 1.0", "b = {relative = 0.3}"), ["inputs.b.nominal: required"]),
        (
            ("b = 1.0", 'b = {relative = 0.3, nominal = 1.0, kind = "beta"}'),
            ["inputs.b.kind: Input should be 'uniform' or 'normal', got 'beta'"],
        ),
        (("b = 1.0", "b = {uniform = [2, 1]}"), ["inputs.b: Uniform needs high > low"]),
        (
            ("b = 1.0", "b = {uniform = [1, 2, 3]}"),
            ["inputs.b.uniform: Tuple should have at most 2 items"],
        ),
        (
            ("b = 1.0", "b = {uniform = [1, 2], std = 1}"),
            ["inputs.b.std: unknown key for a uniform input; known: uniform"],
        ),
        (
            ("b = 1.0", "b = {uniform = [1, 2], normal = [1, 2]}"),
            ["inputs.b: a table needs exactly one of the keys uniform, normal, relative, choice"],
        ),
        (("b = 1.0", "b = true"), ["inputs.b: Input should be a valid number, got True"]),
        (("b = 1.0", "b = {choice = []}"), ["inputs.b.choice: List should have at least 1 item"]),
        (
            ("b = 1.0", "b = {choice = [1, 2], weights = [1]}"),
            ["inputs.b: Choice needs one weight per value"],
        ),
        (("beta = 1.0\n", ""), ["inputs.beta: required"]),
        (
            ("x1 = 0.5", "x3 = 0.5"),
            [
                "inputs.x1: required",
                "inputs.x3: unknown key for the exact engine; known: x1, x2, b, alpha, beta, d, "
                "target",
            ],
        ),
        (("n = 10", "n = 10.0"), ["n: Input should be a valid integer, got 10.0"]),
        (("n = 10", "n = 10\nseed = '1'"), ["seed: Input should be a valid integer, got '1'"]),
        (
            ("n = 10", "n = 10\nmethod = 'halton'"),
            ["method: Input should be 'random', 'sobol' or 'lhs', got 'halton'"],
        ),
        (
            ("n = 10", "n = 10\nouput = 'x.csv'"),
            [
                "ouput: unknown key for the exact engine; known: engine, n, seed, method, output, "
                "estimator, storage_options, inputs, run"
            ],
        ),
        (("n = 10\n", ""), ["n: required"]),
        (
            ("n = 10", "n = 10\nengine = 'analog'\nmode = 1"),
            [
                "2 errors: engine: Input should be 'exact' or 'digital', got 'analog'; mode: "
                "unknown key for the exact engine"
            ],
        ),
        (
            ("beta = 1.0\n", "beta = 1.0\n[run]\nstop_at_arrival = 1\nthreads = 1.5\n"),
            [
                "2 errors: run.stop_at_arrival: Input should be a valid boolean, got 1; "
                "run.threads: Input should be a valid integer, got 1.5"
            ],
        ),
    ],
)
def test_errors_name_the_file_the_key_path_and_the_rule(
    tmp_path: Path, edit: tuple[str, str], needles: list[str]
) -> None:
    path = tmp_path / "bad.toml"
    assert edit[0] in GOOD
    path.write_text(GOOD.replace(edit[0], edit[1], 1))
    with pytest.raises(ValueError) as info:
        sc.load_config(path)
    msg = str(info.value)
    assert msg.startswith(f"config {path}: "), msg
    for needle in needles:
        assert needle in msg, msg
    assert "\n" not in msg


def test_digital_errors_name_the_key_path(tmp_path: Path) -> None:
    digital = "engine = 'digital'\n" + GOOD + "[run]\nt_end = 1.0\n"
    cases = {
        "observer = 'kalman'": "inputs.observer: must be one of ['",
        "observer = {choice = ['ideal', 'kalman']}": "inputs.observer.choice.1: must be a number",
        "delay = {choice = [0, 'yes']}": "inputs.delay.choice.1: Input should be a valid number",
        "period = '1ms'": "inputs.period: Input should be a valid number, got '1ms'",
        "settle_tol = 0.1": "inputs.settle_tol: unknown key for the digital engine",
    }
    for line, needle in cases.items():
        path = tmp_path / "d.toml"
        path.write_text(digital.replace("[run]", line + "\n[run]"))
        with pytest.raises(ValueError, match=re.escape(needle)):
            sc.load_config(path)
    path.write_text(digital + "gain = [1.0, 'x']\nmeasure = 'shaft'\n")
    with pytest.raises(ValueError) as info:
        sc.load_config(path)
    assert "run.gain.1: Input should be a valid number, got 'x'" in str(info.value)
    assert "run.measure: Input should be 'motor' or 'load', got 'shaft'" in str(info.value)
    path.write_text(digital.replace("t_end = 1.0", ""))
    with pytest.raises(ValueError, match=r"d\.toml: run\.t_end: required by the digital engine"):
        sc.load_config(path)
    path.write_text(digital.replace("[run]\nt_end = 1.0\n", ""))
    with pytest.raises(ValueError, match=r"d\.toml: run: required by the digital engine"):
        sc.load_config(path)


def test_yaml_errors_name_the_key_path(tmp_path: Path) -> None:
    pytest.importorskip("yaml")
    path = tmp_path / "s.yaml"
    path.write_text("n: 10\ninputs: {x1: 0.5, x2: 0, b: {normal: [1, '2']}, alpha: 5, beta: 1}\n")
    with pytest.raises(ValueError, match=r"s\.yaml: inputs\.b\.normal\.1: Input should be a valid"):
        sc.load_config(path)
    path.write_text("- 1\n- 2\n")
    with pytest.raises(ValueError, match=r"s\.yaml: the top level must be a table of keys"):
        sc.load_config(path)


def test_a_missing_yaml_file_is_file_not_found_even_without_pyyaml(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setitem(sys.modules, "yaml", None)  # PyYAML not installed
    for name in ("missing.yaml", "missing.yml", "missing.toml"):
        with pytest.raises(FileNotFoundError, match=f"config {tmp_path / name}: no such file"):
            sc.load_config(tmp_path / name)
    path = tmp_path / "there.yaml"
    path.write_text(GOOD.replace(" = ", ": "))
    with pytest.raises(ImportError, match=r"there\.yaml: a YAML sweep config needs PyYAML"):
        sc.load_config(path)
    (tmp_path / "dir.toml").mkdir()
    with pytest.raises(IsADirectoryError, match=r"dir\.toml: is a folder, not a file"):
        sc.load_config(tmp_path / "dir.toml")


@pytest.mark.parametrize("suffix", [".toml", ".yaml"])
def test_a_binary_config_names_the_file(tmp_path: Path, suffix: str) -> None:
    path = tmp_path / f"image{suffix}"
    path.write_bytes(b"\x89PNG\r\n\x1a\n\x00\x00\x00\rIHDR\xff\xfe")
    with pytest.raises(ValueError, match=rf"config {re.escape(str(path))}: not a text file"):
        sc.load_config(path)


# -- outcome files: labels and dtypes ------------------------------------------------------
FORMATS = [".csv", ".parquet", ".nc"]


@pytest.fixture(scope="module")
def exact_sweep() -> mc.SweepResult:
    """A sweep with invalid rows (b <= 0), undecided basins (settled before the axis) and
    every basin, so that every code column holds several codes."""
    spec = {"x1": Uniform(-2, 2), "x2": Uniform(-3, 3), "b": Uniform(-1, 3), "alpha": 5.0}
    sw = mc.monte_carlo(
        {**spec, "beta": 1.0}, 400, seed=3, t_end=10.0, settle_tol=0.01, progress=False
    )
    basins = set(sw.outcomes.basin.tolist())
    assert {*map(int, cs.Basin), cs.UNDECIDED} <= basins
    assert {int(RunStatus.INVALID), int(RunStatus.SETTLED)} <= set(sw.outcomes.status.tolist())
    return sw


@pytest.fixture(scope="module")
def digital_sweep() -> dg.DigitalSweep:
    spec = {"x1": 0.5, "x2": 1.5, "b": 2.427, "alpha": 4.854, "beta": 1.0}
    sw = dg.monte_carlo({**spec, "period": Uniform(-2e-3, 8e-3)}, 24, seed=2, t_end=1.0)
    assert set(sw.status.tolist()) == {0, 4}
    return sw


@pytest.mark.parametrize("suffix", FORMATS)
@pytest.mark.parametrize("engine", ["exact", "digital"])
def test_outcome_files_round_trip_with_their_dtypes(
    tmp_path: Path,
    suffix: str,
    engine: str,
    exact_sweep: mc.SweepResult,
    digital_sweep: dg.DigitalSweep,
) -> None:
    sw: mc.SweepResult | dg.DigitalSweep = exact_sweep if engine == "exact" else digital_sweep
    want = sw.to_pandas().reset_index(drop=True)
    path = sc.write_outcomes(sw, tmp_path / f"o{suffix}")
    got = sc.read_outcomes(path, engine)
    pd.testing.assert_frame_equal(got, want)  # values, columns and dtypes
    if engine == "exact":
        assert got["n_switches"].dtype == np.uint64 and got["basin"].dtype == np.uint8
    assert got["status"].dtype == np.uint8
    # A partial file: sample_index first, int64.
    part = sc.write_outcomes(sw, tmp_path / f"p.partial{suffix}", partial=True)
    back = sc.read_outcomes(part, engine)
    assert back.columns[0] == sc.SAMPLE_COLUMN and back[sc.SAMPLE_COLUMN].dtype == np.int64
    pd.testing.assert_frame_equal(back.drop(columns=sc.SAMPLE_COLUMN), want)


def expected_labels(name: str, codes: Any) -> list[str]:
    return [sc.CODE_LABELS[name][int(c)] for c in codes]


def test_the_code_labels_are_the_enum_names() -> None:
    assert sc.CODE_LABELS["basin"] == {0: "GAMMA_R", 1: "GAMMA_L", 2: "T", 255: "UNDECIDED"}
    assert sc.CODE_LABELS["basin"] == {
        **{int(b): b.name for b in cs.Basin},
        cs.UNDECIDED: "UNDECIDED",
    }
    assert sc.CODE_LABELS["status"] == {int(s): s.name.lower() for s in RunStatus}
    assert sc.CODE_LABELS["status"][4] == "invalid"
    tr = cs.simulate(cs.Axis(1.0, 5.0, 1.0), (0.5, 0.0), settle_tol=1e-3)
    assert tr.status in sc.CODE_LABELS["status"].values()  # the names of Trajectory.status


def test_parquet_has_categorical_labels_and_keeps_dtypes(
    tmp_path: Path, exact_sweep: mc.SweepResult
) -> None:
    path = sc.write_outcomes(exact_sweep, tmp_path / "o.parquet")
    df = pd.read_parquet(path)  # a plain reader, no cruise_smc
    want = exact_sweep.to_pandas().reset_index(drop=True)
    cols = list(want.columns)
    for name in ("status", "basin"):
        cols.insert(cols.index(name) + 1, f"{name}_label")
    assert list(df.columns) == cols
    for name in ("basin", "status"):
        label = df[f"{name}_label"]
        assert isinstance(label.dtype, pd.CategoricalDtype)
        assert list(label.cat.categories) == list(sc.CODE_LABELS[name].values())
        assert label.tolist() == expected_labels(name, want[name])
        assert df[name].dtype == np.uint8
    assert df["n_switches"].dtype == np.uint64
    assert (df.loc[df["status_label"] == "invalid", "b"] <= 0).all()


def test_netcdf_has_flag_attributes_and_keeps_dtypes(
    tmp_path: Path, exact_sweep: mc.SweepResult, digital_sweep: dg.DigitalSweep
) -> None:
    xr = pytest.importorskip("xarray")
    path = sc.write_outcomes(exact_sweep, tmp_path / "o.nc")
    want = exact_sweep.to_pandas().reset_index(drop=True)
    with xr.open_dataset(path) as ds:  # a plain reader
        assert {k: v.dtype for k, v in ds.data_vars.items()} == want.dtypes.to_dict()
        assert ds["n_switches"].dtype == np.uint64  # the full range of the count
        for name in ("basin", "status"):
            attrs = ds[name].attrs
            table = sc.CODE_LABELS[name]
            np.testing.assert_array_equal(attrs["flag_values"], list(table))
            assert attrs["flag_values"].dtype == np.uint8
            assert attrs["flag_meanings"].split() == list(table.values())
        assert ds.attrs["seed"] == 3 and ds.attrs["partial"] == 0
    dpath = sc.write_outcomes(digital_sweep, tmp_path / "d.nc")
    with xr.open_dataset(dpath) as ds:
        assert ds["status"].dtype == np.uint8 and ds["n_switches"].dtype == np.float64
        assert ds["status"].attrs["flag_meanings"].split()[4] == "invalid"


def test_csv_has_label_columns(tmp_path: Path, exact_sweep: mc.SweepResult) -> None:
    path = sc.write_outcomes(exact_sweep, tmp_path / "o.csv")
    with path.open(encoding="utf-8") as fh:
        header = fh.readline().strip().split(",")
    assert header[header.index("basin") + 1] == "basin_label"
    assert header[header.index("status") + 1] == "status_label"
    df = pd.read_csv(path)
    for name in ("basin", "status"):
        assert df[f"{name}_label"].tolist() == expected_labels(name, df[name])
    # A label edited by hand that disagrees with its code is refused on reading.
    df.loc[0, "basin_label"] = "T" if df.loc[0, "basin"] != 2 else "GAMMA_R"
    df.to_csv(path, index=False)
    with pytest.raises(ValueError, match="the column basin_label disagrees with the codes basin"):
        sc.read_outcomes(path)
    with pytest.raises(ValueError, match="engine must be one of"):
        sc.read_outcomes(path, "analog")

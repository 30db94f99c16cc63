"""The documentation covers the public API: every name of ``cruise_smc.__all__`` appears in the
API reference sources (``docs/api/cruise_smc.md``) and has a docstring, so does every name of
``cruise_smc.robot.__all__`` (``docs/api/robot.md``), and the functions and
constructors that validate input say which errors they raise. Also checks that every
``testref`` of the docs names an existing test (the docs build checks it too)."""

from __future__ import annotations

import inspect
import re
import types
from pathlib import Path

import pytest

import cruise_smc as cs
from cruise_smc import distributed, montecarlo
from cruise_smc import robot as rb

#: Reads the repository's files: skipped against an installed wheel (tests/conftest.py).
pytestmark = pytest.mark.source_tree

ROOT = Path(__file__).resolve().parents[2]
DOCS = ROOT / "docs"
API = DOCS / "api"


def _api_text() -> str:
    return "\n".join(p.read_text(encoding="utf-8") for p in sorted(API.glob("*.md")))


def _comment_doc(name: str) -> str:
    """The ``#:`` comment documenting the module-level constant ``name`` in the package."""
    pkg = ROOT / "python" / "cruise_smc"
    for path in [*sorted(pkg.glob("*.py")), *sorted(pkg.glob("*/__init__.py"))]:
        lines = path.read_text(encoding="utf-8").splitlines()
        for i, line in enumerate(lines):
            if re.match(rf"{re.escape(name)}\s*(:[^=]*)?=", line):
                doc = []
                j = i - 1
                while j >= 0 and lines[j].lstrip().startswith("#:"):
                    doc.insert(0, lines[j].lstrip()[2:].strip())
                    j -= 1
                if doc:
                    return " ".join(doc)
    return ""


def _doc(obj: object, name: str) -> str:
    if isinstance(obj, int | str) and not isinstance(obj, bool):
        return _comment_doc(name)
    return inspect.getdoc(obj) or ""


@pytest.mark.parametrize("name", cs.__all__)
def test_public_name_is_in_the_api_reference_with_a_docstring(name: str) -> None:
    text = _api_text()
    assert re.search(rf"::\s+cruise_smc\.{re.escape(name)}\b", text), (
        f"cruise_smc.{name} is not documented by an auto* directive in docs/api/"
    )
    doc = _doc(getattr(cs, name), name)
    assert len(doc) >= 10, f"cruise_smc.{name} has no docstring (or #: comment)"


#: Private modules whose public names a public module re-exports and documents.
_DOCUMENTED_IN = {"cruise_smc._proportion": "cruise_smc.montecarlo"}


def _defined_in(obj: object, mod: types.ModuleType) -> bool:
    """Whether ``obj`` is defined in ``mod``, in one of its submodules (a package's), or in a
    private module that ``mod`` documents (:data:`_DOCUMENTED_IN`)."""
    home = str(getattr(obj, "__module__", ""))
    return (
        home == mod.__name__
        or home.startswith(mod.__name__ + ".")
        or _DOCUMENTED_IN.get(home) == mod.__name__
    )


def _defined_public_names(mod: types.ModuleType) -> set[str]:
    """Public classes and functions defined in ``mod`` or its submodules (not imported into
    it from elsewhere)."""
    return {
        name
        for name, obj in vars(mod).items()
        if not name.startswith("_")
        and (inspect.isclass(obj) or inspect.isfunction(obj))
        and _defined_in(obj, mod)
    }


def test_robot_all_lists_every_public_class_and_function() -> None:
    assert _defined_public_names(rb) <= set(rb.__all__)
    assert all(hasattr(rb, name) for name in rb.__all__)


@pytest.mark.parametrize("name", rb.__all__)
def test_robot_public_name_is_in_the_api_reference_with_a_docstring(name: str) -> None:
    text = (API / "robot.md").read_text(encoding="utf-8")
    assert "automodule:: cruise_smc.robot" in text
    assert re.search(rf"::\s+cruise_smc\.robot\.{re.escape(name)}\b", text), (
        f"cruise_smc.robot.{name} is not documented by an auto* directive in docs/api/robot.md"
    )
    obj = getattr(rb, name)
    doc = _comment_doc(name) if isinstance(obj, tuple) else inspect.getdoc(obj) or ""
    assert len(doc) >= 10, f"cruise_smc.robot.{name} has no docstring (or #: comment)"


def _raises_documented(doc: str) -> bool:
    """A numpydoc ``Raises`` section, or an explicit "errors as :func:`other`"."""
    return re.search(r"^Raises\n------", doc, re.MULTILINE) is not None or "errors as" in doc


@pytest.mark.parametrize(
    "obj",
    [
        cs.Axis,
        cs.Axis.from_physical,
        cs.Axis.time_to_speed,
        cs.Reference,
        cs.simulate,
        cs.classify,
        cs.classify_analytic,
        cs.basin_map,
        cs.boundary_curves,
        cs.run_batch,
        cs.Trajectory.sample,
        cs.Trajectory.control,
        cs.Trajectory.lyapunov,
        montecarlo.monte_carlo,
        montecarlo.Uniform,
        montecarlo.Normal,
        montecarlo.Choice,
        montecarlo.relative,
        montecarlo.Sampler,
        montecarlo.SweepResult.fraction,
        montecarlo.SweepResult.robustness_map,
        distributed.connect,
        rb.CartesianRobot,
        rb.TwoLinkArm,
        rb.TorsionalPlant,
        rb.PythonModel,
        rb.Disturbance.constant,
        rb.Disturbance.step,
        rb.Disturbance.sinusoid,
        rb.Disturbance.callable,
        rb.simulate,
        rb.example8,
    ],
    ids=lambda o: f"{o.__module__}.{o.__qualname__}",
)
def test_validating_callables_document_their_errors(obj: object) -> None:
    doc = inspect.getdoc(obj) or ""
    assert _raises_documented(doc), f"{obj!r} does not say which errors it raises"


def test_public_modules_are_documented() -> None:
    text = _api_text()
    for mod in (montecarlo, distributed, rb):
        assert f"automodule:: {mod.__name__}" in text
        assert mod.__doc__
        for name, obj in vars(mod).items():
            if name.startswith("_") or isinstance(obj, types.ModuleType):
                continue
            if not _defined_in(obj, mod):
                continue  # imported from elsewhere
            if callable(obj):
                assert inspect.getdoc(obj), f"{mod.__name__}.{name} has no docstring"


def test_every_testref_names_an_existing_test() -> None:
    refs = []
    for page in DOCS.rglob("*.md"):
        if "_build" in page.parts:
            continue
        refs += re.findall(r"\{testref\}`([^`]+)`", page.read_text(encoding="utf-8"))
    assert len(refs) > 30
    for ref in refs:
        path, _, func = ref.partition("::")
        source = (ROOT / path).read_text(encoding="utf-8")
        assert re.search(rf"^\s*(def|fn)\s+{re.escape(func)}\b", source, re.MULTILINE), ref


def _digital_data_doc(name: str) -> str:
    """The ``#:`` comment above the assignment of ``name`` in cruise_smc/digital/__init__.py
    (also a tuple assignment ``A, B = ...``), as autodoc reads it."""
    lines = (ROOT / "python" / "cruise_smc" / "digital" / "__init__.py").read_text(encoding="utf-8")
    rows = lines.splitlines()
    for i, line in enumerate(rows):
        if re.match(rf"(\w+\s*,\s*)*{re.escape(name)}\b\s*(,[^=]*)?(:[^=]*)?=", line):
            doc = []
            j = i - 1
            while j >= 0 and rows[j].lstrip().startswith("#:"):
                doc.insert(0, rows[j].lstrip()[2:].strip())
                j -= 1
            return " ".join(doc)
    return ""


@pytest.mark.parametrize("name", cs.digital.__all__)
def test_digital_name_is_in_the_api_reference_with_a_docstring(name: str) -> None:
    dg = cs.digital
    text = (API / "digital.md").read_text(encoding="utf-8")
    assert "automodule:: cruise_smc.digital" in text
    obj = getattr(dg, name)
    # automodule documents exactly __all__: each name must be defined in the package...
    if callable(obj):
        assert _defined_in(obj, dg), f"{name} is not defined in cruise_smc.digital"
        doc = inspect.getdoc(obj) or ""
    else:
        doc = _digital_data_doc(name)  # ...and data need a #: comment (not the type's doc)
    assert len(doc) >= 10, f"cruise_smc.digital.{name} has no docstring (or #: comment)"


def test_digital_all_is_the_public_namespace() -> None:
    dg = cs.digital
    public = {
        n
        for n, o in vars(dg).items()
        if not n.startswith("_") and callable(o) and _defined_in(o, dg)
    }
    assert public <= set(dg.__all__), public - set(dg.__all__)
    assert len(set(dg.__all__)) == len(dg.__all__)


@pytest.mark.parametrize(
    "obj",
    [
        cs.digital.simulate,
        cs.digital.observer_poles,
        cs.digital.example10,
        cs.digital.example11,
        cs.digital.monte_carlo,
        cs.digital.DigitalTrajectory.metrics,
        cs.digital.DigitalTrajectory.sample,
        cs.digital.DigitalSweep.quantiles,
    ],
    ids=lambda o: o.__qualname__,
)
def test_digital_validating_callables_document_their_errors(obj: object) -> None:
    assert _raises_documented(inspect.getdoc(obj) or ""), f"{obj!r} does not say its errors"


@pytest.mark.parametrize(
    "obj",
    [
        cs.digital.simulate,
        cs.digital.Settings,
        cs.digital.DigitalMetrics,
        cs.digital.DigitalTrajectory,
        cs.digital.DigitalTrajectory.sample,
        cs.digital.observer_poles,
        cs.digital.monte_carlo,
        cs.digital.DigitalSweepOptions,
    ],
    ids=lambda o: o.__qualname__,
)
def test_digital_docstrings_state_their_units(obj: object) -> None:
    assert UNIT.search(inspect.getdoc(obj) or ""), f"{obj!r} does not state its units"


#: A physical unit as the docstrings write them (rad, m, s, 1/s, rad/s², N m, kg m², ...).
UNIT = re.compile(r"\b(rad|1/s|m/s|N m|kg)(\b|²)|\bs\b|\(s\)")


@pytest.mark.parametrize(
    "obj",
    [
        cs.Axis,
        cs.Axis.from_physical,
        cs.Axis.time_to_speed,
        cs.simulate,
        cs.Trajectory,
        cs.Trajectory.sample,
        cs.Trajectory.control,
        cs.Trajectory.lyapunov,
        cs.Reference,
        cs.classify,
        cs.basin_map,
        cs.BasinMap,
        cs.boundary_curves,
        cs.run_batch,
        cs.BatchResult,
        montecarlo.SweepResult.fraction,
        rb.CartesianRobot,
        rb.TwoLinkArm,
        rb.TorsionalPlant,
        rb.PythonModel,
        rb.Disturbance,
        rb.Disturbance.constant,
        rb.Disturbance.step,
        rb.Disturbance.sinusoid,
        rb.Disturbance.callable,
        rb.simulate,
        rb.RobotTrajectory,
        rb.RobotTrajectory.axis_events,
        rb.example8,
        rb.plot_positions,
        rb.plot_torques,
        rb.plot_phase_planes,
    ],
    ids=lambda o: f"{o.__module__}.{o.__qualname__}",
)
def test_physical_inputs_and_outputs_state_their_units(obj: object) -> None:
    doc = inspect.getdoc(obj) or ""
    assert UNIT.search(doc), f"{obj!r} does not state the units of its quantities"


def test_every_cli_subcommand_has_its_help_on_the_cli_page() -> None:
    import argparse

    from cruise_smc.cli import build_parser

    sub = next(a for a in build_parser()._actions if isinstance(a, argparse._SubParsersAction))
    assert {"reproduce", "simulate", "basin", "sweep"} <= set(sub.choices)
    page = (DOCS / "cli.md").read_text(encoding="utf-8")
    for name in sub.choices:
        assert f'cruise_smc("{name}", "--help")' in page, name
        assert f"### `cruise-smc {name}`" in page, name


def test_every_cli_module_is_in_the_api_reference() -> None:
    """Each module of the ``cruise_smc.cli`` package has its docstring and its automodule."""
    import importlib
    import pkgutil

    import cruise_smc.cli

    text = _api_text()
    names = [m.name for m in pkgutil.iter_modules(cruise_smc.cli.__path__) if m.name != "__main__"]
    assert "sweep" in names
    for name in ["", *names]:
        module = "cruise_smc.cli" + (f".{name}" if name else "")
        assert importlib.import_module(module).__doc__, module
        assert f"automodule:: {module}\n" in text, module


def test_the_notebook_tutorial_is_the_example_notebook() -> None:
    # The tutorial page is a link to examples/robustness_sweep.ipynb, not a copy that could drift.
    page = DOCS / "tutorials" / "robustness_sweep.ipynb"
    assert page.resolve() == (ROOT / "examples" / "robustness_sweep.ipynb").resolve()
    assert "robustness_sweep" in (DOCS / "tutorials" / "index.md").read_text(encoding="utf-8")

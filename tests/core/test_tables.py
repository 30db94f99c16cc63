"""One source for the code tables: every Python enum or name table of a core code equals the
core's ``ALL`` table as the binding exports it, and the type checker's view of the members
(the ``if TYPE_CHECKING:`` classes) names exactly the members made at import."""

from __future__ import annotations

import ast
import enum
from pathlib import Path

import pytest

import cruise_smc as cs
from cruise_smc import _core
from cruise_smc import digital as dg
from cruise_smc import robot as rb
from cruise_smc._tables import member_name
from cruise_smc.trajectory import KIND_NAMES, MODE_NAMES

PKG = Path(cs.__file__).parent


def _table(e: type[enum.IntEnum]) -> list[tuple[str, int]]:
    return [(m.name, m.value) for m in e]


def _from_core(names: list[str]) -> list[tuple[str, int]]:
    return [(member_name(n), code) for code, n in enumerate(names)]


def test_event_kinds_and_modes_are_the_core_tables() -> None:
    kinds, modes = _core.names()
    assert _table(cs.EventKind) == _from_core(kinds)
    assert _table(cs.Mode) == _from_core(modes)
    assert list(KIND_NAMES) == kinds and list(MODE_NAMES) == modes
    assert cs.EventKind.SLIDE_START == 3 and cs.Mode.SLIDE_MINUS.name == "SLIDE_MINUS"


def test_basins_are_the_core_table() -> None:
    names = _core.basin_names()
    assert _table(cs.Basin) == _from_core(names)
    gamma_r, gamma_l, t, undecided = _core.basin_codes()
    assert (gamma_r, gamma_l, t) == (cs.Basin.GAMMA_R, cs.Basin.GAMMA_L, cs.Basin.T)
    assert undecided == cs.UNDECIDED
    assert undecided not in {b.value for b in cs.Basin}


def test_run_statuses_are_the_core_table_and_the_python_mark() -> None:
    names = _core.run_status_names()
    assert _table(cs.RunStatus) == [*_from_core(names), ("NOT_RUN", 255)]
    # The digital sweep's row statuses are the same codes.
    assert dg.NOT_RUN == cs.RunStatus.NOT_RUN


def test_robot_and_digital_name_tables_are_the_core_ones() -> None:
    kinds, modes = _core.robot_names()
    assert list(rb.KIND_NAMES) == kinds and list(rb.MODE_NAMES) == modes
    names = _core.digital_names()
    assert list(dg.METRIC_NAMES) == names.metrics and list(dg.OBSERVERS) == names.observers
    assert list(dg.INPUT_NAMES) == names.inputs


def _checker_members(module: str, cls: str) -> list[str]:
    """Member names of the class ``cls`` declared under ``if TYPE_CHECKING:`` in ``module``."""
    tree = ast.parse((PKG / module).read_text(encoding="utf-8"))
    for node in ast.walk(tree):
        if isinstance(node, ast.ClassDef) and node.name == cls:
            return [
                s.target.id
                for s in node.body
                if isinstance(s, ast.AnnAssign) and isinstance(s.target, ast.Name)
            ]
    raise AssertionError(f"no class {cls} in {module}")


@pytest.mark.parametrize(
    ("module", "made"), [("basin.py", cs.Basin), ("batch.py", cs.RunStatus)], ids=str
)
def test_the_type_checker_sees_the_members_made_at_import(
    module: str, made: type[enum.IntEnum]
) -> None:
    assert _checker_members(module, made.__name__) == [m.name for m in made]

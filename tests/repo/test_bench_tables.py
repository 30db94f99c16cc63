"""The docs' benchmark tables are what ``benches/tables.py`` makes of the results.

The benchmark commands write ``benches/results.json``; ``python benches/tables.py --write``
rewrites the marked regions. These tests fail when a region was edited by hand, or the results
file changed without the tables being regenerated.
"""

from __future__ import annotations

import copy
import importlib.util
import json
import sys
from pathlib import Path
from types import ModuleType

import pytest

#: Reads the repository's files: skipped against an installed wheel (tests/conftest.py).
pytestmark = pytest.mark.source_tree

ROOT = Path(__file__).resolve().parents[2]


def _tables() -> ModuleType:
    spec = importlib.util.spec_from_file_location("bench_tables", ROOT / "benches" / "tables.py")
    assert spec is not None and spec.loader is not None
    mod = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = mod
    spec.loader.exec_module(mod)
    return mod


tables = _tables()


@pytest.fixture(scope="module")
def results() -> dict[str, object]:
    data: dict[str, object] = json.loads(
        (ROOT / "benches" / "results.json").read_text(encoding="utf-8")
    )
    return data


@pytest.mark.parametrize("path", tables.FILES, ids=lambda p: p.name)
def test_regions_match_the_results_file(path: Path, results: dict[str, object]) -> None:
    text = path.read_text(encoding="utf-8")
    assert tables.regions(text), f"{path.name} has no bench regions"
    for name in tables.regions(text):
        assert name in tables.TABLES
    assert tables.regenerate(text, results) == text, (
        f"{path.name}: benchmark tables out of date; run python benches/tables.py --write"
    )


def test_every_table_is_shown_somewhere() -> None:
    shown = set()
    for path in tables.FILES:
        shown.update(tables.regions(path.read_text(encoding="utf-8")))
    assert shown == set(tables.TABLES)


def test_only_the_checked_pages_have_tables() -> None:
    """A region outside ``FILES`` would never be checked: the README and every other docs page
    have none (the README links to the performance page instead)."""
    pages = [ROOT / "README.md", *sorted((ROOT / "docs").rglob("*.md"))]
    with_regions = {
        p for p in pages if "_build" not in p.parts and tables.regions(p.read_text("utf-8"))
    }
    assert with_regions == set(tables.FILES)


def test_machine_is_described(results: dict[str, object]) -> None:
    for name, sec in results.items():
        assert isinstance(sec, dict)
        m = sec["machine"]
        assert m["cores"] >= 1 and m["cpu"] and m["python"], name
        assert sec["date"].endswith("Z") and sec["command"].startswith(("python ", "cargo ")), name


def test_a_changed_number_changes_the_tables(results: dict[str, object]) -> None:
    """The check can fail: one criterion median changed shows in the engine table."""
    text = (ROOT / "docs" / "performance.md").read_text(encoding="utf-8")
    changed = copy.deepcopy(results)
    crit = changed["criterion"]
    assert isinstance(crit, dict)
    entry = crit["data"]["oscillation/10k_switches_from_0_1e-3"]
    entry["median_ns"] *= 2
    assert tables.regenerate(text, changed) != text


def test_a_hand_edit_is_caught(results: dict[str, object]) -> None:
    text = (ROOT / "docs" / "performance.md").read_text(encoding="utf-8")
    start = text.index("<!-- bench:engine -->\n") + len("<!-- bench:engine -->\n")
    edited = text[:start] + "| extra | row | here |\n" + text[start:]
    assert tables.regenerate(edited, results) == text


def test_a_missing_result_is_an_error(results: dict[str, object]) -> None:
    text = (ROOT / "docs" / "performance.md").read_text(encoding="utf-8")
    partial = {k: v for k, v in results.items() if k != "run_objects"}
    with pytest.raises(tables.MissingResultError, match="run_objects"):
        tables.regenerate(text, partial)


@pytest.mark.parametrize(
    ("value", "text"),
    [(9.43e-6, "9.43 µs"), (0.0722, "72.2 ms"), (1.27, "1.27 s"), (6.9e-8, "69.0 ns")],
)
def test_durations(value: float, text: str) -> None:
    assert tables.dur(value) == text

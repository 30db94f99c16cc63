"""The layout stays one a newcomer can read: no function of the package over
:data:`MAX_FUNCTION_LINES` lines and no module over :data:`MAX_MODULE_LINES` lines (both
walked with ``ast`` over every module of ``python/cruise_smc``).

The limits: a function of 150 lines (docstring included: the numpydoc docstrings of the
public functions are often 60-90 lines themselves) is about two screens, past which a
function is better read as named steps; a module of 1,000 lines is pylint's default
``max-module-lines``, and every module here is well under it (the split packages
``reproduce``, ``digital``, ``robot`` and ``cli`` are under 600 lines each).

The tests stay placeable the same way: each test file in the folder of ``tests/`` named after
what it tests (a subpackage of ``cruise_smc``, or one of :data:`TEST_FOLDERS`), with a name
unique across ``tests/``, and none over :data:`MAX_TEST_FILE_LINES` lines
(``docs/contributing.md``, "Tests").
"""

from __future__ import annotations

import ast
import re
from pathlib import Path

import pytest

import cruise_smc

#: Reads the repository's files: skipped against an installed wheel (tests/conftest.py).
pytestmark = pytest.mark.source_tree

PKG = Path(cruise_smc.__file__).resolve().parent
#: Longest function, in lines from ``def`` to its last line (decorators excluded).
MAX_FUNCTION_LINES = 150
#: Longest module, in lines.
MAX_MODULE_LINES = 1000
#: Functions allowed over the limit for now, each with the reason; an entry must still be
#: over the limit (remove it once the function is split).
ALLOWED_LONG: dict[str, str] = {}

#: The repository (this file is tests/repo/test_layout.py).
ROOT = Path(__file__).resolve().parents[2]
MODULES = sorted(PKG.rglob("*.py"))

TESTS = ROOT / "tests"
#: The folders of ``tests/`` besides one per subpackage of ``cruise_smc``, and what goes there.
TEST_FOLDERS = {
    "core": "the top-level modules: the exact engine and its Python front end",
    "repo": "checks across the repository: docs, README, notebook, layout, figures, benchmarks",
    "browser": "chromium: the built docs site, report.html and cruise-smc explore",
}
#: The files of ``tests/`` itself: shared fixtures, the Ctrl-C tests' child processes, the
#: command-line helpers and the typed-error check.
TEST_HELPERS = {"conftest.py", "sigint.py", "clitools.py", "errtools.py", "picklefuzz.py"}
#: Longest test file, in lines: past it, split the file along what its tests check.
MAX_TEST_FILE_LINES = 800
TEST_FILES = sorted(TESTS.rglob("test_*.py"))


def _functions(path: Path) -> list[tuple[str, int]]:
    """``(qualified name, lines)`` of every function and method of ``path``."""
    tree = ast.parse(path.read_text(encoding="utf-8"))
    out: list[tuple[str, int]] = []

    def walk(node: ast.AST, prefix: str) -> None:
        for child in ast.iter_child_nodes(node):
            if isinstance(child, ast.FunctionDef | ast.AsyncFunctionDef):
                name = f"{prefix}{child.name}"
                out.append((name, (child.end_lineno or child.lineno) - child.lineno + 1))
                walk(child, f"{name}.")
            elif isinstance(child, ast.ClassDef):
                walk(child, f"{prefix}{child.name}.")
            else:
                walk(child, prefix)

    walk(tree, "")
    return out


def _key(path: Path, name: str) -> str:
    return f"{path.relative_to(PKG).as_posix()}::{name}"


def test_the_walk_sees_the_package() -> None:
    names = {_key(p, n) for p in MODULES for n, _ in _functions(p)}
    assert "reproduce/__init__.py::reproduce" in names
    assert "digital/sweep.py::monte_carlo" in names
    assert "robot/simulation.py::RobotTrajectory.__reduce__" in names


@pytest.mark.parametrize("path", MODULES, ids=lambda p: p.relative_to(PKG).as_posix())
def test_no_function_is_over_the_limit(path: Path) -> None:
    long = [
        f"{_key(path, name)} has {n} lines"
        for name, n in _functions(path)
        if n > MAX_FUNCTION_LINES and _key(path, name) not in ALLOWED_LONG
    ]
    assert not long, f"split into named helpers (limit {MAX_FUNCTION_LINES}): {long}"


def test_every_allowed_long_function_is_still_long() -> None:
    lengths = {_key(p, n): k for p in MODULES for n, k in _functions(p)}
    for key in ALLOWED_LONG:
        assert lengths.get(key, 0) > MAX_FUNCTION_LINES, f"{key} is short now: remove it"


@pytest.mark.parametrize("path", MODULES, ids=lambda p: p.relative_to(PKG).as_posix())
def test_no_module_is_over_the_limit(path: Path) -> None:
    n = len(path.read_text(encoding="utf-8").splitlines())
    assert n <= MAX_MODULE_LINES, f"{path.relative_to(PKG)} has {n} lines: split it"


def test_each_subcommand_is_a_module_of_the_cli_package() -> None:
    """``cruise-smc NAME`` is added by ``cruise_smc.cli.NAME.add_parser`` and runs its
    ``run``; the package holds no other modules than the subcommands, ``base`` (what several
    share) and ``__main__``."""
    import argparse
    import importlib

    from cruise_smc.cli import build_parser

    sub = next(a for a in build_parser()._actions if isinstance(a, argparse._SubParsersAction))
    for name, parser in sub.choices.items():
        module = importlib.import_module(f"cruise_smc.cli.{name}")
        assert parser.get_default("func") is module.run, name
    modules = {p.stem for p in (PKG / "cli").glob("*.py")}
    assert modules == {*sub.choices, "base", "__init__", "__main__"}


def test_every_test_file_is_in_the_folder_of_what_it_tests() -> None:
    subpackages = {p.parent.name for p in PKG.glob("*/__init__.py")}
    folders = subpackages | set(TEST_FOLDERS)
    assert {"core", "cli", "digital", "robot", "reproduce"} <= folders
    assert len(TEST_FILES) > 30
    misplaced = [
        p.relative_to(TESTS).as_posix()
        for p in TEST_FILES
        if len(p.relative_to(TESTS).parts) != 2 or p.parent.name not in folders
    ]
    assert not misplaced, f"put each in tests/<folder>/, folder one of {sorted(folders)}"
    names = [p.name for p in TEST_FILES]
    # No __init__.py: pytest imports each test file by its name, so two files of the same
    # name in different folders would not both be collected.
    assert len(set(names)) == len(names), sorted(n for n in names if names.count(n) > 1)
    assert not list(TESTS.rglob("__init__.py"))
    loose = {p.name for p in TESTS.glob("*.py")} - TEST_HELPERS
    assert not loose, f"tests/ itself holds only {sorted(TEST_HELPERS)}: {sorted(loose)}"


def _test_file_lines() -> dict[str, int]:
    return {
        p.relative_to(TESTS).as_posix(): len(p.read_text(encoding="utf-8").splitlines())
        for p in TEST_FILES
    }


def test_no_test_file_is_over_the_limit() -> None:
    long = {name: n for name, n in _test_file_lines().items() if n > MAX_TEST_FILE_LINES}
    assert not long, f"split along what the tests check (limit {MAX_TEST_FILE_LINES}): {long}"


def _tracked_text_files() -> list[Path]:
    """The repository's text files that cite documents (code, docs, tests, benches)."""
    root = ROOT
    suffixes = {".py", ".pyi", ".rs", ".md", ".toml", ".ipynb"}
    skip = {".venv", "target", "_build", ".git", "node_modules"}
    return [
        p
        for p in root.rglob("*")
        if p.suffix in suffixes and p.is_file() and not skip & set(p.relative_to(root).parts)
    ]


def test_the_project_stands_alone() -> None:
    """Nothing cites a document outside the repository, and every "SPEC §N" is a section of
    the repository's SPEC.md."""
    root = ROOT
    spec = (root / "SPEC.md").read_text(encoding="utf-8")
    sections = {int(n) for n in re.findall(r"^## (\d+)\. ", spec, flags=re.M)}
    assert sections == set(range(1, 9))
    outside, unknown = [], []
    for path in _tracked_text_files():
        text = path.read_text(encoding="utf-8", errors="replace")
        name = str(path.relative_to(root))
        if any(f"{up}/shared" in text for up in ("..", "/work")):
            outside.append(name)
        unknown += [
            f"{name}: SPEC §{n}" for n in re.findall(r"SPEC §(\d+)", text) if int(n) not in sections
        ]
    assert not outside, f"cite the repository's own files instead: {outside}"
    assert not unknown, unknown

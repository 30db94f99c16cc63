"""The layout stays one a newcomer can read: no function of the package over
:data:`MAX_FUNCTION_LINES` lines and no module over :data:`MAX_MODULE_LINES` lines (both
walked with ``ast`` over every module of ``python/cruise_smc``).

The limits: a function of 150 lines (docstring included: the numpydoc docstrings of the
public functions are often 60-90 lines themselves) is about two screens, past which a
function is better read as named steps; a module of 1,000 lines is pylint's default
``max-module-lines``, and every module here is well under it (the split packages
``reproduce``, ``digital`` and ``robot`` are under 600 lines each).
"""

from __future__ import annotations

import ast
import re
from pathlib import Path

import pytest

import cruise_smc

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


def _globals(obj: object) -> set[str]:
    """``module.name`` of every class and function a pickle of ``obj`` refers to."""
    import pickle
    import pickletools

    return {
        str(arg).replace(" ", ".")
        for op, arg, _ in pickletools.genops(pickle.dumps(obj, protocol=2))
        if op.name == "GLOBAL"
    }


def test_pickles_name_the_packages_not_their_modules() -> None:
    """The split keeps the pickle paths: a run or model pickled before it names
    ``cruise_smc.digital.X`` / ``cruise_smc.robot.X``, as one pickled now does, and loads."""
    import pickle

    from cruise_smc import digital as dg
    from cruise_smc import robot as rb

    objs: list[object] = [
        dg.simulate(dg.torsional_axis(), (0.5, 1.5), 0.05),
        dg.Settings(),
        rb.example8(t_end=0.5, samples=5),
        rb.TwoLinkArm(),
        rb.CartesianRobot(),
    ]
    packages = ("cruise_smc.digital", "cruise_smc.robot")
    for obj in objs:
        refs = {r for r in _globals(obj) if r.startswith(packages)}
        assert refs, obj
        for ref in refs:
            assert ref.rpartition(".")[0] in packages, ref
        assert type(pickle.loads(pickle.dumps(obj))) is type(obj)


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

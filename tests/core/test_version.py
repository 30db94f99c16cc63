"""One version: the workspace ``Cargo.toml`` defines it, the compiled core carries it
(``cruise_smc.__version__``), maturin writes it into the distribution's metadata, and the
command line prints it."""

from __future__ import annotations

import ast
import importlib.metadata
import re
import subprocess
import sys
from collections.abc import Callable
from pathlib import Path

import pytest

import cruise_smc as cs

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - Python 3.10
    import tomli as tomllib

ROOT = Path(__file__).resolve().parents[2]
#: A final release's public version, the form both Cargo (semver) and PEP 440 read the same way.
RELEASE = re.compile(r"(0|[1-9]\d*)\.(0|[1-9]\d*)\.(0|[1-9]\d*)")


def test_the_version_is_that_of_the_installed_distribution() -> None:
    assert RELEASE.fullmatch(cs.__version__), cs.__version__
    assert cs.__version__ == importlib.metadata.version("cruise_smc")


def test_the_command_line_prints_the_version(
    run_cli: Callable[..., subprocess.CompletedProcess[str]],
) -> None:
    out = run_cli("--version")
    assert out.returncode == 0, out.stderr
    assert out.stdout.split() == ["cruise-smc", cs.__version__]


@pytest.mark.source_tree
def test_the_version_is_written_only_in_the_workspace_manifest() -> None:
    workspace = tomllib.loads((ROOT / "Cargo.toml").read_text(encoding="utf-8"))
    assert workspace["workspace"]["package"]["version"] == cs.__version__
    for member in workspace["workspace"]["members"]:
        package = tomllib.loads((ROOT / member / "Cargo.toml").read_text(encoding="utf-8"))
        assert package["package"]["version"] == {"workspace": True}, member
    project = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))["project"]
    assert "version" not in project and project["dynamic"] == ["version"]
    init = ast.parse((ROOT / "python" / "cruise_smc" / "__init__.py").read_text(encoding="utf-8"))
    literals = {n.value for n in ast.walk(init) if isinstance(n, ast.Constant)}
    assert cs.__version__ not in literals

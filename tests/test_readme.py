"""The README's set-up section stays true: it starts with the two set-up commands, and its
table of extras is the one of ``pyproject.toml``."""

from __future__ import annotations

import re
import sys
from pathlib import Path

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - Python 3.10
    import tomli as tomllib

ROOT = Path(__file__).resolve().parents[1]
README = (ROOT / "README.md").read_text(encoding="utf-8")
EXTRAS: dict[str, list[str]] = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"][
    "optional-dependencies"
]


def _name(requirement: str) -> str:
    """The distribution name of a requirement (``dask[distributed]==1`` -> ``dask``)."""
    found = re.match(r"[A-Za-z0-9_.-]+", requirement)
    assert found is not None, requirement
    return found.group(0).lower()


def _section(title: str) -> str:
    start = README.index(f"## {title}\n")
    end = README.find("\n## ", start + 1)
    return README[start:end]


def test_the_readme_starts_with_the_two_set_up_commands() -> None:
    blocks = re.findall(r"```(\w*)\n(.*?)```", README, flags=re.S)
    assert blocks[0] == (
        "bash",
        "python3 -m venv .venv && . .venv/bin/activate && pip install '.[plot]' && "
        "cruise-smc reproduce\n",
    )
    assert blocks[1] == ("bash", "bash .ci/run\n")
    assert README.index("## Set up on a fresh machine") < README.index("```")
    assert (ROOT / ".ci" / "run").is_file()
    assert "plot" in EXTRAS  # the quick start's extra


def test_the_extras_table_is_that_of_pyproject() -> None:
    setup = _section("Set up on a fresh machine")
    rows = re.findall(r"^\| `\[(\w+)\]` \| ([^|]+) \| ([^|]+) \|$", setup, flags=re.M)
    assert [r[0] for r in rows] == list(EXTRAS), "one row per extra, in pyproject's order"
    for extra, installs, _ in rows:
        if extra in ("test", "docs"):
            continue  # pinned tool sets, summarized
        names = {w.lower() for w in re.split(r",\s*", installs.strip())}
        names = {"dask" if n == "dask.distributed" else n for n in names}
        assert names == {_name(r) for r in EXTRAS[extra]}, extra
    assert "compiles the Rust core" in setup and "minutes" in setup
    assert "UNDECIDED" in setup and "basin_fractions" in setup

"""The README stays short and true: it starts with the two set-up commands, names every extra
(whose table, in ``docs/install.md``, is the one of ``pyproject.toml``), fits the line cap, links
only to files that exist, points each capability to its docs page, and its Python examples run
and print what their comments say."""

from __future__ import annotations

import re
import sys
import warnings
from pathlib import Path

import numpy as np
import pytest

#: Reads the repository's files: skipped against an installed wheel (tests/conftest.py).
pytestmark = pytest.mark.source_tree

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - Python 3.10
    import tomli as tomllib

ROOT = Path(__file__).resolve().parents[2]
README = (ROOT / "README.md").read_text(encoding="utf-8")
INSTALL = (ROOT / "docs" / "install.md").read_text(encoding="utf-8")
EXTRAS: dict[str, list[str]] = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"][
    "optional-dependencies"
]
#: The README's cap (lines), with room left for one line per future topic.
MAX_LINES = 250
#: Sections that are not a capability, so need no docs link of their own.
NOT_A_CAPABILITY = {"Set up on a fresh machine"}


def _name(requirement: str) -> str:
    """The distribution name of a requirement (``dask[distributed]==1`` -> ``dask``)."""
    found = re.match(r"[A-Za-z0-9_.-]+", requirement)
    assert found is not None, requirement
    return found.group(0).lower()


def _sections(text: str) -> dict[str, str]:
    """The ``## `` sections of ``text``, by title."""
    parts = re.split(r"^## (.+)\n", text, flags=re.M)
    return dict(zip(parts[1::2], parts[2::2], strict=True))


def _python_blocks() -> list[tuple[str, str]]:
    """The README's ``python`` blocks, each with the title of its section."""
    return [
        (title, code)
        for title, body in _sections(README).items()
        for code in re.findall(r"```python\n(.*?)```", body, flags=re.S)
    ]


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


def test_the_set_up_section_names_every_extra_and_the_compile_time() -> None:
    setup = _sections(README)["Set up on a fresh machine"]
    named = re.findall(r"\[(\w+)\]", setup)
    assert set(EXTRAS) <= set(named), f"extras not named: {set(EXTRAS) - set(named)}"
    assert "compiles the Rust core" in setup and "minutes" in setup
    assert "(docs/install.md)" in setup


def test_the_extras_table_is_that_of_pyproject() -> None:
    table = _sections(INSTALL)["Optional extras"]
    rows = re.findall(r"^\| `\[(\w+)\]` \| ([^|]+) \| ([^|]+) \|$", table, flags=re.M)
    assert [r[0] for r in rows] == list(EXTRAS), "one row per extra, in pyproject's order"
    for extra, installs, _ in rows:
        if extra in ("test", "docs"):
            continue  # pinned tool sets, summarized
        names = {w.lower() for w in re.split(r",\s*", installs.strip())}
        names = {"dask" if n == "dask.distributed" else n for n in names}
        assert names == {_name(r) for r in EXTRAS[extra]}, extra
    assert "compiles the Rust core" in INSTALL and "minutes" in INSTALL


def test_the_readme_fits_its_cap_and_has_no_tables() -> None:
    lines = README.splitlines()
    assert len(lines) <= MAX_LINES, f"README has {len(lines)} lines, the cap is {MAX_LINES}"
    # Tables (benchmarks, peers, statuses, extras) live in the docs; the README links to them.
    assert not [line for line in lines if re.match(r"\|.*\|$", line)]
    assert "<!-- bench:" not in README


def test_every_relative_link_exists() -> None:
    links = re.findall(r"\]\(([^)\s]+)\)", README)
    assert links
    for link in links:
        if re.match(r"[a-z]+://", link):
            continue
        assert (ROOT / link.split("#")[0]).exists(), f"README links to a missing file: {link}"


@pytest.mark.parametrize("title", [t for t in _sections(README) if t not in NOT_A_CAPABILITY])
def test_each_section_points_to_its_docs_page(title: str) -> None:
    body = _sections(README)[title]
    assert re.search(r"\]\(docs/[^)]+\.md(#[^)]*)?\)", body), f"section {title!r} has no docs link"


def test_the_undecided_samples_are_explained_in_the_docs() -> None:
    page = (ROOT / "docs" / "tutorials" / "basins_montecarlo.md").read_text(encoding="utf-8")
    why = _sections(page)["Why some samples are `UNDECIDED` in `basin_fractions`"]
    assert "cs.UNDECIDED" in why and "settle_tol" in why and "stop_at_arrival" in why


@pytest.mark.parametrize(("title", "code"), _python_blocks(), ids=[t for t, _ in _python_blocks()])
def test_the_python_examples_run(
    title: str, code: str, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Each example runs as written (figures drawn off-screen), and prints what it says."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    import cruise_smc as cs
    import cruise_smc.robot as rb

    monkeypatch.chdir(tmp_path)
    ns: dict[str, object] = {}
    try:
        with warnings.catch_warnings():
            # The examples' own runs stay within Theorem 5: any warning is a failure.
            warnings.simplefilter("error")
            exec(compile(code, f"README.md ({title})", "exec"), ns)
    finally:
        plt.close("all")
    if title == "One run":
        tr = ns["tr"]
        assert isinstance(tr, cs.Trajectory)
        assert tr.status == "end"
        assert list(tr.kind[:4]) == ["start", "slide_start", "slide_end", "switch"]
        done = ns["done"]
        assert isinstance(done, cs.Trajectory) and done.status == "settled"
    if title.startswith("Robots"):
        run = ns["tr"]
        assert isinstance(run, rb.RobotTrajectory) and run.status == "end"
        np.testing.assert_allclose(run.q[-1], (1.2, -0.5, -0.1), atol=0.05)


def test_every_python_block_is_run() -> None:
    assert len(_python_blocks()) == README.count("```python") >= 6

"""Shared fixtures (the torsional plant of the paper's Example 9, SPEC §5, and the CLI runner), and
the installed-wheel mode of the tests (``CRUISE_SMC_INSTALLED_WHEEL``)."""

from __future__ import annotations

import os
import subprocess
import sys
from collections.abc import Callable
from pathlib import Path

import pytest

import cruise_smc as cs

#: Set to 1 by ``tools/test_wheel.sh``: the tests run against an installed wheel, so
#: ``cruise_smc`` must come from site-packages and the tests marked ``source_tree`` (they read
#: the repository's files, not the package) are skipped.
INSTALLED_WHEEL = os.environ.get("CRUISE_SMC_INSTALLED_WHEEL") == "1"
#: The package's sources in this checkout.
SOURCES = Path(__file__).resolve().parents[1] / "python"


def pytest_configure(config: pytest.Config) -> None:
    where = Path(cs.__file__).resolve()
    if INSTALLED_WHEEL and (SOURCES in where.parents or "site-packages" not in where.parts):
        raise pytest.UsageError(
            f"CRUISE_SMC_INSTALLED_WHEEL=1, but cruise_smc is imported from {where.parent}, "
            "not from an installed wheel in site-packages"
        )


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    if not INSTALLED_WHEEL:
        return
    skip = pytest.mark.skip(reason="reads the source tree: not run against an installed wheel")
    for item in items:
        if item.get_closest_marker("source_tree") is not None:
            item.add_marker(skip)


@pytest.fixture
def torsional() -> cs.Axis:
    """ECP 220 emulator: J = 0.0206 kg m², b^ = 0.05 N m s/rad, alpha = 0.1 N m, beta = 1 rad/s."""
    return cs.Axis.from_physical(0.0206, 0.05, 0.1, 1.0)


@pytest.fixture
def run_cli() -> Callable[..., subprocess.CompletedProcess[str]]:
    """``run_cli(*args)``: ``python -m cruise_smc.cli ARGS`` in a subprocess, as from a shell
    (its own warnings filters, its own stderr); the timeout only guards against a hang."""

    def run(*args: str, timeout: float = 120.0) -> subprocess.CompletedProcess[str]:
        return subprocess.run(
            [sys.executable, "-m", "cruise_smc.cli", *args],
            capture_output=True,
            text=True,
            timeout=timeout,
            check=False,
        )

    return run

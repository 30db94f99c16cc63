"""Shared fixtures: the torsional plant of the paper's Example 9 (SPEC §5)."""

from __future__ import annotations

import subprocess
import sys
from collections.abc import Callable

import pytest

import cruise_smc as cs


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

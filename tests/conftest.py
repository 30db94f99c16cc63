"""Shared fixtures: the torsional plant of the paper's Example 9 (SPEC §5)."""

from __future__ import annotations

import pytest

import cruise_smc as cs


@pytest.fixture
def torsional() -> cs.Axis:
    """ECP 220 emulator: J = 0.0206 kg m², b^ = 0.05 N m s/rad, alpha = 0.1 N m, beta = 1 rad/s."""
    return cs.Axis.from_physical(0.0206, 0.05, 0.1, 1.0)

"""The engine's tabulated return map (``crates/smc_core/src/return_map_table.rs``) is what
``tools/return_map_table.py`` writes, and that table is within 2 ulps of 50-digit roots."""

from __future__ import annotations

import functools
import importlib.util
import sys
from pathlib import Path

import mpmath as mp
import pytest

import cruise_smc as cs

ROOT = Path(__file__).resolve().parents[2]


@functools.cache
def _generator():  # type: ignore[no-untyped-def]
    spec = importlib.util.spec_from_file_location(
        "return_map_table", ROOT / "tools/return_map_table.py"
    )
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules["return_map_table"] = module
    spec.loader.exec_module(module)
    return module


@pytest.mark.slow
@pytest.mark.source_tree
def test_committed_table_is_the_generators_output() -> None:
    gen = _generator()
    assert gen.main(["--check"]) == 0


@pytest.mark.slow
@pytest.mark.source_tree
def test_generator_rejects_a_table_it_did_not_write(tmp_path: Path, monkeypatch) -> None:  # type: ignore[no-untyped-def]
    gen = _generator()
    bad = tmp_path / "table.rs"
    bad.write_text(gen.OUT.read_text().replace("0.9575983648626897", "0.9575983648626898"))
    monkeypatch.setattr(gen, "OUT", bad)
    assert gen.main(["--check"]) == 1


@pytest.mark.slow
@pytest.mark.source_tree
def test_generator_refuses_a_table_outside_its_accuracy(monkeypatch) -> None:  # type: ignore[no-untyped-def]
    # The committed table is within 1.7 ulps: demanding 1 ulp makes the generator fail
    # before it compares or writes anything.
    gen = _generator()
    monkeypatch.setattr(gen, "MAX_ULPS", 1.0)
    monkeypatch.setattr(gen, "OUT", Path("/nonexistent/never-written.rs"))
    assert gen.main([]) == 1


def test_simulated_returns_match_50_digit_roots() -> None:
    # From the corner (0, -beta) the oscillation runs through eps = beta b/alpha = 0.5 down
    # (with a disturbance, so that c alternates): every switch from the axis against the
    # 50-digit return map of its start, w = b tau solving w = (1 + eps)(1 - e^-w), eps = -v/c.
    axis = cs.Axis(b=2.427, alpha=4.854, beta=1.0, d=0.5)
    tr = cs.simulate(axis, x0=(0.0, -1.0), t_end=4.0)
    e, t, kind = tr.e, tr.t, tr.kind
    mp.mp.dps = 50
    checked = []
    for k in range(1, len(t)):
        v = mp.mpf(float(e[k - 1, 1]))
        if kind[k] != "switch" or e[k - 1, 0] != 0.0 or v == 0:
            continue
        c = (mp.mpf(axis.d) - (axis.alpha if v > 0 else -axis.alpha)) / axis.b
        eps = -v / c
        w = mp.findroot(lambda w, eps=eps: w - (1 + eps) * -mp.expm1(-w), 2 * eps)
        tau = float(w / axis.b)
        assert abs((t[k] - t[k - 1]) - tau) <= 4e-16 * t[k] + 4e-16 * tau
        assert abs(e[k, 1] - float(-v * (w / eps - 1))) <= 4e-15 * abs(float(v))
        checked.append(float(eps))
    # the table (eps >= 0.1) and the series below it
    assert sum(x >= 0.1 for x in checked) >= 8 and sum(x < 0.1 for x in checked) >= 4

"""The bookkeeping of the event-locating peers of ``benches/side_by_side.py`` (part C).

No timing here (speed is measured by the benchmark): the reference on a shorter horizon, the
events read off NOSNOC's finite elements, and, where the optional packages are installed, that
the CVODE and PathSim runs do what ``docs/performance.md`` says of them.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

import cruise_smc as cs

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "benches"))
import axis_case
import peers_event as pe

#: Reads the repository's files: skipped against an installed wheel (tests/conftest.py).
pytestmark = pytest.mark.source_tree


@pytest.fixture(scope="module")
def ref() -> axis_case.Reference:
    return axis_case.load_reference(axis_case.DEFAULT_REFERENCE)


def test_the_reference_on_0_2_is_the_events_before_2_and_the_engine_state(
    ref: axis_case.Reference,
) -> None:
    r2 = pe.horizon_reference(ref, 2.0)
    assert r2.kind == ["start", "slide_start", "slide_end", "switch", "switch", "switch", "end"]
    assert np.array_equal(r2.t[:-1], ref.t[:6]) and r2.t[-1] == 2.0
    assert np.array_equal(r2.x[-1], cs.simulate(axis_case.AXIS, axis_case.X0, 2.0).x[-1])
    assert pe.horizon_reference(ref, 5.0) is ref


def test_nosnoc_events_follow_the_effective_control() -> None:
    """Free (region 1, 2), sliding (2/3 mixed), off the line (5), back (2): four events."""
    one = np.eye(6)
    slide = 0.75 * one[1] + 0.25 * one[2]  # u = -b: the equivalent control on x2 = -beta
    theta = np.array([one[0], one[1], slide, slide, one[4], one[4], one[1]])
    t = np.linspace(0.0, 0.7, 8)
    xs = np.array(
        [
            [0.5, 1.5],
            [0.6, 0.5],
            [0.5, -1.0],
            [0.3, -1.0],
            [0.0, -1.0],
            [-0.1, 0.2],
            [0.0, 0.8],
            [0.1, 0.3],
        ]
    )
    times, x, kind, mode = pe.nosnoc_events(t, xs, theta)
    assert kind == ["start", "slide_start", "slide_end", "switch", "end"]
    assert mode == ["sigma+", "slide+", "sigma-", "sigma+", "end"]
    # the slide ends on the axis (x1 = 0 at the element's end) and is still the slide+ side
    assert times.tolist() == pytest.approx([0.0, 0.2, 0.4, 0.6, 0.7])
    assert np.array_equal(x[2], [0.0, -1.0])


def test_cvode_finds_every_event(ref: axis_case.Reference) -> None:
    pytest.importorskip("sundials4py")
    run = pe.build_cvode()
    assert not isinstance(run, str), run
    events, steps = run(5.0, 1e-10, 1e-12)
    t = np.array([e[0] for e in events])
    x = np.array([[e[1], e[2]] for e in events])
    c = axis_case.compare(ref, t, x, [e[3] for e in events], [e[4] for e in events])
    assert c.n_events == 76 and c.note == "" and steps > 0
    assert c.event_err < 1e-7 and c.final_err < 1e-7


def test_pathsim_defaults_miss_switches(ref: axis_case.Reference) -> None:
    pytest.importorskip("pathsim")
    r = pe.pathsim_run(5.0, None, budget=600.0)
    assert r["t"] == pytest.approx(5.0) and not r["stopped"]
    n_true = sum(k in ("switch", "slide_end") for k in ref.kind)
    assert 0 < len(r["x1_events"]) < n_true

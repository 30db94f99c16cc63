"""One test per claim of the paper, each named after the claim it checks.

The claims are those of Sections 3-4 of the paper (Lemma 1, Remarks 2-4, Theorem 5,
Corollaries 6-7, Examples 9 and 11); `docs/paper.md` and the report of `cruise-smc reproduce`
list each claim with the test below (or the figure) that checks it, from the table
:data:`cruise_smc.reproduce.CLAIMS`; the last test checks that every test that table names
exists. Tests with random inputs are Hypothesis properties over the whole admissible parameter
range of Theorem 5 (``alpha > b beta + |d|``), disturbances included.
"""

from __future__ import annotations

import ast
import math
import re
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import cruise_smc as cs
import cruise_smc.digital as dg
from cruise_smc.reproduce import CLAIMS

ROOT = Path(__file__).resolve().parents[2]
PROPERTY = settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])


@st.composite
def axes(draw: st.DrawFn, disturbed: bool = True) -> cs.Axis:
    """Parameters of Theorem 5 with a constant disturbance: ``alpha = (b beta + |d|)(1 + m)``,
    the relative margin m log-uniform in [1e-4, 10]."""
    b = draw(st.floats(0.05, 20.0))
    beta = draw(st.floats(0.01, 10.0))
    d = draw(st.floats(-5.0, 5.0)) if disturbed else 0.0
    margin = 10.0 ** draw(st.floats(-4.0, 1.0))
    return cs.Axis(b, (b * beta + abs(d)) * (1.0 + margin), beta, d)


def sgn(v: float) -> float:
    return float((v > 0) - (v < 0))


# -- Remark 3: the sliding condition off Sigma0 ------------------------------------------------
@PROPERTY
@given(axes(), st.floats(-50.0, 50.0), st.floats(-50.0, 50.0))
def test_remark3_sigma_sigma_dot_is_negative_off_sigma0(
    axis: cs.Axis, e1: float, e2: float
) -> None:
    """sigma sigma' < 0 at every state off the commutation curve Sigma0 (x1 != 0, sigma != 0),
    with the control the package applies there and any constant disturbance of Theorem 5."""
    sigma = axis.beta * sgn(e1) + e2
    if e1 == 0.0 or sigma == 0.0:
        return
    tr = cs.simulate(axis, (e1, e2), t_end=0.0)
    assert tr.mode[0] == ("sigma+" if sigma > 0 else "sigma-")
    u = float(tr.control(0.0))  # axis units
    assert u == -axis.alpha * sgn(sigma)
    # Off Sigma0, sgn(x1) is locally constant, so sigma' = x2' = -b x2 + u + d.
    sigma_dot = -axis.b * e2 + u + axis.d
    assert sigma * sigma_dot < 0.0, (sigma, sigma_dot)


# -- Remark 4: Sigma_s is non-connected and not invariant --------------------------------------
@PROPERTY
@given(axes(), st.floats(1e-3, 100.0), st.sampled_from([+1.0, -1.0]))
def test_remark4_sliding_set_is_non_connected_and_not_invariant(
    axis: cs.Axis, dist: float, side: float
) -> None:
    """A slide on either component of Sigma_s = Sigma0- u Sigma0+ lasts |x1|/beta, ends at
    x1 = 0 on the corner (0, -+beta) and then leaves the line (not invariant); the two
    components lie on opposite sides of the x2-axis at x2 = -+beta, never joined by a slide
    (non-connected)."""
    beta = axis.beta
    x0 = (side * dist, -side * beta)  # on Sigma0+ (side +1) or Sigma0- (side -1)
    t_slide = dist / beta
    tr = cs.simulate(axis, x0, t_end=1.5 * t_slide + 1.0 / axis.b, max_events=2_000)
    line = "slide+" if side > 0 else "slide-"
    assert tr.mode[0] == line and tr.kind[1] == "slide_end"
    assert tr.t[1] == pytest.approx(t_slide, rel=1e-12)
    assert tuple(tr.e[1]) == (0.0, -side * beta)
    # On the slide, the state stays on the line and moves toward the x2-axis at speed beta.
    during = np.linspace(0.0, tr.t[1], 101)[:-1]
    x = tr.sample(during)
    assert np.all(x[:, 1] == -side * beta)
    assert np.allclose(x[:, 0], side * (dist - beta * during), rtol=1e-12, atol=1e-12 * dist)
    # After the corner the state is off Sigma_s: past the axis, |x2| < beta, and it never
    # slides again on either component (a slide would need |x2| = beta with x1 x2 < 0).
    after = np.linspace(tr.t[1], tr.t[-1], 2001)[1:]
    xa = tr.sample(after)
    on_s = (np.abs(xa[:, 1]) == beta) & (xa[:, 0] * xa[:, 1] < 0)
    assert not np.any(on_s)
    assert np.all(np.abs(xa[:, 1]) < beta)
    assert not np.any(np.isin(tr.mode[2:], ["slide+", "slide-"]))
    assert tr.mode[1] == ("sigma-" if side > 0 else "sigma+")  # x1 changes sign: leaves the line


# -- Lemma 1: both sliding lines attract from both sides --------------------------------------
@PROPERTY
@given(
    axes(),
    st.sampled_from([+1.0, -1.0]),
    st.sampled_from(["above", "below"]),
    st.floats(1e-6, 1.0),
)
def test_lemma1_both_sliding_lines_attract_from_both_sides_in_the_predicted_time(
    axis: cs.Axis, side: float, approach: str, frac: float
) -> None:
    """Starts just above and just below each sliding line (Sigma0+: x1 > 0, x2 = -beta;
    Sigma0-: x1 < 0, x2 = +beta) reach it, with the closed-form reaching time
    ln((x2 - c)/(v* - c))/b of the core (`Axis.time_to_speed`), and then slide."""
    v_star = -side * axis.beta
    offset = frac * axis.beta * (1.0 if approach == "above" else -1.0)
    x2 = v_star + offset
    tau = axis.time_to_speed(x2, v_star)
    assert 0.0 < tau < math.inf
    # Far enough from the x2-axis that x1 keeps its sign until the line is reached.
    x1 = side * (1.0 + 2.0 * (abs(x2) + axis.beta) * tau)
    tr = cs.simulate(axis, (x1, x2), t_end=tau + 0.5 * axis.beta / axis.b, max_events=50)
    assert tr.kind[1] == "slide_start", tr.kind[:3]
    assert tr.mode[1] == ("slide+" if side > 0 else "slide-")
    assert tr.t[1] == pytest.approx(tau, rel=1e-10, abs=1e-15)
    assert tr.e[1, 1] == v_star
    # It approaches from the side it started on: x2 - v* keeps the sign of the offset.
    before = np.linspace(0.0, tr.t[1], 51)[:-1]
    assert np.all(np.sign(tr.sample(before)[:, 1] - v_star) == np.sign(offset))


# -- Theorem 5: G invariant, V_d non-increasing, strictly decreasing across the oscillation ----
@PROPERTY
@given(
    axes(),
    st.floats(-20.0, 20.0),
    st.floats(-30.0, 30.0),
    st.floats(-100.0, 100.0),
)
def test_theorem5_g_is_invariant_and_v_decreases_to_the_origin(
    axis: cs.Axis, e1: float, e2: float, target: float
) -> None:
    """On random runs (any target, any constant disturbance of Theorem 5): once in
    G = {|x2| <= beta} the state never leaves it; V_d is non-increasing along every segment;
    it decreases strictly from switch to switch of the oscillation (so the largest invariant
    set in {V_d' = 0} is the origin); and every run reaches Sigma00."""
    b, beta = axis.b, axis.beta
    # Long enough to reach a line, slide its whole length and oscillate.
    t_end = 12.0 / b + (abs(e1) + abs(e2) / b) / beta
    tr = cs.simulate(axis, (target + e1, e2), t_end=t_end, target=target, max_events=400)
    assert tr.status in ("end", "max_events")
    assert math.isfinite(tr.arrival_time) or (e1 == 0.0 and abs(e2) <= beta)
    t_stop = float(tr.t[-1])
    # Dense samples on every segment, its ends included (clipped: in subnormal numbers, e.g. a
    # run of 1.6e-320 s from e2 = 5e-324, linspace's inner points can round past t_stop).
    grid = np.minimum(np.linspace(0.0, t_stop, 4001), t_stop)
    t = np.unique(np.concatenate([tr.t, grid]))
    e = tr.sample(t) - np.column_stack([np.full_like(t, target), np.zeros_like(t)])
    v = tr.lyapunov(t)
    scale = max(1.0, float(v[0]))
    assert np.all(np.diff(v) <= 1e-12 * scale), float(np.max(np.diff(v)))
    in_g = np.abs(e[:, 1]) <= beta * (1.0 + 1e-12)
    if in_g.any():
        first = int(np.argmax(in_g))
        assert np.all(in_g[first:]), "a run left G"
    sw = tr.kind == "switch"
    v_sw = tr.lyapunov(tr.t[sw])
    if v_sw.size > 1:
        # Strictly lower at each switch than at the previous one, wherever float64 resolves
        # the decrease (relative decrease per half-period ~ b |x2| / alpha).
        resolved = np.abs(tr.e[sw, 1][:-1]) * b / axis.alpha > 1e-8
        assert np.all(np.diff(v_sw)[resolved] < 0.0)
        assert np.all(np.diff(v_sw) <= 0.0)
        assert np.all(np.abs(tr.e[sw, 1]) <= beta)  # the oscillation is inside G


# -- Section 4.2: identical futures from the corners -------------------------------------------
@PROPERTY
@given(axes(), st.floats(1e-2, 50.0), st.floats(1e-2, 50.0), st.sampled_from([+1.0, -1.0]))
def test_section4_solutions_leaving_a_corner_have_identical_futures(
    axis: cs.Axis, d1: float, d2: float, side: float
) -> None:
    """Two slides on the same line from different distances end at the same corner
    (0, -side beta) and their futures after the slide end are the same: the same event kinds
    and states, the event times shifted by the difference of the slide ends."""
    beta = axis.beta
    horizon = 8.0 / axis.b
    runs = [
        cs.simulate(axis, (side * dist, -side * beta), t_end=dist / beta + horizon, max_events=300)
        for dist in (d1, d2)
    ]
    futures = []
    for tr in runs:
        assert tr.kind[1] == "slide_end"
        body = slice(1, len(tr) - 1)  # from the slide end to the last event before the stop
        futures.append((tr.t[body] - tr.t[1], tr.e[body], tr.kind[body]))
    n = min(len(f[0]) for f in futures)
    assert n > 3
    (ta, ea, ka), (tb, eb, kb) = futures
    assert np.array_equal(ka[:n], kb[:n])
    assert np.array_equal(ea[:n], eb[:n])
    assert np.allclose(ta[:n], tb[:n], rtol=0.0, atol=1e-12 * (1.0 + max(d1, d2) / beta))


# -- Corollary 6: the regulator ---------------------------------------------------------------
@PROPERTY
@given(axes(), st.floats(-100.0, 100.0), st.floats(-5.0, 5.0), st.floats(-5.0, 5.0))
def test_corollary6_regulator_brings_x1_to_any_target_and_x2_to_zero(
    axis: cs.Axis, target: float, e1: float, x2: float
) -> None:
    """With xd constant, x1 -> xd and x2 -> 0: the certified settling instant exists and the
    state there has |x1 - xd| <= tol and x2^2/2 <= V_d <= (alpha - |d|) tol."""
    tol = 1e-6 * max(1.0, abs(e1))
    tr = cs.simulate(axis, (target + e1, x2), target=target, settle_tol=tol)
    assert tr.status == "settled"
    ts = float(tr.t[-1])
    assert abs(tr.e[-1, 0]) <= tol
    assert tr.e[-1, 1] ** 2 / 2 <= (axis.alpha - abs(axis.d)) * tol * (1 + 1e-12)
    assert float(tr.lyapunov(ts)) <= (axis.alpha - abs(axis.d)) * tol * (1 + 1e-12)


# -- Corollary 7: tracking drives both errors to zero -----------------------------------------
def test_corollary7_tracking_also_drives_the_velocity_error_to_zero(torsional: cs.Axis) -> None:
    """Tracking xd = cos t (Example 11): over the run's last cycles of the oscillation both
    x1 - xd and x2 - xd' are small, and both errors shrink from the first cycles to the last
    (paper: e1 -> 0 and e2 -> 0, so x1 -> xd and x2 -> xd')."""
    tol = 1e-9
    tr = cs.simulate(
        torsional, (0.0, 0.0), t_end=20.0, target=cs.Reference.cosine(), settle_tol=tol
    )
    assert tr.status == "settled"
    sw = tr.t[tr.kind == "switch"]
    assert sw.size > 40

    def errors(t0: float, t1: float) -> tuple[float, float]:
        t = np.linspace(t0, t1, 20_001)
        x = tr.sample(t)
        return float(np.max(np.abs(x[:, 0] - np.cos(t)))), float(
            np.max(np.abs(x[:, 1] + np.sin(t)))
        )

    first = errors(sw[0], sw[10])  # the first five cycles
    last = errors(sw[-11], tr.t[-1])  # the last five cycles, to the settled instant
    bound = math.sqrt(2.0 * torsional.alpha * tol)  # x2^2/2 <= V <= alpha tol at the end
    assert last[0] < 1e-3 * first[0] and last[1] < 1e-3 * first[1]
    # The errors were larger before: V_d decreases, so the last cycles are bounded by V_d there.
    v_last = float(tr.lyapunov(sw[-11]))
    assert last[1] <= math.sqrt(2.0 * v_last) * (1 + 1e-9)
    assert last[0] <= v_last / torsional.alpha * (1 + 1e-9)
    assert abs(tr.e[-1, 1]) <= bound


# -- Example 11: the dry-friction transient ---------------------------------------------------
def test_example11_dry_friction_causes_the_early_error_that_decreases_after_a_transient() -> None:
    """The digital Example 11 (observer, encoder, ZOH at 4.42 ms) with Coulomb friction Fc
    (axis units): the error in the first seconds grows with Fc and is several times larger than
    without friction, and after the transient the error is much smaller than early on."""
    early, late = {}, {}
    for fc in (0.0, 1.0, 3.0):
        r = dg.example11(coulomb=fc)
        err = np.abs(r.e[:, 0])
        early[fc] = float(err[(r.t > 1.0) & (r.t < 3.0)].max())
        late[fc] = float(err[r.t > 10.0].max())
    assert early[0.0] < early[1.0] < early[3.0]
    assert early[3.0] > 3.0 * early[0.0]
    for fc in (1.0, 3.0):
        assert late[fc] < 0.2 * early[fc]


# -- Ambiguities and discrepancies ------------------------------------------------------------
def test_remark2_printed_formula_is_the_time_to_the_opposite_line(torsional: cs.Axis) -> None:
    """Remark 2's printed time for x2(0) < -beta, ln((b x2 - alpha)/(b beta - alpha))/b, is the
    time for u = +alpha to bring x2 to the *opposite* line +beta; the time to -beta is
    ln((alpha - b x2)/(alpha + b beta))/b. For x2(0) = -1.5: 0.516138 printed, 0.063510 true."""
    b, alpha, beta = torsional.b, torsional.alpha, torsional.beta
    x2 = -1.5
    printed = math.log((b * x2 - alpha) / (b * beta - alpha)) / b
    corrected = math.log((alpha - b * x2) / (alpha + b * beta)) / b
    assert round(printed, 6) == 0.516138 and round(corrected, 6) == 0.063510
    assert torsional.time_to_speed(x2, -beta) == pytest.approx(corrected, rel=1e-14)
    assert torsional.time_to_speed(x2, +beta) == pytest.approx(printed, rel=1e-14)
    # The engine: from x1 > 0 the state slides on -beta at the corrected time; from x1 < 0,
    # u = +alpha is held until x2 = +beta, reached at the printed time.
    right = cs.simulate(torsional, (5.0, x2), t_end=2.0)
    left = cs.simulate(torsional, (-5.0, x2), t_end=2.0)
    assert right.kind[1] == left.kind[1] == "slide_start"
    assert right.t[1] == pytest.approx(corrected, rel=1e-12) and right.e[1, 1] == -beta
    assert left.t[1] == pytest.approx(printed, rel=1e-12) and left.e[1, 1] == +beta
    # The case x2(0) > beta is printed correctly: ln((b x2 + alpha)/(b beta + alpha))/b.
    above = cs.simulate(torsional, (-5.0, 2.5), t_end=2.0)
    assert above.kind[1] == "slide_start" and above.e[1, 1] == beta
    assert above.t[1] == pytest.approx(
        math.log((b * 2.5 + alpha) / (b * beta + alpha)) / b, rel=1e-12
    )


def test_example11_frequency_one_is_one_radian_per_second(torsional: cs.Axis) -> None:
    """'Amplitude and frequency one' read as omega = 1 rad/s: at 1 Hz, xd'' peaks at
    (2 pi)^2 = 39.5 rad/s^2, eight times the authority alpha = 4.85 rad/s^2 (0.1 N m), and the
    law (29) would command about 1 N m; at 1 rad/s the command stays below 0.2 N m."""
    t = np.linspace(0.0, 20.0, 200_001)
    hz = cs.Reference.cosine(1.0, 2.0 * math.pi)
    rad = cs.Reference.cosine(1.0, 1.0)
    peak_hz = float(np.max(np.abs(hz.acceleration(t))))
    assert peak_hz == pytest.approx((2 * math.pi) ** 2, rel=1e-6)
    assert round((2 * math.pi) ** 2, 1) == 39.5 and round(torsional.alpha, 2) == 4.85
    assert peak_hz > 8.0 * torsional.alpha
    assert float(np.max(np.abs(rad.acceleration(t)))) < torsional.alpha
    tol = 1e-6
    u_rad = cs.simulate(torsional, (0.0, 0.0), 20.0, target=rad, settle_tol=tol)
    u_hz = cs.simulate(torsional, (0.0, 0.0), 20.0, target=hz, settle_tol=tol)
    torque = {
        k: float(np.max(np.abs(r.control(np.linspace(0, r.t[-1], 20_001))))) * 0.0206
        for k, r in (("rad", u_rad), ("hz", u_hz))
    }
    assert torque["rad"] < 0.2 and torque["hz"] > 0.9  # 0.1 N m is the paper's alpha


def test_fig7c_peaks_are_those_of_v_with_alpha_in_newton_metres(torsional: cs.Axis) -> None:
    """Fig. 7(c)'s 'peaks at the crossings of the x2-axis': the exact V = x2^2/2 + alpha |x1|
    (axis units) never rises, while V_mixed = x2^2/2 + 0.1 |x1| (alpha in N m, x2 in rad/s)
    has its local maxima exactly at the slide start and at each switch, decreasing."""
    tr = cs.simulate(torsional, (0.5, 1.5), t_end=5.0)
    t = np.unique(np.concatenate([tr.t, np.linspace(0.0, 5.0, 200_001)]))
    x = tr.sample(t)
    v = tr.lyapunov(t)
    assert np.max(np.diff(v)) <= 1e-12  # no peak in the V of the paper's (25)
    vm = x[:, 1] ** 2 / 2 + 0.1 * np.abs(x[:, 0])
    peaks = np.flatnonzero((vm[1:-1] > vm[:-2]) & (vm[1:-1] >= vm[2:])) + 1
    events = tr.t[(tr.kind == "switch") | (tr.kind == "slide_start")]
    assert peaks.size == events.size > 10
    assert np.array_equal(t[peaks], events)  # the maxima are at the event instants exactly
    assert np.all(np.diff(vm[peaks]) < 0)  # lower at each crossing than at the previous one


# -- the claims table cannot rot ---------------------------------------------------------------
def _defined_tests(path: Path) -> set[str]:
    """The test functions a test file defines: module-level ``test_*`` functions of a Python
    file, ``fn`` items of a Rust test file."""
    if path.suffix == ".rs":
        return set(re.findall(r"\bfn\s+(\w+)\s*\(", path.read_text(encoding="utf-8")))
    tree = ast.parse(path.read_text(encoding="utf-8"))
    return {
        n.name for n in tree.body if isinstance(n, ast.FunctionDef) and n.name.startswith("test_")
    }


@pytest.mark.source_tree
def test_every_test_named_in_the_claims_table_exists() -> None:
    """Each entry of `cruise_smc.reproduce.CLAIMS` checked by a test names an existing test
    function (``tests/file.py::test_name``), and every test of this file is in the table."""
    named = [c.test for c in CLAIMS if c.test]
    assert named
    for ref in named:
        file, _, func = ref.partition("::")
        path = ROOT / file
        assert path.is_file(), ref
        assert func in _defined_tests(path), ref
    this = Path(__file__).resolve().relative_to(ROOT).as_posix()
    here = {f"{this}::{n}" for n in _defined_tests(Path(__file__))}
    for helper in (
        "test_every_test_named_in_the_claims_table_exists",
        "test_reproduce_report_lists_every_claim_with_its_status",
    ):
        here.discard(f"{this}::{helper}")
    assert here <= set(named)
    page = (ROOT / "docs" / "paper.md").read_text(encoding="utf-8")
    for ref in named:  # docs/paper.md says which test checks each claim
        assert "{testref}`" + ref + "`" in page, ref
    for c in CLAIMS:
        assert c.status in ("checked", "reproduced", "discrepancy"), c
        assert c.test or c.figure or c.explained, c


def test_reproduce_report_lists_every_claim_with_its_status(tmp_path: Path) -> None:
    """The claims step of `cruise-smc reproduce` writes one row per claim, each with its
    status (the test, the figure or the page that explains it) and the unit convention."""
    from cruise_smc.reproduce import UNIT_CONVENTION, claim_status, reproduce

    report = reproduce(tmp_path, quick=True, steps=["claims"], progress=False)
    md = report.markdown.read_text(encoding="utf-8")
    assert "## The paper's claims and their status" in md
    assert UNIT_CONVENTION in md
    rows = [line for line in md.splitlines() if line.startswith("| ") and "---" not in line]
    assert len(rows) == len(CLAIMS) + 1  # the header and one row per claim
    for c in CLAIMS:
        status = claim_status(c)
        assert status.startswith(
            {
                "checked": "checked by test",
                "reproduced": "reproduced in figure",
                "discrepancy": "discrepancy, explained in",
            }[c.status]
        )
        assert status.replace("|", "\\|") in md
    assert report.numbers_dict()["claims"]["counts"] == {
        k: sum(c.status == k for c in CLAIMS) for k in ("checked", "reproduced", "discrepancy")
    }

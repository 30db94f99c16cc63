"""The paper's claims and their status: the table :data:`CLAIMS` and its step."""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from .base import Block, Settings, StepResult, Table

if TYPE_CHECKING:
    pass


# -- the paper's claims and their status ---------------------------------------------------
@dataclass(frozen=True)
class Claim:
    """One claim of the paper and what checks it.

    ``status`` is ``"checked"`` (a test checks it), ``"reproduced"`` (a figure of this report
    shows it) or ``"discrepancy"`` (the paper's statement is wrong or ambiguous as printed;
    ``explained`` names the section of ``docs/paper.md`` that says what holds instead, and
    ``test`` the test that checks what holds). ``test`` is ``path::function`` from the
    repository root, ``figure`` a file name of this report.
    """

    paper: str
    claim: str
    status: str
    test: str = ""
    figure: str = ""
    explained: str = ""


_T = "tests/reproduce/test_paper_claims.py::"
_PAPER = "docs/paper.md"

#: Every claim of the paper with its status; the report's last section and the
#: table of ``docs/paper.md`` are built from it, and ``tests/reproduce/test_paper_claims.py``
#: checks that every test it names exists.
CLAIMS: tuple[Claim, ...] = (
    Claim(
        "(16)",
        "closed-form motion between switches",
        "checked",
        "tests/core/test_crosscheck.py::test_dense_state_matches_integrator",
    ),
    Claim(
        "Lemma 1",
        "both sliding lines attract from both sides; the slide lasts |x1|/beta",
        "checked",
        _T + "test_lemma1_both_sliding_lines_attract_from_both_sides_in_the_predicted_time",
    ),
    Claim(
        "Remark 2",
        "from x2 > beta, x2 = beta is reached at ln((b x2 + alpha)/(b beta + alpha))/b",
        "checked",
        _T + "test_remark2_printed_formula_is_the_time_to_the_opposite_line",
    ),
    Claim(
        "Remark 2",
        "from x2 < -beta, x2 = -beta is reached at ln((b x2 - alpha)/(b beta - alpha))/b",
        "discrepancy",
        _T + "test_remark2_printed_formula_is_the_time_to_the_opposite_line",
        explained=_PAPER + ": Remark 2 (the printed time is that to the opposite line +beta)",
    ),
    Claim(
        "Remark 2",
        "G = {|x2| <= beta} is attractive and invariant",
        "checked",
        _T + "test_theorem5_g_is_invariant_and_v_decreases_to_the_origin",
    ),
    Claim(
        "Remark 3",
        "sigma sigma' < 0 everywhere off Sigma0",
        "checked",
        _T + "test_remark3_sigma_sigma_dot_is_negative_off_sigma0",
    ),
    Claim(
        "Remark 4",
        "Sigma_s is non-connected and not invariant (slides leave it at x1 = 0)",
        "checked",
        _T + "test_remark4_sliding_set_is_non_connected_and_not_invariant",
    ),
    Claim(
        "(19)-(23), Fig. 2",
        "the gamma orbits bound the basins Gamma_r, Gamma_l and T",
        "checked",
        "tests/core/test_basins.py::test_simulated_labels_equal_analytic_labels",
        "fig2b_basins.png",
    ),
    Claim(
        "Section 3",
        "every trajectory reaches Sigma00 in finite time",
        "checked",
        _T + "test_theorem5_g_is_invariant_and_v_decreases_to_the_origin",
    ),
    Claim(
        "Theorem 5, (24)-(26)",
        "V' = -b x2^2 in G; the largest invariant set in {V' = 0} is the origin",
        "checked",
        _T + "test_theorem5_g_is_invariant_and_v_decreases_to_the_origin",
    ),
    Claim(
        "Abstract, Section 5",
        "the position converges exponentially",
        "checked",
        "tests/core/test_theory.py::test_switch_count_grows_like_exp_b_t_over_3",
    ),
    Claim(
        "Corollary 6",
        "regulator: x1 -> xd and x2 -> 0 for any target",
        "checked",
        _T + "test_corollary6_regulator_brings_x1_to_any_target_and_x2_to_zero",
    ),
    Claim(
        "Corollary 7",
        "tracking: x1 -> xd and x2 -> xd'",
        "checked",
        _T + "test_corollary7_tracking_also_drives_the_velocity_error_to_zero",
        "fig11_tracking.png",
    ),
    Claim(
        "Example 8, Figs. 4-5",
        "the Cartesian robot reaches its targets with the printed beta = (0.5, -0.3, -0.1)",
        "discrepancy",
        "tests/robot/test_robot.py::test_example8_reaches_targets_and_matches_exact_axes",
        "fig4_robot.png, fig5_robot_phase.png",
        _PAPER
        + ": Example 8 (the printed betas are the signed cruise velocities; run with |beta|)",
    ),
    Claim(
        "Example 9, Fig. 7(a)-(b)",
        "angle and control of the torsional plant from (0.5, 1.5)",
        "reproduced",
        "tests/core/test_reference_file.py::test_event_cases",
        "fig7_torsional.png",
    ),
    Claim(
        "Example 9, Fig. 7(c)",
        "V(t) has peaks where the solution crosses the x2-axis, lower at each crossing",
        "discrepancy",
        _T + "test_fig7c_peaks_are_those_of_v_with_alpha_in_newton_metres",
        "fig7_torsional.png",
        _PAPER + ": Fig. 7(c) (the exact V never rises; the peaks are those of V with alpha "
        "in N m and x2 in rad/s)",
    ),
    Claim(
        "Example 9",
        "V is zero when the state arrives at the origin; Fig. 7(c) shows V of (4)",
        "discrepancy",
        "tests/core/test_theory.py::test_crossing_speeds_decay_like_3_alpha_over_2_b_n",
        explained=_PAPER + ": the origin is never reached in finite time; the V plotted is (25)",
    ),
    Claim(
        "Example 9, Fig. 8",
        "phase plane from {-2, -1, 0, 1, 2} x {-1.5, 1.5}",
        "reproduced",
        figure="fig8_phase_plane.png",
    ),
    Claim(
        "Section 4.2",
        "all solutions leaving (0, -+beta) have identical futures",
        "checked",
        _T + "test_section4_solutions_leaving_a_corner_have_identical_futures",
    ),
    Claim(
        "Example 10, Figs. 9-10",
        "experiment with the linear observer K = (122.57, 3.45e3)",
        "reproduced",
        "tests/digital/test_digital_simulation.py::test_observer_poles_of_example_10",
        "fig9_digital.png, fig10_digital_phase.png",
    ),
    Claim(
        "Figs. 7(b), 9(b)",
        "the control u (Fig. 7(b) in N m, Fig. 9(b) in axis units)",
        "discrepancy",
        figure="fig7_torsional.png, fig9_digital.png, fig11_digital_tracking.png",
        explained=_PAPER + ": units (this report plots every control as the torque J u in N m)",
    ),
    Claim(
        "Example 11",
        "a cosine reference of amplitude and frequency one",
        "discrepancy",
        _T + "test_example11_frequency_one_is_one_radian_per_second",
        explained=_PAPER + ": Example 11 (read as 1 rad/s; 1 Hz needs xd'' = 39.5 rad/s² > alpha)",
    ),
    Claim(
        "Example 11, Fig. 11",
        "an early error due to dry friction, decreasing after a short transient",
        "checked",
        _T + "test_example11_dry_friction_causes_the_early_error_that_decreases_after_a_transient",
        "fig11_digital_tracking.png",
    ),
)

#: What the report says about the units of the control.
UNIT_CONVENTION = (
    "Units: positions in rad, speeds in rad/s, and every plotted control is the applied torque "
    "J u in N m, as in the paper's Fig. 7(b) (the paper's Fig. 9(b) plots u in axis units, "
    "rad/s², a factor 1/J = 48.5 larger); the tables give alpha, Coulomb friction and the "
    "digital metrics in axis units (rad/s²), as stated beside them."
)


def claim_status(claim: Claim) -> str:
    """The status column: ``checked by test X``, ``reproduced in figure Y`` or ``discrepancy,
    explained in Z``, with the test and figure that go with it."""
    parts: list[str] = []
    if claim.status == "discrepancy":
        parts.append(f"discrepancy, explained in {claim.explained}")
        if claim.test:
            parts.append(f"what holds is checked by test {claim.test}")
    elif claim.status == "checked":
        parts.append(f"checked by test {claim.test}")
    else:
        parts.append(f"reproduced in figure {claim.figure}")
        if claim.test:
            parts.append(f"checked by test {claim.test}")
    if claim.figure and claim.status != "reproduced":
        parts.append(f"figure {claim.figure}")
    return "; ".join(parts)


def step_claims(settings: Settings) -> StepResult:
    """Every claim of the paper with its status, from :data:`CLAIMS` (no computation)."""
    rows = [
        {
            "paper": c.paper,
            "claim": c.claim,
            "status": c.status,
            "test": c.test,
            "figure": c.figure,
            "explained": c.explained,
        }
        for c in CLAIMS
    ]
    counts = {
        k: sum(1 for c in CLAIMS if c.status == k) for k in ("checked", "reproduced", "discrepancy")
    }
    numbers: dict[str, Any] = {"claims": rows, "counts": counts}
    blocks: tuple[Block, ...] = (
        f"{len(CLAIMS)} claims of the paper: {counts['checked']} checked by a test, "
        f"{counts['reproduced']} reproduced in a figure of this report, "
        f"{counts['discrepancy']} discrepancies or ambiguities, each explained in "
        "docs/paper.md (with the test of what holds instead). Tests are named "
        "path::function from the repository root.",
        UNIT_CONVENTION,
        Table(
            ("paper", "claim", "status"),
            tuple((c.paper, c.claim, claim_status(c)) for c in CLAIMS),
        ),
    )
    summary = (
        f"{len(CLAIMS)} claims: {counts['checked']} checked, {counts['reproduced']} reproduced, "
        f"{counts['discrepancy']} discrepancies explained",
    )
    return StepResult("claims", "The paper's claims and their status", numbers, blocks, summary)


#: The engine of the claims step: none, it is a table.
ENGINE_TABLE = (
    "no engine (the table cruise_smc.reproduce.CLAIMS; the tests and figures it names hold "
    "the evidence)"
)

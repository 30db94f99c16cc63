"""The paper's results, regenerated: a registry of steps, figures and a report (SPEC §5).

Each step is a function of :class:`Settings` that runs the library, writes its figures into
``settings.out`` and returns a :class:`StepResult`: the numbers as a plain dict, and the
blocks of its report section (paragraphs, tables and figures), which are formatted from those
numbers only. :func:`reproduce` runs the steps of :data:`STEPS` in order and writes
``report.md``, ``report.html`` and ``numbers.json``.

The report is written only when every chosen step has run: on Ctrl-C :func:`reproduce` raises
:class:`ReproduceInterrupted` (a ``KeyboardInterrupt``) saying which steps completed and which
files they wrote, and writes no report; a step whose sweep came back partial (a Monte Carlo
sweep returns what ran on Ctrl-C) counts as not run. Each figure is written whole or not at
all, and the figures of the interrupted step are removed.

Adding an example is one step: write ``def step_x(settings) -> StepResult`` and append
``Step("key", "title", step_x, ENGINE_X)`` to :data:`STEPS`, naming the engine that computes
its numbers (the report says which engine each step uses).

The steps live in one module each (``example9``, ``phase_plane``, ``basins``, ``tracking``,
``example8``, ``example10``, ``example11_digital``, ``digital_sweep``, ``claims``); what they
share is in ``base``, the report writers in ``report``; every public name is importable
from ``cruise_smc.reproduce``.
"""

from __future__ import annotations

import json
from collections.abc import Callable, Sequence
from pathlib import Path

from .._atomic import atomic_write_all
from .base import (
    CRUISE_SPEED,
    DAMPING,
    ENGINE_DIGITAL,
    ENGINE_EXACT,
    ENGINE_ROBOT,
    INERTIA,
    TORQUE,
    Block,
    FigureRef,
    FloatArray,
    Settings,
    Step,
    StepResult,
    Table,
    _pyplot,
    _running,
    _stop_if_interrupted,
    fmt,
    fmt_ci,
    torsional_axis,
)
from .basins import BASIN_BOX, step_basins

# The claims are documented where they are defined (cruise_smc.reproduce.claims), and
# importable from here too.
from .claims import CLAIMS as CLAIMS
from .claims import ENGINE_TABLE as ENGINE_TABLE
from .claims import UNIT_CONVENTION as UNIT_CONVENTION
from .claims import Claim as Claim
from .claims import claim_status as claim_status
from .claims import step_claims as step_claims
from .digital_sweep import (
    SWEEP_COULOMB,
    SWEEP_HORIZON,
    SWEEP_PERIODS,
    digital_sweep_specs,
    loglog_slope,
    step_digital_sweep,
)
from .example8 import (
    AXIS_NAMES,
    EXAMPLE8_MISMATCHES,
    EXAMPLE8_PRINTED_BETA,
    cartesian_peak_torques,
    printed_sign_closed_form,
    printed_sign_euler,
    robot_axis_outcomes,
    step_example8,
)
from .example9 import step_example9
from .example10 import ULTIMATE_HORIZON, sampled_law, step_example10
from .example11_digital import step_example11_digital
from .phase_plane import FIG8_STARTS, step_phase_plane
from .report import Report, ReproduceInterrupted, _html, _jsonable, _markdown, engines_header
from .tracking import step_tracking, switch_growth_rate

__all__ = [
    "AXIS_NAMES",
    "BASIN_BOX",
    "CRUISE_SPEED",
    "DAMPING",
    "ENGINE_DIGITAL",
    "ENGINE_EXACT",
    "ENGINE_ROBOT",
    "EXAMPLE8_MISMATCHES",
    "EXAMPLE8_PRINTED_BETA",
    "FIG8_STARTS",
    "INERTIA",
    "REPORT_FILES",
    "STEPS",
    "SWEEP_COULOMB",
    "SWEEP_HORIZON",
    "SWEEP_PERIODS",
    "TORQUE",
    "ULTIMATE_HORIZON",
    "Block",
    "FigureRef",
    "FloatArray",
    "Report",
    "ReproduceInterrupted",
    "Settings",
    "Step",
    "StepResult",
    "Table",
    "cartesian_peak_torques",
    "digital_sweep_specs",
    "engines_header",
    "fmt",
    "fmt_ci",
    "loglog_slope",
    "printed_sign_closed_form",
    "printed_sign_euler",
    "reproduce",
    "robot_axis_outcomes",
    "sampled_law",
    "step_basins",
    "step_digital_sweep",
    "step_example8",
    "step_example9",
    "step_example10",
    "step_example11_digital",
    "step_phase_plane",
    "step_tracking",
    "switch_growth_rate",
    "torsional_axis",
]


#: The registry of steps, run in this order.
STEPS: tuple[Step, ...] = (
    Step("example9", "Example 9: torsional plant (Fig. 7)", step_example9, ENGINE_EXACT),
    Step("phase_plane", "Fig. 8: phase plane", step_phase_plane, ENGINE_EXACT),
    Step("basins", "Fig. 2(b): basins", step_basins, ENGINE_EXACT),
    Step("tracking", "Example 11: tracking cos(t)", step_tracking, ENGINE_EXACT),
    Step("example8", "Example 8: Cartesian robot (Figs. 4, 5)", step_example8, ENGINE_ROBOT),
    Step(
        "example10",
        "Example 10: digital implementation (Figs. 9, 10)",
        step_example10,
        ENGINE_DIGITAL,
    ),
    Step(
        "example11_digital",
        "Example 11: digital tracking (Fig. 11)",
        step_example11_digital,
        ENGINE_DIGITAL,
    ),
    Step(
        "digital_sweep",
        "Digital sweeps: period and Coulomb friction",
        step_digital_sweep,
        ENGINE_DIGITAL,
    ),
    Step("claims", "The paper's claims and their status", step_claims, ENGINE_TABLE),
)


#: The files of the report, written only when every chosen step has run.
REPORT_FILES = ("report.md", "report.html", "numbers.json")


def _text_writer(text: str) -> Callable[[Path], object]:
    """What writes ``text`` (UTF-8) to a path, for :func:`~cruise_smc._atomic.atomic_write`."""
    return lambda tmp: tmp.write_text(text, encoding="utf-8")


def reproduce(
    out: str | Path = "cruise_smc_results",
    *,
    quick: bool = False,
    seed: int = 2026,
    steps: Sequence[str] | None = None,
    progress: bool = True,
) -> Report:
    """Run the steps of :data:`STEPS` (or those named in ``steps``) into ``out``.

    Writes each step's PNG figures, ``report.md`` and ``report.html`` (which embed the figures
    by relative links) and ``numbers.json`` (every step's numbers; NaN written as null). The
    three report files (:data:`REPORT_FILES`) are written only after every chosen step has
    run; those of an earlier run in ``out`` are removed before the first step, so that the
    report in ``out`` always describes a complete run of the figures beside it.

    Raises
    ------
    ValueError
        An unknown step name.
    ImportError
        matplotlib is missing.
    ReproduceInterrupted
        Ctrl-C (a ``KeyboardInterrupt``): which steps completed (their figures stay in
        ``out``) and which did not; no report is written, and the figures the interrupted
        step had written are removed. A step in which a sweep returned a partial result on
        Ctrl-C counts as interrupted.
    """
    known = {s.key: s for s in STEPS}
    if steps is None:
        chosen = list(STEPS)
    else:
        unknown = [k for k in steps if k not in known]
        if unknown:
            raise ValueError(f"unknown steps {unknown}; known: {list(known)}")
        chosen = [known[k] for k in steps]
    _pyplot()  # fail early, before any work, if matplotlib is missing
    settings = Settings(Path(out), quick=quick, seed=seed)
    settings.out.mkdir(parents=True, exist_ok=True)
    for name in REPORT_FILES:
        (settings.out / name).unlink(missing_ok=True)
    bar = None
    if progress:
        from tqdm.auto import tqdm

        bar = tqdm(total=len(chosen), unit="step", desc="reproduce")
    results: list[StepResult] = []
    engines = [step.engine for step in chosen]
    header = (
        "Every number below was computed by this run of `cruise-smc reproduce`"
        + (" (--quick sizes)" if quick else "")
        + "; the figures sit beside this file. "
        + engines_header(chosen)
    )
    paths = [settings.out / name for name in REPORT_FILES]
    current = "report"  # the step running, or the report being written
    written: list[Path] = []
    try:
        with _running() as written:
            for step in chosen:
                current = step.key
                if bar is not None:
                    bar.set_postfix_str(step.key)
                written.clear()
                res = step.run(settings)
                _stop_if_interrupted()
                written.clear()  # the step's figures are kept from here on
                results.append(res)
                if bar is not None:
                    bar.update(1)
            current = "report"
            data = {r.key: r.numbers for r in results}
            texts = (
                _markdown(results, engines, header),
                _html(results, engines, header),
                json.dumps(_jsonable(data), indent=2),
            )
            atomic_write_all(
                [(p, _text_writer(text)) for p, text in zip(paths, texts, strict=True)]
            )
    except KeyboardInterrupt as exc:
        for path in [*written, *paths]:
            path.unlink(missing_ok=True)
        not_run = tuple(s.key for s in chosen[len(results) :])
        raise ReproduceInterrupted(settings.out, tuple(results), current, not_run) from exc
    finally:
        if bar is not None:
            bar.close()
    return Report(settings.out, tuple(results), paths[0], paths[1], paths[2])

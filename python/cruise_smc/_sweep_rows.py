"""The in-memory store of an exact sweep (:func:`cruise_smc.montecarlo.monte_carlo` with its
rows kept): every sample's drawn inputs, outcomes and completed mark, in arrays of length
``n``, filled chunk by chunk by :func:`cruise_smc.driver.run`, and the half-widths of the
precision targets over its first chunks (:mod:`cruise_smc.precision`)."""

from __future__ import annotations

import time
from typing import TYPE_CHECKING, Any

import numpy as np
import numpy.typing as npt

from . import precision
from .batch import GRADIENT_OUTCOMES, GRADIENT_PARAMS, RunStatus, empty_outputs

if TYPE_CHECKING:
    from .montecarlo import Sampler, SweepOptions, SweepResult

FloatArray = npt.NDArray[np.float64]


class Rows:
    """The in-memory store of an exact sweep (a :class:`~cruise_smc.driver.ChunkStore`): the
    drawn inputs (``in_<name>``), outcomes and completed mask of every sample, empty or copied
    from the interrupted sweep ``resume``."""

    def __init__(self, sampler: Sampler, resume: SweepResult | None, sensitivity: bool) -> None:
        self.inputs, self.outs, self.completed = sweep_arrays(
            sampler, sampler.n, resume, sensitivity
        )

    def done(self, start: int, stop: int) -> int:
        return int(np.count_nonzero(self.completed[start:stop]))

    def put(self, start: int, stop: int, part: dict[str, Any]) -> bool:
        for key, arr in part.items():
            (self.inputs if key in self.inputs else self.outs)[key][start:stop] = arr
        ran = np.asarray(part["status"]) != RunStatus.NOT_RUN
        self.completed[start:stop] = ran
        return bool(ran.all())

    def discard(self, start: int, stop: int) -> None:
        self.completed[start:stop] = False

    def half_widths(
        self, stop: int, targets: tuple[precision.Target, ...], confidence: float
    ) -> dict[str, float]:
        """Each target's half-width over the samples ``0..stop`` (all complete) at
        ``confidence``: the counts of :meth:`~cruise_smc.montecarlo.SweepResult.basin_fractions` and
        :meth:`~cruise_smc.montecarlo.SweepResult.fraction`."""
        cols = {k: self.outs[k][:stop] for k in ("status", "basin")}
        cols.update({c: self.outs[c][:stop] for c in precision.METRIC_COLUMNS.values()})
        return precision.half_widths(precision.target_counts(cols, targets), targets, confidence)

    def result(
        self,
        sampler: Sampler,
        options: SweepOptions,
        stopped_at: int | None,
        targets: tuple[precision.Target, ...],
        level: float,
        seen: dict[str, float],
        started: float,
    ) -> SweepResult:
        """The :class:`~cruise_smc.montecarlo.SweepResult` of the sweep that ran into this
        store from the time ``started`` (``time.perf_counter``): the samples not run marked so,
        what stopped it (``stopped_at``: the look of the targets met), the targets' half-widths
        ``seen`` at that look (or, after an interrupt, over what ran)."""
        from .batch import BatchResult, mark_not_run
        from .montecarlo import SweepResult

        inputs, outs, completed = self.inputs, self.outs, self.completed
        mark_not_run(outs, completed)
        for arr in inputs.values():
            arr[~completed] = np.nan
        if stopped_at is not None:
            stopped_by = "until"
        elif completed.all():
            stopped_by = "n"
        else:
            stopped_by = "interrupt"
            if targets:  # what ran, at the level of the looks
                seen = self.half_widths(sampler.n, targets, level)
        outcomes = BatchResult(**outs, interrupted=stopped_by == "interrupt")
        drawn = {k[3:]: v for k, v in inputs.items()}
        until_level, seconds = (level if targets else None), time.perf_counter() - started
        return SweepResult(
            sampler,
            options,
            drawn,
            outcomes,
            completed,
            stopped_by,
            dict(seen),
            until_level,
            seconds,
        )


def sweep_arrays(
    sampler: Sampler, n: int, resume: SweepResult | None, sensitivity: bool
) -> tuple[dict[str, FloatArray], dict[str, Any], npt.NDArray[np.bool_]]:
    """The whole-sweep arrays: the drawn inputs (``in_<name>``), the outcomes and the
    completed mask, empty or copied from the interrupted sweep ``resume``."""
    if resume is None:
        inputs = {f"in_{k}": np.full(n, np.nan) for k in sampler.uncertain}
        outs = empty_outputs(n)
        completed = np.zeros(n, dtype=bool)
    else:
        inputs = {f"in_{k}": np.array(v) for k, v in resume.inputs.items()}
        outs = {name: np.array(a) for name, a in resume.outcomes.arrays()}
        completed = np.array(resume.completed, dtype=bool)
    if sensitivity:
        # The same options, so a resumed sweep with sensitivity has its gradients.
        kept = None if resume is None else resume.outcomes.gradients
        kept_flags = None if resume is None else resume.outcomes.gradient_flags
        shape = (n, len(GRADIENT_OUTCOMES), len(GRADIENT_PARAMS))
        outs["gradients"] = np.full(shape, np.nan) if kept is None else np.array(kept)
        outs["gradient_flags"] = (
            np.zeros(shape[:2], dtype=np.uint8) if kept_flags is None else np.array(kept_flags)
        )
    return inputs, outs, completed

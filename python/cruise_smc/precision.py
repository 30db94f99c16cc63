"""Precision targets of a sweep: run chunks until the intervals are as narrow as asked.

A target is the half-width of the 95% interval of a fraction: a basin fraction (``"GAMMA_R"``,
``"GAMMA_L"``, ``"T"``, as :meth:`~cruise_smc.montecarlo.SweepResult.basin_fractions` counts
them) or a success fraction (``"settle"``, ``"arrive"``, ``"cruise"``, optionally with a time
limit, ``"settle<=5.0"``: :meth:`~cruise_smc.montecarlo.SweepResult.fraction`). ``n`` becomes
the maximum number of samples.

The stopping rule looks at the data, so a plain 95% interval computed at the stop would cover
less than 95% of the time. The rule here keeps the coverage with a **fixed geometric schedule
of looks and the level split across them** (Bonferroni): the looks come after
``K_1 = 1, K_2 = 2, K_3 = 4, ...`` chunks (doubling) and after the last chunk, ``J`` looks in
all, fixed by ``n`` and the chunk size before anything runs. At every look each fraction's
Wilson interval is computed at the level ``1 - 0.05/J``; by the union bound all of them, at
every look, hold together with probability at least 95%, so the interval reported at the stop
(whichever look it is) covers with probability at least 95% whatever the data made the rule
do. The half-widths compared with the targets, and reported, are those of these intervals
(wider than plain 95% ones: ``z = 2.9`` instead of 1.96 for ``J = 15``). The sweep stops at the
first look that meets every target, and its result holds exactly the chunks before that look,
so a local, a threaded and a Dask run give the same result.

The chunks between two looks run as one wave (here in order, on a cluster in any order), and
the next wave is submitted only after the look before it did not stop the sweep: no chunk
beyond the stopping look runs. This holds in every mode of a sweep: with its rows in memory,
streamed to a dataset (each chunk's record carries its counts, so a look reads no file; the
manifest records the stop) and statistics only (the chunks are merged only up to the look, so
a look's statistics are those of exactly its chunks; the time limit of a target such as
``"settle<=5.0"`` is declared as a threshold of ``within`` by itself).
"""

from __future__ import annotations

import math
import re
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

from ._proportion import wilson_interval
from ._validate import show
from .errors import InvalidInputError

#: The confidence of the intervals a target is the half-width of.
CONFIDENCE = 0.95
#: Basin names a target may name.
BASINS = ("GAMMA_R", "GAMMA_L", "T")
#: Success metrics a target may name (``METRIC`` or ``METRIC<=SECONDS``).
METRICS = ("cruise", "settle", "arrive")
_METRIC = re.compile(r"^(cruise|settle|arrive)(?:<=(.+))?$")


@dataclass(frozen=True)
class Target:
    """One target: the fraction ``key`` names (a basin, or a metric with an optional time
    limit ``within`` in s) and the half-width it must reach."""

    key: str
    half_width: float
    basin: str | None = None
    metric: str | None = None
    within: float | None = None


def parse_targets(until: Mapping[str, Any] | None) -> tuple[Target, ...]:
    """The targets of ``until`` (``{"GAMMA_R": 1e-4, "settle<=5.0": 1e-3}``), validated.

    Raises
    ------
    TypeError
        ``until`` is not a mapping.
    InvalidInputError
        (named ``until``) an unknown fraction, or a half-width that is not a number in
        ``(0, 0.5)``.
    """
    if until is None:
        return ()
    if not isinstance(until, Mapping):
        raise TypeError(f"until must be a mapping of fraction to half-width, got {until!r}")
    if not until:
        raise InvalidInputError("until", "needs at least one target")
    out = []
    for key, value in until.items():
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise InvalidInputError(
                "until", f"{key}: the half-width must be a number, got {show(value)}"
            )
        h = float(value)
        if not (0.0 < h < 0.5):
            raise InvalidInputError("until", f"{key}: the half-width must be in (0, 0.5), got {h}")
        k = str(key)
        if k in BASINS:
            out.append(Target(k, h, basin=k))
            continue
        m = _METRIC.match(k)
        if m is None:
            raise InvalidInputError(
                "until",
                f"unknown fraction {k!r}: a basin ({', '.join(BASINS)}) or a metric "
                f"({', '.join(METRICS)}), optionally with a time limit such as 'settle<=5.0'",
            )
        within = None
        if m.group(2) is not None:
            try:
                within = float(m.group(2))
            except ValueError:
                raise InvalidInputError(
                    "until", f"{k}: the time limit must be a number, got {m.group(2)!r}"
                ) from None
            if not math.isfinite(within):
                raise InvalidInputError("until", f"{k}: the time limit must be finite")
        out.append(Target(k, h, metric=m.group(1), within=within))
    return tuple(out)


def parse_option(text: str) -> dict[str, float]:
    """The targets of the command line's ``--until GAMMA_R:1e-4,settle<=5:1e-3``.

    Raises
    ------
    InvalidInputError
        (named ``--until``) a malformed list.
    """
    targets: dict[str, float] = {}
    for item in text.split(","):
        key, sep, value = item.strip().rpartition(":")
        if not sep or not key:
            raise InvalidInputError(
                "--until", f"expected FRACTION:HALF_WIDTH[,...] such as GAMMA_R:1e-4, got {text!r}"
            )
        try:
            targets[key.strip()] = float(value)
        except ValueError:
            raise InvalidInputError(
                "--until", f"{key}: the half-width must be a number, got {show(value)}"
            ) from None
    return targets


def schedule(n_chunks: int) -> tuple[int, ...]:
    """The looks of a sweep of ``n_chunks`` chunks: after 1, 2, 4, ... chunks and after the
    last one (the chunk counts, increasing)."""
    looks = []
    k = 1
    while k < n_chunks:
        looks.append(k)
        k *= 2
    looks.append(n_chunks)
    return tuple(looks)


def look_confidence(n_looks: int) -> float:
    """The level of each look's intervals: ``1 - (1 - CONFIDENCE)/n_looks``."""
    return 1.0 - (1.0 - CONFIDENCE) / n_looks


def half_width(k: int, n: int, confidence: float) -> float:
    """Half the width of the Wilson interval of ``k`` successes in ``n`` at ``confidence``
    (``inf`` with ``n = 0``)."""
    if n == 0:
        return math.inf
    lo, hi = wilson_interval(k, n, confidence)
    return (float(hi) - float(lo)) / 2.0


#: The outcome column of each success metric (as :meth:`~cruise_smc.montecarlo.SweepResult.success`
#: reads it).
METRIC_COLUMNS = {"cruise": "time_to_cruise", "settle": "settle_time", "arrive": "arrival_time"}


def target_counts(
    columns: Mapping[str, Any], targets: tuple[Target, ...]
) -> dict[str, tuple[int, int]]:
    """Each target's ``(successes, trials)`` among rows of an exact sweep (``columns``: their
    ``status``, ``basin`` and time columns, as a chunk function returns them or a dataset
    holds them), counted as :meth:`~cruise_smc.montecarlo.SweepResult.basin_fractions` (the
    valid rows whose basin is decided) and :meth:`~cruise_smc.montecarlo.SweepResult.fraction`
    (the valid rows; a success is a finite time, at most ``within``) count them. Rows not run
    count in neither."""
    import numpy as np

    from .basin import UNDECIDED, Basin
    from .batch import RunStatus

    status = np.asarray(columns["status"])
    valid = (status != RunStatus.INVALID) & (status != RunStatus.NOT_RUN)
    out: dict[str, tuple[int, int]] = {}
    for t in targets:
        if t.basin is not None:
            basin = np.asarray(columns["basin"])
            among = valid & (basin != UNDECIDED)
            hit = among & (basin == Basin[t.basin])
        else:
            col = np.asarray(columns[METRIC_COLUMNS[str(t.metric)]], dtype=np.float64)
            hit = valid & np.isfinite(col)
            if t.within is not None:
                hit &= col <= t.within
            among = valid
        out[t.key] = (int(np.count_nonzero(hit)), int(np.count_nonzero(among)))
    return out


def half_widths(
    counts: Mapping[str, tuple[int, int]], targets: tuple[Target, ...], confidence: float
) -> dict[str, float]:
    """Each target's half-width at ``confidence`` from its ``(successes, trials)``."""
    return {t.key: half_width(*counts[t.key], confidence) for t in targets}


def add_counts(
    total: dict[str, tuple[int, int]], more: Mapping[str, Any]
) -> dict[str, tuple[int, int]]:
    """``total`` with the counts ``more`` (of further rows) added, key by key."""
    for key, (k, m) in more.items():
        k0, m0 = total.get(key, (0, 0))
        total[key] = (k0 + int(k), m0 + int(m))
    return total


class Looks:
    """The scheduled looks of a sweep of ``n_chunks`` chunks with precision ``targets`` (none
    without targets), the level of their intervals, and the half-widths the last look saw:
    ``half_widths(k, level)`` gives the targets' half-widths over the first ``k`` chunks (all
    complete) at ``level``. ``looks`` and :attr:`check` are the arguments of the same names of
    :func:`cruise_smc.driver.run`."""

    def __init__(
        self,
        targets: tuple[Target, ...],
        n_chunks: int,
        half_widths: Callable[[int, float], Mapping[str, float]],
    ) -> None:
        self.targets = targets
        self.looks = schedule(n_chunks) if targets else ()
        self.level = look_confidence(len(self.looks)) if targets else CONFIDENCE
        self.seen: dict[str, float] = {}
        self._half_widths = half_widths

    def _check(self, k: int) -> bool:
        self.seen = dict(self._half_widths(k, self.level))
        return met(self.seen, self.targets)

    @property
    def check(self) -> Callable[[int], bool] | None:
        """Whether the look after ``k`` chunks meets every target (``None`` without
        targets); it keeps the half-widths it saw in :attr:`seen`."""
        return self._check if self.targets else None


def met(half_widths: Mapping[str, float], targets: tuple[Target, ...]) -> bool:
    """Whether every target's half-width is reached."""
    return all(half_widths[t.key] <= t.half_width for t in targets)

"""Encoder logs: sample times, positions and (optionally) the applied input.

A log is what a bench run records at its sampling instants ``t_k`` (s): the encoder position
``y_k`` (rad, or m) and, when the software records it, the applied input ``s_k``: the torque
*fraction* held on ``[t_k, t_{k+1})``, in ``[-1, 1]`` (``u_k = alpha s_k`` in rad/s², where
``alpha`` is the full-scale torque over the inertia; the relay of the cruise-speed law commands
``s_k = -sign(beta sgn(y_k - xd) + v_k)`` in {-1, 0, 1}). A log of ``u`` in rad/s² computed
with a nominal ``alpha0`` is a log of ``s = u / alpha0``; the fitted ``alpha`` is then the true
full-scale acceleration, and ``alpha / alpha0`` the error of the nominal one.

CSV format: one header line naming the columns ``t`` and ``y`` and optionally ``s`` (any
order, other columns ignored), one row per sample, comma-separated; lines starting with ``#``
are comments.
"""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import numpy.typing as npt

from .._atomic import atomic_write
from .._validate import show

if TYPE_CHECKING:
    from ..digital import DigitalTrajectory
    from ..trajectory import Trajectory

__all__ = ["EncoderLog", "read_log"]

FloatArray = npt.NDArray[np.float64]


@dataclass(frozen=True)
class EncoderLog:
    """One logged run (validated on construction).

    Attributes
    ----------
    t : ndarray (n,)
        Sample times, s, strictly increasing, finite (``n >= 4``).
    y : ndarray (n,)
        Measured positions at ``t``, rad (or m), finite.
    s : ndarray (n,) or None
        Applied torque fraction held on ``[t_k, t_{k+1})``, in ``[-1, 1]`` (``None``: not
        logged, a positions-only log).
    """

    t: FloatArray
    y: FloatArray
    s: FloatArray | None = None

    def __post_init__(self) -> None:
        t = _column("t", self.t)
        y = _column("y", self.y)
        if len(t) < 4:
            raise ValueError(f"invalid log t: needs at least 4 samples, got {len(t)}")
        if len(y) != len(t):
            raise ValueError(f"invalid log y: {len(y)} values for {len(t)} times t")
        dt = np.diff(t)
        if np.any(dt <= 0):
            k = int(np.argmax(dt <= 0))
            raise ValueError(
                f"invalid log t: times must increase strictly, but t[{k + 1}] = {show(t[k + 1])} "
                f"<= t[{k}] = {show(t[k])}"
            )
        object.__setattr__(self, "t", t)
        object.__setattr__(self, "y", y)
        if self.s is not None:
            s = _column("s", self.s)
            if len(s) != len(t):
                raise ValueError(f"invalid log s: {len(s)} values for {len(t)} times t")
            if np.any(np.abs(s) > 1.0):
                k = int(np.argmax(np.abs(s) > 1.0))
                raise ValueError(
                    f"invalid log s: the torque fraction must lie in [-1, 1], s[{k}] = {show(s[k])}"
                )
            object.__setattr__(self, "s", s)

    def __len__(self) -> int:
        return len(self.t)

    @property
    def period(self) -> float:
        """The mean sample period, s."""
        return float((self.t[-1] - self.t[0]) / (len(self.t) - 1))

    def uniform_period(self) -> float:
        """The sample period, s, checking that the times are uniform (every step within
        ``1e-6`` of the mean, relative): ``ValueError`` naming the worst step otherwise."""
        h = self.period
        dt = np.diff(self.t)
        k = int(np.argmax(np.abs(dt - h)))
        if abs(dt[k] - h) > 1e-6 * h:
            raise ValueError(
                f"invalid log t: the sampled models need uniform sample times, but step {k} "
                f"is {show(dt[k])} s against the mean period {show(h)} s"
            )
        return h

    def positions_only(self) -> EncoderLog:
        """The same log without its input column."""
        return EncoderLog(self.t, self.y)

    def window(self, t_min: float | None = None, t_max: float | None = None) -> EncoderLog:
        """The samples with ``t_min <= t <= t_max``."""
        lo = -math.inf if t_min is None else t_min
        hi = math.inf if t_max is None else t_max
        keep = (self.t >= lo) & (self.t <= hi)
        return EncoderLog(self.t[keep], self.y[keep], None if self.s is None else self.s[keep])

    @classmethod
    def from_digital(cls, tr: DigitalTrajectory, *, inputs: bool = True) -> EncoderLog:
        """The log a bench would record of a :func:`cruise_smc.digital.simulate` run: times
        ``tr.t``, encoder positions ``tr.y`` and (``inputs=True``) the torque fraction
        ``tr.u / tr.axis.alpha``."""
        s = np.asarray(tr.u) / tr.axis.alpha if inputs else None
        return cls(np.asarray(tr.t), np.asarray(tr.y), s)

    @classmethod
    def from_trajectory(
        cls,
        tr: Trajectory,
        times: Any,
        *,
        noise_std: float = 0.0,
        seed: int | None = None,
    ) -> EncoderLog:
        """A positions-only log of an exact run: ``x1`` at ``times`` plus seeded Gaussian noise
        of standard deviation ``noise_std`` (rad)."""
        t = np.asarray(times, dtype=np.float64)
        y = np.asarray(tr.sample(t))[:, 0]
        if noise_std > 0:
            y = y + np.random.default_rng(seed).normal(0.0, noise_std, len(t))
        return cls(t, y)

    def to_csv(self, path: str | Path) -> None:
        """Write the log as CSV (columns ``t, y`` and ``s`` when logged; 17 significant
        digits, so :func:`read_log` gives back the same floats), whole or not at all
        (:func:`cruise_smc._atomic.atomic_write`)."""
        cols = [self.t, self.y] + ([] if self.s is None else [self.s])
        names = ["t", "y"] + ([] if self.s is None else ["s"])

        def write(tmp: Path) -> None:
            with open(tmp, "w", newline="") as f:
                w = csv.writer(f)
                w.writerow(names)
                for row in zip(*cols, strict=True):
                    w.writerow([repr(float(v)) for v in row])

        atomic_write(Path(path), write)


def _column(name: str, values: Any) -> FloatArray:
    a = np.array(values, dtype=np.float64, copy=True).reshape(-1)
    if not np.all(np.isfinite(a)):
        k = int(np.argmax(~np.isfinite(a)))
        raise ValueError(f"invalid log {name}: values must be finite, {name}[{k}] = {show(a[k])}")
    a.setflags(write=False)
    return a


def read_log(path: str | Path) -> EncoderLog:
    """Read an :class:`EncoderLog` from a CSV file (module docs for the format).

    Raises
    ------
    ValueError
        A missing ``t`` or ``y`` column (naming the columns found), a row with the wrong number
        of fields or a value that is not a number (naming the line and column), a file that is
        not UTF-8 text (naming it), times that do not increase, a torque fraction outside
        ``[-1, 1]``.
    OSError
        The file cannot be read.
    """
    p = Path(path)
    try:
        with open(p, newline="", encoding="utf-8") as f:
            lines = [(i + 1, ln) for i, ln in enumerate(f) if ln.strip() and not ln.startswith("#")]
    except UnicodeDecodeError as exc:
        raise ValueError(
            f"invalid log {p}: not a text file (not UTF-8: {exc.reason} at byte {exc.start}); a "
            "log is a CSV file with a header line t,y[,s]"
        ) from None
    if not lines:
        raise ValueError(f"invalid log {p}: no header line (the file is empty)")
    header = [h.strip() for h in next(csv.reader([lines[0][1]]))]
    missing = [c for c in ("t", "y") if c not in header]
    if missing:
        raise ValueError(
            f"invalid log {p}: missing column(s) {', '.join(missing)} (found: {', '.join(header)}"
            "; a log needs t (s) and y (rad), optionally s, the torque fraction)"
        )
    wanted = ["t", "y"] + (["s"] if "s" in header else [])
    idx = [header.index(c) for c in wanted]
    data: list[list[float]] = [[] for _ in wanted]
    rows = csv.reader(ln for _, ln in lines[1:])
    for lineno, row in zip((n for n, _ in lines[1:]), rows, strict=True):
        if len(row) != len(header):
            raise ValueError(
                f"invalid log {p}: line {lineno} has {len(row)} fields, the header {len(header)}"
            )
        for j, (c, i) in enumerate(zip(wanted, idx, strict=True)):
            try:
                data[j].append(float(row[i]))
            except ValueError:
                raise ValueError(
                    f"invalid log {p}: line {lineno}, column {c}: {show(row[i])} is not a number"
                ) from None
    return EncoderLog(*(np.array(d) for d in data))

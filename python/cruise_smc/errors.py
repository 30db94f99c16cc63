"""The package's own warnings (filter them with ``warnings.filterwarnings``)."""

from __future__ import annotations

__all__ = ["CruiseSmcWarning", "InvalidRowsWarning", "Theorem5Warning"]


class CruiseSmcWarning(UserWarning):
    """Base class of every warning cruise_smc emits."""


class Theorem5Warning(CruiseSmcWarning):
    """A run whose (equivalent) axis violates Theorem 5, ``alpha > b*beta + |d|``.

    Emitted, for example, by :func:`cruise_smc.robot.simulate` when a mismatched nominal model
    maps an axis outside the theorem: the sliding lines then do not exist and the axis need
    not reach its target. Pass ``strict=True`` there to refuse such a run instead.
    """


class InvalidRowsWarning(CruiseSmcWarning):
    """A sweep whose spec makes some of its rows invalid whatever they draw, e.g. a digital
    sweep whose Coulomb friction and backlash may both be drawn nonzero (not modelled
    together): those rows get status ``INVALID``. A spec that makes every row invalid is
    refused with a ``ValueError`` instead.
    """

"""The package's exceptions and warnings.

Every request the package refuses raises a subclass of :class:`CruiseSmcError`; each also
subclasses the built-in type that names the kind of problem (``ValueError`` for an argument
that breaks a rule), so ``except ValueError`` keeps working. The errors of the Rust core map
one to one onto these classes (``smc_core::CoreError``: ``InvalidParameter``, ``InvalidInput``
and ``Request``, ``MemoryBudget``) and carry its fields as attributes:

>>> import cruise_smc as cs
>>> try:
...     cs.Axis(b=-1.0, alpha=5.0, beta=1.0)
... except cs.InvalidParameterError as err:
...     print(err.name, "|", err.rule)
b | the viscous friction coefficient must be > 0, got b = -1
"""

from __future__ import annotations

__all__ = [
    "CruiseSmcError",
    "CruiseSmcWarning",
    "InvalidArgumentError",
    "InvalidInputError",
    "InvalidParameterError",
    "InvalidRowsWarning",
    "MemoryBudgetError",
    "Theorem5Warning",
]


class CruiseSmcError(Exception):
    """Base class of every error cruise_smc raises for a request it refuses."""


class InvalidArgumentError(CruiseSmcError, ValueError):
    """An argument that breaks a rule.

    Attributes
    ----------
    name : str
        The argument as the user wrote it (``b``, ``x0``, ``max_events``, ``--n``, ...).
    rule : str
        The rule it broke, with the offending values.
    """

    #: The word of the message before the argument's name.
    _KIND = "argument"

    def __init__(self, name: str, rule: str) -> None:
        super().__init__(name, rule)
        self.name = name
        self.rule = rule

    def __str__(self) -> str:
        return f"invalid {self._KIND} {self.name}: {self.rule}"


class InvalidParameterError(InvalidArgumentError):
    """A model or controller parameter that breaks a condition of Theorem 5 or is not finite
    (``b``, ``alpha``, ``beta``, ``d``, ``inertia``, ...)."""

    _KIND = "parameter"


class InvalidInputError(InvalidArgumentError):
    """A simulation or request input that is unusable (an initial state, a horizon, a
    tolerance, sample times, a size, an option)."""

    _KIND = "input"


class MemoryBudgetError(InvalidInputError):
    """A request whose worst-case memory is above the memory budget (refused before anything
    is allocated; see :mod:`cruise_smc.memory`).

    Attributes
    ----------
    needed : int
        Bytes the request needs.
    budget : int
        Bytes of the budget.
    """

    def __init__(self, name: str, rule: str, needed: int, budget: int) -> None:
        super().__init__(name, rule)
        self.args = (name, rule, needed, budget)
        self.needed = needed
        self.budget = budget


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

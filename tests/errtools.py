"""The typed-error checks of the tests: :func:`raises_named`, a ``pytest.raises`` that checks
the class of a refusal and the argument it names instead of matching its message, and
:func:`refused` for the tables that mix such errors with others (a ``TypeError``)."""

from __future__ import annotations

import re
from collections.abc import Iterator
from contextlib import AbstractContextManager, contextmanager
from typing import Any

import pytest

import cruise_smc as cs


@contextmanager
def raises_named(
    cls: type[cs.InvalidArgumentError], name: str, *rule: str
) -> Iterator[pytest.ExceptionInfo[cs.InvalidArgumentError]]:
    """Expect an error of exactly the class ``cls`` (not a subclass) naming the argument
    ``name`` (its ``.name``), whose ``.rule`` contains each string of ``rule`` (give those only
    where the wording of the rule is what the test is about). A
    :class:`~cruise_smc.MemoryBudgetError` must also need more than its budget.

    >>> with raises_named(cs.InvalidParameterError, "b", "> 0"):
    ...     cs.Axis(-1.0, 5.0, 1.0)
    """
    with pytest.raises(cls) as info:
        yield info
    err = info.value
    assert type(err) is cls, f"{type(err).__name__} raised, not {cls.__name__}: {err}"
    assert err.name == name, f"the error names {err.name!r}, not {name!r}: {err}"
    missing = [part for part in rule if part not in err.rule]
    assert not missing, f"the rule has no {missing}: {err.rule!r}"
    if isinstance(err, cs.MemoryBudgetError):
        assert err.needed > err.budget > 0, (err.needed, err.budget)


def refused(cls: type[Exception], what: str) -> AbstractContextManager[Any]:
    """For the tables of error cases that mix typed errors with other exceptions. For a
    subclass of :class:`~cruise_smc.InvalidArgumentError`, ``what`` is ``"NAME"`` or
    ``"NAME: WORDS"``: :func:`raises_named` with that name (and those words of the rule). For
    any other class (a ``TypeError`` carries no attributes: its message names the argument),
    ``pytest.raises`` with ``what`` a literal part of the message."""
    if issubclass(cls, cs.InvalidArgumentError):
        name, _, words = what.partition(": ")
        return raises_named(cls, name, *([words] if words else []))
    return pytest.raises(cls, match=re.escape(what))

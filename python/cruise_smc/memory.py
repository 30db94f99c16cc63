"""The memory budget: every batch, grid and sweep checks its worst-case bytes before it starts.

A request above the budget is refused up front with a ``ValueError`` naming the argument that
sets its size, the bytes needed and the budget. The budget is, by priority:

1. the per-call keyword ``memory_budget=`` (bytes as an int, or a size string),
2. the environment variable :data:`ENV` (``CRUISE_SMC_MEMORY_BUDGET``), a size string,
3. 50% of the physical memory (``MemTotal`` of ``/proc/meminfo`` on Linux; 4 GiB where the
   physical memory is unknown).

A size string is bytes (``"1000000"``), a number with a binary suffix ``k``, ``M``, ``G`` or
``T`` (``"512M"``, ``"1.5G"``; ``B`` or ``iB`` may follow), or a percentage of the physical
memory (``"25%"``). The rules live in the Rust core (``smc_core::memory``).

>>> from cruise_smc import memory
>>> memory.budget("1G")
1073741824
"""

from __future__ import annotations

from . import _core
from .errors import InvalidInputError

#: The environment variable that sets the default budget.
ENV = "CRUISE_SMC_MEMORY_BUDGET"
#: Bytes per stored event of an exact run.
EVENT_BYTES: int = _core.EVENT_BYTES
#: Bytes per event of the arrays made of an exact run on first access (``t``, ``e``, ``x``,
#: the codes and the names of ``kind`` and ``mode``); the check of ``max_events`` counts them.
ARRAY_BYTES: int = _core.ARRAY_BYTES
#: Bytes per cell of a robustness map: the counts ``n``, ``k`` (int64) and the ``fraction``,
#: ``low``, ``high`` (float64) of :class:`cruise_smc.montecarlo.RobustnessMap`.
MAP_CELL_BYTES = 5 * 8

MemoryBudget = int | str | None


def _arg(memory_budget: MemoryBudget) -> int | str | None:
    if memory_budget is None or isinstance(memory_budget, str):
        return memory_budget
    if isinstance(memory_budget, bool) or not isinstance(memory_budget, int):
        raise TypeError(
            "memory_budget must be bytes (an int), a size such as '512M', or None, got "
            f"{type(memory_budget).__name__}"
        )
    if memory_budget < 1:
        raise InvalidInputError("memory_budget", f"must be at least 1 byte, got {memory_budget}")
    if memory_budget > 2**64 - 1:
        raise InvalidInputError(
            "memory_budget", f"must be at most 2**64 - 1 bytes, got {memory_budget}"
        )
    return memory_budget


def budget(memory_budget: MemoryBudget = None) -> int:
    """The budget in bytes of a call given ``memory_budget`` (see the module docstring).

    Raises
    ------
    TypeError
        ``memory_budget`` is neither an int, a string nor None.
    ValueError
        A size that cannot be read (in ``memory_budget`` or the environment variable).
    """
    return _core.memory_budget(_arg(memory_budget))


def physical_memory() -> int | None:
    """This machine's physical memory in bytes (``None`` where it is unknown)."""
    return _core.physical_memory()


def check(
    argument: str, what: str, count: int, bytes_per_item: int, memory_budget: MemoryBudget = None
) -> int:
    """Refuse ``count`` items of ``bytes_per_item`` bytes above the budget; return the bytes.

    Raises
    ------
    ValueError
        Above the budget: ``invalid input ARGUMENT: WHAT needs N bytes (...), more than the
        memory budget of M bytes (...)``.
    """
    count = min(count, 2**128 - 1)  # beyond any budget either way; the core counts in u128
    return int(_core.check_memory(argument, what, count, bytes_per_item, _arg(memory_budget)))


def check_map(bins: int, two_d: bool, argument: str = "bins") -> int:
    """Refuse a robustness map of ``bins`` (``bins x bins`` with ``two_d``) cells above the
    budget (naming ``argument``) before its arrays are made; return the bytes needed."""
    shape = f"{bins} x {bins}" if two_d else f"{bins}"
    cells = bins * bins if two_d else bins
    return check(argument, f"a robustness map of {shape} bins", cells, MAP_CELL_BYTES)


def check_events(max_events: int, memory_budget: MemoryBudget = None) -> int:
    """Refuse an exact run whose ``max_events`` events, with the arrays made of them on
    access (:data:`EVENT_BYTES` + :data:`ARRAY_BYTES` per event), cannot fit in the budget
    (naming ``max_events``); return the bytes needed."""
    return int(_core.check_events(max_events, _arg(memory_budget)))

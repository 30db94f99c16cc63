"""The code tables of the core as Python ``IntEnum`` classes.

Every code <-> name table (event kinds, modes, basins, run statuses, observers) is written once,
in the Rust core (the ``ALL`` tables of ``smc_core``), and reaches Python through the binding
(``_core.names()``, ``_core.basin_names()``, ``_core.run_status_names()``, ...); the enums of
the package are built from those lists at import by :func:`code_enum`.
``tests/core/test_tables.py`` checks that they equal the core's tables.
"""

from __future__ import annotations

import enum
from collections.abc import Mapping, Sequence


def member_name(name: str) -> str:
    """The enum member of a core name: upper case, ``+``/``-`` spelled out
    (``"slide+"`` -> ``SLIDE_PLUS``)."""
    return name.upper().replace("+", "_PLUS").replace("-", "_MINUS")


def code_enum(
    cls: str,
    names: Sequence[str],
    module: str,
    doc: str,
    extra: Mapping[str, int] | None = None,
) -> type[enum.IntEnum]:
    """An ``IntEnum`` named ``cls`` whose member ``member_name(names[code])`` has the value
    ``code``, plus the ``extra`` members (marks of the Python side, such as ``NOT_RUN``);
    its docstring is ``doc`` followed by the table."""
    members = [(member_name(n), code) for code, n in enumerate(names)]
    members += list((extra or {}).items())
    made = enum.IntEnum(cls, members, module=module)  # type: ignore[misc]
    table = ", ".join(
        f"{m.name} = {m.value}" + (f" ({names[m.value]})" if m.value < len(names) else "")
        for m in made
    )
    made.__doc__ = f"{doc} Members (from the core's table): {table}."
    return made

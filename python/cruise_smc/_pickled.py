"""The arrays of a pickled run as raw bytes: the pickle of a run object carries each array as
its shape and its bytes, and the load rebuilds it with the dtype the loader expects, so no
numpy type or array state from the stream is ever restored (a damaged stream cannot make
numpy build a broken dtype), and a part of the wrong size or kind is refused, named."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from .errors import InvalidInputError

F8, U1, I1, I8 = (np.dtype(t) for t in ("<f8", "u1", "i1", "<i8"))


def pack(args: tuple[Any, ...]) -> tuple[Any, ...]:
    """``args`` with each array replaced by ``(shape, bytes)`` (C order)."""
    return tuple(
        (a.shape, np.ascontiguousarray(a).tobytes()) if isinstance(a, np.ndarray) else a
        for a in args
    )


def unpack(
    what: str, args: Any, layout: tuple[tuple[str, np.dtype[Any] | None], ...]
) -> tuple[Any, ...]:
    """The inverse of :func:`pack` for the parts named in ``layout``: each part with a dtype
    (or ``None`` there, an absent optional array) becomes a read-only array of that dtype.

    Raises
    ------
    InvalidInputError
        ``args`` is not a tuple of the layout's length, or an array part is not a shape of
        non-negative integers and bytes of that many values (named ``what.part``).
    """
    if type(args) is not tuple or len(args) != len(layout):
        raise InvalidInputError(what, f"must be a tuple of its {len(layout)} parts")
    out = []
    for (name, dtype), part in zip(layout, args, strict=True):
        if dtype is None or part is None:
            out.append(part)
            continue
        shape, data = part if type(part) is tuple and len(part) == 2 else (None, None)
        if not (
            type(shape) is tuple
            and all(type(k) is int and k >= 0 for k in shape)
            and type(data) is bytes
        ):
            raise InvalidInputError(f"{what}.{name}", "must be an array's shape and bytes")
        if math.prod(shape) * dtype.itemsize != len(data):
            raise InvalidInputError(
                f"{what}.{name}",
                f"{len(data)} bytes are not an array of shape {shape} of {dtype.name}",
            )
        out.append(np.frombuffer(data, dtype=dtype).reshape(shape))
    return tuple(out)

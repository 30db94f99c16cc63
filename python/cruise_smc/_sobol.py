"""Seeking a scrambled Sobol sequence (``scipy.stats.qmc.Sobol``) to any index directly."""

from __future__ import annotations

from typing import Any


def sobol_seek(sob: Any, start: int) -> None:
    """Set a fresh scrambled Sobol engine to draw point ``start`` next, in O(bits) (the same
    state as ``sob.fast_forward(start)``, which steps through every point before it): its
    last point, ``start - 1``, is the shift XOR the scrambled direction numbers of the bits
    set in the Gray code ``g = (start - 1) ^ ((start - 1) >> 1)``."""
    g = (start - 1) ^ ((start - 1) >> 1)
    quasi = sob._shift.copy()
    for j in range(g.bit_length()):
        if (g >> j) & 1:
            quasi ^= sob._sv[:, j]
    sob._quasi[:] = quasi
    sob.num_generated = start

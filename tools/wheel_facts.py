"""The two numbers the README states of the wheel: its size, and how long ``import cruise_smc``
takes in a fresh interpreter (the median of 7, each a new process: no module of the package is
loaded before, as in a user's first import of a session).

Usage: ``python tools/wheel_facts.py dist/cruise_smc-....whl``, with the ``python`` of an
environment where that wheel is installed (``tools/test_wheel.sh`` runs it so).
"""

from __future__ import annotations

import statistics
import subprocess
import sys
from pathlib import Path

#: Fresh interpreters timed.
RUNS = 7
_TIMED = "import time; t = time.perf_counter(); import cruise_smc; print(time.perf_counter() - t)"


def import_seconds(runs: int = RUNS) -> list[float]:
    """Seconds of ``import cruise_smc`` in each of ``runs`` fresh interpreters, in order."""
    return [
        float(
            subprocess.run(
                [sys.executable, "-c", _TIMED], capture_output=True, text=True, check=True
            ).stdout
        )
        for _ in range(runs)
    ]


def main(argv: list[str]) -> int:
    if len(argv) != 1:
        print(__doc__, file=sys.stderr)
        return 2
    wheel = Path(argv[0])
    seconds = import_seconds()
    print(f"wheel: {wheel.name}, {wheel.stat().st_size / 1e6:.1f} MB")
    print(
        f"import cruise_smc (fresh interpreter): median {statistics.median(seconds) * 1e3:.0f} ms "
        f"of {RUNS} (first {seconds[0] * 1e3:.0f} ms, range "
        f"{min(seconds) * 1e3:.0f}-{max(seconds) * 1e3:.0f} ms)"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))

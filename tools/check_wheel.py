"""Check a Linux wheel with ``auditwheel show``: it needs no shared library outside the manylinux
policy, and every platform tag in its name is the one auditwheel finds it earns
(``manylinux2014_x86_64`` is the legacy name of ``manylinux_2_17_x86_64``).

Usage: ``python tools/check_wheel.py dist/cruise_smc-....whl`` with ``auditwheel`` on PATH
(``tools/build_wheels.sh`` runs it after the build). Prints the earned tag; exits 1 with the
reasons otherwise.
"""

from __future__ import annotations

import json
import re
import subprocess
import sys
from pathlib import Path
from typing import Any

#: The legacy manylinux names (PEP 600) and the glibc versions they stand for.
LEGACY = {
    "manylinux1": "manylinux_2_5",
    "manylinux2010": "manylinux_2_12",
    "manylinux2014": "manylinux_2_17",
}


def claimed_tags(wheel: Path) -> list[str]:
    """The platform tags of a wheel's file name (``NAME-VER-cp310-abi3-TAG1.TAG2.whl``), with
    the legacy manylinux names written as PEP 600 tags."""
    tags = wheel.name.removesuffix(".whl").split("-")[-1].split(".")
    out = []
    for tag in tags:
        legacy = re.fullmatch(r"(manylinux\d+)_(\w+)", tag)
        out.append(f"{LEGACY[legacy[1]]}_{legacy[2]}" if legacy and legacy[1] in LEGACY else tag)
    return out


def problems(wheel: Path, report: dict[str, Any]) -> list[str]:
    """What is wrong with ``wheel`` given its ``auditwheel show --json`` report (nothing: [])."""
    found = []
    if report.get("pure"):
        found.append("a pure-Python wheel: the compiled core is missing")
    external = report.get("external_libs") or {}
    if external:
        found.append(f"needs external shared libraries: {', '.join(map(str, external))}")
    if report.get("unsupported_isa"):
        found.append("uses instructions beyond the platform's baseline")
    earned = report["overall_tag"]
    wrong = [t for t in claimed_tags(wheel) if t != earned]
    if wrong:
        found.append(f"claims {wrong}, but auditwheel finds it earns {earned}")
    return found


def main(argv: list[str]) -> int:
    if len(argv) != 1:
        print(__doc__, file=sys.stderr)
        return 2
    wheel = Path(argv[0])
    shown = subprocess.run(
        ["auditwheel", "show", "--json", str(wheel)], capture_output=True, text=True, check=False
    )
    if shown.returncode != 0:
        print(f"auditwheel show {wheel.name} failed:\n{shown.stderr}", file=sys.stderr)
        return 1
    report = json.loads(shown.stdout)
    found = problems(wheel, report)
    for problem in found:
        print(f"{wheel.name}: {problem}", file=sys.stderr)
    if not found:
        print(f"{wheel.name}: earns {report['overall_tag']}, no external shared library")
    return 1 if found else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))

"""The benchmark results file, ``benches/results.json``: what every benchmark command writes.

Each benchmark command (``benches/bench_*.py``, ``benches/side_by_side.py`` and
``benches/criterion_results.py``, which runs ``cargo bench`` and reads criterion's estimates)
records its numbers under its own section, with the command, the date and the machine it ran
on. ``benches/tables.py`` turns the file into the tables of ``docs/performance.md`` and
``docs/internals.md``; ``tests/repo/test_bench_tables.py`` fails when those drift from what the file
gives.

A section is replaced whole when its command runs again (criterion entries one by one, so a
filtered ``cargo bench`` updates only what it ran).
"""

from __future__ import annotations

import datetime
import importlib.metadata
import json
import os
import platform
import subprocess
import sys
from pathlib import Path
from typing import Any

RESULTS = Path(__file__).resolve().with_name("results.json")


def _cpu_model() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text(encoding="utf-8").splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def _rustc() -> str:
    try:
        out = subprocess.run(["rustc", "--version"], capture_output=True, text=True, check=True)
    except (OSError, subprocess.CalledProcessError):
        return "unknown"
    return " ".join(out.stdout.split()[:2])


def _version(package: str) -> str | None:
    try:
        return importlib.metadata.version(package)
    except importlib.metadata.PackageNotFoundError:
        return None


def now() -> str:
    """The current UTC time, to the second, ISO 8601."""
    return datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%dT%H:%M:%SZ")


def machine(packages: tuple[str, ...] = ()) -> dict[str, Any]:
    """This machine: cores, CPU model, OS, load, Python, rustc and the versions of ``packages``."""
    load = os.getloadavg() if hasattr(os, "getloadavg") else (float("nan"),) * 3
    versions = {"cruise_smc": _version("cruise_smc")}
    versions.update({p: _version(p) for p in packages})
    return {
        "cores": os.cpu_count(),
        "cpu": _cpu_model(),
        "arch": platform.machine(),
        "os": f"{platform.system()} {platform.release()}",
        "python": platform.python_version(),
        "implementation": sys.implementation.name,
        "rustc": _rustc(),
        "load_average_1min": round(load[0], 2),
        "versions": {k: v for k, v in versions.items() if v is not None},
    }


def load(path: Path = RESULTS) -> dict[str, Any]:
    """The results file as a dict (empty if there is none yet)."""
    if not path.exists():
        return {}
    data: dict[str, Any] = json.loads(path.read_text(encoding="utf-8"))
    return data


def save(results: dict[str, Any], path: Path = RESULTS) -> None:
    """Write ``results`` (sorted keys, one value a line where short), newline-terminated."""
    path.write_text(json.dumps(results, indent=1, sort_keys=True) + "\n", encoding="utf-8")


def record(
    section: str,
    command: str,
    data: dict[str, Any],
    packages: tuple[str, ...] = (),
    path: Path = RESULTS,
) -> None:
    """Replace ``section`` of the results file with ``data``, the command, date and machine."""
    results = load(path)
    results[section] = {
        "command": command,
        "date": now(),
        "machine": machine(packages),
        "data": data,
    }
    save(results, path)
    print(f"recorded section {section!r} in {path}", file=sys.stderr)

"""Run the criterion benchmarks and record their estimates in ``benches/results.json``.

    python benches/criterion_results.py [CARGO BENCH ARGUMENTS ...]
    python benches/criterion_results.py --bench engine -- torsional
    python benches/criterion_results.py --collect-only

Runs ``cargo bench -p smc_benches`` with the given arguments (from the repository root), then
reads criterion's ``new/estimates.json`` and ``new/benchmark.json`` of every benchmark that
this run wrote (files older than the run are left out, so a filtered run updates only what it
ran) and stores, per benchmark id (``group/function``), the median and mean time per
iteration in ns with criterion's 95% confidence interval of the median, the throughput
elements per iteration, and the date. ``--collect-only`` records whatever criterion has on
disk without running anything (each entry dated by its file).
"""

from __future__ import annotations

import datetime
import json
import os
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parent))
import results

ROOT = Path(__file__).resolve().parents[1]


def target_dir() -> Path:
    env = os.environ.get("CARGO_TARGET_DIR")
    return Path(env) if env else ROOT / "target"


def collect(since: float) -> dict[str, dict[str, Any]]:
    """Criterion's estimates written at or after ``since`` (seconds since the epoch)."""
    out: dict[str, dict[str, Any]] = {}
    for est in sorted((target_dir() / "criterion").glob("**/new/estimates.json")):
        mtime = est.stat().st_mtime
        if mtime < since:
            continue
        meta = json.loads(est.with_name("benchmark.json").read_text(encoding="utf-8"))
        e = json.loads(est.read_text(encoding="utf-8"))
        ci = e["median"]["confidence_interval"]
        throughput = meta.get("throughput") or {}
        out[meta["full_id"]] = {
            "median_ns": e["median"]["point_estimate"],
            "median_ci_ns": [ci["lower_bound"], ci["upper_bound"]],
            "mean_ns": e["mean"]["point_estimate"],
            "elements": throughput.get("Elements"),
            "date": datetime.datetime.fromtimestamp(mtime, datetime.timezone.utc).strftime(
                "%Y-%m-%dT%H:%M:%SZ"
            ),
        }
    return out


def main(argv: list[str]) -> int:
    collect_only = "--collect-only" in argv
    args = [a for a in argv if a != "--collect-only"]
    since = 0.0
    if not collect_only:
        since = time.time() - 1.0
        cmd = ["cargo", "bench", "-p", "smc_benches", *args]
        print("running", " ".join(cmd), file=sys.stderr, flush=True)
        subprocess.run(cmd, cwd=ROOT, check=True)
    found = collect(since)
    if not found:
        print("no criterion estimates found", file=sys.stderr)
        return 1
    all_results = results.load()
    section = all_results.get("criterion", {"data": {}})
    section["data"].update(found)
    section["command"] = "python benches/criterion_results.py [cargo bench arguments]"
    section["date"] = results.now()
    section["machine"] = results.machine()
    all_results["criterion"] = section
    results.save(all_results)
    for name in sorted(found):
        print(f"{name}: median {found[name]['median_ns']:.6g} ns", file=sys.stderr)
    print(f"recorded {len(found)} criterion estimates in {results.RESULTS}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))

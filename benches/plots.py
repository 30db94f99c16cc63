"""The docs' scaling figure, drawn from section ``scaling`` of ``benches/results.json``.

    python benches/plots.py [--out docs/figures/scaling.png]

Three panels: cost of one exact run against the horizon (and its events, which grow like
``exp(b t/3)``), against the settling tolerance, and the throughput of batches (``cs.classify``
and a Monte Carlo to settling) against the sample count on 1 and 2 threads. The figure is a
function of the results file only (``python benches/bench_scaling.py`` writes the section).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt

ROOT = Path(__file__).resolve().parents[1]


def run_panel(
    ax: Any,
    rows: list[dict[str, float]],
    key: str,
    xlabel: str,
    ylabel: str,
    title: str,
    *,
    log_x: bool,
) -> None:
    """Time per run (left axis) and events per run (right axis) against ``key``."""
    x = [r[key] for r in rows]
    ax.plot(x, [r["seconds"] * 1e6 for r in rows], "o-", label="time per run")
    ax2 = ax.twinx()
    ax2.plot(x, [r["events"] for r in rows], "s--", color="tab:orange", label="events")
    for a in (ax, ax2):
        a.set_yscale("log")
        if log_x:
            a.set_xscale("log")
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax2.set_ylabel("events per run (count)")
    ax.set_title(title)
    lines = ax.get_lines() + ax2.get_lines()
    ax.legend(lines, [ln.get_label() for ln in lines], loc="upper left")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n", 1)[0])
    ap.add_argument("--results", type=Path, default=ROOT / "benches" / "results.json")
    ap.add_argument("--out", type=Path, default=ROOT / "docs" / "figures" / "scaling.png")
    args = ap.parse_args(argv)
    sec = json.loads(args.results.read_text(encoding="utf-8"))["scaling"]
    data = sec["data"]
    fig, axes = plt.subplots(1, 3, figsize=(13.5, 4.0), layout="constrained")

    run_panel(
        axes[0],
        data["horizon"],
        "t_end",
        "horizon t_end (s)",
        "time per cs.simulate call (µs)",
        "Example 9 from (0.5, 1.5): horizon",
        log_x=False,
    )
    run_panel(
        axes[1],
        data["tolerance"],
        "settle_tol",
        "settle_tol (position units, rad)",
        "time to certified settling (µs)",
        "Example 9 from (0.5, 1.5): settling tolerance",
        log_x=True,
    )
    axes[1].invert_xaxis()

    ax = axes[2]
    b = data["batches"]
    for threads, style in ((1, "-"), (2, "--")):
        rows = [r for r in b if r["threads"] == threads]
        n = [r["n"] for r in rows]
        ax.loglog(
            n,
            [r["n"] / r["classify_s"] for r in rows],
            "o" + style,
            color="tab:blue",
            label=f"cs.classify, {threads} thread(s)",
        )
        ax.loglog(
            n,
            [r["n"] / r["monte_carlo_s"] for r in rows],
            "s" + style,
            color="tab:green",
            label=f"Monte Carlo to settling, {threads} thread(s)",
        )
    ax.set_xlabel("samples per call (count)")
    ax.set_ylabel("throughput (samples/s)")
    ax.set_title("batches from [-3, 3]² (MC: ±20 % b, alpha)")
    ax.legend(fontsize="small")

    m = sec["machine"]
    fig.suptitle(
        f"benches/bench_scaling.py, {sec['date']}: {m['cores']} cores, {m['cpu']}, "
        f"Python {m['python']}",
        fontsize="small",
    )
    args.out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(args.out, dpi=110)
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

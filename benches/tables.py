"""The benchmark tables of the docs (``docs/performance.md``, ``docs/internals.md``), generated
from ``results.json``.

    python benches/tables.py            # print every table
    python benches/tables.py --write    # rewrite the marked regions of the docs pages
    python benches/tables.py --check    # exit 1 if a marked region differs from its table

A marked region is ``<!-- bench:NAME -->`` ... ``<!-- /bench:NAME -->``; its content is
replaced by the table ``NAME`` (see ``TABLES``), rendered from the sections of
``benches/results.json`` that the benchmark commands write (``benches/results.py``). A region
whose table needs a section or a criterion benchmark the file does not have is an error, not a
blank. Only the pages of ``FILES`` have regions (the README has none: it links to
``docs/performance.md``). ``tests/repo/test_bench_tables.py`` runs the check.
"""

from __future__ import annotations

import argparse
import json
import math
import re
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "benches" / "results.json"
FILES = (ROOT / "docs" / "performance.md", ROOT / "docs" / "internals.md")
REGION = re.compile(r"(<!-- bench:([a-z_]+) -->\n)(.*?)(<!-- /bench:\2 -->)", re.DOTALL)

Results = dict[str, Any]


class MissingResultError(KeyError):
    """A table needs a number that the results file does not have."""


# ----------------------------------------------------------------------------------------------
# number formatting
# ----------------------------------------------------------------------------------------------
def sig(v: float, digits: int = 3) -> str:
    """``v`` to ``digits`` significant digits, without an exponent for 1e-3 <= |v| < 1e6."""
    if v == 0 or not math.isfinite(v):
        return str(v)
    if 1e-3 <= abs(v) < 1e6:
        decimals = max(digits - 1 - math.floor(math.log10(abs(v))), 0)
        return f"{v:,.{decimals}f}"
    return f"{v:.{digits - 1}e}"


def dur(seconds: float) -> str:
    """A duration with the unit that keeps it readable (ns, µs, ms, s)."""
    if not math.isfinite(seconds):
        return "-"
    for scale, unit in ((1.0, "s"), (1e-3, "ms"), (1e-6, "µs")):
        if seconds >= scale:
            return f"{sig(seconds / scale)} {unit}"
    return f"{sig(seconds / 1e-9)} ns"


def rate(per_second: float, unit: str = "/s") -> str:
    """A rate in k or M units."""
    for scale, prefix in ((1e9, "G"), (1e6, "M"), (1e3, "k")):
        if per_second >= scale:
            return f"{sig(per_second / scale)} {prefix}{unit}"
    return f"{sig(per_second)} {unit}"


def ratio(r: float) -> str:
    """A ratio as ``12x`` / ``3,150x`` / ``1.2e+06x``."""
    if not math.isfinite(r):
        return "-"
    if r >= 1e5:
        return f"{r:.2g}x".replace("e+0", "e").replace("e+", "e")
    if r >= 100:
        return f"{r:,.0f}x"
    return f"{sig(r)}x"


def err(e: float | None) -> str:
    return "-" if e is None else f"{e:.1e}"


def markdown(headers: list[str], rows: list[list[str]], align: str = "") -> str:
    """A Markdown table; ``align`` has one character per column, ``r`` for right-aligned."""
    rule = ["---:" if a == "r" else "---" for a in align.ljust(len(headers), "l")]
    lines = ["| " + " | ".join(headers) + " |", "|" + "|".join(rule) + "|"]
    lines += ["| " + " | ".join(r) + " |" for r in rows]
    return "\n".join(lines) + "\n"


# ----------------------------------------------------------------------------------------------
# access to the results
# ----------------------------------------------------------------------------------------------
def section(res: Results, name: str) -> dict[str, Any]:
    if name not in res:
        raise MissingResultError(
            f"results.json has no section {name!r} (run its benchmark command)"
        )
    sec: dict[str, Any] = res[name]
    return sec


def crit(res: Results, bench_id: str) -> dict[str, Any]:
    """One criterion entry: median/mean ns per iteration, elements per iteration."""
    data = section(res, "criterion")["data"]
    if bench_id not in data:
        raise MissingResultError(
            f"results.json has no criterion benchmark {bench_id!r} "
            "(python benches/criterion_results.py)"
        )
    entry: dict[str, Any] = data[bench_id]
    return entry


def crit_s(res: Results, bench_id: str) -> float:
    """Criterion's median seconds per iteration."""
    return float(crit(res, bench_id)["median_ns"]) * 1e-9


def per_element(res: Results, bench_id: str) -> float:
    """Criterion's median seconds per throughput element."""
    entry = crit(res, bench_id)
    return float(entry["median_ns"]) * 1e-9 / float(entry["elements"])


def crit_ci(res: Results, bench_id: str) -> str:
    lo, hi = crit(res, bench_id)["median_ci_ns"]
    return f"[{dur(lo * 1e-9)}, {dur(hi * 1e-9)}]"


# ----------------------------------------------------------------------------------------------
# the tables
# ----------------------------------------------------------------------------------------------
def machine_text(m: dict[str, Any]) -> str:
    return (
        f"{m['cores']} cores, {m['cpu']} ({m['arch']}), {m['os']}, {m['rustc']}, "
        f"Python {m['python']}, load average {m['load_average_1min']} when written"
    )


def table_machine(res: Results) -> str:
    """Where and when each section of the results file was measured."""
    rows = []
    for name in sorted(res):
        sec = res[name]
        rows.append([f"`{sec['command']}`", sec["date"], machine_text(sec["machine"])])
    return markdown(["command", "date (UTC)", "machine"], rows)


def _engine_rows(res: Results) -> list[list[str]]:
    tor = "torsional_trajectory/76_events_no_alloc"
    col = "torsional_trajectory/76_events_collected"
    osc = "oscillation/10k_switches_from_0_1e-3"
    b1, b2 = "batch_1e6/classify_1_threads", "batch_1e6/classify_2_threads"
    mc_u = "monte_carlo_1e6/uncertain_b_alpha_settle_1e-2_all_cores"
    mc_s = "monte_carlo_1e6/uncertain_starts_settle_1e-2_all_cores"
    ro = section(res, "run_objects")["data"]
    bb = {r["threads"]: r for r in section(res, "batch")["data"]["rows"]}
    cargo = "`cargo bench -p smc_benches"
    return [
        [
            "torsional trajectory of Example 9, 76 events, `Stepper` (no allocation)",
            f"{cargo} -- torsional`",
            f"{dur(crit_s(res, tor))} {crit_ci(res, tor)} "
            f"({rate(1 / per_element(res, tor), ' events/s')})",
        ],
        [
            "the same, collected into a `Trajectory` (`Trajectory::simulate`)",
            f"{cargo} -- torsional`",
            f"{dur(crit_s(res, col))} {crit_ci(res, col)}",
        ],
        [
            "`cs.simulate` per call, Example 9 (76 events); the private binding alone; "
            "against the Rust `Trajectory::simulate`",
            "`python benches/bench_run_objects.py`",
            f"{dur(ro['simulate_s'])}; {dur(ro['core_s'])}; "
            f"{ratio(ro['simulate_s'] / crit_s(res, col))}",
        ],
        [
            f"`Trajectory.sample(0.5)` on a {ro['n_short']}-event run vs a "
            f"{ro['n_long']:,}-event run (the run is held by the core: O(log n))",
            "`python benches/bench_run_objects.py`",
            f"{dur(ro['sample_short_s'])} vs {dur(ro['sample_long_s'])} "
            f"({ratio(ro['sample_long_s'] / ro['sample_short_s'])})",
        ],
        [
            "oscillation return map, 10 000 switches from `(0, 1e-3)`",
            f"{cargo} -- oscillation`",
            f"{dur(per_element(res, osc))}/event",
        ],
        [
            "basin classification by exact simulation, one core, 100x100 grid",
            f"{cargo} -- classify/`",
            rate(1 / per_element(res, "classify/10k_grid_one_core")),
        ],
        [
            "1e6-sample classification batch, 1 thread / 2 threads",
            f"{cargo} -- batch_1e6`",
            f"{dur(crit_s(res, b1))} / {dur(crit_s(res, b2))} "
            f"({ratio(crit_s(res, b1) / crit_s(res, b2))} on 2 threads)",
        ],
        [
            "1e6-sample Monte Carlo to settling (tol 1e-2) or 10 s, ±20% on b and alpha, all cores",
            f"{cargo} -- monte_carlo`",
            f"{dur(crit_s(res, mc_u))} ({rate(1 / per_element(res, mc_u), ' samples/s')})",
        ],
        [
            "same, uncertain starts only: shared parameters, the future from the corners "
            "`(0, -+beta)` computed once",
            f"{cargo} -- monte_carlo`",
            f"{dur(crit_s(res, mc_s))} ({rate(1 / per_element(res, mc_s), ' samples/s')})",
        ],
        [
            "Python `cs.classify` vs the Rust batch path (`run_batch`), same 1e6 flat "
            "per-sample starts, 1 thread / 2 threads",
            "`python benches/bench_batch.py`",
            " / ".join(
                f"{dur(bb[t]['python_s'])} vs {dur(bb[t]['rust_s'])} "
                f"({sig(bb[t]['python_s'] / bb[t]['rust_s'])})"
                for t in sorted(bb)
            ),
        ],
    ]


def _robot_digital_rows(res: Results) -> list[list[str]]:
    cargo = "`cargo bench -p smc_benches"
    rp = "robot_example8/perfect_nominal_rtol_1e-10"
    rm = "robot_example8/mismatched_nominal_rtol_1e-10"
    rg, rx = "robot_vs_exact/general_dop853_rtol_1e-10", "robot_vs_exact/exact_3_axes"
    dig = [
        f"digital_example10/{n}"
        for n in ("observer_16000_counts", "with_coulomb_0.2", "with_backlash_0.01")
    ]
    d1, d2 = "digital_example10/batch_1e4_1_threads", "digital_example10/batch_1e4_2_threads"
    return [
        [
            f"Example 8 Cartesian robot, [0, 10] s, general DOP853 integrator at rtol 1e-10, "
            f"perfect nominal ({crit(res, rp)['elements']} axis events) / mismatched nominal "
            f"(masses x(0.9, 1.1, 1.05), g = 9.7; {crit(res, rm)['elements']} events)",
            f"{cargo} --bench robot -- robot_example8`",
            f"{dur(crit_s(res, rp))} / {dur(crit_s(res, rm))} per run "
            f"({rate(1 / per_element(res, rp), ' events/s')} / "
            f"{rate(1 / per_element(res, rm), ' events/s')})",
        ],
        [
            "same per-axis problem, general integrator vs the exact engine (three "
            "`Trajectory::simulate` calls) in one group",
            f"{cargo} --bench robot -- robot_vs_exact`",
            f"{dur(crit_s(res, rg))} vs {dur(crit_s(res, rx))} "
            f"({ratio(crit_s(res, rg) / crit_s(res, rx))})",
        ],
        [
            f"Example 10 digital loop (4.42 ms, 16000 counts, discrete observer, [0, 5] s, "
            f"{crit(res, dig[0])['elements']} samples): plain / Coulomb Fc = 0.2 / backlash "
            "delta = 0.01",
            f"{cargo} --bench digital`",
            " / ".join(dur(crit_s(res, d)) for d in dig)
            + " per run ("
            + " / ".join(sig(per_element(res, d) * 1e9) for d in dig)
            + " ns per sample)",
        ],
        [
            "digital batch, 1e4 Example 10 runs from a 100x100 grid of starts, metrics "
            "streamed, 1 thread / 2 threads",
            f"{cargo} --bench digital -- batch`",
            f"{dur(crit_s(res, d1))} / {dur(crit_s(res, d2))} "
            f"({ratio(crit_s(res, d1) / crit_s(res, d2))} on 2 threads)",
        ],
    ]


def table_engine(res: Results) -> str:
    """The engine's own numbers: criterion and the Python-side benches."""
    rows = _engine_rows(res) + _robot_digital_rows(res)
    return markdown(["what", "command", "result (criterion: median [95% CI])"], rows)


def table_engine_targets(res: Results) -> str:
    """PASS/FAIL of the engine's speed targets on the criterion numbers,
    with the load the criterion section was written at (the machine is shared)."""
    tor = crit_s(res, "torsional_trajectory/76_events_no_alloc")
    osc = per_element(res, "oscillation/10k_switches_from_0_1e-3")
    mc = 1 / per_element(res, "monte_carlo_1e6/uncertain_b_alpha_settle_1e-2_all_cores")
    sec = section(res, "criterion")
    load = sec["machine"].get("load_average_1min", float("nan"))
    cores = sec["machine"].get("cores", "?")
    targets = [
        (f"torsional trajectory (`Stepper`, 76 events) <= 6 µs: {dur(tor)}", tor <= 6e-6),
        (f"oscillation return map <= 60 ns/event: {dur(osc)}/event", osc <= 60e-9),
        (
            "Monte Carlo to settling (tol 1e-2), ±20% on b and alpha, 1e6 samples, all cores "
            f">= 2e6 samples/s: {rate(mc, ' samples/s')}",
            mc >= 2e6,
        ),
    ]
    lines = [f"- {'PASS' if ok else 'FAIL'}: {text}" for text, ok in targets]
    lines.append(
        f"- criterion section written at load average {load} on {cores} shared cores "
        "(medians include the time other processes held the cores)"
    )
    return "\n".join(lines) + "\n"


def table_trajectory(res: Results) -> str:
    """Side by side, A: one torsional trajectory, every method."""
    data = section(res, "side_by_side")["data"]
    base = data["engine_s"]
    rows = []
    for r in data["trajectory"]:
        ok = r["seconds"] is not None
        rows.append(
            [
                r["method"],
                dur(r["seconds"]) if ok else "-",
                r["events"],
                err(r["event_err"]),
                err(r["final_err"]),
                ratio(r["seconds"] / base) if ok else "-",
                r["note"],
            ]
        )
    headers = ["method", "time/trajectory", "events", "event error", "final error", "vs cs"]
    return markdown([*headers, "notes"], rows)


def table_peers(res: Results) -> str:
    """Side by side, C: the event-locating peers (NOSNOC, PathSim, CVODE, the DOP853 path)."""
    data = section(res, "side_by_side")["data"]
    if "peers" not in data:
        raise MissingResultError(
            "results.json's side_by_side section has no peers (python benches/side_by_side.py)"
        )
    rows = []
    for r in data["peers"]:
        ok = r["seconds"] is not None
        rows.append(
            [
                r["method"],
                f"[0, {r['t_end']:g}]",
                dur(r["seconds"]) if ok else "-",
                r["events"],
                err(r["event_err"]),
                err(r["final_err"]),
                ratio(r["seconds"] / r["base"]) if ok and r["base"] else "-",
                r["failures"],
                r["note"],
            ]
        )
    headers = ["method", "horizon", "time/trajectory", "events", "event error", "final error"]
    return markdown([*headers, "vs cs (same horizon)", "failures", "notes"], rows)


def table_classify(res: Results) -> str:
    """Side by side, B: basin classification on grids of [-3, 3]^2."""
    data = section(res, "side_by_side")["data"]
    rows = []
    for r in data["classify"]:
        ok = r["seconds"] is not None
        n = r["grid"] ** 2
        rows.append(
            [
                r["method"],
                f"{r['grid']}²",
                f"{sig(r['seconds'] / n * 1e6)}" if ok else "-",
                rate(n / r["seconds"]) if ok else "-",
                str(r["mismatches"]) if r["mismatches"] >= 0 else "-",
                ratio(r["seconds"] / r["base"]) if ok and r["base"] else "-",
                r["note"],
            ]
        )
    headers = ["method", "grid", "µs/sample", "samples/s", "mismatches", "vs `cs.classify`"]
    return markdown([*headers, "notes"], rows)


def table_side_by_side_summary(res: Results) -> str:
    """The ratios and targets of the side-by-side run, with its versions."""
    sec = section(res, "side_by_side")
    data = sec["data"]
    v = sec["machine"]["versions"]
    names = ", ".join(f"{k} {v[k]}" for k in sorted(v))
    lines = [f"Versions: Python {sec['machine']['python']}, {names}."]
    lines += [f"- {'PASS' if ok else 'FAIL'}: {text}" for text, ok in data["targets"]]
    lines += [f"- {text}" for text in data["summary"]]
    return "\n".join(lines) + "\n"


def table_interrupt(res: Results) -> str:
    """Time from SIGINT to return, per guarded entry point."""
    data = section(res, "interrupt")["data"]
    rows = [
        [r["label"], sig(r["median_ms"], 2), sig(r["max_ms"], 2), str(r["runs"])]
        for r in data["rows"]
    ]
    return markdown(["entry point", "median (ms)", "max (ms)", "runs"], rows, "lrrr")


def table_scaling(res: Results) -> str:
    """The numbers behind the scaling figure."""
    data = section(res, "scaling")["data"]

    def runs(rows: list[dict[str, Any]], head: str, key: str, fmt: Callable[[float], str]) -> str:
        body = [
            [fmt(r[key]), f"{r['events']:,}", dur(r["seconds"]), dur(r["seconds"] / r["events"])]
            for r in rows
        ]
        return markdown([head, "events", "time per run", "per event"], body, "rrrr")

    h = runs(data["horizon"], "horizon t_end (s)", "t_end", sig)
    t = runs(data["tolerance"], "settle_tol", "settle_tol", lambda v: f"{v:.0e}")
    b = markdown(
        ["samples", "threads", "`cs.classify`", "Monte Carlo to settling"],
        [
            [
                f"{r['n']:,}",
                str(r["threads"]),
                rate(r["n"] / r["classify_s"], " samples/s"),
                rate(r["n"] / r["monte_carlo_s"], " samples/s"),
            ]
            for r in data["batches"]
        ],
        "rrrr",
    )
    return h + "\n" + t + "\n" + b


def table_design(res: Results) -> str:
    """Time of the design calls on the tutorial problems (``benches/bench_design.py``)."""
    sec = section(res, "design")
    rows = [
        [r["label"], sig(1e3 * r["best_s"]), sig(1e3 * r["median_s"])] for r in sec["data"]["rows"]
    ]
    return markdown(["call", "best (ms)", "median (ms)"], rows, "lrr") + (
        f"\n`{sec['command']}`, {sec['data']['rows'][0]['repeats']} repeats; load average "
        f"{sec['machine']['load_average_1min']} when written.\n"
    )


def table_design_coverage(res: Results) -> str:
    """How often identify's 95% intervals cover the truth on seeded Example 10 logs."""
    sec = section(res, "design_coverage")
    data = sec["data"]
    n = data["logs"]
    names = ("b", "alpha", "d")
    labels = {"input": "input logged", "digital": "positions only, sampled loop (`digital`)"}
    rows = [
        [labels[m]] + [f"{data['hits'][m][k]} / {n}" for k in names] for m in ("input", "digital")
    ]
    worst = data["digital_max_rel_error"]
    return markdown(["fit", "b covered", "alpha covered", "d covered"], rows, "lrrr") + (
        f"\n`{sec['command']}`: {n} logs with {sig(data['noise_counts'], 2)} count of noise, "
        f"{round(100 * data['level'])}% intervals; largest relative error of the digital fit: "
        + ", ".join(f"{k} {100 * worst[k]:.2g}%" for k in names)
        + f"; {sig(data['digital_mean_seconds'], 2)} s per digital fit on average.\n"
    )


TABLES: dict[str, Callable[[Results], str]] = {
    "machine": table_machine,
    "engine": table_engine,
    "engine_targets": table_engine_targets,
    "trajectory": table_trajectory,
    "peers": table_peers,
    "classify": table_classify,
    "side_by_side_summary": table_side_by_side_summary,
    "interrupt": table_interrupt,
    "scaling": table_scaling,
    "design": table_design,
    "design_coverage": table_design_coverage,
}


# ----------------------------------------------------------------------------------------------
# the marked regions
# ----------------------------------------------------------------------------------------------
def regenerate(text: str, res: Results) -> str:
    """``text`` with every marked region replaced by its table."""

    def sub(m: re.Match[str]) -> str:
        name = m.group(2)
        if name not in TABLES:
            raise KeyError(f"unknown bench region {name!r} (known: {', '.join(TABLES)})")
        # A blank line ends the table before the closing marker (Markdown and MyST alike).
        return m.group(1) + TABLES[name](res) + "\n" + m.group(4)

    return REGION.sub(sub, text)


def regions(text: str) -> list[str]:
    return [m.group(2) for m in REGION.finditer(text)]


def load(path: Path = RESULTS) -> Results:
    data: Results = json.loads(path.read_text(encoding="utf-8"))
    return data


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n", 1)[0])
    mode = ap.add_mutually_exclusive_group()
    mode.add_argument("--write", action="store_true", help="rewrite the marked regions")
    mode.add_argument("--check", action="store_true", help="fail if a region is out of date")
    ap.add_argument("--results", type=Path, default=RESULTS)
    args = ap.parse_args(argv)
    res = load(args.results)
    if not (args.write or args.check):
        for name, fn in TABLES.items():
            print(f"<!-- bench:{name} -->\n{fn(res)}\n<!-- /bench:{name} -->\n")
        return 0
    stale = []
    for path in FILES:
        text = path.read_text(encoding="utf-8")
        new = regenerate(text, res)
        if new != text:
            stale.append(path)
            if args.write:
                path.write_text(new, encoding="utf-8")
    verb = "rewrote" if args.write else "out of date:"
    for path in stale:
        print(f"{verb} {path.relative_to(ROOT)}", file=sys.stderr)
    return 1 if stale and args.check else 0


if __name__ == "__main__":
    raise SystemExit(main())

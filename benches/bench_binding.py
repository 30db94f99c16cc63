"""The binding's cost: each entry point through Python against its Rust comparator, one process.

    python benches/bench_binding.py [--rounds N] [--markdown] [--breakdown]

For each entry point it times the Python call and the Rust call a Rust program makes for the
same work, in alternating short rounds in this process (the machine may be shared: the best
round of each is kept, and the ratio of the two bests is printed, with the load average).
The Rust comparators are hidden functions of the binding, ``cruise_smc._core._time_*``: each
loops one ``smc_core`` call with the GIL released and returns the seconds per call, so both
sides run in the same build, process and moment:

- ``cs.simulate`` of Example 9 (x0 = (0.5, 1.5), t_end = 5 s, 76 events, default options)
  against ``_time_simulate``: ``smc_core::Trajectory::simulate`` with the axis and options
  made once, what criterion's ``torsional_trajectory/76_events_collected`` times (target:
  within 1.2x); and with ``max_events=1`` (target: under 1 us through Python);
- ``cs.run_batch`` of 1,000 starts to t_end = 5 s against ``_time_run_batch``
  (``BatchOutputs::new`` and ``smc_core::batch::run_into``), and ``cs.classify`` of 1,000
  starts against ``_time_classify`` (the labels and ``smc_core::strided::classify_into``),
  each on one thread and on the default pool (target: within 1.5x).

With ``--breakdown`` it also times the steps of each Python call (the binding without the
``Trajectory`` and the argument conversion, the input preparation of ``batch.py``) on their
own. ``--comparators PATH`` takes the comparators from the ``_core`` extension at ``PATH``
(loaded on its own): that times another version of the package, e.g. one from before the
comparators existed (``PYTHONPATH=../old/python``), against this build's Rust calls.
"""

from __future__ import annotations

import argparse
import importlib.util
import os
import timeit
from collections.abc import Callable
from functools import partial
from typing import Any

import numpy as np

import cruise_smc as cs
from cruise_smc import _core, batch

#: The module the Rust comparators come from (``--comparators`` replaces it).
rust_calls: Any = _core

X0 = (0.5, 1.5)
T_END = 5.0
N_POINTS = 1_000


def best_python(stmt: str, names: dict[str, Any], number: int) -> float:
    """Seconds per call of ``stmt`` (no wrapping function call) over ``number`` calls."""
    return timeit.Timer(stmt, globals=names).timeit(number) / number


def compare(
    rounds: int,
    python: Callable[[], float],
    rust: Callable[[], float],
) -> tuple[float, float]:
    """Best seconds per call of each side over ``rounds`` alternating rounds."""
    py, rs = np.inf, np.inf
    for _ in range(rounds):
        rs = min(rs, rust())
        py = min(py, python())
    return py, rs


def entries(axis: cs.Axis) -> list[tuple[str, str, str, dict[str, Any], Any, int, float]]:
    """``(name, Rust comparator, Python statement, its names, Rust call, number, target)``."""
    params = axis.params
    rng = np.random.default_rng(0)
    x1 = rng.uniform(-2.0, 2.0, N_POINTS)
    x2 = rng.uniform(-2.0, 2.0, N_POINTS)
    names = {"cs": cs, "axis": axis, "x0": X0, "x1": x1, "x2": x2, "t_end": T_END}
    rows: list[tuple[str, str, str, dict[str, Any], Any, int, float]] = [
        (
            "simulate, Example 9 (76 events)",
            "_time_simulate: smc_core::Trajectory::simulate (criterion 76_events_collected)",
            "cs.simulate(axis, x0, t_end)",
            names,
            lambda n: rust_calls._time_simulate(params, X0, T_END, cs.DEFAULT_MAX_EVENTS, n),
            500,
            1.2,
        ),
        (
            "simulate, max_events=1",
            "_time_simulate: smc_core::Trajectory::simulate, max_events = 1",
            "cs.simulate(axis, x0, t_end, max_events=1)",
            names,
            lambda n: rust_calls._time_simulate(params, X0, T_END, 1, n),
            2_000,
            np.nan,
        ),
    ]
    for threads, label in ((1, "1 thread"), (None, "default pool")):
        names_t = {**names, "threads": threads}
        rows.append(
            (
                f"run_batch, {N_POINTS:,} samples to t_end = 5 s, {label}",
                "_time_run_batch: BatchOutputs::new + smc_core::batch::run_into",
                "cs.run_batch(x1, x2, axis, t_end=t_end, threads=threads)",
                names_t,
                lambda n, t=threads: rust_calls._time_run_batch(x1, x2, params, T_END, t, n),
                3,
                1.5,
            )
        )
        rows.append(
            (
                f"classify, {N_POINTS:,} points, {label}",
                "_time_classify: labels + smc_core::strided::classify_into",
                "cs.classify(axis, x1, x2, threads=threads)",
                names_t,
                lambda n, t=threads: rust_calls._time_classify(x1, x2, params, t, n),
                20,
                1.5,
            )
        )
    return rows


def breakdown(axis: cs.Axis, rounds: int) -> list[tuple[str, float]]:
    """Seconds per call of the steps of each Python call, best of ``rounds``."""
    params = axis.params
    rng = np.random.default_rng(0)
    x1 = rng.uniform(-2.0, 2.0, N_POINTS)
    x2 = rng.uniform(-2.0, 2.0, N_POINTS)
    values = {"x1": x1, "x2": x2, "b": params[0], "alpha": params[1], "beta": params[2]}
    values |= {"d": params[3], "target": 0.0}
    shape, cols = batch.strided_inputs(values, out_bytes=1)
    _, flat = batch.prepare_inputs(values, out_bytes=batch.output_bytes())
    names = {
        "cs": cs,
        "_core": _core,
        "batch": batch,
        "axis": axis,
        "x0": X0,
        "p": params,
        "values": values,
        "cols": tuple(cols),
        "shape": list(shape),
        "flat": tuple(flat),
        "out_bytes": batch.output_bytes(),
        "dmax": cs.DEFAULT_MAX_EVENTS,
    }
    steps = [
        ("cs.simulate, Example 9", "cs.simulate(axis, x0, 5.0)", 500),
        (
            "  _core.ExactRun.simulate (no Trajectory, no argument checks)",
            "_core.ExactRun.simulate(*p, 0.5, 1.5, 0.0, 0.0, 5.0, None, dmax)",
            500,
        ),
        ("cs.simulate, max_events=1", "cs.simulate(axis, x0, 5.0, max_events=1)", 2_000),
        (
            "  _core.ExactRun.simulate (no Trajectory, no argument checks)",
            "_core.ExactRun.simulate(*p, 0.5, 1.5, 0.0, 0.0, 5.0, None, 1)",
            2_000,
        ),
        ("cs.classify, 1 thread", "cs.classify(axis, values['x1'], values['x2'], threads=1)", 20),
        ("  batch.strided_inputs", "batch.strided_inputs(values, out_bytes=1)", 200),
        ("  _core.classify", "_core.classify(cols, shape, False, 1)", 20),
        (
            "cs.run_batch, 1 thread",
            "cs.run_batch(values['x1'], values['x2'], axis, t_end=5.0, threads=1)",
            3,
        ),
        ("  batch.prepare_inputs", "batch.prepare_inputs(values, out_bytes=out_bytes)", 200),
        (
            "  _core.run_batch",
            "_core.run_batch(flat, 0, 1000, t_end=5.0, settle_tol=None, stop_at_arrival=False, "
            "max_events=dmax, flag_invalid=False, threads=1)",
            3,
        ),
    ]
    return [
        (label, min(best_python(stmt, names, n) for _ in range(rounds))) for label, stmt, n in steps
    ]


def load_comparators(path: str) -> None:
    """Take the ``_time_*`` comparators from the extension at ``path`` (as a module of its
    own, so that the package under test keeps its own ``_core``)."""
    global rust_calls
    spec = importlib.util.spec_from_file_location("_core", path)
    if spec is None or spec.loader is None:
        raise SystemExit(f"--comparators: cannot load {path}")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    rust_calls = module


def show(seconds: float) -> str:
    return f"{seconds * 1e6:.3f} us" if seconds < 1e-4 else f"{seconds * 1e6:.1f} us"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--rounds", type=int, default=200, help="alternating rounds per entry")
    ap.add_argument("--markdown", action="store_true", help="print Markdown tables")
    ap.add_argument("--breakdown", action="store_true", help="also time the steps of each call")
    ap.add_argument("--comparators", help="the _core extension to take the comparators from")
    args = ap.parse_args()
    if args.comparators:
        load_comparators(args.comparators)
    axis = cs.Axis.from_physical(0.0206, 0.05, 0.1, 1.0)
    assert len(cs.simulate(axis, X0, T_END)) == 76
    load = os.getloadavg()
    rows = []
    for name, comparator, stmt, names, rust, number, target in entries(axis):
        py, rs = compare(
            args.rounds, partial(best_python, stmt, names, number), partial(rust, number)
        )
        ratio = py / rs
        if np.isnan(target):
            verdict = "under 1 us" if py < 1e-6 else f"{py / 1e-6:.2f}x the 1 us target"
        else:
            verdict = "met" if ratio <= target else f"{ratio / target:.2f}x over"
        goal = "Python < 1 us" if np.isnan(target) else f"{target}x"
        rows.append((name, comparator, show(rs), show(py), f"{ratio:.2f}x", goal, verdict))
    load_after = os.getloadavg()
    head = ("entry point", "Rust comparator", "Rust", "Python", "ratio", "target", "")
    print(f"load average before {load[0]:.2f}, after {load_after[0]:.2f} ({os.cpu_count()} cores)")
    if args.markdown:
        print("| " + " | ".join(head) + " |\n|" + "---|" * len(head))
        for r in rows:
            print("| " + " | ".join(r) + " |")
    else:
        for r in rows:
            print(f"{r[0]:<46} {r[2]:>11} {r[3]:>11} {r[4]:>7} (target {r[5]}: {r[6]})")
            print(f"    Rust comparator _core.{r[1]}")
    if args.breakdown:
        steps = breakdown(axis, max(3, args.rounds // 3))
        if args.markdown:
            print("\n| step | time |\n|---|---|")
            for label, secs in steps:
                print(f"| {label.strip()} | {show(secs)} |")
        else:
            print()
            for label, secs in steps:
                print(f"{label:<64} {show(secs):>11}")


if __name__ == "__main__":
    main()

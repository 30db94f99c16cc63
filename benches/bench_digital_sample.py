"""``DigitalTrajectory.sample`` on a short and a long run, and the bytes a run holds per sample.

Run from the repository root after ``pip install .``:

    python benches/bench_digital_sample.py

Two runs of Example 10's setup (torsional axis from (0.5, 1.5), 4.42 ms, 16000 counts, the
discrete observer, seed 0): over 5 s (1132 samples) and over 5000 s (1 131 222 samples, within
the default ``max_samples``). For each it prints the best and median time of one
``tr.sample(0.5)`` call (best of 7 repeats of a loop of calls) and of ``tr.sample(times)`` with
``times`` 1000 instants spread over the run, then the ratio long/short, then the memory: the
bytes per sample of the run the object holds (``tr._run.nbytes``, from the core's struct sizes)
and of the numpy arrays once all are made (``e`` included: the run object keeps it once made).
"""

from __future__ import annotations

import statistics
import timeit

import numpy as np

import cruise_smc.digital as dg

ARRAYS = ("t", "x", "y", "estimate", "u", "relay", "reference", "envelope", "x_end", "e")


def run(t_end: float) -> dg.DigitalTrajectory:
    return dg.simulate(
        dg.torsional_axis(),
        (0.5, 1.5),
        t_end,
        period=dg.ECP_PERIOD,
        observer="discrete",
        counts_per_rev=dg.ECP_COUNTS,
        seed=0,
    )


def per_call(f: object, number: int) -> tuple[float, float]:
    """Best and median seconds per call of ``f`` over 7 repeats of ``number`` calls."""
    times = timeit.repeat(f, number=number, repeat=7)  # type: ignore[arg-type]
    return min(times) / number, statistics.median(times) / number


def main() -> None:
    rows = []
    for t_end in (5.0, 5000.0):
        tr = run(t_end)
        tr.sample(0.5)  # warm: the first call may make nothing more than later ones
        number = 2000 if len(tr) < 10_000 else 20
        one = per_call(lambda tr=tr: tr.sample(0.5), number)
        times = np.linspace(0.0, t_end, 1000)
        many = per_call(lambda tr=tr, times=times: tr.sample(times), max(number // 10, 5))
        held = tr._run.nbytes
        arrays = sum(getattr(tr, k).nbytes for k in ARRAYS)
        rows.append((t_end, len(tr), one, many, held, arrays))

    print(
        f"{'t_end [s]':>10} {'samples':>9} {'sample(0.5) best/median [us]':>30} "
        f"{'sample(1000 t) best/median [us]':>33}"
    )
    for t_end, n, one, many, _, _ in rows:
        print(
            f"{t_end:>10g} {n:>9} {one[0] * 1e6:>14.2f} / {one[1] * 1e6:<13.2f} "
            f"{many[0] * 1e6:>16.1f} / {many[1] * 1e6:<14.1f}"
        )
    (_, n0, one0, many0, _, _), (_, n1, one1, many1, _, _) = rows
    print(
        f"long/short ({n1 / n0:.0f}x the samples): sample(0.5) {one1[0] / one0[0]:.2f}x, "
        f"sample(1000 t) {many1[0] / many0[0]:.2f}x"
    )
    for t_end, n, _, _, held, arrays in rows:
        print(
            f"t_end {t_end:g} s: held run {held / n:.1f} B/sample, numpy arrays once made "
            f"{arrays / n:.1f} B/sample"
        )


if __name__ == "__main__":
    main()

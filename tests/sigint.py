"""Send SIGINT to a long call in a child Python process and see what comes back.

The child prints ``started`` right before the long call and ``returned <time.monotonic()>``
right after it returns or raises (both clocks are the system's monotonic clock, so the
parent's ``time.monotonic()`` at ``os.kill`` and the child's agree), then whatever it wants
to report as one JSON line ``result {...}``. Shared by ``tests/core/test_interrupt.py`` (which
checks what comes back) and ``benches/bench_interrupt.py`` (which prints the times).
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import threading
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

#: Preamble of every child: the report helpers.
PRELUDE = """
import json, sys, time
def started():
    print("started", flush=True)
def returned():
    print("returned", time.monotonic(), flush=True)
def result(**kw):
    print("result " + json.dumps(kw), flush=True)
"""


@dataclass
class Interrupted:
    """What a child did after SIGINT."""

    returncode: int
    #: Seconds from SIGINT to the call's return (None: it never said ``returned``).
    seconds: float | None
    result: dict[str, Any]
    stdout: str
    stderr: str


def interrupt(
    code: str,
    *,
    delay: float = 0.5,
    timeout: float = 120.0,
    cwd: Path | None = None,
    env: dict[str, str] | None = None,
    stop_after_return: bool = False,
    sig: signal.Signals = signal.SIGINT,
) -> Interrupted:
    """Run ``code`` (after :data:`PRELUDE`) in a child, send it ``sig`` (SIGINT unless told)
    ``delay`` s after it says ``started``, and wait (at most ``timeout`` s) for it to exit;
    with ``stop_after_return``, kill it as soon as it says ``returned`` (for timing only)."""
    proc = subprocess.Popen(
        [sys.executable, "-c", PRELUDE + code],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        cwd=cwd,
        env={**os.environ, **(env or {})},
    )
    assert proc.stdout is not None
    lines: list[str] = []
    for line in proc.stdout:
        lines.append(line)
        if line.strip() == "started":
            break
    else:  # the child exited without starting
        out, err = proc.communicate(timeout=timeout)
        raise AssertionError(f"child never started: {''.join(lines)}{out}\n{err}")
    time.sleep(delay)
    sent = time.monotonic()
    proc.send_signal(sig)
    if stop_after_return:
        timer = threading.Timer(timeout, proc.kill)
        timer.start()
        for line in proc.stdout:
            lines.append(line)
            if line.startswith("returned "):
                break
        timer.cancel()
        proc.kill()
    try:
        out, err = proc.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        proc.kill()
        out, err = proc.communicate()
        raise AssertionError(
            f"child still running {timeout} s after SIGINT: {out}\n{err}"
        ) from None
    lines += out.splitlines(keepends=True)
    seconds = None
    res: dict[str, Any] = {}
    for line in lines:
        if line.startswith("returned "):
            seconds = float(line.split()[1]) - sent
        elif line.startswith("result "):
            res = json.loads(line[len("result ") :])
    return Interrupted(proc.returncode, seconds, res, "".join(lines), err)


#: Child programs, one per guarded entry point; each takes many seconds uninterrupted and
#: reports what came back. ``{tmp}`` is replaced by a temporary folder.
AXIS = (
    "import numpy as np\nimport cruise_smc as cs\n"
    "ax = cs.Axis.from_physical(inertia=0.0206, damping=0.05, torque=0.1, cruise_speed=1.0)\n"
)
# Every run of these goes to max_events (no settling test, a far horizon): ~0.1-0.3 s per
# sample with max_events = 10**6, so thousands of samples take minutes.
HEAVY = "t_end=1e6, max_events=10**6"

CASES: dict[str, str] = {
    "run_batch": AXIS
    + f"""
n = 4000
x1 = np.linspace(-2, 2, n)
b = np.full(n, ax.b)  # per-sample parameters: no shared tails, every sample steps
started()
res = cs.run_batch(x1, 0.3, ax, b=b, {HEAVY})
returned()
ran = res.status != cs.RunStatus.NOT_RUN
idx = np.flatnonzero(ran)
again = cs.run_batch(x1[idx], 0.3, ax, b=b[idx], {HEAVY}) if idx.size else None
same = again is None or all(
    np.array_equal(getattr(res, k)[idx].view(np.uint8), getattr(again, k).view(np.uint8))
    for k, _ in res.arrays()
)
nr = ~ran
result(interrupted=res.interrupted, ran=int(ran.sum()), n=n, same=bool(same),
       not_run_nan=bool(np.isnan(res.t_final[nr]).all() and (res.basin[nr] == 255).all()))
""",
    # The same with gradients: rows of samples not run are NaN with no flag set, and the rows
    # that ran are those of the same samples run again.
    "run_batch_gradients": AXIS
    + f"""
n = 4000
x1 = np.linspace(-2, 2, n)
b = np.full(n, ax.b)
started()
res = cs.run_batch(x1, 0.3, ax, b=b, sensitivity=True, {HEAVY})
returned()
ran = res.status != cs.RunStatus.NOT_RUN
idx = np.flatnonzero(ran)
again = cs.run_batch(x1[idx], 0.3, ax, b=b[idx], sensitivity=True, {HEAVY})
nr = ~ran
result(interrupted=res.interrupted, ran=int(ran.sum()), n=n,
       same_gradients=bool(np.array_equal(res.gradients[idx], again.gradients, equal_nan=True)),
       same_flags=bool(np.array_equal(res.gradient_flags[idx], again.gradient_flags)),
       not_run_nan=bool(np.isnan(res.gradients[nr]).all()),
       not_run_flags_zero=bool((res.gradient_flags[nr] == 0).all()))
""",
    "classify": AXIS
    + """
x1 = np.linspace(-3, 3, 5 * 10**7)  # about 2 s on 2 idle cores
started()
try:
    cs.classify(ax, x1, 0.3)
    returned()
    result(raised=None)
except KeyboardInterrupt:
    returned()
    result(raised="KeyboardInterrupt")
""",
    # About a millisecond per start: 1e5 starts would take minutes.
    "parameter_margins": AXIS
    + """
x1 = np.linspace(-3, 3, 10**5)
started()
try:
    cs.parameter_margins(ax, x1, 0.3)
    returned()
    result(raised=None)
except KeyboardInterrupt:
    returned()
    result(raised="KeyboardInterrupt")
""",
    "basin_map": AXIS
    + """
g = np.linspace(-3, 3, 6400)  # 4.1e7 starts, about 2 s on 2 idle cores
started()
try:
    cs.basin_map(ax, g, g)
    returned()
    result(raised=None)
except KeyboardInterrupt:
    returned()
    result(raised="KeyboardInterrupt")
""",
    "classify_analytic": AXIS
    + """
x1 = np.linspace(-3, 3, 5 * 10**7)
started()
try:
    cs.classify_analytic(ax, x1, 0.3)
    returned()
    result(raised=None)
except KeyboardInterrupt:
    returned()
    result(raised="KeyboardInterrupt")
""",
    # One exact run of 3e7 events (~3 s uninterrupted): KeyboardInterrupt, nothing returned.
    "simulate": AXIS
    + """
started()
try:
    tr = cs.simulate(ax, (0.5, 1.5), 1e9, max_events=3 * 10**7)
    returned()
    result(raised=None, events=len(tr))
except KeyboardInterrupt:
    returned()
    result(raised="KeyboardInterrupt")
tr = cs.simulate(ax, (0.5, 1.5), 5.0)  # the process stays usable
result(raised="KeyboardInterrupt", after=len(tr), x0=float(tr.x[0, 0]))
""",
    # Two samples of 3e7 events each: the flag is checked inside a sample, not only between.
    "run_batch_long_samples": AXIS
    + """
started()
res = cs.run_batch([0.5, -0.5], 1.5, ax, t_end=1e9, max_events=3 * 10**7, threads=1)
returned()
result(interrupted=res.interrupted, not_run=int((res.status == cs.RunStatus.NOT_RUN).sum()))
""",
    "monte_carlo": AXIS
    + """
from cruise_smc.montecarlo import Uniform, monte_carlo, relative
spec = {"x1": Uniform(-2, 2), "x2": Uniform(-2, 2), "b": relative(2.427, 0.2),
        "alpha": 4.854, "beta": 1.0}
kw = dict(seed=7, t_end=1e6, max_events=20000, chunk_size=128, progress=False)
n = 3000
started()
part = monte_carlo(spec, n, **kw)
returned()
st = part.outcomes.status
fr = part.basin_fractions()
decided = part.valid & (part.outcomes.basin != 255)
counts_ok = all(p.n == int(decided.sum()) for p in fr.values())
not_run = st == cs.RunStatus.NOT_RUN
resumed = monte_carlo(spec, n, resume=part, **kw)
whole = monte_carlo(spec, n, **kw)
bits = lambda a: np.ascontiguousarray(a).view(np.uint8)
same = all(np.array_equal(bits(a), bits(getattr(whole.outcomes, k)))
           for k, a in resumed.outcomes.arrays())
same &= all(np.array_equal(bits(v), bits(whole.inputs[k])) for k, v in resumed.inputs.items())
result(interrupted=part.outcomes.interrupted, completed=part.n_completed, n=n,
       completed_is_status=bool(np.array_equal(part.completed, ~not_run)),
       inputs_nan=bool(all(np.isnan(v[not_run]).all() for v in part.inputs.values())),
       counts_ok=counts_ok, fraction_n=part.fraction("arrive").n,
       valid=int(part.valid.sum()), resumed_complete=not resumed.outcomes.interrupted,
       same=bool(same))
""",
    "monte_carlo_dask": """
import numpy as np, distributed
from cruise_smc.montecarlo import Uniform, monte_carlo, relative
spec = {"x1": Uniform(-2, 2), "x2": Uniform(-2, 2), "b": relative(2.427, 0.2),
        "alpha": 4.854, "beta": 1.0}
with distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=False,
                              dashboard_address=None) as cluster, \\
        distributed.Client(cluster) as client:
    started()
    part = monte_carlo(spec, 20 * 256, seed=3, t_end=1e6, max_events=20000, chunk_size=256,
                       progress=False, client=client)
    returned()
    # Cancelled futures leave the scheduler; the running one finishes and is dropped.
    deadline = time.monotonic() + 30
    while cluster.scheduler.tasks and time.monotonic() < deadline:
        time.sleep(0.05)
    result(interrupted=part.outcomes.interrupted, completed=part.n_completed,
           n=part.sampler.n, left=len(cluster.scheduler.tasks))
""",
}

#: The configuration of the CLI sweep cases (slow runs: each goes to max_events).
SWEEP_TOML = """
n = 3000
seed = 5
[inputs]
x1 = {uniform = [-2, 2]}
x2 = {uniform = [-2, 2]}
b = {relative = 0.2, nominal = 2.427}
alpha = 4.854
beta = 1.0
[run]
t_end = 1e6
max_events = 20000
chunk_size = 128
"""


def cli_case(args: list[str]) -> str:
    """A child that runs ``cruise-smc ARGS`` (the CLI's ``main``) and reports its status."""
    return f"""
import cruise_smc.cli, cruise_smc.montecarlo, cruise_smc.sweepconfig, pandas, pyarrow
started()
rc = cruise_smc.cli.main({args!r})
returned()
result(rc=rc)
"""


# -- robot runs and cruise-smc reproduce ------------------------------------------------------
#: A stiff Cartesian robot (masses of 1e-6 kg under Example 8's law, from the nominal robot):
#: ~20,000 steps/s and few events, so a run of 10**8 steps would take over an hour.
ROBOT = """
import warnings
import numpy as np
import cruise_smc as cs
import cruise_smc.robot as rb
warnings.simplefilter("ignore")  # the stiff plant maps z outside Theorem 5; it still runs
axes = [cs.Axis(b, a, s) for b, a, s in zip(rb.EXAMPLE8_B, rb.EXAMPLE8_ALPHA, rb.EXAMPLE8_BETA)]
targets = list(rb.EXAMPLE8_TARGETS)
def run(plant, **kw):
    return rb.simulate(plant, axes, np.zeros(3), np.zeros(3), 1e6, nominal=rb.CartesianRobot(),
                       targets=targets, max_steps=10**8, samples=2, **kw)
def after():
    # The process is sound after the interrupt: a run from scratch gives Example 8's result.
    tr = rb.example8(t_end=10.0)
    return [tr.status, [round(float(v), 2) for v in tr.q[-1]]]
"""

ROBOT_CASES: dict[str, str] = {
    "robot_simulate": ROBOT
    + """
stiff = rb.CartesianRobot(1e-6, 1e-6, 1e-6)
started()
try:
    run(stiff)
    returned()
    result(raised=None)
except KeyboardInterrupt:
    returned()
    result(raised="KeyboardInterrupt", after=after())
""",
    # The same stiff plant as Python callables: the worker calls back into Python (~1 ms
    # per step), so a run of 10**8 steps would take a day.
    "robot_python_model": ROBOT
    + """
M = np.diag([3e-6, 2e-6, 1e-6])
calls = [0]
def inertia(q):
    calls[0] += 1
    return M
stiff = rb.PythonModel(inertia, lambda q, dq: np.zeros((3, 3)),
                       lambda q: np.array([0.0, 0.0, 9.81e-6]), 3)
started()
try:
    run(stiff)
    returned()
    result(raised=None)
except KeyboardInterrupt:
    returned()
    at_return = calls[0]
    time.sleep(0.3)  # no callback runs after the call returned: the worker has stopped
    result(raised="KeyboardInterrupt", calls=at_return, later=calls[0], after=after())
""",
}

#: A step appended to the registry for the ``reproduce`` case: it says ``started`` (so SIGINT
#: comes while it runs, whatever the steps before it took), then runs a Monte Carlo sweep that
#: would take minutes (runs to max_events) and returns a partial result on Ctrl-C.
SLOW_STEP = """
import cruise_smc.cli
import cruise_smc.reproduce as rp
from cruise_smc.montecarlo import Uniform, monte_carlo, relative
def step_slow(settings):
    spec = {"x1": Uniform(-2, 2), "x2": Uniform(-2, 2), "b": relative(2.427, 0.2),
            "alpha": 4.854, "beta": 1.0}
    started()
    sweep = monte_carlo(spec, 3000, seed=1, t_end=1e6, max_events=20000, chunk_size=128,
                        progress=False)
    return rp.StepResult("slow", "A slow sweep", {"n": sweep.n_completed}, (), ())
rp.STEPS = (*rp.STEPS, rp.Step("slow", "A slow sweep", step_slow, rp.ENGINE_EXACT))
"""


def reproduce_case(out: Path, steps: list[str]) -> str:
    """A child that runs ``cruise-smc reproduce --quick --steps STEPS --out OUT`` (the CLI's
    ``main``) with the slow step of :data:`SLOW_STEP` available, and reports its status;
    ``steps`` must name ``slow`` (the child says ``started`` there)."""
    args = ["reproduce", "--quick", "--no-progress", "--out", str(out), "--steps", *steps]
    return (
        SLOW_STEP
        + f"""
rc = cruise_smc.cli.main({args!r})
returned()
result(rc=rc)
"""
    )


# -- the digital implementation (cruise_smc.digital) --------------------------------------
DIGITAL = (
    "import numpy as np\nimport cruise_smc.digital as dg\n"
    "from cruise_smc.montecarlo import Uniform\n"
    "ax = dg.torsional_axis()\n"
    # Slow samples (~1 us each): continuous observer, Coulomb friction, encoder.
    "slow = dict(period=1e-4, observer='continuous', coulomb=0.3, counts_per_rev=4000)\n"
)
#: A digital sweep of 240 rows of 40000 samples (~40 ms each: ~10 s on one thread).
DIGITAL_SPEC = (
    "spec = {'x1': Uniform(-1, 1), 'x2': Uniform(-1, 1), 'b': 2.427, 'alpha': 4.854,\n"
    "        'beta': 1.0, 'period': 1e-4, 'observer': 'continuous', 'coulomb': 0.3,\n"
    "        'counts_per_rev': 4000}\n"
)

CASES.update(
    {
        # One stored run of 1.5e7 samples (~15 s): Ctrl-C raises, no run comes back; the
        # process is sound afterwards (a short run equals the same run in a fresh call).
        "digital_simulate": DIGITAL
        + """
started()
try:
    dg.simulate(ax, (0.5, 1.5), 1500.0, max_samples=2 * 10**7, seed=0, **slow)
    returned()
    raised = None
except KeyboardInterrupt:
    returned()
    raised = "KeyboardInterrupt"
a = dg.simulate(ax, (0.5, 1.5), 0.5, seed=0, **slow)
b = dg.simulate(ax, (0.5, 1.5), 0.5, seed=0, **slow)
result(raised=raised, after=bool(np.array_equal(a.x, b.x) and len(a) == 5000))
""",
        # A sweep interrupted between and inside rows: exactly the rows that ran, resumed
        # bit-identical to an uninterrupted sweep.
        "digital_monte_carlo": DIGITAL
        + DIGITAL_SPEC
        + """
n = 240
kw = dict(seed=7, t_end=4.0, chunk_size=32, threads=1)  # ~10 s on one thread: any machine
started()
part = dg.monte_carlo(spec, n, **kw)
returned()
nr = part.status == dg.NOT_RUN
resumed = dg.monte_carlo(spec, n, resume=part, **kw)
whole = dg.monte_carlo(spec, n, **kw)
bits = lambda a: np.ascontiguousarray(a).view(np.uint8)
same = all(np.array_equal(bits(v), bits(whole.metrics[k])) for k, v in resumed.metrics.items())
same &= all(np.array_equal(bits(v), bits(whole.inputs[k])) for k, v in resumed.inputs.items())
same &= bool(np.array_equal(resumed.status, whole.status))
# The rows that ran hold the metrics of the uninterrupted sweep.
ran_same = all(np.array_equal(bits(v[~nr]), bits(whole.metrics[k][~nr]))
               for k, v in part.metrics.items())
q = part.quantiles("position_bound", 0.5)
vals = whole.metrics["position_bound"][part.valid]
result(interrupted=part.interrupted, completed=part.n_completed, n=n,
       completed_is_status=bool(np.array_equal(part.completed, ~nr)),
       not_run_nan=bool(all(np.isnan(v[nr]).all() for v in part.metrics.values())
                        and all(np.isnan(v[nr]).all() for v in part.inputs.values())),
       valid=int(part.valid.sum()), rows=len(part.to_pandas()),
       median_ok=bool(q == np.quantile(vals[~np.isnan(vals)], 0.5)) if vals.size else None,
       ran_same=bool(ran_same), resumed_complete=not resumed.interrupted, same=bool(same))
""",
        # run_chunk of two rows of 3e7 samples each (~10-30 s): Ctrl-C stops them inside
        # the runs; neither row counts as run.
        "digital_run_chunk": DIGITAL
        + DIGITAL_SPEC
        + """
from cruise_smc.digital.sweep import _sampler
opts = dg.DigitalSweepOptions(t_end=3000.0, max_samples=10**8)
sampler = _sampler(spec, 2, 3, "random")
started()
part = dg.run_chunk(sampler, opts, 0, 2)
returned()
result(status=[int(s) for s in part["status"]],
       nan=bool(all(np.isnan(part[k]).all() for k in dg.METRIC_NAMES)))
""",
    }
)

#: A digital CLI sweep: as ``digital_monte_carlo``, through ``cruise-smc sweep``.
DIGITAL_SWEEP_TOML = """
engine = "digital"
n = 240
seed = 7
[inputs]
x1 = {uniform = [-1, 1]}
x2 = {uniform = [-1, 1]}
b = 2.427
alpha = 4.854
beta = 1.0
period = 1e-4
observer = "continuous"
coulomb = 0.3
counts_per_rev = 4000
[run]
t_end = 4.0
chunk_size = 32
threads = 1
"""

#: A digital sweep on a local Dask cluster: Ctrl-C cancels the outstanding futures.
CASES["digital_monte_carlo_dask"] = (
    DIGITAL
    + DIGITAL_SPEC
    + """
import distributed
with distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=False,
                              dashboard_address=None) as cluster, \\
        distributed.Client(cluster) as client:
    started()
    part = dg.monte_carlo(spec, 20 * 16, seed=3, t_end=4.0, chunk_size=16, client=client)
    returned()
    deadline = time.monotonic() + 30
    while cluster.scheduler.tasks and time.monotonic() < deadline:
        time.sleep(0.05)
    result(interrupted=part.interrupted, completed=part.n_completed, n=part.sampler.n,
           left=len(cluster.scheduler.tasks),
           not_run=int((part.status == dg.NOT_RUN).sum()))
"""
)

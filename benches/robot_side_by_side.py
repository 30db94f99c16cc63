"""The general n-DOF integrator of ``cruise_smc.robot`` side by side with the careful SciPy peer.

The peer is ``scipy.integrate.solve_ivp`` (DOP853, same ``rtol``/``atol``) restarted at every
event with the Filippov field of the current discrete state, the same state machine as the
core (``crates/smc_core/src/robot/integrator/machine.rs``): a free axis holds its relay value
``s_i = +-1`` and watches ``side_i e1_i`` (axis crossing) and ``s_i (beta_i side_i + e2_i)``
(sliding line); a sliding axis takes the equivalent control, solved jointly on the sliding set
``S`` from ``G_SS s_S = -a_S - G_SN s_N`` (constant targets), and watches ``side_i e1_i`` (end
of the slide) and ``1 -+ s_i`` (the equivalent control leaves ``[-1, 1]``). Each event is
imposed exactly (``e1_i = 0``, or ``e2_i = -beta_i side_i``) before the restart.

Two problems, each timed in this one process (median of ``--repeats`` runs, alternating; each
method called twice in a row and the second call timed, see :func:`timed`):

1. Example 8 (the Cartesian robot, perfect nominal model, ``[0, 10]`` s, rtol 1e-10): the core
   on the robot against the peer on the same three decoupled axes ``q_i'' = -b_i q_i' + u_i``.
2. The planar two-link arm with coupling ``epsilon = 0.1`` and the decoupled arm as nominal
   model (axes ``(2, 3, 0.5)``, targets ``(1, -0.8)``, ``[0, 6]`` s), where the axes are
   coupled through ``M(q)``: both at rtol 1e-10 against a tight reference, the core at rtol
   1e-13, itself checked by the peer at rtol 1e-13 (second method). Accuracy is the largest
   difference of event times and of the final state from the reference.

Run: ``python benches/robot_side_by_side.py [--repeats 5] [--cpu N]`` (pinned to one CPU, the
last one unless ``--cpu`` says otherwise; ``--cpu -1`` leaves the process unpinned).
"""

from __future__ import annotations

import argparse
import math
import os
import statistics
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from scipy.integrate import solve_ivp

import cruise_smc as cs
from cruise_smc import robot

Model = Callable[[np.ndarray, np.ndarray], tuple[np.ndarray, np.ndarray]]


@dataclass
class AxisLaw:
    """One axis's law ``(b, alpha, beta)``."""

    b: float
    alpha: float
    beta: float


@dataclass
class Mode:
    """Discrete state of one axis: free (relay ``s``) or sliding, and the sign of ``e1``."""

    sliding: bool
    side: float
    s: float


def _sgn(v: float) -> float:
    return 1.0 if v > 0.0 else (-1.0 if v < 0.0 else 0.0)


class FilippovPeer:
    """``solve_ivp`` restarted at every event of the closed loop ``q'' = a(q, q') + G(q) s``."""

    def __init__(self, model: Model, laws: list[AxisLaw], targets: list[float]) -> None:
        self.model = model
        self.laws = laws
        self.targets = np.asarray(targets, dtype=float)
        self.n = len(laws)

    def relays(self, y: np.ndarray, modes: list[Mode]) -> tuple[np.ndarray, np.ndarray]:
        """The relay values (equivalent on the sliding set) and the acceleration ``q''``."""
        n = self.n
        a, g = self.model(y[:n] + self.targets, y[n:])
        s = np.array([m.s for m in modes])
        sl = [i for i in range(n) if modes[i].sliding]
        if sl:
            fr = [i for i in range(n) if not modes[i].sliding]
            rhs = -a[sl] - g[np.ix_(sl, fr)] @ s[fr]
            s[sl] = np.linalg.solve(g[np.ix_(sl, sl)], rhs)
        return s, a + g @ s

    def events_of(self, modes: list[Mode]) -> list[tuple[int, str]]:
        out: list[tuple[int, str]] = []
        for i, m in enumerate(modes):
            out.append((i, "cross"))
            out += [(i, "upper"), (i, "lower")] if m.sliding else [(i, "sigma")]
        return out

    def run(
        self, t_end: float, rtol: float, atol: float
    ) -> tuple[list[tuple[float, int, str]], np.ndarray]:
        """Events ``(t, axis, kind)`` from rest and the final state ``(e1, e2)``."""
        n = self.n
        y = np.concatenate((-self.targets, np.zeros(n)))
        modes = [Mode(False, _sgn(y[i]), _sgn(self.laws[i].beta * _sgn(y[i]))) for i in range(n)]
        t = 0.0
        events: list[tuple[float, int, str]] = []
        while t < t_end:
            watched = self.events_of(modes)

            def rhs(_t: float, yy: np.ndarray, modes: list[Mode] = modes) -> np.ndarray:
                return np.concatenate((yy[n:], self.relays(yy, modes)[1]))

            fns = []
            for i, w in watched:
                fns.append(self._event_fn(i, w, modes))
            sol = solve_ivp(rhs, (t, t_end), y, method="DOP853", rtol=rtol, atol=atol, events=fns)
            if sol.status < 0:
                raise RuntimeError(f"solve_ivp failed: {sol.message}")
            if sol.status == 0:
                return events, sol.y[:, -1]
            j = min(
                (k for k in range(len(fns)) if sol.t_events[k].size),
                key=lambda k: sol.t_events[k][0],
            )
            t = float(sol.t_events[j][0])
            y = np.array(sol.y_events[j][0])
            i, w = watched[j]
            events.append((t, i, self._transition(i, w, y, modes)))
        return events, y

    def _event_fn(self, i: int, w: str, modes: list[Mode]) -> Callable[[float, np.ndarray], float]:
        n, m, beta = self.n, modes[i], self.laws[i].beta

        def g(_t: float, yy: np.ndarray) -> float:
            if w == "cross":
                return float(m.side * yy[i])
            if w == "sigma":
                return float(m.s * (beta * m.side + yy[n + i]))
            s = self.relays(yy, modes)[0][i]
            return float(1.0 - s if w == "upper" else 1.0 + s)

        g.terminal = True  # type: ignore[attr-defined]
        g.direction = -1.0  # type: ignore[attr-defined]
        return g

    def _transition(self, i: int, w: str, y: np.ndarray, modes: list[Mode]) -> str:
        n, m, beta = self.n, modes[i], self.laws[i].beta
        if not m.sliding and w == "cross":
            y[i] = 0.0
            side = -m.side
            if abs(y[n + i]) <= beta:
                modes[i] = Mode(False, side, side)
                return "switch"
            modes[i] = Mode(False, side, m.s)
            return "axis"
        if not m.sliding:
            y[n + i] = -beta * m.side

            def rate(si: float) -> float:
                trial = list(modes)
                trial[i] = Mode(False, m.side, si)
                return float(self.relays(y, trial)[1][i])

            if rate(1.0) < 0.0 and rate(-1.0) > 0.0:
                modes[i] = Mode(True, m.side, m.s)
                return "slide_start"
            modes[i] = Mode(False, m.side, -m.s)
            return "switch"
        if w == "cross":
            y[i] = 0.0
            modes[i] = Mode(False, -m.side, -m.side)
            return "slide_end"
        modes[i] = Mode(False, m.side, 1.0 if w == "upper" else -1.0)
        return "slide_exit"


# Example 8 (robot.example8): per-axis laws and targets.
EX8_LAWS = [AxisLaw(1.3, 1.0, 0.5), AxisLaw(2.3, 0.8, 0.3), AxisLaw(1.0, 0.6, 0.1)]
EX8_TARGETS = [1.2, -0.5, -0.1]
EX8_T_END = 10.0

# The two-link arm (crates/smc_core/src/robot/model.rs, TwoLinkArm, default parameters, g0 = 0).
ARM_EPS = 0.1
ARM_LAWS = [AxisLaw(2.0, 3.0, 0.5), AxisLaw(2.0, 3.0, 0.5)]
ARM_TARGETS = [1.0, -0.8]
ARM_T_END = 6.0
_A = 0.083 + 0.083 + 1.0 * 0.25 + 1.0 * (1.0 + 0.25)
_D = 0.083 + 1.0 * 0.25
_H = 1.0 * 1.0 * 0.5


def axis_model(law: AxisLaw) -> Model:
    """``q'' = -b q' + u``, ``u = -alpha s``: ``a = -b q'``, ``G = -alpha``."""
    g = np.array([[-law.alpha]])
    return lambda _q, dq: (-law.b * dq, g)


def arm_model(q: np.ndarray, dq: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Computed torque with the decoupled nominal ``M^ = diag(a, d)``: ``tau = M^ (u - B q')``,
    so ``q'' = M^-1 (tau - C q') = a + G s`` with ``G = M^-1 M^ diag(-alpha)``."""
    c2, s2 = math.cos(q[1]), math.sin(q[1])
    m = np.array(
        [[_A + 2 * ARM_EPS * _H * c2, ARM_EPS * (_D + _H * c2)], [ARM_EPS * (_D + _H * c2), _D]]
    )
    k = ARM_EPS * _H * s2
    c = np.array([[-k * dq[1], -k * (dq[0] + dq[1])], [k * dq[0], 0.0]])
    mh = np.diag([_A, _D])
    b = np.array([law.b for law in ARM_LAWS])
    alpha = np.array([law.alpha for law in ARM_LAWS])
    force = mh @ (-b * dq) - c @ dq
    return np.linalg.solve(m, force), np.linalg.solve(m, mh @ np.diag(-alpha))


def core_example8(rtol: float) -> robot.RobotTrajectory:
    return robot.example8(samples=2, rtol=rtol)


def core_arm(rtol: float) -> robot.RobotTrajectory:
    axes = [cs.Axis(law.b, law.alpha, law.beta, 0.0) for law in ARM_LAWS]
    return robot.simulate(
        robot.TwoLinkArm(epsilon=ARM_EPS),
        axes,
        np.zeros(2),
        np.zeros(2),
        ARM_T_END,
        nominal=robot.TwoLinkArm(epsilon=0.0),
        targets=ARM_TARGETS,
        rtol=rtol,
        atol=1e-15 if rtol < 1e-12 else 1e-12,
        samples=2,
    )


def peer_example8(rtol: float) -> list[tuple[list[tuple[float, int, str]], np.ndarray]]:
    return [
        FilippovPeer(axis_model(law), [law], [x]).run(EX8_T_END, rtol, 1e-12)
        for law, x in zip(EX8_LAWS, EX8_TARGETS, strict=True)
    ]


def peer_arm(rtol: float) -> tuple[list[tuple[float, int, str]], np.ndarray]:
    return FilippovPeer(arm_model, ARM_LAWS, ARM_TARGETS).run(
        ARM_T_END, rtol, 1e-15 if rtol < 1e-12 else 1e-12
    )


def core_events(tr: robot.RobotTrajectory) -> list[tuple[float, int, str]]:
    sel = tr.event_axis >= 0
    return [
        (float(t), int(a), str(k))
        for t, a, k in zip(tr.event_t[sel], tr.event_axis[sel], tr.event_kind[sel], strict=True)
    ]


def final_error(tr: robot.RobotTrajectory, targets: list[float]) -> np.ndarray:
    return np.concatenate((tr.event_q[-1] - np.asarray(targets), tr.event_dq[-1]))


def event_gap(a: list[tuple[float, int, str]], b: list[tuple[float, int, str]]) -> float:
    """Largest difference of event times of two runs with the same events (inf otherwise)."""
    if [(x[1], x[2]) for x in a] != [(x[1], x[2]) for x in b]:
        return math.inf
    return max((abs(x[0] - y[0]) for x, y in zip(a, b, strict=True)), default=0.0)


def timed(fns: dict[str, Callable[[], object]], repeats: int) -> dict[str, float]:
    """Median wall time of each function, the functions alternating within each repeat.

    Each function is called twice in a row and the second call is the one timed (``k``); the
    first (``k + "_cold"``, right after the other function) is reported too. On this shared
    virtual machine a call of a few ms right after about a second of other work (or of sleep)
    takes 3 ms longer than the same call repeated, whatever ran before it, which would
    measure the machine rather than the method; the SciPy peer gets the same treatment.
    """
    times: dict[str, list[float]] = {k: [] for k in fns}
    times.update({k + "_cold": [] for k in fns})
    for _ in range(repeats):
        for k, fn in fns.items():
            for key in (k + "_cold", k):
                t0 = time.perf_counter()
                fn()
                times[key].append(time.perf_counter() - t0)
    return {k: statistics.median(v) for k, v in times.items()}


def us(seconds: float, count: int) -> str:
    return f"{seconds * 1e3:8.2f} ms, {seconds / max(count, 1) * 1e6:7.2f} us/event"


def example8(repeats: int) -> None:
    rtol = 1e-10
    ours = core_events(core_example8(rtol))
    peer = peer_example8(rtol)
    n_peer = sum(len(ev) for ev, _ in peer)
    per_axis = [[(t, 0, k) for t, i, k in ours if i == a] for a in range(3)]
    gap = max(
        event_gap(mine, [(t, 0, k) for t, _, k in theirs])
        for mine, (theirs, _) in zip(per_axis, peer, strict=True)
    )
    med = timed(
        {"core": lambda: core_example8(rtol), "scipy": lambda: peer_example8(rtol)}, repeats
    )
    print(f"Example 8, [0, {EX8_T_END}] s, rtol {rtol}: {len(ours)} / {n_peer} axis events")
    print(f"  largest event-time difference, core vs SciPy: {gap:.2e} s")
    print(f"  core, robot, general integrator: {us(med['core'], len(ours))}")
    print(f"    (first of two calls: {us(med['core_cold'], len(ours))})")
    print(f"  SciPy DOP853 restarted, 3 axes:  {us(med['scipy'], n_peer)}")
    print(f"  ratio SciPy / core: {med['scipy'] / med['core']:.1f}x")


def arm(repeats: int) -> None:
    rtol = 1e-10
    ref = core_arm(1e-13)
    ref_ev, ref_y = core_events(ref), final_error(ref, ARM_TARGETS)
    check_ev, check_y = peer_arm(1e-13)
    peer_ev, peer_y = peer_arm(rtol)
    peer_err = (event_gap(ref_ev, peer_ev), float(np.abs(peer_y - ref_y).max()))
    print(f"Two-link arm, epsilon {ARM_EPS}, [0, {ARM_T_END}] s: {len(ref_ev)} axis events")
    print(
        f"  reference (core, rtol 1e-13) vs SciPy at rtol 1e-13: event times "
        f"{event_gap(ref_ev, check_ev):.2e} s, final state {np.abs(ref_y - check_y).max():.2e}"
    )
    print(f"  SciPy rtol {rtol}: event error {peer_err[0]:.2e} s, final state {peer_err[1]:.2e}")
    # The loosest rtol of the core at equal or better accuracy than SciPy at rtol 1e-10.
    matched = 1e-13
    for r in (1e-10, 1e-11, 1e-12):
        tr = core_arm(r)
        err = (
            event_gap(ref_ev, core_events(tr)),
            float(np.abs(final_error(tr, ARM_TARGETS) - ref_y).max()),
        )
        print(f"  core  rtol {r}: event error {err[0]:.2e} s, final state {err[1]:.2e}")
        if err[0] <= peer_err[0] and err[1] <= peer_err[1]:
            matched = r
            break
    med = timed({"core": lambda: core_arm(matched), "scipy": lambda: peer_arm(rtol)}, repeats)
    print(f"  core at rtol {matched} (equal or better accuracy): {us(med['core'], len(ref_ev))}")
    print(f"    (first of two calls: {us(med['core_cold'], len(ref_ev))})")
    print(f"  SciPy DOP853 restarted at rtol {rtol}:      {us(med['scipy'], len(peer_ev))}")
    print(f"  ratio SciPy / core: {med['scipy'] / med['core']:.1f}x")


def pin(cpu: int | None) -> None:
    """Pin this process to one CPU (both methods are single-threaded). Unpinned on this
    2-vCPU machine, the same process measured the core's Example 8 run at 6-7 ms for its
    first seconds and at 4 ms afterwards, and 4 ms throughout when pinned to either CPU: the
    scheduler moving the process between the CPUs, not the method."""
    if cpu == -1 or not hasattr(os, "sched_setaffinity"):
        return
    allowed = sorted(os.sched_getaffinity(0))
    target = allowed[-1] if cpu is None else cpu
    if target not in allowed:
        raise SystemExit(f"--cpu must be one of {allowed} (or -1), got {cpu}")
    os.sched_setaffinity(0, {target})
    print(f"pinned to CPU {target}")


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0] if __doc__ else None)
    p.add_argument("--repeats", type=int, default=5, help="timed runs of each (median)")
    p.add_argument(
        "--cpu",
        type=int,
        default=None,
        help="pin the process to this CPU (default: the last one allowed; -1: do not pin)",
    )
    args = p.parse_args(argv)
    pin(args.cpu)
    example8(args.repeats)
    arm(args.repeats)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

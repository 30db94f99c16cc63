"""Quick start: the torsional plant of the paper's Example 9, simulated exactly.

Prints every event (time, state, kind, mode after) and a short summary of the run.
Run with ``python examples/quickstart.py``.
"""

from __future__ import annotations

import cruise_smc as cs


def main() -> None:
    # ECP 220 emulator: J = 0.0206 kg m², b^ = 0.05 N m s/rad, |u| = 0.1 N m, cruise 1 rad/s.
    axis = cs.Axis.from_physical(inertia=0.0206, damping=0.05, torque=0.1, cruise_speed=1.0)
    tr = cs.simulate(axis, x0=(0.5, 1.5), t_end=5.0)
    print(f"{axis}\nx(0) = (0.5, 1.5), t in [0, 5] s: {len(tr)} events\n")
    print(f"{'t [s]':>20} {'x1 [rad]':>22} {'x2 [rad/s]':>22}  kind -> mode")
    for t, (x1, x2), kind, mode in zip(tr.t, tr.x, tr.kind, tr.mode, strict=True):
        print(f"{t:20.15f} {x1:22.15e} {x2:22.15e}  {kind} -> {mode}")
    s = tr.summary()
    print(
        f"\nsummary: reaches the cruise speed at t = {s['time_to_cruise']:.6f} s, cruises for "
        f"{s['cruise_duration']:.6f} s, arrives in Sigma00 at t = {s['arrival_time']:.6f} s,\n"
        f"then {s['n_switches']} switchings of the oscillation phase until t = {s['t_final']} s "
        f"(status {s['status']!r}); final state ({s['x_final'][0]:.3e}, {s['x_final'][1]:.3e})."
    )
    settled = cs.simulate(axis, (0.5, 1.5), settle_tol=1e-3)
    print(
        f"certified settling |x1| <= 1e-3 forever from t = {settled.t[-1]:.9f} s "
        f"({len(settled) - 2} events)"
    )


if __name__ == "__main__":
    main()

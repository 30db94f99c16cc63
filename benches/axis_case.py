"""The case of the side-by-side benchmark: the torsional axis of Example 9 (SPEC §5).

Shared by ``benches/side_by_side.py`` and its peer modules (``peers_jit.py``,
``peers_event.py``): the axis ``b = 0.05/0.0206``, ``alpha = 0.1/0.0206``, ``beta = 1``,
``d = 0`` from ``x0 = (0.5, 1.5)`` on ``[0, 5]`` s, the basin labels, the classification grid,
and the 40-digit reference of ``tests/data/axis_events.json`` (case 0) with the comparison
against it.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

import cruise_smc as cs

DEFAULT_REFERENCE = Path(__file__).resolve().parents[1] / "tests" / "data" / "axis_events.json"

X0 = (0.5, 1.5)
T_END = 5.0
AXIS = cs.Axis(0.05 / 0.0206, 0.1 / 0.0206, 1.0, 0.0)
B, ALPHA, BETA, D = AXIS.params
GR, GL, TT = int(cs.Basin.GAMMA_R), int(cs.Basin.GAMMA_L), int(cs.Basin.T)
UNDECIDED = 255
T_MAX_CLASSIFY = 20.0  # every label on [-3, 3]^2 is decided within about 2 s


def grid(n: int) -> tuple[np.ndarray, np.ndarray]:
    """Cell-centred n x n grid on [-3, 3]^2, flattened."""
    g = (np.arange(n) + 0.5) / n * 6.0 - 3.0
    x1, x2 = np.meshgrid(g, g)
    return x1.ravel(), x2.ravel()


@dataclass
class Reference:
    t: np.ndarray  # (n,)
    x: np.ndarray  # (n, 2)
    kind: list[str]
    mode: list[str]


def load_reference(path: Path) -> Reference:
    case = json.loads(path.read_text(encoding="utf-8"))["cases"][0]
    p = case["params"]
    got = (p["b"], p["alpha"], p["beta"], p.get("d", 0.0))
    if not np.allclose(got, AXIS.params, rtol=1e-15, atol=0.0) or tuple(case["x0"]) != X0:
        raise SystemExit(f"{path}: first case is {got}, x0={case['x0']}, not the torsional case")
    ev = case["events"]
    return Reference(
        t=np.array([float(e[0]) for e in ev]),
        x=np.array([[float(e[1]), float(e[2])] for e in ev]),
        kind=[e[3] for e in ev],
        mode=[e[4] for e in ev],
    )


@dataclass
class Compared:
    n_events: int
    event_err: float
    final_err: float
    note: str

    @property
    def err(self) -> float:
        return max(self.event_err, self.final_err)


def compare(
    ref: Reference, t: np.ndarray, x: np.ndarray, kind: list[str], mode: list[str]
) -> Compared:
    """Errors against the reference: events matched by index (common prefix), final state."""
    n, nr = len(t), len(ref.t)
    m = min(n, nr) - 1  # the last event of both is the terminal 'end' at t = 5
    dev = np.abs(np.column_stack([t[:m] - ref.t[:m], x[:m] - ref.x[:m]]))
    event_err = float(dev.max()) if m > 0 else 0.0
    final_err = float(np.abs(x[-1] - ref.x[-1]).max())
    notes = []
    if n != nr:
        notes.append(f"{n} events vs {nr}: compared the first {m} and the final state")
    bad = [i for i in range(m) if kind[i] != ref.kind[i] or mode[i] != ref.mode[i]]
    if bad:
        notes.append(f"kind/mode differ at {len(bad)} events (first at index {bad[0]})")
    if abs(t[-1] - ref.t[-1]) > 0.0:
        notes.append(f"ends at t = {float(t[-1])!r}")
    return Compared(n, event_err, final_err, "; ".join(notes))

"""The compiled peers of ``benches/side_by_side.py``: Numba kernels and the diffrax classifier.

Built (and compiled, outside the timings) by ``side_by_side.py``; each builder returns the
reason instead when its package does not import, and the rows say so.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from typing import Any

import numpy as np
from axis_case import ALPHA, BETA, GL, GR, T_MAX_CLASSIFY, TT, UNDECIDED, X0, B, D, grid


# ----------------------------------------------------------------------------------------------
# Numba (optional)
# ----------------------------------------------------------------------------------------------
def build_numba() -> tuple[Any, Any, Any, Any] | str:
    """(euler, classify, numba module, RK4 classify), or why Numba is not available."""
    try:
        import numba
        from numba import njit, prange
    except Exception as exc:  # any import failure: skip the rows
        return f"numba not available ({type(exc).__name__}: {exc})"

    @njit(inline="always")
    def sgn(v: float) -> float:
        return 1.0 if v > 0.0 else (-1.0 if v < 0.0 else 0.0)

    @njit
    def euler(x1, x2, t_end, dt, b, alpha, beta, d):  # type: ignore[no-untyped-def]
        n = round(t_end / dt)
        switches = 0
        u_prev = 0.0
        for _ in range(n):
            u = -alpha * sgn(beta * sgn(x1) + x2)
            if u != 0.0:
                if u_prev != 0.0 and u != u_prev:
                    switches += 1
                u_prev = u
            x1, x2 = x1 + dt * x2, x2 + dt * (-b * x2 + u + d)
        return x1, x2, switches

    @njit(inline="always")
    def step(x1, x2, u, dt, b, d, rk4):  # type: ignore[no-untyped-def]
        """One step with u held: explicit Euler, or classical RK4 (evaluated inside the
        stages, the sign would chatter on the sliding line and the crossing never be seen)."""
        if not rk4:
            return x1 + dt * x2, x2 + dt * (-b * x2 + u + d)
        k1 = -b * x2 + u + d
        v2 = x2 + 0.5 * dt * k1
        k2 = -b * v2 + u + d
        v3 = x2 + 0.5 * dt * k2
        k3 = -b * v3 + u + d
        v4 = x2 + dt * k3
        k4 = -b * v4 + u + d
        return x1 + dt / 6.0 * (x2 + 2.0 * v2 + 2.0 * v3 + v4), x2 + dt / 6.0 * (
            k1 + 2.0 * k2 + 2.0 * k3 + k4
        )

    @njit(inline="always")
    def label_one(x1, x2, dt, b, alpha, beta, d, n_max, rk4):  # type: ignore[no-untyped-def]
        if x1 == 0.0 and abs(x2) <= beta:
            return 2
        if x1 > 0.0 and x2 == -beta:
            return 0
        if x1 < 0.0 and x2 == beta:
            return 1
        for _ in range(n_max):
            u = -alpha * sgn(beta * sgn(x1) + x2)
            n1, n2 = step(x1, x2, u, dt, b, d, rk4)
            if n1 > 0.0:
                if x1 <= 0.0 and abs(n2) <= beta:
                    return 2
                if (x2 + beta) * (n2 + beta) <= 0.0:
                    return 0
            elif n1 < 0.0:
                if x1 >= 0.0 and abs(n2) <= beta:
                    return 2
                if (x2 - beta) * (n2 - beta) <= 0.0:
                    return 1
            elif abs(n2) <= beta:
                return 2
            x1, x2 = n1, n2
        return 255

    @njit(parallel=True)
    def classify_with(x1, x2, dt, b, alpha, beta, d, t_max, rk4):  # type: ignore[no-untyped-def]
        out = np.empty(x1.size, np.uint8)
        n_max = round(t_max / dt)
        for i in prange(x1.size):
            out[i] = label_one(x1[i], x2[i], dt, b, alpha, beta, d, n_max, rk4)
        return out

    def classify(x1, x2, dt, b, alpha, beta, d, t_max):  # type: ignore[no-untyped-def]
        return classify_with(x1, x2, dt, b, alpha, beta, d, t_max, False)

    def classify_rk4(x1, x2, dt, b, alpha, beta, d, t_max):  # type: ignore[no-untyped-def]
        return classify_with(x1, x2, dt, b, alpha, beta, d, t_max, True)

    # compile (excluded from the timings)
    euler(X0[0], X0[1], 1e-3, 1e-4, B, ALPHA, BETA, D)
    g1, g2 = grid(4)
    classify(g1, g2, 1e-2, B, ALPHA, BETA, D, 1.0)
    classify_rk4(g1, g2, 1e-2, B, ALPHA, BETA, D, 1.0)
    return euler, classify, numba, classify_rk4


# ----------------------------------------------------------------------------------------------
# diffrax (optional)
# ----------------------------------------------------------------------------------------------
DIFFRAX_CHUNK = 1000


def build_diffrax() -> Callable[[np.ndarray, np.ndarray], np.ndarray] | str:
    """A classifier ``f(x1, x2) -> labels`` (compiled), or the reason why JAX is unavailable."""
    os.environ.setdefault("JAX_PLATFORMS", "cpu")
    try:
        import jax
        import jax.numpy as jnp

        jax.config.update("jax_enable_x64", True)
        import diffrax
        import optimistix as optx
    except Exception as exc:  # any import failure: skip the rows
        return f"jax/diffrax not available ({type(exc).__name__}: {exc})"

    def field(_t: Any, y: Any, args: Any) -> Any:
        return jnp.stack([y[1], -B * y[1] + args[0] + D])

    def first_crossing(t: Any, y: Any, args: Any, **kwargs: Any) -> Any:
        del t, kwargs  # diffrax passes everything by keyword
        _, side, line_sign = args
        return jnp.minimum(side * y[0], line_sign * (y[1] + side * BETA))

    term = diffrax.ODETerm(field)
    solver = diffrax.Tsit5()
    controller = diffrax.PIDController(rtol=1e-10, atol=1e-12)
    event = diffrax.Event(
        first_crossing, root_finder=optx.Newton(rtol=1e-12, atol=1e-12), direction=False
    )

    def segment(y: Any, u: Any, t0: Any, t1: Any) -> tuple[Any, Any, Any, Any, Any]:
        side = jnp.where(y[0] != 0.0, jnp.sign(y[0]), jnp.sign(y[1]))
        line_sign = jnp.sign(y[1] + side * BETA)
        sol = diffrax.diffeqsolve(
            term,
            solver,
            t0,
            t1,
            None,
            y,
            args=(u, side, line_sign),
            event=event,
            stepsize_controller=controller,
            saveat=diffrax.SaveAt(t1=True),
            max_steps=4096,
            throw=False,
        )
        ye = sol.ys[-1]
        hit = sol.event_mask
        on_axis = jnp.abs(ye[0]) <= jnp.abs(ye[1] + side * BETA)
        return sol.ts[-1], ye, hit & on_axis, hit & ~on_axis, side

    def label_one(x1: Any, x2: Any) -> Any:
        on_s00 = (x1 == 0.0) & (jnp.abs(x2) <= BETA)
        on_r = (x1 > 0.0) & (x2 == -BETA)
        on_l = (x1 < 0.0) & (x2 == BETA)
        decided = on_s00 | on_r | on_l
        s = jnp.where(x1 == 0.0, jnp.sign(x2), jnp.sign(BETA * jnp.sign(x1) + x2))
        u = -ALPHA * s
        t_a, y_a, axis_a, line_a, side_a = segment(
            jnp.stack([x1, x2]), u, 0.0, jnp.where(decided, 0.0, T_MAX_CLASSIFY)
        )
        again = axis_a & (jnp.abs(y_a[1]) > BETA) & ~decided  # an 'axis' crossing
        _, y_b, axis_b, line_b, side_b = segment(
            jnp.stack([jnp.zeros_like(x1), y_a[1]]),
            u,
            t_a,
            jnp.where(again, T_MAX_CLASSIFY, t_a),
        )
        lab_a = jnp.where(line_a, jnp.where(side_a > 0, GR, GL), jnp.where(axis_a, TT, UNDECIDED))
        lab_b = jnp.where(
            line_b,
            jnp.where(side_b > 0, GR, GL),
            jnp.where(axis_b & (jnp.abs(y_b[1]) <= BETA), TT, UNDECIDED),
        )
        lab = jnp.where(again, lab_b, lab_a)
        lab = jnp.where(on_s00, TT, jnp.where(on_r, GR, jnp.where(on_l, GL, lab)))
        return lab.astype(jnp.uint8)

    batched = jax.jit(jax.vmap(label_one))

    def classify(x1: np.ndarray, x2: np.ndarray) -> np.ndarray:
        n = x1.size
        out = np.empty(n, np.uint8)
        for i in range(0, n, DIFFRAX_CHUNK):
            a, c = x1[i : i + DIFFRAX_CHUNK], x2[i : i + DIFFRAX_CHUNK]
            m = a.size
            if m < DIFFRAX_CHUNK:  # pad with the origin (decided at once) to keep one shape
                a = np.pad(a, (0, DIFFRAX_CHUNK - m))
                c = np.pad(c, (0, DIFFRAX_CHUNK - m))
            out[i : i + m] = np.asarray(batched(a, c))[:m]
        return out

    try:
        classify(*grid(4))  # compile (excluded from the timings)
    except Exception as exc:  # a version incompatibility: skip the row, say why
        return f"diffrax classifier failed to compile ({type(exc).__name__}: {exc})"
    return classify

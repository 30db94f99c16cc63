"""Markdown reports (with a figure) of :func:`~cruise_smc.design.identify` and
:func:`~cruise_smc.design.tune`, and the TOML configuration of ``cruise-smc tune``."""

from __future__ import annotations

import math
import sys
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from .._atomic import atomic_write
from .identify import Identification
from .log import EncoderLog
from .tune import OUTCOMES, Scenarios, TuneResult

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

__all__ = ["TUNE_KEYS", "identify_report", "load_tune_config", "tune_report"]

#: Top-level keys of a ``cruise-smc tune`` configuration.
TUNE_KEYS = (
    "alpha",
    "alpha_max",
    "margin",
    "outcome",
    "quantile",
    "t_end",
    "settle_tol",
    "n_scan",
    "beta_min",
    "scenarios",
)


def identify_report(
    fit: Identification, log: EncoderLog, out: Path, source: str, seconds: float
) -> Path:
    """Write ``report.md`` and ``fit.png`` (positions and residuals against time) into
    ``out``; return the report's path."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (a1, a2) = plt.subplots(2, 1, sharex=True, figsize=(6.4, 5.0), layout="constrained")
    y = log.y if len(log) == fit.n else log.y[: fit.n]
    t = log.t[: fit.n]
    a1.plot(t, y, ".", ms=2, label="log y")
    a1.plot(t, y - fit.residuals, lw=1, label=f"fit ({fit.model} model)")
    a1.set_ylabel("x1 (rad)")
    a1.legend(fontsize="small")
    a2.plot(t, 1e3 * fit.residuals, lw=0.6)
    a2.set_ylabel("residual (mrad)")
    a2.set_xlabel("t (s)")
    atomic_write(out / "fit.png", lambda tmp: fig.savefig(tmp, dpi=110, format="png"))
    plt.close(fig)
    noise = (
        f"estimated from the residuals: sigma = {fit.sigma:.4g} rad"
        if fit.sigma_estimated
        else f"given (noise and quantisation q²/12): sigma = {fit.sigma:.4g} rad"
    )
    lines = [
        "# Identification report",
        "",
        f"- log: `{source}`, {len(log)} samples over [{log.t[0]:.6g}, {log.t[-1]:.6g}] s, "
        f"columns t, y{', s' if log.s is not None else ''}",
        f"- model: `{fit.model}` (cruise_smc.design.identify), {fit.nfev} evaluations, "
        f"{seconds:.3g} s; {fit.message}",
        f"- noise: {noise}; residual RMS {math.sqrt(np.mean(fit.residuals**2)):.4g} rad",
        "",
        fit.table(),
        "",
        "![positions and residuals](fit.png)",
        "",
    ]
    path = out / "report.md"
    atomic_write(path, lambda tmp: tmp.write_text("\n".join(lines)))
    return path


def tune_report(
    res: TuneResult, scenarios: Scenarios, out: Path, source: str, seconds: float
) -> Path:
    """Write ``report.md`` and ``tune.png`` (the scan with the chosen point) into ``out``;
    return the report's path."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig = res.plot()
    atomic_write(out / "tune.png", lambda tmp: fig.savefig(tmp, dpi=110, format="png"))
    plt.close(fig)
    what = "worst case" if res.quantile is None else f"{res.quantile:g} quantile"
    worst = int(np.argmax(res.times))
    lines = [
        "# Tuning report",
        "",
        f"- configuration: `{source}`, {len(scenarios)} scenarios "
        f"(b in [{scenarios.b.min():.4g}, {scenarios.b.max():.4g}] 1/s, d in "
        f"[{scenarios.d.min():.4g}, {scenarios.d.max():.4g}] rad/s², x1 in "
        f"[{scenarios.x1.min():.4g}, {scenarios.x1.max():.4g}] rad)",
        f"- objective: {what} of the {res.outcome} time, Theorem 5 with margin "
        f"{res.margin:g} (alpha - b beta - |d| >= {res.margin:g} alpha in every scenario)",
        "",
        "| quantity | value |",
        "|---|---:|",
        f"| beta (rad/s) | {res.beta:.6g} |",
        f"| alpha (rad/s²) | {res.alpha:.6g} |",
        f"| {what} {res.outcome} time (s) | {res.value:.6g} |",
        f"| Theorem 5 cap on beta (rad/s) | {res.beta_cap:.6g} |",
        f"| slowest scenario | {worst} (b = {scenarios.b[worst]:.4g}, d = "
        f"{scenarios.d[worst]:.4g}, x1 = {scenarios.x1[worst]:.4g}) |",
        f"| batches run | {res.evaluations} |",
        f"| time (s) | {seconds:.3g} |",
        "",
        f"Method: {res.message}.",
        "",
        "![time against beta](tune.png)",
        "",
    ]
    path = out / "report.md"
    atomic_write(path, lambda tmp: tmp.write_text("\n".join(lines)))
    return path


def _dist(where: str, v: Any) -> Any:
    from ..montecarlo import Normal, Uniform

    if isinstance(v, (int, float)) and not isinstance(v, bool):
        return float(v)
    if isinstance(v, Mapping) and len(v) == 1:
        kind, args = next(iter(v.items()))
        if kind in ("uniform", "normal") and isinstance(args, list) and len(args) == 2:
            return Uniform(*map(float, args)) if kind == "uniform" else Normal(*map(float, args))
    raise ValueError(
        f"invalid config {where}: give a number or {{uniform = [low, high]}} or "
        f"{{normal = [mean, std]}}, got {v!r}"
    )


def load_tune_config(path: str | Path) -> tuple[Scenarios, dict[str, Any]]:
    """Read a ``cruise-smc tune`` TOML file: the scenarios and the keyword arguments of
    :func:`~cruise_smc.design.tune` (``alpha`` included).

    Format: top-level ``alpha`` (rad/s², required), ``alpha_max``, ``margin``, ``outcome``,
    ``quantile``, ``t_end``, ``settle_tol``, ``n_scan``, ``beta_min``; a ``[scenarios]`` table
    with ``b`` and ``x1`` (required), ``d``, ``x2``, ``target`` and either ``levels`` (a box:
    each value a number or ``[low, high]``) or ``n`` and ``seed`` (draws: each value a number,
    ``{uniform = [low, high]}`` or ``{normal = [mean, std]}``).
    """
    p = Path(path)
    try:
        cfg = tomllib.loads(p.read_text())
    except tomllib.TOMLDecodeError as exc:
        raise ValueError(f"invalid config {p}: {exc}") from None
    unknown = sorted(set(cfg) - set(TUNE_KEYS))
    if unknown:
        raise ValueError(
            f"invalid config {p}: unknown key {unknown[0]!r} (keys: {', '.join(TUNE_KEYS)})"
        )
    if "alpha" not in cfg or "scenarios" not in cfg:
        raise ValueError(f"invalid config {p}: needs alpha and a [scenarios] table")
    if cfg.get("outcome", "arrival") not in OUTCOMES:
        raise ValueError(f"invalid config {p}: outcome must be arrival or settle")
    sc = dict(cfg.pop("scenarios"))
    target = float(sc.pop("target", 0.0))
    if "n" in sc:
        n, seed = int(sc.pop("n")), int(sc.pop("seed", 0))
        bad = sorted(set(sc) - {"b", "d", "x1", "x2"})
        if bad:
            raise ValueError(f"invalid config scenarios.{bad[0]}: not b, d, x1, x2, n, seed")
        for req in ("b", "x1"):
            if req not in sc:
                raise ValueError(f"invalid config scenarios: needs {req}")
        spec = {k: _dist(f"scenarios.{k}", v) for k, v in sc.items()}
        scen = Scenarios.draw(spec, n, seed, target=target)
    else:
        levels = int(sc.pop("levels", 2))
        scen = Scenarios.box(levels, target=target, **sc)
    kwargs = {k: v for k, v in cfg.items()}
    kwargs["alpha"] = float(kwargs["alpha"])
    return scen, kwargs

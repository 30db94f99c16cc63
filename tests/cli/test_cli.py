"""The ``cruise-smc`` command line end to end, into temporary folders.

The report's numbers are recomputed here through the library (and, where a closed form exists,
independently of it); every figure must be a real PNG image; every error path must print one
line ``cruise-smc: error: ...`` and exit non-zero.
"""

from __future__ import annotations

import csv
import json
import math
import shutil
import struct
import subprocess
import sys
import warnings
from pathlib import Path
from typing import Any

import numpy as np
import pytest

import cruise_smc as cs
import cruise_smc.digital as dg
import cruise_smc.robot as rb
from cruise_smc.cli import base as cli_base
from cruise_smc.cli import basin as cli_basin
from cruise_smc.cli import build_parser, main
from cruise_smc.cli import simulate as cli_simulate
from cruise_smc.digital.sweep import _noise_seeds
from cruise_smc.errors import Theorem5Warning
from cruise_smc.montecarlo import Normal, Uniform, monte_carlo, relative
from cruise_smc.reproduce import (
    ENGINE_DIGITAL,
    ENGINE_EXACT,
    ENGINE_ROBOT,
    ENGINE_TABLE,
    FIG8_STARTS,
    STEPS,
    fmt,
)
from cruise_smc.sweepconfig import read_outcomes

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
FIGURES = (
    "fig7_torsional.png",
    "fig8_phase_plane.png",
    "fig2b_basins.png",
    "fig11_tracking.png",
    "fig4_robot.png",
    "fig5_robot_phase.png",
    "fig9_digital.png",
    "fig10_digital_phase.png",
    "fig11_digital_tracking.png",
    "digital_sweep.png",
)


def script() -> str:
    """The installed ``cruise-smc`` console script of this environment."""
    found = shutil.which("cruise-smc", path=str(Path(sys.executable).parent))
    assert found is not None, "the cruise-smc script is not installed (pip install -e .)"
    return found


def run(*args: str, cwd: Path | None = None) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "cruise_smc.cli", *args],
        capture_output=True,
        text=True,
        cwd=cwd,
        timeout=300,
        check=False,
    )


def assert_png(path: Path, min_side: int = 200) -> None:
    """A non-empty PNG: signature, an IHDR chunk with a real size, and some content."""
    data = path.read_bytes()
    assert data[:8] == PNG_SIGNATURE, path
    assert data[12:16] == b"IHDR"
    width, height = struct.unpack(">II", data[16:24])
    assert width >= min_side and height >= min_side, (width, height)
    assert len(data) > 10_000, (path, len(data))


def one_error_line(stderr: str) -> str:
    lines = stderr.strip().splitlines()
    assert len(lines) == 1, stderr
    assert lines[0].startswith("cruise-smc: error: "), stderr
    assert "Traceback" not in stderr
    return lines[0]


# -- reproduce: the real default, once ------------------------------------------------------
@pytest.fixture(scope="module")
def default_run(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, str]:
    """``cruise-smc reproduce`` with its default sizes, through the installed script, run in
    a temporary folder so that the default output folder is used."""
    cwd = tmp_path_factory.mktemp("reproduce")
    proc = subprocess.run(
        [script(), "reproduce", "--no-progress"],
        capture_output=True,
        text=True,
        cwd=cwd,
        timeout=300,
        check=False,
    )
    assert proc.returncode == 0, proc.stderr
    return cwd / "cruise_smc_results", proc.stdout


def test_reproduce_writes_every_figure_and_the_report(default_run: tuple[Path, str]) -> None:
    out, stdout = default_run
    for name in FIGURES:
        assert_png(out / name)
    md = (out / "report.md").read_text(encoding="utf-8")
    page = (out / "report.html").read_text(encoding="utf-8")
    for name in FIGURES:
        assert f"]({name})" in md  # embedded by a relative link
        assert f'src="{name}"' in page
    assert sorted(p.name for p in out.glob("*.png")) == sorted(FIGURES)
    assert json.loads((out / "numbers.json").read_text()).keys() == {s.key for s in STEPS}
    # Console summary: one section per step, the output folder, the report.
    assert f"{len(STEPS)} steps" in stdout and len(STEPS) == 9 and "report.md" in stdout
    for step in STEPS:
        assert step.key in json.loads((out / "numbers.json").read_text())


def test_report_names_the_engine_of_each_step(default_run: tuple[Path, str]) -> None:
    out, _ = default_run
    md = (out / "report.md").read_text(encoding="utf-8")
    page = (out / "report.html").read_text(encoding="utf-8")
    header = md.splitlines()[2]
    assert "exact event-driven engine;" not in header  # not claimed for every number
    assert header.endswith(
        f"Engines: {ENGINE_EXACT} for example9, phase_plane, basins, tracking; "
        f"{ENGINE_ROBOT} for example8; "
        f"{ENGINE_DIGITAL} for example10, example11_digital, digital_sweep; "
        f"{ENGINE_TABLE} for claims."
    )
    assert "DOP853" in ENGINE_ROBOT and "between samples" in ENGINE_DIGITAL
    engines = {
        "example9": ENGINE_EXACT,
        "phase_plane": ENGINE_EXACT,
        "basins": ENGINE_EXACT,
        "tracking": ENGINE_EXACT,
        "example8": ENGINE_ROBOT,
        "example10": ENGINE_DIGITAL,
        "example11_digital": ENGINE_DIGITAL,
        "digital_sweep": ENGINE_DIGITAL,
        "claims": ENGINE_TABLE,
    }
    assert {s.key: s.engine for s in STEPS} == engines
    lines = md.splitlines()
    sections = [i for i, line in enumerate(lines) if line.startswith("## ")]
    assert len(sections) == len(STEPS)  # one section per step, in registry order
    for i, step in zip(sections, STEPS, strict=True):
        assert lines[i + 2] == f"*Engine: {step.engine}.*", (lines[i], lines[i + 2])
    assert page.count("<p><em>Engine: ") == len(STEPS)
    assert page.count(f"<p><em>Engine: {ENGINE_ROBOT}.</em></p>") == 1


def test_report_numbers_example9(default_run: tuple[Path, str], torsional: cs.Axis) -> None:
    out, _ = default_run
    md = (out / "report.md").read_text(encoding="utf-8")
    nums = json.loads((out / "numbers.json").read_text())["example9"]
    tr = cs.simulate(torsional, (0.5, 1.5), 5.0)
    s = tr.summary()
    s = dict(s, switches=s["n_switches"])  # numbers.json keeps its key "switches"
    for key in ("time_to_cruise", "cruise_duration", "arrival_time", "switches", "events"):
        assert nums[key] == pytest.approx(s[key], rel=1e-12, abs=0)
        assert f"| {fmt(s[key])} |" in md, key
    # Independent closed forms (SPEC §3, §2): from x2 = 1.5 with u = -alpha, c = -alpha/b,
    # the velocity reaches -beta at ln((1.5 - c)/(-1 - c))/b; the slide lasts |x1|/beta.
    b, alpha = 0.05 / 0.0206, 0.1 / 0.0206
    c = -alpha / b
    t_cruise = math.log((1.5 - c) / (-1.0 - c)) / b
    assert nums["time_to_cruise"] == pytest.approx(t_cruise, rel=1e-12)
    assert nums["time_to_cruise_closed_form"] == pytest.approx(t_cruise, rel=1e-14)
    x1_slide = float(tr.sample(t_cruise)[0])
    assert nums["cruise_duration"] == pytest.approx(x1_slide / 1.0, rel=1e-10)
    t_g = math.log((1.5 - c) / (1.0 - c)) / b
    assert nums["time_to_g_remark2"] == pytest.approx(t_g, rel=1e-14)
    assert nums["x2_at_time_to_g"] == pytest.approx(1.0, abs=1e-12)
    settled = cs.simulate(torsional, (0.5, 1.5), settle_tol=1e-3)
    assert nums["settle_time"] == pytest.approx(float(settled.t[-1]), rel=1e-12)
    assert f"| {fmt(float(settled.t[-1]))} |" in md
    # V at the crossings: V = x2²/2 at x1 = 0, decreasing.
    x2_cross = tr.x[tr.kind == "switch", 1]
    np.testing.assert_allclose(nums["v_at_crossings"], x2_cross[:6] ** 2 / 2, rtol=1e-12)
    assert nums["v_crossings_decreasing"] is True
    assert nums["v_max_rise"] <= 1e-12


def test_report_numbers_phase_plane(default_run: tuple[Path, str], torsional: cs.Axis) -> None:
    out, _ = default_run
    md = (out / "report.md").read_text(encoding="utf-8")
    runs = json.loads((out / "numbers.json").read_text())["phase_plane"]["runs"]
    assert [tuple(r["x0"]) for r in runs] == list(FIG8_STARTS)
    x1, x2 = zip(*FIG8_STARTS, strict=True)
    labels = cs.classify_analytic(torsional, x1, x2)
    for r, label in zip(runs, labels, strict=True):
        tr = cs.simulate(torsional, r["x0"], 5.0)
        assert r["basin"] == cs.Basin(int(label)).name
        assert r["switches"] == tr.n_switches
        for key in ("time_to_cruise", "cruise_duration", "arrival_time"):
            want = getattr(tr, key)
            got = math.nan if r[key] is None else r[key]
            assert got == pytest.approx(want, rel=1e-12, nan_ok=True)
        assert f"| {fmt(tr.arrival_time)} | {fmt(tr.n_switches)} |" in md


def test_report_numbers_basins(default_run: tuple[Path, str], torsional: cs.Axis) -> None:
    out, _ = default_run
    md = (out / "report.md").read_text(encoding="utf-8")
    nums = json.loads((out / "numbers.json").read_text())["basins"]
    assert nums["grid_mismatches"] == 0
    # Exact area against the analytic labels of a fine grid (cell-centred, independent).
    n = 2000
    h = 6.0 / n
    g = -3.0 + h * (np.arange(n) + 0.5)
    labels = cs.classify_analytic(torsional, g[None, :], g[:, None])
    for basin in cs.Basin:
        frac = np.count_nonzero(labels == basin) / labels.size
        assert nums[f"exact_{basin.name.lower()}"] == pytest.approx(frac, abs=1e-4)
    # Symmetry x -> -x of the d = 0 system.
    assert nums["exact_gamma_r"] == pytest.approx(nums["exact_gamma_l"], rel=1e-9)
    # The Monte Carlo estimate is a function of the seed only: recompute it.
    spec = {
        "x1": Uniform(-3, 3),
        "x2": Uniform(-3, 3),
        "b": torsional.b,
        "alpha": torsional.alpha,
        "beta": torsional.beta,
    }
    mc = monte_carlo(
        spec, nums["mc_samples"], seed=nums["seed"], stop_at_arrival=True, progress=False
    )
    for basin, p in mc.basin_fractions().items():
        key = f"mc_{basin.name.lower()}"
        assert nums[key] == p.estimate
        assert nums[f"{key}_low"] == p.low and nums[f"{key}_high"] == p.high
        assert f"{p.estimate:.4f} [{p.low:.4f}, {p.high:.4f}]" in md
        # At 400 000 samples the interval half-width is ~1.5e-3: it must contain the exact area
        # (a 95% interval can miss, but this seed's do not; a wrong estimator misses by far).
        assert p.low <= nums[f"exact_{basin.name.lower()}"] <= p.high


def test_report_numbers_tracking(default_run: tuple[Path, str], torsional: cs.Axis) -> None:
    out, _ = default_run
    md = (out / "report.md").read_text(encoding="utf-8")
    nums = json.loads((out / "numbers.json").read_text())["tracking"]
    tr = cs.simulate(
        torsional, (0.0, 0.0), 20.0, target=cs.Reference.cosine(), settle_tol=nums["settle_tol"]
    )
    assert nums["status"] == tr.status == "settled"
    assert nums["t_stop"] == pytest.approx(float(tr.t[-1]), rel=1e-12)
    assert nums["switches"] == tr.n_switches
    assert f"| {fmt(tr.n_switches)} |" in md and f"| {fmt(float(tr.t[-1]))} |" in md
    # The error is within the tolerance at the end (certified), and the switch count grows
    # like exp(b t / 3) (SPEC §4): the fitted rate is within 1% of b/3.
    assert abs(tr.e[-1, 0]) <= nums["settle_tol"]
    assert nums["switch_growth_rate"] == pytest.approx(torsional.b / 3, rel=0.01)


def test_report_numbers_example8(default_run: tuple[Path, str]) -> None:
    out, _ = default_run
    md = (out / "report.md").read_text(encoding="utf-8")
    nums = json.loads((out / "numbers.json").read_text())["example8"]
    assert nums["status"] == "end"
    tr = rb.example8(10.0, samples=nums["samples"])
    assert nums["events"] == len(tr.event_t)
    robot = rb.CartesianRobot()
    mu = robot.effective_masses
    for i, row in enumerate(nums["axes"]):
        b, alpha, beta = rb.EXAMPLE8_B[i], rb.EXAMPLE8_ALPHA[i], rb.EXAMPLE8_BETA[i]
        target = rb.EXAMPLE8_TARGETS[i]
        assert (row["b"], row["alpha"], row["beta"], row["target"]) == (b, alpha, beta, target)
        # Recomputed through cruise_smc.robot: the axis's events of the same run.
        t, kind = tr.axis_events(i)
        t_cruise = float(t[kind == "slide_start"][0])
        t_arrival = float(t[kind == "slide_end"][0])
        assert row["time_to_cruise"] == t_cruise
        assert row["arrival_time"] == t_arrival
        assert row["cruise_duration"] == pytest.approx(t_arrival - t_cruise, rel=1e-14)
        assert row["switches"] == int(np.count_nonzero(kind == "switch"))
        assert row["final_error"] == float(tr.q[-1, i]) - target
        # Figs. 4(a)/5: the targets are reached, the cruise is at |beta| toward the target.
        assert abs(row["final_error"]) < 1e-3
        cruise = np.sign(target) * beta
        assert np.count_nonzero(np.abs(tr.dq[:, i] - cruise) < 1e-9) > 10
        # Independently, the exact engine on the decoupled axis e'' = -b e' + u from (-xd, 0).
        exact = cs.simulate(cs.Axis(b, alpha, beta), (-target, 0.0), 10.0)
        assert row["time_to_cruise"] == pytest.approx(exact.time_to_cruise, abs=1e-8)
        assert row["arrival_time"] == pytest.approx(exact.arrival_time, abs=1e-8)
        assert row["cruise_duration_exact"] == pytest.approx(exact.cruise_duration, abs=1e-8)
        assert row["switches"] == exact.n_switches
        assert row["final_error"] == pytest.approx(float(exact.x[-1, 0]), abs=1e-7)
        # Peak force, closed form: the switch at the end of the slide (speed |beta|) flips the
        # relay against the motion, |tau| = mu (alpha + b beta) (+ m3 g on the vertical axis);
        # before, |tau| <= mu alpha (+ m3 g), after, |q'| < beta, and while sliding tau = g_i.
        gravity = robot.m3 * robot.g if i == 2 else 0.0
        assert row["peak_torque"] == pytest.approx(mu[i] * (alpha + b * beta) + gravity, rel=1e-12)
        assert row["peak_torque_sampled"] <= row["peak_torque"] * (1 + 1e-12)
        assert row["peak_torque_sampled"] > 0.99 * row["peak_torque"]
        for key in ("time_to_cruise", "arrival_time", "switches", "final_error", "peak_torque"):
            assert f"| {fmt(row[key])} |" in md, (i, key)
    # The printed negative betas: the API refuses them, and the printed sign makes y and z
    # slide away. Independent check: the acceleration phase from rest is the mirror image of
    # the correct run's (same time t* to reach |beta|, same distance covered), after which the
    # axis moves away at |beta| until t = 10.
    with pytest.raises(ValueError, match="must be > 0") as exc:
        cs.Axis(2.3, 0.8, -0.3)
    assert nums["rejection"] == str(exc.value)
    assert str(exc.value) in md
    assert [p["name"] for p in nums["printed_sign"]] == ["y", "z"]
    for p in nums["printed_sign"]:
        i = "xyz".index(p["name"])
        b, alpha, beta = rb.EXAMPLE8_B[i], rb.EXAMPLE8_ALPHA[i], rb.EXAMPLE8_BETA[i]
        target = rb.EXAMPLE8_TARGETS[i]
        assert p["beta_printed"] == -beta
        exact = cs.simulate(cs.Axis(b, alpha, beta), (-target, 0.0), 10.0)
        t_star = exact.time_to_cruise
        covered = abs(target) - abs(float(exact.sample(t_star)[0]))
        away = abs(target) + covered + beta * (10.0 - t_star)
        assert p["time_to_cruise_away"] == pytest.approx(t_star, rel=1e-9)
        assert p["error_at_t_end"] == pytest.approx(np.sign(-target) * away, rel=1e-9)
        assert p["euler_error_at_t_end"] == pytest.approx(p["error_at_t_end"], abs=2e-3)
        assert abs(p["error_at_t_end"]) > 2 * abs(target)  # farther away than at the start
        assert f"error {fmt(p['error_at_t_end'])} m" in md
    # Mismatched nominal models: the mapping onto exact axes, recomputed here.
    window = nums["m3_window"]
    assert len(nums["mismatch"]) == 2
    for m in nums["mismatch"]:
        k1, k2, k3 = m["mass_scale"]
        nominal = rb.CartesianRobot(16.18 * k1, 14.562 * k2, 12.944 * k3, m["g_hat"])
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always", Theorem5Warning)
            run = rb.example8(10.0, nominal=nominal, samples=2)
        # The run warns exactly for the axes outside Theorem 5, and the report quotes it.
        assert m["theorem5_warnings"] == [str(w.message) for w in caught]
        assert len(caught) == (0 if m["margin"][2] > 0 else 1)
        for w in m["theorem5_warnings"]:
            assert w.startswith("axis 2 (z)") and w in md
        errors = [float(run.q[-1, i]) - rb.EXAMPLE8_TARGETS[i] for i in range(3)]
        assert m["final_error"] == errors
        assert m["status"] == run.status == "end"
        rho = mu / np.array(
            [nominal.m1 + nominal.m2 + nominal.m3, nominal.m2 + nominal.m3, nominal.m3]
        )
        d3 = k3 * m["g_hat"] - robot.g  # (m3^ g^ - m3 g)/m3
        for i in range(3):
            b, alpha, beta = rb.EXAMPLE8_B[i], rb.EXAMPLE8_ALPHA[i], rb.EXAMPLE8_BETA[i]
            d = d3 if i == 2 else 0.0
            want = (b / rho[i], alpha / rho[i], beta, d)
            np.testing.assert_allclose(m["mapped"][i], want, rtol=1e-12, atol=1e-12)
            margin = (alpha - b * beta) / rho[i] - abs(d)
            assert m["margin"][i] == pytest.approx(margin, rel=1e-9, abs=1e-12)
            if margin > 0:
                exact = cs.simulate(cs.Axis(*want), (-rb.EXAMPLE8_TARGETS[i], 0.0), 10.0)
                assert errors[i] == pytest.approx(float(exact.x[-1, 0]), abs=1e-7)
                assert abs(errors[i]) < 1e-3  # the final error survives
            else:
                with pytest.raises(ValueError, match="alpha"):
                    cs.Axis(*want)
                assert abs(errors[i]) > 1.0  # Theorem 5 broken: z drifts away
        assert (window[0] < k3 < window[1]) == (m["margin"][2] > 0)
    # The window's ends are where the mapped axis 3's margin vanishes.
    for k in window:
        assert (0.6 - 1.0 * 0.1) * k == pytest.approx(abs(k * nums["m3_window_g_hat"] - 9.81))
    assert [m["margin"][2] > 0 for m in nums["mismatch"]] == [True, False]
    # Far outside (nominal masses (8, 7, 6) kg): z falls away with status 'end', and the run
    # warns (the core's rule names z only).
    far = nums["far_mismatch"]
    assert far["masses"] == [8.0, 7.0, 6.0] and far["status"] == "end"
    assert far["z_final"] == pytest.approx(-84.6, abs=0.05)
    assert [v[0] for v in far["violations"]] == [2]
    assert far["theorem5_warnings"] == [
        f"{v[1]} (pass strict=True to refuse such a run)" for v in far["violations"]
    ]
    assert f"z ends at {fmt(far['z_final'])} m" in md


# -- the digital steps: recomputed through cruise_smc.digital and independently ------------
TORSIONAL_B, TORSIONAL_ALPHA = 0.05 / 0.0206, 0.1 / 0.0206


def metrics_dict(m: dg.DigitalMetrics) -> dict[str, Any]:
    return {k: getattr(m, k) for k in dg.DigitalMetrics.__dataclass_fields__}


def assert_same_metrics(got: dict[str, Any], m: dg.DigitalMetrics) -> None:
    want = metrics_dict(m)
    assert got.keys() == want.keys()
    for k, v in want.items():
        g = math.nan if got[k] is None else got[k]
        assert g == pytest.approx(v, rel=1e-15, abs=0, nan_ok=True), k


def test_report_numbers_example10(default_run: tuple[Path, str], torsional: cs.Axis) -> None:
    out, _ = default_run
    md = (out / "report.md").read_text(encoding="utf-8")
    nums = json.loads((out / "numbers.json").read_text())["example10"]
    h = 4.42e-3
    assert (nums["period"], nums["counts_per_rev"]) == (h, 16000)
    tr = dg.example10()
    m = tr.metrics()
    assert nums["samples"] == len(tr) == math.ceil(5.0 / h)
    assert_same_metrics(nums["digital"], m)
    # Until the estimate reaches -beta the relay holds u = -alpha, so the true speed follows
    # the closed form x2(t) = c + (1.5 - c) exp(-b t), c = -alpha/b: the first sample inside
    # the band |x2 + 1| <= 0.1 is ceil(t_band/h) h.
    b, alpha = TORSIONAL_B, TORSIONAL_ALPHA
    c = -alpha / b
    t_band = math.log((1.5 - c) / (-0.9 - c)) / b
    assert nums["continuous_time_to_band"] == pytest.approx(t_band, rel=1e-14)
    assert m.time_to_cruise == pytest.approx(math.ceil(t_band / h) * h, rel=1e-12)
    assert f"| {fmt(m.time_to_cruise)} | {fmt(t_band)} |" in md
    # The cruise-speed error from the arrays: |x2 + beta sgn(x1)| from the cruise sample while
    # sgn(x1) holds.
    k0 = int(np.argmin(np.abs(tr.t - m.time_to_cruise)))
    s0 = np.sign(tr.x[k0, 0])
    k1 = k0 + int(np.argmax(np.sign(tr.x[k0:, 0]) != s0))
    err = np.abs(tr.x[k0:k1, 1] + s0)
    assert nums["digital"]["cruise_rms"] == pytest.approx(np.sqrt(np.mean(err**2)), rel=1e-9)
    assert nums["digital"]["cruise_max"] == pytest.approx(np.max(err), rel=1e-12)
    assert f"| {fmt(m.cruise_rms)} | 0 |" in md
    # Switching frequency: relay sign changes over [2.5, 5] s, from the relay array.
    late = tr.relay[tr.t >= 2.5]
    nz = late[late != 0]
    assert m.switching_frequency == pytest.approx(np.count_nonzero(np.diff(nz)) / 2.5, rel=1e-12)
    cont = cs.simulate(torsional, (0.5, 1.5), 5.0)
    sw = cont.t[cont.kind == "switch"]
    assert nums["continuous_switching_frequency"] == np.count_nonzero(sw >= 2.5) / 2.5
    assert nums["continuous_time_to_cruise"] == cont.time_to_cruise
    # The observer poles: roots of l² + (k1 + b) l + k1 b + k2, and exp(l h).
    k1g, k2g = 122.57, 3450.0
    poles = np.sort(np.roots([1.0, k1g + b, k1g * b + k2g]).real)
    np.testing.assert_allclose(nums["observer_poles"], poles, rtol=1e-12)
    np.testing.assert_allclose(nums["observer_poles_discrete"], np.sort(np.exp(poles * h)))
    # The h-scaling law, evaluated independently, and the measured ultimate bounds over 20 s.
    law_p, law_v = 3 * alpha * h / (4 * b), alpha * math.sqrt(3 * h / (2 * b))
    assert nums["law_position"] == pytest.approx(law_p, rel=1e-14)
    assert nums["law_velocity"] == pytest.approx(law_v, rel=1e-14)
    setup = dg.simulate(
        torsional, (0.5, 1.5), 20.0, period=h, observer="discrete", counts_per_rev=16000, seed=0
    ).metrics()
    ideal = dg.simulate(torsional, (0.5, 1.5), 20.0, period=h, observer="ideal").metrics()
    assert_same_metrics(nums["ultimate"], setup)
    assert_same_metrics(nums["ultimate_ideal"], ideal)
    for mm in (setup, ideal):  # the window rule: the bounds stopped shrinking
        assert abs(mm.position_ratio - 1) < 0.02 and abs(mm.velocity_ratio - 1) < 0.02
    assert 0.9 < ideal.position_bound / law_p < 1.8  # the ranges of docs/theory
    assert 0.9 < ideal.velocity_bound / law_v < 1.4
    assert nums["ideal_velocity_over_law"] == pytest.approx(ideal.velocity_bound / law_v)
    for v in (law_p, law_v, setup.position_bound, ideal.velocity_bound):
        assert f"| {fmt(v)} |" in md
    # Over [0, 5] s the cycle still shrinks (the report says so from the ratio).
    assert m.position_ratio < 0.9 and f"{fmt(m.position_ratio)} and" in md
    assert [tuple(r["x0"]) for r in nums["starts"]] == list(FIG8_STARTS)


def test_report_numbers_example11_digital(
    default_run: tuple[Path, str], torsional: cs.Axis
) -> None:
    out, _ = default_run
    md = (out / "report.md").read_text(encoding="utf-8")
    nums = json.loads((out / "numbers.json").read_text())["example11_digital"]
    tr = dg.example11()
    m = tr.metrics()
    assert_same_metrics(nums["digital"], m)
    # The whole horizon at one sample per period, no blow-up: at most one switch per sample.
    assert nums["samples"] == len(tr) == math.ceil(20.0 / 4.42e-3)
    nz = tr.relay[tr.relay != 0]
    assert m.n_switches == int(np.count_nonzero(np.diff(nz))) <= len(tr)
    e1 = np.cos(tr.t) - tr.x[:, 0]
    late = tr.t >= 10.0
    assert m.position_bound == pytest.approx(np.max(np.abs(e1[late])), rel=1e-12)
    assert m.position_bound < 0.02 and abs(m.final_e1) < 0.02
    outside = np.flatnonzero(np.abs(e1) > m.position_bound * (1 + 1e-12))
    assert nums["time_within_ultimate"] == pytest.approx(float(tr.t[outside[-1] + 1]))
    assert f"| {fmt(m.position_bound)}; {fmt(m.position_ratio)} |" in md
    # The continuous run of the same example stops early at its settling certificate.
    cont = cs.simulate(torsional, (0.0, 0.0), 20.0, target=cs.Reference.cosine(), settle_tol=1e-9)
    assert nums["continuous_status"] == cont.status == "settled"
    assert nums["continuous_t_stop"] == float(cont.t[-1]) < 20.0
    assert nums["continuous_switches"] == cont.n_switches > 10 * m.n_switches


def test_report_numbers_digital_sweep(default_run: tuple[Path, str], torsional: cs.Axis) -> None:
    out, _ = default_run
    md = (out / "report.md").read_text(encoding="utf-8")
    nums = json.loads((out / "numbers.json").read_text())["digital_sweep"]
    n, seed = nums["runs"], nums["seed"]
    assert n == 200 and nums["law_valid"] == nums["defects_valid"] == n
    base = {"x1": 0.5, "x2": 1.5, "b": torsional.b, "alpha": torsional.alpha, "beta": 1.0}
    law = dg.monte_carlo(
        dict(base, period=Uniform(5e-4, 8e-3), observer="ideal"),
        n,
        seed=seed,
        t_end=10.0,
        method="lhs",
    )
    h = law.inputs["period"]
    p = np.polyfit(np.log(h), np.log(law.metrics["position_bound"]), 1)[0]
    q = np.polyfit(np.log(h), np.log(law.metrics["velocity_bound"]), 1)[0]
    assert nums["position_exponent"] == pytest.approx(p, rel=1e-12)
    assert nums["velocity_exponent"] == pytest.approx(q, rel=1e-12)
    assert abs(p - 1.0) < 0.15 and abs(q - 0.5) < 0.1  # the energy-balance law
    assert f"position {fmt(p)} (law 1)" in md
    ratio = law.metrics["velocity_bound"] / (TORSIONAL_ALPHA * np.sqrt(1.5 * h / TORSIONAL_B))
    np.testing.assert_allclose(nums["velocity_over_law"], np.quantile(ratio, (0.05, 0.5, 0.95)))
    defects = dg.monte_carlo(
        dict(
            base,
            period=Uniform(5e-4, 8e-3),
            coulomb=Uniform(0.0, 0.2),
            observer="discrete",
            counts_per_rev=16000,
        ),
        n,
        seed=seed,
        t_end=10.0,
        method="lhs",
    )
    fc, hd = defects.inputs["coulomb"], defects.inputs["period"]
    fast = defects.metrics["switching_frequency"] > 0.5 / hd
    assert nums["sample_rate_runs"] == int(np.count_nonzero(fast))
    # Captured in the zero count: a speed relay switching at every sample, |x2| ~ alpha h/2,
    # |x1| ~ q/2.
    v_fast = defects.metrics["velocity_bound"][fast] / (0.5 * TORSIONAL_ALPHA * hd[fast])
    assert nums["sample_rate_velocity_over_half_alpha_h"] == pytest.approx(np.median(v_fast))
    assert abs(np.median(v_fast) - 1.0) < 0.1
    assert 0.5 < nums["sample_rate_position_over_half_quantum"] < 1.5
    rows = nums["coulomb_bins"]
    assert sum(r["runs"] for r in rows) == n
    for r in rows:
        lo, hi = r["coulomb"]
        sel = (fc >= lo) & ((fc < hi) if hi < 0.2 else (fc <= hi))
        assert r["runs"] == int(np.count_nonzero(sel))
        assert r["sample_rate_fraction"] == pytest.approx(np.mean(fast[sel]))
        law_v = TORSIONAL_ALPHA * np.sqrt(1.5 * hd[sel] / TORSIONAL_B)
        med = np.median(defects.metrics["velocity_bound"][sel] / law_v)
        assert r["median_velocity_over_law"] == pytest.approx(med, rel=1e-12)
        assert f"| {fmt(r['median_velocity_over_law'])} |" in md


def test_markdown_cells_escape_bars(default_run: tuple[Path, str]) -> None:
    out, _ = default_run
    md = (out / "report.md").read_text(encoding="utf-8")
    assert "| \\|x1\\| bound (rad) |" in md  # a literal |x1| does not split the cell
    # Every row of a table has as many cells as its header.
    counts: list[int] = []
    for line in [*md.splitlines(), ""]:
        if line.startswith("|"):
            counts.append(line.replace("\\|", "").count("|"))
        elif counts:
            assert len(set(counts)) == 1, counts
            counts = []


def test_reproduce_quick_subset_through_the_module(tmp_path: Path) -> None:
    proc = run(
        "reproduce",
        "--quick",
        "--no-progress",
        "--out",
        str(tmp_path / "new" / "r"),  # the folder is created with its parents
        "--steps",
        "example9",
        "basins",
    )
    assert proc.returncode == 0, proc.stderr
    assert sorted(p.name for p in (tmp_path / "new" / "r").glob("*.png")) == [
        "fig2b_basins.png",
        "fig7_torsional.png",
    ]
    for name in ("fig2b_basins.png", "fig7_torsional.png"):
        assert_png(tmp_path / "new" / "r" / name)
    nums = json.loads((tmp_path / "new" / "r" / "numbers.json").read_text())
    assert set(nums) == {"example9", "basins"}
    md = (tmp_path / "new" / "r" / "report.md").read_text()
    assert "(--quick sizes)" in md
    assert f"Engines: {ENGINE_EXACT} for example9, basins." in md  # only the steps run
    assert ENGINE_ROBOT not in md and ENGINE_DIGITAL not in md


def test_reproduce_quick_digital_steps(tmp_path: Path) -> None:
    out = tmp_path / "q"
    assert (
        main(
            [
                "reproduce",
                "--quick",
                "--no-progress",
                "--out",
                str(out),
                "--steps",
                "digital_sweep",
                "example10",
            ]
        )
        == 0
    )
    assert sorted(p.name for p in out.glob("*.png")) == [
        "digital_sweep.png",
        "fig10_digital_phase.png",
        "fig9_digital.png",
    ]
    for p in out.glob("*.png"):
        assert_png(p)
    nums = json.loads((out / "numbers.json").read_text())
    assert list(nums) == ["digital_sweep", "example10"]  # the order asked for
    assert nums["digital_sweep"]["runs"] == 48
    assert nums["example10"]["samples"] == 1132  # the run itself does not shrink
    md = (out / "report.md").read_text()
    assert f"Engines: {ENGINE_DIGITAL} for digital_sweep, example10." in md
    assert md.count(f"*Engine: {ENGINE_DIGITAL}.*") == 2 and ENGINE_EXACT not in md


# -- simulate -------------------------------------------------------------------------------
def read_events(path: Path) -> list[dict[str, str]]:
    with path.open(newline="") as fh:
        return list(csv.DictReader(fh))


def test_simulate_prints_events_and_writes_csv_and_plot(tmp_path: Path, torsional: cs.Axis) -> None:
    csv_path, png = tmp_path / "ev.csv", tmp_path / "tr.png"
    proc = subprocess.run(
        [
            script(),
            "simulate",
            "--x0",
            "0.5",
            "1.5",
            "--t-end",
            "5",
            "--csv",
            str(csv_path),
            "--plot",
            str(png),
            "--print-events",
            "1000",
        ],
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )
    assert proc.returncode == 0, proc.stderr
    tr = cs.simulate(torsional, (0.5, 1.5), 5.0)
    rows = read_events(csv_path)
    assert len(rows) == len(tr) == 76
    for i, row in enumerate(rows):
        assert float(row["t"]) == tr.t[i] and float(row["x1"]) == tr.x[i, 0]
        assert float(row["x2"]) == tr.x[i, 1] and float(row["e1"]) == tr.e[i, 0]
        assert (row["kind"], row["mode"]) == (tr.kind[i], tr.mode[i])
    assert_png(png)
    lines = proc.stdout.splitlines()
    assert lines[1].split() == ["t", "[s]", "x1", "x2", "kind", "->", "mode"]
    events = lines[2 : 2 + 76]
    assert [line.split()[-3:] for line in events] == [
        [k, "->", m] for k, m in zip(tr.kind, tr.mode, strict=True)
    ]
    assert [float(line.split()[0]) for line in events] == pytest.approx(tr.t, rel=1e-14)
    assert "status end: 76 events, 72 switches" in proc.stdout


def test_simulate_units_and_tracking(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    phys = tmp_path / "phys.csv"
    code = main(
        [
            "simulate",
            "--inertia",
            "0.0206",
            "--damping",
            "0.05",
            "--torque",
            "0.1",
            "--cruise-speed",
            "1",
            "--x0",
            "0.5",
            "1.5",
            "--t-end",
            "5",
            "--csv",
            str(phys),
        ]
    )
    assert code == 0
    default = tmp_path / "default.csv"
    assert main(["simulate", "--t-end", "5", "--csv", str(default)]) == 0
    assert phys.read_text() == default.read_text()

    axis_csv = tmp_path / "axis.csv"
    assert (
        main(
            [
                "simulate",
                "--b",
                "2",
                "--alpha",
                "5",
                "--beta",
                "1",
                "--d",
                "0.5",
                "--x0",
                "-1",
                "0",
                "--target",
                "0.5",
                "--settle-tol",
                "1e-3",
                "--csv",
                str(axis_csv),
            ]
        )
        == 0
    )
    tr = cs.simulate(cs.Axis(2.0, 5.0, 1.0, 0.5), (-1.0, 0.0), target=0.5, settle_tol=1e-3)
    rows = read_events(axis_csv)
    assert [float(r["t"]) for r in rows] == tr.t.tolist()
    assert rows[-1]["kind"] == "settled"

    track = tmp_path / "track.csv"
    assert (
        main(
            [
                "simulate",
                "--x0",
                "0",
                "0",
                "--track-cosine",
                "1",
                "1",
                "--t-end",
                "3",
                "--csv",
                str(track),
                "--print-events",
                "4",
            ]
        )
        == 0
    )
    out = capsys.readouterr().out
    assert "events not shown" in out
    trc = cs.simulate(
        cs.Axis.from_physical(0.0206, 0.05, 0.1, 1.0), (0.0, 0.0), 3.0, target=cs.Reference.cosine()
    )
    rows = read_events(track)
    assert [float(r["x1"]) for r in rows] == trc.x[:, 0].tolist()


# -- basin ----------------------------------------------------------------------------------
def test_basin_writes_png_and_npz(tmp_path: Path, torsional: cs.Axis) -> None:
    png, npz = tmp_path / "m.png", tmp_path / "m.npz"
    proc = run(
        "basin",
        "--n",
        "121",
        "81",
        "--x1",
        "-2",
        "2",
        "--x2",
        "-3",
        "3",
        "--png",
        str(png),
        "--npz",
        str(npz),
    )
    assert proc.returncode == 0, proc.stderr
    assert_png(png)
    with np.load(npz) as z:
        gx, gy = np.linspace(-2, 2, 121), np.linspace(-3, 3, 81)
        np.testing.assert_array_equal(z["x1"], gx)
        np.testing.assert_array_equal(z["x2"], gy)
        want = cs.classify_analytic(torsional, gx[None, :], gy[:, None])
        np.testing.assert_array_equal(z["labels"], want)
        np.testing.assert_array_equal(z["params"], torsional.params)
        assert str(z["method"]) == "simulate"
    frac = np.count_nonzero(want == cs.Basin.T) / want.size
    assert f"T        {frac:.6f}" in proc.stdout


# -- sweep ----------------------------------------------------------------------------------
CONFIG = """
n = 5000
seed = 11
method = "random"

[inputs]
x1 = {uniform = [-2, 2]}
x2 = 0.0
b = {relative = 0.3, nominal = 2.427}
alpha = {normal = [4.854, 0.2]}
beta = 1.0

[run]
t_end = 10.0
settle_tol = 0.01
"""
SPEC = {
    "x1": Uniform(-2, 2),
    "x2": 0.0,
    "b": relative(2.427, 0.3),
    "alpha": Normal(4.854, 0.2),
    "beta": 1.0,
}


@pytest.fixture(scope="module")
def expected_sweep() -> Any:
    sweep = monte_carlo(SPEC, 5000, seed=11, t_end=10.0, settle_tol=0.01, progress=False)
    return sweep.to_pandas().reset_index(drop=True)


def check_table(df: Any, want: Any) -> None:
    assert list(df.columns) == list(want.columns)
    for col in want.columns:
        np.testing.assert_array_equal(
            np.asarray(df[col], dtype=np.float64),
            np.asarray(want[col], dtype=np.float64),
            err_msg=col,
        )


@pytest.mark.parametrize("suffix", [".parquet", ".csv", ".nc"])
def test_sweep_outputs(tmp_path: Path, suffix: str, expected_sweep: Any) -> None:
    pd = pytest.importorskip("pandas")
    cfg = tmp_path / "sweep.toml"
    cfg.write_text(CONFIG)
    out = tmp_path / f"out{suffix}"
    code = main(["sweep", str(cfg), "--out", str(out), "--no-progress"])
    assert code == 0
    df = read_outcomes(out)
    check_table(df, expected_sweep)
    pd.testing.assert_frame_equal(df, expected_sweep)  # and the dtypes


def test_sweep_yaml_and_output_from_config(
    tmp_path: Path, expected_sweep: Any, capsys: pytest.CaptureFixture[str]
) -> None:
    pytest.importorskip("pandas")
    pytest.importorskip("yaml")
    cfg = tmp_path / "sweep.yaml"
    cfg.write_text(
        "n: 5000\nseed: 11\noutput: res.csv\ninputs:\n  x1: {uniform: [-2, 2]}\n  x2: 0.0\n"
        "  b: {relative: 0.3, nominal: 2.427}\n  alpha: {normal: [4.854, 0.2]}\n  beta: 1.0\n"
        "run:\n  t_end: 10.0\n  settle_tol: 0.01\n"
    )
    proc = run("sweep", str(cfg), "--no-progress", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    check_table(read_outcomes(tmp_path / "res.csv"), expected_sweep)
    sweep = monte_carlo(SPEC, 5000, seed=11, t_end=10.0, settle_tol=0.01, progress=False)
    assert str(sweep.basin_fractions()[cs.Basin.GAMMA_R]) in proc.stdout
    capsys.readouterr()


def test_sweep_on_dask(tmp_path: Path, expected_sweep: Any) -> None:
    distributed = pytest.importorskip("distributed")
    pytest.importorskip("pandas")
    cfg = tmp_path / "sweep.toml"
    cfg.write_text(CONFIG.replace("[run]", "[run]\nchunk_size = 1024"))
    with distributed.LocalCluster(
        n_workers=1, threads_per_worker=2, processes=False, protocol="tcp", dashboard_address=None
    ) as cluster:
        code = main(
            [
                "sweep",
                str(cfg),
                "--out",
                str(tmp_path / "d.parquet"),
                "--no-progress",
                "--dask",
                cluster.scheduler_address,
            ]
        )
    assert code == 0
    check_table(read_outcomes(tmp_path / "d.parquet"), expected_sweep)


DIGITAL_CONFIG = """
engine = "digital"
n = 48
seed = 7
method = "lhs"

[inputs]
x1 = 0.5
x2 = 1.5
b = 2.427
alpha = 4.854
beta = 1.0
period = {uniform = [1e-3, 8e-3]}
coulomb = {uniform = [0.0, 0.2]}
counts_per_rev = 16000
noise_std = 1e-4
observer = "discrete"

[run]
t_end = 4.0
gain = [122.57, 3450.0]
window = 0.4
chunk_size = 10
"""


@pytest.mark.parametrize("suffix", [".parquet", ".csv", ".nc"])
def test_sweep_digital(tmp_path: Path, suffix: str, capsys: pytest.CaptureFixture[str]) -> None:
    pd = pytest.importorskip("pandas")
    cfg = tmp_path / "digital.toml"
    cfg.write_text(DIGITAL_CONFIG)
    out = tmp_path / f"d{suffix}"
    assert main(["sweep", str(cfg), "--out", str(out)]) == 0  # no bar: the engine has none
    spec = {
        "x1": 0.5,
        "x2": 1.5,
        "b": 2.427,
        "alpha": 4.854,
        "beta": 1.0,
        "period": Uniform(1e-3, 8e-3),
        "coulomb": Uniform(0.0, 0.2),
        "counts_per_rev": 16000,
        "noise_std": 1e-4,
        "observer": "discrete",
    }
    want = dg.monte_carlo(spec, 48, seed=7, t_end=4.0, method="lhs", window=0.4)
    assert np.all(want.status == 0)
    if suffix == ".nc":
        xr = pytest.importorskip("xarray")
        with xr.open_dataset(out) as ds:
            assert ds.attrs["method"] == "lhs"
    df = read_outcomes(out, "digital")
    check_table(df, want.to_pandas())
    assert list(df.columns[:2]) == ["period", "coulomb"]
    stdout = capsys.readouterr().out
    assert "48/48 valid runs (seed 7, lhs)" in stdout
    q = want.quantiles("position_bound")
    assert f"50% {q[1]:.4g}" in stdout
    # --n overrides the config's n; a row's metrics are those of its single run.
    assert main(["sweep", str(cfg), "--out", str(tmp_path / "n.csv"), "--n", "5"]) == 0
    small = pd.read_csv(tmp_path / "n.csv")
    assert len(small) == 5
    i = 3
    tr = dg.simulate(
        cs.Axis(2.427, 4.854, 1.0),
        (0.5, 1.5),
        4.0,
        period=float(small["period"][i]),
        coulomb=float(small["coulomb"][i]),
        counts_per_rev=16000,
        noise_std=1e-4,
        seed=int(_noise_seeds(7, i, i + 1)[0]),
    )
    assert tr.metrics(window=0.4).velocity_bound == small["velocity_bound"][i]


# -- errors: one line, non-zero -----------------------------------------------------------
BAD_CONFIG = "n = 10\n[inputs]\nx1 = 0.5\nx2 = 0.0\nb = 1.0\nalpha = 5.0\nbeta = 1.0\n"


@pytest.mark.parametrize(
    ("args", "status", "needle"),
    [
        (["simulate", "--b", "1", "--alpha", "0.5", "--beta", "1", "--t-end", "1"], 1, "alpha"),
        (["simulate", "--t-end", "-1"], 1, "t_end"),
        (["simulate", "--settle-tol", "0"], 1, "settle_tol"),
        (
            [
                "simulate",
                "--inertia",
                "-1",
                "--damping",
                "0.05",
                "--torque",
                "0.1",
                "--cruise-speed",
                "1",
                "--t-end",
                "1",
            ],
            1,
            "inertia",
        ),
        (["simulate", "--b", "1", "--inertia", "1", "--t-end", "1"], 2, "not both"),
        (["simulate", "--b", "1", "--t-end", "1"], 2, "--alpha --beta"),
        (["simulate"], 2, "--t-end or --settle-tol"),
        (["simulate", "--x0", "1", "--t-end", "1"], 2, "--x0"),
        (["simulate", "--t-end", "abc"], 2, "--t-end"),
        (["simulate", "--t-end", "1", "--max-events", "-3"], 1, "max_events"),
        (["simulate", "--t-end", "1", "--target", "1", "--track-cosine", "1", "1"], 2, "both"),
        (["fly"], 2, "invalid choice"),
        ([], 2, "required"),
        (["basin", "--n", "1"], 1, "--n"),
        (["basin", "--x1", "2", "1"], 1, "--x1"),
        (["basin", "--threads", "0"], 1, "threads"),
        (["simulate", "--t-end", "1", "--print-events", "-1"], 1, "--print-events"),
        (["reproduce", "--steps", "nope", "--out", "{tmp}/r"], 1, "unknown steps"),
        (["reproduce", "--quick", "--out", "{tmp}/bad.toml"], 1, "bad.toml"),
        (["sweep", "{tmp}/missing.toml", "--out", "{tmp}/o.csv"], 1, "missing.toml: no such file"),
        (["sweep", "{tmp}/missing.yaml", "--out", "{tmp}/o.csv"], 1, "missing.yaml: no such file"),
        (["sweep", "{tmp}/binary.toml", "--out", "{tmp}/o.csv"], 1, "binary.toml: not a text file"),
        (["sweep", "{tmp}/bad.toml", "--out", "{tmp}/o.xlsx"], 1, ".parquet"),
        (["sweep", "{tmp}/bad.toml"], 2, "--out"),
        (["sweep", "{tmp}/typo.toml", "--out", "{tmp}/o.csv"], 1, "inputs.b"),
        (["sweep", "{tmp}/broken.toml", "--out", "{tmp}/o.csv"], 1, "invalid TOML"),
        (["sweep", "{tmp}/bad.json", "--out", "{tmp}/o.csv"], 1, ".toml"),
        (
            ["sweep", "{tmp}/engine.toml", "--out", "{tmp}/o.csv"],
            1,
            "engine.toml: engine: Input should be 'exact' or 'digital'",
        ),
        (["sweep", "{tmp}/d_settle.toml", "--out", "{tmp}/o.csv"], 1, "settle_tol"),
        (
            ["sweep", "{tmp}/d_no_t_end.toml", "--out", "{tmp}/o.csv"],
            1,
            "run.t_end: required by the",
        ),
        (["sweep", "{tmp}/d_observer.toml", "--out", "{tmp}/o.csv"], 1, "inputs.observer"),
        (["sweep", "{tmp}/d_measure.toml", "--out", "{tmp}/o.csv"], 1, "run.measure"),
        (["sweep", "{tmp}/d_gain.toml", "--out", "{tmp}/o.csv"], 1, "run.gain"),
        (["sweep", "{tmp}/exact_period.toml", "--out", "{tmp}/o.csv"], 1, "exact engine"),
        (["sweep", "{tmp}/d_period.toml", "--out", "{tmp}/o.csv"], 1, "none of the 10"),
        (
            ["sweep", "{tmp}/b_negative.toml", "--out", "{tmp}/o.csv", "--no-progress"],
            1,
            "none of the 10 exact runs is valid (status 4)",
        ),
        (["sweep", "{tmp}/d_valid.toml", "--out", "{tmp}/o.csv", "--no-progress"], 2, "digital"),
        (["basin", "--n", "3", "4", "5"], 2, "--n takes N or NX NY, got 3 values"),
        (["sweep", "{tmp}/d_const_period.toml", "--out", "{tmp}/o.csv"], 1, "period: the"),
        (["sweep", "{tmp}/d_choice.toml", "--out", "{tmp}/o.csv"], 1, "inputs.delay.choice"),
    ],
)
def test_errors_are_one_line(
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
    args: list[str],
    status: int,
    needle: str,
) -> None:
    (tmp_path / "bad.toml").write_text(BAD_CONFIG)
    (tmp_path / "bad.json").write_text("{}")
    (tmp_path / "typo.toml").write_text(BAD_CONFIG.replace("b = 1.0", "b = {unifrom = [1, 2]}"))
    (tmp_path / "broken.toml").write_text("n = = 3")
    (tmp_path / "binary.toml").write_bytes(bytes(range(256)))
    digital = "engine = 'digital'\n" + BAD_CONFIG + "[run]\nt_end = 1.0\n"
    files = {
        "engine.toml": "engine = 'analog'\n" + BAD_CONFIG,
        "d_settle.toml": digital + "settle_tol = 0.1\n",
        "d_no_t_end.toml": digital.replace("t_end = 1.0", "window = 0.5"),
        "d_observer.toml": digital.replace("[run]", "observer = 'kalman'\n[run]"),
        "d_measure.toml": digital + "measure = 'shaft'\n",
        "d_gain.toml": digital + "gain = [1.0]\n",
        "exact_period.toml": BAD_CONFIG + "period = 0.001\n",
        "d_period.toml": digital.replace("[run]", "period = {uniform = [-2e-3, -1e-3]}\n[run]"),
        "d_const_period.toml": digital.replace("[run]", "period = -0.001\n[run]"),
        "d_choice.toml": digital.replace("[run]", "delay = {choice = ['yes']}\n[run]"),
        "b_negative.toml": BAD_CONFIG.replace("b = 1.0", "b = -1.0") + "[run]\nt_end = 1.0\n",
        "d_valid.toml": digital,
    }
    for name, text in files.items():
        (tmp_path / name).write_text(text)
    argv = [a.replace("{tmp}", str(tmp_path)) for a in args]
    assert main(argv) == status
    err = capsys.readouterr().err
    line = one_error_line(err)
    assert needle in line, line
    assert not (tmp_path / "o.csv").exists()  # nothing written on an error


def test_exact_sweep_with_some_invalid_rows_still_runs(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """The all-invalid guard refuses only a sweep with no valid row: with b drawn in
    [-1, 1], the rows with b <= 0 are flagged (status 4) and the fractions use the others."""
    pd = pytest.importorskip("pandas")
    cfg = tmp_path / "mixed.toml"
    cfg.write_text(
        BAD_CONFIG.replace("n = 10", "n = 40\nseed = 3").replace(
            "b = 1.0", "b = {uniform = [-1, 1]}"
        )
        + "[run]\nt_end = 10.0\n"
    )
    out = tmp_path / "m.csv"
    assert main(["sweep", str(cfg), "--out", str(out), "--no-progress"]) == 0
    df = pd.read_csv(out)
    invalid = np.asarray(df["status"] == 4)
    np.testing.assert_array_equal(invalid, np.asarray(df["b"] <= 0))
    assert 0 < invalid.sum() < 40
    decided = ~invalid & np.asarray(df["basin"] != 255)
    t = np.count_nonzero(decided & np.asarray(df["basin"] == int(cs.Basin.T)))
    stdout = capsys.readouterr().out
    assert f"T        {t / decided.sum():.4f}" in stdout
    # How many are invalid, why, and what the fractions count.
    n_bad, n_ok = int(invalid.sum()), int((~invalid).sum())
    assert "cruise-smc sweep: 40/40 samples (seed 3, random)" in stdout
    assert (
        f"  INVALID  {n_bad} of 40 samples (status 4, NaN outcomes) break a rule: b > 0 "
        f"({n_bad}); the fractions count the {n_ok} valid samples only"
    ) in stdout
    assert f"/{int(decided.sum())})" in stdout.split("T        ")[1]
    if decided.sum() < n_ok:
        assert f"UNDECIDED {n_ok - int(decided.sum())} of the {n_ok} valid samples" in stdout
    else:
        assert "UNDECIDED" not in stdout


def test_a_sweep_without_invalid_rows_prints_no_invalid_line(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    cfg = tmp_path / "ok.toml"
    cfg.write_text(
        BAD_CONFIG.replace("x1 = 0.5", "x1 = {uniform = [-1, 1]}") + "[run]\nt_end = 1.0\n"
    )
    assert main(["sweep", str(cfg), "--out", str(tmp_path / "ok.csv"), "--no-progress"]) == 0
    stdout = capsys.readouterr().out
    assert "10/10 samples" in stdout and "INVALID" not in stdout


# -- checks before the work ---------------------------------------------------------------
def forbid_work(monkeypatch: pytest.MonkeyPatch) -> None:
    """Make every engine entry point of the CLI fail the test if it is called."""

    def ran(*args: Any, **kwargs: Any) -> Any:
        raise AssertionError("the work ran before the check")

    monkeypatch.setattr(cli_simulate, "simulate", ran)
    monkeypatch.setattr(cli_basin, "basin_map", ran)
    monkeypatch.setattr("cruise_smc.montecarlo.monte_carlo", ran)
    monkeypatch.setattr(dg, "monte_carlo", ran)


@pytest.mark.parametrize(
    ("args", "needle"),
    [
        (["sweep", "{tmp}/c.toml", "--out", "{tmp}/nodir/o.csv"], "--out {tmp}/nodir/o.csv"),
        (["sweep", "{tmp}/d.toml", "--out", "{tmp}/nodir/o.nc"], "--out {tmp}/nodir/o.nc"),
        (["sweep", "{tmp}/out_in_config.toml"], "config output {tmp}/nodir/o.parquet"),
        (["simulate", "--t-end", "1", "--csv", "{tmp}/nodir/e.csv"], "--csv {tmp}/nodir"),
        (["simulate", "--t-end", "1", "--plot", "{tmp}/nodir/p.png"], "--plot {tmp}/nodir"),
        (["basin", "--npz", "{tmp}/nodir/m.npz"], "--npz {tmp}/nodir/m.npz"),
        (["basin", "--npz", "{tmp}/ok.npz", "--png", "{tmp}/nodir/m.png"], "--png {tmp}/nodir"),
    ],
)
def test_missing_output_folder_fails_before_the_work(
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
    monkeypatch: pytest.MonkeyPatch,
    args: list[str],
    needle: str,
) -> None:
    (tmp_path / "c.toml").write_text(CONFIG)
    (tmp_path / "d.toml").write_text(DIGITAL_CONFIG)
    (tmp_path / "out_in_config.toml").write_text(
        f"output = '{tmp_path}/nodir/o.parquet'\n" + CONFIG
    )
    forbid_work(monkeypatch)
    assert main([a.replace("{tmp}", str(tmp_path)) for a in args]) == 1
    line = one_error_line(capsys.readouterr().err)
    assert needle.replace("{tmp}", str(tmp_path)) in line, line
    assert f"the folder {tmp_path / 'nodir'} does not exist" in line
    assert sorted(p.name for p in tmp_path.iterdir()) == [
        "c.toml",
        "d.toml",
        "out_in_config.toml",
    ]  # nothing written (in particular not ok.npz)


def test_output_path_rules(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    forbid_work(monkeypatch)
    (tmp_path / "file.txt").write_text("")
    cases = [
        (["basin", "--npz", f"{tmp_path}/file.txt/m.npz"], f"{tmp_path}/file.txt is not a folder"),
        (["basin", "--png", str(tmp_path)], f"--png {tmp_path}: is a folder, not a file"),
        (["reproduce", "--out", f"{tmp_path}/file.txt"], "exists and is not a folder"),
    ]
    for args, needle in cases:
        assert main(args) == 1
        assert needle in one_error_line(capsys.readouterr().err)
    # An unwritable folder (root may write anywhere, so os.access stands in for the OS).
    monkeypatch.setattr(cli_base.os, "access", lambda *a, **k: False)
    assert main(["simulate", "--t-end", "1", "--csv", f"{tmp_path}/e.csv"]) == 1
    assert f"the folder {tmp_path} is not writable" in one_error_line(capsys.readouterr().err)
    assert main(["reproduce", "--out", str(tmp_path)]) == 1
    assert f"--out {tmp_path}: the folder is not writable" in one_error_line(
        capsys.readouterr().err
    )
    assert sorted(p.name for p in tmp_path.iterdir()) == ["file.txt"]


def test_huge_sizes_fail_upfront_without_traceback(tmp_path: Path) -> None:
    """Sizes beyond the memory limit: one line naming --n, the bytes needed and the limit."""
    limit = cli_base.memory_limit()
    if limit is None:  # pragma: no cover - an OS without sysconf
        pytest.skip("this OS does not report its physical memory")
    proc = run("basin", "--n", "100000")
    assert proc.returncode == 1, proc.stderr
    line = one_error_line(proc.stderr)
    # Per cell at least: x1 and x2 broadcast (2 x 8 bytes), the labels (1) and the batch
    # outputs: basin, status (uint8), n_switches (uint64) and 7 float64 columns = 66.
    assert line.startswith("cruise-smc: error: --n: a 100000 x 100000 basin map needs at least")
    assert f"{1e10 * 83:.3g} bytes" in line and "(10000000000 cells x 83 bytes)" in line
    assert f"this machine's {limit:.3g} bytes" in line
    cfg = tmp_path / "c.toml"
    cfg.write_text(CONFIG)
    proc = run("sweep", str(cfg), "--n", "100000000000", "--out", str(tmp_path / "x.csv"))
    assert proc.returncode == 1, proc.stderr
    line = one_error_line(proc.stderr)
    # Per sample: 3 drawn inputs (x1, b, alpha; 24 bytes) + 66 outputs + 1 completed flag,
    # twice (the sweep and the table written).
    assert "--n: a sweep of 100000000000 samples (exact engine) needs at least" in line
    assert "(100000000000 samples x 182 bytes)" in line and f"{1e11 * 182:.3g} bytes" in line
    assert not (tmp_path / "x.csv").exists()


def test_memory_check_against_the_limit(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setattr(cli_base, "memory_limit", lambda: 1_000_000)
    # Analytic map: 17 bytes per cell (two float64 grids broadcast, uint8 labels).
    assert main(["basin", "--method", "analytic", "--n", "300", "200"]) == 1  # 1.02e6 bytes
    line = one_error_line(capsys.readouterr().err)
    assert "1.02e+06 bytes of memory (60000 cells x 17 bytes)" in line
    assert "more than this machine's 1e+06 bytes; use a smaller --n" in line
    assert main(["basin", "--method", "analytic", "--n", "240", "240"]) == 0  # 979200 bytes
    assert "240 x 240 grid (analytic)" in capsys.readouterr().out
    # A digital LHS sweep: 2 drawn inputs (16 bytes) + 12 float64 metrics + the status byte,
    # twice, plus the design (16): 2 * (16 + 97) + 16 = 242 bytes per sample.
    cfg = tmp_path / "d.toml"
    cfg.write_text(DIGITAL_CONFIG.replace("n = 48", "n = 5000"))
    assert main(["sweep", str(cfg), "--out", str(tmp_path / "d.csv")]) == 1
    line = one_error_line(capsys.readouterr().err)
    assert line.startswith("cruise-smc: error: config n: a sweep of 5000 samples (digital engine)")
    assert "(5000 samples x 242 bytes)" in line and "use a smaller config n" in line


def test_memory_error_is_one_line(
    capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    def exhausted(*args: Any, **kwargs: Any) -> Any:
        raise MemoryError("Unable to allocate 74.5 GiB for an array with shape (10000000000,)")

    monkeypatch.setattr(cli_basin, "basin_map", exhausted)
    assert main(["basin", "--n", "50"]) == 1
    line = one_error_line(capsys.readouterr().err)
    assert line == (
        "cruise-smc: error: out of memory: Unable to allocate 74.5 GiB for an array with shape "
        "(10000000000,); use smaller sizes"
    )


def test_error_through_the_script_has_no_traceback() -> None:
    proc = subprocess.run(
        [script(), "simulate", "--b", "1", "--alpha", "0.5", "--beta", "1", "--t-end", "1"],
        capture_output=True,
        text=True,
        timeout=60,
        check=False,
    )
    assert proc.returncode == 1
    line = one_error_line(proc.stderr)
    assert "alpha > b*beta + |d|" in line
    assert proc.stdout == ""
    usage = run("basin", "--method", "guess")
    assert usage.returncode == 2
    assert "invalid choice" in one_error_line(usage.stderr)


@pytest.mark.parametrize("command", ["reproduce", "simulate", "basin", "sweep"])
def test_help_everywhere(command: str, capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as exc:
        main([command, "--help"])
    assert exc.value.code == 0
    out = capsys.readouterr().out
    assert out.startswith(f"usage: cruise-smc {command}")
    with pytest.raises(SystemExit):
        main(["--help"])
    assert "reproduce" in capsys.readouterr().out


@pytest.mark.parametrize(
    ("module", "args", "needle"),
    [
        ("matplotlib", ["simulate", "--t-end", "1", "--plot", "{tmp}/p.png"], "cruise_smc[plot]"),
        ("matplotlib", ["reproduce", "--out", "{tmp}/r"], "cruise_smc[plot]"),
        ("pyarrow", ["sweep", "{tmp}/c.toml", "--out", "{tmp}/o.parquet"], "pip install pyarrow"),
        ("xarray", ["sweep", "{tmp}/c.toml", "--out", "{tmp}/o.nc"], "pip install xarray"),
        ("netCDF4", ["sweep", "{tmp}/c.toml", "--out", "{tmp}/o.nc"], "pip install netCDF4"),
    ],
)
def test_missing_optional_dependency_is_one_line(
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
    monkeypatch: pytest.MonkeyPatch,
    module: str,
    args: list[str],
    needle: str,
) -> None:
    (tmp_path / "c.toml").write_text(BAD_CONFIG.replace("n = 10", "n = 10\n[run]\nt_end = 1.0"))
    monkeypatch.setitem(sys.modules, module, None)  # makes `import module` fail
    assert main([a.replace("{tmp}", str(tmp_path)) for a in args]) == 1
    assert needle in one_error_line(capsys.readouterr().err)
    assert not (tmp_path / "r").exists()


@pytest.mark.parametrize("value", ["-inf", "-Infinity", "-nan", "-1e-3", "-1.5E+2", "-.5", "-2."])
def test_negative_numbers_are_values_not_flags(value: str) -> None:
    """``--x0 0 -inf`` is two values (argparse alone reads ``-inf`` and ``-1e-3`` as flags)."""
    assert cli_base.NEGATIVE_NUMBER.match(value)
    ns = build_parser().parse_args(["simulate", "--x0", "0", value, "--target", value])
    assert ns.x0[0] == 0.0 and ns.target == pytest.approx(float(value), nan_ok=True)
    assert math.isnan(ns.x0[1]) if "nan" in value else ns.x0[1] == float(value)
    ns = build_parser().parse_args(["basin", "--x1", value, "3"])
    assert str(ns.x1[0]) == str(float(value))


@pytest.mark.parametrize("value", ["-x", "--inf", "-1e", "-e5", "-infx", "-1.2.3"])
def test_other_dashes_are_still_flags(value: str) -> None:
    assert not cli_base.NEGATIVE_NUMBER.match(value)


def test_non_finite_x0_is_a_value_error_naming_x0(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["simulate", "--x0", "0", "-inf", "--t-end", "1"]) == 1
    line = one_error_line(capsys.readouterr().err)
    assert "invalid input x0: must be finite" in line
    assert main(["simulate", "--x0", "-1e-3", "0", "--t-end", "1", "--print-events", "0"]) == 0
    out = capsys.readouterr()
    assert out.err == "" and "status end" in out.out

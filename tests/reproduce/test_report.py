"""``cruise-smc reproduce`` with its default sizes, once: every figure, the report's structure,
and the report's numbers recomputed through the library (and, where a closed form exists,
independently of it)."""

from __future__ import annotations

import json
import math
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
from cruise_smc.errors import Theorem5Warning
from cruise_smc.montecarlo import Uniform, monte_carlo
from cruise_smc.reproduce import (
    ENGINE_DIGITAL,
    ENGINE_EXACT,
    ENGINE_ROBOT,
    ENGINE_TABLE,
    FIG8_STARTS,
    STEPS,
    fmt,
)

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from clitools import FIGURES, assert_png, script
from errtools import raises_named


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
    with raises_named(cs.InvalidParameterError, "beta", "must be > 0") as exc:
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
                with raises_named(cs.InvalidParameterError, "alpha", "Theorem 5"):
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

"""The phase-plane explorer without a browser: its model (cruise_smc.explore.model) against the
library, its exports against the command line's readers, and its Bokeh layout driven from
Python (the browser test, tests/browser/test_browser_explore.py, drives it in chromium)."""

from __future__ import annotations

import html
import math
import re
import sys
from pathlib import Path

import numpy as np
import pytest

import cruise_smc as cs
from cruise_smc import digital as dg
from cruise_smc.cli import main
from cruise_smc.cli.simulate import write_events_csv
from cruise_smc.explore import model
from cruise_smc.explore.model import Params
from cruise_smc.sweepconfig import load_config

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from errtools import raises_named


def test_physical_units_give_the_axis_of_axis_from_physical() -> None:
    p = Params.from_physical(0.0206, 0.05, 0.1, 1.0, 0.002)
    assert (p.b, p.alpha, p.beta, p.d) == cs.Axis.from_physical(
        0.0206, 0.05, 0.1, 1.0, 0.002
    ).params
    back = p.physical()
    assert back["inertia"] == 0.0206 and back["cruise_speed"] == 1.0
    assert back["torque"] == pytest.approx(0.1, rel=1e-15)
    assert back["disturbance"] == pytest.approx(0.002, rel=1e-15)
    with raises_named(cs.InvalidParameterError, "inertia", "must be > 0"):
        Params.from_physical(0.0, 0.05, 0.1, 1.0)
    with raises_named(cs.InvalidParameterError, "torque", "torque > damping*cruise_speed"):
        Params.from_physical(0.0206, 0.05, 0.01, 1.0)


def test_theorem5_message_names_the_broken_rule() -> None:
    assert Params().theorem5() is None
    assert Params().axis() == cs.Axis.from_physical(0.0206, 0.05, 0.1, 1.0)
    msg = Params(alpha=1.0).theorem5()
    assert msg is not None and "alpha > b*beta + |d|" in msg
    assert "b" in (Params(b=-1.0).theorem5() or "")
    assert Params(x1_range=(1.0, -1.0)).check_view() is not None
    assert Params(t_end=0.0).check_view() is not None
    with raises_named(cs.InvalidParameterError, "alpha", "Theorem 5"):
        model.basins(Params(alpha=1.0))


def test_basins_are_the_exact_classification_of_the_grid() -> None:
    p = Params(n=61, target=0.3, d=0.5)
    view = model.basins(p)
    axis = p.axis()
    exact = cs.classify(axis, view.x1[None, :], view.x2[:, None], target=0.3)
    assert view.labels.shape == (61, 61)
    assert np.array_equal(view.x1, np.linspace(-3, 3, 61))
    # The gamma formulas agree with the exact simulation off the boundaries.
    assert np.mean(view.labels != exact) < 0.01
    assert np.array_equal(model.basins(p.with_(exact_basins=True)).labels, exact)
    curves = cs.boundary_curves(axis, (-3.0, 3.0), 400, 0.3)
    for name, (cx, cy) in curves.items():
        np.testing.assert_array_equal(view.curves[name][0], cx)
        np.testing.assert_array_equal(view.curves[name][1], cy)
    assert view.sliding["Σ0+ (x2 = -β)"] == ((0.3, 3.0), (-1.0, -1.0))
    assert view.sliding["Σ0- (x2 = +β)"] == ((-3.0, 0.3), (1.0, 1.0))
    assert sum(view.fractions().values()) == pytest.approx(1.0)


def test_a_run_is_the_exact_trajectory_with_its_events_on_the_curve() -> None:
    p = Params(target=0.2)
    r = model.run(p, (-1.5, 1.2))
    ref = cs.simulate(p.axis(), (-1.5, 1.2), p.t_end, target=0.2, settle_tol=p.settle_tol)
    assert len(r.trajectory) == len(ref) and ref.status == "settled"
    np.testing.assert_array_equal(r.trajectory.t, ref.t)
    assert r.outcomes() == {k: ref.summary()[k] for k, _, _ in model.OUTCOMES}
    assert np.isin(ref.t, r.t).all() and len(r.t) >= model.CURVE_POINTS
    at_events = np.searchsorted(r.t, ref.t)
    np.testing.assert_allclose(r.x[at_events], ref.x, rtol=0, atol=1e-12)
    np.testing.assert_array_equal(r.v, ref.lyapunov(r.t))
    assert r.events()["kind"][0] == "start" and r.events()["kind"][-1] == "settled"
    assert set(r.events()["kind"]) <= set(model.EVENT_KINDS)
    assert r.digital is None
    # Without a settling tolerance the run goes to the horizon.
    assert model.run(p.with_(settle_tol=0.0, t_end=2.0), (-1.5, 1.2)).trajectory.status == "end"


def test_the_digital_run_is_cruise_smc_digital_over_the_same_horizon() -> None:
    p = Params(digital=True, coulomb=0.3, observer="difference", counts_per_rev=4000)
    r = model.run(p, (0.5, 1.5))
    assert r.digital is not None and r.digital.error is None
    ref = dg.simulate(
        p.axis(),
        (0.5, 1.5),
        float(r.trajectory.t[-1]),
        coulomb=0.3,
        observer="difference",
        counts_per_rev=4000,
    )
    np.testing.assert_array_equal(r.digital.t, ref.t)
    np.testing.assert_array_equal(r.digital.x, ref.x)
    np.testing.assert_array_equal(r.digital.u, ref.u)
    bad = model.run(p.with_(coulomb=-1.0), (0.5, 1.5))
    assert bad.digital is not None and bad.digital.error and "coulomb" in bad.digital.error.lower()


def test_events_csv_is_what_simulate_csv_writes(tmp_path: Path) -> None:
    r = model.run(Params(), (0.5, 1.5))
    write_events_csv(r.trajectory, tmp_path / "ref.csv")
    text = model.events_csv(r)
    assert text == (tmp_path / "ref.csv").read_text(encoding="utf-8")
    assert text.splitlines()[0] == "t,x1,x2,e1,e2,kind,mode"
    assert len(text.splitlines()) == len(r.trajectory) + 1


def test_sweep_toml_is_accepted_by_the_sweep_loader_and_runs(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    p = Params(b=2.0, alpha=5.0, beta=0.8, d=0.25, target=0.1, x1_range=(-2.0, 1.0), t_end=6.0)
    path = tmp_path / "sweep.toml"
    path.write_text(model.sweep_toml(p, n=50, seed=3), encoding="utf-8")
    cfg = load_config(path)
    assert (cfg.n, cfg.seed, cfg.engine) == (50, 3, "exact")
    assert {k: cfg.spec[k] for k in ("b", "alpha", "beta", "d", "target")} == {
        "b": 2.0,
        "alpha": 5.0,
        "beta": 0.8,
        "d": 0.25,
        "target": 0.1,
    }
    assert (cfg.spec["x1"].low, cfg.spec["x1"].high) == (-2.0, 1.0)
    assert cfg.options == {"t_end": 6.0, "settle_tol": 1e-3, "max_events": p.max_events}
    out = tmp_path / "out.csv"
    assert main(["sweep", str(path), "--out", str(out), "--no-progress"]) == 0
    assert len(out.read_text(encoding="utf-8").splitlines()) == 51
    capsys.readouterr()

    dpath = tmp_path / "digital.toml"
    dp = p.with_(digital=True, period=0.002, counts_per_rev=0, coulomb=0.1, observer="ideal")
    dpath.write_text(model.sweep_toml(dp), encoding="utf-8")
    dcfg = load_config(dpath)
    assert dcfg.engine == "digital" and dcfg.spec["period"] == 0.002
    assert dcfg.spec["observer"] == "ideal" and dcfg.spec["coulomb"] == 0.1
    assert dcfg.spec["counts_per_rev"] == 0.0 and dcfg.options == {"t_end": 6.0}
    with raises_named(cs.InvalidParameterError, "alpha", "Theorem 5"):
        model.sweep_toml(Params(alpha=0.5))


# -- the Bokeh layout, driven from Python ------------------------------------------------------
@pytest.fixture
def explorer() -> object:
    pytest.importorskip("bokeh")
    from bokeh.document import Document

    from cruise_smc.explore.app import Explorer

    doc = Document()
    e = Explorer(doc)
    assert e.layout in doc.roots
    return e


def test_the_layout_runs_a_clicked_start_and_shows_its_outcomes(explorer: object) -> None:
    from cruise_smc.explore.app import Explorer

    e = explorer
    assert isinstance(e, Explorer)
    assert e.plots.visible and not e.message.visible
    assert e.basin_src.data["image"][0].shape == (300, 300)
    assert "300\N{MULTIPLICATION SIGN}300 basins" in e.status.text
    assert "Theorem 5 holds" in e.status.text
    r = e.add_start(0.5, 1.5)
    assert r is not None
    ref = cs.simulate(e.params.axis(), (0.5, 1.5), 10.0, settle_tol=1e-3)
    assert f"data-events='{len(ref)}'" in e.table.text
    assert f"data-value='{ref.time_to_cruise!r}'" in e.table.text
    assert len(e.traj_src.data["xs"]) == 1 and len(e.event_src.data["x"]) == len(ref)
    e.add_start(-1.0, 0.0)
    assert [o[0] for o in e.run_select.options] == ["0", "1"] and e.selected == 1
    e.run_select.value = "0"
    assert e.selected == 0 and e.traj_src.data["width"] == [3.0, 1.5]
    # A parameter change recomputes the kept runs.
    e.sliders["beta"].value = 0.7
    e._changed()  # what the slider's value_throttled (set by the browser on release) calls
    assert e.params.beta == 0.7 and len(e.runs) == 2
    assert e.runs[0].trajectory.axis.beta == 0.7
    e.clear_runs()
    assert e.runs == [] and e.traj_src.data["xs"] == []


def test_the_layout_shows_theorem5_instead_of_the_plots(explorer: object) -> None:
    from cruise_smc.explore.app import Explorer

    e = explorer
    assert isinstance(e, Explorer)
    e.units.active = 1  # physical units: the boxes show the current axis
    assert float(e.boxes["torque"].value) == pytest.approx(0.1)
    e.boxes["torque"].value = "0.01"
    assert e.message.visible and not e.plots.visible
    assert "Theorem 5 requires" in e.message.text
    assert e.add_start(0.5, 1.5) is None
    sent = e._downloads
    e._export_toml()  # nothing to export while the problem is shown
    assert e._downloads == sent
    e.boxes["torque"].value = "0.2"
    assert e.plots.visible and e.params.alpha == pytest.approx(0.2 / 0.0206)
    e.boxes["inertia"].value = ""
    assert "enter a value for J" in e.message.text


@pytest.mark.parametrize(
    ("box", "text", "said"),
    [
        ("n", "-5", "the grid needs at least 2 points per side, got -5"),
        ("n", "2.5", "grid points per side: '2.5' is not a whole number"),
        ("t_end", "abc", "horizon t_end (s): 'abc' is not a number"),
        ("t_end", "inf", "horizon t_end (s): 'inf' is not a finite number"),
        ("x1_lo", "", "enter a value for x1 from (rad)"),
        ("counts_per_rev", "-5", "the encoder counts/rev must be >= 0 (0: none), got -5"),
        ("coulomb", "-0.5", "the Coulomb friction must be >= 0 rad/s², got -0.5"),
    ],
)
def test_a_box_the_explorer_refuses_is_said_never_replaced(
    explorer: object, box: str, text: str, said: str
) -> None:
    from cruise_smc.explore.app import Explorer

    e = explorer
    assert isinstance(e, Explorer)
    e.digital.active = True
    before = e.params
    boxes = {**e.view, **e.dig_boxes}
    boxes[box].value = text
    assert e.message.visible and not e.plots.visible
    assert html.escape(said) in e.message.text, e.message.text
    assert e.status.text == ""  # no map of another value reported in its place
    assert boxes[box].value == text  # the text stays as typed, to be corrected
    boxes[box].value = str(getattr(before, box) if hasattr(before, box) else -3.0)
    assert e.plots.visible and not e.message.visible


def test_the_layout_sends_the_exports_to_the_browser(explorer: object) -> None:
    from cruise_smc.explore.app import Explorer

    e = explorer
    assert isinstance(e, Explorer)
    e._export_csv()
    assert e._download.data["name"] == [""]  # no run yet: nothing to send
    r = e.add_start(0.5, 1.5)
    assert r is not None
    e._export_csv()
    assert e._download.data["name"] == ["events_1.csv"]
    assert e._download.data["text"] == [model.events_csv(r)]
    e._export_toml()
    assert e._download.data["name"] == ["sweep.toml"]
    assert e._download.data["text"] == [model.sweep_toml(e.params)]
    e.digital.active = True
    assert e.runs[0].digital is not None and "digital run (dashed)" in e.digital_note.text


def test_the_explore_command_refuses_a_bad_port(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["explore", "--port", "70000", "--no-browser"]) == 1
    assert "--port must be in 0..65535" in capsys.readouterr().err


def test_recompute_is_recorded(explorer: object) -> None:
    from cruise_smc.explore.app import Explorer

    e = explorer
    assert isinstance(e, Explorer)
    e.update()
    assert e.last_ms > 0 and math.isfinite(e.last_ms)
    assert f"data-ms='{e.last_ms:.3f}'" in e.status.text


@pytest.mark.slow
def test_show_embeds_the_app_in_a_notebook(monkeypatch: pytest.MonkeyPatch) -> None:
    """``cruise_smc.explore.show()`` in a Jupyter kernel: BokehJS inline, the app served by a
    Bokeh server in the kernel on localhost (its autoload script in the cell's output)."""
    pytest.importorskip("bokeh")
    nbformat = pytest.importorskip("nbformat")
    nbclient = pytest.importorskip("nbclient")
    pytest.importorskip("ipykernel")
    monkeypatch.setenv("JUPYTER_PLATFORM_DIRS", "1")
    nb = nbformat.v4.new_notebook()
    nb.cells = [
        nbformat.v4.new_code_cell(
            "import cruise_smc.explore\ncruise_smc.explore.show(notebook_url='localhost:8888')"
        )
    ]
    nbclient.NotebookClient(nb, timeout=300, kernel_name="python3").execute()
    outputs = nb.cells[0].outputs
    assert not [o for o in outputs if o.output_type == "error"], outputs
    data = [o["data"] for o in outputs if "data" in o]
    html = "".join(d.get("text/html", "") for d in data)
    # The app from the kernel's server, without resources of its own (resources=none) ...
    assert re.search(r"'GET', \"http://localhost:\d+/autoload\.js\?[^\"]*resources=none", html), (
        html
    )
    # ... because BokehJS came inline before it: its whole bundle is in the output.
    js = "".join(d.get("application/javascript", "") for d in data)
    assert len(js) > 1_000_000 and "cdn.bokeh.org/bokeh/release/bokeh-" not in html


def test_the_explore_command_reports_a_port_in_use(capsys: pytest.CaptureFixture[str]) -> None:
    pytest.importorskip("bokeh")
    import socket

    with socket.socket() as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen()
        port = taken.getsockname()[1]
        assert main(["explore", "--port", str(port), "--no-browser"]) == 1
    err = capsys.readouterr().err
    assert err.startswith("cruise-smc: error: ") and "in use" in err.lower(), err

"""Every figure the package makes is readable: each axis labelled with its unit in parentheses
(``x1 (rad)``; ``(-)`` when dimensionless), each Axes titled, no legend over plotted data.

The plotting functions are found by walking the package, so a new one without a figure maker
here fails :func:`test_every_plotting_function_is_checked`; the CLI's figure, every
``reproduce`` step's figures and the example notebook's figures are checked too.
"""

from __future__ import annotations

import importlib
import inspect
import json
import pkgutil
import re
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt
import numpy as np
import pytest
from matplotlib.collections import QuadMesh
from matplotlib.figure import Figure
from matplotlib.image import AxesImage
from matplotlib.path import Path as MplPath
from matplotlib.transforms import Bbox

import cruise_smc as cs
from cruise_smc import cli
from cruise_smc import digital as dg
from cruise_smc import robot as rb
from cruise_smc.montecarlo import Uniform, monte_carlo
from cruise_smc.reproduce import STEPS, reproduce

ROOT = Path(__file__).resolve().parents[2]
#: The unit symbols a label may use; a unit is these joined by spaces, "/" and powers.
UNIT_WORDS = {"s", "ms", "rad", "m", "N", "kg", "Hz", "1", "-"}
_UNIT = re.compile(r"\(([^()]+)\)")
_PLOT_NAME = re.compile(r"(^|_)plot")


def _is_unit(text: str) -> bool:
    if text.strip() == "-":
        return True
    words = re.split(r"[\s/*·]+", text.strip().replace("²", "").replace("³", ""))
    return all(w in UNIT_WORDS and w != "-" for w in words if w) and any(words)


def label_problem(label: str) -> str | None:
    """Why ``label`` is not an axis label with a unit, or None."""
    if not label.strip():
        return "no label"
    if "[" in label:
        return f"{label!r}: units go in parentheses, not brackets"
    if not any(_is_unit(u) for u in _UNIT.findall(label)):
        return f"{label!r}: no unit in parentheses"
    return None


# -- the checks ---------------------------------------------------------------------------
def _is_colorbar(ax: Any) -> bool:
    return getattr(ax, "_colorbar", None) is not None


def _labelled_sibling(ax: Any, which: str) -> bool:
    """A shared axis (``sharex``/``sharey``) labelled on another panel."""
    shared = ax.get_shared_x_axes() if which == "x" else ax.get_shared_y_axes()
    for other in shared.get_siblings(ax):
        if other is not ax and not label_problem(getattr(other, f"get_{which}label")()):
            return True
    return False


def _data_paths(ax: Any) -> Iterator[tuple[MplPath, bool]]:
    """The drawn data of ``ax`` in display coordinates: (path, whether only its vertices are
    drawn, i.e. markers without a line)."""
    for line in ax.get_lines():
        if not line.get_visible() or len(line.get_xydata()) == 0:
            continue
        path = line.get_transform().transform_path(line.get_path())
        markers_only = line.get_linestyle() in ("None", "", " ", "none")
        yield path, markers_only
    for coll in ax.collections:
        if not coll.get_visible() or isinstance(coll, QuadMesh):
            continue
        offsets = coll.get_offsets()
        if len(offsets) and coll.get_offset_transform() is not None:
            pts = coll.get_offset_transform().transform(offsets)
            yield MplPath(pts), True
        for p in coll.get_paths():
            if len(p.vertices) and not len(offsets) > 1:
                yield coll.get_transform().transform_path(p), False


def legend_problems(fig: Figure) -> list[str]:
    """Legends that cover plotted data, an image, or another panel."""
    fig.canvas.draw()
    renderer = fig.canvas.get_renderer()
    out = []
    legends = [(ax, ax.get_legend()) for ax in fig.axes if ax.get_legend() is not None]
    legends += [(None, leg) for leg in fig.legends]
    for owner, leg in legends:
        box = leg.get_window_extent(renderer)
        for ax in fig.axes:
            area = ax.get_window_extent(renderer)
            if ax is not owner:
                if box.overlaps(area):
                    out.append(f"a legend of {owner} overlaps the panel {ax.get_title()!r}")
                continue
            inside = Bbox.intersection(box, area)
            if inside is None or inside.width <= 0 or inside.height <= 0:
                continue
            if any(isinstance(a, QuadMesh | AxesImage) for a in ax.get_children()):
                out.append(f"the legend of {ax.get_title()!r} covers its image")
            for path, markers_only in _data_paths(ax):
                hit = (
                    bool(np.any(inside.contains(*path.vertices.T)))
                    if markers_only
                    else path.intersects_bbox(inside, filled=False)
                )
                if hit:
                    out.append(f"the legend of {ax.get_title()!r} covers plotted data")
                    break
    return out


def clipped_problems(fig: Figure) -> list[str]:
    """Titles, axis labels and legends that reach past the figure's edge (cut off)."""
    fig.canvas.draw()
    renderer = fig.canvas.get_renderer()
    edge = fig.bbox.padded(1.0)
    out = []
    for ax in fig.axes:
        texts = [ax.title, ax.xaxis.label, ax.yaxis.label]
        texts += [ax.get_legend()] if ax.get_legend() is not None else []
        for art in texts:
            if not art.get_visible() or (hasattr(art, "get_text") and not art.get_text()):
                continue
            box = art.get_window_extent(renderer)
            corners = ((box.x0, box.y0), (box.x1, box.y1))
            if not all(edge.contains(x, y) for x, y in corners):
                what = art.get_text() if hasattr(art, "get_text") else "legend"
                out.append(f"{type(art).__name__} {what!r} is cut off")
    return out


def figure_problems(fig: Figure) -> list[str]:
    out = clipped_problems(fig)
    for ax in fig.axes:
        if not ax.get_visible() or not ax.axison:
            continue
        if _is_colorbar(ax):
            label = ax.get_ylabel() or ax.get_xlabel()
            if problem := label_problem(label):
                out.append(f"colorbar: {problem}")
            continue
        name = ax.get_title() or "<untitled>"
        if not any(ax.get_title(loc).strip() for loc in ("center", "left", "right")):
            out.append(f"an Axes has no title (x label {ax.get_xlabel()!r})")
        for which in ("x", "y"):
            problem = label_problem(getattr(ax, f"get_{which}label")())
            if problem and not _labelled_sibling(ax, which):
                out.append(f"{name}: {which} axis: {problem}")
    return out + legend_problems(fig)


def assert_readable(figs: list[Figure], what: str) -> None:
    assert figs, f"{what} made no figure"
    problems = [p for fig in figs for p in figure_problems(fig)]
    assert not problems, f"{what}:\n" + "\n".join(problems)


# -- the checks themselves ----------------------------------------------------------------
def test_label_rules() -> None:
    assert label_problem("x1 (rad)") is None
    assert label_problem("alpha (rad/s²)") is None
    assert label_problem("J u (N m)") is None
    assert label_problem("fraction settled (-)") is None
    assert label_problem("b (1/s)") is None
    assert label_problem("x1") == "'x1': no unit in parentheses"
    assert label_problem("x1 (position)") == "'x1 (position)': no unit in parentheses"
    assert "brackets" in str(label_problem("t [s]"))
    assert label_problem("") == "no label"


def test_legend_check_sees_a_covered_curve() -> None:
    fig, ax = plt.subplots()
    t = np.linspace(0.0, 1.0, 50)
    ax.plot(t, np.ones_like(t), label="a curve at 1.0")
    ax.set(xlabel="t (s)", ylabel="x1 (rad)", title="covered", ylim=(-0.02, 1.02))
    ax.legend(loc="upper right")
    assert any("covers plotted data" in p for p in legend_problems(fig))
    ax.get_legend().remove()
    ax.legend(loc="upper left", bbox_to_anchor=(1.02, 1.0))
    assert legend_problems(fig) == []
    assert any("is cut off" in p for p in clipped_problems(fig))  # past the figure's edge
    fig.tight_layout()
    assert clipped_problems(fig) == []
    plt.close(fig)


def test_legend_check_sees_a_covered_image_and_panel() -> None:
    fig, (a1, _) = plt.subplots(1, 2)
    a1.pcolormesh(np.arange(4.0).reshape(2, 2))
    a1.plot([0, 1], [0, 1], label="line")
    a1.legend(loc="center")
    assert any("covers its image" in p for p in legend_problems(fig))
    a1.get_legend().remove()
    a1.legend(loc="center left", bbox_to_anchor=(1.3, 0.5))
    assert any("overlaps the panel" in p for p in legend_problems(fig))
    plt.close(fig)


# -- the figures --------------------------------------------------------------------------
AXIS = cs.Axis.from_physical(0.0206, 0.05, 0.1, 1.0)


@pytest.fixture(scope="module")
def sweep() -> Any:
    spec = {
        "x1": Uniform(-3.0, 3.0),
        "x2": Uniform(-2.0, 2.0),
        "b": Uniform(1.5, 3.0),
        "alpha": Uniform(3.0, 6.0),
        "beta": 1.0,
    }
    return monte_carlo(spec, 2000, seed=3, settle_tol=1e-2, t_end=10.0, progress=False)


def _robot_run() -> Any:
    return rb.example8(t_end=2.0, samples=400)


def _make_basin(_: Any) -> list[Figure]:
    g = np.linspace(-3.0, 3.0, 61)
    return [cs.basin_map(AXIS, g, g).plot().figure]


def _make_robustness(sweep: Any) -> list[Figure]:
    one = sweep.robustness_map("b", metric="settle", within=5.0, bins=8).plot().figure
    two = sweep.robustness_map("b", "alpha", metric="settle", bins=8).plot().figure
    # A conditional sweep's maps: long metric descriptions in the title and colour bar.
    spec = {"x1": Uniform(-3, 3), "x2": Uniform(-2, 2), "b": Uniform(1.7, 3.2), "alpha": 5.0}
    spec["beta"] = 1.0
    cond = monte_carlo(spec, 2000, seed=1, estimator="conditional", progress=False)
    three = cond.robustness_map("b", bins=6, basin="T").plot().figure
    spec["alpha"] = Uniform(3.4, 6.3)
    cond = monte_carlo(spec, 2000, seed=1, estimator="conditional", progress=False)
    four = cond.robustness_map("b", "alpha", bins=5).plot().figure
    return [one, two, three, four]


def _make_cli(_: Any, tmp: Path, capture: list[Figure]) -> list[Figure]:
    png = tmp / "run.png"
    assert cli.main(["simulate", "--x0", "0.5", "1.5", "--t-end", "5", "--plot", str(png)]) == 0
    assert png.stat().st_size > 0
    assert [ax.get_ylabel() for ax in capture[0].axes][2] == "u (rad/s²)"  # axis units in
    physical = ["--inertia", "0.0206", "--damping", "0.05", "--torque", "0.1", "--cruise-speed"]
    args = ["simulate", *physical, "1", "--x0", "0.5", "1.5", "--t-end", "5", "--plot", str(png)]
    assert cli.main(args) == 0
    assert [ax.get_ylabel() for ax in capture[1].axes][2] == "J u (N m)"  # physical units in
    return capture


def _make_tune(_: Any) -> list[Figure]:
    from cruise_smc.design import Scenarios, tune

    box = Scenarios.box(2, b=(2.0, 3.0), d=(-0.3, 0.3), x1=(0.3, 2.0), x2=0.0)
    res = tune(box, 4.854, margin=0.1, outcome="settle", settle_tol=1e-3, t_end=20.0, n_scan=11)
    return [res.plot()]


#: A figure maker for each plotting function of the package (qualified names).
MAKERS: dict[str, Callable[..., list[Figure]]] = {
    "cruise_smc.basin.BasinMap.plot": _make_basin,
    "cruise_smc.montecarlo.RobustnessMap.plot": _make_robustness,
    "cruise_smc._figures.plot_map": _make_robustness,  # what RobustnessMap.plot calls
    "cruise_smc.cli.simulate._plot_trajectory": _make_cli,
    "cruise_smc.digital.plots.plot_regulation": lambda _: [dg.plot_regulation(dg.example10())],
    "cruise_smc.digital.plots.plot_tracking": lambda _: [dg.plot_tracking(dg.example11())],
    "cruise_smc.robot.plots.plot_positions": lambda _: [
        rb.plot_positions(_robot_run()),
        rb.plot_positions(_robot_run(), unit="rad"),
    ],
    "cruise_smc.robot.plots.plot_torques": lambda _: [rb.plot_torques(_robot_run())],
    "cruise_smc.design.tune.TuneResult.plot": _make_tune,
    "cruise_smc.robot.plots.plot_phase_planes": lambda _: [
        rb.plot_phase_planes(_robot_run()),
        rb.plot_phase_planes(_robot_run(), unit="rad"),
    ],
}


def plotting_functions() -> set[str]:
    """Qualified names of the package's functions and methods whose name says they plot."""
    found = set()
    for info in pkgutil.walk_packages(cs.__path__, "cruise_smc."):
        if info.name.endswith("._core"):
            continue
        mod = importlib.import_module(info.name)
        for name, obj in vars(mod).items():
            if not str(getattr(obj, "__module__", "")).startswith("cruise_smc"):
                continue
            if inspect.isfunction(obj) and _PLOT_NAME.search(name):
                found.add(f"{obj.__module__}.{obj.__qualname__}")
            elif inspect.isclass(obj):
                for meth, fn in vars(obj).items():
                    if inspect.isfunction(fn) and _PLOT_NAME.search(meth):
                        found.add(f"{fn.__module__}.{fn.__qualname__}")
    return found


def _explorer_figures(_: object) -> list[Any]:
    """The Bokeh figures of the explorer (its phase plane and its linked time plots)."""
    pytest.importorskip("bokeh")
    from bokeh.document import Document

    from cruise_smc.explore.app import Explorer

    e = Explorer(Document())
    return [e.phase, *e.time_plots]


#: Makers of the Bokeh figures (the explorer), checked by their axis labels and titles.
BOKEH_MAKERS: dict[str, Callable[..., list[Any]]] = {
    "cruise_smc.explore.app.Explorer._build_time_plots": _explorer_figures,
}


@pytest.mark.parametrize("name", sorted(BOKEH_MAKERS))
def test_every_bokeh_figure_is_labelled_with_units(name: str) -> None:
    figures = BOKEH_MAKERS[name](None)
    assert len(figures) == 5  # the phase plane and the x1, x2, u, V time plots
    problems = []
    for fig in figures:
        title = fig.title.text if fig.title is not None else ""
        if not title.strip():
            problems.append(f"no title ({fig.yaxis[0].axis_label!r})")
        for axis in (*fig.xaxis, *fig.yaxis):
            why = label_problem(str(axis.axis_label or ""))
            if why:
                problems.append(f"{title}: {why}")
    assert not problems, problems


def test_every_plotting_function_is_checked() -> None:
    found = plotting_functions()
    assert "cruise_smc.robot.plots.plot_positions" in found
    missing = found - set(MAKERS) - set(BOKEH_MAKERS)
    assert not missing, f"plotting functions without a figure check here: {sorted(missing)}"
    assert not (set(MAKERS) | set(BOKEH_MAKERS)) - found, "a maker names a function gone"


@pytest.fixture
def saved(monkeypatch: pytest.MonkeyPatch) -> list[Figure]:
    """The figures written with ``savefig``, checked before they are closed."""
    figs: list[Figure] = []
    original = Figure.savefig

    def savefig(self: Figure, *args: Any, **kwargs: Any) -> Any:
        figs.append(self)
        problems = figure_problems(self)
        self._readable_problems = problems  # type: ignore[attr-defined]
        return original(self, *args, **kwargs)

    monkeypatch.setattr(Figure, "savefig", savefig)
    return figs


def _problems_of_saved(figs: list[Figure]) -> list[str]:
    return [p for f in figs for p in f._readable_problems]  # type: ignore[attr-defined]


@pytest.mark.parametrize("name", sorted(MAKERS))
def test_plotting_function_figures_are_readable(
    name: str, sweep: Any, tmp_path: Path, saved: list[Figure]
) -> None:
    maker = MAKERS[name]
    if name == "cruise_smc.cli.simulate._plot_trajectory":
        figs = maker(sweep, tmp_path, saved)
        assert figs, "the CLI wrote no figure"
        problems = _problems_of_saved(figs)
        assert not problems, "\n".join(problems)
        return
    figs = maker(sweep)
    try:
        assert_readable(figs, name)
    finally:
        for f in figs:
            plt.close(f)


@pytest.mark.parametrize("key", [s.key for s in STEPS])
def test_reproduce_figures_are_readable(key: str, tmp_path: Path, saved: list[Figure]) -> None:
    report = reproduce(tmp_path, quick=True, steps=[key], progress=False)
    names = [f for r in report.results for f in r.figures]
    assert len(saved) == len(names)
    for name in names:
        assert (tmp_path / name).stat().st_size > 0
    problems = _problems_of_saved(saved)
    assert not problems, f"reproduce step {key}:\n" + "\n".join(problems)


@pytest.mark.source_tree
def test_notebook_figures_are_readable(monkeypatch: pytest.MonkeyPatch) -> None:
    nb = json.loads((ROOT / "docs/tutorials/robustness_sweep.ipynb").read_text())
    plt.close("all")
    monkeypatch.setattr(plt, "show", lambda *a, **k: None)
    scope: dict[str, Any] = {}
    for cell in nb["cells"]:
        if cell["cell_type"] == "code":
            src = "".join(line for line in cell["source"] if not line.startswith("%"))
            exec(compile(src, "robustness_sweep.ipynb", "exec"), scope)
    figs = [plt.figure(n) for n in plt.get_fignums()]
    try:
        assert len(figs) == 2
        assert_readable(figs, "the notebook")
    finally:
        plt.close("all")

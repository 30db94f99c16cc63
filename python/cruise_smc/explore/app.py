"""The Bokeh layout of the phase-plane explorer: controls, the phase plane, the time plots.

Every computation is in :mod:`cruise_smc.explore.model`; an :class:`Explorer` reads its
controls into a :class:`~cruise_smc.explore.model.Params`, asks the model, and moves the
results into its data sources. The page needs nothing but BokehJS, served by the Bokeh server
from the installed package (``resources="server"``).
"""

from __future__ import annotations

import html
import math
import time
from collections.abc import Callable
from typing import Any

import numpy as np
from bokeh.document import Document
from bokeh.events import Tap
from bokeh.layouts import column, row
from bokeh.models import (
    Button,
    ColumnDataSource,
    CustomJS,
    Div,
    LinearColorMapper,
    RadioButtonGroup,
    Range1d,
    SaveTool,
    Select,
    Slider,
    TextInput,
    Toggle,
)
from bokeh.plotting import figure
from bokeh.transform import factor_cmap, factor_mark

from .. import digital as dg
from ..basin import Basin
from . import model
from .model import Params

#: Colours of successive trajectories (Bokeh's Category10 without the basin-like colours).
RUN_COLORS = ("#1f77b4", "#d62728", "#2ca02c", "#9467bd", "#8c564b", "#e377c2", "#17becf")
_KIND_COLORS = (
    "#000000",
    "#d62728",
    "#ff7f0e",
    "#2ca02c",
    "#1f77b4",
    "#9467bd",
    "#17becf",
    "#7f7f7f",
)
_KIND_MARKERS = (
    "circle",
    "x",
    "diamond",
    "triangle",
    "inverted_triangle",
    "square",
    "star",
    "hex",
)
_CURVE_COLORS = {
    "gamma2+": "#08519c",
    "gamma1-": "#3182bd",
    "gamma2-": "#a63603",
    "gamma1+": "#e6550d",
}

# Downloads: the server puts a file's name and text into a data source; this saves it.
_DOWNLOAD_JS = """
const name = source.data["name"][0];
if (!name) { return; }
const blob = new Blob([source.data["text"][0]], {type: source.data["mime"][0]});
const a = document.createElement("a");
a.href = URL.createObjectURL(blob);
a.download = name;
document.body.appendChild(a);
a.click();
a.remove();
setTimeout(() => URL.revokeObjectURL(a.href), 1000);
"""


def _fmt(v: Any, unit: str) -> str:
    if isinstance(v, str):
        return html.escape(v)
    if isinstance(v, int | np.integer):
        return str(int(v))
    f = float(v)
    if math.isnan(f):
        return "—"
    return f"{f:.6g} {unit}".strip()


def outcome_table(r: model.Run, p: Params) -> str:
    """The outcome table of ``r`` (run with ``p``) as HTML: each value cell carries
    ``data-key`` and, in ``data-value``, the exact value (``repr``); the table carries the
    event count, the start and the parameters (``b alpha beta d target t_end settle_tol``)
    exactly, which the browser test reads."""
    cells = []
    for key, label, unit in model.OUTCOMES:
        v = r.outcomes()[key]
        exact = v if isinstance(v, str) else repr(float(v) if isinstance(v, float) else int(v))
        cells.append(
            f"<tr><th>{label}</th><td class='outcome' data-key='{key}' "
            f"data-value='{html.escape(str(exact))}'>{_fmt(v, unit)}</td></tr>"
        )
    x0 = f"({r.x0[0]:.4g} rad, {r.x0[1]:.4g} rad/s)"
    exact = " ".join(
        repr(float(v)) for v in (p.b, p.alpha, p.beta, p.d, p.target, p.t_end, p.settle_tol)
    )
    return (
        f"<table class='outcomes' data-events='{len(r.trajectory)}' "
        f"data-x0='{r.x0[0]!r} {r.x0[1]!r}' data-params='{exact}'>"
        f"<caption>outcomes of the start {x0}</caption>{''.join(cells)}</table>"
    )


#: The widths (px) of the controls, the phase plane and the time plots, side by side: with
#: the gaps between them the page is 1370 px wide, so that a 1400 px window shows it whole.
CONTROLS_WIDTH, PHASE_WIDTH, TIME_WIDTH = 320, 600, 440

#: The boxes that take a whole number (the others take any finite number).
WHOLE_NUMBERS = ("n", "counts_per_rev")


def _shown(v: float) -> str:
    """A box's text for the value ``v``: 12 significant digits, without float noise."""
    return f"{v:.12g}"


def _box(title: str, value: float) -> TextInput:
    """A number box: its text is read by :func:`parse_box` on the server, so that whatever
    is typed reaches it and what it refuses is said (a browser-side number box would drop
    or clamp it without a word)."""
    return TextInput(title=title, value=_shown(value))


def parse_box(title: str, text: str | None, *, whole: bool = False) -> float:
    """The number in the text ``text`` of the box ``title`` (a whole number with ``whole``).

    Raises
    ------
    ValueError
        What is wrong, naming the box: empty, not a number, not a whole number, not finite.
    """
    text = (text or "").strip()
    if not text:
        raise ValueError(f"enter a value for {title}")
    shown = text if len(text) <= 40 else text[:40] + "..."
    try:
        value = float(text)
    except ValueError:
        raise ValueError(f"{title}: {shown!r} is not a number") from None
    if not math.isfinite(value):
        raise ValueError(f"{title}: {shown!r} is not a finite number")
    if whole:
        if value != int(value):
            raise ValueError(f"{title}: {shown!r} is not a whole number")
        return int(value)
    return value


class Explorer:
    """One browser session's explorer: build it on a Bokeh :class:`Document`.

    ``params`` is the state the controls show; :meth:`update` recomputes the basins and every
    kept run; :meth:`add_start` is what a click in the phase plane does. ``last_ms`` holds the
    time of the last recompute (basins and runs, model and data sources), in ms.
    """

    def __init__(self, doc: Document | None = None, params: Params | None = None) -> None:
        self.params = params or Params()
        self.starts: list[tuple[float, float]] = []
        self.runs: list[model.Run] = []
        self.selected: int | None = None
        self.last_ms = 0.0
        self._syncing = False
        self._downloads = 0
        self._build()
        self.update()
        if doc is not None:
            doc.title = "cruise-smc explorer"
            doc.add_root(self.layout)
            doc.add_root(self._download)  # not in the layout: a root of its own

    # -- layout ----------------------------------------------------------------------------
    def _build(self) -> None:
        """Build every widget, figure and data source, wire the callbacks, lay them out."""
        self._build_controls()
        self._build_phase_plane()
        self._build_time_plots()
        self._wire_callbacks()
        self._build_layout()

    def _build_controls(self) -> None:
        """The parameter widgets, the outcome and export widgets and the download source."""
        p = self.params
        phys = p.physical()
        self.units = RadioButtonGroup(labels=["axis units", "physical units"], active=0)
        self.sliders = {
            "b": Slider(title="b, viscous friction (1/s)", start=0.1, end=10, step=0.01, value=p.b),
            "alpha": Slider(
                title="α, control authority (rad/s²)", start=0.1, end=20, step=0.01, value=p.alpha
            ),
            "beta": Slider(
                title="β, cruise speed (rad/s)", start=0.05, end=3, step=0.01, value=p.beta
            ),
            "d": Slider(title="d, disturbance (rad/s²)", start=-5, end=5, step=0.01, value=p.d),
        }
        self.boxes = {
            "inertia": _box("J, inertia (kg m²)", phys["inertia"]),
            "damping": _box("b^, damping (N m s/rad)", phys["damping"]),
            "torque": _box("torque (N m)", phys["torque"]),
            "cruise_speed": _box("cruise speed (rad/s)", phys["cruise_speed"]),
            "disturbance": _box("disturbance torque (N m)", phys["disturbance"]),
        }
        self.target = Slider(title="target xd (rad)", start=-2, end=2, step=0.01, value=p.target)
        self.view = {
            "x1_lo": _box("x1 from (rad)", p.x1_range[0]),
            "x1_hi": _box("x1 to (rad)", p.x1_range[1]),
            "x2_lo": _box("x2 from (rad/s)", p.x2_range[0]),
            "x2_hi": _box("x2 to (rad/s)", p.x2_range[1]),
            "n": _box("grid points per side", p.n),
            "t_end": _box("horizon t_end (s)", p.t_end),
            "settle_tol": _box("settle tolerance (rad, 0: none)", p.settle_tol),
        }
        self.method = RadioButtonGroup(labels=["γ formulas", "exact simulation"], active=0)
        self.digital = Toggle(label="digital implementation", active=p.digital)
        self.dig_boxes = {
            "period": _box("period h (s)", p.period),
            "counts_per_rev": _box("encoder counts/rev (0: none)", p.counts_per_rev),
            "coulomb": _box("Coulomb friction (rad/s²)", p.coulomb),
        }
        self.observer = Select(title="speed observer", value=p.observer, options=list(dg.OBSERVERS))
        for w in (*self.view.values(), *self.dig_boxes.values(), self.observer):
            w.width = 145
        self.run_select = Select(title="selected run", options=[], value="")
        self.clear = Button(label="clear runs")
        self.csv_button = Button(label="events CSV")
        self.toml_button = Button(label="sweep TOML")
        self.png_button = Button(label="PNG of the view")
        self.message = Div(text="", visible=False, css_classes=["theorem5"], width=560)
        self.status = Div(text="", css_classes=["status"], width=560)
        self.table = Div(text="<p>Click in the phase plane to start a run.</p>", width=330)
        self.digital_note = Div(text="", width=TIME_WIDTH)
        self._download = ColumnDataSource(
            {"name": [""], "text": [""], "mime": [""], "n": [0]}, name="download"
        )
        self._download.js_on_change(
            "data", CustomJS(args={"source": self._download}, code=_DOWNLOAD_JS)
        )

    def _build_phase_plane(self) -> None:
        """The phase-plane figure (basins, switching curves, runs, events) and its sources."""
        p = self.params
        self.basin_src = ColumnDataSource(
            {
                "image": [np.zeros((2, 2), np.uint8)],
                "x": [0.0],
                "y": [0.0],
                "dw": [1.0],
                "dh": [1.0],
            }
        )
        self.curve_src = ColumnDataSource({"xs": [], "ys": [], "name": [], "color": []})
        self.slide_src = ColumnDataSource({"xs": [], "ys": [], "name": []})
        self.sigma00_src = ColumnDataSource({"x": [], "y": []})
        self.traj_src = ColumnDataSource({"xs": [], "ys": [], "color": [], "width": []})
        self.event_src = ColumnDataSource({"x": [], "y": [], "kind": []})
        self.dig_src = ColumnDataSource({"xs": [], "ys": [], "color": []})
        self.save_tool = SaveTool(filename="phase_plane")
        fig = figure(
            width=PHASE_WIDTH,
            height=600,
            title="phase plane: click a start",
            x_axis_label="x1, position (rad)",
            y_axis_label="x2, velocity (rad/s)",
            x_range=Range1d(*p.x1_range),
            y_range=Range1d(*p.x2_range),
            tools=["pan", "wheel_zoom", "box_zoom", "reset", self.save_tool],
            output_backend="canvas",
        )
        codes = sorted(Basin, key=int)
        mapper = LinearColorMapper(
            palette=[model.BASIN_COLORS[b] for b in codes], low=-0.5, high=len(codes) - 0.5
        )
        columns = {k: k for k in ("image", "x", "y", "dw", "dh")}  # glyph field = column
        fig.image(source=self.basin_src, color_mapper=mapper, level="image", **columns)
        for b in codes:  # legend entries for the shading (empty glyphs)
            fig.scatter(
                [math.nan],
                [math.nan],
                marker="square",
                size=12,
                color=model.BASIN_COLORS[b],
                legend_label=f"basin {model.BASIN_NAMES[b]}",
            )
        lines: tuple[tuple[ColumnDataSource, dict[str, Any]], ...] = (
            (self.curve_src, {"line_color": "color", "line_width": 1.5, "legend_field": "name"}),
            (
                self.slide_src,
                {"line_color": "black", "line_width": 3, "legend_label": "sliding lines"},
            ),
            (
                self.dig_src,
                {
                    "line_color": "color",
                    "line_width": 1.2,
                    "line_dash": "dashed",
                    "legend_label": "digital run",
                },
            ),
            (self.traj_src, {"line_color": "color", "line_width": "width"}),
        )
        for src, style in lines:
            fig.multi_line(source=src, xs="xs", ys="ys", **style)
        fig.line(
            source=self.sigma00_src,
            x="x",
            y="y",
            line_color="black",
            line_width=2,
            line_dash="dotted",
            legend_label="Σ00",
        )
        kinds = list(model.EVENT_KINDS)
        fig.scatter(
            source=self.event_src,
            x="x",
            y="y",
            size=8,
            line_width=1.5,
            marker=factor_mark("kind", _KIND_MARKERS[: len(kinds)], kinds),
            color=factor_cmap("kind", list(_KIND_COLORS[: len(kinds)]), kinds),
            fill_alpha=0.6,
            legend_field="kind",
        )
        fig.legend.label_text_font_size = "8pt"
        fig.legend.ncols = 4  # below the plane, in rows: the frame keeps the figure's width
        fig.legend.label_width = 95
        fig.legend.padding = 4
        fig.legend.location = "center"
        fig.add_layout(fig.legend[0], "below")
        fig.on_event(Tap, self._on_tap)
        self.phase = fig

    def _build_time_plots(self) -> None:
        """The time plots of the selected run (linked time axis) and their sources."""
        kinds = list(model.EVENT_KINDS)
        self.sel_src = ColumnDataSource({"t": [], "x1": [], "x2": [], "u": [], "v": []})
        self.sel_ev = ColumnDataSource({"t": [], "x1": [], "x2": [], "kind": []})
        self.sel_dig = ColumnDataSource({"t": [], "x1": [], "x2": [], "u": []})
        self.time_plots = []
        shared = None
        for key, label, title in (
            ("x1", "x1, position (rad)", "Position of the selected run"),
            ("x2", "x2, velocity (rad/s)", "Velocity of the selected run"),
            ("u", "u, control (rad/s²)", "Control of the selected run"),
            ("v", "V_d, Lyapunov (rad²/s²)", "Lyapunov function of the selected run"),
        ):
            f = figure(
                title=title,
                width=TIME_WIDTH,
                height=150,
                x_axis_label="t (s)",
                y_axis_label=label,
                tools="xpan,xwheel_zoom,box_zoom,reset,save",
                **({"x_range": shared} if shared is not None else {}),
            )
            shared = f.x_range
            f.line(source=self.sel_src, x="t", y=key, line_width=1.5, legend_label="exact")
            if key in ("x1", "x2"):
                f.scatter(
                    source=self.sel_ev,
                    x="t",
                    y=key,
                    size=6,
                    marker=factor_mark("kind", _KIND_MARKERS[: len(kinds)], kinds),
                    color=factor_cmap("kind", list(_KIND_COLORS[: len(kinds)]), kinds),
                )
            if key == "u":
                f.step(
                    source=self.sel_dig,
                    x="t",
                    y="u",
                    mode="after",
                    line_color="#ff7f0e",
                    line_dash="dashed",
                    line_alpha=0.6,
                    legend_label="digital",
                )
            elif key != "v":
                f.line(
                    source=self.sel_dig,
                    x="t",
                    y=key,
                    line_color="#ff7f0e",
                    line_dash="dashed",
                    legend_label="digital",
                )
            f.legend.orientation = "horizontal"
            f.legend.label_text_font_size = "7pt"
            f.legend.padding = 2
            f.legend.margin = 2
            f.add_layout(f.legend[0], "above")
            self.time_plots.append(f)

    def _wire_callbacks(self) -> None:
        """Connect the widgets to the recompute, selection and export callbacks."""
        for name, s in self.sliders.items():
            s.on_change("value_throttled", self._from_sliders(name))
        self.target.on_change("value_throttled", lambda attr, old, new: self._changed())
        for box in self.boxes.values():
            box.on_change("value", lambda attr, old, new: self._from_boxes())
        for w in (*self.view.values(), *self.dig_boxes.values()):
            w.on_change("value", lambda attr, old, new: self._changed())
        self.observer.on_change("value", lambda attr, old, new: self._changed())
        self.method.on_change("active", lambda attr, old, new: self._changed())
        self.digital.on_change("active", lambda attr, old, new: self._changed())
        self.units.on_change("active", lambda attr, old, new: self._units_changed())
        self.run_select.on_change("value", lambda attr, old, new: self._select_changed())
        self.clear.on_click(self.clear_runs)
        self.csv_button.on_click(self._export_csv)
        self.toml_button.on_click(self._export_toml)
        self.png_button.js_on_click(
            CustomJS(args={"tool": self.save_tool}, code='tool.do.emit("save")')
        )

    def _build_layout(self) -> None:
        """Arrange the controls, the figures and the outcome widgets into ``self.layout``."""
        self.axis_panel = column(*self.sliders.values())
        self.phys_panel = column(*self.boxes.values(), visible=False)
        v = self.view
        controls = column(
            Div(
                text="<h2>cruise-smc explorer</h2>"
                "<p>u = −α sign(β sgn(x1 − xd) + x2) on x1' = x2, x2' = −b x2 + u + d</p>"
            ),
            self.units,
            self.axis_panel,
            self.phys_panel,
            self.target,
            row(v["x1_lo"], v["x1_hi"], width=300),
            row(v["x2_lo"], v["x2_hi"], width=300),
            row(v["n"], v["t_end"], width=300),
            v["settle_tol"],
            Div(text="basins by"),
            self.method,
            self.digital,
            row(self.dig_boxes["period"], self.dig_boxes["counts_per_rev"], width=300),
            row(self.dig_boxes["coulomb"], self.observer, width=300),
            width=CONTROLS_WIDTH,
        )
        self.plots = row(
            column(
                self.phase,
                row(self.run_select, self.clear),
                row(self.csv_button, self.toml_button, self.png_button),
            ),
            column(*self.time_plots, self.table, self.digital_note),
        )
        self.layout = row(controls, column(self.message, self.status, self.plots))

    # -- reading the controls ----------------------------------------------------------------
    def _from_sliders(self, name: str) -> Callable[..., None]:
        def changed(attr: str, old: Any, new: Any) -> None:
            self._changed()

        return changed

    def _from_boxes(self) -> None:
        if not self._syncing:
            self._changed()

    def _units_changed(self) -> None:
        """Show the other panel with the current values."""
        self._syncing = True
        try:
            physical = self.units.active == 1
            if physical:
                for k, v in self.params.physical().items():
                    self.boxes[k].value = _shown(v)
            else:
                for k, s in self.sliders.items():
                    value = getattr(self.params, k)
                    if math.isfinite(value):
                        s.start, s.end = min(s.start, value), max(s.end, value)
                        s.value = value
            self.axis_panel.visible, self.phys_panel.visible = not physical, physical
        finally:
            self._syncing = False

    def read(self) -> Params | str:
        """The parameters the controls show, or what is wrong with a box's text (empty, not
        a number, not a whole number where one is needed, not finite): the box is named
        and nothing is replaced by another value."""
        values: dict[str, Any] = {}
        boxes = {**self.view, **self.dig_boxes}
        if self.units.active == 1:
            boxes = {**boxes, **self.boxes}
        for name, box in boxes.items():
            try:
                values[name] = parse_box(box.title, box.value, whole=name in WHOLE_NUMBERS)
            except ValueError as exc:
                return str(exc)
        common = {
            "target": float(self.target.value),
            "x1_range": (float(values["x1_lo"]), float(values["x1_hi"])),
            "x2_range": (float(values["x2_lo"]), float(values["x2_hi"])),
            "n": int(values["n"]),
            "t_end": float(values["t_end"]),
            "settle_tol": float(values["settle_tol"]),
            "exact_basins": self.method.active == 1,
            "digital": bool(self.digital.active),
            "period": float(values["period"]),
            "counts_per_rev": int(values["counts_per_rev"]),
            "coulomb": float(values["coulomb"]),
            "observer": str(self.observer.value),
        }
        if self.units.active == 1:
            try:
                return Params.from_physical(
                    float(values["inertia"]),
                    float(values["damping"]),
                    float(values["torque"]),
                    float(values["cruise_speed"]),
                    float(values["disturbance"]),
                    **common,
                )
            except ValueError as exc:
                return str(exc)
        s = self.sliders
        return Params(
            b=float(s["b"].value),
            alpha=float(s["alpha"].value),
            beta=float(s["beta"].value),
            d=float(s["d"].value),
            inertia=self.params.inertia,
            **common,
        )

    def _changed(self) -> None:
        if self._syncing:
            return
        read = self.read()
        if isinstance(read, str):
            self._show_problem(read)
            return
        self.params = read
        self.update()

    # -- recomputing -------------------------------------------------------------------------
    def _show_problem(self, text: str) -> None:
        self.message.text = (
            "<div class='theorem5' style='color:#a50f15;font-size:15px;border:2px solid "
            "#a50f15;padding:10px;max-width:540px'><b>No plot: these parameters break "
            f"Theorem 5 or cannot be used.</b><br>{html.escape(text)}</div>"
        )
        self.message.visible = True
        self.plots.visible = False
        self.status.text = ""

    def update(self) -> None:
        """Recompute the basin map and every kept run for :attr:`params` (or show why not)."""
        p = self.params
        problem = p.theorem5() or p.check_view()
        if problem:
            self._show_problem(problem)
            return
        start = time.perf_counter()
        view = model.basins(p)
        self._draw_basins(view)
        self.runs = [model.run(p, x0) for x0 in self.starts]
        self._draw_runs()
        self.last_ms = (time.perf_counter() - start) * 1e3
        self.message.visible = False
        self.plots.visible = True
        self._view = view
        self._show_status()

    def _show_status(self) -> None:
        p, fr = self.params, self._view.fractions()
        shares = ", ".join(f"{model.BASIN_NAMES[b]} {fr[b]:.1%}" for b in Basin)
        margin = p.b * p.beta + abs(p.d)
        self.status.text = (
            f"<span class='theorem5-ok'>Theorem 5 holds: α = {p.alpha:.4g} > bβ + |d| = "
            f"{margin:.4g} rad/s²</span><br>"
            f"<span class='status' data-ms='{self.last_ms:.3f}'>{p.n}×{p.n} basins "
            f"({'exact simulation' if p.exact_basins else 'γ formulas'}) and {len(self.runs)} "
            f"run(s) in {self.last_ms:.1f} ms (last recompute); {shares}</span>"
        )

    def _draw_basins(self, view: model.BasinView) -> None:
        p = self.params
        dx = (view.x1[-1] - view.x1[0]) / (len(view.x1) - 1)
        dy = (view.x2[-1] - view.x2[0]) / (len(view.x2) - 1)
        self.basin_src.data = {
            "image": [view.labels],
            "x": [view.x1[0] - dx / 2],
            "y": [view.x2[0] - dy / 2],
            "dw": [view.x1[-1] - view.x1[0] + dx],
            "dh": [view.x2[-1] - view.x2[0] + dy],
        }
        names = list(view.curves)
        self.curve_src.data = {
            "xs": [view.curves[k][0] for k in names],
            "ys": [view.curves[k][1] for k in names],
            "name": [f"γ boundary {k.replace('gamma', 'γ')}" for k in names],
            "color": [_CURVE_COLORS.get(k, "#333333") for k in names],
        }
        lines = [k for k in view.sliding if k != "Σ00"]
        self.slide_src.data = {
            "xs": [list(view.sliding[k][0]) for k in lines],
            "ys": [list(view.sliding[k][1]) for k in lines],
            "name": lines,
        }
        xs, ys = view.sliding["Σ00"]
        self.sigma00_src.data = {"x": list(xs), "y": list(ys)}
        r1, r2 = self.phase.x_range, self.phase.y_range
        if (r1.start, r1.end) != p.x1_range:
            r1.start, r1.end = p.x1_range
        if (r2.start, r2.end) != p.x2_range:
            r2.start, r2.end = p.x2_range

    def _draw_runs(self) -> None:
        n = len(self.runs)
        if self.selected is None or self.selected >= n:
            self.selected = n - 1 if n else None
        colors = [RUN_COLORS[i % len(RUN_COLORS)] for i in range(n)]
        self.traj_src.data = {
            "xs": [r.x[:, 0] for r in self.runs],
            "ys": [r.x[:, 1] for r in self.runs],
            "color": colors,
            "width": [3.0 if i == self.selected else 1.5 for i in range(n)],
        }
        ev: dict[str, list[Any]] = {"x": [], "y": [], "kind": []}
        for r in self.runs:
            e = r.events()
            ev["x"] += e["x1"]
            ev["y"] += e["x2"]
            ev["kind"] += e["kind"]
        self.event_src.data = ev
        dig = [(r.digital, c) for r, c in zip(self.runs, colors, strict=True) if r.digital]
        self.dig_src.data = {
            "xs": [d.x[:, 0] for d, _ in dig],
            "ys": [d.x[:, 1] for d, _ in dig],
            "color": [c for _, c in dig],
        }
        options = [
            (str(i), f"#{i + 1}: from ({r.x0[0]:.3g}, {r.x0[1]:.3g})")
            for i, r in enumerate(self.runs)
        ]
        self._syncing = True
        try:
            self.run_select.options = options
            self.run_select.value = "" if self.selected is None else str(self.selected)
        finally:
            self._syncing = False
        self._draw_selected()

    def _draw_selected(self) -> None:
        if self.selected is None:
            for src in (self.sel_src, self.sel_ev, self.sel_dig):
                src.data = {k: [] for k in src.data}
            self.table.text = "<p>Click in the phase plane to start a run.</p>"
            self.digital_note.text = ""
            return
        r = self.runs[self.selected]
        self.sel_src.data = {"t": r.t, "x1": r.x[:, 0], "x2": r.x[:, 1], "u": r.u, "v": r.v}
        e = r.events()
        self.sel_ev.data = {"t": e["t"], "x1": e["x1"], "x2": e["x2"], "kind": e["kind"]}
        d = r.digital
        if d is None or d.error:
            self.sel_dig.data = {"t": [], "x1": [], "x2": [], "u": []}
        else:
            self.sel_dig.data = {"t": d.t, "x1": d.x[:, 0], "x2": d.x[:, 1], "u": d.u}
        self.table.text = outcome_table(r, self.params)
        if d is None:
            self.digital_note.text = ""
        elif d.error:
            self.digital_note.text = f"<p>digital run: {html.escape(d.error)}</p>"
        else:
            self.digital_note.text = (
                f"<p>digital run (dashed): {len(d.t)} samples of {self.params.period * 1e3:.4g} "
                f"ms, final state ({d.x[-1, 0]:.3g} rad, {d.x[-1, 1]:.3g} rad/s)</p>"
            )

    # -- interaction ------------------------------------------------------------------------
    def add_start(self, x1: float, x2: float) -> model.Run | None:
        """Run from ``(x1, x2)``, keep it and select it (``None`` while the parameters are
        invalid or the controls show a problem instead of the plots)."""
        if not self.plots.visible or self.params.theorem5() or self.params.check_view():
            return None
        self.starts.append((float(x1), float(x2)))
        self.runs.append(model.run(self.params, self.starts[-1]))
        self.selected = len(self.runs) - 1
        self._draw_runs()
        self._show_status()
        return self.runs[-1]

    def _on_tap(self, event: Tap) -> None:
        if event.x is not None and event.y is not None:
            self.add_start(event.x, event.y)

    def clear_runs(self) -> None:
        """Forget every run."""
        self.starts, self.runs, self.selected = [], [], None
        self._draw_runs()

    def _select_changed(self) -> None:
        if self._syncing or not self.run_select.value:
            return
        self.selected = int(self.run_select.value)
        self._draw_runs()

    def _send(self, name: str, text: str, mime: str) -> None:
        self._downloads += 1
        self._download.data = {
            "name": [name],
            "text": [text],
            "mime": [mime],
            "n": [self._downloads],
        }

    def _export_csv(self) -> None:
        if self.selected is not None and self.plots.visible:
            r = self.runs[self.selected]
            self._send(f"events_{self.selected + 1}.csv", model.events_csv(r), "text/csv")

    def _export_toml(self) -> None:
        if self.plots.visible and self.params.theorem5() is None:
            self._send("sweep.toml", model.sweep_toml(self.params), "application/toml")


def make_document(doc: Document) -> None:
    """The Bokeh application function: one :class:`Explorer` per browser session."""
    Explorer(doc)

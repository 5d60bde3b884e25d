"""The rig-floor page: a Bokeh document per browser session (needs the ``[view]`` extra).

Why Bokeh: its server pushes changes to the page over one WebSocket (a strip chart streams only
its new points, ``ColumnDataSource.stream`` with rollover), its widgets call back into Python on
the server, where the ROS client lives, and it serves BokehJS from the installed package: the
page works with no internet. It is maintained (NumFOCUS) and already in the venv through Dask's
dashboard (``[sweep]``). Panel would add a layer over the same Bokeh; Dash polls the server for
whole figures; NiceGUI brings FastAPI, Uvicorn and Vue for the same result.

Each session reads the shared :class:`~drillstring_sim.view.rigstate.RigState` (live) or its
own state of a recording (playback) every :data:`REFRESH_MS` and sends what changed: the
readouts (one HTML table), the new buckets of the visible strip-chart window, the string when a
new one arrived, the /diagnostics table and the answers of the node. Values are SI in the state;
the page shows them in the chosen unit system (remembered by the browser, localStorage).

Elements a test or a script reads carry ``data-`` attributes: ``data-signal`` / ``data-si`` /
``data-t-ns`` on each readout (the SI value exactly as received and its stamp),
``data-sim-time-ns``, ``data-model-time-s``, ``data-paused``, ``data-diag-level`` and
``data-answer`` on the node's answers.
"""

from __future__ import annotations

import html
import math
import re
import threading
import time
from collections import deque
from collections.abc import Callable
from typing import Any

import numpy as np
from bokeh.document import Document
from bokeh.events import DocumentReady
from bokeh.layouts import column, row
from bokeh.models import (
    Button,
    ColumnDataSource,
    CustomJS,
    Div,
    NumericInput,
    RadioButtonGroup,
    Range1d,
    Select,
    Slider,
    TextInput,
)
from bokeh.plotting import figure

from drillstring_sim.view import rigstate as rs
from drillstring_sim.view import series as sr
from drillstring_sim.view import units as un
from drillstring_sim.view.page import (
    ACK_TIMEOUT_S,
    MAX_UNACKED,
    PANELS,
    RENDER_PANELS_JS,
    TEMPLATE,
)

REFRESH_MS = 100  # 10 Hz
PLAYBACK_REFRESH_MS = 200  # a playback redraws whole windows
UNITS_KEY = "drillstring_sim.units"  # localStorage key of the unit system
CLOCK_MODES = ("real_time", "lockstep", "fast")
WINDOWS = {"short": sr.SHORT_WINDOW_S, "long": sr.LONG_WINDOW_S}
LEVEL_COLOURS = {0: "#2e7d32", 1: "#f9a825", 2: "#c62828", 3: "#757575"}

# strip charts: title, quantity, [(signal, colour)]
CHARTS: tuple[tuple[str, str, tuple[tuple[str, str], ...]], ...] = (
    ("Hook load", "force", (("hook_load", "#1565c0"),)),
    ("WOB", "force", (("wob", "#c62828"),)),
    ("Surface torque", "torque", (("surface_torque", "#6a1b9a"),)),
    (
        "Rotary speed",
        "speed",
        (("top_speed", "#2e7d32"), ("bit_speed", "#ef6c00"), ("rotary_cmd", "#9e9e9e")),
    ),
    ("Compensator stroke, heave", "length", (("stroke", "#00838f"), ("heave", "#5d4037"))),
    ("ROP", "rate", (("rop", "#ad1457"),)),
    ("Bit and hole depth", "depth", (("bit_depth", "#283593"), ("hole_depth", "#4e342e"))),
    ("Block position", "length", (("block_position", "#37474f"),)),
)
DRILLING_CHARTS = {"ROP", "Bit and hole depth", "Block position"}

# the page's template, its panels and the client script: view/page.py


class Answers:
    """The node's answers to this session's commands (thread-safe: ROS callbacks append)."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self.items: deque[tuple[float, bool, str]] = deque(maxlen=8)
        self.version = 0

    def add(self, ok: bool, text: str) -> None:
        with self._lock:
            self.items.append((time.time(), ok, text))
            self.version += 1

    def snapshot(self) -> tuple[int, list[tuple[float, bool, str]]]:
        with self._lock:
            return self.version, list(self.items)


def _rejected_count(state: rs.RigState, topic_suffix: str) -> int:
    for name, st in state.diagnostics.items():
        if name.endswith(": inputs"):
            for k, v in st.values.items():
                if k.endswith(topic_suffix + "/rejected"):
                    try:
                        return int(float(v))
                    except ValueError:
                        return 0
    return 0


def rejection_reason(message: str, topic: str) -> str | None:
    """The node's reason for refusing ``topic`` (table name) in an inputs status message
    (``rejected input(s): /ns/rotary_speed_cmd (1: rotary_speed_cmd: rotary speed 30 rad/s is
    outside [-25, 25] rad/s)``; node/diagnostics.py), without the count; None if not there."""
    inner = r"((?:[^()]|\([^()]*\))*)"  # the reason may hold one level of parentheses
    m = re.search(r"(?:^|[\s;])(\S*" + re.escape(topic) + r") \((\d+): " + inner + r"\)", message)
    return m.group(3) if m else None


class Session:
    """One browser page: its widgets, its unit system and window, what it has drawn."""

    def __init__(
        self,
        doc: Document,
        get_state: Callable[[], rs.RigState],
        *,
        live: Any = None,
        recording: Any = None,
        title: str = "",
    ) -> None:
        self.doc = doc
        self.get_state = get_state
        self.live = live
        self.recording = recording
        self.system = un.DEFAULT_SYSTEM
        self.window = "short"
        self.answers = Answers()
        self._drawn: dict[tuple[str, str], int | None] = {}
        self._state_id = 0
        self._seen = {"readouts": -1, "profile": -1, "string": -1, "diag": -1, "answers": -1}
        self._pending_setpoint: tuple[float, int, float] | None = None  # (rad/s, rejected, t)
        self._pending_force: tuple[float, int, float] | None = None
        self._syncing = False
        self._time_scale_revert: Any = None
        self._build(title)

    # -- layout -------------------------------------------------------------------------------
    def _build(self, title: str) -> None:
        self.title = title
        self.units_radio = RadioButtonGroup(
            labels=["SI", "Oilfield"], active=0, name="units", css_classes=["ds-units"]
        )
        self.units_radio.on_change("active", self._on_units)
        self.units_radio.js_on_change(
            "active", CustomJS(code=f"localStorage.setItem('{UNITS_KEY}', cb_obj.active)")
        )
        self.doc.js_on_event(
            DocumentReady,
            CustomJS(
                args={"r": self.units_radio},
                code=(
                    f"const v = localStorage.getItem('{UNITS_KEY}');"
                    "if (v !== null && Number(v) !== r.active) { r.active = Number(v); }"
                ),
            ),
        )
        self.window_radio = RadioButtonGroup(
            labels=["60 s", "10 min"], active=0, name="window", css_classes=["ds-window"]
        )
        self.window_radio.on_change("active", self._on_window)
        # the HTML panels: plain elements of the page template, written by a script on the
        # client from this source (a Bokeh Div is laid out again on every change)
        self.panels = ColumnDataSource({k: [""] for k in PANELS}, name="panels")
        self.panels.data = {
            "seq": [0],
            "cseq": [0],
            **{k: [""] for k in PANELS},
            "header": [f"<h2>drillstring_sim rig floor</h2>{title}"],
            "readouts": ["waiting for the node's topics ..."],
        }
        self.ack = TextInput(value="", visible=False, name="ack")
        self.ack.on_change("value", self._on_ack)
        self._sent = 0
        self._acked = 0
        self._sent_at = 0.0
        self._chart_seq = 0  # the refresh that carried the last chart update
        self._chart_at = 0.0
        self.chart_frames = 0
        render = CustomJS(args={"src": self.panels, "ack": self.ack}, code=RENDER_PANELS_JS)
        self.panels.js_on_change("data", render)
        self.panels.js_on_change("patching", render)
        self.doc.js_on_event(DocumentReady, render)
        self.x_range = Range1d(0.0, WINDOWS["short"])
        self.charts: list[tuple[str, Any, dict[str, ColumnDataSource], tuple]] = []
        figs = []
        for title_, _quantity, sigs in CHARTS:
            fig = figure(
                height=120,
                width=620,
                x_range=self.x_range,
                tools="xwheel_zoom,reset,save",
                toolbar_location=None,
                title=title_,
                name=f"chart-{title_}",
            )
            fig.title.text_font_size = "11px"
            # fewer visuals to paint per frame (every chart scrolls every frame)
            fig.xgrid.grid_line_color = None
            fig.axis.minor_tick_line_color = None
            fig.min_border_left = 60
            sources = {}
            for window in WINDOWS:
                cols: dict[str, list[float]] = {"t": []}
                for sig, _ in sigs:
                    cols |= {f"{sig}_mean": [], f"{sig}_lo": [], f"{sig}_hi": []}
                src = ColumnDataSource(cols)
                sources[window] = src
                for sig, colour in sigs:
                    if window == "long":  # the min-max band: spikes shorter than 1 s
                        band = fig.varea(
                            x="t",
                            y1=f"{sig}_lo",
                            y2=f"{sig}_hi",
                            source=src,
                            fill_color=colour,
                            fill_alpha=0.25,
                            visible=False,
                        )
                        band.tags = [window]
                    extra = (
                        {"legend_label": rs.SIGNAL_BY_NAME[sig].label}
                        if (len(sigs) > 1 and window == "short")
                        else {}
                    )
                    line = fig.line(
                        x="t",
                        y=f"{sig}_mean",
                        source=src,
                        line_color=colour,
                        line_width=1.5,
                        visible=(window == "short"),
                        **extra,
                    )
                    line.tags = [window]
            if len(sigs) > 1:
                fig.legend.location = "top_left"
                fig.legend.label_text_font_size = "9px"
                fig.legend.background_fill_alpha = 0.5
                fig.legend.padding = 2
                fig.legend.spacing = 0
            fig.xaxis.axis_label = "sim time since start (s)"
            fig.xaxis.axis_label_text_font_size = "9px"
            fig.visible = title_ not in DRILLING_CHARTS
            self.charts.append((title_, fig, sources, sigs))
            figs.append(fig)
        # the string: seawater section and hole section
        self.profile_src = ColumnDataSource({"depth": [], "x": [], "y": []})
        self.string_src = ColumnDataSource({"depth": [], "x": [], "y": []})
        self.contact_src = ColumnDataSource({"depth": [], "x": []})
        self.wall_src = ColumnDataSource({"depth": [], "lo": [], "hi": []})
        self.fig_profile = figure(
            height=470,
            width=300,
            title="Seawater section: lateral profile",
            toolbar_location=None,
            tools="",
            name="profile",
        )
        self.fig_profile.line(
            "x", "depth", source=self.profile_src, color="#1565c0", legend_label="x (drift)"
        )
        self.fig_profile.line(
            "y", "depth", source=self.profile_src, color="#ef6c00", legend_label="y"
        )
        self.fig_profile.y_range.flipped = True
        self.fig_profile.legend.location = "bottom_right"
        self.fig_hole = figure(
            height=470,
            width=300,
            title="Hole section: string, wall, contacts",
            toolbar_location=None,
            tools="",
            name="hole",
        )
        self.fig_hole.line("lo", "depth", source=self.wall_src, color="#5d4037", line_width=2)
        self.fig_hole.line(
            "hi", "depth", source=self.wall_src, color="#5d4037", line_width=2, legend_label="wall"
        )
        self.fig_hole.line("x", "depth", source=self.string_src, color="#1565c0", legend_label="x")
        self.fig_hole.line("y", "depth", source=self.string_src, color="#ef6c00", legend_label="y")
        self.fig_hole.scatter(
            "x", "depth", source=self.contact_src, color="magenta", size=7, legend_label="contact"
        )
        self.fig_hole.y_range.flipped = True
        self.fig_hole.legend.location = "bottom_right"
        controls = self._build_controls()
        # the panels' source and the acknowledgement ride on the toolbar (a root must be
        # embedded in the template to be rendered)
        self.ack.tags = [self.panels]
        self.doc.add_root(row(self.units_radio, self.window_radio, self.ack, name="toolbar"))
        self.doc.add_root(column(controls, name="controls"))
        self.doc.add_root(column(*figs, name="charts"))
        self.doc.add_root(column(self.fig_profile, self.fig_hole, name="string"))
        self.doc.template = TEMPLATE
        self.doc.title = "drillstring_sim dashboard"
        self._apply_units()

    def _build_controls(self) -> Any:
        if self.recording is not None:
            rec = self.recording
            self.slider = Slider(
                start=0.0,
                end=max(rec.duration_s, 0.01),
                value=rec.duration_s,
                step=0.01,
                title="recording time (s from its first message)",
                width=420,
                name="time",
                css_classes=["ds-time"],
            )
            self.slider.on_change("value_throttled", self._on_slider)
            self.play = Button(label="Play", width=80, name="play", css_classes=["ds-play"])
            self.play.on_click(self._on_play)
            self.speed = Select(
                value="1",
                options=["0.25", "1", "4", "16"],
                width=70,
                title="speed",
                name="speed",
                css_classes=["ds-speed"],
            )
            self.playing = False
            self.position_ns = rec.end_ns
            return column(
                Div(text=f"<b>Playback</b> of {html.escape(rec.path)}"),
                self.slider,
                row(self.play, self.speed),
            )
        if self.live is None:
            return Div(text="")
        self.setpoint = NumericInput(
            value=None,
            mode="float",
            width=120,
            name="setpoint",
            css_classes=["ds-setpoint"],
            title="rotary set-point",
        )
        self.setpoint_btn = Button(
            label="Set rotary speed", width=140, name="set-rotary", css_classes=["ds-set-rotary"]
        )
        self.setpoint_btn.on_click(self._on_setpoint)
        self.force = NumericInput(
            value=0.0,
            mode="float",
            width=120,
            name="force",
            css_classes=["ds-force"],
            title="active compensator force",
        )
        self.force_btn = Button(
            label="Force on", width=90, name="force-on", css_classes=["ds-force-on"]
        )
        self.force_btn.on_click(lambda: self._on_force(True))
        self.force_off_btn = Button(
            label="Force off", width=90, name="force-off", css_classes=["ds-force-off"]
        )
        self.force_off_btn.on_click(lambda: self._on_force(False))
        self.pause_btn = Button(
            label="Pause", width=80, name="pause", css_classes=["ds-pause"], button_type="warning"
        )
        self.pause_btn.on_click(self._on_pause)
        self.step_btn = Button(label="Step", width=60, name="step", css_classes=["ds-step"])
        self.step_btn.on_click(lambda: self._trigger("step"))
        buttons = []
        for name in ("reset", "snapshot", "restore"):
            b = Button(label=name.capitalize(), width=80, name=name, css_classes=[f"ds-{name}"])
            b.on_click(lambda name=name: self._trigger(name))
            buttons.append(b)
        self.mode = Select(
            value="real_time",
            options=list(CLOCK_MODES),
            width=110,
            title="clock mode",
            name="clock-mode",
            css_classes=["ds-clock-mode"],
        )
        self.mode.on_change("value", self._on_mode)
        self.time_scale = NumericInput(
            value=1.0,
            mode="float",
            width=80,
            title="time scale",
            name="time-scale",
            css_classes=["ds-time-scale"],
        )
        self.time_scale.on_change("value", self._on_time_scale)
        return column(
            Div(text="<b>Controls</b> (sent to the node; its answers below)"),
            row(self.setpoint, column(Div(text="&nbsp;"), self.setpoint_btn)),
            row(self.force, column(Div(text="&nbsp;"), row(self.force_btn, self.force_off_btn))),
            row(self.pause_btn, self.step_btn, *buttons),
            row(self.mode, self.time_scale),
        )

    def _panel(self, key: str, text: str) -> None:
        """Set one HTML panel (sent only when it changed)."""
        if self.panels.data[key][0] != text:
            self.panels.patch({key: [(0, text)]})

    # -- widget callbacks (the server's IO loop) -----------------------------------------------
    def _on_units(self, _attr: str, _old: int, new: int) -> None:
        self.system = un.SYSTEMS[int(new)]
        self._apply_units()
        self._redraw_all()

    def _on_window(self, _attr: str, _old: int, new: int) -> None:
        self.window = "short" if int(new) == 0 else "long"
        for _title, fig, _sources, _sigs in self.charts:
            for r in fig.renderers:
                r.visible = self.window in r.tags
        self._redraw_all()

    def _apply_units(self) -> None:
        for title, fig, _sources, sigs in self.charts:
            u = un.unit(CHARTS[[c[0] for c in CHARTS].index(title)][1], self.system)
            fig.yaxis.axis_label = u.label
            del sigs
        length = un.unit("length", self.system)
        depth = un.unit("depth", self.system)
        for fig in (self.fig_profile, self.fig_hole):
            fig.xaxis.axis_label = f"lateral offset ({length.label})"
            fig.yaxis.axis_label = f"depth below sea level ({depth.label})"
        if self.live is not None:
            self.setpoint.title = f"rotary set-point ({un.unit('speed', self.system).label})"
            self.force.title = (
                f"active compensator force ({un.unit('force', self.system).label}, up +)"
            )

    def _answer(self, ok: bool, text: str) -> None:
        self.answers.add(ok, text)

    def _on_setpoint(self) -> None:
        value = self.setpoint.value
        if value is None:
            self._answer(False, "set-point: type a number first")
            return
        rad_s = un.unit("speed", self.system).to_si(float(value))
        state = self.get_state()
        self._pending_setpoint = (rad_s, _rejected_count(state, "rotary_speed_cmd"), time.time())
        self._answer(True, self.live.publish_rotary(rad_s) + "; waiting for the node")

    def _on_force(self, on: bool) -> None:
        value = self.force.value if on else 0.0
        if value is None:
            self._answer(False, "force: type a number first")
            return
        newton = un.unit("force", self.system).to_si(float(value))
        state = self.get_state()
        self._pending_force = (newton, _rejected_count(state, "compensator/force_cmd"), time.time())
        self._answer(True, self.live.publish_force(newton) + "; waiting for the node")

    def _on_pause(self) -> None:
        paused = self.get_state().clock().get("paused") == "true"
        self.live.call_pause(not paused, self._answer)

    def _trigger(self, name: str) -> None:
        self.live.call_trigger(name, self._answer)

    def _on_mode(self, _attr: str, old: str, new: str) -> None:
        if self._syncing or new == old:
            return
        self.live.set_parameter("clock_mode", str(new), self._answer)

    def _on_time_scale(self, _attr: str, old: Any, new: Any) -> None:
        if self._syncing or new is None or new == old:
            return

        def done(ok: bool, text: str, old: Any = old) -> None:  # a ROS thread
            self._answer(ok, text)
            if not ok:
                self._time_scale_revert = old  # shown again at the next refresh

        self.live.set_parameter("time_scale", float(new), done)

    def _on_slider(self, _attr: str, _old: float, new: float) -> None:
        self.position_ns = self.recording.start_ns + round(float(new) * 1e9)
        self._load_position()

    def _on_play(self) -> None:
        self.playing = not self.playing
        self.play.label = "Pause" if self.playing else "Play"
        if self.playing and self.position_ns >= self.recording.end_ns:
            self.position_ns = self.recording.start_ns
        self._last_tick = time.monotonic()

    def _load_position(self) -> None:
        self._state = self.recording.state_at(self.position_ns)
        self._state_id += 1

    # -- drawing ------------------------------------------------------------------------------
    def _redraw_all(self) -> None:
        self._drawn.clear()
        for k in self._seen:
            self._seen[k] = -1
        for _title, _fig, sources, _sigs in self.charts:
            for src in sources.values():
                src.data = {k: [] for k in src.data}
        self.refresh(force=True)

    def _chart_columns(
        self, state: rs.RigState, sigs: tuple, window: str, full: bool
    ) -> tuple[dict[str, list[float]], int | None]:
        """New (or, ``full``, all) buckets of a chart's signals in this session's units."""
        quantity = rs.SIGNAL_BY_NAME[sigs[0][0]].quantity
        factor = un.unit(quantity, self.system).per_si
        key = (sigs[0][0], window)
        since = None if full else self._drawn.get(key)
        primary = state.strips[sigs[0][0]].window(window)
        # draw a bucket once every signal of the chart has closed it (they come on different
        # topics: a bucket drawn before one of them closed it would stay a gap)
        upto = None
        for sig, _ in sigs:
            buf = state.strips[sig].window(window)
            done = buf.open.index - 1 if buf.open is not None else None
            if done is not None:
                upto = done if upto is None else min(upto, done)
        new = [b for b in primary.closed_since(since) if upto is None or b.index <= upto]
        if not new:
            return {}, since
        idx = [b.index for b in new]
        cols: dict[str, list[float]] = {
            "t": list(sr.bucket_centres(np.array(idx), primary.bucket_s))
        }
        for sig, _ in sigs:
            buf = state.strips[sig].window(window)
            by_index = {b.index: b for b in buf.closed_since(idx[0] - 1)}
            for suffix, attr in (("mean", "mean"), ("lo", "lo"), ("hi", "hi")):
                cols[f"{sig}_{suffix}"] = [
                    getattr(by_index[k], attr) * factor if k in by_index else math.nan for k in idx
                ]
        return cols, idx[-1]

    def _on_ack(self, _attr: str, _old: str, new: str) -> None:
        try:
            self._acked = max(self._acked, int(new))
        except ValueError:
            pass

    def refresh(self, force: bool = False) -> None:
        """Periodic callback: send what changed since the last refresh, paced by the page's
        acknowledgements (MAX_UNACKED, ACK_TIMEOUT_S; ``force``: now, charts included)."""
        now = time.monotonic()
        stalled = now - self._sent_at >= ACK_TIMEOUT_S
        if not force and self._sent - self._acked > MAX_UNACKED and not stalled:
            return
        charts = force or self._acked >= self._chart_seq or now - self._chart_at >= ACK_TIMEOUT_S
        if self.recording is not None:
            self._tick_playback()
        state = self.get_state()
        drawn_as = (self._state_id, state.generation)
        full = getattr(self, "_state_drawn", None) != drawn_as
        if full:
            self._state_drawn = drawn_as
            self._drawn.clear()
            for k in self._seen:
                self._seen[k] = -1
            charts = True
        # one PATCH-DOC message per refresh: the page repaints each plot once for it
        self.doc.hold("combine")
        try:
            self._sent += 1
            with state.lock:
                self._draw_readouts(state)
                if charts:
                    self._draw_charts(state, full)
                    self._draw_string(state)
                    self._chart_seq, self._chart_at = self._sent, now
                    self.chart_frames += 1
                self._draw_diagnostics(state)
                self._sync_controls(state)
            self._draw_answers(state)
            self._sent_at = now
            self.panels.patch({"seq": [(0, self._sent)], "cseq": [(0, self.chart_frames)]})
        finally:
            self.doc.unhold()

    def _tick_playback(self) -> None:
        if not self.playing:
            return
        now = time.monotonic()
        dt = now - getattr(self, "_last_tick", now)
        self._last_tick = now
        self.position_ns = min(
            self.recording.end_ns, self.position_ns + round(dt * float(self.speed.value) * 1e9)
        )
        self._load_position()
        self._syncing = True
        self.slider.value = (self.position_ns - self.recording.start_ns) * 1e-9
        self._syncing = False
        if self.position_ns >= self.recording.end_ns:
            self.playing = False
            self.play.label = "Play"

    def _draw_charts(self, state: rs.RigState, full: bool) -> None:
        if state.t0_ns is not None and state.latest_ns is not None:
            now = (state.latest_ns - state.t0_ns) * 1e-9
            span = WINDOWS[self.window]
            start = max(0.0, now - span) if now > span else 0.0
            end = max(now, span) if now <= span else now
            if (self.x_range.start, self.x_range.end) != (start, end):
                self.x_range.update(start=start, end=end)
        drilling = state.has_drilling()
        for title, fig, sources, sigs in self.charts:
            if title in DRILLING_CHARTS:
                present = any(s in state.readouts for s, _ in sigs)
                if fig.visible != (drilling and present):
                    fig.visible = drilling and present
                if not fig.visible:
                    continue
            src = sources[self.window]
            key = (sigs[0][0], self.window)
            redo = full or key not in self._drawn
            cols, last = self._chart_columns(state, sigs, self.window, redo)
            if redo:
                src.data = cols if cols else {k: [] for k in src.data}
            elif cols:
                capacity = state.strips[sigs[0][0]].window(self.window).closed.maxlen
                src.stream(cols, rollover=capacity)
            self._drawn[key] = last

    def _readout_row(self, state: rs.RigState, name: str) -> str:
        sig = rs.SIGNAL_BY_NAME[name]
        r = state.readouts.get(name)
        if r is None:
            return ""
        if sig.quantity == "speed":
            text = un.speed_text(r.value, self.system)
        else:
            text = un.unit(sig.quantity, self.system).format(r.value)
        return (
            f"<tr><th>{html.escape(sig.label)}</th><td class='val' data-signal='{name}' "
            f"data-si='{r.value!r}' data-t-ns='{r.t_ns}'>{html.escape(text)}</td></tr>"
        )

    def _draw_readouts(self, state: rs.RigState) -> None:
        if state.version == self._seen["readouts"]:
            return
        self._seen["readouts"] = state.version
        names = [s.name for s in rs.SIGNALS if s.group == "rig"]
        if state.has_drilling():
            names += list(rs.DRILLING_SIGNALS)
        rows = "".join(self._readout_row(state, n) for n in names)
        clock = state.clock()
        paused = clock.get("paused", "")
        mode = clock.get("clock_mode", "")
        model_t = state.model_time_s()
        sim_ns = state.latest_ns
        sim_txt = "-" if sim_ns is None else f"{sim_ns * 1e-9:.3f} s"
        model_txt = "-" if model_t is None else f"{model_t:.2f} s"
        status = html.escape(mode + (" (paused)" if paused == "true" else ""))
        head = (
            f"<tr><th>Model time</th><td class='val' data-model-time-s='{model_t!r}'>"
            f"{model_txt}</td></tr><tr><th>Sim time (stamps)</th><td class='val' "
            f"data-sim-time-ns='{sim_ns}'>{sim_txt}</td></tr>"
            f"<tr><th>Clock</th><td class='val' data-paused='{paused}'>{status or '-'}</td></tr>"
        )
        self._panel("readouts", f"<table class='ds'>{head}{rows}</table>")
        frac, sev = state.stick_slip(self.window)
        span = "60 s" if self.window == "short" else "10 min"
        frac_txt = "-" if math.isnan(frac) else f"{100 * frac:.0f} %"
        sev_txt = "-" if math.isnan(sev) else f"{sev:.2f}"
        colour = (
            "#c62828"
            if not math.isnan(sev) and sev > 1.0
            else ("#f9a825" if not math.isnan(sev) and sev > 0.5 else "#2e7d32")
        )
        self._panel(
            "stick",
            f"<table class='ds'><tr><th>Stick-slip, last {span}</th><td class='val' "
            f"data-stick-fraction='{frac!r}'>stick {frac_txt}</td><td class='val' "
            f"data-severity='{sev!r}' style='color:{colour}'>severity {sev_txt}</td></tr></table>",
        )

    def _draw_string(self, state: rs.RigState) -> None:
        length = un.unit("length", self.system).per_si
        depth = un.unit("depth", self.system).per_si
        if state.profile is not None and state.profile_version != self._seen["profile"]:
            self._seen["profile"] = state.profile_version
            p = state.profile
            self.profile_src.data = {
                "depth": list(p.depth_m * depth),
                "x": list(p.x_m * length),
                "y": list(p.y_m * length),
            }
        if state.string is not None and state.string_version != self._seen["string"]:
            self._seen["string"] = state.string_version
            s = state.string
            below = s.depth_m >= s.hole_top_m if math.isfinite(s.hole_top_m) else s.depth_m > 0
            d = s.depth_m[below]
            self.string_src.data = {
                "depth": list(d * depth),
                "x": list(s.x_m[below] * length),
                "y": list(s.y_m[below] * length),
            }
            c = below & s.contact
            r = np.hypot(s.x_m[c], s.y_m[c])
            self.contact_src.data = {
                "depth": list(s.depth_m[c] * depth),
                "x": list(np.sign(s.x_m[c]) * r * length),
            }
            clear = state.clearance_m(d)
            if np.all(np.isnan(clear)) and math.isfinite(s.hole_diameter_m):
                clear = np.full(d.shape, 0.5 * s.hole_diameter_m)
            self.wall_src.data = {
                "depth": list(d * depth),
                "lo": list(-clear * length),
                "hi": list(clear * length),
            }

    def _draw_diagnostics(self, state: rs.RigState) -> None:
        if state.diag_version == self._seen["diag"]:
            return
        self._seen["diag"] = state.diag_version
        rows = []
        for name in sorted(state.diagnostics):
            st = state.diagnostics[name]
            colour = LEVEL_COLOURS.get(st.level, "#000")
            rows.append(
                f"<tr><td>{html.escape(name)}</td><td data-diag-level='{st.level_name}' "
                f"style='color:{colour};font-weight:bold'>{st.level_name}</td>"
                f"<td>{html.escape(st.message[:160])}</td></tr>"
            )
        self._panel("diag", "<b>/diagnostics</b><table class='ds'>" + "".join(rows) + "</table>")

    def _check_pending(self, state: rs.RigState) -> None:
        """A set-point sent: the node applied it (sim/applied_inputs) or refused it
        (/diagnostics inputs: the topic's rejected count went up)."""
        for attr, topic, signal in (
            ("_pending_setpoint", "rotary_speed_cmd", "rotary_cmd"),
            ("_pending_force", "compensator/force_cmd", "force_cmd"),
        ):
            pending = getattr(self, attr)
            if pending is None:
                continue
            value, rejected_before, sent = pending
            if _rejected_count(state, topic) > rejected_before:
                why = next(
                    (r for m in reversed(state.rejections) if (r := rejection_reason(m, topic))),
                    "see /diagnostics",
                )
                self._answer(False, f"{topic} {value:g}: refused by the node: {why}")
                setattr(self, attr, None)
                continue
            r = state.readouts.get(signal)
            if r is not None and abs(r.value - value) <= 1e-9 * max(1.0, abs(value)):
                self._answer(True, f"{topic} {value:g}: applied by the node")
                setattr(self, attr, None)
            elif time.time() - sent > 5.0:
                self._answer(False, f"{topic} {value:g}: neither applied nor refused in 5 s")
                setattr(self, attr, None)

    def _sync_controls(self, state: rs.RigState) -> None:
        if self.live is None:
            return
        self._check_pending(state)
        clock = state.clock()
        paused = clock.get("paused") == "true"
        label = "Resume" if paused else "Pause"
        if self.pause_btn.label != label:
            self.pause_btn.label = label
        mode = clock.get("clock_mode")
        self._syncing = True
        try:
            if mode in CLOCK_MODES and self.mode.value != mode:
                self.mode.value = mode
            ts = ((state.config or {}).get("node") or {}).get("time_scale")
            if self.time_scale.value is None and isinstance(ts, (int, float)):
                self.time_scale.value = float(ts)
            revert, self._time_scale_revert = self._time_scale_revert, None
            if revert is not None:  # the node refused the typed value: show its own again
                self.time_scale.value = revert
        finally:
            self._syncing = False

    def _draw_answers(self, state: rs.RigState) -> None:
        version, items = self.answers.snapshot()
        if version == self._seen["answers"]:
            return
        self._seen["answers"] = version
        lines = []
        for t, ok, text in reversed(items):
            stamp = time.strftime("%H:%M:%S", time.localtime(t))
            cls = "ds-answer-ok" if ok else "ds-answer-no"
            lines.append(
                f"<div class='{cls}' data-answer='{'ok' if ok else 'refused'}'>{stamp} "
                f"{html.escape(text)}</div>"
            )
        self._panel("answers", "<b>Node answers</b>" + "".join(lines))


def live_app(state: rs.RigState, live: Any, title: str) -> Callable[[Document], None]:
    """The Bokeh application function of the live dashboard."""

    def modify(doc: Document) -> None:
        s = Session(doc, lambda: state, live=live, title=title)
        doc.add_periodic_callback(s.refresh, REFRESH_MS)
        s.refresh()

    return modify


def playback_app(recording: Any, title: str) -> Callable[[Document], None]:
    """The Bokeh application function of a recording's playback (one position per page)."""

    def modify(doc: Document) -> None:
        holder: dict[str, rs.RigState] = {}
        s = Session(doc, lambda: holder["state"], recording=recording, title=title)
        original = s._load_position

        def load() -> None:
            original()
            holder["state"] = s._state

        s._load_position = load  # type: ignore[method-assign]
        s._load_position()
        doc.add_periodic_callback(s.refresh, PLAYBACK_REFRESH_MS)
        s.refresh()

    return modify

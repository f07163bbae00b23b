"""The GUI panel of ReplayViewer: builds the controls and wires them to the viewer."""

from __future__ import annotations

from typing import Any, Protocol

import numpy as np
import viser

from her_lab.her import RELABELLING_STRATEGIES as STRATEGIES

SPEEDS = {"0.25x": 0.25, "0.5x": 0.5, "1x": 1.0, "2x": 2.0, "4x": 4.0}
VIEWS = {"Task": "task", "Whole robot": "robot"}
LABELS_OFF = "off"  # the Labels dropdown entry for no labels

class PanelHost(Protocol):
    """What the panel reads and calls on its viewer (``viewer.app.ReplayViewer`` is one): the
    server and scene it draws into, the state its controls start from, and the actions they
    trigger. Declared here, so the panel needs nothing else of the viewer and imports none of it."""

    # where the controls go
    server: Any
    scene: Any
    # the state the controls show (and, for speed, loop and marker_seed, set)
    recording: Any
    recording_b: Any
    status: str
    episode: int
    episode_labels: list[str]
    step: int
    playing: bool
    speed: float
    loop: bool
    strategies: set[str]
    k: int
    show_labels: bool
    label_strategy: str
    marker_seed: int
    syncing_gui: bool  # True while the viewer writes to the controls itself: their callbacks ignore it
    buffer_on: bool
    buffer_points: int
    q_landscape_on: bool
    callbacks: Any
    camera_size: int
    camera_status: str

    @property
    def camera_available(self) -> bool: ...

    @property
    def buffer_episodes(self) -> Any: ...

    # what the controls do
    def plot(self, e: int) -> Any: ...

    def set_episode(self, episode: int) -> None: ...

    def set_step(self, step: int) -> None: ...

    def play(self) -> None: ...

    def pause(self) -> None: ...

    def set_view(self, view: str, client: Any = None) -> None: ...

    def configure_hindsight(self, strategies: set[str] | None = None, k: int | None = None,
                            labels: bool | None = None, label_strategy: str | None = None) -> None: ...

    def show_buffer_goals(self, on: bool, strategies: set[str] | None = None, max_points: int | None = None) -> None: ...

    def show_q_landscape(self, on: bool) -> None: ...

    def run_what_if(self, goal: np.ndarray) -> Any: ...


def build(v: PanelHost) -> dict[str, Any]:
    """Add all tabs to ``v.server``'s GUI; returns the handles by name."""
    gui, h = v.server.gui, {}
    tabs = gui.add_tab_group()
    with tabs.add_tab("Replay", icon=viser.Icon.PLAYER_PLAY):
        _replay_controls(v, h)
    with tabs.add_tab("HER" if v.recording_b is None else "HER (A)", icon=viser.Icon.TARGET):
        _hindsight_controls(v, h)
        _buffer_controls(v, h)
        _q_controls(v, h)
        _what_if_controls(v, h)
    with tabs.add_tab("Visualization", icon=viser.Icon.EYE):
        v.scene.mj.create_overlay_gui()
    with tabs.add_tab("Groups", icon=viser.Icon.LAYERS_INTERSECT):
        v.scene.mj.create_groups_gui()
    return h


def _replay_controls(v: PanelHost, h: dict[str, Any]) -> None:
    gui, rec, pair = v.server.gui, v.recording, v.recording_b is not None
    h["status"] = gui.add_markdown(v.status)
    if pair:  # a comparison: which agent is which, and how each did
        h["agents"] = gui.add_markdown("")
    h["episode"] = gui.add_dropdown("Episode", options=v.episode_labels, initial_value=v.episode_labels[0])
    h["play"] = gui.add_button("Play", icon=viser.Icon.PLAYER_PLAY)
    h["speed"] = gui.add_dropdown("Speed", options=list(SPEEDS), initial_value="1x")
    h["loop"] = gui.add_checkbox("Loop", initial_value=v.loop)
    h["step"] = gui.add_slider("Step", min=0, max=rec.horizon, step=1, initial_value=0)
    h["view"] = gui.add_button_group("View", options=list(VIEWS))
    h["info"] = gui.add_markdown("")
    if v.camera_available:
        h["camera"] = gui.add_image(np.zeros((v.camera_size, v.camera_size, 3), np.uint8),
                                    label="MuJoCo camera (A)" if pair else "MuJoCo camera", format="jpeg",
                                    jpeg_quality=80)
    else:
        h["camera_text"] = gui.add_markdown(f"*{v.camera_status}*")
    plot_label = "Q · distance to goal: A solid, B dashed" if pair else "Q · distance to goal · reward"
    h["plot"] = gui.add_image(v.plot(0).frame(0), label=plot_label, format="png")

    @h["episode"].on_update
    def _(_: Any) -> None:
        e = v.episode_labels.index(h["episode"].value)
        if e != v.episode:
            v.set_episode(e)

    @h["play"].on_click
    def _(_: Any) -> None:
        v.pause() if v.playing else v.play()

    @h["speed"].on_update
    def _(_: Any) -> None:
        v.speed = SPEEDS[h["speed"].value]

    @h["loop"].on_update
    def _(_: Any) -> None:
        v.loop = bool(h["loop"].value)

    @h["step"].on_update
    def _(_: Any) -> None:
        if int(h["step"].value) != v.step:
            v.set_step(int(h["step"].value))

    @h["view"].on_click
    def _(event: Any) -> None:
        v.set_view(VIEWS[h["view"].value], client=event.client)


def _redraw(v: PanelHost) -> None:
    v.set_step(v.step)


def _hindsight_controls(v: PanelHost, h: dict[str, Any]) -> None:
    gui = v.server.gui
    with gui.add_folder("Hindsight goals of transition t"):
        gui.add_markdown("Goals each strategy would relabel (s_t, a_t, s_t+1) with; green: r(ag_t+1, g') = 0, "
                         "red: -1. Shapes: final ■, future ●, episode ◆, random ▲; label j = source step.")
        for name in STRATEGIES:
            h[f"strategy_{name}"] = gui.add_checkbox(name, initial_value=name in v.strategies)
        h["k"] = gui.add_slider("k", min=1, max=16, step=1, initial_value=v.k)
        h["labels"] = gui.add_dropdown("Labels", options=[LABELS_OFF, *STRATEGIES],
                                       initial_value=v.label_strategy if v.show_labels else LABELS_OFF,
                                       hint="whose goals carry labels in 3D (all are listed below)")
        h["resample"] = gui.add_button("Resample goals")
        h["goals_text"] = gui.add_markdown("")

    def _changed(_: Any) -> None:
        if v.syncing_gui:
            return
        chosen = {name for name in STRATEGIES if h[f"strategy_{name}"].value}
        on = h["labels"].value != LABELS_OFF
        label = h["labels"].value if on else v.label_strategy
        if (chosen, int(h["k"].value), on, label) != (v.strategies, v.k, v.show_labels, v.label_strategy):
            v.configure_hindsight(chosen, int(h["k"].value), on, label)

    for key in [f"strategy_{name}" for name in STRATEGIES] + ["k", "labels"]:
        h[key].on_update(_changed)

    @h["resample"].on_click
    def _(_: Any) -> None:
        v.marker_seed += 1
        _redraw(v)


def _buffer_controls(v: PanelHost, h: dict[str, Any]) -> None:
    gui = v.server.gui
    with gui.add_folder("Buffer goals", expand_by_default=False):
        gui.add_markdown("The hindsight goals each strategy gives every stored transition, coloured by "
                         "strategy: final red, future green, episode purple, random brown.")
        h["buffer_on"] = gui.add_checkbox("Show the buffer's goals", initial_value=v.buffer_on)
        h["buffer_strategy"] = gui.add_dropdown("Strategies", options=["all", *STRATEGIES], initial_value="all")
        h["buffer_points"] = gui.add_slider("Points per strategy", min=100, max=5000, step=100,
                                            initial_value=v.buffer_points, hint="a sample is drawn: keeps the browser fast")
        h["buffer_text"] = gui.add_markdown(f"*{v.buffer_episodes.source}*")

    def _changed(_: Any) -> None:
        if v.syncing_gui:
            return
        choice = h["buffer_strategy"].value
        v.show_buffer_goals(bool(h["buffer_on"].value), set(STRATEGIES) if choice == "all" else {choice},
                            int(h["buffer_points"].value))

    for key in ("buffer_on", "buffer_strategy", "buffer_points"):
        h[key].on_update(_changed)


def _q_controls(v: PanelHost, h: dict[str, Any]) -> None:
    gui, enabled = v.server.gui, v.callbacks.q_landscape is not None
    with gui.add_folder("Q landscape"):
        h["q_on"] = gui.add_checkbox("Show Q(s, mu(s,g), g)", initial_value=False, disabled=not enabled,
                                     hint=None if enabled else "needs an agent")
        h["q_text"] = gui.add_markdown("candidate goals on a grid around the table, viridis: low to high Q"
                                       if enabled else "*needs an agent (ReplayViewer(recording, agent=...))*")

    @h["q_on"].on_update
    def _(_: Any) -> None:
        if bool(h["q_on"].value) != v.q_landscape_on:
            v.show_q_landscape(bool(h["q_on"].value))


def _what_if_controls(v: PanelHost, h: dict[str, Any]) -> None:
    gui, enabled = v.server.gui, v.callbacks.what_if is not None
    with gui.add_folder("What-if goal"):
        h["what_if_on"] = gui.add_checkbox("Drag a new goal", initial_value=False, disabled=not enabled)
        h["what_if_text"] = gui.add_markdown("on release the agent runs from this step toward it"
                                             if enabled else "*needs an agent (ReplayViewer(recording, agent=...))*")
    h["gizmo"] = v.server.scene.add_transform_controls(
        "/overlays/what_if_gizmo", scale=0.15, disable_rotations=True, visible=False,
        position=v.recording.g[0, 0])

    @h["what_if_on"].on_update
    def _(_: Any) -> None:
        h["gizmo"].visible = bool(h["what_if_on"].value)
        if not h["gizmo"].visible:
            v.scene.set_what_if(None)

    @h["gizmo"].on_update
    def _(event: Any) -> None:
        if getattr(event, "phase", "end") != "end":
            return
        try:
            v.run_what_if(np.asarray(h["gizmo"].position))
        except Exception as err:  # show the failure in the panel, keep the server up
            h["what_if_text"].content = f"what-if failed: {type(err).__name__}: {err}"

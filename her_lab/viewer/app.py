"""ReplayViewer: a viser server that replays a Recording in the browser.

Panel: episode selector, play/pause, speed, step slider, the camera views (task or
whole robot), the MuJoCo camera image and an episode plot (Q, distance, reward,
cursor at the step); HER tab: hindsight goals per strategy (k selectable, one
strategy labelled, all listed with source step and reward), the buffer's goals (the
hindsight goals each strategy gives every stored transition, beside the desired
goals), Q landscape and the what-if goal. ``ReplayViewer.compare(a, b)`` replays two
agents' recordings of the same episodes side by side (viewer.compare), their Q and
distance curves on one plot. The viewer holds no RL logic: hindsight markers come from
viewer.analysis, buffer goals from her_lab.goal_clouds, Q and rollouts from callbacks.
"""

from __future__ import annotations

import threading
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import Any

import numpy as np

from her_lab.goal_clouds import GoalCloud, StoredEpisodes, cloud_table, goal_clouds
from her_lab.her import RELABELLING_STRATEGIES, GoalStrategy
from her_lab.record import GoalAgentLike, Recording, RecordingError, check_same_episodes, restore_state
from her_lab.viewer import compare as pair
from her_lab.viewer.analysis import (
    AgentCallbacks,
    HindsightMarkers,
    WhatIf,
    agent_callbacks,
    goal_grid,
    hindsight_markers,
)
from her_lab.viewer.camera import OffscreenCamera
from her_lab.viewer.gui import LABELS_OFF
from her_lab.viewer.plot import ComparisonPlot, Curves, EpisodePlot

STRATEGIES = RELABELLING_STRATEGIES
CAMERA_MIN_INTERVAL = 0.15  # seconds between camera frames: keeps playback cheap
BUFFER_POINTS = 1000  # buffer goals drawn per strategy (a sample): keeps the browser fast
BUFFER_K = 4  # hindsight goals per stored transition in the buffer's clouds


class ReplayViewer:
    """Serve ``recording`` at http://host:port (the next free port if it is busy; 0 =
    any free port). ``agent`` (or ``callbacks``) enables the Q landscape and what-if
    goal. ``camera=False`` or a missing GL backend runs without camera images.
    ``buffer``: the stored episodes whose goal clouds the Buffer control shows (a run's
    replay buffer, her_lab.goal_clouds.load_stored_episodes); default the recording's own.
    ``compare``: a second agent's recording of the same episodes, replayed beside
    ``recording`` (see ``ReplayViewer.compare``); the HER tab and camera show agent A."""

    def __init__(self, recording: Recording, agent: GoalAgentLike | None = None, port: int = 8080,
                 host: str = "127.0.0.1", callbacks: AgentCallbacks | None = None, camera: bool = True,
                 camera_size: int = 480, buffer: StoredEpisodes | None = None, compare: Recording | None = None,
                 labels: tuple[str, str] | None = None):
        recording.check()
        if buffer is not None and buffer.env_id != recording.env_id:
            raise RecordingError(f"the buffer is of {buffer.env_id}, the recording of {recording.env_id}: "
                                 "show a buffer beside episodes of the same env")
        if compare is not None:
            compare.check()
            check_same_episodes(recording, compare)
        self.buffer = buffer
        self.buffer_on, self.buffer_points, self.buffer_strategies = False, BUFFER_POINTS, set(STRATEGIES)
        self.buffer_clouds: dict[str, GoalCloud] = {}
        self.recording_b = compare
        self.labels = labels or (pair.source_name(recording), pair.source_name(compare) if compare else "")
        self.scene_b: Any = None
        self.recording, self.host, self.requested_port = recording, host, port
        self._agent = agent if callbacks is None else None
        self.callbacks = callbacks or (agent_callbacks(agent, recording) if agent is not None else AgentCallbacks())
        self.camera_enabled, self.camera_size = camera, min(int(camera_size), 480)
        self.episode, self.step = 0, 0
        self.playing, self.speed, self.loop = False, 1.0, True
        self.k, self.strategies, self.show_labels, self.marker_seed = 4, set(STRATEGIES), True, 0
        self.label_strategy = GoalStrategy.FUTURE.value  # the one strategy whose goals carry labels in 3D
        self.markers: list[HindsightMarkers] = []
        self.q_landscape_on, self.what_if_result, self.syncing_gui = False, None, False
        self.server: Any = None
        self.scene: Any = None
        self.camera_status = "not started"
        self.timings: dict[str, float] = {}
        self._lock = threading.RLock()
        self._stop = threading.Event()
        self._player: threading.Thread | None = None
        self._plots: dict[int, EpisodePlot] = {}
        self._cam_pool: ThreadPoolExecutor | None = None
        self._cam_state: dict[str, Any] = {"pending": False, "last": 0.0, "target": (0, 0)}
        self._grid = goal_grid(recording)
        self._watcher: Any = None  # the watched recording file's FileWatcher, see watch()
        self.reload_status = ""
        self.status = ""  # the panel's status line, see set_status()

    @classmethod
    def compare(cls, a: Recording, b: Recording, labels: tuple[str, str] | None = None,
                **kwargs: Any) -> "ReplayViewer":
        """A viewer of two agents on the same episodes (``record_pair``): A's scene and
        B's side by side, each titled with its label (default: the checkpoint file
        names), both agents' Q and distance curves on one plot. ``kwargs`` as for
        ReplayViewer (``agent`` is agent A's, for the HER tab)."""
        return cls(a, compare=b, labels=labels, **kwargs)

    # ------------------------------------------------------------------ lifecycle
    @property
    def port(self) -> int:
        return self.server.get_port() if self.server is not None else self.requested_port

    @property
    def url(self) -> str:
        return f"http://{self.host}:{self.port}"

    def start(self) -> "ReplayViewer":
        """Open the server, build the scene and GUI, show step 0; returns self."""
        import viser

        from her_lab.viewer.scene import ReplayScene, apply_view

        if self.server is not None:
            return self
        self.server = viser.ViserServer(host=self.host, port=self.requested_port, verbose=False)
        if self.requested_port not in (0, self.port):
            print(f"her_lab viewer: port {self.requested_port} is busy, using {self.port} instead")
        if self.recording_b is None:
            self.scene = ReplayScene(self.server, self.recording)
        else:
            view = pair.comparison_view(self.recording, self.recording_b)
            self.scene = ReplayScene(self.server, self.recording, view=view, title=f"A: {self.labels[0]}")
            self.scene_b = pair.add_scene_b(self.server, self.recording_b, view, f"B: {self.labels[1]}")
        self.timings["scene_build_s"] = self.scene.build_seconds
        self._reward_fn = self.scene.env.unwrapped.compute_reward
        self._init_camera()
        apply_view(self.server, self.scene.view)
        self._build_gui()
        self.set_step(0)
        self._player = threading.Thread(target=self._play_loop, name="her_lab-replay", daemon=True)
        self._player.start()
        print(f"her_lab viewer: {self.url}")
        return self

    def close(self) -> None:
        """Stop playback, the file watcher, the camera thread and the server."""
        self._stop.set()
        if self._watcher is not None:
            self._watcher.stop()
            self._watcher = None
        if self._player is not None and self._player is not threading.current_thread():
            self._player.join(timeout=10)  # (a step being drawn finishes before the server goes)
            self._player = None
        if self._cam_pool is not None:
            self._cam_pool.submit(self._close_camera).result(timeout=10)
            self._cam_pool.shutdown(wait=True)
            self._cam_pool = None
        if self.server is not None:
            self.server.stop()
            self.scene.close()
            if self.scene_b is not None:
                self.scene_b.close()
            self.server = None

    def serve_forever(self) -> None:
        """start(), then block until Ctrl+C."""
        self.start()
        try:
            while not self._stop.wait(1.0):
                pass
        except KeyboardInterrupt:
            pass
        finally:
            self.close()

    def __enter__(self) -> "ReplayViewer":
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.close()

    # ------------------------------------------------------------------ public controls
    def _require_started(self) -> None:
        if self.scene is None or self.server is None:
            raise RuntimeError("the viewer is not running: call start() first (or it was closed)")

    def set_step(self, step: int) -> None:
        """Show step ``step`` (clipped to [0, T]) of the current episode."""
        self._require_started()
        with self._lock:
            t0 = time.perf_counter()
            self.step = int(np.clip(step, 0, self.recording.horizon))
            self.scene.show(self.episode, self.step)
            if self.scene_b is not None:
                self.scene_b.show(self.episode, self.step)
            self._update_markers()
            self._update_q_landscape()
            self._update_panel()
            self.timings["step_update_s"] = time.perf_counter() - t0
        self._request_camera()

    def set_episode(self, episode: int) -> None:
        """Switch to ``episode`` at step 0 (clears the what-if trajectory)."""
        self._require_started()
        with self._lock:
            self.episode = self.recording.episode(episode)
            self.what_if_result = None
            self.scene.set_what_if(None)
            self._gui["episode"].value = self.episode_labels[self.episode]
            self._place_what_if_gizmo()
            self.set_step(0)

    def play(self) -> None:
        self.playing = True
        self._gui["play"].label = "Pause"

    def pause(self) -> None:
        self.playing = False
        self._gui["play"].label = "Play"

    def configure_hindsight(self, strategies: set[str] | None = None, k: int | None = None,
                            labels: bool | None = None, label_strategy: str | None = None) -> None:
        """Which strategies' hindsight goals to draw, how many (k), whether labelled and
        which strategy's goals carry the labels; keeps the GUI in sync and redraws."""
        with self._lock:
            if strategies is not None:
                unknown = set(strategies) - set(STRATEGIES)
                if unknown:
                    raise ValueError(f"unknown strategies {sorted(unknown)}; choose from {STRATEGIES}")
                self.strategies = set(strategies)
            if label_strategy is not None:
                if label_strategy not in STRATEGIES:
                    raise ValueError(f"unknown label strategy {label_strategy!r}; choose from {STRATEGIES}")
                self.label_strategy = label_strategy
            self.k = self.k if k is None else int(np.clip(k, 1, 16))
            self.show_labels = self.show_labels if labels is None else bool(labels)
            self.syncing_gui = True  # the GUI callbacks ignore our own writes
            try:
                for name in STRATEGIES:
                    self._gui[f"strategy_{name}"].value = name in self.strategies
                self._gui["k"].value = self.k
                self._gui["labels"].value = self.label_strategy if self.show_labels else LABELS_OFF
            finally:
                self.syncing_gui = False
            self.set_step(self.step)

    def set_view(self, view: str, client: Any = None) -> None:
        """Move the camera to ``view``: "task" (table, block, gripper and goal, the first
        view) or "robot" (the whole robot); one browser (a viser client) or all."""
        from her_lab.viewer.layout import robot_view
        from her_lab.viewer.scene import apply_view, move_client

        self._require_started()
        poses = {"task": self.scene.view, "robot": robot_view(None if self.recording_b is None else pair.B_OFFSET)}
        if view not in poses:
            raise ValueError(f"unknown view {view!r}; choose from {sorted(poses)}")
        if client is None:
            apply_view(self.server, poses[view])
        else:
            move_client(client, poses[view])

    def show_q_landscape(self, on: bool) -> None:
        """Toggle the Q landscape (needs an agent); keeps the GUI in sync."""
        if on and self.callbacks.q_landscape is None:
            raise RuntimeError("the Q landscape needs an agent: ReplayViewer(recording, agent=...)")
        with self._lock:
            self.q_landscape_on = bool(on)
            self._gui["q_on"].value = self.q_landscape_on
            self.set_step(self.step)

    @property
    def buffer_episodes(self) -> StoredEpisodes:
        """The stored episodes of the Buffer control: ``buffer``, else the recording's."""
        return self.buffer if self.buffer is not None else StoredEpisodes.from_recording(self.recording)

    def show_buffer_goals(self, on: bool, strategies: set[str] | None = None, max_points: int | None = None) -> None:
        """Show (or hide) the hindsight goals each strategy gives the buffer's transitions
        (her_lab.goal_clouds, k = BUFFER_K), at most ``max_points`` drawn per strategy, and
        the desired goals; the panel lists each strategy's goals, spread and share of r = 0."""
        self._require_started()
        with self._lock:
            if strategies is not None:
                unknown = set(strategies) - set(STRATEGIES)
                if unknown or not strategies:
                    raise ValueError(f"unknown strategies {sorted(unknown)}; choose one or more of {STRATEGIES}")
                self.buffer_strategies = set(strategies)
            if max_points is not None:
                self.buffer_points = max(1, int(max_points))
            self.buffer_on = bool(on)
            self.syncing_gui = True
            try:
                self._gui["buffer_on"].value = self.buffer_on
                self._gui["buffer_points"].value = int(np.clip(self.buffer_points, 100, 5000))
                self._gui["buffer_strategy"].value = _strategy_choice(self.buffer_strategies)
            finally:
                self.syncing_gui = False
            self._draw_buffer_goals()

    def _draw_buffer_goals(self) -> None:
        if not self.buffer_on:
            self.scene.set_buffer_goals(None)
            self._gui["buffer_text"].content = f"*{self.buffer_episodes.source}*"
            return
        episodes = self.buffer_episodes
        if not self.buffer_clouds:  # computed once per buffer, then only redrawn
            self.buffer_clouds = goal_clouds(episodes, BUFFER_K, self._reward_fn, np.random.default_rng(0))
        shown = {s: c for s, c in self.buffer_clouds.items() if s in self.buffer_strategies}
        rng = np.random.default_rng(1)
        self.scene.set_buffer_goals({s: c.subsample(self.buffer_points, rng).goals for s, c in shown.items()},
                                    episodes.g)
        drawn = min(self.buffer_points, max((len(c) for c in shown.values()), default=0))
        self._gui["buffer_text"].content = "\n".join([
            f"{episodes.source}: {episodes.n_episodes} episodes, k = {BUFFER_K} goals per transition, "
            f"up to {drawn} drawn per strategy; blue diamonds: desired goals g.", "", cloud_table(self.buffer_clouds)])

    def _place_what_if_gizmo(self) -> None:
        gizmo = self._gui.get("gizmo")
        if gizmo is not None:
            gizmo.position = self.recording.g[self.episode, 0]

    def marker_rng(self, strategy: str) -> np.random.Generator:
        """The generator the markers of ``strategy`` at the current step are drawn with."""
        return np.random.default_rng([self.marker_seed, self.episode, self.step, STRATEGIES.index(strategy)])

    def run_what_if(self, goal: np.ndarray) -> WhatIf:
        """Run the what-if callback from the current step toward ``goal`` (3,) and draw it."""
        if self.callbacks.what_if is None:
            raise RuntimeError("what-if needs an agent: ReplayViewer(recording, agent=...)")
        result = self.callbacks.what_if(self.episode, self.step, np.asarray(goal, dtype=np.float64))
        with self._lock:
            self.what_if_result = result
            self.scene.set_what_if(result)
            self._gui["what_if_text"].content = (
                f"what-if from step {self.step}: **{'success' if result.success_at_end else 'failure'}** "
                f"after {len(result.reward)} steps, final |ag-g| = "
                f"{np.linalg.norm(result.ag[-1] - result.goal):.3f}")
        return result

    # ------------------------------------------------------------------ a replaced recording
    def watch(self, path: str | Path, interval: float = 1.0) -> "ReplayViewer":
        """Reload the recording whenever the file at ``path`` is replaced (re-recorded after
        more training, say); a broken or foreign file is reported and the old one kept. What
        happened is said in the status line and the terminal (``reload_status``)."""
        from her_lab.viewer.watch import FileWatcher

        if self._watcher is not None:
            self._watcher.stop()
        self._watcher = FileWatcher(Path(path), self._reload_file, interval, report=self._report_reload,
                                    errors=()).start()
        return self

    def _reload_file(self, path: Path) -> str:
        try:
            self.reload_recording(Recording.load(path))
            self.reload_status = f"reloaded {path.name}: {self.recording.n_episodes} episodes"
        except (RecordingError, OSError, ValueError) as err:
            self.reload_status = f"kept the previous recording: {err}"
        return self.reload_status

    def _report_reload(self, text: str) -> None:
        print(f"her_lab viewer: {text}", flush=True)
        if self.server is not None:
            self.set_status(text)

    def reload_recording(self, recording: Recording, agent: GoalAgentLike | None = None) -> None:
        """Show ``recording`` instead of the current one (same env id); every client follows.
        ``agent``, if given, replaces the agent behind the Q landscape and the what-if goal."""
        recording.check()
        if self.recording_b is not None:
            raise RecordingError("a comparison view keeps its two recordings; start a new one for others")
        if recording.env_id != self.recording.env_id:
            raise RecordingError(f"the new recording is of {recording.env_id}, the viewer shows "
                                 f"{self.recording.env_id}: start another `her-lab view` for it")
        self._require_started()
        with self._lock:
            self.recording = self.scene.recording = recording
            self._agent = agent if agent is not None else self._agent
            if self._agent is not None:
                self.callbacks = agent_callbacks(self._agent, recording)
            self._plots.clear()
            self._grid = goal_grid(recording)
            if self.buffer is None:  # the clouds were the old recording's
                self.buffer_clouds = {}
                self._draw_buffer_goals()
            self.episode_labels = _episode_labels(recording)
            self.episode = min(self.episode, recording.n_episodes - 1)
            self._gui["episode"].options = self.episode_labels
            self._gui["episode"].value = self.episode_labels[self.episode]
            self.what_if_result = None
            self.scene.set_what_if(None)
            self._place_what_if_gizmo()
            self.set_step(min(self.step, recording.horizon))

    def set_status(self, text: str) -> None:
        """The status line under the episode list (markdown), e.g. which epoch of a run is shown."""
        self._require_started()
        self.status = text
        self._gui["status"].content = text

    # ------------------------------------------------------------------ per-step drawing
    def _update_markers(self) -> None:
        self.markers = [hindsight_markers(self.recording, self.episode, self.step, s, self.k, self.marker_rng(s),
                                          self._reward_fn) for s in STRATEGIES if s in self.strategies]
        self.scene.set_markers(self.markers, self.label_strategy if self.show_labels else None)
        self._gui["goals_text"].content = goals_table(self.markers, self.step, self.recording.horizon)

    def _update_q_landscape(self) -> None:
        if not (self.q_landscape_on and self.callbacks.q_landscape):
            self.scene.set_q_landscape(None)
            return
        q = self.callbacks.q_landscape(self.recording.obs[self.episode, self.step], self._grid)
        self.scene.set_q_landscape(self._grid, q)
        self._gui["q_text"].content = f"Q(s, mu(s,g), g) over {len(q)} goals: min {q.min():.2f}, max {q.max():.2f}"

    def _update_panel(self) -> None:
        rec, e, s = self.recording, self.episode, self.step
        t = min(s, rec.horizon - 1)
        self._gui["step"].value = s
        if self.recording_b is None:
            self._gui["info"].content = (
                f"step **{s}/{rec.horizon}** · r_{t} = {rec.reward[e, t]:+.0f} · Q = {rec.q_value[e, t]:.2f} · "
                f"|ag-g| = {rec.distance_to_goal(e)[s]:.3f} · success {bool(rec.success[e, t])}")
        else:
            self._gui["agents"].content = pair.agents_text(rec, self.recording_b, self.labels, e)
            self._gui["info"].content = pair.step_text(rec, self.recording_b, e, s)
        self._gui["plot"].image = self.plot(e).frame(s)

    def plot(self, e: int) -> EpisodePlot | ComparisonPlot:
        """The plot of episode ``e`` (made once, then kept): Q / distance / reward, or in a
        comparison both agents' Q and distance."""
        if e not in self._plots:
            rec = self.recording
            if self.recording_b is None:
                self._plots[e] = EpisodePlot(rec.q_value[e], rec.distance_to_goal(e), rec.reward[e],
                                             rec.distance_threshold)
            else:
                curves = [Curves.of(rec, e, f"A: {self.labels[0]}"), Curves.of(self.recording_b, e, f"B: {self.labels[1]}")]
                self._plots[e] = ComparisonPlot(curves, rec.distance_threshold)
        return self._plots[e]

    # ------------------------------------------------------------------ camera thread
    def _init_camera(self) -> None:
        if not self.camera_enabled:
            self.camera_status = "camera images off (camera=False)"
            return
        self._cam_pool = ThreadPoolExecutor(max_workers=1, thread_name_prefix="her_lab-camera")
        self.camera_status = self._cam_pool.submit(self._open_camera).result()

    def _open_camera(self) -> str:
        """Runs in the camera thread, which owns the GL context."""
        from her_lab.envs import make_env

        env = make_env(self.recording.env_id)
        env.reset(seed=self.recording.seed)
        cam = OffscreenCamera(env.unwrapped.model, self.camera_size, self.camera_size)
        self._cam_state.update(env=env, cam=cam)
        return cam.status

    def _close_camera(self) -> None:
        if "cam" in self._cam_state:
            self._cam_state["cam"].close()
            self._cam_state["env"].close()

    @property
    def camera_available(self) -> bool:
        return "cam" in self._cam_state and self._cam_state["cam"].available

    def render_camera(self, episode: int | None = None, step: int | None = None) -> np.ndarray | None:
        """The camera image (H, W, 3) of a step (default: the current one), None without GL."""
        if self._cam_pool is None or not self.camera_available:
            return None
        e = self.episode if episode is None else episode
        s = self.step if step is None else step
        return self._cam_pool.submit(self._render_frame, e, s).result()

    def _render_frame(self, e: int, s: int) -> np.ndarray | None:
        t0 = time.perf_counter()
        env = self._cam_state["env"]
        restore_state(env, self.recording, e, s)
        img = self._cam_state["cam"].render(env.unwrapped.data)
        self.timings["camera_frame_s"] = time.perf_counter() - t0
        return img

    def _request_camera(self) -> None:
        """Ask for the current step's image; requests made while one waits are merged."""
        if self._cam_pool is None or not self.camera_available:
            return
        state = self._cam_state
        state["target"] = (self.episode, self.step)
        if not state["pending"]:
            state["pending"] = True
            self._cam_pool.submit(self._camera_job)

    def _camera_job(self) -> None:
        state = self._cam_state
        wait = state["last"] + CAMERA_MIN_INTERVAL - time.perf_counter()
        if wait > 0:
            time.sleep(wait)
        state["pending"] = False
        img = self._render_frame(*state["target"])
        state["last"] = time.perf_counter()
        if img is not None and self.server is not None:
            self._gui["camera"].image = img

    # ------------------------------------------------------------------ playback
    def _play_loop(self) -> None:
        while not self._stop.wait(self.recording.dt / self.speed):
            if self.server is None:
                continue
            if not self.playing:
                continue
            nxt = self.step + 1
            if nxt > self.recording.horizon:
                if not self.loop:
                    self.pause()
                    continue
                nxt = 0
            try:
                self.set_step(nxt)
            except Exception as err:  # keep the thread alive; say what went wrong
                if self._stop.is_set():
                    return  # close() ran while this step was being drawn
                print(f"her_lab viewer: playback stopped: {type(err).__name__}: {err}")
                self.playing = False

    # ------------------------------------------------------------------ GUI
    def _build_gui(self) -> None:
        from her_lab.viewer import gui

        self.episode_labels = (_episode_labels(self.recording) if self.recording_b is None
                               else pair.episode_labels(self.recording, self.recording_b))
        self._gui = gui.build(self)


def goals_table(markers: list[HindsightMarkers], step: int, horizon: int) -> str:
    """The panel's list of the hindsight goals of transition ``step``: strategy, source
    step j, the recomputed reward r(ag_t+1, g') and g' itself, as a markdown table."""
    if step >= horizon:
        return f"*step {step} is the final state: it starts no transition, so nothing is relabelled*"
    rows = [f"| {m.strategy} | {j} | {'0' if r == 0 else f'{r:.0f}'} | {g[0]:.3f}, {g[1]:.3f}, {g[2]:.3f} |"
            for m in markers for j, r, g in zip(m.source_steps, m.reward, m.goals)]
    if not rows:
        return "*no strategy chosen*"
    return "\n".join([f"goals for transition t = {step}:", "", "| strategy | j | r | g' |", "|---|---|---|---|", *rows])


def _strategy_choice(strategies: set[str]) -> str:
    """The Buffer control's dropdown entry for a set of strategies: "all" or the one."""
    return next(iter(strategies)) if len(strategies) == 1 else "all"


def _episode_labels(recording: Recording) -> list[str]:
    """The episode selector's entries: "3: success"."""
    return [f"{e}: {'success' if s else 'failure'}" for e, s in enumerate(recording.success_at_end)]

"""The 3D scene of a replay, without GUI: the Fetch robot and table (mjviser, in the
model's own colours), the desired goal with its success radius, the achieved goal,
trails, hindsight markers with their labels, the Q landscape, what-if
trajectories, the buffer's hindsight goal clouds, the camera views and an optional title.
Shared by the live viewer and export_html, so both show the same first view."""

from __future__ import annotations

import time
from typing import Any

import numpy as np

from her_lab.her import GoalStrategy
from her_lab.plots import STRATEGY_COLORS
from her_lab.record import Recording, restore_state
from her_lab.viewer.analysis import HindsightMarkers, WhatIf
from her_lab.viewer.layout import CameraPose, disc_box, layout_labels, task_points, task_view

GRIP_RGB = np.array([40, 170, 255])
OBJECT_RGB = np.array([255, 190, 30])
GOAL_RGB = (60, 110, 255)
ACHIEVED_RGB = (255, 120, 0)
WHAT_IF_RGB = (230, 60, 230)
REACHED_RGB = np.array([40, 200, 60], dtype=np.uint8)
MISSED_RGB = np.array([220, 40, 40], dtype=np.uint8)
LEADER_RGB = (90, 90, 90)
DIM = 0.35  # brightness of the trail after the current step
LABEL_SCALE = 1.0  # viser font_screen_scale of the hindsight labels: 12 px per em
TITLE_SCALE = 1.5  # font_screen_scale of a scene's title (the agent's name in a comparison)
MERGE_RADIUS = 0.015  # m: hindsight goals this close with the same reward share one label
BUFFER_POINT_SIZE = 0.012  # m: the points of the buffer's goal clouds
_MUJOCO_DEFAULT_RGBA = (0.5, 0.5, 0.5, 1.0)
# The light viser's client uses when no server sends an environment map: its "city" preset
# at intensity 1. The live scene asks for it (over mjviser's "warehouse" at 0.8) so that a
# live page looks like an exported one, which carries no map (see export._serialize).
CLIENT_ENVIRONMENT = {"hdri": "city", "environment_intensity": 1.0}


def reward_colors(rewards: np.ndarray) -> np.ndarray:
    """Reward 0 -> green, -1 -> red (linear between), shape (k,) -> (k, 3) uint8."""
    w = np.clip(-np.asarray(rewards, dtype=np.float64), 0.0, 1.0)[:, None]
    return ((1 - w) * REACHED_RGB + w * MISSED_RGB).astype(np.uint8)


def value_colors(values: np.ndarray) -> np.ndarray:
    """Viridis colours of values scaled to their own [min, max], (N,) -> (N, 3) uint8."""
    from matplotlib import colormaps

    v = np.asarray(values, dtype=np.float64)
    span = np.ptp(v) if v.size and np.isfinite(v).all() else 0.0
    unit = (v - v.min()) / span if span > 0 else np.full(v.shape, 0.5)
    return (colormaps["viridis"](unit)[:, :3] * 255).astype(np.uint8)


def strategy_rgb(strategy: str) -> tuple[int, int, int]:
    """The colour of ``strategy`` in the pictures (her_lab.plots.STRATEGY_COLORS), as 0-255 RGB."""
    from matplotlib.colors import to_rgb

    return tuple(int(round(255 * c)) for c in to_rgb(STRATEGY_COLORS[strategy]))  # type: ignore[return-value]


def apply_view(server: Any, pose: CameraPose, clients: bool = True) -> None:
    """Start new browsers at ``pose`` and, with ``clients``, move the connected ones there."""
    server.scene.set_up_direction("+z")
    server.initial_camera.fov = pose.fov
    server.initial_camera.position = pose.position
    server.initial_camera.look_at = pose.look_at
    if clients:
        for client in server.get_clients().values():
            move_client(client, pose)


def move_client(client: Any, pose: CameraPose) -> None:
    """Move one browser's camera to ``pose``."""
    with client.atomic():
        client.camera.fov = pose.fov
        client.camera.position = pose.position
        client.camera.look_at = pose.look_at
        client.camera.up_direction = (0.0, 0.0, 1.0)


def title_position(recording: Recording) -> np.ndarray:
    """Where a scene's title goes, (3,): above the middle of the task (``task_points``)."""
    pts = task_points(recording)
    return np.array([*(pts.min(0) + pts.max(0))[:2] / 2, pts[:, 2].max() + 0.25])


def label_groups(markers: HindsightMarkers, radius: float = MERGE_RADIUS) -> list[tuple[str, np.ndarray]]:
    """One (text, position (3,)) per group of hindsight goals within ``radius`` of the
    group's first goal with the same reward: ``"j=38,41 r=0"`` (j = source step)."""
    groups: list[tuple[np.ndarray, float, list[int]]] = []
    for goal, j, r in zip(markers.goals, markers.source_steps, markers.reward):
        for center, reward, steps in groups:
            if reward == r and np.linalg.norm(goal - center) < radius:
                steps.append(int(j))
                break
        else:
            groups.append((goal, float(r), [int(j)]))
    return [(f"j={','.join(map(str, sorted(set(steps))))} r={'0' if reward == 0 else f'{reward:.0f}'}", center)
            for center, reward, steps in groups]


def use_model_colours(model: Any) -> None:
    """Give every geom the colour MuJoCo draws it with, in ``geom_rgba``, and drop its
    material, since mjviser takes a material's rgba over the geom's: a geom's own rgba
    wins unless it is MuJoCo's default, then its material's applies (Fetch's links are
    white and blue on a white material, the table and block take their materials').
    Visual only, for the scene's private model; textures are kept."""
    for i in np.flatnonzero(model.geom_matid >= 0):
        mat = model.geom_matid[i]
        if (model.mat_texid[mat] >= 0).any():
            continue
        if np.allclose(model.geom_rgba[i], _MUJOCO_DEFAULT_RGBA):
            model.geom_rgba[i] = model.mat_rgba[mat]
        model.geom_matid[i] = -1


def _marker_meshes() -> dict[str, Any]:
    """One mesh per relabelling strategy, a bit larger than Fetch's 5 cm block so a goal
    on the block stays visible (drawn translucent)."""
    import trimesh

    return {GoalStrategy.FINAL.value: trimesh.creation.box(extents=(0.05, 0.05, 0.05)),
            GoalStrategy.FUTURE.value: trimesh.creation.icosphere(subdivisions=2, radius=0.032),
            GoalStrategy.EPISODE.value: trimesh.creation.icosphere(subdivisions=0, radius=0.038),
            GoalStrategy.RANDOM.value: trimesh.creation.cone(radius=0.03, height=0.06)}


def _trail_segments(points: np.ndarray, step: int, rgb: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Line segments (T, 2, 3) along points (T+1, 3), dimmed after ``step``."""
    seg = np.stack([points[:-1], points[1:]], axis=1).astype(np.float32)
    bright = (np.arange(len(seg)) < step)[:, None, None]
    colors = np.where(bright, rgb, rgb * DIM).astype(np.uint8)
    return seg, np.broadcast_to(colors, seg.shape).copy()


def _hide_helper_geoms(model: Any, alpha: float = 0.2) -> None:
    """Make the mocap target's geoms and nearly transparent geoms fully transparent, so
    mjviser (which draws them opaque) skips them: on Fetch the mocap's box and 2 m
    crosshair bars. Visual only: they have no contacts."""
    on_mocap = model.body_mocapid[model.geom_bodyid] >= 0
    model.geom_rgba[on_mocap | (model.geom_rgba[:, 3] < alpha), 3] = 0.0


class ReplayScene:
    """mjviser scene of ``env`` (made from the recording's env id if None) plus overlays.

    ``show(episode, step)`` restores the recorded state and moves everything.
    ``build_seconds`` is the time the mjviser scene took to build. ``view`` is the
    first view (default: ``task_view`` of the recording); ``title`` a label in 3D above
    the table (the comparison view names each agent with it).
    """

    def __init__(self, server: Any, recording: Recording, env: Any = None, view: CameraPose | None = None,
                 title: str | None = None):
        from mjviser import ViserMujocoScene

        from her_lab.envs import make_env

        self.server, self.recording = server, recording
        self.env = env if env is not None else make_env(recording.env_id)
        self.env.reset(seed=recording.seed)
        _hide_helper_geoms(self.env.unwrapped.model)
        use_model_colours(self.env.unwrapped.model)
        start = time.perf_counter()
        self.mj = ViserMujocoScene(server, self.env.unwrapped.model, num_envs=1)
        self.build_seconds = time.perf_counter() - start
        server.scene.configure_environment_map(**CLIENT_ENVIRONMENT)
        self.mj.camera_tracking_enabled = False  # it would shift the robot under our overlays
        self.mj.site_groups_visible[:] = [False] * len(self.mj.site_groups_visible)
        self.mj.show_convex_hull = False  # the setter re-syncs visibilities: hides the site spheres
        self.episode, self.step = 0, 0
        self.view = view or task_view(recording)  # the first view; the labels are laid out for it
        self._markers: dict[str, Any] = {}
        self._buffer_nodes: dict[str, Any] = {}
        self._labels: list[Any] = []
        self.label_texts: list[str] = []
        self.label_layout = layout_labels(np.zeros((0, 3)), [], self.view)
        self._add_overlays()
        self.title = None if title is None else server.scene.add_label(
            "/overlays/title", title, position=title_position(recording), font_screen_scale=TITLE_SCALE,
            anchor="bottom-center")

    # ------------------------------------------------------------------ building
    def _add_overlays(self) -> None:
        scene, r = self.server.scene, self.recording.distance_threshold
        self.goal = scene.add_icosphere("/overlays/goal", radius=r, color=GOAL_RGB, opacity=0.25,
                                        cast_shadow=False, receive_shadow=False)
        self.goal_center = scene.add_icosphere("/overlays/goal/center", radius=0.01, color=GOAL_RGB)
        self.achieved = scene.add_icosphere("/overlays/achieved", radius=0.03, color=ACHIEVED_RGB,
                                            wireframe=True, subdivisions=2)
        empty = np.zeros((1, 2, 3), dtype=np.float32)
        self.grip_trail = scene.add_line_segments("/overlays/trail/grip", empty, GRIP_RGB, thickness=0.004)
        self.object_trail = scene.add_line_segments("/overlays/trail/object", empty, OBJECT_RGB,
                                                    thickness=0.004, visible=self.recording.has_object)
        self.q_cloud = scene.add_point_cloud("/overlays/q_landscape", np.zeros((1, 3), np.float32), (0, 0, 0),
                                             point_size=0.02, precision="float32", visible=False)
        self.what_if_grip = scene.add_line_segments("/overlays/what_if/grip", empty, WHAT_IF_RGB,
                                                    thickness=0.005, visible=False)
        self.what_if_object = scene.add_line_segments("/overlays/what_if/object", empty, WHAT_IF_RGB,
                                                      thickness=0.005, visible=False)
        self.what_if_goal = scene.add_icosphere("/overlays/what_if/goal", radius=r, color=WHAT_IF_RGB,
                                                opacity=0.25, visible=False)
        self.what_if_label = scene.add_label("/overlays/what_if/label", "", visible=False)
        self.leaders = scene.add_line_segments("/overlays/hindsight/leaders", empty, LEADER_RGB, thickness=0.0015,
                                               visible=False)

    # ------------------------------------------------------------------ updating
    def show(self, episode: int, step: int) -> None:
        """Restore (episode, step) and move the robot, goals and trails there."""
        rec = self.recording
        e, s = rec.episode(episode), int(np.clip(step, 0, rec.horizon))
        restore_state(self.env, rec, e, s)
        self.mj.update_from_mjdata(self.env.unwrapped.data)
        with self.server.atomic():
            self.goal.position = rec.g[e, s]
            self.achieved.position = rec.ag[e, s]
            self._draw_trails(e, s)
        self.episode, self.step = e, s

    def _draw_trails(self, e: int, s: int) -> None:
        self.grip_trail.points, self.grip_trail.colors = _trail_segments(self.recording.grip_pos[e], s, GRIP_RGB)
        obj = self.recording.object_pos(e)
        if obj is not None:
            self.object_trail.points, self.object_trail.colors = _trail_segments(obj, s, OBJECT_RGB)

    def set_markers(self, markers: list[HindsightMarkers], label_strategy: str | None = GoalStrategy.FUTURE.value) -> None:
        """Draw each strategy's hindsight goals coloured by reward; label those of
        ``label_strategy`` (None: no labels) with their source steps j and rewards,
        laid out so that no two labels, nor a label and the goal, overlap at the first view."""
        shown = {m.strategy for m in markers if len(m.goals)}
        for name in list(self._markers):
            if name not in shown:
                self._markers.pop(name).remove()
        texts: list[tuple[str, np.ndarray]] = []
        for m in markers:
            if len(m.goals):
                self._draw_marker_batch(m)
                if m.strategy == label_strategy:
                    texts = label_groups(m)
        self._draw_labels(texts)

    def _goal_box(self) -> np.ndarray:
        rec = self.recording
        return disc_box(rec.g[self.episode, self.step], rec.distance_threshold, self.view)

    def _draw_marker_batch(self, m: HindsightMarkers) -> None:
        n = len(m.goals)
        handle = self._markers.get(m.strategy)
        if handle is not None and len(handle.batched_positions) != n:
            handle.remove()
            handle = None
        pos, colors = m.goals.astype(np.float32), reward_colors(m.reward)
        if handle is None:
            mesh = _marker_meshes()[m.strategy]
            self._markers[m.strategy] = self.server.scene.add_batched_meshes_simple(
                f"/overlays/hindsight/{m.strategy}", mesh.vertices, mesh.faces,
                batched_wxyzs=np.tile([1.0, 0, 0, 0], (n, 1)), batched_positions=pos,
                batched_colors=colors, opacity=0.55, lod="off", cast_shadow=False, receive_shadow=False)
        else:
            handle.batched_positions, handle.batched_colors = pos, colors

    def _draw_labels(self, texts: list[tuple[str, np.ndarray]]) -> None:
        points = np.array([p for _, p in texts]).reshape(-1, 3)
        layout = layout_labels(points, [t for t, _ in texts], self.view, avoid=self._goal_box()[None],
                               scale=LABEL_SCALE)
        self.label_texts, self.label_layout = [t for t, _ in texts], layout
        while len(self._labels) < len(texts):
            self._labels.append(self.server.scene.add_label(
                f"/overlays/hindsight/label{len(self._labels)}", "", font_screen_scale=LABEL_SCALE,
                anchor="bottom-left"))
        with self.server.atomic():
            for i, label in enumerate(self._labels):
                if i < len(texts):
                    label.text, label.position, label.visible = texts[i][0], layout.positions[i], True
                elif label.visible:
                    label.visible = False
            lifted = np.flatnonzero(layout.lifted)
            if len(lifted):  # a line from each lifted label down to its goal
                self.leaders.points = np.stack([points[lifted], layout.positions[lifted]], 1).astype(np.float32)
            self.leaders.visible = bool(len(lifted))

    @property
    def label_handles(self) -> list[Any]:
        """The visible hindsight labels (viser LabelHandles), in ``label_texts`` order."""
        return [h for h in self._labels if h.visible]

    def marker_positions(self, strategy: str) -> np.ndarray | None:
        """The drawn hindsight goals of ``strategy`` (k, 3), None when none are drawn."""
        handle = self._markers.get(strategy)
        return None if handle is None else np.asarray(handle.batched_positions)

    def set_q_landscape(self, points: np.ndarray | None, q: np.ndarray | None = None) -> None:
        """Candidate goals (N, 3) coloured by Q (N,); None hides the landscape."""
        if points is None or q is None:
            self.q_cloud.visible = False
            return
        self.q_cloud.points = points.astype(np.float32)
        self.q_cloud.colors = value_colors(q)
        self.q_cloud.visible = True

    def set_buffer_goals(self, clouds: dict[str, np.ndarray] | None, desired: np.ndarray | None = None) -> None:
        """Draw each strategy's buffer goals (N, 3) as points in its colour and the desired
        goals (E, 3) in the goal's blue, under /overlays/buffer; None removes them all."""
        for handle in self._buffer_nodes.values():
            handle.remove()
        self._buffer_nodes.clear()
        if clouds is None:
            return
        scene = self.server.scene
        for name, points in clouds.items():
            if len(points):
                self._buffer_nodes[name] = scene.add_point_cloud(
                    f"/overlays/buffer/{name}", np.asarray(points, np.float32), strategy_rgb(name),
                    point_size=BUFFER_POINT_SIZE, point_shape="circle", precision="float32")
        if desired is not None and len(desired):
            self._buffer_nodes["desired"] = scene.add_point_cloud(
                "/overlays/buffer/desired", np.asarray(desired, np.float32), GOAL_RGB,
                point_size=1.6 * BUFFER_POINT_SIZE, point_shape="diamond", precision="float32")

    @property
    def buffer_node_names(self) -> list[str]:
        """The scene nodes of the buffer's goal clouds now drawn (strategies, then "desired")."""
        return [h.name for h in self._buffer_nodes.values()]

    def set_what_if(self, result: WhatIf | None) -> None:
        """Draw a what-if rollout beside the recorded trails; None hides it."""
        nodes = (self.what_if_grip, self.what_if_object, self.what_if_goal, self.what_if_label)
        if result is None:
            for node in nodes:
                node.visible = False
            return
        self.what_if_grip.points = np.stack([result.grip_pos[:-1], result.grip_pos[1:]], 1).astype(np.float32)
        self.what_if_grip.visible = len(result.grip_pos) > 1
        if self.recording.has_object and len(result.ag) > 1:
            ag = result.ag
            self.what_if_object.points = np.stack([ag[:-1], ag[1:]], 1).astype(np.float32)
            self.what_if_object.visible = True
        self.what_if_goal.position, self.what_if_goal.visible = result.goal, True
        self.what_if_label.text = f"what-if: {'success' if result.success_at_end else 'failure'}"
        self.what_if_label.position, self.what_if_label.visible = result.goal + (0, 0, 0.06), True

    def close(self) -> None:
        self.env.close()

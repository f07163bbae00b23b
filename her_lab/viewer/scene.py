"""The 3D scene of a replay, without GUI: the Fetch robot and table (mjviser), the
desired goal with its success radius, the achieved goal, trails, hindsight markers,
the Q landscape and what-if trajectories. Shared by the live viewer and export_html."""

from __future__ import annotations

import time
from typing import Any

import numpy as np

from her_lab.record import Recording, restore_state
from her_lab.viewer.analysis import HindsightMarkers, WhatIf
from her_lab.viewer.camera import FETCH_CAMERA

GRIP_RGB = np.array([40, 170, 255])
OBJECT_RGB = np.array([255, 190, 30])
GOAL_RGB = (60, 110, 255)
ACHIEVED_RGB = (255, 120, 0)
WHAT_IF_RGB = (230, 60, 230)
REACHED_RGB = np.array([40, 200, 60], dtype=np.uint8)
MISSED_RGB = np.array([220, 40, 40], dtype=np.uint8)
DIM = 0.35  # brightness of the trail after the current step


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


def set_initial_view(server: Any, distance: float = 1.8) -> None:
    """Point the browser camera like the Fetch render camera, ``distance`` m away."""
    az, el = np.radians(FETCH_CAMERA["azimuth"]), np.radians(FETCH_CAMERA["elevation"])
    look = np.asarray(FETCH_CAMERA["lookat"])
    forward = np.array([np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), np.sin(el)])
    server.scene.set_up_direction("+z")
    server.initial_camera.position = look - distance * forward
    server.initial_camera.look_at = look


def _marker_meshes() -> dict[str, Any]:
    """One mesh per relabelling strategy, a bit larger than Fetch's 5 cm block so a goal
    on the block stays visible (drawn translucent)."""
    import trimesh

    return {"final": trimesh.creation.box(extents=(0.05, 0.05, 0.05)),
            "future": trimesh.creation.icosphere(subdivisions=2, radius=0.032),
            "episode": trimesh.creation.icosphere(subdivisions=0, radius=0.038),
            "random": trimesh.creation.cone(radius=0.03, height=0.06)}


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
    ``build_seconds`` is the time the mjviser scene took to build.
    """

    def __init__(self, server: Any, recording: Recording, env: Any = None):
        from mjviser import ViserMujocoScene

        from her_lab.envs import make_env

        self.server, self.recording = server, recording
        self.env = env if env is not None else make_env(recording.env_id)
        self.env.reset(seed=recording.seed)
        _hide_helper_geoms(self.env.unwrapped.model)
        start = time.perf_counter()
        self.mj = ViserMujocoScene(server, self.env.unwrapped.model, num_envs=1)
        self.build_seconds = time.perf_counter() - start
        self.mj.camera_tracking_enabled = False  # it would shift the robot under our overlays
        self.mj.site_groups_visible[:] = [False] * len(self.mj.site_groups_visible)
        self.mj.show_convex_hull = False  # the setter re-syncs visibilities: hides the site spheres
        self.episode, self.step = 0, 0
        self._markers: dict[str, Any] = {}
        self._labels: list[Any] = []
        self._add_overlays()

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

    # ------------------------------------------------------------------ updating
    def show(self, episode: int, step: int) -> None:
        """Restore (episode, step) and move the robot, goals and trails there."""
        rec = self.recording
        e, s = rec.episode(episode), int(np.clip(step, 0, rec.horizon))
        restore_state(self.env, rec, e, s)
        self.mj.update_from_mjdata(self.env.unwrapped.data)
        with self.server.atomic():
            self.goal.position = rec.desired_goal[e, s]
            self.achieved.position = rec.achieved_goal[e, s]
            self._draw_trails(e, s)
        self.episode, self.step = e, s

    def _draw_trails(self, e: int, s: int) -> None:
        self.grip_trail.points, self.grip_trail.colors = _trail_segments(self.recording.grip_pos[e], s, GRIP_RGB)
        obj = self.recording.object_pos(e)
        if obj is not None:
            self.object_trail.points, self.object_trail.colors = _trail_segments(obj, s, OBJECT_RGB)

    def set_markers(self, markers: list[HindsightMarkers], labels: bool = True) -> None:
        """Draw each strategy's hindsight goals coloured by reward, source step labelled."""
        shown = {m.strategy for m in markers if len(m.goals)}
        for name in list(self._markers):
            if name not in shown:
                self._markers.pop(name).remove()
        texts: list[tuple[str, np.ndarray]] = []
        for m in markers:
            if len(m.goals):
                self._draw_marker_batch(m)
                texts += [(f"{m.strategy} j={j} r={r:+.0f}", g) for j, r, g in zip(m.source_steps, m.rewards, m.goals)]
        self._draw_labels(texts if labels else [])

    def _draw_marker_batch(self, m: HindsightMarkers) -> None:
        n = len(m.goals)
        handle = self._markers.get(m.strategy)
        if handle is not None and len(handle.batched_positions) != n:
            handle.remove()
            handle = None
        pos, colors = m.goals.astype(np.float32), reward_colors(m.rewards)
        if handle is None:
            mesh = _marker_meshes()[m.strategy]
            self._markers[m.strategy] = self.server.scene.add_batched_meshes_simple(
                f"/overlays/hindsight/{m.strategy}", mesh.vertices, mesh.faces,
                batched_wxyzs=np.tile([1.0, 0, 0, 0], (n, 1)), batched_positions=pos,
                batched_colors=colors, opacity=0.55, lod="off", cast_shadow=False, receive_shadow=False)
        else:
            handle.batched_positions, handle.batched_colors = pos, colors

    def _draw_labels(self, texts: list[tuple[str, np.ndarray]]) -> None:
        while len(self._labels) < len(texts):
            self._labels.append(self.server.scene.add_label(
                f"/overlays/hindsight/label{len(self._labels)}", "", font_screen_scale=0.6,
                anchor="bottom-left"))
        for i, label in enumerate(self._labels):
            if i < len(texts):
                label.text, label.position, label.visible = texts[i][0], texts[i][1] + (0, 0, 0.04), True
            elif label.visible:
                label.visible = False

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

    def set_what_if(self, result: WhatIf | None) -> None:
        """Draw a what-if rollout beside the recorded trails; None hides it."""
        nodes = (self.what_if_grip, self.what_if_object, self.what_if_goal, self.what_if_label)
        if result is None:
            for node in nodes:
                node.visible = False
            return
        self.what_if_grip.points = np.stack([result.grip_pos[:-1], result.grip_pos[1:]], 1).astype(np.float32)
        self.what_if_grip.visible = len(result.grip_pos) > 1
        if self.recording.has_object and len(result.achieved_goal) > 1:
            ag = result.achieved_goal
            self.what_if_object.points = np.stack([ag[:-1], ag[1:]], 1).astype(np.float32)
            self.what_if_object.visible = True
        self.what_if_goal.position, self.what_if_goal.visible = result.goal, True
        self.what_if_label.text = f"what-if: {'success' if result.success else 'failure'}"
        self.what_if_label.position, self.what_if_label.visible = result.goal + (0, 0, 0.06), True

    def close(self) -> None:
        self.env.close()

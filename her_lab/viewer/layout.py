"""Where the browser camera starts and where labels go: pure geometry, no server.

The first view frames the task (table top, block, gripper, goals), not the whole
robot; ``robot_view`` is the Fetch render camera's wide shot. ``layout_labels``
places screen-sized labels so that their boxes do not overlap each other or the goal
at a camera pose, lifting a label along the camera's up axis when it would.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from her_lab.record import Recording
from her_lab.viewer.camera import FETCH_CAMERA

FOV = np.radians(45.0)  # vertical field of view of both views (MuJoCo's default fovy)
LAYOUT_HEIGHT = 480  # px: labels laid out at this canvas height stay apart on any taller one
LABEL_EM_PX = 12.0  # viser draws a screen-mode label 12 CSS px per em at font_screen_scale 1
CHAR_EM, LINE_EM, PAD_PX = 0.62, 1.45, 6.0  # a generous box around sans-serif text


@dataclass(frozen=True)
class CameraPose:
    """A pinhole camera with +z up: ``position`` and ``look_at`` (3,), vertical ``fov`` in radians."""

    position: np.ndarray
    look_at: np.ndarray
    fov: float = float(FOV)

    def axes(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Unit forward, right and up vectors (each (3,)) of the camera."""
        forward = self.look_at - self.position
        forward = forward / np.linalg.norm(forward)
        right = np.cross(forward, [0.0, 0.0, 1.0])
        right = right / np.linalg.norm(right)
        return forward, right, np.cross(right, forward)

    def project(self, points: np.ndarray, width: float, height: float) -> tuple[np.ndarray, np.ndarray]:
        """Pixel coordinates (N, 2) (x right, y down, origin top-left) and depths (N,) of
        world points (N, 3) on a width x height canvas."""
        forward, right, up = self.axes()
        rel = np.atleast_2d(points) - self.position
        depth = rel @ forward
        focal = height / (2.0 * np.tan(self.fov / 2.0))  # px per unit at depth 1
        x = width / 2.0 + focal * (rel @ right) / depth
        y = height / 2.0 - focal * (rel @ up) / depth
        return np.stack([x, y], axis=1), depth

    def px_to_world(self, depth: np.ndarray, height: float) -> np.ndarray:
        """World units per pixel at ``depth`` on a canvas ``height`` px tall."""
        return 2.0 * np.asarray(depth) * np.tan(self.fov / 2.0) / height


def orbit(look_at: np.ndarray, distance: float, azimuth: float, elevation: float, fov: float = float(FOV)) -> CameraPose:
    """A camera ``distance`` from ``look_at``, angles in degrees as MuJoCo's free camera
    (azimuth about +z, elevation negative looking down)."""
    az, el = np.radians(azimuth), np.radians(elevation)
    forward = np.array([np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), np.sin(el)])
    look_at = np.asarray(look_at, dtype=np.float64)
    return CameraPose(look_at - distance * forward, look_at, fov)


def task_points(recording: Recording) -> np.ndarray:
    """What the first view must show, (N, 3): every episode's desired goal, the block at
    the start and end, and the gripper at the start."""
    e = np.arange(recording.n_episodes)
    parts = [recording.g[e, 0], recording.grip_pos[e, 0]]
    if recording.has_object:
        parts += [recording.ag[e, 0], recording.ag[e, -1]]
    return np.concatenate(parts)


def task_view(recording: Recording, azimuth: float = 150.0, elevation: float = -32.0,
              margin: float = 0.12) -> CameraPose:
    """The first view: the task's points (``task_points``) and ``margin`` m around them
    fill the middle of the screen, seen from the table's far side and above."""
    return framing_view(task_points(recording), azimuth, elevation, margin)


def framing_view(points: np.ndarray, azimuth: float = 150.0, elevation: float = -32.0,
                 margin: float = 0.12) -> CameraPose:
    """A camera at ``azimuth`` / ``elevation`` whose field of view holds the box around
    ``points`` (N, 3) and ``margin`` m more."""
    pts = np.asarray(points, dtype=np.float64)
    lo, hi = pts.min(0) - margin, pts.max(0) + margin
    radius = 0.5 * float(np.linalg.norm(hi - lo))
    distance = radius / np.sin(FOV / 2.0)  # the bounding sphere fits the vertical field of view
    return orbit((lo + hi) / 2.0, distance, azimuth, elevation)


def robot_view(beside: np.ndarray | None = None) -> CameraPose:
    """The whole robot and table: the Fetch envs' own render camera. With ``beside`` (3,),
    the offset of a second robot, it looks between the two from farther away."""
    offset = np.zeros(3) if beside is None else np.asarray(beside, dtype=np.float64)
    return orbit(np.asarray(FETCH_CAMERA["lookat"]) + offset / 2, FETCH_CAMERA["distance"] + 1.2 * np.linalg.norm(offset),
                 FETCH_CAMERA["azimuth"], FETCH_CAMERA["elevation"])


def label_size(text: str, scale: float = 1.0) -> tuple[float, float]:
    """(width, height) in px of a label of ``text`` at viser's ``font_screen_scale``."""
    em = LABEL_EM_PX * scale
    return CHAR_EM * em * len(text) + PAD_PX, LINE_EM * em


def _overlaps(box: np.ndarray, others: list[np.ndarray], gap: float) -> bool:
    return any(box[0] < o[2] + gap and o[0] < box[2] + gap and box[1] < o[3] + gap and o[1] < box[3] + gap
               for o in others)


@dataclass
class LabelLayout:
    """Labels placed at a camera: ``positions`` (N, 3) world anchors (bottom-left of
    each label), ``boxes`` (N, 4) their screen boxes (x0, y0, x1, y1) on the layout
    canvas, ``lifted`` (N,) whether a label was moved off its point (up or down)."""

    positions: np.ndarray
    boxes: np.ndarray
    lifted: np.ndarray


def layout_labels(points: np.ndarray, texts: list[str], pose: CameraPose, avoid: np.ndarray | None = None,
                  scale: float = 1.0, lift: float = 0.03, height: float = LAYOUT_HEIGHT,
                  gap: float = 10.0) -> LabelLayout:
    """Place one label per point (N, 3), ``lift`` m above it, then move labels along the
    camera's up axis (half a line at a time, up then down, farther each try) until no
    two boxes (and no box and an ``avoid`` box (M, 4), in px at ``height``) come closer
    than ``gap`` px at ``pose``. Boxes apart at ``height`` stay apart on any
    taller canvas: points spread with the canvas, labels keep their pixel size."""
    n = len(texts)
    if n == 0:
        return LabelLayout(np.zeros((0, 3)), np.zeros((0, 4)), np.zeros(0, bool))
    _, _, up = pose.axes()
    anchors = np.asarray(points, dtype=np.float64) + (0.0, 0.0, lift)
    width = height * 16.0 / 9.0  # (the horizontal scale does not depend on the width)
    px, depth = pose.project(anchors, width, height)
    placed: list[np.ndarray] = [] if avoid is None else [np.asarray(b, dtype=np.float64) for b in avoid]
    fixed = len(placed)
    dy = np.zeros(n)
    for i in np.argsort(-px[:, 1]):  # from the bottom of the screen up
        w, h = label_size(texts[i], scale)
        for attempt in range(10_000):  # offsets 0, +h/2, -h/2, +h, -h, ... (+ is up)
            dy[i] = (attempt + 1) // 2 * h / 2.0 * (1 if attempt % 2 else -1)
            box = np.array([px[i, 0], px[i, 1] - h - dy[i], px[i, 0] + w, px[i, 1] - dy[i]])
            if not _overlaps(box, placed, gap):
                break
        placed.append(box)
    order = np.argsort(-px[:, 1])
    boxes = np.empty((n, 4))
    boxes[order] = np.stack(placed[fixed:])
    positions = anchors + up[None] * (dy * pose.px_to_world(depth, height))[:, None]
    return LabelLayout(positions, boxes, dy != 0)


def disc_box(center: np.ndarray, radius: float, pose: CameraPose, height: float = LAYOUT_HEIGHT) -> np.ndarray:
    """The screen box (4,) of a sphere of ``radius`` m at ``center`` (3,), in px at ``height``."""
    px, depth = pose.project(np.asarray(center)[None], height * 16.0 / 9.0, height)
    r = radius / pose.px_to_world(depth[0], height)
    return np.array([px[0, 0] - r, px[0, 1] - r, px[0, 0] + r, px[0, 1] + r])

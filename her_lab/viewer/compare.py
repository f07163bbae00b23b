"""Two agents side by side: agent B's robot, table and overlays as a second scene that
stands beside agent A's, and what the panel says about the two.

mjviser names its scene nodes after the model ("/bodies/robot0:base_link/group0"), so
a second scene of the same model would replace the first one's nodes. ``ServerUnder``
hands mjviser and ReplayScene a server whose scene adds every node under one root
node, ``B_ROOT``; that root is a frame ``B_OFFSET`` away from A, so all of B moves with
it while B's overlays keep the recording's own coordinates.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from her_lab.record import Recording
from her_lab.viewer.layout import CameraPose, framing_view, task_points
from her_lab.viewer.scene import ReplayScene

B_ROOT = "/agent_b"
B_OFFSET = np.array([0.0, 1.1, 0.0])  # m: B's table stands 1.1 m along +y (to the right in the first view)


class _SceneUnder:
    """``server.scene`` with every node added under ``root``. Its floor grid is hidden:
    A's is the floor of both, and a second infinite grid in the same plane flickers."""

    def __init__(self, scene: Any, root: str):
        self._scene, self._root = scene, root

    def __getattr__(self, name: str) -> Any:
        attr = getattr(self._scene, name)
        if not name.startswith("add_"):
            return attr

        def add(node_name: str, *args: Any, **kwargs: Any) -> Any:
            if name == "add_grid":
                kwargs["visible"] = False
            return attr(f"{self._root}{node_name}", *args, **kwargs)

        return add


class ServerUnder:
    """A viser server whose ``scene`` adds every node under ``root``; all else is the server's."""

    def __init__(self, server: Any, root: str):
        self._server = server
        self.scene = _SceneUnder(server.scene, root)

    def __getattr__(self, name: str) -> Any:
        return getattr(self._server, name)


def comparison_view(a: Recording, b: Recording, offset: np.ndarray = B_OFFSET) -> CameraPose:
    """The first view of a comparison: A's task points and B's (moved by ``offset``) in one view."""
    return framing_view(np.concatenate([task_points(a), task_points(b) + offset]))


def add_scene_b(server: Any, recording: Recording, view: CameraPose, title: str) -> ReplayScene:
    """Agent B's scene: a ReplayScene under ``B_ROOT``, a frame ``B_OFFSET`` beside A's."""
    server.scene.add_frame(B_ROOT, show_axes=False, position=B_OFFSET)
    return ReplayScene(ServerUnder(server, B_ROOT), recording, view=view, title=title)


def source_name(recording: Recording) -> str:
    """A short name for where the episodes came from: a checkpoint's file name, else the source."""
    kind, _, where = recording.source.partition(":")
    return Path(where).name if kind == "checkpoint" and where else recording.source


def _outcome(success: float) -> str:
    return "success" if success else "failure"


def episode_labels(a: Recording, b: Recording) -> list[str]:
    """The episode selector's entries: "3: A success · B failure"."""
    return [f"{e}: A {_outcome(sa)} · B {_outcome(sb)}" for e, (sa, sb) in enumerate(zip(a.success_at_end, b.success_at_end))]


def agents_text(a: Recording, b: Recording, labels: tuple[str, str], episode: int) -> str:
    """The panel's table of the two agents: name, success on ``episode``, success rate."""
    rows = [f"| **{side}** | {name} | {_outcome(rec.success_at_end[episode])} | {rec.success_at_end.mean():.2f} |"
            for side, name, rec in (("A", labels[0], a), ("B", labels[1], b))]
    header = f"| | agent | episode {episode} | all {a.n_episodes} |"
    return "\n".join([header, "|---|---|---|---|", *rows])


def step_text(a: Recording, b: Recording, episode: int, step: int) -> str:
    """The panel's line for one step: Q and |ag - g| of each agent."""
    t = min(step, a.horizon - 1)
    parts = [f"{side}: Q = {rec.q_value[episode, t]:.2f}, |ag-g| = {rec.distance_to_goal(episode)[step]:.3f}"
             for side, rec in (("A", a), ("B", b))]
    return f"step **{step}/{a.horizon}** · " + " · ".join(parts)

"""Visual debugger for DDPG + HER: replay recorded Fetch episodes in the browser.

``ReplayViewer(recording).start()`` serves the replay, ``ReplayViewer.compare(a, b)`` two
agents' recordings of the same episodes side by side; ``export_html`` and
``export_video`` write offline replays; ``hindsight_markers``, ``goal_grid`` and
``agent_callbacks`` (viewer.analysis) are what it draws, callable from a notebook.
Importing this package before mujoco picks an offscreen GL backend (EGL, else
OSMesa, else none) when MUJOCO_GL is unset.
"""

from her_lab.viewer.camera import select_gl_backend

select_gl_backend()

from her_lab.viewer.analysis import (  # noqa: E402
    AgentCallbacks,
    HindsightMarkers,
    WhatIf,
    agent_callbacks,
    goal_grid,
    hindsight_markers,
    rollout_from,
)
from her_lab.viewer.app import ReplayViewer  # noqa: E402
from her_lab.viewer.camera import OffscreenCamera  # noqa: E402
from her_lab.viewer.export import export_html, export_video, render_frames  # noqa: E402

__all__ = ["AgentCallbacks", "HindsightMarkers", "OffscreenCamera", "ReplayViewer", "WhatIf", "agent_callbacks",
           "export_html", "export_video", "goal_grid", "hindsight_markers", "render_frames", "rollout_from",
           "select_gl_backend"]

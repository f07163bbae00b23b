"""What a trained goal policy does, read off recorded episodes (notebook 5, checklist (f)).

A critic that cannot rank actions, or an actor pushed into the flat ends of its tanh,
gives a bang-bang policy: every action component at +-1, the gripper driven to the same
corner of the workspace whatever the goal. Success alone does not say which failure it
is; these numbers do.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from her_lab.record import Recording
from her_lab.task_metrics import MOVED_METRES, goal_travel, success_by_goal_height

SATURATED = 0.99
"""An action component with |a| >= this is at the end of the actor's tanh range."""


def saturated_share(actions: np.ndarray) -> float:
    """Share of action components at the edge of [-1, 1] (the actor's tanh saturated)."""
    return float((np.abs(actions) >= SATURATED).mean())


def goal_spread(recording: Recording) -> float:
    """How much the gripper's final position varies across episodes (metres, mean std over
    x, y, z). Each episode has its own goal, so ~0 means the policy ignores the goal."""
    return float(recording.grip_pos[:, -1].std(axis=0).mean())


def policy_report(recording: Recording, rest_height: float | None = None) -> dict[str, Any]:
    """Saturation, goal spread, episodes that moved the object, and success, of one recording;
    with the object's ``rest_height`` (``envs.object_rest_height``) also success by goal height."""
    travel = goal_travel(recording.ag)
    report = {
        "episodes": int(recording.n_episodes),
        "saturated_share": saturated_share(recording.act),
        "goal_spread_m": goal_spread(recording),
        "object_moved": int((travel >= MOVED_METRES).sum()),
        "success_rate": float(np.mean(recording.success_at_end)),
    }
    if rest_height is not None:
        report.update(success_by_goal_height(recording.g[:, 0], recording.success_at_end, rest_height))
    return report


__all__ = ["SATURATED", "saturated_share", "goal_spread", "policy_report"]

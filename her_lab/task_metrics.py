"""What a Fetch episode did with its object, measured on the goals (the evaluation side).

Used by training's diagnostics (``train_her``: which episodes moved or lifted the block),
by the prioritised replay (``moved_share``: which stored episodes moved it), by evaluation
(success on the goals in the air apart from the others) and by ``diagnostics``. Goals are
positions (x, y, z) in metres; ``rest_height`` is the object's height at rest on the table
(``envs.object_rest_height``), None for a task without an object.
"""

from __future__ import annotations

from typing import Any

import numpy as np

MOVED_METRES = 0.05
"""An episode "moved" its achieved goal if it got this far from where it started: the
Fetch success radius, so that its hindsight goals teach more than staying put."""

LIFTED_METRES = 0.05
"""A goal is "in the air" if it is this far above the height at which the object rests on the
table: reaching it needs a grip and a lift (the Fetch success radius, as ``MOVED_METRES``)."""


def goal_travel(ag: np.ndarray) -> np.ndarray:
    """How far each episode's achieved goal got from its start: max_t |ag_t - ag_0|, shape (E,)
    for ``ag`` of shape (E, T+1, goal_dim)."""
    return np.linalg.norm(ag - ag[:, :1], axis=-1).max(axis=1)


def in_the_air(goals: np.ndarray, rest_height: float | None) -> np.ndarray:
    """Which goals (..., goal_dim, z third) are ``LIFTED_METRES`` or more above ``rest_height``;
    none if it is None (no object to lift)."""
    if rest_height is None:
        return np.zeros(np.shape(goals)[:-1], dtype=bool)
    return np.asarray(goals)[..., 2] >= rest_height + LIFTED_METRES


def success_by_goal_height(goals: np.ndarray, success: np.ndarray, rest_height: float | None) -> dict[str, Any]:
    """Success on the goals in the air (``in_the_air``: a grip and a lift are needed) and on the
    others, apart, from each episode's desired goal (E, goal_dim) and success at its end (E,): an
    agent that only pushes can score at most the share of the others."""
    if rest_height is None:
        raise ValueError("success by goal height needs the object's rest height (envs.object_rest_height); "
                         "this task has no object")
    air = in_the_air(np.asarray(goals), rest_height)
    success = np.asarray(success, dtype=float)
    return {
        "air_goals": int(air.sum()),
        "success_air": float(success[air].mean()) if air.any() else None,
        "success_table": float(success[~air].mean()) if (~air).any() else None,
    }


__all__ = ["LIFTED_METRES", "MOVED_METRES", "goal_travel", "in_the_air", "success_by_goal_height"]

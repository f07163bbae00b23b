"""her_lab.diagnostics tells a saturated, goal-blind policy from one that follows the goal."""

import numpy as np
import pytest

from her_lab.diagnostics import goal_spread, policy_report, saturated_share
from her_lab.record import record_episodes


class _Scripted:
    """A stand-in agent: ``act`` maps (obs, goal) to an action, no critic."""

    def __init__(self, act):
        self.act = act

    def q_value(self, obs, goal, act=None):
        return np.zeros(len(obs), dtype=np.float32)


def test_saturated_share_counts_components_at_the_edge():
    actions = np.array([[1.0, -1.0, 0.5, 0.0], [0.995, -0.2, -0.999, 0.98]])
    assert saturated_share(actions) == pytest.approx(4 / 8)


def test_a_bang_bang_policy_is_saturated_and_blind_to_the_goal():
    bang = _Scripted(lambda o, g: np.tile([1.0, -1.0, 1.0, -1.0], (len(o), 1)).astype(np.float32))
    report = policy_report(record_episodes(bang, "FetchReach-v4", episodes=4, seed=3))
    assert report["saturated_share"] == 1.0
    assert report["goal_spread_m"] < 1e-3  # the same corner whatever the goal


def test_a_goal_seeking_policy_is_neither():
    def towards_goal(o, g):  # proportional control of the gripper (obs[:3]) to the goal
        return np.concatenate([np.clip(10 * (g - o[..., :3]), -0.9, 0.9), np.zeros((len(o), 1))], -1).astype(np.float32)

    rec = record_episodes(_Scripted(towards_goal), "FetchReach-v4", episodes=4, seed=3)
    report = policy_report(rec)
    assert report["saturated_share"] < 0.5
    assert goal_spread(rec) > 0.02  # four goals, four end points
    assert report["success_rate"] == 1.0
    assert report["object_moved"] == 4  # FetchReach's achieved goal is the gripper itself


def test_success_by_goal_height_splits_the_air_goals_from_the_table_ones():
    """Success counted on the goals 5 cm or more above the block's rest height and on the
    others apart, each from its own episodes."""
    from her_lab.envs import make_env, object_rest_height
    from her_lab.task_metrics import in_the_air, success_by_goal_height

    still = _Scripted(lambda o, g: np.zeros((len(o), 4), dtype=np.float32))
    rec = record_episodes(still, "FetchPickAndPlace-v4", episodes=12, seed=0)
    env = make_env("FetchPickAndPlace-v4")
    rest = object_rest_height(env)
    env.close()
    goals = rec.g[:, 0]
    air = in_the_air(goals, rest)
    assert 0 < air.sum() < 12  # this seed's goals are on both sides

    on_table = success_by_goal_height(goals, ~air, rest)
    assert (on_table["air_goals"], on_table["success_air"], on_table["success_table"]) == (air.sum(), 0.0, 1.0)
    in_air = success_by_goal_height(goals, air, rest)
    assert (in_air["success_air"], in_air["success_table"]) == (1.0, 0.0)
    one = success_by_goal_height(goals, np.arange(12) == np.flatnonzero(air)[0], rest)
    assert one["success_air"] == pytest.approx(1 / air.sum()) and one["success_table"] == 0.0
    none_up = success_by_goal_height(goals, air, rest_height=10.0)  # every goal below 10 m: none in the air
    assert (none_up["air_goals"], none_up["success_air"], none_up["success_table"]) == (0, None, air.mean())
    # policy_report splits the recording's own episodes: a policy that never lifts the block
    # succeeds on no air goal (here: on none at all)
    report = policy_report(rec, rest_height=rest)
    assert report["success_air"] == 0.0 and report["air_goals"] == air.sum()
    assert "air_goals" not in policy_report(rec)  # no rest height, no split
    with pytest.raises(ValueError, match="rest height"):
        success_by_goal_height(goals, air, None)

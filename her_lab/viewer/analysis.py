"""What the viewer computes from a recording, with the RL kept outside the drawing code:
the hindsight goals a strategy would relabel a transition with (her.candidate_goals),
a grid of candidate goals for the Q landscape, what-if rollouts from a recorded state
toward another goal, and the callbacks that ask an agent for Q values and actions."""

from __future__ import annotations

import dataclasses
import threading
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import gymnasium as gym
import numpy as np

from her_lab.her import GoalStrategy, RewardFn, candidate_goals
from her_lab.record import GoalAgentLike, Policy, Recording, restore_state


@dataclass
class HindsightMarkers:
    """The k hindsight goals of one transition: goals (k, goal_dim), source_steps (k,),
    reward (k,) = r(ag_{t+1}, g') (0 reached, -1 not)."""

    strategy: str
    goals: np.ndarray
    source_steps: np.ndarray
    reward: np.ndarray


def hindsight_markers(recording: Recording, episode: int, t: int, strategy: GoalStrategy | str, k: int,
                      rng: np.random.Generator, reward_fn: RewardFn) -> HindsightMarkers:
    """What ``strategy`` would relabel transition t with (her.candidate_goals, all the
    recording's episodes as the ``random`` pool), with rewards recomputed by reward_fn.
    Empty at t = T, the final state, which starts no transition."""
    e = recording.episode(episode)
    strategy = GoalStrategy.parse(strategy)
    ag = recording.ag[e]
    if t >= recording.horizon:
        goals, steps = np.zeros((0, ag.shape[1])), np.zeros(0, dtype=np.int64)
    else:
        goals, steps = candidate_goals(ag, t, strategy, k, rng, other_episodes=recording.ag)
    # The reward of a relabelled transition uses the NEXT achieved goal, ag_{t+1}.
    next_ag = np.repeat(ag[min(t + 1, recording.horizon)][None], len(goals), axis=0)
    rewards = np.zeros(0, np.float32)
    if len(goals):
        rewards = np.asarray(reward_fn(next_ag, goals, None), dtype=np.float32).reshape(-1) + 0.0  # no -0
    return HindsightMarkers(strategy.value, goals, steps, rewards)


def goal_grid(recording: Recording, n: int = 8, margin: float = 0.15) -> np.ndarray:
    """Candidate goals on an n x n x n//2 grid around the recording's goals and
    achieved goals (the table area), shape (N, 3)."""
    pts = np.concatenate([recording.ag.reshape(-1, 3), recording.g.reshape(-1, 3)])
    lo, hi = pts.min(0) - margin, pts.max(0) + margin
    lo[2] = max(lo[2], pts[:, 2].min() - 0.01)
    hi[2] = max(hi[2], lo[2] + 0.3)
    axes = [np.linspace(lo[i], hi[i], n if i < 2 else max(n // 2, 2)) for i in range(3)]
    return np.stack(np.meshgrid(*axes, indexing="ij"), -1).reshape(-1, 3)


@dataclass
class WhatIf:
    """A rollout from a recorded state toward another goal: grip_pos (n+1, 3),
    ag (n+1, goal_dim), reward (n,), success_at_end."""

    goal: np.ndarray
    grip_pos: np.ndarray
    ag: np.ndarray
    reward: np.ndarray
    success_at_end: bool

    def as_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)


def rollout_from(env: gym.Env, recording: Recording, episode: int, step: int, goal: np.ndarray,
                 policy: Policy, steps: int | None = None) -> WhatIf:
    """Restore ``step`` of ``episode``, replace the goal by ``goal`` (goal_dim,) and run
    ``policy`` for ``steps`` steps (default: the rest of the episode, a full T from the
    last state). ``env`` must have been reset once."""
    restore_state(env, recording, episode, step)
    u = env.unwrapped
    u.goal = np.asarray(goal, dtype=np.float64).copy()
    n = steps if steps is not None else (recording.horizon - step or recording.horizon)
    o = u._get_obs()
    grip, ag, rewards, info = [_grip(u)], [o["achieved_goal"].copy()], [], {}
    for _ in range(n):
        a = np.asarray(policy(o["observation"][None], o["desired_goal"][None]))[0]
        o, r, _term, _trunc, info = u.step(a)
        grip.append(_grip(u))
        ag.append(o["achieved_goal"].copy())
        rewards.append(r)
    success = bool(info.get("is_success", 0.0)) if n else \
        bool(np.linalg.norm(ag[-1] - u.goal) < recording.distance_threshold)
    return WhatIf(u.goal.copy(), np.stack(grip), np.stack(ag), np.asarray(rewards, dtype=np.float32), success)


def _grip(u: Any) -> np.ndarray:
    return u._utils.get_site_xpos(u.model, u.data, "robot0:grip").copy()


@dataclass
class AgentCallbacks:
    """What the viewer asks of an agent, with no RL inside the viewer.

    ``q_landscape(obs (obs_dim,), goals (N, goal_dim)) -> Q (N,)`` = Q(s, mu(s, g), g);
    ``what_if(episode, step, goal (goal_dim,)) -> WhatIf``.
    """

    q_landscape: Callable[[np.ndarray, np.ndarray], np.ndarray] | None = None
    what_if: Callable[[int, int, np.ndarray], WhatIf] | None = None


def agent_callbacks(agent: GoalAgentLike, recording: Recording) -> AgentCallbacks:
    """Q landscape and what-if rollouts of ``agent`` (one private env for rollouts)."""
    from her_lab.envs import make_env

    env_box: list[gym.Env] = []
    lock = threading.Lock()

    def q_landscape(obs: np.ndarray, goals: np.ndarray) -> np.ndarray:
        return np.asarray(agent.q_value(np.repeat(obs[None], len(goals), 0), goals), dtype=np.float32)

    def what_if(episode: int, step: int, goal: np.ndarray) -> WhatIf:
        with lock:
            if not env_box:
                env_box.append(make_env(recording.env_id))
                env_box[0].reset(seed=recording.seed)
            return rollout_from(env_box[0], recording, episode, step, goal, agent.act)

    return AgentCallbacks(q_landscape, what_if)

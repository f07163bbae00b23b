"""Running a policy in parallel goal envs (Figure 1.2, the first "for t = 0..T-1" loop)."""

from __future__ import annotations

from collections.abc import Callable

import gymnasium as gym
import numpy as np

GoalPolicy = Callable[[np.ndarray, np.ndarray], np.ndarray]
"""(obs (N, obs_dim), desired goal (N, goal_dim)) -> actions (N, act_dim)."""


def zero_policy(action_dim: int) -> GoalPolicy:
    """Do nothing: all-zero actions. Its success rate is the level an agent must clear to
    have learned anything (some goals start already met)."""

    def act(obs: np.ndarray, goal: np.ndarray) -> np.ndarray:
        return np.zeros((len(obs), action_dim), dtype=np.float32)

    return act


def uniform_random_policy(space: gym.spaces.Box, seed: int = 0) -> GoalPolicy:
    """Uniform random actions in ``space``, reproducible from ``seed``."""
    rng = np.random.default_rng(seed)
    low, high = space.low.astype(np.float32), space.high.astype(np.float32)

    def act(obs: np.ndarray, goal: np.ndarray) -> np.ndarray:
        return rng.uniform(low, high, size=(len(obs), low.shape[0])).astype(np.float32)

    return act


def collect_goal_episodes(
    vec_env: gym.vector.VectorEnv, policy: GoalPolicy, horizon: int, seed: int | None = None
) -> dict[str, np.ndarray]:
    """One episode in each of the N envs, all T steps long.

    Returns arrays with a leading axis N: ``obs`` (N, T+1, obs_dim), ``ag`` (N, T+1,
    goal_dim), ``g`` (N, T, goal_dim), ``act`` (N, T, act_dim), ``reward`` (N, T) and
    ``success_at_end`` (N,), read from info["is_success"] at the last step.
    """
    o, _ = vec_env.reset(seed=seed)
    obs, ag, g, act, rewards = [o["observation"]], [o["achieved_goal"]], [], [], []
    info: dict = {}
    for _ in range(horizon):
        goal = o["desired_goal"]
        a = policy(o["observation"], goal)
        o, r, _terminated, _truncated, info = vec_env.step(a)
        obs.append(o["observation"])
        ag.append(o["achieved_goal"])
        g.append(goal)
        act.append(a)
        rewards.append(r)
    success = np.asarray(info.get("is_success", np.zeros(vec_env.num_envs)), dtype=np.float32)
    return {
        "obs": np.stack(obs, 1), "ag": np.stack(ag, 1), "g": np.stack(g, 1),
        "act": np.stack(act, 1).astype(np.float32), "reward": np.stack(rewards, 1).astype(np.float32),
        "success_at_end": success,
    }


def concat_episodes(batches: list[dict[str, np.ndarray]]) -> dict[str, np.ndarray]:
    return {k: np.concatenate([b[k] for b in batches], axis=0) for k in batches[0]}


def evaluation_episodes(
    vec_env: gym.vector.VectorEnv, policy: GoalPolicy, horizon: int, episodes: int, seed: int
) -> dict[str, np.ndarray]:
    """The deterministic test episodes: rounds of N, round i reset with ``seed + 1000 * i``, the
    first ``episodes`` kept (the same starts and goals for every policy, given N and the seed)."""
    rounds = -(-episodes // vec_env.num_envs)
    batches = [collect_goal_episodes(vec_env, policy, horizon, seed=seed + 1000 * i) for i in range(rounds)]
    return {key: value[:episodes] for key, value in concat_episodes(batches).items()}


def evaluate_goal_policy(
    vec_env: gym.vector.VectorEnv, policy: GoalPolicy, horizon: int, episodes: int, seed: int
) -> dict[str, float]:
    """``episode_scores`` (success rate, mean and std of the return, episodes) of the
    ``evaluation_episodes``."""
    return episode_scores(evaluation_episodes(vec_env, policy, horizon, episodes, seed))


def episode_scores(eps: dict[str, np.ndarray]) -> dict[str, float]:
    """Success rate (and the count of successful episodes), and the mean and std of the returns of
    ``collect_goal_episodes``' episodes."""
    success = eps["success_at_end"].astype(np.float64)  # (0.15, not float32's 0.15000000596)
    returns = eps["reward"].sum(axis=1, dtype=np.float64)
    return {"success_rate": float(success.mean()), "mean_return": float(returns.mean()),
            "std_return": float(returns.std()), "episodes": int(len(success)), "successes": int(success.sum())}

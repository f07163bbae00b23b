"""Evaluating a checkpoint with its deterministic policy (``her-lab eval``)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

from her_lab import runs
from her_lab.agents import load_ddpg_agent, load_goal_agent
from her_lab.buffers import in_the_air
from her_lab.ddpg import DDPG


def evaluate_ddpg(agent: DDPG, env: gym.Env, episodes: int, seed: int) -> dict[str, float]:
    """Deterministic mu(s) for ``episodes`` episodes; mean and std of the returns."""
    returns = []
    for i in range(episodes):
        obs, _ = env.reset(seed=seed + i)
        done, total = False, 0.0
        while not done:
            obs, r, terminated, truncated, _ = env.step(agent.act(obs))
            total += float(r)
            done = terminated or truncated
        returns.append(total)
    return {"mean_return": float(np.mean(returns)), "std_return": float(np.std(returns)), "episodes": episodes}


def evaluate_checkpoint(checkpoint: Path | dict[str, Any], episodes: int = 10, seed: int = 0,
                        workers: int = 2) -> dict[str, Any]:
    """Evaluate a DDPG or DDPG + HER checkpoint (a path, loaded and checked here, or what
    ``runs.load_checkpoint`` returned); JSON-ready results."""
    ckpt = checkpoint if isinstance(checkpoint, dict) else runs.load_checkpoint(checkpoint)
    if ckpt["algo"] == "ddpg":
        agent, env = load_ddpg_agent(ckpt)
        result = evaluate_ddpg(agent, env, episodes, seed)
        env.close()
        return {"env_id": ckpt["env_id"], "algo": "ddpg", **result}
    return {"env_id": ckpt["env_id"], "algo": "her", **goal_scores(ckpt["env_id"], goal_test_episodes(ckpt, episodes, seed, workers))}


def goal_test_episodes(checkpoint: Path | dict[str, Any], episodes: int, seed: int = 0,
                       workers: int = 2) -> dict[str, np.ndarray]:
    """The deterministic test episodes (``rollout.evaluation_episodes``) of a DDPG + HER
    checkpoint in ``min(workers, episodes)`` envs: the same goals for every checkpoint of a task
    given the seed and the number of envs."""
    from her_lab.envs import make_vector_env
    from her_lab.goal_agent import one_torch_thread
    from her_lab.rollout import evaluation_episodes

    ckpt = checkpoint if isinstance(checkpoint, dict) else runs.load_checkpoint(checkpoint)
    agent = load_goal_agent(ckpt)
    horizon = gym.spec(ckpt["env_id"]).max_episode_steps  # registered by load_goal_agent's make_env
    envs = make_vector_env(ckpt["env_id"], min(workers, episodes), seed)
    try:
        with one_torch_thread():
            return evaluation_episodes(envs, lambda o, g: agent.act(o, g), horizon, episodes, seed)
    finally:
        envs.close()


def zero_action_test_episodes(env_id: str, episodes: int, seed: int = 0) -> dict[str, np.ndarray]:
    """The all-zero action on the test episodes ``goal_test_episodes`` plays in one env: the
    level an agent must clear to have learned anything (on PickAndPlace the block already sits
    on some goals)."""
    from her_lab.envs import make_vector_env
    from her_lab.rollout import evaluation_episodes, zero_policy

    envs = make_vector_env(env_id, 1, seed)
    try:
        zero = zero_policy(envs.single_action_space.shape[0])
        return evaluation_episodes(envs, zero, gym.spec(env_id).max_episode_steps, episodes, seed)
    finally:
        envs.close()


def goal_scores(env_id: str, eps: dict[str, np.ndarray]) -> dict[str, Any]:
    """``rollout.episode_scores`` of test episodes and, where ``env_id`` sets goals in the air
    (``envs.air_goal_rest_height``), the success on those and on the others apart."""
    from her_lab.envs import air_goal_rest_height
    from her_lab.rollout import episode_scores

    scores: dict[str, Any] = episode_scores(eps)
    rest_height = air_goal_rest_height(env_id)
    if rest_height is not None:
        scores.update(success_by_goal_height(eps["g"][:, 0], eps["success"], rest_height))
    return scores


def success_by_goal_height(goals: np.ndarray, success: np.ndarray, rest_height: float) -> dict[str, Any]:
    """Success on the goals in the air (``buffers.in_the_air``: 5 cm or more above the object's
    ``rest_height``, so a grip and a lift are needed) and on the others, apart, from each
    episode's desired goal (E, goal_dim) and final success (E,): an agent that only pushes can
    score at most the share of the others."""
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

"""Evaluating a checkpoint with its deterministic policy (``her-lab eval``)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

from her_lab import runs
from her_lab.agents import load_ddpg_agent, load_goal_agent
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
    from her_lab.rollout import episode_scores

    return {"env_id": ckpt["env_id"], "algo": "her", **episode_scores(goal_test_episodes(ckpt, episodes, seed, workers))}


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

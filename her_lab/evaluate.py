"""Evaluating a checkpoint with its deterministic policy (``her-lab eval``)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

from her_lab import runs
from her_lab.agents import load_ddpg_agent, load_goal_agent
from her_lab.ddpg import DDPG
from her_lab.envs import air_goal_rest_height, make_env, make_vector_env
from her_lab.task_metrics import success_by_goal_height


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


BY_GOAL_HEIGHT = ("air_goals", "success_air", "success_table")
"""What ``goal_scores`` adds on a task with goals in the air (``task_metrics.success_by_goal_height``)."""


def evaluate_checkpoint(checkpoint: Path | dict[str, Any], episodes: int = 10, seed: int = 0,
                        workers: int = 2) -> dict[str, Any]:
    """Evaluate a DDPG or DDPG + HER checkpoint (a path, loaded and checked here, or what
    ``runs.load_checkpoint`` returned); JSON-ready results. A goal agent's are ``goal_scores``:
    the success rate and returns and, on a task with goals in the air, ``BY_GOAL_HEIGHT``."""
    ckpt = checkpoint if isinstance(checkpoint, dict) else runs.load_checkpoint(checkpoint)
    if ckpt["algo"] == "ddpg":
        agent, env = load_ddpg_agent(ckpt)
        result = evaluate_ddpg(agent, env, episodes, seed)
        env.close()
        return {"env_id": ckpt["env_id"], "algo": "ddpg", **result}
    scores = goal_scores(ckpt["env_id"], goal_test_episodes(ckpt, episodes, seed, workers))
    return {"env_id": ckpt["env_id"], "algo": "her", **scores}


def goal_test_episodes(checkpoint: Path | dict[str, Any], episodes: int, seed: int = 0,
                       workers: int = 2) -> dict[str, np.ndarray]:
    """The deterministic test episodes (``rollout.evaluation_episodes``) of a DDPG + HER
    checkpoint in ``min(workers, episodes)`` envs: the same goals for every checkpoint of a task
    given the seed and the number of envs."""
    from her_lab.goal_agent import one_torch_thread

    ckpt = checkpoint if isinstance(checkpoint, dict) else runs.load_checkpoint(checkpoint)
    agent = load_goal_agent(ckpt)
    with one_torch_thread():
        return policy_test_episodes(ckpt["env_id"], lambda o, g: agent.act(o, g), episodes, seed, min(workers, episodes))


def zero_action_test_episodes(env_id: str, episodes: int, seed: int = 0) -> dict[str, np.ndarray]:
    """The all-zero action on the test episodes ``goal_test_episodes`` plays in one env: the
    level an agent must clear to have learned anything (on PickAndPlace the block already sits
    on some goals)."""
    from her_lab.rollout import zero_policy

    probe = make_env(env_id)
    act_dim = probe.action_space.shape[0]
    probe.close()
    return policy_test_episodes(env_id, zero_policy(act_dim), episodes, seed, 1)


def policy_test_episodes(env_id: str, policy: Any, episodes: int, seed: int = 0, n_envs: int = 1) -> dict[str, np.ndarray]:
    """``rollout.evaluation_episodes`` of ``policy(o, g)`` in ``n_envs`` envs of ``env_id``: with
    seed 0, one env and 100 episodes, the test goals a sweep scores every run on (any policy:
    another library's agent is scored on the same goals)."""
    from her_lab.rollout import evaluation_episodes

    envs = make_vector_env(env_id, n_envs, seed)
    try:
        return evaluation_episodes(envs, policy, gym.spec(env_id).max_episode_steps, episodes, seed)
    finally:
        envs.close()


def goal_scores(env_id: str, eps: dict[str, np.ndarray]) -> dict[str, Any]:
    """``rollout.episode_scores`` of test episodes and, where ``env_id`` sets goals in the air
    (``envs.air_goal_rest_height``), the success on those and on the others apart."""
    from her_lab.rollout import episode_scores

    scores: dict[str, Any] = episode_scores(eps)
    rest_height = air_goal_rest_height(env_id)
    if rest_height is not None:
        scores.update(success_by_goal_height(eps["g"][:, 0], eps["success_at_end"], rest_height))
    return scores


def goal_height_split(scores: dict[str, Any]) -> dict[str, Any]:
    """The ``BY_GOAL_HEIGHT`` entries of ``scores`` (none on a task without goals in the air)."""
    return {key: scores[key] for key in BY_GOAL_HEIGHT if key in scores}

"""Evaluating a checkpoint with its deterministic policy (``her-lab eval``)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from her_lab import runs


def evaluate_checkpoint(checkpoint: Path | dict[str, Any], episodes: int = 10, seed: int = 0,
                        workers: int = 2) -> dict[str, Any]:
    """Evaluate a DDPG or DDPG + HER checkpoint (a path, loaded and checked here, or what
    ``runs.load_checkpoint`` returned); JSON-ready results."""
    ckpt = checkpoint if isinstance(checkpoint, dict) else runs.load_checkpoint(checkpoint)
    if ckpt["algo"] == "ddpg":
        from her_lab.train_ddpg import evaluate_ddpg, load_ddpg_agent

        agent, env = load_ddpg_agent(ckpt)
        result = evaluate_ddpg(agent, env, episodes, seed)
        env.close()
        return {"env_id": ckpt["env_id"], "algo": "ddpg", **result}
    import gymnasium as gym

    from her_lab.envs import make_vector_env
    from her_lab.goal_agent import one_torch_thread
    from her_lab.rollout import evaluate_goal_policy
    from her_lab.train_her import load_goal_agent

    agent = load_goal_agent(ckpt)
    horizon = gym.spec(ckpt["env_id"]).max_episode_steps  # registered by load_goal_agent's make_env
    envs = make_vector_env(ckpt["env_id"], min(workers, episodes), seed)
    try:
        with one_torch_thread():
            result = evaluate_goal_policy(envs, lambda o, g: agent.act(o, g), horizon, episodes, seed)
    finally:
        envs.close()
    return {"env_id": ckpt["env_id"], "algo": "her", **result}

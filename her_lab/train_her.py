"""The HER training loop (report Figure 1.2), as the reference implementations run it:

    for epoch:                                   # then test episodes and a checkpoint
        for cycle:
            collect episodes_per_cycle episodes with pi_b, in parallel workers
            store them in the episode buffer; update the normalisers
            repeat n_batches: sample a relabelled minibatch, one DDPG step
            soft-update the target networks
"""

from __future__ import annotations

import json
import sys
import time
from collections.abc import Callable
from contextlib import closing
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import torch
from tqdm import tqdm

from her_lab import runs
from her_lab.agents import goal_agent_for
from her_lab.buffers import EpisodeBuffer
from her_lab.config import CYCLE_SEED_STRIDE, ROUND_SEED_STRIDE, HERConfig, config_from_dict, config_to_dict
from her_lab.envs import make_env, make_vector_env, object_rest_height
from her_lab.goal_agent import GoalAgent, one_torch_thread
from her_lab.her import HERBatch, RewardFn, sample_her_batch
from her_lab.plots import plot_run_curve
from her_lab.rollout import collect_goal_episodes, concat_episodes, evaluate_goal_policy
from her_lab.task_metrics import MOVED_METRES, in_the_air

TEST_SEED_OFFSET = 10_000_000

Sampler = Callable[[EpisodeBuffer, int, np.random.Generator], HERBatch]
"""(buffer, batch_size, rng) -> a relabelled minibatch: what each update trains on."""


@dataclass
class HERRun:
    agent: GoalAgent
    metrics: list[dict[str, Any]]
    run_dir: Path | None


def _check_finite(values: dict[str, float], where: str) -> None:
    bad = [k for k, v in values.items() if not np.isfinite(v)]
    if bad:
        raise FloatingPointError(f"{', '.join(bad)} became NaN or inf in {where}; "
                                 "the last good checkpoint is kept. Lower the learning rates "
                                 "or check the observations")


def train_her(
    env_id: str,
    cfg: HERConfig,
    seed: int = 0,
    run_dir: Path | None = None,
    resume: bool = False,
    progress: bool = True,
    device: str = "cpu",
    command: str = "",
    log_epochs: bool = False,
    sampler: Sampler | None = None,
) -> HERRun:
    """Train DDPG + HER on ``env_id`` for ``cfg.epochs`` epochs; returns agent and metrics.

    ``progress`` shows a progress bar; ``log_epochs`` prints one line per epoch instead
    (``her-lab train --no-progress``: for logs and background runs). ``sampler(buffer,
    batch_size, rng) -> HERBatch`` replaces her_lab's relabelling sampler for the updates
    (a notebook trains with a learner's or a buggy one); None: ``sample_her_batch`` with the
    config's strategy, k and moved_share."""
    torch.set_num_threads(cfg.torch_threads)
    torch.manual_seed(seed)
    rng = np.random.default_rng(seed)
    agent, dims, reward_fn = goal_agent_for(cfg, env_id, device)
    T = dims["horizon"]
    with closing(make_env(env_id)) as probe:
        rest_height = object_rest_height(probe)  # where the block rests: what "in the air" is measured from
    buffer = EpisodeBuffer(dims["obs_dim"], dims["goal_dim"], dims["act_dim"], T, cfg.buffer_size)
    metrics: list[dict[str, Any]] = []
    start_epoch, env_steps, wall_offset = 0, 0, 0.0

    if run_dir is not None:
        run_dir = Path(run_dir)
        run_dir.mkdir(parents=True, exist_ok=True)
        if resume:
            metrics, start_epoch, env_steps, wall_offset, rng = _restore(run_dir, env_id, cfg, seed, agent, buffer, rng)
        runs.write_config({"algo": "her", "env_id": env_id, "seed": seed, "command": command,
                           "config": config_to_dict(cfg)}, run_dir / runs.CONFIG, resumed=resume)

    train_envs = make_vector_env(env_id, cfg.num_envs, seed, cfg.grasped_start_prob, cfg.workers, cfg.fetch_lookups)
    test_envs = make_vector_env(env_id, cfg.num_envs, seed + 1, workers=cfg.workers, fetch_lookups=cfg.fetch_lookups)
    bar = tqdm(total=cfg.epochs * cfg.cycles, initial=start_epoch * cfg.cycles, disable=not progress,
               desc=f"HER {env_id}", unit="cycle", file=sys.stdout, dynamic_ncols=True)
    t0 = time.perf_counter() - wall_offset

    def deterministic(o: np.ndarray, g: np.ndarray) -> np.ndarray:
        return agent.act(o, g)

    epoch, cycle, checkpointed = start_epoch, 0, start_epoch
    try:
        for epoch in range(start_epoch, cfg.epochs):
            losses: list[dict[str, float]] = []
            train_success: list[float] = []
            moved: list[bool] = []
            lifted: list[bool] = []
            bar.set_description(f"HER {env_id} epoch {epoch + 1}/{cfg.epochs}")
            for cycle in range(cfg.cycles):
                episode_seed = seed * 1_000_003 + (epoch * cfg.cycles + cycle) * CYCLE_SEED_STRIDE
                result = run_cycle(agent, cfg, train_envs, buffer, reward_fn, rng, T, episode_seed, sampler,
                                   rest_height)
                _check_finite(result.losses[-1], f"the update of epoch {epoch + 1}, cycle {cycle + 1}")
                losses += result.losses
                train_success += result.success_at_end
                moved += result.achieved_moved
                lifted += result.achieved_lifted
                env_steps += len(result.success_at_end) * T
                bar.update(1)
                runs.raise_pending_ctrl_c()
                if cycle % 5 == 4 or cycle == cfg.cycles - 1:
                    last = metrics[-1]["test_success"] if metrics else float("nan")
                    bar.set_postfix(test_success=f"{last:.2f}", train_success=f"{np.mean(train_success):.2f}",
                                    q=f"{losses[-1]['mean_q']:.1f}", steps=f"{env_steps:,}")
            # Deterministic test episodes after every epoch.
            with one_torch_thread():
                test = evaluate_goal_policy(test_envs, deterministic, T, cfg.test_episodes,
                                            seed=TEST_SEED_OFFSET + seed * 1000 + epoch)
            row = _epoch_row(epoch + 1, env_steps, buffer, agent, time.perf_counter() - t0, train_success, test, losses,
                             moved, lifted)
            metrics.append(row)
            bar.set_postfix(test_success=f"{row['test_success']:.2f}",
                            train_success=f"{row['train_success']:.2f}", q=f"{row['mean_q']:.1f}", steps=f"{env_steps:,}")
            if log_epochs:
                print(f"epoch {row['epoch']}/{cfg.epochs}: test success {row['test_success']:.2f}, train success "
                      f"{row['train_success']:.2f}, mean Q {row['mean_q']:.1f}, {env_steps:,} env steps, "
                      f"{row['wall_time']:.0f} s", flush=True)
            if run_dir is not None:
                save_her_run(run_dir, env_id, cfg, dims, agent, buffer, rng, metrics, seed, command,
                             epoch + 1, env_steps, row["wall_time"])
                checkpointed = epoch + 1
    except KeyboardInterrupt:
        runs.forget_pending_ctrl_c()  # (it arrived: none is pending)
        # Ctrl+C: keep the agent of this moment (for eval/record/view) beside checkpoint.pt,
        # which stays the last completed epoch that --resume continues from.
        saved = None
        if run_dir is not None:
            saved = run_dir / runs.INTERRUPTED
            progress_now = {"epoch": len(metrics), "env_steps": env_steps, "wall_time": time.perf_counter() - t0,
                            "interrupted_in_epoch": epoch + 1, "interrupted_in_cycle": cycle + 1}
            runs.atomic_torch_save(_her_checkpoint(env_id, cfg, dims, agent, metrics, seed, command, progress_now),
                                   saved)
        if run_dir is None:
            next_step = "nothing was saved (no run directory)"
        elif checkpointed == 0:
            next_step = f"no epoch had finished, so there is no {runs.CHECKPOINT} yet: --resume starts the run again"
        else:
            next_step = f"--resume continues from epoch {checkpointed}, the last one checkpointed ({runs.CHECKPOINT})"
        raise runs.TrainingInterrupted(saved, next_step) from None
    finally:
        bar.close()
        train_envs.close()  # (a pool whose step was cut short by Ctrl+C terminates its workers)
        test_envs.close()
    return HERRun(agent, metrics, run_dir)


@dataclass
class CycleResult:
    """What one cycle did: each update's losses (with ``reached_share``, the share of its
    minibatch whose reward says "goal reached", and ``air_reached_share``, the share that
    says so for a goal in the air), and per new episode its success at its end, whether its
    achieved goal moved ``MOVED_METRES`` or more and whether it was ever in the air
    (``task_metrics.in_the_air``; an episode that starts with the block grasped counts, its
    first steps are in the air)."""

    losses: list[dict[str, float]]
    success_at_end: list[float]
    achieved_moved: list[bool]
    achieved_lifted: list[bool]


def run_cycle(agent: GoalAgent, cfg: HERConfig, envs: gym.vector.VectorEnv, buffer: EpisodeBuffer, reward_fn: RewardFn,
              rng: np.random.Generator, horizon: int, episode_seed: int, sampler: Sampler | None = None,
              rest_height: float | None = None) -> CycleResult:
    """One cycle of Figure 1.2: episodes with pi_b, store, normalise, n_batches updates, targets.

    ``sampler(buffer, batch_size, rng)`` draws each update's minibatch (default: her_lab's);
    ``rest_height`` (``envs.object_rest_height``) is what the diagnostics measure "in the air" from."""
    # Sample goals and initial states; run pi_b for T steps in every worker.
    def behaviour(o: np.ndarray, g: np.ndarray) -> np.ndarray:
        return agent.act(o, g, explore=True, rng=rng)

    rounds = cfg.episodes_per_cycle // cfg.num_envs
    with one_torch_thread():
        episodes = concat_episodes([collect_goal_episodes(envs, behaviour, horizon, seed=episode_seed + i * ROUND_SEED_STRIDE)
                                    for i in range(rounds)])
    slots = buffer.store(episodes)
    # Normalise with the goals the learner will see: relabel the new episodes.
    fresh = sample_her_batch(buffer, len(slots) * horizon, cfg.strategy, cfg.k, reward_fn, rng, slots)
    agent.update_normalizers(fresh)
    # "for t = 1, N: sample a minibatch B from R; perform one step of optimization".
    terminal_step = horizon - 1 if cfg.terminal_on_timeout else None
    losses = []
    for step in range(1, cfg.n_batches + 1):
        if sampler is None:
            batch = sample_her_batch(buffer, cfg.batch_size, cfg.strategy, cfg.k, reward_fn, rng,
                                     moved_share=cfg.moved_share)
        else:
            batch = sampler(buffer, cfg.batch_size, rng)
        losses.append({**agent.learn(batch, terminal_step), **replay_shares(batch, rest_height)})
        if cfg.target_update_every and step % cfg.target_update_every == 0:
            agent.update_targets()  # polyak-averaged targets after every n-th step
    if not cfg.target_update_every:
        agent.update_targets()  # polyak-averaged targets, once per cycle (Figure 1.2)
    moved = buffer.travel[slots] >= MOVED_METRES
    lifted = in_the_air(buffer.ag[slots], rest_height).any(axis=1)
    return CycleResult(losses, episodes["success_at_end"].tolist(), moved.tolist(), lifted.tolist())


def replay_shares(batch: HERBatch, rest_height: float | None) -> dict[str, float]:
    """What a minibatch's relabelled rewards say: the share that say "reached" (r = 0) and the
    share that say so for a goal in the air (``rest_height``: None, no object), the only
    samples that reward a lift."""
    reached = np.asarray(batch.reward).reshape(-1) == 0
    air = in_the_air(np.asarray(batch.goal).reshape(len(reached), -1), rest_height)
    return {"reached_share": float(np.mean(reached)), "air_reached_share": float(np.mean(reached & air))}


def _epoch_row(epoch: int, env_steps: int, buffer: EpisodeBuffer, agent: GoalAgent, wall: float,
               train_success: list[float], test: dict[str, float], losses: list[dict[str, float]],
               moved: list[bool], lifted: list[bool]) -> dict[str, Any]:
    """One metrics.csv row. Test success is kept as a rate and as counts (``test_successes`` of
    ``test_episodes``: thresholds on counts are exact). Besides success and losses, the diagnostics of a run that does not
    take off: ``achieved_moved`` (share of training episodes whose achieved goal, the object on
    Push and PickAndPlace, moved ``MOVED_METRES``), ``achieved_lifted`` (share whose achieved
    goal was in the air at some step, grasped starts included),
    ``reached_share`` (share of replayed rewards that say "reached": the signal relabelling
    supplies), ``air_reached_share`` (share that say "reached" for a goal in the air: the only
    samples that teach a lift) and ``q_std`` (spread of Q over a minibatch: near 0, the critic
    tells no state from another)."""
    row = {
        "epoch": epoch, "env_steps": env_steps, "episodes": buffer.episodes_seen,
        "updates": agent.ddpg.updates, "wall_time": round(wall, 2),
        "train_success": float(np.mean(train_success)), "test_success": test["success_rate"],
        "test_successes": test["successes"], "test_episodes": test["episodes"], "test_return": test["mean_return"],
        "critic_loss": float(np.mean([x["critic_loss"] for x in losses])),
        "actor_loss": float(np.mean([x["actor_loss"] for x in losses])),
        "mean_q": float(np.mean([x["mean_q"] for x in losses])),
        "q_std": float(np.mean([x["q_std"] for x in losses])),
        "reached_share": float(np.mean([x["reached_share"] for x in losses])),
        "achieved_moved": float(np.mean(moved)),
        "air_reached_share": float(np.mean([x["air_reached_share"] for x in losses])),
        "achieved_lifted": float(np.mean(lifted)),
    }
    _check_finite({k: v for k, v in row.items() if isinstance(v, float)}, f"epoch {epoch}")
    return row


def _restore(run_dir: Path, env_id: str, cfg: HERConfig, seed: int, agent: GoalAgent, buffer: EpisodeBuffer,
             rng: np.random.Generator) -> tuple[list[dict[str, Any]], int, int, float, np.random.Generator]:
    """Load checkpoint.pt (and the resume state it names, if there) into agent, buffer and rng."""
    ckpt = runs.load_checkpoint(run_dir / runs.CHECKPOINT, env_id)
    saved_cfg = config_from_dict("her", ckpt["config"])
    if _same_layout_spelled_alike(saved_cfg.replace(epochs=cfg.epochs)) != _same_layout_spelled_alike(cfg):
        raise runs.RunDirError(
            f"--resume with a different config than {run_dir / runs.CONFIG}; "
            "resume with the same preset and options (only --epochs may change)"
        )
    agent.load_state_dict(ckpt["agent"])
    metrics = list(ckpt["metrics"])
    progress = ckpt["progress"]
    start_epoch = int(progress["epoch"])
    state_path = run_dir / progress.get("resume_state", "resume_state.pt")  # (older runs name it so)
    state = torch.load(state_path, map_location="cpu", weights_only=False) if state_path.exists() else None
    if state is not None and int(state["epoch"]) == start_epoch:
        buffer.load_state_dict(state["buffer"])
        rng.bit_generator.state = state["rng"]
        torch.set_rng_state(state["torch_rng"])
    else:  # e.g. a shipped checkpoint.pt copied into a fresh run directory
        print(f"note: no replay buffer state for epoch {start_epoch} in {run_dir}: resuming weights, "
              "normalisers and metrics with an empty replay buffer (the run will not match an "
              "uninterrupted one)", file=sys.stderr)
        rng = np.random.default_rng([seed, start_epoch])
    runs.write_metrics(metrics, run_dir / runs.METRICS)  # drops any row past the checkpoint
    return metrics, start_epoch, int(progress["env_steps"]), float(progress["wall_time"]), rng


def _same_layout_spelled_alike(cfg: HERConfig) -> HERConfig:
    """envs_per_worker written out (0 means "a cycle in one round"): the same run either way."""
    return cfg.replace(envs_per_worker=cfg.num_envs // cfg.workers)


def save_her_run(run_dir: Path, env_id: str, cfg: HERConfig, dims: dict[str, int], agent: GoalAgent,
                 buffer: EpisodeBuffer, rng: np.random.Generator, metrics: list[dict[str, Any]],
                 seed: int, command: str, epoch: int, env_steps: int, wall_time: float) -> None:
    """Resume state first, then the checkpoint that names it, then metrics and curve.

    A kill between any two writes leaves checkpoint.pt naming a resume state that exists:
    the older state is deleted only once the new checkpoint points past it.
    """
    state_name = runs.RESUME_STATE.format(epoch=epoch)
    runs.atomic_torch_save({"epoch": epoch, "buffer": buffer.state_dict(), "rng": rng.bit_generator.state,
                            "torch_rng": torch.get_rng_state()}, run_dir / state_name)
    progress = {"epoch": epoch, "env_steps": env_steps, "wall_time": wall_time, "resume_state": state_name}
    ckpt = _her_checkpoint(env_id, cfg, dims, agent, metrics, seed, command, progress)
    runs.atomic_torch_save(ckpt, run_dir / runs.CHECKPOINT)
    for old_state in run_dir.glob(runs.RESUME_STATES):
        if old_state.name != state_name:
            old_state.unlink(missing_ok=True)
    runs.write_metrics(metrics, run_dir / runs.METRICS)
    plot_run_curve("her", metrics, run_dir / runs.CURVE, f"DDPG + HER ({cfg.strategy}, k={cfg.k}) on {env_id}")


def _her_checkpoint(env_id: str, cfg: HERConfig, dims: dict[str, int], agent: GoalAgent,
                    metrics: list[dict[str, Any]], seed: int, command: str,
                    progress: dict[str, Any]) -> dict[str, Any]:
    return runs.make_checkpoint(algo="her", env_id=env_id, config=config_to_dict(cfg), shapes=dims,
                                agent_state=agent.state_dict(), progress=progress, metrics=metrics,
                                seed=seed, command=command)


def summary_json(metrics: list[dict[str, Any]]) -> str:
    return json.dumps(metrics[-1] if metrics else {}, indent=2)

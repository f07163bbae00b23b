"""Throughput against the machine's floors, measured in one run.

1. Environment: Fetch env steps/s of her_lab's vector envs under a fixed random policy,
   with one env in-process and with W workers holding 1, 2, 8 envs each (``GoalEnvPool``:
   this process steps one block, W - 1 worker processes the others), beside the physics
   floor: the time spent inside ``mujoco.mj_step`` by an env taking the same random steps
   and resets, per env step. (Physics cost depends on the state: from the reset pose it is
   about twice the cost of the arm moving, and each reset itself runs 10 steps' worth of
   physics, so the floor is timed on real steps.) Beside each W-worker layout, the same
   envs in W processes that share nothing and each step their own in-process envs, started
   together: what a pool would reach if coordinating its workers cost nothing.
2. Updates: DDPG + HER updates/s at each preset's network and batch size, beside the FLOP
   floor: FLOPs per update / a matmul rate measured here, in the same run. Beside it, two
   parts of an update's time, measured alone: its matmuls at their own shapes, and the
   cost that does not grow with the batch (an update of 8 rows: Python, autograd's
   bookkeeping, Adam over every weight, one dispatch per op).

    python -m benchmarks.throughput --out benchmarks/results/throughput.json

Medians over --repeats runs, with min-max. The machine is noisy: compare ratios.
"""

from __future__ import annotations

import argparse
import multiprocessing as mp
import os
import sys
import time
from pathlib import Path
from typing import Any

os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np  # noqa: E402
import torch  # noqa: E402

from benchmarks.common import (  # noqa: E402
    preset_env,
    seconds_of_random_steps,
    spread,
    vector_env_steps_per_second,
    whole_episodes,
    write_result,
)
from her_lab.agents import agent_for_env  # noqa: E402
from her_lab.config import her_preset  # noqa: E402
from her_lab.envs import make_vector_env  # noqa: E402
from her_lab.her import HERBatch  # noqa: E402

ENV_ID = "FetchPush-v4"
UPDATE_CASES = (  # (name, env id, preset, bf16): the presets' network and batch sizes
    ("baselines", ENV_ID, "baselines", False),  # batch 256
    ("fast", ENV_ID, "fast", False),  # batch 512
    ("fast-bf16", ENV_ID, "fast", True),
    ("fast-pickandplace", "FetchPickAndPlace-v4", "fast", False),  # batch 2048
)


class _TimedMujoco:
    """Stands in for the ``mujoco`` module inside one env and times its ``mj_step`` calls."""

    def __init__(self, module: Any):
        self._module = module
        self.seconds = 0.0

    def __getattr__(self, name: str) -> Any:
        return getattr(self._module, name)

    def mj_step(self, *args: Any, **kwargs: Any) -> None:
        t0 = time.perf_counter()
        self._module.mj_step(*args, **kwargs)
        self.seconds += time.perf_counter() - t0


def physics_floor_seconds_per_step(env_id: str, steps: int) -> tuple[float, float]:
    """(physics seconds per env step, wall seconds per env step) of one env in this
    process taking random actions with a reset every 50 steps: the physics is every
    ``mj_step`` the env makes, in its steps and in its resets."""
    env = preset_env(env_id)
    timed = _TimedMujoco(env.unwrapped._mujoco)
    env.unwrapped._mujoco = timed  # gymnasium-robotics' MujocoRobotEnv steps through this attribute
    wall = seconds_of_random_steps(env, steps, (4,), started=lambda: setattr(timed, "seconds", 0.0))
    return timed.seconds / steps, wall / steps


def env_steps_per_second(env_id: str, workers: int, envs_per_worker: int, steps: int) -> float:
    """Env steps per second (summed over envs) of ``steps`` vector steps, resetting every 50."""
    return vector_env_steps_per_second(make_vector_env(env_id, workers * envs_per_worker, seed=0, workers=workers,
                                                       fetch_lookups=True), steps)


class _EnvList:
    """Envs stepped one after another in this process, with nothing else: no observation
    batching (SyncVectorEnv's costs ~10% of a Fetch step), no commands, no waiting."""

    def __init__(self, envs: list[Any]):
        self.envs = envs

    def step(self, actions: np.ndarray) -> None:
        for env, action in zip(self.envs, actions, strict=True):
            env.step(action)

    def reset(self, seed: int | None = None) -> None:
        for j, env in enumerate(self.envs):
            env.reset(seed=None if seed is None else seed + j)

    def close(self) -> None:
        for env in self.envs:
            env.close()


def _independent_share(env_id: str, rank: int, envs: int, steps: int, start: Any, rates: Any) -> None:
    """One process of ``independent_env_steps_per_second``: build its envs, wait for the
    others, then time ``steps`` steps of each."""
    torch.set_num_threads(1)
    own = _EnvList([preset_env(env_id) for _ in range(envs)])
    start.wait()
    rates.put(steps * envs / seconds_of_random_steps(own, steps, (envs, 4), seed=rank))


def independent_env_steps_per_second(env_id: str, workers: int, envs_per_worker: int, steps: int) -> float:
    """Env steps per second summed over ``workers`` processes that share nothing, each
    taking ``steps`` steps of its own ``envs_per_worker`` envs (``_EnvList``), started
    together: the no-coordination bound for a pool of that layout (no commands, no shared
    memory, no waiting on the slowest block, no batching of observations)."""
    ctx = mp.get_context("fork")
    start, rates = ctx.Barrier(workers), ctx.Queue()
    procs = [ctx.Process(target=_independent_share, args=(env_id, rank, envs_per_worker, steps, start, rates))
             for rank in range(workers)]
    for proc in procs:
        proc.start()
    total = sum(rates.get(timeout=600) for _ in procs)
    for proc in procs:
        proc.join()
    return total


def mlp_update_flops(in_dim: int, act_dim: int, hidden: tuple[int, ...], batch: int) -> float:
    """Multiply-adds x 2 of one DDPG update, as ``DDPG.update`` runs it: the critic loss
    (critic forward + backward for inputs and weights: 3 forwards' worth), the targets
    (target actor and target critic forward: 1 each), the actor loss (actor forward +
    backward: 3; critic forward + backward for its inputs only, its weights frozen: 2)."""
    def fwd(i: int, o: int) -> float:
        dims = [i, *hidden, o]
        return 2.0 * batch * sum(a * b for a, b in zip(dims[:-1], dims[1:]))

    actor, critic = fwd(in_dim, act_dim), fwd(in_dim + act_dim, 1)
    return 3 * critic + (actor + critic) + (3 * actor + 2 * critic)


def update_matmul_shapes(in_dim: int, act_dim: int, hidden: tuple[int, ...], batch: int) -> list[tuple[int, int, int, int]]:
    """(m, k, n, count) of the matmuls that ``mlp_update_flops`` counts, per layer i -> o:
    forward x @ W^T (B, i, o), input gradient g @ W (B, o, i), weight gradient g^T @ x
    (o, B, i). Critic: 3 forwards (its loss, the targets, the actor loss), 2 input and 1
    weight gradients; actor: 2 forwards (its loss, the targets), 1 of each gradient."""
    shapes = []
    for net_in, out, fwd, dgrad, wgrad in ((in_dim + act_dim, 1, 3, 2, 1), (in_dim, act_dim, 2, 1, 1)):
        dims = [net_in, *hidden, out]
        for i, o in zip(dims[:-1], dims[1:]):
            shapes += [(batch, i, o, fwd), (batch, o, i, dgrad), (o, batch, i, wgrad)]
    return shapes


def matmul_seconds_at_shapes(shapes: list[tuple[int, int, int, int]], threads: int, reps: int = 50) -> float:
    """Time of those matmuls run alone, each shape timed in a tight loop (warm caches, no
    other work between them): the floor of an update at its own shapes."""
    torch.set_num_threads(threads)
    return sum(count * _seconds_per_matmul(m, k, n, reps) for m, k, n, count in shapes)


def matmul_flops_per_second(threads: int, n: int = 1024, reps: int = 100) -> float:
    torch.set_num_threads(threads)
    return 2.0 * n**3 / _seconds_per_matmul(n, n, n, reps)


def _seconds_per_matmul(m: int, k: int, n: int, reps: int) -> float:
    """Seconds of one (m, k) @ (k, n) product, the mean of ``reps`` after 3 warm-ups."""
    a, b = torch.randn(m, k), torch.randn(k, n)
    for _ in range(3):
        a @ b
    t0 = time.perf_counter()
    for _ in range(reps):
        a @ b
    return (time.perf_counter() - t0) / reps


def agent_and_batch(env_id: str, preset: str, bf16: bool = False,
                    batch_size: int | None = None) -> tuple[Any, HERBatch, Any, dict[str, int]]:
    """(agent, a random HER batch, config, dims) of ``env_id``'s preset, the batch of the
    preset's size unless ``batch_size`` is given."""
    cfg = her_preset(env_id, preset).replace(bf16_matmuls=bf16)
    if batch_size is not None:
        cfg = cfg.replace(batch_size=batch_size)
    agent, dims = agent_for_env(cfg, env_id)
    rng = np.random.default_rng(0)
    b = cfg.batch_size
    batch = HERBatch(obs=rng.standard_normal((b, dims["obs_dim"])).astype(np.float32),
                     act=rng.uniform(-1, 1, (b, dims["act_dim"])).astype(np.float32),
                     goal=rng.standard_normal((b, 3)).astype(np.float32),
                     next_obs=rng.standard_normal((b, dims["obs_dim"])).astype(np.float32),
                     next_ag=rng.standard_normal((b, 3)).astype(np.float32), reward=-np.ones(b, np.float32),
                     episode=np.zeros(b, int), t=np.zeros(b, int), relabelled=np.zeros(b, bool),
                     goal_episode=np.zeros(b, int), goal_step=np.zeros(b, int))
    return agent, batch, cfg, dims


def updates_per_second(env_id: str, preset: str, threads: int, n: int, bf16: bool = False,
                       batch_size: int | None = None) -> tuple[float, float, list]:
    """(updates/s, FLOPs per update, the update's matmul shapes) of ``env_id``'s preset on a
    random batch (of the preset's size unless ``batch_size`` is given)."""
    torch.set_num_threads(threads)
    agent, batch, cfg, dims = agent_and_batch(env_id, preset, bf16, batch_size)
    for _ in range(5):
        agent.learn(batch)
    t0 = time.perf_counter()
    for _ in range(n):
        agent.learn(batch)
    elapsed = time.perf_counter() - t0
    net_dims = (dims["obs_dim"] + 3, dims["act_dim"], cfg.hidden_sizes, cfg.batch_size)
    return n / elapsed, mlp_update_flops(*net_dims), update_matmul_shapes(*net_dims)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--env-steps", type=int, default=1000, help="env steps per env measurement (whole 50-step episodes, at least one)")
    parser.add_argument("--updates", type=int, default=30)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--envs-per-worker", type=int, nargs="+", default=[1, 2, 8],
                        help="layouts to time besides one env in-process (the Push preset has 2, PickAndPlace 8)")
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument("--out", type=Path, default=Path("benchmarks/results/throughput.json"))
    args = parser.parse_args(argv)
    r = range(args.repeats)
    timings = [physics_floor_seconds_per_step(ENV_ID, args.env_steps) for _ in r]
    floor = spread([physics for physics, _ in timings])
    inprocess_wall = spread([wall for _, wall in timings])
    layouts = [(1, 1)] + [(args.workers, m) for m in args.envs_per_worker]  # (workers, envs per worker)
    env = {f"{w}x{m}": spread([env_steps_per_second(ENV_ID, w, m, whole_episodes(args.env_steps, w * m)) for _ in r])
           for w, m in layouts}
    independent = {f"{w}x{m}": spread([independent_env_steps_per_second(ENV_ID, w, m, whole_episodes(args.env_steps, w * m))
                                       for _ in r])
                   for w, m in layouts if w > 1}
    matmul = spread([matmul_flops_per_second(args.threads) for _ in r])
    updates = {}
    for name, env_id, preset, bf16 in UPDATE_CASES:
        runs = [updates_per_second(env_id, preset, args.threads, args.updates, bf16) for _ in r]
        ups, flops = spread([x[0] for x in runs]), runs[0][1]
        floor_ups = matmul["median"] / flops  # (the float32 floor, for bf16 too)
        at_shapes = spread([matmul_seconds_at_shapes(runs[0][2], args.threads) for _ in r])
        fixed = spread([1e3 / updates_per_second(env_id, preset, args.threads, args.updates, bf16, batch_size=8)[0]
                        for _ in r])
        updates[name] = {"env_id": env_id, "batch_size": her_preset(env_id, preset).batch_size, "updates_per_s": ups,
                         "gflop_per_update": flops / 1e9, "flop_floor_updates_per_s": floor_ups,
                         "ratio_to_floor": floor_ups / ups["median"],
                         "float32_matmuls_alone_ms": {k: v * 1e3 for k, v in at_shapes.items()},
                         "ratio_to_matmuls_alone": 1.0 / (ups["median"] * at_shapes["median"]),
                         "batch_8_update_ms": fixed,
                         # an update made of nothing but its matmuls and its fixed cost, against the floor
                         "fixed_plus_matmuls_ratio_to_floor": floor_ups * (at_shapes["median"] + fixed["median"] / 1e3)}
    physics_sps = 1.0 / floor["median"]
    result = {
        "env_id": ENV_ID, "cpu_count": os.cpu_count(), "threads": args.threads,
        "physics_floor_steps_per_s_per_core": physics_sps,
        "physics_share_of_inprocess_step": floor["median"] / inprocess_wall["median"],
        "env_layouts": "workers x envs per worker",
        "env_steps_per_s": env,
        "env_ratio_to_floor": {key: physics_sps * min(w, os.cpu_count() or 1) / env[key]["median"]
                               for key, (w, _) in zip(env, layouts, strict=True)},
        "independent_processes_env_steps_per_s": independent,
        "independent_processes_ratio_to_floor": {
            key: physics_sps * min(int(key.split("x")[0]), os.cpu_count() or 1) / v["median"]
            for key, v in independent.items()},
        "matmul_gflop_per_s": {k: v / 1e9 if k != "n" else v for k, v in matmul.items()},
        "updates": updates,
    }
    write_result(result, args.out)
    return 0


if __name__ == "__main__":
    sys.exit(main())

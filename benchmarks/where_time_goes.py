"""Where the time goes: the profiles behind benchmarks/RESULTS.md's Performance sections.

1. Pool: per vector step of ``GoalEnvPool`` (W x M envs, random actions), the time this
   process spends stepping its own block and the time it then waits for the workers,
   with the pipes polled before blocking (``env_pool.SPIN_SECONDS``) and without.
2. Update: torch.profiler over DDPG + HER updates at a preset's batch: the share of the
   matmuls (``addmm``, ``mm``) and the largest of the other ops.
3. Adam: one step over the critic's weights, fused, foreach and single-tensor.
4. ``--compile``: ``DDPG.update`` under torch.compile against eager, in one process.

    python -m benchmarks.where_time_goes --compile --out benchmarks/results/where_time_goes.json
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import time
from pathlib import Path
from typing import Any

os.environ.setdefault("MUJOCO_GL", "egl")

import torch  # noqa: E402
from torch.profiler import ProfilerActivity, profile  # noqa: E402

from benchmarks.common import seconds_of_random_steps, spread, write_result  # noqa: E402
from benchmarks.throughput import ENV_ID, agent_and_batch  # noqa: E402
from her_lab import env_pool  # noqa: E402
from her_lab.envs import make_vector_env  # noqa: E402


def pool_step_split(workers: int, envs_per_worker: int, vector_steps: int, spin_seconds: float) -> dict[str, float]:
    """ms per vector step (resets included): all of it, this process's own block, waiting."""
    default_spin, env_pool.SPIN_SECONDS = env_pool.SPIN_SECONDS, spin_seconds  # (the workers fork with it)
    envs = make_vector_env(ENV_ID, workers * envs_per_worker, seed=0, workers=workers, fetch_lookups=True)
    spent = {"own": 0.0, "waiting": 0.0}
    step_block, wait_all = env_pool._step_block, envs._wait_all

    def timed_block(*args: Any) -> None:
        t0 = time.perf_counter()
        step_block(*args)
        spent["own"] += time.perf_counter() - t0

    def timed_wait() -> None:
        t0 = time.perf_counter()
        wait_all()
        spent["waiting"] += time.perf_counter() - t0

    env_pool._step_block, envs._wait_all = timed_block, timed_wait
    try:
        wall = seconds_of_random_steps(envs, vector_steps, (envs.num_envs, 4),
                                       started=lambda: spent.update(own=0.0, waiting=0.0))
    finally:
        env_pool._step_block, env_pool.SPIN_SECONDS = step_block, default_spin
    return {"step_ms": 1e3 * wall / vector_steps, "own_block_ms": 1e3 * spent["own"] / vector_steps,
            "waiting_ms": 1e3 * spent["waiting"] / vector_steps}


def update_profile(env_id: str, preset: str, threads: int, updates: int, top: int = 8) -> dict[str, Any]:
    """torch.profiler's self times of ``updates`` updates: matmul share and the top other ops."""
    torch.set_num_threads(threads)
    agent, batch, cfg, _ = agent_and_batch(env_id, preset)
    for _ in range(5):
        agent.learn(batch)
    t0 = time.perf_counter()
    for _ in range(updates):
        agent.learn(batch)
    wall = (time.perf_counter() - t0) / updates
    with profile(activities=[ProfilerActivity.CPU]) as prof:
        for _ in range(updates):
            agent.learn(batch)
    ops = {e.key: (e.self_cpu_time_total / updates / 1e3, e.count / updates) for e in prof.key_averages()}
    total = sum(ms for ms, _ in ops.values())
    matmuls = sum(ops.get(k, (0.0, 0))[0] for k in ("aten::addmm", "aten::mm"))
    others = sorted((k for k in ops if k not in ("aten::addmm", "aten::mm")), key=lambda k: -ops[k][0])[:top]
    return {"batch_size": cfg.batch_size, "unprofiled_ms_per_update": 1e3 * wall,
            "profiled_self_ms_per_update": total, "matmul_share": matmuls / total,
            "top_other_ops": [{"op": k, "ms_per_update": ops[k][0], "calls_per_update": ops[k][1]} for k in others]}


def adam_step_us(env_id: str, preset: str, threads: int, steps: int) -> dict[str, float]:
    """Microseconds per Adam step over a copy of the critic's weights, by implementation."""
    torch.set_num_threads(threads)
    agent, *_ = agent_and_batch(env_id, preset)
    out = {}
    for name, kwargs in (("fused", {"fused": True}), ("foreach", {"foreach": True}), ("single_tensor", {"foreach": False})):
        params = [p.detach().clone().requires_grad_(True) for p in agent.ddpg.critic.parameters()]
        for p in params:
            p.grad = torch.randn_like(p)
        opt = torch.optim.Adam(params, lr=1e-3, **kwargs)
        for _ in range(10):
            opt.step()
        t0 = time.perf_counter()
        for _ in range(steps):
            opt.step()
        out[name] = 1e6 * (time.perf_counter() - t0) / steps
    return out


def compiled_against_eager(env_id: str, preset: str, threads: int, updates: int, repeats: int) -> dict[str, Any]:
    """ms per update of ``DDPG.update`` eager and under torch.compile, alternating blocks."""
    torch.set_num_threads(threads)
    eager_agent, batch, *_ = agent_and_batch(env_id, preset)
    compiled_agent, *_ = agent_and_batch(env_id, preset)
    compiled_update = torch.compile(compiled_agent.ddpg.update)
    tensors = eager_agent.tensors(batch)
    t0 = time.perf_counter()
    for _ in range(3):
        compiled_update(tensors)
    compile_s = time.perf_counter() - t0
    times: dict[str, list[float]] = {"eager": [], "compiled": []}
    for _ in range(repeats):
        for name, update in (("eager", eager_agent.ddpg.update), ("compiled", compiled_update)):
            update(tensors)
            t0 = time.perf_counter()
            for _ in range(updates):
                update(tensors)
            times[name].append(1e3 * (time.perf_counter() - t0) / updates)
    return {"compile_and_first_3_updates_s": compile_s, **{f"{k}_ms": spread(v) for k, v in times.items()},
            "compiled_over_eager": statistics.median(times["compiled"]) / statistics.median(times["eager"])}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--vector-steps", type=int, default=400, help="vector steps per pool measurement")
    parser.add_argument("--envs-per-worker", type=int, nargs="+", default=[1, 8])
    parser.add_argument("--updates", type=int, default=50)
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument("--compile", action="store_true", help="also time torch.compile (tens of seconds to compile)")
    parser.add_argument("--out", type=Path, default=Path("benchmarks/results/where_time_goes.json"))
    args = parser.parse_args(argv)
    torch.set_num_threads(1)  # as while collecting (goal_agent.one_torch_thread)
    pool: dict[str, dict[str, Any]] = {}
    for m in args.envs_per_worker:
        runs: dict[str, list[dict[str, float]]] = {"polling": [], "blocking": []}
        for _ in range(args.repeats):  # alternating, the machine drifts
            runs["polling"].append(pool_step_split(2, m, args.vector_steps, env_pool.SPIN_SECONDS))
            runs["blocking"].append(pool_step_split(2, m, args.vector_steps, 0.0))
        pool[f"2x{m}"] = {name: {key: spread([r[key] for r in rs]) for key in rs[0]} for name, rs in runs.items()}
    result: dict[str, Any] = {
        "env_id": ENV_ID, "threads": args.threads, "spin_seconds": env_pool.SPIN_SECONDS,
        "pool_ms_per_vector_step": pool,
        "update_profile": {preset: update_profile(ENV_ID, preset, args.threads, args.updates)
                           for preset in ("fast",)},
        "adam_step_us": adam_step_us(ENV_ID, "fast", args.threads, 10 * args.updates),
    }
    if args.compile:
        result["torch_compile"] = compiled_against_eager(ENV_ID, "fast", args.threads, args.updates, args.repeats)
    write_result(result, args.out)
    return 0


if __name__ == "__main__":
    sys.exit(main())

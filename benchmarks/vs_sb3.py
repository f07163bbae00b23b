"""her_lab beside Stable-Baselines3 on the same machine, in the same invocation.

    pip install -e '.[bench]'                       # stable-baselines3, benchmark-only
    python -m benchmarks.vs_sb3 throughput --repeats 3 --cycles 20
    python -m benchmarks.vs_sb3 pendulum --seeds 0 1 2
    python -m benchmarks.vs_sb3 push --impl sb3 --minutes 30
    python -m benchmarks.vs_sb3 pickandplace --algos tqc ddpg --seeds 0 --minutes 10

``throughput``: DDPG + HER on FetchPush-v4 with an identical configuration for both
(her_lab's tuned Push preset: 3x256 networks, batch 512, gamma 0.98, k=4 ``future``,
2 env processes, 40 updates per 200 env steps): env steps per second while collecting
and updates per second while learning, each run in its own process, the two
implementations alternating so that both see the same machine load.

``pendulum``: env steps and wall-clock until the deterministic evaluation return
(10 episodes, every 1,000 steps, the same evaluation code for both) reaches -200:
her_lab's ``fast`` DDPG preset versus SB3's DDPG defaults with the Gaussian action
noise (sigma 0.1) of SB3's documented DDPG example (its defaults have no noise).

``push``: success on 20 deterministic test episodes after every 8,000 env steps until
0.9 or a wall-clock cap: ``--impl her_lab`` is ``her-lab train FetchPush-v4``; ``--impl
sb3`` is SB3's SAC + HerReplayBuffer with rl-zoo's FetchPush settings (those are TQC's,
from sb3-contrib; SAC is the nearest algorithm in SB3 itself).

``pickandplace``: FetchPickAndPlace-v4 with rl-zoo's FetchPickAndPlace settings (TQC from
sb3-contrib; ``--algos ddpg``: SB3's DDPG, one critic, with the same HerReplayBuffer and settings), until
her_lab's preset budget of env steps or a wall-clock cap, whichever comes first; then the final
agent on the 100 test goals every her_lab sweep scores (``her_lab.evaluate.policy_test_episodes``,
eval seed 0, one env). Env steps per second, and so the hours the step budget would take, come with it.
"""

from __future__ import annotations

import argparse
import copy
import importlib.metadata
import importlib.util
import json
import os
import subprocess
import sys
import time
from functools import partial
from pathlib import Path
from typing import Any

os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np  # noqa: E402

from benchmarks.common import preset_env, spread, write_result  # noqa: E402

ENV_ID = "FetchPush-v4"
THRESHOLD = -200.0
HERE = Path(__file__).resolve().parent


# ---------------------------------------------------------------------------- the shared setup
def identical_config() -> Any:
    """her_lab's tuned Push preset: what both implementations run in ``throughput``."""
    from her_lab.config import her_preset

    return her_preset(ENV_ID, "fast")


def _sb3_env(env_id: str) -> Any:
    from stable_baselines3.common.monitor import Monitor

    return Monitor(preset_env(env_id))  # the envs her_lab's side steps


def sb3_ddpg_her(cfg: Any, seed: int, n_envs: int | None = None) -> Any:
    """SB3 DDPG + HerReplayBuffer configured like ``cfg`` (same nets, batch, gamma, k,
    updates per env step), on ``n_envs`` env processes (default: ``cfg.workers``). SB3
    updates targets after every gradient step (tau) where her_lab updates once per cycle
    (polyak); both are one cheap lerp."""
    import torch
    from stable_baselines3 import DDPG, HerReplayBuffer
    from stable_baselines3.common.noise import NormalActionNoise
    from stable_baselines3.common.vec_env import SubprocVecEnv

    torch.set_num_threads(cfg.torch_threads)
    n_envs = n_envs or cfg.workers
    envs = SubprocVecEnv([partial(_sb3_env, ENV_ID)] * n_envs, start_method="fork")
    steps_per_cycle = cfg.episodes_per_cycle * 50
    return DDPG(
        "MultiInputPolicy", envs, learning_rate=cfg.actor_lr, buffer_size=cfg.buffer_size,
        learning_starts=steps_per_cycle, batch_size=cfg.batch_size, tau=1.0 - cfg.polyak ** (1 / cfg.n_batches),
        gamma=cfg.gamma, train_freq=(steps_per_cycle // n_envs, "step"), gradient_steps=cfg.n_batches,
        action_noise=NormalActionNoise(np.zeros(4), cfg.noise_eps * np.ones(4)),
        replay_buffer_class=HerReplayBuffer,
        replay_buffer_kwargs={"n_sampled_goal": cfg.k, "goal_selection_strategy": cfg.strategy.value},
        policy_kwargs={"net_arch": list(cfg.hidden_sizes)}, seed=seed, device="cpu", verbose=0)


# ---------------------------------------------------------------------------- throughput
def throughput_her_lab(cycles: int, warmup: int, seed: int, bf16: bool = False) -> dict[str, float]:
    """Run ``warmup + cycles`` cycles of her_lab's loop; time collection and learning apart."""
    import her_lab.train_her as th

    cfg = identical_config().replace(epochs=1, cycles=warmup + cycles, test_episodes=2, bf16_matmuls=bf16)  # (tested once, after the timed cycles)
    clock: dict[str, list[float]] = {"collect": [], "cycle": []}
    real_collect, real_cycle = th.collect_goal_episodes, th.run_cycle

    def timed_collect(*args: Any, **kwargs: Any) -> Any:
        t = time.perf_counter()
        out = real_collect(*args, **kwargs)
        clock["collect"][-1] += time.perf_counter() - t
        return out

    def timed_cycle(*args: Any, **kwargs: Any) -> Any:
        clock["collect"].append(0.0)
        t = time.perf_counter()
        out = real_cycle(*args, **kwargs)
        clock["cycle"].append(time.perf_counter() - t)
        return out

    th.collect_goal_episodes, th.run_cycle = timed_collect, timed_cycle
    try:
        th.train_her(ENV_ID, cfg, seed=seed, progress=False)
    finally:
        th.collect_goal_episodes, th.run_cycle = real_collect, real_cycle
    collect = sum(clock["collect"][warmup:])
    learn = sum(clock["cycle"][warmup:]) - collect
    steps, updates = cycles * cfg.episodes_per_cycle * 50, cycles * cfg.n_batches
    return {"env_steps_per_s": steps / collect, "updates_per_s": updates / learn,
            "total_steps_per_s": steps / (collect + learn)}


def throughput_sb3(cycles: int, warmup: int, seed: int, n_envs: int | None = None) -> dict[str, float]:
    """The same cycles with SB3: ``collect_rollouts`` and ``train`` timed apart."""
    cfg = identical_config()
    model = sb3_ddpg_her(cfg, seed, n_envs)
    clock = {"collect": 0.0, "train": 0.0}
    for name in ("collect_rollouts", "train"):
        real = getattr(model, name)

        def timed(*args: Any, _real: Any = real, _name: str = name, **kwargs: Any) -> Any:
            t = time.perf_counter()
            out = _real(*args, **kwargs)
            clock["collect" if _name == "collect_rollouts" else "train"] += time.perf_counter() - t
            return out

        setattr(model, name, timed)
    steps_per_cycle = cfg.episodes_per_cycle * 50
    # learning starts after one cycle, so warm up one more cycle than her_lab
    model.learn(total_timesteps=(warmup + 1) * steps_per_cycle)
    clock.update(collect=0.0, train=0.0)
    updates_before = model._n_updates
    model.learn(total_timesteps=cycles * steps_per_cycle, reset_num_timesteps=False)
    model.env.close()
    steps, updates = cycles * steps_per_cycle, model._n_updates - updates_before
    return {"env_steps_per_s": steps / clock["collect"], "updates_per_s": updates / clock["train"],
            "total_steps_per_s": steps / (clock["collect"] + clock["train"])}


THROUGHPUT_IMPLS: dict[str, Any] = {
    "her_lab": throughput_her_lab,
    "sb3": throughput_sb3,
    # beyond the identical configuration: her_lab's bf16 matmuls, SB3 with one env process per episode
    "her_lab-bf16": partial(throughput_her_lab, bf16=True),
    "sb3-4envs": partial(throughput_sb3, n_envs=4),
}


def cmd_throughput(args: argparse.Namespace) -> dict[str, Any]:
    impls = ["her_lab", "sb3", *(["her_lab-bf16", "sb3-4envs"] if args.variants else [])]
    runs: dict[str, list[dict[str, float]]] = {impl: [] for impl in impls}
    for repeat in range(args.repeats):
        for impl in impls if repeat % 2 == 0 else impls[::-1]:
            runs[impl].append(_child("_throughput_one", "--impl", impl, "--cycles", str(args.cycles),
                                     "--warmup", str(args.warmup), "--seed", str(repeat)))
            print(impl, json.dumps(runs[impl][-1]), flush=True)
    cfg = identical_config()
    result: dict[str, Any] = {
        "env_id": ENV_ID, "cycles_measured": args.cycles, "repeats": args.repeats,
        "config": {"hidden_sizes": list(cfg.hidden_sizes), "batch_size": cfg.batch_size, "gamma": cfg.gamma,
                   "strategy": cfg.strategy.value, "k": cfg.k, "workers": cfg.workers,
                   "updates_per_env_step": cfg.n_batches / (cfg.episodes_per_cycle * 50)},
    }
    for key in ("env_steps_per_s", "updates_per_s", "total_steps_per_s"):
        result[key] = {impl: spread([r[key] for r in runs[impl]]) for impl in impls}
        result[key]["ratio_median"] = result[key]["her_lab"]["median"] / result[key]["sb3"]["median"]
    return result


def _child(*argv: str) -> dict[str, Any]:
    """Run one measurement in a fresh process (no state shared between the two libraries)."""
    done = subprocess.run([sys.executable, "-m", "benchmarks.vs_sb3", *argv], cwd=HERE.parent, capture_output=True,
                          text=True)
    if done.returncode != 0:
        raise RuntimeError(f"{' '.join(argv)} failed:\n{done.stderr[-3000:]}")
    return json.loads(done.stdout.strip().splitlines()[-1])


# ---------------------------------------------------------------------------- pendulum
class _SB3Actor:
    """SB3 model -> the ``act(obs)`` her_lab's evaluate_ddpg calls (same evaluation code)."""

    def __init__(self, model: Any):
        self.model = model

    def act(self, obs: np.ndarray) -> np.ndarray:
        return self.model.predict(obs, deterministic=True)[0]


def pendulum_her_lab(seed: int, max_steps: int) -> dict[str, Any]:
    from benchmarks.pendulum_ddpg import first_crossing
    from her_lab.config import ddpg_preset
    from her_lab.train_ddpg import train_ddpg

    cfg = ddpg_preset("fast").replace(total_steps=max_steps, eval_every=1000, eval_episodes=10)
    t0 = time.perf_counter()
    run = train_ddpg("Pendulum-v1", cfg, seed=seed, progress=False)
    steps, wall = first_crossing(run.metrics, THRESHOLD)
    return {"steps_to_-200": steps, "seconds_to_-200": wall, "total_seconds": time.perf_counter() - t0}


def pendulum_sb3(seed: int, max_steps: int) -> dict[str, Any]:
    import gymnasium as gym
    import torch
    from stable_baselines3 import DDPG
    from stable_baselines3.common.callbacks import BaseCallback
    from stable_baselines3.common.noise import NormalActionNoise

    from her_lab.evaluate import evaluate_ddpg
    from her_lab.train_ddpg import EVAL_SEED_OFFSET

    torch.set_num_threads(1)  # what her_lab's DDPG presets use (small nets)
    eval_env = gym.make("Pendulum-v1")
    found: dict[str, Any] = {"steps_to_-200": None, "seconds_to_-200": None}
    t0 = time.perf_counter()

    class EvalEvery1000(BaseCallback):
        def _on_step(self) -> bool:
            if self.num_timesteps % 1000:
                return True
            ret = evaluate_ddpg(_SB3Actor(self.model), eval_env, 10, EVAL_SEED_OFFSET + seed)["mean_return"]
            if ret >= THRESHOLD:
                found.update({"steps_to_-200": self.num_timesteps, "seconds_to_-200": time.perf_counter() - t0})
                return False
            return True

    model = DDPG("MlpPolicy", "Pendulum-v1", action_noise=NormalActionNoise(np.zeros(1), 0.1 * np.ones(1)),
                 seed=seed, device="cpu", verbose=0)
    model.learn(total_timesteps=max_steps, callback=EvalEvery1000())
    return {**found, "total_seconds": time.perf_counter() - t0}


def cmd_pendulum(args: argparse.Namespace) -> dict[str, Any]:
    rows = []
    for seed in args.seeds:
        for impl in ("her_lab", "sb3") if seed % 2 == 0 else ("sb3", "her_lab"):
            row = _child("_pendulum_one", "--impl", impl, "--seed", str(seed), "--max-steps", str(args.max_steps))
            rows.append({"impl": impl, "seed": seed, **row})
            print(json.dumps(rows[-1]), flush=True)
    summary = {}
    for impl in ("her_lab", "sb3"):
        mine = [r for r in rows if r["impl"] == impl]
        hit = [r for r in mine if r["steps_to_-200"] is not None]
        summary[impl] = {"reached": f"{len(hit)}/{len(mine)}",
                         "steps_to_-200": spread([r["steps_to_-200"] for r in hit]) if hit else None,
                         "seconds_to_-200": spread([r["seconds_to_-200"] for r in hit]) if hit else None}
    return {"max_steps": args.max_steps, "runs": rows, "summary": summary}


# ---------------------------------------------------------------------------- push
def push_sb3(seed: int, minutes: float, log: Path) -> dict[str, Any]:
    """SAC + HER with rl-zoo's FetchPush settings, tested every 8,000 steps until 0.9 or the cap."""
    import torch
    from stable_baselines3 import SAC, HerReplayBuffer
    from stable_baselines3.common.callbacks import BaseCallback
    from stable_baselines3.common.vec_env import DummyVecEnv

    torch.set_num_threads(2)
    test_env = preset_env(ENV_ID)
    rows: list[dict[str, Any]] = []
    t0 = time.perf_counter()

    def test_success(model: Any) -> float:
        wins = []
        for i in range(20):
            obs, _ = test_env.reset(seed=10_000 + seed * 1000 + len(rows) * 20 + i)
            for _ in range(50):
                obs, _, _, _, info = test_env.step(model.predict(obs, deterministic=True)[0])
            wins.append(float(info["is_success"]))
        return float(np.mean(wins))

    class TestEvery8000(BaseCallback):
        def _on_step(self) -> bool:
            over = time.perf_counter() - t0 > minutes * 60
            if self.num_timesteps % 8000 and not over:
                return True
            rows.append({"env_steps": self.num_timesteps, "wall_time": round(time.perf_counter() - t0, 1),
                         "test_success": test_success(self.model)})
            with open(log, "a") as f:
                f.write(json.dumps(rows[-1]) + "\n")
            return rows[-1]["test_success"] < 0.9 and not over

    model = SAC("MultiInputPolicy", DummyVecEnv([partial(_sb3_env, ENV_ID)]), learning_rate=1e-3,
                buffer_size=1_000_000, batch_size=2048, gamma=0.95, tau=0.05, learning_starts=1000,
                replay_buffer_class=HerReplayBuffer,
                replay_buffer_kwargs={"n_sampled_goal": 4, "goal_selection_strategy": "future"},
                policy_kwargs={"net_arch": [512, 512, 512]}, seed=seed, device="cpu", verbose=0)
    model.learn(total_timesteps=10_000_000, callback=TestEvery8000())
    return {"impl": "sb3 SAC+HER (rl-zoo FetchPush settings)", "seed": seed, "cap_minutes": minutes, "tests": rows}


def cmd_push(args: argparse.Namespace) -> dict[str, Any]:
    if args.impl == "her_lab":
        raise SystemExit("for her_lab run: her-lab train FetchPush-v4 --seed S (its metrics.csv has the same columns)")
    log = args.out.with_suffix(".jsonl")
    log.unlink(missing_ok=True)
    return push_sb3(args.seed, args.minutes, log)


# ---------------------------------------------------------------------------- pickandplace
PNP = "FetchPickAndPlace-v4"
RL_ZOO_PNP = {"buffer_size": 1_000_000, "batch_size": 2048, "gamma": 0.95, "learning_rate": 1e-3, "tau": 0.05,
              "replay_buffer_kwargs": {"n_sampled_goal": 4, "goal_selection_strategy": "future"},
              "policy_kwargs": {"net_arch": [512, 512, 512], "n_critics": 2}}
"""rl-baselines3-zoo's hyperparams/tqc.yml, FetchPickAndPlace-v1 (= its her-defaults, commit 22e3ff2), as
TQC's keyword arguments; the rest are TQC's defaults: learning_starts 100, one gradient step per env step."""


def sb3_goal_policy(model: Any) -> Any:
    """An SB3 goal-env model as the ``policy(o, g)`` her_lab's test episodes call: on the Fetch
    tasks with an object, the achieved goal is the object's position, ``o[:, 3:6]``."""

    def policy(o: np.ndarray, g: np.ndarray) -> np.ndarray:
        obs = {"observation": o, "achieved_goal": o[:, 3:6], "desired_goal": g}
        return model.predict(obs, deterministic=True)[0]

    return policy


def sb3_settings(model: Any) -> dict[str, Any]:
    """What the SB3 model was built with, read back from the model itself."""
    return {"algo": type(model).__name__, "batch_size": model.batch_size, "buffer_size": model.buffer_size,
            "gamma": model.gamma, "learning_rate": model.learning_rate, "tau": model.tau,
            "learning_starts": model.learning_starts,
            "train_freq": [model.train_freq.frequency, model.train_freq.unit.value],
            "gradient_steps": model.gradient_steps,
            "net_arch": model.policy_kwargs.get("net_arch"), "n_critics": model.policy_kwargs.get("n_critics"),
            **{k: model.replay_buffer_kwargs[k] for k in ("n_sampled_goal", "goal_selection_strategy")}}


def pickandplace_sb3(algo: str, seed: int, max_steps: int, minutes: float) -> dict[str, Any]:
    """rl-zoo's TQC (or DDPG with its buffer and settings, one critic) on PickAndPlace until
    ``max_steps`` env steps or ``minutes``; the final agent scored on the 100 test goals."""
    import torch
    from stable_baselines3 import DDPG, HerReplayBuffer
    from stable_baselines3.common.callbacks import BaseCallback
    from stable_baselines3.common.noise import NormalActionNoise
    from stable_baselines3.common.vec_env import DummyVecEnv

    from her_lab.evaluate import goal_scores, policy_test_episodes

    torch.set_num_threads(2)
    env = DummyVecEnv([partial(_sb3_env, PNP)])  # her_lab's env, fetch_lookups on (the same physics, faster)
    settings = {**copy.deepcopy(RL_ZOO_PNP), "replay_buffer_class": HerReplayBuffer, "seed": seed, "device": "cpu",
                "verbose": 0}  # a copy: SB3 keeps (and may add to) the dicts it is given
    if algo == "tqc":
        from sb3_contrib import TQC

        model = TQC("MultiInputPolicy", env, **settings)
    else:  # DDPG has one critic; SB3's documented DDPG example adds Gaussian noise of 0.1 (its defaults have none)
        del settings["policy_kwargs"]["n_critics"]
        model = DDPG("MultiInputPolicy", env, action_noise=NormalActionNoise(np.zeros(4), 0.1 * np.ones(4)),
                     **settings)
    clock: dict[str, float] = {"start": time.perf_counter()}

    class LearningClockAndCap(BaseCallback):
        """Notes when the updates start (after ``learning_starts`` random steps); stops at the cap."""

        def _on_step(self) -> bool:
            if self.num_timesteps == model.learning_starts:
                clock["learning_from"] = time.perf_counter()
            return time.perf_counter() - clock["start"] < minutes * 60

    model.learn(total_timesteps=max_steps, callback=LearningClockAndCap())
    end = time.perf_counter()
    wall = end - clock["start"]
    steps = int(model.num_timesteps)
    per_s = hours = None
    if "learning_from" in clock and steps > model.learning_starts:
        per_s = (steps - model.learning_starts) / (end - clock["learning_from"])
        hours = round((wall + (max_steps - steps) / per_s) / 3600, 1)
        per_s = round(per_s, 2)
    scores = goal_scores(PNP, policy_test_episodes(PNP, sb3_goal_policy(model), episodes=100, seed=0, n_envs=1))
    return {"algo": algo, "seed": seed, "settings": sb3_settings(model), "env_steps": steps,
            "wall_seconds": round(wall, 1), "env_steps_per_s_learning": per_s, "hours_for_budget": hours,
            "final_success": scores["success_rate"], "test_episodes": scores["episodes"],
            "final_scores": scores}


def cmd_pickandplace(args: argparse.Namespace) -> dict[str, Any]:
    rows = []
    for seed in args.seeds:
        for algo in args.algos:
            rows.append(_child("_pickandplace_one", "--algo", algo, "--seed", str(seed), "--max-steps",
                               str(args.max_steps), "--minutes", str(args.minutes)))
            print(json.dumps(rows[-1]), flush=True)
    versions = {name: importlib.metadata.version(name) for name in ("stable-baselines3", "sb3-contrib")}
    return {"env_id": PNP, "max_steps": args.max_steps, "cap_minutes": args.minutes, "versions": versions,
            "runs": rows}


# ---------------------------------------------------------------------------- command line
def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True)
    tp = sub.add_parser("throughput")
    tp.add_argument("--repeats", type=int, default=3)
    tp.add_argument("--cycles", type=int, default=20, help="measured cycles (200 env steps, 40 updates each)")
    tp.add_argument("--warmup", type=int, default=2)
    tp.add_argument("--variants", action="store_true",
                    help="also time her_lab with bf16 matmuls and SB3 with 4 env processes")
    pe = sub.add_parser("pendulum")
    pe.add_argument("--seeds", nargs="+", type=int, default=[0, 1, 2])
    pe.add_argument("--max-steps", type=int, default=20_000)
    pu = sub.add_parser("push")
    pu.add_argument("--impl", choices=("her_lab", "sb3"), default="sb3")
    pu.add_argument("--seed", type=int, default=0)
    pu.add_argument("--minutes", type=float, default=30.0)
    pp = sub.add_parser("pickandplace")
    pp.add_argument("--algos", nargs="+", choices=("tqc", "ddpg"), default=["tqc", "ddpg"])
    pp.add_argument("--seeds", nargs="+", type=int, default=[0])
    pp.add_argument("--max-steps", type=int, default=352_000, help="env-step budget (her_lab's preset: 44 epochs)")
    pp.add_argument("--minutes", type=float, default=10.0, help="wall-clock cap of each run")
    for p in (tp, pe, pu, pp):
        p.add_argument("--out", type=Path, default=None, help="JSON result (default benchmarks/results/sb3_CMD.json)")
    one = sub.add_parser("_throughput_one")
    one.add_argument("--impl", choices=tuple(THROUGHPUT_IMPLS))
    one.add_argument("--cycles", type=int)
    one.add_argument("--warmup", type=int)
    one.add_argument("--seed", type=int)
    pone = sub.add_parser("_pendulum_one")
    pone.add_argument("--impl", choices=("her_lab", "sb3"))
    pone.add_argument("--seed", type=int)
    pone.add_argument("--max-steps", type=int)
    ppone = sub.add_parser("_pickandplace_one")
    ppone.add_argument("--algo", choices=("tqc", "ddpg"))
    ppone.add_argument("--seed", type=int)
    ppone.add_argument("--max-steps", type=int)
    ppone.add_argument("--minutes", type=float)
    args = parser.parse_args(argv)

    if args.command == "_throughput_one":
        print(json.dumps(THROUGHPUT_IMPLS[args.impl](args.cycles, args.warmup, args.seed)))
        return 0
    if args.command == "_pickandplace_one":
        print(json.dumps(pickandplace_sb3(args.algo, args.seed, args.max_steps, args.minutes)))
        return 0
    if args.command == "_pendulum_one":
        fn = pendulum_her_lab if args.impl == "her_lab" else pendulum_sb3
        print(json.dumps(fn(args.seed, args.max_steps)))
        return 0
    needed = ["stable_baselines3", *(["sb3_contrib"] if args.command == "pickandplace" else [])]
    missing = [name for name in needed if importlib.util.find_spec(name) is None]
    if missing:
        print(f"{' and '.join(missing)} missing: pip install -e '.[bench]'", file=sys.stderr)
        return 2
    args.out = args.out or HERE / "results" / f"sb3_{args.command}.json"
    result = {"throughput": cmd_throughput, "pendulum": cmd_pendulum, "push": cmd_push,
              "pickandplace": cmd_pickandplace}[args.command](args)
    write_result(result, args.out)
    return 0


if __name__ == "__main__":
    sys.exit(main())

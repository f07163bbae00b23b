"""A/B of env stepping against an earlier commit, interleaved in one run.

``--module env_pool`` (the default) compares ``GoalEnvPool`` with its version at
``--before``; ``--module envs`` compares the envs that ``her_lab.envs.make_env`` builds
(the same pool steps both). The machine's speed drifts by tens of percent within
minutes, so two separate throughput.py runs cannot compare two versions; this alternates
them, repeat after repeat, with the same random actions, and reports the median of the
per-pair ratios. ``--workers 1`` steps every env in this process.

    python -m benchmarks.env_pool_ab --before dd86348 --repeats 8
    python -m benchmarks.env_pool_ab --module envs --before 368c25b --workers 1 2 --envs-per-worker 1 8
"""

from __future__ import annotations

import argparse
import importlib.util
import os
import subprocess
import sys
import tempfile
from pathlib import Path
from typing import Any

os.environ.setdefault("MUJOCO_GL", "egl")

import torch  # noqa: E402

from benchmarks.common import preset_env, spread, vector_env_steps_per_second, whole_episodes, write_result  # noqa: E402
from her_lab.env_pool import GoalEnvPool  # noqa: E402
from her_lab.envs import make_env  # noqa: E402

ENV_ID = "FetchPush-v4"
ROOT = Path(__file__).resolve().parents[1]


def module_at(revision: str, name: str) -> Any:
    """her_lab/``name``.py as it was at ``revision`` (a git commit), imported on its own."""
    source = subprocess.run(["git", "show", f"{revision}:her_lab/{name}.py"], cwd=ROOT, check=True,
                            capture_output=True, text=True).stdout
    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / f"{name}_before.py"
        path.write_text(source)
        spec = importlib.util.spec_from_file_location(f"{name}_before", path)
        module = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(module)
    return module


def steps_per_second(pool_cls: Any, env_fn: Any, workers: int, envs_per_worker: int, vector_steps: int) -> float:
    envs = pool_cls([lambda: env_fn(ENV_ID)] * (workers * envs_per_worker), workers)
    return vector_env_steps_per_second(envs, vector_steps)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--before", required=True, help="git commit to compare against")
    parser.add_argument("--module", choices=("env_pool", "envs"), default="env_pool",
                        help="what to take from --before: the pool, or make_env's envs")
    parser.add_argument("--repeats", type=int, default=8)
    parser.add_argument("--env-steps", type=int, default=2000, help="env steps per measurement (whole episodes)")
    parser.add_argument("--workers", type=int, nargs="+", default=[2])
    parser.add_argument("--envs-per-worker", type=int, nargs="+", default=[1, 2, 8])
    parser.add_argument("--out", type=Path, default=Path("benchmarks/results/env_pool_ab.json"))
    args = parser.parse_args(argv)
    torch.set_num_threads(1)  # as while collecting (goal_agent.one_torch_thread)
    old = module_at(args.before, args.module)
    if args.module == "env_pool":  # the pools step the envs the tuned presets step
        versions = {"before": (old.GoalEnvPool, preset_env), "now": (GoalEnvPool, preset_env)}
    else:
        versions = {"before": (GoalEnvPool, old.make_env), "now": (GoalEnvPool, make_env)}
    layouts: dict[str, Any] = {}
    for w in args.workers:
        for m in args.envs_per_worker:
            vector_steps = whole_episodes(args.env_steps, w * m)
            rates: dict[str, list[float]] = {name: [] for name in versions}
            for _ in range(args.repeats):
                for name, (pool_cls, env_fn) in versions.items():
                    rates[name].append(steps_per_second(pool_cls, env_fn, w, m, vector_steps))
            ratios = [now / before for now, before in zip(rates["now"], rates["before"], strict=True)]
            layouts[f"{w}x{m}"] = {**{name: spread(r) for name, r in rates.items()}, "now_over_before": spread(ratios)}
            print(f"{w}x{m}: now / before = {spread(ratios)['median']:.2f}", flush=True)
    write_result({"env_id": ENV_ID, "before": args.before, "module": args.module, "env_steps_per_s": layouts},
                 args.out)
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""A/B of ``GoalEnvPool`` against its version at an earlier commit, interleaved in one run.

The machine's speed drifts by tens of percent within minutes, so two separate
throughput.py runs cannot compare two versions of the pool; this alternates them, repeat
after repeat, with the same random actions, and reports the median of the per-pair ratios.

    python benchmarks/env_pool_ab.py --before dd86348 --repeats 8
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
from common import spread, vector_env_steps_per_second, write_result  # noqa: E402

from her_lab.env_pool import GoalEnvPool  # noqa: E402
from her_lab.envs import make_env  # noqa: E402

ENV_ID = "FetchPush-v4"
ROOT = Path(__file__).resolve().parents[1]


def pool_at(revision: str) -> Any:
    """``GoalEnvPool`` as her_lab/env_pool.py was at ``revision`` (a git commit)."""
    source = subprocess.run(["git", "show", f"{revision}:her_lab/env_pool.py"], cwd=ROOT, check=True,
                            capture_output=True, text=True).stdout
    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / "env_pool_before.py"
        path.write_text(source)
        spec = importlib.util.spec_from_file_location("env_pool_before", path)
        module = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(module)
    return module.GoalEnvPool


def steps_per_second(pool_cls: Any, workers: int, envs_per_worker: int, vector_steps: int) -> float:
    envs = pool_cls([lambda: make_env(ENV_ID)] * (workers * envs_per_worker), workers)
    return vector_env_steps_per_second(envs, vector_steps)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--before", required=True, help="git commit of the pool to compare against")
    parser.add_argument("--repeats", type=int, default=8)
    parser.add_argument("--env-steps", type=int, default=2000, help="env steps per measurement (whole episodes)")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--envs-per-worker", type=int, nargs="+", default=[1, 2, 8])
    parser.add_argument("--out", type=Path, default=Path("benchmarks/results/env_pool_ab.json"))
    args = parser.parse_args(argv)
    torch.set_num_threads(1)  # as while collecting (goal_agent.one_torch_thread)
    pools = {"before": pool_at(args.before), "now": GoalEnvPool}
    layouts: dict[str, Any] = {}
    for m in args.envs_per_worker:
        vector_steps = 50 * max(1, round(args.env_steps / (50 * args.workers * m)))
        rates: dict[str, list[float]] = {name: [] for name in pools}
        for _ in range(args.repeats):
            for name, pool_cls in pools.items():
                rates[name].append(steps_per_second(pool_cls, args.workers, m, vector_steps))
        ratios = [now / before for now, before in zip(rates["now"], rates["before"], strict=True)]
        layouts[f"{args.workers}x{m}"] = {**{name: spread(r) for name, r in rates.items()}, "now_over_before": spread(ratios)}
        print(f"{args.workers}x{m}: now / before = {spread(ratios)['median']:.2f}", flush=True)
    write_result({"env_id": ENV_ID, "before": args.before, "env_steps_per_s": layouts}, args.out)
    return 0


if __name__ == "__main__":
    sys.exit(main())

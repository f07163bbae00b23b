"""A/B of ``HERConfig.fetch_lookups``: Fetch env steps/s with and without, interleaved in one run.

Both sides step ``GoalEnvPool``s of the same layout with the same random actions; only the
env differs: ``make_env``'s stock env, or the same env with ``use_fetch_lookups`` (the same
episodes, the helpers' name lookups done once). The machine's speed drifts within
minutes, so the two alternate, repeat after repeat, and the result is the median of the
per-pair ratios. ``--workers 1`` steps every env in this process.

    python -m benchmarks.fetch_lookups_ab --repeats 8 --out benchmarks/results/fetch_lookups_ab.json
"""

from __future__ import annotations

import argparse
import os
from pathlib import Path
from typing import Any

os.environ.setdefault("MUJOCO_GL", "egl")

import torch  # noqa: E402

from benchmarks.common import preset_env, spread, vector_env_steps_per_second, whole_episodes, write_result  # noqa: E402
from her_lab.env_pool import GoalEnvPool  # noqa: E402
from her_lab.envs import make_env  # noqa: E402

VARIANTS = {"with": preset_env, "without": make_env}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--env", default="FetchPush-v4")
    parser.add_argument("--repeats", type=int, default=8)
    parser.add_argument("--env-steps", type=int, default=2000, help="env steps per measurement (whole episodes)")
    parser.add_argument("--workers", type=int, nargs="+", default=[1])
    parser.add_argument("--envs-per-worker", type=int, nargs="+", default=[1, 8])
    parser.add_argument("--out", type=Path, default=Path("benchmarks/results/fetch_lookups_ab.json"))
    args = parser.parse_args(argv)
    torch.set_num_threads(1)  # as while collecting (goal_agent.one_torch_thread)
    result: dict[str, Any] = {"env_id": args.env, "repeats": args.repeats, "env_steps": args.env_steps}
    for w in args.workers:
        for m in args.envs_per_worker:
            vector_steps = whole_episodes(args.env_steps, w * m)
            rates: dict[str, list[float]] = {name: [] for name in VARIANTS}
            for _ in range(args.repeats):
                for name, env_fn in VARIANTS.items():
                    pool = GoalEnvPool([lambda env_fn=env_fn: env_fn(args.env)] * (w * m), w)
                    rates[name].append(vector_env_steps_per_second(pool, vector_steps))
            ratios = [a / b for a, b in zip(rates["with"], rates["without"], strict=True)]
            result[f"{w}x{m}"] = {**{name: spread(r) for name, r in rates.items()}, "with_over_without": spread(ratios)}
            print(f"{w}x{m}: with / without = {spread(ratios)['median']:.2f}", flush=True)
    write_result(result, args.out)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

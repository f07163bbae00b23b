"""What final agents do on the same test goals: saturated actions, whether the gripper's path
depends on the goal, how often the object moves, and, for a task with an object, success on
the goals in the air and on the table apart (her_lab.diagnostics.policy_report).

    python -m benchmarks.final_actions assets/ablations/FetchPickAndPlace-v4/report*-seed*/checkpoint.pt \
        assets/checkpoints/FetchPickAndPlace-v4.pt --out assets/ablations/FetchPickAndPlace-v4/final_actions.json

Each checkpoint's deterministic policy is recorded on ``--episodes`` episodes of eval seed
``--seed`` (the same starts and goals for every checkpoint). ``--update`` keeps the agents
already in ``--out`` (recorded on the same episodes) and adds or replaces the ones given, so
a run trained later joins the table without the weights of the earlier ones (ablation runs
keep no weights in the repository).
"""

from __future__ import annotations

import argparse
import json
import os
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")

from her_lab.diagnostics import policy_report  # noqa: E402
from her_lab.envs import make_env, object_rest_height  # noqa: E402
from her_lab.record import record_episodes  # noqa: E402


def air_goals_rest_height(env_id: str) -> float | None:
    """The object's height at rest on the table in ``env_id`` if the task sets goals in the air
    (PickAndPlace), else None (Reach has no object, Push's goals are all on the table)."""
    env = make_env(env_id)
    try:
        return object_rest_height(env) if getattr(env.unwrapped, "target_in_the_air", False) else None
    finally:
        env.close()


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("checkpoints", nargs="+", type=Path)
    parser.add_argument("--episodes", type=int, default=20)
    parser.add_argument("--seed", type=int, default=100)
    parser.add_argument("--out", type=Path, required=True, help="a .json file")
    parser.add_argument("--update", action="store_true",
                        help="keep the agents already in --out (as recorded then: files from before the goal-height "
                             "split keep rows without it)")
    args = parser.parse_args(argv)
    reports = {}
    if args.update and args.out.exists():
        earlier = json.loads(args.out.read_text())
        if (earlier["episodes"], earlier["seed"]) != (args.episodes, args.seed):
            parser.error(f"{args.out} was recorded on {earlier['episodes']} episodes of seed {earlier['seed']}; "
                         f"give --episodes {earlier['episodes']} --seed {earlier['seed']} or another --out")
        reports = earlier["runs"]
    rest_heights: dict[str, float | None] = {}
    for path in args.checkpoints:
        name = path.parent.name if path.name == "checkpoint.pt" else path.stem
        recording = record_episodes(path, episodes=args.episodes, seed=args.seed)
        if recording.env_id not in rest_heights:
            rest_heights[recording.env_id] = air_goals_rest_height(recording.env_id)
        reports[name] = r = policy_report(recording, rest_height=rest_heights[recording.env_id])
        by_height = ""
        if "air_goals" in r:
            fmt = lambda x: "-" if x is None else f"{x:.2f}"  # noqa: E731
            by_height = (f" ({fmt(r['success_air'])} on the {r['air_goals']} goals in the air, "
                         f"{fmt(r['success_table'])} on the {r['episodes'] - r['air_goals']} others)")
        print(f"{name:>28}: saturated {r['saturated_share']:.2f}, gripper end spread {r['goal_spread_m']:.3f} m, "
              f"object moved in {r['object_moved']}/{r['episodes']}, success {r['success_rate']:.2f}{by_height}")
    args.out.write_text(json.dumps({"episodes": args.episodes, "seed": args.seed, "runs": reports}, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

"""What final agents do on the same test goals: saturated actions, whether the gripper's path
depends on the goal, how often the object moves (her_lab.diagnostics.policy_report).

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
from her_lab.record import record_episodes  # noqa: E402


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("checkpoints", nargs="+", type=Path)
    parser.add_argument("--episodes", type=int, default=20)
    parser.add_argument("--seed", type=int, default=100)
    parser.add_argument("--out", type=Path, required=True, help="a .json file")
    parser.add_argument("--update", action="store_true", help="keep the agents already in --out")
    args = parser.parse_args(argv)
    reports = {}
    if args.update and args.out.exists():
        earlier = json.loads(args.out.read_text())
        if (earlier["episodes"], earlier["seed"]) != (args.episodes, args.seed):
            parser.error(f"{args.out} was recorded on {earlier['episodes']} episodes of seed {earlier['seed']}; "
                         f"give --episodes {earlier['episodes']} --seed {earlier['seed']} or another --out")
        reports = earlier["runs"]
    for path in args.checkpoints:
        name = path.parent.name if path.name == "checkpoint.pt" else path.stem
        reports[name] = policy_report(record_episodes(path, episodes=args.episodes, seed=args.seed))
        r = reports[name]
        print(f"{name:>28}: saturated {r['saturated_share']:.2f}, gripper end spread {r['goal_spread_m']:.3f} m, "
              f"object moved in {r['object_moved']}/{r['episodes']}, success {r['success_rate']:.2f}")
    args.out.write_text(json.dumps({"episodes": args.episodes, "seed": args.seed, "runs": reports}, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

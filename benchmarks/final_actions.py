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

``--test-goals`` plays the final evaluation's episodes again instead (``experiment.evaluate_final``:
one env, eval seed 0, 100 episodes unless ``--episodes`` says otherwise) and reports only the
success on them, split by goal height, so the split is on the goals of the sweep's table; a run
whose final_eval.json scores these episodes differently is reported, not hidden.
``do-nothing:FetchPickAndPlace-v4`` in place of a checkpoint adds the zero action's row.
"""

from __future__ import annotations

import argparse
import json
import os
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")

from benchmarks.common import with_provenance  # noqa: E402
from her_lab import runs as run_files  # noqa: E402
from her_lab.diagnostics import policy_report  # noqa: E402
from her_lab.envs import air_goal_rest_height  # noqa: E402
from her_lab.evaluate import evaluate_checkpoint, goal_height_split, goal_scores, zero_action_test_episodes  # noqa: E402
from her_lab.record import record_episodes  # noqa: E402
from her_lab.runs import FINAL_EVAL  # noqa: E402

DO_NOTHING = "do-nothing:"
"""With --test-goals, a "checkpoint" named do-nothing:ENV_ID scores the zero action instead."""


def on_test_goals(checkpoint: Path | str, episodes: int) -> dict:
    """Success on the final evaluation's episodes (``evaluate.evaluate_checkpoint`` in one env,
    eval seed 0, as ``experiment.evaluate_final`` plays them), split by goal height where the task
    sets goals in the air; ``final_eval`` is the run's cached score of them.
    ``checkpoint`` "do-nothing:ENV_ID" scores the zero action on the same episodes."""
    if str(checkpoint).startswith(DO_NOTHING):
        env_id = str(checkpoint)[len(DO_NOTHING):]
        scores, cached = goal_scores(env_id, zero_action_test_episodes(env_id, episodes, seed=0)), None
    else:
        ckpt = run_files.load_checkpoint(checkpoint)
        if ckpt["algo"] != "her":  # (refused before its episodes are played)
            raise ValueError(f"{checkpoint} is a DDPG agent of {ckpt['env_id']}: --test-goals scores goal agents")
        scores = evaluate_checkpoint(ckpt, episodes, seed=0, workers=1)
        cached = Path(checkpoint).parent / FINAL_EVAL
    report = {"episodes": scores["episodes"], "success_rate": scores["success_rate"], **goal_height_split(scores)}
    if cached is not None and cached.exists() and json.loads(cached.read_text())["episodes"] == episodes:
        report["final_eval"] = json.loads(cached.read_text())["success_rate"]
    return report


def by_goal_height(report: dict) -> str:
    """The split as words, e.g. ' (0.30 on the 60 goals in the air, 0.97 on the 40 others)'; '' without it."""
    if "air_goals" not in report:
        return ""
    fmt = lambda x: "-" if x is None else f"{x:.2f}"  # noqa: E731
    return (f" ({fmt(report['success_air'])} on the {report['air_goals']} goals in the air, "
            f"{fmt(report['success_table'])} on the {report['episodes'] - report['air_goals']} others)")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("checkpoints", nargs="+", type=Path,
                        help="checkpoint files; with --test-goals also do-nothing:ENV_ID, the zero action")
    parser.add_argument("--episodes", type=int, default=None, help="20 recorded; 100 with --test-goals")
    parser.add_argument("--seed", type=int, default=None, help="the recording's eval seed (100); not with --test-goals")
    parser.add_argument("--test-goals", action="store_true",
                        help="success on the final evaluation's episodes (eval seed 0), by goal height")
    parser.add_argument("--out", type=Path, required=True, help="a .json file")
    parser.add_argument("--update", action="store_true",
                        help="keep the agents already in --out (as recorded then: files from before the goal-height "
                             "split keep rows without it)")
    args = parser.parse_args(argv)
    if args.test_goals and args.seed not in (None, 0):
        parser.error("--test-goals plays the final evaluation's episodes, eval seed 0: leave --seed out")
    args.episodes = args.episodes or (100 if args.test_goals else 20)
    args.seed = 0 if args.test_goals else (100 if args.seed is None else args.seed)
    reports = {}
    if args.update and args.out.exists():
        earlier = json.loads(args.out.read_text())
        if ("goals" in earlier) != args.test_goals:
            kind, fix = (("the final evaluation's episodes", "give --test-goals") if "goals" in earlier else
                         ("recorded episodes", "leave out --test-goals"))
            parser.error(f"{args.out} holds {kind}; {fix} or another --out")
        if (earlier["episodes"], earlier["seed"]) != (args.episodes, args.seed):
            parser.error(f"{args.out} was recorded on {earlier['episodes']} episodes of seed {earlier['seed']}; "
                         f"give --episodes {earlier['episodes']} --seed {earlier['seed']} or another --out")
        reports = earlier["runs"]
    for path in args.checkpoints:
        name = path.parent.name if path.name == "checkpoint.pt" else path.stem
        if str(path).startswith(DO_NOTHING) and not args.test_goals:
            parser.error(f"{path}: the zero action is scored only with --test-goals")
        if args.test_goals:
            name = "do-nothing" if str(path).startswith(DO_NOTHING) else name
            try:
                reports[name] = r = on_test_goals(path, args.episodes)
            except ValueError as err:  # (before --out is written)
                parser.error(str(err))
            check = ""
            if "final_eval" in r:
                check = (", as in final_eval.json" if r["final_eval"] == r["success_rate"] else
                         f", NOT final_eval.json's {r['final_eval']:.2f}: another code or library version?")
            print(f"{name:>28}: success {r['success_rate']:.2f}{by_goal_height(r)}{check}")
            continue
        recording = record_episodes(path, episodes=args.episodes, seed=args.seed)
        reports[name] = r = policy_report(recording, rest_height=air_goal_rest_height(recording.env_id))
        print(f"{name:>28}: saturated {r['saturated_share']:.2f}, gripper end spread {r['goal_spread_m']:.3f} m, "
              f"object moved in {r['object_moved']}/{r['episodes']}, success {r['success_rate']:.2f}{by_goal_height(r)}")
    goals = {"goals": "the final evaluation's"} if args.test_goals else {}
    args.out.write_text(json.dumps(with_provenance({"episodes": args.episodes, "seed": args.seed, **goals, "runs": reports}),
                                   indent=1) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

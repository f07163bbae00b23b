"""The floor of a training epoch: where its wall-clock goes, and what that allows.

One invocation trains the task's preset for ``--epochs`` epochs (the first warms up) with
timers around the loop's parts, and times each later epoch (from the end of one epoch's test
episodes to the end of the next one's; medians over those epochs):

* collection: the training episodes (physics on the workers, the policy, the pipes);
* relabelling: ``sample_her_batch`` (each update's minibatch and the normaliser's batch);
* learning: ``GoalAgent.learn`` (the DDPG updates); targets; normaliser updates;
* evaluation: the test episodes; the rest: metrics, checkpoint, resume state, curve.

It then measures what those parts cannot go below on this machine: the physics of the
epoch's env steps (``mj_step`` alone, one env in this process, shared among the preset's
worker processes), and the updates' float32 matmuls at their own shapes run alone, plus an
update's fixed cost (an update at batch 8). From the epoch and the shipped runs' env steps
to a 3-epoch mean test success of 0.9 (``--summary``), the minutes to 0.9 that today's epoch
and the floor give, and what a 10-minute run would need.

``--variants NAME ...`` (rows of ``her_lab.experiment.VARIANTS``) then trains each variant the
same way, right after the preset in the same invocation, and gives its epoch's seconds and
split and their ratio to the preset's: what a recipe change costs per env step.

    python -m benchmarks.epoch_floor --out benchmarks/results/epoch_floor.json
    python -m benchmarks.epoch_floor --variants targets-every-2-batch-1024 --out OUT.json
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

os.environ.setdefault("MUJOCO_GL", "egl")

import torch  # noqa: E402

from benchmarks.common import write_result  # noqa: E402
from benchmarks.throughput import (  # noqa: E402
    matmul_seconds_at_shapes,
    physics_floor_seconds_per_step,
    update_matmul_shapes,
    updates_per_second,
)
from her_lab import train_her as loop  # noqa: E402
from her_lab.experiment import VARIANTS  # noqa: E402
from her_lab.experiment.variants import field_text  # noqa: E402
from her_lab.goal_agent import GoalAgent  # noqa: E402

PARTS = ("collection", "relabelling", "learning", "targets", "normaliser", "evaluation")


class Stopwatch:
    """(start, seconds) of every call of the functions it wraps, by part."""

    def __init__(self) -> None:
        self.calls: dict[str, list[tuple[float, float]]] = {part: [] for part in PARTS}

    def wrap(self, part: str, fn: Callable[..., Any]) -> Callable[..., Any]:
        def timed(*args: Any, **kwargs: Any) -> Any:
            t0 = time.perf_counter()
            try:
                return fn(*args, **kwargs)
            finally:
                self.calls[part].append((t0, time.perf_counter() - t0))
        return timed

    def epoch_split(self, epoch: int) -> dict[str, float]:
        """Seconds per part in the window from the end of test ``epoch - 1`` to the end of test
        ``epoch`` (1-based; ``epoch`` >= 2), with the window's total and the rest."""
        ends = [t0 + s for t0, s in self.calls["evaluation"]]
        a, b = ends[epoch - 2], ends[epoch - 1]
        split = {part: sum(s for t0, s in calls if a <= t0 < b) for part, calls in self.calls.items()}
        split["rest"] = (b - a) - sum(split.values())
        split["total"] = b - a
        return split


def timed_epochs(env_id: str, epochs: int, seed: int, variant: str = "default") -> tuple[list[dict[str, float]], Any]:
    """Train ``env_id``'s preset with ``variant``'s changes for ``epochs`` epochs in a
    temporary run directory, timing the parts; returns the split of each epoch after the
    first, and the config."""
    cfg = VARIANTS[variant].config(env_id, {"epochs": epochs})
    watch = Stopwatch()
    patched = {(loop, "collect_goal_episodes"): "collection", (loop, "sample_her_batch"): "relabelling",
               (loop, "evaluate_goal_policy"): "evaluation", (GoalAgent, "learn"): "learning",
               (GoalAgent, "update_targets"): "targets", (GoalAgent, "update_normalizers"): "normaliser"}
    originals = {key: getattr(*key) for key in patched}
    try:
        for (owner, name), part in patched.items():
            setattr(owner, name, watch.wrap(part, originals[owner, name]))
        with tempfile.TemporaryDirectory() as run_dir:
            loop.train_her(env_id, cfg, seed=seed, run_dir=Path(run_dir), progress=False)
    finally:
        for (owner, name), fn in originals.items():
            setattr(owner, name, fn)
    return [watch.epoch_split(epoch) for epoch in range(2, epochs + 1)], cfg


def floor_seconds(env_id: str, cfg: Any, physics_steps: int, repeats: int) -> dict[str, float]:
    """Per epoch: physics alone (on ``cfg.workers`` processes), the updates' matmuls alone and
    their fixed cost, medians of ``repeats``."""
    from her_lab.agents import agent_for_env

    dims = agent_for_env(cfg, env_id)[1]
    train_steps = cfg.cycles * cfg.episodes_per_cycle * dims["horizon"]
    steps = train_steps + cfg.test_episodes * dims["horizon"]
    updates = cfg.cycles * cfg.n_batches
    physics = statistics.median(physics_floor_seconds_per_step(env_id, physics_steps)[0] for _ in range(repeats))
    shapes = update_matmul_shapes(dims["obs_dim"] + dims["goal_dim"], dims["act_dim"], cfg.hidden_sizes, cfg.batch_size)
    matmuls = statistics.median(matmul_seconds_at_shapes(shapes, cfg.torch_threads) for _ in range(repeats))
    fixed = statistics.median(1.0 / updates_per_second(env_id, "fast", cfg.torch_threads, 50, batch_size=8)[0]
                              for _ in range(repeats))
    return {"train_env_steps": train_steps, "env_steps": steps, "updates": updates, "physics": steps * physics / cfg.workers,
            "update_matmuls": updates * matmuls, "update_fixed": updates * fixed}


def minutes_to_level(steps: float, steps_per_epoch: int, epoch_seconds: float) -> float:
    return steps / steps_per_epoch * epoch_seconds / 60.0


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--env-id", default="FetchPickAndPlace-v4")
    parser.add_argument("--epochs", type=int, default=4, help="epochs to train; all but the first are timed")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--physics-steps", type=int, default=2000)
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--summary", type=Path, default=None,
                        help="a sweep summary.json with the preset's steps to 0.9 (default: the shipped recipes')")
    parser.add_argument("--target-minutes", type=float, default=10.0)
    parser.add_argument("--variants", nargs="*", default=[], metavar="NAME",
                        help="variants to time after the preset, each against it")
    parser.add_argument("--out", type=Path, default=Path("benchmarks/results/epoch_floor.json"))
    args = parser.parse_args(argv)
    if args.epochs < 2:
        parser.error("--epochs must be 2 or more: the first epoch warms up")
    unknown = [name for name in args.variants if name not in VARIANTS]
    if unknown:
        parser.error(f"unknown variants {unknown}; choose from {sorted(VARIANTS)}")
    splits, cfg = timed_epochs(args.env_id, args.epochs, args.seed)
    split = median_split(splits)
    floor = floor_seconds(args.env_id, cfg, args.physics_steps, args.repeats)
    summary_path = args.summary or Path(__file__).resolve().parents[1] / "assets" / "recipes" / args.env_id / "summary.json"
    default = json.loads(summary_path.read_text())["variants"]["default"]
    steps = statistics.median(s for s in default["steps_to_0.9"] if s is not None)
    per_epoch = floor["train_env_steps"]
    floor_epoch = floor["physics"] + floor["update_matmuls"] + floor["update_fixed"]
    result = {
        "env_id": args.env_id, "epochs_trained": args.epochs, "seed": args.seed, "threads": torch.get_num_threads(),
        "config": {"workers": cfg.workers, "episodes_per_cycle": cfg.episodes_per_cycle, "cycles": cfg.cycles,
                   "n_batches": cfg.n_batches, "batch_size": cfg.batch_size, "hidden_sizes": list(cfg.hidden_sizes)},
        "epoch_seconds": split,
        "epoch_totals": [s["total"] for s in splits],
        "epoch_shares": {part: split[part] / split["total"] for part in (*PARTS, "rest")},
        "floor_seconds": {**floor, "epoch": floor_epoch},
        "epoch_over_floor": split["total"] / floor_epoch,
        "steps_to_0.9": {"source": str(summary_path.relative_to(Path.cwd()) if summary_path.is_relative_to(Path.cwd())
                                       else summary_path),
                         "per_seed": default["steps_to_0.9"], "median": steps},
        "minutes_to_0.9": {"at_this_epoch": minutes_to_level(steps, per_epoch, split["total"]),
                           "at_the_floor": minutes_to_level(steps, per_epoch, floor_epoch)},
        "for_target_minutes": {
            "minutes": args.target_minutes,
            "epoch_seconds_needed_at_today_steps": args.target_minutes * 60.0 / (steps / per_epoch),
            "steps_needed_at_this_epoch": args.target_minutes * 60.0 / split["total"] * per_epoch,
            "steps_needed_at_the_floor": args.target_minutes * 60.0 / floor_epoch * per_epoch,
        },
    }
    result["variants"] = {}
    horizon = floor["train_env_steps"] // (cfg.cycles * cfg.episodes_per_cycle)
    for name in args.variants:
        variant_splits, variant_cfg = timed_epochs(args.env_id, args.epochs, args.seed, name)
        variant_split = median_split(variant_splits)
        result["variants"][name] = {
            "changes": {field: field_text(value) for field, value in VARIANTS[name].changes.items()},
            "epoch_seconds": variant_split,
            "epoch_totals": [s["total"] for s in variant_splits],
            "train_env_steps": variant_cfg.cycles * variant_cfg.episodes_per_cycle * horizon,
            "epoch_over_preset": variant_split["total"] / split["total"],
        }
    write_result(result, args.out)
    return 0


def median_split(splits: list[dict[str, float]]) -> dict[str, float]:
    """Each part's median over the timed epochs (``timed_epochs``' splits)."""
    return {part: statistics.median(s[part] for s in splits) for part in splits[0]}


if __name__ == "__main__":
    raise SystemExit(main())

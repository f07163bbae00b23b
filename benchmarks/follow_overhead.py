"""What watching a run costs the run: `her-lab view RUN_DIR`'s follower, on and off in turns.

    python -m benchmarks.follow_overhead RUN_DIR --epochs 20 --window 5 \\
        --out benchmarks/results/follow_overhead.json

RUN_DIR is a run that is training now (started by `her-lab train` or `her-lab sweep`). This
process follows it as `her-lab view RUN_DIR` does (the same RunFollower and ReplayViewer,
nice 10, one torch thread, no browser attached) for ``window`` epochs, then sleeps for
``window`` epochs, and so on for ``epochs`` epochs. The epoch times come from the run's own
metrics.csv; the result is the median epoch time while followed over the median while not
(the same run, the same minutes of the machine, so drift largely cancels).
"""

from __future__ import annotations

import argparse
import os
import statistics
import time
from pathlib import Path

from benchmarks.common import write_result
from her_lab import runs


def epoch_seconds(run_dir: Path) -> dict[int, float]:
    """Each epoch's wall seconds, from the run's metrics.csv (wall_time is cumulative)."""
    rows = runs.read_metrics(run_dir / runs.METRICS)
    times = {int(r["epoch"]): r["wall_time"] for r in rows}
    return {e: times[e] - times[e - 1] for e in times if e - 1 in times}


def last_epoch(run_dir: Path) -> int:
    rows = runs.read_metrics(run_dir / runs.METRICS) if (run_dir / runs.METRICS).exists() else []
    return int(rows[-1]["epoch"]) if rows else 0


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("run_dir", type=Path)
    parser.add_argument("--epochs", type=int, default=20, help="epochs to measure, followed and not in turns")
    parser.add_argument("--window", type=int, default=5, help="epochs per turn")
    parser.add_argument("--episodes", type=int, default=5, help="episodes recorded per epoch (her-lab view's default)")
    parser.add_argument("--out", type=Path, default=Path("benchmarks/results/follow_overhead.json"))
    args = parser.parse_args()

    import torch

    from her_lab.viewer import ReplayViewer
    from her_lab.viewer.follow import RunFollower, replay_epoch

    os.nice(10)
    torch.set_num_threads(1)
    while last_epoch(args.run_dir) < 1:
        time.sleep(2.0)
    first = replay_epoch(args.run_dir, args.episodes)
    viewer = ReplayViewer(first.recording, agent=first.agent, port=0, camera=False).start()
    start = last_epoch(args.run_dir)
    followed: set[int] = set()
    try:
        for turn in range(-(-args.epochs // args.window)):
            begin = last_epoch(args.run_dir)
            follow = turn % 2 == 0
            follower = RunFollower(viewer, args.run_dir, args.episodes).start() if follow else None
            while last_epoch(args.run_dir) < begin + args.window:
                time.sleep(1.0)
            if follower is not None:
                follower.stop()
                # the epochs that ran entirely while the follower was on
                followed |= set(range(begin + 2, last_epoch(args.run_dir) + 1))
            print(f"turn {turn}: epochs {begin + 1}-{last_epoch(args.run_dir)} "
                  f"{'followed' if follow else 'not followed'}", flush=True)
    finally:
        viewer.close()
    seconds = {e: s for e, s in epoch_seconds(args.run_dir).items() if e > start + 1}
    on = [s for e, s in seconds.items() if e in followed]
    off = [s for e, s in seconds.items() if e not in followed and e - 1 not in followed]
    result = {
        "run_dir": str(args.run_dir), "episodes_per_epoch": args.episodes, "window": args.window,
        "followed_epochs": sorted(followed), "median_epoch_s_followed": statistics.median(on),
        "median_epoch_s_not_followed": statistics.median(off), "n_followed": len(on), "n_not_followed": len(off),
        "slowdown": statistics.median(on) / statistics.median(off),
    }
    write_result(result, args.out)


if __name__ == "__main__":
    main()

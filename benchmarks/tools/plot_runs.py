"""Groups of finished training runs side by side: the median test success over env steps with
its interquartile band per group, and each run's steps to 0.9 (her_lab.stats).

    python -m benchmarks.tools.plot_runs --group default benchmarks/results/bf16_push/push-fp32-s* \
        --group moved-half assets/recipes/FetchPush-v4/moved-half-seed* \
        --out assets/recipes/FetchPush-v4/default_vs_moved_half.png

Reads only each run directory's metrics.csv (20 test episodes per epoch), so it also serves
runs whose weights are gone.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from her_lab import stats  # noqa: E402
from her_lab.plots import save_figure  # noqa: E402
from her_lab.runs import METRICS, read_metrics  # noqa: E402


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--group", nargs="+", action="append", required=True, metavar=("NAME", "RUN_DIR"),
                        help="a name, then its run directories")
    parser.add_argument("--level", type=float, default=0.9)
    parser.add_argument("--title", default="")
    parser.add_argument("--out", type=Path, required=True)
    args = parser.parse_args(argv)
    fig, ax = plt.subplots(figsize=(7.2, 4.2), dpi=100)
    for i, (name, *dirs) in enumerate(args.group):
        curves = [read_metrics(Path(d) / METRICS) for d in dirs]
        steps, median, q25, q75 = stats.band_over_steps(curves)
        reached = [stats.steps_to_reach(c, args.level) for c in curves]
        print(f"{name}: {len(curves)} runs, steps to {args.level}: "
              + " · ".join("never" if r is None else f"{r / 1000:.0f}k" for r in reached))
        ax.plot(steps, median, color=f"C{i}", lw=1.6, label=f"{name} ({len(curves)} seeds)")
        ax.fill_between(steps, q25, q75, color=f"C{i}", alpha=0.2, lw=0)
    ax.axhline(args.level, color="0.4", ls=":", lw=1)
    ax.set(xlabel="env steps", ylabel="test success (20 episodes per epoch)", ylim=(-0.02, 1.02))
    ax.set_title(args.title or "median over seeds, interquartile band", fontsize=9)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="upper left")
    fig.tight_layout()
    save_figure(fig, args.out)
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

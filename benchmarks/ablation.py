"""Goal-strategy (and other) ablations at an equal budget, each a real `her-lab train` run.

    python -m benchmarks.ablation FetchPush-v4 --variants future final episode random none \
        --seeds 0 1 --epochs 10 --out assets/ablations

The variants are rows of ``her_lab.experiment.VARIANTS``; the runs go through the experiment
layer's serial backend (one after another, each the preset's layout) into
OUT/ENV/VARIANT-seedS/, as `her-lab sweep --backend serial --out OUT/ENV` would lay them out.
Runs already complete are skipped, a killed one is resumed, so the script can be re-run. This
script's own view is the plot of test success against env steps (one line per seed, an
optional moving average) in OUT/ENV.png, and a table with each seed's steps to 0.5 and 0.9.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

from benchmarks.common import with_provenance
from her_lab import experiment, runs, stats
from her_lab.experiment import VARIANTS
from her_lab.plots import save_figure


def plan(env_id: str, variants: list[str], seeds: list[int], epochs: int, out: Path, extra: list[str],
         eval_episodes: int) -> list[experiment.Job]:
    """The grid under OUT/ENV_ID/, each run in its preset's layout; ``extra``: `her-lab train`
    flags for every run, as `her-lab sweep ... --` takes them."""
    from her_lab.cli import UsageError, grid_overrides

    try:
        overrides = grid_overrides(env_id, extra) if extra else {}
    except UsageError as err:
        raise SystemExit(f"benchmarks.ablation: {err}") from None
    return experiment.plan(env_id, variants, seeds, out / env_id, epochs, overrides, cpus_per_run=None,
                           eval_episodes=eval_episodes)


def do_nothing_success(env_id: str, out: Path, episodes: int) -> float:
    """The zero action's success on the same test goals, cached in OUT/ENV_ID/do_nothing.json."""
    return experiment.do_nothing(env_id, out / env_id, episodes)["success_rate"]


def _label(variant: str, n: int, seeds: list[int] | None) -> str:
    if seeds:
        return f"{variant} (seed{'s' * (len(seeds) > 1)} {', '.join(map(str, seeds))})"
    return f"{variant} ({n} seed{'s' * (n > 1)})"


def plot(env_id: str, results: dict[str, list[list[dict]]], path: Path, smooth: int = 1,
         seeds_of: dict[str, list[int]] | None = None) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6.4, 3.8), dpi=100)
    styles = ("-", "--", ":")
    all_seeds = sorted({s for ids in (seeds_of or {}).values() for s in ids})
    for i, (variant, seeds) in enumerate(results.items()):
        color = f"C{i}"
        ids = (seeds_of or {}).get(variant, list(range(len(seeds))))
        for j, rows in enumerate(seeds):  # every seed its own line: partial runs show as far as they got
            steps = np.array([r["env_steps"] for r in rows])
            success = np.array([r["test_success"] for r in rows])
            if len(success) >= smooth:  # a moving average over `smooth` epochs of 20 test episodes
                success = np.convolve(success, np.ones(smooth) / smooth, mode="valid")
                steps = steps[smooth - 1:]
            style = styles[(all_seeds.index(ids[j]) if ids[j] in all_seeds else j) % 3]
            ax.plot(steps, success, color=color, lw=1.4, ls=style,
                    label=_label(variant, len(seeds), (seeds_of or {}).get(variant)) if j == 0 else None)
    if len(all_seeds) > 1:
        key = ", ".join(f"{name} seed {seed}" for name, seed in zip(("solid", "dashed", "dotted"), all_seeds))
        ax.text(0.99, 0.02, key, transform=ax.transAxes, ha="right", va="bottom", fontsize=8, color="0.3")
    ax.set_xlabel("env steps")
    ax.set_ylabel("test success rate")
    ax.set_title(f"DDPG + HER on {env_id}: ablation at an equal budget")
    ax.set_ylim(-0.02, 1.02)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    save_figure(fig, path)


def steps_to_reach(rows: list[dict], level: float, smooth: int) -> float | None:
    """Env steps at the first epoch whose ``smooth``-epoch mean test success is >= level."""
    return stats.steps_to_reach(rows, level, smooth)


def summarise(seeds: list[list[dict]], seed_ids: list[int], smooth: int,
              final_evals: list[float | None] | None = None) -> dict:
    """Per seed: how far the run got, its test success over the last 5 epochs (100 test
    episodes, less noisy than the last epoch's 20), its best epoch, when it reached 0.5
    and 0.9, and its final agent's success on 100 more episodes where it was evaluated."""
    return {"seeds": seed_ids,
            "final_eval_success": final_evals or [None] * len(seeds),
            "epochs_done": [len(rows) for rows in seeds],
            "env_steps": [rows[-1]["env_steps"] for rows in seeds],
            "final_test_success": [rows[-1]["test_success"] for rows in seeds],
            "last5_test_success": [float(np.mean([r["test_success"] for r in rows[-5:]])) for rows in seeds],
            "best_test_success": [max(r["test_success"] for r in rows) for rows in seeds],
            "steps_to_0.5": [steps_to_reach(rows, 0.5, smooth) for rows in seeds],
            "steps_to_0.9": [steps_to_reach(rows, 0.9, smooth) for rows in seeds]}


def markdown_table(summary: dict[str, dict], smooth: int) -> str:
    """The summary as the table benchmarks/RESULTS.md shows, one cell per seed (a . b)."""
    def cells(values: list, fmt) -> str:
        return " · ".join("never" if v is None else fmt(v) for v in values)

    def kilo(v: float) -> str:
        return f"{v / 1000:.0f}k" if v >= 10_000 else f"{v:,.0f}"

    lines = [f"| variant | seeds | env steps | final agent, 100 test episodes | test success, last 5 epochs "
             f"| steps to 0.5 ({smooth}-epoch mean) | steps to 0.9 |", "|---|---|---|---|---|---|---|"]
    for variant, s in summary.items():
        lines.append(f"| `{variant}` | {', '.join(map(str, s['seeds']))} | {cells(s['env_steps'], kilo)} "
                     f"| {cells(s['final_eval_success'], lambda v: f'{v:.2f}').replace('never', '-')} "
                     f"| {cells(s['last5_test_success'], lambda v: f'{v:.2f}')} "
                     f"| {cells(s['steps_to_0.5'], kilo)} | {cells(s['steps_to_0.9'], kilo)} |")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("env_id")
    parser.add_argument("--variants", nargs="+", default=["future", "final", "episode", "random", "none"],
                        choices=sorted(VARIANTS))
    parser.add_argument("--seeds", nargs="+", type=int, default=[0, 1])
    parser.add_argument("--epochs", type=int, default=10)
    parser.add_argument("--out", type=Path, default=Path("assets/ablations"))
    parser.add_argument("--name", default=None, help="file stem of the plot and summary (default ENV_ID)")
    parser.add_argument("--smooth", type=int, default=1, help="moving average over this many epochs in the plot")
    parser.add_argument("--eval-episodes", type=int, default=100,
                        help="evaluate each finished run's final agent on this many episodes (0: skip)")
    parser.add_argument("--plot-only", action="store_true",
                        help="train nothing: plot and summarise the runs that exist (partial ones too)")
    argv = list(sys.argv[1:] if argv is None else argv)
    extra = argv[argv.index("--") + 1:] if "--" in argv else []  # more her-lab train flags, after --
    args = parser.parse_args(argv[: argv.index("--")] if "--" in argv else argv)
    jobs = plan(args.env_id, args.variants, args.seeds, args.epochs, args.out, extra, args.eval_episodes)
    if not args.plot_only:
        experiment.run_jobs(jobs, backend="serial", progress=False)
    results: dict[str, list[list[dict]]] = {}
    seeds_of: dict[str, list[int]] = {}
    evals: dict[str, list[float | None]] = {}
    for variant in args.variants:
        found = [j for j in jobs if j.variant == variant and (j.run_dir / runs.METRICS).exists()]
        if found:  # partial runs too, as far as they got within the equal budget
            results[variant] = [runs.read_run_metrics(j.run_dir)[: args.epochs] for j in found]
            seeds_of[variant] = [j.seed for j in found]
            evals[variant] = [(experiment.finished(j) or {}).get("success_rate") for j in found]
    if not results:
        print(f"no runs of {args.env_id} under {args.out} for variants {args.variants} and seeds {args.seeds}; "
              "run without --plot-only to train them", file=sys.stderr)
        return 1
    stem = args.name or args.env_id
    plot(args.env_id, results, args.out / f"{stem}.png", args.smooth, seeds_of)
    summary = {v: summarise(seeds, seeds_of[v], args.smooth, evals[v]) for v, seeds in results.items()}
    idle = do_nothing_success(args.env_id, args.out, args.eval_episodes) if args.eval_episodes else None
    (args.out / f"{stem}.json").write_text(json.dumps(with_provenance({"budget_epochs": args.epochs, "smooth": args.smooth,
                                                       "do_nothing_success": idle, "variants": summary}),
                                                      indent=2) + "\n")
    print(markdown_table(summary, args.smooth))
    if idle is not None:
        print(f"\ndo nothing (zero action) on the same {args.eval_episodes} test episodes: {idle:.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())

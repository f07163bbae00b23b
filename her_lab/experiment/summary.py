"""A grid's results over seeds: per variant, each seed's final success, their IQM with a 95%
bootstrap CI, the env steps and minutes to a success level, the do-nothing baseline, a table
and a plot. Read from the run directories only, so any backend's runs summarise alike."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

from her_lab import plots, runs, stats
from her_lab.experiment.jobs import Job, do_nothing, finished, job_of_run_dir, run_dir_of, train_args
from her_lab.experiment.variants import VARIANTS

LEVEL = 0.9
SMOOTH = 3
"""Test epochs averaged before a level counts as reached: one lucky 20-episode test does not."""


def with_earlier_runs(jobs: Sequence[Job], out: Path) -> list[Job]:
    """``jobs`` and the finished runs an earlier grid left in OUT (same env, a known variant,
    the same number of test episodes), so that a grid run again for more seeds or another
    variant summarises the whole folder, not only its own runs. Variants come in
    ``VARIANTS``' order whichever grid ran them, seeds sorted."""
    if not jobs:
        return []
    known = {(j.variant, j.seed) for j in jobs}
    first = jobs[0]
    earlier = []
    for config in sorted(Path(out).glob("*/" + runs.CONFIG)):
        job = job_of_run_dir(config.parent, first.eval_episodes)
        if job is None or job.variant not in VARIANTS or (job.variant, job.seed) in known:
            continue
        if job.env_id == first.env_id and finished(job) is not None:
            earlier.append(job)
    return in_table_order([*jobs, *earlier])


def in_table_order(jobs: Sequence[Job]) -> list[Job]:
    """``jobs`` with their variants in ``VARIANTS``' order (others last), seeds sorted."""
    order = list(VARIANTS)
    return sorted(jobs, key=lambda j: (order.index(j.variant) if j.variant in order else len(order), j.seed))


def summarise(env_id: str, jobs: Sequence[Job], out: Path, eval_episodes: int, backend: str = "ray"
              ) -> dict[str, Any]:
    """summary.json's content from the run directories (finished runs only)."""
    from her_lab.evaluate import goal_height_split

    variants: dict[str, Any] = {}
    for name in dict.fromkeys(j.variant for j in jobs):
        done = [(j, finished(j)) for j in jobs if j.variant == name]
        done = [(j, r) for j, r in done if r is not None]
        if not done:
            continue
        rows = [runs.read_run_metrics(j.run_dir) for j, _ in done]
        final = [r["success_rate"] for _, r in done]
        low, high = stats.bootstrap_ci(final)
        variants[name] = {
            "seeds": [j.seed for j, _ in done],
            "final_success": final,
            "iqm": stats.iqm(final), "ci_low": low, "ci_high": high,
            "env_steps": [r["env_steps"] for _, r in done],
            f"steps_to_{LEVEL}": [stats.steps_to_reach(m, LEVEL, SMOOTH) for m in rows],
            f"minutes_to_{LEVEL}": [_minutes(stats.steps_to_reach(m, LEVEL, SMOOTH, key="wall_time")) for m in rows],
            "train_args": train_args(done[0][0]),
            "machines": machines([j.run_dir for j, _ in done]),
        }
        split = [r for _, r in done if "air_goals" in r]
        if split:  # (None for a seed whose final_eval.json holds no split)
            variants[name].update({"air_goals": split[0]["air_goals"],
                                   "success_air": [r.get("success_air") for _, r in done],
                                   "success_table": [r.get("success_table") for _, r in done]})
    idle = do_nothing(env_id, out, eval_episodes) if variants else {}
    return {"backend": backend, "env_id": env_id, "eval_episodes": eval_episodes, "eval_seed": 0,
            "level": LEVEL, "steps_to_level": f"first epoch whose {SMOOTH}-epoch mean of the per-epoch tests "
                                              "is >= level (counted in test episodes)",
            "do_nothing_success": idle.get("success_rate"),
            **({"do_nothing_by_goal_height": goal_height_split(idle)} if "air_goals" in idle else {}),
            "variants": variants}


def machines(run_dirs: Sequence[Path]) -> list[str]:
    """The machines the runs were trained on, from their own config.json (``provenance``);
    "not recorded" for runs made before her_lab recorded it."""
    from her_lab.provenance import machine_label

    found = []
    for run_dir in run_dirs:
        meta = runs.read_config(run_dir) if (Path(run_dir) / runs.CONFIG).exists() else {}
        starts = [meta["provenance"], *meta.get("resumed_on", [])] if "provenance" in meta else []
        found += [machine_label(p) for p in starts] or ["not recorded"]
    return sorted(set(found))


def _minutes(seconds: float | None) -> float | None:
    return None if seconds is None else round(seconds / 60, 1)


def plot_summary(summary: dict[str, Any], out: Path, path: Path) -> None:
    """Median test success (the per-epoch tests) over env steps with its interquartile band per
    variant, and each seed's final agent at the end of its run."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7.2, 4.2), dpi=100)
    for i, (name, s) in enumerate(summary["variants"].items()):
        curves = [runs.read_run_metrics(run_dir_of(out, name, seed)) for seed in s["seeds"]]
        steps, median, q25, q75 = stats.band_over_steps(curves)
        color = f"C{i % 10}"
        label = (f"{name}: IQM {s['iqm']:.2f} [{s['ci_low']:.2f}, {s['ci_high']:.2f}], "
                 f"{len(s['seeds'])} seed{'s' * (len(s['seeds']) > 1)}")
        ax.plot(steps, median, color=color, lw=1.6, label=label)
        ax.fill_between(steps, q25, q75, color=color, alpha=0.2, lw=0)
        ax.scatter(s["env_steps"], s["final_success"], color=color, s=14, zorder=3)
    if summary.get("do_nothing_success") is not None:
        ax.axhline(summary["do_nothing_success"], color="0.4", ls=":", lw=1, label="do nothing (zero action)")
    ax.set_xlabel("env steps")
    ax.set_ylabel("test success rate")
    ax.set_title(f"{summary['env_id']}: median over seeds, interquartile band; dots: final agents "
                 f"({summary['eval_episodes']} episodes)", fontsize=9)
    ax.set_ylim(-0.02, 1.02)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, loc="upper left")
    fig.tight_layout()
    plots.save_figure(fig, path)
    plt.close(fig)


def table(summary: dict[str, Any]) -> str:
    """The summary as a markdown table: IQM [95% CI] and every seed's number."""
    def cells(values: list, fmt: Any, none: str = "never") -> str:
        return " · ".join(none if v is None else fmt(v) for v in values)

    split = any("air_goals" in s for s in summary["variants"].values())
    lines = [f"| variant | seeds | final success ({summary['eval_episodes']} episodes) | IQM [95% CI] "
             + ("| on the goals in the air | on the others " if split else "")
             + f"| env steps to {LEVEL} | minutes to {LEVEL} |", "|---|---|---|---|---|---|" + "---|---|" * split]
    for name, s in summary["variants"].items():
        by_height = ""
        if split:
            n_air = s.get("air_goals")
            by_height = ("| - | - " if n_air is None else
                         f"| {cells(s['success_air'], '{:.2f}'.format, '-')} ({n_air}) "
                         f"| {cells(s['success_table'], '{:.2f}'.format, '-')} ({summary['eval_episodes'] - n_air}) ")
        lines.append(f"| `{name}` | {', '.join(map(str, s['seeds']))} | {cells(s['final_success'], '{:.2f}'.format)} "
                     f"| {s['iqm']:.2f} [{s['ci_low']:.2f}, {s['ci_high']:.2f}] {by_height}"
                     f"| {cells(s[f'steps_to_{LEVEL}'], lambda v: f'{v / 1000:.0f}k')} "
                     f"| {cells(s[f'minutes_to_{LEVEL}'], '{:.1f}'.format)} |")
    if summary.get("do_nothing_success") is not None:
        idle = summary.get("do_nothing_by_goal_height")
        apart = "" if idle is None else (f" ({cells([idle['success_air']], '{:.2f}'.format, '-')} on the goals in the air, "
                                         f"{cells([idle['success_table']], '{:.2f}'.format, '-')} on the others)")
        lines.append(f"\ndo nothing (zero action) on the same test goals: {summary['do_nothing_success']:.2f}{apart}")
    return "\n".join(lines)


__all__ = ["LEVEL", "SMOOTH", "in_table_order", "machines", "plot_summary", "summarise", "table", "with_earlier_runs"]

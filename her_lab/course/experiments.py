"""Small in-process experiments for the notebooks: train variants over seeds, plot and compare."""

from __future__ import annotations

import tempfile
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.figure import Figure

from her_lab.config import HERConfig
from her_lab.course.framework import _name
from her_lab.train_her import Sampler

# ----------------------------------------------------------------------------- experiments
Runs = dict[str, list[list[dict[str, Any]]]]
"""Per variant, one list of metrics rows (train_her's, one per epoch) for each seed."""


def run_variants(env_id: str, configs: dict[str, HERConfig], seeds: Sequence[int],
                 samplers: dict[str, Sampler] | None = None, out: Path | None = None) -> Runs:
    """Train every (variant, seed) in this process, one run after the other, through the
    experiment layer's in-process backend, and return each run's metrics rows. Each run writes
    an ordinary run directory under ``out``, OUT/VARIANT-seedS/ (default: a new temporary
    folder), which `her-lab view` and the sweep's summary read. ``samplers`` gives a variant its
    own relabelling sampler (``train_her(..., sampler=)``); a variant whose sampler is still an
    exercise stub is skipped with a note, so a notebook runs before the exercise is done."""
    from her_lab import experiment

    out = Path(out) if out is not None else Path(tempfile.mkdtemp(prefix=f"her_lab-{env_id}-"))
    runs: Runs = {}
    for name, cfg in configs.items():
        sampler = (samplers or {}).get(name)
        for seed in seeds:
            job = experiment.Job(env_id, name, seed, experiment.run_dir_of(out, name, seed), cfg, eval_episodes=0)
            start = time.perf_counter()
            try:
                rows = experiment.run_jobs([job], backend="in-process", progress=False,
                                           samplers={name: sampler} if sampler else None)[0]["metrics"]
            except NotImplementedError as stub:
                print(f"{name}: skipped, its sampler {_name(sampler)} still raises NotImplementedError ({stub})")
                break
            runs.setdefault(name, []).append(rows)
            curve = " ".join(f"{r['test_success']:.2f}" for r in rows)
            print(f"{name:>18}, seed {seed}: test success by epoch {curve} ({rows[-1]['env_steps']:,.0f} env steps, "
                  f"{time.perf_counter() - start:.0f} s)", flush=True)
    return runs


def last_test_success(runs: Runs) -> dict[str, list[float]]:
    """Each variant's test success after its last epoch, one value per seed."""
    return {name: [rows[-1]["test_success"] for rows in per_seed] for name, per_seed in runs.items()}


def plot_variants(runs: Runs, title: str, dpi: int = 80) -> Figure:
    """Left: each variant's median test success over env steps, with the band between its
    lowest and highest seed. Right: each seed's final success (dots) and their IQM (bar)."""
    from her_lab import stats

    fig = Figure(figsize=(10, 3.4), dpi=dpi)
    left, right = fig.subplots(1, 2, gridspec_kw={"width_ratios": [3, 2]})
    finals = last_test_success(runs)
    for i, (name, per_seed) in enumerate(runs.items()):
        color = f"C{i}"
        n = min(len(rows) for rows in per_seed)
        steps = [r["env_steps"] for r in per_seed[0][:n]]
        success = np.array([[r["test_success"] for r in rows[:n]] for rows in per_seed])
        left.plot(steps, np.median(success, axis=0), marker="o", markersize=3, color=color, label=name)
        left.fill_between(steps, success.min(axis=0), success.max(axis=0), color=color, alpha=0.15)
        right.bar(i, stats.iqm(finals[name]), color=color, alpha=0.35)
        right.scatter(np.full(len(finals[name]), i), finals[name], color=color, zorder=3, s=18)
    left.set(xlabel="env steps", ylabel="test success", title=title, ylim=(-0.05, 1.05))
    left.grid(alpha=0.3)
    left.legend(fontsize=8, loc="lower right")
    right.set_xticks(range(len(runs)), list(runs), rotation=20, fontsize=8)
    right.set(ylabel="final test success", title="final: each seed (dots), IQM (bar)", ylim=(-0.05, 1.05))
    right.grid(alpha=0.3, axis="y")
    fig.tight_layout()
    return fig


def compare_with_predictions(predictions: Callable[[], dict[str, float]], runs: Runs) -> None:
    """Print each variant's predicted final success beside the IQM and the seeds' values."""
    from her_lab import stats

    try:
        guessed = predictions()
    except NotImplementedError:
        guessed = {}
        print(f"({_name(predictions)} is not written yet: no predictions to compare)")
    for name, values in last_test_success(runs).items():
        mine = guessed.get(name)
        said = "   -" if mine is None else f"{mine:4.2f}"
        seeds = ", ".join(f"{v:.2f}" for v in values)
        print(f"{name:>18}: predicted {said}, measured IQM {stats.iqm(values):.2f} (seeds: {seeds})")

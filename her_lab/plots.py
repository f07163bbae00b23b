"""Learning curves as pictures.

Figures are built with matplotlib's object API (``Figure``, no pyplot), so saving a
curve from a training run never changes the backend a notebook is using; in Jupyter the
returned Figure displays itself.
"""

from __future__ import annotations

import io
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure

if TYPE_CHECKING:
    from her_lab.goal_clouds import GoalCloud


def _is_number(value: Any) -> bool:
    return value is not None and value == value  # NaN != NaN


def plot_learning_curve(rows: Sequence[dict[str, Any]], path: Path | None = None, *, x: str, y: str,
                        title: str, ylabel: str, threshold: float | None = None,
                        threshold_label: str = "", ax: Axes | None = None, dpi: int = 100) -> Figure:
    """One curve of ``y`` against ``x`` from metrics rows; saved to ``path`` when given."""
    points = [(r[x], r[y]) for r in rows if _is_number(r.get(y))]
    fig = ax.figure if ax is not None else Figure(figsize=(6, 3.6), dpi=dpi)
    ax = ax if ax is not None else fig.add_subplot()
    ax.plot([p[0] for p in points], [p[1] for p in points], marker="o", markersize=3)
    if threshold is not None:
        ax.axhline(threshold, color="grey", linestyle="--", linewidth=1, label=threshold_label)
        ax.legend(loc="lower right")
    ax.set_xlabel(x.replace("_", " "))
    ax.set_ylabel(ylabel)
    ax.set_title(title)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    if path is not None:
        save_figure(fig, path)
    return fig


def save_figure(fig: Figure, path: Path) -> None:
    """fig.savefig, atomically (a full disk leaves the previous picture, not half of one).

    A PNG is stored with a palette of 256 colours: a line plot looks the same at about a
    third of the size, which keeps the notebooks that embed these pictures small."""
    from PIL import Image  # matplotlib's own dependency

    from her_lab.runs import atomic_file

    path = Path(path)
    fmt = path.suffix.lstrip(".") or "png"
    with atomic_file(path, "wb") as f:
        if fmt != "png":
            fig.savefig(f, format=fmt)
            return
        full = io.BytesIO()
        fig.savefig(full, format="png")
        full.seek(0)
        Image.open(full).convert("RGB").quantize(256).save(f, format="png", optimize=True)


RUN_CURVES = {
    # algo: (metric, y label, threshold line) of the learning curve every run dir carries
    "her": ("test_success", "test success (20 episodes)", 0.9),
    "ddpg": ("eval_return", "evaluation return (10 episodes)", -200.0),
}


def plot_run_curve(algo: str, metrics: Sequence[dict[str, Any]], path: Path | None, title: str) -> Figure:
    """The learning curve of a training run ("her" or "ddpg") against env steps."""
    y, ylabel, threshold = RUN_CURVES[algo]
    return plot_learning_curve(metrics, path, x="env_steps", y=y, title=title, ylabel=ylabel,
                               threshold=threshold, threshold_label=f"{threshold:g}")


def plot_curves(curves: dict[str, tuple[Sequence[float], Sequence[float]]], path: Path | None = None, *,
                xlabel: str, ylabel: str, title: str, dpi: int = 100) -> Figure:
    """Several labelled curves on one axis (ablations)."""
    fig = Figure(figsize=(6.4, 3.8), dpi=dpi)
    ax = fig.add_subplot()
    for label, (xs, ys) in curves.items():
        ax.plot(xs, ys, label=label)
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.set_title(title)
    ax.grid(alpha=0.3)
    ax.legend()
    fig.tight_layout()
    if path is not None:
        save_figure(fig, path)
    return fig


STRATEGY_COLORS = {"final": "tab:red", "future": "tab:green", "episode": "tab:purple", "random": "tab:brown"}
"""One colour per relabelling strategy, in every picture of hindsight goals and in the viewer."""
DESIRED_COLOR = "tab:blue"
"""The desired goals g (the viewer's goal sphere is blue too)."""


def plot_goal_clouds(clouds: dict[str, GoalCloud], g: np.ndarray, path: Path | None = None, *,
                     table: tuple[float, float, float, float] | None = None, max_points: int = 4000,
                     seed: int = 0, title: str = "", dpi: int = 100) -> Figure:
    """Top-down (x, y) view of each strategy's hindsight goals over a buffer, one panel per
    strategy, the desired goals ``g`` (E, 3) in every panel beside them.

    ``clouds``: her_lab.goal_clouds.goal_clouds(...); each panel draws at most
    ``max_points`` of its goals (sampled) and names its share of reward 0. ``table``: the
    table top (x_min, x_max, y_min, y_max), her_lab.goal_clouds.table_extent(env).
    """
    from matplotlib.patches import Rectangle

    rng = np.random.default_rng(seed)
    desired = np.asarray(g)
    fig = Figure(figsize=(3.0 * len(clouds) + 0.4, 3.6), dpi=dpi)
    axes = fig.subplots(1, len(clouds), sharex=True, sharey=True, squeeze=False)[0]
    for ax, (name, cloud) in zip(axes, clouds.items()):
        shown = cloud.subsample(max_points, rng)
        if table is not None:
            x0, x1, y0, y1 = table
            ax.add_patch(Rectangle((x0, y0), x1 - x0, y1 - y0, facecolor="0.93", edgecolor="0.6", lw=0.8, zorder=0))
        ax.scatter(shown.goals[:, 0], shown.goals[:, 1], s=4, alpha=0.35, color=STRATEGY_COLORS.get(name, "k"),
                   lw=0, label=f"{name} goals g'")
        ax.scatter(desired[:, 0], desired[:, 1], s=14, marker="x", lw=0.8, color=DESIRED_COLOR, label="desired goals g")
        ax.set_title(f"{name}: {len(cloud)} goals, r = 0 for {cloud.reached_share:.0%}", fontsize=9)
        ax.set_xlabel("x (m)")
        ax.set_aspect("equal", adjustable="box")
        ax.grid(alpha=0.3)
        ax.legend(loc="upper left", fontsize=7, markerscale=2)
    axes[0].set_ylabel("y (m)")
    if title:
        fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    if path is not None:
        save_figure(fig, path)
    return fig

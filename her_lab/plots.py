"""Learning curves as pictures.

Figures are built with matplotlib's object API (``Figure``, no pyplot), so saving a
curve from a training run never changes the backend a notebook is using; in Jupyter the
returned Figure displays itself.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

from matplotlib.axes import Axes
from matplotlib.figure import Figure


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
    """fig.savefig, atomically (a full disk leaves the previous picture, not half of one)."""
    from her_lab.runs import atomic_file

    with atomic_file(Path(path), "wb") as f:
        fig.savefig(f, format=Path(path).suffix.lstrip(".") or "png")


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

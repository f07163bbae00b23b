"""Learning curves as pictures (matplotlib, headless)."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402


def plot_learning_curve(rows: Sequence[dict[str, Any]], path: Path | None, *, x: str, y: str,
                        title: str, ylabel: str, threshold: float | None = None,
                        threshold_label: str = "") -> plt.Figure:
    """One curve of ``y`` against ``x`` from metrics rows; saved to ``path`` when given."""
    xs = [r[x] for r in rows if r.get(y) == r.get(y) and r.get(y) is not None]
    ys = [r[y] for r in rows if r.get(y) == r.get(y) and r.get(y) is not None]
    fig, ax = plt.subplots(figsize=(6, 3.6), dpi=100)
    ax.plot(xs, ys, marker="o", markersize=3)
    if threshold is not None:
        ax.axhline(threshold, color="grey", linestyle="--", linewidth=1, label=threshold_label)
        ax.legend(loc="lower right")
    ax.set_xlabel(x.replace("_", " "))
    ax.set_ylabel(ylabel)
    ax.set_title(title)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    if path is not None:
        fig.savefig(path)
        plt.close(fig)
    return fig


def plot_curves(curves: dict[str, tuple[Sequence[float], Sequence[float]]], path: Path | None, *,
                xlabel: str, ylabel: str, title: str) -> plt.Figure:
    """Several labelled curves on one axis (ablations)."""
    fig, ax = plt.subplots(figsize=(6.4, 3.8), dpi=100)
    for label, (xs, ys) in curves.items():
        ax.plot(xs, ys, label=label)
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.set_title(title)
    ax.grid(alpha=0.3)
    ax.legend()
    fig.tight_layout()
    if path is not None:
        fig.savefig(path)
        plt.close(fig)
    return fig

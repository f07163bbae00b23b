"""The episode plot of the GUI panel: Q-value, distance to goal and reward over an
episode, drawn once with matplotlib; the cursor at the current step is painted on a
copy of the pixels, so moving it costs no redraw."""

from __future__ import annotations

import numpy as np

CURSOR_RGB = (220, 40, 40)


class EpisodePlot:
    """Three stacked panels over steps 0..T; ``frame(step)`` -> (H, W, 3) uint8.

    Args:
        q_values: Q(s_t || g, a_t), shape (T,); NaN without a critic.
        distance: |ag_t - g|, shape (T+1,). rewards: r_t, shape (T,).
        threshold: the success radius, drawn on the distance panel.
    """

    def __init__(self, q_values: np.ndarray, distance: np.ndarray, rewards: np.ndarray,
                 threshold: float, width: int = 420, height: int = 330):
        self.horizon = len(rewards)
        self.image, self.cursor_x = _draw(q_values, distance, rewards, threshold, width, height)

    def frame(self, step: int) -> np.ndarray:
        """The plot with a vertical cursor at ``step`` (clipped to [0, T])."""
        img = self.image.copy()
        x = self.cursor_x[int(np.clip(step, 0, self.horizon))]
        img[:, max(x - 1, 0):x + 1] = CURSOR_RGB
        return img


def _draw(q: np.ndarray, dist: np.ndarray, rew: np.ndarray, threshold: float,
          width: int, height: int) -> tuple[np.ndarray, np.ndarray]:
    """Render the figure; returns pixels (H, W, 3) and the column of each step (T+1,)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    dpi = 100
    fig = Figure(figsize=(width / dpi, height / dpi), dpi=dpi)
    canvas = FigureCanvasAgg(fig)
    axes = fig.subplots(3, 1, sharex=True)
    steps = np.arange(len(rew))
    _q_panel(axes[0], steps, q)
    axes[1].plot(np.arange(len(dist)), dist, color="tab:blue", lw=1.2)
    axes[1].axhline(threshold, color="tab:green", ls="--", lw=0.8)
    axes[1].set_ylabel("|ag - g|", fontsize=7)
    axes[2].step(steps, rew, where="post", color="tab:purple", lw=1.2)
    axes[2].set_ylim(-1.15, 0.15)
    axes[2].set_ylabel("reward", fontsize=7)
    axes[2].set_xlabel("step t", fontsize=7)
    axes[2].set_xlim(0, len(dist) - 1)
    for ax in axes:
        ax.tick_params(labelsize=6)
        ax.grid(alpha=0.3)
    fig.subplots_adjust(left=0.14, right=0.98, top=0.97, bottom=0.11, hspace=0.12)
    canvas.draw()
    image = np.asarray(canvas.buffer_rgba())[:, :, :3].copy()
    xs = axes[2].transData.transform(np.stack([np.arange(len(dist)), np.zeros(len(dist))], 1))[:, 0]
    return image, np.clip(np.round(xs).astype(int), 0, image.shape[1] - 1)


def _q_panel(ax, steps: np.ndarray, q: np.ndarray) -> None:
    if np.all(np.isnan(q)):
        ax.text(0.5, 0.5, "no critic (Q = NaN)", ha="center", va="center", transform=ax.transAxes, fontsize=8)
        ax.set_yticks([])
    else:
        ax.plot(steps, q, color="tab:orange", lw=1.2)
    ax.set_ylabel("Q(s,a,g)", fontsize=7)

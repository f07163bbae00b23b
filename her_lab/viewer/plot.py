"""The episode plot of the GUI panel: Q-value, distance to goal and reward over an
episode, drawn once with matplotlib; the cursor at the current step is painted on a
copy of the pixels, so moving it costs no redraw. ``ComparisonPlot`` draws two agents'
Q and distance curves of one episode on the same axes (``draw_comparison``, which a
notebook can call on its own matplotlib axes)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from her_lab.record import Recording

CURSOR_RGB = (220, 40, 40)
AGENT_COLORS = ("tab:blue", "tab:orange")  # agent A, agent B
AGENT_STYLES = ("-", "--")


class EpisodePlot:
    """Three stacked panels over steps 0..T; ``frame(step)`` -> (H, W, 3) uint8.

    Args:
        q_value: Q(s_t || g, a_t), shape (T,); NaN without a critic.
        distance: |ag_t - g|, shape (T+1,). reward: r_t, shape (T,).
        threshold: the success radius, drawn on the distance panel.
    """

    def __init__(self, q_value: np.ndarray, distance: np.ndarray, reward: np.ndarray,
                 threshold: float, width: int = 420, height: int = 330):
        self.horizon = len(reward)
        self.image, self.cursor_x = _draw(q_value, distance, reward, threshold, width, height)

    def frame(self, step: int) -> np.ndarray:
        """The plot with a vertical cursor at ``step`` (clipped to [0, T])."""
        return _with_cursor(self.image, self.cursor_x[int(np.clip(step, 0, self.horizon))])


def _with_cursor(image: np.ndarray, x: int) -> np.ndarray:
    img = image.copy()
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


# ---------------------------------------------------------------------- two agents
@dataclass
class Curves:
    """One agent's curves over one episode: ``q_value`` Q(s_t || g, a_t) (T,), NaN
    without a critic, and ``distance`` |ag_t - g| (T+1,)."""

    label: str
    q_value: np.ndarray
    distance: np.ndarray

    @classmethod
    def of(cls, recording: Recording, episode: int, label: str) -> "Curves":
        """The curves of ``episode`` of ``recording``."""
        e = recording.episode(episode)
        return cls(label, recording.q_value[e], recording.distance_to_goal(e))


def draw_comparison(axes, curves: list[Curves], threshold: float, fontsize: float = 7, legend: bool = True) -> None:
    """Draw each agent's Q (on ``axes[0]``) and distance to goal (on ``axes[1]``, with
    the success radius ``threshold`` dotted), one colour and line style per agent."""
    ax_q, ax_d = axes
    for i, c in enumerate(curves):
        style = {"color": AGENT_COLORS[i % 2], "ls": AGENT_STYLES[i % 2], "lw": 1.3, "label": c.label}
        ax_q.plot(np.arange(len(c.q_value)), c.q_value, **style)
        ax_d.plot(np.arange(len(c.distance)), c.distance, **style)
    ax_d.axhline(threshold, color="tab:green", ls=":", lw=0.8)
    ax_q.set_ylabel("Q(s,a,g)", fontsize=fontsize)
    ax_d.set_ylabel("|ag - g|", fontsize=fontsize)
    ax_d.set_xlabel("step t", fontsize=fontsize)
    ax_d.set_xlim(0, max(len(c.distance) for c in curves) - 1)
    if legend:
        ax_q.legend(fontsize=fontsize, loc="best", frameon=False)
    if all(np.all(np.isnan(c.q_value)) for c in curves):
        ax_q.text(0.5, 0.5, "no critic (Q = NaN)", ha="center", va="center", transform=ax_q.transAxes,
                  fontsize=fontsize + 1)


class ComparisonPlot:
    """Two stacked panels, Q and distance to goal, with every agent's curves of one
    episode; ``frame(step)`` -> (H, W, 3) uint8 with the cursor at ``step``.
    ``drawn`` holds what each line shows: {(panel, label): y values}, panel "Q" or "distance"."""

    def __init__(self, curves: list[Curves], threshold: float, width: int = 420, height: int = 330):
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure

        self.horizon = len(curves[0].q_value)
        fig = Figure(figsize=(width / 100, height / 100), dpi=100)
        canvas = FigureCanvasAgg(fig)
        axes = fig.subplots(2, 1, sharex=True)
        draw_comparison(axes, curves, threshold)
        for ax in axes:
            ax.tick_params(labelsize=6)
            ax.grid(alpha=0.3)
        fig.subplots_adjust(left=0.14, right=0.98, top=0.97, bottom=0.12, hspace=0.1)
        canvas.draw()
        self.image = np.asarray(canvas.buffer_rgba())[:, :, :3].copy()
        self.drawn = {(panel, line.get_label()): np.asarray(line.get_ydata(), dtype=np.float64)
                      for panel, ax in zip(("Q", "distance"), axes) for line in ax.get_lines()
                      if not line.get_label().startswith("_")}
        t = np.arange(self.horizon + 1)
        xs = axes[1].transData.transform(np.stack([t, np.zeros(len(t))], 1))[:, 0]
        self.cursor_x = np.clip(np.round(xs).astype(int), 0, self.image.shape[1] - 1)

    def frame(self, step: int) -> np.ndarray:
        """The plot with a vertical cursor at ``step`` (clipped to [0, T])."""
        return _with_cursor(self.image, self.cursor_x[int(np.clip(step, 0, self.horizon))])

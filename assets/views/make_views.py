"""Re-make the shipped replays in assets/views/ and a PNG picture of each, in one command:

    MUJOCO_GL=egl python assets/views/make_views.py            # all of them
    MUJOCO_GL=egl python assets/views/make_views.py hindsight_episode pick_and_place   # some

Needs /usr/bin/chromium and playwright for the pictures (see environment.md); software
WebGL takes a minute or more per picture on a busy machine.

- ``pick_and_place.html`` / ``.png``: the shipped FetchPickAndPlace agent, 3 episodes
  recorded with seed 0, episode 1 with its `future` hindsight goals (k = 4), as notebook 4
  exports it; the picture shows step 18, in the middle of the lift.
- ``hindsight_episode.html`` / ``.png``: 20 uniformly random FetchReach episodes (actions
  from np.random.default_rng(0), reset seeds 100-119), episode 0 with the goals of all four
  strategies (k = 4), as notebook 2 exports it; the picture shows step 30.
- ``viewer.png``: the live viewer of the shipped FetchPickAndPlace agent at episode 0,
  step 30 (the README's picture).
- ``compare.html`` / ``.png``: the shipped FetchPickAndPlace agent (A) beside the report's
  recipe before training (B: ``her_preset(..., "report")``, torch seed 0), 3 episodes
  recorded with seed 0 for both, episode 1, as notebook 4 exports it; the picture is the
  MuJoCo camera of A and of B at step 30, side by side.

The pictures are for where an IFrame of the .html shows nothing (GitHub, nbviewer).
"""

import os
import sys
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np  # noqa: E402

from her_lab.record import Recording, record_episodes  # noqa: E402
from her_lab.viewer import ReplayViewer, export_html  # noqa: E402
from her_lab.viewer.browser import screenshot_page  # noqa: E402

HERE = Path(__file__).resolve().parent
CHECKPOINT = HERE.parent / "checkpoints" / "FetchPickAndPlace-v4.pt"


class RandomActions:
    """Uniform actions in [-1, 1] from one generator, drawn in order; no critic."""

    def __init__(self, seed: int):
        self.rng = np.random.default_rng(seed)

    def act(self, obs: np.ndarray, goal: np.ndarray) -> np.ndarray:
        return self.rng.uniform(-1.0, 1.0, size=(len(obs), 4)).astype(np.float32)

    def q_value(self, obs: np.ndarray, goal: np.ndarray, act: np.ndarray | None = None) -> np.ndarray:
        return np.full(len(obs), np.nan, dtype=np.float32)


def _export(recording: Recording, name: str, episode: int, hindsight: tuple[str, ...], step: int) -> None:
    html = export_html(recording, HERE / f"{name}.html", episode=episode, hindsight=hindsight, k=4)
    png = screenshot_page(html.as_uri(), HERE / f"{name}.png", seconds=(step + 0.5) * recording.dt)
    print(f"wrote {html} ({html.stat().st_size / 1e6:.1f} MB) and {HERE / f'{name}.png'} {png.shape[1]}x{png.shape[0]}")


def pick_and_place() -> None:
    _export(record_episodes(CHECKPOINT, episodes=3, seed=0), "pick_and_place", 1, ("future",), 18)


def hindsight_episode() -> None:
    recording = record_episodes(RandomActions(0), "FetchReach-v4", episodes=20, seed=100)
    _export(recording, "hindsight_episode", 0, ("final", "future", "episode", "random"), 30)


COMPARE_LABELS = ("FetchPickAndPlace-v4.pt (shipped)", "report recipe (untrained)")


def compare() -> None:
    import torch

    from her_lab import her_preset
    from her_lab.agents import agent_for_env
    from her_lab.record import record_pair

    torch.manual_seed(0)
    untrained, _ = agent_for_env(her_preset("FetchPickAndPlace-v4", "report"), "FetchPickAndPlace-v4")
    a, b = record_pair(CHECKPOINT, untrained, episodes=3, seed=0)
    html = export_html(a, HERE / "compare.html", episode=1, hindsight=(), compare=b, labels=COMPARE_LABELS)
    _camera_pair(a, b, 1, 30, HERE / "compare.png")
    print(f"wrote {html} ({html.stat().st_size / 1e6:.1f} MB) and {HERE / 'compare.png'}")


def _camera_pair(a: Recording, b: Recording, episode: int, step: int, path: Path) -> None:
    """The MuJoCo camera at ``step`` of ``episode`` for A and for B, side by side, titled.
    (Two robots in one viser page take software WebGL longer than a busy machine allows.)"""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from her_lab.envs import make_env
    from her_lab.record import restore_state
    from her_lab.viewer.camera import OffscreenCamera

    env = make_env(a.env_id)
    env.reset(seed=a.seed)
    cam = OffscreenCamera(env.unwrapped.model, 480, 480)
    fig, axes = plt.subplots(1, 2, figsize=(9.6, 5.0), dpi=100, constrained_layout=True)
    try:
        for ax, side, name, rec in zip(axes, "AB", COMPARE_LABELS, (a, b)):
            restore_state(env, rec, episode, step)
            ax.imshow(cam.render(env.unwrapped.data))
            outcome = "success" if rec.success_at_end[episode] else "failure"
            ax.set_title(f"{side}: {name}, episode {episode} ({outcome}), step {step}", fontsize=10)
            ax.axis("off")
        fig.savefig(path)
    finally:
        plt.close(fig)
        cam.close()
        env.close()


def viewer() -> None:
    from her_lab import runs
    from her_lab.agents import load_goal_agent

    recording = record_episodes(CHECKPOINT, episodes=3, seed=0)
    agent = load_goal_agent(runs.load_checkpoint(CHECKPOINT, "FetchPickAndPlace-v4"))
    with ReplayViewer(recording, agent=agent, port=0) as v:
        v.set_episode(0)
        v.set_step(30)
        screenshot_page(v.url, HERE / "viewer.png", viewport={"width": 1400, "height": 850})
    print(f"wrote {HERE / 'viewer.png'}")


VIEWS = {"pick_and_place": pick_and_place, "hindsight_episode": hindsight_episode, "viewer": viewer,
         "compare": compare}

if __name__ == "__main__":
    names = sys.argv[1:] or list(VIEWS)
    unknown = sorted(set(names) - set(VIEWS))
    if unknown:
        sys.exit(f"unknown views {unknown}; choose from {sorted(VIEWS)}")
    for name in names:
        VIEWS[name]()

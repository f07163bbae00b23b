"""Watch a training run learn: each time the run writes its checkpoint (the end of an epoch),
record a few test episodes of that agent and show them in the open viewer.

    her-lab view runs/pnp          # while `her-lab train ... --run-dir runs/pnp` runs

The episodes start from the same states and goals every epoch (reset seeds seed+e), so what
changes between two replays is the agent alone. The recording is made in the viewer's
process, once per epoch: a few episodes of greedy actions, a small cost next to the epoch's
updates (`python -m benchmarks.follow_overhead` measures it).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol

from her_lab import runs
from her_lab.agents import load_goal_agent
from her_lab.goal_agent import GoalAgent
from her_lab.record import Recording, record_episodes
from her_lab.viewer.watch import FileWatcher


class ReplayPanel(Protocol):
    """What the follower needs of a viewer (``ReplayViewer`` has it): new episodes, a status line."""

    def reload_recording(self, recording: Recording, agent: Any = None) -> None: ...

    def set_status(self, text: str) -> None: ...


@dataclass
class EpochReplay:
    """The agent of one epoch's checkpoint and its episodes on the fixed test goals."""

    epoch: int
    env_steps: int
    test_success: float | None  # the run's own test at that epoch (metrics.csv), None if absent
    agent: GoalAgent
    recording: Recording

    @property
    def status(self) -> str:
        test = "" if self.test_success is None else f" · the run's test success {self.test_success:.2f}"
        won = int(self.recording.success_at_end.sum())
        return (f"run at epoch **{self.epoch}** · {self.env_steps:,} env steps{test} · "
                f"these {self.recording.n_episodes} episodes: {won} reached the goal")


def check_run_dir(run_dir: Path) -> None:
    """Raise ValueError (with what to do) unless ``run_dir`` is a `her-lab train` run directory."""
    if not run_dir.is_dir():
        raise ValueError(f"{run_dir} is not a folder; give the --run-dir of a `her-lab train` run")
    if not runs.is_run_dir(run_dir):
        raise ValueError(f"{run_dir} holds no {runs.CONFIG} or {runs.CHECKPOINT}: not a run directory; give the "
                         "--run-dir of a `her-lab train` run")


def replay_epoch(run_dir: Path, episodes: int = 3, seed: int = 0) -> EpochReplay:
    """Load run_dir's checkpoint and record ``episodes`` greedy test episodes of its agent.
    Raises runs.CheckpointError for a missing, corrupt or non-HER checkpoint."""
    ckpt = runs.load_checkpoint(run_dir / runs.CHECKPOINT)
    agent = load_goal_agent(ckpt)
    rows = ckpt.get("metrics") or []
    test = rows[-1].get("test_success") if rows else None
    recording = record_episodes(agent, ckpt["env_id"], episodes, seed)
    return EpochReplay(int(ckpt["progress"]["epoch"]), int(ckpt["progress"]["env_steps"]),
                       None if test is None else float(test), agent, recording)


class RunFollower:
    """Watch ``run_dir``'s checkpoint (``FileWatcher``, every ``interval`` seconds); on a new one,
    show its EpochReplay in ``viewer`` (every open browser switches to it)."""

    def __init__(self, viewer: ReplayPanel, run_dir: Path, episodes: int = 3, seed: int = 0,
                 interval: float = 2.0):
        self.viewer, self.run_dir, self.episodes, self.seed = viewer, Path(run_dir), episodes, seed
        self.epoch: int | None = None  # the epoch on screen
        self.replays = 0  # how many epochs have been shown
        self.watcher = FileWatcher(self.run_dir / runs.CHECKPOINT, self._replay, interval, report=viewer.set_status,
                                   errors=(runs.CheckpointError, OSError), retry=True)

    def show(self, replay: EpochReplay) -> None:
        """Put ``replay`` on screen: its episodes, its agent (Q landscape, what-if) and the status line."""
        self.viewer.reload_recording(replay.recording, agent=replay.agent)
        self.viewer.set_status(replay.status)
        self.epoch, self.replays = replay.epoch, self.replays + 1

    def poll(self) -> bool:
        """Show the run's checkpoint if it changed since the last poll; True if it did. A checkpoint
        that cannot be read (replaced while being read, say) is said in the status line, and retried."""
        return self.watcher.poll()

    def start(self) -> "RunFollower":
        self.watcher.start()
        return self

    def stop(self) -> None:
        self.watcher.stop()

    def _replay(self, checkpoint: Path) -> None:
        self.show(replay_epoch(self.run_dir, self.episodes, self.seed))


__all__ = ["EpochReplay", "RunFollower", "check_run_dir", "replay_epoch"]

"""`her-lab view RUN_DIR`: the viewer follows a training run, one replay per new checkpoint."""

from __future__ import annotations

import json
import os

os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np
import pytest

from her_lab import runs
from her_lab.cli import main
from her_lab.config import her_preset
from her_lab.train_her import train_her
from her_lab.viewer import ReplayViewer
from her_lab.viewer.follow import RunFollower, check_run_dir, replay_epoch
from tests.helpers import wait_for


def tiny(epochs: int):
    return her_preset("FetchReach-v4").replace(epochs=epochs, cycles=1, episodes_per_cycle=2, workers=1, n_batches=5,
                                               batch_size=64, test_episodes=2)


def train(run_dir, epochs: int) -> None:
    train_her("FetchReach-v4", tiny(epochs), seed=0, run_dir=run_dir, resume=(run_dir / runs.CHECKPOINT).exists(),
              progress=False)


@pytest.mark.slow  # trains a tiny run
def test_each_new_checkpoint_is_replayed_on_the_same_goals(tmp_path) -> None:
    train(tmp_path, epochs=1)
    first = replay_epoch(tmp_path, episodes=2, seed=3)
    assert (first.epoch, first.env_steps, first.recording.n_episodes) == (1, 100, 2)
    assert first.test_success == runs.read_metrics(tmp_path / runs.METRICS)[-1]["test_success"]
    with ReplayViewer(first.recording, agent=first.agent, port=0, camera=False) as viewer:
        follower = RunFollower(viewer, tmp_path, episodes=2, seed=3)
        follower.show(first)
        assert "epoch **1**" in viewer.status and viewer._gui["status"].content == viewer.status
        assert not follower.poll(), "nothing new: the checkpoint on screen is the run's last"

        train(tmp_path, epochs=2)
        assert follower.poll() and follower.epoch == 2 and follower.replays == 2
        assert "epoch **2**" in viewer.status and "200 env steps" in viewer.status
        # the same start states and goals, another agent's actions
        np.testing.assert_array_equal(viewer.recording.g, first.recording.g)
        np.testing.assert_array_equal(viewer.recording.obs[:, 0], first.recording.obs[:, 0])
        assert not np.array_equal(viewer.recording.act, first.recording.act)
        # the Q landscape now asks the new agent
        q = viewer.callbacks.q_landscape(viewer.recording.obs[0, 0], viewer.recording.g[:1, 0])
        expected = replay_epoch(tmp_path, episodes=2, seed=3).agent.q_value(
            viewer.recording.obs[0, :1], viewer.recording.g[:1, 0])
        np.testing.assert_allclose(q, expected, rtol=1e-5)


@pytest.mark.slow  # trains a tiny run
def test_a_broken_checkpoint_keeps_the_replay_and_is_retried(tmp_path) -> None:
    train(tmp_path, epochs=1)
    first = replay_epoch(tmp_path, episodes=1)
    with ReplayViewer(first.recording, port=0, camera=False) as viewer:
        follower = RunFollower(viewer, tmp_path, episodes=1)
        follower.show(first)
        good = (tmp_path / runs.CHECKPOINT).read_bytes()
        (tmp_path / runs.CHECKPOINT).write_bytes(good[: len(good) // 2])  # a copy cut short
        assert not follower.poll()
        assert "could not read" in viewer.status and viewer.recording is first.recording
        (tmp_path / runs.CHECKPOINT).write_bytes(good)
        assert follower.poll() and follower.epoch == 1


@pytest.mark.slow  # trains a tiny run
def test_the_follower_thread_switches_the_viewer_while_the_run_trains(tmp_path) -> None:
    train(tmp_path, epochs=1)
    first = replay_epoch(tmp_path, episodes=1)
    with ReplayViewer(first.recording, port=0, camera=False) as viewer:
        follower = RunFollower(viewer, tmp_path, episodes=1, interval=0.05).start()
        try:
            train(tmp_path, epochs=3)
            assert wait_for(lambda: follower.epoch == 3, timeout=60), viewer.status
        finally:
            follower.stop()


def test_what_is_not_a_run_directory_is_a_clear_error(tmp_path, capsys) -> None:
    with pytest.raises(ValueError, match="not a run directory"):
        check_run_dir(tmp_path)
    with pytest.raises(ValueError, match="not a folder"):
        check_run_dir(tmp_path / "missing")
    assert main(["view", str(tmp_path)]) == 2
    assert "not a run directory" in capsys.readouterr().err

    pendulum = tmp_path / "pendulum"
    pendulum.mkdir()
    (pendulum / runs.CONFIG).write_text(json.dumps({"algo": "ddpg", "env_id": "Pendulum-v1"}))
    assert main(["view", str(pendulum)]) == 2
    assert "goal env" in capsys.readouterr().err
    assert main(["view", str(pendulum), "--export-html", str(tmp_path / "x.html")]) == 2
    assert "replay one agent" in capsys.readouterr().err

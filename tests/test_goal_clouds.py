"""The buffer's goal clouds (her_lab.goal_clouds): where each strategy's goals come from,
their rewards, the loaders of resume states and recordings, and the picture."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from her_lab import runs
from her_lab.cli import _buffer_file
from her_lab.config import her_preset
from her_lab.envs import make_env, reward_function
from her_lab.goal_clouds import StoredEpisodes, cloud_rows, goal_cloud, goal_clouds, load_stored_episodes
from her_lab.plots import plot_goal_clouds
from her_lab.record import Recording, RecordingError, record_episodes
from her_lab.task_metrics import MOVED_METRES, goal_travel
from her_lab.train_her import train_her

PUSH_AGENT = Path(__file__).resolve().parents[1] / "assets" / "checkpoints" / "FetchPush-v4.pt"


@pytest.fixture(scope="module")
def pushed() -> Recording:
    """Three episodes of the shipped Push agent: the object moves (it is pushed to the goal)."""
    from her_lab.agents import load_goal_agent

    agent = load_goal_agent(runs.load_checkpoint(PUSH_AGENT))
    return record_episodes(agent, "FetchPush-v4", episodes=3, seed=0)


@pytest.fixture(scope="module")
def reward_fn():
    env = make_env("FetchPush-v4")
    yield reward_function(env)
    env.close()


def test_final_goals_are_one_per_episode_its_last_achieved_goal(pushed: Recording, reward_fn) -> None:
    ag = pushed.ag
    cloud = goal_cloud(ag, "final", 4, reward_fn, np.random.default_rng(0))
    assert len(cloud) == pushed.n_episodes * pushed.horizon * 4
    np.testing.assert_array_equal(cloud.goals, ag[cloud.episode, -1])  # g' = ag_T of the same episode
    assert cloud.distinct == pushed.n_episodes


def test_future_goals_come_from_later_steps_of_the_same_episode(pushed: Recording, reward_fn) -> None:
    ag, T = pushed.ag, pushed.horizon
    cloud = goal_cloud(ag, "future", 4, reward_fn, np.random.default_rng(0))
    assert (cloud.goal_episode == cloud.episode).all()
    assert (cloud.goal_step > cloud.t).all() and (cloud.goal_step <= T).all()
    assert (cloud.goal_step == cloud.t + 1).any() and (cloud.goal_step == T).any()
    np.testing.assert_array_equal(cloud.goals, ag[cloud.goal_episode, cloud.goal_step])


def test_random_goals_come_from_other_episodes(pushed: Recording, reward_fn) -> None:
    ag = pushed.ag
    cloud = goal_cloud(ag, "random", 4, reward_fn, np.random.default_rng(0))
    np.testing.assert_array_equal(cloud.goals, ag[cloud.goal_episode, cloud.goal_step])
    other = cloud.goal_episode != cloud.episode
    assert 0.55 < other.mean() < 0.8  # uniform over 3 stored episodes: 2/3 from another one
    assert set(cloud.goal_episode.tolist()) == set(range(pushed.n_episodes))


def test_rewards_are_recomputed_from_the_next_achieved_goal(pushed: Recording, reward_fn) -> None:
    ag = pushed.ag
    for strategy in ("final", "future", "random"):
        cloud = goal_cloud(ag, strategy, 2, reward_fn, np.random.default_rng(1))
        np.testing.assert_array_equal(cloud.reward, reward_fn(ag[cloud.episode, cloud.t + 1], cloud.goals, None))
        assert set(np.unique(cloud.reward).tolist()) <= {-1.0, 0.0}


def test_future_carries_signal_and_random_does_not(pushed: Recording, reward_fn) -> None:
    assert (goal_travel(pushed.ag) > MOVED_METRES).any()  # the object moves in this recording
    clouds = goal_clouds(StoredEpisodes.from_recording(pushed), 4, reward_fn, np.random.default_rng(0))
    future, random = clouds["future"].reached_share, clouds["random"].reached_share
    assert future > random + 0.3, (future, random)
    assert clouds["final"].area < clouds["future"].area  # one point per episode covers less of the table
    rows = {r["strategy"]: r for r in cloud_rows(clouds)}
    assert list(rows) == ["final", "future", "episode", "random"] and rows["final"]["distinct"] == 3


def test_max_transitions_samples_and_subsample_caps(reward_fn) -> None:
    ag = np.random.default_rng(0).uniform(size=(10, 51, 3))
    cloud = goal_cloud(ag, "episode", 3, reward_fn, np.random.default_rng(0), max_transitions=100)
    assert len(cloud) == 300 and len(set(zip(cloud.episode.tolist(), cloud.t.tolist()))) == 100
    small = cloud.subsample(40, np.random.default_rng(0))
    assert len(small) == 40 and all(any((g == cloud.goals).all(1)) for g in small.goals)
    with pytest.raises(ValueError, match="unknown goal strategy"):
        goal_cloud(ag, "fancy", 3, reward_fn, np.random.default_rng(0))


@pytest.mark.slow  # trains a tiny run
def test_stored_episodes_of_a_resume_state_are_its_replay_buffer(tmp_path) -> None:
    cfg = her_preset("FetchReach-v4").replace(epochs=1, cycles=1, episodes_per_cycle=2, workers=1, n_batches=1,
                                              batch_size=32, test_episodes=1)
    train_her("FetchReach-v4", cfg, seed=0, run_dir=tmp_path, progress=False)
    state_path = tmp_path / runs.RESUME_STATE.format(epoch=1)
    stored = load_stored_episodes(state_path)
    buffer = runs.load_resume_state(state_path)["buffer"]
    assert stored.env_id == "FetchReach-v4" and stored.n_episodes == 2 and stored.horizon == 50
    np.testing.assert_array_equal(stored.ag, buffer["ag"])
    np.testing.assert_array_equal(stored.g, buffer["g"][:, 0])
    with pytest.raises(runs.CheckpointError, match="is a her_lab checkpoint .*not a resume state"):
        load_stored_episodes(tmp_path / runs.CHECKPOINT)
    # `her-lab view RUN_DIR/checkpoint.pt --buffer` reads the resume state its checkpoint names
    assert _buffer_file(tmp_path / runs.CHECKPOINT) == _buffer_file(tmp_path) == state_path


@pytest.mark.parametrize("content", [b"", b"not a pickle at all", b"PK\x03\x04 broken zip"])
def test_a_wrong_file_is_refused_with_a_clear_message(content: bytes, tmp_path) -> None:
    junk = tmp_path / "resume_state-0003.pt"
    junk.write_bytes(content)
    with pytest.raises(runs.CheckpointError, match="not a her_lab resume state, or it is corrupt"):
        load_stored_episodes(junk)
    (tmp_path / "rec.npz").write_bytes(content)
    with pytest.raises(RecordingError, match="not an .npz recording|corrupt"):
        load_stored_episodes(tmp_path / "rec.npz")
    with pytest.raises(runs.CheckpointError, match="does not exist"):
        load_stored_episodes(tmp_path / "resume_state-0009.pt")


def test_a_foreign_pickle_is_not_a_resume_state(tmp_path) -> None:
    import torch

    torch.save({"epoch": 1, "weights": torch.zeros(3)}, tmp_path / "resume_state-0001.pt")
    with pytest.raises(runs.CheckpointError, match="not a her_lab resume state \\(it needs the keys"):
        load_stored_episodes(tmp_path / "resume_state-0001.pt")


def test_recordings_load_as_stored_episodes_and_the_picture_has_a_panel_per_strategy(
        pushed: Recording, reward_fn, tmp_path) -> None:
    stored = load_stored_episodes(pushed.save(tmp_path / "pushed.npz"))
    np.testing.assert_array_equal(stored.ag, pushed.ag)
    np.testing.assert_array_equal(stored.g, pushed.g[:, 0])
    clouds = goal_clouds(stored, 4, reward_fn, np.random.default_rng(0))
    fig = plot_goal_clouds(clouds, stored.g, tmp_path / "clouds.png", max_points=100)
    assert [ax.get_title().split(":")[0] for ax in fig.axes] == ["final", "future", "episode", "random"]
    assert all(len(ax.collections[0].get_offsets()) == min(100, len(clouds[ax.get_title().split(":")[0]]))
               for ax in fig.axes)
    assert (tmp_path / "clouds.png").stat().st_size > 10_000

import numpy as np
import pytest

from her_lab.buffers import EpisodeBuffer, ReplayBuffer


def test_replay_wraps_around_oldest_first():
    buf = ReplayBuffer(1, 1, capacity=3)
    for i in range(5):
        buf.add(np.array([i]), np.array([0.0]), float(i), np.array([i + 1]), i == 4)
    assert len(buf) == 3
    assert sorted(buf.reward.tolist()) == [2.0, 3.0, 4.0]  # 0 and 1 were overwritten
    assert buf.ptr == 2
    assert buf.terminated[1] == 1.0


def test_replay_sampling_is_uniform_and_consistent(rng):
    buf = ReplayBuffer(2, 1, capacity=100)
    for i in range(10):
        buf.add(np.array([i, i]), np.array([i]), float(i), np.array([i + 1, i + 1]), False)
    batch = buf.sample(5000, rng)
    assert set(batch["reward"].astype(int)) == set(range(10))
    assert np.allclose(batch["next_obs"][:, 0], batch["obs"][:, 0] + 1)
    counts = np.bincount(batch["reward"].astype(int))
    assert counts.min() > 400


def test_replay_state_round_trip_and_the_older_reward_key():
    buf = ReplayBuffer(1, 1, capacity=4)
    for i in range(3):
        buf.add(np.array([i]), np.array([0.5]), float(-i), np.array([i + 1]), False)
    state = buf.state_dict()
    older = {("rew" if k == "reward" else k): v for k, v in state.items()}  # as saved before the rename
    for saved in (state, older):
        other = ReplayBuffer(1, 1, capacity=4)
        other.load_state_dict(saved)
        assert len(other) == 3 and other.ptr == 3
        assert np.array_equal(other.reward, buf.reward) and np.array_equal(other.obs, buf.obs)


def test_replay_empty_sample_error(rng):
    with pytest.raises(RuntimeError, match="empty"):
        ReplayBuffer(1, 1, 10).sample(1, rng)


def _episodes(n, T=4, start=0):
    e = np.arange(start, start + n, dtype=np.float32)[:, None, None]
    return {"obs": np.broadcast_to(e, (n, T + 1, 2)).copy(), "ag": np.broadcast_to(e, (n, T + 1, 3)).copy(),
            "g": np.broadcast_to(e, (n, T, 3)).copy(), "act": np.broadcast_to(e, (n, T, 1)).copy()}


def test_episode_buffer_ring():
    buf = EpisodeBuffer(2, 3, 1, horizon=4, capacity_transitions=12)  # 3 episodes
    assert buf.max_episodes == 3
    buf.store(_episodes(2))
    slots = buf.store(_episodes(2, start=2))
    assert slots.tolist() == [2, 0]
    assert buf.n_episodes == 3 and len(buf) == 12 and buf.episodes_seen == 4
    assert sorted(buf.act[:, 0, 0].tolist()) == [1.0, 2.0, 3.0]  # episode 0 overwritten


def test_episode_buffer_state_round_trip():
    buf = EpisodeBuffer(2, 3, 1, horizon=4, capacity_transitions=40)
    buf.store(_episodes(3))
    other = EpisodeBuffer(2, 3, 1, horizon=4, capacity_transitions=40)
    other.load_state_dict(buf.state_dict())
    assert other.n_episodes == 3 and other.ptr == buf.ptr
    assert np.array_equal(other.ag[:3], buf.ag[:3])


def test_episode_buffer_rejects_wrong_horizon():
    buf = EpisodeBuffer(2, 3, 1, horizon=5, capacity_transitions=50)
    with pytest.raises(ValueError, match="steps"):
        buf.store(_episodes(1, T=4))

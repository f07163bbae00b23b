"""Recordings: exact state restore, save/load, bad files; and what the viewer computes from
them (viewer.analysis): hindsight markers, rollouts from a recorded state, agent callbacks."""

from __future__ import annotations

import dataclasses
import json
import os
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np
import pytest

from her_lab.envs import make_env
from her_lab.her import GoalStrategy, candidate_goals
from her_lab.record import FORMAT, Recording, RecordingError, record_episodes, restore_state
from her_lab.viewer.analysis import AgentCallbacks, agent_callbacks, hindsight_markers, rollout_from

ENV_ID = "FetchPush-v4"


@pytest.fixture(scope="module")
def rec() -> Recording:
    return record_episodes("random", ENV_ID, episodes=2, seed=0)


@pytest.fixture(scope="module")
def env():
    e = make_env(ENV_ID)
    e.reset(seed=0)
    yield e
    e.close()


def test_recording_shapes(rec: Recording) -> None:
    T = rec.horizon
    assert (rec.n_episodes, T) == (2, 50)
    assert rec.qpos.shape[:2] == rec.sim_state.shape[:2] == rec.obs.shape[:2] == (2, T + 1)
    assert rec.act.shape == (2, T, 4) and rec.reward.shape == rec.success.shape == (2, T)
    assert np.isnan(rec.q_value).all(), "the random policy has no critic"
    assert rec.has_object and rec.source == "random" and rec.seed == 0
    np.testing.assert_allclose(rec.grip_pos, rec.obs[..., :3])


@pytest.mark.parametrize("step", [0, 1, 17, 49, 50])
def test_restore_recomputes_the_stored_observations(rec: Recording, env, step: int) -> None:
    for e in range(rec.n_episodes):
        restore_state(env, rec, e, step)
        obs = env.unwrapped._get_obs()
        assert np.allclose(obs["observation"], rec.obs[e, step], atol=1e-8)
        assert np.allclose(obs["achieved_goal"], rec.ag[e, step], atol=1e-8)
        assert np.allclose(obs["desired_goal"], rec.g[e, step], atol=1e-8)


def test_restore_then_step_continues_the_recording_exactly(rec: Recording, env) -> None:
    for t in (0, 23, 49):
        restore_state(env, rec, 1, t)
        obs = env.unwrapped.step(rec.act[1, t])[0]
        assert np.allclose(obs["observation"], rec.obs[1, t + 1], atol=1e-8)


def test_restore_from_named_fields_without_the_full_state(rec: Recording, env) -> None:
    """Old or foreign sim_state sizes fall back to qpos/qvel/act/mocap/time."""
    lean = dataclasses.replace(rec, sim_state=np.zeros(rec.sim_state.shape[:2] + (1,)))
    restore_state(env, lean, 0, 30)
    assert np.allclose(env.unwrapped._get_obs()["observation"], rec.obs[0, 30], atol=1e-8)
    assert env.unwrapped.data.time == pytest.approx(rec.time[0, 30])


def test_restore_rejects_bad_indices_and_envs(rec: Recording, env) -> None:
    with pytest.raises(IndexError):
        restore_state(env, rec, 2, 0)
    with pytest.raises(IndexError):
        restore_state(env, rec, 0, 51)
    reach = make_env("FetchReach-v4")
    reach.reset(seed=0)
    with pytest.raises(RecordingError, match="nq"):
        restore_state(reach, rec, 0, 0)


def test_save_load_round_trip(rec: Recording, tmp_path) -> None:
    path = rec.save(tmp_path / "rec.npz")
    assert path == tmp_path / "rec.npz" and path.is_file()
    back = Recording.load(path)
    for f in dataclasses.fields(Recording):
        a, b = getattr(rec, f.name), getattr(back, f.name)
        if isinstance(a, np.ndarray):
            np.testing.assert_array_equal(a, b, err_msg=f.name)
        else:
            assert a == b, f.name
    meta = json.loads(str(np.load(path)["meta"]))
    assert meta["format"] == FORMAT and meta["env_id"] == ENV_ID and meta["seed"] == 0


_NAMES_BEFORE_V3 = {"ag": "achieved_goal", "g": "desired_goal", "act": "actions", "reward": "rewards",
                    "q_value": "q_values"}


def test_a_version_1_file_loads_with_act_as_mj_act(rec: Recording, tmp_path) -> None:
    """Format 1 called MuJoCo's actuator activation ``act`` (and the policy's ``actions``); they
    load as ``mj_act`` and ``act``."""
    arrays = {_NAMES_BEFORE_V3.get(name, name): getattr(rec, name)
              for name in ("qpos", "qvel", "mocap_pos", "mocap_quat", "time", "sim_state", "obs", "ag", "g",
                           "grip_pos", "act", "reward", "success", "q_value")}
    old = rec.mj_act + 1.0  # distinct values, to see they land in mj_act
    np.savez(tmp_path / "v1.npz", meta=np.array(json.dumps(rec.metadata() | {"format_version": 1})), act=old,
             **arrays)
    back = Recording.load(tmp_path / "v1.npz")
    np.testing.assert_array_equal(back.mj_act, old)
    np.testing.assert_array_equal(back.act, rec.act)
    np.testing.assert_array_equal(back.ag, rec.ag)
    saved = np.load(rec.save(tmp_path / "v3.npz"))
    assert {"mj_act", "act", "ag", "g", "reward", "q_value"} <= set(saved.files)
    assert json.loads(str(saved["meta"]))["format_version"] == 3


def test_a_version_2_file_loads_with_the_episode_names_of_now(rec: Recording, tmp_path) -> None:
    """Format 2 spelled the episode's arrays as gymnasium does (``achieved_goal``, ``actions``, ...)."""
    arrays = {_NAMES_BEFORE_V3.get(name, name): getattr(rec, name)
              for name in ("qpos", "qvel", "mj_act", "mocap_pos", "mocap_quat", "time", "sim_state", "obs", "ag",
                           "g", "grip_pos", "act", "reward", "success", "q_value")}
    np.savez(tmp_path / "v2.npz", meta=np.array(json.dumps(rec.metadata() | {"format_version": 2})), **arrays)
    back = Recording.load(tmp_path / "v2.npz")
    for name in ("ag", "g", "act", "reward", "q_value", "mj_act"):
        np.testing.assert_array_equal(getattr(back, name), getattr(rec, name), err_msg=name)


def test_load_errors_are_clear(rec: Recording, tmp_path) -> None:
    with pytest.raises(RecordingError, match="does not exist"):
        Recording.load(tmp_path / "missing.npz")
    (tmp_path / "text.npz").write_text("hello")
    with pytest.raises(RecordingError, match="not an .npz recording"):
        Recording.load(tmp_path / "text.npz")
    np.savez(tmp_path / "foreign.npz", x=np.arange(3))
    with pytest.raises(RecordingError, match="not a her_lab recording"):
        Recording.load(tmp_path / "foreign.npz")
    np.savez(tmp_path / "other.npz", meta=np.array(json.dumps({"format": "something.else"})))
    with pytest.raises(RecordingError, match="not a her_lab recording"):
        Recording.load(tmp_path / "other.npz")
    np.save(tmp_path / "array.npy", np.arange(3))
    with pytest.raises(RecordingError, match="single .npy array"):
        Recording.load(tmp_path / "array.npy")
    meta = rec.metadata() | {"format_version": 99}
    np.savez(tmp_path / "future.npz", meta=np.array(json.dumps(meta)))
    with pytest.raises(RecordingError, match="format 99"):
        Recording.load(tmp_path / "future.npz")
    np.savez(tmp_path / "cut.npz", meta=np.array(json.dumps(rec.metadata())), qpos=rec.qpos)
    with pytest.raises(RecordingError, match="missing arrays"):
        Recording.load(tmp_path / "cut.npz")


@pytest.mark.parametrize("strategy", ["final", "future", "episode", "random"])
def test_markers_equal_candidate_goals_for_the_same_seed(rec: Recording, env, strategy: str) -> None:
    reward_fn = env.unwrapped.compute_reward
    for t in (0, 12, 49):
        m = hindsight_markers(rec, 1, t, strategy, 6, np.random.default_rng(42), reward_fn)
        goals, steps = candidate_goals(rec.ag[1], t, strategy, 6, np.random.default_rng(42),
                                       other_episodes=rec.ag)
        np.testing.assert_array_equal(m.goals, goals)
        np.testing.assert_array_equal(m.source_steps, steps)
        expected = reward_fn(np.repeat(rec.ag[1, t + 1][None], 6, 0), goals, None)
        np.testing.assert_array_equal(m.reward, expected)
        assert set(np.unique(m.reward)) <= {0.0, -1.0}


def test_markers_at_the_final_state_and_for_none(rec: Recording, env) -> None:
    fn = env.unwrapped.compute_reward
    assert len(hindsight_markers(rec, 0, rec.horizon, "future", 4, np.random.default_rng(0), fn).goals) == 0
    assert len(hindsight_markers(rec, 0, 3, GoalStrategy.NONE, 4, np.random.default_rng(0), fn).goals) == 0


def test_future_marker_at_the_next_step_has_reward_zero(rec: Recording, env) -> None:
    """j = t+1 is the achieved goal of the transition itself: reward 0 by construction."""
    m = hindsight_markers(rec, 0, 48, "future", 64, np.random.default_rng(1), env.unwrapped.compute_reward)
    assert (m.reward[m.source_steps == 49] == 0).all() and (m.source_steps == 49).any()


class ReplayAgent:
    """Plays the recorded actions of one episode from a step on; Q = -|ag - g|."""

    def __init__(self, rec: Recording, episode: int, start: int):
        self.recorded, self.t = rec.act[episode], start

    def act(self, obs: np.ndarray, goal: np.ndarray) -> np.ndarray:
        a = self.recorded[min(self.t, len(self.recorded) - 1)]
        self.t += 1
        return np.repeat(a[None], len(obs), 0)

    def q_value(self, obs: np.ndarray, goal: np.ndarray, act: np.ndarray | None = None) -> np.ndarray:
        return -np.linalg.norm(obs[:, 3:6] - goal, axis=1)


def test_rollout_from_a_state_with_the_recorded_actions_replays_the_episode(rec: Recording, env) -> None:
    agent = ReplayAgent(rec, 1, 20)
    result = rollout_from(env, rec, 1, 20, rec.g[1, 20], agent.act)
    assert result.grip_pos.shape == (31, 3) and result.reward.shape == (30,)
    np.testing.assert_allclose(result.grip_pos, rec.grip_pos[1, 20:], atol=1e-8)
    np.testing.assert_allclose(result.ag, rec.ag[1, 20:], atol=1e-8)
    assert result.success_at_end == bool(rec.success_at_end[1])


def test_agent_policy_records_q_and_callbacks_work(rec: Recording) -> None:
    small = record_episodes(ReplayAgent(rec, 0, 0), ENV_ID, episodes=1, seed=0)
    assert small.source == "agent" and np.isfinite(small.q_value).all()
    np.testing.assert_allclose(small.act[0], rec.act[0])  # same actions, same seed
    cbs = agent_callbacks(ReplayAgent(rec, 0, 0), rec)
    assert isinstance(cbs, AgentCallbacks)
    goals = rec.ag[0, :5]
    q = cbs.q_landscape(rec.obs[0, 0], goals)
    np.testing.assert_allclose(q, -np.linalg.norm(rec.obs[0, 0, 3:6] - goals, axis=1), rtol=1e-6)
    what_if = cbs.what_if(0, 45, rec.g[0, 0] + 0.05)
    assert what_if.grip_pos.shape == (6, 3) and isinstance(what_if.success_at_end, bool)


def test_zero_policy_on_reach_has_no_object() -> None:
    reach = record_episodes("zero", "FetchReach-v4", episodes=1, seed=5)
    assert not reach.has_object and reach.object_pos(0) is None
    assert (reach.act == 0).all() and reach.obs.shape[2] == 10


def test_bad_policy_arguments() -> None:
    with pytest.raises(ValueError, match="env_id"):
        record_episodes("random")
    with pytest.raises(ValueError, match="positive"):
        record_episodes("random", ENV_ID, episodes=0)
    with pytest.raises(ValueError, match="policy must be"):
        record_episodes(object(), ENV_ID)


def test_record_from_a_checkpoint_path(tmp_path) -> None:
    """An untrained agent written as a checkpoint: the env id comes from it, Q is finite."""
    import torch

    from her_lab import runs
    from her_lab.agents import agent_for_env
    from her_lab.config import config_to_dict, her_preset

    torch.manual_seed(0)
    cfg = her_preset("FetchReach-v4")
    agent, dims = agent_for_env(cfg, "FetchReach-v4")
    ckpt = runs.make_checkpoint(algo="her", env_id="FetchReach-v4", config=config_to_dict(cfg), shapes=dims,
                                agent_state=agent.state_dict(), progress={}, metrics=[], seed=0, command="test")
    runs.atomic_torch_save(ckpt, tmp_path / runs.CHECKPOINT)
    rec = record_episodes(tmp_path, episodes=1, seed=2)
    assert rec.env_id == "FetchReach-v4" and rec.source.startswith("checkpoint:")
    assert np.isfinite(rec.q_value).all() and rec.q_value.shape == (1, 50)
    with pytest.raises(ValueError, match="trained on FetchReach-v4"):
        record_episodes(tmp_path, "FetchPush-v4", episodes=1)


# ------------------------------------------------------------------------------ two agents
def test_record_pair_gives_both_agents_the_same_starts_and_goals() -> None:
    from her_lab.record import record_pair

    a, b = record_pair("random", "zero", ENV_ID, episodes=2, seed=5)
    assert (a.env_id, b.env_id, a.seed, b.seed) == (ENV_ID, ENV_ID, 5, 5)
    np.testing.assert_array_equal(a.qpos[:, 0], b.qpos[:, 0])
    np.testing.assert_array_equal(a.g, b.g)
    assert not np.allclose(a.g[0, 0], a.g[1, 0]), "each episode has its own goal"
    assert (b.act == 0).all() and not (a.act == 0).all()
    assert not np.allclose(a.grip_pos[:, -1], b.grip_pos[:, -1]), "different policies, different episodes"


def test_mismatched_recordings_are_refused(rec: Recording) -> None:
    from her_lab.record import check_same_episodes, record_pair

    other_seed = record_episodes("zero", ENV_ID, episodes=2, seed=1)
    with pytest.raises(RecordingError, match="episode 0 of A and B has a different start state.*same seed"):
        check_same_episodes(rec, other_seed)
    moved_goal = dataclasses.replace(rec, g=rec.g + 0.01)
    with pytest.raises(RecordingError, match="different desired goal"):
        check_same_episodes(rec, moved_goal)
    with pytest.raises(RecordingError, match="A has 2 episodes of 50 steps, B 1 of 50"):
        check_same_episodes(rec, record_episodes("zero", ENV_ID, episodes=1, seed=0))
    with pytest.raises(RecordingError, match="A is of FetchPush-v4 and B of FetchReach-v4"):
        check_same_episodes(rec, record_episodes("zero", "FetchReach-v4", episodes=2, seed=0))
    shipped = Path(__file__).resolve().parents[1] / "assets" / "checkpoints"
    with pytest.raises(RecordingError, match="A is a FetchPickAndPlace-v4 agent and agent B a FetchPush-v4 agent"):
        record_pair(shipped / "FetchPickAndPlace-v4.pt", shipped / "FetchPush-v4.pt", episodes=1)

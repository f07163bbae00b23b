"""HER training end to end on FetchReach-v4: learning, checkpoints and resume."""

import numpy as np
import pytest

from her_lab import runs
from her_lab.agents import agent_for_env, load_goal_agent
from her_lab.buffers import EpisodeBuffer
from her_lab.config import her_preset
from her_lab.envs import make_env, make_vector_env, reward_function
from her_lab.rollout import evaluate_goal_policy, zero_policy
from her_lab.train_her import TEST_SEED_OFFSET, run_cycle, train_her


def tiny(**changes):
    base = her_preset("FetchReach-v4").replace(epochs=3, cycles=2, episodes_per_cycle=2, workers=1,
                                                n_batches=5, batch_size=64, test_episodes=2)
    return base.replace(**changes)


def _cycles(cfg, n=1):
    """Run n cycles of Figure 1.2 on FetchReach with spies on what the agent is given.

    Returns the agent, the buffer slots of the last cycle's episodes, the batches that
    reached ``update_normalizers`` and the ``terminal_step`` of every ``learn`` call."""
    agent, dims = agent_for_env(cfg, "FetchReach-v4")
    env = make_env("FetchReach-v4")
    reward_fn = reward_function(env)
    env.close()
    T = dims["horizon"]
    buffer = EpisodeBuffer(dims["obs_dim"], dims["goal_dim"], dims["act_dim"], T, cfg.buffer_size)
    normalised, terminal_steps = [], []
    real_update, real_learn = agent.update_normalizers, agent.learn
    agent.update_normalizers = lambda batch: (normalised.append(batch), real_update(batch))[1]
    agent.learn = lambda batch, terminal_step=None: (terminal_steps.append(terminal_step),
                                                     real_learn(batch, terminal_step))[1]
    envs = make_vector_env("FetchReach-v4", cfg.num_envs, 0, workers=1)
    rng = np.random.default_rng(0)
    try:
        for cycle in range(n):
            before = buffer.n_episodes
            run_cycle(agent, cfg, envs, buffer, reward_fn, rng, T, episode_seed=97 * cycle)
    finally:
        envs.close()
    return agent, np.arange(before, buffer.n_episodes), normalised, terminal_steps


@pytest.mark.parametrize("terminal_on_timeout,expected", [(False, None), (True, 49)])
def test_terminal_on_timeout_cuts_at_the_last_step_only(terminal_on_timeout, expected):
    """Guards: terminal_on_timeout wired wrongly in run_cycle (ignored, or the terminal flag
    on another step than T-1 = 49; by default no step is terminal)."""
    cfg = tiny(n_batches=3, terminal_on_timeout=terminal_on_timeout)
    *_, terminal_steps = _cycles(cfg)
    assert terminal_steps == [expected] * 3


def test_normalisers_learn_from_the_relabelled_goals_of_the_new_episodes():
    """Guards: run_cycle updating the normalisers from un-relabelled goals (the episodes'
    desired goals) or from another batch than every transition of the new episodes, relabelled
    as the learner will see them (a share k/(1+k) = 0.8 of hindsight goals)."""
    agent, slots, normalised, _ = _cycles(tiny(n_batches=1), n=2)
    first, second = normalised
    assert len(second.t) == len(slots) * 50 and set(second.episode.tolist()) == set(slots.tolist())
    assert 0.7 < second.relabelled.mean() < 0.9
    both = len(first.t) + len(second.t)
    goals, obs = np.concatenate([first.goal, second.goal]), np.concatenate([first.obs, second.obs])
    assert agent.g_norm.count == both and np.allclose(agent.g_norm.mean, goals.mean(0))
    assert agent.o_norm.count == both and np.allclose(agent.o_norm.mean, obs.mean(0))


@pytest.mark.slow
def test_resume_reproduces_an_uninterrupted_run(tmp_path):
    straight = train_her("FetchReach-v4", tiny(), seed=5, run_dir=tmp_path / "a", progress=False)
    train_her("FetchReach-v4", tiny(epochs=2), seed=5, run_dir=tmp_path / "b", progress=False)
    resumed = train_her("FetchReach-v4", tiny(), seed=5, run_dir=tmp_path / "b", resume=True, progress=False)
    assert [m["epoch"] for m in resumed.metrics] == [1, 2, 3]
    for a, b in zip(straight.metrics, resumed.metrics):
        for key in ("env_steps", "updates", "test_success", "critic_loss", "actor_loss", "mean_q"):
            assert a[key] == pytest.approx(b[key], rel=1e-6, abs=1e-9), key
    rows = runs.read_metrics(tmp_path / "b" / runs.METRICS)
    assert [r["epoch"] for r in rows] == [1.0, 2.0, 3.0]
    agent = load_goal_agent(runs.load_checkpoint(tmp_path / "b" / runs.CHECKPOINT, "FetchReach-v4"))
    obs, goal = np.zeros((1, 10)), np.zeros((1, 3))
    assert np.array_equal(agent.act(obs, goal), resumed.agent.act(obs, goal))


def test_metrics_carry_the_take_off_diagnostics(tmp_path):
    """Shares in [0, 1] and a Q spread; on Reach the achieved goal is the gripper, so it moves."""
    rows = train_her("FetchReach-v4", tiny(epochs=1), seed=0, run_dir=tmp_path, progress=False).metrics
    for row in rows + runs.read_metrics(tmp_path / runs.METRICS):
        assert 0 <= row["reached_share"] <= 1 and 0 <= row["achieved_moved"] <= 1 and row["q_std"] >= 0
        assert 0 <= row["air_reached_share"] <= row["reached_share"] and 0 <= row["achieved_lifted"] <= 1
    # future relabelling gives r = 0 at least when j = t+1 was drawn: the share is never nil
    assert rows[0]["reached_share"] > 0 and rows[0]["achieved_moved"] == 1.0


def test_resume_refuses_a_changed_config(tmp_path):
    train_her("FetchReach-v4", tiny(epochs=1), seed=0, run_dir=tmp_path, progress=False)
    with pytest.raises(runs.RunDirError, match="different config"):
        train_her("FetchReach-v4", tiny(epochs=2, k=2), seed=0, run_dir=tmp_path, resume=True, progress=False)


@pytest.mark.slow
def test_resume_accepts_the_same_env_layout_spelled_otherwise(tmp_path):
    # tiny() collects its 2 episodes in one round (envs_per_worker=0: 2 envs on 1 worker)
    train_her("FetchReach-v4", tiny(epochs=1, envs_per_worker=2), seed=0, run_dir=tmp_path, progress=False)
    resumed = train_her("FetchReach-v4", tiny(epochs=2), seed=0, run_dir=tmp_path, resume=True, progress=False)
    assert [m["epoch"] for m in resumed.metrics] == [1, 2]
    with pytest.raises(runs.RunDirError, match="different config"):  # rounds of one env: another run
        train_her("FetchReach-v4", tiny(epochs=3, envs_per_worker=1), seed=0, run_dir=tmp_path, resume=True,
                  progress=False)


def test_truncated_checkpoint_is_a_clear_error(tmp_path):
    train_her("FetchReach-v4", tiny(epochs=1), seed=0, run_dir=tmp_path, progress=False)
    data = (tmp_path / runs.CHECKPOINT).read_bytes()
    (tmp_path / "cut.pt").write_bytes(data[: len(data) // 2])
    with pytest.raises(runs.CheckpointError, match="corrupt or truncated"):
        runs.load_checkpoint(tmp_path / "cut.pt")


@pytest.mark.slow
def test_fetch_reach_learns(tmp_path):
    """The tuned preset, 2 workers: >= 0.9 deterministic success on 20 test episodes, far
    above what doing nothing achieves on the same test goals (some start already met)."""
    cfg = her_preset("FetchReach-v4").replace(epochs=6, test_episodes=20)
    seed = 1
    result = train_her("FetchReach-v4", cfg, seed=seed, run_dir=tmp_path, progress=False)
    last_two = result.metrics[-2:]
    assert max(m["test_success"] for m in last_two) >= 0.9
    # the do-nothing level on each of those epochs' test goals (train_her's test seeds)
    envs = make_vector_env("FetchReach-v4", cfg.num_envs, seed + 1, workers=1)
    try:
        idle = [evaluate_goal_policy(envs, zero_policy(4), 50, cfg.test_episodes,
                                     seed=TEST_SEED_OFFSET + seed * 1000 + m["epoch"] - 1)["success_rate"]
                for m in last_two]
    finally:
        envs.close()
    margins = [m["test_success"] - level for m, level in zip(last_two, idle)]
    assert max(margins) >= 0.6, f"test success {[m['test_success'] for m in last_two]}, doing nothing {idle}"


@pytest.mark.slow
def test_resume_from_checkpoint_alone(tmp_path):
    """A checkpoint without its replay buffer (as shipped in assets/) can still be continued."""
    train_her("FetchReach-v4", tiny(epochs=1), seed=2, run_dir=tmp_path, progress=False)
    (tmp_path / runs.RESUME_STATE.format(epoch=1)).unlink()
    resumed = train_her("FetchReach-v4", tiny(epochs=2), seed=2, run_dir=tmp_path, resume=True, progress=False)
    assert [m["epoch"] for m in resumed.metrics] == [1, 2]
    assert resumed.metrics[1]["env_steps"] == 2 * resumed.metrics[0]["env_steps"]


@pytest.mark.slow
def test_a_kill_between_the_two_writes_of_a_checkpoint_still_resumes(tmp_path, monkeypatch, capsys):
    """The buffer state of epoch 2 is written, then the run dies before checkpoint.pt says so."""
    train_her("FetchReach-v4", tiny(epochs=1), seed=3, run_dir=tmp_path, progress=False)
    real_save = runs.atomic_torch_save

    def dies_at_the_checkpoint(obj, path):
        if path.name == runs.CHECKPOINT:
            raise SystemExit("killed")  # (BaseException: like a SIGKILL, nothing after it runs)
        real_save(obj, path)

    monkeypatch.setattr(runs, "atomic_torch_save", dies_at_the_checkpoint)
    with pytest.raises(SystemExit):
        train_her("FetchReach-v4", tiny(epochs=2), seed=3, run_dir=tmp_path, resume=True, progress=False)
    assert sorted(p.name for p in tmp_path.glob("resume_state*.pt")) == ["resume_state-0001.pt",
                                                                          "resume_state-0002.pt"]
    monkeypatch.setattr(runs, "atomic_torch_save", real_save)
    capsys.readouterr()
    resumed = train_her("FetchReach-v4", tiny(epochs=2), seed=3, run_dir=tmp_path, resume=True, progress=False)
    assert "empty replay buffer" not in capsys.readouterr().err  # epoch 1's buffer was found
    assert [m["epoch"] for m in resumed.metrics] == [1, 2]
    assert [p.name for p in tmp_path.glob("resume_state*.pt")] == ["resume_state-0002.pt"]


def test_nan_observations_stop_training_naming_the_normaliser(tmp_path, monkeypatch):
    import her_lab.train_her as th

    train_her("FetchReach-v4", tiny(epochs=1), seed=0, run_dir=tmp_path, progress=False)
    good = (tmp_path / runs.CHECKPOINT).read_bytes()
    real_collect = th.collect_goal_episodes

    def broken_env(*args, **kwargs):
        episodes = real_collect(*args, **kwargs)
        episodes["obs"][0, 7, 2] = np.nan  # one NaN in one observation
        return episodes

    monkeypatch.setattr(th, "collect_goal_episodes", broken_env)
    with pytest.raises(FloatingPointError, match=r"observation normaliser statistics became NaN .*dimensions \[2\]"):
        train_her("FetchReach-v4", tiny(epochs=2), seed=0, run_dir=tmp_path, resume=True, progress=False)
    assert (tmp_path / runs.CHECKPOINT).read_bytes() == good


def test_nan_q_value_is_named(tmp_path, monkeypatch):
    from her_lab.goal_agent import GoalAgent

    real_learn = GoalAgent.learn
    monkeypatch.setattr(GoalAgent, "learn", lambda self, batch, terminal_step=None: {
        **real_learn(self, batch, terminal_step), "mean_q": float("inf")})
    with pytest.raises(FloatingPointError, match="mean_q became NaN or inf in the update of epoch 1, cycle 1"):
        train_her("FetchReach-v4", tiny(epochs=1), seed=0, run_dir=tmp_path, progress=False)
    assert not (tmp_path / runs.CHECKPOINT).exists()


@pytest.mark.slow
def test_a_full_disk_keeps_the_last_checkpoint(tmp_path, monkeypatch):
    import errno

    import torch

    train_her("FetchReach-v4", tiny(epochs=1), seed=8, run_dir=tmp_path, progress=False)
    before = (tmp_path / runs.CHECKPOINT).read_bytes()
    real_save = torch.save

    def disk_fills_up(obj, f, *args, **kwargs):
        f.write(b"half a file")
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(torch, "save", disk_fills_up)
    with pytest.raises(runs.DiskFullError, match="no space left.*resume_state-0002.pt.*--resume"):
        train_her("FetchReach-v4", tiny(epochs=2), seed=8, run_dir=tmp_path, resume=True, progress=False)
    assert (tmp_path / runs.CHECKPOINT).read_bytes() == before
    assert not list(tmp_path.glob("*.tmp"))
    monkeypatch.setattr(torch, "save", real_save)
    resumed = train_her("FetchReach-v4", tiny(epochs=2), seed=8, run_dir=tmp_path, resume=True, progress=False)
    assert [m["epoch"] for m in resumed.metrics] == [1, 2]


@pytest.mark.slow
def test_ctrl_c_mid_epoch_saves_the_agent_of_that_moment(tmp_path, monkeypatch):
    import her_lab.train_her as th

    real_cycle, calls = th.run_cycle, []

    def interrupted_in_epoch_two(*args, **kwargs):
        calls.append(1)
        if len(calls) == 4:  # cycles 1-2 are epoch 1; the 2nd cycle of epoch 2 is interrupted
            raise KeyboardInterrupt
        return real_cycle(*args, **kwargs)

    monkeypatch.setattr(th, "run_cycle", interrupted_in_epoch_two)
    with pytest.raises(runs.TrainingInterrupted, match="continues from epoch 1") as stop:
        train_her("FetchReach-v4", tiny(epochs=3), seed=6, run_dir=tmp_path, progress=False)
    assert stop.value.saved == tmp_path / runs.INTERRUPTED
    now = runs.load_checkpoint(tmp_path / runs.INTERRUPTED, "FetchReach-v4")
    assert now["progress"]["interrupted_in_epoch"] == 2 and now["progress"]["interrupted_in_cycle"] == 2
    assert now["progress"]["env_steps"] == 3 * 2 * 50  # three cycles of two 50-step episodes
    load_goal_agent(now)  # eval/record/view can use it
    last = runs.load_checkpoint(tmp_path / runs.CHECKPOINT)
    assert last["progress"]["epoch"] == 1
    assert [r["epoch"] for r in runs.read_metrics(tmp_path / runs.METRICS)] == [1.0]
    monkeypatch.setattr(th, "run_cycle", real_cycle)
    resumed = train_her("FetchReach-v4", tiny(epochs=3), seed=6, run_dir=tmp_path, resume=True, progress=False)
    assert [m["epoch"] for m in resumed.metrics] == [1, 2, 3]


def test_nan_stops_training_and_keeps_the_last_good_checkpoint(tmp_path, monkeypatch):
    from her_lab.goal_agent import GoalAgent

    train_her("FetchReach-v4", tiny(epochs=1), seed=0, run_dir=tmp_path, progress=False)
    good = (tmp_path / runs.CHECKPOINT).read_bytes()
    real_learn = GoalAgent.learn

    def poisoned(self, batch, terminal_step=None):
        out = real_learn(self, batch, terminal_step)
        return {**out, "critic_loss": float("nan")}

    monkeypatch.setattr(GoalAgent, "learn", poisoned)
    with pytest.raises(FloatingPointError, match="critic_loss became NaN or inf in the update of epoch 2, cycle 1"):
        train_her("FetchReach-v4", tiny(epochs=2), seed=0, run_dir=tmp_path, resume=True, progress=False)
    assert (tmp_path / runs.CHECKPOINT).read_bytes() == good
    assert len(runs.read_metrics(tmp_path / runs.METRICS)) == 1


@pytest.mark.parametrize("every,after_update", [(0, [5, 10]), (1, list(range(1, 11))), (2, [2, 4, 7, 9])])
def test_targets_are_updated_once_per_cycle_or_every_nth_step(monkeypatch, every, after_update):
    from her_lab.goal_agent import GoalAgent

    calls = []
    monkeypatch.setattr(GoalAgent, "update_targets", lambda self: calls.append(self.ddpg.updates))
    train_her("FetchReach-v4", tiny(epochs=1, target_update_every=every), seed=0, progress=False)
    assert calls == after_update  # 2 cycles of 5 updates; counted within each cycle


def test_a_sampler_passed_to_train_her_draws_every_minibatch():
    """train_her(..., sampler=) is how a notebook trains with its own relabelling: no patching."""
    from her_lab.her import sample_her_batch

    calls = []

    def recording_sampler(buffer, batch_size, rng):
        calls.append(batch_size)
        return sample_her_batch(buffer, batch_size, "final", 4, lambda ag, g, info: -(ag != g).any(-1).astype(np.float32), rng)

    cfg = tiny(epochs=1)
    train_her("FetchReach-v4", cfg, seed=0, progress=False, sampler=recording_sampler)
    assert calls == [cfg.batch_size] * (cfg.cycles * cfg.n_batches)  # the updates' batches, not the normaliser's


def test_replay_shares_count_reached_goals_and_those_in_the_air():
    """Of 4 samples, 3 say "reached" and 1 of those has its goal 5+ cm above the rest height;
    a (B, 1) reward from a learner's sampler counts the same as a (B,) one."""
    from her_lab.her import HERBatch
    from her_lab.train_her import replay_shares
    goal = np.array([[1.0, 0.8, 0.42], [1.0, 0.8, 0.60], [1.0, 0.8, 0.60], [1.0, 0.8, 0.43]], dtype=np.float32)
    reward = np.array([0.0, 0.0, -1.0, 0.0], dtype=np.float32)
    zeros = np.zeros((4, 2), dtype=np.float32)
    for r in (reward, reward[:, None]):
        batch = HERBatch(obs=zeros, act=zeros[:, :1], goal=goal, next_obs=zeros, next_ag=goal, reward=r,
                         episode=np.zeros(4, int), t=np.zeros(4, int), relabelled=np.ones(4, bool),
                         goal_episode=np.zeros(4, int), goal_step=np.zeros(4, int))
        assert replay_shares(batch, 0.42) == {"reached_share": 0.75, "air_reached_share": 0.25}
    assert replay_shares(batch, None)["air_reached_share"] == 0.0  # no object: nothing is in the air


def test_metrics_of_a_run_resumed_onto_new_columns_read_as_nan(tmp_path):
    """Epochs logged before a column existed come back NaN, and take_off's window means skip them."""
    from benchmarks.tools.take_off import AIR_PANELS, PANELS, windows
    rows = [{"epoch": 1, "env_steps": 8, "test_success": 0.1},
            {"epoch": 2, "env_steps": 16, "test_success": 0.3, "air_reached_share": 0.02}]
    runs.write_metrics(rows, tmp_path / runs.METRICS)
    back = runs.read_metrics(tmp_path / runs.METRICS)
    assert np.isnan(back[0]["air_reached_share"]) and back[1]["air_reached_share"] == 0.02
    (window,) = windows(back, 2, PANELS + AIR_PANELS)
    assert window["test_success"] == pytest.approx(0.2) and window["air_reached_share"] == pytest.approx(0.02)
    assert "achieved_lifted" not in window  # never logged: no mean at all

"""Relabelling against independent computations (indices, rewards, fractions)."""

import gymnasium as gym
import numpy as np
import pytest

from her_lab.buffers import EpisodeBuffer
from her_lab.envs import reward_function
from her_lab.her import GoalStrategy, candidate_goals, hindsight_goal_indices, relabel_probability, sample_her_batch
from her_lab.task_metrics import MOVED_METRES, goal_travel

T = 50


def _filled_buffer(rng, n=20):
    buf = EpisodeBuffer(4, 3, 2, horizon=T, capacity_transitions=n * T)
    # achieved goal encodes (episode, step) so each goal's origin can be read back
    ep = np.arange(n)[:, None].repeat(T + 1, 1)
    step = np.arange(T + 1)[None].repeat(n, 0)
    ag = np.stack([ep, step, rng.random((n, T + 1)) * 0.1], -1).astype(np.float32)
    buf.store({"obs": rng.standard_normal((n, T + 1, 4)).astype(np.float32), "ag": ag,
               "g": np.full((n, T, 3), 99.0, dtype=np.float32),
               "act": rng.standard_normal((n, T, 2)).astype(np.float32)})
    return buf


@pytest.mark.parametrize("strategy", ["final", "future", "episode", "random"])
def test_goal_index_ranges(strategy, rng):
    b = 20000
    ep = rng.integers(0, 7, b)
    t = rng.integers(0, T, b)
    src_ep, src_step = hindsight_goal_indices(strategy, ep, t, T, 7, rng)
    assert ((src_step >= 0) & (src_step <= T)).all()
    if strategy == "final":
        assert (src_step == T).all() and (src_ep == ep).all()
    if strategy == "future":
        assert (src_step > t).all(), "future goals come strictly after the transition"
        assert (src_ep == ep).all()
        # uniform over [t+1, T]: for t = 0 every step 1..T occurs
        steps_t0 = src_step[t == 0]
        assert set(steps_t0.tolist()) == set(range(1, T + 1))
    if strategy == "episode":
        assert (src_ep == ep).all() and src_step.min() == 0 and src_step.max() == T
    if strategy == "random":
        assert set(src_ep.tolist()) == set(range(7))


@pytest.mark.parametrize("strategy,k", [("future", 4), ("final", 4), ("episode", 1), ("random", 8), ("none", 4)])
def test_relabel_fraction(strategy, k, rng):
    buf = _filled_buffer(rng)
    batch = sample_her_batch(buf, 40000, strategy, k, lambda a, g, i: -np.ones(len(a)), rng)
    expected = 0.0 if strategy == "none" else 1 - 1 / (1 + k)
    assert batch.relabelled.mean() == pytest.approx(expected, abs=0.01)
    assert relabel_probability(strategy, k) == pytest.approx(expected)
    # original goals untouched, provenance recorded exactly for relabelled ones
    assert (batch.goal[~batch.relabelled] == 99.0).all()
    assert (batch.goal_step[~batch.relabelled] == -1).all()
    rel = batch.relabelled
    if rel.any():
        assert np.array_equal(batch.goal[rel, 0].astype(int), batch.goal_episode[rel])
        assert np.array_equal(batch.goal[rel, 1].astype(int), batch.goal_step[rel])


def test_final_is_always_last_achieved_goal(rng):
    buf = _filled_buffer(rng)
    batch = sample_her_batch(buf, 5000, "final", 4, lambda a, g, i: -np.ones(len(a)), rng)
    rel = batch.relabelled
    assert np.array_equal(batch.goal[rel], buf.ag[batch.episode[rel], T])


def test_next_observation_and_next_achieved_goal(rng):
    buf = _filled_buffer(rng)
    batch = sample_her_batch(buf, 2000, "future", 4, lambda a, g, i: -np.ones(len(a)), rng)
    assert np.array_equal(batch.next_obs, buf.obs[batch.episode, batch.t + 1])
    assert np.array_equal(batch.next_ag, buf.ag[batch.episode, batch.t + 1])


def test_rewards_equal_env_compute_reward(pick_env, rng):
    """Rewards of real Fetch episodes equal compute_reward(ag_{t+1}, g') done by hand."""
    from her_lab.envs import env_dims, make_env
    from her_lab.rollout import collect_goal_episodes

    dims = env_dims(pick_env)
    vec = gym.vector.SyncVectorEnv([lambda: make_env("FetchPickAndPlace-v4")] * 2,
                                   autoreset_mode=gym.vector.AutoresetMode.DISABLED)
    eps = collect_goal_episodes(vec, lambda o, g: rng.uniform(-1, 1, (len(o), 4)).astype(np.float32), T, seed=3)
    vec.close()
    buf = EpisodeBuffer(dims["obs_dim"], 3, 4, T, 10 * T)
    buf.store(eps)
    compute = reward_function(pick_env)
    batch = sample_her_batch(buf, 3000, "future", 4, compute, rng)
    by_hand = np.array([pick_env.unwrapped.compute_reward(a, g, None) for a, g in zip(batch.next_ag, batch.goal)])
    assert np.array_equal(batch.reward, by_hand.astype(np.float32))
    distance = np.linalg.norm(batch.next_ag - batch.goal, axis=-1)
    assert np.array_equal(batch.reward == 0, distance <= 0.05)
    # the env's own rewards during the rollout agree with the stored original goals
    stored = compute(eps["ag"][:, 1:].reshape(-1, 3), eps["g"].reshape(-1, 3), None)
    assert np.array_equal(stored, eps["reward"].reshape(-1))
    # a future goal drawn from step t+1 is achieved at once: reward 0
    immediate = batch.relabelled & (batch.goal_step == batch.t + 1)
    assert immediate.any() and (batch.reward[immediate] == 0).all()


def test_candidate_goals_match_strategy(rng):
    ag = np.stack([np.zeros(T + 1), np.arange(T + 1), np.zeros(T + 1)], -1)
    goals, steps = candidate_goals(ag, 10, "future", 6, np.random.default_rng(0))
    assert goals.shape == (6, 3) and (steps > 10).all() and np.array_equal(goals[:, 1], steps)
    goals, steps = candidate_goals(ag, 10, "final", 3, rng)
    assert (steps == T).all()
    assert candidate_goals(ag, 10, "none", 3, rng)[0].shape == (0, 3)
    with pytest.raises(ValueError, match="out of range"):
        candidate_goals(ag, T, "future", 3, rng)
    # the same generator state gives the same goals the sampler draws
    a = candidate_goals(ag, 5, "episode", 4, np.random.default_rng(7))[1]
    b = hindsight_goal_indices("episode", np.zeros(4, int), np.full(4, 5), T, 1, np.random.default_rng(7))[1]
    assert np.array_equal(a, b)


def test_unknown_strategy_names_the_choices():
    with pytest.raises(ValueError, match="unknown goal strategy 'last'.*future"):
        GoalStrategy.parse("last")


def test_empty_buffer_error(rng):
    with pytest.raises(RuntimeError, match="store at least one episode"):
        sample_her_batch(EpisodeBuffer(2, 3, 1, 5, 50), 4, "future", 4, lambda a, g, i: a[:, 0], rng)


def test_the_fixed_baseline_policies():
    from her_lab.rollout import uniform_random_policy, zero_policy

    space = gym.spaces.Box(-1.0, 1.0, (4,), np.float32)
    obs, goal = np.ones((3, 10)), np.ones((3, 3))
    idle = zero_policy(4)(obs, goal)
    assert idle.shape == (3, 4) and idle.dtype == np.float32 and not idle.any()
    first, again = uniform_random_policy(space, seed=1)(obs, goal), uniform_random_policy(space, seed=1)(obs, goal)
    assert np.array_equal(first, again), "the same seed gives the same actions"
    assert first.dtype == np.float32 and all(space.contains(a) for a in first) and len(np.unique(first)) == 12


def test_test_success_is_the_plain_fraction_not_a_widened_float32(monkeypatch):
    """3 successes in 20 episodes are 0.15 in metrics.csv and eval --json, not 0.15000000596."""
    from types import SimpleNamespace

    from her_lab import rollout

    def episodes(vec_env, policy, horizon, seed):
        success = np.zeros(vec_env.num_envs, dtype=np.float32)
        success[:3] = 1.0
        reward = -np.ones((vec_env.num_envs, horizon), dtype=np.float32)
        return {"success_at_end": success, "reward": reward}

    monkeypatch.setattr(rollout, "collect_goal_episodes", episodes)
    result = rollout.evaluate_goal_policy(SimpleNamespace(num_envs=20), None, 50, 20, seed=0)
    assert repr(result["success_rate"]) == "0.15" and result["mean_return"] == -50.0
    assert all(type(v) in (float, int) for v in result.values())


def test_moved_share_draws_from_the_episodes_whose_goal_moved(rng):
    buffer = _filled_buffer(rng)
    buffer.ag[:] = 0.0  # nothing moved ...
    buffer.ag[3, 10:] = [0.0, 0.06, 0.0]  # ... but episodes 3 and 7 (6 cm, above the 5 cm radius)
    buffer.ag[7, 40:] = [0.1, 0.0, 0.0]
    buffer.ag[11, 20:] = [0.0, 0.0, 0.04]  # 4 cm: not moved
    buffer.travel[:] = goal_travel(buffer.ag)
    assert np.flatnonzero(buffer.travel[:buffer.n_episodes] >= MOVED_METRES).tolist() == [3, 7]
    reward_fn = lambda ag, g, info: -(np.linalg.norm(ag - g, axis=-1) > 0.05).astype(np.float32)  # noqa: E731
    only_moved = sample_her_batch(buffer, 512, "future", 4, reward_fn, np.random.default_rng(0), moved_share=1.0)
    assert set(only_moved.episode.tolist()) == {3, 7}
    half = sample_her_batch(buffer, 4000, "future", 4, reward_fn, np.random.default_rng(0), moved_share=0.5)
    share = np.isin(half.episode, [3, 7]).mean()  # 0.5 drawn from them, plus their 2/20 of the uniform half
    assert share == pytest.approx(0.5 + 0.5 * 2 / 20, abs=0.03)
    # 0 is the plain uniform sampler, draw for draw
    plain = sample_her_batch(buffer, 64, "future", 4, reward_fn, np.random.default_rng(1))
    zero = sample_her_batch(buffer, 64, "future", 4, reward_fn, np.random.default_rng(1), moved_share=0.0)
    assert np.array_equal(plain.episode, zero.episode) and np.array_equal(plain.goal, zero.goal)


def test_buffer_travel_is_derived_again_on_load(rng):
    buffer = _filled_buffer(rng)
    copy = EpisodeBuffer(*buffer.obs.shape[2:], buffer.g.shape[2], buffer.act.shape[2], buffer.horizon, len(buffer))
    copy.load_state_dict(buffer.state_dict())
    assert np.array_equal(copy.travel[:copy.n_episodes], buffer.travel[:buffer.n_episodes])
    assert np.allclose(buffer.travel[:buffer.n_episodes], goal_travel(buffer.ag[:buffer.n_episodes]))

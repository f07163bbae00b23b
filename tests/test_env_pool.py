"""GoalEnvPool: several goal envs per worker process, stepping exactly like gymnasium's."""

import multiprocessing as mp
import os
import signal
import threading

import gymnasium as gym
import numpy as np
import pytest

from her_lab import env_pool
from her_lab.env_pool import GOAL_KEYS, EnvWorkerError, GoalEnvPool
from her_lab.envs import make_env, make_vector_env

ENV_ID = "FetchPush-v4"


def _fetch() -> gym.Env:
    return make_env(ENV_ID)


def _run(envs: gym.vector.VectorEnv, actions: np.ndarray, seed: object) -> list[tuple]:
    """Observations, rewards, flags and success of two resets and the steps after them."""
    out = [envs.reset(seed=seed)[0]]
    for i, action in enumerate(actions):
        out.append(envs.step(action))
        if i == len(actions) // 2:
            out.append(envs.reset()[0])  # unseeded: each env's own generator carries on
    return out


def _assert_same(a: object, b: object) -> None:
    if isinstance(a, dict):
        assert a.keys() == b.keys()
        for key in a:
            _assert_same(a[key], b[key])
    elif isinstance(a, (tuple, list)):
        for x, y in zip(a, b, strict=True):
            _assert_same(x, y)
    else:
        np.testing.assert_array_equal(a, b, strict=True)  # (dtypes and shapes too)


@pytest.mark.parametrize("seed", [7, [3, 11, 5, 2]])
def test_pool_steps_bit_identically_to_gymnasium(seed):
    actions = np.random.default_rng(0).uniform(-1, 1, (12, 4, 4)).astype(np.float32)
    reference = gym.vector.SyncVectorEnv([_fetch] * 4, autoreset_mode=gym.vector.AutoresetMode.DISABLED)
    pool = GoalEnvPool([_fetch] * 4, workers=2)
    try:
        assert pool.num_envs == 4 and pool.single_action_space == reference.single_action_space
        assert pool.observation_space == reference.observation_space
        expected, got = _run(reference, actions, seed), _run(pool, actions, seed)
    finally:
        reference.close()
        pool.close()
    # SyncVectorEnv's info also has the envs' own extras; HER reads is_success only
    for step in range(len(expected)):
        if isinstance(expected[step], tuple):
            expected[step] = (*expected[step][:4], {k: expected[step][4][k] for k in ("is_success", "_is_success")})
    _assert_same(expected, got)


def test_returned_arrays_are_copies():
    pool = GoalEnvPool([_fetch] * 2, workers=2)
    try:
        first, _ = pool.reset(seed=0)
        kept = {key: first[key].copy() for key in GOAL_KEYS}
        pool.step(np.ones((2, 4), dtype=np.float32))
        _assert_same(first, kept)  # the next step did not write into what the caller holds
    finally:
        pool.close()


def test_make_vector_env_spreads_the_envs_over_the_cores():
    envs = make_vector_env(ENV_ID, 4, seed=0, workers=2)
    try:
        assert isinstance(envs, GoalEnvPool) and envs.num_envs == 4
        assert len(envs._processes) == 1 and len(envs._local_envs) == 2  # block 0 steps in this process
    finally:
        envs.close()
    inprocess = make_vector_env(ENV_ID, 3, seed=0, workers=1)
    assert isinstance(inprocess, gym.vector.SyncVectorEnv) and inprocess.num_envs == 3
    inprocess.close()


def test_bad_layouts_and_non_goal_envs_are_refused():
    with pytest.raises(ValueError, match="cannot be split evenly over 2 workers"):
        GoalEnvPool([_fetch] * 3, workers=2)
    with pytest.raises(ValueError, match="is for goal envs"):
        GoalEnvPool([lambda: gym.make("Pendulum-v1")] * 2, workers=2)


class _Breaks(gym.Wrapper):
    """Raises on its third step: a bug inside an env."""

    def __init__(self, env: gym.Env):
        super().__init__(env)
        self.steps = 0

    def step(self, action):
        self.steps += 1
        if self.steps == 3:
            raise RuntimeError("the env broke on purpose")
        return self.env.step(action)


@pytest.mark.parametrize("broken, where", [(2, "env worker 1"), (0, "in this process")])
def test_an_error_in_an_env_is_raised_with_its_traceback_and_stops_the_workers(broken, where):
    """Env 2 steps in the worker process, env 0 in this one (block 0): both are reported."""
    fns = [_fetch] * 4
    fns[broken] = lambda: _Breaks(_fetch())
    pool = GoalEnvPool(fns, workers=2)
    pool.reset(seed=0)
    action = np.zeros((4, 4), dtype=np.float32)
    pool.step(action)
    pool.step(action)
    with pytest.raises(EnvWorkerError, match=f"(?s){where}.*the env broke on purpose"):
        pool.step(action)
    assert pool.closed and not any(p.is_alive() for p in pool._processes)


def test_a_killed_worker_is_reported_not_waited_for():
    pool = GoalEnvPool([_fetch] * 2, workers=2)
    pool.reset(seed=0)
    os.kill(pool._processes[0].pid, signal.SIGKILL)
    pool._processes[0].join(timeout=10)
    with pytest.raises(EnvWorkerError, match="exit codes .*-9.*--resume"):
        pool.step(np.zeros((2, 4), dtype=np.float32))
    pool.close()
    assert not any(p.is_alive() for p in pool._processes)


def test_an_env_that_cannot_be_built_in_a_worker_is_reported():
    parent = os.getpid()

    def builds_only_here() -> gym.Env:
        if os.getpid() != parent:
            raise RuntimeError("no env in a worker on purpose")
        return _fetch()

    with pytest.raises(EnvWorkerError, match="(?s)env worker 1.*no env in a worker on purpose"):
        GoalEnvPool([builds_only_here] * 2, workers=2)


def test_receive_gets_messages_sent_while_it_polls_and_after_it_blocks():
    """``_receive`` polls for SPIN_SECONDS, then blocks: no message is lost or reordered."""
    here, there = mp.Pipe()
    there.send(("waiting already", 1))
    assert env_pool._receive(here) == ("waiting already", 1)
    late = threading.Timer(10 * env_pool.SPIN_SECONDS, there.send, args=(("after the spin", 2),))
    late.start()  # arrives once _receive has stopped polling and blocks in recv
    assert env_pool._receive(here) == ("after the spin", 2)
    late.join()
    for i in range(3):
        there.send(i)
    assert [env_pool._receive(here) for _ in range(3)] == [0, 1, 2]

import numpy as np
import pytest

from her_lab.envs import EnvError, GraspedStart, check_env_id, check_goal_env, check_mujoco_version, make_env


def test_unknown_env_id_lists_supported():
    with pytest.raises(EnvError, match="Supported: Pendulum-v1, FetchReach-v4"):
        check_env_id("FetchPickAndPlace-v1")


@pytest.mark.parametrize("version,ok", [("3.11.0", True), ("3.6.1", True), ("3.12.0", False), ("4.0.0", False)])
def test_mujoco_version_gate(version, ok):
    if ok:
        check_mujoco_version(version)
    else:
        with pytest.raises(EnvError, match="mujoco>=3.6,<3.12"):
            check_mujoco_version(version)


def test_non_goal_env_is_refused_by_her():
    env = make_env("Pendulum-v1")
    with pytest.raises(EnvError, match="not a goal env"):
        check_goal_env(env)


def test_fetch_episode_is_truncated_only(pick_env):
    obs, _ = pick_env.reset(seed=0)
    assert set(obs) == {"observation", "achieved_goal", "desired_goal"}
    for t in range(50):
        obs, reward, terminated, truncated, info = pick_env.step(np.zeros(4))
        assert not terminated
        assert truncated == (t == 49)
    assert "is_success" in info


def test_grasped_start_puts_the_block_between_the_fingers():
    env = GraspedStart(make_env("FetchPickAndPlace-v4"), probability=1.0)
    obs, _ = env.reset(seed=3)
    grip, block = obs["observation"][:3], obs["achieved_goal"]
    assert np.linalg.norm(grip - block) < 0.04
    for _ in range(10):  # lift with the gripper closed: the block comes along
        obs, *_ = env.step(np.array([0.0, 0.0, 1.0, -1.0]))
    assert obs["achieved_goal"][2] > block[2] + 0.1
    env.close()
    plain = GraspedStart(make_env("FetchPickAndPlace-v4"), probability=0.0)
    obs, _ = plain.reset(seed=3)
    assert np.linalg.norm(obs["observation"][:3] - obs["achieved_goal"]) > 0.05
    plain.close()

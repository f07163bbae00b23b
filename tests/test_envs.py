import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from her_lab.envs import (
    EnvError,
    GraspedStart,
    check_env_id,
    check_goal_env,
    check_mujoco_version,
    import_mujoco,
    make_env,
    make_vector_env,
)
from her_lab.fetch_lookups import use_fetch_lookups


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


def test_missing_gymnasium_robotics_names_the_fix(monkeypatch):
    monkeypatch.setitem(sys.modules, "gymnasium_robotics", None)  # makes the import fail
    with pytest.raises(EnvError, match="pip install 'gymnasium-robotics"):
        make_env("FetchReach-v4")


def test_missing_mujoco_names_the_fix(monkeypatch):
    monkeypatch.setitem(sys.modules, "mujoco", None)
    with pytest.raises(EnvError, match="mujoco is not installed. Fix: pip install"):
        import_mujoco()


# PyOpenGL 3 fails at `import mujoco` when the platform's GL library is missing; this makes
# any PyOpenGL do that for OSMesa (PyOpenGL 4 imports fine and fails only on a GL context).
_PYOPENGL3_MISSING_OSMESA = """
import importlib.abc, runpy, sys
class NoOSMesa(importlib.abc.MetaPathFinder):
    def find_spec(self, name, path, target=None):
        if name == "OpenGL.osmesa":
            raise AttributeError("'NoneType' object has no attribute 'OSMesaGetCurrentContext'")
sys.meta_path.insert(0, NoOSMesa())
sys.argv = ["her-lab", *sys.argv[1:]]
runpy.run_module("her_lab.cli", run_name="__main__")
"""


def _cli_with_gl(gl: str, tmp_path, pyopengl3: bool = False) -> subprocess.CompletedProcess:
    """A fresh process (MuJoCo reads MUJOCO_GL once, at import) evaluating the shipped Reach agent."""
    ckpt = Path(__file__).resolve().parents[1] / "assets" / "checkpoints" / "FetchReach-v4.pt"
    env = {k: v for k, v in os.environ.items() if k != "PYOPENGL_PLATFORM"}  # (mujoco.egl sets it)
    start = ["-c", _PYOPENGL3_MISSING_OSMESA] if pyopengl3 else ["-m", "her_lab.cli"]
    return subprocess.run([sys.executable, *start, "eval", str(ckpt), "--episodes", "1", "--workers", "1"],
                          env=dict(env, MUJOCO_GL=gl), capture_output=True, text=True, timeout=300,
                          cwd=tmp_path)


def test_unknown_gl_backend_is_a_one_line_fix(tmp_path):
    done = _cli_with_gl("bogus", tmp_path)
    assert done.returncode == 2 and "Traceback" not in done.stderr
    assert "MUJOCO_GL='bogus' is not a backend MuJoCo knows. Fix: export MUJOCO_GL=egl" in done.stderr


@pytest.mark.slow  # two her-lab eval processes
@pytest.mark.parametrize("pyopengl3", [False, True], ids=["pyopengl4-fails-at-context", "pyopengl3-fails-at-import"])
def test_eval_needs_no_gl_library(tmp_path, pyopengl3):
    """MUJOCO_GL=osmesa without libOSMesa: evaluation renders nothing, so it runs. With
    PyOpenGL 3 (simulated) `import mujoco` fails and her_lab says what to install for images."""
    from her_lab.viewer.camera import probe_gl_backend

    if probe_gl_backend("osmesa"):
        pytest.skip("OSMesa is installed here: its absence cannot be shown")
    done = _cli_with_gl("osmesa", tmp_path, pyopengl3)
    assert done.returncode == 0 and "Traceback" not in done.stderr, done.stderr
    assert "success_rate" in done.stdout
    if pyopengl3:
        note = [line for line in done.stderr.splitlines() if "could not load the osmesa GL library" in line]
        assert len(note) == 1 and "apt-get install libegl1" in note[0] and "libosmesa6" in note[0]


_CAMERA_WITHOUT_GL = """
import mujoco
from her_lab.viewer.camera import OffscreenCamera
cam = OffscreenCamera(mujoco.MjModel.from_xml_string('<mujoco><worldbody><geom size=".1"/></worldbody></mujoco>'), 8, 8)
print("AVAILABLE", cam.available, cam.render(None))  # (no renderer: None before the data is read)
print("STATUS", cam.status)
"""


def test_camera_without_gl_library_says_what_to_install(tmp_path):
    """The viewer's camera with no usable GL: no images (render gives None), one line naming the fix."""
    from her_lab.viewer.camera import probe_gl_backend

    if probe_gl_backend("osmesa"):
        pytest.skip("OSMesa is installed here: its absence cannot be shown")
    env = {k: v for k, v in os.environ.items() if k != "PYOPENGL_PLATFORM"}
    done = subprocess.run([sys.executable, "-c", _CAMERA_WITHOUT_GL], env=dict(env, MUJOCO_GL="osmesa"),
                          capture_output=True, text=True, timeout=120, cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    assert "AVAILABLE False None" in done.stdout
    status = next(line for line in done.stdout.splitlines() if line.startswith("STATUS"))
    assert "camera images off" in status and "apt-get install libegl1" in status and "libosmesa6" in status


@pytest.mark.slow  # trains
def test_training_needs_no_gl_at_all(tmp_path):
    done = _cli_with_gl("disable", tmp_path)
    assert done.returncode == 0, done.stderr


@pytest.mark.parametrize("workers", [1, 2])
def test_vector_envs_leave_the_learners_threads_alone(workers):
    """Workers run on one thread each; the process that builds them keeps its own count
    (the pool calls one env factory in the parent, for the spaces: it once halved the learner)."""
    import torch

    from her_lab.envs import make_vector_env

    before = torch.get_num_threads()
    torch.set_num_threads(2)
    try:
        envs = make_vector_env("FetchReach-v4", workers, seed=0)
        envs.close()
        assert torch.get_num_threads() == 2
    finally:
        torch.set_num_threads(before)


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



@pytest.mark.parametrize("env_id", ["FetchReach-v4", "FetchPush-v4", "FetchPickAndPlace-v4"])
def test_cached_lookups_give_bit_identical_episodes(env_id):
    stock = make_env(env_id)  # gymnasium-robotics' own helpers
    fast = use_fetch_lookups(make_env(env_id))
    assert type(fast.unwrapped._utils).__name__ == "FetchLookups"
    assert type(stock.unwrapped._utils).__name__ == "module"
    actions = np.random.default_rng(0).uniform(-1, 1, (120, 4)).astype(np.float32)
    pairs = [(stock.reset(seed=5)[0], fast.reset(seed=5)[0])]
    for i, action in enumerate(actions):
        (o1, r1, te1, tr1, i1), (o2, r2, te2, tr2, i2) = stock.step(action), fast.step(action)
        assert (r1, te1, tr1, i1) == (r2, te2, tr2, i2)
        pairs.append((o1, o2))
        d1, d2 = stock.unwrapped.data, fast.unwrapped.data  # the whole sim state, not just what is observed
        for field in ("qpos", "qvel", "mocap_pos", "mocap_quat", "ctrl"):
            assert np.array_equal(getattr(d1, field), getattr(d2, field)), field
        if i == 59:  # and across a reset
            pairs.append((stock.reset()[0], fast.reset()[0]))
    for o1, o2 in pairs:
        for key in o1:
            assert o1[key].dtype == o2[key].dtype and np.array_equal(o1[key], o2[key]), key
    if env_id == "FetchPickAndPlace-v4":  # its fingers (the joints read through the cache) moved
        assert np.ptp([o["observation"][9] for o, _ in pairs]) > 1e-3


def test_cached_lookups_answer_other_questions_like_the_stock_helpers():
    import gymnasium_robotics.utils.mujoco_utils as stock_utils
    import mujoco

    env = use_fetch_lookups(make_env("FetchPickAndPlace-v4"))
    env.reset(seed=0)
    u = env.unwrapped
    utils, model, data = u._utils, u.model, u.data
    some = [n for n in u._model_names.joint_names if "finger" in n or n.startswith("object")]
    for names in (some, u._model_names.joint_names):  # another joint list goes to the stock helper
        mine = utils.robot_get_obs(model, data, names)
        theirs = stock_utils.robot_get_obs(model, data, names)
        assert all(np.array_equal(a, b) for a, b in zip(mine, theirs, strict=True))
    for site in ("robot0:grip", "object0", "target0"):
        for helper in ("get_site_xpos", "get_site_xmat", "get_site_xvelp", "get_site_xvelr"):
            assert np.array_equal(getattr(utils, helper)(model, data, site),
                                  getattr(stock_utils, helper)(model, data, site)), (helper, site)
    assert np.array_equal(utils.get_joint_qpos(model, data, "object0:joint"),
                          stock_utils.get_joint_qpos(model, data, "object0:joint"))
    other = mujoco.MjModel.from_xml_string("<mujoco><worldbody><site name='s'/></worldbody></mujoco>")
    assert np.array_equal(utils.get_site_xpos(other, mujoco.MjData(other), "s"), np.zeros(3))  # another model
    with pytest.raises(AssertionError, match="nowhere"):
        utils.get_site_xpos(model, data, "nowhere")
    with pytest.raises(AssertionError, match="nothing"):
        utils.set_joint_qpos(model, data, "nothing", 0.0)
    with pytest.raises(AssertionError, match="incorrect shape"):
        utils.set_joint_qpos(model, data, "object0:joint", [0.0, 1.0])


def test_fetch_lookups_are_opt_in_and_fail_loudly():
    envs = make_vector_env("FetchReach-v4", 2, seed=0, workers=1)
    assert all(type(e.unwrapped._utils).__name__ == "module" for e in envs.envs)  # off by default
    envs.close()
    envs = make_vector_env("FetchReach-v4", 2, seed=0, workers=1, fetch_lookups=True)
    assert all(type(e.unwrapped._utils).__name__ == "FetchLookups" for e in envs.envs)
    envs.close()
    with pytest.raises(ValueError, match="Pendulum-v1 is not a gymnasium-robotics Fetch env.*fetch_lookups=false"):
        use_fetch_lookups(make_env("Pendulum-v1"))
    twice = use_fetch_lookups(make_env("FetchReach-v4"))
    with pytest.raises(ValueError, match="stock"):
        use_fetch_lookups(twice)


def test_acting_runs_on_one_torch_thread_and_restores_the_count():
    import torch

    from her_lab.goal_agent import one_torch_thread

    before = torch.get_num_threads()
    torch.set_num_threads(2)
    try:
        with one_torch_thread():
            assert torch.get_num_threads() == 1
        assert torch.get_num_threads() == 2
    finally:
        torch.set_num_threads(before)


def test_air_goal_rest_height_only_where_goals_can_be_in_the_air():
    """PickAndPlace sets goals in the air: its split starts at the block's rest height; Push's
    goals lie on the table and Reach has no object: no split."""
    from her_lab.envs import air_goal_rest_height, object_rest_height
    env = make_env("FetchPickAndPlace-v4")
    try:
        assert air_goal_rest_height("FetchPickAndPlace-v4") == object_rest_height(env)
    finally:
        env.close()
    assert air_goal_rest_height("FetchPush-v4") is None and air_goal_rest_height("FetchReach-v4") is None


def test_object_rest_height_is_where_the_block_starts():
    """PickAndPlace's block starts at rest on the table, at its height_offset; Reach has no object."""
    from her_lab.envs import object_rest_height
    env, reach = make_env("FetchPickAndPlace-v4"), make_env("FetchReach-v4")
    try:
        obs, _ = env.reset(seed=0)
        assert object_rest_height(env) == pytest.approx(obs["achieved_goal"][2], abs=1e-3)
        assert object_rest_height(reach) is None
    finally:
        env.close()
        reach.close()

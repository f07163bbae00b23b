"""Making environments: ids, version checks, goal-env checks, parallel vector envs.

Everything that touches gymnasium's registry or MuJoCo's quirks lives here, so the
rest of the library sees plain arrays.
"""

from __future__ import annotations

import functools
import os
import signal
import sys
from collections.abc import Callable
from types import ModuleType
from typing import Any

import gymnasium as gym
import numpy as np

DDPG_ENV_IDS = ("Pendulum-v1",)
"""Plain (non-goal) envs with a tuned DDPG preset."""
HER_ENV_IDS = ("FetchReach-v4", "FetchPush-v4", "FetchPickAndPlace-v4")
"""Goal envs with a tuned DDPG + HER preset."""
SUPPORTED_ENV_IDS = DDPG_ENV_IDS + HER_ENV_IDS
MUJOCO_MAX_EXCLUSIVE = (3, 12)
"""gymnasium-robotics 1.4.2's Fetch envs crash on creation from mujoco 3.12 on."""


class EnvError(ValueError):
    """A bad env id or a broken environment stack, with the fix in the message."""


def is_goal_env_id(env_id: str) -> bool:
    return env_id in HER_ENV_IDS


def check_env_id(env_id: str) -> None:
    """Raise EnvError naming the supported ids when ``env_id`` is not one of them."""
    if env_id not in SUPPORTED_ENV_IDS:
        raise EnvError(
            f"unknown env id {env_id!r}. Supported: {', '.join(SUPPORTED_ENV_IDS)} "
            "(DDPG on the first, DDPG + HER on the Fetch tasks)"
        )


GL_INSTALL_HINT = "apt-get install libegl1 (MUJOCO_GL=egl) or libosmesa6 (MUJOCO_GL=osmesa)"
"""What to install for MuJoCo's offscreen images (the viewer's camera, videos)."""


def import_mujoco() -> ModuleType:
    """``import mujoco``, usable for physics whatever GL library is (not) installed.

    MuJoCo loads the GL library named by MUJOCO_GL (her_lab defaults it to egl) when it
    is first imported. Training and evaluation never render, so a GL library that cannot
    be loaded must not stop them: with PyOpenGL 3 the import itself fails, and then
    mujoco is imported again with MUJOCO_GL=disable, after a one-line note of what to
    install for images (with PyOpenGL 4 the import succeeds and only a renderer fails,
    which ``viewer.camera.OffscreenCamera`` reports). A MUJOCO_GL that names no backend
    is a typo to fix: EnvError.
    """
    gl = os.environ.get("MUJOCO_GL", "")
    try:
        import mujoco
    except ImportError as err:
        if err.name == "mujoco":
            raise EnvError("mujoco is not installed. Fix: pip install 'mujoco>=3.6,<3.12'") from err
        return _mujoco_without_gl(gl, err)
    except RuntimeError as err:
        if "MUJOCO_GL" in str(err):
            raise EnvError(f"MUJOCO_GL={gl!r} is not a backend MuJoCo knows. "
                           "Fix: export MUJOCO_GL=egl (or osmesa; disable when no images are needed)") from err
        return _mujoco_without_gl(gl, err)
    except AttributeError as err:  # PyOpenGL 3 found no library for the platform
        return _mujoco_without_gl(gl, err)
    return mujoco


def _mujoco_without_gl(gl: str, err: BaseException) -> ModuleType:
    """Import mujoco again with rendering off (the failed import left no ``mujoco`` module)."""
    print(f"her_lab: MuJoCo could not load the {gl or 'default'} GL library ({type(err).__name__}: {err}); "
          f"physics runs without it, images are off. For images: {GL_INSTALL_HINT}", file=sys.stderr)
    os.environ["MUJOCO_GL"] = "disable"
    for name in [m for m in sys.modules if m == "mujoco.osmesa" or m.startswith(("mujoco.rendering", "mujoco.egl"))]:
        del sys.modules[name]  # (half-imported GL modules; the compiled ones are kept and reused)
    import mujoco

    return mujoco


def check_mujoco_version(version: str | None = None) -> None:
    """Refuse mujoco >= 3.12, whose pybind11 enums break gymnasium-robotics' Fetch envs."""
    if version is None:
        version = import_mujoco().__version__
    major, minor = (int(p) for p in version.split(".")[:2])
    if (major, minor) >= MUJOCO_MAX_EXCLUSIVE:
        raise EnvError(
            f"mujoco {version} breaks the Fetch envs of gymnasium-robotics 1.4.2 "
            "(AssertionError in set_joint_qpos). Fix: pip install 'mujoco>=3.6,<3.12'"
        )


def _register_robotics() -> None:
    check_mujoco_version()
    try:  # gymnasium-robotics prints a notice about its Adroit envs on import: not ones her_lab uses
        import farama_notifications

        farama_notifications.notifications.pop("gymnasium_robotics", None)
    except ImportError:
        pass
    try:
        import gymnasium_robotics
    except ImportError as err:
        raise EnvError("gymnasium-robotics is missing. Fix: pip install 'gymnasium-robotics>=1.4'") from err
    gym.register_envs(gymnasium_robotics)


def make_env(env_id: str, render_mode: str | None = None, **kwargs: Any) -> gym.Env:
    """gym.make for a supported id, with the checks and the registration it needs."""
    check_env_id(env_id)
    if not is_goal_env_id(env_id):
        return gym.make(env_id, render_mode=render_mode, **kwargs)
    _register_robotics()
    return gym.make(env_id, render_mode=render_mode, **kwargs)


def check_goal_env(env: gym.Env) -> None:
    """HER needs dict observations with achieved and desired goals and compute_reward."""
    space = env.observation_space
    keys = ("observation", "achieved_goal", "desired_goal")
    if not isinstance(space, gym.spaces.Dict) or not all(k in space.spaces for k in keys):
        raise EnvError(
            f"{env.spec.id if env.spec else env} is not a goal env: HER needs a Dict observation "
            f"with keys {keys}. Train it with plain DDPG instead (her-lab train on a non-goal id)"
        )
    if not hasattr(env.unwrapped, "compute_reward"):
        raise EnvError("goal env has no compute_reward(achieved_goal, desired_goal, info)")


def reward_function(env: gym.Env) -> Callable[[np.ndarray, np.ndarray, Any], np.ndarray]:
    """The env's vectorised compute_reward; the wrapped env does not expose it."""
    return env.unwrapped.compute_reward


class GraspedStart(gym.Wrapper):
    """Start a share of episodes with the object already held between the fingers.

    The HER paper trains pick-and-place this way for half of the episodes to make
    exploration easier (the lifting skill is otherwise found by chance only). Used in
    *training* envs only; test episodes start as the task defines.
    """

    def __init__(self, env: gym.Env, probability: float):
        super().__init__(env)
        if not 0.0 <= probability <= 1.0:
            raise ValueError(f"grasped start probability must be in [0, 1], got {probability}")
        self.probability = probability
        self._rng = np.random.default_rng()

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        obs, info = self.env.reset(seed=seed, options=options)
        if seed is not None:
            self._rng = np.random.default_rng(seed + 7919)
        if self._rng.random() < self.probability:
            obs = self._grasp()
        return obs, info

    def _grasp(self) -> dict[str, np.ndarray]:
        import mujoco

        u = self.env.unwrapped
        model, data, utils = u.model, u.data, u._utils
        grip = utils.get_site_xpos(model, data, "robot0:grip").copy()
        qpos = utils.get_joint_qpos(model, data, "object0:joint").copy()
        qpos[:3] = grip
        qpos[3:] = (1.0, 0.0, 0.0, 0.0)
        utils.set_joint_qpos(model, data, "object0:joint", qpos)
        mujoco.mj_forward(model, data)
        close = np.array([0.0, 0.0, 0.0, -1.0])
        for _ in range(5):  # let the fingers close on the block
            u._set_action(close)
            u._mujoco_step(close)
            u._step_callback()
        return u._get_obs()


def make_vector_env(
    env_id: str, num_envs: int, seed: int, grasped_start_prob: float = 0.0, workers: int | None = None,
    fetch_lookups: bool = False,
) -> gym.vector.VectorEnv:
    """``num_envs`` copies of a goal env, stepped together by ``workers`` processes.

    ``workers`` defaults to as many as there are cores (at most ``num_envs``, and a divisor
    of it); with one, the envs step in this process (gymnasium's ``SyncVectorEnv``), with
    W > 1, this process steps one share of the envs and W - 1 worker processes the others
    (``her_lab.env_pool.GoalEnvPool``).
    Auto-reset is disabled: Fetch episodes all last exactly T steps, so the loop resets
    every env together and keeps s_T, the final state HER needs. ``fetch_lookups``: the
    opt-in speed-up of ``her_lab.fetch_lookups`` in every env (the same episodes, faster).
    """
    check_env_id(env_id)
    if workers is None:
        workers = max(w for w in range(1, min(num_envs, os.cpu_count() or 1) + 1) if num_envs % w == 0)

    def factory(rank: int) -> Callable[[], gym.Env]:
        def thunk() -> gym.Env:
            import torch

            if os.getpid() != parent_pid:  # a worker process (the pool builds block 0 here)
                signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl+C is the parent's to handle
                torch.set_num_threads(1)  # one core per worker; the learner's threads stay as they are
            env = make_env(env_id)
            if fetch_lookups:
                from her_lab.fetch_lookups import use_fetch_lookups

                use_fetch_lookups(env)
            if grasped_start_prob > 0:
                env = GraspedStart(env, grasped_start_prob)
            env.action_space.seed(seed + rank)
            return env

        return thunk

    parent_pid = os.getpid()
    fns = [factory(i) for i in range(num_envs)]
    if workers == 1:
        return gym.vector.SyncVectorEnv(fns, autoreset_mode=gym.vector.AutoresetMode.DISABLED)
    from her_lab.env_pool import GoalEnvPool

    return GoalEnvPool(fns, workers, context="fork")


def object_rest_height(env: gym.Env) -> float | None:
    """The height (z) of a Fetch task's object, its centre, at rest on the table (its
    ``height_offset``, set when the env is built); None for a task without an object (Reach)."""
    base = env.unwrapped
    return float(base.height_offset) if getattr(base, "has_object", False) else None


@functools.cache
def air_goal_rest_height(env_id: str) -> float | None:
    """The object's rest height (``object_rest_height``) if ``env_id`` sets some of its goals in
    the air (FetchPickAndPlace's ``target_in_the_air``), else None: the height from which test
    success is split by goal height (Reach has no object, Push's goals lie on the table)."""
    env = make_env(env_id)
    try:
        return object_rest_height(env) if getattr(env.unwrapped, "target_in_the_air", False) else None
    finally:
        env.close()


def env_dims(env: gym.Env) -> dict[str, int]:
    """obs_dim, goal_dim, act_dim and horizon T of a goal env."""
    space = env.observation_space
    return {
        "obs_dim": space["observation"].shape[0],
        "goal_dim": space["desired_goal"].shape[0],
        "act_dim": env.action_space.shape[0],
        "horizon": env.spec.max_episode_steps,
    }

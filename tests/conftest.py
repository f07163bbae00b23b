import os

os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np  # noqa: E402
import pytest  # noqa: E402


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(12345)


@pytest.fixture(scope="session")
def pick_env():
    from her_lab.envs import make_env

    env = make_env("FetchPickAndPlace-v4")
    yield env
    env.close()

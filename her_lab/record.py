"""Replayable goal-env episodes: the Recording format and its .npz file, recording
episodes with a policy, and restoring a recorded MuJoCo state into an env.

A recording holds E episodes of T steps. Per-state arrays have T+1 entries
(s_0..s_T), per-transition arrays T (a_0..a_{T-1}). It is saved as ONE ``.npz``
file with a JSON ``meta`` entry (format, version, env id, source, seed).
``record_pair`` records two policies on the same episodes (start states and goals), for
the viewer's side-by-side comparison. What the viewer computes from a recording
(hindsight markers, goal grid, what-if rollouts) lives in her_lab.viewer.analysis.
"""

from __future__ import annotations

import json
import zipfile
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Protocol

import gymnasium as gym
import numpy as np

from her_lab._version import __version__
from her_lab.rollout import uniform_random_policy, zero_policy
from her_lab.runs import atomic_file

FORMAT = "her_lab.recording"
FORMAT_VERSION = 3
# Older recordings still load: version 1 named the MuJoCo actuator activation ``act`` (now
# ``mj_act``); versions 1 and 2 spelled the episode's arrays as gymnasium does (``achieved_goal``,
# ``desired_goal``), with plural ``actions``, ``rewards`` and ``q_values``.
_EPISODE_NAMES_BEFORE_V3 = {"achieved_goal": "ag", "desired_goal": "g", "actions": "act", "rewards": "reward",
                            "q_values": "q_value"}
_RENAMED = {1: {"act": "mj_act", **_EPISODE_NAMES_BEFORE_V3}, 2: _EPISODE_NAMES_BEFORE_V3, FORMAT_VERSION: {}}
_READABLE_VERSIONS = tuple(_RENAMED)

Policy = Callable[[np.ndarray, np.ndarray], np.ndarray]
"""(obs (B, obs_dim), goal (B, goal_dim)) -> actions (B, act_dim)."""
QFunction = Callable[[np.ndarray, np.ndarray, "np.ndarray | None"], np.ndarray]
"""(obs (B, obs_dim), goal (B, goal_dim), act (B, act_dim) or None = pi(s||g)) -> Q (B,)."""


class RecordingError(ValueError):
    """An unreadable, foreign or inconsistent recording, with what to do about it."""


class GoalAgentLike(Protocol):
    """What recording and the viewer need of an agent: actions and Q values, batched."""

    def act(self, obs: np.ndarray, goal: np.ndarray) -> np.ndarray: ...

    def q_value(self, obs: np.ndarray, goal: np.ndarray, act: np.ndarray | None = None) -> np.ndarray: ...


# Arrays saved in the .npz, with the number of leading (episode, step) axes.
_STATE_ARRAYS = ("qpos", "qvel", "mj_act", "mocap_pos", "mocap_quat", "time", "sim_state",
                 "obs", "ag", "g", "grip_pos")
_STEP_ARRAYS = ("act", "reward", "success", "q_value")


@dataclass
class Recording:
    """E recorded episodes of T steps (shapes below use E, T and the model sizes).

    States (T+1 per episode): ``qpos`` (E, T+1, nq), ``qvel`` (E, T+1, nv), ``mj_act``
    (E, T+1, na) (MuJoCo's actuator activation ``data.act``; not the policy's actions), ``mocap_pos`` (E, T+1, nmocap, 3), ``mocap_quat`` (E, T+1, nmocap, 4),
    ``time`` (E, T+1), ``sim_state`` (E, T+1, nstate): the full mjSTATE_INTEGRATION
    vector (it adds the solver warm start and ctrl, needed to continue exactly),
    ``obs`` (E, T+1, obs_dim), ``ag`` / ``g`` (E, T+1, goal_dim) the achieved and the
    desired goal, ``grip_pos`` (E, T+1, 3).
    Transitions (T per episode): ``act`` (E, T, act_dim), ``reward`` (E, T),
    ``success`` (E, T) (info["is_success"] after each step), ``q_value`` (E, T):
    the critic's Q(s_t || g, a_t), NaN when the policy has no critic.
    """

    env_id: str
    source: str
    seed: int
    qpos: np.ndarray
    qvel: np.ndarray
    mj_act: np.ndarray
    mocap_pos: np.ndarray
    mocap_quat: np.ndarray
    time: np.ndarray
    sim_state: np.ndarray
    obs: np.ndarray
    ag: np.ndarray
    g: np.ndarray
    grip_pos: np.ndarray
    act: np.ndarray
    reward: np.ndarray
    success: np.ndarray
    q_value: np.ndarray
    distance_threshold: float = 0.05
    dt: float = 0.04
    has_object: bool = True
    extra: dict[str, Any] = field(default_factory=dict)

    # ------------------------------------------------------------------ shape
    @property
    def n_episodes(self) -> int:
        return int(self.qpos.shape[0])

    @property
    def horizon(self) -> int:
        """T, the number of transitions per episode."""
        return int(self.act.shape[1])

    @property
    def success_at_end(self) -> np.ndarray:
        """info["is_success"] at the last step, shape (E,)."""
        return self.success[:, -1]

    def distance_to_goal(self, episode: int) -> np.ndarray:
        """|ag_t - g_t| of one episode, shape (T+1,)."""
        return np.linalg.norm(self.ag[episode] - self.g[episode], axis=-1)

    def object_pos(self, episode: int) -> np.ndarray | None:
        """Object positions (T+1, 3) of one episode, None on FetchReach (no object)."""
        return self.ag[episode] if self.has_object else None

    def check(self) -> None:
        """Raise RecordingError when the arrays do not fit together."""
        e, t1 = self.qpos.shape[:2]
        for name in _STATE_ARRAYS:
            if getattr(self, name).shape[:2] != (e, t1):
                raise RecordingError(f"recording array {name} has shape {getattr(self, name).shape}, "
                                     f"expected ({e}, {t1}, ...)")
        for name in _STEP_ARRAYS:
            if getattr(self, name).shape[:2] != (e, t1 - 1):
                raise RecordingError(f"recording array {name} has shape {getattr(self, name).shape}, "
                                     f"expected ({e}, {t1 - 1}, ...)")

    def episode(self, index: int) -> int:
        """``index`` checked against the number of episodes."""
        if not 0 <= index < self.n_episodes:
            raise IndexError(f"episode {index}: the recording has episodes 0-{self.n_episodes - 1}")
        return int(index)

    # ------------------------------------------------------------------ files
    def metadata(self) -> dict[str, Any]:
        import mujoco

        return {"format": FORMAT, "format_version": FORMAT_VERSION, "env_id": self.env_id,
                "source": self.source, "seed": int(self.seed), "episodes": self.n_episodes,
                "horizon": self.horizon, "distance_threshold": float(self.distance_threshold),
                "dt": float(self.dt), "has_object": bool(self.has_object),
                "her_lab_version": __version__, "mujoco_version": mujoco.__version__,
                "extra": self.extra}

    def save(self, path: str | Path) -> Path:
        """Write the recording to ONE .npz file (atomically); returns the path."""
        self.check()
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        arrays = {name: getattr(self, name) for name in _STATE_ARRAYS + _STEP_ARRAYS}
        meta = np.array(json.dumps(self.metadata()))
        with atomic_file(path, "wb") as f:
            np.savez_compressed(f, meta=meta, **arrays)
        return path

    @classmethod
    def load(cls, path: str | Path) -> "Recording":
        """Read a file written by ``save``; RecordingError says what is wrong otherwise."""
        path = Path(path)
        if not path.is_file():
            raise RecordingError(f"recording {path} does not exist; make one with `her-lab record` "
                                 "(or her_lab.record.record_episodes)")
        try:
            npz = np.load(path, allow_pickle=False)
        except (OSError, EOFError, ValueError, zipfile.BadZipFile) as err:  # (numpy's text for junk suggests allow_pickle: not for us)
            raise RecordingError(f"{path} is not an .npz recording ({type(err).__name__}); "
                                 "make one with `her-lab record`") from err
        if not isinstance(npz, np.lib.npyio.NpzFile):
            raise RecordingError(f"{path} holds a single .npy array, not an .npz recording")
        try:
            with npz:
                meta = _read_meta(npz, path)
                renamed = _RENAMED[meta["format_version"]]
                arrays = {renamed.get(key, key): npz[key] for key in npz.files
                          if renamed.get(key, key) in _STATE_ARRAYS + _STEP_ARRAYS}
        except RecordingError:
            raise
        except (zipfile.BadZipFile, OSError, EOFError, ValueError) as err:
            raise RecordingError(f"{path} is a corrupt .npz file ({type(err).__name__}: {err})") from err
        missing = [n for n in _STATE_ARRAYS + _STEP_ARRAYS if n not in arrays]
        if missing:
            raise RecordingError(f"{path} is a truncated recording: missing arrays {missing}")
        rec = cls(env_id=meta["env_id"], source=meta["source"], seed=int(meta["seed"]),
                  distance_threshold=float(meta["distance_threshold"]), dt=float(meta["dt"]),
                  has_object=bool(meta["has_object"]), extra=dict(meta.get("extra", {})), **arrays)
        rec.check()
        return rec


def _read_meta(npz: Any, path: Path) -> dict[str, Any]:
    if "meta" not in npz.files:
        raise RecordingError(f"{path} is an .npz file but not a her_lab recording (no 'meta' entry)")
    try:
        meta = json.loads(str(npz["meta"]))
    except (json.JSONDecodeError, ValueError) as err:
        raise RecordingError(f"{path}: the 'meta' entry is not JSON; not a her_lab recording") from err
    if not isinstance(meta, dict) or meta.get("format") != FORMAT:
        raise RecordingError(f"{path} is an .npz file but not a her_lab recording (its meta has no format {FORMAT!r})")
    if meta.get("format_version") not in _READABLE_VERSIONS:
        raise RecordingError(f"{path} has recording format {meta.get('format_version')}, this her_lab reads "
                             f"{', '.join(map(str, _READABLE_VERSIONS))}; record it again or use her_lab "
                             f"{meta.get('her_lab_version')}")
    return meta


# ---------------------------------------------------------------------- policies
@dataclass
class PolicySource:
    """What drives the episodes: an action function, an optional critic, a label."""

    act: Policy
    q: QFunction | None
    source: str
    env_id: str | None = None


def resolve_policy(policy: "str | Path | GoalAgentLike", action_space: gym.spaces.Box | None = None,
                   seed: int = 0) -> PolicySource:
    """``"random"``, ``"zero"``, a checkpoint path, or an agent with ``act``/``q_value``."""
    if isinstance(policy, str) and policy in ("random", "zero"):
        if action_space is None:
            raise ValueError(f"policy {policy!r} needs the env's action space")
        return PolicySource(_fixed_policy(policy, action_space, seed), None, policy)
    if isinstance(policy, (str, Path)):
        from her_lab.agents import load_goal_agent
        from her_lab.runs import load_checkpoint

        ckpt = load_checkpoint(Path(policy))
        agent = load_goal_agent(ckpt)
        return PolicySource(agent.act, agent.q_value, f"checkpoint:{policy}", ckpt["env_id"])
    if hasattr(policy, "act") and hasattr(policy, "q_value"):
        return PolicySource(policy.act, policy.q_value, "agent")
    raise ValueError(f"policy must be 'random', 'zero', a checkpoint path or a GoalAgent, got {policy!r}")


def _fixed_policy(kind: str, space: gym.spaces.Box, seed: int) -> Policy:
    return zero_policy(space.shape[0]) if kind == "zero" else uniform_random_policy(space, seed)


# ---------------------------------------------------------------------- recording
def sim_state_size(model: Any) -> int:
    import mujoco

    return int(mujoco.mj_stateSize(model, int(mujoco.mjtState.mjSTATE_INTEGRATION)))


def _snapshot(env: gym.Env) -> dict[str, np.ndarray]:
    """The MuJoCo state and observation of ``env`` now, one entry per state array."""
    import mujoco

    u = env.unwrapped
    model, data = u.model, u.data
    state = np.empty(sim_state_size(model))
    mujoco.mj_getState(model, data, state, int(mujoco.mjtState.mjSTATE_INTEGRATION))
    obs = u._get_obs()
    return {"qpos": data.qpos.copy(), "qvel": data.qvel.copy(), "mj_act": data.act.copy(),
            "mocap_pos": data.mocap_pos.copy(), "mocap_quat": data.mocap_quat.copy(),
            "time": np.float64(data.time), "sim_state": state, "obs": obs["observation"].copy(),
            "ag": obs["achieved_goal"].copy(), "g": obs["desired_goal"].copy(),
            "grip_pos": u._utils.get_site_xpos(model, data, "robot0:grip").copy()}


def _record_one(env: gym.Env, src: PolicySource, seed: int) -> dict[str, np.ndarray]:
    """One episode as arrays (T+1 states, T transitions)."""
    o, _ = env.reset(seed=seed)
    states, steps = [_snapshot(env)], []
    done = False
    while not done:
        obs, goal = o["observation"][None], o["desired_goal"][None]
        a = np.asarray(src.act(obs, goal), dtype=np.float32)
        q = float(src.q(obs, goal, a)[0]) if src.q is not None else np.nan
        o, r, terminated, truncated, info = env.step(a[0])
        done = terminated or truncated
        states.append(_snapshot(env))
        steps.append({"act": a[0], "reward": np.float32(r), "q_value": np.float32(q),
                      "success": np.float32(info.get("is_success", 0.0))})
    out = {k: np.stack([s[k] for s in states]) for k in states[0]}
    out.update({k: np.stack([s[k] for s in steps]) for k in steps[0]})
    return out


def record_episodes(policy: "str | Path | GoalAgentLike" = "random", env_id: str | None = None,
                    episodes: int = 3, seed: int = 0) -> Recording:
    """Run ``policy`` deterministically for ``episodes`` episodes (reset seeds seed+e).

    ``policy``: ``"random"`` (uniform actions), ``"zero"``, a checkpoint path (its env
    id is used when ``env_id`` is None) or a GoalAgent. Returns a Recording.
    """
    from her_lab.envs import check_env_id, is_goal_env_id, make_env

    if episodes <= 0:
        raise ValueError(f"episodes must be positive, got {episodes}")
    src = resolve_policy(policy, None, seed) if not _is_fixed(policy) else None
    env_id = env_id or (src.env_id if src else None)
    if env_id is None:
        raise RecordingError("env_id is needed for a 'random' or 'zero' policy or a bare agent")
    check_env_id(env_id)
    if not is_goal_env_id(env_id):
        raise RecordingError(f"{env_id} is not a goal env: recordings replay Fetch episodes "
                             "(FetchReach-v4, FetchPush-v4, FetchPickAndPlace-v4)")
    if src is not None and src.env_id is not None and src.env_id != env_id:
        raise RecordingError(f"the checkpoint was trained on {src.env_id}, not {env_id}; leave out the env id")
    env = make_env(env_id)
    try:
        src = src or resolve_policy(policy, env.action_space, seed)
        eps = [_record_one(env, src, seed + e) for e in range(episodes)]
        u = env.unwrapped
        return Recording(env_id=env_id, source=src.source, seed=seed,
                         distance_threshold=float(getattr(u, "distance_threshold", 0.05)),
                         dt=float(u.dt), has_object=bool(getattr(u, "has_object", True)),
                         **{k: np.stack([ep[k] for ep in eps]) for k in eps[0]})
    finally:
        env.close()


def _is_fixed(policy: object) -> bool:
    return isinstance(policy, str) and policy in ("random", "zero")


# ---------------------------------------------------------------------- two agents
def record_pair(policy_a: "str | Path | GoalAgentLike", policy_b: "str | Path | GoalAgentLike",
                env_id: str | None = None, episodes: int = 3, seed: int = 0) -> tuple[Recording, Recording]:
    """Record two policies on the same episodes: both reset with seeds seed+e, so episode
    e starts from the same state with the same goal for A and B. ``env_id`` as in
    ``record_episodes`` (a checkpoint's own when None). Returns (A, B), checked with
    ``check_same_episodes``."""
    env_a, env_b = _policy_env_id(policy_a), _policy_env_id(policy_b)
    if env_a is not None and env_b is not None and env_a != env_b:
        raise RecordingError(f"agent A is a {env_a} agent and agent B a {env_b} agent: "
                             "compare two agents of the same env")
    env_id = env_id or env_a or env_b
    a = record_episodes(policy_a, env_id, episodes, seed)
    b = record_episodes(policy_b, env_id or a.env_id, episodes, seed)
    check_same_episodes(a, b)
    return a, b


def check_same_episodes(a: Recording, b: Recording, atol: float = 1e-6) -> None:
    """Raise RecordingError unless A and B are of the same env and their episodes start
    from the same states (qpos at step 0) with the same desired goals."""
    if a.env_id != b.env_id:
        raise RecordingError(f"recording A is of {a.env_id} and B of {b.env_id}: compare two agents of the same env")
    if (a.n_episodes, a.horizon) != (b.n_episodes, b.horizon):
        raise RecordingError(f"recording A has {a.n_episodes} episodes of {a.horizon} steps, B {b.n_episodes} of "
                             f"{b.horizon}: record both with the same number of episodes (record_pair)")
    for e in range(a.n_episodes):
        same_start = np.allclose(a.qpos[e, 0], b.qpos[e, 0], atol=atol)
        if not (same_start and np.allclose(a.g[e], b.g[e], atol=atol)):
            what = "start state" if not same_start else "desired goal"
            raise RecordingError(f"episode {e} of A and B has a different {what} (A seed {a.seed}, B seed {b.seed}): "
                                 "record both with the same seed (record_pair does)")


def _policy_env_id(policy: object) -> str | None:
    """The env a checkpoint path was trained on; None for anything else."""
    if _is_fixed(policy) or not isinstance(policy, (str, Path)):
        return None
    from her_lab.runs import load_checkpoint

    return str(load_checkpoint(Path(policy))["env_id"])


# ---------------------------------------------------------------------- restoring
def restore_state(env: gym.Env, recording: Recording, episode: int, step: int) -> None:
    """Put ``env``'s MuJoCo state (and its desired goal) at ``step`` of ``episode``.

    Uses the full integration state when its size fits the model, else qpos, qvel,
    mj_act, mocap pose and time; then mj_forward.
    """
    import mujoco

    e = recording.episode(episode)
    if not 0 <= step <= recording.horizon:
        raise IndexError(f"step {step} out of range [0, {recording.horizon}]")
    u = env.unwrapped
    model, data = u.model, u.data
    if data.qpos.shape != recording.qpos.shape[2:]:
        raise RecordingError(f"the env has nq={model.nq}, the recording ({recording.env_id}) "
                             f"nq={recording.qpos.shape[2]}; use make_env({recording.env_id!r})")
    state = recording.sim_state[e, step]
    if state.shape[0] == sim_state_size(model):
        mujoco.mj_setState(model, data, state, int(mujoco.mjtState.mjSTATE_INTEGRATION))
    else:
        _set_named_state(data, recording, e, step)
    if hasattr(u, "goal"):
        u.goal = recording.g[e, step].copy()
    mujoco.mj_forward(model, data)
    if hasattr(u, "_render_callback"):
        u._render_callback()  # moves the target site (rendering only) and calls mj_forward


def _set_named_state(data: Any, rec: Recording, e: int, step: int) -> None:
    data.qpos[:] = rec.qpos[e, step]
    data.qvel[:] = rec.qvel[e, step]
    if data.act.size:
        data.act[:] = rec.mj_act[e, step]
    if data.mocap_pos.size:
        data.mocap_pos[:] = rec.mocap_pos[e, step]
        data.mocap_quat[:] = rec.mocap_quat[e, step]
    data.time = float(rec.time[e, step])

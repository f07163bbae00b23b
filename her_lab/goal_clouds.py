"""The hindsight goals of a whole buffer: line 10 of Figure 1.2, G = S(current episode),
asked of every stored transition at once.

``goal_cloud`` draws, for each sampled transition (episode e, step t), the k goals a
strategy S would relabel it with (her.hindsight_goal_indices, the sampler training
uses) and each goal's recomputed reward r(ag_{t+1}, g'). Seen together, the clouds show
what each strategy teaches: ``final`` has one goal per episode (ag_T) and so covers the
least of the table; ``future`` spreads along the paths the object really took and many
of its rewards are 0; ``random`` spreads as widely but almost all its rewards are -1,
since another episode's achieved goal says nothing about this transition.

``load_stored_episodes`` reads the achieved and desired goals from a training run's
resume state (its replay buffer) or from a recording.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from her_lab.her import RELABELLING_STRATEGIES, GoalStrategy, RewardFn, hindsight_goal_indices
from her_lab.record import Recording
from her_lab.runs import CHECKPOINT, CONFIG, CheckpointError, load_resume_state, run_env_id

CELL_METRES = 0.02
"""Side of the x-y grid cells ``GoalCloud.area`` counts: 2 cm, less than the 5 cm success radius."""
MAX_TRANSITIONS = 20_000
"""Transitions ``goal_cloud`` samples by default (a large buffer holds millions)."""


@dataclass
class StoredEpisodes:
    """The goals of E stored episodes of T steps: ``ag`` ag_0..ag_T, shape (E, T+1, goal_dim);
    ``g`` the desired goal, shape (E, goal_dim) (fixed per episode)."""

    env_id: str
    ag: np.ndarray
    g: np.ndarray
    source: str

    @property
    def n_episodes(self) -> int:
        return int(self.ag.shape[0])

    @property
    def horizon(self) -> int:
        """T, transitions per episode."""
        return int(self.ag.shape[1] - 1)

    @classmethod
    def from_recording(cls, recording: Recording, source: str = "") -> "StoredEpisodes":
        """The episodes of a recording, as a replay buffer would hold them."""
        return cls(recording.env_id, recording.ag, recording.g[:, 0],
                   source or f"recording of {recording.n_episodes} episodes ({recording.source})")


def load_stored_episodes(path: str | Path) -> StoredEpisodes:
    """The stored episodes of a run's ``resume_state-NNNN.pt`` (its replay buffer; the env id
    comes from config.json or checkpoint.pt beside it) or of a recording ``.npz``.
    A file that is neither raises CheckpointError or RecordingError saying what it is."""
    path = Path(path)
    if path.suffix == ".npz":
        return StoredEpisodes.from_recording(Recording.load(path), source=str(path))
    buffer = load_resume_state(path)["buffer"]
    ag, g = np.asarray(buffer["ag"]), np.asarray(buffer["g"])
    if ag.ndim != 3 or g.ndim != 3 or len(ag) != len(g) or ag.shape[1] != g.shape[1] + 1:
        raise CheckpointError(f"{path}: the buffer's ag {ag.shape} and g {g.shape} do not fit together "
                              "(expected (E, T+1, 3) and (E, T, 3))")
    if len(ag) == 0:
        raise CheckpointError(f"{path}: the replay buffer is empty")
    return StoredEpisodes(_run_env_id(path.parent), ag, g[:, 0], f"replay buffer of {path} ({len(ag)} episodes)")


def _run_env_id(run_dir: Path) -> str:
    """The env id of a run directory, from config.json, else checkpoint.pt."""
    env_id = run_env_id(run_dir)
    if env_id is not None:
        return env_id
    raise CheckpointError(f"{run_dir} has no {CONFIG} or {CHECKPOINT} saying which env the resume state is of; "
                          "keep the resume state in its run directory")


@dataclass
class GoalCloud:
    """The hindsight goals one strategy gives the sampled transitions, k per transition.

    Shapes (N = transitions x k): ``goals`` g' (N, goal_dim); ``reward`` r(ag_{t+1}, g')
    (N,), 0 reached, -1 not; ``episode`` and ``t`` the relabelled transition (N,);
    ``goal_episode`` and ``goal_step`` where g' comes from, ag[goal_episode, goal_step] (N,).
    """

    strategy: str
    goals: np.ndarray
    reward: np.ndarray
    episode: np.ndarray
    t: np.ndarray
    goal_episode: np.ndarray
    goal_step: np.ndarray

    def __len__(self) -> int:
        return len(self.goals)

    @property
    def reached_share(self) -> float:
        """The share of the goals whose recomputed reward is 0: the learning signal."""
        return float(np.mean(self.reward == 0)) if len(self) else float("nan")

    @property
    def distinct(self) -> int:
        """How many different positions the goals take (``final``: one per episode)."""
        return len(np.unique(self.goals, axis=0))

    @property
    def spread(self) -> float:
        """sqrt(var x + var y) of the goals in metres: how far they scatter over the table."""
        return float(np.sqrt(self.goals[:, :2].var(axis=0).sum())) if len(self) else float("nan")

    @property
    def area(self) -> float:
        """The table area the goals cover, in m^2: x-y cells of ``CELL_METRES`` holding a goal."""
        cells = np.unique(np.floor(self.goals[:, :2] / CELL_METRES).astype(np.int64), axis=0)
        return len(cells) * CELL_METRES**2

    def subsample(self, n: int, rng: np.random.Generator) -> "GoalCloud":
        """At most ``n`` of the goals, drawn without replacement (to draw a big cloud fast)."""
        if len(self) <= n:
            return self
        keep = np.sort(rng.choice(len(self), size=n, replace=False))
        return GoalCloud(self.strategy, *(a[keep] for a in (self.goals, self.reward, self.episode, self.t,
                                                             self.goal_episode, self.goal_step)))


def goal_cloud(ag: np.ndarray, strategy: GoalStrategy | str, k: int, reward_fn: RewardFn,
               rng: np.random.Generator, max_transitions: int | None = MAX_TRANSITIONS) -> GoalCloud:
    """The k goals ``strategy`` relabels each stored transition with, and their rewards.

    Args:
        ag: ag_0..ag_T of E episodes, shape (E, T+1, goal_dim).
        k: hindsight goals per transition (>= 1).
        max_transitions: every transition (e, t) when E*T is at most this (or None),
            else this many drawn uniformly without replacement.
    """
    strategy = GoalStrategy.parse(strategy)
    if k < 1:
        raise ValueError(f"k must be >= 1 to draw hindsight goals, got {k}")
    n_episodes, horizon = ag.shape[0], ag.shape[1] - 1
    flat = np.arange(n_episodes * horizon)
    if max_transitions is not None and len(flat) > max_transitions:
        flat = np.sort(rng.choice(len(flat), size=max_transitions, replace=False))
    episode, t = np.repeat(flat // horizon, k), np.repeat(flat % horizon, k)
    # Figure 1.2 line 10, G = S(current episode): the sampler training uses, k draws per transition.
    goal_episode, goal_step = hindsight_goal_indices(strategy, episode, t, horizon, n_episodes, rng)
    goals = ag[goal_episode, goal_step]
    # Line 12, r' = r(s_t, a_t, g'), read off the NEXT achieved goal ag_{t+1}: what a_t produced.
    reward = np.asarray(reward_fn(ag[episode, t + 1], goals, None), dtype=np.float32) + 0.0  # no -0
    return GoalCloud(strategy.value, goals, reward, episode, t, goal_episode, goal_step)


def goal_clouds(episodes: StoredEpisodes, k: int, reward_fn: RewardFn, rng: np.random.Generator,
                strategies: Sequence[str] = RELABELLING_STRATEGIES,
                max_transitions: int | None = MAX_TRANSITIONS) -> dict[str, GoalCloud]:
    """``goal_cloud`` of each strategy over the same stored episodes, by strategy name."""
    return {GoalStrategy.parse(s).value: goal_cloud(episodes.ag, s, k, reward_fn, rng, max_transitions)
            for s in strategies}


def cloud_rows(clouds: dict[str, GoalCloud]) -> list[dict[str, float | int | str]]:
    """One row per strategy: goals, distinct positions, spread (m), area (m^2), share of r = 0."""
    return [{"strategy": name, "goals": len(c), "distinct": c.distinct, "spread_m": round(c.spread, 4),
             "area_m2": round(c.area, 4), "reward_0_share": round(c.reached_share, 4)} for name, c in clouds.items()]


def cloud_table(clouds: dict[str, GoalCloud]) -> str:
    """``cloud_rows`` as a markdown table (the viewer's panel, a notebook's printout)."""
    lines = ["| strategy | goals | distinct | spread (cm) | area (cm²) | r = 0 |", "|---|---|---|---|---|---|"]
    lines += [f"| {c.strategy} | {len(c)} | {c.distinct} | {100 * c.spread:.1f} | {1e4 * c.area:.0f} | "
              f"{c.reached_share:.2f} |" for c in clouds.values()]
    return "\n".join(lines)


def table_extent(env: object) -> tuple[float, float, float, float] | None:
    """(x_min, x_max, y_min, y_max) of the Fetch table top, from the env's MuJoCo model
    (the first geom of body ``table0``); None without one."""
    import mujoco

    u = getattr(env, "unwrapped", env)
    body = mujoco.mj_name2id(u.model, mujoco.mjtObj.mjOBJ_BODY, "table0")
    if body < 0:
        return None
    geom = int(np.flatnonzero(u.model.geom_bodyid == body)[0])
    (cx, cy), (hx, hy) = u.data.geom_xpos[geom][:2], u.model.geom_size[geom][:2]
    return float(cx - hx), float(cx + hx), float(cy - hy), float(cy + hy)


__all__ = ["CELL_METRES", "GoalCloud", "StoredEpisodes", "cloud_rows", "cloud_table", "goal_cloud", "goal_clouds",
           "load_stored_episodes", "table_extent"]
